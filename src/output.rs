//! Where the command line writes (native only): every output path checked against the
//! inputs and the other outputs before anything is read, and every file
//! written whole or not at all.
//!
//! Paths are compared by the file they name (device and inode, after
//! links, on unix; the canonical path elsewhere), not by spelling:
//! `run.csv`, `./run.csv`, a link to it and `/dev/stdin` redirected from it
//! are one file. An output that does not exist yet cannot be an input, but
//! two such outputs clash when they name the same entry of the same
//! directory. Character devices (`/dev/null`, `/dev/stdout` on a terminal)
//! are never a clash: writing one destroys nothing that was read.
//!
//! A regular file (or a path not there yet) is written to a temporary file
//! beside it and renamed into place, so a write that fails half-way (a full
//! disk) leaves the previous file as it was; a FIFO or a device is written
//! directly (renaming over it would replace it with a file), and so is a
//! path that names a descriptor (`/dev/stdout`, `/dev/fd/1`) whatever it is
//! redirected to.

use std::fs::{File, Metadata};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// What a path names, for comparing paths by file rather than by spelling.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Identity {
    /// An existing file (device and inode on unix, canonical path elsewhere).
    File(FileId),
    /// A path where nothing is yet: its directory's canonical path and its name.
    Planned(PathBuf),
}

#[cfg(unix)]
type FileId = (u64, u64);
#[cfg(not(unix))]
type FileId = PathBuf;

#[cfg(unix)]
fn file_id(_path: &Path, meta: &Metadata) -> Option<FileId> {
    use std::os::unix::fs::MetadataExt;
    Some((meta.dev(), meta.ino()))
}

#[cfg(not(unix))]
fn file_id(path: &Path, _meta: &Metadata) -> Option<FileId> {
    std::fs::canonicalize(path).ok()
}

/// Where a chain of symbolic links from `path` ends (at most 40 links, as
/// the system follows), for a path whose file is not there yet.
fn link_target(path: &Path) -> PathBuf {
    let mut path = path.to_path_buf();
    for _ in 0..40 {
        let Ok(target) = std::fs::read_link(&path) else {
            break;
        };
        path = match path.parent() {
            Some(dir) if target.is_relative() => dir.join(target),
            _ => target,
        };
    }
    path
}

/// Whether writing `meta`'s file cannot destroy what was read from it.
fn is_device(meta: &Metadata) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        meta.file_type().is_char_device()
    }
    #[cfg(not(unix))]
    {
        let _ = meta;
        false
    }
}

/// The identity of `path` (links followed), or `None` when it is a device
/// or cannot be placed (a path that cannot be there: its read or write
/// reports why).
fn identity(path: &Path) -> Option<Identity> {
    match std::fs::metadata(path) {
        Ok(meta) if is_device(&meta) => None,
        Ok(meta) => file_id(path, &meta).map(Identity::File),
        Err(_) => {
            // A link to nothing yet makes its file where it points: two
            // links to one place are one output.
            let path = link_target(path);
            let name = path.file_name()?;
            let parent = match path.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            let dir = std::fs::canonicalize(parent).ok()?;
            Some(Identity::Planned(dir.join(name)))
        }
    }
}

/// The files a command reads and writes, by the argument that names them.
pub struct Paths {
    /// (how the argument is named in messages, path, identity).
    inputs: Vec<(String, PathBuf, Identity)>,
    outputs: Vec<(String, PathBuf, Identity)>,
}

impl Paths {
    /// `inputs`: (argument, path) of each file read: "--model", or "" for
    /// a run file given as an argument.
    pub fn new<'a>(inputs: impl IntoIterator<Item = (&'a str, &'a Path)>) -> Paths {
        let inputs = inputs
            .into_iter()
            .filter_map(|(arg, path)| {
                // A file not there is no file an output could destroy.
                match identity(path)? {
                    id @ Identity::File(_) => Some((arg.to_string(), path.to_path_buf(), id)),
                    Identity::Planned(_) => None,
                }
            })
            .collect();
        Paths {
            inputs,
            outputs: Vec::new(),
        }
    }

    /// Adds the output `path` of option `arg` ("--html"), refused when it
    /// is an input or another output.
    pub fn output(&mut self, arg: &str, path: &Path) -> Result<(), String> {
        let Some(id) = identity(path) else {
            return Ok(());
        };
        if let Some(problem) = self.clash(arg, path, &id) {
            return Err(problem);
        }
        self.outputs.push((arg.to_string(), path.to_path_buf(), id));
        Ok(())
    }

    /// Adds every output of `outputs` that is given; the first clash is the error.
    pub fn outputs<'a>(
        &mut self,
        outputs: impl IntoIterator<Item = (&'a str, Option<&'a PathBuf>)>,
    ) -> Result<(), String> {
        for (arg, path) in outputs {
            if let Some(path) = path {
                self.output(arg, path)?;
            }
        }
        Ok(())
    }

    /// Adds standard output (the text or JSON report), refused when it is
    /// redirected to an input (`>> run.csv`) or to another output's file.
    /// An output named by a descriptor (`/dev/stdout`, `/dev/fd/1`) is
    /// written into the same stream, as asked.
    pub fn standard_output(&mut self) -> Result<(), String> {
        let path = Path::new("/dev/stdout");
        if !cfg!(unix) {
            return Ok(());
        }
        let Some(id @ Identity::File(_)) = identity(path) else {
            return Ok(());
        };
        if let Some((what, why)) = self
            .same_file(&id, None)
            .filter(|(_, why)| why.contains("input"))
        {
            return Err(format!(
                "standard output is {what} (the same file): {why}; nothing was read or written; expected standard output redirected elsewhere"
            ));
        }
        if let Some((other, other_path, _)) = self
            .outputs
            .iter()
            .find(|(_, p, o)| *o == id && !names_a_descriptor(p))
        {
            return Err(format!(
                "standard output and {other} {} are the same file: one output would overwrite the other; nothing was read or written; expected standard output redirected elsewhere, or another path for {other}",
                shown(other_path)
            ));
        }
        Ok(())
    }

    /// Why the output `path` of `arg` may not be written, if it may not.
    fn clash(&self, arg: &str, path: &Path, id: &Identity) -> Option<String> {
        let (what, why) = self.same_file(id, Some(path))?;
        Some(format!(
            "{arg} {} is {what} (the same file): {why}; nothing was read or written; expected {} for {arg}",
            shown(path),
            if why.contains("input") { "another path" } else { "a path of its own" }
        ))
    }

    /// Which input or output the file `id` is, and what writing it would
    /// do. Two outputs named by descriptors (`--html /dev/stdout --series
    /// /dev/stdout`) write one stream in turn, as asked: no clash.
    fn same_file(&self, id: &Identity, path: Option<&Path>) -> Option<(String, &'static str)> {
        let descriptor = path.is_some_and(names_a_descriptor);
        if let Some((input, input_path, _)) = self.inputs.iter().find(|(_, _, i)| i == id) {
            let what = if input.is_empty() {
                format!("the input file {}", shown(input_path))
            } else {
                format!("the input {input} {}", shown(input_path))
            };
            return Some((what, "writing it would destroy the input"));
        }
        self.outputs
            .iter()
            .find(|(_, p, o)| o == id && !(descriptor && names_a_descriptor(p)))
            .map(|(other, other_path, _)| {
                (
                    format!("also {other} {}", shown(other_path)),
                    "one output would overwrite the other",
                )
            })
    }

    /// Refuses `path`, an output found only after the inputs were read
    /// (`what`: "the figure"), when it is one of the inputs.
    pub fn check_late(&self, what: &str, path: &Path) -> Result<(), String> {
        match identity(path).and_then(|id| self.same_file(&id, Some(path))) {
            Some((input, _)) => Err(format!(
                "{what} {} is {input} (the same file): not written, so as not to destroy the input; expected another --out-dir",
                shown(path)
            )),
            None => Ok(()),
        }
    }
}

/// Whether `path` names an open descriptor or a device (`/dev/stdout`,
/// `/dev/fd/3`, `/proc/self/fd/1`), which is written where it is, even
/// when it is a regular file: a rename would detach it from the stream.
fn names_a_descriptor(path: &Path) -> bool {
    cfg!(unix) && (path.starts_with("/dev") || path.starts_with("/proc"))
}

/// A path as shown in a message.
fn shown(path: &Path) -> String {
    crate::format::shown(&path.display().to_string()).into_owned()
}

/// Writes `bytes` to `path` whole or not at all (see the module's description).
pub fn write(path: &Path, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    write_with(path, |out| out.write_all(bytes.as_ref()))
}

/// Writes the file at `path` through a buffer with `write` (a long series
/// is never held whole in memory): to a temporary file beside it, renamed
/// into place when every byte is written; on any failure the temporary
/// file is removed and a previous file at `path` is untouched. A FIFO or a
/// device at `path` is written directly.
pub fn write_with(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let existing = std::fs::metadata(path).ok();
    let link = std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
    // A FIFO or a device; or a link to nothing yet, whose file is made
    // where it points.
    let direct = names_a_descriptor(path)
        || match &existing {
            Some(meta) => !meta.file_type().is_file(),
            None => link,
        };
    if direct {
        let mut out = BufWriter::new(File::create(path)?);
        write(&mut out)?;
        return out.flush();
    }
    // Through a link: the file it names is replaced, the link kept.
    let target = if link {
        std::fs::canonicalize(path)?
    } else {
        path.to_path_buf()
    };
    let (temp_path, file) = temporary_beside(&target)?;
    let written = (|| -> std::io::Result<()> {
        let mut out = BufWriter::new(file);
        write(&mut out)?;
        let file = out.into_inner().map_err(|e| e.into_error())?;
        if let Some(meta) = &existing {
            file.set_permissions(meta.permissions())?;
        }
        file.sync_all()?;
        drop(file);
        std::fs::rename(&temp_path, &target)
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&temp_path);
    }
    written
}

/// A new file beside `target` (same directory, so that the rename stays on
/// one file system), with a name no other file has.
fn temporary_beside(target: &Path) -> std::io::Result<(PathBuf, File)> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let dir = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    // At most 64 bytes of the name, so that the temporary name stays
    // within a file system's 255.
    let mut stem = String::new();
    for c in target
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .chars()
    {
        if stem.len() + c.len_utf8() > 64 {
            break;
        }
        stem.push(c);
    }
    loop {
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let temp = dir.join(format!(".{stem}.{}.{n}.rlg-sfc-tmp", std::process::id()));
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temp)
        {
            Ok(file) => return Ok((temp, file)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && n < 1000 => continue,
            Err(e) => return Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(test: &str) -> PathBuf {
        let dir = std::env::temp_dir()
            .join(format!("rlg-sfc-output-{}", std::process::id()))
            .join(test);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_failed_write_leaves_the_previous_file_and_no_temporary() {
        let dir = scratch("failed");
        let path = dir.join("report.html");
        std::fs::write(&path, "the previous report\n").unwrap();
        let failed = write_with(&path, |out| {
            out.write_all(&[b'x'; 100_000])?;
            Err(std::io::Error::other("disk full"))
        });
        assert_eq!(failed.unwrap_err().to_string(), "disk full");
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "the previous report\n"
        );
        assert_eq!(entries(&dir), ["report.html"]);
    }

    #[test]
    fn a_write_replaces_the_file_whole_keeping_its_link_and_mode() {
        let dir = scratch("whole");
        let path = dir.join("model.json");
        std::fs::write(&path, "old").unwrap();
        write(&path, "new contents").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new contents");
        assert_eq!(entries(&dir), ["model.json"]);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o640)).unwrap();
            let link = dir.join("link.json");
            std::os::unix::fs::symlink(&path, &link).unwrap();
            write(&link, "through the link").unwrap();
            assert!(std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink());
            assert_eq!(std::fs::read_to_string(&path).unwrap(), "through the link");
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o640);
            assert_eq!(entries(&dir), ["link.json", "model.json"]);
        }
        // A new file, and one whose name is as long as a name can be.
        let long = dir.join("é".repeat(120) + ".csv");
        write(&long, "x").unwrap();
        assert_eq!(std::fs::read_to_string(&long).unwrap(), "x");
        let new = dir.join("new.csv");
        write(&new, "a,b\n").unwrap();
        assert_eq!(std::fs::read_to_string(&new).unwrap(), "a,b\n");
    }

    #[test]
    fn outputs_are_compared_with_inputs_and_each_other_by_file() {
        let dir = scratch("paths");
        let run = dir.join("run.csv");
        std::fs::write(&run, "x").unwrap();
        let spelled = dir.join(".").join("run.csv");
        let mut paths = Paths::new([("", run.as_path())]);
        let problem = paths.output("--html", &spelled).unwrap_err();
        assert!(problem.contains("--html"), "{problem}");
        assert!(problem.contains("the input file"), "{problem}");
        #[cfg(unix)]
        {
            let link = dir.join("link.csv");
            std::os::unix::fs::symlink(&run, &link).unwrap();
            let hard = dir.join("hard.csv");
            std::fs::hard_link(&run, &hard).unwrap();
            assert!(paths.output("--series", &link).is_err());
            assert!(paths.output("--series", &hard).is_err());
        }
        // Two outputs not there yet, one spelled through "..".
        let out = dir.join("out.parquet");
        let other = dir.join("sub").join("..").join("out.parquet");
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        paths.output("--parquet", &out).unwrap();
        let problem = paths.output("--html", &other).unwrap_err();
        assert!(problem.contains("--parquet"), "{problem}");
        // Two links to one file not there yet are one output.
        #[cfg(unix)]
        {
            let a = dir.join("a-link.html");
            let b = dir.join("b-link.html");
            std::os::unix::fs::symlink("target.html", &a).unwrap();
            std::os::unix::fs::symlink(dir.join("sub/../target.html"), &b).unwrap();
            let mut two = Paths::new([("", run.as_path())]);
            two.output("--html", &a).unwrap();
            let problem = two.output("--series", &b).unwrap_err();
            assert!(problem.contains("--html"), "{problem}");
        }
        // Other paths and devices are fine.
        paths.output("--html", &dir.join("r.html")).unwrap();
        paths.output("--series", Path::new("/dev/null")).unwrap();
        paths
            .output("--save-model", Path::new("/dev/null"))
            .unwrap();
    }
}
