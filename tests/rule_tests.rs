//! `fnt test` over the shipped rule files and examples, as a user runs it, and
//! snippets whose tests must fail, checked to fail with the right message.

use crate::common;

use std::path::Path;

fn fnt(args: &[&str]) -> (bool, String) {
    let out = common::run_fnt(args);
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

#[test]
fn shipped_rule_tests_pass() {
    for dir in ["rules", "examples"] {
        let (ok, out) = fnt(&["test", dir]);
        assert!(ok, "fnt test {dir} failed:\n{out}");
        assert!(out.contains("test result: ok."), "{out}");
    }
    let (_, out) = fnt(&["test", "rules"]);
    let passed: usize = out
        .lines()
        .find_map(|l| l.strip_prefix("test result: ok. "))
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(passed >= 15, "rules/ should carry its Table 3 and Table 1 tests:\n{out}");
}

/// Every `tests/snippets/failing/NAME.fnt` must make `fnt test` fail, with output
/// containing each line of `NAME.expected` (lines are substrings, in order).
#[test]
fn failing_tests_fail_with_the_right_message() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snippets/failing");
    let mut n = 0;
    let mut entries: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.extension().is_none_or(|e| e != "fnt") {
            continue;
        }
        let rel = p.strip_prefix(env!("CARGO_MANIFEST_DIR")).unwrap().to_string_lossy().into_owned();
        let (ok, out) = fnt(&["test", &rel]);
        assert!(!ok, "{rel} should fail:\n{out}");
        let expected = std::fs::read_to_string(p.with_extension("expected")).unwrap();
        let mut rest = out.as_str();
        for line in expected.lines().filter(|l| !l.trim().is_empty() && !l.starts_with("##")) {
            match rest.find(line.trim()) {
                Some(i) => rest = &rest[i + line.trim().len()..],
                None => panic!("{rel}: expected output containing, in order, `{}`; got:\n{out}", line.trim()),
            }
        }
        n += 1;
    }
    assert!(n >= 3);
}
