//! The `.structuredslugs` format (being written).

use crate::error::ParseError;
use crate::spec::{SourceLoc, Spec};

/// Parses `.structuredslugs` text.
pub fn parse_str(file: &str, _text: &str) -> Result<Spec, ParseError> {
    Err(ParseError::new(
        file,
        SourceLoc { line: 1, col: 1 },
        "structured slugs is not supported yet",
    ))
}
