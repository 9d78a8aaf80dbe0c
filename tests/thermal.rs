//! The thermal analysis: temperature columns, τ_T, the thermal model
//! ΔSFC(T, Ṫ) against an independent computation, the thermal saved model
//! and its correction, and runs without temperature as before.

mod common;

use common::{fixture_dir, rel};
use rlg_sfc::ingest::{read_run, ColumnMapping};
use rlg_sfc::model::{apply_model, SavedModel};
use rlg_sfc::pipeline::analyze_run;
use rlg_sfc::report::report_of;
use rlg_sfc::screening::{screen, ScreenOptions};
use rlg_sfc::settings::Settings;
use rlg_sfc::simulate::{simulate, SimulationSpec, ThermalStart};
use rlg_sfc::validation::{cross_run_study, thermal_coverage_study, thermal_study_specs};

fn thermal_fixture() -> (Vec<u8>, serde_json::Value) {
    let dir = fixture_dir("thermal");
    let bytes = std::fs::read(dir.join("input.csv")).expect("input.csv");
    let expected = std::fs::read_to_string(dir.join("expected.json")).expect("expected.json");
    (bytes, serde_json::from_str(&expected).expect("JSON"))
}

/// τ_T, T₀, T∞ and the thermal model's coefficients against
/// tests/fixtures/thermal/make_thermal_reference.py (scipy curve_fit for
/// τ_T, numpy lstsq for the model; relative tolerance 1e-6, both solve the
/// same least-squares problems to ~1e-9).
#[test]
fn thermal_terms_match_the_independent_computation() {
    let (bytes, want) = thermal_fixture();
    let run = read_run("input.csv", &bytes, &ColumnMapping::default()).expect("read");
    let a = analyze_run(&run, &Settings::default()).expect("analysed");
    let t = a.temperature.as_ref().expect("temperature analysed");
    let m = a.thermal_model.as_ref().expect("thermal model fitted");
    let close = |what: &str, got: f64, tol: f64| {
        let w = want[what].as_f64().expect(what);
        assert!(rel(got, w) < tol, "{what}: {got} against {w}");
    };
    close("tau_t_s", t.tau_t_s.expect("τ_T"), 1e-6);
    close("t0_c", t.t0_c, 1e-6);
    close("t_inf_c", t.t_inf_c, 1e-6);
    close("t_ref_c", m.t_ref_c, 1e-9);
    close("c_t_ppm_per_c", m.c_t_ppm_per_c, 1e-6);
    close("c_tdot_ppm_s_per_c", m.c_tdot_ppm_s_per_c, 1e-6);
    close("dsfc1_ppm_per_h", m.dsfc1_ppm_per_h, 1e-6);
    close("c0_ppm", m.c0_ppm, 1e-4);
    assert_eq!(t.columns, vec!["temp_c".to_string()]);
}

/// A run without temperature reports `temperature: null` and
/// `thermal_model: null`, and its numbers do not depend on the thermal code
/// (the same report as the run with its temperature column dropped).
#[test]
fn a_run_without_temperature_reports_null() {
    let (bytes, _) = thermal_fixture();
    let text = String::from_utf8(bytes).unwrap();
    let without: String = text
        .lines()
        .map(|l| match l.starts_with('#') {
            true => l.to_string(),
            false => l.rsplit_once(',').map_or(l, |(head, _)| head).to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    let run = read_run("plain.csv", without.as_bytes(), &ColumnMapping::default()).unwrap();
    assert!(run.temperature.is_none());
    let outcome = analyze_run(&run, &Settings::default());
    let json: serde_json::Value = serde_json::from_str(&report_of([&outcome]).to_json()).unwrap();
    assert!(json["runs"][0]["temperature"].is_null());
    assert!(json["runs"][0]["thermal_model"].is_null());
    let with = read_run("with.csv", text.as_bytes(), &ColumnMapping::default()).unwrap();
    let a_with = analyze_run(&with, &Settings::default()).unwrap();
    let a_without = outcome.unwrap();
    // Bit for bit: the temperature adds, it changes nothing else.
    assert_eq!(a_with.terms, a_without.terms);
    assert_eq!(a_with.uncertainty, a_without.uncertainty);
    assert_eq!(
        a_with.corrected_rate_deg_h(),
        a_without.corrected_rate_deg_h()
    );
}

/// Screening carries the temperature through a split missed trigger, row
/// for row with the periods.
#[test]
fn screening_carries_the_temperature_through_a_missed_trigger() {
    let mut spec = SimulationSpec::paper_like_thermal(5, ThermalStart::Cold);
    spec.revolutions = 3000;
    spec.missed_triggers = vec![1000];
    let sim = simulate(&spec);
    let run = sim.to_run("missed.csv");
    let t_in = run.temperature.as_ref().unwrap().primary_c().to_vec();
    assert_eq!(t_in.len(), 2999);
    let s = screen(&run, run.kn_from_file, &ScreenOptions::default());
    let cleaned = s.usable_run().expect("usable");
    let t_out = cleaned
        .temperature
        .as_ref()
        .expect("temperature kept")
        .primary_c();
    assert_eq!(cleaned.len(), 3000, "the missed trigger is split");
    assert_eq!(t_out.len(), cleaned.len());
    assert_eq!(t_out[1000], t_in[1000]);
    assert_eq!(t_out[1001], t_in[1000]);
    assert_eq!(t_out[1002], t_in[1001]);
}

/// Temperatures outside −100…200 °C are refused at their line; a header in
/// K is converted.
#[test]
fn temperature_units_and_implausible_values() {
    let rows = |unit: &str, v: f64| {
        let mut t = format!("# kn = 2.1442501069\nperiod_s,count,{unit}\n");
        let base = if unit.contains('K') { 298.15 } else { 25.0 };
        for i in 0..200 {
            let temp = if i == 57 { v } else { base };
            t.push_str(&format!("1.48,{},{temp}\n", 2778970 + (i % 7)));
        }
        t
    };
    let run = read_run(
        "k.csv",
        rows("temp (K)", 298.15).as_bytes(),
        &ColumnMapping::default(),
    )
    .unwrap();
    assert!((run.temperature.unwrap().primary_c()[0] - 25.0).abs() < 1e-9);
    let e = read_run(
        "c.csv",
        rows("temp_c", 500.0).as_bytes(),
        &ColumnMapping::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("c.csv") && e.contains("line 60") && e.contains("500"),
        "{e}"
    );
    assert!(e.contains("between -100 and 200 °C"), "{e}");
}

/// A thermal model corrects with the new run's temperatures; a run without
/// them is refused with a message that says what is missing; a model file
/// with an implausible thermal term is refused.
#[test]
fn thermal_saved_model_round_trip_and_refusals() {
    let (bytes, _) = thermal_fixture();
    let run = read_run("input.csv", &bytes, &ColumnMapping::default()).unwrap();
    let a = analyze_run(&run, &Settings::default()).unwrap();
    let json = SavedModel::from_analysis_thermal(&a)
        .expect("thermal model")
        .to_json();
    let model = SavedModel::from_json("thermal.json", &json).expect("reads back");
    assert!(model.thermal.is_some());
    let warm = simulate(&SimulationSpec {
        revolutions: 4000,
        ..SimulationSpec::paper_like_thermal(8, ThermalStart::Warm)
    })
    .to_run("warm.csv");
    let c = apply_model(&model, &warm, &Settings::default()).expect("corrected");
    // (How well it corrects: the cross-run test below, on full-length runs.)
    assert!(c
        .corrected_rate_deg_h
        .iter()
        .zip(&c.rate_deg_h)
        .any(|(a, b)| a != b));
    assert!((c.rate_noise_after_deg_h / c.rate_noise_before_deg_h - 1.0).abs() < 0.01);
    let plain = simulate(&SimulationSpec {
        revolutions: 400,
        ..SimulationSpec::paper_like(3)
    })
    .to_run("plain.csv");
    let e = apply_model(&model, &plain, &Settings::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("plain.csv") && e.contains("no temperature column"),
        "{e}"
    );
    let bad = json.replacen("\"c_t_ppm_per_c\": ", "\"c_t_ppm_per_c\": 1e9, \"x\": ", 1);
    assert!(SavedModel::from_json("bad.json", &bad).is_err());
    let value: serde_json::Value = serde_json::from_str(&json).unwrap();
    let mut huge = value.clone();
    huge["thermal"]["terms"]["c_t_ppm_per_c"] = serde_json::json!(1e9);
    let e = SavedModel::from_json("huge.json", &huge.to_string())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("huge.json") && e.contains("thermal.terms.c_t_ppm_per_c"),
        "{e}"
    );
    let mut unknown = value;
    unknown["thermal"]["terms"]["c_x"] = serde_json::json!(1.0);
    assert!(SavedModel::from_json("unknown.json", &unknown.to_string()).is_err());
}

/// A small version of `rlg-sfc validate --thermal-only` (README: 200 runs
/// each): the intervals hold the truth about 95% of the time (loose band
/// for 27 runs: at least 22).
#[test]
fn thermal_intervals_cover_the_truth() {
    let steady = thermal_coverage_study(&thermal_study_specs(27, 910_000, false));
    assert_eq!(steady.failed, 0);
    assert!(steady.tau_t_s.covered >= 22, "{steady:?}");
    let cycling = thermal_coverage_study(&thermal_study_specs(27, 920_000, true));
    assert_eq!(cycling.failed, 0);
    assert!(cycling.c_t_ppm_per_c.covered >= 22, "{cycling:?}");
    assert!(cycling.c_tdot_ppm_s_per_c.covered >= 22, "{cycling:?}");
    assert!(cycling.thermal_preferred >= 24, "{cycling:?}");
}

/// The cross-run check on two seeds: the cold start's thermal model
/// corrects a warm restart within 1.5× of its own best fit, its time model
/// does not do as well.
#[test]
fn a_cold_start_thermal_model_corrects_a_warm_restart() {
    let cases = cross_run_study(2, 930_000);
    assert_eq!(cases.len(), 2);
    for (warm, other) in cases {
        for c in [warm, other] {
            assert!(c.thermal_from_cold_deg_h <= 1.5 * c.own_best_deg_h, "{c:?}");
        }
        assert!(
            warm.time_from_cold_deg_h > 1.15 * warm.thermal_from_cold_deg_h,
            "{warm:?}"
        );
    }
}

/// The page's example (a thermal cold start at the paper's latitude) carries
/// its temperature, τ_T beside 1/α and the Earth-rate line into the run
/// view and every export: JSON, series CSV, HTML report (with the
/// temperature figure); the PNG is drawn by the same figure (end-to-end test).
#[test]
fn the_example_carries_its_temperature_into_every_export() {
    use rlg_sfc::plot::{figure_svg, Figure, Theme};
    use rlg_sfc::report::series_csv;
    use rlg_sfc::session::Session;
    let mut session = Session::new();
    let id = session.add_example();
    let view = session.run_view(id).expect("view");
    assert!(view.has_temperature);
    assert!(view
        .cards
        .iter()
        .any(|c| c.label.contains("τ_T") && c.detail.contains("τ_T/(1/α)")));
    assert!(view
        .verdicts
        .iter()
        .any(|v| v.starts_with("Earth rate: Ω_e = Ω_E·sin φ = 7.100 deg/h")));
    assert!(view
        .verdicts
        .iter()
        .any(|v| v.starts_with("Temperature (temp_c): τ_T = ")));
    let json: serde_json::Value =
        serde_json::from_str(&session.record("2026-01-01T00:00:00Z").to_json()).unwrap();
    let run = &json["runs"][0];
    assert!(run["temperature"]["tau_t_s"]
        .as_f64()
        .is_some_and(|t| t > 1000.0 && t < 4000.0));
    assert!(
        run["thermal_model"]["preferred"] == "thermal",
        "{}",
        run["thermal_model"]
    );
    assert!(run["earth"]["earth_rate_deg_h"].as_f64().is_some());
    let a = session.analysis(id).expect("analysis");
    let csv = series_csv(a);
    assert!(csv.lines().next().unwrap().ends_with(",temperature_c"));
    assert_eq!(csv.lines().nth(1).unwrap().split(',').count(), 12);
    let html = session.html_report("2026-01-01T00:00:00Z");
    assert!(
        html.contains(Figure::Temperature.title()),
        "no temperature figure"
    );
    assert!(html.contains("thermal time constant τ_T") && html.contains("Earth rate"));
    assert!(Figure::of_run(a).contains(&Figure::Temperature));
    assert!(figure_svg(Figure::Temperature, a, 800, 500, &Theme::light(1.0)).is_ok());
    // A run without temperature has the figures it had.
    let plain = simulate(&SimulationSpec {
        revolutions: 2000,
        ..SimulationSpec::paper_like(2)
    })
    .to_run("plain.csv");
    let p = analyze_run(&plain, &Settings::default()).unwrap();
    assert_eq!(Figure::of_run(&p), Figure::ALL.to_vec());
}

/// The command line: `simulate --thermal`, `analyze --save-model
/// --model-kind thermal`, `correct` with the new run's temperatures, and
/// the refusal of a thermal model for a run without temperature.
#[test]
fn the_command_line_saves_and_applies_a_thermal_model() {
    use std::process::Command;
    const BIN: &str = env!("CARGO_BIN_EXE_rlg-sfc");
    let dir = std::env::temp_dir().join(format!("rlg-sfc-thermal-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = |args: &[&str]| {
        Command::new(BIN)
            .args(args)
            .current_dir(&dir)
            .output()
            .unwrap()
    };
    for (start, seed, name) in [("cold", "1", "cold.csv"), ("warm", "2", "warm.csv")] {
        let out = run(&[
            "simulate",
            "--thermal",
            start,
            "--seed",
            seed,
            "--revolutions",
            "6000",
            "-o",
            name,
        ]);
        assert!(out.status.success(), "{out:?}");
    }
    let plain = run(&["simulate", "--revolutions", "600", "-o", "plain.csv"]);
    assert!(plain.status.success());
    let head = std::fs::read_to_string(dir.join("cold.csv")).unwrap();
    assert!(
        head.lines().nth(2) == Some("time_s,period_s,count,temp_c"),
        "{head:.200}"
    );
    let saved = run(&[
        "analyze",
        "--save-model",
        "m.json",
        "--model-kind",
        "thermal",
        "cold.csv",
    ]);
    assert!(saved.status.success(), "{saved:?}");
    let model = std::fs::read_to_string(dir.join("m.json")).unwrap();
    assert!(model.contains("\"thermal\""));
    let corrected = run(&["correct", "--model", "m.json", "--json", "warm.csv"]);
    assert!(corrected.status.success(), "{corrected:?}");
    let refused = run(&["correct", "--model", "m.json", "plain.csv"]);
    assert!(!refused.status.success());
    let e = String::from_utf8_lossy(&refused.stderr);
    assert!(
        e.contains("plain.csv") && e.contains("no temperature column"),
        "{e}"
    );
    let no_thermal = run(&[
        "analyze",
        "--save-model",
        "n.json",
        "--model-kind",
        "thermal",
        "plain.csv",
    ]);
    assert!(!no_thermal.status.success());
    assert!(String::from_utf8_lossy(&no_thermal.stderr).contains("no thermal model to save"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// τ_T/(1/α) only where 1/α is determined: on a five-day run the hour-long
/// transient is lost in the random walk (α at the end of its search), so
/// the ratio is null while τ_T itself is still given; the paper-like
/// eight-hour run has both.
#[test]
fn no_ratio_to_a_thermal_delay_the_run_cannot_determine() {
    let mut spec = SimulationSpec::paper_like_thermal(1, ThermalStart::Cold);
    spec.revolutions = 300_000;
    let outcome = analyze_run(&simulate(&spec).to_run("long.csv"), &Settings::default());
    let report = serde_json::to_value(report_of([&outcome])).unwrap();
    let run = &report["runs"][0];
    assert_eq!(
        run["terms"]["alpha_identifiable"], false,
        "{}",
        run["terms"]
    );
    assert!(run["temperature"]["tau_t_s"].is_number());
    assert!(run["temperature"]["ratio_to_thermal_delay"].is_null());
    assert!(run["temperature"]["ratio_ci95"].is_null());

    let short = SimulationSpec::paper_like_thermal(3, ThermalStart::Cold);
    let a = analyze_run(&simulate(&short).to_run("short.csv"), &Settings::default()).unwrap();
    let t = a.temperature.as_ref().unwrap();
    assert!(t.ratio_to_thermal_delay.is_some_and(f64::is_finite));
}
