//! A plausible numeric run built from structured fuzz input, formatted as
//! CSV, → `analyze_file` → report (and sometimes one SVG figure).
//!
//! Raw bytes rarely get past ingest; this target starts from a run that
//! would be analysed (counts of a biased gyro with an exponential
//! scale-factor change, 10 MHz-timer periods) and applies a few defects:
//! NaN, ±inf, zeros, huge (1e308) and tiny values, negative values,
//! duplicated rows, swapped (non-monotonic) time stamps, missed triggers,
//! spikes, dropped or extra fields, odd text. So most inputs reach the fit.
//! A temperature column may stand beside the run, its header naming a unit
//! in one of many spellings (or a word that only starts like one: `tempo`,
//! `template`), and comment lines may give K_n, the latitude, the soak
//! temperature, the rate or the direction with units, hemispheres, degrees
//! and minutes, or text.
#![no_main]

use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use rlg_sfc::settings::Settings;
use rlg_sfc::ingest::ColumnMapping;
use rlg_sfc::pipeline::analyze_file;
use rlg_sfc::report::report_of;
use rlg_sfc::plot::{figure_svg, Figure, Theme};

const KN: f64 = 2.1442501069;
const ARCSEC_PER_REV: f64 = 1_296_000.0;

#[derive(Arbitrary, Debug, Clone, Copy)]
enum Form {
    /// `period_s,count`
    CountPeriod,
    /// `time_s,count`
    CountTime,
    /// `time_s,rate_deg_h`
    TimeRate,
    /// `rev,time_s,period_s,count`
    Full,
    /// `period_s,count` without a header (roles inferred)
    Headerless,
    /// `period_ms,count`
    PeriodMs,
}

#[derive(Arbitrary, Debug, Clone, Copy)]
enum Delim {
    Comma,
    Semicolon,
    Tab,
    Spaces,
}

#[derive(Arbitrary, Debug, Clone)]
enum Defect {
    Nan(u16, u8),
    Inf(u16, u8, bool),
    Zero(u16, u8),
    Huge(u16, u8, bool),
    Tiny(u16, u8),
    Negative(u16, u8),
    /// Replace the value by an arbitrary finite or non-finite number.
    Value(u16, u8, f64),
    /// Arbitrary text in one field.
    Text(u16, u8, String),
    DuplicateRow(u16),
    /// Swap the time stamps (or periods) of two neighbouring rows.
    SwapRows(u16),
    /// Two revolutions in one row.
    MissedTrigger(u16),
    /// Add `size` pulses (or deg/h) to one row.
    Spike(u16, i32),
    DropField(u16),
    ExtraField(u16),
    DeleteRow(u16),
    /// The same value in every row of a column.
    ConstantColumn(u8),
    /// A blank or comment line after the row.
    Comment(u16),
}

/// A temperature column's header: (the header, its values' scale and
/// offset from °C).
const TEMPERATURE_HEADERS: &[(&str, f64, f64)] = &[
    ("temp", 1.0, 0.0),
    ("temp_c", 1.0, 0.0),
    ("Temperature (°C)", 1.0, 0.0),
    ("temp (K)", 1.0, 273.15),
    ("temp_kelvin", 1.0, 273.15),
    ("temp °F", 1.8, 32.0),
    ("temp/°F", 1.8, 32.0),
    ("tempF", 1.8, 32.0),
    ("temp_fahrenheit", 1.8, 32.0),
    ("Temperature (°F)", 1.8, 32.0),
    ("temp (mV)", 1.0, 0.0),
    ("tempo", 1.0, 0.0),
    ("template", 1.0, 0.0),
    ("temp_id", 1.0, 0.0),
    ("T_gyro", 1.0, 0.0),
];

/// Comment lines with a value and a unit, a hemisphere or text.
const COMMENT_LINES: &[&str] = &[
    "# latitude = 33.86 S",
    "# latitude = 28.2 N",
    "# latitude = 28 10",
    "# latitude = 0.4916 rad",
    "# latitude = 33°51.6' S",
    "# latitude = 95",
    "# latitude = -12.5 deg",
    "# soak = 140 °F",
    "# soak = 333.15 K",
    "# soak_c = 60",
    "# soak = warm",
    "# rate_deg_s = 243.2",
    "# rate_deg_s = 4.2 rad/s",
    "# direction = ccw",
    "# dir = /data/2026/run1",
    "# kn = 2.1442501069 pulse/arcsec",
    "# kn = 2.1442501069 furlongs",
    "# serial = \u{1b}[2J forged",
];

#[derive(Arbitrary, Debug)]
struct Input {
    form: Form,
    delim: Delim,
    crlf: bool,
    bom: bool,
    kn_comment: bool,
    kn_given: bool,
    trailing_newline: bool,
    /// Number of rows (taken modulo 700).
    rows: u16,
    /// Period offset from 1.48 s, in 0.1 ms.
    period_offset: i16,
    /// Bias rate (deg/h).
    bias_deg_h: i8,
    /// ΔSFC2 amplitude (ppm / 10).
    dsfc2: i8,
    /// 1/α (rows).
    delay_rows: u8,
    /// White angle noise (pulses / 16).
    noise: u8,
    seed: u64,
    defects: Vec<Defect>,
    /// Draw one figure (slow): 0 = none.
    figure: u8,
    theta_deg: i8,
    /// A temperature column: its header from [`TEMPERATURE_HEADERS`]
    /// (taken modulo its length), or none.
    temperature: Option<u8>,
    /// Comment lines from [`COMMENT_LINES`] above the header.
    comments: Vec<u8>,
    /// Arbitrary text after a comment line's value.
    comment_tail: Option<String>,
}

/// SplitMix64: a small deterministic noise source.
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

fn csv_of(input: &Input) -> Vec<u8> {
    let n = (input.rows % 700) as usize;
    let period0 = 1.48 + input.period_offset as f64 * 1e-4;
    let period0 = if period0 > 0.01 { period0 } else { 1.48 };
    let delay_s = (input.delay_rows as f64 + 1.0) * 2.0 * period0;
    let mut noise = Noise(input.seed);

    // Columns as numbers: time, period, count, rate.
    let mut time = Vec::with_capacity(n);
    let mut period = Vec::with_capacity(n);
    let mut count = Vec::with_capacity(n);
    let mut rate = Vec::with_capacity(n);
    let mut t = 0.0;
    let mut pulses_total = 0.0f64;
    let mut written_total = 0.0f64;
    for _ in 0..n {
        let p = ((period0 * (1.0 + 1e-5 * noise.next())) * 1e7).round() / 1e7;
        t += p;
        let k = KN * (1.0 + 1e-7 * input.dsfc2 as f64 * (-t / delay_s).exp());
        pulses_total += k * (ARCSEC_PER_REV + input.bias_deg_h as f64 * p);
        let reading = (pulses_total + input.noise as f64 / 16.0 * noise.next()).round();
        let c = reading - written_total;
        written_total = reading;
        time.push(t);
        period.push(p);
        count.push(c);
        rate.push((c - KN * ARCSEC_PER_REV) / (KN * p));
    }

    let (header, mut rows): (Option<&str>, Vec<Vec<String>>) = {
        let fmt7 = |v: f64| format!("{v:.7}");
        let fmt = |v: f64| format!("{v}");
        let row = |i: usize| -> Vec<String> {
            match input.form {
                Form::CountPeriod | Form::Headerless => vec![fmt7(period[i]), fmt(count[i])],
                Form::CountTime => vec![fmt7(time[i]), fmt(count[i])],
                Form::TimeRate => vec![fmt7(time[i]), format!("{:?}", rate[i])],
                Form::Full => vec![
                    format!("{}", i + 1),
                    fmt7(time[i]),
                    fmt7(period[i]),
                    fmt(count[i]),
                ],
                Form::PeriodMs => vec![format!("{:.4}", period[i] * 1e3), fmt(count[i])],
            }
        };
        let header = match input.form {
            Form::CountPeriod => Some("period_s,count"),
            Form::CountTime => Some("time_s,count"),
            Form::TimeRate => Some("time_s,rate_deg_h"),
            Form::Full => Some("rev,time_s,period_s,count"),
            Form::Headerless => None,
            Form::PeriodMs => Some("period_ms,count"),
        };
        (header, (0..n).map(row).collect())
    };
    let mut header = header.map(str::to_string);
    if let (Some(pick), Some(h)) = (input.temperature, header.as_mut()) {
        let (name, scale, offset) = TEMPERATURE_HEADERS[pick as usize % TEMPERATURE_HEADERS.len()];
        h.push(',');
        h.push_str(name);
        for (i, row) in rows.iter_mut().enumerate() {
            let celsius = 22.0 + 12.0 * (1.0 - (-(i as f64) / 200.0).exp());
            row.push(format!("{:.3}", celsius * scale + offset));
        }
    }
    let mut comment_after = vec![false; rows.len()];

    for defect in input.defects.iter().take(16) {
        if rows.is_empty() {
            break;
        }
        let len = rows.len();
        let cell = |rows: &mut Vec<Vec<String>>, r: u16, c: u8, text: String| {
            let r = r as usize % rows.len();
            if rows[r].is_empty() {
                return;
            }
            let c = c as usize % rows[r].len();
            rows[r][c] = text;
        };
        match defect {
            Defect::Nan(r, c) => cell(&mut rows, *r, *c, "NaN".into()),
            Defect::Inf(r, c, neg) => {
                cell(&mut rows, *r, *c, if *neg { "-inf" } else { "inf" }.into())
            }
            Defect::Zero(r, c) => cell(&mut rows, *r, *c, "0".into()),
            Defect::Huge(r, c, neg) => {
                cell(&mut rows, *r, *c, if *neg { "-1e308" } else { "1e308" }.into())
            }
            Defect::Tiny(r, c) => cell(&mut rows, *r, *c, "1e-308".into()),
            Defect::Negative(r, c) => {
                let rr = *r as usize % len;
                if !rows[rr].is_empty() {
                    let cc = *c as usize % rows[rr].len();
                    let v = rows[rr][cc].clone();
                    rows[rr][cc] = format!("-{v}");
                }
            }
            Defect::Value(r, c, v) => cell(&mut rows, *r, *c, format!("{v}")),
            Defect::Text(r, c, s) => {
                let s: String = s.chars().take(24).collect();
                cell(&mut rows, *r, *c, s)
            }
            Defect::DuplicateRow(r) => {
                let rr = *r as usize % len;
                let copy = rows[rr].clone();
                rows.insert(rr, copy);
                comment_after.insert(rr, false);
            }
            Defect::SwapRows(r) => {
                let rr = *r as usize % len;
                if rr + 1 < len {
                    rows.swap(rr, rr + 1);
                }
            }
            Defect::MissedTrigger(r) => {
                let rr = *r as usize % len;
                if rr + 1 < len {
                    // Merge row rr+1 into rr for period and count columns.
                    let next = rows.remove(rr + 1);
                    comment_after.remove(rr + 1);
                    let merged: Vec<String> = rows[rr]
                        .iter()
                        .zip(&next)
                        .enumerate()
                        .map(|(k, (a, b))| {
                            let is_time = matches!(
                                (input.form, k),
                                (Form::CountTime, 0) | (Form::TimeRate, 0) | (Form::Full, 1)
                            );
                            match (a.parse::<f64>(), b.parse::<f64>()) {
                                _ if is_time => b.clone(),
                                (Ok(x), Ok(y)) => format!("{}", x + y),
                                _ => a.clone(),
                            }
                        })
                        .collect();
                    rows[rr] = merged;
                }
            }
            Defect::Spike(r, size) => {
                let rr = *r as usize % len;
                if let Some(last) = rows[rr].last_mut() {
                    if let Ok(v) = last.parse::<f64>() {
                        *last = format!("{}", v + *size as f64);
                    }
                }
            }
            Defect::DropField(r) => {
                let rr = *r as usize % len;
                rows[rr].pop();
            }
            Defect::ExtraField(r) => {
                let rr = *r as usize % len;
                rows[rr].push("1".into());
            }
            Defect::DeleteRow(r) => {
                let rr = *r as usize % len;
                rows.remove(rr);
                comment_after.remove(rr);
            }
            Defect::ConstantColumn(c) => {
                if let Some(first) = rows.first().cloned() {
                    if !first.is_empty() {
                        let c = *c as usize % first.len();
                        for row in rows.iter_mut() {
                            if c < row.len() {
                                row[c] = first[c].clone();
                            }
                        }
                    }
                }
            }
            Defect::Comment(r) => {
                let rr = *r as usize % len;
                comment_after[rr] = true;
            }
        }
    }

    let (sep, decimal_comma) = match input.delim {
        Delim::Comma => (",", false),
        Delim::Semicolon => (";", true),
        Delim::Tab => ("\t", false),
        Delim::Spaces => ("   ", false),
    };
    let eol = if input.crlf { "\r\n" } else { "\n" };
    let mut out = String::new();
    if input.bom {
        out.push('\u{feff}');
    }
    if input.kn_comment {
        out.push_str("# kn = 2.1442501069");
        out.push_str(eol);
    }
    for (k, pick) in input.comments.iter().take(6).enumerate() {
        out.push_str(COMMENT_LINES[*pick as usize % COMMENT_LINES.len()]);
        if let (0, Some(tail)) = (k, &input.comment_tail) {
            out.extend(tail.chars().take(24));
        }
        out.push_str(eol);
    }
    if let Some(h) = header {
        out.push_str(&h.replace(',', sep));
        out.push_str(eol);
    }
    let last = rows.len();
    for (i, row) in rows.iter().enumerate() {
        let fields: Vec<String> = row
            .iter()
            .map(|f| if decimal_comma { f.replace('.', ",") } else { f.clone() })
            .collect();
        out.push_str(&fields.join(sep));
        if i + 1 < last || input.trailing_newline {
            out.push_str(eol);
        }
        if comment_after.get(i).copied().unwrap_or(false) && i + 1 < last {
            out.push_str("# note");
            out.push_str(eol);
        }
    }
    out.into_bytes()
}

fuzz_target!(|input: Input| {
    let bytes = csv_of(&input);
    // For turning a finding into a fixture: RLG_SFC_DUMP=path writes the CSV
    // (and the settings, as a comment on stderr) of each input run.
    if let Some(path) = std::env::var_os("RLG_SFC_DUMP") {
        std::fs::write(path, &bytes).expect("RLG_SFC_DUMP is writable");
        eprintln!(
            "RLG_SFC_DUMP: kn given: {}, theta_deg: {}, figure: {}",
            input.kn_given,
            input.theta_deg,
            if input.figure == 0 {
                "none"
            } else {
                Figure::ALL[input.figure as usize % Figure::ALL.len()].id()
            }
        );
    }
    let settings = Settings {
        kn_pulse_per_arcsec: if input.kn_given { Some(KN) } else { None },
        theta_deg: if input.theta_deg == 0 { 1.0 } else { input.theta_deg as f64 },
        ..Settings::default()
    };
    let outcome = analyze_file("structured.csv", &bytes, &ColumnMapping::default(), &settings);
    if let Ok(a) = &outcome {
        // Invariants of a result that the page shows.
        assert_eq!(a.time_s.len(), a.rate_deg_h.len());
        assert_eq!(a.time_s.len(), a.theta_arcsec().len());
        assert_eq!(a.time_s.len(), a.corrected_rate_deg_h().len());
        if input.figure != 0 {
            let figure = Figure::ALL[input.figure as usize % Figure::ALL.len()];
            let _ = figure_svg(figure, a, 240, 160, &Theme::light(1.0));
        }
    }
    let report = report_of([&outcome]);
    let json = report.to_json();
    let parsed: serde_json::Value = serde_json::from_str(&json).expect("the JSON report parses");
    assert!(parsed.is_object());
});
