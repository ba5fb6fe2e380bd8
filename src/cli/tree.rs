//! `fnt tree`: derive the shape tree and print it as text or JSON, or its statistics.

use crate::cli::output::Out;
use crate::cli::run::{self, LotsArgs, RunArgs};
use clap::Args;
use fnt::driver::Failure;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `fnt tree`.
#[derive(Args)]
pub struct TreeArgs {
    #[command(flatten)]
    run: RunArgs,
    /// Print the tree as JSON (world-space scopes).
    #[arg(long)]
    json: bool,
    /// Print node and terminal counts per rule and the derive time instead of the tree.
    #[arg(long)]
    stats: bool,
    /// Write what `report(name, value)` collected to this JSON file: per name its
    /// count, sum, mean, min and max (summed over the lots with --lots).
    #[arg(long, value_name = "FILE")]
    report: Option<PathBuf>,
    #[command(flatten)]
    lots: LotsArgs,
}

/// One tree (no name), or one a lot (named by the lot) with --lots.
type Trees = Vec<(Option<String>, fnt::eval::Derivation)>;

/// Derives (each lot, with --lots) and prints what the flags ask for.
pub fn run(out: &Out, args: &TreeArgs) -> Result<(), ExitCode> {
    if let Some(p) = &args.report {
        fnt::export::check_json_output(p, "--report").map_err(|d| out.failure(&Failure::global(d)))?;
    }
    let (trees, dt, lots_run) = if args.lots.lots.is_some() {
        let c = run::compile(out, &args.run)?;
        let mut lr = run::derive_lots(out, &args.run, &c, &args.lots, false)?;
        let trees: Trees =
            std::mem::take(&mut lr.built).into_iter().map(|(i, d)| (Some(lr.lots.lots[i].name()), d)).collect();
        let dt = lr.seconds;
        (trees, dt, Some(lr))
    } else {
        let (_, d, dt) = run::derive(out, &args.run)?;
        (vec![(None, d)], dt, None)
    };
    if args.stats {
        print_stats(&trees, dt);
    } else if args.json {
        print_json(&trees)?;
    } else {
        for (name, d) in &trees {
            if let Some(name) = name {
                outln!("# {name}");
            }
            out!("{}", fnt::eval::report::to_text(&d.tree));
        }
    }
    if let Some(p) = &args.report {
        run::write_reports(out, p, trees.iter().map(|(_, d)| &d.tree))?;
    }
    if let Some(lr) = lots_run {
        lr.finish(out)?;
    }
    Ok(())
}

/// `--stats`: nodes and terminals per rule over every tree, the derive time and the memory.
fn print_stats(trees: &Trees, dt: f64) {
    let mut st: std::collections::BTreeMap<String, (usize, usize)> = Default::default();
    for (_, d) in trees {
        for (name, (n, t)) in fnt::eval::report::stats(&d.tree) {
            let e = st.entry(name).or_default();
            e.0 += n;
            e.1 += t;
        }
    }
    outln!("{:<32} {:>10} {:>10}", "rule", "nodes", "terminals");
    for (name, (n, t)) in &st {
        outln!("{name:<32} {n:>10} {t:>10}");
    }
    let total_t: usize = st.values().map(|v| v.1).sum();
    let nodes: usize = trees.iter().map(|(_, d)| d.tree.nodes.len()).sum();
    outln!("{:<32} {:>10} {:>10}", "total", nodes, total_t);
    outln!("derive time: {:.3} ms", dt * 1e3);
    let node = std::mem::size_of::<fnt::eval::Node>();
    let side: usize =
        trees.iter().flat_map(|(_, d)| &d.tree.polys).map(|p| std::mem::size_of_val(p) + 8 * p.outer.len()).sum();
    outln!(
        "memory: {node} bytes per node, {} bytes per node with polygons and looks",
        (node * nodes + side) / nodes.max(1)
    );
}

/// `--json`, streamed: a document of millions of nodes is never built in memory.
fn print_json(trees: &Trees) -> Result<(), ExitCode> {
    let mut w = std::io::BufWriter::new(std::io::stdout().lock());
    let written = write_trees_json(trees, &mut w).and_then(|_| std::io::Write::flush(&mut w));
    if let Err(e) = written {
        // As `outln!` does: say why, except to a reader that went away.
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            errln!("error: cannot write to stdout: {e}");
        }
        return Err(ExitCode::from(1));
    }
    Ok(())
}

/// `fnt tree --json`: the tree, or with --lots `{"lots": [{"lot": name, "tree": …}, …]}`.
fn write_trees_json(trees: &Trees, w: &mut impl std::io::Write) -> std::io::Result<()> {
    if let [(None, d)] = trees.as_slice() {
        return fnt::eval::report::write_json(&d.tree, w);
    }
    w.write_all(b"{\"lots\":[")?;
    for (i, (name, d)) in trees.iter().enumerate() {
        if i > 0 {
            w.write_all(b",")?;
        }
        write!(w, "{{\"lot\":{},\"tree\":", serde_json::Value::from(name.clone().unwrap_or_default()))?;
        fnt::eval::report::write_json(&d.tree, w)?;
        w.write_all(b"}")?;
    }
    w.write_all(b"]}\n")
}
