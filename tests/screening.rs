//! Screening of defective runs (issue 6, "Defects in real data"): missed
//! triggers, spikes, counter restarts, gaps and rate changes are detected
//! exactly, and the fit on the screened run agrees with the clean run's.

use rlg_sfc::analysis::{analyze, RunAnalysis};
use rlg_sfc::ingest::{read_run, Run};
use rlg_sfc::pipeline::analyze_run;
use rlg_sfc::screening::{screen, DefectKind, RowAction, RunIssue, ScreenOptions, Screening};
use rlg_sfc::settings::Settings;
use rlg_sfc::simulate::{simulate, SimulationSpec};

const MISSED: [usize; 3] = [3000, 9000, 15000];
const SPIKES: [(usize, f64); 5] = [
    (1200, 20.0),
    (5000, -20.0),
    (8800, 20.0),
    (12345, -20.0),
    (17000, 20.0),
];

fn spec(seed: u64) -> SimulationSpec {
    SimulationSpec::paper_like(seed)
}

fn run_of(spec: &SimulationSpec) -> Run {
    simulate(spec).to_run("sim.csv")
}

fn screened(run: &Run) -> Screening<'_> {
    screen(run, None, &ScreenOptions::default())
}

/// Row index of revolution `k` after the missed triggers merged rows.
fn row_after_merges(k: usize, missed: &[usize]) -> usize {
    k - missed.iter().filter(|&&m| m < k).count()
}

/// The screened run's α, ΔSFC1, ΔSFC2 agree with the clean run's within
/// the clean run's standard error; returns the largest |Δ|/stderr.
fn assert_same_fit(clean: &RunAnalysis, dirty: &RunAnalysis, what: &str) -> f64 {
    let u = clean.uncertainty.expect("clean run has uncertainties");
    let pairs = [
        (
            "alpha",
            clean.terms.alpha_per_s,
            dirty.terms.alpha_per_s,
            u.alpha_per_s.stderr,
        ),
        (
            "dsfc1",
            clean.terms.dsfc1_ppm_per_h,
            dirty.terms.dsfc1_ppm_per_h,
            u.dsfc1_ppm_per_h.stderr,
        ),
        (
            "dsfc2",
            clean.terms.dsfc2_ppm,
            dirty.terms.dsfc2_ppm,
            u.dsfc2_ppm.stderr,
        ),
    ];
    let mut worst = 0.0f64;
    for (name, a, b, se) in pairs {
        let z = (a - b).abs() / se;
        eprintln!(
            "{what}: {name} clean {a:.6e} screened {b:.6e} stderr {se:.3e} |Δ|/stderr {z:.4}"
        );
        assert!(z < 1.0, "{what}: {name} {a} vs {b}, stderr {se}");
        worst = worst.max(z);
    }
    worst
}

fn settings() -> Settings {
    Settings::default()
}

#[test]
fn clean_runs_have_no_findings() {
    for seed in [1, 2, 3, 4, 5] {
        let run = run_of(&spec(seed));
        let s = screened(&run);
        assert!(s.rows.is_empty(), "seed {seed}: {:?}", s.rows);
        assert!(s.findings.is_empty(), "seed {seed}: {:?}", s.findings);
        assert!(s.is_usable());
        assert_eq!(*s.run, run, "seed {seed}: a clean run passes unchanged");
        assert!(
            matches!(s.run, std::borrow::Cow::Borrowed(_)),
            "seed {seed}: and is not copied"
        );
        // And without K_n (rates from the estimated K).
        let mut no_kn = run.clone();
        no_kn.kn_from_file = None;
        let s = screened(&no_kn);
        assert!(s.rows.is_empty(), "seed {seed} without K_n: {:?}", s.rows);
    }
}

#[test]
fn missed_triggers_are_split_and_the_fit_is_unchanged() {
    for seed in [1, 2] {
        let clean_spec = spec(seed);
        let mut dirty_spec = clean_spec.clone();
        dirty_spec.missed_triggers = MISSED.to_vec();
        let clean = run_of(&clean_spec);
        let dirty = run_of(&dirty_spec);
        let s = screened(&dirty);
        let expected: Vec<usize> = MISSED
            .iter()
            .map(|&k| row_after_merges(k, &MISSED))
            .collect();
        let found: Vec<usize> = s.rows.iter().map(|r| r.row).collect();
        assert_eq!(found, expected, "{:#?}", s.rows);
        for r in &s.rows {
            assert_eq!(r.kind, DefectKind::MissedTrigger);
            assert_eq!(r.action, RowAction::SplitInTwo);
            assert_eq!(r.line, dirty.line.line(r.row));
            assert!(
                r.detail.starts_with(&format!("line {}:", r.line)),
                "{}",
                r.detail
            );
            assert!(r.detail.contains("split into two rows"), "{}", r.detail);
        }
        // Two revolutions per split row: back to the clean length, integer
        // counts whose sum is the row's.
        assert_eq!(s.run.len(), clean.len());
        let counts = s.run.count.as_ref().unwrap();
        assert!(counts.iter().all(|c| c.fract() == 0.0));
        let total: f64 = counts.iter().sum();
        assert_eq!(total, dirty.count.as_ref().unwrap().iter().sum::<f64>());
        let a_clean = analyze(&clean, &settings()).unwrap();
        let a = analyze(&s.run, &settings()).unwrap();
        assert_same_fit(&a_clean, &a, &format!("missed triggers, seed {seed}"));
    }
}

#[test]
fn spikes_are_excluded_and_the_fit_is_unchanged() {
    for seed in [1, 2] {
        let clean_spec = spec(seed);
        let mut dirty_spec = clean_spec.clone();
        dirty_spec.spikes = SPIKES.to_vec();
        let clean = run_of(&clean_spec);
        let dirty = run_of(&dirty_spec);
        let s = screened(&dirty);
        let found: Vec<usize> = s.rows.iter().map(|r| r.row).collect();
        let expected: Vec<usize> = SPIKES.iter().map(|&(k, _)| k).collect();
        assert_eq!(found, expected, "{:#?}", s.rows);
        for r in &s.rows {
            assert_eq!(r.kind, DefectKind::Spike);
            assert_eq!(r.action, RowAction::Excluded);
            assert!(r.detail.contains("isolated spike"), "{}", r.detail);
        }
        assert_eq!(s.rows_not_used().count(), 5);
        assert_eq!(s.run.len(), dirty.len() - 5);
        // Without screening the spikes move the fit (each leaves a ~30″
        // step in Θ); with it the answer is the clean run's.
        let a_clean = analyze(&clean, &settings()).unwrap();
        let a = analyze_run(&dirty, &settings()).unwrap();
        let report = a.screening.as_ref().expect("the pipeline screens");
        assert_eq!((&report.rows, &report.findings), (&s.rows, &s.findings));
        let worst = assert_same_fit(&a_clean, &a, &format!("spikes, seed {seed}"));
        eprintln!("spikes seed {seed}: worst |Δ|/stderr {worst:.4}");
    }
}

#[test]
fn missed_triggers_and_spikes_together() {
    let clean_spec = spec(3);
    let mut dirty_spec = clean_spec.clone();
    dirty_spec.missed_triggers = MISSED.to_vec();
    dirty_spec.spikes = SPIKES.to_vec();
    let clean = run_of(&clean_spec);
    let dirty = run_of(&dirty_spec);
    let s = screened(&dirty);
    let mut expected: Vec<(usize, DefectKind)> = MISSED
        .iter()
        .map(|&k| (row_after_merges(k, &MISSED), DefectKind::MissedTrigger))
        .chain(
            SPIKES
                .iter()
                .map(|&(k, _)| (row_after_merges(k, &MISSED), DefectKind::Spike)),
        )
        .collect();
    expected.sort_by_key(|e| e.0);
    let found: Vec<(usize, DefectKind)> = s.rows.iter().map(|r| (r.row, r.kind)).collect();
    assert_eq!(found, expected, "{:#?}", s.rows);
    assert_eq!(s.summary.split, 3);
    assert_eq!(s.summary.excluded, 5);
    assert_eq!(s.run.len(), clean.len() - 5);
    // The run's notes list every row touched, with its line.
    for r in &s.rows {
        assert!(
            s.notes().iter().any(|n| n.contains(&r.detail)),
            "missing note for line {}",
            r.line
        );
    }
    let a_clean = analyze(&clean, &settings()).unwrap();
    let a = analyze(&s.run, &settings()).unwrap();
    assert_same_fit(&a_clean, &a, "missed triggers + spikes");
}

#[test]
fn spikes_can_be_flagged_only() {
    let mut dirty_spec = spec(4);
    dirty_spec.spikes = SPIKES.to_vec();
    let dirty = run_of(&dirty_spec);
    let options = ScreenOptions {
        exclude_spikes: false,
        ..ScreenOptions::default()
    };
    let s = screen(&dirty, None, &options);
    assert_eq!(s.rows.len(), 5);
    assert!(s.rows.iter().all(|r| r.action == RowAction::Flagged));
    assert_eq!(s.run.len(), dirty.len());
}

#[test]
fn a_bad_counter_readout_excludes_both_rows_of_the_pair() {
    // One wrong readout of the cumulative counter at the trigger ending row
    // 7000: +e in row 7000, −e in row 7001; the sum is right.
    let clean_spec = spec(5);
    let clean = run_of(&clean_spec);
    let mut dirty = clean.clone();
    let c = dirty.count.as_mut().unwrap();
    c[7000] += 63.0;
    c[7001] -= 63.0;
    let s = screened(&dirty);
    let found: Vec<(usize, DefectKind, RowAction)> =
        s.rows.iter().map(|r| (r.row, r.kind, r.action)).collect();
    assert_eq!(
        found,
        vec![
            (7000, DefectKind::Spike, RowAction::Excluded),
            (7001, DefectKind::Spike, RowAction::Excluded)
        ]
    );
    assert!(
        s.rows[0].detail.contains("opposite pair"),
        "{}",
        s.rows[0].detail
    );
    assert!(s.rows[0]
        .detail
        .contains(&format!("line {}", dirty.line.line(7001))));
    let a_clean = analyze(&clean, &settings()).unwrap();
    let a = analyze(&s.run, &settings()).unwrap();
    assert_same_fit(&a_clean, &a, "bad readout pair");
}

#[test]
fn a_counter_reset_row_is_excluded_with_a_note() {
    let clean = run_of(&spec(6));
    let mut dirty = clean.clone();
    dirty.count.as_mut().unwrap()[4321] = 12.0;
    let s = screened(&dirty);
    assert_eq!(s.rows.len(), 1, "{:#?}", s.rows);
    let r = &s.rows[0];
    assert_eq!(
        (r.row, r.kind, r.action),
        (4321, DefectKind::CounterReset, RowAction::Excluded)
    );
    assert_eq!(r.line, dirty.line.line(4321));
    assert!(r.detail.contains("count 12 "), "{}", r.detail);
    assert!(s
        .findings
        .iter()
        .any(|f| f.kind == RunIssue::CounterRestart && f.line == Some(r.line) && !f.fatal));
    assert!(s
        .notes()
        .iter()
        .any(|n| n.contains(&format!("line {}", r.line)) && n.contains("counter")));
    assert!(s.is_usable());
    assert_eq!(s.run.len(), dirty.len() - 1);
    let a_clean = analyze(&clean, &settings()).unwrap();
    let a = analyze(&s.run, &settings()).unwrap();
    assert_same_fit(&a_clean, &a, "counter reset");
}

#[test]
fn a_turntable_rate_change_rejects_the_run() {
    let mut first = spec(7);
    first.revolutions = 4000;
    let mut second = spec(8);
    second.revolutions = 4000;
    second.period_s *= 1.01;
    let a = simulate(&first);
    let b = simulate(&second);
    let t_end = *a.time_s.last().unwrap();
    let mut run = a.to_run("rate_change.csv");
    run.period_s.extend(&b.period_s);
    run.count
        .as_mut()
        .unwrap()
        .extend(b.count.iter().map(|&c| c as f64));
    run.file_time_s
        .as_mut()
        .unwrap()
        .extend(b.time_s.iter().map(|t| t + t_end));
    run.line = (0..8000u64).map(|k| k + 3).collect();
    let s = screened(&run);
    assert!(!s.is_usable());
    let f: Vec<_> = s
        .findings
        .iter()
        .filter(|f| f.kind == RunIssue::RateChange)
        .collect();
    assert_eq!(f.len(), 1, "{:#?}", s.findings);
    let line = run.line.line(4000);
    assert_eq!(f[0].line, Some(line));
    assert!(f[0].fatal);
    eprintln!("{}", f[0].detail);
    assert!(f[0].detail.contains(&format!("line {line}")));
    assert!(
        f[0].detail.contains("243.") && f[0].detail.contains("240."),
        "{}",
        f[0].detail
    );
    let e = s.rejection.as_ref().unwrap();
    assert_eq!(e.line, Some(line));
    assert_eq!(analyze_run(&run, &settings()).err().as_ref(), Some(e));
    // The same run at one rate passes.
    let mut one_rate = spec(7);
    one_rate.revolutions = 8000;
    assert!(screened(&run_of(&one_rate)).findings.is_empty());
}

#[test]
fn a_gap_in_the_time_stamps_is_reported() {
    let clean = run_of(&{
        let mut s = spec(9);
        s.revolutions = 3000;
        s
    });
    // 100 s of rows lost from the file (count + period run with time column).
    let mut long = clean.clone();
    for t in long.file_time_s.as_mut().unwrap()[1500..].iter_mut() {
        *t += 100.0;
    }
    let s = screened(&long);
    assert_eq!(s.rows.len(), 1, "{:#?}", s.rows);
    assert_eq!((s.rows[0].row, s.rows[0].kind), (1500, DefectKind::Gap));
    let gap = s
        .findings
        .iter()
        .find(|f| f.kind == RunIssue::TimeGap)
        .unwrap();
    assert!(gap.fatal, "100 s (68 revolutions) is too long to close");
    assert_eq!(gap.line, Some(long.line.line(1500)));
    assert!(gap.detail.contains("split the file"), "{}", gap.detail);
    assert!(!s.is_usable());

    // A gap of two revolutions is closed and reported.
    let mut short = clean.clone();
    for t in short.file_time_s.as_mut().unwrap()[1500..].iter_mut() {
        *t += 3.0;
    }
    let s = screened(&short);
    assert!(s.is_usable());
    assert_eq!(s.rows.len(), 1);
    assert_eq!(s.rows[0].action, RowAction::Flagged);
    let gap = s
        .findings
        .iter()
        .find(|f| f.kind == RunIssue::TimeGap)
        .unwrap();
    assert!(!gap.fatal);
    assert!((s.summary.closed_time_s - 3.0).abs() < 1e-6);

    // A count + time file with rows missing: the row after the gap has a
    // long period and one revolution's count.
    let sim = simulate(&{
        let mut s = spec(10);
        s.revolutions = 3000;
        s
    });
    let mut csv = format!("# kn = {}\ntime_s,count\n", sim.spec.kn_pulse_per_arcsec);
    for k in (0..3000).filter(|k| !(1500..1503).contains(k)) {
        csv.push_str(&format!("{:.7},{}\n", sim.time_s[k], sim.count[k]));
    }
    let run = read_run("gap.csv", csv.as_bytes(), &Default::default()).unwrap();
    let s = screened(&run);
    assert_eq!(s.rows.len(), 1, "{:#?}", s.rows);
    let r = &s.rows[0];
    assert_eq!((r.kind, r.action), (DefectKind::Gap, RowAction::Excluded));
    // Line 3 is the first data line; row 1500 of the file is on line 1503.
    assert_eq!(r.line, 1503);
    assert!(
        s.is_usable(),
        "three revolutions are closed: {:#?}",
        s.findings
    );
    assert!(analyze(&s.run, &settings()).is_ok());
}

/// Many seeds and all three forms (slow; `cargo test --release --test
/// defects -- --ignored`).
#[test]
#[ignore]
fn no_false_positives_over_many_seeds_and_forms() {
    for seed in 100..140 {
        let sim = simulate(&spec(seed));
        let run = sim.to_run("sim.csv");
        let s = screened(&run);
        assert!(
            s.rows.is_empty() && s.findings.is_empty(),
            "seed {seed}: {:#?} {:#?}",
            s.rows,
            s.findings
        );
        // count + time and time + rate files.
        let mut ct = format!("# kn = {}\ntime_s,count\n", sim.spec.kn_pulse_per_arcsec);
        let mut tr = String::from("time_s,rate_deg_h\n");
        let kn = sim.spec.kn_pulse_per_arcsec;
        for k in 0..sim.count.len() {
            ct.push_str(&format!("{:.7},{}\n", sim.time_s[k], sim.count[k]));
            let w = (sim.count[k] as f64 - kn * 1_296_000.0) / (kn * sim.period_s[k]);
            tr.push_str(&format!("{:.7},{:.6}\n", sim.time_s[k], w));
        }
        for (form, csv) in [("count_time", ct), ("time_rate", tr)] {
            let run = read_run("f.csv", csv.as_bytes(), &Default::default()).unwrap();
            let s = screened(&run);
            assert!(
                s.rows.is_empty() && s.findings.is_empty(),
                "seed {seed} {form}: {:#?} {:#?}",
                s.rows,
                s.findings
            );
        }
        eprintln!(
            "seed {seed}: sigma {:.4} deg/h threshold {:.3}",
            s.summary.rate_sigma_deg_h, s.summary.spike_threshold_deg_h
        );
    }
}

// Issue 15: plausible-looking but wrong input gets a warning or a refusal.

fn findings_of(s: &Screening, kind: RunIssue) -> Vec<rlg_sfc::screening::RunFinding> {
    s.findings
        .iter()
        .filter(|f| f.kind == kind)
        .cloned()
        .collect()
}

/// Two simulated runs one after the other, as one file would hold them.
fn pasted(a: &Run, b: &Run, time: bool) -> Run {
    let mut run = a.clone();
    run.period_s.extend_from_slice(&b.period_s);
    run.count
        .as_mut()
        .unwrap()
        .extend_from_slice(b.count.as_ref().unwrap());
    run.line = (0..run.period_s.len() as u64).map(|k| k + 3).collect();
    run.file_time_s = if time {
        let mut t = a.file_time_s.clone().unwrap();
        t.extend_from_slice(b.file_time_s.as_ref().unwrap());
        Some(t)
    } else {
        None
    };
    run
}

#[test]
fn rows_written_twice_are_dropped_and_reported() {
    for seed in [1, 2] {
        let clean = run_of(&spec(seed));
        let a_clean = analyze(&clean, &settings()).unwrap();
        // Every row twice, with and without the time column.
        for time in [true, false] {
            let mut dup = clean.clone();
            let twice = |v: &[f64]| v.iter().flat_map(|&x| [x, x]).collect::<Vec<f64>>();
            dup.period_s = twice(&clean.period_s);
            dup.count = Some(twice(clean.count.as_ref().unwrap()));
            dup.file_time_s = time.then(|| twice(clean.file_time_s.as_ref().unwrap()));
            dup.line = (0..dup.period_s.len() as u64).map(|k| k + 3).collect();
            let s = screened(&dup);
            let f = findings_of(&s, RunIssue::DuplicateRows);
            assert_eq!(f.len(), 1, "seed {seed}: {:?}", s.findings);
            assert!(!f[0].fatal);
            assert!(
                f[0].detail.contains("every row is written twice"),
                "{}",
                f[0].detail
            );
            assert!(s.is_usable(), "{:?}", s.rejection);
            // Back to the clean run but for the few rows that repeat their
            // neighbour by chance (whole pulses, a 10 MHz timer).
            let lost = clean.len() - s.run.len();
            assert!(lost < 20, "seed {seed}: {lost} rows lost");
            assert!(s
                .rows
                .iter()
                .all(|r| r.kind == DefectKind::Duplicate && r.action == RowAction::Excluded));
            assert!(findings_of(&s, RunIssue::TimeColumn).is_empty());
            let a = analyze(&s.run, &settings()).unwrap();
            assert_same_fit(&a_clean, &a, &format!("doubled rows, seed {seed}"));
        }
        // A stretch of 60 rows repeating one row (a logger that froze).
        let mut frozen = clean.clone();
        for k in 5001..5061 {
            frozen.period_s[k] = frozen.period_s[5000];
            let c = frozen.count.as_mut().unwrap();
            c[k] = c[5000];
        }
        frozen.file_time_s = None;
        let s = screened(&frozen);
        let f = findings_of(&s, RunIssue::DuplicateRows);
        assert_eq!(f.len(), 1, "seed {seed}: {:?}", s.findings);
        let dups: Vec<usize> = s
            .rows
            .iter()
            .filter(|r| r.kind == DefectKind::Duplicate)
            .map(|r| r.row)
            .collect();
        assert!((5001..5061).all(|k| dups.contains(&k)), "{dups:?}");
    }
}

#[test]
fn concatenated_runs_are_reported() {
    for (sa, sb) in [(1, 2), (3, 4), (5, 6)] {
        let a = run_of(&spec(sa));
        let b = run_of(&spec(sb));
        // The pasted run's line of its row a.len() (lines are row + 3).
        let start = a.len() as u64 + 3;
        // Period-only files, and time stamps that go on counting: a warning
        // at the line where the second run starts.
        for time_continues in [false, true] {
            let mut run = pasted(&a, &b, false);
            if time_continues {
                let end = *a.file_time_s.as_ref().unwrap().last().unwrap();
                let mut t = a.file_time_s.clone().unwrap();
                t.extend(b.file_time_s.as_ref().unwrap().iter().map(|x| x + end));
                run.file_time_s = Some(t);
            }
            let s = screened(&run);
            let f = findings_of(&s, RunIssue::ConcatenatedRuns);
            assert_eq!(f.len(), 1, "seeds {sa}+{sb}: {:?}", s.findings);
            assert!(!f[0].fatal);
            let line = f[0].line.unwrap();
            assert!(
                line.abs_diff(start) <= 60,
                "seeds {sa}+{sb}: found at line {line}, the second run starts at {start}"
            );
            assert!(f[0].detail.contains("split it at line"), "{}", f[0].detail);
            assert!(s.notes().iter().any(|n| n.contains("concatenated runs")));
            // The run is analysed as read (no row changed) with the note,
            // once, after the run's own notes, borrowed or owned alike.
            let borrowed = rlg_sfc::pipeline::analyze_run(&run, &settings()).unwrap();
            let owned = rlg_sfc::pipeline::analyze_run_owned(run.clone(), &settings()).unwrap();
            assert_eq!(borrowed.notes, owned.notes);
            assert_eq!(borrowed.notes[..run.notes.len()], run.notes[..]);
            let pasted_notes = borrowed
                .notes
                .iter()
                .filter(|n| n.contains("concatenated runs"));
            assert_eq!(pasted_notes.count(), 1, "{:?}", borrowed.notes);
        }
        // Time stamps that start again: refused, at the first row of the
        // second run.
        let run = pasted(&a, &b, true);
        let s = screened(&run);
        let e = s.rejection.as_ref().expect("refused");
        assert_eq!(e.line, Some(start), "{e}");
        assert!(e.to_string().contains("concatenated runs"), "{e}");
        assert!(e.to_string().contains("split the file"), "{e}");
    }
    // Half runs (12 000 revolutions each) too.
    let a = run_of(&spec(7));
    let mut b = run_of(&spec(8));
    let mut a = a;
    for r in [&mut a, &mut b] {
        r.period_s.truncate(12000);
        r.count.as_mut().unwrap().truncate(12000);
        r.file_time_s.as_mut().unwrap().truncate(12000);
        r.line = (0..12000u64).map(|k| k + 3).collect();
    }
    let run = pasted(&a, &b, false);
    let s = screened(&run);
    assert_eq!(
        findings_of(&s, RunIssue::ConcatenatedRuns).len(),
        1,
        "{:?}",
        s.findings
    );
}

/// The paper-like run with its periods scaled by 1 + `step` from row
/// `at` on (the counts unchanged).
fn with_period_step(seed: u64, at: usize, step: f64) -> Run {
    let mut run = run_of(&spec(seed));
    for p in run.period_s.iter_mut().skip(at) {
        *p *= 1.0 + step;
    }
    run.file_time_s = None;
    run
}

#[test]
fn small_rate_steps_are_reported() {
    for seed in [1, 2, 3, 4] {
        // 0.1 %: it moves ΔSFC1 by ~3 standard errors; reported (refused
        // or warned, it sits at the rejection threshold).
        let run = with_period_step(seed, 9000, 1e-3);
        let s = screened(&run);
        let f = findings_of(&s, RunIssue::RateChange);
        assert_eq!(f.len(), 1, "seed {seed}: {:?}", s.findings);
        assert!(
            f[0].line.unwrap().abs_diff(run.line.line(9000)) <= 2,
            "{:?}",
            f[0]
        );
        // 0.05 % and 0.01 %: a warning, the run is analysed.
        for step in [5e-4, -1e-4, 3e-5] {
            let run = with_period_step(seed, 12000, step);
            let s = screened(&run);
            let f = findings_of(&s, RunIssue::RateChange);
            assert_eq!(f.len(), 1, "seed {seed} step {step}: {:?}", s.findings);
            assert!(!f[0].fatal, "{:?}", f[0]);
            assert!(s.is_usable());
            assert!(
                f[0].line.unwrap().abs_diff(run.line.line(12000)) <= 2,
                "{:?}",
                f[0]
            );
            assert!(s.notes().iter().any(|n| n.contains("turntable rate steps")));
        }
        // Below the floor (3e-6): nothing.
        let run = with_period_step(seed, 12000, 3e-6);
        let s = screened(&run);
        assert!(
            findings_of(&s, RunIssue::RateChange).is_empty(),
            "seed {seed}"
        );
    }
}

#[test]
fn periods_or_time_stamps_in_minutes_are_refused() {
    let sim = simulate(&spec(1));
    let rows = |f: &dyn Fn(usize) -> String| -> String {
        (0..2000).map(|k| f(k) + "\n").collect::<String>()
    };
    let period_min = format!(
        "# kn = 2.1442501069\nperiod_s,count\n{}",
        rows(&|k| format!("{:.9},{}", sim.period_s[k] / 60.0, sim.count[k]))
    );
    let time_min = format!(
        "# kn = 2.1442501069\ntime_s,count\n{}",
        rows(&|k| format!("{:.9},{}", sim.time_s[k] / 60.0, sim.count[k]))
    );
    for (csv, column) in [(&period_min, "period_s"), (&time_min, "time_s")] {
        let e = read_run("min.csv", csv.as_bytes(), &Default::default()).unwrap_err();
        assert_eq!(e.kind, rlg_sfc::error::ErrorKind::Units, "{e}");
        assert_eq!(e.column.as_deref(), Some(column), "{e}");
        let text = e.to_string();
        assert!(text.contains("minutes"), "{text}");
        assert!(text.contains("14601 deg/s"), "{text}");
    }
    // Named in minutes: read as such.
    for (csv, header) in [(&period_min, "period_min"), (&time_min, "time_min")] {
        let csv = csv.replace(
            if header == "period_min" {
                "period_s"
            } else {
                "time_s"
            },
            header,
        );
        let run = read_run("min.csv", csv.as_bytes(), &Default::default()).unwrap();
        let mean = run.period_s.iter().sum::<f64>() / run.len() as f64;
        assert!((mean - 1.4794).abs() < 1e-3, "{header}: {mean}");
    }
    // A fast turntable (0.3 s, 1200 deg/s): analysed, with a warning.
    let fast = format!(
        "# kn = 2.1442501069\nperiod_s,count\n{}",
        rows(&|k| format!("{:.9},{}", sim.period_s[k] * 0.2, sim.count[k]))
    );
    let run = read_run("fast.csv", fast.as_bytes(), &Default::default()).unwrap();
    let s = screened(&run);
    let f = findings_of(&s, RunIssue::FastTurntable);
    assert_eq!(f.len(), 1, "{:?}", s.findings);
    assert!(f[0].detail.contains("1217 deg/s"), "{}", f[0].detail);
    assert!(s.is_usable());
}
