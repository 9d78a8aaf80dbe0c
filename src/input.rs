//! Reading an input once, from a path or any stream, with its limits counted
//! on the bytes actually read.
//!
//! A path is opened once and read to its end, never reopened: pipes, FIFOs,
//! process substitution (`<(…)`), `/dev/stdin` and devices are read like
//! files. The reported size only refuses a regular file that is too large
//! before it is read (it is 0 for pipes and devices); the limit itself is
//! counted on the bytes read, so `/dev/zero` or `yes … |` stop at it (or
//! earlier: binary data at the first chunk, an over-long line as soon as it
//! passes [`MAX_LINE_BYTES`]). Every allocation sized by the input is
//! fallible (`try_reserve`), so running out of memory is an error, not an
//! abort.
//!
//! The whole text is read into memory and then parsed by
//! [`crate::ingest::read_run_owned`] (plain files by its fast reader, which
//! frees the text before it joins the halves it read at once; anything else
//! by the general one), so a quoted field late in a piped file no longer
//! loses the part already read.

use crate::error::{Error, ErrorKind, Result};
use crate::ingest::{
    check_file_size, long_line_error, looks_binary, read_run_owned, ColumnMapping, LongLine, Run,
    MAX_FILE_BYTES, MAX_LINE_BYTES,
};
use crate::provenance::InputFile;
use std::io::Read;
use std::path::Path;

/// Largest model file rlg-sfc reads (bytes): a model is under 2 kB.
pub const MAX_MODEL_BYTES: u64 = 16 * 1024 * 1024;

/// Bytes asked of the reader at a time.
const CHUNK_BYTES: usize = 1 << 20;

/// Bytes inspected for binary data (as [`crate::ingest::read_run`] does).
const BINARY_HEAD_BYTES: usize = 8192;

/// The size of an opened file when it is a regular file (`None` for pipes,
/// FIFOs, terminals and devices, whose reported size means nothing).
fn regular_size(file: &std::fs::File) -> Option<u64> {
    file.metadata()
        .ok()
        .filter(|m| m.file_type().is_file())
        .map(|m| m.len())
}

fn open(name: &str, path: &Path, what: &str) -> Result<std::fs::File> {
    std::fs::File::open(path)
        .map_err(|e| Error::file(ErrorKind::Io, name, format!("cannot read the {what} ({e})")))
}

/// Reads the run file at `path` (opened once, read once); `name` is the
/// name in messages.
pub fn read_run_path(name: &str, path: &Path, mapping: &ColumnMapping) -> Result<Run> {
    read_run_path_recorded(name, path, mapping).0
}

/// [`read_run_path`], with the record of the bytes read (name, size,
/// SHA-256) for the report's provenance: `None` when the file could not be
/// read to its end (refused, unreadable, or binary, of which only the
/// first chunk is read).
pub fn read_run_path_recorded(
    name: &str,
    path: &Path,
    mapping: &ColumnMapping,
) -> (Result<Run>, Option<InputFile>) {
    let (text, input) = read_text_path_recorded(name, path);
    (
        text.and_then(|text| read_run_owned(name, text, mapping)),
        input,
    )
}

/// The text of the run file at `path` (opened once, read once, within the
/// limits of [`read_run_path`]) with the record of the bytes read; for
/// callers that read more than the run from it (a campaign's comment lines).
pub fn read_text_path_recorded(name: &str, path: &Path) -> (Result<Vec<u8>>, Option<InputFile>) {
    let read = || -> Result<(Vec<u8>, Option<u64>)> {
        let file = open(name, path, "file")?;
        let size = regular_size(&file);
        if let Some(size) = size {
            // Refused before any of it is read.
            check_file_size(name, size)?;
        }
        Ok((read_text(name, file, size.unwrap_or(0))?, size))
    };
    match read() {
        Ok((text, size)) => {
            let whole = size.is_none_or(|s| s == text.len() as u64);
            let input = whole.then(|| InputFile::of(name, &text));
            (Ok(text), input)
        }
        Err(e) => (Err(e), None),
    }
}

/// Largest campaign manifest rlg-sfc reads (bytes).
pub const MAX_MANIFEST_BYTES: u64 = 16 * 1024 * 1024;

/// Refuses a manifest of `size_bytes` above [`MAX_MANIFEST_BYTES`] (the
/// page's, whose bytes are given whole).
pub fn check_manifest_size(name: &str, size_bytes: u64) -> Result<()> {
    if size_bytes > MAX_MANIFEST_BYTES {
        return Err(too_large(
            name,
            "manifest",
            MAX_MANIFEST_BYTES,
            Some(size_bytes),
        ));
    }
    Ok(())
}

/// Reads a whole campaign manifest at `path`, at most [`MAX_MANIFEST_BYTES`].
pub fn read_manifest_path(name: &str, path: &Path) -> Result<Vec<u8>> {
    let file = open(name, path, "manifest")?;
    let size = regular_size(&file);
    if size.is_some_and(|s| s > MAX_MANIFEST_BYTES) {
        return Err(too_large(name, "manifest", MAX_MANIFEST_BYTES, size));
    }
    read_bounded(
        name,
        "manifest",
        file,
        MAX_MANIFEST_BYTES,
        size.unwrap_or(0),
    )
}

/// Reads a run from any stream (see the module's description);
/// `size_hint` is the expected size in bytes (0 when unknown).
pub fn read_run_from(
    name: &str,
    reader: impl Read,
    size_hint: u64,
    mapping: &ColumnMapping,
) -> Result<Run> {
    let text = read_text(name, reader, size_hint)?;
    read_run_owned(name, text, mapping)
}

/// Reads a whole model file at `path`, at most [`MAX_MODEL_BYTES`].
pub fn read_model_path(name: &str, path: &Path) -> Result<Vec<u8>> {
    let file = open(name, path, "model")?;
    let size = regular_size(&file);
    if size.is_some_and(|s| s > MAX_MODEL_BYTES) {
        return Err(too_large(name, "model file", MAX_MODEL_BYTES, size));
    }
    read_bounded(name, "model file", file, MAX_MODEL_BYTES, size.unwrap_or(0))
}

/// All of `reader`, at most `limit` bytes: more is an error naming `name`.
/// `what` names it in the message ("model file", "file").
pub fn read_bounded(
    name: &str,
    what: &str,
    mut reader: impl Read,
    limit: u64,
    size_hint: u64,
) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    reserve(name, &mut bytes, size_hint.min(limit) as usize + 1)?;
    let mut chunk = vec![0u8; CHUNK_BYTES];
    loop {
        let read = read_chunk(name, &mut reader, &mut chunk, &mut bytes, limit)?;
        if read == 0 {
            return Ok(bytes);
        }
        if bytes.len() as u64 > limit {
            return Err(too_large(name, what, limit, None));
        }
    }
}

/// The text of a run file from `reader`: every byte up to its end, refused
/// beyond [`MAX_FILE_BYTES`], on a line longer than [`MAX_LINE_BYTES`]
/// (read to its end, not kept, to say how long and wide it is), and
/// returned early, as its first chunk, when that chunk is binary (which
/// `read_run` refuses with its own message).
fn read_text(name: &str, mut reader: impl Read, size_hint: u64) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    reserve(name, &mut bytes, size_hint.min(MAX_FILE_BYTES) as usize + 1)?;
    // The line being read: its 1-based number and where it starts.
    let (mut line, mut line_start) = (1u64, 0usize);
    let mut checked_binary = false;
    let mut chunk = vec![0u8; CHUNK_BYTES];
    loop {
        let scanned = bytes.len();
        let read = read_chunk(name, &mut reader, &mut chunk, &mut bytes, MAX_FILE_BYTES)?;
        if !checked_binary && (bytes.len() >= BINARY_HEAD_BYTES || read == 0) {
            checked_binary = true;
            let text = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&bytes);
            if looks_binary(text) && !text.iter().all(u8::is_ascii_whitespace) {
                return Ok(bytes);
            }
        }
        if read == 0 {
            return Ok(bytes);
        }
        if bytes.len() as u64 > MAX_FILE_BYTES {
            return Err(too_large(name, "file", MAX_FILE_BYTES, None));
        }
        for end in memchr::memchr_iter(b'\n', &bytes[scanned..]) {
            let end = scanned + end;
            if end - line_start > MAX_LINE_BYTES {
                let mut census = LongLine::default();
                census.add(&bytes[line_start..end]);
                return Err(long_line_error(
                    name,
                    line,
                    &bytes[line_start..end],
                    &census,
                ));
            }
            line += 1;
            line_start = end + 1;
        }
        if bytes.len() - line_start > MAX_LINE_BYTES {
            return Err(long_line(
                name,
                &mut reader,
                &mut chunk,
                line,
                &bytes[line_start..],
            ));
        }
    }
}

/// The error for line `line`, of which `head` is read: the rest of the line
/// is read and counted, not kept (up to [`MAX_FILE_BYTES`] in all).
fn long_line(
    name: &str,
    reader: &mut impl Read,
    chunk: &mut [u8],
    line: u64,
    head: &[u8],
) -> Error {
    let mut census = LongLine::default();
    census.add(head);
    let mut total = head.len() as u64;
    while total <= MAX_FILE_BYTES {
        let read = match reader.read(chunk) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(_) => break,
        };
        total += read as u64;
        match memchr::memchr(b'\n', &chunk[..read]) {
            Some(end) => {
                census.add(&chunk[..end]);
                break;
            }
            None => census.add(&chunk[..read]),
        }
    }
    long_line_error(name, line, head, &census)
}

/// Room for `more` bytes, or an error naming `name`.
fn reserve(name: &str, bytes: &mut Vec<u8>, more: usize) -> Result<()> {
    bytes.try_reserve(more).map_err(|_| {
        Error::file(ErrorKind::TooLarge,
            name,
            format!(
                "not enough memory to read {} MB of this file; close other programs or split the run",
                (bytes.len() + more).div_ceil(1024 * 1024)
            ),
        )
    })
}

/// Appends the next read of `reader` (up to [`CHUNK_BYTES`], through
/// `chunk`) to `bytes`; returns its length, 0 at the end.
fn read_chunk(
    name: &str,
    reader: &mut impl Read,
    chunk: &mut [u8],
    bytes: &mut Vec<u8>,
    limit: u64,
) -> Result<usize> {
    loop {
        match reader.read(chunk) {
            Ok(n) => {
                if bytes.capacity() - bytes.len() < n {
                    // Doubling, as Vec would, but fallible and not far past
                    // the limit; a file read with its size reserved (and one
                    // byte more) never grows.
                    let cap = (limit as usize).saturating_add(CHUNK_BYTES);
                    let more = bytes
                        .len()
                        .max(CHUNK_BYTES)
                        .min(cap.saturating_sub(bytes.len()))
                        .max(n);
                    reserve(name, bytes, more)?;
                }
                bytes.extend_from_slice(&chunk[..n]);
                return Ok(n);
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => {
                return Err(Error::file(
                    ErrorKind::Io,
                    name,
                    format!("cannot read the file ({e})"),
                ))
            }
        }
    }
}

/// The input `name` is larger than `limit` (`size` when known before
/// reading; otherwise reading stopped at the limit).
fn too_large(name: &str, what: &str, limit: u64, size: Option<u64>) -> Error {
    let limit_mb = limit / (1024 * 1024);
    let found = match size {
        Some(s) => format!(
            "the {what} is {} MB, more than the {limit_mb} MB rlg-sfc reads",
            s.div_ceil(1024 * 1024)
        ),
        None => format!(
            "the {what} is longer than the {limit_mb} MB rlg-sfc reads (reading stopped there)"
        ),
    };
    let advice = if what == "model file" {
        "; expected a model saved by rlg-sfc (a few kB)"
    } else if what == "manifest" {
        "; a manifest has one short row per run file (16 MB would be some 400 000 runs): check that the file given as the manifest is one (not a run, a report or a table), or split the campaign into several manifests"
    } else {
        "; split the run into parts (e.g. one file per hour) and analyse them separately"
    };
    Error::file(ErrorKind::TooLarge, name, format!("{found}{advice}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reader that hands out at most `step` bytes per read, as a pipe does.
    struct Trickle<'a> {
        data: &'a [u8],
        step: usize,
    }

    impl Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = self.data.len().min(self.step).min(buf.len());
            buf[..n].copy_from_slice(&self.data[..n]);
            self.data = &self.data[n..];
            Ok(n)
        }
    }

    /// An endless stream of one repeated pattern.
    struct Endless {
        pattern: &'static [u8],
        at: usize,
    }

    impl Read for Endless {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            for b in buf.iter_mut() {
                *b = self.pattern[self.at % self.pattern.len()];
                self.at += 1;
            }
            Ok(buf.len())
        }
    }

    #[test]
    fn a_stream_gives_the_run_read_whole() {
        let mut spec = crate::simulate::SimulationSpec::paper_like(4);
        spec.revolutions = 3000;
        let mut csv = crate::simulate::simulate(&spec).to_csv().into_bytes();
        // A quoted field near the end: the general reader's file.
        let at = csv.len() - 200;
        let line_start = at + memchr::memchr(b'\n', &csv[at..]).unwrap() + 1;
        csv.insert(line_start, b'"');
        let comma = line_start + memchr::memchr(b',', &csv[line_start..]).unwrap();
        csv.insert(comma, b'"');
        let whole = crate::ingest::read_run("q.csv", &csv, &ColumnMapping::default()).unwrap();
        for step in [1, 7, 4096, 1 << 20] {
            let streamed = read_run_from(
                "q.csv",
                Trickle { data: &csv, step },
                0,
                &ColumnMapping::default(),
            )
            .unwrap();
            assert_eq!(streamed, whole, "step {step}");
            assert_eq!(streamed.len(), 3000);
        }
    }

    #[test]
    fn endless_streams_stop() {
        // Zeros: binary, refused at the first chunk.
        let e = read_run_from(
            "zero",
            Endless {
                pattern: b"\0",
                at: 0,
            },
            0,
            &ColumnMapping::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("binary"), "{e}");
        // One endless line: refused once it passes the line limit.
        let e = read_run_from(
            "wide",
            Trickle {
                data: &b"2778971,".repeat(1 << 18),
                step: 1 << 16,
            },
            0,
            &ColumnMapping::default(),
        )
        .unwrap_err();
        let message = e.to_string();
        assert_eq!(e.line, Some(1));
        assert!(message.contains("262 145 fields"), "{message}");
        assert!(message.contains("…and 262 135 more columns"), "{message}");
        assert!(message.len() < 600, "{message}");
        // A model read from zeros stops at its limit.
        let e = read_bounded(
            "m",
            "model file",
            Endless {
                pattern: b"\0",
                at: 0,
            },
            1 << 20,
            0,
        )
        .unwrap_err();
        assert!(e.to_string().contains("longer than the 1 MB"), "{e}");
    }
}
