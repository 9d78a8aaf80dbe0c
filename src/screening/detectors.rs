//! The detectors: each reads the run through one [`Context`] and adds its
//! findings to the [`Finder`], marking the rows' classes and plans where
//! its rule says so (the rules are the module documentation's table).

use super::clean::Cleaned;
use super::context::{Columns, Context, UsableRows};
use super::statistics::{
    duplicate_rows, lag_matches, local_median, rate_restart, rate_steps, revolutions_in,
    robust_sigma, running_medians, split_count, Rates, Restart, RowList, RESTART_MAX_POINTS,
};
use super::{
    line_error, Class, DefectKind, Finder, Plan, RowAction, RunIssue, FAST_PERIOD_S, RESTART_Z,
};
use crate::error::Error;
use crate::format;
use crate::ingest::RunForm;
use crate::passes::{for_each_block, for_each_row, rows_where};
use crate::stats::median;

/// Time missing before a row: found in the periods or in the time stamps.
pub(super) struct Gap {
    pub(super) row: usize,
    pub(super) missing_s: f64,
    /// Where it shows, in words.
    pub(super) what: String,
}

/// What the spike test found the rates' noise to be, for the tests after it.
pub(super) struct Spikes {
    /// The normal rows kept before the test (the rows of its rates).
    pub(super) normal: RowList,
    /// Half the running median's window.
    pub(super) half: usize,
    pub(super) sigma: f64,
    pub(super) threshold: f64,
    /// The threshold in words.
    pub(super) threshold_text: String,
}

/// Values that cannot be used at all: excluded.
pub(super) fn invalid_values(cols: &Columns, f: &mut Finder) -> Vec<Class> {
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
pub(super) fn rows_written_twice(cols: &Columns, class: &mut [Class], f: &mut Finder) {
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
pub(super) fn cumulative_rate(cols: &Columns, f: &mut Finder) {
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
pub(super) fn turntable_rate(cx: &Context, usable: &UsableRows, f: &mut Finder) -> Option<Error> {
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
pub(super) fn classify_rows(cx: &Context, class: &mut [Class]) {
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
pub(super) fn extra_triggers(cx: &Context, class: &[Class], plan: &mut [Plan], f: &mut Finder) {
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
pub(super) fn unusual_rows(
    cx: &Context,
    class: &[Class],
    plan: &mut [Plan],
    f: &mut Finder,
) -> Vec<Gap> {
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
pub(super) fn counter_reset(cx: &Context, k: usize, f: &mut Finder) {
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
pub(super) fn partial_text(cx: &Context, k: usize) -> String {
    format!(
            "period {} s ({}× the median) and {} are less than one revolution ({}) and the next row does not complete it: excluded",
            format::seconds(cx.period[k]),
            format::sig(cx.period[k] / cx.t_med, 3),
            cx.count_text(k),
            cx.med_text
        )
}

/// A period that does not agree with the row's count.
pub(super) fn period_outlier_text(cx: &Context, k: usize) -> String {
    format!(
        "period {} s is {}× the median but {} does not match it ({}): the period or the count is wrong; excluded",
        format::seconds(cx.period[k]),
        format::sig(cx.period[k] / cx.t_med, 3),
        cx.count_text(k),
        cx.med_text
    )
}

/// A period too long for its count: time missing before the row.
pub(super) fn period_gap(cx: &Context, k: usize, f: &mut Finder) -> Gap {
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
pub(super) fn spikes(cx: &Context, class: &[Class], plan: &mut [Plan], f: &mut Finder) -> Spikes {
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
pub(super) struct SpikeTest<'a, 'c> {
    pub(super) cx: &'a Context<'c>,
    pub(super) spikes: &'a Spikes,
    /// Rate minus running median, per entry of `normal` (deg/h).
    pub(super) res: &'a [f64],
}

impl SpikeTest<'_, '_> {
    pub(super) fn mark(&self, plan: &mut [Plan], f: &mut Finder) {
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
    pub(super) fn action(&self) -> (Plan, RowAction, &'static str) {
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

    pub(super) fn local(&self, j: usize) -> f64 {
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

    pub(super) fn isolated(&self, j: usize, plan: &mut [Plan], f: &mut Finder) {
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

    pub(super) fn pair(&self, j: usize, jp: usize, plan: &mut [Plan], f: &mut Finder) {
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
pub(super) fn rate_jump(cx: &Context, spikes: &Spikes, plan: &[Plan]) -> Option<(usize, Restart)> {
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
pub(super) fn rate_restart_finding(k: usize, x: &Restart, f: &mut Finder) {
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
pub(super) fn missed_triggers(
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
pub(super) fn time_column(
    cx: &Context,
    class: &[Class],
    gaps: &mut Vec<Gap>,
    f: &mut Finder,
) -> bool {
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
pub(super) fn reversed_rows(cx: &Context, t: &[f64], f: &mut Finder) -> bool {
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
pub(super) fn restarts_at(t: &[f64], t_med: f64, k: usize) -> bool {
    t[k] - t[0] <= 10.0 * t_med && t[k - 1] - t[0] > 20.0 * t_med
}

/// Time stamps that fall elsewhere on a tenth of the rows or more: the rows
/// are shuffled or sorted by another column (the periods' order is lost
/// with them). Refused, and not called concatenated runs, however many rows
/// land near the first time stamp. Only when the time stamps, put in order,
/// step by about a period: a wrapping counter or a seconds-of-minute column
/// falls as often, is no ordering of this run, and is noted as a time
/// column the periods disagree with (it is not used).
pub(super) fn unordered_rows(cx: &Context, t: &[f64], f: &mut Finder) -> bool {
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
pub(super) fn time_restarts(cx: &Context, t: &[f64], f: &mut Finder) -> Vec<usize> {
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
pub(super) fn stamp_steps(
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
pub(super) fn gap_policy(cx: &Context, gaps: &[Gap], f: &mut Finder) {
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

/// Too many defects: not isolated any more. Dropped duplicates are not
/// defects of the measurement: not counted.
pub(super) fn defect_budget(
    cx: &Context,
    class: &[Class],
    plan: &[Plan],
    cleaned: &Cleaned,
    f: &mut Finder,
) {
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
