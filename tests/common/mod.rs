//! Shared by the integration tests that run the `fnt` binary as a user would.

use std::process::{Command, Output};

/// Runs `fnt` with `args` from the crate's directory, colour off.
#[allow(dead_code)] // not every test file that includes this module runs the binary
pub fn run_fnt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fnt"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .output()
        .expect("runs fnt")
}
