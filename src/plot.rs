//! The paper's figures, drawn with plotters on any `DrawingBackend`: the
//! page draws them on a canvas, the command-line tool and the tests as SVG.
//!
//! Long series are decimated to the pixel width by keeping the minimum and
//! the maximum of each pixel column ([`decimate_min_max`]), so a spike in a
//! million revolutions is still drawn.

use crate::allan::AllanPoint;
use crate::analysis::RunAnalysis;
use crate::stats::{moving_average, std_dev};
use crate::uncertainty::{bands_at, Estimate, Z95};
use crate::units::ARCSEC_PER_REV;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The Okabe–Ito palette: distinguishable with every common colour-vision deficiency.
pub mod palette {
    use plotters::style::RGBColor;
    pub const ORANGE: RGBColor = RGBColor(0xE6, 0x9F, 0x00);
    pub const SKY_BLUE: RGBColor = RGBColor(0x56, 0xB4, 0xE9);
    pub const GREEN: RGBColor = RGBColor(0x00, 0x9E, 0x73);
    pub const YELLOW: RGBColor = RGBColor(0xF0, 0xE4, 0x42);
    pub const BLUE: RGBColor = RGBColor(0x00, 0x72, 0xB2);
    pub const VERMILLION: RGBColor = RGBColor(0xD5, 0x5E, 0x00);
    pub const PURPLE: RGBColor = RGBColor(0xCC, 0x79, 0xA7);
    /// Vermillion at about a third of its strength, for confidence bands in legends.
    pub const VERMILLION_BAND: RGBColor = RGBColor(0xEE, 0xBE, 0x99);
    /// Series colours in order of use.
    pub const SERIES: [RGBColor; 7] = [BLUE, VERMILLION, GREEN, ORANGE, PURPLE, SKY_BLUE, YELLOW];
}

/// Colours and sizes of a figure. `scale` multiplies every size (use the
/// device pixel ratio on HiDPI canvases).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Theme {
    pub background: RGBColor,
    pub foreground: RGBColor,
    pub grid: RGBColor,
    /// Colour of raw data drawn under fits.
    pub data: RGBColor,
    pub scale: f64,
}

impl Theme {
    pub fn light(scale: f64) -> Self {
        Theme {
            background: WHITE,
            foreground: RGBColor(0x22, 0x22, 0x22),
            grid: RGBColor(0xE4, 0xE4, 0xE4),
            data: RGBColor(0x9A, 0x9A, 0x9A),
            scale,
        }
    }

    pub fn dark(scale: f64) -> Self {
        Theme {
            background: RGBColor(0x1B, 0x1D, 0x22),
            foreground: RGBColor(0xE6, 0xE6, 0xE6),
            grid: RGBColor(0x33, 0x36, 0x3D),
            data: RGBColor(0x80, 0x84, 0x8C),
            scale,
        }
    }

    fn px(&self, v: f64) -> u32 {
        (v * self.scale).round().max(1.0) as u32
    }

    fn font(&self, size: f64) -> TextStyle<'static> {
        ("sans-serif", size * self.scale)
            .into_font()
            .color(&self.foreground)
    }
}

/// The figures of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    /// Output rate vs time with Ω_m (Fig. 2).
    Rate,
    /// Θ(t) with the 4-term fit and residuals (Fig. 3a).
    Theta4,
    /// Θ(t) with the 3-term fit and residuals (Fig. 3b).
    Theta3,
    /// Scale-factor change dΘ/dt + Ω_m over the rate (Fig. 4a).
    SfcChange,
    /// Corrected output, noise before and after (Fig. 4b).
    Corrected,
    /// ΔSFC(t) in ppm and its three terms (Eq. 10).
    SfcTerms,
    /// Allan deviation of the output rate before and after the correction.
    Allan,
    /// The temperature columns and the first-order response fitted to the
    /// first, τ_T beside 1/α (runs with a temperature column only).
    Temperature,
}

impl Figure {
    pub const ALL: [Figure; 7] = [
        Figure::Rate,
        Figure::Theta4,
        Figure::Theta3,
        Figure::SfcChange,
        Figure::Corrected,
        Figure::SfcTerms,
        Figure::Allan,
    ];

    /// Stable identifier (file names, element ids).
    pub fn id(self) -> &'static str {
        match self {
            Figure::Rate => "rate",
            Figure::Theta4 => "theta4",
            Figure::Theta3 => "theta3",
            Figure::SfcChange => "sfc-change",
            Figure::Corrected => "corrected",
            Figure::SfcTerms => "sfc-terms",
            Figure::Allan => "allan",
            Figure::Temperature => "temperature",
        }
    }

    pub fn from_id(id: &str) -> Option<Figure> {
        Figure::ALL
            .into_iter()
            .chain([Figure::Temperature])
            .find(|f| f.id() == id)
    }

    /// The figures of a run: [`Figure::ALL`], and the temperature figure
    /// when the run has a temperature column.
    pub fn of_run(a: &RunAnalysis) -> Vec<Figure> {
        let mut figures = Figure::ALL.to_vec();
        if a.temperature.is_some() {
            figures.push(Figure::Temperature);
        }
        figures
    }

    /// Title as on the page, naming the paper's figure it reproduces.
    pub fn title(self) -> &'static str {
        match self {
            Figure::Rate => "Fig. 2-like: output rate and its mean Ω_m",
            Figure::Theta4 => "Fig. 3a-like: angle-time curve Θ(t) and 4-term fit",
            Figure::Theta3 => "Fig. 3b-like: angle-time curve Θ(t) and 3-term fit (b2 = 0)",
            Figure::SfcChange => "Fig. 4a-like: scale-factor change dΘ/dt + Ω_m",
            Figure::Corrected => "Fig. 4b-like: corrected output",
            Figure::SfcTerms => "Eq. 10: ΔSFC(t) and its three terms",
            Figure::Allan => "Allan deviation of the output, before and after the correction",
            Figure::Temperature => "Temperature and its first-order response (τ_T beside 1/α)",
        }
    }
}

/// Min/max decimation: at most two points per pixel column, in time order,
/// keeping every column's extremes.
pub fn decimate_min_max(x: &[f64], y: &[f64], columns: usize) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    if n <= 2 * columns.max(1) {
        return x.iter().zip(y).map(|(&a, &b)| (a, b)).collect();
    }
    let (x0, x1) = (x[0], x[n - 1]);
    let width = (x1 - x0).max(f64::MIN_POSITIVE);
    let mut out = Vec::with_capacity(2 * columns + 2);
    let mut i = 0;
    for c in 0..columns {
        let edge = x0 + width * (c + 1) as f64 / columns as f64;
        let start = i;
        let (mut lo, mut hi) = (i, i);
        while i < n && (x[i] <= edge || c + 1 == columns) {
            if y[i] < y[lo] {
                lo = i;
            }
            if y[i] > y[hi] {
                hi = i;
            }
            i += 1;
        }
        if i == start {
            continue;
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push((x[a], y[a]));
        if b != a {
            out.push((x[b], y[b]));
        }
    }
    out
}

/// Smoothing window for trend lines: about 1/200 of the run, at least 5.
fn trend_window(n: usize) -> usize {
    (n / 200).max(5)
}

fn padded_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.05
    };
    (lo - pad)..(hi + pad)
}

/// Error of a drawing, as text (the page shows it; the CLI prints it).
pub type PlotResult = Result<(), String>;

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("drawing failed: {e:?}")
}

const HOUR_S: f64 = 3600.0;

fn hours(t_s: &[f64]) -> Vec<f64> {
    t_s.iter().map(|t| t / HOUR_S).collect()
}

/// A line series in hours from a function of t (s), sampled at `columns` points.
fn curve(t0_s: f64, t1_s: f64, columns: usize, f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    let m = columns.max(2);
    (0..m)
        .map(|k| {
            let t = t0_s + (t1_s - t0_s) * k as f64 / (m - 1) as f64;
            (t / HOUR_S, f(t))
        })
        .collect()
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The 95% band of the 4-term fit (`value`: Θ in arcsec, or dΘ/dt + `offset`
/// in deg/h) as (t in h, lower, upper), sampled at `columns` points; empty
/// without uncertainties.
fn band(
    a: &RunAnalysis,
    w: &Span,
    columns: usize,
    slope: bool,
    offset: f64,
) -> Vec<(f64, f64, f64)> {
    let Some(cov) = &a.covariance else {
        return Vec::new();
    };
    let (t0, t1) = (w.t0_s, w.t1_s);
    let m = columns.max(2);
    (0..m)
        .map(|k| {
            let t = t0 + (t1 - t0) * k as f64 / (m - 1) as f64;
            let (s_theta, s_slope) = bands_at(&a.fit4, &cov.covariance, t);
            let (center, s) = if slope {
                (a.fit4.model.slope_arcsec_per_s(t) + offset, s_slope)
            } else {
                (a.fit4.model.value_arcsec(t), s_theta)
            };
            (t / HOUR_S, center - Z95 * s, center + Z95 * s)
        })
        .collect()
}

fn draw_band<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    band: &[(f64, f64, f64)],
    color: RGBColor,
) -> PlotResult {
    if band.is_empty()
        || band
            .iter()
            .any(|p| !(p.0.is_finite() && p.1.is_finite() && p.2.is_finite()))
    {
        return Ok(());
    }
    // A band far wider than the axes (a badly determined fit) would map to
    // pixels beyond i32 and overflow in plotters: clip it to the axes, with
    // a margin so that no edge of the polygon shows.
    let y = chart.y_range();
    let margin = (y.end - y.start).abs();
    let (lo, hi) = (y.start.min(y.end) - margin, y.start.max(y.end) + margin);
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Ok(());
    }
    let clip = |v: f64| v.clamp(lo, hi);
    let mut outline: Vec<(f64, f64)> = band.iter().map(|p| (p.0, clip(p.2))).collect();
    outline.extend(band.iter().rev().map(|p| (p.0, clip(p.1))));
    chart
        .draw_series(std::iter::once(Polygon::new(
            outline,
            color.mix(0.25).filled(),
        )))
        .map_err(err)?;
    Ok(())
}

/// One chart panel: title, axes with units, mesh.
fn panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    theme: &Theme,
    caption: Option<&str>,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, DB>, String> {
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(theme.px(8.0))
        .x_label_area_size(theme.px(34.0))
        .y_label_area_size(theme.px(62.0));
    if let Some(c) = caption {
        builder.caption(c, theme.font(14.0));
    }
    let mut chart = builder.build_cartesian_2d(x, y).map_err(err)?;
    chart
        .configure_mesh()
        .light_line_style(theme.background)
        .bold_line_style(theme.grid)
        .axis_style(theme.foreground)
        .label_style(theme.font(11.0))
        .axis_desc_style(theme.font(12.0))
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(8)
        .y_labels(6)
        .y_label_formatter(&|v| short_number(*v))
        .x_label_formatter(&|v| short_number(*v))
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// Axis tick text with few digits.
fn short_number(v: f64) -> String {
    // Ticks at zero come out as ±1e-17 from the floating-point steps.
    if v.abs() < 1e-12 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.2}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// A legend in the upper right of the plotting area: (label, colour) per
/// series. Drawn by hand (not with plotters' series labels) so that all text
/// is measured by the backend itself: on a canvas that is `measureText`,
/// which needs no DOM and no inline styles.
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, RGBColor)],
    theme: &Theme,
) -> PlotResult {
    if entries.is_empty() {
        return Ok(());
    }
    let font = theme.font(11.0);
    let pad = theme.px(6.0) as i32;
    let swatch = theme.px(18.0) as i32;
    let gap = theme.px(4.0) as i32;
    let mut width = 0i32;
    let mut line_h = 0i32;
    for (label, _) in entries {
        let (w, h) = area.estimate_text_size(label, &font).map_err(err)?;
        width = width.max(w as i32);
        line_h = line_h.max(h as i32);
    }
    line_h += gap;
    let (area_w, _) = area.dim_in_pixel();
    let box_w = pad * 3 + swatch + width;
    let box_h = pad * 2 + line_h * entries.len() as i32 - gap;
    let x0 = (area_w as i32 - box_w - pad).max(0);
    let y0 = pad;
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + box_w, y0 + box_h)],
        theme.background.mix(0.88).filled(),
    ))
    .map_err(err)?;
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + box_w, y0 + box_h)],
        theme.grid.stroke_width(theme.px(1.0)),
    ))
    .map_err(err)?;
    for (k, (label, color)) in entries.iter().enumerate() {
        let y = y0 + pad + line_h * k as i32 + (line_h - gap) / 2;
        area.draw(&PathElement::new(
            vec![(x0 + pad, y), (x0 + pad + swatch, y)],
            color.stroke_width(theme.px(2.5)),
        ))
        .map_err(err)?;
        let style = font.clone().pos(Pos::new(HPos::Left, VPos::Center));
        area.draw(&Text::new(label.clone(), (x0 + pad * 2 + swatch, y), style))
            .map_err(err)?;
    }
    Ok(())
}

/// Draws one figure of one run filling `area`.
pub fn draw_figure<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    figure: Figure,
    a: &RunAnalysis,
    theme: &Theme,
) -> PlotResult {
    draw_figure_window(area, figure, a, theme, None)
}

/// The part of a run a figure shows: a time window, at full resolution
/// (decimation happens after the window is cut).
pub struct Span<'a> {
    pub t0_s: f64,
    pub t1_s: f64,
    pub time_s: &'a [f64],
    pub rate_deg_h: &'a [f64],
    pub theta_arcsec: &'a [f64],
    pub corrected_rate_deg_h: &'a [f64],
}

impl<'a> Span<'a> {
    /// The revolutions with `t0 ≤ t ≤ t1` (s), or the whole run when the
    /// window is absent or holds fewer than 10 revolutions.
    pub fn of(a: &'a RunAnalysis, window_s: Option<(f64, f64)>) -> Span<'a> {
        let n = a.time_s.len();
        let (i0, i1) = match window_s {
            Some((t0, t1)) if t1 > t0 => {
                let i0 = a.time_s.partition_point(|&t| t < t0);
                let i1 = a.time_s.partition_point(|&t| t <= t1);
                if i1 >= i0 + 10 {
                    (i0, i1)
                } else {
                    (0, n)
                }
            }
            _ => (0, n),
        };
        Span {
            t0_s: a.time_s[i0],
            t1_s: a.time_s[i1 - 1],
            time_s: &a.time_s[i0..i1],
            rate_deg_h: &a.rate_deg_h[i0..i1],
            theta_arcsec: &a.theta_arcsec[i0..i1],
            corrected_rate_deg_h: &a.corrected_rate_deg_h[i0..i1],
        }
    }
}

/// Draws one figure of one run over a time window (s) of it.
pub fn draw_figure_window<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    figure: Figure,
    a: &RunAnalysis,
    theme: &Theme,
    window_s: Option<(f64, f64)>,
) -> PlotResult {
    area.fill(&theme.background).map_err(err)?;
    let (width, _) = area.dim_in_pixel();
    let columns = (width as usize).max(50);
    let w = &Span::of(a, window_s);
    match figure {
        Figure::Rate => draw_rate(area, a, w, theme, columns),
        Figure::Theta4 => draw_theta(area, a, w, theme, columns, true),
        Figure::Theta3 => draw_theta(area, a, w, theme, columns, false),
        Figure::SfcChange => draw_sfc_change(area, a, w, theme, columns),
        Figure::Corrected => draw_corrected(area, w, theme, columns),
        Figure::SfcTerms => draw_sfc_terms(area, a, w, theme, columns),
        Figure::Allan => draw_allan(area, &a.allan_before, &a.allan_after, theme),
        Figure::Temperature => draw_temperature(area, a, w, theme, columns),
    }
}

/// The temperature columns (°C) over the window, the first-order response
/// T∞ − (T∞ − T₀)e^(−t/τ_T) fitted to the first, and τ_T and 1/α marked.
fn draw_temperature<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &RunAnalysis,
    w: &Span,
    theme: &Theme,
    columns: usize,
) -> PlotResult {
    let Some(t) = &a.temperature else {
        let style = theme.font(13.0).pos(Pos::new(HPos::Center, VPos::Center));
        let (wd, ht) = area.dim_in_pixel();
        return area
            .draw(&Text::new(
                "no temperature column in this run".to_string(),
                (wd as i32 / 2, ht as i32 / 2),
                style,
            ))
            .map_err(err);
    };
    let i0 = a.time_s.partition_point(|&x| x < w.t0_s);
    let i1 = a.time_s.partition_point(|&x| x <= w.t1_s).max(i0 + 1);
    let th = hours(w.time_s);
    let lines: Vec<Vec<(f64, f64)>> = t
        .values_c
        .iter()
        .filter(|v| v.len() == a.time_s.len())
        .map(|v| decimate_min_max(&th, &v[i0..i1], columns))
        .collect();
    let response = t.tau_t_s.map(|tau| {
        curve(w.t0_s, w.t1_s, columns, |x| {
            t.t_inf_c - (t.t_inf_c - t.t0_c) * (-x / tau).exp()
        })
    });
    let x = padded_range(th.iter().copied());
    let y = padded_range(
        lines
            .iter()
            .flatten()
            .chain(response.iter().flatten())
            .map(|p| p.1),
    );
    let mut chart = panel(area, theme, None, x, y.clone(), "t (h)", "T (°C)")?;
    let mut entries = Vec::new();
    for (k, (pts, name)) in lines.into_iter().zip(&t.columns).enumerate() {
        let color = if k == 0 {
            theme.data
        } else {
            palette::SERIES[(k + 1) % palette::SERIES.len()]
        };
        chart
            .draw_series(LineSeries::new(pts, line_style(color, theme, 1.0)))
            .map_err(err)?;
        entries.push((format!("{name} (°C)"), color));
    }
    if let (Some(pts), Some(tau)) = (response, t.tau_t_s) {
        chart
            .draw_series(LineSeries::new(
                pts,
                line_style(palette::VERMILLION, theme, 2.0),
            ))
            .map_err(err)?;
        entries.push((
            format!("first-order response, τ_T = {:.0} s", tau),
            palette::VERMILLION,
        ));
    }
    let style = theme.font(11.0).pos(Pos::new(HPos::Left, VPos::Top));
    for (value_s, label) in [(t.tau_t_s, "τ_T"), (Some(a.terms.thermal_delay_s), "1/α")] {
        let Some(v) = value_s else { continue };
        let v_h = v / HOUR_S;
        if !(v_h.is_finite() && v_h > w.t0_s / HOUR_S && v_h < w.t1_s / HOUR_S) {
            continue;
        }
        chart
            .draw_series(DashedLineSeries::new(
                vec![(v_h, y.start), (v_h, y.end)],
                theme.px(4.0),
                theme.px(4.0),
                line_style(theme.foreground, theme, 1.0),
            ))
            .map_err(err)?;
        let at = if label == "τ_T" {
            y.start + 0.1 * (y.end - y.start)
        } else {
            y.end
        };
        chart
            .draw_series(std::iter::once(Text::new(
                format!(" {label} = {:.0} s", v),
                (v_h, at),
                style.clone(),
            )))
            .map_err(err)?;
    }
    legend(&chart.plotting_area().strip_coord_spec(), &entries, theme)
}

fn line_style(color: RGBColor, theme: &Theme, width: f64) -> ShapeStyle {
    color.stroke_width(theme.px(width))
}

fn draw_rate<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &RunAnalysis,
    w: &Span,
    theme: &Theme,
    columns: usize,
) -> PlotResult {
    let th = hours(w.time_s);
    let raw = decimate_min_max(&th, w.rate_deg_h, columns);
    let trend = moving_average(w.rate_deg_h, trend_window(w.time_s.len()));
    let trend_pts = decimate_min_max(&th, &trend, columns);
    let x = padded_range(th.iter().copied());
    let y = padded_range(raw.iter().map(|p| p.1));
    let mut chart = panel(area, theme, None, x.clone(), y, "t (h)", "ω (deg/h)")?;
    let mut entries = Vec::new();
    chart
        .draw_series(LineSeries::new(raw, line_style(theme.data, theme, 1.0)))
        .map_err(err)?;
    entries.push(("ω per revolution".to_string(), theme.data));
    chart
        .draw_series(LineSeries::new(
            trend_pts,
            line_style(palette::BLUE, theme, 2.0),
        ))
        .map_err(err)?;
    entries.push((
        format!("moving mean ({} rev)", trend_window(w.time_s.len())),
        palette::BLUE,
    ));
    let m = a.mean_rate_deg_h;
    chart
        .draw_series(LineSeries::new(
            vec![(x.start, m), (x.end, m)],
            line_style(palette::VERMILLION, theme, 1.5),
        ))
        .map_err(err)?;
    entries.push((format!("Ω_m = {:.4} deg/h", m), palette::VERMILLION));
    legend(&chart.plotting_area().strip_coord_spec(), &entries, theme)
}

fn draw_theta<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &RunAnalysis,
    w: &Span,
    theme: &Theme,
    columns: usize,
    four: bool,
) -> PlotResult {
    let fit = if four { &a.fit4 } else { &a.fit3 };
    let (h, _) = area.dim_in_pixel();
    let _ = h;
    let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 * 64 / 100);
    let th = hours(w.time_s);
    let data = decimate_min_max(&th, w.theta_arcsec, columns);
    let (t0, t1) = (w.t0_s, w.t1_s);
    let fitted = curve(t0, t1, columns, |t| fit.model.value_arcsec(t));
    let x = padded_range(th.iter().copied());
    let y = padded_range(data.iter().map(|p| p.1).chain(fitted.iter().map(|p| p.1)));
    let mut chart = panel(&top, theme, None, x.clone(), y, "", "Θ (arcsec)")?;
    let mut entries = Vec::new();
    if four {
        let b = band(a, w, columns / 2, false, 0.0);
        draw_band(&mut chart, &b, palette::VERMILLION)?;
        if !b.is_empty() {
            entries.push((
                "95% band of the fit (noise model)".to_string(),
                palette::VERMILLION_BAND,
            ));
        }
    }
    chart
        .draw_series(LineSeries::new(data, line_style(palette::BLUE, theme, 1.5)))
        .map_err(err)?;
    entries.push(("Θ(t), Eq. 6".to_string(), palette::BLUE));
    let label = if four {
        format!("4-term fit, RMS {:.3} arcsec", fit.rms_arcsec)
    } else {
        format!("3-term fit, RMS {:.3} arcsec", fit.rms_arcsec)
    };
    chart
        .draw_series(DashedLineSeries::new(
            fitted,
            theme.px(6.0),
            theme.px(4.0),
            line_style(palette::VERMILLION, theme, 2.0),
        ))
        .map_err(err)?;
    entries.push((label.to_string(), palette::VERMILLION));
    legend(&chart.plotting_area().strip_coord_spec(), &entries, theme)?;
    let residual: Vec<f64> = w
        .time_s
        .iter()
        .zip(w.theta_arcsec)
        .map(|(&t, &y)| y - fit.model.value_arcsec(t))
        .collect();
    let res = decimate_min_max(&th, &residual, columns);
    let yr = padded_range(res.iter().map(|p| p.1));
    let mut chart = panel(
        &bottom,
        theme,
        None,
        x.clone(),
        yr,
        "t (h)",
        "residual (arcsec)",
    )?;
    chart
        .draw_series(LineSeries::new(
            vec![(x.start, 0.0), (x.end, 0.0)],
            theme.foreground.mix(0.5),
        ))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(res, line_style(palette::GREEN, theme, 1.0)))
        .map_err(err)?;
    Ok(())
}

fn draw_sfc_change<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &RunAnalysis,
    w: &Span,
    theme: &Theme,
    columns: usize,
) -> PlotResult {
    let th = hours(w.time_s);
    let window = trend_window(w.time_s.len());
    let trend = moving_average(w.rate_deg_h, window);
    let trend_pts = decimate_min_max(&th, &trend, columns);
    let (t0, t1) = (w.t0_s, w.t1_s);
    let model = curve(t0, t1, columns, |t| {
        a.fit4.model.slope_arcsec_per_s(t) + a.mean_rate_deg_h
    });
    let x = padded_range(th.iter().copied());
    let y = padded_range(
        trend_pts
            .iter()
            .map(|p| p.1)
            .chain(model.iter().map(|p| p.1)),
    );
    let mut chart = panel(area, theme, None, x, y, "t (h)", "rate (deg/h)")?;
    let mut entries = Vec::new();
    let b = band(a, w, columns / 2, true, a.mean_rate_deg_h);
    draw_band(&mut chart, &b, palette::VERMILLION)?;
    if !b.is_empty() {
        entries.push((
            "95% band of dΘ/dt (noise model)".to_string(),
            palette::VERMILLION_BAND,
        ));
    }
    chart
        .draw_series(LineSeries::new(
            trend_pts,
            line_style(theme.data, theme, 1.5),
        ))
        .map_err(err)?;
    entries.push((format!("ω, moving mean ({window} rev)"), theme.data));
    chart
        .draw_series(LineSeries::new(
            model,
            line_style(palette::VERMILLION, theme, 2.5),
        ))
        .map_err(err)?;
    entries.push(("dΘ/dt + Ω_m (Eq. 9)".to_string(), palette::VERMILLION));
    legend(&chart.plotting_area().strip_coord_spec(), &entries, theme)
}

fn draw_corrected<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    w: &Span,
    theme: &Theme,
    columns: usize,
) -> PlotResult {
    let th = hours(w.time_s);
    let window = trend_window(w.time_s.len());
    let before = moving_average(w.rate_deg_h, window);
    let after = moving_average(w.corrected_rate_deg_h, window);
    let raw = decimate_min_max(&th, w.corrected_rate_deg_h, columns);
    let before_pts = decimate_min_max(&th, &before, columns);
    let after_pts = decimate_min_max(&th, &after, columns);
    let x = padded_range(th.iter().copied());
    let y = padded_range(raw.iter().map(|p| p.1));
    let sd_before = std_dev(w.rate_deg_h);
    let sd_after = std_dev(w.corrected_rate_deg_h);
    let sd_before_trend = std_dev(&before);
    let sd_after_trend = std_dev(&after);
    let mut chart = panel(area, theme, None, x, y, "t (h)", "ω − dΘ/dt (deg/h)")?;
    let mut entries = Vec::new();
    chart
        .draw_series(LineSeries::new(raw, line_style(theme.data, theme, 1.0)))
        .map_err(err)?;
    entries.push((
        format!(
            "corrected, σ {:.3} deg/h (before {:.3})",
            sd_after, sd_before
        ),
        theme.data,
    ));
    chart
        .draw_series(LineSeries::new(
            before_pts,
            line_style(palette::ORANGE, theme, 2.0),
        ))
        .map_err(err)?;
    entries.push((
        format!("before, moving mean: σ {:.4} deg/h", sd_before_trend),
        palette::ORANGE,
    ));
    chart
        .draw_series(LineSeries::new(
            after_pts,
            line_style(palette::BLUE, theme, 2.0),
        ))
        .map_err(err)?;
    entries.push((
        format!("after, moving mean: σ {:.4} deg/h", sd_after_trend),
        palette::BLUE,
    ));
    legend(&chart.plotting_area().strip_coord_spec(), &entries, theme)
}

fn draw_sfc_terms<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &RunAnalysis,
    w: &Span,
    theme: &Theme,
    columns: usize,
) -> PlotResult {
    let terms = a.terms;
    let (t0, t1) = (w.t0_s, w.t1_s);
    let sum = curve(t0, t1, columns, |t| {
        let (c, l, e) = terms.at(t);
        c + l + e
    });
    let constant = curve(t0, t1, 2, |t| terms.at(t).0);
    let linear = curve(t0, t1, 2, |t| terms.at(t).1);
    let exponential = curve(t0, t1, columns, |t| terms.at(t).2);
    let x = padded_range([t0 / HOUR_S, t1 / HOUR_S].into_iter());
    let y = padded_range(
        sum.iter()
            .chain(&constant)
            .chain(&linear)
            .chain(&exponential)
            .map(|p| p.1)
            .chain([0.0]),
    );
    let mut chart = panel(area, theme, None, x, y.clone(), "t (h)", "ΔSFC (ppm)")?;
    let mut entries = Vec::new();
    let series: [(Vec<(f64, f64)>, RGBColor, String, f64); 4] = [
        (
            constant,
            palette::GREEN,
            format!("ΔSFC0 = {:.4} ppm", terms.dsfc0_ppm),
            1.5,
        ),
        (
            linear,
            palette::ORANGE,
            format!("ΔSFC1·t, ΔSFC1 = {:.4} ppm/h", terms.dsfc1_ppm_per_h),
            1.5,
        ),
        (
            exponential,
            palette::PURPLE,
            format!("ΔSFC2·e^(−αt), ΔSFC2 = {:.4} ppm", terms.dsfc2_ppm),
            1.5,
        ),
        (sum, palette::BLUE, "ΔSFC(t), sum".to_string(), 2.5),
    ];
    for (pts, color, label, width) in series {
        chart
            .draw_series(LineSeries::new(pts, line_style(color, theme, width)))
            .map_err(err)?;
        entries.push((label.to_string(), color));
    }
    let tau_h = terms.thermal_delay_s / HOUR_S;
    if tau_h.is_finite() && tau_h > t0 / HOUR_S && tau_h < t1 / HOUR_S {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(tau_h, y.start), (tau_h, y.end)],
                theme.px(4.0),
                theme.px(4.0),
                line_style(theme.foreground, theme, 1.0),
            ))
            .map_err(err)?;
        let style = theme.font(11.0).pos(Pos::new(HPos::Left, VPos::Top));
        chart
            .draw_series(std::iter::once(Text::new(
                format!(" 1/α = {:.0} s", terms.thermal_delay_s),
                (tau_h, y.end),
                style,
            )))
            .map_err(err)?;
    }
    legend(&chart.plotting_area().strip_coord_spec(), &entries, theme)
}

/// Overlapping Allan deviation (deg/h) vs τ (s) on log-log axes, with 95%
/// intervals (χ², equivalent degrees of freedom), before and after.
pub fn draw_allan<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    before: &[AllanPoint],
    after: &[AllanPoint],
    theme: &Theme,
) -> PlotResult {
    let all = || before.iter().chain(after);
    if all().next().is_none() {
        return Ok(());
    }
    let (t_lo, t_hi) = all().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.tau_s), b.max(p.tau_s))
    });
    let (s_lo, s_hi) = all().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.ci95[0].max(p.adev * 0.2)), b.max(p.ci95[1]))
    });
    let x = (t_lo / 1.5)..(t_hi * 1.5);
    let y = (s_lo / 1.5).max(1e-12)..(s_hi * 1.5).max(1e-11);
    // plotters lists the log axis's key points from one end to the other:
    // with an infinite or absurd end (a run of counts of 1e300) that list
    // is gigabytes. Such a curve is not drawn.
    let sane = |r: &std::ops::Range<f64>| {
        r.start.is_finite() && r.end.is_finite() && r.start > 0.0 && r.end / r.start < 1e30
    };
    if !(sane(&x) && sane(&y)) {
        return Err(
            "the Allan deviation has non-finite or absurd values (check the run's counts and periods); not drawn"
                .to_string(),
        );
    }
    let mut chart = ChartBuilder::on(area)
        .margin(theme.px(8.0))
        .x_label_area_size(theme.px(34.0))
        .y_label_area_size(theme.px(62.0))
        .build_cartesian_2d(x.log_scale(), y.clone().log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .light_line_style(theme.background)
        .bold_line_style(theme.grid)
        .axis_style(theme.foreground)
        .label_style(theme.font(11.0))
        .axis_desc_style(theme.font(12.0))
        .x_desc("averaging time τ (s)")
        .y_desc("Allan deviation σ(τ) (deg/h)")
        .x_label_formatter(&|v| short_number(*v))
        .y_label_formatter(&|v| short_number(*v))
        .draw()
        .map_err(err)?;
    let mut entries = Vec::new();
    for (points, color, label) in [
        (before, palette::ORANGE, "before correction"),
        (after, palette::BLUE, "after correction"),
    ] {
        if points.is_empty() {
            continue;
        }
        chart
            .draw_series(points.iter().map(|p| {
                ErrorBar::new_vertical(
                    p.tau_s,
                    p.ci95[0].max(y.start),
                    p.adev,
                    p.ci95[1],
                    color.stroke_width(theme.px(1.0)),
                    theme.px(5.0),
                )
            }))
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|p| (p.tau_s, p.adev)),
                line_style(color, theme, 2.0),
            ))
            .map_err(err)?;
        entries.push((format!("{label} (95% intervals)"), color));
    }
    legend(&chart.plotting_area().strip_coord_spec(), &entries, theme)
}

/// Several runs: their ΔSFC(t) curves overlaid (left) and α, 1/α, ΔSFC0/1/2
/// per run as points (right).
pub fn draw_comparison<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    runs: &[&RunAnalysis],
    theme: &Theme,
) -> PlotResult {
    area.fill(&theme.background).map_err(err)?;
    if runs.is_empty() {
        return Ok(());
    }
    let (w, _) = area.dim_in_pixel();
    let (left, right) = area.split_horizontally(w * 55 / 100);
    let columns = (w as usize / 2).max(50);
    let curves: Vec<Vec<(f64, f64)>> = runs
        .iter()
        .map(|a| {
            let terms = a.terms;
            curve(a.time_s[0], a.duration_s(), columns, move |t| {
                let (c, l, e) = terms.at(t);
                c + l + e
            })
        })
        .collect();
    let x = padded_range(curves.iter().flatten().map(|p| p.0));
    let y = padded_range(curves.iter().flatten().map(|p| p.1));
    let mut chart = panel(
        &left,
        theme,
        Some("ΔSFC(t) per run"),
        x,
        y,
        "t (h)",
        "ΔSFC (ppm)",
    )?;
    let mut entries = Vec::new();
    for (k, pts) in curves.into_iter().enumerate() {
        let color = palette::SERIES[k % palette::SERIES.len()];
        let name = runs[k].name.clone();
        chart
            .draw_series(LineSeries::new(pts, line_style(color, theme, 1.5)))
            .map_err(err)?;
        entries.push((name.to_string(), color));
    }
    if runs.len() <= 12 {
        legend(&chart.plotting_area().strip_coord_spec(), &entries, theme)?;
    }
    type Pick = fn(&RunAnalysis) -> Option<Estimate>;
    let quantities: [(&str, Pick); 5] = [
        ("α (1/s)", |a| a.uncertainty.map(|u| u.alpha_per_s)),
        ("1/α (s)", |a| a.uncertainty.map(|u| u.thermal_delay_s)),
        ("ΔSFC0 (ppm)", |a| a.uncertainty.map(|u| u.dsfc0_ppm)),
        ("ΔSFC1 (ppm/h)", |a| {
            a.uncertainty.map(|u| u.dsfc1_ppm_per_h)
        }),
        ("ΔSFC2 (ppm)", |a| a.uncertainty.map(|u| u.dsfc2_ppm)),
    ];
    let values_of: [fn(&RunAnalysis) -> f64; 5] = [
        |a| a.terms.alpha_per_s,
        |a| a.terms.thermal_delay_s,
        |a| a.terms.dsfc0_ppm,
        |a| a.terms.dsfc1_ppm_per_h,
        |a| a.terms.dsfc2_ppm,
    ];
    let cells = right.split_evenly((quantities.len(), 1));
    for ((cell, (label, pick)), value_of) in cells.iter().zip(quantities).zip(values_of) {
        let values: Vec<f64> = runs.iter().map(|a| value_of(a)).collect();
        // 95% intervals as error bars, where the run has them.
        let bars: Vec<Option<[f64; 2]>> = runs.iter().map(|a| pick(a).map(|e| e.ci95)).collect();
        let x = -0.5..(runs.len() as f64 - 0.5);
        let y = padded_range(
            values
                .iter()
                .copied()
                .chain(bars.iter().flatten().flat_map(|b| [b[0], b[1]])),
        );
        let mut chart = ChartBuilder::on(cell)
            .margin(theme.px(4.0))
            .x_label_area_size(theme.px(6.0))
            .y_label_area_size(theme.px(62.0))
            .build_cartesian_2d(x, y)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .disable_x_axis()
            .light_line_style(theme.background)
            .bold_line_style(theme.grid)
            .axis_style(theme.foreground)
            .label_style(theme.font(10.0))
            .axis_desc_style(theme.font(11.0))
            .y_desc(label)
            .y_labels(3)
            .y_label_formatter(&|v| short_number(*v))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(
                bars.iter()
                    .zip(&values)
                    .enumerate()
                    .filter_map(|(k, (b, &v))| {
                        b.map(|[lo, hi]| {
                            ErrorBar::new_vertical(
                                k as f64,
                                lo,
                                v,
                                hi,
                                palette::SERIES[k % palette::SERIES.len()]
                                    .stroke_width(theme.px(1.5)),
                                theme.px(8.0),
                            )
                        })
                    }),
            )
            .map_err(err)?;
        chart
            .draw_series(values.iter().enumerate().map(|(k, &v)| {
                Circle::new(
                    (k as f64, v),
                    theme.px(4.0),
                    palette::SERIES[k % palette::SERIES.len()].filled(),
                )
            }))
            .map_err(err)?;
    }
    Ok(())
}

/// Nominal counts per revolution for a K_n (pulses), for axis notes.
pub fn nominal_counts(kn_pulse_per_arcsec: f64) -> f64 {
    kn_pulse_per_arcsec * ARCSEC_PER_REV
}

pub use text_measure::{estimated_text_size, WithTextMeasure};

/// Text measurement without plotters' font machinery.
mod text_measure {
    use plotters::prelude::DrawingBackend;
    use plotters_backend::{
        BackendColor, BackendCoord, BackendStyle as Stroke, BackendTextStyle as TextLike,
        DrawingErrorKind,
    };

    /// A backend whose text is measured by `measure(text, size_px)` instead of
    /// by plotters' font machinery (which on wasm inserts a `<span>` with an
    /// inline style into the page: refused by the page's Content-Security-Policy
    /// and impossible without a DOM). Everything else is `inner`'s.
    pub struct WithTextMeasure<B, F> {
        pub inner: B,
        pub measure: F,
    }

    /// Text width of sans-serif text without a font at hand: 0.56 em per
    /// character, close to Arial/DejaVu Sans on digits and lower case.
    pub fn estimated_text_size(text: &str, size_px: f64) -> (u32, u32) {
        (
            (0.56 * size_px * text.chars().count() as f64).ceil() as u32,
            size_px.ceil() as u32,
        )
    }

    impl<B: DrawingBackend, F: Fn(&str, &str, f64) -> (u32, u32)> DrawingBackend
        for WithTextMeasure<B, F>
    {
        type ErrorType = B::ErrorType;

        fn get_size(&self) -> (u32, u32) {
            self.inner.get_size()
        }
        fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<B::ErrorType>> {
            self.inner.ensure_prepared()
        }
        fn present(&mut self) -> Result<(), DrawingErrorKind<B::ErrorType>> {
            self.inner.present()
        }
        fn draw_pixel(
            &mut self,
            point: BackendCoord,
            color: BackendColor,
        ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
            self.inner.draw_pixel(point, color)
        }
        fn draw_line<S: Stroke>(
            &mut self,
            from: BackendCoord,
            to: BackendCoord,
            style: &S,
        ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
            self.inner.draw_line(from, to, style)
        }
        fn draw_rect<S: Stroke>(
            &mut self,
            upper_left: BackendCoord,
            bottom_right: BackendCoord,
            style: &S,
            fill: bool,
        ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
            self.inner.draw_rect(upper_left, bottom_right, style, fill)
        }
        fn draw_path<S: Stroke, I: IntoIterator<Item = BackendCoord>>(
            &mut self,
            path: I,
            style: &S,
        ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
            self.inner.draw_path(path, style)
        }
        fn draw_circle<S: Stroke>(
            &mut self,
            center: BackendCoord,
            radius: u32,
            style: &S,
            fill: bool,
        ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
            self.inner.draw_circle(center, radius, style, fill)
        }
        fn fill_polygon<S: Stroke, I: IntoIterator<Item = BackendCoord>>(
            &mut self,
            vert: I,
            style: &S,
        ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
            self.inner.fill_polygon(vert, style)
        }
        fn draw_text<S: TextLike>(
            &mut self,
            text: &str,
            style: &S,
            pos: BackendCoord,
        ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
            self.inner.draw_text(text, style, pos)
        }
        fn estimate_text_size<S: TextLike>(
            &self,
            text: &str,
            style: &S,
        ) -> Result<(u32, u32), DrawingErrorKind<B::ErrorType>> {
            let font = format!(
                "{} {}px {}",
                TextLike::style(style).as_str(),
                TextLike::size(style),
                TextLike::family(style).as_str()
            );
            Ok((self.measure)(text, &font, TextLike::size(style)))
        }
    }
}

fn svg_area(
    svg: &mut String,
    width: u32,
    height: u32,
) -> DrawingArea<WithTextMeasure<SVGBackend<'_>, impl Fn(&str, &str, f64) -> (u32, u32)>, Shift> {
    WithTextMeasure {
        inner: SVGBackend::with_string(svg, (width, height)),
        measure: |text: &str, _font: &str, size: f64| estimated_text_size(text, size),
    }
    .into_drawing_area()
}

/// A figure as an SVG document (command line, HTML report, tests).
pub fn figure_svg(
    figure: Figure,
    a: &RunAnalysis,
    width: u32,
    height: u32,
    theme: &Theme,
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let area = svg_area(&mut svg, width, height);
        draw_figure(&area, figure, a, theme)?;
        area.present().map_err(err)?;
    }
    Ok(svg)
}

/// The comparison figure as SVG.
pub fn comparison_svg(
    runs: &[&RunAnalysis],
    width: u32,
    height: u32,
    theme: &Theme,
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let area = svg_area(&mut svg, width, height);
        draw_comparison(&area, runs, theme)?;
        area.present().map_err(err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_a_spike() {
        let x: Vec<f64> = (0..100_000).map(|i| i as f64).collect();
        let mut y = vec![0.0; 100_000];
        y[54_321] = 50.0;
        y[7_777] = -20.0;
        let d = decimate_min_max(&x, &y, 300);
        assert!(d.len() <= 600);
        assert!(d.iter().any(|p| p.1 == 50.0 && p.0 == 54_321.0));
        assert!(d.iter().any(|p| p.1 == -20.0));
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0));
    }

    #[test]
    fn an_allan_curve_of_absurd_values_is_refused_not_drawn() {
        let point = |tau_s: f64, adev: f64| AllanPoint {
            tau_s,
            adev,
            m: 1,
            n_terms: 10,
            edf: 10.0,
            ci68: [adev * 0.8, adev * 1.2],
            ci95: [adev * 0.5, adev * 2.0],
            noise: crate::allan::PowerLawNoise::WhiteFm,
        };
        for curve in [
            vec![point(1.5, 1.0), point(3.0, f64::INFINITY)],
            vec![point(1.5, 1e-300), point(3.0, 1e300)],
        ] {
            let mut svg = String::new();
            let area = svg_area(&mut svg, 320, 200);
            assert!(draw_allan(&area, &curve, &[], &Theme::light(1.0)).is_err());
        }
        // A NaN point is left out by the ranges; drawing does not panic.
        let mut svg = String::new();
        let area = svg_area(&mut svg, 320, 200);
        let _ = draw_allan(
            &area,
            &[point(f64::NAN, 1.0), point(3.0, 1.0)],
            &[],
            &Theme::light(1.0),
        );
    }

    #[test]
    fn moving_average_of_constant() {
        assert!(moving_average(&[2.0; 50], 7)
            .iter()
            .all(|&v| (v - 2.0).abs() < 1e-15));
    }
}
