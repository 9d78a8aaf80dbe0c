//! Uncertainties that hold for this noise, and a verdict on each term.
//!
//! # Why the textbook error bar is wrong here
//!
//! Θ is a cumulative sum, so its residuals are strongly correlated: the
//! covariance `s²(JᵀJ)⁻¹` that a curve-fitting routine reports assumes
//! independent residuals and is tens of times too small for α. rlg-sfc models
//! the noise of Θ as the sum of
//!
//! - *white angle noise*, variance σ_φ² per sample (trigger/readout jitter
//!   and counter quantization: it does not accumulate), and
//! - an *angle random walk*, variance q·t (arcsec²; ARW = √q/60 deg/√h),
//!
//! so `Cov(Θ_i, Θ_j) = σ_φ² δ_ij + q·min(t_i, t_j)`.
//!
//! # Noise estimate
//!
//! The first differences `e_i = r_i − r_{i−1}` of the residuals have a
//! *tridiagonal* covariance (diagonal 2σ_φ² + q T_i, off-diagonal −σ_φ²), so
//! the Gaussian likelihood is evaluated exactly in O(n) by an LDLᵀ recursion.
//! σ_φ² is profiled out in closed form and the ratio q/σ_φ² is found by a
//! logarithmic grid and Brent's method ([`estimate_noise`]).
//!
//! # Covariance of the fit
//!
//! The least-squares estimate keeps its (unweighted, as in the paper)
//! definition; its covariance is the sandwich
//! `C = (JᵀJ)⁻¹ JᵀΣJ (JᵀJ)⁻¹` with
//! `JᵀΣJ = σ_φ² JᵀJ + q Σ_k T_k c_k c_kᵀ`, `c_k = Σ_{i≥k} J_i` (O(n p²)).
//! Both Gram matrices are carried as triangular QR factors, never formed.
//!
//! # Derived quantities
//!
//! ΔSFC0/1/2 and dθ get delta-method standard errors and symmetric 95%
//! intervals (±1.96σ). α is fitted as ln α, so its interval is
//! `exp(ln α ± 1.96 σ_lnα)`: positive and asymmetric; 1/α's interval is the
//! reciprocal of α's (exact under the same normal approximation in ln α).
//!
//! # Verdicts
//!
//! b2 is tested by its Wald statistic z = b2/σ(b2) (supported when |z| > 1.96,
//! a 5% two-sided test). The exponential term is tested by z = ΔSFC2/σ(ΔSFC2)
//! with a threshold of 3: α is searched, which inflates the statistic under
//! "no exponential" (Davies' problem); the threshold was calibrated with the
//! Monte Carlo study in [`crate::validation`]. α is *not identifiable* when
//! the fit ended at the end of the search range, its time constant is
//! shorter than three revolutions or longer than the run, or the 95%
//! interval of 1/α spans more than a factor 100.
//!
//! # References
//!
//! Design notes §3; Qin, Huang, Wang (2007) Eq. (7), (10); IEEE Std 647
//! (noise terms of laser gyros).

use crate::fit::{jacobian_row, jacobian_row_at, ExpPolyFit, FitStatus, StreamingQr, Terms};
use crate::format::sig;
use crate::ml::{LikelihoodRatio, MlFit, MlStatus};
use crate::optimize::{brent_minimize, Tolerance};
use crate::terms::{SfcTerms, Term};
use crate::units::ARCSEC_PER_RAD;
use nalgebra::DMatrix;
use serde::Serialize;

/// Standard normal quantile for 95% two-sided intervals.
pub const Z95: f64 = 1.959_963_984_540_054;
/// Widest 95% interval of 1/α (upper/lower) for α to count as identifiable.
pub const MAX_TIME_CONSTANT_SPREAD: f64 = 100.0;
/// Threshold of the exponential term's z statistic (see the module docs).
pub const EXPONENTIAL_Z_THRESHOLD: f64 = 3.0;

/// The two-component noise model of Θ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NoiseModel {
    /// σ_φ: white angle noise per sample (arcsec).
    pub white_angle_noise_arcsec: f64,
    /// q: variance rate of the angle random walk (arcsec²/s).
    pub random_walk_arcsec2_per_s: f64,
}

impl NoiseModel {
    /// ARW = √q / 60 (deg/√h): √q arcsec/√s = √q·3600/60 arcsec/√h.
    pub fn arw_deg_per_sqrt_h(&self) -> f64 {
        self.random_walk_arcsec2_per_s.sqrt() / 60.0
    }
}

/// −log profile likelihood of the differenced residuals for ratio
/// ρ = q/σ_φ² (1/s); returns (value, σ_φ² estimate).
///
/// `e` holds segments of consecutive first differences, each starting at
/// an index of `segment_starts`; differences are correlated only with their
/// neighbours, so separate segments are independent and the recursion
/// starts afresh at each (first pivot 2 + ρT, exact for a difference whose
/// predecessor is not in the data).
fn profile_neg_log_likelihood(
    e: &[f64],
    period_s: &[&[f64]],
    segment_starts: &[usize],
    rho: f64,
) -> (f64, f64) {
    let n = e.len() as f64;
    let (mut d, mut z) = (1.0, 0.0);
    let (mut quadratic, mut log_det) = (0.0, 0.0);
    // ln det = Σ ln d_i, taken as one ln per 16 pivots: every d_i lies in
    // [1, 2 + ρT], and ρT ≤ 1e3 on the searched range, so a product of 16
    // stays far inside f64's range (one ln per row was half the time).
    let mut product = 1.0;
    let mut starts = segment_starts.iter().copied().peekable();
    let periods = period_s.iter().flat_map(|p| p.iter());
    for (i, (&ei, &t)) in e.iter().zip(periods).enumerate() {
        // LDLᵀ of the tridiagonal covariance: one reciprocal per row.
        if starts.peek() == Some(&i) {
            starts.next();
            (d, z) = (2.0 + rho * t, ei);
        } else {
            let inv = 1.0 / d;
            (d, z) = (2.0 + rho * t - inv, ei + z * inv);
        }
        quadratic += z * z / d;
        product *= d;
        if i % 16 == 15 {
            log_det += product.ln();
            product = 1.0;
        }
    }
    log_det += product.ln();
    let s2 = (quadratic / n).max(f64::MIN_POSITIVE);
    (0.5 * n * s2.ln() + 0.5 * log_det, s2)
}

/// Maximum-likelihood σ_φ² and q from the fit residuals (arcsec) and the
/// revolution periods (s).
pub fn estimate_noise(residual_arcsec: &[f64], period_s: &[f64]) -> NoiseModel {
    estimate_noise_of(|i| residual_arcsec[i], period_s)
}

/// [`estimate_noise`] with residual `i` computed on demand by
/// `residual_arcsec(i)`, for i < `period_s.len()`: a long run's residuals
/// are only visited in the blocks the estimate uses, never stored.
pub fn estimate_noise_of(residual_arcsec: impl Fn(usize) -> f64, period_s: &[f64]) -> NoiseModel {
    estimate_noise_with_likelihood_of(residual_arcsec, period_s).0
}

/// [`estimate_noise_of`], and the maximised Gaussian log-likelihood of the
/// residuals' differences under that noise model (the differences it uses:
/// all of them, or the blocks of a long run), for comparing models fitted
/// to the same curve ([`crate::thermal`]).
pub fn estimate_noise_with_likelihood_of(
    residual_arcsec: impl Fn(usize) -> f64,
    period_s: &[f64],
) -> (NoiseModel, f64) {
    estimate_noise_of_differences(
        |rows, out| out.extend(rows.map(|i| residual_arcsec(i) - residual_arcsec(i - 1))),
        period_s,
    )
}

/// [`estimate_noise_with_likelihood_of`] of residuals best computed in
/// order (those of the run's curve, [`crate::series::AngleTimeCurve`]):
/// `residuals_from(i)` yields r_i, r_{i+1}, … to the end of the run.
pub fn estimate_noise_of_residuals_from<I: Iterator<Item = f64>>(
    residuals_from: impl Fn(usize) -> I,
    period_s: &[f64],
) -> (NoiseModel, f64) {
    estimate_noise_of_differences(
        |rows, out| {
            let mut residuals = residuals_from(rows.start - 1).take(rows.len() + 1);
            let Some(mut previous) = residuals.next() else {
                return;
            };
            out.extend(residuals.map(|r| {
                let difference = r - previous;
                previous = r;
                difference
            }));
        },
        period_s,
    )
}

/// [`estimate_noise_with_likelihood_of`] from the residuals' differences
/// r_i − r_{i−1}: `differences(rows, out)` appends those of `rows` (from
/// row 1 on) to `out`.
fn estimate_noise_of_differences(
    differences: impl Fn(std::ops::Range<usize>, &mut Vec<f64>),
    period_s: &[f64],
) -> (NoiseModel, f64) {
    let n = period_s.len();
    // The differences r_i − r_{i−1} from i = 1: the first residual r_0 is
    // not a difference of two noise samples (Θ_0 = 0 is fixed and b0 moves
    // the fitted curve off zero at t = 0), and taken as one it biased the
    // random walk high by 5% on average.
    // Beyond 200 000 revolutions, eight evenly spaced blocks of 25 000 carry
    // far more information on two variances than needed; their likelihoods
    // add (differences are correlated only with their neighbours, so
    // separate blocks are independent).
    // The periods of the differences: slices of the run's, not copied.
    let (e, period_s, segment_starts) = if n > 200_000 {
        let block = 25_000;
        let step = n / 8;
        let mut eb = Vec::with_capacity(8 * block);
        let mut pb: Vec<&[f64]> = Vec::with_capacity(8);
        let mut starts = Vec::with_capacity(8);
        for b in 0..8 {
            let start = b * step;
            starts.push(eb.len());
            differences(start + 1..start + block, &mut eb);
            pb.push(&period_s[start + 1..start + block]);
        }
        (eb, pb, starts)
    } else {
        let mut e = Vec::with_capacity(n.saturating_sub(1));
        differences(1..n.max(1), &mut e);
        (e, vec![period_s.get(1..).unwrap_or_default()], vec![0])
    };
    let period_s = &period_s[..];
    let periods = period_s.iter().map(|p| p.len()).sum::<usize>();
    let mean_period = period_s.iter().flat_map(|p| p.iter()).sum::<f64>() / periods.max(1) as f64;
    // ρ·T from 1e-7 (white noise only) to 1e3 (random walk only).
    let lo = (1e-7 / mean_period).ln();
    let hi = (1e3 / mean_period).ln();
    let f = |ln_rho: f64| profile_neg_log_likelihood(&e, period_s, &segment_starts, ln_rho.exp()).0;
    // The profile likelihood is smooth and unimodal in ln ρ: a coarse grid
    // brackets it and Brent finishes (each evaluation is one pass).
    let steps = 20;
    let grid: Vec<f64> = (0..=steps)
        .map(|k| lo + (hi - lo) * k as f64 / steps as f64)
        .collect();
    // The grid in two halves at once (see crate::parallel).
    let (first, second) = grid.split_at(grid.len() / 2);
    let (mut values, rest) = crate::parallel::join(
        || first.iter().map(|&x| f(x)).collect::<Vec<f64>>(),
        || second.iter().map(|&x| f(x)).collect::<Vec<f64>>(),
    );
    values.extend(rest);
    let best = values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(k, _)| k)
        .unwrap_or(0);
    let ln_rho = if best == 0 || best == steps {
        grid[best]
    } else {
        let (lo, hi) = (grid[best - 1], grid[best + 1]);
        brent_minimize(
            &mut |x| f(x),
            lo,
            hi,
            grid[best],
            Tolerance::relative(1e-6),
            60,
        )
        .0
    };
    let rho = ln_rho.exp();
    let (neg_log_likelihood, s2) = profile_neg_log_likelihood(&e, period_s, &segment_starts, rho);
    // The profile omits ½m(1 + ln 2π) (m differences).
    let m = e.len() as f64;
    let log_likelihood = -neg_log_likelihood - 0.5 * m * (1.0 + (2.0 * std::f64::consts::PI).ln());
    let noise = NoiseModel {
        white_angle_noise_arcsec: s2.sqrt(),
        random_walk_arcsec2_per_s: rho * s2,
    };
    (noise, log_likelihood)
}

/// Covariance of the 4-term fit's parameters `(c0, c1, c2, c3, ln a)` in the
/// fit's scaled units (Θ / y_scale).
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterCovariance {
    pub parameters: Vec<f64>,
    /// Under the two-component noise model (sandwich).
    pub covariance: DMatrix<f64>,
    /// The naive `s²(JᵀJ)⁻¹`, for comparison.
    pub naive: DMatrix<f64>,
}

/// Upper-triangular inverse of the p×p block of R; `None` if singular.
fn triangular_inverse(r: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let p = r.nrows();
    let scale = (0..p).map(|i| r[(i, i)].abs()).fold(0.0, f64::max);
    if (0..p).any(|i| !(r[(i, i)].abs() > scale * 1e-15)) {
        return None;
    }
    r.solve_upper_triangular(&DMatrix::identity(p, p))
}

/// The sandwich covariance `C = (JᵀJ)⁻¹ JᵀΣJ (JᵀJ)⁻¹` of a least-squares
/// estimate under `Σ = σ_φ² I + q·min(t_i, t_j)` (module docs), for the
/// `k` columns of J given row by row (`row(i, out)`, i < `period_s.len()`),
/// with `white` = σ_φ² and `q` in the squared units of the data; returns
/// C and (JᵀJ)⁻¹. `None` when J is singular.
pub fn sandwich_covariance(
    k: usize,
    period_s: &[f64],
    row: impl Fn(usize, &mut [f64]) + Sync,
    white: f64,
    q: f64,
) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let n = period_s.len();
    // R of J (white noise) and R_w of the random walk's rows, at once.
    let (r, r_walk) = crate::parallel::join(
        || {
            let mut out = vec![0.0; k];
            let mut qr = StreamingQr::new(k);
            for i in 0..n {
                row(i, &mut out);
                qr.push_row(&out);
            }
            qr.finish()
        },
        || {
            // Random walk: rows √T_k c_k with c_k = Σ_{i≥k} J_i.
            let mut out = vec![0.0; k];
            let mut suffix = vec![0.0; k];
            let mut walk = StreamingQr::new(k);
            let mut scaled = vec![0.0; k];
            for i in (0..n).rev() {
                row(i, &mut out);
                let w = period_s[i].sqrt();
                for j in 0..k {
                    suffix[j] += out[j];
                    scaled[j] = w * suffix[j];
                }
                walk.push_row(&scaled);
            }
            walk.finish()
        },
    );
    let r_inv = triangular_inverse(&r)?;
    // (JᵀJ)⁻¹ = R⁻¹R⁻ᵀ;  R⁻¹(R⁻ᵀ M R⁻¹)R⁻ᵀ = HᵀH with H = R_w R⁻¹ R⁻ᵀ.
    let jtj_inv = &r_inv * r_inv.transpose();
    let h = &r_walk * &jtj_inv;
    let covariance = &jtj_inv * white + h.transpose() * &h * q;
    Some((covariance, jtj_inv))
}

/// The sandwich covariance of a 4-term fit for the noise `noise`.
pub fn parameter_covariance(
    fit: &ExpPolyFit,
    t_s: &[f64],
    period_s: &[f64],
    noise: &NoiseModel,
) -> Option<ParameterCovariance> {
    let terms = fit.terms;
    let k = terms.parameters();
    let model = &fit.model;
    let params = model.parameters(terms);
    let poly = k - 2;
    let a = params[k - 1].exp();
    let jacobian = |i: usize, row: &mut [f64]| {
        jacobian_row_at(terms, model.u(t_s[i]), &params[..=poly], a, row);
    };
    let y2 = model.y_scale_arcsec * model.y_scale_arcsec;
    let white = noise.white_angle_noise_arcsec.powi(2) / y2;
    let q = noise.random_walk_arcsec2_per_s / y2;
    let (covariance, jtj_inv) = sandwich_covariance(k, period_s, jacobian, white, q)?;
    let n = t_s.len() as f64;
    let s2 = fit.rss_arcsec2 / y2 / (n - k as f64).max(1.0);
    Some(ParameterCovariance {
        parameters: params,
        naive: &jtj_inv * s2,
        covariance,
    })
}

/// A value with its standard error and 95% interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    pub value: f64,
    pub stderr: f64,
    pub ci95: [f64; 2],
}

impl Estimate {
    pub fn symmetric(value: f64, stderr: f64) -> Self {
        Estimate {
            value,
            stderr,
            ci95: [value - Z95 * stderr, value + Z95 * stderr],
        }
    }

    /// (value − truth) in units of the interval's half-width towards
    /// `truth` over 1.96: the z of a symmetric interval, `|z| ≤ 1.96` exactly
    /// when the interval covers `truth` whatever its shape.
    pub fn z_of(&self, truth: f64) -> f64 {
        let half = if truth < self.value {
            self.value - self.ci95[0]
        } else {
            self.ci95[1] - self.value
        };
        (self.value - truth) * Z95 / half
    }

    /// Whether `truth` lies in the 95% interval.
    pub fn covers(&self, truth: f64) -> bool {
        self.ci95[0] <= truth && truth <= self.ci95[1]
    }
}

/// Uncertainties of the reported quantities (keys as in the run report).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Uncertainties {
    pub alpha_per_s: Estimate,
    pub thermal_delay_s: Estimate,
    pub dsfc0_ppm: Estimate,
    pub dsfc1_ppm_per_h: Estimate,
    pub dsfc2_ppm: Estimate,
    pub dtheta_arcsec_per_h: Estimate,
}

impl Uncertainties {
    /// The estimate of `term`.
    pub fn of(&self, term: Term) -> &Estimate {
        match term {
            Term::Alpha => &self.alpha_per_s,
            Term::ThermalDelay => &self.thermal_delay_s,
            Term::Dsfc0 => &self.dsfc0_ppm,
            Term::Dsfc1 => &self.dsfc1_ppm_per_h,
            Term::Dsfc2 => &self.dsfc2_ppm,
            Term::Dtheta => &self.dtheta_arcsec_per_h,
        }
    }
}

/// The derived quantities as a function of the scaled parameters.
fn derived(fit: &ExpPolyFit, p: &[f64], rotation_rate_arcsec_s: f64, theta_deg: f64) -> SfcTerms {
    let m = fit.model.with_parameters(fit.terms, p);
    let [_, b1, b2, b3, alpha] = m.paper_coefficients();
    SfcTerms::from_coefficients(b1, b2, b3, alpha, rotation_rate_arcsec_s, theta_deg)
}

fn as_array(t: &SfcTerms) -> [f64; 4] {
    [
        t.dsfc0_ppm,
        t.dsfc1_ppm_per_h,
        t.dsfc2_ppm,
        t.dtheta_arcsec_per_h,
    ]
}

/// Delta-method uncertainties of α, 1/α, ΔSFC0/1/2, dθ from a parameter
/// covariance (`cov` in the fit's scaled units).
pub fn uncertainties(
    fit: &ExpPolyFit,
    cov: &DMatrix<f64>,
    rotation_rate_arcsec_s: f64,
    theta_deg: f64,
) -> Uncertainties {
    let p = fit.model.parameters(fit.terms);
    let k = p.len();
    let center = derived(fit, &p, rotation_rate_arcsec_s, theta_deg);
    // Central-difference gradients of the four linear-scale quantities.
    let mut grad = [[0.0; 5]; 4];
    for j in 0..k {
        let h = 1e-6 * p[j].abs().max(1e-3);
        let mut plus = p.clone();
        let mut minus = p.clone();
        plus[j] += h;
        minus[j] -= h;
        let fp = as_array(&derived(fit, &plus, rotation_rate_arcsec_s, theta_deg));
        let fm = as_array(&derived(fit, &minus, rotation_rate_arcsec_s, theta_deg));
        for q in 0..4 {
            grad[q][j] = (fp[q] - fm[q]) / (2.0 * h);
        }
    }
    let variance = |g: &[f64; 5]| -> f64 {
        let mut v = 0.0;
        for a in 0..k {
            for b in 0..k {
                v += g[a] * cov[(a, b)] * g[b];
            }
        }
        v.max(0.0)
    };
    let values = as_array(&center);
    let sym: Vec<Estimate> = (0..4)
        .map(|q| Estimate::symmetric(values[q], variance(&grad[q]).sqrt()))
        .collect();
    // ln α = ln a − ln h: its standard error is that of the last parameter.
    let se_ln_alpha = cov[(k - 1, k - 1)].max(0.0).sqrt();
    let alpha = center.alpha_per_s;
    let (lo, hi) = (
        alpha * (-Z95 * se_ln_alpha).exp(),
        alpha * (Z95 * se_ln_alpha).exp(),
    );
    Uncertainties {
        alpha_per_s: Estimate {
            value: alpha,
            stderr: alpha * se_ln_alpha,
            ci95: [lo, hi],
        },
        thermal_delay_s: Estimate {
            value: 1.0 / alpha,
            stderr: se_ln_alpha / alpha,
            ci95: [1.0 / hi, 1.0 / lo],
        },
        dsfc0_ppm: sym[0],
        dsfc1_ppm_per_h: sym[1],
        dsfc2_ppm: sym[2],
        dtheta_arcsec_per_h: sym[3],
    }
}

/// A verdict on one term.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TermVerdict {
    /// Wald statistic z = estimate / standard error (for the maximum-
    /// likelihood estimate: the signed root of the likelihood ratio).
    pub z: f64,
    pub threshold: f64,
    pub supported: bool,
    pub message: String,
    /// The likelihood-ratio test's p-value (maximum-likelihood estimate only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub p_value: Option<f64>,
}

/// Verdicts on b2 (Fig. 3b's question) and on the exponential term.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TermVerdicts {
    pub quadratic: TermVerdict,
    pub exponential: TermVerdict,
    pub alpha_identifiable: bool,
    pub alpha_message: String,
}

/// Fraction of the run below which a time constant that is not
/// identifiable counts as short: the exponential is gone within the first
/// part of the run and leaves b1 and b2 to the polynomial.
pub const SHORT_TIME_CONSTANT_FRACTION: f64 = 0.1;

/// The longest time constant a run allows (s): the larger of the estimate
/// and the upper end of its 95% interval (an estimate of 40 s whose
/// interval reaches 3·10⁵ s allows a long one).
pub fn longest_thermal_delay_s(thermal_delay_s: f64, u: Option<&Uncertainties>) -> f64 {
    match u.map(|u| u.thermal_delay_s.ci95[1]) {
        Some(upper) if !(upper <= thermal_delay_s) => upper,
        _ => thermal_delay_s,
    }
}

impl TermVerdicts {
    /// Whether the run determines b1 and b2 (ΔSFC0, ΔSFC1, dθ; Eq. 10);
    /// `thermal_delay_s` the longest time constant the run allows
    /// ([`longest_thermal_delay_s`]). Not when α is not identifiable at a
    /// long time constant: then
    /// `b3·e^(−αt) ≈ b3 − αb3·t + ½α²b3·t²` trades off against b1 and b2,
    /// and their values are whatever the exponential left (a run with no
    /// scale-factor change at all gave ΔSFC0 = −297 ± 673 907 ppm).
    pub fn polynomial_identified(&self, thermal_delay_s: f64, duration_s: f64) -> bool {
        self.alpha_identifiable || thermal_delay_s < SHORT_TIME_CONSTANT_FRACTION * duration_s
    }

    /// Whether the run determines the reported quantity `key` (a key of
    /// [`Uncertainties`]): α, 1/α and ΔSFC2 need an identifiable α, the
    /// others [`TermVerdicts::polynomial_identified`].
    /// Whether a run with these verdicts (none: it does) identifies `key`,
    /// at the longest time constant its interval of 1/α allows: the one
    /// rule of [`crate::report::RunReport::identifies`] and
    /// [`crate::analysis::RunAnalysis::identifies`].
    pub fn run_identifies(
        verdicts: Option<&TermVerdicts>,
        key: &str,
        thermal_delay_s: f64,
        uncertainty: Option<&Uncertainties>,
        duration_s: f64,
    ) -> bool {
        verdicts.is_none_or(|v| {
            let tau = longest_thermal_delay_s(thermal_delay_s, uncertainty);
            v.identifies(key, tau, duration_s)
        })
    }

    pub fn identifies(&self, key: &str, thermal_delay_s: f64, duration_s: f64) -> bool {
        match key {
            "alpha_per_s" | "thermal_delay_s" | "dsfc2_ppm" => self.alpha_identifiable,
            _ => self.polynomial_identified(thermal_delay_s, duration_s),
        }
    }

    /// Why b1 and b2 are not identified (see
    /// [`TermVerdicts::polynomial_identified`]).
    pub fn polynomial_message(&self, thermal_delay_s: f64, longest_s: f64) -> String {
        let allowed = if longest_s > thermal_delay_s {
            format!(", and the run allows {} s", sig(longest_s, 3))
        } else {
            String::new()
        };
        format!(
            "not identifiable: α is not (1/α = {} s{allowed}), and at so long a time constant b3·e^(−αt) ≈ b3 − αb3·t + ½α²b3·t² trades off against b1 and b2",
            sig(thermal_delay_s, 3)
        )
    }
}

/// What is wrong with a fit that did not converge to an interior minimum.
pub fn fit_status_problem(status: FitStatus) -> Option<&'static str> {
    match status {
        FitStatus::Converged => None,
        FitStatus::AlphaAtLongestTimeConstant => Some(
            "α not identifiable: the best time constant is the longest searched (the exponential cannot be told from the polynomial in this run)",
        ),
        FitStatus::AlphaAtShortestTimeConstant => {
            Some("α not identifiable: the best time constant is the shortest searched (a few revolutions)")
        }
        FitStatus::IterationLimit => Some("α doubtful: the fit stopped at its iteration limit; treat the numbers as doubtful"),
    }
}

/// Verdicts from the 4-term fit and its uncertainties.
pub fn verdicts(
    fit: &ExpPolyFit,
    cov: &DMatrix<f64>,
    u: &Uncertainties,
    median_period_s: f64,
    duration_s: f64,
) -> TermVerdicts {
    let p = fit.model.parameters(Terms::Four);
    let z_b2 = p[2] / cov[(2, 2)].max(f64::MIN_POSITIVE).sqrt();
    let quadratic_supported = z_b2.abs() > Z95;
    let quadratic = TermVerdict {
        z: z_b2,
        threshold: Z95,
        supported: quadratic_supported,
        message: if quadratic_supported {
            format!("ΔSFC1 term (b2) supported (|z| = {} > {:.2}): keep the 4-term model, as the paper argues from Fig. 3b", crate::format::statistic(z_b2.abs()), Z95)
        } else {
            format!(
                "ΔSFC1 term (b2) not supported by this run (|z| = {} ≤ {:.2})",
                crate::format::statistic(z_b2.abs()),
                Z95
            )
        },
        p_value: None,
    };
    let tau = 1.0 / fit.alpha_per_s;
    let (alpha_identifiable, alpha_message) = match fit.status {
        FitStatus::AlphaAtLongestTimeConstant | FitStatus::AlphaAtShortestTimeConstant => {
            (false, fit_status_problem(fit.status).unwrap_or_default().to_string())
        }
        _ if tau < 3.0 * median_period_s => (false, format!("α not identifiable: 1/α = {} s is shorter than three revolutions", sig(tau, 3))),
        _ if tau > duration_s => (false, format!("α not identifiable: 1/α = {} s is longer than the run ({} s)", sig(tau, 3), sig(duration_s, 3))),
        _ if u.thermal_delay_s.ci95[1] > MAX_TIME_CONSTANT_SPREAD * u.thermal_delay_s.ci95[0] => (
            false,
            format!(
                "α not identifiable: the 95% interval of 1/α ({} … {} s) spans more than a factor {MAX_TIME_CONSTANT_SPREAD}",
                sig(u.thermal_delay_s.ci95[0], 3),
                sig(u.thermal_delay_s.ci95[1], 3)
            ),
        ),
        FitStatus::IterationLimit => (false, fit_status_problem(fit.status).unwrap_or_default().to_string()),
        FitStatus::Converged => (true, format!("α identifiable: 1/α = {} s lies within the run (95% interval {} … {} s)", sig(tau, 4), sig(u.thermal_delay_s.ci95[0], 3), sig(u.thermal_delay_s.ci95[1], 3))),
    };
    let z_exp = if u.dsfc2_ppm.stderr > 0.0 {
        u.dsfc2_ppm.value / u.dsfc2_ppm.stderr
    } else {
        0.0
    };
    let exponential_supported = alpha_identifiable && z_exp.abs() > EXPONENTIAL_Z_THRESHOLD;
    let exponential = TermVerdict {
        z: z_exp,
        threshold: EXPONENTIAL_Z_THRESHOLD,
        supported: exponential_supported,
        message: if exponential_supported {
            format!(
                "ΔSFC2 term (exponential) supported (|z| = {} > {EXPONENTIAL_Z_THRESHOLD})",
                crate::format::statistic(z_exp.abs())
            )
        } else if !alpha_identifiable {
            "ΔSFC2 term (exponential) not supported by this run: α is not identifiable".to_string()
        } else {
            format!(
                "ΔSFC2 term (exponential) not supported by this run (|z| = {} ≤ {EXPONENTIAL_Z_THRESHOLD})",
                crate::format::statistic(z_exp.abs())
            )
        },
        p_value: None,
    };
    TermVerdicts {
        quadratic,
        exponential,
        alpha_identifiable,
        alpha_message,
    }
}

/// Significance of the maximum-likelihood tests of b2 (χ²₁) and of the
/// exponential term (Davies' bound, α searched): 5% and 1%.
pub const ML_B2_P: f64 = 0.05;
pub const ML_EXPONENTIAL_P: f64 = 0.01;

/// The maximum-likelihood estimate with its uncertainties and verdicts.
#[derive(Debug, Clone, PartialEq)]
pub struct MlEstimate {
    pub fit: MlFit,
    pub terms: SfcTerms,
    pub noise: NoiseModel,
    /// `None` when the information matrix is singular.
    pub uncertainty: Option<Uncertainties>,
    pub verdicts: TermVerdicts,
}

/// Two-sided 1% point of the standard normal: the threshold of
/// [`estimator_check`].
pub const ESTIMATOR_CHECK_Z: f64 = 2.575_829_303_548_901;

/// The paper's estimate against the maximum-likelihood one of the same run
/// (a Hausman test). Both estimate the same α and ΔSFC2; where the noise
/// model holds, maximum likelihood is efficient, so the difference of the
/// two has the variance σ²_paper − σ²_ML (Hausman, Econometrica 46, 1978).
/// A difference far beyond it says the paper's standard errors are too
/// small for this run: on runs whose exponential decays early (1/α ≈ 1000
/// s) the least squares of Θ sometimes takes part of the angle random walk
/// for the exponential, lands at a third of the true α and reports an
/// interval that excludes it (docs/METHODS.md, "Two estimators").
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EstimatorCheck {
    /// (ln α̂_paper − ln α̂_ML) / √(σ²_paper − σ²_ML), with the relative
    /// standard errors of α and the difference's variance at least a
    /// quarter of the paper's; `None` where it cannot be formed.
    pub alpha_z: Option<f64>,
    /// (ΔSFC2_paper − ΔSFC2_ML) / √(σ²_paper − σ²_ML), likewise.
    pub dsfc2_z: Option<f64>,
    /// |z| above which the estimates disagree ([`ESTIMATOR_CHECK_Z`]).
    pub threshold_z: f64,
    /// A sentence when α's or ΔSFC2's |z| exceeds the threshold, or null.
    pub warning: Option<String>,
}

/// The least variance of the estimators' difference, as a fraction of the
/// paper's (see [`estimator_check`]).
const DIFFERENCE_FLOOR: f64 = 0.25;

/// [`EstimatorCheck`] of the paper's uncertainties against the maximum-
/// likelihood ones; `None` where it does not apply: the noise model fails
/// the whiteness test (maximum likelihood is then not the efficient
/// reference), or either estimator calls α not identifiable (its intervals
/// already say so). `ml_reported`: maximum likelihood fills the report.
pub fn estimator_check(
    paper: &Uncertainties,
    paper_verdicts: &TermVerdicts,
    ml: &MlEstimate,
    ml_reported: bool,
) -> Option<EstimatorCheck> {
    let ml_u = ml.uncertainty.as_ref()?;
    if !ml.fit.whiteness.noise_model_holds
        || !paper_verdicts.alpha_identifiable
        || !ml.verdicts.alpha_identifiable
    {
        return None;
    }
    // The difference's variance, at least DIFFERENCE_FLOOR of the paper's:
    // where the paper's estimate is nearly as precise as maximum
    // likelihood's (short runs), σ²_paper − σ²_ML is a small difference of
    // two estimates made at different α̂ and alone would make z large.
    let z = |d: f64, var_paper: f64, var_ml: f64| {
        let v = (var_paper - var_ml).max(DIFFERENCE_FLOOR * var_paper);
        let z = d / v.sqrt();
        (v > 0.0 && z.is_finite()).then_some(z)
    };
    let (pa, ma) = (&paper.alpha_per_s, &ml_u.alpha_per_s);
    let alpha_z = (pa.value > 0.0 && ma.value > 0.0)
        .then(|| {
            z(
                (pa.value / ma.value).ln(),
                (pa.stderr / pa.value).powi(2),
                (ma.stderr / ma.value).powi(2),
            )
        })
        .flatten();
    let (p2, m2) = (&paper.dsfc2_ppm, &ml_u.dsfc2_ppm);
    let dsfc2_z = z(p2.value - m2.value, p2.stderr.powi(2), m2.stderr.powi(2));
    let beyond = |z: Option<f64>| z.is_some_and(|z| z.abs() > ESTIMATOR_CHECK_Z);
    let warning = (beyond(alpha_z) || beyond(dsfc2_z)).then(|| {
        let shown = |name: &str, z: Option<f64>| z.map(|z| format!("{name} z = {}", sig(z, 2)));
        let zs: Vec<String> = [shown("α", alpha_z), shown("ΔSFC2", dsfc2_z)]
            .into_iter()
            .flatten()
            .collect();
        format!(
            "the paper's estimate differs from the maximum-likelihood one by more than the paper's own standard errors allow ({}; |z| > {} fails at 1%, Hausman's test): its intervals of α, 1/α and ΔSFC2 are likely too narrow for this run, where the least squares of Θ may take part of the angle random walk for the exponential; {}",
            zs.join(", "),
            sig(ESTIMATOR_CHECK_Z, 3),
            if ml_reported {
                "the maximum-likelihood estimate reported here is the one to use"
            } else {
                "use the maximum-likelihood estimate (--estimator ml; the page's estimator switch)"
            }
        )
    });
    Some(EstimatorCheck {
        alpha_z,
        dsfc2_z,
        threshold_z: ESTIMATOR_CHECK_Z,
        warning,
    })
}

/// An estimate whose 95% interval is a profile-likelihood interval of a
/// coefficient scaled by `factor` (the delta-method one without it).
fn profiled(value: f64, stderr: f64, coefficient_ci: Option<[f64; 2]>, factor: f64) -> Estimate {
    match coefficient_ci {
        Some([lo, hi]) if (lo * factor).is_finite() && (hi * factor).is_finite() => {
            let (a, b) = (lo * factor, hi * factor);
            Estimate {
                value,
                stderr,
                ci95: holding(value, [a.min(b), a.max(b)]),
            }
        }
        _ => Estimate::symmetric(value, stderr),
    }
}

/// `ci` widened to hold `value`: an interval found on a grid, or at an end
/// of the searched time constants, can miss its own estimate by rounding.
fn holding(value: f64, ci: [f64; 2]) -> [f64; 2] {
    if value.is_finite() {
        [ci[0].min(value), ci[1].max(value)]
    } else {
        ci
    }
}

/// Eq. (10), intervals and verdicts of a maximum-likelihood fit (see
/// [`crate::ml`]): delta-method standard errors from `(JᵀΣ⁻¹J)⁻¹`, every
/// interval from the profile likelihood (ΔSFC0/1/2 and dθ through
/// [`crate::ml::MlFit::linear_ci95`]; α's and 1/α's (an end open within the
/// search range is put at the range's end), verdicts from the likelihood
/// ratios.
pub fn ml_estimate(
    fit: MlFit,
    rotation_rate_arcsec_s: f64,
    theta_deg: f64,
    median_period_s: f64,
    duration_s: f64,
    time_constant_range_s: (f64, f64),
) -> MlEstimate {
    let terms = SfcTerms::from_coefficients(
        fit.b1_arcsec_per_s,
        fit.b2_arcsec_per_s2,
        fit.b3_arcsec,
        fit.alpha_per_s,
        rotation_rate_arcsec_s,
        theta_deg,
    );
    let noise = NoiseModel {
        white_angle_noise_arcsec: fit.sigma_phi_arcsec,
        random_walk_arcsec2_per_s: fit.q_arcsec2_per_s,
    };
    let (shortest_s, longest_s) = time_constant_range_s;
    let alpha_ci = [
        fit.alpha_ci95_per_s.lower.unwrap_or(1.0 / longest_s),
        fit.alpha_ci95_per_s.upper.unwrap_or(1.0 / shortest_s),
    ];
    let omega = rotation_rate_arcsec_s;
    let per_h = 3600.0;
    let dtheta_per_dsfc1 = ARCSEC_PER_RAD / -theta_deg.to_radians().sin();
    let uncertainty = fit.covariance.map(|_| {
        let se = |g: [f64; 4]| fit.variance_of(g).unwrap_or(f64::NAN).sqrt();
        let alpha_se = se([0.0, 0.0, 0.0, 1.0]);
        Uncertainties {
            alpha_per_s: Estimate {
                value: fit.alpha_per_s,
                stderr: alpha_se,
                ci95: holding(fit.alpha_per_s, alpha_ci),
            },
            thermal_delay_s: Estimate {
                value: 1.0 / fit.alpha_per_s,
                stderr: alpha_se / (fit.alpha_per_s * fit.alpha_per_s),
                ci95: holding(
                    1.0 / fit.alpha_per_s,
                    [1.0 / alpha_ci[1], 1.0 / alpha_ci[0]],
                ),
            },
            dsfc0_ppm: profiled(
                terms.dsfc0_ppm,
                se([1e6 / omega, 0.0, 0.0, 0.0]),
                fit.linear_ci95.b1_arcsec_per_s,
                1e6 / omega,
            ),
            dsfc1_ppm_per_h: profiled(
                terms.dsfc1_ppm_per_h,
                se([0.0, 2.0 * per_h * 1e6 / omega, 0.0, 0.0]),
                fit.linear_ci95.b2_arcsec_per_s2,
                2.0 * per_h * 1e6 / omega,
            ),
            dsfc2_ppm: profiled(
                terms.dsfc2_ppm,
                se([
                    0.0,
                    0.0,
                    -fit.alpha_per_s * 1e6 / omega,
                    -fit.b3_arcsec * 1e6 / omega,
                ]),
                fit.linear_ci95.alpha_b3_arcsec_per_s,
                -1e6 / omega,
            ),
            dtheta_arcsec_per_h: profiled(
                terms.dtheta_arcsec_per_h,
                se([0.0, 2.0 * per_h / omega * dtheta_per_dsfc1, 0.0, 0.0]),
                fit.linear_ci95.b2_arcsec_per_s2,
                2.0 * per_h / omega * dtheta_per_dsfc1,
            ),
        }
    });
    let signed_root =
        |lr: &LikelihoodRatio, sign: f64| sign.signum() * lr.statistic.max(0.0).sqrt();
    let quadratic = match &fit.lr_b2 {
        Some(lr) => {
            let supported = lr.p_value < ML_B2_P;
            TermVerdict {
                z: signed_root(lr, fit.b2_arcsec_per_s2),
                threshold: Z95,
                supported,
                message: if supported {
                    format!(
                        "ΔSFC1 term (b2) supported (likelihood ratio 2Δℓ = {}, p = {} < {ML_B2_P}): keep the 4-term model",
                        crate::format::statistic(lr.statistic),
                        sig(lr.p_value, 2)
                    )
                } else {
                    format!(
                        "ΔSFC1 term (b2) not supported by this run (likelihood ratio 2Δℓ = {}, p = {} ≥ {ML_B2_P})",
                        crate::format::statistic(lr.statistic),
                        sig(lr.p_value, 2)
                    )
                },
                p_value: Some(lr.p_value),
            }
        }
        None => TermVerdict {
            z: 0.0,
            threshold: Z95,
            supported: false,
            message: "ΔSFC1 term (b2) not fitted".to_string(),
            p_value: None,
        },
    };
    let tau = 1.0 / fit.alpha_per_s;
    let tau_ci = [1.0 / alpha_ci[1], 1.0 / alpha_ci[0]];
    let open_ended = fit.alpha_ci95_per_s.lower.is_none() || fit.alpha_ci95_per_s.upper.is_none();
    let (alpha_identifiable, alpha_message) = match fit.status {
        MlStatus::AlphaAtShortestTimeConstant | MlStatus::AlphaAtLongestTimeConstant => (
            false,
            "α not identifiable: the likelihood is highest at the end of the searched time constants".to_string(),
        ),
        _ if tau < 3.0 * median_period_s => (false, format!("α not identifiable: 1/α = {} s is shorter than three revolutions", sig(tau, 3))),
        _ if tau > duration_s => (false, format!("α not identifiable: 1/α = {} s is longer than the run ({} s)", sig(tau, 3), sig(duration_s, 3))),
        _ if open_ended || tau_ci[1] > MAX_TIME_CONSTANT_SPREAD * tau_ci[0] => (
            false,
            format!(
                "α not identifiable: the 95% profile-likelihood interval of 1/α ({} … {} s{}) spans more than a factor {MAX_TIME_CONSTANT_SPREAD}",
                sig(tau_ci[0], 3),
                sig(tau_ci[1], 3),
                if open_ended { ", open at the end of the search range" } else { "" }
            ),
        ),
        MlStatus::Converged => (
            true,
            format!(
                "α identifiable: 1/α = {} s lies within the run (95% profile-likelihood interval {} … {} s)",
                sig(tau, 4),
                sig(tau_ci[0], 3),
                sig(tau_ci[1], 3)
            ),
        ),
    };
    let lr = &fit.lr_exponential;
    let exponential_supported = alpha_identifiable && lr.p_value < ML_EXPONENTIAL_P;
    let exponential = TermVerdict {
        z: signed_root(lr, terms.dsfc2_ppm),
        threshold: EXPONENTIAL_Z_THRESHOLD,
        supported: exponential_supported,
        message: if !alpha_identifiable {
            "ΔSFC2 term (exponential) not supported by this run: α is not identifiable".to_string()
        } else {
            format!(
                "ΔSFC2 term (exponential) {} (likelihood ratio 2Δℓ = {}, p ≤ {} by Davies' bound; threshold {ML_EXPONENTIAL_P})",
                if exponential_supported { "supported" } else { "not supported by this run" },
                crate::format::statistic(lr.statistic),
                sig(lr.p_value, 2)
            )
        },
        p_value: Some(lr.p_value),
    };
    MlEstimate {
        terms,
        noise,
        uncertainty,
        verdicts: TermVerdicts {
            quadratic,
            exponential,
            alpha_identifiable,
            alpha_message,
        },
        fit,
    }
}

/// 1σ of the fitted Θ(t) (arcsec) and of dΘ/dt (arcsec/s) at `t_s`.
pub fn bands_at(fit: &ExpPolyFit, cov: &DMatrix<f64>, t_s: f64) -> (f64, f64) {
    let m = &fit.model;
    let p = m.parameters(Terms::Four);
    let mut g = vec![0.0; 5];
    let u = m.u(t_s);
    jacobian_row(Terms::Four, u, &p[..4], p[4], &mut g);
    let a = m.a;
    let e = (-a * (u + 1.0)).exp();
    let k = m.y_scale_arcsec / m.half_span_s;
    let slope = [
        0.0,
        k,
        2.0 * k * u,
        -k * a * e,
        -k * p[3] * a * e * (1.0 - a * (u + 1.0)),
    ];
    let quad = |v: &[f64]| -> f64 {
        let mut s = 0.0;
        for i in 0..5 {
            for j in 0..5 {
                s += v[i] * cov[(i, j)] * v[j];
            }
        }
        s.max(0.0).sqrt()
    };
    (m.y_scale_arcsec * quad(&g), quad(&slope))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn noise_components_are_recovered() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 20_000;
        let period = vec![1.5; n];
        let (sigma, q) = (0.4, 0.0144);
        let mut walk = 0.0;
        let r: Vec<f64> = (0..n)
            .map(|_| {
                let w: f64 = StandardNormal.sample(&mut rng);
                let v: f64 = StandardNormal.sample(&mut rng);
                walk += (q * 1.5f64).sqrt() * w;
                walk + sigma * v
            })
            .collect();
        let est = estimate_noise(&r, &period);
        assert!(
            (est.white_angle_noise_arcsec / sigma - 1.0).abs() < 0.05,
            "{est:?}"
        );
        assert!(
            (est.random_walk_arcsec2_per_s / q - 1.0).abs() < 0.15,
            "{est:?}"
        );
    }
}
