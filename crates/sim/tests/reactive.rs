//! Reactive composition (Definition 4.2) by coverage, end to end on a small map with real
//! funnels: Algorithm 1 with verified funnels, then the executor with `Reaction::Immediate`
//! under a script that raises the alarm while the robot is on its way. Where a coverage funnel
//! of the new transition holds the robot's state at the change, the switch happens at once and
//! stays inside verified funnels (no monitor violation); where none does, it waits (and a
//! controller that claims an inlet it does not have is caught by the monitor).

use abstraction::{ControlledAbstraction, MissionSpec};
use funnels::{Funnel, FunnelBuilder, Settings, Unicycle};
use planner::algorithm::{run, Outcome, Settings as PlanSettings, Verdict};
use planner::funnel_impl::FunnelImplementer;
use planner::walk::{RegionId, Transition};
use sim::events::Script;
use sim::funnel::FunnelController;
use sim::run::{
    simulate_into, AtomicController, Closures, Environment, Layout, Reaction, Setup, ViolationKind,
};
use std::collections::BTreeMap;
use workspace::Map;

/// A hall with two rooms beside it: the robot patrols the hall and `a` until an alarm (which
/// stays on once raised), then must never head for `a` again and patrol `b` instead — an alarm
/// while the robot heads for `a` forces a mid-flight switch.
const MAP: &str = r#"
boundary = [[0, 0], [11, 0], [11, 6], [0, 6]]
regions = [
  { name = "hall", points = [[0, 0], [8, 0], [8, 6], [0, 6]] },
  { name = "a", points = [[8, 3], [11, 3], [11, 6], [8, 6]] },
  { name = "b", points = [[8, 0], [11, 0], [11, 3], [8, 3]] },
]"#;

const MISSION: &str = "sensors: alarm
assumptions:
  initially hall and not alarm
  always alarm -> next(alarm)
guarantees:
  always eventually alarm or a
  always eventually alarm or hall
  always eventually not alarm or b
  always next(alarm) -> next(not heading(a))
";

/// The alarm is raised at `t`.
fn alarm_at(t: f64) -> Script {
    let text = format!("[[event]]\nt = {t}\nset = {{ alarm = true }}\n");
    Script::parse("alarm.toml", &text).unwrap()
}

struct Planned {
    map: Map,
    abs: ControlledAbstraction,
    outcome: Outcome<Funnel>,
    layout: Layout,
}

fn plan() -> Planned {
    let map = Map::from_toml_str(MAP, "hall.toml").unwrap();
    let abs = ControlledAbstraction::from_map_regions(&map, &["hall", "a", "b"]).unwrap();
    let mission = MissionSpec::parse("hall.spec", MISSION, &abs).unwrap();
    let robot = Unicycle::new(0.5, 1.0);
    let builder = FunnelBuilder::new(&map, &robot, Settings::default());
    let mut implementer = FunnelImplementer::new(builder, &map, abs.regions()).unwrap();
    let encode = |a: &ControlledAbstraction| -> Result<(gr1::Spec, Layout), String> {
        let spec = a.encode(&mission).map_err(|e| e.to_string())?;
        let layout = Layout::of(&spec, a.regions())?;
        Ok((spec, layout))
    };
    let outcome = run(
        abs.clone(),
        &encode,
        &mut implementer,
        &PlanSettings::default(),
        &mut |_, _| {},
    )
    .unwrap();
    assert_eq!(outcome.verdict, Verdict::Implementable);
    let layout = Layout::of(&outcome.spec, outcome.abstraction.regions()).unwrap();
    drop(implementer);
    Planned {
        abs: outcome.abstraction.clone(),
        map,
        outcome,
        layout,
    }
}

/// A controller that claims every state is in its inlet (entered where the real one would
/// enter, else at time 0): an executor that trusts it switches at once, covered or not.
struct Hasty<'c, 'f>(&'c FunnelController<'f>);

impl AtomicController for Hasty<'_, '_> {
    fn duration(&self) -> f64 {
        self.0.duration()
    }
    fn command(&self, t: f64, x: &[f64]) -> [f64; 2] {
        self.0.command(t, x)
    }
    fn in_funnel(&self, t: f64, x: &[f64]) -> bool {
        self.0.in_funnel(t, x)
    }
    fn entry(&self, x: &[f64]) -> Option<f64> {
        Some(self.0.entry(x).unwrap_or(0.0))
    }
    fn allows_region(&self, r: RegionId) -> bool {
        self.0.allows_region(r)
    }
}

/// Simulates the library `funnels` (hasty: every controller claims every state) under
/// `script`, recording every step.
fn simulate_with(
    p: &Planned,
    funnels: &BTreeMap<Transition, Funnel>,
    script: &Script,
    hasty: bool,
) -> sim::run::Run {
    let robot = Unicycle::new(0.5, 1.0);
    let invariant = |t: &Transition| -> Vec<RegionId> {
        p.abs
            .effective_invariant(t.pred, t.region, t.action)
            .map(|s| s.iter().copied().collect())
            .unwrap_or_else(|| vec![t.region, t.action])
    };
    let controllers: BTreeMap<Transition, FunnelController<'_>> = funnels
        .iter()
        .map(|(t, f)| (*t, FunnelController::new(f, robot, invariant(t))))
        .collect();
    let claims: BTreeMap<Transition, Hasty<'_, '_>> =
        controllers.iter().map(|(t, c)| (*t, Hasty(c))).collect();
    let to_abs: Vec<Option<RegionId>> = p
        .map
        .regions()
        .iter()
        .map(|r| p.abs.region_id(&r.name))
        .collect();
    let region_at = |x: &[f64]| {
        p.map
            .region_containing([x[0], x[1]])
            .and_then(|m| to_abs[m])
    };
    let controller = |t: &Transition| -> Option<&dyn AtomicController> {
        if hasty {
            claims.get(t).map(|c| c as &dyn AtomicController)
        } else {
            controllers.get(t).map(|c| c as &dyn AtomicController)
        }
    };
    let first = funnels
        .iter()
        .find(|(t, _)| t.pred.is_none())
        .expect("an initial transition")
        .1;
    let library = Closures {
        region_at,
        controller,
    };
    let setup = Setup {
        spec: &p.outcome.spec,
        strategy: p.outcome.strategy.as_ref().unwrap(),
        layout: p.layout.clone(),
        library: &library,
        reaction: Reaction::Immediate,
        disturbance: [0.0, 0.0],
        region_names: &[],
    };
    let x0 = first.trajectory.states[0].clone();
    let dt = first.trajectory.dt;
    simulate_into(
        &setup,
        x0,
        Environment::Script(script),
        300.0,
        dt,
        1,
        &mut |_| {},
    )
}

#[test]
fn a_sensor_change_mid_funnel_switches_at_once_into_a_covering_funnel() {
    let p = plan();
    assert!(!p.outcome.switches.is_empty(), "no mid-flight switch");
    // The states of the robot on its way to `a` (not in `a` yet, without an alarm), every
    // 0.5 s of the first two such motions, that no funnel of a switch's new transition
    // covers.
    let quiet = simulate_with(&p, &p.outcome.controllers, &Script::default(), false);
    assert!(quiet.violations.is_empty(), "{:?}", quiet.violations);
    let strategy = p.outcome.strategy.as_ref().unwrap();
    let a = p.abs.region_id("a").unwrap();
    let b = p.abs.region_id("b").unwrap();
    let heading_a = |node: usize| p.layout.action_of(&strategy.nodes[node].state) == Some(a);
    let targets_at = |s: &sim::run::Sample| -> Vec<Transition> {
        p.outcome
            .switches
            .iter()
            .filter(|w| w.from.action == a && Some(w.from.region) == s.region)
            .map(|w| w.target())
            .collect()
    };
    let on_the_way = |s: &&sim::run::Sample| heading_a(s.node) && s.region.is_some_and(|r| r != a);
    let mut motions = 0;
    let mut last = f64::NEG_INFINITY;
    let mut moments: Vec<&sim::run::Sample> = Vec::new();
    for s in quiet.samples.iter().filter(on_the_way) {
        if s.t > last + 1.0 {
            motions += 1;
        }
        if motions > 2 {
            break;
        }
        let spaced = moments.last().is_none_or(|m| s.t >= m.t + 0.5 - 1e-9);
        let targets = targets_at(s);
        let uncovered = !targets.is_empty()
            && targets
                .iter()
                .all(|t| p.outcome.controllers[t].tree_entry(&s.x).is_none());
        if spaced && uncovered {
            moments.push(s);
        }
        last = s.t;
    }
    assert!(
        moments.len() >= 2,
        "uncovered states on the way to a: {moments:?}"
    );
    moments.truncate(4);
    // Without coverage at the robot's state the switch waits (no violation); a controller that
    // claims the state anyway is caught by the monitor.
    let robot = Unicycle::new(0.5, 1.0);
    let builder = FunnelBuilder::new(&p.map, &robot, Settings::default());
    let mut grown = p.outcome.controllers.clone();
    let (mut covered, mut caught) = (Vec::new(), 0);
    for s in &moments {
        let pose = [s.x[0], s.x[1], s.x[2]];
        let script = alarm_at(s.t - 1e-6);
        let waits = simulate_with(&p, &p.outcome.controllers, &script, false);
        assert!(waits.violations.is_empty(), "{:?}", waits.violations);
        assert!(
            waits.deferred > 0 || waits.max_switch_latency > 0.0,
            "alarm at {} s: the switch did not wait ({} switches)",
            s.t,
            waits.switches
        );
        let hasty = simulate_with(&p, &p.outcome.controllers, &script, true);
        caught += usize::from(hasty.violations.iter().any(|v| {
            matches!(
                v.kind,
                ViolationKind::NotInInlet | ViolationKind::LeftFunnel
            )
        }));
        let mut any = false;
        for t in &targets_at(s) {
            if let Ok((_, f)) = builder.cover_funnel(&[&grown[t]], pose) {
                let host = grown.get_mut(t).unwrap();
                host.cover.push(f);
                host.check_joins().unwrap();
                any = true;
            }
        }
        if any {
            covered.push(s.t);
        }
    }
    assert!(
        covered.len() >= 2,
        "coverage funnels from {} of {} states",
        covered.len(),
        moments.len()
    );
    assert!(caught >= 1, "no hasty switch was caught");
    for &t in &covered {
        let run = simulate_with(&p, &grown, &alarm_at(t - 1e-6), false);
        assert!(
            run.violations.is_empty(),
            "alarm at {t} s: {:?}",
            run.violations
        );
        assert!(
            run.switches >= 1 && run.max_switch_latency == 0.0 && run.deferred == 0,
            "alarm at {t} s: {} switches, longest wait {} s, {} deferred",
            run.switches,
            run.max_switch_latency,
            run.deferred
        );
        assert!(
            run.samples.iter().any(|s| s.t > t && s.region == Some(b)),
            "alarm at {t} s: b never reached"
        );
    }
}
