//! The exit codes of every subcommand and the error type that maps onto them. An interrupted
//! run (SIGINT, SIGTERM) exits with 130 once its first output file has been written, leaving
//! every output complete (see `output.rs`).

use std::fmt;
use std::process::ExitCode;

/// SYNTCOMP convention: realizable.
pub const REALIZABLE: u8 = 10;
/// SYNTCOMP convention: unrealizable.
pub const UNREALIZABLE: u8 = 20;
/// Bad input or usage (clap also exits with 2 on usage errors).
pub const BAD_INPUT: u8 = 2;
/// A resource limit (time, BDD nodes) ended the run.
pub const LIMIT: u8 = 3;
/// A verification step failed: a bug, never the user's fault.
pub const INTERNAL: u8 = 4;
/// `simulate --start`: the start lies in no inlet of the library (stated, not a violation).
pub const NOT_COVERED: u8 = 5;

/// Why a subcommand failed.
#[derive(Debug)]
pub enum CliError {
    /// The input is wrong (message names file, line and cause).
    BadInput(String),
    /// A time or memory limit was hit.
    Limit(String),
    /// An independent check of our own result failed.
    Internal(String),
    /// A start pose outside every inlet (no guarantee holds there; not an error of the tool).
    Uncovered(String),
}

impl CliError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> ExitCode {
        ExitCode::from(match self {
            CliError::BadInput(_) => BAD_INPUT,
            CliError::Limit(_) => LIMIT,
            CliError::Internal(_) => INTERNAL,
            CliError::Uncovered(_) => NOT_COVERED,
        })
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::BadInput(m) | CliError::Limit(m) | CliError::Uncovered(m) => f.write_str(m),
            CliError::Internal(m) => write!(f, "internal check failed (please report): {m}"),
        }
    }
}

impl CliError {
    /// Bad input, or a limit when the input exceeded one the user can raise.
    pub fn of_input(limit: bool, message: String) -> CliError {
        if limit {
            CliError::Limit(message)
        } else {
            CliError::BadInput(message)
        }
    }
}

impl From<gr1::ParseError> for CliError {
    fn from(e: gr1::ParseError) -> Self {
        CliError::of_input(e.limit, e.to_string())
    }
}

impl From<abstraction::MissionError> for CliError {
    fn from(e: abstraction::MissionError) -> Self {
        CliError::of_input(e.limit, e.to_string())
    }
}

/// Reads an input file as UTF-8 text, within `--max-input-mb`; errors name the file (and
/// the line and column of a byte that is not UTF-8).
pub fn read_text(path: &std::path::Path) -> Result<String, CliError> {
    let name = path.display().to_string();
    let bytes = files::read(path).map_err(|e| gr1::ParseError::unreadable(&name, &e))?;
    Ok(gr1::error::decode_utf8(&name, &bytes)?)
}

impl From<gr1::symbolic::SynthError> for CliError {
    fn from(e: gr1::symbolic::SynthError) -> Self {
        CliError::Limit(e.to_string())
    }
}

impl From<planner::algorithm::PlanError> for CliError {
    fn from(e: planner::algorithm::PlanError) -> Self {
        use planner::algorithm::PlanError;
        match e {
            PlanError::Synthesis(e) => e.into(),
            // A name of the mission that clashes with a proposition an adaptation adds.
            PlanError::Encode(_) => CliError::BadInput(e.to_string()),
            // A strategy state without a region, or an adaptation the abstraction rejects:
            // our bug, not the user's.
            PlanError::Walk(_) | PlanError::Adapt(_) => CliError::Internal(e.to_string()),
        }
    }
}
