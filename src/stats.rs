//! Robust statistics of a run's columns: medians (exact, in O(n)) and the
//! standard deviation and moving mean of a series.
//!
//! A leaf module: numbers in, numbers out; every stage uses it.

use crate::passes::for_each_block;

/// Median (sorts its argument).
pub fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    // O(n) selection, not a sort: medians run on every row of long runs.
    let n = values.len();
    let (lower, upper, _) = values.select_nth_unstable_by(n / 2, |a, b| a.total_cmp(b));
    let upper = *upper;
    if n % 2 == 1 {
        upper
    } else {
        let lower_max = lower.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lower_max + upper)
    }
}

/// `f64::total_cmp`'s order as signed integers: `a.total_cmp(&b)` is
/// `total_order_key(a).cmp(&total_order_key(b))`, and adjacent floats have
/// adjacent keys (so their difference counts ulps).
pub fn total_order_key(v: f64) -> i64 {
    let bits = v.to_bits() as i64;
    bits ^ (((bits >> 63) as u64) >> 1) as i64
}

/// Sample size of the bracketed median.
const MEDIAN_SAMPLE: usize = 4096;

/// The median of `f(v)` over a slice, bit for bit as [`median`] of the
/// mapped values collected, without a copy of them: a strided sample of
/// 4 096 brackets the middle ranks, one pass counts the values below and
/// at the ends of the bracket, a second keeps those inside it (≈ 7 %), and
/// the selection runs on those (Floyd & Rivest, CACM 18(3), 1975). A full
/// copy only when the bracket misses (never seen for a run's periods or
/// residuals; an ordering periodic with the sample's stride can cause it).
pub fn median_of_mapped(values: &[f64], f: impl Fn(f64) -> f64 + Copy) -> f64 {
    let n = values.len();
    let copied = || median(&mut values.iter().map(|&v| f(v)).collect::<Vec<_>>());
    if n <= 8 * MEDIAN_SAMPLE {
        return copied();
    }
    let mut sample: Vec<f64> = values
        .iter()
        .step_by(n / MEDIAN_SAMPLE)
        .map(|&v| f(v))
        .collect();
    sample.sort_unstable_by(f64::total_cmp);
    let s = sample.len();
    // A sample rank has σ ≈ √s/2 about the population's; 4σ either side.
    let spread = 2 * (s as f64).sqrt() as usize + 8;
    let (lo, hi) = (sample[s / 2 - spread], sample[(s / 2 + spread).min(s - 1)]);
    let key = total_order_key;
    let (key_lo, key_hi) = (key(lo), key(hi));
    // key_lo < k < key_hi as one unsigned comparison (two unpredictable
    // branches ran 4× slower).
    let width = (key_hi.wrapping_sub(key_lo) as u64).saturating_sub(1);
    let inside = |k: i64| (k.wrapping_sub(key_lo) as u64).wrapping_sub(1) < width;
    let (mut below, mut at_lo, mut at_hi, mut strictly_inside) = (0usize, 0usize, 0usize, 0usize);
    // Both passes in short calls (crate::passes).
    for_each_block(0..n, |block| {
        for &v in &values[block] {
            let k = key(f(v));
            below += usize::from(k < key_lo);
            at_lo += usize::from(k == key_lo);
            at_hi += usize::from(k == key_hi);
            strictly_inside += usize::from(inside(k));
        }
    });
    if key_lo == key_hi {
        at_hi = 0;
    }
    // Ranks in total order: [0, below) below the bracket, then `at_lo`
    // copies of lo, the values strictly inside, `at_hi` copies of hi.
    let rank_high = n / 2;
    let rank_low = if n.is_multiple_of(2) {
        rank_high - 1
    } else {
        rank_high
    };
    let first_between = below + at_lo;
    let after_between = first_between + strictly_inside;
    if rank_low < below || rank_high >= after_between + at_hi {
        return copied();
    }
    let mut between = Vec::with_capacity(strictly_inside);
    for_each_block(0..n, |block| {
        between.extend(
            values[block]
                .iter()
                .map(|&v| f(v))
                .filter(|&w| inside(key(w))),
        )
    });
    let pick = |rank: usize, between: &mut Vec<f64>| {
        if rank < first_between {
            lo
        } else if rank < after_between {
            *between
                .select_nth_unstable_by(rank - first_between, f64::total_cmp)
                .1
        } else {
            hi
        }
    };
    let upper = pick(rank_high, &mut between);
    if n % 2 == 1 {
        return upper;
    }
    // Its lower neighbour: after a selection at rank_high, every value
    // ranked below it comes first.
    let lower =
        if rank_low >= first_between && rank_low < after_between && rank_high < after_between {
            between[..rank_high - first_between]
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max)
        } else {
            pick(rank_low, &mut between)
        };
    0.5 * (lower + upper)
}

/// [`median`] of the values of an iterator (collected: for the rare
/// columns with unusable rows; [`median_of_mapped`] reads slices without a
/// copy).
pub fn median_of(values: impl Iterator<Item = f64>) -> f64 {
    median(&mut values.collect::<Vec<_>>())
}

/// Sample standard deviation (n − 1) of a series: the "noise" of Fig. 2 and 4b.
pub fn std_dev(values: &[f64]) -> f64 {
    std_dev_of(values.len(), |i| values[i])
}

/// [`std_dev`] of the `n` values `value(0), value(1), …`, made where they
/// are read (each twice) instead of stored: the same bits.
pub fn std_dev_of(n: usize, value: impl Fn(usize) -> f64) -> f64 {
    let values = |b: std::ops::Range<usize>| b.map(&value);
    let n_values = n;
    let n = n_values as f64;
    let (mut sum, mut squares) = (0.0, 0.0);
    for_each_block(0..n_values, |b| sum = values(b).fold(sum, |acc, v| acc + v));
    let mean = sum / n;
    for_each_block(0..n_values, |b| {
        squares = values(b).fold(squares, |acc, v| acc + (v - mean).powi(2))
    });
    (squares / (n - 1.0).max(1.0)).sqrt()
}

/// The former body of [`std_dev`], kept for the comparison in the tests.
#[cfg(test)]
fn std_dev_stored(values: &[f64]) -> f64 {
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

/// Centred moving average over `window` points (shrinking at the ends).
pub fn moving_average(y: &[f64], window: usize) -> Vec<f64> {
    moving_average_of(y.len(), |i| y[i], window)
}

/// [`moving_average`] of the `n` values `y(0), y(1), …`, made where they are
/// read (each once, in order) instead of stored: the same bits.
pub fn moving_average_of(n: usize, y: impl Fn(usize) -> f64, window: usize) -> Vec<f64> {
    moving_average_values(n, y, window).collect()
}

/// [`std_dev`] of [`moving_average`], the moving means made as they are
/// summed (twice) instead of stored: the same bits.
pub fn moving_average_std_dev(y: &[f64], window: usize) -> f64 {
    let n = y.len();
    let means = || moving_average_values(n, |i| y[i], window);
    let (sum, count) = means().fold((0.0, 0usize), |(acc, k), v| (acc + v, k + 1));
    std_dev_given_sum(means(), sum, count)
}

/// [`std_dev`] of the `count` values `values` yields, whose `sum` (in
/// order) is known from a first visit: the same bits.
pub fn std_dev_given_sum(values: impl Iterator<Item = f64>, sum: f64, count: usize) -> f64 {
    let mean = sum / count as f64;
    let squares = values.fold(0.0, |acc, v| acc + (v - mean).powi(2));
    (squares / (count as f64 - 1.0).max(1.0)).sqrt()
}

/// The values of [`moving_average_of`], in order, made as they are visited:
/// each `y(i)` is asked for once, and kept while the window holds it.
pub fn moving_average_values<Y: Fn(usize) -> f64>(
    n: usize,
    y: Y,
    window: usize,
) -> impl Iterator<Item = f64> {
    let half = window / 2;
    // The prefix sums S_k = y_0 + … + y_{k−1} at the window's two ends,
    // each a running sum (the same bits as a stored prefix array, without
    // its n + 1 values); the upper end runs at most 2·half + 1 values ahead
    // of the lower, which reads them back from a ring of 2·half + 2.
    let span = (2 * half + 2).min(n + 1);
    let mut ring = vec![0.0; span];
    let (mut hi_at, mut hi_slot, mut hi_sum) = (0usize, 0usize, 0.0);
    let (mut lo_at, mut lo_slot, mut lo_sum) = (0usize, 0usize, 0.0);
    (0..n).map(move |i| {
        let lo = i.saturating_sub(half);
        let hi = (i + half + 1).min(n);
        while hi_at < hi {
            let v = y(hi_at);
            ring[hi_slot] = v;
            hi_sum += v;
            hi_at += 1;
            hi_slot = if hi_slot + 1 == span { 0 } else { hi_slot + 1 };
        }
        while lo_at < lo {
            lo_sum += ring[lo_slot];
            lo_at += 1;
            lo_slot = if lo_slot + 1 == span { 0 } else { lo_slot + 1 };
        }
        (hi_sum - lo_sum) / (hi - lo) as f64
    })
}

// ---------------------------------------------------------------------------
// The Γ function behind the χ² distribution (Allan intervals, likelihood-ratio tests)

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; ≈ 1e−15 relative).
#[allow(clippy::excessive_precision)]
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_93,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_13,
        -176.615_029_162_140_59,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_571_6e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1−x) = π / sin(πx).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularized incomplete gamma functions (P, Q) for a > 0, x ≥ 0:
/// series for x < a + 1, Lentz continued fraction otherwise.
pub fn gamma_pq(a: f64, x: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (0.0, 1.0);
    }
    let ln_pre = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let mut term = 1.0 / a;
        let mut sum = term;
        let mut ap = a;
        for _ in 0..10_000_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-17 {
                break;
            }
        }
        let p = (sum.ln() + ln_pre).exp().min(1.0);
        (p, 1.0 - p)
    } else {
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000_000u64 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        let q = (h.ln() + ln_pre).exp().min(1.0);
        (1.0 - q, q)
    }
}

/// The regularized incomplete beta function I_x(a, b) (continued fraction,
/// modified Lentz; Numerical Recipes §6.4), for a, b > 0 and 0 ≤ x ≤ 1.
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    // The fraction converges fast for x < (a + 1)/(a + b + 2); else by symmetry.
    let fraction = |a: f64, b: f64, x: f64| {
        const TINY: f64 = 1e-300;
        let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
        let mut c = 1.0;
        let mut d = 1.0 - qab * x / qap;
        d = 1.0 / if d.abs() < TINY { TINY } else { d };
        let mut h = d;
        for m in 1..10_000 {
            let m = m as f64;
            let m2 = 2.0 * m;
            for aa in [
                m * (b - m) * x / ((qam + m2) * (a + m2)),
                -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
            ] {
                d = 1.0 + aa * d;
                d = 1.0 / if d.abs() < TINY { TINY } else { d };
                c = 1.0 + aa / c;
                if c.abs() < TINY {
                    c = TINY;
                }
                h *= d * c;
            }
            if (d * c - 1.0).abs() < 1e-16 {
                break;
            }
        }
        h
    };
    if x < (a + 1.0) / (a + b + 2.0) {
        (ln_front.exp() * fraction(a, b, x) / a).clamp(0.0, 1.0)
    } else {
        (1.0 - ln_front.exp() * fraction(b, a, 1.0 - x) / b).clamp(0.0, 1.0)
    }
}

/// Student's t distribution function with `df` degrees of freedom.
pub fn student_t_cdf(t: f64, df: f64) -> f64 {
    let tail = 0.5 * incomplete_beta(0.5 * df, 0.5, df / (df + t * t));
    if t >= 0.0 {
        1.0 - tail
    } else {
        tail
    }
}

/// Student's t quantile: the t with `student_t_cdf(t, df) = p` (bisection
/// to 1e−12 relative; NaN for p outside (0, 1) or df ≤ 0).
pub fn student_t_quantile(p: f64, df: f64) -> f64 {
    if !(p > 0.0 && p < 1.0 && df > 0.0) {
        return f64::NAN;
    }
    if p < 0.5 {
        return -student_t_quantile(1.0 - p, df);
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while student_t_cdf(hi, df) < p {
        hi *= 2.0;
        if hi > 1e12 {
            return f64::INFINITY;
        }
    }
    while hi - lo > 1e-12 * hi {
        let mid = 0.5 * (lo + hi);
        if student_t_cdf(mid, df) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn made_values_give_the_stored_values_bits() {
        let mut next = crate::test_rng::xorshift64(7);
        let y: Vec<f64> = (0..5000)
            .map(|_| 8.3 + (next() % 1000) as f64 * 1e-3)
            .collect();
        assert_eq!(std_dev(&y).to_bits(), std_dev_stored(&y).to_bits());
        // The moving mean from a stored prefix array, as it was computed.
        for window in [1, 5, 24, 999] {
            let half = window / 2;
            let mut prefix = vec![0.0];
            for v in &y {
                prefix.push(prefix[prefix.len() - 1] + v);
            }
            let stored: Vec<u64> = (0..y.len())
                .map(|i| {
                    let (lo, hi) = (i.saturating_sub(half), (i + half + 1).min(y.len()));
                    ((prefix[hi] - prefix[lo]) / (hi - lo) as f64).to_bits()
                })
                .collect();
            let made: Vec<u64> = moving_average(&y, window)
                .iter()
                .map(|v| v.to_bits())
                .collect();
            assert_eq!(made, stored, "window {window}");
            assert_eq!(
                moving_average_std_dev(&y, window).to_bits(),
                std_dev(&moving_average(&y, window)).to_bits(),
                "window {window}"
            );
        }
    }

    #[test]
    fn student_t_quantiles_match_the_tables() {
        // Two-sided 95% points t_{0.975, ν} (any statistics table; scipy.stats.t.ppf).
        for (df, t) in [
            (1.0, 12.706_204_736),
            (2.0, 4.302_652_730),
            (4.0, 2.776_445_105),
            (10.0, 2.228_138_852),
            (100.0, 1.983_971_519),
        ] {
            let q = student_t_quantile(0.975, df);
            assert!((q - t).abs() < 1e-8 * t, "df {df}: {q} vs {t}");
            assert!((student_t_cdf(-t, df) - 0.025).abs() < 1e-10);
        }
        assert!((incomplete_beta(2.0, 3.0, 0.4) - 0.5248).abs() < 1e-12);
    }

    #[test]
    fn median_of_is_the_median_bit_for_bit() {
        let mut next = crate::test_rng::xorshift64(0x2545f4914f6cdd1du64);
        for case in 0..40 {
            let n = [40_000, 40_001, 100_000, 250_001][case % 4] + case;
            let values: Vec<f64> = (0..n)
                .map(|i| {
                    let r = (next() >> 11) as f64 / (1u64 << 53) as f64;
                    match case % 5 {
                        // A run's periods: a drifting level and noise.
                        0 => 1.48 + 1e-6 * i as f64 / n as f64 + 1e-7 * (r - 0.5),
                        // Few distinct values, many ties (counts).
                        1 => (r * 7.0).floor() - 3.0,
                        // Signed zeros and sorted order (worst for a strided sample).
                        2 => {
                            if i % 3 == 0 {
                                -0.0
                            } else {
                                i as f64 - n as f64 / 2.0
                            }
                        }
                        // Residuals with outliers.
                        3 => (r - 0.5) * if i % 1000 == 0 { 1e6 } else { 1.0 },
                        // Periodic with the sample's stride: the bracket misses.
                        _ => {
                            if i % (n / 4096) == 0 {
                                1e9
                            } else {
                                r
                            }
                        }
                    }
                })
                .collect();
            let expected = median(&mut values.clone());
            let got = median_of(values.iter().copied());
            assert_eq!(
                got.to_bits(),
                expected.to_bits(),
                "case {case}: {got} vs {expected}"
            );
            let got = median_of_mapped(&values, |v| v);
            assert_eq!(
                got.to_bits(),
                expected.to_bits(),
                "case {case}: {got} vs {expected}"
            );
            let expected = median(&mut values.iter().map(|v| (v - 0.25).abs()).collect::<Vec<_>>());
            let got = median_of_mapped(&values, |v| (v - 0.25).abs());
            assert_eq!(
                got.to_bits(),
                expected.to_bits(),
                "case {case}, mapped: {got} vs {expected}"
            );
        }
        assert!(median_of(std::iter::empty()).is_nan());
        assert_eq!(median_of([2.0, 1.0].into_iter()), 1.5);
    }

    #[test]
    fn median_of_even_and_odd() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
