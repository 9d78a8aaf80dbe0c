//! What the integration tests share: relative differences, the report's key
//! lists and the fixtures' folder.
#![allow(dead_code)] // each test crate uses a part

use std::path::PathBuf;

#[cfg(target_os = "linux")]
pub mod measure;

/// |a − b| relative to the larger magnitude; 0 when equal (also for 0, 0).
pub fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

/// The paper's results in every run of the JSON report (docs/DESIGN.md §1).
pub const RESULT_KEYS: [&str; 10] = [
    "revolutions",
    "duration_s",
    "rotation_rate_deg_s",
    "mean_rate_deg_h",
    "dsfc0_ppm",
    "dsfc1_ppm_per_h",
    "dsfc2_ppm",
    "alpha_per_s",
    "thermal_delay_s",
    "dtheta_arcsec_per_h",
];

/// The six quantities each estimate, the ML one and a campaign's pooled
/// repeatability report, as the issues name them (spelled out here, not
/// taken from `campaign::POOLED_TERMS`: the tests check the report against
/// the names it must have, not against itself).
pub const ESTIMATE_KEYS: [&str; 6] = [
    "alpha_per_s",
    "thermal_delay_s",
    "dsfc0_ppm",
    "dsfc1_ppm_per_h",
    "dsfc2_ppm",
    "dtheta_arcsec_per_h",
];

/// The coefficients of a fit (`fit4`, `fit3`) in the JSON report.
pub const FIT_KEYS: [&str; 6] = [
    "b0_arcsec",
    "b1_arcsec_per_s",
    "b2_arcsec_per_s2",
    "b3_arcsec",
    "alpha_per_s",
    "rms_arcsec",
];

/// `tests/fixtures/<case>`.
pub fn fixture_dir(case: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(case)
}
