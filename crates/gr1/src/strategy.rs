//! Explicit finite-state strategies and counter-strategies.
//!
//! A [`Strategy`] is a Mealy machine of the system: each node is a full assignment of the
//! variables (inputs then outputs, see [`Spec::state_order`](crate::spec::Spec::state_order))
//! plus a memory value, the index of the liveness guarantee currently pursued (`rank`, the
//! goal counter). Its successors are one node per environment move allowed by ρe.
//!
//! A [`CounterStrategy`] is the environment's: at each node the environment has fixed its next
//! input, and the successors are every system response allowed by ρs.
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

/// One node of an explicit strategy.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StrategyNode {
    /// Memory: the index of the system liveness guarantee being pursued.
    pub rank: usize,
    /// Values of the variables, inputs first, in [`Strategy::variables`] order.
    pub state: Vec<bool>,
    /// Indices of the successor nodes.
    pub successors: Vec<usize>,
}

/// An explicit system strategy (see the module docs).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Strategy {
    /// Variable names: inputs then outputs.
    pub variables: Vec<String>,
    /// How many of `variables` are inputs.
    pub num_inputs: usize,
    /// The nodes.
    pub nodes: Vec<StrategyNode>,
    /// Indices of the initial nodes.
    pub initial: Vec<usize>,
}

/// A strategy file that does not have slugs' JSON layout.
#[derive(Debug, thiserror::Error)]
#[error("not a strategy in slugs' JSON layout: {0}")]
pub struct StrategyFormatError(pub String);

impl Strategy {
    /// slugs' JSON layout: `{"version":0,"slugs":…,"variables":[…],"nodes":{"0":{"rank":…,
    /// "state":[0,1,…],"trans":[…]}}}` plus `"num_inputs"` and an `"initial"` list of node ids.
    pub fn to_json(&self) -> String {
        nodes_json(
            &self.variables,
            self.nodes.iter().map(|n| (n.rank, &n.state, &n.successors)),
            &self.initial,
            self.num_inputs,
            None,
        )
    }

    /// Reads [`Strategy::to_json`]'s layout (and slugs' own, where `initial` is absent: then
    /// every node without a predecessor is initial, or node 0 when there is none).
    pub fn from_json(text: &str) -> Result<Strategy, StrategyFormatError> {
        let v: Value =
            serde_json::from_str(text).map_err(|e| StrategyFormatError(e.to_string()))?;
        let bad = |m: &str| StrategyFormatError(m.to_string());
        let variables: Vec<String> = v["variables"]
            .as_array()
            .ok_or_else(|| bad("missing `variables`"))?
            .iter()
            .map(|x| {
                x.as_str()
                    .map(str::to_string)
                    .ok_or_else(|| bad("a variable is not a string"))
            })
            .collect::<Result<_, _>>()?;
        let obj = v["nodes"]
            .as_object()
            .ok_or_else(|| bad("missing `nodes`"))?;
        let mut nodes = vec![None; obj.len()];
        for (k, n) in obj {
            let id: usize = k.parse().map_err(|_| bad("a node id is not a number"))?;
            if id >= nodes.len() {
                return Err(bad("node ids must be 0..n-1"));
            }
            let state = n["state"]
                .as_array()
                .ok_or_else(|| bad("node without `state`"))?
                .iter()
                .map(|b| match b.as_u64() {
                    Some(0) => Ok(false),
                    Some(1) => Ok(true),
                    _ => Err(bad("state values must be 0 or 1")),
                })
                .collect::<Result<Vec<_>, _>>()?;
            if state.len() != variables.len() {
                return Err(bad("a state's length differs from the number of variables"));
            }
            let successors = n["trans"]
                .as_array()
                .ok_or_else(|| bad("node without `trans`"))?
                .iter()
                .map(|t| {
                    t.as_u64()
                        .map(|t| t as usize)
                        .ok_or_else(|| bad("bad successor id"))
                })
                .collect::<Result<Vec<_>, _>>()?;
            let rank = n["rank"]
                .as_u64()
                .ok_or_else(|| bad("node without `rank`"))? as usize;
            nodes[id] = Some(StrategyNode {
                rank,
                state,
                successors,
            });
        }
        let nodes: Vec<StrategyNode> = nodes
            .into_iter()
            .collect::<Option<_>>()
            .ok_or_else(|| bad("missing node ids"))?;
        if nodes
            .iter()
            .flat_map(|n| &n.successors)
            .any(|&s| s >= nodes.len())
        {
            return Err(bad("a successor id names no node"));
        }
        let initial = match v.get("initial").and_then(Value::as_array) {
            Some(a) => a
                .iter()
                .map(|t| {
                    t.as_u64()
                        .map(|t| t as usize)
                        .filter(|&t| t < nodes.len())
                        .ok_or_else(|| bad("bad initial node id"))
                })
                .collect::<Result<Vec<_>, _>>()?,
            None => {
                let mut has_pred = vec![false; nodes.len()];
                nodes
                    .iter()
                    .flat_map(|n| &n.successors)
                    .for_each(|&s| has_pred[s] = true);
                let roots: Vec<usize> = (0..nodes.len()).filter(|&i| !has_pred[i]).collect();
                if roots.is_empty() && !nodes.is_empty() {
                    vec![0]
                } else {
                    roots
                }
            }
        };
        let num_inputs = match v.get("num_inputs") {
            None => 0,
            Some(n) => n
                .as_u64()
                .and_then(|n| usize::try_from(n).ok())
                .filter(|&n| n <= variables.len())
                .ok_or_else(|| bad("`num_inputs` must be a number of at most the variables"))?,
        };
        Ok(Strategy {
            variables,
            num_inputs,
            nodes,
            initial,
        })
    }

    /// slugs' text layout: `State i with rank r -> <a:0, b:1>` and `\tWith successors : …`.
    pub fn to_text(&self) -> String {
        nodes_text(
            &self.variables,
            self.nodes
                .iter()
                .map(|n| (format!("rank {}", n.rank), &n.state, &n.successors)),
        )
    }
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

/// An explicit environment strategy that defeats every system strategy.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CounterStrategy {
    /// Variable names: inputs then outputs.
    pub variables: Vec<String>,
    /// How many of `variables` are inputs.
    pub num_inputs: usize,
    /// The nodes.
    pub nodes: Vec<CounterNode>,
    /// Indices of the initial nodes.
    pub initial: Vec<usize>,
}

impl CounterStrategy {
    /// A play of the environment's strategy: from the first initial node, following first
    /// successors, at most `max_steps` nodes and none twice. The flag says whether the play
    /// stopped because its next node was already visited (it goes round again).
    pub fn play(&self, max_steps: usize) -> (Vec<usize>, bool) {
        let mut seen: Vec<usize> = Vec::new();
        let mut node = self.initial.first().copied();
        while let Some(n) = node {
            if seen.len() >= max_steps || seen.contains(&n) {
                break;
            }
            seen.push(n);
            node = self.nodes[n].successors.first().copied();
        }
        let loops = node.is_some_and(|n| seen.contains(&n));
        (seen, loops)
    }

    /// The same JSON layout as [`Strategy::to_json`], with `"rank"` = the blocked guarantee
    /// and `"assumption"` = the environment's pending liveness assumption.
    pub fn to_json(&self) -> String {
        let extra: Vec<usize> = self.nodes.iter().map(|n| n.assumption).collect();
        nodes_json(
            &self.variables,
            self.nodes.iter().map(|n| (n.goal, &n.state, &n.successors)),
            &self.initial,
            self.num_inputs,
            Some(("assumption", &extra)),
        )
    }

    /// slugs-like text: `State i with goal g, assumption a -> <…>`.
    pub fn to_text(&self) -> String {
        nodes_text(
            &self.variables,
            self.nodes.iter().map(|n| {
                (
                    format!("goal {}, assumption {}", n.goal, n.assumption),
                    &n.state,
                    &n.successors,
                )
            }),
        )
    }
}

fn nodes_json<'a>(
    variables: &[String],
    nodes: impl Iterator<Item = (usize, &'a Vec<bool>, &'a Vec<usize>)>,
    initial: &[usize],
    num_inputs: usize,
    extra: Option<(&str, &[usize])>,
) -> String {
    let mut body = String::new();
    for (i, (rank, state, succ)) in nodes.enumerate() {
        let mut node = json!({
            "rank": rank,
            "state": state.iter().map(|&b| b as u8).collect::<Vec<_>>(),
            "trans": succ,
        });
        if let Some((key, values)) = extra {
            node[key] = json!(values[i]);
        }
        let _ = write!(body, "{}\n\"{i}\":{node}", if i == 0 { "" } else { "," });
    }
    let v = json!({
        "slugs": concat!("dynabs-gr1 ", env!("CARGO_PKG_VERSION")),
        "variables": variables,
        "initial": initial,
        "num_inputs": num_inputs,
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

fn nodes_text<'a>(
    variables: &[String],
    nodes: impl Iterator<Item = (String, &'a Vec<bool>, &'a Vec<usize>)>,
) -> String {
    let mut out = String::new();
    for (i, (memory, state, succ)) in nodes.enumerate() {
        let vals: Vec<String> = variables
            .iter()
            .zip(state)
            .map(|(n, &b)| format!("{n}:{}", b as u8))
            .collect();
        let _ = writeln!(out, "State {i} with {memory} -> <{}>", vals.join(", "));
        let succ: Vec<String> = succ.iter().map(|s| s.to_string()).collect();
        let _ = writeln!(out, "\tWith successors : {}\n", succ.join(", "));
    }
    out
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
}
