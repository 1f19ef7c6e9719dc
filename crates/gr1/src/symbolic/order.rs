//! The static initial variable order.
//!
//! Spec variables are ordered by their first occurrence in a depth-first, left-to-right walk
//! of the formula DAG (transition relations first, then the initial conditions and the
//! liveness formulas); variables that occur nowhere come last, in declaration order. For
//! arithmetic constraints (sums, comparisons of several integers) this interleaves the bits
//! of the same weight across the integers, which the declaration order (each integer's bits
//! together) does not.

use crate::spec::{Node, NodeId, Section, Spec};

/// Which static order to start from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StaticOrder {
    /// Declaration order (each integer's bits together).
    Declaration,
    /// First occurrence in a depth-first walk of the formulas.
    #[default]
    FirstOccurrence,
}

/// The order of the spec variables (a permutation of `0..spec.variables.len()`).
pub(crate) fn variable_order(spec: &Spec, kind: StaticOrder) -> Vec<usize> {
    let n = spec.variables.len();
    if kind == StaticOrder::Declaration {
        return (0..n).collect();
    }
    let mut placed = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut seen = vec![false; spec.exprs.len()];
    let sections = [
        Section::SysTrans,
        Section::EnvTrans,
        Section::EnvInit,
        Section::SysInit,
        Section::EnvLiveness,
        Section::SysLiveness,
    ];
    let mut stack: Vec<NodeId> = Vec::new();
    for s in sections {
        for c in spec.section(s) {
            stack.push(c.root);
            while let Some(id) = stack.pop() {
                if std::mem::replace(&mut seen[id.index()], true) {
                    continue;
                }
                match spec.exprs.node(id) {
                    Node::Const(_) => {}
                    Node::Var { var, .. } => {
                        if !std::mem::replace(&mut placed[var], true) {
                            order.push(var);
                        }
                    }
                    // Left child first.
                    node => stack.extend(node.children().rev()),
                }
            }
        }
    }
    order.extend((0..n).filter(|&v| !placed[v]));
    order
}
