//! `--summary json`: one JSON object on one line of standard output.

use std::io::Write;

use serde::Serialize;
use softex_cli::CliError;

/// Print `summary` as one line of JSON on standard output.
pub fn print_json(summary: &impl Serialize) -> Result<(), CliError> {
    let line = serde_json::to_string(summary).expect("summaries serialise");
    let mut out = std::io::stdout().lock();
    writeln!(out, "{line}")
        .and_then(|()| out.flush())
        .map_err(|e| CliError::general(format!("cannot write the summary: {e}")))
}
