//! The project speaks about the software: what it does, how to run it, what it measures.
//! How the work on it was organised (numbered sittings, who tried what, which assistant,
//! what landed when) belongs in commit messages, never in the README, the docs, the
//! comments or the tests. This test reads every tracked text file and fails on such
//! narration, naming the file, the line and the words.

use regex_lite::Regex;
use std::path::Path;
use std::process::Command;

/// What narration looks like, each with why it is refused.
const NARRATION: &[(&str, &str)] = &[
    (r"(?i)\bsessions?[- ]\d+", "a numbered working session"),
    (
        r"(?i)\b(this|last|earlier|previous|next|that|a later|an earlier|the same) (sitting|session)('s)?\b",
        "a working session",
    ),
    (r"(?i)\bsittings?\b", "a working sitting"),
    (r"(?i)\bhelpers? [a-f]\b", "a named helper"),
    (r"(?i)\b(two|three|four|five|six|seven|eight) helpers\b", "a count of helpers"),
    (r"(?i)\b(last|not|never) landed\b|\bdid not land\b|\bhad not landed\b", "what landed when"),
    (r"(?i)\b(claude|chatgpt|copilot|llm|subagents?|sub-agents?|assistant)\b", "who wrote it"),
    (r"(?i)\bmilestones?\b", "the project's plan"),
    (r"(?i)\breviewers?\b", "who reviewed it"),
    (r"(?i)\bwho tried\b|\b(we|i) tried\b|\btried and dropped\b", "who tried what"),
    (r"\bCEO\b", "who asked for it"),
];

/// Files whose words are data, not the project's prose: vendored code, lock files,
/// generated grammars, and this test's own list of patterns.
fn skipped(path: &str) -> bool {
    path.starts_with("web/vendor/")
        || path.ends_with("package-lock.json")
        || path == "Cargo.lock"
        || path == "tests/prose.rs"
        || path.starts_with("tests/fuzz/corpus/")
}

fn is_text(path: &str) -> bool {
    let ext = Path::new(path).extension().and_then(|e| e.to_str()).unwrap_or("");
    matches!(ext, "rs" | "md" | "mjs" | "js" | "sh" | "fnt" | "pest" | "toml" | "html" | "css" | "py" | "json")
        || path.starts_with(".ci/")
}

fn tracked_files(root: &Path) -> Option<Vec<String>> {
    let out = Command::new("git").arg("ls-files").current_dir(root).output().ok()?;
    if !out.status.success() {
        return None;
    }
    Some(String::from_utf8_lossy(&out.stdout).lines().map(str::to_owned).collect())
}

/// Every file below `dir` that is not inside `target/` or a `node_modules/`, for a copy of
/// the sources without git.
fn walked_files(root: &Path, dir: &Path, out: &mut Vec<String>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        let Ok(kind) = entry.file_type() else { continue };
        if kind.is_dir() {
            if name != "target" && name != "node_modules" && name != ".git" {
                walked_files(root, &path, out);
            }
        } else if kind.is_file() {
            if let Ok(rel) = path.strip_prefix(root) {
                out.push(rel.to_string_lossy().replace('\\', "/"));
            }
        }
    }
}

fn narration_in(text: &str, patterns: &[(Regex, &'static str)]) -> Vec<(usize, String, &'static str)> {
    let mut found = Vec::new();
    for (n, line) in text.lines().enumerate() {
        for (re, why) in patterns {
            if let Some(m) = re.find(line) {
                found.push((n + 1, m.as_str().to_string(), *why));
                break;
            }
        }
    }
    found
}

fn patterns() -> Vec<(Regex, &'static str)> {
    NARRATION.iter().map(|(p, why)| (Regex::new(p).expect("a narration pattern compiles"), *why)).collect()
}

#[test]
fn no_file_narrates_how_the_work_was_organised() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = tracked_files(root).unwrap_or_else(|| {
        let mut files = Vec::new();
        walked_files(root, root, &mut files);
        files
    });
    assert!(files.iter().any(|f| f == "README.md"), "the README is among the files read");
    let patterns = patterns();
    let mut found = Vec::new();
    for file in files.iter().filter(|f| is_text(f) && !skipped(f)) {
        let Ok(text) = std::fs::read_to_string(root.join(file)) else { continue };
        for (line, words, why) in narration_in(&text, &patterns) {
            found.push(format!("{file}:{line}: `{words}` ({why})"));
        }
    }
    assert!(
        found.is_empty(),
        "these lines narrate how the work was organised; say what the software does instead \
         (commit messages are the place for the rest):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_patterns_catch_narration_and_pass_plain_prose() {
    let patterns = patterns();
    for bad in [
        "measured in session 9 against the last landed main",
        "Session-7 grammar changes",
        "three helpers building on 2 cores",
        "an earlier sitting tried this",
        "Helper B: image textures",
        "as the reviewer asked",
    ] {
        assert!(!narration_in(bad, &patterns).is_empty(), "not caught: {bad}");
    }
    for good in [
        "the language server keeps one session per client",
        "a helper function that splits the scope",
        "landed on the ground plane at y = 0",
        "review the diff before committing",
    ] {
        assert!(narration_in(good, &patterns).is_empty(), "caught plain prose: {good}");
    }
}
