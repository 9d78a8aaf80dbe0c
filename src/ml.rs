//! Maximum-likelihood estimation of the paper's terms from the increments of
//! the angle-time curve (issue 14; DESIGN.md §3b).
//!
//! # The model
//!
//! The paper fits the angle-time curve Θ(t) (Eq. 6) with
//! `Θ(t) = b0 + b1 t + b2 t² + b3 e^(−αt)` (Eq. 7) by unweighted least
//! squares. Θ is a running sum, so its noise is white angle noise (trigger
//! and read-out jitter of the cumulative pulse counter, variance σ_φ², which
//! does not accumulate) plus an angle random walk (white rate noise, q
//! arcsec²/s, which does). Residuals of Θ are therefore strongly correlated
//! and the unweighted fit throws information away.
//!
//! Here the estimate is built on the increments of the curve,
//! `d_i = Θ_i − Θ_{i−1} = (ω_i − Ω_m)·T_i`, i = 1..n, Θ_0 = 0 at t_0. Eq. (7)
//! gives them exactly, with b0 gone:
//!
//! `d_i = b1·T_i + b2·(t_i² − t_{i−1}²) + b3·(e^(−αt_i) − e^(−αt_{i−1})) + ε_i`
//!
//! and the noise ε is tridiagonal: the white angle error φ_j of trigger j
//! enters d_j with + and d_{j+1} with −, and the random walk adds an
//! independent step of variance q·T_i to each increment, so
//! `Var ε_i = 2σ_φ² + q·T_i`, `Cov(ε_i, ε_{i+1}) = −σ_φ²`, zero beyond.
//!
//! **The first increment.** Θ_0 := 0 is a definition, not a noiseless
//! measurement: Θ_i is the counter read at trigger i minus the counter read
//! at trigger 0, and the read-out at trigger 0 has its own jitter φ_0 like
//! every other (the crate's simulator draws it; a real counter is sampled at
//! the start trigger too). So d_1 = f(t_1) − f(t_0) + φ_1 − φ_0 + w_1 and
//! `Var ε_1 = 2σ_φ² + q·T_1`, the same form as every other increment; φ_0
//! is common to all Θ_i, which is why the paper's b0 can absorb it. (Using
//! σ_φ² + q·T_1 would claim that the counter's first reading is exact.) The
//! random walk, on the other hand, is exactly zero at t_0: Θ is measured
//! from the start. That is why the increments carry slightly more
//! information than Θ with a free b0.
//!
//! # The estimator
//!
//! Write `Σ = σ_φ²·A(ρ)`, ρ = q/σ_φ². Every likelihood evaluation is O(n):
//! the LDLᵀ factorisation of the tridiagonal A is a two-term recurrence
//! (`D_1 = A_11`, `D_i = A_ii − 1/D_{i−1}`), `log det A = Σ ln D_i`, and the
//! columns and data are whitened by one forward sweep (`z_i = x_i +
//! z_{i−1}/D_{i−1}`, `w_i = z_i/√D_i`). For fixed (α, ρ) the b's are
//! generalised least squares, solved by a Givens QR of the whitened columns
//! accumulated row by row (the normal equations are never formed), and σ_φ²
//! profiles out as `RSS_w/n`. Maximum likelihood is then a search in two
//! dimensions, (ln α, ln ρ), done in a bounded number of O(n) passes:
//!
//! 1. the increments are summed in blocks to at most [`AGGREGATED_POINTS`]
//!    (half the block ends geometric from the start, where the exponential
//!    lives, half uniform)
//!    (a block sum is again an increment of Θ, between the blocks' end
//!    times, with exactly the same model and noise form: `Var = 2σ_φ² +
//!    q·ΣT`, neighbours −σ_φ²), and on these a log grid of the time constant
//!    1/α over the search range, ρ profiled at each α by Brent, finds the
//!    best α without any initial guess; Brent refines it;
//! 2. on every increment: successive parabolas in ln ρ at that α (started
//!    from q of the block sums and σ_φ² from the lag moments of all
//!    increments, which the block sums hardly see), then Gauss–Newton steps
//!    in α with the b's profiled (the derivative column is one more column
//!    of the same QR pass); the noise parameters are asymptotically
//!    orthogonal to the mean parameters, so one sweep of each suffices.
//!
//! The time is scaled to s = (t − t_0)/h ∈ [0, 1] (h the run length) and the
//! quadratic column is built from u = 2s − 1 ∈ [−1, 1], so the columns are
//! of comparable size and nearly orthogonal; the paper's b's are mapped back
//! at the end.
//!
//! # What it reports
//!
//! The coefficients, σ_φ and q, the log-likelihood, the covariance of
//! (b1, b2, b3, α) from the Fisher information JᵀΣ⁻¹J at the optimum
//! (J: the three columns and `b3·(t_{i−1}e^(−αt_{i−1}) − t_i e^(−αt_i))`
//! for α), α's 95% interval by profile likelihood (`2(ℓ_max − ℓ_prof(α)) ≤
//! 3.84`, asymmetric, open-ended where it reaches the end of the search
//! range), likelihood-ratio tests of b2 (4-term vs b2 = 0) and of the
//! exponential (vs b3 = 0), and a check of the noise model on the whitened
//! residuals.
//!
//! **Restricted likelihood.** The ML σ̂_φ² = RSS_w/n is biased low by the
//! p = 4 fitted mean parameters, (n − p)/n: for runs of thousands of
//! revolutions that is 0.1 % or less; the covariance uses RSS_w/(n − p).
//! Where the restriction matters is q: the random walk is seen only at the
//! low frequencies, below f ≈ √(qT/σ_φ²)/(2π) cycles per revolution, and the
//! fitted smooth terms take up a few of those degrees of freedom. With n·f
//! of a few dozen (short runs, low ARW) q̂ is biased low by several per
//! cent (measured: −4 % at 5000 revolutions and −8 % at 2000, 0.0005 °/√h);
//! the restricted likelihood of the noise at the ML α (the linear terms
//! integrated out: `−½ log det X_wᵀX_w` more, n − p degrees of freedom,
//! both from the same R) is reported beside it and is within 1–1.5 % there
//! ([`MlFit::q_reml_arcsec2_per_s`]). The likelihood-ratio tests and the
//! profile of α use the ordinary likelihood, as they must (restricted
//! likelihoods of different mean models are not comparable).
//!
//! **Cost.** The coarse search costs a few hundred passes over at most
//! [`AGGREGATED_POINTS`] block sums; the fit on every increment about ten
//! more, and the profile intervals about three a point of their profiles
//! ([`KappaProfile`], [`refine_bound`]). After the first, each pass on every increment
//! is preconditioned by the previous R (see [`pass`]), and passes at an
//! unchanged ρ reuse its LDLᵀ factor.
//!
//! **The model check** has two parts: Ljung–Box on lags 1–10 of the
//! whitened residuals, and the variance of their block sums against χ² at
//! block sizes 4, 16, 64, … (Bonferroni). On simulated 10 000-revolution
//! runs it flags a rate random walk of 1e−3 ″/s/√s, a Gauss–Markov bias
//! instability of 0.02 °/h (300 s) and a rate ramp of 9e−5 ″/s² over the
//! second half, and none of 30 clean runs; smaller unmodelled terms are
//! largely absorbed by b1, b2, the exponential and q̂ and go unseen (a
//! 3e−5 ″/s² late ramp, p ≈ 0.5) — the check is a guard against gross
//! misfit, not a proof of the model.
//!
//! **The mean subtraction.** The pipeline's d_i already have Ω_m·T_i
//! subtracted; T_i is the b1 column, so this only moves b1 (ΔSFC0 is
//! relative to the run's mean) and leaves b2, b3, α, the noise and the
//! likelihood untouched. b1's standard error is that of the un-subtracted
//! slope.
//!
//! # References
//!
//! - Qin, Huang & Wang 2007, Eqs. (6) (Θ), (7) (the model), (10) (ΔSFC0 =
//!   b1/Ω_r, ΔSFC1 = 2b2/Ω_r, ΔSFC2 = −αb3/Ω_r).
//! - Davies, "Hypothesis testing when a nuisance parameter is present only
//!   under the alternative", Biometrika 74 (1987) 33–43: the p-value of the
//!   exponential term, whose α does not exist when b3 = 0.
//! - Ljung & Box, Biometrika 65 (1978) 297–303: the portmanteau test.

// `!(x > 0.0)` is meant: it refuses NaN too. Index loops mirror the
// formulas of the small triangular algebra.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

mod held;

use crate::optimize::{brent_minimize, Tolerance};
pub use held::{HeldFit, Refused, HELD_OUTLIER_SIGMA};
use serde::Serialize;
use std::fmt;

/// Most points of the coarse search (block sums of the increments).
pub const AGGREGATED_POINTS: usize = 2000;
/// Grid points per decade of time constant in the coarse search.
const GRID_PER_DECADE: f64 = 6.0;
/// Grid points per decade for the exponential test's Davies bound.
const DAVIES_GRID_PER_DECADE: f64 = 24.0;
/// Range of κ = ρ·T̄ = q·T̄/σ_φ² (ARW variance per revolution over the
/// white angle variance), dimensionless.
const KAPPA_MIN: f64 = 1e-9;
const KAPPA_MAX: f64 = 1e9;
/// Fewest revolutions accepted.
pub const MIN_REVOLUTIONS: usize = 16;
/// χ²₁ 95% point: the profile-likelihood threshold.
const CHI2_1_95: f64 = 3.841_458_820_694_124;
/// Up to this many revolutions the profiles of α and of the linear
/// quantities re-maximise ρ at every α; above, ρ is held at ρ̂ (the error
/// is O(1/n) in 2Δℓ, see [`MlFit`]).
pub const EXACT_PROFILE_MAX_POINTS: usize = 50_000;
/// Lags of the Ljung–Box test.
pub const LJUNG_BOX_LAGS: usize = 10;
/// Longest series whose LDLᵀ factor is kept between passes ([`Ldl`], 8
/// bytes an increment); longer ones redo its recurrence in every pass,
/// which costs little beside the row's exponential and keeps a million-row
/// fit within the analysis's own columns.
const LDL_CACHE_MAX_POINTS: usize = 250_000;
/// Significance below which the noise model is declared not to hold.
pub const NOISE_MODEL_ALPHA: f64 = 0.01;

/// Which form of Eq. (7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MlModel {
    /// `b1 t + b2 t² + b3 e^(−αt)` (Fig. 3a), in the increments.
    FourTerm,
    /// `b1 t + b3 e^(−αt)`, b2 = 0 (Fig. 3b).
    ThreeTerm,
}

/// Why no estimate could be made.
#[derive(Debug, Clone, PartialEq)]
pub enum MlError {
    TooFewPoints {
        points: usize,
        needed: usize,
    },
    LengthMismatch {
        time: usize,
        period: usize,
        increment: usize,
    },
    /// A value (0-based row) is NaN or infinite.
    NotFinite {
        row: usize,
    },
    /// A period (0-based row) is not positive.
    NonPositivePeriod {
        row: usize,
    },
    /// The time stamps do not increase at this row (0-based).
    TimeNotIncreasing {
        row: usize,
    },
    /// The time-constant range is not 0 < shortest < longest.
    InvalidRange,
    /// Every increment is zero, or the model fits them exactly: no noise to
    /// estimate.
    NoVariation,
    /// Invalid noise or parameters given to [`cramer_rao_bound`].
    InvalidParameters,
}

impl fmt::Display for MlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MlError::TooFewPoints { points, needed } => {
                write!(f, "{points} revolutions; the maximum-likelihood fit needs at least {needed}")
            }
            MlError::LengthMismatch { time, period, increment } => write!(
                f,
                "series of different lengths: {time} times, {period} periods, {increment} increments"
            ),
            MlError::NotFinite { row } => write!(f, "row {}: a value is not a finite number", row + 1),
            MlError::NonPositivePeriod { row } => write!(f, "row {}: the period is not positive", row + 1),
            MlError::TimeNotIncreasing { row } => {
                write!(f, "row {}: the time does not increase", row + 1)
            }
            MlError::InvalidRange => write!(f, "the time-constant range is not 0 < shortest < longest"),
            MlError::NoVariation => write!(f, "no noise left to estimate: the increments are constant or fit exactly"),
            MlError::InvalidParameters => write!(f, "invalid noise or parameters"),
        }
    }
}

impl std::error::Error for MlError {}

/// The mean parameters of Eq. (7) in the increments (b0 drops out).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MlParameters {
    pub b1_arcsec_per_s: f64,
    pub b2_arcsec_per_s2: f64,
    pub b3_arcsec: f64,
    pub alpha_per_s: f64,
}

/// How the search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MlStatus {
    /// An interior maximum in α.
    Converged,
    /// The best time constant is the shortest searched: α is not identifiable.
    AlphaAtShortestTimeConstant,
    /// The best time constant is the longest searched: the exponential is
    /// indistinguishable from the polynomial; α is not identifiable.
    AlphaAtLongestTimeConstant,
}

/// A 95% profile-likelihood interval; `None` where it reaches the end of the
/// search range (unbounded on that side).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProfileInterval {
    pub lower: Option<f64>,
    pub upper: Option<f64>,
}

/// Profile-likelihood intervals of the quantities that are linear in the
/// data at fixed α (see [`MlFit::linear_ci95`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinearIntervals {
    pub b1_arcsec_per_s: Option<[f64; 2]>,
    pub b2_arcsec_per_s2: Option<[f64; 2]>,
    pub alpha_b3_arcsec_per_s: Option<[f64; 2]>,
}

/// A likelihood-ratio test of a nested model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LikelihoodRatio {
    /// 2(ℓ_model − ℓ_nested), ≥ 0.
    pub statistic: f64,
    /// P(statistic ≥ observed | nested model).
    pub p_value: f64,
    /// Log-likelihood of the nested model.
    pub nested_log_likelihood: f64,
}

/// The check of the noise model on the whitened residuals
/// `e = L⁻¹(d − Xb̂)/σ̂`, which are white N(0, 1) when the model holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Whiteness {
    /// Ljung–Box Q over lags 1..=`ljung_box_lags`.
    pub ljung_box_statistic: f64,
    pub ljung_box_lags: usize,
    pub ljung_box_p_value: f64,
    /// Low-frequency test: for block sizes B = 4, 16, 64, … (at least four
    /// blocks) the sum over
    /// blocks of (block sum)²/B is χ² with one degree of freedom per block;
    /// excess at large B is the signature of bias instability, a rate random
    /// walk or an unmodelled ramp. Bonferroni over the block sizes.
    pub low_frequency_p_value: f64,
    /// Block size with the smallest p-value, and the ratio of the observed
    /// to the expected variance of its block means.
    pub worst_block_size: usize,
    pub worst_block_variance_ratio: f64,
    /// Both tests together (Bonferroni).
    pub p_value: f64,
    /// `p_value ≥ NOISE_MODEL_ALPHA`: when false, the ML intervals are
    /// over-confident and not to be trusted.
    pub noise_model_holds: bool,
}

/// A maximum-likelihood fit of the increments.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MlFit {
    pub model: MlModel,
    pub revolutions: usize,
    pub b1_arcsec_per_s: f64,
    /// 0 for the three-term model.
    pub b2_arcsec_per_s2: f64,
    pub b3_arcsec: f64,
    pub alpha_per_s: f64,
    /// White angle noise per trigger, ML (arcsec).
    pub sigma_phi_arcsec: f64,
    /// The same, restricted (REML at the ML α): RSS_w/(n − p).
    pub sigma_phi_reml_arcsec: f64,
    /// Angle random walk, ML (arcsec²/s); ARW in deg/√h is √q/60.
    pub q_arcsec2_per_s: f64,
    /// The random walk by restricted likelihood at the ML α: less biased
    /// than q̂ on short or low-ARW runs (mean q̂/q over 100 simulated runs
    /// at 0.0005 °/√h: ML 0.963 and 0.917, REML 0.990 and 0.987 on 5000
    /// and 2000 revolutions; both within 1 % on 10 000 at 0.002 °/√h).
    pub q_reml_arcsec2_per_s: f64,
    pub log_likelihood: f64,
    /// Covariance of (b1, b2, b3, α) from (JᵀΣ⁻¹J)⁻¹ at the optimum, σ_φ²
    /// restricted; `None` when the information matrix is singular (e.g.
    /// b3 = 0). For the three-term model b2's row and column are 0.
    pub covariance: Option<[[f64; 4]; 4]>,
    /// α's 95% interval (1/s) by profile likelihood.
    pub alpha_ci95_per_s: ProfileInterval,
    /// Whether the profiles (of α and of `linear_ci95`) re-maximised ρ at
    /// every α (true up to [`EXACT_PROFILE_MAX_POINTS`] revolutions) or held
    /// it at ρ̂.
    pub profile_exact_in_noise: bool,
    /// 95% profile-likelihood intervals of b1 (arcsec/s), b2 (arcsec/s²)
    /// and α·b3 (arcsec/s; ΔSFC2 = −α·b3/Ω_r), α re-maximised at every
    /// value (see [`linear_profile_intervals`]); `None` for b2 in the
    /// three-term model. They carry α's non-linearity into ΔSFC0/1/2 and
    /// dθ, which the delta method does not.
    pub linear_ci95: LinearIntervals,
    /// 4-term against b2 = 0 (χ²₁); `None` for the three-term model.
    pub lr_b2: Option<LikelihoodRatio>,
    /// Against b3 = 0 (no exponential). α does not exist under the null, so
    /// the p-value is Davies' (1987) upper bound, not χ²₁.
    pub lr_exponential: LikelihoodRatio,
    pub status: MlStatus,
    /// q̂ is at the lower end of its range (no random walk seen) or σ̂_φ at
    /// its lower end (no white angle noise seen).
    pub noise_at_bound: bool,
    pub whiteness: Whiteness,
    /// Likelihood evaluations on every increment (each one O(n) pass).
    pub full_passes: usize,
    /// Evaluations on the block sums of the coarse search.
    pub coarse_passes: usize,
}

impl MlFit {
    /// The fitted mean parameters.
    pub fn parameters(&self) -> MlParameters {
        MlParameters {
            b1_arcsec_per_s: self.b1_arcsec_per_s,
            b2_arcsec_per_s2: self.b2_arcsec_per_s2,
            b3_arcsec: self.b3_arcsec,
            alpha_per_s: self.alpha_per_s,
        }
    }

    /// Standard errors of (b1, b2, b3, α).
    pub fn stderr(&self) -> Option<[f64; 4]> {
        let c = self.covariance?;
        Some([0, 1, 2, 3].map(|k| c[k][k].max(0.0).sqrt()))
    }

    /// Variance of `g·(b1, b2, b3, α)` (the delta method for a derived
    /// quantity with gradient g, e.g. ΔSFC2 ∝ αb3: g = (0, 0, α, b3)).
    pub fn variance_of(&self, g: [f64; 4]) -> Option<f64> {
        let c = self.covariance?;
        let mut v = 0.0;
        for i in 0..4 {
            for j in 0..4 {
                v += g[i] * c[i][j] * g[j];
            }
        }
        Some(v.max(0.0))
    }
}

/// Maximum-likelihood fit of the four-term model (Eq. 7) to the increments.
///
/// Per revolution i = 1..n: end time `time_s[i]` (t_0 = `time_s[0] −
/// period_s[0]`, 0 when the times are the cumulative periods), period T_i,
/// increment d_i = Θ_i − Θ_{i−1} (arcsec). α is searched over time
/// constants 1/α in `tau_range_s` = (shortest, longest), without an initial
/// guess. b1, b2 and b3 are referred to t_0 (the paper's t = 0).
pub fn fit_ml(
    time_s: &[f64],
    period_s: &[f64],
    increment_arcsec: &[f64],
    tau_range_s: (f64, f64),
) -> Result<MlFit, MlError> {
    fit_ml_model(
        MlModel::FourTerm,
        time_s,
        period_s,
        increment_arcsec,
        tau_range_s,
    )
}

/// The same with b2 = 0 (Fig. 3b).
pub fn fit_ml_three_term(
    time_s: &[f64],
    period_s: &[f64],
    increment_arcsec: &[f64],
    tau_range_s: (f64, f64),
) -> Result<MlFit, MlError> {
    fit_ml_model(
        MlModel::ThreeTerm,
        time_s,
        period_s,
        increment_arcsec,
        tau_range_s,
    )
}

/// [`fit_ml`] or [`fit_ml_three_term`] by `model`.
pub fn fit_ml_model(
    model: MlModel,
    time_s: &[f64],
    period_s: &[f64],
    increment_arcsec: &[f64],
    tau_range_s: (f64, f64),
) -> Result<MlFit, MlError> {
    fit_series(
        model,
        &Series::new(time_s, period_s, increment_arcsec, Increments::Given)?,
        tau_range_s,
    )
}

/// [`fit_ml`] from the angle-time curve Θ_i (arcsec) itself: the
/// increments d_i = Θ_i − Θ_{i−1} (Θ_0 = 0) are taken where they are used,
/// bit for bit as the caller would make them, without an array of them.
pub fn fit_ml_of_curve(
    time_s: &[f64],
    period_s: &[f64],
    theta_arcsec: &[f64],
    tau_range_s: (f64, f64),
) -> Result<MlFit, MlError> {
    fit_series(
        MlModel::FourTerm,
        &Series::new(time_s, period_s, theta_arcsec, Increments::CurveDifferences)?,
        tau_range_s,
    )
}

/// [`fit_ml`] from the output rates ω_i (deg/h) the curve Θ sums (Eq. 6):
/// the increments d_i = (ω_i − Ω_m)·T_i (`mean_rate_deg_h` = Ω_m) are made
/// where they are used, without an array of them or of Θ. They are the
/// terms of the curve's running sum, so they differ from Θ's differences
/// ([`fit_ml_of_curve`]) only by the sum's rounding, a few 1e-16 of |Θ|.
pub fn fit_ml_of_rates(
    time_s: &[f64],
    period_s: &[f64],
    rate_deg_h: &[f64],
    mean_rate_deg_h: f64,
    tau_range_s: (f64, f64),
) -> Result<MlFit, MlError> {
    fit_series(
        MlModel::FourTerm,
        &Series::new(
            time_s,
            period_s,
            rate_deg_h,
            Increments::OfRates { mean_rate_deg_h },
        )?,
        tau_range_s,
    )
}

/// How [`refit_ml_of_rates`] searches for α.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefitSearch {
    /// From the previous fit's α and ρ: a few passes on every increment to
    /// the optimum, no coarse search.
    FromPrevious,
    /// Over the whole range of time constants, without a guess, as a first
    /// fit searches.
    Global,
}

/// A fit's search, and whether its likelihood-ratio tests are its own.
#[derive(Clone, Copy)]
enum Search<'f> {
    /// A first fit: the coarse search, and the tests of its own.
    First,
    /// A refit of a run that has grown since `previous`: the tests are
    /// `previous`'s.
    Again {
        previous: &'f MlFit,
        search: RefitSearch,
    },
}

fn fit_series(model: MlModel, series: &Series, tau_range_s: (f64, f64)) -> Result<MlFit, MlError> {
    fit_series_by(model, series, tau_range_s, Search::First)
}

/// [`fit_ml_of_rates`] of a run that has grown since `previous`, a fit of
/// its first revolutions: α searched by `search` (from `previous`'s α and
/// ρ, a few passes instead of the coarse search), then the same profile
/// intervals, noise and model check; the likelihood-ratio tests stay
/// `previous`'s. What `rlg-sfc watch` refits as the run grows
/// ([`crate::watch`]).
pub fn refit_ml_of_rates(
    time_s: &[f64],
    period_s: &[f64],
    rate_deg_h: &[f64],
    mean_rate_deg_h: f64,
    tau_range_s: (f64, f64),
    previous: &MlFit,
    search: RefitSearch,
) -> Result<MlFit, MlError> {
    let model = previous.model;
    let series = Series::new(
        time_s,
        period_s,
        rate_deg_h,
        Increments::OfRates { mean_rate_deg_h },
    )?;
    fit_series_by(
        model,
        &series,
        tau_range_s,
        Search::Again { previous, search },
    )
}

fn fit_series_by(
    model: MlModel,
    series: &Series,
    tau_range_s: (f64, f64),
    search: Search,
) -> Result<MlFit, MlError> {
    let (tau_short_s, tau_long_s) = tau_range_s;
    if !(tau_short_s.is_finite()
        && tau_long_s.is_finite()
        && tau_short_s > 0.0
        && tau_long_s > tau_short_s)
    {
        return Err(MlError::InvalidRange);
    }
    if !(0..series.len()).any(|i| series.d(i) != 0.0) {
        return Err(MlError::NoVariation);
    }
    let range = LnARange {
        lo: (series.h_s / tau_long_s).ln(),
        hi: (series.h_s / tau_short_s).ln(),
    };
    let blocks = match search {
        Search::Again {
            search: RefitSearch::FromPrevious,
            ..
        } => None,
        _ => series.aggregated(AGGREGATED_POINTS),
    };
    let coarse = blocks.as_ref().map(|b| b.series(series));
    let mut counter = Counter::default();
    let mean = match model {
        MlModel::FourTerm => Mean::Four,
        MlModel::ThreeTerm => Mean::Three,
    };

    // The model itself.
    let kappa_start = KappaStart::Moments {
        sigma2_full: moment_sigma2(series),
    };
    let mut warm = Warm::default();
    let best = match search {
        Search::Again {
            previous,
            search: RefitSearch::FromPrevious,
        } => refine_on_every_increment(
            series,
            None,
            mean,
            range,
            start_of(previous, series, range),
            kappa_start,
            &mut counter,
            &mut warm,
        ),
        _ => fit_mean(
            series,
            coarse.as_ref(),
            mean,
            range,
            kappa_start,
            &mut counter,
            &mut warm,
        ),
    };
    let n = series.len();
    let sigma2 = best.eval.rss / n as f64;
    let mean_d2 = (0..n)
        .map(|i| {
            let v = series.d(i);
            v * v
        })
        .sum::<f64>()
        / n as f64;
    if !(sigma2 > 1e-24 * mean_d2) || !best.eval.log_likelihood.is_finite() {
        return Err(MlError::NoVariation);
    }

    // The profile interval of α.
    let exact = n <= EXACT_PROFILE_MAX_POINTS && matches!(search, Search::First);
    // At an end of the range the maximum is not a stationary point; the
    // interval is then open on that side.
    let mut kappa_profile = KappaProfile::new(best.ln_a, best.ln_kappa);
    let alpha_ci = profile_interval(
        series,
        mean,
        &best,
        range,
        exact,
        &mut kappa_profile,
        &mut counter,
        &mut warm,
    );
    let linear_ci95 = linear_profile_intervals(
        series,
        mean,
        &best,
        alpha_ci,
        range,
        exact.then_some(&mut kappa_profile),
        &mut counter,
        &mut warm,
    );

    // Nested models for the likelihood-ratio tests.
    let (lr_b2, lr_exponential) = match search {
        Search::First => likelihood_ratio_tests(
            series,
            coarse.as_ref(),
            mean,
            &best,
            range,
            &mut counter,
            &mut warm,
        ),
        Search::Again { previous, .. } => (previous.lr_b2, previous.lr_exponential),
    };

    // Whiteness of the whitened residuals.
    let whiteness = whiteness_of_fit(
        series,
        mean,
        best.ln_a.exp(),
        best.ln_kappa.exp(),
        &best.eval.beta,
        sigma2,
    );
    counter.full += 1;

    // The restricted (REML) noise at the ML α: the linear terms integrated
    // out, which removes the downward bias of q̂ where few frequencies
    // carry the random walk.
    let noise_reml = restricted_noise(series, mean, &best, &mut counter, &mut warm);

    Ok(assemble(
        model,
        series,
        &best,
        alpha_ci,
        linear_ci95,
        exact,
        lr_b2,
        lr_exponential,
        whiteness,
        noise_reml,
        &counter,
    ))
}

/// The start of a refit [`RefitSearch::FromPrevious`]: `previous`'s α and κ = ρ·T̄ in this
/// series's scaling, inside the searched range, and its status.
fn start_of(previous: &MlFit, series: &Series, range: LnARange) -> (f64, f64, MlStatus) {
    let ln_a = (previous.alpha_per_s * series.h_s)
        .ln()
        .clamp(range.lo, range.hi);
    let sigma2 = previous.sigma_phi_arcsec * previous.sigma_phi_arcsec;
    let ln_kappa = (previous.q_arcsec2_per_s / sigma2 * series.mean_period_s).ln();
    let ln_kappa = if ln_kappa.is_nan() {
        KAPPA_MIN.ln()
    } else {
        ln_kappa.clamp(KAPPA_MIN.ln(), KAPPA_MAX.ln())
    };
    let ln_a = if ln_a.is_nan() { range.lo } else { ln_a };
    (ln_a, ln_kappa, previous.status)
}

/// The likelihood-ratio tests of b2 (4-term against b2 = 0; `None` for the
/// three-term model) and of the exponential (against b3 = 0, Davies'
/// bound).
fn likelihood_ratio_tests(
    series: &Series,
    coarse: Option<&Series>,
    mean: Mean,
    best: &Best,
    range: LnARange,
    counter: &mut Counter,
    warm: &mut Warm,
) -> (Option<LikelihoodRatio>, LikelihoodRatio) {
    let lr_b2 = match mean {
        Mean::Four => {
            let start = KappaStart::Shift {
                full: best.ln_kappa,
                coarse: best.coarse_ln_kappa,
            };
            let nested = fit_mean(series, coarse, Mean::Three, range, start, counter, warm);
            let stat = (2.0 * (best.eval.log_likelihood - nested.eval.log_likelihood)).max(0.0);
            Some(LikelihoodRatio {
                statistic: stat,
                p_value: chi2_sf(stat, 1.0),
                nested_log_likelihood: nested.eval.log_likelihood,
            })
        }
        _ => None,
    };
    let no_exp = mean.without_exponential();
    let nested = fit_noise_only(series, coarse, no_exp, best, counter, warm);
    let stat = (2.0 * (best.eval.log_likelihood - nested.eval.log_likelihood)).max(0.0);
    let davies_length = davies_arc_length(
        coarse.unwrap_or(series),
        no_exp,
        nested.ln_kappa,
        range,
        counter,
    );
    let lr_exponential = LikelihoodRatio {
        statistic: stat,
        p_value: (chi2_sf(stat, 1.0) + davies_length / std::f64::consts::PI * (-0.5 * stat).exp())
            .min(1.0),
        nested_log_likelihood: nested.eval.log_likelihood,
    };

    (lr_b2, lr_exponential)
}

/// σ_φ² and q (arcsec²/s) of the restricted likelihood at the ML α.
fn restricted_noise(
    series: &Series,
    mean: Mean,
    best: &Best,
    counter: &mut Counter,
    warm: &mut Warm,
) -> (f64, f64) {
    let n = series.len();
    // It is within O(p/n) of the ML ρ̂: one parabola through ρ̂ and ρ̂e^(±0.03)
    // (ℓ_R at ρ̂ comes with the ML evaluation), the full search only if the
    // vertex lands farther out.
    let mut calls = 0usize;
    let (a_hat, lk_hat, delta) = (best.ln_a.exp(), best.ln_kappa, 0.03);
    let f0 = best.eval.restricted_log_likelihood;
    let mut at = |lk: f64, warm: &mut Warm| {
        calls += 1;
        evaluate(series, mean, a_hat, lk.exp(), false, Some(warm)).restricted_log_likelihood
    };
    let (fm, fp) = (at(lk_hat - delta, warm), at(lk_hat + delta, warm));
    let curvature = fm - 2.0 * f0 + fp;
    let step = if curvature < 0.0 {
        0.5 * delta * (fm - fp) / curvature
    } else {
        f64::INFINITY
    };
    let ln_kappa_reml = if step.abs() <= 3.0 * delta {
        (lk_hat + step).clamp(KAPPA_MIN.ln(), KAPPA_MAX.ln())
    } else {
        refine_kappa_by(
            series, mean, a_hat, lk_hat, delta, 2e-3, &mut calls, warm, true,
        )
        .0
    };
    let reml = evaluate(
        series,
        mean,
        best.ln_a.exp(),
        ln_kappa_reml.exp(),
        false,
        Some(warm),
    );
    counter.full += calls + 1;
    let sigma2_reml = reml.rss / (n.saturating_sub(mean.parameters())).max(1) as f64;
    (
        sigma2_reml,
        ln_kappa_reml.exp() * sigma2_reml / series.mean_period_s,
    )
}

/// The Cramér–Rao bound `(JᵀΣ⁻¹J)⁻¹` of (b1, b2, b3, α) for the four-term
/// model at `truth`, with the tridiagonal Σ of white angle noise σ_φ
/// (arcsec) and random walk q (arcsec²/s). The noise parameters are
/// orthogonal to the mean parameters in the Fisher information, so this
/// block is the bound whether or not the noise is known.
pub fn cramer_rao_bound(
    time_s: &[f64],
    period_s: &[f64],
    truth: &MlParameters,
    sigma_phi_arcsec: f64,
    q_arcsec2_per_s: f64,
) -> Result<[[f64; 4]; 4], MlError> {
    let zeros = vec![0.0; time_s.len()];
    let series = Series::new(time_s, period_s, &zeros, Increments::Given)?;
    let sigma2 = sigma_phi_arcsec * sigma_phi_arcsec;
    if !(sigma2 > 0.0
        && sigma2.is_finite()
        && q_arcsec2_per_s >= 0.0
        && q_arcsec2_per_s.is_finite())
        || !(truth.alpha_per_s > 0.0
            && truth.alpha_per_s.is_finite()
            && truth.b3_arcsec.is_finite()
            && truth.b3_arcsec != 0.0)
    {
        return Err(MlError::InvalidParameters);
    }
    let kappa = q_arcsec2_per_s * series.mean_period_s / sigma2;
    let a = truth.alpha_per_s * series.h_s;
    let eval = evaluate(&series, Mean::Four, a, kappa, true, None);
    let jac = eval.jacobian_r.ok_or(MlError::InvalidParameters)?;
    covariance_from_r(&jac, Mean::Four, truth.b3_arcsec, sigma2, series.h_s)
        .ok_or(MlError::InvalidParameters)
}

/// The profile log-likelihood of α: ℓ maximised over the b's, σ_φ and q at
/// each given α (1/s), for a figure of the profile or a check of the
/// interval. Each value costs a one-dimensional search over ρ.
pub fn alpha_profile(
    model: MlModel,
    time_s: &[f64],
    period_s: &[f64],
    increment_arcsec: &[f64],
    alpha_per_s: &[f64],
) -> Result<Vec<f64>, MlError> {
    let series = Series::new(time_s, period_s, increment_arcsec, Increments::Given)?;
    if !(0..series.len()).any(|i| series.d(i) != 0.0) {
        return Err(MlError::NoVariation);
    }
    let mean = match model {
        MlModel::FourTerm => Mean::Four,
        MlModel::ThreeTerm => Mean::Three,
    };
    let mut calls = 0;
    Ok(alpha_per_s
        .iter()
        .map(|&alpha| {
            if alpha > 0.0 && alpha.is_finite() {
                profile_kappa(
                    &series,
                    mean,
                    alpha * series.h_s,
                    None,
                    0.0,
                    1e-4,
                    &mut calls,
                )
                .1
            } else {
                f64::NEG_INFINITY
            }
        })
        .collect())
}

// ---------------------------------------------------------------------------
// Data

/// The increments in scaled time, and the block sums of the coarse search.
/// The full series borrows the caller's columns and scales them where they
/// are used (a million-row run keeps no scaled copies).
struct Series<'a> {
    /// t_i (s), or for block sums s_i itself (`origin` 0, `unit` 1).
    time: &'a [f64],
    /// T_i (s), or for block sums their sum over h.
    period: &'a [f64],
    /// The caller's increments, their block sums, the curve Θ whose
    /// differences they are, or the rates they are made of (`kind`).
    d: &'a [f64],
    kind: Increments,
    /// s_i = (time_i − origin)/unit, x1_i = period_i/unit.
    origin: f64,
    unit: f64,
    h_s: f64,
    t0_s: f64,
    /// T̄ (s) of the full series: κ = ρ·T̄.
    mean_period_s: f64,
}

/// The owned columns of block sums, which a coarse [`Series`] borrows.
struct Blocks {
    s: Vec<f64>,
    x1: Vec<f64>,
    d: Vec<f64>,
}

impl Blocks {
    fn series<'b>(&'b self, full: &Series) -> Series<'b> {
        Series {
            time: &self.s,
            period: &self.x1,
            d: &self.d,
            kind: Increments::Given,
            origin: 0.0,
            unit: 1.0,
            h_s: full.h_s,
            t0_s: full.t0_s,
            mean_period_s: full.mean_period_s,
        }
    }
}

/// What the values of a [`Series`] are.
#[derive(Clone, Copy, PartialEq)]
enum Increments {
    /// The increments d_i themselves.
    Given,
    /// The curve Θ_i: d_i = Θ_i − Θ_{i−1} (Θ_{−1} = 0).
    CurveDifferences,
    /// The output rates ω_i (deg/h): d_i = (ω_i − Ω_m)·T_i, the terms the
    /// curve of Eq. (6) sums.
    OfRates { mean_rate_deg_h: f64 },
}

impl<'a> Series<'a> {
    /// The series of the increments that `values` are or give (`kind`).
    fn new(
        time_s: &'a [f64],
        period_s: &'a [f64],
        values: &'a [f64],
        kind: Increments,
    ) -> Result<Series<'a>, MlError> {
        let n = time_s.len();
        if period_s.len() != n || values.len() != n {
            return Err(MlError::LengthMismatch {
                time: n,
                period: period_s.len(),
                increment: values.len(),
            });
        }
        if n < MIN_REVOLUTIONS {
            return Err(MlError::TooFewPoints {
                points: n,
                needed: MIN_REVOLUTIONS,
            });
        }
        for i in 0..n {
            if !(time_s[i].is_finite() && period_s[i].is_finite() && values[i].is_finite()) {
                return Err(MlError::NotFinite { row: i });
            }
            if !(period_s[i] > 0.0) {
                return Err(MlError::NonPositivePeriod { row: i });
            }
            if i > 0 && !(time_s[i] > time_s[i - 1]) {
                return Err(MlError::TimeNotIncreasing { row: i });
            }
        }
        let t0_s = time_s[0] - period_s[0];
        let h_s = time_s[n - 1] - t0_s;
        let total_period_s: f64 = period_s.iter().sum();
        if !(h_s > 0.0 && h_s.is_finite() && total_period_s.is_finite()) {
            return Err(MlError::TimeNotIncreasing { row: 0 });
        }
        let series = Series {
            time: time_s,
            period: period_s,
            d: values,
            kind,
            origin: t0_s,
            unit: h_s,
            h_s,
            t0_s,
            mean_period_s: total_period_s / n as f64,
        };
        // Differences and products of finite values can still overflow.
        if kind != Increments::Given {
            if let Some(row) = (0..n).find(|&i| !series.d(i).is_finite()) {
                return Err(MlError::NotFinite { row });
            }
        }
        Ok(series)
    }

    fn len(&self) -> usize {
        self.d.len()
    }

    /// s_i = (t_i − t_0)/h ∈ (0, 1], end of increment i (s_0 = 0).
    #[inline(always)]
    fn s(&self, i: usize) -> f64 {
        (self.time[i] - self.origin) / self.unit
    }

    /// T_i/h: the b1 column.
    #[inline(always)]
    fn x1(&self, i: usize) -> f64 {
        self.period[i] / self.unit
    }

    /// d_i (arcsec).
    #[inline(always)]
    fn d(&self, i: usize) -> f64 {
        match self.kind {
            Increments::Given => self.d[i],
            Increments::CurveDifferences => {
                let previous = if i == 0 { 0.0 } else { self.d[i - 1] };
                self.d[i] - previous
            }
            Increments::OfRates { mean_rate_deg_h } => {
                (self.d[i] - mean_rate_deg_h) * self.period[i]
            }
        }
    }

    /// Block sums to at most `target` points; `None` when the series is
    /// short enough already. Half the block ends are spaced geometrically
    /// from the first revolution (the exponential lives at the start: a
    /// time constant of a few revolutions stays resolved), half uniformly.
    /// Any partition keeps the model and the noise form exact.
    fn aggregated(&self, target: usize) -> Option<Blocks> {
        let n = self.len();
        let half = (target / 2).max(1);
        if n <= target + target / 2 {
            return None;
        }
        let nf = n as f64;
        let mut ends: Vec<usize> = (1..=half)
            .map(|j| (nf.powf(j as f64 / half as f64).round() as usize).clamp(1, n))
            .chain((1..=half).map(|j| n.saturating_mul(j).div_ceil(half).min(n)))
            .collect();
        ends.sort_unstable();
        ends.dedup();
        let mut s = Vec::with_capacity(ends.len());
        let mut x1 = Vec::with_capacity(ends.len());
        let mut d = Vec::with_capacity(ends.len());
        let mut begin = 0usize;
        for &end in &ends {
            let end = end.min(n);
            if end <= begin {
                continue;
            }
            s.push(self.s(end - 1));
            x1.push((begin..end).map(|i| self.x1(i)).sum());
            d.push((begin..end).map(|i| self.d(i)).sum());
            begin = end;
        }
        Some(Blocks { s, x1, d })
    }
}

/// Which columns the mean has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mean {
    /// X1, X2, X3.
    Four,
    /// X1, X3.
    Three,
    /// X1, X2 (b3 = 0 in the four-term model).
    Quadratic,
    /// X1 (b3 = 0 in the three-term model).
    Linear,
}

impl Mean {
    fn without_exponential(self) -> Mean {
        match self {
            Mean::Four | Mean::Quadratic => Mean::Quadratic,
            Mean::Three | Mean::Linear => Mean::Linear,
        }
    }
    fn has_exponential(self) -> bool {
        matches!(self, Mean::Four | Mean::Three)
    }
    /// Fitted mean parameters including α.
    fn parameters(self) -> usize {
        match self {
            Mean::Four => 4,
            Mean::Three | Mean::Quadratic => 3,
            Mean::Linear => 1,
        }
    }
}

// ---------------------------------------------------------------------------
// One O(n) pass: LDLᵀ, whitening sweep, Givens QR

/// Upper-triangular R of the whitened columns `[X… | d]`, one row at a time.
#[derive(Clone)]
struct Givens<const W: usize> {
    r: [[f64; W]; W],
    /// Σ of the squared last entries (the residual sum of squares).
    rss: f64,
}

impl<const W: usize> Givens<W> {
    fn new() -> Self {
        Givens {
            r: [[0.0; W]; W],
            rss: 0.0,
        }
    }

    #[inline(always)]
    fn push(&mut self, mut w: [f64; W]) {
        // Rotations for the columns; the last (the data) only accumulates
        // its residual square.
        for k in 0..W - 1 {
            let b = w[k];
            if b == 0.0 {
                continue;
            }
            let a = self.r[k][k];
            let rr = (a * a + b * b).sqrt();
            let inv = 1.0 / rr;
            let (c, s) = (a * inv, b * inv);
            self.r[k][k] = rr;
            for j in k + 1..W {
                let rkj = self.r[k][j];
                let wj = w[j];
                self.r[k][j] = c * rkj + s * wj;
                w[j] = c * wj - s * rkj;
            }
        }
        let last = w[W - 1];
        self.rss += last * last;
    }

    /// R with the residual norm in the last diagonal entry.
    fn finish(mut self) -> [[f64; W]; W] {
        self.r[W - 1][W - 1] = self.rss.sqrt();
        self.r
    }
}

/// Whitens rows `row(i)` of `[X… | d]` by the LDLᵀ of A(κ) (diagonal
/// `2 + κ·T_i/T̄`, off-diagonal −1) and accumulates their QR.
/// Returns R and log det A.
///
/// With a previous R (`warm`, from a nearby α or κ of the same model) the
/// rows are first multiplied by P = R_prev⁻¹, which makes the columns
/// nearly orthonormal; the Gram matrix of those is then perfectly
/// conditioned, its Cholesky factor R_u is as accurate as a QR, and
/// R = R_u·R_prev (preconditioned Cholesky-QR: about three times cheaper a
/// row than Givens rotations, which need a square root and a division per
/// column). When the preconditioned columns are not close to orthonormal
/// (a pivot below 1e−6 of its column's norm²) the pass is redone by Givens.
/// Normal equations of the raw columns are never formed.
fn pass<const W: usize, R: FnMut(usize) -> [f64; W]>(
    series: &Series,
    kappa: f64,
    make_row: impl Fn() -> R,
    warm: Option<(&mut Option<[[f64; W]; W]>, &mut Ldl)>,
) -> ([[f64; W]; W], f64) {
    match warm {
        Some((slot, ldl)) => {
            let tried = match slot.as_ref() {
                Some(rp) => invert_upper(rp).and_then(|p| {
                    pass_preconditioned(series, kappa, make_row(), &p, rp, Some(&mut *ldl))
                }),
                None => None,
            };
            let out = match tried {
                Some(out) => out,
                None => pass_givens(series, kappa, make_row(), Some(ldl)),
            };
            *slot = Some(out.0);
            out
        }
        None => pass_givens(series, kappa, make_row(), None),
    }
}

/// The LDLᵀ sweep shared by both accumulations: calls `sink(w)` with each
/// whitened row and returns log det A.
#[inline(always)]
fn sweep<const W: usize>(
    series: &Series,
    kappa: f64,
    mut row: impl FnMut(usize) -> [f64; W],
    mut sink: impl FnMut(usize, [f64; W]),
    ldl: Option<&mut Ldl>,
) -> f64 {
    let mut z = [0.0f64; W];
    let mut inv_prev = 0.0f64; // 1/D_{i−1}; no coupling before the first
    if let Some(cache) = ldl.filter(|_| series.len() <= LDL_CACHE_MAX_POINTS) {
        if cache.kappa != kappa || cache.inv.len() != series.len() {
            cache.fill(series, kappa);
        }
        for i in 0..series.len() {
            let x = row(i);
            let scale = cache.inv[i].sqrt();
            let mut w = [0.0f64; W];
            for j in 0..W {
                z[j] = x[j] + z[j] * inv_prev;
                w[j] = z[j] * scale;
            }
            sink(i, w);
            inv_prev = cache.inv[i];
        }
        return cache.log_det;
    }
    let c = kappa * series.h_s / series.mean_period_s; // κ·T_i/T̄ = c·x1_i
    let (mut log_det, mut product) = (0.0f64, 1.0f64);
    for i in 0..series.len() {
        let diag = 2.0 + c * series.x1(i);
        let dd = diag - inv_prev; // D_i ≥ 1
        let inv = 1.0 / dd;
        let scale = inv.sqrt();
        let x = row(i);
        let mut w = [0.0f64; W];
        for j in 0..W {
            z[j] = x[j] + z[j] * inv_prev;
            w[j] = z[j] * scale;
        }
        sink(i, w);
        inv_prev = inv;
        if product > 1e200 {
            log_det += product.ln();
            product = 1.0;
        }
        product *= dd;
    }
    log_det + product.ln()
}

/// The LDLᵀ factor of A(κ) on every increment, kept for the passes at the
/// same κ (the Gauss–Newton steps and the profile of α change only α): its
/// recurrence, a division in a chain, is then not redone (up to [`LDL_CACHE_MAX_POINTS`]).
#[derive(Debug, Default, Clone)]
struct Ldl {
    kappa: f64,
    /// 1/D_i (1/√D_i is taken where it is used: a square root costs less
    /// than a second million-row array).
    inv: Vec<f64>,
    log_det: f64,
}

impl Ldl {
    fn fill(&mut self, series: &Series, kappa: f64) {
        let n = series.len();
        let c = kappa * series.h_s / series.mean_period_s;
        self.inv.clear();
        self.inv.reserve(n);
        let mut inv_prev = 0.0f64;
        let (mut log_det, mut product) = (0.0f64, 1.0f64);
        for i in 0..n {
            let dd = 2.0 + c * series.x1(i) - inv_prev;
            let inv = 1.0 / dd;
            self.inv.push(inv);
            inv_prev = inv;
            if product > 1e200 {
                log_det += product.ln();
                product = 1.0;
            }
            product *= dd;
        }
        self.kappa = kappa;
        self.log_det = log_det + product.ln();
    }
}

fn pass_givens<const W: usize>(
    series: &Series,
    kappa: f64,
    row: impl FnMut(usize) -> [f64; W],
    ldl: Option<&mut Ldl>,
) -> ([[f64; W]; W], f64) {
    // Four interleaved accumulators (row i into i mod 4), merged at the
    // end: the QR of stacked rows does not depend on their order, and this
    // breaks the square-root/division latency chain through R's diagonal.
    let mut qr = [
        Givens::<W>::new(),
        Givens::<W>::new(),
        Givens::<W>::new(),
        Givens::<W>::new(),
    ];
    let log_det = sweep(
        series,
        kappa,
        row,
        #[inline(always)]
        |i, w| qr[i & 3].push(w),
        ldl,
    );
    let [mut total, q1, q2, q3] = qr;
    for part in [q1, q2, q3] {
        for row in part.finish() {
            total.push(row);
        }
    }
    (total.finish(), log_det)
}

fn pass_preconditioned<const W: usize>(
    series: &Series,
    kappa: f64,
    row: impl FnMut(usize) -> [f64; W],
    p: &[[f64; W]; W],
    r_prev: &[[f64; W]; W],
    ldl: Option<&mut Ldl>,
) -> Option<([[f64; W]; W], f64)> {
    let mut g = [[0.0f64; W]; W];
    let log_det = sweep(
        series,
        kappa,
        row,
        #[inline(always)]
        |_, w| {
            let mut u = [0.0f64; W];
            for j in 0..W {
                let mut acc = 0.0;
                for k in 0..=j {
                    acc += w[k] * p[k][j];
                }
                u[j] = acc;
            }
            for j in 0..W {
                for l in j..W {
                    g[j][l] += u[j] * u[l];
                }
            }
        },
        ldl,
    );
    // Cholesky G = R_uᵀ R_u, refusing a poorly preconditioned column.
    let mut ru = [[0.0f64; W]; W];
    for j in 0..W {
        let mut sjj = g[j][j];
        for row in ru.iter().take(j) {
            sjj -= row[j] * row[j];
        }
        // Also the data column: its residual fraction bounds the relative
        // accuracy of the RSS (ε/1e−6).
        let ok = sjj > 1e-6 * g[j][j];
        if !(ok && sjj.is_finite()) {
            return None;
        }
        let rjj = sjj.sqrt();
        ru[j][j] = rjj;
        for l in j + 1..W {
            let mut sjl = g[j][l];
            for row in ru.iter().take(j) {
                sjl -= row[j] * row[l];
            }
            ru[j][l] = sjl / rjj;
        }
    }
    // R = R_u · R_prev.
    let mut r = [[0.0f64; W]; W];
    for i in 0..W {
        for j in i..W {
            let mut acc = 0.0;
            for k in i..=j {
                acc += ru[i][k] * r_prev[k][j];
            }
            r[i][j] = acc;
        }
    }
    if r.iter().flatten().all(|v| v.is_finite()) {
        Some((r, log_det))
    } else {
        None
    }
}

/// The inverse of an upper-triangular R; `None` if a pivot is zero.
fn invert_upper<const W: usize>(r: &[[f64; W]; W]) -> Option<[[f64; W]; W]> {
    let mut inv = [[0.0f64; W]; W];
    for col in 0..W {
        for i in (0..=col).rev() {
            let mut s = if i == col { 1.0 } else { 0.0 };
            for j in i + 1..=col {
                s -= r[i][j] * inv[j][col];
            }
            if !(r[i][i] != 0.0 && r[i][i].is_finite()) {
                return None;
            }
            inv[i][col] = s / r[i][i];
        }
    }
    Some(inv)
}

impl Warm {
    /// Takes the R factors `other` has where this has none.
    fn seed(&mut self, other: &Warm) {
        self.four = self.four.or(other.four);
        self.three = self.three.or(other.three);
        self.quadratic = self.quadratic.or(other.quadratic);
        self.linear = self.linear.or(other.linear);
    }
}

/// Previous R factors of each model on every increment, the
/// preconditioners of [`pass`].
#[derive(Debug, Default, Clone)]
struct Warm {
    four: Option<[[f64; 5]; 5]>,
    three: Option<[[f64; 4]; 4]>,
    quadratic: Option<[[f64; 3]; 3]>,
    linear: Option<[[f64; 2]; 2]>,
    ldl: Ldl,
}

/// The exponential columns at scaled rate a: X3_i = e^(−a s_i) − e^(−a s_{i−1})
/// and its derivative ∂X3/∂a = s_{i−1}e^(−a s_{i−1}) − s_i e^(−a s_i).
struct ExpColumns {
    a: f64,
    e_prev: f64,
    s_prev: f64,
}

impl ExpColumns {
    fn new(a: f64) -> Self {
        ExpColumns {
            a,
            e_prev: 1.0,
            s_prev: 0.0,
        }
    }
    #[inline(always)]
    fn next(&mut self, s: f64) -> (f64, f64) {
        let e = crate::exp::exp(-self.a * s);
        let x3 = e - self.e_prev;
        let dx3 = self.s_prev * self.e_prev - s * e;
        self.e_prev = e;
        self.s_prev = s;
        (x3, dx3)
    }
}

/// s_i of rows taken in order, each computed a row ahead: its division
/// then overlaps the previous row's work instead of delaying the row's
/// exponential (out of order it is computed where it is asked for).
struct ScaledTime<'s, 'a> {
    series: &'s Series<'a>,
    next_row: usize,
    next: f64,
}

impl<'s, 'a> ScaledTime<'s, 'a> {
    fn new(series: &'s Series<'a>) -> Self {
        ScaledTime {
            series,
            next_row: 0,
            next: series.s(0),
        }
    }

    #[inline(always)]
    fn at(&mut self, i: usize) -> f64 {
        let s = if i == self.next_row {
            self.next
        } else {
            self.series.s(i)
        };
        self.next_row = i + 1;
        if self.next_row < self.series.len() {
            self.next = self.series.s(self.next_row);
        }
        s
    }
}

/// The quadratic column X2_i = u_i² − u_{i−1}², u = 2s − 1.
#[derive(Clone)]
struct QuadColumn {
    u_prev: f64,
}

impl QuadColumn {
    fn new() -> Self {
        QuadColumn { u_prev: -1.0 }
    }
    #[inline(always)]
    fn next(&mut self, s: f64) -> f64 {
        let u = 2.0 * s - 1.0;
        let x2 = (u - self.u_prev) * (u + self.u_prev);
        self.u_prev = u;
        x2
    }
}

/// One likelihood evaluation at (a, κ), the b's profiled by GLS.
#[derive(Debug, Clone)]
struct Eval {
    log_likelihood: f64,
    /// The restricted log-likelihood of the noise at this α (see [`finish`]).
    restricted_log_likelihood: f64,
    /// Whitened residual sum of squares (σ_φ² = rss/n).
    rss: f64,
    /// Scaled coefficients (β1, β2, β3) of X1, X2, X3 (0 where absent).
    beta: [f64; 3],
    /// R of the whitened Jacobian columns in the order (X1, X2, X3, ∂X3/∂a)
    /// (a 4×4 block; b2's row/column zero for the three-term model), when
    /// asked for.
    jacobian_r: Option<[[f64; 4]; 4]>,
    /// Gauss–Newton step in a, when asked for.
    gn_step_a: f64,
}

/// Back substitution R x = z over the leading `p` rows; zero pivots
/// (relative to the largest) give 0.
fn solve_upper<const W: usize>(r: &[[f64; W]; W], p: usize, rhs_col: usize) -> [f64; W] {
    let scale = (0..p).map(|i| r[i][i].abs()).fold(0.0, f64::max);
    let mut x = [0.0f64; W];
    for i in (0..p).rev() {
        let mut s = r[i][rhs_col];
        for j in i + 1..p {
            s -= r[i][j] * x[j];
        }
        let d = r[i][i];
        x[i] = if d.abs() > scale * 1e-13 && d != 0.0 {
            s / d
        } else {
            0.0
        };
    }
    x
}

/// Finishes an evaluation from R (columns: `p` mean columns, optionally the
/// derivative column, then d).
///
/// Also returns the restricted (REML) log-likelihood of the noise at this
/// α, the p linear columns integrated out:
/// `−(n−p)/2·(ln(2π RSS/(n−p)) + 1) − ½ log det A − ½ log det(X_wᵀX_w)`,
/// with `log det(X_wᵀX_w) = 2 Σ ln|R_kk|` from the same R (up to a
/// constant from the column scaling).
fn finish<const W: usize>(
    n: usize,
    r: &[[f64; W]; W],
    p: usize,
    log_det: f64,
) -> (f64, f64, [f64; W], f64) {
    let rhs = W - 1;
    let coef = solve_upper(r, p, rhs);
    let rss: f64 = (p..W).map(|k| r[k][rhs] * r[k][rhs]).sum();
    let rss = rss.max(f64::MIN_POSITIVE);
    let nf = n as f64;
    let two_pi = 2.0 * std::f64::consts::PI;
    let ll = -0.5 * nf * ((two_pi * rss / nf).ln() + 1.0) - 0.5 * log_det;
    let dof = (n.saturating_sub(p)).max(1) as f64;
    let log_det_xtx: f64 = (0..p)
        .map(|k| 2.0 * r[k][k].abs().max(f64::MIN_POSITIVE).ln())
        .sum();
    let llr = -0.5 * dof * ((two_pi * rss / dof).ln() + 1.0) - 0.5 * log_det - 0.5 * log_det_xtx;
    let finite_or = |v: f64| if v.is_finite() { v } else { f64::NEG_INFINITY };
    (finite_or(ll), rss, coef, finite_or(llr))
}

/// One evaluation at (a, κ). With `warm` the exponential models always
/// carry the derivative column (one preconditioner a model).
fn evaluate(
    series: &Series,
    mean: Mean,
    a: f64,
    kappa: f64,
    derivative: bool,
    warm: Option<&mut Warm>,
) -> Eval {
    let n = series.len();
    let (x1, d) = (|i: usize| series.x1(i), |i: usize| series.d(i));
    let derivative = derivative || (warm.is_some() && mean.has_exponential());
    let plain = |ll, rss, beta, llr| Eval {
        log_likelihood: ll,
        restricted_log_likelihood: llr,
        rss,
        beta,
        jacobian_r: None,
        gn_step_a: 0.0,
    };
    match (mean, derivative) {
        (Mean::Four, false) => {
            let (r, ld) = pass::<4, _>(
                series,
                kappa,
                || {
                    let (mut ex, mut qc) = (ExpColumns::new(a), QuadColumn::new());
                    let mut s = ScaledTime::new(series);
                    #[inline(always)]
                    move |i| {
                        let s = s.at(i);
                        [x1(i), qc.next(s), ex.next(s).0, d(i)]
                    }
                },
                None,
            );
            let (ll, rss, c, llr) = finish(n, &r, 3, ld);
            plain(ll, rss, [c[0], c[1], c[2]], llr)
        }
        (Mean::Four, true) => {
            let (r, ld) = pass::<5, _>(
                series,
                kappa,
                || {
                    let (mut ex, mut qc) = (ExpColumns::new(a), QuadColumn::new());
                    let mut s = ScaledTime::new(series);
                    #[inline(always)]
                    move |i| {
                        let s = s.at(i);
                        let (x3, dx3) = ex.next(s);
                        [x1(i), qc.next(s), x3, dx3, d(i)]
                    }
                },
                warm.map(|w| (&mut w.four, &mut w.ldl)),
            );
            let (ll, rss, c, llr) = finish(n, &r, 3, ld);
            let full = solve_upper(&r, 4, 4);
            let mut jr = [[0.0; 4]; 4];
            for (i, row) in jr.iter_mut().enumerate() {
                row.copy_from_slice(&r[i][..4]);
            }
            let step = if c[2] != 0.0 { full[3] / c[2] } else { 0.0 };
            Eval {
                log_likelihood: ll,
                restricted_log_likelihood: llr,
                rss,
                beta: [c[0], c[1], c[2]],
                jacobian_r: Some(jr),
                gn_step_a: step,
            }
        }
        (Mean::Three, false) => {
            let (r, ld) = pass::<3, _>(
                series,
                kappa,
                || {
                    let mut ex = ExpColumns::new(a);
                    let mut s = ScaledTime::new(series);
                    #[inline(always)]
                    move |i| [x1(i), ex.next(s.at(i)).0, d(i)]
                },
                None,
            );
            let (ll, rss, c, llr) = finish(n, &r, 2, ld);
            plain(ll, rss, [c[0], 0.0, c[1]], llr)
        }
        (Mean::Three, true) => {
            let (r, ld) = pass::<4, _>(
                series,
                kappa,
                || {
                    let mut ex = ExpColumns::new(a);
                    let mut s = ScaledTime::new(series);
                    #[inline(always)]
                    move |i| {
                        let (x3, dx3) = ex.next(s.at(i));
                        [x1(i), x3, dx3, d(i)]
                    }
                },
                warm.map(|w| (&mut w.three, &mut w.ldl)),
            );
            let (ll, rss, c, llr) = finish(n, &r, 2, ld);
            let full = solve_upper(&r, 3, 3);
            // Embed (X1, X3, ∂X3) into the (X1, X2, X3, ∂X3) order; X2's
            // row and column are left 0 (the caller treats them as fixed).
            let idx = [0usize, 2, 3];
            let mut jr = [[0.0; 4]; 4];
            for (i, &ii) in idx.iter().enumerate() {
                for (j, &jj) in idx.iter().enumerate() {
                    jr[ii][jj] = r[i][j];
                }
            }
            let step = if c[1] != 0.0 { full[2] / c[1] } else { 0.0 };
            Eval {
                log_likelihood: ll,
                restricted_log_likelihood: llr,
                rss,
                beta: [c[0], 0.0, c[1]],
                jacobian_r: Some(jr),
                gn_step_a: step,
            }
        }
        (Mean::Quadratic, _) => {
            let (r, ld) = pass::<3, _>(
                series,
                kappa,
                || {
                    let mut qc = QuadColumn::new();
                    let mut s = ScaledTime::new(series);
                    #[inline(always)]
                    move |i| [x1(i), qc.next(s.at(i)), d(i)]
                },
                warm.map(|w| (&mut w.quadratic, &mut w.ldl)),
            );
            let (ll, rss, c, llr) = finish(n, &r, 2, ld);
            plain(ll, rss, [c[0], c[1], 0.0], llr)
        }
        (Mean::Linear, _) => {
            let (r, ld) = pass::<2, _>(
                series,
                kappa,
                || {
                    #[inline(always)]
                    |i| [x1(i), d(i)]
                },
                warm.map(|w| (&mut w.linear, &mut w.ldl)),
            );
            let (ll, rss, c, llr) = finish(n, &r, 1, ld);
            plain(ll, rss, [c[0], 0.0, 0.0], llr)
        }
    }
}

// ---------------------------------------------------------------------------
// The search

#[derive(Debug, Clone, Copy)]
struct LnARange {
    lo: f64,
    hi: f64,
}

#[derive(Debug, Default)]
struct Counter {
    full: usize,
    coarse: usize,
}

/// Brent's method maximising f on [lo, hi], starting at x0 (clamped).
/// Returns (x, f(x)). `tol` is absolute in x.
fn brent_max(
    f: &mut dyn FnMut(f64) -> f64,
    lo: f64,
    hi: f64,
    x0: f64,
    tol: f64,
    max_iter: usize,
) -> (f64, f64) {
    let (x, neg) = brent_minimize(
        &mut |x| -f(x),
        lo,
        hi,
        x0,
        Tolerance::absolute(tol),
        max_iter,
    );
    (x, -neg)
}

/// Successive parabolic interpolation maximising f near x0 (first points
/// x0 ± δ), expanding outwards while the maximum is not bracketed; stays in
/// [lo, hi]. For the smooth, nearly quadratic profile in ln κ from a good
/// start this takes 4–5 evaluations where Brent takes 8–10.
fn parabolic_max(
    f: &mut dyn FnMut(f64) -> f64,
    x0: f64,
    delta: f64,
    lo: f64,
    hi: f64,
    tol: f64,
) -> (f64, f64) {
    let x0 = x0.clamp(lo, hi);
    let mut pts: Vec<(f64, f64)> = Vec::with_capacity(8);
    for x in [x0 - delta, x0, x0 + delta] {
        let x = x.clamp(lo, hi);
        if pts.iter().all(|p| p.0 != x) {
            pts.push((x, f(x)));
        }
    }
    let best_of = |pts: &[(f64, f64)]| {
        pts.iter()
            .copied()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((x0, f64::NEG_INFINITY))
    };
    for _ in 0..40 {
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (bx, bf) = best_of(&pts);
        let k = pts.iter().position(|p| p.0 == bx).unwrap_or(0);
        if pts.len() < 3 {
            return (bx, bf);
        }
        if k == 0 || k == pts.len() - 1 {
            // Not bracketed: step outwards, doubling the spacing.
            let (edge, next) = if k == 0 {
                (pts[0].0, pts[1].0)
            } else {
                (pts[k].0, pts[k - 1].0)
            };
            let x = (edge + 2.0 * (edge - next)).clamp(lo, hi);
            if x == edge {
                return (bx, bf);
            }
            pts.push((x, f(x)));
            continue;
        }
        let (a, fa) = pts[k - 1];
        let (b, fb) = pts[k];
        let (c, fc) = pts[k + 1];
        let num = (b - a) * (b - a) * (fb - fc) - (b - c) * (b - c) * (fb - fa);
        let den = (b - a) * (fb - fc) - (b - c) * (fb - fa);
        let mut x = if den != 0.0 {
            b - 0.5 * num / den
        } else {
            0.5 * (a + c)
        };
        if !(x > a && x < c) {
            x = if b - a > c - b {
                0.5 * (a + b)
            } else {
                0.5 * (b + c)
            };
        }
        if (x - b).abs() < tol || c - a < 2.0 * tol {
            let fx = f(x);
            return if fx > bf { (x, fx) } else { (bx, bf) };
        }
        let fx = f(x);
        pts = vec![(a, fa), (b, fb), (c, fc), (x, fx)];
        // Keep the best point and its neighbours.
        pts.sort_by(|p, q| p.0.total_cmp(&q.0));
        let (bx, _) = best_of(&pts);
        let k = pts.iter().position(|p| p.0 == bx).unwrap_or(0);
        let from = k.saturating_sub(1).min(pts.len().saturating_sub(3));
        pts = pts[from..(from + 3).min(pts.len())].to_vec();
    }
    best_of(&pts)
}

/// ℓ maximised over ln κ at fixed a by [`parabolic_max`] from `start`.
#[allow(clippy::too_many_arguments)]
fn refine_kappa(
    series: &Series,
    mean: Mean,
    a: f64,
    start: f64,
    delta: f64,
    tol: f64,
    calls: &mut usize,
    warm: &mut Warm,
) -> (f64, f64) {
    refine_kappa_by(series, mean, a, start, delta, tol, calls, warm, false)
}

/// [`refine_kappa`] of the likelihood or (`restricted`) of the REML criterion.
#[allow(clippy::too_many_arguments)]
fn refine_kappa_by(
    series: &Series,
    mean: Mean,
    a: f64,
    start: f64,
    delta: f64,
    tol: f64,
    calls: &mut usize,
    warm: &mut Warm,
    restricted: bool,
) -> (f64, f64) {
    let mut f = |lk: f64| {
        *calls += 1;
        let e = evaluate(series, mean, a, lk.exp(), false, Some(&mut *warm));
        if restricted {
            e.restricted_log_likelihood
        } else {
            e.log_likelihood
        }
    };
    parabolic_max(&mut f, start, delta, KAPPA_MIN.ln(), KAPPA_MAX.ln(), tol)
}

/// ρ re-maximised along a profile in α (the profile interval of α and the
/// grid of the linear quantities' intervals): ln κ̂(a) is smooth in ln a,
/// so each point starts from the trend of the nearest points already seen
/// and takes one Newton step in ln κ, its slope from ℓ at the prediction
/// ± [`KAPPA_STEP`], its curvature that of the last point (the curvature
/// changes slowly along a); ℓ and the b's then come from one evaluation at
/// the step's end, and the vertex of the parabola through the three
/// evaluations is evaluated instead where the step missed it by more than
/// [`KAPPA_TOL`]. Three or four passes a point, where successive parabolas
/// took five or more; a step longer than 2·[`KAPPA_STEP`] (a poor
/// prediction) falls back to them.
struct KappaProfile {
    /// (ln a, ln κ̂) of the points so far.
    seen: Vec<(f64, f64)>,
    /// ∂²ℓ/∂(ln κ)² at the last point (negative), when known.
    curvature: Option<f64>,
}

/// The spacing in ln κ of [`KappaProfile`]'s slope (that of the
/// successive parabolas it replaces).
const KAPPA_STEP: f64 = 0.05;
/// How far (in ln κ) [`KappaProfile`]'s step may be from the vertex of the
/// parabola through its three evaluations before the vertex is evaluated.
const KAPPA_TOL: f64 = 1e-5;

impl KappaProfile {
    /// A profile through the maximum (ln â, ln κ̂).
    fn new(ln_a: f64, ln_kappa: f64) -> Self {
        KappaProfile {
            seen: vec![(ln_a, ln_kappa)],
            curvature: None,
        }
    }

    /// ln κ̂ at `ln_a` extrapolated linearly from the two seen points nearest to it.
    fn predict(&self, ln_a: f64) -> f64 {
        let mut near: Vec<(f64, f64)> = self.seen.clone();
        near.sort_by(|p, q| (p.0 - ln_a).abs().total_cmp(&(q.0 - ln_a).abs()));
        match near.as_slice() {
            [] => 0.0,
            [(_, k)] => *k,
            [(x0, k0), (x1, k1), ..] if (x1 - x0).abs() > 1e-12 => {
                k0 + (k1 - k0) * (ln_a - x0) / (x1 - x0)
            }
            [(_, k0), ..] => *k0,
        }
    }

    /// (ln κ̂, the evaluation there) at `ln_a`.
    fn at(
        &mut self,
        series: &Series,
        mean: Mean,
        ln_a: f64,
        calls: &mut usize,
        warm: &mut Warm,
    ) -> (f64, Eval) {
        let (lo, hi) = (KAPPA_MIN.ln(), KAPPA_MAX.ln());
        let a = ln_a.exp();
        let delta = KAPPA_STEP;
        let p = self.predict(ln_a).clamp(lo + delta, hi - delta);
        let f = |lk: f64, calls: &mut usize, warm: &mut Warm| {
            *calls += 1;
            evaluate(series, mean, a, lk.exp(), false, Some(warm))
        };
        let (fm, fp) = (
            f(p - delta, calls, warm).log_likelihood,
            f(p + delta, calls, warm).log_likelihood,
        );
        let curvature = match self.curvature {
            Some(c) => c,
            None => (fp - 2.0 * f(p, calls, warm).log_likelihood + fm) / (delta * delta),
        };
        let step = -0.5 * (fp - fm) / delta / curvature;
        let newton = curvature < 0.0 && step.abs() <= 2.0 * delta;
        let v = if newton {
            (p + step).clamp(lo, hi)
        } else {
            refine_kappa(series, mean, a, p, delta, 1e-3, calls, warm).0
        };
        let mut e = f(v, calls, warm);
        // The parabola through the three points: the next curvature, and
        // the vertex, evaluated where the step missed it by more than
        // KAPPA_TOL (ĉ(α) and RSS move with κ at first order).
        let mut v = v;
        self.curvature = None;
        if newton {
            let (x, y) = ([p - delta, v, p + delta], [fm, e.log_likelihood, fp]);
            let d01 = (y[1] - y[0]) / (x[1] - x[0]);
            let d12 = (y[2] - y[1]) / (x[2] - x[1]);
            let c = 2.0 * (d12 - d01) / (x[2] - x[0]);
            if c.is_finite() && c < 0.0 {
                self.curvature = Some(c);
                let vertex = 0.5 * (x[0] + x[1]) - d01 / c;
                let near = (vertex - p).abs() <= 2.0 * delta;
                if vertex.is_finite() && near && (vertex - v).abs() > KAPPA_TOL {
                    v = vertex.clamp(lo, hi);
                    e = f(v, calls, warm);
                }
            }
        }
        self.seen.push((ln_a, v));
        (v, e)
    }
}

/// max over ln κ of ℓ at fixed a: successive parabolas from `guess` (first
/// spacing `half_width`, at most 0.5), or Brent over the whole range when
/// there is no guess.
fn profile_kappa(
    series: &Series,
    mean: Mean,
    a: f64,
    guess: Option<f64>,
    half_width: f64,
    tol: f64,
    calls: &mut usize,
) -> (f64, f64) {
    let (lo_all, hi_all) = (KAPPA_MIN.ln(), KAPPA_MAX.ln());
    let mut f = |lk: f64| {
        *calls += 1;
        evaluate(series, mean, a, lk.exp(), false, None).log_likelihood
    };
    if let Some(g) = guess {
        // Successive parabolas from the guess (they step outwards, doubling,
        // while the maximum is not bracketed).
        return parabolic_max(&mut f, g, half_width.clamp(0.05, 0.5), lo_all, hi_all, tol);
    }
    brent_max(&mut f, lo_all, hi_all, 0.5 * (lo_all + hi_all), tol, 100)
}

/// The maximum of one mean model.
#[derive(Debug, Clone)]
struct Best {
    ln_a: f64,
    ln_kappa: f64,
    /// ln κ of the coarse search (for the start of nested models).
    coarse_ln_kappa: f64,
    eval: Eval,
    status: MlStatus,
}

/// Where the search on every increment starts in ln κ.
#[derive(Debug, Clone, Copy)]
enum KappaStart {
    /// q from the coarse search, σ_φ² (given) from the moments of all
    /// increments.
    Moments { sigma2_full: f64 },
    /// A nested model: the full model's ln κ shifted by the difference of
    /// the two coarse searches.
    Shift { full: f64, coarse: f64 },
}

/// σ_φ² from the lag structure of the second differences of d, which the
/// smooth terms do not reach: with g_i = d_{i+1} − d_i, E g² = 6σ_φ² + 2qT
/// and E g_i g_{i+1} = −4σ_φ² − qT, so σ_φ² = −(E g² + 2 E g_i g_{i+1})/2.
fn moment_sigma2(series: &Series) -> f64 {
    let n = series.len();
    if n < 3 {
        return 0.0;
    }
    let (mut g0, mut g1) = (0.0f64, 0.0f64);
    let mut w = [0.0, series.d(0), series.d(1)];
    for i in 2..n {
        w = [w[1], w[2], series.d(i)];
        let (ga, gb) = (w[1] - w[0], w[2] - w[1]);
        g0 += ga * ga;
        g1 += ga * gb;
    }
    -(g0 + 2.0 * g1) / (2.0 * (n - 2) as f64)
}

/// Coarse search on the block sums (or the series itself when short), then
/// the refinement on every increment.
fn fit_mean(
    series: &Series,
    coarse: Option<&Series>,
    mean: Mean,
    range: LnARange,
    kappa_start: KappaStart,
    counter: &mut Counter,
    warm: &mut Warm,
) -> Best {
    let (ln_a, ln_kappa, status) = coarse_search(series, coarse, mean, range, counter);
    refine_on_every_increment(
        series,
        coarse,
        mean,
        range,
        (ln_a, ln_kappa, status),
        kappa_start,
        counter,
        warm,
    )
}

/// The best (ln a, ln κ) of a grid over ln a, ρ profiled at each point,
/// refined by Brent between its neighbours: on the block sums, or on the
/// series itself when short.
fn coarse_search(
    series: &Series,
    coarse: Option<&Series>,
    mean: Mean,
    range: LnARange,
    counter: &mut Counter,
) -> (f64, f64, MlStatus) {
    let small = coarse.unwrap_or(series);
    let mut small_calls = 0usize;

    // 1. Grid over ln a, ρ profiled at each point (warm-started).
    let steps = (((range.hi - range.lo) / std::f64::consts::LN_10) * GRID_PER_DECADE)
        .ceil()
        .max(2.0) as usize;
    let grid: Vec<f64> = (0..=steps)
        .map(|k| range.lo + (range.hi - range.lo) * k as f64 / steps as f64)
        .collect();
    let mut guess: Option<f64> = None;
    let mut values = Vec::with_capacity(grid.len());
    for &ln_a in &grid {
        let (lk, ll) = profile_kappa(small, mean, ln_a.exp(), guess, 2.3, 0.05, &mut small_calls);
        guess = Some(lk);
        values.push((ll, lk));
    }
    let best_k = values
        .iter()
        .enumerate()
        .max_by(|x, y| x.1 .0.total_cmp(&y.1 .0))
        .map(|(k, _)| k)
        .unwrap_or(0);
    let status = if best_k == 0 {
        MlStatus::AlphaAtLongestTimeConstant
    } else if best_k == steps {
        MlStatus::AlphaAtShortestTimeConstant
    } else {
        MlStatus::Converged
    };
    let (mut ln_a, mut ln_kappa) = (grid[best_k], values[best_k].1);

    // 2. Brent on ln a between the neighbours, ρ profiled.
    if status == MlStatus::Converged {
        let kappa_guess = ln_kappa;
        let mut inner_kappa = kappa_guess;
        let mut f = |x: f64| {
            let (lk, ll) = profile_kappa(
                small,
                mean,
                x.exp(),
                Some(kappa_guess),
                1.5,
                0.01,
                &mut small_calls,
            );
            inner_kappa = lk;
            ll
        };
        let (x, _) = brent_max(
            &mut f,
            grid[best_k - 1],
            grid[best_k + 1],
            grid[best_k],
            1e-4,
            60,
        );
        ln_a = x;
        let (lk, _) = profile_kappa(
            small,
            mean,
            x.exp(),
            Some(inner_kappa),
            1.5,
            0.01,
            &mut small_calls,
        );
        ln_kappa = lk;
    }
    counter.coarse += if coarse.is_some() { small_calls } else { 0 };
    counter.full += if coarse.is_some() { 0 } else { small_calls };
    (ln_a, ln_kappa, status)
}

/// From a start (ln a, ln κ, status), of the block sums or given: ρ by
/// parabolas at that α, then Gauss–Newton steps in α, on every increment.
#[allow(clippy::too_many_arguments)]
fn refine_on_every_increment(
    series: &Series,
    coarse: Option<&Series>,
    mean: Mean,
    range: LnARange,
    start: (f64, f64, MlStatus),
    kappa_start: KappaStart,
    counter: &mut Counter,
    warm: &mut Warm,
) -> Best {
    let (mut ln_a, mut ln_kappa, status) = start;
    // 3. Every increment: ρ by parabolic interpolation at this α, from a
    //    start that knows the white noise (which the block sums hardly
    //    see), then Gauss–Newton in α.
    let coarse_ln_kappa = ln_kappa;
    let mut calls = 0usize;
    // The coarse optimum's R preconditions the first pass on every
    // increment (block sums have nearly the same whitened Gram matrix of
    // the smooth columns).
    let coarse_eval = coarse.map(|small| {
        let mut seed = Warm::default();
        let e = evaluate(
            small,
            mean,
            ln_a.exp(),
            ln_kappa.exp(),
            true,
            Some(&mut seed),
        );
        counter.coarse += 1;
        warm.seed(&seed);
        e
    });
    let start = match (coarse_eval, kappa_start) {
        (None, _) => ln_kappa,
        (Some(_), KappaStart::Shift { full, coarse }) => full + (ln_kappa - coarse),
        (Some(e), KappaStart::Moments { sigma2_full }) => {
            // q from the block sums, σ_φ² from the lag structure of all increments.
            let sigma2_c = e.rss / coarse.map_or(1, |c| c.len()) as f64;
            let q_tbar = ln_kappa.exp() * sigma2_c;
            if sigma2_full > 0.0 && q_tbar > 0.0 {
                (q_tbar / sigma2_full)
                    .ln()
                    .clamp(KAPPA_MIN.ln(), KAPPA_MAX.ln())
            } else {
                ln_kappa
            }
        }
    };
    let (lk, _) = refine_kappa(series, mean, ln_a.exp(), start, 0.1, 2e-3, &mut calls, warm);
    ln_kappa = lk;
    let kappa = ln_kappa.exp();
    let mut eval = evaluate(series, mean, ln_a.exp(), kappa, true, Some(&mut *warm));
    calls += 1;
    if status == MlStatus::Converged {
        for _ in 0..8 {
            let a = ln_a.exp();
            let step_ln = (eval.gn_step_a / a).clamp(-0.5, 0.5);
            // Converged when the step is a thousandth of ln α's standard
            // error (it then moves ℓ by ~1e−6).
            let se = eval
                .jacobian_r
                .and_then(|r| {
                    scaled_covariance(&r, mean, eval.beta[2], eval.rss / series.len() as f64)
                })
                .map(|c| c[3][3].max(0.0).sqrt() / a)
                .filter(|v| v.is_finite() && *v > 0.0)
                .unwrap_or(1e-6);
            if !step_ln.is_finite() || step_ln.abs() < 1e-3 * se.min(1.0) {
                break;
            }
            let mut accepted = false;
            let mut t = 1.0;
            for _ in 0..6 {
                let trial = (ln_a + t * step_ln).clamp(range.lo, range.hi);
                let e = evaluate(series, mean, trial.exp(), kappa, true, Some(&mut *warm));
                calls += 1;
                if e.log_likelihood >= eval.log_likelihood {
                    ln_a = trial;
                    eval = e;
                    accepted = true;
                    break;
                }
                t *= 0.5;
            }
            if !accepted || (t * step_ln).abs() < 1e-7 {
                break;
            }
        }
    }
    counter.full += calls;
    Best {
        ln_a,
        ln_kappa,
        coarse_ln_kappa,
        eval,
        status,
    }
}

/// A model without α: only ρ to search (b3 = 0).
fn fit_noise_only(
    series: &Series,
    coarse: Option<&Series>,
    mean: Mean,
    full_model: &Best,
    counter: &mut Counter,
    warm: &mut Warm,
) -> Best {
    let mut calls = 0usize;
    let start = match coarse {
        Some(small) => {
            let mut seed = Warm::default();
            let _ = evaluate(
                small,
                mean,
                1.0,
                full_model.coarse_ln_kappa.exp(),
                false,
                Some(&mut seed),
            );
            counter.coarse += 1;
            warm.seed(&seed);
            let (lk, _) = profile_kappa(
                small,
                mean,
                1.0,
                Some(full_model.coarse_ln_kappa),
                2.3,
                0.01,
                &mut calls,
            );
            counter.coarse += calls;
            calls = 0;
            full_model.ln_kappa + (lk - full_model.coarse_ln_kappa)
        }
        None => full_model.ln_kappa,
    };
    let (lk, _) = refine_kappa(series, mean, 1.0, start, 0.1, 2e-3, &mut calls, warm);
    let eval = evaluate(series, mean, 1.0, lk.exp(), false, Some(warm));
    counter.full += calls + 1;
    Best {
        ln_a: 0.0,
        ln_kappa: lk,
        coarse_ln_kappa: lk,
        eval,
        status: MlStatus::Converged,
    }
}

/// α's 95% profile-likelihood interval: the ln a where
/// `2(ℓ_max − ℓ_prof) = 3.84`, found by the secant method on the signed
/// root `√(2(ℓ_max − ℓ_prof)) − 1.96`, which is nearly linear in ln a.
#[allow(clippy::too_many_arguments)]
fn profile_interval(
    series: &Series,
    mean: Mean,
    best: &Best,
    range: LnARange,
    exact: bool,
    kappa_profile: &mut KappaProfile,
    counter: &mut Counter,
    warm: &mut Warm,
) -> ProfileInterval {
    let ll_max = best.eval.log_likelihood;
    let z = CHI2_1_95.sqrt();
    let mut calls = 0usize;
    let mut root = |ln_a: f64, calls: &mut usize, warm: &mut Warm| -> f64 {
        let ll = if exact {
            kappa_profile
                .at(series, mean, ln_a, calls, warm)
                .1
                .log_likelihood
        } else {
            *calls += 1;
            evaluate(
                series,
                mean,
                ln_a.exp(),
                best.ln_kappa.exp(),
                false,
                Some(warm),
            )
            .log_likelihood
        };
        (2.0 * (ll_max - ll)).max(0.0).sqrt() - z
    };
    // Linearised standard error of ln a as the first step.
    let se_ln_a = best
        .eval
        .jacobian_r
        .and_then(|r| {
            let sigma2 = best.eval.rss / series.len() as f64;
            let beta3 = best.eval.beta[2];
            let cov = scaled_covariance(&r, mean, beta3, sigma2)?;
            Some(cov[3][3].max(0.0).sqrt() / best.ln_a.exp())
        })
        .filter(|v| v.is_finite() && *v > 0.0)
        .unwrap_or(0.05)
        .clamp(1e-8, 2.0);
    let mut side = |dir: f64, calls: &mut usize, warm: &mut Warm| -> Option<f64> {
        let x0 = best.ln_a;
        let end = if dir < 0.0 { range.lo } else { range.hi };
        // Bracket: inside (h < 0) at x_in, outside (h > 0) at x_out.
        let (mut x_in, mut h_in) = (x0, -z);
        // Step outwards (the first step the linearised 1.96 se, then growing
        // by half, at most 0.5 in ln a at a time) to the first point outside:
        // the interval is the connected part of {2Δℓ ≤ 3.84} around α̂. The
        // profile need not be monotone far out (as α → 0 the exponential
        // turns into a cubic), so no step may jump far past a crossing.
        let mut offset = (z * se_ln_a).min(0.5);
        let mut increment = offset;
        let mut x_out = None;
        for _ in 0..400 {
            let x = x0 + dir * offset;
            let x = if dir < 0.0 { x.max(end) } else { x.min(end) };
            let h = root(x, calls, warm);
            if h >= 0.0 {
                x_out = Some((x, h));
                break;
            }
            x_in = x;
            h_in = h;
            if x == end {
                return None;
            }
            increment = (1.5 * increment).min(0.5);
            offset += increment;
        }
        let (mut xo, mut ho) = x_out?;
        let (mut xi, mut hi) = (x_in, h_in);
        // Illinois false position, guarded.
        let mut last_side = 0i8;
        for _ in 0..30 {
            if (xo - xi).abs() < 1e-9 * (1.0 + xi.abs()) {
                break;
            }
            let x = xi - hi * (xo - xi) / (ho - hi);
            let x = if x.is_finite() { x } else { 0.5 * (xi + xo) };
            let h = root(x, calls, warm);
            if h.abs() < 1e-3 {
                return Some(x);
            }
            if h < 0.0 {
                xi = x;
                hi = h;
                if last_side == -1 {
                    ho *= 0.5;
                }
                last_side = -1;
            } else {
                xo = x;
                ho = h;
                if last_side == 1 {
                    hi *= 0.5;
                }
                last_side = 1;
            }
        }
        Some(xi - hi * (xo - xi) / (ho - hi))
    };
    let lower = side(-1.0, &mut calls, warm).map(|x| x.exp() / series.h_s);
    let upper = side(1.0, &mut calls, warm).map(|x| x.exp() / series.h_s);
    counter.full += calls;
    ProfileInterval { lower, upper }
}

/// Steps of the grid in ln a over α's profile interval on which
/// [`linear_profile_intervals`] scans. Its pieces are smooth in ln a and
/// interpolated between grid points ([`refine_bound`]): on the 93 runs of
/// the coverage study's design, every end within 1.0e−4 of its interval's
/// width of a 16-step grid refined by Brent on exact evaluations.
const LINEAR_PROFILE_GRID: usize = 8;

/// The quantities of [`MlFit::linear_ci95`], linear in the data at fixed α.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinearQuantity {
    /// b1 (arcsec/s): ΔSFC0 = b1/Ω_r.
    B1,
    /// b2 (arcsec/s²): ΔSFC1 = 2b2/Ω_r, and dθ.
    B2,
    /// α·b3 (arcsec/s): ΔSFC2 = −α·b3/Ω_r.
    AlphaB3,
}

/// The GLS fit at fixed (a, κ), seen from the three linear quantities: ℓ,
/// RSS, each quantity's estimate ĉ and gᵀVg (V = (X_wᵀX_w)⁻¹).
#[derive(Debug, Clone, Copy)]
struct Conditional {
    log_likelihood: f64,
    rss: f64,
    centre: [f64; 3],
    gvg: [f64; 3],
}

fn conditional_at(
    series: &Series,
    mean: Mean,
    a: f64,
    kappa: f64,
    warm: &mut Warm,
) -> Option<Conditional> {
    conditional_of(
        series,
        mean,
        a,
        &evaluate(series, mean, a, kappa, true, Some(warm)),
    )
}

/// [`Conditional`] of an evaluation at `a` made with its Jacobian's R.
fn conditional_of(series: &Series, mean: Mean, a: f64, e: &Eval) -> Option<Conditional> {
    let four = match mean {
        Mean::Four => true,
        Mean::Three => false,
        _ => return None,
    };
    let h = series.h_s;
    let jr = e.jacobian_r?;
    // Columns of the mean model in the (X1, X2, X3) order of R.
    let cols: &[usize] = if four { &[0, 1, 2] } else { &[0, 2] };
    let gradients = [
        [1.0 / h, -4.0 / h, 0.0],
        [0.0, 4.0 / (h * h), 0.0],
        [0.0, 0.0, a / h],
    ];
    let mut out = Conditional {
        log_likelihood: e.log_likelihood,
        rss: e.rss,
        centre: [f64::NAN; 3],
        gvg: [f64::NAN; 3],
    };
    for (k, g) in gradients.iter().enumerate() {
        if !four && k == 1 {
            continue;
        }
        // gᵀVg = |R⁻ᵀg|² by forward substitution over the present columns.
        let mut y = [0.0f64; 3];
        let mut gvg = 0.0;
        for (i, &ci) in cols.iter().enumerate() {
            let mut v = g[ci];
            for (j, &cj) in cols.iter().enumerate().take(i) {
                v -= jr[cj][ci] * y[j];
            }
            let d = jr[ci][ci];
            if d == 0.0 || !d.is_finite() {
                return None;
            }
            y[i] = v / d;
            gvg += y[i] * y[i];
        }
        out.centre[k] = (0..3).map(|i| g[i] * e.beta[i]).sum();
        out.gvg[k] = gvg;
    }
    Some(out)
}

/// ln κ at each point of an ordered grid in ln a: re-maximised (`exact`),
/// each from the last, starting at `start`; else `start` throughout.
#[allow(clippy::too_many_arguments)]
fn ln_kappa_along(
    series: &Series,
    mean: Mean,
    grid: &[f64],
    start: f64,
    exact: bool,
    calls: &mut usize,
    warm: &mut Warm,
) -> Vec<f64> {
    let mut ln_kappa = start;
    grid.iter()
        .map(|&ln_a| {
            if exact {
                ln_kappa =
                    refine_kappa(series, mean, ln_a.exp(), ln_kappa, 0.05, 1e-3, calls, warm).0;
            }
            ln_kappa
        })
        .collect()
}

/// Steps of the grid in ln a over the whole search range on which
/// [`linear_profile_deviance`] looks for the best α.
const DEVIANCE_GRID: usize = 64;

/// The signed root of the profile deviance of one linear quantity at
/// `value`: `sign(ĉ − value)·√(2(ℓ_max − max_α ℓ(α, value)))`, with κ as in
/// [`MlFit::linear_ci95`]: re-maximised at each α up to
/// [`EXACT_PROFILE_MAX_POINTS`] revolutions, else held at κ̂ (|r| ≤ 1.96
/// inside that interval). It is the likelihood's own z: N(0, 1) at the truth when the
/// likelihood-ratio statistic is χ²₁, where (ĉ − c)/stderr is not (α far
/// from its asymptotic normal form). For a Monte Carlo check of the
/// intervals; the data and range as given to [`fit_ml_model`].
#[allow(clippy::too_many_arguments)]
pub fn linear_profile_deviance(
    model: MlModel,
    time_s: &[f64],
    period_s: &[f64],
    increment_arcsec: &[f64],
    tau_range_s: (f64, f64),
    fit: &MlFit,
    quantity: LinearQuantity,
    value: f64,
) -> Result<f64, MlError> {
    let series = Series::new(time_s, period_s, increment_arcsec, Increments::Given)?;
    let mean = match model {
        MlModel::FourTerm => Mean::Four,
        MlModel::ThreeTerm => Mean::Three,
    };
    let k = match quantity {
        LinearQuantity::B1 => 0,
        LinearQuantity::B2 => 1,
        LinearQuantity::AlphaB3 => 2,
    };
    let sigma2 = fit.sigma_phi_arcsec * fit.sigma_phi_arcsec;
    let kappa = fit.q_arcsec2_per_s * series.mean_period_s / sigma2;
    let (lo, hi) = (
        (series.h_s / tau_range_s.1).ln(),
        (series.h_s / tau_range_s.0).ln(),
    );
    if !(kappa.is_finite() && kappa > 0.0 && lo.is_finite() && hi > lo && value.is_finite()) {
        return Err(MlError::InvalidParameters);
    }
    let n = series.len() as f64;
    let exact = series.len() <= EXACT_PROFILE_MAX_POINTS;
    let mut warm = Warm::default();
    let mut calls = 0usize;
    // The grid, with the fitted α among its points in order: the best
    // point's neighbours bracket the maximum. (Where α is well determined
    // the maximum is far narrower than a grid step, and α̂ is often the
    // best point.)
    let fitted_ln_a = (fit.alpha_per_s * series.h_s).ln();
    let mut grid: Vec<f64> = (0..=DEVIANCE_GRID)
        .map(|j| lo + (hi - lo) * j as f64 / DEVIANCE_GRID as f64)
        .chain(std::iter::once(fitted_ln_a).filter(|v| v.is_finite() && (lo..=hi).contains(v)))
        .collect();
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    // ln κ re-maximised by successive parabolas at every grid point (this
    // is the check of `linear_profile_intervals`, which predicts it).
    let ln_kappas = ln_kappa_along(
        &series,
        mean,
        &grid,
        kappa.ln(),
        exact,
        &mut calls,
        &mut warm,
    );
    let mut at = |ln_a: f64, ln_kappa: f64| -> f64 {
        match conditional_at(&series, mean, ln_a.exp(), ln_kappa.exp(), &mut warm) {
            Some(c) if c.gvg[k] > 0.0 && c.centre[k].is_finite() => {
                let shift = (value - c.centre[k]).powi(2) / (c.gvg[k] * c.rss);
                c.log_likelihood - 0.5 * n * shift.ln_1p()
            }
            _ => f64::NEG_INFINITY,
        }
    };
    let values: Vec<f64> = grid
        .iter()
        .zip(&ln_kappas)
        .map(|(&x, &lk)| at(x, lk))
        .collect();
    let (best, mut top) = values
        .iter()
        .copied()
        .enumerate()
        .max_by(|p, q| p.1.total_cmp(&q.1))
        .ok_or(MlError::InvalidParameters)?;
    // Brent between the best point's neighbours.
    let (i0, i1) = (best.saturating_sub(1), (best + 1).min(grid.len() - 1));
    if grid[i1] > grid[i0] {
        let (x0, x1) = (grid[i0], grid[i1]);
        let (k0, k1) = (ln_kappas[i0], ln_kappas[i1]);
        let mut f = |x: f64| at(x, k0 + (k1 - k0) * (x - x0) / (x1 - x0));
        let (_, v) = brent_max(&mut f, x0, x1, grid[best], 1e-6, 60);
        top = top.max(v);
    }
    let centre = match k {
        0 => fit.b1_arcsec_per_s,
        1 => fit.b2_arcsec_per_s2,
        _ => fit.alpha_per_s * fit.b3_arcsec,
    };
    let deviance = (2.0 * (fit.log_likelihood - top)).max(0.0);
    Ok((centre - value).signum() * deviance.sqrt())
}

/// 95% profile-likelihood intervals of b1, b2 and α·b3 with α free.
///
/// At fixed α (and ρ) the model is linear in the b's and the likelihood,
/// with σ_φ² profiled, is exactly `ℓ(α) − n/2·ln(1 + (c − ĉ(α))²/(gᵀVg·RSS))`
/// for the constraint gᵀβ = c (V = (X_wᵀX_w)⁻¹ from the same R). The set
/// {c : 2(ℓ_max − max_α ℓ(α, c)) ≤ 3.84} is therefore the union over α of
/// `ĉ(α) ± √(gᵀVg·RSS·(e^(2(ℓ(α) − ℓ_max + 1.92)/n) − 1))`, non-empty only
/// inside α's own profile interval: its ends are the extremes of those
/// bounds over α, found on a grid in ln α and refined between the best
/// point's neighbours ([`refine_bound`]). ρ is re-maximised at each grid
/// point (`kappa_profile`: runs up to [`EXACT_PROFILE_MAX_POINTS`]
/// revolutions; interpolated in between) or held at ρ̂ (the noise is
/// asymptotically orthogonal to the mean). Held at ρ̂ and refined by a parabola, the intervals of ΔSFC1 and
/// ΔSFC2 covered 92.9% and 92.8% at 1/α = 8000 s (1000 simulated runs),
/// their misses mostly on one side of runs whose α interval reaches far
/// out, where the data take another ρ and a bound's extreme lies within a
/// grid step of that interval's end (the half-width falls to 0 there like
/// a square root). Where α is well determined this is the delta-method
/// interval; where it is not (short runs, long time constants, high ARW)
/// the interval follows the trade-off between b2 and the exponential that
/// moves ΔSFC1 and ΔSFC2.
#[allow(clippy::too_many_arguments)]
fn linear_profile_intervals(
    series: &Series,
    mean: Mean,
    best: &Best,
    alpha_ci: ProfileInterval,
    range: LnARange,
    mut kappa_profile: Option<&mut KappaProfile>,
    counter: &mut Counter,
    warm: &mut Warm,
) -> LinearIntervals {
    let none = LinearIntervals {
        b1_arcsec_per_s: None,
        b2_arcsec_per_s2: None,
        alpha_b3_arcsec_per_s: None,
    };
    if !mean.has_exponential() {
        return none;
    }
    let n = series.len() as f64;
    let h = series.h_s;
    let ll_max = best.eval.log_likelihood;
    let half_chi2 = 0.5 * CHI2_1_95;
    let lo = alpha_ci
        .lower
        .map_or(range.lo, |a| (a * h).ln())
        .max(range.lo);
    let hi = alpha_ci
        .upper
        .map_or(range.hi, |a| (a * h).ln())
        .min(range.hi);
    if !(lo.is_finite() && hi.is_finite() && hi >= lo) {
        return none;
    }
    let mut calls = 0usize;
    // The grid in order, α̂ among its points.
    let mut grid: Vec<f64> = (0..=LINEAR_PROFILE_GRID)
        .map(|k| lo + (hi - lo) * k as f64 / LINEAR_PROFILE_GRID as f64)
        .chain(std::iter::once(best.ln_a).filter(|x| (lo..=hi).contains(x)))
        .collect();
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    // The conditional fit at each grid point, ρ re-maximised or held at ρ̂.
    let (ln_kappas, fits): (Vec<f64>, Vec<Option<Conditional>>) = grid
        .iter()
        .map(|&x| match kappa_profile.as_deref_mut() {
            Some(profile) => {
                let (lk, e) = profile.at(series, mean, x, &mut calls, warm);
                (lk, conditional_of(series, mean, x.exp(), &e))
            }
            None => {
                calls += 1;
                let c = conditional_at(series, mean, x.exp(), best.ln_kappa.exp(), warm);
                (best.ln_kappa, c)
            }
        })
        .unzip();
    let bounds = LinearBounds {
        ll_max,
        half_chi2,
        n,
    };
    let mut intervals = [None; 3];
    for (k, interval) in intervals.iter_mut().enumerate() {
        let mut ends = [f64::NAN; 2];
        for (side, end) in ends.iter_mut().enumerate() {
            // The sign that turns the bound into one to maximise.
            let sign = if side == 0 { -1.0 } else { 1.0 };
            let score = |c: &Conditional| bounds.score(c, k, sign);
            let Some((at, best_score)) = fits
                .iter()
                .enumerate()
                .filter_map(|(i, c)| Some((i, score(c.as_ref()?))))
                .filter(|(_, s)| s.is_finite())
                .max_by(|p, q| p.1.total_cmp(&q.1))
            else {
                continue;
            };
            let mut exact_score = |x: f64, lk: f64, calls: &mut usize| {
                *calls += 1;
                conditional_at(series, mean, x.exp(), lk.exp(), warm)
                    .map_or(f64::NEG_INFINITY, |c| score(&c))
            };
            *end = sign
                * refine_bound(
                    &grid,
                    &ln_kappas,
                    &fits,
                    at,
                    best_score,
                    |c| score(c),
                    &mut |x, lk| exact_score(x, lk, &mut calls),
                );
        }
        if ends.iter().all(|v| v.is_finite()) && ends[0] <= ends[1] {
            *interval = Some(ends);
        }
    }
    counter.full += calls;
    LinearIntervals {
        b1_arcsec_per_s: intervals[0],
        b2_arcsec_per_s2: intervals[1],
        alpha_b3_arcsec_per_s: intervals[2],
    }
}

/// The bounds of the linear quantities at one conditional fit:
/// `ĉ(α) ± √(gᵀVg·RSS·(e^(2(ℓ(α) − ℓ_max + 1.92)/n) − 1))`.
struct LinearBounds {
    ll_max: f64,
    half_chi2: f64,
    n: f64,
}

impl LinearBounds {
    /// `sign`·(the bound of quantity `k` on the side of `sign`); −∞ where
    /// the set is empty (ℓ below ℓ_max − 1.92) or a piece is not finite.
    fn score(&self, c: &Conditional, k: usize, sign: f64) -> f64 {
        let slack = 2.0 * (c.log_likelihood - self.ll_max + self.half_chi2) / self.n;
        let half = (c.gvg[k] * c.rss * slack.exp_m1()).sqrt();
        let bound = c.centre[k] + sign * half;
        if slack >= 0.0 && bound.is_finite() {
            sign * bound
        } else {
            f64::NEG_INFINITY
        }
    }
}

/// The largest score between the neighbours of grid point `at` (the best
/// on the grid, `best_score`). The pieces of the conditional fit (ℓ, RSS,
/// ĉ, gᵀVg and ln κ̂) are smooth in ln a; only the square root that makes
/// the bound is not (near an end of α's interval the half-width falls to
/// 0 like a square root, and a bound's extreme is often within a grid step
/// of it, where a parabola through the grid points of the bound itself
/// misses it: by 6% of the interval's width on a run at 1/α = 8000 s). So
/// the pieces are interpolated by the polynomial through the five nearest
/// grid points, the bound made of them is maximised by Brent at no cost in
/// passes, and the maximiser is evaluated once (`exact`). Where the
/// interpolation cannot be made, or its maximiser scores −∞, Brent runs
/// on exact evaluations (ln κ interpolated linearly).
fn refine_bound(
    grid: &[f64],
    ln_kappas: &[f64],
    fits: &[Option<Conditional>],
    at: usize,
    best_score: f64,
    score: impl Fn(&Conditional) -> f64,
    exact: &mut dyn FnMut(f64, f64) -> f64,
) -> f64 {
    let (i0, i1) = (at.saturating_sub(1), (at + 1).min(grid.len() - 1));
    if grid[i1] <= grid[i0] {
        return best_score;
    }
    let (x0, x1) = (grid[i0], grid[i1]);
    let from = at.saturating_sub(2).min(grid.len().saturating_sub(5));
    let stencil: Vec<(f64, f64, Conditional)> = (from..(from + 5).min(grid.len()))
        .filter_map(|i| Some((grid[i], ln_kappas[i], fits[i]?)))
        .collect();
    if stencil.len() >= 4 {
        let xs: Vec<f64> = stencil.iter().map(|s| s.0).collect();
        let piece = |f: &dyn Fn(&(f64, f64, Conditional)) -> f64, x: f64| {
            let ys: Vec<f64> = stencil.iter().map(f).collect();
            lagrange(&xs, &ys, x)
        };
        let model = |x: f64| -> (Conditional, f64) {
            let c = Conditional {
                log_likelihood: piece(&|s| s.2.log_likelihood, x),
                rss: piece(&|s| s.2.rss.ln(), x).exp(),
                centre: [0, 1, 2].map(|k| piece(&|s| s.2.centre[k], x)),
                gvg: [0, 1, 2].map(|k| piece(&|s| s.2.gvg[k].ln(), x).exp()),
            };
            (c, piece(&|s| s.1, x))
        };
        let mut f = |x: f64| score(&model(x).0);
        let span = x1 - x0;
        let (x, _) = brent_max(&mut f, x0, x1, grid[at], 1e-7 * span, 100);
        let v = exact(x, model(x).1);
        if v.is_finite() {
            return best_score.max(v);
        }
    }
    let (k0, k1) = (ln_kappas[i0], ln_kappas[i1]);
    let mut f = |x: f64| exact(x, k0 + (k1 - k0) * (x - x0) / (x1 - x0));
    let (_, v) = brent_max(&mut f, x0, x1, grid[at], 1e-4, 20);
    best_score.max(v)
}

/// The polynomial through (xs, ys) at x (Lagrange's form; a few points).
fn lagrange(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let mut total = 0.0;
    for (i, (&xi, &yi)) in xs.iter().zip(ys).enumerate() {
        let mut w = 1.0;
        for (j, &xj) in xs.iter().enumerate() {
            if j != i {
                w *= (x - xj) / (xi - xj);
            }
        }
        total += w * yi;
    }
    total
}

/// Total arc length of the unit vector of the whitened, projected
/// exponential column over the α grid: the V of Davies' bound
/// `P(sup LR > u) ≤ P(χ²₁ > u) + V e^(−u/2)/π`.
fn davies_arc_length(
    series: &Series,
    null: Mean,
    ln_kappa: f64,
    range: LnARange,
    counter: &mut Counter,
) -> f64 {
    let steps = (((range.hi - range.lo) / std::f64::consts::LN_10) * DAVIES_GRID_PER_DECADE)
        .ceil()
        .max(2.0) as usize;
    let kappa = ln_kappa.exp();
    let (s, x1) = (|i: usize| series.s(i), |i: usize| series.x1(i));
    let mut total = 0.0;
    let mut ln_a_prev = range.lo;
    for k in 1..=steps {
        let ln_a = range.lo + (range.hi - range.lo) * k as f64 / steps as f64;
        let mut e0 = ExpColumns::new(ln_a_prev.exp());
        let mut e1 = ExpColumns::new(ln_a.exp());
        let mut qc = QuadColumn::new();
        // R of [null columns | c_prev | c], then the angle between the two
        // projected columns: atan2(|R11|, R01·sign R00).
        let (r00, r01, r11) = match null {
            Mean::Quadratic => {
                let (r, _) = pass_givens::<4>(
                    series,
                    kappa,
                    |i| [x1(i), qc.next(s(i)), e0.next(s(i)).0, e1.next(s(i)).0],
                    None,
                );
                (r[2][2], r[2][3], r[3][3])
            }
            _ => {
                let (r, _) = pass_givens::<3>(
                    series,
                    kappa,
                    |i| [x1(i), e0.next(s(i)).0, e1.next(s(i)).0],
                    None,
                );
                (r[1][1], r[1][2], r[2][2])
            }
        };
        counter.coarse += 1;
        let angle = r11.abs().atan2(r01 * r00.signum());
        if angle.is_finite() {
            // The sign of the column does not matter to |Z|: fold to [0, π/2].
            total += angle.min(std::f64::consts::PI - angle);
        }
        ln_a_prev = ln_a;
    }
    total
}

// ---------------------------------------------------------------------------
// Covariance and results

/// σ² (S R_Jᵀ R_J S)⁻¹ in the scaled parameters (β1, β2, β3, a), S =
/// diag(1, 1, 1, β3). For the three-term model b2's row/column stay 0.
fn scaled_covariance(
    r: &[[f64; 4]; 4],
    mean: Mean,
    beta3: f64,
    sigma2: f64,
) -> Option<[[f64; 4]; 4]> {
    let idx: &[usize] = match mean {
        Mean::Four => &[0, 1, 2, 3],
        Mean::Three => &[0, 2, 3],
        _ => return None,
    };
    let p = idx.len();
    let mut rr = [[0.0f64; 4]; 4];
    for (i, &ii) in idx.iter().enumerate() {
        for (j, &jj) in idx.iter().enumerate() {
            rr[i][j] = r[ii][jj];
        }
    }
    // Column scaling of the α derivative by β3.
    for row in rr.iter_mut().take(p) {
        row[p - 1] *= beta3;
    }
    let scale = (0..p).map(|i| rr[i][i].abs()).fold(0.0, f64::max);
    if !(scale > 0.0) || (0..p).any(|i| !(rr[i][i].abs() > 1e-13 * scale)) {
        return None;
    }
    // R⁻¹ (upper triangular), then C = σ² R⁻¹ R⁻ᵀ.
    let mut inv = [[0.0f64; 4]; 4];
    for col in 0..p {
        for i in (0..=col).rev() {
            let mut s = if i == col { 1.0 } else { 0.0 };
            for j in i + 1..=col {
                s -= rr[i][j] * inv[j][col];
            }
            inv[i][col] = s / rr[i][i];
        }
    }
    let mut c = [[0.0f64; 4]; 4];
    for (i, &ii) in idx.iter().enumerate() {
        for (j, &jj) in idx.iter().enumerate() {
            let mut s = 0.0;
            for k in 0..p {
                s += inv[i][k] * inv[j][k];
            }
            c[ii][jj] = sigma2 * s;
        }
    }
    if c.iter().flatten().all(|v| v.is_finite()) {
        Some(c)
    } else {
        None
    }
}

/// The physical covariance of (b1, b2, b3, α) from the scaled one:
/// b1 = (β1 − 4β2)/h, b2 = 4β2/h², b3 = β3, α = a/h (times referred to t_0).
fn covariance_from_r(
    r: &[[f64; 4]; 4],
    mean: Mean,
    beta3: f64,
    sigma2: f64,
    h: f64,
) -> Option<[[f64; 4]; 4]> {
    let c = scaled_covariance(r, mean, beta3, sigma2)?;
    let m = [
        [1.0 / h, -4.0 / h, 0.0, 0.0],
        [0.0, 4.0 / (h * h), 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0 / h],
    ];
    let mut out = [[0.0f64; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            let mut s = 0.0;
            for k in 0..4 {
                for l in 0..4 {
                    s += m[i][k] * c[k][l] * m[j][l];
                }
            }
            out[i][j] = s;
        }
    }
    Some(out)
}

#[allow(clippy::too_many_arguments)]
fn assemble(
    model: MlModel,
    series: &Series,
    best: &Best,
    alpha_ci95_per_s: ProfileInterval,
    linear_ci95: LinearIntervals,
    exact: bool,
    lr_b2: Option<LikelihoodRatio>,
    lr_exponential: LikelihoodRatio,
    whiteness: Whiteness,
    noise_reml: (f64, f64),
    counter: &Counter,
) -> MlFit {
    let n = series.len();
    let mean = match model {
        MlModel::FourTerm => Mean::Four,
        MlModel::ThreeTerm => Mean::Three,
    };
    let h = series.h_s;
    let [beta1, beta2, beta3] = best.eval.beta;
    let a = best.ln_a.exp();
    let sigma2 = best.eval.rss / n as f64;
    // The covariance is scaled by σ_φ² = RSS_w/(n − p) at the ML noise ratio.
    let sigma2_reml = best.eval.rss / (n.saturating_sub(mean.parameters())).max(1) as f64;
    let kappa = best.ln_kappa.exp();
    let covariance = best
        .eval
        .jacobian_r
        .and_then(|r| covariance_from_r(&r, mean, beta3, sigma2_reml, h));
    let lk = best.ln_kappa;
    let noise_at_bound = lk < KAPPA_MIN.ln() + 0.1 || lk > KAPPA_MAX.ln() - 0.1;
    MlFit {
        model,
        revolutions: n,
        b1_arcsec_per_s: (beta1 - 4.0 * beta2) / h,
        b2_arcsec_per_s2: 4.0 * beta2 / (h * h),
        b3_arcsec: beta3,
        alpha_per_s: a / h,
        sigma_phi_arcsec: sigma2.sqrt(),
        sigma_phi_reml_arcsec: noise_reml.0.sqrt(),
        q_reml_arcsec2_per_s: noise_reml.1,
        q_arcsec2_per_s: kappa * sigma2 / series.mean_period_s,
        log_likelihood: best.eval.log_likelihood,
        covariance,
        alpha_ci95_per_s,
        profile_exact_in_noise: exact,
        linear_ci95,
        lr_b2,
        lr_exponential,
        status: best.status,
        noise_at_bound,
        whiteness,
        full_passes: counter.full,
        coarse_passes: counter.coarse,
    }
}

// ---------------------------------------------------------------------------
// Model check

/// The whiteness test of `L⁻¹(d − Xβ)/(σ √D)`, the whitened residuals
/// (N(0, 1) and white when the model holds), computed as they are made:
/// a million-row run keeps no array of them.
fn whiteness_of_fit(
    series: &Series,
    mean: Mean,
    a: f64,
    kappa: f64,
    beta: &[f64; 3],
    sigma2: f64,
) -> Whiteness {
    let c = kappa * series.h_s / series.mean_period_s;
    let mut ex = ExpColumns::new(a);
    let mut qc = QuadColumn::new();
    let sigma = sigma2.sqrt();
    let mut sums = WhitenessSums::new(series.len());
    let (mut z, mut inv_prev) = (0.0f64, 0.0f64);
    for i in 0..series.len() {
        let (s, x1) = (series.s(i), series.x1(i));
        let mut fitted = beta[0] * x1;
        if matches!(mean, Mean::Four | Mean::Quadratic) {
            fitted += beta[1] * qc.next(s);
        }
        if mean.has_exponential() {
            fitted += beta[2] * ex.next(s).0;
        }
        let dd = 2.0 + c * x1 - inv_prev;
        let inv = 1.0 / dd;
        z = (series.d(i) - fitted) + z * inv_prev;
        sums.push(z * inv.sqrt() / sigma);
        inv_prev = inv;
    }
    sums.finish()
}

/// The sums behind [`Whiteness`], taken one residual at a time: the
/// lag products Σ e_i e_(i+k) of the Ljung–Box statistic (the mean is
/// taken out at the end), and the block sums at block sizes 4, 16, 64, …
struct WhitenessSums {
    n: usize,
    seen: usize,
    lags: usize,
    /// The last `lags` residuals, oldest first at `seen % lags`.
    recent: Vec<f64>,
    /// Σ e_i e_(i+k), k = 1..=lags.
    lag_products: Vec<f64>,
    sum: f64,
    sum_squares: f64,
    /// Σ of the first and of the last `lags` residuals.
    head: Vec<f64>,
    /// Block size, running sum of the current block, Σ S_j²/B.
    blocks: Vec<(usize, f64, f64)>,
}

impl WhitenessSums {
    fn new(n: usize) -> WhitenessSums {
        let lags = LJUNG_BOX_LAGS.min(n / 4).max(1);
        let mut blocks = Vec::new();
        let mut b = 4usize;
        while n / b >= 4 {
            blocks.push((b, 0.0, 0.0));
            b *= 4;
        }
        WhitenessSums {
            n,
            seen: 0,
            lags,
            recent: vec![0.0; lags],
            lag_products: vec![0.0; lags],
            sum: 0.0,
            sum_squares: 0.0,
            head: Vec::with_capacity(lags),
            blocks,
        }
    }

    fn push(&mut self, e: f64) {
        let i = self.seen;
        for k in 1..=self.lags.min(i) {
            self.lag_products[k - 1] += e * self.recent[(i - k) % self.lags];
        }
        self.recent[i % self.lags] = e;
        if self.head.len() < self.lags {
            self.head.push(e);
        }
        self.sum += e;
        self.sum_squares += e * e;
        for (b, running, total) in self.blocks.iter_mut() {
            // Complete blocks only, as `chunks_exact`.
            if i < (self.n / *b) * *b {
                *running += e;
                if (i + 1).is_multiple_of(*b) {
                    *total += *running * *running / *b as f64;
                    *running = 0.0;
                }
            }
        }
        self.seen += 1;
    }

    fn finish(self) -> Whiteness {
        let n = self.seen;
        let nf = n as f64;
        let mean = self.sum / nf;
        let c0 = (self.sum_squares - nf * mean * mean).max(0.0);
        // Σ over i < n−k of (e_i − m)(e_(i+k) − m), from the lag products.
        let mut q = 0.0;
        let mut head_sum = 0.0;
        let mut tail_sum = 0.0;
        for k in 1..=self.lags {
            head_sum += self.head.get(k - 1).copied().unwrap_or(0.0);
            tail_sum += if k <= n {
                self.recent[(n - k) % self.lags]
            } else {
                0.0
            };
            let first = self.sum - tail_sum; // Σ e_i, i < n − k
            let last = self.sum - head_sum; // Σ e_i, i ≥ k
            let ck =
                self.lag_products[k - 1] - mean * (first + last) + (nf - k as f64) * mean * mean;
            let rk = if c0 > 0.0 { ck / c0 } else { 0.0 };
            q += rk * rk / (nf - k as f64);
        }
        let lags = self.lags;
        let q = nf * (nf + 2.0) * q;
        let lb_p = chi2_sf(q, lags as f64);

        // Block sums: under the model Σ_j (S_j²/B) ~ χ²(blocks). Down to four
        // blocks: a smooth misfit (an unmodelled ramp) shows only at the
        // largest scales. The fitted smooth terms take out a few of the lowest
        // frequencies, which makes the largest scales conservative.
        let mut low_p = 1.0f64;
        let (mut worst_b, mut worst_ratio) = (0usize, 1.0f64);
        for &(b, _, v) in &self.blocks {
            let blocks = n / b;
            let p = chi2_sf(v, blocks as f64);
            if p < low_p || worst_b == 0 {
                if p < low_p {
                    low_p = p;
                }
                worst_b = b;
                worst_ratio = v / blocks as f64;
            }
        }
        let low_p = (low_p * self.blocks.len().max(1) as f64).min(1.0);
        let p = (2.0 * lb_p.min(low_p)).min(1.0);
        Whiteness {
            ljung_box_statistic: q,
            ljung_box_lags: lags,
            ljung_box_p_value: lb_p,
            low_frequency_p_value: low_p,
            worst_block_size: worst_b,
            worst_block_variance_ratio: worst_ratio,
            p_value: p,
            noise_model_holds: p >= NOISE_MODEL_ALPHA,
        }
    }
}

// ---------------------------------------------------------------------------
// Distributions

/// Regularised upper incomplete gamma Q(a, x) ([`crate::stats::gamma_pq`]).
fn gamma_q(a: f64, x: f64) -> f64 {
    crate::stats::gamma_pq(a, x).1
}

/// P(χ²_ν > x).
pub fn chi2_sf(x: f64, nu: f64) -> f64 {
    if !(x > 0.0) {
        return 1.0;
    }
    if !x.is_finite() {
        return 0.0;
    }
    if nu > 2000.0 {
        // Wilson–Hilferty: (χ²/ν)^(1/3) ≈ N(1 − 2/(9ν), 2/(9ν)).
        let v = 2.0 / (9.0 * nu);
        let z = ((x / nu).cbrt() - (1.0 - v)) / v.sqrt();
        return 0.5 * erfc(z / std::f64::consts::SQRT_2);
    }
    gamma_q(0.5 * nu, 0.5 * x)
}

/// erfc(x) from the regularised incomplete gamma: erfc(x) = Q(1/2, x²), x ≥ 0.
fn erfc(x: f64) -> f64 {
    if x >= 0.0 {
        gamma_q(0.5, x * x)
    } else {
        2.0 - gamma_q(0.5, x * x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// The one-pass sums give the statistics of the residuals held whole
    /// (Ljung–Box from centred lag products, complete blocks only).
    #[test]
    fn whiteness_sums_match_the_residuals_held_whole() {
        fn held_whole(e: &[f64]) -> (f64, Vec<(usize, f64)>) {
            let nf = e.len() as f64;
            let mean = e.iter().sum::<f64>() / nf;
            let c0: f64 = e.iter().map(|v| (v - mean) * (v - mean)).sum();
            let lags = LJUNG_BOX_LAGS.min(e.len() / 4).max(1);
            let mut q = 0.0;
            for k in 1..=lags {
                let ck: f64 = e
                    .windows(k + 1)
                    .map(|w| (w[0] - mean) * (w[k] - mean))
                    .sum();
                q += (ck / c0).powi(2) / (nf - k as f64);
            }
            let mut blocks = Vec::new();
            let mut b = 4usize;
            while e.len() / b >= 4 {
                let v = e
                    .chunks_exact(b)
                    .map(|c| c.iter().sum::<f64>().powi(2) / b as f64)
                    .sum();
                blocks.push((b, v));
                b *= 4;
            }
            (nf * (nf + 2.0) * q, blocks)
        }
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        for n in [16usize, 17, 41, 1000, 4099] {
            // Correlated, off-centre values: an AR(1) around 0.3.
            let mut e = Vec::with_capacity(n);
            let mut prev = 0.0;
            for _ in 0..n {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let u = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                prev = 0.4 * prev + u;
                e.push(0.3 + prev);
            }
            let mut sums = WhitenessSums::new(n);
            e.iter().for_each(|&v| sums.push(v));
            let blocks: Vec<(usize, f64)> = sums.blocks.iter().map(|&(b, _, v)| (b, v)).collect();
            let got = sums.finish();
            let (q, want_blocks) = held_whole(&e);
            assert!(
                (got.ljung_box_statistic - q).abs() <= 1e-9 * q,
                "n {n}: {} vs {q}",
                got.ljung_box_statistic
            );
            assert_eq!(blocks.len(), want_blocks.len());
            for ((b, v), (wb, wv)) in blocks.iter().zip(&want_blocks) {
                assert_eq!(b, wb);
                assert!(
                    (v - wv).abs() <= 1e-12 * wv.abs().max(1.0),
                    "n {n} b {b}: {v} vs {wv}"
                );
            }
        }
    }

    /// A small deterministic run: paper-like terms, white angle noise and
    /// a random walk from a xorshift generator (Box–Muller).
    fn run(n: usize, seed: u64, sigma: f64, q: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut next = crate::test_rng::xorshift64(seed);
        let mut uniform = move || ((next() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        let mut normal = move || {
            let (u, v) = (uniform(), uniform());
            (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
        };
        let (b1, b2, b3, alpha) = (-0.01275, 6.3e-7, 152.324, 4.8e-4);
        let (mut t, mut phi_prev) = (0.0f64, sigma * normal());
        let (mut time, mut period, mut d) = (vec![], vec![], vec![]);
        for _ in 0..n {
            let p = 1.48 * (1.0 + 1e-5 * normal());
            let t1 = t + p;
            let phi = sigma * normal();
            let model =
                b1 * p + b2 * (t1 * t1 - t * t) + b3 * ((-alpha * t1).exp() - (-alpha * t).exp());
            d.push(model + phi - phi_prev + (q * p).sqrt() * normal());
            phi_prev = phi;
            time.push(t1);
            period.push(p);
            t = t1;
        }
        (time, period, d)
    }

    /// The dense log-likelihood and GLS coefficients at (α, σ², q), from a
    /// Cholesky factorisation of the full Σ and a QR of the whitened columns.
    fn dense(
        time: &[f64],
        period: &[f64],
        d: &[f64],
        alpha: f64,
        sigma2: f64,
        q: f64,
    ) -> (f64, DVector<f64>) {
        let n = d.len();
        let mut sigma = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            sigma[(i, i)] = 2.0 * sigma2 + q * period[i];
            if i + 1 < n {
                sigma[(i, i + 1)] = -sigma2;
                sigma[(i + 1, i)] = -sigma2;
            }
        }
        let chol = sigma.cholesky().expect("positive definite");
        let l = chol.l();
        let mut x = DMatrix::<f64>::zeros(n, 3);
        for i in 0..n {
            let tp = if i == 0 {
                time[0] - period[0]
            } else {
                time[i - 1]
            };
            x[(i, 0)] = period[i];
            x[(i, 1)] = time[i] * time[i] - tp * tp;
            x[(i, 2)] = (-alpha * time[i]).exp() - (-alpha * tp).exp();
        }
        // Columns of unit norm (the fit is invariant; the SVD's cut-off is not).
        let norms: Vec<f64> = (0..3).map(|k| x.column(k).norm()).collect();
        for k in 0..3 {
            x.column_mut(k).scale_mut(1.0 / norms[k]);
        }
        let xw = l.solve_lower_triangular(&x).expect("solve");
        let dw = l
            .solve_lower_triangular(&DVector::from_column_slice(d))
            .expect("solve");
        let b = xw.clone().svd(true, true).solve(&dw, 1e-15).expect("lstsq");
        let r = &dw - &xw * &b;
        let b = DVector::from_iterator(3, (0..3).map(|k| b[k] / norms[k]));
        let log_det: f64 = (0..n).map(|i| 2.0 * l[(i, i)].ln()).sum();
        let ll = -0.5 * (n as f64 * (2.0 * std::f64::consts::PI).ln() + log_det + r.dot(&r));
        (ll, b)
    }

    #[test]
    fn tridiagonal_pass_matches_the_dense_likelihood() {
        let (time, period, d) = run(60, 3, 0.4, 0.0144);
        let series = Series::new(&time, &period, &d, Increments::Given).unwrap();
        for &(alpha, sigma2, q) in &[(4.8e-4, 0.16, 0.0144), (1e-2, 0.3, 1e-4), (1e-5, 0.01, 0.5)] {
            let kappa = q * series.mean_period_s / sigma2;
            let e = evaluate(&series, Mean::Four, alpha * series.h_s, kappa, false, None);
            // ℓ at the profiled σ² = RSS_w/n; the dense one at that σ² must agree.
            let s2 = e.rss / series.len() as f64;
            let (ll, b) = dense(
                &time,
                &period,
                &d,
                alpha,
                s2,
                kappa * s2 / series.mean_period_s,
            );
            assert!(
                (ll - e.log_likelihood).abs() < 1e-8 * ll.abs(),
                "{ll} {}",
                e.log_likelihood
            );
            let h = series.h_s;
            let [b1, b2, b3] = e.beta;
            let phys = [(b1 - 4.0 * b2) / h, 4.0 * b2 / (h * h), b3];
            for k in 0..3 {
                assert!(
                    (phys[k] - b[k]).abs() < 1e-6 * b[k].abs().max(1e-12),
                    "{k}: {} {}",
                    phys[k],
                    b[k]
                );
            }
        }
    }

    #[test]
    fn derivative_column_matches_finite_differences() {
        let (time, period, d) = run(50, 9, 0.4, 0.0144);
        let series = Series::new(&time, &period, &d, Increments::Given).unwrap();
        let a = 4.8e-4 * series.h_s;
        let h = 1e-3 * a;
        let mut plus = ExpColumns::new(a + h);
        let mut minus = ExpColumns::new(a - h);
        let mut at = ExpColumns::new(a);
        for s in (0..series.len()).map(|i| series.s(i)) {
            let fd = (plus.next(s).0 - minus.next(s).0) / (2.0 * h);
            let (_, dx3) = at.next(s);
            assert!((fd - dx3).abs() < 1e-7 * dx3.abs().max(1e-12), "{fd} {dx3}");
        }
    }

    #[test]
    fn block_sums_keep_the_model() {
        // The block sum of increments is the increment between block ends.
        let (time, period, d) = run(10_000, 5, 0.4, 0.0144);
        let series = Series::new(&time, &period, &d, Increments::Given).unwrap();
        let small = series.aggregated(1000).unwrap();
        assert!(small.s.len() <= 1000);
        let a = 2.0;
        let mut fine = ExpColumns::new(a);
        let mut coarse = ExpColumns::new(a);
        let (mut sum, mut j) = (0.0, 0);
        for s in (0..series.len()).map(|i| series.s(i)) {
            sum += fine.next(s).0;
            if j < small.s.len() && s == small.s[j] {
                let x = coarse.next(small.s[j]).0;
                assert!((x - sum).abs() < 1e-12, "{x} {sum}");
                sum = 0.0;
                j += 1;
            }
        }
        assert_eq!(j, small.s.len());
        // The first blocks are single revolutions.
        assert_eq!(small.s[0], series.s(0));
        assert_eq!(small.s[1], series.s(1));
        let total: f64 = small.d.iter().sum::<f64>() - d.iter().sum::<f64>();
        assert!(total.abs() < 1e-9);
    }

    #[test]
    fn the_curve_gives_the_fit_of_its_increments() {
        let (time, period, d) = run(3000, 13, 0.4, 0.0144);
        let theta: Vec<f64> = d
            .iter()
            .scan(0.0, |t, &v| {
                *t += v;
                Some(*t)
            })
            .collect();
        let mut previous = 0.0;
        let increments: Vec<f64> = theta
            .iter()
            .map(|&v| {
                let d = v - previous;
                previous = v;
                d
            })
            .collect();
        let r = (4.4, 1e6);
        assert_eq!(
            fit_ml_of_curve(&time, &period, &theta, r),
            fit_ml(&time, &period, &increments, r)
        );
        let mut bad = theta.clone();
        bad[9] = f64::MAX;
        bad[10] = -f64::MAX;
        assert_eq!(
            fit_ml_of_curve(&time, &period, &bad, r),
            Err(MlError::NotFinite { row: 10 })
        );
    }

    #[test]
    fn the_rates_give_the_fit_of_their_increments() {
        let (time, period, d) = run(3000, 17, 0.4, 0.0144);
        let mean = 7.31;
        let rate: Vec<f64> = d.iter().zip(&period).map(|(&d, &t)| mean + d / t).collect();
        let increments: Vec<f64> = rate
            .iter()
            .zip(&period)
            .map(|(&r, &t)| (r - mean) * t)
            .collect();
        let r = (4.4, 1e6);
        let of_rates = fit_ml_of_rates(&time, &period, &rate, mean, r).unwrap();
        assert_eq!(of_rates, fit_ml(&time, &period, &increments, r).unwrap());
        // The curve those increments sum, fitted through its differences:
        // the same fit but for the running sum's rounding.
        let theta: Vec<f64> = increments
            .iter()
            .scan(0.0, |theta, &d| {
                *theta += d;
                Some(*theta)
            })
            .collect();
        let of_curve = fit_ml_of_curve(&time, &period, &theta, r).unwrap();
        assert!((of_rates.alpha_per_s / of_curve.alpha_per_s - 1.0).abs() < 1e-8);
        assert!((of_rates.b2_arcsec_per_s2 / of_curve.b2_arcsec_per_s2 - 1.0).abs() < 1e-8);
        let mut bad = rate.clone();
        bad[10] = f64::MAX;
        assert_eq!(
            fit_ml_of_rates(&time, &period, &bad, -f64::MAX, r),
            Err(MlError::NotFinite { row: 0 })
        );
    }

    #[test]
    fn recovers_the_terms_of_a_quiet_run() {
        let (time, period, d) = run(6000, 11, 0.05, 1e-5);
        let fit = fit_ml(&time, &period, &d, (4.4, 1e6)).unwrap();
        assert_eq!(fit.status, MlStatus::Converged);
        assert!(
            (fit.alpha_per_s / 4.8e-4 - 1.0).abs() < 0.01,
            "{}",
            fit.alpha_per_s
        );
        assert!(
            (fit.b2_arcsec_per_s2 / 6.3e-7 - 1.0).abs() < 0.02,
            "{}",
            fit.b2_arcsec_per_s2
        );
        assert!(
            (fit.b3_arcsec / 152.324 - 1.0).abs() < 0.01,
            "{}",
            fit.b3_arcsec
        );
        assert!(
            (fit.sigma_phi_arcsec / 0.05 - 1.0).abs() < 0.05,
            "{}",
            fit.sigma_phi_arcsec
        );
        let (lo, hi) = (
            fit.alpha_ci95_per_s.lower.unwrap(),
            fit.alpha_ci95_per_s.upper.unwrap(),
        );
        assert!(lo < fit.alpha_per_s && fit.alpha_per_s < hi);
        let se = fit.stderr().unwrap()[3];
        // The profile interval is close to ±1.96 se here (a well-determined α).
        assert!(
            ((hi - lo) / (2.0 * 1.96 * se) - 1.0).abs() < 0.1,
            "{lo} {hi} {se}"
        );
        assert!(fit.lr_b2.unwrap().statistic > 20.0);
        assert!(fit.lr_exponential.p_value < 1e-6);
        assert!(fit.whiteness.noise_model_holds, "{:?}", fit.whiteness);
    }

    #[test]
    fn refuses_bad_input_without_panicking() {
        let (time, period, d) = run(100, 1, 0.4, 0.0144);
        let r = (4.4, 1e6);
        assert!(matches!(
            fit_ml(&time[..10], &period[..10], &d[..10], r),
            Err(MlError::TooFewPoints { .. })
        ));
        assert!(matches!(
            fit_ml(&time, &period[..99], &d, r),
            Err(MlError::LengthMismatch { .. })
        ));
        let mut bad = d.clone();
        bad[7] = f64::NAN;
        assert_eq!(
            fit_ml(&time, &period, &bad, r),
            Err(MlError::NotFinite { row: 7 })
        );
        let mut bad = period.clone();
        bad[3] = 0.0;
        assert_eq!(
            fit_ml(&time, &bad, &d, r),
            Err(MlError::NonPositivePeriod { row: 3 })
        );
        let mut bad = time.clone();
        bad[5] = bad[4];
        assert_eq!(
            fit_ml(&bad, &period, &d, r),
            Err(MlError::TimeNotIncreasing { row: 5 })
        );
        assert_eq!(
            fit_ml(&time, &period, &d, (10.0, 1.0)),
            Err(MlError::InvalidRange)
        );
        assert_eq!(
            fit_ml(&time, &period, &d, (0.0, 1.0)),
            Err(MlError::InvalidRange)
        );
        assert_eq!(
            fit_ml(&time, &period, &vec![0.0; 100], r),
            Err(MlError::NoVariation)
        );
        // Exactly the model, no noise: nothing to estimate the noise from.
        let exact: Vec<f64> = period.iter().map(|p| 0.3 * p).collect();
        assert_eq!(fit_ml(&time, &period, &exact, r), Err(MlError::NoVariation));
        let truth = MlParameters {
            b1_arcsec_per_s: 0.0,
            b2_arcsec_per_s2: 0.0,
            b3_arcsec: 1.0,
            alpha_per_s: 1e-3,
        };
        assert_eq!(
            cramer_rao_bound(&time, &period, &truth, 0.0, 0.01),
            Err(MlError::InvalidParameters)
        );
    }

    #[test]
    fn odd_runs_give_a_result_or_an_error_not_a_panic() {
        let (time, period, d) = run(400, 2, 0.4, 0.0144);
        let r = (4.4, 1e6);
        // Pure white noise, no trend; pure random walk; a huge spike; tiny and huge scales.
        let white: Vec<f64> = d
            .iter()
            .zip(&period)
            .map(|(x, p)| x - (-0.01275 * p))
            .collect();
        let _ = fit_ml(&time, &period, &white, r);
        let mut spike = d.clone();
        spike[200] += 1e12;
        let _ = fit_ml(&time, &period, &spike, r);
        let tiny: Vec<f64> = d.iter().map(|x| x * 1e-200).collect();
        let _ = fit_ml(&time, &period, &tiny, r);
        let huge: Vec<f64> = d.iter().map(|x| x * 1e200).collect();
        let _ = fit_ml(&time, &period, &huge, r);
        let _ = fit_ml_three_term(&time, &period, &d, (1e-3, 1e-2));
        let _ = fit_ml(&time, &period, &d, (1e-300, 1e300));
        let late: Vec<f64> = time.iter().map(|t| t + 1e9).collect();
        let _ = fit_ml(&late, &period, &d, r);
    }

    #[test]
    fn chi_square_tail() {
        assert!((chi2_sf(3.841458820694124, 1.0) - 0.05).abs() < 1e-12);
        assert!((chi2_sf(18.307038053275146, 10.0) - 0.05).abs() < 1e-12);
        assert!((chi2_sf(2.0, 2.0) - (-1.0f64).exp()).abs() < 1e-14);
        // Wilson–Hilferty for many degrees of freedom: 95% point of χ²(5000) ≈ 5165.6.
        assert!((chi2_sf(5165.6, 5000.0) - 0.05).abs() < 2e-3);
        assert_eq!(chi2_sf(0.0, 3.0), 1.0);
        assert_eq!(chi2_sf(f64::INFINITY, 3.0), 0.0);
    }
}

#[cfg(test)]
mod bench {
    use super::*;

    /// `cargo test --release --lib ml::bench -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn pass_costs() {
        let n = 1_000_000;
        let time: Vec<f64> = (1..=n).map(|i| 1.48 * i as f64).collect();
        let period = vec![1.48; n];
        let d: Vec<f64> = (0..n)
            .map(|i| ((i * 7919) % 1000) as f64 * 1e-3 - 0.5)
            .collect();
        let series = Series::new(&time, &period, &d, Increments::Given).unwrap();
        let a = 4.8e-4 * series.h_s;
        let time_it = |name: &str, f: &dyn Fn() -> f64| {
            let t = std::time::Instant::now();
            let mut acc = 0.0;
            for _ in 0..5 {
                acc += f();
            }
            println!(
                "{name}: {:.2} ms ({acc:.3})",
                t.elapsed().as_secs_f64() * 1e3 / 5.0
            );
        };
        time_it("four", &|| {
            evaluate(&series, Mean::Four, a, 0.1, false, None).log_likelihood
        });
        time_it("four+derivative", &|| {
            evaluate(&series, Mean::Four, a, 0.1, true, None).log_likelihood
        });
        time_it("three", &|| {
            evaluate(&series, Mean::Three, a, 0.1, false, None).log_likelihood
        });
        time_it("quadratic", &|| {
            evaluate(&series, Mean::Quadratic, a, 0.1, false, None).log_likelihood
        });
        time_it("linear", &|| {
            evaluate(&series, Mean::Linear, a, 0.1, false, None).log_likelihood
        });
        let mut warm = Warm::default();
        let _ = evaluate(&series, Mean::Four, a, 0.1, true, Some(&mut warm));
        let warm = std::cell::RefCell::new(warm);
        time_it("four, preconditioned, same κ", &|| {
            let mut w = warm.borrow_mut();
            evaluate(&series, Mean::Four, a * 1.001, 0.1, true, Some(&mut w)).log_likelihood
        });
        let k = std::cell::Cell::new(0.1);
        time_it("four, preconditioned, new κ", &|| {
            k.set(k.get() * 1.01);
            let mut w = warm.borrow_mut();
            evaluate(&series, Mean::Four, a, k.get(), true, Some(&mut w)).log_likelihood
        });
        time_it("LDL fill", &|| {
            let mut l = Ldl::default();
            l.fill(&series, 0.2);
            l.log_det
        });
        time_it("series", &|| {
            Series::new(&time, &period, &d, Increments::Given)
                .map(|s| s.h_s)
                .unwrap_or(0.0)
        });
        time_it("exp only", &|| {
            let mut e = ExpColumns::new(a);
            (0..series.len()).map(|i| e.next(series.s(i)).0).sum()
        });
        time_it("moments", &|| moment_sigma2(&series));
    }
}
