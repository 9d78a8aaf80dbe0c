//! Times each stage of the pipeline on one file: `cargo run --release --example stage_times -- FILE`.
//! One line a stage, `label  N ms` (bench/run_bench.mjs reads them, for the
//! working tree and for the baseline build, into its per-stage table).
use rlg_sfc::analysis::analyze;
use rlg_sfc::fit::{fit_exp_poly, Terms, TimeConstantRange};
use rlg_sfc::ingest::{read_run, ColumnMapping};
use rlg_sfc::screening::{screen, ScreenOptions};
use rlg_sfc::settings::Settings;
use std::time::Instant;

fn main() {
    let path = std::env::args().nth(1).expect("a file");
    let t = Instant::now();
    let bytes = std::fs::read(&path).expect("readable");
    println!("read file      {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let run = read_run(&path, &bytes, &ColumnMapping::default()).expect("parsed");
    println!("parse          {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let s = screen(&run, run.kn_from_file, &ScreenOptions::default());
    println!("screen         {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let a = analyze(&s.run, &Settings::default()).expect("analysed");
    println!("analyze (all)  {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let range = TimeConstantRange::for_run(1.48, a.duration_s());
    let theta = a.theta_arcsec();
    let t = Instant::now();
    let _ = fit_exp_poly(&a.time_s, &theta, Terms::Four, range);
    println!("  fit4         {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let _ = fit_exp_poly(&a.time_s, &theta, Terms::Three, range);
    println!("  fit3         {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let r: Vec<f64> = a
        .time_s
        .iter()
        .zip(&theta)
        .map(|(&t, &y)| y - a.fit4.model.value_arcsec(t))
        .collect();
    let noise = rlg_sfc::uncertainty::estimate_noise(&r, &a.period_s);
    println!("  noise        {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let _ = rlg_sfc::uncertainty::parameter_covariance(&a.fit4, &a.time_s, &a.period_s, &noise);
    println!("  covariance   {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let _ = rlg_sfc::allan::allan_curve(&a.rate_deg_h, 1.48);
    println!("  allan (one)  {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let _ = rlg_sfc::ml::fit_ml_of_rates(
        &a.time_s,
        &a.period_s,
        &a.rate_deg_h,
        a.mean_rate_deg_h,
        (range.shortest_s, range.longest_s),
    );
    println!("  ml           {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let rep = rlg_sfc::report::RunReport::from(&a);
    let _ = rlg_sfc::report::Report::new(vec![rep], vec![]).to_json();
    println!("report+json    {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    let theme = rlg_sfc::plot::Theme::light(1.0);
    for figure in rlg_sfc::plot::Figure::of_run(&a) {
        let _ = rlg_sfc::plot::figure_svg(figure, &a, 720, 430, &theme);
    }
    println!("figures (SVG)  {:>8.1} ms", t.elapsed().as_secs_f64() * 1e3);
}
