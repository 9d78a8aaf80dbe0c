//! The two estimates of the ΔSFC terms in the report: the paper's least
//! squares and maximum likelihood of the increments (README, "Two
//! estimators"). Each run carries both; `--estimator ml` (the `estimator`
//! setting) moves the maximum-likelihood one to the top; a run whose noise
//! is not white angle noise + angle random walk is said to be one.

use rlg_sfc::ingest::{read_run, ColumnMapping};
use rlg_sfc::pipeline::analyze_run;
use rlg_sfc::report::RunReport;
use rlg_sfc::settings::{Estimator, Settings};
use rlg_sfc::simulate::{simulate, SimulationSpec};
use serde_json::Value;

mod common;

fn report(
    spec: &SimulationSpec,
    settings: &Settings,
    edit: impl Fn(f64, f64, f64) -> f64,
) -> Value {
    // The counts edited as a function of (time, period, count).
    let csv = simulate(spec).to_csv();
    let mut out = String::new();
    for line in csv.lines() {
        let fields: Vec<f64> = line.split(',').filter_map(|f| f.parse().ok()).collect();
        match fields[..] {
            [t, p, n] => out.push_str(&format!("{t},{p},{}\n", edit(t, p, n).round())),
            _ => {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    let run = read_run("run.csv", out.as_bytes(), &ColumnMapping::default()).expect("reads");
    let analysis = analyze_run(&run, settings).expect("analysed");
    serde_json::to_value(RunReport::from(&analysis)).expect("JSON")
}

#[test]
fn both_estimates_are_reported_and_the_setting_chooses_the_top_level() {
    let spec = SimulationSpec::paper_like(77);
    let paper = report(&spec, &Settings::default(), |_, _, n| n);
    assert_eq!(paper["estimator"], "paper");
    assert!(paper.get("paper").is_none());
    let ml = &paper["ml"];
    for key in common::ESTIMATE_KEYS {
        assert!(ml[key].is_number(), "ml.{key}: {ml}");
        for field in ["value", "stderr"] {
            assert!(
                ml["uncertainty"][key][field].is_number(),
                "ml.uncertainty.{key}.{field}"
            );
        }
        assert_eq!(
            ml["uncertainty"][key]["ci95"].as_array().map(Vec::len),
            Some(2)
        );
    }
    assert_eq!(ml["noise_model_holds"], true, "{}", ml["fit"]["whiteness"]);
    // The same terms as the paper's, within their uncertainties.
    for key in ["alpha_per_s", "dsfc1_ppm_per_h", "dsfc2_ppm"] {
        let (a, b) = (paper[key].as_f64().unwrap(), ml[key].as_f64().unwrap());
        let s = paper["uncertainty"][key]["stderr"].as_f64().unwrap();
        assert!((a - b).abs() < 3.0 * s, "{key}: paper {a}, ml {b}, σ {s}");
    }
    // α's interval by profile likelihood: asymmetric, containing α.
    let ci = &ml["uncertainty"]["alpha_per_s"]["ci95"];
    let (lo, hi, alpha) = (
        ci[0].as_f64().unwrap(),
        ci[1].as_f64().unwrap(),
        ml["alpha_per_s"].as_f64().unwrap(),
    );
    assert!(
        lo < alpha && alpha < hi && ((hi - alpha) - (alpha - lo)).abs() > 1e-3 * alpha,
        "{lo} {alpha} {hi}"
    );

    let settings = Settings {
        estimator: Estimator::Ml,
        ..Settings::default()
    };
    let chosen = report(&spec, &settings, |_, _, n| n);
    assert_eq!(chosen["estimator"], "ml");
    for key in [
        "alpha_per_s",
        "dsfc0_ppm",
        "dsfc1_ppm_per_h",
        "dsfc2_ppm",
        "dtheta_arcsec_per_h",
    ] {
        assert_eq!(chosen[key], ml[key], "{key}");
        assert_eq!(chosen["paper"][key], paper[key], "paper.{key}");
    }
    assert_eq!(chosen["uncertainty"], ml["uncertainty"]);
    assert_eq!(chosen["terms"], ml["terms"]);
}

/// An unmodelled rate ramp over the second half of the run (9e-5 ″/s², as
/// a heating turntable motor might give): the whitened increments are not
/// white, and the report says the maximum-likelihood intervals cannot be
/// trusted. The same run without the ramp passes.
#[test]
fn a_run_the_noise_model_does_not_describe_is_said_to_be_one() {
    let mut spec = SimulationSpec::paper_like(78);
    spec.revolutions = 10_000;
    let kn = spec.kn_pulse_per_arcsec;
    let half = spec.revolutions as f64 * spec.period_s / 2.0;
    let ramp = report(&spec, &Settings::default(), |t, p, n| {
        let extra_rate = 9e-5 * (t - half).max(0.0); // arcsec/s
        n + kn * extra_rate * p
    });
    let ml = &ramp["ml"];
    assert_eq!(ml["noise_model_holds"], false, "{}", ml["fit"]["whiteness"]);
    let notes: Vec<&str> = ramp["notes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert!(
        notes
            .iter()
            .any(|n| n.contains("noise model") && n.contains("over-confident")),
        "{notes:?}"
    );
    let clean = report(&spec, &Settings::default(), |_, _, n| n);
    assert_eq!(
        clean["ml"]["noise_model_holds"], true,
        "{}",
        clean["ml"]["fit"]["whiteness"]
    );
}
