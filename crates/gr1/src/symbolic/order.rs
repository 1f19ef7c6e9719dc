//! The static initial variable order.
//!
//! Spec variables are ordered by their first occurrence in a depth-first, left-to-right walk
//! of the formula DAG (transition relations first, then the initial conditions and the
//! liveness formulas); variables that occur nowhere come last, in declaration order. For
//! arithmetic constraints (sums, comparisons of several integers) this interleaves the bits
//! of the same weight across the integers, which the declaration order (each integer's bits
//! together) does not.
//!
//! The default, [`StaticOrder::Force`], then runs FORCE on the clauses as hyperedges: it
//! moves every variable towards the clauses it occurs in, so the state bits of one component
//! (an AMBA master's grant, lock and counter; a GenBuf sender's request and acknowledgement)
//! end up next to each other. On AMBA-4 this order alone (no sifting) solves in 1.2 s where
//! the sifted first-occurrence order took 11 s.

use crate::spec::{Node, NodeId, Section, Spec};

/// Which static order to start from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StaticOrder {
    /// Declaration order (each integer's bits together).
    Declaration,
    /// First occurrence in a depth-first walk of the formulas.
    FirstOccurrence,
    /// The first-occurrence order improved by FORCE (Aloul, Markov, Sakallah 2003): the
    /// variables of each clause are pulled together, which keeps the state bits of one
    /// component (one master, one sender) next to each other.
    #[default]
    Force,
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
    if kind == StaticOrder::Force {
        force(&clause_supports(spec), order)
    } else {
        order
    }
}

/// The spec variables (primed or not) each clause mentions; clauses of one variable or of
/// all of them constrain no order and are left out.
fn clause_supports(spec: &Spec) -> Vec<Vec<usize>> {
    let n = spec.variables.len();
    let mut out = Vec::new();
    for s in Section::ALL {
        for c in spec.section(s) {
            let mut vars: Vec<usize> = spec
                .exprs
                .cone(&[c.root])
                .into_iter()
                .filter_map(|id| match spec.exprs.node(id) {
                    Node::Var { var, .. } => Some(var),
                    _ => None,
                })
                .collect();
            vars.sort_unstable();
            vars.dedup();
            if vars.len() >= 2 && vars.len() < n {
                out.push(vars);
            }
        }
    }
    out
}

/// FORCE: every clause's centre of gravity is the mean position of its variables, every
/// variable moves to the mean centre of the clauses it occurs in; repeated while the total
/// span of the clauses shrinks. Returns the order of smallest total span seen.
fn force(edges: &[Vec<usize>], start: Vec<usize>) -> Vec<usize> {
    let n = start.len();
    let span = |pos: &[f64]| -> f64 {
        edges
            .iter()
            .map(|e| {
                let (lo, hi) = e.iter().fold((f64::MAX, f64::MIN), |(lo, hi), &v| {
                    (lo.min(pos[v]), hi.max(pos[v]))
                });
                hi - lo
            })
            .sum()
    };
    let positions = |order: &[usize]| -> Vec<f64> {
        let mut pos = vec![0.0; n];
        for (p, &v) in order.iter().enumerate() {
            pos[v] = p as f64;
        }
        pos
    };
    let mut order = start;
    let mut pos = positions(&order);
    let mut best = (span(&pos), order.clone());
    let mut stale = 0;
    for _ in 0..FORCE_ROUNDS {
        let mut sum = vec![0.0; n];
        let mut count = vec![0usize; n];
        for e in edges {
            let cog = e.iter().map(|&v| pos[v]).sum::<f64>() / e.len() as f64;
            for &v in e {
                sum[v] += cog;
                count[v] += 1;
            }
        }
        let target: Vec<f64> = (0..n)
            .map(|v| {
                if count[v] == 0 {
                    pos[v]
                } else {
                    sum[v] / count[v] as f64
                }
            })
            .collect();
        // Stable: ties keep the previous order.
        order.sort_by(|&a, &b| target[a].total_cmp(&target[b]));
        pos = positions(&order);
        let cost = span(&pos);
        if cost < best.0 {
            best = (cost, order.clone());
            stale = 0;
        } else {
            stale += 1;
            if stale >= 3 {
                break;
            }
        }
    }
    best.1
}

/// Rounds of FORCE at most.
const FORCE_ROUNDS: usize = 50;
