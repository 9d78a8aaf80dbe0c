//! One run's analysis: stages 3–7 of the paper's chain on a screened run —
//! the series (Eq. 4, 6, [`crate::series`]), the 4- and 3-term fits (Eq. 7,
//! [`crate::fit`]), the scale-factor change terms and dθ (Eq. 10,
//! [`crate::terms`]), the noise model and intervals
//! ([`crate::uncertainty`]), the Allan deviation before and after the
//! correction ([`crate::allan`]) and the corrected output (Fig. 4b) —
//! assembled into one [`RunAnalysis`]. Definitions and units:
//! docs/DESIGN.md §1.

use crate::allan::{
    allan_curve, allan_curve_and_std_dev_of, noise_figures, AllanPoint, NoiseFigures,
};
use crate::earth::{earth_rate, lock_in_ppm, lock_in_sfc_ppm, EarthRate};
use crate::error::{Error, ErrorKind, Result};
use crate::fit::{self, ExpPolyFit, FitError, Ordinates, Terms, TimeConstantRange};
use crate::ingest::{Run, RunForm, Temperatures};
use crate::ml::{fit_ml_of_rates, MlError, MlFit};
use crate::passes::for_each_block;
use crate::screening::ScreeningReport;
use crate::series::{
    angle_time_curve_arcsec, counts_of_rates, counts_recoverable, cumulative_time_s, kn_check,
    mean_rate_deg_h, output_rate_of, total_time_s, AngleTimeCurve, KnCheck,
};
use crate::settings::{check_latitude, check_lock_in, check_theta, Estimator, KnSource, Settings};
use crate::stats::{median_of_mapped, std_dev_of};
use crate::terms::SfcTerms;
use crate::thermal::{fit_thermal_model, TemperatureAnalysis, ThermalModel, TimeModelFit};
use crate::uncertainty::{
    estimate_noise_of_residuals_from, estimator_check, ml_estimate, parameter_covariance,
    uncertainties, verdicts, EstimatorCheck, MlEstimate, NoiseModel, ParameterCovariance,
    TermVerdicts, Uncertainties,
};
use crate::units::ARCSEC_PER_REV;

/// Runs up to this many revolutions get the maximum-likelihood estimate
/// beside the paper's whichever estimator is chosen; longer runs get it
/// when it is the chosen one (it costs about 0.8 s per million revolutions
/// natively, more than the rest of the analysis).
pub const ML_BY_DEFAULT_MAX_REVOLUTIONS: usize = 200_000;

/// The mean output may be between 1/5 and 5 times the Earth rate its axis
/// sees (where that is at least 1 deg/h) before a note.
pub const EARTH_RATE_RATIO_LIMIT: f64 = 5.0;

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
    /// ω_i (deg/h), Eq. (4). Θ_i (Eq. 6) and the corrected output are
    /// not stored (a long run's analysis holds three columns, not five):
    /// [`RunAnalysis::theta_arcsec`] and
    /// [`RunAnalysis::corrected_rate_deg_h`] make them, bit for bit as the
    /// analysis used them.
    pub rate_deg_h: Vec<f64>,
    /// Ω_m (deg/h).
    pub mean_rate_deg_h: f64,
    /// Ω_r (arcsec/s).
    pub rotation_rate_arcsec_s: f64,
    pub fit4: ExpPolyFit,
    pub fit3: ExpPolyFit,
    /// Eq. (10) from the 4-term fit: the reported terms.
    pub terms: SfcTerms,
    /// The slope dΘ/dt that the corrected output ω_i − dΘ/dt(t_i) (deg/h,
    /// Fig. 4b) takes off: the chosen estimate's.
    pub corrected_by: CorrectionSlope,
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
    /// 1σ of the corrected output rate ω_i − dΘ/dt(t_i) (deg/h), taken
    /// with `allan_after` (the corrected rates are not stored).
    pub corrected_noise_deg_h: f64,
    /// The lent run's counts were taken with its periods: they are
    /// [`RunAnalysis::lent_counts`] (see [`analyze_lending`]).
    pub counts_lent: bool,
    /// Noise figures read from those curves (IEEE Std 647/952 conventions).
    pub allan_noise_before: Option<NoiseFigures>,
    pub allan_noise_after: Option<NoiseFigures>,
    /// What the defect screening found and did (set by `pipeline::analyze_run`).
    pub screening: Option<ScreeningReport>,
    /// The K_n used beside the K_n the counts imply (count runs).
    pub kn_check: Option<KnCheck>,
    /// The paper's estimate against the maximum-likelihood one, where both
    /// are made ([`crate::uncertainty::estimator_check`]).
    pub estimator_check: Option<EstimatorCheck>,
    /// Which estimate fills `terms`, `noise`, `uncertainty`, `verdicts` and
    /// the corrected output.
    pub estimator: Estimator,
    /// The maximum-likelihood estimate of the increments (docs/DESIGN.md
    /// §3), whichever estimator is chosen; `None` when it could not be made
    /// (the reason is in `notes`).
    pub ml: Option<MlEstimate>,
    /// The paper's least-squares estimate when the maximum-likelihood one
    /// fills the fields above (so that neither is lost).
    pub paper: Option<PaperEstimate>,
    /// The Earth rate at the latitude given (the setting, else the file's
    /// `# latitude` line), the bias Ω_m − Ω_e and the tilt it implies
    /// ([`crate::earth`]); `None` without a latitude.
    pub earth: Option<EarthRate>,
    /// The lock-in term (Ω₁/KΩ_r)² of Eq. (1) (ppm) for the threshold
    /// given; `None` without one.
    pub lock_in_ppm: Option<f64>,
    /// The exact lock-in scale-factor term √(1 − (Ω₁/KΩ_r)²) − 1 (ppm);
    /// `None` without a threshold or when Ω_r is inside the lock-in band.
    pub lock_in_sfc_ppm: Option<f64>,
    /// The file's counts were negative (a counter-clockwise run), analysed
    /// as −N_i ([`crate::ingest::Run::counts_negated`]).
    pub counts_negated: bool,
    /// The temperature columns, τ_T of the first and its ratio to 1/α
    /// ([`crate::thermal`]); `None` without a temperature column.
    pub temperature: Option<TemperatureAnalysis>,
    /// The thermal scale-factor model fitted on the same Θ and compared
    /// with the time model; `None` without a temperature column, when the
    /// temperature is constant, or when it jumps by more than
    /// [`crate::thermal::MAX_TEMPERATURE_STEP_C`] between revolutions (not
    /// taken as a temperature; the notes say so).
    pub thermal_model: Option<ThermalModel>,
}

/// The paper's estimate (Eq. 7 by unweighted least squares) of the terms,
/// kept beside the maximum-likelihood one when that is the chosen estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperEstimate {
    pub terms: SfcTerms,
    pub noise: NoiseModel,
    pub uncertainty: Option<Uncertainties>,
    pub verdicts: Option<TermVerdicts>,
}

/// The fitted slope dΘ/dt (arcsec/s) that the corrected output takes off
/// the rate (deg/h and arcsec/s are numerically identical,
/// [`crate::units`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CorrectionSlope {
    /// The 4-term fit's (`fit4`, the paper's estimate).
    Fit4,
    /// The maximum-likelihood terms' `b1 + 2 b2 t − α b3 e^(−αt)`.
    Ml {
        b1_arcsec_per_s: f64,
        b2_arcsec_per_s2: f64,
        b3_arcsec: f64,
        alpha_per_s: f64,
    },
}

impl RunAnalysis {
    pub fn revolutions(&self) -> usize {
        self.time_s.len()
    }

    pub fn duration_s(&self) -> f64 {
        self.time_s.last().copied().unwrap_or(0.0)
    }

    /// Whether the run identifies the quantity `key` (a key of
    /// [`crate::uncertainty::Uncertainties`]), as its report says
    /// ([`crate::report::RunReport::identifies`]); a run without verdicts does.
    pub fn identifies(&self, key: &str) -> bool {
        crate::uncertainty::TermVerdicts::run_identifies(
            self.verdicts.as_ref(),
            key,
            self.terms.thermal_delay_s,
            self.uncertainty.as_ref(),
            self.duration_s(),
        )
    }

    /// dΘ/dt (arcsec/s) at `t_s` of the estimate the corrected output uses.
    pub fn correction_slope_arcsec_per_s(&self, t_s: f64) -> f64 {
        slope_of(self.corrected_by, &self.fit4, t_s)
    }

    /// ω_i − dΘ/dt(t_i) (deg/h) of revolution `i` (0-based), Fig. 4(b).
    pub fn corrected_rate_deg_h_at(&self, i: usize) -> f64 {
        self.rate_deg_h[i] - self.correction_slope_arcsec_per_s(self.time_s[i])
    }

    /// ω_i − dΘ/dt(t_i) (deg/h) of every revolution, Fig. 4(b).
    pub fn corrected_rate_deg_h(&self) -> Vec<f64> {
        let mut corrected = Vec::with_capacity(self.revolutions());
        for_each_block(0..self.revolutions(), |b| {
            corrected.extend(b.map(|i| self.corrected_rate_deg_h_at(i)))
        });
        corrected
    }

    /// The counts a lent run gave with its periods ([`analyze_lending`]),
    /// made again from the rates, bit for bit; `None` when it kept them.
    pub fn lent_counts(&self) -> Option<Vec<f64>> {
        let kn = self.kn_pulse_per_arcsec.filter(|_| self.counts_lent)?;
        Some(counts_of_rates(&self.rate_deg_h, &self.period_s, kn))
    }

    /// Θ_i (arcsec) of every revolution, Eq. (6), as the fits saw it.
    pub fn theta_arcsec(&self) -> Vec<f64> {
        angle_time_curve_arcsec(&self.rate_deg_h, &self.period_s, self.mean_rate_deg_h)
    }

    /// Θ_i (arcsec), Eq. (6), one revolution after the other (the running
    /// sum of [`RunAnalysis::theta_arcsec`], without storing it).
    pub fn theta_arcsec_iter(&self) -> impl Iterator<Item = f64> + '_ {
        let mean = self.mean_rate_deg_h;
        self.rate_deg_h
            .iter()
            .zip(&self.period_s)
            .scan(0.0, move |theta, (&r, &t)| {
                *theta += (r - mean) * t;
                Some(*theta)
            })
    }

    /// Θ_i (arcsec) of revolution `i` (0-based; O(i)).
    pub fn theta_arcsec_at(&self, i: usize) -> f64 {
        self.theta_arcsec_iter().nth(i).unwrap_or(0.0)
    }
}

/// dΘ/dt (arcsec/s) at `t_s` of the slope `by`, `fit4` being the run's
/// 4-term fit.
fn slope_of(by: CorrectionSlope, fit4: &ExpPolyFit, t_s: f64) -> f64 {
    match by {
        CorrectionSlope::Fit4 => fit4.model.slope_arcsec_per_s(t_s),
        CorrectionSlope::Ml {
            b1_arcsec_per_s: b1,
            b2_arcsec_per_s2: b2,
            b3_arcsec: b3,
            alpha_per_s: alpha,
        } => b1 + 2.0 * b2 * t_s - alpha * b3 * (-alpha * t_s).exp(),
    }
}

/// Stages 3–7 on one run as it is (screening is the pipeline's:
/// [`crate::pipeline::analyze_run`]): Eq. 4 and 6, the 4- and 3-term fits
/// (Eq. 7), Eq. 10, the noise model and intervals, the Allan deviation.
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
/// analysis.period_s)`) before the run is used again. Counts that the
/// rates give back to the pulse (whole pulses, as counters count) go with
/// the periods (`run.count` is left `None`, `counts_lent` set): give them
/// back with [`RunAnalysis::lent_counts`] first. On failure the run is as
/// it was.
pub fn analyze_lending(run: &mut Run, settings: &Settings) -> Result<RunAnalysis> {
    analyze_source(Source::Lent(run), settings)
}

/// A run to analyse, and what becomes of its periods.
// One lives at a time, on the stack, for one analysis: boxing the run
// would buy nothing.
#[allow(clippy::large_enum_variant)]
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

impl Source<'_> {
    fn run(&self) -> &Run {
        match self {
            Source::Borrowed(r) => r,
            Source::Owned(r) => r,
            Source::Lent(r) => r,
        }
    }
}

/// A run's columns and words, taken for its analysis, with its rates and
/// K_n.
struct Taken {
    name: String,
    form: RunForm,
    notes: Vec<String>,
    period_s: Vec<f64>,
    /// ω_i (deg/h), Eq. (4).
    rate_deg_h: Vec<f64>,
    kn: Option<f64>,
    kn_source: KnSource,
    kn_checked: Option<KnCheck>,
    temperatures: Option<Temperatures>,
    latitude_deg: Option<f64>,
    latitude_from_file: bool,
    counts_negated: bool,
    /// The lender's counts went with its periods ([`analyze_lending`]).
    counts_lent: bool,
}

/// An analysis that failed after the columns were taken: the error, and
/// what a lender gets back.
struct Failed {
    error: Error,
    period_s: Vec<f64>,
    /// The rates and K_n that make a lender's counts again.
    rate_deg_h: Vec<f64>,
    kn: Option<f64>,
    counts_lent: bool,
}

impl Failed {
    /// The error, once a lender has its periods back (and its counts, when
    /// they were lent).
    fn give_back(self, lender: Option<&mut Run>) -> Error {
        if let Some(lender) = lender {
            if self.counts_lent {
                let kn = self.kn.unwrap_or(f64::NAN);
                lender.count = Some(counts_of_rates(&self.rate_deg_h, &self.period_s, kn));
            }
            lender.period_s = self.period_s;
        }
        self.error
    }
}

impl Taken {
    /// The K_n check's warning, and where K_n came from when it is the
    /// file's.
    fn kn_notes(&self) -> Vec<String> {
        let mut notes = Vec::new();
        if let Some(warning) = self.kn_checked.as_ref().and_then(|c| c.warning.clone()) {
            notes.push(warning);
        }
        if self.kn_source == KnSource::File {
            notes.push(format!(
                "K_n = {} pulse/arcsec from the file's comment line",
                crate::format::given(self.kn.unwrap_or(0.0))
            ));
        }
        notes
    }

    fn failed(self, error: Error) -> Box<Failed> {
        Box::new(Failed {
            error,
            period_s: self.period_s,
            rate_deg_h: self.rate_deg_h,
            kn: self.kn,
            counts_lent: self.counts_lent,
        })
    }
}

fn analyze_source(source: Source<'_>, settings: &Settings) -> Result<RunAnalysis> {
    let (taken, lender) = take(source, settings)?;
    analyze_taken(taken, settings).map_err(|failed| failed.give_back(lender))
}

/// The run's settings checked, its rates made and its columns taken
/// (moved, copied or lent as the source says), with the lender when it is
/// lent.
fn take<'a>(source: Source<'a>, settings: &Settings) -> Result<(Taken, Option<&'a mut Run>)> {
    let run = source.run();
    let name = run.name.as_str();
    if let Err(problem) = check_theta(settings.theta_deg)
        .and(settings.latitude_deg.map_or(Ok(()), check_latitude))
        .and(settings.lock_in_deg_h.map_or(Ok(()), check_lock_in))
    {
        return Err(Error::file(ErrorKind::Settings, name, problem.to_string()));
    }
    let (latitude_deg, latitude_from_file) = match (settings.latitude_deg, run.latitude_from_file) {
        (Some(l), _) => (Some(l), false),
        (None, file) => (file, file.is_some()),
    };
    let (rate_deg_h, kn, kn_source) = output_rate_of(run, settings)?;
    let kn_checked = match (&run.count, kn) {
        (Some(count), Some(kn)) => kn_check(count, kn),
        _ => None,
    };
    let needed = fit::minimum_points(Terms::Four);
    if run.len() < needed {
        return Err(Error::file(
            ErrorKind::TooFew,
            name,
            format!(
                "{} revolutions are too few; the 4-term fit needs at least {needed}",
                run.len()
            ),
        ));
    }
    let counts_negated = run.counts_negated;
    let mut counts_lent = false;
    let (name, form, notes, period_s, temperatures, lender) = match source {
        Source::Borrowed(r) => (
            r.name.clone(),
            r.form,
            r.notes.clone(),
            r.period_s.clone(),
            r.temperature.clone(),
            None,
        ),
        Source::Owned(r) => (r.name, r.form, r.notes, r.period_s, r.temperature, None),
        Source::Lent(r) => {
            let periods = std::mem::take(&mut r.period_s);
            // Counts that the rates give back to the pulse go too: the
            // keeper of the run has them again from the analysis
            // ([`RunAnalysis::lent_counts`]), so that a long run is not
            // held as counts and rates at once.
            if let (Some(kn), Some(count)) = (kn, r.count.as_deref()) {
                if counts_recoverable(count, &rate_deg_h, &periods, kn) {
                    r.count = None;
                    counts_lent = true;
                }
            }
            let temperatures = r.temperature.clone();
            (
                r.name.clone(),
                r.form,
                r.notes.clone(),
                periods,
                temperatures,
                Some(r),
            )
        }
    };
    let taken = Taken {
        name,
        form,
        notes,
        period_s,
        rate_deg_h,
        kn,
        kn_source,
        kn_checked,
        temperatures,
        latitude_deg,
        latitude_from_file,
        counts_negated,
        counts_lent,
    };
    Ok((taken, lender))
}

/// The run's figures that every stage reads.
#[derive(Debug, Clone, Copy)]
struct RunFigures {
    revolutions: usize,
    duration_s: f64,
    /// Ω_m (deg/h).
    mean_rate_deg_h: f64,
    /// Ω_r (arcsec/s).
    rotation_rate_arcsec_s: f64,
    median_period_s: f64,
    range: TimeConstantRange,
    /// The mean period, the Allan curves' τ₀ (s).
    tau0_s: f64,
}

impl RunFigures {
    fn of(period_s: &[f64], rate_deg_h: &[f64]) -> Self {
        let revolutions = period_s.len();
        let duration_s = total_time_s(period_s);
        let median_period_s = median_of_mapped(period_s, |v| v);
        RunFigures {
            revolutions,
            duration_s,
            mean_rate_deg_h: mean_rate_deg_h(rate_deg_h, period_s),
            rotation_rate_arcsec_s: ARCSEC_PER_REV * revolutions as f64 / duration_s,
            median_period_s,
            range: TimeConstantRange::for_run(median_period_s, duration_s),
            tau0_s: duration_s / revolutions as f64,
        }
    }
}

/// Stages 3–7 on the taken columns: the series, both fits, the paper's and
/// the maximum-likelihood estimates and the choice between them, the Earth
/// rate and lock-in, the thermal model, the Allan deviation.
// At most three columns of a run's length at a time (the periods, the
// rates, and the times, the Allan curves' sums or a stored Θ): Θ is summed
// as the fits visit it ([`AngleTimeCurve`]), the Allan curve of the rates
// comes before the times are made, and the corrected one after they are
// dropped (bench/README.md, item 26).
fn analyze_taken(
    mut taken: Taken,
    settings: &Settings,
) -> std::result::Result<RunAnalysis, Box<Failed>> {
    let figures = RunFigures::of(&taken.period_s, &taken.rate_deg_h);
    if let Err(e) = refuse_equal_rates(&taken.name, &taken.rate_deg_h) {
        return Err(taken.failed(e));
    }
    let allan_before = allan_curve(&taken.rate_deg_h, figures.tau0_s);
    let temperatures = taken.temperatures.take();
    let (rate_deg_h, period_s) = (&taken.rate_deg_h, &taken.period_s);
    let time_s = cumulative_time_s(period_s);
    let theta = AngleTimeCurve::new(rate_deg_h, period_s, figures.mean_rate_deg_h);
    let series = Series {
        name: &taken.name,
        time_s: &time_s,
        period_s,
        rate_deg_h,
        theta: &theta,
        figures,
    };
    let fitted = match fit_both(&series, settings).and_then(|f| {
        f.check_finite(&series)?;
        Ok(f)
    }) {
        Ok(fitted) => fitted,
        Err(e) => return Err(taken.failed(e)),
    };
    let mut notes = taken.kn_notes();
    let Fitted {
        fit4,
        fit3,
        paper: paper_estimate,
        naive_uncertainty,
        covariance,
        fit4_log_likelihood,
        ml: ml_fit,
    } = fitted;
    let ml = ml_estimate_of(ml_fit, &figures, settings, &mut notes);
    let estimator_checked = check_estimators(&paper_estimate, ml.as_ref(), settings, &mut notes);
    let chosen = choose_estimate(
        paper_estimate,
        naive_uncertainty,
        ml.as_ref(),
        settings,
        &mut notes,
    );
    let earth = earth_rate_of(&taken, &figures, &chosen.estimate.noise, &mut notes);
    let lock_in = lock_in_of(settings, figures.rotation_rate_arcsec_s, &mut notes);
    let (temperature, thermal_model) = match temperatures {
        Some(t) => thermal_of(
            t,
            &series,
            &chosen.estimate,
            &fit4,
            fit4_log_likelihood,
            &mut notes,
        ),
        None => (None, None),
    };
    drop(theta);
    drop(time_s);
    let corrected = corrected_allan(
        period_s,
        rate_deg_h,
        chosen.corrected_by,
        &fit4,
        figures.tau0_s,
    );
    let PaperEstimate {
        terms,
        noise,
        uncertainty,
        verdicts: term_verdicts,
    } = chosen.estimate;
    let mut all_notes = std::mem::take(&mut taken.notes);
    all_notes.extend(notes);
    Ok(RunAnalysis {
        name: taken.name,
        form: taken.form,
        kn_pulse_per_arcsec: taken.kn,
        kn_source: taken.kn_source,
        theta_deg: settings.theta_deg,
        time_s: corrected.time_s,
        period_s: taken.period_s,
        rate_deg_h: taken.rate_deg_h,
        mean_rate_deg_h: figures.mean_rate_deg_h,
        rotation_rate_arcsec_s: figures.rotation_rate_arcsec_s,
        fit4,
        fit3,
        terms,
        corrected_by: chosen.corrected_by,
        notes: all_notes,
        time_constant_range: figures.range,
        noise,
        covariance,
        uncertainty,
        naive_uncertainty: chosen.naive_uncertainty,
        verdicts: term_verdicts,
        allan_noise_before: noise_figures(&allan_before),
        allan_noise_after: noise_figures(&corrected.allan),
        allan_before,
        allan_after: corrected.allan,
        corrected_noise_deg_h: corrected.noise_deg_h,
        counts_lent: taken.counts_lent,
        screening: None,
        kn_check: taken.kn_checked,
        estimator_check: estimator_checked,
        estimator: chosen.estimator,
        ml,
        paper: chosen.paper,
        earth,
        lock_in_ppm: lock_in.map(|l| l.0),
        lock_in_sfc_ppm: lock_in.and_then(|l| l.1),
        counts_negated: taken.counts_negated,
        temperature,
        thermal_model,
    })
}

/// The series the fits and the thermal model read: t_i, T_i, ω_i and Θ_i
/// (Eq. 4 and 6), with the run's figures.
struct Series<'a> {
    name: &'a str,
    time_s: &'a [f64],
    period_s: &'a [f64],
    rate_deg_h: &'a [f64],
    theta: &'a AngleTimeCurve<'a>,
    figures: RunFigures,
}

/// Equal rates (every row identical) leave only rounding noise in Θ, from
/// which the fit would report a confident α: refused.
fn refuse_equal_rates(name: &str, rate_deg_h: &[f64]) -> Result<()> {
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
        return Err(Error::file(ErrorKind::NoInformation,
            name,
            format!("every revolution gives the same rate ({} deg/h), so the angle-time curve is flat: the run carries no information on the scale factor", crate::format::sig(lowest, 6)),
        ));
    }
    Ok(())
}

/// The fit of `terms` terms (Eq. 7), or its failure in the user's words.
fn fit_or_explain(series: &Series, terms: Terms) -> Result<ExpPolyFit> {
    let (name, range) = (series.name, series.figures.range);
    fit::fit_exp_poly_of(series.time_s, Ordinates::Curve(series.theta), terms, range).map_err(|e| match e {
        FitError::TooFewPoints { points, needed } => Error::file(ErrorKind::TooFew,
            name,
            format!("{points} revolutions are too few; the fit needs at least {needed}"),
        ),
        FitError::NoVariation => Error::file(ErrorKind::NoInformation,
            name,
            "the angle-time curve is flat (every revolution gives the same rate): the run carries no information on the scale factor",
        ),
        FitError::NotFinite => Error::file(ErrorKind::NoInformation,
            name,
            "the angle-time curve has non-finite values; check for zero or absurd periods and counts",
        ),
        FitError::InvalidRange => Error::file(ErrorKind::NoInformation,
            name,
            format!("the time constants to search ({} … {} s) are not a range; expected finite, with the shortest above 0 and below the longest", range.shortest_s, range.longest_s),
        ),
    })
}

/// The noise model of the 4-term residuals Θ_i − fit(t_i), its likelihood
/// (for the thermal model's comparison) and the parameters' covariance.
fn noise_of(series: &Series, fit4: &ExpPolyFit) -> (NoiseModel, f64, Option<ParameterCovariance>) {
    let residuals_from = |i: usize| {
        series.time_s[i..]
            .iter()
            .zip(series.theta.values_from(i))
            .map(|(&t, y)| y - fit4.model.value_arcsec(t))
    };
    let (noise, log_likelihood) = estimate_noise_of_residuals_from(residuals_from, series.period_s);
    let covariance = parameter_covariance(fit4, series.time_s, series.period_s, &noise);
    (noise, log_likelihood, covariance)
}

/// Whether the maximum-likelihood estimate is made: when it is the chosen
/// one, and for every run up to [`ML_BY_DEFAULT_MAX_REVOLUTIONS`].
fn ml_wanted(series: &Series, settings: &Settings) -> bool {
    settings.estimator == Estimator::Ml
        || series.figures.revolutions <= ML_BY_DEFAULT_MAX_REVOLUTIONS
}

/// Both fits of Eq. 7 and the paper's estimate from the 4-term one, with
/// the maximum-likelihood fit of the increments where it is wanted.
struct Fitted {
    fit4: ExpPolyFit,
    fit3: ExpPolyFit,
    paper: PaperEstimate,
    naive_uncertainty: Option<Uncertainties>,
    covariance: Option<ParameterCovariance>,
    fit4_log_likelihood: f64,
    /// `None` where it is not wanted ([`ml_wanted`]).
    ml: Option<std::result::Result<MlFit, MlError>>,
}

/// fit4 → noise → covariance on one thread; fit3 and the maximum-likelihood
/// fit (which need no fit4) on the other ([`crate::parallel`]); then the
/// paper's terms (Eq. 10), intervals and verdicts.
fn fit_both(series: &Series, settings: &Settings) -> Result<Fitted> {
    let figures = series.figures;
    // Of the increments d_i = Θ_i − Θ_{i−1} = (ω_i − Ω_m)·T_i of the
    // paper's curve, made from the rates where the fit uses them.
    let ml_of = || {
        ml_wanted(series, settings).then(|| {
            fit_ml_of_rates(
                series.time_s,
                series.period_s,
                series.rate_deg_h,
                figures.mean_rate_deg_h,
                (figures.range.shortest_s, figures.range.longest_s),
            )
        })
    };
    let (four, (fit3, ml)) = crate::parallel::join(
        || {
            let fit4 = fit_or_explain(series, Terms::Four)?;
            let noise = noise_of(series, &fit4);
            Ok::<_, Error>((fit4, noise))
        },
        || (fit_or_explain(series, Terms::Three), ml_of()),
    );
    let ((fit4, (noise, fit4_log_likelihood, covariance)), fit3) = (four?, fit3?);
    let (rotation, theta_deg) = (figures.rotation_rate_arcsec_s, settings.theta_deg);
    let terms = SfcTerms::from_fit(&fit4, rotation, theta_deg);
    let uncertainty = covariance
        .as_ref()
        .map(|c| uncertainties(&fit4, &c.covariance, rotation, theta_deg));
    let naive_uncertainty = covariance
        .as_ref()
        .map(|c| uncertainties(&fit4, &c.naive, rotation, theta_deg));
    let term_verdicts = match (&covariance, &uncertainty) {
        (Some(c), Some(u)) => Some(verdicts(
            &fit4,
            &c.covariance,
            u,
            figures.median_period_s,
            figures.duration_s,
        )),
        _ => None,
    };
    Ok(Fitted {
        fit4,
        fit3,
        paper: PaperEstimate {
            terms,
            noise,
            uncertainty,
            verdicts: term_verdicts,
        },
        naive_uncertainty,
        covariance,
        fit4_log_likelihood,
        ml,
    })
}

impl Fitted {
    /// Refuses a fit whose numbers overflowed (absurd counts, periods or
    /// rates).
    fn check_finite(&self, series: &Series) -> Result<()> {
        let terms = &self.paper.terms;
        let derived = [
            terms.dsfc0_ppm,
            terms.dsfc1_ppm_per_h,
            terms.dsfc2_ppm,
            terms.alpha_per_s,
            terms.thermal_delay_s,
            terms.dtheta_arcsec_per_h,
            self.fit4.rms_arcsec,
            self.fit3.rms_arcsec,
            series.figures.rotation_rate_arcsec_s,
            series.figures.mean_rate_deg_h,
        ];
        if derived.iter().any(|v| !v.is_finite()) {
            return Err(Error::file(
                ErrorKind::NoInformation,
                series.name,
                "the fit of this run gives non-finite numbers (an overflow from absurd counts, periods or rates); check the file's values and units",
            ));
        }
        Ok(())
    }
}

/// The maximum-likelihood estimate (Eq. 10 from its fit), or the note of
/// why there is none: not wanted, failed, or not finite. A fit whose
/// whitened increments are not white is kept with a note.
fn ml_estimate_of(
    fit: Option<std::result::Result<MlFit, MlError>>,
    figures: &RunFigures,
    settings: &Settings,
    notes: &mut Vec<String>,
) -> Option<MlEstimate> {
    let fit = match fit {
        None => {
            notes.push(format!(
                "maximum-likelihood estimate not made: runs over {} revolutions get it when it is the chosen estimator (--estimator ml, or the page's estimator switch); it costs a few seconds per million revolutions",
                ML_BY_DEFAULT_MAX_REVOLUTIONS
            ));
            return None;
        }
        Some(Err(e)) => {
            notes.push(format!("maximum-likelihood estimate not made: {e}"));
            return None;
        }
        Some(Ok(fit)) => fit,
    };
    let estimate = ml_estimate(
        fit,
        figures.rotation_rate_arcsec_s,
        settings.theta_deg,
        figures.median_period_s,
        figures.duration_s,
        (figures.range.shortest_s, figures.range.longest_s),
    );
    let finite = [
        estimate.terms.dsfc0_ppm,
        estimate.terms.dsfc1_ppm_per_h,
        estimate.terms.dsfc2_ppm,
        estimate.terms.alpha_per_s,
    ]
    .iter()
    .all(|v| v.is_finite());
    if !finite {
        notes.push("maximum-likelihood estimate: not finite for this run; only the paper's estimate is given".to_string());
        return None;
    }
    if !estimate.fit.whiteness.noise_model_holds {
        notes.push(format!(
            "maximum-likelihood estimate: the noise model (white angle noise + angle random walk) does not hold for this run (whitened increments fail the whiteness test, p = {}): its intervals are over-confident; bias instability or an unmodelled rate change is likely",
            crate::format::sig(estimate.fit.whiteness.p_value, 2)
        ));
    }
    Some(estimate)
}

/// The paper's estimate against the efficient one, where both exist, with
/// the check's warning.
fn check_estimators(
    paper: &PaperEstimate,
    ml: Option<&MlEstimate>,
    settings: &Settings,
    notes: &mut Vec<String>,
) -> Option<EstimatorCheck> {
    let checked = match (&paper.uncertainty, &paper.verdicts, ml) {
        (Some(u), Some(v), Some(m)) => {
            estimator_check(u, v, m, settings.estimator == Estimator::Ml)
        }
        _ => None,
    };
    if let Some(warning) = checked.as_ref().and_then(|c| c.warning.clone()) {
        notes.push(warning);
    }
    checked
}

/// The estimate that fills the report, as the settings choose it.
struct Chosen {
    estimator: Estimator,
    estimate: PaperEstimate,
    /// The paper's estimate, kept when the maximum-likelihood one is chosen.
    paper: Option<PaperEstimate>,
    corrected_by: CorrectionSlope,
    /// The paper's naive intervals, when its estimate is the chosen one.
    naive_uncertainty: Option<Uncertainties>,
}

/// The chosen estimate: the maximum-likelihood one when asked for and made
/// (the paper's kept beside it), else the paper's (with a note when the
/// other was asked for).
fn choose_estimate(
    paper: PaperEstimate,
    naive_uncertainty: Option<Uncertainties>,
    ml: Option<&MlEstimate>,
    settings: &Settings,
    notes: &mut Vec<String>,
) -> Chosen {
    let paper_chosen = |paper| Chosen {
        estimator: Estimator::Paper,
        estimate: paper,
        paper: None,
        corrected_by: CorrectionSlope::Fit4,
        naive_uncertainty,
    };
    match (ml, settings.estimator) {
        (Some(m), Estimator::Ml) => Chosen {
            estimator: Estimator::Ml,
            estimate: PaperEstimate {
                terms: m.terms,
                noise: m.noise,
                uncertainty: m.uncertainty,
                verdicts: Some(m.verdicts.clone()),
            },
            paper: Some(paper),
            corrected_by: CorrectionSlope::Ml {
                b1_arcsec_per_s: m.fit.b1_arcsec_per_s,
                b2_arcsec_per_s2: m.fit.b2_arcsec_per_s2,
                b3_arcsec: m.fit.b3_arcsec,
                alpha_per_s: m.fit.alpha_per_s,
            },
            naive_uncertainty: None,
        },
        (None, Estimator::Ml) => {
            notes.push("the maximum-likelihood estimate was asked for but could not be made: the paper's estimate is reported".to_string());
            paper_chosen(paper)
        }
        (_, Estimator::Paper) => paper_chosen(paper),
    }
}

/// The Earth rate at the latitude (the setting, else the file's), with a
/// note when the mean output is far from it or the latitude is the file's.
fn earth_rate_of(
    taken: &Taken,
    figures: &RunFigures,
    noise: &NoiseModel,
    notes: &mut Vec<String>,
) -> Option<EarthRate> {
    let mean_rate = figures.mean_rate_deg_h;
    // Ω_r in arcsec/s is Ω_r in deg/h (crate::units). A counter-clockwise
    // run, held as −N, has Ω_m = −(Ω_e + drift): the Earth rate is compared
    // with −Ω_m.
    let input_sign = if taken.counts_negated { -1.0 } else { 1.0 };
    let earth = taken.latitude_deg.map(|latitude| {
        earth_rate(
            latitude,
            input_sign * mean_rate,
            noise.white_angle_noise_arcsec,
            noise.random_walk_arcsec2_per_s,
            figures.duration_s,
        )
    });
    // A mean output of a fraction or a multiple of the Earth rate is more
    // likely a wrong latitude, direction or period unit than a gyro (the
    // paper's is 1.04 Ω_e; a scale-factor error of 1 ppm at 250 deg/s adds
    // only 0.9 deg/h).
    if let Some(e) = earth.as_ref() {
        let ratio = input_sign * mean_rate / e.earth_rate_deg_h;
        let significant = !(e.bias_ci95[0] <= 0.0 && 0.0 <= e.bias_ci95[1]);
        if significant
            && e.earth_rate_deg_h.abs() >= 1.0
            && !(1.0 / EARTH_RATE_RATIO_LIMIT..=EARTH_RATE_RATIO_LIMIT).contains(&ratio)
        {
            notes.push(format!(
                "the mean output Ω_m = {} deg/h is {}× the Earth rate Ω_e = {} deg/h at latitude {}°, which a gyro's bias does not explain: check the latitude, the direction of rotation and the unit of the periods (periods 10× too long make Ω_m 10× too small)",
                crate::format::sig(input_sign * mean_rate, 5),
                crate::format::sig(ratio, 3),
                crate::format::sig(e.earth_rate_deg_h, 4),
                crate::format::given(e.latitude_deg)
            ));
        }
    }
    if taken.latitude_from_file {
        notes.push(format!(
            "latitude {}° from the file's comment line",
            crate::format::given(taken.latitude_deg.unwrap_or(0.0))
        ));
    }
    earth
}

/// The lock-in term (Ω₁/KΩ_r)² of Eq. (1) and the exact one (ppm) for the
/// threshold given, with a note when the gyro would be locked in.
fn lock_in_of(
    settings: &Settings,
    rotation_rate_arcsec_s: f64,
    notes: &mut Vec<String>,
) -> Option<(f64, Option<f64>)> {
    let lock_in = settings.lock_in_deg_h.map(|l| {
        (
            lock_in_ppm(l, rotation_rate_arcsec_s),
            lock_in_sfc_ppm(l, rotation_rate_arcsec_s),
        )
    });
    if let Some((_, None)) = lock_in {
        notes.push(format!(
            "lock-in threshold {} deg/h is not below the rotation rate Ω_r = {} deg/h: the gyro would be locked in, the exact lock-in term is not given",
            crate::format::given(settings.lock_in_deg_h.unwrap_or(0.0)),
            crate::format::sig(rotation_rate_arcsec_s, 6)
        ));
    }
    lock_in
}

/// The temperature's analysis and the thermal model on the same Θ, against
/// the paper's least-squares fit ([`crate::thermal`]), with their notes.
fn thermal_of(
    t: Temperatures,
    series: &Series,
    chosen: &PaperEstimate,
    fit4: &ExpPolyFit,
    fit4_log_likelihood: f64,
    notes: &mut Vec<String>,
) -> (Option<TemperatureAnalysis>, Option<ThermalModel>) {
    let figures = series.figures;
    if !t.values_c.iter().all(|v| v.len() == figures.revolutions) {
        notes.push(
            "the temperature columns do not have one value per revolution: not analysed"
                .to_string(),
        );
        return (None, None);
    }
    let temperature = TemperatureAnalysis::new(
        t.columns,
        t.values_c,
        series.time_s,
        series.period_s,
        figures.range,
        // No ratio to a 1/α the run cannot determine.
        chosen
            .verdicts
            .as_ref()
            .is_some_and(|v| v.alpha_identifiable)
            .then_some(chosen.terms.thermal_delay_s),
        chosen.uncertainty.as_ref().map(|u| u.thermal_delay_s.ci95),
    );
    if let Some(note) = &temperature.note {
        notes.push(format!("temperature: {note}"));
    }
    // A temperature that jumps (crate::thermal::temperature_jump) is not
    // taken as one: no model is fitted on it (nor saved, nor applied by
    // `correct`).
    let jump = crate::thermal::temperature_jump(temperature.primary_c());
    let model = match jump {
        Some(_) => None,
        None => fit_thermal_model(
            series.time_s,
            series.period_s,
            series.theta,
            temperature.primary_c(),
            figures.rotation_rate_arcsec_s,
            TimeModelFit {
                log_likelihood: fit4_log_likelihood,
                rms_arcsec: fit4.rms_arcsec,
            },
        ),
    };
    match (&model, jump) {
        (Some(m), _) => notes.extend(m.notes.iter().map(|n| format!("thermal model: {n}"))),
        (None, Some(jump)) => notes.push(format!(
            "thermal model not fitted: the temperature jumps by {} °C at revolution {} (see the temperature note)",
            crate::format::sig(jump.step_c(), 3),
            jump.revolution + 1
        )),
        (None, None) => notes.push("thermal model not fitted: the temperature is constant, or its columns are singular with the time's".to_string()),
    }
    (Some(temperature), model)
}

/// The corrected output's Allan curve and spread, and the times.
struct Corrected {
    allan: Vec<AllanPoint>,
    /// 1σ of ω_i − dΘ/dt(t_i) (deg/h).
    noise_deg_h: f64,
    time_s: Vec<f64>,
}

/// The Allan curve of the corrected output rate (Fig. 4b), from prefix
/// sums of its own: the corrected rates are made as they are summed, in
/// order, with the times summed beside them (bit for bit those of
/// `cumulative_time_s`, made again after).
fn corrected_allan(
    period_s: &[f64],
    rate_deg_h: &[f64],
    corrected_by: CorrectionSlope,
    fit4: &ExpPolyFit,
    tau0_s: f64,
) -> Corrected {
    let revolutions = period_s.len();
    let mut t_s = 0.0;
    let corrected_at = |i: usize, t_s: f64| rate_deg_h[i] - slope_of(corrected_by, fit4, t_s);
    let (allan, noise_deg_h) = allan_curve_and_std_dev_of(
        revolutions,
        |i| {
            t_s += period_s[i];
            corrected_at(i, t_s)
        },
        tau0_s,
    );
    let time_s = cumulative_time_s(period_s);
    // No curve (a value not finite): the spread the long way.
    let noise_deg_h =
        noise_deg_h.unwrap_or_else(|| std_dev_of(revolutions, |i| corrected_at(i, time_s[i])));
    Corrected {
        allan,
        noise_deg_h,
        time_s,
    }
}
