//! Budgets that bound time and memory, and the stack: every reproducer of the attack
//! report's resource bombs (issue 15) that the interpreter and checker own, run through
//! the binary as a user would. Each ends with exit 1 and a diagnostic naming what ran
//! out, or (for long definition chains) works. Small budgets keep most of them fast;
//! the headline cases also run under the real defaults.

use crate::common;

use common::run_fnt;
use std::path::{Path, PathBuf};
use std::process::Output;

/// Writes `text` to a fresh file named `name` and returns its path.
fn file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fnt-budgets-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write rule file");
    p
}

fn run(args: &[&str]) -> (i32, String) {
    let Output { status, stderr, .. } = run_fnt(args);
    (status.code().unwrap_or(-1), String::from_utf8_lossy(&stderr).into_owned())
}

fn build(path: &Path, extra: &[&str]) -> (i32, String) {
    let out = path.with_extension("glb");
    let mut args = vec!["build", path.to_str().unwrap(), "-o", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    run(&args)
}

fn check(path: &Path) -> (i32, String) {
    run(&["check", path.to_str().unwrap()])
}

#[track_caller]
fn fails_with(r: (i32, String), code: &str, words: &[&str]) {
    let (rc, err) = r;
    assert_eq!(rc, 1, "exit code; stderr:\n{err}");
    assert!(err.contains(code), "expected {code} in:\n{err}");
    for w in words {
        assert!(err.contains(w), "expected {w:?} in:\n{err}");
    }
    assert!(!err.contains("panicked") && !err.contains("overflowed"), "{err}");
}

#[track_caller]
fn succeeds(r: (i32, String)) {
    assert_eq!(r.0, 0, "stderr:\n{}", r.1);
}

#[test]
fn a_chain_of_8000_consts_checks_and_builds() {
    let n = 8000;
    let mut s: String = (0..n).map(|i| format!("const c{i} = c{} + 1\n", i + 1)).collect();
    s.push_str(&format!("const c{n} = 1\n@StartRule\nA --> rect(c0, 1) X\n"));
    let p = file("const_chain.fnt", &s);
    succeeds(check(&p));
    succeeds(build(&p, &[]));
}

#[test]
fn a_chain_of_8000_attrs_checks_and_builds() {
    let n = 8000;
    let mut s: String = (0..n).map(|i| format!("attr a{i} = a{} + 1\n", i + 1)).collect();
    s.push_str(&format!("attr a{n} = 1\n@StartRule\nA --> rect(a0 - 8000, 1) X\n"));
    let p = file("attr_chain.fnt", &s);
    succeeds(check(&p));
    succeeds(build(&p, &[]));
}

#[test]
fn a_chain_of_8000_functions_checks_and_is_refused_cleanly_when_called() {
    let n = 8000;
    let mut s: String = (0..n).map(|i| format!("f{i}(x) = f{}(x)\n", i + 1)).collect();
    s.push_str(&format!("f{n}(x) = x\n@StartRule\nA --> rect(f0(1), 1) X\n"));
    let p = file("func_chain.fnt", &s);
    succeeds(check(&p));
    fails_with(build(&p, &[]), "fnt::recursion", &["nested more than 200 deep"]);
}

#[test]
fn a_const_cycle_of_10000_is_reported_as_a_cycle() {
    let n = 10_000;
    let mut s: String = (0..n).map(|i| format!("const c{i} = c{} + 1\n", (i + 1) % n)).collect();
    s.push_str("@StartRule\nA --> rect(c0, 1) X\n");
    let p = file("const_cycle.fnt", &s);
    fails_with(check(&p), "fnt::cycle", &["is defined in terms of itself"]);
    fails_with(build(&p, &[]), "fnt::cycle", &[]);
}

#[test]
fn an_attr_cycle_through_a_function_is_reported() {
    let p = file("attr_cycle.fnt", "g(x) = x + b\nattr a = g(1)\nattr b = a\n@StartRule\nA --> rect(a, 1) X\n");
    fails_with(build(&p, &[]), "fnt::cycle", &["depends on itself"]);
}

#[test]
fn an_exponential_function_stops_at_the_default_step_budget() {
    let p = file("exp.fnt", "f(n) = case n <= 0: 1 else: f(n-1) + f(n-1)\n@StartRule\nA --> rect(f(60), 1) X\n");
    fails_with(build(&p, &[]), "fnt::budget_steps", &["calling `f`", "rule chain: A", "--max-steps"]);
}

#[test]
fn an_exponential_function_in_an_attr_stops_too() {
    let p = file(
        "exp_attr.fnt",
        "f(n) = case n <= 0: 1 else: f(n-1) + f(n-1)\nattr w = f(60)\n@StartRule\nA --> rect(w, 1) X\n",
    );
    fails_with(build(&p, &[]), "fnt::budget_steps", &["attrs and consts"]);
}

#[test]
fn the_step_budget_is_a_flag() {
    let p = file("steps.fnt", "f(n) = case n <= 0: 1 else: f(n-1) + 1\n@StartRule\nA --> rect(f(100), 1) X\n");
    succeeds(build(&p, &[]));
    fails_with(build(&p, &["--max-steps", "50"]), "fnt::budget_steps", &["more than 50"]);
}

#[test]
fn a_doubling_string_stops() {
    let p = file(
        "str.fnt",
        "s(n) = case n <= 0: \"ab\" else: s(n-1) + s(n-1)\n@StartRule\nA --> rect(1, 1) label(s(40)) X\n",
    );
    fails_with(build(&p, &["--max-steps", "100000"]), "fnt::budget_steps", &["calling `s`"]);
    // Linear in calls, exponential in length: the string cap stops it.
    let p = file(
        "str2.fnt",
        "t(x) = x + x\ns(n) = case n <= 0: \"ab\" else: t(s(n-1))\n@StartRule\nA --> rect(1, 1) label(s(150)) X\n",
    );
    fails_with(build(&p, &[]), "fnt::budget_string", &["bytes long"]);
}

#[test]
fn revolve_profiles_are_capped_before_meshing() {
    let pairs: Vec<String> = (0..5000).map(|i| format!("{}, {i}", 1 + i % 3)).collect();
    let p = file("revolve.fnt", &format!("@StartRule\nA --> rect(1, 1) revolve({}) X\n", pairs.join(", ")));
    fails_with(build(&p, &[]), "fnt::operation", &["at most 4096 (radius, height) pairs, got 5000"]);
}

#[test]
fn a_test_start_shape_obeys_the_ngon_limit_of_rules() {
    let p =
        file("t.fnt", "@StartRule\nA --> extrude(1) X\ntest \"t\" { start A on ngon(1e9, 1)  expect count(X) == 1 }\n");
    let out = run_fnt(&["test", p.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("sides from 3 to 4096"), "{text}");
    let p = file(
        "t2.fnt",
        "@StartRule\nA --> extrude(1) X\ntest \"t\" { start A on ngon(4096, 1)  expect count(X) == 1 }\n",
    );
    assert_eq!(run_fnt(&["test", p.to_str().unwrap()]).status.code(), Some(0));
}

/// attack.md's 123-byte `oom_unique.fnt`: 1.99 M boxes of random heights, 1.77 M unique
/// meshes, 9.7 GB before; stops at the default 1 GiB.
#[test]
fn many_unique_meshes_stop_at_the_default_memory_budget() {
    let p = file(
        "oom_unique.fnt",
        "@StartRule\nA --> rect(1000,1000) split(x) { { ~1: B }* }\nB --> split(z) { { ~0.5025: s('1, 1 + rand(), '1) i(\"box\") X }* }\n",
    );
    fails_with(build(&p, &[]), "fnt::budget_memory", &["1 GiB", "unique meshes", "rule chain: A → B → X"]);
}

#[test]
fn the_memory_budget_is_a_flag_with_units() {
    let p = file("mem.fnt", "@StartRule\nA --> rect(100, 100) split(x) { { ~1: B }* }\nB --> split(z) { { ~1: s('1, 1 + rand(), '1) X }* }\n");
    fails_with(build(&p, &["--max-memory", "20K", "--max-shapes", "100000"]), "fnt::budget_memory", &["20 KiB"]);
    succeeds(build(&p, &["--max-memory", "1G"]));
    assert_eq!(run(&["build", p.to_str().unwrap(), "--max-memory", "12Q"]).0, 2);
}

#[test]
fn long_labels_on_many_shapes_stop_at_the_memory_budget() {
    let long = "x".repeat(100_000);
    let p = file(
        "labels.fnt",
        &format!("const L = \"{long}\"\n@StartRule\nA --> rect(1000, 1) split(x) {{ {{ ~1: B(index) }}* }}\nB(i) --> label(L + i) X\n"),
    );
    fails_with(build(&p, &["--max-memory", "16M"]), "fnt::budget_memory", &["labels", "rule chain: A"]);
}

#[test]
fn long_prints_on_many_shapes_stop_at_the_print_cap() {
    let long = "x".repeat(10_000);
    let p = file(
        "prints.fnt",
        &format!(
            "const L = \"{long}\"\n@StartRule\nA --> rect(1000, 1) split(x) {{ {{ ~0.1: B }}* }}\nB --> print(L) X\n"
        ),
    );
    fails_with(
        run(&["tree", p.to_str().unwrap(), "--stats", "--max-memory", "16M"]),
        "fnt::budget_memory",
        &["prints"],
    );
}

/// The `print:` lines of a run's stderr, in order.
fn prints(err: &str) -> Vec<&str> {
    err.lines().filter(|l| l.starts_with("print: ")).collect()
}

/// Prints stream as the derivation makes them (the first, breadth-first phase, then each
/// subtree in pending order): the same lines in the same order on one thread and on two.
#[test]
fn prints_stream_in_the_same_order_on_one_and_two_threads() {
    let p = file(
        "print_order.fnt",
        "@StartRule\nLot --> print(\"lot\") rect(40, 40) split(x) { { 1: Row(index) }* }\n\
         Row(i) --> print(\"row \" + i) split(z) { { 1: Cell(i, index) }* }\n\
         Cell(i, j) --> print(\"cell \" + i + \" \" + j) extrude(1) X\n",
    );
    let (rc1, one) = build(&p, &["--threads", "1"]);
    let (rc2, two) = build(&p, &["--threads", "2"]);
    assert_eq!((rc1, rc2), (0, 0), "{one}\n{two}");
    let (one, two) = (prints(&one), prints(&two));
    assert_eq!(one.len(), 1 + 40 + 1600, "every print is written once");
    assert_eq!(one, two, "prints differ between 1 and 2 threads");
    assert!(one[0].ends_with(": lot") && one[1].ends_with(": row 0"), "{:?}", &one[..2]);
    // Depth first below the first phase: a row's cells follow one another.
    let row: Vec<usize> = (0..one.len()).filter(|&i| one[i].contains(": cell 39 ")).collect();
    assert_eq!(row.len(), 40);
    assert_eq!(row[39] - row[0], 39, "the cells of row 39 are not together");
}

/// Streamed prints are out before a later failure stops the derivation (held until the
/// end, they were never shown).
#[test]
fn prints_made_before_a_failure_are_written() {
    let p = file("print_fail.fnt", "@StartRule\nA --> print(\"first\") B\nB --> s('1, '1, '1) B\n");
    let (rc, err) = build(&p, &[]);
    assert_eq!(rc, 1, "{err}");
    assert!(err.contains("fnt::budget_depth"), "{err}");
    assert_eq!(prints(&err).len(), 1, "{err}");
    assert!(prints(&err)[0].ends_with(": first"), "{err}");
}

/// A derivation that fails below the first phase writes what one thread would have: on two
/// threads the prints of the subtree groups before the failing one, then the failing one's
/// up to the error.
#[test]
fn a_failure_in_a_subtree_writes_the_same_prints_on_one_and_two_threads() {
    let p = file(
        "print_subtree_fail.fnt",
        "@StartRule\nLot --> rect(40, 40) split(x) { { 1: Row(index) }* }\n\
         Row(i) --> split(z) { { 1: Cell(i, index) }* }\n\
         Cell(i, j) --> print(\"cell \" + i + \" \" + j) Next(i, j)\n\
         Next(i, j) --> case i == 30 && j == 5: Deep else: X\n\
         Deep --> s('1, '1, '1) Deep\n",
    );
    let (rc1, one) = build(&p, &["--threads", "1"]);
    let (rc2, two) = build(&p, &["--threads", "2"]);
    assert_eq!((rc1, rc2), (1, 1), "{one}\n{two}");
    assert!(one.contains("fnt::budget_depth") && two.contains("fnt::budget_depth"), "{one}\n{two}");
    let (one, two) = (prints(&one), prints(&two));
    assert_eq!(one, two, "prints differ between 1 and 2 threads");
    assert!(one.len() > 1000 && one.len() < 1600, "{} prints", one.len());
    assert!(one.last().unwrap().ends_with(": cell 30 5"), "{:?}", one.last());
}

/// The attack report's 10 KB `print` on 2 M shapes held every line until the end. Lines
/// are now written as they come and their total is capped (a quarter of `--max-memory`),
/// so the build ends at the cap under an address-space limit well below what holding the
/// lines took, on one thread and on two. One thread writes the lines up to the cap; two
/// write those of the subtree groups before the one that crossed it (lines of later
/// groups were counted too), never more than the cap.
#[test]
fn a_big_print_on_two_million_shapes_ends_with_bounded_memory() {
    use std::io::Read;
    use std::os::unix::process::CommandExt;
    let long = "x".repeat(10_000);
    let p = file(
        "print_bomb.fnt",
        &format!(
            "const L = \"{long}\"\n@StartRule\nA --> rect(1000, 1000) split(x) {{ {{ ~1: B }}* }}\n\
             B --> split(z) {{ {{ ~0.5025: C }}* }}\nC --> print(L) X\n"
        ),
    );
    for threads in ["1", "2"] {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_fnt"));
        cmd.args(["build", p.to_str().unwrap(), "-o", p.with_extension("glb").to_str().unwrap()])
            .args(["--threads", threads])
            .env("NO_COLOR", "1")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped());
        // 768 MiB of address space: threads and allocator arenas included, the old code
        // needed over 1 GiB for the held lines alone.
        unsafe {
            cmd.pre_exec(|| {
                let lim = libc::rlimit { rlim_cur: 768 << 20, rlim_max: 768 << 20 };
                if libc::setrlimit(libc::RLIMIT_AS, &lim) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let mut child = cmd.spawn().expect("runs fnt");
        let (mut bytes, mut tail, mut buf) = (0usize, Vec::new(), vec![0u8; 1 << 16]);
        let mut err = child.stderr.take().unwrap();
        loop {
            let n = err.read(&mut buf).expect("reads stderr");
            if n == 0 {
                break;
            }
            bytes += n;
            tail.extend_from_slice(&buf[..n]);
            if tail.len() > 1 << 20 {
                tail.drain(..tail.len() - (64 << 10));
            }
        }
        let status = child.wait().unwrap();
        let tail = String::from_utf8_lossy(&tail);
        let last: Vec<&str> = tail.lines().rev().take(12).collect();
        assert_eq!(status.code(), Some(1), "{threads} threads: {status:?}\n{last:?}");
        assert!(tail.contains("fnt::budget_memory") && tail.contains("prints add up to more than 256 MiB"), "{last:?}");
        assert!(tail.contains("rule chain: A → B → C"), "{last:?}");
        let least = if threads == "1" { 255 << 20 } else { 16 << 20 };
        assert!(bytes > least && bytes < 257 << 20, "{threads} threads wrote {bytes} bytes");
    }
}

#[test]
fn values_beyond_f32_are_errors_at_their_span() {
    for (name, body, what) in [
        ("f1.fnt", "rect(1e39, 1) extrude(1) X", "the width"),
        ("f2.fnt", "rect(1, 1) extrude(1e39) X", "the height"),
        ("f3.fnt", "rect(1, 1) extrude(1) s(1e39, 1, 1) X", "beyond what a model can hold"),
        ("f4.fnt", "rect(1, 1) revolve(1, 0, 1, 1e39) X", "a height"),
        ("f5.fnt", "rect(1e38, 1e38) repeat(x, 1) { X }", "beyond what a model can hold"),
    ] {
        let p = file(name, &format!("@StartRule\nA --> {body}\n"));
        let (rc, err) = build(&p, &[]);
        assert_eq!(rc, 1, "{body}: {err}");
        assert!(err.contains("fnt::non_finite") && err.contains(what), "{body}: {err}");
        assert!(err.contains(&format!("{name}:2:")), "{body}: no span in {err}");
    }
}

#[test]
fn a_set_beyond_f32_is_refused_when_checked() {
    fails_with(
        run(&["tree", "rules/shadirvan.fnt", "--set", "pos_x=1e39", "--stats"]),
        "fnt::bad_value",
        &["pos_x=1e39", "beyond what a model can hold"],
    );
}

#[test]
fn shipped_models_are_far_inside_the_budgets() {
    for f in ["rules/shadirvan.fnt", "examples/city.fnt", "examples/kiosk.fnt"] {
        // A hundredth of the default step budget and a tenth of the memory budget.
        succeeds(run(&["tree", f, "--stats", "--max-steps", "20000", "--max-memory", "100M"]));
    }
}

/// `fnt tree --json` streams the document (2 M nodes took 6 GB as one value); the
/// stream is byte for byte the pretty-printed document.
#[test]
fn streamed_tree_json_is_the_pretty_printed_document() {
    let src = "@StartRule\nA --> rect(4, 2) split(x) { 1: B | ~1: C | 1: NIL }\nB --> label(\"b\") extrude(1) comp(f) { top: T | side: S }\nC --> X\n";
    let c = fnt::driver::compile_str("t.fnt", src, std::path::Path::new(".")).map_err(|f| f.diagnostics).unwrap();
    let params = c.params(&Default::default()).map_err(|f| f.diagnostics).unwrap();
    let d = c.derive(&params, &Default::default()).map_err(|f| f.diagnostics).unwrap();
    assert!(d.tree.nodes.len() > 5);
    let mut out = Vec::new();
    fnt::eval::report::write_json(&d.tree, &mut out).unwrap();
    let want = serde_json::to_string_pretty(&fnt::eval::report::to_json(&d.tree)).unwrap() + "\n";
    assert_eq!(String::from_utf8(out).unwrap(), want);
    let mut empty = Vec::new();
    fnt::eval::report::write_json(&fnt::eval::ShapeTree::default(), &mut empty).unwrap();
    assert_eq!(empty, b"null\n");
    // And through the binary, on a shipped model.
    let out = run_fnt(&["tree", "examples/kiosk.fnt", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
    assert!(v["children"].as_array().is_some_and(|c| !c.is_empty()));
}

/// A small step budget is shared between subtree derivers, so a model that needs a
/// fraction of it passes on two threads as on one, and one that needs more fails on both.
/// (The first deriver used to reserve all of a budget under 65 536 calls, and the second
/// failed at its first call.)
#[test]
fn a_small_step_budget_gives_the_same_answer_on_one_thread_and_two() {
    // 200 × 50 shapes, one user-function call each: 10 000 calls.
    let p = file(
        "steps_threads.fnt",
        "f(x) = x + 1\n@StartRule\nA --> rect(200, 50) split(x) { { ~1: B }* }\nB --> split(z) { { ~1: s('1, f(1), '1) X }* }\n",
    );
    let p = p.to_str().unwrap();
    for threads in ["1", "2"] {
        succeeds(run(&["tree", p, "--stats", "--max-steps", "20000", "--threads", threads]));
        fails_with(
            run(&["tree", p, "--stats", "--max-steps", "5000", "--threads", threads]),
            "fnt::budget_steps",
            &["5000"],
        );
    }
}

/// Runs `fnt` with `args` and waits at most `secs` seconds for it (a hang detector: the
/// runs below took from seconds to hours before); the exit code and stderr.
fn run_within(secs: u64, args: &[&str]) -> (i32, String) {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_fnt"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("runs fnt");
    let mut stderr = child.stderr.take().expect("piped");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stderr, &mut s).ok();
        s
    });
    let end = std::time::Instant::now() + std::time::Duration::from_secs(secs);
    let status = loop {
        if let Some(s) = child.try_wait().expect("waits") {
            break s;
        }
        if std::time::Instant::now() > end {
            child.kill().ok();
            child.wait().ok();
            panic!("fnt {args:?} still running after {secs} s");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    (status.code().unwrap_or(-1), reader.join().expect("reads stderr"))
}

/// A million wedges too thin to keep: each is cut from the circle and dropped, so no shape
/// was ever counted (3.5 s alone, minutes inside `radial(40)`, hours nested). The work
/// budget counts the pieces made, and names the flag that raises it.
#[test]
fn pieces_made_and_dropped_count_against_the_work_budget() {
    let wedges = "{ { 1e-38: Wedge }* }";
    for (name, body) in [
        ("wedges.fnt", format!("circle(2) split(angle) {wedges}")),
        ("wedges_radial40.fnt", format!("circle(2) radial(40) {{ split(angle) {wedges} }}")),
        ("wedges_nested.fnt", format!("circle(2) radial(40) {{ radial(40) {{ split(angle) {wedges} }} }}")),
        ("wedges_1e-4.fnt", "circle(2) split(angle) { { 0.0001: Wedge }* }".to_string()),
    ] {
        let p = file(name, &format!("@StartRule\nDisc --> {body}\n"));
        let (rc, err) = run_within(20, &["tree", p.to_str().unwrap(), "--stats", "--threads", "1"]);
        fails_with((rc, err.clone()), "fnt::budget_work", &["more than 16000000 pieces", "--max-shapes", "Disc"]);
        assert!(err.contains(&format!("{name}:2:")), "{body}: no span in {err}");
    }
}

/// The same budget on two threads, and a raised `--max-shapes` raises it.
#[test]
fn the_work_budget_follows_max_shapes_on_any_thread_count() {
    let p = file("wedges_flag.fnt", "@StartRule\nDisc --> circle(2) split(angle) { { 1e-38: Wedge }* }\n");
    let p = p.to_str().unwrap();
    for threads in ["1", "2"] {
        fails_with(
            run_within(20, &["tree", p, "--stats", "--max-shapes", "1000", "--threads", threads]),
            "fnt::budget_work",
            &["more than 8000 pieces"],
        );
    }
    succeeds(run_within(60, &["tree", p, "--stats", "--max-shapes", "10000000", "--threads", "1"]));
}

/// Splitting a footprint into a million kept pieces is counted as shapes, as before: it
/// passes under the default budgets and fails under a smaller shape budget, by name.
#[test]
fn a_million_kept_pieces_are_still_counted_as_shapes() {
    let p = file("tiny_rect.fnt", "@StartRule\nA --> rect(2,2) split(x) { { 1e-38: B }* }\n");
    let p = p.to_str().unwrap();
    let out = run_fnt(&["tree", p, "--stats", "--threads", "1"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let stats = String::from_utf8_lossy(&out.stdout);
    assert!(stats.lines().any(|l| l.starts_with("total") && l.contains("1000001")), "{stats}");
    fails_with(run(&["tree", p, "--stats", "--max-shapes", "500000"]), "fnt::budget_shapes", &["500000 shapes"]);
    // Boxes split into a million NILs: pieces, no shapes.
    let nil = file("tiny_nil.fnt", "@StartRule\nA --> s(2,2,2) i(\"box\") split(x) { { 1e-38: NIL }* }\n");
    succeeds(run(&["tree", nil.to_str().unwrap(), "--stats"]));
}

/// A deadline that has passed stops a derivation by name; one far away changes nothing.
#[test]
fn a_derivation_past_its_deadline_stops_and_one_in_time_is_unchanged() {
    let src = "@StartRule\nA --> rect(2,2) split(x) { { 1e-38: B }* }\n";
    let c = fnt::driver::compile_str("t.fnt", src, std::path::Path::new(".")).map_err(|f| f.diagnostics).unwrap();
    let params = c.params(&Default::default()).map_err(|f| f.diagnostics).unwrap();
    let past = fnt::eval::DeriveOptions { deadline: Some(std::time::Instant::now()), ..Default::default() };
    let f = c.derive(&params, &past).expect_err("stops");
    assert_eq!(f.diagnostics[0].code.name(), "fnt::budget_time", "{:?}", f.diagnostics);
    let small =
        "@StartRule\nA --> rect(4, 2) split(x) { 1: B | ~1: C }\nB --> extrude(1) comp(f) { top: T | side: S }\n";
    let c = fnt::driver::compile_str("t.fnt", small, std::path::Path::new(".")).map_err(|f| f.diagnostics).unwrap();
    let params = c.params(&Default::default()).map_err(|f| f.diagnostics).unwrap();
    let later = std::time::Instant::now() + std::time::Duration::from_secs(3600);
    let json = |o: &fnt::eval::DeriveOptions| {
        let d = c.derive(&params, o).map_err(|f| f.diagnostics).unwrap();
        serde_json::to_string(&fnt::eval::report::to_json(&d.tree)).unwrap()
    };
    assert_eq!(
        json(&Default::default()),
        json(&fnt::eval::DeriveOptions { deadline: Some(later), ..Default::default() })
    );
}

/// `fnt serve` derives every save: the wedges inside `radial(40)` (past 60 s before) are
/// refused on the page, by name, within seconds.
#[test]
fn serve_refuses_a_runaway_build_quickly() {
    use std::io::{Read, Write};
    let dir = std::env::temp_dir().join(format!("fnt-budgets-serve-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let f = dir.join("wedges.fnt");
    std::fs::write(&f, "@StartRule\nDisc --> circle(2) radial(40) { split(angle) { { 1e-38: Wedge }* } }\n").unwrap();
    let handle = fnt::serve::spawn(&f, "127.0.0.1:0".parse().unwrap()).expect("server starts");
    let addr = handle.addr();
    let t0 = std::time::Instant::now();
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(30))).unwrap();
    write!(s, "GET /api/model.glb HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    let reply = String::from_utf8_lossy(&raw);
    assert!(t0.elapsed() < std::time::Duration::from_secs(25), "took {:?}", t0.elapsed());
    assert!(reply.starts_with("HTTP/1.1 422"), "{reply}");
    assert!(reply.contains("fnt::budget_work") || reply.contains("fnt::budget_time"), "{reply}");
    drop(handle);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The 16x city (2.95 M tree nodes) peaks at about 680 MB: the default 1 GiB takes it, and
/// a smaller budget says what it would need and what overflowed.
#[test]
fn the_memory_estimate_of_the_16x_city_fits_the_default_budget() {
    let out = std::env::temp_dir().join(format!("fnt-budgets-c16-{}.glb", std::process::id()));
    let base = [
        "build",
        "examples/city.fnt",
        "--set",
        "blocks_x=84",
        "--set",
        "blocks_z=80",
        "--max-shapes",
        "10000000",
        "--textures",
        "none",
        "-o",
        out.to_str().unwrap(),
    ];
    succeeds(run(&base));
    let mut small = base.to_vec();
    small.extend(["--max-memory", "500M"]);
    let (rc, err) = run(&small);
    fails_with((rc, err.clone()), "fnt::budget_memory", &["needs about", "more than 500 MiB", "scene nodes"]);
    assert!(!err.contains("different sizes"), "the help names another cause: {err}");
    let _ = std::fs::remove_file(&out);
}

/// The too-many-shapes error of the 16x city names the same rule chain on one thread and
/// on two, every time (it named one of four on two threads).
#[test]
fn a_budget_error_is_the_same_bytes_on_any_thread_count() {
    let args = |threads| {
        run(&[
            "tree",
            "examples/city.fnt",
            "--set",
            "blocks_x=84",
            "--set",
            "blocks_z=80",
            "--stats",
            "--threads",
            threads,
        ])
    };
    let (rc, one) = args("1");
    fails_with((rc, one.clone()), "fnt::budget_shapes", &["rule chain"]);
    for _ in 0..3 {
        assert_eq!(args("2"), (1, one.clone()));
    }
}

/// A chain of 20 000 functions, none calling itself, is refused as too deep, not as a
/// recursion; a recursion keeps its own wording.
#[test]
fn a_deep_chain_of_functions_is_not_called_a_recursion() {
    let n = 20_000;
    let mut s: String = (0..n).map(|i| format!("f{i}(x) = f{}(x) + 1\n", i + 1)).collect();
    s.push_str(&format!("f{n}(x) = x\n@StartRule\nA --> rect(f0(1), 1) X\n"));
    let p = file("deep_chain.fnt", &s);
    let (rc, err) = build(&p, &[]);
    fails_with((rc, err.clone()), "fnt::recursion", &["nested more than 200 deep", "no function here calls itself"]);
    assert!(!err.contains("give the recursion"), "{err}");
    let r = file("recursion.fnt", "f(x) = f(x) + 1\n@StartRule\nA --> rect(f(1), 1) X\n");
    fails_with(build(&r, &[]), "fnt::recursion", &["give the recursion a case that stops it"]);
    // A helper called by a recursion at the depth limit: still a recursion.
    let h = file("helper.fnt", "h(x) = x + 1\nf(x) = f(h(x))\n@StartRule\nA --> rect(f(1), 1) X\n");
    fails_with(build(&h, &[]), "fnt::recursion", &["give the recursion"]);
}

/// An infinite colour component is refused where it is written, as NaN is (it was clamped
/// to 1 silently); a finite one past 1 still clamps.
#[test]
fn an_infinite_colour_is_refused() {
    for (name, op) in [("colorinf.fnt", "color(exp(1000), 0, 0)"), ("emissiveinf.fnt", "emissive(0, 0, -exp(1000))")] {
        let p = file(name, &format!("@StartRule\nA --> s(1,1,1) i(\"box\") {op} M\n"));
        let (rc, err) = build(&p, &[]);
        fails_with((rc, err.clone()), "fnt::color", &["finite number", "inf"]);
        assert!(err.contains(&format!("{name}:2:")), "{op}: no span in {err}");
    }
    let ok = file("colorbig.fnt", "@StartRule\nA --> s(1,1,1) i(\"box\") color(2, 0, 0) emissive(1e300, 0, 0) M\n");
    succeeds(build(&ok, &[]));
}
