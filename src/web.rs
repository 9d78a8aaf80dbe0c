//! The page's bindings: the only Rust that touches `wasm_bindgen` and
//! `web_sys`. Everything here is a thin wrapper around
//! [`crate::session::Session`] and [`crate::plot`]; every export returns
//! `Result<_, JsError>` instead of panicking.

use crate::analysis::Settings;
use crate::plot::{
    draw_allan, draw_comparison, draw_figure, estimated_text_size, Figure, Theme, WithTextMeasure,
};
use crate::session::Session;
use plotters::prelude::*;
use plotters_canvas::CanvasBackend;
use wasm_bindgen::prelude::*;
use web_sys::{CanvasRenderingContext2d, HtmlCanvasElement};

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
        }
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

    /// Sets K_n (pulse/arcsec; `undefined` to use each file's comment line)
    /// and θ (deg), and analyses every run again.
    #[wasm_bindgen(js_name = setSettings)]
    pub fn set_settings(
        &mut self,
        kn_pulse_per_arcsec: Option<f64>,
        theta_deg: f64,
    ) -> Result<(), JsError> {
        if let Some(kn) = kn_pulse_per_arcsec {
            if !(kn.is_finite() && kn > 0.0) {
                return Err(JsError::new(&format!("K_n = {kn} cannot be used: expected a positive number in pulse/arcsec, e.g. 2.1442501069")));
            }
        }
        if !(theta_deg.is_finite() && theta_deg != 0.0 && theta_deg.abs() < 90.0) {
            return Err(JsError::new(&format!(
                "θ = {theta_deg}° cannot be used: expected a non-zero angle between −90° and 90°"
            )));
        }
        self.inner.set_settings(Settings {
            kn_pulse_per_arcsec,
            theta_deg,
        });
        Ok(())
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

    /// Figure ids and titles, in page order.
    pub fn figures() -> Result<JsValue, JsError> {
        let list: Vec<(&str, &str)> = Figure::ALL.iter().map(|f| (f.id(), f.title())).collect();
        to_js(&list)
    }

    /// The JSON report, as `rlg-sfc analyze --json` writes it.
    #[wasm_bindgen(js_name = reportJson)]
    pub fn report_json(&self) -> String {
        self.inner.report().to_json()
    }

    /// Per-revolution series CSV of one run.
    #[wasm_bindgen(js_name = seriesCsv)]
    pub fn series_csv(&self, id: u32) -> Result<String, JsError> {
        self.inner
            .analysis(id)
            .map(crate::report::series_csv)
            .ok_or_else(|| JsError::new("this run has no analysis"))
    }

    /// The saved-model JSON of one run (for "Save model").
    #[wasm_bindgen(js_name = modelJson)]
    pub fn model_json(&self, id: u32) -> Result<String, JsError> {
        self.inner
            .model_json(id)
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

    /// Allan deviation before and after the saved model's correction.
    #[wasm_bindgen(js_name = drawModelAllan)]
    pub fn draw_model_allan(
        &self,
        id: u32,
        canvas: HtmlCanvasElement,
        dark: bool,
    ) -> Result<(), JsError> {
        let correction = match self.inner.correction(id) {
            Some(Ok(c)) => c,
            Some(Err(e)) => return Err(JsError::new(&e.to_string())),
            None => return Err(JsError::new("no saved model is loaded")),
        };
        let theme = prepare(&canvas, dark);
        let area = measured_canvas(canvas)?.into_drawing_area();
        area.fill(&theme.background)
            .map_err(|e| JsError::new(&format!("{e:?}")))?;
        draw_allan(
            &area,
            &correction.allan_before,
            &correction.allan_after,
            &theme,
        )
        .map_err(|e| JsError::new(&e))?;
        area.present().map_err(|e| JsError::new(&format!("{e:?}")))
    }

    /// The self-contained HTML report.
    #[wasm_bindgen(js_name = htmlReport)]
    pub fn html_report(&self) -> String {
        self.inner.html_report()
    }

    /// Draws one figure of one run on `canvas`, with a backing store of CSS
    /// size × devicePixelRatio so it is crisp on HiDPI screens.
    pub fn draw(
        &self,
        id: u32,
        figure: &str,
        canvas: HtmlCanvasElement,
        dark: bool,
    ) -> Result<(), JsError> {
        let figure = Figure::from_id(figure)
            .ok_or_else(|| JsError::new(&format!("no figure {figure:?}")))?;
        let analysis = self
            .inner
            .analysis(id)
            .ok_or_else(|| JsError::new("this run has no analysis"))?;
        let theme = prepare(&canvas, dark);
        let area = measured_canvas(canvas)?.into_drawing_area();
        draw_figure(&area, figure, analysis, &theme).map_err(|e| JsError::new(&e))?;
        area.present().map_err(|e| JsError::new(&format!("{e:?}")))
    }

    /// Draws the comparison of all analysed runs on `canvas`.
    #[wasm_bindgen(js_name = drawComparison)]
    pub fn draw_comparison(&self, canvas: HtmlCanvasElement, dark: bool) -> Result<(), JsError> {
        let theme = prepare(&canvas, dark);
        let area = measured_canvas(canvas)?.into_drawing_area();
        draw_comparison(&area, &self.inner.analysed(), &theme).map_err(|e| JsError::new(&e))?;
        area.present().map_err(|e| JsError::new(&format!("{e:?}")))
    }
}

/// Sizes the canvas backing store to CSS size × devicePixelRatio and returns
/// the theme scaled to match.
fn prepare(canvas: &HtmlCanvasElement, dark: bool) -> Theme {
    let ratio = web_sys::window()
        .map(|w| w.device_pixel_ratio())
        .unwrap_or(1.0)
        .max(1.0);
    let css_w = canvas.client_width().max(300) as f64;
    let css_h = canvas.client_height().max(200) as f64;
    canvas.set_width((css_w * ratio).round() as u32);
    canvas.set_height((css_h * ratio).round() as u32);
    if dark {
        Theme::dark(ratio)
    } else {
        Theme::light(ratio)
    }
}

/// plotters' canvas backend with text measured by the canvas itself
/// (`measureText`); see [`WithTextMeasure`].
fn measured_canvas(
    canvas: HtmlCanvasElement,
) -> Result<WithTextMeasure<CanvasBackend, impl Fn(&str, &str, f64) -> (u32, u32)>, JsError> {
    let no_context = || JsError::new("the canvas has no 2D context");
    let context = canvas
        .get_context("2d")
        .map_err(|_| no_context())?
        .ok_or_else(no_context)?
        .dyn_into::<CanvasRenderingContext2d>()
        .map_err(|_| no_context())?;
    let inner = CanvasBackend::with_canvas_object(canvas).ok_or_else(no_context)?;
    let measure = move |text: &str, font: &str, size: f64| {
        // The same font string the canvas backend draws with.
        context.set_font(font);
        match context.measure_text(text) {
            Ok(m) => (
                m.width().ceil().max(0.0) as u32,
                size.ceil().max(0.0) as u32,
            ),
            Err(_) => estimated_text_size(text, size),
        }
    };
    Ok(WithTextMeasure { inner, measure })
}
