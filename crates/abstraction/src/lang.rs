//! The mission language: GR(1) missions written over region names, sensors and actions.
//!
//! A mission file has declarations, then statements under `assumptions:` (what the
//! environment promises) and `guarantees:` (what the robot must do). `#` starts a comment.
//!
//! ```text
//! sensors: person            # environment inputs; `level: 0...3` declares an integer
//! actions: camera            # robot outputs besides motion (optional)
//!
//! assumptions:
//!   initially r1 and not person
//!   always next(not r1) -> next(not person)
//!   always eventually not person
//! guarantees:
//!   initially heading(r1)
//!   always heading(r1) and next(r1 and person) -> next(heading(r1))
//!   always eventually r2
//! ```
//!
//! # Statements
//! Each statement starts with its temporal form:
//!
//! | form | meaning | assumptions go to | guarantees go to |
//! |---|---|---|---|
//! | `initially F` | F holds in the first state | `ENV_INIT` | `SYS_INIT` |
//! | `always F` | F holds at every step (F may use `next`) | `ENV_TRANS` | `SYS_TRANS` |
//! | `always eventually F` | F holds infinitely often (F may use `next`) | `ENV_LIVENESS` | `SYS_LIVENESS` |
//!
//! A statement continues on the following lines while a parenthesis is open or while a line
//! ends with a binary operator (`->`, `and`, `|`, …), up to a line that starts a statement
//! (`initially`, `always`) or a section.
//!
//! # Names
//! - a region name `r` means "the robot is in r": the completion proposition π_r (an
//!   environment input; the robot's motion completes when the environment says so);
//! - `heading(r)` means "the controller toward r is active": the activation proposition π_ar
//!   (a robot output), as in `always next(defect2) -> not next(heading(target1))`;
//! - sensors (inputs) and actions (outputs) as declared; integers as in structured slugs.
//!
//! # Formulas
//! The infix formulas of structured slugs ([`gr1::parse::structured`]), with words for the
//! Boolean connectives: `not` (`!`), `and` (`&`, `&&`), `or` (`|`, `||`), `^`, `->`, `<->`,
//! `true`/`false` (`TRUE`/`FALSE`), `next(F)` (also `X(F)`, or a prime `r1'` on one name),
//! integer comparisons `= != < <= > >=` and `+`. From loosest to tightest: `<->`, `->`, `or`,
//! `^`, `and`, `not`, comparisons, `+`; so `not a and b` is `(not a) and b`, and
//! `a -> b -> c` is `a -> (b -> c)`.
//!
//! ```
//! use abstraction::{ControlledAbstraction, MissionSpec, RegionId};
//! let edge = (RegionId::new(0), RegionId::new(1));
//! let abs = ControlledAbstraction::topology(["r1", "r2"], &[edge]).unwrap();
//! let text = "sensors: person\nguarantees:\n  always eventually (r2 or pesron)\n";
//! let err = MissionSpec::parse("fig1.spec", text, &abs).unwrap_err();
//! assert_eq!(err.to_string(),
//!     "fig1.spec:3:28: unknown name `pesron` (did you mean `person`?): not a region, a sensor or an action");
//! ```

use crate::encode::{Encoding, HEADING_BITS, REGION_BITS};
use crate::error::MissionError;
use crate::model::{is_valid_name, ControlledAbstraction};
use gr1::spec::{Node, NodeId, Section, SourceLoc, Spec, VarId, VarKind};

/// Who makes a promise.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// An environment assumption (`assumptions:`).
    Assumption,
    /// A system guarantee (`guarantees:`).
    Guarantee,
}

/// The temporal form of a statement.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// `initially F`.
    Initially,
    /// `always F`.
    Always,
    /// `always eventually F`.
    AlwaysEventually,
}

impl Form {
    fn keyword(self) -> &'static str {
        match self {
            Form::Initially => "initially",
            Form::Always => "always",
            Form::AlwaysEventually => "always eventually",
        }
    }

    /// The GR(1) section a statement of this form goes to.
    pub fn section(self, side: Side) -> Section {
        match (side, self) {
            (Side::Assumption, Form::Initially) => Section::EnvInit,
            (Side::Assumption, Form::Always) => Section::EnvTrans,
            (Side::Assumption, Form::AlwaysEventually) => Section::EnvLiveness,
            (Side::Guarantee, Form::Initially) => Section::SysInit,
            (Side::Guarantee, Form::Always) => Section::SysTrans,
            (Side::Guarantee, Form::AlwaysEventually) => Section::SysLiveness,
        }
    }
}

/// A declared sensor or action.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Declaration {
    /// Its name.
    pub name: String,
    /// `Some((min, max))` for an integer `name: MIN...MAX`.
    pub range: Option<(i64, i64)>,
    /// Where it was declared.
    pub loc: SourceLoc,
}

impl Declaration {
    /// The Boolean variables that store it (slugs' names for the bits of an integer).
    pub fn variable_names(&self) -> Vec<String> {
        match self.range {
            None => vec![self.name.clone()],
            Some((min, max)) => {
                let span = (max as i128 - min as i128) as u128;
                let bits = (128 - span.leading_zeros()) as usize;
                (0..bits)
                    .map(|i| match i {
                        0 => format!("{}@0.{min}.{max}", self.name),
                        _ => format!("{}@{i}", self.name),
                    })
                    .collect()
            }
        }
    }
}

/// One statement, its formula already translated to structured-slugs text over the
/// variable names of the encoded spec.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Statement {
    /// Assumption or guarantee.
    pub side: Side,
    /// `initially`, `always` or `always eventually`.
    pub form: Form,
    /// Where the statement starts.
    pub loc: SourceLoc,
    /// The formula as the user wrote it (lines joined).
    pub source: String,
    text: String,
    /// The source position of every character of `text`.
    positions: Vec<SourceLoc>,
}

/// A parsed mission specification (see the module docs for the language).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MissionSpec {
    /// The file it came from (for error messages).
    pub file: String,
    /// Environment inputs besides the completion propositions.
    pub sensors: Vec<Declaration>,
    /// Robot outputs besides the activation propositions.
    pub actions: Vec<Declaration>,
    /// The statements, in file order.
    pub statements: Vec<Statement>,
}

/// A character of the source with its position.
type Chars = Vec<(char, SourceLoc)>;

fn is_ident_start(c: char) -> bool {
    c.is_alphabetic() || c == '_'
}

/// The identifier characters of structured slugs (so the two tokenizers agree).
fn is_ident_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_' || c == '@' || c == '.'
}

/// Whether a (trimmed) line ends with a binary operator, so the statement goes on.
fn ends_with_operator(s: &str) -> bool {
    let s = s.trim_end();
    [
        "->", "<->", "&", "|", "^", "=", "<", ">", "+", "!", "~", "(",
    ]
    .iter()
    .any(|op| s.ends_with(op))
        || s.rsplit(|c: char| !is_ident_char(c))
            .next()
            .is_some_and(|w| matches!(w, "and" | "or" | "not"))
}

/// Whether a line begins a statement or a section (so it never continues the previous one).
fn starts_statement(line: &str) -> bool {
    let t = line.trim_start();
    let word: String = t.chars().take_while(|&c| is_ident_char(c)).collect();
    match word.as_str() {
        "initially" | "always" => true,
        "sensors" | "actions" | "assumptions" | "guarantees" => {
            t[word.len()..].trim_start().starts_with(':')
        }
        _ => false,
    }
}

fn paren_depth(s: &str) -> i64 {
    s.chars().fold(0, |d, c| match c {
        '(' => d + 1,
        ')' => d - 1,
        _ => d,
    })
}

/// Edit distance, for "did you mean".
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for j in 0..b.len() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != b[j]))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

fn suggestion<'a>(name: &str, known: impl Iterator<Item = &'a str>) -> String {
    let best = known
        .map(|k| (distance(name, k), k))
        .filter(|&(d, k)| d <= 2 && d < k.len())
        .min();
    match best {
        Some((_, k)) => format!(" (did you mean `{k}`?)"),
        None => String::new(),
    }
}

/// What the names of a mission refer to.
struct Vocabulary<'a> {
    abs: &'a ControlledAbstraction,
    sensors: &'a [Declaration],
    actions: &'a [Declaration],
}

impl Vocabulary<'_> {
    fn known(&self, name: &str) -> bool {
        self.abs.region_id(name).is_some()
            || self
                .sensors
                .iter()
                .chain(self.actions)
                .any(|d| d.name == name)
    }

    fn all_names(&self) -> impl Iterator<Item = &str> {
        self.abs.regions().iter().map(String::as_str).chain(
            self.sensors
                .iter()
                .chain(self.actions)
                .map(|d| d.name.as_str()),
        )
    }
}

impl MissionSpec {
    /// Parses mission text over the regions of `abs`; `file` names it in error messages.
    /// Every formula is also compiled once, so unknown names, syntax and type errors, and
    /// variables a section may not mention are all reported here, with line and column.
    pub fn parse(
        file: &str,
        text: &str,
        abs: &ControlledAbstraction,
    ) -> Result<MissionSpec, MissionError> {
        let err = |loc: SourceLoc, msg: String| MissionError::new(file, loc.line, loc.col, msg);
        // Lines without comments, as (line number, text).
        let lines: Vec<(u32, &str)> = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i as u32 + 1, l.split('#').next().unwrap_or("")))
            .collect();
        let mut mission = MissionSpec {
            file: file.to_string(),
            sensors: Vec::new(),
            actions: Vec::new(),
            statements: Vec::new(),
        };
        let mut raw: Vec<(Side, Chars)> = Vec::new();
        let mut side: Option<Side> = None;
        let mut k = 0;
        while k < lines.len() {
            let (ln, line) = lines[k];
            k += 1;
            let trimmed = line.trim();
            if trimmed.is_empty() {
                continue;
            }
            let indent = line.chars().take_while(|c| c.is_whitespace()).count() as u32;
            let loc = SourceLoc {
                line: ln,
                col: indent + 1,
            };
            let header = |name: &str| {
                trimmed
                    .strip_prefix(name)
                    .and_then(|r| r.trim_start().strip_prefix(':'))
            };
            if let Some(rest) = header("sensors") {
                let col = loc.col + (trimmed.len() - rest.len()) as u32;
                let decls = parse_declarations(file, rest, ln, col, abs, &mission)?;
                mission.sensors.extend(decls);
                continue;
            }
            if let Some(rest) = header("actions") {
                let col = loc.col + (trimmed.len() - rest.len()) as u32;
                let decls = parse_declarations(file, rest, ln, col, abs, &mission)?;
                mission.actions.extend(decls);
                continue;
            }
            if let Some(rest) = header("assumptions").or_else(|| header("guarantees")) {
                if !rest.trim().is_empty() {
                    return Err(err(
                        loc,
                        "a section header stands alone on its line; put the statements below it"
                            .into(),
                    ));
                }
                side = Some(if trimmed.starts_with("assumptions") {
                    Side::Assumption
                } else {
                    Side::Guarantee
                });
                continue;
            }
            let Some(s) = side else {
                return Err(err(
                    loc,
                    format!(
                        "`{}` is outside any section: statements go under `assumptions:` or `guarantees:`",
                        trimmed.split_whitespace().next().unwrap_or(trimmed)
                    ),
                ));
            };
            // Gather the statement's characters, over continuation lines.
            let mut chars: Chars = Vec::new();
            let push_line = |chars: &mut Chars, ln: u32, l: &str| {
                if let Some(&(_, last)) = chars.last() {
                    chars.push((
                        ' ',
                        SourceLoc {
                            line: last.line,
                            col: last.col + 1,
                        },
                    ));
                }
                let body = l.trim_end();
                let lead = body.chars().take_while(|c| c.is_whitespace()).count();
                for (c_idx, c) in body.chars().enumerate().skip(lead) {
                    chars.push((
                        c,
                        SourceLoc {
                            line: ln,
                            col: c_idx as u32 + 1,
                        },
                    ));
                }
            };
            push_line(&mut chars, ln, line);
            let mut depth = paren_depth(line);
            let mut last = line;
            while (depth > 0 || ends_with_operator(last)) && k < lines.len() {
                let (ln2, l2) = lines[k];
                if l2.trim().is_empty() {
                    k += 1;
                    continue;
                }
                if starts_statement(l2) {
                    break; // an unclosed `(` is reported where it is
                }
                k += 1;
                push_line(&mut chars, ln2, l2);
                depth += paren_depth(l2);
                last = l2;
            }
            raw.push((s, chars));
        }
        let vocab = Vocabulary {
            abs,
            sensors: &mission.sensors,
            actions: &mission.actions,
        };
        let mut statements = Vec::new();
        for (s, chars) in raw {
            statements.push(statement(file, s, &chars, &vocab)?);
        }
        if statements.is_empty() {
            return Err(MissionError::new(
                file,
                1,
                1,
                "the mission has no statement: write them under `assumptions:` or `guarantees:`",
            ));
        }
        mission.statements = statements;
        // Compile once against the abstraction: every remaining error surfaces now.
        abs.encode(&mission)?;
        Ok(mission)
    }

    /// Declares the sensors (inputs) and actions (outputs) in `spec`, with slugs' range
    /// limits for integers whose range is not a power of two.
    pub(crate) fn declare(&self, spec: &mut Spec) -> Result<(), MissionError> {
        for (decls, kind) in [
            (&self.sensors, VarKind::Input),
            (&self.actions, VarKind::Output),
        ] {
            for d in decls {
                for v in d.variable_names() {
                    spec.add_variable(v, kind).map_err(|e| {
                        MissionError::new(&self.file, d.loc.line, d.loc.col, e.to_string())
                    })?;
                }
            }
        }
        for (decls, kind) in [
            (&self.sensors, VarKind::Input),
            (&self.actions, VarKind::Output),
        ] {
            for d in decls {
                let Some((min, max)) = d.range else { continue };
                let span = (max as i128 - min as i128) as u128;
                if span.wrapping_add(1).is_power_of_two() {
                    continue;
                }
                let (init, trans) = match kind {
                    VarKind::Input => (Section::EnvInit, Section::EnvTrans),
                    VarKind::Output => (Section::SysInit, Section::SysTrans),
                };
                for (section, text) in [
                    (init, format!("{} <= {max}", d.name)),
                    (trans, format!("{}' <= {max}", d.name)),
                ] {
                    let root =
                        gr1::parse::structured::parse_formula_str(&self.file, spec, &text, d.loc)?;
                    spec.push(section, root, d.loc);
                }
            }
        }
        Ok(())
    }

    /// Compiles every statement into `spec` (whose variables must be declared), checking that
    /// each mentions only what its section allows.
    pub(crate) fn compile_into(
        &self,
        spec: &mut Spec,
        abs: &ControlledAbstraction,
    ) -> Result<(), MissionError> {
        // In the binary encoding, each statement is first checked over the one-hot names, so
        // that both encodings accept the same missions with the same messages (naming the
        // regions, not their bits).
        let mut names = match abs.resolved_encoding() {
            Encoding::Binary => {
                let mut names = Spec::default();
                self.declare(&mut names)?;
                abs.declare_as(&mut names, Encoding::OneHot)
                    .map_err(|e| MissionError::new(&self.file, 0, 0, e.to_string()))?;
                Some(names)
            }
            _ => None,
        };
        for st in &self.statements {
            let section = st.form.section(st.side);
            let root = match names.as_mut() {
                None => self.compile_statement(spec, st, &st.text, &st.positions)?,
                Some(names) => {
                    let r = self.compile_statement(names, st, &st.text, &st.positions)?;
                    check_section(&self.file, names, abs, st, section, r)?;
                    let (text, positions) = binary_text(&st.text, &st.positions, abs);
                    self.compile_statement(spec, st, &text, &positions)?
                }
            };
            check_section(&self.file, spec, abs, st, section, root)?;
            spec.push(section, root, st.loc);
        }
        Ok(())
    }

    /// Parses one statement's text (`positions`: the source position of each character).
    fn compile_statement(
        &self,
        spec: &mut Spec,
        st: &Statement,
        text: &str,
        positions: &[SourceLoc],
    ) -> Result<NodeId, MissionError> {
        let start = SourceLoc { line: 1, col: 1 };
        gr1::parse::structured::parse_formula_str(&self.file, spec, text, start).map_err(|e| {
            let i = e.loc.col.saturating_sub(1) as usize;
            let at = positions
                .get(i)
                .or(positions.last())
                .copied()
                .unwrap_or(st.loc);
            let message = e
                .message
                .replace("unknown variable", "unknown name")
                .replace("`X(…)` inside `X(…)`", "`next(…)` inside `next(…)`");
            MissionError::new(&self.file, at.line, at.col, message)
        })
    }
}

/// A statement's text for the binary encoding: each region name `r` (also `r'`) becomes
/// `(robot.region = CODE)` and each activation `a_r` becomes `(robot.heading = CODE)`, every
/// new character at the source position of the name it replaces.
fn binary_text(
    text: &str,
    positions: &[SourceLoc],
    abs: &ControlledAbstraction,
) -> (String, Vec<SourceLoc>) {
    let chars: Vec<char> = text.chars().collect();
    let targets = abs.action_targets();
    let mut out = String::with_capacity(text.len());
    let mut pos = Vec::with_capacity(positions.len());
    let at = |i: usize| {
        positions
            .get(i)
            .or(positions.last())
            .copied()
            .unwrap_or_default()
    };
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if !is_ident_start(c) || (i > 0 && is_ident_char(chars[i - 1])) {
            out.push(c);
            pos.push(at(i));
            i += 1;
            continue;
        }
        let mut end = i;
        while end < chars.len() && is_ident_char(chars[end]) {
            end += 1;
        }
        let word: String = chars[i..end].iter().collect();
        let code = match abs.region_id(&word) {
            Some(r) => Some((REGION_BITS, r)),
            None => word
                .strip_prefix("a_")
                .and_then(|r| abs.region_id(r))
                .filter(|r| targets.contains(r))
                .map(|r| (HEADING_BITS, r)),
        };
        let Some((base, r)) = code else {
            out.push_str(&word);
            pos.extend((i..end).map(at));
            i = end;
            continue;
        };
        let primed = chars.get(end) == Some(&'\'');
        let with = format!("({base}{} = {})", if primed { "'" } else { "" }, r.index());
        pos.extend(std::iter::repeat_n(at(i), with.chars().count()));
        out.push_str(&with);
        i = end + usize::from(primed);
    }
    (out, pos)
}

/// The user's name for a variable of the encoded spec.
fn display_var(spec: &Spec, abs: &ControlledAbstraction, v: VarId, primed: bool) -> String {
    let name = &spec.variables[v].name;
    let base = if let Some(r) = name
        .strip_prefix("a_")
        .filter(|r| abs.region_id(r).is_some())
    {
        format!("heading({r})")
    } else {
        name.split('@').next().unwrap_or(name).to_string()
    };
    if primed {
        format!("next({base})")
    } else {
        base
    }
}

fn check_section(
    file: &str,
    spec: &Spec,
    abs: &ControlledAbstraction,
    st: &Statement,
    section: Section,
    root: NodeId,
) -> Result<(), MissionError> {
    for id in spec.exprs.cone(&[root]) {
        let Node::Var { var, primed } = spec.exprs.node(id) else {
            continue;
        };
        let kind = spec.variables[var].kind;
        if section.allows(kind, primed) {
            continue;
        }
        let what = display_var(spec, abs, var, primed);
        let message = match (section, kind) {
            (Section::EnvInit, VarKind::Output) => format!(
                "an `initially` assumption cannot mention the robot's `{what}`: put it under `guarantees:`"
            ),
            (Section::EnvInit | Section::SysInit, _) => format!(
                "`initially` is about the first state only: `{what}` (a next value) is not allowed"
            ),
            _ => format!(
                "an assumption cannot mention the robot's next move `{what}`: the environment moves first"
            ),
        };
        return Err(MissionError::new(file, st.loc.line, st.loc.col, message));
    }
    Ok(())
}

/// The proposition of the abstraction that `name` would collide with, if any: `a_r` is the
/// activation of region `r`, `m_p_q` the memory of the move from `p` to `q`, which the
/// adaptation may add later (so the clash is reported now rather than in the middle of a run).
pub fn abstraction_clash(name: &str, regions: &[String]) -> Option<String> {
    let is_region = |r: &str| regions.iter().any(|x| x == r);
    if let Some(r) = name.strip_prefix("a_").filter(|r| is_region(r)) {
        return Some(format!(
            "the activation proposition of region `{r}` (heading({r}))"
        ));
    }
    let rest = name.strip_prefix("m_")?;
    regions.iter().find_map(|p| {
        let q = rest.strip_prefix(p.as_str())?.strip_prefix('_')?;
        is_region(q).then(|| {
            format!(
                "the memory proposition of the moves from `{p}` to `{q}` (adaptation may add it)"
            )
        })
    })
}

/// Parses `a, b, level: 0...3` (the text after `sensors:` or `actions:`).
fn parse_declarations(
    file: &str,
    text: &str,
    line: u32,
    col0: u32,
    abs: &ControlledAbstraction,
    so_far: &MissionSpec,
) -> Result<Vec<Declaration>, MissionError> {
    let mut out: Vec<Declaration> = Vec::new();
    let mut offset = 0usize;
    for item in text.split(',') {
        let lead = item.len() - item.trim_start().len();
        let col = col0 + (text[..offset + lead].chars().count()) as u32;
        offset += item.len() + 1;
        let item = item.trim();
        let loc = SourceLoc { line, col };
        let err = |msg: String| MissionError::new(file, line, col, msg);
        if item.is_empty() {
            if text.trim().is_empty() {
                break;
            }
            return Err(err("empty name in the declaration list".into()));
        }
        let (name, range) = match item.split_once(':') {
            None => (item, None),
            Some((n, r)) => {
                let n = n.trim();
                let bounds = r.split_once("...").and_then(|(a, b)| {
                    Some((a.trim().parse::<i64>().ok()?, b.trim().parse::<i64>().ok()?))
                });
                match bounds {
                    Some((min, max)) if min < max => (n, Some((min, max))),
                    Some((min, max)) => {
                        return Err(err(format!("integer `{n}: {min}...{max}` needs MIN < MAX")))
                    }
                    None => {
                        return Err(err(format!(
                            "malformed integer declaration `{item}` (expected `{n}: MIN...MAX`)"
                        )))
                    }
                }
            }
        };
        if !is_valid_name(name) {
            return Err(err(format!(
                "`{name}` is not a valid name (a letter or `_`, then letters, digits or `_`; not a keyword)"
            )));
        }
        if abs.region_id(name).is_some() {
            return Err(err(format!(
                "`{name}` is a region of the map: a region name already means \"the robot is in it\""
            )));
        }
        // (`a_REGION` is reported by the encoder; memories exist only after an adaptation.)
        if let Some(clash) =
            abstraction_clash(name, abs.regions()).filter(|_| name.starts_with("m_"))
        {
            return Err(err(format!("`{name}` is the name of {clash}: rename it")));
        }
        if so_far
            .sensors
            .iter()
            .chain(&so_far.actions)
            .chain(&out)
            .any(|d| d.name == name)
        {
            return Err(err(format!("`{name}` is declared twice")));
        }
        out.push(Declaration {
            name: name.to_string(),
            range,
            loc,
        });
    }
    Ok(out)
}

/// Reads the temporal form of a statement and translates its formula.
fn statement(
    file: &str,
    side: Side,
    chars: &Chars,
    vocab: &Vocabulary,
) -> Result<Statement, MissionError> {
    let loc = chars[0].1;
    let text: String = chars.iter().map(|c| c.0).collect();
    let word_at = |i: usize| -> (String, usize) {
        let mut j = i;
        while j < chars.len() && chars[j].0.is_whitespace() {
            j += 1;
        }
        let s = j;
        while j < chars.len() && is_ident_char(chars[j].0) {
            j += 1;
        }
        (chars[s..j].iter().map(|c| c.0).collect(), j)
    };
    let (w1, e1) = word_at(0);
    let (form, body_start) =
        match w1.as_str() {
            "initially" => (Form::Initially, e1),
            "always" => match word_at(e1) {
                (w2, e2) if w2 == "eventually" => (Form::AlwaysEventually, e2),
                _ => (Form::Always, e1),
            },
            "eventually" => return Err(MissionError::new(
                file,
                loc.line,
                loc.col,
                "`eventually` alone is not GR(1): write `always eventually F` (F infinitely often)",
            )),
            _ => {
                return Err(MissionError::new(
                    file,
                    loc.line,
                    loc.col,
                    format!(
                "a statement starts with `initially`, `always` or `always eventually`, not `{}`",
                text.split_whitespace().next().unwrap_or("")
            ),
                ))
            }
        };
    let body = &chars[body_start..];
    if body.iter().all(|c| c.0.is_whitespace()) {
        return Err(MissionError::new(
            file,
            loc.line,
            loc.col,
            format!("`{}` needs a formula", form.keyword()),
        ));
    }
    let (text, positions) = translate(file, body, vocab)?;
    Ok(Statement {
        side,
        form,
        loc,
        source: body
            .iter()
            .map(|c| c.0)
            .collect::<String>()
            .trim()
            .to_string(),
        text,
        positions,
    })
}

/// Rewrites the mission words into structured-slugs text, keeping every character's source
/// position (replacements are padded with spaces to the original length).
fn translate(
    file: &str,
    body: &[(char, SourceLoc)],
    vocab: &Vocabulary,
) -> Result<(String, Vec<SourceLoc>), MissionError> {
    let mut out: Vec<char> = Vec::with_capacity(body.len());
    let positions: Vec<SourceLoc> = body.iter().map(|c| c.1).collect();
    let err = |i: usize, msg: String| {
        let at = body[i.min(body.len() - 1)].1;
        MissionError::new(file, at.line, at.col, msg)
    };
    let skip_ws = |mut j: usize| {
        while j < body.len() && body[j].0.is_whitespace() {
            j += 1;
        }
        j
    };
    let ident_end = |mut j: usize| {
        while j < body.len() && is_ident_char(body[j].0) {
            j += 1;
        }
        j
    };
    let mut i = 0;
    while i < body.len() {
        let c = body[i].0;
        let prev_ident = i > 0 && is_ident_char(body[i - 1].0);
        if !is_ident_start(c) || prev_ident {
            out.push(c);
            i += 1;
            continue;
        }
        let end = ident_end(i);
        let word: String = body[i..end].iter().map(|c| c.0).collect();
        let replace = |out: &mut Vec<char>, with: &str, len: usize| {
            out.extend(with.chars());
            out.extend(std::iter::repeat_n(' ', len - with.chars().count()));
        };
        match word.as_str() {
            "not" => replace(&mut out, "!", 3),
            "and" => replace(&mut out, "&", 3),
            "or" => replace(&mut out, "|", 2),
            "true" => replace(&mut out, "TRUE", 4),
            "false" => replace(&mut out, "FALSE", 5),
            "TRUE" | "FALSE" => replace(&mut out, &word, word.len()),
            "next" | "X" => {
                if body.get(skip_ws(end)).map(|c| c.0) != Some('(') {
                    return Err(err(i, format!("`{word}` needs parentheses: `next(F)`")));
                }
                replace(&mut out, &word, word.len());
            }
            "always" | "eventually" | "initially" => {
                return Err(err(
                    i,
                    format!(
                    "`{word}` can only begin a statement (GR(1) has no nested temporal operators)"
                ),
                ))
            }
            "heading" => {
                let open = skip_ws(end);
                let name_start = skip_ws(open + 1);
                let name_end = ident_end(name_start);
                let close = skip_ws(name_end);
                if body.get(open).map(|c| c.0) != Some('(')
                    || name_start == name_end
                    || body.get(close).map(|c| c.0) != Some(')')
                {
                    return Err(err(i, "write `heading(REGION)`".into()));
                }
                let region: String = body[name_start..name_end].iter().map(|c| c.0).collect();
                let Some(r) = vocab.abs.region_id(&region) else {
                    return Err(err(
                        name_start,
                        format!(
                            "unknown region `{region}` in heading(…){}",
                            suggestion(&region, vocab.abs.regions().iter().map(String::as_str))
                        ),
                    ));
                };
                if !vocab.abs.action_targets().contains(&r) {
                    return Err(err(
                        name_start,
                        format!("no action of the abstraction leads to `{region}`"),
                    ));
                }
                let mut last = close + 1;
                let primed = body.get(last).map(|c| c.0) == Some('\'');
                if primed {
                    last += 1;
                }
                let with = format!("a_{region}{}", if primed { "'" } else { "" });
                replace(&mut out, &with, last - i);
                i = last;
                continue;
            }
            _ => {
                if !vocab.known(&word) {
                    return Err(err(
                        i,
                        format!(
                            "unknown name `{word}`{}: not a region, a sensor or an action",
                            suggestion(&word, vocab.all_names())
                        ),
                    ));
                }
                replace(&mut out, &word, word.len());
            }
        }
        i = end;
    }
    debug_assert_eq!(out.len(), positions.len());
    Ok((out.into_iter().collect(), positions))
}
