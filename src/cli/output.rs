//! What the subcommands print: `out!`/`outln!`/`err!`/`errln!`, which never panic on a closed
//! pipe or a full disk, and [`Out`], which renders diagnostics in the chosen style.

use fnt::diag::{self, Diagnostic, Style};
use fnt::driver::Failure;
use fnt::span::SourceMap;
use std::process::ExitCode;

/// `print!` that cannot panic: a closed pipe or a full disk on stdout ends the command
/// with exit code 1 (and a line on stderr, when stderr still works).
macro_rules! out {
    ($($t:tt)*) => { $crate::cli::output::write_or_exit(true, format_args!($($t)*)) };
}
/// `println!` that cannot panic (see [`out!`]).
macro_rules! outln {
    () => { $crate::cli::output::write_or_exit(true, format_args!("\n")) };
    ($($t:tt)*) => { $crate::cli::output::write_or_exit(true, format_args!("{}\n", format_args!($($t)*))) };
}
/// `eprint!` that cannot panic: an unwritable stderr ends the command with exit code 1.
macro_rules! err {
    ($($t:tt)*) => { $crate::cli::output::write_or_exit(false, format_args!($($t)*)) };
}
/// `eprintln!` that cannot panic (see [`err!`]).
macro_rules! errln {
    ($($t:tt)*) => { $crate::cli::output::write_or_exit(false, format_args!("{}\n", format_args!($($t)*))) };
}

/// Exiting here, not returning an error through every caller, is safe: nothing is left half
/// written, since an output file is complete (renamed into place) before any message about
/// it is printed.
pub fn write_or_exit(stdout: bool, args: std::fmt::Arguments) {
    use std::io::Write;
    let written =
        if stdout { std::io::stdout().lock().write_fmt(args) } else { std::io::stderr().lock().write_fmt(args) };
    if let Err(e) = written {
        // A reader that stopped early (`| head`) is not an error worth a message.
        if stdout && e.kind() != std::io::ErrorKind::BrokenPipe {
            let _ = writeln!(std::io::stderr(), "error: cannot write to stdout: {e}");
        }
        std::process::exit(1);
    }
}

/// How a subcommand reports: the diagnostics' style, and the read policy of the global
/// `--root`, `--allow-read` and `--max-read-bytes` flags.
pub struct Out {
    pub style: Style,
    pub read: fnt::fs::ReadOptions,
}

impl Out {
    pub fn report(&self, sources: &SourceMap, diags: &[Diagnostic]) {
        // Above a spinner that may be showing, not over it.
        fnt::progress::above(|| {
            for d in diags {
                err!("{}", diag::render(d, sources, self.style));
            }
        })
    }
    pub fn failure(&self, f: &Failure) -> ExitCode {
        self.report(&f.sources, &f.diagnostics);
        let n = f.diagnostics.iter().filter(|d| d.is_error()).count();
        if n > 0 {
            fnt::progress::above(|| errln!("error: {n} error{} found", if n == 1 { "" } else { "s" }));
        }
        ExitCode::from(1)
    }
}

pub fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}
