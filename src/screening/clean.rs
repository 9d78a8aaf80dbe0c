//! The cleaned run: the rows as planned, split, merged or left out.

use super::context::Context;
use super::detectors::Gap;
use super::statistics::split_count;
use super::{Class, Plan};
use crate::ingest::{RowLines, Run, Temperatures};

/// The cleaned run and what cleaning did.
pub(super) struct Cleaned {
    /// Whether every row is kept as it is: the input is then the cleaned
    /// run, and `run` holds its notes but no rows.
    pub(super) unchanged: bool,
    pub(super) run: Run,
    /// For each row of `run`, its row of the input.
    pub(super) source_row: Vec<usize>,
    pub(super) split: usize,
    pub(super) merged: usize,
    pub(super) excluded: usize,
    /// Rows excluded as written twice (not defects of the measurement).
    pub(super) dropped_duplicates: usize,
    /// Time the time axis loses to excluded rows and closed gaps (s).
    pub(super) closed_s: f64,
}

/// The cleaned run: the input itself when every row is kept as it is
/// (the usual case; no copy of a long run), else built row by row.
pub(super) fn cleaned_run(cx: &Context, class: &[Class], plan: &[Plan], gaps: &[Gap]) -> Cleaned {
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
pub(super) struct RowsOut<'a> {
    pub(super) cx: &'a Context<'a>,
    pub(super) temperature_in: Option<&'a Temperatures>,
    pub(super) rate_in: Option<&'a [f64]>,
    pub(super) run: Run,
    pub(super) source_row: Vec<usize>,
}

impl<'a> RowsOut<'a> {
    pub(super) fn new(
        cx: &'a Context<'a>,
        temperature_in: Option<&'a Temperatures>,
        rows: usize,
    ) -> Self {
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
    pub(super) fn push(
        &mut self,
        k: usize,
        t: f64,
        v: Option<f64>,
        r: Option<f64>,
        ft: Option<f64>,
    ) {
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
    pub(super) fn push_temperature(&mut self, k: usize, merged: bool) {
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

    pub(super) fn keep(&mut self, k: usize) {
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
    pub(super) fn split(&mut self, k: usize) {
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
    pub(super) fn merge(&mut self, k: usize) {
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
