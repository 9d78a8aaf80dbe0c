//! The fleet export and the campaign's words: one row per run (every
//! number of its report, its uncertainty, the verdicts, the campaign's
//! metadata and the provenance: serial, file name and SHA-256, settings,
//! software version) as a column table, written as CSV anywhere and as
//! Parquet natively; and the campaign's text table.
//!
//! A run's report (its JSON, [`RunReport`]) is flattened into columns:
//! nested keys joined by `_` (`uncertainty_dsfc1_ppm_per_h_stderr`), a
//! two-number array into `_lo`/`_hi` (`…_ci95_lo`), a list of words into
//! one text (`notes`, joined by "; "), any other list (the Allan curves,
//! the screening's rows) into its length (`…_count`). A file that failed
//! is a row too, with `status` "error" and the error's fields.

use crate::campaign::{campaign, campaign_file, Campaign, CampaignRun, Manifest};
use crate::error::Error;
use crate::ingest::ColumnMapping;
use crate::provenance::{InputFile, Provenance};
use crate::report::RunReport;
use crate::settings::Settings;
use serde_json::Value;
use std::collections::HashMap;

/// The values of one column; `None` is a null.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    Float(Vec<Option<f64>>),
    Int(Vec<Option<i64>>),
    Text(Vec<Option<String>>),
    Bool(Vec<Option<bool>>),
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Values::Float(v) => v.len(),
            Values::Int(v) => v.len(),
            Values::Text(v) => v.len(),
            Values::Bool(v) => v.len(),
        }
    }

    fn push_null(&mut self) {
        match self {
            Values::Float(v) => v.push(None),
            Values::Int(v) => v.push(None),
            Values::Text(v) => v.push(None),
            Values::Bool(v) => v.push(None),
        }
    }

    /// The text of row `k` for CSV (empty for null).
    fn text(&self, k: usize) -> String {
        match self {
            Values::Float(v) => v[k].map(|x| format!("{x:e}")).unwrap_or_default(),
            Values::Int(v) => v[k].map(|x| x.to_string()).unwrap_or_default(),
            Values::Text(v) => v[k].clone().unwrap_or_default(),
            Values::Bool(v) => v[k].map(|x| x.to_string()).unwrap_or_default(),
        }
    }

    /// As text (a column that holds numbers in one row and words in another).
    fn into_text(self) -> Values {
        let rows = self.len();
        Values::Text(
            (0..rows)
                .map(|k| Some(self.text(k)).filter(|t| !t.is_empty()))
                .collect(),
        )
    }
}

/// One cell as it is added.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Float(f64),
    Int(i64),
    Text(String),
    Bool(bool),
}

/// A named column.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: String,
    pub values: Values,
}

/// Columns of equal length, in the order first seen.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    pub columns: Vec<Column>,
    pub rows: usize,
    index: HashMap<String, usize>,
}

impl Table {
    /// Adds a row: a column first seen is null in the earlier rows, a
    /// column the row lacks is null in it.
    pub fn push_row(&mut self, cells: Vec<(String, Cell)>) {
        for (name, cell) in cells {
            let k = match self.index.get(&name) {
                Some(&k) => k,
                None => {
                    let mut values = match cell {
                        Cell::Float(_) => Values::Float(Vec::new()),
                        Cell::Int(_) => Values::Int(Vec::new()),
                        Cell::Text(_) => Values::Text(Vec::new()),
                        Cell::Bool(_) => Values::Bool(Vec::new()),
                    };
                    (0..self.rows).for_each(|_| values.push_null());
                    self.columns.push(Column {
                        name: name.clone(),
                        values,
                    });
                    self.index.insert(name, self.columns.len() - 1);
                    self.columns.len() - 1
                }
            };
            let column = &mut self.columns[k].values;
            if column.len() > self.rows {
                continue; // a name given twice in one row: the first counts
            }
            match (column, cell) {
                (Values::Float(v), Cell::Float(x)) => v.push(Some(x)),
                (Values::Float(v), Cell::Int(x)) => v.push(Some(x as f64)),
                (Values::Int(v), Cell::Int(x)) => v.push(Some(x)),
                (Values::Text(v), Cell::Text(x)) => v.push(Some(x)),
                (Values::Bool(v), Cell::Bool(x)) => v.push(Some(x)),
                (Values::Text(v), other) => v.push(Some(cell_text(&other))),
                (column @ Values::Int(_), Cell::Float(x)) => {
                    let Values::Int(ints) = std::mem::replace(column, Values::Bool(Vec::new()))
                    else {
                        unreachable!("matched as Int")
                    };
                    let mut floats: Vec<Option<f64>> =
                        ints.iter().map(|i| i.map(|i| i as f64)).collect();
                    floats.push(Some(x));
                    *column = Values::Float(floats);
                }
                (column, other) => {
                    let text = std::mem::replace(column, Values::Bool(Vec::new())).into_text();
                    *column = text;
                    if let Values::Text(v) = column {
                        v.push(Some(cell_text(&other)));
                    }
                }
            }
        }
        self.rows += 1;
        for c in &mut self.columns {
            if c.values.len() < self.rows {
                c.values.push_null();
            }
        }
    }

    /// The table as CSV (a header, one line per row; numbers in full
    /// precision, null empty). Every text cell goes through
    /// [`crate::format::csv_text_cell`] (a serial `=HYPERLINK(…)` is
    /// written `"'=HYPERLINK(…)"`, never a formula); numbers and booleans
    /// are written as they are.
    pub fn to_csv(&self) -> String {
        use crate::format::csv_text_cell;
        let mut out = String::new();
        let header: Vec<String> = self
            .columns
            .iter()
            .map(|c| csv_text_cell(&c.name).into_owned())
            .collect();
        out.push_str(&header.join(","));
        out.push('\n');
        for k in 0..self.rows {
            let row: Vec<String> = self
                .columns
                .iter()
                .map(|c| match &c.values {
                    Values::Text(v) => csv_text_cell(v[k].as_deref().unwrap_or("")).into_owned(),
                    other => other.text(k),
                })
                .collect();
            out.push_str(&row.join(","));
            out.push('\n');
        }
        out
    }

    pub fn column(&self, name: &str) -> Option<&Column> {
        self.index.get(name).map(|&k| &self.columns[k])
    }
}

fn cell_text(c: &Cell) -> String {
    match c {
        Cell::Float(x) => format!("{x:e}"),
        Cell::Int(x) => x.to_string(),
        Cell::Text(t) => t.clone(),
        Cell::Bool(b) => b.to_string(),
    }
}

/// Flattens a JSON value into cells (see the module's description).
pub fn flatten(prefix: &str, value: &Value, out: &mut Vec<(String, Cell)>) {
    let join = |key: &str| {
        if prefix.is_empty() {
            key.to_string()
        } else {
            format!("{prefix}_{key}")
        }
    };
    match value {
        Value::Null => {}
        Value::Bool(b) => out.push((prefix.to_string(), Cell::Bool(*b))),
        Value::Number(n) => {
            // Integers only from integer fields: an f64 serialises as a float.
            let cell = match (n.as_i64(), n.as_f64()) {
                (Some(i), _) => Cell::Int(i),
                (_, Some(x)) => Cell::Float(x),
                _ => return,
            };
            out.push((prefix.to_string(), cell));
        }
        Value::String(s) => out.push((prefix.to_string(), Cell::Text(s.clone()))),
        Value::Object(map) => {
            for (key, v) in map {
                flatten(&join(key), v, out);
            }
        }
        Value::Array(items) => match items.as_slice() {
            [Value::Number(a), Value::Number(b)] => {
                if let (Some(a), Some(b)) = (a.as_f64(), b.as_f64()) {
                    out.push((join("lo"), Cell::Float(a)));
                    out.push((join("hi"), Cell::Float(b)));
                }
            }
            _ if items.iter().all(Value::is_string) => {
                let words: Vec<&str> = items.iter().filter_map(Value::as_str).collect();
                out.push((prefix.to_string(), Cell::Text(words.join("; "))));
            }
            _ => out.push((join("count"), Cell::Int(items.len() as i64))),
        },
    }
}

/// `value` as a JSON tree, through its pretty JSON text: the serialiser the
/// reports already use, so the page's module holds no second one (a
/// `serde_json::to_value` of the run report added ≈ 100 kB of wasm).
fn json_value<T: serde::Serialize>(value: &T) -> Value {
    serde_json::to_string_pretty(value)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
        .unwrap_or(Value::Null)
}

/// What one row of the fleet export is made of.
pub struct FleetRow<'a> {
    /// The file's name as given.
    pub file: &'a str,
    /// The bytes read (name, size, SHA-256), when the file was read whole.
    pub input: Option<&'a InputFile>,
    /// The run's report, or the error that stopped it.
    pub outcome: Result<&'a RunReport, &'a Error>,
    /// The run as a campaign run (the campaign command).
    pub campaign: Option<&'a CampaignRun>,
}

/// The fleet table: one row per file (see the module's description).
pub fn fleet_table(rows: &[FleetRow<'_>], provenance: &Provenance) -> Table {
    let mut table = Table::default();
    let mut head = Vec::new();
    flatten(
        "",
        &serde_json::json!({
            "software": provenance.software,
            "software_version": provenance.version,
            "created_utc": provenance.created_utc,
            "operator": provenance.operator,
        }),
        &mut head,
    );
    let mut settings = Vec::new();
    flatten("settings", &json_value(&provenance.settings), &mut settings);
    for row in rows {
        let text = |s: &str| Cell::Text(s.to_string());
        let serial = row
            .campaign
            .map(|c| c.serial.clone())
            .or_else(|| provenance.gyro_serial.clone());
        let mut cells = vec![("file".to_string(), text(row.file))];
        if let Some(serial) = serial {
            cells.push(("serial".into(), Cell::Text(serial)));
        }
        if let Some(input) = row.input {
            cells.push(("sha256".into(), text(&input.sha256)));
            cells.push(("size_bytes".into(), Cell::Int(input.size_bytes as i64)));
        }
        cells.push((
            "status".into(),
            text(if row.outcome.is_ok() { "ok" } else { "error" }),
        ));
        cells.extend(head.iter().cloned());
        cells.extend(settings.iter().cloned());
        if let Some(c) = row.campaign {
            let mut v = json_value(c);
            if let Value::Object(map) = &mut v {
                // Its name is the file's; its terms are the report's.
                map.remove("name");
                map.remove("terms");
                map.remove("serial");
            }
            flatten("campaign", &v, &mut cells);
        }
        match row.outcome {
            Ok(report) => flatten("", &json_value(report), &mut cells),
            Err(e) => {
                cells.push(("error".into(), Cell::Text(e.to_string())));
                flatten("error", &json_value(e), &mut cells);
            }
        }
        table.push_row(cells);
    }
    table
}

/// A campaign being gathered file by file (the command line's loop and the
/// page's): each file's campaign run and report, or its error, in order;
/// the manifest's entries naming no file are errors at the end.
#[derive(Debug, Clone)]
pub struct CampaignBuilder {
    settings: Settings,
    mapping: ColumnMapping,
    manifest: Option<Manifest>,
    files: Vec<GatheredFile>,
    /// Of each file, the manifest row it was given and whether by its
    /// whole name (else by its last component).
    rows: Vec<Option<(usize, bool)>>,
}

/// One file given to a [`CampaignBuilder`]: its name, the file (kept for
/// its provenance) and its campaign run and report, or its error.
type GatheredFile = (String, Option<InputFile>, Analysed);

/// A file's campaign run and report, or why it has none.
pub type Analysed = std::result::Result<(CampaignRun, RunReport), Error>;

impl CampaignBuilder {
    pub fn new(settings: Settings, mapping: ColumnMapping, manifest: Option<Manifest>) -> Self {
        CampaignBuilder {
            settings,
            mapping,
            manifest,
            files: Vec::new(),
            rows: Vec::new(),
        }
    }

    /// Reads, analyses and adds one file (its bytes, or why they could not
    /// be read); returns its error, if any.
    pub fn add(
        &mut self,
        name: &str,
        bytes: std::result::Result<&[u8], Error>,
        record: Option<InputFile>,
    ) -> Option<&Error> {
        let read = bytes.map(|b| self.analyse(name, b));
        self.add_analysed(name, read, record)
    }

    /// The work of [`CampaignBuilder::add`] that takes the time, alone: the
    /// file's campaign run and report, with what its manifest row gives.
    /// It changes nothing, so many files can be analysed at once (the
    /// command line's threads) and then added in order.
    pub fn analyse(&self, name: &str, bytes: &[u8]) -> Analysed {
        let given = match self.manifest.as_ref().map(|m| m.match_file(name)) {
            Some(Ok(Some(m))) => Some(m.entry.meta),
            _ => None,
        };
        campaign_file(name, bytes, given.as_ref(), &self.mapping, &self.settings)
            // The report is kept, the analysis (its series) freed.
            .map(|(run, analysis)| (run, RunReport::from(&analysis)))
    }

    /// Adds one file as [`CampaignBuilder::add`] does, from its
    /// [`CampaignBuilder::analyse`] (or why its bytes could not be read): a
    /// copy of an earlier file or a file refused by the manifest gets its
    /// error instead of the analysis. Returns its error, if any.
    pub fn add_analysed(
        &mut self,
        name: &str,
        read: std::result::Result<Analysed, Error>,
        record: Option<InputFile>,
    ) -> Option<&Error> {
        let matched = self.manifest.as_ref().map(|m| m.match_file(name));
        let (row, mut refused) = match matched {
            Some(Ok(Some(m))) => (Some((m.row, m.exact)), None),
            Some(Err(e)) => (None, Some(e)),
            None | Some(Ok(None)) => (None, None),
        };
        // The same file twice would be pooled as two independent runs (a
        // run-to-run σ of 0 and a scale factor known to 1e-21).
        let same = record.as_ref().and_then(|r| {
            self.files
                .iter()
                .find(|(_, o, _)| o.as_ref().is_some_and(|o| o.sha256 == r.sha256))
        });
        let duplicate = same.map(|(other, _, _)| {
            Error::duplicate(
                name,
                other,
                record.as_ref().map_or("", |r| &r.sha256),
                "in the campaign",
                "counted",
            )
        });
        // One row matched by two files (`run.csv` by `A/run.csv` and
        // `B/run.csv`) describes neither for sure: each file it matched by
        // its last component alone is refused, naming both.
        let row = row.filter(|_| duplicate.is_none());
        if let (Some((row, exact)), Some(manifest)) = (row, &self.manifest) {
            for (k, earlier) in self.rows.iter().enumerate() {
                let Some((earlier_row, earlier_exact)) = *earlier else {
                    continue;
                };
                if earlier_row != row {
                    continue;
                }
                // A file named as the row names it keeps the row from one
                // that only shares its last component; two files of one
                // name (the page's, from two folders) both lose it.
                let other = &self.files[k].0;
                let keeps_row = exact && !earlier_exact;
                let earlier_keeps_row = earlier_exact && !exact;
                if !keeps_row && refused.is_none() {
                    refused = Some(manifest.ambiguous_row(row, other, name));
                }
                if !earlier_keeps_row && self.files[k].2.is_ok() {
                    self.files[k].2 = Err(manifest.ambiguous_row(row, other, name));
                }
            }
        }
        let outcome = match (duplicate, read, refused) {
            (Some(e), _, _) | (None, Err(e), _) | (None, Ok(_), Some(e)) => Err(e),
            (None, Ok(analysed), None) => analysed,
        };
        self.files.push((name.to_string(), record, outcome));
        self.rows.push(row);
        self.files.last().and_then(|(_, _, o)| o.as_ref().err())
    }

    pub fn len(&self) -> usize {
        self.files.len()
    }

    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }

    /// Every input read whole, for the provenance.
    pub fn inputs(&self) -> Vec<InputFile> {
        self.files
            .iter()
            .filter_map(|(_, r, _)| r.clone())
            .collect()
    }

    /// The campaign of the files so far (and the manifest's missing files).
    pub fn campaign(&self) -> Campaign {
        let mut runs = Vec::new();
        let mut errors = Vec::new();
        for (_, _, outcome) in &self.files {
            match outcome {
                Ok((run, _)) => runs.push(run.clone()),
                Err(e) => errors.push(e.clone()),
            }
        }
        if let Some(m) = &self.manifest {
            let names: Vec<String> = self.files.iter().map(|(n, _, _)| n.clone()).collect();
            errors.extend(m.missing(&names));
        }
        campaign(runs, errors)
    }

    /// The fleet table of the files so far, one row each.
    pub fn fleet_table(&self, provenance: &Provenance) -> Table {
        let rows: Vec<FleetRow> = self
            .files
            .iter()
            .map(|(name, record, outcome)| FleetRow {
                file: name,
                input: record.as_ref(),
                outcome: outcome.as_ref().map(|(_, r)| r),
                campaign: outcome.as_ref().ok().map(|(c, _)| c),
            })
            .collect();
        fleet_table(&rows, provenance)
    }
}

/// The table as a Parquet file: one row group, plain encoding, no
/// compression, every column optional (DOUBLE, INT64, BOOLEAN, or
/// BYTE_ARRAY as UTF-8 strings), `metadata` as the file's key-value
/// metadata.
pub fn to_parquet(table: &Table, metadata: &[(&str, String)]) -> Result<Vec<u8>, String> {
    use parquet::basic::{Compression, LogicalType, Repetition, Type as Physical};
    use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
    use parquet::file::metadata::KeyValue;
    use parquet::file::properties::WriterProperties;
    use parquet::file::writer::SerializedFileWriter;
    use parquet::schema::types::Type;
    use std::sync::Arc;

    let e = |e: parquet::errors::ParquetError| e.to_string();
    let fields = table
        .columns
        .iter()
        .map(|c| {
            let (physical, logical) = match c.values {
                Values::Float(_) => (Physical::DOUBLE, None),
                Values::Int(_) => (Physical::INT64, None),
                Values::Bool(_) => (Physical::BOOLEAN, None),
                Values::Text(_) => (Physical::BYTE_ARRAY, Some(LogicalType::String)),
            };
            Type::primitive_type_builder(&c.name, physical)
                .with_repetition(Repetition::OPTIONAL)
                .with_logical_type(logical)
                .build()
                .map(Arc::new)
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(e)?;
    let schema = Arc::new(
        Type::group_type_builder("rlg_sfc_run")
            .with_fields(fields)
            .build()
            .map_err(e)?,
    );
    let properties = WriterProperties::builder()
        .set_compression(Compression::UNCOMPRESSED)
        .set_created_by(format!(
            "{} {}",
            crate::provenance::SOFTWARE,
            crate::provenance::VERSION
        ))
        .set_key_value_metadata(Some(
            metadata
                .iter()
                .map(|(k, v)| KeyValue::new(k.to_string(), v.clone()))
                .collect(),
        ))
        .build();
    let mut bytes = Vec::new();
    let mut writer =
        SerializedFileWriter::new(&mut bytes, schema, Arc::new(properties)).map_err(e)?;
    let mut group = writer.next_row_group().map_err(e)?;
    for column in &table.columns {
        let Some(mut out) = group.next_column().map_err(e)? else {
            return Err("the Parquet schema has fewer columns than the table".into());
        };
        fn levels<T: Clone>(v: &[Option<T>]) -> (Vec<T>, Vec<i16>) {
            let present = v.iter().flatten().cloned().collect();
            (present, v.iter().map(|x| i16::from(x.is_some())).collect())
        }
        match &column.values {
            Values::Float(v) => {
                let (values, def) = levels(v);
                out.typed::<DoubleType>()
                    .write_batch(&values, Some(&def), None)
            }
            Values::Int(v) => {
                let (values, def) = levels(v);
                out.typed::<Int64Type>()
                    .write_batch(&values, Some(&def), None)
            }
            Values::Bool(v) => {
                let (values, def) = levels(v);
                out.typed::<BoolType>()
                    .write_batch(&values, Some(&def), None)
            }
            Values::Text(v) => {
                let (values, def) = levels(v);
                let values: Vec<ByteArray> = values
                    .into_iter()
                    .map(|s| ByteArray::from(s.into_bytes()))
                    .collect();
                out.typed::<ByteArrayType>()
                    .write_batch(&values, Some(&def), None)
            }
        }
        .map_err(e)?;
        out.close().map_err(e)?;
    }
    group.close().map_err(e)?;
    writer.close().map_err(e)?;
    Ok(bytes)
}

/// The Parquet file's key-value metadata: the layout and the software.
pub fn parquet_metadata(provenance: &Provenance) -> Vec<(&'static str, String)> {
    vec![
        ("format", FLEET_FORMAT.to_string()),
        (
            "software",
            format!("{} {}", provenance.software, provenance.version),
        ),
        ("created_utc", provenance.created_utc.clone()),
    ]
}

/// Version of the fleet table's layout (the Parquet file's `format` key).
pub const FLEET_FORMAT: &str = "rlg-sfc-fleet/1";

/// The campaign as text: a table per gyro, the control charts' outliers,
/// then the errors.
pub fn campaign_text(c: &Campaign) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "Campaign: {} gyros, {} runs, {} errors\n",
        c.gyros.len(),
        c.runs.len(),
        c.errors.len()
    ));
    let view = crate::campaign_view::campaign_view(c);
    for v in &view.gyros {
        let pm = |value: &str, sigma: &str| {
            if sigma.is_empty() {
                value.to_string()
            } else {
                format!("{value} ± {sigma}")
            }
        };
        // Serials from files with their control characters escaped.
        out.push_str(&format!(
            "\n{}\n  {}\n",
            crate::format::shown(&v.title),
            v.facts
        ));
        for q in &v.quantities {
            let name = labelled(&q.label, &q.unit);
            let interval = if q.interval.is_empty() {
                String::new()
            } else {
                format!(" [{}]", q.interval)
            };
            out.push_str(&format!(
                "  {name:<34} {}{interval}\n",
                pm(&q.value, &q.sigma)
            ));
        }
        out.push_str(
            "  repeatability (random effects): pooled ± 1σ [95%]; between-run sd; within-run sd; I²; runs pooled\n",
        );
        for p in &v.pooled {
            let name = labelled(&p.label, &p.unit);
            if p.sigma.is_empty() {
                out.push_str(&format!("    {name:<26} —; {} runs\n", p.runs));
            } else {
                out.push_str(&format!(
                    "    {name:<26} {} [{}]; {}; {}; {}; {} runs\n",
                    pm(&p.value, &p.sigma),
                    p.interval,
                    p.between_run_sd,
                    p.within_run_sd,
                    p.i2,
                    p.runs
                ));
            }
        }
    }
    let flagged: Vec<String> = view
        .flagged
        .iter()
        .map(|f| crate::format::shown(f).into_owned())
        .collect();
    if !flagged.is_empty() {
        out.push_str("\nOutside the control limits (median ± 3 robust σ across gyros):\n");
        for f in flagged {
            out.push_str(&format!("  {f}\n"));
        }
    }
    let file_notes: Vec<(&str, &String)> = c
        .runs
        .iter()
        .flat_map(|r| r.notes[..r.file_notes].iter().map(|n| (r.name.as_str(), n)))
        .collect();
    if !file_notes.is_empty() {
        out.push_str("\nNotes on the files:\n");
        for (file, note) in file_notes {
            out.push_str(&format!("  {file}: {note}\n"));
        }
    }
    for e in &c.errors {
        out.push_str(&format!("\nerror: {e}"));
    }
    if !c.errors.is_empty() {
        out.push('\n');
    }
    out
}

/// One control chart as inline SVG: the gyros' points, the centre line and
/// the limits labelled with their values (rounded to the limits' spread, so
/// no two read the same), points outside in red, every point titled with
/// its serial; α and 1/α on a log axis.
fn chart_svg(chart: &crate::campaign::ControlChart) -> String {
    use crate::campaign_view::{chart_decimals, label_of};
    use crate::format::fixed;
    use std::fmt::Write as _;
    let (w, h, left, right, top, bottom) = (640.0, 220.0, 110.0, 20.0, 16.0, 40.0);
    let d = chart_decimals(chart);
    let (label, unit) = label_of(&chart.term);
    let scale = |v: f64| if chart.log_scale { v.ln() } else { v };
    let values = chart
        .points
        .iter()
        .map(|p| scale(p.value))
        .chain(chart.limits.map(scale));
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
        (l.min(v), h.max(v))
    });
    let pad = if hi > lo {
        0.08 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.1
    };
    let (lo, hi) = (lo - pad, hi + pad);
    let y = |v: f64| top + (hi - scale(v)) / (hi - lo) * (h - top - bottom);
    let n = chart.points.len().max(1) as f64;
    let x = |k: usize| left + (k as f64 + 0.5) / n * (w - left - right);
    let mut svg = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" role=\"img\" aria-label=\"control chart of {} ({}) across gyros: centre {}, limits {} and {}{}\" font-family=\"sans-serif\" font-size=\"11\">",
        crate::html::escape(label), crate::html::escape(unit), fixed(chart.center, d), fixed(chart.limits[0], d), fixed(chart.limits[1], d),
        if chart.log_scale { ", log scale" } else { "" });
    // Each line at its value; its label at least a line of text from the
    // centre's (limits close to the centre would print over each other).
    let line = |svg: &mut String, v: f64, label_y: f64, dash: &str, label: &str| {
        let _ = write!(svg, "<line x1=\"{left}\" x2=\"{}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#888\" stroke-dasharray=\"{dash}\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>", w - right, y(v), y(v), left - 4.0, label_y + 4.0, crate::html::escape(label));
    };
    let centre_y = y(chart.center);
    let lower_y = y(chart.limits[0]).max(centre_y + 13.0);
    let upper_y = y(chart.limits[1]).min(centre_y - 13.0);
    let centre = format!("centre {}", fixed(chart.center, d));
    line(&mut svg, chart.center, centre_y, "", &centre);
    let lcl = format!("LCL {}", fixed(chart.limits[0], d));
    line(&mut svg, chart.limits[0], lower_y, "4 3", &lcl);
    let ucl = format!("UCL {}", fixed(chart.limits[1], d));
    line(&mut svg, chart.limits[1], upper_y, "4 3", &ucl);
    for (k, p) in chart.points.iter().enumerate() {
        let _ = write!(
            svg,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"{}\"><title>{}: {} {}</title></circle>",
            x(k),
            y(p.value),
            if p.outlier { "#c0392b" } else { "#2c6fbb" },
            crate::html::escape(&p.serial),
            fixed(p.value, d),
            crate::html::escape(unit)
        );
        if chart.points.len() <= 24 {
            let _ = write!(
                svg,
                "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
                x(k),
                h - bottom + 16.0,
                crate::html::escape(&p.serial)
            );
        }
    }
    svg.push_str("</svg>");
    svg
}

/// A figure's SVG with its text alternative on the `<svg>` element.
fn labelled_svg(svg: &str, alt: &str) -> String {
    svg.replacen(
        "<svg ",
        &format!(
            "<svg role=\"img\" aria-label=\"{}\" ",
            crate::html::escape(alt)
        ),
        1,
    )
}

/// Width (px) of the report's campaign figures.
const REPORT_FIGURE_WIDTH: u32 = 900;

/// A table of `head` and `rows`, every cell escaped; cells after the first
/// right-aligned numbers.
fn html_table(h: &mut String, head: &[&str], rows: &[Vec<String>]) {
    use crate::html::escape;
    h.push_str("<table><tr>");
    for c in head {
        h.push_str(&format!("<th>{}</th>", escape(c)));
    }
    h.push_str("</tr>");
    for r in rows {
        h.push_str("<tr>");
        for (k, c) in r.iter().enumerate() {
            let class = if k > 0 { " class=\"v\"" } else { "" };
            h.push_str(&format!("<td{class}>{}</td>", escape(c)));
        }
        h.push_str("</tr>");
    }
    h.push_str("</table>");
}

/// "label (unit)".
fn labelled(label: &str, unit: &str) -> String {
    if unit.is_empty() {
        label.to_string()
    } else {
        format!("{label} ({unit})")
    }
}

/// The campaign as a self-contained HTML report: the record; per gyro its
/// quantities, its figures (scale factor against rate with the
/// nonlinearity, cw against ccw, against soak temperature, the forest plot
/// of the pooled terms), the pooled terms and its runs; a control chart per
/// quantity across gyros; the notes and the errors. Labelled and rounded as
/// the page's view ([`crate::campaign_view`]); every text from a file is
/// escaped.
pub fn campaign_html(c: &Campaign, provenance: &Provenance) -> String {
    use crate::campaign_figures::{campaign_figure_svg, CampaignFigure};
    use crate::html::{escape, STYLE};
    use std::fmt::Write as _;
    let view = crate::campaign_view::campaign_view(c);
    let mut h = String::new();
    let _ = write!(h, "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>rlg-sfc campaign report</title><style>{STYLE}</style></head><body><h1>Test campaign: scale-factor report</h1>");
    let _ = write!(h, "<table class=\"record\"><tr><th>software</th><td>{} {}</td></tr><tr><th>created (UTC)</th><td>{}</td></tr><tr><th>format</th><td>{}</td></tr><tr><th>runs</th><td>{} analysed, {} errors</td></tr><tr><th>operator</th><td>{}</td></tr></table>",
        provenance.software, provenance.version, escape(&provenance.created_utc), c.format, c.runs.len(), c.errors.len(),
        provenance.operator.as_deref().map(escape).unwrap_or_else(|| "–".into()));
    let theme = crate::plot::Theme::light(1.0);
    for (k, g) in view.gyros.iter().enumerate() {
        let _ = write!(
            h,
            "<h2>{}</h2><p class=\"note\">{}</p>",
            escape(&g.title),
            escape(&g.facts)
        );
        let rows: Vec<Vec<String>> = g
            .quantities
            .iter()
            .map(|q| {
                vec![
                    labelled(&q.label, &q.unit),
                    q.value.clone(),
                    q.sigma.clone(),
                    q.interval.clone(),
                ]
            })
            .collect();
        html_table(
            &mut h,
            &["quantity", "value", "± 1σ", "95% interval"],
            &rows,
        );
        for card in &g.figures {
            let figure = CampaignFigure::from_id(card.id);
            match (&card.note, figure) {
                (None, Some(f)) => {
                    if let Ok(svg) = campaign_figure_svg(c, k, f, REPORT_FIGURE_WIDTH, &theme) {
                        let _ = write!(
                            h,
                            "<figure><figcaption>{}</figcaption>{}</figure>",
                            escape(card.title),
                            labelled_svg(&svg, &card.alt)
                        );
                    }
                }
                (Some(note), _) => {
                    let _ = write!(
                        h,
                        "<p class=\"note\"><strong>{}</strong>: {}</p>",
                        escape(card.title),
                        escape(note)
                    );
                }
                _ => {}
            }
        }
        let rows: Vec<Vec<String>> = g
            .pooled
            .iter()
            .map(|p| {
                vec![
                    labelled(&p.label, &p.unit),
                    p.value.clone(),
                    p.sigma.clone(),
                    p.interval.clone(),
                    p.between_run_sd.clone(),
                    p.within_run_sd.clone(),
                    p.i2.clone(),
                    p.runs.clone(),
                ]
            })
            .collect();
        h.push_str("<h3>Repeatability of the terms (random effects)</h3>");
        html_table(
            &mut h,
            &[
                "term",
                "pooled",
                "± 1σ",
                "95% (Knapp–Hartung)",
                "between-run sd",
                "within-run sd",
                "I²",
                "runs pooled",
            ],
            &rows,
        );
        h.push_str("<p class=\"note\">α and 1/α are one pool of ln α (each run's σ of ln α is σ_α/α), so both hold the same runs and 1/α is α's reciprocal; a run whose weight is under 1% of the largest is left out of a pool.</p>");
        let rows: Vec<Vec<String>> = g
            .runs
            .iter()
            .map(|r| {
                vec![
                    r.file.clone(),
                    r.error_ppm.clone(),
                    r.sigma_ppm.clone(),
                    r.rate_deg_s.clone(),
                    r.direction.to_string(),
                    r.soak_c.clone(),
                    r.turn_on.clone(),
                ]
            })
            .collect();
        h.push_str("<h3>Runs</h3>");
        html_table(
            &mut h,
            &[
                "file",
                "K − K_n (ppm)",
                "± 1σ (ppm)",
                "rate (deg/s)",
                "direction",
                "soak (°C)",
                "turn-on",
            ],
            &rows,
        );
    }
    if !c.charts.is_empty() {
        let _ = write!(
            h,
            "<h2>Across gyros: control charts</h2><p class=\"note\">{}</p>",
            escape(view.charts_note.as_deref().unwrap_or(""))
        );
        for (chart, row) in c.charts.iter().zip(&view.charts) {
            let _ = write!(
                h,
                "<figure><figcaption>{}{}{}</figcaption>{}</figure>",
                escape(&labelled(&row.label, &row.unit)),
                if row.outside.is_empty() {
                    String::new()
                } else {
                    format!(" — outside: {}", escape(&row.outside.join(", ")))
                },
                row.note
                    .as_deref()
                    .map(|n| format!(" — {}", escape(n)))
                    .unwrap_or_default(),
                chart_svg(chart)
            );
        }
    }
    if !view.file_notes.is_empty() {
        let items: String = view
            .file_notes
            .iter()
            .map(|n| format!("<li>{}</li>", escape(n)))
            .collect();
        let _ = write!(h, "<h2>Notes on the files</h2><ul>{items}</ul>");
    }
    crate::html::error_list(&mut h, "Errors", &c.errors);
    h.push_str("</body></html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_with_different_columns_line_up() {
        let mut t = Table::default();
        t.push_row(vec![("a".into(), Cell::Float(1.0))]);
        t.push_row(vec![
            ("b".into(), Cell::Text("x".into())),
            ("a".into(), Cell::Int(2)),
        ]);
        t.push_row(vec![("a".into(), Cell::Text("three".into()))]);
        assert_eq!(t.rows, 3);
        assert_eq!(
            t.column("a").unwrap().values,
            Values::Text(vec![
                Some("1e0".into()),
                Some("2e0".into()),
                Some("three".into())
            ])
        );
        assert_eq!(
            t.column("b").unwrap().values,
            Values::Text(vec![None, Some("x".into()), None])
        );
        assert_eq!(t.to_csv(), "a,b\n1e0,\n2e0,x\nthree,\n");
    }

    #[test]
    fn csv_text_cells_never_reach_a_spreadsheet_as_formulas() {
        let mut t = Table::default();
        t.push_row(vec![
            (
                "file".into(),
                Cell::Text("=HYPERLINK(\"http://e.x\",\"open\")".into()),
            ),
            ("serial".into(), Cell::Text("@SUM(A1)".into())),
            ("operator".into(), Cell::Text("+cmd".into())),
            ("notes".into(), Cell::Text("-x; \ty".into())),
            ("value".into(), Cell::Float(-0.5)),
            ("count".into(), Cell::Int(-3)),
        ]);
        t.push_row(vec![
            ("file".into(), Cell::Text("\tTAB".into())),
            ("serial".into(), Cell::Text("-12".into())),
            ("operator".into(), Cell::Text("\rCR".into())),
            ("notes".into(), Cell::Text("ok".into())),
        ]);
        // Written by hand: a quote before each formula, the cell quoted;
        // the numbers (and the serial that is a plain number) as they are.
        assert_eq!(
            t.to_csv(),
            "file,serial,operator,notes,value,count\n\
             \"'=HYPERLINK(\"\"http://e.x\"\",\"\"open\"\")\",\"'@SUM(A1)\",\"'+cmd\",\"'-x; \ty\",-5e-1,-3\n\
             \"'\tTAB\",-12,\"'\rCR\",ok,,\n"
        );
        // The table itself (and so the Parquet file) keeps the raw text.
        assert_eq!(
            t.column("serial").unwrap().values,
            Values::Text(vec![Some("@SUM(A1)".into()), Some("-12".into())])
        );
    }

    #[test]
    fn one_manifest_row_for_two_different_files_of_one_name_gives_neither_its_values() {
        // The page's files carry their names only: run.csv from two folders.
        let run = |seed: u64| {
            crate::simulate::simulate(&crate::simulate::SimulationSpec {
                revolutions: 3000,
                seed,
                ..crate::simulate::SimulationSpec::paper_like(2)
            })
            .to_csv()
        };
        let (a, b) = (run(1), run(2));
        let manifest =
            crate::campaign::read_manifest("m.csv", b"file,serial\nrun.csv,G1\n").unwrap();
        let mut builder = CampaignBuilder::new(
            Settings::default(),
            ColumnMapping::default(),
            Some(manifest),
        );
        for bytes in [&a, &b] {
            let record = InputFile::of("run.csv", bytes.as_bytes());
            builder.add("run.csv", Ok(bytes.as_bytes()), Some(record));
        }
        let c = builder.campaign();
        assert!(c.runs.is_empty(), "{:?}", c.runs);
        assert_eq!(c.errors.len(), 2, "{:?}", c.errors);
        for e in &c.errors {
            assert_eq!((e.file.as_str(), e.line), ("m.csv", Some(2)), "{e}");
            assert!(e.expected.contains("two different files"), "{e}");
        }
    }

    #[test]
    fn the_campaigns_fleet_csv_neutralises_hostile_serials_operators_and_names() {
        let csv = crate::simulate::simulate(&crate::simulate::SimulationSpec {
            revolutions: 3000,
            ..crate::simulate::SimulationSpec::paper_like(2)
        })
        .to_csv();
        let name = "=HYPERLINK(\"http://e.x\",\"run\").csv";
        let manifest = crate::campaign::read_manifest(
            "m.csv",
            format!(
                "file,serial,turn_on\n\"{}\",@SUM(1+1),-1+1\n",
                name.replace('"', "\"\"")
            )
            .as_bytes(),
        )
        .unwrap();
        let mut builder = CampaignBuilder::new(
            Settings::default(),
            ColumnMapping::default(),
            Some(manifest),
        );
        let record = InputFile::of(name, csv.as_bytes());
        assert!(builder
            .add(name, Ok(csv.as_bytes()), Some(record))
            .is_none());
        let provenance = Provenance::new(
            "2026-12-24T00:00:00Z".into(),
            &Settings::default(),
            builder.inputs(),
        )
        .with_record(None, Some("+operator"));
        let table = builder.fleet_table(&provenance);
        let text = table.to_csv();
        for raw in [",=HYPERLINK", ",@SUM", ",+operator", ",-1+1"] {
            assert!(!text.contains(raw), "{raw} reaches the spreadsheet: {text}");
        }
        for guarded in [
            "\"'=HYPERLINK(\"\"http://e.x\"\"",
            "\"'@SUM(1+1)\"",
            "\"'+operator\"",
            "\"'-1+1\"",
        ] {
            assert!(text.contains(guarded), "lacks {guarded}: {text}");
        }
        // The Parquet file's table keeps them as given.
        let Some(Values::Text(serials)) = table.column("serial").map(|c| c.values.clone()) else {
            panic!("no serial column");
        };
        assert_eq!(serials, [Some("@SUM(1+1)".to_string())]);
    }

    #[test]
    fn json_flattens_into_named_columns() {
        let mut cells = Vec::new();
        let v = serde_json::json!({"u": {"x_ppm": {"value": 1.0, "ci95": [0.5, 1.5]}}, "notes": ["a", "b"], "allan": [{"t": 1}], "n": 3, "none": null});
        flatten("", &v, &mut cells);
        let names: Vec<&str> = cells.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "allan_count",
                "n",
                "notes",
                "u_x_ppm_ci95_lo",
                "u_x_ppm_ci95_hi",
                "u_x_ppm_value"
            ]
        );
        assert_eq!(cells[5].1, Cell::Float(1.0));
        assert_eq!(cells[1].1, Cell::Int(3));
    }
}
