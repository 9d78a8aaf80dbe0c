//! The paper's pipeline for one run: output rate (Eq. 4) → minus the mean →
//! angle-time curve (Eq. 6) → fit (Eq. 7) → scale-factor change terms
//! (Eq. 10) → installation-angle drift → corrected output (Fig. 4b).
//!
//! Definitions and units follow the project's design notes, §1:
//!
//! | quantity | definition | unit |
//! |---|---|---|
//! | ω_i | (N_i − K_n·1296000)/(K_n·T_i) | deg/h |
//! | t_i | T_1 + … + T_i | s |
//! | Ω_m | Σ ω_i T_i / Σ T_i | deg/h |
//! | Θ_i | Σ_{j≤i} (ω_j − Ω_m) T_j | arcsec |
//! | Ω_r | 1296000·n / Σ T_i | arcsec/s |
//! | ΔSFC0 | b1/Ω_r | ppm |
//! | ΔSFC1 | 2 b2/Ω_r | ppm/h |
//! | ΔSFC2 | −α b3/Ω_r | ppm |
//! | dθ/dt | ΔSFC1/(−sin θ) | arcsec/h |
//!
//! deg/h and arcsec/s are numerically identical, so ω and Θ/t mix freely.

use crate::allan::{allan_curve, noise_figures, AllanPoint, NoiseFigures};
use crate::error::{Error, Result};
use crate::fit::{self, ExpPolyFit, FitError, Terms, TimeConstantRange};
use crate::ingest::{median_of_mapped, Run, RunForm};
use crate::passes::for_each_block;
use crate::report::ScreeningReport;
use crate::uncertainty::{
    estimate_noise_of, parameter_covariance, uncertainties, verdicts, NoiseModel,
    ParameterCovariance, TermVerdicts, Uncertainties,
};
use serde::Serialize;

/// Arcseconds in one revolution (360·3600).
pub const ARCSEC_PER_REV: f64 = 1_296_000.0;
/// Arcseconds per radian.
pub const ARCSEC_PER_RAD: f64 = 206_264.806_247_096_36;

/// Parameters the user sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Settings {
    /// Nominal scale factor K_n (pulse/arcsec); overrides the file's.
    pub kn_pulse_per_arcsec: Option<f64>,
    /// Installation angle θ (deg) for dθ/dt; the paper uses 1°.
    pub theta_deg: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            kn_pulse_per_arcsec: None,
            theta_deg: 1.0,
        }
    }
}

/// Where the K_n used came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KnSource {
    /// Given by the user (command line or page field).
    User,
    /// A `# kn = …` comment line in the file.
    File,
    /// Not needed: the run gives rates in deg/h.
    NotNeeded,
}

/// Terms of the scale-factor change (Eq. 10) from one fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SfcTerms {
    /// ΔSFC0 = b1/Ω_r (ppm), relative to the run's mean.
    pub dsfc0_ppm: f64,
    /// ΔSFC1 = 2 b2/Ω_r (ppm/h).
    pub dsfc1_ppm_per_h: f64,
    /// ΔSFC2 = −α b3/Ω_r (ppm).
    pub dsfc2_ppm: f64,
    /// α (1/s).
    pub alpha_per_s: f64,
    /// 1/α (s).
    pub thermal_delay_s: f64,
    /// dθ/dt = ΔSFC1/(−sin θ) (arcsec/h).
    pub dtheta_arcsec_per_h: f64,
}

impl SfcTerms {
    /// Eq. (10) from a fit, with Ω_r in arcsec/s and θ in degrees.
    pub fn from_fit(fit: &ExpPolyFit, rotation_rate_arcsec_s: f64, theta_deg: f64) -> Self {
        Self::from_coefficients(
            fit.b1_arcsec_per_s,
            fit.b2_arcsec_per_s2,
            fit.b3_arcsec,
            fit.alpha_per_s,
            rotation_rate_arcsec_s,
            theta_deg,
        )
    }

    /// Eq. (10) from b1 (arcsec/s), b2 (arcsec/s²), b3 (arcsec), α (1/s).
    pub fn from_coefficients(
        b1_arcsec_per_s: f64,
        b2_arcsec_per_s2: f64,
        b3_arcsec: f64,
        alpha_per_s: f64,
        rotation_rate_arcsec_s: f64,
        theta_deg: f64,
    ) -> Self {
        let dsfc1_per_h = 2.0 * b2_arcsec_per_s2 / rotation_rate_arcsec_s * 3600.0;
        SfcTerms {
            dsfc0_ppm: b1_arcsec_per_s / rotation_rate_arcsec_s * 1e6,
            dsfc1_ppm_per_h: dsfc1_per_h * 1e6,
            dsfc2_ppm: -alpha_per_s * b3_arcsec / rotation_rate_arcsec_s * 1e6,
            alpha_per_s,
            thermal_delay_s: 1.0 / alpha_per_s,
            dtheta_arcsec_per_h: dsfc1_per_h / -theta_deg.to_radians().sin() * ARCSEC_PER_RAD,
        }
    }

    /// ΔSFC(t) in ppm (Eq. 10), split into (constant, linear, exponential).
    pub fn at(&self, t_s: f64) -> (f64, f64, f64) {
        (
            self.dsfc0_ppm,
            self.dsfc1_ppm_per_h * t_s / 3600.0,
            self.dsfc2_ppm * (-self.alpha_per_s * t_s).exp(),
        )
    }
}

/// Everything computed for one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunAnalysis {
    pub name: String,
    pub form: RunForm,
    pub kn_pulse_per_arcsec: Option<f64>,
    pub kn_source: KnSource,
    pub theta_deg: f64,
    /// t_i = T_1 + … + T_i (s).
    pub time_s: Vec<f64>,
    pub period_s: Vec<f64>,
    /// ω_i (deg/h), Eq. (4).
    pub rate_deg_h: Vec<f64>,
    /// Θ_i (arcsec), Eq. (6).
    pub theta_arcsec: Vec<f64>,
    /// Ω_m (deg/h).
    pub mean_rate_deg_h: f64,
    /// Ω_r (arcsec/s).
    pub rotation_rate_arcsec_s: f64,
    pub fit4: ExpPolyFit,
    pub fit3: ExpPolyFit,
    /// Eq. (10) from the 4-term fit: the reported terms.
    pub terms: SfcTerms,
    /// ω_i − dΘ/dt(t_i) (deg/h), Fig. 4(b).
    pub corrected_rate_deg_h: Vec<f64>,
    pub notes: Vec<String>,
    /// Search range used for 1/α.
    pub time_constant_range: TimeConstantRange,
    /// Noise of Θ estimated from the 4-term residuals.
    pub noise: NoiseModel,
    /// Covariance of the 4-term parameters; `None` for a degenerate fit.
    pub covariance: Option<ParameterCovariance>,
    /// Uncertainties under the noise model, and the naive ones beside them.
    pub uncertainty: Option<Uncertainties>,
    pub naive_uncertainty: Option<Uncertainties>,
    pub verdicts: Option<TermVerdicts>,
    /// Overlapping Allan deviation of the output rate before and after the
    /// correction (deg/h), octave-spaced τ from one revolution to a third of
    /// the run.
    pub allan_before: Vec<AllanPoint>,
    pub allan_after: Vec<AllanPoint>,
    /// Noise figures read from those curves (IEEE Std 647/952 conventions).
    pub allan_noise_before: Option<NoiseFigures>,
    pub allan_noise_after: Option<NoiseFigures>,
    /// What the defect screening found and did (set by `pipeline::analyze_run`).
    pub screening: Option<ScreeningReport>,
}

impl RunAnalysis {
    pub fn revolutions(&self) -> usize {
        self.time_s.len()
    }

    pub fn duration_s(&self) -> f64 {
        self.time_s.last().copied().unwrap_or(0.0)
    }

    /// Standard deviation of a series (deg/h), the "noise" of Fig. 2 / 4b.
    pub fn std_dev(values: &[f64]) -> f64 {
        let n = values.len() as f64;
        let (mut sum, mut squares) = (0.0, 0.0);
        for_each_block(0..values.len(), |b| {
            sum = values[b].iter().fold(sum, |acc, v| acc + v)
        });
        let mean = sum / n;
        for_each_block(0..values.len(), |b| {
            squares = values[b]
                .iter()
                .fold(squares, |acc, v| acc + (v - mean).powi(2))
        });
        (squares / (n - 1.0).max(1.0)).sqrt()
    }
}

/// Output rate ω_i of Eq. (4) (deg/h) from counts and periods.
pub fn output_rate_deg_h(count: &[f64], period_s: &[f64], kn_pulse_per_arcsec: f64) -> Vec<f64> {
    let nominal = kn_pulse_per_arcsec * ARCSEC_PER_REV;
    let rows = count.len().min(period_s.len());
    let mut rate = Vec::with_capacity(rows);
    for_each_block(0..rows, |b| {
        rate.extend(
            count[b.clone()]
                .iter()
                .zip(&period_s[b])
                .map(|(&n, &t)| (n - nominal) / (kn_pulse_per_arcsec * t)),
        )
    });
    rate
}

/// Ω_m = Σ ω_i T_i / Σ T_i (deg/h): time-weighted, so Θ ends at 0.
pub fn mean_rate_deg_h(rate_deg_h: &[f64], period_s: &[f64]) -> f64 {
    let (mut weighted, mut total) = (0.0, 0.0);
    for_each_block(0..rate_deg_h.len().min(period_s.len()), |b| {
        (weighted, total) = rate_deg_h[b.clone()]
            .iter()
            .zip(&period_s[b])
            .fold((weighted, total), |(w, s), (&r, &t)| (w + r * t, s + t));
    });
    weighted / total
}

/// Θ_i = Σ_{j≤i} (ω_j − Ω_m)·T_j (arcsec), Eq. (6).
pub fn angle_time_curve_arcsec(
    rate_deg_h: &[f64],
    period_s: &[f64],
    mean_rate_deg_h: f64,
) -> Vec<f64> {
    let rows = rate_deg_h.len().min(period_s.len());
    let mut curve = Vec::with_capacity(rows);
    let mut theta = 0.0;
    for_each_block(0..rows, |b| {
        curve.extend(
            rate_deg_h[b.clone()]
                .iter()
                .zip(&period_s[b])
                .map(|(&r, &t)| {
                    theta += (r - mean_rate_deg_h) * t;
                    theta
                }),
        )
    });
    curve
}

/// t_i = T_1 + … + T_i (s).
pub fn cumulative_time_s(period_s: &[f64]) -> Vec<f64> {
    let mut time = Vec::with_capacity(period_s.len());
    let mut t = 0.0;
    for_each_block(0..period_s.len(), |b| {
        time.extend(period_s[b].iter().map(|&p| {
            t += p;
            t
        }))
    });
    time
}

/// The output rate ω_i (deg/h) of a run (Eq. 4, or as given for the rate
/// form), with the K_n used and where it came from.
pub fn output_rate_of(run: &Run, settings: &Settings) -> Result<(Vec<f64>, Option<f64>, KnSource)> {
    let name = run.name.as_str();
    match (run.form, &run.count, &run.rate_deg_h) {
        (RunForm::TimeRate, _, Some(rate)) => {
            check_plausible_rates(run, rate, None)?;
            Ok((rate.clone(), None, KnSource::NotNeeded))
        }
        (_, Some(count), _) => {
            let (kn, source) = match (settings.kn_pulse_per_arcsec, run.kn_from_file) {
                (Some(kn), _) => (kn, KnSource::User),
                (None, Some(kn)) => (kn, KnSource::File),
                (None, None) => {
                    return Err(Error::file(
                        name,
                        "no nominal scale factor K_n for this count run; give it with --kn PULSE_PER_ARCSEC (on the page: the K_n field), or add a comment line \"# kn = 2.1442501069\" to the file",
                    ))
                }
            };
            if !(kn.is_finite() && kn > 0.0) {
                return Err(Error::file(
                    name,
                    format!(
                        "K_n = {} cannot be used; expected a positive scale factor in pulse/arcsec",
                        crate::report::sig(kn, 6)
                    ),
                ));
            }
            let rate = output_rate_deg_h(count, &run.period_s, kn);
            check_plausible_rates(run, &rate, Some(kn))?;
            Ok((rate, Some(kn), source))
        }
        _ => Err(Error::file(name, "the run has neither counts nor rates")),
    }
}

/// Largest typical |ω|·T / 1 296 000 accepted (the median over the run):
/// for counts, |N/(K_n·1 296 000) − 1|. A gyro's output beyond the
/// turntable's rotation is a few deg/h against some 876 000 deg/h (about
/// 1e-5); half the turntable's rate is a K_n in another unit, counts or
/// rates in the wrong column, or garbage (counts of 1e300), whose results
/// would overflow.
pub const MAX_RELATIVE_RATE: f64 = 0.5;

/// Refuses rates that cannot come from a gyro on a turntable: a
/// non-finite rate (at its line), or rates whose typical size is more
/// than [`MAX_RELATIVE_RATE`] of the turntable's (see there). `kn` is the
/// K_n of a count run (`None` for rates read from the file).
fn check_plausible_rates(run: &Run, rate_deg_h: &[f64], kn: Option<f64>) -> Result<()> {
    use crate::report::sig;
    let name = run.name.as_str();
    if let Some(k) = rate_deg_h.iter().position(|w| !w.is_finite()) {
        return Err(Error::at_line(
            name,
            run.line.line(k),
            "this row's output rate is not a finite number (check its count and period)",
        ));
    }
    if rate_deg_h.is_empty() || run.period_s.len() != rate_deg_h.len() {
        return Ok(());
    }
    // Medians of |ω| and T: the check is for factors, not percent.
    let typical_rate = median_of_mapped(rate_deg_h, f64::abs);
    let typical_period = median_of_mapped(&run.period_s, |v| v);
    let relative = typical_rate * typical_period / ARCSEC_PER_REV;
    if relative.is_finite() && relative <= MAX_RELATIVE_RATE {
        return Ok(());
    }
    let turntable_deg_h = ARCSEC_PER_REV / typical_period;
    let expected = match kn {
        Some(kn) => {
            let counts = run.count.as_deref().unwrap_or_default();
            format!(
                "the counts (median {} pulses) are {} times the nominal K_n·1296000 = {} pulses per revolution (K_n = {} pulse/arcsec); expected counts within a few ppm of it: check K_n (--kn, the file's \"# kn\" line, or the page's K_n field; in pulse/arcsec) and that the count column holds pulses per revolution",
                sig(median_of_mapped(counts, |v| v), 6),
                sig(median_of_mapped(counts, |v| v) / (kn * ARCSEC_PER_REV), 6),
                sig(kn * ARCSEC_PER_REV, 6),
                crate::report::given_number(kn),
            )
        }
        None => format!(
            "the output rates (median |ω| = {} deg/h) are {} of the turntable's own rate ({} deg/h); expected the gyro's output beyond the turntable's rotation (Eq. 4), a few deg/h: check the rate column and its unit (deg/h)",
            sig(typical_rate, 6),
            if relative.is_finite() { format!("{}×", sig(relative, 3)) } else { "far more than".to_string() },
            sig(turntable_deg_h, 6),
        ),
    };
    Err(Error::file(name, format!("implausible run: {expected}")))
}

/// Smallest |θ| (deg) accepted: below it sin θ is so small that dθ/dt
/// (ΔSFC1/(−sin θ)) means nothing.
pub const MIN_THETA_DEG: f64 = 1e-6;

/// Runs the whole pipeline on one run.
pub fn analyze(run: &Run, settings: &Settings) -> Result<RunAnalysis> {
    analyze_source(Source::Borrowed(run), settings)
}

/// [`analyze`] of a run that is not needed afterwards (the command line's
/// path): its periods move into the analysis and its counts, line numbers
/// and time stamps are freed as soon as the rates are known, instead of a
/// long run staying in memory beside its analysis.
pub fn analyze_owned(run: Run, settings: &Settings) -> Result<RunAnalysis> {
    analyze_source(Source::Owned(run), settings)
}

/// [`analyze`] of a run kept to be analysed again (the page's session):
/// on success its periods move into the analysis's `period_s` (bit for
/// bit) and `run.period_s` is left empty, so that a long run's periods are
/// not held twice; give them back (e.g. `std::mem::take(&mut
/// analysis.period_s)`) before the run is used again. On failure the run
/// is as it was.
pub fn analyze_lending(run: &mut Run, settings: &Settings) -> Result<RunAnalysis> {
    analyze_source(Source::Lent(run), settings)
}

/// A run to analyse, and what becomes of its periods.
enum Source<'a> {
    /// Copied into the analysis.
    Borrowed(&'a Run),
    /// Moved into the analysis; the rest of the run freed once the rates
    /// are known.
    Owned(Run),
    /// Moved into the analysis, the rest of the run kept; moved back if
    /// the analysis fails.
    Lent(&'a mut Run),
}

fn analyze_source(source: Source<'_>, settings: &Settings) -> Result<RunAnalysis> {
    let run: &Run = match &source {
        Source::Borrowed(r) => r,
        Source::Owned(r) => r,
        Source::Lent(r) => r,
    };
    let name = run.name.as_str();
    if !(settings.theta_deg.is_finite()
        && settings.theta_deg.abs() >= MIN_THETA_DEG
        && settings.theta_deg.abs() < 90.0)
    {
        return Err(Error::file(
            name,
            format!(
                "installation angle θ = {}° cannot be used; expected an angle between {}° and 90° in size, positive or negative (the paper uses 1°)",
                crate::report::sig(settings.theta_deg, 6),
                crate::report::given_number(MIN_THETA_DEG)
            ),
        ));
    }
    let (rate_deg_h, kn, kn_source) = output_rate_of(run, settings)?;
    let needed = fit::minimum_points(Terms::Four);
    if run.len() < needed {
        return Err(Error::file(
            name,
            format!(
                "{} revolutions are too few; the 4-term fit needs at least {needed}",
                run.len()
            ),
        ));
    }
    let revolutions = run.len();
    let (run_name, form, run_notes, period_s, mut lender) = match source {
        Source::Borrowed(r) => (
            r.name.clone(),
            r.form,
            r.notes.clone(),
            r.period_s.clone(),
            None,
        ),
        Source::Owned(r) => (r.name, r.form, r.notes, r.period_s, None),
        Source::Lent(r) => {
            let periods = std::mem::take(&mut r.period_s);
            (r.name.clone(), r.form, r.notes.clone(), periods, Some(r))
        }
    };
    // A failure from here on gives lent periods back.
    let fail = |e: Error, period_s: Vec<f64>, lender: Option<&mut Run>| {
        if let Some(r) = lender {
            r.period_s = period_s;
        }
        Err(e)
    };
    let name = run_name.as_str();
    let time_s = cumulative_time_s(&period_s);
    let mean_rate = mean_rate_deg_h(&rate_deg_h, &period_s);
    let theta = angle_time_curve_arcsec(&rate_deg_h, &period_s, mean_rate);
    let duration_s = time_s[time_s.len() - 1];
    let rotation_rate_arcsec_s = ARCSEC_PER_REV * revolutions as f64 / duration_s;
    let median_period_s = median_of_mapped(&period_s, |v| v);
    let range = TimeConstantRange::for_run(median_period_s, duration_s);
    // Equal rates (every row identical) leave only rounding noise in Θ, from
    // which the fit would report a confident α; refuse instead.
    let (mut lowest, mut highest) = (f64::INFINITY, f64::NEG_INFINITY);
    for_each_block(0..rate_deg_h.len(), |b| {
        (lowest, highest) = rate_deg_h[b]
            .iter()
            .fold((lowest, highest), |(lo, hi), &r| {
                // Comparisons, not f64::min/max: in wasm those are calls.
                (if r < lo { r } else { lo }, if r > hi { r } else { hi })
            });
    });
    if highest - lowest <= 64.0 * f64::EPSILON * lowest.abs().max(highest.abs()) {
        let e = Error::file(
            name,
            format!("every revolution gives the same rate ({} deg/h), so the angle-time curve is flat: the run carries no information on the scale factor", crate::report::sig(lowest, 6)),
        );
        return fail(e, period_s, lender.take());
    }

    let fit_or_explain = |terms: Terms| -> Result<ExpPolyFit> {
        fit::fit_exp_poly(&time_s, &theta, terms, range).map_err(|e| match e {
            FitError::TooFewPoints { points, needed } => Error::file(
                name,
                format!("{points} revolutions are too few; the fit needs at least {needed}"),
            ),
            FitError::NoVariation => Error::file(
                name,
                "the angle-time curve is flat (every revolution gives the same rate): the run carries no information on the scale factor",
            ),
            FitError::NotFinite => Error::file(
                name,
                "the angle-time curve has non-finite values; check for zero or absurd periods and counts",
            ),
        })
    };
    // fit4 → noise → covariance on one thread; fit3 and the Allan curve of
    // the rate (which need no fit4) on the other; see [`crate::parallel`].
    let after_fit4 = |fit4: &ExpPolyFit| {
        let mut corrected_rate_deg_h: Vec<f64> = Vec::with_capacity(revolutions);
        for_each_block(0..revolutions, |b| {
            corrected_rate_deg_h.extend(
                rate_deg_h[b.clone()]
                    .iter()
                    .zip(&time_s[b])
                    .map(|(&w, &t)| w - fit4.model.slope_arcsec_per_s(t)),
            )
        });
        let tau0_s = duration_s / revolutions as f64;
        let allan_after = allan_curve(&corrected_rate_deg_h, tau0_s);
        (corrected_rate_deg_h, allan_after)
    };
    let noise_of = |fit4: &ExpPolyFit| {
        let noise = estimate_noise_of(|i| theta[i] - fit4.model.value_arcsec(time_s[i]), &period_s);
        let covariance = parameter_covariance(fit4, &time_s, &period_s, &noise);
        (noise, covariance)
    };
    let (four, (fit3, allan_before)) = crate::parallel::join(
        || {
            let fit4 = fit_or_explain(Terms::Four)?;
            let (after, noise) = crate::parallel::join(|| after_fit4(&fit4), || noise_of(&fit4));
            Ok::<_, Error>((fit4, after, noise))
        },
        || {
            let fit3 = fit_or_explain(Terms::Three);
            let allan_before = allan_curve(&rate_deg_h, duration_s / revolutions as f64);
            (fit3, allan_before)
        },
    );
    let (fit4, (corrected_rate_deg_h, allan_after), (noise, covariance), fit3) = match (four, fit3)
    {
        (Ok((fit4, after, noise)), Ok(fit3)) => (fit4, after, noise, fit3),
        (Err(e), _) | (_, Err(e)) => return fail(e, period_s, lender.take()),
    };
    let terms = SfcTerms::from_fit(&fit4, rotation_rate_arcsec_s, settings.theta_deg);
    let derived = [
        terms.dsfc0_ppm,
        terms.dsfc1_ppm_per_h,
        terms.dsfc2_ppm,
        terms.alpha_per_s,
        terms.thermal_delay_s,
        terms.dtheta_arcsec_per_h,
        fit4.rms_arcsec,
        fit3.rms_arcsec,
        rotation_rate_arcsec_s,
        mean_rate,
    ];
    if derived.iter().any(|v| !v.is_finite()) {
        let e = Error::file(
            name,
            "the fit of this run gives non-finite numbers (an overflow from absurd counts, periods or rates); check the file's values and units",
        );
        return fail(e, period_s, lender.take());
    }
    let allan_noise_before = noise_figures(&allan_before);
    let allan_noise_after = noise_figures(&allan_after);
    let uncertainty = covariance.as_ref().map(|c| {
        uncertainties(
            &fit4,
            &c.covariance,
            rotation_rate_arcsec_s,
            settings.theta_deg,
        )
    });
    let naive_uncertainty = covariance
        .as_ref()
        .map(|c| uncertainties(&fit4, &c.naive, rotation_rate_arcsec_s, settings.theta_deg));
    let term_verdicts = match (&covariance, &uncertainty) {
        (Some(c), Some(u)) => Some(verdicts(
            &fit4,
            &c.covariance,
            u,
            median_period_s,
            duration_s,
        )),
        _ => None,
    };
    let mut notes = run_notes;
    if kn_source == KnSource::File {
        notes.push(format!(
            "K_n = {} pulse/arcsec from the file's comment line",
            crate::report::given_number(kn.unwrap_or(0.0))
        ));
    }
    Ok(RunAnalysis {
        name: run_name.clone(),
        form,
        kn_pulse_per_arcsec: kn,
        kn_source,
        theta_deg: settings.theta_deg,
        time_s,
        period_s,
        rate_deg_h,
        theta_arcsec: theta,
        mean_rate_deg_h: mean_rate,
        rotation_rate_arcsec_s,
        fit4,
        fit3,
        terms,
        corrected_rate_deg_h,
        notes,
        time_constant_range: range,
        noise,
        covariance,
        uncertainty,
        naive_uncertainty,
        verdicts: term_verdicts,
        allan_before,
        allan_after,
        allan_noise_before,
        allan_noise_after,
        screening: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_curve_ends_at_zero() {
        let rate = [7.0, 7.5, 8.0, 6.5];
        let period = [1.48, 1.47, 1.49, 1.48];
        let m = mean_rate_deg_h(&rate, &period);
        let theta = angle_time_curve_arcsec(&rate, &period, m);
        assert!(theta[3].abs() < 1e-12);
    }

    #[test]
    fn rate_of_eq4() {
        let kn = 2.1442501069;
        // One pulse above nominal in 1.5 s: 1/(K_n·1.5) deg/h.
        let w = output_rate_deg_h(&[kn * ARCSEC_PER_REV + 1.0], &[1.5], kn);
        assert!((w[0] - 1.0 / (kn * 1.5)).abs() < 1e-9);
    }
}
