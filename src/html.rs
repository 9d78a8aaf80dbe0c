//! A self-contained HTML report: numbers and figures (inline SVG) in one
//! file with no external references, that opens offline on any machine.
//! Every text that came from a file (run names, messages) is escaped.

use crate::analysis::RunAnalysis;
use crate::format::sig;
use crate::plot::{comparison_svg, figure_svg, Figure, Theme};
use crate::report::{table_rows, Report, REPORT_FORMAT};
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
            _ => out.push(c),
        }
    }
    out
}

const STYLE: &str = "body{font:15px/1.45 system-ui,sans-serif;margin:2rem auto;max-width:960px;color:#222;padding:0 1rem}
h1{font-size:1.5rem}h2{font-size:1.2rem;margin-top:2.5rem;border-bottom:1px solid #ccc}
table{border-collapse:collapse;font-variant-numeric:tabular-nums;margin:.5rem 0}
td,th{padding:.2rem .7rem;border-bottom:1px solid #e4e4e4;text-align:left}td.v{text-align:right}
.err{color:#a40000}.note{color:#555;font-size:.9em}figure{margin:1rem 0}figcaption{font-weight:600}
svg{max-width:100%;height:auto}";

/// The report's own Content-Security-Policy: no script, no request, only its
/// inline style and inline SVG, wherever the file is opened.
const CSP: &str = "default-src 'none'; style-src 'unsafe-inline'; img-src data:; base-uri 'none'; form-action 'none'";

/// The HTML report of `report` with the figures of `runs`.
pub fn html_report(report: &Report, runs: &[&RunAnalysis]) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><meta http-equiv=\"Content-Security-Policy\" content=\"{CSP}\"><title>rlg-sfc report</title><style>{STYLE}</style></head><body>"
    );
    let _ = write!(
        h,
        "<h1>rlg-sfc report</h1><p class=\"note\">Scale-factor change analysis of constant-rate-biased RLG runs after Qin, Huang &amp; Wang (2007). Format {REPORT_FORMAT}. ΔSFC0 is relative to each run's mean output. Computed entirely on the user's machine.</p>"
    );
    if !report.errors.is_empty() {
        h.push_str("<h2>Files not analysed</h2><ul>");
        for e in &report.errors {
            let _ = write!(h, "<li class=\"err\">{}</li>", escape(&e.to_string()));
        }
        h.push_str("</ul>");
    }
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
        if let Ok(svg) = comparison_svg(runs, 900, 520, &Theme::light(1.0)) {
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
        for figure in Figure::ALL {
            if let Ok(svg) = figure_svg(figure, a, 900, 480, &Theme::light(1.0)) {
                let _ = write!(
                    h,
                    "<figure><figcaption>{}</figcaption>{svg}</figure>",
                    escape(figure.title())
                );
            }
        }
    }
    h.push_str("</body></html>\n");
    h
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
