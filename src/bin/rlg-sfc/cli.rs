//! The command line: arguments → [`rlg_sfc::pipeline`] → text, JSON, CSV and SVG.

use clap::{Args, Parser, Subcommand};
use rlg_sfc::fleet::{
    campaign_html, campaign_text, fleet_table, parquet_metadata, to_parquet, CampaignBuilder,
    FleetRow, Table,
};
use rlg_sfc::format::shown;
use rlg_sfc::html::html_report;
use rlg_sfc::ingest::{ColumnMapping, Run};
use rlg_sfc::model::SavedModel;
use rlg_sfc::output;
use rlg_sfc::pipeline::{analyze_run_owned, correct_run_owned, FileOutcome};
use rlg_sfc::plot::{comparison_svg, figure_svg, Figure, Theme};
use rlg_sfc::provenance::{now_utc, InputFile, ModelProvenance, Provenance};
use rlg_sfc::report::report_of;
use rlg_sfc::report::{text_report, write_series_csv};
use rlg_sfc::settings::{Estimator, Settings};
use rlg_sfc::simulate::{simulate, SimulationSpec};
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

/// `eprintln!` without its panic when stderr cannot be written (`2>/dev/full`):
/// there is nowhere left to say it, and the exit status already tells.
macro_rules! eprintln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

#[derive(Parser)]
#[command(
    name = "rlg-sfc",
    version,
    about = "Scale-factor change analysis of constant-rate-biased ring laser gyro runs (Qin, Huang, Wang 2007)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Analyse runs: rate, angle-time curve, 4- and 3-term fits, ΔSFC terms, dθ.
    Analyze(AnalyzeArgs),
    /// Correct runs with a saved model: corrected output, its noise and Allan deviation before and after.
    Correct(CorrectArgs),
    /// Write the figures of each run (and the comparison of several) as SVG files.
    Plot(PlotArgs),
    /// Monte Carlo check of the 95% intervals and the term verdicts on simulated runs.
    Validate(ValidateArgs),
    /// Write a simulated run as CSV (for trying the tool and for tests).
    Simulate(SimulateArgs),
    /// Analyse a test campaign: per gyro the scale factor, nonlinearity,
    /// asymmetry, temperature coefficient and the pooled repeatability of
    /// the paper's terms; across gyros control charts.
    Campaign(CampaignArgs),
    /// Plan the next run: the predicted σ of α, 1/α, ΔSFC0/1/2 and dθ
    /// against its duration (0.5–48 h), and the shortest duration that
    /// meets the targets.
    Plan(crate::plan_cli::PlanArgs),
    /// Follow a run file that is still being written: at every update the
    /// rows so far analysed, the estimates with their intervals, and the
    /// time until the targets (--until) are met; exits 0 when they are.
    Watch(crate::watch_cli::WatchArgs),
}

#[derive(Args)]
struct InputArgs {
    /// Nominal scale factor K_n (pulse/arcsec); overrides a "# kn = …" line in the file.
    #[arg(long, value_name = "PULSE_PER_ARCSEC", value_parser = positive_number)]
    kn: Option<f64>,
    /// Installation angle θ (deg) for the installation-angle drift dθ.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 1.0,
        allow_hyphen_values = true,
        value_parser = installation_angle
    )]
    theta_deg: f64,
    /// Which estimate fills the report's numbers, the saved model and the
    /// corrected output: "paper" (least squares of Θ, Eq. 7, as the paper)
    /// or "ml" (maximum likelihood of Θ's increments: the same terms, about
    /// half the spread). The report carries both.
    #[arg(long, value_name = "paper|ml", default_value = "paper", value_parser = estimator_name)]
    estimator: Estimator,
    /// Latitude φ of the test site (deg, −90 to 90, north positive): the
    /// report gives the Earth rate Ω_E·sin φ seen by a vertical sensitive
    /// axis, the bias Ω_m − Ω_e and the tilt it implies; overrides a
    /// "# latitude = …" line in the file.
    #[arg(long, value_name = "DEG", allow_hyphen_values = true, value_parser = latitude)]
    latitude_deg: Option<f64>,
    /// Lock-in threshold Ω₁/K (deg/h): the report gives the lock-in term
    /// (Ω₁/KΩ_r)² of Eq. (1) in ppm, which the paper neglects.
    #[arg(long, value_name = "DEG_PER_H", allow_hyphen_values = true, value_parser = lock_in_threshold)]
    lock_in_deg_h: Option<f64>,
    /// Column (1-based) holding end-of-revolution time stamps (s).
    #[arg(long, value_name = "COL", value_parser = column_number())]
    time_col: Option<usize>,
    /// Column (1-based) holding pulse counts.
    #[arg(long, value_name = "COL", value_parser = column_number())]
    count_col: Option<usize>,
    /// Column (1-based) holding revolution periods (s).
    #[arg(long, value_name = "COL", value_parser = column_number())]
    period_col: Option<usize>,
    /// Column (1-based) holding the output rate (deg/h).
    #[arg(long, value_name = "COL", value_parser = column_number())]
    rate_col: Option<usize>,
    /// Column (1-based) holding the gyro's temperature (°C): the only one
    /// read (without it, columns named temp, temperature, temp_c, T_gyro, …
    /// are read, and the first is analysed).
    #[arg(long, value_name = "COL", value_parser = column_number())]
    temperature_col: Option<usize>,
    /// Run files (CSV, one row per revolution).
    #[arg(required = true)]
    files: Vec<PathBuf>,
}

#[derive(Args)]
struct AnalyzeArgs {
    #[command(flatten)]
    input: InputArgs,
    /// Print the JSON report {"runs": [...], "summary": {...}} instead of a table.
    #[arg(long)]
    json: bool,
    /// Write the per-revolution series (t, rate, Θ, fits, corrected rate) of the first run as CSV.
    #[arg(long, value_name = "OUT.csv")]
    series: Option<PathBuf>,
    /// Save the fitted scale-factor model of the first run (for `rlg-sfc correct`).
    #[arg(long, value_name = "MODEL.json")]
    save_model: Option<PathBuf>,
    /// Which model --save-model saves: the time model of Eq. (10), or the
    /// thermal model ΔSFC(T, dT/dt) of a run with a temperature column
    /// (`correct` then uses the new run's temperatures).
    #[arg(long, value_enum, default_value_t = ModelKind::Time)]
    model_kind: ModelKind,
    /// Write the self-contained HTML report (numbers and SVG figures).
    #[arg(long, value_name = "OUT.html")]
    html: Option<PathBuf>,
    /// Gyro serial number, recorded in the report's provenance.
    #[arg(long, value_name = "TEXT")]
    gyro_serial: Option<String>,
    /// Operator, recorded in the report's provenance.
    #[arg(long, value_name = "TEXT")]
    operator: Option<String>,
    /// Write the fleet table: one row per file (every number, its
    /// uncertainty, the verdicts, the provenance) as Parquet.
    #[arg(long, value_name = "OUT.parquet")]
    parquet: Option<PathBuf>,
}

#[derive(Args)]
struct CampaignArgs {
    #[command(flatten)]
    input: InputArgs,
    /// The manifest: CSV (header: file, serial, direction, rate_deg_s,
    /// soak_c, turn_on) or JSON (a list of such objects) naming each file;
    /// its values come before the files' comment lines.
    #[arg(long, value_name = "M.csv")]
    manifest: Option<PathBuf>,
    /// Print the campaign document {"format": "rlg-sfc-campaign/1", "gyros": [...], "runs": [...], "errors": [...]}.
    #[arg(long)]
    json: bool,
    /// Write the fleet table (one row per file, with the campaign's columns) as Parquet.
    #[arg(long, value_name = "OUT.parquet")]
    parquet: Option<PathBuf>,
    /// Write the campaign's self-contained HTML report (tables per gyro, control charts).
    #[arg(long, value_name = "OUT.html")]
    html: Option<PathBuf>,
    /// Operator, recorded in the provenance.
    #[arg(long, value_name = "TEXT")]
    operator: Option<String>,
}

#[derive(Args)]
struct CorrectArgs {
    /// A model saved with `rlg-sfc analyze --save-model` (or the page's "Save model").
    #[arg(long, value_name = "MODEL.json")]
    model: PathBuf,
    #[command(flatten)]
    input: InputArgs,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Write t, rate and corrected rate of the first run as CSV.
    #[arg(long, value_name = "OUT.csv")]
    series: Option<PathBuf>,
}

#[derive(Args)]
struct PlotArgs {
    #[command(flatten)]
    input: InputArgs,
    /// Directory for the SVG files (created if missing).
    #[arg(long, value_name = "DIR", default_value = "figures")]
    out_dir: PathBuf,
    /// Figure width (px), 64 to 16384.
    #[arg(long, default_value_t = 900, value_parser = clap::value_parser!(u32).range(64..=16384))]
    width: u32,
    /// Figure height (px), 64 to 16384.
    #[arg(long, default_value_t = 520, value_parser = clap::value_parser!(u32).range(64..=16384))]
    height: u32,
}

#[derive(Args)]
struct ValidateArgs {
    /// Simulated runs for the coverage study (and for each verdict check),
    /// 0 to 100000 (0 skips them).
    #[arg(long, default_value_t = 200, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=100_000))]
    runs: usize,
    /// Simulated test campaigns for the campaign study (a gyro of 24 runs
    /// each: 3 rates × 2 directions × 2 soaks × 2 turn-ons), and a quarter
    /// as many repeatability campaigns (8 turn-ons of 8 h runs); 0 skips it.
    #[arg(long, default_value_t = 0, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=100_000))]
    campaigns: usize,
    /// First random seed (below 2^62, so that the seeds after it do not wrap).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(0..(1u64 << 62)))]
    seed: u64,
    /// Simulated runs per regime of the estimator study (the paper's
    /// estimate against maximum likelihood and the Cramér–Rao bound);
    /// 0 skips it.
    #[arg(long, default_value_t = 40, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=100_000))]
    estimator_runs: usize,
    /// Simulated thermal runs for the coverage of τ_T, c_T and c_Ṫ (each of
    /// two sets: steady and cycling ambient); 0 skips it.
    #[arg(long, default_value_t = 200, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=100_000))]
    thermal_runs: usize,
    /// Seeds (cold start, warm restart, other ambient) of the cross-run
    /// correction check; 0 skips it.
    #[arg(long, default_value_t = 20, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=10_000))]
    cross_runs: usize,
    /// Only the thermal studies (--thermal-runs, --cross-runs).
    #[arg(long)]
    thermal_only: bool,
}

#[derive(Args)]
struct SimulateArgs {
    /// Revolutions to simulate, 10 to 10000000 (a larger run would be more than rlg-sfc reads).
    #[arg(long, default_value_t = 19615, conflicts_with = "campaign", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(10..=MAX_SIMULATED_REVOLUTIONS))]
    revolutions: usize,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// A thermal run with a temperature column (temp_c): the paper's
    /// exponential made thermal (τ_T = 2083 s, 12 °C of self-heating, a
    /// ±2 °C air-conditioning cycle of 2 h), from a cold start at 22 °C, a
    /// warm restart (31 °C) or a cold start at another ambient (27 °C).
    /// (Not with --campaign, whose runs are not thermal.)
    #[arg(long, value_enum, conflicts_with = "campaign")]
    thermal: Option<ThermalStartArg>,
    /// Output file (default: stdout); not with --campaign, which writes
    /// into its folder.
    #[arg(long, short, conflicts_with = "campaign")]
    output: Option<PathBuf>,
    /// Write a simulated test campaign into this folder instead: one CSV
    /// per run (with `# serial`, `# direction`, `# rate_deg_s`, `# soak_c`,
    /// `# turn_on`, `# latitude` lines) and manifest.csv.
    #[arg(long, value_name = "DIR")]
    campaign: Option<PathBuf>,
    /// Gyros of the simulated campaign (24 runs each: 3 rates × 2
    /// directions × 2 soaks × 2 turn-ons), 1 to 1000 [default: 1]; only
    /// with --campaign.
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1000))]
    gyros: Option<usize>,
    /// Duration of each campaign run (s), 10 to 86400 (a day) [default:
    /// 3600]; only with --campaign.
    #[arg(long, value_parser = run_duration)]
    run_duration_s: Option<f64>,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ModelKind {
    Time,
    Thermal,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ThermalStartArg {
    Cold,
    Warm,
    OtherAmbient,
}

impl From<ThermalStartArg> for rlg_sfc::simulate::ThermalStart {
    fn from(a: ThermalStartArg) -> Self {
        use rlg_sfc::simulate::ThermalStart;
        match a {
            ThermalStartArg::Cold => ThermalStart::Cold,
            ThermalStartArg::Warm => ThermalStart::Warm,
            ThermalStartArg::OtherAmbient => ThermalStart::OtherAmbient,
        }
    }
}

/// Most revolutions `simulate` writes: about 330 MB of CSV, within what
/// rlg-sfc reads (512 MiB).
const MAX_SIMULATED_REVOLUTIONS: u64 = 10_000_000;

/// `--kn`: a number that [`rlg_sfc::settings::check_kn`] accepts.
fn positive_number(text: &str) -> Result<f64, String> {
    let v = text.trim().parse::<f64>().map_err(|e| e.to_string())?;
    rlg_sfc::settings::check_kn(v).map_err(|problem| problem.to_string())?;
    Ok(v)
}

/// `--run-duration-s`: 10 s to a day.
fn run_duration(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if (10.0..=86_400.0).contains(&v) => Ok(v),
        Ok(v) => Err(format!(
            "{v} s is not a campaign run's duration; expected 10 to 86400 s (a day)"
        )),
        Err(e) => Err(format!("{e}; expected a duration in s, 10 to 86400")),
    }
}

/// Most revolutions of a simulated campaign, all its runs together (about
/// 2 GB of CSV, held until written).
const MAX_CAMPAIGN_REVOLUTIONS: f64 = 60e6;

/// `--estimator`: "paper" or "ml".
fn estimator_name(text: &str) -> Result<Estimator, String> {
    Estimator::from_name(text.trim())
        .ok_or_else(|| format!("{text:?} is not an estimator; expected \"paper\" or \"ml\""))
}

/// `--theta-deg`: an angle that [`rlg_sfc::settings::check_theta`] accepts.
fn installation_angle(text: &str) -> Result<f64, String> {
    let v = text.trim().parse::<f64>().map_err(|e| e.to_string())?;
    rlg_sfc::settings::check_theta(v).map_err(|problem| problem.to_string())?;
    Ok(v)
}

/// `--latitude-deg`: an angle that [`rlg_sfc::settings::check_latitude`] accepts.
fn latitude(text: &str) -> Result<f64, String> {
    let v = text.trim().parse::<f64>().map_err(|e| e.to_string())?;
    rlg_sfc::settings::check_latitude(v).map_err(|problem| problem.to_string())?;
    Ok(v)
}

/// `--lock-in-deg-h`: a threshold that [`rlg_sfc::settings::check_lock_in`] accepts.
fn lock_in_threshold(text: &str) -> Result<f64, String> {
    let v = text.trim().parse::<f64>().map_err(|e| e.to_string())?;
    rlg_sfc::settings::check_lock_in(v).map_err(|problem| problem.to_string())?;
    Ok(v)
}

/// `--…-col`: a column number from 1 to the most columns rlg-sfc reads.
fn column_number() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new()
        .range(1..=rlg_sfc::ingest::MAX_COLUMNS as u64)
}

fn exit_code(failed: bool) -> ExitCode {
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

/// Set once a write to stdout failed (see [`emit`]).
static STDOUT_FAILED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Writes to stdout. A failed write (a full disk, `> /dev/full`, a closed
/// pipe) is not a panic: the first is said on stderr, and the exit status
/// is a failure (see [`main`]); later output is not attempted.
fn emit(text: &str) {
    use std::io::Write;
    use std::sync::atomic::Ordering;
    if STDOUT_FAILED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        STDOUT_FAILED.store(true, Ordering::Relaxed);
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            eprintln!("error: cannot write to standard output ({e})");
        }
    }
}

/// A path as shown in a message: its control characters escaped.
fn shown_path(path: &std::path::Path) -> String {
    shown(&path.display().to_string()).into_owned()
}

fn mapping_of(input: &InputArgs) -> ColumnMapping {
    ColumnMapping {
        time: input.time_col,
        count: input.count_col,
        period: input.period_col,
        rate: input.rate_col,
        temperature: input.temperature_col,
    }
}

fn settings_of(input: &InputArgs) -> Settings {
    Settings {
        kn_pulse_per_arcsec: input.kn,
        theta_deg: input.theta_deg,
        estimator: input.estimator,
        latitude_deg: input.latitude_deg,
        lock_in_deg_h: input.lock_in_deg_h,
    }
}

fn read_and_analyse(input: &InputArgs) -> Vec<FileOutcome> {
    read_and_analyse_recorded(input, false).0
}

/// Each file's outcome, and the record (name, size, SHA-256) of the bytes
/// read, for the provenance. With `once`, a file with the same bytes as an
/// earlier one (a copy, or the same file twice) is not analysed again: its
/// outcome is an error that names the first.
fn read_and_analyse_recorded(
    input: &InputArgs,
    once: bool,
) -> (Vec<FileOutcome>, Vec<Option<InputFile>>) {
    let settings = settings_of(input);
    let mapping = mapping_of(input);
    // The files over the cores, in their order; a copy's analysis is then
    // replaced by the error that names the first (it costs its time, as
    // copies are rare, but not its place in the output).
    let read_and_analysed = rlg_sfc::parallel::map_in_order(&input.files, |path| {
        let name = path.display().to_string();
        let (run, record) = rlg_sfc::input::read_run_path_recorded(&name, path, &mapping);
        (
            name,
            run.and_then(|run| analyze_run_owned(run, &settings)),
            record,
        )
    });
    let mut outcomes = Vec::with_capacity(input.files.len());
    let mut records: Vec<Option<InputFile>> = Vec::with_capacity(input.files.len());
    for (name, outcome, record) in read_and_analysed {
        let first = record.as_ref().filter(|_| once).and_then(|r| {
            records
                .iter()
                .flatten()
                .find(|earlier| earlier.sha256 == r.sha256)
        });
        outcomes.push(match first {
            Some(first) => Err(rlg_sfc::error::Error::duplicate(
                &name,
                &first.name,
                &first.sha256,
                "in this analysis",
                "analysed",
            )),
            None => outcome,
        });
        records.push(record);
    }
    (outcomes, records)
}

/// The files a command reads: its run files, and `more` (such as
/// `--model`), for [`output::Paths`].
fn read_paths<'a>(
    input: &'a InputArgs,
    more: impl IntoIterator<Item = (&'a str, &'a std::path::Path)>,
) -> output::Paths {
    output::Paths::new(
        more.into_iter()
            .chain(input.files.iter().map(|p| ("", p.as_path()))),
    )
}

/// Refuses a command whose outputs (standard output too) are its inputs
/// or one another, before anything is read: says why on stderr.
fn outputs_refused<'a>(
    paths: &mut output::Paths,
    outputs: impl IntoIterator<Item = (&'a str, Option<&'a PathBuf>)>,
) -> bool {
    match paths
        .outputs(outputs)
        .and_then(|()| paths.standard_output())
    {
        Ok(()) => false,
        Err(problem) => {
            eprintln!("error: {problem}");
            true
        }
    }
}

/// Reads one run file: opened once and read once, whatever it is (a
/// file, a pipe, a FIFO, a device), within the limits of [`rlg_sfc::input`].
fn read_input_run(path: &std::path::Path, mapping: &ColumnMapping) -> rlg_sfc::Result<Run> {
    rlg_sfc::input::read_run_path(&path.display().to_string(), path, mapping)
}

fn analyze_command(args: &AnalyzeArgs) -> ExitCode {
    if outputs_refused(
        &mut read_paths(&args.input, []),
        [
            ("--html", args.html.as_ref()),
            ("--parquet", args.parquet.as_ref()),
            ("--series", args.series.as_ref()),
            ("--save-model", args.save_model.as_ref()),
        ],
    ) {
        return ExitCode::FAILURE;
    }
    let (outcomes, records) = read_and_analyse_recorded(&args.input, true);
    let mut failed = false;
    for e in outcomes.iter().filter_map(|o| o.as_ref().err()) {
        eprintln!("error: {e}");
        // The message names the setting; here is how to give it.
        if e.kind == rlg_sfc::error::ErrorKind::Settings {
            eprintln!("  (on the command line: --kn PULSE_PER_ARCSEC, --theta-deg DEG)");
        }
        failed = true;
    }
    let provenance = Provenance::new(
        now_utc(),
        &settings_of(&args.input),
        records.iter().flatten().cloned().collect(),
    )
    .with_record(args.gyro_serial.as_deref(), args.operator.as_deref());
    let report = report_of(&outcomes).with_provenance(provenance.clone());
    if let Some(path) = &args.html {
        let analysed: Vec<_> = outcomes.iter().filter_map(|o| o.as_ref().ok()).collect();
        if let Err(e) = output::write(path, html_report(&report, &analysed)) {
            eprintln!("error: cannot write {}: {e}", shown_path(path));
            failed = true;
        }
    }
    if args.json {
        emit(&format!("{}\n", report.to_json()));
    } else {
        emit(&text_report(&report));
    }
    if let Some(path) = &args.parquet {
        let mut reports = report.runs.iter();
        let mut errors = report.errors.iter();
        let rows: Vec<FleetRow> = outcomes
            .iter()
            .zip(&args.input.files)
            .zip(&records)
            .filter_map(|((o, path), record)| {
                Some(FleetRow {
                    file: path.to_str().unwrap_or("?"),
                    input: record.as_ref(),
                    outcome: match o {
                        Ok(_) => Ok(reports.next()?),
                        Err(_) => Err(errors.next()?),
                    },
                    campaign: None,
                })
            })
            .collect();
        failed |= !write_parquet(path, &rows, &provenance);
    }
    if let Some(path) = &args.series {
        match outcomes.iter().find_map(|o| o.as_ref().ok()) {
            Some(first) => {
                if let Err(e) = output::write_with(path, |out| write_series_csv(first, out)) {
                    eprintln!("error: cannot write {}: {e}", shown_path(path));
                    failed = true;
                }
            }
            None => {
                eprintln!("error: no run was analysed, so there is no series to write");
                failed = true;
            }
        }
    }
    if let Some(path) = &args.save_model {
        let analysed: Vec<_> = outcomes
            .iter()
            .zip(&records)
            .filter_map(|(o, r)| o.as_ref().ok().map(|a| (a, r)))
            .collect();
        match analysed.first() {
            Some(&(first, record)) => {
                // Several runs: one thermal model of them all (joint fit),
                // or, for a time model (one run's warm-up), the first run's
                // with a warning naming it.
                let model = match args.model_kind {
                    ModelKind::Time => {
                        if analysed.len() > 1 {
                            eprintln!(
                                "warning: --save-model saves the time model of the first analysed run, {}, only; the other {} runs are not in it (a time model is one run's warm-up; --model-kind thermal fits one model to all the runs)",
                                shown(&first.name),
                                analysed.len() - 1
                            );
                        }
                        Ok(SavedModel::from_analysis(first))
                    }
                    ModelKind::Thermal if analysed.len() > 1 => {
                        let runs: Vec<_> = analysed.iter().map(|(a, _)| *a).collect();
                        let files: Vec<_> = analysed.iter().map(|(_, r)| (*r).clone()).collect();
                        SavedModel::from_analyses_thermal(&runs, &files)
                            .map(|(model, notes)| {
                                for note in notes {
                                    eprintln!("warning: the joint thermal model: {note}");
                                }
                                model
                            })
                            .map_err(|e| format!("no thermal model to save: {e}"))
                    }
                    ModelKind::Thermal => {
                        SavedModel::from_analysis_thermal(first).ok_or_else(|| {
                            format!(
                                "{}: no thermal model to save: {}",
                                first.name,
                                SavedModel::thermal_refusal(first)
                            )
                        })
                    }
                };
                // A model that `correct` would refuse is not written.
                let model = model.and_then(|m| {
                    m.validate(&m.source_run)
                        .map(|()| m)
                        .map_err(|e| format!("no model saved: {e}"))
                });
                match model {
                    Ok(model) => {
                        // A joint model names each run's file in `sources`.
                        let source = if model.sources.is_empty() {
                            record.clone()
                        } else {
                            None
                        };
                        let model = model.with_provenance(ModelProvenance::of(&provenance, source));
                        if let Err(e) = output::write(path, model.to_json()) {
                            eprintln!("error: cannot write {}: {e}", shown_path(path));
                            failed = true;
                        }
                    }
                    Err(reason) => {
                        eprintln!("error: {}", shown(&reason));
                        failed = true;
                    }
                }
            }
            None => {
                eprintln!("error: no run was analysed, so there is no model to save");
                failed = true;
            }
        }
    }
    exit_code(failed)
}

fn correct_command(args: &CorrectArgs) -> ExitCode {
    if outputs_refused(
        &mut read_paths(&args.input, [("--model", args.model.as_path())]),
        [("--series", args.series.as_ref())],
    ) {
        return ExitCode::FAILURE;
    }
    let model_name = args.model.display().to_string();
    let model = match rlg_sfc::input::read_model_path(&model_name, &args.model)
        .and_then(|bytes| SavedModel::from_json_bytes(&model_name, &bytes))
    {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let settings = settings_of(&args.input);
    let mapping = mapping_of(&args.input);
    let mut failed = false;
    let mut corrections = Vec::new();
    for path in &args.input.files {
        let result = read_input_run(path, &mapping)
            .and_then(|run| correct_run_owned(&model, run, &settings));
        match result {
            Ok(c) => corrections.push(c),
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
            }
        }
    }
    if args.json {
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(
                &serde_json::json!({ "model": &model, "corrections": &corrections })
            )
            .unwrap_or_default()
        ));
    } else {
        for c in &corrections {
            emit(&format!(
                "{} corrected with the model of {}\n  per-revolution noise   {:.4} → {:.4} deg/h\n  drift (moving mean σ)  {:.4} → {:.4} deg/h\n",
                shown(&c.name), shown(&c.model_source), c.rate_noise_before_deg_h, c.rate_noise_after_deg_h, c.trend_before_deg_h, c.trend_after_deg_h
            ));
            if let Some(sd) = c.correction_sd_deg_h {
                emit(&format!(
                    "  thermal correction 1σ  {sd:.4} deg/h (RMS over the run)
"
                ));
            }
            if let (Some(b), Some(a)) = (&c.noise_before, &c.noise_after) {
                emit(&format!(
                    "  Allan: ARW {:.4} → {:.4} deg/√h, bias instability {:.4} → {:.4} deg/h, white angle noise {:.3} → {:.3} arcsec\n",
                    b.arw_deg_per_sqrt_h, a.arw_deg_per_sqrt_h, b.bias_instability_deg_h, a.bias_instability_deg_h, b.white_angle_noise_arcsec, a.white_angle_noise_arcsec
                ));
            }
            for w in &c.warnings {
                emit(&format!("  warning: {}\n", shown(w)));
            }
            for finding in c.screening.iter().flat_map(|s| &s.rows) {
                emit(&format!("  screening: {}\n", shown(&finding.detail)));
            }
            for finding in c.screening.iter().flat_map(|s| &s.findings) {
                emit(&format!("  screening: {}\n", shown(&finding.detail)));
            }
        }
    }
    if let (Some(path), Some(c)) = (&args.series, corrections.first()) {
        let written = output::write_with(path, |out| {
            out.write_all(b"t_s,rate_deg_h,corrected_rate_deg_h\n")?;
            for i in 0..c.time_s.len() {
                writeln!(
                    out,
                    "{},{},{}",
                    c.time_s[i], c.rate_deg_h[i], c.corrected_rate_deg_h[i]
                )?;
            }
            Ok(())
        });
        if let Err(e) = written {
            eprintln!("error: cannot write {}: {e}", shown_path(path));
            failed = true;
        }
    }
    exit_code(failed)
}

fn plot_command(args: &PlotArgs) -> ExitCode {
    // The figures' names are known only from the runs: each is checked
    // before it is written.
    let mut inputs = read_paths(&args.input, []);
    if outputs_refused(&mut inputs, []) {
        return ExitCode::FAILURE;
    }
    let outcomes = read_and_analyse(&args.input);
    let mut failed = false;
    for e in outcomes.iter().filter_map(|o| o.as_ref().err()) {
        eprintln!("error: {e}");
        failed = true;
    }
    if let Err(e) = std::fs::create_dir_all(&args.out_dir) {
        eprintln!("error: cannot create {}: {e}", shown_path(&args.out_dir));
        return ExitCode::FAILURE;
    }
    let theme = Theme::light(1.0);
    let analysed: Vec<&rlg_sfc::analysis::RunAnalysis> =
        outcomes.iter().filter_map(|o| o.as_ref().ok()).collect();
    let mut write = |file: String, svg: Result<String, String>| {
        let path = args.out_dir.join(file);
        let written = inputs
            .check_late("the figure", &path)
            .and(svg)
            .and_then(|s| output::write(&path, s).map_err(|e| e.to_string()));
        match written {
            Ok(()) => emit(&format!("{}\n", shown_path(&path))),
            Err(e) => {
                eprintln!("error: {}: {e}", shown_path(&path));
                failed = true;
            }
        }
    };
    for (a, stem) in analysed.iter().zip(figure_stems(&analysed)) {
        for figure in Figure::of_run(a) {
            write(
                format!("{stem}-{}.svg", figure.id()),
                figure_svg(figure, a, args.width, args.height, &theme),
            );
        }
    }
    if analysed.len() > 1 {
        write(
            "comparison.svg".to_string(),
            comparison_svg(&analysed, args.width, args.height, &theme),
        );
    }
    exit_code(failed)
}

/// The file-name stem of each run's figures: the file's stem, with `-2`,
/// `-3`, … for a run whose stem an earlier run has (`a/run.csv` and
/// `b/run.csv`), said on stderr, so that no figure overwrites another.
fn figure_stems(runs: &[&rlg_sfc::analysis::RunAnalysis]) -> Vec<String> {
    let stems: Vec<String> = runs
        .iter()
        .map(|a| {
            std::path::Path::new(&a.name)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "run".into())
        })
        .collect();
    let mut taken: std::collections::HashSet<String> = std::collections::HashSet::new();
    let mut out = Vec::with_capacity(stems.len());
    for (k, stem) in stems.iter().enumerate() {
        let mut chosen = stem.clone();
        let mut n = 2;
        // Not a stem taken before, nor the plain stem of another run.
        while taken.contains(&chosen) || (chosen != *stem && stems.contains(&chosen)) {
            chosen = format!("{stem}-{n}");
            n += 1;
        }
        if chosen != *stem {
            eprintln!(
                "note: figures of {} are written as {}-*.svg ({}-*.svg are another run's)",
                shown(&runs[k].name),
                shown(&chosen),
                shown(stem)
            );
        }
        taken.insert(chosen.clone());
        out.push(chosen);
    }
    out
}

/// Each run's duration in the acceptance-campaign study (s): the
/// scale-factor statistics rest on the run-to-run scatter, not the run's
/// length, so short runs keep a thousand campaigns to minutes.
const CAMPAIGN_STUDY_RUN_S: f64 = 900.0;
/// The thermal model's studies: coverage of τ_T, c_T, c_Ṫ and the
/// cross-run correction.
fn thermal_validation(args: &ValidateArgs) {
    use rlg_sfc::validation::{
        cross_run_study, format_cross_run_study, format_thermal_study, thermal_coverage_study,
        thermal_study_specs,
    };
    if args.thermal_runs > 0 {
        for (cycling, title) in [
            (
                false,
                "steady ambient (the temperature a first-order response: τ_T)",
            ),
            (
                true,
                "ambient cycling ±2 °C in 2 h (separates c_T from c_Ṫ)",
            ),
        ] {
            let seed = args
                .seed
                .wrapping_add(if cycling { 600_000 } else { 500_000 });
            emit(&format!("\nThermal runs, {title}: τ_T 1000/2083/4000 s, sensor 0.005/0.01/0.02 °C (0.01 °C steps), cold/warm/other-ambient starts, 12000/19615/30000 revolutions\n"));
            emit(&format_thermal_study(&thermal_coverage_study(
                &thermal_study_specs(args.thermal_runs, seed, cycling),
            )));
        }
    }
    if args.cross_runs > 0 {
        emit("\nCross-run correction: the models of a cold-start run applied to a warm restart and to a run at another ambient\n");
        emit(&format_cross_run_study(&cross_run_study(
            args.cross_runs,
            args.seed.wrapping_add(700_000),
        )));
    }
}

fn validate_command(args: &ValidateArgs) -> ExitCode {
    // The thermal studies run alone with --thermal-only, else after the
    // coverage or the estimator study.
    let thermal = args.thermal_runs > 0 || args.cross_runs > 0;
    let nothing = if args.thermal_only {
        !thermal
    } else {
        args.runs == 0 && args.estimator_runs == 0 && args.campaigns == 0
    };
    if nothing {
        if args.thermal_only {
            eprintln!("error: nothing to run: --thermal-only with --thermal-runs 0 and --cross-runs 0; expected --thermal-runs N or --cross-runs N above 0");
        } else {
            eprintln!("error: nothing to run: --runs, --estimator-runs and --campaigns are all 0{}; expected at least one of them above 0 (or --thermal-only for the thermal studies alone)",
                if thermal { " (the thermal studies run after --runs or --estimator-runs)" } else { "" });
        }
        return ExitCode::FAILURE;
    }
    if args.thermal_only {
        thermal_validation(args);
        return ExitCode::SUCCESS;
    }
    if args.campaigns > 0 {
        use rlg_sfc::simulate::CampaignSpec;
        use rlg_sfc::validation::{campaign_study, format_campaign_study};
        let mut spec = CampaignSpec::typical(1, args.seed.wrapping_add(500_000));
        spec.duration_s = CAMPAIGN_STUDY_RUN_S;
        emit("Acceptance campaigns: one gyro, 3 rates × 2 directions × 2 soaks × 2 turn-ons = 24 runs of 15 min; nonlinearity 2 ppm, asymmetry 1 ppm, 0.05 ppm/°C, run-to-run σ 0.5 ppm\n");
        emit(&format_campaign_study(&campaign_study(
            &spec,
            args.campaigns,
        )));
        let repeat = CampaignSpec::repeatability(args.seed.wrapping_add(600_000));
        let repeat_campaigns = args.campaigns.div_ceil(4);
        emit("\nRepeatability campaigns: 8 turn-ons of paper-like 8 h runs; ΔSFC1 between-run sd 0.001 ppm/h, σ 0.5 ppm\n");
        emit(&format_campaign_study(&campaign_study(
            &repeat,
            repeat_campaigns,
        )));
        if args.runs == 0 && args.estimator_runs == 0 {
            return ExitCode::SUCCESS;
        }
        emit("\n");
    }
    if args.runs > 0 {
        coverage_validation(args);
    }
    if args.estimator_runs > 0 {
        estimator_validation(args);
    }
    if args.runs > 0 || args.estimator_runs > 0 {
        thermal_validation(args);
    }
    ExitCode::SUCCESS
}

/// The coverage study of the paper's intervals and the verdict checks
/// (`--runs`).
fn coverage_validation(args: &ValidateArgs) {
    use rlg_sfc::validation::{
        coverage_study, format_study, no_exponential_rejection, paper_like_kept, study_specs,
    };
    let study = coverage_study(&study_specs(args.runs, args.seed));
    emit("Varied runs (white angle noise 0.2/0.4/0.8″, ARW 0.0007/0.002/0.004 deg/√h, 1/α 1000/2083/4000 s, 12000/19615/30000 revolutions)\n");
    emit(&format_study(&study));
    let paper: Vec<_> = (0..args.runs as u64)
        .map(|k| {
            rlg_sfc::simulate::SimulationSpec::paper_like(
                args.seed.wrapping_add(300_000).wrapping_add(k),
            )
        })
        .collect();
    emit("\nPaper-like runs (the paper's terms and noise, different seeds)\n");
    emit(&format_study(&coverage_study(&paper)));
    emit("\n");
    let (rejected, analysed) = no_exponential_rejection(args.runs, args.seed.wrapping_add(100_000));
    emit(&format!(
        "runs without an exponential term, verdict \"not supported\": {:.1}% ({rejected}/{analysed})\n",
        100.0 * rejected as f64 / analysed.max(1) as f64
    ));
    let (kept, analysed) = paper_like_kept(args.runs, args.seed.wrapping_add(200_000));
    emit(&format!(
        "paper-like runs, exponential and b2 both kept: {:.1}% ({kept}/{analysed})\n",
        100.0 * kept as f64 / analysed.max(1) as f64
    ));
}

/// The estimator study (`--estimator-runs`): both estimators against the
/// Cramér–Rao bound in every regime.
fn estimator_validation(args: &ValidateArgs) {
    use rlg_sfc::validation::{estimator_regimes, estimator_study, format_estimator_study};
    emit(&format!("\nEstimators: the paper's least squares against maximum likelihood of the increments, {} runs per regime; efficiency = Cramér–Rao variance / mean squared error\n", args.estimator_runs));
    let studies: Vec<_> = estimator_regimes()
        .iter()
        .enumerate()
        .map(|(k, regime)| {
            estimator_study(
                regime,
                args.estimator_runs,
                args.seed + 400_000 + 10_000 * k as u64,
            )
        })
        .collect();
    emit(&format_estimator_study(&studies));
}

fn simulate_command(args: &SimulateArgs) -> ExitCode {
    let campaign_only = [
        ("--gyros", args.gyros.is_some()),
        ("--run-duration-s", args.run_duration_s.is_some()),
    ];
    if let (None, Some((option, _))) = (&args.campaign, campaign_only.iter().find(|(_, g)| *g)) {
        eprintln!("error: {option} is an option of a simulated campaign; expected --campaign DIR with it, or {option} left out for one run");
        return ExitCode::from(2);
    }
    if let Some(dir) = &args.campaign {
        return simulate_campaign_command(args, dir);
    }
    let mut spec = match args.thermal {
        Some(start) => SimulationSpec::paper_like_thermal(args.seed, start.into()),
        None => SimulationSpec::paper_like(args.seed),
    };
    spec.revolutions = args.revolutions;
    let csv = simulate(&spec).to_csv();
    match &args.output {
        Some(path) => {
            if let Err(e) = output::write(path, csv) {
                eprintln!("error: cannot write {}: {e}", shown_path(path));
                return ExitCode::FAILURE;
            }
        }
        None => emit(&csv),
    }
    ExitCode::SUCCESS
}

/// `simulate --campaign DIR`: the files of a simulated campaign and their manifest.
fn simulate_campaign_command(args: &SimulateArgs, dir: &std::path::Path) -> ExitCode {
    let mut spec = rlg_sfc::simulate::CampaignSpec::typical(args.gyros.unwrap_or(1), args.seed);
    spec.duration_s = args.run_duration_s.unwrap_or(3600.0);
    let total = spec.total_revolutions();
    if total.is_nan() || total > MAX_CAMPAIGN_REVOLUTIONS {
        eprintln!(
            "error: {} gyros × {} runs of {} s are about {} million revolutions, more than the {} million `simulate --campaign` writes at once; expected fewer gyros or shorter runs",
            spec.gyros,
            spec.runs_per_gyro(),
            spec.duration_s,
            rlg_sfc::format::sig(total / 1e6, 3),
            MAX_CAMPAIGN_REVOLUTIONS / 1e6
        );
        return ExitCode::FAILURE;
    }
    let runs = rlg_sfc::simulate::simulate_campaign(&spec);
    let write = || -> std::io::Result<()> {
        std::fs::create_dir_all(dir)?;
        let mut manifest = String::from("file,serial,direction,rate_deg_s,soak_c,turn_on\n");
        for r in &runs {
            output::write(&dir.join(&r.name), &r.csv)?;
            manifest.push_str(&format!(
                "{},{},{},{},{},{}\n",
                rlg_sfc::format::csv_text_cell(&r.name),
                rlg_sfc::format::csv_text_cell(&r.serial),
                if r.counter_clockwise { "ccw" } else { "cw" },
                r.rate_deg_s,
                r.soak_c,
                r.turn_on
            ));
        }
        output::write(&dir.join("manifest.csv"), manifest)
    };
    match write() {
        Ok(()) => {
            eprintln!(
                "wrote {} runs and manifest.csv to {}",
                runs.len(),
                shown_path(dir)
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!(
                "error: cannot write the campaign to {}: {e}",
                shown_path(dir)
            );
            ExitCode::FAILURE
        }
    }
}

/// Writes the fleet table of `rows` as Parquet; says why not on stderr.
fn write_parquet(path: &std::path::Path, rows: &[FleetRow], provenance: &Provenance) -> bool {
    write_table(path, &fleet_table(rows, provenance), provenance)
}

/// Writes `table` as Parquet; says why not on stderr.
fn write_table(path: &std::path::Path, table: &Table, provenance: &Provenance) -> bool {
    match to_parquet(table, &parquet_metadata(provenance)) {
        Ok(bytes) => match output::write(path, bytes) {
            Ok(()) => true,
            Err(e) => {
                eprintln!("error: cannot write {}: {e}", shown_path(path));
                false
            }
        },
        Err(e) => {
            eprintln!(
                "error: cannot make the Parquet file {}: {e}",
                shown_path(path)
            );
            false
        }
    }
}

fn campaign_command(args: &CampaignArgs) -> ExitCode {
    use rlg_sfc::campaign::{campaign, read_manifest};
    if outputs_refused(
        &mut read_paths(
            &args.input,
            args.manifest.iter().map(|m| ("--manifest", m.as_path())),
        ),
        [
            ("--parquet", args.parquet.as_ref()),
            ("--html", args.html.as_ref()),
        ],
    ) {
        return ExitCode::FAILURE;
    }
    let settings = settings_of(&args.input);
    let mapping = mapping_of(&args.input);
    let manifest = match &args.manifest {
        Some(path) => {
            let name = path.display().to_string();
            match rlg_sfc::input::read_manifest_path(&name, path)
                .and_then(|bytes| read_manifest(&name, &bytes))
            {
                Ok(m) => Some(m),
                Err(e) => {
                    eprintln!("error: {e}");
                    let c = campaign(Vec::new(), vec![e]);
                    if args.json {
                        emit(&format!("{}\n", c.to_json()));
                    }
                    return ExitCode::FAILURE;
                }
            }
        }
        None => None,
    };
    let mut builder = CampaignBuilder::new(settings, mapping, manifest);
    // The files read and analysed over the cores, then added in order.
    let read = rlg_sfc::parallel::map_in_order(&args.input.files, |path| {
        let name = path.display().to_string();
        let (bytes, record) = rlg_sfc::input::read_text_path_recorded(&name, path);
        let read = bytes.map(|b| builder.analyse(&name, &b));
        (name, read, record)
    });
    for (name, read, record) in read {
        builder.add_analysed(&name, read, record);
    }
    let c = builder.campaign();
    for e in &c.errors {
        eprintln!("error: {e}");
    }
    let mut failed = !c.errors.is_empty();
    let provenance = Provenance::new(now_utc(), &settings, builder.inputs())
        .with_record(None, args.operator.as_deref());
    if let Some(path) = &args.parquet {
        failed |= !write_table(path, &builder.fleet_table(&provenance), &provenance);
    }
    if let Some(path) = &args.html {
        if let Err(e) = output::write(path, campaign_html(&c, &provenance)) {
            eprintln!("error: cannot write {}: {e}", shown_path(path));
            failed = true;
        }
    }
    if args.json {
        emit(&format!("{}\n", c.to_json()));
    } else {
        emit(&campaign_text(&c));
    }
    exit_code(failed)
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let code = match &cli.command {
        Command::Analyze(args) => analyze_command(args),
        Command::Plot(args) => plot_command(args),
        Command::Correct(args) => correct_command(args),
        Command::Simulate(args) => simulate_command(args),
        Command::Validate(args) => validate_command(args),
        Command::Campaign(args) => campaign_command(args),
        Command::Plan(args) => crate::plan_cli::plan_command(args, emit),
        Command::Watch(args) => crate::watch_cli::watch_command(args, emit),
    };
    if STDOUT_FAILED.load(std::sync::atomic::Ordering::Relaxed) {
        return ExitCode::FAILURE;
    }
    code
}
