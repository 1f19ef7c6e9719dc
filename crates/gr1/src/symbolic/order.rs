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
//!
//! FORCE moves pairs, not single variables: two variables that are each other's strongest
//! partner in the small clauses are placed as one unit (see [`pair_up`]). Alone, FORCE
//! let many clauses pull a variable away from its one real partner: GenBuf's
//! acknowledgements, each in 47 mutual-exclusion clauses with the other acknowledgements and
//! in 6 clauses with its own sender's request, ended up in one block with the requests
//! apart, and sifting had to pair them up during the encoding (5 sifts, 0.8 s of GenBuf-48's
//! 1.2-s encoding).

use crate::spec::{Node, NodeId, Section, Spec};

/// Which static order to start from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StaticOrder {
    /// Declaration order (each integer's bits together).
    Declaration,
    /// First occurrence in a depth-first walk of the formulas.
    FirstOccurrence,
    /// The first-occurrence order improved by FORCE (Aloul, Markov, Sakallah 2003) on
    /// mutually strongest pairs of variables: the variables of each clause are pulled
    /// together, which keeps the state bits of one component (one master, one sender) next
    /// to each other.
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
    let order = if kind == StaticOrder::Force {
        force_on_pairs(n, &clause_supports(spec), order)
    } else {
        order
    };
    interleave(&spec.interleave, order)
}

/// The words of [`Spec::interleave`] laid out bit by bit, most significant first, in one block
/// where `order` has the first of their bits. On the binary region encoding of a 20 × 20 grid
/// (the region, heading and next-region codes compared bit by bit) FORCE had put the heading
/// bits least significant first, then the region bits most significant first: synthesis with
/// the strategy took 14.9 s, with the words interleaved 4.7 s. Not applied to every integer
/// of a spec: the cinderella instances' sums were then 20× slower.
fn interleave(words: &[Vec<usize>], order: Vec<usize>) -> Vec<usize> {
    let mut member = vec![false; order.len()];
    for &v in words.iter().flatten() {
        member[v] = true;
    }
    let Some(first) = order.iter().position(|&v| member[v]) else {
        return order;
    };
    let width = words.iter().map(Vec::len).max().unwrap_or(0);
    let mut placed = vec![false; order.len()];
    let mut block = Vec::new();
    for i in (0..width).rev() {
        for w in words {
            if let Some(&v) = w.get(i) {
                if !std::mem::replace(&mut placed[v], true) {
                    block.push(v);
                }
            }
        }
    }
    let mut out: Vec<usize> = order[..first].to_vec();
    out.extend(block);
    out.extend(order[first..].iter().copied().filter(|&v| !member[v]));
    out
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

/// [`force`] on the units of [`pair_up`]; each unit is laid out in the start order.
fn force_on_pairs(n: usize, edges: &[Vec<usize>], start: Vec<usize>) -> Vec<usize> {
    let units = pair_up(n, edges, &start);
    let mut unit_of = vec![0; n];
    for (u, members) in units.iter().enumerate() {
        for &v in members {
            unit_of[v] = u;
        }
    }
    let unit_edges: Vec<Vec<usize>> = edges
        .iter()
        .filter_map(|e| {
            let mut us: Vec<usize> = e.iter().map(|&v| unit_of[v]).collect();
            us.sort_unstable();
            us.dedup();
            (us.len() >= 2).then_some(us)
        })
        .collect();
    force(&unit_edges, (0..units.len()).collect())
        .into_iter()
        .flat_map(|u| units[u].iter().copied())
        .collect()
}

/// Groups the variables into units of one or two, in the start order: v and u form a pair
/// when each is the other's strongest partner, the strength of a pair being its weight in
/// the clauses of at most [`PAIR_CLAUSE_MAX`] variables (a clause of k variables gives each
/// of its pairs 1/(k - 1)); ties go to the partner earlier in `start`. A variable without
/// such a partner is a unit alone. Mutual choice keeps to pairs that no third variable
/// competes for, such as GenBuf's request and acknowledgement of one sender (6 clauses of
/// two). A greedy matching (each variable with its strongest free partner) split AMBA's
/// `hmaster` bits and cost AMBA-8 2.5 → 4.1 s; keeping each integer's bits in one unit
/// measured no better than pairs alone.
fn pair_up(n: usize, edges: &[Vec<usize>], start: &[usize]) -> Vec<Vec<usize>> {
    let mut rank = vec![0; n];
    for (r, &v) in start.iter().enumerate() {
        rank[v] = r;
    }
    let mut weight: std::collections::HashMap<(usize, usize), f64> = Default::default();
    for e in edges
        .iter()
        .filter(|e| (2..=PAIR_CLAUSE_MAX).contains(&e.len()))
    {
        let w = 1.0 / (e.len() - 1) as f64;
        for (k, &a) in e.iter().enumerate() {
            for &b in &e[k + 1..] {
                *weight.entry((a.min(b), a.max(b))).or_default() += w;
            }
        }
    }
    // Each variable's strongest partner: (weight, earlier in start) is the larger key.
    let mut strongest: Vec<Option<(f64, usize)>> = vec![None; n];
    for (&(a, b), &w) in &weight {
        for (v, u) in [(a, b), (b, a)] {
            let better = match strongest[v] {
                None => true,
                Some((bw, bu)) => w > bw || (w == bw && rank[u] < rank[bu]),
            };
            if better {
                strongest[v] = Some((w, u));
            }
        }
    }
    let partner = |v: usize| strongest[v].map(|(_, u)| u);
    let mut placed = vec![false; n];
    let mut units = Vec::with_capacity(n);
    for &v in start {
        if std::mem::replace(&mut placed[v], true) {
            continue;
        }
        match partner(v) {
            Some(u) if partner(u) == Some(v) && !placed[u] => {
                placed[u] = true;
                units.push(vec![v, u]);
            }
            _ => units.push(vec![v]),
        }
    }
    units
}

/// Clauses of more variables than this do not count in [`pair_up`]'s strengths (each of
/// their pairs would weigh little, and there are many).
const PAIR_CLAUSE_MAX: usize = 16;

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

#[cfg(test)]
mod tests {

    #[test]
    fn words_are_interleaved_most_significant_first_where_the_first_bit_was() {
        // x = [0, 1, 2] (LSB first), y = [3, 4]; 5 and 6 are other variables.
        let words = vec![vec![0, 1, 2], vec![3, 4]];
        let order = interleave(&words, vec![5, 3, 4, 6, 2, 1, 0]);
        assert_eq!(order, [5, 2, 1, 4, 0, 3, 6]);
        assert_eq!(interleave(&[], vec![1, 0]), [1, 0]);
    }
    use super::*;

    #[test]
    fn only_mutually_strongest_partners_pair_up() {
        // 0–1 share three clauses; 2 is drawn to 1 (two clauses) but 1 prefers 0; 3–4 share
        // one clause of two; 4, 5, 6 one of three (1/2 for each pair): 5 and 6 both prefer
        // 4 (the tie goes to the earlier variable), which prefers 3.
        let edges = vec![
            vec![0, 1],
            vec![0, 1],
            vec![0, 1],
            vec![1, 2],
            vec![1, 2],
            vec![3, 4],
            vec![4, 5, 6],
        ];
        let units = pair_up(7, &edges, &[0, 1, 2, 3, 4, 5, 6]);
        assert_eq!(
            units,
            vec![vec![0, 1], vec![2], vec![3, 4], vec![5], vec![6]]
        );
    }

    #[test]
    fn clauses_of_fewer_than_two_variables_pair_nothing() {
        let units = pair_up(3, &[vec![], vec![1]], &[2, 0, 1]);
        assert_eq!(units, vec![vec![2], vec![0], vec![1]]);
        assert!(force_on_pairs(0, &[], Vec::new()).is_empty());
    }

    #[test]
    fn pairs_stay_adjacent_in_the_order() {
        // A sender-like pattern: a_i and b_i share four clauses; the b's exclude each other
        // pairwise. FORCE alone packs the b's together; on pairs each a_i sits by its b_i.
        let k = 6;
        let (a, b) = (|i: usize| i, |i: usize| k + i);
        let mut edges = Vec::new();
        for i in 0..k {
            edges.extend(std::iter::repeat_n(vec![a(i), b(i)], 4));
            for j in i + 1..k {
                edges.push(vec![b(i), b(j)]);
            }
        }
        let order = force_on_pairs(2 * k, &edges, (0..2 * k).collect());
        let mut pos = vec![0; 2 * k];
        for (p, &v) in order.iter().enumerate() {
            pos[v] = p;
        }
        for i in 0..k {
            assert_eq!(pos[a(i)].abs_diff(pos[b(i)]), 1, "{order:?}");
        }
    }
}
