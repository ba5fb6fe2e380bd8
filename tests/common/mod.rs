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

/// What a run of `fnt` gave: its exit code and its output as text.
#[allow(dead_code)] // not every test file that includes this module uses it
pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs `fnt` with `args` (see [`run_fnt`]) and keeps its output as text.
#[allow(dead_code)]
pub fn fnt(args: &[&str]) -> Run {
    let out = run_fnt(args);
    Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}
