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

// ---------------------------------------------------------------------------
// Issue 15: inputs read once as streams, bounded work, no panic, stdout errors.

/// Runs `script` with `sh -c` (or `bash -c`) under coreutils' `timeout`,
/// which kills the whole process group: a hang fails the test instead of
/// blocking it. `$B` is the binary; `vars` are more environment variables.
fn shell_with(shell: &str, script: &str, vars: &[(&str, &Path)], seconds: u32) -> Output {
    let mut command = Command::new("timeout");
    command
        .arg(seconds.to_string())
        .arg(shell)
        .arg("-c")
        .arg(script)
        .env("B", BIN);
    for (k, v) in vars {
        command.env(k, v);
    }
    let out = command
        .output()
        .unwrap_or_else(|e| panic!("cannot run timeout {shell}: {e}"));
    assert_ne!(
        out.status.code(),
        Some(124),
        "timed out after {seconds} s: {script}\nstderr: {}",
        text(&out.stderr)
    );
    out
}

fn shell(script: &str, vars: &[(&str, &Path)], seconds: u32) -> Output {
    shell_with("sh", script, vars, seconds)
}

/// A simulated run of `revolutions` with the count of one row near the end
/// in quotes (a file only the general reader reads).
fn quoted_run(dir: &Path, revolutions: usize) -> PathBuf {
    let plain = dir.join("plain.csv");
    let out = run(&[
        "simulate",
        "--revolutions",
        &revolutions.to_string(),
        "-o",
        plain.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = std::fs::read_to_string(&plain).unwrap();
    let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
    let at = lines.len() - 50;
    let (head, count) = lines[at].rsplit_once(',').unwrap();
    lines[at] = format!("{head},\"{count}\"");
    let path = dir.join("quoted.csv");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    path
}

/// Revolutions and 1/α of each run of a JSON report, and its error count.
fn runs_of(out: &Output) -> (Vec<(u64, f64)>, usize) {
    let report: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: stdout {}\nstderr {}",
            text(&out.stdout),
            text(&out.stderr)
        )
    });
    let runs = report["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["revolutions"].as_u64().unwrap(),
                r["thermal_delay_s"].as_f64().unwrap(),
            )
        })
        .collect();
    (runs, report["errors"].as_array().unwrap().len())
}

#[test]
fn pipes_fifos_and_process_substitution_read_every_revolution() {
    let dir = scratch("pipes");
    let quoted = quoted_run(&dir, 20_000);
    let plain = dir.join("plain.csv");
    let direct = run(&["analyze", "--json", quoted.to_str().unwrap()]);
    assert!(direct.status.success(), "{}", text(&direct.stderr));
    let (want, _) = runs_of(&direct);
    assert_eq!(want.len(), 1);
    assert_eq!(want[0].0, 20_000, "the file's revolutions, read directly");
    let fifo = dir.join("fifo");
    let _ = std::fs::remove_file(&fifo);
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let vars = [
        ("F", quoted.as_path()),
        ("P", fifo.as_path()),
        ("G", plain.as_path()),
    ];
    for (what, shell_name, script) in [
        ("pipe", "sh", r#"cat "$F" | "$B" analyze --json /dev/stdin"#),
        ("redirect", "sh", r#""$B" analyze --json /dev/stdin < "$F""#),
        (
            "pipe, -",
            "sh",
            r#"cat "$F" | "$B" analyze --json /dev/fd/0"#,
        ),
        (
            "FIFO",
            "sh",
            r#"cat "$F" > "$P" & exec "$B" analyze --json "$P""#,
        ),
        (
            "process substitution",
            "bash",
            r#""$B" analyze --json <(cat "$F")"#,
        ),
    ] {
        let out = shell_with(shell_name, script, &vars, 120);
        assert!(out.status.success(), "{what}: {}", text(&out.stderr));
        let (runs, errors) = runs_of(&out);
        assert_eq!(errors, 0, "{what}");
        assert_eq!(runs.len(), 1, "{what}");
        assert_eq!(runs[0].0, 20_000, "{what}: every revolution");
        assert_eq!(
            runs[0].1, want[0].1,
            "{what}: the same 1/α as the file read directly"
        );
    }
    // A pipe beside a file and a bad file: each is read, nothing lost.
    let bad = bad_file(&dir);
    let vars = [
        ("F", quoted.as_path()),
        ("G", plain.as_path()),
        ("X", bad.as_path()),
    ];
    let out = shell(
        r#"cat "$F" | "$B" analyze --json "$G" /dev/stdin "$X""#,
        &vars,
        120,
    );
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    let (runs, errors) = runs_of(&out);
    assert_eq!(errors, 1);
    assert_eq!(
        runs.iter().map(|r| r.0).collect::<Vec<_>>(),
        [20_000, 20_000]
    );
    assert!(
        text(&out.stderr).contains("line 4"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn endless_streams_and_devices_stop_with_a_clear_error() {
    let dir = scratch("endless");
    let good = fixture("paper_like");
    let vars = [("G", good.as_path())];
    // Zeros: binary, at the first chunk; the good file is still analysed.
    let out = shell(r#""$B" analyze --json /dev/zero "$G""#, &vars, 60);
    assert_eq!(out.status.code(), Some(1));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("/dev/zero") && stderr.contains("binary data"),
        "{stderr}"
    );
    assert_eq!(runs_of(&out).0.len(), 1);
    // An endless valid run: stops at the 512 MiB limit, in bounded memory.
    let out = shell(
        r#"ulimit -v 3000000; yes 2778971,1.4793829 | "$B" analyze --kn 2.1442501069 /dev/stdin"#,
        &vars,
        300,
    );
    assert_eq!(out.status.code(), Some(1));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("/dev/stdin") && stderr.contains("longer than the 512 MB"),
        "{stderr}"
    );
    // One endless line: stops at the line limit.
    let out = shell(
        r#"ulimit -v 3000000; yes 2778971, | tr -d '\n' | head -c 50000000 | "$B" analyze /dev/stdin"#,
        &vars,
        120,
    );
    assert_eq!(out.status.code(), Some(1));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("/dev/stdin, line 1") && stderr.contains("more than the 1024 columns"),
        "{stderr}"
    );
    // A model of zeros: stops at the model limit.
    let out = shell(r#""$B" correct --model /dev/zero "$G""#, &vars, 60);
    assert_eq!(out.status.code(), Some(1));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("/dev/zero") && stderr.contains("longer than the 16 MB"),
        "{stderr}"
    );
    // A model through a pipe reads as a file.
    let model = dir.join("model.json");
    let out = run(&[
        "analyze",
        "--save-model",
        model.to_str().unwrap(),
        good.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let vars = [("G", good.as_path()), ("M", model.as_path())];
    let out = shell(
        r#"cat "$M" | "$B" correct --json --model /dev/stdin "$G""#,
        &vars,
        60,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["corrections"].as_array().unwrap().len(), 1);
}

#[test]
fn ten_million_columns_fail_fast_in_little_memory_with_a_short_message() {
    let dir = scratch("wide");
    let wide = dir.join("wide.csv");
    let row = "1,".repeat(10_000_000 - 1) + "1\n";
    std::fs::write(&wide, row.repeat(2)).unwrap();
    let started = std::time::Instant::now();
    // Was 2.7 GB of peak memory: 600 MB of address space is plenty now.
    let out = shell(
        r#"ulimit -v 600000; exec "$B" analyze "$W""#,
        &[("W", wide.as_path())],
        60,
    );
    let elapsed = started.elapsed();
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    let stderr = text(&out.stderr);
    for word in [
        "wide.csv, line 1",
        "10 000 000 fields",
        "more than the 1024 columns",
        "…and 9 999 990 more columns",
    ] {
        assert!(stderr.contains(word), "lacks {word:?}: {stderr}");
    }
    assert!(stderr.len() < 1000, "a message of {} bytes", stderr.len());
    assert!(
        elapsed < std::time::Duration::from_secs(20),
        "took {elapsed:?}"
    );
}

#[test]
fn stdout_write_errors_are_errors() {
    let good = fixture("paper_like");
    let vars = [("G", good.as_path())];
    for script in [
        r#""$B" analyze --json "$G" > /dev/full"#,
        r#""$B" analyze "$G" > /dev/full"#,
        r#""$B" simulate --revolutions 100 > /dev/full"#,
    ] {
        let out = shell(script, &vars, 60);
        assert_eq!(out.status.code(), Some(1), "{script}");
        let stderr = text(&out.stderr);
        assert!(
            stderr.contains("cannot write to standard output"),
            "{script}: {stderr}"
        );
    }
    // Nowhere to write the error either: still no panic (exit 101).
    let bad = bad_file(&scratch("stderr_full"));
    let out = shell(
        r#""$B" analyze "$X" > /dev/full 2> /dev/full"#,
        &[("X", bad.as_path())],
        60,
    );
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn arguments_out_of_range_are_refused() {
    let good = fixture("paper_like");
    let g = good.to_str().unwrap();
    for (args, words) in [
        (
            vec!["plot", "--width", "4294967295", g],
            vec!["--width", "64..=16384"],
        ),
        (
            vec!["plot", "--height", "0", g],
            vec!["--height", "64..=16384"],
        ),
        (
            vec!["simulate", "--revolutions", "18446744073709551615"],
            vec!["--revolutions", "10..=10000000"],
        ),
        (
            vec!["validate", "--runs", "18446744073709551615"],
            vec!["--runs"],
        ),
        (
            vec!["analyze", "--theta-deg", "1e308", g],
            vec!["1.00000e308", "1e-6°"],
        ),
        (
            vec!["analyze", "--theta-deg", "1e-320", g],
            vec!["--theta-deg", "1e-6°"],
        ),
        (
            vec!["analyze", "--theta-deg", "nan", g],
            vec!["--theta-deg"],
        ),
        (vec!["analyze", "--kn", "0", g], vec!["--kn", "positive"]),
        (vec!["analyze", "--kn", "inf", g], vec!["--kn"]),
        (vec!["analyze", "--time-col", "0", g], vec!["--time-col"]),
    ] {
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = text(&out.stderr);
        for w in words {
            assert!(stderr.contains(w), "{args:?}: lacks {w:?}: {stderr}");
        }
        assert!(!stderr.contains("0000000000"), "{args:?}: {stderr}");
        assert!(stderr.len() < 1000, "{args:?}: {stderr}");
    }
}

#[test]
fn correct_and_plot_refuse_what_analyze_refuses_without_panicking() {
    let dir = scratch("refuse");
    let broken = |case: &str| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/broken")
            .join(case)
    };
    let model = dir.join("model.json");
    let good = fixture("paper_like");
    let out = run(&[
        "analyze",
        "--save-model",
        model.to_str().unwrap(),
        good.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    // One period of 1e308 s: a panic in nalgebra's SVD (exit 101) before.
    let huge = broken("huge-period").join("input.csv");
    for command in ["analyze", "correct"] {
        let mut args = vec![command, "--kn", "2.1442501069"];
        if command == "correct" {
            args.extend(["--model", model.to_str().unwrap()]);
        }
        args.extend([huge.to_str().unwrap(), good.to_str().unwrap()]);
        let out = run(&args);
        assert_eq!(
            out.status.code(),
            Some(1),
            "{command}: {}",
            text(&out.stderr)
        );
        let stderr = text(&out.stderr);
        assert!(
            stderr.contains("input.csv, line 101"),
            "{command}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{command}: {stderr}");
        // The good run is still done.
        assert!(text(&out.stdout).contains("paper_like"), "{command}");
    }
    // Counts of 1e300: plot aborted allocating 4-17 GB before.
    let absurd = broken("counts-1e300").join("input.csv");
    let figures = dir.join("figures");
    let out = run(&[
        "plot",
        "--kn",
        "2.1442501069",
        "--out-dir",
        figures.to_str().unwrap(),
        absurd.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("implausible run"),
        "{}",
        text(&out.stderr)
    );
    // A strict model: terms as an array are refused.
    let out = run(&[
        "correct",
        "--model",
        broken("model-terms-array")
            .join("model.json")
            .to_str()
            .unwrap(),
        good.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("model.json: not an rlg-sfc model file"));
}

#[test]
fn plot_keeps_the_figures_of_runs_with_the_same_file_stem() {
    let dir = scratch("same_stem");
    let mut inputs = Vec::new();
    for (sub, seed) in [("a", "1"), ("b", "2")] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
        let path = dir.join(sub).join("run.csv");
        let out = run(&[
            "simulate",
            "--revolutions",
            "2000",
            "--seed",
            seed,
            "-o",
            path.to_str().unwrap(),
        ]);
        assert!(out.status.success());
        inputs.push(path);
    }
    let figures = dir.join("figures");
    let _ = std::fs::remove_dir_all(&figures);
    let out = run(&[
        "plot",
        "--width",
        "320",
        "--height",
        "200",
        "--out-dir",
        figures.to_str().unwrap(),
        inputs[0].to_str().unwrap(),
        inputs[1].to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let a = std::fs::read(figures.join("run-rate.svg")).unwrap();
    let b = std::fs::read(figures.join("run-2-rate.svg")).unwrap();
    assert_ne!(a, b, "the second run's figure is its own");
    let svgs = std::fs::read_dir(&figures).unwrap().count();
    assert_eq!(svgs, 2 * 7 + 1, "7 figures per run and the comparison");
    assert!(
        text(&out.stderr).contains("run-2-*.svg"),
        "{}",
        text(&out.stderr)
    );
}

/// A K_n typo of 2.6% is reported beside the K_n used, in the JSON
/// (`kn_check`) and as a note, while the file's own K_n passes; the K_n the
/// counts imply is within 1e-4 of the true one (the gyro's own output is a
/// few deg/h against ~876 000 deg/h).
#[test]
fn a_wrong_kn_is_warned_and_the_counts_give_the_right_one() {
    let file = fixture("paper_like");
    let out = run(&["analyze", "--json", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let check = &report["runs"][0]["kn_check"];
    assert!(check["warning"].is_null(), "{check}");
    let kn = check["kn_used"].as_f64().expect("kn_used");
    assert!(
        rel(check["kn_from_counts"].as_f64().unwrap(), kn) < 1e-4,
        "{check}"
    );
    let typo = format!("{}", kn * 1.026);
    let out = run(&["analyze", "--json", "--kn", &typo, file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let r = &report["runs"][0];
    let warning = r["kn_check"]["warning"].as_str().expect("a warning");
    assert!(warning.contains("differs by 2.6"), "{warning}");
    assert!((r["kn_check"]["relative_difference"].as_f64().unwrap() - 0.026).abs() < 1e-3);
    assert!(r["notes"]
        .as_array()
        .unwrap()
        .iter()
        .any(|n| n.as_str() == Some(warning)));
}

/// SHA-256 of a file, computed apart from rlg-sfc: by coreutils'
/// `sha256sum` when there is one, else by the `sha2` crate.
fn sha256_of(path: &Path) -> String {
    if let Ok(out) = Command::new("sha256sum").arg(path).output() {
        if out.status.success() {
            return text(&out.stdout)
                .split_whitespace()
                .next()
                .unwrap()
                .to_string();
        }
    }
    use sha2::Digest;
    sha2::Sha256::digest(std::fs::read(path).unwrap())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[test]
fn every_export_is_a_test_record() {
    let dir = scratch("records");
    let good = fixture("paper_like");
    let bad = bad_file(&dir);
    let html = dir.join("report.html");
    let model = dir.join("model.json");
    let out = Command::new(BIN)
        .env("SOURCE_DATE_EPOCH", "1714564800")
        .args([
            "analyze",
            "--json",
            "--kn",
            "2.1442501069",
            "--theta-deg",
            "1.5",
            "--estimator",
            "ml",
            "--gyro-serial",
            "RLG-0042",
            "--operator",
            "A. <Tester>",
            "--html",
            html.to_str().unwrap(),
            "--save-model",
            model.to_str().unwrap(),
            good.to_str().unwrap(),
            bad.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let report: Value = serde_json::from_slice(&out.stdout).expect("JSON report");
    let p = &report["provenance"];
    assert_eq!(p["software"], "rlg-sfc");
    assert_eq!(p["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(p["created_utc"], "2024-05-01T12:00:00Z");
    assert_eq!(p["settings"]["kn_pulse_per_arcsec"], 2.1442501069);
    assert_eq!(p["settings"]["kn_source"], "setting");
    assert_eq!(p["settings"]["theta_deg"], 1.5);
    assert_eq!(p["settings"]["estimator"], "ml");
    assert_eq!(p["gyro_serial"], "RLG-0042");
    assert_eq!(p["operator"], "A. <Tester>");
    let inputs = p["inputs"].as_array().unwrap();
    assert_eq!(inputs.len(), 2, "{p}");
    for (input, path) in inputs.iter().zip([&good, &bad]) {
        assert_eq!(input["name"], path.display().to_string());
        assert_eq!(input["sha256"], sha256_of(path));
        assert_eq!(input["size_bytes"], std::fs::metadata(path).unwrap().len());
    }
    assert_eq!(report["runs"][0]["kn_source"], "user");

    // The HTML report opens with that header; the failed file comes after
    // the results, not as an alarm.
    let html = std::fs::read_to_string(&html).unwrap();
    for field in &[
        format!("rlg-sfc {}", env!("CARGO_PKG_VERSION")).as_str(),
        "2024-05-01T12:00:00Z",
        "RLG-0042",
        "A. &lt;Tester&gt;",
        "2.1442501069 pulse/arcsec",
        "1.5°",
        "maximum likelihood",
        sha256_of(&good).as_str(),
        sha256_of(&bad).as_str(),
    ] {
        assert!(html.contains(*field), "{field} not in the HTML report");
    }
    let at = |s: &str| html.find(s).unwrap_or_else(|| panic!("{s} not found"));
    assert!(at("RLG-0042") < at("<svg"), "the header leads the report");
    assert!(at("Files not analysed") > html.rfind("<svg").unwrap());
    assert!(!html.contains("class=\"err\""));
    // Every figure's text is ≥ 11 px with the figure shrunk to the 680 px
    // of an A4 page's width.
    for svg in html.split("<svg ").skip(1) {
        let attr = |s: &str, name: &str| -> f64 {
            let at = s.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
            s[at..at + s[at..].find('"').unwrap()].parse().unwrap()
        };
        let width = attr(svg, "width");
        let svg = &svg[..svg.find("</svg>").unwrap()];
        for piece in svg.split("font-size=").skip(1) {
            let size = attr(&format!("font-size={piece}"), "font-size");
            assert!(
                size * 680.0 / width.max(680.0) >= 11.0,
                "{size} px text in a {width} px figure"
            );
        }
    }

    // The saved model carries its provenance, and a model file without it
    // (saved before) still applies.
    let saved: Value = serde_json::from_slice(&std::fs::read(&model).unwrap()).unwrap();
    assert_eq!(saved["provenance"]["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(saved["provenance"]["created_utc"], "2024-05-01T12:00:00Z");
    assert_eq!(saved["provenance"]["source"]["sha256"], sha256_of(&good));
    assert_eq!(saved["provenance"]["gyro_serial"], "RLG-0042");
    let mut old = saved.clone();
    old.as_object_mut().unwrap().remove("provenance");
    let old_model = dir.join("old-model.json");
    std::fs::write(&old_model, old.to_string()).unwrap();
    for m in [&model, &old_model] {
        let out = run(&[
            "correct",
            "--model",
            m.to_str().unwrap(),
            good.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", text(&out.stderr));
    }

    // Without SOURCE_DATE_EPOCH: the clock, as RFC 3339 UTC.
    let out = Command::new(BIN)
        .env_remove("SOURCE_DATE_EPOCH")
        .args(["analyze", "--json", good.to_str().unwrap()])
        .output()
        .unwrap();
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    let date = report["provenance"]["created_utc"].as_str().unwrap();
    assert_eq!(date.len(), 20, "{date}");
    assert!(date.ends_with('Z') && date.as_bytes()[10] == b'T', "{date}");
    assert!(date >= "2024", "{date}");
    assert_eq!(report["provenance"]["settings"]["kn_source"], "file");
    assert!(report["provenance"]["gyro_serial"].is_null());
}

/// The Earth's sidereal rate Ω_E (deg/h), as `rlg_sfc::earth`.
const EARTH_RATE_DEG_H: f64 = 15.041_067;

#[test]
fn earth_rate_and_lock_in_from_the_command_line_and_the_file() {
    let dir = scratch("earth_rate");
    let good = fixture("paper_like");
    let g = good.to_str().unwrap();
    let json = |args: &[&str]| -> Value {
        let out = run(args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    // Without a latitude or a threshold: the new keys are null, nothing else moves.
    let plain = json(&["analyze", "--json", g]);
    let p = &plain["runs"][0];
    for key in ["earth", "lock_in_ppm", "lock_in_sfc_ppm"] {
        assert!(p[key].is_null(), "{key}: {}", p[key]);
    }
    // The paper's site: Ω_e = 7.1 deg/h.
    let latitude = (7.1 / EARTH_RATE_DEG_H).asin().to_degrees();
    let latitude_text = format!("{latitude}");
    let with = json(&[
        "analyze",
        "--json",
        "--latitude-deg",
        &latitude_text,
        "--lock-in-deg-h",
        "100",
        g,
    ]);
    let r = &with["runs"][0];
    for key in RESULT_KEYS.iter().chain(["rate_noise_deg_h"].iter()) {
        assert_eq!(r[key], p[key], "{key} moved with the latitude");
    }
    let e = &r["earth"];
    let f = |v: &Value| v.as_f64().unwrap();
    assert!((f(&e["latitude_deg"]) - latitude).abs() < 1e-12);
    assert!((f(&e["earth_rate_deg_h"]) - 7.1).abs() < 1e-9, "{e}");
    let mean = f(&r["mean_rate_deg_h"]);
    let bias = f(&e["bias_deg_h"]);
    assert!((bias - (mean - 7.1)).abs() < 1e-9, "{bias} {mean}");
    let [lo, hi] = [f(&e["bias_ci95"][0]), f(&e["bias_ci95"][1])];
    assert!(lo < bias && bias < hi && hi - lo < 0.01, "{e}");
    let tilt = f(&e["implied_tilt_arcsec"]);
    let want = bias / (EARTH_RATE_DEG_H * latitude.to_radians().cos()) * 206_264.806_247_096_36;
    assert!(rel(tilt, want) < 1e-9, "{tilt} {want}");
    // (Ω₁/KΩ_r)² with Ω_r in deg/h; the exact term is about half of it, negative.
    let omega_r_deg_h = f(&r["rotation_rate_deg_s"]) * 3600.0;
    let lock_in = f(&r["lock_in_ppm"]);
    assert!(
        rel(lock_in, (100.0 / omega_r_deg_h).powi(2) * 1e6) < 1e-9,
        "{lock_in}"
    );
    assert!(lock_in > 0.01 && lock_in < 0.077, "{lock_in}");
    assert!(rel(-f(&r["lock_in_sfc_ppm"]), lock_in / 2.0) < 1e-6);
    // The text table and its Earth-rate rows.
    let out = run(&[
        "analyze",
        "--latitude-deg",
        &latitude_text,
        "--lock-in-deg-h",
        "100",
        g,
    ]);
    let table = text(&out.stdout);
    for word in [
        "Earth rate",
        "bias Ω_m − Ω_e",
        "lock-in term",
        "tilt in the meridian",
    ] {
        assert!(table.contains(word), "lacks {word:?}:\n{table}");
    }
    // A `# latitude = …` comment line; the command line overrides it.
    let source = std::fs::read_to_string(&good).unwrap();
    let with_line = dir.join("latitude.csv");
    std::fs::write(&with_line, format!("# latitude = 28.2\n{source}")).unwrap();
    let l = with_line.to_str().unwrap();
    let from_file = json(&["analyze", "--json", l]);
    let r = &from_file["runs"][0];
    assert_eq!(r["earth"]["latitude_deg"], 28.2);
    assert!(r["lock_in_ppm"].is_null());
    let notes = r["notes"].to_string();
    assert!(
        notes.contains("latitude 28.2° from the file's comment line"),
        "{notes}"
    );
    let overridden = json(&["analyze", "--json", "--latitude-deg", "-33.9", l]);
    assert_eq!(overridden["runs"][0]["earth"]["latitude_deg"], -33.9);
    // Refusals: on the command line before reading, in the file at its line.
    let out = run(&["analyze", "--latitude-deg", "95", g]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = text(&out.stderr);
    for word in ["--latitude-deg", "latitude = 95°", "−90° to 90°"] {
        assert!(stderr.contains(word), "lacks {word:?}: {stderr}");
    }
    let out = run(&["analyze", "--lock-in-deg-h", "-1", g]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("lock-in threshold"),
        "{}",
        text(&out.stderr)
    );
    let bad_line = dir.join("latitude95.csv");
    std::fs::write(&bad_line, format!("# latitude = 95\n{source}")).unwrap();
    let out = run(&["analyze", bad_line.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    for word in ["line 1", "# latitude", "\"95\"", "−90 to 90"] {
        assert!(stderr.contains(word), "lacks {word:?}: {stderr}");
    }
}

/// [`common::measure::run_measured_apart`] (the command measured from a
/// small process of its own, this binary's [`measure_apart`]).
#[cfg(target_os = "linux")]
fn run_measured_apart(args: &[&str]) -> (bool, String, u64) {
    common::measure::run_measured_apart(args)
}

/// Measures the command [`run_measured_apart`] hands over; nothing without it.
#[cfg(target_os = "linux")]
#[test]
fn measure_apart() {
    common::measure::measure_apart(BIN);
}

/// Peak memory stays under 3× the file on accepted inputs that used to
/// amplify it: a run with a thousand one-digit extra columns (7× before:
/// every field was kept as an 8-byte number), the same without a header,
/// and the maximum-likelihood estimate of a million revolutions (3.3×).
#[cfg(target_os = "linux")]
#[test]
fn peak_memory_stays_under_three_times_the_file() {
    let dir = scratch("memory");
    let narrow = dir.join("narrow.csv");
    let status = Command::new(BIN)
        .args(["simulate", "--revolutions", "20000", "--seed", "5", "-o"])
        .arg(&narrow)
        .status()
        .unwrap();
    assert!(status.success());
    let text_in = std::fs::read_to_string(&narrow).unwrap();
    let extra: String = (0..1021).map(|k| format!(",{}", k % 10)).collect();
    let (mut with_header, mut without_header) = (String::new(), String::new());
    for line in text_in.lines() {
        if line.starts_with('#') {
            with_header += &format!("{line}\n");
            without_header += &format!("{line}\n");
        } else if line.starts_with("time_s") {
            let names: String = (4..=1024).map(|k| format!(",x{k}")).collect();
            with_header += &format!("{line}{names}\n");
        } else {
            with_header += &format!("{line}{extra}\n");
            without_header += &format!("{line}{extra}\n");
        }
    }
    let wide = dir.join("wide.csv");
    let wide_headerless = dir.join("wide_headerless.csv");
    std::fs::write(&wide, &with_header).unwrap();
    std::fs::write(&wide_headerless, &without_header).unwrap();
    let narrow_json = run(&["analyze", "--json", narrow.to_str().unwrap()]);
    assert!(
        narrow_json.status.success(),
        "{}",
        text(&narrow_json.stderr)
    );
    let narrow_report: Value = serde_json::from_slice(&narrow_json.stdout).unwrap();
    // The files are written: their text is not kept in this process, whose
    // peak a child started from it reports at least (see
    // `common::measure::run_measured_apart`, which the peaks below are
    // measured with).
    drop((with_header, without_header));
    for path in [&wide, &wide_headerless] {
        let (success, stderr, peak_bytes) =
            run_measured_apart(&["analyze", "--json", path.to_str().unwrap()]);
        assert!(success, "{}: {stderr}", path.display());
        let out = run(&["analyze", "--json", path.to_str().unwrap()]);
        let size = std::fs::metadata(path).unwrap().len();
        assert!(
            (peak_bytes as f64) < 3.0 * size as f64,
            "{}: peak {peak_bytes} bytes for a file of {size}",
            path.display()
        );
        // The extra columns change nothing.
        let report: Value = serde_json::from_slice(&out.stdout).unwrap();
        for key in ["alpha_per_s", "dsfc1_ppm_per_h", "dsfc2_ppm"] {
            assert_eq!(
                report["runs"][0][key],
                narrow_report["runs"][0][key],
                "{}: {key}",
                path.display()
            );
        }
    }

    let million = dir.join("million.csv");
    let status = Command::new(BIN)
        .args(["simulate", "--revolutions", "1000000", "--seed", "1", "-o"])
        .arg(&million)
        .status()
        .unwrap();
    assert!(status.success());
    let ml_args = [
        "analyze",
        "--estimator",
        "ml",
        "--json",
        million.to_str().unwrap(),
    ];
    let (success, stderr, peak_bytes) = run_measured_apart(&ml_args);
    assert!(success, "{stderr}");
    let out = run(&ml_args);
    let size = std::fs::metadata(&million).unwrap().len();
    assert!(
        (peak_bytes as f64) < 3.0 * size as f64,
        "ML on 1M revolutions: peak {peak_bytes} bytes for a file of {size}"
    );
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["runs"][0]["estimator"], "ml");

    // The shortest rows a run can have: the million revolutions as period
    // (3 significant digits) and count, 13 bytes a row with the newline
    // (`1.48,2778971`), through every command that reads a whole run.
    let short = dir.join("million_short.csv");
    let mut text_short = String::new();
    for line in std::fs::read_to_string(&million).unwrap().lines() {
        if line.starts_with('#') {
            text_short += &format!("{line}\n");
        } else if line.starts_with("time_s") {
            text_short += "period_s,count\n";
        } else {
            let fields: Vec<&str> = line.split(',').collect();
            let period: f64 = fields[1].parse().unwrap();
            text_short += &format!("{period:.2},{}\n", fields[2]);
        }
    }
    std::fs::write(&short, &text_short).unwrap();
    let size = text_short.len() as f64;
    let rows = text_short
        .lines()
        .filter(|l| !l.starts_with(['#', 'p']))
        .count();
    assert!(rows >= 1_000_000 && size / rows as f64 <= 13.0 + 1e-3);
    let model = dir.join("million_model.json");
    let saved = run(&[
        "analyze",
        "--save-model",
        model.to_str().unwrap(),
        million.to_str().unwrap(),
    ]);
    assert!(saved.status.success(), "{}", text(&saved.stderr));
    let series = dir.join("million_short_series.csv");
    let figures = dir.join("million_short_figures");
    let html = dir.join("million_short.html");
    let short_path = short.to_str().unwrap();
    for args in [
        vec!["analyze", "--json", short_path],
        vec!["analyze", "--estimator", "ml", "--json", short_path],
        vec![
            "analyze",
            "--json",
            "--series",
            series.to_str().unwrap(),
            short_path,
        ],
        vec!["analyze", "--html", html.to_str().unwrap(), short_path],
        vec!["plot", "--out-dir", figures.to_str().unwrap(), short_path],
        vec!["correct", "--model", model.to_str().unwrap(), short_path],
    ] {
        let (success, stderr, peak_bytes) = run_measured_apart(&args);
        assert!(success, "{args:?}: {stderr}");
        assert!(
            (peak_bytes as f64) < 3.0 * size,
            "{args:?} on 1M revolutions of 13-byte rows: peak {peak_bytes} bytes for a file of {size}"
        );
    }
    assert_eq!(
        std::fs::read_to_string(&series).unwrap().lines().count(),
        rows + 1
    );
}

// ---------------------------------------------------------------------------
// Outputs never over inputs, written whole; copies analysed once; text from
// files shown with its control characters escaped.

/// A simulated run of 2000 revolutions with `seed` at `path`.
fn simulated_run(path: &Path, seed: &str) -> PathBuf {
    let out = run(&[
        "simulate",
        "--revolutions",
        "2000",
        "--seed",
        seed,
        "-o",
        path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    path.to_path_buf()
}

/// Runs `args` (paths as `&Path`), expecting the refusal of an output
/// that is an input or another output: a failure naming `words`, nothing
/// on stdout, and every file of `kept` unchanged.
fn assert_refused(args: &[&str], words: &[&str], kept: &[&Path]) {
    let before: Vec<Vec<u8>> = kept.iter().map(|p| std::fs::read(p).unwrap()).collect();
    let out = run(args);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
    assert!(out.stdout.is_empty(), "{args:?}: {}", text(&out.stdout));
    for word in words {
        assert!(stderr.contains(word), "{args:?}: no {word:?} in {stderr}");
    }
    assert!(stderr.contains("the same file"), "{args:?}: {stderr}");
    for (path, bytes) in kept.iter().zip(&before) {
        assert_eq!(
            &std::fs::read(path).unwrap(),
            bytes,
            "{args:?} changed {}",
            path.display()
        );
    }
}

#[test]
fn an_output_that_is_an_input_or_another_output_is_refused_before_anything() {
    let dir = scratch("output_onto_input");
    let a = simulated_run(&dir.join("a.csv"), "1");
    let b = simulated_run(&dir.join("b.csv"), "2");
    let (a_s, b_s) = (a.to_str().unwrap(), b.to_str().unwrap());
    // Another spelling of a.csv, a link to it, a hard link to it.
    let a_dot = dir.join(".").join("a.csv");
    let a_dot_s = a_dot.to_str().unwrap();
    let link = dir.join("link.csv");
    let hard = dir.join("hard.csv");
    let _ = std::fs::remove_file(&link);
    let _ = std::fs::remove_file(&hard);
    std::os::unix::fs::symlink(&a, &link).unwrap();
    std::fs::hard_link(&a, &hard).unwrap();
    let (link_s, hard_s) = (link.to_str().unwrap(), hard.to_str().unwrap());
    for option in ["--html", "--parquet", "--series", "--save-model"] {
        assert_refused(
            &["analyze", option, a_s, a_s],
            &[option, a_s, "the input file"],
            &[&a],
        );
        assert_refused(&["analyze", option, a_dot_s, a_s], &[option], &[&a]);
        assert_refused(&["analyze", option, link_s, a_s], &[option], &[&a]);
        assert_refused(&["analyze", option, hard_s, a_s], &[option], &[&a]);
    }
    // b.csv is not analysed, then replaced.
    assert_refused(
        &["analyze", "--series", b_s, a_s, b_s],
        &["--series", b_s],
        &[&a, &b],
    );
    // Two outputs on one path, there or not yet (another spelling).
    let x = dir.join("x.out");
    let _ = std::fs::remove_file(&x);
    let x_other = dir.join("sub").join("..").join("x.out");
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let x_s = x.to_str().unwrap();
    for (first, second) in [("--html", "--parquet"), ("--series", "--save-model")] {
        assert_refused(
            &[
                "analyze",
                first,
                x_s,
                second,
                x_other.to_str().unwrap(),
                a_s,
            ],
            &[first, second],
            &[&a],
        );
        assert!(!x.exists(), "nothing is written");
    }
    std::fs::write(&x, "a previous report").unwrap();
    assert_refused(
        &["analyze", "--html", x_s, "--parquet", x_s, a_s],
        &[
            "--html",
            "--parquet",
            "one output would overwrite the other",
        ],
        &[&x],
    );
    // correct: the model is an input.
    let model = dir.join("model.json");
    let out = run(&["analyze", "--save-model", model.to_str().unwrap(), a_s]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let model_s = model.to_str().unwrap();
    assert_refused(
        &["correct", "--model", model_s, "--series", model_s, a_s],
        &["--series", "the input --model", model_s],
        &[&model, &a],
    );
    assert_refused(
        &["correct", "--model", model_s, "--series", b_s, a_s, b_s],
        &["--series", b_s],
        &[&model, &a, &b],
    );
    // campaign: the manifest and the runs are inputs.
    let manifest = dir.join("m.csv");
    std::fs::write(&manifest, format!("file,serial\n{a_s},G1\n")).unwrap();
    let m_s = manifest.to_str().unwrap();
    for option in ["--parquet", "--html"] {
        assert_refused(
            &["campaign", "--manifest", m_s, option, m_s, a_s],
            &[option, "the input --manifest", m_s],
            &[&manifest, &a],
        );
        assert_refused(
            &["campaign", "--manifest", m_s, option, a_s, a_s],
            &[option, "the input file"],
            &[&manifest, &a],
        );
    }
    // A device is no clash: /dev/null as two outputs still works.
    let out = run(&[
        "analyze",
        "--series",
        "/dev/null",
        "--html",
        "/dev/null",
        a_s,
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
}

#[test]
fn stdin_and_fifos_as_an_input_and_an_output_are_refused_without_reading() {
    let dir = scratch("output_onto_stream");
    let a = simulated_run(&dir.join("a.csv"), "1");
    let before = std::fs::read(&a).unwrap();
    // /dev/stdin redirected from a.csv is a.csv.
    let out = shell(
        r#""$B" analyze --html "$A" /dev/stdin < "$A""#,
        &[("A", &a)],
        60,
    );
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("the same file"));
    assert_eq!(std::fs::read(&a).unwrap(), before);
    // Standard output appended to the input, or redirected to another
    // output's file.
    let out = shell(r#""$B" analyze "$A" >> "$A""#, &[("A", &a)], 60);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("standard output is the input file"));
    assert_eq!(std::fs::read(&a).unwrap(), before);
    let html = dir.join("r.html");
    let out = shell(
        r#""$B" analyze --html "$H" "$A" > "$H""#,
        &[("A", &a), ("H", &html)],
        60,
    );
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("standard output and --html"));
    // Outputs named by descriptors still write into the stream, in turn.
    let both = dir.join("both.txt");
    let out = shell_with(
        "bash",
        r#"set -o pipefail; "$B" analyze --html /dev/stdout --series /dev/fd/1 "$A" | cat > "$O""#,
        &[("A", &a), ("O", &both)],
        60,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let written = std::fs::read_to_string(&both).unwrap();
    assert!(written.contains("</html>") && written.contains("revolution,t_s,"));
    let out = shell(
        r#""$B" simulate --revolutions 100 -o /dev/stdout > "$O""#,
        &[("O", &both)],
        60,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(std::fs::read_to_string(&both).unwrap().lines().count(), 103);
    // A FIFO given as the input and the output: refused before it is
    // opened (opening it would wait for a writer).
    let fifo = dir.join("fifo");
    let _ = std::fs::remove_file(&fifo);
    let out = shell(
        r#"mkfifo "$F" && "$B" analyze --series "$F" "$F""#,
        &[("F", &fifo)],
        60,
    );
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("--series"));
    assert!(text(&out.stderr).contains("the same file"));
}

#[test]
fn plot_does_not_write_a_figure_over_an_input() {
    let dir = scratch("figure_onto_input");
    // The second run's file has the name of the first run's Allan figure.
    let a = simulated_run(&dir.join("run.csv"), "1");
    let b = simulated_run(&dir.join("run-allan.svg"), "2");
    let before = std::fs::read(&b).unwrap();
    let out = run(&[
        "plot",
        "--width",
        "320",
        "--height",
        "200",
        "--out-dir",
        dir.to_str().unwrap(),
        a.to_str().unwrap(),
        b.to_str().unwrap(),
    ]);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("run-allan.svg"), "{stderr}");
    assert!(stderr.contains("the same file"), "{stderr}");
    assert_eq!(std::fs::read(&b).unwrap(), before, "the input is kept");
    // The other figures are written.
    assert!(dir.join("run-rate.svg").exists());
    assert!(dir.join("run-allan-rate.svg").exists());
}

/// Files of `dir` whose name contains `part`.
fn files_named(dir: &Path, part: &str) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(part))
        .collect()
}

#[test]
fn a_write_that_fails_half_way_leaves_the_previous_file() {
    let dir = scratch("atomic");
    let a = simulated_run(&dir.join("a.csv"), "1");
    let series = dir.join("series.csv");
    let html = dir.join("report.html");
    // The series is about 300 kB; the limit on file size (in blocks of
    // 512 or 1024 bytes) stops the write at 16 kB, as a full disk would
    // (SIGXFSZ ignored, so the write fails with EFBIG instead).
    for (option, path) in [("--series", &series), ("--html", &html)] {
        std::fs::write(path, "the previous file\n").unwrap();
        let out = shell_with(
            "bash",
            &format!(r#"trap '' XFSZ; ulimit -f 16; exec "$B" analyze {option} "$O" "$A""#),
            &[("A", &a), ("O", path)],
            60,
        );
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{option}: {stderr}");
        assert!(stderr.contains("cannot write"), "{option}: {stderr}");
        assert_eq!(
            std::fs::read_to_string(path).unwrap(),
            "the previous file\n",
            "{option}"
        );
        assert_eq!(files_named(&dir, "tmp"), Vec::<String>::new(), "{option}");
        // Without the limit the file is replaced whole.
        let out = run(&[
            "analyze",
            option,
            path.to_str().unwrap(),
            a.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", text(&out.stderr));
    }
    let (header, rows) = read_series(&series);
    assert_eq!(header[0], "revolution");
    assert_eq!(rows.len(), 2000);
    assert!(std::fs::read_to_string(&html)
        .unwrap()
        .trim_end()
        .ends_with("</html>"));
    assert_eq!(files_named(&dir, "tmp"), Vec::<String>::new());
}

#[test]
fn a_copy_of_a_run_is_analysed_once() {
    let dir = scratch("copy");
    let a = simulated_run(&dir.join("a.csv"), "1");
    let b = simulated_run(&dir.join("b.csv"), "2");
    let copy = dir.join("copy.csv");
    std::fs::copy(&a, &copy).unwrap();
    let (a_s, b_s, c_s) = (
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        copy.to_str().unwrap(),
    );
    // The text report of a, b and the copy is that of a and b.
    let two = run(&["analyze", a_s, b_s]);
    assert!(two.status.success());
    let three = run(&["analyze", a_s, b_s, c_s]);
    assert_eq!(text(&three.stdout), text(&two.stdout));
    assert_eq!(three.status.code(), Some(1));
    let stderr = text(&three.stderr);
    assert!(stderr.contains(c_s), "{stderr}");
    assert!(
        stderr.contains(&format!("the same bytes as {a_s}")),
        "{stderr}"
    );
    assert!(stderr.contains(&sha256_of(&a)[..12]), "{stderr}");
    // In JSON: two runs, the copy an error, a summary of two.
    let json = run(&["analyze", "--json", a_s, c_s, b_s, a_s]);
    let report: Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(report["runs"].as_array().unwrap().len(), 2);
    assert_eq!(report["summary"]["runs_analysed"], 2);
    let errors = report["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 2, "{errors:?}");
    assert_eq!(report["errors"][0]["file"], c_s);
    assert_eq!(report["errors"][1]["file"], a_s);
}

#[test]
fn control_characters_from_files_are_shown_escaped_in_text() {
    let dir = scratch("escapes");
    // A file name with an escape sequence and a newline forging a line.
    let forged = dir.join("run\u{1b}[2J\nGyro FORGED.csv");
    simulated_run(&forged, "1");
    let out = run(&["analyze", forged.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(!stdout.contains('\u{1b}'), "{stdout}");
    assert!(
        !stdout.lines().any(|l| l.starts_with("Gyro FORGED")),
        "{stdout}"
    );
    assert!(
        stdout.contains("run\\u{1b}[2J\\nGyro FORGED.csv"),
        "{stdout}"
    );
    // A quoted header with a newline in it: an ignored column, noted.
    let plain = std::fs::read_to_string(&forged).unwrap();
    let quoted: String = plain
        .lines()
        .map(|l| {
            if l.starts_with('#') {
                format!("{l}\n")
            } else if l.starts_with("time_s") {
                format!("{l},\"junk\nGyro FORGED\"\n")
            } else {
                format!("{l},1\n")
            }
        })
        .collect();
    let header = dir.join("header.csv");
    std::fs::write(&header, quoted).unwrap();
    let out = run(&["analyze", header.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.contains("junk\\nGyro FORGED"), "{stdout}");
    assert!(
        !stdout.lines().any(|l| l.starts_with("Gyro FORGED")),
        "{stdout}"
    );
    // In an error message.
    let missing = dir.join("gone\u{7}\u{1b}]0;title\u{7}.csv");
    let out = run(&["analyze", missing.to_str().unwrap()]);
    let stderr = text(&out.stderr);
    assert!(
        !stderr.contains('\u{1b}') && !stderr.contains('\u{7}'),
        "{stderr}"
    );
    assert!(
        stderr.contains("gone\\u{7}\\u{1b}]0;title\\u{7}.csv"),
        "{stderr}"
    );
    // A campaign's serials from a JSON manifest, in text and in HTML.
    let runs = dir.join("campaign");
    let _ = std::fs::remove_dir_all(&runs);
    let out = run(&[
        "simulate",
        "--campaign",
        runs.to_str().unwrap(),
        "--run-duration-s",
        "600",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = std::fs::read_to_string(runs.join("manifest.csv")).unwrap();
    let mut files = Vec::new();
    let entries: Vec<Value> = csv
        .lines()
        .skip(1)
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            files.push(runs.join(f[0]).to_str().unwrap().to_string());
            serde_json::json!({
                "file": f[0],
                "serial": "G1\u{1b}[1A\nGyro FORGED (24 runs)",
                "direction": f[2],
                "rate_deg_s": f[3].parse::<f64>().unwrap(),
                "soak_c": f[4].parse::<f64>().unwrap(),
                "turn_on": f[5].parse::<u64>().unwrap(),
            })
        })
        .collect();
    let manifest = dir.join("m.json");
    std::fs::write(&manifest, serde_json::to_string(&entries).unwrap()).unwrap();
    let html = dir.join("campaign.html");
    let mut args = vec![
        "campaign",
        "--manifest",
        manifest.to_str().unwrap(),
        "--html",
        html.to_str().unwrap(),
    ];
    args.extend(files.iter().map(String::as_str));
    let out = run(&args);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{}\n{stdout}", text(&out.stderr));
    assert!(
        stdout.contains("Gyro G1\\u{1b}[1A\\nGyro FORGED (24 runs) — 24 runs"),
        "{stdout}"
    );
    assert!(!stdout.contains('\u{1b}'), "{stdout}");
    assert!(
        !stdout.lines().any(|l| l.starts_with("Gyro FORGED")),
        "{stdout}"
    );
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(!page.contains('\u{1b}'));
    assert!(page.contains("G1\\u{1b}[1A"));
}

#[test]
fn validate_with_nothing_to_run_is_an_error() {
    for args in [
        vec!["validate", "--runs", "0", "--estimator-runs", "0"],
        vec![
            "validate",
            "--runs",
            "0",
            "--estimator-runs",
            "0",
            "--campaigns",
            "0",
            "--thermal-runs",
            "0",
            "--cross-runs",
            "0",
        ],
        vec![
            "validate",
            "--thermal-only",
            "--thermal-runs",
            "0",
            "--cross-runs",
            "0",
        ],
    ] {
        let out = run(&args);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains("nothing to run"), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
}

#[test]
fn simulate_campaign_refuses_the_options_it_does_not_use() {
    let dir = scratch("simulate_campaign_options");
    let runs = dir.join("runs");
    let file = dir.join("one.csv");
    let _ = std::fs::remove_dir_all(&runs);
    let _ = std::fs::remove_file(&file);
    let (runs_s, file_s) = (runs.to_str().unwrap(), file.to_str().unwrap());
    for (extra, option) in [
        (vec!["--thermal", "cold"], "--thermal"),
        (vec!["-o", file_s], "--output"),
        (vec!["--revolutions", "500"], "--revolutions"),
    ] {
        let mut args = vec!["simulate", "--campaign", runs_s, "--run-duration-s", "60"];
        args.extend(extra);
        let out = run(&args);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(option), "{args:?}: {stderr}");
        assert!(stderr.contains("--campaign"), "{args:?}: {stderr}");
        assert!(!runs.exists() && !file.exists(), "{args:?}");
    }
    // And the campaign's options without --campaign.
    for option in ["--gyros", "--run-duration-s"] {
        let value = if option == "--gyros" { "3" } else { "600" };
        let out = run(&["simulate", option, value, "-o", file_s]);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{option}: {stderr}");
        assert!(stderr.contains("--campaign"), "{option}: {stderr}");
        assert!(!file.exists(), "{option}");
    }
}
