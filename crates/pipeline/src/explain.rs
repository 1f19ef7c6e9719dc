//! Why an adapted mission became unrealizable (the paper's future work): the adaptations of
//! the last adapting iteration, and the environment's counter-strategy on the final spec —
//! checked by the explicit-state checker — with its first moves in region names.

use crate::error::Error;
use abstraction::ControlledAbstraction;
use gr1::strategy::CounterStrategy;
use gr1::symbolic::{Options, Solver};
use planner::algorithm::{Outcome, Verdict};

/// The explanation of an unrealizable outcome.
pub struct Unrealizability {
    /// 1-based iteration whose adaptations led to the unrealizable spec (None: the original
    /// spec already was).
    pub after_iteration: Option<usize>,
    /// Those adaptations.
    pub adaptations: Vec<String>,
    /// The verified counter-strategy (None when it was too large to extract).
    pub counter: Option<CounterStrategy>,
    /// A play of the counter-strategy from an initial state, as labelled states.
    pub first_moves: Vec<String>,
}

/// The explanation when `outcome` is unrealizable; `options` are the synthesis options of the
/// run (semantics, limits).
pub fn explain<C>(
    outcome: &Outcome<C>,
    abs: &ControlledAbstraction,
    options: &Options,
) -> Result<Option<Unrealizability>, Error> {
    if outcome.verdict != Verdict::Unrealizable {
        return Ok(None);
    }
    let adapting = outcome
        .iterations
        .iter()
        .enumerate()
        .rev()
        .find(|(_, it)| !it.adaptations.is_empty());
    let solver = Solver::new(&outcome.spec, options)?;
    let counter = match solver.counter_strategy(&outcome.spec) {
        Ok(c) => c,
        Err(
            gr1::symbolic::SynthError::StrategyTooLarge(_)
            | gr1::symbolic::SynthError::StrategyMemory { .. },
        ) => None,
        Err(e) => return Err(e.into()),
    };
    if let Some(c) = &counter {
        crate::error::checked(&outcome.spec, c, options.semantics)?;
    }
    let first_moves = counter
        .as_ref()
        .map(|c| play(c, abs, 6))
        .unwrap_or_default();
    Ok(Some(Unrealizability {
        after_iteration: adapting.map(|(i, _)| i + 1),
        adaptations: adapting
            .map(|(_, it)| it.adaptations.iter().map(|a| a.to_string()).collect())
            .unwrap_or_default(),
        counter,
        first_moves,
    }))
}

/// Up to `steps` states of the counter-strategy from its first initial state, following the
/// first successor, stopping when a state repeats.
fn play(c: &CounterStrategy, abs: &ControlledAbstraction, steps: usize) -> Vec<String> {
    c.play(steps)
        .0
        .into_iter()
        .map(|n| abs.state_label(&c.variables, &c.nodes[n].state))
        .collect()
}
