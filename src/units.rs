//! Units and constants of the paper's definitions.
//!
//! deg/h and arcsec/s are numerically identical (3600″ per degree, 3600 s
//! per hour), so an output rate ω (deg/h) times a period (s) is an angle in
//! arcsec, and Θ/t mixes freely with ω.

/// Arcseconds in one revolution (360·3600).
pub const ARCSEC_PER_REV: f64 = 1_296_000.0;
/// Arcseconds per radian.
pub const ARCSEC_PER_RAD: f64 = 206_264.806_247_096_36;
/// Seconds per hour (also arcsec per degree).
pub const SECONDS_PER_HOUR: f64 = 3600.0;
/// Parts per million.
pub const PPM: f64 = 1e6;
/// The Earth's sidereal rate Ω_E (deg/h): 7.292 115e-5 rad/s (here so
/// that the simulator, below [`crate::earth`], shares it).
pub const EARTH_RATE_DEG_H: f64 = 15.041_067;
