//! A four-term maximum-likelihood fit carried on over revolutions appended
//! after it, its non-linear parameters held: α, and the noise ratio
//! ρ = q/σ_φ² that fixes the whitening. At fixed (α, ρ) the model of the
//! increments is linear and the whitening is a forward recurrence, so the
//! fit of all the rows so far is the fit of the old rows plus one O(1)
//! step a new row: the LDLᵀ recurrence and the whitened columns go on from
//! the last row, and the Givens QR of `[X1, X2, X3, ∂X3/∂a | d]` takes the
//! new whitened row. What `rlg-sfc watch` reports between its full
//! analyses ([`crate::watch`]).
//!
//! Only b1, b2, b3, σ_φ and the covariance move; α, ρ and the profile
//! intervals' shape stay those of the full fit (the intervals are carried
//! over scaled by the standard errors' ratio, see [`HeldFit::fit`]).

use super::{
    covariance_from_r, solve_upper, ExpColumns, Givens, Mean, MlFit, MlModel, MlStatus, QuadColumn,
};

/// A whitened residual beyond this many σ_φ makes [`HeldFit::push`] refuse
/// the row: the held fit does not screen, so a spike, a restart or a
/// changed unit goes to a full analysis instead.
pub const HELD_OUTLIER_SIGMA: f64 = 8.0;

/// Rows of a run taken as the continuation of a maximum-likelihood fit.
#[derive(Clone)]
pub struct HeldFit {
    rho_per_s: f64,
    t0_s: f64,
    h_s: f64,
    /// Ω_m of the full fit (deg/h): d_i = (ω_i − Ω_m)·T_i.
    reference_rate_deg_h: f64,
    time_s: f64,
    inv_prev: f64,
    z: [f64; 5],
    exp: ExpColumns,
    quad: QuadColumn,
    givens: Givens<5>,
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
        ok.then(|| HeldFit {
            rho_per_s,
            t0_s,
            h_s,
            reference_rate_deg_h,
            time_s: t0_s,
            inv_prev: 0.0,
            z: [0.0; 5],
            exp: ExpColumns::new(a),
            quad: QuadColumn::new(),
            givens: Givens::new(),
            revolutions: 0,
            weighted_rate: 0.0,
            total_period_s: 0.0,
        })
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

    /// The whitened row of the next revolution, and the state it leaves.
    fn next_row(&self, period_s: f64, rate_deg_h: f64) -> ([f64; 5], HeldFit) {
        let mut next = self.clone();
        next.time_s += period_s;
        let s = (next.time_s - self.t0_s) / self.h_s;
        let (x3, dx3) = next.exp.next(s);
        let x = [
            period_s / self.h_s,
            next.quad.next(s),
            x3,
            dx3,
            (rate_deg_h - self.reference_rate_deg_h) * period_s,
        ];
        let inv = 1.0 / (2.0 + self.rho_per_s * period_s - self.inv_prev);
        let scale = inv.sqrt();
        let mut w = [0.0; 5];
        for j in 0..5 {
            next.z[j] = x[j] + self.z[j] * self.inv_prev;
            w[j] = next.z[j] * scale;
        }
        next.inv_prev = inv;
        next.revolutions += 1;
        next.weighted_rate += rate_deg_h * period_s;
        next.total_period_s += period_s;
        (w, next)
    }

    /// Takes the rows of the full fit itself, in order (no check).
    pub fn push_fitted(&mut self, period_s: f64, rate_deg_h: f64) {
        let (w, mut next) = self.next_row(period_s, rate_deg_h);
        next.givens.push(w);
        *self = next;
    }

    /// Takes an appended revolution, or refuses it (and is left as it was)
    /// when it is not finite or its whitened residual from the fit so far
    /// is beyond [`HELD_OUTLIER_SIGMA`] σ_φ.
    pub fn push(&mut self, period_s: f64, rate_deg_h: f64) -> Result<(), Refused> {
        if !(period_s > 0.0 && period_s.is_finite() && rate_deg_h.is_finite()) {
            return Err(Refused::NotFinite);
        }
        let (w, mut next) = self.next_row(period_s, rate_deg_h);
        if let Some((beta, sigma)) = self.coefficients() {
            let residual = w[4] - w[0] * beta[0] - w[1] * beta[1] - w[2] * beta[2];
            if !(residual.abs() <= HELD_OUTLIER_SIGMA * sigma) {
                return Err(Refused::Outlier {
                    sigma: residual.abs() / sigma,
                });
            }
        }
        next.givens.push(w);
        *self = next;
        Ok(())
    }

    /// Scaled (β1, β2, β3) and σ_φ (restricted) of the rows so far.
    fn coefficients(&self) -> Option<([f64; 5], f64)> {
        let n = self.revolutions;
        if n <= Mean::Four.parameters() {
            return None;
        }
        let r = self.givens.clone().finish();
        let beta = solve_upper(&r, 3, 4);
        let rss = r[3][4] * r[3][4] + r[4][4] * r[4][4];
        let sigma = (rss / (n - Mean::Four.parameters()) as f64).sqrt();
        (sigma > 0.0 && sigma.is_finite()).then_some((beta, sigma))
    }

    /// `full` brought to the rows so far, and the Gauss–Newton step of α
    /// from the held value in units of its standard error (how far the
    /// rows since have moved α: the linearisation is good while it is
    /// small). b1, b2, b3 and α by one Gauss–Newton step from the held α
    /// (the derivative column is in the same QR; b1 referred to the run's
    /// mean rate so far; a fit at α's search end keeps α), σ_φ and
    /// q = ρσ_φ² from the residuals at the held α, the covariance from the
    /// information of every row, and each profile interval carried over:
    /// the same shape about the new estimate, scaled by the ratio of the
    /// new standard error to the full fit's. The likelihood-ratio tests,
    /// the model check and the status stay the full fit's.
    pub fn fit(&self, full: &MlFit) -> Option<(MlFit, f64)> {
        let (beta, sigma_reml) = self.coefficients()?;
        let n = self.revolutions;
        let r = self.givens.clone().finish();
        let mut jr = [[0.0; 4]; 4];
        for (i, row) in jr.iter_mut().enumerate() {
            row.copy_from_slice(&r[i][..4]);
        }
        let h = self.h_s;
        let stepped = solve_upper(&r, 4, 4);
        let (beta, alpha_step_per_s) = if full.status == MlStatus::Converged && stepped[2] != 0.0 {
            (stepped, stepped[3] / stepped[2] / h)
        } else {
            (beta, 0.0)
        };
        let covariance = covariance_from_r(&jr, Mean::Four, beta[2], sigma_reml * sigma_reml, h)?;
        let alpha_se = covariance[3][3].max(0.0).sqrt();
        let step_in_se = (alpha_step_per_s / alpha_se).abs();
        let shift = self.mean_rate_deg_h() - self.reference_rate_deg_h;
        let mut fit = full.clone();
        fit.revolutions = n;
        fit.b1_arcsec_per_s = (beta[0] - 4.0 * beta[1]) / h - shift;
        fit.b2_arcsec_per_s2 = 4.0 * beta[1] / (h * h);
        fit.b3_arcsec = beta[2];
        fit.alpha_per_s = full.alpha_per_s + alpha_step_per_s;
        let sigma2 = sigma_reml * sigma_reml * (n - Mean::Four.parameters()) as f64 / n as f64;
        fit.sigma_phi_arcsec = sigma2.sqrt();
        fit.sigma_phi_reml_arcsec = sigma_reml;
        fit.q_arcsec2_per_s = self.rho_per_s * sigma2;
        fit.q_reml_arcsec2_per_s =
            full.q_reml_arcsec2_per_s / full.q_arcsec2_per_s * fit.q_arcsec2_per_s;
        fit.covariance = Some(covariance);
        carry_intervals(full, &mut fit);
        fit.full_passes = 0;
        fit.coarse_passes = 0;
        Some((
            fit,
            if step_in_se.is_finite() {
                step_in_se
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
