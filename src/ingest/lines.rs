//! The file line of each row, stored as stretches of consecutive lines.

use serde::{Serialize, Serializer};

/// The 1-based file line of each row of a run. A file's data rows are
/// consecutive lines as a rule (comments and blank lines come before
/// them), so the lines are kept as stretches of consecutive lines: one
/// stretch for a whole clean file instead of 8 bytes per row (8 MB of a
/// million-revolution run). A file with a comment between every two rows
/// costs 16 bytes per row instead.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RowLines {
    /// (first row, its line) of each stretch, rows ascending; within a
    /// stretch row `first + i` is on line `line + i`.
    stretches: Vec<(usize, u64)>,
    rows: usize,
}

impl RowLines {
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows
    }

    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// Appends a row on `line`.
    pub fn push(&mut self, line: u64) {
        match self.stretches.last() {
            Some(&(first, first_line))
                if first_line.checked_add((self.rows - first) as u64) == Some(line) => {}
            _ => self.stretches.push((self.rows, line)),
        }
        self.rows += 1;
    }

    /// The line of `row`, if there is such a row.
    pub fn get(&self, row: usize) -> Option<u64> {
        if row >= self.rows {
            return None;
        }
        let at = self.stretches.partition_point(|&(first, _)| first <= row) - 1;
        let (first, line) = self.stretches[at];
        Some(line + (row - first) as u64)
    }

    /// The line of `row`; `row + 1` (the line it would have in a file of
    /// data rows alone) when there is no such row.
    pub fn line(&self, row: usize) -> u64 {
        self.get(row).unwrap_or(row as u64 + 1)
    }

    pub fn first(&self) -> Option<u64> {
        self.get(0)
    }

    pub fn last(&self) -> Option<u64> {
        self.rows.checked_sub(1).and_then(|row| self.get(row))
    }

    /// Removes the last row; returns its line.
    pub fn pop(&mut self) -> Option<u64> {
        let line = self.last()?;
        self.rows -= 1;
        if self
            .stretches
            .last()
            .is_some_and(|&(first, _)| first == self.rows)
        {
            self.stretches.pop();
        }
        Some(line)
    }

    /// Removes the first `count` rows (all when there are fewer).
    pub fn drop_first(&mut self, count: usize) {
        if count >= self.rows {
            *self = RowLines::new();
            return;
        }
        let at = self.stretches.partition_point(|&(first, _)| first <= count) - 1;
        let (first, line) = self.stretches[at];
        let mut stretches = Vec::with_capacity(self.stretches.len() - at);
        stretches.push((0, line + (count - first) as u64));
        stretches.extend(
            self.stretches[at + 1..]
                .iter()
                .map(|&(f, l)| (f - count, l)),
        );
        self.stretches = stretches;
        self.rows -= count;
    }

    /// Appends the rows of `more`.
    pub fn append(&mut self, more: &RowLines) {
        for (i, &(first, line)) in more.stretches.iter().enumerate() {
            let end = more
                .stretches
                .get(i + 1)
                .map_or(more.rows, |&(next, _)| next);
            self.push(line);
            if end > first + 1 {
                // The rest of the stretch extends the one just pushed to.
                self.rows += end - first - 1;
            }
        }
    }

    /// The lines of the rows, in order.
    pub fn iter(&self) -> impl Iterator<Item = u64> + '_ {
        self.stretches
            .iter()
            .enumerate()
            .flat_map(move |(i, &(first, line))| {
                let end = self
                    .stretches
                    .get(i + 1)
                    .map_or(self.rows, |&(next, _)| next);
                (0..(end - first) as u64).map(move |k| line + k)
            })
    }

    pub fn shrink_to_fit(&mut self) {
        self.stretches.shrink_to_fit();
    }
}

impl FromIterator<u64> for RowLines {
    fn from_iter<I: IntoIterator<Item = u64>>(lines: I) -> Self {
        let mut rows = RowLines::new();
        for line in lines {
            rows.push(line);
        }
        rows
    }
}

/// As the list of lines, one per row.
impl Serialize for RowLines {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.iter())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_keep_their_lines() {
        let cases: Vec<Vec<u64>> = vec![
            vec![],
            vec![5],
            (3..1000).collect(),
            vec![2, 3, 4, 7, 8, 10, 11, 12, 12, 13, 1, 2],
            (0..500).map(|k| 2 * k + 1).collect(),
        ];
        for lines in cases {
            let rows: RowLines = lines.iter().copied().collect();
            assert_eq!(rows.len(), lines.len());
            assert_eq!(rows.iter().collect::<Vec<_>>(), lines);
            for (k, &line) in lines.iter().enumerate() {
                assert_eq!(rows.get(k), Some(line));
            }
            assert_eq!(rows.get(lines.len()), None);
            assert_eq!(rows.line(lines.len()), lines.len() as u64 + 1);
            assert_eq!(rows.first(), lines.first().copied());
            assert_eq!(rows.last(), lines.last().copied());
            for cut in [0, 1, lines.len() / 2, lines.len()] {
                let cut = cut.min(lines.len());
                let (a, b) = lines.split_at(cut);
                let mut joined: RowLines = a.iter().copied().collect();
                joined.append(&b.iter().copied().collect());
                assert_eq!(joined.iter().collect::<Vec<_>>(), lines, "append at {cut}");
                assert_eq!(joined, rows, "append at {cut}: the same stretches");
                let mut dropped = rows.clone();
                dropped.drop_first(cut);
                assert_eq!(dropped.iter().collect::<Vec<_>>(), b, "drop_first({cut})");
            }
            let mut popped = rows.clone();
            let mut expect = lines.clone();
            while let Some(line) = popped.pop() {
                assert_eq!(Some(line), expect.pop());
                assert_eq!(popped.iter().collect::<Vec<_>>(), expect);
            }
            assert!(expect.is_empty());
        }
        // One stretch for a clean file.
        let clean: RowLines = (3..1_000_003).collect();
        assert_eq!(clean.stretches.len(), 1);
        assert_eq!(
            serde_json::to_string(&RowLines::from_iter([4, 5, 9])).unwrap(),
            "[4,5,9]"
        );
    }
}
