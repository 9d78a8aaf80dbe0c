//! Monte Carlo check of the uncertainties and verdicts: simulate runs with
//! known terms, analyse them, and count how often the 95% intervals contain
//! the truth — under the two-component noise model and, side by side, for
//! the naive `s²(JᵀJ)⁻¹` intervals.
//!
//! `rlg-sfc validate --runs 200` runs the full study; the test suite runs a
//! small version with a loose band.

use crate::pipeline::analyze_run_owned;
use crate::settings::Settings;
use crate::simulate::{simulate, SimulationSpec};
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
