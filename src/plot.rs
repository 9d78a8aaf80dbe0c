//! The paper's figures, drawn with plotters on any `DrawingBackend`: the
//! page draws them on a canvas, the command-line tool and the tests as SVG.
//!
//! Long series are decimated to the pixel width by keeping the minimum and
//! the maximum of each pixel column ([`decimate_min_max`]), so a spike in a
//! million revolutions is still drawn.

use crate::allan::AllanPoint;
use crate::analysis::RunAnalysis;
use crate::format::{fixed, sig, Decimals};
use crate::stats::{moving_average_values, std_dev, std_dev_of};
use crate::uncertainty::{bands_at, Estimate, Z95};
use crate::units::ARCSEC_PER_REV;
use plotters::coord::ranged1d::{BoldPoints, Ranged};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::Serialize;

mod plan_figure;
pub use plan_figure::{draw_plan, plan_figure_terms, plan_svg};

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
    /// Backend pixels per CSS pixel: device pixel ratio × `oversample`.
    pub scale: f64,
    /// Backend pixels per device pixel: more than 1 on a backend that draws
    /// at sub-pixel precision (the page's canvas), so that curves are smooth
    /// lines rather than steps of whole pixels.
    pub oversample: f64,
}

impl Theme {
    /// A band's colour in a legend: `color` at 40% over the background (a
    /// band is drawn at 25%; a thin legend line needs a little more), so
    /// that the swatch matches the band in the light and the dark theme.
    pub fn band_legend(&self, color: RGBColor) -> RGBColor {
        let blend = |c: u8, b: u8| (0.4 * f64::from(c) + 0.6 * f64::from(b)) as u8;
        let bg = self.background;
        RGBColor(
            blend(color.0, bg.0),
            blend(color.1, bg.1),
            blend(color.2, bg.2),
        )
    }

    pub fn light(scale: f64) -> Self {
        Theme {
            background: WHITE,
            foreground: RGBColor(0x22, 0x22, 0x22),
            grid: RGBColor(0xE4, 0xE4, 0xE4),
            data: RGBColor(0x9A, 0x9A, 0x9A),
            scale,
            oversample: 1.0,
        }
    }

    pub fn dark(scale: f64) -> Self {
        Theme {
            background: RGBColor(0x1B, 0x1D, 0x22),
            foreground: RGBColor(0xE6, 0xE6, 0xE6),
            grid: RGBColor(0x33, 0x36, 0x3D),
            data: RGBColor(0x80, 0x84, 0x8C),
            scale,
            oversample: 1.0,
        }
    }

    /// The same theme on a backend with `oversample` pixels per device pixel.
    pub fn oversampled(self, oversample: f64) -> Self {
        Theme {
            scale: self.scale * oversample,
            oversample,
            ..self
        }
    }

    pub(crate) fn px(&self, v: f64) -> u32 {
        (v * self.scale).round().max(1.0) as u32
    }

    pub(crate) fn font(&self, size: f64) -> TextStyle<'static> {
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
            Figure::Theta3 => "Fig. 3b-like: angle-time curve Θ(t) and 3-term fit (ΔSFC1 = 0)",
            Figure::SfcChange => "Fig. 4a-like: scale-factor change dΘ/dt + Ω_m",
            Figure::Corrected => "Fig. 4b-like: corrected output",
            Figure::SfcTerms => "Eq. 10: ΔSFC(t) and its three terms",
            Figure::Allan => "Allan deviation of the output, before and after the correction",
            Figure::Temperature => "Temperature and its first-order response (τ_T beside 1/α)",
        }
    }
}

/// Per-revolution values read by index: a stored column, or values made
/// where they are read ([`SamplesOf`]: hours from seconds, residuals,
/// corrected rates), so that a figure of a long run holds no copy of them.
pub trait Samples {
    fn len(&self) -> usize;
    fn at(&self, i: usize) -> f64;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl Samples for [f64] {
    fn len(&self) -> usize {
        <[f64]>::len(self)
    }
    fn at(&self, i: usize) -> f64 {
        self[i]
    }
}

impl Samples for Vec<f64> {
    fn len(&self) -> usize {
        Vec::len(self)
    }
    fn at(&self, i: usize) -> f64 {
        self[i]
    }
}

/// `len` values, the i-th made by `value(i)` each time it is read.
pub struct SamplesOf<F> {
    pub len: usize,
    pub value: F,
}

impl<F: Fn(usize) -> f64> Samples for SamplesOf<F> {
    fn len(&self) -> usize {
        self.len
    }
    fn at(&self, i: usize) -> f64 {
        (self.value)(i)
    }
}

/// The times `t_s` in hours, made where they are read.
fn hours(t_s: &[f64]) -> SamplesOf<impl Fn(usize) -> f64 + '_> {
    SamplesOf {
        len: t_s.len(),
        value: move |i| t_s[i] / HOUR_S,
    }
}

/// The values of `x`, in order.
fn values(x: &(impl Samples + ?Sized)) -> impl Iterator<Item = f64> + '_ {
    (0..x.len()).map(move |i| x.at(i))
}

/// Min/max decimation: at most two points per pixel column, in time order,
/// keeping every column's extremes.
pub fn decimate_min_max(
    x: &(impl Samples + ?Sized),
    y: &(impl Samples + ?Sized),
    columns: usize,
) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    decimate_min_max_of(
        &FirstOf { samples: x, len: n },
        (0..n).map(|i| y.at(i)),
        columns,
    )
}

/// The first `len` of `samples`.
struct FirstOf<'a, S: Samples + ?Sized> {
    samples: &'a S,
    len: usize,
}

impl<S: Samples + ?Sized> Samples for FirstOf<'_, S> {
    fn len(&self) -> usize {
        self.len
    }
    fn at(&self, i: usize) -> f64 {
        self.samples.at(i)
    }
}

/// [`decimate_min_max`] of the values `y` yields in order, one for each of
/// `x`: a series computed as it is visited, such as Θ
/// ([`RunAnalysis::theta_arcsec_iter`]), is decimated without storing it.
pub fn decimate_min_max_of(
    x: &(impl Samples + ?Sized),
    y: impl Iterator<Item = f64>,
    columns: usize,
) -> Vec<(f64, f64)> {
    let n = x.len();
    let mut y = y.take(n);
    if n <= 2 * columns.max(1) {
        return y.enumerate().map(|(i, v)| (x.at(i), v)).collect();
    }
    let (x0, x1) = (x.at(0), x.at(n - 1));
    let width = (x1 - x0).max(f64::MIN_POSITIVE);
    let mut out = Vec::with_capacity(2 * columns + 2);
    let mut i = 0;
    for c in 0..columns {
        let edge = x0 + width * (c + 1) as f64 / columns as f64;
        let start = i;
        let (mut lo, mut hi) = (i, i);
        let (mut y_lo, mut y_hi) = (f64::NAN, f64::NAN);
        while i < n && (x.at(i) <= edge || c + 1 == columns) {
            let Some(yi) = y.next() else {
                break;
            };
            if i == start {
                (y_lo, y_hi) = (yi, yi);
            }
            if yi < y_lo {
                (lo, y_lo) = (i, yi);
            }
            if yi > y_hi {
                (hi, y_hi) = (i, yi);
            }
            i += 1;
        }
        if i == start {
            continue;
        }
        let ((a, ya), (b, yb)) = if lo <= hi {
            ((lo, y_lo), (hi, y_hi))
        } else {
            ((hi, y_hi), (lo, y_lo))
        };
        out.push((x.at(a), ya));
        if b != a {
            out.push((x.at(b), yb));
        }
    }
    out
}

/// Smoothing window for trend lines: about 1/200 of the run, at least 5.
fn trend_window(n: usize) -> usize {
    (n / 200).max(5)
}

fn padded_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    padded_range_by(values, 0.05)
}

/// The range of the finite `values`, widened by `pad` of its span each side.
fn padded_range_by(values: impl Iterator<Item = f64>, pad: f64) -> std::ops::Range<f64> {
    padded_bounds(finite_bounds(values, None), pad)
}

/// The least and greatest of the finite `values`, and of `so_far` (the
/// bounds of values before them), (∞, −∞) when there are none.
pub(crate) fn finite_bounds(
    values: impl Iterator<Item = f64>,
    so_far: Option<(f64, f64)>,
) -> (f64, f64) {
    values.fold(
        so_far.unwrap_or((f64::INFINITY, f64::NEG_INFINITY)),
        widened,
    )
}

/// The bounds `(lo, hi)` widened to hold `v`, when `v` is finite.
fn widened((lo, hi): (f64, f64), v: f64) -> (f64, f64) {
    if v.is_finite() {
        (lo.min(v), hi.max(v))
    } else {
        (lo, hi)
    }
}

/// The range `lo … hi` of [`finite_bounds`], widened by `pad` of its span
/// each side.
pub(crate) fn padded_bounds((lo, hi): (f64, f64), pad: f64) -> std::ops::Range<f64> {
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let pad = if hi > lo {
        pad * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.05
    };
    (lo - pad)..(hi + pad)
}

/// Error of a drawing, as text (the page shows it; the CLI prints it).
pub type PlotResult<T = ()> = Result<T, String>;

pub(crate) fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("drawing failed: {e:?}")
}

const HOUR_S: f64 = 3600.0;

/// A line series in hours from a function of t (s), sampled at `samples`
/// points (two per device pixel: smooth, not per-pixel steps).
fn curve(t0_s: f64, t1_s: f64, samples: usize, f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    let m = samples.max(2);
    (0..m)
        .map(|k| {
            let t = t0_s + (t1_s - t0_s) * k as f64 / (m - 1) as f64;
            (t / HOUR_S, f(t))
        })
        .collect()
}

/// At most `max` of the points (x, y), evenly spaced in index: the faint
/// per-revolution dots under a moving mean.
fn subsample(
    x: &(impl Samples + ?Sized),
    y: &(impl Samples + ?Sized),
    max: usize,
) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    let step = n.div_ceil(max.max(1)).max(1);
    (0..n).step_by(step).map(|i| (x.at(i), y.at(i))).collect()
}

pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Where a figure's parts are, in the backend's pixels: what the page needs
/// to turn a pointer position into a time (drag-zoom, readout) and what the
/// tests check (the legend outside the data, the tick labels).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FigureLayout {
    pub panels: Vec<PanelLayout>,
    /// `[x0, y0, x1, y1]` of the legend band, above every panel.
    pub legend: Option<[f64; 4]>,
}

/// One plotting area of a figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PanelLayout {
    /// `[x0, y0, x1, y1]` of the plotting area (inside the axes).
    pub rect: [f64; 4],
    pub x_range: [f64; 2],
    pub y_range: [f64; 2],
    /// The x axis is the run's time in hours (zoom and readout apply).
    pub time_axis: bool,
    pub x_ticks: Vec<String>,
    pub y_ticks: Vec<String>,
}

impl FigureLayout {
    /// The layout in units `k` times the backend's pixels (1 / scale: CSS px).
    pub fn scaled(mut self, k: f64) -> Self {
        let s = |r: &mut [f64; 4]| r.iter_mut().for_each(|v| *v *= k);
        self.panels.iter_mut().for_each(|p| s(&mut p.rect));
        self.legend.iter_mut().for_each(s);
        self
    }

    fn push<DB: DrawingBackend, X: Ranged<ValueType = f64>, Y: Ranged<ValueType = f64>>(
        &mut self,
        chart: &ChartContext<'_, DB, Cartesian2d<X, Y>>,
        time_axis: bool,
        x_ticks: Vec<String>,
        y_ticks: Vec<String>,
    ) {
        let (px, py) = chart.plotting_area().get_pixel_range();
        let (x, y) = (chart.x_range(), chart.y_range());
        self.panels.push(PanelLayout {
            rect: [
                px.start as f64,
                py.start as f64,
                px.end as f64,
                py.end as f64,
            ],
            x_range: [x.start, x.end],
            y_range: [y.start, y.end],
            time_axis,
            x_ticks,
            y_ticks,
        });
    }
}

/// Tick labels that differ from each other: the fewest decimals (or
/// mantissa digits, for magnitudes outside 1e-3 … 1e6) that tell every key
/// point apart, in [`crate::format::fixed`]'s one notation.
pub(crate) fn tick_decimals(keys: &[f64], log: bool) -> Decimals {
    let top = keys.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let candidate = |d: usize| {
        if log {
            Decimals::Sig(d + 1)
        } else if top == 0.0 || (1e-3..1e6).contains(&top) {
            Decimals::Plain(d)
        } else {
            Decimals::Exponent {
                exponent: top.log10().floor() as i32,
                mantissa: d,
            }
        }
    };
    (0..=12)
        .map(candidate)
        .find(|&d| {
            // Compared as rounded (a tick at zero is shown as "0", but
            // "0" beside "0.0" for 0.001 would not tell them apart).
            let labels: Vec<String> = keys.iter().map(|&v| fixed(v, d)).collect();
            labels
                .iter()
                .enumerate()
                .all(|(i, l)| !labels[..i].contains(l))
        })
        .unwrap_or(candidate(12))
}

pub(crate) fn tick_text(v: f64, d: Decimals) -> String {
    // Ticks at zero come out as ±1e-17 from the floating-point steps.
    if v.abs() < 1e-12 {
        return "0".into();
    }
    fixed(v, d)
}

/// The key points plotters labels on a linear axis with `n` labels.
pub(crate) fn linear_keys(range: &std::ops::Range<f64>, n: usize) -> Vec<f64> {
    RangedCoordf64::from(range.clone()).key_points(BoldPoints(n))
}

/// An axis of a panel: its range, title and how many labels.
pub(crate) struct Axis<'s> {
    pub(crate) range: std::ops::Range<f64>,
    pub(crate) desc: &'s str,
    /// 0: no labels (a panel above another that shares its x axis).
    pub(crate) labels: usize,
}

impl<'s> Axis<'s> {
    /// The run's time in hours, as every time figure has it.
    fn time_h(range: std::ops::Range<f64>) -> Axis<'static> {
        Axis {
            range,
            desc: "t (h)",
            labels: 8,
        }
    }
    /// A value axis with six labels.
    pub(crate) fn values(range: std::ops::Range<f64>, desc: &'s str) -> Axis<'s> {
        Axis {
            range,
            desc,
            labels: 6,
        }
    }
    fn keys(&self) -> Vec<f64> {
        linear_keys(&self.range, self.labels.max(1))
    }
    pub(crate) fn decimals(&self) -> Decimals {
        tick_decimals(&self.keys(), false)
    }
}

/// Width of a y axis's label area wide enough for the labels of every
/// axis in `axes` (so that stacked panels line up).
pub(crate) fn y_label_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    theme: &Theme,
    axes: &[&Axis],
) -> u32 {
    let font = theme.font(TICK_PT);
    let widest = axes
        .iter()
        .flat_map(|a| {
            let d = a.decimals();
            a.keys().into_iter().map(move |v| tick_text(v, d))
        })
        .filter_map(|t| area.estimate_text_size(&t, &font).ok())
        .map(|(w, _)| w)
        .max()
        .unwrap_or(0);
    widest + theme.px(DESC_PT + 16.0)
}

/// Sizes of the figures' text (CSS px at scale 1).
pub(crate) const TICK_PT: f64 = 12.0;
pub(crate) const DESC_PT: f64 = 12.5;
const LEGEND_PT: f64 = 12.0;

/// One chart panel: axes with units, unique tick labels, mesh; recorded in
/// `layout`.
pub(crate) fn panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    theme: &Theme,
    (x, y): (Axis, Axis),
    y_area: u32,
    time_axis: bool,
    layout: &mut FigureLayout,
) -> Result<Chart<'a, DB>, String> {
    let (xd, yd) = (x.decimals(), y.decimals());
    let x_area = if x.labels == 0 {
        theme.px(6.0)
    } else {
        theme.px(TICK_PT + DESC_PT + 16.0)
    };
    let mut chart = ChartBuilder::on(area)
        .margin(theme.px(8.0))
        .margin_top(theme.px(4.0))
        .x_label_area_size(x_area)
        .y_label_area_size(y_area)
        .build_cartesian_2d(x.range.clone(), y.range.clone())
        .map_err(err)?;
    let no_x_text = x.labels == 0;
    chart
        .configure_mesh()
        .light_line_style(theme.background)
        .bold_line_style(theme.grid)
        .axis_style(theme.foreground)
        .label_style(theme.font(TICK_PT))
        .axis_desc_style(theme.font(DESC_PT))
        .x_desc(x.desc)
        .y_desc(y.desc)
        .x_labels(x.labels.max(1))
        .y_labels(y.labels)
        .x_label_formatter(&|v| {
            if no_x_text {
                String::new()
            } else {
                tick_text(*v, xd)
            }
        })
        .y_label_formatter(&|v| tick_text(*v, yd))
        .draw()
        .map_err(err)?;
    let x_ticks = if no_x_text {
        Vec::new()
    } else {
        x.keys().into_iter().map(|v| tick_text(v, xd)).collect()
    };
    let y_ticks = y.keys().into_iter().map(|v| tick_text(v, yd)).collect();
    layout.push(&chart, time_axis, x_ticks, y_ticks);
    Ok(chart)
}

/// A legend entry: a line swatch, dots for faint per-revolution data, or
/// none (a note on what is not drawn).
pub(crate) struct Entry {
    label: String,
    color: RGBColor,
    swatch: Swatch,
}

#[derive(Clone, Copy, PartialEq)]
enum Swatch {
    Line,
    Dots,
    None,
}

pub(crate) fn line_entry(label: impl Into<String>, color: RGBColor) -> Entry {
    Entry {
        label: label.into(),
        color,
        swatch: Swatch::Line,
    }
}

/// The per-revolution values under a moving mean: faint dots, or (when
/// their spread would hide the drift) a note that they are off the axes.
fn per_revolution_entry(what: &str, sd: f64, note: &str, drawn: bool, color: RGBColor) -> Entry {
    let sd = sig(sd, 3);
    Entry {
        label: if drawn {
            format!("{what} per revolution, σ {sd} deg/h{note}")
        } else {
            format!("{what} per revolution: σ {sd} deg/h{note}, beyond these axes (scaled to the drift)")
        },
        color,
        swatch: if drawn { Swatch::Dots } else { Swatch::None },
    }
}

/// Draws the legend as a band above the data, its entries flowing in rows
/// across the width, and returns the area left below it: no legend covers a
/// curve. Drawn by hand (not with plotters' series labels) so that all text
/// is measured by the backend itself: on a canvas that is `measureText`,
/// which needs no DOM and no inline styles.
pub(crate) fn legend_band<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[Entry],
    theme: &Theme,
    layout: &mut FigureLayout,
) -> PlotResult<DrawingArea<DB, Shift>> {
    if entries.is_empty() {
        return Ok(area.clone());
    }
    let font = theme.font(LEGEND_PT);
    let pad = theme.px(8.0) as i32;
    let swatch = theme.px(20.0) as i32;
    let gap = theme.px(6.0) as i32;
    let spacing = theme.px(18.0) as i32;
    let line_h = theme.px(LEGEND_PT + 6.0) as i32;
    let (area_w, _) = area.dim_in_pixel();
    let usable = area_w as i32 - 2 * pad;
    let text_width = |t: &str| {
        area.estimate_text_size(t, &font)
            .map(|(w, _)| w as i32)
            .map_err(err)
    };
    // Flow the entries into rows: (x, row, its label's lines) of each; a
    // label wider than the band is wrapped at spaces onto rows of its own.
    let mut places = Vec::with_capacity(entries.len());
    let (mut x, mut row) = (0i32, 0i32);
    for e in entries {
        let indent = if e.swatch == Swatch::None {
            0
        } else {
            swatch + gap
        };
        let mut lines: Vec<String> = vec![String::new()];
        for word in e.label.split(' ') {
            // Cannot fail: `lines` starts with one line and only grows.
            let last = lines.last_mut().expect("one line");
            let longer = if last.is_empty() {
                word.to_string()
            } else {
                format!("{last} {word}")
            };
            if !last.is_empty() && indent + text_width(&longer)? > usable {
                lines.push(word.to_string());
            } else {
                *last = longer;
            }
        }
        let mut width = 0;
        for l in &lines {
            width = width.max(indent + text_width(l)?);
        }
        if x > 0 && (x + width > usable || lines.len() > 1) {
            x = 0;
            row += 1;
        }
        let rows = lines.len() as i32;
        places.push((x, row, lines));
        if rows > 1 {
            row += rows - 1;
            x = usable;
        } else {
            x += width + spacing;
        }
    }
    // At most half the figure's height: in a small figure the rows that do
    // not fit are left out, so that the panels keep the rest.
    let (_, area_h) = area.dim_in_pixel();
    let max_rows = ((area_h as i32 / 2 - pad) / line_h).max(1);
    let band_h = ((row + 1).min(max_rows) * line_h + pad).clamp(0, area_h as i32 / 2);
    for (_, first_row, lines) in places.iter_mut() {
        lines.truncate((max_rows - *first_row).max(0) as usize);
    }
    let (band, rest) = area.split_vertically(band_h as u32);
    for (e, (x, row, lines)) in entries.iter().zip(&places) {
        if lines.is_empty() {
            continue;
        }
        let x0 = pad + x;
        let y = pad / 2 + row * line_h + line_h / 2;
        let text_x = if e.swatch == Swatch::None {
            x0
        } else {
            x0 + swatch + gap
        };
        if e.swatch == Swatch::Dots {
            for k in 0..4 {
                band.draw(&Circle::new(
                    (
                        x0 + swatch * k / 3,
                        y + if k % 2 == 0 { -1 } else { 1 } * theme.px(2.0) as i32,
                    ),
                    theme.px(1.6),
                    e.color.filled(),
                ))
                .map_err(err)?;
            }
        } else if e.swatch == Swatch::Line {
            band.draw(&PathElement::new(
                vec![(x0, y), (x0 + swatch, y)],
                e.color.stroke_width(theme.px(3.0)),
            ))
            .map_err(err)?;
        }
        let style = font.clone().pos(Pos::new(HPos::Left, VPos::Center));
        for (k, line) in lines.iter().enumerate() {
            band.draw(&Text::new(
                line.clone(),
                (text_x, y + k as i32 * line_h),
                style.clone(),
            ))
            .map_err(err)?;
        }
    }
    let (bx, by) = band.get_pixel_range();
    layout.legend = Some([
        bx.start as f64,
        by.start as f64,
        bx.end as f64,
        by.end as f64,
    ]);
    Ok(rest)
}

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
    // Clipped to the axes: nothing is drawn outside the plotting area (the
    // canvas does not clip), and a band far wider than the axes (a badly
    // determined fit) does not map to pixels beyond i32.
    let y = chart.y_range();
    let (lo, hi) = (y.start.min(y.end), y.start.max(y.end));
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

/// Draws one figure of one run filling `area`.
pub fn draw_figure<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    figure: Figure,
    a: &RunAnalysis,
    theme: &Theme,
) -> PlotResult<FigureLayout> {
    draw_figure_window(area, figure, a, theme, None)
}

/// The part of a run a figure shows: a time window, at full resolution
/// (decimation happens after the window is cut).
pub struct Span<'a> {
    pub t0_s: f64,
    pub t1_s: f64,
    pub time_s: &'a [f64],
    pub rate_deg_h: &'a [f64],
    /// The revolutions of the window (0-based, end excluded).
    pub rows: std::ops::Range<usize>,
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
                if i1 >= i0 + WINDOW_MIN_REVOLUTIONS {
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
            rows: i0..i1,
        }
    }
}

/// Fewest revolutions a window must hold to be drawn.
const WINDOW_MIN_REVOLUTIONS: usize = 10;

/// Why a window (s) cannot be drawn from run `a` ([`Span::of`] then draws
/// the whole run), or `None` when it can.
pub fn window_problem(a: &RunAnalysis, (t0, t1): (f64, f64)) -> Option<String> {
    let h = |t: f64| fixed(t / HOUR_S, Decimals::Plain(3));
    let (first, last) = (*a.time_s.first()?, *a.time_s.last()?);
    if let Some(problem) = window_order_problem((t0, t1)) {
        return Some(problem);
    }
    let inside = a.time_s.partition_point(|&t| t <= t1) - a.time_s.partition_point(|&t| t < t0);
    if inside >= WINDOW_MIN_REVOLUTIONS {
        return None;
    }
    Some(format!(
        "the window {} … {} h holds {inside} revolution{} of this run (it runs {} … {} h; at least {WINDOW_MIN_REVOLUTIONS} are needed)",
        h(t0),
        h(t1),
        if inside == 1 { "" } else { "s" },
        h(first),
        h(last)
    ))
}

/// Why a time window (s) is no window at all, whatever the run: an end
/// that is not finite, or "from" not below "to".
pub fn window_order_problem((t0, t1): (f64, f64)) -> Option<String> {
    if t0.is_finite() && t1.is_finite() && t1 > t0 {
        None
    } else {
        Some("the time window needs \"from\" below \"to\", in hours".into())
    }
}

/// Draws one figure of one run over a time window (s) of it.
pub fn draw_figure_window<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    figure: Figure,
    a: &RunAnalysis,
    theme: &Theme,
    window_s: Option<(f64, f64)>,
) -> PlotResult<FigureLayout> {
    area.fill(&theme.background).map_err(err)?;
    let (width, _) = area.dim_in_pixel();
    // Data are decimated to device pixels; curves get two samples each.
    let columns = ((width as f64 / theme.oversample) as usize).max(50);
    let w = &Span::of(a, window_s);
    match figure {
        Figure::Rate => draw_rate(area, a, w, theme, columns),
        Figure::Theta4 => draw_theta(area, a, w, theme, columns, true),
        Figure::Theta3 => draw_theta(area, a, w, theme, columns, false),
        Figure::SfcChange => draw_sfc_change(area, a, w, theme, columns),
        Figure::Corrected => draw_corrected(area, a, w, theme, columns),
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
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    let Some(t) = &a.temperature else {
        let style = theme.font(13.0).pos(Pos::new(HPos::Center, VPos::Center));
        let (wd, ht) = area.dim_in_pixel();
        area.draw(&Text::new(
            "no temperature column in this run".to_string(),
            (wd as i32 / 2, ht as i32 / 2),
            style,
        ))
        .map_err(err)?;
        return Ok(layout);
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
        curve(w.t0_s, w.t1_s, 2 * columns, |x| {
            t.t_inf_c - (t.t_inf_c - t.t0_c) * (-x / tau).exp()
        })
    });
    let x = padded_range(values(&th));
    let y = padded_range(
        lines
            .iter()
            .flatten()
            .chain(response.iter().flatten())
            .map(|p| p.1),
    );
    let color_of = |k: usize| {
        if k == 0 {
            theme.data
        } else {
            palette::SERIES[(k + 1) % palette::SERIES.len()]
        }
    };
    let mut entries: Vec<Entry> = t
        .columns
        .iter()
        .take(lines.len())
        .enumerate()
        .map(|(k, name)| line_entry(format!("{name} (°C)"), color_of(k)))
        .collect();
    if let Some(tau) = t.tau_t_s {
        entries.push(line_entry(
            format!("first-order response, τ_T = {} s", sig(tau, 3)),
            palette::VERMILLION,
        ));
    }
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let (xa, ya) = (Axis::time_h(x), Axis::values(y.clone(), "T (°C)"));
    let y_area = y_label_width(&rest, theme, &[&ya]);
    let mut chart = panel(&rest, theme, (xa, ya), y_area, true, &mut layout)?;
    for (k, pts) in lines.into_iter().enumerate() {
        chart
            .draw_series(LineSeries::new(pts, line_style(color_of(k), theme, 1.0)))
            .map_err(err)?;
    }
    if let Some(pts) = response {
        chart
            .draw_series(LineSeries::new(
                pts,
                line_style(palette::VERMILLION, theme, 2.0),
            ))
            .map_err(err)?;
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
                format!(" {label} = {} s", sig(v, 3)),
                (v_h, at),
                style.clone(),
            )))
            .map_err(err)?;
    }
    Ok(layout)
}

pub(crate) fn line_style(color: RGBColor, theme: &Theme, width: f64) -> ShapeStyle {
    color.stroke_width(theme.px(width))
}

/// Faint dots of per-revolution values, those inside the y range only.
fn draw_dots<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    points: &[(f64, f64)],
    color: RGBColor,
    theme: &Theme,
) -> PlotResult {
    let y = chart.y_range();
    chart
        .draw_series(
            points
                .iter()
                .filter(|p| y.contains(&p.1))
                .map(|&p| Circle::new(p, theme.px(1.1), color.mix(0.45).filled())),
        )
        .map_err(err)?;
    Ok(())
}

/// The mean and standard deviation of values seen once each, in order,
/// from sums shifted by the first finite value (`s₁ = Σ(v − K)`,
/// `s₂ = Σ(v − K)²`, `σ² = (s₂ − s₁²/n)/(n − 1)`): one visit instead of the
/// two of [`crate::stats::std_dev_given_sum`], for the moving means of a
/// figure's legend, whose values are made where they are read. K near the
/// values keeps the difference of the sums free of cancellation (the legend
/// shows 3 digits).
#[derive(Debug, Default, Clone, Copy)]
struct Spread {
    shift: Option<f64>,
    count: usize,
    sum: f64,
    squares: f64,
}

impl Spread {
    fn add(&mut self, v: f64) {
        let k = *self
            .shift
            .get_or_insert(if v.is_finite() { v } else { 0.0 });
        let d = v - k;
        self.count += 1;
        self.sum += d;
        self.squares += d * d;
    }

    /// The sample standard deviation (NaN where a value was not finite).
    fn std_dev(&self) -> f64 {
        let n = self.count as f64;
        // Rounding may leave the difference a hair below zero; a NaN stays.
        let centred = self.squares - self.sum * self.sum / n.max(1.0);
        let centred = if centred < 0.0 { 0.0 } else { centred };
        (centred / (n - 1.0).max(1.0)).sqrt()
    }
}

/// The least and greatest finite value of `y(i)` seen so far, kept while
/// `y` is read by a pass that asks for each value once (a moving mean), so
/// that the raw values' range needs no pass of its own.
struct WatchedBounds<Y> {
    y: Y,
    bounds: std::cell::Cell<(f64, f64)>,
}

impl<Y: Fn(usize) -> f64> WatchedBounds<Y> {
    fn new(y: Y) -> Self {
        WatchedBounds {
            y,
            bounds: std::cell::Cell::new((f64::INFINITY, f64::NEG_INFINITY)),
        }
    }

    fn at(&self, i: usize) -> f64 {
        let v = (self.y)(i);
        self.bounds.set(widened(self.bounds.get(), v));
        v
    }
}

/// One pass over a trend computed as it is visited (a moving mean, never
/// stored): its points decimated to `columns`, its [`finite_bounds`] joined
/// with `so_far`, and its [`Spread`].
fn trend_pass(
    th: &(impl Samples + ?Sized),
    trend: impl Iterator<Item = f64>,
    columns: usize,
    so_far: Option<(f64, f64)>,
) -> (Vec<(f64, f64)>, (f64, f64), Spread) {
    let (mut bounds, mut spread) = (
        so_far.unwrap_or((f64::INFINITY, f64::NEG_INFINITY)),
        Spread::default(),
    );
    let points = decimate_min_max_of(
        th,
        trend.inspect(|&v| {
            bounds = widened(bounds, v);
            spread.add(v);
        }),
        columns,
    );
    (points, bounds, spread)
}

/// The y range of a rate figure from the trends' (the moving means, the
/// drift) [`finite_bounds`] and the raw values' (`raw_bounds`): the
/// per-revolution values are included only when their spread is not much
/// wider (else the quantisation spread would fill the axes and hide the
/// drift).
fn drift_range_of(
    trend_bounds: (f64, f64),
    raw_bounds: (f64, f64),
) -> (std::ops::Range<f64>, bool) {
    let trend = padded_bounds(trend_bounds, 0.25);
    let all = padded_bounds(
        finite_bounds([trend.start, trend.end].into_iter(), Some(raw_bounds)),
        0.05,
    );
    if all.end - all.start <= 4.0 * (trend.end - trend.start) {
        (all, true)
    } else {
        (trend, false)
    }
}

fn draw_rate<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &RunAnalysis,
    w: &Span,
    theme: &Theme,
    columns: usize,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    let th = hours(w.time_s);
    let window = trend_window(w.time_s.len());
    let raw = WatchedBounds::new(|i: usize| w.rate_deg_h[i]);
    let trend = moving_average_values(w.rate_deg_h.len(), |i| raw.at(i), window);
    let (trend_pts, trend_bounds, _) = trend_pass(&th, trend, columns, None);
    let m = a.mean_rate_deg_h;
    let x = padded_range(values(&th));
    let (y, whole) = drift_range_of(
        finite_bounds([m].into_iter(), Some(trend_bounds)),
        raw.bounds.get(),
    );
    let sd = std_dev(w.rate_deg_h);
    let entries = [
        per_revolution_entry("ω", sd, "", whole, theme.data),
        line_entry(format!("moving mean ({window} rev)"), palette::BLUE),
        line_entry(format!("Ω_m = {} deg/h", sig(m, 6)), palette::VERMILLION),
    ];
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let (xa, ya) = (Axis::time_h(x.clone()), Axis::values(y, "ω (deg/h)"));
    let y_area = y_label_width(&rest, theme, &[&ya]);
    let mut chart = panel(&rest, theme, (xa, ya), y_area, true, &mut layout)?;
    if whole {
        draw_dots(
            &mut chart,
            &subsample(&th, w.rate_deg_h, 3 * columns),
            theme.data,
            theme,
        )?;
    }
    chart
        .draw_series(LineSeries::new(
            trend_pts,
            line_style(palette::BLUE, theme, 2.0),
        ))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            vec![(x.start, m), (x.end, m)],
            line_style(palette::VERMILLION, theme, 1.5),
        ))
        .map_err(err)?;
    Ok(layout)
}

fn draw_theta<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &RunAnalysis,
    w: &Span,
    theme: &Theme,
    columns: usize,
    four: bool,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    let fit = if four { &a.fit4 } else { &a.fit3 };
    let th = hours(w.time_s);
    // Θ over the window, summed as it is drawn (the analysis does not store
    // it, [`RunAnalysis::theta_arcsec`]).
    let theta = || a.theta_arcsec_iter().skip(w.rows.start);
    let data = decimate_min_max_of(&th, theta(), columns);
    let (t0, t1) = (w.t0_s, w.t1_s);
    let fitted = curve(t0, t1, 2 * columns, |t| fit.model.value_arcsec(t));
    let b = if four {
        band(a, w, columns, false, 0.0)
    } else {
        Vec::new()
    };
    let x = padded_range(values(&th));
    let y = padded_range(
        data.iter()
            .map(|p| p.1)
            .chain(fitted.iter().map(|p| p.1))
            .chain(b.iter().flat_map(|p| [p.1, p.2])),
    );
    let mut entries = Vec::new();
    if !b.is_empty() {
        entries.push(line_entry(
            "95% band of the fit (noise model)",
            theme.band_legend(palette::VERMILLION),
        ));
    }
    entries.push(line_entry("Θ(t), Eq. 6", palette::BLUE));
    entries.push(line_entry(
        format!(
            "{}-term fit, RMS {} arcsec",
            if four { 4 } else { 3 },
            sig(fit.rms_arcsec, 3)
        ),
        palette::VERMILLION,
    ));
    entries.push(line_entry("residual Θ − fit", palette::GREEN));
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let residual = theta()
        .zip(w.time_s)
        .map(|(y, &t)| y - fit.model.value_arcsec(t));
    let res = decimate_min_max_of(&th, residual, columns);
    let yr = padded_range(res.iter().map(|p| p.1).chain([0.0]));
    // The residual panel: 45% of the height, at least 120 px (CSS).
    let h = rest.dim_in_pixel().1;
    let bottom_h = (h * 45 / 100).max(theme.px(120.0)).min(h / 2);
    let (top, bottom) = rest.split_vertically(h - bottom_h);
    let top_axes = (
        Axis {
            range: x.clone(),
            desc: "",
            labels: 0,
        },
        Axis {
            range: y,
            desc: "Θ (arcsec)",
            labels: 5,
        },
    );
    let bottom_axes = (
        Axis::time_h(x.clone()),
        Axis {
            range: yr,
            desc: "residual (″)",
            labels: 3,
        },
    );
    let y_area = y_label_width(&rest, theme, &[&top_axes.1, &bottom_axes.1]);
    let mut chart = panel(&top, theme, top_axes, y_area, true, &mut layout)?;
    draw_band(&mut chart, &b, palette::VERMILLION)?;
    chart
        .draw_series(LineSeries::new(data, line_style(palette::BLUE, theme, 1.5)))
        .map_err(err)?;
    chart
        .draw_series(DashedLineSeries::new(
            fitted,
            theme.px(6.0),
            theme.px(4.0),
            line_style(palette::VERMILLION, theme, 2.0),
        ))
        .map_err(err)?;
    let mut chart = panel(&bottom, theme, bottom_axes, y_area, true, &mut layout)?;
    chart
        .draw_series(LineSeries::new(
            vec![(x.start, 0.0), (x.end, 0.0)],
            theme.foreground.mix(0.5),
        ))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(res, line_style(palette::GREEN, theme, 1.0)))
        .map_err(err)?;
    Ok(layout)
}

fn draw_sfc_change<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &RunAnalysis,
    w: &Span,
    theme: &Theme,
    columns: usize,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    let th = hours(w.time_s);
    let window = trend_window(w.time_s.len());
    let trend = moving_average_values(w.rate_deg_h.len(), |i| w.rate_deg_h[i], window);
    let (trend_pts, _, _) = trend_pass(&th, trend, columns, None);
    let (t0, t1) = (w.t0_s, w.t1_s);
    let model = curve(t0, t1, 2 * columns, |t| {
        a.fit4.model.slope_arcsec_per_s(t) + a.mean_rate_deg_h
    });
    let b = band(a, w, columns, true, a.mean_rate_deg_h);
    let x = padded_range(values(&th));
    let y = padded_range(
        trend_pts
            .iter()
            .map(|p| p.1)
            .chain(model.iter().map(|p| p.1))
            .chain(b.iter().flat_map(|p| [p.1, p.2])),
    );
    let mut entries = Vec::new();
    if !b.is_empty() {
        entries.push(line_entry(
            "95% band of dΘ/dt (noise model)",
            theme.band_legend(palette::VERMILLION),
        ));
    }
    entries.push(line_entry(
        format!("ω, moving mean ({window} rev)"),
        theme.data,
    ));
    entries.push(line_entry("dΘ/dt + Ω_m (Eq. 9)", palette::VERMILLION));
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let (xa, ya) = (Axis::time_h(x), Axis::values(y, "rate (deg/h)"));
    let y_area = y_label_width(&rest, theme, &[&ya]);
    let mut chart = panel(&rest, theme, (xa, ya), y_area, true, &mut layout)?;
    draw_band(&mut chart, &b, palette::VERMILLION)?;
    chart
        .draw_series(LineSeries::new(
            trend_pts,
            line_style(theme.data, theme, 1.5),
        ))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            model,
            line_style(palette::VERMILLION, theme, 2.5),
        ))
        .map_err(err)?;
    Ok(layout)
}

fn draw_corrected<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &RunAnalysis,
    w: &Span,
    theme: &Theme,
    columns: usize,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    let th = hours(w.time_s);
    let window = trend_window(w.time_s.len());
    // The corrected rate made where it is read, and one moving mean at a
    // time: a long run's figure holds one column beside the analysis.
    let first = w.rows.start;
    let corrected = SamplesOf {
        len: w.rows.len(),
        value: |i: usize| a.corrected_rate_deg_h_at(first + i),
    };
    // One visit of each moving mean: its points, bounds and spread; the
    // corrected rates' own range is kept as the mean reads them.
    let before = moving_average_values(w.rate_deg_h.len(), |i| w.rate_deg_h[i], window);
    let (before_pts, before_range, before_spread) = trend_pass(&th, before, columns, None);
    let before_sd = before_spread.std_dev();
    let raw = WatchedBounds::new(|i: usize| corrected.at(i));
    let after = moving_average_values(corrected.len, |i| raw.at(i), window);
    let (after_pts, trends, after_spread) = trend_pass(&th, after, columns, Some(before_range));
    let after_sd = after_spread.std_dev();
    let x = padded_range(values(&th));
    let (y, whole) = drift_range_of(trends, raw.bounds.get());
    let sd_before = std_dev(w.rate_deg_h);
    let sd_after = if w.rows.len() == a.revolutions() {
        a.corrected_noise_deg_h
    } else {
        std_dev_of(corrected.len, |i| corrected.at(i))
    };
    let entries = [
        per_revolution_entry(
            "corrected ω",
            sd_after,
            &format!(" (before {})", sig(sd_before, 3)),
            whole,
            theme.data,
        ),
        line_entry(
            format!("before, moving mean: σ {} deg/h", sig(before_sd, 3)),
            palette::ORANGE,
        ),
        line_entry(
            format!("after, moving mean: σ {} deg/h", sig(after_sd, 3)),
            palette::BLUE,
        ),
    ];
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let (xa, ya) = (Axis::time_h(x), Axis::values(y, "ω − dΘ/dt (deg/h)"));
    let y_area = y_label_width(&rest, theme, &[&ya]);
    let mut chart = panel(&rest, theme, (xa, ya), y_area, true, &mut layout)?;
    if whole {
        draw_dots(
            &mut chart,
            &subsample(&th, &corrected, 3 * columns),
            theme.data,
            theme,
        )?;
    }
    chart
        .draw_series(LineSeries::new(
            before_pts,
            line_style(palette::ORANGE, theme, 2.0),
        ))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            after_pts,
            line_style(palette::BLUE, theme, 2.0),
        ))
        .map_err(err)?;
    Ok(layout)
}

fn draw_sfc_terms<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &RunAnalysis,
    w: &Span,
    theme: &Theme,
    columns: usize,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    let terms = a.terms;
    let (t0, t1) = (w.t0_s, w.t1_s);
    let samples = 2 * columns;
    let sum = curve(t0, t1, samples, |t| {
        let (c, l, e) = terms.at(t);
        c + l + e
    });
    let constant = curve(t0, t1, 2, |t| terms.at(t).0);
    let linear = curve(t0, t1, 2, |t| terms.at(t).1);
    let exponential = curve(t0, t1, samples, |t| terms.at(t).2);
    let x = padded_range([t0 / HOUR_S, t1 / HOUR_S].into_iter());
    let y = padded_range(
        sum.iter()
            .chain(&constant)
            .chain(&linear)
            .chain(&exponential)
            .map(|p| p.1)
            .chain([0.0]),
    );
    // (points, colour, legend, line width) of each component.
    type Component = (Vec<(f64, f64)>, RGBColor, String, f64);
    let series: [Component; 4] = [
        (
            constant,
            palette::GREEN,
            format!("ΔSFC0 = {} ppm", sig(terms.dsfc0_ppm, 4)),
            1.5,
        ),
        (
            linear,
            palette::ORANGE,
            format!("ΔSFC1·t, ΔSFC1 = {} ppm/h", sig(terms.dsfc1_ppm_per_h, 4)),
            1.5,
        ),
        (
            exponential,
            palette::PURPLE,
            format!("ΔSFC2·e^(−αt), ΔSFC2 = {} ppm", sig(terms.dsfc2_ppm, 4)),
            1.5,
        ),
        (sum, palette::BLUE, "ΔSFC(t), sum".to_string(), 2.5),
    ];
    let entries: Vec<Entry> = series
        .iter()
        .map(|(_, color, label, _)| line_entry(label.clone(), *color))
        .collect();
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let (xa, ya) = (Axis::time_h(x), Axis::values(y.clone(), "ΔSFC (ppm)"));
    let y_area = y_label_width(&rest, theme, &[&ya]);
    let mut chart = panel(&rest, theme, (xa, ya), y_area, true, &mut layout)?;
    for (pts, color, _, width) in series {
        chart
            .draw_series(LineSeries::new(pts, line_style(color, theme, width)))
            .map_err(err)?;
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
        let style = theme.font(TICK_PT).pos(Pos::new(HPos::Left, VPos::Top));
        chart
            .draw_series(std::iter::once(Text::new(
                format!(" 1/α = {} s", sig(terms.thermal_delay_s, 4)),
                (tau_h, y.end),
                style,
            )))
            .map_err(err)?;
    }
    Ok(layout)
}

/// Overlapping Allan deviation (deg/h) vs τ (s) on log-log axes, with 95%
/// intervals (χ², equivalent degrees of freedom), before and after. Drawn
/// from the whole run (a time window does not apply).
pub fn draw_allan<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    before: &[AllanPoint],
    after: &[AllanPoint],
    theme: &Theme,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    let all = || before.iter().chain(after);
    if all().next().is_none() {
        return Ok(layout);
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
    let curves = [
        (before, palette::ORANGE, "before correction"),
        (after, palette::BLUE, "after correction"),
    ];
    let entries: Vec<Entry> = curves
        .iter()
        .filter(|c| !c.0.is_empty())
        .map(|(_, color, label)| line_entry(format!("{label} (95% intervals)"), *color))
        .collect();
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let (mut chart, ticks) = log_log_chart(
        &rest,
        LogAxis {
            range: x,
            desc: "averaging time τ (s)",
            labels: 8,
        },
        LogAxis {
            range: y.clone(),
            desc: "Allan deviation σ(τ) (deg/h)",
            labels: 6,
        },
        theme,
    )?;
    for (points, color, _) in curves {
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
    }
    layout.push(&chart, false, ticks.0, ticks.1);
    Ok(layout)
}

/// One log axis of [`log_log_chart`]: its range, description and the
/// number of labels asked for.
struct LogAxis<'a> {
    range: std::ops::Range<f64>,
    desc: &'a str,
    labels: usize,
}

/// A chart with log x and y axes, its mesh drawn, the y label area as
/// wide as its widest tick; returns the chart and the tick texts (x, y)
/// for the layout.
#[allow(clippy::type_complexity)]
fn log_log_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    x: LogAxis,
    y: LogAxis,
    theme: &Theme,
) -> PlotResult<(
    ChartContext<'a, DB, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>,
    (Vec<String>, Vec<String>),
)> {
    // plotters may give a decade twice (9.999… and 10 from two steps); one
    // of each is labelled.
    let log_keys = |r: &std::ops::Range<f64>, n: usize| {
        let coord: LogCoord<f64> = r.clone().log_scale().into();
        let mut keys = coord.key_points(BoldPoints(n));
        keys.sort_by(f64::total_cmp);
        keys.dedup_by(|b, a| (*b - *a).abs() <= 1e-9 * a.abs().max(b.abs()));
        keys
    };
    let (xk, yk) = (log_keys(&x.range, x.labels), log_keys(&y.range, y.labels));
    let (xd, yd) = (tick_decimals(&xk, true), tick_decimals(&yk, true));
    let (x_shown, y_shown) = (log_labelled(&xk), log_labelled(&yk));
    let (x_last, y_last) = (
        std::cell::Cell::new(f64::NAN),
        std::cell::Cell::new(f64::NAN),
    );
    let font = theme.font(TICK_PT);
    let y_area = yk
        .iter()
        .filter_map(|&v| area.estimate_text_size(&tick_text(v, yd), &font).ok())
        .map(|(w, _)| w)
        .max()
        .unwrap_or(0)
        + theme.px(DESC_PT + 16.0);
    let mut chart = ChartBuilder::on(area)
        .margin(theme.px(8.0))
        .margin_top(theme.px(4.0))
        .x_label_area_size(theme.px(TICK_PT + DESC_PT + 16.0))
        .y_label_area_size(y_area)
        .build_cartesian_2d(x.range.log_scale(), y.range.log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .light_line_style(theme.background)
        .bold_line_style(theme.grid)
        .axis_style(theme.foreground)
        .label_style(theme.font(TICK_PT))
        .axis_desc_style(theme.font(DESC_PT))
        .x_desc(x.desc)
        .y_desc(y.desc)
        .x_labels(x.labels)
        .y_labels(y.labels)
        // plotters's repeated key is not labelled again on top of its twin.
        .x_label_formatter(&|v| labelled_once(&x_last, *v, xd, x_shown))
        .y_label_formatter(&|v| labelled_once(&y_last, *v, yd, y_shown))
        .draw()
        .map_err(err)?;
    let shown = |keys: &[f64], d, all| {
        keys.iter()
            .map(|&v| log_tick_text(v, d, all))
            .filter(|t| !t.is_empty())
            .collect()
    };
    let ticks = (shown(&xk, xd, x_shown), shown(&yk, yd, y_shown));
    Ok((chart, ticks))
}

/// Which ticks of a log axis carry a label: all of them, or where the
/// axis has more than three ticks a decade (1, 2, …, 9, 10, 20, …, whose
/// labels run together), those at 1, 2 and 5 of each decade.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LogLabels {
    All,
    OneTwoFive,
}

fn log_labelled(keys: &[f64]) -> LogLabels {
    let decades = |v: f64| v.log10().floor();
    let span = match (keys.first(), keys.last()) {
        (Some(&lo), Some(&hi)) if lo > 0.0 && hi > 0.0 => decades(hi) - decades(lo) + 1.0,
        _ => return LogLabels::All,
    };
    if keys.len() as f64 > 3.0 * span {
        LogLabels::OneTwoFive
    } else {
        LogLabels::All
    }
}

/// The label of plotters's key `v`, empty when it repeats the key before
/// (`last`, the key labelled last).
fn labelled_once(last: &std::cell::Cell<f64>, v: f64, d: Decimals, labels: LogLabels) -> String {
    let repeated = (v - last.get()).abs() <= 1e-9 * v.abs();
    last.set(v);
    if repeated {
        String::new()
    } else {
        log_tick_text(v, d, labels)
    }
}

/// A log axis's tick label by [`LogLabels`] (empty where none is shown).
fn log_tick_text(v: f64, d: Decimals, labels: LogLabels) -> String {
    let mantissa = v / 10f64.powf(v.log10().floor());
    let one_two_five = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .any(|m| (mantissa - m).abs() < 1e-6 * m);
    match labels {
        LogLabels::OneTwoFive if !one_two_five => String::new(),
        _ => tick_text(v, d),
    }
}

/// The colour of run `k` in the comparison (the table's swatch).
fn run_color(k: usize) -> RGBColor {
    palette::SERIES[k % palette::SERIES.len()]
}

/// Past the seven colours, runs are told apart by their line (dashed, then
/// dotted) and marker (ring, then cross), as the table's swatches: 0, 1, 2….
fn run_cycle(k: usize) -> usize {
    k / palette::SERIES.len()
}

/// The height of the run numbers under the comparison's last dot plot.
fn run_numbers_height(theme: &Theme) -> u32 {
    theme.px(TICK_PT + DESC_PT + 12.0)
}

/// One quantity of the comparison's dot plots: its label, its key (of
/// Uncertainties, for whether a run identifies it), its estimate with
/// interval, and its value.
type ComparedQuantity = (
    &'static str,
    &'static str,
    fn(&RunAnalysis) -> Option<Estimate>,
    fn(&RunAnalysis) -> f64,
);

/// Several runs: their ΔSFC(t) curves overlaid (left) and α, 1/α, ΔSFC0/1/2
/// per run as points labelled with the run's number in the comparison
/// table (right).
pub fn draw_comparison<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    runs: &[&RunAnalysis],
    theme: &Theme,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    area.fill(&theme.background).map_err(err)?;
    if runs.is_empty() {
        return Ok(layout);
    }
    let color = run_color;
    // Side by side; stacked (curves above the dot plots) on a narrow canvas.
    let (w, h) = area.dim_in_pixel();
    let narrow = (w as f64) < 640.0 * theme.scale;
    let (left, right) = if narrow {
        area.split_vertically(h * 45 / 100)
    } else {
        area.split_horizontally(w * 55 / 100)
    };
    let columns = (left.dim_in_pixel().0 as f64 / theme.oversample) as usize;
    let curves: Vec<Vec<(f64, f64)>> = runs
        .iter()
        .map(|a| {
            let terms = a.terms;
            curve(a.time_s[0], a.duration_s(), 2 * columns.max(50), move |t| {
                let (c, l, e) = terms.at(t);
                c + l + e
            })
        })
        .collect();
    let x = padded_range(curves.iter().flatten().map(|p| p.0));
    let y = padded_range(curves.iter().flatten().map(|p| p.1));
    // Run names for up to 12 runs; beyond, the numbers (as in the table).
    let entries: Vec<Entry> = if runs.len() <= 12 {
        runs.iter()
            .enumerate()
            .map(|(k, a)| {
                line_entry(
                    format!("{} {}", k + 1, crate::error::shorten_text(&a.name)),
                    color(k),
                )
            })
            .collect()
    } else {
        vec![line_entry(
            format!("{} runs: colours and numbers as in the table", runs.len()),
            theme.foreground,
        )]
    };
    let rest = legend_band(&left, &entries, theme, &mut layout)?;
    let (xa, ya) = (Axis::time_h(x), Axis::values(y, "ΔSFC (ppm)"));
    let y_area = y_label_width(&rest, theme, &[&ya]);
    let mut chart = panel(&rest, theme, (xa, ya), y_area, false, &mut layout)?;
    for (k, pts) in curves.into_iter().enumerate() {
        let style = line_style(color(k), theme, 1.5);
        match run_cycle(k) {
            0 => chart.draw_series(LineSeries::new(pts, style)),
            1 => chart.draw_series(DashedLineSeries::new(
                pts,
                theme.px(7.0),
                theme.px(4.0),
                style,
            )),
            _ => chart.draw_series(DashedLineSeries::new(
                pts,
                theme.px(2.0),
                theme.px(3.0),
                style,
            )),
        }
        .map_err(err)?;
    }
    let quantities: [ComparedQuantity; 5] = [
        (
            "α (1/s)",
            "alpha_per_s",
            |a| a.uncertainty.map(|u| u.alpha_per_s),
            |a| a.terms.alpha_per_s,
        ),
        (
            "1/α (s)",
            "thermal_delay_s",
            |a| a.uncertainty.map(|u| u.thermal_delay_s),
            |a| a.terms.thermal_delay_s,
        ),
        (
            "ΔSFC0 (ppm)",
            "dsfc0_ppm",
            |a| a.uncertainty.map(|u| u.dsfc0_ppm),
            |a| a.terms.dsfc0_ppm,
        ),
        (
            "ΔSFC1 (ppm/h)",
            "dsfc1_ppm_per_h",
            |a| a.uncertainty.map(|u| u.dsfc1_ppm_per_h),
            |a| a.terms.dsfc1_ppm_per_h,
        ),
        (
            "ΔSFC2 (ppm)",
            "dsfc2_ppm",
            |a| a.uncertainty.map(|u| u.dsfc2_ppm),
            |a| a.terms.dsfc2_ppm,
        ),
    ];
    // One cell per quantity, the last one taller by the run numbers under it;
    // each named in a line above its plot (a rotated title would not fit a
    // short cell).
    let plot_h = (right
        .dim_in_pixel()
        .1
        .saturating_sub(run_numbers_height(theme))
        / quantities.len() as u32) as i32;
    let breaks: Vec<i32> = (1..quantities.len() as i32).map(|k| k * plot_h).collect();
    let cells = right.split_by_breakpoints::<i32, i32, _, _>([], breaks);
    let last = cells.len() - 1;
    for (i, (cell, quantity)) in cells.iter().zip(quantities).enumerate() {
        dot_plot(cell, runs, quantity, i == last, theme, &mut layout)?;
    }
    Ok(layout)
}

/// One quantity of the comparison in `cell`: each run's value with its 95%
/// interval, the mean of the runs that identify it dashed; run numbers
/// under the last (`numbered`) cell.
fn dot_plot<DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    runs: &[&RunAnalysis],
    (label, key, pick, value_of): ComparedQuantity,
    numbered: bool,
    theme: &Theme,
    layout: &mut FigureLayout,
) -> PlotResult<()> {
    let color = run_color;
    let n = runs.len();
    // Run numbers under the points: every one up to 20 runs, then every k-th.
    let every = n.div_ceil(20).max(1);
    let numbers_h = run_numbers_height(theme);
    let caption_h = theme.px(TICK_PT + 6.0);
    let values: Vec<f64> = runs.iter().map(|a| value_of(a)).collect();
    // The mean over the runs that identify the quantity (the table's).
    let identified: Vec<f64> = runs
        .iter()
        .zip(&values)
        .filter(|(a, _)| a.identifies(key))
        .map(|(_, &v)| v)
        .collect();
    let mean =
        (!identified.is_empty()).then(|| identified.iter().sum::<f64>() / identified.len() as f64);
    // 95% intervals as error bars, where the run has them.
    let bars: Vec<Option<[f64; 2]>> = runs.iter().map(|a| pick(a).map(|e| e.ci95)).collect();
    let x = -0.5..(n as f64 - 0.5);
    let y = padded_range(
        values
            .iter()
            .copied()
            .chain(bars.iter().flatten().flat_map(|b| [b[0], b[1]])),
    );
    let ya = Axis {
        range: y.clone(),
        desc: label,
        labels: 4,
    };
    let yd = ya.decimals();
    let y_area = y_label_width(cell, theme, &[&ya]) - theme.px(DESC_PT);
    cell.draw(&Text::new(
        if mean.is_some() {
            format!("{label}, dashed: mean")
        } else {
            label.to_string()
        },
        (y_area as i32, theme.px(3.0) as i32),
        theme.font(TICK_PT).pos(Pos::new(HPos::Left, VPos::Top)),
    ))
    .map_err(err)?;
    let mut chart = ChartBuilder::on(cell)
        .margin(theme.px(4.0))
        .margin_top(caption_h)
        .x_label_area_size(if numbered { numbers_h } else { theme.px(4.0) })
        .y_label_area_size(y_area)
        .build_cartesian_2d(x, y)
        .map_err(err)?;
    let run_label = |v: &f64| {
        let k = v.round();
        if (v - k).abs() < 1e-6
            && k >= 0.0
            && (k as usize) < n
            && (k as usize).is_multiple_of(every)
        {
            format!("{}", k as usize + 1)
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(theme.background)
        .bold_line_style(theme.grid)
        .axis_style(theme.foreground)
        .label_style(theme.font(TICK_PT - 1.0))
        .axis_desc_style(theme.font(DESC_PT - 1.0))
        .x_labels(if numbered { n.min(20) + 1 } else { 1 })
        .x_label_formatter(&|v| {
            if numbered {
                run_label(v)
            } else {
                String::new()
            }
        })
        .x_desc(if numbered { "run (# in the table)" } else { "" })
        .y_labels(4)
        .y_label_formatter(&|v| tick_text(*v, yd))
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
                            color(k).stroke_width(theme.px(1.5)),
                            theme.px(8.0),
                        )
                    })
                }),
        )
        .map_err(err)?;
    if let Some(m) = mean {
        chart
            .draw_series(DashedLineSeries::new(
                [(-0.5, m), (n as f64 - 0.5, m)],
                theme.px(5.0),
                theme.px(4.0),
                line_style(theme.foreground, theme, 1.0),
            ))
            .map_err(err)?;
    }
    let r = theme.px(4.0);
    for (k, &v) in values.iter().enumerate() {
        let at = (k as f64, v);
        match run_cycle(k) {
            0 => chart.draw_series([Circle::new(at, r, color(k).filled())]),
            1 => chart.draw_series([Circle::new(at, r, color(k).stroke_width(theme.px(1.5)))]),
            _ => chart.draw_series([Cross::new(at, r, color(k).stroke_width(theme.px(1.5)))]),
        }
        .map_err(err)?;
    }
    layout.push(
        &chart,
        false,
        Vec::new(),
        ya.keys().into_iter().map(|v| tick_text(v, yd)).collect(),
    );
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

// The type is the backend's own: naming it would only repeat it.
#[allow(clippy::type_complexity)]
pub(crate) fn svg_area(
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
    #[test]
    fn a_bands_legend_swatch_is_the_band_over_the_themes_background() {
        // On white, 40% vermillion is the swatch the light figures have had.
        assert_eq!(
            Theme::light(1.0).band_legend(palette::VERMILLION),
            RGBColor(0xEE, 0xBE, 0x99)
        );
        // On the dark background a dark red-brown, not light peach.
        let dark = Theme::dark(1.0);
        let swatch = dark.band_legend(palette::VERMILLION);
        let luminance = |c: RGBColor| {
            0.2126 * f64::from(c.0) + 0.7152 * f64::from(c.1) + 0.0722 * f64::from(c.2)
        };
        assert!(
            luminance(swatch) < luminance(palette::VERMILLION),
            "{swatch:?}"
        );
        assert!(luminance(swatch) > luminance(dark.background), "{swatch:?}");
    }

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
    fn legends_sit_above_the_panels_and_tick_labels_are_unique_at_any_zoom() {
        use crate::simulate::{simulate, SimulationSpec};
        let spec = SimulationSpec {
            revolutions: 6000,
            ..SimulationSpec::paper_like(3)
        };
        let mut session = crate::session::Session::new();
        let id = session.add_file("run.csv", simulate(&spec).to_csv().into_bytes());
        let a = session.analysis(id).unwrap();
        let overlap =
            |a: &[f64; 4], b: &[f64; 4]| a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3];
        for window in [None, Some((2.0 * HOUR_S, 2.02 * HOUR_S))] {
            for figure in Figure::ALL {
                let mut svg = String::new();
                let area = svg_area(&mut svg, 640, 400);
                let layout =
                    draw_figure_window(&area, figure, a, &Theme::light(1.0), window).unwrap();
                let legend = layout.legend.expect("a legend");
                assert!(!layout.panels.is_empty());
                for p in &layout.panels {
                    assert!(
                        !overlap(&legend, &p.rect),
                        "{figure:?}: legend over a panel"
                    );
                    for ticks in [&p.x_ticks, &p.y_ticks] {
                        let shown: Vec<&String> = ticks.iter().filter(|t| !t.is_empty()).collect();
                        let mut unique = shown.clone();
                        unique.dedup();
                        assert_eq!(shown, unique, "{figure:?} {window:?}: repeated tick labels");
                    }
                }
                assert_eq!(
                    layout.panels.iter().any(|p| p.time_axis),
                    figure != Figure::Allan
                );
            }
        }
    }

    #[test]
    fn the_plans_log_axes_label_each_decade_once_and_briefly() {
        use crate::plan::{figure_durations_h, plan, PlanBasis, PlanInputs};
        let basis = PlanBasis::new(PlanInputs::paper_like()).unwrap();
        let p = plan(basis, &figure_durations_h(), &[]);
        let mut svg = String::new();
        let area = svg_area(&mut svg, 1200, 420);
        let layout = plan_figure::draw_plan(&area, &p, &Theme::light(1.0)).unwrap();
        assert!(layout.panels.len() >= 3);
        for panel in &layout.panels {
            for ticks in [&panel.x_ticks, &panel.y_ticks] {
                let mut unique = ticks.clone();
                unique.sort();
                unique.dedup();
                assert_eq!(unique.len(), ticks.len(), "repeated: {ticks:?}");
                assert!(ticks.iter().all(|t| t.len() <= 6), "long: {ticks:?}");
            }
        }
    }

    #[test]
    fn tick_labels_tell_close_ticks_apart() {
        let keys = linear_keys(&(2.0..2.02), 8);
        let d = tick_decimals(&keys, false);
        let labels: Vec<String> = keys.iter().map(|&v| tick_text(v, d)).collect();
        assert!(labels.windows(2).all(|w| w[0] != w[1]), "{labels:?}");
        assert_eq!(tick_decimals(&[0.0, 0.001], false), Decimals::Plain(3));
    }

    #[test]
    fn moving_average_of_constant() {
        assert!(crate::stats::moving_average(&[2.0; 50], 7)
            .iter()
            .all(|&v| (v - 2.0).abs() < 1e-15));
    }

    #[test]
    fn one_visit_spread_is_the_two_pass_standard_deviation() {
        // A drifting moving mean of rates near 10⁴ deg/h with a spread of
        // 10⁻² (the corrected figure's legend), a constant, a NaN, and too
        // few values: the shifted one-visit sums give std_dev to 1e−9
        // relative (the legend shows 3 digits), NaN where it does.
        let mut state = 11u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as f64 / (1u64 << 31) as f64 - 0.5
        };
        let drifting: Vec<f64> = (0..200_000)
            .map(|i| 1.0e4 + 0.02 * next() + 1e-7 * i as f64)
            .collect();
        for values in [drifting, vec![3.5; 1000], vec![-7.25, 1e-3]] {
            let mut spread = Spread::default();
            values.iter().for_each(|&v| spread.add(v));
            let (one, two) = (spread.std_dev(), std_dev(&values));
            assert!(
                (one - two).abs() <= 1e-9 * two.max(1e-300),
                "{one} vs {two}"
            );
        }
        let mut spread = Spread::default();
        [1.0, f64::NAN, 2.0].into_iter().for_each(|v| spread.add(v));
        assert!(spread.std_dev().is_nan());
        let mut single = Spread::default();
        single.add(4.0);
        assert_eq!(single.std_dev(), 0.0);
    }

    #[test]
    fn watched_bounds_see_each_value_the_moving_mean_reads() {
        let y = [3.0, f64::NAN, -2.0, 8.0, f64::INFINITY, 1.0];
        let raw = WatchedBounds::new(|i: usize| y[i]);
        let means: Vec<f64> = moving_average_values(y.len(), |i| raw.at(i), 3).collect();
        assert_eq!(means.len(), y.len());
        assert_eq!(raw.bounds.get(), (-2.0, 8.0));
        assert_eq!(
            raw.bounds.get(),
            finite_bounds(y.iter().copied(), None),
            "the same bounds as a pass of their own"
        );
    }
}
