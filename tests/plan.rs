//! `rlg-sfc plan` against simulation: the predicted σ of ΔSFC1, ΔSFC2 and
//! α (the Cramér–Rao bound through Eq. 10) against the spread of the
//! maximum-likelihood estimate over simulated runs, and runs simulated at
//! the recommended duration against their target.
//!
//! The runs are the paper-like gyro (`SimulationSpec::paper_like`: 1.48 s a
//! revolution, 0.4″ white angle noise, a 10 MHz timer) with a faster and
//! larger exponential (1/α = 1000 s, ΔSFC2 = −0.2 ppm), so that runs of
//! 3–6 h determine α (σ(α)/α ≤ 15%, where the bound describes the
//! estimate: `plan::BOUND_HOLDS_ALPHA_RELATIVE_SD`), at two angle random
//! walks and three durations, 200 seeds each. The spread
//! of 200 estimates has a relative standard error of about 1/√400 = 5%,
//! so the 15% tolerance is three of them; the estimator's efficiency on
//! such runs is 0.85–1.13 (docs/METHODS.md, "Two estimators"), a σ ratio of
//! 0.92–1.06.

use rlg_sfc::pipeline::analyze_run_owned;
use rlg_sfc::plan::{plan, predict, PlanBasis, PlanInputs, Target, PLAN_DURATIONS_H};
use rlg_sfc::settings::Settings;
use rlg_sfc::simulate::{simulate, SimulationSpec};
use rlg_sfc::terms::Term;

const RUNS: u64 = 200;

/// The basis of the simulated gyro: the values the simulation uses, the
/// white angle noise with the counter's quantisation.
fn basis_of(spec: &SimulationSpec) -> PlanBasis {
    PlanBasis::new(PlanInputs {
        source: "given".to_string(),
        rate_deg_s: 360.0 / spec.period_s,
        white_angle_noise_arcsec: spec.effective_white_angle_noise_arcsec(),
        arw_deg_per_sqrt_h: spec.arw_deg_per_sqrt_h,
        alpha_per_s: spec.alpha_per_s,
        dsfc2_ppm: spec.dsfc2_ppm,
        theta_deg: 1.0,
        alpha_ci95_per_s: None,
        dsfc2_ci95_ppm: None,
        run_duration_h: None,
    })
    .expect("a valid basis")
}

/// The RMS error of the ML estimates of [α, ΔSFC1, ΔSFC2] over `RUNS`
/// seeds of `spec` at `duration_h`, on both cores.
fn ml_spread(spec: &SimulationSpec, duration_h: f64, first_seed: u64) -> [f64; 3] {
    let revolutions = (duration_h * 3600.0 / spec.period_s).floor() as usize;
    let one = |seed: u64| -> [f64; 3] {
        let mut s = spec.clone();
        s.revolutions = revolutions;
        s.seed = seed;
        let a = analyze_run_owned(simulate(&s).to_run("plan.csv"), &Settings::default())
            .expect("a simulated run is analysed");
        let ml = a.ml.expect("the run has an ML estimate");
        [
            ml.terms.alpha_per_s - s.alpha_per_s,
            ml.terms.dsfc1_ppm_per_h - s.dsfc1_ppm_per_h,
            ml.terms.dsfc2_ppm - s.dsfc2_ppm,
        ]
    };
    let seeds: Vec<u64> = (first_seed..first_seed + RUNS).collect();
    let (left, right) = seeds.split_at(seeds.len() / 2);
    let sum = |seeds: &[u64]| {
        seeds.iter().fold([0.0; 3], |mut acc, &seed| {
            let e = one(seed);
            for k in 0..3 {
                acc[k] += e[k] * e[k];
            }
            acc
        })
    };
    let (a, b) = std::thread::scope(|scope| {
        let h = scope.spawn(|| sum(right));
        (sum(left), h.join().expect("no panic"))
    });
    [0, 1, 2].map(|k| ((a[k] + b[k]) / RUNS as f64).sqrt())
}

fn predicted(basis: &PlanBasis, duration_h: f64) -> [f64; 3] {
    let p = predict(basis, duration_h);
    [Term::Alpha, Term::Dsfc1, Term::Dsfc2].map(|t| p.sd[t.index()])
}

fn gyro(arw_deg_per_sqrt_h: f64) -> SimulationSpec {
    SimulationSpec {
        arw_deg_per_sqrt_h,
        alpha_per_s: 1e-3,
        dsfc2_ppm: -0.2,
        ..SimulationSpec::paper_like(0)
    }
}

#[test]
fn predicted_sd_matches_the_spread_of_the_ml_estimate() {
    let mut failures = Vec::new();
    for (arw, first_seed) in [(0.0015, 10_000u64), (0.003, 20_000)] {
        let spec = gyro(arw);
        let basis = basis_of(&spec);
        for duration_h in [3.0, 4.5, 6.0] {
            assert!(
                predict(&basis, duration_h).bound_holds,
                "{arw} {duration_h}"
            );
            let observed = ml_spread(&spec, duration_h, first_seed + (duration_h * 100.0) as u64);
            let bound = predicted(&basis, duration_h);
            for (k, name) in ["α", "ΔSFC1", "ΔSFC2"].iter().enumerate() {
                let ratio = observed[k] / bound[k];
                eprintln!(
                    "ARW {arw}, {duration_h} h, {name}: spread {:.4e}, predicted {:.4e}, ratio {ratio:.3}",
                    observed[k], bound[k]
                );
                if !(0.85..=1.15).contains(&ratio) {
                    failures.push(format!(
                        "ARW {arw}, {duration_h} h, {name}: ratio {ratio:.3}"
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "outside 15%: {failures:?}");
}

#[test]
fn runs_at_the_recommended_duration_meet_their_target() {
    let spec = gyro(0.0015);
    let basis = basis_of(&spec);
    // Targets that a run of about 5 h meets for ΔSFC1 and about 3.5 h for α.
    let target_dsfc1 = predict(&basis, 5.0).sd[Term::Dsfc1.index()];
    let target_alpha = predict(&basis, 3.5).sd[Term::Alpha.index()];
    let targets = [
        Target {
            term: Term::Dsfc1,
            sd: target_dsfc1,
        },
        Target {
            term: Term::Alpha,
            sd: target_alpha,
        },
    ];
    let p = plan(basis, &PLAN_DURATIONS_H, &targets);
    let r = p.recommended.expect("targets were given");
    let duration_h = r.duration_h.expect("met within 48 h");
    assert_eq!(r.limited_by, Some("dsfc1_ppm_per_h"));
    assert!((4.95..5.05).contains(&duration_h), "{duration_h}");
    let spread = ml_spread(&spec, duration_h, 30_000);
    eprintln!(
        "at the recommended {duration_h:.3} h: ΔSFC1 spread {:.4e} (target {target_dsfc1:.4e}), α spread {:.4e} (target {target_alpha:.4e})",
        spread[1], spread[0]
    );
    assert!(
        spread[1] <= 1.15 * target_dsfc1,
        "ΔSFC1 {} > 1.15 × {target_dsfc1}",
        spread[1]
    );
    assert!(
        spread[0] <= 1.15 * target_alpha,
        "α {} > 1.15 × {target_alpha}",
        spread[0]
    );
}
