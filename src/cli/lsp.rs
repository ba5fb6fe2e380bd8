//! `fnt lsp`: the language server on stdin and stdout.

use std::process::ExitCode;

/// Serves until the editor ends the session; exit code 1 when the transport fails.
pub fn run() -> Result<(), ExitCode> {
    if let Err(e) = fnt::lsp::run() {
        eprintln!("error: fnt lsp: {e}");
        return Err(ExitCode::from(1));
    }
    Ok(())
}
