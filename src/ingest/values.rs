//! Numbers with a unit in a comment line's or a manifest's value:
//! `# latitude = 33.86 S`, `# soak = 140 °F`, `# rate_deg_s = 3.49 rad/s`.
//! A value is read with its unit or refused, never cut to its first number.

use super::{unit_to_deg_per_h, TemperatureUnit};

/// The leading number of `text` and the rest, trimmed: `"33.86 S"` →
/// (33.86, `"S"`); `None` when `text` does not start with a number.
pub(crate) fn leading_number(text: &str) -> Option<(f64, &str)> {
    let text = text.trim();
    let bytes = text.as_bytes();
    let mut end = 0;
    if matches!(bytes.first(), Some(b'+' | b'-')) {
        end = 1;
    }
    let digits_from = end;
    while end < bytes.len() && (bytes[end].is_ascii_digit() || bytes[end] == b'.') {
        end += 1;
    }
    if end == digits_from {
        // `inf`, `nan`: read whole, so that they are refused as numbers.
        return text.parse::<f64>().ok().map(|v| (v, ""));
    }
    if end < bytes.len() && matches!(bytes[end], b'e' | b'E') {
        let mut e = end + 1;
        if e < bytes.len() && matches!(bytes[e], b'+' | b'-') {
            e += 1;
        }
        let from = e;
        while e < bytes.len() && bytes[e].is_ascii_digit() {
            e += 1;
        }
        if e > from {
            end = e;
        }
    }
    let value = text[..end].parse::<f64>().ok()?;
    Some((value, text[end..].trim()))
}

/// K_n in pulse/arcsec from a value (`2.1442501069`, `2.1442501069
/// pulse/arcsec`, `7719.3 pulse/deg`) and the unit its key gives (`kn
/// (pulse/arcsec)`), the value's unit first.
pub(crate) fn kn_pulse_per_arcsec(value: &str, key_unit: &str) -> Option<f64> {
    let (v, unit) = leading_number(value)?;
    let unit = if unit.is_empty() { key_unit } else { unit };
    let unit = unit
        .to_lowercase()
        .replace([' ', '_'], "")
        .replace("pulses", "pulse");
    let per_arcsec = match unit.as_str() {
        "" | "pulse/arcsec" | "p/arcsec" | "/arcsec" | "pulse/″" | "pulse/\"" | "pulse/as" => 1.0,
        "pulse/deg" | "p/deg" | "/deg" | "pulse/°" => 1.0 / 3600.0,
        "pulse/rad" | "p/rad" | "/rad" => std::f64::consts::PI / (180.0 * 3600.0),
        _ => return None,
    };
    Some(v * per_arcsec)
}

/// What a K_n line may hold, for messages.
pub(crate) const KN_FORMS: &str = "a positive K_n in pulse/arcsec, e.g. \"# kn = 2.1442501069\" (or with its unit: \"2.1442501069 pulse/arcsec\", \"7719.3 pulse/deg\")";

/// What a latitude line may hold, for messages.
pub(crate) const LATITUDE_FORMS: &str = "the test site's latitude in degrees from −90 to 90, e.g. \"# latitude = 28.2\" (north positive: \"28.2 N\", \"-33.86\", \"33.86 S\", \"33.86°S\", \"33°51.6' S\", \"33 51.6 S\" in degrees and minutes, \"0.4916 rad\")";

/// What a soak temperature may hold, for messages.
pub(crate) const SOAK_FORMS: &str = "the soak temperature in °C between −273.15 and 1000, e.g. \"# soak_c = 60\" (or with its unit: \"60 °C\", \"140 °F\", \"333.15 K\")";

/// What a turntable rate may hold, for messages.
pub(crate) const RATE_FORMS: &str = "the turntable rate in deg/s, a number above 0, e.g. \"# rate_deg_s = 200\" (or with its unit: \"200 deg/s\", \"3.4907 rad/s\", \"33.333 rpm\")";

/// A latitude in degrees, north positive: `28.2`, `-33.86`, `33.86 S`,
/// `33.86°S`, `S 33.86`, `33.86 deg S`, `33°51.6' S`, `33°51'36" S`,
/// `33 51.6` (degrees and minutes), `0.4916 rad`. `key_unit` is the unit
/// the key gives (`latitude (rad)`; empty or `deg` for degrees). `None`
/// for anything else (a hemisphere with a negative number, E or W, a
/// unit that is not an angle's, minutes of 60 or more, text).
pub(crate) fn latitude_deg(value: &str, key_unit: &str) -> Option<f64> {
    let mut text = value.trim();
    // The hemisphere, after the number or before it, as a word of its own
    // (not the `s` of `rad/s`).
    let mut south = None;
    for (word, is_south) in [("north", false), ("south", true), ("n", false), ("s", true)] {
        let n = word.len();
        let lower = text.to_lowercase();
        if lower.len() > n && lower.is_char_boundary(lower.len() - n) && lower.ends_with(word) {
            let before = lower[..lower.len() - n].chars().next_back();
            if before.is_some_and(|c| !c.is_alphabetic() && c != '/') {
                south = Some(is_south);
                text = text[..text.len() - n].trim_end();
                break;
            }
        }
        if lower.len() > n && lower.starts_with(word) {
            let after = lower[n..].chars().next();
            if after.is_some_and(|c| !c.is_alphabetic()) {
                south = Some(is_south);
                text = text[n..].trim_start();
                break;
            }
        }
    }
    let angle = angle_deg(text, key_unit)?;
    let latitude = match south {
        Some(_) if angle < 0.0 || text.starts_with(['-', '+']) => return None,
        Some(true) => -angle,
        _ => angle,
    };
    (latitude.is_finite() && latitude.abs() <= 90.0).then_some(latitude)
}

/// An angle in degrees: `28.2`, `28.2°`, `28.2 deg`, `28°10.5'`,
/// `28°10'30"`, `28 10` (degrees and minutes), `0.4916 rad`.
fn angle_deg(text: &str, key_unit: &str) -> Option<f64> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        None,
        Deg,
        Min,
        Sec,
        Rad,
    }
    let mut parts: Vec<(f64, &str, Mark)> = Vec::new();
    let mut rest = text.trim();
    while !rest.is_empty() {
        let (v, after) = leading_number(rest)?;
        let written = &rest[..rest.len() - after.len()];
        let (mark, after) = [
            ("degrees", Mark::Deg),
            ("degree", Mark::Deg),
            ("deg", Mark::Deg),
            ("°", Mark::Deg),
            ("rad", Mark::Rad),
            ("′", Mark::Min),
            ("'", Mark::Min),
            ("min", Mark::Min),
            ("″", Mark::Sec),
            ("\"", Mark::Sec),
            ("''", Mark::Sec),
            ("sec", Mark::Sec),
        ]
        .iter()
        .find_map(|(m, mark)| {
            let lower = after.to_lowercase();
            lower
                .starts_with(m)
                .then(|| (*mark, after[m.len()..].trim_start()))
        })
        .unwrap_or((Mark::None, after));
        if mark == Mark::None
            && !after.is_empty()
            && !after.starts_with(|c: char| c.is_ascii_digit())
        {
            return None;
        }
        parts.push((v, written, mark));
        rest = after.trim_start();
    }
    let key_rad = match key_unit.trim().to_lowercase().as_str() {
        "" | "deg" | "°" | "degrees" | "degree" => false,
        "rad" | "radians" => true,
        _ => return None,
    };
    match parts[..] {
        [(v, _, Mark::Rad)] => Some(v.to_degrees()),
        [(v, _, Mark::None)] if key_rad => Some(v.to_degrees()),
        [(v, _, Mark::None | Mark::Deg)] => Some(v),
        _ if key_rad => None,
        // Degrees and minutes (and seconds): whole degrees, minutes and
        // seconds below 60, in order.
        _ => {
            let order = [Mark::Deg, Mark::Min, Mark::Sec];
            if parts.is_empty() || parts.len() > 3 {
                return None;
            }
            let mut total = 0.0;
            for (i, (v, written, mark)) in parts.iter().enumerate() {
                if *mark != Mark::None && *mark != order[i] {
                    return None;
                }
                let last = i + 1 == parts.len();
                let whole = !written.contains(['.', 'e', 'E']);
                if i > 0 && (written.starts_with(['-', '+']) || *v >= 60.0) {
                    return None;
                }
                if !last && !whole {
                    return None;
                }
                total += v.abs() / 60f64.powi(i as i32);
            }
            Some(if parts[0].1.starts_with('-') {
                -total
            } else {
                total
            })
        }
    }
}

/// A temperature in °C from a value (`60`, `60 °C`, `140 °F`, `140F`,
/// `333.15 K`); no unit is °C.
pub(crate) fn temperature_c(value: &str) -> Option<f64> {
    let (v, unit) = leading_number(value)?;
    let unit = TemperatureUnit::of(unit)?;
    Some(unit.to_celsius(v))
}

/// A turntable rate in deg/s from a value (`200`, `200 deg/s`,
/// `3.4907 rad/s`, `33.333 rpm`, `12000 deg/min`); no unit is deg/s.
pub(crate) fn rate_deg_s(value: &str) -> Option<f64> {
    let (v, unit) = leading_number(value)?;
    let unit = unit.to_lowercase().replace(' ', "");
    let per = match unit.as_str() {
        "" => 1.0,
        "rpm" | "rev/min" | "r/min" => 6.0,
        "rev/s" | "rps" | "hz" => 360.0,
        u => unit_to_deg_per_h(u).filter(|_| !u.is_empty())? / 3600.0,
    };
    Some(v * per)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-9)
    }

    #[test]
    fn latitudes_are_read_with_their_hemisphere_and_unit() {
        // 33°51.6′ = 33 + 51.6/60 = 33.86; 28°10′ = 28 + 10/60 = 28.1666…;
        // 0.4916 rad = 0.4916 · 180/π = 28.1666…°; 33°51′36″ = 33.86.
        for (text, want) in [
            ("28.2", 28.2),
            ("-33.86", -33.86),
            ("33.86 S", -33.86),
            ("33.86S", -33.86),
            ("33.86 s", -33.86),
            ("33.86°S", -33.86),
            ("33.86° S", -33.86),
            ("33.86 deg S", -33.86),
            ("33.86 degrees south", -33.86),
            ("S 33.86", -33.86),
            ("33.86 N", 33.86),
            ("28.2 deg N", 28.2),
            ("33°51.6' S", -33.86),
            ("33°51.6′S", -33.86),
            ("33°51'36\" S", -33.86),
            ("33 51.6 S", -33.86),
            ("28 10", 28.0 + 10.0 / 60.0),
            ("28°10'", 28.0 + 10.0 / 60.0),
            ("-28 10", -(28.0 + 10.0 / 60.0)),
            ("0.4916 rad", 0.4916 * 180.0 / std::f64::consts::PI),
        ] {
            assert!(
                close(latitude_deg(text, ""), want),
                "{text}: {:?}",
                latitude_deg(text, "")
            );
        }
        // 0.4916 · 57.29578 = 28.1666°
        assert!(close(
            latitude_deg("0.4916", "rad"),
            0.4916 * 180.0 / std::f64::consts::PI
        ));
        assert!((latitude_deg("0.4916", "rad").unwrap() - 28.1666).abs() < 1e-4);
        for bad in [
            "33.86 E",
            "33.86 W",
            "-33.86 S",
            "28 70",
            "28.5 10",
            "33.86 foo",
            "95",
            "1.7 rad",
            "0.5 mrad",
            "N",
            "",
            "33.86 S S",
            "nan",
        ] {
            assert_eq!(latitude_deg(bad, ""), None, "{bad}");
        }
        assert_eq!(latitude_deg("28.2", "mrad"), None);
    }

    #[test]
    fn temperatures_and_rates_are_read_with_their_unit() {
        // (140 − 32)·5/9 = 60; 333.15 − 273.15 = 60.
        for (text, want) in [
            ("60", 60.0),
            ("60 °C", 60.0),
            ("60°C", 60.0),
            ("60 C", 60.0),
            ("60 degC", 60.0),
            ("140 °F", 60.0),
            ("140F", 60.0),
            ("333.15 K", 60.0),
            ("-40 °F", -40.0),
        ] {
            assert!(close(temperature_c(text), want), "{text}");
        }
        for bad in ["60 mV", "60 °R", "sixty", "60 C C"] {
            assert_eq!(temperature_c(bad), None, "{bad}");
        }
        // 3.4906585 rad/s · 180/π = 200.0000 deg/s; 33.3333 rpm · 6 = 200;
        // 12000 deg/min / 60 = 200; 720000 deg/h / 3600 = 200.
        for (text, want) in [
            ("200", 200.0),
            ("200 deg/s", 200.0),
            ("200 °/s", 200.0),
            ("12000 deg/min", 200.0),
            ("720000 deg/h", 200.0),
            ("100 rpm", 600.0),
        ] {
            assert!(close(rate_deg_s(text), want), "{text}");
        }
        assert!(close(
            rate_deg_s("3.490658503988659 rad/s"),
            3.490_658_503_988_659 * 180.0 / std::f64::consts::PI
        ));
        for bad in ["200 foo", "200 deg", "fast"] {
            assert_eq!(rate_deg_s(bad), None, "{bad}");
        }
        assert!(close(kn_pulse_per_arcsec("2.5 pulse/arcsec", ""), 2.5));
        assert!(close(kn_pulse_per_arcsec("9000 pulses/deg", ""), 2.5));
        assert!(close(kn_pulse_per_arcsec("2.5", "pulse/arcsec"), 2.5));
        assert_eq!(kn_pulse_per_arcsec("2.5 nominal", ""), None);
        assert_eq!(leading_number(" 2.5e3 x"), Some((2500.0, "x")));
    }
}
