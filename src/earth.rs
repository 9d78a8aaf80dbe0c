//! Earth rate and lock-in: the two quantities of the paper that are not
//! scale-factor terms, in numbers only (words are the presentation's).
//!
//! **Earth rate and bias.** A vertical sensitive axis at latitude φ sees
//! the vertical component of the Earth's rate, Ω_e = Ω_E·sin φ, with Ω_E the
//! sidereal rate 15.041 067 deg/h (the paper: Ω_e = 7.1 deg/h at its site).
//! The run's mean output Ω_m (Eq. 4) is Ω_e plus the drift ΔΩ_d, so the
//! bias is Ω_m − Ω_e (the paper: 7.365 − 7.1 deg/h, "caused by the
//! non-horizontal installation"). If all of it is a tilt δ of the axis in
//! the meridian, Ω_E·sin(φ + δ) ≈ Ω_e + δ·Ω_E·cos φ gives
//! δ = (Ω_m − Ω_e)/(Ω_E·cos φ) rad.
//!
//! **Its uncertainty.** Ω_m = Φ/D is the output angle Φ = Σ ω_i T_i over
//! the run's duration D. Under the noise model of [`crate::uncertainty`]
//! (white angle noise σ_φ per sample, angle random walk of variance rate q)
//! the angle read at the end and at the start each carries its own white
//! noise, and the walk adds q·D between them, so
//! Var(Φ) = 2σ_φ² + q·D (arcsec²) and
//! Var(Ω_m) = (2σ_φ² + q·D)/D² (arcsec/s)² = (deg/h)² (1 arcsec/s = 1
//! deg/h). The 95% interval is Ω_m − Ω_e ± 1.96·√Var(Ω_m). It is the noise
//! of the mean only: the latitude is taken as exact, and the scale-factor
//! change (a few ppm of Ω_r, inside Ω_m by Eq. 4) is not separated from
//! the drift, as in the paper.
//!
//! **Lock-in.** Eq. (1): Δν = KΩ·√(1 − (Ω₁/KΩ)²) + Δν_d. The paper
//! neglects (Ω₁/KΩ)² (Ω₁/K ≈ 100 deg/h, Ω ≥ 100 deg/s: ≤ 0.077 ppm);
//! [`lock_in_ppm`] is that number and [`lock_in_sfc_ppm`] the exact
//! scale-factor term √(1 − (Ω₁/KΩ)²) − 1 (about half of it, negative).

pub use crate::units::EARTH_RATE_DEG_H;
use crate::units::{ARCSEC_PER_RAD, PPM};

/// The normal quantile of a two-sided 95% interval.
const Z95: f64 = 1.959_963_984_540_054;

/// Ω_e = Ω_E·sin φ (deg/h), the Earth rate seen by a vertical axis.
pub fn vertical_earth_rate_deg_h(latitude_deg: f64) -> f64 {
    EARTH_RATE_DEG_H * latitude_deg.to_radians().sin()
}

/// The Earth rate, the bias and the tilt of one run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EarthRate {
    /// φ (deg).
    pub latitude_deg: f64,
    /// Ω_e = Ω_E·sin φ (deg/h).
    pub earth_rate_deg_h: f64,
    /// Ω_m − Ω_e (deg/h).
    pub bias_deg_h: f64,
    /// Standard error of Ω_m under the noise model (deg/h).
    pub bias_stderr_deg_h: f64,
    /// 95% interval of Ω_m − Ω_e (deg/h).
    pub bias_ci95: [f64; 2],
    /// δ = (Ω_m − Ω_e)/(Ω_E·cos φ) (arcsec), if it is all tilt in the
    /// meridian; `None` at a pole, where a tilt changes Ω_e only to second
    /// order.
    pub implied_tilt_arcsec: Option<f64>,
    /// 95% interval of δ (arcsec).
    pub implied_tilt_ci95: Option<[f64; 2]>,
}

/// Standard error of Ω_m = Φ/D (deg/h) with white angle noise σ_φ
/// (arcsec), angle random walk q (arcsec²/s) and duration D (s):
/// √(2σ_φ² + q·D)/D.
pub fn mean_rate_stderr_deg_h(
    white_arcsec: f64,
    random_walk_arcsec2_per_s: f64,
    duration_s: f64,
) -> f64 {
    (2.0 * white_arcsec * white_arcsec + random_walk_arcsec2_per_s * duration_s).sqrt() / duration_s
}

/// The Earth rate at `latitude_deg` against the mean output `mean_rate_deg_h`
/// of a run of `duration_s` with the noise (σ_φ, q).
pub fn earth_rate(
    latitude_deg: f64,
    mean_rate_deg_h: f64,
    white_arcsec: f64,
    random_walk_arcsec2_per_s: f64,
    duration_s: f64,
) -> EarthRate {
    let earth_rate_deg_h = vertical_earth_rate_deg_h(latitude_deg);
    let bias = mean_rate_deg_h - earth_rate_deg_h;
    let stderr = mean_rate_stderr_deg_h(white_arcsec, random_walk_arcsec2_per_s, duration_s);
    let half = Z95 * stderr;
    let horizontal = EARTH_RATE_DEG_H * latitude_deg.to_radians().cos();
    let tilt = |rate: f64| rate / horizontal * ARCSEC_PER_RAD;
    let at_pole = horizontal.abs() < 1e-9 * EARTH_RATE_DEG_H;
    EarthRate {
        latitude_deg,
        earth_rate_deg_h,
        bias_deg_h: bias,
        bias_stderr_deg_h: stderr,
        bias_ci95: [bias - half, bias + half],
        implied_tilt_arcsec: (!at_pole).then(|| tilt(bias)),
        implied_tilt_ci95: (!at_pole).then(|| {
            let (a, b) = (tilt(bias - half), tilt(bias + half));
            [a.min(b), a.max(b)]
        }),
    }
}

/// The term the paper neglects, (Ω₁/KΩ_r)² (ppm), with the lock-in
/// threshold Ω₁/K and the rotation rate Ω_r both in deg/h.
pub fn lock_in_ppm(lock_in_deg_h: f64, rotation_rate_deg_h: f64) -> f64 {
    let x = lock_in_deg_h / rotation_rate_deg_h;
    x * x * PPM
}

/// The exact lock-in term of the scale factor, √(1 − (Ω₁/KΩ_r)²) − 1
/// (ppm); `None` when Ω_r is inside the lock-in band (Ω₁/K ≥ Ω_r).
pub fn lock_in_sfc_ppm(lock_in_deg_h: f64, rotation_rate_deg_h: f64) -> Option<f64> {
    let x = lock_in_deg_h / rotation_rate_deg_h;
    // −x²/(1 + √(1 − x²)): the same number without the cancellation.
    (x.abs() < 1.0).then(|| -x * x / (1.0 + (1.0 - x * x).sqrt()) * PPM)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's site: Ω_e = 7.1 deg/h, Ω_m = 7.365 deg/h.
    #[test]
    fn paper_earth_rate_and_bias() {
        let latitude = (7.1 / EARTH_RATE_DEG_H).asin().to_degrees();
        assert!((latitude - 28.166).abs() < 1e-3, "{latitude}");
        assert!((vertical_earth_rate_deg_h(latitude) - 7.1).abs() < 1e-12);
        // The paper's run: 29018 s; noise of the order the tool finds for it.
        let e = earth_rate(latitude, 7.365, 0.5, 1e-4, 29_018.0);
        assert!((e.bias_deg_h - 0.265).abs() < 1e-12, "{}", e.bias_deg_h);
        // δ = 0.265/(15.041067·cos 28.166°) rad = 0.01998 rad ≈ 4121″.
        let tilt = e.implied_tilt_arcsec.unwrap();
        let expected = 0.265 / (EARTH_RATE_DEG_H * latitude.to_radians().cos()) * ARCSEC_PER_RAD;
        assert!(
            (tilt - expected).abs() < 1e-9 && (tilt - 4121.0).abs() < 2.0,
            "{tilt}"
        );
        // √(2·0.25 + 1e-4·29018)/29018 = 6.35e-5 deg/h.
        let se = ((0.5 + 2.9018_f64).sqrt()) / 29_018.0;
        assert!(
            (e.bias_stderr_deg_h - se).abs() < 1e-15,
            "{}",
            e.bias_stderr_deg_h
        );
        assert!(e.bias_ci95[0] < 0.265 && 0.265 < e.bias_ci95[1]);
        assert!(((e.bias_ci95[1] - e.bias_ci95[0]) / 2.0 - 1.96 * se).abs() < 1e-8);
        let [lo, hi] = e.implied_tilt_ci95.unwrap();
        assert!(lo < tilt && tilt < hi);
    }

    #[test]
    fn earth_rate_at_the_equator_and_poles() {
        assert_eq!(vertical_earth_rate_deg_h(0.0), 0.0);
        assert!((vertical_earth_rate_deg_h(90.0) - EARTH_RATE_DEG_H).abs() < 1e-12);
        assert!((vertical_earth_rate_deg_h(-90.0) + EARTH_RATE_DEG_H).abs() < 1e-12);
        let pole = earth_rate(90.0, 15.0, 0.5, 1e-4, 3600.0);
        assert_eq!(pole.implied_tilt_arcsec, None);
        // At the equator a 1 deg/h bias is a tilt of 1/15.041067 rad.
        let equator = earth_rate(0.0, 1.0, 0.5, 1e-4, 3600.0);
        let tilt = equator.implied_tilt_arcsec.unwrap();
        assert!(
            (tilt - ARCSEC_PER_RAD / EARTH_RATE_DEG_H).abs() < 1e-6,
            "{tilt}"
        );
    }

    /// Eq. (1): Ω₁/K ≈ 100 deg/h, Ω ≥ 100 deg/s → (Ω₁/KΩ)² ≤ 0.077 ppm.
    #[test]
    fn paper_lock_in_term() {
        // (100/360 000)²·1e6 = 0.077 160 49 ppm: the paper's 0.077 to its digits.
        let ppm = lock_in_ppm(100.0, 100.0 * 3600.0);
        assert!((ppm - 0.077_160_49).abs() < 1e-8, "{ppm}");
        assert!((ppm - 0.077).abs() < 5e-4, "{ppm}");
        let exact = lock_in_sfc_ppm(100.0, 100.0 * 3600.0).unwrap();
        assert!((exact + ppm / 2.0).abs() < 1e-8, "{exact}");
        // The paper's run turns at 243.35 deg/s: 0.013 ppm.
        let run = lock_in_ppm(100.0, 243.35 * 3600.0);
        assert!((run - 0.01303).abs() < 1e-4, "{run}");
        assert_eq!(lock_in_ppm(0.0, 876_060.0), 0.0);
        assert_eq!(lock_in_sfc_ppm(0.0, 876_060.0), Some(0.0));
        assert_eq!(lock_in_sfc_ppm(400.0, 300.0), None);
        let near = lock_in_sfc_ppm(0.6, 1.0).unwrap();
        assert!((near - ((1.0 - 0.36_f64).sqrt() - 1.0) * 1e6).abs() < 1e-6);
    }
}
