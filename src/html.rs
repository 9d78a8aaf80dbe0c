//! A self-contained HTML report: numbers and figures (inline SVG) in one
//! file with no external references, that opens offline on any machine.
//! Every text that came from a file (run names, messages) is escaped.

use crate::analysis::RunAnalysis;
use crate::format::sig;
use crate::plot::{comparison_svg, figure_svg, Figure, Theme};
use crate::provenance::Provenance;
use crate::report::{table_rows, Report, REPORT_FORMAT};
use crate::settings::KnSource;
use std::fmt::Write as _;

/// Escapes text for HTML element content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            // Control characters and invisible direction marks shown as
            // escapes (the HTML parser would drop or misplace them).
            c if !matches!(c, '\n' | '\r' | '\t') && crate::format::hidden(c) => {
                out.push_str(&crate::format::escaped(c))
            }
            _ => out.push(c),
        }
    }
    out
}

/// The reports' style sheet (the run report's and the campaign's).
pub const STYLE: &str = "body{font:15px/1.45 system-ui,sans-serif;margin:2rem auto;max-width:960px;color:#222;padding:0 1rem}
h1{font-size:1.5rem}h2{font-size:1.2rem;margin-top:2.5rem;border-bottom:1px solid #ccc}
table{border-collapse:collapse;font-variant-numeric:tabular-nums;margin:.5rem 0}
td,th{padding:.2rem .7rem;border-bottom:1px solid #e4e4e4;text-align:left}td.v{text-align:right}
.note{color:#555;font-size:.9em}figure{margin:1rem 0;break-inside:avoid}figcaption{font-weight:600}
table.record th{font-weight:600;color:#444;padding-left:0}td.hash{font-family:ui-monospace,monospace;font-size:.78em;white-space:nowrap}
svg{max-width:100%;height:auto}
@media print{body{margin:0;max-width:none;padding:0;font-size:11pt}h2{break-after:avoid}}";

/// Figures in the report: drawn at this size (px) with text scaled by
/// [`FIGURE_TEXT_SCALE`], so that the smallest text (the residual panels'
/// 10 px tick labels, which the SVG backend writes at 1/1.24 of that) stays
/// ≥ 11 px when a figure is shrunk to the ~680 px of an A4 page's width.
const FIGURE_SIZE: (u32, u32) = (720, 430);
const FIGURE_TEXT_SCALE: f64 = 1.6;

/// The report's own Content-Security-Policy: no script, no request, only its
/// inline style and inline SVG, wherever the file is opened.
const CSP: &str = "default-src 'none'; style-src 'unsafe-inline'; img-src data:; base-uri 'none'; form-action 'none'";

/// The record's header: software, date, gyro serial, operator, settings,
/// and each input file with its size and SHA-256 (and what became of it).
fn provenance_header(h: &mut String, p: &Provenance, report: &Report) {
    let dash = |v: &Option<String>| v.as_deref().map(escape).unwrap_or_else(|| "–".into());
    let kn = match p.settings.kn_pulse_per_arcsec {
        Some(kn) => format!("{kn} pulse/arcsec (set by the user)"),
        None => "from the K_n comment line of each file (# kn = …)".into(),
    };
    let estimator = match p.settings.estimator {
        "ml" => "maximum likelihood of the increments of Θ",
        _ => "the paper's least squares of Θ (Eq. 7)",
    };
    let _ = write!(
        h,
        "<table class=\"record\"><tr><th>software</th><td>{} {}</td></tr><tr><th>created (UTC)</th><td>{}</td></tr><tr><th>gyro serial</th><td>{}</td></tr><tr><th>operator</th><td>{}</td></tr><tr><th>K_n</th><td>{kn}</td></tr><tr><th>installation angle θ</th><td>{}°</td></tr><tr><th>estimator</th><td>{estimator}</td></tr></table>",
        escape(p.software),
        escape(p.version),
        escape(&p.created_utc),
        dash(&p.gyro_serial),
        dash(&p.operator),
        p.settings.theta_deg,
    );
    h.push_str("<h2>Input files</h2><table><tr><th>file</th><th>bytes</th><th>SHA-256</th><th>K_n used</th></tr>");
    for input in &p.inputs {
        let run = report.runs.iter().find(|r| r.name == input.name);
        let used = match run {
            Some(r) => match (r.kn_pulse_per_arcsec, r.kn_source) {
                (Some(kn), KnSource::User) => format!("{kn} (setting)"),
                (Some(kn), KnSource::File) => format!("{kn} (file's comment line)"),
                _ => "not needed (rates in deg/h)".into(),
            },
            None => "not analysed".into(),
        };
        let _ = write!(
            h,
            "<tr><td>{}</td><td class=\"v\">{}</td><td class=\"hash\">{}</td><td>{}</td></tr>",
            escape(&input.name),
            input.size_bytes,
            escape(&input.sha256),
            escape(&used)
        );
    }
    h.push_str("</table>");
}

/// The HTML report of `report` with the figures of `runs`.
pub fn html_report(report: &Report, runs: &[&RunAnalysis]) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><meta http-equiv=\"Content-Security-Policy\" content=\"{CSP}\"><title>rlg-sfc report</title><style>{STYLE}</style></head><body>"
    );
    h.push_str("<h1>rlg-sfc report</h1>");
    if let Some(p) = &report.provenance {
        provenance_header(&mut h, p, report);
    }
    let _ = write!(
        h,
        "<p class=\"note\">Scale-factor change analysis of constant-rate-biased RLG runs after Qin, Huang &amp; Wang (2007). Format {REPORT_FORMAT}. ΔSFC0 is relative to each run's mean output. Computed entirely on the user's machine.</p>"
    );
    if runs.len() > 1 {
        h.push_str("<h2>Comparison</h2><table><tr><th>run</th><th>α (1/s)</th><th>1/α (s)</th><th>ΔSFC0 (ppm)</th><th>ΔSFC1 (ppm/h)</th><th>ΔSFC2 (ppm)</th><th>dθ (″/h)</th></tr>");
        for r in &report.runs {
            let _ = write!(
                h,
                "<tr><td>{}</td><td class=\"v\">{}</td><td class=\"v\">{}</td><td class=\"v\">{}</td><td class=\"v\">{}</td><td class=\"v\">{}</td><td class=\"v\">{}</td></tr>",
                escape(&r.name),
                sig(r.alpha_per_s, 4),
                sig(r.thermal_delay_s, 4),
                sig(r.dsfc0_ppm, 3),
                sig(r.dsfc1_ppm_per_h, 3),
                sig(r.dsfc2_ppm, 3),
                sig(r.dtheta_arcsec_per_h, 3)
            );
        }
        h.push_str("</table>");
        if let Ok(svg) = comparison_svg(
            runs,
            FIGURE_SIZE.0,
            FIGURE_SIZE.1 + 60,
            &Theme::light(FIGURE_TEXT_SCALE),
        ) {
            let _ = write!(
                h,
                "<figure><figcaption>Runs compared</figcaption>{svg}</figure>"
            );
        }
    }
    for (r, a) in report.runs.iter().zip(runs) {
        let _ = write!(h, "<h2>{}</h2><table>", escape(&r.name));
        for row in table_rows(r) {
            let _ = write!(
                h,
                "<tr><td>{}</td><td class=\"v\">{}</td><td>{}</td><td class=\"note\">{}</td></tr>",
                escape(row.quantity),
                escape(&row.value),
                escape(row.unit),
                escape(&row.uncertainty)
            );
        }
        h.push_str("</table>");
        for note in &r.notes {
            let _ = write!(h, "<p class=\"note\">{}</p>", escape(note));
        }
        for figure in Figure::of_run(a) {
            if let Ok(svg) = figure_svg(
                figure,
                a,
                FIGURE_SIZE.0,
                FIGURE_SIZE.1,
                &Theme::light(FIGURE_TEXT_SCALE),
            ) {
                let _ = write!(
                    h,
                    "<figure><figcaption>{}</figcaption>{svg}</figure>",
                    escape(figure.title())
                );
            }
        }
    }
    error_list(&mut h, "Files not analysed", &report.errors);
    h.push_str("</body></html>\n");
    h
}

/// A heading and one list item per error (escaped), when there are any.
pub fn error_list(h: &mut String, heading: &str, errors: &[crate::error::Error]) {
    if errors.is_empty() {
        return;
    }
    let _ = write!(h, "<h2>{}</h2><ul>", escape(heading));
    for e in errors {
        let _ = write!(h, "<li>{}</li>", escape(&e.to_string()));
    }
    h.push_str("</ul>");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(
            escape("<img src=x onerror=alert(1)>"),
            "&lt;img src=x onerror=alert(1)&gt;"
        );
        assert_eq!(escape("a\"b'&"), "a&quot;b&#39;&amp;");
    }
}
