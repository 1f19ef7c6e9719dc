//! Reactive composition (Definition 4.2) end to end on a small map with real funnels: Algorithm
//! 1 with verified funnels and bridges, then the executor with `Reaction::Immediate` under a
//! script that flips the sensor while the robot is on its way. Every mid-flight switch must go
//! through a bridge and stay inside verified funnels (no monitor violation), some must happen,
//! and offering the same bridges at the wrong time (as soon as the sensor changes, instead of
//! at their time) must be caught by the monitor.

use abstraction::{ControlledAbstraction, MissionSpec};
use funnels::{Funnel, FunnelBuilder, Settings, Unicycle};
use planner::algorithm::{run, Outcome, Settings as PlanSettings, Verdict};
use planner::funnel_impl::FunnelImplementer;
use planner::walk::{RegionId, Switch, Transition};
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
    implementer.max_bridges = 3;
    // Bridges only (no takeover by the new transition's own funnel): the hasty variant below
    // needs bridges that start somewhere else than that funnel.
    implementer.takeovers = false;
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

/// Which of a switch's bridges (time, controller) to offer at controller time τ.
type Lookup = dyn Fn(&[(f64, FunnelController<'_>)], f64) -> Option<usize>;

/// Simulates with the bridges offered by `lookup` (given a switch's bridges and τ), every
/// bridge moved by `shift` metres along y (0: as verified).
fn simulate_with(p: &Planned, script: &Script, shift: f64, lookup: &Lookup) -> sim::run::Run {
    let robot = Unicycle::new(0.5, 1.0);
    let invariant = |t: &Transition| -> Vec<RegionId> {
        p.abs
            .effective_invariant(t.pred, t.region, t.action)
            .map(|s| s.iter().copied().collect())
            .unwrap_or_else(|| vec![t.region, t.action])
    };
    let controllers: BTreeMap<Transition, FunnelController<'_>> = p
        .outcome
        .controllers
        .iter()
        .map(|(t, f)| {
            let c = FunnelController::new(f, robot, invariant(t));
            (*t, c)
        })
        .collect();
    // The moved copies live as long as the controllers that borrow them.
    let moved_store: Vec<Funnel> = p
        .outcome
        .bridges
        .values()
        .flat_map(|b| &b.bridges)
        .map(|(_, f)| {
            let mut g = f.clone();
            for x in &mut g.trajectory.states {
                x[1] += shift;
            }
            g
        })
        .collect();
    let moved = |f: &Funnel, _: f64| -> &Funnel {
        let k = p
            .outcome
            .bridges
            .values()
            .flat_map(|b| &b.bridges)
            .position(|(_, g)| std::ptr::eq(g, f))
            .expect("a bridge of the outcome");
        &moved_store[k]
    };
    let bridges: BTreeMap<Switch, Vec<(f64, FunnelController<'_>)>> = p
        .outcome
        .bridges
        .iter()
        .map(|(s, b)| {
            let list = b
                .bridges
                .iter()
                .map(|(t, f)| (t, moved(f, shift)))
                .map(|(t, f)| {
                    let c = FunnelController::new(f, robot, invariant(&s.target()));
                    (*t, c)
                })
                .collect();
            (*s, list)
        })
        .collect();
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
        controllers.get(t).map(|c| c as &dyn AtomicController)
    };
    let bridge = |s: &Switch, tau: f64| -> Option<(f64, &dyn AtomicController)> {
        let list = bridges.get(s)?;
        let k = lookup(list, tau)?;
        Some((list[k].0.max(tau), &list[k].1 as &dyn AtomicController))
    };
    let (_, first) = p
        .outcome
        .controllers
        .iter()
        .find(|(t, _)| t.pred.is_none())
        .expect("an initial transition");
    let library = Closures {
        region_at,
        controller,
        bridge,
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
        10,
        &mut |_| {},
    )
}

#[test]
fn mid_flight_switches_go_through_bridges_and_stay_in_funnels() {
    let p = plan();
    let built: usize = p.outcome.bridges.values().map(|b| b.bridges.len()).sum();
    assert!(
        !p.outcome.bridges.is_empty() && built > 0,
        "switches {:?}",
        p.outcome.bridges.keys().collect::<Vec<_>>()
    );
    for b in p.outcome.bridges.values() {
        for (_, f) in &b.bridges {
            assert!(f.mc.samples >= 1000 && f.mc.passed(), "{:?}", f.mc);
        }
    }
    // When does the robot head for `a` without an alarm? Raise it 0.7 s and 3.3 s into each of
    // the first (up to) three such motions (bridges every 2 s, three per switch).
    let quiet = simulate_with(&p, &Script::default(), 0.0, &|_, _| None);
    assert!(quiet.violations.is_empty(), "{:?}", quiet.violations);
    let strategy = p.outcome.strategy.as_ref().unwrap();
    let a = p.abs.region_id("a").unwrap();
    let b = p.abs.region_id("b").unwrap();
    let heading_a = |node: usize| p.layout.action_of(&strategy.nodes[node].state) == Some(a);
    let mut starts = Vec::new();
    for w in quiet.samples.windows(2) {
        if heading_a(w[1].node) && !heading_a(w[0].node) && w[1].region != Some(a) {
            starts.push(w[1].t);
        }
    }
    assert!(starts.len() >= 2, "the robot heads for a at {starts:?}");
    let (mut switches, mut caught) = (0, 0);
    let times = starts.iter().take(3).flat_map(|&t| [t + 0.7, t + 3.3]);
    for t in times {
        let script = alarm_at(t);
        // The executor's rule: the first bridge at or after τ, taken at its time.
        let sound = simulate_with(&p, &script, 0.0, &|list, tau| {
            list.iter().position(|(t, _)| *t >= tau)
        });
        assert!(
            sound.violations.is_empty(),
            "alarm at {t} s: {:?}",
            sound.violations
        );
        assert!(
            sound.samples.iter().any(|s| s.t > t && s.region == Some(b)),
            "alarm at {t} s: b never reached"
        );
        switches += sound.switches;
        // The same bridges, moved 1.5 m sideways: a switch into a funnel that does not
        // contain the robot, which the monitor must catch.
        let wrong = simulate_with(&p, &script, 1.5, &|list, tau| {
            list.iter().position(|(t, _)| *t >= tau)
        });
        caught += (wrong.switches > 0
            && wrong.violations.iter().any(|v| {
                matches!(
                    v.kind,
                    ViolationKind::NotInInlet | ViolationKind::LeftFunnel
                )
            })) as usize;
    }
    assert!(switches >= 2, "mid-flight switches: {switches}");
    assert!(caught >= 1, "no switch into a moved bridge was caught");
}
