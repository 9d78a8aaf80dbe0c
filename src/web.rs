//! The page's bindings: the only Rust that touches `wasm_bindgen` and the
//! browser. Everything here is a thin wrapper around
//! [`crate::session::Session`] and [`crate::plot`]; every export returns
//! `Result<_, JsError>` instead of panicking.

use crate::ingest::{check_file_size, RunReader};
use crate::plot::{
    draw_allan, draw_comparison, draw_figure_window, estimated_text_size, Figure, FigureLayout,
    Theme,
};
use crate::provenance::{now_utc, InputFile, InputHasher};
use crate::report::SeriesCsvCursor;
use crate::session::Session;

/// CSS size of an exported figure (drawn at 2×: 1600 × 1000 px).
const EXPORT_CSS_SIZE: (f64, f64) = (800.0, 500.0);
/// Height of its title band (CSS px).
const EXPORT_HEADER_CSS: f64 = 66.0;
/// Backend pixels per device pixel on a canvas: plotters draws at whole
/// backend pixels, so curves land on quarter device pixels (smooth, not
/// stepped).
const OVERSAMPLE: f64 = 4.0;
use crate::settings::Settings;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind, FontTransform,
};
use wasm_bindgen::prelude::*;

/// Installs the panic hook: a panic (there should be none) is logged to the
/// console and shown on the page through `globalThis.rlgSfcPanic(message)`.
#[wasm_bindgen(start)]
pub fn start() {
    std::panic::set_hook(Box::new(|info| {
        console_error_panic_hook::hook(info);
        let message = format!("internal error in rlg-sfc: {info}");
        let global = js_sys::global();
        if let Ok(f) = js_sys::Reflect::get(&global, &JsValue::from_str("rlgSfcPanic")) {
            if let Some(f) = f.dyn_ref::<js_sys::Function>() {
                let _ = f.call1(&JsValue::NULL, &JsValue::from_str(&message));
            }
        }
    }));
}

/// The figure named `figure` and the analysis of run `id`, or why there is
/// none (for the draw calls).
fn figure_of_run<'a>(
    session: &'a Session,
    id: u32,
    figure: &str,
) -> Result<(Figure, &'a crate::analysis::RunAnalysis), JsError> {
    let figure =
        Figure::from_id(figure).ok_or_else(|| JsError::new(&format!("no figure {figure:?}")))?;
    let analysis = session
        .analysis(id)
        .ok_or_else(|| JsError::new("this run has no analysis"))?;
    Ok((figure, analysis))
}

fn to_js<T: serde::Serialize>(value: &T) -> Result<JsValue, JsError> {
    let serializer = serde_wasm_bindgen::Serializer::new().serialize_maps_as_objects(true);
    value
        .serialize(&serializer)
        .map_err(|e| JsError::new(&e.to_string()))
}

/// The page's session: loaded runs, settings, views.
#[wasm_bindgen(js_name = Session)]
pub struct WebSession {
    inner: Session,
    /// The file being read in chunks, and its SHA-256 so far.
    upload: Option<(RunReader, UploadDigest)>,
    /// The run whose series CSV is being exported, and where.
    series_export: Option<(u32, SeriesCsvCursor)>,
    /// The last plan made (`planView`), which `drawPlan` draws.
    plan: Option<crate::plan::Plan>,
}

/// Who takes the SHA-256 of a file read in chunks.
enum UploadDigest {
    /// This module, chunk by chunk.
    Here(InputHasher),
    /// The page (`uploadBeginUnhashed`): only the bytes are counted here.
    Given { size_bytes: u64 },
}

impl WebSession {
    /// The reader for a file of `size_bytes` (refused when too large), with
    /// `digest` taking its SHA-256.
    fn begin_upload(
        &mut self,
        name: &str,
        size_bytes: f64,
        digest: UploadDigest,
    ) -> Result<(), JsError> {
        if !(size_bytes.is_finite() && size_bytes >= 0.0) {
            return Err(JsError::new(&format!(
                "{name}: the file's size ({size_bytes}) is not a number of bytes; expected 0 or more"
            )));
        }
        check_file_size(name, size_bytes as u64).map_err(|e| JsError::new(&e.to_string()))?;
        self.upload = Some((self.inner.run_reader(name, size_bytes as u64), digest));
        Ok(())
    }
}

impl Default for WebSession {
    fn default() -> Self {
        Self::new()
    }
}

#[wasm_bindgen(js_class = Session)]
impl WebSession {
    #[wasm_bindgen(constructor)]
    pub fn new() -> WebSession {
        WebSession {
            inner: Session::new(),
            upload: None,
            series_export: None,
            plan: None,
        }
    }

    /// The "Plan the next run" panel of run `id` for targets `{key: text}`
    /// as typed; keeps the plan for `drawPlan`.
    #[wasm_bindgen(js_name = planView)]
    pub fn plan_view(&mut self, id: u32, targets: JsValue) -> Result<JsValue, JsError> {
        let targets: std::collections::BTreeMap<String, String> =
            serde_wasm_bindgen::from_value(targets).map_err(|e| JsError::new(&e.to_string()))?;
        let targets: Vec<(String, String)> = targets.into_iter().collect();
        self.plan = self.inner.plan(id, &targets).ok();
        to_js(&self.inner.plan_view(id, &targets))
    }

    /// Draws the last plan (`planView`) on `canvas`; its layout in CSS px.
    #[wasm_bindgen(js_name = drawPlan)]
    pub fn draw_plan(
        &self,
        canvas: JsValue,
        css_width: f64,
        css_height: f64,
        pixel_ratio: f64,
        dark: bool,
    ) -> Result<JsValue, JsError> {
        let Some(plan) = self.plan.as_ref() else {
            return Err(JsError::new("no plan to draw"));
        };
        let layout = with_canvas(
            canvas,
            css_width,
            css_height,
            pixel_ratio,
            dark,
            |area, theme| crate::plot::draw_plan(area, plan, theme),
        )?;
        to_js(&layout)
    }

    /// Adds the embedded example run; returns its id.
    #[wasm_bindgen(js_name = addExample)]
    pub fn add_example(&mut self) -> u32 {
        self.inner.add_example()
    }

    /// Adds a file (its bytes) and analyses it; returns its id. A bad file is
    /// kept with its error (see `list`).
    #[wasm_bindgen(js_name = addFile)]
    pub fn add_file(&mut self, name: &str, bytes: Vec<u8>) -> u32 {
        self.inner.add_file(name, bytes)
    }

    pub fn remove(&mut self, id: u32) -> bool {
        self.inner.remove(id)
    }

    #[wasm_bindgen(js_name = removeExamples)]
    pub fn remove_examples(&mut self) {
        self.inner.remove_examples()
    }

    /// Sets K_n (pulse/arcsec; `undefined` to use each file's comment line),
    /// θ (deg), the estimator ("paper" or "ml"), the latitude (deg;
    /// `undefined` to use each file's `# latitude` line) and the lock-in
    /// threshold (deg/h; `undefined` for none), and analyses every run
    /// again.
    #[wasm_bindgen(js_name = setSettings)]
    pub fn set_settings(
        &mut self,
        kn_pulse_per_arcsec: Option<f64>,
        theta_deg: f64,
        estimator: &str,
        latitude_deg: Option<f64>,
        lock_in_deg_h: Option<f64>,
    ) -> Result<(), JsError> {
        let estimator = crate::settings::Estimator::from_name(estimator).ok_or_else(|| {
            JsError::new(&format!(
                "estimator {estimator:?} is not \"paper\" or \"ml\""
            ))
        })?;
        let settings = Settings {
            kn_pulse_per_arcsec,
            theta_deg,
            estimator,
            latitude_deg,
            lock_in_deg_h,
        };
        settings
            .check()
            .map_err(|problem| JsError::new(&problem.to_string()))?;
        self.inner.set_settings(settings);
        Ok(())
    }

    /// The first of K_n, θ, the latitude and the lock-in threshold that
    /// cannot be used, as `{field: "kn" | "theta" | "latitude" | "lock_in",
    /// message}`, or `undefined` when all can (the page shows it at the
    /// field; [`crate::settings`] is the one check).
    #[wasm_bindgen(js_name = checkSettings)]
    pub fn check_settings(
        kn_pulse_per_arcsec: Option<f64>,
        theta_deg: f64,
        latitude_deg: Option<f64>,
        lock_in_deg_h: Option<f64>,
    ) -> Result<JsValue, JsError> {
        use crate::settings::SettingProblem;
        #[derive(serde::Serialize)]
        struct Problem {
            field: &'static str,
            message: String,
        }
        let settings = Settings {
            kn_pulse_per_arcsec,
            theta_deg,
            latitude_deg,
            lock_in_deg_h,
            ..Settings::default()
        };
        to_js(&settings.check().err().map(|problem| Problem {
            field: match problem {
                SettingProblem::Kn(_) => "kn",
                SettingProblem::Theta(_) => "theta",
                SettingProblem::Latitude(_) => "latitude",
                SettingProblem::LockIn(_) => "lock_in",
            },
            message: problem.to_string(),
        }))
    }

    /// The run list: `[{id, name, example, ok, summary, error, warning, …}]`.
    pub fn list(&self) -> Result<JsValue, JsError> {
        to_js(&self.inner.list())
    }

    /// Cards, table rows, notes and warnings of one run (`null` if it failed).
    #[wasm_bindgen(js_name = runView)]
    pub fn run_view(&self, id: u32) -> Result<JsValue, JsError> {
        to_js(&self.inner.run_view(id))
    }

    /// The table across analysed runs.
    pub fn comparison(&self) -> Result<JsValue, JsError> {
        to_js(&self.inner.comparison())
    }

    /// The revolution of run `id` nearest to `t_h` hours: `{revolution, t_h,
    /// rate_deg_h, theta_arcsec, residual_arcsec, corrected_rate_deg_h}`, or
    /// `undefined`.
    pub fn readout(&self, id: u32, t_h: f64) -> Result<JsValue, JsError> {
        to_js(&self.inner.readout(id, t_h * 3600.0))
    }

    /// Fits run `id`'s revolutions within `t0_h … t1_h` as a new run;
    /// returns its id (an error says why not).
    #[wasm_bindgen(js_name = fitWindow)]
    pub fn fit_window(&mut self, id: u32, t0_h: f64, t1_h: f64) -> Result<u32, JsError> {
        self.inner
            .fit_window(id, t0_h * 3600.0, t1_h * 3600.0)
            .map_err(|e| JsError::new(&e))
    }

    /// Why the figures of run `id` cannot show `t0_h … t1_h` (they show the
    /// whole run), or `undefined` when they can.
    #[wasm_bindgen(js_name = windowProblem)]
    pub fn window_problem(&self, id: u32, t0_h: f64, t1_h: f64) -> Option<String> {
        self.inner.window_problem(id, t0_h * 3600.0, t1_h * 3600.0)
    }

    /// Figure ids and titles, in page order.
    pub fn figures() -> Result<JsValue, JsError> {
        // The temperature figure last; the page shows it for runs with a
        // temperature column (the run view's `has_temperature`).
        let list: Vec<(&str, &str)> = Figure::ALL
            .iter()
            .chain(&[Figure::Temperature])
            .map(|f| (f.id(), f.title()))
            .collect();
        to_js(&list)
    }

    /// The JSON report, as `rlg-sfc analyze --json` writes it, with its
    /// provenance (made now).
    #[wasm_bindgen(js_name = reportJson)]
    pub fn report_json(&self) -> String {
        self.inner.record(&now_utc()).to_json()
    }

    /// The record's optional gyro serial number and operator (blank or
    /// `undefined` is none).
    #[wasm_bindgen(js_name = setRecord)]
    pub fn set_record(&mut self, gyro_serial: Option<String>, operator: Option<String>) {
        self.inner
            .set_record(gyro_serial.as_deref(), operator.as_deref())
    }

    /// Begins the per-revolution series CSV of one run: returns its first
    /// part (the provenance lines and the column header); the rows follow
    /// from [`Self::series_csv_next`]. Made in parts because a long run's
    /// series (about 190 bytes a revolution) outgrows one JavaScript string
    /// from about 2.8 million revolutions.
    #[wasm_bindgen(js_name = seriesCsvBegin)]
    pub fn series_csv_begin(&mut self, id: u32) -> Result<String, JsError> {
        let cursor = SeriesCsvCursor::default();
        let head = self
            .inner
            .series_csv_head(id, &now_utc(), &cursor)
            .ok_or_else(|| JsError::new("this run has no analysis"))?;
        self.series_export = Some((id, cursor));
        Ok(head)
    }

    /// The next part of the series begun by [`Self::series_csv_begin`]: at
    /// most `max_rows` rows (at least one), or `undefined` after the last
    /// row (or when no export was begun, or its run has been removed).
    #[wasm_bindgen(js_name = seriesCsvNext)]
    pub fn series_csv_next(&mut self, max_rows: u32) -> Option<String> {
        let (id, cursor) = self.series_export.as_mut()?;
        let analysis = match self.inner.analysis(*id) {
            Some(a) if !cursor.is_done(a) => a,
            _ => {
                self.series_export = None;
                return None;
            }
        };
        let mut part = Vec::new();
        // Writing to a Vec cannot fail.
        let _ = cursor.write_rows(analysis, max_rows.max(1) as usize, &mut part);
        String::from_utf8(part).ok()
    }

    /// The saved-model JSON of one run (for "Save model").
    #[wasm_bindgen(js_name = modelJson)]
    pub fn model_json(&self, id: u32) -> Result<String, JsError> {
        self.inner
            .model_json(id, &now_utc())
            .ok_or_else(|| JsError::new("this run has no analysis"))
    }

    /// Loads a saved model (its JSON text) to apply to every run.
    #[wasm_bindgen(js_name = setModel)]
    pub fn set_model(&mut self, name: &str, text: &str) -> Result<(), JsError> {
        self.inner
            .set_model(name, text)
            .map_err(|e| JsError::new(&e.to_string()))
    }

    #[wasm_bindgen(js_name = clearModel)]
    pub fn clear_model(&mut self) {
        self.inner.clear_model()
    }

    /// The run corrected with the loaded model (`undefined` without a model).
    #[wasm_bindgen(js_name = modelView)]
    pub fn model_view(&self, id: u32) -> Result<JsValue, JsError> {
        to_js(&self.inner.model_view(id))
    }

    /// The self-contained HTML report.
    #[wasm_bindgen(js_name = htmlReport)]
    pub fn html_report(&self) -> String {
        self.inner.html_report(&now_utc())
    }

    /// Lists a file on which a previous engine failed (it trapped and was
    /// restarted without it), with that failure as its error.
    #[wasm_bindgen(js_name = addFailed)]
    pub fn add_failed(&mut self, name: &str, message: &str) -> u32 {
        let error = crate::error::Error::file(
            crate::error::ErrorKind::Internal,
            name,
            format!("rlg-sfc failed on this file ({}) and restarted without it; the other files are kept. Please report it with the file", crate::error::shorten_text(message)),
        );
        self.inner.add_refused(name, error)
    }

    /// Panics on purpose: the end-to-end test's way to check that the page
    /// restarts a failed engine. The page calls it only when opened with
    /// `#test-hooks` in its address.
    #[wasm_bindgen(js_name = crashForTest)]
    pub fn crash_for_test(&self) {
        panic!("crash requested by the test hook");
    }

    /// Refuses a file too large to read before any of it is read: lists it
    /// with its error and returns its id, or `undefined` when it may be read.
    #[wasm_bindgen(js_name = refuseIfTooLarge)]
    pub fn refuse_if_too_large(&mut self, name: &str, size_bytes: f64) -> Option<u32> {
        let size = if size_bytes.is_finite() && size_bytes >= 0.0 {
            size_bytes as u64
        } else {
            u64::MAX
        };
        let refusal = check_file_size(name, size).err()?;
        Some(self.inner.add_refused(name, refusal))
    }

    /// Starts reading a file of `size_bytes` in chunks (see `uploadChunk`).
    #[wasm_bindgen(js_name = uploadBegin)]
    pub fn upload_begin(&mut self, name: &str, size_bytes: f64) -> Result<(), JsError> {
        self.begin_upload(name, size_bytes, UploadDigest::Here(InputHasher::default()))
    }

    /// [`Self::upload_begin`] for a page that takes the file's SHA-256
    /// itself (the browser's own, on another thread, while the chunks are
    /// parsed here; in WebAssembly the hash would be a fifth of the reading
    /// time of a large file): the chunks are parsed and counted, and
    /// `uploadFinishHashed` takes the digest.
    #[wasm_bindgen(js_name = uploadBeginUnhashed)]
    pub fn upload_begin_unhashed(&mut self, name: &str, size_bytes: f64) -> Result<(), JsError> {
        self.begin_upload(name, size_bytes, UploadDigest::Given { size_bytes: 0 })
    }

    /// Drops the file being read (the user cancelled it).
    #[wasm_bindgen(js_name = uploadCancel)]
    pub fn upload_cancel(&mut self) {
        self.upload = None;
    }

    /// Reads the next chunk of the file (parsed as it arrives; the file is
    /// never held whole). `false` when this file needs reading whole: stop
    /// sending chunks, and give the whole file to `addFile` after
    /// `uploadFinish` returns `undefined`.
    #[wasm_bindgen(js_name = uploadChunk)]
    pub fn upload_chunk(&mut self, chunk: &[u8]) -> bool {
        match self.upload.as_mut() {
            Some((reader, digest)) => {
                match digest {
                    UploadDigest::Here(hasher) => hasher.update(chunk),
                    UploadDigest::Given { size_bytes } => *size_bytes += chunk.len() as u64,
                }
                reader.push(chunk);
                !reader.gave_up()
            }
            None => false,
        }
    }

    /// Analyses the file read with `uploadChunk`; returns its id, or
    /// `undefined` when it must be read whole with `addFile` (a file that is
    /// not plain numeric CSV, or has an error to report with its line).
    #[wasm_bindgen(js_name = uploadFinish)]
    pub fn upload_finish(&mut self, name: &str) -> Option<u32> {
        let (reader, digest) = self.upload.take()?;
        let UploadDigest::Here(hasher) = digest else {
            // Begun without hashing: the digest is uploadFinishHashed's.
            return None;
        };
        self.inner.add_read(name, reader, Some(hasher.finish(name)))
    }

    /// [`Self::upload_finish`] of a file begun with `uploadBeginUnhashed`,
    /// with its SHA-256 as 64 hex digits. `undefined` as for
    /// `uploadFinish`, and also when the digest is not 64 hex digits or the
    /// file was begun otherwise: then give the whole file to `addFile`,
    /// which hashes it here.
    #[wasm_bindgen(js_name = uploadFinishHashed)]
    pub fn upload_finish_hashed(&mut self, name: &str, sha256_hex: &str) -> Option<u32> {
        let (reader, digest) = self.upload.take()?;
        let UploadDigest::Given { size_bytes } = digest else {
            return None;
        };
        let input = InputFile::with_sha256(name, size_bytes, sha256_hex)?;
        self.inner.add_read(name, reader, Some(input))
    }

    /// Draws one figure of one run on `canvas` (an `HTMLCanvasElement` or an
    /// `OffscreenCanvas`) of CSS size `css_width × css_height`, with a backing
    /// store of that size × `pixel_ratio` so it is crisp on HiDPI screens.
    /// `t0_h`/`t1_h` restrict the time figures to a window (hours), drawn
    /// from the full-resolution data. Returns where the panels and the
    /// legend are, in CSS px (`plot::FigureLayout`).
    #[allow(clippy::too_many_arguments)]
    pub fn draw(
        &self,
        id: u32,
        figure: &str,
        canvas: JsValue,
        css_width: f64,
        css_height: f64,
        pixel_ratio: f64,
        dark: bool,
        t0_h: Option<f64>,
        t1_h: Option<f64>,
    ) -> Result<JsValue, JsError> {
        let (figure, analysis) = figure_of_run(&self.inner, id, figure)?;
        let window = match (t0_h, t1_h) {
            (Some(a), Some(b)) => Some((a * 3600.0, b * 3600.0)),
            _ => None,
        };
        with_canvas(
            canvas,
            css_width,
            css_height,
            pixel_ratio,
            dark,
            |area, theme| draw_figure_window(area, figure, analysis, theme, window),
        )
        .and_then(|layout| to_js(&layout))
    }

    /// Draws one figure of one run for export on `canvas` (an
    /// `OffscreenCanvas`): at the print size, [`EXPORT_CSS_SIZE`] × 2 px
    /// (1600 × 1000), light theme, with the figure's title, the run's name
    /// and the record's provenance drawn above it. Returns the PNG text
    /// entries (`[[keyword, text], …]`: Title, Source, Software, Creation
    /// Time, …) for the file.
    #[wasm_bindgen(js_name = drawExport)]
    pub fn draw_export(
        &self,
        id: u32,
        figure: &str,
        canvas: JsValue,
        t0_h: Option<f64>,
        t1_h: Option<f64>,
    ) -> Result<JsValue, JsError> {
        let (figure, analysis) = figure_of_run(&self.inner, id, figure)?;
        let record = self
            .inner
            .figure_record(id, figure.title(), &now_utc())
            .ok_or_else(|| JsError::new("this run has no analysis"))?;
        let window = match (t0_h, t1_h) {
            (Some(a), Some(b)) => Some((a * 3600.0, b * 3600.0)),
            _ => None,
        };
        let (w, h) = EXPORT_CSS_SIZE;
        with_canvas(canvas, w, h, 2.0, false, |area, theme| {
            area.fill(&theme.background).map_err(|e| format!("{e:?}"))?;
            let s = theme.scale;
            let (head, body) = area.split_vertically((EXPORT_HEADER_CSS * s).round() as u32);
            let title = ("sans-serif", 17.0 * s)
                .into_font()
                .style(FontStyle::Bold)
                .color(&theme.foreground);
            let line = ("sans-serif", 11.5 * s)
                .into_font()
                .color(&theme.foreground);
            let at = |x: f64, y: f64| ((x * s).round() as i32, (y * s).round() as i32);
            head.draw_text(&record.title, &title, at(12.0, 9.0))
                .map_err(|e| format!("{e:?}"))?;
            for (k, text) in record.subtitle.iter().enumerate() {
                head.draw_text(text, &line, at(12.0, 31.0 + 15.0 * k as f64))
                    .map_err(|e| format!("{e:?}"))?;
            }
            draw_figure_window(&body, figure, analysis, theme, window)
        })?;
        to_js(&record.text)
    }

    /// Draws the comparison of all analysed runs.
    #[wasm_bindgen(js_name = drawComparison)]
    pub fn draw_comparison(
        &self,
        canvas: JsValue,
        css_width: f64,
        css_height: f64,
        pixel_ratio: f64,
        dark: bool,
    ) -> Result<JsValue, JsError> {
        let runs = self.inner.analysed();
        with_canvas(
            canvas,
            css_width,
            css_height,
            pixel_ratio,
            dark,
            |area, theme| draw_comparison(area, &runs, theme),
        )
        .and_then(|layout| to_js(&layout))
    }

    /// Allan deviation before and after the saved model's correction.
    #[wasm_bindgen(js_name = drawModelAllan)]
    pub fn draw_model_allan(
        &self,
        id: u32,
        canvas: JsValue,
        css_width: f64,
        css_height: f64,
        pixel_ratio: f64,
        dark: bool,
    ) -> Result<(), JsError> {
        let correction = match self.inner.correction(id) {
            Some(Ok(c)) => c,
            Some(Err(e)) => return Err(JsError::new(&e.to_string())),
            None => return Err(JsError::new("no saved model is loaded")),
        };
        with_canvas(
            canvas,
            css_width,
            css_height,
            pixel_ratio,
            dark,
            |area, theme| {
                area.fill(&theme.background).map_err(|e| format!("{e:?}"))?;
                draw_allan(
                    area,
                    &correction.allan_before,
                    &correction.allan_after,
                    theme,
                )
            },
        )
        .map(|_| ())
    }
}

/// Sizes `canvas` to CSS size × pixel ratio, wraps its 2D context as a
/// plotters backend of [`OVERSAMPLE`] pixels per device pixel and draws with
/// `f`; returns `f`'s layout in CSS px.
fn with_canvas(
    canvas: JsValue,
    css_width: f64,
    css_height: f64,
    pixel_ratio: f64,
    dark: bool,
    f: impl FnOnce(&DrawingArea<ContextBackend, Shift>, &Theme) -> Result<FigureLayout, String>,
) -> Result<FigureLayout, JsError> {
    let ratio = if pixel_ratio.is_finite() {
        pixel_ratio.clamp(1.0, 4.0)
    } else {
        1.0
    };
    let width = (css_width.clamp(200.0, 4000.0) * ratio).round() as u32;
    let height = (css_height.clamp(150.0, 3000.0) * ratio).round() as u32;
    let canvas: AnyCanvas = canvas.unchecked_into();
    canvas.set_width(width);
    canvas.set_height(height);
    let context = canvas
        .get_context("2d")
        .map_err(|_| JsError::new("the canvas has no 2D context"))?;
    if context.is_null() || context.is_undefined() {
        return Err(JsError::new("the canvas has no 2D context"));
    }
    let backend = ContextBackend {
        context: context.unchecked_into(),
        size: (
            (width as f64 * OVERSAMPLE) as u32,
            (height as f64 * OVERSAMPLE) as u32,
        ),
    };
    let theme = if dark {
        Theme::dark(ratio)
    } else {
        Theme::light(ratio)
    }
    .oversampled(OVERSAMPLE);
    let area = backend.into_drawing_area();
    let layout = f(&area, &theme).map_err(|e| JsError::new(&e))?;
    area.present()
        .map_err(|e| JsError::new(&format!("{e:?}")))?;
    Ok(layout.scaled(1.0 / theme.scale))
}

#[wasm_bindgen]
extern "C" {
    /// An `HTMLCanvasElement` or an `OffscreenCanvas`: the same properties,
    /// called structurally.
    type AnyCanvas;
    #[wasm_bindgen(method, setter = width)]
    fn set_width(this: &AnyCanvas, value: u32);
    #[wasm_bindgen(method, setter = height)]
    fn set_height(this: &AnyCanvas, value: u32);
    #[wasm_bindgen(method, catch, js_name = getContext)]
    fn get_context(this: &AnyCanvas, kind: &str) -> Result<JsValue, JsValue>;

    /// A `CanvasRenderingContext2D` or an `OffscreenCanvasRenderingContext2D`.
    type Context2d;
    #[wasm_bindgen(method, setter = strokeStyle)]
    fn set_stroke_style(this: &Context2d, value: &str);
    #[wasm_bindgen(method, setter = fillStyle)]
    fn set_fill_style(this: &Context2d, value: &str);
    #[wasm_bindgen(method, setter = lineWidth)]
    fn set_line_width(this: &Context2d, value: f64);
    #[wasm_bindgen(method, setter = font)]
    fn set_font(this: &Context2d, value: &str);
    #[wasm_bindgen(method, setter = textAlign)]
    fn set_text_align(this: &Context2d, value: &str);
    #[wasm_bindgen(method, setter = textBaseline)]
    fn set_text_baseline(this: &Context2d, value: &str);
    #[wasm_bindgen(method, js_name = fillRect)]
    fn fill_rect(this: &Context2d, x: f64, y: f64, w: f64, h: f64);
    #[wasm_bindgen(method, js_name = strokeRect)]
    fn stroke_rect(this: &Context2d, x: f64, y: f64, w: f64, h: f64);
    #[wasm_bindgen(method, js_name = beginPath)]
    fn begin_path(this: &Context2d);
    #[wasm_bindgen(method, js_name = closePath)]
    fn close_path(this: &Context2d);
    #[wasm_bindgen(method, js_name = moveTo)]
    fn move_to(this: &Context2d, x: f64, y: f64);
    #[wasm_bindgen(method, js_name = lineTo)]
    fn line_to(this: &Context2d, x: f64, y: f64);
    #[wasm_bindgen(method)]
    fn stroke(this: &Context2d);
    #[wasm_bindgen(method)]
    fn fill(this: &Context2d);
    #[wasm_bindgen(method, catch)]
    fn arc(this: &Context2d, x: f64, y: f64, r: f64, a0: f64, a1: f64) -> Result<(), JsValue>;
    #[wasm_bindgen(method)]
    fn save(this: &Context2d);
    #[wasm_bindgen(method)]
    fn restore(this: &Context2d);
    #[wasm_bindgen(method)]
    fn translate(this: &Context2d, x: f64, y: f64);
    #[wasm_bindgen(method)]
    fn rotate(this: &Context2d, angle: f64);
    #[wasm_bindgen(method, catch, js_name = fillText)]
    fn fill_text(this: &Context2d, text: &str, x: f64, y: f64) -> Result<(), JsValue>;
    #[wasm_bindgen(method, js_name = measureText)]
    fn measure_text(this: &Context2d, text: &str) -> TextMetrics;

    type TextMetrics;
    #[wasm_bindgen(method, getter)]
    fn width(this: &TextMetrics) -> f64;
}

/// A plotters backend on any 2D canvas context, so the figures can be drawn
/// on an `OffscreenCanvas` inside the page's Web Worker as well as on a
/// canvas of the page. (plotters-canvas takes only an `HtmlCanvasElement`,
/// which a worker does not have.) Text is measured by the context itself.
/// Its pixels are [`OVERSAMPLE`] to a device pixel: every coordinate and
/// size is divided by it on the way to the context.
struct ContextBackend {
    context: Context2d,
    size: (u32, u32),
}

/// A drawing error of the canvas (a JavaScript exception, as text).
#[derive(Debug)]
struct CanvasError(String);

impl std::fmt::Display for CanvasError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "canvas: {}", self.0)
    }
}

impl std::error::Error for CanvasError {}

fn canvas_error(e: JsValue) -> DrawingErrorKind<CanvasError> {
    DrawingErrorKind::DrawingError(CanvasError(
        e.as_string().unwrap_or_else(|| format!("{e:?}")),
    ))
}

fn css_color(c: BackendColor) -> String {
    let (r, g, b) = c.rgb;
    format!("rgba({r},{g},{b},{})", c.alpha)
}

/// A backend coordinate in device pixels.
fn dev(v: i32) -> f64 {
    v as f64 / OVERSAMPLE
}

/// A backend coordinate on the centre of its device pixel, where a thin
/// horizontal or vertical line is sharp.
fn dev_sharp(v: i32) -> f64 {
    dev(v).floor() + 0.5
}

impl ContextBackend {
    fn stroke_with(&self, style: &impl BackendStyle) {
        self.context.set_stroke_style(&css_color(style.color()));
        self.context
            .set_line_width(style.stroke_width() as f64 / OVERSAMPLE);
    }
}

type DrawResult = Result<(), DrawingErrorKind<CanvasError>>;

impl DrawingBackend for ContextBackend {
    type ErrorType = CanvasError;

    fn get_size(&self) -> (u32, u32) {
        self.size
    }
    fn ensure_prepared(&mut self) -> DrawResult {
        Ok(())
    }
    fn present(&mut self) -> DrawResult {
        Ok(())
    }
    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> DrawResult {
        if color.alpha > 0.0 {
            self.context.set_fill_style(&css_color(color));
            self.context
                .fill_rect(dev(point.0).floor(), dev(point.1).floor(), 1.0, 1.0);
        }
        Ok(())
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> DrawResult {
        if style.color().alpha == 0.0 {
            return Ok(());
        }
        // Pixel centres keep thin horizontal and vertical lines sharp.
        let thin = style.stroke_width() as f64 / OVERSAMPLE <= 1.5;
        let (fx, fy, tx, ty) = if thin && from.0 == to.0 {
            (dev_sharp(from.0), dev(from.1), dev_sharp(to.0), dev(to.1))
        } else if thin && from.1 == to.1 {
            (dev(from.0), dev_sharp(from.1), dev(to.0), dev_sharp(to.1))
        } else {
            (dev(from.0), dev(from.1), dev(to.0), dev(to.1))
        };
        self.stroke_with(style);
        self.context.begin_path();
        self.context.move_to(fx, fy);
        self.context.line_to(tx, ty);
        self.context.stroke();
        Ok(())
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        ul: BackendCoord,
        br: BackendCoord,
        style: &S,
        fill: bool,
    ) -> DrawResult {
        if style.color().alpha == 0.0 {
            return Ok(());
        }
        let (x, y, w, h) = (dev(ul.0), dev(ul.1), dev(br.0 - ul.0), dev(br.1 - ul.1));
        if fill {
            self.context.set_fill_style(&css_color(style.color()));
            self.context.fill_rect(x, y, w, h);
        } else {
            self.stroke_with(style);
            self.context.stroke_rect(x, y, w, h);
        }
        Ok(())
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> DrawResult {
        if style.color().alpha == 0.0 {
            return Ok(());
        }
        let mut points = path.into_iter();
        if let Some(first) = points.next() {
            self.stroke_with(style);
            self.context.begin_path();
            self.context.move_to(dev(first.0), dev(first.1));
            for p in points {
                self.context.line_to(dev(p.0), dev(p.1));
            }
            self.context.stroke();
        }
        Ok(())
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> DrawResult {
        if style.color().alpha == 0.0 {
            return Ok(());
        }
        let mut points = vert.into_iter();
        if let Some(first) = points.next() {
            self.context.set_fill_style(&css_color(style.color()));
            self.context.begin_path();
            self.context.move_to(dev(first.0), dev(first.1));
            for p in points {
                self.context.line_to(dev(p.0), dev(p.1));
            }
            self.context.close_path();
            self.context.fill();
        }
        Ok(())
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> DrawResult {
        if style.color().alpha == 0.0 {
            return Ok(());
        }
        if fill {
            self.context.set_fill_style(&css_color(style.color()));
        } else {
            self.stroke_with(style);
        }
        self.context.begin_path();
        self.context
            .arc(
                dev(center.0),
                dev(center.1),
                radius as f64 / OVERSAMPLE,
                0.0,
                std::f64::consts::TAU,
            )
            .map_err(canvas_error)?;
        if fill {
            self.context.fill();
        } else {
            self.context.stroke();
        }
        Ok(())
    }
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> DrawResult {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let angle = match style.transform() {
            FontTransform::None => 0.0,
            FontTransform::Rotate90 => 90.0f64,
            FontTransform::Rotate180 => 180.0,
            FontTransform::Rotate270 => 270.0,
        }
        .to_radians();
        let (mut x, mut y) = (dev(pos.0), dev(pos.1));
        if angle != 0.0 {
            self.context.save();
            self.context.translate(x, y);
            self.context.rotate(angle);
            x = 0.0;
            y = 0.0;
        }
        self.context.set_text_baseline(match style.anchor().v_pos {
            VPos::Top => "top",
            VPos::Center => "middle",
            VPos::Bottom => "bottom",
        });
        self.context.set_text_align(match style.anchor().h_pos {
            HPos::Left => "start",
            HPos::Right => "end",
            HPos::Center => "center",
        });
        self.context.set_fill_style(&css_color(color));
        self.context.set_font(&font_string(style));
        let result = self.context.fill_text(text, x, y).map_err(canvas_error);
        if angle != 0.0 {
            self.context.restore();
        }
        result
    }
    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<CanvasError>> {
        self.context.set_font(&font_string(style));
        let width = self.context.measure_text(text).width() * OVERSAMPLE;
        let size = style.size();
        if width.is_finite() {
            Ok((width.ceil().max(0.0) as u32, size.ceil().max(0.0) as u32))
        } else {
            Ok(estimated_text_size(text, size))
        }
    }
}

/// The CSS font of a text style, its size in device pixels.
fn font_string<S: BackendTextStyle>(style: &S) -> String {
    format!(
        "{} {}px {}",
        style.style().as_str(),
        style.size() / OVERSAMPLE,
        style.family().as_str()
    )
}

/// The campaign view's bindings: only in the campaign's module (the
/// `campaign` feature), which the page fetches when that view is opened.
#[cfg(feature = "campaign")]
mod campaign;
