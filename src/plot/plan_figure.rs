//! The plan's figure: the predicted σ of each planned term against the
//! run's duration (log axes), one panel a term, with its target, the
//! current run's duration and the recommended one marked.

use super::{
    err, legend_band, line_entry, line_style, palette, svg_area, tick_decimals, tick_text,
    FigureLayout, PlotResult, Theme, DESC_PT, TICK_PT,
};
use crate::plan::{Plan, PLAN_RANGE_H};
use crate::terms::Term;
use plotters::coord::ranged1d::{BoldPoints, Ranged};
use plotters::coord::Shift;
use plotters::prelude::*;

/// The terms the figure shows: ΔSFC1, ΔSFC2 and α, and any other term with
/// a target.
pub fn plan_figure_terms(plan: &Plan) -> Vec<Term> {
    let targeted = |t: Term| {
        plan.recommended
            .as_ref()
            .is_some_and(|r| r.targets.contains_key(t.key()))
    };
    Term::ALL
        .into_iter()
        .filter(|&t| matches!(t, Term::Dsfc1 | Term::Dsfc2 | Term::Alpha) || targeted(t))
        .collect()
}

/// Draws the plan: the predicted σ against duration (h), solid where the
/// bound describes the estimate and dashed where it is a lower limit.
pub fn draw_plan<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    plan: &Plan,
    theme: &Theme,
) -> PlotResult<FigureLayout> {
    let mut layout = FigureLayout::default();
    area.fill(&theme.background).map_err(err)?;
    let terms = plan_figure_terms(plan);
    let recommended = plan.recommended.as_ref().and_then(|r| r.duration_h);
    let mut entries = vec![
        line_entry("predicted σ (Cramér–Rao bound)", palette::BLUE),
        line_entry("dashed: a lower limit (σ(α) over a fifth of α)", theme.data),
    ];
    if plan.recommended.is_some() {
        entries.push(line_entry("target", palette::VERMILLION));
    }
    if plan.basis.run_duration_h.is_some() {
        entries.push(line_entry("this run", palette::GREEN));
    }
    if recommended.is_some() {
        entries.push(line_entry("recommended", palette::ORANGE));
    }
    let rest = legend_band(area, &entries, theme, &mut layout)?;
    let (w, _) = rest.dim_in_pixel();
    let columns = if (w as f64) < 640.0 * theme.scale {
        1
    } else {
        terms.len().min(3)
    };
    let rows = terms.len().div_ceil(columns.max(1));
    let cells = rest.split_evenly((rows, columns));
    for (cell, &term) in cells.iter().zip(&terms) {
        draw_term(cell, plan, term, recommended, theme, &mut layout)?;
    }
    Ok(layout)
}

fn draw_term<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    plan: &Plan,
    term: Term,
    recommended: Option<f64>,
    theme: &Theme,
    layout: &mut FigureLayout,
) -> PlotResult {
    let sd = &plan.predicted_sd[term.key()];
    let target = plan
        .recommended
        .as_ref()
        .and_then(|r| r.targets.get(term.key()).copied());
    let values = sd
        .iter()
        .copied()
        .chain(target)
        .filter(|v| v.is_finite() && *v > 0.0);
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    if !(lo.is_finite() && hi > 0.0 && hi / lo < 1e30) {
        return Ok(());
    }
    let x = PLAN_RANGE_H.0..PLAN_RANGE_H.1;
    let y = (lo / 1.5)..(hi * 1.5);
    let log_keys = |r: &std::ops::Range<f64>, n: usize| {
        let coord: LogCoord<f64> = r.clone().log_scale().into();
        coord.key_points(BoldPoints(n))
    };
    let (xk, yk) = (log_keys(&x, 12), log_keys(&y, 5));
    let (xd, yd) = (tick_decimals(&xk, true), tick_decimals(&yk, true));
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
        .build_cartesian_2d(x.clone().log_scale(), y.clone().log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .light_line_style(theme.background)
        .bold_line_style(theme.grid)
        .axis_style(theme.foreground)
        .label_style(theme.font(TICK_PT))
        .axis_desc_style(theme.font(DESC_PT))
        .x_desc("run duration (h)")
        .y_desc(format!("σ of {} ({})", term.label(), term.unit()))
        .x_labels(12)
        .y_labels(5)
        .x_label_formatter(&|v| tick_text(*v, xd))
        .y_label_formatter(&|v| tick_text(*v, yd))
        .draw()
        .map_err(err)?;
    // The curve in runs of solid (the bound holds) and dashed (a lower limit).
    let points: Vec<(f64, f64, bool)> = plan
        .durations_h
        .iter()
        .zip(sd)
        .zip(&plan.bound_holds)
        .filter(|((_, s), _)| s.is_finite() && **s > 0.0)
        .map(|((&d, &s), &holds)| (d, s, holds))
        .collect();
    for pair in points.windows(2) {
        let segment = [(pair[0].0, pair[0].1), (pair[1].0, pair[1].1)];
        if pair[0].2 && pair[1].2 {
            chart
                .draw_series(LineSeries::new(
                    segment,
                    line_style(palette::BLUE, theme, 2.0),
                ))
                .map_err(err)?;
        } else {
            chart
                .draw_series(DashedLineSeries::new(
                    segment,
                    theme.px(6.0),
                    theme.px(4.0),
                    line_style(theme.data, theme, 2.0),
                ))
                .map_err(err)?;
        }
    }
    if let Some(t) = target {
        chart
            .draw_series(LineSeries::new(
                [(x.start, t), (x.end, t)],
                line_style(palette::VERMILLION, theme, 1.5),
            ))
            .map_err(err)?;
    }
    let vertical = |d: f64| [(d, y.start), (d, y.end)];
    if let Some(d) = plan.basis.run_duration_h.filter(|d| x.contains(d)) {
        chart
            .draw_series(LineSeries::new(
                vertical(d),
                line_style(palette::GREEN, theme, 1.5),
            ))
            .map_err(err)?;
    }
    if let Some(d) = recommended.filter(|d| x.contains(d)) {
        chart
            .draw_series(LineSeries::new(
                vertical(d),
                line_style(palette::ORANGE, theme, 2.0),
            ))
            .map_err(err)?;
    }
    layout.push(
        &chart,
        false,
        xk.iter().map(|&v| tick_text(v, xd)).collect(),
        yk.iter().map(|&v| tick_text(v, yd)).collect(),
    );
    Ok(())
}

/// The plan's figure as SVG (the command line's `plan --svg`, the tests).
pub fn plan_svg(plan: &Plan, width: u32, height: u32, theme: &Theme) -> PlotResult<String> {
    let mut svg = String::new();
    {
        let area = svg_area(&mut svg, width, height);
        draw_plan(&area, plan, theme)?;
        area.present().map_err(err)?;
    }
    Ok(svg)
}
