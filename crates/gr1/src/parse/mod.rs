//! Parsers of the two slugs input formats into one [`Spec`].
//!
//! Both formats share the section layout (`[INPUT]`, `[OUTPUT]`, `[ENV_INIT]`, `[SYS_INIT]`,
//! `[ENV_TRANS]`, `[SYS_TRANS]`, `[ENV_LIVENESS]`, `[SYS_LIVENESS]`, each may repeat) and `#`
//! comment lines; [`SectionReader`] walks that layout, and each format parses the lines.

#[cfg(test)]
mod fuzz_regressions;
pub mod slugsin;
pub mod structured;

use crate::error::{decode_utf8, ParseError};
use crate::spec::{Node, NodeId, Section, SourceLoc, Spec, VarKind};
use std::path::Path;

/// The two input formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `.slugsin`: Polish notation, Boolean variables.
    Slugsin,
    /// `.structuredslugs`: infix notation, integer variables.
    Structured,
}

impl Format {
    /// The format of a file, from its extension (`.structuredslugs`, else `.slugsin`).
    pub fn from_path(path: &Path) -> Format {
        match path.extension().and_then(|e| e.to_str()) {
            Some("structuredslugs") => Format::Structured,
            _ => Format::Slugsin,
        }
    }
}

/// Reads and parses a specification file; the format follows from the extension.
pub fn parse_file(path: &Path) -> Result<Spec, ParseError> {
    let name = path.display().to_string();
    let bytes = files::read(path).map_err(|e| ParseError::unreadable(&name, &e))?;
    let text = decode_utf8(&name, &bytes)?;
    parse_text(&name, &text, Format::from_path(path))
}

/// Parses specification text of the given format.
pub fn parse_text(file: &str, text: &str, format: Format) -> Result<Spec, ParseError> {
    match format {
        Format::Slugsin => slugsin::parse_str(file, text),
        Format::Structured => structured::parse_str(file, text),
    }
}

/// One meaningful line of a spec file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SectionLine<'a> {
    /// A line of `[INPUT]` or `[OUTPUT]` (trimmed).
    Declaration {
        /// Input or output.
        kind: VarKind,
        /// The line's text, trimmed.
        name: &'a str,
        /// Where the text starts.
        loc: SourceLoc,
    },
    /// A line of a formula section (trimmed).
    Formula {
        /// Which section.
        section: Section,
        /// The line's text, trimmed.
        text: &'a str,
        /// Where the text starts.
        loc: SourceLoc,
    },
}

enum Current {
    None,
    Decl(VarKind),
    Formulas(Section),
}

/// Iterates over the non-empty, non-comment lines of a spec, tracking the section.
///
/// Errors on unknown sections, on text before the first section, and on a file with no
/// content at all.
pub struct SectionReader<'a> {
    file: &'a str,
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    current: Current,
    seen_content: bool,
    done: bool,
}

impl<'a> SectionReader<'a> {
    /// Starts reading `text`, which came from `file`.
    pub fn new(file: &'a str, text: &'a str) -> Self {
        SectionReader {
            file,
            lines: text.lines().enumerate(),
            current: Current::None,
            seen_content: false,
            done: false,
        }
    }
}

impl<'a> Iterator for SectionReader<'a> {
    type Item = Result<SectionLine<'a>, ParseError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        for (n, raw) in self.lines.by_ref() {
            let text = raw.trim();
            if text.is_empty() || text.starts_with('#') {
                continue;
            }
            let lead = raw.chars().take_while(|c| c.is_whitespace()).count() as u32;
            let loc = SourceLoc {
                line: n as u32 + 1,
                col: lead + 1,
            };
            self.seen_content = true;
            if text.starts_with('[') {
                let Some(name) = text.strip_prefix('[').and_then(|t| t.strip_suffix(']')) else {
                    self.done = true;
                    return Some(Err(ParseError::new(
                        self.file,
                        loc,
                        format!("malformed section header `{text}`"),
                    )));
                };
                self.current = match name.trim() {
                    "INPUT" => Current::Decl(VarKind::Input),
                    "OUTPUT" => Current::Decl(VarKind::Output),
                    other => match Section::ALL.iter().find(|s| s.header() == other) {
                        Some(&s) => Current::Formulas(s),
                        None => {
                            self.done = true;
                            return Some(Err(ParseError::new(
                                self.file,
                                loc,
                                format!(
                                    "unknown section `[{other}]` (expected INPUT, OUTPUT, ENV_INIT, SYS_INIT, ENV_TRANS, SYS_TRANS, ENV_LIVENESS or SYS_LIVENESS)"
                                ),
                            )));
                        }
                    },
                };
                continue;
            }
            return Some(Ok(match self.current {
                Current::None => {
                    self.done = true;
                    return Some(Err(ParseError::new(
                        self.file,
                        loc,
                        "text before the first section header",
                    )));
                }
                Current::Decl(kind) => SectionLine::Declaration {
                    kind,
                    name: text,
                    loc,
                },
                Current::Formulas(section) => SectionLine::Formula { section, text, loc },
            }));
        }
        self.done = true;
        if !self.seen_content {
            return Some(Err(ParseError::new(
                self.file,
                SourceLoc { line: 1, col: 1 },
                "the specification is empty (no sections)",
            )));
        }
        None
    }
}

/// Rejects variables that the section may not mention (slugs' rules, see [`Section::allows`]).
pub(crate) fn check_section_vars(
    file: &str,
    spec: &Spec,
    section: Section,
    root: NodeId,
    loc: SourceLoc,
) -> Result<(), ParseError> {
    for id in spec.exprs.cone(&[root]) {
        if let Node::Var { var, primed } = spec.exprs.node(id) {
            let v = &spec.variables[var];
            if !section.allows(v.kind, primed) {
                let what = match (v.kind, primed) {
                    (VarKind::Input, true) => "primed input",
                    (VarKind::Input, false) => "input",
                    (VarKind::Output, true) => "primed output",
                    (VarKind::Output, false) => "output",
                };
                return Err(ParseError::new(
                    file,
                    loc,
                    format!(
                        "{what} `{}{}` is not allowed in [{}]",
                        v.name,
                        if primed { "'" } else { "" },
                        section.header()
                    ),
                ));
            }
        }
    }
    Ok(())
}
