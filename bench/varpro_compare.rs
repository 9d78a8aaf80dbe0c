//! Crate evaluation for the fit of Eq. (7) (issue 2), and timing
//! instrumentation of the pipeline (issue 5).
//!
//! ```sh
//! cargo run --release --example varpro_compare                 # the comparison (bench/FIT_CHOICE.md)
//! cargo run --release --example varpro_compare -- --phases FILE # where the time of one analysis goes
//! cargo run --release --example varpro_compare -- --write-stretched N FILE
//! ```
//!
//! The comparison fits the same angle-time curve Θ(t) (docs/DESIGN.md §1,
//! computed with `rlg_sfc::analysis`) with
//!
//! 1. `rlg_sfc::fit::fit_exp_poly` (variable projection grid + Brent on a
//!    subsample, then LM + Gauss–Newton on all points with a streaming QR);
//! 2. `varpro` 0.14 (`SeparableModelBuilder`, `LevMarSolver`, SVD linear
//!    solver, default tolerances 30ε) in the same scaled variables as
//!    rlg-sfc (u ∈ [−1, 1], Θ/max|Θ|), started from rlg-sfc's grid-search
//!    α (the same grid, re-implemented here with the public `StreamingQr`
//!    because varpro needs an initial guess);
//! 3. `varpro` on the raw time axis (basis 1, t, t², e^(−αt)), as a user
//!    would first write it.
//!
//! on `tests/fixtures/paper_like/input.csv` (19 615 revolutions; reference
//! values in `expected.json`, from numpy/scipy) and on a simulated
//! 1 000 000-revolution run. The 1M run is the paper-like run stretched in
//! time (α and ΔSFC1 divided by 1e6/19615, so the thermal transient lasts the
//! same fraction of the run): with the paper's α = 4.8e-4 1/s in a 17-day
//! run, the angle random walk (≈150″) swamps the 1-hour transient and the
//! least-squares optimum is α at the longest time constant, where no
//! iterative refinement runs at all. If `bench/stretched_1m_reference.json`
//! exists (made by `bench/reference_1m.py`), the 1M fits are also compared
//! with it.
//!
//! Peak heap is measured with a counting global allocator.

use nalgebra_varpro::DVector;
use rlg_sfc::analysis::analyze;
use rlg_sfc::fit::{fit_exp_poly, ScaledModel, StreamingQr, Terms, TimeConstantRange};
use rlg_sfc::ingest::{read_run, ColumnMapping, Run};
use rlg_sfc::series::{
    angle_time_curve_arcsec, cumulative_time_s, mean_rate_deg_h, output_rate_deg_h,
};
use rlg_sfc::settings::Settings;
use rlg_sfc::simulate::{simulate, SimulationSpec};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
use varpro::prelude::*;
use varpro::problem::SeparableProblemBuilder;
use varpro::solvers::levmar::LevMarSolver;

// ---------------------------------------------------------------------------
// Peak-heap accounting

struct Counting;
static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = CURRENT.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                let now = CURRENT.fetch_add(new_size - layout.size(), Ordering::Relaxed)
                    + (new_size - layout.size());
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                CURRENT.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Runs `f`, returning its value and the heap it needed above what was
/// allocated before (bytes).
fn with_peak<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = CURRENT.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let v = f();
    (v, PEAK.load(Ordering::Relaxed).saturating_sub(base))
}

fn mb(bytes: usize) -> f64 {
    bytes as f64 / 1e6
}

// ---------------------------------------------------------------------------
// Data

/// Θ(t) of one run, as docs/DESIGN.md §1 defines it.
struct Curve {
    name: String,
    t_s: Vec<f64>,
    theta_arcsec: Vec<f64>,
    range: TimeConstantRange,
}

fn curve_of(run: &Run) -> Curve {
    let kn = run.kn_from_file.expect("the run's file gives K_n");
    let count = run.count.as_ref().expect("a count run");
    let rate = output_rate_deg_h(count, &run.period_s, kn);
    let t_s = cumulative_time_s(&run.period_s);
    let mean = mean_rate_deg_h(&rate, &run.period_s);
    let theta_arcsec = angle_time_curve_arcsec(&rate, &run.period_s, mean);
    let mut sorted = run.period_s.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let range = TimeConstantRange::for_run(median, t_s[t_s.len() - 1]);
    Curve {
        name: run.name.clone(),
        t_s,
        theta_arcsec,
        range,
    }
}

/// The paper-like run stretched in time to `revolutions` (see the module docs).
fn stretched_spec(revolutions: usize, seed: u64) -> SimulationSpec {
    let mut spec = SimulationSpec::paper_like(seed);
    let stretch = revolutions as f64 / spec.revolutions as f64;
    spec.revolutions = revolutions;
    spec.alpha_per_s /= stretch;
    spec.dsfc1_ppm_per_h /= stretch;
    spec
}

fn read_csv(name: &str, bytes: &[u8]) -> Run {
    read_run(name, bytes, &ColumnMapping::default()).unwrap_or_else(|e| panic!("{name}: {e}"))
}

// ---------------------------------------------------------------------------
// Fits

/// b0, b1, b2, b3, α (paper units) and the RSS (arcsec²).
#[derive(Clone, Copy, Debug)]
struct Coefficients {
    b: [f64; 5],
    rss: f64,
    note: &'static str,
}

fn rss_of(curve: &Curve, b: &[f64; 5]) -> f64 {
    curve
        .t_s
        .iter()
        .zip(&curve.theta_arcsec)
        .map(|(&t, &y)| (y - (b[0] + b[1] * t + b[2] * t * t + b[3] * (-b[4] * t).exp())).powi(2))
        .sum()
}

fn rlg_fit(curve: &Curve, terms: Terms) -> Coefficients {
    let f = fit_exp_poly(&curve.t_s, &curve.theta_arcsec, terms, curve.range).expect("fit");
    Coefficients {
        b: [
            f.b0_arcsec,
            f.b1_arcsec_per_s,
            f.b2_arcsec_per_s2,
            f.b3_arcsec,
            f.alpha_per_s,
        ],
        rss: f.rss_arcsec2,
        note: match f.status {
            rlg_sfc::fit::FitStatus::Converged => "converged",
            _ => "not converged",
        },
    }
}

/// The scaling rlg-sfc fits in.
struct Scaling {
    t0: f64,
    h: f64,
    ys: f64,
}

fn scaling(curve: &Curve) -> Scaling {
    let n = curve.t_s.len();
    Scaling {
        t0: curve.t_s[0],
        h: 0.5 * (curve.t_s[n - 1] - curve.t_s[0]),
        ys: curve
            .theta_arcsec
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs())),
    }
}

/// rlg-sfc's grid over ln a (a = α h), 8 points per decade of time constant,
/// on a ≤ 20 000-point strided subsample; returns the best a. (The same grid
/// as `fit_exp_poly`'s step 2, with the crate's public `StreamingQr`.)
fn grid_search_a(curve: &Curve, terms: Terms) -> f64 {
    let s = scaling(curve);
    let n = curve.t_s.len();
    let stride = n.div_ceil(rlg_sfc::fit::SEARCH_POINTS).max(1);
    let ln_a_max = (s.h / curve.range.shortest_s).ln();
    let ln_a_min = (s.h / curve.range.longest_s).ln();
    let steps = ((((ln_a_max - ln_a_min) / std::f64::consts::LN_10) * 8.0).ceil() as usize).max(2);
    let poly = if terms == Terms::Four { 3 } else { 2 };
    let mut best = (f64::INFINITY, ln_a_min);
    let mut row = vec![0.0; poly + 2];
    for k in 0..=steps {
        let ln_a = ln_a_min + (ln_a_max - ln_a_min) * k as f64 / steps as f64;
        let a = ln_a.exp();
        let mut qr = StreamingQr::new(poly + 2);
        for i in (0..n).step_by(stride) {
            let u = (curve.t_s[i] - s.t0) / s.h - 1.0;
            row[0] = 1.0;
            row[1] = u;
            if poly == 3 {
                row[2] = u * u;
            }
            row[poly] = (-a * (u + 1.0)).exp();
            row[poly + 1] = curve.theta_arcsec[i] / s.ys;
            qr.push_row(&row);
        }
        let r = qr.finish();
        let rss = r[(poly + 1, poly + 1)].powi(2);
        if rss < best.0 {
            best = (rss, ln_a);
        }
    }
    best.1.exp()
}

/// varpro in rlg-sfc's scaled variables, from the scaled rate `a0`.
fn varpro_scaled(curve: &Curve, terms: Terms, a0: f64) -> Coefficients {
    let s = scaling(curve);
    let u = DVector::from_iterator(
        curve.t_s.len(),
        curve.t_s.iter().map(|t| (t - s.t0) / s.h - 1.0),
    );
    let y = DVector::from_iterator(curve.t_s.len(), curve.theta_arcsec.iter().map(|v| v / s.ys));
    let mut builder = SeparableModelBuilder::<f64>::new(&["a"])
        .invariant_function(|u: &DVector<f64>| DVector::from_element(u.len(), 1.0))
        .invariant_function(|u: &DVector<f64>| u.clone());
    if terms == Terms::Four {
        builder = builder.invariant_function(|u: &DVector<f64>| u.map(|x| x * x));
    }
    let model = builder
        .function(&["a"], |u: &DVector<f64>, a: f64| {
            u.map(|x| (-a * (x + 1.0)).exp())
        })
        .partial_deriv("a", |u: &DVector<f64>, a: f64| {
            u.map(|x| -(x + 1.0) * (-a * (x + 1.0)).exp())
        })
        .independent_variable(u)
        .initial_parameters(vec![a0])
        .build()
        .expect("model");
    let problem = SeparableProblemBuilder::new(model)
        .observations(y)
        .build()
        .expect("problem");
    let (fit, ok) = match LevMarSolver::default().solve(problem) {
        Ok(f) => (f, true),
        Err(f) => (f, false),
    };
    let a = fit.nonlinear_parameters()[0];
    let c = fit.linear_coefficients().expect("coefficients");
    let c4 = if terms == Terms::Four {
        [c[0], c[1], c[2], c[3]]
    } else {
        [c[0], c[1], 0.0, c[2]]
    };
    let m = ScaledModel {
        t_origin_s: s.t0,
        half_span_s: s.h,
        y_scale_arcsec: s.ys,
        c: c4,
        a,
    };
    let b = m.paper_coefficients();
    Coefficients {
        b,
        rss: rss_of(curve, &b),
        note: if ok {
            "converged"
        } else {
            "solver reported failure"
        },
    }
}

/// varpro on the raw time axis (basis 1, t, t², e^(−αt)), from α0.
fn varpro_raw(curve: &Curve, terms: Terms, alpha0: f64) -> Coefficients {
    let t = DVector::from_vec(curve.t_s.clone());
    let y = DVector::from_vec(curve.theta_arcsec.clone());
    let mut builder = SeparableModelBuilder::<f64>::new(&["alpha"])
        .invariant_function(|t: &DVector<f64>| DVector::from_element(t.len(), 1.0))
        .invariant_function(|t: &DVector<f64>| t.clone());
    if terms == Terms::Four {
        builder = builder.invariant_function(|t: &DVector<f64>| t.map(|x| x * x));
    }
    let model = builder
        .function(&["alpha"], |t: &DVector<f64>, al: f64| {
            t.map(|x| (-al * x).exp())
        })
        .partial_deriv("alpha", |t: &DVector<f64>, al: f64| {
            t.map(|x| -x * (-al * x).exp())
        })
        .independent_variable(t)
        .initial_parameters(vec![alpha0])
        .build()
        .expect("model");
    let problem = SeparableProblemBuilder::new(model)
        .observations(y)
        .build()
        .expect("problem");
    let (fit, ok) = match LevMarSolver::default().solve(problem) {
        Ok(f) => (f, true),
        Err(f) => (f, false),
    };
    let alpha = fit.nonlinear_parameters()[0];
    let c = fit.linear_coefficients().expect("coefficients");
    let b = if terms == Terms::Four {
        [c[0], c[1], c[2], c[3], alpha]
    } else {
        [c[0], c[1], 0.0, c[2], alpha]
    };
    Coefficients {
        b,
        rss: rss_of(curve, &b),
        note: if ok {
            "converged"
        } else {
            "solver reported failure"
        },
    }
}

// ---------------------------------------------------------------------------
// Reference values

fn reference(path: &str, key: &str) -> Option<[f64; 5]> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let f = &v[key];
    let g = |k: &str| f[k].as_f64();
    Some([
        g("b0_arcsec")?,
        g("b1_arcsec_per_s")?,
        g("b2_arcsec_per_s2")?,
        g("b3_arcsec")?,
        g("alpha_per_s")?,
    ])
}

/// Max relative deviation over α, b0..b3 (b2 skipped when the reference is 0).
fn max_rel(got: &[f64; 5], want: &[f64; 5]) -> f64 {
    if got.iter().any(|g| !g.is_finite()) {
        return f64::NAN;
    }
    got.iter()
        .zip(want)
        .filter(|(_, w)| **w != 0.0)
        .map(|(g, w)| ((g - w) / w).abs())
        .fold(0.0, f64::max)
}

/// Runs a fit that may panic (varpro/nalgebra panic on a NaN singular
/// value when a trial step overflows the exponential); a panic is a result.
fn guarded(f: impl FnOnce() -> Coefficients + std::panic::UnwindSafe) -> Coefficients {
    std::panic::catch_unwind(f).unwrap_or(Coefficients {
        b: [f64::NAN; 5],
        rss: f64::NAN,
        note: "panicked inside varpro/nalgebra (SVD: \"Singular value was NaN\")",
    })
}

/// Best wall time of `reps` runs (s), the last value, and the peak heap of the first run.
fn timed<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T, usize) {
    let (mut value, peak) = with_peak(&mut f);
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let start = Instant::now();
        value = f();
        best = best.min(start.elapsed().as_secs_f64());
    }
    (best, value, peak)
}

struct Row {
    method: &'static str,
    terms: &'static str,
    case: String,
    seconds: f64,
    peak_mb: f64,
    dev_ref: Option<f64>,
    dev_rlg: f64,
    rss: f64,
    alpha: f64,
    note: &'static str,
}

fn compare(curve: &Curve, reference_path: &str, reps: usize, rows: &mut Vec<Row>) {
    for (terms, key, label) in [
        (Terms::Four, "fit4", "4-term"),
        (Terms::Three, "fit3", "3-term"),
    ] {
        let want = reference(reference_path, key);
        let (t_rlg, rlg, p_rlg) = timed(reps, || rlg_fit(curve, terms));
        let (t_grid, a0, _) = timed(reps, || grid_search_a(curve, terms));
        let h = scaling(curve).h;
        let (t_vs, vs, p_vs) = timed(reps, || guarded(|| varpro_scaled(curve, terms, a0)));
        let (t_vr, vr, p_vr) = timed(reps, || guarded(|| varpro_raw(curve, terms, a0 / h)));
        let case = format!("{} ({} pts)", curve.name, curve.t_s.len());
        let mut push = |method, seconds, c: Coefficients, peak| {
            rows.push(Row {
                method,
                terms: label,
                case: case.clone(),
                seconds,
                peak_mb: mb(peak),
                dev_ref: want.map(|w| max_rel(&c.b, &w)),
                dev_rlg: max_rel(&c.b, &rlg.b),
                rss: c.rss,
                alpha: c.b[4],
                note: c.note,
            })
        };
        push("rlg_sfc::fit::fit_exp_poly", t_rlg, rlg, p_rlg);
        push("varpro 0.14, scaled u (grid + LM)", t_grid + t_vs, vs, p_vs);
        push("varpro 0.14, raw t (grid + LM)", t_grid + t_vr, vr, p_vr);
        eprintln!(
            "  {label} {}: grid {:.4} s (a0 = {a0:.6}); varpro alone {:.4} s (scaled), {:.4} s (raw)",
            curve.name, t_grid, t_vs, t_vr
        );
    }
}

fn comparison() {
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        eprintln!(
            "  (panic caught: {msg} at {:?})",
            info.location().map(|l| l.to_string())
        );
    }));
    let mut rows = Vec::new();
    let fixture = "tests/fixtures/paper_like/input.csv";
    let bytes = std::fs::read(fixture).expect("run from the crate root");
    let run = read_csv("paper_like", &bytes);
    let curve = curve_of(&run);
    eprintln!("paper_like: {} points", curve.t_s.len());
    compare(
        &curve,
        "tests/fixtures/paper_like/expected.json",
        5,
        &mut rows,
    );

    let spec = stretched_spec(1_000_000, 1);
    let csv = simulate(&spec).to_csv();
    let run = read_csv("stretched 1M", csv.as_bytes());
    drop(csv);
    let curve = curve_of(&run);
    drop(run);
    eprintln!("stretched 1M: {} points", curve.t_s.len());
    compare(&curve, "bench/stretched_1m_reference.json", 2, &mut rows);

    println!("| method | model | run | time (s, best) | peak heap (MB) | max rel. dev. vs reference (α, b0..b3) | max rel. dev. vs rlg-sfc | RSS (arcsec²) | α (1/s) | status |");
    println!("|---|---|---|---:|---:|---:|---:|---:|---:|---|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {:.4} | {:.1} | {} | {:.1e} | {:.10e} | {:.10e} | {} |",
            r.method,
            r.terms,
            r.case,
            r.seconds,
            r.peak_mb,
            r.dev_ref.map_or("—".to_string(), |d| format!("{d:.1e}")),
            r.dev_rlg,
            r.rss,
            r.alpha,
            r.note
        );
    }
}

// ---------------------------------------------------------------------------
// Phases of one analysis

fn phases(path: &str) {
    let (bytes, p_read) = with_peak(|| std::fs::read(path).expect("read"));
    let size = bytes.len();
    println!("file {path}: {:.1} MB", mb(size));
    let step = |name: &str, seconds: f64, peak: usize| {
        println!(
            "  {name:<44} {seconds:>8.4} s   peak heap +{:>7.1} MB",
            mb(peak)
        );
    };
    step("std::fs::read", 0.0, p_read);
    let start = Instant::now();
    let (run, p) = with_peak(|| read_csv(path, &bytes));
    step("ingest::read_run", start.elapsed().as_secs_f64(), p);
    let start = Instant::now();
    let (screening, p) = with_peak(|| {
        rlg_sfc::screening::screen(
            &run,
            run.kn_from_file,
            &rlg_sfc::screening::ScreenOptions::default(),
        )
    });
    step("defects::screen", start.elapsed().as_secs_f64(), p);
    drop(screening);
    let start = Instant::now();
    let (curve, p) = with_peak(|| curve_of(&run));
    step(
        "rate, t, Ω_m, Θ (analysis::*)",
        start.elapsed().as_secs_f64(),
        p,
    );
    for terms in [Terms::Four, Terms::Three] {
        let start = Instant::now();
        let (f, p) = with_peak(|| {
            fit_exp_poly(&curve.t_s, &curve.theta_arcsec, terms, curve.range).expect("fit")
        });
        step(
            &format!(
                "fit::fit_exp_poly {terms:?} ({} LM it., {:?})",
                f.iterations, f.status
            ),
            start.elapsed().as_secs_f64(),
            p,
        );
        if terms == Terms::Four {
            let start = Instant::now();
            let (_, p) = with_peak(|| grid_search_a(&curve, terms));
            step(
                "  for comparison: the α grid by StreamingQr (the search before the projected one)",
                start.elapsed().as_secs_f64(),
                p,
            );
            let residual: Vec<f64> = curve
                .t_s
                .iter()
                .zip(&curve.theta_arcsec)
                .map(|(&t, &y)| y - f.model.value_arcsec(t))
                .collect();
            let start = Instant::now();
            let (noise, p) =
                with_peak(|| rlg_sfc::uncertainty::estimate_noise(&residual, &run.period_s));
            step(
                "uncertainty::estimate_noise",
                start.elapsed().as_secs_f64(),
                p,
            );
            let start = Instant::now();
            let (_, p) = with_peak(|| {
                rlg_sfc::uncertainty::parameter_covariance(&f, &curve.t_s, &run.period_s, &noise)
            });
            step(
                "uncertainty::parameter_covariance",
                start.elapsed().as_secs_f64(),
                p,
            );
        }
    }
    drop(curve);
    let start = Instant::now();
    let (analysis, p) = with_peak(|| analyze(&run, &Settings::default()).expect("analyze"));
    step(
        "analysis::analyze (all of the above)",
        start.elapsed().as_secs_f64(),
        p,
    );
    let start = Instant::now();
    let outcome = Ok(analysis);
    let (json, p) = with_peak(|| rlg_sfc::report::report_of([&outcome]).to_json());
    step("report_of(..).to_json()", start.elapsed().as_secs_f64(), p);
    drop(json);
    drop(outcome);
    drop(run);
    let start = Instant::now();
    let (outcome, p) = with_peak(|| {
        rlg_sfc::pipeline::analyze_file(
            path,
            &bytes,
            &ColumnMapping::default(),
            &Settings::default(),
        )
    });
    step(
        "pipeline::analyze_file (read_run + analyze)",
        start.elapsed().as_secs_f64(),
        p,
    );
    println!(
        "  peak heap of analyze_file: {:.2}× the file size (plus the file's own bytes: {:.2}×)",
        p as f64 / size as f64,
        (p + size) as f64 / size as f64
    );
    drop(outcome);

    // The streaming QR alone: cost per row.
    for width in [5usize, 6] {
        let rows = 2_000_000;
        let row: Vec<f64> = (0..width).map(|j| 1.0 / (j + 1) as f64).collect();
        let start = Instant::now();
        let mut qr = StreamingQr::new(width);
        let mut r = row.clone();
        for i in 0..rows {
            r[0] = (i as f64 * 1e-6).sin();
            qr.push_row(&r);
        }
        let m = qr.finish();
        let s = start.elapsed().as_secs_f64();
        println!(
            "  StreamingQr width {width}: {:.1} ns/row ({:.3} s for {rows} rows; R[0,0] = {:.3})",
            s / rows as f64 * 1e9,
            s,
            m[(0, 0)]
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("--phases") => {
            for path in &args[1..] {
                phases(path);
            }
        }
        Some("--write-stretched") => {
            let n: usize = args[1].parse().expect("revolutions");
            let spec = stretched_spec(n, 1);
            std::fs::write(&args[2], simulate(&spec).to_csv()).expect("write");
            eprintln!(
                "wrote {} ({n} revolutions, α = {:.6e} 1/s, ΔSFC1 = {:.6e} ppm/h, ΔSFC2 = {} ppm)",
                args[2], spec.alpha_per_s, spec.dsfc1_ppm_per_h, spec.dsfc2_ppm
            );
        }
        None => comparison(),
        Some(other) => {
            eprintln!("unknown argument {other}; see the file's header");
            std::process::exit(2);
        }
    }
}
