//! The catalogue of broken inputs (`tests/fixtures/broken/<case>/`) and the
//! fuzzers' regression inputs (`tests/fixtures/broken/fuzz-*/`).
//!
//! Each case folder holds the file as dropped (`input.csv` or `input.bin`)
//! and `expected.txt`, the outcome rlg-sfc must give: lines `key: value`,
//!
//! ```text
//! outcome: error            # or: ok, or: no-panic (fuzz findings: anything but a panic or hang)
//! kind: value               # Error.kind (ErrorKind, snake_case)
//! kn: none                  # K_n setting; default 2.1442501069
//! line: 8                   # Error.line (or "none")
//! column: count             # Error.column (or "none")
//! value: NaN                # Error.value
//! words: a finite number    # words of the message (Display); repeatable
//! note: ignored columns     # ok: words of one of the notes; repeatable
//! mean_period_s: 1.48       # ok: the run's mean period, to 1e-3 s
//! min_revolutions: 250      # ok: at least this many revolutions used
//! revolutions: 300          # ok: exactly this many revolutions used
//! latitude_deg: -33.86      # ok: the latitude in use (the file's), to 1e-4°
//! temperature_columns: temp_c  # ok: the temperature columns analysed (", "), or none
//! temperature_mean_c: 21.9  # ok: the mean of the analysed temperature (°C), to 1e-3
//! correct: error            # `correct_run` with a saved model: error or ok
//! ```
//!
//! Every run case is also corrected with a saved model
//! (`pipeline::correct_run`), which must not panic. A folder with
//! `model.json` instead is a model file: `SavedModel::from_json_bytes`
//! must give the outcome (file, line, words as above), and a model that
//! reads must correct a simulated run.
//!
//! Every case also goes through the report (`report_of` → `to_json`, and
//! the text report), which must give valid JSON; an analysed run also
//! through every figure (SVG) and the series CSV. Nothing may panic (debug
//! builds check integer overflow, also in plotters) or take more than 20 s. See tests/fixtures/broken/README.md for the catalogue.

use rlg_sfc::ingest::{read_run, ColumnMapping};
use rlg_sfc::model::SavedModel;
use rlg_sfc::pipeline::{analyze_file, analyze_run, correct_run, FileOutcome};
use rlg_sfc::plot::{figure_svg, Figure, Theme};
use rlg_sfc::report::report_of;
use rlg_sfc::report::{series_csv, text_report};
use rlg_sfc::settings::Settings;
use rlg_sfc::simulate::{simulate, SimulationSpec};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const KN: f64 = 2.1442501069;

fn broken_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/broken")
}

/// Every `{value, stderr, ci95}` of the report (the paper's, the
/// maximum-likelihood and the naive uncertainties alike): an interval that
/// holds its own estimate, ends in order, stderr not negative.
fn intervals_hold_their_values(v: &serde_json::Value, at: &str, problems: &mut Vec<String>) {
    match v {
        serde_json::Value::Object(map) => {
            if let (Some(value), Some(ci)) = (
                map.get("value").and_then(|x| x.as_f64()),
                map.get("ci95").and_then(|x| x.as_array()),
            ) {
                let ends: Vec<Option<f64>> = ci.iter().map(|x| x.as_f64()).collect();
                if let [Some(lo), Some(hi)] = ends[..] {
                    if !(lo <= value && value <= hi) {
                        problems.push(format!("{at}: ci95 [{lo}, {hi}] does not hold {value}"));
                    }
                }
                if map
                    .get("stderr")
                    .and_then(|x| x.as_f64())
                    .is_some_and(|s| s < 0.0)
                {
                    problems.push(format!("{at}: negative stderr"));
                }
            }
            for (k, x) in map {
                intervals_hold_their_values(x, &format!("{at}.{k}"), problems);
            }
        }
        serde_json::Value::Array(items) => {
            for (i, x) in items.iter().enumerate() {
                intervals_hold_their_values(x, &format!("{at}[{i}]"), problems);
            }
        }
        _ => {}
    }
}

/// `key: value` lines; repeated keys collect; `#` starts a comment.
fn expectations(text: &str) -> BTreeMap<String, Vec<String>> {
    let mut map: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for raw in text.lines() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (key, value) = line
            .split_once(':')
            .unwrap_or_else(|| panic!("expected.txt: not a `key: value` line: {raw:?}"));
        map.entry(key.trim().to_string())
            .or_default()
            .push(value.trim().to_string());
    }
    map
}

struct Case {
    name: String,
    input: PathBuf,
    expected: BTreeMap<String, Vec<String>>,
}

fn cases() -> Vec<Case> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(broken_dir())
        .expect("tests/fixtures/broken exists")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    dirs.into_iter()
        .map(|dir| {
            let name = dir.file_name().unwrap().to_string_lossy().to_string();
            let input = ["input.csv", "input.bin", "model.json"]
                .iter()
                .map(|f| dir.join(f))
                .find(|p| p.exists())
                .unwrap_or_else(|| panic!("{name}: no input.csv, input.bin or model.json"));
            let text = std::fs::read_to_string(dir.join("expected.txt"))
                .unwrap_or_else(|_| panic!("{name}: no expected.txt"));
            Case {
                name,
                input,
                expected: expectations(&text),
            }
        })
        .collect()
}

fn one<'a>(e: &'a BTreeMap<String, Vec<String>>, key: &str) -> Option<&'a str> {
    e.get(key).and_then(|v| v.last()).map(|s| s.as_str())
}

fn settings_of(e: &BTreeMap<String, Vec<String>>) -> Settings {
    let kn = match one(e, "kn") {
        None => Some(KN),
        Some("none") => None,
        Some(v) => Some(v.parse().expect("kn: a number or none")),
    };
    Settings {
        kn_pulse_per_arcsec: kn,
        theta_deg: 1.0,
        ..Settings::default()
    }
}

/// A model saved from a short simulated run, for `correct_run`.
fn saved_model() -> &'static SavedModel {
    static MODEL: std::sync::OnceLock<SavedModel> = std::sync::OnceLock::new();
    MODEL.get_or_init(|| {
        let mut spec = SimulationSpec::paper_like(5);
        spec.revolutions = 2000;
        let run = simulate(&spec).to_run("model-run.csv");
        SavedModel::from_analysis(&analyze_run(&run, &Settings::default()).expect("analysed"))
    })
}

/// The problems of an error against the case's `file`, `line` and `words`
/// (for model files; run cases check `column` and `value` too).
fn error_problems(
    err: &rlg_sfc::Error,
    file: &str,
    e: &BTreeMap<String, Vec<String>>,
) -> Vec<String> {
    let mut problems = Vec::new();
    let message = err.to_string();
    if err.file != file {
        problems.push(format!("file {:?}, expected {file:?}", err.file));
    }
    if !message.starts_with(file) {
        problems.push(format!(
            "message does not start with the file name: {message}"
        ));
    }
    match one(e, "line") {
        None => {}
        Some("none") if err.line.is_some() => {
            problems.push(format!("line {:?}, expected none", err.line))
        }
        Some("none") => {}
        Some(l) => {
            let l: u64 = l.parse().expect("line: a number");
            if err.line != Some(l) {
                problems.push(format!("line {:?}, expected {l}", err.line));
            }
            if !message.contains(&format!("line {l}")) {
                problems.push(format!("message does not say \"line {l}\": {message}"));
            }
        }
    }
    let lower = message.to_lowercase();
    for w in e.get("words").into_iter().flatten() {
        if !lower.contains(&w.to_lowercase()) {
            problems.push(format!("message lacks {w:?}: {message}"));
        }
    }
    if message.chars().count() > 1200 {
        problems.push(format!("message of {} characters", message.chars().count()));
    }
    if message.contains("0000000000000000000000") {
        problems.push(format!(
            "message prints an absurd number in full: {message}"
        ));
    }
    problems
}

/// Checks a model file case.
fn check_model(case: &Case, bytes: &[u8]) -> Vec<String> {
    let file = "model.json";
    let e = &case.expected;
    match (
        SavedModel::from_json_bytes(file, bytes),
        one(e, "outcome").unwrap_or("error"),
    ) {
        (Err(err), "error") => error_problems(&err, file, e),
        (Ok(model), "ok") => {
            let mut spec = SimulationSpec::paper_like(6);
            spec.revolutions = 2000;
            let run = simulate(&spec).to_run("new-run.csv");
            match correct_run(&model, &run, &Settings::default()) {
                Ok(c) if c.revolutions == 2000 => vec![],
                Ok(c) => vec![format!(
                    "{} revolutions corrected, expected 2000",
                    c.revolutions
                )],
                Err(err) => vec![format!("the model reads but does not correct a run: {err}")],
            }
        }
        (Ok(model), want) => vec![format!(
            "read as a model ({:?}), expected {want}",
            model.terms
        )],
        (Err(err), want) => vec![format!("error, expected {want}: {err}")],
    }
}

/// Checks one case; returns the problems found (empty when it passes).
fn check(case: &Case) -> Vec<String> {
    let mut problems = Vec::new();
    let bytes = std::fs::read(&case.input).unwrap();
    if case.input.ends_with("model.json") {
        return check_model(case, &bytes);
    }
    let file = case
        .input
        .file_name()
        .unwrap()
        .to_string_lossy()
        .to_string();
    let e = &case.expected;
    let settings = settings_of(e);
    let started = Instant::now();
    let outcome: FileOutcome = analyze_file(&file, &bytes, &ColumnMapping::default(), &settings);
    // `rlg-sfc correct` on the same file: screened as analyze screens.
    let corrected = read_run(&file, &bytes, &ColumnMapping::default())
        .and_then(|run| correct_run(saved_model(), &run, &settings));
    match (one(e, "correct"), &corrected) {
        (None, _) | (Some("error"), Err(_)) | (Some("ok"), Ok(_)) => {}
        (Some(want), Ok(c)) => problems.push(format!(
            "correct gave {} revolutions, expected {want}",
            c.revolutions
        )),
        (Some(want), Err(err)) => problems.push(format!("correct: {err}, expected {want}")),
    }
    let elapsed = started.elapsed();
    // Debug builds are ~20× slower than release; a hang is far beyond this.
    if elapsed > Duration::from_secs(20) {
        problems.push(format!("took {elapsed:?}"));
    }

    // The report of any outcome is valid JSON and renders as text.
    let report = report_of([&outcome]);
    match serde_json::from_str::<serde_json::Value>(&report.to_json()) {
        Ok(v) if v.is_object() => intervals_hold_their_values(&v, "", &mut problems),
        _ => problems.push("the JSON report does not parse".to_string()),
    }
    let text = text_report(&report);
    if let Ok(a) = &outcome {
        if !text.contains(&a.name) {
            problems.push("the text report does not name the run".to_string());
        }
    }
    // What the page shows of an analysed run: every figure (a panic in
    // plotting kills the page's wasm module, an error leaves a blank figure)
    // and the series CSV, one line per revolution under its header.
    if let Ok(a) = &outcome {
        for figure in Figure::ALL {
            match figure_svg(figure, a, 320, 200, &Theme::light(1.0)) {
                Ok(svg) if svg.contains("<svg") => {}
                Ok(_) => problems.push(format!("figure {} is not an SVG", figure.id())),
                Err(e) => problems.push(format!("figure {} failed: {e}", figure.id())),
            }
        }
        let lines = series_csv(a).lines().count();
        if lines != a.revolutions() + 1 {
            problems.push(format!(
                "series CSV has {lines} lines for {} revolutions",
                a.revolutions()
            ));
        }
    }

    let want = one(e, "outcome").unwrap_or("error");
    match (&outcome, want) {
        (_, "no-panic") => {}
        (Err(err), "error") => {
            let message = err.to_string();
            if err.file != file {
                problems.push(format!("file {:?}, expected {file:?}", err.file));
            }
            if !message.starts_with(&file) {
                problems.push(format!("message does not start with the file name: {message}"));
            }
            if let Some(kind) = one(e, "kind") {
                let got = serde_json::to_value(err.kind).unwrap_or_default();
                if got.as_str() != Some(kind) {
                    problems.push(format!("error kind {got} instead of {kind}: {err}"));
                }
            }
            match one(e, "line") {
                None => {}
                Some("none") if err.line.is_some() => {
                    problems.push(format!("line {:?}, expected none", err.line))
                }
                Some("none") => {}
                Some(l) => {
                    let l: u64 = l.parse().expect("line: a number");
                    if err.line != Some(l) {
                        problems.push(format!("line {:?}, expected {l}", err.line));
                    }
                    if !message.contains(&format!("line {l}")) {
                        problems.push(format!("message does not say \"line {l}\": {message}"));
                    }
                }
            }
            match one(e, "column") {
                None => {}
                Some("none") if err.column.is_some() => {
                    problems.push(format!("column {:?}, expected none", err.column))
                }
                Some("none") => {}
                Some(c) if err.column.as_deref() != Some(c) => {
                    problems.push(format!("column {:?}, expected {c:?}", err.column))
                }
                Some(_) => {}
            }
            if let Some(v) = one(e, "value") {
                if err.value.as_deref() != Some(v) {
                    problems.push(format!("value {:?}, expected {v:?}", err.value));
                }
            }
            let lower = message.to_lowercase();
            for w in e.get("words").into_iter().flatten() {
                if !lower.contains(&w.to_lowercase()) {
                    problems.push(format!("message lacks {w:?}: {message}"));
                }
            }
            if message.chars().count() > 1200 {
                problems.push(format!("message of {} characters", message.chars().count()));
            }
            if message.contains("0000000000000000000000") {
                problems.push(format!("message prints an absurd number in full: {message}"));
            }
        }
        (Ok(a), "ok") => {
            for w in e.get("note").into_iter().flatten() {
                if !a.notes.iter().any(|n| n.contains(w.as_str())) {
                    problems.push(format!("no note with {w:?}; notes: {:?}", a.notes));
                }
            }
            for n in &a.notes {
                if n.contains("0000000000000000000000") {
                    problems.push(format!("a note prints an absurd number in full: {n}"));
                }
            }
            if let Some(t) = one(e, "mean_period_s") {
                let t: f64 = t.parse().unwrap();
                let mean = a.duration_s() / a.revolutions() as f64;
                if (mean - t).abs() > 1e-3 {
                    problems.push(format!("mean period {mean} s, expected {t} s"));
                }
            }
            if let Some(m) = one(e, "revolutions") {
                let m: usize = m.parse().unwrap();
                if a.revolutions() != m {
                    problems.push(format!("{} revolutions used, expected {m}", a.revolutions()));
                }
            }
            if let Some(m) = one(e, "min_revolutions") {
                let m: usize = m.parse().unwrap();
                if a.revolutions() < m {
                    problems.push(format!("{} revolutions used, expected ≥ {m}", a.revolutions()));
                }
            }
            if let Some(l) = one(e, "latitude_deg") {
                let l: f64 = l.parse().unwrap();
                match a.earth.as_ref().map(|e| e.latitude_deg) {
                    Some(got) if (got - l).abs() <= 1e-4 => {}
                    got => problems.push(format!("latitude {got:?}°, expected {l}°")),
                }
            }
            if let Some(c) = one(e, "temperature_columns") {
                let got = a
                    .temperature
                    .as_ref()
                    .map_or("none".to_string(), |t| t.columns.join(", "));
                if got != c {
                    problems.push(format!("temperature columns {got:?}, expected {c:?}"));
                }
            }
            if let Some(m) = one(e, "temperature_mean_c") {
                let m: f64 = m.parse().unwrap();
                let mean = a.temperature.as_ref().and_then(|t| t.values_c.first()).map(|v| {
                    v.iter().sum::<f64>() / v.len() as f64
                });
                match mean {
                    Some(got) if (got - m).abs() <= 1e-3 => {}
                    got => problems.push(format!("mean temperature {got:?} °C, expected {m} °C")),
                }
            }
            if !(a.terms.alpha_per_s.is_finite() && a.terms.dsfc1_ppm_per_h.is_finite()) {
                problems.push(format!("non-finite terms {:?}", a.terms));
            }
        }
        (Ok(a), _) => problems.push(format!(
            "analysed ({} revolutions, mean period {} s, α = {} 1/s, notes {:?}), expected an error",
            a.revolutions(),
            a.duration_s() / a.revolutions() as f64,
            a.terms.alpha_per_s,
            a.notes
        )),
        (Err(err), _) => problems.push(format!("error, expected {want}: {err}")),
    }
    problems
}

#[test]
fn catalogue_of_broken_inputs() {
    let cases = cases();
    assert!(cases.len() >= 20, "only {} cases", cases.len());
    let mut failures = Vec::new();
    for case in &cases {
        // A panic is a failure of its case; the other cases still run.
        let problems = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| check(case)))
            .unwrap_or_else(|panic| {
                let what = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                vec![format!("PANICKED: {what}")]
            });
        if !problems.is_empty() {
            failures.push(format!("{}:\n    {}", case.name, problems.join("\n    ")));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases fail:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

#[test]
fn the_catalogue_covers_the_required_cases() {
    let names: Vec<String> = cases().into_iter().map(|c| c.name).collect();
    for required in [
        "empty",
        "header-only",
        "too-few-rows",
        "binary",
        "latin1-header",
        "nan-count",
        "inf-period",
        "huge-period",
        "huge-count",
        "negative-period",
        "zero-period",
        "ragged-long-row",
        "ragged-short-row",
        "non-monotonic-time",
        "period-ms-in-s-column",
        "period-ms-header",
        "decimal-counts",
        "mixed-delimiters",
        "constant-run",
        "quoted-field-late",
        "wide-rows",
        "counts-1e300",
        "kn-1e300",
        "model-terms-array",
        "model-terms-1e308",
        "model-zero-rotation-rate",
        "model-unknown-field",
        "model-mistyped-field",
        "model-bom",
    ] {
        assert!(names.iter().any(|n| n == required), "no case {required}");
    }
}

/// The same numbers whether the periods are written in s or in ms with a
/// `period_ms` header.
#[test]
fn periods_in_ms_with_an_ms_header_give_the_same_result_as_seconds() {
    let ms = std::fs::read(broken_dir().join("period-ms-header/input.csv")).unwrap();
    let text = String::from_utf8(ms.clone()).unwrap();
    let mut seconds = String::from("period_s,count\n");
    for line in text.lines().skip(1) {
        let (p, c) = line.split_once(',').unwrap();
        // 4 decimals in ms are 7 in s: the same decimal digits.
        let p_ms: f64 = p.parse().unwrap();
        seconds.push_str(&format!("{:.7},{c}\n", p_ms / 1e3));
    }
    let settings = Settings {
        kn_pulse_per_arcsec: Some(KN),
        theta_deg: 1.0,
        ..Settings::default()
    };
    let m = ColumnMapping::default();
    let a = analyze_file("ms.csv", &ms, &m, &settings).expect("ms run is analysed");
    let b = analyze_file("s.csv", seconds.as_bytes(), &m, &settings).expect("s run is analysed");
    assert_eq!(a.revolutions(), b.revolutions());
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-300);
    assert!(rel(a.duration_s(), b.duration_s()) < 1e-12);
    assert!(
        rel(a.terms.alpha_per_s, b.terms.alpha_per_s) < 1e-6,
        "{:?} vs {:?}",
        a.terms,
        b.terms
    );
    assert!(rel(a.terms.dsfc1_ppm_per_h, b.terms.dsfc1_ppm_per_h) < 1e-6);
}

/// A 1 GiB file is refused at once with a message about its size, before
/// any of it is parsed. The buffer is zeroed (calloc'd), so the operating
/// system hands out pages lazily and the test costs no real memory; a
/// reader that scanned the whole buffer would take seconds and 1 GiB.
#[test]
fn a_1_gib_file_is_refused_by_size() {
    let size = 1usize << 30;
    let bytes = vec![0u8; size];
    let started = Instant::now();
    let err = read_run("huge.csv", &bytes, &ColumnMapping::default())
        .expect_err("a 1 GiB file is refused");
    let elapsed = started.elapsed();
    assert!(elapsed < Duration::from_secs(2), "took {elapsed:?}");
    let message = err.to_string();
    assert_eq!(err.file, "huge.csv");
    assert!(err.line.is_none());
    for w in ["1024 MB", "512 MB", "split"] {
        assert!(message.contains(w), "lacks {w:?}: {message}");
    }
}

/// The size limit does not touch ordinary files.
#[test]
fn small_files_are_not_refused_by_size() {
    let run = read_run(
        "ok.csv",
        b"period_s,count\n1.48,2778975\n1.48,2778976\n",
        &ColumnMapping::default(),
    )
    .expect("a small file is read");
    assert_eq!(run.len(), 2);
}
