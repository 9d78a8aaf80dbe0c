//! Screening a run for defects before the analysis: missed and extra
//! triggers, spikes, counter restarts, gaps in time, and a turntable rate
//! that changes mid-run.
//!
//! [`screen`] looks at every row of a [`Run`] and returns a [`Screening`]:
//! the cleaned run (rows split, merged or removed, notes added), one
//! [`RowFinding`] per row it touched, and the run-level [`RunFinding`]s. A
//! defect that the fit cannot absorb (a rate change, a long gap, too many bad
//! rows) *rejects* the run with an [`Error`] that names the line and the
//! values: it is reported, never silently fitted. Every finding names the
//! file line (`run.line.line(row)`) and the values.
//!
//! # Why rows can be removed without spoiling Θ
//!
//! The pulse count of a row is the difference of a cumulative counter read at
//! two triggers, and Θ (Eq. 6) is the running sum
//! `Θ_i = Σ_{j≤i} (N_j/K_n − 1 296 000) − Ω_m t_i`. Removing row k removes
//! its increment `N_k/K_n − 1 296 000 − Ω_m T_k`, which for a good row is
//! noise (≈ 0.5″) and for a bad row is the error itself; what follows keeps
//! its shape. The price is that the time axis (built from the periods) closes
//! up by `T_k` after the row; [`ScreenSummary::closed_time_s`] reports it.
//!
//! # Rules (robust statistics throughout; medians, not means)
//!
//! With `r = T_k / median(T)` and `c = N_k / median(N)`, and `tol` =
//! [`ScreenOptions::ratio_tolerance`] (5 %):
//!
//! | row | kind | action |
//! |---|---|---|
//! | r ≈ c ≈ 2 (±tol), rate per revolution normal | missed trigger | split in two |
//! | r ≈ c ≈ m ≥ 3, or a missed trigger whose rate is a spike | missed trigger | excluded |
//! | N ≤ 0, or r ≈ 1 and c < 0.5 or c > 1.5 | counter reset | excluded |
//! | two consecutive rows with r, c < 1 whose sums are ≈ 1 | extra trigger | merged |
//! | r < 1 and c < 1 otherwise | partial revolution | excluded |
//! | c ≈ 1 but r > 1 (periods from time stamps) | gap | excluded; gap reported |
//! | c ≈ 1 but r < 1, or r and c that agree with no whole number of revolutions | period outlier | excluded |
//! | \|ω_k − running median\| > k·1.4826·MAD (k = 6) | spike | excluded (or flagged) |
//! | the time column jumps by more than the period + ½ median period | gap | flagged |
//!
//! Rates for the spike test are Eq. (4) with K_n (given, from the file, or,
//! without one, K̂ = median(N)/1 296 000: an error in K only offsets the rates
//! and changes their spread by ~1e−5, whereas raw N/T carries the turntable's
//! period jitter, ~20× the rate noise).
//!
//! **Spikes and Θ.** A spike in one row's count either stays in Θ (a bad count
//! in that row only: Θ steps by the spike for the rest of the run) or is
//! undone by the next row (a bad readout of the cumulative counter at one
//! trigger: +e then −e, the pair's sum is right, only Θ at the trigger
//! between them is wrong). rlg-sfc tells them apart: a spike whose neighbour
//! carries an opposite excess that cancels at least half of it is a *pair*,
//! and both rows are excluded; otherwise the spike row alone is excluded.
//! Either way Θ after the spike is as it would be without the defect. Merging
//! the pair into one 720° row is not possible (every row is one revolution in
//! Eq. 4 and in Ω_r), and splitting the merged pair back in two would put an
//! interpolated point where a measured one was: excluding both is honest and
//! costs only ~3 s of time axis.
//!
//! **Missed trigger split.** The row holds two revolutions; the split gives
//! two rows with half the period each and ⌊N/2⌋, ⌈N/2⌉ pulses. The true
//! trigger between them is unknown; the split puts it at the middle. Θ at the
//! row's end is exact (the counter is cumulative); the inserted point lies on
//! the chord between its neighbours, off the true curve by at most half a
//! pulse plus the curvature over 3 s (≪ 0.01″).
//!
//! **Rate change.** The analysis assumes one turntable rate: Ω_r is one
//! number, and a K_n error only cancels through Ω_m if every row has the same
//! rotation rate. A step in the period larger than
//! [`ScreenOptions::rate_change_tolerance`] (0.1 %) between block medians
//! rejects the run, naming the line and both rates. A smaller step is a
//! warning when it exceeds 10× the white noise of the block medians, 6× the
//! robust spread of their differences and [`SMALL_STEP_RELATIVE`] (1e-5):
//! on the paper-like run (seeds 1–2, step at mid-run, counts unchanged) a
//! step moves ΔSFC1 by 0.03 standard errors at 1e-5, 0.09 at 3e-5, 0.3 at
//! 1e-4, 0.9 at 3e-4 and 3.1 at 1e-3 (0.0050 → 0.0029 ppm/h).
//!
//! **Rows written twice** (count + period files; with time stamps a repeat
//! is a zero period, refused when reading): rows equal bit for bit to the
//! row before (period and count) are dropped, each listed, when there are
//! more than chance gives (see `duplicate_rows`: `E + 5√E + 2` with E from
//! rows two apart); they close no time and do not count as defects.
//!
//! **Concatenated runs.** Time stamps that start again (back to within 10
//! periods of the first row's, after at least 20) refuse the run at the
//! first row of the second run. Without time stamps, an abrupt jump of the
//! output rate back toward the run's starting rate (the warm-up starting
//! again) of more than [`RESTART_Z`] robust standard deviations is a
//! warning naming the line (see `rate_restart`).
//!
//! **Fast turntables.** A median period under [`FAST_PERIOD_S`] (0.36 s,
//! 1000 deg/s) is a warning; reading refuses periods under 0.1 s that are
//! plausible × 60 (minutes read as seconds).
//!
//! # References
//!
//! Qin, Huang, Wang (2007), Eq. (4) (rate), Eq. (6) (angle-time curve),
//! Eq. (10) (Ω_r); docs/DESIGN.md §1–2.

mod clean;
mod context;
mod detectors;
mod statistics;

use self::clean::{cleaned_run, Cleaned};
use self::context::{Columns, Context, Scale, UsableRows};
use self::detectors::{
    classify_rows, cumulative_rate, defect_budget, extra_triggers, gap_policy, invalid_values,
    missed_triggers, rate_jump, rate_restart_finding, rows_written_twice, spikes, time_column,
    turntable_rate, unusual_rows, Spikes,
};
use crate::error::{Error, ErrorKind};
use crate::format;
use crate::ingest::Run;
use serde::Serialize;
use std::borrow::Cow;

/// Thresholds and choices of the screening.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScreenOptions {
    /// Exclude spike rows (`true`) or only flag them and keep them in the fit.
    pub exclude_spikes: bool,
    /// Spike threshold k in robust standard deviations (1.4826·MAD of the
    /// rate about its running median).
    pub spike_threshold_mad: f64,
    /// Rows in the running median of the rate (neighbours, the row itself not
    /// counted).
    pub spike_window: usize,
    /// Split a missed-trigger row in two (`true`) or exclude it.
    pub split_missed_triggers: bool,
    /// How close T/median(T) and N/median(N) must be to a whole number of
    /// revolutions (relative).
    pub ratio_tolerance: f64,
    /// Relative step of the turntable period that counts as a rate change.
    pub rate_change_tolerance: f64,
    /// Longest gap in time (in median revolutions) that is closed and
    /// reported; a longer one rejects the run.
    pub max_gap_revolutions: f64,
    /// Largest fraction of rows that may be excluded before the run is
    /// rejected as not isolated defects.
    pub max_excluded_fraction: f64,
}

impl Default for ScreenOptions {
    fn default() -> Self {
        ScreenOptions {
            exclude_spikes: true,
            spike_threshold_mad: 6.0,
            spike_window: 30,
            split_missed_triggers: true,
            ratio_tolerance: 0.05,
            rate_change_tolerance: 1e-3,
            max_gap_revolutions: 5.0,
            max_excluded_fraction: 0.05,
        }
    }
}

/// What is wrong with a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DefectKind {
    /// About m× the median period and count: m revolutions in one row.
    MissedTrigger,
    /// Two short rows that together make one revolution.
    ExtraTrigger,
    /// An isolated outlier in rate (or one of an opposite pair).
    Spike,
    /// A count that is not positive or far from one revolution's.
    CounterReset,
    /// Time missing before this row.
    Gap,
    /// A short row with a proportionally small count.
    PartialRevolution,
    /// A period that does not agree with the row's count.
    PeriodOutlier,
    /// The time column disagrees with the period column (not a gap).
    TimeStamp,
    /// A non-finite or non-positive value.
    Invalid,
    /// The row repeats the row before it exactly (period and count or
    /// rate): written twice.
    Duplicate,
}

/// What the screening did with a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RowAction {
    /// Replaced by two rows of one revolution each.
    SplitInTwo,
    /// Merged with the next row into one revolution.
    MergedWithNext,
    /// Not used by the analysis.
    Excluded,
    /// Kept, but reported.
    Flagged,
}

/// One row the screening touched.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RowFinding {
    /// 1-based file line (`run.line.line(row)`).
    pub line: u64,
    /// 0-based row of the input run.
    pub row: usize,
    pub kind: DefectKind,
    pub action: RowAction,
    /// Plain words with the values, starting with "line L: ".
    pub detail: String,
}

/// Run-level findings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunIssue {
    /// The turntable period steps mid-run.
    RateChange,
    /// The turntable period drifts slowly over the run (not a step).
    RateDrift,
    /// Time missing inside the run.
    TimeGap,
    /// The pulse counter restarted (or was misread).
    CounterRestart,
    /// The time column disagrees with the periods on many rows.
    TimeColumn,
    /// Too many rows are defective.
    TooManyDefects,
    /// The run's columns cannot be screened (lengths differ, no values).
    Unscreenable,
    /// Rows repeat the row before them far more often than chance: rows
    /// written twice (dropped).
    DuplicateRows,
    /// Two runs pasted one after the other: the time stamps restart, or the
    /// output rate jumps back as when the warm-up starts again.
    ConcatenatedRuns,
    /// A turntable faster than 1000 deg/s (period under 0.36 s): the
    /// period or time column may be in another unit.
    FastTurntable,
    /// The rows are in reverse order (an export sorted newest first): the
    /// time stamps fall by one period from row to row.
    ReversedRows,
    /// The rows are out of time order (shuffled, or sorted by another
    /// column): the time stamps fall on many rows, not back to the start.
    UnorderedRows,
    /// The rate column rises (or falls) on nearly every row: an angle
    /// summed over the run, not a rate.
    CumulativeRate,
}

/// A finding about the run as a whole.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunFinding {
    pub kind: RunIssue,
    /// The file line where it happens, when it is at one line.
    pub line: Option<u64>,
    /// Whether the run is rejected because of it.
    pub fatal: bool,
    pub detail: String,
}

/// Which rates the spike test used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "source")]
pub enum RateBasis {
    /// Eq. (4) with the given (or file's) K_n.
    Kn { kn_pulse_per_arcsec: f64 },
    /// Eq. (4) with K̂ = median(N)/1 296 000 (no K_n known).
    EstimatedKn { kn_pulse_per_arcsec: f64 },
    /// The file's rates.
    FileRates,
}

/// Figures of the screening.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScreenSummary {
    pub rows_in: usize,
    pub rows_out: usize,
    /// Rows split in two (each gives two rows).
    pub split: usize,
    /// Pairs of rows merged into one.
    pub merged: usize,
    /// Rows not used.
    pub excluded: usize,
    /// Rows kept but reported.
    pub flagged: usize,
    pub median_period_s: f64,
    pub median_count: Option<f64>,
    pub rate_basis: RateBasis,
    /// Robust standard deviation of the rate about its running median (deg/h).
    pub rate_sigma_deg_h: f64,
    /// Spike threshold k·σ (deg/h).
    pub spike_threshold_deg_h: f64,
    /// Time the time axis loses to excluded rows and closed gaps (s).
    pub closed_time_s: f64,
}

/// The outcome of [`screen`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Screening<'a> {
    /// The cleaned run: analyse this one. The input itself (borrowed, not
    /// copied) when no row changed, or when rejected.
    pub run: Cow<'a, Run>,
    /// The notes the run is analysed with when no row changed but the
    /// screening noted something (the input's notes, then its own): the
    /// input is not copied to carry them.
    pub notes: Option<Vec<String>>,
    /// For each row of `run`, the 0-based row of the input it came from
    /// (split rows appear twice, merged rows name the first); `None` when
    /// row k is input row k (see [`Screening::source_row`]).
    source_rows: Option<Vec<usize>>,
    /// Every row touched, in file order.
    pub rows: Vec<RowFinding>,
    pub findings: Vec<RunFinding>,
    /// `Some` when the run must not be analysed; the first fatal finding.
    pub rejection: Option<Error>,
    pub summary: ScreenSummary,
}

impl Screening<'_> {
    /// The notes the cleaned run is analysed with: the run's own, then the
    /// screening's.
    pub fn notes(&self) -> &[String] {
        self.notes.as_deref().unwrap_or(&self.run.notes)
    }

    /// The 0-based input row that row `k` of the cleaned run came from.
    pub fn source_row(&self, k: usize) -> usize {
        self.source_rows.as_ref().map_or(k, |rows| rows[k])
    }

    /// Whether the cleaned run may be analysed.
    pub fn is_usable(&self) -> bool {
        self.rejection.is_none()
    }

    /// The cleaned run, or why there is none.
    pub fn usable_run(&self) -> Result<&Run, Error> {
        match &self.rejection {
            Some(e) => Err(e.clone()),
            None => Ok(self.run.as_ref()),
        }
    }

    /// The rows the analysis does not use, with why.
    pub fn rows_not_used(&self) -> impl Iterator<Item = &RowFinding> {
        self.rows.iter().filter(|f| f.action == RowAction::Excluded)
    }
}

/// The defect screening of a run: every row not used as read, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScreeningReport {
    pub rows: Vec<RowFinding>,
    pub findings: Vec<RunFinding>,
    pub summary: ScreenSummary,
}

/// How a row goes into the cleaned run.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Plan {
    Keep,
    Split,
    Exclude,
    MergeNext,
    Consumed,
}

/// The classification of a row by its period and count ratios (one byte a
/// row: the revolutions a multi-revolution row holds are
/// `statistics::revolutions_in` of its period).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Class {
    Normal,
    Invalid,
    Duplicate,
    Multi,
    CounterReset,
    Gap,
    Partial,
    PeriodOutlier,
}

impl Class {
    /// Whether the row's values can be used at all (not invalid, not a row
    /// written twice).
    fn is_usable(self) -> bool {
        !matches!(self, Class::Invalid | Class::Duplicate)
    }

    /// The row's plan before the detectors that follow its class: kept
    /// when its values can be used.
    fn first_plan(self) -> Plan {
        if self.is_usable() {
            Plan::Keep
        } else {
            Plan::Exclude
        }
    }
}

/// Where the findings go, in the order the detectors make them.
struct Finder<'a> {
    run: &'a Run,
    rows: Vec<RowFinding>,
    findings: Vec<RunFinding>,
}

impl<'a> Finder<'a> {
    fn new(run: &'a Run) -> Self {
        Finder {
            run,
            rows: Vec::new(),
            findings: Vec::new(),
        }
    }

    fn line(&self, k: usize) -> u64 {
        self.run.line.line(k)
    }

    fn row(&mut self, k: usize, kind: DefectKind, action: RowAction, detail: String) {
        let line = self.line(k);
        self.rows.push(RowFinding {
            line,
            row: k,
            kind,
            action,
            detail: format!("line {line}: {detail}"),
        });
    }

    fn run_finding(&mut self, kind: RunIssue, row: Option<usize>, fatal: bool, detail: String) {
        let line = row.map(|k| self.line(k));
        self.findings.push(RunFinding {
            kind,
            line,
            fatal,
            detail,
        });
    }

    fn flagged(&self) -> usize {
        self.rows
            .iter()
            .filter(|r| r.action == RowAction::Flagged)
            .count()
    }
}

/// Screens a run for defects (see the module documentation for the rules).
///
/// `kn` is the user's K_n (pulse/arcsec); without it the file's, and without
/// that an estimate from the counts (only the spread of the rates matters
/// here). Never panics, whatever the run holds.
pub fn screen<'a>(run: &'a Run, kn: Option<f64>, options: &ScreenOptions) -> Screening<'a> {
    let mut f = Finder::new(run);
    let cols = match Columns::of(run) {
        Ok(cols) => cols,
        Err(detail) => return unscreenable(f, detail, RateBasis::FileRates),
    };
    let mut class = invalid_values(&cols, &mut f);
    rows_written_twice(&cols, &mut class, &mut f);
    let usable = UsableRows::of(&class);
    let scale = match Scale::of(&cols, &class, &usable, kn) {
        Ok(scale) => scale,
        Err(basis) => {
            let detail = "no row has a usable period and count; expected one row per revolution";
            return unscreenable(f, detail.to_string(), basis);
        }
    };
    let cx = Context::new(cols, scale, options);
    cumulative_rate(&cx, &mut f);
    if let Some(rejection) = turntable_rate(&cx, &usable, &mut f) {
        let summary = ScreenSummary {
            median_period_s: cx.t_med,
            median_count: cx.n_med,
            ..ScreenSummary::unscreened(cx.n, cx.basis)
        };
        return rejected(f, Some(rejection), summary);
    }
    classify_rows(&cx, &mut class);
    let mut plan: Vec<Plan> = class.iter().map(|c| c.first_plan()).collect();
    extra_triggers(&cx, &class, &mut plan, &mut f);
    let mut gaps = unusual_rows(&cx, &class, &mut plan, &mut f);
    let spikes = spikes(&cx, &class, &mut plan, &mut f);
    let rate_jump = rate_jump(&cx, &spikes, &plan);
    missed_triggers(&cx, &class, &spikes, &mut plan, &mut f);
    let time_restart = time_column(&cx, &class, &mut gaps, &mut f);
    if let (Some((k, jump)), false) = (rate_jump, time_restart) {
        rate_restart_finding(k, &jump, &mut f);
    }
    gap_policy(&cx, &gaps, &mut f);
    let cleaned = cleaned_run(&cx, &class, &plan, &gaps);
    defect_budget(&cx, &class, &plan, &cleaned, &mut f);
    summarise(cx, spikes, cleaned, f)
}

impl ScreenSummary {
    /// The summary of a run screened no further than its scale.
    fn unscreened(n: usize, basis: RateBasis) -> Self {
        ScreenSummary {
            rows_in: n,
            rows_out: n,
            split: 0,
            merged: 0,
            excluded: 0,
            flagged: 0,
            median_period_s: f64::NAN,
            median_count: None,
            rate_basis: basis,
            rate_sigma_deg_h: f64::NAN,
            spike_threshold_deg_h: f64::NAN,
            closed_time_s: 0.0,
        }
    }
}

/// The screening of a run rejected before its rows were planned.
fn rejected<'a>(f: Finder<'a>, rejection: Option<Error>, summary: ScreenSummary) -> Screening<'a> {
    Screening {
        run: Cow::Borrowed(f.run),
        notes: None,
        source_rows: None,
        rows: f.rows,
        findings: f.findings,
        rejection,
        summary,
    }
}

/// The screening of a run whose columns cannot be screened: `detail` says why.
fn unscreenable(mut f: Finder<'_>, detail: String, basis: RateBasis) -> Screening<'_> {
    let rejection = Error::file(ErrorKind::Defects, f.run.name.as_str(), detail.clone());
    f.run_finding(RunIssue::Unscreenable, None, true, detail);
    let n = f.run.len();
    rejected(f, Some(rejection), ScreenSummary::unscreened(n, basis))
}

/// The screening's notes for the cleaned run: what it did, the K_n it
/// assumed, the first rows it touched and its run findings.
fn screening_notes(
    cx: &Context,
    spikes: &Spikes,
    cleaned: &Cleaned,
    rows_out: usize,
    f: &Finder,
) -> Vec<String> {
    let mut notes = Vec::new();
    let Cleaned {
        split,
        merged,
        excluded,
        dropped_duplicates,
        closed_s,
        ..
    } = *cleaned;
    let mut note = format!(
        "screening: {} rows in, {rows_out} used: {split} missed trigger(s) split in two, {merged} extra trigger(s) merged, {excluded} row(s) excluded{}, {} flagged (spike threshold {} deg/h)",
        cx.n,
        if dropped_duplicates > 0 {
            format!(" ({dropped_duplicates} of them rows written twice)")
        } else {
            String::new()
        },
        f.flagged(),
        format::sig(spikes.threshold, 3)
    );
    if closed_s > 0.0 {
        note.push_str(&format!(
            "; the time axis closes up {} s where rows are excluded or missing",
            format::sig(closed_s, 4)
        ));
    }
    notes.push(note);
    if let RateBasis::EstimatedKn {
        kn_pulse_per_arcsec,
    } = cx.basis
    {
        notes.push(format!(
            "screening: no K_n known, rates for the spike test use K = median count/1296000 = {} pulse/arcsec",
            format::sig(kn_pulse_per_arcsec, 11)
        ));
    }
    const SHOWN: usize = 20;
    for r in f.rows.iter().take(SHOWN) {
        notes.push(format!("screening: {}", r.detail));
    }
    if f.rows.len() > SHOWN {
        notes.push(format!(
            "screening: … and {} more rows (see the screening findings)",
            f.rows.len() - SHOWN
        ));
    }
    for r in &f.findings {
        if r.kind != RunIssue::CounterRestart {
            notes.push(format!("screening: {}", r.detail));
        }
    }
    notes
}

/// The outcome: the cleaned run (or the input), its notes, the findings and
/// the first fatal one as the rejection.
fn summarise<'a>(
    cx: Context<'a>,
    spikes: Spikes,
    mut cleaned: Cleaned,
    mut f: Finder<'a>,
) -> Screening<'a> {
    let (run, n) = (cx.run, cx.n);
    f.rows.sort_by_key(|r| r.row);
    let rows_out = if cleaned.unchanged {
        n
    } else {
        cleaned.run.len()
    };
    let flagged = f.flagged();
    // The input's notes, then the screening's.
    let mut notes = std::mem::take(&mut cleaned.run.notes);
    if !f.rows.is_empty() || !f.findings.is_empty() {
        notes.extend(screening_notes(&cx, &spikes, &cleaned, rows_out, &f));
    }
    let rejection = f.findings.iter().find(|r| r.fatal).map(|r| match r.line {
        Some(line) => line_error(run.name.as_str(), line, &r.detail),
        None => Error::file(ErrorKind::Defects, run.name.as_str(), r.detail.clone()),
    });
    let noted = notes.len() > run.notes.len();
    let (run_out, notes, source_rows) = if rejection.is_some() || (cleaned.unchanged && !noted) {
        (Cow::Borrowed(run), None, None)
    } else if cleaned.unchanged {
        (Cow::Borrowed(run), Some(notes), None)
    } else {
        cleaned.run.notes = notes;
        (Cow::Owned(cleaned.run), None, Some(cleaned.source_row))
    };
    Screening {
        notes,
        summary: ScreenSummary {
            rows_in: n,
            rows_out,
            split: cleaned.split,
            merged: cleaned.merged,
            excluded: cleaned.excluded,
            flagged,
            median_period_s: cx.t_med,
            median_count: cx.n_med,
            rate_basis: cx.basis,
            rate_sigma_deg_h: spikes.sigma,
            spike_threshold_deg_h: spikes.threshold,
            closed_time_s: cleaned.closed_s,
        },
        run: run_out,
        source_rows,
        rows: f.rows,
        findings: f.findings,
        rejection,
    }
}

/// Below this period (s) the turntable turns faster than 1000 deg/s: warned.
pub const FAST_PERIOD_S: f64 = 0.36;

/// The smallest relative period step reported (when significant): on the
/// paper-like run a step of 1e-5 at mid-run moves ΔSFC1 by 0.03 standard
/// errors, 1e-4 by 0.3 and 1e-3 by 3 (measured; docs in the module).
pub const SMALL_STEP_RELATIVE: f64 = 1e-5;

/// Threshold of `statistics::rate_restart`, in robust standard deviations.
/// Clean paper-like runs reach 4.5 (8 seeds), two of them pasted 10–16.
pub const RESTART_Z: f64 = 8.0;

/// An error at `line` whose detail already starts "line N: " (for the
/// report's list): without the repeat, since Error's Display names the line.
fn line_error(name: &str, line: u64, detail: &str) -> Error {
    let detail = detail
        .strip_prefix(&format!("line {line}: "))
        .unwrap_or(detail);
    Error::at_line(ErrorKind::Defects, name, line, detail)
}

#[cfg(test)]
mod tests {
    use super::statistics::{
        local_median, rate_steps, running_medians, running_medians_into, split_count, RowList,
    };
    use super::*;
    use crate::ingest::RunForm;
    use crate::units::ARCSEC_PER_REV;

    fn run_of(period: Vec<f64>, count: Vec<f64>) -> Run {
        let n = period.len();
        Run {
            name: "t.csv".into(),
            form: RunForm::CountPeriod,
            period_s: period,
            count: Some(count),
            rate_deg_h: None,
            file_time_s: None,
            line: (0..n as u64).map(|k| k + 2).collect(),
            kn_from_file: Some(2.1442501069),
            latitude_from_file: None,
            comment_errors: Vec::new(),
            counts_negated: false,
            temperature: None,
            notes: vec![],
        }
    }

    /// Counts with a few pulses of deterministic noise.
    fn clean(n: usize) -> Run {
        let kn = 2.1442501069;
        let nominal = (kn * ARCSEC_PER_REV).round() + 23.0;
        let count = (0..n)
            .map(|k| nominal + ((k * 7919) % 5) as f64 - 2.0)
            .collect();
        let period = (0..n)
            .map(|k| 1.4794 + 1e-6 * ((k * 104729) % 7) as f64)
            .collect();
        run_of(period, count)
    }

    #[test]
    fn running_medians_are_the_local_medians() {
        let mut state = 7u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as f64 / (1u64 << 31) as f64
        };
        // Across blocks of calls too (crate::passes).
        let block = crate::passes::ROWS_PER_CALL;
        for len in [
            1usize,
            2,
            3,
            5,
            16,
            31,
            32,
            33,
            200,
            block + 5,
            2 * block + 77,
        ] {
            for half in [2usize, 3, 15] {
                // Ties and signed zeros too: rates of whole pulses repeat.
                let rates: Vec<f64> = (0..len)
                    .map(|_| match (next() * 4.0) as u32 {
                        0 => 0.0,
                        1 => -0.0,
                        _ => (next() * 8.0).round() - 4.0,
                    })
                    .collect();
                let npos = RowList::Some((0..len).map(|j| 3 * j + 1).collect());
                let mut buf = Vec::new();
                let slow: Vec<u64> = (0..npos.len())
                    .map(|j| local_median(&npos, &rates[..], npos.get(j), half, &mut buf).to_bits())
                    .collect();
                let fast: Vec<u64> = running_medians(&rates[..], half)
                    .iter()
                    .map(|v| v.to_bits())
                    .collect();
                assert_eq!(fast, slow, "len {len} half {half}");
                // In parts, as long runs are computed.
                let cut = len / 3;
                let mut parts = vec![0.0; len];
                let (a, b) = parts.split_at_mut(cut);
                running_medians_into(&rates[..], half, 0, a);
                running_medians_into(&rates[..], half, cut, b);
                let parts: Vec<u64> = parts.iter().map(|v| v.to_bits()).collect();
                assert_eq!(parts, slow, "len {len} half {half} in parts");
            }
        }
    }

    #[test]
    fn split_count_is_whole() {
        assert_eq!(split_count(5_558_461.0), (2_779_230.0, 2_779_231.0));
        assert_eq!(split_count(10.0), (5.0, 5.0));
    }

    #[test]
    fn clean_run_has_no_findings() {
        let run = clean(500);
        let s = screen(&run, None, &ScreenOptions::default());
        assert!(s.rows.is_empty(), "{:?}", s.rows);
        assert!(s.findings.is_empty(), "{:?}", s.findings);
        assert!(s.is_usable());
        assert_eq!(*s.run, clean(500));
    }

    #[test]
    fn missed_trigger_is_split_and_spike_pair_excluded() {
        let mut run = clean(300);
        let c = run.count.as_mut().unwrap();
        c[100] += c[101];
        c.remove(101);
        run.period_s[100] += run.period_s[101];
        run.period_s.remove(101);
        run.line.pop();
        c[200] += 60.0;
        c[201] -= 60.0;
        let s = screen(&run, None, &ScreenOptions::default());
        let kinds: Vec<_> = s.rows.iter().map(|r| (r.row, r.kind, r.action)).collect();
        assert_eq!(
            kinds,
            vec![
                (100, DefectKind::MissedTrigger, RowAction::SplitInTwo),
                (200, DefectKind::Spike, RowAction::Excluded),
                (201, DefectKind::Spike, RowAction::Excluded),
            ]
        );
        assert!(
            s.rows[1].detail.contains("opposite pair"),
            "{}",
            s.rows[1].detail
        );
        assert_eq!(s.run.len(), 299 + 1 - 2);
        assert_eq!(s.source_row(100), 100);
        assert_eq!(s.source_row(101), 100);
        assert_eq!(s.run.line.line(100), s.run.line.line(101));
    }

    #[test]
    fn extra_trigger_is_merged() {
        let mut run = clean(200);
        let c = run.count.as_mut().unwrap();
        let (c0, t0) = (c[50], run.period_s[50]);
        c[50] = (0.4 * c0).round();
        c.insert(51, c0 - (0.4 * c0).round());
        run.period_s[50] = 0.4 * t0;
        run.period_s.insert(51, 0.6 * t0);
        run.line.push(1000);
        let s = screen(&run, None, &ScreenOptions::default());
        assert_eq!(s.rows.len(), 1, "{:?}", s.rows);
        assert_eq!(s.rows[0].action, RowAction::MergedWithNext);
        assert_eq!(s.run.len(), 200);
        assert_eq!(s.run.count.as_ref().unwrap()[50], c0);
    }

    #[test]
    fn hostile_values_do_not_panic() {
        for run in [
            run_of(vec![], vec![]),
            run_of(vec![1.0], vec![f64::NAN]),
            run_of(vec![f64::INFINITY, -1.0, 0.0], vec![1.0, 2.0, 3.0]),
            run_of(vec![1.0; 3], vec![-5.0, 0.0, 1e300]),
            run_of(vec![1.0; 5], vec![7.0; 4]),
        ] {
            let s = screen(&run, Some(f64::NAN), &ScreenOptions::default());
            // Either refused with a reason, or a cleaned run of valid rows
            // that the summary accounts for.
            match &s.rejection {
                Some(e) => assert!(!e.expected.is_empty()),
                None => {
                    assert_eq!(s.summary.rows_out, s.run.len(), "{:?}", s.summary);
                    assert!(s.run.period_s.iter().all(|p| p.is_finite() && *p > 0.0));
                }
            }
        }
    }

    #[test]
    fn rate_step_is_placed() {
        let mut p: Vec<f64> = (0..1000)
            .map(|k| 1.48 + 1e-6 * ((k * 31) % 5) as f64)
            .collect();
        for v in p.iter_mut().skip(613) {
            *v *= 1.01;
        }
        let (steps, _, _) = rate_steps(&p, 1e-3, 1.48);
        assert_eq!(steps.len(), 1);
        assert_eq!(steps[0].at, 613);
    }
}
