//! What the fuzz targets check beyond "no panic": a parsed spec written back by
//! `gr1::write` and parsed again is the same spec.

use gr1::spec::{Node, NodeId, Section, Spec};
use std::collections::HashSet;

/// Whether `a` and `b` have the same inputs and outputs (names, in order) and, section by section,
/// the same formulas, node by node, up to the spelling of `->` and `<->` in Polish notation.
/// Source locations are ignored. On a difference, says where.
pub fn same_spec(a: &Spec, b: &Spec) -> Result<(), String> {
    // `[INPUT]` and `[OUTPUT]` sections may alternate; the writers list the inputs, then the
    // outputs: the same spec up to the numbering of its variables.
    let names = |s: &Spec, vs: Vec<usize>| -> Vec<String> {
        vs.into_iter()
            .map(|v| s.variables[v].name.clone())
            .collect()
    };
    for (what, x, y) in [
        ("inputs", names(a, a.inputs()), names(b, b.inputs())),
        ("outputs", names(a, a.outputs()), names(b, b.outputs())),
    ] {
        if x != y {
            return Err(format!("{what} differ: {x:?} vs {y:?}"));
        }
    }
    // Pairs of nodes already known to match (the formulas are DAGs: without this, shared
    // subformulas would be compared once per path).
    let mut matched: HashSet<(NodeId, NodeId)> = HashSet::new();
    for s in Section::ALL {
        let (ca, cb) = (a.section(s), b.section(s));
        if ca.len() != cb.len() {
            return Err(format!(
                "{}: {} clauses vs {}",
                s.header(),
                ca.len(),
                cb.len()
            ));
        }
        for (k, (x, y)) in ca.iter().zip(cb).enumerate() {
            let mut todo = vec![(x.root, y.root)];
            while let Some((p, q)) = todo.pop() {
                if !matched.insert((p, q)) {
                    continue;
                }
                let (np, nq) = (a.exprs.node(p), b.exprs.node(q));
                // Polish notation has no `->` / `<->`: the writers spell them `| ! a b` and
                // `! ^ a b` (the structured writer too, on its Polish lines).
                let desugared = match (np, nq) {
                    (Node::Implies(x, y), Node::Or(n, v)) => match b.exprs.node(n) {
                        Node::Not(u) => Some([(x, u), (y, v)]),
                        _ => None,
                    },
                    (Node::Iff(x, y), Node::Not(n)) => match b.exprs.node(n) {
                        Node::Xor(u, v) => Some([(x, u), (y, v)]),
                        _ => None,
                    },
                    _ => None,
                };
                if let Some(pairs) = desugared {
                    todo.extend(pairs);
                    continue;
                }
                let same_kind = match (np, nq) {
                    (Node::Const(u), Node::Const(v)) => u == v,
                    (Node::Var { var: u, primed: pu }, Node::Var { var: v, primed: pv }) => {
                        a.variables[u] == b.variables[v] && pu == pv
                    }
                    (Node::Not(_), Node::Not(_))
                    | (Node::And(..), Node::And(..))
                    | (Node::Or(..), Node::Or(..))
                    | (Node::Xor(..), Node::Xor(..))
                    | (Node::Iff(..), Node::Iff(..))
                    | (Node::Implies(..), Node::Implies(..)) => true,
                    _ => false,
                };
                if !same_kind {
                    return Err(format!("{} clause {k}: {np:?} vs {nq:?}", s.header()));
                }
                todo.extend(np.children().zip(nq.children()));
            }
        }
    }
    Ok(())
}

/// Writes `spec` in both layouts (the structured one when its names allow), parses each back
/// and compares it with `spec`.
pub fn check_round_trips(spec: &Spec) {
    let polish = gr1::write::slugsin(spec);
    let again = gr1::parse::slugsin::parse_str("written.slugsin", &polish)
        .unwrap_or_else(|e| panic!("the written .slugsin does not parse: {e}\n{polish}"));
    if let Err(d) = same_spec(spec, &again) {
        panic!("the .slugsin round trip changed the spec: {d}\n{polish}");
    }
    // Not every `.slugsin` name can be written in the structured format.
    if !spec
        .variables
        .iter()
        .all(|v| gr1::parse::structured::is_valid_name(&v.name))
    {
        return;
    }
    let infix = gr1::write::structured(spec);
    let again = gr1::parse::structured::parse_str("written.structuredslugs", &infix)
        .unwrap_or_else(|e| panic!("the written .structuredslugs does not parse: {e}\n{infix}"));
    if let Err(d) = same_spec(spec, &again) {
        panic!("the .structuredslugs round trip changed the spec: {d}\n{infix}");
    }
}
