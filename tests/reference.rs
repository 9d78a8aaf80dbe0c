//! Rust vs. independent reference values.
//!
//! `tests/fixtures/make_reference.py` (numpy + scipy, no Rust involved)
//! simulates each run, writes `input.csv`, and computes every reported
//! quantity from docs/DESIGN.md §1 with its own least-squares fit (scaled
//! variables, log-τ scan, scipy `least_squares` LM with an analytic Jacobian,
//! Gauss–Newton polish, refits from perturbed starts agreeing to 1e-10).
//! Its numbers are in `expected.json`.
//!
//! Tolerance: **1e-8 relative** on every value (|a − b| ≤ 1e-8·max(|a|, |b|);
//! exact zero for b2 of the 3-term fit). Both sides read the same decimal
//! text, so the data are bit-identical; the fits are conditioned well enough
//! (cond(J) < 100 in the scaled variables) that two converged solvers agree
//! to ~1e-12, so 1e-8 only leaves room for summation order, not for a
//! half-converged fit.

use rlg_sfc::ingest::ColumnMapping;
use rlg_sfc::pipeline::analyze_file;
use rlg_sfc::report::RunReport;
use rlg_sfc::settings::Settings;
use serde_json::Value;
use std::path::PathBuf;

/// Relative tolerance of every Rust-vs-Python comparison (see the module doc).
const REL_TOL: f64 = 1e-8;

mod common;
use common::{rel, FIT_KEYS, RESULT_KEYS};

fn fixture(case: &str) -> (Vec<u8>, Value) {
    let dir = common::fixture_dir(case);
    let input = std::fs::read(dir.join("input.csv")).expect("input.csv");
    let expected: Value =
        serde_json::from_slice(&std::fs::read(dir.join("expected.json")).expect("expected.json"))
            .expect("valid JSON");
    (input, expected)
}

/// Runs the library on a fixture as a user would (K_n from the file's
/// comment, or from "kn" in expected.json where the CLI must be given it).
fn rust_report(case: &str) -> (Value, Value) {
    let (input, expected) = fixture(case);
    let settings = Settings {
        kn_pulse_per_arcsec: expected.get("kn").and_then(Value::as_f64),
        theta_deg: 1.0,
        ..Settings::default()
    };
    let analysis = analyze_file(
        &format!("{case}/input.csv"),
        &input,
        &ColumnMapping::default(),
        &settings,
    )
    .unwrap_or_else(|e| panic!("{case}: {e}"));
    let report = RunReport::from(&analysis);
    let value = serde_json::to_value(&report).unwrap();
    // For diagnosing a disagreement: the Rust numbers at full precision.
    let dump = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("reference-{case}.json"));
    let _ = std::fs::write(dump, serde_json::to_string_pretty(&value).unwrap());
    (value, expected)
}

/// Every compared quantity with (rust, python, relative difference).
fn differences(case: &str) -> Vec<(String, f64, f64, f64)> {
    let (rust, expected) = rust_report(case);
    let mut out = Vec::new();
    let num = |v: &Value, key: &str, what: &str| -> f64 {
        v.get(key)
            .and_then(Value::as_f64)
            .unwrap_or_else(|| panic!("{case}: {what} has no number {key:?}"))
    };
    for key in RESULT_KEYS {
        let r = num(&rust, key, "Rust report");
        let p = num(&expected, key, "expected.json");
        out.push((key.to_string(), r, p, rel(r, p)));
    }
    for fit in ["fit4", "fit3"] {
        for key in FIT_KEYS {
            let r = num(&rust[fit], key, fit);
            let p = num(&expected[fit], key, fit);
            out.push((format!("{fit}.{key}"), r, p, rel(r, p)));
        }
    }
    out
}

fn check_case(case: &str) {
    let diffs = differences(case);
    let mut failures = Vec::new();
    for (key, r, p, d) in &diffs {
        eprintln!("{case:>11} {key:<24} rust {r:<24e} python {p:<24e} rel {d:.2e}");
        // NaN fails too.
        if d.is_nan() || *d > REL_TOL {
            failures.push(format!("{key}: rust {r:e} vs python {p:e} (rel {d:.2e})"));
        }
    }
    assert!(
        failures.is_empty(),
        "{case}: {} values differ from the reference by more than {REL_TOL:e}:\n  {}",
        failures.len(),
        failures.join("\n  ")
    );
}

#[test]
fn paper_like_matches_reference() {
    check_case("paper_like");
}

#[test]
fn count_time_matches_reference() {
    check_case("count_time");
}

#[test]
fn time_rate_matches_reference() {
    check_case("time_rate");
}

#[test]
fn fits_of_the_fixtures_converged() {
    for case in ["paper_like", "count_time", "time_rate"] {
        let (rust, _) = rust_report(case);
        for fit in ["fit4", "fit3"] {
            assert_eq!(
                rust[fit]["status"], "converged",
                "{case} {fit}: {}",
                rust[fit]
            );
        }
    }
}

/// The paper-like run recovers the true ΔSFC1, ΔSFC2 and α within ±4σ of
/// the run-to-run spread, σ from the Monte Carlo in make_reference.py (the
/// same simulator with other seeds; the fit's own (JᵀJ)⁻¹s² would be far too
/// small, docs/DESIGN.md §3).
#[test]
fn paper_like_recovers_the_true_terms() {
    let (rust, expected) = rust_report("paper_like");
    let truth = &expected["truth"];
    let mc = &expected["monte_carlo"];
    let runs = mc["runs"].as_u64().unwrap();
    assert!(runs >= 50, "Monte Carlo too small to judge: {runs} runs");
    for key in ["dsfc1_ppm_per_h", "dsfc2_ppm", "alpha_per_s"] {
        let got = rust[key].as_f64().unwrap();
        let want = truth[key].as_f64().unwrap();
        let sigma = mc[key]["std"].as_f64().unwrap();
        let mean = mc[key]["mean"].as_f64().unwrap();
        eprintln!(
            "{key}: rust {got:.6e}, truth {want:.6e}, MC mean {mean:.6e} ± {sigma:.2e} ({:+.2}σ)",
            (got - want) / sigma
        );
        assert!(
            (got - want).abs() <= 4.0 * sigma,
            "{key}: {got:e} is {:.1}σ from the truth {want:e} (σ = {sigma:e})",
            (got - want).abs() / sigma
        );
        // The estimator itself is unbiased to well within its spread.
        assert!(
            (mean - want).abs() <= 4.0 * sigma / (runs as f64).sqrt() + 0.1 * sigma,
            "{key}: Monte Carlo mean {mean:e} vs truth {want:e} (σ = {sigma:e}): biased"
        );
    }
}

/// ΔSFC0 = b1/Ω_r etc. are consistent inside the Rust report itself.
#[test]
fn derived_terms_follow_from_the_fit() {
    for case in ["paper_like", "count_time", "time_rate"] {
        let (rust, _) = rust_report(case);
        let f = |k: &str| rust[k].as_f64().unwrap();
        let omega_r = f("rotation_rate_deg_s") * 3600.0;
        let b1 = rust["fit4"]["b1_arcsec_per_s"].as_f64().unwrap();
        let b2 = rust["fit4"]["b2_arcsec_per_s2"].as_f64().unwrap();
        let b3 = rust["fit4"]["b3_arcsec"].as_f64().unwrap();
        let alpha = rust["fit4"]["alpha_per_s"].as_f64().unwrap();
        assert!(rel(f("dsfc0_ppm"), b1 / omega_r * 1e6) < 1e-12);
        assert!(rel(f("dsfc1_ppm_per_h"), 2.0 * b2 / omega_r * 3.6e9) < 1e-12);
        assert!(rel(f("dsfc2_ppm"), -alpha * b3 / omega_r * 1e6) < 1e-12);
        assert!(rel(f("thermal_delay_s"), 1.0 / alpha) < 1e-12);
        assert_eq!(rust["fit3"]["b2_arcsec_per_s2"].as_f64(), Some(0.0));
    }
}
