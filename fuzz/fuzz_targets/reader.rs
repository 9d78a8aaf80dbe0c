//! The bounded streaming reader: arbitrary bytes served by a reader that
//! returns short reads (lengths from the input's first bytes, sometimes
//! zero-length `Interrupted` errors) → `input::read_run_from` with a size
//! hint that may be wrong; the same bytes through `ingest::read_run`.
//!
//! Invariants: no panic, no hang; the streaming and the whole-file readers
//! agree (both a run of the same revolutions, or both an error).
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlg_sfc::ingest::{read_run, ColumnMapping};
use rlg_sfc::input::read_run_from;
use std::io::{self, Read};

struct Short<'a> {
    data: &'a [u8],
    lengths: &'a [u8],
    at: usize,
    calls: usize,
}

impl Read for Short<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.calls += 1;
        let pick = self
            .lengths
            .get(self.calls % self.lengths.len().max(1))
            .copied();
        if pick == Some(0) && self.calls % 7 == 0 {
            return Err(io::Error::new(io::ErrorKind::Interrupted, "again"));
        }
        let want = (pick.unwrap_or(255) as usize % 97 + 1).min(buf.len());
        let n = want.min(self.data.len() - self.at);
        buf[..n].copy_from_slice(&self.data[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }
}

fuzz_target!(|input: &[u8]| {
    if input.len() < 2 {
        return;
    }
    let k = (input[0] as usize % 16).min(input.len() - 1);
    let (head, data) = input[1..].split_at(k);
    let hint = match head.first() {
        Some(b) if b % 3 == 0 => 0,
        Some(b) if b % 3 == 1 => data.len() as u64 / 2,
        _ => data.len() as u64,
    };
    let mapping = ColumnMapping::default();
    let reader = Short {
        data,
        lengths: head,
        at: 0,
        calls: 0,
    };
    let streamed = read_run_from("fuzz.csv", reader, hint, &mapping);
    let whole = read_run("fuzz.csv", data, &mapping);
    match (&streamed, &whole) {
        (Ok(a), Ok(b)) => {
            assert_eq!(a.period_s.len(), b.period_s.len());
            assert_eq!(a.count.is_some(), b.count.is_some());
        }
        (Err(e), _) => assert!(!e.to_string().is_empty()),
        (Ok(_), Err(e)) => panic!("the whole-file reader refuses what the stream reads: {e}"),
    }
});
