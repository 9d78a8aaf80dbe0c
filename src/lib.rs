//! # rlg-sfc
//!
//! Scale-factor change analysis of constant-rate-biased ring laser gyros,
//! after Qin, Huang & Wang, "Feature analysis of the scale factor variation
//! on a constant rate biased ring laser gyro", Chinese Optics Letters 5(2),
//! 2007.
//!
//! A run (one sample per 360° turntable revolution: pulse count N, period T)
//! goes through the paper's pipeline: output rate (Eq. 4) → minus the mean →
//! angle-time curve Θ(t) (Eq. 6) → fit `Θ = b0 + b1 t + b2 t² + b3 e^(−αt)`
//! (Eq. 7) → ΔSFC0, ΔSFC1, ΔSFC2, α (Eq. 10), the thermal delay time 1/α and
//! the installation-angle drift dθ per hour → corrected output (Fig. 4b).
//!
//! The core ([`ingest`], [`analysis`], [`fit`], [`report`], [`simulate`],
//! [`plot`]) is pure Rust with no wasm, DOM or CLI types; the command-line
//! tool (`src/bin/rlg-sfc.rs`) and the page's bindings (`web`, wasm32 only)
//! are thin shells around it.
//!
//! ```
//! use rlg_sfc::{analysis, ingest, simulate};
//! let spec = simulate::SimulationSpec::paper_like(1); // 19615 revolutions, 8 h
//! let csv = simulate::simulate(&spec).to_csv();
//! let run = ingest::read_run("example.csv", csv.as_bytes(), &Default::default()).unwrap();
//! let result = analysis::analyze(&run, &analysis::Settings::default()).unwrap();
//! assert!(result.terms.thermal_delay_s > 1000.0 && result.terms.thermal_delay_s < 4000.0);
//! ```

pub mod allan;
pub mod analysis;
pub mod defects;
pub mod error;
pub mod exp;
pub mod fit;
pub mod html;
pub mod ingest;
pub mod ml;
pub mod model;
pub mod parallel;
pub mod passes;
pub mod pipeline;
pub mod plot;
pub mod report;
pub mod session;
pub mod simulate;
pub mod uncertainty;
pub mod validation;

#[cfg(target_arch = "wasm32")]
pub mod web;

pub use error::{Error, Result};

/// Reproducible pseudo-random bits for the unit tests' generated cases.
#[cfg(test)]
pub(crate) mod test_rng {
    /// Marsaglia's xorshift64 from `seed` (not zero).
    pub(crate) fn xorshift64(seed: u64) -> impl FnMut() -> u64 {
        let mut state = seed;
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        }
    }
}
