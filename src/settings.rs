//! The parameters a user sets — the nominal scale factor K_n and the
//! installation angle θ — and the one check of both, shared by the
//! analysis, the command line and the page; and the turntable's
//! [`Direction`], which a file's comment line, a campaign's manifest or the
//! sign of the counts gives.

use serde::Serialize;

/// The paper's installation angle (deg), the default θ.
pub const PAPER_THETA_DEG: f64 = 1.0;

/// Smallest |θ| (deg) accepted: below it dθ/dt = ΔSFC1/(−sin θ) is not a
/// meaningful number (and sin θ underflows towards 1e-320).
pub const MIN_THETA_DEG: f64 = 1e-6;

/// Which estimate of the ΔSFC terms fills the report's top-level numbers,
/// the saved model and the correction (both are always computed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Estimator {
    /// The paper's: unweighted least squares of Θ(t) (Eq. 7).
    #[default]
    Paper,
    /// Maximum likelihood of the increments of Θ under the white angle
    /// noise + angle random walk model (docs/DESIGN.md §3): the same terms,
    /// about half the spread.
    Ml,
}

impl Estimator {
    /// The name used in the report and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Estimator::Paper => "paper",
            Estimator::Ml => "ml",
        }
    }

    /// The estimator of a [`name`](Estimator::name).
    pub fn from_name(name: &str) -> Option<Estimator> {
        [Estimator::Paper, Estimator::Ml]
            .into_iter()
            .find(|e| e.name() == name)
    }
}

/// Parameters the user sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Settings {
    /// Nominal scale factor K_n (pulse/arcsec); overrides the file's.
    pub kn_pulse_per_arcsec: Option<f64>,
    /// Installation angle θ (deg) for dθ/dt; the paper uses 1°.
    pub theta_deg: f64,
    /// Which estimate the report, the model and the correction use.
    pub estimator: Estimator,
    /// Latitude φ of the test site (deg, −90 to 90) for the Earth rate
    /// Ω_E·sin φ; overrides a `# latitude = …` line in the file.
    pub latitude_deg: Option<f64>,
    /// Lock-in threshold Ω₁/K (deg/h) for the neglected term of Eq. (1).
    pub lock_in_deg_h: Option<f64>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            kn_pulse_per_arcsec: None,
            theta_deg: PAPER_THETA_DEG,
            estimator: Estimator::Paper,
            latitude_deg: None,
            lock_in_deg_h: None,
        }
    }
}

/// Where the K_n used came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KnSource {
    /// Given by the user (command line or page field).
    User,
    /// A `# kn = …` comment line in the file.
    File,
    /// Not needed: the run gives rates in deg/h.
    NotNeeded,
}

/// Why a setting cannot be used, in words for the user.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SettingProblem {
    /// K_n is not a positive finite number.
    Kn(f64),
    /// θ is not a non-zero angle between −90° and 90°.
    Theta(f64),
    /// The latitude is not an angle from −90° to 90°.
    Latitude(f64),
    /// The lock-in threshold is not a finite number ≥ 0.
    LockIn(f64),
}

impl std::fmt::Display for SettingProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            SettingProblem::Kn(kn) => {
                let tiny = kn > 0.0 && kn < MIN_KN_PULSE_PER_ARCSEC;
                write!(
                    f,
                    "K_n = {} cannot be used; expected a positive scale factor in pulse/arcsec, e.g. 2.1442501069",
                    // As given: a subnormal's digits are not all exact.
                    if tiny {
                        crate::format::given(kn)
                    } else {
                        crate::format::sig(kn, 6)
                    }
                )?;
                if tiny {
                    write!(
                        f,
                        " (at least {} pulse/arcsec, about one pulse per revolution: a smaller K_n is no gyro's)",
                        crate::format::given(MIN_KN_PULSE_PER_ARCSEC)
                    )?;
                }
                Ok(())
            }
            SettingProblem::Theta(theta) => write!(
                f,
                "installation angle θ = {}° cannot be used; expected an angle between {}° and 90° in size, positive or negative (the paper uses 1°)",
                crate::format::sig(theta, 6),
                crate::format::given(MIN_THETA_DEG)
            ),
            SettingProblem::Latitude(latitude) => write!(
                f,
                "latitude = {}° cannot be used; expected the test site's latitude from −90° to 90° (north positive)",
                crate::format::given(latitude)
            ),
            SettingProblem::LockIn(lock_in) => write!(
                f,
                "lock-in threshold = {} deg/h cannot be used; expected a finite threshold Ω₁/K ≥ 0 in deg/h (the paper quotes about 100 deg/h)",
                crate::format::given(lock_in)
            ),
        }
    }
}

/// Whether `kn` (pulse/arcsec) can be a nominal scale factor.
/// Smallest K_n rlg-sfc takes (pulse/arcsec): about one pulse per
/// revolution (1 296 000″). A smaller one, down to a subnormal `1e-320`,
/// is a typing error; the rates it gives overflow.
pub const MIN_KN_PULSE_PER_ARCSEC: f64 = 1e-6;

pub fn check_kn(kn: f64) -> Result<(), SettingProblem> {
    if kn.is_finite() && kn >= MIN_KN_PULSE_PER_ARCSEC {
        Ok(())
    } else {
        Err(SettingProblem::Kn(kn))
    }
}

/// Whether `theta_deg` can be an installation angle.
pub fn check_theta(theta_deg: f64) -> Result<(), SettingProblem> {
    if theta_deg.is_finite() && theta_deg.abs() >= MIN_THETA_DEG && theta_deg.abs() < 90.0 {
        Ok(())
    } else {
        Err(SettingProblem::Theta(theta_deg))
    }
}

/// Whether `latitude_deg` can be a latitude (−90° to 90°).
pub fn check_latitude(latitude_deg: f64) -> Result<(), SettingProblem> {
    if latitude_deg.is_finite() && latitude_deg.abs() <= 90.0 {
        Ok(())
    } else {
        Err(SettingProblem::Latitude(latitude_deg))
    }
}

/// Whether `lock_in_deg_h` can be a lock-in threshold (finite, ≥ 0).
pub fn check_lock_in(lock_in_deg_h: f64) -> Result<(), SettingProblem> {
    if lock_in_deg_h.is_finite() && lock_in_deg_h >= 0.0 {
        Ok(())
    } else {
        Err(SettingProblem::LockIn(lock_in_deg_h))
    }
}

impl Settings {
    /// Every setting checked: the first problem, if any.
    pub fn check(&self) -> Result<(), SettingProblem> {
        if let Some(kn) = self.kn_pulse_per_arcsec {
            check_kn(kn)?;
        }
        check_theta(self.theta_deg)?;
        if let Some(latitude) = self.latitude_deg {
            check_latitude(latitude)?;
        }
        if let Some(lock_in) = self.lock_in_deg_h {
            check_lock_in(lock_in)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_are_checked() {
        assert!(Settings::default().check().is_ok());
        for bad in [0.0, -2.1, f64::NAN, f64::INFINITY, 1e-320, 1e-300, 1e-7] {
            assert!(matches!(check_kn(bad), Err(SettingProblem::Kn(_))), "{bad}");
        }
        assert!(check_kn(1e-6).is_ok() && check_kn(2.1442501069).is_ok());
        let message = SettingProblem::Kn(1e-320).to_string();
        assert!(message.contains("at least 1e-6"), "{message}");
        assert!(message.contains("K_n = 1e-320 "), "{message}");
        for bad in [0.0, 90.0, -90.0, 1e-320, f64::NAN, 1e308] {
            assert!(check_theta(bad).is_err(), "{bad}");
        }
        assert!(check_theta(-1.0).is_ok() && check_theta(89.9).is_ok());
        for bad in [95.0, -90.5, f64::NAN, f64::INFINITY] {
            assert!(
                matches!(check_latitude(bad), Err(SettingProblem::Latitude(_))),
                "{bad}"
            );
        }
        assert!(check_latitude(90.0).is_ok() && check_latitude(-28.2).is_ok());
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            assert!(
                matches!(check_lock_in(bad), Err(SettingProblem::LockIn(_))),
                "{bad}"
            );
        }
        assert!(check_lock_in(0.0).is_ok() && check_lock_in(100.0).is_ok());
        let with = |latitude_deg, lock_in_deg_h| Settings {
            latitude_deg,
            lock_in_deg_h,
            ..Settings::default()
        };
        assert!(with(Some(95.0), None).check().is_err());
        assert!(with(None, Some(-3.0)).check().is_err());
        assert!(with(Some(28.2), Some(100.0)).check().is_ok());
        let message = SettingProblem::Latitude(95.0).to_string();
        assert!(
            message.contains("95") && message.contains("−90° to 90°"),
            "{message}"
        );
        let message = SettingProblem::Theta(1e308).to_string();
        assert!(
            message.contains("1.00000e308") && message.len() < 200,
            "{message}"
        );
    }
}

/// The turntable's sense against the gyro's positive input axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Clockwise: positive counts, the gyro's positive sense.
    Cw,
    /// Counter-clockwise: negative counts.
    Ccw,
}

impl Direction {
    /// `cw`/`clockwise`/`+`/`+1`/`positive` or `ccw`/`counterclockwise`/
    /// `counter-clockwise`/`acw`/`-`/`-1`/`negative`, any case.
    pub fn from_text(text: &str) -> Option<Direction> {
        let raw = text.trim();
        let word = raw.to_lowercase().replace(['-', '_', ' '], "");
        match (raw, word.as_str()) {
            ("-1" | "-", _) => Some(Direction::Ccw),
            (_, "cw" | "clockwise" | "+1" | "+" | "positive") => Some(Direction::Cw),
            (_, "ccw" | "counterclockwise" | "anticlockwise" | "acw" | "negative") => {
                Some(Direction::Ccw)
            }
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Direction::Cw => "cw",
            Direction::Ccw => "ccw",
        }
    }

    /// The direction the sign of the counts gives: negative (held negated)
    /// counts are a counter-clockwise run.
    pub fn of_counts(counts_negated: bool) -> Direction {
        if counts_negated {
            Direction::Ccw
        } else {
            Direction::Cw
        }
    }

    /// s = +1 for cw, −1 for ccw.
    pub fn sign(self) -> f64 {
        match self {
            Direction::Cw => 1.0,
            Direction::Ccw => -1.0,
        }
    }
}

/// What the words of a direction may be, for messages.
pub const DIRECTION_WORDS: &str = "cw or ccw (also clockwise, counter-clockwise, +1, -1)";
