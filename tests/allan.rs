//! Allan deviation: NIST reference values, statistics of the confidence
//! intervals, and gyro noise identification on simulated runs.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rlg_sfc::allan::{
    allan_curve, allan_curve_with_noise, confidence_interval, edf_allan, edf_overlapping,
    identify_noise, lag1_noise_id, noise_figures, non_overlapping_adev, octave_factors,
    overlapping_adev, AllanPoint, NoiseFigures, PointReadings, PowerLawNoise,
    NOISE_ID_MIN_AVERAGES,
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
                noise: PowerLawNoise::WhiteFm,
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
    assert!(s.contains("\"noise\":\"white_fm\""), "{s}");
    let back: AllanPoint = serde_json::from_str(&s).unwrap();
    assert_eq!(back, p);
}

// ---------------------------------------------------------------------------
// EDF of the noise type identified at each τ

/// Rates of white angle (phase) noise: `y_i = (x_{i+1} − x_i)/τ0` with
/// `x` white of RMS σ_x, so σ²(τ) = 3σ_x²/(mτ0)² at every m.
fn white_pm_rates(n: usize, sigma_x: f64, tau0: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut prev = sigma_x * normal(rng);
    (0..n)
        .map(|_| {
            let x = sigma_x * normal(rng);
            let y = 7.365 + (x - prev) / tau0;
            prev = x;
            y
        })
        .collect()
}

/// `ρ`-free brute force: the differences `D = A u` are linear in the
/// underlying white variables `u`, so with `C = A Aᵀ` the mean of the D_k²
/// has `E = tr C / T`, `Var = 2‖C‖²_F / T²` (Gaussian) and
/// `edf = 2E²/Var = (tr C)² / ‖C‖²_F`.
fn brute_force_edf(rows: &[Vec<f64>]) -> f64 {
    let t = rows.len();
    let (mut trace, mut frob) = (0.0, 0.0);
    for i in 0..t {
        for j in 0..t {
            let c: f64 = rows[i].iter().zip(&rows[j]).map(|(a, b)| a * b).sum();
            if i == j {
                trace += c;
            }
            frob += c * c;
        }
    }
    trace * trace / frob
}

#[test]
fn exact_white_edfs_match_the_full_covariance_of_the_differences() {
    for n in [6usize, 7, 12, 25, 40, 64] {
        for m in 1..=n / 2 {
            let t = n - 2 * m + 1;
            // White FM: u = y (n values), D_k = ȳ_{k+m} − ȳ_k.
            let fm: Vec<Vec<f64>> = (0..t)
                .map(|k| {
                    let mut row = vec![0.0; n];
                    for j in 0..m {
                        row[k + j] -= 1.0 / m as f64;
                        row[k + m + j] += 1.0 / m as f64;
                    }
                    row
                })
                .collect();
            // White PM: u = x (n + 1 values), D_k ∝ x_{k+2m} − 2x_{k+m} + x_k.
            let pm: Vec<Vec<f64>> = (0..t)
                .map(|k| {
                    let mut row = vec![0.0; n + 1];
                    row[k] += 1.0;
                    row[k + m] -= 2.0;
                    row[k + 2 * m] += 1.0;
                    row
                })
                .collect();
            for (noise, rows) in [(PowerLawNoise::WhiteFm, fm), (PowerLawNoise::WhitePm, pm)] {
                let (got, want) = (edf_allan(noise, n, m), brute_force_edf(&rows));
                assert!(
                    rel(got, want) < 1e-12,
                    "{noise:?} n={n} m={m}: {got} vs {want}"
                );
            }
        }
    }
}

/// The exact EDFs are those of the σ̂² that the curve computes: EDF from
/// the Monte Carlo mean and variance of σ̂², `2 E[σ̂²]² / Var σ̂²`, over
/// 6000 series of 64 samples. Its relative standard error is
/// √(2/N + excess kurtosis/N) ≈ √((2 + 12/edf)/6000) ≤ 3.5 % for edf ≥ 2
/// (χ² kurtosis), so the tolerance of 12 % is > 3.4σ.
#[test]
fn exact_white_edfs_match_monte_carlo() {
    let (n, series) = (64, 6000);
    let ms = octave_factors(n);
    for noise in [PowerLawNoise::WhiteFm, PowerLawNoise::WhitePm] {
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        let (mut s1, mut s2) = (vec![0.0; ms.len()], vec![0.0; ms.len()]);
        for _ in 0..series {
            let y = match noise {
                PowerLawNoise::WhitePm => white_pm_rates(n, 1.0, 1.0, &mut rng),
                _ => (0..n).map(|_| normal(&mut rng)).collect(),
            };
            for (j, p) in allan_curve_with_noise(&y, 1.0, noise).iter().enumerate() {
                let v = p.adev * p.adev;
                s1[j] += v;
                s2[j] += v * v;
            }
        }
        for (j, &m) in ms.iter().enumerate() {
            let mean = s1[j] / series as f64;
            let var = s2[j] / series as f64 - mean * mean;
            let mc = 2.0 * mean * mean / var;
            let exact = edf_allan(noise, n, m);
            eprintln!("{noise:?} n={n} m={m}: edf exact {exact:.3}, Monte Carlo {mc:.3}");
            assert!(rel(mc, exact) < 0.12, "{noise:?} m={m}: {mc} vs {exact}");
        }
    }
}

/// Fraction of `series` runs of n samples in which each point's interval
/// contains the true σ(τ), for the curve as computed (identified types),
/// for the white-FM EDF at every τ (exact), and for the white-FM EDF of
/// SP 1065 Table 5 at every τ (what the curve used before).
fn coverage(noise: PowerLawNoise, n: usize, series: usize, seed: u64) -> [Vec<f64>; 3] {
    let (tau0, sigma) = (1.48, 0.4);
    let ms = octave_factors(n);
    let truth: Vec<f64> = ms
        .iter()
        .map(|&m| match noise {
            PowerLawNoise::WhitePm => 3f64.sqrt() * sigma / (m as f64 * tau0),
            _ => sigma / (m as f64).sqrt(),
        })
        .collect();
    let mut hits = [vec![0usize; ms.len()], vec![0; ms.len()], vec![0; ms.len()]];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let inside = |ci: [f64; 2], t: f64| (ci[0] <= t && t <= ci[1]) as usize;
    for _ in 0..series {
        let y = match noise {
            PowerLawNoise::WhitePm => white_pm_rates(n, sigma, tau0, &mut rng),
            _ => (0..n).map(|_| 5.0 + sigma * normal(&mut rng)).collect(),
        };
        let curve = allan_curve(&y, tau0);
        let fixed = allan_curve_with_noise(&y, tau0, PowerLawNoise::WhiteFm);
        assert_eq!(curve.len(), ms.len());
        for j in 0..ms.len() {
            let (p, q) = (&curve[j], &fixed[j]);
            assert_eq!(p.adev, q.adev);
            hits[0][j] += inside(p.ci95, truth[j]);
            hits[1][j] += inside(q.ci95, truth[j]);
            let table5 = edf_overlapping(PowerLawNoise::WhiteFm, n, ms[j]);
            hits[2][j] += inside(confidence_interval(q.adev, table5, 0.95), truth[j]);
        }
    }
    hits.map(|h| h.iter().map(|&k| k as f64 / series as f64).collect())
}

/// The 95 % intervals of the curve cover the truth 93–97 % of the time at
/// every τ on pure white-PM (white angle noise) and pure white-FM (ARW)
/// runs. 1000 series of 4096 samples (m = 1 … 1024): the binomial σ of a
/// true 95 % is 0.69 %, so the band is ±2.9σ.
///
/// Where the EDF is small (< 10: white FM at m = 512, 1024) the χ²
/// interval itself, with the exact EDF, covers more than 95 %: σ̂² is a
/// sum of few, unequally weighted χ² terms, less skewed than χ²(edf).
/// Measured with 20 000–40 000 series: 96.0 % at edf 9.8, 96.9 % at edf 4
/// (m = n/4), 97.4 % at edf 2.7 (m = n/3). There the band is 93–98.5 %
/// (96.9 % ± 2.3σ), which still fails the white-FM EDF on white PM.
///
/// The white-FM EDF at every τ (exact or Table 5) does not pass on white
/// PM: it over-covers from m = 4 on.
#[test]
fn ci95_coverage_with_identified_noise() {
    let (n, series) = (4096, 1000);
    let ms = octave_factors(n);
    for (noise, seed) in [
        (PowerLawNoise::WhitePm, 2024),
        (PowerLawNoise::WhiteFm, 4048),
    ] {
        let [ided, white_fm, table5] = coverage(noise, n, series, seed);
        let edf: Vec<f64> = ms.iter().map(|&m| edf_allan(noise, n, m)).collect();
        eprintln!("{noise:?}, {series} series of {n}: 95% coverage per m");
        eprintln!("  m        identified  white-FM exact  white-FM Table 5");
        for j in 0..ms.len() {
            eprintln!(
                "  {:<8} {:<11.3} {:<15.3} {:.3}",
                ms[j], ided[j], white_fm[j], table5[j]
            );
        }
        for (j, c) in ided.iter().enumerate() {
            let hi = if edf[j] < 10.0 { 0.985 } else { 0.97 };
            assert!(
                (0.93..=hi).contains(c),
                "{noise:?} m={} edf {:.1}: coverage {c}",
                ms[j],
                edf[j]
            );
        }
        if noise == PowerLawNoise::WhitePm {
            for fixed in [&white_fm, &table5] {
                assert!(fixed.iter().any(|c| !(0.93..=0.97).contains(c)));
                assert!(fixed[ms.len() - 1] > 0.99);
            }
        }
    }
}

/// Kasdin–Walter discrete 1/f noise (S ∝ f^−1), the full filter.
fn flicker(n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut h = vec![1.0; n];
    for k in 1..n {
        h[k] = h[k - 1] * (k as f64 - 0.5) / k as f64;
    }
    let w: Vec<f64> = (0..n).map(|_| normal(rng)).collect();
    (0..n)
        .map(|i| (0..=i).map(|k| h[k] * w[i - k]).sum())
        .collect()
}

fn power_law_rates(noise: PowerLawNoise, n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let diff = |x: Vec<f64>| x.windows(2).map(|w| w[1] - w[0]).collect::<Vec<f64>>();
    match noise {
        PowerLawNoise::WhitePm => white_pm_rates(n, 1.0, 1.0, rng),
        PowerLawNoise::FlickerPm => diff(flicker(n + 1, rng)),
        PowerLawNoise::WhiteFm => (0..n).map(|_| normal(rng)).collect(),
        PowerLawNoise::FlickerFm => flicker(n, rng),
        PowerLawNoise::RandomWalkFm => {
            let mut acc = 0.0;
            (0..n)
                .map(|_| {
                    acc += normal(rng);
                    acc
                })
                .collect()
        }
    }
}

/// The lag-1 autocorrelation names each of the five types on long pure
/// series (16 384 samples, three seeds each, at m = 1, 2, 4: ≥ 4096
/// averages), and the unrounded α is within ±0.5 of the truth; on white PM
/// and white FM every point of the curve carries the right type, including
/// those beyond ⌊n/m⌋ ≥ 30 that inherit it.
#[test]
fn lag1_autocorrelation_identifies_each_power_law() {
    let n = 16_384;
    for noise in PowerLawNoise::ALL {
        for seed in 0..3 {
            let mut rng = ChaCha8Rng::seed_from_u64(500 + seed);
            let y = power_law_rates(noise, n, &mut rng);
            for m in [1, 2, 4] {
                let id = lag1_noise_id(&y, m).unwrap();
                assert_eq!(id.noise, noise, "seed {seed} m={m}: {id:?}");
                assert!(
                    (id.alpha - noise.alpha() as f64).abs() < 0.5,
                    "{noise:?} seed {seed} m={m}: {id:?}"
                );
            }
            assert!(lag1_noise_id(&y, n / NOISE_ID_MIN_AVERAGES).is_some());
            assert!(lag1_noise_id(&y, n / NOISE_ID_MIN_AVERAGES + 1).is_none());
            if matches!(noise, PowerLawNoise::WhitePm | PowerLawNoise::WhiteFm) {
                let curve = allan_curve(&y, 1.0);
                assert_eq!(curve.last().unwrap().m, 4096);
                for p in &curve {
                    assert_eq!(p.noise, noise, "seed {seed} m={}", p.m);
                    assert_eq!(p.edf, edf_allan(noise, n, p.m));
                }
            }
        }
    }
}
