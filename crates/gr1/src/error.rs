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
    /// The input exceeded a size limit the user can raise (exit code 3, not 2).
    pub limit: bool,
}

impl ParseError {
    /// A new error at `loc` in `file`.
    pub fn new(file: &str, loc: SourceLoc, message: impl Into<String>) -> Self {
        ParseError {
            file: file.to_string(),
            loc,
            message: message.into(),
            limit: false,
        }
    }

    /// The error of an input file that cannot be read (`files::read`), at line 0.
    pub fn unreadable(file: &str, e: &files::ReadError) -> Self {
        ParseError {
            limit: matches!(e, files::ReadError::TooLarge { .. }),
            ..ParseError::new(file, SourceLoc { line: 0, col: 0 }, e.to_string())
        }
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.loc.line, self.loc.col) {
            (0, _) => write!(f, "{}: {}", self.file, self.message),
            (line, col) => write!(f, "{}:{line}:{col}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for ParseError {}

/// Turns raw file bytes into text, rejecting non-UTF-8 input with the line and column (in
/// characters) of the first bad byte.
pub fn decode_utf8(file: &str, bytes: &[u8]) -> Result<String, ParseError> {
    match std::str::from_utf8(bytes) {
        Ok(s) => Ok(s.to_string()),
        Err(e) => {
            let good = &bytes[..e.valid_up_to()];
            let line = good.iter().filter(|&&b| b == b'\n').count() as u32 + 1;
            // The prefix is valid UTF-8: the column counts its characters on that line.
            let tail = &good[good.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1)..];
            let col =
                std::str::from_utf8(tail).map_or(tail.len(), |s| s.chars().count()) as u32 + 1;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_utf8_is_located_in_characters() {
        let mut bytes = "ab\n\u{e9}\u{2192}x".as_bytes().to_vec();
        bytes.push(0xff);
        let e = decode_utf8("f", &bytes).unwrap_err();
        assert_eq!(
            e.to_string(),
            "f:2:4: the file is not UTF-8 text (byte 0xff)"
        );
        assert_eq!(decode_utf8("f", b"ok\n").unwrap(), "ok\n");
    }
}
