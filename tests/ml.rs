//! The maximum-likelihood fit (src/ml.rs) against an independent dense
//! numpy/scipy computation (tests/fixtures/ml/make_ml_reference.py), a
//! Monte Carlo of its efficiency against the paper's unweighted fit, and
//! its check of the noise model.

use rlg_sfc::ml::{cramer_rao_bound, fit_ml, MlParameters};
use serde_json::Value;

/// Time stamps (s), periods (s) and increments (arcsec) of a fixture.
type Columns = (Vec<f64>, Vec<f64>, Vec<f64>);

fn fixture(case: &str) -> (Columns, Value) {
    let dir = format!("{}/tests/fixtures/ml/{case}/", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(format!("{dir}input.csv")).expect("input.csv");
    let (mut t, mut p, mut d) = (vec![], vec![], vec![]);
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse().expect("number"))
            .collect();
        t.push(v[0]);
        p.push(v[1]);
        d.push(v[2]);
    }
    let expected: Value = serde_json::from_str(
        &std::fs::read_to_string(format!("{dir}expected.json")).expect("expected.json"),
    )
    .expect("json");
    ((t, p, d), expected)
}

fn num(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for k in path {
        x = &x[*k];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} is not a number"))
}

fn close(name: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{name}: got {got}, want {want} (± {tol})"
    );
    println!(
        "{name}: {got:.6e} vs {want:.6e} (diff {:.2e}, tol {tol:.1e})",
        got - want
    );
}

#[test]
fn matches_the_dense_reference_paper_terms() {
    // 3000 revolutions of the paper's terms: α is barely determined and its
    // profile is open towards long time constants.
    matches_the_dense_reference("paper");
}

#[test]
fn matches_the_dense_reference_fast_exponential() {
    matches_the_dense_reference("fast");
}

fn matches_the_dense_reference(case: &str) {
    let ((t, p, d), e) = fixture(case);
    let range = (
        e["tau_range_s"][0].as_f64().expect("range"),
        e["tau_range_s"][1].as_f64().expect("range"),
    );
    let fit = fit_ml(&t, &p, &d, range).expect("fit");
    let ml = &e["ml"];
    let cov = &ml["covariance"];
    let se = |k: usize| cov[k][k].as_f64().expect("cov").sqrt();
    // Mean parameters within 1% of their standard error; noise and ℓ
    // within what the searches' tolerances allow (ln κ to ~1e-3).
    close(
        "b1",
        fit.b1_arcsec_per_s,
        num(ml, &["b1_arcsec_per_s"]),
        0.01 * se(0),
    );
    close(
        "b2",
        fit.b2_arcsec_per_s2,
        num(ml, &["b2_arcsec_per_s2"]),
        0.01 * se(1),
    );
    close("b3", fit.b3_arcsec, num(ml, &["b3_arcsec"]), 0.01 * se(2));
    close(
        "alpha",
        fit.alpha_per_s,
        num(ml, &["alpha_per_s"]),
        0.01 * se(3),
    );
    close(
        "sigma_phi",
        fit.sigma_phi_arcsec,
        num(ml, &["sigma_phi_arcsec"]),
        1e-4 * num(ml, &["sigma_phi_arcsec"]),
    );
    close(
        "q",
        fit.q_arcsec2_per_s,
        num(ml, &["q_arcsec2_per_s"]),
        2e-3 * num(ml, &["q_arcsec2_per_s"]),
    );
    close(
        "log_likelihood",
        fit.log_likelihood,
        num(ml, &["log_likelihood"]),
        1e-3,
    );
    // The profile interval (κ re-maximised at each α in both).
    let ci = &ml["alpha_ci95_per_s"];
    for (got, want, name) in [
        (
            fit.alpha_ci95_per_s.lower,
            ci[0].as_f64(),
            "alpha_ci95.lower",
        ),
        (
            fit.alpha_ci95_per_s.upper,
            ci[1].as_f64(),
            "alpha_ci95.upper",
        ),
    ] {
        match (got, want) {
            (Some(g), Some(w)) => close(name, g, w, 2e-3 * w),
            (None, None) => println!("{name}: unbounded in both"),
            other => panic!("{name}: {other:?}"),
        }
    }
    // Profile intervals of b1, b2 and α·b3 (make_linear_ci_reference.py
    // re-maximises κ and searches α by Nelder–Mead at each value; rlg-sfc
    // takes κ at its maximum for each α of the unconstrained fit and scans
    // α on a grid, refined by interpolation): each end within 0.5% of the interval's
    // width (measured: 0.3% at most).
    let dir = format!("{}/tests/fixtures/ml/{case}/", env!("CARGO_MANIFEST_DIR"));
    let linear: Value = serde_json::from_str(
        &std::fs::read_to_string(format!("{dir}linear_ci95.json")).expect("linear_ci95.json"),
    )
    .expect("json");
    for (name, got) in [
        ("b1_arcsec_per_s", fit.linear_ci95.b1_arcsec_per_s),
        ("b2_arcsec_per_s2", fit.linear_ci95.b2_arcsec_per_s2),
        (
            "alpha_b3_arcsec_per_s",
            fit.linear_ci95.alpha_b3_arcsec_per_s,
        ),
    ] {
        let got = got.unwrap_or_else(|| panic!("{name}: no interval"));
        let end = |k: usize| {
            linear[name][k]
                .as_f64()
                .unwrap_or_else(|| panic!("{name}[{k}]"))
        };
        let want = [end(0), end(1)];
        let width = want[1] - want[0];
        close(&format!("{name}.lower"), got[0], want[0], 0.005 * width);
        close(&format!("{name}.upper"), got[1], want[1], 0.005 * width);
    }
    let lr_b2 = fit.lr_b2.expect("lr_b2");
    close("lr_b2", lr_b2.statistic, num(&e, &["lr_b2"]), 0.01);
    close(
        "lr_exponential",
        fit.lr_exponential.statistic,
        num(&e, &["lr_exponential"]),
        0.01,
    );
    close(
        "three_term_ll",
        lr_b2.nested_log_likelihood,
        num(&e, &["three_term", "log_likelihood"]),
        1e-3,
    );
    let c = fit.covariance.expect("covariance");
    for i in 0..4 {
        for j in 0..4 {
            let want = cov[i][j].as_f64().expect("cov");
            let scale = (se(i) * se(j)).max(f64::MIN_POSITIVE);
            assert!(
                (c[i][j] - want).abs() <= 0.01 * scale,
                "cov[{i}][{j}]: {} vs {want}",
                c[i][j]
            );
        }
    }
    close(
        "ljung_box",
        fit.whiteness.ljung_box_statistic,
        num(ml, &["ljung_box_10"]),
        1e-3 * num(ml, &["ljung_box_10"]),
    );
}

#[test]
fn cramer_rao_bound_matches_the_dense_one() {
    for case in ["paper", "fast"] {
        cramer_rao_bound_matches(case);
    }
}

fn cramer_rao_bound_matches(case: &str) {
    let ((t, p, _), e) = fixture(case);
    let truth = &e["truth"];
    let params = MlParameters {
        b1_arcsec_per_s: num(truth, &["b1_arcsec_per_s"]),
        b2_arcsec_per_s2: num(truth, &["b2_arcsec_per_s2"]),
        b3_arcsec: num(truth, &["b3_arcsec"]),
        alpha_per_s: num(truth, &["alpha_per_s"]),
    };
    let crb = cramer_rao_bound(
        &t,
        &p,
        &params,
        num(truth, &["sigma_phi_arcsec"]),
        num(truth, &["q_arcsec2_per_s"]),
    )
    .expect("bound");
    let want = &e["cramer_rao_bound"];
    for i in 0..4 {
        for j in 0..4 {
            let w = want[i][j].as_f64().expect("crb");
            let scale =
                (want[i][i].as_f64().expect("crb") * want[j][j].as_f64().expect("crb")).sqrt();
            assert!(
                (crb[i][j] - w).abs() <= 1e-6 * scale,
                "crb[{i}][{j}]: {} vs {w}",
                crb[i][j]
            );
        }
    }
}

/// The paper case's profile stays within 3.84 of the maximum down to the
/// longest time constant searched, so its interval is open there (the
/// dense reference agrees); `alpha_profile` shows it.
#[test]
fn paper_case_profile_is_open_towards_long_time_constants() {
    let ((t, p, d), e) = fixture("paper");
    let range = (
        e["tau_range_s"][0].as_f64().expect("range"),
        e["tau_range_s"][1].as_f64().expect("range"),
    );
    let fit = fit_ml(&t, &p, &d, range).expect("fit");
    let alphas = [1.0 / range.1, 1e-5, 1e-4, fit.alpha_per_s];
    let prof = rlg_sfc::ml::alpha_profile(rlg_sfc::ml::MlModel::FourTerm, &t, &p, &d, &alphas)
        .expect("profile");
    for (a, l) in alphas.iter().zip(&prof) {
        println!("α = {a:.4e}: 2Δℓ = {:.4}", 2.0 * (fit.log_likelihood - l));
        assert!(2.0 * (fit.log_likelihood - l) < 3.84 && fit.log_likelihood - l > -1e-3);
    }
    assert!(fit.alpha_ci95_per_s.lower.is_none());
}

// ---------------------------------------------------------------------------
// Monte Carlo and the check of the noise model, on this test's own simulator.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rlg_sfc::fit::{fit_exp_poly, Terms, TimeConstantRange};

#[derive(Clone, Copy)]
struct Spec {
    revolutions: usize,
    b3_arcsec: f64,
    alpha_per_s: f64,
    sigma_phi_arcsec: f64,
    arw_deg_per_sqrt_h: f64,
    /// Rate random walk (arcsec/s per √s) not in the model.
    rrw: f64,
    /// Gauss–Markov rate (bias instability): (RMS arcsec/s, correlation time s).
    markov: (f64, f64),
    /// A rate ramp (arcsec/s²) starting half-way.
    late_ramp: f64,
    seed: u64,
}

const B1: f64 = -0.01275;
const B2: f64 = 6.3e-7;
const PERIOD_S: f64 = 1.48;

impl Spec {
    fn paper(revolutions: usize, seed: u64) -> Spec {
        Spec {
            revolutions,
            b3_arcsec: 152.324,
            alpha_per_s: 4.8e-4,
            sigma_phi_arcsec: 0.4,
            arw_deg_per_sqrt_h: 0.002,
            rrw: 0.0,
            markov: (0.0, 1.0),
            late_ramp: 0.0,
            seed,
        }
    }
    fn q(&self) -> f64 {
        (self.arw_deg_per_sqrt_h * 60.0).powi(2)
    }
    fn truth(&self) -> MlParameters {
        MlParameters {
            b1_arcsec_per_s: B1,
            b2_arcsec_per_s2: B2,
            b3_arcsec: self.b3_arcsec,
            alpha_per_s: self.alpha_per_s,
        }
    }
}

/// Increments d_i = (ω_i − Ω_m)T_i of a run, the pipeline's mean subtracted.
fn simulate(spec: &Spec) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut z = || -> f64 { StandardNormal.sample(&mut rng) };
    let (n, q) = (spec.revolutions, spec.q());
    let (mut t, mut phi_prev) = (0.0f64, spec.sigma_phi_arcsec * z());
    let (mut rate_walk, mut markov) = (0.0f64, spec.markov.0 * z());
    let t_mid = 0.5 * n as f64 * PERIOD_S;
    let (mut time, mut period, mut d) = (vec![], vec![], vec![]);
    for _ in 0..n {
        let p = PERIOD_S * (1.0 + 1e-5 * z());
        let t1 = t + p;
        let phi = spec.sigma_phi_arcsec * z();
        let model = B1 * p
            + B2 * (t1 * t1 - t * t)
            + spec.b3_arcsec * ((-spec.alpha_per_s * t1).exp() - (-spec.alpha_per_s * t).exp());
        rate_walk += spec.rrw * p.sqrt() * z();
        let (sd, tau) = spec.markov;
        let decay = (-p / tau).exp();
        markov = markov * decay + sd * (1.0 - decay * decay).sqrt() * z();
        let ramp = spec.late_ramp * (0.5 * (t + t1) - t_mid).max(0.0);
        d.push(model + phi - phi_prev + (q * p).sqrt() * z() + (rate_walk + markov + ramp) * p);
        phi_prev = phi;
        time.push(t1);
        period.push(p);
        t = t1;
    }
    let mean_rate = d.iter().sum::<f64>() / period.iter().sum::<f64>();
    for (x, p) in d.iter_mut().zip(&period) {
        *x -= mean_rate * p;
    }
    (time, period, d)
}

fn range_of(time: &[f64]) -> (f64, f64) {
    let r = TimeConstantRange::for_run(PERIOD_S, time[time.len() - 1]);
    (r.shortest_s, r.longest_s)
}

fn spread(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// ML against the paper's unweighted Θ fit on the same runs: spread of α,
/// ΔSFC1 (∝ b2) and ΔSFC2 (∝ αb3), efficiency against the Cramér–Rao
/// bound and coverage of the profile interval, on paper-like runs of
/// 10 000 revolutions (at 5000 the advantage is smaller, 0.77–0.83× over
/// 100 runs, and 30 runs do not show it reliably). `ML_MC_RUNS`,
/// `ML_MC_REVOLUTIONS`, `ML_MC_ALPHA`, `ML_MC_ARW` override the defaults
/// (30, 10 000, 4.8e−4 1/s, 0.002 °/√h).
#[test]
fn monte_carlo_ml_beats_the_unweighted_fit() {
    let runs = env_usize("ML_MC_RUNS", 30);
    let revolutions = env_usize("ML_MC_REVOLUTIONS", 10_000);
    let alpha = std::env::var("ML_MC_ALPHA")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(4.8e-4);
    let arw = std::env::var("ML_MC_ARW")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.002);
    let (mut ml, mut paper) = (vec![], vec![]);
    let (mut covered, mut bounded, mut flagged) = (0usize, 0usize, 0usize);
    let mut crb = None;
    let (mut q_ratio, mut sigma_ratio, mut q_reml_ratio) = (0.0, 0.0, 0.0);
    let started = std::time::Instant::now();
    for k in 0..runs {
        let spec = Spec {
            alpha_per_s: alpha,
            arw_deg_per_sqrt_h: arw,
            ..Spec::paper(revolutions, 1000 + k as u64)
        };
        let (t, p, d) = simulate(&spec);
        let fit = fit_ml(&t, &p, &d, range_of(&t)).expect("ml fit");
        let theta: Vec<f64> = d
            .iter()
            .scan(0.0, |s, x| {
                *s += x;
                Some(*s)
            })
            .collect();
        let r = TimeConstantRange::for_run(PERIOD_S, t[t.len() - 1]);
        let pf = fit_exp_poly(&t, &theta, Terms::Four, r).expect("paper fit");
        if std::env::var("ML_MC_VERBOSE").is_ok() {
            println!(
                "run {k}: ML α {:.4e} b2 {:.4e} αb3 {:.4e} {:?} | paper α {:.4e} b2 {:.4e} αb3 {:.4e} {:?}",
                fit.alpha_per_s, fit.b2_arcsec_per_s2, fit.alpha_per_s * fit.b3_arcsec, fit.status,
                pf.alpha_per_s, pf.b2_arcsec_per_s2, pf.alpha_per_s * pf.b3_arcsec, pf.status
            );
        }
        ml.push([
            fit.alpha_per_s,
            fit.b2_arcsec_per_s2,
            fit.alpha_per_s * fit.b3_arcsec,
        ]);
        q_ratio += fit.q_arcsec2_per_s / spec.q() / runs as f64;
        q_reml_ratio += fit.q_reml_arcsec2_per_s / spec.q() / runs as f64;
        sigma_ratio += fit.sigma_phi_arcsec / spec.sigma_phi_arcsec / runs as f64;
        paper.push([
            pf.alpha_per_s,
            pf.b2_arcsec_per_s2,
            pf.alpha_per_s * pf.b3_arcsec,
        ]);
        let ci = fit.alpha_ci95_per_s;
        if ci.lower.unwrap_or(0.0) <= alpha && alpha <= ci.upper.unwrap_or(f64::INFINITY) {
            covered += 1;
        }
        if ci.lower.is_some() && ci.upper.is_some() {
            bounded += 1;
        }
        if !fit.whiteness.noise_model_holds {
            flagged += 1;
        }
        if crb.is_none() {
            let c = cramer_rao_bound(&t, &p, &spec.truth(), spec.sigma_phi_arcsec, spec.q())
                .expect("crb");
            let g = [0.0, 0.0, alpha, spec.b3_arcsec]; // ∂(αb3)
            let v_ab3: f64 = (0..4)
                .map(|i| (0..4).map(|j| g[i] * c[i][j] * g[j]).sum::<f64>())
                .sum();
            crb = Some([c[3][3].sqrt(), c[1][1].sqrt(), v_ab3.sqrt()]);
        }
    }
    let crb = crb.expect("at least one run");
    println!(
        "{runs} runs × {revolutions} revolutions, α = {alpha}, ARW {arw}: {:.1} s",
        started.elapsed().as_secs_f64()
    );
    println!(
        "noise: mean q̂/q {q_ratio:.4} (REML {q_reml_ratio:.4}), mean σ̂_φ/σ_φ {sigma_ratio:.4}"
    );
    let names = ["α", "ΔSFC1 (b2)", "ΔSFC2 (αb3)"];
    for k in 0..3 {
        let s_ml = spread(&ml.iter().map(|v| v[k]).collect::<Vec<_>>());
        let s_paper = spread(&paper.iter().map(|v| v[k]).collect::<Vec<_>>());
        let efficiency = (crb[k] / s_ml).powi(2);
        let paper_efficiency = (crb[k] / s_paper).powi(2);
        println!(
            "{}: spread ML {s_ml:.3e}, paper {s_paper:.3e}, ratio {:.2}; CRB {:.3e}: efficiency ML {efficiency:.2}, paper {paper_efficiency:.2}",
            names[k],
            s_ml / s_paper,
            crb[k]
        );
        assert!(
            s_ml < 0.9 * s_paper,
            "{}: ML spread {s_ml} not below the paper's {s_paper}",
            names[k]
        );
        // 30 runs estimate a variance to ±26% (and the tails of the
        // nonlinear estimate are heavier): a loose floor, which the paper's
        // estimator (0.2–0.4 here) does not reach. Over 100 runs ML's
        // efficiency is 0.7–1.
        assert!(efficiency > 0.4, "{}: efficiency {efficiency}", names[k]);
    }
    println!("profile interval of α: covers {covered}/{runs}, bounded on both sides {bounded}/{runs}; noise model flagged {flagged}/{runs}");
    assert!(
        covered as f64 >= 0.85 * runs as f64,
        "coverage {covered}/{runs}"
    );
    assert!(
        flagged as f64 <= 0.1 * runs as f64 + 1.0,
        "clean runs flagged {flagged}/{runs}"
    );
}

#[test]
fn whiteness_flags_unmodelled_noise_and_keeps_clean_runs() {
    let revolutions = 5000;
    for seed in 1..=3 {
        let spec = Spec::paper(revolutions, seed);
        let (t, p, d) = simulate(&spec);
        let fit = fit_ml(&t, &p, &d, range_of(&t)).expect("fit");
        println!("clean seed {seed}: {:?}", fit.whiteness);
        assert!(
            fit.whiteness.noise_model_holds,
            "clean run {seed} flagged: {:?}",
            fit.whiteness
        );
    }
    let scale: f64 = std::env::var("ML_WHITE_SCALE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1.0);
    let cases = [
        // A rate random walk of 1e−3 ″/s/√s (0.06 °/h/√h).
        (
            "rate random walk",
            Spec {
                rrw: 1e-3 * scale,
                ..Spec::paper(revolutions, 7)
            },
        ),
        // A Gauss–Markov rate of 0.02 °/h RMS, correlation time 300 s.
        (
            "bias instability",
            Spec {
                markov: (0.02 * scale, 300.0),
                ..Spec::paper(revolutions, 8)
            },
        ),
        // The rate ramps by 9e−5 ″/s² over the second half (0.67 °/h in
        // all). A smaller ramp, 3e−5 ″/s², is mostly absorbed by b1, b2
        // and the exponential and is not detected (p ≈ 0.5).
        (
            "rate ramp from half-way",
            Spec {
                late_ramp: 9e-5 * scale,
                ..Spec::paper(revolutions, 9)
            },
        ),
    ];
    let mut missed = vec![];
    for (name, spec) in cases {
        let (t, p, d) = simulate(&spec);
        let fit = fit_ml(&t, &p, &d, range_of(&t)).expect("fit");
        println!("{name}: {:?}", fit.whiteness);
        if fit.whiteness.noise_model_holds {
            missed.push(name);
        }
    }
    assert!(missed.is_empty(), "not flagged: {missed:?}");
}

/// `cargo test --release --test ml time_a_million -- --ignored --nocapture`
#[test]
#[ignore]
fn time_a_million_revolutions() {
    let revolutions = env_usize("ML_TIME_REVOLUTIONS", 1_000_000);
    let spec = Spec::paper(revolutions, 42);
    let (t, p, d) = simulate(&spec);
    // CPU time of this thread (the machine may be shared): schedstat's first field, ns.
    let cpu_s = || -> f64 {
        std::fs::read_to_string("/proc/thread-self/schedstat")
            .ok()
            .and_then(|s| {
                s.split_whitespace()
                    .next()
                    .and_then(|v| v.parse::<f64>().ok())
            })
            .map_or(f64::NAN, |ns| ns * 1e-9)
    };
    for _ in 0..3 {
        let started = std::time::Instant::now();
        let cpu0 = cpu_s();
        let fit = fit_ml(&t, &p, &d, range_of(&t)).expect("fit");
        let elapsed = started.elapsed().as_secs_f64();
        let cpu = cpu_s() - cpu0;
        println!(
            "{revolutions} revolutions: {elapsed:.3} s wall, {cpu:.3} s CPU, {} full passes, {} coarse passes; α = {:.5e} CI {:?}, b2 = {:.4e}, σ = {:.4}, q = {:.5}, white: {}",
            fit.full_passes,
            fit.coarse_passes,
            fit.alpha_per_s,
            fit.alpha_ci95_per_s,
            fit.b2_arcsec_per_s2,
            fit.sigma_phi_arcsec,
            fit.q_arcsec2_per_s,
            fit.whiteness.noise_model_holds
        );
    }
}

/// The signed root of the profile deviance (the likelihood's z, which
/// `rlg-sfc validate` scores the intervals by) is ±1.96 at the ends of the
/// profile interval and 0 at the estimate. On low-ARW runs α is so well
/// determined that the profile in α at a fixed b2 or α·b3 peaks within a
/// fraction of a grid step: a search that did not refine around the fitted
/// α when it was the best point found |z| up to 3.2 inside the interval.
/// At a long time constant (1/α = 8000 s, the paper's ΔSFC2) α is barely
/// determined, ρ̂ moves along α's profile, and both re-maximise it.
#[test]
fn profile_deviance_is_1_96_at_the_interval_ends() {
    use rlg_sfc::ml::{fit_ml_model, linear_profile_deviance, LinearQuantity, MlModel};
    let low_arw = (1..=4).map(|seed| {
        let mut spec = Spec::paper(19_615, 800 + seed);
        spec.arw_deg_per_sqrt_h = 0.0007;
        spec
    });
    let long_time_constant = (1..=3).map(|seed| {
        let mut spec = Spec::paper(19_615, 810 + seed);
        spec.b3_arcsec *= spec.alpha_per_s * 8000.0;
        spec.alpha_per_s = 1.0 / 8000.0;
        spec
    });
    for spec in low_arw.chain(long_time_constant) {
        let seed = spec.seed;
        let (time, period, d) = simulate(&spec);
        let range = range_of(&time);
        let fit = fit_ml_model(MlModel::FourTerm, &time, &period, &d, range).expect("fit");
        for (quantity, interval, estimate) in [
            (
                LinearQuantity::B2,
                fit.linear_ci95.b2_arcsec_per_s2,
                fit.b2_arcsec_per_s2,
            ),
            (
                LinearQuantity::AlphaB3,
                fit.linear_ci95.alpha_b3_arcsec_per_s,
                fit.alpha_per_s * fit.b3_arcsec,
            ),
        ] {
            let [lo, hi] = interval.expect("interval");
            let z = |value: f64| {
                linear_profile_deviance(
                    MlModel::FourTerm,
                    &time,
                    &period,
                    &d,
                    range,
                    &fit,
                    quantity,
                    value,
                )
                .expect("deviance")
            };
            let label = format!("seed {seed}, {quantity:?}");
            close(
                &format!("{label}: z at the estimate"),
                z(estimate),
                0.0,
                0.01,
            );
            close(&format!("{label}: z at the lower end"), z(lo), 1.96, 0.005);
            close(&format!("{label}: z at the upper end"), z(hi), -1.96, 0.005);
        }
    }
}
