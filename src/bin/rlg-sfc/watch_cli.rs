//! `rlg-sfc watch`: follows a run file the test station is still writing
//! and reports the rows so far at every update ([`rlg_sfc::watch::Watcher`]).

use clap::Args;
use rlg_sfc::format::sig;
use rlg_sfc::ingest::ColumnMapping;
use rlg_sfc::plan::Target;
use rlg_sfc::settings::Settings;
use rlg_sfc::terms::Term;
use rlg_sfc::watch::{Follower, UpdateKind, WatchState, WatchUpdate, Watcher};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// The largest run file `watch` follows (as `analyze` reads).
const MAX_WATCHED_BYTES: u64 = 512 * 1024 * 1024;

#[derive(Args)]
pub struct WatchArgs {
    /// The run file (CSV) being written.
    file: PathBuf,
    /// Seconds between updates.
    #[arg(long, value_name = "S", default_value_t = 60.0, value_parser = interval)]
    interval_s: f64,
    /// Stop (exit 0) when a term's standard error is at most SD, in its
    /// unit (dsfc1_ppm_per_h=0.001); repeatable: all must be met.
    #[arg(long, value_name = "KEY=SD", value_parser = Target::parse)]
    until: Vec<Target>,
    /// Print one JSON object a line per update.
    #[arg(long)]
    json: bool,
    /// Nominal scale factor K_n (pulse/arcsec); overrides a "# kn = …" line.
    #[arg(long, value_name = "PULSE_PER_ARCSEC")]
    kn: Option<f64>,
    /// Installation angle θ (deg) for dθ.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 1.0,
        allow_hyphen_values = true
    )]
    theta_deg: f64,
    /// Stop after this many updates (exit 3 when the targets are not met by then).
    #[arg(long, value_name = "N")]
    max_updates: Option<u64>,
}

fn interval(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && (0.05..=86_400.0).contains(&v) => Ok(v),
        _ => Err(format!(
            "'{text}': seconds between updates, from 0.05 to 86400"
        )),
    }
}

fn note(text: &str) {
    let _ = std::io::Write::write_all(&mut std::io::stderr(), format!("{text}\n").as_bytes());
}

/// The file's identity (device, inode): another file at the same path is a
/// replacement.
#[cfg(unix)]
fn identity(m: &std::fs::Metadata) -> (u64, u64) {
    use std::os::unix::fs::MetadataExt;
    (m.dev(), m.ino())
}

#[cfg(not(unix))]
fn identity(_: &std::fs::Metadata) -> (u64, u64) {
    (0, 0)
}

/// Why the follower started again from the file's first byte.
enum Restart {
    Shrank,
    Replaced,
}

/// Reads what was appended since the last read into `follower`.
fn read_appended(
    path: &Path,
    follower: &mut Follower,
    seen: &mut Option<(u64, u64)>,
) -> std::io::Result<Option<Restart>> {
    let mut file = std::fs::File::open(path)?;
    let meta = file.metadata()?;
    let id = identity(&meta);
    let mut restart = None;
    if seen.is_some_and(|s| s != id) {
        restart = Some(Restart::Replaced);
    } else if meta.len() < follower.bytes_read() {
        restart = Some(Restart::Shrank);
    }
    if restart.is_some() {
        follower.restart();
    }
    *seen = Some(id);
    if meta.len() > MAX_WATCHED_BYTES {
        return Err(std::io::Error::other(format!(
            "the file is over {} MiB, more than rlg-sfc reads",
            MAX_WATCHED_BYTES >> 20
        )));
    }
    file.seek(SeekFrom::Start(follower.bytes_read()))?;
    let mut appended = Vec::new();
    file.take(MAX_WATCHED_BYTES - follower.bytes_read())
        .read_to_end(&mut appended)?;
    follower.push(&appended);
    Ok(restart)
}

fn update_text(u: &WatchUpdate, targets: &[Target]) -> String {
    let mut out = format!(
        "{} revolutions, {} h ({} estimate{}):",
        u.revolutions,
        sig(u.duration_s / 3600.0, 3),
        u.estimator,
        match u.analysis {
            UpdateKind::Full => "",
            UpdateKind::Refitted => ", every row refitted from the last fit",
            UpdateKind::Appended => ", the last fit carried on",
        }
    );
    for t in Term::ALL {
        let e = &u.estimates[t.key()];
        out.push_str(&format!(
            " {} {} ± {} {};",
            t.label(),
            sig(e.value, 4),
            sig(e.stderr, 2),
            t.unit()
        ));
    }
    if !u.alpha_identifiable {
        out.push_str(" α not identifiable yet;");
    }
    if !targets.is_empty() {
        out.push_str(&match (u.done, u.eta_h) {
            (true, _) => " targets met".to_string(),
            (false, Some(h)) => format!(" targets in about {} h", sig(h, 2)),
            (false, None) => " targets: no prediction yet".to_string(),
        });
    }
    out.push('\n');
    out
}

pub fn watch_command(args: &WatchArgs, emit: impl Fn(&str)) -> ExitCode {
    let name = rlg_sfc::format::shown(&args.file.display().to_string()).into_owned();
    let settings = Settings {
        kn_pulse_per_arcsec: args.kn,
        theta_deg: args.theta_deg,
        ..Settings::default()
    };
    if let Err(problem) = settings.check() {
        note(&format!("error: {problem}"));
        return ExitCode::FAILURE;
    }
    // Standard output never into the file being watched.
    let mut paths = rlg_sfc::output::Paths::new([("", args.file.as_path())]);
    if let Err(problem) = paths.standard_output() {
        note(&format!("error: {problem}"));
        return ExitCode::FAILURE;
    }
    let mapping = ColumnMapping::default();
    let mut follower = Follower::default();
    let mut watcher = Watcher::new(&name, &mapping, &settings, &args.until);
    let mut seen = None;
    let mut updates = 0u64;
    let mut said_missing = false;
    loop {
        match read_appended(&args.file, &mut follower, &mut seen) {
            Ok(Some(restart)) => {
                let why = match restart {
                    Restart::Shrank => "the file shrank",
                    Restart::Replaced => "the file was replaced",
                };
                watcher.restart();
                note(&format!(
                    "{name}: restart: {why}; reading it again from its first line"
                ));
                if args.json {
                    emit(&format!("{}\n", serde_json::json!({ "restart": why })));
                }
            }
            Ok(None) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && seen.is_none() => {
                if !said_missing {
                    note(&format!("{name}: waiting for the file to appear"));
                    said_missing = true;
                }
            }
            Err(e) => {
                note(&format!("error: {name}: {e}"));
                return ExitCode::FAILURE;
            }
        }
        if follower.has_new_lines() {
            follower.mark_updated();
            updates += 1;
            match watcher.update(&follower) {
                Ok(WatchState::Analysed(u)) => {
                    if args.json {
                        emit(&format!(
                            "{}\n",
                            serde_json::to_string(&u).unwrap_or_default()
                        ));
                    } else {
                        emit(&update_text(&u, &args.until));
                    }
                    if u.done {
                        return ExitCode::SUCCESS;
                    }
                }
                Ok(WatchState::Waiting(why)) => note(&format!("waiting: {why}")),
                Err(e) => {
                    note(&format!("error: {e}"));
                    return ExitCode::FAILURE;
                }
            }
            if args.max_updates.is_some_and(|max| updates >= max) {
                note(&format!(
                    "stopped after {updates} updates; the targets are not met"
                ));
                return ExitCode::from(3);
            }
        }
        std::thread::sleep(Duration::from_secs_f64(args.interval_s));
    }
}
