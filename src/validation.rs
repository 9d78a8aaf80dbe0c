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

use crate::analysis::RunAnalysis;
use crate::campaign::{campaign, campaign_file};
use crate::ingest::ColumnMapping;
use crate::ml::{MlFit, MlParameters};
use crate::pipeline::analyze_run_owned;
use crate::settings::Settings;
use crate::simulate::{simulate, simulate_campaign, CampaignSpec, SimulationSpec};
use crate::uncertainty::{Estimate, TermVerdicts, Uncertainties};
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
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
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
    /// |estimate − truth| of every run, for the median.
    #[serde(skip)]
    pub abs_errors: Vec<f64>,
}

impl EstimatorRecord {
    fn add(&mut self, e: &Estimate, truth: f64, bound_variance: f64) {
        self.add_scored(e, truth, bound_variance, e.z_of(truth));
    }

    /// [`Self::add`] with the z given (for the maximum-likelihood estimate:
    /// the signed root of the profile deviance at the truth).
    fn add_scored(&mut self, e: &Estimate, truth: f64, bound_variance: f64, z: f64) {
        let error = e.value - truth;
        if !(error.is_finite() && bound_variance.is_finite()) {
            return;
        }
        self.runs += 1;
        self.covered += e.covers(truth) as usize;
        self.sum_error += error;
        self.sum_error2 += error * error;
        self.sum_z2 += if z.is_finite() { z * z } else { 0.0 };
        self.sum_bound_variance += bound_variance;
        self.abs_errors.push(error.abs());
    }

    /// Fraction of the 95% intervals that contain the truth.
    pub fn coverage(&self) -> f64 {
        self.covered as f64 / self.runs.max(1) as f64
    }

    /// RMS of z: 1 when the intervals are right. z is (estimate − truth)
    /// over the 95% half-width towards the truth, times 1.96
    /// ([`Estimate::z_of`]; (estimate − truth)/stderr for a symmetric
    /// interval) for the paper's estimate, and the signed root of the
    /// profile deviance at the truth for the maximum-likelihood one (whose
    /// intervals are the deviance's: |z| ≤ 1.96 exactly when they cover).
    pub fn rms_z(&self) -> f64 {
        (self.sum_z2 / self.runs.max(1) as f64).sqrt()
    }

    /// √(mean squared error) across the runs.
    pub fn spread(&self) -> f64 {
        (self.sum_error2 / self.runs.max(1) as f64).sqrt()
    }

    /// Median |estimate − truth|: the spread of the bulk of the runs, which
    /// a few runs with α̂ at an end of its range do not move.
    pub fn median_abs_error(&self) -> f64 {
        crate::stats::median(&mut self.abs_errors.clone())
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
    /// Runs whose own verdict says α is not identifiable, [paper, ML]: the
    /// report marks their α and 1/α as such, and the few of them with α̂
    /// far out (at an end of the searched time constants) set most of an
    /// RMS error where the run barely determines α.
    pub alpha_not_identifiable: [usize; 2],
    /// The simulated α (1/s).
    pub alpha_per_s: f64,
    /// Runs whose [`crate::uncertainty::estimator_check`] warned that the
    /// paper's intervals are too narrow, and the paper's [α, ΔSFC2]
    /// intervals that held the truth on the warned runs and on the others.
    pub paper_warned: usize,
    pub paper_covered_warned: [usize; 2],
    pub paper_covered_unwarned: [usize; 2],
}

impl RegimeStudy {
    /// The Cramér–Rao standard deviation of α over α: where it is a large
    /// fraction (tens of per cent) the estimate is far from its asymptotic
    /// normal form (α̂ ranges over factors, b2 trades off against the
    /// exponential) and no estimator attains the bound's variance, while
    /// likelihood intervals can still cover.
    pub fn alpha_bound_relative_sd(&self) -> f64 {
        let r = &self.ml[0];
        (r.sum_bound_variance / r.runs.max(1) as f64).sqrt() / self.alpha_per_s
    }
}

/// Simulates `runs` seeds of a regime, analyses each with both estimators
/// and compares them with each other and with the Cramér–Rao bound of the
/// simulated noise model.
pub fn estimator_study(regime: &Regime, runs: usize, first_seed: u64) -> RegimeStudy {
    use crate::ml::cramer_rao_bound;
    let mut study = RegimeStudy {
        name: regime.name.to_string(),
        alpha_per_s: regime.spec.alpha_per_s,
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
            spec.effective_white_angle_noise_arcsec(),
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
        let ml_z = ml_deviance_z(&a, &ml.fit, &truth);
        for (k, (p, m)) in [
            (paper.alpha_per_s, ml_u.alpha_per_s),
            (paper.dsfc1_ppm_per_h, ml_u.dsfc1_ppm_per_h),
            (paper.dsfc2_ppm, ml_u.dsfc2_ppm),
        ]
        .into_iter()
        .enumerate()
        {
            study.paper[k].add(&p, truths[k], bound[k]);
            study.ml[k].add_scored(&m, truths[k], bound[k], ml_z[k]);
        }
        study.noise_model_rejected += (!ml.fit.whiteness.noise_model_holds) as usize;
        let warned = a
            .estimator_check
            .as_ref()
            .is_some_and(|c| c.warning.is_some());
        study.paper_warned += warned as usize;
        let covered = [
            paper.alpha_per_s.covers(truths[0]) as usize,
            paper.dsfc2_ppm.covers(truths[2]) as usize,
        ];
        let tally = if warned {
            &mut study.paper_covered_warned
        } else {
            &mut study.paper_covered_unwarned
        };
        tally[0] += covered[0];
        tally[1] += covered[1];
        let identifiable = |v: Option<&TermVerdicts>| v.is_some_and(|v| v.alpha_identifiable);
        study.alpha_not_identifiable[0] += !identifiable(a.verdicts.as_ref()) as usize;
        study.alpha_not_identifiable[1] += !identifiable(Some(&ml.verdicts)) as usize;
    }
    study
}

/// The signed roots of the profile deviance of the maximum-likelihood fit at
/// the truth, for α (κ re-maximised, as its interval), ΔSFC1 (b2) and ΔSFC2
/// (α·b3; the sign of ΔSFC2's is flipped, which z² does not see); NaN where
/// one cannot be computed.
fn ml_deviance_z(a: &RunAnalysis, fit: &MlFit, truth: &MlParameters) -> [f64; 3] {
    use crate::ml::{alpha_profile, linear_profile_deviance, LinearQuantity, MlModel};
    let mut increment_arcsec = Vec::with_capacity(a.revolutions());
    let mut previous = 0.0;
    for v in a.theta_arcsec_iter() {
        increment_arcsec.push(v - previous);
        previous = v;
    }
    let range = (
        a.time_constant_range.shortest_s,
        a.time_constant_range.longest_s,
    );
    let (t, p, d) = (&a.time_s, &a.period_s, &increment_arcsec);
    let alpha_z = alpha_profile(MlModel::FourTerm, t, p, d, &[truth.alpha_per_s])
        .ok()
        .and_then(|v| v.first().copied())
        .map(|ll| {
            (fit.alpha_per_s - truth.alpha_per_s).signum()
                * (2.0 * (fit.log_likelihood - ll)).max(0.0).sqrt()
        })
        .unwrap_or(f64::NAN);
    let linear = |q: LinearQuantity, value: f64| {
        linear_profile_deviance(MlModel::FourTerm, t, p, d, range, fit, q, value)
            .unwrap_or(f64::NAN)
    };
    [
        alpha_z,
        linear(LinearQuantity::B2, truth.b2_arcsec_per_s2),
        linear(LinearQuantity::AlphaB3, truth.alpha_per_s * truth.b3_arcsec),
    ]
}

/// The estimator study as a readable table: per regime and quantity, each
/// estimator's 95% coverage, RMS z, spread and efficiency, and the ratio of
/// the spreads.
pub fn format_estimator_study(studies: &[RegimeStudy]) -> String {
    let mut out = String::from(
        "regime / quantity              paper: coverage  RMS z  efficiency | ML: coverage  RMS z  efficiency | spread ML/paper: RMS  median\n",
    );
    for s in studies {
        out.push_str(&format!(
            "{} ({} runs, {} failed, noise model rejected in {}; Cramér–Rao sd of α {:.0}% of α; α not identifiable by its verdict: paper {}, ML {})\n",
            s.name,
            s.runs,
            s.failed,
            s.noise_model_rejected,
            100.0 * s.alpha_bound_relative_sd(),
            s.alpha_not_identifiable[0],
            s.alpha_not_identifiable[1]
        ));
        let scored = s.runs - s.failed;
        let share = |covered: usize, of: usize| {
            if of == 0 {
                "—".to_string()
            } else {
                format!("{:.1}%", 100.0 * covered as f64 / of as f64)
            }
        };
        let (w, u) = (s.paper_warned, scored.saturating_sub(s.paper_warned));
        out.push_str(&format!(
            "  the paper's estimate against ML (Hausman, 1%): warned on {w} of {scored} runs; paper coverage of α, ΔSFC2 on the warned {}, {} and on the others {}, {}\n",
            share(s.paper_covered_warned[0], w),
            share(s.paper_covered_warned[1], w),
            share(s.paper_covered_unwarned[0], u),
            share(s.paper_covered_unwarned[1], u)
        ));
        for (k, name) in ["α", "ΔSFC1", "ΔSFC2"].iter().enumerate() {
            let (p, m) = (&s.paper[k], &s.ml[k]);
            out.push_str(&format!(
                "  {name:<29}{:>14.1}% {:>6.2} {:>11.2} | {:>11.1}% {:>6.2} {:>11.2} | {:>19.2} {:>7.2}\n",
                100.0 * p.coverage(),
                p.rms_z(),
                p.efficiency(),
                100.0 * m.coverage(),
                m.rms_z(),
                m.efficiency(),
                m.spread() / p.spread(),
                m.median_abs_error() / p.median_abs_error()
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
    /// Σz² of z = (estimate − truth)/stderr over the trials scored with one.
    pub sum_z2: f64,
}

impl IntervalCoverage {
    /// One interval, when the estimate gives one (none is no trial).
    fn add(&mut self, interval: Option<[f64; 2]>, truth: f64) {
        if let Some([lo, hi]) = interval {
            self.trials += 1;
            self.covered += (lo <= truth && truth <= hi) as usize;
        }
    }

    /// One run with its z: a run without an interval counts as a miss.
    fn add_scored(&mut self, interval: Option<[f64; 2]>, z: f64, truth: f64) {
        self.trials += 1;
        if let Some([lo, hi]) = interval {
            self.covered += (lo <= truth && truth <= hi) as usize;
        }
        if z.is_finite() {
            self.sum_z2 += z * z;
        }
    }

    pub fn fraction(&self) -> f64 {
        self.covered as f64 / self.trials.max(1) as f64
    }

    pub fn rms_z(&self) -> f64 {
        (self.sum_z2 / self.trials.max(1) as f64).sqrt()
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

// ---------------------------------------------------------------------------
// The thermal model (crate::thermal): coverage of τ_T, c_T, c_Ṫ and the
// correction of one run with another's model.

/// Coverage of the thermal quantities over a set of simulated runs.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ThermalCoverage {
    pub runs: usize,
    pub failed: usize,
    pub tau_t_s: IntervalCoverage,
    pub c_t_ppm_per_c: IntervalCoverage,
    pub c_tdot_ppm_s_per_c: IntervalCoverage,
    /// Runs whose temperature was judged a first-order response.
    pub first_order: usize,
    /// Runs that support the thermal model (lower BIC).
    pub thermal_preferred: usize,
}

/// Thermal runs of the study: the paper-like thermal run
/// ([`crate::simulate::ThermalSpec::paper_like`]) with τ_T of 1000, 2083
/// or 4000 s, a sensor noise of 0.005, 0.01 or 0.02 °C (dithering its
/// 0.01 °C steps), cold, warm or
/// other-ambient starts and 12 000, 19 615 or 30 000 revolutions; with the
/// ambient's ±2 °C cycle (`cycling`, which separates c_T from c_Ṫ) or a
/// steady ambient (the temperature a first-order response, for τ_T).
pub fn thermal_study_specs(runs: usize, first_seed: u64, cycling: bool) -> Vec<SimulationSpec> {
    use crate::simulate::ThermalStart;
    const TAU_S: [f64; 3] = [1000.0, 2083.0, 4000.0];
    const SENSOR_C: [f64; 3] = [0.005, 0.01, 0.02];
    const STARTS: [ThermalStart; 3] = [
        ThermalStart::Cold,
        ThermalStart::Warm,
        ThermalStart::OtherAmbient,
    ];
    const REVOLUTIONS: [usize; 3] = [12_000, 19_615, 30_000];
    (0..runs)
        .map(|k| {
            let mut spec =
                SimulationSpec::paper_like_thermal(first_seed + k as u64, STARTS[(k / 3) % 3]);
            spec.revolutions = REVOLUTIONS[(k / 27) % 3];
            if let Some(th) = spec.thermal.as_mut() {
                th.tau_t_s = TAU_S[k % 3];
                th.sensor_noise_c = SENSOR_C[(k / 9) % 3];
                if !cycling {
                    th.ambient_cycle_c = 0.0;
                }
            }
            spec
        })
        .collect()
}

/// Analyses each thermal run and counts how often the 95% intervals of
/// τ_T, c_T and c_Ṫ hold the simulated values.
pub fn thermal_coverage_study(specs: &[SimulationSpec]) -> ThermalCoverage {
    use crate::thermal::{PreferredModel, ResponseStatus};
    let mut study = ThermalCoverage::default();
    for spec in specs {
        study.runs += 1;
        let Some(truth) = spec.thermal.clone() else {
            study.failed += 1;
            continue;
        };
        let run = simulate(spec).to_run("mc-thermal.csv");
        let Ok(a) = analyze_run_owned(run, &Settings::default()) else {
            study.failed += 1;
            continue;
        };
        let (Some(t), Some(m)) = (&a.temperature, &a.thermal_model) else {
            study.failed += 1;
            continue;
        };
        let z_tau = match (t.tau_t_s, t.tau_t_ci95) {
            (Some(tau), Some([lo, hi])) => {
                (tau / truth.tau_t_s).ln() / ((hi / lo).ln() / (2.0 * crate::uncertainty::Z95))
            }
            _ => f64::NAN,
        };
        study.tau_t_s.add_scored(t.tau_t_ci95, z_tau, truth.tau_t_s);
        for (coverage, e, value) in [
            (
                &mut study.c_t_ppm_per_c,
                &m.uncertainty.c_t_ppm_per_c,
                truth.c_t_ppm_per_c,
            ),
            (
                &mut study.c_tdot_ppm_s_per_c,
                &m.uncertainty.c_tdot_ppm_s_per_c,
                truth.c_tdot_ppm_s_per_c,
            ),
        ] {
            coverage.add_scored(Some(e.ci95), (e.value - value) / e.stderr, value);
        }
        study.first_order += (t.status == ResponseStatus::Fits) as usize;
        study.thermal_preferred += (m.preferred == PreferredModel::Thermal) as usize;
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

/// The thermal study as a readable table.
pub fn format_thermal_study(s: &ThermalCoverage) -> String {
    let mut out = format!(
        "runs: {} (failed: {}); temperature a first-order response: {}; thermal model preferred (BIC): {}\nquantity            95% coverage         RMS of (estimate − truth)/stderr\n",
        s.runs, s.failed, s.first_order, s.thermal_preferred
    );
    for (name, c) in [
        ("τ_T (ln)", &s.tau_t_s),
        ("c_T", &s.c_t_ppm_per_c),
        ("c_Ṫ", &s.c_tdot_ppm_s_per_c),
    ] {
        out.push_str(&format!(
            "{name:<20}{:>6.1}% ({}/{}){:>20.2}\n",
            100.0 * c.fraction(),
            c.covered,
            c.trials,
            c.rms_z()
        ));
    }
    out
}

/// One triple of the cross-run check: the corrected drift (1σ of the
/// moving mean over 1/200 of the run, deg/h, [`crate::model::Correction`])
/// of a warm-restart run and of a run at another ambient, each corrected
/// with the thermal and the time model of a cold-start run, and with its
/// own best fit (the better of its own thermal and time models).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CrossRunCase {
    pub own_best_deg_h: f64,
    pub thermal_from_cold_deg_h: f64,
    pub time_from_cold_deg_h: f64,
    pub uncorrected_deg_h: f64,
}

/// The cross-run check over `triples` seeds: (warm restart, other ambient).
pub fn cross_run_study(triples: usize, first_seed: u64) -> Vec<(CrossRunCase, CrossRunCase)> {
    use crate::model::SavedModel;
    use crate::pipeline::{analyze_run, correct_run};
    use crate::simulate::ThermalStart;
    let settings = Settings::default();
    let run_of = |seed: u64, start: ThermalStart| {
        simulate(&SimulationSpec::paper_like_thermal(seed, start)).to_run("cross.csv")
    };
    let models = |run: &crate::ingest::Run| -> Option<(SavedModel, SavedModel)> {
        let a = analyze_run(run, &settings).ok()?;
        Some((
            SavedModel::from_analysis_thermal(&a)?,
            SavedModel::from_analysis(&a),
        ))
    };
    let drift = |model: &SavedModel, run: &crate::ingest::Run| {
        correct_run(model, run, &settings).map(|c| (c.trend_after_deg_h, c.trend_before_deg_h))
    };
    let case =
        |cold: &(SavedModel, SavedModel), run: &crate::ingest::Run| -> Option<CrossRunCase> {
            let own = models(run)?;
            let (own_thermal, before) = drift(&own.0, run).ok()?;
            let (own_time, _) = drift(&own.1, run).ok()?;
            Some(CrossRunCase {
                own_best_deg_h: own_thermal.min(own_time),
                thermal_from_cold_deg_h: drift(&cold.0, run).ok()?.0,
                time_from_cold_deg_h: drift(&cold.1, run).ok()?.0,
                uncorrected_deg_h: before,
            })
        };
    (0..triples as u64)
        .filter_map(|k| {
            let seed = first_seed + 3 * k;
            let cold = models(&run_of(seed, ThermalStart::Cold))?;
            let warm = case(&cold, &run_of(seed + 1, ThermalStart::Warm))?;
            let other = case(&cold, &run_of(seed + 2, ThermalStart::OtherAmbient))?;
            Some((warm, other))
        })
        .collect()
}

/// The cross-run check as a readable table: medians over the triples of
/// each corrected drift and of its ratio to the run's own best fit.
pub fn format_cross_run_study(cases: &[(CrossRunCase, CrossRunCase)]) -> String {
    let median = |f: &dyn Fn(&CrossRunCase) -> f64, which: usize| {
        crate::stats::median_of(
            cases
                .iter()
                .map(|c| f(if which == 0 { &c.0 } else { &c.1 })),
        )
    };
    let mut out = format!(
        "triples: {} (cold start → warm restart, other ambient); corrected drift = 1σ of the moving mean over 1/200 of the run (deg/h), medians\nrun              uncorrected   own best fit   thermal model (cold)   time model (cold)   thermal/own   time/own   thermal ≤ 1.5× own\n",
        cases.len()
    );
    for (which, name) in [(0, "warm restart"), (1, "other ambient")] {
        let within = cases
            .iter()
            .filter(|c| {
                let c = if which == 0 { &c.0 } else { &c.1 };
                c.thermal_from_cold_deg_h <= 1.5 * c.own_best_deg_h
            })
            .count();
        out.push_str(&format!(
            "{name:<16}{:>12.4}{:>15.4}{:>23.4}{:>20.4}{:>14.2}{:>11.2}{:>12}/{}\n",
            median(&|c| c.uncorrected_deg_h, which),
            median(&|c| c.own_best_deg_h, which),
            median(&|c| c.thermal_from_cold_deg_h, which),
            median(&|c| c.time_from_cold_deg_h, which),
            median(&|c| c.thermal_from_cold_deg_h / c.own_best_deg_h, which),
            median(&|c| c.time_from_cold_deg_h / c.own_best_deg_h, which),
            within,
            cases.len()
        ));
    }
    out
}
