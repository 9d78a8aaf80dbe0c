//! The page's views of the files named on the command line, as JSON lines:
//! the run list, each run's view (cards, table, notes, warnings) and the
//! comparison across runs, under three settings (the defaults; the
//! maximum-likelihood estimator with a latitude and a lock-in threshold;
//! a K_n and θ = 2°). `scripts/same-outputs.sh` compares two builds' lines
//! byte for byte.
//!
//! `cargo run --release --example session_views -- FILE.csv…`
use rlg_sfc::session::Session;
use rlg_sfc::settings::{Estimator, Settings};

fn main() {
    let files: Vec<String> = std::env::args().skip(1).collect();
    let settings = [
        Settings::default(),
        Settings {
            estimator: Estimator::Ml,
            latitude_deg: Some(40.0),
            lock_in_deg_h: Some(300.0),
            ..Settings::default()
        },
        Settings {
            kn_pulse_per_arcsec: Some(2.1442501069),
            theta_deg: 2.0,
            ..Settings::default()
        },
    ];
    for settings in settings {
        let mut session = Session::new();
        session.set_settings(settings);
        let ids: Vec<u32> = files
            .iter()
            .map(|f| match std::fs::read(f) {
                Ok(bytes) => session.add_file(f, bytes),
                Err(e) => panic!("cannot read {f}: {e}"),
            })
            .collect();
        line(&session.list());
        for id in ids {
            line(&session.run_view(id));
        }
        line(&session.comparison());
    }
}

/// One view as a line of JSON.
fn line(view: &impl serde::Serialize) {
    match serde_json::to_string(view) {
        Ok(json) => println!("{json}"),
        Err(e) => println!("not serialised: {e}"),
    }
}
