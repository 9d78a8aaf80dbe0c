//! What watching a run costs beside analysing it once:
//! `cargo run --release --example watch_cost -- [REVOLUTIONS] [UPDATE_S]`
//! (defaults: the paper-like run of 19 615 revolutions, 8.06 h, updated
//! every 60 s of its time). The run's CSV is handed over in chunks of
//! `UPDATE_S` of rows, each cut in the middle of a line, and every update
//! is what `rlg-sfc watch` makes of it ([`analyse_so_far`]); its CPU time is
//! split into the analysis of the rows so far and the time-to-target
//! prediction.
use rlg_sfc::ingest::ColumnMapping;
use rlg_sfc::pipeline::analyze_file;
use rlg_sfc::plan::Target;
use rlg_sfc::settings::Settings;
use rlg_sfc::simulate::{simulate, SimulationSpec};
use rlg_sfc::watch::{update_of, Follower};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let revolutions: usize = args
        .next()
        .map_or(19_615, |v| v.parse().expect("revolutions"));
    let update_s: f64 = args.next().map_or(60.0, |v| v.parse().expect("seconds"));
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
    let (mut analysis_s, mut predict_s, mut updates, mut done_at) = (0.0, 0.0, 0, None);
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
        let analysed = analyze_file("run.csv", follower.text(), &mapping, &settings);
        analysis_s += t.elapsed().as_secs_f64();
        let Ok(a) = analysed else { continue };
        let t = Instant::now();
        let update = update_of(&a, &targets);
        predict_s += t.elapsed().as_secs_f64();
        updates += 1;
        if done_at.is_none() && update.as_ref().is_some_and(|u| u.done) {
            done_at = Some(a.duration_s() / 3600.0);
        }
    }
    let watch_s = analysis_s + predict_s;
    println!("run: {revolutions} revolutions, {:.2} h, an update every {update_s} s ({rows_per_update} rows): {updates} updates", revolutions as f64 * spec.period_s / 3600.0);
    println!("target {target_text} met at {done_at:?} h");
    println!("analysing the whole run once     {:>9.3} s", once_s);
    println!("  its time-to-target prediction  {:>9.3} s", predict_once_s);
    println!("watching it: analyses            {:>9.3} s", analysis_s);
    println!("             predictions         {:>9.3} s", predict_s);
    println!("             in all              {:>9.3} s  ({:.0}× one analysis; {:.3}% of one core over the run's {:.2} h)",
        watch_s,
        watch_s / once_s,
        100.0 * watch_s / (revolutions as f64 * spec.period_s),
        revolutions as f64 * spec.period_s / 3600.0);
}
