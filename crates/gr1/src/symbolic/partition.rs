//! The system's transition relation ρs as a conjunction of clusters with an early
//! quantification schedule for the relational product ∃y'. ρs ∧ T.
//!
//! The clauses of SYS_TRANS are ordered greedily (at each step the clause whose primed
//! outputs occur in no later clause, most such variables first, fewest new variables
//! second), conjoined into clusters of bounded size, and every primed output is quantified
//! right after the last cluster that mentions it. Primed outputs that no clause mentions are
//! quantified from T first.

use super::encoding::{oom, Bdd};
use super::SynthError;
use crate::spec::{Node, NodeId, Spec, VarKind};
use oxidd::{BooleanFunction, BooleanFunctionQuant, BooleanOperator, Function};

/// ρs = ∧ clusters, with the y' cube to quantify after each one.
pub(crate) struct Partition {
    /// y' variables in no clause (quantified from the target first); TRUE when none.
    pub first: Bdd,
    /// (cluster, cube of the y' variables whose last occurrence is this cluster)
    pub clusters: Vec<(Bdd, Bdd)>,
}

/// Primed outputs in the syntactic support of each clause root.
fn primed_outputs(spec: &Spec, root: NodeId) -> Vec<usize> {
    let mut out: Vec<usize> = spec
        .exprs
        .cone(&[root])
        .into_iter()
        .filter_map(|id| match spec.exprs.node(id) {
            Node::Var { var, primed: true } if spec.variables[var].kind == VarKind::Output => {
                Some(var)
            }
            _ => None,
        })
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

impl Partition {
    /// Builds the clusters from the clause BDDs (`clauses[k]` is the BDD of
    /// `spec.sys_trans[k]`). `vars[v].1` is the primed BDD variable of spec variable v.
    pub(crate) fn new(
        spec: &Spec,
        clauses: &[Bdd],
        vars: &[(Bdd, Bdd)],
        tru: &Bdd,
        max_cluster: usize,
        mut after_op: impl FnMut() -> Result<(), SynthError>,
    ) -> Result<Partition, SynthError> {
        let n = spec.variables.len();
        let supports: Vec<Vec<usize>> = spec
            .sys_trans
            .iter()
            .map(|c| primed_outputs(spec, c.root))
            .collect();
        // Remaining occurrences of each y' among the clauses not yet scheduled.
        let mut remaining = vec![0usize; n];
        for s in &supports {
            for &v in s {
                remaining[v] += 1;
            }
        }
        let mut first = tru.clone();
        for v in 0..n {
            if spec.variables[v].kind == VarKind::Output && remaining[v] == 0 {
                first = oom(first.and(&vars[v].1))?;
            }
        }
        let mut in_acc = vec![false; n];
        let mut done = vec![false; clauses.len()];
        let mut order = Vec::with_capacity(clauses.len());
        for _ in 0..clauses.len() {
            let mut best: Option<(usize, (isize, isize))> = None;
            for (k, s) in supports.iter().enumerate() {
                if done[k] {
                    continue;
                }
                let freed = s.iter().filter(|&&v| remaining[v] == 1).count() as isize;
                let new = s.iter().filter(|&&v| !in_acc[v]).count() as isize;
                let score = (freed, -new);
                if best.is_none_or(|(_, b)| score > b) {
                    best = Some((k, score));
                }
            }
            let (k, _) = best.expect("a clause is left");
            done[k] = true;
            for &v in &supports[k] {
                remaining[v] -= 1;
                in_acc[v] = true;
            }
            order.push(k);
        }
        // Last position (in `order`) of each y'.
        let mut last = vec![usize::MAX; n];
        for (pos, &k) in order.iter().enumerate() {
            for &v in &supports[k] {
                last[v] = pos;
            }
        }
        let mut clusters: Vec<(Bdd, Vec<usize>)> = Vec::new();
        let mut cur: Option<(Bdd, Vec<usize>)> = None;
        for (pos, &k) in order.iter().enumerate() {
            let quant: Vec<usize> = supports[k]
                .iter()
                .copied()
                .filter(|&v| last[v] == pos)
                .collect();
            cur = Some(match cur.take() {
                None => (clauses[k].clone(), quant),
                Some((c, mut q)) => {
                    let merged = oom(c.and(&clauses[k]))?;
                    after_op()?;
                    if merged.node_count() <= max_cluster {
                        q.extend(quant);
                        (merged, q)
                    } else {
                        clusters.push((c, q));
                        (clauses[k].clone(), quant)
                    }
                }
            });
        }
        clusters.extend(cur);
        let clusters = clusters
            .into_iter()
            .map(|(c, q)| {
                let mut cube = tru.clone();
                for v in q {
                    cube = oom(cube.and(&vars[v].1))?;
                }
                Ok((c, cube))
            })
            .collect::<Result<Vec<_>, SynthError>>()?;
        Ok(Partition { first, clusters })
    }

    /// ∃y'. ρs ∧ target, cluster by cluster.
    pub(crate) fn and_exists(&self, target: &Bdd) -> Result<Bdd, SynthError> {
        let mut acc = oom(target.exists(&self.first))?;
        for (c, q) in &self.clusters {
            acc = oom(c.apply_exists(BooleanOperator::And, &acc, q))?;
        }
        Ok(acc)
    }
}
