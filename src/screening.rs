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

use crate::error::{Error, ErrorKind};
use crate::format;
use crate::ingest::{RowLines, Run, RunForm, Temperatures};
use crate::passes::{for_each_block, for_each_row, rows_where};
use crate::stats::{median, median_of, median_of_mapped};
use crate::units::ARCSEC_PER_REV;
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
/// row: a multi-revolution row's count is [`revolutions_in`] it).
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

/// The columns the screening reads, one value per row each.
struct Columns<'a> {
    run: &'a Run,
    n: usize,
    period: &'a [f64],
    /// The pulse counts, when the rates are made from them.
    counts: Option<&'a [f64]>,
    /// The file's rates, when there are no counts to make them from.
    file_rates: Option<&'a [f64]>,
    /// The counts, or else the file's rates.
    values: &'a [f64],
    /// The time column, when it has a stamp for every row.
    file_time: Option<&'a [f64]>,
}

impl<'a> Columns<'a> {
    /// The run's columns, or why it cannot be screened.
    fn of(run: &'a Run) -> Result<Self, String> {
        let n = run.len();
        let counts: Option<&[f64]> = match (run.form, &run.count, &run.rate_deg_h) {
            (RunForm::TimeRate, _, Some(_)) => None,
            (_, Some(c), _) => Some(c.as_slice()),
            _ => None,
        };
        let file_rates = if counts.is_none() {
            run.rate_deg_h.as_deref()
        } else {
            None
        };
        if n == 0 {
            return Err("the run has no revolutions".to_string());
        }
        let values: &[f64] = match (counts, file_rates) {
            (Some(c), _) => c,
            (None, Some(r)) => r,
            (None, None) => return Err("the run has neither counts nor rates".to_string()),
        };
        if values.len() != n {
            return Err(format!(
                "the run has {n} periods but {} {}; every row needs both",
                values.len(),
                if counts.is_some() { "counts" } else { "rates" }
            ));
        }
        Ok(Columns {
            run,
            n,
            period: &run.period_s,
            counts,
            file_rates,
            values,
            file_time: run.file_time_s.as_deref().filter(|t| t.len() == n),
        })
    }

    /// What the value column holds, in words.
    fn value_name(&self) -> &'static str {
        if self.counts.is_some() {
            "count"
        } else {
            "rate"
        }
    }
}

/// The rows whose values can be used (see [`Class::is_usable`]): every row,
/// as a rule, so the list of them is only kept when some are not.
struct UsableRows(Option<Vec<usize>>);

impl UsableRows {
    fn of(class: &[Class]) -> Self {
        let some_not = class.iter().any(|c| !c.is_usable());
        UsableRows(some_not.then(|| (0..class.len()).filter(|&k| class[k].is_usable()).collect()))
    }

    fn len(&self, n: usize) -> usize {
        self.0.as_ref().map_or(n, Vec::len)
    }

    /// The row of entry `i`.
    fn row(&self, i: usize) -> usize {
        self.0.as_ref().map_or(i, |v| v[i])
    }
}

/// The run's scale: its median period and count and the K_n of the rates.
struct Scale {
    median_period_s: f64,
    median_count: Option<f64>,
    basis: RateBasis,
    /// The K_n of `basis` (NaN for file rates).
    kn_used: f64,
}

impl Scale {
    /// The medians of the usable rows, or the rate basis alone when there
    /// are none to take them from.
    fn of(
        cols: &Columns,
        class: &[Class],
        usable: &UsableRows,
        kn: Option<f64>,
    ) -> Result<Scale, RateBasis> {
        let (period, counts, n) = (cols.period, cols.counts, cols.n);
        let is_usable = |k: &usize| class[*k].is_usable();
        // Every row usable and every count positive, as a rule: medians of
        // the columns themselves.
        let (t_med, n_med) = match usable.0 {
            None => (
                median_of_mapped(period, |v| v),
                counts.map(|c| median_of_mapped(&kept(c, |v| v > 0.0), |v| v)),
            ),
            Some(_) => (
                median_of((0..n).filter(is_usable).map(|k| period[k])),
                counts.map(|c| {
                    median_of((0..n).filter(is_usable).map(|k| c[k]).filter(|&v| v > 0.0))
                }),
            ),
        };
        let basis = match counts {
            None => RateBasis::FileRates,
            Some(_) => match kn.or(cols.run.kn_from_file) {
                Some(k) if k.is_finite() && k > 0.0 => RateBasis::Kn {
                    kn_pulse_per_arcsec: k,
                },
                _ => RateBasis::EstimatedKn {
                    kn_pulse_per_arcsec: n_med.unwrap_or(f64::NAN) / ARCSEC_PER_REV,
                },
            },
        };
        if !(t_med.is_finite() && t_med > 0.0) || n_med.is_some_and(|m| !(m.is_finite() && m > 0.0))
        {
            return Err(basis);
        }
        let kn_used = match basis {
            RateBasis::Kn {
                kn_pulse_per_arcsec,
            }
            | RateBasis::EstimatedKn {
                kn_pulse_per_arcsec,
            } => kn_pulse_per_arcsec,
            RateBasis::FileRates => f64::NAN,
        };
        Ok(Scale {
            median_period_s: t_med,
            median_count: n_med,
            basis,
            kn_used,
        })
    }
}

/// What the detectors after the scale read: the columns, the scale and the
/// options made sane.
struct Context<'a> {
    cols: Columns<'a>,
    t_med: f64,
    n_med: Option<f64>,
    basis: RateBasis,
    kn_used: f64,
    options: ScreenOptions,
    /// The spike threshold k, in robust standard deviations.
    spike_k: f64,
    /// How near a whole number of revolutions a ratio must be (relative).
    tol: f64,
    /// The medians in words, for the findings that quote them.
    med_text: String,
}

impl<'a> std::ops::Deref for Context<'a> {
    type Target = Columns<'a>;
    fn deref(&self) -> &Columns<'a> {
        &self.cols
    }
}

impl<'a> Context<'a> {
    fn new(cols: Columns<'a>, scale: Scale, options: &ScreenOptions) -> Self {
        let defaults = ScreenOptions::default();
        let spike_k =
            if options.spike_threshold_mad.is_finite() && options.spike_threshold_mad > 0.0 {
                options.spike_threshold_mad
            } else {
                defaults.spike_threshold_mad
            };
        let tol = if options.ratio_tolerance.is_finite() && options.ratio_tolerance > 0.0 {
            options.ratio_tolerance.min(0.25)
        } else {
            defaults.ratio_tolerance
        };
        let t_med = scale.median_period_s;
        let med_text = match scale.median_count {
            Some(nm) => format!(
                "median period {} s, median count {}",
                format::seconds(t_med),
                format::count(nm)
            ),
            None => format!("median period {} s", format::seconds(t_med)),
        };
        Context {
            cols,
            t_med,
            n_med: scale.median_count,
            basis: scale.basis,
            kn_used: scale.kn_used,
            options: *options,
            spike_k,
            tol,
            med_text,
        }
    }

    /// Rate of row `k` holding `m` revolutions (deg/h, Eq. 4 per revolution).
    fn rate_of(&self, k: usize, m: f64) -> f64 {
        match self.counts {
            Some(c) => (c[k] - m * self.kn_used * ARCSEC_PER_REV) / (self.kn_used * self.period[k]),
            None => self.values[k],
        }
    }

    /// The one-revolution rates of `rows`, made where they are read (the
    /// same bits each time), not stored beside the run.
    fn rates_of<'b>(&'b self, rows: &'b RowList) -> RatesOf<impl Fn(usize) -> f64 + Sync + 'b> {
        RatesOf {
            len: rows.len(),
            rate: move |j: usize| self.rate_of(rows.get(j), 1.0),
        }
    }

    /// Whether ratio `x` is within the tolerance of `target`.
    fn near(&self, x: f64, target: f64) -> bool {
        (x / target - 1.0).abs() <= self.tol
    }

    /// The whole number ≥ 2 of periods that `r` is near, if any; rounded
    /// only off the common path (in wasm `round` is a call).
    fn multiple_of(&self, r: f64) -> Option<f64> {
        Some(r.round()).filter(|&m| m >= 2.0 && self.near(r, m))
    }

    /// Row `k`'s value in words ("count N" or "rate R deg/h").
    fn count_text(&self, k: usize) -> String {
        match self.counts {
            Some(c) => format!("count {}", format::count(c[k])),
            None => format!("rate {} deg/h", format::sig(self.values[k], 6)),
        }
    }
}

/// Time missing before a row: found in the periods or in the time stamps.
struct Gap {
    row: usize,
    missing_s: f64,
    /// Where it shows, in words.
    what: String,
}

/// What the spike test found the rates' noise to be, for the tests after it.
struct Spikes {
    /// The normal rows kept before the test (the rows of its rates).
    normal: RowList,
    /// Half the running median's window.
    half: usize,
    sigma: f64,
    threshold: f64,
    /// The threshold in words.
    threshold_text: String,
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
    let mut plan: Vec<Plan> = class
        .iter()
        .map(|c| {
            if c.is_usable() {
                Plan::Keep
            } else {
                Plan::Exclude
            }
        })
        .collect();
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

/// Values that cannot be used at all: excluded.
fn invalid_values(cols: &Columns, f: &mut Finder) -> Vec<Class> {
    let mut class = vec![Class::Normal; cols.n];
    for_each_row(0..cols.n, |k| {
        let t = cols.period[k];
        let v = cols.values[k];
        if !(t.is_finite() && t > 0.0) {
            class[k] = Class::Invalid;
            f.row(
                k,
                DefectKind::Invalid,
                RowAction::Excluded,
                format!("period {t} s is not a positive number: excluded"),
            );
        } else if !v.is_finite() {
            class[k] = Class::Invalid;
            f.row(
                k,
                DefectKind::Invalid,
                RowAction::Excluded,
                format!("{} {v} is not a number: excluded", cols.value_name()),
            );
        }
    });
    class
}

/// Rows written twice (see `duplicate_rows`): dropped, reported. Only where
/// the periods are a column of their own: periods from time stamps make a
/// repeated row a zero period, which reading refuses.
fn rows_written_twice(cols: &Columns, class: &mut [Class], f: &mut Finder) {
    if cols.run.form != RunForm::CountPeriod {
        return;
    }
    let Some(dups) = duplicate_rows(cols.period, cols.values, class) else {
        return;
    };
    let (n, period, values, what) = (cols.n, cols.period, cols.values, cols.value_name());
    for &k in &dups {
        class[k] = Class::Duplicate;
        let prev = f.line(k - 1);
        f.row(
            k,
            DefectKind::Duplicate,
            RowAction::Excluded,
            format!(
                "period {} s and {what} {} repeat line {prev} exactly: the row is written twice; dropped (it is not a revolution of its own)",
                format::seconds(period[k]),
                match cols.counts {
                    Some(_) => format::count(values[k]),
                    None => format::sig(values[k], 9),
                }
            ),
        );
    }
    let (k0, d) = (dups[0], dups.len());
    let pattern = if 2 * d + 2 >= n {
        "every row is written twice".to_string()
    } else {
        format!("{d} of {n} rows repeat the row before them")
    };
    f.run_finding(
        RunIssue::DuplicateRows,
        Some(k0),
        false,
        format!(
            "line {}: {pattern} (period and {what} identical to the previous row, from line {} on), far more often than chance (rows 2 apart agree on {} rows): rows written twice by the acquisition or the export; the {d} repeated rows are dropped, which would otherwise add revolutions that never happened (each doubles the weight of its neighbour and stretches the time axis, e.g. doubling 1/α for a fully doubled file); check the export",
            f.line(k0),
            f.line(k0),
            lag_matches(period, values, 2)
        ),
    );
}

/// A "rate" column that rises (or falls) on nearly every row, by steps that
/// do not shrink, from about one step's worth, is an angle summed over the
/// run, not a rate: a measured output rate scatters up and down from
/// revolution to revolution (its noise dwarfs the drift between
/// neighbours), and a noise-free one (a simulation) settles or ramps from
/// far above its step. Refused.
fn cumulative_rate(cols: &Columns, f: &mut Finder) {
    let n = cols.n;
    let Some(r) = cols.file_rates.filter(|r| r.len() == n && n > 20) else {
        return;
    };
    let rising = (1..n).filter(|&k| r[k] > r[k - 1]).count();
    let falling = (1..n).filter(|&k| r[k] < r[k - 1]).count();
    let monotone = rising.max(falling);
    let summed = monotone * 100 >= 98 * (n - 1) && {
        let tenth = ((n - 1) / 10).max(1);
        let step_median = |rows: std::ops::Range<usize>| {
            median(&mut rows.map(|k| (r[k] - r[k - 1]).abs()).collect::<Vec<f64>>())
        };
        let (early, late, all) = (
            step_median(1..1 + tenth),
            step_median(n - tenth..n),
            step_median(1..n),
        );
        late > early / 3.0 && late < 3.0 * early && r[0].abs() <= 10.0 * all
    };
    if summed {
        let last = n - 1;
        f.run_finding(
            RunIssue::CumulativeRate,
            Some(0),
            true,
            format!(
                "the rate column {} on {monotone} of {} rows (from {} at line {} to {} at line {}), like an angle summed over the run, not a rate; expected the output rate (deg/h) of each revolution, which scatters up and down from row to row: give the rate column, or the pulse counts and periods",
                if rising >= falling { "rises" } else { "falls" },
                n - 1,
                format::sig(r[0], 6),
                f.line(0),
                format::sig(r[last], 6),
                f.line(last)
            ),
        );
    }
}

/// The turntable rate: small steps and a fast turntable are warned of, a
/// slow drift noted; a step beyond the tolerance rejects the run, and the
/// error of its first such step is returned (the screening stops there).
fn turntable_rate(cx: &Context, usable: &UsableRows, f: &mut Finder) -> Option<Error> {
    let (n, t_med) = (cx.n, cx.t_med);
    let valid_count = usable.len(n);
    let (steps, small_steps, drift) = if valid_count == n {
        rate_steps(cx.period, cx.options.rate_change_tolerance, t_med)
    } else {
        let valid_periods: Vec<f64> = (0..valid_count).map(|i| cx.period[usable.row(i)]).collect();
        rate_steps(&valid_periods, cx.options.rate_change_tolerance, t_med)
    };
    for s in &small_steps {
        let k = usable.row(s.at);
        let line = f.line(k);
        let rel = s.after_s / s.before_s - 1.0;
        let detail = format!(
            "line {line}: the turntable rate steps: the period is {} s before line {line} and {} s from it on, a change of {:+.4} % ({}× the noise of the period's block medians); below the {} % that rejects a run, but not harmless: on a paper-like run a step of 0.01 % at mid-run moves ΔSFC1 by about 0.3 standard errors and one of 0.1 % by 3 (a step changes the output rate wherever the counts do not follow the period); split the file at line {line} and compare the parts",
            format::seconds(s.before_s),
            format::seconds(s.after_s),
            rel * 100.0,
            format::sig(s.significance, 3),
            format::sig(cx.options.rate_change_tolerance * 100.0, 3),
        );
        f.run_finding(RunIssue::RateChange, Some(k), false, detail);
    }
    if t_med < FAST_PERIOD_S {
        f.run_finding(
            RunIssue::FastTurntable,
            None,
            false,
            format!(
                "the median period {} s is a turntable at {} deg/s, faster than 1000 deg/s: check the unit of the {} column (minutes or milliseconds read as seconds give such rates); the analysis goes on with the periods as read",
                format::seconds(t_med),
                format::sig(360.0 / t_med, 4),
                if cx.run.form == RunForm::CountPeriod { "period" } else { "time" }
            ),
        );
    }
    if !steps.is_empty() {
        let mut first: Option<Error> = None;
        for s in &steps {
            let k = usable.row(s.at);
            let line = f.line(k);
            let detail = format!(
                "line {line}: the turntable rate changes: the period is {} s ({} deg/s) before line {line} and {} s ({} deg/s) from it on, a change of {:+.3} %; the analysis assumes one turntable rate (one Ω_r, and K_n errors cancel through Ω_m only at one rate), so this run is not analysed as one: split the file at line {line} and analyse the parts separately",
                format::seconds(s.before_s),
                format::sig(360.0 / s.before_s, 6),
                format::seconds(s.after_s),
                format::sig(360.0 / s.after_s, 6),
                (s.after_s / s.before_s - 1.0) * 100.0
            );
            f.run_finding(RunIssue::RateChange, Some(k), true, detail.clone());
            first.get_or_insert_with(|| line_error(cx.run.name.as_str(), line, &detail));
        }
        return first;
    }
    if let Some(d) = drift {
        let (k0, k1) = (usable.row(0), usable.row(valid_count - 1));
        let detail = format!(
            "the turntable period drifts from {} s at the start (line {}) to {} s at the end (line {}), {:+.3} %, without a step; Ω_r is taken as one number, so small K_n errors no longer cancel exactly",
            format::seconds(d.0),
            f.line(k0),
            format::seconds(d.1),
            f.line(k1),
            (d.1 / d.0 - 1.0) * 100.0
        );
        f.run_finding(RunIssue::RateDrift, None, false, detail);
    }
    None
}

/// The usable rows by their period and count ratios (the rules of the
/// module documentation's table).
fn classify_rows(cx: &Context, class: &mut [Class]) {
    let (period, t_med) = (cx.period, cx.t_med);
    for_each_row(0..cx.n, |k| {
        if !class[k].is_usable() {
            return;
        }
        let r = period[k] / t_med;
        class[k] = match (cx.counts, cx.n_med) {
            (Some(c), Some(nm)) => {
                let cr = c[k] / nm;
                if c[k] <= 0.0 {
                    Class::CounterReset
                } else if cx.near(r, 1.0) && cx.near(cr, 1.0) {
                    Class::Normal
                } else if cx.multiple_of(r).is_some_and(|m| cx.near(cr, m)) {
                    Class::Multi
                } else if cx.near(r, 1.0) && !(0.5..=1.5).contains(&cr) {
                    Class::CounterReset
                } else if cx.near(r, 1.0) {
                    // A count far off but not absurd: the spike test decides.
                    Class::Normal
                } else if cx.near(cr, 1.0) && r > 1.0 {
                    Class::Gap
                } else if r < 1.0 && cr < 1.0 {
                    Class::Partial
                } else {
                    Class::PeriodOutlier
                }
            }
            _ => {
                if cx.near(r, 1.0) {
                    Class::Normal
                } else if cx
                    .multiple_of(r)
                    .is_some_and(|m| m - 1.0 <= cx.options.max_gap_revolutions)
                {
                    Class::Multi
                } else if r < 1.0 {
                    Class::Partial
                } else {
                    Class::Gap
                }
            }
        };
    });
}

/// Extra triggers: two consecutive partial rows that make one revolution,
/// merged.
fn extra_triggers(cx: &Context, class: &[Class], plan: &mut [Plan], f: &mut Finder) {
    let (period, t_med, counts) = (cx.period, cx.t_med, cx.counts);
    let partial = rows_where(0..cx.n.saturating_sub(1), |k| {
        class[k] == Class::Partial && class[k + 1] == Class::Partial
    });
    let mut next_free = 0;
    for k in partial {
        if k < next_free {
            continue;
        }
        let r = (period[k] + period[k + 1]) / t_med;
        let one = match (counts, cx.n_med) {
            (Some(c), Some(nm)) => cx.near(r, 1.0) && cx.near((c[k] + c[k + 1]) / nm, 1.0),
            _ => cx.near(r, 1.0),
        };
        if !one {
            continue;
        }
        plan[k] = Plan::MergeNext;
        plan[k + 1] = Plan::Consumed;
        let next_line = f.line(k + 1);
        let together = match counts {
            Some(c) => format!(
                "{} s and {} pulses",
                format::seconds(period[k] + period[k + 1]),
                format::count(c[k] + c[k + 1])
            ),
            None => format!("{} s", format::seconds(period[k] + period[k + 1])),
        };
        f.row(
            k,
            DefectKind::ExtraTrigger,
            RowAction::MergedWithNext,
            format!(
                "period {} s, {} and line {next_line}: period {} s, {} are two parts of one revolution ({}); together {together}: an extra trigger, merged into one row",
                format::seconds(period[k]), cx.count_text(k), format::seconds(period[k + 1]), cx.count_text(k + 1), cx.med_text
            ),
        );
        next_free = k + 2;
    }
}

/// Counter resets, partial revolutions, period outliers and gaps in the
/// periods: excluded. Returns the gaps (the time missing before each).
fn unusual_rows(cx: &Context, class: &[Class], plan: &mut [Plan], f: &mut Finder) -> Vec<Gap> {
    let mut gaps = Vec::new();
    let unusual = rows_where(0..cx.n, |k| {
        plan[k] == Plan::Keep && !matches!(class[k], Class::Normal | Class::Multi)
    });
    for k in unusual {
        match class[k] {
            Class::CounterReset => counter_reset(cx, k, f),
            Class::Partial => {
                let detail = partial_text(cx, k);
                f.row(
                    k,
                    DefectKind::PartialRevolution,
                    RowAction::Excluded,
                    detail,
                );
            }
            Class::PeriodOutlier => {
                let detail = period_outlier_text(cx, k);
                f.row(k, DefectKind::PeriodOutlier, RowAction::Excluded, detail);
            }
            Class::Gap => gaps.push(period_gap(cx, k, f)),
            _ => continue,
        }
        plan[k] = Plan::Exclude;
    }
    gaps
}

/// A count that is not positive or far from one revolution's at a normal
/// period: a row finding and a run finding.
fn counter_reset(cx: &Context, k: usize, f: &mut Finder) {
    let c = cx.counts.map(|c| c[k]).unwrap_or(f64::NAN);
    let nm = cx.n_med.unwrap_or(f64::NAN);
    let why = if c <= 0.0 {
        "is not positive".to_string()
    } else {
        format!(
            "is {}× the median {}",
            format::sig(c / nm, 3),
            format::count(nm)
        )
    };
    f.row(
        k,
        DefectKind::CounterReset,
        RowAction::Excluded,
        format!(
            "count {} {why} for a normal period of {} s: the pulse counter restarted or was misread; the row is excluded and the angle continues from the next row",
            format::count(c),
            format::seconds(cx.period[k])
        ),
    );
    let line = f.line(k);
    f.run_finding(
        RunIssue::CounterRestart,
        Some(k),
        false,
        format!(
            "line {line}: the pulse counter restarted or was misread (count {}, median {}); the row is excluded",
            format::count(c),
            format::count(nm)
        ),
    );
}

/// A row of less than one revolution that the next does not complete.
fn partial_text(cx: &Context, k: usize) -> String {
    format!(
            "period {} s ({}× the median) and {} are less than one revolution ({}) and the next row does not complete it: excluded",
            format::seconds(cx.period[k]),
            format::sig(cx.period[k] / cx.t_med, 3),
            cx.count_text(k),
            cx.med_text
        )
}

/// A period that does not agree with the row's count.
fn period_outlier_text(cx: &Context, k: usize) -> String {
    format!(
        "period {} s is {}× the median but {} does not match it ({}): the period or the count is wrong; excluded",
        format::seconds(cx.period[k]),
        format::sig(cx.period[k] / cx.t_med, 3),
        cx.count_text(k),
        cx.med_text
    )
}

/// A period too long for its count: time missing before the row.
fn period_gap(cx: &Context, k: usize, f: &mut Finder) -> Gap {
    let (period, t_med) = (cx.period, cx.t_med);
    let r = period[k] / t_med;
    let missing = period[k] - t_med;
    let what = match cx.counts {
        Some(_) => format!("but {} is one revolution's", cx.count_text(k)),
        None => "and matches no whole number of revolutions".to_string(),
    };
    f.row(
        k,
        DefectKind::Gap,
        RowAction::Excluded,
        format!(
            "period {} s is {}× the median {} s {what}: about {} s ({} revolutions) are missing before this row; excluded",
            format::seconds(period[k]),
            format::sig(r, 3),
            format::seconds(t_med),
            format::sig(missing, 4),
            format::sig(missing / t_med, 3)
        ),
    );
    Gap {
        row: k,
        missing_s: missing,
        what: format!("the period {} s of this row", format::seconds(period[k])),
    }
}

/// Spikes: the rate of each normal row against its running median, in
/// robust standard deviations; isolated spikes and opposite pairs.
fn spikes(cx: &Context, class: &[Class], plan: &mut [Plan], f: &mut Finder) -> Spikes {
    let normal = RowList::of(cx.n, |k| plan[k] == Plan::Keep && class[k] == Class::Normal);
    let half = (cx.options.spike_window / 2).max(2);
    let quantum = match cx.counts {
        Some(_) => 1.0 / (cx.kn_used * cx.t_med),
        None => 0.0,
    };
    let (res, sigma) = {
        let nrate = &cx.rates_of(&normal);
        // Residuals about the running median, in the medians' own buffer;
        // the few messages that quote a median compute it again (same bits).
        let mut res = running_medians(nrate, half);
        for_each_block(0..res.len(), |block| {
            res[block.clone()]
                .iter_mut()
                .zip(block)
                .for_each(|(m, j)| *m = nrate.rate(j) - *m)
        });
        let sigma = robust_sigma(&res, quantum, nrate);
        (res, sigma)
    };
    let threshold = cx.spike_k * sigma;
    let threshold_text = format!(
        "threshold {} × {} = {} deg/h",
        format::sig(cx.spike_k, 3),
        format::sig(sigma, 3),
        format::sig(threshold, 3)
    );
    let spikes = Spikes {
        normal,
        half,
        sigma,
        threshold,
        threshold_text,
    };
    if threshold.is_finite() && spikes.normal.len() >= 3 {
        let test = SpikeTest {
            cx,
            spikes: &spikes,
            res: &res,
        };
        test.mark(plan, f);
    }
    spikes
}

/// The spike test's rows and residuals, while it marks them.
struct SpikeTest<'a, 'c> {
    cx: &'a Context<'c>,
    spikes: &'a Spikes,
    /// Rate minus running median, per entry of `normal` (deg/h).
    res: &'a [f64],
}

impl SpikeTest<'_, '_> {
    fn mark(&self, plan: &mut [Plan], f: &mut Finder) {
        let (normal, res, threshold) = (&self.spikes.normal, self.res, self.spikes.threshold);
        let period = self.cx.period;
        let mut taken = vec![false; normal.len()];
        for j in rows_where(0..normal.len(), |j| res[j].abs() > threshold) {
            if taken[j] {
                continue;
            }
            let k = normal.get(j);
            let e_k = res[j] * period[k];
            // An opposite excess next door that cancels at least half: a pair.
            let mut partner: Option<(usize, f64)> = None;
            for jp in [j.wrapping_sub(1), j + 1] {
                if jp >= normal.len() || taken[jp] || normal.get(jp).abs_diff(k) != 1 {
                    continue;
                }
                let e_p = res[jp] * period[normal.get(jp)];
                let sum = (e_k + e_p).abs();
                if e_p * e_k < 0.0
                    && res[jp].abs() > 0.5 * threshold
                    && sum < 0.5 * e_k.abs()
                    && partner.is_none_or(|(_, s)| sum < s)
                {
                    partner = Some((jp, sum));
                }
            }
            taken[j] = true;
            match partner {
                None => self.isolated(j, plan, f),
                Some((jp, _)) => {
                    taken[jp] = true;
                    self.pair(j, jp, plan, f);
                }
            }
        }
    }

    /// What a spike row becomes: excluded, or flagged and kept.
    fn action(&self) -> (Plan, RowAction, &'static str) {
        if self.cx.options.exclude_spikes {
            (Plan::Exclude, RowAction::Excluded, "excluded")
        } else {
            (
                Plan::Keep,
                RowAction::Flagged,
                "flagged and kept (spike exclusion is off)",
            )
        }
    }

    fn local(&self, j: usize) -> f64 {
        let normal = &self.spikes.normal;
        let rates = self.cx.rates_of(normal);
        local_median(
            normal,
            &rates,
            normal.get(j),
            self.spikes.half,
            &mut Vec::new(),
        )
    }

    fn isolated(&self, j: usize, plan: &mut [Plan], f: &mut Finder) {
        let (cx, res) = (self.cx, self.res);
        let (to, action, verb) = self.action();
        let k = self.spikes.normal.get(j);
        plan[k] = to;
        f.row(
            k,
            DefectKind::Spike,
            action,
            format!(
                "rate {} deg/h is {} deg/h from the running median {} deg/h ({}), {}: an isolated spike ({} arcsec in the angle); {verb}{}",
                format::sig(cx.rate_of(k, 1.0), 6),
                format::signed(res[j]),
                format::sig(self.local(j), 6),
                self.spikes.threshold_text,
                cx.count_text(k),
                format::signed(res[j] * cx.period[k]),
                if cx.options.exclude_spikes { ", so the angle-time curve carries no step from it" } else { "" }
            ),
        );
    }

    fn pair(&self, j: usize, jp: usize, plan: &mut [Plan], f: &mut Finder) {
        let (cx, res, normal, period) = (self.cx, self.res, &self.spikes.normal, self.cx.period);
        let (to, action, verb) = self.action();
        let (k, kp) = (normal.get(j), normal.get(jp));
        plan[k] = to;
        plan[kp] = to;
        let (a, b) = if k < kp { (j, jp) } else { (jp, j) };
        let (ka, kb) = (normal.get(a), normal.get(b));
        let pair_rate = (cx.rate_of(ka, 1.0) * period[ka] + cx.rate_of(kb, 1.0) * period[kb])
            / (period[ka] + period[kb]);
        let (la, lb) = (f.line(ka), f.line(kb));
        for (x, other) in [(a, lb), (b, la)] {
            let kx = normal.get(x);
            f.row(
                kx,
                DefectKind::Spike,
                action,
                format!(
                    "rate {} deg/h is {} deg/h from the running median {} deg/h ({}), {}; with line {other} it forms an opposite pair ({} and {} arcsec) whose mean rate {} deg/h is normal: one bad readout of the cumulative counter at the trigger between lines {la} and {lb}; both rows {verb}, the angle after the pair is unaffected",
                    format::sig(cx.rate_of(kx, 1.0), 6),
                    format::signed(res[x]),
                    format::sig(self.local(x), 6),
                    self.spikes.threshold_text,
                    cx.count_text(kx),
                    format::signed(res[a] * period[ka]),
                    format::signed(res[b] * period[kb]),
                    format::sig(pair_rate, 6)
                ),
            );
        }
    }
}

/// Two runs pasted together: the output rate jumps back toward the rate
/// the run started at (normal rows kept so far, spikes out). Returns the
/// row it jumps at and the jump.
fn rate_jump(cx: &Context, spikes: &Spikes, plan: &[Plan]) -> Option<(usize, Restart)> {
    let normal = &spikes.normal;
    let nrate = cx.rates_of(normal);
    // The normal rows kept so far (j of `normal`), visited in order, not stored.
    let kept_entry = |j: &usize| plan[normal.get(*j)] == Plan::Keep;
    let kept_count = (0..normal.len()).filter(kept_entry).count();
    if kept_count < 400 {
        return None;
    }
    // Long runs are searched in blocks of `b` consecutive kept rows (their
    // time-weighted mean rate and summed period: the same angle-time curve
    // sampled every b rows), at most RESTART_MAX_POINTS of them, so that a
    // million-row run costs no more than a 50 000-row one and keeps no
    // row-length copies.
    let b = kept_count.div_ceil(RESTART_MAX_POINTS).max(1);
    let (mut r, mut p) = (Vec::new(), Vec::new());
    let (mut angle, mut time, mut in_block) = (0.0, 0.0, 0);
    for j in (0..normal.len()).filter(kept_entry) {
        angle += nrate.rate(j) * cx.period[normal.get(j)];
        time += cx.period[normal.get(j)];
        in_block += 1;
        if in_block == b {
            r.push(angle / time);
            p.push(time);
            (angle, time, in_block) = (0.0, 0.0, 0);
        }
    }
    if in_block > 0 {
        r.push(angle / time);
        p.push(time);
    }
    let quantum_arcsec = match cx.counts {
        Some(_) => 1.0 / cx.kn_used,
        None => 0.0,
    };
    rate_restart(&r, &p, quantum_arcsec).map(|mut x| {
        x.at = (x.at * b).min(kept_count - 1);
        x.window *= b;
        let j = (0..normal.len()).filter(kept_entry).nth(x.at).unwrap_or(0);
        (normal.get(j), x)
    })
}

/// The warning of a rate that jumps back at row `k` (when the time stamps
/// did not already refuse concatenated runs).
fn rate_restart_finding(k: usize, x: &Restart, f: &mut Finder) {
    let line = f.line(k);
    f.run_finding(
        RunIssue::ConcatenatedRuns,
        Some(k),
        false,
        format!(
            "line {line}: concatenated runs? the output rate jumps at about line {line} from {} deg/h to {} deg/h, back toward the {} deg/h the run started at ({} robust standard deviations of the slope change over {} rows; a continuous run stays below {}): a second run pasted after the first (its warm-up starts again) looks like this; one fit across both mixes two warm-ups and its α and ΔSFC are wrong: if the file holds two runs, split it at line {line} and analyse the parts separately",
            format::sig(x.before, 5),
            format::sig(x.after, 5),
            format::sig(x.start, 5),
            format::sig(x.z.abs(), 3),
            x.window,
            format::sig(RESTART_Z, 2)
        ),
    );
}

/// Missed triggers: split (m = 2 and a normal rate) or exclude.
fn missed_triggers(
    cx: &Context,
    class: &[Class],
    spikes: &Spikes,
    plan: &mut [Plan],
    f: &mut Finder,
) {
    let (period, t_med, counts) = (cx.period, cx.t_med, cx.counts);
    let nrate = cx.rates_of(&spikes.normal);
    let threshold = spikes.threshold;
    let mut buf = Vec::with_capacity(2 * spikes.half + 1);
    for k in rows_where(0..cx.n, |k| class[k] == Class::Multi) {
        if plan[k] != Plan::Keep {
            continue;
        }
        let m = revolutions_in(period[k], t_med);
        let w = cx.rate_of(k, m as f64);
        let dev = w - local_median(&spikes.normal, &nrate, k, spikes.half, &mut buf);
        let base = format!(
            "period {} s and {} are {}× and {}× the medians ({}): a missed trigger, the row holds {m} revolutions",
            format::seconds(period[k]),
            cx.count_text(k),
            format::sig(period[k] / t_med, 4),
            match (counts, cx.n_med) {
                (Some(c), Some(nm)) => format::sig(c[k] / nm, 4),
                _ => "—".to_string(),
            },
            cx.med_text
        );
        let rate_ok = !(dev.abs() > threshold) || !threshold.is_finite();
        if m == 2 && rate_ok && cx.options.split_missed_triggers {
            plan[k] = Plan::Split;
            let halves = match counts {
                Some(c) => {
                    let (lo, hi) = split_count(c[k]);
                    format!(
                        "with {} and {} pulses",
                        format::count(lo),
                        format::count(hi)
                    )
                }
                None => format!("with the rate {} deg/h", format::sig(cx.values[k], 6)),
            };
            f.row(
                k,
                DefectKind::MissedTrigger,
                RowAction::SplitInTwo,
                format!(
                    "{base}; split into two rows of {} s {halves}; the unknown true trigger is put at the middle: the angle at the row's end is exact, the inserted point lies on the chord between its neighbours",
                    format::seconds(period[k] / 2.0)
                ),
            );
        } else {
            plan[k] = Plan::Exclude;
            let why = if !rate_ok {
                format!(
                    "but its rate per revolution {} deg/h is {} deg/h from the running median ({}): excluded",
                    format::sig(w, 6),
                    format::signed(dev),
                    spikes.threshold_text
                )
            } else if m != 2 {
                "; more than one missed trigger in a row: excluded".to_string()
            } else {
                "; excluded (splitting is off)".to_string()
            };
            f.row(
                k,
                DefectKind::MissedTrigger,
                RowAction::Excluded,
                format!("{base}{why}"),
            );
        }
    }
}

/// The time column against the periods (count + period runs): rows in
/// reverse or no time order, time stamps that start again, and stamps that
/// step by more or less than the period. Returns whether the stamps start
/// again (concatenated runs, refused).
fn time_column(cx: &Context, class: &[Class], gaps: &mut Vec<Gap>, f: &mut Finder) -> bool {
    let (Some(t), RunForm::CountPeriod) = (cx.file_time, cx.run.form) else {
        return false;
    };
    let reversed = reversed_rows(cx, t, f);
    let shuffled = !reversed && unordered_rows(cx, t, f);
    let restarts = if shuffled {
        Vec::new()
    } else {
        time_restarts(cx, t, f)
    };
    stamp_steps(cx, t, class, &restarts, gaps, f);
    !restarts.is_empty()
}

/// Time stamps that fall by about a period on nearly every row: the rows
/// are in reverse order, and the periods' order with them (the fit would
/// run the warm-up backwards). Refused.
fn reversed_rows(cx: &Context, t: &[f64], f: &mut Finder) -> bool {
    let (n, t_med) = (cx.n, cx.t_med);
    let falling = rows_where(1..n, |k| {
        let step = t[k - 1] - t[k];
        step > 0.5 * t_med && step < 1.5 * t_med
    });
    let reversed = n > 10 && falling.len() * 10 > 9 * (n - 1);
    if reversed {
        f.run_finding(
            RunIssue::ReversedRows,
            Some(1),
            true,
            format!(
                "the rows are in reverse order: the time stamps fall by about one period from row to row ({} of {} rows; line {} has {} s, line {} has {} s); expected the first revolution first: sort the file by time (oldest first)",
                falling.len(),
                n - 1,
                f.line(0),
                format::sig(t[0], 9),
                f.line(1),
                format::sig(t[1], 9)
            ),
        );
    }
    reversed
}

/// Whether the time stamp of row `k` starts again from the first one's
/// (after having left it).
fn restarts_at(t: &[f64], t_med: f64, k: usize) -> bool {
    t[k] - t[0] <= 10.0 * t_med && t[k - 1] - t[0] > 20.0 * t_med
}

/// Time stamps that fall elsewhere on a tenth of the rows or more: the rows
/// are shuffled or sorted by another column (the periods' order is lost
/// with them). Refused, and not called concatenated runs, however many rows
/// land near the first time stamp. Only when the time stamps, put in order,
/// step by about a period: a wrapping counter or a seconds-of-minute column
/// falls as often, is no ordering of this run, and is noted as a time
/// column the periods disagree with (it is not used).
fn unordered_rows(cx: &Context, t: &[f64], f: &mut Finder) -> bool {
    let (n, t_med) = (cx.n, cx.t_med);
    let unordered = rows_where(1..n, |k| {
        t[k] < t[k - 1] - 0.5 * t_med && !restarts_at(t, t_med, k)
    });
    let shuffled = unordered.len() >= 3 && unordered.len() * 10 >= n - 1 && {
        let mut sorted: Vec<f64> = t.iter().copied().filter(|v| v.is_finite()).collect();
        sorted.sort_by(f64::total_cmp);
        let mut steps: Vec<f64> = sorted.windows(2).map(|w| w[1] - w[0]).collect();
        (median(&mut steps) - t_med).abs() <= 0.1 * t_med
    };
    if shuffled {
        let k = unordered[0];
        f.run_finding(
            RunIssue::UnorderedRows,
            Some(k),
            true,
            format!(
                "line {}: the rows are not in time order: the time stamps fall on {} of {} rows (here to {} s after {} s on line {}), as when a file is shuffled or sorted by another column; expected the first revolution first and a period per row: sort the file by time (oldest first)",
                f.line(k),
                unordered.len(),
                n - 1,
                format::sig(t[k], 9),
                format::sig(t[k - 1], 9),
                f.line(k - 1)
            ),
        );
    }
    shuffled
}

/// Time stamps that start again from the first one's: a second run pasted
/// after the first. Unambiguous: refused. Returns the rows they restart at.
fn time_restarts(cx: &Context, t: &[f64], f: &mut Finder) -> Vec<usize> {
    let restarts = rows_where(1..cx.n, |k| t[k] < t[k - 1] && restarts_at(t, cx.t_med, k));
    for &k in &restarts {
        let line = f.line(k);
        f.run_finding(
            RunIssue::ConcatenatedRuns,
            Some(k),
            true,
            format!(
                "line {line}: concatenated runs: the time stamps start again at {} s after {} s on line {} (the first row's is {} s): a second run is pasted after the first; one fit across both would mix two warm-ups (two runs of 2000 s each gave 1/α 811 s against 2513 s for either half): split the file at line {line} and analyse the parts separately",
                format::sig(t[k], 6),
                format::sig(t[k - 1], 9),
                f.line(k - 1),
                format::sig(t[0], 6)
            ),
        );
    }
    restarts
}

/// Time stamps that step by more than the period (a gap, flagged) or less
/// (a wrong stamp, flagged); on many rows, one finding that the time column
/// is not used.
fn stamp_steps(
    cx: &Context,
    t: &[f64],
    class: &[Class],
    restarts: &[usize],
    gaps: &mut Vec<Gap>,
    f: &mut Finder,
) {
    let (n, period, t_med) = (cx.n, cx.period, cx.t_med);
    let excess = |k: usize| (t[k] - t[k - 1]) - period[k];
    let stamp: Vec<(usize, f64)> = rows_where(1..n, |k| {
        t[k].is_finite()
            && t[k - 1].is_finite()
            && period[k].is_finite()
            && class[k] != Class::Duplicate
            && restarts.binary_search(&k).is_err()
            && excess(k).abs() > 0.5 * t_med
    })
    .into_iter()
    .map(|k| (k, excess(k)))
    .collect();
    if stamp.len() > 10.max(n / 100) {
        let (k0, e0) = stamp[0];
        let detail = format!(
            "the time column disagrees with the periods on {} rows (first at line {}: the time stamps step by {} s where the period is {} s); it is not used (the time axis comes from the periods)",
            stamp.len(),
            f.line(k0),
            format::sig(e0 + period[k0], 6),
            format::seconds(period[k0])
        );
        f.run_finding(RunIssue::TimeColumn, Some(k0), false, detail);
        return;
    }
    for (k, excess) in stamp {
        let prev_line = f.line(k - 1);
        if excess > 0.0 {
            f.row(
                k,
                DefectKind::Gap,
                RowAction::Flagged,
                format!(
                    "the time stamps jump from {} s (line {prev_line}) to {} s, {} s more than this row's period {} s: about {} revolutions are missing before it (or the clock jumped)",
                    format::sig(t[k - 1], 9),
                    format::sig(t[k], 9),
                    format::sig(excess, 4),
                    format::seconds(period[k]),
                    format::sig(excess / t_med, 3)
                ),
            );
            gaps.push(Gap {
                row: k,
                missing_s: excess,
                what: format!(
                    "the time stamps jump from {} s to {} s",
                    format::sig(t[k - 1], 9),
                    format::sig(t[k], 9)
                ),
            });
        } else {
            f.row(
                k,
                DefectKind::TimeStamp,
                RowAction::Flagged,
                format!(
                    "the time stamp {} s is {} s after the one on line {prev_line} ({} s) but the period is {} s: the time column is wrong here; it is not used (the time axis comes from the periods)",
                    format::sig(t[k], 9),
                    format::sig(t[k] - t[k - 1], 6),
                    format::sig(t[k - 1], 9),
                    format::seconds(period[k])
                ),
            );
        }
    }
}

/// Gap policy: close and report short gaps, reject long ones.
fn gap_policy(cx: &Context, gaps: &[Gap], f: &mut Finder) {
    let max_gap = cx.options.max_gap_revolutions.max(0.0);
    for gap in gaps {
        let (k, missing, what) = (gap.row, gap.missing_s, &gap.what);
        let revs = missing / cx.t_med;
        let fatal = !(revs <= max_gap);
        let line = f.line(k);
        let detail = if fatal {
            format!(
                "line {line}: {what}: {} s (about {} revolutions) are missing from the run, more than the {} revolutions that can be closed; the fit needs a continuous time axis and closing the gap would shift every later revolution by {} s: split the file at line {line} and analyse the parts separately",
                format::sig(missing, 4),
                format::sig(revs, 3),
                format::sig(max_gap, 3),
                format::sig(missing, 4)
            )
        } else {
            format!(
                "line {line}: {what}: {} s (about {} revolutions) are missing; the time axis closes the gap, so later revolutions are {} s earlier than in the file",
                format::sig(missing, 4),
                format::sig(revs, 3),
                format::sig(missing, 4)
            )
        };
        f.run_finding(RunIssue::TimeGap, Some(k), fatal, detail);
    }
}

/// The cleaned run and what cleaning did.
struct Cleaned {
    /// Whether every row is kept as it is: the input is then the cleaned
    /// run, and `run` holds its notes but no rows.
    unchanged: bool,
    run: Run,
    /// For each row of `run`, its row of the input.
    source_row: Vec<usize>,
    split: usize,
    merged: usize,
    excluded: usize,
    /// Rows excluded as written twice (not defects of the measurement).
    dropped_duplicates: usize,
    /// Time the time axis loses to excluded rows and closed gaps (s).
    closed_s: f64,
}

/// The cleaned run: the input itself when every row is kept as it is
/// (the usual case; no copy of a long run), else built row by row.
fn cleaned_run(cx: &Context, class: &[Class], plan: &[Plan], gaps: &[Gap]) -> Cleaned {
    let (run, n, counts) = (cx.run, cx.n, cx.counts);
    let temperature_in = run
        .temperature
        .as_ref()
        .filter(|t| t.values_c.iter().all(|v| v.len() == n));
    let unchanged = plan.iter().all(|p| *p == Plan::Keep)
        && run.line.len() == n
        && run.count.is_some() == counts.is_some()
        && run.rate_deg_h.as_ref().is_some_and(|r| r.len() == n) == counts.is_none()
        && run.file_time_s.as_ref().is_none_or(|t| t.len() == n)
        && run
            .temperature
            .as_ref()
            .is_none_or(|t| t.values_c.iter().all(|v| v.len() == n));
    let mut out = RowsOut::new(cx, temperature_in, if unchanged { 0 } else { n + 8 });
    let (mut split, mut merged, mut excluded) = (0, 0, 0);
    let (mut dropped_duplicates, mut closed_s) = (0, 0.0);
    let period = cx.period;
    for k in (0..n).filter(|_| !unchanged) {
        match plan[k] {
            Plan::Keep => out.keep(k),
            Plan::Split => {
                split += 1;
                out.split(k);
            }
            Plan::MergeNext => {
                merged += 1;
                out.merge(k);
            }
            Plan::Exclude => {
                excluded += 1;
                if class[k] == Class::Duplicate {
                    // Not a revolution: no time is lost with it.
                    dropped_duplicates += 1;
                } else if period[k].is_finite() && period[k] > 0.0 {
                    closed_s += period[k];
                }
            }
            Plan::Consumed => {}
        }
    }
    // File-time gaps of count + period runs close the time axis too.
    for gap in gaps {
        if class[gap.row] != Class::Gap {
            closed_s += gap.missing_s;
        }
    }
    Cleaned {
        unchanged,
        run: out.run,
        source_row: out.source_row,
        split,
        merged,
        excluded,
        dropped_duplicates,
        closed_s,
    }
}

/// The cleaned run as it is built, row by row.
struct RowsOut<'a> {
    cx: &'a Context<'a>,
    temperature_in: Option<&'a Temperatures>,
    rate_in: Option<&'a [f64]>,
    run: Run,
    source_row: Vec<usize>,
}

impl<'a> RowsOut<'a> {
    fn new(cx: &'a Context<'a>, temperature_in: Option<&'a Temperatures>, rows: usize) -> Self {
        let (run, n, counts) = (cx.run, cx.n, cx.counts);
        let out = Run {
            name: run.name.clone(),
            form: run.form,
            period_s: Vec::with_capacity(rows),
            count: counts.map(|_| Vec::with_capacity(rows)),
            rate_deg_h: match (counts, &run.rate_deg_h) {
                (None, Some(_)) => Some(Vec::with_capacity(rows)),
                _ => None,
            },
            file_time_s: cx.file_time.map(|_| Vec::with_capacity(rows)),
            line: RowLines::new(),
            kn_from_file: run.kn_from_file,
            latitude_from_file: run.latitude_from_file,
            counts_negated: run.counts_negated,
            comment_errors: run.comment_errors.clone(),
            temperature: temperature_in.map(|t| Temperatures {
                columns: t.columns.clone(),
                values_c: t
                    .values_c
                    .iter()
                    .map(|_| Vec::with_capacity(rows))
                    .collect(),
            }),
            notes: run.notes.clone(),
        };
        RowsOut {
            cx,
            temperature_in,
            rate_in: run.rate_deg_h.as_deref().filter(|r| r.len() == n),
            run: out,
            source_row: Vec::with_capacity(rows),
        }
    }

    /// One row from input row `k`: period `t`, count `v`, rate `r`, time
    /// stamp `ft` (each pushed where the cleaned run has the column).
    fn push(&mut self, k: usize, t: f64, v: Option<f64>, r: Option<f64>, ft: Option<f64>) {
        let out = &mut self.run;
        out.period_s.push(t);
        if let (Some(c), Some(v)) = (out.count.as_mut(), v) {
            c.push(v);
        }
        if let (Some(rr), Some(r)) = (out.rate_deg_h.as_mut(), r) {
            rr.push(r);
        }
        if let (Some(tt), Some(ft)) = (out.file_time_s.as_mut(), ft) {
            tt.push(ft);
        }
        out.line.push(self.cx.run.line.line(k));
        self.source_row.push(k);
    }

    /// Row `k`'s temperatures: as read, or for a merged row the
    /// period-weighted mean of the two (as its rate).
    fn push_temperature(&mut self, k: usize, merged: bool) {
        let period = self.cx.period;
        if let (Some(to), Some(from)) = (self.run.temperature.as_mut(), self.temperature_in) {
            for (o, v) in to.values_c.iter_mut().zip(&from.values_c) {
                o.push(if merged {
                    (v[k] * period[k] + v[k + 1] * period[k + 1]) / (period[k] + period[k + 1])
                } else {
                    v[k]
                });
            }
        }
    }

    fn keep(&mut self, k: usize) {
        let cx = self.cx;
        let (c, r, ft) = (
            cx.counts.map(|c| c[k]),
            self.rate_in.map(|r| r[k]),
            cx.file_time.map(|t| t[k]),
        );
        self.push(k, cx.period[k], c, r, ft);
        self.push_temperature(k, false);
    }

    /// A missed trigger in two rows of half the period each (see the
    /// module documentation).
    fn split(&mut self, k: usize) {
        let cx = self.cx;
        let (c, r, ft) = (
            cx.counts.map(|c| c[k]),
            self.rate_in.map(|r| r[k]),
            cx.file_time.map(|t| t[k]),
        );
        let half_t = cx.period[k] / 2.0;
        let (lo, hi) = match c {
            Some(c) => split_count(c),
            None => (f64::NAN, f64::NAN),
        };
        self.push(k, half_t, c.map(|_| lo), r, ft.map(|t| t - half_t));
        self.push_temperature(k, false);
        self.push(k, half_t, c.map(|_| hi), r, ft);
        self.push_temperature(k, false);
    }

    /// An extra trigger: rows `k` and `k + 1` in one.
    fn merge(&mut self, k: usize) {
        let (cx, period) = (self.cx, self.cx.period);
        let t2 = period[k] + period[k + 1];
        let c2 = cx.counts.map(|c| c[k] + c[k + 1]);
        let r2 = self
            .rate_in
            .map(|r| (r[k] * period[k] + r[k + 1] * period[k + 1]) / t2);
        self.push(k, t2, c2, r2, cx.file_time.map(|t| t[k + 1]));
        self.push_temperature(k, true);
    }
}

/// Too many defects: not isolated any more. Dropped duplicates are not
/// defects of the measurement: not counted.
fn defect_budget(cx: &Context, class: &[Class], plan: &[Plan], cleaned: &Cleaned, f: &mut Finder) {
    let max_frac = cx.options.max_excluded_fraction;
    let excluded_defects = cleaned.excluded - cleaned.dropped_duplicates;
    let n_real = cx.n - cleaned.dropped_duplicates;
    if !(excluded_defects as f64 > max_frac * n_real as f64 && excluded_defects > 0) {
        return;
    }
    // The lines of the defective rows, the first few of them.
    const SHOWN: usize = 5;
    let defective: Vec<usize> = (0..cx.n)
        .filter(|&k| plan[k] == Plan::Exclude && class[k] != Class::Duplicate)
        .collect();
    let mut lines = defective
        .iter()
        .take(SHOWN)
        .map(|&k| cx.run.line.line(k).to_string())
        .collect::<Vec<_>>()
        .join(", ");
    if defective.len() > SHOWN {
        lines.push_str(&format!(" and {} more", defective.len() - SHOWN));
    }
    f.run_finding(
        RunIssue::TooManyDefects,
        defective.first().copied(),
        true,
        format!(
            "{excluded_defects} of {n_real} rows ({:.2} %) are defective and would be excluded (line{} {lines}), more than the {:.2} % that isolated defects explain; check the acquisition (trigger, counter, time base) before analysing this run",
            100.0 * excluded_defects as f64 / n_real as f64,
            if defective.len() == 1 { "" } else { "s" },
            100.0 * max_frac
        ),
    );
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

/// The values that pass `keep`: the slice itself when all do (the rule),
/// else a filtered copy.
fn kept(values: &[f64], keep: impl Fn(f64) -> bool) -> Cow<'_, [f64]> {
    if values.iter().all(|&v| keep(v)) {
        Cow::Borrowed(values)
    } else {
        Cow::Owned(values.iter().copied().filter(|&v| keep(v)).collect())
    }
}

/// Revolutions in a row of `period_s` at the median period: the nearest
/// whole number, as the classification rounds it.
fn revolutions_in(period_s: f64, t_med: f64) -> u32 {
    (period_s / t_med).round().min(u32::MAX as f64) as u32
}

/// ⌊N/2⌋ and ⌈N/2⌉ for a whole count (N/2 twice otherwise).
fn split_count(c: f64) -> (f64, f64) {
    if c.fract() == 0.0 {
        let lo = (c / 2.0).floor();
        (lo, c - lo)
    } else {
        (c / 2.0, c / 2.0)
    }
}

/// A step of the turntable period.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RateStep {
    /// Index into the period series of the first row at the new rate.
    at: usize,
    before_s: f64,
    after_s: f64,
    /// |after − before| in units of the block medians' white noise.
    significance: f64,
}

/// Steps of the period between block medians two blocks apart (robust to
/// isolated defects), and a slow drift between the first and last blocks.
///
/// A step counts when it exceeds both `tol`·median and 10× the noise of the
/// block medians (from the first differences, so a step does not inflate
/// it). It is then placed at the row that best separates the two levels
/// (least absolute deviations).
fn rate_steps(
    p: &[f64],
    tol: f64,
    t_med: f64,
) -> (Vec<RateStep>, Vec<RateStep>, Option<(f64, f64)>) {
    let n = p.len();
    let tol = if tol.is_finite() && tol > 0.0 {
        tol
    } else {
        1e-3
    };
    if n < 48 {
        return (Vec::new(), Vec::new(), None);
    }
    let b = (n / 24).clamp(16, 512);
    let nb = n / b;
    if nb < 3 {
        return (Vec::new(), Vec::new(), None);
    }
    let bounds =
        |i: usize| -> (usize, usize) { (i * b, if i + 1 == nb { n } else { (i + 1) * b }) };
    let med: Vec<f64> = (0..nb)
        .map(|i| {
            let (s, e) = bounds(i);
            median(&mut p[s..e].to_vec())
        })
        .collect();
    let mut d: Vec<f64> = Vec::with_capacity(n - 1);
    for_each_block(1..n, |rows| {
        d.extend(p[rows.start - 1..rows.end].windows(2).map(|w| w[1] - w[0]))
    });
    let md = median_of_mapped(&d, |v| v);
    let sigma = 1.4826 * median_of_mapped(&d, |v| (v - md).abs()) / std::f64::consts::SQRT_2;
    let noise = 1.2533 * sigma / (b as f64).sqrt() * std::f64::consts::SQRT_2;
    let thr = (tol * t_med).max(10.0 * noise);
    // The smaller steps that are still reported (not rejected): 10× the
    // white noise of the block medians, 6× the robust spread of the
    // differences themselves (a turntable that wanders more than white
    // jitter is not one step), and at least SMALL_STEP_RELATIVE.
    let diffs: Vec<f64> = (1..nb - 1).map(|i| med[i + 1] - med[i - 1]).collect();
    let spread = if diffs.len() >= 8 {
        let m = median_of_mapped(&diffs, |v| v);
        1.4826 * median_of_mapped(&diffs, |v| (v - m).abs())
    } else {
        0.0
    };
    let thr_small = (SMALL_STEP_RELATIVE * t_med)
        .max(10.0 * noise)
        .max(6.0 * spread)
        .min(thr);
    let scale = noise.max(f64::MIN_POSITIVE);
    let thr = thr_small;
    let mut steps = Vec::new();
    let mut small = Vec::new();
    let mut i = 1;
    while i + 1 < nb {
        let delta = med[i + 1] - med[i - 1];
        if !(delta.abs() > thr) {
            i += 1;
            continue;
        }
        // The strongest of a run of consecutive detections.
        let mut best = i;
        let mut j = i + 1;
        while j + 1 < nb && (med[j + 1] - med[j - 1]).abs() > thr {
            if (med[j + 1] - med[j - 1]).abs() > (med[best + 1] - med[best - 1]).abs() {
                best = j;
            }
            j += 1;
        }
        let (l1, l2) = (med[best - 1], med[best + 1]);
        let (s, _) = bounds(best - 1);
        let (_, e) = bounds(best + 1);
        // cost(k) = Σ_{s≤i<k} |p−l1| + Σ_{k≤i<e} |p−l2|
        let mut after: f64 = p[s..e].iter().map(|v| (v - l2).abs()).sum();
        let mut before = 0.0;
        let (mut at, mut cost) = (s, after);
        for (k, v) in p.iter().enumerate().take(e).skip(s) {
            before += (v - l1).abs();
            after -= (v - l2).abs();
            if before + after < cost {
                cost = before + after;
                at = k + 1;
            }
        }
        let at = at.clamp(1, n - 1);
        let before_s = median(&mut p[at.saturating_sub(b)..at].to_vec());
        let after_s = median(&mut p[at..(at + b).min(n)].to_vec());
        let step = RateStep {
            at,
            before_s,
            after_s,
            significance: (after_s - before_s).abs() / scale,
        };
        if ((after_s / before_s) - 1.0).abs() > tol {
            steps.push(step);
        } else if (after_s - before_s).abs() > thr_small {
            small.push(step);
        }
        i = j + 1;
    }
    let drift = if steps.is_empty() && ((med[nb - 1] / med[0]) - 1.0).abs() > tol {
        Some((med[0], med[nb - 1]))
    } else {
        None
    };
    (steps, small, drift)
}

/// Below this period (s) the turntable turns faster than 1000 deg/s: warned.
pub const FAST_PERIOD_S: f64 = 0.36;

/// The smallest relative period step reported (when significant): on the
/// paper-like run a step of 1e-5 at mid-run moves ΔSFC1 by 0.03 standard
/// errors, 1e-4 by 0.3 and 1e-3 by 3 (measured; docs in the module).
pub const SMALL_STEP_RELATIVE: f64 = 1e-5;

/// Rows that repeat the row before them exactly (bit for bit: period and
/// count, or period and rate), when they are far more than chance gives:
/// `None` otherwise.
///
/// Chance: a clean run repeats its previous row when both its period and
/// its count happen to repeat (whole pulses, a timer's quantum). The
/// expected number is estimated from rows two apart, which writing rows
/// twice does not touch: `E = (n − 1)·P(T_k = T_{k−2})·P(N_k = N_{k−2})`.
/// Rows count as written twice when there are more than `E + 5√E + 2`
/// repeats and more than 2E (a constant run repeats every row at every
/// lag, and is not a run of duplicates).
///
/// A row written twice is a whole revolution: two equal rows of about half
/// the median period each are the halves of one revolution split by an
/// extra trigger (merged later), not a repeat.
fn duplicate_rows(period: &[f64], values: &[f64], class: &[Class]) -> Option<Vec<usize>> {
    let n = period.len();
    if n < 4 || values.len() != n {
        return None;
    }
    let same = |a: usize, b: usize| {
        period[a].to_bits() == period[b].to_bits()
            && values[a].to_bits() == values[b].to_bits()
            && class[a] != Class::Invalid
            && class[b] != Class::Invalid
    };
    let mut dups = rows_where(1..n, |k| same(k, k - 1));
    if dups.len() < 3 {
        return None;
    }
    let shortest_whole_s = 0.75 * median_of_mapped(period, |t| t);
    dups.retain(|&k| period[k] > shortest_whole_s);
    if dups.len() < 3 {
        return None;
    }
    let (mut pt, mut pv) = (0usize, 0usize);
    for k in 2..n {
        pt += usize::from(period[k].to_bits() == period[k - 2].to_bits());
        pv += usize::from(values[k].to_bits() == values[k - 2].to_bits());
    }
    let m = (n - 2) as f64;
    let expected = (n - 1) as f64 * (pt as f64 / m) * (pv as f64 / m);
    let d = dups.len() as f64;
    (d > expected + 5.0 * expected.sqrt() + 2.0 && d > 2.0 * expected).then_some(dups)
}

/// Rows equal (period and value) to the row `lag` before them.
fn lag_matches(period: &[f64], values: &[f64], lag: usize) -> usize {
    (lag..period.len().min(values.len()))
        .filter(|&k| {
            period[k].to_bits() == period[k - lag].to_bits()
                && values[k].to_bits() == values[k - lag].to_bits()
        })
        .count()
}

/// A place where the output rate jumps (see [`rate_restart`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Restart {
    /// Index into the rows given: the first row after the jump.
    at: usize,
    /// The jump in robust standard deviations.
    z: f64,
    /// Mean rates (deg/h): the run's first window, just before, just after.
    start: f64,
    before: f64,
    after: f64,
    window: usize,
}

/// Most points [`rate_restart`] is given: longer runs are searched in blocks
/// of consecutive rows.
const RESTART_MAX_POINTS: usize = 50_000;

/// Threshold of [`rate_restart`], in robust standard deviations. Clean
/// paper-like runs reach 4.5 (8 seeds), two of them pasted 10–16.
pub const RESTART_Z: f64 = 8.0;

/// The strongest abrupt jump of the output rate back toward the rate the
/// run started at: a second run pasted after the first (its warm-up
/// starts again), found from the rows' rates and periods alone.
///
/// The angle-time curve's slope over `w` rows after each row minus the
/// slope over `w` rows before it (w = n/50, 20…2000) is a smooth function
/// of the row for a continuous run (curvature × w) and jumps by the rate
/// step at a restart. Its largest deviation from the median, in robust
/// standard deviations (1.4826·MAD over all rows), counts when it exceeds
/// [`RESTART_Z`] and the rate after the jump is nearer to the run's
/// starting rate than the rate before it. The place is then refined with
/// a window of w/4.
fn rate_restart(rate: &[f64], period: &[f64], quantum_arcsec: f64) -> Option<Restart> {
    let m = rate.len();
    if m < 400 || period.len() != m {
        return None;
    }
    if !rate.iter().chain(period).all(|v| v.is_finite()) {
        return None;
    }
    let total_t: f64 = period.iter().sum();
    let mean = rate.iter().zip(period).map(|(r, t)| r * t).sum::<f64>() / total_t;
    let mut th = Vec::with_capacity(m + 1);
    let mut t = Vec::with_capacity(m + 1);
    let (mut a, mut s) = (0.0f64, 0.0f64);
    th.push(0.0);
    t.push(0.0);
    for (r, p) in rate.iter().zip(period) {
        a += (r - mean) * p;
        s += p;
        th.push(a);
        t.push(s);
    }
    let slope = |a: usize, b: usize| (th[b] - th[a]) / (t[b] - t[a]);
    let w = (m / 50).clamp(20, 2000);
    let ds = |k: usize, w: usize| slope(k, k + w) - slope(k - w, k);
    let all: Vec<f64> = (w..=m - w).map(|k| ds(k, w)).collect();
    let med = median_of_mapped(&all, |v| v);
    // Never below one quantum of angle (a pulse) over the window, nor a
    // relative 1e-9 of the rate: deterministic test data has no scatter.
    let floor = (quantum_arcsec / (w as f64 * total_t / m as f64)).max(1e-9 * mean.abs());
    let sigma = (1.4826 * median_of_mapped(&all, |v| (v - med).abs())).max(floor);
    if !(sigma.is_finite() && sigma > 0.0) {
        return None;
    }
    let start = slope(0, w);
    // The strongest deviation that moves the rate back toward the start,
    // not in the run's first 2w rows (the warm-up itself).
    let mut best: Option<(usize, f64)> = None;
    for (j, v) in all.iter().enumerate() {
        let k = j + w;
        if k < 2 * w {
            continue;
        }
        let z = (v - med) / sigma;
        if z.abs() > RESTART_Z && best.is_none_or(|(_, b)| z.abs() > b.abs()) {
            let (before, after) = (slope(k - w, k), slope(k, k + w));
            if (after - start).abs() < (before - start).abs() {
                best = Some((k, z));
            }
        }
    }
    let (k0, z) = best?;
    let w2 = (w / 4).max(5);
    let sign = z.signum();
    let lo = k0.saturating_sub(w).max(w2);
    let hi = (k0 + w).min(m - w2);
    let at = (lo..=hi)
        .max_by(|&a, &b| (sign * ds(a, w2)).total_cmp(&(sign * ds(b, w2))))
        .unwrap_or(k0);
    Some(Restart {
        at,
        z,
        start: start + mean,
        before: slope(k0 - w, k0) + mean,
        after: slope(k0, k0 + w) + mean,
        window: w,
    })
}

/// [`local_median`] for every normal row at once, `out[j]` for row
/// `npos[j]`: the window slides along a sorted copy (binary search, one
/// `copy_within` per step), O(n log w) instead of a selection per row. The
/// rates are sorted as integer keys in `f64::total_cmp`'s order, so the
/// order statistics, and the bits, are those of the selection (tested).
fn running_medians(nrate: &(impl Rates + ?Sized), half: usize) -> Vec<f64> {
    let len = nrate.len();
    if len < 100_000 {
        let mut out = vec![0.0; len];
        running_medians_into(nrate, half, 0, &mut out);
        return out;
    }
    // Two halves at once (see crate::parallel), each with its own window,
    // each into its half of the result.
    let mut out = vec![0.0; len];
    let (first, second) = out.split_at_mut(len / 2);
    crate::parallel::join(
        || running_medians_into(nrate, half, 0, first),
        || running_medians_into(nrate, half, len / 2, second),
    );
    out
}

/// [`running_medians`] of the rows from `start` on, one per element of `out`
/// (in short calls: see [`crate::passes`]; each block fills its own window).
fn running_medians_into(nrate: &(impl Rates + ?Sized), half: usize, start: usize, out: &mut [f64]) {
    crate::passes::for_each_block(0..out.len(), |block| {
        running_medians_block(nrate, half, start + block.start, &mut out[block])
    });
}

/// [`running_medians_into`] for one block of rows.
fn running_medians_block(
    nrate: &(impl Rates + ?Sized),
    half: usize,
    start: usize,
    out: &mut [f64],
) {
    let len = nrate.len();
    let rows = start..start + out.len();
    let want = (2 * half).min(len.saturating_sub(1));
    if want == 0 {
        out.fill(f64::NAN);
        return;
    }
    let span = want + 1;
    let window_end = |j: usize| (j.saturating_sub(half) + span).min(len);
    // total_cmp's order as unsigned integers, and back.
    let key = |v: f64| {
        let bits = v.to_bits();
        if bits >> 63 == 1 {
            !bits
        } else {
            bits | 1 << 63
        }
    };
    let value = |k: u64| f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k });
    // How many keys of the sorted window are below k: a binary search of
    // fixed steps, each a conditional move (no branch to mispredict).
    let position = |window: &[u64], k: u64| {
        if window.is_empty() {
            return 0;
        }
        let (mut base, mut size) = (0usize, window.len());
        while size > 1 {
            let half = size / 2;
            base = std::hint::select_unpredictable(window[base + half] < k, base + half, base);
            size -= half;
        }
        base + usize::from(window[base] < k)
    };
    let mut window: Vec<u64> = Vec::with_capacity(span + 1);
    let first = window_end(rows.start) - span;
    let (mut lo, mut hi) = (first, first);
    let m = span - 1;
    for j in rows {
        let new_hi = window_end(j);
        let new_lo = new_hi - span;
        if hi < new_hi && lo < new_lo && window.len() == span {
            // The window slides by one: the oldest rate out, the next in.
            // The new rate takes the old one's place and moves to its own,
            // the rates in between shifting by one (fewer steps, as a rule,
            // than a second binary search and a move).
            let (old, new) = (key(nrate.rate(lo)), key(nrate.rate(hi)));
            let mut at = position(&window, old);
            if new > old {
                while at + 1 < span && window[at + 1] < new {
                    window[at] = window[at + 1];
                    at += 1;
                }
            } else {
                while at > 0 && window[at - 1] > new {
                    window[at] = window[at - 1];
                    at -= 1;
                }
            }
            window[at] = new;
            lo += 1;
            hi += 1;
        }
        while hi < new_hi {
            let k = key(nrate.rate(hi));
            window.insert(position(&window, k), k);
            hi += 1;
        }
        while lo < new_lo {
            let at = position(&window, key(nrate.rate(lo)));
            window.remove(at);
            lo += 1;
        }
        // The median of the window without row j's own rate: the i-th
        // smallest of the rest is window[i] when that is below the own rate
        // (i lies before the own rate's place), else window[i + 1].
        let own = key(nrate.rate(j));
        let rest = |i: usize| {
            value(if window[i] < own {
                window[i]
            } else {
                window[i + 1]
            })
        };
        out[j - start] = if m % 2 == 1 {
            rest(m / 2)
        } else {
            0.5 * (rest(m / 2 - 1) + rest(m / 2))
        };
    }
}

/// The rates of the normal rows, `rate(j)` for entry j < `len()`: a
/// stored column or rates made where they are read ([`RatesOf`]).
trait Rates: Sync {
    fn len(&self) -> usize;
    fn rate(&self, j: usize) -> f64;
}

impl Rates for [f64] {
    fn len(&self) -> usize {
        <[f64]>::len(self)
    }
    fn rate(&self, j: usize) -> f64 {
        self[j]
    }
}

/// `len` rates made by `rate(j)` when they are read.
struct RatesOf<F> {
    len: usize,
    rate: F,
}

impl<F: Fn(usize) -> f64 + Sync> Rates for RatesOf<F> {
    fn len(&self) -> usize {
        self.len
    }
    fn rate(&self, j: usize) -> f64 {
        (self.rate)(j)
    }
}

/// Rows of a run that a pass keeps, ascending: every row as a rule, which
/// is then not stored (the list of a million-row run's rows is 8 MB).
enum RowList {
    /// Rows 0 … n − 1.
    All(usize),
    Some(Vec<usize>),
}

impl RowList {
    /// The rows k < n for which `wanted(k)` holds.
    fn of(n: usize, wanted: impl Fn(usize) -> bool) -> RowList {
        let mut all = true;
        for_each_block(0..n, |b| all = all && b.into_iter().all(&wanted));
        if all {
            RowList::All(n)
        } else {
            RowList::Some(rows_where(0..n, wanted))
        }
    }

    fn len(&self) -> usize {
        match self {
            RowList::All(n) => *n,
            RowList::Some(rows) => rows.len(),
        }
    }

    /// The row of entry `j` (< `len()`).
    fn get(&self, j: usize) -> usize {
        match self {
            RowList::All(_) => j,
            RowList::Some(rows) => rows[j],
        }
    }

    /// How many entries are rows below `k`.
    fn position(&self, k: usize) -> usize {
        match self {
            RowList::All(n) => k.min(*n),
            RowList::Some(rows) => rows.partition_point(|&i| i < k),
        }
    }
}

/// Median of the rates of the normal rows nearest to row `k` (up to
/// 2·`half` of them, row `k` itself left out).
fn local_median(
    npos: &RowList,
    nrate: &(impl Rates + ?Sized),
    k: usize,
    half: usize,
    buf: &mut Vec<f64>,
) -> f64 {
    let len = npos.len();
    let p = npos.position(k);
    let own = usize::from(p < len && npos.get(p) == k);
    let want = (2 * half).min(len - own);
    if want == 0 {
        return f64::NAN;
    }
    let span = want + own;
    let hi = (p.saturating_sub(half) + span).min(len);
    let lo = hi.saturating_sub(span);
    buf.clear();
    for i in lo..hi {
        if own == 1 && i == p {
            continue;
        }
        buf.push(nrate.rate(i));
    }
    median(buf)
}

/// 1.4826·MAD of the residuals; the mean absolute deviation when the MAD
/// is zero (quantized data); never below a quarter of one pulse in rate
/// units (or a relative 1e−9 of the rates for rate runs).
fn robust_sigma(res: &[f64], quantum: f64, rates: &(impl Rates + ?Sized)) -> f64 {
    // Medians over the residuals themselves (all finite, as a rule).
    let finite = kept(res, f64::is_finite);
    if finite.is_empty() {
        return f64::NAN;
    }
    let m = median_of_mapped(&finite, |v| v);
    let mad_sigma = 1.4826 * median_of_mapped(&finite, |v| (v - m).abs());
    let s = if mad_sigma == 0.0 {
        1.2533 * finite.iter().map(|v| (v - m).abs()).sum::<f64>() / finite.len() as f64
    } else {
        mad_sigma
    };
    // The rates' typical size, for a floor far below any noise: from at
    // most 65 536 of them.
    let level = median(
        &mut (0..rates.len())
            .step_by((rates.len() >> 16).max(1))
            .map(|j| rates.rate(j).abs())
            .filter(|v| v.is_finite())
            .collect::<Vec<_>>(),
    );
    // Counting whole pulses alone gives each rate a triangular error of
    // ±1 pulse (σ = 1/√6 pulse): the noise estimate never goes below it,
    // so quiet runs do not flag two-pulse steps as spikes.
    let floor = (quantum / 6f64.sqrt()).max(1e-9 * level.max(1.0));
    if s.is_finite() {
        s.max(floor)
    } else {
        floor
    }
}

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
    use super::*;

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
