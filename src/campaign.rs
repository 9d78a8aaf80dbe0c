//! Test campaigns: many runs of one or more gyros → the scale-factor report
//! a gyro is accepted on (IEEE Std 647's nonlinearity, asymmetry,
//! temperature sensitivity and repeatability), in numbers only.
//!
//! A campaign run is an analysed run ([`RunAnalysis`]) with what tells it
//! from the others ([`RunMeta`]: serial, direction, turntable rate, soak
//! temperature, turn-on), from a manifest ([`read_manifest`]) or the
//! file's comment lines ([`meta_of_comments`]). Definitions: docs/DESIGN.md
//! §5.
//!
//! **Absolute scale factor of a run.** The known input over the kept
//! revolutions is the turntable's n·1 296 000″ in the run's sense plus the
//! Earth rate Ω_e = Ω_E·sin φ over the duration D. A run is held with its
//! counts positive (a counter-clockwise run as −N, see
//! [`crate::ingest::Run::counts_negated`]); in that frame the Earth rate
//! adds for a clockwise run and subtracts for a counter-clockwise one:
//! ΣN = K·(n·1 296 000 + s·Ω_e·D), s = ±1, and ΣN = K_n·(n·1 296 000 +
//! Ω_m·D) by Eq. (4), so K = K_n·(A + Ω_m·D)/(A + s·Ω_e·D) with A =
//! n·1 296 000″. Its standard error is the noise of Ω_m
//! ([`crate::earth::mean_rate_stderr_deg_h`]) carried through; the gyro's
//! drift is not a known input and stays in K as drift/Ω_r (0.3 ppm for
//! the paper's 0.265 deg/h at 243 deg/s), with the opposite sign in the
//! other direction (so it is part of the asymmetry).
//!
//! **Per gyro: the scale-factor model.** With y_j = 10⁶·(K_j/K_ref − 1)
//! (ppm of the gyro's first K_n), the runs are fitted by least squares (QR)
//! to y = μ + β·x + c·x² + A·s/2 + τ·(T − T̄) + ε, x the turntable rate
//! mapped to [−1, 1] over the campaign's span, s = +1 cw / −1 ccw, T the
//! soak temperature; a column enters only when the campaign varies it
//! (two or more rates for β, three for c, both directions for A, two
//! temperatures for τ). ε is the run-to-run (turn-on to turn-on) scatter,
//! N(0, σ²), far above each run's own noise (≈ 10⁻³ ppm), so the residual
//! variance s² with ν = n − p degrees of freedom estimates σ², the
//! coefficients' intervals are Student-t with ν degrees of freedom and σ's
//! is the χ² interval — exact under normal scatter, for any number of runs.
//! Nonlinearity = c: the residual of the scale factor from its least-squares
//! line over the span is c·(x² − ⅓), whose peak-to-peak is |c| (the sign
//! says whether the span's ends lie above the line). Asymmetry = A =
//! K_cw − K_ccw in ppm; temperature coefficient = τ (ppm/°C).
//!
//! **Per gyro: repeatability of the paper's terms.** Each of α, 1/α,
//! ΔSFC0/1/2 and dθ is pooled over the gyro's runs by a random-effects
//! model y_i ~ N(μ, s_i² + τ²) with each run's standard error s_i: τ² by
//! Paule–Mandel (the generalised Q statistic equal to k − 1), μ weighted by
//! 1/(s_i² + τ²), its interval the Knapp–Hartung t interval with k − 1
//! degrees of freedom (variance factor at least 1), τ's interval by the
//! Q-profile (the generalised Q at the χ²_{k−1} 2.5% and 97.5% points),
//! I² = (Q − (k − 1))/Q from the fixed-effect Q, and the within-run sd the
//! typical within-run variance (Higgins & Thompson 2002). α and 1/α are
//! one quantity: ln α is pooled (each run's σ of ln α is σ_α/α) and α =
//! e^μ, 1/α = e^−μ with their intervals transformed ([`pool_ln`]), so both
//! hold the same runs and one is the other's reciprocal.
//!
//! **Across gyros.** Per term, one point per gyro with its centre line (the
//! median) and limits (median ± 3 × 1.4826 × MAD); gyros outside are flagged
//! (from six gyros on). α and 1/α are charted on the ln scale, so their
//! limits are positive.

use crate::allan::chi2_quantile;
use crate::analysis::RunAnalysis;
use crate::earth::{mean_rate_stderr_deg_h, vertical_earth_rate_deg_h};
use crate::error::{Error, ErrorKind, Result};
use crate::fit::StreamingQr;
use crate::ingest::{
    comment_field, comment_key_value, meta_field_of as field_of, read_run, ColumnMapping,
    MetaField as Field, RunForm,
};
use crate::pipeline::analyze_run_owned;
use crate::settings::Settings;
use crate::stats::{median, student_t_quantile};
use crate::uncertainty::Estimate;
use crate::units::{ARCSEC_PER_REV, PPM};
use serde::Serialize;

/// Version of the campaign document's layout.
pub const CAMPAIGN_FORMAT: &str = "rlg-sfc-campaign/1";

/// Relative difference between a given turntable rate and the one the
/// periods measure above which the run is refused (a mislabelled file).
pub const RATE_TOLERANCE: f64 = crate::ingest::RATE_COMMENT_TOLERANCE;

/// The terms pooled across a gyro's runs, with their report keys.
pub const POOLED_TERMS: [&str; 6] = [
    "alpha_per_s",
    "thermal_delay_s",
    "dsfc0_ppm",
    "dsfc1_ppm_per_h",
    "dsfc2_ppm",
    "dtheta_arcsec_per_h",
];

/// The pooled terms that cannot be negative (a decay rate and its time).
const POSITIVE_TERMS: [&str; 2] = ["alpha_per_s", "thermal_delay_s"];

pub use crate::settings::Direction;

use crate::settings::DIRECTION_WORDS;

/// What distinguishes a run in a campaign; `None` where not given.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RunMeta {
    pub serial: Option<String>,
    pub direction: Option<Direction>,
    /// Turntable rate (deg/s, magnitude).
    pub rate_deg_s: Option<f64>,
    /// Soak temperature (°C).
    pub soak_c: Option<f64>,
    /// Turn-on (power cycle) label.
    pub turn_on: Option<String>,
    /// Where the direction was given, for messages ("manifest M.csv line 4").
    #[serde(skip)]
    pub direction_source: Option<String>,
}

impl RunMeta {
    /// Each field of `self`, else of `other` (a manifest over comment lines).
    pub fn or(self, other: RunMeta) -> RunMeta {
        let direction_source = if self.direction.is_some() {
            self.direction_source
        } else {
            other.direction_source
        };
        RunMeta {
            serial: self.serial.or(other.serial),
            direction: self.direction.or(other.direction),
            rate_deg_s: self.rate_deg_s.or(other.rate_deg_s),
            soak_c: self.soak_c.or(other.soak_c),
            turn_on: self.turn_on.or(other.turn_on),
            direction_source,
        }
    }
}

impl RunMeta {
    /// Sets one field from its text; `where_` names the place for messages
    /// (file, line, column).
    fn set(&mut self, field: Field, value: &str, place: &Place<'_>) -> Result<()> {
        let value = value.trim();
        if value.is_empty() {
            return Ok(());
        }
        // Read with its unit (`140 °F`, `3.4907 rad/s`), or refused.
        let number = || {
            field
                .number(value)
                .ok_or_else(|| place.error(value, field.expected()))
        };
        match field {
            Field::Serial => self.serial = Some(value.to_string()),
            Field::TurnOn => self.turn_on = Some(value.to_string()),
            Field::Direction => {
                self.direction = Some(
                    Direction::from_text(value)
                        .ok_or_else(|| place.error(value, DIRECTION_WORDS))?,
                );
                self.direction_source = Some(place.describe());
            }
            Field::RateDegS => self.rate_deg_s = Some(number()?),
            Field::SoakC => self.soak_c = Some(number()?),
        }
        Ok(())
    }
}

/// Where a metadata value was read, for its error.
struct Place<'a> {
    file: &'a str,
    line: u64,
    column: String,
}

impl Place<'_> {
    fn error(&self, value: &str, expected: &str) -> Error {
        Error::at_value(
            ErrorKind::Value,
            self.file,
            self.line,
            &self.column,
            value,
            expected,
        )
    }

    fn describe(&self) -> String {
        format!("{} line {}", self.file, self.line)
    }
}

/// The campaign keys of a file's comment lines (`# serial = RLG-07`,
/// `# direction = ccw`, `# soak_c = 60`, `# rate_deg_s = 200`,
/// `# turn_on = 3`); the first line of each key counts.
pub fn meta_of_comments(name: &str, bytes: &[u8]) -> Result<RunMeta> {
    let mut meta = RunMeta::default();
    let mut seen: Vec<Field> = Vec::new();
    for (index, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let first = raw.iter().find(|b| !b.is_ascii_whitespace());
        if first != Some(&b'#') {
            continue;
        }
        let Some((key, value)) = comment_key_value(raw) else {
            continue;
        };
        let Some(field) = comment_field(&key, &value) else {
            continue;
        };
        if seen.contains(&field) {
            continue;
        }
        seen.push(field);
        let place = Place {
            file: name,
            line: index as u64 + 1,
            column: field.comment_key().to_string(),
        };
        meta.set(field, &value, &place)?;
    }
    Ok(meta)
}

/// One manifest row: the file it names and its metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct ManifestEntry {
    pub file: String,
    /// 1-based line (CSV) or entry number (JSON).
    pub line: u64,
    pub meta: RunMeta,
}

/// A text of a manifest row kept in the manifest's one buffer: its start
/// and length in bytes (`len` [`Span::NONE`] for a value not given).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Span {
    start: u32,
    len: u32,
}

impl Span {
    const NONE: u32 = u32::MAX;
    const ABSENT: Span = Span {
        start: 0,
        len: Span::NONE,
    };
}

/// A manifest row as held: its texts in the manifest's buffer and its
/// numbers (NaN where not given), so that a row of a few bytes costs a
/// few dozen, not the hundreds of a [`ManifestEntry`] of its own strings.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Row {
    file: Span,
    serial: Span,
    turn_on: Span,
    rate_deg_s: f64,
    soak_c: f64,
    line: u32,
    direction: Option<Direction>,
}

/// A manifest: CSV with a header naming `file` and any of `serial`,
/// `direction`, `rate_deg_s`, `soak_c`, `turn_on`; or JSON, a list (or
/// `{"runs": [...]}`) of objects with the same keys.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Manifest {
    pub name: String,
    /// Every text of the rows, one after the other.
    texts: String,
    rows: Vec<Row>,
    /// The rows' indices in the order of their file names' last component,
    /// then the whole name, then the row (the lookup of a file by name).
    by_name: Vec<u32>,
}

/// The last component of a path (`A/run.csv` → `run.csv`).
fn base_name(p: &str) -> &str {
    p.rsplit(['/', '\\']).next().unwrap_or(p)
}

/// The manifest row a file is matched to ([`Manifest::match_file`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ManifestMatch {
    /// The row's index in the manifest.
    pub row: usize,
    /// Matched by the same name as given, not by its last component only.
    pub exact: bool,
    pub entry: ManifestEntry,
}

/// Manifest rows naming no given file that are listed one by one; the rest
/// are counted in one more error (a manifest of a million rows given with
/// three files would otherwise make a million errors).
pub const MAX_MISSING_LISTED: usize = 100;

impl Manifest {
    fn with_name(name: &str) -> Manifest {
        Manifest {
            name: name.to_string(),
            ..Manifest::default()
        }
    }

    fn keep(&mut self, text: Option<&str>) -> Span {
        match text {
            None => Span::ABSENT,
            Some(t) => {
                let start = self.texts.len() as u32;
                self.texts.push_str(t);
                Span {
                    start,
                    len: t.len() as u32,
                }
            }
        }
    }

    fn text(&self, span: Span) -> Option<&str> {
        (span.len != Span::NONE)
            .then(|| &self.texts[span.start as usize..(span.start + span.len) as usize])
    }

    fn push(&mut self, file: &str, line: u64, meta: RunMeta) {
        let row = Row {
            file: self.keep(Some(file)),
            serial: self.keep(meta.serial.as_deref()),
            turn_on: self.keep(meta.turn_on.as_deref()),
            rate_deg_s: meta.rate_deg_s.unwrap_or(f64::NAN),
            soak_c: meta.soak_c.unwrap_or(f64::NAN),
            line: line as u32,
            direction: meta.direction,
        };
        self.rows.push(row);
    }

    fn file_of(&self, k: usize) -> &str {
        self.text(self.rows[k].file).unwrap_or("")
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Row `k` (0-based) with its metadata.
    pub fn entry(&self, k: usize) -> ManifestEntry {
        let row = &self.rows[k];
        let number = |v: f64| (!v.is_nan()).then_some(v);
        ManifestEntry {
            file: self.file_of(k).to_string(),
            line: row.line as u64,
            meta: RunMeta {
                serial: self.text(row.serial).map(str::to_string),
                direction: row.direction,
                rate_deg_s: number(row.rate_deg_s),
                soak_c: number(row.soak_c),
                turn_on: self.text(row.turn_on).map(str::to_string),
                direction_source: row
                    .direction
                    .map(|_| format!("{} line {}", self.name, row.line)),
            },
        }
    }

    /// Every row, in order.
    pub fn entries(&self) -> impl Iterator<Item = ManifestEntry> + '_ {
        (0..self.len()).map(|k| self.entry(k))
    }

    /// Sorts the lookup by name and refuses a file named twice (the first
    /// repeat in the manifest's order, naming the line it repeats).
    fn index(&mut self) -> Result<()> {
        let mut by_name: Vec<u32> = (0..self.rows.len() as u32).collect();
        by_name.sort_unstable_by(|&a, &b| {
            let (fa, fb) = (self.file_of(a as usize), self.file_of(b as usize));
            base_name(fa)
                .cmp(base_name(fb))
                .then_with(|| fa.cmp(fb))
                .then(a.cmp(&b))
        });
        // The first row (in the manifest's order) repeating an earlier one,
        // and the first row of its name.
        let mut repeat: Option<(u32, u32)> = None;
        let mut i = 0;
        while i < by_name.len() {
            let file = self.file_of(by_name[i] as usize);
            let mut j = i + 1;
            while j < by_name.len() && self.file_of(by_name[j] as usize) == file {
                j += 1;
            }
            if j - i >= 2 && repeat.is_none_or(|(second, _)| by_name[i + 1] < second) {
                repeat = Some((by_name[i + 1], by_name[i]));
            }
            i = j;
        }
        if let Some((second, first)) = repeat {
            return Err(Error::at_value(
                ErrorKind::Value,
                &self.name,
                self.rows[second as usize].line as u64,
                "file",
                self.file_of(second as usize),
                format!(
                    "each run file named once (already on line {})",
                    self.rows[first as usize].line
                ),
            ));
        }
        self.by_name = by_name;
        Ok(())
    }

    /// The rows whose file name's last component is `base`, in order.
    fn rows_named(&self, base: &str) -> &[u32] {
        let lo = self
            .by_name
            .partition_point(|&k| base_name(self.file_of(k as usize)) < base);
        let hi = self
            .by_name
            .partition_point(|&k| base_name(self.file_of(k as usize)) <= base);
        &self.by_name[lo..hi]
    }

    /// The row naming `file`: the one with the same name, else the one
    /// with the same last component; an error when that is two rows
    /// (`A/run.csv` and `B/run.csv` for a file given as `run.csv`), which
    /// would otherwise give the file the metadata of either.
    pub fn match_file(&self, file: &str) -> Result<Option<ManifestMatch>> {
        let named = self.rows_named(base_name(file));
        if let Some(&k) = named.iter().find(|&&k| self.file_of(k as usize) == file) {
            return Ok(Some(ManifestMatch {
                row: k as usize,
                exact: true,
                entry: self.entry(k as usize),
            }));
        }
        match named {
            [] => Ok(None),
            [k] => Ok(Some(ManifestMatch {
                row: *k as usize,
                exact: false,
                entry: self.entry(*k as usize),
            })),
            [_, _, ..] => {
                let mut rows: Vec<u32> = named.to_vec();
                rows.sort_unstable();
                let (first, second) = (rows[0] as usize, rows[1] as usize);
                Err(Error::at_value(
                    ErrorKind::Value,
                    &self.name,
                    self.rows[second].line as u64,
                    "file",
                    self.file_of(second),
                    format!(
                        "one manifest row per run file, but the file {file} matches this row and line {} ({}) by its name alone{}; name it in the manifest as it is given to the campaign",
                        self.rows[first].line,
                        self.file_of(first),
                        if named.len() > 2 {
                            format!(" (and {} more rows)", named.len() - 2)
                        } else {
                            String::new()
                        }
                    ),
                ))
            }
        }
    }

    /// The entry naming `file` ([`Self::match_file`]; none where that is
    /// ambiguous).
    pub fn entry_for(&self, file: &str) -> Option<ManifestEntry> {
        self.match_file(file).ok().flatten().map(|m| m.entry)
    }

    /// The error of row `row` matching two different files, `first` and
    /// `second` (`run.csv` for both `A/run.csv` and `B/run.csv`).
    pub fn ambiguous_row(&self, row: usize, first: &str, second: &str) -> Error {
        let named = self.file_of(row);
        let expected = if first == second {
            format!(
                "a row naming one run file, but two different files (different bytes) are named {first}; give them different names, each with its own row"
            )
        } else if named == first || named == second {
            let other = if named == first { second } else { first };
            format!(
                "a row naming one run file: it names {named}, but {other} has the same name in another folder and would be given this row's values; give {other} its own row, named as it is given to the campaign"
            )
        } else {
            format!(
                "a row naming one run file, but it matches both {first} and {second} (by their name alone, in different folders); give each file its own row, named as it is given to the campaign"
            )
        };
        Error::at_value(
            ErrorKind::Value,
            &self.name,
            self.rows[row].line as u64,
            "file",
            named,
            expected,
        )
    }

    /// Rows naming none of `files`: an error each (a manifest naming a
    /// missing file), the first [`MAX_MISSING_LISTED`] of them, then one
    /// counting the rest.
    pub fn missing(&self, files: &[String]) -> Vec<Error> {
        let given: std::collections::HashSet<&str> = files.iter().map(|f| base_name(f)).collect();
        let mut out = Vec::new();
        let (mut more, mut last_line) = (0usize, 0u64);
        for k in 0..self.rows.len() {
            let file = self.file_of(k);
            if given.contains(base_name(file)) {
                continue;
            }
            let line = self.rows[k].line as u64;
            if out.len() < MAX_MISSING_LISTED {
                out.push(Error::at_value(
                    ErrorKind::Io,
                    &self.name,
                    line,
                    "file",
                    file,
                    "a run file given to the campaign (this one was not among the files)",
                ));
            } else {
                more += 1;
                last_line = line;
            }
        }
        if more > 0 {
            out.push(Error::file(
                ErrorKind::Io,
                &self.name,
                format!(
                    "{more} more rows (up to line {last_line}) name run files not given to the campaign (only the first {MAX_MISSING_LISTED} are listed); expected every row's file among the files, or a manifest of the files given"
                ),
            ));
        }
        out
    }
}

/// The column names a manifest may have, for messages.
const MANIFEST_COLUMNS: &str = "file, and any of serial, direction, rate_deg_s, soak_c, turn_on";

/// Reads a manifest (CSV or JSON, told by its first non-blank character).
pub fn read_manifest(name: &str, bytes: &[u8]) -> Result<Manifest> {
    crate::input::check_manifest_size(name, bytes.len() as u64)?;
    let text = std::str::from_utf8(bytes).map_err(|_| {
        Error::file(
            ErrorKind::NotText,
            name,
            "a manifest in UTF-8 text (CSV or JSON)",
        )
    })?;
    let text = text.trim_start_matches('\u{feff}');
    let mut manifest = Manifest::with_name(name);
    match text.trim_start().chars().next() {
        Some('[') | Some('{') => manifest_json(&mut manifest, text)?,
        Some(_) => manifest_csv(&mut manifest, text)?,
        None => {
            return Err(Error::file(
                ErrorKind::Empty,
                name,
                format!("a manifest with a header ({MANIFEST_COLUMNS}) and one row per run file"),
            ))
        }
    };
    manifest.texts.shrink_to_fit();
    manifest.rows.shrink_to_fit();
    manifest.index()?;
    Ok(manifest)
}

fn normalized_key(key: &str) -> String {
    key.trim().to_lowercase().replace(['_', ' '], "")
}

/// What a manifest column or key (normalised) gives: the file, or a field.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Key {
    File,
    Meta(Field),
}

fn key_of(normalized: &str) -> Option<Key> {
    if matches!(normalized, "file" | "filename" | "path" | "run") {
        Some(Key::File)
    } else {
        field_of(normalized).map(Key::Meta)
    }
}

/// The message of two manifest columns or keys that give the same value.
fn same_key_expected(first: &str, second: &str, key: Key) -> String {
    let what = match key {
        Key::File => "the run file".to_string(),
        Key::Meta(field) => field.comment_key().trim_start_matches("# ").to_string(),
    };
    format!(
        "each value given once: \"{first}\" and \"{second}\" both give {what} (one of the two would be used without a word); keep one"
    )
}

fn manifest_csv(manifest: &mut Manifest, text: &str) -> Result<()> {
    let name = manifest.name.clone();
    let name = name.as_str();
    let delimiter = if text.lines().next().is_some_and(|h| h.contains('\t')) {
        b'\t'
    } else if text
        .lines()
        .next()
        .is_some_and(|h| h.contains(';') && !h.contains(','))
    {
        b';'
    } else {
        b','
    };
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(delimiter)
        .comment(Some(b'#'))
        .flexible(false)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let syntax = |e: csv::Error| {
        let line = e.position().map(|p| p.line()).unwrap_or(1);
        Error::at_line(
            ErrorKind::Syntax,
            name,
            line,
            format!("a CSV manifest with the same number of fields on every row ({e})"),
        )
    };
    let header_line = reader
        .headers()
        .map_err(syntax)?
        .position()
        .map_or(1, |p| p.line());
    // The recognised columns, in order: index, what it gives, its name as
    // written (for messages) and normalised (only these are kept: a header
    // of a million other names costs no more than its record).
    let mut columns: Vec<(usize, Key, String, String)> = Vec::new();
    for (k, h) in reader.headers().map_err(syntax)?.iter().enumerate() {
        let normalized = normalized_key(h);
        let Some(key) = key_of(&normalized) else {
            continue;
        };
        let written = h.trim().to_string();
        // Two columns of one value: the later would win without a word
        // (the file is the first column naming it, as `file` before `run`,
        // unless both are spelt alike). A handful are recognised before
        // one repeats another.
        let clash = columns
            .iter()
            .find(|(_, _, _, other_normalized)| *other_normalized == normalized);
        if let Some((_, _, first, _)) = clash {
            return Err(Error::at_value(
                ErrorKind::Columns,
                name,
                header_line,
                &written,
                &written,
                same_key_expected(first, &written, key),
            ));
        }
        columns.push((k, key, written, normalized));
    }
    let file_column = columns
        .iter()
        .find(|(_, key, _, _)| *key == Key::File)
        .map(|(k, _, _, _)| *k)
        .ok_or_else(|| {
            Error::at_line(
                ErrorKind::Columns,
                name,
                1,
                format!("a header naming the columns {MANIFEST_COLUMNS}"),
            )
        })?;
    let mut record = csv::StringRecord::new();
    loop {
        match reader.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(syntax(e)),
        }
        let line = record.position().map(|p| p.line()).unwrap_or(0);
        let file = record.get(file_column).unwrap_or("");
        if file.is_empty() {
            return Err(Error::at_value(
                ErrorKind::Value,
                name,
                line,
                "file",
                "",
                "the name of a run file",
            ));
        }
        let mut meta = RunMeta::default();
        // Which column gave each field, for a second one giving it too.
        let mut given_by: Vec<(Field, &str)> = Vec::new();
        for (k, key, written, normalized) in &columns {
            let (Key::Meta(_), Some(value)) = (key, record.get(*k)) else {
                continue;
            };
            // A `dir` column of directories is no direction.
            let Some(field) = comment_field(normalized, value) else {
                continue;
            };
            if value.trim().is_empty() {
                continue;
            }
            // Two columns of one value in a row: the later would win
            // without a word.
            if let Some((_, first)) = given_by.iter().find(|(f, _)| *f == field) {
                return Err(Error::at_value(
                    ErrorKind::Columns,
                    name,
                    line,
                    written,
                    value,
                    same_key_expected(first, written, Key::Meta(field)),
                ));
            }
            given_by.push((field, written));
            let place = Place {
                file: name,
                line,
                column: written.clone(),
            };
            meta.set(field, value, &place)?;
        }
        manifest.push(file, line, meta);
    }
    Ok(())
}

/// The JSON manifest's reading, streamed: each run object becomes a row as
/// it is read (no tree of the document is built), and a key given twice in
/// any object is refused.
mod json {
    use super::{key_of, normalized_key, same_key_expected, Field, Key, Manifest, Place, RunMeta};
    use crate::error::{Error, ErrorKind, Result};
    use crate::ingest::comment_field;
    use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
    use std::cell::RefCell;
    use std::collections::HashSet;
    use std::fmt;
    use std::hash::{BuildHasher, Hash, Hasher};

    /// What stopped the reading, beyond JSON syntax: a key given twice (its
    /// line comes from the parser), or an error of its own.
    enum Problem {
        Repeated { path: String, expected: String },
        Done(Error),
    }

    struct State<'m> {
        manifest: &'m mut Manifest,
        problem: Option<Problem>,
    }

    type Shared<'s, 'm> = &'s RefCell<State<'m>>;

    fn stop<E: de::Error>(state: Shared<'_, '_>, problem: Problem) -> E {
        state.borrow_mut().problem = Some(problem);
        E::custom("stopped")
    }

    const SHAPE: &str = "a JSON manifest: a list of run objects, or {\"runs\": [...]}";

    /// The keys of one object, as two 64-bit hashes each (16 bytes a key,
    /// whatever its length).
    struct KeySet {
        seen: HashSet<(u64, u64)>,
        hasher: std::collections::hash_map::RandomState,
    }

    impl KeySet {
        fn new() -> KeySet {
            KeySet {
                seen: HashSet::new(),
                hasher: std::collections::hash_map::RandomState::new(),
            }
        }

        /// Whether `key` is new in this object.
        fn insert(&mut self, key: &str) -> bool {
            let hash = |salt: u8| {
                let mut h = self.hasher.build_hasher();
                salt.hash(&mut h);
                key.hash(&mut h);
                h.finish()
            };
            let pair = (hash(0), hash(1));
            self.seen.insert(pair)
        }
    }

    fn repeated<E: de::Error>(state: Shared<'_, '_>, path: &str, key: &str) -> E {
        stop(
            state,
            Problem::Repeated {
                path: path.to_string(),
                expected: format!(
                    "each key once in an object, but \"{}\" is given again (only one of its values would be used, without a word)",
                    crate::error::shorten_text(key)
                ),
            },
        )
    }

    fn join(path: &str, key: &str) -> String {
        if path.is_empty() {
            key.to_string()
        } else {
            format!("{path}.{key}")
        }
    }

    /// Reads the manifest's JSON `text` into `manifest`'s rows.
    pub(super) fn read(manifest: &mut Manifest, text: &str) -> Result<()> {
        let name = manifest.name.clone();
        let state = RefCell::new(State {
            manifest,
            problem: None,
        });
        let mut deserializer = serde_json::Deserializer::from_str(text);
        let outcome = Top { state: &state }
            .deserialize(&mut deserializer)
            .and_then(|()| deserializer.end());
        let problem = state.into_inner().problem;
        match (outcome, problem) {
            (Ok(()), _) => Ok(()),
            (Err(_), Some(Problem::Done(e))) => Err(e),
            (Err(e), Some(Problem::Repeated { path, expected })) => Err(Error {
                column: Some(path),
                ..Error::at_line(ErrorKind::Syntax, &name, e.line() as u64, expected)
            }),
            (Err(e), None) => Err(Error::at_line(
                ErrorKind::Syntax,
                &name,
                e.line() as u64,
                format!("a JSON manifest, a list of {{\"file\": …, \"serial\": …}} objects ({e})"),
            )),
        }
    }

    /// The document: a list of runs, or an object with `"runs"`.
    struct Top<'s, 'm> {
        state: Shared<'s, 'm>,
    }

    impl<'de> DeserializeSeed<'de> for Top<'_, '_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<(), D::Error> {
            d.deserialize_any(self)
        }
    }

    impl<'de> Visitor<'de> for Top<'_, '_> {
        type Value = ();
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str(SHAPE)
        }
        fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> std::result::Result<(), A::Error> {
            Runs { state: self.state }.visit_seq(seq)
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> std::result::Result<(), A::Error> {
            let mut keys = KeySet::new();
            let mut runs = false;
            while let Some(key) = map.next_key::<String>()? {
                if !keys.insert(&key) {
                    return Err(repeated(self.state, &key, &key));
                }
                if key == "runs" {
                    runs = true;
                    map.next_value_seed(RunsValue { state: self.state })?;
                } else {
                    map.next_value_seed(Skip {
                        state: self.state,
                        path: key,
                    })?;
                }
            }
            if !runs {
                return Err(self.shape());
            }
            Ok(())
        }
        fn visit_bool<E: de::Error>(self, _: bool) -> std::result::Result<(), E> {
            Err(self.shape())
        }
        fn visit_i64<E: de::Error>(self, _: i64) -> std::result::Result<(), E> {
            Err(self.shape())
        }
        fn visit_u64<E: de::Error>(self, _: u64) -> std::result::Result<(), E> {
            Err(self.shape())
        }
        fn visit_f64<E: de::Error>(self, _: f64) -> std::result::Result<(), E> {
            Err(self.shape())
        }
        fn visit_str<E: de::Error>(self, _: &str) -> std::result::Result<(), E> {
            Err(self.shape())
        }
        fn visit_unit<E: de::Error>(self) -> std::result::Result<(), E> {
            Err(self.shape())
        }
    }

    impl Top<'_, '_> {
        fn shape<E: de::Error>(&self) -> E {
            let name = self.state.borrow().manifest.name.clone();
            stop(
                self.state,
                Problem::Done(Error::file(ErrorKind::Syntax, &name, SHAPE)),
            )
        }
    }

    /// The value of `"runs"`: a list, or the document's shape is wrong.
    struct RunsValue<'s, 'm> {
        state: Shared<'s, 'm>,
    }

    impl<'de> DeserializeSeed<'de> for RunsValue<'_, '_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<(), D::Error> {
            let state = self.state;
            // Anything but a list: consumed (its keys checked), then refused.
            match d.deserialize_any(Either { state }) {
                Ok(true) => Ok(()),
                Ok(false) => Err(Top { state }.shape()),
                Err(e) => Err(e),
            }
        }
    }

    /// A list read as the runs (`true`), or any other value skipped (`false`).
    struct Either<'s, 'm> {
        state: Shared<'s, 'm>,
    }

    impl<'de> Visitor<'de> for Either<'_, '_> {
        type Value = bool;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a list of run objects")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> std::result::Result<bool, A::Error> {
            Runs { state: self.state }.visit_seq(seq).map(|()| true)
        }
        fn visit_map<A: MapAccess<'de>>(self, map: A) -> std::result::Result<bool, A::Error> {
            Skip {
                state: self.state,
                path: "runs".into(),
            }
            .visit_map(map)
            .map(|_| false)
        }
        fn visit_bool<E: de::Error>(self, _: bool) -> std::result::Result<bool, E> {
            Ok(false)
        }
        fn visit_i64<E: de::Error>(self, _: i64) -> std::result::Result<bool, E> {
            Ok(false)
        }
        fn visit_u64<E: de::Error>(self, _: u64) -> std::result::Result<bool, E> {
            Ok(false)
        }
        fn visit_f64<E: de::Error>(self, _: f64) -> std::result::Result<bool, E> {
            Ok(false)
        }
        fn visit_str<E: de::Error>(self, _: &str) -> std::result::Result<bool, E> {
            Ok(false)
        }
        fn visit_unit<E: de::Error>(self) -> std::result::Result<bool, E> {
            Ok(false)
        }
    }

    /// The list of run objects.
    struct Runs<'s, 'm> {
        state: Shared<'s, 'm>,
    }

    impl<'de> Runs<'_, '_> {
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<(), A::Error> {
            let mut k = 0usize;
            while seq
                .next_element_seed(Item {
                    state: self.state,
                    k,
                })?
                .is_some()
            {
                k += 1;
            }
            Ok(())
        }
    }

    /// One run object (the `k`-th, 0-based).
    struct Item<'s, 'm> {
        state: Shared<'s, 'm>,
        k: usize,
    }

    impl<'de> DeserializeSeed<'de> for Item<'_, '_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<(), D::Error> {
            let state = self.state;
            let k = self.k;
            match d.deserialize_any(Value {
                state,
                path: format!("runs[{k}]"),
                object: Some(k),
            })? {
                Scalar::Object => Ok(()),
                other => {
                    let name = state.borrow().manifest.name.clone();
                    let place = Place {
                        file: &name,
                        line: k as u64 + 1,
                        column: format!("runs[{k}]."),
                    };
                    Err(stop(
                        state,
                        Problem::Done(
                            place.error(&other.json_text(), "an object {\"file\": …, …}"),
                        ),
                    ))
                }
            }
        }
    }

    /// A value as read: what a key's text is made of.
    enum Scalar {
        Null,
        Text(String),
        Number(serde_json::Number),
        Bool(bool),
        /// A list or an object: its JSON (the first characters).
        Compound(String),
        /// A run object, read into a row.
        Object,
    }

    impl Scalar {
        /// The value's text as the manifest's values are read (a number as
        /// JSON writes it, `20`, `20.0`).
        fn text(&self) -> Option<String> {
            match self {
                Scalar::Null | Scalar::Object => None,
                Scalar::Text(s) => Some(s.clone()),
                Scalar::Number(n) => Some(n.to_string()),
                Scalar::Bool(b) => Some(b.to_string()),
                Scalar::Compound(t) => Some(t.clone()),
            }
        }

        /// The value as compact JSON.
        fn json_text(&self) -> String {
            match self {
                Scalar::Null | Scalar::Object => "null".into(),
                Scalar::Text(s) => serde_json::to_string(s).unwrap_or_default(),
                Scalar::Number(n) => n.to_string(),
                Scalar::Bool(b) => b.to_string(),
                Scalar::Compound(t) => t.clone(),
            }
        }
    }

    /// Characters of a list or object kept for a message (more than the
    /// 60 an error shows).
    const KEPT_CHARS: usize = 200;

    /// A value: scalars as they are, lists and objects as their JSON's
    /// first characters (keys checked); with `object` set, an object is the
    /// run object of that index and read into a row.
    struct Value<'s, 'm> {
        state: Shared<'s, 'm>,
        path: String,
        object: Option<usize>,
    }

    impl<'de> DeserializeSeed<'de> for Value<'_, '_> {
        type Value = Scalar;
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<Scalar, D::Error> {
            d.deserialize_any(self)
        }
    }

    fn keep_text(out: &mut String, part: &str) {
        if out.chars().count() < KEPT_CHARS {
            out.push_str(part);
        }
    }

    impl<'de> Visitor<'de> for Value<'_, '_> {
        type Value = Scalar;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a JSON value")
        }
        fn visit_bool<E: de::Error>(self, v: bool) -> std::result::Result<Scalar, E> {
            Ok(Scalar::Bool(v))
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<Scalar, E> {
            Ok(Scalar::Number(v.into()))
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<Scalar, E> {
            Ok(Scalar::Number(v.into()))
        }
        fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<Scalar, E> {
            Ok(serde_json::Number::from_f64(v).map_or(Scalar::Null, Scalar::Number))
        }
        fn visit_str<E: de::Error>(self, v: &str) -> std::result::Result<Scalar, E> {
            Ok(Scalar::Text(v.to_string()))
        }
        fn visit_string<E: de::Error>(self, v: String) -> std::result::Result<Scalar, E> {
            Ok(Scalar::Text(v))
        }
        fn visit_unit<E: de::Error>(self) -> std::result::Result<Scalar, E> {
            Ok(Scalar::Null)
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<Scalar, A::Error> {
            let mut out = String::from("[");
            let mut k = 0usize;
            while let Some(v) = seq.next_element_seed(Value {
                state: self.state,
                path: format!("{}[{k}]", self.path),
                object: None,
            })? {
                if k > 0 {
                    keep_text(&mut out, ",");
                }
                keep_text(&mut out, &v.json_text());
                k += 1;
            }
            keep_text(&mut out, "]");
            Ok(Scalar::Compound(out))
        }
        fn visit_map<A: MapAccess<'de>>(self, map: A) -> std::result::Result<Scalar, A::Error> {
            match self.object {
                Some(k) => run_object(self.state, k, map).map(|()| Scalar::Object),
                None => Skip {
                    state: self.state,
                    path: self.path,
                }
                .visit_map(map),
            }
        }
    }

    /// A value read only for its keys (a key given twice anywhere is
    /// refused), kept as the first characters of its JSON.
    struct Skip<'s, 'm> {
        state: Shared<'s, 'm>,
        path: String,
    }

    impl<'de> DeserializeSeed<'de> for Skip<'_, '_> {
        type Value = Scalar;
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<Scalar, D::Error> {
            d.deserialize_any(Value {
                state: self.state,
                path: self.path,
                object: None,
            })
        }
    }

    impl<'de> Skip<'_, '_> {
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> std::result::Result<Scalar, A::Error> {
            let mut keys = KeySet::new();
            let mut out = String::from("{");
            let mut first = true;
            while let Some(key) = map.next_key::<String>()? {
                if !keys.insert(&key) {
                    return Err(repeated(self.state, &join(&self.path, &key), &key));
                }
                let v = map.next_value_seed(Skip {
                    state: self.state,
                    path: join(&self.path, &key),
                })?;
                if !first {
                    keep_text(&mut out, ",");
                }
                first = false;
                keep_text(&mut out, &serde_json::to_string(&key).unwrap_or_default());
                keep_text(&mut out, ":");
                keep_text(&mut out, &v.json_text());
            }
            keep_text(&mut out, "}");
            Ok(Scalar::Compound(out))
        }
    }

    /// Run object `k`: its keys (each once, and no two naming one value),
    /// read in their sorted order as before, into a manifest row.
    fn run_object<'de, A: MapAccess<'de>>(
        state: Shared<'_, '_>,
        k: usize,
        mut map: A,
    ) -> std::result::Result<(), A::Error> {
        let path = format!("runs[{k}]");
        let mut keys = KeySet::new();
        let mut known: Vec<(String, Key, Scalar)> = Vec::new();
        while let Some(key) = map.next_key::<String>()? {
            if !keys.insert(&key) {
                return Err(repeated(state, &join(&path, &key), &key));
            }
            let normalized = normalized_key(&key);
            match key_of(&normalized) {
                Some(which) => {
                    // One spelling twice (`serial`, `Serial`), or two names
                    // of the file; two names of a field are told by their
                    // values (a `dir` of directories is no direction).
                    let clash = known.iter().find(|(other, w, _)| {
                        normalized_key(other) == normalized
                            || (*w == Key::File && which == Key::File)
                    });
                    if let Some((other, _, _)) = clash {
                        let expected = same_key_expected(other, &key, which);
                        return Err(stop(
                            state,
                            Problem::Repeated {
                                path: join(&path, &key),
                                expected,
                            },
                        ));
                    }
                    let value = map.next_value_seed(Value {
                        state,
                        path: join(&path, &key),
                        object: None,
                    })?;
                    known.push((key, which, value));
                }
                None => {
                    map.next_value_seed(Skip {
                        state,
                        path: join(&path, &key),
                    })?;
                }
            }
        }
        known.sort_by(|a, b| a.0.cmp(&b.0));
        let name = state.borrow().manifest.name.clone();
        let line = k as u64 + 1;
        let place_of = |key: &str| Place {
            file: &name,
            line,
            column: format!("runs[{k}].{key}"),
        };
        let mut file = None;
        let mut meta = RunMeta::default();
        let mut given_by: Vec<(Field, &str)> = Vec::new();
        for (key, which, value) in &known {
            let Some(text) = value.text() else {
                continue;
            };
            // A list or an object is no name: refused where it would be
            // taken as one (the others refuse it as their value).
            if matches!(value, Scalar::Compound(_))
                && matches!(which, Key::File | Key::Meta(Field::Serial | Field::TurnOn))
            {
                let e = place_of(key).error(&text, "a text or a number, not a JSON list or object");
                return Err(stop(state, Problem::Done(e)));
            }
            match which {
                Key::File => file = Some(text),
                Key::Meta(_) => {
                    // A `dir` of directories is no direction.
                    let Some(field) = comment_field(&normalized_key(key), &text) else {
                        continue;
                    };
                    if text.trim().is_empty() {
                        continue;
                    }
                    if let Some((_, first)) = given_by.iter().find(|(f, _)| *f == field) {
                        let expected = same_key_expected(first, key, Key::Meta(field));
                        return Err(stop(
                            state,
                            Problem::Repeated {
                                path: join(&path, key),
                                expected,
                            },
                        ));
                    }
                    given_by.push((field, key));
                    if let Err(e) = meta.set(field, &text, &place_of(key)) {
                        return Err(stop(state, Problem::Done(e)));
                    }
                }
            }
        }
        let Some(file) = file.filter(|f| !f.is_empty()) else {
            let e = place_of("file").error("", "the name of a run file in \"file\"");
            return Err(stop(state, Problem::Done(e)));
        };
        state.borrow_mut().manifest.push(&file, line, meta);
        Ok(())
    }
}

fn manifest_json(manifest: &mut Manifest, text: &str) -> Result<()> {
    json::read(manifest, text)
}

/// A value with its standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ValueStderr {
    pub value: f64,
    pub stderr: f64,
}

/// One run of a campaign: its metadata, absolute scale factor and terms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignRun {
    pub name: String,
    /// The gyro's serial; runs without one are one gyro, "unnamed".
    pub serial: String,
    pub direction: Direction,
    /// The turntable rate the periods measure, 360/mean period (deg/s).
    pub rate_deg_s: f64,
    /// The rate given in the manifest or file (deg/s).
    pub rate_deg_s_given: Option<f64>,
    pub soak_c: Option<f64>,
    pub turn_on: Option<String>,
    pub revolutions: usize,
    pub duration_s: f64,
    pub kn_pulse_per_arcsec: Option<f64>,
    pub latitude_deg: Option<f64>,
    /// K = K_n·(A + Ω_m·D)/(A + s·Ω_e·D) (pulse/arcsec); null without K_n
    /// (rate runs) or without a latitude.
    pub scale_factor_pulse_per_arcsec: Option<ValueStderr>,
    /// 10⁶·(K/K_n − 1) (ppm).
    pub scale_factor_error_ppm: Option<f64>,
    /// The six pooled terms ([`POOLED_TERMS`], in order): value and
    /// standard error (null without one).
    pub terms: Vec<TermValue>,
    /// The file's own notes (its comment lines disagreeing with each
    /// other, as `analyze` says), then the campaign's.
    pub notes: Vec<String>,
    /// How many of `notes`, the first, are the file's own.
    #[serde(skip)]
    pub file_notes: usize,
}

/// One term of a run with its standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TermValue {
    pub term: &'static str,
    pub value: f64,
    pub stderr: Option<f64>,
}

/// The campaign run of an analysed run, or why it cannot be one (its
/// direction disagrees with the sign of its counts, its given rate with
/// its periods).
pub fn campaign_run(analysis: &RunAnalysis, meta: &RunMeta) -> Result<CampaignRun> {
    let name = analysis.name.as_str();
    let counted = Direction::of_counts(analysis.counts_negated);
    let direction = match meta.direction {
        Some(d) if d != counted && analysis.form != RunForm::TimeRate => {
            return Err(Error::file(
                ErrorKind::Value,
                name,
                format!(
                    "direction {} ({}) disagrees with the sign of the counts: {} counts are a {} run; give the direction that matches the counts, or none (it is taken from their sign)",
                    d.name(),
                    meta.direction_source.as_deref().unwrap_or("given"),
                    if analysis.counts_negated { "negative" } else { "positive" },
                    counted.name()
                ),
            ))
        }
        Some(d) => d,
        None => counted,
    };
    let n = analysis.revolutions();
    let duration_s = analysis.duration_s();
    let rate_deg_s = 360.0 * n as f64 / duration_s;
    if let Some(given) = meta.rate_deg_s {
        if (given / rate_deg_s - 1.0).abs() > RATE_TOLERANCE {
            return Err(Error::file(
                ErrorKind::Value,
                name,
                format!(
                    "turntable rate {} deg/s given, but the periods measure {} deg/s: expected a rate within {}% of the measured one (is the manifest row or the comment line for another file?)",
                    crate::format::given(given),
                    crate::format::sig(rate_deg_s, 6),
                    RATE_TOLERANCE * 100.0
                ),
            ));
        }
    }
    let mut notes = Vec::new();
    let latitude_deg = analysis.earth.map(|e| e.latitude_deg);
    let scale_factor = match (analysis.kn_pulse_per_arcsec, latitude_deg) {
        (Some(kn), Some(latitude)) => {
            let a = ARCSEC_PER_REV * n as f64;
            let known = a + direction.sign() * vertical_earth_rate_deg_h(latitude) * duration_s;
            let k = kn * (a + analysis.mean_rate_deg_h * duration_s) / known;
            let rate_stderr = mean_rate_stderr_deg_h(
                analysis.noise.white_angle_noise_arcsec,
                analysis.noise.random_walk_arcsec2_per_s,
                duration_s,
            );
            Some(ValueStderr {
                value: k,
                stderr: kn * rate_stderr * duration_s / known,
            })
        }
        (None, _) => {
            notes.push("no absolute scale factor: the run has rates, not counts".into());
            None
        }
        (_, None) => {
            notes.push(
                "no absolute scale factor: the Earth rate needs the latitude (--latitude-deg, or a \"# latitude = …\" line)".into(),
            );
            None
        }
    };
    let u = analysis.uncertainty.as_ref();
    let t = &analysis.terms;
    let stderr = |f: fn(&crate::uncertainty::Uncertainties) -> Estimate| u.map(|u| f(u).stderr);
    let values = [
        (t.alpha_per_s, stderr(|u| u.alpha_per_s)),
        (t.thermal_delay_s, stderr(|u| u.thermal_delay_s)),
        (t.dsfc0_ppm, stderr(|u| u.dsfc0_ppm)),
        (t.dsfc1_ppm_per_h, stderr(|u| u.dsfc1_ppm_per_h)),
        (t.dsfc2_ppm, stderr(|u| u.dsfc2_ppm)),
        (t.dtheta_arcsec_per_h, stderr(|u| u.dtheta_arcsec_per_h)),
    ];
    let terms = POOLED_TERMS
        .iter()
        .zip(values)
        .map(|(&term, (value, stderr))| TermValue {
            term,
            value,
            stderr,
        })
        .collect();
    Ok(CampaignRun {
        name: analysis.name.clone(),
        serial: meta.serial.clone().unwrap_or_else(|| "unnamed".into()),
        direction,
        rate_deg_s,
        rate_deg_s_given: meta.rate_deg_s,
        soak_c: meta.soak_c,
        turn_on: meta.turn_on.clone(),
        revolutions: n,
        duration_s,
        kn_pulse_per_arcsec: analysis.kn_pulse_per_arcsec,
        latitude_deg,
        scale_factor_error_ppm: scale_factor
            .zip(analysis.kn_pulse_per_arcsec)
            .map(|(k, kn)| (k.value / kn - 1.0) * PPM),
        scale_factor_pulse_per_arcsec: scale_factor,
        terms,
        notes,
        file_notes: 0,
    })
}

/// One campaign file, read, screened and analysed by the pipeline
/// ([`analyze_file`]); its metadata is the manifest's entry (`given`) over
/// the file's comment lines.
pub fn campaign_file(
    name: &str,
    bytes: &[u8],
    given: Option<&RunMeta>,
    mapping: &ColumnMapping,
    settings: &Settings,
) -> Result<(CampaignRun, RunAnalysis)> {
    let comments = meta_of_comments(name, bytes)?;
    let mut run = read_run(name, bytes, mapping)?;
    // The manifest's value wins over the file's comment line, which is then
    // not checked against the run.
    run.comment_errors.retain(|(field, _)| {
        given.is_none_or(|g| match field {
            Field::Direction => g.direction.is_none(),
            Field::RateDegS => g.rate_deg_s.is_none(),
            _ => true,
        })
    });
    let meta = given.cloned().unwrap_or_default().or(comments);
    let file_notes: Vec<String> = run
        .notes
        .iter()
        .filter(|n| crate::ingest::is_comment_conflict_note(n))
        .cloned()
        .collect();
    let analysis = analyze_run_owned(run, settings)?;
    let mut run = campaign_run(&analysis, &meta)?;
    run.file_notes = file_notes.len();
    run.notes.splice(0..0, file_notes);
    Ok((run, analysis))
}

/// One point of the scale-factor model: a run's y = 10⁶(K/K_ref − 1) (ppm)
/// with what it was measured at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScalePoint {
    pub y_ppm: f64,
    pub rate_deg_s: f64,
    pub direction: Direction,
    pub soak_c: Option<f64>,
}

/// The least-squares scale-factor model of one gyro (see the module's
/// description); each term `None` when the campaign does not vary what it
/// needs, or leaves no degree of freedom.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScaleModel {
    /// μ: the scale factor at the span's middle, mean direction and soak (ppm of K_ref).
    pub offset_ppm: Estimate,
    /// β per deg/s.
    pub rate_slope_ppm_per_deg_s: Option<Estimate>,
    pub nonlinearity_ppm: Option<Estimate>,
    pub asymmetry_ppm: Option<Estimate>,
    pub temperature_coefficient_ppm_per_c: Option<Estimate>,
    /// σ, the run-to-run scatter (ppm), its χ² interval; stderr σ/√(2ν).
    pub between_run_sd_ppm: Option<Estimate>,
    /// The largest |residual| from the least-squares line over the rates
    /// after the direction and temperature terms, IEEE Std 647's reading
    /// (ppm).
    pub max_residual_from_line_ppm: Option<f64>,
    pub degrees_of_freedom: usize,
}

/// Fits the scale-factor model to a gyro's points; `None` for fewer than
/// two points.
pub fn scale_model(points: &[ScalePoint]) -> Option<ScaleModel> {
    let n = points.len();
    if n < 2 {
        return None;
    }
    let mut rates: Vec<f64> = points.iter().map(|p| p.rate_deg_s).collect();
    let distinct_rates = distinct(&mut rates, 1e-3);
    let both = points.iter().any(|p| p.direction == Direction::Cw)
        && points.iter().any(|p| p.direction == Direction::Ccw);
    let all_soaked = points.iter().all(|p| p.soak_c.is_some());
    let mut soaks: Vec<f64> = points.iter().filter_map(|p| p.soak_c).collect();
    let distinct_soaks = if all_soaked {
        distinct(&mut soaks, 1e-6)
    } else {
        0
    };
    let (lo, hi) = (rates[0], rates[rates.len() - 1]);
    let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    let soak_mean = if all_soaked {
        points.iter().filter_map(|p| p.soak_c).sum::<f64>() / n as f64
    } else {
        0.0
    };
    #[derive(PartialEq, Clone, Copy)]
    enum Col {
        One,
        Rate,
        Curve,
        Asym,
        Temp,
    }
    let mut cols = vec![Col::One];
    if distinct_rates >= 2 {
        cols.push(Col::Rate);
    }
    if distinct_rates >= 3 {
        cols.push(Col::Curve);
    }
    if both {
        cols.push(Col::Asym);
    }
    if distinct_soaks >= 2 {
        cols.push(Col::Temp);
    }
    let row_of = |p: &ScalePoint, c: Col| {
        let x = if half > 0.0 {
            (p.rate_deg_s - mid) / half
        } else {
            0.0
        };
        match c {
            Col::One => 1.0,
            Col::Rate => x,
            Col::Curve => x * x,
            Col::Asym => 0.5 * p.direction.sign(),
            Col::Temp => p.soak_c.unwrap_or(soak_mean) - soak_mean,
        }
    };
    let fit =
        |cols: &[Col]| least_squares(points, cols.len(), |p, j| row_of(p, cols[j]), |p| p.y_ppm);
    // A column the design cannot separate (rank) is dropped, last first.
    let mut ls = fit(&cols);
    while ls.is_none() && cols.len() > 1 {
        cols.pop();
        ls = fit(&cols);
    }
    let ls = ls?;
    let dof = n - cols.len();
    let sigma = (dof > 0).then(|| (ls.rss / dof as f64).sqrt());
    let t = (dof > 0).then(|| student_t_quantile(0.975, dof as f64));
    let coefficient = |c: Col, scale: f64| -> Option<Estimate> {
        let j = cols.iter().position(|&k| k == c)?;
        let (s, t) = (sigma?, t?);
        let value = ls.beta[j] * scale;
        let stderr = s * ls.unscaled_sd[j] * scale.abs();
        Some(Estimate {
            value,
            stderr,
            ci95: [value - t * stderr, value + t * stderr],
        })
    };
    let offset_ppm = coefficient(Col::One, 1.0).unwrap_or(Estimate {
        value: ls.beta[0],
        stderr: f64::NAN,
        ci95: [f64::NAN, f64::NAN],
    });
    let between = sigma.map(|s| {
        let nu = dof as f64;
        Estimate {
            value: s,
            stderr: s / (2.0 * nu).sqrt(),
            ci95: [
                s * (nu / chi2_quantile(0.975, nu)).sqrt(),
                s * (nu / chi2_quantile(0.025, nu)).sqrt(),
            ],
        }
    });
    // IEEE reading: residuals of y minus the direction and temperature
    // terms from the least-squares line over the rates.
    let max_residual = (distinct_rates >= 3).then(|| {
        let adjusted: Vec<ScalePoint> = points
            .iter()
            .map(|p| {
                let mut q = *p;
                for (j, &c) in cols.iter().enumerate() {
                    if matches!(c, Col::Asym | Col::Temp) {
                        q.y_ppm -= ls.beta[j] * row_of(p, c);
                    }
                }
                q
            })
            .collect();
        let line = least_squares(
            &adjusted,
            2,
            |p, j| [1.0, p.rate_deg_s - mid][j],
            |p| p.y_ppm,
        );
        line.map_or(f64::NAN, |l| {
            adjusted
                .iter()
                .map(|p| (p.y_ppm - l.beta[0] - l.beta[1] * (p.rate_deg_s - mid)).abs())
                .fold(0.0, f64::max)
        })
    });
    Some(ScaleModel {
        offset_ppm,
        rate_slope_ppm_per_deg_s: coefficient(Col::Rate, if half > 0.0 { 1.0 / half } else { 0.0 }),
        nonlinearity_ppm: coefficient(Col::Curve, 1.0),
        asymmetry_ppm: coefficient(Col::Asym, 1.0),
        temperature_coefficient_ppm_per_c: coefficient(Col::Temp, 1.0),
        between_run_sd_ppm: between,
        max_residual_from_line_ppm: max_residual,
        degrees_of_freedom: dof,
    })
}

/// Sorts `values` and counts those apart by more than `tolerance`
/// (relative to the largest magnitude).
fn distinct(values: &mut [f64], tolerance: f64) -> usize {
    values.sort_by(f64::total_cmp);
    let scale = values.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1.0);
    let mut count = 0;
    let mut last = f64::NEG_INFINITY;
    for &v in values.iter() {
        if v - last > tolerance * scale {
            count += 1;
            last = v;
        }
    }
    count
}

/// An ordinary least-squares solution by QR ([`StreamingQr`]).
struct LeastSquares {
    beta: Vec<f64>,
    rss: f64,
    /// √((XᵀX)⁻¹)_jj: the coefficient's standard error per unit σ.
    unscaled_sd: Vec<f64>,
}

/// Least squares of y(p) on the `width` columns x(p, j); `None` when the
/// columns are (numerically) dependent.
fn least_squares<P>(
    points: &[P],
    width: usize,
    x: impl Fn(&P, usize) -> f64,
    y: impl Fn(&P) -> f64,
) -> Option<LeastSquares> {
    if points.len() < width {
        return None;
    }
    let mut qr = StreamingQr::new(width + 1);
    let mut row = vec![0.0; width + 1];
    let mut column_norm = vec![0.0f64; width];
    for p in points {
        for j in 0..width {
            row[j] = x(p, j);
            column_norm[j] += row[j] * row[j];
        }
        row[width] = y(p);
        qr.push_row(&row);
    }
    let r = qr.finish();
    for j in 0..width {
        if !(r[(j, j)].abs() > 1e-9 * column_norm[j].sqrt()) {
            return None;
        }
    }
    let rp = r.view((0, 0), (width, width)).into_owned();
    let qty = r.view((0, width), (width, 1)).into_owned();
    let beta = rp.solve_upper_triangular(&qty)?;
    let r_inv = rp.solve_upper_triangular(&nalgebra::DMatrix::identity(width, width))?;
    // (XᵀX)⁻¹ = R⁻¹R⁻ᵀ: its diagonal is the squared row norms of R⁻¹.
    let unscaled_sd = (0..width).map(|j| r_inv.row(j).norm()).collect();
    Some(LeastSquares {
        beta: beta.iter().copied().collect(),
        rss: r[(width, width)] * r[(width, width)],
        unscaled_sd,
    })
}

/// A random-effects pooled estimate of one term over a gyro's runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pooled {
    pub pooled: f64,
    pub stderr: f64,
    /// Knapp–Hartung t interval (k − 1 degrees of freedom).
    pub ci95: [f64; 2],
    /// τ, Paule–Mandel.
    pub between_run_sd: f64,
    /// Q-profile interval of τ.
    pub between_run_sd_ci95: [f64; 2],
    /// √ of the typical within-run variance.
    pub within_run_sd: f64,
    /// I² (0 to 1): the share of the spread that is between runs.
    pub i2: f64,
    /// Cochran's Q (fixed-effect weights) and its χ²_{k−1} p-value.
    pub q: f64,
    pub q_p_value: f64,
    pub runs: usize,
    /// For α and 1/α: the pool on the ln scale ([`pool_ln`]), from which
    /// the fields above are derived; `None` for a term pooled as it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ln: Option<LnPooled>,
    /// Runs left out: their weight 1/(s² + τ²) was under
    /// [`NEGLIGIBLE_WEIGHT`] of the largest (a run that does not determine
    /// the term, such as 1/α = 2.9e6 ± 3.3e9 s, adds nothing to the pooled
    /// value but would add a degree of freedom to its t interval).
    #[serde(skip_serializing_if = "is_zero")]
    pub left_out: usize,
}

/// A pool of ln α (dimensionless): μ, its standard error and interval,
/// τ, I²-free summary of the scale the α and 1/α pools are derived from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LnPooled {
    pub pooled: f64,
    pub stderr: f64,
    pub ci95: [f64; 2],
    pub between_run_sd: f64,
}

/// α and 1/α pooled as one quantity: ln α_i with σ_i/α_i (the same for
/// ln(1/α) = −ln α), so both pools hold the same runs. Returns the pools
/// of α and of 1/α, each exp(±μ) with its interval transformed and its
/// standard errors and spreads by the delta method (value × the ln-scale
/// σ); `None` for fewer than two usable runs (α ≤ 0 is not usable).
pub fn pool_ln(alpha_per_s: &[f64], stderr_per_s: &[f64]) -> Option<(Pooled, Pooled)> {
    let (ln_alpha, ln_stderr) = ln_alpha(alpha_per_s, stderr_per_s);
    let ln = pool(&ln_alpha, &ln_stderr)?;
    Some((exp_of_pool(&ln, 1.0), exp_of_pool(&ln, -1.0)))
}

/// The pool of exp(sign·x) from the pool of x (see [`pool_ln`]).
fn exp_of_pool(ln: &Pooled, sign: f64) -> Pooled {
    let value = (sign * ln.pooled).exp();
    let ends = [(sign * ln.ci95[0]).exp(), (sign * ln.ci95[1]).exp()];
    Pooled {
        pooled: value,
        stderr: value * ln.stderr,
        ci95: [ends[0].min(ends[1]), ends[0].max(ends[1])],
        between_run_sd: value * ln.between_run_sd,
        between_run_sd_ci95: ln.between_run_sd_ci95.map(|t| value * t),
        within_run_sd: value * ln.within_run_sd,
        ln: Some(LnPooled {
            pooled: ln.pooled,
            stderr: ln.stderr,
            ci95: ln.ci95,
            between_run_sd: ln.between_run_sd,
        }),
        ..*ln
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Share of the largest weight below which a run is left out of a pool.
pub const NEGLIGIBLE_WEIGHT: f64 = 0.01;

/// The generalised Q(τ²) = Σ w(y − μ_w)² with w = 1/(s² + τ²), and μ_w, Σw.
fn generalised_q(y: &[f64], s: &[f64], tau2: f64) -> (f64, f64, f64) {
    let w: Vec<f64> = s.iter().map(|s| 1.0 / (s * s + tau2)).collect();
    let sw: f64 = w.iter().sum();
    let mu = w.iter().zip(y).map(|(w, y)| w * y).sum::<f64>() / sw;
    let q = w.iter().zip(y).map(|(w, y)| w * (y - mu) * (y - mu)).sum();
    (q, mu, sw)
}

/// The τ² ≥ 0 at which Q(τ²) = target (Q decreases in τ²); 0 when Q(0)
/// is already at or below it.
fn tau2_at(y: &[f64], s: &[f64], target: f64) -> f64 {
    if generalised_q(y, s, 0.0).0 <= target {
        return 0.0;
    }
    let k = y.len() as f64;
    let mean = y.iter().sum::<f64>() / k;
    let spread = y
        .iter()
        .map(|v| (v - mean).powi(2))
        .sum::<f64>()
        .max(f64::MIN_POSITIVE);
    let mut hi = spread / target.max(1e-3) + s.iter().fold(0.0f64, |m, s| m.max(s * s));
    while generalised_q(y, s, hi).0 > target {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if generalised_q(y, s, mid).0 > target {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-14 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Which runs a [`pool`] of `values` holds: those with a finite value and
/// a positive finite standard error, less those of negligible weight
/// 1/(s² + τ²) (under [`NEGLIGIBLE_WEIGHT`] of the largest at the τ² of
/// all usable runs).
pub fn pooled_runs(values: &[f64], stderrs: &[f64]) -> Vec<bool> {
    let mut keep: Vec<bool> = values
        .iter()
        .zip(stderrs)
        .map(|(v, s)| v.is_finite() && s.is_finite() && *s > 0.0)
        .collect();
    let pick = |x: &[f64], keep: &[bool]| -> Vec<f64> {
        x.iter()
            .zip(keep)
            .filter(|(_, &k)| k)
            .map(|(x, _)| *x)
            .collect()
    };
    let (y, s) = (pick(values, &keep), pick(stderrs, &keep));
    if y.len() < 2 {
        return keep;
    }
    let tau2 = tau2_at(&y, &s, (y.len() - 1) as f64);
    let weight = |s: f64| 1.0 / (s * s + tau2);
    let w_max = s.iter().map(|&s| weight(s)).fold(0.0, f64::max);
    for (k, s) in keep.iter_mut().zip(stderrs) {
        *k = *k && weight(*s) >= NEGLIGIBLE_WEIGHT * w_max;
    }
    keep
}

/// The ln α and its standard error σ_α/α of each run (NaN for α ≤ 0),
/// what [`pool_ln`] pools.
pub fn ln_alpha(alpha_per_s: &[f64], stderr_per_s: &[f64]) -> (Vec<f64>, Vec<f64>) {
    alpha_per_s
        .iter()
        .zip(stderr_per_s)
        .map(|(&a, &s)| {
            if a > 0.0 {
                (a.ln(), s / a)
            } else {
                (f64::NAN, f64::NAN)
            }
        })
        .unzip()
}

/// Pools values with their standard errors (random effects, see the
/// module's description); `None` for fewer than two usable runs (finite
/// value, positive finite standard error).
pub fn pool(values: &[f64], stderrs: &[f64]) -> Option<Pooled> {
    let usable = |(v, s): (&f64, &f64)| v.is_finite() && s.is_finite() && *s > 0.0;
    let in_pool = pooled_runs(values, stderrs);
    let pick = |x: &[f64]| -> Vec<f64> {
        x.iter()
            .zip(&in_pool)
            .filter(|(_, &k)| k)
            .map(|(x, _)| *x)
            .collect()
    };
    let (y, s) = (pick(values), pick(stderrs));
    let left_out = values.iter().zip(stderrs).filter(|&r| usable(r)).count() - y.len();
    let k = y.len();
    if k < 2 {
        return None;
    }
    let df = (k - 1) as f64;
    let (q_fixed, _, _) = generalised_q(&y, &s, 0.0);
    let tau2 = tau2_at(&y, &s, df);
    let (q_at, mu, sw) = generalised_q(&y, &s, tau2);
    let stderr = (q_at / df).max(1.0).sqrt() / sw.sqrt();
    let t = student_t_quantile(0.975, df);
    let w: Vec<f64> = s.iter().map(|s| 1.0 / (s * s)).collect();
    let (sw0, sw0_2) = (w.iter().sum::<f64>(), w.iter().map(|w| w * w).sum::<f64>());
    let typical = df * sw0 / (sw0 * sw0 - sw0_2);
    let (_, q_p_value) = crate::stats::gamma_pq(0.5 * df, 0.5 * q_fixed);
    Some(Pooled {
        pooled: mu,
        stderr,
        ci95: [mu - t * stderr, mu + t * stderr],
        between_run_sd: tau2.sqrt(),
        between_run_sd_ci95: [
            tau2_at(&y, &s, chi2_quantile(0.975, df)).sqrt(),
            tau2_at(&y, &s, chi2_quantile(0.025, df)).sqrt(),
        ],
        within_run_sd: typical.sqrt(),
        i2: if q_fixed > df {
            (q_fixed - df) / q_fixed
        } else {
            0.0
        },
        q: q_fixed,
        q_p_value,
        runs: k,
        ln: None,
        left_out,
    })
}

/// Everything reported for one gyro (keys as the campaign document's).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GyroSummary {
    pub serial: String,
    pub runs: Vec<String>,
    /// The mean scale factor over the gyro's runs (pulse/arcsec): the
    /// model's μ as K_ref·(1 + μ·10⁻⁶).
    pub scale_factor_pulse_per_arcsec: Option<ValueStderr>,
    pub nonlinearity_ppm: Option<Estimate>,
    pub asymmetry_ppm: Option<Estimate>,
    pub temperature_coefficient_ppm_per_c: Option<Estimate>,
    pub rate_slope_ppm_per_deg_s: Option<Estimate>,
    pub between_run_sd_ppm: Option<Estimate>,
    pub max_residual_from_line_ppm: Option<f64>,
    pub degrees_of_freedom: Option<usize>,
    pub rates_deg_s: Vec<f64>,
    pub directions: Vec<Direction>,
    pub soaks_c: Vec<f64>,
    /// `{alpha_per_s: {pooled, ci95, between_run_sd, within_run_sd, i2, …}, …}`.
    pub repeatability: serde_json::Map<String, serde_json::Value>,
    #[serde(skip)]
    pub pooled: Vec<(&'static str, Option<Pooled>)>,
}

/// The summary of one gyro's runs.
pub fn gyro_summary(serial: &str, runs: &[&CampaignRun]) -> GyroSummary {
    let with_k: Vec<&&CampaignRun> = runs
        .iter()
        .filter(|r| r.scale_factor_pulse_per_arcsec.is_some())
        .collect();
    let k_ref = with_k.first().and_then(|r| r.kn_pulse_per_arcsec);
    let points: Vec<ScalePoint> = match k_ref {
        Some(k_ref) => with_k
            .iter()
            .filter_map(|r| {
                Some(ScalePoint {
                    y_ppm: (r.scale_factor_pulse_per_arcsec?.value / k_ref - 1.0) * PPM,
                    rate_deg_s: r.rate_deg_s,
                    direction: r.direction,
                    soak_c: r.soak_c,
                })
            })
            .collect(),
        None => Vec::new(),
    };
    let model = scale_model(&points);
    let scale_factor = match (k_ref, &model, with_k.as_slice()) {
        (Some(k_ref), Some(m), _) if m.offset_ppm.stderr.is_finite() => Some(ValueStderr {
            value: k_ref * (1.0 + m.offset_ppm.value / PPM),
            stderr: k_ref * m.offset_ppm.stderr / PPM,
        }),
        (_, _, [only]) => only.scale_factor_pulse_per_arcsec,
        _ => None,
    };
    let column = |j: usize| -> (Vec<f64>, Vec<f64>) {
        runs.iter()
            .map(|r| (r.terms[j].value, r.terms[j].stderr.unwrap_or(f64::NAN)))
            .unzip()
    };
    // α and 1/α: one pool of ln α, so that both hold the same runs and
    // 1/α is the reciprocal of α (POOLED_TERMS[0] is α).
    let (alpha, delay) = {
        let (v, s) = column(0);
        pool_ln(&v, &s).unzip()
    };
    let pooled: Vec<(&'static str, Option<Pooled>)> = POOLED_TERMS
        .iter()
        .enumerate()
        .map(|(j, &term)| {
            let mut pooled = match term {
                "alpha_per_s" => alpha,
                "thermal_delay_s" => delay,
                _ => {
                    let (v, s) = column(j);
                    pool(&v, &s)
                }
            };
            // α and 1/α are positive: the t interval's lower end is held at 0.
            if let Some(p) = pooled.as_mut().filter(|_| POSITIVE_TERMS.contains(&term)) {
                p.ci95[0] = p.ci95[0].max(0.0);
            }
            (term, pooled)
        })
        .collect();
    let repeatability = pooled
        .iter()
        .map(|(term, p)| {
            (
                term.to_string(),
                serde_json::to_value(p).unwrap_or(serde_json::Value::Null),
            )
        })
        .collect();
    let mut rates: Vec<f64> = runs.iter().map(|r| r.rate_deg_s).collect();
    rates.sort_by(f64::total_cmp);
    rates.dedup_by(|a, b| (*a - *b).abs() <= 1e-3 * b.abs());
    let mut directions: Vec<Direction> = runs.iter().map(|r| r.direction).collect();
    directions.sort();
    directions.dedup();
    let mut soaks: Vec<f64> = runs.iter().filter_map(|r| r.soak_c).collect();
    soaks.sort_by(f64::total_cmp);
    soaks.dedup();
    let pick = |f: fn(&ScaleModel) -> Option<Estimate>| model.as_ref().and_then(f);
    GyroSummary {
        serial: serial.to_string(),
        runs: runs.iter().map(|r| r.name.clone()).collect(),
        scale_factor_pulse_per_arcsec: scale_factor,
        nonlinearity_ppm: pick(|m| m.nonlinearity_ppm),
        asymmetry_ppm: pick(|m| m.asymmetry_ppm),
        temperature_coefficient_ppm_per_c: pick(|m| m.temperature_coefficient_ppm_per_c),
        rate_slope_ppm_per_deg_s: pick(|m| m.rate_slope_ppm_per_deg_s),
        between_run_sd_ppm: pick(|m| m.between_run_sd_ppm),
        max_residual_from_line_ppm: model.as_ref().and_then(|m| m.max_residual_from_line_ppm),
        degrees_of_freedom: model.as_ref().map(|m| m.degrees_of_freedom),
        rates_deg_s: rates,
        directions,
        soaks_c: soaks,
        repeatability,
        pooled,
    }
}

/// One gyro's point on a control chart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChartPoint {
    pub serial: String,
    pub value: f64,
    /// Outside the limits.
    pub outlier: bool,
}

/// A control chart of one term across gyros: centre line (median), limits
/// median ± 3 × 1.4826 × MAD (× 1.2533 × the mean absolute deviation where
/// the MAD is 0), the points and which are outside.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControlChart {
    pub term: String,
    pub center: f64,
    pub limits: [f64; 2],
    pub points: Vec<ChartPoint>,
    /// Whether points outside the limits are flagged: only from
    /// [`MIN_GYROS_TO_FLAG`] gyros on; below that the limits are drawn for
    /// reference and no point is an outlier, wherever it lies.
    pub flags_outliers: bool,
    /// Charted on the ln scale (α and 1/α, which cannot be negative): the
    /// centre and limits are exp of the ln values' median ± 3 robust σ, so
    /// the lower limit is above 0 and the limits are a factor apart.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub log_scale: bool,
}

/// Robust control limits: 3 normal-equivalent MADs around the median.
pub const CONTROL_LIMIT_SIGMAS: f64 = 3.0;

/// Gyros needed before a point is flagged: the MAD of fewer is too
/// uncertain a σ (of 4 normal values it is below half the true σ one time
/// in four), so smaller fleets get the chart without flags.
pub const MIN_GYROS_TO_FLAG: usize = 6;

/// The control chart of `values` (serial, value), `None` for fewer than
/// three gyros (no spread to chart against).
pub fn control_chart(term: &str, values: &[(String, f64)]) -> Option<ControlChart> {
    let finite: Vec<&(String, f64)> = values.iter().filter(|(_, v)| v.is_finite()).collect();
    if finite.len() < 3 {
        return None;
    }
    let mut v: Vec<f64> = finite.iter().map(|(_, v)| *v).collect();
    let center = median(&mut v);
    let mut dev: Vec<f64> = v.iter().map(|x| (x - center).abs()).collect();
    let mean_deviation = dev.iter().sum::<f64>() / dev.len() as f64;
    // Where more than half the gyros give the same value the MAD is 0 and
    // would make the limits a line: then the mean absolute deviation from
    // the median (× √(π/2), its normal σ) sets them.
    let sigma = match 1.4826 * median(&mut dev) {
        mad if mad > 0.0 => mad,
        _ => (std::f64::consts::PI / 2.0).sqrt() * mean_deviation,
    };
    let half = CONTROL_LIMIT_SIGMAS * sigma;
    let limits = [center - half, center + half];
    let flags_outliers = finite.len() >= MIN_GYROS_TO_FLAG;
    Some(ControlChart {
        term: term.to_string(),
        center,
        limits,
        points: finite
            .iter()
            .map(|(serial, value)| ChartPoint {
                serial: serial.clone(),
                value: *value,
                outlier: flags_outliers
                    && sigma > 0.0
                    && (*value < limits[0] || *value > limits[1]),
            })
            .collect(),
        flags_outliers,
        log_scale: false,
    })
}

/// The control chart of positive `values` on the ln scale (see
/// [`ControlChart::log_scale`]); values ≤ 0 are left off.
pub fn control_chart_ln(term: &str, values: &[(String, f64)]) -> Option<ControlChart> {
    let positive: Vec<&(String, f64)> = values.iter().filter(|(_, v)| *v > 0.0).collect();
    let ln: Vec<(String, f64)> = positive.iter().map(|(s, v)| (s.clone(), v.ln())).collect();
    let mut chart = control_chart(term, &ln)?;
    chart.center = chart.center.exp();
    chart.limits = chart.limits.map(f64::exp);
    // The points as given (ln and exp would not give them back exactly).
    for (p, (_, v)) in chart.points.iter_mut().zip(&positive) {
        p.value = *v;
    }
    chart.log_scale = true;
    Some(chart)
}

/// The whole campaign: gyros (in order of first appearance), runs, the
/// across-gyro charts, and every file that failed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Campaign {
    pub format: &'static str,
    pub gyros: Vec<GyroSummary>,
    pub runs: Vec<CampaignRun>,
    pub errors: Vec<Error>,
    /// One chart per gyro-level term (scale factor error, nonlinearity,
    /// asymmetry, temperature coefficient, between-run sd, the pooled
    /// terms); only with three or more gyros.
    pub charts: Vec<ControlChart>,
}

/// The campaign of its runs and errors.
pub fn campaign(runs: Vec<CampaignRun>, errors: Vec<Error>) -> Campaign {
    let mut serials: Vec<&str> = Vec::new();
    for r in &runs {
        if !serials.contains(&r.serial.as_str()) {
            serials.push(&r.serial);
        }
    }
    let gyros: Vec<GyroSummary> = serials
        .iter()
        .map(|s| {
            let own: Vec<&CampaignRun> = runs.iter().filter(|r| r.serial == *s).collect();
            gyro_summary(s, &own)
        })
        .collect();
    let charts = charts_of(&gyros);
    Campaign {
        format: CAMPAIGN_FORMAT,
        gyros,
        runs,
        errors,
        charts,
    }
}

/// The gyro-level values charted across gyros, by term.
pub fn chart_values(g: &GyroSummary) -> Vec<(String, Option<f64>)> {
    let est = |e: Option<Estimate>| e.map(|e| e.value);
    let mut out = vec![
        (
            "scale_factor_pulse_per_arcsec".to_string(),
            g.scale_factor_pulse_per_arcsec.map(|k| k.value),
        ),
        ("nonlinearity_ppm".into(), est(g.nonlinearity_ppm)),
        ("asymmetry_ppm".into(), est(g.asymmetry_ppm)),
        (
            "temperature_coefficient_ppm_per_c".into(),
            est(g.temperature_coefficient_ppm_per_c),
        ),
        ("between_run_sd_ppm".into(), est(g.between_run_sd_ppm)),
    ];
    for (term, p) in &g.pooled {
        out.push((term.to_string(), p.map(|p| p.pooled)));
    }
    out
}

fn charts_of(gyros: &[GyroSummary]) -> Vec<ControlChart> {
    let per_gyro: Vec<Vec<(String, Option<f64>)>> = gyros.iter().map(chart_values).collect();
    let Some(first) = per_gyro.first() else {
        return Vec::new();
    };
    (0..first.len())
        .filter_map(|j| {
            let values: Vec<(String, f64)> = gyros
                .iter()
                .zip(&per_gyro)
                .filter_map(|(g, v)| v[j].1.map(|x| (g.serial.clone(), x)))
                .collect();
            let term = first[j].0.as_str();
            if POSITIVE_TERMS.contains(&term) {
                control_chart_ln(term, &values)
            } else {
                control_chart(term, &values)
            }
        })
        .collect()
}

impl Campaign {
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_manifest_value_wins_over_a_contradicting_comment_line() {
        let spec = crate::simulate::SimulationSpec {
            revolutions: 3000,
            ..crate::simulate::SimulationSpec::paper_like(2)
        };
        // A comment block copied from a counter-clockwise run at 100 deg/s
        // above a clockwise run at 243 deg/s.
        let text = format!(
            "# direction = ccw\n# rate_deg_s = 100\n{}",
            crate::simulate::simulate(&spec).to_csv()
        );
        let (mapping, settings) = (ColumnMapping::default(), Settings::default());
        let alone = campaign_file("copied.csv", text.as_bytes(), None, &mapping, &settings);
        let e = alone.expect_err("refused without a manifest");
        assert_eq!(
            (e.line, e.column.as_deref()),
            (Some(1), Some("# direction")),
            "{e}"
        );
        let manifest = RunMeta {
            direction: Some(Direction::Cw),
            rate_deg_s: Some(243.2),
            ..RunMeta::default()
        };
        let (run, _) = campaign_file(
            "copied.csv",
            text.as_bytes(),
            Some(&manifest),
            &mapping,
            &settings,
        )
        .expect("the manifest's values win");
        assert_eq!(run.direction, Direction::Cw);
    }

    #[test]
    fn a_run_of_negligible_weight_is_left_out_of_the_pool() {
        let (values, stderrs) = ([1500.0, 1530.0, 1560.0], [100.0, 120.0, 110.0]);
        let three = pool(&values, &stderrs).unwrap();
        assert_eq!((three.runs, three.left_out), (3, 0));
        // A fourth run that does not determine the term (1/α = 2.9e6 ±
        // 3.3e9 s): the same pooled value and interval, not a narrower one.
        let four = pool(
            &[1500.0, 1530.0, 1560.0, 2.9e6],
            &[100.0, 120.0, 110.0, 3.3e9],
        )
        .unwrap();
        assert_eq!((four.runs, four.left_out), (3, 1));
        assert_eq!(four.ci95, three.ci95);
    }

    #[test]
    fn directions_read_as_words_and_signs() {
        for t in ["cw", "CW", "clockwise", "+1"] {
            assert_eq!(Direction::from_text(t), Some(Direction::Cw), "{t}");
        }
        for t in ["ccw", "Counter-Clockwise", "anticlockwise", "-1", "ACW"] {
            assert_eq!(Direction::from_text(t), Some(Direction::Ccw), "{t}");
        }
        for t in ["", "up", "2", "cww"] {
            assert_eq!(Direction::from_text(t), None, "{t}");
        }
    }

    #[test]
    fn comment_lines_give_the_metadata_and_name_bad_values() {
        let text = b"# serial = RLG-07\n# direction: ccw\n# soak_c = 60 C\n# rate_deg_s = 200\ntime_s,count\n";
        let m = meta_of_comments("a.csv", text).unwrap();
        assert_eq!(m.serial.as_deref(), Some("RLG-07"));
        assert_eq!(m.direction, Some(Direction::Ccw));
        assert_eq!(m.soak_c, Some(60.0));
        assert_eq!(m.rate_deg_s, Some(200.0));
        let e = meta_of_comments("a.csv", b"# kn = 2\n# direction = up\n").unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("a.csv")
                && text.contains("line 2")
                && text.contains("up")
                && text.contains("ccw"),
            "{text}"
        );
        let e = meta_of_comments("b.csv", b"# soak_c = hot\n").unwrap_err();
        assert!(
            e.to_string().contains("hot") && e.to_string().contains("°C"),
            "{e}"
        );
    }

    #[test]
    fn manifests_read_as_csv_and_json_with_errors_naming_the_line() {
        let csv = b"file,serial,direction,soak_c\na.csv,G1,cw,20\nb.csv,G1,ccw,60\n";
        let m = read_manifest("m.csv", csv).unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(m.entry(1).meta.direction, Some(Direction::Ccw));
        assert_eq!(m.entry_for("dir/b.csv").map(|e| e.line), Some(3));
        let missing = m.missing(&["a.csv".into()]);
        assert_eq!(missing.len(), 1);
        assert!(missing[0].to_string().contains("b.csv"), "{}", missing[0]);
        let json =
            br#"{"runs": [{"file": "a.csv", "serial": "G2", "soak_c": 25, "direction": "-1"}]}"#;
        let m = read_manifest("m.json", json).unwrap();
        assert_eq!(m.entry(0).meta.soak_c, Some(25.0));
        assert_eq!(m.entry(0).meta.direction, Some(Direction::Ccw));
        let e = read_manifest("m.csv", b"file,direction\na.csv,sideways\n").unwrap_err();
        assert!(
            e.to_string().contains("line 2") && e.to_string().contains("sideways"),
            "{e}"
        );
        let e = read_manifest("m.csv", b"name,serial\na.csv,G1\n").unwrap_err();
        assert!(e.to_string().contains("file"), "{e}");
    }

    #[test]
    fn scale_model_recovers_exact_terms() {
        // y = 3 + 0.01·(r − 250) + 2·x² + 1.5·s/2 + 0.05·(T − T̄), plus a
        // small alternating scatter.
        let mut points = Vec::new();
        let mut k = 0;
        for &rate in &[100.0, 250.0, 400.0] {
            for dir in [Direction::Cw, Direction::Ccw] {
                for &soak in &[-20.0, 20.0, 60.0] {
                    let x: f64 = (rate - 250.0) / 150.0;
                    let scatter = if k % 2 == 0 { 1e-3 } else { -1e-3 };
                    k += 1;
                    points.push(ScalePoint {
                        y_ppm: 3.0
                            + 0.01 * (rate - 250.0)
                            + 2.0 * x * x
                            + 0.75 * dir.sign()
                            + 0.05 * (soak - 20.0)
                            + scatter,
                        rate_deg_s: rate,
                        direction: dir,
                        soak_c: Some(soak),
                    });
                }
            }
        }
        let m = scale_model(&points).unwrap();
        assert!((m.nonlinearity_ppm.unwrap().value - 2.0).abs() < 1e-2);
        assert!((m.asymmetry_ppm.unwrap().value - 1.5).abs() < 1e-2);
        assert!((m.temperature_coefficient_ppm_per_c.unwrap().value - 0.05).abs() < 1e-4);
        assert!((m.rate_slope_ppm_per_deg_s.unwrap().value - 0.01).abs() < 1e-4);
        assert_eq!(m.degrees_of_freedom, 18 - 5);
        // One rate, one direction: only the offset and σ.
        let flat: Vec<ScalePoint> = points
            .iter()
            .filter(|p| p.rate_deg_s == 100.0 && p.direction == Direction::Cw)
            .copied()
            .map(|mut p| {
                p.soak_c = None;
                p
            })
            .collect();
        let m = scale_model(&flat).unwrap();
        assert!(
            m.nonlinearity_ppm.is_none()
                && m.asymmetry_ppm.is_none()
                && m.temperature_coefficient_ppm_per_c.is_none()
        );
        assert!(m.between_run_sd_ppm.is_some());
    }

    #[test]
    fn pooling_without_spread_is_the_weighted_mean() {
        let p = pool(&[1.0, 1.0, 1.0], &[0.1, 0.2, 0.3]).unwrap();
        assert_eq!(p.between_run_sd, 0.0);
        assert_eq!(p.i2, 0.0);
        assert!((p.pooled - 1.0).abs() < 1e-12);
        assert!(pool(&[1.0], &[0.1]).is_none());
        assert!(pool(&[1.0, f64::NAN], &[0.1, 0.1]).is_none());
    }

    #[test]
    fn alpha_and_its_delay_are_one_pool_of_ln_alpha() {
        // Equal σ of ln α (10% each): the pooled ln α is the plain mean of
        // ln 0.001 and ln 0.004, whatever τ, so α is their geometric mean
        // √(0.001 · 0.004) = 0.002 1/s and 1/α = 500 s; α ≤ 0 is unusable.
        let alpha = [0.001, 0.004, -0.001];
        let sigma = [0.0001, 0.0004, 0.0001];
        let (a, d) = pool_ln(&alpha, &sigma).unwrap();
        assert!((a.pooled - 0.002).abs() < 1e-15, "{a:?}");
        assert!((d.pooled - 500.0).abs() < 1e-9, "{d:?}");
        assert_eq!((a.runs, d.runs), (2, 2));
        // The intervals are each other's reciprocals, the lower end above 0.
        assert!((a.ci95[0] * d.ci95[1] - 1.0).abs() < 1e-12);
        assert!((a.ci95[1] * d.ci95[0] - 1.0).abs() < 1e-12);
        assert!(a.ci95[0] > 0.0 && d.ci95[0] > 0.0);
        assert!((a.stderr / a.pooled - a.ln.unwrap().stderr).abs() < 1e-15);
    }

    #[test]
    fn a_positive_quantity_is_charted_on_the_ln_scale() {
        // ln of 1, 10, 100: median ln 10, MAD ln 10; the limits are
        // 10 ÷× 10^(3 · 1.4826), their product 10² and both above 0.
        let values: Vec<(String, f64)> = [1.0, 10.0, 100.0]
            .iter()
            .enumerate()
            .map(|(k, v)| (format!("G{k}"), *v))
            .collect();
        let c = control_chart_ln("thermal_delay_s", &values).unwrap();
        assert!(c.log_scale);
        assert!((c.center - 10.0).abs() < 1e-12);
        assert!(c.limits[0] > 0.0);
        assert!((c.limits[0] * c.limits[1] - 100.0).abs() < 1e-9);
        assert!((c.limits[1] / 10f64.powf(1.0 + 3.0 * 1.4826) - 1.0).abs() < 1e-12);
        assert_eq!(c.points[2].value, 100.0);
    }

    #[test]
    fn control_chart_flags_the_gyro_far_out() {
        let values: Vec<(String, f64)> = [1.0, 1.1, 0.9, 1.05, 0.95, 5.0]
            .iter()
            .enumerate()
            .map(|(k, v)| (format!("G{k}"), *v))
            .collect();
        let c = control_chart("x", &values).unwrap();
        let flagged: Vec<&str> = c
            .points
            .iter()
            .filter(|p| p.outlier)
            .map(|p| p.serial.as_str())
            .collect();
        assert_eq!(flagged, ["G5"]);
        assert!(c.flags_outliers);
    }

    #[test]
    fn a_chart_of_fewer_than_six_gyros_flags_none_and_says_so() {
        let values: Vec<(String, f64)> = [1.0, 1.1, 0.9, 1.05, 5.0]
            .iter()
            .enumerate()
            .map(|(k, v)| (format!("G{k}"), *v))
            .collect();
        let c = control_chart("x", &values).unwrap();
        // G4 lies outside the limits drawn, and is not called an outlier:
        // the chart says it flags none.
        assert!(c.points[4].value > c.limits[1], "{:?}", c.limits);
        assert!(!c.flags_outliers);
        assert!(c.points.iter().all(|p| !p.outlier));
    }

    #[test]
    fn a_chart_of_mostly_equal_values_has_limits_and_flags_the_odd_one() {
        // Five gyros alike to the last bit (the MAD is 0), one a pulse off.
        let values: Vec<(String, f64)> = [2.0, 2.0, 2.0, 2.0, 2.0, 2.0 + 1e-6]
            .iter()
            .enumerate()
            .map(|(k, v)| (format!("G{k}"), *v))
            .collect();
        let c = control_chart("x", &values).unwrap();
        assert!(c.limits[0] < 2.0 && 2.0 < c.limits[1], "{:?}", c.limits);
        for p in &c.points {
            let outside = p.value < c.limits[0] || p.value > c.limits[1];
            assert_eq!(p.outlier, outside, "{p:?} against {:?}", c.limits);
        }
        assert!(c.points[5].outlier);
        // All alike: no spread, no flags.
        let same: Vec<(String, f64)> = (0..6).map(|k| (format!("G{k}"), 2.0)).collect();
        let c = control_chart("x", &same).unwrap();
        assert!(c.points.iter().all(|p| !p.outlier));
    }
}
