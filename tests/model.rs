//! A model fitted on one simulated run corrects a second run simulated with
//! the same terms (issue: "Correct a new run with a saved model").

use rlg_sfc::analysis::{analyze, Settings};
use rlg_sfc::model::{apply_model, SavedModel};
use rlg_sfc::simulate::{simulate, SimulationSpec};

#[test]
fn a_saved_model_corrects_another_run_with_the_same_terms() {
    let first = simulate(&SimulationSpec::paper_like(21)).to_run("first.csv");
    let fitted = analyze(&first, &Settings::default()).expect("first run analysed");
    let model_json = SavedModel::from_analysis(&fitted).to_json();
    let model = SavedModel::from_json("model.json", &model_json).expect("model reads back");
    assert_eq!(model.terms.alpha_per_s, fitted.terms.alpha_per_s);

    let second = simulate(&SimulationSpec::paper_like(22)).to_run("second.csv");
    let corrected = apply_model(&model, &second, &Settings::default()).expect("corrected");
    assert!(corrected.warnings.is_empty(), "{:?}", corrected.warnings);
    // The drift (moving mean over 1/200 of the run) is what the correction
    // removes; the per-revolution noise is white and stays.
    assert!(
        corrected.trend_after_deg_h < 0.6 * corrected.trend_before_deg_h,
        "drift {} → {}",
        corrected.trend_before_deg_h,
        corrected.trend_after_deg_h
    );
    assert!(
        (corrected.rate_noise_after_deg_h / corrected.rate_noise_before_deg_h - 1.0).abs() < 0.01
    );
    // About as good as the second run's own fit.
    let own = analyze(&second, &Settings::default()).expect("second run analysed");
    let own_trend = RunAnalysisTrend::of(&own.corrected_rate_deg_h);
    assert!(
        corrected.trend_after_deg_h < 1.5 * own_trend,
        "{} vs own {own_trend}",
        corrected.trend_after_deg_h
    );
    // The long-τ Allan deviation drops.
    let last_before = corrected.allan_before.last().expect("curve").adev;
    let last_after = corrected.allan_after.last().expect("curve").adev;
    assert!(last_after < last_before, "{last_before} → {last_after}");
}

#[test]
fn a_model_from_another_rotation_rate_is_flagged() {
    let first = simulate(&SimulationSpec::paper_like(23)).to_run("first.csv");
    let model =
        SavedModel::from_analysis(&analyze(&first, &Settings::default()).expect("analysed"));
    let mut spec = SimulationSpec::paper_like(24);
    spec.period_s *= 1.02;
    let faster = simulate(&spec).to_run("slower.csv");
    let corrected = apply_model(&model, &faster, &Settings::default()).expect("corrected");
    assert!(
        corrected
            .warnings
            .iter()
            .any(|w| w.contains("rotation rate differs")),
        "{:?}",
        corrected.warnings
    );
}

#[test]
fn a_broken_model_file_is_a_clear_error() {
    let err = SavedModel::from_json("m.json", "{\"format\": 3}").unwrap_err();
    assert_eq!(err.file, "m.json");
    assert!(
        err.to_string().contains("not an rlg-sfc model file"),
        "{err}"
    );
}

/// σ of the moving mean over 1/200 of the run (as the correction reports it).
struct RunAnalysisTrend;
impl RunAnalysisTrend {
    fn of(rate: &[f64]) -> f64 {
        let w = (rate.len() / 200).max(5);
        rlg_sfc::analysis::RunAnalysis::std_dev(&rlg_sfc::plot::moving_average(rate, w))
    }
}
