//! Stage 3, the paper's series: output rate (Eq. 4) → time → mean output →
//! angle-time curve (Eq. 6). Definitions and units: docs/DESIGN.md §1.
//!
//! | quantity | definition | unit |
//! |---|---|---|
//! | ω_i | (N_i − K_n·1296000)/(K_n·T_i) | deg/h |
//! | t_i | T_1 + … + T_i | s |
//! | Ω_m | Σ ω_i T_i / Σ T_i | deg/h |
//! | Θ_i | Σ_{j≤i} (ω_j − Ω_m) T_j | arcsec |
//!
//! deg/h and arcsec/s are numerically identical, so ω·T is an angle in
//! arcsec.

use crate::error::{Error, ErrorKind, Result};
use crate::ingest::{Run, RunForm};
use crate::passes::for_each_block;
use crate::settings::{check_kn, KnSource, Settings};
use crate::stats::median_of_mapped;
use crate::units::ARCSEC_PER_REV;
use serde::Serialize;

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

/// The whole-pulse count N_i that gives the rate ω_i (deg/h) of Eq. (4)
/// over a revolution of `period_s` with `kn_pulse_per_arcsec`: the count
/// of [`output_rate_deg_h`] made again, to the pulse.
pub fn count_of_rate(rate_deg_h: f64, period_s: f64, kn_pulse_per_arcsec: f64) -> f64 {
    (rate_deg_h * (kn_pulse_per_arcsec * period_s) + kn_pulse_per_arcsec * ARCSEC_PER_REV).round()
}

/// Whether every count is [`count_of_rate`] of its rate, bit for bit (whole
/// pulses, as counters give): the counts can then be dropped beside the
/// rates and made again from them ([`counts_of_rates`]).
pub fn counts_recoverable(
    count: &[f64],
    rate_deg_h: &[f64],
    period_s: &[f64],
    kn_pulse_per_arcsec: f64,
) -> bool {
    count.len() == rate_deg_h.len()
        && count.len() == period_s.len()
        && count
            .iter()
            .zip(rate_deg_h.iter().zip(period_s))
            .all(|(n, (&w, &t))| n.to_bits() == count_of_rate(w, t, kn_pulse_per_arcsec).to_bits())
}

/// The counts of the rates ([`count_of_rate`] of each).
pub fn counts_of_rates(rate_deg_h: &[f64], period_s: &[f64], kn_pulse_per_arcsec: f64) -> Vec<f64> {
    rate_deg_h
        .iter()
        .zip(period_s)
        .map(|(&w, &t)| count_of_rate(w, t, kn_pulse_per_arcsec))
        .collect()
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

/// Rows between the stored sums of an [`AngleTimeCurve`].
const CURVE_CHECKPOINT_ROWS: usize = 4096;

/// The angle-time curve Θ_i of Eq. (6), computed as it is visited from the
/// rates and periods it sums: the values of [`angle_time_curve_arcsec`],
/// bit for bit, without its array. The running sum is kept every
/// [`CURVE_CHECKPOINT_ROWS`] rows (2 kB for a million revolutions), so a
/// visit may start anywhere. The fits of a long run hold the rates, periods
/// and times, not Θ as well (a quarter less memory; bench/README.md, item 26).
#[derive(Debug, Clone)]
pub struct AngleTimeCurve<'a> {
    rate_deg_h: &'a [f64],
    period_s: &'a [f64],
    mean_rate_deg_h: f64,
    /// The sum before row k·[`CURVE_CHECKPOINT_ROWS`].
    checkpoints: Vec<f64>,
}

impl<'a> AngleTimeCurve<'a> {
    /// Θ of `rate_deg_h` and `period_s` about Ω_m = `mean_rate_deg_h`.
    pub fn new(rate_deg_h: &'a [f64], period_s: &'a [f64], mean_rate_deg_h: f64) -> Self {
        let rows = rate_deg_h.len().min(period_s.len());
        let (rate_deg_h, period_s) = (&rate_deg_h[..rows], &period_s[..rows]);
        let mut checkpoints = Vec::with_capacity(rows / CURVE_CHECKPOINT_ROWS + 1);
        let mut theta = 0.0;
        for (rates, periods) in rate_deg_h
            .chunks(CURVE_CHECKPOINT_ROWS)
            .zip(period_s.chunks(CURVE_CHECKPOINT_ROWS))
        {
            checkpoints.push(theta);
            theta = rates
                .iter()
                .zip(periods)
                .fold(theta, |theta, (&r, &t)| theta + (r - mean_rate_deg_h) * t);
        }
        AngleTimeCurve {
            rate_deg_h,
            period_s,
            mean_rate_deg_h,
            checkpoints,
        }
    }

    /// Revolutions.
    pub fn len(&self) -> usize {
        self.rate_deg_h.len()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.rate_deg_h.is_empty()
    }

    /// Θ_i (arcsec) for i = `start`, `start` + 1, … to the end.
    pub fn values_from(&self, start: usize) -> impl Iterator<Item = f64> + 'a {
        let mean = self.mean_rate_deg_h;
        let start = start.min(self.len());
        let from = start / CURVE_CHECKPOINT_ROWS * CURVE_CHECKPOINT_ROWS;
        let theta = self
            .checkpoints
            .get(start / CURVE_CHECKPOINT_ROWS)
            .copied()
            .unwrap_or(0.0);
        self.rate_deg_h[from..]
            .iter()
            .zip(&self.period_s[from..])
            .scan(theta, move |theta, (&r, &t)| {
                *theta += (r - mean) * t;
                Some(*theta)
            })
            .skip(start - from)
    }

    /// Θ_i (arcsec) of every revolution, in order.
    pub fn values(&self) -> impl Iterator<Item = f64> + 'a {
        self.values_from(0)
    }

    /// Θ as an array: [`angle_time_curve_arcsec`].
    pub fn to_vec(&self) -> Vec<f64> {
        angle_time_curve_arcsec(self.rate_deg_h, self.period_s, self.mean_rate_deg_h)
    }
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

/// t_n = T_1 + … + T_n (s): the last of [`cumulative_time_s`], bit for bit.
pub fn total_time_s(period_s: &[f64]) -> f64 {
    let mut t = 0.0;
    for_each_block(0..period_s.len(), |b| {
        t = period_s[b].iter().fold(t, |t, &p| t + p);
    });
    t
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
                    return Err(Error::file(ErrorKind::Settings,
                        name,
                        "no nominal scale factor K_n for this count run; set K_n (pulse/arcsec), or add a comment line \"# kn = 2.1442501069\" to the file",
                    ))
                }
            };
            if let Err(problem) = check_kn(kn) {
                return Err(Error::file(ErrorKind::Settings, name, problem.to_string()));
            }
            let rate = output_rate_deg_h(count, &run.period_s, kn);
            check_plausible_rates(run, &rate, Some(kn))?;
            Ok((rate, Some(kn), source))
        }
        _ => Err(Error::file(
            ErrorKind::Value,
            name,
            "the run has neither counts nor rates",
        )),
    }
}

/// Relative difference between the K_n used and the K_n the counts imply
/// above which the report warns: the counts give K_n to ~1e-5 (the gyro's
/// own output is a few deg/h against the turntable's ~876 000 deg/h), and
/// an error above ~1e-4 already couples the turntable's period jitter into
/// the rates, moving ΔSFC1, ΔSFC2 and α (docs/DESIGN.md §1).
pub const KN_CHECK_TOLERANCE: f64 = 1e-3;

/// The K_n used beside the K_n a count run's own counts imply.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KnCheck {
    /// K_n used for Eq. (4) (pulse/arcsec).
    pub kn_used: f64,
    /// median(N_i) / 1 296 000 (pulse/arcsec): exact but for the gyro's own
    /// output, a relative ~Ω_in·T/1 296 000 ≈ 1e-5.
    pub kn_from_counts: f64,
    /// kn_used / kn_from_counts − 1.
    pub relative_difference: f64,
    /// A sentence when the two differ by more than [`KN_CHECK_TOLERANCE`].
    pub warning: Option<String>,
}

/// Checks K_n against the counts (`None` without counts or K_n).
pub fn kn_check(count: &[f64], kn_used: f64) -> Option<KnCheck> {
    if count.is_empty() || !(kn_used.is_finite() && kn_used > 0.0) {
        return None;
    }
    let kn_from_counts = median_of_mapped(count, |v| v) / ARCSEC_PER_REV;
    if !(kn_from_counts.is_finite() && kn_from_counts > 0.0) {
        return None;
    }
    let relative_difference = kn_used / kn_from_counts - 1.0;
    let warning = (relative_difference.abs() > KN_CHECK_TOLERANCE).then(|| {
        format!(
            "K_n = {} pulse/arcsec differs by {}% from the K_n the counts imply ({} pulse/arcsec = median count / 1 296 000): a typo or another gyro's K_n? A K_n error couples the turntable's period jitter into the rates and moves ΔSFC1, ΔSFC2 and α",
            crate::format::given(kn_used),
            crate::format::sig(100.0 * relative_difference, 3),
            crate::format::sig(kn_from_counts, 8)
        )
    });
    Some(KnCheck {
        kn_used,
        kn_from_counts,
        relative_difference,
        warning,
    })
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
    use crate::format::sig;
    let name = run.name.as_str();
    if let Some(k) = rate_deg_h.iter().position(|w| !w.is_finite()) {
        return Err(Error::at_line(
            ErrorKind::Value,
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
                crate::format::given(kn),
            )
        }
        None => format!(
            "the output rates (median |ω| = {} deg/h) are {} of the turntable's own rate ({} deg/h); expected the gyro's output beyond the turntable's rotation (Eq. 4), a few deg/h: check the rate column and its unit (deg/h)",
            sig(typical_rate, 6),
            if relative.is_finite() { format!("{}×", sig(relative, 3)) } else { "far more than".to_string() },
            sig(turntable_deg_h, 6),
        ),
    };
    Err(Error::file(
        ErrorKind::Units,
        name,
        format!("implausible run: {expected}"),
    ))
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
    fn the_curve_visited_is_the_curve_stored() {
        // Rates and periods with many significant digits, so that any other
        // order of the sums would show in the last bits.
        let rows = 3 * CURVE_CHECKPOINT_ROWS + 123;
        let rate: Vec<f64> = (0..rows)
            .map(|i| 7.0 + (i as f64 * 0.7311).sin() * 0.0123 + 1e-3 * (i % 17) as f64)
            .collect();
        let period: Vec<f64> = (0..rows)
            .map(|i| 1.48 + 1e-7 * (i as f64 * 1.618).cos())
            .collect();
        let m = mean_rate_deg_h(&rate, &period);
        let stored = angle_time_curve_arcsec(&rate, &period, m);
        let curve = AngleTimeCurve::new(&rate, &period, m);
        assert_eq!(curve.len(), rows);
        assert_eq!(curve.values().collect::<Vec<_>>(), stored);
        for start in [
            0,
            1,
            CURVE_CHECKPOINT_ROWS - 1,
            CURVE_CHECKPOINT_ROWS,
            2 * CURVE_CHECKPOINT_ROWS + 7,
            rows - 1,
            rows,
        ] {
            let visited: Vec<f64> = curve.values_from(start).collect();
            assert_eq!(visited, stored[start..], "from row {start}");
        }
        assert_eq!(curve.to_vec(), stored);
    }

    #[test]
    fn rate_of_eq4() {
        let kn = 2.1442501069;
        // One pulse above nominal in 1.5 s: 1/(K_n·1.5) deg/h.
        let w = output_rate_deg_h(&[kn * ARCSEC_PER_REV + 1.0], &[1.5], kn);
        assert!((w[0] - 1.0 / (kn * 1.5)).abs() < 1e-9);
    }
}
