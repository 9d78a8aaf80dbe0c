//! The one orchestrator of rlg-sfc: file → [`Run`] (ingest) → screening →
//! analysis (Eq. 4, 6, 7, 10, uncertainty, Allan) or correction with a saved
//! model → report. The command line (`analyze`, `correct`, `plot`), the
//! Monte Carlo study and the page all come through here, so every path
//! screens a run the same way and gives the same numbers for the same input.

use crate::analysis::{analyze, analyze_lending, analyze_owned, RunAnalysis};
use crate::error::Error;
use crate::ingest::{read_run, ColumnMapping, Run};
use crate::model::{apply_model, apply_model_owned, Correction, SavedModel};
use crate::screening::{screen, ScreenOptions, Screening, ScreeningReport};
use crate::settings::Settings;
use std::borrow::Cow;

/// The outcome for one input file: its analysis, or why there is none.
pub type FileOutcome = Result<RunAnalysis, Error>;

/// Reads and analyses one file.
pub fn analyze_file(
    name: &str,
    bytes: &[u8],
    mapping: &ColumnMapping,
    settings: &Settings,
) -> FileOutcome {
    analyze_run_owned(read_run(name, bytes, mapping)?, settings)
}

/// Screens a run for defects (missed triggers, spikes, counter resets, gaps,
/// rate changes; see [`crate::screening`]) and analyses what can be used; the
/// analysis carries the screening.
pub fn analyze_run(run: &Run, settings: &Settings) -> FileOutcome {
    let (cleaned, screening) = screened(run, settings)?;
    with_screening(cleaned, screening, run.notes.len(), settings, || {
        analyze(run, settings)
    })
}

/// [`analyze_run`] of a run not needed afterwards (the command line's
/// path, see [`analyze_owned`]): the same numbers, without a long run's
/// columns staying in memory beside its analysis.
pub fn analyze_run_owned(run: Run, settings: &Settings) -> FileOutcome {
    let (cleaned, screening) = screened(&run, settings)?;
    let own_notes = run.notes.len();
    with_screening(cleaned, screening, own_notes, settings, || {
        analyze_owned(run, settings)
    })
}

/// [`analyze_run`] of a run kept to be analysed again (the page's
/// session): when the screening leaves the run as it is (the rule), its
/// periods move into the analysis (see [`analyze_lending`]) and
/// `run.period_s` is left empty; a run the screening cleaned is analysed
/// from the cleaned copy and kept whole.
pub fn analyze_run_lending(run: &mut Run, settings: &Settings) -> FileOutcome {
    let (cleaned, screening) = screened(run, settings)?;
    let own_notes = run.notes.len();
    with_screening(cleaned, screening, own_notes, settings, || {
        analyze_lending(run, settings)
    })
}

/// The analysis after [`screened`]: of the cleaned copy when the screening
/// made one, else `as_read()` (the run itself, borrowed, owned or lent),
/// carrying the screening's report.
///
/// A run the screening left as it is but noted something on is analysed
/// as read, and the analysis's first `own_notes` notes (the run's own,
/// which every analysis starts with) give way to the screening's list.
fn with_screening(
    cleaned: Cleaned,
    screening: ScreeningReport,
    own_notes: usize,
    settings: &Settings,
    as_read: impl FnOnce() -> Result<RunAnalysis, Error>,
) -> FileOutcome {
    let mut analysis = match cleaned {
        Cleaned::Copy(cleaned) => {
            // An owned run (in `as_read`) is freed before the copy is analysed.
            drop(as_read);
            analyze_owned(cleaned, settings)?
        }
        Cleaned::AsRead => as_read()?,
        Cleaned::AsReadWithNotes(notes) => {
            let mut analysis = as_read()?;
            analysis
                .notes
                .splice(..own_notes.min(analysis.notes.len()), notes);
            analysis
        }
    };
    analysis.screening = Some(screening);
    Ok(analysis)
}

/// The screening of a run with the K_n in use: the cleaned copy when it
/// made one (`None` when the run is usable as it is) and its report, or
/// why the run cannot be analysed.
fn screened(run: &Run, settings: &Settings) -> Result<(Cleaned, ScreeningReport), Error> {
    // A setting that cannot be used is refused as the setting, before a
    // row is screened with it (`K_n = 1e-320` overflows the rates).
    if let Err(problem) = settings.check() {
        return Err(Error::file(
            crate::error::ErrorKind::Settings,
            &run.name,
            problem.to_string(),
        ));
    }
    // A comment line the file contradicts (see `Run::comment_errors`).
    if let Some((_, e)) = run.comment_errors.first() {
        return Err(e.clone());
    }
    let kn = settings.kn_pulse_per_arcsec.or(run.kn_from_file);
    let Screening {
        run: cleaned,
        notes,
        rows,
        findings,
        summary,
        rejection,
        ..
    } = screen(run, kn, &ScreenOptions::default());
    if let Some(e) = rejection {
        // A run too short to fit is that, whatever the screening of its
        // few rows makes of them (3 good revolutions are no "100 %
        // defective" run).
        let needed = crate::fit::minimum_points(crate::fit::Terms::Four);
        if run.len() < needed {
            return Err(Error::file(
                crate::error::ErrorKind::TooFew,
                &run.name,
                format!(
                    "{} revolutions are too few; the 4-term fit needs at least {needed}",
                    run.len()
                ),
            ));
        }
        return Err(e);
    }
    let cleaned = match (cleaned, notes) {
        (Cow::Owned(cleaned), _) => Cleaned::Copy(cleaned),
        (Cow::Borrowed(_), Some(notes)) => Cleaned::AsReadWithNotes(notes),
        (Cow::Borrowed(_), None) => Cleaned::AsRead,
    };
    Ok((
        cleaned,
        ScreeningReport {
            rows,
            findings,
            summary,
        },
    ))
}

/// What the screening leaves to analyse.
// One lives at a time, on the stack: boxing the copy would buy nothing.
#[allow(clippy::large_enum_variant)]
enum Cleaned {
    /// The cleaned copy (rows split, merged or excluded).
    Copy(Run),
    /// The run as read.
    AsRead,
    /// The run as read, with these notes (its own and the screening's).
    AsReadWithNotes(Vec<String>),
}

/// Screens a run exactly as [`analyze_run`] does and corrects the rows it
/// keeps with a saved model; the correction carries the screening, so the
/// report lists every row excluded, split or merged.
pub fn correct_run(
    model: &SavedModel,
    run: &Run,
    settings: &Settings,
) -> Result<Correction, Error> {
    let (cleaned, screening) = screened(run, settings)?;
    let cleaned = match &cleaned {
        Cleaned::Copy(cleaned) => cleaned,
        // The notes are the report's (in `screening`); the correction has
        // warnings of its own.
        Cleaned::AsRead | Cleaned::AsReadWithNotes(_) => run,
    };
    let mut correction = apply_model(model, cleaned, settings)?;
    correction.screening = Some(screening);
    Ok(correction)
}

/// [`correct_run`] of a run not needed afterwards (the command line's
/// path, see [`apply_model_owned`]): the same numbers, without a long
/// run's columns staying in memory beside its correction.
pub fn correct_run_owned(
    model: &SavedModel,
    run: Run,
    settings: &Settings,
) -> Result<Correction, Error> {
    let (cleaned, screening) = screened(&run, settings)?;
    let mut correction = match cleaned {
        Cleaned::Copy(cleaned) => {
            drop(run);
            apply_model_owned(model, cleaned, settings)?
        }
        Cleaned::AsRead | Cleaned::AsReadWithNotes(_) => apply_model_owned(model, run, settings)?,
    };
    correction.screening = Some(screening);
    Ok(correction)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::{simulate, SimulationSpec};

    #[test]
    fn owned_and_borrowed_runs_give_the_same_analysis() {
        let mut spec = SimulationSpec::paper_like(3);
        spec.revolutions = 4000;
        let clean = simulate(&spec).to_run("clean.csv");
        let mut dirty = clean.clone();
        dirty.name = "dirty.csv".into();
        let counts = dirty.count.as_mut().expect("counts");
        counts[1234] += 40.0; // a spike: the screening cleans a copy
        for (run, run_was_dirty) in [(clean, false), (dirty, true)] {
            let settings = Settings::default();
            let borrowed = analyze_run(&run, &settings).expect("analysed");
            let owned = analyze_run_owned(run, &settings).expect("analysed");
            assert!(borrowed
                .screening
                .as_ref()
                .is_some_and(|s| s.rows.len() == usize::from(run_was_dirty)));
            assert_eq!(
                crate::report::report_of([&Ok(borrowed)]).to_json(),
                crate::report::report_of([&Ok(owned)]).to_json()
            );
        }
    }
}
