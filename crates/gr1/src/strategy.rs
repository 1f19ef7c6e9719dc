//! Explicit finite-state machines of either player: strategies and counter-strategies.
//!
//! A [`Machine`] is a Mealy machine of one player ([`MachineNode::PLAYER`]): each node is a
//! full assignment of the variables (inputs then outputs, see
//! [`Spec::state_order`](crate::spec::Spec::state_order)) plus the player's memory, and its
//! successors are the next nodes.
//!
//! - A [`Strategy`] is the system's: the memory is the index of the liveness guarantee
//!   currently pursued (`rank`, the goal counter), and the successors are one node per
//!   environment move allowed by ρe.
//! - A [`CounterStrategy`] is the environment's: the memory is the guarantee it keeps false
//!   and the assumption it heads for; at each node the environment has fixed its next input,
//!   and the successors are every system response allowed by ρs.
//!
//! Both are written and read in one JSON layout (slugs') and one text layout.
//!
//! ```
//! use gr1::strategy::{Strategy, StrategyNode};
//! let s = Strategy {
//!     variables: vec!["r".into(), "g".into()],
//!     num_inputs: 1,
//!     nodes: vec![StrategyNode { rank: 0, state: vec![false, false], successors: vec![0] }],
//!     initial: vec![0],
//! };
//! let json = s.to_json();
//! assert!(json.starts_with("{\"version\":0"));
//! assert_eq!(Strategy::from_json(&json).unwrap(), s);
//! ```

use serde_json::{json, Value};
use std::fmt::Write as _;

/// The two players of a GR(1) game.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Player {
    /// The environment: it picks the inputs, first.
    Environment,
    /// The system: it picks the outputs, in response.
    System,
}

/// A node of a [`Machine`]: a state, the memory of the player it plays for, successors.
pub trait MachineNode: Sized {
    /// The player whose strategy a machine of these nodes is.
    const PLAYER: Player;
    /// The memory values' names: in the JSON layout (the first is slugs' `"rank"`) and in the
    /// text layout.
    const MEMORY: &'static [(&'static str, &'static str)];
    /// A node from its memory values (in [`MachineNode::MEMORY`] order), state and successors.
    fn new(memory: &[usize], state: Vec<bool>, successors: Vec<usize>) -> Self;
    /// The memory values, in [`MachineNode::MEMORY`] order.
    fn memory(&self) -> Vec<usize>;
    /// Values of the variables, inputs first.
    fn state(&self) -> &[bool];
    /// Indices of the successor nodes.
    fn successors(&self) -> &[usize];
    /// The successors, to fill in.
    fn successors_mut(&mut self) -> &mut Vec<usize>;
}

/// One node of an explicit strategy.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StrategyNode {
    /// Memory: the index of the system liveness guarantee being pursued.
    pub rank: usize,
    /// Values of the variables, inputs first, in [`Machine::variables`] order.
    pub state: Vec<bool>,
    /// Indices of the successor nodes.
    pub successors: Vec<usize>,
}

/// One node of an explicit counter-strategy.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CounterNode {
    /// Memory: the system liveness guarantee that the environment prevents forever.
    pub goal: usize,
    /// Memory: the environment liveness assumption the environment heads for next.
    pub assumption: usize,
    /// Values of the variables, inputs first.
    pub state: Vec<bool>,
    /// Successor nodes: one per system response; all share the environment's next input.
    pub successors: Vec<usize>,
}

/// [`MachineNode`] for a node type with `state` and `successors` fields and the memory
/// fields listed, each with its key in the JSON layout (its name in the text layout is the
/// field's).
macro_rules! machine_node {
    ($node:ident, $player:ident, $(($field:ident, $key:literal)),+) => {
        impl MachineNode for $node {
            const PLAYER: Player = Player::$player;
            const MEMORY: &'static [(&'static str, &'static str)] =
                &[$(($key, stringify!($field))),+];
            fn new(memory: &[usize], state: Vec<bool>, successors: Vec<usize>) -> Self {
                let mut values = memory.iter().copied();
                $node {
                    $($field: values.next().expect("a value per memory field"),)+
                    state,
                    successors,
                }
            }
            fn memory(&self) -> Vec<usize> {
                vec![$(self.$field),+]
            }
            fn state(&self) -> &[bool] {
                &self.state
            }
            fn successors(&self) -> &[usize] {
                &self.successors
            }
            fn successors_mut(&mut self) -> &mut Vec<usize> {
                &mut self.successors
            }
        }
    };
}

machine_node!(StrategyNode, System, (rank, "rank"));
// In JSON, a counter-strategy's `"rank"` is the blocked guarantee.
machine_node!(
    CounterNode,
    Environment,
    (goal, "rank"),
    (assumption, "assumption")
);

/// An explicit strategy of the player of its nodes (see the module docs).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Machine<N> {
    /// Variable names: inputs then outputs.
    pub variables: Vec<String>,
    /// How many of `variables` are inputs.
    pub num_inputs: usize,
    /// The nodes.
    pub nodes: Vec<N>,
    /// Indices of the initial nodes.
    pub initial: Vec<usize>,
}

/// An explicit system strategy.
pub type Strategy = Machine<StrategyNode>;

/// An explicit environment strategy that defeats every system strategy.
pub type CounterStrategy = Machine<CounterNode>;

/// A machine file that does not have slugs' JSON layout.
#[derive(Debug, thiserror::Error)]
#[error("not a strategy in slugs' JSON layout: {0}")]
pub struct StrategyFormatError(pub String);

impl<N: MachineNode> Machine<N> {
    /// A play of the machine: from the first initial node, following first successors, at
    /// most `max_steps` nodes and none twice. The flag says whether the play stopped because
    /// its next node was already visited (it goes round again).
    pub fn play(&self, max_steps: usize) -> (Vec<usize>, bool) {
        let mut seen: Vec<usize> = Vec::new();
        let mut node = self.initial.first().copied();
        while let Some(n) = node {
            if seen.len() >= max_steps || seen.contains(&n) {
                break;
            }
            seen.push(n);
            node = self.nodes[n].successors().first().copied();
        }
        let loops = node.is_some_and(|n| seen.contains(&n));
        (seen, loops)
    }

    /// slugs' JSON layout: `{"version":0,"slugs":…,"variables":[…],"nodes":{"0":{"rank":…,
    /// "state":[0,1,…],"trans":[…]}}}` plus `"num_inputs"` and an `"initial"` list of node ids;
    /// a counter-strategy's `"rank"` is the blocked guarantee, and its nodes have an
    /// `"assumption"` too (the environment's pending liveness assumption).
    pub fn to_json(&self) -> String {
        let mut body = String::new();
        for (i, n) in self.nodes.iter().enumerate() {
            let memory = n.memory();
            let mut node = json!({
                "rank": memory[0],
                "state": n.state().iter().map(|&b| b as u8).collect::<Vec<_>>(),
                "trans": n.successors(),
            });
            for (&(key, _), value) in N::MEMORY.iter().zip(&memory).skip(1) {
                node[key] = json!(value);
            }
            let _ = write!(body, "{}\n\"{i}\":{node}", if i == 0 { "" } else { "," });
        }
        let v = json!({
            "slugs": concat!("dynabs-gr1 ", env!("CARGO_PKG_VERSION")),
            "variables": self.variables,
            "initial": self.initial,
            "num_inputs": self.num_inputs,
        });
        // Written by hand so that `version` comes first and nodes are in numeric order, as in
        // slugs' files (serde_json's map would sort the ids as strings).
        let mut out = String::from("{\"version\":0");
        for key in ["slugs", "variables", "num_inputs", "initial"] {
            let _ = write!(out, ",\"{key}\":{}", v[key]);
        }
        let _ = write!(out, ",\"nodes\":{{{body}\n}}}}\n");
        out
    }

    /// Reads [`Machine::to_json`]'s layout (and slugs' own, where `initial` is absent: then
    /// every node without a predecessor is initial, or node 0 when there is none).
    pub fn from_json(text: &str) -> Result<Self, StrategyFormatError> {
        let v: Value =
            serde_json::from_str(text).map_err(|e| StrategyFormatError(e.to_string()))?;
        let variables: Vec<String> = v["variables"]
            .as_array()
            .ok_or_else(|| bad("missing `variables`"))?
            .iter()
            .map(|x| x.as_str().map(str::to_string))
            .collect::<Option<_>>()
            .ok_or_else(|| bad("a variable is not a string"))?;
        let nodes = read_nodes(&v, variables.len())?;
        let initial = match v.get("initial").and_then(Value::as_array) {
            Some(a) => a
                .iter()
                .map(|t| t.as_u64().map(|t| t as usize).filter(|&t| t < nodes.len()))
                .collect::<Option<_>>()
                .ok_or_else(|| bad("bad initial node id"))?,
            None => roots(&nodes),
        };
        let num_inputs = match v.get("num_inputs") {
            None => 0,
            Some(n) => n
                .as_u64()
                .and_then(|n| usize::try_from(n).ok())
                .filter(|&n| n <= variables.len())
                .ok_or_else(|| bad("`num_inputs` must be a number of at most the variables"))?,
        };
        Ok(Machine {
            variables,
            num_inputs,
            nodes,
            initial,
        })
    }

    /// slugs' text layout: `State i with rank r -> <a:0, b:1>` and `\tWith successors : …`
    /// (a counter-strategy's memory reads `goal g, assumption a`).
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        for (i, n) in self.nodes.iter().enumerate() {
            let memory: Vec<String> = N::MEMORY
                .iter()
                .zip(n.memory())
                .map(|(&(_, name), value)| format!("{name} {value}"))
                .collect();
            let vals: Vec<String> = self
                .variables
                .iter()
                .zip(n.state())
                .map(|(v, &b)| format!("{v}:{}", b as u8))
                .collect();
            let _ = writeln!(
                out,
                "State {i} with {} -> <{}>",
                memory.join(", "),
                vals.join(", ")
            );
            let succ: Vec<String> = n.successors().iter().map(|s| s.to_string()).collect();
            let _ = writeln!(out, "\tWith successors : {}\n", succ.join(", "));
        }
        out
    }
}

fn bad(message: &str) -> StrategyFormatError {
    StrategyFormatError(message.to_string())
}

/// The `"nodes"` object of a JSON machine, as nodes numbered 0..n-1 with states of
/// `num_variables` values and successors among them.
fn read_nodes<N: MachineNode>(
    v: &Value,
    num_variables: usize,
) -> Result<Vec<N>, StrategyFormatError> {
    let obj = v["nodes"]
        .as_object()
        .ok_or_else(|| bad("missing `nodes`"))?;
    let mut nodes: Vec<Option<N>> = (0..obj.len()).map(|_| None).collect();
    for (k, n) in obj {
        let id: usize = k.parse().map_err(|_| bad("a node id is not a number"))?;
        if id >= nodes.len() {
            return Err(bad("node ids must be 0..n-1"));
        }
        nodes[id] = Some(read_node(n, num_variables)?);
    }
    let nodes: Vec<N> = nodes
        .into_iter()
        .collect::<Option<_>>()
        .ok_or_else(|| bad("missing node ids"))?;
    if nodes
        .iter()
        .flat_map(|n| n.successors())
        .any(|&s| s >= nodes.len())
    {
        return Err(bad("a successor id names no node"));
    }
    Ok(nodes)
}

fn read_node<N: MachineNode>(n: &Value, num_variables: usize) -> Result<N, StrategyFormatError> {
    let numbers = |key: &str, what: &str| -> Result<Vec<u64>, StrategyFormatError> {
        n[key]
            .as_array()
            .ok_or_else(|| bad(&format!("node without `{key}`")))?
            .iter()
            .map(|x| x.as_u64().ok_or_else(|| bad(what)))
            .collect()
    };
    let state = numbers("state", "state values must be 0 or 1")?
        .into_iter()
        .map(|b| (b <= 1).then_some(b == 1))
        .collect::<Option<Vec<bool>>>()
        .ok_or_else(|| bad("state values must be 0 or 1"))?;
    if state.len() != num_variables {
        return Err(bad("a state's length differs from the number of variables"));
    }
    let successors = numbers("trans", "bad successor id")?;
    let memory = N::MEMORY
        .iter()
        .map(|&(key, _)| n[key].as_u64().map(|m| m as usize))
        .collect::<Option<Vec<usize>>>()
        .ok_or_else(|| bad(&memory_missing::<N>()))?;
    Ok(N::new(
        &memory,
        state,
        successors.into_iter().map(|s| s as usize).collect(),
    ))
}

fn memory_missing<N: MachineNode>() -> String {
    let keys: Vec<String> = N::MEMORY.iter().map(|(k, _)| format!("`{k}`")).collect();
    format!("node without {}", keys.join(" or "))
}

/// The nodes without a predecessor, or node 0 when every node has one.
fn roots<N: MachineNode>(nodes: &[N]) -> Vec<usize> {
    let mut has_pred = vec![false; nodes.len()];
    nodes
        .iter()
        .flat_map(|n| n.successors())
        .for_each(|&s| has_pred[s] = true);
    let roots: Vec<usize> = (0..nodes.len()).filter(|&i| !has_pred[i]).collect();
    if roots.is_empty() && !nodes.is_empty() {
        vec![0]
    } else {
        roots
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_round_trip_and_bad_num_inputs() {
        let text = r#"{"variables":["x","y"],"num_inputs":1,"initial":[0],
            "nodes":{"0":{"rank":0,"state":[0,1],"trans":[1]},"1":{"rank":1,"state":[1,0],"trans":[0,1]}}}"#;
        let s = Strategy::from_json(text).unwrap();
        assert_eq!((s.num_inputs, s.nodes.len()), (1, 2));
        assert_eq!(Strategy::from_json(&s.to_json()).unwrap(), s);
        // more inputs than variables: an error, not a strategy whose users would index past
        // its states
        let e =
            Strategy::from_json(&text.replace("\"num_inputs\":1", "\"num_inputs\":3")).unwrap_err();
        assert!(e.to_string().contains("num_inputs"), "{e}");
        let e = Strategy::from_json(&text.replace("\"num_inputs\":1", "\"num_inputs\":-1"))
            .unwrap_err();
        assert!(e.to_string().contains("num_inputs"), "{e}");
        // slugs' own layout has no `num_inputs` and no `initial`
        let slugs = text.replace("\"num_inputs\":1,\"initial\":[0],", "");
        let s = Strategy::from_json(&slugs).unwrap();
        assert_eq!((s.num_inputs, s.initial.clone()), (0, vec![0]));
    }

    #[test]
    fn counter_strategies_round_trip() {
        let c = CounterStrategy {
            variables: vec!["r".into(), "g".into()],
            num_inputs: 1,
            nodes: vec![
                CounterNode {
                    goal: 1,
                    assumption: 0,
                    state: vec![true, false],
                    successors: vec![1],
                },
                CounterNode {
                    goal: 1,
                    assumption: 2,
                    state: vec![true, true],
                    successors: vec![0, 1],
                },
            ],
            initial: vec![0],
        };
        let json = c.to_json();
        assert!(
            json.contains("\"1\":{\"assumption\":2,\"rank\":1,")
                || json.contains("\"rank\":1,\"state\":[1,1],\"trans\":[0,1],\"assumption\":2"),
            "{json}"
        );
        assert_eq!(CounterStrategy::from_json(&json).unwrap(), c);
        assert!(c
            .to_text()
            .starts_with("State 0 with goal 1, assumption 0 -> <r:1, g:0>\n"));
        // A counter-strategy needs its second memory value.
        let e = CounterStrategy::from_json(
            &json
                .replace("\"assumption\":2,", "")
                .replace(",\"assumption\":2", ""),
        )
        .unwrap_err();
        assert!(e.to_string().contains("`assumption`"), "{e}");
        assert_eq!(c.play(8), (vec![0, 1], true));
    }
}
