//! Reading runs: one CSV file, one row per 360° turntable revolution.
//!
//! Accepted, because labs write all of it: comma, semicolon (with decimal
//! commas), tab or runs of spaces as delimiter; an optional header; a UTF-8
//! BOM; CRLF; Excel's `sep=,` first line (skipped, with a note); comment
//! lines starting with `#` (a `# kn = 2.1442501069` line gives K_n); a
//! truncated last line (dropped, with a note). Non-UTF-8
//! headers are read as Latin-1.
//!
//! Three forms of run (see [`RunForm`]): count + period, count + time stamps,
//! and time + rate in deg/h. Columns are recognised by header name
//! ([`ColumnRole::from_header`]) or, without a header, inferred from the
//! values; [`ColumnMapping`] overrides both.

mod lines;
mod plain;
mod values;
pub use lines::RowLines;

use crate::error::{Error, ErrorKind, Result};
use crate::stats::median_of_mapped;
use plain::{NotPlain, PlainTable};
use serde::Serialize;

/// What a column of the file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ColumnRole {
    /// End-of-revolution time stamp (s).
    Time,
    /// Pulse count N of the revolution (pulses).
    Count,
    /// Revolution period T (s).
    Period,
    /// Output rate ω (deg/h).
    Rate,
    /// A row number; ignored.
    Index,
    /// A temperature (°C, or in the unit of its header: K, °F).
    Temperature,
}

impl ColumnRole {
    /// Recognises a header name, case-insensitively, with or without a unit
    /// (`time`, `t`, `time_s`, `Time (s)`; `count`, `N`, `pulses`; `period`,
    /// `T`, `period_s`, `Period (ms)`; `rate`, `rate_deg_h`). A single `T` is
    /// the period and a single `t` the time, as in the paper.
    ///
    /// Returns the role and the factor that converts the column's unit to
    /// seconds (1 for non-time columns).
    pub fn from_header(header: &str) -> Option<(ColumnRole, f64)> {
        let (base, unit) = split_unit(header);
        if base == "T" {
            return Some((ColumnRole::Period, unit_to_seconds(&unit)?));
        }
        if base == "t" {
            return Some((ColumnRole::Time, unit_to_seconds(&unit)?));
        }
        let lower = base.to_lowercase().replace([' ', '-', '.'], "_");
        let (stem, suffix_unit) = strip_unit_suffix(&lower);
        let unit = if unit.is_empty() { suffix_unit } else { unit };
        let role = match stem {
            "time" | "timestamp" | "time_stamp" | "elapsed" | "elapsed_time" | "t_end"
            | "end_time" => ColumnRole::Time,
            "count" | "counts" | "n" | "pulses" | "pulse" | "pulse_count" | "pulse_counts"
            | "n_pulses" | "npulses" => ColumnRole::Count,
            "period" | "periods" | "rev_period" | "revolution_period" | "t_rev" | "dt" => {
                ColumnRole::Period
            }
            "rate" | "omega" | "output" | "output_rate" | "gyro_rate" | "w" => ColumnRole::Rate,
            "i" | "index" | "idx" | "rev" | "revs" | "revolution" | "revolutions" | "cycle"
            | "sample" | "row" | "k" | "no" | "nr" | "number" => ColumnRole::Index,
            _ => {
                return match temperature_header(header) {
                    Some(Ok(_)) => Some((ColumnRole::Temperature, 1.0)),
                    _ => None,
                }
            }
        };
        let factor = match role {
            ColumnRole::Time | ColumnRole::Period => unit_to_seconds(&unit)?,
            ColumnRole::Rate => unit_to_deg_per_h(&unit)?,
            // Pulses, whole: a count in another unit (`count (kpulses)`)
            // is not taken for pulses.
            ColumnRole::Count => match unit.as_str() {
                "" | "pulses" | "pulse" | "counts" | "count" | "cts" | "n" | "1" | "-" | "#"
                | "p" => 1.0,
                _ => return None,
            },
            _ => 1.0,
        };
        Some((role, factor))
    }

    fn label(self) -> &'static str {
        match self {
            ColumnRole::Time => "time",
            ColumnRole::Count => "count",
            ColumnRole::Period => "period",
            ColumnRole::Rate => "rate",
            ColumnRole::Index => "index",
            ColumnRole::Temperature => "temperature",
        }
    }
}

/// Words of a temperature's location that may follow its name
/// (`temp_gyro`, `T_block2`, `temp_case_1`).
const TEMPERATURE_PARTS: [&str; 38] = [
    "gyro", "block", "sensor", "case", "cavity", "body", "board", "amb", "ambient", "base",
    "mount", "rlg", "x", "y", "z", "g", "laser", "mirror", "housing", "chamber", "oven", "room",
    "air", "plate", "table", "int", "internal", "ext", "external", "inner", "outer", "top",
    "bottom", "a", "b", "ch", "channel", "probe",
];

/// Words that name a temperature (`Température` of a Latin-1 header
/// decodes to `température`).
const TEMPERATURE_WORDS: [&str; 6] = [
    "temp",
    "temperature",
    "tmp",
    "température",
    "temperatura",
    "temperatur",
];

/// A header's words: split on `_`, `-`, `.`, `/`, spaces and camelCase
/// (`tempF` → `temp`, `F`; `gyroTemp` → `gyro`, `Temp`), before a `°`,
/// `℃` or `℉`, lower-cased.
fn header_words(text: &str) -> Vec<String> {
    let mut words: Vec<String> = Vec::new();
    let mut word = String::new();
    let chars: Vec<char> = text.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        if matches!(c, '_' | '-' | '.' | '/' | ' ' | '\t' | ',' | '"') {
            if !word.is_empty() {
                words.push(std::mem::take(&mut word));
            }
            continue;
        }
        let camel = c.is_uppercase()
            && i > 0
            && (chars[i - 1].is_lowercase()
                || (chars[i - 1].is_uppercase()
                    && chars.get(i + 1).is_some_and(|n| n.is_lowercase())));
        if (camel || matches!(c, '°' | '℃' | '℉')) && !word.is_empty() && !word.ends_with('°')
        {
            words.push(std::mem::take(&mut word));
        }
        word.extend(c.to_lowercase());
    }
    if !word.is_empty() {
        words.push(word);
    }
    words
}

/// What a header says of a temperature: `None` when it does not name
/// one; else its unit, or `Err(unit as written)` for a temperature whose
/// unit rlg-sfc cannot place (`temp (mV)`), which is never taken for °C.
///
/// A temperature is named by a whole word (`temp`, `temperature`, `tmp`,
/// `Temperature`, `gyro_temp`, `temp1`, `temp_gyro`) or by `t` and a gyro's
/// part (`T_gyro`, `t_block`), optionally with unit words (`temp_c`,
/// `temp °F`, `temp/F`, `tempF`, `temp degF`, `temp_kelvin`) or a unit in
/// brackets (`temp [F]`, `T_gyro (K)`, `Temperature (°F)`). `tempo`,
/// `template`, `temp_id` or `temps` are no temperatures.
fn temperature_header(header: &str) -> Option<std::result::Result<TemperatureUnit, ()>> {
    let (base, bracket) = split_unit(header);
    let words = header_words(&base);
    let stem = |w: &str| w.trim_end_matches(|c: char| c.is_ascii_digit()).to_string();
    let number = |w: &str| w.chars().all(|c| c.is_ascii_digit());
    let is_part = |w: &str| number(w) || TEMPERATURE_PARTS.contains(&stem(w).as_str());
    let named = |w: &str| {
        TEMPERATURE_WORDS.contains(&stem(w).as_str()) || fused_temperature_unit(w).is_some()
    };
    // After the name: parts (`temp_gyro_2`), or after `t` one part
    // (`T_block2`); then unit words.
    let (after, mut unit, parts_allowed) = match words.iter().position(|w| named(w)) {
        Some(k) => (
            k + 1,
            fused_temperature_unit(&words[k]).map(str::to_string),
            usize::MAX,
        ),
        None if words.first().is_some_and(|w| w == "t")
            && words.get(1).is_some_and(|w| !number(w) && is_part(w)) =>
        {
            (2, None, 0)
        }
        None => return None,
    };
    let mut parts = 0;
    let mut k = after;
    while k < words.len() {
        let w = words[k].as_str();
        let (written, used) = if matches!(w, "deg" | "degree" | "degrees" | "°") {
            match words.get(k + 1) {
                Some(next) if TemperatureUnit::of(next).is_some() => (next.clone(), 2),
                _ => (w.to_string(), 1),
            }
        } else if TemperatureUnit::of(w).is_some() {
            (w.to_string(), 1)
        } else if number(w) || (is_part(w) && unit.is_none() && parts < parts_allowed) {
            parts += 1;
            k += 1;
            continue;
        } else {
            return None;
        };
        if unit.is_some() {
            // Two units (`temp_c_f`): not one rlg-sfc can place.
            return Some(Err(()));
        }
        unit = Some(written);
        k += used;
    }
    let of = |u: &str| TemperatureUnit::of(u).ok_or(());
    Some(match (bracket.is_empty(), unit) {
        (false, Some(u)) => match (of(&u), of(&bracket)) {
            (Ok(a), Ok(b)) if a == b => Ok(a),
            _ => Err(()),
        },
        (false, None) => of(&bracket),
        (true, Some(u)) => of(&u),
        (true, None) => Ok(TemperatureUnit::Celsius),
    })
}

/// The unit of a temperature word written with it: `tempc`, `tempf`,
/// `tempk`, `tempdegc`.
fn fused_temperature_unit(word: &str) -> Option<&str> {
    ["temperature", "temp"].iter().find_map(|stem| {
        let rest = word.strip_prefix(stem)?;
        let unit = rest.strip_prefix("deg").unwrap_or(rest);
        matches!(unit, "c" | "f" | "k").then_some(unit)
    })
}

/// The unit of a temperature column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TemperatureUnit {
    Celsius,
    Kelvin,
    Fahrenheit,
}

impl TemperatureUnit {
    /// From a header's unit (lower case); none is °C. `None` for a unit
    /// that is not a temperature's.
    fn of(unit: &str) -> Option<TemperatureUnit> {
        let unit = unit
            .trim()
            .to_lowercase()
            .replace([' ', '_', '.', '-'], "")
            .replace("degrees", "deg")
            .replace("degree", "deg");
        match unit.as_str() {
            "" | "c" | "°c" | "degc" | "celsius" | "degcelsius" | "℃" | "dgc" => {
                Some(TemperatureUnit::Celsius)
            }
            "k" | "kelvin" | "degk" | "°k" => Some(TemperatureUnit::Kelvin),
            "f" | "°f" | "degf" | "fahrenheit" | "degfahrenheit" | "℉" => {
                Some(TemperatureUnit::Fahrenheit)
            }
            _ => None,
        }
    }

    fn to_celsius(self, v: f64) -> f64 {
        match self {
            TemperatureUnit::Celsius => v,
            TemperatureUnit::Kelvin => v - 273.15,
            TemperatureUnit::Fahrenheit => (v - 32.0) * (5.0 / 9.0),
        }
    }
}

/// The unit of a temperature column from its header ([`temperature_header`]);
/// a header that does not name a temperature (a column chosen with the
/// column mapping) is in °C unless a unit in brackets says otherwise.
/// `Err` for a unit that is not a temperature's.
fn temperature_unit_of(header: &str) -> std::result::Result<TemperatureUnit, ()> {
    match temperature_header(header) {
        Some(unit) => unit,
        None => {
            let (_, unit) = split_unit(header);
            TemperatureUnit::of(&unit).ok_or(())
        }
    }
}

/// Lowest and highest temperature rlg-sfc reads as a gyro's (°C): beyond
/// them a column is in another unit or is not a temperature.
pub const TEMPERATURE_RANGE_C: (f64, f64) = (-100.0, 200.0);

/// Splits `"Time (s)"` into `("Time", "s")`, `"rate [deg/h]"` into
/// `("rate", "deg/h")`.
fn split_unit(header: &str) -> (String, String) {
    let h = header.trim().trim_matches('"').trim();
    for (open, close) in [('(', ')'), ('[', ']'), ('{', '}')] {
        if let (Some(a), Some(b)) = (h.find(open), h.rfind(close)) {
            if a < b {
                return (h[..a].trim().to_string(), h[a + 1..b].trim().to_lowercase());
            }
        }
    }
    (h.to_string(), String::new())
}

/// Splits `time_ms` into `("time", "ms")`; unknown suffixes stay in the stem.
fn strip_unit_suffix(name: &str) -> (&str, String) {
    for suffix in [
        "_deg_per_h",
        "_deg_h",
        "_dph",
        "_deg_per_s",
        "_deg_s",
        "_dps",
        "_rad_per_s",
        "_rad_s",
        "_pulses",
        "_pulse",
        "_sec",
        "_ms",
        "_us",
        "_min",
        "_s",
    ] {
        if let Some(stem) = name.strip_suffix(suffix) {
            if !stem.is_empty() {
                return (stem, suffix.trim_start_matches('_').to_string());
            }
        }
    }
    (name, String::new())
}

/// deg/h per unit of a rate column (1″/s is 1 deg/h); `None` for a unit
/// rlg-sfc cannot use, so that a rate in another unit is never taken for
/// deg/h.
fn unit_to_deg_per_h(unit: &str) -> Option<f64> {
    match unit {
        "" | "deg/h" | "deg_h" | "deg_per_h" | "°/h" | "dph" | "deg/hr" | "arcsec/s" | "″/s"
        | "\"/s" => Some(1.0),
        "deg/s" | "deg_s" | "deg_per_s" | "°/s" | "dps" => Some(3600.0),
        "deg/min" | "°/min" => Some(60.0),
        "rad/s" | "rad_s" | "rad_per_s" => Some(3600.0 * 180.0 / std::f64::consts::PI),
        "rad/h" => Some(180.0 / std::f64::consts::PI),
        _ => None,
    }
}

/// Seconds per unit of a time column; `None` for a unit rlg-sfc cannot use.
fn unit_to_seconds(unit: &str) -> Option<f64> {
    match unit {
        "" | "s" | "sec" | "secs" | "second" | "seconds" => Some(1.0),
        "ms" | "msec" => Some(1e-3),
        "us" | "µs" | "μs" | "usec" => Some(1e-6),
        "min" => Some(60.0),
        "h" | "hour" | "hours" => Some(3600.0),
        // Units of other columns that happen to share a name stem.
        "deg/h" | "deg_h" | "°/h" | "dph" | "pulses" | "pulse" | "counts" | "1" => Some(1.0),
        _ => None,
    }
}

/// The three forms of run rlg-sfc analyses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunForm {
    /// Pulse count N and period T per revolution (time, if present, kept for display).
    CountPeriod,
    /// Pulse count N and end-of-revolution time stamps (T from differences).
    CountTime,
    /// Time stamps and output rate ω in deg/h (needs no K_n).
    TimeRate,
}

/// Explicit column choices (1-based column numbers) that override headers
/// and inference.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ColumnMapping {
    pub time: Option<usize>,
    pub count: Option<usize>,
    pub period: Option<usize>,
    pub rate: Option<usize>,
    /// The temperature column (°C); the only one read when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature: Option<usize>,
}

impl ColumnMapping {
    /// Whether the mapping chooses 1-based column `column` for a role.
    fn chooses(&self, column: usize) -> bool {
        [
            self.time,
            self.count,
            self.period,
            self.rate,
            self.temperature,
        ]
        .contains(&Some(column))
    }
}

/// A column's role and the factor that scales its values to the role's
/// unit, or `None` for a column not read.
type Role = Option<(ColumnRole, f64)>;

/// The roles a header row names, with each name's unit factor.
fn header_roles(headers: &[String]) -> Vec<Role> {
    headers.iter().map(|h| ColumnRole::from_header(h)).collect()
}

/// Whether a header names the run's columns (an index or a temperature
/// alone does not); otherwise the roles are inferred from the values.
fn named_by_header(roles: &[Role]) -> bool {
    roles.iter().any(|r| {
        matches!(r, Some((role, _)) if *role != ColumnRole::Index && *role != ColumnRole::Temperature)
    })
}

/// Columns whose values are read when the roles are inferred from the
/// values (no header, or a header that names no role): a run has two to
/// four columns, and reading all of a wide row's one-digit fields as
/// numbers would take four times the file's size.
pub const INFERRED_COLUMNS: usize = 8;

/// The columns a table stores, of `width`: those the header names (a
/// temperature too), the first [`INFERRED_COLUMNS`] when the roles are
/// inferred, and any the column mapping chooses. The others are checked as
/// numbers but not kept.
fn stored_columns(headers: Option<&[String]>, width: usize, mapping: &ColumnMapping) -> Vec<bool> {
    let roles = headers.map(header_roles);
    let by_header = roles.as_deref().is_some_and(named_by_header);
    (0..width)
        .map(|k| {
            mapping.chooses(k + 1)
                || roles
                    .as_ref()
                    .is_some_and(|r| r.get(k).is_some_and(Option::is_some))
                || (!by_header && k < INFERRED_COLUMNS)
        })
        .collect()
}

/// Appends a row's values to the stored columns.
fn store_row<T: Copy>(
    columns: &mut [Vec<f64>],
    row: &[T],
    stored: &[bool],
    value: impl Fn(T) -> f64,
) {
    for ((column, &v), &keep) in columns.iter_mut().zip(row).zip(stored) {
        if keep {
            column.push(value(v));
        }
    }
}

/// One run as read from its file, before analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Run {
    /// File name (or the name the user gave the run).
    pub name: String,
    pub form: RunForm,
    /// Revolution periods T_i (s).
    pub period_s: Vec<f64>,
    /// Pulse counts N_i (pulses); for count forms.
    pub count: Option<Vec<f64>>,
    /// Output rate ω_i (deg/h); for the rate form.
    pub rate_deg_h: Option<Vec<f64>>,
    /// The file's own time stamps (s), when it has them; kept for display.
    pub file_time_s: Option<Vec<f64>>,
    /// 1-based file line of each revolution.
    pub line: RowLines,
    /// K_n from a `# kn = …` comment line (pulse/arcsec).
    pub kn_from_file: Option<f64>,
    /// Latitude of the test site from a `# latitude = …` comment line (deg).
    pub latitude_from_file: Option<f64>,
    /// The file's counts were negative (a counter-clockwise run) and are
    /// held here as −N_i (see `check_counts`).
    pub counts_negated: bool,
    /// The temperature columns, row for row with the periods; `None`
    /// without one.
    pub temperature: Option<Temperatures>,
    /// What was inferred or dropped while reading, in plain words.
    pub notes: Vec<String>,
    /// Comment lines the file contradicts or that cannot be read (a
    /// `# direction` against the sign of the counts, a `# rate_deg_s` the
    /// periods do not measure, an unreadable value), each with its error:
    /// the pipeline refuses the run with the first, unless a campaign's
    /// manifest gives that key itself (its value wins).
    #[serde(skip)]
    pub comment_errors: Vec<(MetaField, Error)>,
}

/// A run's temperature columns (°C), one value per revolution each, at the
/// end of the revolution.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Temperatures {
    /// The columns' names (header, or `#k` for a mapped column without
    /// one); the first is the one the thermal analysis uses.
    pub columns: Vec<String>,
    /// The values of each column (°C).
    pub values_c: Vec<Vec<f64>>,
}

impl Temperatures {
    /// The analysed column (°C).
    pub fn primary_c(&self) -> &[f64] {
        self.values_c.first().map_or(&[], |v| v.as_slice())
    }

    /// Keeps the rows from `from` on (time stamps consumed the first).
    fn drop_first(&mut self, from: usize) {
        for v in &mut self.values_c {
            v.drain(..from.min(v.len()));
        }
    }
}

impl Run {
    /// Number of revolutions.
    pub fn len(&self) -> usize {
        self.period_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.period_s.is_empty()
    }

    /// The revolutions `rows` of this run as a run of their own, named
    /// `name` (a window fitted on its own).
    /// Rows beyond the run, or a range that ends before it starts, are left
    /// out (an empty run).
    pub fn rows(&self, rows: std::ops::Range<usize>, name: &str) -> Run {
        let end = rows.end.min(self.len());
        let rows = rows.start.min(end)..end;
        let cut = |v: &Vec<f64>| v[rows.clone()].to_vec();
        let mut line = RowLines::new();
        for row in rows.clone() {
            line.push(self.line.line(row));
        }
        Run {
            name: name.to_string(),
            form: self.form,
            period_s: cut(&self.period_s),
            count: self.count.as_ref().map(cut),
            rate_deg_h: self.rate_deg_h.as_ref().map(cut),
            file_time_s: self.file_time_s.as_ref().map(cut),
            line,
            kn_from_file: self.kn_from_file,
            latitude_from_file: self.latitude_from_file,
            counts_negated: self.counts_negated,
            comment_errors: self.comment_errors.clone(),
            temperature: self.temperature.as_ref().map(|t| Temperatures {
                columns: t.columns.clone(),
                values_c: t.values_c.iter().map(cut).collect(),
            }),
            notes: self.notes.clone(),
        }
    }
}

/// Parsed table: numeric rows with their line numbers.
struct Table {
    headers: Option<Vec<String>>,
    columns: Vec<Vec<f64>>,
    lines: RowLines,
    notes: Vec<String>,
}

/// Largest file rlg-sfc reads (bytes): 512 MiB, about 25 million
/// revolutions (over a year of a 1.5 s turntable). Larger files are refused
/// with a message instead of exhausting the memory of the page (wasm32 has
/// at most 4 GiB, and the file, its text and the columns all need room).
pub const MAX_FILE_BYTES: u64 = 512 * 1024 * 1024;

/// Refuses a file larger than [`MAX_FILE_BYTES`]; callers that know the
/// size before reading (the command line's file metadata, the page's
/// `File.size`) call this first, so a 1 GB file is never loaded.
pub fn check_file_size(name: &str, size_bytes: u64) -> Result<()> {
    if size_bytes > MAX_FILE_BYTES {
        return Err(Error::file(ErrorKind::TooLarge,
            name,
            format!(
                "the file is {} MB, more than the {} MB rlg-sfc reads; split the run into parts (e.g. one file per hour) and analyse them separately",
                size_bytes.div_ceil(1024 * 1024),
                MAX_FILE_BYTES / (1024 * 1024)
            ),
        ));
    }
    Ok(())
}

/// Longest line rlg-sfc reads (bytes): a row of a run is a few numbers, a
/// header a few names; a longer line is refused before it is split.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// Most columns a row may have: a run has two to a few columns; a row of
/// more is refused before its fields are stored.
pub const MAX_COLUMNS: usize = 1024;

/// Fields of a long line shown in the message about it.
const FIELDS_SHOWN: usize = 10;

/// An over-long or over-wide line, counted as it is read (it need not be
/// held): its length and how often each delimiter occurs in it.
#[derive(Debug, Clone, Default)]
pub(crate) struct LongLine {
    bytes: u64,
    /// Occurrences of `,` `;` tab and space.
    counts: [u64; 4],
}

impl LongLine {
    /// Counts `part`, the next bytes of the line (without its `\n`).
    pub(crate) fn add(&mut self, part: &[u8]) {
        self.bytes += part.len() as u64;
        for (count, byte) in self.counts.iter_mut().zip([b',', b';', b'\t', b' ']) {
            *count += memchr::memchr_iter(byte, part).count() as u64;
        }
    }

    /// Whether the line counted so far is beyond [`MAX_LINE_BYTES`].
    pub(crate) fn too_long(&self) -> bool {
        self.bytes > MAX_LINE_BYTES as u64
    }

    /// The delimiter of the line: the file's when known, else the most
    /// frequent of `,` `;` tab.
    fn delimiter(&self, known: Option<Delimiter>) -> Delimiter {
        known.unwrap_or_else(|| {
            let [comma, semicolon, tab, _] = self.counts;
            if semicolon > comma && semicolon >= tab {
                Delimiter::Semicolon
            } else if tab > comma {
                Delimiter::Tab
            } else if comma > 0 {
                Delimiter::Comma
            } else {
                Delimiter::Spaces
            }
        })
    }

    /// The error for line `line` of `name`, whose first bytes are `head`,
    /// when it is too long or has too many fields; `None` when it is neither.
    /// For runs of spaces the count is of spaces (an upper bound) unless
    /// `head` is the whole line.
    fn error(&self, name: &str, line: u64, head: &[u8], known: Option<Delimiter>) -> Option<Error> {
        let delimiter = self.delimiter(known);
        let whole = head.len() as u64 == self.bytes;
        let fields = match delimiter {
            Delimiter::Spaces if whole => head
                .split(|&b| b == b' ')
                .filter(|f| !f.trim_ascii().is_empty())
                .count() as u64,
            Delimiter::Comma => self.counts[0] + 1,
            Delimiter::Semicolon => self.counts[1] + 1,
            Delimiter::Tab => self.counts[2] + 1,
            Delimiter::Spaces => self.counts[3] + 1,
        };
        let shown = || {
            let byte = delimiter.byte();
            let mut list: Vec<String> = head
                .split(move |&b| b == byte)
                .map(<[u8]>::trim_ascii)
                .filter(|f| delimiter != Delimiter::Spaces || !f.is_empty())
                .take(FIELDS_SHOWN)
                .map(|f| format!("{:?}", short_text(&decode_text(f), 16)))
                .collect();
            let rest = fields.saturating_sub(list.len() as u64);
            if rest > 0 {
                list.push(format!("…and {} more columns", group_digits(rest)));
            }
            list.join(", ")
        };
        if fields > MAX_COLUMNS as u64 {
            return Some(Error::at_line(ErrorKind::TooLarge,
                name,
                line,
                format!(
                    "{} fields (delimiter {}), more than the {MAX_COLUMNS} columns rlg-sfc reads in a row; expected one row per revolution with a few columns, e.g. \"period_s,count\"; the row begins {}",
                    group_digits(fields),
                    delimiter.describe(),
                    shown()
                ),
            ));
        }
        if self.too_long() {
            return Some(Error::at_line(ErrorKind::TooLarge,
                name,
                line,
                format!(
                    "a line of {} bytes, more than the {} MB rlg-sfc reads in one line; expected one row per revolution with a few numbers, e.g. \"1.4793829,2778971\"; the line begins {}",
                    group_digits(self.bytes),
                    MAX_LINE_BYTES >> 20,
                    shown()
                ),
            ));
        }
        None
    }
}

/// `12 345 678`: digits in groups of three, for counts in messages.
fn group_digits(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() * 4 / 3);
    for (k, c) in digits.chars().enumerate() {
        if k > 0 && (digits.len() - k).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

/// At most `chars` characters of `text`, with `…` when cut.
fn short_text(text: &str, chars: usize) -> String {
    match text.char_indices().nth(chars) {
        Some((at, _)) => format!("{}…", &text[..at]),
        None => text.to_string(),
    }
}

/// The error for a long line as a stream reader meets it: line `line`,
/// `head` its first bytes, `census` all of it counted (see [`LongLine`]).
pub(crate) fn long_line_error(name: &str, line: u64, head: &[u8], census: &LongLine) -> Error {
    census.error(name, line, head, None).unwrap_or_else(|| {
        Error::at_line(ErrorKind::TooLarge, name, line, "a line too long to read")
    })
}

/// Refuses the first line of `bytes` longer than [`MAX_LINE_BYTES`] or with
/// more than [`MAX_COLUMNS`] fields, before the general reader splits it
/// into fields (a 20 MB row of 10 million columns would take gigabytes).
fn check_line_sizes(name: &str, bytes: &[u8], delimiter: Delimiter) -> Result<()> {
    let byte = delimiter.byte();
    let mut line = 1u64;
    let mut rest = bytes;
    loop {
        let end = memchr::memchr(b'\n', rest).unwrap_or(rest.len());
        let text = &rest[..end];
        // Cheap for the usual line: its length, and (for a line that could
        // hold more fields than allowed) its delimiters.
        if text.len() > MAX_LINE_BYTES
            || (text.len() >= MAX_COLUMNS
                && memchr::memchr_iter(byte, text)
                    .nth(MAX_COLUMNS - 1)
                    .is_some())
        {
            let mut census = LongLine::default();
            census.add(text);
            if let Some(e) = census.error(name, line, text, Some(delimiter)) {
                return Err(e);
            }
        }
        if end == rest.len() {
            return Ok(());
        }
        rest = &rest[end + 1..];
        line += 1;
    }
}

/// A list of names for a message: the first few, then how many more.
fn short_list(items: &[String], separator: &str) -> String {
    let mut shown: Vec<String> = items
        .iter()
        .take(FIELDS_SHOWN)
        .map(|s| short_text(s, 40))
        .collect();
    if items.len() > FIELDS_SHOWN {
        shown.push(format!(
            "…and {} more columns",
            group_digits((items.len() - FIELDS_SHOWN) as u64)
        ));
    }
    shown.join(separator)
}

/// Reads one run from the bytes of its file.
///
/// `name` is used in every message. `mapping` overrides the column roles.
/// Plain numeric files take the fast reader ([`plain`]); anything else, and
/// every error, the general one.
pub fn read_run(name: &str, bytes: &[u8], mapping: &ColumnMapping) -> Result<Run> {
    let text = checked_text(name, bytes)?;
    let delimiter = sniff_delimiter(text);
    if let Ok((table, comments)) = read_plain(text, delimiter, mapping).and_then(PlainParts::join) {
        return run_of(name, table, comments, mapping);
    }
    read_general(name, text, delimiter, mapping)
}

/// [`read_run`] of a text it owns and frees as soon as it can: a large
/// plain file's text goes once both its halves are read, before they are
/// joined, so the text and the whole run's columns are never held at once
/// (the peak memory of reading a file of short rows; bench/README.md, item 26).
pub fn read_run_owned(name: &str, text: Vec<u8>, mapping: &ColumnMapping) -> Result<Run> {
    let plain = {
        let bytes = checked_text(name, &text)?;
        let delimiter = sniff_delimiter(bytes);
        read_plain(bytes, delimiter, mapping)
            .ok()
            .filter(PlainParts::joins)
    };
    match plain {
        Some(parts) => {
            drop(text);
            let (table, comments) = parts.join().map_err(|NotPlain| {
                // `joins` said it would: not reached.
                Error::file(
                    ErrorKind::Syntax,
                    name,
                    "the file's two halves could not be joined; please report this file",
                )
            })?;
            run_of(name, table, comments, mapping)
        }
        None => {
            let bytes = checked_text(name, &text)?;
            read_general(name, bytes, sniff_delimiter(bytes), mapping)
        }
    }
}

/// The text of a run file without its byte-order mark, or why it is not one
/// (too large, empty, binary).
fn checked_text<'a>(name: &str, bytes: &'a [u8]) -> Result<&'a [u8]> {
    check_file_size(name, bytes.len() as u64)?;
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(Error::file(
            ErrorKind::Empty,
            name,
            "the file is empty; expected one row per revolution (e.g. \"period_s,count\")",
        ));
    }
    if looks_binary(bytes) {
        if let Some((line, byte)) = stray_control_byte(bytes) {
            return Err(Error::at_line(
                ErrorKind::NotText,
                name,
                line,
                format!(
                    "this is not a text file: line {line} holds the control character 0x{byte:02X}{}, which text does not; expected a CSV run with one row per revolution (remove the character from the line)",
                    match byte {
                        0 => " (NUL)",
                        7 => " (BEL)",
                        8 => " (backspace)",
                        0x1b => " (escape)",
                        _ => "",
                    }
                ),
            ));
        }
        return Err(Error::file(ErrorKind::NotText,
            name,
            "this is not a text file (it contains binary data); expected a CSV run with one row per revolution",
        ));
    }
    if looks_json(bytes) {
        return Err(Error::file(ErrorKind::Syntax,
            name,
            "this is a JSON document (a saved model, a report or a campaign manifest?), not a run; expected a CSV run with one row per revolution (e.g. \"period_s,count\")",
        ));
    }
    Ok(bytes)
}

/// Whether `bytes` are one JSON object or array (a file of rlg-sfc's own
/// given where a run belongs).
fn looks_json(bytes: &[u8]) -> bool {
    let first = bytes.iter().find(|b| !b.is_ascii_whitespace());
    matches!(first, Some(b'{' | b'['))
        && serde_json::from_slice::<serde::de::IgnoredAny>(bytes).is_ok()
}

/// The run of a table the fast reader read.
fn run_of(
    name: &str,
    table: Table,
    comments: FileComments,
    mapping: &ColumnMapping,
) -> Result<Run> {
    let mut run = assign_columns(name, table, mapping)?;
    comments.fill(&mut run);
    Ok(run)
}

/// The general reader (the `csv` crate), which also writes every message.
fn read_general(
    name: &str,
    bytes: &[u8],
    delimiter: Delimiter,
    mapping: &ColumnMapping,
) -> Result<Run> {
    check_line_sizes(name, bytes, delimiter)?;
    let comments = find_comments(name, bytes)?;
    let table = parse_table(name, bytes, delimiter, mapping)?;
    let mut run = assign_columns(name, table, mapping)?;
    comments.fill(&mut run);
    Ok(run)
}

/// A plain file read by the fast reader, in one part or two not yet joined.
struct PlainParts {
    table: PlainTable,
    rest: Option<PlainTable>,
    ends_with_newline: bool,
}

impl PlainParts {
    /// Whether [`PlainParts::join`] gives the table (it gives `NotPlain`
    /// only when this is false).
    fn joins(&self) -> bool {
        self.table.takes(self.rest.as_ref())
    }

    /// The whole table and its comment lines.
    fn join(self) -> std::result::Result<(Table, FileComments), NotPlain> {
        let mut table = self.table;
        if let Some(rest) = self.rest {
            table.append(rest)?;
        }
        let comments = table.comments();
        Ok((table.finish(self.ends_with_newline)?, comments))
    }
}

/// All of `bytes` through the fast reader; a large file in two halves at
/// once (see [`crate::parallel`]).
fn read_plain(
    bytes: &[u8],
    delimiter: Delimiter,
    mapping: &ColumnMapping,
) -> std::result::Result<PlainParts, NotPlain> {
    read_plain_parts(bytes, delimiter, mapping, 4 << 20)
}

/// [`read_plain`], in two parts from `two_parts_bytes` on.
fn read_plain_parts(
    bytes: &[u8],
    delimiter: Delimiter,
    mapping: &ColumnMapping,
    two_parts_bytes: usize,
) -> std::result::Result<PlainParts, NotPlain> {
    let mut table = PlainTable::new(delimiter, bytes.len(), mapping);
    let middle = bytes.len() / 2;
    let cut = memchr::memchr(b'\n', &bytes[middle..]).map_or(bytes.len(), |e| middle + e + 1);
    // The second part stores every column until it is joined: a wide file
    // (which stores only some) is read in one part.
    let wide = || {
        let next = &bytes[cut..];
        let line = &next[..memchr::memchr(b'\n', next).unwrap_or(next.len())];
        line.split(|&b| b == delimiter.byte())
            .filter(|f| delimiter != Delimiter::Spaces || !f.trim_ascii().is_empty())
            .count()
            > INFERRED_COLUMNS
    };
    let rest = if bytes.len() < two_parts_bytes || wide() {
        read_lines(&mut table, bytes, 1)?;
        None
    } else {
        let (first, second) = bytes.split_at(cut);
        let (head, rest) = crate::parallel::join(
            || read_lines(&mut table, first, 1),
            || {
                let mut rest = PlainTable::continuation(delimiter, second.len());
                let line = 1 + memchr::memchr_iter(b'\n', first).count() as u64;
                read_lines(&mut rest, second, line).map(|()| rest)
            },
        );
        head?;
        Some(rest?)
    };
    Ok(PlainParts {
        table,
        rest,
        ends_with_newline: bytes.ends_with(b"\n"),
    })
}

/// Feeds the lines of `bytes`, the first at 1-based `line`, to `table`.
fn read_lines(
    table: &mut PlainTable,
    bytes: &[u8],
    mut line: u64,
) -> std::result::Result<(), NotPlain> {
    let mut rest = bytes;
    while let Some(end) = memchr::memchr(b'\n', rest) {
        table.feed_line(&rest[..end], line)?;
        rest = &rest[end + 1..];
        line += 1;
    }
    if !rest.is_empty() {
        table.feed_line(rest, line)?;
    }
    Ok(())
}

/// Reads a run from its file in chunks, as they arrive (the page's file
/// stream, the command line's reads), without holding the whole file.
///
/// Only plain numeric files are read this way (see [`plain`]): when
/// [`RunReader::finish`] returns `None`, or [`RunReader::gave_up`] is true,
/// read the whole file with [`read_run`], which also reports every error
/// with its line. Both give the same run for the same bytes.
pub struct RunReader {
    name: String,
    mapping: ColumnMapping,
    size_hint_bytes: usize,
    bytes_seen: u64,
    /// The start of the file, until the delimiter is known.
    head: Vec<u8>,
    /// An incomplete line carried over to the next chunk.
    carry: Vec<u8>,
    table: Option<PlainTable>,
    next_line: u64,
    gave_up: bool,
}

/// Bytes the reader collects before choosing the delimiter, unless the
/// file ends sooner (20 data lines are needed, see `sniff_delimiter`).
const HEAD_BYTES: usize = 64 * 1024;

impl RunReader {
    /// A reader for the file `name` of about `size_hint_bytes` (0 if unknown).
    pub fn new(name: &str, mapping: &ColumnMapping, size_hint_bytes: u64) -> RunReader {
        RunReader {
            name: name.to_string(),
            mapping: mapping.clone(),
            size_hint_bytes: size_hint_bytes.min(MAX_FILE_BYTES) as usize,
            bytes_seen: 0,
            head: Vec::new(),
            carry: Vec::new(),
            table: None,
            next_line: 1,
            gave_up: false,
        }
    }

    /// True once the file is known not to be plain: stop reading in chunks
    /// and give the whole file to [`read_run`].
    pub fn gave_up(&self) -> bool {
        self.gave_up
    }

    /// Reads the next chunk of the file.
    pub fn push(&mut self, chunk: &[u8]) {
        if self.gave_up {
            return;
        }
        self.bytes_seen += chunk.len() as u64;
        if self.bytes_seen > MAX_FILE_BYTES {
            return self.give_up();
        }
        if self.table.is_none() {
            self.head.extend_from_slice(chunk);
            if self.head.len() >= HEAD_BYTES {
                self.start(false);
            }
            return;
        }
        self.feed(chunk);
    }

    /// The run, or `None` when the file must be read whole with [`read_run`].
    pub fn finish(mut self) -> Option<Result<Run>> {
        if self.table.is_none() && !self.gave_up {
            self.start(true);
        }
        if self.gave_up {
            return None;
        }
        let mut table = self.table.take()?;
        let ends_with_newline = self.carry.is_empty();
        if !self.carry.is_empty() {
            table.feed_line(&self.carry, self.next_line).ok()?;
        }
        let comments = table.comments();
        let table = table.finish(ends_with_newline).ok()?;
        Some(
            assign_columns(&self.name, table, &self.mapping).map(|mut run| {
                comments.fill(&mut run);
                run
            }),
        )
    }

    fn give_up(&mut self) {
        self.gave_up = true;
        self.table = None;
        self.head = Vec::new();
        self.carry = Vec::new();
    }

    /// Chooses the delimiter from the head and reads it; `at_end` when the
    /// head is the whole file.
    fn start(&mut self, at_end: bool) {
        let head = std::mem::take(&mut self.head);
        let text = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&head);
        // Errors (empty, binary) are the general reader's to describe.
        if text.iter().all(|b| b.is_ascii_whitespace()) || looks_binary(text) {
            return self.give_up();
        }
        // The delimiter from complete lines only, as in the whole file.
        let complete = if at_end {
            text
        } else {
            &text[..memchr::memrchr(b'\n', text).map_or(0, |e| e + 1)]
        };
        if !at_end && sample_lines(complete).count() < 20 {
            if head.len() > 16 * HEAD_BYTES {
                return self.give_up();
            }
            self.head = head;
            return;
        }
        self.table = Some(PlainTable::new(
            sniff_delimiter(complete),
            self.size_hint_bytes,
            &self.mapping,
        ));
        let text = text.to_vec();
        self.feed(&text);
    }

    /// Reads the complete lines of `chunk`, keeping an incomplete last line.
    fn feed(&mut self, chunk: &[u8]) {
        let Some(table) = self.table.as_mut() else {
            return;
        };
        let mut rest = chunk;
        if !self.carry.is_empty() {
            match memchr::memchr(b'\n', rest) {
                Some(end) => {
                    self.carry.extend_from_slice(&rest[..end]);
                    rest = &rest[end + 1..];
                    let line = std::mem::take(&mut self.carry);
                    if table.feed_line(&line, self.next_line).is_err() {
                        return self.give_up();
                    }
                    self.next_line += 1;
                }
                None => {
                    self.carry.extend_from_slice(rest);
                    return;
                }
            }
        }
        while let Some(end) = memchr::memchr(b'\n', rest) {
            if table.feed_line(&rest[..end], self.next_line).is_err() {
                return self.give_up();
            }
            rest = &rest[end + 1..];
            self.next_line += 1;
        }
        self.carry.extend_from_slice(rest);
    }
}

pub(crate) fn looks_binary(bytes: &[u8]) -> bool {
    let head = &bytes[..bytes.len().min(8192)];
    head.iter()
        .any(|&b| b == 0 || (b < 0x20 && !matches!(b, b'\t' | b'\n' | b'\r' | 0x0c)))
}

/// The line and byte of the first control character of a text file that
/// holds a few (at most [`STRAY_CONTROL_BYTES`] in the head
/// [`looks_binary`] reads, on lines of text): a BEL or NUL typed or pasted
/// into a line, not binary data.
fn stray_control_byte(bytes: &[u8]) -> Option<(u64, u8)> {
    let head = &bytes[..bytes.len().min(8192)];
    let control = |b: u8| b == 0 || (b < 0x20 && !matches!(b, b'\t' | b'\n' | b'\r' | 0x0c));
    if head.iter().filter(|&&b| control(b)).count() > STRAY_CONTROL_BYTES
        || std::str::from_utf8(head).is_err()
            && head.iter().filter(|&&b| b >= 0x80).count() > head.len() / 4
    {
        return None;
    }
    let at = head.iter().position(|&b| control(b))?;
    let line = memchr::memchr_iter(b'\n', &head[..at]).count() as u64 + 1;
    Some((line, head[at]))
}

/// Most control characters a text file may hold for [`stray_control_byte`].
const STRAY_CONTROL_BYTES: usize = 3;

/// The settings a file gives in its comment lines: the first `# kn = …`,
/// the first `# latitude = …` and the first line of each campaign key (a
/// later line of a key that disagrees is kept for a note).
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct FileComments {
    /// K_n (pulse/arcsec).
    pub kn: FirstValue,
    /// Latitude of the test site (deg).
    pub latitude: FirstValue,
    /// The first line of each campaign key (`# direction`, `# rate_deg_s`,
    /// `# serial`, …): (field, line, value as written).
    pub meta: Vec<(MetaField, u64, String)>,
    /// A later line of a campaign key with another value: (field, line,
    /// value), at most one per field.
    pub meta_conflicts: Vec<(MetaField, u64, String)>,
}

/// The first value of a numeric comment key, its line, and the first later
/// line with another value (kept for a note).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct FirstValue {
    pub value: Option<f64>,
    pub line: u64,
    pub conflict: Option<(u64, f64)>,
}

impl FirstValue {
    /// A later line's value: noted when it differs from the first.
    fn later(&mut self, value: f64, line: u64) {
        if self.value.is_some_and(|first| first != value) && self.conflict.is_none() {
            self.conflict = Some((line, value));
        }
    }

    /// The first of the two, `other` read after `self`.
    fn or(self, other: FirstValue) -> FirstValue {
        let other_disagrees = match (self.value, other.value) {
            (Some(a), Some(b)) if a != b => Some((other.line, b)),
            _ => None,
        };
        FirstValue {
            value: self.value.or(other.value),
            line: if self.value.is_some() {
                self.line
            } else {
                other.line
            },
            conflict: self.conflict.or(other_disagrees).or(other.conflict),
        }
    }
}

impl FileComments {
    /// Reads one comment line (`raw`, at 1-based `line`): a K_n line
    /// (`# kn = 2.1442501069`, `# K_n: …`, `# Kn=…`) or a latitude line
    /// (`# latitude = 28.2`, `# lat: …`, `# latitude_deg = …`), unless that
    /// key was already given; other comments are skipped.
    pub(crate) fn read_line(&mut self, name: &str, raw: &[u8], line: u64) -> Result<()> {
        let Some((key, value)) = comment_key_value(raw) else {
            return Ok(());
        };
        if let Some(field) = comment_field(&key, &value) {
            self.read_meta(field, &value, line);
            return Ok(());
        }
        // The unit a key gives: `kn (pulse/arcsec)`, `latitude [deg]`,
        // `latitude_deg` (keys come without `_` and spaces).
        let key_unit = |stem: &str| -> Option<String> {
            let rest = key.strip_prefix(stem)?;
            if rest.is_empty() {
                return Some(String::new());
            }
            if rest == "deg" {
                return Some("deg".to_string());
            }
            let inner = rest
                .strip_prefix('(')
                .and_then(|r| r.strip_suffix(')'))
                .or_else(|| rest.strip_prefix('[').and_then(|r| r.strip_suffix(']')))?;
            Some(inner.to_string())
        };
        if let Some(unit) = key_unit("kn") {
            let kn = values::kn_pulse_per_arcsec(&value, &unit);
            if self.kn.value.is_some() {
                if let Some(kn) = kn {
                    self.kn.later(kn, line);
                }
                return Ok(());
            }
            match kn {
                Some(kn) if crate::settings::check_kn(kn).is_ok() => {
                    self.kn = FirstValue {
                        value: Some(kn),
                        line,
                        conflict: None,
                    };
                }
                _ => {
                    return Err(Error::at_value(
                        ErrorKind::Value,
                        name,
                        line,
                        "# kn",
                        &value,
                        values::KN_FORMS,
                    ))
                }
            }
        } else if let Some(unit) = key_unit("latitude").or_else(|| key_unit("lat")) {
            let latitude = values::latitude_deg(&value, &unit);
            if self.latitude.value.is_some() {
                if let Some(v) = latitude {
                    self.latitude.later(v, line);
                }
                return Ok(());
            }
            match latitude {
                Some(v) if crate::settings::check_latitude(v).is_ok() => {
                    self.latitude = FirstValue {
                        value: Some(v),
                        line,
                        conflict: None,
                    };
                }
                _ => {
                    return Err(Error::at_value(
                        ErrorKind::Value,
                        name,
                        line,
                        "# latitude",
                        &value,
                        values::LATITUDE_FORMS,
                    ))
                }
            }
        }
        Ok(())
    }

    /// A campaign key's line (`# direction = ccw`): the first of each key
    /// is kept, a later one with another value noted.
    fn read_meta(&mut self, field: MetaField, value: &str, line: u64) {
        let value = value.trim();
        if value.is_empty() {
            return;
        }
        match self.meta.iter().find(|(f, _, _)| *f == field) {
            None => self.meta.push((field, line, value.to_string())),
            Some((_, _, first)) => {
                if !field.same_value(first, value)
                    && !self.meta_conflicts.iter().any(|(f, _, _)| *f == field)
                {
                    self.meta_conflicts.push((field, line, value.to_string()));
                }
            }
        }
    }

    /// The first of each key in `other` that this one lacks.
    pub(crate) fn or(self, other: FileComments) -> FileComments {
        let mut merged = FileComments {
            kn: self.kn.or(other.kn),
            latitude: self.latitude.or(other.latitude),
            meta: self.meta,
            meta_conflicts: self.meta_conflicts,
        };
        for (field, line, value) in other.meta.iter().chain(&other.meta_conflicts) {
            merged.read_meta(*field, value, *line);
        }
        merged
    }

    /// Puts these settings into the run read from the same file, with a
    /// note for each key whose lines disagree; the `# direction` and
    /// `# rate_deg_s` lines the run contradicts go into
    /// [`Run::comment_errors`] (the pipeline refuses the run with them).
    fn fill(self, run: &mut Run) {
        run.kn_from_file = self.kn.value;
        run.latitude_from_file = self.latitude.value;
        if let (Some(kn), Some((line, other))) = (self.kn.value, self.kn.conflict) {
            run.notes.push(format!(
                "the file's K_n lines disagree: line {} gives {} pulse/arcsec, line {line} {}; the first is used where K_n comes from the file",
                self.kn.line,
                crate::format::given(kn),
                crate::format::given(other)
            ));
        }
        if let (Some(lat), Some((line, other))) = (self.latitude.value, self.latitude.conflict) {
            run.notes.push(format!(
                "the file's latitude lines disagree: line {} gives {}°, line {line} {}°; the first is used where the latitude comes from the file (two files appended?)",
                self.latitude.line,
                crate::format::given(lat),
                crate::format::given(other)
            ));
        }
        for (field, line, other) in &self.meta_conflicts {
            if let Some((_, first_line, first)) = self.meta.iter().find(|(f, _, _)| f == field) {
                run.notes.push(format!(
                    "the file's {} lines disagree: line {first_line} gives {first}, line {line} {other}; the first is used (two files appended?)",
                    field.comment_key()
                ));
            }
        }
        run.comment_errors = self
            .meta
            .iter()
            .filter_map(|(field, line, value)| {
                check_comment(run, *field, *line, value)
                    .err()
                    .map(|e| (*field, e))
            })
            .collect();
    }
}

/// Whether `note` (one of [`Run::notes`]) is one of the file's comment
/// lines disagreeing with each other (two `# kn`, `# latitude` or campaign
/// key lines with different values), as [`FileComments`] writes them: the
/// campaign carries these into its runs.
pub fn is_comment_conflict_note(note: &str) -> bool {
    note.starts_with("the file's ") && note.contains(" lines disagree: line ")
}

/// The campaign field a key names (comment line or manifest column), keys
/// lower-cased without `_`, `-` and spaces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MetaField {
    Serial,
    Direction,
    RateDegS,
    SoakC,
    TurnOn,
}

impl MetaField {
    /// The comment key as the docs write it.
    pub(crate) fn comment_key(self) -> &'static str {
        match self {
            MetaField::Serial => "# serial",
            MetaField::Direction => "# direction",
            MetaField::RateDegS => "# rate_deg_s",
            MetaField::SoakC => "# soak_c",
            MetaField::TurnOn => "# turn_on",
        }
    }
}

impl MetaField {
    /// Whether two values of this key say the same (`20` and `20.0`, `cw`
    /// and `clockwise`).
    fn same_value(self, a: &str, b: &str) -> bool {
        match self {
            MetaField::RateDegS | MetaField::SoakC => match (self.number(a), self.number(b)) {
                (Some(x), Some(y)) => x == y,
                _ => a.eq_ignore_ascii_case(b),
            },
            MetaField::Direction => {
                match (
                    crate::settings::Direction::from_text(a),
                    crate::settings::Direction::from_text(b),
                ) {
                    (Some(x), Some(y)) => x == y,
                    _ => a.eq_ignore_ascii_case(b),
                }
            }
            MetaField::Serial | MetaField::TurnOn => a.trim() == b.trim(),
        }
    }

    /// The number a `# rate_deg_s` (deg/s, above 0) or `# soak_c` (°C,
    /// −273.15 to 1000) value gives, read with its unit (`3.4907 rad/s`,
    /// `140 °F`); `None` for a value that does not read as one, or for a
    /// text key.
    pub(crate) fn number(self, value: &str) -> Option<f64> {
        match self {
            MetaField::RateDegS => values::rate_deg_s(value).filter(|v| v.is_finite() && *v > 0.0),
            MetaField::SoakC => values::temperature_c(value)
                .filter(|v| v.is_finite() && (-273.15..=1000.0).contains(v)),
            _ => None,
        }
    }

    /// What a value of this key may be, for messages.
    pub(crate) fn expected(self) -> &'static str {
        match self {
            MetaField::RateDegS => values::RATE_FORMS,
            MetaField::SoakC => values::SOAK_FORMS,
            MetaField::Direction => crate::settings::DIRECTION_WORDS,
            MetaField::Serial | MetaField::TurnOn => "a text",
        }
    }
}

/// A `# direction` or `# rate_deg_s` comment line against the run read
/// from the same file: its value must read, and agree with the sign of the
/// counts or the rate the periods measure (their median, which a stall or
/// a missed trigger does not move).
fn check_comment(run: &Run, field: MetaField, line: u64, value: &str) -> Result<()> {
    let error = |column: &str, expected: String| {
        Err(Error::at_value(
            ErrorKind::Value,
            &run.name,
            line,
            column,
            value,
            expected,
        ))
    };
    match field {
        MetaField::Direction => {
            let Some(d) = crate::settings::Direction::from_text(value) else {
                return error("# direction", crate::settings::DIRECTION_WORDS.to_string());
            };
            let counted = crate::settings::Direction::of_counts(run.counts_negated);
            if run.form != RunForm::TimeRate && d != counted {
                return error(
                    "# direction",
                    format!(
                        "a direction that matches the counts: {} disagrees with the sign of the counts, {} counts are a {} run (give the direction that matches the counts, or none: it is taken from their sign)",
                        d.name(),
                        if run.counts_negated { "negative" } else { "positive" },
                        counted.name()
                    ),
                );
            }
        }
        MetaField::RateDegS => {
            let Some(given) = field.number(value) else {
                return error("# rate_deg_s", values::RATE_FORMS.to_string());
            };
            let measured = 360.0 / median_of_mapped(&run.period_s, |v| v);
            if measured.is_finite() && (given / measured - 1.0).abs() > RATE_COMMENT_TOLERANCE {
                return error(
                    "# rate_deg_s",
                    format!(
                        "the turntable rate the periods measure, {} deg/s (within {}%): is the comment line for another file, or are the periods in another unit, or is a row more than one revolution?",
                        crate::format::sig(measured, 6),
                        RATE_COMMENT_TOLERANCE * 100.0
                    ),
                );
            }
        }
        _ => {}
    }
    Ok(())
}

/// Relative difference between a `# rate_deg_s` line and the rate the
/// periods measure above which the file is refused (as a campaign's).
pub const RATE_COMMENT_TOLERANCE: f64 = 0.01;

/// The campaign field a comment line (or a manifest's cell) gives, by its
/// key and value: [`meta_field_of`], except that `dir` is the direction
/// only when its value reads as one or is a word (`cww` is refused as a
/// direction): `# dir = /data/2026/run1` names a directory.
pub(crate) fn comment_field(key: &str, value: &str) -> Option<MetaField> {
    let field = meta_field_of(key)?;
    if key == "dir"
        && crate::settings::Direction::from_text(value).is_none()
        && !value
            .trim()
            .chars()
            .all(|c| c.is_alphabetic() || c == '-' || c == ' ')
    {
        return None;
    }
    Some(field)
}

pub(crate) fn meta_field_of(key: &str) -> Option<MetaField> {
    let key = key.replace('-', "");
    match key.as_str() {
        "serial" | "gyroserial" | "serialnumber" | "gyro" | "sn" => Some(MetaField::Serial),
        "direction" | "dir" | "sense" => Some(MetaField::Direction),
        "ratedegs" | "ratedeg/s" | "rate(deg/s)" | "rate(°/s)" | "turntableratedegs"
        | "tableratedegs" | "turntablerate" | "tablerate" => Some(MetaField::RateDegS),
        "soakc" | "soak" | "soak(c)" | "soak(°c)" | "soaktemperaturec" | "temperaturec"
        | "soaktempc" | "soaktemperature" | "soaktemp" => Some(MetaField::SoakC),
        "turnon" | "turnonid" | "poweron" => Some(MetaField::TurnOn),
        _ => None,
    }
}

/// A comment line's key and value: `# Soak_C = 60 °C` → (`"soakc"`,
/// `"60 °C"`), the key lower-cased without `_` and spaces, the value
/// trimmed; `None` for a line that is not a `# key = value` (or
/// `# key: value`) comment.
pub fn comment_key_value(raw: &[u8]) -> Option<(String, String)> {
    let text = decode_text(raw);
    let comment = text.trim_start().strip_prefix('#')?.trim();
    let pos = comment.find(['=', ':'])?;
    let key = comment[..pos].trim().to_lowercase().replace(['_', ' '], "");
    Some((key, comment[pos + 1..].trim().to_string()))
}

/// Finds the comment-line settings ([`FileComments`]) of a file.
fn find_comments(name: &str, bytes: &[u8]) -> Result<FileComments> {
    let mut comments = FileComments::default();
    for (index, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        if raw.trim_ascii_start().first() != Some(&b'#') {
            continue;
        }
        comments.read_line(name, raw, index as u64 + 1)?;
    }
    Ok(comments)
}

/// K_n from the first `# kn = …` comment line of a file.
#[cfg(test)]
fn find_kn_comment(name: &str, bytes: &[u8]) -> Result<Option<f64>> {
    find_comments(name, bytes).map(|c| c.kn.value)
}

/// Text of a line: UTF-8 when it is, otherwise Latin-1.
fn decode_text(raw: &[u8]) -> String {
    match std::str::from_utf8(raw) {
        Ok(s) => s.trim_end_matches('\r').to_string(),
        Err(_) => raw
            .iter()
            .map(|&b| b as char)
            .collect::<String>()
            .trim_end_matches('\r')
            .to_string(),
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Delimiter {
    Comma,
    Semicolon,
    Tab,
    Spaces,
}

impl Delimiter {
    fn describe(self) -> &'static str {
        match self {
            Delimiter::Comma => "\",\"",
            Delimiter::Semicolon => "\";\"",
            Delimiter::Tab => "tab",
            Delimiter::Spaces => "spaces",
        }
    }

    fn byte(self) -> u8 {
        match self {
            Delimiter::Comma => b',',
            Delimiter::Semicolon => b';',
            Delimiter::Tab => b'\t',
            Delimiter::Spaces => b' ',
        }
    }
}

/// The first 20 data lines (not blank, not comments), as the delimiter is
/// chosen from them.
fn sample_lines(bytes: &[u8]) -> impl Iterator<Item = &[u8]> {
    bytes
        .split(|&b| b == b'\n')
        .filter(|l| {
            let t = l.trim_ascii();
            !t.is_empty() && !t.starts_with(b"#")
        })
        .take(20)
}

/// Picks the delimiter from the first data lines: the one of `,` `;` tab
/// that every sampled line has; otherwise runs of spaces.
fn sniff_delimiter(bytes: &[u8]) -> Delimiter {
    let sample: Vec<&[u8]> = sample_lines(bytes).collect();
    // The delimiter of most sampled lines, so that one ragged or foreign line
    // among the first 20 is reported at its own line instead of turning the
    // whole file into one column.
    let in_most = |c: u8| {
        !sample.is_empty() && 2 * sample.iter().filter(|l| l.contains(&c)).count() > sample.len()
    };
    if in_most(b';') {
        Delimiter::Semicolon
    } else if in_most(b'\t') {
        Delimiter::Tab
    } else if in_most(b',') {
        Delimiter::Comma
    } else {
        Delimiter::Spaces
    }
}

/// Parses a number as labs write it: `1.48`, `1,48` (semicolon files), `1e-3`.
fn parse_number(field: &str, delimiter: Delimiter) -> Option<f64> {
    let f = field.trim().trim_matches('"').trim();
    let parsed = f.parse::<f64>().ok().or_else(|| {
        if delimiter == Delimiter::Semicolon && f.matches(',').count() == 1 {
            f.replace(',', ".").parse::<f64>().ok()
        } else {
            None
        }
    });
    // "nan", "inf" parse in Rust; they are never valid data.
    parsed
}

fn parse_table(
    name: &str,
    bytes: &[u8],
    delimiter: Delimiter,
    mapping: &ColumnMapping,
) -> Result<Table> {
    let mut table = TableBuilder::new(name, delimiter, mapping);
    let mut record = csv::ByteRecord::new();
    let mut field_ranges: Vec<std::ops::Range<usize>> = Vec::new();
    // One csv reader for the whole file; line numbers are counted from the
    // record's byte offset, because csv's Position::line is wrong for CRLF
    // input and for the first record after a blank or comment line
    // (rust-csv #395, #208).
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(delimiter.byte())
        .has_headers(false)
        .flexible(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let mut lines_seen = LineCounter::new(bytes);
    loop {
        match reader.read_byte_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => {
                let byte = e.position().map(|p| p.byte()).unwrap_or(0);
                let line = lines_seen.line_of_record(byte as usize);
                return Err(Error::at_line(
                    ErrorKind::Syntax,
                    name,
                    line,
                    format!("unreadable CSV ({e})"),
                ));
            }
        }
        let byte = record.position().map(|p| p.byte()).unwrap_or(0);
        let line = lines_seen.line_of_record(byte as usize);
        // Fields as bytes: text is decoded only for headers and messages, so
        // a million-row file costs no allocation per field.
        field_ranges.clear();
        field_ranges.extend(
            (0..record.len())
                .filter_map(|i| record.range(i))
                .filter(|r| delimiter != Delimiter::Spaces || !r.is_empty()),
        );
        let fields = FieldList {
            all: record.as_slice(),
            ranges: &field_ranges,
        };
        table.record(line, &fields)?;
    }
    table.finish(bytes.ends_with(b"\n"))
}

/// The table as it is read, record by record.
struct TableBuilder<'a> {
    name: &'a str,
    delimiter: Delimiter,
    mapping: &'a ColumnMapping,
    headers: Option<Vec<String>>,
    columns: Vec<Vec<f64>>,
    /// Which columns are stored (`stored_columns`).
    stored: Vec<bool>,
    /// Temperature columns (by their header): their unreadable cells are gaps.
    soft: Vec<bool>,
    lines: RowLines,
    notes: Vec<String>,
    /// The record's fields as numbers.
    numbers: Vec<Option<f64>>,
    width: usize,
    first_data_line: u64,
    /// A bad row, an error only when another row follows it (a bad last
    /// row without an end of line is a truncated write).
    pending_bad: Option<Error>,
}

impl<'a> TableBuilder<'a> {
    fn new(name: &'a str, delimiter: Delimiter, mapping: &'a ColumnMapping) -> Self {
        TableBuilder {
            name,
            delimiter,
            mapping,
            headers: None,
            columns: Vec::new(),
            stored: Vec::new(),
            soft: Vec::new(),
            lines: RowLines::new(),
            notes: Vec::new(),
            numbers: Vec::new(),
            width: 0,
            first_data_line: 0,
            pending_bad: None,
        }
    }

    /// One record of the file at `line`: skipped (blank, Excel's "sep="
    /// line), the header, or a row, stored or held as bad.
    fn record(&mut self, line: u64, fields: &FieldList<'_>) -> Result<()> {
        if fields.iter().all(|f| f.is_empty()) {
            return Ok(());
        }
        let before_data = self.headers.is_none() && self.columns.is_empty();
        // Excel's "sep=," first line names the delimiter; it is no header.
        if before_data && is_excel_sep_line(fields) {
            self.notes
                .push(format!("line {line}: Excel's \"sep=\" line, skipped"));
            return Ok(());
        }
        if let Some(err) = self.pending_bad.take() {
            return Err(err);
        }
        let delimiter = self.delimiter;
        self.numbers.clear();
        self.numbers.extend(fields.iter().map(|f| {
            std::str::from_utf8(f)
                .ok()
                .and_then(|t| parse_number(t, delimiter))
        }));
        if before_data && self.header_or_first_row(line, fields) {
            return Ok(());
        }
        if self.columns.is_empty() {
            self.start_after_header(line);
        }
        self.pending_bad = if fields.len() != self.width {
            Some(self.width_error(line, fields))
        } else {
            self.bad_value(line, fields)
        };
        if self.pending_bad.is_none() {
            store_row(&mut self.columns, &self.numbers, &self.stored, |n| {
                n.unwrap_or(f64::NAN)
            });
            self.lines.push(line);
        }
        Ok(())
    }

    /// The first record: the header when a named field is not a number
    /// (returns `true`), else the first row of a file without one, whose
    /// columns start here.
    fn header_or_first_row(&mut self, line: u64, fields: &FieldList<'_>) -> bool {
        // An empty last field on every line is a trailing delimiter.
        let trailing_empty = fields.len() > 1
            && fields
                .iter()
                .last()
                .is_some_and(|f| f.trim_ascii().is_empty());
        let named = self.numbers.len() - usize::from(trailing_empty);
        self.width = fields.len();
        if self.numbers[..named].iter().any(|n| n.is_none()) {
            self.headers = Some(fields.iter().map(decode_text).collect());
            return true;
        }
        let width = self.width;
        self.columns = vec![Vec::new(); width];
        self.stored = stored_columns(None, width, self.mapping);
        if trailing_empty && !self.mapping.chooses(width) {
            self.stored[width - 1] = false;
        }
        self.first_data_line = line;
        false
    }

    /// The columns of a file with a header, at its first row: which are
    /// stored, and which are temperatures (read softly).
    fn start_after_header(&mut self, line: u64) {
        let (width, mapping) = (self.width, self.mapping);
        self.columns = vec![Vec::new(); width];
        self.stored = stored_columns(self.headers.as_deref(), width, mapping);
        let roles = self.headers.as_deref().map(header_roles);
        self.soft = (0..width)
            .map(|k| {
                let by_header = roles
                    .as_ref()
                    .is_some_and(|r| matches!(r.get(k), Some(Some((ColumnRole::Temperature, _)))));
                mapping.temperature == Some(k + 1) || (by_header && !mapping.chooses(k + 1))
            })
            .collect();
        self.first_data_line = line;
    }

    /// A row with another number of fields than the header (or the first
    /// row), naming a delimiter it seems to be written with.
    fn width_error(&self, line: u64, fields: &FieldList<'_>) -> Error {
        let (width, delimiter) = (self.width, self.delimiter);
        let what = match &self.headers {
            Some(_) => "the header".to_string(),
            None => format!("line {}", self.first_data_line),
        };
        let foreign = [(';', "semicolons"), ('\t', "tabs"), (',', "commas")]
            .into_iter()
            .filter(|(c, _)| *c as u8 != delimiter.byte())
            // Decimal commas are normal in semicolon files.
            .filter(|(c, _)| !(*c == ',' && delimiter == Delimiter::Semicolon))
            .find(|(c, _)| fields.iter().any(|f| f.contains(&(*c as u8))))
            .map(|(_, what)| format!("; this line is written with {what}"))
            .unwrap_or_default();
        Error::at_line(
            ErrorKind::Syntax,
            self.name,
            line,
            format!(
                "{} field{}; expected {width} fields as in {what} (delimiter {}){foreign}",
                fields.len(),
                if fields.len() == 1 { "" } else { "s" },
                delimiter.describe()
            ),
        )
    }

    /// The first field of a stored column that is not a finite number,
    /// as an error naming it.
    fn bad_value(&self, line: u64, fields: &FieldList<'_>) -> Option<Error> {
        for (k, (field, number)) in fields.iter().zip(&self.numbers).enumerate() {
            match number {
                Some(v) if v.is_finite() => {}
                // A column that is not read (no role, not mapped) may hold
                // anything: a date, a status word, nothing.
                _ if !self.stored.get(k).copied().unwrap_or(true) => {}
                // A temperature cell that is empty or not a number is a
                // gap in that column (dropped with a note after reading),
                // not a reason to refuse the run.
                _ if self.soft.get(k).copied().unwrap_or(false) => {}
                _ => {
                    let column = column_label(&self.headers, k);
                    let text = decode_text(field);
                    return Some(Error::at_value(
                        ErrorKind::Value,
                        self.name,
                        line,
                        &column,
                        &text,
                        number_expected(&text, self.headers.as_deref(), self.delimiter),
                    ));
                }
            }
        }
        None
    }

    /// The table read: a bad last row is an error when the file ends with
    /// an end of line, else a truncated write, left out with a note.
    fn finish(mut self, ends_with_newline: bool) -> Result<Table> {
        if let Some(err) = self.pending_bad {
            if ends_with_newline {
                return Err(err);
            }
            self.notes.push(format!(
                "line {} looks truncated (no end of line) and was ignored: {}",
                err.line.unwrap_or(0),
                err.expected
            ));
        } else if !ends_with_newline && drop_truncated_last_row(&mut self.columns, &mut self.lines)
        {
            self.notes.push(truncated_last_row_note(&self.lines));
        }
        if self.lines.is_empty() {
            let expected = if self.headers.is_some() {
                "the file has a header but no data rows; expected one row per revolution"
            } else {
                "the file has no data rows; expected one row per revolution"
            };
            return Err(Error::file(ErrorKind::Empty, self.name, expected));
        }
        Ok(Table {
            headers: self.headers,
            columns: self.columns,
            lines: self.lines,
            notes: self.notes,
        })
    }
}

/// Excel's first line `sep=,` (or `sep=;`, `sep=\t`): one field that starts
/// with `sep=`, the rest of the line empty.
fn is_excel_sep_line(fields: &FieldList<'_>) -> bool {
    let mut it = fields.iter();
    let first = it.next().map(<[u8]>::trim_ascii).unwrap_or(b"");
    first.len() <= 5
        && first.len() >= 4
        && first[..4].eq_ignore_ascii_case(b"sep=")
        && it.all(|f| f.trim_ascii().is_empty())
}

/// What a field that is not a number should have been, with the likeliest
/// reason when the text shows one: a date-time, the header again (two
/// files appended), a decimal comma outside a `;` file.
fn number_expected(text: &str, headers: Option<&[String]>, delimiter: Delimiter) -> String {
    let t = text.trim();
    let bytes = t.as_bytes();
    let date_like = bytes.len() >= 8
        && bytes[..4].iter().all(u8::is_ascii_digit)
        && matches!(bytes[4], b'-' | b'/' | b'.');
    let clock_like = t.split(':').count() >= 3
        && t.split(':')
            .all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_digit() || c == '.'));
    if date_like || clock_like {
        "a finite number (date-times and clock times are not read: write the time as seconds since the start, e.g. a column \"time_s\", or leave the column out)".to_string()
    } else if headers.is_some_and(|h| {
        h.iter()
            .any(|h| !h.trim().is_empty() && h.trim().eq_ignore_ascii_case(t))
    }) {
        "a finite number; this line repeats the header (two files appended? analyse them separately)".to_string()
    } else if delimiter != Delimiter::Semicolon
        && t.contains(',')
        && t.replacen(',', ".", 1).parse::<f64>().is_ok()
    {
        "a finite number with a decimal point (a decimal comma is read only in files separated by ';')".to_string()
    } else {
        "a finite number".to_string()
    }
}

/// The fields of one record as byte slices, without a per-row allocation.
struct FieldList<'a> {
    all: &'a [u8],
    ranges: &'a [std::ops::Range<usize>],
}

impl<'a> FieldList<'a> {
    fn len(&self) -> usize {
        self.ranges.len()
    }
    fn iter(&self) -> impl Iterator<Item = &'a [u8]> + '_ {
        self.ranges.iter().map(|r| &self.all[r.clone()])
    }
}

/// 1-based line numbers from byte offsets, advancing through the file once.
struct LineCounter<'a> {
    bytes: &'a [u8],
    position: usize,
    line: u64,
}

impl<'a> LineCounter<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        LineCounter {
            bytes,
            position: 0,
            line: 1,
        }
    }

    /// The line of the first data (not blank, not comment) line at or after
    /// `byte`. Offsets must not decrease between calls.
    fn line_of_record(&mut self, byte: usize) -> u64 {
        let target = byte.min(self.bytes.len());
        if target > self.position {
            self.line += self.bytes[self.position..target]
                .iter()
                .filter(|&&b| b == b'\n')
                .count() as u64;
            self.position = target;
        }
        // Skip blank and comment lines that the offset may still point at.
        loop {
            let rest = &self.bytes[self.position..];
            let end = rest.iter().position(|&b| b == b'\n');
            let text = &rest[..end.unwrap_or(rest.len())];
            let trimmed = text.trim_ascii();
            match end {
                Some(e) if trimmed.is_empty() || trimmed.starts_with(b"#") => {
                    self.position += e + 1;
                    self.line += 1;
                }
                _ => return self.line,
            }
        }
    }
}

/// A last row written half-way (e.g. `1.48,27791` for `1.48,2779123`) has a
/// value with fewer digits than every other row's; drop it.
fn drop_truncated_last_row(columns: &mut [Vec<f64>], lines: &mut RowLines) -> bool {
    let n = lines.len();
    if n < 3 {
        return false;
    }
    let truncated = columns.iter().filter(|c| !c.is_empty()).any(|c| {
        let last = c[n - 1].abs();
        let smallest_other = c[..n - 1]
            .iter()
            .map(|v| v.abs())
            .fold(f64::INFINITY, f64::min);
        let largest_other = c[..n - 1].iter().map(|v| v.abs()).fold(0.0, f64::max);
        // Integer-valued columns (counts) lose whole digits.
        let integer = c[..n - 1].iter().all(|v| v.fract() == 0.0);
        integer
            && smallest_other > 1000.0
            && last * 5.0 < smallest_other
            && largest_other < smallest_other * 2.0
    });
    if truncated {
        for c in columns.iter_mut() {
            c.pop();
        }
        lines.pop();
    }
    truncated
}

/// The note for a row dropped by [`drop_truncated_last_row`].
fn truncated_last_row_note(lines: &RowLines) -> String {
    format!(
        "the last line looks truncated (no end of line, a value shorter than in every other row) and was ignored (line {})",
        lines.last().map(|l| l + 1).unwrap_or(0)
    )
}

fn column_label(headers: &Option<Vec<String>>, k: usize) -> String {
    match headers.as_ref().and_then(|h| h.get(k)) {
        Some(h) if !h.trim().is_empty() => h.clone(),
        _ => format!("#{}", k + 1),
    }
}

/// Statistics of one headerless column used to infer its role.
struct ColumnShape {
    integer: bool,
    increasing: bool,
    step_one: bool,
    positive: bool,
    mean: f64,
    relative_spread: f64,
}

fn column_shape(values: &[f64]) -> ColumnShape {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    ColumnShape {
        integer: values.iter().all(|v| v.fract() == 0.0),
        increasing: values.len() > 1 && values.windows(2).all(|w| w[1] > w[0]),
        step_one: values.len() > 1 && values.windows(2).all(|w| w[1] - w[0] == 1.0),
        positive: values.iter().all(|&v| v > 0.0),
        mean,
        relative_spread: if mean != 0.0 {
            var.sqrt() / mean.abs()
        } else {
            f64::INFINITY
        },
    }
}

/// Infers roles of headerless columns: monotonic time stamps, integer-valued
/// counts, periods near a constant, an index 1, 2, 3, …; a remaining column
/// beside time stamps is a rate.
fn infer_roles(columns: &[Vec<f64>]) -> Vec<Option<ColumnRole>> {
    let shapes: Vec<ColumnShape> = columns.iter().map(|c| column_shape(c)).collect();
    let mut roles: Vec<Option<ColumnRole>> = shapes
        .iter()
        .zip(columns)
        .map(|(s, values)| {
            if values.is_empty() {
                // Not read (see `stored_columns`).
                None
            } else if s.integer && s.step_one {
                Some(ColumnRole::Index)
            } else if s.integer && s.positive && s.mean > 1000.0 && !s.increasing {
                Some(ColumnRole::Count)
            } else if s.increasing && s.positive {
                Some(ColumnRole::Time)
            } else if s.positive && !s.integer && s.relative_spread < 0.2 {
                Some(ColumnRole::Period)
            } else {
                None
            }
        })
        .collect();
    let has_count = roles.contains(&Some(ColumnRole::Count));
    let has_time = roles.contains(&Some(ColumnRole::Time));
    if !has_count && has_time {
        // time + rate: the first unassigned column (or a "period" that is really a slowly varying rate).
        if let Some(k) = (0..roles.len()).position(|k| roles[k].is_none() && !columns[k].is_empty())
        {
            roles[k] = Some(ColumnRole::Rate);
        } else if let Some(k) = roles.iter().position(|r| *r == Some(ColumnRole::Period)) {
            if roles
                .iter()
                .filter(|r| **r == Some(ColumnRole::Period))
                .count()
                == 1
            {
                roles[k] = Some(ColumnRole::Rate);
            }
        }
    }
    roles
}

/// Which column holds what, then the run those columns make: the roles
/// from the header (else inferred from the values), the column mapping
/// over them, the data columns and temperatures taken out of the table,
/// and the run's form from the data columns there are.
fn assign_columns(name: &str, table: Table, mapping: &ColumnMapping) -> Result<Run> {
    let Table {
        headers,
        mut columns,
        mut lines,
        mut notes,
    } = table;
    let mut roles = column_roles(&headers, &columns, &mut notes);
    apply_mapping(name, &headers, mapping, &mut roles, &mut notes)?;
    let find = |role| find_role(name, &headers, &roles, role);
    let found = [
        find(ColumnRole::Time)?,
        find(ColumnRole::Count)?,
        find(ColumnRole::Period)?,
        find(ColumnRole::Rate)?,
    ];
    let [time, count, period, rate] = found;
    // The columns are moved out of the table and scaled in place, not copied.
    let mut take = |found: Option<(usize, f64)>| found.map(|c| take_column(&mut columns, c));
    let data = DataColumns {
        time_s: take(time),
        count: take(count),
        period_s: take(period),
        rate_deg_h: take(rate),
    };
    let label = |found: Option<(usize, f64)>| column_label(&headers, found.unwrap_or_default().0);
    let labels = DataLabels {
        time: label(time),
        count: label(count),
        period: label(period),
        rate: label(rate),
    };
    let mut temperature =
        temperatures_of(name, &headers, &lines, &roles, &mut columns, &mut notes)?;
    let (header_line, described) = (header_line_of(&lines), describe_columns(&headers, &roles));
    // A rate column beside counts is not used (the rates come from the
    // counts): said, so that a rate column meant to be the data is not
    // silently passed over.
    let unused_rate = rate
        .filter(|_| data.count.is_some())
        .map(|(k, _)| column_label(&headers, k));
    let formed = form_of(
        name,
        data,
        &labels,
        &mut lines,
        &mut temperature,
        &mut notes,
    )
    .map_err(|e| e.unwrap_or_else(|| no_form_error(name, header_line, &described)))?;
    if let Some(column) = unused_rate {
        notes.push(format!(
            "column {column} (a rate) is not used: the rates come from the counts and periods"
        ));
    }
    if let Some(t) = temperature.as_mut() {
        check_temperatures(name, t, &lines, &mut notes)?;
    }
    if temperature.as_ref().is_some_and(|t| t.columns.is_empty()) {
        temperature = None;
    }
    if let Some(h) = &headers {
        note_ignored_columns(h, &roles, &mut notes);
    }
    Ok(Run {
        name: name.to_string(),
        form: formed.form,
        period_s: formed.period_s,
        count: formed.count,
        rate_deg_h: formed.rate_deg_h,
        file_time_s: formed.file_time_s,
        line: lines,
        kn_from_file: None,
        latitude_from_file: None,
        counts_negated: formed.counts_negated,
        temperature,
        notes,
        comment_errors: Vec::new(),
    })
}

/// The error of columns that make no run: `described` says what they are.
fn no_form_error(name: &str, header_line: u64, described: &str) -> Error {
    Error::at_line(ErrorKind::Columns,
        name,
        header_line,
        format!(
            "cannot tell what the columns hold ({described}); expected count + period, count + time, or time + rate (deg/h) columns, e.g. a header \"period_s,count\"; name them in a header or choose them with the column mapping options"
        ),
    )
}

/// The roles the header names, or (when it names none of the data
/// columns) the roles inferred from the values, with a note saying so.
fn column_roles(
    headers: &Option<Vec<String>>,
    columns: &[Vec<f64>],
    notes: &mut Vec<String>,
) -> Vec<Role> {
    let width = columns.len();
    let mut roles: Vec<Role> = vec![None; width];
    if let Some(h) = headers {
        for (k, role) in header_roles(h).into_iter().enumerate() {
            roles[k] = role;
        }
    }
    if named_by_header(&roles) {
        return roles;
    }
    let inferred = infer_roles(columns);
    let mut said = Vec::new();
    for (k, role) in inferred.iter().enumerate() {
        if matches!(roles[k], Some((ColumnRole::Temperature, _))) {
            continue;
        }
        if let Some(role) = role {
            roles[k] = Some((*role, 1.0));
            said.push(format!("column {} = {}", k + 1, role.label()));
        }
    }
    let reason = if headers.is_some() {
        "no header name was recognised"
    } else {
        "no header"
    };
    notes.push(format!(
        "{reason}; inferred from the values: {} (override with the column mapping options)",
        if said.is_empty() {
            "nothing".to_string()
        } else {
            said.join(", ")
        }
    ));
    if width > INFERRED_COLUMNS {
        let unread = columns[INFERRED_COLUMNS..]
            .iter()
            .filter(|c| c.is_empty())
            .count();
        if unread > 0 {
            notes.push(format!(
                "{unread} of columns {}–{width} not read: roles are inferred from the first {INFERRED_COLUMNS} columns (name the columns in a header or choose them with the column mapping options)",
                INFERRED_COLUMNS + 1
            ));
        }
    }
    roles
}

/// The column mapping over the roles: a mapped column takes its role from
/// any other column (with a note where it overrides its header's name).
/// Refused: one column for two roles, a column the file does not have.
fn apply_mapping(
    name: &str,
    headers: &Option<Vec<String>>,
    mapping: &ColumnMapping,
    roles: &mut [Role],
    notes: &mut Vec<String>,
) -> Result<()> {
    let width = roles.len();
    let mapped = [
        (ColumnRole::Time, mapping.time),
        (ColumnRole::Count, mapping.count),
        (ColumnRole::Period, mapping.period),
        (ColumnRole::Rate, mapping.rate),
        (ColumnRole::Temperature, mapping.temperature),
    ];
    for (i, (role, column)) in mapped.iter().enumerate() {
        if let Some((other, _)) = mapped[..i]
            .iter()
            .find(|(_, c)| column.is_some() && c == column)
        {
            return Err(Error::file(
                ErrorKind::Columns,
                name,
                format!(
                    "column {} was chosen for two roles, the {} and the {}; expected one column per role",
                    column.unwrap_or(0),
                    other.label(),
                    role.label()
                ),
            ));
        }
    }
    for (role, c) in mapped.into_iter().filter_map(|(role, c)| Some((role, c?))) {
        if c == 0 || c > width {
            return Err(Error::file(
                ErrorKind::Columns,
                name,
                format!(
                    "the {} column was set to {c}, but the file has columns 1 to {width}",
                    role.label()
                ),
            ));
        }
        for r in roles.iter_mut() {
            if matches!(r, Some((existing, _)) if *existing == role) {
                *r = None;
            }
        }
        if let Some((named, _)) =
            roles[c - 1].filter(|(named, _)| *named != role && *named != ColumnRole::Index)
        {
            notes.push(format!(
                "column {c} ({}) is read as the {} (column mapping), not as the {} its header names",
                column_label(headers, c - 1),
                role.label(),
                named.label()
            ));
        }
        roles[c - 1] = Some((role, 1.0));
    }
    Ok(())
}

/// The one column of `role` (with its unit factor), none, or an error
/// naming the columns that all claim it.
fn find_role(
    name: &str,
    headers: &Option<Vec<String>>,
    roles: &[Role],
    role: ColumnRole,
) -> Result<Option<(usize, f64)>> {
    let found: Vec<usize> = (0..roles.len())
        .filter(|&k| matches!(roles[k], Some((r, _)) if r == role))
        .collect();
    match found.len() {
        0 => Ok(None),
        1 => Ok(Some((found[0], roles[found[0]].map(|r| r.1).unwrap_or(1.0)))),
        _ => Err(Error::file(ErrorKind::Columns,
            name,
            format!(
                "columns {} all look like the {} column; choose one with the column mapping options",
                short_list(&found.iter().map(|k| column_label(headers, *k)).collect::<Vec<_>>(), ", "),
                role.label()
            ),
        )),
    }
}

/// Column `k` moved out of the table, scaled by `factor`.
fn take_column(columns: &mut [Vec<f64>], (k, factor): (usize, f64)) -> Vec<f64> {
    let mut values = std::mem::take(&mut columns[k]);
    if factor != 1.0 {
        values.iter_mut().for_each(|v| *v *= factor);
    }
    values
}

/// The temperature columns (in °C), taken out of the table. A column whose
/// header gives a unit that is not a temperature's is refused, not taken
/// for °C; one with empty or unreadable cells (a sensor dropout) is left
/// out with a note, and the run is analysed without it.
fn temperatures_of(
    name: &str,
    headers: &Option<Vec<String>>,
    lines: &RowLines,
    roles: &[Role],
    columns: &mut [Vec<f64>],
    notes: &mut Vec<String>,
) -> Result<Option<Temperatures>> {
    let temperature_columns: Vec<usize> = (0..roles.len())
        .filter(|&k| matches!(roles[k], Some((ColumnRole::Temperature, _))))
        .collect();
    if temperature_columns.is_empty() {
        return Ok(None);
    }
    let mut temperature_units = Vec::with_capacity(temperature_columns.len());
    for &k in &temperature_columns {
        let header = headers.as_ref().and_then(|h| h.get(k));
        match header.map_or(Ok(TemperatureUnit::Celsius), |h| temperature_unit_of(h)) {
            Ok(unit) => temperature_units.push(unit),
            Err(()) => {
                return Err(Error::at_value(
                    ErrorKind::Columns,
                    name,
                    header_line_of(lines),
                    &column_label(headers, k),
                    header.map_or("", |h| h.as_str()),
                    TEMPERATURE_UNITS_EXPECTED,
                ))
            }
        }
    }
    let mut t = Temperatures {
        columns: temperature_columns
            .iter()
            .map(|&k| column_label(headers, k))
            .collect(),
        values_c: temperature_columns
            .iter()
            .zip(&temperature_units)
            .map(|(&k, &unit)| {
                let mut values = take_column(columns, (k, 1.0));
                if unit != TemperatureUnit::Celsius {
                    values.iter_mut().for_each(|v| *v = unit.to_celsius(*v));
                }
                values
            })
            .collect(),
    };
    let mut k = 0;
    while k < t.columns.len() {
        let gaps = t.values_c[k].iter().filter(|v| !v.is_finite()).count();
        match t.values_c[k].iter().position(|v| !v.is_finite()) {
            Some(first) => {
                notes.push(format!(
                    "temperature column {}: {gaps} empty or unreadable cell{} (the first at line {}): the column is not used",
                    t.columns[k],
                    if gaps == 1 { "" } else { "s" },
                    lines.line(first)
                ));
                t.columns.remove(k);
                t.values_c.remove(k);
            }
            None => k += 1,
        }
    }
    Ok((!t.columns.is_empty()).then_some(t))
}

/// The data columns taken out of the table, in the roles' units.
struct DataColumns {
    time_s: Option<Vec<f64>>,
    count: Option<Vec<f64>>,
    period_s: Option<Vec<f64>>,
    rate_deg_h: Option<Vec<f64>>,
}

/// The data columns' labels, for the messages.
struct DataLabels {
    time: String,
    count: String,
    period: String,
    rate: String,
}

/// The run's data, in its form.
struct Formed {
    form: RunForm,
    period_s: Vec<f64>,
    count: Option<Vec<f64>>,
    rate_deg_h: Option<Vec<f64>>,
    /// The time stamps of the rows kept.
    file_time_s: Option<Vec<f64>>,
    counts_negated: bool,
}

/// The run's form from the data columns there are (count and period,
/// count and time stamps, time stamps and rate, period and rate), each
/// column checked. Periods from time stamps drop the rows before the first
/// period (from `lines` and the temperatures too). `Err(None)`: no form
/// fits.
fn form_of(
    name: &str,
    data: DataColumns,
    labels: &DataLabels,
    lines: &mut RowLines,
    temperature: &mut Option<Temperatures>,
    notes: &mut Vec<String>,
) -> std::result::Result<Formed, Option<Error>> {
    let DataColumns {
        time_s,
        count,
        period_s,
        rate_deg_h,
    } = data;
    let mut negated = false;
    let (form, period_s, count, rate_deg_h) = match (count, period_s, time_s.as_deref(), rate_deg_h)
    {
        (Some(mut counts), Some(period_s), _, _) => {
            check_period_column(name, &period_s, lines, &labels.period)?;
            negated = check_counts(name, &mut counts, lines, &labels.count, notes)?;
            counts.shrink_to_fit();
            (RunForm::CountPeriod, period_s, Some(counts), None)
        }
        (Some(mut counts), None, Some(t), _) => {
            let (period_s, keep_from) =
                periods_of_stamps(name, t, lines, &labels.time, temperature, notes)?;
            counts.drain(..keep_from);
            negated = check_counts(name, &mut counts, lines, &labels.count, notes)?;
            (RunForm::CountTime, period_s, Some(counts), None)
        }
        (None, _, Some(t), Some(mut rates)) => {
            let (period_s, keep_from) =
                periods_of_stamps(name, t, lines, &labels.time, temperature, notes)?;
            rates.drain(..keep_from);
            note_smooth_rates(&rates, &labels.rate, notes);
            (RunForm::TimeRate, period_s, None, Some(rates))
        }
        (None, Some(period_s), _, Some(rates)) => {
            check_period_column(name, &period_s, lines, &labels.period)?;
            note_smooth_rates(&rates, &labels.rate, notes);
            (RunForm::TimeRate, period_s, None, Some(rates))
        }
        _ => return Err(None),
    };
    let file_time_s = time_s.map(|mut t| {
        let skip = t.len() - period_s.len();
        t.drain(..skip);
        t
    });
    Ok(Formed {
        form,
        period_s,
        count,
        rate_deg_h,
        file_time_s,
        counts_negated: negated,
    })
}

/// A period column's values and unit checked.
fn check_period_column(name: &str, period_s: &[f64], lines: &RowLines, column: &str) -> Result<()> {
    check_periods(name, period_s, lines, column)?;
    check_period_unit(name, period_s, lines, column, "period")
}

/// The periods between time stamps and the first row they keep; the rows
/// before it dropped from `lines` and the temperatures, the periods' unit
/// checked.
fn periods_of_stamps(
    name: &str,
    time_s: &[f64],
    lines: &mut RowLines,
    column: &str,
    temperature: &mut Option<Temperatures>,
    notes: &mut Vec<String>,
) -> Result<(Vec<f64>, usize)> {
    let (period_s, keep_from) = periods_from_time_stamps(name, time_s, lines, column, notes)?;
    lines.drop_first(keep_from);
    if let Some(t) = temperature.as_mut() {
        t.drop_first(keep_from);
    }
    check_period_unit(name, &period_s, lines, column, "time")?;
    Ok((period_s, keep_from))
}

/// Notes of the header's columns that are not read, and of temperature
/// columns in a unit rlg-sfc does not read.
fn note_ignored_columns(headers: &[String], roles: &[Role], notes: &mut Vec<String>) {
    let ignored: Vec<String> = headers
        .iter()
        .enumerate()
        .filter(|(k, _)| roles[*k].is_none())
        .map(|(k, s)| {
            if s.trim().is_empty() {
                format!("#{} (no name)", k + 1)
            } else {
                s.clone()
            }
        })
        .collect();
    if !ignored.is_empty() {
        notes.push(format!("ignored columns: {}", short_list(&ignored, ", ")));
    }
    for (k, header) in headers.iter().enumerate() {
        if roles[k].is_none() && temperature_header(header) == Some(Err(())) {
            notes.push(format!(
                "column {header} names a temperature in a unit rlg-sfc does not read: the column is not used (expected {TEMPERATURE_UNITS_EXPECTED})"
            ));
        }
    }
}

/// Below this robust scatter of the rate from one revolution to the next
/// (deg/h) a rate column is smoother than a ring laser gyro can be: its
/// per-revolution rate carries the angle random walk and the white angle
/// noise (≥ 0.004 deg/h at a 60 s revolution for the quietest gyros, 0.1–0.3
/// at 1.5 s, where one pulse alone is 0.3 deg/h), while the same run in
/// deg/s scatters by 3·10⁻⁵–10⁻⁴.
pub const SMOOTH_RATE_SCATTER_DEG_H: f64 = 5e-4;

/// Most pairs of consecutive rates [`note_smooth_rates`] takes the scatter of.
const SMOOTH_RATE_PAIRS: usize = 32_768;

/// Notes a rate column that scatters less than [`SMOOTH_RATE_SCATTER_DEG_H`]
/// between revolutions (1.4826 × the MAD of consecutive differences, /√2):
/// deg/s taken for deg/h, most likely, which scales every ΔSFC by 1/3600.
fn note_smooth_rates(rates: &[f64], column: &str, notes: &mut Vec<String>) {
    if rates.len() < 10 {
        return;
    }
    // Up to SMOOTH_RATE_PAIRS consecutive pairs, evenly spread: every pair
    // of a run up to that length, and no column-length copy of a longer
    // run's differences (ingest holds the columns already).
    let pairs = rates.len() - 1;
    let mut diffs: Vec<f64> = (0..pairs)
        .step_by(pairs.div_ceil(SMOOTH_RATE_PAIRS))
        .map(|k| (rates[k + 1] - rates[k]).abs())
        .collect();
    let scatter = 1.4826 * crate::stats::median(&mut diffs) / std::f64::consts::SQRT_2;
    if scatter > 0.0 && scatter < SMOOTH_RATE_SCATTER_DEG_H {
        notes.push(format!(
            "the rates of column {column} scatter by only {} deg/h from one revolution to the next, less than any ring laser gyro's noise per revolution in deg/h: if the column is in deg/s, name it \"rate_deg_s\" or \"rate (deg/s)\" (taken as deg/h, every ΔSFC is 3600 times too small)",
            crate::format::sig(scatter, 2)
        ));
    }
}

/// Refuses a temperature that is not a gyro's (outside
/// [`TEMPERATURE_RANGE_C`]) in the analysed (first) column, at its line: a
/// column in another unit than its header says, or not a temperature.
/// Another column with such a value is left out, with a note naming its
/// line, as one with an empty cell is.
fn check_temperatures(
    name: &str,
    t: &mut Temperatures,
    lines: &RowLines,
    notes: &mut Vec<String>,
) -> Result<()> {
    let (lo, hi) = TEMPERATURE_RANGE_C;
    let outside = |values: &[f64]| values.iter().position(|v| !(*v >= lo && *v <= hi));
    if let (Some(column), Some(values)) = (t.columns.first(), t.values_c.first()) {
        if let Some(k) = outside(values) {
            return Err(Error::at_value(
                ErrorKind::Value,
                name,
                lines.line(k),
                column,
                &crate::format::given(values[k]),
                "a temperature between -100 and 200 °C (a column in K or °F needs its unit in the header, e.g. \"temp (K)\" or \"temp_f\")",
            ));
        }
    }
    let mut c = 1;
    while c < t.columns.len() {
        match outside(&t.values_c[c]) {
            Some(k) => {
                notes.push(format!(
                    "temperature column {}: {} °C at line {} is not a gyro's temperature (between -100 and 200 °C; a column in K or °F needs its unit in the header): the column is not used",
                    t.columns[c],
                    // Converted from K or °F: to the µK.
                    crate::format::given((t.values_c[c][k] * 1e6).round() / 1e6),
                    lines.line(k)
                ));
                t.columns.remove(c);
                t.values_c.remove(c);
            }
            None => c += 1,
        }
    }
    Ok(())
}

/// The line of a table's header: the one above its first row.
fn header_line_of(lines: &RowLines) -> u64 {
    lines.first().unwrap_or(1).saturating_sub(1).max(1)
}

/// What a temperature column's header must give as its unit.
const TEMPERATURE_UNITS_EXPECTED: &str = "a temperature in °C, K or °F, its unit in the header (e.g. \"temp_c\", \"temp (K)\", \"temp °F\"; none is °C)";

fn describe_columns(headers: &Option<Vec<String>>, roles: &[Role]) -> String {
    let mut text = roles
        .iter()
        .enumerate()
        .take(FIELDS_SHOWN)
        .map(|(k, r)| {
            format!(
                "{}: {}",
                short_text(&column_label(headers, k), 40),
                r.map(|(role, _)| role.label()).unwrap_or("unknown")
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    if roles.len() > FIELDS_SHOWN {
        text.push_str(&format!(
            ", …and {} more columns",
            group_digits((roles.len() - FIELDS_SHOWN) as u64)
        ));
    }
    text
}

fn check_periods(name: &str, period_s: &[f64], lines: &RowLines, column: &str) -> Result<()> {
    for (k, &p) in period_s.iter().enumerate() {
        if p <= 0.0 {
            return Err(Error::at_value(
                ErrorKind::Value,
                name,
                lines.line(k),
                column,
                &crate::format::given(p),
                "a positive revolution period in seconds",
            ));
        }
    }
    Ok(())
}

/// Shortest revolution period rlg-sfc accepts (s): a turntable does not turn
/// 1000 times a second; shorter "periods" are a column in the wrong unit.
pub const MIN_PERIOD_S: f64 = 1e-3;
/// Longest revolution period rlg-sfc accepts (s), as the median of the run.
pub const MAX_PERIOD_S: f64 = 60.0;

/// Periods (s) below which a column whose values × 60 are a plausible
/// period is taken for minutes and refused (a turntable above 3600 deg/s).
pub const MINUTES_PERIOD_S: f64 = 0.1;

/// The unit check: the run's median period must lie within
/// [`MIN_PERIOD_S`, `MAX_PERIOD_S`]; otherwise the column is in another unit
/// than its header (or rlg-sfc) assumes, e.g. ms in a `period_s` column, and
/// the message says which unit the numbers look like.
fn check_period_unit(
    name: &str,
    period_s: &[f64],
    lines: &RowLines,
    column: &str,
    stem: &str,
) -> Result<()> {
    let med = median_of_mapped(period_s, |v| v);
    if period_s.is_empty() {
        return Ok(());
    }
    // Minutes read as seconds: 1.48 s becomes 0.0247 "s", a turntable at
    // 14 600 deg/s. Below MINUTES_PERIOD_S (3600 deg/s) with a plausible
    // period once multiplied by 60, the column is refused.
    if (MIN_PERIOD_S..MINUTES_PERIOD_S).contains(&med)
        && (0.36..=MAX_PERIOD_S).contains(&(med * 60.0))
    {
        return Err(Error::at_value(
            ErrorKind::Units,
            name,
            lines.first().unwrap_or(1),
            column,
            &crate::format::given(period_s[0]),
            format!(
                "revolution periods in seconds; the median period read as seconds is {} s, a turntable at {} deg/s, which looks like minutes ({} s per revolution): if so, name the column \"{stem}_min\" or \"{stem} (min)\"",
                crate::format::sig(med, 4),
                crate::format::sig(360.0 / med, 4),
                crate::format::sig(med * 60.0, 4),
            ),
        ));
    }
    if (MIN_PERIOD_S..=MAX_PERIOD_S).contains(&med) {
        return Ok(());
    }
    // "Periods" that rise on nearly every row are time stamps (a column
    // mix-up), whatever their unit.
    let rising = period_s.windows(2).filter(|w| w[1] > w[0]).count();
    let looks_like = if stem == "period"
        && period_s.len() > 10
        && rising * 100 >= 99 * (period_s.len() - 1)
    {
        format!(
            "but the column rises on {rising} of {} rows, from {} to {}, as time stamps do: if it holds the time of each revolution, name it \"time_s\" (or choose it with the column mapping options)",
            period_s.len() - 1,
            crate::format::sig(period_s[0], 6),
            crate::format::sig(period_s[period_s.len() - 1], 6)
        )
    } else if (MIN_PERIOD_S..=MAX_PERIOD_S).contains(&(med * 1e-3)) {
        format!(
            "which looks like milliseconds: if so, name the column \"{stem}_ms\" or \"{stem} (ms)\""
        )
    } else if (MIN_PERIOD_S..=MAX_PERIOD_S).contains(&(med * 1e-6)) {
        format!(
            "which looks like microseconds: if so, name the column \"{stem}_us\" or \"{stem} (us)\" (if it counts the ticks of a timer instead, divide by the timer's frequency: a 10 MHz timer gives {} s)",
            crate::format::sig(med * 1e-7, 4)
        )
    } else if med < MIN_PERIOD_S {
        format!(
            "too short for a turntable revolution: check the column's unit (e.g. \"{stem} (min)\" for minutes) or choose another column with the column mapping options"
        )
    } else {
        "too long for a turntable revolution: check the column's unit or choose another column with the column mapping options".to_string()
    };
    Err(Error::at_value(ErrorKind::Units,
        name,
        lines.first().unwrap_or(1),
        column,
        &crate::format::given(period_s[0]),
        format!(
            "revolution periods in seconds between {} ms and {} s; the median period read as seconds is {} s, {looks_like}",
            MIN_PERIOD_S * 1e3,
            MAX_PERIOD_S,
            crate::format::sig(med, 4),
        ),
    ))
}

/// Checks the counts: whole numbers, none zero, all of one sign. The sign
/// of the counts is the sense of the turntable against the gyro's positive
/// input axis: positive counts are a clockwise run (the gyro's positive
/// sense, in which the Earth rate adds), negative counts a counter-clockwise
/// one. A counter-clockwise run is held as −N_i (returns `true`), so that
/// Eq. (4) and every later stage see one revolution as +K·1 296 000 pulses
/// and the scale-factor terms keep their sign (docs/DESIGN.md §1).
fn check_counts(
    name: &str,
    counts: &mut [f64],
    lines: &RowLines,
    column: &str,
    notes: &mut Vec<String>,
) -> Result<bool> {
    let negative = counts.first().is_some_and(|&c| c < 0.0);
    // A counter's readings instead of the pulses of each revolution: the
    // column rises on every row, by about its first value, to many times
    // that value.
    let n = counts.len();
    if n > 10 {
        let rising = counts
            .windows(2)
            .filter(|w| w[1].abs() > w[0].abs())
            .count();
        let (first, last) = (counts[0].abs(), counts[n - 1].abs());
        if rising * 100 >= 99 * (n - 1) && last > 0.5 * n as f64 * first && first > 0.0 {
            return Err(Error::at_value(
                ErrorKind::Value,
                name,
                lines.line(n - 1),
                column,
                &crate::format::count(counts[n - 1]),
                format!(
                    "the pulses of each revolution, but the column rises on {rising} of {} rows, from {} on line {} to this, as a counter's readings do: give the differences of consecutive readings (the pulses per revolution) instead",
                    n - 1,
                    crate::format::count(counts[0]),
                    lines.line(0)
                ),
            ));
        }
    }
    for (k, &c) in counts.iter().enumerate() {
        if c.fract() != 0.0 || c == 0.0 || (c < 0.0) != negative || !c.is_finite() {
            let expected = if c.fract() == 0.0 && c != 0.0 && c.is_finite() {
                format!(
                    "a whole number of pulses per revolution of the run's sign ({}, as on line {}): a run turns one way, so its counts are all positive (clockwise) or all negative (counter-clockwise)",
                    if negative { "negative" } else { "positive" },
                    lines.line(0)
                )
            } else {
                "a whole number of pulses per revolution, not zero (positive: clockwise; negative: counter-clockwise)".to_string()
            };
            return Err(Error::at_value(
                ErrorKind::Value,
                name,
                lines.line(k),
                column,
                &crate::format::count(c),
                expected,
            ));
        }
    }
    if negative {
        counts.iter_mut().for_each(|c| *c = -*c);
        notes.push(
            "negative counts: a counter-clockwise run, analysed on −N (the scale-factor terms keep their sign; the mean output is −(Earth rate + drift))"
                .to_string(),
        );
    }
    Ok(negative)
}

/// Periods from end-of-revolution time stamps: T_i = t_i − t_{i−1}.
///
/// Row 1's period is t_1 when the time origin is the start of revolution 1
/// (t_1 within half a period of the median period); otherwise row 1 only
/// marks the origin and is not a revolution of its own. Returns the periods
/// and the index of the first row kept.
fn periods_from_time_stamps(
    name: &str,
    time_s: &[f64],
    lines: &RowLines,
    column: &str,
    notes: &mut Vec<String>,
) -> Result<(Vec<f64>, usize)> {
    for k in 1..time_s.len() {
        if time_s[k] <= time_s[k - 1] {
            return Err(Error::at_value(
                ErrorKind::Value,
                name,
                lines.line(k),
                column,
                &crate::format::given(time_s[k]),
                format!(
                    "time stamps that increase (the line before has {})",
                    crate::format::given(time_s[k - 1])
                ),
            ));
        }
    }
    let mut diffs: Vec<f64> = time_s.windows(2).map(|w| w[1] - w[0]).collect();
    if diffs.is_empty() {
        return Err(Error::file(
            ErrorKind::TooFew,
            name,
            "one time stamp gives no period; expected one row per revolution",
        ));
    }
    let median = median_of_mapped(&diffs, |v| v);
    if (time_s[0] - median).abs() < 0.5 * median {
        diffs.insert(0, time_s[0]);
        notes.push("periods from time stamp differences; row 1's period is its time stamp (origin at the start of revolution 1)".to_string());
        Ok((diffs, 0))
    } else {
        notes.push(format!(
            "periods from time stamp differences; line {} (t = {} s) is the time origin and not a revolution of its own",
            lines.line(0), crate::format::given(time_s[0])
        ));
        Ok((diffs, 1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Files the fast reader must read exactly as the general one (or leave
    /// to it): the fixtures, hand-made variants, and random edits of them.
    fn differential_corpus() -> Vec<Vec<u8>> {
        fn walk(dir: &std::path::Path, out: &mut Vec<Vec<u8>>) {
            let Ok(entries) = std::fs::read_dir(dir) else {
                return;
            };
            for entry in entries.flatten() {
                let path = entry.path();
                if path.is_dir() {
                    walk(&path, out);
                } else if path.metadata().is_ok_and(|m| m.len() < 4 << 20) {
                    out.push(std::fs::read(&path).unwrap());
                }
            }
        }
        let mut corpus = Vec::new();
        walk(
            std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures")),
            &mut corpus,
        );
        let base = "# kn = 2.1442501069\ntime_s,period_s,count\n".to_string()
            + &(1..=40)
                .map(|k| {
                    format!(
                        "{:.7},1.47938{:02},27789{:02}\n",
                        1.4793829 * k as f64,
                        k % 97,
                        60 + k % 13
                    )
                })
                .collect::<String>();
        let variants = [
            base.clone(),
            base.replace('\n', "\r\n"),
            base.replace(',', ";"),
            base.replace(',', ";").replace('.', ","),
            base.replace(',', "\t"),
            base.replace(',', "   "),
            base.replace(',', " , "),
            base.replace("time_s,period_s,count\n", ""),
            base.replace("1.4793829,", "\"1.4793829\","),
            base.replace("\n2.9", "\n\n  \n,,\n# note\n2.9"),
            base.replace("\n2.9", "\n  # kn = 3\n2.9"),
            base.replace("# kn = 2.1442501069", "# kn = -1"),
            base.replace("# kn = 2.1442501069", "# K_n: 2.5 pulse/arcsec"),
            base.replace("\n2.9", "\n# latitude = 28.2\n2.9"),
            base.replace("\n2.9", "\n# latitude = 95\n2.9"),
            base.replace("\n4.4", "\r4.4"),
            base.replace("\n4.4", "\n4.4e0"),
            base.replace("\n4.4", "\n+4.4"),
            base.replace("\n4.4", "\nnan"),
            base.trim_end().to_string(),
            base.clone() + "59.1753,1.4793,27",
            base.clone() + "59.1753,1.4793",
            "\u{feff}".to_string() + &base,
            "1.5,2778971\n1.5,2778972\n".repeat(30),
        ];
        corpus.extend(variants.iter().map(|v| v.as_bytes().to_vec()));
        let mut next = crate::test_rng::xorshift64(0x2545f4914f6cdd1du64);
        let inserts: &[&[u8]] = &[
            b",", b";", b"\t", b" ", b"\n", b"\r", b"\"", b"#", b"-", b".", b"e", b"x", b"0",
            b"\r\n", b"\xe9",
        ];
        for _ in 0..600 {
            let mut file = variants[(next() % variants.len() as u64) as usize]
                .as_bytes()
                .to_vec();
            for _ in 0..1 + next() % 3 {
                let at = (next() % (file.len() as u64 + 1)) as usize;
                if next().is_multiple_of(3) && at < file.len() {
                    file.remove(at);
                } else {
                    let s = inserts[(next() % inserts.len() as u64) as usize];
                    file.splice(at..at, s.iter().copied());
                }
            }
            corpus.push(file);
        }
        corpus
    }

    #[test]
    fn fast_reader_reads_what_the_general_reader_reads() {
        let mut fast = 0;
        for file in differential_corpus() {
            let bytes = file.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&file);
            let delimiter = sniff_delimiter(bytes);
            let whole =
                read_plain(bytes, delimiter, &ColumnMapping::default()).and_then(PlainParts::join);
            let parts = read_plain_parts(bytes, delimiter, &ColumnMapping::default(), 0);
            // `joins` foretells `join`: the owned reader frees the text on it.
            let joins = parts.as_ref().map(PlainParts::joins).ok();
            let halves = parts.and_then(PlainParts::join);
            if let Some(joins) = joins {
                assert_eq!(joins, halves.is_ok(), "{}", String::from_utf8_lossy(&file));
            }
            if let (Ok(w), Ok(h)) = (&whole, &halves) {
                assert_eq!(
                    (&w.0.columns, &w.0.lines, &w.1),
                    (&h.0.columns, &h.0.lines, &h.1)
                );
            }
            let Ok((table, kn)) = halves.or(whole) else {
                continue;
            };
            fast += 1;
            let text = String::from_utf8_lossy(&file);
            let general = parse_table("f.csv", bytes, delimiter, &ColumnMapping::default())
                .unwrap_or_else(|e| panic!("fast reader read, general refused ({e}):\n{text}"));
            assert_eq!(kn, find_comments("f.csv", bytes).unwrap(), "{text}");
            assert_eq!(table.headers, general.headers, "{text}");
            assert_eq!(table.lines, general.lines, "{text}");
            assert_eq!(table.notes, general.notes, "{text}");
            let bits = |t: &Table| {
                t.columns
                    .iter()
                    .map(|c| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>())
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&table), bits(&general), "{text}");
        }
        assert!(fast > 100, "only {fast} files took the fast reader");
    }

    #[test]
    fn reading_in_chunks_gives_the_run_read_whole() {
        let mapping = ColumnMapping::default();
        let mut streamed = 0;
        for file in differential_corpus() {
            let whole = read_run("f.csv", &file, &mapping);
            assert_eq!(read_run_owned("f.csv", file.clone(), &mapping), whole);
            for chunk in [1usize, 7, 4096, 1 << 20] {
                let mut reader = RunReader::new("f.csv", &mapping, file.len() as u64);
                for piece in file.chunks(chunk) {
                    reader.push(piece);
                }
                if let Some(run) = reader.finish() {
                    streamed += 1;
                    assert_eq!(
                        run,
                        whole,
                        "chunks of {chunk}:\n{}",
                        String::from_utf8_lossy(&file)
                    );
                }
            }
        }
        assert!(streamed > 400, "only {streamed} streamed reads");
    }

    #[test]
    fn a_large_file_read_owned_is_the_file_read_borrowed() {
        // Above the size read in two halves at once, whose text the owned
        // reader frees before joining them.
        let mut spec = crate::simulate::SimulationSpec::paper_like(5);
        spec.revolutions = 160_000;
        let csv = crate::simulate::simulate(&spec).to_csv().into_bytes();
        assert!(csv.len() > 4 << 20);
        let mapping = ColumnMapping::default();
        let borrowed = read_run("big.csv", &csv, &mapping).unwrap();
        assert_eq!(
            read_run_owned("big.csv", csv.clone(), &mapping).unwrap(),
            borrowed
        );
        assert_eq!(borrowed.len(), 160_000);
        // A ragged row in the second half: the halves do not join, and the
        // general reader names its line, as of the borrowed text.
        let mut ragged = csv.clone();
        let at = ragged.len() * 3 / 4;
        let end = at + memchr::memchr(b'\n', &ragged[at..]).unwrap();
        ragged.splice(end..end, b",1.0".iter().copied());
        let borrowed = read_run("ragged.csv", &ragged, &mapping);
        assert!(borrowed.is_err());
        assert_eq!(read_run_owned("ragged.csv", ragged, &mapping), borrowed);
    }

    #[test]
    fn header_names_with_units_are_recognised() {
        let cases = [
            ("time", ColumnRole::Time, 1.0),
            ("t", ColumnRole::Time, 1.0),
            ("time_s", ColumnRole::Time, 1.0),
            ("Time (s)", ColumnRole::Time, 1.0),
            ("Time [ms]", ColumnRole::Time, 1e-3),
            ("count", ColumnRole::Count, 1.0),
            ("N", ColumnRole::Count, 1.0),
            ("pulses", ColumnRole::Count, 1.0),
            ("period", ColumnRole::Period, 1.0),
            ("T", ColumnRole::Period, 1.0),
            ("period_s", ColumnRole::Period, 1.0),
            ("Period (s)", ColumnRole::Period, 1.0),
            ("period_ms", ColumnRole::Period, 1e-3),
            ("rate", ColumnRole::Rate, 1.0),
            ("rate_deg_h", ColumnRole::Rate, 1.0),
            ("Rate (deg/h)", ColumnRole::Rate, 1.0),
            ("rate (deg/s)", ColumnRole::Rate, 3600.0),
            ("rate_deg_s", ColumnRole::Rate, 3600.0),
            ("omega [°/s]", ColumnRole::Rate, 3600.0),
            ("rate (arcsec/s)", ColumnRole::Rate, 1.0),
            ("rev", ColumnRole::Index, 1.0),
            ("count (pulses)", ColumnRole::Count, 1.0),
            ("n_pulses", ColumnRole::Count, 1.0),
            ("Counts (N)", ColumnRole::Count, 1.0),
        ];
        for (header, role, factor) in cases {
            assert_eq!(
                ColumnRole::from_header(header),
                Some((role, factor)),
                "{header}"
            );
        }
        for header in [
            "temperature_C",
            "temp",
            "Temperature (°C)",
            "temp_c",
            "T_gyro",
            "gyro_temp",
            "temp (K)",
            "temp_f",
            "t_block",
            "temp1",
        ] {
            assert_eq!(
                ColumnRole::from_header(header),
                Some((ColumnRole::Temperature, 1.0)),
                "{header}"
            );
        }
        // A count in a unit that is not pulses is no count.
        for header in ["count (kpulses)", "pulses [k]", "N (Hz)"] {
            assert_eq!(ColumnRole::from_header(header), None, "{header}");
        }
        // Not a temperature's unit, or not a temperature's name.
        for header in ["temp (psi)", "t_rel", "tempo_x (s)"] {
            assert_ne!(
                ColumnRole::from_header(header).map(|r| r.0),
                Some(ColumnRole::Temperature),
                "{header}"
            );
        }
        assert_eq!(temperature_unit_of("temp (K)"), Ok(TemperatureUnit::Kelvin));
        assert_eq!(
            temperature_unit_of("temp_f"),
            Ok(TemperatureUnit::Fahrenheit)
        );
        assert_eq!(temperature_unit_of("T_gyro"), Ok(TemperatureUnit::Celsius));
        assert!((TemperatureUnit::Fahrenheit.to_celsius(212.0) - 100.0).abs() < 1e-12);
    }

    #[test]
    fn temperature_headers_are_read_with_their_unit() {
        use TemperatureUnit::{Celsius, Fahrenheit, Kelvin};
        for (header, unit) in [
            ("temp °F", Fahrenheit),
            ("temp/°F", Fahrenheit),
            ("tempF", Fahrenheit),
            ("TempF", Fahrenheit),
            ("tempf", Fahrenheit),
            ("temp_fahrenheit", Fahrenheit),
            ("temp/F", Fahrenheit),
            ("temp degF", Fahrenheit),
            ("temp deg F", Fahrenheit),
            ("temp [F]", Fahrenheit),
            ("temp°F", Fahrenheit),
            ("Temperature (°F)", Fahrenheit),
            ("gyro_temp_f", Fahrenheit),
            ("T_gyro (K)", Kelvin),
            ("temp_kelvin", Kelvin),
            ("TempK", Kelvin),
            ("temp K", Kelvin),
            ("T_block_k", Kelvin),
            ("temp(°C)", Celsius),
            ("temp_celsius", Celsius),
            ("temp_deg_c", Celsius),
            ("Temperature_C", Celsius),
            ("temp", Celsius),
            ("temp1", Celsius),
            ("temp_gyro_2", Celsius),
            ("gyroTemp", Celsius),
            ("RLG Temp", Celsius),
            ("T_gyro", Celsius),
            ("t_block2", Celsius),
            ("température (°C)", Celsius),
            ("tmp", Celsius),
        ] {
            assert_eq!(temperature_header(header), Some(Ok(unit)), "{header}");
            assert_eq!(
                ColumnRole::from_header(header),
                Some((ColumnRole::Temperature, 1.0)),
                "{header}"
            );
        }
        // A temperature in a unit rlg-sfc cannot place: never °C.
        for header in [
            "temp (mV)",
            "temp [°R]",
            "temp_deg",
            "temp_c (K)",
            "temp_c_f",
            "Temperature (V)",
        ] {
            assert_eq!(temperature_header(header), Some(Err(())), "{header}");
            assert_eq!(ColumnRole::from_header(header), None, "{header}");
        }
        // Not temperatures: whole words only.
        for header in [
            "tempo",
            "template",
            "temp_id",
            "temporary",
            "temps",
            "attempt",
            "temp_s",
            "temp_rate",
            "t_rel",
            "tempo_x (s)",
        ] {
            assert_eq!(temperature_header(header), None, "{header}");
            assert_ne!(
                ColumnRole::from_header(header).map(|r| r.0),
                Some(ColumnRole::Temperature),
                "{header}"
            );
        }
        // A column chosen as the temperature: its bracketed unit counts.
        assert_eq!(temperature_unit_of("sensor3 (K)"), Ok(Kelvin));
        assert_eq!(temperature_unit_of("sensor3"), Ok(Celsius));
        assert_eq!(temperature_unit_of("sensor3 (mV)"), Err(()));
    }

    #[test]
    fn kn_comment_is_found() {
        let text = b"# lab 3\n# K_n: 2.1442501069\nperiod,count\n1.48,2779123\n";
        assert_eq!(find_kn_comment("a.csv", text).unwrap(), Some(2.1442501069));
    }

    #[test]
    fn latitude_comment_is_found_and_checked() {
        let text = b"# K_n: 2.1442501069\n# latitude = 28.2 deg N\nperiod,count\n1.48,2779123\n";
        let comments = find_comments("a.csv", text).unwrap();
        assert_eq!(comments.kn.value, Some(2.1442501069));
        assert_eq!(comments.latitude.value, Some(28.2));
        let text = b"# lat(deg): -33.9\nperiod,count\n1.48,2779123\n";
        assert_eq!(
            find_comments("a.csv", text).unwrap().latitude.value,
            Some(-33.9)
        );
        let e = find_comments("a.csv", b"# latitude = 95\nperiod,count\n").unwrap_err();
        assert!(e.to_string().contains("latitude"), "{e}");
        // A later line of the same key is not read.
        let text = b"# latitude = 28.2\n# latitude = 95\n";
        assert_eq!(
            find_comments("a.csv", text).unwrap().latitude.value,
            Some(28.2)
        );
        // Comment text that only mentions a latitude is no setting.
        assert_eq!(
            find_comments("a.csv", b"# lateral tilt checked\n").unwrap(),
            FileComments::default()
        );
    }
}
