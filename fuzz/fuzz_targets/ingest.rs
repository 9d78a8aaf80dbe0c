//! Arbitrary bytes → `read_run` with the default column mapping.
//!
//! Invariants: no panic; on success every period is finite and positive,
//! counts/rates/lines have one entry per revolution; every error renders.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlg_sfc::ingest::{read_run, ColumnMapping};

fuzz_target!(|data: &[u8]| {
    match read_run("fuzz.csv", data, &ColumnMapping::default()) {
        Ok(run) => {
            let n = run.len();
            assert_eq!(run.line.len(), n);
            assert!(run.period_s.iter().all(|p| p.is_finite() && *p > 0.0));
            if let Some(c) = &run.count {
                assert_eq!(c.len(), n);
                assert!(c.iter().all(|v| v.is_finite()));
            }
            if let Some(r) = &run.rate_deg_h {
                assert_eq!(r.len(), n);
                assert!(r.iter().all(|v| v.is_finite()));
            }
            if let Some(t) = &run.file_time_s {
                assert_eq!(t.len(), n);
            }
        }
        Err(e) => {
            assert!(!e.to_string().is_empty());
            assert!(!e.expected.is_empty());
        }
    }
});
