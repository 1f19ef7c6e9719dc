//! The transitions a strategy uses: atomCtrl(𝒜) builds one atomic controller per
//! (predecessor region π_i, current region π_j, action π_ak) that an execution can meet.
//!
//! A strategy node says where the robot is (its completion proposition π_j) and which
//! controller is active (its activation π_ak). The predecessor π_i of a node is the region the
//! robot was in before it entered π_j; nodes reached without leaving π_j inherit their parent's
//! predecessors, and initial nodes have none (the paper's `True`).
//!
//! ```
//! use gr1::strategy::{Strategy, StrategyNode};
//! use planner::walk::{used_transitions, UsedTransition};
//! // Two regions: state bits are [in0, in1, go0, go1].
//! let node = |s: [bool; 4], succ: Vec<usize>| StrategyNode { rank: 0, state: s.to_vec(), successors: succ };
//! let strategy = Strategy {
//!     variables: vec!["in0".into(), "in1".into(), "go0".into(), "go1".into()],
//!     num_inputs: 2,
//!     nodes: vec![
//!         node([true, false, false, true], vec![1]),  // in r0, heading for r1
//!         node([false, true, true, false], vec![0]),  // in r1, heading for r0
//!     ],
//!     initial: vec![0],
//! };
//! let region = |s: &[bool]| s[..2].iter().position(|&b| b);
//! let action = |s: &[bool]| s[2..].iter().position(|&b| b);
//! let used = used_transitions(&strategy, &region, &action).unwrap();
//! assert!(used.contains(&UsedTransition { pred: None, region: 0, action: 1 }));
//! assert!(used.contains(&UsedTransition { pred: Some(0), region: 1, action: 0 }));
//! assert!(used.contains(&UsedTransition { pred: Some(1), region: 0, action: 1 }));
//! ```

use gr1::strategy::Strategy;
use std::collections::{BTreeSet, VecDeque};

/// A region or action index (the abstraction's region numbering).
pub type RegionId = usize;

/// One transition δ_r(π_j, π_ak) as met after arriving from π_i.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct UsedTransition {
    /// π_i: where the robot came from (`None` for initial states).
    pub pred: Option<RegionId>,
    /// π_j: where the robot is.
    pub region: RegionId,
    /// π_ak: the region the active controller heads for (`region` itself: stay).
    pub action: RegionId,
}

/// A strategy node that names no region or no action.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("strategy node {node} has {what}")]
pub struct WalkError {
    /// The node.
    pub node: usize,
    /// What is missing.
    pub what: &'static str,
}

/// Every (π_i, π_j, π_ak) of the reachable part of `strategy`, in breadth-first order from the
/// initial nodes (so controllers are built from the start of the mission outward).
pub fn used_transitions(
    strategy: &Strategy,
    region_of: &dyn Fn(&[bool]) -> Option<RegionId>,
    action_of: &dyn Fn(&[bool]) -> Option<RegionId>,
) -> Result<Vec<UsedTransition>, WalkError> {
    let n = strategy.nodes.len();
    let mut region = Vec::with_capacity(n);
    let mut action = Vec::with_capacity(n);
    for (i, node) in strategy.nodes.iter().enumerate() {
        region.push(region_of(&node.state).ok_or(WalkError {
            node: i,
            what: "no completion proposition",
        })?);
        action.push(action_of(&node.state).ok_or(WalkError {
            node: i,
            what: "no activation proposition",
        })?);
    }
    // preds[v]: the possible predecessor regions of node v (None = started there).
    let mut preds: Vec<BTreeSet<Option<RegionId>>> = vec![BTreeSet::new(); n];
    let mut queue: VecDeque<usize> = VecDeque::new();
    let mut order: Vec<UsedTransition> = Vec::new();
    let mut seen: BTreeSet<UsedTransition> = BTreeSet::new();
    let mut note = |v: usize,
                    p: Option<RegionId>,
                    preds: &mut Vec<BTreeSet<Option<RegionId>>>,
                    queue: &mut VecDeque<usize>| {
        if preds[v].insert(p) {
            queue.push_back(v);
            let t = UsedTransition {
                pred: p,
                region: region[v],
                action: action[v],
            };
            if seen.insert(t) {
                order.push(t);
            }
        }
    };
    for &v in &strategy.initial {
        note(v, None, &mut preds, &mut queue);
    }
    while let Some(u) = queue.pop_front() {
        let from: Vec<Option<RegionId>> = preds[u].iter().copied().collect();
        for &v in &strategy.nodes[u].successors {
            if region[v] != region[u] {
                note(v, Some(region[u]), &mut preds, &mut queue);
            } else {
                for &p in &from {
                    note(v, p, &mut preds, &mut queue);
                }
            }
        }
    }
    Ok(order)
}
