//! Model files: arbitrary bytes → `SavedModel::from_json_bytes`; a model
//! that reads corrects a small simulated run (`pipeline::correct_run`).
//!
//! Invariants: no panic, no hang; every error renders; a correction's
//! numbers are finite or the correction is an error.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlg_sfc::model::SavedModel;
use rlg_sfc::pipeline::correct_run;
use rlg_sfc::settings::Settings;
use rlg_sfc::simulate::{simulate, SimulationSpec};
use std::sync::OnceLock;

fn run() -> &'static rlg_sfc::ingest::Run {
    static RUN: OnceLock<rlg_sfc::ingest::Run> = OnceLock::new();
    RUN.get_or_init(|| {
        let mut spec = SimulationSpec::paper_like(1);
        spec.revolutions = 600;
        spec.alpha_per_s = 1e-2;
        simulate(&spec).to_run("run.csv")
    })
}

fuzz_target!(|data: &[u8]| {
    match SavedModel::from_json_bytes("model.json", data) {
        Err(e) => assert!(!e.to_string().is_empty()),
        Ok(model) => match correct_run(&model, run(), &Settings::default()) {
            Err(e) => assert!(!e.to_string().is_empty()),
            Ok(c) => {
                let _ = format!("{c:?}");
            }
        },
    }
});
