//! Allan deviation: NIST reference values, statistics of the confidence
//! intervals, and gyro noise identification on simulated runs.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rlg_sfc::allan::{
    allan_curve, confidence_interval, identify_noise, noise_figures, non_overlapping_adev,
    overlapping_adev, AllanPoint, NoiseFigures, PointReadings,
};

mod common;
use common::rel;

/// NIST SP 1065 §12.1 "1000-point" test data: n(i+1) = 16807·n(i) mod
/// 2147483647, n(0) = 1234567890, values n(i)/2147483647, i in `range`.
fn nbs_data(range: std::ops::Range<usize>) -> Vec<f64> {
    let mut n: u64 = 1_234_567_890;
    let mut out = Vec::new();
    for i in 0..range.end {
        if i >= range.start {
            out.push(n as f64 / 2_147_483_647.0);
        }
        n = 16807 * n % 2_147_483_647;
    }
    out
}

#[test]
fn nbs_1000_point_reference_values() {
    // SP 1065 Table 31 (Stable32): the reference uses n(0)..n(999), i.e.
    // the seed 1234567890 itself is the first value.
    let y = nbs_data(0..1000);
    assert_eq!(y.len(), 1000);
    let overlapping = [(1, 2.922319e-01), (10, 9.159953e-02), (100, 3.241343e-02)];
    let normal = [(1, 2.922319e-01), (10, 9.965736e-02), (100, 3.897804e-02)];
    for (m, want) in overlapping {
        let p = overlapping_adev(&y, 1.0, m).unwrap();
        assert!(
            rel(p.adev, want) < 1e-6,
            "overlapping m={m}: {} vs {want}",
            p.adev
        );
        assert_eq!(p.n_terms, 1000 - 2 * m + 1);
        assert_eq!(p.tau_s, m as f64);
    }
    for (m, want) in normal {
        let p = non_overlapping_adev(&y, 1.0, m).unwrap();
        assert!(
            rel(p.adev, want) < 1e-6,
            "non-overlapping m={m}: {} vs {want}",
            p.adev
        );
        assert_eq!(p.n_terms, 1000 / m - 1);
    }
    // n(1)..n(1000) does not reproduce the table (2.923406e-01 at τ = 1).
    let shifted = nbs_data(1..1001);
    let p = overlapping_adev(&shifted, 1.0, 1).unwrap();
    assert!(rel(p.adev, 2.922319e-01) > 1e-4);
    assert!(rel(p.adev, 2.923406e-01) < 1e-6);
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

fn white(n: usize, sigma: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| 5.0 + sigma * normal(&mut rng)).collect()
}

#[test]
fn white_noise_follows_sigma_over_sqrt_tau() {
    let (sigma, tau0) = (0.4, 1.48);
    let y = white(20_000, sigma, 11);
    let curve = allan_curve(&y, tau0);
    // m = 1, 2, …, 4096 ≤ n/3.
    assert_eq!(curve.len(), 13);
    assert_eq!(curve.last().unwrap().m, 4096);
    let mut outside95 = 0;
    for p in &curve {
        let truth = sigma / (p.m as f64).sqrt();
        assert!(p.ci68[0] < p.adev && p.adev < p.ci68[1]);
        assert!(p.ci95[0] < p.ci68[0] && p.ci68[1] < p.ci95[1]);
        if !(p.ci95[0] <= truth && truth <= p.ci95[1]) {
            outside95 += 1;
        }
        let ci999 = confidence_interval(p.adev, p.edf, 0.999);
        assert!(
            ci999[0] <= truth && truth <= ci999[1],
            "m={}: {} vs {truth}",
            p.m,
            p.adev
        );
    }
    assert!(
        outside95 <= 1,
        "{outside95} of {} points outside their 95% interval",
        curve.len()
    );
}

#[test]
fn ci95_covers_truth_in_about_95_percent_of_trials() {
    let (sigma, n, m) = (1.0, 1024, 16);
    let truth = sigma / (m as f64).sqrt();
    let (mut covered95, mut covered68) = (0, 0);
    let trials = 400;
    for seed in 0..trials {
        let y = white(n, sigma, 1000 + seed);
        let p = overlapping_adev(&y, 1.0, m).unwrap();
        covered95 += (p.ci95[0] <= truth && truth <= p.ci95[1]) as usize;
        covered68 += (p.ci68[0] <= truth && truth <= p.ci68[1]) as usize;
    }
    let f95 = covered95 as f64 / trials as f64;
    let f68 = covered68 as f64 / trials as f64;
    eprintln!("coverage: 95% interval {f95:.4}, 68% interval {f68:.4}");
    // Binomial σ at 400 trials: 1.1 % (95 %), 2.3 % (68 %).
    assert!((0.92..=0.98).contains(&f95), "95% coverage {f95}");
    assert!((0.61..=0.75).contains(&f68), "68% coverage {f68}");
}

/// Rates of a gyro with white angle noise σ_φ (arcsec) at each trigger and
/// angle random walk N (deg/√h), one sample per τ0 s, in deg/h.
fn gyro_rates(n: usize, tau0: f64, sigma_phi: f64, arw: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sigma_w = arw / (tau0 / 3600.0).sqrt();
    let mut prev = sigma_phi * normal(&mut rng);
    (0..n)
        .map(|_| {
            let phi = sigma_phi * normal(&mut rng);
            let r = 7.365 + (phi - prev) / tau0 + sigma_w * normal(&mut rng);
            prev = phi;
            r
        })
        .collect()
}

#[test]
fn white_angle_noise_and_arw_are_recovered() {
    // Paper-like run: 19615 revolutions of 1.48 s, 0.4″ trigger jitter,
    // ARW 0.003 deg/√h (crossover of the two at τ ≈ 15 s).
    let (n, tau0, sigma_phi, arw) = (19_615, 1.4794, 0.4, 0.003);
    for seed in 1..=5 {
        let y = gyro_rates(n, tau0, sigma_phi, arw, seed);
        let f = identify_noise(&y, tau0).unwrap();
        eprintln!(
            "seed {seed}: σφ {:.4}″  N {:.5} deg/√h  B {:.2e}  K {:.2e}  R {:.2e}  χ²/n {:.2}; read σφ {:.4} N {:.5} (slope {:.2} at {:.0} s)",
            f.white_angle_noise_arcsec,
            f.arw_deg_per_sqrt_h,
            f.bias_instability_deg_h,
            f.rate_random_walk_deg_h_per_sqrt_h,
            f.rate_ramp_deg_h_per_h,
            f.fit_reduced_chi2,
            f.read.white_angle_noise_arcsec,
            f.read.arw_deg_per_sqrt_h,
            f.read.arw_slope,
            f.read.arw_tau_s
        );
        assert!(
            rel(f.white_angle_noise_arcsec, sigma_phi) < 0.15,
            "seed {seed}: {f:?}"
        );
        assert!(rel(f.arw_deg_per_sqrt_h, arw) < 0.15, "seed {seed}: {f:?}");
        // The fitted model follows the curve within its statistics.
        assert!(
            f.fit_reduced_chi2 < 3.0,
            "seed {seed}: reduced χ² {}",
            f.fit_reduced_chi2
        );
        // Neither noise is flicker: any floor the fit allows stays below the
        // curve (the last points have edf ≈ 5, so a small one may appear).
        let curve = allan_curve(&y, tau0);
        let floor = rlg_sfc::allan::BIAS_INSTABILITY_FACTOR * f.bias_instability_deg_h;
        assert!(floor < curve.iter().map(|p| p.adev).fold(f64::INFINITY, f64::min));
        // Single-point readings: the shortest-τ white-angle reading is an
        // upper bound (ARW adds ≈ 1 % there), the −1/2 reading is noisier.
        assert!(f.read.white_angle_noise_arcsec > 0.95 * sigma_phi);
        assert!(rel(f.read.white_angle_noise_arcsec, sigma_phi) < 0.1);
        assert!(rel(f.read.arw_deg_per_sqrt_h, arw) < 0.3);
    }
}

#[test]
fn arw_convention_for_pure_white_rate_noise() {
    // White rate noise of RMS σ_w per sample: N = σ_w·√(τ0[h]).
    let (tau0, sigma_w) = (1.48, 0.2);
    let y = white(50_000, sigma_w, 5);
    let want = sigma_w * (tau0 / 3600.0_f64).sqrt();
    let f = identify_noise(&y, tau0).unwrap();
    assert!(
        rel(f.arw_deg_per_sqrt_h, want) < 0.03,
        "{} vs {want}",
        f.arw_deg_per_sqrt_h
    );
    assert!(rel(f.read.arw_deg_per_sqrt_h, want) < 0.05);
    assert!((f.read.arw_slope + 0.5).abs() < 0.1);
    // The read bias instability is σ_min/0.664 at the longest τ: flagged.
    assert!(f.notes.iter().any(|s| s.contains("upper bound")));
}

/// A curve made from the model itself is fitted exactly, all five terms.
#[test]
fn five_term_fit_recovers_an_exact_model_curve() {
    let truth = NoiseFigures {
        arw_deg_per_sqrt_h: 0.002,
        bias_instability_deg_h: 0.003,
        white_angle_noise_arcsec: 0.4,
        rate_random_walk_deg_h_per_sqrt_h: 0.004,
        rate_ramp_deg_h_per_h: 0.0005,
        fit_points: 0,
        fit_rms_log_residual: 0.0,
        fit_reduced_chi2: 0.0,
        read: PointReadings {
            arw_deg_per_sqrt_h: 0.0,
            arw_tau_s: 0.0,
            arw_slope: 0.0,
            bias_instability_deg_h: 0.0,
            bias_tau_s: 0.0,
            white_angle_noise_arcsec: 0.0,
            white_angle_tau_s: 0.0,
            white_angle_slope: 0.0,
        },
        method: String::new(),
        notes: Vec::new(),
    };
    let curve: Vec<AllanPoint> = (0..17)
        .map(|k| {
            let m = 1usize << k;
            let tau_s = 1.48 * m as f64;
            let adev = truth.model_adev(tau_s);
            AllanPoint {
                tau_s,
                adev,
                m,
                n_terms: 1,
                edf: 1e4 / m as f64,
                ci68: [adev; 2],
                ci95: [adev; 2],
            }
        })
        .collect();
    let f = noise_figures(&curve).unwrap();
    for (got, want) in [
        (f.white_angle_noise_arcsec, truth.white_angle_noise_arcsec),
        (f.arw_deg_per_sqrt_h, truth.arw_deg_per_sqrt_h),
        (f.bias_instability_deg_h, truth.bias_instability_deg_h),
        (
            f.rate_random_walk_deg_h_per_sqrt_h,
            truth.rate_random_walk_deg_h_per_sqrt_h,
        ),
        (f.rate_ramp_deg_h_per_h, truth.rate_ramp_deg_h_per_h),
    ] {
        assert!(rel(got, want) < 1e-6, "{got} vs {want}");
    }
    assert!(f.fit_rms_log_residual < 1e-9 && f.fit_reduced_chi2 < 1e-12);
    assert!(
        f.notes.iter().all(|s| !s.contains("not resolved")),
        "{:?}",
        f.notes
    );
}

#[test]
fn allan_point_serializes() {
    let p = overlapping_adev(&white(100, 1.0, 3), 1.5, 4).unwrap();
    let s = serde_json::to_string(&p).unwrap();
    assert!(s.contains("\"tau_s\":6.0") && s.contains("\"ci95\":["));
    let back: AllanPoint = serde_json::from_str(&s).unwrap();
    assert_eq!(back, p);
}
