//! The campaign as people read it: every cell labelled, with its unit, and
//! rounded as the run view rounds ([`crate::format::with_uncertainty`]: σ
//! to two significant digits, the value to σ's decimal). The page renders
//! this view model as it is; the HTML report is made from it.

use crate::campaign::{Campaign, ControlChart, Pooled, POOLED_TERMS};
use crate::campaign_figures::{setting, term_label, CampaignFigure, GyroFigures};
use crate::format::{fixed, sig, with_uncertainty, Decimals};
use crate::terms::Term;
use crate::uncertainty::Estimate;
use serde::Serialize;

/// The campaign view.
#[derive(Debug, Clone, Serialize)]
pub struct CampaignView {
    pub summary: String,
    pub gyros: Vec<GyroView>,
    /// The control charts across gyros, one row a quantity.
    pub charts: Vec<ChartRow>,
    /// What the charts' limits are and whether they flag (a sentence).
    pub charts_note: Option<String>,
    /// "SIM-002: ΔSFC1 = 0.061 ppm/h", one per gyro outside the limits.
    pub flagged: Vec<String>,
    pub file_notes: Vec<String>,
    pub errors: Vec<String>,
}

/// One gyro.
#[derive(Debug, Clone, Serialize)]
pub struct GyroView {
    pub serial: String,
    pub title: String,
    /// Rates, directions, soaks and degrees of freedom, one sentence.
    pub facts: String,
    pub quantities: Vec<QuantityRow>,
    pub pooled: Vec<PooledRow>,
    pub figures: Vec<FigureCard>,
    pub runs: Vec<RunRow>,
}

/// A gyro-level quantity: label, unit, value ± σ, 95% interval.
#[derive(Debug, Clone, Serialize)]
pub struct QuantityRow {
    pub label: String,
    pub unit: String,
    pub value: String,
    pub sigma: String,
    pub interval: String,
}

/// A pooled term.
#[derive(Debug, Clone, Serialize)]
pub struct PooledRow {
    pub label: String,
    pub unit: String,
    pub value: String,
    pub sigma: String,
    pub interval: String,
    pub between_run_sd: String,
    pub within_run_sd: String,
    pub i2: String,
    /// "11 of 24" (the runs the pool holds).
    pub runs: String,
    /// How the pool was made where it differs from the others.
    pub note: Option<String>,
}

/// A figure of a gyro: drawn, or the sentence saying why not.
#[derive(Debug, Clone, Serialize)]
pub struct FigureCard {
    pub id: &'static str,
    pub title: &'static str,
    /// The text alternative (aria-label).
    pub alt: String,
    pub drawn: bool,
    pub note: Option<String>,
}

/// One run of a gyro.
#[derive(Debug, Clone, Serialize)]
pub struct RunRow {
    pub file: String,
    pub error_ppm: String,
    pub sigma_ppm: String,
    pub rate_deg_s: String,
    pub direction: &'static str,
    pub soak_c: String,
    pub turn_on: String,
}

/// One control chart across gyros.
#[derive(Debug, Clone, Serialize)]
pub struct ChartRow {
    pub key: String,
    pub label: String,
    pub unit: String,
    pub center: String,
    pub lower: String,
    pub upper: String,
    /// The gyros' values, "SIM-001 2.1442448", rounded as the limits.
    pub points: Vec<String>,
    pub outside: Vec<String>,
    pub note: Option<String>,
}

/// Label and unit of a key of the campaign document.
pub fn label_of(key: &str) -> (&'static str, &'static str) {
    if let Some(t) = Term::from_key(key) {
        return (term_label(t), t.unit());
    }
    match key {
        "scale_factor_pulse_per_arcsec" => ("scale factor K", "pulse/arcsec"),
        "nonlinearity_ppm" => ("nonlinearity", "ppm"),
        "asymmetry_ppm" => ("asymmetry cw − ccw", "ppm"),
        "temperature_coefficient_ppm_per_c" => ("temperature coefficient", "ppm/°C"),
        "rate_slope_ppm_per_deg_s" => ("rate slope", "ppm per deg/s"),
        "between_run_sd_ppm" => ("run-to-run σ of K", "ppm"),
        _ => ("", ""),
    }
}

/// "lo … hi" rounded as `d`.
fn interval(ci: [f64; 2], d: Decimals) -> String {
    format!("{} … {}", fixed(ci[0], d), fixed(ci[1], d))
}

fn quantity(key: &str, e: Option<Estimate>) -> QuantityRow {
    let (label, unit) = label_of(key);
    let (value, sigma, ci) = match e {
        Some(e) => {
            let (v, s, d) = with_uncertainty(e.value, e.stderr, 4);
            (v, s, interval(e.ci95, d))
        }
        None => ("–".into(), String::new(), String::new()),
    };
    QuantityRow {
        label: label.into(),
        unit: unit.into(),
        value,
        sigma,
        interval: ci,
    }
}

fn pooled_row(key: &str, p: Option<&Pooled>, runs: usize) -> PooledRow {
    let (label, unit) = label_of(key);
    let Some(p) = p else {
        return PooledRow {
            label: label.into(),
            unit: unit.into(),
            value: "–".into(),
            sigma: String::new(),
            interval: String::new(),
            between_run_sd: String::new(),
            within_run_sd: String::new(),
            i2: String::new(),
            runs: format!("fewer than 2 of {runs}"),
            note: None,
        };
    };
    let (value, sigma, d) = with_uncertainty(p.pooled, p.stderr, 4);
    let spread = |v: f64| sig(v, 2);
    PooledRow {
        label: label.into(),
        unit: unit.into(),
        value,
        sigma,
        interval: interval(p.ci95, d),
        between_run_sd: spread(p.between_run_sd),
        within_run_sd: spread(p.within_run_sd),
        i2: format!("{:.0}%", 100.0 * p.i2),
        runs: format!("{} of {runs}", p.runs),
        note: p
            .ln
            .is_some()
            .then(|| "pooled as ln α (α and 1/α from one pool, the same runs)".into()),
    }
}

/// The campaign's view.
pub fn campaign_view(c: &Campaign) -> CampaignView {
    let gyros = (0..c.gyros.len()).map(|k| gyro_view(c, k)).collect();
    let charts: Vec<ChartRow> = c.charts.iter().map(chart_row).collect();
    let charts_note = (!c.charts.is_empty()).then(|| charts_note(c));
    let flagged = c
        .charts
        .iter()
        .flat_map(|ch| {
            let (label, unit) = label_of(&ch.term);
            let d = chart_decimals(ch);
            ch.points
                .iter()
                .filter(|p| p.outlier)
                .map(move |p| format!("{}: {label} = {} {unit}", p.serial, fixed(p.value, d)))
        })
        .collect();
    CampaignView {
        summary: format!(
            "{} gyro{}, {} runs, {} error{}.",
            c.gyros.len(),
            if c.gyros.len() == 1 { "" } else { "s" },
            c.runs.len(),
            c.errors.len(),
            if c.errors.len() == 1 { "" } else { "s" }
        ),
        gyros,
        charts,
        charts_note,
        flagged,
        file_notes: c
            .runs
            .iter()
            .flat_map(|r| {
                r.notes[..r.file_notes]
                    .iter()
                    .map(move |n| format!("{}: {n}", r.name))
            })
            .collect(),
        errors: c.errors.iter().map(|e| e.to_string()).collect(),
    }
}

fn list(values: &[f64], digits: usize) -> String {
    values
        .iter()
        .map(|v| setting(*v, digits))
        .collect::<Vec<_>>()
        .join(", ")
}

fn gyro_view(c: &Campaign, k: usize) -> GyroView {
    let g = &c.gyros[k];
    let runs: Vec<&crate::campaign::CampaignRun> =
        c.runs.iter().filter(|r| r.serial == g.serial).collect();
    let k_row = match g.scale_factor_pulse_per_arcsec {
        Some(k) => {
            let (v, s, _) = with_uncertainty(k.value, k.stderr, 11);
            QuantityRow {
                label: "scale factor K".into(),
                unit: "pulse/arcsec".into(),
                value: v,
                sigma: s,
                interval: String::new(),
            }
        }
        None => quantity("scale_factor_pulse_per_arcsec", None),
    };
    let mut quantities = vec![k_row];
    for (key, e) in [
        ("nonlinearity_ppm", g.nonlinearity_ppm),
        ("asymmetry_ppm", g.asymmetry_ppm),
        (
            "temperature_coefficient_ppm_per_c",
            g.temperature_coefficient_ppm_per_c,
        ),
        ("rate_slope_ppm_per_deg_s", g.rate_slope_ppm_per_deg_s),
        ("between_run_sd_ppm", g.between_run_sd_ppm),
    ] {
        quantities.push(quantity(key, e));
    }
    let pooled = POOLED_TERMS
        .iter()
        .map(|key| {
            let p = g
                .pooled
                .iter()
                .find(|(k, _)| k == key)
                .and_then(|(_, p)| p.as_ref());
            pooled_row(key, p, runs.len())
        })
        .collect();
    let figures = match GyroFigures::of(c, k) {
        Some(f) => CampaignFigure::ALL
            .iter()
            .map(|&fig| {
                let note = f.unavailable(fig);
                FigureCard {
                    id: fig.id(),
                    title: fig.title(),
                    alt: f.alt(fig),
                    drawn: note.is_none(),
                    note,
                }
            })
            .collect(),
        None => Vec::new(),
    };
    let soaks = if g.soaks_c.is_empty() {
        "none given".into()
    } else {
        format!("{} °C", list(&g.soaks_c, 4))
    };
    GyroView {
        serial: g.serial.clone(),
        title: format!("Gyro {} — {} runs", g.serial, g.runs.len()),
        facts: format!(
            "Input rates {} deg/s; directions {}; soak temperatures {}{}.",
            list(&g.rates_deg_s, 4),
            g.directions
                .iter()
                .map(|d| d.name())
                .collect::<Vec<_>>()
                .join(", "),
            soaks,
            g.degrees_of_freedom
                .map(|d| format!("; scale-factor model with {d} degrees of freedom"))
                .unwrap_or_default()
        ),
        quantities,
        pooled,
        figures,
        runs: runs.iter().map(|r| run_row(r)).collect(),
    }
}

fn run_row(r: &crate::campaign::CampaignRun) -> RunRow {
    let (error_ppm, sigma_ppm) = match (r.scale_factor_error_ppm, r.scale_factor_pulse_per_arcsec) {
        (Some(e), Some(k)) => {
            let sigma = k.stderr / k.value * crate::units::PPM;
            let (v, s, _) = with_uncertainty(e, sigma, 4);
            (v, s)
        }
        (Some(e), None) => (sig(e, 4), String::new()),
        _ => ("–".into(), String::new()),
    };
    RunRow {
        file: r
            .name
            .rsplit(['/', '\\'])
            .next()
            .unwrap_or(&r.name)
            .to_string(),
        error_ppm,
        sigma_ppm,
        rate_deg_s: setting(r.rate_deg_s, 5),
        direction: r.direction.name(),
        soak_c: r.soak_c.map_or("–".into(), |t| setting(t, 4)),
        turn_on: r.turn_on.clone().unwrap_or_else(|| "–".into()),
    }
}

/// The decimals of a chart's numbers: the limits' distance from the
/// centre (3 robust σ) to two significant digits, so the centre and both
/// limits differ in their text whenever they differ.
pub fn chart_decimals(ch: &ControlChart) -> Decimals {
    let sigma = if ch.log_scale {
        // Limits a factor apart: the lower one's distance.
        (ch.center - ch.limits[0]) / 3.0
    } else {
        (ch.limits[1] - ch.center) / 3.0
    };
    with_uncertainty(ch.center, sigma, 4).2
}

fn chart_row(ch: &ControlChart) -> ChartRow {
    let (label, unit) = label_of(&ch.term);
    let d = chart_decimals(ch);
    ChartRow {
        key: ch.term.clone(),
        label: label.into(),
        unit: unit.into(),
        center: fixed(ch.center, d),
        lower: fixed(ch.limits[0], d),
        upper: fixed(ch.limits[1], d),
        points: ch
            .points
            .iter()
            .map(|p| format!("{} {}", p.serial, fixed(p.value, d)))
            .collect(),
        outside: ch
            .points
            .iter()
            .filter(|p| p.outlier)
            .map(|p| p.serial.clone())
            .collect(),
        note: ch.log_scale.then(|| "ln scale".into()),
    }
}

fn charts_note(c: &Campaign) -> String {
    let mut note = String::from(
        "Centre line the median over the gyros, limits the median ± 3 robust σ (1.4826 × MAD). α and 1/α are charted on the ln scale (limits the median ×÷ e^(3 robust σ of ln α)), so their lower limits are above 0.",
    );
    if c.charts.iter().any(|ch| !ch.flags_outliers) {
        note.push_str(&format!(
            " With {} gyros no gyro is flagged: the robust σ of fewer than {} is too uncertain, so the limits are drawn for reference only.",
            c.gyros.len(),
            crate::campaign::MIN_GYROS_TO_FLAG
        ));
    }
    note
}
