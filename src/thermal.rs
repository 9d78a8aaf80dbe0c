//! Temperature and the scale factor: the paper's thermal explanation put to
//! the test (docs/DESIGN.md, "The thermal model").
//!
//! The paper reads the exponential of Eq. (7) as the cavity loss settling
//! after start-up ("1/α is the thermal delay time") and the linear term as
//! the installation angle moving with thermal deformation. With a
//! temperature column this module gives
//!
//! 1. **the thermal time constant**: the record fitted to the first-order
//!    response `T(t) = T∞ − (T∞ − T₀)·e^(−t/τ_T)` by the variable
//!    projection of [`crate::fit`] (its `b0 + b3 e^(−αt)` form, no initial
//!    guess), with the 95% interval of τ_T, normal in ln τ_T: from
//!    s²(JᵀJ)⁻¹ when the residuals pass as white (|ρ₁|√n ≤ [`WHITE_RHO_Z`],
//!    ρ₁ their lag-1 autocorrelation), else from the sandwich covariance
//!    under white noise + a random walk of the residuals (the paper fit's
//!    method, [`crate::uncertainty`]: an undithered sensor's 0.01 °C steps
//!    leave correlated residuals that a white-noise interval would trust); a
//!    residual lag-1 autocorrelation above [`NOT_FIRST_ORDER_RHO`] says that
//!    the record is not a first-order response;
//! 2. **the thermal scale-factor model**
//!    `ΔSFC(t) = c₀ + c_T·(T(t) − T_ref) + c_Ṫ·dT/dt + ΔSFC1·t`. The output
//!    deviation is ω − Ω_m = Ω_r·ΔSFC(t) − const, so the angle-time curve
//!    (Eq. 6) is *linear* in the regressors
//!    `{1, t, ∫₀ᵗ(T − T_ref)ds, T(t) − T(0), t²}`:
//!    `Θ = b0 + b1 t + b_T ∫(T − T_ref) + b_Ṫ (T − T₀) + b2 t²`, with
//!    c_T = b_T/Ω_r, c_Ṫ = b_Ṫ/Ω_r, c₀ = b1/Ω_r (relative to the run's mean,
//!    as ΔSFC0) and ΔSFC1 = 2 b2/Ω_r as Eq. (10). It is fitted on the same
//!    Θ by Householder QR of scaled columns ([`crate::fit::StreamingQr`]),
//!    its covariance is the sandwich of [`crate::uncertainty`] under the
//!    same two-component noise model, and
//! 3. **the comparison** with the paper's time model by the Gaussian
//!    likelihood of both fits' residuals under their own noise model
//!    ([`crate::uncertainty::estimate_noise_with_likelihood_of`]), AIC, BIC
//!    and the residual RMS; the run supports the model of lower BIC.
//!
//! For a temperature that is exactly one exponential, dT/dt = (T∞ − T)/τ_T
//! and ∫(T − T_ref) = (T∞ − T_ref)t − τ_T(T − T₀): c_T and c_Ṫ are then not
//! separable (only c_T − c_Ṫ/τ_T is), and the report says so. A varying
//! ambient (a laboratory's air-conditioning cycle) separates them.

use crate::fit::{
    fit_exp_poly, jacobian_row_at, solve_upper, FitError, FitStatus, StreamingQr, Terms,
    TimeConstantRange,
};
use crate::format::sig;
use crate::series::AngleTimeCurve;
use crate::uncertainty::{
    estimate_noise_of, estimate_noise_of_residuals_from, sandwich_covariance, Estimate,
    MAX_TIME_CONSTANT_SPREAD, Z95,
};
use nalgebra::DVector;
use serde::{Deserialize, Serialize};

/// Residual lag-1 autocorrelation above which a temperature record is not
/// a first-order response (for white sensor noise ρ₁ ≈ 0 ± 1/√n).
pub const NOT_FIRST_ORDER_RHO: f64 = 0.5;
/// |ρ₁|·√n up to which the temperature residuals count as white noise.
pub const WHITE_RHO_Z: f64 = 3.0;
/// Smallest temperature change over a run (°C) from which a time constant
/// is fitted: a few steps of a 0.01 °C sensor.
pub const MIN_TEMPERATURE_CHANGE_C: f64 = 0.05;

/// The largest change of the temperature between consecutive revolutions
/// (°C) taken as a temperature: a gyro's case and sensor change by
/// hundredths of a degree a second, a step of 5 °C in one revolution is a
/// misread value or another quantity.
pub const MAX_TEMPERATURE_STEP_C: f64 = 5.0;

/// The largest change of a temperature record between consecutive
/// revolutions, where it is more than [`MAX_TEMPERATURE_STEP_C`]: a glitch,
/// a misread value or another quantity, which the analysis does not take
/// as a temperature (no τ_T, no thermal model) and a thermal model does not
/// correct with. The one screening of the temperature, for `analyze` and
/// `correct` alike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TemperatureJump {
    /// 0-based revolution at which the temperature arrives after the jump.
    pub revolution: usize,
    /// The temperature before and after the jump (°C).
    pub from_c: f64,
    pub to_c: f64,
}

impl TemperatureJump {
    /// The jump's size (°C).
    pub fn step_c(&self) -> f64 {
        (self.to_c - self.from_c).abs()
    }

    /// The jump in words, the analysis's note.
    pub fn describe(&self) -> String {
        format!(
            "the temperature jumps by {} °C from one revolution to the next (revolution {}), more than the {MAX_TEMPERATURE_STEP_C} °C a gyro's temperature can change within a revolution: check the column (a misread or another quantity)",
            sig(self.step_c(), 3),
            self.revolution + 1
        )
    }
}

/// The first step of `temperature_c` between consecutive revolutions of
/// more than [`MAX_TEMPERATURE_STEP_C`] (for a glitch: the step into it),
/// else `None`.
pub fn temperature_jump(temperature_c: &[f64]) -> Option<TemperatureJump> {
    (1..temperature_c.len())
        .find(|&k| (temperature_c[k] - temperature_c[k - 1]).abs() > MAX_TEMPERATURE_STEP_C)
        .map(|k| TemperatureJump {
            revolution: k,
            from_c: temperature_c[k - 1],
            to_c: temperature_c[k],
        })
}

/// How the first-order response describes the temperature record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ResponseStatus {
    /// A first-order response, τ_T inside the searched range.
    Fits,
    /// The residuals are correlated: not a first-order response (an
    /// ambient that moves, a heater switching, a restart); τ_T is that of
    /// the best single exponential.
    NotFirstOrder,
    /// The best time constant is the longest searched: the record does not
    /// settle within the run (a ramp).
    NoSettling,
    /// The best time constant is the shortest searched: settled from the
    /// start.
    Settled,
    /// The temperature hardly changes: no time constant.
    Flat,
}

/// The first-order fit of the temperature record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TemperatureResponse {
    /// τ_T (s); `None` for a flat record.
    pub tau_t_s: Option<f64>,
    /// 95% profile-likelihood interval of τ_T (s); `None` when τ_T is not
    /// identifiable (at the end of the searched range, or flat).
    pub tau_t_ci95: Option<[f64; 2]>,
    /// T₀ = T(0) of the fitted response (°C).
    pub t0_c: f64,
    /// T∞ (°C).
    pub t_inf_c: f64,
    /// RMS of the residuals (°C).
    pub rms_c: f64,
    /// Lag-1 autocorrelation of the residuals.
    pub residual_lag1: f64,
    pub status: ResponseStatus,
    /// Why τ_T is doubtful, in words; `None` when it fits.
    pub note: Option<String>,
}

/// Fits T(t) = T∞ − (T∞ − T₀)·e^(−t/τ_T) to a temperature record (°C) at
/// the times `time_s`, searching τ_T over `range` (as 1/α).
pub fn fit_temperature_response(
    time_s: &[f64],
    period_s: &[f64],
    temperature_c: &[f64],
    range: TimeConstantRange,
) -> TemperatureResponse {
    let n = temperature_c.len().min(time_s.len()).min(period_s.len());
    let (lo, hi) = temperature_c[..n]
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let mean = temperature_c[..n].iter().sum::<f64>() / n.max(1) as f64;
    let flat = |note: String| TemperatureResponse {
        tau_t_s: None,
        tau_t_ci95: None,
        t0_c: mean,
        t_inf_c: mean,
        rms_c: crate::stats::std_dev(&temperature_c[..n]),
        residual_lag1: 0.0,
        status: ResponseStatus::Flat,
        note: Some(note),
    };
    // No gyro warms or cools by degrees within a revolution: such steps are
    // a misread column or another quantity, not a temperature to fit.
    if let Some(jump) = temperature_jump(&temperature_c[..n]) {
        return flat(format!("{}; no thermal time constant", jump.describe()));
    }
    if !(hi - lo >= MIN_TEMPERATURE_CHANGE_C) {
        return flat(format!(
            "the temperature changes by only {} °C over the run (less than {MIN_TEMPERATURE_CHANGE_C} °C): no thermal time constant",
            sig(hi - lo, 2)
        ));
    }
    let fit = match fit_exp_poly(&time_s[..n], &temperature_c[..n], Terms::Constant, range) {
        Ok(f) => f,
        Err(
            FitError::TooFewPoints { .. }
            | FitError::NoVariation
            | FitError::NotFinite
            | FitError::InvalidRange,
        ) => {
            return flat(
                "the temperature record cannot be fitted (too few or non-finite values)"
                    .to_string(),
            )
        }
    };
    let value = |t: f64| fit.model.value_arcsec(t);
    let (mut sum_sq, mut lag, mut previous) = (0.0, 0.0, None::<f64>);
    for (&t, &y) in time_s[..n].iter().zip(&temperature_c[..n]) {
        let r = y - value(t);
        sum_sq += r * r;
        if let Some(p) = previous {
            lag += p * r;
        }
        previous = Some(r);
    }
    let rho1 = if sum_sq > 0.0 { lag / sum_sq } else { 0.0 };
    let rms_c = (sum_sq / n as f64).sqrt();
    let t0_c = fit.b0_arcsec + fit.b3_arcsec;
    let t_inf_c = fit.b0_arcsec;
    let tau = 1.0 / fit.alpha_per_s;
    let edge = match fit.status {
        FitStatus::AlphaAtLongestTimeConstant => Some((
            ResponseStatus::NoSettling,
            format!(
                "the temperature does not settle within the run (from {} to {} °C, no curvature a time constant shorter than {} s explains): no thermal time constant",
                sig(temperature_c[0], 4),
                sig(temperature_c[n - 1], 4),
                sig(range.longest_s, 3)
            ),
        )),
        FitStatus::AlphaAtShortestTimeConstant => Some((
            ResponseStatus::Settled,
            "the temperature is settled from the start of the run: no thermal time constant".to_string(),
        )),
        _ => None,
    };
    if let Some((status, note)) = edge {
        return TemperatureResponse {
            tau_t_s: Some(tau),
            tau_t_ci95: None,
            t0_c,
            t_inf_c,
            rms_c,
            residual_lag1: rho1,
            status,
            note: Some(note),
        };
    }
    // The interval as the paper fit's (crate::uncertainty): the sandwich
    // covariance of (c₀, c₃, ln a) under white noise + a random walk of
    // the temperature residuals, normal in ln α = ln a − ln h.
    let params = fit.model.parameters(Terms::Constant);
    let a = params[2].exp();
    let noise = estimate_noise_of(|i| temperature_c[i] - value(time_s[i]), &period_s[..n]);
    let y2 = fit.model.y_scale_arcsec.powi(2);
    let covariance = sandwich_covariance(
        3,
        &period_s[..n],
        |i, out| {
            jacobian_row_at(
                Terms::Constant,
                fit.model.u(time_s[i]),
                &params[..2],
                a,
                out,
            );
        },
        noise.white_angle_noise_arcsec.powi(2) / y2,
        noise.random_walk_arcsec2_per_s / y2,
    );
    // Residuals that pass as white (|ρ₁|√n ≤ 3) take the white-noise
    // covariance s²(JᵀJ)⁻¹: a spurious random walk estimated from white
    // residuals would widen the interval (1.5× on the validation's runs).
    let white = rho1.abs() * (n as f64).sqrt() <= WHITE_RHO_Z;
    let s2 = sum_sq / y2 / (n as f64 - 3.0).max(1.0);
    let tau_t_ci95 = covariance
        .map(|(c, jtj_inv)| {
            if white {
                jtj_inv[(2, 2)] * s2
            } else {
                c[(2, 2)]
            }
        })
        .map(|v| v.max(0.0).sqrt())
        .filter(|se| se.is_finite())
        .map(|se| [tau * (-Z95 * se).exp(), tau * (Z95 * se).exp()])
        .filter(|ci| ci[1] / ci[0] <= MAX_TIME_CONSTANT_SPREAD);
    let (status, note) = if rho1 > NOT_FIRST_ORDER_RHO {
        (
            ResponseStatus::NotFirstOrder,
            Some(format!(
                "the temperature is not a first-order response (residuals correlated: lag-1 autocorrelation {}, RMS {} °C): τ_T is that of the best single exponential, its interval widened for the correlation",
                sig(rho1, 3),
                sig(rms_c, 2)
            )),
        )
    } else if tau_t_ci95.is_none() {
        (
            ResponseStatus::Fits,
            Some(format!("τ_T is not identifiable: its 95% interval spans more than a factor {MAX_TIME_CONSTANT_SPREAD}")),
        )
    } else {
        (ResponseStatus::Fits, None)
    };
    TemperatureResponse {
        tau_t_s: Some(tau),
        tau_t_ci95,
        t0_c,
        t_inf_c,
        rms_c,
        residual_lag1: rho1,
        status,
        note,
    }
}

/// A run's temperature: its columns, the first-order fit of the analysed
/// one (the first), and τ_T against the thermal delay time 1/α.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TemperatureAnalysis {
    /// The temperature columns read; the first is analysed.
    pub columns: Vec<String>,
    pub tau_t_s: Option<f64>,
    pub tau_t_ci95: Option<[f64; 2]>,
    pub t0_c: f64,
    pub t_inf_c: f64,
    pub rms_c: f64,
    /// τ_T / (1/α): does the scale factor settle with the temperature?
    pub ratio_to_thermal_delay: Option<f64>,
    pub ratio_ci95: Option<[f64; 2]>,
    pub residual_lag1: f64,
    pub status: ResponseStatus,
    pub note: Option<String>,
    /// The columns' values (°C), row for row with the analysis's time.
    #[serde(skip)]
    pub values_c: Vec<Vec<f64>>,
}

impl TemperatureAnalysis {
    /// The analysis of temperature columns `columns` / `values_c` (the
    /// first analysed) at the times `time_s`, with the run's thermal delay
    /// time 1/α and its interval.
    pub fn new(
        columns: Vec<String>,
        values_c: Vec<Vec<f64>>,
        time_s: &[f64],
        period_s: &[f64],
        range: TimeConstantRange,
        thermal_delay_s: Option<f64>,
        thermal_delay_ci95: Option<[f64; 2]>,
    ) -> TemperatureAnalysis {
        let response =
            fit_temperature_response(time_s, period_s, values_c.first().map_or(&[], |v| v), range);
        let (ratio, ratio_ci95) = match (response.tau_t_s, response.tau_t_ci95, thermal_delay_s) {
            (Some(tau), Some(ci), Some(delay_s)) => match thermal_delay_ci95 {
                Some(delay_ci) => ratio_with_interval(tau, ci, delay_s, delay_ci),
                None => (tau / delay_s, None),
            },
            (Some(tau), None, Some(delay_s)) => (tau / delay_s, None),
            _ => (f64::NAN, None),
        };
        TemperatureAnalysis {
            columns,
            tau_t_s: response.tau_t_s,
            tau_t_ci95: response.tau_t_ci95,
            t0_c: response.t0_c,
            t_inf_c: response.t_inf_c,
            rms_c: response.rms_c,
            ratio_to_thermal_delay: ratio.is_finite().then_some(ratio),
            ratio_ci95,
            residual_lag1: response.residual_lag1,
            status: response.status,
            note: response.note,
            values_c,
        }
    }

    /// The analysed column (°C).
    pub fn primary_c(&self) -> &[f64] {
        self.values_c.first().map_or(&[], |v| v.as_slice())
    }
}

/// The thermal scale-factor terms, as a saved model carries them:
/// `ΔSFC(t) = c₀ + c_T·(T − T_ref) + c_Ṫ·dT/dt + ΔSFC1·t` (ppm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalTerms {
    /// c₀ (ppm), relative to the fitted run's mean output (as ΔSFC0).
    pub c0_ppm: f64,
    /// c_T (ppm/°C).
    pub c_t_ppm_per_c: f64,
    /// c_Ṫ (ppm per °C/s, i.e. ppm·s/°C).
    pub c_tdot_ppm_s_per_c: f64,
    /// ΔSFC1 (ppm/h): the installation-angle term, linear in time.
    pub dsfc1_ppm_per_h: f64,
    /// T_ref (°C): the fitted run's time-weighted mean temperature.
    pub t_ref_c: f64,
}

impl ThermalTerms {
    /// The mean ΔSFC over each revolution (ppm) of a run with periods
    /// `period_s` and end-of-revolution temperatures `temperature_c`
    /// (smoothed as for the fit, [`smoothed_temperature_c`]):
    /// `c₀ + c_T(T̄_i − T_ref) + c_Ṫ(T_i − T_{i−1})/T_i + ΔSFC1·t̄_i`, with
    /// T̄_i, t̄_i the revolution's mid values (T₀ taken as T₁): the
    /// increments of the model of Θ, so the correction of the run the
    /// terms came from is ω_i − (its fitted dΘ)/T_i.
    pub fn dsfc_ppm_per_revolution(&self, period_s: &[f64], temperature_c: &[f64]) -> Vec<f64> {
        let n = period_s.len().min(temperature_c.len());
        let duration_s: f64 = period_s[..n].iter().sum();
        let smoothed = smoothed_temperature_c(&temperature_c[..n], smoothing_window(n, duration_s));
        let temperature_c = &smoothed[..];
        let mut out = Vec::with_capacity(n);
        let (mut t_end, mut previous) = (0.0, temperature_c.first().copied().unwrap_or(0.0));
        for (&p, &temp) in period_s.iter().zip(temperature_c) {
            let mid_t = t_end + 0.5 * p;
            t_end += p;
            out.push(
                self.c0_ppm
                    + self.c_t_ppm_per_c * (0.5 * (previous + temp) - self.t_ref_c)
                    + self.c_tdot_ppm_s_per_c * (temp - previous) / p
                    + self.dsfc1_ppm_per_h * mid_t / 3600.0,
            );
            previous = temp;
        }
        out
    }
}

/// How well thermal terms of known covariance correct one run
/// ([`ThermalTerms::correction_spread_ppm`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrectionSpread {
    /// RMS over the run of the 1σ of the removed ΔSFC's variation about
    /// its mean over the run (ppm): √(mean_i J̃_i C J̃_iᵀ).
    pub sd_ppm: f64,
    /// RMS of the removed ΔSFC's variation about its mean (ppm): the drift
    /// the correction removes.
    pub variation_ppm: f64,
}

/// [`CorrectionSpread::sd_ppm`] above this fraction of
/// [`CorrectionSpread::variation_ppm`] is not small beside the drift the
/// correction removes: `correct` warns.
pub const CORRECTION_SD_WARN_FRACTION: f64 = 0.5;

impl ThermalTerms {
    /// The spread of the correction [`ThermalTerms::dsfc_ppm_per_revolution`]
    /// of a run (same arguments) under the coefficients' covariance
    /// `covariance_ppm` (of c₀, c_T, c_Ṫ, ΔSFC1): with `J_i` the row
    /// `[1, T̄_i − T_ref, (T_i − T_{i−1})/T_i, t̄_i/3600]` of revolution i and
    /// J̃_i = J_i − mean J (a constant offset of the correction is the mean
    /// rate's, not drift, and leaves c₀ out), the RMS of the 1σ
    /// √(J̃_i C J̃_iᵀ) and the RMS of J̃_i·c.
    pub fn correction_spread_ppm(
        &self,
        covariance_ppm: &[[f64; 4]; 4],
        period_s: &[f64],
        temperature_c: &[f64],
    ) -> CorrectionSpread {
        let n = period_s.len().min(temperature_c.len());
        let duration_s: f64 = period_s[..n].iter().sum();
        let smoothed = smoothed_temperature_c(&temperature_c[..n], smoothing_window(n, duration_s));
        let rows = |f: &mut dyn FnMut([f64; 4])| {
            let (mut t_end, mut previous) = (0.0, smoothed.first().copied().unwrap_or(0.0));
            for (&p, &temp) in period_s[..n].iter().zip(&smoothed) {
                let mid_t = t_end + 0.5 * p;
                t_end += p;
                f([
                    1.0,
                    0.5 * (previous + temp) - self.t_ref_c,
                    (temp - previous) / p,
                    mid_t / 3600.0,
                ]);
                previous = temp;
            }
        };
        let mut mean = [0.0; 4];
        rows(&mut |j| mean.iter_mut().zip(j).for_each(|(m, v)| *m += v));
        mean.iter_mut().for_each(|m| *m /= n.max(1) as f64);
        let mut s = [[0.0; 4]; 4];
        rows(&mut |j| {
            let d: Vec<f64> = j.iter().zip(&mean).map(|(a, b)| a - b).collect();
            for a in 0..4 {
                for b in 0..4 {
                    s[a][b] += d[a] * d[b];
                }
            }
        });
        let c = [
            self.c0_ppm,
            self.c_t_ppm_per_c,
            self.c_tdot_ppm_s_per_c,
            self.dsfc1_ppm_per_h,
        ];
        let (mut variance, mut variation) = (0.0, 0.0);
        for a in 0..4 {
            for b in 0..4 {
                let s_ab = s[a][b] / n.max(1) as f64;
                variance += covariance_ppm[a][b] * s_ab;
                variation += c[a] * c[b] * s_ab;
            }
        }
        CorrectionSpread {
            sd_ppm: variance.max(0.0).sqrt(),
            variation_ppm: variation.max(0.0).sqrt(),
        }
    }
}

/// Uncertainties of the thermal model's coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ThermalUncertainty {
    pub c0_ppm: Estimate,
    pub c_t_ppm_per_c: Estimate,
    pub c_tdot_ppm_s_per_c: Estimate,
    pub dsfc1_ppm_per_h: Estimate,
}

/// The time model (Eq. 7) against the thermal model on the same Θ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModelComparison {
    /// Gaussian log-likelihood of each fit's residual differences under its
    /// own noise model (white angle noise + angle random walk).
    pub log_likelihood_time: f64,
    pub log_likelihood_thermal: f64,
    /// Parameters counted: 5 of the fit and 2 of the noise, each.
    pub parameters_time: usize,
    pub parameters_thermal: usize,
    pub aic_time: f64,
    pub aic_thermal: f64,
    pub bic_time: f64,
    pub bic_thermal: f64,
    /// RMS of the Θ residuals (arcsec).
    pub rms_time_arcsec: f64,
    pub rms_thermal_arcsec: f64,
}

/// Which model a run supports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PreferredModel {
    Time,
    Thermal,
}

/// The thermal scale-factor model fitted to one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ThermalModel {
    pub c0_ppm: f64,
    pub c_t_ppm_per_c: f64,
    pub c_tdot_ppm_s_per_c: f64,
    pub dsfc1_ppm_per_h: f64,
    pub t_ref_c: f64,
    pub uncertainty: ThermalUncertainty,
    /// Correlation of the c_T and c_Ṫ estimates.
    pub correlation_c_t_c_tdot: f64,
    /// Covariance of (c₀, c_T, c_Ṫ, ΔSFC1) in their units (ppm, ppm/°C,
    /// ppm·s/°C, ppm/h), under the same noise model as `uncertainty`: what
    /// a saved model carries to say how well it corrects another run.
    #[serde(skip)]
    pub covariance_ppm: [[f64; 4]; 4],
    pub comparison: ModelComparison,
    /// The model of lower BIC.
    pub preferred: PreferredModel,
    /// Doubts, in words.
    pub notes: Vec<String>,
}

impl ThermalModel {
    pub fn terms(&self) -> ThermalTerms {
        ThermalTerms {
            c0_ppm: self.c0_ppm,
            c_t_ppm_per_c: self.c_t_ppm_per_c,
            c_tdot_ppm_s_per_c: self.c_tdot_ppm_s_per_c,
            dsfc1_ppm_per_h: self.dsfc1_ppm_per_h,
            t_ref_c: self.t_ref_c,
        }
    }
}

/// What the comparison needs of the time model's fit on the same Θ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeModelFit {
    pub log_likelihood: f64,
    pub rms_arcsec: f64,
}

/// Revolutions of the local-linear smoothing of the temperature before the
/// thermal model's regressors are formed, as a duration (s): the sensor's
/// noise and 0.01 °C steps would otherwise enter T − T₀ as white noise of
/// Θ (errors in the regressor) and cost the model its likelihood; a
/// gyro's temperature does not move in a minute.
pub const SMOOTHING_S: f64 = 60.0;

/// The temperature record smoothed by a local straight line through the
/// `window` nearest revolutions (by index; the window kept whole at the
/// ends, so a warm-up's slope is not biased there), in O(n).
pub fn smoothed_temperature_c(temperature_c: &[f64], window: usize) -> Vec<f64> {
    let n = temperature_c.len();
    let w = window.clamp(1, n.max(1));
    if w < 3 {
        return temperature_c.to_vec();
    }
    // The prefix sums of y and k·y (k the index) at each window's two ends,
    // as running sums (the same bits as stored prefix arrays, without their
    // 2(n + 1) values): both ends move forward, the lower end w behind.
    let (mut hi_at, mut sy_hi, mut sky_hi) = (0usize, 0.0, 0.0);
    let (mut lo_at, mut sy_lo, mut sky_lo) = (0usize, 0.0, 0.0);
    let half = w / 2;
    (0..n)
        .map(|i| {
            let lo = i.saturating_sub(half).min(n - w);
            let hi = lo + w;
            while hi_at < hi {
                let y = temperature_c[hi_at];
                sy_hi += y;
                sky_hi += hi_at as f64 * y;
                hi_at += 1;
            }
            while lo_at < lo {
                let y = temperature_c[lo_at];
                sy_lo += y;
                sky_lo += lo_at as f64 * y;
                lo_at += 1;
            }
            let m = w as f64;
            // Index centred on the window: mean k̄, Σ(k − k̄)² = m(m² − 1)/12.
            let k_mean = lo as f64 + 0.5 * (m - 1.0);
            let sum_y = sy_hi - sy_lo;
            let sum_ky = sky_hi - sky_lo;
            let slope = (sum_ky - k_mean * sum_y) / (m * (m * m - 1.0) / 12.0);
            sum_y / m + slope * (i as f64 - k_mean)
        })
        .collect()
}

/// The smoothing window (revolutions) of [`SMOOTHING_S`] for a run of
/// `revolutions` in `duration_s`: odd, at most a fiftieth of the run.
pub fn smoothing_window(revolutions: usize, duration_s: f64) -> usize {
    let per_revolution = duration_s / revolutions.max(1) as f64;
    let w = ((SMOOTHING_S / per_revolution).round() as usize).min(revolutions / 50);
    w | 1
}

/// |correlation| of c_T and c_Ṫ above which the run is said not to separate them.
pub const INSEPARABLE_CORRELATION: f64 = 0.99;

/// One revolution's term ½(T_{j−1} + T_j − 2T_ref)·T_j (°C·s) of a
/// [`TemperatureIntegral`].
fn trapezoid(previous_c: f64, temperature_c: f64, t_ref_c: f64, period_s: f64) -> f64 {
    (0.5 * (previous_c + temperature_c) - t_ref_c) * period_s
}

/// Revolutions between the stored sums of a [`TemperatureIntegral`].
const INTEGRAL_BLOCK_ROWS: usize = 4096;

/// `I_i = Σ_{j≤i} ½(T_{j−1} + T_j − 2T_ref)·T_j` (°C·s, trapezoids, T₀ :=
/// T₁) of every revolution, made a block at a time from the running sum
/// kept at each block's start, instead of stored: the same bits as the
/// running sum, in either direction of visit (the sandwich covariance goes
/// back from the end), for one column's memory less.
struct TemperatureIntegral<'a> {
    temperature_c: &'a [f64],
    period_s: &'a [f64],
    t_ref_c: f64,
    /// The sum before row k·[`INTEGRAL_BLOCK_ROWS`].
    checkpoints: Vec<f64>,
    /// The two blocks last made (index and values; the sandwich covariance
    /// visits forward and backward at once), the older first.
    blocks: std::sync::Mutex<[(usize, Vec<f64>); 2]>,
}

impl<'a> TemperatureIntegral<'a> {
    /// The integral of `temperature_c` (°C) over revolutions of `period_s`
    /// about `t_ref_c`, and its largest magnitude.
    fn new(temperature_c: &'a [f64], period_s: &'a [f64], t_ref_c: f64) -> (Self, f64) {
        let n = temperature_c.len().min(period_s.len());
        let mut checkpoints = Vec::with_capacity(n / INTEGRAL_BLOCK_ROWS + 1);
        let (mut sum, mut previous, mut largest) = (0.0, temperature_c[0], 0.0f64);
        for (k, (&temp, &p)) in temperature_c[..n].iter().zip(&period_s[..n]).enumerate() {
            if k % INTEGRAL_BLOCK_ROWS == 0 {
                checkpoints.push(sum);
            }
            sum += trapezoid(previous, temp, t_ref_c, p);
            previous = temp;
            largest = largest.max(sum.abs());
        }
        let integral = TemperatureIntegral {
            temperature_c: &temperature_c[..n],
            period_s: &period_s[..n],
            t_ref_c,
            checkpoints,
            blocks: std::sync::Mutex::new([(usize::MAX, Vec::new()), (usize::MAX, Vec::new())]),
        };
        (integral, largest)
    }

    /// I_i.
    fn at(&self, i: usize) -> f64 {
        let b = i / INTEGRAL_BLOCK_ROWS;
        let offset = i - b * INTEGRAL_BLOCK_ROWS;
        // A poisoned lock (a panic elsewhere) still holds valid blocks.
        let mut blocks = self.blocks.lock().unwrap_or_else(|e| e.into_inner());
        if blocks[1].0 == b {
            return blocks[1].1[offset];
        }
        if blocks[0].0 != b {
            let start = b * INTEGRAL_BLOCK_ROWS;
            let end = (start + INTEGRAL_BLOCK_ROWS).min(self.temperature_c.len());
            let mut sum = self.checkpoints.get(b).copied().unwrap_or(0.0);
            let mut previous = self.temperature_c[start.saturating_sub(1)];
            let values = &mut blocks[0].1;
            values.clear();
            for (&temp, &p) in self.temperature_c[start..end]
                .iter()
                .zip(&self.period_s[start..end])
            {
                sum += trapezoid(previous, temp, self.t_ref_c, p);
                previous = temp;
                values.push(sum);
            }
            blocks[0].0 = b;
        }
        // The block asked for is now the newer.
        blocks.swap(0, 1);
        blocks[1].1[offset]
    }
}

/// The regressors' columns of the thermal model at revolution i, scaled to
/// O(1): `[1, u, u², I_i/s_I, D_i/s_D]` with u as in [`crate::fit`],
/// `I_i = Σ_{j≤i} ½(T_{j−1} + T_j − 2T_ref)·T_j` (trapezoids, T₀ := T₁)
/// and `D_i = T_i − T₁`, T the smoothed record ([`smoothed_temperature_c`]).
struct Regressors<'a> {
    time_s: &'a [f64],
    temperature_c: &'a [f64],
    integral_c_s: TemperatureIntegral<'a>,
    t_origin_s: f64,
    half_span_s: f64,
    integral_scale: f64,
    difference_scale: f64,
}

impl Regressors<'_> {
    fn row(&self, i: usize, out: &mut [f64]) {
        let u = (self.time_s[i] - self.t_origin_s) / self.half_span_s - 1.0;
        out[0] = 1.0;
        out[1] = u;
        out[2] = u * u;
        out[3] = self.integral_c_s.at(i) / self.integral_scale;
        out[4] = (self.temperature_c[i] - self.temperature_c[0]) / self.difference_scale;
    }
}

/// Fits the thermal model to the angle-time curve Θ (arcsec) of a run with
/// times `time_s`, periods `period_s` and temperatures `temperature_c`
/// (°C), rotation rate Ω_r (arcsec/s), and compares it with the time
/// model's fit. `None` when the columns are singular (a constant
/// temperature) or the numbers are not finite.
pub fn fit_thermal_model(
    time_s: &[f64],
    period_s: &[f64],
    theta: &AngleTimeCurve,
    temperature_c: &[f64],
    rotation_rate_arcsec_s: f64,
    time_model: TimeModelFit,
) -> Option<ThermalModel> {
    let n = time_s.len();
    if n < 12 || period_s.len() != n || theta.len() != n || temperature_c.len() != n {
        return None;
    }
    let duration_s = time_s[n - 1];
    let smoothed = smoothed_temperature_c(temperature_c, smoothing_window(n, duration_s));
    let temperature_c = &smoothed[..];
    let t_ref_c = temperature_c
        .iter()
        .zip(period_s)
        .map(|(t, p)| t * p)
        .sum::<f64>()
        / period_s.iter().sum::<f64>();
    let (integral_c_s, integral_scale) = TemperatureIntegral::new(temperature_c, period_s, t_ref_c);
    let max_abs = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0f64, |m, x| m.max(x.abs()));
    let difference_scale = max_abs(&mut temperature_c.iter().map(|t| t - temperature_c[0]));
    let y_scale = max_abs(&mut theta.values());
    let half_span_s = 0.5 * (time_s[n - 1] - time_s[0]);
    if !(integral_scale > 0.0 && difference_scale > 0.0 && y_scale > 0.0 && half_span_s > 0.0)
        || !(integral_scale.is_finite() && difference_scale.is_finite() && y_scale.is_finite())
    {
        return None;
    }
    let x = Regressors {
        time_s,
        temperature_c,
        integral_c_s,
        t_origin_s: time_s[0],
        half_span_s,
        integral_scale,
        difference_scale,
    };
    // Least squares by QR of [J | y] (never normal equations).
    const K: usize = 5;
    let mut qr = StreamingQr::new(K + 1);
    let mut row = [0.0; K + 1];
    for (i, theta) in theta.values().enumerate() {
        x.row(i, &mut row[..K]);
        row[K] = theta / y_scale;
        qr.push_row(&row);
    }
    let r = qr.finish();
    let rk = r.view((0, 0), (K, K)).into_owned();
    let scale = (0..K).map(|i| rk[(i, i)].abs()).fold(0.0, f64::max);
    if (0..K).any(|i| !(rk[(i, i)].abs() > scale * 1e-12)) {
        return None;
    }
    let c = solve_upper(&rk, &r.view((0, K), (K, 1)).column(0).into_owned());
    let model_at = |i: usize| {
        let mut j = [0.0; K];
        x.row(i, &mut j);
        y_scale * j.iter().zip(&c).map(|(a, b)| a * b).sum::<f64>()
    };
    // Θ − model, row `i` on, summed as it is visited.
    let residuals_from = |i: usize| {
        theta
            .values_from(i)
            .zip(i..)
            .map(|(theta, i)| theta - model_at(i))
    };
    let rss: f64 = residuals_from(0).map(|r| r.powi(2)).sum();
    let (noise, log_likelihood) = estimate_noise_of_residuals_from(residuals_from, period_s);
    let y2 = y_scale * y_scale;
    let (cov, _) = sandwich_covariance(
        K,
        period_s,
        |i, out| x.row(i, out),
        noise.white_angle_noise_arcsec.powi(2) / y2,
        noise.random_walk_arcsec2_per_s / y2,
    )?;
    // The coefficients, linear in c: value = gᵀc for each.
    let omega = rotation_rate_arcsec_s;
    let h = half_span_s;
    let tc = x.t_origin_s + h;
    let ppm = 1e6 * y_scale / omega;
    let gradients: [[f64; K]; 4] = [
        // c₀ = b1/Ω_r, b1 = s(c1/h − 2 c2 tc/h²).
        [0.0, ppm / h, -2.0 * ppm * tc / (h * h), 0.0, 0.0],
        [0.0, 0.0, 0.0, ppm / integral_scale, 0.0],
        [0.0, 0.0, 0.0, 0.0, ppm / difference_scale],
        // ΔSFC1 = 2 b2/Ω_r (per hour), b2 = s c2/h².
        [0.0, 0.0, 2.0 * 3600.0 * ppm / (h * h), 0.0, 0.0],
    ];
    let estimate = |g: &[f64; K]| {
        let gv = DVector::from_row_slice(g);
        let value = g.iter().zip(&c).map(|(a, b)| a * b).sum::<f64>();
        let variance = (gv.transpose() * &cov * &gv)[(0, 0)].max(0.0);
        Estimate::symmetric(value, variance.sqrt())
    };
    let [c0, c_t, c_tdot, dsfc1] = gradients.map(|g| estimate(&g));
    let covariance_ppm = coefficient_covariance(&gradients, &cov);
    let correlation = cov[(3, 4)] / (cov[(3, 3)] * cov[(4, 4)]).sqrt();
    let values = [c0.value, c_t.value, c_tdot.value, dsfc1.value];
    if !values.iter().all(|v| v.is_finite()) || !log_likelihood.is_finite() {
        return None;
    }
    let m = (n - 1) as f64;
    let (k_time, k_thermal) = (7usize, 7usize);
    let comparison = ModelComparison {
        log_likelihood_time: time_model.log_likelihood,
        log_likelihood_thermal: log_likelihood,
        parameters_time: k_time,
        parameters_thermal: k_thermal,
        aic_time: 2.0 * k_time as f64 - 2.0 * time_model.log_likelihood,
        aic_thermal: 2.0 * k_thermal as f64 - 2.0 * log_likelihood,
        bic_time: k_time as f64 * m.ln() - 2.0 * time_model.log_likelihood,
        bic_thermal: k_thermal as f64 * m.ln() - 2.0 * log_likelihood,
        rms_time_arcsec: time_model.rms_arcsec,
        rms_thermal_arcsec: (rss / n as f64).sqrt(),
    };
    let preferred = if comparison.bic_thermal < comparison.bic_time {
        PreferredModel::Thermal
    } else {
        PreferredModel::Time
    };
    let mut notes = Vec::new();
    if correlation.abs() > INSEPARABLE_CORRELATION {
        notes.push(format!(
            "c_T and c_Ṫ are not separated by this run (correlation {}): its temperature is close to one exponential, for which ∫(T − T_ref)dt = (T∞ − T_ref)t − τ_T(T − T₀); only c_T − c_Ṫ/τ_T is well determined",
            sig(correlation, 4)
        ));
    }
    Some(ThermalModel {
        c0_ppm: c0.value,
        c_t_ppm_per_c: c_t.value,
        c_tdot_ppm_s_per_c: c_tdot.value,
        dsfc1_ppm_per_h: dsfc1.value,
        t_ref_c,
        uncertainty: ThermalUncertainty {
            c0_ppm: c0,
            c_t_ppm_per_c: c_t,
            c_tdot_ppm_s_per_c: c_tdot,
            dsfc1_ppm_per_h: dsfc1,
        },
        correlation_c_t_c_tdot: correlation,
        covariance_ppm,
        comparison,
        preferred,
        notes,
    })
}

/// The covariance `G C Gᵀ` of the coefficients whose gradients (rows of G)
/// are `gradients`, from the covariance `cov` of the fit's parameters.
fn coefficient_covariance<const K: usize>(
    gradients: &[[f64; K]; 4],
    cov: &nalgebra::DMatrix<f64>,
) -> [[f64; 4]; 4] {
    let mut out = [[0.0; 4]; 4];
    for (a, ga) in gradients.iter().enumerate() {
        let ga = DVector::from_row_slice(ga);
        for (b, gb) in gradients.iter().enumerate() {
            let gb = DVector::from_row_slice(gb);
            out[a][b] = (ga.transpose() * cov * &gb)[(0, 0)];
        }
    }
    out
}

/// One run of a joint thermal fit ([`fit_joint_thermal_model`]): its
/// times, periods, angle-time curve Θ (arcsec), temperatures (°C, as read:
/// smoothed here as for [`fit_thermal_model`]) and Ω_r (arcsec/s).
pub struct JointRun<'a> {
    pub time_s: &'a [f64],
    pub period_s: &'a [f64],
    pub theta: AngleTimeCurve<'a>,
    pub temperature_c: &'a [f64],
    pub rotation_rate_arcsec_s: f64,
}

/// The thermal model fitted to several runs at once: c_T, c_Ṫ and ΔSFC1
/// shared, an offset (c₀ and Θ's constant) of each run's own.
#[derive(Debug, Clone, PartialEq)]
pub struct JointThermalModel {
    /// c_T, c_Ṫ, ΔSFC1, T_ref (the period-weighted mean temperature of all
    /// runs) and, as c₀, the runs' c₀ weighted by their durations.
    pub terms: ThermalTerms,
    pub uncertainty: ThermalUncertainty,
    /// Covariance of (c₀, c_T, c_Ṫ, ΔSFC1) as [`ThermalModel::covariance_ppm`].
    pub covariance_ppm: [[f64; 4]; 4],
    pub correlation_c_t_c_tdot: f64,
    /// Each run's c₀ (ppm), relative to its own mean output.
    pub c0_per_run_ppm: Vec<f64>,
    /// Doubts, in words.
    pub notes: Vec<String>,
}

/// Fits `ΔSFC = c₀,k + c_T(T − T_ref) + c_Ṫ dT/dt + ΔSFC1·t` to the runs
/// `runs` jointly: each run's Θ/Ω_r (ppm·s, so that runs at other rotation
/// rates share the same coefficients) is linear in its own `{1, t}` and
/// the shared `{t², ∫(T − T_ref), T − T₀}`, one stacked least-squares
/// problem of scaled columns solved by Householder QR (never normal
/// equations), as [`fit_thermal_model`] for one run. The covariance is the
/// sandwich `A⁻¹ (Σ_k J_kᵀ Σ_k J_k) A⁻¹` with each run's own white +
/// random-walk noise (estimated from its residuals) and the runs
/// independent. Runs of different temperature histories (a cold start and
/// an ambient step or cycle, soaks at two temperatures) separate c_T from
/// c_Ṫ where one exponential cannot. `None` when the columns are singular
/// or a number is not finite.
pub fn fit_joint_thermal_model(runs: &[JointRun<'_>]) -> Option<JointThermalModel> {
    let r_count = runs.len();
    if r_count == 0
        || runs.iter().any(|r| {
            let n = r.time_s.len();
            n < 12
                || r.period_s.len() != n
                || r.theta.len() != n
                || r.temperature_c.len() != n
                || !(r.rotation_rate_arcsec_s > 0.0)
        })
    {
        return None;
    }
    let smoothed: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| {
            let n = r.time_s.len();
            smoothed_temperature_c(r.temperature_c, smoothing_window(n, r.time_s[n - 1]))
        })
        .collect();
    let (weighted, total): (f64, f64) = runs
        .iter()
        .zip(&smoothed)
        .flat_map(|(r, t)| t.iter().zip(r.period_s))
        .fold((0.0, 0.0), |(a, b), (t, p)| (a + t * p, b + p));
    let t_ref_c = weighted / total;
    let integrals: Vec<(TemperatureIntegral<'_>, f64)> = runs
        .iter()
        .zip(&smoothed)
        .map(|(r, t)| TemperatureIntegral::new(t, r.period_s, t_ref_c))
        .collect();
    let max_abs = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0f64, |m, x| m.max(x.abs()));
    let integral_scale = integrals.iter().map(|i| i.1).fold(0.0, f64::max);
    let difference_scale = smoothed
        .iter()
        .map(|t| max_abs(&mut t.iter().map(|v| v - t[0])))
        .fold(0.0, f64::max);
    // Θ/Ω_r in ppm·s.
    let ppm_s = |r: &JointRun<'_>| 1e6 / r.rotation_rate_arcsec_s;
    let y_scale = runs
        .iter()
        .map(|r| ppm_s(r) * max_abs(&mut r.theta.values()))
        .fold(0.0, f64::max);
    let span_s = runs
        .iter()
        .map(|r| r.time_s[r.time_s.len() - 1])
        .fold(0.0, f64::max);
    if !(integral_scale > 0.0 && difference_scale > 0.0 && y_scale > 0.0 && span_s > 0.0)
        || !(integral_scale.is_finite() && difference_scale.is_finite() && y_scale.is_finite())
    {
        return None;
    }
    // Columns: run k's 1 and t/S at 2k, 2k + 1; then (t/S)², I/s_I, D/s_D.
    let k_all = 2 * r_count + 3;
    let shared = 2 * r_count;
    let row = |k: usize, i: usize, out: &mut [f64]| {
        let r = &runs[k];
        out.iter_mut().for_each(|v| *v = 0.0);
        let v = r.time_s[i] / span_s;
        out[2 * k] = 1.0;
        out[2 * k + 1] = v;
        out[shared] = v * v;
        out[shared + 1] = integrals[k].0.at(i) / integral_scale;
        out[shared + 2] = (smoothed[k][i] - smoothed[k][0]) / difference_scale;
    };
    let mut qr = StreamingQr::new(k_all + 1);
    let mut buf = vec![0.0; k_all + 1];
    for (k, r) in runs.iter().enumerate() {
        let scale = ppm_s(r) / y_scale;
        for (i, theta) in r.theta.values().enumerate() {
            row(k, i, &mut buf[..k_all]);
            buf[k_all] = theta * scale;
            qr.push_row(&buf);
        }
    }
    let rr = qr.finish();
    let a_r = rr.view((0, 0), (k_all, k_all)).into_owned();
    let largest = (0..k_all).map(|i| a_r[(i, i)].abs()).fold(0.0, f64::max);
    if (0..k_all).any(|i| !(a_r[(i, i)].abs() > largest * 1e-12)) {
        return None;
    }
    let c = solve_upper(
        &a_r,
        &rr.view((0, k_all), (k_all, 1)).column(0).into_owned(),
    );
    let a_inv = a_r.solve_upper_triangular(&nalgebra::DMatrix::identity(k_all, k_all))?;
    let ata_inv = &a_inv * a_inv.transpose();
    // The meat Σ_k (w_k R_kᵀR_k + q_k R_w,kᵀR_w,k) as R_Mᵀ R_M, from the QR
    // of the stacked √w_k R_k and √q_k R_w,k (crate::uncertainty's
    // sandwich, run by run).
    let mut meat = StreamingQr::new(k_all);
    for (k, r) in runs.iter().enumerate() {
        let n = r.time_s.len();
        let to_ppm = ppm_s(r);
        let model_at = |i: usize| {
            let mut j = vec![0.0; k_all];
            row(k, i, &mut j);
            y_scale * j.iter().zip(&c).map(|(a, b)| a * b).sum::<f64>() / to_ppm
        };
        let residuals_from = |i: usize| {
            r.theta
                .values_from(i)
                .zip(i..)
                .map(|(theta, i)| theta - model_at(i))
        };
        let (noise, log_likelihood) = estimate_noise_of_residuals_from(residuals_from, r.period_s);
        if !log_likelihood.is_finite() {
            return None;
        }
        // The run's noise in the scaled units of the stacked fit.
        let y2 = (y_scale / to_ppm).powi(2);
        let white = noise.white_angle_noise_arcsec.powi(2) / y2;
        let q = noise.random_walk_arcsec2_per_s / y2;
        let (mut own, mut walk) = (StreamingQr::new(k_all), StreamingQr::new(k_all));
        let (mut out, mut suffix, mut scaled) =
            (vec![0.0; k_all], vec![0.0; k_all], vec![0.0; k_all]);
        for i in 0..n {
            row(k, i, &mut out);
            own.push_row(&out);
        }
        for i in (0..n).rev() {
            row(k, i, &mut out);
            let w = r.period_s[i].sqrt();
            for j in 0..k_all {
                suffix[j] += out[j];
                scaled[j] = w * suffix[j];
            }
            walk.push_row(&scaled);
        }
        let (own, walk) = (own.finish(), walk.finish());
        for (m, f) in [(own, white.max(0.0).sqrt()), (walk, q.max(0.0).sqrt())] {
            for i in 0..k_all {
                let scaled_row: Vec<f64> = (0..k_all).map(|j| f * m[(i, j)]).collect();
                meat.push_row(&scaled_row);
            }
        }
    }
    let h = meat.finish() * &ata_inv;
    let cov = h.transpose() * &h;
    // The coefficients, linear in c (ppm units): c₀,k = y s_k/S,
    // ΔSFC1 = 2·3600·y q/S², c_T = y b_T/s_I, c_Ṫ = y b_D/s_D.
    let durations: Vec<f64> = runs.iter().map(|r| r.time_s[r.time_s.len() - 1]).collect();
    let total_s: f64 = durations.iter().sum();
    let mut gradients = vec![vec![0.0; k_all]; 4];
    for (k, d) in durations.iter().enumerate() {
        gradients[0][2 * k + 1] = y_scale / span_s * d / total_s;
    }
    gradients[1][shared + 1] = y_scale / integral_scale;
    gradients[2][shared + 2] = y_scale / difference_scale;
    gradients[3][shared] = 2.0 * 3600.0 * y_scale / (span_s * span_s);
    let value = |g: &[f64]| g.iter().zip(&c).map(|(a, b)| a * b).sum::<f64>();
    let mut covariance_ppm = [[0.0; 4]; 4];
    for a in 0..4 {
        for b in 0..4 {
            let (ga, gb) = (
                DVector::from_column_slice(&gradients[a]),
                DVector::from_column_slice(&gradients[b]),
            );
            covariance_ppm[a][b] = (ga.transpose() * &cov * gb)[(0, 0)];
        }
    }
    let estimate =
        |k: usize| Estimate::symmetric(value(&gradients[k]), covariance_ppm[k][k].max(0.0).sqrt());
    let [c0, c_t, c_tdot, dsfc1] = [0, 1, 2, 3].map(estimate);
    let c0_per_run_ppm: Vec<f64> = (0..r_count)
        .map(|k| y_scale * c[2 * k + 1] / span_s)
        .collect();
    let correlation = covariance_ppm[1][2] / (covariance_ppm[1][1] * covariance_ppm[2][2]).sqrt();
    if ![c0.value, c_t.value, c_tdot.value, dsfc1.value]
        .iter()
        .chain(&c0_per_run_ppm)
        .all(|v| v.is_finite())
    {
        return None;
    }
    let mut notes = Vec::new();
    if correlation.abs() > INSEPARABLE_CORRELATION {
        notes.push(format!(
            "c_T and c_Ṫ are not separated by these runs (correlation {}): their temperatures are close to exponentials of one time constant; only c_T − c_Ṫ/τ_T is well determined",
            sig(correlation, 4)
        ));
    }
    Some(JointThermalModel {
        terms: ThermalTerms {
            c0_ppm: c0.value,
            c_t_ppm_per_c: c_t.value,
            c_tdot_ppm_s_per_c: c_tdot.value,
            dsfc1_ppm_per_h: dsfc1.value,
            t_ref_c,
        },
        uncertainty: ThermalUncertainty {
            c0_ppm: c0,
            c_t_ppm_per_c: c_t,
            c_tdot_ppm_s_per_c: c_tdot,
            dsfc1_ppm_per_h: dsfc1,
        },
        covariance_ppm,
        correlation_c_t_c_tdot: correlation,
        c0_per_run_ppm,
        notes,
    })
}

/// τ_T / (1/α) with its 95% interval, from the two intervals taken as
/// independent normal in the logarithm (half-width / 1.96 each).
pub fn ratio_with_interval(
    tau_t_s: f64,
    tau_t_ci95: [f64; 2],
    thermal_delay_s: f64,
    thermal_delay_ci95: [f64; 2],
) -> (f64, Option<[f64; 2]>) {
    let ratio = tau_t_s / thermal_delay_s;
    let se = |ci: [f64; 2]| (ci[1] / ci[0]).ln() / (2.0 * crate::uncertainty::Z95);
    let (a, b) = (se(tau_t_ci95), se(thermal_delay_ci95));
    let s = (a * a + b * b).sqrt();
    let ci = (s.is_finite() && ratio > 0.0 && ratio.is_finite()).then(|| {
        let z = crate::uncertainty::Z95 * s;
        [ratio * (-z).exp(), ratio * z.exp()]
    });
    (ratio, ci)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A first-order record without noise gives its τ_T back.
    #[test]
    fn exact_response_is_recovered() {
        let time_s: Vec<f64> = (1..=5000).map(|i| i as f64 * 1.5).collect();
        let temp: Vec<f64> = time_s
            .iter()
            .map(|t| 35.0 - 12.0 * (-t / 1800.0).exp() + 1e-4 * ((t * 7.3).sin()))
            .collect();
        let period_s = vec![1.5; time_s.len()];
        let r = fit_temperature_response(
            &time_s,
            &period_s,
            &temp,
            TimeConstantRange::for_run(1.5, 7500.0),
        );
        assert_eq!(r.status, ResponseStatus::Fits, "{r:?}");
        let tau = r.tau_t_s.unwrap();
        assert!((tau / 1800.0 - 1.0).abs() < 1e-3, "{tau}");
        assert!(
            (r.t_inf_c - 35.0).abs() < 1e-3 && (r.t0_c - 23.0).abs() < 1e-3,
            "{r:?}"
        );
        let ci = r.tau_t_ci95.unwrap();
        assert!(ci[0] < tau && tau < ci[1], "{ci:?}");
    }

    /// A ramp does not settle, a constant is flat, a sinusoid is not first-order.
    #[test]
    fn records_that_do_not_fit_say_so() {
        let time_s: Vec<f64> = (1..=4000).map(|i| i as f64 * 1.5).collect();
        let range = TimeConstantRange::for_run(1.5, 6000.0);
        let p = vec![1.5; time_s.len()];
        let flat: Vec<f64> = time_s.iter().map(|_| 25.0).collect();
        assert_eq!(
            fit_temperature_response(&time_s, &p, &flat, range).status,
            ResponseStatus::Flat
        );
        let cycle: Vec<f64> = time_s
            .iter()
            .map(|t| 30.0 - 5.0 * (-t / 1000.0).exp() + 0.5 * (t / 300.0).sin())
            .collect();
        let r = fit_temperature_response(&time_s, &p, &cycle, range);
        assert_eq!(r.status, ResponseStatus::NotFirstOrder, "{r:?}");
        assert!(r.note.unwrap().contains("not a first-order"));
    }

    #[test]
    fn smoothing_keeps_a_line_and_quiets_noise() {
        let line: Vec<f64> = (0..200).map(|k| 20.0 + 0.01 * k as f64).collect();
        let s = smoothed_temperature_c(&line, 21);
        assert!(s.iter().zip(&line).all(|(a, b)| (a - b).abs() < 1e-9));
        let zigzag: Vec<f64> = (0..200)
            .map(|k| if k % 2 == 0 { 0.01 } else { 0.0 })
            .collect();
        let s = smoothed_temperature_c(&zigzag, 21);
        assert!(
            s[100..].iter().all(|v| (v - 0.005).abs() < 1e-3),
            "{:?}",
            &s[100..110]
        );
    }

    #[test]
    fn correction_of_a_constant_temperature_is_the_constant_and_linear_terms() {
        let terms = ThermalTerms {
            c0_ppm: 0.1,
            c_t_ppm_per_c: 0.01,
            c_tdot_ppm_s_per_c: 5.0,
            dsfc1_ppm_per_h: 0.0036,
            t_ref_c: 20.0,
        };
        let d = terms.dsfc_ppm_per_revolution(&[2.0, 2.0], &[30.0, 30.0]);
        // 0.1 + 0.01·10 + 0.0036·(t̄/3600): t̄ = 1 s, 3 s.
        assert!((d[0] - (0.2 + 1e-6)).abs() < 1e-12 && (d[1] - (0.2 + 3e-6)).abs() < 1e-12);
    }
}
