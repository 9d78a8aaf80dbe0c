//! The command-line tool end to end: the built `rlg-sfc` binary on good and
//! bad files together.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::{rel, FIT_KEYS, RESULT_KEYS};

const BIN: &str = env!("CARGO_BIN_EXE_rlg-sfc");

fn fixture(case: &str) -> PathBuf {
    common::fixture_dir(case).join("input.csv")
}

fn expected(case: &str) -> Value {
    let path = fixture(case).with_file_name("expected.json");
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// A scratch directory of this test binary, one per test.
fn scratch(test: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("cli")
        .join(test);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A bad run: "nan" as the period on line 4.
fn bad_file(dir: &Path) -> PathBuf {
    let path = dir.join("bad.csv");
    std::fs::write(
        &path,
        "# kn = 2.1442501069\nperiod_s,count\n1.4793780,2779232\nnan,2779230\n1.4793790,2779236\n",
    )
    .unwrap();
    path
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {BIN}: {e}"))
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn good_and_bad_file_together() {
    let dir = scratch("good_and_bad");
    let good = fixture("paper_like");
    let bad = bad_file(&dir);
    let out = run(&[
        "analyze",
        "--json",
        good.to_str().unwrap(),
        bad.to_str().unwrap(),
    ]);
    let stderr = text(&out.stderr);
    let stdout = text(&out.stdout);

    assert!(
        !out.status.success(),
        "exit status {:?} for a failed file",
        out.status
    );
    for word in [
        bad.to_str().unwrap(),
        "line 4",
        "period_s",
        "\"nan\"",
        "finite number",
    ] {
        assert!(
            stderr.contains(word),
            "stderr does not name {word:?}:\n{stderr}"
        );
    }
    assert!(
        !stderr.contains("paper_like"),
        "the good run is not an error:\n{stderr}"
    );

    let report: Value = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}):\n{stdout}"));
    let runs = report["runs"].as_array().expect("runs array");
    assert_eq!(runs.len(), 1, "only the good run is analysed");
    let r = &runs[0];
    assert_eq!(r["name"], good.to_str().unwrap());
    for key in RESULT_KEYS.iter().chain(&["kn_pulse_per_arcsec"]) {
        assert!(
            r.get(key).is_some_and(|v| !v.is_null()),
            "run has no {key}: {r}"
        );
    }
    for fit in ["fit4", "fit3"] {
        for key in FIT_KEYS {
            assert!(r[fit][key].is_number(), "{fit} has no {key}: {}", r[fit]);
        }
    }
    assert_eq!(r["kn_source"], "file");
    // The same numbers as the library gives (tests/reference.rs checks those
    // against the Python reference).
    let want = expected("paper_like");
    assert_eq!(r["revolutions"], want["revolutions"]);
    for key in [
        "alpha_per_s",
        "dsfc1_ppm_per_h",
        "dsfc2_ppm",
        "dsfc0_ppm",
        "dtheta_arcsec_per_h",
    ] {
        let (g, w) = (r[key].as_f64().unwrap(), want[key].as_f64().unwrap());
        assert!(rel(g, w) < 1e-8, "{key}: CLI {g:e}, reference {w:e}");
    }

    let errors = report["errors"].as_array().expect("errors array");
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert_eq!(errors[0]["file"], bad.to_str().unwrap());
    assert_eq!(errors[0]["line"], 4);
    assert_eq!(errors[0]["column"], "period_s");
    assert_eq!(errors[0]["value"], "nan");
    assert_eq!(report["summary"]["runs_analysed"], 1);
    assert_eq!(report["summary"]["runs_failed"], 1);
}

#[test]
fn text_report_with_a_bad_file() {
    let dir = scratch("text_report");
    let good = fixture("paper_like");
    let bad = bad_file(&dir);
    let out = run(&["analyze", bad.to_str().unwrap(), good.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("bad.csv") && stderr.contains("line 4"),
        "{stderr}"
    );
    let stdout = text(&out.stdout);
    assert!(stdout.contains("paper_like"), "{stdout}");
    assert!(
        stdout.contains("ΔSFC1") && stdout.contains("ppm/h"),
        "{stdout}"
    );
}

#[test]
fn all_good_files_exit_zero_and_kn_from_the_command_line() {
    let out = run(&[
        "analyze",
        "--json",
        "--kn",
        "1.7320508076",
        fixture("count_time").to_str().unwrap(),
        fixture("time_rate").to_str().unwrap(),
    ]);
    assert!(out.status.success(), "stderr: {}", text(&out.stderr));
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    let runs = report["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[0]["kn_source"], "user");
    assert_eq!(runs[0]["kn_pulse_per_arcsec"], 1.7320508076);
    assert_eq!(runs[1]["kn_source"], "not_needed");
    for (r, case) in runs.iter().zip(["count_time", "time_rate"]) {
        let want = expected(case);
        for key in ["alpha_per_s", "dsfc1_ppm_per_h", "dsfc2_ppm"] {
            let (g, w) = (r[key].as_f64().unwrap(), want[key].as_f64().unwrap());
            assert!(rel(g, w) < 1e-8, "{case} {key}: CLI {g:e}, reference {w:e}");
        }
    }
    assert_eq!(report["errors"].as_array().unwrap().len(), 0);
}

#[test]
fn missing_kn_and_missing_file_are_reported() {
    let out = run(&[
        "analyze",
        "--json",
        fixture("count_time").to_str().unwrap(),
        "/nonexistent/run.csv",
    ]);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("count_time") && stderr.contains("--kn"),
        "{stderr}"
    );
    assert!(
        stderr.contains("/nonexistent/run.csv") && stderr.contains("cannot read"),
        "{stderr}"
    );
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["runs"].as_array().unwrap().len(), 0);
    assert_eq!(report["errors"].as_array().unwrap().len(), 2);
}

/// Parses the series CSV: header and rows of numbers.
fn read_series(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let csv = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = csv.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            let row: Vec<f64> = l
                .split(',')
                .map(|v| v.parse().unwrap_or_else(|_| panic!("{v:?} in {l}")))
                .collect();
            assert_eq!(row.len(), header.len(), "ragged series row {l}");
            row
        })
        .collect();
    (header, rows)
}

#[test]
fn series_csv_has_a_header_and_one_row_per_revolution() {
    let dir = scratch("series");
    let series = dir.join("out.csv");
    let _ = std::fs::remove_file(&series);
    let good = fixture("paper_like");
    let bad = bad_file(&dir);
    // The bad file first: the series is that of the first run analysed.
    let out = run(&[
        "analyze",
        "--json",
        "--series",
        series.to_str().unwrap(),
        bad.to_str().unwrap(),
        good.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let (header, rows) = read_series(&series);
    for column in [
        "revolution",
        "t_s",
        "period_s",
        "rate_deg_h",
        "theta_arcsec",
        "fit4_arcsec",
        "corrected_rate_deg_h",
    ] {
        assert!(
            header.iter().any(|h| h == column),
            "no {column} in {header:?}"
        );
    }
    let want = expected("paper_like");
    let n = want["revolutions"].as_u64().unwrap() as usize;
    assert_eq!(rows.len(), n, "one row per revolution");
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row[col("revolution")], (i + 1) as f64);
    }
    let t_last = rows[n - 1][col("t_s")];
    assert!(
        rel(t_last, want["duration_s"].as_f64().unwrap()) < 1e-12,
        "{t_last}"
    );
    // Θ ends at zero (Ω_m is time-weighted) and starts at (ω_1 − Ω_m)·T_1.
    let theta = col("theta_arcsec");
    assert!(rows[n - 1][theta].abs() < 1e-6, "{}", rows[n - 1][theta]);
    let mean = want["mean_rate_deg_h"].as_f64().unwrap();
    let first = (rows[0][col("rate_deg_h")] - mean) * rows[0][col("period_s")];
    assert!(
        (rows[0][theta] - first).abs() < 1e-9,
        "{} vs {first}",
        rows[0][theta]
    );
    // The fit's residual RMS agrees with the report.
    let r4 = col("residual4_arcsec");
    let rms = (rows.iter().map(|r| r[r4] * r[r4]).sum::<f64>() / n as f64).sqrt();
    assert!(
        rel(rms, want["fit4"]["rms_arcsec"].as_f64().unwrap()) < 1e-6,
        "{rms}"
    );
}

#[test]
fn series_with_no_good_run_is_an_error() {
    let dir = scratch("series_none");
    let series = dir.join("none.csv");
    let _ = std::fs::remove_file(&series);
    let bad = bad_file(&dir);
    let out = run(&[
        "analyze",
        "--series",
        series.to_str().unwrap(),
        bad.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("no run was analysed"),
        "{}",
        text(&out.stderr)
    );
    assert!(!series.exists());
}
