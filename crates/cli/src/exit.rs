//! The exit codes of every subcommand, and the map from the pipeline's errors onto them. An
//! interrupted run (SIGINT, SIGTERM) exits with 130 once its first output file has been
//! written, leaving every output complete (see `pipeline::output`).

pub use pipeline::Error as CliError;
use std::process::ExitCode;

use pipeline::error::{REALIZABLE, UNREALIZABLE};
/// Bad input or usage (clap also exits with 2 on usage errors).
pub const BAD_INPUT: u8 = 2;
/// A resource limit (time, BDD nodes) ended the run.
pub const LIMIT: u8 = 3;
/// A verification step failed: a bug, never the user's fault.
pub const INTERNAL: u8 = 4;
/// `simulate --start`: the start lies in no inlet of the library (stated, not a violation).
pub const NOT_COVERED: u8 = 5;

/// The process exit code for an error.
pub fn code_of(e: &CliError) -> ExitCode {
    ExitCode::from(match e {
        CliError::BadInput(_) => BAD_INPUT,
        CliError::Limit(_) => LIMIT,
        CliError::Internal(_) => INTERNAL,
        CliError::Uncovered(_) => NOT_COVERED,
    })
}

/// SYNTCOMP's exit code of a verdict.
pub fn verdict(realizable: bool) -> ExitCode {
    ExitCode::from(if realizable { REALIZABLE } else { UNREALIZABLE })
}

/// The first line of a verdict, slugs' words.
pub fn verdict_word(realizable: bool) -> &'static str {
    if realizable {
        "REALIZABLE"
    } else {
        "UNREALIZABLE"
    }
}
