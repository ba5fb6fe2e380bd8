//! The build spinner as a user sees it: on a terminal (a pseudo-terminal made by util-linux
//! `script`) it names the stage running and is cleared before the report line; with
//! `--quiet`, or when stderr is a pipe, nothing of it is printed.

use std::path::Path;
use std::process::Command;

fn fnt() -> &'static str {
    env!("CARGO_BIN_EXE_fnt")
}

fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Runs `fnt ARGS` on a pseudo-terminal; everything the terminal received.
fn on_a_terminal(args: &[&str]) -> String {
    let cmd = std::iter::once(fnt()).chain(args.iter().copied()).map(quote).collect::<Vec<_>>().join(" ");
    let out = Command::new("script")
        .args(["-q", "-e", "-c", &cmd, "/dev/null"])
        .env("FNT_PROGRESS_DELAY_MS", "0")
        .output()
        .expect("util-linux `script` runs (it makes the pseudo-terminal)");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stdout));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn city_out(name: &str) -> (String, String) {
    let dir = std::env::temp_dir().join(format!("fnt-progress-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let city = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/city.fnt");
    (city.display().to_string(), dir.join("city.glb").display().to_string())
}

const STAGES: [&str; 3] = ["deriving", "meshing", "writing"];

#[test]
fn a_build_on_a_terminal_names_its_stages_then_clears_the_line() {
    let (city, out) = city_out("tty");
    let screen = on_a_terminal(&["build", &city, "-o", &out]);
    let shown: Vec<&str> = STAGES.iter().copied().filter(|s| screen.contains(s)).collect();
    assert!(!shown.is_empty(), "no stage named on the terminal:\n{screen:?}");
    // indicatif clears its line (ESC[2K or CR + erase) before the report is printed.
    let last_stage = STAGES.iter().filter_map(|s| screen.rfind(s)).max().unwrap();
    let report = screen.rfind("city.glb").expect("the report line names the output");
    assert!(report > last_stage, "the report comes after the spinner:\n{screen:?}");
    assert!(screen[last_stage..report].contains("\x1b["), "the spinner line is erased:\n{screen:?}");
    assert!(Path::new(&out).exists());
}

#[test]
fn quiet_or_a_pipe_prints_no_spinner() {
    let (city, out) = city_out("quiet");
    let screen = on_a_terminal(&["build", &city, "-o", &out, "--quiet"]);
    assert!(STAGES.iter().all(|s| !screen.contains(s)), "--quiet still spun:\n{screen:?}");
    let piped =
        Command::new(fnt()).args(["build", &city, "-o", &out]).env("FNT_PROGRESS_DELAY_MS", "0").output().unwrap();
    assert!(piped.status.success());
    let err = String::from_utf8_lossy(&piped.stderr);
    assert!(STAGES.iter().all(|s| !err.contains(s)) && !err.contains("\x1b["), "a pipe got the spinner: {err:?}");
}

#[test]
fn a_render_on_a_terminal_names_its_stages_and_quiet_hides_them() {
    let dir = std::env::temp_dir().join(format!("fnt-progress-{}-render", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let kiosk = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/kiosk.fnt").display().to_string();
    let png = dir.join("spin.png").display().to_string();
    let args = ["render", &kiosk, "-o", &png, "--size", "64x48", "--samples", "1", "--turntable", "3"];
    let screen = on_a_terminal(&args);
    assert!(screen.contains("rendering frame"), "no render stage on the terminal:\n{screen:?}");
    let last = screen.rfind("rendering frame").unwrap();
    let report = screen.rfind("spin.png").expect("the report line names the output");
    assert!(report > last && screen[last..report].contains("\x1b["), "the spinner is erased first:\n{screen:?}");
    let quiet = on_a_terminal(&[&args[..], &["--quiet"]].concat());
    assert!(!quiet.contains("rendering") && !quiet.contains("building"), "--quiet still spun:\n{quiet:?}");
}

#[test]
fn prints_and_errors_stand_above_the_spinner() {
    let dir = std::env::temp_dir().join(format!("fnt-progress-{}-prints", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rules = dir.join("p.fnt");
    std::fs::write(
        &rules,
        "@StartRule\nLot --> rect(20, 20) repeat(x, 1) { Row }\nRow --> print(\"row\") repeat(z, 0.1) { Cell }\n\
         Cell --> extrude(1)\n",
    )
    .unwrap();
    let out = dir.join("p.glb").display().to_string();
    let screen = on_a_terminal(&["build", &rules.display().to_string(), "-o", &out]);
    // Each print line starts a line of its own: the spinner's line was erased (ESC[2K)
    // before it, so no print follows spinner text on one line.
    let prints = screen.matches("print: ").count();
    assert_eq!(prints, 20, "{screen:?}");
    for line in screen.split('\n') {
        if let Some(at) = line.find("print: ") {
            let before = &line[..at];
            assert!(!before.contains("deriving") || before.ends_with("\x1b[2K"), "a print over the spinner: {line:?}");
        }
    }
}
