//! From files to a report: the one entry point the command-line tool and
//! the page share, so both give the same numbers for the same input.

use crate::analysis::{analyze, RunAnalysis, Settings};
use crate::defects::{screen, ScreenOptions};
use crate::error::Error;
use crate::ingest::{read_run, ColumnMapping, Run};
use crate::report::{Report, RunReport, ScreeningReport};

/// The outcome for one input file: its analysis, or why there is none.
pub type FileOutcome = Result<RunAnalysis, Error>;

/// Reads and analyses one file.
pub fn analyze_file(
    name: &str,
    bytes: &[u8],
    mapping: &ColumnMapping,
    settings: &Settings,
) -> FileOutcome {
    let run = read_run(name, bytes, mapping)?;
    analyze_run(&run, settings)
}

/// Screens a run for defects (missed triggers, spikes, counter resets, gaps,
/// rate changes; see [`crate::defects`]) and analyses what can be used; the
/// analysis carries the screening.
pub fn analyze_run(run: &Run, settings: &Settings) -> FileOutcome {
    let kn = settings.kn_pulse_per_arcsec.or(run.kn_from_file);
    let screening = screen(run, kn, &ScreenOptions::default());
    let clean = screening.usable_run()?;
    let mut analysis = analyze(clean, settings)?;
    analysis.screening = Some(ScreeningReport {
        rows: screening.rows.clone(),
        findings: screening.findings.clone(),
        summary: screening.summary.clone(),
    });
    Ok(analysis)
}

/// The report document for a set of outcomes, in the order given.
pub fn report_of<'a>(outcomes: impl IntoIterator<Item = &'a FileOutcome>) -> Report {
    let mut runs = Vec::new();
    let mut errors = Vec::new();
    for outcome in outcomes {
        match outcome {
            Ok(a) => runs.push(RunReport::from(a)),
            Err(e) => errors.push(e.clone()),
        }
    }
    Report::new(runs, errors)
}
