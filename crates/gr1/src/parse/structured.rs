//! The `.structuredslugs` format of slugs: the sections of `.slugsin`, but formulas in infix
//! notation and bounded integer variables, compiled to Boolean variables the way slugs'
//! `StructuredSlugsParser` compiler does.
//!
//! # Declarations
//! An `[INPUT]` / `[OUTPUT]` line is a Boolean name or an integer `x:MIN...MAX` (spaces
//! allowed, MIN ≤ MAX, bounds may be negative). The integer is stored in binary with offset MIN:
//! value = MIN + Σ bitᵢ·2ⁱ over ⌈log₂(MAX−MIN+1)⌉ bits named like slugs names them: `x@0.MIN.MAX`,
//! `x@1`, `x@2`, … (MIN = MAX gives no bit at all: x is the constant MIN). When MAX−MIN+1 is not
//! a power of two, "variable limits" x ≤ MAX are added like slugs adds them: for an input to
//! `ENV_INIT` (x) and `ENV_TRANS` (x'), for an output to `SYS_INIT` and `SYS_TRANS`.
//! All inputs are declared before all outputs (the variable order of slugs' compiled files),
//! and all declarations are read before any formula, wherever the sections are.
//!
//! # Formulas
//! Loosest to tightest binding:
//!
//! | operators | meaning | associativity |
//! |---|---|---|
//! | `<->` | equivalence | right (it is associative anyway) |
//! | `->` | implication | right: `a -> b -> c` is `a -> (b -> c)` |
//! | `\|` `\|\|` | disjunction | left |
//! | `^` | exclusive or | left |
//! | `&` `&&` | conjunction | left |
//! | `!` `~` (prefix) | negation | — |
//! | `=` `==` `!=` `<` `<=` `>` `>=` | comparison of integer expressions | not chainable |
//! | `+` | integer addition (exact: sums never overflow) | left |
//!
//! Negation binds looser than comparisons, so `!x = 3` is `!(x = 3)`; `!a & b` is `(!a) & b`.
//! Atoms: variables, primed variables `a'`, `TRUE`, `FALSE`, integer constants (`0` and `1` also
//! stand for `FALSE` and `TRUE` where a formula is expected), parentheses, and `X(…)` /
//! `next(…)`, which primes every variable inside. A line whose first token is a Polish operator
//! (`|`, `&`, `^`, `$`) is `.slugsin` text and goes to [`slugsin::parse_formula`], as slugs'
//! compiler passes such lines through; a line starting with a lone `!` is read as Polish when it
//! is valid Polish (then both readings agree) and as infix otherwise.
//!
//! Integer expressions are sums of integer variables and constants, computed exactly (every sum
//! gets as many bits as its largest value needs, so `x + y` never wraps, like slugs' compiler);
//! constants are up to 127 bits, and an out-of-range constant or sum is a parse error. There is
//! no subtraction (write `x' + 1 = x`), and Boolean variables are not numbers: `a = 1` or
//! `x & a` (x an integer) are type errors. The bits of an integer (`x@1`) may be used as Boolean
//! variables, as Polish lines do.
//!
//! The parser is iterative (shunting-yard with explicit stacks): 100,000 nested parentheses or
//! negations do not grow the call stack.
//!
//! ```
//! let text = "[INPUT]\nr\n[OUTPUT]\nroom:0...2\n[SYS_TRANS]\nr -> room' = room + 1\n";
//! let spec = gr1::parse::structured::parse_str("ex.structuredslugs", text).unwrap();
//! let names: Vec<&str> = spec.variables.iter().map(|v| v.name.as_str()).collect();
//! assert_eq!(names, ["r", "room@0.0.2", "room@1"]);
//! // The formula, plus the variable limit room' <= 2.
//! assert_eq!(spec.sys_trans.len(), 2);
//! ```

use super::{slugsin, SectionLine, SectionReader};
use crate::error::ParseError;
use crate::spec::{ExprArena, Node, NodeId, Section, SourceLoc, Spec, VarId, VarKind};
use std::collections::HashMap;

/// Parses `.structuredslugs` text; `file` names it in error messages.
pub fn parse_str(file: &str, text: &str) -> Result<Spec, ParseError> {
    let mut decls = Vec::new();
    let mut formulas = Vec::new();
    for item in SectionReader::new(file, text) {
        match item? {
            SectionLine::Declaration { kind, name, loc } => decls.push((kind, name, loc)),
            SectionLine::Formula { section, text, loc } => formulas.push((section, text, loc)),
        }
    }
    let mut p = Parser {
        file,
        spec: Spec::default(),
        syms: HashMap::new(),
        ints: Vec::new(),
    };
    for want in [VarKind::Input, VarKind::Output] {
        for &(kind, name, loc) in decls.iter().filter(|d| d.0 == want) {
            p.declare(kind, name, loc)?;
        }
    }
    for (section, text, loc) in formulas {
        let root = p.parse_line(text, loc)?;
        super::check_section_vars(file, &p.spec, section, root, loc)?;
        p.spec.push(section, root, loc);
    }
    p.add_limits();
    Ok(p.spec)
}

/// Parses one infix formula (the grammar above) over the variables already in `spec`, adding
/// its nodes to `spec.exprs`; `loc` is where `text` starts (for error positions).
///
/// Boolean variables are found by name. Integers are recognized by the bit names this parser
/// gives them (`x@0.MIN.MAX`, `x@1`, …), so `x` may be used as an integer in `text`; an integer
/// with MIN = MAX has no bit and cannot be recognized. Polish lines are not accepted here (use
/// [`slugsin::parse_formula`]), and the section rules are the caller's to check.
///
/// ```
/// use gr1::spec::{eval, SourceLoc, Spec, VarKind};
/// let mut spec = Spec::default();
/// spec.add_variable("door", VarKind::Input).unwrap();
/// for bit in ["room@0.0.2", "room@1"] {
///     spec.add_variable(bit, VarKind::Output).unwrap();
/// }
/// let loc = SourceLoc { line: 1, col: 1 };
/// let f = gr1::parse::structured::parse_formula_str("m", &mut spec, "door -> room' = 2", loc).unwrap();
/// // door, room@0, room@1, door', room@0', room@1'
/// let value = |v: usize, primed: bool| match (v, primed) {
///     (0, false) => true,
///     (2, true) => true, // room' = 0 + 2·1 = 2
///     _ => false,
/// };
/// assert!(eval(&spec.exprs, f, value));
/// let err = gr1::parse::structured::parse_formula_str("m", &mut spec, "door & wall", loc).unwrap_err();
/// assert_eq!((err.loc.col, err.message.as_str()), (8, "unknown variable `wall`"));
/// ```
pub fn parse_formula_str(
    file: &str,
    spec: &mut Spec,
    text: &str,
    loc: SourceLoc,
) -> Result<NodeId, ParseError> {
    let mut p = Parser {
        file,
        spec: std::mem::take(spec),
        syms: HashMap::new(),
        ints: Vec::new(),
    };
    p.recover_integers();
    let result = p.parse_infix(text, loc);
    *spec = p.spec;
    result
}

/// What a declared name stands for.
#[derive(Clone, Debug)]
enum Sym {
    Bool(VarId),
    Int(usize),
}

/// A declared integer variable.
#[derive(Clone, Debug)]
struct IntVar {
    bits: Vec<VarId>,
    min: i64,
    max: i64,
    kind: VarKind,
    loc: SourceLoc,
}

/// An integer expression: `offset + Σ bits[i]·2ⁱ`, where the unsigned part is at most `max`.
#[derive(Clone, Debug)]
struct IntVal {
    bits: Vec<NodeId>,
    max: u128,
    offset: i128,
}

/// A typed value on the operand stack.
#[derive(Clone, Debug)]
enum Val {
    Bool(NodeId),
    Int(IntVal),
    /// An integer literal (also `FALSE`/`TRUE` for 0/1 where a formula is expected).
    Num(i128),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Cmp {
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BinOp {
    Iff,
    Implies,
    Or,
    Xor,
    And,
    Cmp(Cmp),
    Plus,
}

impl BinOp {
    fn prec(self) -> u8 {
        match self {
            BinOp::Iff => 1,
            BinOp::Implies => 2,
            BinOp::Or => 3,
            BinOp::Xor => 4,
            BinOp::And => 5,
            BinOp::Cmp(_) => 7,
            BinOp::Plus => 8,
        }
    }
    fn right_assoc(self) -> bool {
        matches!(self, BinOp::Iff | BinOp::Implies)
    }
    fn symbol(self) -> &'static str {
        match self {
            BinOp::Iff => "<->",
            BinOp::Implies => "->",
            BinOp::Or => "|",
            BinOp::Xor => "^",
            BinOp::And => "&",
            BinOp::Cmp(Cmp::Eq) => "=",
            BinOp::Cmp(Cmp::Ne) => "!=",
            BinOp::Cmp(Cmp::Lt) => "<",
            BinOp::Cmp(Cmp::Le) => "<=",
            BinOp::Cmp(Cmp::Gt) => ">",
            BinOp::Cmp(Cmp::Ge) => ">=",
            BinOp::Plus => "+",
        }
    }
}

/// Negation binds tighter than the Boolean connectives, looser than comparisons.
const NOT_PREC: u8 = 6;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Tok<'a> {
    Ident(&'a str, bool),
    Num(i128),
    True,
    False,
    Not,
    Bin(BinOp),
    LParen,
    /// `X(` or `next(`.
    NextOpen,
    RParen,
}

fn describe(tok: Tok) -> String {
    match tok {
        Tok::Ident(n, p) => format!("`{n}{}`", if p { "'" } else { "" }),
        Tok::Num(n) => format!("`{n}`"),
        Tok::True => "`TRUE`".into(),
        Tok::False => "`FALSE`".into(),
        Tok::Not => "`!`".into(),
        Tok::Bin(b) => format!("`{}`", b.symbol()),
        Tok::LParen => "`(`".into(),
        Tok::NextOpen => "`X(`".into(),
        Tok::RParen => "`)`".into(),
    }
}

enum Op {
    Bin(BinOp, SourceLoc),
    Not(SourceLoc),
    Open { next: bool, loc: SourceLoc },
}

fn is_ident_start(c: char) -> bool {
    c.is_alphabetic() || c == '_'
}

fn is_ident_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_' || c == '@' || c == '.'
}

/// Whether a `.structuredslugs` file can declare and mention a variable named `name` (a
/// letter or `_`, then letters, digits, `_`, `@` or `.`; not `TRUE`/`FALSE`).
/// [`crate::write::structured`] needs every variable name to pass; `.slugsin` allows more
/// (any token that is not an operator or a number), so not every `.slugsin` spec has a
/// structured form.
pub fn is_valid_name(name: &str) -> bool {
    let mut chars = name.chars();
    chars.next().is_some_and(is_ident_start)
        && chars.all(is_ident_char)
        && !matches!(name, "TRUE" | "FALSE")
}

/// Number of bits needed to write `max` in binary (0 for 0).
fn bits_for(max: u128) -> usize {
    (128 - max.leading_zeros()) as usize
}

struct Parser<'f> {
    file: &'f str,
    spec: Spec,
    syms: HashMap<String, Sym>,
    ints: Vec<IntVar>,
}

impl Parser<'_> {
    fn err(&self, loc: SourceLoc, msg: impl Into<String>) -> ParseError {
        ParseError::new(self.file, loc, msg)
    }

    fn check_name(&self, name: &str, loc: SourceLoc) -> Result<(), ParseError> {
        if !is_valid_name(name) {
            return Err(self.err(
                loc,
                format!(
                    "`{name}` is not a valid variable name (a letter or `_`, then letters, digits, `_`, `@` or `.`; not TRUE/FALSE)"
                ),
            ));
        }
        if self.syms.contains_key(name) {
            return Err(self.err(loc, format!("variable `{name}` is declared twice")));
        }
        Ok(())
    }

    /// Declares one `[INPUT]` / `[OUTPUT]` line: `name` or `name:MIN...MAX`.
    fn declare(&mut self, kind: VarKind, text: &str, loc: SourceLoc) -> Result<(), ParseError> {
        let col_of = |byte: usize| SourceLoc {
            line: loc.line,
            col: loc.col + text[..byte].chars().count() as u32,
        };
        let Some(colon) = text.find(':') else {
            self.check_name(text, loc)?;
            let id = self
                .spec
                .add_variable(text, kind)
                .map_err(|e| self.err(loc, e.to_string()))?;
            self.syms.insert(text.to_string(), Sym::Bool(id));
            return Ok(());
        };
        let name = text[..colon].trim_end();
        self.check_name(name, loc)?;
        let range = &text[colon + 1..];
        let Some(dots) = range.find("...") else {
            return Err(self.err(
                col_of(colon),
                format!("malformed integer declaration `{text}` (expected `{name}:MIN...MAX`)"),
            ));
        };
        let bound = |s: &str, at: usize| -> Result<i64, ParseError> {
            let t = s.trim();
            let lead = s.len() - s.trim_start().len();
            let l = col_of(colon + 1 + at + lead);
            if t.is_empty() {
                return Err(ParseError::new(
                    self.file,
                    l,
                    format!("missing integer bound (expected `{name}:MIN...MAX`)"),
                ));
            }
            let digits = t.strip_prefix('-').unwrap_or(t);
            if digits.is_empty() || !digits.chars().all(|c| c.is_ascii_digit()) {
                return Err(ParseError::new(
                    self.file,
                    l,
                    format!("`{t}` is not an integer bound (expected `{name}:MIN...MAX`)"),
                ));
            }
            t.parse::<i64>().map_err(|_| {
                ParseError::new(
                    self.file,
                    l,
                    format!("integer bound `{t}` is out of range (at most 64 bits)"),
                )
            })
        };
        let min = bound(&range[..dots], 0)?;
        let max = bound(&range[dots + 3..], dots + 3)?;
        if min > max {
            return Err(self.err(
                loc,
                format!("empty integer range `{name}:{min}...{max}`: MIN is larger than MAX"),
            ));
        }
        let span = (max as i128 - min as i128) as u128;
        let mut bits = Vec::new();
        for i in 0..bits_for(span) {
            let bit_name = if i == 0 {
                format!("{name}@0.{min}.{max}")
            } else {
                format!("{name}@{i}")
            };
            let id = self
                .spec
                .add_variable(bit_name, kind)
                .map_err(|e| self.err(loc, e.to_string()))?;
            bits.push(id);
        }
        self.syms
            .insert(name.to_string(), Sym::Int(self.ints.len()));
        self.ints.push(IntVar {
            bits,
            min,
            max,
            kind,
            loc,
        });
        Ok(())
    }

    /// Rebuilds the integer declarations of a spec from its bit names (`x@0.MIN.MAX`, `x@1`, …).
    fn recover_integers(&mut self) {
        for (first, var) in self.spec.variables.iter().enumerate() {
            let Some((name, range)) = var.name.split_once("@0.") else {
                continue;
            };
            let parsed = range
                .split_once('.')
                .and_then(|(a, b)| Some((a.parse::<i64>().ok()?, b.parse::<i64>().ok()?)));
            let Some((min, max)) = parsed.filter(|(min, max)| min < max) else {
                continue;
            };
            let width = bits_for((max as i128 - min as i128) as u128);
            let mut bits = vec![first];
            for i in 1..width {
                match self.spec.variable(&format!("{name}@{i}")) {
                    Some(b) if self.spec.variables[b].kind == var.kind => bits.push(b),
                    _ => break,
                }
            }
            if bits.len() != width || self.syms.contains_key(name) {
                continue;
            }
            self.syms
                .insert(name.to_string(), Sym::Int(self.ints.len()));
            self.ints.push(IntVar {
                bits,
                min,
                max,
                kind: var.kind,
                loc: SourceLoc::default(),
            });
        }
    }

    /// slugs' "variable limits": x ≤ MAX for integers whose range is not a power of two.
    fn add_limits(&mut self) {
        for iv in &self.ints {
            let span = (iv.max as i128 - iv.min as i128) as u128;
            if span.wrapping_add(1).is_power_of_two() {
                continue;
            }
            for primed in [false, true] {
                let a = &mut self.spec.exprs;
                let u: Vec<NodeId> = iv.bits.iter().map(|&b| a.var(b, primed)).collect();
                let limit = const_bits(a, span);
                let root = cmp_bits(a, Cmp::Le, &u, &limit);
                let section = match (iv.kind, primed) {
                    (VarKind::Input, false) => Section::EnvInit,
                    (VarKind::Input, true) => Section::EnvTrans,
                    (VarKind::Output, false) => Section::SysInit,
                    (VarKind::Output, true) => Section::SysTrans,
                };
                self.spec.push(section, root, iv.loc);
            }
        }
    }

    /// Parses one formula line, in Polish or infix notation.
    fn parse_line(&mut self, text: &str, loc: SourceLoc) -> Result<NodeId, ParseError> {
        match text.split_whitespace().next().unwrap_or("") {
            "|" | "&" | "^" | "$" => slugsin::parse_formula(self.file, &mut self.spec, text, loc),
            // `! f` means the same in both notations when both can read it.
            "!" => match slugsin::parse_formula(self.file, &mut self.spec, text, loc) {
                Ok(root) => Ok(root),
                Err(polish) => self.parse_infix(text, loc).map_err(|infix| {
                    // Neither reading works: blame the one that got further.
                    if polish.loc.col > infix.loc.col {
                        polish
                    } else {
                        infix
                    }
                }),
            },
            _ => self.parse_infix(text, loc),
        }
    }

    fn tokenize<'t>(
        &self,
        text: &'t str,
        loc: SourceLoc,
    ) -> Result<Vec<(Tok<'t>, SourceLoc)>, ParseError> {
        let cs: Vec<(usize, char)> = text.char_indices().collect();
        let at = |i: usize| SourceLoc {
            line: loc.line,
            col: loc.col + i as u32,
        };
        let byte = |i: usize| cs.get(i).map_or(text.len(), |x| x.0);
        let peek = |i: usize| cs.get(i).map(|x| x.1);
        let mut out: Vec<(Tok<'t>, SourceLoc)> = Vec::new();
        let mut i = 0;
        while i < cs.len() {
            let c = cs[i].1;
            let start = i;
            if c.is_whitespace() {
                i += 1;
                continue;
            }
            let operand_expected = matches!(
                out.last(),
                None | Some((Tok::Not | Tok::Bin(_) | Tok::LParen | Tok::NextOpen, _))
            );
            let tok = if c.is_ascii_digit()
                || (c == '-' && operand_expected && peek(i + 1).is_some_and(|d| d.is_ascii_digit()))
            {
                i += 1;
                while peek(i).is_some_and(|d| d.is_ascii_digit()) {
                    i += 1;
                }
                let s = &text[byte(start)..byte(i)];
                if peek(i).is_some_and(is_ident_char) {
                    return Err(self.err(
                        at(start),
                        format!("malformed number `{s}{}`", peek(i).unwrap_or(' ')),
                    ));
                }
                Tok::Num(s.parse::<i128>().map_err(|_| {
                    self.err(
                        at(start),
                        format!("integer constant `{s}` is out of range (at most 127 bits)"),
                    )
                })?)
            } else if is_ident_start(c) {
                i += 1;
                while peek(i).is_some_and(is_ident_char) {
                    i += 1;
                }
                let name = &text[byte(start)..byte(i)];
                let primed = peek(i) == Some('\'');
                if primed {
                    i += 1;
                }
                let mut j = i;
                while peek(j).is_some_and(char::is_whitespace) {
                    j += 1;
                }
                match name {
                    "TRUE" if !primed => Tok::True,
                    "FALSE" if !primed => Tok::False,
                    "X" | "next" if !primed && peek(j) == Some('(') => {
                        i = j + 1;
                        Tok::NextOpen
                    }
                    _ => Tok::Ident(name, primed),
                }
            } else {
                let p1 = peek(i + 1);
                let (tok, len) = match c {
                    '!' if p1 == Some('=') => (Tok::Bin(BinOp::Cmp(Cmp::Ne)), 2),
                    '!' | '~' => (Tok::Not, 1),
                    '&' if p1 == Some('&') => (Tok::Bin(BinOp::And), 2),
                    '&' => (Tok::Bin(BinOp::And), 1),
                    '|' if p1 == Some('|') => (Tok::Bin(BinOp::Or), 2),
                    '|' => (Tok::Bin(BinOp::Or), 1),
                    '^' => (Tok::Bin(BinOp::Xor), 1),
                    '-' if p1 == Some('>') => (Tok::Bin(BinOp::Implies), 2),
                    '<' if p1 == Some('-') && peek(i + 2) == Some('>') => {
                        (Tok::Bin(BinOp::Iff), 3)
                    }
                    '<' if p1 == Some('=') => (Tok::Bin(BinOp::Cmp(Cmp::Le)), 2),
                    '<' => (Tok::Bin(BinOp::Cmp(Cmp::Lt)), 1),
                    '>' if p1 == Some('=') => (Tok::Bin(BinOp::Cmp(Cmp::Ge)), 2),
                    '>' => (Tok::Bin(BinOp::Cmp(Cmp::Gt)), 1),
                    '=' if p1 == Some('=') => (Tok::Bin(BinOp::Cmp(Cmp::Eq)), 2),
                    '=' => (Tok::Bin(BinOp::Cmp(Cmp::Eq)), 1),
                    '+' => (Tok::Bin(BinOp::Plus), 1),
                    '(' => (Tok::LParen, 1),
                    ')' => (Tok::RParen, 1),
                    '-' => {
                        return Err(self.err(
                            at(i),
                            "unknown operator `-`: subtraction is not supported (write `x'+1 = x` instead of `x' = x-1`)",
                        ))
                    }
                    '\'' => {
                        return Err(self.err(
                            at(i),
                            "unexpected `'`: only variables can be primed (write X(…) to prime a subformula)",
                        ))
                    }
                    _ => return Err(self.err(at(i), format!("unknown operator `{c}`"))),
                };
                i += len;
                tok
            };
            out.push((tok, at(start)));
        }
        Ok(out)
    }

    /// Parses an infix formula (iteratively: shunting-yard with typed operands).
    fn parse_infix(&mut self, text: &str, loc: SourceLoc) -> Result<NodeId, ParseError> {
        let toks = self.tokenize(text, loc)?;
        let mut vals: Vec<(Val, SourceLoc)> = Vec::new();
        let mut ops: Vec<Op> = Vec::new();
        let mut expect_operand = true;
        let mut next_depth = 0usize;
        for &(tok, tloc) in &toks {
            if expect_operand {
                let v = match tok {
                    Tok::Ident(name, primed) => self.atom(name, primed, next_depth > 0, tloc)?,
                    Tok::Num(n) => Val::Num(n),
                    Tok::True => Val::Bool(self.spec.exprs.constant(true)),
                    Tok::False => Val::Bool(self.spec.exprs.constant(false)),
                    Tok::Not => {
                        ops.push(Op::Not(tloc));
                        continue;
                    }
                    Tok::LParen | Tok::NextOpen => {
                        let next = tok == Tok::NextOpen;
                        if next && next_depth > 0 {
                            return Err(self.err(
                                tloc,
                                "`X(…)` inside `X(…)`: a variable cannot be primed twice",
                            ));
                        }
                        next_depth += next as usize;
                        ops.push(Op::Open { next, loc: tloc });
                        continue;
                    }
                    Tok::RParen | Tok::Bin(_) => {
                        return Err(
                            self.err(tloc, format!("missing operand before {}", describe(tok)))
                        )
                    }
                };
                vals.push((v, tloc));
                expect_operand = false;
            } else {
                match tok {
                    Tok::Bin(b) => {
                        while let Some(top) = ops.last() {
                            let pop = match *top {
                                Op::Open { .. } => false,
                                Op::Not(_) => NOT_PREC >= b.prec(),
                                Op::Bin(t, _) => {
                                    if matches!((t, b), (BinOp::Cmp(_), BinOp::Cmp(_))) {
                                        return Err(self.err(
                                            tloc,
                                            format!(
                                                "comparisons cannot be chained: `{}` after `{}` (combine them with `&`)",
                                                b.symbol(),
                                                t.symbol()
                                            ),
                                        ));
                                    }
                                    t.prec() > b.prec()
                                        || (t.prec() == b.prec() && !b.right_assoc())
                                }
                            };
                            if !pop {
                                break;
                            }
                            let op = ops.pop().expect("checked above");
                            self.apply(&mut vals, op)?;
                        }
                        ops.push(Op::Bin(b, tloc));
                        expect_operand = true;
                    }
                    Tok::RParen => loop {
                        match ops.pop() {
                            None => return Err(self.err(tloc, "unmatched `)`")),
                            Some(Op::Open { next, .. }) => {
                                next_depth -= next as usize;
                                break;
                            }
                            Some(op) => self.apply(&mut vals, op)?,
                        }
                    },
                    _ => {
                        return Err(self.err(
                            tloc,
                            format!("expected an operator before {}", describe(tok)),
                        ))
                    }
                }
            }
        }
        if expect_operand {
            let end = SourceLoc {
                line: loc.line,
                col: loc.col + text.chars().count() as u32,
            };
            let msg = match toks.last() {
                None => "empty formula".to_string(),
                Some(&(t, _)) => format!("missing operand after {}", describe(t)),
            };
            return Err(self.err(end, msg));
        }
        while let Some(op) = ops.pop() {
            if let Op::Open { next, loc } = op {
                let what = if next { "X(" } else { "(" };
                return Err(self.err(loc, format!("unclosed `{what}`")));
            }
            self.apply(&mut vals, op)?;
        }
        let (v, vloc) = vals.pop().expect("a complete formula leaves one value");
        debug_assert!(vals.is_empty());
        self.as_formula(v, vloc, "the formula")
    }

    /// A variable occurrence.
    fn atom(
        &mut self,
        name: &str,
        primed: bool,
        in_next: bool,
        loc: SourceLoc,
    ) -> Result<Val, ParseError> {
        if primed && in_next {
            return Err(self.err(
                loc,
                format!("`{name}'` is primed inside X(…): a variable cannot be primed twice"),
            ));
        }
        let primed = primed || in_next;
        let a = &mut self.spec.exprs;
        match self.syms.get(name) {
            Some(&Sym::Bool(v)) => Ok(Val::Bool(a.var(v, primed))),
            Some(&Sym::Int(i)) => {
                let iv = &self.ints[i];
                let bits: Vec<NodeId> = iv.bits.iter().map(|&b| a.var(b, primed)).collect();
                let max = if bits.is_empty() {
                    0
                } else {
                    (1u128 << bits.len()) - 1
                };
                Ok(Val::Int(IntVal {
                    bits,
                    max,
                    offset: iv.min as i128,
                }))
            }
            // The Boolean bits of integers (`x@1`) may be named directly, as in Polish lines.
            None => match self.spec.variable(name) {
                Some(v) => Ok(Val::Bool(self.spec.exprs.var(v, primed))),
                None => Err(self.err(loc, format!("unknown variable `{name}`"))),
            },
        }
    }

    fn as_formula(&mut self, v: Val, loc: SourceLoc, what: &str) -> Result<NodeId, ParseError> {
        match v {
            Val::Bool(n) => Ok(n),
            Val::Num(0) => Ok(self.spec.exprs.constant(false)),
            Val::Num(1) => Ok(self.spec.exprs.constant(true)),
            Val::Num(n) => Err(self.err(
                loc,
                format!("{what} is the number {n}, not a formula (only 0 and 1 stand for FALSE and TRUE)"),
            )),
            Val::Int(_) => Err(self.err(
                loc,
                format!("{what} is an integer expression, not a formula (compare it with `=`, `<`, …)"),
            )),
        }
    }

    fn as_integer(&self, v: Val, loc: SourceLoc, what: &str) -> Result<IntVal, ParseError> {
        match v {
            Val::Int(i) => Ok(i),
            Val::Num(n) => Ok(IntVal {
                bits: Vec::new(),
                max: 0,
                offset: n,
            }),
            Val::Bool(_) => Err(self.err(
                loc,
                format!("{what} is a Boolean formula, not an integer expression"),
            )),
        }
    }

    fn apply(&mut self, vals: &mut Vec<(Val, SourceLoc)>, op: Op) -> Result<(), ParseError> {
        match op {
            Op::Not(l) => {
                let (v, vl) = vals.pop().expect("`!` has its operand");
                let b = self.as_formula(v, vl, "the operand of `!`")?;
                let n = self.spec.exprs.not(b);
                vals.push((Val::Bool(n), l));
            }
            Op::Bin(b, l) => {
                let (rv, rl) = vals.pop().expect("a binary operator has two operands");
                let (lv, ll) = vals.pop().expect("a binary operator has two operands");
                let v = self.binary(b, l, lv, ll, rv, rl)?;
                vals.push((v, ll));
            }
            Op::Open { .. } => unreachable!("parentheses are not applied"),
        }
        Ok(())
    }

    fn binary(
        &mut self,
        b: BinOp,
        oploc: SourceLoc,
        lv: Val,
        ll: SourceLoc,
        rv: Val,
        rl: SourceLoc,
    ) -> Result<Val, ParseError> {
        let sym = b.symbol();
        let overflow = |p: &Self| {
            p.err(
                oploc,
                format!("integer overflow in `{sym}`: the values exceed 127 bits"),
            )
        };
        match b {
            BinOp::Plus => {
                if let (Val::Num(x), Val::Num(y)) = (&lv, &rv) {
                    return x
                        .checked_add(*y)
                        .map(Val::Num)
                        .ok_or_else(|| overflow(self));
                }
                let x = self.as_integer(lv, ll, &format!("the left operand of `{sym}`"))?;
                let y = self.as_integer(rv, rl, &format!("the right operand of `{sym}`"))?;
                let offset = x
                    .offset
                    .checked_add(y.offset)
                    .ok_or_else(|| overflow(self))?;
                let max = x.max.checked_add(y.max).ok_or_else(|| overflow(self))?;
                let bits = adder(&mut self.spec.exprs, &x.bits, &y.bits, bits_for(max));
                Ok(Val::Int(IntVal { bits, max, offset }))
            }
            BinOp::Cmp(c) => {
                let x = self.as_integer(lv, ll, &format!("the left operand of `{sym}`"))?;
                let y = self.as_integer(rv, rl, &format!("the right operand of `{sym}`"))?;
                // x.offset + X  c  y.offset + Y  ⟺  X  c  Y + d  with d = y.offset − x.offset.
                let d = y
                    .offset
                    .checked_sub(x.offset)
                    .ok_or_else(|| overflow(self))?;
                let a = &mut self.spec.exprs;
                let shifted = |a: &mut ExprArena, v: &IntVal, k: u128| {
                    let max = v.max.checked_add(k)?;
                    let kb = const_bits(a, k);
                    Some(adder(a, &v.bits, &kb, bits_for(max)))
                };
                let (l, r) = if d >= 0 {
                    (Some(x.bits.clone()), shifted(a, &y, d as u128))
                } else {
                    (shifted(a, &x, d.unsigned_abs()), Some(y.bits.clone()))
                };
                let (Some(l), Some(r)) = (l, r) else {
                    return Err(overflow(self));
                };
                Ok(Val::Bool(cmp_bits(&mut self.spec.exprs, c, &l, &r)))
            }
            _ => {
                let x = self.as_formula(lv, ll, &format!("the left operand of `{sym}`"))?;
                let y = self.as_formula(rv, rl, &format!("the right operand of `{sym}`"))?;
                let a = &mut self.spec.exprs;
                Ok(Val::Bool(match b {
                    BinOp::Iff => a.iff(x, y),
                    BinOp::Implies => a.implies(x, y),
                    BinOp::Or => a.or(x, y),
                    BinOp::Xor => a.xor(x, y),
                    _ => a.and(x, y),
                }))
            }
        }
    }
}

// ---- Bit-vector circuits, folding constants (integer constants become constant bits). ----

fn konst(a: &ExprArena, x: NodeId) -> Option<bool> {
    match a.node(x) {
        Node::Const(b) => Some(b),
        _ => None,
    }
}

fn k_not(a: &mut ExprArena, x: NodeId) -> NodeId {
    match a.node(x) {
        Node::Const(b) => a.constant(!b),
        Node::Not(y) => y,
        _ => a.not(x),
    }
}

fn k_and(a: &mut ExprArena, x: NodeId, y: NodeId) -> NodeId {
    k_lattice(a, x, y, false)
}

fn k_or(a: &mut ExprArena, x: NodeId, y: NodeId) -> NodeId {
    k_lattice(a, x, y, true)
}

/// `x ∧ y` (`dominant` false) or `x ∨ y` (`dominant` true), folding constants: the dominant
/// constant absorbs, the other one is the identity.
fn k_lattice(a: &mut ExprArena, x: NodeId, y: NodeId, dominant: bool) -> NodeId {
    match (konst(a, x), konst(a, y)) {
        (Some(c), _) | (_, Some(c)) if c == dominant => a.constant(dominant),
        (Some(_), _) => y,
        (_, Some(_)) => x,
        _ if x == y => x,
        _ if dominant => a.or(x, y),
        _ => a.and(x, y),
    }
}

fn k_xor(a: &mut ExprArena, x: NodeId, y: NodeId) -> NodeId {
    k_parity(a, x, y, false)
}

fn k_iff(a: &mut ExprArena, x: NodeId, y: NodeId) -> NodeId {
    k_parity(a, x, y, true)
}

/// `x ⊕ y` (`iff` false) or `x ↔ y` (`iff` true), folding constants: `iff` is the identity
/// constant, the other one negates.
fn k_parity(a: &mut ExprArena, x: NodeId, y: NodeId, iff: bool) -> NodeId {
    match (konst(a, x), konst(a, y)) {
        (Some(c), _) if c == iff => y,
        (_, Some(c)) if c == iff => x,
        (Some(_), _) => k_not(a, y),
        (_, Some(_)) => k_not(a, x),
        _ if x == y => a.constant(iff),
        _ if iff => a.iff(x, y),
        _ => a.xor(x, y),
    }
}

/// The binary digits of `k`, least significant first.
fn const_bits(a: &mut ExprArena, k: u128) -> Vec<NodeId> {
    (0..bits_for(k))
        .map(|i| a.constant((k >> i) & 1 == 1))
        .collect()
}

/// x + y on `width` bits (a ripple-carry adder; `width` must hold the largest sum).
fn adder(a: &mut ExprArena, x: &[NodeId], y: &[NodeId], width: usize) -> Vec<NodeId> {
    let f = a.constant(false);
    let mut carry = f;
    let mut out = Vec::with_capacity(width);
    for i in 0..width {
        let xi = x.get(i).copied().unwrap_or(f);
        let yi = y.get(i).copied().unwrap_or(f);
        let h = k_xor(a, xi, yi);
        out.push(k_xor(a, h, carry));
        let both = k_and(a, xi, yi);
        let prop = k_and(a, h, carry);
        carry = k_or(a, both, prop);
    }
    out
}

/// x < y on unsigned bit vectors (zero-extended to the same width).
fn less_than(a: &mut ExprArena, x: &[NodeId], y: &[NodeId]) -> NodeId {
    let f = a.constant(false);
    let mut lt = f;
    for i in 0..x.len().max(y.len()) {
        let xi = x.get(i).copied().unwrap_or(f);
        let yi = y.get(i).copied().unwrap_or(f);
        let nx = k_not(a, xi);
        let here = k_and(a, nx, yi);
        let same = k_iff(a, xi, yi);
        let below = k_and(a, same, lt);
        lt = k_or(a, here, below);
    }
    lt
}

fn cmp_bits(a: &mut ExprArena, c: Cmp, x: &[NodeId], y: &[NodeId]) -> NodeId {
    match c {
        Cmp::Eq | Cmp::Ne => {
            let f = a.constant(false);
            let mut eq = a.constant(true);
            for i in 0..x.len().max(y.len()) {
                let xi = x.get(i).copied().unwrap_or(f);
                let yi = y.get(i).copied().unwrap_or(f);
                let same = k_iff(a, xi, yi);
                eq = k_and(a, eq, same);
            }
            if c == Cmp::Eq {
                eq
            } else {
                k_not(a, eq)
            }
        }
        Cmp::Lt => less_than(a, x, y),
        Cmp::Gt => less_than(a, y, x),
        Cmp::Le => {
            let g = less_than(a, y, x);
            k_not(a, g)
        }
        Cmp::Ge => {
            let l = less_than(a, x, y);
            k_not(a, l)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::eval;

    const FILE: &str = "t.structuredslugs";

    fn parse(text: &str) -> Spec {
        parse_str(FILE, text).unwrap_or_else(|e| panic!("{e}"))
    }

    fn err(text: &str) -> ParseError {
        match parse_str(FILE, text) {
            Ok(_) => panic!("expected an error for {text:?}"),
            Err(e) => e,
        }
    }

    /// An assignment of every (variable, primed) pair: bit `2 * var + primed` of `mask`.
    struct Env<'a> {
        spec: &'a Spec,
        mask: u64,
    }

    impl Env<'_> {
        fn bit(&self, var: VarId, primed: bool) -> bool {
            (self.mask >> (2 * var + primed as usize)) & 1 == 1
        }
        /// A Boolean variable, `a` or `a'`.
        fn b(&self, name: &str) -> bool {
            let (n, p) = name.strip_suffix('\'').map_or((name, false), |n| (n, true));
            self.bit(self.spec.variable(n).expect("declared"), p)
        }
        /// An integer variable `x` (or `x'`) decoded like slugs: MIN + Σ bitᵢ·2ⁱ.
        fn i(&self, name: &str) -> i128 {
            let (n, p) = name.strip_suffix('\'').map_or((name, false), |n| (n, true));
            let mut min = None;
            let mut value = 0i128;
            for (v, var) in self.spec.variables.iter().enumerate() {
                let Some(rest) = var.name.strip_prefix(&format!("{n}@")) else {
                    continue;
                };
                let mut parts = rest.split('.');
                let i: u32 = parts.next().unwrap().parse().unwrap();
                if i == 0 {
                    min = Some(parts.next().unwrap().parse::<i128>().unwrap());
                }
                if self.bit(v, p) {
                    value += 1 << i;
                }
            }
            min.expect("an integer with bits") + value
        }
    }

    /// Checks `formula` (in `[SYS_TRANS]`) against `expected` on every assignment.
    fn check(decls: &str, formula: &str, expected: impl Fn(&Env) -> bool) {
        let spec = parse(&format!("{decls}\n[SYS_TRANS]\n{formula}\n"));
        let root = spec.sys_trans[0].root;
        let n = spec.variables.len();
        assert!(2 * n <= 16, "too many variables for an exhaustive check");
        for mask in 0..1u64 << (2 * n) {
            let env = Env { spec: &spec, mask };
            let got = eval(&spec.exprs, root, |v, p| env.bit(v, p));
            assert_eq!(got, expected(&env), "`{formula}` on assignment {mask:#b}");
        }
    }

    const ABC: &str = "[OUTPUT]\na\nb\nc";

    #[test]
    fn boolean_operators_mean_what_they_say() {
        type Case = (&'static str, fn(&Env) -> bool);
        let cases: &[Case] = &[
            ("a & b", |e| e.b("a") && e.b("b")),
            ("a && b", |e| e.b("a") && e.b("b")),
            ("a | b", |e| e.b("a") || e.b("b")),
            ("a || b", |e| e.b("a") || e.b("b")),
            ("a ^ b", |e| e.b("a") ^ e.b("b")),
            ("a -> b", |e| !e.b("a") || e.b("b")),
            ("a <-> b", |e| e.b("a") == e.b("b")),
            ("!a", |e| !e.b("a")),
            ("~a", |e| !e.b("a")),
            ("TRUE", |_| true),
            ("FALSE", |_| false),
            ("1", |_| true),
            ("0 | a", |e| e.b("a")),
            ("a'", |e| e.b("a'")),
            ("(a)", |e| e.b("a")),
            ("X(a & !b)", |e| e.b("a'") && !e.b("b'")),
            ("next( a ) | b", |e| e.b("a'") || e.b("b")),
        ];
        for (f, want) in cases {
            check(ABC, f, want);
        }
    }

    #[test]
    fn precedence_and_associativity() {
        type Case = (&'static str, fn(&Env) -> bool);
        let cases: &[Case] = &[
            ("a | b & c", |e| e.b("a") || (e.b("b") && e.b("c"))),
            ("a & b | c", |e| (e.b("a") && e.b("b")) || e.b("c")),
            ("!a & b", |e| !e.b("a") && e.b("b")),
            ("!a | b", |e| !e.b("a") || e.b("b")),
            ("! a & b", |e| !e.b("a") && e.b("b")),
            ("!(a & b)", |e| !(e.b("a") && e.b("b"))),
            ("a ^ b | c", |e| (e.b("a") ^ e.b("b")) || e.b("c")),
            ("a | b ^ c", |e| e.b("a") || (e.b("b") ^ e.b("c"))),
            ("a ^ b & c", |e| e.b("a") ^ (e.b("b") && e.b("c"))),
            ("a -> b -> c", |e| !e.b("a") || !e.b("b") || e.b("c")),
            ("a -> b <-> c", |e| (!e.b("a") || e.b("b")) == e.b("c")),
            ("a <-> b -> c", |e| e.b("a") == (!e.b("b") || e.b("c"))),
            ("a | b -> c", |e| !(e.b("a") || e.b("b")) || e.b("c")),
            ("a -> b & c", |e| !e.b("a") || (e.b("b") && e.b("c"))),
            ("a ^ b ^ c", |e| e.b("a") ^ e.b("b") ^ e.b("c")),
            ("! ! a", |e| e.b("a")),
            // Polish lines pass through.
            ("| a & b c", |e| e.b("a") || (e.b("b") && e.b("c"))),
            ("! | a b", |e| !(e.b("a") || e.b("b"))),
            ("& a' ! b", |e| e.b("a'") && !e.b("b")),
            ("^ a 1", |e| !e.b("a")),
            ("$ 2 | a b & ? 0 c", |e| (e.b("a") || e.b("b")) && e.b("c")),
            ("! a", |e| !e.b("a")),
        ];
        for (f, want) in cases {
            check(ABC, f, want);
        }
    }

    const XY: &str = "[OUTPUT]\nx:0...5\ny : 2 ... 9";

    #[test]
    fn integer_expressions_are_exact() {
        type Case = (&'static str, fn(&Env) -> bool);
        let cases: &[Case] = &[
            ("x + y = 7", |e| e.i("x") + e.i("y") == 7),
            ("x' <= x + 1", |e| e.i("x'") <= e.i("x") + 1),
            ("x + 3 > y", |e| e.i("x") + 3 > e.i("y")),
            ("x != y", |e| e.i("x") != e.i("y")),
            ("x < y'", |e| e.i("x") < e.i("y'")),
            ("x >= 4", |e| e.i("x") >= 4),
            ("y == 2", |e| e.i("y") == 2),
            // Beyond the declared ranges: x's bits reach 7, y's 9; sums never overflow.
            ("x + y + 1 >= 16", |e| e.i("x") + e.i("y") + 1 >= 16),
            ("x + x + y' + y = 37", |e| {
                2 * e.i("x") + e.i("y'") + e.i("y") == 37
            }),
            ("x' + 1 = x", |e| e.i("x'") + 1 == e.i("x")),
            ("3 = x", |e| e.i("x") == 3),
            ("x + 1 = 2 + y", |e| e.i("x") + 1 == 2 + e.i("y")),
            ("(x + 1) + (y + 2) < 3 + 4 + x'", |e| {
                e.i("x") + e.i("y") + 3 < 7 + e.i("x'")
            }),
            ("!x = 3", |e| e.i("x") != 3),
            ("!x = 3 & y = 4", |e| e.i("x") != 3 && e.i("y") == 4),
            ("x = 1 | y > 5 -> x' = y", |e| {
                !(e.i("x") == 1 || e.i("y") > 5) || e.i("x'") == e.i("y")
            }),
            ("X(x = y + 1)", |e| e.i("x'") == e.i("y'") + 1),
            ("2 + 3 = 5", |_| true),
            ("x = 100", |_| false),
            ("x < 100000000000000000000000000000", |_| true),
            ("y > 1", |_| true),
            ("x + 170141183460469231731687303715884105000 > 0", |_| true),
        ];
        for (f, want) in cases {
            check(XY, f, want);
        }
    }

    #[test]
    fn negative_ranges() {
        let d = "[OUTPUT]\nx:-3...3";
        check(d, "x = -3", |e| e.i("x") == -3);
        check(d, "x + 3 = 0", |e| e.i("x") == -3);
        check(d, "x < -1", |e| e.i("x") < -1);
        check(d, "x + x = -6 + x'", |e| 2 * e.i("x") == -6 + e.i("x'"));
        let s = parse(d);
        assert_eq!(s.variables[0].name, "x@0.-3.3");
    }

    #[test]
    fn integer_encoding_and_names() {
        let s = parse("[OUTPUT]\nroom:0...2\nlevel: 3...107\none:5...5\nquad:0...3\n[INPUT]\nb\n");
        let names: Vec<&str> = s.variables.iter().map(|v| v.name.as_str()).collect();
        // Inputs come first (slugs' order), then outputs in declaration order.
        assert_eq!(
            names,
            [
                "b",
                "room@0.0.2",
                "room@1",
                "level@0.3.107",
                "level@1",
                "level@2",
                "level@3",
                "level@4",
                "level@5",
                "level@6",
                "quad@0.0.3",
                "quad@1"
            ]
        );
        assert_eq!(s.variables[0].kind, VarKind::Input);
        assert!(s.variables[1..].iter().all(|v| v.kind == VarKind::Output));
        // A one-value range has no bits: x is the constant MIN.
        check("[OUTPUT]\none:5...5\na", "one = 5", |_| true);
        check("[OUTPUT]\none:5...5\na", "one' + 1 = 5 | a", |e| e.b("a"));
        check("[OUTPUT]\none:0...0\na", "one < 1 & a", |e| e.b("a"));
    }

    #[test]
    fn variable_limits_go_where_slugs_puts_them() {
        let s = parse("[INPUT]\ni:0...4\nj:0...3\n[OUTPUT]\no:2...4\n");
        // i (5 values) and o (3 values) need limits, j (4 values) does not.
        assert_eq!(s.env_init.len(), 1);
        assert_eq!(s.env_trans.len(), 1);
        assert_eq!(s.sys_init.len(), 1);
        assert_eq!(s.sys_trans.len(), 1);
        assert!(s.env_liveness.is_empty() && s.sys_liveness.is_empty());
        assert_eq!(s.env_init[0].loc.line, 2);
        let i_bits: Vec<VarId> = (0..3).collect();
        let o_bits: Vec<VarId> = vec![5, 6];
        for mask in 0..1u64 << (2 * s.variables.len()) {
            let bit = |v: VarId, p: bool| (mask >> (2 * v + p as usize)) & 1 == 1;
            let value = |bits: &[VarId], p: bool| {
                bits.iter()
                    .enumerate()
                    .map(|(k, &v)| (bit(v, p) as u32) << k)
                    .sum::<u32>()
            };
            let ev = |c: &[crate::spec::Clause]| eval(&s.exprs, c[0].root, bit);
            assert_eq!(ev(&s.env_init), value(&i_bits, false) <= 4);
            assert_eq!(ev(&s.env_trans), value(&i_bits, true) <= 4);
            assert_eq!(ev(&s.sys_init), value(&o_bits, false) <= 2);
            assert_eq!(ev(&s.sys_trans), value(&o_bits, true) <= 2);
        }
        assert_eq!(
            s.first_disallowed_occurrence(),
            None,
            "limits respect the sections' variable rules"
        );
    }

    #[test]
    fn declarations_may_follow_the_formulas() {
        let s = parse("[SYS_TRANS]\ng' -> x = 1\n[OUTPUT]\ng\n[INPUT]\nx:0...1\n");
        assert_eq!(s.variables.len(), 2);
        assert_eq!(s.variables[0].name, "x@0.0.1");
        assert_eq!(s.sys_trans.len(), 1);
    }

    /// The error of `formula` in `[SYS_TRANS]` on line 4 (after a, b outputs, x, y integers).
    fn formula_err(formula: &str) -> ParseError {
        err(&format!(
            "[OUTPUT]\na\nb\nx:0...5\ny:0...3\n[SYS_TRANS]\n{formula}\n"
        ))
    }

    #[test]
    fn errors_name_line_and_column() {
        let cases: &[(&str, u32, &str)] = &[
            ("a & zz", 5, "unknown variable `zz`"),
            ("  (a & b", 3, "unclosed `(`"),
            ("X(a & b", 1, "unclosed `X(`"),
            ("a & b)", 6, "unmatched `)`"),
            ("a &", 4, "missing operand after `&`"),
            ("a & | b", 5, "missing operand before `|`"),
            ("()", 2, "missing operand before `)`"),
            ("a b", 3, "expected an operator before `b`"),
            ("a (b)", 3, "expected an operator before `(`"),
            ("a * b", 3, "unknown operator `*`"),
            ("x - 1 = y", 3, "subtraction is not supported"),
            ("(a & b)' ", 8, "only variables can be primed"),
            ("a = b", 1, "left operand of `=` is a Boolean formula"),
            ("x = a", 5, "right operand of `=` is a Boolean formula"),
            ("x + a' = 1", 5, "right operand of `+` is a Boolean formula"),
            ("x & a", 1, "left operand of `&` is an integer expression"),
            ("!x", 2, "operand of `!` is an integer expression"),
            ("x + 1", 1, "the formula is an integer expression"),
            ("2 | a", 1, "the number 2, not a formula"),
            ("x < y < 3", 7, "comparisons cannot be chained"),
            ("x < y + 1 >= 3", 11, "comparisons cannot be chained"),
            ("X(a')", 3, "primed twice"),
            ("X(x' = 1)", 3, "primed twice"),
            (
                "x = 1000000000000000000000000000000000000000000",
                5,
                "out of range",
            ),
            ("x = 3y", 5, "malformed number"),
            (
                "x + 170141183460469231731687303715884105727 + 1 = 0",
                45,
                "integer overflow in `+`",
            ),
            (
                "x < -170141183460469231731687303715884105727 + -2 + y",
                46,
                "integer overflow in `+`",
            ),
            ("& a", 4, "1 more operand"),
            ("! | a zz", 7, "unknown variable `zz`"),
            ("! a & zz", 7, "unknown variable `zz`"),
            ("! a b", 5, "expected an operator before `b`"),
            ("| a zz", 5, "unknown variable `zz`"),
        ];
        for &(formula, col, msg) in cases {
            let e = formula_err(formula);
            assert_eq!((e.loc.line, e.loc.col), (7, col), "`{formula}`: {e}");
            assert!(e.message.contains(msg), "`{formula}`: {e}");
            assert!(
                e.to_string().starts_with(&format!("{FILE}:7:{col}: ")),
                "{e}"
            );
        }
    }

    #[test]
    fn declaration_errors() {
        let cases: &[(&str, u32, &str)] = &[
            ("[INPUT]\nx:5...3\n", 1, "empty integer range `x:5...3`"),
            ("[INPUT]\nx:0..3\n", 2, "malformed integer declaration"),
            ("[INPUT]\nx:a...3\n", 3, "`a` is not an integer bound"),
            (
                "[INPUT]\nx: 0 ... 9999999999999999999999\n",
                10,
                "out of range",
            ),
            ("[INPUT]\n  x:0...\n", 9, "missing integer bound"),
            ("[INPUT]\n3x\n", 1, "not a valid variable name"),
            ("[INPUT]\nTRUE\n", 1, "not a valid variable name"),
            ("[INPUT]\na b\n", 1, "not a valid variable name"),
            ("[INPUT]\nx\n[OUTPUT]\nx:0...3\n", 1, "declared twice"),
            ("[INPUT]\nx:0...1\n[OUTPUT]\nx\n", 1, "declared twice"),
            ("[INPUT]\nx@1\n[OUTPUT]\nx:0...3\n", 1, "declared twice"),
        ];
        for &(text, col, msg) in cases {
            let e = err(text);
            assert_eq!(e.loc.col, col, "{text:?}: {e}");
            assert!(e.message.contains(msg), "{text:?}: {e}");
        }
    }

    #[test]
    fn section_rules_apply() {
        let e = err("[INPUT]\ni\n[OUTPUT]\no:0...3\n[ENV_TRANS]\ni' -> o' = 1\n");
        assert_eq!(e.loc.line, 6);
        assert!(e.message.contains("primed output"), "{e}");
        let e = err("[INPUT]\ni:0...3\n[ENV_INIT]\nX(i = 1)\n");
        assert!(e.message.contains("primed input"), "{e}");
        let e = err("[BOGUS]\n");
        assert!(e.message.contains("unknown section"), "{e}");
        let s = parse("[INPUT]\ni\n[ENV_LIVENESS]\ni'\n[SYS_LIVENESS]\n! i\n");
        assert_eq!((s.env_liveness.len(), s.sys_liveness.len()), (1, 1));
    }

    #[test]
    fn deep_formulas_do_not_overflow_the_stack() {
        const N: usize = 100_000;
        let decls = "[OUTPUT]\na\nx:0...3";
        let mut infix_nots = "!".repeat(N);
        infix_nots.push('a');
        let mut polish_nots = "! ".repeat(N);
        polish_nots.push('a');
        let parens = format!("{}a & x' = 2{}", "(".repeat(N), ")".repeat(N));
        let mixed = format!("{}a{}", "!(".repeat(N), ")".repeat(N));
        let nexts = format!("X({}x < 2 & a{})", "(".repeat(N), ")".repeat(N));
        for (f, want) in [
            (&infix_nots, true),
            (&polish_nots, true),
            (&parens, true),
            (&mixed, true),
            (&nexts, false),
        ] {
            let s = parse(&format!("{decls}\n[SYS_TRANS]\n{f}\n"));
            let root = s.sys_trans[0].root;
            // a = 1, x = 2 (bit 1), a' = 1, x' = 2.
            let v = eval(&s.exprs, root, |v, _| v != 1);
            assert_eq!(v, want, "{}…", &f[..20]);
        }
        // A long sum: widths grow with the bound of the sum, not with the number of terms.
        let sum = format!("{} = {}", vec!["x"; 300].join(" + "), 2 * 300);
        check(decls, &sum, |e| e.i("x") == 2);
        let e = formula_err(&format!("{}a", "(".repeat(N)));
        assert!(e.message.contains("unclosed"), "{e}");
    }
}
