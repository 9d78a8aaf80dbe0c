//! Outputs onto inputs: a small tree of files, hard links, symbolic links
//! (to files, to other links, to nothing yet) and spellings (`./x`,
//! `d/../x`, absolute), built afresh from the fuzz input; then the inputs
//! and outputs of a command chosen among them → `output::Paths`.
//!
//! Invariant: an output is refused exactly when it names the same file as
//! an input or an output before it, by the tree as it was built (hard links
//! share their file, a link is its target's, a path not there yet is the
//! place a write would make), whatever the spelling.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rlg_sfc::output::Paths;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// What an entry of the tree is, as the target builds it.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Key {
    /// The n-th regular file made.
    File(usize),
    /// A place where nothing is yet (its directory and name, as made).
    Planned(String),
}

static ROUND: AtomicU64 = AtomicU64::new(0);

fn fresh_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "rlg-sfc-fuzz-outputs-{}-{}",
        std::process::id(),
        ROUND.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("d")).expect("a scratch directory");
    dir
}

fuzz_target!(|input: &[u8]| {
    if input.len() < 4 || input.len() > 64 {
        return;
    }
    let root = fresh_dir();
    // Entries: (relative path, key). Names are short and from a fixed set
    // so that the fuzzer makes them collide.
    let names = ["a", "b", "d/a", "d/c"];
    let mut entries: Vec<(String, Key)> = Vec::new();
    // Entries that are regular files themselves (a hard link to a link
    // would carry the link's relative target to another directory).
    let mut regular: Vec<usize> = Vec::new();
    let mut files = 0usize;
    let mut bytes = input.iter().copied();
    let count = (bytes.next().unwrap_or(0) % 6) as usize + 1;
    for k in 0..count {
        let op = bytes.next().unwrap_or(0);
        let name = format!("{}{k}", names[(op >> 4) as usize % names.len()]);
        let path = root.join(&name);
        match op % 4 {
            0 => {
                std::fs::write(&path, b"x").expect("a file");
                regular.push(entries.len());
                entries.push((name, Key::File(files)));
                files += 1;
            }
            1 if !regular.is_empty() => {
                // A hard link to a regular file.
                let pick = regular[(op >> 2) as usize % regular.len()];
                let (target, key) = entries[pick].clone();
                if std::fs::hard_link(root.join(&target), &path).is_ok() {
                    regular.push(entries.len());
                    entries.push((name, key));
                }
            }
            2 if !entries.is_empty() => {
                // A symbolic link to an entry, relative or absolute.
                let pick = (op >> 2) as usize % entries.len();
                let (target, key) = entries[pick].clone();
                let absolute = root.join(&target);
                let relative = pathdiff(&absolute, path.parent().expect("a parent"));
                let link_to = if op & 0x40 != 0 { absolute } else { relative };
                #[cfg(unix)]
                if std::os::unix::fs::symlink(&link_to, &path).is_ok() {
                    entries.push((name, key));
                }
            }
            _ => {
                // A place not there yet, or a link to one.
                let planned = format!("p{}", op >> 4);
                if op & 0x08 != 0 {
                    #[cfg(unix)]
                    if std::os::unix::fs::symlink(root.join(&planned), &path).is_ok() {
                        entries.push((name, Key::Planned(planned)));
                    }
                } else {
                    entries.push((planned.clone(), Key::Planned(planned)));
                }
            }
        }
    }
    if entries.is_empty() {
        let _ = std::fs::remove_dir_all(&root);
        return;
    }
    let spell = |rel: &str, how: u8| -> PathBuf {
        match how % 3 {
            0 => root.join(rel),
            1 => root.join("d").join("..").join(rel),
            _ => root.join(".").join(rel),
        }
    };
    let pick = |b: u8| &entries[b as usize % entries.len()];
    // Inputs: existing files only (a command reads what is there).
    let mut inputs: Vec<(PathBuf, Key)> = Vec::new();
    let n_inputs = bytes.next().unwrap_or(0) % 3;
    for _ in 0..n_inputs {
        let b = bytes.next().unwrap_or(0);
        let (rel, key) = pick(b);
        if matches!(key, Key::File(_)) {
            inputs.push((spell(rel, b >> 5), key.clone()));
        }
    }
    let mut paths = Paths::new(inputs.iter().map(|(p, _)| ("", p.as_path())));
    let mut taken: Vec<Key> = inputs.iter().map(|(_, k)| k.clone()).collect();
    for b in bytes {
        let (rel, key) = pick(b);
        let path = spell(rel, b >> 5);
        let expected_clash = taken.contains(key);
        let result = paths.output("--out", &path);
        assert_eq!(
            result.is_err(),
            expected_clash,
            "{path:?} ({key:?}) against {taken:?}: {result:?}"
        );
        if result.is_ok() {
            taken.push(key.clone());
        }
    }
    let _ = std::fs::remove_dir_all(&root);
});

/// `target` relative to the directory `base` (both under one root).
fn pathdiff(target: &Path, base: &Path) -> PathBuf {
    let t: Vec<_> = target.components().collect();
    let b: Vec<_> = base.components().collect();
    let common = t.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..b.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c);
    }
    out
}
