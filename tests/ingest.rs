//! The ingest catalogue: every input layout rlg-sfc accepts gives the same
//! numbers as the plain comma version of the same data, and every rejection
//! names the file, the line, the column and the value where they apply.

use rlg_sfc::ingest::{read_run, ColumnMapping, Run, RunForm};
use rlg_sfc::pipeline::analyze_file;
use rlg_sfc::report::RunReport;
use rlg_sfc::settings::{KnSource, Settings};
use rlg_sfc::simulate::{simulate, SimulationSpec};
use rlg_sfc::Error;
use serde_json::Value;

const KN: f64 = 2.1442501069;
const ARCSEC_PER_REV: f64 = 1_296_000.0;

/// The data every variant is made of: a short run with a fast exponential
/// (so the 4-term fit is well determined in 300 revolutions).
struct Data {
    /// Time stamps as written (7 decimals, 10 MHz timer).
    time: Vec<String>,
    /// Periods as written (7 decimals).
    period: Vec<String>,
    count: Vec<u64>,
    /// Eq. (4) rates, shortest round-trip text.
    rate: Vec<String>,
}

fn data() -> Data {
    let mut spec = SimulationSpec::paper_like(11);
    spec.revolutions = 300;
    spec.alpha_per_s = 1.0 / 80.0;
    spec.dsfc2_ppm = -2.0;
    spec.dsfc1_ppm_per_h = 3.0;
    let sim = simulate(&spec);
    let period: Vec<String> = sim.period_s.iter().map(|p| format!("{p:.7}")).collect();
    let rate = sim
        .count
        .iter()
        .zip(&period)
        .map(|(&n, p)| {
            let t: f64 = p.parse().unwrap();
            format!("{:?}", (n as f64 - KN * ARCSEC_PER_REV) / (KN * t))
        })
        .collect();
    Data {
        time: sim.time_s.iter().map(|t| format!("{t:.7}")).collect(),
        period,
        count: sim.count,
        rate,
    }
}

impl Data {
    fn n(&self) -> usize {
        self.count.len()
    }

    /// Rows built by `row(i)`, each ended by `eol`, after a header line.
    fn table(&self, header: Option<&str>, eol: &str, row: impl Fn(usize) -> String) -> String {
        let mut out = String::new();
        if let Some(h) = header {
            out.push_str(h);
            out.push_str(eol);
        }
        for i in 0..self.n() {
            out.push_str(&row(i));
            out.push_str(eol);
        }
        out
    }

    /// The plain comma version: `period_s,count`.
    fn plain(&self) -> String {
        self.table(Some("period_s,count"), "\n", |i| {
            format!("{},{}", self.period[i], self.count[i])
        })
    }

    /// The plain comma version of the time + rate form.
    fn plain_rate(&self) -> String {
        self.table(Some("time_s,rate_deg_h"), "\n", |i| {
            format!("{},{}", self.time[i], self.rate[i])
        })
    }
}

/// "1.4793780" (s) → "1479.3780" (ms), exactly, as text.
fn seconds_to_ms(s: &str) -> String {
    let (int, frac) = s.split_once('.').unwrap();
    let ms = format!("{int}{}", &frac[..3])
        .trim_start_matches('0')
        .to_string();
    format!("{}.{}", if ms.is_empty() { "0" } else { &ms }, &frac[3..])
}

fn kn_settings() -> Settings {
    Settings {
        kn_pulse_per_arcsec: Some(KN),
        theta_deg: 1.0,
        ..Settings::default()
    }
}

fn read(name: &str, text: impl AsRef<[u8]>) -> Run {
    read_run(name, text.as_ref(), &ColumnMapping::default())
        .unwrap_or_else(|e| panic!("{name} was rejected: {e}"))
}

fn report(
    name: &str,
    text: impl AsRef<[u8]>,
    mapping: &ColumnMapping,
    settings: &Settings,
) -> Value {
    let a = analyze_file(name, text.as_ref(), mapping, settings)
        .unwrap_or_else(|e| panic!("{name} was rejected: {e}"));
    serde_json::to_value(RunReport::from(&a)).unwrap()
}

mod common;
use common::rel;

/// The report's quantities of docs/DESIGN.md §1 (and the fits).
const CORE_KEYS: [&str; 20] = [
    "revolutions",
    "duration_s",
    "mean_period_s",
    "rotation_rate_deg_s",
    "rotation_rate_arcsec_s",
    "mean_rate_deg_h",
    "rate_noise_deg_h",
    "corrected_noise_deg_h",
    "dsfc0_ppm",
    "dsfc1_ppm_per_h",
    "dsfc2_ppm",
    "alpha_per_s",
    "thermal_delay_s",
    "thermal_delay_min",
    "dtheta_arcsec_per_h",
    "theta_deg",
    "kn_pulse_per_arcsec",
    "time_constant_search_s",
    "fit4",
    "fit3",
];

/// Two reports agree: every number of the core quantities to `tol`
/// (relative). With `tol` = 0 (bit-identical input) everything else must be
/// identical too; otherwise the statistics of the residuals (noise
/// estimates, uncertainties, term tests) are held to 1e-5 and their texts
/// are not compared: they amplify the fit's stopping error (see
/// fit_converges_to_the_minimum_in_any_time_unit). Names, notes and the K_n source
/// are not numbers of the run.
fn assert_same_report(what: &str, got: &Value, want: &Value, tol: f64) {
    fn walk(what: &str, path: &str, got: &Value, want: &Value, tol: f64, core: bool) {
        match (got, want) {
            (Value::Object(g), Value::Object(w)) => {
                for (k, wv) in w {
                    if [
                        "name",
                        "notes",
                        "kn_source",
                        "iterations",
                        "full_passes",
                        "coarse_passes",
                        "form",
                    ]
                    .contains(&k.as_str())
                    {
                        continue;
                    }
                    let gv = g.get(k).unwrap_or_else(|| panic!("{what}: no {path}.{k}"));
                    let core = if path.is_empty() {
                        CORE_KEYS.contains(&k.as_str())
                    } else {
                        core
                    };
                    walk(what, &format!("{path}.{k}"), gv, wv, tol, core);
                }
            }
            (Value::Array(g), Value::Array(w)) => {
                assert_eq!(g.len(), w.len(), "{what}: {path}");
                for (k, (gv, wv)) in g.iter().zip(w).enumerate() {
                    walk(what, &format!("{path}[{k}]"), gv, wv, tol, core);
                }
            }
            (Value::Number(g), Value::Number(w)) => {
                let (g, w) = (g.as_f64().unwrap(), w.as_f64().unwrap());
                let tol = if core || tol == 0.0 {
                    tol
                } else {
                    tol.max(1e-5)
                };
                assert!(
                    rel(g, w) <= tol,
                    "{what}: {path} = {g:e}, plain version {w:e} (rel {:.1e})",
                    rel(g, w)
                );
            }
            (Value::String(_), Value::String(_)) if !core && tol > 0.0 => {}
            _ => assert_eq!(got, want, "{what}: {path}"),
        }
    }
    walk(what, "", got, want, tol, true);
}

/// Same revolutions, periods (to `tol`), counts and rates; the form may
/// differ (count + time vs. count + period).
fn assert_same_run(what: &str, got: &Run, want: &Run, tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: revolutions");
    for (k, (g, w)) in got.period_s.iter().zip(&want.period_s).enumerate() {
        assert!(
            rel(*g, *w) <= tol,
            "{what}: period of revolution {} = {g}, plain {w}",
            k + 1
        );
    }
    assert_eq!(got.count, want.count, "{what}: counts");
    match (&got.rate_deg_h, &want.rate_deg_h) {
        (Some(g), Some(w)) => assert_eq!(g, w, "{what}: rates"),
        (g, w) => assert_eq!(g.is_some(), w.is_some(), "{what}: rates"),
    }
}

// ---------------------------------------------------------------------------
// Accepted variants
// ---------------------------------------------------------------------------

/// Variants of the count + period form that must give bit-identical numbers.
fn exact_variants(d: &Data) -> Vec<(&'static str, Vec<u8>)> {
    let plain = d.plain();
    let p = |i: usize| d.period[i].clone();
    let c = |i: usize| d.count[i];
    let mut v: Vec<(&'static str, Vec<u8>)> = vec![
        (
            "semicolon, decimal comma",
            d.table(Some("period_s;count"), "\n", |i| {
                format!("{};{}", p(i).replace('.', ","), c(i))
            })
            .into(),
        ),
        (
            "semicolon, decimal point",
            d.table(Some("period_s;count"), "\n", |i| {
                format!("{};{}", p(i), c(i))
            })
            .into(),
        ),
        (
            "tab",
            d.table(Some("period_s\tcount"), "\n", |i| {
                format!("{}\t{}", p(i), c(i))
            })
            .into(),
        ),
        (
            "runs of spaces",
            d.table(Some("  period_s      count"), "\n", |i| {
                format!("   {}    {:>9}", p(i), c(i))
            })
            .into(),
        ),
        (
            "no header",
            d.table(None, "\n", |i| format!("{},{}", p(i), c(i))).into(),
        ),
        (
            "UTF-8 BOM",
            [b"\xEF\xBB\xBF".as_slice(), plain.as_bytes()].concat(),
        ),
        ("CRLF", plain.replace('\n', "\r\n").into()),
        ("BOM + CRLF + semicolon", {
            let t = d.table(Some("period_s;count"), "\r\n", |i| {
                format!("{};{}", p(i).replace('.', ","), c(i))
            });
            [b"\xEF\xBB\xBF".as_slice(), t.as_bytes()].concat()
        }),
        ("comment lines", {
            let mut t = String::from("# run 17, turntable B\n# operator: x\nperiod_s,count\n");
            for i in 0..d.n() {
                if i == 100 {
                    t.push_str("# turntable re-synchronised here\n");
                }
                t.push_str(&format!("{},{}\n", p(i), c(i)));
            }
            t.into()
        }),
        ("blank lines", plain.replacen("\n", "\n\n", 3).into()),
        (
            "no end of line after a complete last row",
            plain.trim_end().into(),
        ),
        (
            "header \"Period (s),Pulses\"",
            plain
                .replacen("period_s,count", "Period (s),Pulses", 1)
                .into(),
        ),
        (
            "header \"T,N\"",
            plain.replacen("period_s,count", "T,N", 1).into(),
        ),
        (
            "header \"period,pulses\"",
            plain.replacen("period_s,count", "period,pulses", 1).into(),
        ),
        (
            "header \"Period [s];Counts\"",
            d.table(Some("Period [s];Counts"), "\n", |i| {
                format!("{};{}", p(i), c(i))
            })
            .into(),
        ),
        (
            "quoted header",
            plain
                .replacen("period_s,count", "\"period_s\",\"count\"", 1)
                .into(),
        ),
        (
            "columns swapped",
            d.table(Some("count,period_s"), "\n", |i| {
                format!("{},{}", c(i), p(i))
            })
            .into(),
        ),
        (
            "headerless index + period + count",
            d.table(None, "\n", |i| format!("{},{},{}", i + 1, p(i), c(i)))
                .into(),
        ),
        (
            "header with an index column",
            d.table(Some("rev,period_s,count"), "\n", |i| {
                format!("{},{},{}", i + 1, p(i), c(i))
            })
            .into(),
        ),
        ("Latin-1 header bytes", {
            let mut t = b"period_s;count;temp\xE9rature (\xB0C)\n".to_vec();
            for i in 0..d.n() {
                t.extend(format!("{};{};{}\n", p(i), c(i), 25 + i % 3).as_bytes());
            }
            t
        }),
    ];
    v.shrink_to_fit();
    v
}

#[test]
fn exact_variants_give_the_same_numbers_as_the_plain_comma_version() {
    let d = data();
    let plain = read("plain.csv", d.plain());
    assert_eq!(plain.form, RunForm::CountPeriod);
    assert_eq!(plain.len(), 300);
    let plain_report = report(
        "plain.csv",
        d.plain(),
        &ColumnMapping::default(),
        &kn_settings(),
    );
    assert_eq!(
        plain_report["fit4"]["status"], "converged",
        "{}",
        plain_report["fit4"]
    );
    for (what, bytes) in exact_variants(&d) {
        let run = read(what, &bytes);
        assert_eq!(run.form, RunForm::CountPeriod, "{what}");
        assert_same_run(what, &run, &plain, 0.0);
        let mut r = report(what, &bytes, &ColumnMapping::default(), &kn_settings());
        if what.starts_with("Latin-1") {
            // Its third column is read as the temperature: that aside, the
            // same numbers.
            assert!(r["temperature"].is_object(), "{what}: {}", r["temperature"]);
            r["temperature"] = serde_json::Value::Null;
            r["thermal_model"] = serde_json::Value::Null;
            if let Some(notes) = r["notes"].as_array_mut() {
                notes.retain(|n| {
                    !n.as_str().is_some_and(|s| {
                        s.starts_with("temperature") || s.starts_with("thermal model")
                    })
                });
            }
        }
        assert_same_report(what, &r, &plain_report, 0.0);
    }
}

#[test]
fn latin1_header_is_decoded_and_read_as_the_temperature() {
    let d = data();
    let (_, bytes) = exact_variants(&d)
        .into_iter()
        .find(|(w, _)| w.starts_with("Latin-1"))
        .unwrap();
    let run = read("latin1.csv", &bytes);
    let t = run.temperature.expect("a temperature column");
    assert_eq!(t.columns, vec!["température (°C)".to_string()]);
    assert_eq!(t.values_c[0][..4], [25.0, 26.0, 27.0, 25.0]);
}

#[test]
fn truncated_last_line_is_dropped_with_a_note() {
    let d = data();
    let last = d.n() - 1;
    let shorter = d.table(Some("period_s,count"), "\n", |i| {
        format!("{},{}", d.period[i], d.count[i])
    });
    // The plain version without the last revolution.
    let without_last: String = shorter
        .lines()
        .take(d.n())
        .map(|l| format!("{l}\n"))
        .collect();
    let want = read("plain.csv", &without_last);
    let want_report = report(
        "plain.csv",
        &without_last,
        &ColumnMapping::default(),
        &kn_settings(),
    );
    let cut_count = format!("{},{}", d.period[last], &d.count[last].to_string()[..3]);
    let cut_period = d.period[last][..4].to_string();
    let cut_after_delimiter = format!("{},", d.period[last]);
    for (what, tail) in [
        ("count cut short", cut_count),
        ("only part of the period", cut_period),
        ("cut after the delimiter", cut_after_delimiter),
    ] {
        let text = format!("{without_last}{tail}");
        let run = read(what, &text);
        assert_same_run(what, &run, &want, 0.0);
        assert!(
            run.notes.iter().any(|n| n.contains("truncated")),
            "{what}: no note in {:?}",
            run.notes
        );
        let r = report(what, &text, &ColumnMapping::default(), &kn_settings());
        assert_same_report(what, &r, &want_report, 0.0);
    }
}

#[test]
fn period_in_milliseconds_is_scaled() {
    let d = data();
    let plain = read("plain.csv", d.plain());
    let plain_report = report(
        "plain.csv",
        d.plain(),
        &ColumnMapping::default(),
        &kn_settings(),
    );
    for header in ["period_ms,count", "Period (ms),count", "T [ms],N"] {
        let text = d.table(Some(header), "\n", |i| {
            format!("{},{}", seconds_to_ms(&d.period[i]), d.count[i])
        });
        let run = read(header, &text);
        // 1479.3780 ms × 1e-3 is not always the double nearest 1.4793780.
        assert_same_run(header, &run, &plain, 1e-15);
        let r = report(header, &text, &ColumnMapping::default(), &kn_settings());
        assert_same_report(header, &r, &plain_report, 1e-9);
    }
}

#[test]
fn time_stamps_give_the_same_numbers_as_periods() {
    let d = data();
    let plain = read("plain.csv", d.plain());
    let plain_report = report(
        "plain.csv",
        d.plain(),
        &ColumnMapping::default(),
        &kn_settings(),
    );
    let t = |i: usize| d.time[i].clone();
    let c = |i: usize| d.count[i];
    let variants: Vec<(&str, String)> = vec![
        (
            "\"time_s,count\"",
            d.table(Some("time_s,count"), "\n", |i| format!("{},{}", t(i), c(i))),
        ),
        (
            "\"Time (s);Pulses\"",
            d.table(Some("Time (s);Pulses"), "\n", |i| {
                format!("{};{}", t(i).replace('.', ","), c(i))
            }),
        ),
        (
            "\"t,N\"",
            d.table(Some("t,N"), "\n", |i| format!("{},{}", t(i), c(i))),
        ),
        (
            "headerless time + count",
            d.table(None, "\n", |i| format!("{},{}", t(i), c(i))),
        ),
        (
            "headerless count + time",
            d.table(None, "\n", |i| format!("{}\t{}", c(i), t(i))),
        ),
        (
            "time + period + count (period used)",
            d.table(Some("time_s,period_s,count"), "\n", |i| {
                format!("{},{},{}", t(i), d.period[i], c(i))
            }),
        ),
    ];
    for (what, text) in &variants {
        let run = read(what, text);
        let form = if what.contains("period") {
            RunForm::CountPeriod
        } else {
            RunForm::CountTime
        };
        assert_eq!(run.form, form, "{what}");
        // Differences of time stamps up to 450 s carry rounding of ~1e-13 s.
        assert_same_run(what, &run, &plain, 1e-12);
        let r = report(what, text, &ColumnMapping::default(), &kn_settings());
        // Converged fits of the two inputs agree to ~1e-14 (checked with
        // make_reference.py's fit); rlg-sfc's LM stops ~1e-8 from the
        // minimum (see fit_converges_to_the_minimum_in_any_time_unit), hence 1e-7.
        assert_same_report(what, &r, &plain_report, 1e-7);
    }
    // Time stamps in milliseconds.
    let text = d.table(Some("time_ms,count"), "\n", |i| {
        format!("{},{}", seconds_to_ms(&t(i)), c(i))
    });
    let run = read("time_ms", &text);
    assert_eq!(run.form, RunForm::CountTime);
    assert_same_run("time_ms", &run, &plain, 1e-12);
    let r = report("time_ms", &text, &ColumnMapping::default(), &kn_settings());
    assert_same_report("time_ms", &r, &plain_report, 1e-7);
    // With a row that only marks the origin (a logger clock started earlier),
    // that row is not a revolution of its own.
    let offset = 1000.0;
    let mut text = format!("time_s,count\n{offset:.7},2779100\n");
    for i in 0..d.n() {
        let stamp: f64 = d.time[i].parse().unwrap();
        text.push_str(&format!("{:.7},{}\n", stamp + offset, d.count[i]));
    }
    let run = read("origin row", &text);
    assert_eq!(run.form, RunForm::CountTime);
    assert_eq!(run.line.line(0), 3, "first revolution is on line 3");
    assert_same_run("origin row", &run, &plain, 1e-11);
    assert!(
        run.notes.iter().any(|n| n.contains("origin")),
        "{:?}",
        run.notes
    );
    let r = report(
        "origin row",
        &text,
        &ColumnMapping::default(),
        &kn_settings(),
    );
    assert_same_report("origin row", &r, &plain_report, 1e-7);
}

/// Regression (fixed in src/fit.rs, levenberg_marquardt): the iteration stopped when the
/// relative RSS reduction is ≤ 1e-16 or when no trial lowers the RSS, but
/// near a minimum the RSS is flat to second order, so that happens ~1e-8
/// (relative) away from the stationary point. Two inputs that differ by
/// 1e-14 (time stamps in ms vs s) then give ΔSFC0 differing by 1.1e-8, where
/// converged fits (make_reference.py) agree to 1.6e-14.
#[test]
fn fit_converges_to_the_minimum_in_any_time_unit() {
    let d = data();
    let plain_report = report(
        "plain.csv",
        d.plain(),
        &ColumnMapping::default(),
        &kn_settings(),
    );
    let text = d.table(Some("time_ms,count"), "\n", |i| {
        format!("{},{}", seconds_to_ms(&d.time[i]), d.count[i])
    });
    let r = report("time_ms", &text, &ColumnMapping::default(), &kn_settings());
    assert_same_report("time_ms", &r, &plain_report, 1e-11);
}

#[test]
fn time_rate_variants_give_the_same_numbers() {
    let d = data();
    let plain = read("plain_rate.csv", d.plain_rate());
    assert_eq!(plain.form, RunForm::TimeRate);
    let none = Settings::default();
    let plain_report = report(
        "plain_rate.csv",
        d.plain_rate(),
        &ColumnMapping::default(),
        &none,
    );
    assert_eq!(plain_report["kn_pulse_per_arcsec"], Value::Null);
    let t = |i: usize| d.time[i].clone();
    let r = |i: usize| d.rate[i].clone();
    let variants: Vec<(&str, String)> = vec![
        (
            "headerless, spaces",
            d.table(None, "\n", |i| format!("{:>14}  {:>22}", t(i), r(i))),
        ),
        (
            "headerless, tab",
            d.table(None, "\n", |i| format!("{}\t{}", t(i), r(i))),
        ),
        (
            "headerless, comma",
            d.table(None, "\n", |i| format!("{},{}", t(i), r(i))),
        ),
        (
            "\"Time (s);Rate (deg/h)\"",
            d.table(Some("Time (s);Rate (deg/h)"), "\r\n", |i| {
                format!("{};{}", t(i), r(i))
            }),
        ),
        (
            "\"t omega\"",
            d.table(Some("t omega"), "\n", |i| format!("{} {}", t(i), r(i))),
        ),
    ];
    for (what, text) in &variants {
        let run = read(what, text);
        assert_same_run(what, &run, &plain, 0.0);
        let rep = report(what, text, &ColumnMapping::default(), &none);
        assert_same_report(what, &rep, &plain_report, 0.0);
    }
    // A K_n given for a rate run is not needed and changes nothing.
    let with_kn = report(
        "plain_rate.csv",
        d.plain_rate(),
        &ColumnMapping::default(),
        &kn_settings(),
    );
    assert_eq!(with_kn["kn_source"], "not_needed");
    assert_same_report("rate run with --kn", &with_kn, &plain_report, 0.0);
    // And the rate form agrees with the count form it was computed from.
    let count_report = report(
        "plain.csv",
        d.plain(),
        &ColumnMapping::default(),
        &kn_settings(),
    );
    for key in [
        "dsfc1_ppm_per_h",
        "dsfc2_ppm",
        "alpha_per_s",
        "mean_rate_deg_h",
    ] {
        let (a, b) = (
            plain_report[key].as_f64().unwrap(),
            count_report[key].as_f64().unwrap(),
        );
        assert!(rel(a, b) < 1e-8, "{key}: rate form {a:e}, count form {b:e}");
    }
}

#[test]
fn a_rate_in_deg_per_s_is_read_in_its_unit_or_noted() {
    let d = data();
    let none = Settings::default();
    let want = report(
        "plain_rate.csv",
        d.plain_rate(),
        &ColumnMapping::default(),
        &none,
    );
    // The same rates in deg/s (the shortest text of ω/3600).
    let per_s = |i: usize| format!("{}", d.rate[i].parse::<f64>().unwrap() / 3600.0);
    for header in ["time_s,rate (deg/s)", "time_s,rate_deg_s", "t,omega [°/s]"] {
        let text = d.table(Some(header), "\n", |i| {
            format!("{},{}", d.time[i], per_s(i))
        });
        let got = report(header, &text, &ColumnMapping::default(), &none);
        for key in [
            "dsfc1_ppm_per_h",
            "dsfc2_ppm",
            "alpha_per_s",
            "mean_rate_deg_h",
        ] {
            let (a, b) = (got[key].as_f64().unwrap(), want[key].as_f64().unwrap());
            assert!(rel(a, b) < 1e-9, "{header}: {key} {a:e} against {b:e}");
        }
    }
    // A unit rlg-sfc cannot convert is no rate column (never taken for deg/h).
    let text = d.table(Some("time_s,rate (mV)"), "\n", |i| {
        format!("{},{}", d.time[i], d.rate[i])
    });
    let e = read_run("mv.csv", text.as_bytes(), &ColumnMapping::default()).unwrap_err();
    assert!(
        e.to_string().contains("cannot tell what the columns hold"),
        "{e}"
    );
    // Unlabelled deg/s: analysed as deg/h, with a note saying what it looks like.
    let text = d.table(Some("time_s,rate"), "\n", |i| {
        format!("{},{}", d.time[i], per_s(i))
    });
    let got = report("unlabelled.csv", &text, &ColumnMapping::default(), &none);
    let noted = got["notes"]
        .as_array()
        .unwrap()
        .iter()
        .any(|n| n.as_str().unwrap().contains("if the column is in deg/s"));
    assert!(noted, "{}", got["notes"]);
    let noted_in_deg_h = want["notes"]
        .as_array()
        .unwrap()
        .iter()
        .any(|n| n.as_str().unwrap().contains("if the column is in deg/s"));
    assert!(!noted_in_deg_h, "{}", want["notes"]);
}

#[test]
fn explicit_column_mapping_overrides_headers_and_inference() {
    let d = data();
    let plain = read("plain.csv", d.plain());
    let plain_report = report(
        "plain.csv",
        d.plain(),
        &ColumnMapping::default(),
        &kn_settings(),
    );
    // Unrecognised header names.
    let text = d.table(Some("x;y;z"), "\n", |i| {
        format!("{};{};{}", 20 + i % 5, d.count[i], d.period[i])
    });
    let mapping = ColumnMapping {
        count: Some(2),
        period: Some(3),
        ..Default::default()
    };
    let run = read_run("xyz.csv", text.as_bytes(), &mapping).unwrap();
    assert_same_run("mapped x;y;z", &run, &plain, 0.0);
    assert_same_report(
        "mapped x;y;z",
        &report("xyz.csv", &text, &mapping, &kn_settings()),
        &plain_report,
        0.0,
    );

    // Headerless with two period-like columns (a temperature beside the
    // period): ambiguous, then resolved by the mapping.
    let text = d.table(None, "\n", |i| {
        format!(
            "{},{},{:.2}",
            d.period[i],
            d.count[i],
            25.0 + 0.01 * (i % 7) as f64
        )
    });
    let err = read_run("ambiguous.csv", text.as_bytes(), &ColumnMapping::default()).unwrap_err();
    assert_eq!(err.file, "ambiguous.csv");
    assert!(err.to_string().contains("period"), "{err}");
    let mapping = ColumnMapping {
        period: Some(1),
        count: Some(2),
        ..Default::default()
    };
    let run = read_run("ambiguous.csv", text.as_bytes(), &mapping).unwrap();
    assert_same_run("mapped ambiguous", &run, &plain, 0.0);

    // A header that is recognised but wrong for this file: the mapping wins.
    let text = d.table(Some("period_s,count"), "\n", |i| {
        format!("{},{}", d.count[i], d.period[i])
    });
    let mapping = ColumnMapping {
        count: Some(1),
        period: Some(2),
        ..Default::default()
    };
    let run = read_run("mislabelled.csv", text.as_bytes(), &mapping).unwrap();
    assert_same_run("mislabelled", &run, &plain, 0.0);

    // A column number outside the file is an error naming the range.
    let bad = ColumnMapping {
        count: Some(7),
        ..Default::default()
    };
    let err = read_run("plain.csv", d.plain().as_bytes(), &bad).unwrap_err();
    assert!(err.to_string().contains("columns 1 to 2"), "{err}");
}

/// BUG (src/ingest.rs, assign_columns): inference of headerless columns
/// runs only when the mapping is empty, so mapping one column (to resolve an
/// ambiguity) loses the roles of all the others and the file is rejected
/// with "cannot tell what the columns hold (#1: period, #2: unknown, …)".
/// With a header, a partial mapping keeps the other header roles.
#[test]
fn partial_mapping_keeps_inferred_roles() {
    let d = data();
    let plain = read("plain.csv", d.plain());
    let text = d.table(None, "\n", |i| {
        format!(
            "{},{},{:.2}",
            d.period[i],
            d.count[i],
            25.0 + 0.01 * (i % 7) as f64
        )
    });
    let mapping = ColumnMapping {
        period: Some(1),
        ..Default::default()
    };
    let run =
        read_run("ambiguous.csv", text.as_bytes(), &mapping).unwrap_or_else(|e| panic!("{e}"));
    assert_same_run("partially mapped", &run, &plain, 0.0);
}

#[test]
fn kn_from_the_file_and_from_settings() {
    let d = data();
    let plain_report = report(
        "plain.csv",
        d.plain(),
        &ColumnMapping::default(),
        &kn_settings(),
    );
    // K_n from a comment line, in its spellings.
    for comment in [
        format!("# kn = {KN}"),
        format!("# K_n: {KN}"),
        format!("#Kn={KN} pulse/arcsec"),
        format!("# kn [pulse/arcsec] = {KN}"),
    ] {
        let text = format!("{comment}\n{}", d.plain());
        let a = analyze_file(
            "kn.csv",
            text.as_bytes(),
            &ColumnMapping::default(),
            &Settings::default(),
        )
        .unwrap_or_else(|e| panic!("{comment}: {e}"));
        assert_eq!(a.kn_source, KnSource::File, "{comment}");
        assert_eq!(a.kn_pulse_per_arcsec, Some(KN), "{comment}");
        let r = serde_json::to_value(RunReport::from(&a)).unwrap();
        assert_same_report(&comment, &r, &plain_report, 0.0);
    }
    // Settings win over the file.
    let text = format!("# kn = 2.0\n{}", d.plain());
    let a = analyze_file(
        "kn.csv",
        text.as_bytes(),
        &ColumnMapping::default(),
        &kn_settings(),
    )
    .unwrap();
    assert_eq!(a.kn_source, KnSource::User);
    assert_eq!(a.kn_pulse_per_arcsec, Some(KN));
    let r = serde_json::to_value(RunReport::from(&a)).unwrap();
    assert_same_report("settings over file", &r, &plain_report, 0.0);
    // A malformed K_n comment names its line.
    let text = format!("# lab 3\n# kn = two\n{}", d.plain());
    let err = read_run("kn.csv", text.as_bytes(), &ColumnMapping::default()).unwrap_err();
    assert_eq!(
        (err.line, err.value.as_deref()),
        (Some(2), Some("two")),
        "{err}"
    );
}

#[test]
fn k_n_does_not_move_the_time_varying_terms() {
    // docs/DESIGN.md §1: an error in K_n shifts every ω by the same amount,
    // which Ω_m absorbs.
    let d = data();
    let a = report(
        "plain.csv",
        d.plain(),
        &ColumnMapping::default(),
        &kn_settings(),
    );
    let settings = Settings {
        kn_pulse_per_arcsec: Some(KN * (1.0 + 2e-6)),
        theta_deg: 1.0,
        ..Settings::default()
    };
    let b = report("plain.csv", d.plain(), &ColumnMapping::default(), &settings);
    for key in ["dsfc1_ppm_per_h", "dsfc2_ppm", "alpha_per_s"] {
        let (x, y) = (a[key].as_f64().unwrap(), b[key].as_f64().unwrap());
        assert!(rel(x, y) < 1e-4, "{key}: {x:e} vs {y:e}");
    }
}

// ---------------------------------------------------------------------------
// Rejections
// ---------------------------------------------------------------------------

fn reject(name: &str, text: impl AsRef<[u8]>) -> Error {
    match read_run(name, text.as_ref(), &ColumnMapping::default()) {
        Err(e) => e,
        Ok(run) => panic!(
            "{name} was accepted: {} revolutions, notes {:?}",
            run.len(),
            run.notes
        ),
    }
}

fn reject_analysis(name: &str, text: impl AsRef<[u8]>, settings: &Settings) -> Error {
    match analyze_file(name, text.as_ref(), &ColumnMapping::default(), settings) {
        Err(e) => e,
        Ok(a) => panic!("{name} was analysed: {} revolutions", a.revolutions()),
    }
}

fn assert_says(e: &Error, words: &[&str]) {
    let text = e.to_string();
    assert!(
        text.starts_with(&e.file),
        "Display does not start with the file name: {text}"
    );
    for w in words {
        assert!(text.contains(w), "{text:?} does not say {w:?}");
    }
}

/// The plain text with data row `row` (1-based) replaced; the file line of
/// data row k is k + 1.
fn with_row(d: &Data, row: usize, replacement: &str) -> String {
    d.table(Some("period_s,count"), "\n", |i| {
        if i + 1 == row {
            replacement.to_string()
        } else {
            format!("{},{}", d.period[i], d.count[i])
        }
    })
}

#[test]
fn empty_file() {
    for text in ["", "\n\n", "  \r\n\t\n", "\u{FEFF}"] {
        let e = reject("empty.csv", text);
        assert_eq!(e.file, "empty.csv");
        assert_eq!(e.line, None);
        assert_says(&e, &["empty.csv", "empty"]);
    }
}

#[test]
fn header_only() {
    for text in [
        "period_s,count\n",
        "# kn = 2.1442501069\nperiod_s,count",
        "Time (s);Pulses\r\n",
    ] {
        let e = reject("header.csv", text);
        assert_eq!(e.file, "header.csv");
        assert_says(&e, &["header", "no data rows"]);
    }
    let e = reject("comments.csv", "# kn = 2.1442501069\n# nothing else\n");
    assert_says(&e, &["no data rows"]);
}

#[test]
fn too_few_rows() {
    let d = data();
    let text: String = d
        .plain()
        .lines()
        .take(6)
        .map(|l| format!("{l}\n"))
        .collect();
    let e = reject_analysis("five.csv", &text, &kn_settings());
    assert_eq!(e.file, "five.csv");
    assert_says(&e, &["5 revolutions", "too few", "at least"]);
    // A single time stamp gives no period at all.
    let e = reject("one.csv", "time_s,count\n1.4793780,2779232\n");
    assert_says(&e, &["one.csv", "period"]);
}

#[test]
fn binary_data() {
    let mut bytes = b"PK\x03\x04\x14\x00\x06\x00".to_vec();
    bytes.extend((0..2000u32).map(|i| (i * 37 % 256) as u8));
    let e = reject("run.xlsx", &bytes);
    assert_eq!(e.file, "run.xlsx");
    assert_says(&e, &["run.xlsx", "binary"]);
    // A UTF-16 export (NUL bytes between the characters).
    let utf16: Vec<u8> = "period_s,count\n1.4793780,2779232\n"
        .encode_utf16()
        .flat_map(|u| u.to_le_bytes())
        .collect();
    let e = reject("utf16.csv", [b"\xFF\xFE".as_slice(), &utf16].concat());
    assert_says(&e, &["binary"]);
}

#[test]
fn nan_and_inf() {
    let d = data();
    for (row, replacement, column, value) in [
        (50, "nan,2779232".to_string(), "period_s", "nan"),
        (51, "NaN,2779232".to_string(), "period_s", "NaN"),
        (120, format!("{},inf", d.period[119]), "count", "inf"),
        (
            7,
            format!("{},-infinity", d.period[6]),
            "count",
            "-infinity",
        ),
        (8, format!("{},", d.period[7]), "count", ""),
        (9, format!("{},n/a", d.period[8]), "count", "n/a"),
    ] {
        let e = reject("nan.csv", with_row(&d, row, &replacement));
        assert_eq!(e.file, "nan.csv");
        assert_eq!(e.line, Some(row as u64 + 1), "{e}");
        assert_eq!(e.column.as_deref(), Some(column), "{e}");
        assert_eq!(e.value.as_deref(), Some(value), "{e}");
        assert_says(&e, &[&format!("line {}", row + 1), column, "finite number"]);
    }
}

/// A file with 4 lines before the data (`prelude`), a comment line before
/// data row 11, and "nan" in data row 21: the "nan" is on line 4 + 20 + 1 + 1.
fn numbered(d: &Data, prelude: &str, eol: &str, bad: bool) -> String {
    let mut text = prelude.replace('\n', eol);
    for i in 0..d.n() {
        if i == 10 {
            text.push_str(&format!("# a comment in the data{eol}"));
        }
        if i == 20 && bad {
            text.push_str(&format!("nan,2779232{eol}"));
        } else {
            text.push_str(&format!("{},{}{eol}", d.period[i], d.count[i]));
        }
    }
    text
}

fn check_line_numbers(what: &str, text_bad: &str, text_good: &str, n: usize, after_comment: bool) {
    let e = reject(what, text_bad);
    assert_eq!(e.line, Some(4 + 20 + 1 + 1), "{what}: {e}");
    let run = read(what, text_good);
    assert_eq!(run.line.line(0), 5, "{what}: first revolution");
    assert_eq!(run.line.line(9), 14, "{what}: revolution 10");
    assert_eq!(run.line.line(11), 17, "{what}: revolution 12");
    assert_eq!(
        run.line.line(n - 1),
        4 + n as u64 + 1,
        "{what}: last revolution"
    );
    if after_comment {
        assert_eq!(
            run.line.line(10),
            16,
            "{what}: revolution 11, right after a comment line"
        );
    }
}

#[test]
fn line_numbers_count_comment_lines() {
    let d = data();
    let prelude = "# kn = 2.1442501069\n# second comment\n# third comment\nperiod_s,count\n";
    let (bad, good) = (
        numbered(&d, prelude, "\n", true),
        numbered(&d, prelude, "\n", false),
    );
    check_line_numbers("LF with comments", &bad, &good, d.n(), false);
}

/// Regression (fixed in src/ingest.rs, parse_table): line numbers came from
/// `csv::ByteRecord::position().line()`, which csv 1.4 gets wrong for CRLF
/// input (every record reports the line before it; BurntSushi/rust-csv#395)
/// and for the first record after a blank line (rust-csv#208) or after a
/// comment line (it reports the line where the comment began). Windows
/// loggers write CRLF, so every error line in their files is one too small.
#[test]
fn line_numbers_are_right_with_crlf_and_blank_lines() {
    let d = data();
    let prelude = "# kn = 2.1442501069\n# second comment\n# third comment\nperiod_s,count\n";
    let (bad, good) = (
        numbered(&d, prelude, "\r\n", true),
        numbered(&d, prelude, "\r\n", false),
    );
    check_line_numbers("CRLF", &bad, &good, d.n(), true);
    let prelude = "# kn = 2.1442501069\n\n# after a blank line\nperiod_s,count\n";
    let (bad, good) = (
        numbered(&d, prelude, "\n", true),
        numbered(&d, prelude, "\n", false),
    );
    check_line_numbers("LF with a blank line", &bad, &good, d.n(), true);
    let prelude = "# kn = 2.1442501069\n# second comment\n# third comment\nperiod_s,count\n";
    let (bad, good) = (
        numbered(&d, prelude, "\n", true),
        numbered(&d, prelude, "\n", false),
    );
    check_line_numbers("LF, record after a comment line", &bad, &good, d.n(), true);
    // The first record after a blank line.
    let text = with_row(&d, 30, "nan,2779232").replacen(
        &format!("\n{},", d.period[28]),
        &format!("\n\n{},", d.period[28]),
        1,
    );
    let e = reject("blank.csv", &text);
    assert_eq!(e.line, Some(32), "{e}");
}

#[test]
fn negative_or_zero_period() {
    let d = data();
    for (row, replacement, value) in [
        (
            30,
            format!("-{},{}", d.period[29], d.count[29]),
            -d.period[29].parse::<f64>().unwrap(),
        ),
        (31, format!("0,{}", d.count[30]), 0.0),
        (32, format!("0.0000000,{}", d.count[31]), 0.0),
    ] {
        let e = reject("period.csv", with_row(&d, row, &replacement));
        assert_eq!(e.file, "period.csv");
        assert_eq!(e.line, Some(row as u64 + 1), "{e}");
        assert_eq!(e.column.as_deref(), Some("period_s"), "{e}");
        let found: f64 = e.value.as_deref().unwrap().parse().unwrap();
        assert_eq!(found, value, "{e}");
        assert_says(&e, &["positive", "period"]);
    }
}

#[test]
fn ragged_row_in_the_middle() {
    let d = data();
    for replacement in [
        format!("{},{},17", d.period[99], d.count[99]),
        d.period[99].clone(),
    ] {
        let e = reject("ragged.csv", with_row(&d, 100, &replacement));
        assert_eq!(e.file, "ragged.csv");
        assert_eq!(e.line, Some(101), "{e}");
        assert_says(&e, &["line 101", "fields", "expected 2"]);
    }
    // Also when it is the last row but the line is complete (ends with a newline).
    let e = reject("ragged_last.csv", with_row(&d, d.n(), "1.4793780"));
    assert_eq!(e.line, Some(d.n() as u64 + 1), "{e}");
}

#[test]
fn non_monotonic_time_stamps() {
    let d = data();
    let text = d.table(Some("time_s,count"), "\n", |i| {
        let t = if i == 60 {
            d.time[58].clone()
        } else {
            d.time[i].clone()
        };
        format!("{},{}", t, d.count[i])
    });
    let e = reject("time.csv", &text);
    assert_eq!(e.file, "time.csv");
    assert_eq!(e.line, Some(62), "{e}");
    assert_eq!(e.column.as_deref(), Some("time_s"), "{e}");
    let found: f64 = e.value.as_deref().unwrap().parse().unwrap();
    assert_eq!(found, d.time[58].parse::<f64>().unwrap(), "{e}");
    assert_says(&e, &["line 62", "time_s", "increase"]);
    // A repeated stamp is not an increase either.
    let text = d.table(Some("time_s,count"), "\n", |i| {
        let t = if i == 61 {
            d.time[60].clone()
        } else {
            d.time[i].clone()
        };
        format!("{},{}", t, d.count[i])
    });
    let e = reject("time.csv", &text);
    assert_eq!(e.line, Some(63), "{e}");
}

#[test]
fn counts_with_decimals() {
    let d = data();
    let e = reject(
        "count.csv",
        with_row(&d, 77, &format!("{},{}.5", d.period[76], d.count[76])),
    );
    assert_eq!(e.file, "count.csv");
    assert_eq!(e.line, Some(78), "{e}");
    assert_eq!(e.column.as_deref(), Some("count"), "{e}");
    assert_eq!(e.value, Some(format!("{}.5", d.count[76])), "{e}");
    assert_says(&e, &["line 78", "count", "whole number"]);
    // A negative count.
    let e = reject(
        "count.csv",
        with_row(&d, 78, &format!("{},-5", d.period[77])),
    );
    assert_eq!((e.line, e.value.as_deref()), (Some(79), Some("-5")), "{e}");
}

#[test]
fn missing_kn_for_a_count_run_says_how_to_give_it() {
    let d = data();
    for text in [
        d.plain(),
        d.table(Some("time_s,count"), "\n", |i| {
            format!("{},{}", d.time[i], d.count[i])
        }),
    ] {
        let e = reject_analysis("nokn.csv", &text, &Settings::default());
        assert_eq!(e.file, "nokn.csv");
        assert_says(&e, &["nokn.csv", "K_n", "set K_n (pulse/arcsec)", "# kn ="]);
        // The same words on the page and the command line: the command line
        // adds its flag (tests/cli.rs), the page has its K_n field.
        assert!(!e.to_string().contains("--kn"), "{e}");
    }
}

#[test]
fn unrecognisable_columns_name_the_columns() {
    let e = reject("temps.csv", "a,b\n1,-2\n-3,4\n5,-6\n");
    assert_says(
        &e,
        &["temps.csv", "cannot tell", "a: unknown", "b: unknown"],
    );
}

#[test]
fn errors_serialise_with_their_fields() {
    let d = data();
    let e = reject("nan.csv", with_row(&d, 50, "nan,2779232"));
    let v = serde_json::to_value(&e).unwrap();
    assert_eq!(v["file"], "nan.csv");
    assert_eq!(v["line"], 51);
    assert_eq!(v["column"], "period_s");
    assert_eq!(v["value"], "nan");
}

/// 300 revolutions of 1.48 s, `period_s,count`, from the broken-input
/// catalogue (a clean run).
fn clean_run_csv() -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/broken/comment-dir-path/input.csv"
    );
    let text = std::fs::read_to_string(path).expect("the catalogue's clean run");
    // Without its comment line and header.
    text.lines().skip(2).map(|l| format!("{l}\n")).collect()
}

#[test]
fn campaign_comment_values_are_read_with_their_unit_or_refused_at_their_line() {
    use rlg_sfc::campaign::{meta_of_comments, Direction};
    // (140 − 32)·5/9 = 60 °C; 333.15 K − 273.15 = 60 °C; 3.4906585 rad/s ·
    // 180/π = 200.0000 deg/s; 33.3333 rpm · 6 = 200 deg/s.
    for (soak, want) in [
        ("60", 60.0),
        ("60 °C", 60.0),
        ("140 °F", 60.0),
        ("333.15 K", 60.0),
    ] {
        for key in ["soak", "soak_c"] {
            let text = format!("# {key} = {soak}\nperiod_s,count\n");
            let meta = meta_of_comments("a.csv", text.as_bytes()).unwrap();
            let got = meta.soak_c.unwrap();
            assert!((got - want).abs() < 1e-9, "# {key} = {soak}: {got}");
        }
    }
    for (rate, want) in [
        ("200 deg/s", 200.0),
        ("3.4906585 rad/s", 200.0),
        ("33.3333333 rpm", 200.0),
    ] {
        let text = format!("# rate_deg_s = {rate}\n");
        let got = meta_of_comments("a.csv", text.as_bytes())
            .unwrap()
            .rate_deg_s
            .unwrap();
        assert!((got - want).abs() < 1e-5, "{rate}: {got}");
    }
    // Text after the number that is no unit: refused at the line, naming
    // the key as the docs write it (not "# soakc").
    for (line, key, value) in [
        ("# soak_c = 60 mV", "# soak_c", "60 mV"),
        ("# soak = 60 approx", "# soak_c", "60 approx"),
        ("# rate_deg_s = 200 deg", "# rate_deg_s", "200 deg"),
    ] {
        let text = format!("# lab\n{line}\n");
        let e = meta_of_comments("a.csv", text.as_bytes()).unwrap_err();
        assert_eq!(e.line, Some(2), "{line}: {e}");
        assert_eq!(e.column.as_deref(), Some(key), "{line}: {e}");
        assert_eq!(e.value.as_deref(), Some(value), "{line}: {e}");
        assert!(!e.to_string().contains("soakc"), "{e}");
    }
    // `dir` naming a directory is no direction; `dir = ccw` is, and a
    // direction word that is no direction is still refused.
    let meta = meta_of_comments("a.csv", b"# dir = /data/2026/run1\n").unwrap();
    assert_eq!(meta.direction, None);
    let meta = meta_of_comments("a.csv", b"# dir = C:\\runs\\run1\n").unwrap();
    assert_eq!(meta.direction, None);
    let meta = meta_of_comments("a.csv", b"# dir = ccw\n").unwrap();
    assert_eq!(meta.direction, Some(Direction::Ccw));
    assert!(meta_of_comments("a.csv", b"# dir = cww\n").is_err());
    assert!(meta_of_comments("a.csv", b"# direction = /data/run1\n").is_err());
}

#[test]
fn manifest_values_are_read_with_their_unit() {
    use rlg_sfc::campaign::read_manifest;
    // 140 °F = 60 °C; 4.2454 rad/s · 180/π = 243.2435 deg/s.
    let m = read_manifest(
        "m.csv",
        b"file,soak_c,rate_deg_s,dir\na.csv,140 \xc2\xb0F,4.2454 rad/s,/data/a\nb.csv,60,200,ccw\n",
    )
    .unwrap();
    let a = m.entry(0).meta;
    assert!((a.soak_c.unwrap() - 60.0).abs() < 1e-9);
    assert!((a.rate_deg_s.unwrap() - 4.2454 * 180.0 / std::f64::consts::PI).abs() < 1e-9);
    assert_eq!(a.direction, None);
    assert!(m.entry(1).meta.direction.is_some());
    let e = read_manifest("m.csv", b"file,soak_c\na.csv,60 parsecs\n").unwrap_err();
    assert_eq!(
        (e.line, e.column.as_deref()),
        (Some(2), Some("soak_c")),
        "{e}"
    );
}

#[test]
fn latitude_and_kn_comment_lines_are_read_with_their_unit_or_refused() {
    let run = clean_run_csv();
    let read = |comment: &str| {
        read_run(
            "a.csv",
            format!("{comment}\nperiod_s,count\n{run}").as_bytes(),
            &ColumnMapping::default(),
        )
    };
    // South negative; 28°10′ = 28 + 10/60.
    for (comment, want) in [
        ("# latitude = 33.86 S", -33.86),
        ("# latitude = 33°51.6' S", -33.86),
        ("# latitude = -33.86", -33.86),
        ("# latitude = 28 10", 28.0 + 10.0 / 60.0),
        (
            "# lat (rad) = 0.4916",
            0.4916 * 180.0 / std::f64::consts::PI,
        ),
    ] {
        let got = read(comment).unwrap().latitude_from_file.unwrap();
        assert!((got - want).abs() < 1e-9, "{comment}: {got}");
    }
    for comment in [
        "# latitude = 33.86 E",
        "# latitude = 28.2 approx",
        "# latitude = -33.86 S",
    ] {
        let e = read(comment).unwrap_err();
        assert_eq!(
            (e.line, e.column.as_deref()),
            (Some(1), Some("# latitude")),
            "{e}"
        );
        assert!(e.to_string().contains("33.86 S"), "the forms: {e}");
    }
    // 7719.30038484 pulse/deg / 3600 = 2.1442501069 pulse/arcsec.
    let kn = read("# kn = 7719.30038484 pulse/deg")
        .unwrap()
        .kn_from_file
        .unwrap();
    assert!((kn - 2.1442501069).abs() < 1e-12, "{kn}");
    let e = read("# kn = 2.1442501069 nominal").unwrap_err();
    assert_eq!(
        (e.line, e.column.as_deref()),
        (Some(1), Some("# kn")),
        "{e}"
    );
    // A subnormal K_n in the file is refused at its line.
    let e = read("# kn = 1e-320").unwrap_err();
    assert_eq!(e.line, Some(1), "{e}");
}

#[test]
fn a_subnormal_kn_setting_is_refused_as_the_setting_not_a_row() {
    let run = format!("period_s,count\n{}", clean_run_csv());
    for kn in [1e-320, 1e-300, 0.0] {
        let settings = Settings {
            kn_pulse_per_arcsec: Some(kn),
            ..Settings::default()
        };
        let outcome = analyze_file(
            "a.csv",
            run.as_bytes(),
            &ColumnMapping::default(),
            &settings,
        );
        let Err(e) = outcome else {
            panic!("K_n = {kn} analysed");
        };
        assert_eq!(e.line, None, "{kn}: {e}");
        assert!(e.to_string().contains("K_n"), "{kn}: {e}");
    }
}

#[test]
fn a_control_character_in_a_text_line_is_refused_at_its_line() {
    let run = clean_run_csv();
    for (byte, name) in [(0x07u8, "0x07 (BEL)"), (0x00, "0x00 (NUL)")] {
        let mut text = b"# lab 3\nperiod_s,count\n".to_vec();
        text.extend_from_slice(run.lines().next().unwrap().as_bytes());
        text.push(b'\n');
        text.extend_from_slice(b"# operator = Li");
        text.push(byte);
        text.push(b'\n');
        text.extend_from_slice(run.as_bytes());
        let e = read_run("a.csv", &text, &ColumnMapping::default()).unwrap_err();
        assert_eq!(e.line, Some(4), "{e}");
        assert!(e.to_string().contains(name), "{e}");
    }
    // Binary data stays binary, with no line.
    let mut png = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR".to_vec();
    png.extend(0u8..=255);
    let e = read_run("a.png", &png, &ColumnMapping::default()).unwrap_err();
    assert_eq!(e.line, None, "{e}");
    assert!(e.to_string().contains("binary data"), "{e}");
}

#[test]
fn a_mapped_temperature_column_in_another_unit_is_refused() {
    let run: String = clean_run_csv()
        .lines()
        .map(|l| format!("{l},21.9\n"))
        .collect();
    let mapping = ColumnMapping {
        temperature: Some(3),
        ..ColumnMapping::default()
    };
    let e = read_run(
        "a.csv",
        format!("period_s,count,probe (mV)\n{run}").as_bytes(),
        &mapping,
    )
    .unwrap_err();
    assert_eq!(e.column.as_deref(), Some("probe (mV)"), "{e}");
    // In K by its bracket: 295.05 K = 21.9 °C.
    let run_k = run.replace(",21.9\n", ",295.05\n");
    let r = read_run(
        "a.csv",
        format!("period_s,count,probe (K)\n{run_k}").as_bytes(),
        &mapping,
    )
    .unwrap();
    let t = r.temperature.unwrap();
    assert!((t.values_c[0][0] - 21.9).abs() < 1e-9);
}
