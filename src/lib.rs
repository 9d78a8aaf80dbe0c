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
//! # The stages, in the paper's order
//!
//! Each stage owns one output type; numbers live in the lower layers and
//! words only in the presentation layer. A module uses only its own or lower
//! layers (held by `tests/layering.rs`; docs/DESIGN.md §4).
//!
//! | stage | module | in → out |
//! |---|---|---|
//! | 1 | [`ingest`] | CSV bytes → [`ingest::Run`] (delimiters, headers, units, rejections) |
//! | 2 | [`screening`] | `Run` → [`screening::Screening`]: missed triggers, spikes, resets, gaps, rate changes |
//! | 3 | [`series`] | Eq. 4 and 6: ω_i, t_i, Ω_m, Θ_i |
//! | 4 | [`fit`] | Eq. 7: Θ(t) = b0 + b1 t + b2 t² + b3 e^(−αt) → [`fit::ExpPolyFit`] |
//! | 5 | [`terms`] | Eq. 10: ΔSFC0, ΔSFC1, ΔSFC2, 1/α, dθ → [`terms::SfcTerms`] |
//! | | [`earth`] | the Earth rate Ω_E·sin φ, the bias Ω_m − Ω_e and its tilt; the lock-in term of Eq. 1 |
//! | 6 | [`uncertainty`] | noise model, covariance, intervals, verdicts |
//! | | [`thermal`] | temperature: τ_T of a first-order response; ΔSFC(T, Ṫ) fitted on Θ and compared with Eq. 7 |
//! | 7 | [`allan`] | Allan deviation before and after the correction |
//! | | [`analysis`] | stages 3–7 on one run → [`analysis::RunAnalysis`] |
//! | | [`model`] | a saved ΔSFC(t) model and the correction of another run |
//! | | [`pipeline`] | the one orchestrator: file → screening → analysis or correction |
//! | | [`campaign`] | many runs of one or more gyros → nonlinearity, asymmetry, temperature coefficient, pooled terms |
//! | | [`validation`] | the Monte Carlo coverage studies on [`simulate`]d runs and campaigns |
//! | | [`plan`] | the next run's duration: predicted σ of each term (the Cramér–Rao bound) against duration |
//! | | [`watch`] | a run still being written: the rows so far analysed, the targets met or the time until they are |
//!
//! Below the stages: [`units`], [`format`] (the one number formatter),
//! [`stats`] (medians), [`error`] ([`Error`] with an [`ErrorKind`] and the
//! file, line, column and value), [`settings`] (K_n, θ and their check),
//! the loops' helpers [`passes`], [`parallel`], [`exp`], and Brent's
//! minimisation [`optimize`].
//! Above them, the presentation: [`report`] (JSON, text table, series CSV),
//! [`fleet`] (the campaign's table and the one-row-per-run export, CSV and Parquet),
//! [`plot`] (the figures, over any plotters backend), [`html`] (the
//! self-contained report) and [`session`] (the page's state and views).
//! The shells are thin: the command-line tool (`src/bin/rlg-sfc.rs`) and
//! the page's bindings (`web`, wasm32 only).
//!
//! ```
//! use rlg_sfc::{ingest, pipeline, settings::Settings, simulate};
//! let spec = simulate::SimulationSpec::paper_like(1); // 19615 revolutions, 8 h
//! let csv = simulate::simulate(&spec).to_csv();
//! let run = ingest::read_run("example.csv", csv.as_bytes(), &Default::default()).unwrap();
//! let result = pipeline::analyze_run(&run, &Settings::default()).unwrap();
//! assert!(result.terms.thermal_delay_s > 1000.0 && result.terms.thermal_delay_s < 4000.0);
//! ```

// `!(x > 0.0)` is the NaN-rejecting test throughout: a NaN fails every
// comparison, so it lands on the refusing side, which a `partial_cmp`
// match would spell out at length and hide.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

// Leaf modules: constants, numbers, errors, settings, loops.
pub mod error;
pub mod exp;
pub mod optimize;
pub mod format;
pub mod parallel;
pub mod passes;
pub mod provenance;
pub mod settings;
pub mod stats;
pub mod units;

// The stages, in the paper's order.
pub mod input;
#[cfg(not(target_arch = "wasm32"))]
pub mod output;
pub mod ingest;
pub mod simulate;
pub mod screening;
pub mod series;
pub mod fit;
pub mod ml;
pub mod terms;
pub mod earth;
pub mod uncertainty;
pub mod thermal;
pub mod allan;
pub mod analysis;
pub mod model;
pub mod pipeline;
pub mod campaign;
pub mod validation;
pub mod plan;
pub mod watch;

// Presentation.
pub mod report;
pub mod fleet;
pub mod campaign_figures;
pub mod campaign_view;
pub mod plot;
pub mod html;
pub mod session;

#[cfg(target_arch = "wasm32")]
pub mod web;

pub use error::{Error, ErrorKind, Result};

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
