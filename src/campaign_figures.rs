//! The campaign's figures, one gyro each, drawn with plotters on any
//! `DrawingBackend` (the page's canvas, the HTML report's SVG) with the
//! helpers of [`crate::plot`]:
//!
//! - **rate**: the scale factor K − K_ref (ppm) against input rate, each run
//!   with its direction and soak terms taken out, with the least-squares
//!   line; below it the residuals from that line and the fitted
//!   nonlinearity curve;
//! - **direction**: cw against ccw, each run with its rate and soak terms
//!   taken out, with the model's two levels μ ± A/2 (the asymmetry A);
//! - **soak**: the scale factor against soak temperature, rate and
//!   direction terms taken out, with the slope τ;
//! - **forest**: each pooled term, every run with its 95% interval, the
//!   pooled value with its 95% band, I² and the runs the pool holds.
//!
//! A gyro without what a figure needs gets [`GyroFigures::unavailable`]'s
//! sentence instead of an empty figure.

use crate::campaign::{
    ln_alpha, pooled_runs, Campaign, CampaignRun, GyroSummary, Pooled, POOLED_TERMS,
};
use crate::format::{sig, with_uncertainty};
use crate::plot::{
    err, finite_bounds, legend_band, line_entry, line_style, padded_bounds, palette, panel,
    svg_area, tick_decimals, tick_text, y_label_width, Axis, Chart, FigureLayout, PlotResult,
    Theme, DESC_PT, TICK_PT,
};
use crate::terms::Term;
use crate::units::PPM;
use plotters::coord::Shift;
use plotters::prelude::*;

/// The figures of one gyro.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CampaignFigure {
    Rate,
    Direction,
    Soak,
    Forest,
}

impl CampaignFigure {
    pub const ALL: [CampaignFigure; 4] = [
        CampaignFigure::Rate,
        CampaignFigure::Direction,
        CampaignFigure::Soak,
        CampaignFigure::Forest,
    ];

    pub fn id(self) -> &'static str {
        match self {
            CampaignFigure::Rate => "rate",
            CampaignFigure::Direction => "direction",
            CampaignFigure::Soak => "soak",
            CampaignFigure::Forest => "forest",
        }
    }

    pub fn from_id(id: &str) -> Option<CampaignFigure> {
        Self::ALL.into_iter().find(|f| f.id() == id)
    }

    pub fn title(self) -> &'static str {
        match self {
            CampaignFigure::Rate => "Scale factor against input rate, and its nonlinearity",
            CampaignFigure::Direction => "Scale factor cw against ccw (asymmetry)",
            CampaignFigure::Soak => "Scale factor against soak temperature",
            CampaignFigure::Forest => "Repeatability of the terms over the runs (forest plot)",
        }
    }

    /// The figure's height (CSS px) at `width_css`: the forest plot has a
    /// panel per term, three across on a wide figure, one on a narrow one.
    pub fn height_css(self, width_css: f64) -> f64 {
        match self {
            CampaignFigure::Rate => 460.0,
            CampaignFigure::Direction | CampaignFigure::Soak => 320.0,
            CampaignFigure::Forest => {
                let rows = FOREST_TERMS.len().div_ceil(forest_columns(width_css));
                rows as f64 * 250.0 + 40.0
            }
        }
    }
}

/// The forest plot's terms: 1/α stands for α (one pool, see
/// [`crate::campaign::pool_ln`]).
const FOREST_TERMS: [Term; 5] = [
    Term::ThermalDelay,
    Term::Dsfc0,
    Term::Dsfc1,
    Term::Dsfc2,
    Term::Dtheta,
];

fn forest_columns(width_css: f64) -> usize {
    if width_css < 640.0 {
        1
    } else {
        3
    }
}

/// The label of a term as the run view gives it.
pub fn term_label(term: Term) -> &'static str {
    match term {
        Term::ThermalDelay => "thermal delay 1/α",
        t => t.label(),
    }
}

/// A setting (rate, soak) to `digits` significant digits without trailing
/// zeros: a rate measured as 99.99996 deg/s reads "100", not "100.00".
pub fn setting(value: f64, digits: usize) -> String {
    let text = sig(value, digits);
    if text.contains('.') && !text.contains('e') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// One run's scale factor: y = 10⁶(K/K_ref − 1) (ppm) and its conditions.
#[derive(Debug, Clone, Copy)]
struct Point {
    y_ppm: f64,
    rate_deg_s: f64,
    /// +1 cw, −1 ccw.
    sign: f64,
    soak_c: Option<f64>,
}

/// The fitted scale-factor model of a gyro in the campaign's own terms
/// (see [`crate::campaign`]): y = μ + β(r − r_mid) + c·x² + A·s/2 +
/// τ(T − T̄), x = (r − r_mid)/r_half; a term the campaign does not vary is 0.
#[derive(Debug, Clone, Copy, Default)]
struct Model {
    mu: f64,
    beta_per_deg_s: f64,
    c: f64,
    a: f64,
    tau_per_c: f64,
    rate_mid: f64,
    rate_half: f64,
    soak_mean_c: f64,
}

impl Model {
    fn x(&self, rate_deg_s: f64) -> f64 {
        if self.rate_half > 0.0 {
            (rate_deg_s - self.rate_mid) / self.rate_half
        } else {
            0.0
        }
    }
    fn rate_part(&self, rate_deg_s: f64) -> f64 {
        self.beta_per_deg_s * (rate_deg_s - self.rate_mid) + self.c * self.x(rate_deg_s).powi(2)
    }
    fn direction_part(&self, sign: f64) -> f64 {
        0.5 * self.a * sign
    }
    fn soak_part(&self, soak_c: Option<f64>) -> f64 {
        soak_c.map_or(0.0, |t| self.tau_per_c * (t - self.soak_mean_c))
    }
}

/// What one gyro's figures are drawn from.
pub struct GyroFigures<'a> {
    pub gyro: &'a GyroSummary,
    runs: Vec<&'a CampaignRun>,
    points: Vec<Point>,
    model: Option<Model>,
}

impl<'a> GyroFigures<'a> {
    /// The figures of the campaign's gyro number `index`.
    pub fn of(c: &'a Campaign, index: usize) -> Option<GyroFigures<'a>> {
        let gyro = c.gyros.get(index)?;
        let runs: Vec<&CampaignRun> = c.runs.iter().filter(|r| r.serial == gyro.serial).collect();
        let k_ref = runs
            .iter()
            .find(|r| r.scale_factor_pulse_per_arcsec.is_some())
            .and_then(|r| r.kn_pulse_per_arcsec);
        let points: Vec<Point> = match k_ref {
            Some(k_ref) => runs
                .iter()
                .filter_map(|r| {
                    Some(Point {
                        y_ppm: (r.scale_factor_pulse_per_arcsec?.value / k_ref - 1.0) * PPM,
                        rate_deg_s: r.rate_deg_s,
                        sign: r.direction.sign(),
                        soak_c: r.soak_c,
                    })
                })
                .collect(),
            None => Vec::new(),
        };
        let model = k_ref.and_then(|k_ref| model_of(gyro, &points, k_ref));
        Some(GyroFigures {
            gyro,
            runs,
            points,
            model,
        })
    }

    /// Why `figure` is not drawn for this gyro, or `None` when it is.
    pub fn unavailable(&self, figure: CampaignFigure) -> Option<String> {
        let g = self.gyro;
        if figure == CampaignFigure::Forest {
            return FOREST_TERMS
                .iter()
                .all(|t| self.pooled(*t).is_none())
                .then(|| "No term has two runs with a standard error to pool.".into());
        }
        if self.points.len() < 2 || self.model.is_none() {
            return Some(
                "Fewer than two runs with an absolute scale factor (each needs K_n and a latitude), so no scale-factor model to draw."
                    .into(),
            );
        }
        match figure {
            CampaignFigure::Rate if g.rates_deg_s.len() < 2 => Some(format!(
                "One input rate ({} deg/s): no scale factor against rate to draw.",
                setting(g.rates_deg_s.first().copied().unwrap_or(f64::NAN), 4)
            )),
            CampaignFigure::Rate if g.rate_slope_ppm_per_deg_s.is_none() => {
                Some("Too few runs to fit the scale factor against rate.".into())
            }
            CampaignFigure::Direction if g.directions.len() < 2 => Some(format!(
                "Only {} runs: no cw against ccw to draw.",
                g.directions.first().map_or("–", |d| d.name())
            )),
            CampaignFigure::Direction if g.asymmetry_ppm.is_none() => {
                Some("Too few runs to fit the asymmetry.".into())
            }
            CampaignFigure::Soak if g.soaks_c.len() < 2 => Some(match g.soaks_c.first() {
                Some(t) => format!(
                    "One soak temperature ({} °C): no scale factor against temperature to draw.",
                    setting(*t, 4)
                ),
                None => "No soak temperatures given: no scale factor against temperature to draw."
                    .into(),
            }),
            CampaignFigure::Soak if g.temperature_coefficient_ppm_per_c.is_none() => Some(
                "Too few runs (or a soak temperature missing) to fit the temperature coefficient."
                    .into(),
            ),
            _ => None,
        }
    }

    /// The text alternative of `figure` (its aria-label on the page).
    pub fn alt(&self, figure: CampaignFigure) -> String {
        if let Some(why) = self.unavailable(figure) {
            return why;
        }
        let g = self.gyro;
        let est = |e: Option<crate::uncertainty::Estimate>, unit: &str| {
            e.map_or("–".into(), |e| {
                let (v, s, _) = with_uncertainty(e.value, e.stderr, 4);
                format!("{v} ± {s} {unit}")
            })
        };
        let n = self.points.len();
        match figure {
            CampaignFigure::Rate => format!(
                "K − K_ref (ppm) of {n} runs of gyro {} against input rate, {} to {} deg/s, with the least-squares line and the residuals from it; nonlinearity {}.",
                g.serial,
                setting(g.rates_deg_s[0], 4),
                setting(g.rates_deg_s[g.rates_deg_s.len() - 1], 4),
                est(g.nonlinearity_ppm, "ppm")
            ),
            CampaignFigure::Direction => format!(
                "K − K_ref (ppm) of {n} runs of gyro {}, cw beside ccw; asymmetry cw − ccw {}.",
                g.serial,
                est(g.asymmetry_ppm, "ppm")
            ),
            CampaignFigure::Soak => format!(
                "K − K_ref (ppm) of {n} runs of gyro {} against soak temperature, {} to {} °C; temperature coefficient {}.",
                g.serial,
                setting(g.soaks_c[0], 4),
                setting(g.soaks_c[g.soaks_c.len() - 1], 4),
                est(g.temperature_coefficient_ppm_per_c, "ppm/°C")
            ),
            CampaignFigure::Forest => {
                let parts: Vec<String> = FOREST_TERMS
                    .iter()
                    .filter_map(|&t| {
                        let p = self.pooled(t)?;
                        let (v, s, _) = with_uncertainty(p.pooled, p.stderr, 4);
                        Some(format!(
                            "{} {v} ± {s} {} ({} of {} runs, I² {:.0}%)",
                            term_label(t),
                            t.unit(),
                            p.runs,
                            self.runs.len(),
                            100.0 * p.i2
                        ))
                    })
                    .collect();
                format!(
                    "Each run of gyro {} with its 95% interval and the pooled value with its 95% band: {}.",
                    g.serial,
                    parts.join("; ")
                )
            }
        }
    }

    fn pooled(&self, term: Term) -> Option<&Pooled> {
        self.gyro
            .pooled
            .iter()
            .find(|(k, _)| *k == term.key())
            .and_then(|(_, p)| p.as_ref())
    }
}

/// The model from the gyro's summary: μ from its K, each coefficient from
/// its estimate (0 where the campaign does not vary it).
fn model_of(g: &GyroSummary, points: &[Point], k_ref: f64) -> Option<Model> {
    let k = g.scale_factor_pulse_per_arcsec?;
    let value = |e: Option<crate::uncertainty::Estimate>| e.map_or(0.0, |e| e.value);
    let (lo, hi) = finite_bounds(points.iter().map(|p| p.rate_deg_s), None);
    let soaks: Vec<f64> = points.iter().filter_map(|p| p.soak_c).collect();
    let soak_mean_c = if soaks.len() == points.len() && !soaks.is_empty() {
        soaks.iter().sum::<f64>() / soaks.len() as f64
    } else {
        0.0
    };
    Some(Model {
        mu: (k.value / k_ref - 1.0) * PPM,
        beta_per_deg_s: value(g.rate_slope_ppm_per_deg_s),
        c: value(g.nonlinearity_ppm),
        a: value(g.asymmetry_ppm),
        tau_per_c: value(g.temperature_coefficient_ppm_per_c),
        rate_mid: 0.5 * (lo + hi),
        rate_half: 0.5 * (hi - lo),
        soak_mean_c,
    })
}

/// Draws `figure` of gyro `index` of the campaign; a figure the gyro
/// cannot have is drawn as its sentence.
pub fn draw_campaign_figure<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    c: &Campaign,
    index: usize,
    figure: CampaignFigure,
    theme: &Theme,
) -> PlotResult<FigureLayout> {
    area.fill(&theme.background).map_err(err)?;
    let f = GyroFigures::of(c, index).ok_or_else(|| format!("the campaign has no gyro {index}"))?;
    if let Some(why) = f.unavailable(figure) {
        area.draw_text(
            &why,
            &theme.font(DESC_PT),
            (theme.px(12.0) as i32, theme.px(16.0) as i32),
        )
        .map_err(err)?;
        return Ok(FigureLayout::default());
    }
    let model = f.model.unwrap_or_default();
    match figure {
        CampaignFigure::Rate => draw_rate(area, &f, &model, theme),
        CampaignFigure::Direction => draw_direction(area, &f, &model, theme),
        CampaignFigure::Soak => draw_soak(area, &f, &model, theme),
        CampaignFigure::Forest => draw_forest(area, &f, theme),
    }
}

/// The campaign's figure as an SVG document (the HTML report).
pub fn campaign_figure_svg(
    c: &Campaign,
    index: usize,
    figure: CampaignFigure,
    width: u32,
    theme: &Theme,
) -> Result<String, String> {
    let height = figure.height_css(width as f64).round() as u32;
    let mut svg = String::new();
    {
        let area = svg_area(&mut svg, width, height);
        draw_campaign_figure(&area, c, index, figure, theme)?;
        area.present().map_err(err)?;
    }
    Ok(svg)
}

const CW: RGBColor = palette::BLUE;
const CCW: RGBColor = palette::VERMILLION;

/// The direction legend: cw filled circles, ccw open squares.
fn direction_entries(extra: Vec<crate::plot::Entry>) -> Vec<crate::plot::Entry> {
    let mut entries = vec![
        line_entry("cw run (filled circle)", CW),
        line_entry("ccw run (open square)", CCW),
    ];
    entries.extend(extra);
    entries
}

/// Each point drawn by its direction: cw a filled circle, ccw an open square.
fn draw_runs<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    points: &[(f64, f64, f64)],
    theme: &Theme,
) -> PlotResult {
    let r = theme.px(3.5) as i32;
    for &(x, y, sign) in points {
        if sign > 0.0 {
            chart
                .draw_series(std::iter::once(Circle::new((x, y), r, CW.filled())))
                .map_err(err)?;
        } else {
            let style = CCW.stroke_width(theme.px(1.5));
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((x, y)) + Rectangle::new([(-r, -r), (r, r)], style),
                ))
                .map_err(err)?;
        }
    }
    Ok(())
}

fn range_of(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    padded_bounds(finite_bounds(values, None), 0.08)
}

/// Least-squares line y = a + b·x.
fn line_fit(xy: &[(f64, f64)]) -> (f64, f64) {
    let n = xy.len() as f64;
    let (mx, my) = (
        xy.iter().map(|p| p.0).sum::<f64>() / n,
        xy.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = xy.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (my - b * mx, b)
}

fn draw_rate<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    f: &GyroFigures,
    m: &Model,
    theme: &Theme,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    // Direction and soak terms out: what the rate alone does.
    let adjusted: Vec<(f64, f64, f64)> = f
        .points
        .iter()
        .map(|p| {
            let y = p.y_ppm - m.direction_part(p.sign) - m.soak_part(p.soak_c);
            (p.rate_deg_s, y, p.sign)
        })
        .collect();
    let xy: Vec<(f64, f64)> = adjusted.iter().map(|p| (p.0, p.1)).collect();
    let (a, b) = line_fit(&xy);
    let (lo, hi) = finite_bounds(xy.iter().map(|p| p.0), None);
    let curve: Vec<(f64, f64)> = (0..=100)
        .map(|k| lo + (hi - lo) * k as f64 / 100.0)
        .map(|r| (r, m.mu + m.rate_part(r)))
        .collect();
    let residuals: Vec<(f64, f64, f64)> = adjusted
        .iter()
        .map(|&(r, y, s)| (r, y - a - b * r, s))
        .collect();
    let nonlinearity: Vec<(f64, f64)> = curve.iter().map(|&(r, y)| (r, y - a - b * r)).collect();
    let mut entries = direction_entries(vec![
        line_entry("least-squares line", theme.foreground),
        line_entry("fitted model μ + β·r + c·x² (nonlinearity)", palette::GREEN),
    ]);
    entries.push(line_entry(
        "direction and soak terms taken out of each run",
        theme.data,
    ));
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let (top, bottom) = {
        let (_, h) = rest.dim_in_pixel();
        rest.split_vertically((h as f64 * 0.55).round() as u32)
    };
    let x = range_of(xy.iter().map(|p| p.0));
    let y_top = range_of(xy.iter().map(|p| p.1).chain(curve.iter().map(|p| p.1)));
    let y_bottom = range_of(
        residuals
            .iter()
            .map(|p| p.1)
            .chain(nonlinearity.iter().map(|p| p.1)),
    );
    let (ya, yb) = (
        Axis::values(y_top, "K − K_ref (ppm)"),
        Axis::values(y_bottom, "residual (ppm)"),
    );
    let y_area = y_label_width(&rest, theme, &[&ya, &yb]);
    let xa = Axis {
        range: x.clone(),
        desc: "",
        labels: 0,
    };
    let mut chart = panel(&top, theme, (xa, ya), y_area, false, &mut layout)?;
    chart
        .draw_series(LineSeries::new(
            [(x.start, a + b * x.start), (x.end, a + b * x.end)],
            line_style(theme.foreground, theme, 1.5),
        ))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            curve,
            line_style(palette::GREEN, theme, 2.0),
        ))
        .map_err(err)?;
    draw_runs(&mut chart, &adjusted, theme)?;
    let xa = Axis::values(x.clone(), "input rate (deg/s)");
    let mut chart = panel(&bottom, theme, (xa, yb), y_area, false, &mut layout)?;
    chart
        .draw_series(LineSeries::new(
            [(x.start, 0.0), (x.end, 0.0)],
            line_style(theme.foreground, theme, 1.0),
        ))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            nonlinearity,
            line_style(palette::GREEN, theme, 2.0),
        ))
        .map_err(err)?;
    draw_runs(&mut chart, &residuals, theme)?;
    Ok(layout)
}

/// A chart whose x axis is the two directions.
fn draw_direction<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    f: &GyroFigures,
    m: &Model,
    theme: &Theme,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    // Rate and soak terms out; each direction's runs spread by their rate.
    let points: Vec<(f64, f64, f64)> = f
        .points
        .iter()
        .map(|p| {
            let y = p.y_ppm - m.rate_part(p.rate_deg_s) - m.soak_part(p.soak_c);
            let column = if p.sign > 0.0 { 0.0 } else { 1.0 };
            (column + 0.2 * m.x(p.rate_deg_s), y, p.sign)
        })
        .collect();
    let levels = [(0.0, m.mu + 0.5 * m.a), (1.0, m.mu - 0.5 * m.a)];
    let entries = direction_entries(vec![
        line_entry("fitted level μ ± A/2 of each direction", palette::GREEN),
        line_entry(
            "rate and soak terms taken out; within a direction, runs left to right by rate",
            theme.data,
        ),
    ]);
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let y = range_of(points.iter().map(|p| p.1).chain(levels.iter().map(|l| l.1)));
    let ya = Axis::values(y, "K − K_ref (ppm)");
    let y_area = y_label_width(&rest, theme, &[&ya]);
    let yd = ya.decimals();
    let mut chart = ChartBuilder::on(&rest)
        .margin(theme.px(8.0))
        .x_label_area_size(theme.px(TICK_PT + DESC_PT + 16.0))
        .y_label_area_size(y_area)
        .build_cartesian_2d(-0.5f64..1.5f64, ya.range.clone())
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(theme.background)
        .bold_line_style(theme.grid)
        .axis_style(theme.foreground)
        .label_style(theme.font(TICK_PT))
        .axis_desc_style(theme.font(DESC_PT))
        .x_desc("direction")
        .y_desc(ya.desc)
        .x_labels(3)
        .y_labels(6)
        .x_label_formatter(&|v| match v.round() as i64 {
            0 if (v - 0.0).abs() < 0.01 => "cw".into(),
            1 if (v - 1.0).abs() < 0.01 => "ccw".into(),
            _ => String::new(),
        })
        .y_label_formatter(&|v| tick_text(*v, yd))
        .draw()
        .map_err(err)?;
    for (column, level) in levels {
        chart
            .draw_series(LineSeries::new(
                [(column - 0.35, level), (column + 0.35, level)],
                line_style(palette::GREEN, theme, 2.5),
            ))
            .map_err(err)?;
    }
    draw_runs(&mut chart, &points, theme)?;
    Ok(layout)
}

fn draw_soak<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    f: &GyroFigures,
    m: &Model,
    theme: &Theme,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    let points: Vec<(f64, f64, f64)> = f
        .points
        .iter()
        .filter_map(|p| {
            let t = p.soak_c?;
            let y = p.y_ppm - m.rate_part(p.rate_deg_s) - m.direction_part(p.sign);
            Some((t, y, p.sign))
        })
        .collect();
    let x = range_of(points.iter().map(|p| p.0));
    let line = [x.start, x.end].map(|t| (t, m.mu + m.soak_part(Some(t))));
    let slope = f
        .gyro
        .temperature_coefficient_ppm_per_c
        .map(|e| {
            let (v, s, _) = with_uncertainty(e.value, e.stderr, 4);
            format!("fitted slope τ = {v} ± {s} ppm/°C")
        })
        .unwrap_or_default();
    let entries = direction_entries(vec![
        line_entry(slope, palette::GREEN),
        line_entry("rate and direction terms taken out of each run", theme.data),
    ]);
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let y = range_of(points.iter().map(|p| p.1).chain(line.iter().map(|p| p.1)));
    let (xa, ya) = (
        Axis::values(x, "soak temperature (°C)"),
        Axis::values(y, "K − K_ref (ppm)"),
    );
    let y_area = y_label_width(&rest, theme, &[&ya]);
    let mut chart = panel(&rest, theme, (xa, ya), y_area, false, &mut layout)?;
    chart
        .draw_series(LineSeries::new(
            line,
            line_style(palette::GREEN, theme, 2.0),
        ))
        .map_err(err)?;
    draw_runs(&mut chart, &points, theme)?;
    Ok(layout)
}

/// The label of a log10 tick: "1e6" at a decade far from 1, else the
/// value to two digits.
fn log_tick(log10: f64) -> String {
    let decade = log10.round();
    if (log10 - decade).abs() < 1e-9 && !(-2.0..=3.0).contains(&decade) {
        format!("1e{decade}")
    } else {
        sig(10f64.powf(log10), 2)
    }
}

/// One run's value and 95% interval of a term, on the axis's scale (ln
/// for 1/α), and whether the pool holds it.
struct ForestRow {
    value: f64,
    interval: (f64, f64),
    pooled: bool,
}

/// The rows of the forest panel of `term`, on the panel's axis (log10 s
/// for the thermal delay, whose pool is of ln α).
fn forest_rows(f: &GyroFigures, term: Term) -> Vec<ForestRow> {
    let j = |t: Term| POOLED_TERMS.iter().position(|k| *k == t.key()).unwrap_or(0);
    let column = |t: Term| -> (Vec<f64>, Vec<f64>) {
        f.runs
            .iter()
            .map(|r| {
                let v = r.terms[j(t)];
                (v.value, v.stderr.unwrap_or(f64::NAN))
            })
            .unzip()
    };
    let z = crate::uncertainty::Z95;
    if term == Term::ThermalDelay {
        let (a, s) = column(Term::Alpha);
        let (ln, ln_s) = ln_alpha(&a, &s);
        let kept = pooled_runs(&ln, &ln_s);
        // log10(1/α) = −ln α / ln 10.
        let l10 = std::f64::consts::LN_10;
        return ln
            .iter()
            .zip(&ln_s)
            .zip(kept)
            .map(|((&v, &s), pooled)| ForestRow {
                value: -v / l10,
                interval: ((-v - z * s) / l10, (-v + z * s) / l10),
                pooled,
            })
            .collect();
    }
    let (v, s) = column(term);
    let kept = pooled_runs(&v, &s);
    v.iter()
        .zip(&s)
        .zip(kept)
        .map(|((&v, &s), pooled)| ForestRow {
            value: v,
            interval: (v - z * s, v + z * s),
            pooled,
        })
        .collect()
}

fn draw_forest<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    f: &GyroFigures,
    theme: &Theme,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    let entries = vec![
        line_entry("run in the pool, with its 95% interval", palette::BLUE),
        line_entry(
            "pooled value and its 95% band (Knapp–Hartung)",
            palette::VERMILLION,
        ),
        line_entry(
            "grey dot: a run left out (weight under 1% of the largest)",
            theme.data,
        ),
    ];
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let (w, _) = rest.dim_in_pixel();
    let columns = forest_columns(w as f64 / theme.scale);
    let rows = FOREST_TERMS.len().div_ceil(columns);
    let cells = rest.split_evenly((rows, columns));
    for (cell, &term) in cells.iter().zip(&FOREST_TERMS) {
        forest_panel(cell, f, term, theme)?;
    }
    Ok(layout)
}

fn forest_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    f: &GyroFigures,
    term: Term,
    theme: &Theme,
) -> PlotResult {
    let Some(p) = f.pooled(term) else {
        area.draw_text(
            &format!(
                "{} ({}): fewer than two runs to pool",
                term_label(term),
                term.unit()
            ),
            &theme.font(TICK_PT),
            (theme.px(10.0) as i32, theme.px(20.0) as i32),
        )
        .map_err(err)?;
        return Ok(());
    };
    let log = term == Term::ThermalDelay;
    let on_axis = |v: f64| if log { v.log10() } else { v };
    let rows = forest_rows(f, term);
    let band = (on_axis(p.ci95[0]), on_axis(p.ci95[1]));
    let centre = on_axis(p.pooled);
    // The axis spans the pooled runs' intervals and the band; intervals of
    // runs left out are clipped to it.
    let x = padded_bounds(
        finite_bounds(
            rows.iter()
                .filter(|r| r.pooled)
                .flat_map(|r| [r.interval.0, r.interval.1])
                .chain([band.0, band.1]),
            None,
        ),
        0.05,
    );
    let n = rows.len().max(1) as f64;
    let (v, s, _) = with_uncertainty(p.pooled, p.stderr, 4);
    let desc = format!(
        "{} ({}){}",
        term_label(term),
        term.unit(),
        if log { ", log scale" } else { "" }
    );
    let caption = format!(
        "pooled {v} ± {s} · I² {:.0}% · {} of {} runs",
        100.0 * p.i2,
        p.runs,
        rows.len()
    );
    let keys = crate::plot::linear_keys(&x, 4);
    let xd = tick_decimals(&keys, false);
    let mut chart = ChartBuilder::on(area)
        .margin(theme.px(8.0))
        .caption(caption, theme.font(TICK_PT))
        .x_label_area_size(theme.px(TICK_PT + DESC_PT + 16.0))
        .y_label_area_size(theme.px(8.0))
        .build_cartesian_2d(x.clone(), 0.0..n + 1.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .light_line_style(theme.background)
        .bold_line_style(theme.grid)
        .axis_style(theme.foreground)
        .label_style(theme.font(TICK_PT))
        .axis_desc_style(theme.font(TICK_PT))
        .x_desc(desc)
        .x_labels(if log { 5 } else { 4 })
        .y_labels(0)
        .x_label_formatter(&|v| {
            if log {
                log_tick(*v)
            } else {
                tick_text(*v, xd)
            }
        })
        .draw()
        .map_err(err)?;
    let clip = |v: f64| v.clamp(x.start, x.end);
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(clip(band.0), 0.0), (clip(band.1), n + 1.0)],
            theme.band_legend(palette::VERMILLION).mix(0.6).filled(),
        )))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            [(clip(centre), 0.0), (clip(centre), n + 1.0)],
            line_style(palette::VERMILLION, theme, 2.0),
        ))
        .map_err(err)?;
    for (k, r) in rows.iter().enumerate() {
        let y = n - k as f64;
        if !(r.value.is_finite() && r.interval.0.is_finite() && r.interval.1.is_finite()) {
            continue;
        }
        // A run left out of the pool is its value only (its interval,
        // over a hundred times the weight's, would cross the axis).
        let color = if r.pooled { palette::BLUE } else { theme.data };
        if r.pooled {
            chart
                .draw_series(LineSeries::new(
                    [(clip(r.interval.0), y), (clip(r.interval.1), y)],
                    line_style(color, theme, 1.2),
                ))
                .map_err(err)?;
        }
        if x.contains(&r.value) {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (r.value, y),
                    theme.px(2.5),
                    color.filled(),
                )))
                .map_err(err)?;
        }
    }
    Ok(())
}
