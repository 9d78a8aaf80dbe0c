//! Fast Monte Carlo check of the 95% intervals and the verdicts (the full
//! study is `rlg-sfc validate --runs 200`; its figures are in docs/METHODS.md).
//!
//! With 27 runs the binomial spread of a 95% coverage is ±4%, so the bands
//! here are loose: they catch an interval that is badly wrong (as the naive
//! s²(JᵀJ)⁻¹ one is), not a few percent.

use rlg_sfc::validation::{coverage_study, no_exponential_rejection, paper_like_kept, study_specs};

#[test]
fn intervals_cover_the_truth_and_naive_ones_do_not() {
    let study = coverage_study(&study_specs(27, 5000));
    assert_eq!(study.failed, 0);
    for (name, c) in [
        ("α", study.alpha_per_s),
        ("ΔSFC1", study.dsfc1_ppm_per_h),
        ("ΔSFC2", study.dsfc2_ppm),
    ] {
        assert!(c.fraction() >= 0.85, "{name}: coverage {}", c.fraction());
        assert!(
            c.fraction_naive() <= 0.35,
            "{name}: naive coverage {}",
            c.fraction_naive()
        );
        assert!(
            (0.6..1.4).contains(&c.rms_z()),
            "{name}: RMS z {}",
            c.rms_z()
        );
    }
}

#[test]
fn verdicts_drop_a_missing_exponential_and_keep_the_papers_terms() {
    let (rejected, analysed) = no_exponential_rejection(20, 7000);
    assert!(
        rejected as f64 >= 0.8 * analysed as f64,
        "{rejected}/{analysed}"
    );
    let (kept, analysed) = paper_like_kept(20, 9000);
    assert!(kept as f64 >= 0.9 * analysed as f64, "{kept}/{analysed}");
}

/// The angle random walk estimated from the residuals is unbiased within 3%
/// over white angle noise 0.2–0.8″ and ARW 0.0007–0.004 deg/√h (the first
/// residual, not a difference of two noise samples, once biased it +5%).
/// 16 runs per combination, 144 in all: the tolerance of each combination
/// is the larger of 3% and three standard errors of its mean ratio, and the
/// pooled mean must be within 3%.
#[test]
fn arw_estimate_is_unbiased_over_noise_levels() {
    use rlg_sfc::pipeline::analyze_run_owned;
    use rlg_sfc::settings::Settings;
    use rlg_sfc::simulate::{simulate, SimulationSpec};
    let mut all = Vec::new();
    let mut seed = 40_000;
    for white in [0.2, 0.4, 0.8] {
        for arw in [0.0007, 0.002, 0.004] {
            let ratios: Vec<f64> = (0..16)
                .map(|_| {
                    seed += 1;
                    let mut spec = SimulationSpec::paper_like(seed);
                    spec.white_angle_noise_arcsec = white;
                    spec.arw_deg_per_sqrt_h = arw;
                    let run = simulate(&spec).to_run("arw.csv");
                    let a = analyze_run_owned(run, &Settings::default()).expect("analysed");
                    a.noise.arw_deg_per_sqrt_h() / arw
                })
                .collect();
            let n = ratios.len() as f64;
            let mean = ratios.iter().sum::<f64>() / n;
            let sd = (ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let tolerance = (3.0 * sd / n.sqrt()).max(0.03);
            eprintln!(
                "white {white}″ ARW {arw}: mean ratio {mean:.4} ± {:.4} (sd {sd:.3})",
                sd / n.sqrt()
            );
            assert!(
                (mean - 1.0).abs() < tolerance,
                "white {white}, ARW {arw}: mean ratio {mean} (tolerance {tolerance})"
            );
            all.extend(ratios);
        }
    }
    let pooled = all.iter().sum::<f64>() / all.len() as f64;
    eprintln!("pooled mean ratio {pooled:.4} over {} runs", all.len());
    assert!((pooled - 1.0).abs() < 0.03, "pooled mean ratio {pooled}");
}
