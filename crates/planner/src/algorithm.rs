//! Algorithm 1: synthesize on S_r, implement every used transition (atomCtrl), collect
//! P_fail, adapt by (5)–(8), re-synthesize; stop when implementable or unrealizable.
//!
//! Definition 4 asks for both compositions. Sequential composition (4.1) is the funnels'
//! outlets in their successors' inlets; reactive composition (4.2), the new transition's
//! funnels covering the states of a mid-flight switch, is checked once every used transition
//! is implemented ([`Implementer::compose`]): a switch that fails it makes the strategy wait
//! for the active move's completion ([`ControlledAbstraction::wait_for_completion`]), and the
//! loop synthesizes again — except a switch out of a stay (the abstraction does not see a
//! self-loop's completion) and one the specification needs (with its wait the specification
//! is unrealizable: the paper's inspection task must stop heading for T_j at once when a
//! defect is seen elsewhere); those stay with the executor, which defers them.
//!
//! The loop is generic over how transitions are implemented ([`Implementer`]: the funnels
//! layer in `dynabs run`, a table in tests) and how the abstraction is encoded (a closure:
//! the mission compiler), so Algorithm 1 itself is tested without geometry.

use crate::walk::{
    initial_transitions, used_switches, used_transitions, RegionId, Switch, Transition,
};
use abstraction::{Adaptation, ControlledAbstraction, Layout};
use gr1::spec::Spec;
use gr1::strategy::Strategy;
use gr1::symbolic::{Options, Solver, SynthError};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// The encoding of an abstraction: the spec φ' and where its propositions sit in a strategy
/// state.
pub type Encoder<'a> = &'a dyn Fn(&ControlledAbstraction) -> Result<(Spec, Layout), String>;

/// How atomic controllers are built.
pub trait Implementer {
    /// A verified atomic controller (funnel).
    type Controller: Clone;
    /// κ_jk for `t`, staying in `allowed` (Π_inv or Π̂_inv); `Err(reason)` when none is found.
    fn implement(
        &mut self,
        t: &Transition,
        allowed: &[RegionId],
    ) -> Result<Self::Controller, String>;
    /// [`Implementer::implement`] for several transitions, given in walk order; the results
    /// must be those of implementing them one by one in that order (an implementer may build
    /// independent ones in parallel).
    fn implement_all(
        &mut self,
        jobs: &[(Transition, Vec<RegionId>)],
    ) -> Vec<Result<Self::Controller, String>> {
        jobs.iter().map(|(t, a)| self.implement(t, a)).collect()
    }
    /// How many results so far were recalled from an earlier run's cache rather than built
    /// (so the progress report does not call them computed).
    fn recalled(&self) -> usize {
        0
    }
    /// Problem (5): the smallest controller for `t` that ignores the invariant and stays in the
    /// free workspace; `Some((controller, regions it touches))` gives Π̂_inv by (6), `None`
    /// means infeasible.
    fn minimal(&mut self, t: &Transition) -> Option<(Self::Controller, Vec<RegionId>)>;
    /// Reactive composition (Definition 4.2) of a strategy's mid-flight `switches`, given the
    /// iteration's `controllers` (one per used transition; an implementer may add to them,
    /// e.g. coverage funnels, and the additions are kept) and the `initial` transitions an
    /// execution starts with (whose controllers may first be widened to cover the start
    /// regions: that widens the states of the switches out of them): the switches that fail
    /// it, whose new transition's controller does not cover the states the robot may be in
    /// when the switch comes. By default every switch composes: an executor that defers a
    /// switch until the robot is in an inlet of the new controller, or to the completion,
    /// stays inside verified controllers.
    fn compose(
        &mut self,
        initial: &[Transition],
        switches: &[Switch],
        controllers: &mut BTreeMap<Transition, Self::Controller>,
    ) -> Vec<Switch> {
        let _ = (initial, switches, controllers);
        Vec::new()
    }
}

/// One pass of the loop (lines 5–18 of Algorithm 1).
#[derive(Clone, Debug, Default)]
pub struct Iteration {
    /// Synthesis time of this iteration's realizability call.
    pub synthesis_time: Duration,
    /// States of the strategy.
    pub strategy_states: usize,
    /// Transitions the strategy uses.
    pub transitions: usize,
    /// Controllers built in this iteration (successful or not; not counting cached ones).
    pub funnels_computed: usize,
    /// Controllers taken from earlier iterations.
    pub funnels_reused: usize,
    /// Controllers taken from an earlier run's cache (re-validated), not built.
    pub funnels_cached: usize,
    /// P_fail: the transitions that could not be implemented.
    pub p_fail: Vec<Transition>,
    /// What was changed in the abstraction.
    pub adaptations: Vec<Adaptation>,
    /// Failed transitions whose problem-(5) funnel stays inside their invariant: that funnel
    /// implements them as they are, with no adaptation (a relaxation to the same set would add
    /// a memory proposition that changes nothing).
    pub repaired: Vec<Transition>,
    /// Memory propositions in the encoded spec.
    pub memory_propositions: usize,
    /// The strategy's mid-flight switches, once every used transition is implemented.
    pub switches: usize,
    /// The switches that failed reactive composition ([`Implementer::compose`]).
    pub p_compose: Vec<Switch>,
    /// Failed switches the specification needs: with a wait before them it is unrealizable
    /// (the executor defers them).
    pub required: Vec<Switch>,
}

/// How Algorithm 1 ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Realizable and every used transition has a verified controller.
    Implementable,
    /// The adapted specification is unrealizable (the last adaptations made it so).
    Unrealizable,
    /// Some failure could not be adapted any further.
    Stuck,
}

/// The result of Algorithm 1.
pub struct Outcome<C> {
    /// How it ended.
    pub verdict: Verdict,
    /// The final abstraction.
    pub abstraction: ControlledAbstraction,
    /// The final encoded spec.
    pub spec: Spec,
    /// The final strategy (when realizable).
    pub strategy: Option<Strategy>,
    /// The controller library: one per used transition, keyed by it.
    pub controllers: BTreeMap<Transition, C>,
    /// Per-iteration log.
    pub iterations: Vec<Iteration>,
    /// Number of realizability checks.
    pub realizability_calls: usize,
    /// Total time in synthesis.
    pub synthesis_time: Duration,
    /// Total time building controllers.
    pub funnel_time: Duration,
    /// The mid-flight switches of the final strategy (reactive composition, Definition 4.2;
    /// [`used_switches`]); empty unless implementable. Each switch's target transition has a
    /// controller in `controllers`. Of those that failed composition only switches out of a
    /// stay and switches the specification needs ([`Iteration::required`]) remain (the
    /// executor defers them).
    pub switches: Vec<Switch>,
}

/// Why Algorithm 1 could not run to a verdict.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// Encoding the abstraction failed.
    #[error("encoding the abstraction: {0}")]
    Encode(String),
    /// A resource limit in synthesis.
    #[error(transparent)]
    Synthesis(#[from] SynthError),
    /// The strategy names no region or no action in some state (an encoding bug).
    #[error(transparent)]
    Walk(#[from] crate::walk::WalkError),
    /// The abstraction rejected an adaptation.
    #[error("adapting the abstraction: {0}")]
    Adapt(String),
}

/// Settings of a run.
pub struct Settings {
    /// Synthesis options (semantics, limits).
    pub synthesis: Options,
    /// Give up after this many iterations.
    pub max_iterations: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            synthesis: Options::default(),
            max_iterations: 50,
        }
    }
}

/// A callback per iteration (progress reporting).
pub type OnIteration<'a> = &'a mut dyn FnMut(usize, &Iteration);

/// Runs Algorithm 1 from `abstraction`. `encode` turns an abstraction into the GR(1) spec φ'
/// and tells how to read regions and actions from strategy states.
pub fn run<I: Implementer>(
    mut abstraction: ControlledAbstraction,
    encode: Encoder<'_>,
    implementer: &mut I,
    settings: &Settings,
    on_iteration: OnIteration<'_>,
) -> Result<Outcome<I::Controller>, PlanError> {
    // Verified controllers are kept across iterations, keyed by transition and invariant.
    let mut library: BTreeMap<(Transition, Vec<RegionId>), I::Controller> = BTreeMap::new();
    let mut iterations = Vec::new();
    let mut calls = 0;
    let (mut synthesis_time, mut funnel_time) = (Duration::ZERO, Duration::ZERO);
    let mut switches = Vec::new();
    // Failed switches whose wait would make the specification unrealizable.
    let mut required = std::collections::BTreeSet::new();
    // The last spec, layout and strategy, while the abstraction has not changed since (an
    // iteration that only repaired failures): the next iteration walks them again.
    let mut unchanged = None;
    loop {
        let mut it = Iteration {
            memory_propositions: abstraction.memories().len(),
            ..Iteration::default()
        };
        let (spec, layout, strategy) = match unchanged.take() {
            Some(last) => last,
            None => {
                let (spec, layout) = encode(&abstraction).map_err(PlanError::Encode)?;
                let t0 = Instant::now();
                let solver = Solver::new(&spec, &settings.synthesis)?;
                calls += 1;
                let strategy = solver.strategy(&spec)?;
                it.synthesis_time = t0.elapsed();
                synthesis_time += it.synthesis_time;
                (spec, layout, strategy)
            }
        };
        let mut controllers = BTreeMap::new();
        let verdict = match &strategy {
            None => Some(Verdict::Unrealizable),
            Some(strategy) => {
                it.strategy_states = strategy.nodes.len();
                let used = used_transitions(strategy, &layout)?;
                it.transitions = used.len();
                let t1 = Instant::now();
                let mut jobs = Vec::new();
                for t in &used {
                    let key = (*t, invariant_of(&abstraction, t));
                    match library.get(&key) {
                        Some(c) => {
                            it.funnels_reused += 1;
                            controllers.insert(*t, c.clone());
                        }
                        None => jobs.push(key),
                    }
                }
                let recalled = implementer.recalled();
                let results = implementer.implement_all(&jobs);
                let cached = implementer.recalled() - recalled;
                it.funnels_cached = cached;
                it.funnels_computed = jobs.len().saturating_sub(cached);
                for (key, result) in jobs.iter().zip(results) {
                    match result {
                        Ok(c) => {
                            controllers.insert(key.0, c.clone());
                            library.insert(key.clone(), c);
                        }
                        Err(_) => it.p_fail.push(key.0),
                    }
                }
                if it.p_fail.is_empty() {
                    // Reactive composition (Definition 4.2): a failed switch becomes a wait
                    // for the completion, and the loop goes on.
                    let used = used_switches(strategy, &layout)?;
                    it.switches = used.len();
                    let initial = initial_transitions(strategy, &layout)?;
                    it.p_compose = implementer.compose(&initial, &used, &mut controllers);
                    for (t, c) in &controllers {
                        library.insert((*t, invariant_of(&abstraction, t)), c.clone());
                    }
                    funnel_time += t1.elapsed();
                    let t2 = Instant::now();
                    let mut waits = Waits {
                        encode,
                        options: &settings.synthesis,
                        required: &mut required,
                    };
                    calls += waits.add(&mut abstraction, &mut it)?;
                    synthesis_time += t2.elapsed();
                    if it.adaptations.is_empty() {
                        switches = used;
                    }
                    composed_verdict(&it, iterations.len(), settings)
                } else {
                    adapt(&mut abstraction, implementer, &mut library, &mut it)?;
                    funnel_time += t1.elapsed();
                    let stuck = (it.adaptations.is_empty() && it.repaired.is_empty())
                        || iterations.len() + 1 >= settings.max_iterations;
                    stuck.then_some(Verdict::Stuck)
                }
            }
        };
        on_iteration(iterations.len(), &it);
        let repaired_only = it.adaptations.is_empty() && !it.repaired.is_empty();
        iterations.push(it);
        if verdict.is_none() && repaired_only {
            unchanged = Some((spec, layout, strategy));
            continue;
        }
        if let Some(verdict) = verdict {
            return Ok(Outcome {
                verdict,
                abstraction,
                spec,
                strategy,
                controllers,
                iterations,
                realizability_calls: calls,
                synthesis_time,
                funnel_time,
                switches,
            });
        }
    }
}

/// The verdict of an iteration whose transitions are all implemented, after reactive
/// composition: implementable without a new wait, stuck at the iteration limit, else go on.
fn composed_verdict(it: &Iteration, done: usize, settings: &Settings) -> Option<Verdict> {
    if it.adaptations.is_empty() {
        Some(Verdict::Implementable)
    } else {
        (done + 1 >= settings.max_iterations).then_some(Verdict::Stuck)
    }
}

/// The invariant in force for `t` (Π̂_inv if conditioned, else Π_inv), as sorted region ids.
fn invariant_of(abstraction: &ControlledAbstraction, t: &Transition) -> Vec<RegionId> {
    abstraction
        .effective_invariant(t.pred, t.region, t.action)
        .map(|s| s.iter().copied().collect())
        .unwrap_or_else(|| vec![t.region, t.action])
}

/// Turns failed reactive compositions into waits for the completion
/// ([`ControlledAbstraction::wait_for_completion`]).
struct Waits<'w, 'e> {
    encode: Encoder<'e>,
    options: &'w Options,
    /// Failed switches found to be needed by the specification (kept across iterations:
    /// more waits only restrict it further).
    required: &'w mut std::collections::BTreeSet<Switch>,
}

impl Waits<'_, '_> {
    /// Adds a wait for each failed switch of `it` — except out of a stay (its completion is not
    /// seen in the abstraction: the wait would forbid leaving the stay) and one already known
    /// to be needed — as long as the specification stays realizable: all at once if it does,
    /// else one by one in order, a switch whose wait makes it unrealizable being needed
    /// ([`Iteration::required`]). Returns the realizability checks made.
    fn add(
        &mut self,
        abstraction: &mut ControlledAbstraction,
        it: &mut Iteration,
    ) -> Result<usize, PlanError> {
        let candidates: Vec<Switch> = it
            .p_compose
            .iter()
            .filter(|s| !s.from.is_stay() && !self.required.contains(s))
            .copied()
            .collect();
        if candidates.is_empty() {
            return Ok(0);
        }
        let mut all = abstraction.clone();
        let mut added = Vec::new();
        for s in &candidates {
            added.push(wait_for(&mut all, s)?);
        }
        let mut calls = 1;
        if self.realizable(&all)? {
            *abstraction = all;
            it.adaptations.extend(added.into_iter().filter(changed));
            return Ok(calls);
        }
        for s in candidates {
            let mut trial = abstraction.clone();
            let a = wait_for(&mut trial, &s)?;
            calls += 1;
            if self.realizable(&trial)? {
                *abstraction = trial;
                it.adaptations.extend(Some(a).filter(changed));
            } else {
                self.required.insert(s);
                it.required.push(s);
            }
        }
        Ok(calls)
    }

    fn realizable(&self, abstraction: &ControlledAbstraction) -> Result<bool, PlanError> {
        let (spec, _) = (self.encode)(abstraction).map_err(PlanError::Encode)?;
        Ok(Solver::new(&spec, self.options)?.realizable())
    }
}

/// The wait of failed switch `s`.
fn wait_for(abstraction: &mut ControlledAbstraction, s: &Switch) -> Result<Adaptation, PlanError> {
    let t = s.from;
    abstraction
        .wait_for_completion(t.pred, t.region, t.action, s.to)
        .map_err(|e| PlanError::Adapt(e.to_string()))
}

/// Whether an adaptation changed the abstraction (a wait added before changes nothing).
fn changed(a: &Adaptation) -> bool {
    !matches!(
        a.kind,
        abstraction::AdaptationKind::Waits { already: true, .. }
    )
}

/// Lines 6–14 of Algorithm 1: adapts each failed transition whose conditioned invariant is
/// still undefined — problem (5) feasible: relax by (6), (7), unless the minimal funnel stays
/// inside the invariant in force (then it implements the transition unchanged:
/// [`Iteration::repaired`]); infeasible: remove by (8).
fn adapt<I: Implementer>(
    abstraction: &mut ControlledAbstraction,
    implementer: &mut I,
    library: &mut BTreeMap<(Transition, Vec<RegionId>), I::Controller>,
    it: &mut Iteration,
) -> Result<(), PlanError> {
    for t in it.p_fail.clone() {
        let undefined = abstraction
            .conditioned_invariant(t.pred, t.region, t.action)
            .is_none()
            && !abstraction.removed_transitions().any(|r| r == t);
        if !undefined {
            continue;
        }
        let adaptation = match implementer.minimal(&t) {
            Some((controller, touched)) => {
                let mut allowed = touched.clone();
                allowed.sort_unstable();
                allowed.dedup();
                let current = invariant_of(abstraction, &t);
                if allowed.iter().all(|r| current.contains(r)) {
                    library.insert((t, current), controller);
                    it.repaired.push(t);
                    continue;
                }
                let a = abstraction
                    .relax_invariant(t.pred, t.region, t.action, allowed.iter().copied())
                    .map_err(|e| PlanError::Adapt(e.to_string()))?;
                // The minimal funnel is verified inside the relaxed invariant: keep it.
                library.insert((t, invariant_of(abstraction, &t)), controller);
                a
            }
            None => abstraction
                .remove_transition(t.pred, t.region, t.action)
                .map_err(|e| PlanError::Adapt(e.to_string()))?,
        };
        it.adaptations.push(adaptation);
    }
    Ok(())
}
