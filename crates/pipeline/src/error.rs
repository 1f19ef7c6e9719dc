//! The pipeline's error type: what went wrong, by whose fault. The binary maps each kind onto
//! its documented exit code (bad input 2, a limit 3, an internal failure 4, an uncovered
//! start 5); the Python bindings onto exceptions carrying the same message.

use std::fmt;

/// SYNTCOMP's exit code for a realizable spec (`dynabs gr1`, `dynabs synth`).
pub const REALIZABLE: u8 = 10;
/// SYNTCOMP's exit code for an unrealizable spec.
pub const UNREALIZABLE: u8 = 20;

/// Why a step of the pipeline failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Error {
    /// The input is wrong (message names file, line and cause).
    BadInput(String),
    /// A time or memory limit was hit (the message names the option that raises it).
    Limit(String),
    /// An independent check of our own result failed: a bug, never the user's fault.
    Internal(String),
    /// A start pose outside every inlet (no guarantee holds there; not an error of the tool).
    Uncovered(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::BadInput(m) | Error::Limit(m) | Error::Uncovered(m) => f.write_str(m),
            Error::Internal(m) => write!(f, "internal check failed (please report): {m}"),
        }
    }
}

impl std::error::Error for Error {}

impl Error {
    /// Bad input, or a limit when the input exceeded one the user can raise.
    pub fn of_input(limit: bool, message: String) -> Error {
        if limit {
            Error::Limit(message)
        } else {
            Error::BadInput(message)
        }
    }
}

impl From<gr1::ParseError> for Error {
    fn from(e: gr1::ParseError) -> Self {
        Error::of_input(e.limit, e.to_string())
    }
}

impl From<abstraction::MissionError> for Error {
    fn from(e: abstraction::MissionError) -> Self {
        Error::of_input(e.limit, e.to_string())
    }
}

impl From<gr1::symbolic::SynthError> for Error {
    fn from(e: gr1::symbolic::SynthError) -> Self {
        Error::Limit(e.to_string())
    }
}

impl From<planner::algorithm::PlanError> for Error {
    fn from(e: planner::algorithm::PlanError) -> Self {
        use planner::algorithm::PlanError;
        match e {
            PlanError::Synthesis(e) => e.into(),
            // A name of the mission that clashes with a proposition an adaptation adds.
            PlanError::Encode(_) => Error::BadInput(e.to_string()),
            // A strategy state without a region, or an adaptation the abstraction rejects:
            // our bug, not the user's.
            PlanError::Walk(_) | PlanError::Adapt(_) => Error::Internal(e.to_string()),
        }
    }
}

/// The independent explicit-state check of a strategy or counter-strategy that our engine
/// built: a failure is our bug ([`Error::Internal`]), never the user's.
pub fn checked<N: gr1::strategy::MachineNode>(
    spec: &gr1::Spec,
    machine: &gr1::strategy::Machine<N>,
    semantics: gr1::InitSemantics,
) -> Result<gr1::check::CheckReport, Error> {
    gr1::check::check(spec, machine, semantics).map_err(|e| {
        let what = match N::PLAYER {
            gr1::strategy::Player::System => "strategy",
            gr1::strategy::Player::Environment => "counter-strategy",
        };
        Error::Internal(format!("the {what} fails the explicit-state check: {e}"))
    })
}

/// Reads an input file as UTF-8 text, within the process-wide input limit
/// ([`files::set_max_bytes`]); errors name the file (and the line and column of a byte that
/// is not UTF-8).
pub fn read_text(path: &std::path::Path) -> Result<String, Error> {
    let name = path.display().to_string();
    let bytes = files::read(path).map_err(|e| gr1::ParseError::unreadable(&name, &e))?;
    Ok(gr1::error::decode_utf8(&name, &bytes)?)
}
