//! Watching a run the test station is still writing: the rows so far,
//! complete lines only, analysed at each update, the estimates with their
//! intervals, whether the targets are met and the predicted time until they
//! are ([`crate::plan`]).
//!
//! The core holds no file: the shell (`rlg-sfc watch`) reads what was
//! appended and hands it to a [`Follower`], which keeps the bytes up to the
//! last complete line and holds back a partial last line until its newline
//! arrives. A [`Watcher`] makes each update from the last fit of every row
//! so far: the first is a full analysis (the one `analyze` makes); on a
//! geometric ladder of run lengths, and when α moves, the rows are fitted
//! again from that fit ([`refit_ml_of_rates`]: a few passes, no coarse
//! search once α is identifiable); between, the last fit is carried on over
//! the appended rows alone ([`crate::ml::HeldFit`]). Watching a run thus
//! costs a few analyses of it, not one an update. Whether the targets are
//! met is always said by a full analysis.

use crate::analysis::RunAnalysis;
use crate::error::{ErrorKind, Result};
use crate::fit::TimeConstantRange;
use crate::ingest::{read_run, ColumnMapping, Run, RunForm};
use crate::ml::{refit_ml_of_rates, HeldFit, MlFit, RefitSearch};
use crate::pipeline::{analyze_file, analyze_run_owned};
use crate::plan::{basis_of_estimate, basis_of_run, recommendation, PlanBasis, PlanInputs, Target};
use crate::series::{cumulative_time_s, mean_rate_deg_h, output_rate_of, total_time_s};
use crate::settings::Settings;
use crate::terms::Term;
use crate::uncertainty::{ml_estimate, Estimate, MlEstimate, Uncertainties};
use crate::units::ARCSEC_PER_REV;
use serde::Serialize;
use std::collections::BTreeMap;

/// The bytes of a growing file, split at its last complete line.
#[derive(Debug, Default, Clone)]
pub struct Follower {
    /// Complete lines, each ending in `\n`.
    complete: Vec<u8>,
    /// A last line without its newline yet.
    partial: Vec<u8>,
    /// Rows (complete lines) at the last update.
    lines_at_update: usize,
    lines: usize,
}

impl Follower {
    /// Takes bytes appended to the file; returns the number of complete
    /// lines they finished.
    pub fn push(&mut self, bytes: &[u8]) -> usize {
        let Some(last_newline) = bytes.iter().rposition(|&b| b == b'\n') else {
            self.partial.extend_from_slice(bytes);
            return 0;
        };
        let finished = bytes[..=last_newline]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        self.complete.append(&mut self.partial);
        self.complete.extend_from_slice(&bytes[..=last_newline]);
        self.partial.extend_from_slice(&bytes[last_newline + 1..]);
        self.lines += finished;
        finished
    }

    /// Forgets everything: the file shrank or was replaced.
    pub fn restart(&mut self) {
        *self = Follower::default();
    }

    /// The complete lines so far.
    pub fn text(&self) -> &[u8] {
        &self.complete
    }

    /// Bytes read so far, the partial line included (the offset to read on
    /// from).
    pub fn bytes_read(&self) -> u64 {
        (self.complete.len() + self.partial.len()) as u64
    }

    /// Whether complete lines arrived since the last [`Self::mark_updated`].
    pub fn has_new_lines(&self) -> bool {
        self.lines > self.lines_at_update
    }

    /// Marks the lines so far as analysed.
    pub fn mark_updated(&mut self) {
        self.lines_at_update = self.lines;
    }
}

/// What an update's numbers are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum UpdateKind {
    /// The full analysis of the rows so far, as `analyze` makes it.
    Full,
    /// The maximum-likelihood fit of every row so far started at the last
    /// fit's α and ρ ([`refit_ml_of_rates`]): its own profile intervals,
    /// noise and time to the targets; the likelihood-ratio tests the last
    /// full analysis's.
    Refitted,
    /// The last fit (full or refitted) carried on over the rows appended
    /// since ([`crate::ml::HeldFit`]): the noise ratio held, α re-fitted
    /// near the last one, b1, b2, b3, σ_φ and the standard errors from
    /// every row, the intervals carried over, the time to the targets the
    /// last fit's.
    Appended,
}

/// One update of a watched run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WatchUpdate {
    /// Revolutions analysed (after the screening).
    pub revolutions: usize,
    /// A full analysis, a refit, or the last fit carried on.
    pub analysis: UpdateKind,
    /// The run's duration so far (s).
    pub duration_s: f64,
    /// Which estimate the numbers are: `ml`, or `paper` where the run has no
    /// maximum-likelihood estimate.
    pub estimator: &'static str,
    /// Each term's estimate, standard error and 95% interval.
    pub estimates: BTreeMap<&'static str, Estimate>,
    /// Whether α is identifiable by this estimate's verdict.
    pub alpha_identifiable: bool,
    /// Predicted hours until every target is met (the plan from the run so
    /// far); 0 when they are; `None` when the run cannot predict it yet (α
    /// not identifiable) or no run of up to 48 h would meet them.
    pub eta_h: Option<f64>,
    /// Every target met by the analysis of the rows so far.
    pub done: bool,
}

/// What an update found: an analysis, or a run too short to analyse yet.
#[derive(Debug, Clone, PartialEq)]
pub enum WatchState {
    Analysed(Box<WatchUpdate>),
    /// Too few rows yet (the reason, for the shell to show).
    Waiting(String),
}

/// The estimate of each term.
fn estimates_of(u: &Uncertainties) -> BTreeMap<&'static str, Estimate> {
    Term::ALL
        .iter()
        .map(|t| {
            let e = match t {
                Term::Alpha => u.alpha_per_s,
                Term::ThermalDelay => u.thermal_delay_s,
                Term::Dsfc0 => u.dsfc0_ppm,
                Term::Dsfc1 => u.dsfc1_ppm_per_h,
                Term::Dsfc2 => u.dsfc2_ppm,
                Term::Dtheta => u.dtheta_arcsec_per_h,
            };
            (t.key(), e)
        })
        .collect()
}

/// Whether `targets` are met: each term's standard error at most its
/// target, and α identifiable for α, 1/α and ΔSFC2.
pub fn targets_met(
    estimates: &BTreeMap<&'static str, Estimate>,
    alpha_identifiable: bool,
    targets: &[Target],
) -> bool {
    targets.iter().all(|t| {
        let needs_alpha = matches!(t.term, Term::Alpha | Term::ThermalDelay | Term::Dsfc2);
        estimates
            .get(t.term.key())
            .is_some_and(|e| e.stderr.is_finite() && e.stderr <= t.sd)
            && (alpha_identifiable || !needs_alpha)
    })
}

/// The update of one analysed run.
pub fn update_of(a: &RunAnalysis, targets: &[Target]) -> Option<WatchUpdate> {
    update_with(a, targets, recommended_duration_h(a, targets))
}

/// [`update_of`] with the run's recommended duration (h) already known.
fn update_with(
    a: &RunAnalysis,
    targets: &[Target],
    recommended_h: Option<f64>,
) -> Option<WatchUpdate> {
    let (estimator, u, alpha_identifiable) = match a.ml.as_ref() {
        Some(ml) => (
            "ml",
            ml.uncertainty.as_ref()?,
            ml.verdicts.alpha_identifiable,
        ),
        None => (
            "paper",
            a.uncertainty.as_ref()?,
            a.verdicts.as_ref().is_some_and(|v| v.alpha_identifiable),
        ),
    };
    let estimates = estimates_of(u);
    let done = !targets.is_empty() && targets_met(&estimates, alpha_identifiable, targets);
    let duration_s = a.duration_s();
    let eta_h = if done {
        Some(0.0)
    } else {
        eta_h(recommended_h, duration_s)
    };
    Some(WatchUpdate {
        revolutions: a.revolutions(),
        analysis: UpdateKind::Full,
        duration_s,
        estimator,
        estimates,
        alpha_identifiable,
        eta_h,
        done,
    })
}

/// The shortest run (h) that meets `targets` by the plan from this run;
/// `None` without targets, when the run cannot predict it (α not
/// identifiable) or when no run of up to 48 h would meet them.
fn recommended_duration_h(a: &RunAnalysis, targets: &[Target]) -> Option<f64> {
    planned_duration_h(basis_of_run(a).ok(), targets)
}

/// The shortest run (h) that meets `targets` by the plan from `inputs`;
/// `None` without targets or inputs, or when no run of up to 48 h would.
fn planned_duration_h(inputs: Option<PlanInputs>, targets: &[Target]) -> Option<f64> {
    if targets.is_empty() {
        return None;
    }
    inputs
        .and_then(|inputs| PlanBasis::new(inputs).ok())
        .and_then(|basis| recommendation(&basis, targets).duration_h)
}

/// Analyses the complete lines so far. A run still too short (or without
/// rows yet) is [`WatchState::Waiting`]; any other problem is an error.
pub fn analyse_so_far(
    name: &str,
    follower: &Follower,
    mapping: &ColumnMapping,
    settings: &Settings,
    targets: &[Target],
) -> Result<WatchState> {
    match analyze_file(name, follower.text(), mapping, settings) {
        Ok(a) => Ok(match update_of(&a, targets) {
            Some(u) => WatchState::Analysed(Box::new(u)),
            None => WatchState::Waiting("no uncertainty yet (a singular fit)".to_string()),
        }),
        Err(e) if matches!(e.kind, ErrorKind::TooFew | ErrorKind::Empty) => {
            Ok(WatchState::Waiting(e.to_string()))
        }
        Err(e) => Err(e),
    }
}

/// A rung of the ladder: the run has grown by this factor since the last
/// fit of every row (a full analysis or a refit). A rung is a refit
/// ([`refit_ml_of_rates`]): started at the last fit once α is identifiable,
/// over every time constant before; between the rungs the last fit is
/// carried on.
pub const FULL_LADDER: f64 = 1.25;

/// An appended update whose standard error of a targeted term is within
/// this fraction above its target re-fits ρ over every row too
/// ([`HeldFit::refitted`]), whenever the run has grown by
/// [`NEAR_RHO_LADDER`] since ρ was last fitted.
pub const NEAR_TARGET: f64 = 0.1;

/// Near a target, ρ is re-fitted when the run has grown by this factor since
/// it was last fitted.
pub const NEAR_RHO_LADDER: f64 = 1.02;

/// Near a target, an update whose standard error of a targeted term is
/// within this fraction above its target is a full analysis, which alone
/// says a target is met.
pub const FULL_MARGIN: f64 = 0.0;

/// A carried fit that finds α identifiable where the last fit did not is
/// refitted once the run has grown by this factor since that fit.
pub const IDENTIFIED_RECHECK: f64 = 1.05;

/// Where the last plan met no target within its range (or could not be
/// made), a refit plans again only once the run has grown by this factor.
pub const UNMET_PLAN_LADDER: f64 = 2.0;

/// An appended update whose α has moved from the last fit's by more than
/// this many of its standard errors is a refit: the profile intervals, carried over in that fit's
/// shape, and ρ, held, are then no longer those of the rows so far.
pub const ALPHA_MOVE_SE: f64 = 1.0;

/// The last fit of every row (a full analysis or a refit), carried on over
/// the rows appended since.
struct Carried {
    held: HeldFit,
    /// The last fit of every row.
    fit: MlFit,
    /// Whether that fit's estimate finds α identifiable.
    identifiable: bool,
    /// Each term's standard error by the last fit over the carried fit's at
    /// the same rows: the carried standard errors' level is that of the held
    /// ρ, their change from row to row the run's, so that the standard
    /// error a fit would find is the carried one times this.
    calibration: BTreeMap<&'static str, f64>,
    /// Bytes of the follower's complete lines already taken.
    taken_bytes: usize,
    /// What the appended lines are read under.
    lines: AppendedLines,
    /// Revolutions at the last fit of every row, and at the last fit of ρ.
    revolutions_at_fit: usize,
    revolutions_at_rho_fit: usize,
    /// Revolutions when the time to the targets was last planned.
    revolutions_at_plan: usize,
    median_period_s: f64,
    recommended_h: Option<f64>,
    /// The settings with the full analysis's K_n.
    settings: Settings,
    /// Every row so far (the full analysis's and those appended), for
    /// the refits.
    period_s: Vec<f64>,
    rate_deg_h: Vec<f64>,
}

/// Makes the updates of one watched run (see the module's doc).
pub struct Watcher {
    name: String,
    mapping: ColumnMapping,
    settings: Settings,
    targets: Vec<Target>,
    carried: Option<Carried>,
    /// Full analyses, refits and appended updates made so far.
    pub full_analyses: usize,
    pub refits: usize,
    pub appended_updates: usize,
}

impl Watcher {
    pub fn new(
        name: &str,
        mapping: &ColumnMapping,
        settings: &Settings,
        targets: &[Target],
    ) -> Self {
        Watcher {
            name: name.to_string(),
            mapping: mapping.clone(),
            settings: *settings,
            targets: targets.to_vec(),
            carried: None,
            full_analyses: 0,
            refits: 0,
            appended_updates: 0,
        }
    }

    /// Forgets the run: the file shrank or was replaced.
    pub fn restart(&mut self) {
        self.carried = None;
    }

    /// The update of the follower's complete lines: the last fit carried on
    /// or refitted where it can, else a full analysis. A run still too
    /// short (or without rows yet) is [`WatchState::Waiting`]; any other
    /// problem is an error.
    pub fn update(&mut self, follower: &Follower) -> Result<WatchState> {
        if let Some(u) = self.appended(follower.text()) {
            match u.analysis {
                UpdateKind::Refitted => self.refits += 1,
                _ => self.appended_updates += 1,
            }
            return Ok(WatchState::Analysed(Box::new(u)));
        }
        self.full(follower.text())
    }

    fn full(&mut self, text: &[u8]) -> Result<WatchState> {
        self.carried = None;
        self.full_analyses += 1;
        let analysed = read_run(&self.name, text, &self.mapping).and_then(|run| {
            let lines = AppendedLines::of(&run, text);
            analyze_run_owned(run, &self.settings).map(|a| (a, lines))
        });
        let (a, lines) = match analysed {
            Ok(ok) => ok,
            Err(e) if matches!(e.kind, ErrorKind::TooFew | ErrorKind::Empty) => {
                return Ok(WatchState::Waiting(e.to_string()))
            }
            Err(e) => return Err(e),
        };
        let recommended_h = recommended_duration_h(&a, &self.targets);
        let Some(update) = update_with(&a, &self.targets, recommended_h) else {
            return Ok(WatchState::Waiting(
                "no uncertainty yet (a singular fit)".to_string(),
            ));
        };
        if !update.done {
            self.carried = self.carry(&a, &update, lines, text.len(), recommended_h);
        }
        Ok(WatchState::Analysed(Box::new(update)))
    }

    /// The held fit of a full analysis's maximum-likelihood estimate.
    fn carry(
        &self,
        a: &RunAnalysis,
        update: &WatchUpdate,
        lines: AppendedLines,
        taken_bytes: usize,
        recommended_h: Option<f64>,
    ) -> Option<Carried> {
        let ml = a.ml.as_ref()?;
        let t0_s = a.time_s.first()? - a.period_s.first()?;
        let held = held_over(
            &ml.fit,
            t0_s,
            a.duration_s(),
            a.mean_rate_deg_h,
            &a.period_s,
            &a.rate_deg_h,
        )?;
        let mut c = Carried {
            held,
            fit: ml.fit.clone(),
            identifiable: update.alpha_identifiable,
            calibration: BTreeMap::new(),
            taken_bytes,
            lines,
            revolutions_at_fit: a.revolutions(),
            revolutions_at_rho_fit: a.revolutions(),
            revolutions_at_plan: a.revolutions(),
            median_period_s: crate::stats::median_of_mapped(&a.period_s, |v| v),
            recommended_h,
            settings: Settings {
                kn_pulse_per_arcsec: a.kn_pulse_per_arcsec,
                ..self.settings
            },
            period_s: a.period_s.clone(),
            rate_deg_h: a.rate_deg_h.clone(),
        };
        c.calibrate(&update.estimates, self.settings.theta_deg);
        Some(c)
    }

    /// The update of the appended rows, or `None` where a full analysis is
    /// due: no carried fit, appended rows that do not read or that the held
    /// fit refuses, a refit that fails, finds α no longer identifiable or
    /// meets a target, or a target within [`FULL_MARGIN`].
    fn appended(&mut self, text: &[u8]) -> Option<WatchUpdate> {
        let c = self.carried.as_mut()?;
        let appended = text.get(c.taken_bytes..)?;
        let run = read_run(&self.name, &c.lines.fragment(appended), &self.mapping).ok()?;
        c.lines.took(appended);
        let (rates, _, _) = output_rate_of(&run, &c.settings).ok()?;
        c.held.push_appended(&run.period_s, &rates).ok()?;
        c.period_s.extend_from_slice(&run.period_s);
        c.rate_deg_h.extend_from_slice(&rates);
        c.taken_bytes = text.len();
        let theta_deg = self.settings.theta_deg;
        let rows = c.held.revolutions();
        let carried = if rows as f64 >= FULL_LADDER * c.revolutions_at_fit as f64 {
            None
        } else {
            // A carried fit finding α identifiable where the last fit did
            // not is refitted too, once the run has grown a little.
            let recheck = rows as f64 >= IDENTIFIED_RECHECK * c.revolutions_at_fit as f64;
            carried_estimates(c, theta_deg).filter(|(_, id)| !(*id && !c.identifiable && recheck))
        };
        let Some((mut estimates, mut identifiable)) = carried else {
            return refit(c, theta_deg, &self.targets);
        };
        // Near a target: ρ re-fitted over every row too, and a full
        // analysis once that estimate is within FULL_MARGIN of a target.
        let within = |c: &Carried, estimates: &BTreeMap<&'static str, Estimate>, margin: f64| {
            self.targets.iter().any(|t| {
                let key = t.term.key();
                let level = c.calibration.get(key).copied().unwrap_or(1.0);
                estimates
                    .get(key)
                    .is_some_and(|e| !(e.stderr * level > (1.0 + margin) * t.sd))
            })
        };
        if within(c, &estimates, NEAR_TARGET)
            && rows as f64 >= NEAR_RHO_LADDER * c.revolutions_at_rho_fit as f64
        {
            c.held = c.held.refitted(&c.fit, &c.period_s, &c.rate_deg_h)?;
            c.revolutions_at_rho_fit = rows;
            (estimates, identifiable) = carried_estimates(c, theta_deg)?;
        }
        if within(c, &estimates, FULL_MARGIN) {
            return None;
        }
        let duration_s = c.held.duration_s();
        Some(WatchUpdate {
            revolutions: rows,
            analysis: UpdateKind::Appended,
            duration_s,
            estimator: "ml",
            estimates,
            alpha_identifiable: identifiable,
            eta_h: eta_h(c.recommended_h, duration_s),
            done: false,
        })
    }
}

/// The held fit of `fit` over the rows it was made of (the run from `t0_s`
/// to `end_s`, its mean rate `mean_rate_deg_h`).
fn held_over(
    fit: &MlFit,
    t0_s: f64,
    end_s: f64,
    mean_rate_deg_h: f64,
    period_s: &[f64],
    rate_deg_h: &[f64],
) -> Option<HeldFit> {
    let mut held = HeldFit::new(fit, t0_s, end_s - t0_s, mean_rate_deg_h)?;
    for (&p, &r) in period_s.iter().zip(rate_deg_h) {
        held.push_fitted(p, r);
    }
    Some(held)
}

/// Hours left of a run recommended to last `recommended_h`, `duration_s` in.
fn eta_h(recommended_h: Option<f64>, duration_s: f64) -> Option<f64> {
    recommended_h.map(|h| (h - duration_s / 3600.0).max(0.0))
}

/// The refit of every row so far ([`refit_ml_of_rates`]), which then
/// carries on: started at the carried fit where that found α identifiable,
/// else searched over every time constant. `None` (a full analysis) when
/// it fails, when a refit from the carried fit finds α no longer
/// identifiable, or when it meets a target.
fn refit(c: &mut Carried, theta_deg: f64, targets: &[Target]) -> Option<WatchUpdate> {
    let search = if c.identifiable {
        RefitSearch::FromPrevious
    } else {
        RefitSearch::Global
    };
    let time_s = cumulative_time_s(&c.period_s);
    let duration_s = total_time_s(&c.period_s);
    let mean_rate = mean_rate_deg_h(&c.rate_deg_h, &c.period_s);
    let median_period_s = crate::stats::median_of_mapped(&c.period_s, |v| v);
    let range = TimeConstantRange::for_run(median_period_s, duration_s);
    let tau_range_s = (range.shortest_s, range.longest_s);
    let fit = refit_ml_of_rates(
        &time_s,
        &c.period_s,
        &c.rate_deg_h,
        mean_rate,
        tau_range_s,
        &c.fit,
        search,
    )
    .ok()?;
    let revolutions = c.period_s.len();
    let rotation_rate_arcsec_s = ARCSEC_PER_REV * revolutions as f64 / duration_s;
    let estimate = ml_estimate(
        fit.clone(),
        rotation_rate_arcsec_s,
        theta_deg,
        median_period_s,
        duration_s,
        tau_range_s,
    );
    let estimates = estimates_of(estimate.uncertainty.as_ref()?);
    let identifiable = estimate.verdicts.alpha_identifiable;
    let lost = search == RefitSearch::FromPrevious && !identifiable;
    let met = !targets.is_empty() && targets_met(&estimates, identifiable, targets);
    if lost || met {
        return None;
    }
    // A plan that meets no target within its range streams its longest
    // run: made again only once the run has doubled since.
    let plan_due = c.recommended_h.is_some()
        || revolutions as f64 >= UNMET_PLAN_LADDER * c.revolutions_at_plan as f64;
    let recommended_h = if targets.is_empty() || !plan_due {
        c.recommended_h
    } else {
        c.revolutions_at_plan = revolutions;
        let inputs = basis_of_estimate("", &estimate, revolutions, duration_s, theta_deg);
        planned_duration_h(inputs.ok(), targets)
    };
    let t0_s = time_s.first()? - c.period_s.first()?;
    c.held = held_over(
        &fit,
        t0_s,
        duration_s,
        mean_rate,
        &c.period_s,
        &c.rate_deg_h,
    )?;
    c.fit = fit;
    c.identifiable = identifiable;
    c.revolutions_at_fit = revolutions;
    c.revolutions_at_rho_fit = revolutions;
    c.median_period_s = median_period_s;
    c.recommended_h = recommended_h;
    c.calibrate(&estimates, theta_deg);
    Some(WatchUpdate {
        revolutions,
        analysis: UpdateKind::Refitted,
        duration_s,
        estimator: "ml",
        estimates,
        alpha_identifiable: identifiable,
        eta_h: eta_h(recommended_h, duration_s),
        done: false,
    })
}

impl Carried {
    /// The calibration of the carried standard errors to `estimates`, those
    /// of the fit of the rows it holds.
    fn calibrate(&mut self, estimates: &BTreeMap<&'static str, Estimate>, theta_deg: f64) {
        let carried = carried_estimates(self, theta_deg).map(|(e, _)| e);
        self.calibration = estimates
            .iter()
            .map(|(&key, e)| {
                let ratio = carried
                    .as_ref()
                    .and_then(|c| c.get(key))
                    .map(|c| e.stderr / c.stderr)
                    .filter(|r| r.is_finite() && *r > 0.0);
                (key, ratio.unwrap_or(1.0))
            })
            .collect();
    }
}

/// Each term's carried estimate, and whether α is identifiable by it.
fn carried_estimates(
    c: &Carried,
    theta_deg: f64,
) -> Option<(BTreeMap<&'static str, Estimate>, bool)> {
    let estimate = carried_estimate(c, theta_deg)?;
    let u = estimate.uncertainty.as_ref()?;
    Some((estimates_of(u), estimate.verdicts.alpha_identifiable))
}

/// The carried fit's estimate, with the run's rotation rate, time
/// constants and verdicts at its length so far; `None` when α has moved
/// more than [`ALPHA_MOVE_SE`] standard errors from the last fit's.
fn carried_estimate(c: &Carried, theta_deg: f64) -> Option<MlEstimate> {
    let (fit, alpha_moved_se) = c.held.fit(&c.fit)?;
    if !(alpha_moved_se <= ALPHA_MOVE_SE) {
        return None;
    }
    let duration_s = c.held.duration_s();
    let rotation_rate_arcsec_s = ARCSEC_PER_REV * c.held.revolutions() as f64 / duration_s;
    let range = TimeConstantRange::for_run(c.median_period_s, duration_s);
    Some(ml_estimate(
        fit,
        rotation_rate_arcsec_s,
        theta_deg,
        c.median_period_s,
        duration_s,
        (range.shortest_s, range.longest_s),
    ))
}

/// The lines the appended ones are read under: the file's lines before its
/// first data row (header and comment lines), and, for a run whose periods
/// are the differences of its time stamps, the last data row taken, which
/// is then the appended rows' time origin.
struct AppendedLines {
    header: Vec<u8>,
    origin: Option<Vec<u8>>,
}

impl AppendedLines {
    /// Those of `run`, read from `text`.
    fn of(run: &Run, text: &[u8]) -> AppendedLines {
        let first = run.line.first().map_or(0, |line| line_start(text, line));
        let stamped = run.form == RunForm::CountTime
            || (run.form == RunForm::TimeRate && run.file_time_s.is_some());
        if !stamped {
            return AppendedLines {
                header: text[..first].to_vec(),
                origin: None,
            };
        }
        // A first row that is the time origin, not a revolution, is the
        // last data line before the first revolution's.
        let before = &text[..first];
        let header = match last_data_line(before) {
            Some(origin)
                if run.period_s.first() != run.file_time_s.as_ref().and_then(|t| t.first()) =>
            {
                &before[..before.len() - origin.len()]
            }
            _ => before,
        };
        AppendedLines {
            header: header.to_vec(),
            origin: last_data_line(text).map(<[u8]>::to_vec),
        }
    }

    /// The text that reads as the rows of `appended`.
    fn fragment(&self, appended: &[u8]) -> Vec<u8> {
        let mut fragment = self.header.clone();
        if let Some(origin) = &self.origin {
            fragment.extend_from_slice(origin);
        }
        fragment.extend_from_slice(appended);
        fragment
    }

    /// `appended` taken: its last data row the next time origin.
    fn took(&mut self, appended: &[u8]) {
        if let (Some(origin), Some(last)) = (self.origin.as_mut(), last_data_line(appended)) {
            *origin = last.to_vec();
        }
    }
}

/// The last line of `text` (with its newline) that is neither blank nor a
/// `#` comment.
fn last_data_line(text: &[u8]) -> Option<&[u8]> {
    let mut end = text.len();
    while end > 0 {
        let start = text[..end - 1]
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |i| i + 1);
        let line = &text[start..end];
        let content = line.trim_ascii();
        if !content.is_empty() && !content.starts_with(b"#") {
            return Some(line);
        }
        end = start;
    }
    None
}

/// The byte offset where 1-based `line` starts.
fn line_start(text: &[u8], line: u64) -> usize {
    if line <= 1 {
        return 0;
    }
    text.iter()
        .enumerate()
        .filter(|(_, &b)| b == b'\n')
        .nth(line as usize - 2)
        .map_or(text.len(), |(i, _)| i + 1)
}

/// Coverage of the maximum-likelihood 95% intervals at the update where a
/// watched run first meets its targets (optional stopping), beside their
/// coverage at the same runs' full length.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StoppingStudy {
    pub runs: usize,
    /// Runs that met the targets before their end.
    pub stopped: usize,
    /// Mean duration at the stop (h).
    pub mean_stop_h: f64,
    /// Intervals of [α, ΔSFC1, ΔSFC2] at the stop that hold the truth.
    pub covered_at_stop: [usize; 3],
    /// The same at a fixed duration: each run analysed at the mean stop
    /// duration of the runs before it (the first at its own stop), whether
    /// or not it has met its targets there.
    pub covered_fixed: [usize; 3],
    pub fixed_runs: usize,
}

/// Simulates `runs` seeds of `spec` (its revolutions are the longest a run
/// may last), watches each with updates every `update_revolutions` until
/// `targets` are met, and counts the intervals that hold the truth at the
/// stop and at a fixed duration.
pub fn stopping_study(
    spec: &crate::simulate::SimulationSpec,
    targets: &[Target],
    update_revolutions: usize,
    runs: usize,
    first_seed: u64,
) -> StoppingStudy {
    use crate::simulate::simulate;
    // A run of n revolutions of a seed is the first n of a longer one of
    // the same seed (the simulation draws its noise revolution by
    // revolution), so each update analyses the rows written so far.
    let mut study = StoppingStudy::default();
    let truth = [spec.alpha_per_s, spec.dsfc1_ppm_per_h, spec.dsfc2_ppm];
    let keys = [Term::Alpha, Term::Dsfc1, Term::Dsfc2].map(|t| t.key());
    let mut stop_h_sum = 0.0;
    let settings = Settings::default();
    for k in 0..runs {
        let mut s = spec.clone();
        s.seed = first_seed + k as u64;
        study.runs += 1;
        let analyse = |revolutions: usize| {
            let mut part = s.clone();
            part.revolutions = revolutions;
            let run = simulate(&part).to_run("watched.csv");
            crate::pipeline::analyze_run_owned(run, &settings)
                .ok()
                .and_then(|a| update_of(&a, targets))
        };
        let mut n = update_revolutions;
        let mut stop = None;
        while n <= spec.revolutions {
            if let Some(u) = analyse(n).filter(|u| u.done) {
                stop = Some((n, u));
                break;
            }
            n += update_revolutions;
        }
        let Some((n_stop, u)) = stop else { continue };
        study.stopped += 1;
        let stop_h = n_stop as f64 * spec.period_s / 3600.0;
        let fixed_n = if study.stopped == 1 {
            n_stop
        } else {
            (stop_h_sum / (study.stopped - 1) as f64 * 3600.0 / spec.period_s).round() as usize
        };
        stop_h_sum += stop_h;
        for i in 0..3 {
            study.covered_at_stop[i] += u.estimates[keys[i]].covers(truth[i]) as usize;
        }
        if let Some(f) = analyse(fixed_n.max(update_revolutions)) {
            study.fixed_runs += 1;
            for i in 0..3 {
                study.covered_fixed[i] += f.estimates[keys[i]].covers(truth[i]) as usize;
            }
        }
    }
    study.mean_stop_h = stop_h_sum / study.stopped.max(1) as f64;
    study
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_partial_last_line_waits_for_its_newline() {
        let mut f = Follower::default();
        assert_eq!(f.push(b"period_s,count\n1.48,2778"), 1);
        assert_eq!(f.text(), b"period_s,count\n");
        assert!(f.has_new_lines());
        f.mark_updated();
        assert_eq!(f.push(b"971"), 0);
        assert!(!f.has_new_lines());
        assert_eq!(f.push(b"\n1.48,2778970\n1.4"), 2);
        assert_eq!(f.text(), b"period_s,count\n1.48,2778971\n1.48,2778970\n");
        assert_eq!(f.bytes_read(), 44);
        f.restart();
        assert_eq!(f.text(), b"");
        assert_eq!(f.bytes_read(), 0);
    }
}
