//! The ML profile intervals (α, b1, b2, α·b3) and passes of each run of the
//! coverage study's design, one line a run, to compare two builds:
//! `cargo run --release --example ml_intervals -- [RUNS]`.
use rlg_sfc::pipeline::analyze_run_owned;
use rlg_sfc::settings::Settings;
use rlg_sfc::simulate::simulate;
use rlg_sfc::validation::study_specs;
fn main() {
    let runs: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(81);
    let mut specs = study_specs(runs, 5000);
    // the long-time-constant and high-ARW runs of the tests too, and one above 50k
    for seed in 0..6u64 {
        let mut s = rlg_sfc::simulate::SimulationSpec::paper_like(900 + seed);
        s.alpha_per_s = 1.0 / 8000.0;
        specs.push(s);
    }
    let t0 = std::time::Instant::now();
    let mut passes = 0;
    for spec in &specs {
        let run = simulate(spec).to_run("mc.csv");
        let a = analyze_run_owned(run, &Settings::default()).unwrap();
        let Some(ml) = a.ml.as_ref() else {
            println!("none");
            continue;
        };
        let f = &ml.fit;
        passes += f.full_passes;
        let l = &f.linear_ci95;
        let g = |o: Option<[f64; 2]>| {
            o.map_or("none none".to_string(), |v| {
                format!("{:.17e} {:.17e}", v[0], v[1])
            })
        };
        let h = |o: Option<f64>| o.map_or("none".to_string(), |v| format!("{:.17e}", v));
        println!(
            "{} {} {} {} {} {} {} {}",
            spec.seed,
            spec.revolutions,
            h(f.alpha_ci95_per_s.lower),
            h(f.alpha_ci95_per_s.upper),
            g(l.b1_arcsec_per_s),
            g(l.b2_arcsec_per_s2),
            g(l.alpha_b3_arcsec_per_s),
            f.full_passes
        );
    }
    eprintln!(
        "{} runs, {:.2} s, {} full passes",
        specs.len(),
        t0.elapsed().as_secs_f64(),
        passes
    );
}
