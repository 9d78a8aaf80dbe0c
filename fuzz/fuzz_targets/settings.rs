//! K_n and θ as fuzzed inputs, figures at extreme values: the first 16
//! bytes are K_n and θ (two f64, any bit pattern: NaN, ±inf, subnormals,
//! 1e308); a byte picks the figure and its size; the rest is the file →
//! `check_kn`/`check_theta` → `analyze_file` → report → the figure.
//!
//! Invariants: no panic, no hang; a K_n or θ that the check refuses is
//! refused by the analysis too; the JSON report parses.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlg_sfc::ingest::ColumnMapping;
use rlg_sfc::pipeline::analyze_file;
use rlg_sfc::plot::{figure_svg, Figure, Theme};
use rlg_sfc::report::{report_of, text_report};
use rlg_sfc::settings::{check_kn, check_theta, Settings};

fuzz_target!(|input: &[u8]| {
    if input.len() < 17 {
        return;
    }
    let kn = f64::from_le_bytes(input[0..8].try_into().unwrap());
    let theta = f64::from_le_bytes(input[8..16].try_into().unwrap());
    let pick = input[16];
    let data = &input[17..];
    let settings = Settings {
        kn_pulse_per_arcsec: (pick & 0x80 == 0).then_some(kn),
        theta_deg: theta,
        ..Settings::default()
    };
    let outcome = analyze_file("fuzz.csv", data, &ColumnMapping::default(), &settings);
    if let Ok(a) = &outcome {
        if pick & 0x80 == 0 {
            assert!(
                check_kn(kn).is_ok(),
                "K_n {kn} analysed though the check refuses it"
            );
        }
        assert!(
            check_theta(theta).is_ok(),
            "θ {theta} analysed though the check refuses it"
        );
        let figure = Figure::ALL[(pick as usize & 0x7f) % Figure::ALL.len()];
        let (w, h) = match pick % 3 {
            0 => (16, 16),
            1 => (320, 200),
            _ => (4000, 3000),
        };
        let _ = figure_svg(figure, a, w, h, &Theme::light(1.0));
    }
    let report = report_of(std::iter::once(&outcome));
    let json = report.to_json();
    let parsed: serde_json::Value = serde_json::from_str(&json).expect("the JSON report parses");
    assert!(parsed.is_object());
    let _ = text_report(&report);
});
