//! The `.slugsin` format of slugs: sections in brackets, one formula per line in Polish
//! (prefix) notation, `#` comments, and memo buffers `$ N f₀ … f_{N-1}` (value: the last
//! entry) whose entries are referenced as `? i` inside the same buffer.
//!
//! ```
//! let text = "[INPUT]\nr\n[OUTPUT]\ng\n[SYS_TRANS]\n| ! r g'\n[SYS_LIVENESS]\n$ 2 g | ? 0 r\n";
//! let spec = gr1::parse::slugsin::parse_str("ex.slugsin", text).unwrap();
//! assert_eq!(spec.variables.len(), 2);
//! assert_eq!(spec.sys_trans.len(), 1);
//! ```

use super::{SectionLine, SectionReader};
use crate::error::ParseError;
use crate::spec::{Node, NodeId, SourceLoc, Spec, VarKind};

/// Parses `.slugsin` text; `file` names it in error messages.
pub fn parse_str(file: &str, text: &str) -> Result<Spec, ParseError> {
    let mut spec = Spec::default();
    for item in SectionReader::new(file, text) {
        match item? {
            SectionLine::Declaration { kind, name, loc } => {
                declare_variable(file, &mut spec, kind, name, loc)?;
            }
            SectionLine::Formula { section, text, loc } => {
                let root = parse_formula(file, &mut spec, text, loc)?;
                super::check_section_vars(file, &spec, section, root, loc)?;
                spec.push(section, root, loc);
            }
        }
    }
    Ok(spec)
}

/// Declares a Boolean variable named by one token of an `[INPUT]` / `[OUTPUT]` line.
pub(crate) fn declare_variable(
    file: &str,
    spec: &mut Spec,
    kind: VarKind,
    name: &str,
    loc: SourceLoc,
) -> Result<(), ParseError> {
    if name.split_whitespace().count() != 1 {
        return Err(ParseError::new(
            file,
            loc,
            format!("a variable declaration must be one name, found `{name}`"),
        ));
    }
    if !is_valid_name(name) {
        return Err(ParseError::new(
            file,
            loc,
            format!(
                "`{name}` is not a valid variable name (operators, `'` and numbers are reserved)"
            ),
        ));
    }
    spec.add_variable(name, kind)
        .map_err(|e| ParseError::new(file, loc, e.to_string()))?;
    Ok(())
}

/// Whether `name` can name a variable without clashing with the Polish syntax.
pub(crate) fn is_valid_name(name: &str) -> bool {
    !name.is_empty()
        && !name.contains('\'')
        && !name.chars().any(char::is_whitespace)
        && !matches!(name, "!" | "&" | "|" | "^" | "$" | "?" | "#")
        && !name.chars().all(|c| c.is_ascii_digit())
}

enum Frame {
    /// An operator waiting for `arity` operands.
    Op {
        op: &'static str,
        args: Vec<NodeId>,
        arity: usize,
    },
    /// A memo buffer being filled.
    Memo { entries: Vec<NodeId>, size: usize },
}

/// Parses one Polish-notation formula (the whole of `text`, which starts at `loc`).
///
/// Iterative: formulas nested 100,000 levels deep parse without growing the call stack.
pub fn parse_formula(
    file: &str,
    spec: &mut Spec,
    text: &str,
    loc: SourceLoc,
) -> Result<NodeId, ParseError> {
    let mut p = Polish {
        file,
        spec,
        tokens: tokenize(text, loc),
        next: 0,
        stack: Vec::new(),
    };
    let mut result: Option<NodeId> = None;
    while let Some(&(tok, tloc)) = p.tokens.get(p.next) {
        if result.is_some() {
            let m = format!("extra token `{tok}` after a complete formula");
            return Err(ParseError::new(file, tloc, m));
        }
        p.next += 1;
        if let Some(value) = p.token(tok, tloc)? {
            result = p.deliver(value);
        }
    }
    match result {
        Some(r) if p.stack.is_empty() => Ok(r),
        _ => Err(p.incomplete(text, loc)),
    }
}

/// The state of [`parse_formula`]: the tokens, the next one, the open frames.
struct Polish<'a, 's> {
    file: &'a str,
    spec: &'s mut Spec,
    tokens: Vec<(&'a str, SourceLoc)>,
    next: usize,
    stack: Vec<Frame>,
}

impl<'a> Polish<'a, '_> {
    /// Reads one token: an operator or a `$` buffer opens a frame (`None`); a constant, a
    /// variable or a `?` reference is a value.
    fn token(&mut self, tok: &str, tloc: SourceLoc) -> Result<Option<NodeId>, ParseError> {
        let op = |op: &'static str, arity: usize| Frame::Op {
            op,
            args: Vec::with_capacity(arity),
            arity,
        };
        let frame = match tok {
            "!" => op("!", 1),
            "&" => op("&", 2),
            "|" => op("|", 2),
            "^" => op("^", 2),
            "$" => self.memo(tloc)?,
            "?" => return self.reference(tloc).map(Some),
            _ => return self.atom(tok, tloc).map(Some),
        };
        self.stack.push(frame);
        Ok(None)
    }

    /// The number after `$` or `?`.
    fn number(
        &mut self,
        after: &str,
        what: &str,
        tloc: SourceLoc,
    ) -> Result<(usize, SourceLoc), ParseError> {
        let Some(&(n, nloc)) = self.tokens.get(self.next) else {
            let m = format!("`{after}` must be followed by the buffer {what}");
            return Err(ParseError::new(self.file, tloc, m));
        };
        self.next += 1;
        let value = n.parse().map_err(|_| {
            let m = format!("`{after}` needs a buffer {what}, found `{n}`");
            ParseError::new(self.file, nloc, m)
        })?;
        Ok((value, nloc))
    }

    /// `$ n`: a memo buffer of n formulas.
    fn memo(&mut self, tloc: SourceLoc) -> Result<Frame, ParseError> {
        let (size, nloc) = self.number("$", "size", tloc)?;
        if size == 0 {
            let m = "a `$` buffer must hold at least one formula";
            return Err(ParseError::new(self.file, nloc, m));
        }
        Ok(Frame::Memo {
            entries: Vec::with_capacity(size.min(1 << 16)),
            size,
        })
    }

    /// `? i`: entry i of the innermost memo buffer.
    fn reference(&mut self, tloc: SourceLoc) -> Result<NodeId, ParseError> {
        let (idx, nloc) = self.number("?", "index", tloc)?;
        let memo = self.stack.iter().rev().find_map(|f| match f {
            Frame::Memo { entries, .. } => Some(entries),
            Frame::Op { .. } => None,
        });
        match memo {
            None => Err(ParseError::new(
                self.file,
                tloc,
                "`?` used outside of a `$` buffer",
            )),
            Some(entries) if idx >= entries.len() => Err(ParseError::new(
                self.file,
                nloc,
                format!(
                    "`? {idx}` refers to a buffer entry that is not defined yet ({} defined)",
                    entries.len()
                ),
            )),
            Some(entries) => Ok(entries[idx]),
        }
    }

    /// A constant or a (primed) variable.
    fn atom(&mut self, tok: &str, tloc: SourceLoc) -> Result<NodeId, ParseError> {
        let exprs = &mut self.spec.exprs;
        match tok {
            "1" => return Ok(exprs.constant(true)),
            "0" => return Ok(exprs.constant(false)),
            _ => {}
        }
        let (name, primed) = match tok.strip_suffix('\'') {
            Some(n) => (n, true),
            None => (tok, false),
        };
        match self.spec.variable(name) {
            Some(v) => Ok(self.spec.exprs.var(v, primed)),
            None => Err(ParseError::new(
                self.file,
                tloc,
                format!("unknown variable `{name}`"),
            )),
        }
    }

    /// Delivers a value to the enclosing frames, completing as many as possible; the whole
    /// formula once no frame is left.
    fn deliver(&mut self, mut value: NodeId) -> Option<NodeId> {
        loop {
            match self.stack.last_mut() {
                None => return Some(value),
                Some(Frame::Op { op, args, arity }) => {
                    args.push(value);
                    if args.len() < *arity {
                        return None;
                    }
                    let node = match (*op, args.as_slice()) {
                        ("!", [a]) => Node::Not(*a),
                        ("&", [a, b]) => Node::And(*a, *b),
                        ("|", [a, b]) => Node::Or(*a, *b),
                        (_, [a, b]) => Node::Xor(*a, *b),
                        _ => unreachable!("arity matches the operator"),
                    };
                    self.stack.pop();
                    value = self.spec.exprs.add(node);
                }
                Some(Frame::Memo { entries, size }) => {
                    entries.push(value);
                    if entries.len() < *size {
                        return None;
                    }
                    value = *entries.last().expect("size > 0");
                    self.stack.pop();
                }
            }
        }
    }

    /// The error of a formula that ends with frames still open.
    fn incomplete(&self, text: &str, loc: SourceLoc) -> ParseError {
        let missing = self
            .stack
            .iter()
            .map(|f| match f {
                Frame::Op { args, arity, .. } => arity - args.len(),
                Frame::Memo { entries, size } => size - entries.len(),
            })
            .sum::<usize>()
            .max(1);
        let end = SourceLoc {
            line: loc.line,
            col: loc.col + text.chars().count() as u32,
        };
        let m = format!("incomplete formula: {missing} more operand(s) expected");
        ParseError::new(self.file, end, m)
    }
}

/// Splits on whitespace, remembering each token's column.
fn tokenize(text: &str, loc: SourceLoc) -> Vec<(&str, SourceLoc)> {
    let at = |col: u32| SourceLoc {
        line: loc.line,
        col,
    };
    let mut out = Vec::new();
    let mut start: Option<(usize, u32)> = None;
    for (col, (b, c)) in (loc.col..).zip(text.char_indices()) {
        if c.is_whitespace() {
            if let Some((s, scol)) = start.take() {
                out.push((&text[s..b], at(scol)));
            }
        } else if start.is_none() {
            start = Some((b, col));
        }
    }
    if let Some((s, scol)) = start {
        out.push((&text[s..], at(scol)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::eval;

    fn spec_with(vars: &[(&str, VarKind)]) -> Spec {
        let mut s = Spec::default();
        for (n, k) in vars {
            s.add_variable(*n, *k).unwrap();
        }
        s
    }

    #[test]
    fn memo_buffers_share_nodes_and_return_last_entry() {
        let mut s = spec_with(&[("a", VarKind::Input), ("b", VarKind::Output)]);
        // $ 2 (a xor b) (?0 & a) == (a xor b) & a == a & !b
        let f = parse_formula(
            "t",
            &mut s,
            "$ 2 ^ a b & ? 0 a",
            SourceLoc { line: 1, col: 1 },
        )
        .unwrap();
        for (a, b) in [(false, false), (false, true), (true, false), (true, true)] {
            let v = eval(&s.exprs, f, |v, _| if v == 0 { a } else { b });
            assert_eq!(v, a && !b);
        }
    }

    #[test]
    fn nested_buffers_shadow_outer_ones() {
        let mut s = spec_with(&[("a", VarKind::Input), ("b", VarKind::Output)]);
        // outer ?0 = a; inner buffer: ?0 = b, then (?0 | 0) = b; outer: (?0 & inner) = a & b
        let f = parse_formula(
            "t",
            &mut s,
            "$ 2 a & ? 0 $ 2 b | ? 0 0",
            SourceLoc { line: 1, col: 1 },
        )
        .unwrap();
        let v = |a: bool, b: bool| eval(&s.exprs, f, |v, _| if v == 0 { a } else { b });
        assert!(v(true, true) && !v(true, false) && !v(false, true));
    }

    #[test]
    fn errors_have_columns() {
        let mut s = spec_with(&[("a", VarKind::Input)]);
        let loc = SourceLoc { line: 7, col: 1 };
        let e = parse_formula("f.slugsin", &mut s, "& a zz", loc).unwrap_err();
        assert_eq!((e.loc.line, e.loc.col), (7, 5));
        assert!(e.message.contains("unknown variable `zz`"));
        let e = parse_formula("f.slugsin", &mut s, "& a", loc).unwrap_err();
        assert!(e.message.contains("1 more operand"), "{e}");
        let e = parse_formula("f.slugsin", &mut s, "a a", loc).unwrap_err();
        assert!(e.message.contains("extra token"), "{e}");
        let e = parse_formula("f.slugsin", &mut s, "? 0", loc).unwrap_err();
        assert!(e.message.contains("outside"), "{e}");
        let e = parse_formula("f.slugsin", &mut s, "$ 1 ? 0", loc).unwrap_err();
        assert!(e.message.contains("not defined yet"), "{e}");
    }

    #[test]
    fn deep_nesting_does_not_overflow() {
        let mut s = spec_with(&[("a", VarKind::Input)]);
        let mut text = "! ".repeat(100_000);
        text.push('a');
        let f = parse_formula("t", &mut s, &text, SourceLoc { line: 1, col: 1 }).unwrap();
        assert!(eval(&s.exprs, f, |_, _| true));
    }

    #[test]
    fn sections_and_rules() {
        let text = "# c\n[INPUT]\nx\n[OUTPUT]\ny\n[ENV_TRANS]\ny'\n";
        let e = parse_str("s.slugsin", text).unwrap_err();
        assert_eq!(e.loc.line, 7);
        assert!(e.message.contains("primed output"), "{e}");
        let e = parse_str("s.slugsin", "[BOGUS]\n").unwrap_err();
        assert!(e.message.contains("unknown section"), "{e}");
        let e = parse_str("s.slugsin", "[INPUT]\nx\nx\n").unwrap_err();
        assert!(e.message.contains("declared twice"), "{e}");
        let s = parse_str(
            "s.slugsin",
            "[INPUT]\nx\n[ENV_INIT]\nx\n[INPUT]\nz\n[ENV_INIT]\nz\n",
        )
        .unwrap();
        assert_eq!((s.variables.len(), s.env_init.len()), (2, 2));
    }
}
