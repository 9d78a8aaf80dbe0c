//! The fast reader for plain numeric CSV: the files rlg-sfc sees nearly
//! always (an optional header, numbers, `#` comment lines, one delimiter, no
//! quotes), read line by line in one pass, in chunks, with no allocation per
//! row.
//!
//! It gives exactly the table the general reader (the `csv` crate, in
//! `parse_table`) gives for such a file, or gives up: on a quote, a lone
//! carriage return, a ragged or non-numeric row, a number it cannot prove
//! finite, a decimal comma, an invalid `# kn` line or a file with no data
//! rows, [`PlainTable::feed_line`] returns [`NotPlain`] and the caller reads
//! the file with the general reader, which also writes every error message.
//! Why a reader of its own: it parses several times faster than csv
//! records + `str::parse` (measured: bench/README.md, "What moved the
//! numbers").

use super::{
    decode_text, store_row, stored_columns, ColumnMapping, Delimiter, FileComments, RowLines, Table,
};

/// The file is not plain numeric CSV; read it with the general reader.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct NotPlain;

/// A table being read line by line.
pub(super) struct PlainTable {
    delimiter: Delimiter,
    headers: Option<Vec<String>>,
    columns: Vec<Vec<f64>>,
    /// Which columns are kept (see `stored_columns`); the others are read
    /// as numbers and dropped.
    stored: Vec<bool>,
    /// The column choices, for `stored`.
    mapping: ColumnMapping,
    lines: RowLines,
    /// Whether the columns have their room for the rows expected.
    reserved: bool,
    /// Rows expected (for the first reservation), from the file size.
    rows_hint: usize,
    /// The first `# kn = …` and `# latitude = …` values.
    comments: FileComments,
    /// Reused per row: the row's numbers.
    row: Vec<f64>,
    /// Reads the second part of a file: its first row is data, not a header.
    continuation: bool,
}

impl PlainTable {
    pub(super) fn new(
        delimiter: Delimiter,
        size_hint_bytes: usize,
        mapping: &ColumnMapping,
    ) -> PlainTable {
        PlainTable {
            delimiter,
            headers: None,
            columns: Vec::new(),
            stored: Vec::new(),
            mapping: mapping.clone(),
            lines: RowLines::new(),
            reserved: false,
            rows_hint: size_hint_bytes,
            comments: FileComments::default(),
            row: Vec::new(),
            continuation: false,
        }
    }

    /// A table for the rest of a file whose start another table reads
    /// (see [`PlainTable::append`]): it stores every column, the first
    /// table's header chooses.
    pub(super) fn continuation(delimiter: Delimiter, size_hint_bytes: usize) -> PlainTable {
        PlainTable {
            continuation: true,
            ..PlainTable::new(delimiter, size_hint_bytes, &ColumnMapping::default())
        }
    }

    /// Whether [`PlainTable::append`] of `rest` (if any) and then
    /// [`PlainTable::finish`] give a table.
    pub(super) fn takes(&self, rest: Option<&PlainTable>) -> bool {
        let rows = !self.lines.is_empty() || rest.is_some_and(|r| !r.lines.is_empty());
        let columns =
            rest.is_none_or(|r| r.columns.is_empty() || r.columns.len() == self.columns.len());
        rows && columns
    }

    /// Appends the rows of `rest`, the continuation that read the lines
    /// after this table's.
    pub(super) fn append(&mut self, rest: PlainTable) -> Result<(), NotPlain> {
        if rest.columns.is_empty() {
            // Only blank and comment lines.
        } else if self.columns.len() != rest.columns.len() {
            // Ragged, or no header nor data in the first part: general reader.
            return Err(NotPlain);
        } else {
            for ((column, more), &keep) in
                self.columns.iter_mut().zip(rest.columns).zip(&self.stored)
            {
                if keep {
                    column.extend_from_slice(&more);
                }
            }
            self.lines.append(&rest.lines);
        }
        self.comments = std::mem::take(&mut self.comments).or(rest.comments);
        Ok(())
    }

    /// K_n and the latitude from the first `# kn = …` and `# latitude = …`
    /// comment lines.
    pub(super) fn comments(&self) -> FileComments {
        self.comments.clone()
    }

    /// Reads one line (`raw` without its `\n`) at 1-based line `line`.
    pub(super) fn feed_line(&mut self, raw: &[u8], line: u64) -> Result<(), NotPlain> {
        if raw.len() > super::MAX_LINE_BYTES {
            // The general reader refuses it with its line.
            return Err(NotPlain);
        }
        let text = raw.strip_suffix(b"\r").unwrap_or(raw);
        // The usual row, read in one scan; anything else goes the long way.
        if !self.columns.is_empty()
            && self.reserved
            && self.delimiter != Delimiter::Spaces
            && plain_row(text, self.delimiter.byte(), &mut self.row) == Some(self.columns.len())
        {
            store_row(&mut self.columns, &self.row, &self.stored, |v| v);
            self.lines.push(line);
            return Ok(());
        }
        if memchr::memchr2(b'\r', b'"', text).is_some() {
            return Err(NotPlain);
        }
        if text.first() == Some(&b'#') {
            // The general reader scans comment lines the same way.
            if self.comments.read_line("", text, line).is_err() {
                return Err(NotPlain);
            }
            return Ok(());
        }
        let trimmed = text.trim_ascii();
        if trimmed.is_empty() {
            return Ok(());
        }
        if trimmed[0] == b'#'
            || (self.headers.is_none()
                && self.columns.is_empty()
                && trimmed.len() >= 4
                && trimmed[..4].eq_ignore_ascii_case(b"sep="))
        {
            // A comment for the K_n scan but data for csv, or Excel's
            // "sep=" line: leave it to csv.
            return Err(NotPlain);
        }
        let delimiter = self.delimiter;
        let byte = delimiter.byte();
        let fields = text
            .split(move |&b| b == byte)
            .map(<[u8]>::trim_ascii)
            .filter(move |f| delimiter != Delimiter::Spaces || !f.is_empty());
        if self.headers.is_none() && self.columns.is_empty() {
            return self.first_row(fields, line, raw.len() + 1);
        }
        if !self.reserved {
            self.reserve(raw.len() + 1);
        }
        self.row.clear();
        for field in fields.clone() {
            match number(field, delimiter) {
                Some(v) => self.row.push(v),
                // A row of empty fields is skipped, as by the general reader.
                None if fields.clone().all(<[u8]>::is_empty) => return Ok(()),
                None => return Err(NotPlain),
            }
        }
        if self.row.len() != self.columns.len() {
            return Err(NotPlain);
        }
        if self.row.iter().any(|v| !v.is_finite()) {
            return Err(NotPlain);
        }
        store_row(&mut self.columns, &self.row, &self.stored, |v| v);
        self.lines.push(line);
        Ok(())
    }

    /// The first non-blank row: the header when a field is not a number.
    fn first_row<'a>(
        &mut self,
        fields: impl Iterator<Item = &'a [u8]>,
        line: u64,
        line_bytes: usize,
    ) -> Result<(), NotPlain> {
        // One more than allowed is enough to know (the general reader
        // writes the message).
        let fields: Vec<&[u8]> = fields.take(super::MAX_COLUMNS + 1).collect();
        if fields.len() > super::MAX_COLUMNS {
            return Err(NotPlain);
        }
        if fields.iter().all(|f| f.is_empty()) {
            return Ok(());
        }
        let numbers: Vec<Option<f64>> = fields.iter().map(|f| number(f, self.delimiter)).collect();
        if self.delimiter == Delimiter::Semicolon && fields.iter().any(|f| f.contains(&b',')) {
            // Decimal commas: the general reader knows them.
            return Err(NotPlain);
        }
        let width = fields.len();
        self.columns = vec![Vec::new(); width];
        if numbers.iter().any(Option::is_none) {
            if self.continuation {
                return Err(NotPlain);
            }
            let headers: Vec<String> = fields.iter().map(|f| decode_text(f)).collect();
            self.stored = stored_columns(Some(&headers), width, &self.mapping);
            self.headers = Some(headers);
            return Ok(());
        }
        self.stored = if self.continuation {
            vec![true; width]
        } else {
            stored_columns(None, width, &self.mapping)
        };
        if numbers.iter().any(|v| !v.unwrap_or(f64::NAN).is_finite()) {
            return Err(NotPlain);
        }
        self.reserve(line_bytes);
        store_row(&mut self.columns, &numbers, &self.stored, |v| {
            v.unwrap_or(f64::NAN)
        });
        self.lines.push(line);
        Ok(())
    }

    /// Room for the rows expected: the file's size over the first data
    /// line's length, with 3% to spare (the columns are the run's largest
    /// memory; doubling a short guess would hold twice what is needed).
    fn reserve(&mut self, line_bytes: usize) {
        let rows = (self.rows_hint / line_bytes.max(4)).saturating_mul(103) / 100 + 16;
        let rows = rows.min(1 << 26);
        for column in self
            .columns
            .iter_mut()
            .zip(&self.stored)
            .filter(|c| *c.1)
            .map(|c| c.0)
        {
            // A guess from the input's size: when there is no room for it
            // (wasm's 4 GiB), the columns grow as they are read instead.
            let _ = column.try_reserve_exact(rows);
        }
        self.reserved = true;
    }

    /// The table, once every line is read; `ends_with_newline` as in the file.
    pub(super) fn finish(mut self, ends_with_newline: bool) -> Result<Table, NotPlain> {
        if self.lines.is_empty() {
            return Err(NotPlain);
        }
        let mut notes = Vec::new();
        if !ends_with_newline && super::drop_truncated_last_row(&mut self.columns, &mut self.lines)
        {
            notes.push(super::truncated_last_row_note(&self.lines));
        }
        for c in self.columns.iter_mut() {
            c.shrink_to_fit();
        }
        self.lines.shrink_to_fit();
        Ok(Table {
            headers: self.headers,
            columns: self.columns,
            lines: self.lines,
            notes,
        })
    }
}

/// A field as a number, exactly as `str::parse::<f64>` reads it (no decimal
/// commas: [`PlainTable::feed_line`] gives those to the general reader).
fn number(field: &[u8], delimiter: Delimiter) -> Option<f64> {
    if let Some(v) = plain_decimal(field) {
        return Some(v);
    }
    if delimiter == Delimiter::Semicolon && field.contains(&b',') {
        return None;
    }
    std::str::from_utf8(field).ok()?.parse::<f64>().ok()
}

/// A row of [`plain_decimal`] fields split by `delimiter`, nothing else (no
/// blanks, quotes or exponents), scanned once into `row`; returns the number
/// of fields, or `None` for any other line.
fn plain_row(text: &[u8], delimiter: u8, row: &mut Vec<f64>) -> Option<usize> {
    row.clear();
    let mut i = 0;
    loop {
        let negative = match text.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let (mut mantissa, mut count) = digit_run(text, &mut i)?;
        let mut decimals = 0;
        if text.get(i) == Some(&b'.') {
            i += 1;
            let (fraction, digits) = digit_run(text, &mut i)?;
            count += digits;
            if count > 19 {
                return None;
            }
            // < 10^19: no overflow.
            mantissa = mantissa * POW10_INT[digits] + fraction;
            decimals = digits;
        }
        if count == 0 || mantissa > (1 << 53) || decimals >= POW10.len() {
            return None;
        }
        let magnitude = mantissa as f64 / POW10[decimals];
        row.push(if negative { -magnitude } else { magnitude });
        match text.get(i) {
            None => return Some(row.len()),
            Some(&b) if b == delimiter => i += 1,
            Some(_) => return None,
        }
    }
}

/// The decimal digits of `text` from `*i` on, as a number and their count
/// (`*i` moved past them); `None` for more than 19. Eight bytes at a time
/// where the line has them (SWAR: the digits found by nibble tests on one
/// u64 and combined by three multiplications, Lemire's method; measured
/// in bench/README.md).
fn digit_run(text: &[u8], i: &mut usize) -> Option<(u64, usize)> {
    const ZEROS: u64 = 0x3030_3030_3030_3030;
    const HIGH_NIBBLES: u64 = 0xF0F0_F0F0_F0F0_F0F0;
    let (mut value, mut count) = (0u64, 0usize);
    while let Some(chunk) = text.get(*i..*i + 8) {
        let x = u64::from_le_bytes(chunk.try_into().ok()?);
        // A digit byte is 0x30..=0x39: high nibble 3, and still 3 after
        // adding 6. A carry out of a non-digit byte only disturbs the
        // bytes after it, which are not read.
        let not_digit = ((x & HIGH_NIBBLES) ^ ZEROS)
            | ((x.wrapping_add(0x0606_0606_0606_0606) & HIGH_NIBBLES) ^ ZEROS);
        let digits = (not_digit.trailing_zeros() / 8) as usize;
        if digits == 0 {
            return Some((value, count));
        }
        count += digits;
        if count > 19 {
            return None;
        }
        // The digits moved to the low-order end of an 8-digit number
        // (zeros before them); what follows them is shifted out.
        let v = x.wrapping_sub(ZEROS) << (8 * (8 - digits));
        value = value * POW10_INT[digits] + eight_digits(v);
        *i += digits;
        if digits < 8 {
            return Some((value, count));
        }
    }
    while let Some(&b) = text.get(*i) {
        if !b.is_ascii_digit() {
            break;
        }
        count += 1;
        if count > 19 {
            return None;
        }
        value = value * 10 + u64::from(b - b'0');
        *i += 1;
    }
    Some((value, count))
}

/// The number written by 8 digit values, one per byte, the first digit in
/// the lowest byte.
fn eight_digits(v: u64) -> u64 {
    let v = (v & 0x0F0F_0F0F_0F0F_0F0F).wrapping_mul(2561) >> 8;
    let v = (v & 0x00FF_00FF_00FF_00FF).wrapping_mul(6_553_601) >> 16;
    (v & 0x0000_FFFF_0000_FFFF).wrapping_mul(42_949_672_960_001) >> 32
}

/// 10^k as integers, k ≤ 19.
const POW10_INT: [u64; 20] = {
    let mut p = [1u64; 20];
    let mut k = 1;
    while k < 20 {
        p[k] = p[k - 1] * 10;
        k += 1;
    }
    p
};

/// Exact powers of ten up to 10^22, the largest exactly representable.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// `[+-]digits[.digits]` with at most 19 digits, a mantissa below 2^53 and
/// at most 22 decimals: the mantissa and the power of ten are exact doubles,
/// so one IEEE division gives the correctly rounded value, the same bits
/// `str::parse` gives (Clinger's fast path). `None` for anything else.
fn plain_decimal(field: &[u8]) -> Option<f64> {
    let (negative, digits) = match field.first()? {
        b'-' => (true, &field[1..]),
        b'+' => (false, &field[1..]),
        _ => (false, field),
    };
    let mut mantissa: u64 = 0;
    let mut count = 0usize;
    let mut decimals = 0usize;
    let mut dot = false;
    for &b in digits {
        match b {
            b'0'..=b'9' => {
                count += 1;
                if count > 19 {
                    return None;
                }
                mantissa = mantissa * 10 + u64::from(b - b'0');
                decimals += usize::from(dot);
            }
            b'.' if !dot => dot = true,
            _ => return None,
        }
    }
    if count == 0 || mantissa > (1 << 53) || decimals >= POW10.len() {
        return None;
    }
    let magnitude = mantissa as f64 / POW10[decimals];
    Some(if negative { -magnitude } else { magnitude })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_read_as_a_byte_at_a_time_reads_them() {
        // What plain_row read before it took eight digits at once: every
        // field, split at the delimiter, a plain_decimal.
        fn bytewise(text: &[u8], delimiter: u8, row: &mut Vec<f64>) -> Option<usize> {
            row.clear();
            for field in text.split(|&b| b == delimiter) {
                row.push(plain_decimal(field)?);
            }
            Some(row.len())
        }
        let mut next = crate::test_rng::xorshift64(0x2545f4914f6cdd1du64);
        // Digits mostly, in runs of every length around 8 and 19, with the
        // bytes that end or spoil a number, and some beyond ASCII.
        let others = b".,.-+e ;\t\xff\xfa/:";
        let (mut fast, mut slow) = (Vec::new(), Vec::new());
        for case in 0..300_000 {
            let len = (next() % 48) as usize;
            let line: Vec<u8> = (0..len)
                .map(|_| {
                    let r = next();
                    if r % 100 < 80 {
                        b'0' + (r >> 8) as u8 % 10
                    } else {
                        others[((r >> 8) % others.len() as u64) as usize]
                    }
                })
                .collect();
            let a = plain_row(&line, b',', &mut fast);
            let b = bytewise(&line, b',', &mut slow);
            assert_eq!(a, b, "case {case}: {:?}", String::from_utf8_lossy(&line));
            if a.is_some() {
                let bits = |v: &Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&fast),
                    bits(&slow),
                    "case {case}: {:?}",
                    String::from_utf8_lossy(&line)
                );
            }
        }
        for line in [
            "1479358.8148538,1.4793566,2778977",
            "12345678,123456789.12345678,0.1234567890123456789",
            "99999999999999999999",
            "1234567812345678123",
            ".5,5.,-0",
        ] {
            let a = plain_row(line.as_bytes(), b',', &mut fast);
            let b = bytewise(line.as_bytes(), b',', &mut slow);
            assert_eq!(a, b, "{line}");
            assert_eq!(fast, slow, "{line}");
        }
    }

    #[test]
    fn plain_decimals_are_read_as_str_parse_reads_them() {
        let mut next = crate::test_rng::xorshift64(0x9e3779b97f4a7c15u64);
        let alphabet = b"0123456789.-+e";
        for _ in 0..200_000 {
            let len = 1 + (next() % 22) as usize;
            let s: Vec<u8> = (0..len)
                .map(|_| alphabet[(next() % alphabet.len() as u64) as usize])
                .collect();
            let text = std::str::from_utf8(&s).unwrap();
            let std_value = text.parse::<f64>().ok();
            if let Some(v) = plain_decimal(&s) {
                let w = std_value
                    .unwrap_or_else(|| panic!("{text}: fast path read {v}, str::parse refused"));
                assert_eq!(v.to_bits(), w.to_bits(), "{text}");
            }
        }
        for text in [
            "1.4793829",
            "2778971",
            "-0",
            "0.",
            ".5",
            "+.5",
            "9007199254740992",
            "0.0000000000000000000001",
            "123456789.0123456789",
            "1.0000000000000002",
            "4.35",
            "0.1",
            "-17.25",
        ] {
            let fast = plain_decimal(text.as_bytes());
            let std_value = text.parse::<f64>().unwrap();
            if let Some(v) = fast {
                assert_eq!(v.to_bits(), std_value.to_bits(), "{text}");
            }
        }
        assert!(plain_decimal(b"1.4793829").is_some());
        assert!(plain_decimal(b"2778971").is_some());
        for refused in [
            "",
            "-",
            ".",
            "1.2.3",
            "1e5",
            "nan",
            "inf",
            "1,5",
            "12345678901234567890",
        ] {
            assert_eq!(plain_decimal(refused.as_bytes()), None, "{refused}");
        }
    }
}
