//! Numbers for people: the one formatter of rlg-sfc's messages, tables and
//! figures. The JSON report carries full-precision numbers; this module is
//! only for text.
//!
//! One rule everywhere: `digits` significant digits in plain notation for
//! magnitudes 1e-4 ≤ |v| < 1e13, in exponent notation outside (so that 1e300
//! never prints with 300 digits, and a time stamp of 1.7e9 s still reads as
//! one).

/// Magnitudes (powers of ten) printed in plain notation.
const PLAIN_MAGNITUDES: std::ops::RangeInclusive<i32> = -4..=12;

/// `value` with `digits` significant digits (α to 4 digits, not 17).
/// Whole numbers larger than `digits` digits keep all their integer digits.
pub fn sig(value: f64, digits: usize) -> String {
    if !value.is_finite() {
        return format!("{value}");
    }
    if value == 0.0 {
        return "0".to_string();
    }
    let magnitude = value.abs().log10().floor() as i32;
    if !PLAIN_MAGNITUDES.contains(&magnitude) {
        return format!("{:.*e}", digits.saturating_sub(1), value);
    }
    let decimals = (digits as i32 - 1 - magnitude).max(0) as usize;
    format!("{value:.decimals$}")
}

/// A time or period in seconds to the microsecond (the resolution of the
/// files' time stamps), or [`sig`] for absurd magnitudes (below a
/// millisecond, where six decimals would hide the value, or above 1e9 s).
pub fn seconds(value_s: f64) -> String {
    if value_s.is_finite() && value_s.abs() < 1e9 && (value_s == 0.0 || value_s.abs() >= 1e-3) {
        format!("{value_s:.6}")
    } else {
        sig(value_s, 7)
    }
}

/// A value with its standard uncertainty, both rounded to the uncertainty:
/// σ to two significant digits and the value to the same decimal place, in
/// one notation (plain, or one exponent for both outside [`sig`]'s plain
/// range). Returns (value, σ, decimals); `decimals` formats other numbers of
/// the same quantity (an interval's ends) with [`fixed`]. Without a usable
/// σ the value gets `fallback_digits` significant digits and σ is empty.
pub fn with_uncertainty(
    value: f64,
    sigma: f64,
    fallback_digits: usize,
) -> (String, String, Decimals) {
    if !(value.is_finite() && sigma.is_finite() && sigma > 0.0) {
        return (
            sig(value, fallback_digits),
            String::new(),
            Decimals::Sig(fallback_digits),
        );
    }
    let sigma_magnitude = sigma.log10().floor() as i32;
    let top = value.abs().max(sigma).log10().floor() as i32;
    // Plain while σ needs at most 8 decimals (0.000467 ± 0.000067, not
    // 4.67e-4 beside 0.00050; 0.000001 ± 0.000022 in a column of such).
    let decimals = if top <= *PLAIN_MAGNITUDES.end() && 1 - sigma_magnitude <= 8 {
        if sigma_magnitude >= 2 {
            // σ of 767 s is "770", not three digits: whole tens (or hundreds…).
            Decimals::Tens((sigma_magnitude - 1) as u32)
        } else {
            Decimals::Plain((1 - sigma_magnitude).max(0) as usize)
        }
    } else {
        Decimals::Exponent {
            exponent: top,
            mantissa: (1 + top - sigma_magnitude).max(1) as usize,
        }
    };
    (fixed(value, decimals), fixed(sigma, decimals), decimals)
}

/// How [`with_uncertainty`] rounded a quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decimals {
    /// Plain notation with this many decimals.
    Plain(usize),
    /// Plain notation rounded to a multiple of 10^k (k ≥ 1), no decimals.
    Tens(u32),
    /// `m.mmme±x` with this exponent and this many mantissa decimals.
    Exponent { exponent: i32, mantissa: usize },
    /// No uncertainty: [`sig`] with this many significant digits.
    Sig(usize),
}

/// `value` rounded as [`with_uncertainty`] rounded its quantity.
pub fn fixed(value: f64, decimals: Decimals) -> String {
    if value.is_infinite() {
        // The open end of an interval.
        return if value > 0.0 { "∞" } else { "−∞" }.to_string();
    }
    if !value.is_finite() {
        return format!("{value}");
    }
    // A number far above the quantity's own magnitude (the end of an
    // interval that reaches the end of a search range, 6.9e27 1/s) in
    // [`sig`]'s notation, not as 28 digits.
    let magnitude = if value == 0.0 {
        i32::MIN
    } else {
        value.abs().log10().floor() as i32
    };
    match decimals {
        Decimals::Plain(_) | Decimals::Tens(_) if magnitude > *PLAIN_MAGNITUDES.end() => {
            return sig(value, 4)
        }
        Decimals::Exponent { exponent, .. } if magnitude > exponent.saturating_add(2) => {
            return sig(value, 4)
        }
        _ => {}
    }
    let text = match decimals {
        Decimals::Plain(d) => format!("{value:.d$}"),
        Decimals::Tens(k) => {
            let step = 10f64.powi(k as i32);
            format!("{:.0}", (value / step).round() * step)
        }
        Decimals::Exponent { exponent, mantissa } => {
            format!("{:.*}e{exponent}", mantissa, value / 10f64.powi(exponent))
        }
        Decimals::Sig(d) => return sig(value, d),
    };
    // "-0.00" reads as a sign that is not there.
    match text.strip_prefix('-') {
        Some(rest)
            if !rest
                .split('e')
                .next()
                .unwrap_or("")
                .contains(|c: char| ('1'..='9').contains(&c)) =>
        {
            rest.to_string()
        }
        _ => text,
    }
}

/// A noise coefficient of the Allan fit to 3 significant digits, or "not
/// resolved" where the fit put it at zero (the curve does not show it).
pub fn noise_coefficient(value: f64) -> String {
    if value == 0.0 {
        "not resolved".to_string()
    } else {
        sig(value, 3)
    }
}

/// A pulse count as read: whole counts without a decimal point.
pub fn count(value: f64) -> String {
    if value.fract() == 0.0 && value.abs() < 1e15 {
        format!("{value:.0}")
    } else if value.is_finite() && value.fract() == 0.0 {
        format!("{value:e}")
    } else {
        format!("{value}")
    }
}

/// [`sig`] with 4 digits and an explicit sign ("+0.5", "−" as '-').
pub fn signed(value: f64) -> String {
    let s = sig(value, 4);
    if value >= 0.0 {
        format!("+{s}")
    } else {
        s
    }
}

/// A number as given (the shortest text that reads back to it), with an
/// exponent outside 1e-4 ≤ |v| < 1e9 instead of hundreds of digits: for
/// numbers a user typed, such as K_n.
pub fn given(value: f64) -> String {
    if value == 0.0 || !value.is_finite() || (1e-4..1e9).contains(&value.abs()) {
        format!("{value}")
    } else {
        format!("{value:e}")
    }
}

/// Whether `text` is a plain decimal number (`-0.5`, `+1e3`, `2.5e-7`):
/// a spreadsheet reads it as that number, not as a formula.
fn plain_number(text: &str) -> bool {
    let b = text.as_bytes();
    let mut i = usize::from(matches!(b.first(), Some(b'+' | b'-')));
    let digits = |i: &mut usize| {
        let start = *i;
        while *i < b.len() && b[*i].is_ascii_digit() {
            *i += 1;
        }
        *i - start
    };
    let mut mantissa = digits(&mut i);
    if b.get(i) == Some(&b'.') {
        i += 1;
        mantissa += digits(&mut i);
    }
    if mantissa == 0 {
        return false;
    }
    if matches!(b.get(i), Some(b'e' | b'E')) {
        i += 1;
        if matches!(b.get(i), Some(b'+' | b'-')) {
            i += 1;
        }
        if digits(&mut i) == 0 {
            return false;
        }
    }
    i == b.len()
}

/// Whether a spreadsheet opening a CSV file would evaluate the cell
/// `text` (OWASP's CSV injection): it begins with a tab, CR or LF, or —
/// after spaces and a quote opening a field — with `=`, `+`, `-` or `@`
/// (or their full-width forms), unless it is a plain number.
fn formula_like(text: &str) -> bool {
    if text.starts_with(['\t', '\r', '\n']) {
        return true;
    }
    let rest = text.trim_start_matches([' ', '"']);
    rest.starts_with([
        '=', '+', '-', '@', '\u{ff1d}', '\u{ff0b}', '\u{ff0d}', '\u{ff20}',
    ]) && !plain_number(rest.trim_end())
}

/// One text cell of a CSV file rlg-sfc writes (a serial, an operator, a
/// file name, a note): a cell a spreadsheet would take for a formula
/// (`=HYPERLINK(…)`, `@SUM(…)`, `+…`, `-…`, a leading tab or CR) gets a
/// `'` before it and is quoted, as OWASP advises, and a cell holding a
/// delimiter (`,`, `;`, a tab), a quote or a line break is quoted (`"`
/// doubled). Numbers are written as numbers, never through this: `-0.5`
/// stays `-0.5` (a text that is a plain number is also left as it is).
pub fn csv_text_cell(text: &str) -> std::borrow::Cow<'_, str> {
    let guard = formula_like(text);
    if guard || text.contains([',', '"', ';', '\t', '\n', '\r']) {
        let quoted = text.replace('"', "\"\"");
        std::borrow::Cow::Owned(format!("\"{}{quoted}\"", if guard { "'" } else { "" }))
    } else {
        std::borrow::Cow::Borrowed(text)
    }
}

/// A comment line (`# file: run.csv`) of a CSV file rlg-sfc writes, kept
/// one line a `#`-comment reader skips: each part a spreadsheet would split
/// it into (at `,`, `;` or a tab) that it would take for a formula gets a
/// `'` before it, as in [`csv_text_cell`]; line breaks become spaces.
pub fn csv_comment_line(line: &str) -> String {
    let line = line.replace(['\r', '\n'], " ");
    let mut out = String::with_capacity(line.len() + 2);
    let mut start = 0;
    for (end, _) in line
        .match_indices([',', ';', '\t'])
        .chain([(line.len(), "")])
    {
        let part = &line[start..end];
        if start > 0 && formula_like(part) {
            out.push('\'');
        }
        out.push_str(part);
        if end < line.len() {
            out.push_str(&line[end..end + 1]);
        }
        start = end + 1;
    }
    out
}

/// A test statistic: one decimal, or [`sig`] with 3 digits when huge.
pub fn statistic(z: f64) -> String {
    if z.abs() < 1e6 {
        format!("{z:.1}")
    } else {
        sig(z, 3)
    }
}

/// Whether [`shown`] escapes `c`: a control character, or an invisible
/// bidirectional or zero-width mark.
pub fn hidden(c: char) -> bool {
    c.is_control()
        || matches!(c, '\u{200b}'..='\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2060}'..='\u{2069}' | '\u{feff}')
}

/// `c` as [`shown`] writes a character it escapes other than `\n`, `\r`,
/// `\t`: `\u{1b}`.
pub fn escaped(c: char) -> String {
    format!("\\u{{{:x}}}", c as u32)
}

/// Text from a file or the command line (a name, a serial, a comment's
/// value) as it may be shown on a terminal: control characters (C0, DEL,
/// C1: an escape sequence, a bell, a newline that would forge a line of the
/// report) and the invisible bidirectional and zero-width marks (that make
/// a line read other than it is) written as `\n`, `\r`, `\t` or
/// `\u{1b}` (as Rust writes them). Text without any of them is returned
/// as it is.
pub fn shown(text: &str) -> std::borrow::Cow<'_, str> {
    if !text.chars().any(hidden) {
        return std::borrow::Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        match c {
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if hidden(c) => out.push_str(&escaped(c)),
            c => out.push(c),
        }
    }
    std::borrow::Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits_in_plain_and_exponent_notation() {
        assert_eq!(sig(0.000_499_123, 4), "0.0004991");
        assert_eq!(sig(2083.33, 4), "2083");
        assert_eq!(sig(876_044.3, 5), "876044");
        assert_eq!(sig(1_734_567_890.0, 7), "1734567890");
        assert_eq!(sig(0.000_012_34, 3), "1.23e-5");
        assert_eq!(sig(1e300, 4), "1.000e300");
        assert_eq!(sig(-0.0, 4), "0");
        assert_eq!(sig(f64::NAN, 4), "NaN");
    }

    #[test]
    fn a_noise_coefficient_the_fit_put_at_zero_is_not_resolved() {
        assert_eq!(noise_coefficient(0.0), "not resolved");
        assert_eq!(noise_coefficient(0.012_34), "0.0123");
    }

    #[test]
    fn values_rounded_to_their_uncertainty() {
        assert_eq!(with_uncertainty(0.000_499_1, 0.000_12, 4).0, "0.00050");
        assert_eq!(with_uncertainty(0.000_499_1, 0.000_12, 4).1, "0.00012");
        assert_eq!(
            with_uncertainty(2083.33, 512.0, 4),
            ("2080".into(), "510".into(), Decimals::Tens(1))
        );
        assert_eq!(with_uncertainty(2379.4, 767.2, 4).1, "770");
        assert_eq!(with_uncertainty(123_456.0, 1595.0, 4).0, "123500");
        assert_eq!(with_uncertainty(-44.0, 1_169_744.0, 4).0, "0");
        assert_eq!(
            with_uncertainty(52.3, 99.4, 4),
            ("52".into(), "99".into(), Decimals::Plain(0))
        );
        assert_eq!(with_uncertainty(-0.1234, 0.0456, 3).0, "-0.123");
        assert_eq!(with_uncertainty(4.67e-4, 6.7e-5, 3).1, "0.000067");
        assert_eq!(with_uncertainty(1.0e-6, 2.2e-5, 3).0, "0.000001");
        assert_eq!(with_uncertainty(1.234e-6, 2.3e-8, 3).0, "1.234e-6");
        assert_eq!(with_uncertainty(1.234e-6, 2.3e-8, 3).1, "0.023e-6");
        assert_eq!(
            with_uncertainty(0.5, f64::NAN, 3),
            ("0.500".into(), String::new(), Decimals::Sig(3))
        );
        let (_, _, d) = with_uncertainty(-0.001, 0.5, 3);
        assert_eq!(fixed(-0.001, d), "0.00");
    }

    #[test]
    fn an_interval_end_far_beyond_its_quantity_keeps_to_a_few_digits() {
        // α = 3.4e-7 ± 0.00039 1/s with a profile interval reaching 6.9e27.
        let (_, _, d) = with_uncertainty(3.4e-7, 3.9e-4, 4);
        assert_eq!(d, Decimals::Plain(5));
        assert_eq!(fixed(6.856_25e27, d), "6.856e27");
        assert_eq!(fixed(1234.5, d), "1234.50000");
        let (_, _, d) = with_uncertainty(1.234e-6, 2.3e-8, 3);
        assert_eq!(fixed(4.786e35, d), "4.786e35");
        assert_eq!(fixed(1.3e-6, d), "1.300e-6");
        assert_eq!(fixed(f64::INFINITY, d), "∞");
    }

    #[test]
    fn csv_cells_a_spreadsheet_would_evaluate_are_quoted_text() {
        // OWASP's leading characters, each written by hand as expected.
        for (cell, written) in [
            (
                "=HYPERLINK(\"http://x\",\"y\")",
                "\"'=HYPERLINK(\"\"http://x\"\",\"\"y\"\")\"",
            ),
            ("@SUM(A1:A9)", "\"'@SUM(A1:A9)\""),
            ("+1+cmd|' /C calc'!A0", "\"'+1+cmd|' /C calc'!A0\""),
            ("-2+3", "\"'-2+3\""),
            ("\tcmd", "\"'\tcmd\""),
            ("\rcmd", "\"'\rcmd\""),
            ("  =1+1", "\"'  =1+1\""),
            ("\"=1+1", "\"'\"\"=1+1\""),
            ("\u{ff1d}1+1", "\"'\u{ff1d}1+1\""),
        ] {
            assert_eq!(csv_text_cell(cell), written, "{cell:?}");
        }
        // Plain numbers and ordinary text stay as they are; delimiters are
        // quoted.
        for cell in ["-0.5", "+1e3", "-2.5e-7", "RLG-07", "run 1.csv", "", "a=b"] {
            assert_eq!(csv_text_cell(cell), cell, "{cell:?}");
        }
        assert_eq!(csv_text_cell("a,b"), "\"a,b\"");
        assert_eq!(csv_text_cell("a; b"), "\"a; b\"");
        assert_eq!(csv_text_cell("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(csv_text_cell("-"), "\"'-\"");
        assert_eq!(csv_text_cell("-1e"), "\"'-1e\"");
    }

    #[test]
    fn a_csv_comment_line_splits_into_no_formula() {
        assert_eq!(csv_comment_line("# Source: run.csv"), "# Source: run.csv");
        assert_eq!(
            csv_comment_line("# Source: x,=HYPERLINK(\"u\"); @SUM(1)\t-1+2,-0.5"),
            "# Source: x,'=HYPERLINK(\"u\");' @SUM(1)\t'-1+2,-0.5"
        );
        assert_eq!(csv_comment_line("# Title: a\r\n=b"), "# Title: a  =b");
        assert_eq!(csv_comment_line("# a,\"=1\""), "# a,'\"=1\"");
    }

    #[test]
    fn seconds_counts_and_signs() {
        assert_eq!(seconds(1.48), "1.480000");
        assert_eq!(seconds(1e308), "1.000000e308");
        assert_eq!(count(2_778_971.0), "2778971");
        assert_eq!(count(2.5), "2.5");
        assert_eq!(count(1e300), "1e300");
        assert_eq!(signed(0.5), "+0.5000");
        assert_eq!(signed(-2.0), "-2.000");
    }

    #[test]
    fn control_characters_are_shown_escaped() {
        assert_eq!(shown("RLG-0042"), "RLG-0042");
        assert_eq!(shown("ΔSFC °C ±"), "ΔSFC °C ±");
        assert_eq!(shown("a\nGyro X"), "a\\nGyro X");
        assert_eq!(shown("\u{1b}[31mred\u{7}"), "\\u{1b}[31mred\\u{7}");
        assert_eq!(shown("x\r\ty\u{0}"), "x\\r\\ty\\u{0}");
        assert_eq!(shown("\u{9b}\u{7f}"), "\\u{9b}\\u{7f}");
        assert_eq!(shown("abc\u{202e}fed"), "abc\\u{202e}fed");
    }
}
