//! A run's fitted scale-factor model, saved as a small JSON file and applied
//! to another run: the real-time correction the paper proposes.
//!
//! The model is Eq. (10), `ΔSFC(t) = ΔSFC0 + ΔSFC1·t + ΔSFC2·e^(−αt)`, with t
//! from the start of the run (power-on). Applied to a new run, the
//! correction of revolution i is `ω_i − ΔSFC(t_i)·Ω_r`, with the new run's
//! own Ω_r; for the run the model came from this is exactly
//! `ω_i − dΘ/dt(t_i)` (Fig. 4b).
//!
//! A *thermal* model ([`SavedModel::thermal`], from
//! [`SavedModel::from_analysis_thermal`]) carries
//! `ΔSFC = c₀ + c_T(T − T_ref) + c_Ṫ dT/dt + ΔSFC1·t`
//! ([`crate::thermal`]) and corrects a new run with the new run's own
//! temperatures: a warm restart or a run at another ambient is corrected
//! for the heat it actually had, not for the warm-up of the model's run.
//! It carries the covariance of its coefficients, from which the
//! correction of a run gets its own 1σ (`correction_sd_deg_h`); a joint
//! thermal model of several runs ([`SavedModel::from_analyses_thermal`])
//! names each of them in `sources`.

use crate::allan::{allan_curve, allan_curve_of, noise_figures, AllanPoint, NoiseFigures};
use crate::analysis::RunAnalysis;
use crate::error::{Error, ErrorKind, Result};
use crate::format::sig;
use crate::ingest::Run;
use crate::provenance::ModelProvenance;
use crate::screening::ScreeningReport;
use crate::series::{cumulative_time_s, output_rate_of, total_time_s};
use crate::settings::{Estimator, Settings};
use crate::stats::{moving_average_std_dev, std_dev};
use crate::terms::DsfcModel;
use crate::thermal::ThermalTerms;
use crate::units::ARCSEC_PER_REV;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// Format tag of the model file.
pub const MODEL_FORMAT: &str = "rlg-sfc-model/1";

/// The conditions of the run the model was fitted on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConditions {
    pub rotation_rate_deg_s: f64,
    pub mean_period_s: f64,
    pub revolutions: usize,
    pub duration_s: f64,
    pub kn_pulse_per_arcsec: Option<f64>,
    pub mean_rate_deg_h: f64,
}

/// The saved model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedModel {
    pub format: String,
    /// Name of the run the model was fitted on.
    pub source_run: String,
    pub terms: DsfcModel,
    pub conditions: ModelConditions,
    /// The time origin of the model.
    pub time_origin: String,
    /// Units of every number in the file.
    pub units: std::collections::BTreeMap<String, String>,
    /// The estimate the terms come from (files saved before it was recorded
    /// are the paper's).
    #[serde(default)]
    pub estimator: Estimator,
    /// Software, version, date and the source file's SHA-256 (files saved
    /// before it was recorded have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<ModelProvenance>,
    /// The thermal terms: a thermal model corrects with them and the new
    /// run's temperatures instead of `terms` (absent from time models).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<SavedThermal>,
    /// The runs a joint thermal model was fitted on, each named with its
    /// file record ([`SavedModel::from_analyses_thermal`]); absent from a
    /// model of one run, whose run is `source_run` and `provenance.source`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sources: Vec<ModelSource>,
}

/// One run of a joint thermal model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSource {
    /// The run's name.
    pub run: String,
    /// The file it was read from (name, size, SHA-256), when from a file.
    #[serde(default)]
    pub file: Option<crate::provenance::InputFile>,
    pub revolutions: usize,
    pub duration_s: f64,
    /// Lowest and highest temperature of the run (°C).
    pub temperature_range_c: [f64; 2],
    /// The run's own c₀ (ppm), relative to its mean output.
    pub c0_ppm: f64,
}

/// A saved model's thermal terms and the temperatures they were fitted over.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedThermal {
    pub terms: ThermalTerms,
    /// Lowest and highest temperature of the model's run (°C): of the
    /// rows the fit used.
    pub temperature_range_c: [f64; 2],
    /// Covariance of (c₀, c_T, c_Ṫ, ΔSFC1) in ppm, ppm/°C, ppm·s/°C and
    /// ppm/h (row and column in that order), from which `correct` gives
    /// the 1σ of the correction it applies to a run's own temperatures
    /// (`correction_sd_deg_h`); files saved before it was recorded have
    /// none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance_ppm: Option<[[f64; 4]; 4]>,
}

impl SavedModel {
    /// The model of an analysed run: the terms of its chosen estimator.
    pub fn from_analysis(a: &RunAnalysis) -> SavedModel {
        let units = [
            ("dsfc0_ppm", "ppm"),
            ("dsfc1_ppm_per_h", "ppm/h"),
            ("dsfc2_ppm", "ppm"),
            ("alpha_per_s", "1/s"),
            ("rotation_rate_deg_s", "deg/s"),
            ("mean_period_s", "s"),
            ("duration_s", "s"),
            ("kn_pulse_per_arcsec", "pulse/arcsec"),
            ("mean_rate_deg_h", "deg/h"),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        SavedModel {
            format: MODEL_FORMAT.to_string(),
            source_run: a.name.clone(),
            terms: a.terms.model(),
            conditions: ModelConditions {
                rotation_rate_deg_s: a.rotation_rate_arcsec_s / 3600.0,
                mean_period_s: a.duration_s() / a.revolutions() as f64,
                revolutions: a.revolutions(),
                duration_s: a.duration_s(),
                kn_pulse_per_arcsec: a.kn_pulse_per_arcsec,
                mean_rate_deg_h: a.mean_rate_deg_h,
            },
            time_origin: "t = 0 at the start of revolution 1 (power-on of the run)".to_string(),
            units,
            estimator: a.estimator,
            provenance: None,
            thermal: None,
            sources: Vec::new(),
        }
    }

    /// The thermal model of an analysed run (its time terms kept beside);
    /// `None` when the run has no thermal model.
    pub fn from_analysis_thermal(a: &RunAnalysis) -> Option<SavedModel> {
        let m = a.thermal_model.as_ref()?;
        let t = a.temperature.as_ref()?.primary_c();
        let mut model = SavedModel::from_analysis(a);
        model.add_thermal_units();
        model.thermal = Some(SavedThermal {
            terms: m.terms(),
            temperature_range_c: range_of(t),
            covariance_ppm: Some(m.covariance_ppm),
        });
        Some(model)
    }

    fn add_thermal_units(&mut self) {
        for (k, v) in [
            ("c0_ppm", "ppm"),
            ("c_t_ppm_per_c", "ppm/°C"),
            ("c_tdot_ppm_s_per_c", "ppm·s/°C"),
            ("t_ref_c", "°C"),
            ("temperature_range_c", "°C"),
        ] {
            self.units.insert(k.to_string(), v.to_string());
        }
    }

    /// Why an analysed run has no thermal model to save, in words (the
    /// analysis's own reason): a temperature the analysis did not take (a
    /// jump), else no temperature column or a constant one.
    pub fn thermal_refusal(a: &RunAnalysis) -> String {
        match a
            .temperature
            .as_ref()
            .and_then(|t| crate::thermal::temperature_jump(t.primary_c()))
        {
            Some(jump) => format!(
                "the analysis did not take its temperature: {}",
                jump.describe()
            ),
            None => "the run has no temperature column (named temp, temperature, temp_c, T_gyro, … or chosen with --temperature-col), or its temperature is constant".to_string(),
        }
    }

    /// One thermal model of several analysed runs
    /// ([`crate::thermal::fit_joint_thermal_model`]: c_T, c_Ṫ and ΔSFC1
    /// shared, each run its own offset), with every run named in
    /// `sources` (`files[k]` the file record of `analyses[k]`). The time
    /// terms and conditions are the first run's; c₀ is the runs' c₀
    /// weighted by duration; the temperature range spans all runs. Every
    /// run must have a thermal model of its own (a temperature the
    /// analysis took); else the reason, naming the run. Returned beside the
    /// model: the joint fit's doubts, in words (c_T and c_Ṫ still not
    /// separated).
    pub fn from_analyses_thermal(
        analyses: &[&RunAnalysis],
        files: &[Option<crate::provenance::InputFile>],
    ) -> std::result::Result<(SavedModel, Vec<String>), String> {
        let first = analyses.first().ok_or("no run was analysed")?;
        let mut temperatures = Vec::with_capacity(analyses.len());
        for a in analyses {
            match (&a.thermal_model, &a.temperature) {
                (Some(_), Some(t)) => temperatures.push(t.primary_c()),
                _ => return Err(format!("{}: {}", a.name, Self::thermal_refusal(a))),
            }
        }
        let curves: Vec<crate::thermal::JointRun<'_>> = analyses
            .iter()
            .zip(&temperatures)
            .map(|(a, t)| crate::thermal::JointRun {
                time_s: &a.time_s,
                period_s: &a.period_s,
                theta: crate::series::AngleTimeCurve::new(
                    &a.rate_deg_h,
                    &a.period_s,
                    a.mean_rate_deg_h,
                ),
                temperature_c: t,
                rotation_rate_arcsec_s: a.rotation_rate_arcsec_s,
            })
            .collect();
        let joint = crate::thermal::fit_joint_thermal_model(&curves).ok_or_else(|| {
            "the joint thermal fit of these runs is singular (their temperatures cannot be told from their times) or not finite".to_string()
        })?;
        let ranges: Vec<[f64; 2]> = temperatures.iter().map(|t| range_of(t)).collect();
        let range = ranges
            .iter()
            .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], r| {
                [lo.min(r[0]), hi.max(r[1])]
            });
        let mut model = SavedModel::from_analysis(first);
        model.add_thermal_units();
        model.source_run = analyses
            .iter()
            .map(|a| a.name.as_str())
            .collect::<Vec<_>>()
            .join(" + ");
        model.thermal = Some(SavedThermal {
            terms: joint.terms,
            temperature_range_c: range,
            covariance_ppm: Some(joint.covariance_ppm),
        });
        model.sources = analyses
            .iter()
            .enumerate()
            .map(|(k, a)| ModelSource {
                run: a.name.clone(),
                file: files.get(k).cloned().flatten(),
                revolutions: a.revolutions(),
                duration_s: a.duration_s(),
                temperature_range_c: ranges[k],
                c0_ppm: joint.c0_per_run_ppm[k],
            })
            .collect();
        Ok((model, joint.notes))
    }

    /// The model with its provenance.
    pub fn with_provenance(mut self, provenance: ModelProvenance) -> SavedModel {
        self.provenance = Some(provenance);
        self
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Reads a model file from its bytes (UTF-8, an optional BOM); `name`
    /// is used in messages.
    pub fn from_json_bytes(name: &str, bytes: &[u8]) -> Result<SavedModel> {
        let text = std::str::from_utf8(bytes).map_err(|e| {
            Error::file(ErrorKind::Model,
                name,
                format!("not an rlg-sfc model file (not UTF-8 text: {e}); expected the JSON that \"Save model\" or `rlg-sfc analyze --save-model` writes"),
            )
        })?;
        Self::from_json(name, text)
    }

    /// Reads a model file; `name` is used in messages. Strict: a leading
    /// BOM is skipped (as the page's text decoding does), but every field
    /// must be there with its JSON type (objects as objects, not arrays),
    /// no other field is accepted, and every number must be one a fitted
    /// model can have (see [`SavedModel::validate`]).
    pub fn from_json(name: &str, text: &str) -> Result<SavedModel> {
        let text = text.strip_prefix('\u{FEFF}').unwrap_or(text);
        let not_a_model = |e: serde_json::Error| {
            Error::at_line(ErrorKind::Model,
                name,
                e.line() as u64,
                format!("not an rlg-sfc model file ({e}); expected the JSON that \"Save model\" or `rlg-sfc analyze --save-model` writes"),
            )
        };
        let model: SavedModel = serde_json::from_str(text).map_err(not_a_model)?;
        // serde also reads a struct from an array of its fields in order
        // ("terms": [1, 2, 3, 4]); a model file has objects only.
        let value: serde_json::Value = serde_json::from_str(text).map_err(not_a_model)?;
        for (what, v) in [
            ("the model", Some(&value)),
            ("\"terms\"", value.get("terms")),
            ("\"conditions\"", value.get("conditions")),
            (
                "\"thermal\"",
                value
                    .get("thermal")
                    .filter(|v| !v.is_null())
                    .map_or(Some(&value), Some),
            ),
            (
                "\"thermal.terms\"",
                value
                    .get("thermal")
                    .filter(|v| !v.is_null())
                    .map_or(Some(&value), |v| v.get("terms")),
            ),
        ]
        .into_iter()
        .chain(
            value
                .get("sources")
                .and_then(serde_json::Value::as_array)
                .into_iter()
                .flatten()
                .map(|v| ("an entry of \"sources\"", Some(v))),
        ) {
            if !v.is_some_and(serde_json::Value::is_object) {
                return Err(Error::file(ErrorKind::Model,
                    name,
                    format!("not an rlg-sfc model file: {what} is not a JSON object with named fields; expected the JSON that \"Save model\" or `rlg-sfc analyze --save-model` writes"),
                ));
            }
        }
        if model.format != MODEL_FORMAT {
            return Err(Error::file(
                ErrorKind::Model,
                name,
                format!(
                    "model format {:?} is not {MODEL_FORMAT:?}",
                    crate::error::shorten_text(&model.format)
                ),
            ));
        }
        model.validate(name)?;
        Ok(model)
    }

    /// Refuses a number no fitted model has: non-finite terms, |ΔSFC0|,
    /// |ΔSFC2| above 10⁶ ppm or |ΔSFC1| above 10⁶ ppm/h (a scale factor off
    /// by 100%), α outside (0, 1000] 1/s, a rotation rate or period outside
    /// what rlg-sfc reads as a run, a duration, K_n or mean rate that is not
    /// a positive (for the rate: finite) number.
    pub fn validate(&self, name: &str) -> Result<()> {
        use crate::ingest::{MAX_PERIOD_S, MIN_PERIOD_S};
        let t = &self.terms;
        let c = &self.conditions;
        let within = |v: f64, lo: f64, hi: f64| v.is_finite() && v >= lo && v <= hi;
        let checks: [(&str, f64, bool, String); 10] = [
            (
                "terms.dsfc0_ppm",
                t.dsfc0_ppm,
                within(t.dsfc0_ppm.abs(), 0.0, 1e6),
                "a ΔSFC0 within ±10⁶ ppm".into(),
            ),
            (
                "terms.dsfc1_ppm_per_h",
                t.dsfc1_ppm_per_h,
                within(t.dsfc1_ppm_per_h.abs(), 0.0, 1e6),
                "a ΔSFC1 within ±10⁶ ppm/h".into(),
            ),
            (
                "terms.dsfc2_ppm",
                t.dsfc2_ppm,
                within(t.dsfc2_ppm.abs(), 0.0, 1e6),
                "a ΔSFC2 within ±10⁶ ppm".into(),
            ),
            (
                "terms.alpha_per_s",
                t.alpha_per_s,
                t.alpha_per_s > 0.0 && within(t.alpha_per_s, 0.0, 1e3),
                "α > 0 and at most 1000 1/s".into(),
            ),
            (
                "conditions.rotation_rate_deg_s",
                c.rotation_rate_deg_s,
                within(
                    c.rotation_rate_deg_s,
                    360.0 / MAX_PERIOD_S,
                    360.0 / MIN_PERIOD_S,
                ),
                format!(
                    "a turntable rate between {} and {} deg/s",
                    360.0 / MAX_PERIOD_S,
                    360.0 / MIN_PERIOD_S
                ),
            ),
            (
                "conditions.mean_period_s",
                c.mean_period_s,
                within(c.mean_period_s, MIN_PERIOD_S, MAX_PERIOD_S),
                format!("a revolution period between {MIN_PERIOD_S} and {MAX_PERIOD_S} s"),
            ),
            (
                "conditions.revolutions",
                c.revolutions as f64,
                c.revolutions > 0,
                "at least one revolution".into(),
            ),
            (
                "conditions.duration_s",
                c.duration_s,
                c.duration_s > 0.0 && c.duration_s.is_finite(),
                "a positive duration in seconds".into(),
            ),
            (
                "conditions.kn_pulse_per_arcsec",
                c.kn_pulse_per_arcsec.unwrap_or(1.0),
                c.kn_pulse_per_arcsec
                    .is_none_or(|k| k > 0.0 && k.is_finite()),
                "a positive K_n in pulse/arcsec, or null".into(),
            ),
            (
                "conditions.mean_rate_deg_h",
                c.mean_rate_deg_h,
                c.mean_rate_deg_h.is_finite(),
                "a finite mean rate in deg/h".into(),
            ),
        ];
        let thermal_checks: Vec<(&str, f64, bool, String)> = match &self.thermal {
            None => Vec::new(),
            Some(th) => {
                let (lo, hi) = crate::ingest::TEMPERATURE_RANGE_C;
                let r = th.temperature_range_c;
                let x = &th.terms;
                vec![
                    ("thermal.terms.c0_ppm", x.c0_ppm, within(x.c0_ppm.abs(), 0.0, 1e6), "a c₀ within ±10⁶ ppm".into()),
                    ("thermal.terms.c_t_ppm_per_c", x.c_t_ppm_per_c, within(x.c_t_ppm_per_c.abs(), 0.0, 1e4), "a c_T within ±10⁴ ppm/°C".into()),
                    ("thermal.terms.c_tdot_ppm_s_per_c", x.c_tdot_ppm_s_per_c, within(x.c_tdot_ppm_s_per_c.abs(), 0.0, 1e8), "a c_Ṫ within ±10⁸ ppm·s/°C".into()),
                    ("thermal.terms.dsfc1_ppm_per_h", x.dsfc1_ppm_per_h, within(x.dsfc1_ppm_per_h.abs(), 0.0, 1e6), "a ΔSFC1 within ±10⁶ ppm/h".into()),
                    ("thermal.terms.t_ref_c", x.t_ref_c, within(x.t_ref_c, lo, hi), format!("a reference temperature between {lo} and {hi} °C")),
                    ("thermal.temperature_range_c[0]", r[0], within(r[0], lo, hi) && r[0] <= r[1], format!("the lowest temperature of the model's run, between {lo} and {hi} °C and not above the highest")),
                    ("thermal.temperature_range_c[1]", r[1], within(r[1], lo, hi), format!("the highest temperature of the model's run, between {lo} and {hi} °C")),
                ]
            }
        };
        for (field, value, ok, expected) in checks.into_iter().chain(thermal_checks) {
            if !ok {
                return Err(Error::file(
                    ErrorKind::Model,
                    name,
                    format!(
                        "the model's {field} = {} cannot be used; expected {expected}",
                        sig(value, 6)
                    ),
                ));
            }
        }
        if let Some(cov) = self.thermal.as_ref().and_then(|t| t.covariance_ppm) {
            for (a, row) in cov.iter().enumerate() {
                for (b, &v) in row.iter().enumerate() {
                    if !v.is_finite() || (a == b && v < 0.0) {
                        return Err(Error::file(
                            ErrorKind::Model,
                            name,
                            format!(
                                "the model's thermal.covariance_ppm[{a}][{b}] = {} cannot be used; expected a covariance (finite numbers, variances not negative)",
                                sig(v, 6)
                            ),
                        ));
                    }
                }
            }
        }
        let (lo, hi) = crate::ingest::TEMPERATURE_RANGE_C;
        for (k, source) in self.sources.iter().enumerate() {
            let r = source.temperature_range_c;
            let checks = [
                ("revolutions", source.revolutions as f64, source.revolutions > 0, "at least one revolution"),
                ("duration_s", source.duration_s, source.duration_s > 0.0 && source.duration_s.is_finite(), "a positive duration in seconds"),
                ("temperature_range_c[0]", r[0], r[0] >= lo && r[0] <= r[1], "the run's lowest temperature, between -100 and 200 °C and not above its highest"),
                ("temperature_range_c[1]", r[1], r[1] >= lo && r[1] <= hi, "the run's highest temperature, between -100 and 200 °C"),
                ("c0_ppm", source.c0_ppm, source.c0_ppm.is_finite() && source.c0_ppm.abs() <= 1e6, "a c₀ within ±10⁶ ppm"),
            ];
            for (field, value, ok, expected) in checks {
                if !ok {
                    return Err(Error::file(
                        ErrorKind::Model,
                        name,
                        format!(
                            "the model's sources[{k}].{field} = {} cannot be used; expected {expected}",
                            sig(value, 6)
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// ΔSFC(t) (ppm), Eq. (10).
    pub fn dsfc_ppm(&self, t_s: f64) -> f64 {
        self.terms.total_ppm(t_s)
    }
}

/// Lowest and highest of `values`.
fn range_of(values: &[f64]) -> [f64; 2] {
    values
        .iter()
        .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], &v| {
            [lo.min(v), hi.max(v)]
        })
}

/// A run corrected with a saved model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Correction {
    pub name: String,
    pub model_source: String,
    pub revolutions: usize,
    pub duration_s: f64,
    pub rotation_rate_deg_s: f64,
    /// Per-revolution noise (1σ) of the output, before and after (deg/h).
    pub rate_noise_before_deg_h: f64,
    pub rate_noise_after_deg_h: f64,
    /// 1σ of the moving mean (1/200 of the run): the drift the correction removes (deg/h).
    pub trend_before_deg_h: f64,
    pub trend_after_deg_h: f64,
    /// RMS over the run of the 1σ of the removed rate's variation (deg/h),
    /// from the thermal model's covariance and this run's temperatures
    /// ([`crate::thermal::ThermalTerms::correction_spread_ppm`]); only for a
    /// thermal model that carries its covariance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub correction_sd_deg_h: Option<f64>,
    pub allan_before: Vec<AllanPoint>,
    pub allan_after: Vec<AllanPoint>,
    pub noise_before: Option<NoiseFigures>,
    pub noise_after: Option<NoiseFigures>,
    /// Where the new run's conditions differ from the model's.
    pub warnings: Vec<String>,
    /// What the defect screening found and did (set by `pipeline::correct_run`).
    pub screening: Option<ScreeningReport>,
    #[serde(skip)]
    pub time_s: Vec<f64>,
    #[serde(skip)]
    pub rate_deg_h: Vec<f64>,
    #[serde(skip)]
    pub corrected_rate_deg_h: Vec<f64>,
}

/// Applies `model` to `run` as it is, without screening it: use
/// [`crate::pipeline::correct_run`], which screens first.
pub fn apply_model(model: &SavedModel, run: &Run, settings: &Settings) -> Result<Correction> {
    apply_model_to(model, Cow::Borrowed(run), settings)
}

/// [`apply_model`] of a run not needed afterwards (the command line's
/// path): its counts are freed once the rates are made and the rest of it
/// once the corrected rates are, instead of a long run staying in memory
/// beside its correction. The same numbers.
pub fn apply_model_owned(model: &SavedModel, run: Run, settings: &Settings) -> Result<Correction> {
    apply_model_to(model, Cow::Owned(run), settings)
}

fn apply_model_to(
    model: &SavedModel,
    mut run: Cow<'_, Run>,
    settings: &Settings,
) -> Result<Correction> {
    let (rate, kn, _) = output_rate_of(&run, settings)?;
    if let Cow::Owned(r) = &mut run {
        // Not needed once the rates are made.
        r.count = None;
        r.file_time_s = None;
    }
    if run.len() < 3 {
        return Err(Error::file(
            ErrorKind::TooFew,
            &run.name,
            "too few revolutions to correct",
        ));
    }
    // At most three columns of the run's length at a time (rates, periods
    // or the corrected rates, times or the Allan curve's sums): the Allan
    // curve of the rates before the times are made, the periods dropped
    // once a time model has the times.
    let duration_s = total_time_s(&run.period_s);
    let rotation_rate_arcsec_s = ARCSEC_PER_REV * run.len() as f64 / duration_s;
    let mean_period_s = duration_s / run.len() as f64;
    if !(crate::ingest::MIN_PERIOD_S..=crate::ingest::MAX_PERIOD_S).contains(&mean_period_s) {
        return Err(Error::file(ErrorKind::Value,
            &run.name,
            format!(
                "the mean revolution period is {} s, outside {} … {} s: a row with an absurd period or a long gap (`rlg-sfc analyze` reports which)",
                sig(mean_period_s, 4),
                crate::ingest::MIN_PERIOD_S,
                crate::ingest::MAX_PERIOD_S
            ),
        ));
    }
    let revolutions = run.len();
    let name = run.name.clone();
    let tau0 = duration_s / revolutions as f64;
    let allan_before = allan_curve(&rate, tau0);
    let time_s = cumulative_time_s(&run.period_s);
    let mut warnings = Vec::new();
    let mut correction_sd_deg_h = None;
    let (corrected, allan_after): (Vec<f64>, _) = match &model.thermal {
        None => {
            // An owned run is freed here: the rest needs only the rates and
            // times; the Allan curve of the corrected rates is made as they
            // are summed, then they are stored.
            drop(run);
            let corrected_at =
                |i: usize| rate[i] - model.dsfc_ppm(time_s[i]) * 1e-6 * rotation_rate_arcsec_s;
            let allan_after = allan_curve_of(revolutions, corrected_at, tau0);
            ((0..revolutions).map(corrected_at).collect(), allan_after)
        }
        Some(th) => {
            let Some(temperature) = run
                .temperature
                .as_ref()
                .filter(|t| t.primary_c().len() == run.len())
            else {
                return Err(Error::file(
                    ErrorKind::Model,
                    &run.name,
                    format!(
                        "{} holds a thermal model, which corrects with the run's own temperatures, but this file has no temperature column; expected a column named temp, temperature, temp_c or T_gyro (or choose it with --temperature-col; on the page: name it in the header), or correct with a time model",
                        model.source_run
                    ),
                ));
            };
            let t = temperature.primary_c();
            // The temperature screened as the analysis screens it: a jump
            // it does not take as a temperature is not corrected with.
            if let Some(jump) = crate::thermal::temperature_jump(t) {
                let column = temperature
                    .columns
                    .first()
                    .map_or("temperature", |c| c.as_str());
                let expected = format!(
                    "a temperature the thermal model can correct with, but {}; the analysis does not take such a record as a temperature (`rlg-sfc analyze` says so): correct the column, or correct with a time model",
                    jump.describe()
                );
                return Err(match run.line.get(jump.revolution) {
                    Some(line) => Error::at_value(
                        ErrorKind::Value,
                        &run.name,
                        line,
                        column,
                        &crate::format::given(jump.to_c),
                        expected,
                    ),
                    None => Error::file(ErrorKind::Value, &run.name, expected),
                });
            }
            let (lo, hi) = t
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            let [model_lo, model_hi] = th.temperature_range_c;
            if lo < model_lo - 1.0 || hi > model_hi + 1.0 {
                warnings.push(format!(
                    "this run's temperatures ({} … {} °C) reach beyond the model's ({} … {} °C): the thermal terms are extrapolated",
                    sig(lo, 4),
                    sig(hi, 4),
                    sig(model_lo, 4),
                    sig(model_hi, 4)
                ));
            }
            if let Some(cov) = &th.covariance_ppm {
                let spread = th.terms.correction_spread_ppm(cov, &run.period_s, t);
                let to_deg_h = 1e-6 * rotation_rate_arcsec_s;
                let (sd, variation) = (spread.sd_ppm * to_deg_h, spread.variation_ppm * to_deg_h);
                correction_sd_deg_h = Some(sd);
                if sd > crate::thermal::CORRECTION_SD_WARN_FRACTION * variation {
                    warnings.push(format!(
                        "the thermal correction of this run is uncertain: its 1σ from the model's covariance is {} deg/h (RMS over the run), not small beside the {} deg/h of drift it removes (RMS of the removed rate's variation); the model's coefficients are not determined for this run's temperature history (a model of one cold start cannot separate c_T from c_Ṫ): fit one model to runs of different temperature histories (`rlg-sfc analyze --save-model m.json --model-kind thermal a.csv b.csv`)",
                        sig(sd, 3),
                        sig(variation, 3)
                    ));
                }
            }
            let corrected: Vec<f64> = rate
                .iter()
                .zip(th.terms.dsfc_ppm_per_revolution(&run.period_s, t))
                .map(|(&w, d)| w - d * 1e-6 * rotation_rate_arcsec_s)
                .collect();
            drop(run);
            let allan_after = allan_curve(&corrected, tau0);
            (corrected, allan_after)
        }
    };
    let c = &model.conditions;
    let rotation_rate_deg_s = rotation_rate_arcsec_s / 3600.0;
    let rate_change = rotation_rate_deg_s / c.rotation_rate_deg_s - 1.0;
    if rate_change.abs() > 0.005 {
        warnings.push(format!(
            "rotation rate differs from the model's: {} deg/s here, {} deg/s in {} ({:+.2}%)",
            sig(rotation_rate_deg_s, 5),
            sig(c.rotation_rate_deg_s, 5),
            model.source_run,
            100.0 * rate_change
        ));
    }
    if model.thermal.is_none() && duration_s > 1.2 * c.duration_s {
        warnings.push(format!(
            "this run ({} s) is longer than the model's ({} s): the linear term is extrapolated beyond what was fitted",
            sig(duration_s, 4),
            sig(c.duration_s, 4)
        ));
    } else if duration_s < 0.5 * c.duration_s {
        warnings.push(format!(
            "this run ({} s) is much shorter than the model's ({} s)",
            sig(duration_s, 4),
            sig(c.duration_s, 4)
        ));
    }
    if let (Some(a), Some(b)) = (kn, c.kn_pulse_per_arcsec) {
        if (a / b - 1.0).abs() > 1e-9 {
            warnings.push(format!(
                "K_n differs from the model's ({} here, {} in the model's run); ΔSFC0 is relative to each K_n",
                crate::format::given(a),
                crate::format::given(b)
            ));
        }
    }
    let window = (revolutions / 200).max(5);
    // The moving means, made as their spread is summed (twice each).
    let trend_before_deg_h = moving_average_std_dev(&rate, window);
    let trend_after_deg_h = moving_average_std_dev(&corrected, window);
    Ok(Correction {
        name,
        model_source: model.source_run.clone(),
        revolutions,
        duration_s,
        rotation_rate_deg_s,
        rate_noise_before_deg_h: std_dev(&rate),
        rate_noise_after_deg_h: std_dev(&corrected),
        trend_before_deg_h,
        trend_after_deg_h,
        correction_sd_deg_h,
        noise_before: noise_figures(&allan_before),
        noise_after: noise_figures(&allan_after),
        allan_before,
        allan_after,
        warnings,
        screening: None,
        time_s,
        rate_deg_h: rate,
        corrected_rate_deg_h: corrected,
    })
}
