//! Errors of map loading and validation.

use std::fmt;

/// Why a map was rejected. [`MapError`] adds the file and line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MapErrorKind {
    /// The file could not be read (the message says why: not found, a directory, …).
    #[error("{0}")]
    Io(String),
    /// The file is larger than the input size limit (`files::max_bytes`).
    #[error("{0}")]
    InputLimit(String),
    /// The file is not UTF-8 text: the first bad byte and its column (in characters) on the
    /// error's line.
    #[error("the file is not UTF-8 text (byte 0x{byte:02x} at column {col})")]
    NotUtf8 {
        /// The first byte that is not part of a UTF-8 character.
        byte: u8,
        /// Its 1-based column, in characters.
        col: usize,
    },
    /// The text is not valid TOML / JSON / LTLMoP, or has the wrong shape.
    #[error("syntax: {0}")]
    Syntax(String),
    /// The map has no region.
    #[error("the map has no region")]
    Empty,
    /// `scale` is not a finite positive number.
    #[error("scale must be a finite positive number, got {0}")]
    BadScale(f64),
    /// A name is not an identifier.
    #[error("invalid name `{name}`: {reason}")]
    BadName {
        /// The offending name.
        name: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// Two regions / obstacles have the same name.
    #[error("duplicate name `{name}` (first defined {first})")]
    DuplicateName {
        /// The repeated name.
        name: String,
        /// Where the first definition is (`line N` or `earlier`).
        first: String,
    },
    /// A coordinate is NaN or infinite.
    #[error("{what}: coordinate {index} is not finite")]
    NonFinite {
        /// `region `r1``, `obstacle `o2``, `boundary`, with the ring.
        what: String,
        /// Index of the point in its ring (0-based).
        index: usize,
    },
    /// A coordinate is beyond the supported range (1e9 m).
    #[error("{what}: coordinate {index} is too large (|x|, |y| must be at most 1e9 m)")]
    TooLarge {
        /// Which polygon and ring.
        what: String,
        /// Index of the point in its ring.
        index: usize,
    },
    /// Fewer than three distinct points.
    #[error("{what}: needs at least 3 distinct points, has {distinct}")]
    TooFewPoints {
        /// Which polygon and ring.
        what: String,
        /// How many distinct points it has.
        distinct: usize,
    },
    /// The polygon crosses or touches itself.
    #[error("{what}: not simple: edge {edge_a} and edge {edge_b} intersect ({segments})")]
    SelfIntersecting {
        /// Which polygon and ring.
        what: String,
        /// Index of the first edge (edge k goes from point k to point k+1).
        edge_a: usize,
        /// Index of the second edge.
        edge_b: usize,
        /// The two edges' end points, for the message.
        segments: String,
    },
    /// Zero (or negligible) area.
    #[error("{what}: has zero area")]
    ZeroArea {
        /// Which polygon and ring.
        what: String,
    },
    /// Holes misplaced (outside the polygon, crossing each other).
    #[error("{what}: invalid holes: {reason}")]
    BadHoles {
        /// Which polygon.
        what: String,
        /// geo's diagnosis.
        reason: String,
    },
    /// A region is not inside the boundary.
    #[error("region `{name}` is not inside the boundary ({area} m² outside)")]
    OutsideBoundary {
        /// The region.
        name: String,
        /// Area outside the boundary.
        area: f64,
    },
    /// Two regions overlap by positive area.
    #[error("regions `{a}` and `{b}` overlap ({area} m²); regions must partition the workspace")]
    Overlap {
        /// First region.
        a: String,
        /// Second region (the one whose entry carries the reported line).
        b: String,
        /// Area of the overlap.
        area: f64,
    },
}

/// A map error: the file, the line of the offending entry (when known) and the cause.
///
/// Displays as `file:line: cause` (or `file: cause` without a line).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct MapError {
    /// The file name (or a label such as `<string>`).
    pub file: String,
    /// 1-based line of the offending entry, if known.
    pub line: Option<usize>,
    /// The cause.
    pub kind: MapErrorKind,
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: {}", self.file, l, self.kind),
            None => write!(f, "{}: {}", self.file, self.kind),
        }
    }
}

impl MapError {
    pub(crate) fn new(file: &str, line: Option<usize>, kind: MapErrorKind) -> Self {
        MapError {
            file: file.to_string(),
            line,
            kind,
        }
    }
}

/// Errors of the geometric queries (bad query arguments, never bad maps).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum QueryError {
    /// The ellipse matrix is not symmetric positive definite, or a value is not finite.
    #[error("ellipse: {0}")]
    BadEllipse(&'static str),
    /// The polygon is not convex, degenerate, or has non-finite points.
    #[error("convex polygon: {0}")]
    BadPolygon(&'static str),
    /// A region name that the map does not have.
    #[error("unknown region `{0}`")]
    UnknownRegion(String),
    /// A region index out of range.
    #[error("region index {0} out of range")]
    BadIndex(usize),
}
