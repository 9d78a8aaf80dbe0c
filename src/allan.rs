//! Allan deviation of rate (frequency) data and gyro noise identification.
//!
//! Input is *rate* data `y_i`, i = 0..n−1, one sample per interval τ0 (for
//! rlg-sfc: ω_i in deg/h, one per revolution, τ0 = the mean period in s).
//! With the cumulative sums `S_0 = 0`, `S_k = Σ_{i<k} y_i` the τ = mτ0
//! averages are `ȳ_k(m) = (S_{k+m} − S_k)/m`, and each Allan variance costs
//! O(n) whatever m is:
//!
//! - overlapping (NIST SP 1065 Eq. 11, frequency form):
//!   `σ²(mτ0) = 1/(2T) Σ_{k=0}^{T−1} (ȳ_{k+m} − ȳ_k)²`, `T = n − 2m + 1`;
//! - non-overlapping ("normal", SP 1065 Eq. 9): the same at k = 0, m, 2m, …,
//!   `T = ⌊n/m⌋ − 1` terms.
//!
//! The data are centred on their mean before summing (this does not change
//! any σ², and keeps the prefix sums small).
//!
//! # Confidence intervals
//!
//! `σ̂²·edf/σ² ~ χ²(edf)`, so the interval of coverage c is
//! `[σ̂·√(edf/χ²_{(1+c)/2}), σ̂·√(edf/χ²_{(1−c)/2})]` (SP 1065 §5.3).
//! `ci68` uses c = 0.682689 (±1σ of a normal), `ci95` c = 0.95.
//! The χ² quantile is computed by Newton iteration on the regularized
//! incomplete gamma function P(df/2, x/2) (series / Lentz continued
//! fraction, Lanczos ln Γ), started from Wilson–Hilferty; relative accuracy
//! ≈ 1e−12 or better for 0.1 ≤ df ≤ 1e6 (checked against SciPy in the
//! tests), far below the uncertainty of any EDF approximation.
//!
//! # Noise type at each τ
//!
//! [`allan_curve`] identifies the power-law type (`S_y(f) ∝ f^α`,
//! [`PowerLawNoise`]) at every m by the lag-1 autocorrelation method of
//! Riley & Greenhall (2004), for frequency data as in NIST's allantools
//! (`autocorr_noise_id`), [`lag1_noise_id`]:
//!
//! 1. the τ-averages `z_k = ȳ_k(m)`, less their least-squares line in k;
//! 2. `r1` = their lag-1 autocorrelation (about the mean),
//!    `ρ = r1/(1 + r1)`;
//! 3. while `ρ ≥ 0.25` and fewer than d_max = 2 differences were taken:
//!    difference the series and return to 2;
//! 4. `α = −round(2ρ) − 2d`, clamped to −2 … +2 (white PM, flicker PM,
//!    white FM, flicker FM, random-walk FM); `rho`, d and the unrounded
//!    `−2(ρ + d)` are in [`NoiseId`].
//!
//! It needs ⌊n/m⌋ ≥ [`NOISE_ID_MIN_AVERAGES`] = 30 averages; a point with
//! fewer takes the type of the largest m that had enough (white FM if none
//! had). The identified type is `noise` of each [`AllanPoint`]. Two
//! choices differ from allantools (numbers from 500 simulated series of
//! 4000 samples each kind):
//!
//! - *every phase.* "Lag 1" of the averages is lag m of the averages
//!   `z_k` started at every k, so the sums run over all m phases of the
//!   block averages instead of one. For white PM the phases are nearly
//!   independent: at m = 16–128 (250–31 averages) one phase called 5–37 %
//!   of the white-PM series flicker PM, all phases none;
//! - *never whiter at longer τ.* The type at m is the redder of the one
//!   identified there and the one at m/2. For a sum of independent
//!   power-law noises the term that dominates σ²(τ) can only move to
//!   smaller α as τ grows (σ²(τ) ∝ τ^(−α−1) for −3 < α ≤ 1, τ⁻² for α = 2);
//!   at 30–60 averages r1 has a standard deviation of 0.13–0.18, and
//!   without the rule 5–21 % of white-FM series were called flicker PM at
//!   m = 64–128, whose Table 5 EDF is ≈ 8× too large there (coverage
//!   81–87 % from m = 128 on).
//!   A type red at short τ (a drift, a slow oscillation) thus keeps the
//!   intervals at longer τ wide, on the safe side.
//!
//! All of it is read from the prefix sums: the line from sums that
//! telescope (O(m)), the correlation in one pass over `S_k, S_{k+m},
//! S_{k+2m}` (about the cost of the variance itself), and the differences
//! red noise needs from the same sums where they are read (nothing as long
//! as the run is stored beside the prefix sums). O(n) per point.
//!
//! # Equivalent degrees of freedom
//!
//! The curve's points use [`edf_allan`] for their type:
//!
//! - **white FM** (angle random walk), exact for Gaussian data
//!   ([`edf_overlapping_white_fm_exact`]): the `T = n − 2m + 1` differences
//!   `d_k = ȳ_{k+m} − ȳ_k = (1/m)(Σ_{i<m} y_{k+m+i} − Σ_{i<m} y_{k+i})` have
//!   autocovariance `R(0) = 2σ²/m`, `R(l) = (2m − 3l)σ²/m²` for
//!   0 ≤ l ≤ m and `−(2m − l)σ²/m²` for m ≤ l ≤ 2m (count the overlapping
//!   samples of equal and of opposite sign), 0 beyond; the `d_k²` then have
//!   correlation `ρ_l²` and `edf = 2E²/Var = T²/(T + 2 Σ_{l≥1} (T − l) ρ_l²)`
//!   (O(m));
//! - **white PM** (white angle noise: `y_i = (x_{i+1} − x_i)/τ0`, x white),
//!   exact ([`edf_overlapping_white_pm_exact`]): `d_k ∝ x_{k+2m} − 2x_{k+m} +
//!   x_k` has variance 6σ_x²/τ², correlation −2/3 at lag m, 1/6 at lag 2m
//!   and none elsewhere;
//! - **flicker PM, flicker FM, random-walk FM**: the simple approximations
//!   of NIST SP 1065 §5.3 Table 5 (Howe, Allan & Barnes 1981), with
//!   N = n + 1 phase points ([`edf_overlapping`]).
//!
//! Both exact EDFs are checked against the full covariance of the `d_k`
//! (to 1e−12) and against the Monte Carlo variance of σ̂² in the tests.
//! Table 5's white-FM formula `[3(N−1)/(2m) − 2(N−2)/N] · 4m²/(4m²+5)` is
//! within 3 % of the exact one for most m, but 6 % low at m ≈ n/3 for
//! n = 12 345. [`overlapping_adev`] (a single τ, no identification) uses
//! the exact white-FM EDF; the `_with_noise` functions the EDF of the type
//! given. Coverage of the 95 % interval (1000 series of 4096, m = 1 …
//! 1024): 94.5–96.3 % at every m on white PM, 93.8–96.8 % on white FM;
//! with the white-FM EDF at every τ on white PM, 91.4 % at m = 1, 98.6 %
//! at m = 4, ≥ 99.9 % from m = 8.
//! Where the EDF is small (m ≈ n/4 … n/3 on white FM, edf 2.7–4) the χ²
//! interval over-covers even with the exact EDF (96.9–97.4 %): σ̂² is a
//! few unequal χ² terms, less skewed than χ²(edf).
//!
//! Non-overlapping: exact for white FM: consecutive differences have
//! lag-1 correlation −1/2 and none beyond, so `edf = T²/(T + (T−1)/2)`.
//!
//! Values are clamped to ≥ 1.
//!
//! # Gyro noise terms (IEEE Std 952-1997 Annex C, IEEE Std 647)
//!
//! Units: σ in deg/h, τ in s for the curve, τ_h = τ/3600 in h where noted.
//! deg/h and arcsec/s are numerically identical.
//!
//! | term | σ²(τ) | coefficient |
//! |---|---|---|
//! | white angle noise (quantization-like) | `3 Q²/τ²` (τ in s) | Q = σ_φ, arcsec RMS per sample |
//! | angle random walk | `N²/τ_h` | N, deg/√h |
//! | bias instability (flicker) | `(0.664 B)²` | B, deg/h |
//! | rate random walk | `K² τ_h/3` | K, deg/h/√h |
//! | rate ramp | `R² τ_h²/2` | R, deg/h/h |
//!
//! *White angle noise constant.* If the rate is formed from angle readings
//! with independent errors φ_i of RMS σ_φ, `y_i = (φ_{i+1} − φ_i)/τ0 + …`,
//! then `ȳ_k(m) = (φ_{k+m} − φ_k)/(mτ0)`, `ȳ_{k+m} − ȳ_k =
//! (φ_{k+2m} − 2φ_{k+m} + φ_k)/τ` with variance `6σ_φ²/τ²`, hence
//! `σ²(τ) = 3σ_φ²/τ²` **exactly, for every m ≥ 1**, overlapping or not: the
//! IEEE quantization coefficient Q equals σ_φ for this sampling. A unit test
//! verifies the √3 by simulation.
//!
//! *ARW convention.* `N[deg/√h] = σ(τ)[deg/h] · √(τ[h])` on the −1/2 slope;
//! white rate noise of RMS σ_w per sample gives `N = σ_w·√(τ0[h])`.
//!
//! *Bias instability.* The flicker floor is `σ = √(2 ln 2/π)·B = 0.66428·B`;
//! IEEE Std 952 rounds the factor to 0.664, as does this module:
//! `B = σ_min/0.664`.
//!
//! [`noise_figures`] fits all five terms at once by non-negative weighted
//! least squares on σ² (weights edf/σ⁴, iteratively re-weighted with the
//! model), and also reports single-point readings for comparison.
//!
//! # References
//!
//! - W. J. Riley, *Handbook of Frequency Stability Analysis*, NIST Special
//!   Publication 1065 (2008): §5.2 (AVAR), §5.3 (confidence, Table 5 EDF),
//!   §5.6 (noise identification), §12 (the "1000-point" test data,
//!   Table 31).
//! - W. J. Riley, C. A. Greenhall, "Power law noise identification using
//!   the lag 1 autocorrelation", Proc. 18th European Frequency and Time
//!   Forum (EFTF), 2004.
//! - A. Wallin et al., allantools (`autocorr_noise_id`, `edf_simple`),
//!   https://github.com/aewallin/allantools.
//! - IEEE Std 952-1997, *Specification format guide and test procedure for
//!   single-axis interferometric fiber optic gyros*, Annex C (Allan
//!   variance noise terms); IEEE Std 647-2006 (same for laser gyros).
//! - D. A. Howe, D. W. Allan, J. A. Barnes, "Properties of signal sources and
//!   measurement methods", Proc. 35th Freq. Control Symp., 1981.
//! - E. B. Wilson, M. M. Hilferty, "The distribution of chi-square",
//!   PNAS 17 (1931).

use crate::passes::{for_each_block, ROWS_PER_CALL};
use serde::{Deserialize, Serialize};

/// IEEE Std 952/647 factor between the flicker floor and the bias
/// instability: `σ_min = 0.664·B` (exactly √(2 ln 2/π) = 0.664282).
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.664;

/// `σ(τ) = √3·σ_φ/τ` for white angle noise of RMS σ_φ per sample (see the
/// module docs; exact for this sampling).
pub const WHITE_ANGLE_FACTOR: f64 = 1.732_050_807_568_877_2;

/// Coverage of `ci68`: P(|Z| < 1) for a standard normal.
pub const COVERAGE_68: f64 = 0.682_689_492_137_085_9;
/// Coverage of `ci95`.
pub const COVERAGE_95: f64 = 0.95;

const SECONDS_PER_HOUR: f64 = 3600.0;

/// One point of an Allan deviation curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AllanPoint {
    /// τ = m·τ0 (s).
    pub tau_s: f64,
    /// σ(τ), in the units of the rate data.
    pub adev: f64,
    /// Averaging factor.
    pub m: usize,
    /// Number of squared differences averaged.
    pub n_terms: usize,
    /// Equivalent degrees of freedom of σ̂².
    pub edf: f64,
    /// 68.27 % χ² interval for σ: `[lo, hi]`.
    pub ci68: [f64; 2],
    /// 95 % χ² interval for σ: `[lo, hi]`.
    pub ci95: [f64; 2],
    /// Noise type whose EDF `edf` is (identified by the lag-1
    /// autocorrelation in [`allan_curve`], given in the `_with_noise`
    /// functions); serialized `"white_pm"`, `"flicker_pm"`, `"white_fm"`,
    /// `"flicker_fm"` or `"random_walk_fm"`.
    #[serde(default)]
    pub noise: PowerLawNoise,
}

/// Power-law noise type assumed for the EDF (`S_y(f) ∝ f^α`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PowerLawNoise {
    /// α = +2: white phase (angle) noise.
    WhitePm,
    /// α = +1: flicker phase noise.
    FlickerPm,
    /// α = 0: white frequency (rate) noise = angle random walk.
    #[default]
    WhiteFm,
    /// α = −1: flicker frequency noise = bias instability.
    FlickerFm,
    /// α = −2: random-walk frequency noise = rate random walk.
    RandomWalkFm,
}

impl PowerLawNoise {
    /// The five types, from α = +2 to α = −2.
    pub const ALL: [PowerLawNoise; 5] = [
        PowerLawNoise::WhitePm,
        PowerLawNoise::FlickerPm,
        PowerLawNoise::WhiteFm,
        PowerLawNoise::FlickerFm,
        PowerLawNoise::RandomWalkFm,
    ];

    /// The exponent α of `S_y(f) ∝ f^α`.
    pub fn alpha(self) -> i32 {
        match self {
            PowerLawNoise::WhitePm => 2,
            PowerLawNoise::FlickerPm => 1,
            PowerLawNoise::WhiteFm => 0,
            PowerLawNoise::FlickerFm => -1,
            PowerLawNoise::RandomWalkFm => -2,
        }
    }

    /// The type of exponent α rounded to the nearest integer and clamped
    /// to −2 … +2 (None for NaN).
    pub fn from_alpha(alpha: f64) -> Option<PowerLawNoise> {
        if alpha.is_nan() {
            return None;
        }
        let a = alpha.round().clamp(-2.0, 2.0) as i32;
        PowerLawNoise::ALL.into_iter().find(|t| t.alpha() == a)
    }
}

/// EDF of the overlapping Allan variance, NIST SP 1065 §5.3 Table 5
/// (Howe, Allan & Barnes 1981), for `n_rate` rate samples (N = n_rate + 1
/// phase points) and averaging factor m. Clamped to ≥ 1; NaN if m < 1 or
/// n_rate < 2m.
pub fn edf_overlapping(noise: PowerLawNoise, n_rate: usize, m: usize) -> f64 {
    if m == 0 || n_rate < 2 * m {
        return f64::NAN;
    }
    let n = (n_rate + 1) as f64;
    let m = m as f64;
    let edf = match noise {
        PowerLawNoise::WhitePm => (n + 1.0) * (n - 2.0 * m) / (2.0 * (n - m)),
        PowerLawNoise::FlickerPm => {
            let a = ((n - 1.0) / (2.0 * m)).ln();
            let b = ((2.0 * m + 1.0) * (n - 1.0) / 4.0).ln();
            (a * b).max(0.0).sqrt().exp()
        }
        PowerLawNoise::WhiteFm => {
            (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * 4.0 * m * m / (4.0 * m * m + 5.0)
        }
        PowerLawNoise::FlickerFm => {
            if m == 1.0 {
                2.0 * (n - 2.0) / (2.3 * n - 4.9)
            } else {
                5.0 * n * n / (4.0 * m * (n + 3.0 * m))
            }
        }
        PowerLawNoise::RandomWalkFm => {
            (n - 2.0) / (m * (n - 3.0).powi(2))
                * ((n - 1.0).powi(2) - 3.0 * m * (n - 1.0) + 4.0 * m * m)
        }
    };
    if edf.is_finite() {
        edf.max(1.0)
    } else {
        1.0
    }
}

/// Exact EDF of the non-overlapping Allan variance for white FM:
/// `T = ⌊n_rate/m⌋ − 1` differences with lag-1 correlation −1/2, so
/// `edf = T²/(T + (T−1)/2)`. NaN if fewer than two averages.
pub fn edf_non_overlapping_white_fm(n_rate: usize, m: usize) -> f64 {
    if m == 0 || n_rate / m < 2 {
        return f64::NAN;
    }
    edf_from_correlations(n_rate / m - 1, &[-0.5])
}

/// Exact EDF of the overlapping Allan variance for white FM (white rate
/// noise, angle random walk) of Gaussian data: the `T = n_rate − 2m + 1`
/// differences `d_k = ȳ_{k+m} − ȳ_k` have correlation
/// `ρ(l) = (2m − 3l)/(2m)` for 0 ≤ l ≤ m, `−(2m − l)/(2m)` for
/// m ≤ l ≤ 2m and 0 beyond (module docs), and
/// `edf = T²/(T + 2 Σ_{l≥1} (T − l) ρ_l²)`. O(m). NaN if m < 1 or
/// n_rate < 2m.
pub fn edf_overlapping_white_fm_exact(n_rate: usize, m: usize) -> f64 {
    if m == 0 || n_rate < 2 * m {
        return f64::NAN;
    }
    let mf = m as f64;
    let rho = |l: usize| {
        let l = l as f64;
        if l <= mf {
            (2.0 * mf - 3.0 * l) / (2.0 * mf)
        } else {
            -(2.0 * mf - l) / (2.0 * mf)
        }
    };
    edf_from_correlation_fn(n_rate - 2 * m + 1, (1..2 * m).map(|l| (l, rho(l))))
}

/// Exact EDF of the overlapping Allan variance for white PM (white angle
/// noise: rates `y_i = (x_{i+1} − x_i)/τ0` of white, Gaussian `x`): the
/// differences `d_k ∝ x_{k+2m} − 2x_{k+m} + x_k` are correlated only at
/// lags m (`ρ = −2/3`) and 2m (`ρ = 1/6`). NaN if m < 1 or n_rate < 2m.
pub fn edf_overlapping_white_pm_exact(n_rate: usize, m: usize) -> f64 {
    if m == 0 || n_rate < 2 * m {
        return f64::NAN;
    }
    edf_from_correlation_fn(
        n_rate - 2 * m + 1,
        [(m, -2.0 / 3.0), (2 * m, 1.0 / 6.0)].into_iter(),
    )
}

/// The EDF of the overlapping Allan variance that the curve uses for a
/// noise type: exact for white PM ([`edf_overlapping_white_pm_exact`]) and
/// white FM ([`edf_overlapping_white_fm_exact`]), NIST SP 1065 Table 5
/// ([`edf_overlapping`]) for flicker PM, flicker FM and random-walk FM.
/// Clamped to ≥ 1; NaN if m < 1 or n_rate < 2m.
pub fn edf_allan(noise: PowerLawNoise, n_rate: usize, m: usize) -> f64 {
    let edf = match noise {
        PowerLawNoise::WhitePm => edf_overlapping_white_pm_exact(n_rate, m),
        PowerLawNoise::WhiteFm => edf_overlapping_white_fm_exact(n_rate, m),
        _ => return edf_overlapping(noise, n_rate, m),
    };
    if edf.is_nan() {
        edf
    } else {
        edf.max(1.0)
    }
}

/// EDF of a mean of T squared, stationary Gaussian terms with
/// correlation `rho[l]` at lag l = 1, 2, … (zero beyond):
/// `edf = T² / (T + 2 Σ_l (T−l) ρ_l²)`.
fn edf_from_correlations(t: usize, rho: &[f64]) -> f64 {
    edf_from_correlation_fn(t, rho.iter().enumerate().map(|(i, &r)| (i + 1, r)))
}

/// [`edf_from_correlations`] with the correlations as (lag ≥ 1, ρ) pairs;
/// lags ≥ T (no pair of terms that far apart) are skipped.
fn edf_from_correlation_fn(t: usize, rho: impl Iterator<Item = (usize, f64)>) -> f64 {
    let tf = t as f64;
    let s = rho
        .filter(|&(l, _)| l >= 1 && l < t)
        .fold(tf, |s, (l, r)| s + 2.0 * (tf - l as f64) * r * r);
    tf * tf / s
}

/// `[lo, hi]` χ² confidence interval of coverage `coverage` for a deviation
/// `adev` whose variance has `edf` degrees of freedom:
/// `lo = σ̂·√(edf/χ²_{(1+c)/2}(edf))`, `hi = σ̂·√(edf/χ²_{(1−c)/2}(edf))`.
pub fn confidence_interval(adev: f64, edf: f64, coverage: f64) -> [f64; 2] {
    let hi_q = chi2_quantile(0.5 * (1.0 + coverage), edf);
    let lo_q = chi2_quantile(0.5 * (1.0 - coverage), edf);
    [adev * (edf / hi_q).sqrt(), adev * (edf / lo_q).sqrt()]
}

/// Centred prefix sums `S_0 = 0, S_k = Σ_{i<k} (y_i − ȳ)`; None if the data
/// are empty or not all finite.
fn prefix_sums(rate: &[f64]) -> Option<Vec<f64>> {
    prefix_sums_of(rate.len(), |i| rate[i])
}

/// [`prefix_sums`] of the `n` values `y(0), y(1), …` (each asked for once,
/// in order), for a series that is made as it is summed rather than
/// stored (the corrected rate): the same sums, bit for bit, as of the
/// values collected first, in one array of n + 1 values.
fn prefix_sums_of(n: usize, y: impl FnMut(usize) -> f64) -> Option<Vec<f64>> {
    prefix_sums_and_spread_of(n, y, false).map(|(s, _)| s)
}

/// [`prefix_sums_of`], and when `spread` the standard deviation of the
/// values ([`crate::stats::std_dev`], bit for bit), taken while they are
/// stored, before they are summed.
fn prefix_sums_and_spread_of(
    n: usize,
    mut y: impl FnMut(usize) -> f64,
    spread: bool,
) -> Option<(Vec<f64>, f64)> {
    let mut s = Vec::new();
    s.try_reserve_exact(n + 1).ok()?;
    s.push(0.0);
    let (mut finite, mut sum) = (true, 0.0);
    for_each_block(0..n, |b| {
        for i in b {
            let v = y(i);
            finite &= v.is_finite();
            sum += v;
            s.push(v);
        }
    });
    if n == 0 || !finite {
        return None;
    }
    let std_dev = if spread {
        crate::stats::std_dev(&s[1..])
    } else {
        f64::NAN
    };
    let mean = sum / n as f64;
    let mut acc = 0.0;
    for_each_block(1..n + 1, |b| {
        for v in &mut s[b] {
            acc += *v - mean;
            *v = acc;
        }
    });
    Some((s, std_dev))
}

/// Σ d_k² over k = 0, stride, 2·stride, … with k + 2m ≤ n, where
/// `d_k = (S_{k+2m} − 2S_{k+m} + S_k)/m`; returns (sum, count).
fn sum_sq_diffs(s: &[f64], m: usize, stride: usize) -> (f64, usize) {
    let n = s.len() - 1;
    let inv_m = 1.0 / m as f64;
    if n < 2 * m {
        return (0.0, 0);
    }
    let count = (n - 2 * m) / stride + 1;
    if stride != 1 {
        let sum = (0..count)
            .map(|i| {
                let k = i * stride;
                let d = (s[k + 2 * m] - 2.0 * s[k + m] + s[k]) * inv_m;
                d * d
            })
            .sum();
        return (sum, count);
    }
    // Overlapping: every k, in four interleaved partial sums (one pass per
    // τ over a million points is the Allan curve's whole cost).
    let (a, b, c) = (&s[..count], &s[m..m + count], &s[2 * m..2 * m + count]);
    let mut acc = [0.0f64; 4];
    let whole = count / 4 * 4;
    for i in (0..whole).step_by(4) {
        for l in 0..4 {
            let d = c[i + l] - 2.0 * b[i + l] + a[i + l];
            acc[l] += d * d;
        }
    }
    let tail: f64 = (whole..count)
        .map(|i| {
            let d = c[i] - 2.0 * b[i] + a[i];
            d * d
        })
        .sum();
    let sum = ((acc[0] + acc[2]) + (acc[1] + acc[3]) + tail) * (inv_m * inv_m);
    (sum, count)
}

fn make_point(
    tau_s: f64,
    avar: f64,
    m: usize,
    n_terms: usize,
    edf: f64,
    noise: PowerLawNoise,
) -> AllanPoint {
    let adev = avar.max(0.0).sqrt();
    AllanPoint {
        tau_s,
        adev,
        m,
        n_terms,
        edf,
        ci68: confidence_interval(adev, edf, COVERAGE_68),
        ci95: confidence_interval(adev, edf, COVERAGE_95),
        noise,
    }
}

fn valid_tau0(tau0_s: f64) -> bool {
    tau0_s.is_finite() && tau0_s > 0.0
}

fn overlapping_from_prefix(
    s: &[f64],
    tau0_s: f64,
    m: usize,
    noise: PowerLawNoise,
) -> Option<AllanPoint> {
    let n = s.len() - 1;
    if m == 0 || n < 2 * m {
        return None;
    }
    let (sum, count) = sum_sq_diffs(s, m, 1);
    let edf = edf_allan(noise, n, m);
    Some(make_point(
        m as f64 * tau0_s,
        sum / (2.0 * count as f64),
        m,
        count,
        edf,
        noise,
    ))
}

/// Overlapping Allan deviation at τ = m·τ0 of rate data sampled every τ0
/// (s), with the exact white-FM EDF (no identification at a single τ: use
/// [`allan_curve`] for that). None if m = 0, n < 2m, τ0 ≤ 0 or any value
/// is not finite.
pub fn overlapping_adev(rate: &[f64], tau0_s: f64, m: usize) -> Option<AllanPoint> {
    overlapping_adev_with_noise(rate, tau0_s, m, PowerLawNoise::WhiteFm)
}

/// [`overlapping_adev`] with the EDF for a chosen noise type
/// ([`edf_allan`]).
pub fn overlapping_adev_with_noise(
    rate: &[f64],
    tau0_s: f64,
    m: usize,
    noise: PowerLawNoise,
) -> Option<AllanPoint> {
    if !valid_tau0(tau0_s) {
        return None;
    }
    overlapping_from_prefix(&prefix_sums(rate)?, tau0_s, m, noise)
}

/// Non-overlapping ("normal") Allan deviation at τ = m·τ0 from
/// ⌊n/m⌋ adjacent averages (a trailing partial block is dropped), with the
/// exact white-FM EDF. None if fewer than two averages fit.
pub fn non_overlapping_adev(rate: &[f64], tau0_s: f64, m: usize) -> Option<AllanPoint> {
    if !valid_tau0(tau0_s) || m == 0 || rate.len() / m < 2 {
        return None;
    }
    let s = prefix_sums(rate)?;
    let (sum, count) = sum_sq_diffs(&s, m, m);
    let edf = edf_non_overlapping_white_fm(rate.len(), m);
    Some(make_point(
        m as f64 * tau0_s,
        sum / (2.0 * count as f64),
        m,
        count,
        edf,
        PowerLawNoise::WhiteFm,
    ))
}

/// Octave-spaced averaging factors m = 1, 2, 4, … ≤ n/3.
pub fn octave_factors(n: usize) -> Vec<usize> {
    let mut ms = Vec::new();
    let mut m = 1usize;
    while m <= n / 3 {
        ms.push(m);
        m *= 2;
    }
    ms
}

/// Overlapping Allan deviation curve at m = 1, 2, 4, … ≤ n/3 (τ from one
/// sample to a third of the run), each point with the EDF of the noise
/// type identified at its τ (module docs, "Noise type at each τ"). Empty if
/// n < 3 or the input is invalid. O(n) per point.
pub fn allan_curve(rate: &[f64], tau0_s: f64) -> Vec<AllanPoint> {
    if !valid_tau0(tau0_s) {
        return Vec::new();
    }
    curve_from_prefix(prefix_sums(rate), tau0_s)
}

/// [`allan_curve`] of the `n` rates `rate(0), rate(1), …`, made as they
/// are summed (each asked for once, in order) instead of read from a
/// stored series: the same curve, bit for bit, as of the rates collected
/// first, without the series beside the curve's prefix sums.
pub fn allan_curve_of(n: usize, rate: impl FnMut(usize) -> f64, tau0_s: f64) -> Vec<AllanPoint> {
    if !valid_tau0(tau0_s) {
        return Vec::new();
    }
    curve_from_prefix(prefix_sums_of(n, rate), tau0_s)
}

/// [`allan_curve_of`], and the standard deviation of the rates
/// ([`crate::stats::std_dev`] of them, bit for bit) from the same visit;
/// `None` when there is no curve (too few rates, τ0 ≤ 0, a value not
/// finite).
pub fn allan_curve_and_std_dev_of(
    n: usize,
    rate: impl FnMut(usize) -> f64,
    tau0_s: f64,
) -> (Vec<AllanPoint>, Option<f64>) {
    if !valid_tau0(tau0_s) {
        return (Vec::new(), None);
    }
    match prefix_sums_and_spread_of(n, rate, true) {
        Some((s, std_dev)) => (curve_from_prefix(Some(s), tau0_s), Some(std_dev)),
        None => (Vec::new(), None),
    }
}

/// [`allan_curve`] from the prefix sums of the rates (`None`: no curve).
fn curve_from_prefix(s: Option<Vec<f64>>, tau0_s: f64) -> Vec<AllanPoint> {
    let Some(s) = s else {
        return Vec::new();
    };
    let total = sum_all(&s);
    let mut noise: Option<PowerLawNoise> = None;
    octave_factors(s.len() - 1)
        .into_iter()
        .filter_map(|m| {
            // Once random-walk FM, nothing redder is left to find.
            if noise != Some(PowerLawNoise::RandomWalkFm) {
                if let Some(id) = lag1_noise_id_from_prefix(&s, total, m) {
                    noise = Some(match noise {
                        Some(prev) if prev.alpha() < id.noise.alpha() => prev,
                        _ => id.noise,
                    });
                }
            }
            overlapping_from_prefix(&s, tau0_s, m, noise.unwrap_or_default())
        })
        .collect()
}

/// [`allan_curve`] with the EDF for one chosen noise type at every τ
/// ([`edf_allan`]), no identification.
pub fn allan_curve_with_noise(rate: &[f64], tau0_s: f64, noise: PowerLawNoise) -> Vec<AllanPoint> {
    if !valid_tau0(tau0_s) {
        return Vec::new();
    }
    let Some(s) = prefix_sums(rate) else {
        return Vec::new();
    };
    octave_factors(rate.len())
        .into_iter()
        .filter_map(|m| overlapping_from_prefix(&s, tau0_s, m, noise))
        .collect()
}

// ---------------------------------------------------------------------------
// Power-law noise type at one τ (lag-1 autocorrelation)

/// Fewest non-overlapping τ-averages ⌊n/m⌋ with which the lag-1
/// autocorrelation identifies a noise type (Riley & Greenhall 2004).
pub const NOISE_ID_MIN_AVERAGES: usize = 30;

/// Most differences taken by the identification (2 for the Allan
/// variance: it reaches α = −2).
pub const NOISE_ID_MAX_DIFFERENCES: usize = 2;

/// Noise type at one averaging factor, by the lag-1 autocorrelation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseId {
    /// The identified type: α = −round(2ρ) − 2d, clamped to −2 … +2.
    pub noise: PowerLawNoise,
    /// The unrounded estimate `−2(ρ + d)`.
    pub alpha: f64,
    /// `ρ = r1/(1 + r1)` of the last series examined.
    pub rho: f64,
    /// Number of differences taken.
    pub d: usize,
}

/// Power-law noise type of rate data at τ = m·τ0 by the lag-1
/// autocorrelation of the τ-averages (module docs, "Noise type at each
/// τ"). None if m = 0, fewer than [`NOISE_ID_MIN_AVERAGES`] averages fit,
/// a value is not finite or the data are constant. O(n).
pub fn lag1_noise_id(rate: &[f64], m: usize) -> Option<NoiseId> {
    let s = prefix_sums(rate)?;
    lag1_noise_id_from_prefix(&s, sum_all(&s), m)
}

/// [`lag1_noise_id`] from the prefix sums `s` and `total = Σ_j S_j`
/// ([`sum_all`]).
fn lag1_noise_id_from_prefix(s: &[f64], total: f64, m: usize) -> Option<NoiseId> {
    let n = s.len() - 1;
    if m == 0 || n / m < NOISE_ID_MIN_AVERAGES {
        return None;
    }
    // τ-averages at every start k (all m phases of the block averages),
    // z_k = S_{k+m} − S_k without the factor 1/m, which does not change a
    // correlation; read from the prefix sums, not stored.
    let len = n - m + 1;
    let (s0, s1, s2) = (&s[..len - m], &s[m..len], &s[2 * m..]);
    // The least-squares line a + b·k through z (frequency drift), from
    // sums that telescope: with H = Σ_{j<m} S_j and E = Σ_{j≥L} S_j (m
    // terms each), Σ_k z_k = E − H and
    // Σ_k k·z_k = −m·Σ_{m≤j<L} S_j + Σ_{j≥L} (j − m)·S_j − Σ_{j<m} j·S_j,
    // where Σ_{m≤j<L} S_j = total − H − E (total: once per curve). O(m).
    let (mut h, mut hj, mut e, mut ej) = (0.0, 0.0, 0.0, 0.0);
    for j in 0..m {
        h += s[j];
        hj += j as f64 * s[j];
        e += s[len + j];
        ej += (len + j - m) as f64 * s[len + j];
    }
    let sz = e - h;
    let skz = -(m as f64) * (total - h - e) + ej - hj;
    let (lf, c) = (len as f64, 0.5 * (len - 1) as f64);
    let stt = lf * (lf * lf - 1.0) / 12.0;
    let slope = if stt > 0.0 { (skz - c * sz) / stt } else { 0.0 };
    let a = sz / lf - slope * c;
    // Pass 2: the lag-m correlation of the residuals u_k = z_k − a − b·k.
    let resid = |k: usize, hi: f64, lo: f64| hi - lo - (a + slope * k as f64);
    let (mut su, mut suu, mut sum_uu_lag) = (0.0, 0.0, 0.0);
    for_each_block(0..len - m, |r| {
        let (x0, x1, x2) = (&s0[r.clone()], &s1[r.clone()], &s2[r.clone()]);
        // Line at k and at k + m, stepped by 4 per chunk.
        let step = 4.0 * slope;
        let mut line = [0.0f64; 4];
        for (l, v) in line.iter_mut().enumerate() {
            *v = a + slope * (r.start + l) as f64;
        }
        let lag = slope * m as f64;
        let (mut a0, mut a1, mut a2) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
        let (c0, c1, c2) = (x0.chunks_exact(4), x1.chunks_exact(4), x2.chunks_exact(4));
        let whole = x0.len() / 4 * 4;
        for ((p0, p1), p2) in c0.zip(c1).zip(c2) {
            for l in 0..4 {
                let u = p1[l] - p0[l] - line[l];
                let w = p2[l] - p1[l] - (line[l] + lag);
                a0[l] += u;
                a1[l] += u * u;
                a2[l] += u * w;
                line[l] += step;
            }
        }
        for i in whole..x0.len() {
            let k = r.start + i;
            let (u, w) = (resid(k, x1[i], x0[i]), resid(k + m, x2[i], x1[i]));
            su += u;
            suu += u * u;
            sum_uu_lag += u * w;
        }
        su += (a0[0] + a0[2]) + (a0[1] + a0[3]);
        suu += (a1[0] + a1[2]) + (a1[1] + a1[3]);
        sum_uu_lag += (a2[0] + a2[2]) + (a2[1] + a2[3]);
    });
    // The last m residuals (no partner at lag m).
    let mut su_tail = 0.0;
    for k in len - m..len {
        let u = resid(k, s[k + m], s[k]);
        su_tail += u;
        suu += u * u;
    }
    let su_head: f64 = (0..m).map(|k| resid(k, s[k + m], s[k])).sum();
    let mean = (su + su_tail) / lf;
    // Σ (u_k − ū)(u_{k+m} − ū) over k < L − m and Σ (u_k − ū)² over all k.
    let num = sum_uu_lag - mean * (su + (su + su_tail - su_head)) + (len - m) as f64 * mean * mean;
    let den = suu - lf * mean * mean;
    let mut r1 = num / den;
    if !(den > 0.0 && r1.is_finite()) {
        return None;
    }
    // Red noise needs differences of the residuals at lag m: level d is
    // z_d(j) = z_{d−1}(j + m) − z_{d−1}(j) for j < L − d·m (z_0 = u), made
    // from the prefix sums where it is read, not stored. (A line
    // differenced is a constant, which the mean removes.)
    let residual = |k: usize| resid(k, s[k + m], s[k]);
    let mut d = 0;
    loop {
        if d > 0 {
            r1 = lag_autocorrelation(
                len.saturating_sub(d * m),
                |j| differenced(&residual, d, m, j),
                m,
            )?;
        }
        let rho = r1 / (1.0 + r1);
        if rho < 0.25 || d >= NOISE_ID_MAX_DIFFERENCES {
            let di = d as f64;
            let noise = PowerLawNoise::from_alpha(-(2.0 * rho).round() - 2.0 * di)
                .unwrap_or(PowerLawNoise::WhitePm);
            return Some(NoiseId {
                noise,
                alpha: -2.0 * (rho + di),
                rho,
                d,
            });
        }
        d += 1;
    }
}

/// Entry `j` of the series `z0` differenced `d` times at lag `m`:
/// `z_d(j) = z_{d−1}(j + m) − z_{d−1}(j)`. The levels used
/// (d ≤ [`NOISE_ID_MAX_DIFFERENCES`]) are spelled out, each `z0` read once
/// and the same operations in the same order as the recursion: a
/// recursive call cannot be inlined, and this is read several times for
/// every τ-average of a red-noise τ.
#[inline(always)]
fn differenced(z0: &impl Fn(usize) -> f64, d: usize, m: usize, j: usize) -> f64 {
    match d {
        0 => z0(j),
        1 => z0(j + m) - z0(j),
        2 => {
            let (z_j, z_m, z_2m) = (z0(j), z0(j + m), z0(j + 2 * m));
            (z_2m - z_m) - (z_m - z_j)
        }
        _ => differenced_deeper(z0, d, m, j),
    }
}

/// [`differenced`] beyond the levels spelled out.
fn differenced_deeper(z0: &impl Fn(usize) -> f64, d: usize, m: usize, j: usize) -> f64 {
    differenced(z0, d - 1, m, j + m) - differenced(z0, d - 1, m, j)
}

/// Σ_j x_j.
fn sum_all(x: &[f64]) -> f64 {
    let mut total = 0.0;
    for_each_block(0..x.len(), |r| {
        total += sum_pairs(&x[r.clone()], &x[r], |u, _| u)
    });
    total
}

/// Σ f(a_i, b_i) over the shorter slice, in four interleaved partial sums
/// (no serial chain of additions: this is most of the identification's
/// cost).
fn sum_pairs(a: &[f64], b: &[f64], f: impl Fn(f64, f64) -> f64) -> f64 {
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(&u, &v)| f(u, v))
        .sum();
    let mut acc = [0.0f64; 4];
    for (u, v) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += f(u[l], v[l]);
        }
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// Autocorrelation of `z` at lag `lag` about its mean:
/// `Σ_{k<L−lag} (z_k − z̄)(z_{k+lag} − z̄) / Σ_{k<L} (z_k − z̄)²`. None if
/// `z` is not longer than `lag` or has no variance.
///
/// The `len` values are `z(0), z(1), …`, made where they are read (a block
/// at a time, into buffers on the stack) instead of stored.
fn lag_autocorrelation(len: usize, z: impl Fn(usize) -> f64, lag: usize) -> Option<f64> {
    if len <= lag {
        return None;
    }
    let (mut at, mut at_lag) = ([0.0f64; ROWS_PER_CALL], [0.0f64; ROWS_PER_CALL]);
    let fill = |buf: &mut [f64; ROWS_PER_CALL], b: std::ops::Range<usize>| -> usize {
        let n = b.len();
        for (v, k) in buf.iter_mut().zip(b) {
            *v = z(k);
        }
        n
    };
    let mut sum = 0.0;
    for_each_block(0..len, |b| {
        let n = fill(&mut at, b);
        sum += sum_pairs(&at[..n], &at[..n], |u, _| u)
    });
    let mean = sum / len as f64;
    let (mut num, mut den) = (0.0, 0.0);
    for_each_block(0..len, |b| {
        let n = fill(&mut at, b);
        let u = &at[..n];
        den += sum_pairs(u, u, |x, _| (x - mean) * (x - mean));
    });
    for_each_block(0..len - lag, |b| {
        let n = fill(&mut at, b.clone());
        fill(&mut at_lag, b.start + lag..b.end + lag);
        num += sum_pairs(&at[..n], &at_lag[..n], |x, y| (x - mean) * (y - mean));
    });
    let r = num / den;
    (den > 0.0 && r.is_finite()).then_some(r)
}

// ---------------------------------------------------------------------------
// Noise identification

/// Noise coefficients of gyro rate data (deg/h, τ in s) identified from an
/// Allan deviation curve. The main fields come from the five-term fit
/// (see [`noise_figures`]); `read` holds single-point readings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseFigures {
    /// Angle random walk N (deg/√h): `σ² ∋ N²/τ_h`.
    pub arw_deg_per_sqrt_h: f64,
    /// Bias instability B (deg/h): `σ² ∋ (0.664 B)²`.
    pub bias_instability_deg_h: f64,
    /// White angle noise σ_φ = Q (arcsec RMS per sample): `σ² ∋ 3σ_φ²/τ²`.
    pub white_angle_noise_arcsec: f64,
    /// Rate random walk K (deg/h/√h): `σ² ∋ K² τ_h/3`.
    pub rate_random_walk_deg_h_per_sqrt_h: f64,
    /// Rate ramp R (deg/h/h): `σ² ∋ R² τ_h²/2`.
    pub rate_ramp_deg_h_per_h: f64,
    /// Number of curve points fitted.
    pub fit_points: usize,
    /// RMS of ln(σ̂/σ_model) over the fitted points.
    pub fit_rms_log_residual: f64,
    /// Mean of `z_j² = ln(σ̂_j²/σ²_model)² · edf_j/2` (Var ln σ̂² ≈ 2/edf):
    /// ≈ 1 when the model explains the curve within its statistics.
    pub fit_reduced_chi2: f64,
    /// Single-point readings of the curve.
    pub read: PointReadings,
    /// How the figures were obtained.
    pub method: String,
    /// Warnings about what the curve does not resolve.
    pub notes: Vec<String>,
}

/// Coefficients read at single points of the curve (the textbook way).
/// Local log-log slopes are central differences over the neighbouring
/// points (one-sided at the ends). Single points are noisy where the EDF is
/// small; prefer the fitted figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointReadings {
    /// `σ(τ)·√(τ_h)` at the point whose slope is nearest −1/2, among the
    /// points with edf ≥ 10 (all points if none).
    pub arw_deg_per_sqrt_h: f64,
    pub arw_tau_s: f64,
    pub arw_slope: f64,
    /// `σ_min/0.664` (an upper bound when the minimum is at the longest τ).
    pub bias_instability_deg_h: f64,
    pub bias_tau_s: f64,
    /// `σ(τ)·τ/√3` at the shortest τ, where white angle noise dominates
    /// if anywhere (an upper bound: other noise adds to σ there).
    pub white_angle_noise_arcsec: f64,
    pub white_angle_tau_s: f64,
    pub white_angle_slope: f64,
}

impl NoiseFigures {
    /// σ²(τ) of the fitted model (τ in s, result in (deg/h)²).
    pub fn model_avar(&self, tau_s: f64) -> f64 {
        let c = [
            self.white_angle_noise_arcsec.powi(2),
            self.arw_deg_per_sqrt_h.powi(2),
            self.bias_instability_deg_h.powi(2),
            self.rate_random_walk_deg_h_per_sqrt_h.powi(2),
            self.rate_ramp_deg_h_per_h.powi(2),
        ];
        basis(tau_s).iter().zip(c).map(|(f, c)| f * c).sum()
    }

    /// σ(τ) of the fitted model (deg/h).
    pub fn model_adev(&self, tau_s: f64) -> f64 {
        self.model_avar(tau_s).sqrt()
    }
}

const N_TERMS: usize = 5;
const TERM_NAMES: [&str; N_TERMS] = [
    "white angle noise",
    "angle random walk",
    "bias instability",
    "rate random walk",
    "rate ramp",
];

/// Basis functions of σ²(τ) for the coefficients
/// `[σ_φ², N², B², K², R²]` (τ in s, τ_h = τ/3600).
fn basis(tau_s: f64) -> [f64; N_TERMS] {
    let th = tau_s / SECONDS_PER_HOUR;
    [
        3.0 / (tau_s * tau_s),
        1.0 / th,
        BIAS_INSTABILITY_FACTOR * BIAS_INSTABILITY_FACTOR,
        th / 3.0,
        th * th / 2.0,
    ]
}

/// Identify gyro noise terms from the overlapping curve of rate data in deg/h
/// sampled every τ0 s: `noise_figures(&allan_curve(rate, τ0))`.
pub fn identify_noise(rate_deg_h: &[f64], tau0_s: f64) -> Option<NoiseFigures> {
    noise_figures(&allan_curve(rate_deg_h, tau0_s))
}

/// Identify gyro noise terms from an Allan deviation curve of rate data in
/// deg/h (τ in s).
///
/// **Fit.** `σ²(τ) = 3σ_φ²/τ² + N²/τ_h + (0.664B)² + K²τ_h/3 + R²τ_h²/2`
/// is linear in the squared coefficients, which must be ≥ 0. They are found
/// by weighted non-negative least squares on σ̂², exact NNLS by trying every
/// subset of the five terms (the optimum is the unconstrained fit on its own
/// support). Var(σ̂²) ≈ 2σ⁴/edf, so the weights are edf/σ⁴ with σ⁴ taken
/// first from the data and then (up to 10 passes) from the model, which avoids
/// favouring points that happen to fall low. A term the curve does not
/// support comes out exactly 0 and is listed in `notes`.
///
/// Returns None with fewer than three usable points.
pub fn noise_figures(curve: &[AllanPoint]) -> Option<NoiseFigures> {
    let mut pts: Vec<&AllanPoint> = curve
        .iter()
        .filter(|p| p.tau_s.is_finite() && p.tau_s > 0.0 && p.adev.is_finite() && p.adev > 0.0)
        .collect();
    pts.sort_by(|a, b| a.tau_s.total_cmp(&b.tau_s));
    if pts.len() < 3 {
        return None;
    }
    let tau: Vec<f64> = pts.iter().map(|p| p.tau_s).collect();
    let avar: Vec<f64> = pts.iter().map(|p| p.adev * p.adev).collect();
    let edf: Vec<f64> = pts
        .iter()
        .map(|p| {
            if p.edf.is_finite() && p.edf > 0.0 {
                p.edf
            } else {
                1.0
            }
        })
        .collect();
    let f: Vec<[f64; N_TERMS]> = tau.iter().map(|&t| basis(t)).collect();

    let mut scale: Vec<f64> = avar.clone();
    let mut coef = [0.0; N_TERMS];
    for _ in 0..11 {
        let w: Vec<f64> = edf.iter().zip(&scale).map(|(e, s)| e / (s * s)).collect();
        let new = nnls_subsets(&f, &avar, &w)?;
        let model: Vec<f64> = f
            .iter()
            .map(|row| row.iter().zip(&new).map(|(a, c)| a * c).sum::<f64>())
            .collect();
        let converged = new
            .iter()
            .zip(&coef)
            .all(|(a, b)| (a - b).abs() <= 1e-10 * a.abs().max(b.abs()).max(f64::MIN_POSITIVE));
        coef = new;
        if converged || model.iter().any(|v| v.is_nan() || *v <= 0.0) {
            break;
        }
        scale = model;
    }
    let model: Vec<f64> = f
        .iter()
        .map(|row| row.iter().zip(&coef).map(|(a, c)| a * c).sum::<f64>())
        .collect();
    let rms = (avar
        .iter()
        .zip(&model)
        .map(|(a, m)| (0.5 * (a / m).ln()).powi(2))
        .sum::<f64>()
        / avar.len() as f64)
        .sqrt();

    let chi2 = avar
        .iter()
        .zip(&model)
        .zip(&edf)
        .map(|((a, m), e)| (a / m).ln().powi(2) * e / 2.0)
        .sum::<f64>()
        / avar.len() as f64;

    let read = point_readings(&tau, &pts);
    let mut notes = Vec::new();
    for (k, c) in coef.iter().enumerate() {
        if *c == 0.0 {
            notes.push(format!(
                "{}: not resolved by the curve (fitted 0)",
                TERM_NAMES[k]
            ));
        }
    }
    // `tau` has at least three points (checked on entry), so `last` exists.
    if read.bias_tau_s >= *tau.last().unwrap() {
        notes.push(format!(
            "σ(τ) is lowest at the longest τ ({:.0} s): no floor reached, the read bias instability is an upper bound",
            read.bias_tau_s
        ));
    }
    if (read.arw_slope + 0.5).abs() > 0.15 {
        notes.push(format!(
            "no −1/2 slope region (nearest slope {:.2} at {:.0} s): read ARW is approximate",
            read.arw_slope, read.arw_tau_s
        ));
    }
    if (read.white_angle_slope + 1.0).abs() > 0.15 {
        notes.push(format!(
            "slope {:.2} at the shortest τ ({:.2} s), not −1: read white angle noise is an upper bound",
            read.white_angle_slope, read.white_angle_tau_s
        ));
    }
    if chi2.is_nan() || chi2 > 4.0 {
        notes.push(format!(
            "the five-term model does not explain the curve (reduced χ² {chi2:.1}): other noise or systematic effects"
        ));
    }

    Some(NoiseFigures {
        white_angle_noise_arcsec: coef[0].sqrt(),
        arw_deg_per_sqrt_h: coef[1].sqrt(),
        bias_instability_deg_h: coef[2].sqrt(),
        rate_random_walk_deg_h_per_sqrt_h: coef[3].sqrt(),
        rate_ramp_deg_h_per_h: coef[4].sqrt(),
        fit_points: pts.len(),
        fit_rms_log_residual: rms,
        fit_reduced_chi2: chi2,
        read,
        method:
            "non-negative least squares of σ²(τ) = 3σφ²/τ² + N²/τh + (0.664B)² + K²τh/3 + R²τh²/2 \
                 over the curve, weights edf/σ⁴ (iteratively re-weighted with the model); \
                 IEEE Std 952 Annex C / IEEE Std 647 conventions"
                .to_string(),
        notes,
    })
}

fn point_readings(tau: &[f64], pts: &[&AllanPoint]) -> PointReadings {
    let n = tau.len();
    let lt: Vec<f64> = tau.iter().map(|t| t.ln()).collect();
    let ls: Vec<f64> = pts.iter().map(|p| p.adev.ln()).collect();
    let slope: Vec<f64> = (0..n)
        .map(|j| {
            let (a, b) = if j == 0 {
                (0, 1)
            } else if j == n - 1 {
                (n - 2, n - 1)
            } else {
                (j - 1, j + 1)
            };
            (ls[b] - ls[a]) / (lt[b] - lt[a])
        })
        .collect();
    let nearest = |target: f64, keep: &dyn Fn(usize) -> bool| {
        (0..n).filter(|&j| keep(j)).min_by(|&a, &b| {
            (slope[a] - target)
                .abs()
                .total_cmp(&(slope[b] - target).abs())
        })
    };
    // `pts` is never empty here (noise_figures needs three points), so the
    // unfiltered search and the minimum always find one.
    let ja = nearest(-0.5, &|j: usize| pts[j].edf >= 10.0)
        .or_else(|| nearest(-0.5, &|_| true))
        .unwrap();
    let jq = 0;
    let jb = (0..n)
        .min_by(|&a, &b| pts[a].adev.total_cmp(&pts[b].adev))
        .unwrap();
    PointReadings {
        arw_deg_per_sqrt_h: pts[ja].adev * (tau[ja] / SECONDS_PER_HOUR).sqrt(),
        arw_tau_s: tau[ja],
        arw_slope: slope[ja],
        bias_instability_deg_h: pts[jb].adev / BIAS_INSTABILITY_FACTOR,
        bias_tau_s: tau[jb],
        white_angle_noise_arcsec: pts[jq].adev * tau[jq] / WHITE_ANGLE_FACTOR,
        white_angle_tau_s: tau[jq],
        white_angle_slope: slope[jq],
    }
}

/// Exact NNLS for a handful of columns: minimise Σ w_j (y_j − f_j·c)² with
/// c ≥ 0 by solving the unconstrained problem on every subset of columns
/// and keeping the best feasible one. Columns are normalised and solved by
/// SVD, so the huge scale differences of the basis do not matter.
fn nnls_subsets(f: &[[f64; N_TERMS]], y: &[f64], w: &[f64]) -> Option<[f64; N_TERMS]> {
    use nalgebra::{DMatrix, DVector};
    let rows = y.len();
    let sw: Vec<f64> = w.iter().map(|v| v.sqrt()).collect();
    let b = DVector::from_fn(rows, |j, _| sw[j] * y[j]);
    let mut norms = [0.0; N_TERMS];
    for (k, nk) in norms.iter_mut().enumerate() {
        *nk = (0..rows)
            .map(|j| (sw[j] * f[j][k]).powi(2))
            .sum::<f64>()
            .sqrt();
    }
    let mut best: Option<(f64, [f64; N_TERMS])> = None;
    let cost_of = |c: &[f64; N_TERMS]| -> f64 {
        (0..rows)
            .map(|j| {
                let m: f64 = (0..N_TERMS).map(|k| f[j][k] * c[k]).sum();
                w[j] * (y[j] - m).powi(2)
            })
            .sum()
    };
    for mask in 1u32..(1 << N_TERMS) {
        let cols: Vec<usize> = (0..N_TERMS)
            .filter(|k| mask & (1 << k) != 0 && norms[*k] > 0.0)
            .collect();
        if cols.is_empty() || cols.len() > rows {
            continue;
        }
        let a = DMatrix::from_fn(rows, cols.len(), |j, i| {
            sw[j] * f[j][cols[i]] / norms[cols[i]]
        });
        // nalgebra's SVD panics on NaN ("Singular value was NaN"): a curve
        // with non-finite points (a run of absurd periods) has no fit.
        if !(a.iter().all(|v| v.is_finite()) && b.iter().all(|v| v.is_finite())) {
            continue;
        }
        let Ok(x) = a.svd(true, true).solve(&b, 1e-13) else {
            continue;
        };
        if x.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            continue;
        }
        let mut c = [0.0; N_TERMS];
        for (i, &k) in cols.iter().enumerate() {
            c[k] = x[i] / norms[k];
        }
        let cost = cost_of(&c);
        if best.is_none_or(|(bc, _)| cost < bc) {
            best = Some((cost, c));
        }
    }
    best.map(|(_, c)| c)
}

// ---------------------------------------------------------------------------
// χ² distribution

/// χ² cumulative distribution function `P(df/2, x/2)`.
pub fn chi2_cdf(x: f64, df: f64) -> f64 {
    if df.is_nan() || df <= 0.0 || x.is_nan() {
        return f64::NAN;
    }
    crate::stats::gamma_pq(0.5 * df, 0.5 * x.max(0.0)).0
}

fn chi2_ln_pdf(x: f64, df: f64) -> f64 {
    let a = 0.5 * df;
    (a - 1.0) * (0.5 * x).ln() - 0.5 * x - crate::stats::ln_gamma(a) - std::f64::consts::LN_2
}

/// Standard normal quantile (Acklam's rational approximation, ≈ 1e−9);
/// used only as a starting value.
fn normal_quantile_approx(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    const P_LOW: f64 = 0.02425;
    if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - P_LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// χ² quantile: the x with `P(df/2, x/2) = p`.
///
/// Start: Wilson–Hilferty `x ≈ df·(1 − 2/(9df) + z√(2/(9df)))³` (or the
/// small-x expansion `x ≈ 2(p·Γ(df/2+1))^{2/df}` in the lower tail for
/// df < 2 or where W–H is not positive); then safeguarded Newton steps on P
/// (on Q in the upper tail, for accuracy), falling back to bisection. Relative accuracy
/// ≈ 1e−12 or better for 0.1 ≤ df ≤ 1e6, 1e−12 ≤ p ≤ 1 − 1e−12.
/// Returns 0 for p = 0, ∞ for p = 1, NaN for invalid input.
pub fn chi2_quantile(p: f64, df: f64) -> f64 {
    if df.is_nan() || df <= 0.0 || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return 0.0;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    let a = 0.5 * df;
    let upper = p > 0.5;
    let target = if upper { 1.0 - p } else { p };

    let z = normal_quantile_approx(p);
    let h = 2.0 / (9.0 * df);
    let wh = df * (1.0 - h + z * h.sqrt()).powi(3);
    let small = 2.0 * ((p.ln() + crate::stats::ln_gamma(a + 1.0)) / a).exp();
    let mut x = if wh > 0.0 && (df >= 2.0 || p >= 0.5) {
        wh
    } else if wh > 0.0 {
        small.min(wh)
    } else {
        small
    };
    if !(x.is_finite() && x > 0.0) {
        x = df.max(1e-3);
    }

    let (mut lo, mut hi) = (0.0_f64, f64::INFINITY);
    for _ in 0..300 {
        let (pl, qu) = crate::stats::gamma_pq(a, 0.5 * x);
        // excess > 0 ⇔ x is too large.
        let excess = if upper { target - qu } else { pl - target };
        if excess == 0.0 {
            return x;
        }
        if excess > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let pdf = chi2_ln_pdf(x, df).exp();
        let mut xn = x - excess / pdf;
        if !(xn.is_finite() && xn > lo && xn < hi) {
            xn = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * x
            };
        }
        if (xn - x).abs() <= 1e-15 * x || (hi.is_finite() && hi - lo <= 1e-15 * hi) {
            return xn;
        }
        x = xn;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn chi2_quantiles_match_scipy() {
        // scipy.stats.chi2.ppf(p, df), SciPy 1.17.
        let cases = [
            (0.975, 1.0, 5.023886187314888),
            (0.025, 1.0, 0.0009820691171752555),
            (0.975, 10.0, 20.483177350807388),
            (0.025, 10.0, 3.2469727802368413),
            (0.95, 100.0, 124.34211340400407),
            (0.05, 100.0, 77.92946516501726),
            (0.158655253931457, 2.5, 0.5742581034948285),
            (0.841344746068543, 2.5, 4.449238615943069),
            (0.025, 0.7, 3.8082564519530825e-05),
            (0.975, 3000.5, 3154.216145339753),
            (0.025, 3000.5, 2850.5722848092973),
            (1e-10, 4.0, 2.828440458165948e-05),
            (0.999999, 4.0, 33.37684158165888),
        ];
        for (p, df, want) in cases {
            let got = chi2_quantile(p, df);
            assert!(rel(got, want) < 1e-10, "p={p} df={df}: {got} vs {want}");
            assert!((chi2_cdf(got, df) - p).abs() < 1e-12 * p.max(1e-3));
        }
        // Closed forms: df = 2 → −2 ln(1−p); df = 1 at p = P(|Z|<1) → 1.
        for p in [1e-8, 0.01, 0.3, 0.5, 0.9, 0.999] {
            assert!(
                rel(chi2_quantile(p, 2.0), -2.0 * (-p).ln_1p()) < 1e-12,
                "p={p}"
            );
        }
        assert!(rel(chi2_quantile(COVERAGE_68, 1.0), 1.0) < 1e-12);
    }

    #[test]
    fn ln_gamma_known_values() {
        assert!(crate::stats::ln_gamma(1.0).abs() < 1e-14);
        assert!(crate::stats::ln_gamma(2.0).abs() < 1e-14);
        assert!(rel(crate::stats::ln_gamma(0.5), 0.5 * std::f64::consts::PI.ln()) < 1e-14);
        assert!(rel(crate::stats::ln_gamma(10.0), (362880.0f64).ln()) < 1e-14);
        assert!(rel(crate::stats::ln_gamma(0.1), 2.252712651734206) < 1e-13);
    }

    /// Exact white-FM EDF of the overlapping estimator from the correlation
    /// of d_k = ȳ_{k+m} − ȳ_k: R(0) = 2/m, R(l) = (2m − 3l)/m² for
    /// 0 < l ≤ m, −(2m − l)/m² for m < l ≤ 2m.
    fn exact_white_fm_edf(n: usize, m: usize) -> f64 {
        let mf = m as f64;
        let r0 = 2.0 / mf;
        let rho: Vec<f64> = (1..=2 * m)
            .map(|l| {
                let l = l as f64;
                let r = if l <= mf {
                    (2.0 * mf - 3.0 * l) / (mf * mf)
                } else {
                    -(2.0 * mf - l) / (mf * mf)
                };
                r / r0
            })
            .collect();
        edf_from_correlations(n - 2 * m + 1, &rho)
    }

    #[test]
    fn sp1065_white_fm_edf_is_close_to_exact() {
        for n in [1000usize, 19615] {
            for m in octave_factors(n) {
                let approx = edf_overlapping(PowerLawNoise::WhiteFm, n, m);
                let exact = exact_white_fm_edf(n, m);
                assert!(rel(edf_overlapping_white_fm_exact(n, m), exact) < 1e-12);
                assert!(
                    rel(approx, exact) < 0.03,
                    "n={n} m={m}: {approx} vs {exact}"
                );
            }
        }
        // …but not everywhere: 6 % low at m ≈ n/3 for n = 12 345.
        let (approx, exact) = (
            edf_overlapping(PowerLawNoise::WhiteFm, 12_345, 4096),
            edf_overlapping_white_fm_exact(12_345, 4096),
        );
        eprintln!("n = 12345, m = 4096: Table 5 {approx:.4}, exact {exact:.4}");
        assert!((0.05..0.07).contains(&(1.0 - approx / exact)));
        // Non-overlapping formula = generic computation with ρ1 = −1/2.
        assert!(
            rel(
                edf_non_overlapping_white_fm(1000, 10),
                edf_from_correlations(99, &[-0.5])
            ) < 1e-14
        );
    }

    fn white_angle_rates(n: usize, sigma_phi: f64, tau0: f64, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let phi: Vec<f64> = (0..=n)
            .map(|_| {
                let z: f64 = StandardNormal.sample(&mut rng);
                sigma_phi * z
            })
            .collect();
        phi.windows(2)
            .map(|w| 7.365 + (w[1] - w[0]) / tau0)
            .collect()
    }

    /// The √3 of `σ(τ) = √3 σ_φ/τ` for rates formed as angle differences,
    /// verified by simulation at octave τ from 1.48 s to 379 s (the 2 %
    /// tolerance excludes √2 and 2, the usual mistakes).
    #[test]
    fn white_angle_noise_constant_is_sqrt3() {
        let (tau0, sigma_phi) = (1.48, 0.4);
        let rate = white_angle_rates(200_000, sigma_phi, tau0, 7);
        for p in allan_curve(&rate, tau0).iter().take(9) {
            let k = p.adev * p.tau_s / sigma_phi;
            assert!(rel(k, WHITE_ANGLE_FACTOR) < 0.02, "m={} constant {k}", p.m);
            let np = non_overlapping_adev(&rate, tau0, p.m).unwrap();
            assert!(rel(np.adev * np.tau_s / sigma_phi, WHITE_ANGLE_FACTOR) < 0.05);
        }
    }

    /// The identification written out plainly: store the τ-averages at
    /// every start, fit and subtract the line, take lag-m correlations and
    /// differences.
    fn plain_lag1_id(y: &[f64], m: usize) -> (f64, usize) {
        let n = y.len();
        let mut z: Vec<f64> = (0..=n - m)
            .map(|k| y[k..k + m].iter().sum::<f64>() / m as f64)
            .collect();
        let l = z.len() as f64;
        let kbar = (l - 1.0) / 2.0;
        let zbar = z.iter().sum::<f64>() / l;
        let sxy: f64 = z
            .iter()
            .enumerate()
            .map(|(k, v)| (k as f64 - kbar) * (v - zbar))
            .sum();
        let sxx: f64 = (0..z.len()).map(|k| (k as f64 - kbar).powi(2)).sum();
        let b = sxy / sxx;
        for (k, v) in z.iter_mut().enumerate() {
            *v -= zbar + b * (k as f64 - kbar);
        }
        let mut d = 0;
        loop {
            let mu = z.iter().sum::<f64>() / z.len() as f64;
            let num: f64 = (0..z.len() - m)
                .map(|k| (z[k] - mu) * (z[k + m] - mu))
                .sum();
            let den: f64 = z.iter().map(|v| (v - mu).powi(2)).sum();
            let rho = (num / den) / (1.0 + num / den);
            if rho < 0.25 || d == 2 {
                return (rho, d);
            }
            z = (0..z.len() - m).map(|k| z[k + m] - z[k]).collect();
            d += 1;
        }
    }

    #[test]
    fn lag1_id_matches_a_plain_computation() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut walk = 0.0;
        let n = 3001;
        // White, white + a strong drift, random walk (d = 1 and 2 paths).
        let white: Vec<f64> = (0..n).map(|_| StandardNormal.sample(&mut rng)).collect();
        let drift: Vec<f64> = white
            .iter()
            .enumerate()
            .map(|(i, v)| 40.0 + v + 1e-2 * i as f64)
            .collect();
        let rw: Vec<f64> = (0..n)
            .map(|_| {
                let z: f64 = StandardNormal.sample(&mut rng);
                walk += z;
                walk
            })
            .collect();
        for y in [&white, &drift, &rw] {
            for m in [1, 2, 3, 7, 16, 64, 100] {
                let id = lag1_noise_id(y, m).unwrap();
                let (rho, d) = plain_lag1_id(y, m);
                assert_eq!(id.d, d, "m={m}");
                assert!((id.rho - rho).abs() < 1e-9, "m={m}: {} vs {rho}", id.rho);
            }
            assert!(lag1_noise_id(y, n / 30 + 1).is_none());
        }
        // The drift is removed: white with or without it is white FM.
        assert_eq!(
            lag1_noise_id(&drift, 8).unwrap().noise,
            PowerLawNoise::WhiteFm
        );
        assert!(lag1_noise_id(&[1.0; 100], 1).is_none());
    }

    #[test]
    fn invalid_input() {
        assert!(overlapping_adev(&[1.0, 2.0, 3.0], 1.0, 2).is_none());
        assert!(overlapping_adev(&[1.0, f64::NAN, 3.0, 4.0], 1.0, 1).is_none());
        assert!(overlapping_adev(&[1.0, 2.0], 0.0, 1).is_none());
        assert!(non_overlapping_adev(&[1.0, 2.0, 3.0], 1.0, 2).is_none());
        assert!(allan_curve(&[1.0, 2.0], 1.0).is_empty());
        assert_eq!(octave_factors(1000), vec![1, 2, 4, 8, 16, 32, 64, 128, 256]);
        assert!(noise_figures(&[]).is_none());
    }
}
