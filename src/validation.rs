//! Monte Carlo check of the uncertainties and verdicts: simulate runs with
//! known terms, analyse them, and count how often the 95% intervals contain
//! the truth — under the two-component noise model and, side by side, for
//! the naive `s²(JᵀJ)⁻¹` intervals.
//!
//! `rlg-sfc validate --runs 200` runs the full study; the test suite runs a
//! small version with a loose band. `rlg-sfc validate --runs 0 --campaigns
//! 1000` runs the campaign study ([`campaign_study`]): simulated campaigns
//! through the campaign command's path, the gyros' nonlinearity, asymmetry,
//! temperature coefficient, run-to-run σ and pooled ΔSFC1 against their
//! truth.

use crate::campaign::{campaign, campaign_file};
use crate::ingest::ColumnMapping;
use crate::pipeline::analyze_run_owned;
use crate::settings::Settings;
use crate::simulate::{simulate, simulate_campaign, CampaignSpec, SimulationSpec};
use crate::uncertainty::{Estimate, Uncertainties};
use serde::Serialize;

/// The varied cases of the study: noise levels, time constants, lengths.
pub fn study_specs(runs: usize, first_seed: u64) -> Vec<SimulationSpec> {
    const WHITE_ARCSEC: [f64; 3] = [0.2, 0.4, 0.8];
    const ARW_DEG_SQRT_H: [f64; 3] = [0.0007, 0.002, 0.004];
    const TIME_CONSTANT_S: [f64; 3] = [1000.0, 2083.0, 4000.0];
    const REVOLUTIONS: [usize; 3] = [12_000, 19_615, 30_000];
    (0..runs)
        .map(|k| {
            let mut spec = SimulationSpec::paper_like(first_seed + k as u64);
            spec.white_angle_noise_arcsec = WHITE_ARCSEC[k % 3];
            spec.arw_deg_per_sqrt_h = ARW_DEG_SQRT_H[(k / 3) % 3];
            spec.alpha_per_s = 1.0 / TIME_CONSTANT_S[(k / 9) % 3];
            spec.revolutions = REVOLUTIONS[(k / 27) % 3];
            spec
        })
        .collect()
}

/// Coverage counts of one quantity.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Coverage {
    pub covered: usize,
    pub covered_naive: usize,
    pub runs: usize,
    /// Σz and Σz² of z = (estimate − truth)/stderr under the noise model.
    pub sum_z: f64,
    pub sum_z2: f64,
}

impl Coverage {
    fn add(&mut self, model: &Estimate, naive: &Estimate, truth: f64) {
        self.runs += 1;
        self.covered += model.covers(truth) as usize;
        self.covered_naive += naive.covers(truth) as usize;
        let z = (model.value - truth) / model.stderr;
        if z.is_finite() {
            self.sum_z += z;
            self.sum_z2 += z * z;
        }
    }

    /// RMS of z = (estimate − truth)/stderr: 1 when the standard errors are right.
    pub fn rms_z(&self) -> f64 {
        (self.sum_z2 / self.runs.max(1) as f64).sqrt()
    }

    pub fn fraction(&self) -> f64 {
        self.covered as f64 / self.runs.max(1) as f64
    }

    pub fn fraction_naive(&self) -> f64 {
        self.covered_naive as f64 / self.runs.max(1) as f64
    }
}

/// Result of a coverage study.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CoverageStudy {
    pub runs: usize,
    pub failed: usize,
    pub alpha_per_s: Coverage,
    pub dsfc1_ppm_per_h: Coverage,
    pub dsfc2_ppm: Coverage,
    pub thermal_delay_s: Coverage,
    /// Runs in which the exponential and b2 were both kept.
    pub kept_both: usize,
}

/// Analyses each run and counts interval coverage of α, ΔSFC1, ΔSFC2, 1/α.
pub fn coverage_study(specs: &[SimulationSpec]) -> CoverageStudy {
    let mut study = CoverageStudy::default();
    for spec in specs {
        study.runs += 1;
        let run = simulate(spec).to_run("mc.csv");
        let Ok(a) = analyze_run_owned(run, &Settings::default()) else {
            study.failed += 1;
            continue;
        };
        let (Some(u), Some(n)): (Option<Uncertainties>, Option<Uncertainties>) =
            (a.uncertainty, a.naive_uncertainty)
        else {
            study.failed += 1;
            continue;
        };
        study
            .alpha_per_s
            .add(&u.alpha_per_s, &n.alpha_per_s, spec.alpha_per_s);
        study.thermal_delay_s.add(
            &u.thermal_delay_s,
            &n.thermal_delay_s,
            1.0 / spec.alpha_per_s,
        );
        study
            .dsfc1_ppm_per_h
            .add(&u.dsfc1_ppm_per_h, &n.dsfc1_ppm_per_h, spec.dsfc1_ppm_per_h);
        study
            .dsfc2_ppm
            .add(&u.dsfc2_ppm, &n.dsfc2_ppm, spec.dsfc2_ppm);
        if let Some(v) = &a.verdicts {
            study.kept_both += (v.exponential.supported && v.quadratic.supported) as usize;
        }
    }
    study
}

/// Fraction of runs *without* an exponential term whose verdict says the
/// exponential is not supported.
pub fn no_exponential_rejection(runs: usize, first_seed: u64) -> (usize, usize) {
    let mut rejected = 0;
    let mut analysed = 0;
    for spec in study_specs(runs, first_seed) {
        let mut spec = spec;
        spec.dsfc2_ppm = 0.0;
        let run = simulate(&spec).to_run("mc.csv");
        if let Ok(a) = analyze_run_owned(run, &Settings::default()) {
            analysed += 1;
            let supported = a
                .verdicts
                .as_ref()
                .map(|v| v.exponential.supported)
                .unwrap_or(false);
            rejected += (!supported) as usize;
        }
    }
    (rejected, analysed)
}

/// The study as a readable table.
pub fn format_study(s: &CoverageStudy) -> String {
    let mut out = format!(
        "runs: {} (failed: {})\nquantity            95% coverage (noise model)   95% coverage (naive s²(JᵀJ)⁻¹)   RMS of (estimate − truth)/stderr\n",
        s.runs, s.failed
    );
    for (name, c) in [
        ("α", &s.alpha_per_s),
        ("1/α", &s.thermal_delay_s),
        ("ΔSFC1", &s.dsfc1_ppm_per_h),
        ("ΔSFC2", &s.dsfc2_ppm),
    ] {
        out.push_str(&format!(
            "{name:<20}{:>6.1}% ({}/{}){:>22.1}% ({}/{}){:>20.2}\n",
            100.0 * c.fraction(),
            c.covered,
            c.runs,
            100.0 * c.fraction_naive(),
            c.covered_naive,
            c.runs,
            c.rms_z()
        ));
    }
    out.push_str(&format!(
        "exponential and b2 both kept: {:.1}% ({}/{})\n",
        100.0 * s.kept_both as f64 / (s.runs - s.failed).max(1) as f64,
        s.kept_both,
        s.runs - s.failed
    ));
    out
}

/// Fraction of paper-like runs (paper's terms and noise, varied seeds) in
/// which both the exponential term and b2 are kept.
pub fn paper_like_kept(runs: usize, first_seed: u64) -> (usize, usize) {
    let mut kept = 0;
    let mut analysed = 0;
    for k in 0..runs {
        let run = simulate(&SimulationSpec::paper_like(first_seed + k as u64)).to_run("mc.csv");
        if let Ok(a) = analyze_run_owned(run, &Settings::default()) {
            analysed += 1;
            kept += a
                .verdicts
                .as_ref()
                .map(|v| (v.exponential.supported && v.quadratic.supported) as usize)
                .unwrap_or(0);
        }
    }
    (kept, analysed)
}

/// One regime of the estimator study: a simulated run and how many seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Regime {
    pub name: &'static str,
    pub spec: SimulationSpec,
}

/// The regimes of the estimator study: the paper's run, each noise level,
/// time constant and length of the coverage study on its own, and the
/// harder cases: short runs (5000 revolutions), a long time constant
/// (1/α = 8000 s) and high ARW (0.006 deg/√h).
pub fn estimator_regimes() -> Vec<Regime> {
    let paper = SimulationSpec::paper_like(0);
    let with = |name: &'static str, change: &dyn Fn(&mut SimulationSpec)| {
        let mut spec = paper.clone();
        change(&mut spec);
        Regime { name, spec }
    };
    vec![
        with(
            "paper-like (0.4″, 0.002 deg/√h, 2083 s, 19 615 rev)",
            &|_| {},
        ),
        with("white angle noise 0.2″", &|s| {
            s.white_angle_noise_arcsec = 0.2
        }),
        with("white angle noise 0.8″", &|s| {
            s.white_angle_noise_arcsec = 0.8
        }),
        with("ARW 0.0007 deg/√h", &|s| s.arw_deg_per_sqrt_h = 0.0007),
        with("ARW 0.004 deg/√h", &|s| s.arw_deg_per_sqrt_h = 0.004),
        with("1/α = 1000 s", &|s| s.alpha_per_s = 1.0 / 1000.0),
        with("1/α = 4000 s", &|s| s.alpha_per_s = 1.0 / 4000.0),
        with("12 000 revolutions", &|s| s.revolutions = 12_000),
        with("30 000 revolutions", &|s| s.revolutions = 30_000),
        with("short: 5000 revolutions", &|s| s.revolutions = 5000),
        with("long time constant: 1/α = 8000 s", &|s| {
            s.alpha_per_s = 1.0 / 8000.0
        }),
        with("high ARW: 0.006 deg/√h", &|s| {
            s.arw_deg_per_sqrt_h = 0.006
        }),
    ]
}

/// One estimator's record of one quantity over a regime's runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EstimatorRecord {
    pub runs: usize,
    pub covered: usize,
    /// Σ (estimate − truth), Σ (estimate − truth)², Σ z².
    pub sum_error: f64,
    pub sum_error2: f64,
    pub sum_z2: f64,
    /// Σ of the Cramér–Rao variance at the truth (the same for both
    /// estimators; kept per record for the ratio).
    pub sum_bound_variance: f64,
}

impl EstimatorRecord {
    fn add(&mut self, e: &Estimate, truth: f64, bound_variance: f64) {
        let error = e.value - truth;
        if !(error.is_finite() && bound_variance.is_finite()) {
            return;
        }
        self.runs += 1;
        self.covered += e.covers(truth) as usize;
        self.sum_error += error;
        self.sum_error2 += error * error;
        let z = error / e.stderr;
        self.sum_z2 += if z.is_finite() { z * z } else { 0.0 };
        self.sum_bound_variance += bound_variance;
    }

    /// Fraction of the 95% intervals that contain the truth.
    pub fn coverage(&self) -> f64 {
        self.covered as f64 / self.runs.max(1) as f64
    }

    /// RMS of (estimate − truth)/stderr: 1 when the standard errors are right.
    pub fn rms_z(&self) -> f64 {
        (self.sum_z2 / self.runs.max(1) as f64).sqrt()
    }

    /// √(mean squared error) across the runs.
    pub fn spread(&self) -> f64 {
        (self.sum_error2 / self.runs.max(1) as f64).sqrt()
    }

    /// Cramér–Rao variance over the observed mean squared error (1 for an
    /// efficient estimator; above 1 only by chance).
    pub fn efficiency(&self) -> f64 {
        self.sum_bound_variance / self.sum_error2
    }
}

/// Both estimators on one regime: α, ΔSFC1 and ΔSFC2.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RegimeStudy {
    pub name: String,
    pub runs: usize,
    pub failed: usize,
    /// [α, ΔSFC1, ΔSFC2] for the paper's estimate and the maximum-likelihood one.
    pub paper: [EstimatorRecord; 3],
    pub ml: [EstimatorRecord; 3],
    /// Runs whose whitened increments failed the noise-model check.
    pub noise_model_rejected: usize,
}

/// Simulates `runs` seeds of a regime, analyses each with both estimators
/// and compares them with each other and with the Cramér–Rao bound of the
/// simulated noise model.
pub fn estimator_study(regime: &Regime, runs: usize, first_seed: u64) -> RegimeStudy {
    use crate::ml::{cramer_rao_bound, MlParameters};
    let mut study = RegimeStudy {
        name: regime.name.to_string(),
        ..RegimeStudy::default()
    };
    for k in 0..runs {
        let mut spec = regime.spec.clone();
        spec.seed = first_seed + k as u64;
        study.runs += 1;
        let run = simulate(&spec).to_run("mc.csv");
        let Ok(a) = analyze_run_owned(run, &Settings::default()) else {
            study.failed += 1;
            continue;
        };
        let (Some(paper), Some(ml)) = (a.uncertainty, a.ml.as_ref()) else {
            study.failed += 1;
            continue;
        };
        let Some(ml_u) = ml.uncertainty else {
            study.failed += 1;
            continue;
        };
        // The truth in the coefficients of Eq. (7), through Eq. (10).
        let omega = a.rotation_rate_arcsec_s;
        let b2 = spec.dsfc1_ppm_per_h * omega / (2.0 * 3600.0 * 1e6);
        let b3 = -spec.dsfc2_ppm * omega / (spec.alpha_per_s * 1e6);
        let truth = MlParameters {
            b1_arcsec_per_s: 0.0,
            b2_arcsec_per_s2: b2,
            b3_arcsec: b3,
            alpha_per_s: spec.alpha_per_s,
        };
        let q = (spec.arw_deg_per_sqrt_h * 60.0).powi(2);
        let Ok(c) = cramer_rao_bound(
            &a.time_s,
            &a.period_s,
            &truth,
            spec.white_angle_noise_arcsec,
            q,
        ) else {
            study.failed += 1;
            continue;
        };
        let quadratic_form = |g: [f64; 4]| {
            let mut v = 0.0;
            for i in 0..4 {
                for j in 0..4 {
                    v += g[i] * c[i][j] * g[j];
                }
            }
            v
        };
        let bound = [
            c[3][3],
            quadratic_form([0.0, 2.0 * 3600.0 * 1e6 / omega, 0.0, 0.0]),
            quadratic_form([0.0, 0.0, -spec.alpha_per_s * 1e6 / omega, -b3 * 1e6 / omega]),
        ];
        let truths = [spec.alpha_per_s, spec.dsfc1_ppm_per_h, spec.dsfc2_ppm];
        for (k, (p, m)) in [
            (paper.alpha_per_s, ml_u.alpha_per_s),
            (paper.dsfc1_ppm_per_h, ml_u.dsfc1_ppm_per_h),
            (paper.dsfc2_ppm, ml_u.dsfc2_ppm),
        ]
        .into_iter()
        .enumerate()
        {
            study.paper[k].add(&p, truths[k], bound[k]);
            study.ml[k].add(&m, truths[k], bound[k]);
        }
        study.noise_model_rejected += (!ml.fit.whiteness.noise_model_holds) as usize;
    }
    study
}

/// The estimator study as a readable table: per regime and quantity, each
/// estimator's 95% coverage, RMS z, spread and efficiency, and the ratio of
/// the spreads.
pub fn format_estimator_study(studies: &[RegimeStudy]) -> String {
    let mut out = String::from(
        "regime / quantity              paper: coverage  RMS z  efficiency | ML: coverage  RMS z  efficiency | spread ML/paper\n",
    );
    for s in studies {
        out.push_str(&format!(
            "{} ({} runs, {} failed, noise model rejected in {})\n",
            s.name, s.runs, s.failed, s.noise_model_rejected
        ));
        for (k, name) in ["α", "ΔSFC1", "ΔSFC2"].iter().enumerate() {
            let (p, m) = (&s.paper[k], &s.ml[k]);
            out.push_str(&format!(
                "  {name:<29}{:>14.1}% {:>6.2} {:>11.2} | {:>11.1}% {:>6.2} {:>11.2} | {:>8.2}\n",
                100.0 * p.coverage(),
                p.rms_z(),
                p.efficiency(),
                100.0 * m.coverage(),
                m.rms_z(),
                m.efficiency(),
                m.spread() / p.spread()
            ));
        }
    }
    out
}

/// How often one quantity's 95% interval held the truth.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct IntervalCoverage {
    pub covered: usize,
    pub trials: usize,
}

impl IntervalCoverage {
    fn add(&mut self, interval: Option<[f64; 2]>, truth: f64) {
        if let Some([lo, hi]) = interval {
            self.trials += 1;
            self.covered += (lo <= truth && truth <= hi) as usize;
        }
    }

    pub fn fraction(&self) -> f64 {
        self.covered as f64 / self.trials.max(1) as f64
    }
}

/// The campaign study: each simulated gyro's nonlinearity, asymmetry,
/// temperature coefficient and run-to-run σ of the scale factor, and the
/// pooled ΔSFC1 with its between-run sd, against their truth.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CampaignStudy {
    pub campaigns: usize,
    pub gyros: usize,
    pub runs: usize,
    pub failed_runs: usize,
    pub nonlinearity_ppm: IntervalCoverage,
    pub asymmetry_ppm: IntervalCoverage,
    pub temperature_coefficient_ppm_per_c: IntervalCoverage,
    pub between_run_sd_ppm: IntervalCoverage,
    pub dsfc1_pooled: IntervalCoverage,
    pub dsfc1_between_run_sd: IntervalCoverage,
}

/// Simulates `campaigns` campaigns like `spec` (seeds from `spec.seed` on),
/// analyses every file as the command line does (comment-line metadata,
/// screening, analysis, campaign) and counts the intervals that hold the
/// truth.
pub fn campaign_study(spec: &CampaignSpec, campaigns: usize) -> CampaignStudy {
    let settings = Settings::default();
    let mapping = ColumnMapping::default();
    let mut study = CampaignStudy {
        campaigns,
        ..Default::default()
    };
    for k in 0..campaigns {
        let mut spec = spec.clone();
        spec.seed = spec.seed.wrapping_add(k as u64);
        spec.base.seed = spec.seed;
        let files = simulate_campaign(&spec);
        let mut runs = Vec::new();
        for f in &files {
            study.runs += 1;
            match campaign_file(&f.name, f.csv.as_bytes(), None, &mapping, &settings) {
                Ok((run, _)) => runs.push(run),
                Err(_) => study.failed_runs += 1,
            }
        }
        let c = campaign(runs, Vec::new());
        for g in &c.gyros {
            study.gyros += 1;
            let ci = |e: Option<Estimate>| e.map(|e| e.ci95);
            study
                .nonlinearity_ppm
                .add(ci(g.nonlinearity_ppm), spec.nonlinearity_ppm);
            study
                .asymmetry_ppm
                .add(ci(g.asymmetry_ppm), spec.asymmetry_ppm);
            study.temperature_coefficient_ppm_per_c.add(
                ci(g.temperature_coefficient_ppm_per_c),
                spec.temperature_coefficient_ppm_per_c,
            );
            study
                .between_run_sd_ppm
                .add(ci(g.between_run_sd_ppm), spec.between_run_sd_ppm);
            let dsfc1 = g
                .pooled
                .iter()
                .find(|(term, _)| *term == "dsfc1_ppm_per_h")
                .and_then(|(_, p)| *p);
            study
                .dsfc1_pooled
                .add(dsfc1.map(|p| p.ci95), spec.base.dsfc1_ppm_per_h);
            study.dsfc1_between_run_sd.add(
                dsfc1.map(|p| p.between_run_sd_ci95),
                spec.dsfc1_between_run_sd_ppm_per_h,
            );
        }
    }
    study
}

/// The campaign study as text, one line per quantity.
pub fn format_campaign_study(s: &CampaignStudy) -> String {
    let line = |name: &str, c: &IntervalCoverage| {
        if c.trials == 0 {
            return format!("  {name:<44}     –  (the design does not give it)\n");
        }
        format!(
            "  {name:<44} {:>5.1}%  ({}/{})\n",
            100.0 * c.fraction(),
            c.covered,
            c.trials
        )
    };
    let mut out = format!(
        "{} campaigns, {} gyros, {} runs ({} failed); 95% intervals holding the truth:\n",
        s.campaigns, s.gyros, s.runs, s.failed_runs
    );
    out.push_str(&line(
        "nonlinearity_ppm (t, n − p dof)",
        &s.nonlinearity_ppm,
    ));
    out.push_str(&line("asymmetry_ppm (t)", &s.asymmetry_ppm));
    out.push_str(&line(
        "temperature_coefficient_ppm_per_c (t)",
        &s.temperature_coefficient_ppm_per_c,
    ));
    out.push_str(&line("between_run_sd_ppm (χ²)", &s.between_run_sd_ppm));
    out.push_str(&line(
        "dsfc1_ppm_per_h pooled (Knapp–Hartung)",
        &s.dsfc1_pooled,
    ));
    out.push_str(&line(
        "dsfc1_ppm_per_h between_run_sd (Q-profile)",
        &s.dsfc1_between_run_sd,
    ));
    out
}
