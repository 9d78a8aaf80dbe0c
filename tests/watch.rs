//! `rlg-sfc watch` on a file another process appends to in chunks, each
//! ending inside a row: every update reported, no partial row read, the
//! stop within one update of the first where the full analysis of the rows
//! so far meets the target; a file that shrinks or is replaced is a
//! restart; the updates between full analyses (the last full fit carried
//! on) against the full analysis of the same rows.

use rlg_sfc::ingest::ColumnMapping;
use rlg_sfc::plan::{predict, PlanBasis, PlanInputs, Target};
use rlg_sfc::settings::Settings;
use rlg_sfc::simulate::{simulate, SimulationSpec};
use rlg_sfc::terms::Term;
use rlg_sfc::watch::{analyse_so_far, Follower, UpdateKind, WatchState, Watcher};
use serde_json::Value;
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_rlg-sfc");

fn scratch(test: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("watch")
        .join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Starts `rlg-sfc watch` and a thread that passes on its stdout lines.
fn start(args: &[&str]) -> (Child, Receiver<String>) {
    let mut child = Command::new(BIN)
        .arg("watch")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("rlg-sfc runs");
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    (child, rx)
}

/// The byte offset after each newline of `csv`.
fn line_ends(csv: &[u8]) -> Vec<usize> {
    csv.iter()
        .enumerate()
        .filter(|(_, &b)| b == b'\n')
        .map(|(i, _)| i + 1)
        .collect()
}

fn next_json(rx: &Receiver<String>) -> Value {
    let line = rx
        .recv_timeout(Duration::from_secs(120))
        .expect("an update within 120 s");
    serde_json::from_str(&line).unwrap_or_else(|e| panic!("{line}: {e}"))
}

/// Waits for the update that holds `revolutions`; any update before it
/// holds fewer (a read that caught a chunk half-written) and is checked
/// like it.
fn update_with(rx: &Receiver<String>, revolutions: u64) -> Value {
    loop {
        let u = next_json(rx);
        let n = u["revolutions"].as_u64().expect("an update");
        assert!(
            n <= revolutions,
            "{n} revolutions reported, {revolutions} written"
        );
        if n == revolutions {
            return u;
        }
    }
}

#[test]
fn a_file_appended_in_chunks_is_followed_to_its_target() {
    let dir = scratch("chunks");
    let spec = SimulationSpec::paper_like(7);
    let csv = simulate(&spec).to_csv().into_bytes();
    // The target: the predicted σ of ΔSFC1 at 5 h of this gyro.
    let basis = PlanBasis::new(PlanInputs {
        white_angle_noise_arcsec: spec.effective_white_angle_noise_arcsec(),
        ..PlanInputs::paper_like()
    })
    .unwrap();
    let target_sd = predict(&basis, 5.0).sd[Term::Dsfc1.index()];
    let target = Target {
        term: Term::Dsfc1,
        sd: target_sd,
    };
    let until = format!("dsfc1_ppm_per_h={target_sd}");

    // Chunks of about 500 rows, each cut 7 bytes into the next row.
    let newlines: Vec<usize> = line_ends(&csv).into_iter().map(|end| end - 1).collect();
    let header_lines = 3;
    let mut cuts: Vec<usize> = (header_lines + 500..newlines.len())
        .step_by(500)
        .map(|k| newlines[k] + 8)
        .collect();
    cuts.push(csv.len());

    // Offline: the analysis of each chunk's complete rows, and the first
    // chunk whose analysis meets the target.
    let mut follower = Follower::default();
    let mut offline = Vec::new();
    let mut previous = 0;
    for &cut in &cuts {
        follower.push(&csv[previous..cut]);
        previous = cut;
        let state = analyse_so_far(
            "run.csv",
            &follower,
            &ColumnMapping::default(),
            &Settings::default(),
            &[target],
        )
        .unwrap();
        let WatchState::Analysed(u) = state else {
            panic!("analysed")
        };
        offline.push(u);
    }
    let stop = offline
        .iter()
        .position(|u| u.done)
        .expect("the target is met within the run");
    assert!(stop > 0, "the target is met only after some chunks");

    let path = dir.join("run.csv");
    let mut file = std::fs::File::create(&path).unwrap();
    let (mut child, rx) = start(&[
        path.to_str().unwrap(),
        "--interval-s",
        "0.05",
        "--json",
        "--until",
        &until,
    ]);
    // Every update the command reports, until the one that meets the
    // target (a read can catch a chunk half-written: an update of fewer
    // rows, reported like any other).
    let mut reported: Vec<Value> = Vec::new();
    let mut stopped_at = None;
    let mut previous = 0;
    'chunks: for (k, &cut) in cuts.iter().enumerate() {
        file.write_all(&csv[previous..cut]).unwrap();
        file.flush().unwrap();
        previous = cut;
        let rows = offline[k].revolutions as u64;
        loop {
            let u = next_json(&rx);
            let n = u["revolutions"].as_u64().expect("an update");
            assert!(n <= rows, "{n} revolutions reported, {rows} written");
            assert!(u["duration_s"].as_f64().unwrap() > 0.0);
            assert!(u["eta_h"].is_null() || u["eta_h"].as_f64().unwrap() >= 0.0);
            let done = u["done"].as_bool() == Some(true);
            reported.push(u);
            if done {
                stopped_at = Some(k);
                break 'chunks;
            }
            if n == rows {
                break;
            }
        }
    }
    let status = child.wait().unwrap();
    assert_eq!(
        status.code(),
        Some(0),
        "watch exits 0 at the update that meets the target"
    );
    // Within one update of the first chunk whose full analysis meets it.
    let stopped_at = stopped_at.expect("the target met");
    assert!(
        stopped_at == stop || stopped_at == stop + 1,
        "stopped at chunk {stopped_at}, the full analysis meets the target at chunk {stop}"
    );
    let last = reported.last().unwrap();
    assert_eq!(
        last["analysis"], "full",
        "a full analysis says the target is met"
    );
    assert_eq!(
        last["estimates"]["dsfc1_ppm_per_h"]["stderr"].as_f64(),
        Some(offline[stopped_at].estimates["dsfc1_ppm_per_h"].stderr),
        "the stop's numbers are those of the full analysis of the same rows"
    );

    // The same updates made offline from exactly the complete rows each
    // one reports: no partial row was read, and the command's numbers are
    // the core's to the last digit.
    let mut follower = Follower::default();
    let mut watcher = Watcher::new(
        "run.csv",
        &ColumnMapping::default(),
        &Settings::default(),
        &[target],
    );
    let mut sent = 0;
    let mut appended = 0;
    for u in &reported {
        let n = u["revolutions"].as_u64().unwrap() as usize;
        let cut = newlines[header_lines + n - 1] + 1;
        follower.push(&csv[sent..cut]);
        sent = cut;
        let WatchState::Analysed(mine) = watcher.update(&follower).unwrap() else {
            panic!("analysed")
        };
        assert_eq!(
            &serde_json::to_value(&mine).unwrap(),
            u,
            "the update at {n} revolutions"
        );
        appended += (u["analysis"] == "appended") as usize;
    }
    assert!(appended > 0, "some updates carry the last full fit on");
}

#[test]
fn a_file_that_shrinks_or_is_replaced_is_a_restart() {
    let dir = scratch("restart");
    let csv = simulate(&SimulationSpec {
        revolutions: 400,
        ..SimulationSpec::paper_like(3)
    })
    .to_csv();
    let lines: Vec<&str> = csv.lines().collect();
    let rows = |n: usize| lines[..3 + n].join("\n") + "\n";
    let path = dir.join("run.csv");
    std::fs::write(&path, rows(300)).unwrap();
    let (mut child, rx) = start(&[path.to_str().unwrap(), "--interval-s", "0.05", "--json"]);
    assert_eq!(update_with(&rx, 300)["revolutions"], 300);
    // Shrunk: the station started the file again.
    std::fs::write(&path, rows(100)).unwrap();
    let restart = next_json(&rx);
    assert_eq!(restart["restart"], "the file shrank", "{restart}");
    assert_eq!(update_with(&rx, 100)["revolutions"], 100);
    // Replaced by another file of the same name (and a longer one).
    let other = dir.join("run.csv.new");
    std::fs::write(&other, rows(200)).unwrap();
    std::fs::rename(&other, &path).unwrap();
    let restart = next_json(&rx);
    assert_eq!(restart["restart"], "the file was replaced", "{restart}");
    assert_eq!(update_with(&rx, 200)["revolutions"], 200);
    let _ = child.kill();
    let _ = child.wait();
    // Without targets met, --max-updates stops it with exit 3.
    let (mut child, rx) = start(&[
        path.to_str().unwrap(),
        "--interval-s",
        "0.05",
        "--json",
        "--max-updates",
        "1",
        "--until",
        "dsfc1_ppm_per_h=1e-9",
    ]);
    assert_eq!(update_with(&rx, 200)["done"], false);
    assert_eq!(child.wait().unwrap().code(), Some(3));
}

/// A prefix of a simulated run is the shorter run of the same seed, as the
/// stopping study assumes.
#[test]
fn a_shorter_simulated_run_is_the_prefix_of_a_longer_one() {
    let long = simulate(&SimulationSpec {
        revolutions: 3000,
        ..SimulationSpec::paper_like(9)
    });
    let short = simulate(&SimulationSpec {
        revolutions: 1200,
        ..SimulationSpec::paper_like(9)
    });
    let long_csv = long.to_csv();
    let short_csv = short.to_csv();
    let rows = |csv: &str| {
        csv.lines()
            .skip(3)
            .take(1200)
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    assert_eq!(rows(&long_csv), rows(&short_csv));
}

/// Optional stopping: the coverage of the ML intervals at the first update
/// that meets a ΔSFC1 target, beside a fixed duration. Slow (200 watched
/// runs, about 4 CPU-minutes); run by hand:
/// `cargo test --profile test-release --test watch -- --ignored --nocapture`.
#[test]
#[ignore]
fn coverage_at_the_stop() {
    use rlg_sfc::watch::stopping_study;
    let spec = SimulationSpec {
        arw_deg_per_sqrt_h: 0.0015,
        alpha_per_s: 1e-3,
        dsfc2_ppm: -0.2,
        revolutions: (12.0 * 3600.0 / SimulationSpec::paper_like(0).period_s) as usize,
        ..SimulationSpec::paper_like(0)
    };
    let basis = PlanBasis::new(PlanInputs {
        white_angle_noise_arcsec: spec.effective_white_angle_noise_arcsec(),
        arw_deg_per_sqrt_h: spec.arw_deg_per_sqrt_h,
        alpha_per_s: spec.alpha_per_s,
        dsfc2_ppm: spec.dsfc2_ppm,
        ..PlanInputs::paper_like()
    })
    .unwrap();
    let target = Target {
        term: Term::Dsfc1,
        sd: predict(&basis, 5.0).sd[Term::Dsfc1.index()],
    };
    let update = (0.25 * 3600.0 / spec.period_s) as usize;
    let runs = 200;
    let (a, b) = std::thread::scope(|scope| {
        let h = scope.spawn(|| stopping_study(&spec, &[target], update, runs / 2, 50_000));
        (
            stopping_study(&spec, &[target], update, runs / 2, 60_000),
            h.join().unwrap(),
        )
    });
    let stopped = a.stopped + b.stopped;
    let fixed = a.fixed_runs + b.fixed_runs;
    let mean_stop_h =
        (a.mean_stop_h * a.stopped as f64 + b.mean_stop_h * b.stopped as f64) / stopped as f64;
    eprintln!("{stopped} of {runs} runs stopped, mean stop {mean_stop_h:.2} h");
    for (k, name) in ["α", "ΔSFC1", "ΔSFC2"].iter().enumerate() {
        let at_stop = (a.covered_at_stop[k] + b.covered_at_stop[k]) as f64 / stopped as f64;
        let at_fixed = (a.covered_fixed[k] + b.covered_fixed[k]) as f64 / fixed as f64;
        eprintln!(
            "{name}: coverage at the stop {:.1}%, at a fixed duration {:.1}%",
            100.0 * at_stop,
            100.0 * at_fixed
        );
        assert!(at_stop >= 0.9, "{name}: {at_stop}");
    }
}

/// `plan` and `watch` never write over what they read: a figure or
/// standard output onto the basis run, standard output into the watched file.
#[test]
fn plan_and_watch_never_write_over_their_input() {
    let dir = scratch("outputs");
    let run = dir.join("run.csv");
    let csv = simulate(&SimulationSpec {
        revolutions: 400,
        ..SimulationSpec::paper_like(4)
    })
    .to_csv();
    std::fs::write(&run, &csv).unwrap();
    let out = Command::new(BIN)
        .args([
            "plan",
            "--from",
            run.to_str().unwrap(),
            "--svg",
            run.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--svg"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for args in [
        vec!["plan", "--from", run.to_str().unwrap()],
        vec!["watch", run.to_str().unwrap()],
    ] {
        let file = std::fs::OpenOptions::new().append(true).open(&run).unwrap();
        let status = Command::new(BIN)
            .args(&args)
            .stdout(file)
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert_eq!(status.code(), Some(1), "{args:?}");
    }
    assert_eq!(
        std::fs::read_to_string(&run).unwrap(),
        csv,
        "the run is as it was"
    );
}

/// The updates between full analyses against the full analysis of the
/// same rows, on simulated paper-like runs handed over 300 rows at a time
/// (bench/watch_cost.rs `--check` measures the same at 41 rows an update:
/// docs/CLI.md, Watch). Wherever the full analysis finds α identifiable,
/// each carried estimate is within 0.1 standard errors of the full
/// analysis's and its standard error within 15%; in the run's second half
/// within 0.05 and 5% (measured: 0.001 and 1.1%). The full analysis's own
/// change from one update to the next is up to 0.7 standard errors and 17%
/// there. The stop is within one update of the full analysis's.
#[test]
fn carried_updates_follow_the_full_analysis() {
    for seed in [11, 23] {
        let spec = SimulationSpec::paper_like(seed);
        let csv = simulate(&spec).to_csv().into_bytes();
        let worst = watch_beside_full(&csv, seed);
        eprintln!(
            "seed {seed}: {} carried updates compared; at most {:.4} standard errors from the full analysis and standard errors within {:.4} (second half {:.4}, {:.4})",
            worst.compared, worst.z[0], worst.ratio[0], worst.z[1], worst.ratio[1]
        );
        assert!(
            worst.compared >= 10,
            "seed {seed}: {} compared",
            worst.compared
        );
        assert!(
            worst.z[0] <= 0.1 && worst.ratio[0] <= 0.15,
            "seed {seed}: {worst:?}"
        );
        assert!(
            worst.z[1] <= 0.05 && worst.ratio[1] <= 0.05,
            "seed {seed}: {worst:?}"
        );
    }
}

/// The largest differences of carried updates from the full analysis: over
/// the updates where it finds α identifiable, and over those in the run's
/// second half.
#[derive(Debug, Default)]
struct Worst {
    compared: usize,
    z: [f64; 2],
    ratio: [f64; 2],
}

/// Watches `csv` 300 rows at a time beside the full analysis of each
/// update, checks the full updates and the stop, and measures the carried
/// ones.
fn watch_beside_full(csv: &[u8], seed: u64) -> Worst {
    let ends = line_ends(csv);
    let header_lines = 3;
    let (mapping, settings) = (ColumnMapping::default(), Settings::default());
    let mut whole = Follower::default();
    whole.push(csv);
    let WatchState::Analysed(whole) =
        analyse_so_far("run.csv", &whole, &mapping, &settings, &[]).unwrap()
    else {
        panic!("analysed")
    };
    // A target the run meets late: its own ΔSFC1 standard error, 5% wider.
    let target = Target {
        term: Term::Dsfc1,
        sd: 1.05 * whole.estimates["dsfc1_ppm_per_h"].stderr,
    };
    let mut watcher = Watcher::new("run.csv", &mapping, &settings, &[target]);
    let mut follower = Follower::default();
    let (mut sent, mut carried, mut worst) = (0, 0, Worst::default());
    let (mut watched_stop, mut full_stop) = (None, None);
    let rows = ends.len() - header_lines;
    for (update, n) in (300..=rows).step_by(300).enumerate() {
        let cut = ends[header_lines + n - 1];
        follower.push(&csv[sent..cut]);
        sent = cut;
        let WatchState::Analysed(u) = watcher.update(&follower).unwrap() else {
            panic!("analysed")
        };
        let WatchState::Analysed(f) =
            analyse_so_far("run.csv", &follower, &mapping, &settings, &[target]).unwrap()
        else {
            panic!("analysed")
        };
        assert_eq!(u.revolutions, f.revolutions);
        if f.done && full_stop.is_none() {
            full_stop = Some(update);
        }
        if u.done && watched_stop.is_none() {
            watched_stop = Some(update);
        }
        if u.analysis == UpdateKind::Full {
            assert_eq!(u, f, "a full update is the full analysis");
            continue;
        }
        carried += 1;
        if !f.alpha_identifiable {
            continue;
        }
        worst.compared += 1;
        for (key, e) in &u.estimates {
            let full = &f.estimates[key];
            let z = (e.value - full.value).abs() / full.stderr;
            let ratio = (e.stderr / full.stderr - 1.0).abs();
            for half in 0..=usize::from(2 * n >= rows) {
                worst.z[half] = worst.z[half].max(z);
                worst.ratio[half] = worst.ratio[half].max(ratio);
            }
            assert!(e.ci95[0] <= e.value && e.value <= e.ci95[1], "{key} at {n}");
        }
    }
    assert!(carried >= 20, "seed {seed}: {carried} carried updates");
    let (w, f) = (watched_stop.expect("stopped"), full_stop.expect("met"));
    assert!(
        w == f || w == f + 1,
        "seed {seed}: stopped at update {w}, the full analysis meets the target at {f}"
    );
    worst
}

/// At its own rung the carried fit is the full fit: built from a full
/// analysis's rows, its Gauss–Newton step of α is under 1% of α's
/// standard error (the full fit's α is its optimum to that tolerance), its
/// b1, b2 and b3 are within 1% of a standard error of the full fit's, the
/// variances within 1% and σ_φ the same.
#[test]
fn the_carried_fit_at_its_rung_is_the_full_fit() {
    use rlg_sfc::ml::HeldFit;
    for (seed, n) in [(11, 6000), (12, 12_000)] {
        let mut spec = SimulationSpec::paper_like(seed);
        spec.revolutions = n;
        let run = simulate(&spec).to_run("r.csv");
        let a = rlg_sfc::pipeline::analyze_run_owned(run, &Settings::default()).unwrap();
        let ml = a.ml.as_ref().expect("an ML estimate");
        let t0 = a.time_s[0] - a.period_s[0];
        let mut held = HeldFit::new(&ml.fit, t0, a.duration_s() - t0, a.mean_rate_deg_h).unwrap();
        for (&p, &r) in a.period_s.iter().zip(&a.rate_deg_h) {
            held.push_fitted(p, r);
        }
        let (fit, step_se) = held.fit(&ml.fit).unwrap();
        assert!(
            step_se < 0.01,
            "seed {seed}: α's step {step_se} standard errors"
        );
        let (c0, c1) = (ml.fit.covariance.unwrap(), fit.covariance.unwrap());
        let values = [
            (ml.fit.b1_arcsec_per_s, fit.b1_arcsec_per_s),
            (ml.fit.b2_arcsec_per_s2, fit.b2_arcsec_per_s2),
            (ml.fit.b3_arcsec, fit.b3_arcsec),
        ];
        for (k, (full, carried)) in values.into_iter().enumerate() {
            let z = (full - carried).abs() / c0[k][k].sqrt();
            assert!(z < 0.01, "seed {seed}: term {k} {z} standard errors apart");
            assert!(
                (c1[k][k] / c0[k][k] - 1.0).abs() < 1e-2,
                "seed {seed}: variance {k}"
            );
        }
        assert!(
            (c1[3][3] / c0[3][3] - 1.0).abs() < 1e-2,
            "seed {seed}: α's variance"
        );
        assert_eq!(held.revolutions(), a.revolutions());
        assert!((fit.sigma_phi_arcsec / ml.fit.sigma_phi_arcsec - 1.0).abs() < 1e-9);
    }
}

/// A refit of a grown run from the fit of its first 80% of revolutions
/// (`ml::refit_ml_of_rates`, no coarse search) finds the optimum the first
/// fit of every revolution finds by its global search: α and b1–b3 within
/// 0.002 of a standard error, the standard errors within 0.1%, and,
/// though the first fit's profiles re-maximise ρ where the refit's hold it
/// at ρ̂, the intervals' ends of α and b2 within 0.5% of their width
/// (measured: 8e-4, 2e-4, 7e-4); the likelihood-ratio tests the shorter
/// fit's.
#[test]
fn a_refit_from_a_shorter_fit_is_the_first_fit_of_the_grown_run() {
    use rlg_sfc::fit::TimeConstantRange;
    use rlg_sfc::ml::{fit_ml_of_rates, refit_ml_of_rates, MlFit, RefitSearch};
    use rlg_sfc::series::{cumulative_time_s, mean_rate_deg_h};
    let fit_of = |period: &[f64], rate: &[f64], previous: Option<&MlFit>| {
        let time = cumulative_time_s(period);
        let range = TimeConstantRange::for_run(
            rlg_sfc::stats::median_of_mapped(period, |v| v),
            *time.last().unwrap(),
        );
        let tau = (range.shortest_s, range.longest_s);
        let mean = mean_rate_deg_h(rate, period);
        match previous {
            None => fit_ml_of_rates(&time, period, rate, mean, tau),
            Some(p) => {
                refit_ml_of_rates(&time, period, rate, mean, tau, p, RefitSearch::FromPrevious)
            }
        }
        .unwrap()
    };
    for (seed, n) in [(31, 12_000), (32, 19_615)] {
        let mut spec = SimulationSpec::paper_like(seed);
        spec.revolutions = n;
        let run = simulate(&spec).to_run("r.csv");
        let a = rlg_sfc::pipeline::analyze_run_owned(run, &Settings::default()).unwrap();
        let (period, rate) = (&a.period_s, &a.rate_deg_h);
        let m = n * 4 / 5;
        let shorter = fit_of(&period[..m], &rate[..m], None);
        let first = fit_of(period, rate, None);
        let refit = fit_of(period, rate, Some(&shorter));
        assert!(refit.full_passes < first.full_passes / 2 && refit.coarse_passes == 0);
        let (se, se_refit) = (first.stderr().unwrap(), refit.stderr().unwrap());
        let pairs = [
            (first.b1_arcsec_per_s, refit.b1_arcsec_per_s),
            (first.b2_arcsec_per_s2, refit.b2_arcsec_per_s2),
            (first.b3_arcsec, refit.b3_arcsec),
            (first.alpha_per_s, refit.alpha_per_s),
        ];
        let mut worst = [0.0f64; 3];
        for (k, (x, y)) in pairs.into_iter().enumerate() {
            let z = (x - y).abs() / se[k];
            worst[0] = worst[0].max(z);
            worst[1] = worst[1].max((se_refit[k] / se[k] - 1.0).abs());
            assert!(
                z < 2e-3,
                "seed {seed}: parameter {k} {z} standard errors apart"
            );
            let r = (se_refit[k] / se[k] - 1.0).abs();
            assert!(
                r < 1e-3,
                "seed {seed}: parameter {k}'s standard error {r} apart"
            );
        }
        let (ci, ci_refit) = (first.alpha_ci95_per_s, refit.alpha_ci95_per_s);
        let width = ci.upper.unwrap() - ci.lower.unwrap();
        for (end, end_refit) in [(ci.lower, ci_refit.lower), (ci.upper, ci_refit.upper)] {
            let off = (end.unwrap() - end_refit.unwrap()).abs() / width;
            worst[2] = worst[2].max(off);
            assert!(
                off < 5e-3,
                "seed {seed}: α's interval end {off} of its width apart"
            );
        }
        let b2 = first.linear_ci95.b2_arcsec_per_s2.unwrap();
        let b2_refit = refit.linear_ci95.b2_arcsec_per_s2.unwrap();
        for j in 0..2 {
            let off = (b2[j] - b2_refit[j]).abs() / (b2[1] - b2[0]);
            worst[2] = worst[2].max(off);
            assert!(
                off < 5e-3,
                "seed {seed}: b2's interval end {off} of its width apart"
            );
        }
        assert_eq!(refit.lr_exponential, shorter.lr_exponential);
        eprintln!(
            "seed {seed}: refit {} passes against {} + {} coarse; at most {:.1e} standard errors, standard errors {:.1e}, interval ends {:.1e} of the width apart",
            refit.full_passes, first.full_passes, first.coarse_passes, worst[0], worst[1], worst[2]
        );
    }
}

/// A file of time stamps (each revolution's period the difference of two
/// rows) is followed row for row: every update, full, refitted or carried,
/// holds the revolutions and duration of the full analysis of the same
/// rows, and where that finds α identifiable its ΔSFC1 is within 0.1
/// standard errors of it.
#[test]
fn a_file_of_time_stamps_is_followed_row_for_row() {
    // A simulated paper-like run written as time stamps and counts, its
    // first row the time origin.
    let mut spec = SimulationSpec::paper_like(41);
    spec.revolutions = 12_000;
    let sim = simulate(&spec);
    let origin_s = 1000.0;
    let mut text = format!(
        "# kn = {}\ntime_s,count\n{origin_s:.7},{}\n",
        spec.kn_pulse_per_arcsec, sim.count[0]
    );
    for (t, c) in sim.time_s.iter().zip(&sim.count) {
        text.push_str(&format!("{:.7},{c}\n", origin_s + t));
    }
    let (kinds, compared) = follow_row_for_row(&text.into_bytes(), 600);
    eprintln!("time stamps and counts: update kinds {kinds:?}; {compared} compared");
    for kind in ["Appended", "Full", "Refitted"] {
        assert!(kinds.contains(kind), "{kinds:?}");
    }
    assert!(compared >= 10, "{compared} compared");
    // Time stamps and rates without a header (the first row a revolution
    // of its own).
    let rates = std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/time_rate/input.csv"),
    )
    .unwrap();
    let (kinds, _) = follow_row_for_row(&rates, 1000);
    eprintln!("time stamps and rates: update kinds {kinds:?}");
    assert!(kinds.contains("Appended"), "{kinds:?}");
}

/// Hands `csv` to a watcher `first` rows, then 300 at a time, checks each
/// update against the full analysis of the same rows (see
/// [`a_file_of_time_stamps_is_followed_row_for_row`]), and returns the
/// kinds of update made and how many were compared where α is identifiable.
fn follow_row_for_row(csv: &[u8], first: usize) -> (std::collections::BTreeSet<String>, usize) {
    let ends = line_ends(csv);
    let (mapping, settings) = (ColumnMapping::default(), Settings::default());
    let mut watcher = Watcher::new("run.csv", &mapping, &settings, &[]);
    let mut follower = Follower::default();
    let (mut sent, mut kinds, mut compared) = (0, std::collections::BTreeSet::new(), 0);
    for rows in (first..ends.len()).step_by(300) {
        let cut = ends[rows];
        follower.push(&csv[sent..cut]);
        sent = cut;
        let WatchState::Analysed(u) = watcher.update(&follower).unwrap() else {
            panic!("analysed at {rows} rows")
        };
        let WatchState::Analysed(f) =
            analyse_so_far("run.csv", &follower, &mapping, &settings, &[]).unwrap()
        else {
            panic!("analysed")
        };
        kinds.insert(format!("{:?}", u.analysis));
        assert_eq!(
            u.revolutions, f.revolutions,
            "at {rows} rows ({:?})",
            u.analysis
        );
        assert!(
            (u.duration_s - f.duration_s).abs() < 1e-9 * f.duration_s,
            "at {rows} rows ({:?}): {} s against {} s",
            u.analysis,
            u.duration_s,
            f.duration_s
        );
        if !f.alpha_identifiable {
            continue;
        }
        compared += 1;
        let (e, full) = (
            &u.estimates["dsfc1_ppm_per_h"],
            &f.estimates["dsfc1_ppm_per_h"],
        );
        assert!(
            (e.value - full.value).abs() <= 0.1 * full.stderr,
            "at {rows} rows ({:?}): ΔSFC1 {} against {} ± {}",
            u.analysis,
            e.value,
            full.value,
            full.stderr
        );
    }
    (kinds, compared)
}
