//! Test campaigns: the statistics against an independent numpy/scipy
//! computation (tests/fixtures/campaign/make_campaign_reference.py), the
//! `campaign` command end to end on a simulated campaign, its errors, and
//! the Parquet files read back by an independent reader (pyarrow).

use rlg_sfc::campaign::{pool, scale_model, Direction, ScalePoint};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::rel;

const BIN: &str = env!("CARGO_BIN_EXE_rlg-sfc");

fn reference() -> Value {
    let path = common::fixture_dir("campaign").join("expected.json");
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn scratch(test: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("campaign")
        .join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Relative agreement with the reference: the same formulas in double
/// precision, different algorithms (QR against lstsq, bisection against
/// Brent), so 1e-9 leaves room for rounding only.
const TOLERANCE: f64 = 1e-9;

fn close(what: &str, got: f64, want: &Value) {
    let want = f(want);
    assert!(
        rel(got, want) < TOLERANCE || (got - want).abs() < 1e-12,
        "{what}: {got} against the reference {want}"
    );
}

fn close_estimate(what: &str, got: Option<rlg_sfc::uncertainty::Estimate>, want: &Value) {
    let got = got.unwrap_or_else(|| panic!("{what}: none"));
    close(&format!("{what}.value"), got.value, &want["value"]);
    if want.get("stderr").is_some() {
        close(&format!("{what}.stderr"), got.stderr, &want["stderr"]);
    }
    close(&format!("{what}.ci95[0]"), got.ci95[0], &want["ci95"][0]);
    close(&format!("{what}.ci95[1]"), got.ci95[1], &want["ci95"][1]);
}

#[test]
fn scale_model_matches_numpy_least_squares() {
    for case in reference()["scale"].as_array().unwrap() {
        let points: Vec<ScalePoint> = case["points"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| ScalePoint {
                y_ppm: f(&p["y_ppm"]),
                rate_deg_s: f(&p["rate_deg_s"]),
                direction: Direction::from_text(p["direction"].as_str().unwrap()).unwrap(),
                soak_c: Some(f(&p["soak_c"])),
            })
            .collect();
        let m = scale_model(&points).unwrap();
        assert_eq!(
            m.degrees_of_freedom as u64,
            case["degrees_of_freedom"].as_u64().unwrap()
        );
        close_estimate(
            "nonlinearity",
            m.nonlinearity_ppm,
            &case["nonlinearity_ppm"],
        );
        close_estimate("asymmetry", m.asymmetry_ppm, &case["asymmetry_ppm"]);
        close_estimate(
            "temperature coefficient",
            m.temperature_coefficient_ppm_per_c,
            &case["temperature_coefficient_ppm_per_c"],
        );
        close_estimate(
            "rate slope",
            m.rate_slope_ppm_per_deg_s,
            &case["rate_slope_ppm_per_deg_s"],
        );
        close_estimate(
            "between-run sd",
            m.between_run_sd_ppm,
            &case["between_run_sd_ppm"],
        );
    }
}

#[test]
fn random_effects_pool_matches_scipy() {
    for (k, case) in reference()["pool"].as_array().unwrap().iter().enumerate() {
        let values: Vec<f64> = case["values"].as_array().unwrap().iter().map(f).collect();
        let stderrs: Vec<f64> = case["stderrs"].as_array().unwrap().iter().map(f).collect();
        let p = pool(&values, &stderrs).unwrap();
        let what = |s: &str| format!("pool case {k}: {s}");
        close(&what("pooled"), p.pooled, &case["pooled"]);
        close(&what("stderr"), p.stderr, &case["stderr"]);
        close(&what("ci95 lo"), p.ci95[0], &case["ci95"][0]);
        close(&what("ci95 hi"), p.ci95[1], &case["ci95"][1]);
        // τ from a root find: bisection here, Brent there, to 1e-14 of τ².
        for (got, want) in [
            (p.between_run_sd, &case["between_run_sd"]),
            (p.between_run_sd_ci95[0], &case["between_run_sd_ci95"][0]),
            (p.between_run_sd_ci95[1], &case["between_run_sd_ci95"][1]),
        ] {
            assert!(
                (got - f(want)).abs() <= 1e-7 * f(want).max(1e-300) || got == f(want),
                "{}: {got} against {want}",
                what("between-run sd")
            );
        }
        close(
            &what("within_run_sd"),
            p.within_run_sd,
            &case["within_run_sd"],
        );
        close(&what("i2"), p.i2, &case["i2"]);
        close(&what("q"), p.q, &case["q"]);
        assert!(
            rel(p.q_p_value, f(&case["q_p_value"])) < 1e-8,
            "{}",
            what("q p-value")
        );
    }
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("rlg-sfc runs")
}

/// A simulated campaign of `gyros` gyros (24 runs of 15 min each) in `dir`.
fn simulated_campaign(dir: &Path, gyros: usize) -> Vec<String> {
    let out = run(&[
        "simulate",
        "--campaign",
        dir.to_str().unwrap(),
        "--gyros",
        &gyros.to_string(),
        "--run-duration-s",
        "900",
        "--seed",
        "11",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path().display().to_string())
        .filter(|p| p.ends_with(".csv") && !p.ends_with("manifest.csv"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 24 * gyros);
    files
}

#[test]
fn campaign_json_has_the_keys_and_recovers_the_simulated_terms() {
    let dir = scratch("json");
    let files = simulated_campaign(&dir, 3);
    let manifest = dir.join("manifest.csv");
    let mut args = vec![
        "campaign",
        "--json",
        "--manifest",
        manifest.to_str().unwrap(),
    ];
    args.extend(files.iter().map(String::as_str));
    let out = run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["format"], "rlg-sfc-campaign/1");
    assert_eq!(doc["runs"].as_array().unwrap().len(), 72);
    assert_eq!(doc["errors"].as_array().unwrap().len(), 0);
    let gyros = doc["gyros"].as_array().unwrap();
    assert_eq!(gyros.len(), 3);
    // Simulated truth (CampaignSpec::typical): 2 ppm, 1 ppm, 0.05 ppm/°C, σ 0.5 ppm.
    let truth = [
        ("nonlinearity_ppm", 2.0),
        ("asymmetry_ppm", 1.0),
        ("temperature_coefficient_ppm_per_c", 0.05),
        ("between_run_sd_ppm", 0.5),
    ];
    let mut covered = 0;
    for g in gyros {
        assert!(g["serial"].as_str().unwrap().starts_with("SIM-"));
        assert_eq!(g["runs"].as_array().unwrap().len(), 24);
        let k = &g["scale_factor_pulse_per_arcsec"];
        assert!(rel(f(&k["value"]), 2.1442501069) < 2e-5, "{k}");
        assert!(f(&k["stderr"]) > 0.0);
        for (key, value) in truth {
            let e = &g[key];
            for field in ["value", "stderr"] {
                assert!(e[field].is_f64(), "{key}.{field}: {e}");
            }
            let (lo, hi) = (f(&e["ci95"][0]), f(&e["ci95"][1]));
            assert!(lo < f(&e["value"]) && f(&e["value"]) < hi, "{key}: {e}");
            covered += (lo <= value && value <= hi) as usize;
            // Far from the truth would be a scale error, not chance.
            assert!(
                (f(&e["value"]) - value).abs() < 6.0 * f(&e["stderr"]),
                "{key}: {e}"
            );
        }
        let rep = &g["repeatability"];
        for term in common::ESTIMATE_KEYS {
            for key in ["pooled", "ci95", "between_run_sd", "within_run_sd", "i2"] {
                assert!(!rep[term][key].is_null(), "{term}.{key}: {}", rep[term]);
            }
            let i2 = f(&rep[term]["i2"]);
            assert!((0.0..=1.0).contains(&i2));
        }
        for term in ["alpha_per_s", "thermal_delay_s"] {
            assert!(f(&rep[term]["ci95"][0]) >= 0.0, "{term}: {}", rep[term]);
        }
    }
    // 12 intervals at 95%: at least 9 hold the truth unless something is off.
    assert!(covered >= 9, "{covered} of 12 intervals hold the truth");
    // Three gyros: the control limits are drawn, no gyro is flagged, and
    // the charts say so (the page's sentence and the report's note read it).
    let charts = doc["charts"].as_array().unwrap();
    assert!(!charts.is_empty());
    for c in charts {
        assert_eq!(c["flags_outliers"], false, "{}", c["term"]);
        assert!(c["points"]
            .as_array()
            .unwrap()
            .iter()
            .all(|p| p["outlier"] == false));
    }
    let html = dir.join("campaign.html");
    let mut args = vec![
        "campaign",
        "--html",
        html.to_str().unwrap(),
        "--manifest",
        manifest.to_str().unwrap(),
    ];
    args.extend(files.iter().map(String::as_str));
    let out = run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = std::fs::read_to_string(&html).unwrap();
    assert!(
        report.contains("With 3 gyros no gyro is flagged: the robust σ of fewer than 6 is too uncertain, so the limits are drawn for reference only."),
        "the report's note on the control charts"
    );
    // Every run has a direction and an absolute scale factor.
    for r in doc["runs"].as_array().unwrap() {
        assert!(matches!(r["direction"].as_str(), Some("cw" | "ccw")));
        assert!(f(&r["scale_factor_pulse_per_arcsec"]["stderr"]) > 0.0);
    }
    // The same metadata from the comment lines alone (no manifest).
    let mut args = vec!["campaign", "--json"];
    args.extend(files.iter().map(String::as_str));
    let alone: Value = serde_json::from_slice(&run(&args).stdout).unwrap();
    assert_eq!(alone["gyros"], doc["gyros"]);
    // Control charts with three gyros.
    assert!(!doc["charts"].as_array().unwrap().is_empty());
}

#[test]
fn the_same_file_twice_is_counted_once() {
    let dir = scratch("duplicates");
    let files = simulated_campaign(&dir, 1);
    // One file again, by its own path and as a copy under another name.
    let copy = dir.join("copy_of_first.csv");
    std::fs::copy(&files[0], &copy).unwrap();
    let mut args = vec!["campaign", "--json"];
    args.extend(files.iter().map(String::as_str));
    args.push(&files[0]);
    args.push(copy.to_str().unwrap());
    let out = run(&args);
    assert!(
        !out.status.success(),
        "a refused file fails the exit status"
    );
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["runs"].as_array().unwrap().len(), 24, "each run once");
    let errors = doc["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 2, "{errors:?}");
    for e in errors {
        let message = e["expected"].as_str().unwrap_or_default();
        assert_eq!(e["kind"], "duplicate", "{e}");
        assert!(
            message.contains("the same bytes as") && message.contains(&files[0]),
            "{e}"
        );
    }
}

#[test]
fn simulated_campaigns_are_bounded() {
    let dir = scratch("bounded");
    for bad in ["0", "nan", "1e12", "86401", "9"] {
        let out = run(&[
            "simulate",
            "--campaign",
            dir.to_str().unwrap(),
            "--run-duration-s",
            bad,
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {stderr}");
        assert!(
            stderr.contains("expected") && stderr.contains("86400"),
            "{bad}: {stderr}"
        );
    }
    // 1000 gyros of day-long runs: about 1.5 billion revolutions.
    let out = run(&[
        "simulate",
        "--campaign",
        dir.to_str().unwrap(),
        "--gyros",
        "1000",
        "--run-duration-s",
        "86400",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("million revolutions, more than"),
        "{stderr}"
    );
    assert!(!dir.join("manifest.csv").exists(), "nothing written");
}

#[test]
fn bad_metadata_is_named_and_the_other_files_are_kept() {
    let dir = scratch("errors");
    let files = simulated_campaign(&dir, 1);
    // A manifest naming a missing file, and a direction that is no word.
    let manifest = dir.join("bad_manifest.csv");
    let first = Path::new(&files[0])
        .file_name()
        .unwrap()
        .to_str()
        .unwrap()
        .to_string();
    std::fs::write(
        &manifest,
        format!("file,serial,direction\n{first},G1,\nmissing.csv,G1,cw\n"),
    )
    .unwrap();
    let mut args = vec![
        "campaign",
        "--json",
        "--manifest",
        manifest.to_str().unwrap(),
    ];
    args.extend(files.iter().map(String::as_str));
    let out = run(&args);
    assert!(!out.status.success());
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        doc["runs"].as_array().unwrap().len(),
        24,
        "no good file is lost"
    );
    let errors = doc["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert_eq!(errors[0]["value"], "missing.csv");
    assert_eq!(errors[0]["line"], 3);
    assert!(errors[0]["file"]
        .as_str()
        .unwrap()
        .ends_with("bad_manifest.csv"));
    // Run 1 is in G1 (the manifest's serial over the comment line's).
    assert_eq!(doc["gyros"][0]["serial"], "G1");

    // The campaign of the first file under `manifest` as it is now.
    let with_manifest = || {
        run(&[
            "campaign",
            "--json",
            "--manifest",
            manifest.to_str().unwrap(),
            &files[0],
        ])
    };
    std::fs::write(&manifest, format!("file,direction\n{first},sideways\n")).unwrap();
    let out = with_manifest();
    assert!(!out.status.success());
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    let e = &doc["errors"][0];
    assert_eq!(
        (e["line"].as_u64(), e["value"].as_str()),
        (Some(2), Some("sideways"))
    );
    assert!(e["expected"].as_str().unwrap().contains("ccw"), "{e}");
    // The column is named as the manifest writes it.
    std::fs::write(&manifest, format!("file,Soak_C\n{first},NaN\n")).unwrap();
    let out = with_manifest();
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["errors"][0]["column"], "Soak_C", "{}", doc["errors"]);

    // A direction that disagrees with the counts; a soak that is no number;
    // counts that change sign.
    let text = std::fs::read_to_string(&files[0]).unwrap();
    let ccw = text.contains("# direction = ccw");
    let wrong = dir.join("wrong_direction.csv");
    std::fs::write(
        &wrong,
        text.replacen(
            if ccw {
                "# direction = ccw"
            } else {
                "# direction = cw"
            },
            if ccw {
                "# direction = cw"
            } else {
                "# direction = ccw"
            },
            1,
        ),
    )
    .unwrap();
    let soak = dir.join("bad_soak.csv");
    std::fs::write(&soak, text.replacen("# soak_c = ", "# soak_c = warm", 1)).unwrap();
    let mixed = dir.join("mixed_sign.csv");
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let row = lines
        .iter()
        .position(|l| l.starts_with(char::is_numeric))
        .unwrap()
        + 5;
    let count = lines[row].rsplit(',').next().unwrap().to_string();
    let flipped = if let Some(c) = count.strip_prefix('-') {
        c.to_string()
    } else {
        format!("-{count}")
    };
    lines[row] = lines[row].replacen(&count, &flipped, 1);
    std::fs::write(&mixed, lines.join("\n") + "\n").unwrap();
    let out = run(&[
        "campaign",
        "--json",
        wrong.to_str().unwrap(),
        soak.to_str().unwrap(),
        mixed.to_str().unwrap(),
        &files[1],
    ]);
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["runs"].as_array().unwrap().len(), 1);
    let errors = doc["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 3, "{errors:?}");
    assert!(
        errors[0]["expected"]
            .as_str()
            .unwrap()
            .contains("disagrees with the sign of the counts"),
        "{}",
        errors[0]
    );
    assert_eq!(errors[1]["line"], 4);
    assert!(errors[1]["value"].as_str().unwrap().starts_with("warm"));
    assert_eq!(errors[2]["line"].as_u64(), Some(row as u64 + 1));
    assert!(
        errors[2]["expected"].as_str().unwrap().contains("one way"),
        "{}",
        errors[2]
    );
}

/// Reads a Parquet file with pyarrow (independent of the Rust writer) and
/// returns {"rows", "columns", "metadata", "data": {column: [values]}}.
fn read_with_pyarrow(path: &Path) -> Value {
    let script = r#"
import json, sys
import pyarrow.parquet as pq
f = pq.ParquetFile(sys.argv[1])
t = f.read()
meta = {k.decode(): v.decode() for k, v in (f.metadata.metadata or {}).items()}
def clean(v):
    return None if isinstance(v, float) and v != v else v
print(json.dumps({"rows": t.num_rows, "columns": t.schema.names, "metadata": meta,
                  "types": {f.name: str(f.type) for f in t.schema},
                  "data": {n: [clean(v) for v in t.column(n).to_pylist()] for n in t.schema.names}}))
"#;
    let out = Command::new("python3")
        .args(["-c", script, path.to_str().unwrap()])
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "pyarrow could not read {} (is it installed? scripts/setup.sh test installs it): {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn parquet_files_read_back_with_pyarrow() {
    let dir = scratch("parquet");
    let files = simulated_campaign(&dir, 1);
    let bad = dir.join("bad.csv");
    std::fs::write(
        &bad,
        "# kn = 2.1442501069\nperiod_s,count\n1.4,2779232\nnan,2779230\n",
    )
    .unwrap();
    // analyze --parquet: one row per file, the bad one as an error row.
    let parquet = dir.join("analyze.parquet");
    let mut args = vec![
        "analyze",
        "--json",
        "--latitude-deg",
        "28.2",
        "--gyro-serial",
        "G-7",
        "--parquet",
        parquet.to_str().unwrap(),
    ];
    args.extend(files[..4].iter().map(String::as_str));
    args.push(bad.to_str().unwrap());
    let out = run(&args);
    assert!(!out.status.success(), "the bad file fails the command");
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    let table = read_with_pyarrow(&parquet);
    assert_eq!(table["rows"], 5);
    assert_eq!(table["metadata"]["format"], "rlg-sfc-fleet/1");
    let data = &table["data"];
    assert_eq!(
        data["status"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|s| *s == "ok")
            .count(),
        4
    );
    assert_eq!(data["status"][4], "error");
    assert_eq!(data["error_line"][4], 4);
    assert!(data["error"][4].as_str().unwrap().contains("bad.csv"));
    assert_eq!(table["types"]["dsfc1_ppm_per_h"], "double");
    assert_eq!(table["types"]["revolutions"], "int64");
    let inputs = report["provenance"]["inputs"].as_array().unwrap();
    for k in 0..4 {
        let run = &report["runs"][k];
        assert_eq!(data["file"][k], files[k].as_str());
        assert_eq!(data["serial"][k], "G-7");
        assert_eq!(data["software_version"][k], report["provenance"]["version"]);
        assert_eq!(data["sha256"][k], inputs[k]["sha256"]);
        assert_eq!(data["settings_latitude_deg"][k], 28.2);
        // Every number exactly as in the JSON report.
        for key in [
            "dsfc1_ppm_per_h",
            "alpha_per_s",
            "mean_rate_deg_h",
            "thermal_delay_s",
        ] {
            assert_eq!(data[key][k], run[key], "{key}");
        }
        assert_eq!(
            data["uncertainty_dsfc1_ppm_per_h_stderr"][k],
            run["uncertainty"]["dsfc1_ppm_per_h"]["stderr"]
        );
        assert_eq!(
            data["uncertainty_dsfc1_ppm_per_h_ci95_hi"][k],
            run["uncertainty"]["dsfc1_ppm_per_h"]["ci95"][1]
        );
        assert_eq!(
            data["terms_exponential_supported"][k],
            run["terms"]["exponential"]["supported"]
        );
        assert_eq!(data["direction"][k], run["direction"]);
        assert_eq!(data["earth_bias_deg_h"][k], run["earth"]["bias_deg_h"]);
    }
    // campaign --parquet: the campaign's columns beside them.
    let parquet = dir.join("campaign.parquet");
    let mut args = vec!["campaign", "--json", "--parquet", parquet.to_str().unwrap()];
    args.extend(files.iter().map(String::as_str));
    let out = run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    let table = read_with_pyarrow(&parquet);
    assert_eq!(table["rows"], 24);
    let data = &table["data"];
    for (k, r) in doc["runs"].as_array().unwrap().iter().enumerate() {
        assert_eq!(data["serial"][k], r["serial"]);
        assert_eq!(data["campaign_direction"][k], r["direction"]);
        assert_eq!(data["campaign_soak_c"][k], r["soak_c"]);
        assert_eq!(
            data["campaign_scale_factor_pulse_per_arcsec_value"][k],
            r["scale_factor_pulse_per_arcsec"]["value"]
        );
        assert_eq!(
            data["campaign_scale_factor_pulse_per_arcsec_stderr"][k],
            r["scale_factor_pulse_per_arcsec"]["stderr"]
        );
    }
}

#[test]
fn counter_clockwise_runs_are_the_clockwise_run_negated() {
    // The same counts negated: the same terms, the direction ccw, and the
    // Earth-rate bias from −Ω_m.
    let dir = scratch("ccw");
    let out = run(&["simulate", "--revolutions", "3000", "--seed", "4"]);
    let text = String::from_utf8(out.stdout).unwrap();
    let negated: String = text
        .lines()
        .map(|l| {
            if l.starts_with(char::is_numeric) {
                let (head, count) = l.rsplit_once(',').unwrap();
                format!("{head},-{count}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let (cw, ccw) = (dir.join("cw.csv"), dir.join("ccw.csv"));
    std::fs::write(&cw, &text).unwrap();
    std::fs::write(&ccw, &negated).unwrap();
    let out = run(&[
        "analyze",
        "--json",
        "--latitude-deg",
        "30",
        cw.to_str().unwrap(),
        ccw.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    let (a, b) = (&doc["runs"][0], &doc["runs"][1]);
    assert_eq!(
        (a["direction"].as_str(), b["direction"].as_str()),
        (Some("cw"), Some("ccw"))
    );
    for key in [
        "dsfc0_ppm",
        "dsfc1_ppm_per_h",
        "dsfc2_ppm",
        "alpha_per_s",
        "mean_rate_deg_h",
    ] {
        assert_eq!(a[key], b[key], "{key}");
    }
    let omega_e = 15.041_067 * 30f64.to_radians().sin();
    let m = f(&a["mean_rate_deg_h"]);
    assert!((f(&a["earth"]["bias_deg_h"]) - (m - omega_e)).abs() < 1e-9);
    assert!((f(&b["earth"]["bias_deg_h"]) - (-m - omega_e)).abs() < 1e-9);
    assert!(b["notes"].to_string().contains("counter-clockwise"));
}

/// A simulated run of `revolutions` with `seed` at `path`, with `head`
/// (comment lines) before it.
fn simulated_run(path: &Path, seed: u64, head: &str) {
    let out = run(&[
        "simulate",
        "--revolutions",
        "3000",
        "--seed",
        &seed.to_string(),
    ]);
    assert!(out.status.success());
    std::fs::write(
        path,
        format!("{head}{}", String::from_utf8(out.stdout).unwrap()),
    )
    .unwrap();
}

fn stderr_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_manifest_key_given_twice_is_refused_naming_it_and_its_line() {
    let dir = scratch("repeated_keys");
    let file = dir.join("run.csv");
    simulated_run(&file, 3, "");
    let file = file.to_str().unwrap();
    // Each case: the manifest, and what its error must name (the line is
    // the one of the repeated key, counted by hand in the text).
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        // The second "runs" replaced the first: the whole manifest gone.
        (
            "runs.json",
            format!(
                "{{\"runs\": [{{\"file\": \"{file}\", \"serial\": \"G1\"}}],\n\"runs\": []}}\n"
            ),
            vec!["line 2", "\"runs\"", "given again"],
        ),
        (
            "serial.json",
            format!("[{{\"file\": \"{file}\",\n \"serial\": \"G1\",\n \"serial\": \"G2\"}}]\n"),
            vec!["line 3", "runs[0].serial", "given again"],
        ),
        // Deep inside a key the reader does not use.
        (
            "nested.json",
            format!("[{{\"file\": \"{file}\", \"extra\": {{\"a\": 1,\n\n \"a\": 2}}}}]\n"),
            vec!["line 3", "runs[0].extra.a", "given again"],
        ),
        // Two spellings of one key.
        (
            "spelling.json",
            format!("[{{\"file\": \"{file}\", \"soak_c\": 20, \"Soak C\": 60}}]\n"),
            vec!["line 1", "\"soak_c\"", "\"Soak C\"", "soak_c"],
        ),
        // Two names of one value.
        (
            "aliases.json",
            format!("[{{\"file\": \"{file}\", \"sn\": \"G2\", \"serial\": \"G1\"}}]\n"),
            vec!["line 1", "runs[0].sn", "\"serial\" and \"sn\""],
        ),
        // Two columns of one value in a CSV manifest, in a row giving both.
        (
            "columns.csv",
            format!("file,serial,sn\n{file},,G1\n{file}x,G2,G3\n"),
            vec!["line 3", "\"serial\"", "\"sn\""],
        ),
        // One column twice.
        (
            "spelt_twice.csv",
            format!("file,Soak_C,soak c\n{file},20,20\n"),
            vec!["line 1", "\"Soak_C\"", "\"soak c\""],
        ),
    ];
    for (name, text, words) in cases {
        let manifest = dir.join(name);
        std::fs::write(&manifest, text).unwrap();
        let out = run(&["campaign", "--manifest", manifest.to_str().unwrap(), file]);
        assert!(!out.status.success(), "{name}: accepted");
        let stderr = stderr_of(&out);
        assert!(stderr.contains(name), "{name}: {stderr}");
        for word in words {
            assert!(stderr.contains(word), "{name}: lacks {word:?}: {stderr}");
        }
    }
    // A `dir` column of folders beside the direction: no second direction.
    let manifest = dir.join("dir.csv");
    std::fs::write(
        &manifest,
        format!("file,dir,direction,serial\n{file},/data/2026/run1,cw,G1\n"),
    )
    .unwrap();
    let out = run(&["campaign", "--manifest", manifest.to_str().unwrap(), file]);
    assert!(out.status.success(), "{}", stderr_of(&out));
    // Keys given once each, the same manifest otherwise: accepted.
    let manifest = dir.join("once.json");
    std::fs::write(
        &manifest,
        format!("{{\"runs\": [{{\"file\": \"{file}\", \"serial\": \"G1\", \"extra\": {{\"a\": 1, \"b\": [{{\"a\": 2}}]}}}}], \"note\": 1}}\n"),
    )
    .unwrap();
    let out = run(&[
        "campaign",
        "--json",
        "--manifest",
        manifest.to_str().unwrap(),
        file,
    ]);
    assert!(out.status.success(), "{}", stderr_of(&out));
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["runs"][0]["serial"], "G1");
}

#[test]
fn a_manifest_row_matching_two_files_is_refused_naming_both() {
    let dir = scratch("ambiguous_rows");
    for sub in ["A", "B"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    let (a, b) = (dir.join("A/run.csv"), dir.join("B/run.csv"));
    simulated_run(&a, 1, "");
    simulated_run(&b, 2, "");
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let campaign = |manifest_text: &str, files: &[&str]| {
        let manifest = dir.join("manifest.csv");
        std::fs::write(&manifest, manifest_text).unwrap();
        let mut args = vec![
            "campaign",
            "--json",
            "--manifest",
            manifest.to_str().unwrap(),
        ];
        args.extend(files);
        let out = run(&args);
        let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
        (out.status.success(), doc)
    };
    // A name-only row: neither file is given G1 (it names neither for sure).
    let (ok, doc) = campaign("file,serial\nrun.csv,G1\n", &[a, b]);
    assert!(!ok);
    assert_eq!(doc["runs"].as_array().unwrap().len(), 0, "{doc}");
    let errors = doc["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 2, "{errors:?}");
    for e in errors {
        assert_eq!(
            (e["line"].as_u64(), e["value"].as_str()),
            (Some(2), Some("run.csv")),
            "{e}"
        );
        let message = e["expected"].as_str().unwrap();
        assert!(message.contains(a) && message.contains(b), "{e}");
    }
    // A row naming one of them by its path: that one keeps it, the other
    // (same name, another folder) is refused, whichever comes first.
    for files in [[a, b], [b, a]] {
        let (ok, doc) = campaign(&format!("file,serial\n{a},G1\n"), &files);
        assert!(!ok);
        let runs = doc["runs"].as_array().unwrap();
        assert_eq!(runs.len(), 1, "{doc}");
        assert_eq!(
            (runs[0]["name"].as_str(), runs[0]["serial"].as_str()),
            (Some(a), Some("G1"))
        );
        let errors = doc["errors"].as_array().unwrap();
        assert_eq!(errors.len(), 1, "{errors:?}");
        assert!(
            errors[0]["expected"].as_str().unwrap().contains(b),
            "{errors:?}"
        );
    }
    // A file given by another spelling that matches two rows by its name.
    let (ok, doc) = campaign(
        &format!("file,serial\n{a},G1\n{b},G2\n"),
        &[&format!("{}/A/./run.csv", dir.display())],
    );
    assert!(!ok);
    assert_eq!(doc["runs"].as_array().unwrap().len(), 0, "{doc}");
    let e = &doc["errors"][0];
    assert_eq!(e["line"].as_u64(), Some(3), "{e}");
    assert!(e["expected"].as_str().unwrap().contains("line 2"), "{e}");
    // Each file its own row: both runs, no error.
    let (ok, doc) = campaign(&format!("file,serial\n{a},G1\n{b},G2\n"), &[a, b]);
    assert!(ok, "{doc}");
    let serials: Vec<&str> = doc["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["serial"].as_str().unwrap())
        .collect();
    assert_eq!(serials, ["G1", "G2"]);
}

#[test]
fn the_files_disagreeing_comment_lines_are_noted_in_the_campaign() {
    let dir = scratch("comment_notes");
    let file = dir.join("appended.csv");
    // Two files' comment blocks, one after the other.
    simulated_run(
        &file,
        5,
        "# serial = RLG-07\n# turn_on = 1\n# serial = RLG-08\n",
    );
    let file = file.to_str().unwrap();
    // analyze's note, word for word (the message of two comment lines that
    // disagree: the first line's value is used).
    let note = "the file's # serial lines disagree: line 1 gives RLG-07, line 3 RLG-08; the first is used (two files appended?)";
    let analyze = run(&["analyze", file]);
    assert!(
        String::from_utf8_lossy(&analyze.stdout).contains(note)
            || stderr_of(&analyze).contains(note)
    );
    let out = run(&["campaign", "--json", file]);
    assert!(out.status.success(), "{}", stderr_of(&out));
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["runs"][0]["serial"], "RLG-07");
    assert_eq!(doc["runs"][0]["notes"][0], note, "{}", doc["runs"][0]);
    let html = dir.join("campaign.html");
    let out = run(&["campaign", "--html", html.to_str().unwrap(), file]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains(&format!("{file}: {note}")), "{text}");
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(
        page.contains("the file&#39;s # serial lines disagree: line 1 gives RLG-07, line 3 RLG-08"),
        "no note in the HTML"
    );
    // A file whose lines agree: no such note.
    let quiet = dir.join("quiet.csv");
    simulated_run(&quiet, 5, "# serial = RLG-07\n# serial = RLG-07\n");
    let out = run(&["campaign", "--json", quiet.to_str().unwrap()]);
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        !doc["runs"][0]["notes"].to_string().contains("disagree"),
        "{doc}"
    );
}

#[test]
fn a_manifest_over_16_mb_is_refused_with_advice_for_a_manifest() {
    let dir = scratch("huge_manifest");
    let file = dir.join("run.csv");
    simulated_run(&file, 3, "");
    let manifest = dir.join("manifest.csv");
    let mut text = String::from("file,serial\n");
    while text.len() <= 16 * 1024 * 1024 {
        text.push_str("some_run_file_name.csv,G1\n");
    }
    std::fs::write(&manifest, &text).unwrap();
    let out = run(&[
        "campaign",
        "--manifest",
        manifest.to_str().unwrap(),
        file.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let stderr = stderr_of(&out);
    assert!(
        stderr.contains("manifest.csv") && stderr.contains("16 MB"),
        "{stderr}"
    );
    assert!(stderr.contains("one short row per run file"), "{stderr}");
    assert!(
        !stderr.contains("split the run"),
        "advice for a run file: {stderr}"
    );
}

/// Peak memory of a campaign with a 12 MB manifest (of short rows, one
/// naming the file given) stays under 10× the manifest + 50 MB, as CSV and
/// as JSON (0.7 and 0.6 GB before: every row's own strings, a JSON tree of
/// the document and an error per row naming no file).
#[cfg(target_os = "linux")]
#[test]
fn a_12_mb_manifest_is_read_within_ten_times_its_size() {
    let dir = scratch("manifest_memory");
    let file = dir.join("run.csv");
    simulated_run(&file, 3, "");
    let file = file.to_str().unwrap();
    let target = 12_000_000;
    let mut csv = format!("file,serial,direction\n{file},G1,cw\n");
    let mut json = format!("[{{\"file\":\"{file}\",\"serial\":\"G1\",\"direction\":\"cw\"}}");
    let mut k = 0u64;
    while csv.len() < target {
        csv.push_str(&format!("r{k},G{},cw\n", k % 7));
        k += 1;
    }
    let mut k = 0u64;
    while json.len() < target {
        json.push_str(&format!(",{{\"file\":\"r{k}\"}}"));
        k += 1;
    }
    json.push_str("]\n");
    for (name, text) in [("m.csv", csv), ("m.json", json)] {
        let manifest = dir.join(name);
        std::fs::write(&manifest, &text).unwrap();
        let size = text.len() as f64;
        for json_out in [false, true] {
            let mut args = vec!["campaign", "--manifest", manifest.to_str().unwrap()];
            if json_out {
                args.push("--json");
            }
            args.push(file);
            let (success, stderr, peak_bytes) = common::measure::run_measured_apart(&args);
            let limit = 10.0 * size + 50e6;
            assert!(
                (peak_bytes as f64) < limit,
                "{args:?}: peak {peak_bytes} bytes for a manifest of {size} (limit {limit})"
            );
            // The rows naming no given file fail the campaign, counted
            // after the first ones.
            assert!(!success);
            assert!(
                stderr.contains("more rows"),
                "{name}: {}",
                &stderr[stderr.len().saturating_sub(2000)..]
            );
        }
    }
}

/// Measures the command [`common::measure::run_measured_apart`] hands over.
#[cfg(target_os = "linux")]
#[test]
fn measure_apart() {
    common::measure::measure_apart(BIN);
}

/// The campaign of `files` (the files' own comment lines give serial,
/// direction, rate and soak), built as the page builds it.
fn campaign_of(files: &[String]) -> rlg_sfc::campaign::Campaign {
    use rlg_sfc::provenance::InputFile;
    let mut builder = rlg_sfc::fleet::CampaignBuilder::new(
        rlg_sfc::settings::Settings::default(),
        Default::default(),
        None,
    );
    for file in files {
        let bytes = std::fs::read(file).unwrap();
        let record = InputFile::of(file, &bytes);
        assert!(
            builder.add(file, Ok(&bytes), Some(record)).is_none(),
            "{file}"
        );
    }
    builder.campaign()
}

/// Decimals of a number as text ("0.0050" → 4).
fn decimals(text: &str) -> usize {
    text.split_once('.').map_or(0, |(_, d)| d.len())
}

/// Significant digits of a number as text ("0.0050" → 2, "205" → 3).
fn significant(text: &str) -> usize {
    let digits: String = text.chars().filter(|c| c.is_ascii_digit()).collect();
    digits.trim_start_matches('0').len()
}

/// A value shown rounded to its σ (the run view's rule): σ to two
/// significant digits (or to the unit, from σ ≥ 10), the value to σ's
/// decimal, and the text within half a last digit of the number.
fn assert_rounded(what: &str, value: &str, sigma: &str, number: f64) {
    assert_eq!(
        decimals(value),
        decimals(sigma),
        "{what}: {value} ± {sigma}"
    );
    // Two significant digits, or three where σ rounded up to the next
    // decade (0.00998 → "0.0100").
    let digits: String = sigma.chars().filter(|c| c.is_ascii_digit()).collect();
    if decimals(sigma) > 0 && digits.trim_start_matches('0') != "100" {
        assert_eq!(significant(sigma), 2, "{what}: σ {sigma}");
    }
    let shown: f64 = value.parse().unwrap_or_else(|_| panic!("{what}: {value}"));
    let half = 0.5 * 10f64.powi(-(decimals(value) as i32));
    assert!(
        (shown - number).abs() <= half * (1.0 + 1e-9),
        "{what}: {value} for {number}"
    );
}

#[test]
fn alpha_and_the_thermal_delay_are_pooled_as_one_ln_alpha() {
    // The pool of ln α, made here from each run's α and σ_α with `pool`
    // (itself checked against scipy above): α = e^μ, 1/α = e^−μ, the same
    // runs in both, the intervals each other's reciprocals.
    let dir = scratch("ln-alpha");
    let files = simulated_campaign(&dir, 1);
    let c = campaign_of(&files);
    let g = &c.gyros[0];
    let (ln, ln_s): (Vec<f64>, Vec<f64>) = c
        .runs
        .iter()
        .map(|r| {
            let a = r.terms[0];
            assert_eq!(a.term, "alpha_per_s");
            let s = a.stderr.unwrap_or(f64::NAN);
            if a.value > 0.0 {
                (a.value.ln(), s / a.value)
            } else {
                (f64::NAN, f64::NAN)
            }
        })
        .unzip();
    let want = pool(&ln, &ln_s).unwrap();
    let got = |term: &str| {
        g.pooled
            .iter()
            .find(|(k, _)| *k == term)
            .unwrap()
            .1
            .unwrap()
    };
    let (alpha, delay) = (got("alpha_per_s"), got("thermal_delay_s"));
    assert!(rel(alpha.pooled, want.pooled.exp()) < 1e-12);
    assert!(rel(delay.pooled, (-want.pooled).exp()) < 1e-12);
    assert!(rel(alpha.pooled * delay.pooled, 1.0) < 1e-12);
    assert_eq!((alpha.runs, delay.runs), (want.runs, want.runs));
    assert_eq!(alpha.left_out, delay.left_out);
    assert!(rel(alpha.ci95[0], want.ci95[0].exp()) < 1e-12);
    assert!(rel(delay.ci95[0] * alpha.ci95[1], 1.0) < 1e-12);
    // The document says how: the ln-scale pool beside the derived values.
    let doc: Value = serde_json::from_str(&c.to_json()).unwrap();
    let rep = &doc["gyros"][0]["repeatability"];
    assert!(rel(f(&rep["thermal_delay_s"]["ln"]["pooled"]), want.pooled) < 1e-12);
    assert_eq!(rep["alpha_per_s"]["runs"], rep["thermal_delay_s"]["runs"]);
}

#[test]
fn the_campaign_view_is_labelled_and_rounded_as_the_run_view() {
    let dir = scratch("view");
    let files = simulated_campaign(&dir, 1);
    let c = campaign_of(&files);
    let view = rlg_sfc::campaign_view::campaign_view(&c);
    let g = &view.gyros[0];
    let text = serde_json::to_string(&view).unwrap();
    for raw in [
        "alpha_per_s",
        "dsfc1_ppm_per_h",
        "scale_factor_pulse_per_arcsec",
        "thermal_delay_s",
    ] {
        // Only the charts' `key` may name them (none here: one gyro).
        assert!(!text.contains(raw), "raw key {raw} in the view");
    }
    let labels: Vec<&str> = g.pooled.iter().map(|p| p.label.as_str()).collect();
    assert_eq!(
        labels,
        ["α", "thermal delay 1/α", "ΔSFC0", "ΔSFC1", "ΔSFC2", "dθ"]
    );
    let units: Vec<&str> = g.pooled.iter().map(|p| p.unit.as_str()).collect();
    assert_eq!(units, ["1/s", "s", "ppm", "ppm/h", "ppm", "arcsec/h"]);
    let s = &c.gyros[0];
    let k = s.scale_factor_pulse_per_arcsec.unwrap();
    assert_eq!(g.quantities[0].unit, "pulse/arcsec");
    assert_rounded("K", &g.quantities[0].value, &g.quantities[0].sigma, k.value);
    for (row, e) in g.quantities[1..].iter().zip([
        s.nonlinearity_ppm,
        s.asymmetry_ppm,
        s.temperature_coefficient_ppm_per_c,
        s.rate_slope_ppm_per_deg_s,
        s.between_run_sd_ppm,
    ]) {
        let e = e.unwrap();
        assert_rounded(&row.label, &row.value, &row.sigma, e.value);
        assert!(!row.value.contains('e'), "{}: {}", row.label, row.value);
    }
    for (row, (_, p)) in g.pooled.iter().zip(&s.pooled) {
        let p = p.unwrap();
        assert_rounded(&row.label, &row.value, &row.sigma, p.pooled);
        assert_eq!(row.runs, format!("{} of 24", p.runs));
    }
    // α and 1/α: the same runs, said so.
    assert_eq!(g.pooled[0].runs, g.pooled[1].runs);
    assert!(g.pooled[1].note.as_deref().unwrap().contains("ln α"));
    // The runs' table: K − K_n rounded to its σ, the rate as set.
    assert_eq!(g.runs.len(), 24);
    for (row, r) in g.runs.iter().zip(c.runs.iter()) {
        let k = r.scale_factor_pulse_per_arcsec.unwrap();
        let sigma_ppm = k.stderr / k.value * 1e6;
        assert_rounded(
            &row.file,
            &row.error_ppm,
            &row.sigma_ppm,
            r.scale_factor_error_ppm.unwrap(),
        );
        assert!(rel(row.sigma_ppm.parse().unwrap(), sigma_ppm) < 0.05);
        assert!(
            ["100", "250", "400"].contains(&row.rate_deg_s.as_str()),
            "{}",
            row.rate_deg_s
        );
    }
    // All four figures are drawn for a gyro with three rates, both
    // directions and two soaks.
    assert!(g.figures.iter().all(|f| f.drawn), "{:?}", g.figures);
}

#[test]
fn a_gyro_with_one_rate_and_one_direction_says_so_instead_of_an_empty_figure() {
    let dir = scratch("one-rate");
    let files: Vec<String> = simulated_campaign(&dir, 1)
        .into_iter()
        .filter(|f| f.contains("_r100_cw_"))
        .collect();
    assert_eq!(files.len(), 4);
    let c = campaign_of(&files);
    let view = rlg_sfc::campaign_view::campaign_view(&c);
    let note = |id: &str| {
        let card = view.gyros[0].figures.iter().find(|f| f.id == id).unwrap();
        (card.drawn, card.note.clone().unwrap_or_default())
    };
    assert_eq!(
        note("rate"),
        (
            false,
            "One input rate (100 deg/s): no scale factor against rate to draw.".into()
        )
    );
    assert_eq!(
        note("direction"),
        (false, "Only cw runs: no cw against ccw to draw.".into())
    );
    assert_eq!(note("soak"), (true, String::new()));
    // The HTML report: the sentence instead of the figure; the drawn
    // figures are SVG images with their text alternative.
    let html = rlg_sfc::fleet::campaign_html(
        &c,
        &rlg_sfc::provenance::Provenance::new(
            "2026-12-25T00:00:00Z".into(),
            &rlg_sfc::settings::Settings::default(),
            Vec::new(),
        ),
    );
    assert!(html.contains("One input rate (100 deg/s): no scale factor against rate to draw."));
    assert_eq!(
        html.matches("<svg role=\"img\" aria-label=\"").count(),
        2,
        "soak and forest"
    );
}

#[test]
fn the_control_charts_limits_read_apart_and_the_delays_are_positive() {
    let dir = scratch("charts");
    let files = simulated_campaign(&dir, 3);
    let c = campaign_of(&files);
    let view = rlg_sfc::campaign_view::campaign_view(&c);
    assert_eq!(view.charts.len(), c.charts.len());
    for (row, chart) in view.charts.iter().zip(&c.charts) {
        assert!(
            !row.label.is_empty() && !row.label.contains('_'),
            "{}",
            row.key
        );
        assert!(
            row.center != row.lower && row.center != row.upper,
            "{row:?}"
        );
        let (lower, upper): (f64, f64) = (row.lower.parse().unwrap(), row.upper.parse().unwrap());
        // Rounded, but within a tenth of the half-width of the limits.
        let half = 0.5 * (chart.limits[1] - chart.limits[0]);
        assert!((lower - chart.limits[0]).abs() < 0.1 * half, "{row:?}");
        assert!((upper - chart.limits[1]).abs() < 0.1 * half, "{row:?}");
    }
    for term in ["alpha_per_s", "thermal_delay_s"] {
        let chart = c.charts.iter().find(|ch| ch.term == term).unwrap();
        assert!(chart.log_scale && chart.limits[0] > 0.0, "{chart:?}");
        // The ln scale: the limits a factor apart around the centre.
        assert!(
            rel(
                chart.limits[0] * chart.limits[1],
                chart.center * chart.center
            ) < 1e-9
        );
    }
    let html = rlg_sfc::fleet::campaign_html(
        &c,
        &rlg_sfc::provenance::Provenance::new(
            "2026-12-25T00:00:00Z".into(),
            &rlg_sfc::settings::Settings::default(),
            Vec::new(),
        ),
    );
    // 4 figures a gyro, a control chart a quantity.
    assert_eq!(html.matches("<svg role=\"img\" aria-label=\"").count(), 12);
    assert!(html.contains("aria-label=\"control chart of thermal delay 1/α (s)"));
    assert!(!html.contains(">scale_factor_pulse_per_arcsec<"));
}
