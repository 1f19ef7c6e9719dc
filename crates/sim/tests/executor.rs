//! The executor on two unit-square regions with straight-line controllers: the strategy's
//! patrol is followed, the monitor stays silent; a drifting controller is caught.

use abstraction::{ControlledAbstraction, MissionSpec};
use gr1::symbolic::{Options, Solver};
use planner::walk::{RegionId, UsedTransition};
use sim::events::Script;
use sim::run::{
    covering_initial, simulate, AtomicController, Environment, Layout, Reaction, Setup,
    ViolationKind,
};

/// Moves along the segment between two region centres at 1 m/s (a loop: out and back).
struct Line {
    from: [f64; 2],
    to: [f64; 2],
    drift: f64,
    allowed: Vec<RegionId>,
}

impl Line {
    fn nominal(&self, t: f64) -> [f64; 2] {
        let d = self.duration().max(1e-9);
        let s = if self.from == self.to {
            (t / d * std::f64::consts::PI).sin() * 0.1
        } else {
            t / d
        };
        if self.from == self.to {
            [self.from[0] + s, self.from[1]]
        } else {
            [
                self.from[0] + s * (self.to[0] - self.from[0]),
                self.from[1] + s * (self.to[1] - self.from[1]),
            ]
        }
    }
}

impl AtomicController for Line {
    fn duration(&self) -> f64 {
        let d = ((self.to[0] - self.from[0]).powi(2) + (self.to[1] - self.from[1]).powi(2)).sqrt();
        if d == 0.0 {
            1.0
        } else {
            d
        }
    }
    fn step(&self, t: f64, x: &[f64], dt: f64, _w: [f64; 3]) -> Vec<f64> {
        // Tracks the nominal exactly, except for an accumulating sideways drift.
        let (p, q) = (self.nominal(t + dt), self.nominal(t));
        vec![p[0], x[1] + (p[1] - q[1]) + self.drift * dt, x[2]]
    }
    fn in_funnel(&self, t: f64, x: &[f64]) -> bool {
        let p = self.nominal(t);
        (x[0] - p[0]).hypot(x[1] - p[1]) <= 0.2
    }
    fn allows_region(&self, r: RegionId) -> bool {
        self.allowed.contains(&r)
    }
}

const MISSION: &str = "sensors: alarm
assumptions:
  initially r0
guarantees:
  initially heading(r0)
  always eventually r0
  always eventually r1
";

fn centre(r: RegionId) -> [f64; 2] {
    [0.5 + r as f64, 0.5]
}

/// Builds the two-square setup (lines drifting sideways at `drift` m/s) and hands it to `f`.
fn with_setup<R>(drift: f64, f: impl FnOnce(&Setup<'_>) -> R) -> R {
    let abs = ControlledAbstraction::topology(["r0", "r1"], &[(0, 1)]).unwrap();
    let mission = MissionSpec::parse("m.spec", MISSION, &abs).unwrap();
    let spec = abs.encode(&mission).unwrap();
    let solver = Solver::new(&spec, &Options::default()).unwrap();
    let strategy = solver.strategy(&spec).unwrap().expect("realizable");
    let order = spec.state_order();
    let index = |name: &str| order.iter().position(|&v| spec.variables[v].name == name);
    let layout = Layout {
        completion: vec![index("r0").unwrap(), index("r1").unwrap()],
        activation: vec![index("a_r0"), index("a_r1")],
        sensors: vec![("alarm".into(), index("alarm").unwrap())],
        num_inputs: spec.inputs().len(),
    };
    let mut lines = std::collections::BTreeMap::new();
    for j in 0..2 {
        for k in 0..2 {
            lines.insert(
                (j, k),
                Line {
                    from: centre(j),
                    to: centre(k),
                    drift,
                    allowed: vec![j, k],
                },
            );
        }
    }
    let region_at = |x: &[f64]| -> Option<RegionId> {
        (x[1] >= 0.0 && x[1] <= 1.0 && x[0] >= 0.0 && x[0] <= 2.0)
            .then(|| (x[0].min(1.999)) as usize)
    };
    let controller = |t: &UsedTransition| -> Option<&dyn AtomicController> {
        lines
            .get(&(t.region, t.action))
            .map(|l| l as &dyn AtomicController)
    };
    let setup = Setup {
        spec: &spec,
        strategy: &strategy,
        layout,
        region_at: &region_at,
        controller: &controller,
        bridge: &sim::run::no_bridges,
        reaction: Reaction::Immediate,
        disturbance: [0.0, 0.0],
        region_names: &[],
    };
    f(&setup)
}

fn run_with(drift: f64, env: Environment<'_>) -> sim::run::Run {
    with_setup(drift, |setup| {
        simulate(setup, vec![0.5, 0.5, 0.0], env, 30.0, 0.01, 10)
    })
}

#[test]
fn a_start_outside_every_inlet_is_not_covered() {
    with_setup(0.0, |setup| {
        // The controllers' inlets: within 0.2 m of their start, the centre of r0.
        assert!(covering_initial(setup, &[0.55, 0.5, 0.0]).is_some());
        assert_eq!(covering_initial(setup, &[0.5, 0.75, 0.0]), None);
        assert_eq!(
            covering_initial(setup, &[5.0, 0.5, 0.0]),
            None,
            "outside every region"
        );
    })
}

#[test]
fn patrol_follows_the_strategy_without_violations() {
    let run = run_with(
        0.0,
        Environment::Random {
            seed: 7,
            mean_interval: 3.0,
        },
    );
    assert!(run.violations.is_empty(), "{:?}", run.violations);
    let r1_visits = run.visits.iter().filter(|&&r| r == 1).count();
    assert!(r1_visits >= 5, "visits {:?}", run.visits);
    assert!(run.samples.len() > 100);
}

#[test]
fn scripted_events_are_applied() {
    let script = Script::parse("e.toml", "[[event]]\nt = 5.0\nset = { alarm = true }\n").unwrap();
    let run = run_with(0.0, Environment::Script(&script));
    assert!(run.violations.is_empty(), "{:?}", run.violations);
    assert!(run.samples.iter().any(|s| s.t > 5.0 && s.sensors == [true]));
    assert!(run
        .samples
        .iter()
        .all(|s| s.t < 5.0 - 1e-9 || s.sensors == [true]));
}

#[test]
fn a_drifting_controller_is_caught_by_the_monitor() {
    let run = run_with(
        0.05,
        Environment::Random {
            seed: 3,
            mean_interval: 5.0,
        },
    );
    assert!(
        run.violations
            .iter()
            .any(|v| v.kind == ViolationKind::LeftFunnel),
        "{:?}",
        run.violations
    );
}
