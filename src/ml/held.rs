//! A four-term maximum-likelihood fit carried on over revolutions appended
//! after it, its noise ratio ρ = q/σ_φ² held. At fixed ρ the whitening of
//! the increments is a forward recurrence, so the fit of all the rows so
//! far is the fit of the old rows plus one O(1) step a new row: the LDLᵀ
//! recurrence and the whitened columns go on from the last row, and a
//! Givens QR takes the new whitened row. What `rlg-sfc watch` reports
//! between its fits of every row ([`crate::watch`]).
//!
//! α moves too: the QR holds the columns `E_k = Δ(s^k e^(−a s))`,
//! k = 0..=[`TAYLOR_TERMS`], at the full fit's scaled α = a, so that the
//! exponential column at a + δ and its derivative are their Taylor sums,
//! `X3(a+δ) = Σ (−δ)^k/k! E_k` and `∂X3/∂a = −Σ (−δ)^k/k! E_{k+1}`, and
//! the R of the fit at any a + δ is the R of `R·M(δ)` — a few hundred
//! flops, not a pass. α is re-fitted by Brent on that profile (|δ|·s at
//! most [`TAYLOR_REACH`], where the series' rest is below 1e−8), then b1,
//! b2, b3, σ_φ and the covariance at it. The profile intervals keep the
//! full fit's shape, scaled by the standard errors' ratio
//! ([`HeldFit::fit`]); ρ, the likelihood-ratio tests and the model check
//! stay the full fit's.

use super::{covariance_from_r, solve_upper, Givens, Mean, MlFit, MlModel, MlStatus, QuadColumn};
use crate::optimize::{brent_minimize, Tolerance};

/// A whitened residual beyond this many σ_φ makes [`HeldFit::push_appended`] refuse
/// the row: the held fit does not screen, so a spike, a restart or a
/// changed unit goes to a full analysis instead.
pub const HELD_OUTLIER_SIGMA: f64 = 8.0;

/// Highest power k of the columns `E_k`.
pub const TAYLOR_TERMS: usize = 14;
/// The largest |δ|·s the Taylor sums are taken to: the first term left out
/// is then at most 1.5¹⁴/14! ≈ 3e−9 of the column.
pub const TAYLOR_REACH: f64 = 1.5;

/// How far [`HeldFit::refitted`] moves ln ρ from the held value.
pub const RHO_REACH: f64 = 1.0;

/// Width of the QR: X1, X2, E_0..=E_14, d.
const WIDTH: usize = TAYLOR_TERMS + 4;

/// The recurrences of one row to the next.
#[derive(Clone)]
struct RowState {
    time_s: f64,
    inv_prev: f64,
    z: [f64; WIDTH],
    /// s^k e^(−a s) of the previous row (s = 0: 1, 0, 0, …).
    powers_prev: [f64; TAYLOR_TERMS + 1],
    quad: QuadColumn,
}

/// Rows of a run taken as the continuation of a maximum-likelihood fit.
#[derive(Clone)]
pub struct HeldFit {
    /// The full fit's scaled α (α·h).
    a: f64,
    rho_per_s: f64,
    t0_s: f64,
    h_s: f64,
    /// Ω_m of the full fit (deg/h): d_i = (ω_i − Ω_m)·T_i.
    reference_rate_deg_h: f64,
    row: RowState,
    givens: Givens<WIDTH>,
    revolutions: usize,
    /// Σ ω_i T_i and Σ T_i: the run's mean rate so far.
    weighted_rate: f64,
    total_period_s: f64,
}

/// Why a row was not taken.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Refused {
    /// A period or rate that is not a finite number (a period ≤ 0 too).
    NotFinite,
    /// A whitened residual beyond [`HELD_OUTLIER_SIGMA`].
    Outlier { sigma: f64 },
}

/// The fit at one scaled α: R of `[X1, X2, X3, ∂X3/∂a | d]`.
struct AtAlpha {
    r: [[f64; 5]; 5],
    rss: f64,
}

impl HeldFit {
    /// The held fit of the four-term `fit`, before any row; `t0_s` is the
    /// run's start, `h_s` its length at the fit (the time scale) and
    /// `reference_rate_deg_h` the mean rate the fit's increments had taken
    /// off. `None` for a three-term fit or non-finite parameters.
    pub fn new(fit: &MlFit, t0_s: f64, h_s: f64, reference_rate_deg_h: f64) -> Option<HeldFit> {
        let sigma2 = fit.sigma_phi_arcsec * fit.sigma_phi_arcsec;
        let rho_per_s = fit.q_arcsec2_per_s / sigma2;
        let a = fit.alpha_per_s * h_s;
        let ok = fit.model == MlModel::FourTerm
            && [a, rho_per_s, t0_s, h_s, reference_rate_deg_h]
                .iter()
                .all(|v| v.is_finite())
            && h_s > 0.0
            && rho_per_s >= 0.0;
        ok.then(|| HeldFit::empty(a, rho_per_s, t0_s, h_s, reference_rate_deg_h))
    }

    /// A fit centred at scaled α `a` and noise ratio `rho_per_s`, before any row.
    fn empty(a: f64, rho_per_s: f64, t0_s: f64, h_s: f64, reference_rate_deg_h: f64) -> HeldFit {
        let mut powers_prev = [0.0; TAYLOR_TERMS + 1];
        powers_prev[0] = 1.0;
        HeldFit {
            a,
            rho_per_s,
            t0_s,
            h_s,
            reference_rate_deg_h,
            row: RowState {
                time_s: t0_s,
                inv_prev: 0.0,
                z: [0.0; WIDTH],
                powers_prev,
                quad: QuadColumn::new(),
            },
            givens: Givens::new(),
            revolutions: 0,
            weighted_rate: 0.0,
            total_period_s: 0.0,
        }
    }

    /// The same fit centred again at scaled α `a` and noise ratio
    /// `rho_per_s`, over `period_s` and `rate_deg_h` (every row so far).
    fn recentred(&self, a: f64, rho_per_s: f64, period_s: &[f64], rate_deg_h: &[f64]) -> HeldFit {
        let mut fit = HeldFit::empty(a, rho_per_s, self.t0_s, self.h_s, self.reference_rate_deg_h);
        for (&p, &r) in period_s.iter().zip(rate_deg_h) {
            fit.push_fitted(p, r);
        }
        fit
    }

    /// The fit with ρ re-fitted too, over `period_s` and `rate_deg_h`
    /// (every row so far, the ones it holds): ρ by Brent on its profile
    /// likelihood at the carried α (ln ρ within ±[`RHO_REACH`] of the
    /// held one, one O(n) pass a point), then α again at the new ρ. What
    /// the full fit would find where α and ρ have not moved far (the noise
    /// parameters are nearly orthogonal to α); `None` at the edge of that
    /// reach.
    pub fn refitted(&self, full: &MlFit, period_s: &[f64], rate_deg_h: &[f64]) -> Option<HeldFit> {
        let (fit, _) = self.fit(full)?;
        let a = fit.alpha_per_s * self.h_s;
        let ln_rho = self.rho_per_s.ln();
        if !ln_rho.is_finite() {
            return None;
        }
        let mut minus_ll = |ln_r: f64| -self.profile_in_rho(a, ln_r.exp(), period_s, rate_deg_h);
        let (best, _) = brent_minimize(
            &mut minus_ll,
            ln_rho - RHO_REACH,
            ln_rho + RHO_REACH,
            ln_rho,
            Tolerance::absolute(1e-4),
            40,
        );
        if (best - ln_rho).abs() > 0.99 * RHO_REACH {
            return None;
        }
        Some(self.recentred(a, best.exp(), period_s, rate_deg_h))
    }

    /// ℓ at scaled α `a` and noise ratio ρ, the b's profiled, up to a
    /// constant: `−n/2·ln RSS_w − ½ log det A(ρ)`.
    fn profile_in_rho(&self, a: f64, rho_per_s: f64, period_s: &[f64], rate_deg_h: &[f64]) -> f64 {
        let (mut z, mut inv_prev) = ([0.0f64; 4], 0.0f64);
        let (mut time_s, mut e_prev, mut u_prev) = (self.t0_s, 1.0f64, -1.0f64);
        let (mut log_det, mut givens) = (0.0f64, Givens::<4>::new());
        for (&p, &r) in period_s.iter().zip(rate_deg_h) {
            time_s += p;
            let s = (time_s - self.t0_s) / self.h_s;
            let e = crate::exp::exp(-a * s);
            let u = 2.0 * s - 1.0;
            let x = [
                p / self.h_s,
                (u - u_prev) * (u + u_prev),
                e - e_prev,
                (r - self.reference_rate_deg_h) * p,
            ];
            (e_prev, u_prev) = (e, u);
            let dd = 2.0 + rho_per_s * p - inv_prev;
            log_det += dd.ln();
            let inv = 1.0 / dd;
            let scale = inv.sqrt();
            let mut w = [0.0; 4];
            for j in 0..4 {
                z[j] = x[j] + z[j] * inv_prev;
                w[j] = z[j] * scale;
            }
            inv_prev = inv;
            givens.push(w);
        }
        let r = givens.finish();
        let rss = r[3][3] * r[3][3];
        let n = period_s.len() as f64;
        let ll = -0.5 * n * rss.ln() - 0.5 * log_det;
        if ll.is_finite() {
            ll
        } else {
            f64::NEG_INFINITY
        }
    }

    /// Revolutions taken.
    pub fn revolutions(&self) -> usize {
        self.revolutions
    }

    /// The run's length so far (s).
    pub fn duration_s(&self) -> f64 {
        self.total_period_s
    }

    /// Σ ω_i T_i / Σ T_i (deg/h) of the rows so far.
    pub fn mean_rate_deg_h(&self) -> f64 {
        self.weighted_rate / self.total_period_s
    }

    /// The whitened row of the next revolution, and the recurrences' state
    /// it leaves.
    fn next_row(&self, period_s: f64, rate_deg_h: f64) -> ([f64; WIDTH], RowState) {
        let mut next = self.row.clone();
        next.time_s += period_s;
        let s = (next.time_s - self.t0_s) / self.h_s;
        let mut x = [0.0; WIDTH];
        x[0] = period_s / self.h_s;
        x[1] = next.quad.next(s);
        let mut power = crate::exp::exp(-self.a * s);
        for k in 0..=TAYLOR_TERMS {
            x[2 + k] = power - self.row.powers_prev[k];
            next.powers_prev[k] = power;
            power *= s;
        }
        x[WIDTH - 1] = (rate_deg_h - self.reference_rate_deg_h) * period_s;
        let inv = 1.0 / (2.0 + self.rho_per_s * period_s - self.row.inv_prev);
        let scale = inv.sqrt();
        let mut w = [0.0; WIDTH];
        for j in 0..WIDTH {
            next.z[j] = x[j] + self.row.z[j] * self.row.inv_prev;
            w[j] = next.z[j] * scale;
        }
        next.inv_prev = inv;
        (w, next)
    }

    fn take(&mut self, w: [f64; WIDTH], row: RowState, period_s: f64, rate_deg_h: f64) {
        self.givens.push(w);
        self.row = row;
        self.revolutions += 1;
        self.weighted_rate += rate_deg_h * period_s;
        self.total_period_s += period_s;
    }

    /// Takes the rows of the full fit itself, in order (no check).
    pub fn push_fitted(&mut self, period_s: f64, rate_deg_h: f64) {
        let (w, row) = self.next_row(period_s, rate_deg_h);
        self.take(w, row, period_s, rate_deg_h);
    }

    /// Takes appended revolutions, or refuses the first that is not finite
    /// or whose whitened residual from the fit before them (at the held α)
    /// is beyond [`HELD_OUTLIER_SIGMA`] σ_φ; the rows before it are taken.
    pub fn push_appended(&mut self, period_s: &[f64], rate_deg_h: &[f64]) -> Result<(), Refused> {
        let check = self.at(0.0).and_then(|f| {
            let beta = solve_upper(&f.r, 3, 4);
            let sigma = (f.rss / (self.revolutions - Mean::Four.parameters()) as f64).sqrt();
            (sigma > 0.0 && sigma.is_finite()).then_some((beta, sigma))
        });
        for (&p, &r) in period_s.iter().zip(rate_deg_h) {
            if !(p > 0.0 && p.is_finite() && r.is_finite()) {
                return Err(Refused::NotFinite);
            }
            let (w, row) = self.next_row(p, r);
            if let Some((beta, sigma)) = check {
                let residual = w[WIDTH - 1] - w[0] * beta[0] - w[1] * beta[1] - w[2] * beta[2];
                if !(residual.abs() <= HELD_OUTLIER_SIGMA * sigma) {
                    return Err(Refused::Outlier {
                        sigma: residual.abs() / sigma,
                    });
                }
            }
            self.take(w, row, p, r);
        }
        Ok(())
    }

    /// The fit at scaled α `a + delta`, from the Taylor sums of the
    /// exponential columns; `None` with too few rows.
    fn at(&self, delta: f64) -> Option<AtAlpha> {
        if self.revolutions <= Mean::Four.parameters() {
            return None;
        }
        let rz = self.givens.clone().finish();
        // c_k = (−δ)^k/k!
        let mut c = [0.0; TAYLOR_TERMS];
        let mut term = 1.0;
        for (k, ck) in c.iter_mut().enumerate() {
            *ck = term;
            term *= -delta / (k + 1) as f64;
        }
        let mut out = Givens::<5>::new();
        for row in &rz {
            let mut x3 = 0.0;
            let mut dx3 = 0.0;
            for k in 0..TAYLOR_TERMS {
                x3 += c[k] * row[2 + k];
                dx3 -= c[k] * row[3 + k];
            }
            out.push([row[0], row[1], x3, dx3, row[WIDTH - 1]]);
        }
        let r = out.finish();
        let rss = r[3][4] * r[3][4] + r[4][4] * r[4][4];
        Some(AtAlpha { r, rss })
    }

    /// The move δ of scaled α to the profile's best within [`TAYLOR_REACH`]
    /// (0 for a `full` fit at its search's end); `Err` with the end of the
    /// reach where the best lies there (α has moved too far for the sums).
    fn alpha_step(&self, full: &MlFit) -> Result<f64, f64> {
        if full.status != MlStatus::Converged {
            return Ok(0.0);
        }
        let s_max = (self.row.time_s - self.t0_s) / self.h_s;
        let reach = TAYLOR_REACH / s_max.max(1.0);
        let (lo, hi) = (-reach.min(self.a), reach);
        let mut rss = |d: f64| self.at(d).map_or(f64::INFINITY, |f| f.rss);
        let (best, _) = brent_minimize(
            &mut rss,
            lo,
            hi,
            0.0,
            Tolerance::absolute(1e-9 * self.a.max(1.0)),
            100,
        );
        if (best - hi).abs() < 1e-3 * reach {
            Err(hi)
        } else if (best - lo).abs() < 1e-3 * reach {
            Err(lo)
        } else {
            Ok(best)
        }
    }

    /// `full` brought to the rows so far, and α's move from the full fit in
    /// units of its standard error. α by Brent on the profile at the held ρ
    /// (within [`TAYLOR_REACH`]; a fit at α's search end keeps α), b1, b2
    /// and b3 by generalised least squares at it (b1 referred to the run's
    /// mean rate so far), σ_φ and q = ρσ_φ² from the residuals, the
    /// covariance from the information of every row, and each profile
    /// interval carried over: the same shape about the new estimate, scaled
    /// by the ratio of the new standard error to the full fit's. `None`
    /// when the profile's best α is at the edge of the Taylor sums' reach
    /// (α has moved too far for them) or the information is singular.
    pub fn fit(&self, full: &MlFit) -> Option<(MlFit, f64)> {
        let n = self.revolutions;
        let h = self.h_s;
        let delta = self.alpha_step(full).ok()?;
        let at = self.at(delta)?;
        let beta = solve_upper(&at.r, 3, 4);
        let sigma2_reml = at.rss / (n - Mean::Four.parameters()) as f64;
        let mut jr = [[0.0; 4]; 4];
        for (i, row) in jr.iter_mut().enumerate() {
            row.copy_from_slice(&at.r[i][..4]);
        }
        let covariance = covariance_from_r(&jr, Mean::Four, beta[2], sigma2_reml, h)?;
        let alpha_per_s = (self.a + delta) / h;
        let alpha_se = covariance[3][3].max(0.0).sqrt();
        let moved_se = ((alpha_per_s - full.alpha_per_s) / alpha_se).abs();
        let shift = self.mean_rate_deg_h() - self.reference_rate_deg_h;
        let mut fit = full.clone();
        fit.revolutions = n;
        fit.b1_arcsec_per_s = (beta[0] - 4.0 * beta[1]) / h - shift;
        fit.b2_arcsec_per_s2 = 4.0 * beta[1] / (h * h);
        fit.b3_arcsec = beta[2];
        fit.alpha_per_s = alpha_per_s;
        let sigma2 = at.rss / n as f64;
        fit.sigma_phi_arcsec = sigma2.sqrt();
        fit.sigma_phi_reml_arcsec = sigma2_reml.sqrt();
        fit.q_arcsec2_per_s = self.rho_per_s * sigma2;
        fit.q_reml_arcsec2_per_s =
            full.q_reml_arcsec2_per_s / full.q_arcsec2_per_s * fit.q_arcsec2_per_s;
        fit.covariance = Some(covariance);
        carry_intervals(full, &mut fit);
        fit.full_passes = 0;
        fit.coarse_passes = 0;
        Some((
            fit,
            if moved_se.is_finite() {
                moved_se
            } else {
                f64::INFINITY
            },
        ))
    }
}

/// The full fit's profile intervals moved to `fit`'s estimates, each end's
/// distance from the estimate scaled by the ratio of standard errors.
fn carry_intervals(full: &MlFit, fit: &mut MlFit) {
    let se = |f: &MlFit, g: [f64; 4]| f.variance_of(g).map(f64::sqrt);
    // The standard errors' ratio of one quantity, its gradient in each fit.
    let ratio = |g_full: [f64; 4], g_fit: [f64; 4]| match (se(full, g_full), se(fit, g_fit)) {
        (Some(old), Some(new)) if old > 0.0 && new.is_finite() => new / old,
        _ => 1.0,
    };
    let unit = |k: usize| {
        let mut g = [0.0; 4];
        g[k] = 1.0;
        g
    };
    let r_alpha = ratio(unit(3), unit(3));
    let r_b1 = ratio(unit(0), unit(0));
    let r_b2 = ratio(unit(1), unit(1));
    let r_ab3 = ratio(
        [0.0, 0.0, full.alpha_per_s, full.b3_arcsec],
        [0.0, 0.0, fit.alpha_per_s, fit.b3_arcsec],
    );
    let carry = |ci: [f64; 2], old: f64, new: f64, r: f64| {
        [new - (old - ci[0]) * r, new + (ci[1] - old) * r]
    };
    let (old, new) = (full.alpha_per_s, fit.alpha_per_s);
    let a = &full.alpha_ci95_per_s;
    fit.alpha_ci95_per_s.lower = a.lower.map(|lo| new - (old - lo) * r_alpha);
    fit.alpha_ci95_per_s.upper = a.upper.map(|hi| new + (hi - old) * r_alpha);
    let l = &full.linear_ci95;
    let (b1, b2, ab3) = (
        fit.b1_arcsec_per_s,
        fit.b2_arcsec_per_s2,
        fit.alpha_per_s * fit.b3_arcsec,
    );
    fit.linear_ci95.b1_arcsec_per_s = l
        .b1_arcsec_per_s
        .map(|ci| carry(ci, full.b1_arcsec_per_s, b1, r_b1));
    fit.linear_ci95.b2_arcsec_per_s2 = l
        .b2_arcsec_per_s2
        .map(|ci| carry(ci, full.b2_arcsec_per_s2, b2, r_b2));
    fit.linear_ci95.alpha_b3_arcsec_per_s = l
        .alpha_b3_arcsec_per_s
        .map(|ci| carry(ci, full.alpha_per_s * full.b3_arcsec, ab3, r_ab3));
}
