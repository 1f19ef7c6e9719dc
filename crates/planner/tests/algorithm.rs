//! Algorithm 1 on the paper's Fig. 1 story with a table of which controllers exist: the first
//! strategy stays in r2, which no controller can do inside {r2}; problem (5) finds a loop
//! through the neighbours, the invariant is relaxed (eq. 7) and the re-synthesized strategy is
//! implementable.

use abstraction::{ControlledAbstraction, Layout, MissionSpec};
use planner::algorithm::{run, Implementer, Settings, Verdict};
use planner::walk::{RegionId, Transition};

const MISSION: &str = "\
sensors: person
assumptions:
  initially r1
  always next(not r1) -> next(not person)
  always eventually not person
guarantees:
  initially heading(r1)
  always heading(r1) and next(r1 and person) -> next(heading(r1))
  always eventually r2
";

/// Controllers exist for every move except staying inside a small region (r2, r3) within that
/// region alone; the minimal funnel of such a self-loop touches the neighbours (feasible),
/// unless `infeasible` says otherwise, or only the region itself when `inside` says so.
struct Table {
    small: Vec<RegionId>,
    infeasible: bool,
    inside: bool,
    built: Vec<(Transition, Vec<RegionId>)>,
}

impl Implementer for Table {
    type Controller = Vec<RegionId>;
    fn implement(&mut self, t: &Transition, allowed: &[RegionId]) -> Result<Vec<RegionId>, String> {
        if self.small.contains(&t.region) && t.action == t.region && allowed.len() < 2 {
            return Err("cannot turn inside a small region".into());
        }
        self.built.push((*t, allowed.to_vec()));
        Ok(allowed.to_vec())
    }
    fn minimal(&mut self, t: &Transition) -> Option<(Vec<RegionId>, Vec<RegionId>)> {
        if self.infeasible || !self.small.contains(&t.region) {
            return None;
        }
        let reach = usize::from(!self.inside);
        let touched: Vec<RegionId> = (0..3)
            .filter(|r: &usize| r.abs_diff(t.region.index()) <= reach)
            .map(RegionId::new)
            .collect();
        Some((touched.clone(), touched))
    }
}

fn setup() -> (
    ControlledAbstraction,
    impl Fn(&ControlledAbstraction) -> Result<(gr1::Spec, Layout), String>,
) {
    setup_with(MISSION.to_string())
}

/// The Fig. 1 abstraction (three regions in a row) with `mission`.
fn setup_with(
    mission: String,
) -> (
    ControlledAbstraction,
    impl Fn(&ControlledAbstraction) -> Result<(gr1::Spec, Layout), String>,
) {
    let r = RegionId::new;
    let edges = [(r(0), r(1)), (r(1), r(2))];
    let abs = ControlledAbstraction::topology(["r1", "r2", "r3"], &edges).unwrap();
    let encode = move |abs: &ControlledAbstraction| {
        let mission = MissionSpec::parse("fig1.spec", &mission, abs).map_err(|e| e.to_string())?;
        let spec = abs.encode(&mission).map_err(|e| e.to_string())?;
        let layout = Layout::of(&spec, abs.regions())?;
        Ok((spec, layout))
    };
    (abs, encode)
}

/// Algorithm 1 on the Fig. 1 abstraction with the table of controllers.
fn run_table(infeasible: bool) -> planner::algorithm::Outcome<Vec<RegionId>> {
    run_with(infeasible, false)
}

/// [`run_table`], with the minimal funnels inside the region itself when `inside`.
fn run_with(infeasible: bool, inside: bool) -> planner::algorithm::Outcome<Vec<RegionId>> {
    let (abs, encode) = setup();
    let mut table = Table {
        small: vec![RegionId::new(1), RegionId::new(2)],
        infeasible,
        inside,
        built: Vec::new(),
    };
    run(
        abs,
        &encode,
        &mut table,
        &Settings::default(),
        &mut |_, _| {},
    )
    .unwrap()
}

#[test]
fn failed_self_loop_is_adapted_and_the_result_is_implementable() {
    let outcome = run_table(false);
    assert_eq!(outcome.verdict, Verdict::Implementable);
    assert!(
        outcome.realizability_calls >= 2,
        "the first strategy must have failed"
    );
    let first = &outcome.iterations[0];
    assert!(
        first
            .p_fail
            .iter()
            .all(|t| t.action == t.region && t.region != RegionId::new(0)),
        "{:?}",
        first.p_fail
    );
    assert!(!first.adaptations.is_empty());
    assert!(
        outcome.abstraction.memories().len() + outcome.abstraction.conditioned_invariants().count()
            >= 1
    );
    // Every transition of the final strategy has a controller, and earlier ones were reused.
    let last = outcome.iterations.last().unwrap();
    assert!(last.p_fail.is_empty());
    assert_eq!(outcome.controllers.len(), last.transitions);
    assert!(last.funnels_reused > 0);
    let strategy = outcome.strategy.as_ref().unwrap();
    gr1::check::check(&outcome.spec, strategy, gr1::InitSemantics::Default).unwrap();
}
#[test]
fn infeasible_self_loop_removes_the_transition() {
    let outcome = run_table(true);
    let first = &outcome.iterations[0];
    assert!(first
        .adaptations
        .iter()
        .any(|a| matches!(a.kind, abstraction::AdaptationKind::Removed { .. })));
    assert!(outcome.abstraction.removed_transitions().count() >= 1);
    // Without the self-loop in r2 the robot must keep moving: still implementable here.
    assert_ne!(outcome.verdict, Verdict::Stuck);
}

/// A failed transition whose problem-(5) funnel stays inside its own invariant is implemented
/// by that funnel as it is: no relaxation to the same set, no memory proposition, and the
/// same specification implementable at the next call.
#[test]
fn a_minimal_funnel_inside_the_invariant_repairs_without_adapting() {
    let outcome = run_with(false, true);
    assert_eq!(outcome.verdict, Verdict::Implementable);
    let first = &outcome.iterations[0];
    assert!(!first.p_fail.is_empty());
    assert!(first.adaptations.is_empty(), "{:?}", first.adaptations);
    assert_eq!(first.repaired, first.p_fail);
    assert!(outcome.abstraction.memories().is_empty());
    // The abstraction did not change: the same strategy is walked again, not re-synthesized.
    assert_eq!(outcome.realizability_calls, 1);
    assert_eq!(outcome.iterations.len(), 2);
    let last = outcome.iterations.last().unwrap();
    assert!(last.p_fail.is_empty());
    assert_eq!(outcome.controllers.len(), last.transitions);
}

/// Every controller exists; reactive composition fails for every mid-flight switch when
/// `fail` (and `composed` counts the calls).
struct Composing {
    fail: bool,
    composed: usize,
}

impl Implementer for Composing {
    type Controller = Vec<RegionId>;
    fn implement(&mut self, _: &Transition, allowed: &[RegionId]) -> Result<Vec<RegionId>, String> {
        Ok(allowed.to_vec())
    }
    fn minimal(&mut self, _: &Transition) -> Option<(Vec<RegionId>, Vec<RegionId>)> {
        None
    }
    fn compose(
        &mut self,
        _: &[Transition],
        switches: &[planner::walk::Switch],
        _: &mut std::collections::BTreeMap<Transition, Vec<RegionId>>,
    ) -> Vec<planner::walk::Switch> {
        self.composed += 1;
        if self.fail {
            switches.to_vec()
        } else {
            Vec::new()
        }
    }
}

/// A patrol whose first goal an alarm also meets: the strategy may turn back mid-flight.
const ALARM: &str = "\
sensors: alarm
assumptions:
  initially r1 and not alarm
guarantees:
  initially heading(r1)
  always eventually r3 or alarm
  always eventually r1
";

/// [`ALARM`], where the alarm also forbids heading for r3: raised on the way there, the
/// strategy must turn mid-flight.
fn must_turn() -> String {
    format!("{ALARM}  always next(alarm) -> next(not heading(r3))\n")
}

fn run_composing(fail: bool) -> (planner::algorithm::Outcome<Vec<RegionId>>, usize) {
    run_composing_on(ALARM.to_string(), fail)
}

fn run_composing_on(
    mission: String,
    fail: bool,
) -> (planner::algorithm::Outcome<Vec<RegionId>>, usize) {
    let (abs, encode) = setup_with(mission);
    let mut implementer = Composing { fail, composed: 0 };
    let outcome = run(
        abs,
        &encode,
        &mut implementer,
        &Settings::default(),
        &mut |_, _| {},
    )
    .unwrap();
    (outcome, implementer.composed)
}

/// Definition 4's second half: a mid-flight switch that fails reactive composition becomes a
/// wait for the completion, the loop synthesizes again, and the final strategy (checked
/// against its own spec) makes no failed switch except out of a stay.
#[test]
fn failed_reactive_composition_makes_the_strategy_wait_for_completions() {
    let (composed, calls) = run_composing(false);
    assert_eq!(composed.verdict, Verdict::Implementable);
    assert_eq!((composed.realizability_calls, calls), (1, 1));
    let moving = |s: &&planner::walk::Switch| s.from.action != s.from.region;
    assert!(
        composed.switches.iter().any(|s| moving(&s)),
        "the first strategy switches mid-flight: {:?}",
        composed.switches
    );
    let (outcome, calls) = run_composing(true);
    assert_eq!(outcome.verdict, Verdict::Implementable);
    assert!(outcome.realizability_calls >= 2 && calls >= 2);
    let waits: Vec<_> = outcome.abstraction.waits().collect();
    assert!(!waits.is_empty());
    let adapted = outcome.iterations.iter().flat_map(|it| &it.adaptations);
    assert_eq!(
        adapted
            .filter(|a| matches!(a.kind, abstraction::AdaptationKind::Waits { .. }))
            .count(),
        waits.len()
    );
    assert!(
        outcome.switches.iter().all(|s| !moving(&s)),
        "{:?}",
        outcome.switches
    );
    let last = outcome.iterations.last().unwrap();
    assert_eq!(last.switches, outcome.switches.len());
    let strategy = outcome.strategy.as_ref().unwrap();
    gr1::check::check(&outcome.spec, strategy, gr1::InitSemantics::Default).unwrap();
}

/// A failed switch the specification needs (its wait makes it unrealizable) stays in the
/// strategy, listed as required; the other failed ones wait.
#[test]
fn a_failed_switch_the_specification_needs_stays_required() {
    let (outcome, _) = run_composing_on(must_turn(), true);
    assert_eq!(outcome.verdict, Verdict::Implementable);
    let required: Vec<_> = outcome
        .iterations
        .iter()
        .flat_map(|it| it.required.iter().copied())
        .collect();
    assert!(!required.is_empty());
    let moving: Vec<_> = outcome
        .switches
        .iter()
        .filter(|s| s.from.action != s.from.region)
        .collect();
    assert!(
        !moving.is_empty(),
        "the strategy must turn: {:?}",
        outcome.switches
    );
    assert!(
        moving.iter().all(|s| required.contains(s)),
        "{moving:?} vs {required:?}"
    );
    // Each required switch was tried with its wait: the specification is unrealizable then.
    let (spec, _) = {
        let (_, encode) = setup_with(must_turn());
        let mut abs = outcome.abstraction.clone();
        let s = required[0];
        abs.wait_for_completion(s.from.pred, s.from.region, s.from.action, s.to)
            .unwrap();
        encode(&abs).unwrap()
    };
    let solver = gr1::symbolic::Solver::new(&spec, &gr1::symbolic::Options::default()).unwrap();
    assert!(!solver.realizable());
    let strategy = outcome.strategy.as_ref().unwrap();
    gr1::check::check(&outcome.spec, strategy, gr1::InitSemantics::Default).unwrap();
}
