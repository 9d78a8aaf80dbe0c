//! `rlg-sfc`: the command-line shell around the rlg-sfc core. Native only:
//! the page's shell is `rlg_sfc::web`, and the argument parser (clap) is
//! never compiled for the browser.

#[cfg(not(target_arch = "wasm32"))]
mod cli;
#[cfg(not(target_arch = "wasm32"))]
mod plan_cli;
#[cfg(not(target_arch = "wasm32"))]
mod watch_cli;

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    cli::main()
}

/// Built for wasm32 only because the wasm tests build every target.
#[cfg(target_arch = "wasm32")]
fn main() {}
