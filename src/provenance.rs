//! What makes an export a test record: the software and its version, when
//! the record was made (UTC, RFC 3339), the settings, optional gyro serial
//! number and operator, and each input file's name, size and SHA-256 of the
//! bytes as read. The shell (command line or page) builds the
//! [`Provenance`] and passes it in, so the date is injected and the rest of
//! the report stays deterministic.

use crate::settings::Settings;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// The software that writes the records.
pub const SOFTWARE: &str = "rlg-sfc";

/// Its version (Cargo.toml).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// One input file as read: its name, size and SHA-256 (lower-case hex).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputFile {
    pub name: String,
    pub size_bytes: u64,
    pub sha256: String,
}

impl InputFile {
    /// The record of a file read whole.
    pub fn of(name: &str, bytes: &[u8]) -> InputFile {
        let mut h = InputHasher::default();
        h.update(bytes);
        h.finish(name)
    }

    /// The record of a file of `size_bytes` hashed elsewhere (the page's
    /// WebCrypto), from its SHA-256 as 64 hex digits of either case, in
    /// the lower case of [`InputHasher::finish`]; `None` for anything else.
    pub fn with_sha256(name: &str, size_bytes: u64, sha256_hex: &str) -> Option<InputFile> {
        let sha256 = sha256_hex.trim().to_ascii_lowercase();
        (sha256.len() == 64 && sha256.bytes().all(|b| b.is_ascii_hexdigit())).then(|| InputFile {
            name: name.to_string(),
            size_bytes,
            sha256,
        })
    }
}

/// SHA-256 and size of a file that arrives in chunks.
#[derive(Debug, Clone, Default)]
pub struct InputHasher {
    hasher: Sha256,
    size_bytes: u64,
}

impl InputHasher {
    pub fn update(&mut self, chunk: &[u8]) {
        self.hasher.update(chunk);
        self.size_bytes += chunk.len() as u64;
    }

    pub fn finish(self, name: &str) -> InputFile {
        let digest = self.hasher.finalize();
        let mut sha256 = String::with_capacity(64);
        for b in digest {
            use std::fmt::Write as _;
            let _ = write!(sha256, "{b:02x}");
        }
        InputFile {
            name: name.to_string(),
            size_bytes: self.size_bytes,
            sha256,
        }
    }
}

/// The settings of the analysis, as the user gave them (each run's report
/// also says which K_n it used and where that came from).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SettingsRecord {
    /// The K_n setting (pulse/arcsec); null when each file's `# kn = …`
    /// comment line is used.
    pub kn_pulse_per_arcsec: Option<f64>,
    /// "setting" (the `--kn` flag or the page's K_n field) or "file" (each
    /// file's comment line).
    pub kn_source: &'static str,
    pub theta_deg: f64,
    /// "paper" or "ml".
    pub estimator: &'static str,
    /// The latitude setting (deg), when given (else each file's
    /// `# latitude = …` line, if any).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latitude_deg: Option<f64>,
    /// The lock-in threshold (deg/h), when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lock_in_deg_h: Option<f64>,
}

impl From<&Settings> for SettingsRecord {
    fn from(s: &Settings) -> Self {
        SettingsRecord {
            kn_pulse_per_arcsec: s.kn_pulse_per_arcsec,
            kn_source: if s.kn_pulse_per_arcsec.is_some() {
                "setting"
            } else {
                "file"
            },
            theta_deg: s.theta_deg,
            estimator: s.estimator.name(),
            latitude_deg: s.latitude_deg,
            lock_in_deg_h: s.lock_in_deg_h,
        }
    }
}

/// The header of every record (JSON report, HTML report, PNG figure).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    pub software: &'static str,
    pub version: &'static str,
    /// When the record was made, UTC, RFC 3339 (`2024-05-01T12:00:00Z`).
    pub created_utc: String,
    pub settings: SettingsRecord,
    pub gyro_serial: Option<String>,
    pub operator: Option<String>,
    /// Every input file read, in load order (failed files too).
    pub inputs: Vec<InputFile>,
}

impl Provenance {
    pub fn new(created_utc: String, settings: &Settings, inputs: Vec<InputFile>) -> Provenance {
        Provenance {
            software: SOFTWARE,
            version: VERSION,
            created_utc,
            settings: settings.into(),
            gyro_serial: None,
            operator: None,
            inputs,
        }
    }

    /// With the optional gyro serial number and operator (blank is none).
    pub fn with_record(mut self, gyro_serial: Option<&str>, operator: Option<&str>) -> Provenance {
        let clean = |s: Option<&str>| {
            s.map(str::trim)
                .filter(|s| !s.is_empty())
                .map(str::to_string)
        };
        self.gyro_serial = clean(gyro_serial);
        self.operator = clean(operator);
        self
    }
}

/// The provenance a saved model carries: who wrote it, when, from which
/// file (optional in the model file, so files saved before it still load).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelProvenance {
    pub software: String,
    pub version: String,
    pub created_utc: String,
    /// The file the model was fitted on, when it was read from a file.
    #[serde(default)]
    pub source: Option<InputFile>,
    #[serde(default)]
    pub gyro_serial: Option<String>,
    #[serde(default)]
    pub operator: Option<String>,
}

impl ModelProvenance {
    pub fn of(p: &Provenance, source: Option<InputFile>) -> ModelProvenance {
        ModelProvenance {
            software: p.software.to_string(),
            version: p.version.to_string(),
            created_utc: p.created_utc.clone(),
            source,
            gyro_serial: p.gyro_serial.clone(),
            operator: p.operator.clone(),
        }
    }
}

/// `unix_ms` (milliseconds since 1970-01-01T00:00:00Z) as RFC 3339 UTC,
/// to the second: `2024-05-01T12:00:00Z`.
pub fn rfc3339_utc(unix_ms: i64) -> String {
    let secs = unix_ms.div_euclid(1000);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since the epoch (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Now, as RFC 3339 UTC. Natively `SOURCE_DATE_EPOCH` (seconds), when set,
/// replaces the clock, for reproducible records; in the page, the
/// browser's clock.
pub fn now_utc() -> String {
    #[cfg(target_arch = "wasm32")]
    {
        rfc3339_utc(js_sys::Date::now() as i64)
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        // 0 … 253402300799: 1970-01-01 to 9999-12-31, the years RFC 3339
        // can write; another value is not a time and the clock is used.
        if let Some(secs) = std::env::var("SOURCE_DATE_EPOCH")
            .ok()
            .and_then(|s| s.trim().parse::<i64>().ok())
            .filter(|s| (0..=253_402_300_799).contains(s))
        {
            return rfc3339_utc(secs * 1000);
        }
        let ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_millis() as i64)
            .unwrap_or(0);
        rfc3339_utc(ms)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates() {
        assert_eq!(rfc3339_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339_utc(951_782_400_000), "2000-02-29T00:00:00Z");
        assert_eq!(rfc3339_utc(1_714_564_800_999), "2024-05-01T12:00:00Z");
        assert_eq!(rfc3339_utc(-1000), "1969-12-31T23:59:59Z");
    }

    #[test]
    fn a_digest_from_elsewhere_is_the_record_of_the_bytes() {
        let bytes = b"period_s,count\n1.48,2778971\n";
        let here = InputFile::of("run.csv", bytes);
        let upper = here.sha256.to_uppercase();
        let given = InputFile::with_sha256("run.csv", bytes.len() as u64, &upper);
        assert_eq!(given.as_ref(), Some(&here));
        for bad in ["", "00", &"g".repeat(64), &format!("{upper}0"), &upper[1..]] {
            assert_eq!(InputFile::with_sha256("run.csv", 1, bad), None, "{bad:?}");
        }
    }

    #[test]
    fn sha256_of_known_text() {
        let f = InputFile::of("abc", b"abc");
        assert_eq!(
            f.sha256,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(f.size_bytes, 3);
        let mut h = InputHasher::default();
        h.update(b"a");
        h.update(b"bc");
        assert_eq!(h.finish("abc"), f);
    }
}
