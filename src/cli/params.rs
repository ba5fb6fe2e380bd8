//! `fnt params`: the attrs (the parameter panel) and presets of a rule file, and with
//! `--lots` the attr values each lot sets.

use crate::cli::output::Out;
use crate::cli::run::{self, LotsArgs};
use clap::Args;
use fnt::driver::{self, Compiled};
use fnt::eval::Overrides;
use fnt::span::SourceMap;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `fnt params`.
#[derive(Args)]
pub struct ParamsArgs {
    /// The rule file.
    file: PathBuf,
    /// Print JSON for tools.
    #[arg(long)]
    json: bool,
    /// With --lots: also the attr values each lot's properties set, checked against
    /// @Range and @Enum.
    #[command(flatten)]
    lots: LotsArgs,
}

/// Prints the panel (and the lots' values); exit code 1 when a lot's values are refused.
pub fn run(out: &Out, args: &ParamsArgs) -> Result<(), ExitCode> {
    let c = driver::compile_file_with(&args.file, &out.read).map_err(|f| out.failure(&f))?;
    let params = c.params(&Overrides::default()).map_err(|f| out.failure(&f))?;
    match &args.lots.lots {
        None => print_params(&c, &params, args.json),
        Some(path) => return print_lot_params(out, &c, &params, &run::read_lots(out, &args.lots, path)?, args.json),
    }
    Ok(())
}

/// `fnt params`: the panel's one writer, shared with `fnt serve` (`fnt::serve::panel`).
fn print_params(c: &Compiled, params: &fnt::eval::Params, json: bool) {
    if json {
        outln!("{}", serde_json::to_string_pretty(&fnt::serve::panel::to_json(c)).unwrap_or_default());
    } else {
        out!("{}", fnt::serve::panel::to_text(c, params));
    }
}

/// `fnt params --lots`: the panel, then what each lot sets (`lots` in the JSON), each lot
/// checked as a build would check it.
fn print_lot_params(
    out: &Out,
    c: &Compiled,
    params: &fnt::eval::Params,
    lots: &fnt::lots::Lots,
    json: bool,
) -> Result<(), ExitCode> {
    let mut rows = Vec::new();
    let mut errors = Vec::new();
    for (_, who, d) in &lots.failed {
        rows.push(serde_json::json!({ "lot": who, "error": d.message }));
        errors.push(d.clone());
    }
    for lot in &lots.lots {
        let checked = fnt::lots::attr_values(lot, &c.ruleset, params).and_then(|vals| {
            let ov = Overrides { values: vals.clone(), ..Overrides::default() };
            fnt::eval::resolve(&c.ruleset, &ov).map(|_| vals).map_err(|ds| fnt::lots::named(lot, ds).remove(0))
        });
        let mut row = serde_json::json!({ "lot": lot.name(), "feature": lot.feature, "polygon": lot.part,
            "node": lot.node_name() });
        match checked {
            Ok(vals) => {
                let set: serde_json::Map<String, serde_json::Value> =
                    vals.iter().map(|(i, v)| (c.ruleset.attrs[*i as usize].name.clone(), v.to_json())).collect();
                row["attrs"] = set.into();
            }
            Err(d) => {
                row["error"] = d.message.clone().into();
                errors.push(d);
            }
        }
        rows.push(row);
    }
    if json {
        let mut panel = fnt::serve::panel::to_json(c);
        panel["lots"] = rows.into();
        outln!("{}", serde_json::to_string_pretty(&panel).unwrap_or_default());
    } else {
        out!("{}", fnt::serve::panel::to_text(c, params));
        outln!("\nlots of {} ({} of them):", lots.file, rows.len());
        for r in &rows {
            outln!("  {}: {}", r["lot"].as_str().unwrap_or_default(), lot_values(r));
        }
    }
    out.report(&SourceMap::default(), &errors);
    if errors.is_empty() {
        Ok(())
    } else {
        Err(ExitCode::from(1))
    }
}

/// A lot's row as text: the attrs it sets, `the defaults`, or its error.
fn lot_values(row: &serde_json::Value) -> String {
    match (&row["attrs"], &row["error"]) {
        (serde_json::Value::Object(m), _) if m.is_empty() => "the defaults".to_string(),
        (serde_json::Value::Object(m), _) => m
            .iter()
            .map(|(k, v)| match v.as_f64() {
                Some(n) => format!("{k} = {}", fnt::eval::value::fmt_num(n)),
                None => format!("{k} = {v}"),
            })
            .collect::<Vec<_>>()
            .join(", "),
        (_, e) => format!("error: {}", e.as_str().unwrap_or_default()),
    }
}
