//! The robust statistics the detectors use: steps of the period between
//! block medians, rows written twice, a rate that jumps back, running
//! medians of the rates and their robust spread.

use super::{Class, RESTART_Z, SMALL_STEP_RELATIVE};
use crate::passes::{for_each_block, rows_where};
use crate::stats::{median, median_of_mapped};
use std::borrow::Cow;

/// The values that pass `keep`: the slice itself when all do (the rule),
/// else a filtered copy.
pub(super) fn kept(values: &[f64], keep: impl Fn(f64) -> bool) -> Cow<'_, [f64]> {
    if values.iter().all(|&v| keep(v)) {
        Cow::Borrowed(values)
    } else {
        Cow::Owned(values.iter().copied().filter(|&v| keep(v)).collect())
    }
}

/// Revolutions in a row of `period_s` at the median period: the nearest
/// whole number, as the classification rounds it.
pub(super) fn revolutions_in(period_s: f64, t_med: f64) -> u32 {
    (period_s / t_med).round().min(u32::MAX as f64) as u32
}

/// A step of the turntable period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct RateStep {
    /// Index into the period series of the first row at the new rate.
    pub(super) at: usize,
    pub(super) before_s: f64,
    pub(super) after_s: f64,
    /// |after − before| in units of the block medians' white noise.
    pub(super) significance: f64,
}

/// Steps of the period between block medians two blocks apart (robust to
/// isolated defects), and a slow drift between the first and last blocks.
///
/// A step counts when it exceeds both `tol`·median and 10× the noise of the
/// block medians (from the first differences, so a step does not inflate
/// it). It is then placed at the row that best separates the two levels
/// (least absolute deviations).
pub(super) fn rate_steps(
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
pub(super) fn duplicate_rows(
    period: &[f64],
    values: &[f64],
    class: &[Class],
) -> Option<Vec<usize>> {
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
pub(super) fn lag_matches(period: &[f64], values: &[f64], lag: usize) -> usize {
    (lag..period.len().min(values.len()))
        .filter(|&k| {
            period[k].to_bits() == period[k - lag].to_bits()
                && values[k].to_bits() == values[k - lag].to_bits()
        })
        .count()
}

/// A place where the output rate jumps (see [`rate_restart`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Restart {
    /// Index into the rows given: the first row after the jump.
    pub(super) at: usize,
    /// The jump in robust standard deviations.
    pub(super) z: f64,
    /// Mean rates (deg/h): the run's first window, just before, just after.
    pub(super) start: f64,
    pub(super) before: f64,
    pub(super) after: f64,
    pub(super) window: usize,
}

/// Most points [`rate_restart`] is given: longer runs are searched in blocks
/// of consecutive rows.
pub(super) const RESTART_MAX_POINTS: usize = 50_000;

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
pub(super) fn rate_restart(rate: &[f64], period: &[f64], quantum_arcsec: f64) -> Option<Restart> {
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
pub(super) fn running_medians(nrate: &(impl Rates + ?Sized), half: usize) -> Vec<f64> {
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
pub(super) fn running_medians_into(
    nrate: &(impl Rates + ?Sized),
    half: usize,
    start: usize,
    out: &mut [f64],
) {
    crate::passes::for_each_block(0..out.len(), |block| {
        running_medians_block(nrate, half, start + block.start, &mut out[block])
    });
}

/// [`running_medians_into`] for one block of rows.
pub(super) fn running_medians_block(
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
pub(super) trait Rates: Sync {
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
pub(super) struct RatesOf<F> {
    pub(super) len: usize,
    pub(super) rate: F,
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
pub(super) enum RowList {
    /// Rows 0 … n − 1.
    All(usize),
    Some(Vec<usize>),
}

impl RowList {
    /// The rows k < n for which `wanted(k)` holds.
    pub(super) fn of(n: usize, wanted: impl Fn(usize) -> bool) -> RowList {
        let mut all = true;
        for_each_block(0..n, |b| all = all && b.into_iter().all(&wanted));
        if all {
            RowList::All(n)
        } else {
            RowList::Some(rows_where(0..n, wanted))
        }
    }

    pub(super) fn len(&self) -> usize {
        match self {
            RowList::All(n) => *n,
            RowList::Some(rows) => rows.len(),
        }
    }

    /// The row of entry `j` (< `len()`).
    pub(super) fn get(&self, j: usize) -> usize {
        match self {
            RowList::All(_) => j,
            RowList::Some(rows) => rows[j],
        }
    }

    /// How many entries are rows below `k`.
    pub(super) fn position(&self, k: usize) -> usize {
        match self {
            RowList::All(n) => k.min(*n),
            RowList::Some(rows) => rows.partition_point(|&i| i < k),
        }
    }
}

/// Median of the rates of the normal rows nearest to row `k` (up to
/// 2·`half` of them, row `k` itself left out).
pub(super) fn local_median(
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
pub(super) fn robust_sigma(res: &[f64], quantum: f64, rates: &(impl Rates + ?Sized)) -> f64 {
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

/// ⌊N/2⌋ and ⌈N/2⌉ for a whole count (N/2 twice otherwise).
pub(super) fn split_count(c: f64) -> (f64, f64) {
    if c.fract() == 0.0 {
        let lo = (c / 2.0).floor();
        (lo, c - lo)
    } else {
        (c / 2.0, c / 2.0)
    }
}
