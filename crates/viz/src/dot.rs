//! Graphviz DOT of explicit strategies.
//!
//! ```
//! use gr1::strategy::{Strategy, StrategyNode};
//! let s = Strategy {
//!     variables: vec!["r".into(), "g".into()],
//!     num_inputs: 1,
//!     nodes: vec![StrategyNode { rank: 0, state: vec![true, false], successors: vec![0] }],
//!     initial: vec![0],
//! };
//! let dot = viz::dot::strategy_dot(&s, &|_, _| None);
//! assert!(dot.contains("n0 -> n0"));
//! assert!(dot.contains("r"));
//! ```

use gr1::strategy::Strategy;
use std::fmt::Write as _;

/// Escapes a label for a double-quoted DOT string.
fn escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

/// The strategy as a DOT digraph. Each node shows its goal counter and the variables that are
/// true (inputs, then outputs after `|`); `label(node_id, state)` may replace that text, e.g. by
/// region names. Initial nodes are drawn with a double border.
pub fn strategy_dot(
    strategy: &Strategy,
    label: &dyn Fn(usize, &[bool]) -> Option<String>,
) -> String {
    let mut out = String::from("digraph strategy {\n  node [shape=box, fontname=\"Helvetica\"];\n");
    let mut initial = vec![false; strategy.nodes.len()];
    for &i in &strategy.initial {
        if i < initial.len() {
            initial[i] = true;
        }
    }
    for (i, n) in strategy.nodes.iter().enumerate() {
        let text = label(i, &n.state).unwrap_or_else(|| {
            let on = |range: std::ops::Range<usize>| -> String {
                range
                    .filter(|&k| n.state[k])
                    .map(|k| strategy.variables[k].as_str())
                    .collect::<Vec<_>>()
                    .join(" ")
            };
            let ni = strategy.num_inputs.min(n.state.len());
            format!("{} | {}", on(0..ni), on(ni..n.state.len()))
        });
        let _ = writeln!(
            out,
            "  n{i} [label=\"{i} (goal {})\\n{}\"{}];",
            n.rank,
            escape(&text),
            if initial[i] { ", peripheries=2" } else { "" }
        );
    }
    for (i, n) in strategy.nodes.iter().enumerate() {
        for s in &n.successors {
            let _ = writeln!(out, "  n{i} -> n{s};");
        }
    }
    out.push_str("}\n");
    out
}
