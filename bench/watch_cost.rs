//! What watching a run costs beside analysing it once:
//! `cargo run --release --example watch_cost -- [REVOLUTIONS] [UPDATE_S] [--check]`
//! (defaults: the paper-like run of 19 615 revolutions, 8.06 h, updated
//! every 60 s of its time). The run's CSV is handed over in chunks of
//! `UPDATE_S` of rows, each cut in the middle of a line, and every update
//! is what `rlg-sfc watch` makes of it ([`Watcher`]), timed up to the
//! update that meets the target. `--check` also analyses every update in
//! full ([`analyse_so_far`]) and compares the carried updates with it.
use rlg_sfc::ingest::ColumnMapping;
use rlg_sfc::pipeline::analyze_file;
use rlg_sfc::plan::Target;
use rlg_sfc::settings::Settings;
use rlg_sfc::simulate::{simulate, SimulationSpec};
use rlg_sfc::watch::{
    analyse_so_far, update_of, Follower, UpdateKind, WatchState, WatchUpdate, Watcher,
};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1).filter(|a| a != "--check");
    let revolutions: usize = args
        .next()
        .map_or(19_615, |v| v.parse().expect("revolutions"));
    let update_s: f64 = args.next().map_or(60.0, |v| v.parse().expect("seconds"));
    let check = std::env::args().any(|a| a == "--check");
    let mut spec = SimulationSpec::paper_like(1);
    spec.revolutions = revolutions;
    let csv = simulate(&spec).to_csv().into_bytes();
    let settings = Settings::default();
    let mapping = ColumnMapping::default();
    let t = Instant::now();
    let whole = analyze_file("run.csv", &csv, &mapping, &settings).expect("analysed");
    let once_s = t.elapsed().as_secs_f64();
    // A target the run meets near its end (its own ΔSFC1 standard error,
    // 2% wider), so that every update predicts the time to it.
    let sd = update_of(&whole, &[]).expect("an estimate").estimates["dsfc1_ppm_per_h"].stderr;
    let target_text = format!("dsfc1_ppm_per_h={}", 1.02 * sd);
    let targets = [Target::parse(&target_text).expect("a target")];
    let t = Instant::now();
    let _ = update_of(&whole, &targets);
    let predict_once_s = t.elapsed().as_secs_f64();

    let rows_per_update = ((update_s / spec.period_s).round() as usize).max(1);
    let line_ends: Vec<usize> = csv
        .iter()
        .enumerate()
        .filter(|(_, &b)| b == b'\n')
        .map(|(i, _)| i + 1)
        .collect();
    let mut follower = Follower::default();
    let mut watcher = Watcher::new("run.csv", &mapping, &settings, &targets);
    let (mut watch_s, mut updates, mut done_at) = (0.0, 0, None);
    let (mut full_done_at, mut worst, mut late) = (None, Worst::default(), Worst::default());
    let mut previous_full: Option<WatchUpdate> = None;
    let mut every_update_in_full_s = 0.0;
    let (mut full_updates_s, mut refit_updates_s, mut appended_updates_s) = (0.0, 0.0, 0.0);
    let mut jumps = Worst::default();
    let mut sent = 0;
    let mut k = rows_per_update;
    while sent < csv.len() {
        // Up to the middle of the line after the k-th: a partial line held back.
        let cut = line_ends
            .get(k)
            .map_or(csv.len(), |&end| (end - 3).max(sent));
        follower.push(&csv[sent..cut]);
        sent = cut;
        k += rows_per_update;
        if !follower.has_new_lines() {
            continue;
        }
        follower.mark_updated();
        let t = Instant::now();
        let state = watcher.update(&follower);
        let update_s = t.elapsed().as_secs_f64();
        watch_s += update_s;
        let Ok(WatchState::Analysed(u)) = state else {
            continue;
        };
        match u.analysis {
            UpdateKind::Full => {
                full_updates_s += update_s;
                if std::env::var_os("WATCH_FULL").is_some() {
                    eprintln!("full at {} rows: {:.3} s", u.revolutions, update_s);
                }
            }
            UpdateKind::Refitted => {
                refit_updates_s += update_s;
                if std::env::var_os("WATCH_FULL").is_some() {
                    eprintln!("refit at {} rows: {:.4} s", u.revolutions, update_s);
                }
            }
            UpdateKind::Appended => {
                appended_updates_s += update_s;
                if std::env::var_os("WATCH_FULL").is_some() && update_s > 1e-3 {
                    eprintln!("appended at {} rows: {:.4} s", u.revolutions, update_s);
                }
            }
        }
        updates += 1;
        if check {
            let t = Instant::now();
            let full = analyse_so_far("run.csv", &follower, &mapping, &settings, &targets);
            every_update_in_full_s += t.elapsed().as_secs_f64();
            if let Ok(WatchState::Analysed(f)) = full {
                worst.compare(&u, &f);
                if 2 * u.revolutions >= revolutions {
                    late.compare(&u, &f);
                    // The full analysis's own change from one update to the next.
                    if let Some(p) = &previous_full {
                        let mut as_appended = p.clone();
                        as_appended.analysis = UpdateKind::Appended;
                        jumps.compare(&as_appended, &f);
                    }
                }
                previous_full = Some((*f).clone());
                if std::env::var("WATCH_SHOW")
                    .ok()
                    .and_then(|v| v.parse::<usize>().ok())
                    == Some(u.revolutions)
                {
                    eprintln!("appended/full: {u:#?}\n{f:#?}");
                }
                if full_done_at.is_none() && f.done {
                    full_done_at = Some(updates);
                }
            }
        }
        if u.done && done_at.is_none() {
            done_at = Some((updates, u.duration_s / 3600.0));
        }
        if done_at.is_some() && (!check || full_done_at.is_some()) {
            break;
        }
    }
    let hours = revolutions as f64 * spec.period_s / 3600.0;
    println!("run: {revolutions} revolutions, {hours:.2} h, an update every {update_s} s ({rows_per_update} rows): {updates} updates to the stop");
    println!("target {target_text} met at update and hour {done_at:?}");
    println!("analysing the whole run once     {:>9.3} s", once_s);
    println!("  its time-to-target prediction  {:>9.3} s", predict_once_s);
    println!(
        "watching it to the stop          {:>9.3} s  ({:.1}× one analysis; {} full analyses, {} refits, {} appended updates)",
        watch_s,
        watch_s / once_s,
        watcher.full_analyses,
        watcher.refits,
        watcher.appended_updates
    );
    println!("  in its full updates            {full_updates_s:>9.3} s");
    println!("  in its refits                  {refit_updates_s:>9.3} s");
    println!("  in its appended updates        {appended_updates_s:>9.3} s");
    if check {
        println!(
            "the full analysis at every update first meets the target at update {full_done_at:?}; analysing every update in full to there took {every_update_in_full_s:.3} s"
        );
        println!("appended updates against the full analysis of the same rows, where it finds α identifiable:");
        worst.print("all");
        late.print("in the run's second half");
        println!("the full analysis of one update against that of the update before it, in the run's second half:");
        jumps.print("consecutive full analyses");
    }
}

/// The largest differences of appended updates from full analyses, per
/// term, over the updates whose full analysis finds α identifiable (before
/// that the terms that need α are not estimates to compare).
#[derive(Default)]
struct Worst {
    per_term: std::collections::BTreeMap<&'static str, [f64; 6]>,
    compared: usize,
}

impl Worst {
    fn compare(&mut self, u: &WatchUpdate, full: &WatchUpdate) {
        if u.analysis == UpdateKind::Full || !full.alpha_identifiable {
            return;
        }
        self.compared += 1;
        for (key, e) in &u.estimates {
            let f = &full.estimates[key];
            let w = self.per_term.entry(key).or_default();
            let d = [
                (e.value - f.value).abs() / f.stderr,
                (e.stderr / f.stderr - 1.0).abs(),
                (0..2)
                    .map(|j| (e.ci95[j] - f.ci95[j]).abs() / f.stderr)
                    .fold(0.0, f64::max),
            ];
            for j in 0..3 {
                if d[j] > w[j] {
                    w[j] = d[j];
                    w[3 + j] = u.revolutions as f64;
                }
            }
        }
    }

    fn print(&self, what: &str) {
        println!("  {what}: {} updates", self.compared);
        println!("  term                 |Δvalue|/stderr  |stderr ratio − 1|  |Δ ci95 end|/stderr");
        for (key, w) in &self.per_term {
            println!(
                "  {key:<20} {:>15.3} {:>18.4} {:>20.3}   (at {} {} {} revolutions)",
                w[0], w[1], w[2], w[3], w[4], w[5]
            );
        }
    }
}
