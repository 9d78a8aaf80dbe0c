//! A model fitted on one simulated run corrects a second run simulated with
//! the same terms (issue: "Correct a new run with a saved model").

use rlg_sfc::analysis::analyze;
use rlg_sfc::model::{apply_model, SavedModel};
use rlg_sfc::settings::Settings;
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
    // The corrected output's spread, taken beside its Allan curve, is the
    // spread of the corrected rates made again (they are not stored).
    assert_eq!(
        own.corrected_noise_deg_h.to_bits(),
        rlg_sfc::stats::std_dev(&own.corrected_rate_deg_h()).to_bits()
    );
    let own_trend = RunAnalysisTrend::of(&own.corrected_rate_deg_h());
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
        rlg_sfc::stats::std_dev(&rlg_sfc::stats::moving_average(rate, w))
    }
}

/// A simulated run as the CSV a file would hold, with one data row edited.
fn csv_with(spec: &SimulationSpec, edit: impl Fn(&mut Vec<[f64; 3]>)) -> String {
    let clean = simulate(spec).to_csv();
    let mut header = Vec::new();
    let mut rows: Vec<[f64; 3]> = Vec::new();
    for line in clean.lines() {
        let fields: Vec<f64> = line.split(',').filter_map(|f| f.parse().ok()).collect();
        match fields[..] {
            [t, p, n] => rows.push([t, p, n]),
            _ => header.push(line.to_string()),
        }
    }
    edit(&mut rows);
    let mut out = header.join("\n");
    for [t, p, n] in rows {
        out.push_str(&format!("\n{t},{p},{n}"));
    }
    out.push('\n');
    out
}

/// `correct` screens a run exactly as `analyze` does: it uses the rows the
/// analysis keeps, reports what it excluded or split, and corrects the
/// damaged run as well as the clean one (without screening, one missed
/// trigger left a drift of hundreds of deg/h).
#[test]
fn correct_screens_like_analyze() {
    use rlg_sfc::ingest::{read_run, ColumnMapping};
    use rlg_sfc::pipeline::{analyze_run, correct_run};
    use rlg_sfc::screening::{DefectKind, RowAction};
    let settings = Settings::default();
    let model_run = simulate(&SimulationSpec::paper_like(31)).to_run("model.csv");
    let model = SavedModel::from_analysis(&analyze(&model_run, &settings).expect("analysed"));
    let spec = SimulationSpec::paper_like(32);
    let read = |name: &str, csv: &str| read_run(name, csv.as_bytes(), &ColumnMapping::default());
    let clean = read("clean.csv", &csv_with(&spec, |_| {})).expect("clean run reads");
    let clean_correction = correct_run(&model, &clean, &settings).expect("corrected");
    assert!(clean_correction
        .screening
        .as_ref()
        .is_some_and(|s| s.rows.is_empty()));
    let k = 7000;
    type Damage = Box<dyn Fn(&mut Vec<[f64; 3]>)>;
    let damaged: [(&str, DefectKind, RowAction, Damage); 3] = [
        (
            "missed-trigger.csv",
            DefectKind::MissedTrigger,
            RowAction::SplitInTwo,
            Box::new(move |rows: &mut Vec<[f64; 3]>| {
                let next = rows.remove(k + 1);
                rows[k] = [next[0], rows[k][1] + next[1], rows[k][2] + next[2]];
            }),
        ),
        (
            "spike.csv",
            DefectKind::Spike,
            RowAction::Excluded,
            Box::new(move |rows: &mut Vec<[f64; 3]>| rows[k][2] += 4000.0),
        ),
        (
            "overflow.csv",
            DefectKind::CounterReset,
            RowAction::Excluded,
            Box::new(move |rows: &mut Vec<[f64; 3]>| rows[k][2] = 18_446_744_073_709_551_615.0),
        ),
    ];
    for (name, kind, action, edit) in damaged {
        let run = read(name, &csv_with(&spec, edit)).expect("damaged run reads");
        let analysis = analyze_run(&run, &settings).expect("analysed");
        let correction = correct_run(&model, &run, &settings).expect("corrected");
        let screening = correction.screening.as_ref().expect("screened");
        assert_eq!(
            screening,
            analysis.screening.as_ref().expect("screened"),
            "{name}"
        );
        assert_eq!(screening.rows.len(), 1, "{name}: {:?}", screening.rows);
        assert_eq!(
            (screening.rows[0].kind, screening.rows[0].action),
            (kind, action),
            "{name}"
        );
        // The rows corrected are the rows analysed, bit for bit.
        assert_eq!(correction.time_s, analysis.time_s, "{name}");
        assert_eq!(correction.rate_deg_h, analysis.rate_deg_h, "{name}");
        // And the damaged run is corrected as well as the clean one.
        let ratio = correction.trend_after_deg_h / clean_correction.trend_after_deg_h;
        assert!(
            (ratio - 1.0).abs() < 0.05,
            "{name}: drift {} vs clean {}",
            correction.trend_after_deg_h,
            clean_correction.trend_after_deg_h
        );
        let ratio = correction.rate_noise_after_deg_h / clean_correction.rate_noise_after_deg_h;
        assert!(
            (ratio - 1.0).abs() < 0.05,
            "{name}: noise {} vs clean {}",
            correction.rate_noise_after_deg_h,
            clean_correction.rate_noise_after_deg_h
        );
    }
}
