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

/// A fresh, empty folder for one test: `fnt-<test file>-<pid>-<name>` in the temp dir. The
/// test file is the caller's, so two files of the one test binary asking for the same name get
/// two folders.
#[allow(dead_code)]
#[track_caller]
pub fn temp(name: &str) -> std::path::PathBuf {
    let caller = std::path::Path::new(std::panic::Location::caller().file());
    let file = caller.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let d = std::env::temp_dir().join(format!("fnt-{file}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes `text` to `dir/name` and returns the path as a string (for a command line).
#[allow(dead_code)]
pub fn write(dir: &std::path::Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

/// Compiles and derives a rule file's text with default parameters, as the library does;
/// a failure is its diagnostics' messages.
#[allow(dead_code)]
pub fn derive(src: &str) -> Result<fnt::eval::ShapeTree, Vec<String>> {
    let msgs = |f: fnt::driver::Failure| f.diagnostics.iter().map(|d| d.message.clone()).collect::<Vec<_>>();
    let c = fnt::driver::compile_str("snippet.fnt", src, std::path::Path::new(".")).map_err(msgs)?;
    let p = c.params(&fnt::eval::Overrides::default()).map_err(msgs)?;
    Ok(c.derive(&p, &fnt::eval::DeriveOptions::default()).map_err(msgs)?.tree)
}

/// Asserts that `src` fails to derive with every one of `words` in its messages.
#[allow(dead_code)]
#[track_caller]
pub fn refused(src: &str, words: &[&str]) {
    let e = derive(src).err().unwrap_or_else(|| panic!("accepted: {src}"));
    let all = e.join("\n");
    for w in words {
        assert!(all.contains(w), "expected {w:?} in {all}");
    }
}

/// Resident memory of a process, from /proc (0 where there is none).
#[allow(dead_code)] // the memory tests of serve and its fuzz campaign read it
pub fn rss_mib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let kib: u64 = s
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    kib / 1024
}
