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
use crate::units::ARCSEC_PER_REV;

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

/// The output rate ω_i (deg/h) of a run (Eq. 4, or as given for the rate
/// form), with the K_n used and where it came from.
pub fn output_rate_of(run: &Run, settings: &Settings) -> Result<(Vec<f64>, Option<f64>, KnSource)> {
    let name = run.name.as_str();
    match (run.form, &run.count, &run.rate_deg_h) {
        (RunForm::TimeRate, _, Some(rate)) => Ok((rate.clone(), None, KnSource::NotNeeded)),
        (_, Some(count), _) => {
            let (kn, source) = match (settings.kn_pulse_per_arcsec, run.kn_from_file) {
                (Some(kn), _) => (kn, KnSource::User),
                (None, Some(kn)) => (kn, KnSource::File),
                (None, None) => {
                    return Err(Error::file(ErrorKind::Settings,
                        name,
                        "no nominal scale factor K_n for this count run; give it with --kn PULSE_PER_ARCSEC (on the page: the K_n field), or add a comment line \"# kn = 2.1442501069\" to the file",
                    ))
                }
            };
            if let Err(problem) = check_kn(kn) {
                return Err(Error::file(ErrorKind::Settings, name, problem.to_string()));
            }
            Ok((
                output_rate_deg_h(count, &run.period_s, kn),
                Some(kn),
                source,
            ))
        }
        _ => Err(Error::file(
            ErrorKind::Value,
            name,
            "the run has neither counts nor rates",
        )),
    }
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
    fn rate_of_eq4() {
        let kn = 2.1442501069;
        // One pulse above nominal in 1.5 s: 1/(K_n·1.5) deg/h.
        let w = output_rate_deg_h(&[kn * ARCSEC_PER_REV + 1.0], &[1.5], kn);
        assert!((w[0] - 1.0 / (kn * 1.5)).abs() < 1e-9);
    }
}
