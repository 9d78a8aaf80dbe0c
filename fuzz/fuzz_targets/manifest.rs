//! Campaign manifests (CSV or JSON) and a run file's campaign comment lines
//! from arbitrary bytes → `read_manifest`, its look-ups, and
//! `meta_of_comments`.
//!
//! Invariants: no panic, no hang; every error renders.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlg_sfc::campaign::{meta_of_comments, read_manifest};

fuzz_target!(|input: &[u8]| {
    let name = if input.first().is_some_and(|b| b & 1 == 1) {
        "manifest.json"
    } else {
        "manifest.csv"
    };
    match read_manifest(name, input) {
        Ok(manifest) => {
            let files = ["run.csv".to_string(), "A/run.csv".to_string(), "B/run.csv".to_string()];
            for f in &files {
                let _ = manifest.entry_for(f);
            }
            for e in manifest.missing(&files) {
                let _ = e.to_string();
            }
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
    match meta_of_comments("run.csv", input) {
        Ok(_) => {}
        Err(e) => {
            let _ = e.to_string();
        }
    }
});
