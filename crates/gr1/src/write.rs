//! Writers of a [`Spec`] back to slugs' formats, so the reference tool can check any spec
//! dynabs builds.
//!
//! Formulas whose DAG shares subformulas are written with a `$ N …` memo buffer (linear in
//! the DAG's size); tree-shaped ones are written plainly. Both writers are iterative, so
//! arbitrarily deep formulas are fine.
//!
//! ```
//! let text = "[INPUT]\nr\n[OUTPUT]\ng\n[SYS_TRANS]\n$ 2 ^ r g' & ? 0 ! ? 0\n";
//! let spec = gr1::parse::slugsin::parse_str("in", text).unwrap();
//! let out = gr1::write::slugsin(&spec);
//! let again = gr1::parse::slugsin::parse_str("out", &out).unwrap();
//! assert_eq!(again.variables, spec.variables);
//! assert_eq!(again.sys_trans.len(), 1);
//! ```

use crate::spec::{Node, NodeId, Section, Spec, VarKind};
use std::fmt::Write as _;

/// The spec in `.slugsin` layout (Polish notation).
pub fn slugsin(spec: &Spec) -> String {
    write_spec(spec, Style::Polish)
}

/// The spec in `.structuredslugs` layout: infix where a formula is a tree, Polish (which the
/// structured format passes through) where it shares subformulas.
pub fn structured(spec: &Spec) -> String {
    write_spec(spec, Style::Infix)
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Style {
    Polish,
    Infix,
}

fn write_spec(spec: &Spec, style: Style) -> String {
    let mut out = String::new();
    for (header, kind) in [("INPUT", VarKind::Input), ("OUTPUT", VarKind::Output)] {
        let _ = writeln!(out, "[{header}]");
        for v in spec.variables.iter().filter(|v| v.kind == kind) {
            let _ = writeln!(out, "{}", v.name);
        }
        out.push('\n');
    }
    for section in Section::ALL {
        let clauses = spec.section(section);
        if clauses.is_empty() {
            continue;
        }
        let _ = writeln!(out, "[{}]", section.header());
        for c in clauses {
            let line = if style == Style::Infix && !has_sharing(spec, c.root) {
                infix(spec, c.root)
            } else {
                polish(spec, c.root)
            };
            let _ = writeln!(out, "{line}");
        }
        out.push('\n');
    }
    out
}

fn leaf(spec: &Spec, node: Node, infix: bool) -> Option<String> {
    match node {
        Node::Const(b) => Some(match (infix, b) {
            (true, true) => "TRUE".into(),
            (true, false) => "FALSE".into(),
            (false, true) => "1".into(),
            (false, false) => "0".into(),
        }),
        Node::Var { var, primed } => Some(format!(
            "{}{}",
            spec.variables[var].name,
            if primed { "'" } else { "" }
        )),
        _ => None,
    }
}

/// Whether some internal node of the formula is used twice (a tree can be written plainly).
fn has_sharing(spec: &Spec, root: NodeId) -> bool {
    let cone = spec.exprs.cone(&[root]);
    let mut uses = std::collections::HashMap::new();
    for &id in &cone {
        for c in spec.exprs.node(id).children() {
            if leaf(spec, spec.exprs.node(c), false).is_none() {
                *uses.entry(c).or_insert(0usize) += 1;
            }
        }
    }
    uses.values().any(|&n| n > 1)
}

/// The operator prefix of a node in Polish notation (`→` and `↔` rewritten to `| !` and `! ^`).
fn polish_op(node: Node) -> &'static str {
    match node {
        Node::Not(_) => "!",
        Node::And(..) => "&",
        Node::Or(..) => "|",
        Node::Xor(..) => "^",
        Node::Iff(..) => "! ^",
        Node::Implies(..) => "| !",
        Node::Const(_) | Node::Var { .. } => "",
    }
}

/// Polish notation: plain for trees, with one memo buffer holding every internal node otherwise.
fn polish(spec: &Spec, root: NodeId) -> String {
    let node = spec.exprs.node(root);
    if let Some(l) = leaf(spec, node, false) {
        return l;
    }
    if !has_sharing(spec, root) {
        let mut out: Vec<String> = Vec::new();
        let mut stack = vec![root];
        while let Some(id) = stack.pop() {
            let n = spec.exprs.node(id);
            match leaf(spec, n, false) {
                Some(l) => out.push(l),
                None => {
                    out.push(polish_op(n).to_string());
                    stack.extend(n.children().rev());
                }
            }
        }
        return out.join(" ");
    }
    let internal: Vec<NodeId> = spec
        .exprs
        .cone(&[root])
        .into_iter()
        .filter(|&id| leaf(spec, spec.exprs.node(id), false).is_none())
        .collect();
    let slot: std::collections::HashMap<NodeId, usize> = internal
        .iter()
        .enumerate()
        .map(|(k, &id)| (id, k))
        .collect();
    let mut out = format!("$ {}", internal.len());
    for &id in &internal {
        let n = spec.exprs.node(id);
        let _ = write!(out, " {}", polish_op(n));
        for c in n.children() {
            match leaf(spec, spec.exprs.node(c), false) {
                Some(l) => {
                    let _ = write!(out, " {l}");
                }
                None => {
                    let _ = write!(out, " ? {}", slot[&c]);
                }
            }
        }
    }
    out
}

/// Fully parenthesized infix of a tree-shaped formula.
fn infix(spec: &Spec, root: NodeId) -> String {
    enum Item {
        Node(NodeId),
        Text(&'static str),
    }
    let mut out = String::new();
    let mut stack = vec![Item::Node(root)];
    while let Some(item) = stack.pop() {
        let id = match item {
            Item::Text(t) => {
                out.push_str(t);
                continue;
            }
            Item::Node(id) => id,
        };
        let n = spec.exprs.node(id);
        if let Some(l) = leaf(spec, n, true) {
            out.push_str(&l);
            continue;
        }
        let (a, b, op) = match n {
            Node::Not(a) => {
                out.push_str("!(");
                stack.push(Item::Text(")"));
                stack.push(Item::Node(a));
                continue;
            }
            Node::And(a, b) => (a, b, " & "),
            Node::Or(a, b) => (a, b, " | "),
            Node::Xor(a, b) => (a, b, " ^ "),
            Node::Iff(a, b) => (a, b, " <-> "),
            Node::Implies(a, b) => (a, b, " -> "),
            Node::Const(_) | Node::Var { .. } => unreachable!("leaves handled above"),
        };
        out.push('(');
        stack.push(Item::Text(")"));
        stack.push(Item::Node(b));
        stack.push(Item::Text(op));
        stack.push(Item::Node(a));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::{parse_text, Format};
    use crate::spec::eval;

    /// Every clause of `b` means the same as the clause of `a` at the same position.
    fn same_meaning(a: &Spec, b: &Spec) {
        assert_eq!(a.variables, b.variables);
        let n = a.variables.len();
        for s in Section::ALL {
            let (ca, cb) = (a.section(s), b.section(s));
            assert_eq!(ca.len(), cb.len());
            for (x, y) in ca.iter().zip(cb) {
                for bits in 0u32..(1 << (2 * n)) {
                    let v = |var: usize, primed: bool| bits >> (2 * var + primed as usize) & 1 == 1;
                    assert_eq!(eval(&a.exprs, x.root, v), eval(&b.exprs, y.root, v));
                }
            }
        }
    }

    const SPEC: &str = "[INPUT]\nr\n[OUTPUT]\ng\nh\n[ENV_INIT]\n! r\n[SYS_TRANS]\n$ 2 ^ r g' & ? 0 | h ! ? 0\n| ! r g'\n[SYS_LIVENESS]\n& g h'\n";

    #[test]
    fn slugsin_round_trip_keeps_meaning() {
        let spec = parse_text("t", SPEC, Format::Slugsin).unwrap();
        let again = parse_text("t", &slugsin(&spec), Format::Slugsin).unwrap();
        same_meaning(&spec, &again);
    }

    #[test]
    fn structured_round_trip_keeps_meaning_with_iff_and_implies() {
        let mut spec = parse_text("t", SPEC, Format::Slugsin).unwrap();
        let (r, g) = (spec.exprs.var(0, false), spec.exprs.var(1, true));
        let imp = spec.exprs.implies(r, g);
        let iff = spec.exprs.iff(imp, r);
        spec.push(Section::SysTrans, iff, Default::default());
        let text = structured(&spec);
        let again = parse_text("t", &text, Format::Structured).unwrap();
        same_meaning(&spec, &again);
        let polish_again = parse_text("t", &slugsin(&spec), Format::Slugsin).unwrap();
        same_meaning(&spec, &polish_again);
    }

    #[test]
    fn deep_formulas_are_written_without_recursion() {
        let mut spec = Spec::default();
        spec.add_variable("a", VarKind::Input).unwrap();
        let mut f = spec.exprs.var(0, false);
        for _ in 0..100_000 {
            f = spec.exprs.not(f);
        }
        spec.push(Section::EnvInit, f, Default::default());
        let text = slugsin(&spec);
        let again = parse_text("t", &text, Format::Slugsin).unwrap();
        assert!(eval(&again.exprs, again.env_init[0].root, |_, _| true));
    }
}
