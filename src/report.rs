//! The report format of rlg-sfc: one JSON document
//! `{"runs": [...], "summary": {...}}`, written by `rlg-sfc analyze --json`
//! and by the page's "Download JSON"; plus the readable table and the
//! per-revolution series CSV.

use crate::allan::{AllanPoint, NoiseFigures};
use crate::analysis::RunAnalysis;
use crate::earth::EarthRate;
use crate::error::Error;
use crate::fit::{ExpPolyFit, FitStatus, Terms};
use crate::format::{noise_coefficient, shown, sig, statistic};
use crate::ingest::RunForm;
use crate::ml::MlFit;
use crate::provenance::Provenance;
use crate::screening::ScreeningReport;
use crate::series::KnCheck;
use crate::settings::KnSource;
use crate::stats::std_dev;
use crate::terms::{SfcTerms, Term};
use crate::thermal::{PreferredModel, TemperatureAnalysis, ThermalModel};
use crate::uncertainty::{Estimate, EstimatorCheck, NoiseModel, TermVerdicts, Uncertainties};
use serde::Serialize;
use std::fmt::Write as _;

/// Version of the report's layout.
pub const REPORT_FORMAT: &str = "rlg-sfc-report/1";

/// One fitted model, in the paper's units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitReport {
    pub terms: Terms,
    pub b0_arcsec: f64,
    pub b1_arcsec_per_s: f64,
    pub b2_arcsec_per_s2: f64,
    pub b3_arcsec: f64,
    pub alpha_per_s: f64,
    pub thermal_delay_s: f64,
    pub rms_arcsec: f64,
    pub rss_arcsec2: f64,
    pub status: FitStatus,
    pub iterations: usize,
}

impl From<&ExpPolyFit> for FitReport {
    fn from(f: &ExpPolyFit) -> Self {
        FitReport {
            terms: f.terms,
            b0_arcsec: f.b0_arcsec,
            b1_arcsec_per_s: f.b1_arcsec_per_s,
            b2_arcsec_per_s2: f.b2_arcsec_per_s2,
            b3_arcsec: f.b3_arcsec,
            alpha_per_s: f.alpha_per_s,
            thermal_delay_s: 1.0 / f.alpha_per_s,
            rms_arcsec: f.rms_arcsec,
            rss_arcsec2: f.rss_arcsec2,
            status: f.status,
            iterations: f.iterations,
        }
    }
}

/// Everything reported for one run. Field names carry their units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    pub name: String,
    pub form: RunForm,
    pub revolutions: usize,
    pub duration_s: f64,
    pub kn_pulse_per_arcsec: Option<f64>,
    pub kn_source: KnSource,
    pub mean_period_s: f64,
    pub rotation_rate_deg_s: f64,
    pub rotation_rate_arcsec_s: f64,
    pub mean_rate_deg_h: f64,
    pub rate_noise_deg_h: f64,
    pub corrected_noise_deg_h: f64,
    pub fit4: FitReport,
    pub fit3: FitReport,
    pub dsfc0_ppm: f64,
    pub dsfc1_ppm_per_h: f64,
    pub dsfc2_ppm: f64,
    pub alpha_per_s: f64,
    pub thermal_delay_s: f64,
    pub thermal_delay_min: f64,
    pub theta_deg: f64,
    pub dtheta_arcsec_per_h: f64,
    pub time_constant_search_s: [f64; 2],
    /// Standard errors and 95% intervals under the two-component noise model.
    pub uncertainty: Option<Uncertainties>,
    /// The naive s²(JᵀJ)⁻¹ intervals, for comparison only (too narrow).
    pub uncertainty_naive: Option<Uncertainties>,
    pub noise: NoiseReport,
    pub terms: Option<TermVerdicts>,
    /// Allan deviation of the output rate before and after the correction.
    pub allan: AllanReport,
    /// Defects found in the run and what was done with those rows.
    pub screening: Option<ScreeningReport>,
    pub notes: Vec<String>,
    /// The K_n used beside the K_n the counts imply, with a warning when
    /// they differ by more than 1e-3 (count runs; null for rate runs).
    pub kn_check: Option<KnCheck>,
    /// The paper's estimate against the maximum-likelihood one (Hausman's
    /// test on α and ΔSFC2: `alpha_z`, `dsfc2_z`, `threshold_z`, and a
    /// `warning` when the paper's intervals are too narrow for the run);
    /// null where either is not made, the noise model fails or α is not
    /// identifiable.
    pub estimator_check: Option<EstimatorCheck>,
    /// Which estimate fills the numbers above: "paper" (least squares of
    /// Θ, Eq. 7) or "ml" (maximum likelihood of its increments).
    pub estimator: &'static str,
    /// The maximum-likelihood estimate, whichever fills the numbers above.
    pub ml: Option<MlReport>,
    /// The paper's estimate, when the maximum-likelihood one fills the
    /// numbers above.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paper: Option<EstimateReport>,
    /// `{latitude_deg, earth_rate_deg_h, bias_deg_h, bias_stderr_deg_h,
    /// bias_ci95, implied_tilt_arcsec, implied_tilt_ci95}`: the Earth rate
    /// Ω_E·sin φ of a vertical axis, the bias Ω_m − Ω_e and the meridian
    /// tilt it implies; null without a latitude.
    pub earth: Option<EarthRate>,
    /// The lock-in term (Ω₁/KΩ_r)² of Eq. (1) (ppm); null without a
    /// lock-in threshold.
    pub lock_in_ppm: Option<f64>,
    /// The exact lock-in scale-factor term √(1 − (Ω₁/KΩ_r)²) − 1 (ppm).
    pub lock_in_sfc_ppm: Option<f64>,
    /// The turntable's sense from the sign of the counts: "cw" (positive
    /// counts, the gyro's positive sense) or "ccw" (negative counts,
    /// analysed as −N); "cw" for rate runs.
    pub direction: &'static str,
    /// `{columns, tau_t_s, tau_t_ci95, t0_c, t_inf_c, rms_c,
    /// ratio_to_thermal_delay, ratio_ci95, residual_lag1, status, note}`:
    /// the first-order fit of the temperature and τ_T / (1/α); null
    /// without a temperature column.
    pub temperature: Option<TemperatureAnalysis>,
    /// `{c0_ppm, c_t_ppm_per_c, c_tdot_ppm_s_per_c, dsfc1_ppm_per_h,
    /// t_ref_c, uncertainty, correlation_c_t_c_tdot, comparison, preferred,
    /// notes}`: ΔSFC = c₀ + c_T(T − T_ref) + c_Ṫ dT/dt + ΔSFC1·t fitted on
    /// the same Θ, compared with the time model; null without a
    /// temperature column.
    pub thermal_model: Option<ThermalModel>,
}

/// One estimate of the paper's quantities, with its noise, intervals and
/// verdicts (the same keys as a run's top level).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EstimateReport {
    pub dsfc0_ppm: f64,
    pub dsfc1_ppm_per_h: f64,
    pub dsfc2_ppm: f64,
    pub alpha_per_s: f64,
    pub thermal_delay_s: f64,
    pub thermal_delay_min: f64,
    pub dtheta_arcsec_per_h: f64,
    pub uncertainty: Option<Uncertainties>,
    pub noise: NoiseReport,
    pub terms: Option<TermVerdicts>,
}

impl EstimateReport {
    /// The value of `term` this estimate gives.
    pub fn value_of(&self, term: Term) -> f64 {
        match term {
            Term::Alpha => self.alpha_per_s,
            Term::ThermalDelay => self.thermal_delay_s,
            Term::Dsfc0 => self.dsfc0_ppm,
            Term::Dsfc1 => self.dsfc1_ppm_per_h,
            Term::Dsfc2 => self.dsfc2_ppm,
            Term::Dtheta => self.dtheta_arcsec_per_h,
        }
    }

    fn of(
        t: &SfcTerms,
        uncertainty: Option<Uncertainties>,
        noise: NoiseReport,
        terms: Option<TermVerdicts>,
    ) -> Self {
        EstimateReport {
            dsfc0_ppm: t.dsfc0_ppm,
            dsfc1_ppm_per_h: t.dsfc1_ppm_per_h,
            dsfc2_ppm: t.dsfc2_ppm,
            alpha_per_s: t.alpha_per_s,
            thermal_delay_s: t.thermal_delay_s,
            thermal_delay_min: t.thermal_delay_s / 60.0,
            dtheta_arcsec_per_h: t.dtheta_arcsec_per_h,
            uncertainty,
            noise,
            terms,
        }
    }
}

/// The maximum-likelihood estimate: the paper's quantities, and the fit
/// itself (coefficients, noise, likelihood-ratio tests, the profile
/// interval of α, the check of the noise model on the whitened increments).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MlReport {
    #[serde(flatten)]
    pub estimate: EstimateReport,
    pub b1_arcsec_per_s: f64,
    pub b2_arcsec_per_s2: f64,
    pub b3_arcsec: f64,
    /// Whether the noise model holds (the whitened increments are white):
    /// when false, the intervals are over-confident.
    pub noise_model_holds: bool,
    pub fit: MlFit,
}

/// The method of the maximum-likelihood estimate's noise.
const ML_NOISE_METHOD: &str = "maximum likelihood jointly with the terms, on the increments of the angle-time curve; model: white angle noise + angle random walk";

/// Allan deviation curves (deg/h) and the noise figures read from them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AllanReport {
    pub before: Vec<AllanPoint>,
    pub after: Vec<AllanPoint>,
    pub noise_before: Option<NoiseFigures>,
    pub noise_after: Option<NoiseFigures>,
}

/// The noise of Θ estimated from the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseReport {
    pub white_angle_noise_arcsec: f64,
    pub arw_deg_per_sqrt_h: f64,
    pub random_walk_arcsec2_per_s: f64,
    pub method: &'static str,
}

impl From<&NoiseModel> for NoiseReport {
    fn from(n: &NoiseModel) -> Self {
        NoiseReport::with_method(n, "maximum likelihood on the first differences of the 4-term residuals, model: white angle noise + angle random walk")
    }
}

impl NoiseReport {
    fn with_method(n: &NoiseModel, method: &'static str) -> Self {
        NoiseReport {
            white_angle_noise_arcsec: n.white_angle_noise_arcsec,
            arw_deg_per_sqrt_h: n.arw_deg_per_sqrt_h(),
            random_walk_arcsec2_per_s: n.random_walk_arcsec2_per_s,
            method,
        }
    }
}

impl From<&RunAnalysis> for RunReport {
    fn from(a: &RunAnalysis) -> Self {
        let n = a.revolutions();
        let t = &a.terms;
        RunReport {
            name: a.name.clone(),
            form: a.form,
            revolutions: n,
            duration_s: a.duration_s(),
            kn_pulse_per_arcsec: a.kn_pulse_per_arcsec,
            kn_source: a.kn_source,
            mean_period_s: a.duration_s() / n as f64,
            rotation_rate_deg_s: a.rotation_rate_arcsec_s / 3600.0,
            rotation_rate_arcsec_s: a.rotation_rate_arcsec_s,
            mean_rate_deg_h: a.mean_rate_deg_h,
            rate_noise_deg_h: std_dev(&a.rate_deg_h),
            corrected_noise_deg_h: a.corrected_noise_deg_h,
            fit4: (&a.fit4).into(),
            fit3: (&a.fit3).into(),
            dsfc0_ppm: t.dsfc0_ppm,
            dsfc1_ppm_per_h: t.dsfc1_ppm_per_h,
            dsfc2_ppm: t.dsfc2_ppm,
            alpha_per_s: t.alpha_per_s,
            thermal_delay_s: t.thermal_delay_s,
            thermal_delay_min: t.thermal_delay_s / 60.0,
            theta_deg: a.theta_deg,
            dtheta_arcsec_per_h: t.dtheta_arcsec_per_h,
            time_constant_search_s: [
                a.time_constant_range.shortest_s,
                a.time_constant_range.longest_s,
            ],
            uncertainty: a.uncertainty,
            uncertainty_naive: a.naive_uncertainty,
            noise: (&a.noise).into(),
            terms: a.verdicts.clone(),
            allan: AllanReport {
                before: a.allan_before.clone(),
                after: a.allan_after.clone(),
                noise_before: a.allan_noise_before.clone(),
                noise_after: a.allan_noise_after.clone(),
            },
            screening: a.screening.clone(),
            notes: a.notes.clone(),
            kn_check: a.kn_check.clone(),
            estimator_check: a.estimator_check.clone(),
            estimator: a.estimator.name(),
            ml: a.ml.as_ref().map(|m| MlReport {
                estimate: EstimateReport::of(
                    &m.terms,
                    m.uncertainty,
                    NoiseReport::with_method(&m.noise, ML_NOISE_METHOD),
                    Some(m.verdicts.clone()),
                ),
                b1_arcsec_per_s: m.fit.b1_arcsec_per_s,
                b2_arcsec_per_s2: m.fit.b2_arcsec_per_s2,
                b3_arcsec: m.fit.b3_arcsec,
                noise_model_holds: m.fit.whiteness.noise_model_holds,
                fit: m.fit.clone(),
            }),
            paper: a.paper.as_ref().map(|p| {
                EstimateReport::of(
                    &p.terms,
                    p.uncertainty,
                    (&p.noise).into(),
                    p.verdicts.clone(),
                )
            }),
            earth: a.earth,
            lock_in_ppm: a.lock_in_ppm,
            lock_in_sfc_ppm: a.lock_in_sfc_ppm,
            direction: if a.counts_negated { "ccw" } else { "cw" },
            temperature: a.temperature.clone(),
            thermal_model: a.thermal_model.clone(),
        }
    }
}

/// Mean, standard deviation (n − 1), min and max of one quantity across runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spread {
    pub mean: f64,
    pub std: Option<f64>,
    pub min: f64,
    pub max: f64,
    /// Runs left out because they do not identify the quantity (their own
    /// verdicts say so: [`crate::uncertainty::TermVerdicts::identifies`]).
    #[serde(skip_serializing_if = "is_zero")]
    pub left_out: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

impl RunReport {
    /// Whether this run determines the quantity `key` (a key of
    /// [`Uncertainties`]) by its own verdicts
    /// ([`crate::uncertainty::TermVerdicts::identifies`], with the longest
    /// time constant its interval allows); a run without verdicts does.
    pub fn identifies(&self, key: &str) -> bool {
        crate::uncertainty::TermVerdicts::run_identifies(
            self.terms.as_ref(),
            key,
            self.thermal_delay_s,
            self.uncertainty.as_ref(),
            self.duration_s,
        )
    }

    /// The value of `term` the report gives.
    pub fn value_of(&self, term: Term) -> f64 {
        match term {
            Term::Alpha => self.alpha_per_s,
            Term::ThermalDelay => self.thermal_delay_s,
            Term::Dsfc0 => self.dsfc0_ppm,
            Term::Dsfc1 => self.dsfc1_ppm_per_h,
            Term::Dsfc2 => self.dsfc2_ppm,
            Term::Dtheta => self.dtheta_arcsec_per_h,
        }
    }
}

/// The values of `key` (a key of [`Uncertainties`]) over the runs that
/// identify it, and how many runs were left out: a run whose α is not
/// identifiable has a 1/α, a ΔSFC2 (and, at a long time constant, a ΔSFC0
/// and ΔSFC1) that say nothing, and would move a mean by any amount.
pub fn identified_values(
    runs: &[RunReport],
    key: &str,
    value: fn(&RunReport) -> f64,
) -> (Vec<f64>, usize) {
    let (kept, left): (Vec<&RunReport>, Vec<&RunReport>) =
        runs.iter().partition(|r| r.identifies(key));
    (kept.into_iter().map(value).collect(), left.len())
}

impl Spread {
    pub fn of(values: &[f64]) -> Option<Spread> {
        if values.is_empty() {
            return None;
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let std = (values.len() > 1)
            .then(|| (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
        Some(Spread {
            mean,
            std,
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            left_out: 0,
        })
    }

    /// The spread of `key` over the runs that identify it
    /// ([`identified_values`]); `None` when none does.
    pub fn of_identified(
        runs: &[RunReport],
        key: &str,
        value: fn(&RunReport) -> f64,
    ) -> Option<Spread> {
        let (values, left_out) = identified_values(runs, key, value);
        Spread::of(&values).map(|s| Spread { left_out, ..s })
    }
}

/// The summary across the runs that were analysed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub runs_analysed: usize,
    pub runs_failed: usize,
    pub alpha_per_s: Option<Spread>,
    pub thermal_delay_s: Option<Spread>,
    pub dsfc0_ppm: Option<Spread>,
    pub dsfc1_ppm_per_h: Option<Spread>,
    pub dsfc2_ppm: Option<Spread>,
    pub dtheta_arcsec_per_h: Option<Spread>,
}

impl Summary {
    pub fn of(runs: &[RunReport], failed: usize) -> Summary {
        let pick = |key, f| Spread::of_identified(runs, key, f);
        Summary {
            runs_analysed: runs.len(),
            runs_failed: failed,
            alpha_per_s: pick("alpha_per_s", |r| r.alpha_per_s),
            thermal_delay_s: pick("thermal_delay_s", |r| r.thermal_delay_s),
            dsfc0_ppm: pick("dsfc0_ppm", |r| r.dsfc0_ppm),
            dsfc1_ppm_per_h: pick("dsfc1_ppm_per_h", |r| r.dsfc1_ppm_per_h),
            dsfc2_ppm: pick("dsfc2_ppm", |r| r.dsfc2_ppm),
            dtheta_arcsec_per_h: pick("dtheta_arcsec_per_h", |r| r.dtheta_arcsec_per_h),
        }
    }
}

/// The whole report document.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub format: &'static str,
    /// Software, date, settings, gyro serial, operator and every input's
    /// SHA-256: set by the shell that writes the record (see
    /// [`Report::with_provenance`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
    pub runs: Vec<RunReport>,
    pub errors: Vec<Error>,
    pub summary: Summary,
}

impl Report {
    pub fn new(runs: Vec<RunReport>, errors: Vec<Error>) -> Report {
        let summary = Summary::of(&runs, errors.len());
        Report {
            format: REPORT_FORMAT,
            provenance: None,
            runs,
            errors,
            summary,
        }
    }

    /// The report as a test record, with its provenance.
    pub fn with_provenance(mut self, provenance: Provenance) -> Report {
        self.provenance = Some(provenance);
        self
    }

    pub fn to_json(&self) -> String {
        // Serialising plain structs of numbers and strings cannot fail;
        // non-finite floats become null.
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }
}

/// The report document for a set of outcomes, in the order given.
pub fn report_of<'a>(outcomes: impl IntoIterator<Item = &'a Result<RunAnalysis, Error>>) -> Report {
    let mut runs = Vec::new();
    let mut errors = Vec::new();
    for outcome in outcomes {
        match outcome {
            Ok(a) => runs.push(RunReport::from(a)),
            Err(e) => errors.push(e.clone()),
        }
    }
    Report::new(runs, errors)
}

/// One row of the per-run table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    pub quantity: &'static str,
    pub value: String,
    /// "± 1σ (95%: lo … hi)", empty when the quantity has no uncertainty.
    pub uncertainty: String,
    pub unit: &'static str,
}

fn row(quantity: &'static str, value: String, unit: &'static str) -> Row {
    Row {
        quantity,
        value,
        uncertainty: String::new(),
        unit,
    }
}

/// "± σ (95%: lo … hi)" with `digits` significant digits; an open end
/// (null in the JSON) is ∞, an unknown one "–".
pub fn uncertainty_text(e: &Estimate, digits: usize) -> String {
    let end = |v: f64| match v {
        v if v.is_finite() => sig(v, digits),
        v if v == f64::INFINITY => "∞".to_string(),
        v if v == f64::NEG_INFINITY => "−∞".to_string(),
        _ => "–".to_string(),
    };
    format!(
        "± {} (95%: {} … {})",
        if e.stderr.is_finite() {
            sig(e.stderr, 2)
        } else {
            "–".to_string()
        },
        end(e.ci95[0]),
        end(e.ci95[1])
    )
}

/// The Earth-rate line of a run, in words: Ω_e, the bias Ω_m − Ω_e with
/// its interval, and the tilt it implies.
pub fn earth_rate_line(e: &EarthRate) -> String {
    let tilt = match e.implied_tilt_arcsec {
        Some(t) => format!(
            "; if it is all tilt of the sensitive axis in the meridian, a tilt of {}″ ({}°)",
            sig(t, 3),
            sig(t / 3600.0, 3)
        ),
        None => " (at a pole a tilt changes Ω_e only to second order)".to_string(),
    };
    format!(
        "Earth rate: Ω_e = Ω_E·sin φ = {} deg/h at latitude {}° (vertical sensitive axis); bias Ω_m − Ω_e = {} ± {} deg/h (95%: {} … {}){tilt}",
        sig(e.earth_rate_deg_h, 4),
        sig(e.latitude_deg, 6),
        sig(e.bias_deg_h, 4),
        sig(e.bias_stderr_deg_h, 2),
        sig(e.bias_ci95[0], 4),
        sig(e.bias_ci95[1], 4),
    )
}

/// The thermal line of a run, in words: τ_T beside 1/α and their ratio,
/// and which model the run supports; `None` without a temperature.
pub fn thermal_line(r: &RunReport) -> Option<String> {
    let t = r.temperature.as_ref()?;
    let tau = match (t.tau_t_s, t.tau_t_ci95) {
        (Some(tau), Some(ci)) => format!(
            "τ_T = {} s (95%: {} … {}) beside 1/α = {} s",
            sig(tau, 4),
            sig(ci[0], 4),
            sig(ci[1], 4),
            sig(r.thermal_delay_s, 4)
        ),
        (Some(tau), None) => format!(
            "τ_T ≈ {} s (not identifiable) beside 1/α = {} s",
            sig(tau, 3),
            sig(r.thermal_delay_s, 4)
        ),
        (None, _) => format!(
            "no τ_T (the temperature is flat); 1/α = {} s",
            sig(r.thermal_delay_s, 4)
        ),
    };
    let ratio = match (t.ratio_to_thermal_delay, t.ratio_ci95) {
        (Some(q), Some(ci)) => format!(
            ", τ_T/(1/α) = {} (95%: {} … {})",
            sig(q, 3),
            sig(ci[0], 3),
            sig(ci[1], 3)
        ),
        (Some(q), None) => format!(", τ_T/(1/α) ≈ {}", sig(q, 3)),
        _ => String::new(),
    };
    let model = match &r.thermal_model {
        Some(m) => format!(
            "; the run supports the {} model (BIC {} thermal against {} time)",
            match m.preferred {
                PreferredModel::Thermal => "thermal",
                PreferredModel::Time => "time",
            },
            sig(m.comparison.bic_thermal, 7),
            sig(m.comparison.bic_time, 7)
        ),
        None => String::new(),
    };
    Some(format!(
        "Temperature ({}): {tau}{ratio}{model}",
        t.columns.join(", ")
    ))
}

/// The lock-in line of a run, in words, when a threshold was given.
pub fn lock_in_line(r: &RunReport) -> Option<String> {
    let ppm = r.lock_in_ppm?;
    Some(match r.lock_in_sfc_ppm {
        Some(exact) => format!(
            "Lock-in: (Ω₁/KΩ_r)² = {} ppm (Eq. 1; the exact scale-factor term √(1 − (Ω₁/KΩ_r)²) − 1 = {} ppm), against ΔSFC0 = {} ppm",
            sig(ppm, 3),
            sig(exact, 3),
            sig(r.dsfc0_ppm, 3)
        ),
        None => format!(
            "Lock-in: the threshold is not below the rotation rate ((Ω₁/KΩ_r)² = {} ppm): the gyro would be locked in",
            sig(ppm, 3)
        ),
    })
}

/// Rows of the per-run table.
pub fn table_rows(r: &RunReport) -> Vec<Row> {
    let mut rows = run_rows(r);
    rows.extend(fit_rows(&r.fit4, &FIT4_LABELS));
    rows.extend(fit_rows(&r.fit3, &FIT3_LABELS));
    rows.extend(term_rows(r));
    if let Some(t) = &r.temperature {
        rows.extend(temperature_rows(t));
    }
    if let Some(m) = &r.thermal_model {
        rows.extend(thermal_model_rows(m));
    }
    if let Some(l) = r.lock_in_ppm {
        rows.push(row("lock-in term (Ω₁/KΩ_r)², Eq. 1", sig(l, 3), "ppm"));
    }
    if let Some(l) = r.lock_in_sfc_ppm {
        rows.push(row("lock-in SF term √(1−(Ω₁/KΩ_r)²)−1", sig(l, 3), "ppm"));
    }
    if let Some(e) = &r.earth {
        rows.extend(earth_rows(e));
    }
    if let Some(f) = &r.allan.noise_before {
        rows.extend(allan_rows(f, "before correction"));
    }
    if let Some(f) = &r.allan.noise_after {
        rows.extend(allan_rows(f, "after correction"));
    }
    if let Some(v) = &r.terms {
        rows.extend(verdict_rows(v, r.estimator == "ml"));
    }
    rows
}

/// The run's figures and noise, and K_n.
fn run_rows(r: &RunReport) -> Vec<Row> {
    let mut rows = vec![
        row("revolutions", r.revolutions.to_string(), ""),
        row("duration", sig(r.duration_s, 6), "s"),
        row("rotation rate Ω_r", sig(r.rotation_rate_deg_s, 6), "deg/s"),
        row("mean output Ω_m", sig(r.mean_rate_deg_h, 5), "deg/h"),
        row(
            "output noise (1σ per revolution)",
            sig(r.rate_noise_deg_h, 3),
            "deg/h",
        ),
        row(
            "corrected noise (1σ)",
            sig(r.corrected_noise_deg_h, 3),
            "deg/h",
        ),
        row(
            "white angle noise σ_φ",
            sig(r.noise.white_angle_noise_arcsec, 3),
            "arcsec",
        ),
        row(
            "angle random walk",
            sig(r.noise.arw_deg_per_sqrt_h, 3),
            "deg/√h",
        ),
    ];
    if let Some(kn) = r.kn_pulse_per_arcsec {
        rows.push(row("K_n", format!("{kn}"), "pulse/arcsec"));
    }
    rows
}

/// A fit's row labels: b0, b1, b2, b3, α and RMS.
type FitLabels = [&'static str; 6];

const FIT4_LABELS: FitLabels = [
    "4-term b0",
    "4-term b1",
    "4-term b2",
    "4-term b3",
    "4-term α",
    "4-term fit RMS",
];

const FIT3_LABELS: FitLabels = [
    "3-term b0",
    "3-term b1",
    "3-term b2",
    "3-term b3",
    "3-term α",
    "3-term fit RMS",
];

/// A fit's coefficients (Eq. 7) and RMS.
fn fit_rows(f: &FitReport, label: &FitLabels) -> Vec<Row> {
    let mut rows = vec![
        row(label[0], sig(f.b0_arcsec, 6), "arcsec"),
        row(label[1], sig(f.b1_arcsec_per_s, 5), "arcsec/s"),
    ];
    if f.terms == Terms::Four {
        rows.push(row(label[2], sig(f.b2_arcsec_per_s2, 4), "arcsec/s²"));
    }
    rows.push(row(label[3], sig(f.b3_arcsec, 6), "arcsec"));
    rows.push(row(label[4], sig(f.alpha_per_s, 4), "1/s"));
    rows.push(row(label[5], sig(f.rms_arcsec, 3), "arcsec"));
    rows
}

/// The terms of Eq. (10) with their intervals, marked where the run does
/// not identify them, and the installation angle θ.
fn term_rows(r: &RunReport) -> Vec<Row> {
    let term_row = |term: Term, quantity: &'static str, digits: usize| Row {
        quantity,
        value: sig(r.value_of(term), digits),
        uncertainty: format!(
            "{}{}",
            r.uncertainty
                .as_ref()
                .map(|u| uncertainty_text(u.of(term), digits))
                .unwrap_or_default(),
            if r.identifies(term.key()) {
                ""
            } else {
                " not identifiable"
            }
        ),
        unit: term.unit(),
    };
    vec![
        term_row(Term::Dsfc0, "ΔSFC0 (relative to the run mean)", 4),
        term_row(Term::Dsfc1, "ΔSFC1", 4),
        term_row(Term::Dsfc2, "ΔSFC2", 4),
        term_row(Term::Alpha, "α", 4),
        term_row(Term::ThermalDelay, "thermal delay time 1/α", 4),
        row("thermal delay time 1/α", sig(r.thermal_delay_min, 4), "min"),
        row("installation angle θ", sig(r.theta_deg, 4), "deg"),
        term_row(Term::Dtheta, "installation-angle drift dθ", 3),
    ]
}

/// The temperature's time constant τ_T, its ratio to 1/α, and T₀ → T∞.
fn temperature_rows(t: &TemperatureAnalysis) -> Vec<Row> {
    let mut rows = Vec::new();
    if let Some(tau) = t.tau_t_s {
        rows.push(Row {
            quantity: "thermal time constant τ_T",
            value: sig(tau, 4),
            uncertainty: t
                .tau_t_ci95
                .map(|ci| format!("95%: {} … {}", sig(ci[0], 4), sig(ci[1], 4)))
                .unwrap_or_else(|| "not identifiable".to_string()),
            unit: "s",
        });
    }
    if let Some(q) = t.ratio_to_thermal_delay {
        rows.push(Row {
            quantity: "τ_T / (1/α)",
            value: sig(q, 3),
            uncertainty: t
                .ratio_ci95
                .map(|ci| format!("95%: {} … {}", sig(ci[0], 3), sig(ci[1], 3)))
                .unwrap_or_default(),
            unit: "",
        });
    }
    rows.push(row(
        "temperature T₀ → T∞",
        format!("{} → {}", sig(t.t0_c, 4), sig(t.t_inf_c, 4)),
        "°C",
    ));
    rows
}

/// The thermal model's coefficients, its ΔSFC1 and the model the run
/// supports.
fn thermal_model_rows(m: &ThermalModel) -> Vec<Row> {
    let mut rows = Vec::new();
    let u = &m.uncertainty;
    rows.push(Row {
        quantity: "thermal c_T",
        value: sig(m.c_t_ppm_per_c, 4),
        uncertainty: uncertainty_text(&u.c_t_ppm_per_c, 3),
        unit: "ppm/°C",
    });
    rows.push(Row {
        quantity: "thermal c_Ṫ",
        value: sig(m.c_tdot_ppm_s_per_c, 4),
        uncertainty: uncertainty_text(&u.c_tdot_ppm_s_per_c, 3),
        unit: "ppm·s/°C",
    });
    rows.push(Row {
        quantity: "thermal ΔSFC1",
        value: sig(m.dsfc1_ppm_per_h, 4),
        uncertainty: uncertainty_text(&u.dsfc1_ppm_per_h, 3),
        unit: "ppm/h",
    });
    rows.push(row(
        "model the run supports (BIC)",
        match m.preferred {
            PreferredModel::Thermal => "thermal".to_string(),
            PreferredModel::Time => "time".to_string(),
        },
        "",
    ));
    rows
}

/// The Earth rate at the latitude, the bias Ω_m − Ω_e and the tilt it
/// implies.
fn earth_rows(e: &EarthRate) -> Vec<Row> {
    let mut rows = Vec::new();
    rows.push(row("latitude φ", sig(e.latitude_deg, 6), "deg"));
    rows.push(row(
        "Earth rate Ω_e = Ω_E·sin φ",
        sig(e.earth_rate_deg_h, 5),
        "deg/h",
    ));
    rows.push(Row {
        quantity: "bias Ω_m − Ω_e",
        value: sig(e.bias_deg_h, 4),
        uncertainty: uncertainty_text(
            &Estimate {
                value: e.bias_deg_h,
                stderr: e.bias_stderr_deg_h,
                ci95: e.bias_ci95,
            },
            4,
        ),
        unit: "deg/h",
    });
    if let Some(t) = e.implied_tilt_arcsec {
        rows.push(row("tilt in the meridian (all bias)", sig(t, 4), "arcsec"));
    }
    rows
}

/// The Allan noise figures, `when` "before correction" or "after
/// correction".
fn allan_rows(f: &NoiseFigures, when: &str) -> [Row; 3] {
    let q: [&'static str; 3] = if when.starts_with("before") {
        [
            "Allan: angle random walk, before correction",
            "Allan: bias instability, before correction",
            "Allan: white angle noise, before correction",
        ]
    } else {
        [
            "Allan: angle random walk, after correction",
            "Allan: bias instability, after correction",
            "Allan: white angle noise, after correction",
        ]
    };
    [
        row(q[0], noise_coefficient(f.arw_deg_per_sqrt_h), "deg/√h"),
        row(q[1], noise_coefficient(f.bias_instability_deg_h), "deg/h"),
        row(
            q[2],
            noise_coefficient(f.white_angle_noise_arcsec),
            "arcsec",
        ),
    ]
}

/// The verdicts on the ΔSFC1 and ΔSFC2 terms, with their statistic (the
/// signed √LR of the maximum-likelihood estimate, else Wald's z).
fn verdict_rows(v: &TermVerdicts, ml: bool) -> [Row; 2] {
    [
        Row {
            quantity: if ml {
                "ΔSFC1 term, b2 (signed √LR)"
            } else {
                "ΔSFC1 term, b2 (Wald z)"
            },
            value: statistic(v.quadratic.z),
            uncertainty: v.quadratic.message.clone(),
            unit: "",
        },
        Row {
            quantity: if ml {
                "ΔSFC2 term (signed √LR)"
            } else {
                "ΔSFC2 term (Wald z)"
            },
            value: statistic(v.exponential.z),
            uncertainty: v.exponential.message.clone(),
            unit: "",
        },
    ]
}

/// The readable text report.
pub fn text_report(report: &Report) -> String {
    let mut out = String::new();
    for r in &report.runs {
        // Every text from a file with its control characters escaped.
        let _ = writeln!(out, "{}", shown(&r.name));
        for row in table_rows(r) {
            let _ = writeln!(
                out,
                "  {:<36} {:>16} {:<12} {}",
                row.quantity,
                row.value,
                row.unit,
                shown(&row.uncertainty)
            );
        }
        if let Some(v) = &r.terms {
            let _ = writeln!(out, "  {}", shown(&v.alpha_message));
        }
        if r.fit4.status != FitStatus::Converged {
            let why = match r.fit4.status {
                FitStatus::AlphaAtShortestTimeConstant => "the best time constant is the shortest searched (three revolutions): α is not identifiable",
                FitStatus::AlphaAtLongestTimeConstant => "the best time constant is the longest searched (100 × the run): the exponential cannot be told from the polynomial; α is not identifiable",
                FitStatus::IterationLimit => "the search for α stopped at its iteration limit; the result is the best point found",
                FitStatus::Converged => "",
            };
            let _ = writeln!(out, "  warning: 4-term fit: {why}");
        }
        for note in &r.notes {
            let _ = writeln!(out, "  note: {}", shown(note));
        }
        out.push('\n');
    }
    if report.runs.len() > 1 {
        let s = &report.summary;
        let _ = writeln!(
            out,
            "summary of {} runs (mean ± std, min … max)",
            s.runs_analysed
        );
        for (label, unit, spread) in [
            ("α", "1/s", &s.alpha_per_s),
            ("1/α", "s", &s.thermal_delay_s),
            ("ΔSFC0", "ppm", &s.dsfc0_ppm),
            ("ΔSFC1", "ppm/h", &s.dsfc1_ppm_per_h),
            ("ΔSFC2", "ppm", &s.dsfc2_ppm),
            ("dθ", "arcsec/h", &s.dtheta_arcsec_per_h),
        ] {
            match spread {
                Some(sp) => {
                    let _ = writeln!(
                        out,
                        "  {label:<8} {} ± {} {unit}   ({} … {}){}",
                        sig(sp.mean, 4),
                        sp.std.map(|v| sig(v, 2)).unwrap_or_else(|| "–".into()),
                        sig(sp.min, 4),
                        sig(sp.max, 4),
                        match sp.left_out {
                            0 => String::new(),
                            k => format!(
                                "; {k} run{} left out: not identifiable there",
                                if k == 1 { "" } else { "s" }
                            ),
                        }
                    );
                }
                None => {
                    let _ = writeln!(out, "  {label:<8} – (no run identifies it)");
                }
            }
        }
    }
    out
}

/// The per-revolution series as CSV: t, file time, rate, Θ, both fits, the
/// scale-factor change and the corrected rate.
pub fn series_csv(a: &RunAnalysis) -> String {
    let mut out = Vec::with_capacity(a.revolutions().saturating_mul(120));
    // Writing to a Vec cannot fail.
    let _ = write_series_csv(a, &mut out);
    String::from_utf8(out).unwrap_or_default()
}

/// [`series_csv`] written to `out` a row at a time (a long run's series is
/// never held whole: give a buffered writer).
pub fn write_series_csv(a: &RunAnalysis, out: &mut impl std::io::Write) -> std::io::Result<()> {
    let mut cursor = SeriesCsvCursor::default();
    out.write_all(cursor.header(a).as_bytes())?;
    cursor.write_rows(a, usize::MAX, out)
}

/// The series CSV of [`series_csv`] made a part at a time, for exports
/// that cannot hold it whole (the page's: a 10-million-revolution series
/// is about 1.9 GB, beyond one WebAssembly allocation and one JavaScript
/// string). Θ is carried from part to part, so the parts joined are
/// [`series_csv`] byte for byte.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SeriesCsvCursor {
    /// The next revolution to write (0-based).
    next_row: usize,
    /// Θ (arcsec) after the rows written.
    theta_arcsec: f64,
}

impl SeriesCsvCursor {
    /// The header line of run `a`'s series.
    pub fn header(&self, a: &RunAnalysis) -> String {
        let mut line = String::from("revolution,t_s,period_s,rate_deg_h,theta_arcsec,fit4_arcsec,fit3_arcsec,residual4_arcsec,residual3_arcsec,sfc_change_deg_h,corrected_rate_deg_h");
        line.push_str(if series_temperature(a).is_some() {
            ",temperature_c\n"
        } else {
            "\n"
        });
        line
    }

    /// Whether every row of `a` has been written.
    pub fn is_done(&self, a: &RunAnalysis) -> bool {
        self.next_row >= a.revolutions()
    }

    /// Writes the next `max_rows` rows (fewer at the end) of `a`'s series.
    pub fn write_rows(
        &mut self,
        a: &RunAnalysis,
        max_rows: usize,
        out: &mut impl std::io::Write,
    ) -> std::io::Result<()> {
        let temperature = series_temperature(a);
        let n = a.revolutions();
        let end = self.next_row.saturating_add(max_rows).min(n);
        let mut line = String::with_capacity(256);
        for i in self.next_row..end {
            line.clear();
            self.theta_arcsec += (a.rate_deg_h[i] - a.mean_rate_deg_h) * a.period_s[i];
            let theta = self.theta_arcsec;
            let t = a.time_s[i];
            let f4 = a.fit4.model.value_arcsec(t);
            let f3 = a.fit3.model.value_arcsec(t);
            let _ = write!(
                line,
                "{},{},{},{},{},{},{},{},{},{},{}",
                i + 1,
                t,
                a.period_s[i],
                a.rate_deg_h[i],
                theta,
                f4,
                f3,
                theta - f4,
                theta - f3,
                a.fit4.model.slope_arcsec_per_s(t),
                a.corrected_rate_deg_h_at(i)
            );
            if let Some(temp) = temperature {
                let _ = write!(line, ",{}", temp[i]);
            }
            line.push('\n');
            out.write_all(line.as_bytes())?;
            self.next_row = i + 1;
        }
        Ok(())
    }
}

/// The analysed temperature column (°C) of `a`'s series, when it has one
/// of the run's length.
fn series_temperature(a: &RunAnalysis) -> Option<&[f64]> {
    a.temperature
        .as_ref()
        .map(|t| t.primary_c())
        .filter(|t| t.len() == a.revolutions())
}

/// A plan as text: the basis, the predicted σ of each term against the
/// duration, and the recommended duration.
pub fn plan_text(p: &crate::plan::Plan) -> String {
    use crate::format::sig;
    use crate::terms::Term;
    use std::fmt::Write as _;
    let b = &p.basis;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Plan from {}: {} s a revolution, white angle noise {}″, ARW {} deg/√h, α {} 1/s (1/α {} s), ΔSFC2 {} ppm, θ {}°",
        b.source,
        sig(b.period_s, 4),
        sig(b.white_angle_noise_arcsec, 3),
        sig(b.arw_deg_per_sqrt_h, 3),
        sig(b.alpha_per_s, 3),
        sig(1.0 / b.alpha_per_s, 4),
        sig(b.dsfc2_ppm, 3),
        sig(b.theta_deg, 3)
    );
    if let Some(ci) = b.alpha_ci95_per_s {
        let _ = writeln!(
            out,
            "  widened by the basis's uncertainty: the largest bound over α {} … {} 1/s and ΔSFC2 at its interval's end nearest zero",
            sig(ci[0], 3),
            sig(ci[1], 3)
        );
    }
    let _ = writeln!(
        out,
        "Predicted standard deviation (maximum likelihood at the Cramér–Rao bound):"
    );
    let mut header = format!("{:>8}", "hours");
    for t in Term::ALL {
        let _ = write!(header, " {:>12}", format!("{} {}", t.label(), t.unit()));
    }
    let _ = writeln!(out, "{header}  α identifiable");
    let mut lower_limits = false;
    for (i, d) in p.durations_h.iter().enumerate() {
        let mut row = format!("{:>8}", sig(*d, 3));
        let mark = if p.bound_holds[i] { "" } else { "≥" };
        lower_limits |= !p.bound_holds[i];
        for t in Term::ALL {
            let _ = write!(
                row,
                " {:>12}",
                format!("{mark}{}", sig(p.predicted_sd[t.key()][i], 2))
            );
        }
        let _ = writeln!(row, "  {}", if p.identifiable[i] { "yes" } else { "no" });
        out.push_str(&row);
    }
    if lower_limits {
        let _ = writeln!(
            out,
            "≥: σ(α) is over {}% of α there, the estimates spread wider than the bound, which is a lower limit.",
            crate::plan::BOUND_HOLDS_ALPHA_RELATIVE_SD * 100.0
        );
    }
    match p.identifiable_from_h {
        Some(h) => {
            let _ = writeln!(out, "α is identifiable from {} h on.", sig(h, 3));
        }
        None => {
            let _ = writeln!(
                out,
                "α is not identifiable within {} h.",
                crate::plan::PLAN_RANGE_H.1
            );
        }
    }
    if let Some(r) = &p.recommended {
        let targets: Vec<String> = r
            .targets
            .iter()
            .map(|(k, v)| format!("{k} ≤ {}", sig(*v, 3)))
            .collect();
        match (r.duration_h, r.limited_by) {
            (Some(h), Some(limit)) => {
                let _ = writeln!(
                    out,
                    "Recommended: {} h ({}), limited by {limit}.",
                    sig(h, 3),
                    targets.join(", ")
                );
            }
            (_, limit) => {
                let _ = writeln!(
                    out,
                    "Recommended: no run of up to {} h meets {}{}.",
                    crate::plan::PLAN_RANGE_H.1,
                    targets.join(", "),
                    limit
                        .map(|l| format!(" (not met: {l})"))
                        .unwrap_or_default()
                );
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(sig(4.8123e-4, 4), "0.0004812");
        assert_eq!(sig(4.8123e-5, 4), "4.812e-5");
        assert_eq!(sig(2083.33, 4), "2083");
        assert_eq!(sig(-0.014612, 3), "-0.0146");
        assert_eq!(sig(0.0, 3), "0");
    }

    #[test]
    fn spread_uses_n_minus_one() {
        let s = Spread::of(&[1.0, 2.0, 3.0]).unwrap();
        assert_eq!(s.mean, 2.0);
        assert_eq!(s.std, Some(1.0));
        assert_eq!((s.min, s.max), (1.0, 3.0));
    }
}
