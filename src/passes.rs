//! Long passes over the rows made as many short calls.
//!
//! V8 (the engine of Chromium and node) first runs a WebAssembly function
//! as baseline code and moves it to its optimizing compiler only for the
//! function's *next* call: there is no on-stack replacement for wasm. A
//! pass over a million rows made in one call therefore runs in baseline
//! code from start to end, several times slower; made as calls of
//! [`ROWS_PER_CALL`] rows, it runs optimized after the first few calls
//! (measured: bench/README.md, "What moved the numbers"); natively the
//! split costs nothing measurable.

use std::ops::Range;

/// Rows per call of a pass: small enough that a million-row pass makes
/// hundreds of calls, large enough that the calls cost nothing.
pub const ROWS_PER_CALL: usize = 1024;

/// Runs `pass` over `rows` in consecutive blocks of at most
/// [`ROWS_PER_CALL`] rows, in order, each block one call of a function of
/// its own (never inlined into the caller).
pub fn for_each_block(rows: Range<usize>, mut pass: impl FnMut(Range<usize>)) {
    let mut start = rows.start;
    while start < rows.end {
        let end = rows.end.min(start.saturating_add(ROWS_PER_CALL));
        call(&mut pass, start..end);
        start = end;
    }
}

/// [`for_each_block`] with one call per row: `per_row(k)` for every `k`
/// in `rows`, in order.
pub fn for_each_row(rows: Range<usize>, mut per_row: impl FnMut(usize)) {
    for_each_block(rows, |block| block.for_each(&mut per_row));
}

/// The rows of `rows` for which `wanted(k)` holds, in order (the few
/// unusual rows of a pass that a per-row loop would mostly skip).
pub fn rows_where(rows: Range<usize>, wanted: impl Fn(usize) -> bool) -> Vec<usize> {
    let mut found = Vec::new();
    for_each_block(rows, |block| found.extend(block.filter(|&k| wanted(k))));
    found
}

#[inline(never)]
fn call<F: FnMut(Range<usize>)>(pass: &mut F, rows: Range<usize>) {
    pass(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_once_in_order() {
        for n in [
            0,
            1,
            ROWS_PER_CALL - 1,
            ROWS_PER_CALL,
            3 * ROWS_PER_CALL + 7,
        ] {
            let mut seen = Vec::new();
            let mut blocks = 0;
            for_each_block(5..5 + n, |b| {
                assert!(b.len() <= ROWS_PER_CALL && !b.is_empty());
                blocks += 1;
                seen.extend(b);
            });
            assert_eq!(seen, (5..5 + n).collect::<Vec<_>>());
            assert_eq!(blocks, n.div_ceil(ROWS_PER_CALL));
            let mut rows = Vec::new();
            for_each_row(5..5 + n, |k| rows.push(k));
            assert_eq!(rows, seen);
            let odd: Vec<usize> = seen.iter().copied().filter(|k| k % 2 == 1).collect();
            assert_eq!(rows_where(5..5 + n, |k| k % 2 == 1), odd);
        }
    }
}
