//! Errors of the GR(1) crate: every parse error names the file, the line and the column.

use crate::spec::SourceLoc;
use std::fmt;

/// A problem in an input file, located precisely.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    /// The file (as given by the caller; `<input>` for in-memory text).
    pub file: String,
    /// Where the problem is.
    pub loc: SourceLoc,
    /// What the problem is.
    pub message: String,
}

impl ParseError {
    /// A new error at `loc` in `file`.
    pub fn new(file: &str, loc: SourceLoc, message: impl Into<String>) -> Self {
        ParseError {
            file: file.to_string(),
            loc,
            message: message.into(),
        }
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}",
            self.file, self.loc.line, self.loc.col, self.message
        )
    }
}

impl std::error::Error for ParseError {}

/// Turns raw file bytes into text, rejecting non-UTF-8 input with the line of the first bad byte.
pub fn decode_utf8(file: &str, bytes: &[u8]) -> Result<String, ParseError> {
    match std::str::from_utf8(bytes) {
        Ok(s) => Ok(s.to_string()),
        Err(e) => {
            let good = &bytes[..e.valid_up_to()];
            let line = good.iter().filter(|&&b| b == b'\n').count() as u32 + 1;
            let col = good.iter().rev().take_while(|&&b| b != b'\n').count() as u32 + 1;
            Err(ParseError::new(
                file,
                SourceLoc { line, col },
                format!(
                    "the file is not UTF-8 text (byte 0x{:02x})",
                    bytes[e.valid_up_to()]
                ),
            ))
        }
    }
}
