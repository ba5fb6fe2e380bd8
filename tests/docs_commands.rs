//! Every `fnt` command that `README.md` and `docs/*.md` show runs as a user would run it,
//! and prints what the page says it prints.
//!
//! The pages' fenced blocks are read as follows:
//! - a block tagged `text` is a synopsis (placeholders such as `FILE`), never run;
//! - in a block with `$ ` lines, each `$ fnt …` line is a command and the lines under it,
//!   up to the next `$ `, are what it prints: each must appear in its output (stdout and
//!   stderr), where `…` stands for any text and a line of `…` alone for lines left out;
//! - in any other block, each line that starts with `fnt ` is a command that must succeed.
//!
//! A page's commands run in order in one scratch folder holding copies of `rules/` and
//! `examples/`, so a command may use what an earlier one wrote. `fnt serve` and `fnt watch`
//! run until they have printed what the page shows (or their first line), then are stopped;
//! a server given no `--port` gets `--port 0`. `cargo`, `node` and other tools' commands
//! are CI's and the benches' (`.ci/run`, `docs/benchmarks.md`), not run here.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// A command of a page, with what the page says it prints.
struct Shown {
    page: String,
    line: usize,
    words: Vec<String>,
    expected: Vec<String>,
}

fn pages() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut pages = vec![root.join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/ is readable")
        .map(|e| e.expect("a docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    pages.extend(docs);
    pages
}

/// Splits a command line into words as a POSIX shell would for the quoting the pages use
/// (single and double quotes, no expansions).
fn shell_words(line: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut word = String::new();
    let mut in_word = false;
    let mut quote: Option<char> = None;
    for c in line.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), c) => word.push(c),
            (None, '\'' | '"') => {
                quote = Some(c);
                in_word = true;
            }
            (None, c) if c.is_whitespace() => {
                if in_word {
                    words.push(std::mem::take(&mut word));
                    in_word = false;
                }
            }
            (None, c) => {
                word.push(c);
                in_word = true;
            }
        }
    }
    if in_word {
        words.push(word);
    }
    words
}

/// A command line without its trailing `# comment`.
fn without_comment(line: &str) -> &str {
    match line.find(" #") {
        Some(i) if line[i + 2..].starts_with(' ') || line[i + 2..].is_empty() => line[..i].trim_end(),
        _ => line.trim_end(),
    }
}

fn commands_of(page: &Path) -> Vec<Shown> {
    let text = std::fs::read_to_string(page).expect("a page is readable");
    let name = page.file_name().expect("a page has a name").to_string_lossy().into_owned();
    let mut shown = Vec::new();
    let mut block: Option<(String, Vec<(usize, String)>)> = None;
    for (i, line) in text.lines().enumerate() {
        if let Some(tag) = line.trim_start().strip_prefix("```") {
            match block.take() {
                None => block = Some((tag.trim().to_string(), Vec::new())),
                Some((tag, lines)) => shown.extend(commands_of_block(&name, &tag, &lines)),
            }
        } else if let Some((_, lines)) = block.as_mut() {
            lines.push((i + 1, line.to_string()));
        }
    }
    assert!(block.is_none(), "{name}: a fenced block is not closed");
    shown
}

fn commands_of_block(page: &str, tag: &str, lines: &[(usize, String)]) -> Vec<Shown> {
    if tag == "text" {
        return Vec::new();
    }
    let console = lines.iter().any(|(_, l)| l.starts_with("$ "));
    let mut shown: Vec<Shown> = Vec::new();
    let mut current_is_fnt = false;
    for (n, line) in lines {
        if let Some(cmd) = line.strip_prefix("$ ") {
            current_is_fnt = cmd.starts_with("fnt ");
            if current_is_fnt {
                let words = shell_words(without_comment(cmd));
                shown.push(Shown { page: page.into(), line: *n, words, expected: Vec::new() });
            }
        } else if console {
            if current_is_fnt {
                let last = shown.last_mut().expect("a command precedes its output");
                last.expected.push(line.trim().to_string());
            }
        } else if line.starts_with("fnt ") {
            let words = shell_words(without_comment(line));
            shown.push(Shown { page: page.into(), line: *n, words, expected: Vec::new() });
        }
    }
    shown
}

/// Whether `line` of the output matches `pattern`, where `…` stands for any text.
fn matches(pattern: &str, line: &str) -> bool {
    let mut rest = line.trim();
    for part in pattern.split('…').map(str::trim).filter(|p| !p.is_empty()) {
        match rest.find(part) {
            Some(at) => rest = &rest[at + part.len()..],
            None => return false,
        }
    }
    true
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("makes a scratch folder");
    for entry in std::fs::read_dir(from).expect("reads a shipped folder") {
        let entry = entry.expect("a folder entry");
        let kind = entry.file_type().expect("an entry's type");
        let target = to.join(entry.file_name());
        if kind.is_dir() {
            copy_tree(&entry.path(), &target);
        } else if kind.is_file() {
            std::fs::copy(entry.path(), &target).expect("copies a shipped file");
        }
    }
}

fn scratch(page: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("target").join("docs-commands").join(page.trim_end_matches(".md"));
    let _ = std::fs::remove_dir_all(&dir);
    for shipped in ["rules", "examples"] {
        copy_tree(&root.join(shipped), &dir.join(shipped));
    }
    std::fs::create_dir_all(dir.join("cache")).expect("makes the texture cache folder");
    dir
}

/// What a command printed, and whether it exited with success (a server stopped after
/// printing what was shown counts as success).
fn run(shown: &Shown, dir: &Path) -> (bool, Vec<String>) {
    let long_running = matches!(shown.words.get(1).map(String::as_str), Some("serve" | "watch"));
    let mut args: Vec<String> = shown.words[1..].to_vec();
    if shown.words.get(1).map(String::as_str) == Some("serve") && !args.iter().any(|a| a == "--port") {
        args.extend(["--port".to_string(), "0".to_string()]);
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_fnt"))
        .args(&args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .env("FNT_CACHE_DIR", dir.join("cache"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts fnt");
    let (tx, rx) = mpsc::channel::<String>();
    let mut readers = Vec::new();
    let stdout: Box<dyn Read + Send> = Box::new(child.stdout.take().expect("piped stdout"));
    let stderr: Box<dyn Read + Send> = Box::new(child.stderr.take().expect("piped stderr"));
    for stream in [stdout, stderr] {
        let tx = tx.clone();
        readers.push(std::thread::spawn(move || {
            for line in BufReader::new(stream).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        }));
    }
    drop(tx);
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut lines = Vec::new();
    let wanted: Vec<&String> = shown.expected.iter().filter(|e| e.as_str() != "…" && !e.is_empty()).collect();
    let seen_all = |lines: &[String]| wanted.iter().all(|w| lines.iter().any(|l| matches(w, l)));
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(line) => {
                lines.push(line);
                if long_running && seen_all(&lines) {
                    let _ = child.kill();
                    let _ = child.wait();
                    return (true, lines);
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                let _ = child.kill();
                let _ = child.wait();
                lines.push("(stopped: still running after 120 s)".into());
                return (false, lines);
            }
        }
    }
    let status = child.wait().expect("waits for fnt");
    for r in readers {
        let _ = r.join();
    }
    (status.success() && !long_running, lines)
}

#[test]
fn every_command_in_the_readme_and_docs_runs_and_prints_what_is_shown() {
    let mut failures = Vec::new();
    let mut count = 0;
    for page in pages() {
        let shown = commands_of(&page);
        if shown.is_empty() {
            continue;
        }
        let name = page.file_name().expect("a page has a name").to_string_lossy().into_owned();
        let dir = scratch(&name);
        for s in &shown {
            count += 1;
            let (ok, lines) = run(s, &dir);
            let missing: Vec<&String> = s
                .expected
                .iter()
                .filter(|e| e.as_str() != "…" && !e.is_empty() && !lines.iter().any(|l| matches(e, l)))
                .collect();
            if !ok || !missing.is_empty() {
                failures.push(format!(
                    "{}:{}: `{}` {}\n  missing: {:?}\n  printed:\n    {}",
                    s.page,
                    s.line,
                    s.words.join(" "),
                    if ok { "ran" } else { "failed" },
                    missing,
                    lines.join("\n    ")
                ));
            }
        }
    }
    assert!(count >= 10, "only {count} commands found in the pages: is the block format still read?");
    assert!(failures.is_empty(), "{} of {count} commands in the pages fail:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn the_reader_of_the_pages_sees_commands_and_their_output() {
    let blocks = [(1, "$ fnt check a.fnt   # one".to_string()), (2, "a.fnt: ok (… warnings)".to_string())];
    let shown = commands_of_block("p.md", "console", &blocks);
    assert_eq!(shown.len(), 1);
    assert_eq!(shown[0].words, ["fnt", "check", "a.fnt"]);
    assert_eq!(shown[0].expected, ["a.fnt: ok (… warnings)"]);
    assert!(commands_of_block("p.md", "text", &[(1, "fnt build FILE".into())]).is_empty());
    let plain = commands_of_block("p.md", "", &[(1, "fnt render x.fnt --background '#e4e8ed' -o x.png".into())]);
    assert_eq!(plain[0].words, ["fnt", "render", "x.fnt", "--background", "#e4e8ed", "-o", "x.png"]);
    assert!(matches("wrote a.glb (… nodes) in … ms", "wrote a.glb (89 nodes) in 103 ms"));
    assert!(!matches("wrote a.glb (… nodes) in … ms", "wrote b.glb (89 nodes) in 103 ms"));
    assert!(!matches("ok (0 warnings)", "ok (1 warnings)"));
}
