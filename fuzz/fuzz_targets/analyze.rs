//! Arbitrary bytes → `analyze_file` (with K_n given, and without) →
//! `report_of` → `to_json`, plus the text report and the series CSV.
//!
//! Invariants: no panic, no hang; the JSON report is valid JSON.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlg_sfc::settings::Settings;
use rlg_sfc::ingest::ColumnMapping;
use rlg_sfc::pipeline::analyze_file;
use rlg_sfc::report::report_of;
use rlg_sfc::report::{series_csv, text_report};

fuzz_target!(|data: &[u8]| {
    let mapping = ColumnMapping::default();
    let with_kn = Settings {
        kn_pulse_per_arcsec: Some(2.1442501069),
        theta_deg: 1.0,
        ..Settings::default()
    };
    let without_kn = Settings {
        kn_pulse_per_arcsec: None,
        theta_deg: 1.0,
        ..Settings::default()
    };
    let outcomes = [
        analyze_file("fuzz.csv", data, &mapping, &with_kn),
        analyze_file("fuzz.csv", data, &mapping, &without_kn),
    ];
    let report = report_of(outcomes.iter());
    let json = report.to_json();
    let parsed: serde_json::Value = serde_json::from_str(&json).expect("the JSON report parses");
    assert!(parsed.is_object());
    let _ = text_report(&report);
    for outcome in &outcomes {
        match outcome {
            Ok(a) => {
                let _ = series_csv(a);
            }
            Err(e) => assert!(!e.to_string().is_empty()),
        }
    }
});
