//! What the detectors read: the run's columns, the rows whose values can
//! be used, the run's scale (median period and count, the K_n of the
//! rates) and the options made sane.

use super::statistics::{kept, RatesOf, RowList};
use super::{Class, RateBasis, ScreenOptions};
use crate::format;
use crate::ingest::{Run, RunForm};
use crate::stats::{median_of, median_of_mapped};
use crate::units::ARCSEC_PER_REV;

/// The columns the screening reads, one value per row each.
pub(super) struct Columns<'a> {
    pub(super) run: &'a Run,
    pub(super) n: usize,
    pub(super) period: &'a [f64],
    /// The pulse counts, when the rates are made from them.
    pub(super) counts: Option<&'a [f64]>,
    /// The file's rates, when there are no counts to make them from.
    pub(super) file_rates: Option<&'a [f64]>,
    /// The counts, or else the file's rates.
    pub(super) values: &'a [f64],
    /// The time column, when it has a stamp for every row.
    pub(super) file_time: Option<&'a [f64]>,
}

impl<'a> Columns<'a> {
    /// The run's columns, or why it cannot be screened.
    pub(super) fn of(run: &'a Run) -> Result<Self, String> {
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
    pub(super) fn value_name(&self) -> &'static str {
        if self.counts.is_some() {
            "count"
        } else {
            "rate"
        }
    }
}

/// The rows whose values can be used (see [`Class::is_usable`]): every row,
/// as a rule, so the list of them is only kept when some are not.
pub(super) struct UsableRows(Option<Vec<usize>>);

impl UsableRows {
    pub(super) fn of(class: &[Class]) -> Self {
        let some_not = class.iter().any(|c| !c.is_usable());
        UsableRows(some_not.then(|| (0..class.len()).filter(|&k| class[k].is_usable()).collect()))
    }

    pub(super) fn len(&self, n: usize) -> usize {
        self.0.as_ref().map_or(n, Vec::len)
    }

    /// The row of entry `i`.
    pub(super) fn row(&self, i: usize) -> usize {
        self.0.as_ref().map_or(i, |v| v[i])
    }
}

/// The run's scale: its median period and count and the K_n of the rates.
pub(super) struct Scale {
    pub(super) median_period_s: f64,
    pub(super) median_count: Option<f64>,
    pub(super) basis: RateBasis,
    /// The K_n of `basis` (NaN for file rates).
    pub(super) kn_used: f64,
}

impl Scale {
    /// The medians of the usable rows, or the rate basis alone when there
    /// are none to take them from.
    pub(super) fn of(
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
pub(super) struct Context<'a> {
    pub(super) cols: Columns<'a>,
    pub(super) t_med: f64,
    pub(super) n_med: Option<f64>,
    pub(super) basis: RateBasis,
    pub(super) kn_used: f64,
    pub(super) options: ScreenOptions,
    /// The spike threshold k, in robust standard deviations.
    pub(super) spike_k: f64,
    /// How near a whole number of revolutions a ratio must be (relative).
    pub(super) tol: f64,
    /// The medians in words, for the findings that quote them.
    pub(super) med_text: String,
}

impl<'a> std::ops::Deref for Context<'a> {
    type Target = Columns<'a>;
    fn deref(&self) -> &Columns<'a> {
        &self.cols
    }
}

impl<'a> Context<'a> {
    pub(super) fn new(cols: Columns<'a>, scale: Scale, options: &ScreenOptions) -> Self {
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
    pub(super) fn rate_of(&self, k: usize, m: f64) -> f64 {
        match self.counts {
            Some(c) => (c[k] - m * self.kn_used * ARCSEC_PER_REV) / (self.kn_used * self.period[k]),
            None => self.values[k],
        }
    }

    /// The one-revolution rates of `rows`, made where they are read (the
    /// same bits each time), not stored beside the run.
    pub(super) fn rates_of<'b>(
        &'b self,
        rows: &'b RowList,
    ) -> RatesOf<impl Fn(usize) -> f64 + Sync + 'b> {
        RatesOf {
            len: rows.len(),
            rate: move |j: usize| self.rate_of(rows.get(j), 1.0),
        }
    }

    /// Whether ratio `x` is within the tolerance of `target`.
    pub(super) fn near(&self, x: f64, target: f64) -> bool {
        (x / target - 1.0).abs() <= self.tol
    }

    /// The whole number ≥ 2 of periods that `r` is near, if any; rounded
    /// only off the common path (in wasm `round` is a call).
    pub(super) fn multiple_of(&self, r: f64) -> Option<f64> {
        Some(r.round()).filter(|&m| m >= 2.0 && self.near(r, m))
    }

    /// Row `k`'s value in words ("count N" or "rate R deg/h").
    pub(super) fn count_text(&self, k: usize) -> String {
        match self.counts {
            Some(c) => format!("count {}", format::count(c[k])),
            None => format!("rate {} deg/h", format::sig(self.values[k], 6)),
        }
    }
}
