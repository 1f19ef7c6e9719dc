//! The spec's transition rules on explicit strategy states: ρe for the environment's moves
//! (the simulated environment respects it), ρs for the strategy's (the monitor checks it).

use gr1::spec::{eval, Spec};

/// Value of variable `var` (primed or not) for a transition from `pre` to `post`.
fn value(strategy_order: &[usize], pre: &[bool], post: &[bool], var: usize, primed: bool) -> bool {
    let k = strategy_order
        .iter()
        .position(|&v| v == var)
        .expect("every variable is in the state");
    if primed {
        post[k]
    } else {
        pre[k]
    }
}

/// Whether ρe allows the environment to move from state `pre` to the inputs `next_inputs`.
pub(crate) fn env_allows(spec: &Spec, pre: &[bool], next_inputs: &[bool]) -> bool {
    let order = spec.state_order();
    let mut post = pre.to_vec();
    post[..next_inputs.len()].copy_from_slice(next_inputs);
    spec.env_trans
        .iter()
        .all(|c| eval(&spec.exprs, c.root, |v, p| value(&order, pre, &post, v, p)))
}

/// Whether ρs allows the step from state `pre` to state `post`.
pub(crate) fn sys_allows(spec: &Spec, pre: &[bool], post: &[bool]) -> bool {
    let order = spec.state_order();
    spec.sys_trans
        .iter()
        .all(|c| eval(&spec.exprs, c.root, |v, p| value(&order, pre, post, v, p)))
}
