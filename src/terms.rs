//! Eq. (10): the scale-factor change terms from the fitted coefficients,
//! and ΔSFC(t) as a function of time — the one place both are written, for
//! the analysis, its uncertainty and the saved model alike.
//!
//! | term | definition | unit |
//! |---|---|---|
//! | ΔSFC0 | b1/Ω_r | ppm (relative to the run's mean output) |
//! | ΔSFC1 | 2 b2/Ω_r | ppm/h |
//! | ΔSFC2 | −α b3/Ω_r | ppm |
//! | 1/α | thermal delay time | s |
//! | dθ/dt | ΔSFC1/(−sin θ) | arcsec/h |
//!
//! with Ω_r = 1 296 000·n/Σ T_i (arcsec/s) and
//! `ΔSFC(t) = ΔSFC0 + ΔSFC1·t + ΔSFC2·e^(−αt)`, t from the start of the run.

use crate::fit::ExpPolyFit;
use crate::units::ARCSEC_PER_RAD;
use serde::{Deserialize, Serialize};

/// Terms of the scale-factor change (Eq. 10) from one fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SfcTerms {
    /// ΔSFC0 = b1/Ω_r (ppm), relative to the run's mean.
    pub dsfc0_ppm: f64,
    /// ΔSFC1 = 2 b2/Ω_r (ppm/h).
    pub dsfc1_ppm_per_h: f64,
    /// ΔSFC2 = −α b3/Ω_r (ppm).
    pub dsfc2_ppm: f64,
    /// α (1/s).
    pub alpha_per_s: f64,
    /// 1/α (s).
    pub thermal_delay_s: f64,
    /// dθ/dt = ΔSFC1/(−sin θ) (arcsec/h).
    pub dtheta_arcsec_per_h: f64,
}

impl SfcTerms {
    /// Eq. (10) from a fit, with Ω_r in arcsec/s and θ in degrees.
    pub fn from_fit(fit: &ExpPolyFit, rotation_rate_arcsec_s: f64, theta_deg: f64) -> Self {
        Self::from_coefficients(
            fit.b1_arcsec_per_s,
            fit.b2_arcsec_per_s2,
            fit.b3_arcsec,
            fit.alpha_per_s,
            rotation_rate_arcsec_s,
            theta_deg,
        )
    }

    /// Eq. (10) from b1 (arcsec/s), b2 (arcsec/s²), b3 (arcsec), α (1/s).
    pub fn from_coefficients(
        b1_arcsec_per_s: f64,
        b2_arcsec_per_s2: f64,
        b3_arcsec: f64,
        alpha_per_s: f64,
        rotation_rate_arcsec_s: f64,
        theta_deg: f64,
    ) -> Self {
        let dsfc1_per_h = 2.0 * b2_arcsec_per_s2 / rotation_rate_arcsec_s * 3600.0;
        SfcTerms {
            dsfc0_ppm: b1_arcsec_per_s / rotation_rate_arcsec_s * 1e6,
            dsfc1_ppm_per_h: dsfc1_per_h * 1e6,
            dsfc2_ppm: -alpha_per_s * b3_arcsec / rotation_rate_arcsec_s * 1e6,
            alpha_per_s,
            thermal_delay_s: 1.0 / alpha_per_s,
            dtheta_arcsec_per_h: dsfc1_per_h / -theta_deg.to_radians().sin() * ARCSEC_PER_RAD,
        }
    }

    /// The function of time these terms define (Eq. 10).
    pub fn model(&self) -> DsfcModel {
        DsfcModel {
            dsfc0_ppm: self.dsfc0_ppm,
            dsfc1_ppm_per_h: self.dsfc1_ppm_per_h,
            dsfc2_ppm: self.dsfc2_ppm,
            alpha_per_s: self.alpha_per_s,
        }
    }

    /// ΔSFC(t) in ppm (Eq. 10), split into (constant, linear, exponential).
    pub fn at(&self, t_s: f64) -> (f64, f64, f64) {
        self.model().at(t_s)
    }
}

/// ΔSFC(t) of Eq. (10): the three terms and α, as a saved model carries them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DsfcModel {
    pub dsfc0_ppm: f64,
    pub dsfc1_ppm_per_h: f64,
    pub dsfc2_ppm: f64,
    pub alpha_per_s: f64,
}

impl DsfcModel {
    /// ΔSFC(t) in ppm, split into (constant, linear, exponential).
    pub fn at(&self, t_s: f64) -> (f64, f64, f64) {
        (
            self.dsfc0_ppm,
            self.dsfc1_ppm_per_h * t_s / 3600.0,
            self.dsfc2_ppm * (-self.alpha_per_s * t_s).exp(),
        )
    }

    /// ΔSFC(t) in ppm.
    pub fn total_ppm(&self, t_s: f64) -> f64 {
        let (constant, linear, exponential) = self.at(t_s);
        constant + linear + exponential
    }
}

/// The six quantities a run's analysis reports for Eq. (10), in the order
/// of its tables: their keys (as in the JSON report), labels and units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Term {
    Alpha,
    ThermalDelay,
    Dsfc0,
    Dsfc1,
    Dsfc2,
    Dtheta,
}

impl Term {
    /// Every term, in the report's order.
    pub const ALL: [Term; 6] = [
        Term::Alpha,
        Term::ThermalDelay,
        Term::Dsfc0,
        Term::Dsfc1,
        Term::Dsfc2,
        Term::Dtheta,
    ];

    /// The key of the JSON report (`dsfc1_ppm_per_h`).
    pub fn key(self) -> &'static str {
        match self {
            Term::Alpha => "alpha_per_s",
            Term::ThermalDelay => "thermal_delay_s",
            Term::Dsfc0 => "dsfc0_ppm",
            Term::Dsfc1 => "dsfc1_ppm_per_h",
            Term::Dsfc2 => "dsfc2_ppm",
            Term::Dtheta => "dtheta_arcsec_per_h",
        }
    }

    /// The term of a key.
    pub fn from_key(key: &str) -> Option<Term> {
        Term::ALL.into_iter().find(|t| t.key() == key)
    }

    /// The label as the page and the reports write it.
    pub fn label(self) -> &'static str {
        match self {
            Term::Alpha => "α",
            Term::ThermalDelay => "1/α",
            Term::Dsfc0 => "ΔSFC0",
            Term::Dsfc1 => "ΔSFC1",
            Term::Dsfc2 => "ΔSFC2",
            Term::Dtheta => "dθ",
        }
    }

    /// The unit.
    pub fn unit(self) -> &'static str {
        match self {
            Term::Alpha => "1/s",
            Term::ThermalDelay => "s",
            Term::Dsfc0 => "ppm",
            Term::Dsfc1 => "ppm/h",
            Term::Dsfc2 => "ppm",
            Term::Dtheta => "arcsec/h",
        }
    }

    /// Position in [`Term::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}
