//! The plan's figure: the predicted σ of each planned term against the
//! run's duration (log axes), one panel a term, with its target, the
//! current run's duration and the recommended one marked.

use super::{
    err, legend_band, line_entry, line_style, log_log_chart, palette, svg_area, FigureLayout,
    LogAxis, PlotResult, Theme,
};
use crate::plan::{Plan, PLAN_RANGE_H};
use crate::terms::Term;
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
    let y_desc = format!("σ of {} ({})", term.label(), term.unit());
    let (mut chart, ticks) = log_log_chart(
        area,
        LogAxis {
            range: x.clone(),
            desc: "run duration (h)",
            labels: 12,
        },
        LogAxis {
            range: y.clone(),
            desc: &y_desc,
            labels: 5,
        },
        theme,
    )?;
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
    layout.push(&chart, false, ticks.0, ticks.1);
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
