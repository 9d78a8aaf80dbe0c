//! Fast Monte Carlo check of the 95% intervals and the verdicts (the full
//! study is `rlg-sfc validate --runs 200`; its figures are in the README).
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
