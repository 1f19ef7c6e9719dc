//! The error of mission files and mission formulas: the file, the line and column, the cause.

use std::fmt;

/// A problem in a mission folder (mission.toml, the map, the spec file), located precisely.
///
/// Displays as `file:line:col: message` (`file:line: message` without a column, `file:
/// message` without a line).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MissionError {
    /// The file.
    pub file: String,
    /// 1-based line (0 when unknown).
    pub line: u32,
    /// 1-based column (0 when unknown).
    pub col: u32,
    /// The cause.
    pub message: String,
    /// An input exceeded a size limit the user can raise (exit code 3, not 2).
    pub limit: bool,
}

impl MissionError {
    /// A new error.
    pub fn new(file: impl Into<String>, line: u32, col: u32, message: impl Into<String>) -> Self {
        MissionError {
            file: file.into(),
            line,
            col,
            message: message.into(),
            limit: false,
        }
    }

    /// The error of an input file that cannot be read (`files::read`).
    pub fn unreadable(file: &str, e: &files::ReadError) -> Self {
        MissionError {
            limit: matches!(e, files::ReadError::TooLarge { .. }),
            ..MissionError::new(file, 0, 0, e.to_string())
        }
    }
}

impl fmt::Display for MissionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.col) {
            (0, _) => write!(f, "{}: {}", self.file, self.message),
            (l, 0) => write!(f, "{}:{l}: {}", self.file, self.message),
            (l, c) => write!(f, "{}:{l}:{c}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for MissionError {}

impl From<gr1::ParseError> for MissionError {
    fn from(e: gr1::ParseError) -> Self {
        MissionError {
            limit: e.limit,
            ..MissionError::new(e.file, e.loc.line, e.loc.col, e.message)
        }
    }
}
