//! The two estimates of the ΔSFC terms in the report: the paper's least
//! squares and maximum likelihood of the increments (docs/METHODS.md, "Two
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

/// The estimator study's run with 1/α = 1000 s (docs/METHODS.md, "Two
/// estimators"), seed `seed`.
fn fast_decay(seed: u64) -> SimulationSpec {
    let mut spec = SimulationSpec::paper_like(seed);
    spec.alpha_per_s = 1.0 / 1000.0;
    spec
}

/// The Hausman z of one quantity recomputed from the report's own numbers:
/// (paper − ML) / √(σ²_paper − σ²_ML), on ln α for α, the variance at
/// least a quarter of the paper's.
fn hausman_z(run: &Value, key: &str) -> f64 {
    let (p, m) = (&run["uncertainty"][key], &run["ml"]["uncertainty"][key]);
    let f = |v: &Value, k: &str| v[k].as_f64().expect("a number");
    let (pv, ps, mv, ms) = (f(p, "value"), f(p, "stderr"), f(m, "value"), f(m, "stderr"));
    let z = |d: f64, vp: f64, vm: f64| d / (vp - vm).max(0.25 * vp).sqrt();
    if key == "alpha_per_s" {
        z((pv / mv).ln(), (ps / pv).powi(2), (ms / mv).powi(2))
    } else {
        z(pv - mv, ps * ps, ms * ms)
    }
}

#[test]
fn the_paper_estimate_is_checked_against_maximum_likelihood() {
    // Seed 1002: the paper's least squares finds α at a fifth of the
    // truth (2.81e-4 against 1e-3, ML 1.40e-3) with an interval that
    // excludes it; seed 1000: the two agree.
    let miss = report(&fast_decay(1002), &Settings::default(), |_, _, n| n);
    let check = &miss["estimator_check"];
    let z = check["alpha_z"].as_f64().expect("α's z");
    assert!(
        (z - hausman_z(&miss, "alpha_per_s")).abs() < 1e-9,
        "{check}"
    );
    assert!(z < -check["threshold_z"].as_f64().unwrap(), "{check}");
    let ci = &miss["uncertainty"]["alpha_per_s"]["ci95"];
    assert!(
        ci[1].as_f64().unwrap() < 1e-3,
        "the paper's interval {ci} misses α"
    );
    let warning = check["warning"].as_str().expect("a warning");
    assert!(warning.contains("--estimator ml"), "{warning}");
    assert!(
        miss["notes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n.as_str() == Some(warning)),
        "the warning is among the run's notes"
    );
    let ml_settings = Settings {
        estimator: Estimator::Ml,
        ..Settings::default()
    };
    let as_ml = report(&fast_decay(1002), &ml_settings, |_, _, n| n);
    let ml_warning = as_ml["estimator_check"]["warning"]
        .as_str()
        .expect("a warning");
    assert!(ml_warning.contains("reported here"), "{ml_warning}");

    let agree = report(&fast_decay(1000), &Settings::default(), |_, _, n| n);
    let check = &agree["estimator_check"];
    assert!(check["warning"].is_null(), "{check}");
    for (key, z) in [("alpha_per_s", "alpha_z"), ("dsfc2_ppm", "dsfc2_z")] {
        let z = check[z].as_f64().expect("a z");
        assert!((z - hausman_z(&agree, key)).abs() < 1e-9, "{key}: {check}");
        assert!(z.abs() <= check["threshold_z"].as_f64().unwrap());
    }
}

#[test]
fn the_estimator_check_warns_where_the_paper_intervals_miss() {
    // 30 runs each (seeds from 1000). Paper-like runs: a 1% test on two
    // quantities warns on about 2% of runs (5% in the 200-run study);
    // runs with 1/α = 1000 s: the warned runs are those whose paper
    // intervals of α miss (39% coverage on the warned against 98% on the
    // others in the 200-run study, docs/METHODS.md).
    let tally = |spec: &dyn Fn(u64) -> SimulationSpec| {
        let (mut warned, mut covered_warned, mut covered_others) = (0, 0, 0);
        for seed in 1000..1030 {
            let spec = spec(seed);
            let run = report(&spec, &Settings::default(), |_, _, n| n);
            let ci = &run["uncertainty"]["alpha_per_s"]["ci95"];
            let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
            let covers = (lo <= spec.alpha_per_s && spec.alpha_per_s <= hi) as usize;
            if run["estimator_check"]["warning"].is_string() {
                warned += 1;
                covered_warned += covers;
            } else {
                covered_others += covers;
            }
        }
        (warned, covered_warned, covered_others)
    };
    let (warned, _, _) = tally(&|seed| SimulationSpec::paper_like(seed));
    assert!(warned <= 4, "{warned} of 30 paper-like runs warned");
    let (warned, covered_warned, covered_others) = tally(&fast_decay);
    assert!(warned >= 2, "{warned} of 30 fast-decay runs warned");
    let share = |c: usize, n: usize| c as f64 / n as f64;
    assert!(
        share(covered_warned, warned) + 0.3 < share(covered_others, 30 - warned),
        "paper coverage of α: {covered_warned} of {warned} warned, {covered_others} of the others"
    );
}
