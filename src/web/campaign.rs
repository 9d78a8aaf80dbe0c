//! The campaign view's bindings (`Campaign`): built into the campaign's own
//! module (feature `campaign`), which the page's campaign worker loads when
//! the view is opened, so the run view's module carries neither the
//! campaign nor the Parquet writer.

use super::{check_file_size, now_utc, with_canvas};
use crate::settings::Settings;
use wasm_bindgen::prelude::*;

/// The page's campaign view: files added one at a time (so the page can
/// show progress between them), an optional manifest, and the campaign's
/// JSON, fleet CSV and HTML report ([`crate::fleet::CampaignBuilder`]).
#[wasm_bindgen(js_name = Campaign)]
pub struct WebCampaign {
    inner: crate::fleet::CampaignBuilder,
    settings: Settings,
    /// The campaign of the files so far, made once for its view, figures
    /// and downloads; cleared by a new file or manifest.
    done: std::cell::OnceCell<crate::campaign::Campaign>,
}

#[wasm_bindgen(js_class = Campaign)]
impl WebCampaign {
    /// A campaign with the latitude (deg; `undefined` for each file's
    /// `# latitude` line) and K_n (pulse/arcsec; `undefined` for each
    /// file's `# kn` line); the other settings are the defaults.
    #[wasm_bindgen(constructor)]
    pub fn new(
        latitude_deg: Option<f64>,
        kn_pulse_per_arcsec: Option<f64>,
    ) -> Result<WebCampaign, JsError> {
        let settings = Settings {
            latitude_deg,
            kn_pulse_per_arcsec,
            ..Settings::default()
        };
        settings
            .check()
            .map_err(|problem| JsError::new(&problem.to_string()))?;
        Ok(WebCampaign {
            inner: crate::fleet::CampaignBuilder::new(settings, Default::default(), None),
            settings,
            done: Default::default(),
        })
    }

    /// Reads the manifest (CSV or JSON); an error names its line and value.
    /// Call before the files.
    #[wasm_bindgen(js_name = setManifest)]
    pub fn set_manifest(&mut self, name: &str, bytes: &[u8]) -> Result<(), JsError> {
        let manifest = crate::campaign::read_manifest(name, bytes)
            .map_err(|e| JsError::new(&e.to_string()))?;
        self.inner =
            crate::fleet::CampaignBuilder::new(self.settings, Default::default(), Some(manifest));
        self.done.take();
        Ok(())
    }

    /// Reads and analyses one file; returns its error's message, or
    /// `undefined` when it joined the campaign.
    #[wasm_bindgen(js_name = addFile)]
    pub fn add_file(&mut self, name: &str, bytes: &[u8]) -> Option<String> {
        let record = crate::provenance::InputFile::of(name, bytes);
        let refused = check_file_size(name, bytes.len() as u64).err();
        let input = match &refused {
            Some(e) => Err(e.clone()),
            None => Ok(bytes),
        };
        self.done.take();
        self.inner
            .add(name, input, Some(record))
            .map(|e| e.to_string())
    }

    fn campaign(&self) -> &crate::campaign::Campaign {
        self.done.get_or_init(|| self.inner.campaign())
    }

    /// The campaign's view model (labelled, rounded cells; the figures of
    /// each gyro) as JSON ([`crate::campaign_view::CampaignView`]).
    #[wasm_bindgen(js_name = viewJson)]
    pub fn view_json(&self) -> String {
        serde_json::to_string(&crate::campaign_view::campaign_view(self.campaign()))
            .unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }

    /// Draws `figure` (`rate`, `direction`, `soak`, `forest`) of gyro
    /// number `gyro` on `canvas` (an `OffscreenCanvas` or a canvas) of CSS
    /// width `css_width`; returns the CSS height it chose.
    #[wasm_bindgen(js_name = drawFigure)]
    pub fn draw_figure(
        &self,
        gyro: usize,
        figure: &str,
        canvas: JsValue,
        css_width: f64,
        pixel_ratio: f64,
        dark: bool,
    ) -> Result<f64, JsError> {
        use crate::campaign_figures::{draw_campaign_figure, CampaignFigure};
        let figure = CampaignFigure::from_id(figure)
            .ok_or_else(|| JsError::new(&format!("no campaign figure \"{figure}\"")))?;
        let width = if css_width.is_finite() {
            css_width.clamp(200.0, 4000.0)
        } else {
            800.0
        };
        let height = figure.height_css(width);
        let campaign = self.campaign();
        with_canvas(canvas, width, height, pixel_ratio, dark, |area, theme| {
            draw_campaign_figure(area, campaign, gyro, figure, theme)
        })?;
        Ok(height)
    }

    /// Files added so far.
    pub fn len(&self) -> usize {
        self.inner.len()
    }

    /// The campaign document (`rlg-sfc-campaign/1`) as JSON.
    pub fn json(&self) -> String {
        self.campaign().to_json()
    }

    fn provenance(&self) -> crate::provenance::Provenance {
        crate::provenance::Provenance::new(now_utc(), &self.settings, self.inner.inputs())
    }

    /// The fleet table (one row per file) as CSV.
    pub fn csv(&self) -> String {
        self.inner.fleet_table(&self.provenance()).to_csv()
    }

    /// The fleet table as a Parquet file (the command line's
    /// `--parquet`), or an error saying why it could not be written.
    pub fn parquet(&self) -> Result<Vec<u8>, JsError> {
        let provenance = self.provenance();
        crate::fleet::to_parquet(
            &self.inner.fleet_table(&provenance),
            &crate::fleet::parquet_metadata(&provenance),
        )
        .map_err(|e| JsError::new(&format!("the Parquet file could not be written: {e}")))
    }

    /// The campaign's self-contained HTML report.
    pub fn html(&self) -> String {
        crate::fleet::campaign_html(self.campaign(), &self.provenance())
    }
}
