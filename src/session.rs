//! The page's state without the page: the runs loaded, the settings, and
//! every view the page shows, as plain data. The wasm bindings wrap this;
//! native tests drive it directly.

use crate::analysis::RunAnalysis;
use crate::error::{Error, ErrorKind};
use crate::format::{fixed, noise_coefficient, sig, with_uncertainty};
use crate::html::html_report;
use crate::ingest::{read_run_owned, ColumnMapping, Run, RunReader};
use crate::model::{Correction, SavedModel};
use crate::pipeline::{analyze_run_lending, correct_run, FileOutcome};
use crate::provenance::{InputFile, ModelProvenance, Provenance};
use crate::report::report_of;
use crate::report::{table_rows, Report, Row, RunReport, Spread};
use crate::settings::{KnSource, Settings};
use crate::simulate::{simulate, SimulationSpec, ThermalStart};
use crate::terms::Term;
use crate::uncertainty::fit_status_problem;
use serde::Serialize;
use std::borrow::Cow;

/// One loaded file.
struct Entry {
    id: u32,
    name: String,
    /// The run as read (kept instead of the file's bytes, which are
    /// larger), to be analysed again when K_n or θ change. Its periods are
    /// the analysis's `period_s` when the screening left the run as it was
    /// (`run.period_s` is then empty, see [`Entry::run`]), and its counts,
    /// when whole pulses, are the analysis's rates made back into counts
    /// (`run.count` is then `None`, [`RunAnalysis::lent_counts`]).
    run: Result<Run, Error>,
    example: bool,
    outcome: FileOutcome,
    /// Name, size and SHA-256 of the bytes read (none for a file refused
    /// before it was read).
    input: Option<InputFile>,
}

impl Entry {
    /// Analyses the run (again) with `settings`. Periods lent to the last
    /// analysis come back first, and the last analysis goes before the new
    /// one is made, so that a long run's series are never held twice.
    fn analyse(&mut self, settings: &Settings) {
        let last = std::mem::replace(
            &mut self.outcome,
            Err(Error::file(
                ErrorKind::Pending,
                &self.name,
                "being analysed",
            )),
        );
        if let (Ok(run), Ok(mut last)) = (self.run.as_mut(), last) {
            if run.period_s.is_empty() {
                if let Some(counts) = last.lent_counts() {
                    run.count = Some(counts);
                }
                run.period_s = std::mem::take(&mut last.period_s);
            }
        }
        self.outcome = match &mut self.run {
            Ok(run) => analyze_run_lending(run, settings),
            Err(e) => Err(e.clone()),
        };
    }

    /// The run as read, with its periods (a copy when they are lent to the
    /// analysis).
    fn run(&self) -> Result<Cow<'_, Run>, Error> {
        let run = self.run.as_ref().map_err(Error::clone)?;
        Ok(match &self.outcome {
            Ok(analysis) if run.period_s.is_empty() => Cow::Owned(Run {
                period_s: analysis.period_s.clone(),
                count: analysis.lent_counts().or_else(|| run.count.clone()),
                ..run.clone()
            }),
            _ => Cow::Borrowed(run),
        })
    }
}

/// All runs of a page session.
pub struct Session {
    entries: Vec<Entry>,
    settings: Settings,
    mapping: ColumnMapping,
    next_id: u32,
    model: Option<SavedModel>,
    /// The record's optional gyro serial number and operator.
    gyro_serial: Option<String>,
    operator: Option<String>,
}

impl Default for Session {
    fn default() -> Self {
        Session {
            entries: Vec::new(),
            settings: Settings::default(),
            mapping: ColumnMapping::default(),
            next_id: 1,
            model: None,
            gyro_serial: None,
            operator: None,
        }
    }
}

/// A line of the run list.
#[derive(Debug, Clone, Serialize)]
pub struct RunListItem {
    pub id: u32,
    pub name: String,
    pub example: bool,
    pub ok: bool,
    pub revolutions: Option<usize>,
    pub duration_s: Option<f64>,
    pub summary: String,
    pub error: Option<String>,
    pub warning: Option<String>,
}

/// A headline number.
#[derive(Debug, Clone, Serialize)]
pub struct Card {
    pub label: String,
    /// The quantity's symbol alone ("1/α" for "thermal delay 1/α"), for
    /// the one-line strip of terms.
    pub symbol: String,
    pub value: String,
    /// "± σ" under the noise model (empty without uncertainties).
    pub plus_minus: String,
    /// "95% interval lo … hi unit".
    pub interval: String,
    pub unit: String,
    pub detail: String,
    /// The same quantity by the other estimator ("maximum likelihood: v ± σ
    /// unit" or "paper: …"), empty when there is none.
    pub other: String,
    /// What the run says about the term the number comes from.
    pub verdict: Verdict,
    /// Why, in words, when the verdict is not [`Verdict::Ok`].
    pub reason: String,
}

/// A card's verdict, from the term it comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Ok,
    /// The term is not supported by the run (its test failed).
    NotSupported,
    /// α cannot be told from the run.
    NotIdentifiable,
    /// The fit ended at a limit (no verdicts were made).
    Doubtful,
}

/// The term of the model a card's number comes from.
#[derive(Debug, Clone, Copy)]
enum CardTerm {
    Constant,
    Quadratic,
    Exponential,
    Alpha,
}

/// Everything the page shows for one run besides the figures.
#[derive(Debug, Clone, Serialize)]
pub struct RunView {
    pub id: u32,
    pub name: String,
    pub example: bool,
    pub cards: Vec<Card>,
    pub rows: Vec<Row>,
    pub kn_note: String,
    /// The K_n check's warning (K_n differs from what the counts imply), or
    /// empty: shown at the K_n field.
    pub kn_warning: String,
    pub notes: Vec<String>,
    pub warnings: Vec<String>,
    /// The verdict on each term, in words.
    pub verdicts: Vec<String>,
    pub noise: String,
    /// Whether the run has a temperature column (its figure is shown).
    pub has_temperature: bool,
    /// A text alternative for each figure: (figure id, what it shows).
    pub figure_text: Vec<(String, String)>,
}

/// The hover readout: one revolution's time and values.
#[derive(Debug, Clone, Serialize)]
pub struct Readout {
    /// 1-based, as in the series CSV.
    pub revolution: usize,
    pub t_h: f64,
    pub rate_deg_h: f64,
    pub theta_arcsec: f64,
    /// Θ minus the 4-term fit.
    pub residual_arcsec: f64,
    pub corrected_rate_deg_h: f64,
}

/// A run corrected with a saved model: (quantity, before, after, unit) rows.
#[derive(Debug, Clone, Serialize)]
pub struct ModelView {
    pub source: String,
    pub rows: Vec<(String, String, String, String)>,
    pub warnings: Vec<String>,
    pub error: Option<String>,
}

/// The title, provenance line and PNG text of an exported figure.
#[derive(Debug, Clone, Serialize)]
pub struct FigureRecord {
    pub title: String,
    /// Two lines: software, date, SHA-256; settings, serial, operator.
    pub subtitle: [String; 2],
    pub text: Vec<(String, String)>,
}

/// The table across runs.
#[derive(Debug, Clone, Serialize)]
pub struct ComparisonView {
    pub columns: Vec<String>,
    pub rows: Vec<ComparisonRow>,
    pub footer: Vec<Vec<String>>,
}

/// One analysed run in the comparison: its number in the dot plots, and
/// each quantity as "value ± σ" with its verdict.
#[derive(Debug, Clone, Serialize)]
pub struct ComparisonRow {
    pub id: u32,
    pub number: usize,
    pub name: String,
    pub cells: Vec<ComparisonCell>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ComparisonCell {
    pub text: String,
    pub verdict: Verdict,
    pub reason: String,
}

impl Session {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a file and analyses it; returns its id. A file that fails is
    /// kept with its error; nothing else is touched.
    pub fn add_file(&mut self, name: &str, bytes: Vec<u8>) -> u32 {
        self.push(name, bytes, false)
    }

    /// Adds the embedded example: a simulated paper-like run with a
    /// temperature column (its exponential thermal: a cold start, τ_T =
    /// 2083 s) at the paper's test site's latitude (28.1669° N, where
    /// Ω_e = 7.1 deg/h).
    pub fn add_example(&mut self) -> u32 {
        let csv = format!(
            "# latitude = 28.1669\n{}",
            simulate(&SimulationSpec::paper_like_thermal(1, ThermalStart::Cold)).to_csv()
        );
        self.push(
            "example: simulated paper-like run.csv",
            csv.into_bytes(),
            true,
        )
    }

    /// Lists a file that was refused before it was read (e.g. too large),
    /// with its error, like any other failed file; returns its id.
    pub fn add_refused(&mut self, name: &str, error: Error) -> u32 {
        self.push_run(name, Err(error), false, None)
    }

    /// A reader for a file that arrives in chunks (see [`Session::add_read`]).
    pub fn run_reader(&self, name: &str, size_bytes: u64) -> RunReader {
        RunReader::new(name, &self.mapping, size_bytes)
    }

    /// Adds a run read by [`Session::run_reader`] and analyses it; `None`
    /// when the reader gave up (read the whole file with `add_file`).
    /// `input` is the record of the bytes read (hashed as they arrived).
    pub fn add_read(
        &mut self,
        name: &str,
        reader: RunReader,
        input: Option<InputFile>,
    ) -> Option<u32> {
        let run = reader.finish()?;
        Some(self.push_run(name, run, false, input))
    }

    fn push(&mut self, name: &str, bytes: Vec<u8>, example: bool) -> u32 {
        let input = InputFile::of(name, &bytes);
        let run = read_run_owned(name, bytes, &self.mapping);
        self.push_run(name, run, example, Some(input))
    }

    fn push_run(
        &mut self,
        name: &str,
        run: Result<Run, Error>,
        example: bool,
        input: Option<InputFile>,
    ) -> u32 {
        let id = self.next_id;
        self.next_id += 1;
        // The same file twice would be compared with itself.
        let same = input.as_ref().and_then(|i| {
            self.entries
                .iter()
                .find(|e| !e.example && e.input.as_ref().is_some_and(|o| o.sha256 == i.sha256))
        });
        let run = match same {
            Some(other) if !example => Err(Error::duplicate(
                name,
                &other.name,
                other.input.as_ref().map_or("", |i| &i.sha256),
                "loaded",
                "analysed",
            )),
            _ => run,
        };
        let mut entry = Entry {
            id,
            name: name.to_string(),
            run,
            example,
            outcome: Err(Error::file(ErrorKind::Pending, name, "not analysed yet")),
            input,
        };
        entry.analyse(&self.settings);
        self.entries.push(entry);
        id
    }

    pub fn remove(&mut self, id: u32) -> bool {
        let before = self.entries.len();
        self.entries.retain(|e| e.id != id);
        self.entries.len() != before
    }

    /// Removes the example runs (when the user brings data of their own).
    pub fn remove_examples(&mut self) {
        self.entries.retain(|e| !e.example);
    }

    pub fn settings(&self) -> Settings {
        self.settings
    }

    /// New K_n / θ: every run is analysed again.
    pub fn set_settings(&mut self, settings: Settings) {
        self.settings = settings;
        for e in &mut self.entries {
            e.analyse(&self.settings);
        }
    }

    pub fn analysis(&self, id: u32) -> Option<&RunAnalysis> {
        self.entries
            .iter()
            .find(|e| e.id == id)
            .and_then(|e| e.outcome.as_ref().ok())
    }

    /// Analysed runs, in load order.
    pub fn analysed(&self) -> Vec<&RunAnalysis> {
        self.entries
            .iter()
            .filter_map(|e| e.outcome.as_ref().ok())
            .collect()
    }

    pub fn ids(&self) -> Vec<u32> {
        self.entries.iter().map(|e| e.id).collect()
    }

    /// Runs as listed on the page.
    pub fn list(&self) -> Vec<RunListItem> {
        self.entries
            .iter()
            .map(|e| match &e.outcome {
                Ok(a) => RunListItem {
                    id: e.id,
                    name: e.name.clone(),
                    example: e.example,
                    ok: true,
                    revolutions: Some(a.revolutions()),
                    duration_s: Some(a.duration_s()),
                    summary: format!("{} rev · {:.2} h", a.revolutions(), a.duration_s() / 3600.0),
                    error: None,
                    warning: fit_warning(a),
                },
                Err(err) => RunListItem {
                    id: e.id,
                    name: e.name.clone(),
                    example: e.example,
                    ok: false,
                    revolutions: None,
                    duration_s: None,
                    summary: "not analysed".to_string(),
                    error: Some(err.to_string()),
                    warning: None,
                },
            })
            .collect()
    }

    pub fn run_view(&self, id: u32) -> Option<RunView> {
        let entry = self.entries.iter().find(|e| e.id == id)?;
        let a = entry.outcome.as_ref().ok()?;
        let r = RunReport::from(a);
        let mut cards = term_cards(a, &r);
        // τ_T beside 1/α, with a temperature column.
        if let Some(t) = &r.temperature {
            cards.insert(2, temperature_card(t, &r));
        }
        let estimator_warning = a.estimator_check.as_ref().and_then(|c| c.warning.as_ref());
        Some(RunView {
            id,
            name: entry.name.clone(),
            example: entry.example,
            cards,
            rows: table_rows(&r),
            kn_note: kn_note(a),
            kn_warning: a
                .kn_check
                .as_ref()
                .and_then(|c| c.warning.clone())
                .unwrap_or_default(),
            // The estimators' disagreement is a warning (below), not a note.
            notes: a
                .notes
                .iter()
                .filter(|n| Some(*n) != estimator_warning)
                .cloned()
                .collect(),
            warnings: view_warnings(a, estimator_warning),
            // The terms' tests are rows of the table (their Wald z beside
            // the verdict); the list holds what the table does not.
            verdicts: a
                .verdicts
                .iter()
                .map(|v| v.alpha_message.clone())
                .chain(r.earth.as_ref().map(crate::report::earth_rate_line))
                .chain(crate::report::lock_in_line(&r))
                .chain(crate::report::thermal_line(&r))
                .collect(),
            figure_text: figure_text(a),
            noise: format!(
                "noise of Θ from the residuals: white angle noise {} arcsec per revolution, angle random walk {} deg/√h (maximum likelihood, white + random-walk model)",
                sig(a.noise.white_angle_noise_arcsec, 3),
                sig(a.noise.arw_deg_per_sqrt_h(), 3)
            ),
            has_temperature: a.temperature.is_some(),
        })
    }

    /// The revolution of run `id` nearest to `t_s`: what the hover readout
    /// shows.
    pub fn readout(&self, id: u32, t_s: f64) -> Option<Readout> {
        let a = self.analysis(id)?;
        let n = a.time_s.len();
        if n == 0 || !t_s.is_finite() {
            return None;
        }
        let i = a.time_s.partition_point(|&t| t < t_s).min(n - 1);
        let i = if i > 0 && (t_s - a.time_s[i - 1]) < (a.time_s[i] - t_s) {
            i - 1
        } else {
            i
        };
        let t = a.time_s[i];
        let theta_arcsec = a.theta_arcsec_at(i);
        Some(Readout {
            revolution: i + 1,
            t_h: t / 3600.0,
            rate_deg_h: a.rate_deg_h[i],
            theta_arcsec,
            residual_arcsec: theta_arcsec - a.fit4.model.value_arcsec(t),
            corrected_rate_deg_h: a.corrected_rate_deg_h_at(i),
        })
    }

    /// Fits the revolutions of run `id` within `t0_s … t1_s` as a new run
    /// of their own (named and noted as a window fit, in the page, the JSON
    /// and the report); returns its id, or why it cannot be made.
    pub fn fit_window(&mut self, id: u32, t0_s: f64, t1_s: f64) -> Result<u32, String> {
        let entry = self
            .entries
            .iter()
            .find(|e| e.id == id)
            .ok_or("no such run")?;
        if let Some(problem) = self.window_problem(id, t0_s, t1_s) {
            return Err(problem);
        }
        // `window_problem` needs an analysis; the order check holds without.
        if let Some(problem) = crate::plot::window_order_problem((t0_s, t1_s)) {
            return Err(problem);
        }
        let run = entry.run().map_err(|e| e.to_string())?;
        // Revolution i ends at t_i = T_1 + … + T_i, as in the analysis.
        let mut t = 0.0;
        let ends: Vec<f64> = run
            .period_s
            .iter()
            .map(|p| {
                t += p;
                t
            })
            .collect();
        let i0 = ends.partition_point(|&t| t < t0_s);
        let i1 = ends.partition_point(|&t| t <= t1_s);
        let h = |t: f64| crate::format::fixed(t / 3600.0, crate::format::Decimals::Plain(3));
        let name = format!("{} — window fit {} … {} h", entry.name, h(t0_s), h(t1_s));
        let mut window = run.rows(i0..i1, &name);
        window.notes.insert(
            0,
            format!(
                "window fit: a new analysis of revolutions {} … {} of {}{} (t = {} … {} h) only",
                i0 + 1,
                i1,
                entry.name,
                entry
                    .input
                    .as_ref()
                    .map(|i| format!(", SHA-256 {}", i.sha256))
                    .unwrap_or_default(),
                h(t0_s),
                h(t1_s)
            ),
        );
        Ok(self.push_run(&name, Ok(window), false, None))
    }

    /// Why the figures of run `id` cannot show the window `t0_s … t1_s`
    /// (they then show the whole run), or `None` when they can.
    pub fn window_problem(&self, id: u32, t0_s: f64, t1_s: f64) -> Option<String> {
        crate::plot::window_problem(self.analysis(id)?, (t0_s, t1_s))
    }

    /// The table across analysed runs, with mean and standard deviation.
    pub fn comparison(&self) -> ComparisonView {
        let analysed: Vec<(u32, &RunAnalysis)> = self
            .entries
            .iter()
            .filter_map(|e| e.outcome.as_ref().ok().map(|a| (e.id, a)))
            .collect();
        let reports: Vec<RunReport> = analysed.iter().map(|(_, a)| RunReport::from(*a)).collect();
        // (heading, value of a run, significant digits, report key).
        type Quantity = (&'static str, fn(&RunReport) -> f64, usize, &'static str);
        let quantities: [Quantity; 6] = [
            ("α (1/s)", |r| r.alpha_per_s, 4, "alpha_per_s"),
            ("1/α (s)", |r| r.thermal_delay_s, 4, "thermal_delay_s"),
            ("ΔSFC0 (ppm)", |r| r.dsfc0_ppm, 3, "dsfc0_ppm"),
            ("ΔSFC1 (ppm/h)", |r| r.dsfc1_ppm_per_h, 3, "dsfc1_ppm_per_h"),
            ("ΔSFC2 (ppm)", |r| r.dsfc2_ppm, 3, "dsfc2_ppm"),
            (
                "dθ (″/h)",
                |r| r.dtheta_arcsec_per_h,
                3,
                "dtheta_arcsec_per_h",
            ),
        ];
        let terms = [
            CardTerm::Alpha,
            CardTerm::Alpha,
            CardTerm::Constant,
            CardTerm::Quadratic,
            CardTerm::Exponential,
            CardTerm::Quadratic,
        ];
        // Run-to-run spread beside the uncertainty each run reports.
        let stderr_of: [fn(&RunReport) -> Option<f64>; 6] = [
            |r| r.uncertainty.map(|u| u.alpha_per_s.stderr),
            |r| r.uncertainty.map(|u| u.thermal_delay_s.stderr),
            |r| r.uncertainty.map(|u| u.dsfc0_ppm.stderr),
            |r| r.uncertainty.map(|u| u.dsfc1_ppm_per_h.stderr),
            |r| r.uncertainty.map(|u| u.dsfc2_ppm.stderr),
            |r| r.uncertainty.map(|u| u.dtheta_arcsec_per_h.stderr),
        ];
        let mut columns = vec!["run".to_string()];
        columns.extend(quantities.iter().map(|q| q.0.to_string()));
        let rows = reports
            .iter()
            .zip(&analysed)
            .enumerate()
            .map(|(k, (r, &(id, a)))| ComparisonRow {
                id,
                number: k + 1,
                name: r.name.clone(),
                cells: quantities
                    .iter()
                    .zip(&stderr_of)
                    .zip(terms)
                    .map(|(((_, f, d, _), se), term)| {
                        let (value, sigma, _) =
                            with_uncertainty(f(r), se(r).unwrap_or(f64::NAN), *d);
                        let (verdict, reason) = card_verdict(a, term);
                        ComparisonCell {
                            text: if sigma.is_empty() {
                                value
                            } else {
                                format!("{value} ± {sigma}")
                            },
                            verdict,
                            reason,
                        }
                    })
                    .collect(),
            })
            .collect();
        let spreads: Vec<Option<Spread>> = quantities
            .iter()
            .map(|&(_, f, _, key)| Spread::of_identified(&reports, key, f))
            .collect();
        // The σ each run reports, RMS over the runs the spread counts (those
        // that identify the quantity, as the mean and the standard deviation).
        let reported_sd: Vec<Option<f64>> = stderr_of
            .iter()
            .zip(&quantities)
            .map(|(se, &(_, _, _, key))| {
                let s: Vec<f64> = reports
                    .iter()
                    .filter(|r| r.identifies(key))
                    .filter_map(se)
                    .collect();
                (!s.is_empty())
                    .then(|| (s.iter().map(|v| v * v).sum::<f64>() / s.len() as f64).sqrt())
            })
            .collect();
        let mut mean_row = vec!["mean".to_string()];
        let mut std_row = vec!["standard deviation (run to run)".to_string()];
        let mut reported = vec!["reported σ (RMS over runs)".to_string()];
        for ((spread, sd), q) in spreads.iter().zip(&reported_sd).zip(&quantities) {
            let (mean, std) = summary_cells(spread.as_ref(), *sd, q.2);
            mean_row.push(mean);
            std_row.push(std);
            reported.push(sd.map_or_else(|| "–".to_string(), |v| sigma_text(v, q.2)));
        }
        let mut footer = vec![mean_row, std_row, reported];
        if spreads.iter().flatten().any(|s| s.left_out > 0) {
            let mut left = vec!["runs left out (not identifiable there)".to_string()];
            left.extend(spreads.iter().map(|s| {
                s.as_ref()
                    .map_or_else(|| "all".to_string(), |s| s.left_out.to_string())
            }));
            footer.push(left);
        }
        ComparisonView {
            columns,
            rows,
            footer,
        }
    }

    /// The JSON report, as `rlg-sfc analyze --json` writes it, without its
    /// provenance (see [`Session::record`]).
    pub fn report(&self) -> Report {
        report_of(self.entries.iter().map(|e| &e.outcome))
    }

    /// Sets the record's optional gyro serial number and operator (blank is
    /// none).
    pub fn set_record(&mut self, gyro_serial: Option<&str>, operator: Option<&str>) {
        let p = Provenance::new(String::new(), &self.settings, Vec::new())
            .with_record(gyro_serial, operator);
        self.gyro_serial = p.gyro_serial;
        self.operator = p.operator;
    }

    /// The provenance of a record made at `created_utc` (RFC 3339): the
    /// settings, gyro serial, operator and every file read.
    pub fn provenance(&self, created_utc: &str) -> Provenance {
        Provenance::new(
            created_utc.to_string(),
            &self.settings,
            self.entries
                .iter()
                .filter_map(|e| e.input.clone())
                .collect(),
        )
        .with_record(self.gyro_serial.as_deref(), self.operator.as_deref())
    }

    /// The JSON report as a test record made at `created_utc`.
    pub fn record(&self, created_utc: &str) -> Report {
        self.report().with_provenance(self.provenance(created_utc))
    }

    pub fn errors(&self) -> Vec<&Error> {
        self.entries
            .iter()
            .filter_map(|e| e.outcome.as_ref().err())
            .collect()
    }

    /// The saved-model file of one analysed run, made at `created_utc`.
    pub fn model_json(&self, id: u32, created_utc: &str) -> Option<String> {
        let entry = self.entries.iter().find(|e| e.id == id)?;
        let a = entry.outcome.as_ref().ok()?;
        let provenance = ModelProvenance::of(&self.provenance(created_utc), entry.input.clone());
        Some(
            SavedModel::from_analysis(a)
                .with_provenance(provenance)
                .to_json(),
        )
    }

    /// What an exported figure of run `id` carries: its title line (the
    /// figure's title and the run's name), a provenance line drawn under
    /// it, and the PNG text entries (keyword, text) of the file.
    pub fn figure_record(
        &self,
        id: u32,
        figure_title: &str,
        created_utc: &str,
    ) -> Option<FigureRecord> {
        let entry = self.entries.iter().find(|e| e.id == id)?;
        let a = entry.outcome.as_ref().ok()?;
        let p = self.provenance(created_utc);
        let kn = match (a.kn_pulse_per_arcsec, a.kn_source) {
            (Some(kn), KnSource::User) => format!("K_n = {kn} (setting)"),
            (Some(kn), KnSource::File) => format!("K_n = {kn} (file)"),
            _ => "K_n not needed".to_string(),
        };
        let mut first = vec![
            format!("{} {}", p.software, p.version),
            created_utc.to_string(),
        ];
        if let Some(input) = &entry.input {
            first.push(format!("SHA-256 {}…", &input.sha256[..16]));
        }
        let mut line = vec![kn.clone()];
        line.push(format!("θ = {}°", a.theta_deg));
        line.push(format!("{} estimate", a.estimator.name()));
        if let Some(serial) = &p.gyro_serial {
            line.push(format!("gyro {serial}"));
        }
        if let Some(operator) = &p.operator {
            line.push(format!("operator {operator}"));
        }
        let title = format!("{figure_title} — {}", entry.name);
        let mut text = vec![
            ("Title".to_string(), title.clone()),
            (
                "Software".to_string(),
                format!("{} {}", p.software, p.version),
            ),
            ("Creation Time".to_string(), created_utc.to_string()),
            (
                "Source".to_string(),
                match &entry.input {
                    Some(i) => format!("{} ({} bytes, SHA-256 {})", i.name, i.size_bytes, i.sha256),
                    None => entry.name.clone(),
                },
            ),
            (
                "Description".to_string(),
                format!(
                    "{kn}, θ = {}°, {} estimate",
                    a.theta_deg,
                    a.estimator.name()
                ),
            ),
        ];
        if let Some(operator) = &p.operator {
            text.push(("Author".to_string(), operator.clone()));
        }
        if let Some(serial) = &p.gyro_serial {
            text.push(("Comment".to_string(), format!("gyro serial {serial}")));
        }
        Some(FigureRecord {
            title,
            subtitle: [first.join(" · "), line.join(" · ")],
            text,
        })
    }

    /// The per-revolution series CSV of run `id` as a test record made at
    /// `created_utc`: [`Self::series_csv_head`], then the rows of
    /// [`crate::report::series_csv`].
    pub fn series_csv(&self, id: u32, created_utc: &str) -> Option<String> {
        let mut cursor = crate::report::SeriesCsvCursor::default();
        let mut out = self.series_csv_head(id, created_utc, &cursor)?.into_bytes();
        // Writing to a Vec cannot fail.
        let _ = cursor.write_rows(self.analysis(id)?, usize::MAX, &mut out);
        String::from_utf8(out).ok()
    }

    /// The lines of run `id`'s series CSV before its rows: `# keyword:
    /// text` lines with the provenance (as in a PNG export), then the
    /// column header of `cursor`.
    pub fn series_csv_head(
        &self,
        id: u32,
        created_utc: &str,
        cursor: &crate::report::SeriesCsvCursor,
    ) -> Option<String> {
        let record = self.figure_record(id, "Per-revolution series", created_utc)?;
        let mut out: String = record
            .text
            .iter()
            .map(|(k, v)| {
                format!(
                    "{}\n",
                    crate::format::csv_comment_line(&format!("# {k}: {v}"))
                )
            })
            .collect();
        out.push_str(&cursor.header(self.analysis(id)?));
        Some(out)
    }

    /// The input record (name, size, SHA-256) of one run.
    pub fn input(&self, id: u32) -> Option<&InputFile> {
        self.entries.iter().find(|e| e.id == id)?.input.as_ref()
    }

    /// Loads a saved model to apply to every run.
    pub fn set_model(&mut self, name: &str, text: &str) -> Result<(), Error> {
        self.model = Some(SavedModel::from_json(name, text)?);
        Ok(())
    }

    pub fn clear_model(&mut self) {
        self.model = None;
    }

    /// One run corrected with the loaded model.
    pub fn correction(&self, id: u32) -> Option<Result<Correction, Error>> {
        let model = self.model.as_ref()?;
        let entry = self.entries.iter().find(|e| e.id == id)?;
        Some(
            entry
                .run()
                .and_then(|run| correct_run(model, &run, &self.settings)),
        )
    }

    /// What the page shows of a run corrected with the loaded model.
    pub fn model_view(&self, id: u32) -> Option<ModelView> {
        let model = self.model.as_ref()?;
        let result = self.correction(id)?;
        Some(match result {
            Ok(c) => {
                let mut rows = vec![
                    (
                        "per-revolution noise (1σ)".to_string(),
                        sig(c.rate_noise_before_deg_h, 4),
                        sig(c.rate_noise_after_deg_h, 4),
                        "deg/h".to_string(),
                    ),
                    (
                        "drift: σ of the moving mean".to_string(),
                        sig(c.trend_before_deg_h, 3),
                        sig(c.trend_after_deg_h, 3),
                        "deg/h".to_string(),
                    ),
                ];
                if let Some(sd) = c.correction_sd_deg_h {
                    rows.push((
                        "thermal correction 1σ (RMS over the run)".into(),
                        String::new(),
                        sig(sd, 3),
                        "deg/h".into(),
                    ));
                }
                if let (Some(b), Some(a)) = (&c.noise_before, &c.noise_after) {
                    rows.push((
                        "Allan: angle random walk".into(),
                        noise_coefficient(b.arw_deg_per_sqrt_h),
                        noise_coefficient(a.arw_deg_per_sqrt_h),
                        "deg/√h".into(),
                    ));
                    rows.push((
                        "Allan: bias instability".into(),
                        noise_coefficient(b.bias_instability_deg_h),
                        noise_coefficient(a.bias_instability_deg_h),
                        "deg/h".into(),
                    ));
                    rows.push((
                        "Allan: white angle noise".into(),
                        noise_coefficient(b.white_angle_noise_arcsec),
                        noise_coefficient(a.white_angle_noise_arcsec),
                        "arcsec".into(),
                    ));
                }
                ModelView {
                    source: format!(
                        "corrected with the saved model of {} (1/α = {} s, ΔSFC1 = {} ppm/h, ΔSFC2 = {} ppm)",
                        model.source_run,
                        sig(1.0 / model.terms.alpha_per_s, 4),
                        sig(model.terms.dsfc1_ppm_per_h, 3),
                        sig(model.terms.dsfc2_ppm, 3)
                    ),
                    rows,
                    warnings: c.warnings.clone(),
                    error: None,
                }
            }
            Err(e) => ModelView {
                source: format!("saved model of {}", model.source_run),
                rows: Vec::new(),
                warnings: Vec::new(),
                error: Some(e.to_string()),
            },
        })
    }

    /// The self-contained HTML report of every analysed run, made at
    /// `created_utc`, led by its provenance.
    pub fn html_report(&self, created_utc: &str) -> String {
        html_report(&self.record(created_utc), &self.analysed())
    }
}

/// The comparison's mean and run-to-run standard deviation of one
/// quantity, rounded as the cards are: σ to two significant digits, the
/// mean to its decimal (to the reported σ's where there is one run).
fn summary_cells(
    spread: Option<&Spread>,
    reported_sd: Option<f64>,
    digits: usize,
) -> (String, String) {
    let Some(s) = spread else {
        return ("–".to_string(), "–".to_string());
    };
    let scale = s
        .std
        .filter(|v| *v > 0.0)
        .or(reported_sd)
        .unwrap_or(f64::NAN);
    let (mean, _, _) = with_uncertainty(s.mean, scale, digits);
    let std = s
        .std
        .map_or_else(|| "–".to_string(), |v| sigma_text(v, digits));
    (mean, std)
}

/// A standard deviation to two significant digits (0 as "0").
fn sigma_text(v: f64, digits: usize) -> String {
    match with_uncertainty(v, v, digits).1 {
        t if t.is_empty() => sig(v, 2),
        t => t,
    }
}

/// The page's card of each term of Eq. (10), in [`Term::ALL`]'s order: its
/// value ± 1σ, its 95% interval, its verdict, and the other estimate's
/// value beside it.
fn term_cards(a: &RunAnalysis, r: &RunReport) -> Vec<Card> {
    // The other estimate of each card's quantity (the report's "ml", or
    // its "paper" when the maximum-likelihood one is reported).
    let other: Option<(&str, &crate::report::EstimateReport)> = match (&r.paper, &r.ml) {
        (Some(p), _) => Some(("paper", p)),
        (None, Some(m)) => Some(("maximum likelihood", &m.estimate)),
        _ => None,
    };
    Term::ALL
        .into_iter()
        .map(|term| {
            let spec = CardSpec::of(term);
            let e = r.uncertainty.as_ref().map(|u| u.of(term));
            let (value, sigma, decimals) = with_uncertainty(
                r.value_of(term),
                e.map_or(f64::NAN, |e| e.stderr),
                spec.digits,
            );
            let (verdict, reason) = card_verdict(a, spec.fit_term);
            let unit = spec.unit;
            Card {
                label: spec.label.into(),
                symbol: term.label().into(),
                value,
                plus_minus: if sigma.is_empty() {
                    String::new()
                } else {
                    format!("± {sigma}")
                },
                interval: e
                    .map(|e| {
                        format!(
                            "95% interval {} … {} {unit}",
                            fixed(e.ci95[0], decimals),
                            fixed(e.ci95[1], decimals)
                        )
                    })
                    .unwrap_or_default(),
                unit: unit.into(),
                detail: card_detail(term, r),
                other: other
                    .map(|(label, e)| other_estimate_text(label, e, term, &spec))
                    .unwrap_or_default(),
                verdict,
                reason,
            }
        })
        .collect()
}

/// How a term's card is written: its label, the fit term whose verdict it
/// carries, its significant digits and its unit.
struct CardSpec {
    label: &'static str,
    fit_term: CardTerm,
    digits: usize,
    unit: &'static str,
}

impl CardSpec {
    fn of(term: Term) -> CardSpec {
        let spec = |label, fit_term, digits, unit| CardSpec {
            label,
            fit_term,
            digits,
            unit,
        };
        match term {
            Term::Alpha => spec("α", CardTerm::Alpha, 4, "1/s"),
            Term::ThermalDelay => spec("thermal delay 1/α", CardTerm::Alpha, 4, "s"),
            Term::Dsfc0 => spec("ΔSFC0", CardTerm::Constant, 3, "ppm"),
            Term::Dsfc1 => spec("ΔSFC1", CardTerm::Quadratic, 3, "ppm/h"),
            Term::Dsfc2 => spec("ΔSFC2", CardTerm::Exponential, 3, "ppm"),
            Term::Dtheta => spec("dθ", CardTerm::Quadratic, 3, "″/h"),
        }
    }
}

/// The line under a term's card.
fn card_detail(term: Term, r: &RunReport) -> String {
    match term {
        Term::Alpha => "exponential rate (Eq. 7)".into(),
        Term::ThermalDelay => format!("{} min", sig(r.thermal_delay_min, 3)),
        Term::Dsfc0 => "relative to the run mean".into(),
        Term::Dsfc1 => "linear term".into(),
        Term::Dsfc2 => "exponential term".into(),
        Term::Dtheta => format!("installation angle θ = {}°", sig(r.theta_deg, 3)),
    }
}

/// The other estimate's value of `term` (± 1σ where it has one), as its
/// card shows it.
fn other_estimate_text(
    label: &str,
    e: &crate::report::EstimateReport,
    term: Term,
    spec: &CardSpec,
) -> String {
    let (value, u) = (e.value_of(term), e.uncertainty.map(|u| *u.of(term)));
    let (value, sigma, _) = with_uncertainty(value, u.map_or(f64::NAN, |u| u.stderr), spec.digits);
    let unit = spec.unit;
    if sigma.is_empty() {
        format!("{label}: {value} {unit}")
    } else {
        format!("{label}: {value} ± {sigma} {unit}")
    }
}

/// The card of the temperature's time constant τ_T (a run with a
/// temperature column).
fn temperature_card(t: &crate::thermal::TemperatureAnalysis, r: &RunReport) -> Card {
    let tau = t.tau_t_s.map_or("–".to_string(), |v| sig(v, 4));
    Card {
        label: "thermal time constant τ_T".into(),
        symbol: "τ_T".into(),
        value: tau,
        plus_minus: String::new(),
        interval: t
            .tau_t_ci95
            .map(|ci| format!("95% interval {} … {} s", sig(ci[0], 4), sig(ci[1], 4)))
            .unwrap_or_default(),
        unit: "s".into(),
        detail: match (t.ratio_to_thermal_delay, t.ratio_ci95) {
            (Some(q), Some(ci)) => format!(
                "τ_T/(1/α) = {} (95%: {} … {})",
                sig(q, 3),
                sig(ci[0], 3),
                sig(ci[1], 3)
            ),
            (Some(q), None) => format!("τ_T/(1/α) ≈ {}", sig(q, 3)),
            _ => t.note.clone().unwrap_or_default(),
        },
        other: r
            .thermal_model
            .as_ref()
            .map(|m| {
                format!(
                    "the run supports the {} model",
                    match m.preferred {
                        crate::thermal::PreferredModel::Thermal => "thermal",
                        crate::thermal::PreferredModel::Time => "time",
                    }
                )
            })
            .unwrap_or_default(),
        verdict: if t.status == crate::thermal::ResponseStatus::Fits {
            Verdict::Ok
        } else {
            Verdict::Doubtful
        },
        reason: if t.status == crate::thermal::ResponseStatus::Fits {
            String::new()
        } else {
            t.note
                .clone()
                .unwrap_or_else(|| "the temperature is not a first-order response".to_string())
        },
    }
}

/// Where the run's K_n came from.
fn kn_note(a: &RunAnalysis) -> String {
    match (a.kn_source, a.kn_pulse_per_arcsec) {
        (KnSource::User, Some(kn)) => format!("K_n = {kn} pulse/arcsec from the K_n field"),
        (KnSource::File, Some(kn)) => {
            format!("K_n = {kn} pulse/arcsec from the file's comment line (the K_n field is empty)")
        }
        _ => "rates given in deg/h: K_n not needed".to_string(),
    }
}

/// The run's warnings: with verdicts, what they find doubtful (α's message
/// covers a fit that ended at the edge of the search); without, the fit's
/// status; then the paper's intervals found too narrow by maximum
/// likelihood.
fn view_warnings(a: &RunAnalysis, estimator_warning: Option<&String>) -> Vec<String> {
    match &a.verdicts {
        Some(v) => [
            (!v.alpha_identifiable).then(|| v.alpha_message.clone()),
            (v.alpha_identifiable && !v.exponential.supported)
                .then(|| v.exponential.message.clone()),
            (!v.quadratic.supported).then(|| v.quadratic.message.clone()),
        ]
        .into_iter()
        .flatten()
        .collect::<Vec<String>>(),
        None => fit_warning(a).into_iter().collect(),
    }
    .into_iter()
    .chain(estimator_warning.cloned())
    .collect()
}

/// A number's verdict: what the run says about the term it comes from
/// (ΔSFC1 and dθ from b2, ΔSFC2 from the exponential, α and 1/α from the
/// time constant), or the fit's problem when no verdicts were made.
fn card_verdict(a: &RunAnalysis, term: CardTerm) -> (Verdict, String) {
    let tau = a.terms.thermal_delay_s;
    let longest = crate::uncertainty::longest_thermal_delay_s(tau, a.uncertainty.as_ref());
    match (&a.verdicts, term) {
        (Some(v), CardTerm::Constant | CardTerm::Quadratic)
            if !v.polynomial_identified(longest, a.duration_s()) =>
        {
            (Verdict::NotIdentifiable, v.polynomial_message(tau, longest))
        }
        (_, CardTerm::Constant) => (Verdict::Ok, String::new()),
        (Some(v), CardTerm::Alpha) if !v.alpha_identifiable => {
            (Verdict::NotIdentifiable, v.alpha_message.clone())
        }
        (Some(v), CardTerm::Quadratic) if !v.quadratic.supported => {
            (Verdict::NotSupported, v.quadratic.message.clone())
        }
        (Some(v), CardTerm::Exponential) if !v.exponential.supported => {
            (Verdict::NotSupported, v.exponential.message.clone())
        }
        (None, CardTerm::Alpha | CardTerm::Exponential) => match fit_warning(a) {
            Some(w) => (Verdict::Doubtful, w),
            None => (Verdict::Ok, String::new()),
        },
        _ => (Verdict::Ok, String::new()),
    }
}

/// What each figure of a run shows, in words (the figures' text alternatives).
fn figure_text(a: &RunAnalysis) -> Vec<(String, String)> {
    use crate::plot::Figure;
    let h = |t: f64| sig(t / 3600.0, 3);
    let span = format!(
        "{} revolutions over {} … {} h",
        a.revolutions(),
        h(a.time_s.first().copied().unwrap_or(0.0)),
        h(a.time_s.last().copied().unwrap_or(0.0))
    );
    let t = &a.terms;
    Figure::of_run(a)
        .into_iter()
        .map(|f| {
            let text = match f {
                Figure::Rate => format!("Output rate ω per revolution, {span}, with its moving mean; mean output Ω_m = {} deg/h.", sig(a.mean_rate_deg_h, 6)),
                Figure::Theta4 => format!("Angle-time curve Θ(t), {span}, with the 4-term fit (RMS {} arcsec) and its residuals below.", sig(a.fit4.rms_arcsec, 3)),
                Figure::Theta3 => format!("Angle-time curve Θ(t), {span}, with the 3-term fit (RMS {} arcsec) and its residuals below.", sig(a.fit3.rms_arcsec, 3)),
                Figure::SfcChange => "Scale-factor change dΘ/dt + Ω_m of the 4-term fit over the moving mean of ω, with its 95% band.".to_string(),
                Figure::Corrected => "Output corrected by dΘ/dt: per-revolution values and the moving means before and after the correction.".to_string(),
                Figure::SfcTerms => format!("ΔSFC(t) and its terms: ΔSFC0 = {} ppm, ΔSFC1 = {} ppm/h, ΔSFC2 = {} ppm, 1/α = {} s.", sig(t.dsfc0_ppm, 3), sig(t.dsfc1_ppm_per_h, 3), sig(t.dsfc2_ppm, 3), sig(t.thermal_delay_s, 4)),
                Figure::Allan => "Allan deviation of the output rate against the averaging time, before and after the correction, with 95% intervals; drawn from the whole run.".to_string(),
                Figure::Temperature => match &a.temperature {
                    Some(temp) => format!(
                        "Temperature columns ({}) over the run, with the first-order response fitted to the first{}.",
                        temp.columns.join(", "),
                        temp.tau_t_s.map_or(String::new(), |tau| format!(" (τ_T = {} s)", sig(tau, 3)))
                    ),
                    None => "No temperature column in this run.".to_string(),
                },
            };
            (f.id().to_string(), text)
        })
        .collect()
}

fn fit_warning(a: &RunAnalysis) -> Option<String> {
    fit_status_problem(a.fit4.status).map(str::to_string)
}

/// The "Plan the next run" panel of a run: the recommended duration in
/// words, or why there is none, and the figure's text alternative.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanView {
    /// The plan could be made (the figure is drawn).
    pub ok: bool,
    /// What the plan says, in a sentence or two.
    pub text: String,
    /// Which input field a problem belongs to (a term key), if any.
    pub field: Option<String>,
    pub recommended_h: Option<f64>,
    pub limited_by: Option<String>,
    pub identifiable_from_h: Option<f64>,
    pub run_duration_h: Option<f64>,
    /// The figure's text alternative.
    pub figure_label: String,
}

impl PlanView {
    fn problem(text: String, field: Option<String>) -> PlanView {
        PlanView {
            ok: false,
            text,
            field,
            recommended_h: None,
            limited_by: None,
            identifiable_from_h: None,
            run_duration_h: None,
            figure_label: String::new(),
        }
    }
}

impl Session {
    /// The plan of the next run from run `id`, for the page's figure
    /// ([`crate::plan::figure_durations_h`]); targets as typed, `(key,
    /// text)`, empty texts skipped. `Err((message, field))`.
    pub fn plan(
        &self,
        id: u32,
        targets: &[(String, String)],
    ) -> Result<crate::plan::Plan, (String, Option<String>)> {
        use crate::plan::{basis_of_run, figure_durations_h, plan, PlanBasis, Target};
        let a = self
            .analysis(id)
            .ok_or_else(|| ("no analysed run is selected".to_string(), None))?;
        let mut parsed = Vec::new();
        for (key, text) in targets {
            let text = text.trim();
            if text.is_empty() {
                continue;
            }
            let t = Target::parse(&format!("{key}={text}")).map_err(|e| (e, Some(key.clone())))?;
            parsed.push(t);
        }
        let inputs = basis_of_run(a).map_err(|why| {
            (
                format!("This run cannot be the basis of a plan: {why}."),
                None,
            )
        })?;
        let basis = PlanBasis::new(inputs).map_err(|e| (e.to_string(), None))?;
        Ok(plan(basis, &figure_durations_h(), &parsed))
    }

    /// The panel's words for [`Session::plan`].
    pub fn plan_view(&self, id: u32, targets: &[(String, String)]) -> PlanView {
        let p = match self.plan(id, targets) {
            Ok(p) => p,
            Err((text, field)) => return PlanView::problem(text, field),
        };
        let identifiable = match p.identifiable_from_h {
            Some(h) => format!("α is identifiable from a run of {} h on.", sig(h, 2)),
            None => format!(
                "α is not identifiable in a run of up to {} h.",
                crate::plan::PLAN_RANGE_H.1
            ),
        };
        let this_run = p
            .basis
            .run_duration_h
            .map(|h| format!(" This run: {} h.", sig(h, 3)))
            .unwrap_or_default();
        let recommendation = match &p.recommended {
            None => {
                "Give the largest σ you accept for a term to get the shortest run that meets it."
                    .to_string()
            }
            Some(r) => match (r.duration_h, r.limited_by) {
                (Some(h), Some(limit)) => format!(
                    "Recommended: a run of {} h, limited by {}.",
                    sig(h, 3),
                    crate::terms::Term::from_key(limit).map_or(limit, |t| t.label())
                ),
                (_, limit) => format!(
                    "No run of up to {} h meets the targets{}.",
                    crate::plan::PLAN_RANGE_H.1,
                    limit
                        .and_then(crate::terms::Term::from_key)
                        .map(|t| format!(" (not met: {})", t.label()))
                        .unwrap_or_default()
                ),
            },
        };
        let terms: Vec<&str> = crate::plot::plan_figure_terms(&p)
            .iter()
            .map(|t| t.label())
            .collect();
        PlanView {
            ok: true,
            text: format!("{recommendation} {identifiable}{this_run}"),
            field: None,
            recommended_h: p.recommended.as_ref().and_then(|r| r.duration_h),
            limited_by: p.recommended.as_ref().and_then(|r| r.limited_by).map(str::to_string),
            identifiable_from_h: p.identifiable_from_h,
            run_duration_h: p.basis.run_duration_h,
            figure_label: format!(
                "Predicted standard deviation of {} against the run's duration from {} to {} h (log axes). {recommendation}",
                terms.join(", "),
                crate::plan::PLAN_RANGE_H.0,
                crate::plan::PLAN_RANGE_H.1
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::analyze;
    use crate::ingest::read_run;
    use crate::pipeline::analyze_run;

    fn csv(spec: &SimulationSpec) -> Vec<u8> {
        simulate(spec).to_csv().into_bytes()
    }

    fn json(outcome: &FileOutcome) -> String {
        report_of([outcome]).to_json()
    }

    /// A window on a run that was read but not analysed (no K_n) has no
    /// analysis to check it against: a reversed or non-finite window is an
    /// error, not a slice out of order (a panic, and the page's engine
    /// with it).
    #[test]
    fn a_window_on_an_unanalysed_run_is_checked_by_itself() {
        let text = String::from_utf8(csv(&SimulationSpec::paper_like(2))).unwrap();
        let without_kn: String = text
            .lines()
            .filter(|l| !l.starts_with("# kn"))
            .map(|l| format!("{l}\n"))
            .collect();
        let mut session = Session::new();
        let id = session.add_file("no_kn.csv", without_kn.into_bytes());
        assert!(session.analysis(id).is_none());
        for (t0, t1) in [(3600.0, 1800.0), (f64::NAN, 10.0), (0.0, f64::INFINITY)] {
            let e = session.fit_window(id, t0, t1).unwrap_err();
            assert!(!e.is_empty(), "{t0} … {t1}");
        }
    }

    #[test]
    fn the_comparisons_summary_rows_are_rounded_to_their_spread() {
        let mut session = Session::new();
        for seed in [3, 4, 5] {
            let spec = SimulationSpec {
                revolutions: 8000,
                ..SimulationSpec::paper_like(seed)
            };
            session.add_file(
                &format!("run{seed}.csv"),
                simulate(&spec).to_csv().into_bytes(),
            );
        }
        let view = session.comparison();
        assert_eq!(view.rows.len(), 3);
        let [mean, std, reported] = [&view.footer[0], &view.footer[1], &view.footer[2]];
        for k in 1..view.columns.len() {
            let digits = |t: &str| {
                t.chars()
                    .filter(|c| c.is_ascii_digit())
                    .skip_while(|&c| c == '0')
                    .count()
            };
            if std[k] != "–" {
                // σ to two significant digits (whole numbers at least, as
                // the cards show 767 s), the mean to the same decimal.
                let whole = !std[k].contains('.');
                assert!(
                    digits(&std[k]) <= 2 || whole,
                    "{}: std {}",
                    view.columns[k],
                    std[k]
                );
                let decimals = |t: &str| {
                    t.split_once('.').map_or(0, |(_, d)| {
                        d.chars().take_while(char::is_ascii_digit).count()
                    })
                };
                if !std[k].contains('e') {
                    assert_eq!(
                        decimals(&mean[k]),
                        decimals(&std[k]),
                        "{}: {} ± {}",
                        view.columns[k],
                        mean[k],
                        std[k]
                    );
                }
            }
            if reported[k] != "–" {
                assert!(
                    digits(&reported[k]) <= 2 || !reported[k].contains('.'),
                    "{}: reported {}",
                    view.columns[k],
                    reported[k]
                );
            }
        }
    }

    #[test]
    fn a_run_without_an_identifiable_alpha_marks_its_polynomial_terms_and_leaves_the_summary() {
        // No scale-factor change at all: the 4-term fit's α runs to the
        // longest time constant and b3·e^(−αt) takes over b1 and b2.
        let flat = SimulationSpec {
            dsfc1_ppm_per_h: 0.0,
            dsfc2_ppm: 0.0,
            ..SimulationSpec::paper_like(3)
        };
        let mut session = Session::new();
        let paper = session.add_file("paper.csv", csv(&SimulationSpec::paper_like(1)));
        let id = session.add_file("flat.csv", csv(&flat));
        let view = session.run_view(id).unwrap();
        let verdict = |label: &str| {
            view.cards
                .iter()
                .find(|c| c.label.starts_with(label))
                .map(|c| (c.verdict, c.reason.clone()))
                .unwrap()
        };
        let (alpha, reason) = verdict("α");
        assert_eq!(alpha, Verdict::NotIdentifiable, "{reason}");
        let a = session.analysis(id).unwrap();
        let long = a.terms.thermal_delay_s >= 0.1 * a.duration_s();
        for label in ["ΔSFC0", "ΔSFC1", "dθ"] {
            let (v, reason) = verdict(label);
            assert_eq!(
                v == Verdict::NotIdentifiable,
                long,
                "{label}: {v:?} {reason}"
            );
            if long {
                assert!(reason.contains("trades off against b1 and b2"), "{reason}");
            }
        }
        // The paper-like run alone makes the summary's 1/α and ΔSFC2.
        let reports: Vec<RunReport> = [paper, id]
            .iter()
            .map(|&i| RunReport::from(session.analysis(i).unwrap()))
            .collect();
        let summary = crate::report::Summary::of(&reports, 0);
        let tau = summary.thermal_delay_s.unwrap();
        assert_eq!(tau.left_out, 1);
        assert_eq!(tau.mean, reports[0].thermal_delay_s);
    }

    #[test]
    fn the_earth_rate_and_lock_in_lines_follow_the_settings() {
        let spec = SimulationSpec {
            revolutions: 3000,
            ..SimulationSpec::paper_like(5)
        };
        let mut session = Session::new();
        let id = session.add_file("earth.csv", csv(&spec));
        let before = session.run_view(id).unwrap();
        assert!(!before
            .verdicts
            .iter()
            .any(|v| v.starts_with("Earth rate") || v.starts_with("Lock-in")));
        session.set_settings(Settings {
            latitude_deg: Some(28.166_862_695),
            lock_in_deg_h: Some(100.0),
            ..Settings::default()
        });
        let view = session.run_view(id).unwrap();
        let earth = view
            .verdicts
            .iter()
            .find(|v| v.starts_with("Earth rate"))
            .unwrap();
        assert!(earth.contains("Ω_e = Ω_E·sin φ = 7.100 deg/h"), "{earth}");
        assert!(
            view.verdicts
                .iter()
                .any(|v| v.starts_with("Lock-in: (Ω₁/KΩ_r)² = 0.0130 ppm")),
            "{:?}",
            view.verdicts
        );
        assert!(view
            .rows
            .iter()
            .any(|r| r.quantity == "bias Ω_m − Ω_e" && !r.uncertainty.is_empty()));
        // Each verdict is said once: the terms' tests in the table only.
        for row in view.rows.iter().filter(|r| r.quantity.contains("Wald z")) {
            assert!(!view.verdicts.contains(&row.uncertainty), "{row:?}");
        }
        assert!(view.rows.iter().any(|r| r.quantity.contains("Wald z")));
        // Cards and the other rows are as before.
        assert_eq!(view.cards.len(), before.cards.len());
        for (a, b) in view.cards.iter().zip(&before.cards) {
            assert_eq!(a.value, b.value);
        }
        session.set_settings(Settings::default());
        assert_eq!(session.run_view(id).unwrap().rows.len(), before.rows.len());
    }

    #[test]
    fn the_estimators_disagreement_is_a_warning_on_the_page() {
        // 1/α = 1000 s, seed 1002: the paper's least squares finds a fifth
        // of α (tests/estimators.rs); seed 1000: the estimates agree.
        let fast = |seed| SimulationSpec {
            alpha_per_s: 1.0 / 1000.0,
            ..SimulationSpec::paper_like(seed)
        };
        let mut session = Session::new();
        let miss = session.add_file("miss.csv", csv(&fast(1002)));
        let agree = session.add_file("agree.csv", csv(&fast(1000)));
        let view = session.run_view(miss).unwrap();
        let warned: Vec<&String> = view
            .warnings
            .iter()
            .filter(|w| w.contains("Hausman"))
            .collect();
        assert_eq!(warned.len(), 1, "{:?}", view.warnings);
        assert!(
            !view.notes.iter().any(|n| n.contains("Hausman")),
            "shown once, among the warnings: {:?}",
            view.notes
        );
        let view = session.run_view(agree).unwrap();
        assert!(!view.warnings.iter().any(|w| w.contains("Hausman")));
    }

    #[test]
    fn the_series_csvs_provenance_lines_carry_no_formula() {
        let mut session = Session::new();
        session.set_record(Some("@SUM(1)"), Some("-2+3"));
        let name = "x,=HYPERLINK(\"http://e.x\");+1.csv";
        let id = session.add_file(name, csv(&SimulationSpec::paper_like(1)));
        let text = session.series_csv(id, "2026-01-01T00:00:00Z").unwrap();
        let head: Vec<&str> = text.lines().take_while(|l| l.starts_with('#')).collect();
        let source = head.iter().find(|l| l.starts_with("# Source: ")).unwrap();
        // Split as a spreadsheet would, every part after the first begins
        // with a quote where it would have been a formula.
        assert!(
            source.starts_with("# Source: x,'=HYPERLINK(\"http://e.x\");'+1.csv ("),
            "{source}"
        );
        for line in &head {
            for part in line.split([',', ';', '\t']).skip(1) {
                let part = part.trim_start_matches([' ', '"']);
                assert!(
                    !part.starts_with(['=', '+', '-', '@']),
                    "{part:?} of {line:?}"
                );
            }
        }
        assert!(
            head.iter().any(|l| l.starts_with("# Author: -2+3")),
            "{head:?}"
        );
    }

    #[test]
    fn the_series_csv_in_parts_is_the_series_csv() {
        use crate::report::SeriesCsvCursor;
        let mut session = Session::new();
        let id = session.add_example();
        let whole = session.series_csv(id, "2026-01-01T00:00:00Z").unwrap();
        let a = session.analysis(id).unwrap();
        // The rows as the analysis's own Θ gives them.
        let theta: Vec<f64> = a.theta_arcsec_iter().collect();
        let rows: Vec<&str> = whole.lines().filter(|l| !l.starts_with('#')).collect();
        assert_eq!(rows.len(), a.revolutions() + 1);
        for i in [0, 1, a.revolutions() / 2, a.revolutions() - 1] {
            let field: f64 = rows[i + 1].split(',').nth(4).unwrap().parse().unwrap();
            assert_eq!(field, theta[i], "row {i}");
        }
        // Parts of 7 rows (and one of the rest) joined: the same bytes.
        let mut cursor = SeriesCsvCursor::default();
        let mut joined = session
            .series_csv_head(id, "2026-01-01T00:00:00Z", &cursor)
            .unwrap()
            .into_bytes();
        let mut parts = 0;
        while !cursor.is_done(a) {
            cursor.write_rows(a, 7, &mut joined).unwrap();
            parts += 1;
        }
        assert_eq!(parts, a.revolutions().div_ceil(7));
        assert_eq!(String::from_utf8(joined).unwrap(), whole);
        assert_eq!(whole, {
            let head = session
                .series_csv_head(id, "2026-01-01T00:00:00Z", &SeriesCsvCursor::default())
                .unwrap();
            let body = crate::report::series_csv(a);
            // series_csv has the column header too: once.
            head + body.split_once('\n').unwrap().1
        });
    }

    #[test]
    fn a_run_lends_its_periods_to_its_analysis_and_gets_them_back() {
        let spec = SimulationSpec {
            revolutions: 6000,
            ..SimulationSpec::paper_like(3)
        };
        let bytes = csv(&spec);
        let as_read = read_run("lent.csv", &bytes, &ColumnMapping::default()).unwrap();
        let mut session = Session::new();
        let id = session.add_file("lent.csv", bytes);
        let entry = &session.entries[0];
        assert!(
            entry.run.as_ref().unwrap().period_s.is_empty(),
            "periods held twice"
        );
        assert!(
            entry.run.as_ref().unwrap().count.is_none(),
            "counts held beside the rates"
        );
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&session.analysis(id).unwrap().period_s),
            bits(&as_read.period_s)
        );
        assert_eq!(*entry.run().unwrap(), as_read, "the run with its periods");
        let fresh = |settings: &Settings| json(&analyze_run(&as_read, settings));
        assert_eq!(json(&entry.outcome), fresh(&session.settings()));

        // Analysed again (new K_n, then θ, then back): as a fresh analysis.
        let first = session.settings();
        for settings in [
            Settings {
                kn_pulse_per_arcsec: Some(spec.kn_pulse_per_arcsec * (1.0 + 2e-6)),
                ..first
            },
            Settings {
                theta_deg: 2.0,
                ..first
            },
            first,
        ] {
            session.set_settings(settings);
            let entry = &session.entries[0];
            assert!(entry.run.as_ref().unwrap().period_s.is_empty());
            assert!(entry.run.as_ref().unwrap().count.is_none());
            assert_eq!(json(&entry.outcome), fresh(&settings));
        }

        // The saved model applied to the run: as to the run as read.
        let model = session.model_json(id, "2024-01-01T00:00:00Z").unwrap();
        session.set_model("model.json", &model).unwrap();
        let saved = session.model.clone().unwrap();
        let expected = correct_run(&saved, &as_read, &session.settings()).unwrap();
        let corrected = session.correction(id).unwrap().unwrap();
        assert_eq!(format!("{corrected:?}"), format!("{expected:?}"));
    }

    /// The page shows a thermal correction's 1σ (a row of its own, with
    /// the warnings the correction carries).
    #[test]
    fn the_page_shows_a_thermal_corrections_sigma() {
        use crate::simulate::ThermalStart;
        let spec = |seed| SimulationSpec {
            revolutions: 4000,
            ..SimulationSpec::paper_like_thermal(seed, ThermalStart::Cold)
        };
        let model_run = simulate(&spec(1)).to_run("model.csv");
        let a = analyze_run(&model_run, &Settings::default()).unwrap();
        let model = SavedModel::from_analysis_thermal(&a).unwrap().to_json();
        let mut session = Session::new();
        let id = session.add_file("run.csv", csv(&spec(2)));
        session.set_model("model.json", &model).unwrap();
        let sd = session
            .correction(id)
            .unwrap()
            .unwrap()
            .correction_sd_deg_h
            .unwrap();
        let view = session.model_view(id).unwrap();
        assert!(
            view.rows
                .iter()
                .any(|r| r.0.starts_with("thermal correction 1σ") && r.2 == sig(sd, 3)),
            "{:?}",
            view.rows
        );
    }

    #[test]
    fn a_cleaned_run_and_a_failed_one_keep_their_periods() {
        // A spike: the screening analyses a cleaned copy; the run stays whole.
        let spec = SimulationSpec {
            revolutions: 6000,
            spikes: vec![(2500, 40.0)],
            ..SimulationSpec::paper_like(4)
        };
        let bytes = csv(&spec);
        let as_read = read_run("spike.csv", &bytes, &ColumnMapping::default()).unwrap();
        let mut session = Session::new();
        session.add_file("spike.csv", bytes);
        assert_eq!(session.entries[0].run.as_ref().unwrap(), &as_read);
        assert!(session.entries[0].outcome.is_ok());

        // Every row alike: the analysis fails after taking the periods and
        // gives them back.
        let flat: String = std::iter::once("period_s,count\n".to_string())
            .chain((0..100).map(|_| "1.5,2779137\n".to_string()))
            .collect();
        let as_read = read_run("flat.csv", flat.as_bytes(), &ColumnMapping::default()).unwrap();
        let kn = Settings {
            kn_pulse_per_arcsec: Some(2.1442501069),
            ..Settings::default()
        };
        let mut lent = as_read.clone();
        let failed = crate::analysis::analyze_lending(&mut lent, &kn).unwrap_err();
        assert!(failed.expected.contains("same rate"), "{failed:?}");
        assert_eq!(lent, as_read);
        assert!(analyze(&as_read, &kn).is_err());
        session.set_settings(kn);
        let id = session.add_file("flat.csv", flat.into_bytes());
        let entry = session.entries.iter().find(|e| e.id == id).unwrap();
        assert!(entry.outcome.is_err());
        assert_eq!(entry.run.as_ref().unwrap(), &as_read);
    }
}
