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
//! use planner::walk::{used_transitions, RegionId, Transition};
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
//! let layout = abstraction::Layout {
//!     completion: abstraction::Slots::OneHot(vec![Some(0), Some(1)]),
//!     activation: abstraction::Slots::OneHot(vec![Some(2), Some(3)]),
//!     sensors: Vec::new(),
//!     num_inputs: 2,
//! };
//! let used = used_transitions(&strategy, &layout).unwrap();
//! let (r0, r1) = (RegionId::new(0), RegionId::new(1));
//! assert!(used.contains(&Transition::new(None, r0, r1)));
//! assert!(used.contains(&Transition::new(Some(r0), r1, r0)));
//! assert!(used.contains(&Transition::new(Some(r1), r0, r1)));
//! ```

use abstraction::Layout;
use gr1::strategy::Strategy;
use std::collections::{BTreeSet, VecDeque};

/// A region or action index (the abstraction's region numbering).
pub use abstraction::RegionId;

/// The transition type: (π_i, π_j, π_ak), owned by the abstraction.
pub use abstraction::Transition;

/// A strategy node that names no region or no action.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("strategy node {node} has {what}")]
pub struct WalkError {
    /// The node.
    pub node: usize,
    /// What is missing.
    pub what: &'static str,
}

/// A mid-flight switch the strategy can make (reactive composition, Definition 4.2): while the
/// controller of `from` is active (no completion yet), a change of the sensors makes the
/// strategy activate `to` ≠ `from.action` instead, from the same region and predecessor: the
/// transition (π_i, π_j, `to`) then takes over from wherever the robot is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Switch {
    /// The transition whose controller is active when the sensors change.
    pub from: Transition,
    /// The action the strategy activates instead (`from.region`: stay).
    pub to: RegionId,
}

impl Switch {
    /// The transition that takes over: (π_i, π_j, `to`).
    pub fn target(&self) -> Transition {
        Transition {
            action: self.to,
            ..self.from
        }
    }
}

/// Every (π_i, π_j, π_ak) of the reachable part of `strategy`, in breadth-first order from the
/// initial nodes (so controllers are built from the start of the mission outward).
pub fn used_transitions(
    strategy: &Strategy,
    layout: &Layout,
) -> Result<Vec<Transition>, WalkError> {
    Ok(walk(strategy, layout)?.0)
}

/// The transitions an execution starts with: those of the strategy's initial nodes (their
/// region and action, no predecessor). Sorted.
pub fn initial_transitions(
    strategy: &Strategy,
    layout: &Layout,
) -> Result<Vec<Transition>, WalkError> {
    let mut out = BTreeSet::new();
    for &n in &strategy.initial {
        let state = &strategy.nodes[n].state;
        let missing = |what| WalkError { node: n, what };
        out.insert(Transition {
            pred: None,
            region: layout
                .region_of(state)
                .ok_or(missing("no completion proposition"))?,
            action: layout
                .action_of(state)
                .ok_or(missing("no activation proposition"))?,
        });
    }
    Ok(out.into_iter().collect())
}

/// Every mid-flight switch of the reachable part of `strategy`: for each edge u → v between
/// nodes of the same region π_j (no completion: a sensor change) whose actions differ, and each
/// predecessor π_i the walk gives u, the switch ((π_i, π_j, action(u)), action(v)). Sorted.
///
/// ```
/// use gr1::strategy::{Strategy, StrategyNode};
/// use planner::walk::{used_switches, RegionId, Switch, Transition};
/// // Three regions; bits [in0, in1, in2, go0, go1, go2]. In r0 the strategy heads for r1, and
/// // switches to r2 (same region: no completion) when a sensor changes.
/// let node = |s: [bool; 6], succ: Vec<usize>| StrategyNode { rank: 0, state: s.to_vec(), successors: succ };
/// let strategy = Strategy {
///     variables: (0..6).map(|i| format!("v{i}")).collect(),
///     num_inputs: 3,
///     nodes: vec![
///         node([true, false, false, false, true, false], vec![1, 2]),
///         node([true, false, false, false, false, true], vec![1]),
///         node([false, true, false, false, true, false], vec![2]),
///     ],
///     initial: vec![0],
/// };
/// let layout = abstraction::Layout {
///     completion: abstraction::Slots::OneHot(vec![Some(0), Some(1), Some(2)]),
///     activation: abstraction::Slots::OneHot(vec![Some(3), Some(4), Some(5)]),
///     sensors: Vec::new(),
///     num_inputs: 3,
/// };
/// let switches = used_switches(&strategy, &layout).unwrap();
/// let r = RegionId::new;
/// let from = Transition::new(None, r(0), r(1));
/// assert_eq!(switches, vec![Switch { from, to: r(2) }]);
/// ```
pub fn used_switches(strategy: &Strategy, layout: &Layout) -> Result<Vec<Switch>, WalkError> {
    let (_, preds, region, action) = walk(strategy, layout)?;
    let mut out = BTreeSet::new();
    for (u, node) in strategy.nodes.iter().enumerate() {
        for &v in &node.successors {
            if region[v] != region[u] || action[v] == action[u] {
                continue;
            }
            for &pred in &preds[u] {
                out.insert(Switch {
                    from: Transition {
                        pred,
                        region: region[u],
                        action: action[u],
                    },
                    to: action[v],
                });
            }
        }
    }
    Ok(out.into_iter().collect())
}

/// What the walk finds: used transitions in order, the predecessors of every node (empty:
/// unreachable), and every node's region and action.
type Walked = (
    Vec<Transition>,
    Vec<BTreeSet<Option<RegionId>>>,
    Vec<RegionId>,
    Vec<RegionId>,
);

/// The breadth-first walk: used transitions in order, the predecessors of every node (empty:
/// unreachable), and every node's region and action.
fn walk(strategy: &Strategy, layout: &Layout) -> Result<Walked, WalkError> {
    let n = strategy.nodes.len();
    let mut region = Vec::with_capacity(n);
    let mut action = Vec::with_capacity(n);
    for (i, node) in strategy.nodes.iter().enumerate() {
        region.push(layout.region_of(&node.state).ok_or(WalkError {
            node: i,
            what: "no completion proposition",
        })?);
        action.push(layout.action_of(&node.state).ok_or(WalkError {
            node: i,
            what: "no activation proposition",
        })?);
    }
    // preds[v]: the possible predecessor regions of node v (None = started there).
    let mut preds: Vec<BTreeSet<Option<RegionId>>> = vec![BTreeSet::new(); n];
    let mut queue: VecDeque<usize> = VecDeque::new();
    let mut order: Vec<Transition> = Vec::new();
    let mut seen: BTreeSet<Transition> = BTreeSet::new();
    let mut note = |v: usize,
                    p: Option<RegionId>,
                    preds: &mut Vec<BTreeSet<Option<RegionId>>>,
                    queue: &mut VecDeque<usize>| {
        if preds[v].insert(p) {
            queue.push_back(v);
            let t = Transition {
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
    Ok((order, preds, region, action))
}
