//! The page's bindings in headless Chromium (wasm-bindgen-test).
//!
//! Run by `make test` as
//! `cargo test --target wasm32-unknown-unknown --test web` with
//! wasm-bindgen-test-runner and chromedriver (see .cargo/config.toml and
//! webdriver.json).
#![cfg(target_arch = "wasm32")]

use rlg_sfc::simulate::{simulate, SimulationSpec};
use rlg_sfc::web::WebSession;
use wasm_bindgen::JsCast;
use wasm_bindgen_test::*;

wasm_bindgen_test_configure!(run_in_browser);

fn canvas(width_px: u32, height_px: u32) -> web_sys::HtmlCanvasElement {
    // Sized by `draw`; the arguments document the intended CSS size.
    let document = web_sys::window()
        .and_then(|w| w.document())
        .expect("a document in the test page");
    let canvas: web_sys::HtmlCanvasElement = document
        .create_element("canvas")
        .expect("canvas")
        .dyn_into()
        .expect("is a canvas");
    canvas
        .set_attribute("width", &width_px.to_string())
        .expect("width");
    document
        .body()
        .expect("body")
        .append_child(&canvas)
        .expect("append");
    let _ = height_px;
    canvas
}

fn small_run(seed: u64) -> Vec<u8> {
    let mut spec = SimulationSpec::paper_like(seed);
    spec.revolutions = 3000;
    simulate(&spec).to_csv().into_bytes()
}

#[wasm_bindgen_test]
fn example_is_analysed_and_reported() {
    let mut session = WebSession::new();
    let id = session.add_example();
    let report: serde_json::Value =
        serde_json::from_str(&session.report_json()).expect("report is JSON");
    assert_eq!(report["runs"][0]["revolutions"], 19615);
    let tau = report["runs"][0]["thermal_delay_s"]
        .as_f64()
        .expect("a number");
    assert!(tau > 1000.0 && tau < 4000.0, "1/α = {tau}");
    assert!(session.run_view(id).expect("view").is_object());
}

#[wasm_bindgen_test]
fn a_bad_file_keeps_its_error_and_the_good_one_is_analysed() {
    let mut session = WebSession::new();
    let good = session.add_file("good.csv", small_run(3));
    let bad = session.add_file(
        "bad.csv",
        b"period_s,count\n1.48,2779000\n-1.48,2779000\n1.48,2779001\n".to_vec(),
    );
    let report: serde_json::Value = serde_json::from_str(&session.report_json()).expect("JSON");
    assert_eq!(report["runs"].as_array().map(|a| a.len()), Some(1));
    assert_eq!(report["errors"][0]["file"], "bad.csv");
    assert_eq!(report["errors"][0]["line"], 3);
    let view = session.run_view(bad).expect("view");
    assert!(
        view.is_null() || view.is_undefined(),
        "a failed run has no view"
    );
    assert!(session.run_view(good).expect("view").is_object());
}

#[wasm_bindgen_test]
fn a_file_read_in_chunks_matches_the_file_read_whole() {
    let bytes = small_run(5);
    let mut whole = WebSession::new();
    whole.add_file("run.csv", bytes.clone());
    let mut chunked = WebSession::new();
    chunked
        .upload_begin("run.csv", bytes.len() as f64)
        .expect("size is fine");
    for piece in bytes.chunks(1000) {
        assert!(
            chunked.upload_chunk(piece),
            "a plain file streams to the end"
        );
    }
    assert!(chunked.upload_finish("run.csv").is_some());
    // The same report, and the same provenance (the SHA-256 hashed chunk by
    // chunk as of the whole file) but for the time it was made.
    let without_date = |json: String| {
        let mut v: serde_json::Value = serde_json::from_str(&json).expect("JSON");
        v["provenance"]["created_utc"] = serde_json::Value::Null;
        v
    };
    let (chunked_report, whole_report) = (
        without_date(chunked.report_json()),
        without_date(whole.report_json()),
    );
    assert_eq!(chunked_report, whole_report);
    assert_eq!(
        chunked_report["provenance"]["inputs"][0]["size_bytes"],
        bytes.len()
    );
    assert_eq!(
        chunked_report["provenance"]["inputs"][0]["sha256"]
            .as_str()
            .map(str::len),
        Some(64)
    );

    // A bad row: the reader gives up, and the whole file gives the error.
    let bad = b"period_s,count\n1.48,2779000\n1.48,27x9000\n1.48,2779001\n".to_vec();
    chunked
        .upload_begin("bad.csv", bad.len() as f64)
        .expect("size is fine");
    let streamed = bad.chunks(7).all(|piece| chunked.upload_chunk(piece));
    let id = if streamed {
        chunked.upload_finish("bad.csv")
    } else {
        None
    };
    assert_eq!(id, None, "the page must read this file whole");
    chunked.add_file("bad.csv", bad);
    let report: serde_json::Value = serde_json::from_str(&chunked.report_json()).expect("JSON");
    assert_eq!(report["errors"][0]["line"], 3);
}

/// The page may take the SHA-256 itself (`uploadBeginUnhashed`, the
/// browser's digest): given the right one, the report is the one of the
/// file hashed here; a digest that is not 64 hex digits, or a finish of the
/// other kind, leaves the file to `addFile`.
#[wasm_bindgen_test]
fn a_digest_from_the_page_gives_the_same_provenance() {
    let bytes = small_run(6);
    let mut whole = WebSession::new();
    whole.add_file("run.csv", bytes.clone());
    let whole_report: serde_json::Value = serde_json::from_str(&whole.report_json()).expect("JSON");
    let sha = whole_report["provenance"]["inputs"][0]["sha256"]
        .as_str()
        .expect("sha256")
        .to_string();
    let upload = |session: &mut WebSession| {
        session
            .upload_begin_unhashed("run.csv", bytes.len() as f64)
            .expect("size is fine");
        assert!(bytes.chunks(999).all(|piece| session.upload_chunk(piece)));
    };
    let mut given = WebSession::new();
    upload(&mut given);
    assert!(given
        .upload_finish_hashed("run.csv", &sha.to_uppercase())
        .is_some());
    let mut given_report: serde_json::Value =
        serde_json::from_str(&given.report_json()).expect("JSON");
    let mut whole_report = whole_report;
    for r in [&mut given_report, &mut whole_report] {
        r["provenance"]["created_utc"] = serde_json::Value::Null;
    }
    assert_eq!(given_report, whole_report);

    let mut refused = WebSession::new();
    for digest in ["", "00", &"g".repeat(64), &format!("{sha}0")] {
        upload(&mut refused);
        assert_eq!(
            refused.upload_finish_hashed("run.csv", digest),
            None,
            "{digest:?}"
        );
    }
    upload(&mut refused);
    assert_eq!(refused.upload_finish("run.csv"), None, "begun unhashed");
    refused
        .upload_begin("run.csv", bytes.len() as f64)
        .expect("size is fine");
    assert_eq!(
        refused.upload_finish_hashed("run.csv", &sha),
        None,
        "begun hashed"
    );
    let refused_report: serde_json::Value =
        serde_json::from_str(&refused.report_json()).expect("JSON");
    assert_eq!(
        refused_report["runs"].as_array().map(Vec::len),
        Some(0),
        "nothing was added"
    );
}

#[wasm_bindgen_test]
fn every_figure_draws_on_a_canvas() {
    let mut session = WebSession::new();
    let id = session.add_file("run.csv", small_run(4));
    for figure in [
        "rate",
        "theta4",
        "theta3",
        "sfc-change",
        "corrected",
        "sfc-terms",
        "allan",
    ] {
        let c = canvas(600, 360);
        session
            .draw(
                id,
                figure,
                c.clone().into(),
                600.0,
                360.0,
                2.0,
                false,
                None,
                None,
            )
            .expect(figure);
        assert_eq!(
            (c.width(), c.height()),
            (1200, 720),
            "{figure}: backing store is CSS size × pixel ratio"
        );
        // A time window, drawn from the full-resolution data.
        session
            .draw(
                id,
                figure,
                c.clone().into(),
                600.0,
                360.0,
                1.0,
                true,
                Some(0.5),
                Some(1.0),
            )
            .expect(figure);
    }
    session.add_file("run2.csv", small_run(5));
    session
        .draw_comparison(canvas(800, 360).into(), 800.0, 360.0, 1.0, true)
        .expect("comparison");
    assert!(session
        .draw(
            id,
            "no-such-figure",
            canvas(300, 200).into(),
            300.0,
            200.0,
            1.0,
            false,
            None,
            None
        )
        .is_err());
    // An OffscreenCanvas, as in the page's worker.
    let offscreen = js_sys::eval("new OffscreenCanvas(10, 10)").expect("OffscreenCanvas");
    session
        .draw(
            id, "theta4", offscreen, 500.0, 300.0, 1.0, false, None, None,
        )
        .expect("offscreen");
}

#[wasm_bindgen_test]
fn settings_are_checked_and_reanalyse() {
    let mut session = WebSession::new();
    session.add_file("run.csv", small_run(6));
    let before: serde_json::Value = serde_json::from_str(&session.report_json()).expect("JSON");
    assert!(session
        .set_settings(Some(-1.0), 1.0, "paper", None, None)
        .is_err());
    assert!(session
        .set_settings(None, 0.0, "paper", None, None)
        .is_err());
    assert!(session
        .set_settings(None, 1.0, "bayes", None, None)
        .is_err());
    assert!(session
        .set_settings(None, 1.0, "paper", Some(95.0), None)
        .is_err());
    assert!(session
        .set_settings(None, 1.0, "paper", None, Some(-1.0))
        .is_err());
    assert!(before["runs"][0]["earth"].is_null() && before["runs"][0]["lock_in_ppm"].is_null());
    let problem = WebSession::check_settings(None, 1.0, Some(95.0), None).expect("checked");
    let field = js_sys::Reflect::get(&problem, &"field".into()).expect("field");
    assert_eq!(field.as_string().as_deref(), Some("latitude"));
    session
        .set_settings(None, 2.0, "paper", Some(28.2), Some(100.0))
        .expect("valid settings");
    let after: serde_json::Value = serde_json::from_str(&session.report_json()).expect("JSON");
    assert_eq!(after["runs"][0]["earth"]["latitude_deg"], 28.2);
    assert!(after["runs"][0]["lock_in_ppm"].as_f64().unwrap() > 0.0);
    let ratio = after["runs"][0]["dtheta_arcsec_per_h"].as_f64().unwrap()
        / before["runs"][0]["dtheta_arcsec_per_h"].as_f64().unwrap();
    let expected = 1f64.to_radians().sin() / 2f64.to_radians().sin();
    assert!((ratio - expected).abs() < 1e-9, "{ratio} vs {expected}");
}
