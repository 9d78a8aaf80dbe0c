//! Peak memory of the `rlg-sfc` binary on a command, from the kernel's
//! accounting of the child (`wait4`), for the tests that bound it.

use std::process::{Command, Output};

/// Separates the arguments in [`MEASURE_ARGS`].
const MEASURE_SEPARATOR: char = '\u{1f}';

/// The environment variable that makes [`measure_apart`] measure a command.
const MEASURE_ARGS: &str = "RLG_SFC_MEASURE_ARGS";

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// [`run_measured`] from a small process of its own (the calling test
/// binary run again for its test `measure_apart` alone, which calls
/// [`measure_apart`]): whether the command succeeded, its stderr and its
/// peak. A child started from the test process reports at least that
/// process's own peak, which the other tests and the files built there
/// make far larger than a short file's limit (Linux counts the peak of the
/// memory a child leaves at exec, here shared with the parent, in the
/// child's ru_maxrss).
pub fn run_measured_apart(args: &[&str]) -> (bool, String, u64) {
    let joined = args.join(&MEASURE_SEPARATOR.to_string());
    let out = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "measure_apart",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(MEASURE_ARGS, joined)
        .output()
        .unwrap();
    let stdout = text(&out.stdout);
    let line = stdout
        .lines()
        .find_map(|l| l.split_once("measured ").map(|(_, m)| m))
        .unwrap_or_else(|| panic!("no measurement: {stdout}{}", text(&out.stderr)));
    let (success, peak) = line.split_once(' ').unwrap();
    (success == "ok", text(&out.stderr), peak.parse().unwrap())
}

/// Measures the command in [`MEASURE_ARGS`] (see [`run_measured_apart`])
/// of `bin`; nothing without it. Each test binary that measures apart has
/// a test `measure_apart` calling this.
pub fn measure_apart(bin: &str) {
    let Ok(joined) = std::env::var(MEASURE_ARGS) else {
        return;
    };
    let args: Vec<&str> = joined.split(MEASURE_SEPARATOR).collect();
    let (out, peak_bytes) = run_measured(bin, &args);
    eprint!("{}", text(&out.stderr));
    let success = if out.status.success() { "ok" } else { "failed" };
    println!("measured {success} {peak_bytes}");
}

/// Runs `bin` with `args` and returns its output and its peak resident
/// memory (bytes), from the kernel's accounting of the child (`wait4`).
// The child is reaped by `wait4` (which also gives its peak memory), not by
// `Child::wait`.
#[allow(clippy::zombie_processes)]
pub fn run_measured(bin: &str, args: &[&str]) -> (Output, u64) {
    use std::io::Read;
    let mut child = Command::new(bin)
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {bin}: {e}"));
    let (mut out, mut err) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let reader = std::thread::spawn(move || {
        let mut text = Vec::new();
        err.read_to_end(&mut text).unwrap();
        text
    });
    let mut stdout = Vec::new();
    out.read_to_end(&mut stdout).unwrap();
    let stderr = reader.join().unwrap();
    let mut status = 0i32;
    // SAFETY: an all-zero rusage is a valid value; wait4 fills it for our child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as libc::pid_t;
    let waited = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(waited, pid, "wait4 failed");
    use std::os::unix::process::ExitStatusExt;
    let output = Output {
        status: std::process::ExitStatus::from_raw(status),
        stdout,
        stderr,
    };
    (output, usage.ru_maxrss as u64 * 1024)
}
