//! `fnt fmt`: over every `.fnt` file of the repository and a mutated corpus, formatting
//! keeps every comment, is idempotent and never changes what the file means (the same
//! tree, and for files that build, the same derived shape tree); and the command line
//! (`--check` with its diff, in-place rewrites, files that do not parse).

use crate::common;

use common::run_fnt;
use fnt::ast::EraseSpans;
use fnt::eval::{DeriveOptions, Overrides};
use fnt::fmt::format_text;
use fnt::syntax::{comment_texts, parse};
use std::path::{Path, PathBuf};

fn repo_files() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    ["rules", "examples", "tests"].iter().flat_map(|d| fnt::fmt::fnt_files(&root.join(d))).collect()
}

/// The comments of a text, trailing spaces aside and line ends as `\n`, sorted: formatting
/// may move a comment but never loses, duplicates or edits one.
fn comments(text: &str) -> Vec<String> {
    let mut v: Vec<String> = comment_texts(text).iter().map(|c| c.trim_end().replace("\r\n", "\n")).collect();
    v.sort();
    v
}

/// The checks every formatted text must pass; `name` is for messages.
fn check_formats(name: &str, text: &str) -> String {
    let before = parse(0, text).unwrap_or_else(|_| panic!("{name} parses"));
    let once = format_text(text).unwrap_or_else(|d| panic!("{name}: fmt failed: {d:?}"));
    let after = parse(0, &once).unwrap_or_else(|d| panic!("{name}: formatted text does not parse: {d:?}\n{once}"));
    assert_eq!(before.without_spans(), after.without_spans(), "{name}: formatting changed the tree:\n{once}");
    assert_eq!(comments(text), comments(&once), "{name}: formatting changed the comments:\n{once}");
    let twice = format_text(&once).expect("formatted text formats");
    assert_eq!(once, twice, "{name}: formatting is not idempotent");
    assert!(once.is_empty() || once.ends_with('\n'), "{name}: no final newline");
    once
}

/// The derived shape tree as JSON, if the text compiles and derives with its defaults.
fn derived(text: &str, dir: &Path) -> Option<String> {
    let c = fnt::driver::compile_str("input.fnt", text, dir).ok()?;
    let params = c.params(&Overrides::default()).ok()?;
    let d = c.derive(&params, &DeriveOptions::default()).ok()?;
    Some(serde_json::to_string(&fnt::eval::report::to_json(&d.tree)).expect("serialises"))
}

#[test]
fn every_repository_file_formats_to_the_same_meaning() {
    let (mut formatted, mut derived_same) = (0, 0);
    for f in repo_files() {
        let text = std::fs::read_to_string(&f).expect("readable");
        if parse(0, &text).is_err() {
            // Deliberately broken snippets: fmt must refuse them (tested below).
            assert!(format_text(&text).is_err());
            continue;
        }
        let name = f.display().to_string();
        let out = check_formats(&name, &text);
        formatted += 1;
        let dir = f.parent().expect("has a directory");
        if let Some(tree) = derived(&text, dir) {
            assert_eq!(Some(tree), derived(&out, dir), "{name}: the derived tree changed");
            derived_same += 1;
        }
    }
    assert!(formatted >= 40, "only {formatted} files formatted");
    assert!(derived_same >= 5, "only {derived_same} files derived");
}

#[test]
fn comments_stay_where_they_were() {
    let src = "\
# The file's header.
#
#   fnt build x.fnt

# ---- parameters

@Range(1, 3)
attr h = 3   # metres
const w = h * 2 /* inside */ + 1

A --> extrude(h) // after a statement
  # alone before a statement
  split(y) { # opening the block
    1: B /* between */ | ~1: C
    # before the closing brace
  }
test \"t\" {
  # before a statement
  expect count(B) == 1 # after it
}
# at the end
";
    let out = check_formats("sample", src);
    let lines: Vec<&str> = out.lines().collect();
    // Header paragraphs and the blank line after them.
    assert_eq!(&lines[..5], ["# The file's header.", "#", "#   fnt build x.fnt", "", "# ---- parameters"]);
    assert_eq!(lines[5], "");
    // Trailing comments stay on their construct's line.
    assert!(out.contains("attr h = 3 # metres\n"), "{out}");
    assert!(out.contains("A --> extrude(h) // after a statement\n"), "{out}");
    assert!(out.contains("split(y) { # opening the block\n"), "{out}");
    assert!(out.contains("    1: B /* between */\n"), "{out}");
    assert!(out.contains("  expect count(B) == 1 # after it\n"), "{out}");
    // Own-line comments stay on their own line, before what they preceded.
    // (A rule's continuation lines line up under its first statement.)
    assert!(out.contains("\n      # alone before a statement\n      split(y)"), "{out}");
    assert!(out.contains("\n        # before the closing brace\n      }"), "{out}");
    assert!(out.contains("{\n  # before a statement\n  expect"), "{out}");
    assert!(out.ends_with("}\n# at the end\n"), "{out}");
}

#[test]
fn crlf_text_comes_out_with_one_kind_of_line_end_and_argument_comments_stay() {
    let src = "attr w = 2 # trailing\r\n/* block\r\n comment */ const k = 3\r\nf(a, b) = a + b\r\n@StartRule\r\nA --> s(w, /* c2 */ 1, k) X(f(1, /* c3 */ 2)) # c4\r\nX(a) --> extrude(/* c5 */ a)\r\n";
    let out = check_formats("crlf", src);
    assert!(!out.contains('\r'), "a CR is left: {out:?}");
    assert!(out.contains("/* block\n comment */"), "{out}");
    assert!(out.contains("s(w, /* c2 */ 1, k)"), "{out}");
    assert!(out.contains("X(f(1, /* c3 */ 2)) # c4\n"), "{out}");
    assert!(out.contains("extrude(/* c5 */ a)"), "{out}");
}

#[test]
fn a_line_comment_never_swallows_code() {
    // Without the comment these would print on one line.
    let src = "A --> B # one\n  C\nD --> comp(f) { top: E # two\n | side: F }\n";
    let out = check_formats("swallow", src);
    assert!(out.contains("A --> B # one\n"), "{out}");
    assert!(out.contains("top: E # two\n"), "{out}");
}

/// A deterministic pseudo-random sequence (no dependency, same corpus every run).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> usize {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 33) as usize
    }
}

/// Comments, line breaks and blank lines inserted at random places of the repository's
/// files; every variant that still parses must format soundly.
#[test]
fn mutated_corpus_formats_soundly() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sources: Vec<String> =
        ["rules/shadirvan.fnt", "examples/kiosk.fnt", "examples/temple.fnt", "examples/minaret.fnt"]
            .iter()
            .chain(["tests/snippets/syntax/valid/comments.fnt", "tests/snippets/syntax/valid/nested_bodies.fnt"].iter())
            .map(|p| std::fs::read_to_string(root.join(p)).expect("readable"))
            .collect();
    let inserts = [" # c\n", " /* b */ ", "\n", "\n\n", " // s\n", "/* x */", "\n  # own\n", "  "];
    let mut rng = Lcg(0x5eed);
    let (mut tried, mut parsed) = (0, 0);
    for round in 0..400 {
        let mut text = sources[round % sources.len()].clone();
        for _ in 0..1 + rng.next() % 4 {
            let mut at = rng.next() % (text.len() + 1);
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            text.insert_str(at, inserts[rng.next() % inserts.len()]);
        }
        tried += 1;
        if parse(0, &text).is_ok() {
            parsed += 1;
            check_formats(&format!("mutation {round}"), &text);
        }
    }
    assert!(parsed * 4 >= tried, "only {parsed} of {tried} mutations parse: the corpus tests little");
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fnt-fmt-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

#[test]
fn check_prints_a_diff_and_fmt_rewrites_in_place() {
    let dir = temp_dir("cli");
    let file = dir.join("messy.fnt");
    let messy = "attr   h=3 # height\nLot-->extrude( h )   House\n";
    std::fs::write(&file, messy).unwrap();
    let f = file.to_str().unwrap();

    let out = run_fnt(&["fmt", "--check", f]);
    assert_eq!(out.status.code(), Some(1));
    let diff = String::from_utf8_lossy(&out.stdout);
    assert!(diff.contains("--- ") && diff.contains("+++ ") && diff.contains("@@"), "{diff}");
    assert!(diff.contains("-Lot-->extrude( h )   House") && diff.contains("+Lot --> extrude(h) House"), "{diff}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("not formatted"));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), messy, "--check wrote the file");

    let out = run_fnt(&["fmt", f]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "attr h = 3 # height\n\nLot --> extrude(h) House\n");
    let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).collect();
    assert_eq!(leftovers.len(), 1, "a temporary file was left behind");

    let out = run_fnt(&["fmt", "--check", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0));
    assert!(out.stdout.is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_file_that_does_not_parse_is_reported_and_left_alone() {
    let dir = temp_dir("bad");
    let file = dir.join("bad.fnt");
    let bad = "Lot --> extrude(3\n";
    std::fs::write(&file, bad).unwrap();
    let good = dir.join("good.fnt");
    std::fs::write(&good, "A-->B\n").unwrap();
    let out = run_fnt(&["fmt", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("fnt::parse") && err.contains("bad.fnt"), "{err}");
    assert!(err.contains("1 file could not be formatted"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), bad);
    // The other file of the directory is still formatted.
    assert_eq!(std::fs::read_to_string(&good).unwrap(), "A --> B\n");

    let out = run_fnt(&["fmt", dir.join("missing.fnt").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not exist"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `fnt` with `args`, killed after `secs` seconds; `None` if it had to be killed.
fn run_fnt_within(args: &[&str], secs: u64) -> Option<std::process::Output> {
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_fnt"))
        .args(args)
        .env("NO_COLOR", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs fnt");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(secs);
    while std::time::Instant::now() < deadline {
        if child.try_wait().expect("waits").is_some() {
            return Some(child.wait_with_output().expect("output"));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

const MESSY: &str = "Lot-->extrude( 3 )   House\n";
const TIDY: &str = "Lot --> extrude(3) House\n";

#[cfg(unix)]
#[test]
fn a_folder_with_links_to_itself_is_formatted_once_and_finishes() {
    let dir = temp_dir("loop");
    std::fs::write(dir.join("a.fnt"), MESSY).unwrap();
    std::os::unix::fs::symlink(".", dir.join("l1")).unwrap();
    std::os::unix::fs::symlink(".", dir.join("l2")).unwrap();
    std::os::unix::fs::symlink("..", dir.join("up")).unwrap();
    let d = dir.to_str().unwrap();
    // The loop took minutes (and memory without bound) before each folder was entered once.
    let out = run_fnt_within(&["fmt", d], 60).expect("fnt fmt finishes on a folder that links to itself");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert_eq!(std::fs::read_to_string(dir.join("a.fnt")).unwrap(), TIDY);
    assert_eq!(err.matches("formatted ").count(), 1, "formatted once: {err}");
    // `fnt test` walks the same way.
    let out = run_fnt_within(&["test", d], 60).expect("fnt test finishes");
    assert!(out.status.code().is_some(), "{out:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn fmt_keeps_modes_and_never_writes_through_links_or_outside_the_folder() {
    use std::os::unix::fs::PermissionsExt;
    let base = temp_dir("perm");
    let (proj, outside) = (base.join("proj"), base.join("outside"));
    std::fs::create_dir_all(&proj).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o7777;
    let private = proj.join("private.fnt");
    std::fs::write(&private, MESSY).unwrap();
    std::fs::set_permissions(&private, std::fs::Permissions::from_mode(0o600)).unwrap();
    let victim = outside.join("victim.fnt");
    std::fs::write(&victim, MESSY).unwrap();
    std::fs::set_permissions(&victim, std::fs::Permissions::from_mode(0o755)).unwrap();
    std::os::unix::fs::symlink("../outside", proj.join("vendor")).unwrap();
    std::os::unix::fs::symlink("../outside/victim.fnt", proj.join("link.fnt")).unwrap();

    let out = run_fnt(&["fmt", proj.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert_eq!(std::fs::read_to_string(&private).unwrap(), TIDY);
    assert_eq!(mode(&private), 0o600, "the private file's mode is kept");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), MESSY, "a file outside the folder was rewritten");
    assert_eq!(mode(&victim), 0o755);
    assert!(std::fs::symlink_metadata(proj.join("link.fnt")).unwrap().file_type().is_symlink());
    assert!(err.contains("note: `") && err.contains("link.fnt` is a symbolic link: left alone"), "{err}");
    assert!(err.contains("vendor` is a symbolic link to a folder outside; not followed"), "{err}");
    let leftovers: Vec<_> = std::fs::read_dir(&proj).unwrap().filter_map(|e| e.ok()).collect();
    assert_eq!(leftovers.len(), 3, "a temporary file was left behind: {leftovers:?}");

    // A link named on the command line is followed: the file it leads to is rewritten in
    // place, mode kept, and the link stays a link.
    let out = run_fnt(&["fmt", proj.join("link.fnt").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), TIDY);
    assert_eq!(mode(&victim), 0o755);
    assert!(std::fs::symlink_metadata(proj.join("link.fnt")).unwrap().file_type().is_symlink());
    let _ = std::fs::remove_dir_all(&base);
}
