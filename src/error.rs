//! The one error type of rlg-sfc: everything a user needs to fix the input.

use serde::Serialize;
use std::fmt;

/// What kind of problem an [`Error`] is: for programs and tests to match on,
/// while the message (`expected`) is for people and may be reworded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorKind {
    /// The file could not be read, or an output not written.
    Io,
    /// Larger than rlg-sfc reads: the file, a line, or its columns.
    TooLarge,
    /// Empty, or no data rows.
    Empty,
    /// Not text: binary data.
    NotText,
    /// Not CSV as rlg-sfc reads it: an unreadable record, a ragged row.
    Syntax,
    /// Which columns hold what cannot be decided, or a column mapping does
    /// not fit the file.
    Columns,
    /// A value that is not a usable number: not numeric, not finite, out of
    /// range (a negative period, time going back).
    Value,
    /// Plausible numbers in the wrong unit (milliseconds in a seconds column).
    Units,
    /// A setting the analysis needs (K_n, θ) is missing or cannot be used.
    Settings,
    /// Too few revolutions for the analysis.
    TooFew,
    /// The run carries no information on the scale factor (a flat or
    /// non-finite angle-time curve).
    NoInformation,
    /// The defect screening refused the run (too many defects, a rate
    /// change, a counter restart).
    Defects,
    /// A saved model file that cannot be used.
    Model,
    /// Not analysed yet (the page's session, while a run is being read).
    Pending,
    /// rlg-sfc itself failed on this file (a trap of the page's engine, which
    /// restarted without it): a bug to report, not a problem of the file.
    Internal,
    /// The same bytes as a file already loaded (compared by SHA-256).
    Duplicate,
}

/// A rejected input or an analysis that cannot proceed.
///
/// Every field that is known is filled: the file, the 1-based line of the
/// file, the column (by header name or number), the offending value and what
/// was expected instead. `Display` renders it as one readable sentence, e.g.
///
/// ```text
/// run7.csv, line 58, column "period_s": found "-1.48"; expected a positive period in seconds
/// ```
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Error {
    /// What kind of problem this is.
    pub kind: ErrorKind,
    /// File (run) name as the user gave it.
    pub file: String,
    /// 1-based line in the file, when the problem is on one line.
    pub line: Option<u64>,
    /// Column name (header) or `#k` for a 1-based column number.
    pub column: Option<String>,
    /// The offending text, as found.
    pub value: Option<String>,
    /// What was expected, or what to do.
    pub expected: String,
}

impl Error {
    /// An error about the file as a whole.
    pub fn file(kind: ErrorKind, file: &str, expected: impl Into<String>) -> Self {
        Error {
            kind,
            file: file.to_string(),
            line: None,
            column: None,
            value: None,
            expected: expected.into(),
        }
    }

    /// A file with the same bytes (`sha256`, hex) as `other`, already in
    /// `held_in` ("the campaign", …): `not_what` says what is not done
    /// twice ("analysed", "counted").
    pub fn duplicate(file: &str, other: &str, sha256: &str, held_in: &str, not_what: &str) -> Self {
        Error::file(
            ErrorKind::Duplicate,
            file,
            format!(
                "the same bytes as {other} (SHA-256 {}…), which is already {held_in}; not {not_what} twice",
                &sha256[..sha256.len().min(12)]
            ),
        )
    }

    /// An error about one line of the file.
    pub fn at_line(kind: ErrorKind, file: &str, line: u64, expected: impl Into<String>) -> Self {
        Error {
            line: Some(line),
            ..Error::file(kind, file, expected)
        }
    }

    /// An error about one value of one line.
    pub fn at_value(
        kind: ErrorKind,
        file: &str,
        line: u64,
        column: &str,
        value: &str,
        expected: impl Into<String>,
    ) -> Self {
        Error {
            kind,
            file: file.to_string(),
            line: Some(line),
            column: Some(column.to_string()),
            value: Some(shorten(value)),
            expected: expected.into(),
        }
    }
}

/// [`shorten`] for other text quoted in messages (names, tags from files).
pub fn shorten_text(value: &str) -> String {
    shorten(value)
}

/// Keeps messages readable when a "value" is a megabyte of binary garbage.
fn shorten(value: &str) -> String {
    const MAX_CHARS: usize = 60;
    if value.chars().count() <= MAX_CHARS {
        value.to_string()
    } else {
        let head: String = value.chars().take(MAX_CHARS).collect();
        format!("{head}…")
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Names and texts from files with their control characters
        // escaped, as the value is by `{:?}`: a message is one line.
        use crate::format::shown;
        write!(f, "{}", shown(&self.file))?;
        if let Some(line) = self.line {
            write!(f, ", line {line}")?;
        }
        if let Some(column) = &self.column {
            write!(f, ", column \"{}\"", shown(column))?;
        }
        match &self.value {
            Some(value) => write!(f, ": found {value:?}; expected {}", shown(&self.expected)),
            None => write!(f, ": {}", shown(&self.expected)),
        }
    }
}

impl std::error::Error for Error {}

/// Result with the rlg-sfc [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
