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

/// A small version of `rlg-sfc validate --thermal-only` (docs/THERMAL.md: 200 runs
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

/// A thermal run's CSV with the temperature of data row `row` (0-based)
/// changed by `by_c`, as a misread sensor gives it.
fn with_temperature_glitch(csv: &str, row: usize, by_c: f64) -> String {
    let mut data = 0usize;
    let mut out = String::new();
    for line in csv.lines() {
        let fields: Vec<&str> = line.split(',').collect();
        let numeric = fields.len() == 4 && fields.iter().all(|f| f.parse::<f64>().is_ok());
        if numeric {
            if data == row {
                let t: f64 = fields[3].parse().unwrap();
                out.push_str(&format!(
                    "{},{},{},{}\n",
                    fields[0],
                    fields[1],
                    fields[2],
                    t + by_c
                ));
            } else {
                out.push_str(line);
                out.push('\n');
            }
            data += 1;
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    assert!(data > row, "the run has {data} rows");
    out
}

/// `correct` screens the temperature as `analyze` does: a 7 °C glitch in
/// one row, which the analysis does not take as a temperature (a step of
/// more than 5 °C between revolutions), is not corrected with: the run is
/// refused at the glitch's line, column and value (it used to be corrected,
/// its drift doubled, with exit 0 and no word). The analysis fits no
/// thermal model on it and says why.
#[test]
fn correct_screens_the_temperature_as_analyze_does() {
    use rlg_sfc::pipeline::correct_run;
    let settings = Settings::default();
    let spec = |seed| SimulationSpec {
        revolutions: 6000,
        ..SimulationSpec::paper_like_thermal(seed, ThermalStart::Cold)
    };
    let model_run = simulate(&spec(41)).to_run("model.csv");
    let a = analyze_run(&model_run, &settings).expect("analysed");
    let model = SavedModel::from_analysis_thermal(&a).expect("thermal model");
    let csv = with_temperature_glitch(&simulate(&spec(42)).to_csv(), 3000, 7.0);
    let glitch = read_run("glitch.csv", csv.as_bytes(), &ColumnMapping::default()).unwrap();
    let analysed = analyze_run(&glitch, &settings).expect("analysed");
    assert!(analysed.thermal_model.is_none());
    assert!(
        analysed
            .notes
            .iter()
            .any(|n| n.starts_with("thermal model not fitted: the temperature jumps by ")),
        "{:?}",
        analysed.notes
    );
    assert!(
        analysed.notes.iter().any(|n| n.contains("revolution 3001")),
        "{:?}",
        analysed.notes
    );
    let e = correct_run(&model, &glitch, &settings)
        .unwrap_err()
        .to_string();
    // The row's line: the header lines before the data, then row 3000.
    let header_lines = csv
        .lines()
        .take_while(|l| !l.starts_with(|c: char| c.is_ascii_digit()))
        .count();
    let line = format!("line {}", header_lines + 3001);
    assert!(
        e.contains("glitch.csv")
            && e.contains(&line)
            && e.contains("temp_c")
            && e.contains("jumps by "),
        "{e}"
    );
}

/// A thermal model is not saved from a temperature the analysis does not
/// take: a 150 °C spike in one row (it used to widen the saved range to
/// 22–179 °C) makes `analyze --save-model --model-kind thermal` exit
/// non-zero with the reason and write nothing; the clean run's model saves
/// the range of the temperatures the fit used (all its rows).
#[test]
fn no_thermal_model_is_saved_from_a_temperature_the_analysis_refuses() {
    use std::process::Command;
    const BIN: &str = env!("CARGO_BIN_EXE_rlg-sfc");
    let dir = std::env::temp_dir().join(format!("rlg-sfc-thermal-spike-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = SimulationSpec {
        revolutions: 6000,
        ..SimulationSpec::paper_like_thermal(43, ThermalStart::Cold)
    };
    let clean = simulate(&spec).to_csv();
    std::fs::write(dir.join("clean.csv"), &clean).unwrap();
    std::fs::write(
        dir.join("spike.csv"),
        with_temperature_glitch(&clean, 2000, 150.0),
    )
    .unwrap();
    let run = |args: &[&str]| {
        Command::new(BIN)
            .args(args)
            .current_dir(&dir)
            .output()
            .unwrap()
    };
    let out = run(&[
        "analyze",
        "--save-model",
        "s.json",
        "--model-kind",
        "thermal",
        "spike.csv",
    ]);
    assert!(!out.status.success(), "{out:?}");
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains(
            "spike.csv: no thermal model to save: the analysis did not take its temperature"
        ) && e.contains("revolution 2001"),
        "{e}"
    );
    assert!(!dir.join("s.json").exists());
    let out = run(&[
        "analyze",
        "--save-model",
        "c.json",
        "--model-kind",
        "thermal",
        "clean.csv",
    ]);
    assert!(out.status.success(), "{out:?}");
    let model: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("c.json")).unwrap()).unwrap();
    // The range by hand from the CSV's temperature column.
    let temps: Vec<f64> = clean
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f.len() == 4).then(|| f[3].parse::<f64>().ok()).flatten()
        })
        .collect();
    assert_eq!(temps.len(), 6000);
    let lo = temps.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = temps.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let range = &model["thermal"]["temperature_range_c"];
    assert!(
        (range[0].as_f64().unwrap() - lo).abs() < 1e-9
            && (range[1].as_f64().unwrap() - hi).abs() < 1e-9,
        "{range} vs {lo} … {hi}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A paper-like thermal run of `start` with its ambient cycle of
/// `cycle_c` (°C; 0 for a steady room).
fn thermal_run(seed: u64, start: ThermalStart, cycle_c: f64, name: &str) -> rlg_sfc::ingest::Run {
    let mut spec = SimulationSpec::paper_like_thermal(seed, start);
    if let Some(th) = spec.thermal.as_mut() {
        th.ambient_cycle_c = cycle_c;
    }
    simulate(&spec).to_run(name)
}

/// The saved model carries the covariance of (c₀, c_T, c_Ṫ, ΔSFC1), whose
/// diagonal is the reported uncertainties; `correct` gives
/// `correction_sd_deg_h`, here against an independent computation with
/// nalgebra: J̃ the rows `[1, T̄_i − T_ref, ΔT_i/T_i, t̄_i/3600]` of the
/// smoothed temperature (centred on their mean over the run: a constant
/// offset is the mean rate's, not drift), σ_i² = J̃_i C J̃_iᵀ, the RMS of
/// σ_i times Ω_r·10⁻⁶ (deg/h). A model file without a covariance (saved
/// before it was recorded) still loads and corrects, without the field.
#[test]
fn the_correction_carries_the_models_covariance_onto_the_run() {
    use nalgebra::{DMatrix, RowDVector};
    use rlg_sfc::thermal::{smoothed_temperature_c, smoothing_window};
    let settings = Settings::default();
    let cold = thermal_run(51, ThermalStart::Cold, 2.0, "cold.csv");
    let a = analyze_run(&cold, &settings).expect("analysed");
    let m = a.thermal_model.as_ref().expect("thermal model");
    let model = SavedModel::from_analysis_thermal(&a).expect("thermal model");
    let th = model.thermal.expect("thermal terms");
    let cov = th.covariance_ppm.expect("covariance saved");
    let u = &m.uncertainty;
    for (k, se) in [
        u.c0_ppm,
        u.c_t_ppm_per_c,
        u.c_tdot_ppm_s_per_c,
        u.dsfc1_ppm_per_h,
    ]
    .iter()
    .enumerate()
    {
        assert!(
            (cov[k][k].sqrt() / se.stderr - 1.0).abs() < 1e-9,
            "{k}: {cov:?} {se:?}"
        );
    }
    let corr = cov[1][2] / (cov[1][1] * cov[2][2]).sqrt();
    assert!((corr - m.correlation_c_t_c_tdot).abs() < 1e-9);
    let warm = thermal_run(52, ThermalStart::Warm, 2.0, "warm.csv");
    let c = apply_model(&model, &warm, &settings).expect("corrected");
    let sd = c.correction_sd_deg_h.expect("a thermal correction's σ");
    // Independent: the rows, centred, and J̃ C J̃ᵀ by nalgebra.
    let n = warm.period_s.len();
    let duration: f64 = warm.period_s.iter().sum();
    let t = smoothed_temperature_c(
        warm.temperature.as_ref().unwrap().primary_c(),
        smoothing_window(n, duration),
    );
    let mut j = DMatrix::<f64>::zeros(n, 4);
    let (mut end, mut previous) = (0.0, t[0]);
    for (i, (&p, &ti)) in warm.period_s.iter().zip(&t).enumerate() {
        let mid = end + 0.5 * p;
        end += p;
        j.set_row(
            i,
            &RowDVector::from_row_slice(&[
                1.0,
                0.5 * (previous + ti) - th.terms.t_ref_c,
                (ti - previous) / p,
                mid / 3600.0,
            ]),
        );
        previous = ti;
    }
    let mean = j.row_mean();
    for i in 0..n {
        let centred = j.row(i) - &mean;
        j.set_row(i, &centred);
    }
    let c_matrix = DMatrix::from_fn(4, 4, |r, s| cov[r][s]);
    let per_row = (&j * &c_matrix).component_mul(&j);
    let variance = per_row.sum() / n as f64;
    let omega_r = 1_296_000.0 * n as f64 / duration;
    let want = variance.sqrt() * omega_r * 1e-6;
    assert!((sd / want - 1.0).abs() < 1e-9, "{sd} vs {want}");
    assert!(sd > 0.0 && sd < 0.5 * c.trend_before_deg_h, "{sd} {c:?}");
    let json = serde_json::to_value(&c).unwrap();
    assert!(json["correction_sd_deg_h"].as_f64() == Some(sd));
    // An old model file: no covariance, no field.
    let mut old: serde_json::Value =
        serde_json::from_str(&SavedModel::from_analysis_thermal(&a).unwrap().to_json()).unwrap();
    old["thermal"]
        .as_object_mut()
        .unwrap()
        .remove("covariance_ppm")
        .expect("the field was there");
    let old = SavedModel::from_json("old.json", &old.to_string()).expect("old file loads");
    let c = apply_model(&old, &warm, &settings).expect("corrected");
    assert!(c.correction_sd_deg_h.is_none());
    assert!(serde_json::to_value(&c)
        .unwrap()
        .get("correction_sd_deg_h")
        .is_none());
    // A time model's correction has no such field either.
    let time = SavedModel::from_analysis(&a);
    let c = apply_model(&time, &warm, &settings).expect("corrected");
    assert!(serde_json::to_value(&c)
        .unwrap()
        .get("correction_sd_deg_h")
        .is_none());
}

/// The joint thermal fit of one run is the run's own thermal fit (the same
/// least-squares problem in other columns, the same noise model): the
/// coefficients and their standard errors agree to rounding.
#[test]
fn a_joint_fit_of_one_run_is_its_own_fit() {
    use rlg_sfc::series::AngleTimeCurve;
    use rlg_sfc::thermal::{fit_joint_thermal_model, JointRun};
    let run = thermal_run(53, ThermalStart::Cold, 2.0, "one.csv");
    let a = analyze_run(&run, &Settings::default()).expect("analysed");
    let own = a.thermal_model.as_ref().expect("thermal model");
    let joint = fit_joint_thermal_model(&[JointRun {
        time_s: &a.time_s,
        period_s: &a.period_s,
        theta: AngleTimeCurve::new(&a.rate_deg_h, &a.period_s, a.mean_rate_deg_h),
        temperature_c: a.temperature.as_ref().unwrap().primary_c(),
        rotation_rate_arcsec_s: a.rotation_rate_arcsec_s,
    }])
    .expect("joint fit");
    let close = |x: f64, y: f64, scale: f64| (x - y).abs() <= 1e-6 * scale;
    let (u, v) = (&own.uncertainty, &joint.uncertainty);
    for (x, y) in [
        (u.c0_ppm, v.c0_ppm),
        (u.c_t_ppm_per_c, v.c_t_ppm_per_c),
        (u.c_tdot_ppm_s_per_c, v.c_tdot_ppm_s_per_c),
        (u.dsfc1_ppm_per_h, v.dsfc1_ppm_per_h),
    ] {
        assert!(
            close(x.value, y.value, x.stderr) && close(x.stderr, y.stderr, x.stderr),
            "{x:?} {y:?}"
        );
    }
    assert!((own.t_ref_c - joint.terms.t_ref_c).abs() < 1e-9);
    assert!((own.correlation_c_t_c_tdot - joint.correlation_c_t_c_tdot).abs() < 1e-6);
}

/// A cold start in a steady room is one exponential and cannot separate
/// c_T from c_Ṫ; fitted jointly with a cold start in a room whose ambient
/// cycles (c_T, c_Ṫ, ΔSFC1 shared, each run its own offset) the two are
/// recovered within 4σ of the simulated truth, and the joint model
/// corrects a third run (a warm restart at another ambient) better than
/// the steady cold start's own model, which `correct` says is uncertain on
/// that run.
#[test]
fn a_joint_thermal_model_separates_what_one_cold_start_cannot() {
    let settings = Settings::default();
    let truth = rlg_sfc::simulate::ThermalSpec::paper_like(ThermalStart::Cold);
    let steady = thermal_run(61, ThermalStart::Cold, 0.0, "steady.csv");
    let cycling = thermal_run(62, ThermalStart::OtherAmbient, 2.0, "cycling.csv");
    let third = thermal_run(63, ThermalStart::Warm, 2.0, "third.csv");
    let a = analyze_run(&steady, &settings).expect("analysed");
    let b = analyze_run(&cycling, &settings).expect("analysed");
    let one = a.thermal_model.as_ref().expect("thermal model");
    assert!(one.correlation_c_t_c_tdot.abs() > 0.99, "{one:?}");
    let joint = SavedModel::from_analyses_thermal(&[&a, &b], &[None, None])
        .expect("joint model")
        .0;
    assert_eq!(joint.source_run, "steady.csv + cycling.csv");
    assert_eq!(joint.sources.len(), 2);
    assert_eq!(joint.sources[1].run, "cycling.csv");
    let th = joint.thermal.expect("thermal terms");
    let cov = th.covariance_ppm.expect("covariance");
    let z_t = (th.terms.c_t_ppm_per_c - truth.c_t_ppm_per_c) / cov[1][1].sqrt();
    let z_tdot = (th.terms.c_tdot_ppm_s_per_c - truth.c_tdot_ppm_s_per_c) / cov[2][2].sqrt();
    assert!(
        z_t.abs() < 4.0 && z_tdot.abs() < 4.0,
        "{z_t} {z_tdot} {th:?}"
    );
    // Separated: c_Ṫ ten times better determined than by the steady run.
    assert!(
        cov[2][2].sqrt() < 0.1 * one.uncertainty.c_tdot_ppm_s_per_c.stderr,
        "{cov:?} {one:?}"
    );
    let json = joint.to_json();
    let joint = SavedModel::from_json("joint.json", &json).expect("reads back");
    // The reader is as strict with `sources` as with the rest.
    let value: serde_json::Value = serde_json::from_str(&json).unwrap();
    for (edit, words) in [
        (
            &(|v: &mut serde_json::Value| v["sources"][0]["x"] = serde_json::json!(1))
                as &dyn Fn(&mut serde_json::Value),
            "unknown field",
        ),
        (
            &|v: &mut serde_json::Value| {
                v["sources"][1] = serde_json::json!(["b", null, 1, 1.0, [20, 30], 0.0])
            },
            "an entry of \"sources\" is not a JSON object",
        ),
        (
            &|v: &mut serde_json::Value| v["sources"][1]["c0_ppm"] = serde_json::json!(1e9),
            "sources[1].c0_ppm",
        ),
        (
            &|v: &mut serde_json::Value| {
                v["thermal"]["covariance_ppm"][2][2] = serde_json::json!(-1.0)
            },
            "thermal.covariance_ppm[2][2]",
        ),
    ] {
        let mut bad = value.clone();
        edit(&mut bad);
        let e = SavedModel::from_json("bad.json", &bad.to_string())
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.json") && e.contains(words), "{e}");
    }
    let single = SavedModel::from_analysis_thermal(&a).expect("thermal model");
    let by_joint = apply_model(&joint, &third, &settings).expect("corrected");
    let by_single = apply_model(&single, &third, &settings).expect("corrected");
    assert!(
        by_joint.trend_after_deg_h < by_single.trend_after_deg_h,
        "{} vs {}",
        by_joint.trend_after_deg_h,
        by_single.trend_after_deg_h
    );
    let uncertain = |c: &rlg_sfc::model::Correction| {
        c.warnings
            .iter()
            .any(|w| w.contains("thermal correction of this run is uncertain"))
    };
    assert!(
        uncertain(&by_single) && !uncertain(&by_joint),
        "{:?} {:?}",
        by_single.warnings,
        by_joint.warnings
    );
    assert!(by_single.correction_sd_deg_h > by_joint.correction_sd_deg_h);
}

/// The command line: several files given to `--save-model --model-kind
/// thermal` make one joint model naming every run and its file; a time
/// model of several files is the first run's, with a warning that says so;
/// `correct` with the thermal model reports its 1σ in the text and JSON.
#[test]
fn the_command_line_saves_a_joint_thermal_model() {
    use std::process::Command;
    const BIN: &str = env!("CARGO_BIN_EXE_rlg-sfc");
    let dir = std::env::temp_dir().join(format!("rlg-sfc-thermal-joint-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = |args: &[&str]| {
        Command::new(BIN)
            .args(args)
            .current_dir(&dir)
            .output()
            .unwrap()
    };
    for (start, seed, name) in [
        ("cold", "1", "a.csv"),
        ("other-ambient", "2", "b.csv"),
        ("warm", "3", "c.csv"),
    ] {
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
    let out = run(&[
        "analyze",
        "--save-model",
        "m.json",
        "--model-kind",
        "thermal",
        "a.csv",
        "b.csv",
    ]);
    assert!(out.status.success(), "{out:?}");
    let model: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("m.json")).unwrap()).unwrap();
    assert_eq!(model["source_run"], "a.csv + b.csv");
    let sources = model["sources"].as_array().expect("sources");
    assert_eq!(sources.len(), 2);
    for (s, name) in sources.iter().zip(["a.csv", "b.csv"]) {
        assert_eq!(s["run"], name);
        assert_eq!(s["file"]["sha256"].as_str().map(str::len), Some(64), "{s}");
    }
    let out = run(&["analyze", "--save-model", "t.json", "a.csv", "b.csv"]);
    assert!(out.status.success(), "{out:?}");
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("warning: --save-model saves the time model of the first analysed run, a.csv, only; the other 1 runs"), "{e}");
    let out = run(&["correct", "--model", "m.json", "--json", "c.csv"]);
    assert!(out.status.success(), "{out:?}");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(json["corrections"][0]["correction_sd_deg_h"]
        .as_f64()
        .is_some_and(|v| v > 0.0));
    let out = run(&["correct", "--model", "m.json", "c.csv"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("thermal correction 1σ"));
    let out = run(&["correct", "--model", "t.json", "--json", "c.csv"]);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(json["corrections"][0].get("correction_sd_deg_h").is_none());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run of the paper-like block in a steady room at `ambient_c`, started
/// at `start_c`, whose ambient steps by `step_c` at `step_at_s`.
fn step_run(
    seed: u64,
    ambient_c: f64,
    start_c: f64,
    step_c: f64,
    step_at_s: f64,
    name: &str,
) -> rlg_sfc::ingest::Run {
    let mut spec = SimulationSpec::paper_like_thermal(seed, ThermalStart::Cold);
    let th = spec.thermal.as_mut().unwrap();
    th.ambient_c = ambient_c;
    th.start_c = start_c;
    th.ambient_cycle_c = 0.0;
    th.ambient_step_c = step_c;
    th.ambient_step_at_s = step_at_s;
    simulate(&spec).to_run(name)
}

/// The simulated ambient step against a numerical solution of
/// τ_T dT/dt = T_amb(t) + ΔT_self − T (RK4, 0.5 s steps) and its
/// integral (trapezoids).
#[test]
fn a_simulated_ambient_step_is_the_first_order_response() {
    let mut th = rlg_sfc::simulate::ThermalSpec::paper_like(ThermalStart::Cold);
    th.ambient_cycle_c = 0.0;
    th.ambient_step_c = 3.0;
    th.ambient_step_at_s = 5000.0;
    // The ambient of each 0.5 s interval is that of its middle: the step
    // falls on an interval's end, so the integration sees it exactly.
    let ambient = |t: f64| th.ambient_c + if t > 5000.0 { 3.0 } else { 0.0 };
    let f = |a: f64, temp: f64| (a + th.self_heating_c - temp) / th.tau_t_s;
    let (mut t, mut temp, mut integral, h) = (0.0, th.start_c, 0.0, 0.5);
    while t < 12_000.0 - 1e-9 {
        let a = ambient(t + h / 2.0);
        let k1 = f(a, temp);
        let k2 = f(a, temp + h / 2.0 * k1);
        let k3 = f(a, temp + h / 2.0 * k2);
        let k4 = f(a, temp + h * k3);
        let next = temp + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        integral += 0.5 * h * (temp + next - 2.0 * th.t_ref_c);
        temp = next;
        t += h;
        if (t - 4000.0).abs() < 1e-9 || (t - 12_000.0).abs() < 1e-9 {
            let (want_t, want_rate, want_integral) = th.block(t);
            assert!((want_t - temp).abs() < 1e-6, "{t}: {want_t} vs {temp}");
            assert!((want_rate - f(ambient(t), temp)).abs() < 1e-6, "{t}");
            assert!(
                (want_integral - integral).abs() < 1e-2,
                "{t}: {want_integral} vs {integral}"
            );
        }
    }
}

/// The case of a test engineer: the model of a cold start in a constant
/// room (one exponential: c_T and c_Ṫ not separated) applied to a run in a
/// warmer room with a 3 °C ambient step is uncertain there, and `correct`
/// says so; one model fitted jointly to the cold start and a run with an
/// ambient step recovers c_T and c_Ṫ within 4σ and corrects the third run
/// better, without that warning.
#[test]
fn a_joint_thermal_model_of_a_cold_start_and_an_ambient_step() {
    let settings = Settings::default();
    let truth = rlg_sfc::simulate::ThermalSpec::paper_like(ThermalStart::Cold);
    let cold = step_run(71, 22.0, 22.0, 0.0, 0.0, "cold.csv");
    let step = step_run(72, 22.0, 22.0, 3.0, 14_000.0, "step.csv");
    let warmer = step_run(73, 26.0, 26.0, 3.0, 9_000.0, "warmer.csv");
    let a = analyze_run(&cold, &settings).expect("analysed");
    let b = analyze_run(&step, &settings).expect("analysed");
    assert!(
        a.thermal_model
            .as_ref()
            .unwrap()
            .correlation_c_t_c_tdot
            .abs()
            > 0.99
    );
    // Two cold starts in the same steady room do not separate them either,
    // and the joint fit says so; a run without a temperature is refused,
    // by name.
    let again = analyze_run(&step_run(74, 22.0, 22.0, 0.0, 0.0, "again.csv"), &settings).unwrap();
    let (_, notes) = SavedModel::from_analyses_thermal(&[&a, &again], &[None, None]).unwrap();
    assert!(
        notes
            .iter()
            .any(|n| n.contains("c_T and c_Ṫ are not separated by these runs")),
        "{notes:?}"
    );
    let plain = SimulationSpec {
        revolutions: 2000,
        ..SimulationSpec::paper_like(75)
    };
    let plain = analyze_run(&simulate(&plain).to_run("plain.csv"), &settings).unwrap();
    let e = SavedModel::from_analyses_thermal(&[&a, &plain], &[None, None]).unwrap_err();
    assert!(
        e.starts_with("plain.csv: the run has no temperature column"),
        "{e}"
    );
    let joint = SavedModel::from_analyses_thermal(&[&a, &b], &[None, None])
        .expect("joint model")
        .0;
    let th = joint.thermal.expect("thermal terms");
    let cov = th.covariance_ppm.expect("covariance");
    let z_t = (th.terms.c_t_ppm_per_c - truth.c_t_ppm_per_c) / cov[1][1].sqrt();
    let z_tdot = (th.terms.c_tdot_ppm_s_per_c - truth.c_tdot_ppm_s_per_c) / cov[2][2].sqrt();
    assert!(
        z_t.abs() < 4.0 && z_tdot.abs() < 4.0,
        "{z_t} {z_tdot} {th:?}"
    );
    let single = SavedModel::from_analysis_thermal(&a).expect("thermal model");
    let by_joint = apply_model(&joint, &warmer, &settings).expect("corrected");
    let by_single = apply_model(&single, &warmer, &settings).expect("corrected");
    let uncertain = |c: &rlg_sfc::model::Correction| {
        c.warnings
            .iter()
            .any(|w| w.contains("thermal correction of this run is uncertain"))
    };
    assert!(
        by_joint.trend_after_deg_h < by_single.trend_after_deg_h
            && uncertain(&by_single)
            && !uncertain(&by_joint),
        "joint {} {:?} {:?}; single {} {:?} {:?}",
        by_joint.trend_after_deg_h,
        by_joint.correction_sd_deg_h,
        by_joint.warnings,
        by_single.trend_after_deg_h,
        by_single.correction_sd_deg_h,
        by_single.warnings
    );
}
