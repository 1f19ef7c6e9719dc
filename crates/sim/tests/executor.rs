//! The executor on two unit-square regions with straight-line controllers: the strategy's
//! patrol is followed, the monitor stays silent; a drifting controller is caught. The executor
//! alone, driven by a hand-written Euler integration of the unicycle: its commands stay within
//! the controllers' bounds, it completes transitions, and with `Reaction::Immediate` a sensor
//! change in the middle of a controller switches at once into the new transition's controller
//! where its inlet holds the robot, later where the robot enters that inlet, and at the
//! completion where it never does.

use abstraction::{ControlledAbstraction, MissionSpec, Slots};
use gr1::symbolic::{Options, Solver};
use planner::walk::{RegionId, Transition};
use sim::events::Script;
use sim::executor::{Command, Event, Executor};
use sim::run::{
    covering_initial, simulate_into, AtomicController, Closures, Environment, Layout, Reaction,
    Setup, ViolationKind,
};

/// Speed and turn-rate bounds of the line controllers.
const V_MAX: f64 = 1.5;
const OMEGA_MAX: f64 = 2.0;

/// Follows the segment between two region centres at 1 m/s with heading 0 (driving forwards
/// out, backwards back; a self-loop moves 0.1 m out and back), holding the heading `drift`.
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

    /// The nominal's speed along x.
    fn speed(&self, t: f64) -> f64 {
        let d = self.duration();
        if self.from == self.to {
            0.1 * std::f64::consts::PI / d * (t / d * std::f64::consts::PI).cos()
        } else {
            (self.to[0] - self.from[0]) / d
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
    fn command(&self, t: f64, x: &[f64]) -> [f64; 2] {
        let p = self.nominal(t);
        let v = self.speed(t) + 2.0 * (p[0] - x[0]);
        let omega = 3.0 * (self.drift - x[2]);
        [v.clamp(-V_MAX, V_MAX), omega.clamp(-OMEGA_MAX, OMEGA_MAX)]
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

/// An alarm (which stays on) forbids heading for r1: raised on the way to r1, it forces a
/// mid-flight switch back to r0.
const ALARM_MISSION: &str = "sensors: alarm
assumptions:
  initially r0 and not alarm
  always alarm -> next(alarm)
guarantees:
  initially heading(r1)
  always eventually alarm or r1
  always eventually r0
  always next(alarm) -> next(not heading(r1))
";

/// The left unit square.
const R0: RegionId = RegionId::new(0);
/// The right unit square.
const R1: RegionId = RegionId::new(1);

fn centre(r: RegionId) -> [f64; 2] {
    [0.5 + r.index() as f64, 0.5]
}

/// The line controllers between every two region centres, by (region, action).
fn lines(drift: f64) -> std::collections::BTreeMap<(RegionId, RegionId), Line> {
    let mut lines = std::collections::BTreeMap::new();
    for j in [R0, R1] {
        for k in [R0, R1] {
            let line = Line {
                from: centre(j),
                to: centre(k),
                drift,
                allowed: vec![j, k],
            };
            lines.insert((j, k), line);
        }
    }
    lines
}

/// Builds the two-square setup for `mission` (lines drifting to the heading `drift`), the
/// controller of r0 → r0 a line from `back` to r0's centre (its inlet: 0.2 m about `back`),
/// and hands it to `f`.
fn with_setup_for<R>(
    mission: &str,
    drift: f64,
    back: [f64; 2],
    f: impl FnOnce(&Setup<'_>) -> R,
) -> R {
    let abs = ControlledAbstraction::topology(["r0", "r1"], &[(R0, R1)]).unwrap();
    let mission = MissionSpec::parse("m.spec", mission, &abs).unwrap();
    let spec = abs.encode(&mission).unwrap();
    let solver = Solver::new(&spec, &Options::default()).unwrap();
    let strategy = solver.strategy(&spec).unwrap().expect("realizable");
    let order = spec.state_order();
    let index = |name: &str| order.iter().position(|&v| spec.variables[v].name == name);
    let layout = Layout {
        completion: Slots::OneHot(vec![index("r0"), index("r1")]),
        activation: Slots::OneHot(vec![index("a_r0"), index("a_r1")]),
        sensors: vec![("alarm".into(), index("alarm").unwrap())],
        num_inputs: spec.inputs().len(),
    };
    let mut lines = lines(drift);
    lines.insert(
        (R0, R0),
        Line {
            from: back,
            to: centre(R0),
            drift,
            allowed: vec![R0, R1],
        },
    );
    with_lines(&spec, &strategy, layout, &lines, 2, f)
}

/// The setup of `n` unit squares in a row with the line controllers `lines` (by region and
/// action), handed to `f`.
fn with_lines<R>(
    spec: &gr1::Spec,
    strategy: &gr1::strategy::Strategy,
    layout: Layout,
    lines: &std::collections::BTreeMap<(RegionId, RegionId), Line>,
    n: usize,
    f: impl FnOnce(&Setup<'_>) -> R,
) -> R {
    let width = n as f64;
    let region_at = |x: &[f64]| -> Option<RegionId> {
        (x[1] >= 0.0 && x[1] <= 1.0 && x[0] >= 0.0 && x[0] <= width)
            .then(|| RegionId::new(x[0].min(width - 1e-3) as usize))
    };
    let controller = |t: &Transition| -> Option<&dyn AtomicController> {
        lines
            .get(&(t.region, t.action))
            .map(|l| l as &dyn AtomicController)
    };
    let library = Closures {
        region_at,
        controller,
    };
    let setup = Setup {
        spec,
        strategy,
        layout,
        library: &library,
        reaction: Reaction::Immediate,
        disturbance: [0.0, 0.0],
        region_names: &[],
    };
    f(&setup)
}

/// Builds the two-square patrol setup (lines holding the heading `drift`) and hands it to `f`.
fn with_setup<R>(drift: f64, f: impl FnOnce(&Setup<'_>) -> R) -> R {
    with_setup_for(MISSION, drift, centre(R0), f)
}

/// One explicit Euler step of the unicycle under `c`.
fn euler(x: [f64; 3], c: Command) -> [f64; 3] {
    [
        x[0] + c.v * x[2].cos() * c.dt,
        x[1] + c.v * x[2].sin() * c.dt,
        x[2] + c.omega * c.dt,
    ]
}

/// Drives the executor with Euler steps of `dt` while `go` holds, with the sensor values
/// `alarm(t)`; returns the last pose.
fn drive(
    ex: &mut Executor<'_, '_>,
    mut x: [f64; 3],
    dt: f64,
    alarm: impl Fn(f64) -> bool,
    mut go: impl FnMut(&Executor<'_, '_>, &Command) -> bool,
) -> [f64; 3] {
    for _ in 0..10_000 {
        let c = ex
            .step(x, &[alarm(ex.time())], dt)
            .expect("the executor goes on");
        x = euler(x, c);
        if !go(ex, &c) {
            return x;
        }
    }
    panic!("the executor never stopped at t = {}", ex.time());
}

fn run_with(drift: f64, env: Environment<'_>) -> sim::run::Run {
    with_setup(drift, |setup| {
        simulate_into(setup, vec![0.5, 0.5, 0.0], env, 30.0, 0.01, 10, &mut |_| {})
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
    let r1_visits = run.visits.iter().filter(|&&r| r == R1).count();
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
        0.5,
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

#[test]
fn executor_alone_commands_within_bounds_and_completes() {
    with_setup(0.0, |setup| {
        let x0 = [0.5, 0.5, 0.0];
        let mut ex = Executor::new(setup, x0).expect("a covered start");
        assert_eq!(ex.start_pose(), x0);
        assert_eq!(ex.region(), Some(R0));
        let first = ex.transition().expect("a controller");
        assert_eq!((first.pred, first.region), (None, R0));
        let mut completions = Vec::new();
        let mut moved = false;
        drive(
            &mut ex,
            x0,
            0.01,
            |_| false,
            |ex, c| {
                assert!(c.v.abs() <= V_MAX && c.omega.abs() <= OMEGA_MAX, "{c:?}");
                assert!(c.dt > 0.0 && c.dt <= 0.01 + 1e-15, "{c:?}");
                for e in &ex.report().events {
                    // At the controller's end, or sensed from the pose in the next inlet.
                    match e {
                        Event::Completed(t) => {
                            completions.push((*t, t.action, ex.report().t, ex.region()))
                        }
                        Event::Sensed { transition, region } => {
                            completions.push((*transition, *region, ex.report().t, ex.region()))
                        }
                        _ => {}
                    }
                    moved |= matches!(e, Event::Moved { .. });
                }
                // Until the robot has completed r1.
                !completions.iter().any(|&(_, r, _, _)| r == R1)
            },
        );
        assert!(moved);
        let (done, r, t, here) = completions[0];
        assert_eq!((done, r), (first, first.action));
        assert_eq!(here, Some(done.action), "the robot ended in its target");
        // Every line lasts 1 s (a self-loop too).
        assert!((t - 1.0).abs() < 1e-6, "completed at {t} s");
        let (into_r1, r, t, here) = *completions.last().unwrap();
        assert_eq!(
            (into_r1.region, into_r1.action, r, here),
            (R0, R1, R1, Some(R1))
        );
        // Sensed in the inlet of the next controller (0.2 m about r1's centre), before the
        // end.
        assert!(t < 2.0 - 0.1, "completed r1 at {t} s");
        let t = ex.transition().unwrap();
        assert_eq!(
            (t.pred, t.region),
            (Some(R0), R1),
            "the next transition leaves r1: {t:?}"
        );
    })
}

/// The executor at the first step, on the way from r0 to r1, at which the controller's time
/// reaches `tau` (Euler steps of `dt`, no alarm), and the robot's pose.
fn heading_r1_at<'s, 'a>(setup: &'s Setup<'a>, tau: f64, dt: f64) -> (Executor<'s, 'a>, [f64; 3]) {
    let x0 = [0.5, 0.5, 0.0];
    let mut ex = Executor::new(setup, x0).expect("a covered start");
    assert_eq!(ex.transition().map(|t| t.action), Some(R1), "heads for r1");
    let x = drive(
        &mut ex,
        x0,
        dt,
        |_| false,
        |ex, _| ex.controller_time().unwrap() < tau,
    );
    (ex, x)
}

/// Whether the step started a controller mid-flight.
fn switched_mid_flight(ex: &Executor<'_, '_>) -> bool {
    ex.report()
        .events
        .iter()
        .any(|e| matches!(e, Event::Started { mid_flight, .. } if *mid_flight))
}

#[test]
fn a_sensor_change_switches_at_once_into_a_covering_controller() {
    // r0 → r0 starts where the robot is at τ = 0.3 (x ≈ 0.8): it covers the robot's state.
    with_setup_for(ALARM_MISSION, 0.0, [0.8, 0.5], |setup| {
        let (mut ex, x) = heading_r1_at(setup, 0.3, 0.01);
        let before = ex.transition().unwrap();
        let c = ex.step(x, &[true], 0.01).unwrap();
        let after = ex.transition().unwrap();
        assert_eq!((before.region, before.action), (R0, R1));
        assert_eq!((after.region, after.action), (R0, R0), "switched at once");
        assert!(switched_mid_flight(&ex));
        assert_eq!(ex.sensors(), [true]);
        assert!(ex
            .report()
            .events
            .iter()
            .any(|e| matches!(e, Event::Switched { latency } if *latency == 0.0)));
        assert!(c.v < 0.0, "the new controller drives back to r0: {c:?}");
    });
    // Where the new controller's inlet never holds the robot (it lies behind it), the change
    // waits for the completion: the strategy has not read it.
    with_setup_for(ALARM_MISSION, 0.0, centre(R0), |setup| {
        let (mut ex, x) = heading_r1_at(setup, 0.3, 0.01);
        let before = ex.transition().unwrap();
        let c = ex.step(x, &[true], 0.01).unwrap();
        assert_eq!(ex.transition(), Some(before));
        assert!(ex.report().deferred());
        assert_eq!(ex.sensors(), [false]);
        assert!(c.v > 0.0, "still heading for r1: {c:?}");
        let x = euler(x, c);
        drive(
            &mut ex,
            x,
            0.01,
            |_| true,
            |ex, _| {
                assert!(!switched_mid_flight(ex));
                ex.transition() == Some(before)
            },
        );
        assert!(ex.report().events.iter().any(|e| match e {
            Event::Completed(t) => *t == before,
            Event::Sensed { transition, .. } => *transition == before,
            _ => false,
        }));
        assert!(ex
            .report()
            .events
            .iter()
            .any(|e| matches!(e, Event::DeferredTaken)));
        assert_eq!(ex.sensors(), [true]);
        assert_ne!(ex.transition().map(|t| t.action), Some(R1));
    });
}

#[test]
fn a_switch_waits_until_the_robot_enters_the_new_controllers_inlet() {
    // r0 → r0 starts at x = 1.1: the robot (x ≈ 0.8 at τ = 0.3) enters its inlet at x ≥ 0.9.
    with_setup_for(ALARM_MISSION, 0.0, [1.1, 0.5], |setup| {
        let (mut ex, mut x) = heading_r1_at(setup, 0.3, 0.01);
        for _ in 0..100 {
            let c = ex.step(x, &[true], 0.01).unwrap();
            if switched_mid_flight(&ex) {
                assert!(x[0] >= 0.9 - 1e-9, "switched outside the inlet, at {x:?}");
                assert_eq!(ex.transition().map(|t| t.action), Some(R0));
                let latency = ex.report().events.iter().find_map(|e| match e {
                    Event::Switched { latency } => Some(*latency),
                    _ => None,
                });
                assert!(latency.is_some_and(|l| l > 0.05), "{latency:?}");
                return;
            }
            assert!(ex.report().deferred());
            x = euler(x, c);
        }
        panic!("no switch by x = {:?}", x);
    })
}

/// Three unit squares in a row; the move r0 → r2 crosses r1 (a relaxed invariant {r0, r1,
/// r2}), and the moves out of r1 start `off` metres above r1's centre line. Patrols r0 and r2.
fn with_three_squares<R>(off: f64, f: impl FnOnce(&Setup<'_>) -> R) -> R {
    let r = RegionId::new;
    let mut abs = ControlledAbstraction::new(["r0", "r1", "r2"]).unwrap();
    for (j, k, inv) in [
        ("r0", "r2", vec!["r0", "r1", "r2"]),
        ("r2", "r0", vec!["r2", "r1", "r0"]),
        ("r1", "r0", vec!["r1", "r0"]),
        ("r1", "r2", vec!["r1", "r2"]),
    ] {
        abs.add_transition(j, k, inv).unwrap();
    }
    let text = "assumptions:\n  initially r0\nguarantees:\n  initially heading(r2)\n  always eventually r0\n  always eventually r2\n";
    let mission = MissionSpec::parse("m.spec", text, &abs).unwrap();
    let spec = abs.encode(&mission).unwrap();
    let solver = Solver::new(&spec, &Options::default()).unwrap();
    let strategy = solver.strategy(&spec).unwrap().expect("realizable");
    let layout = Layout::of(&spec, abs.regions()).unwrap();
    let mut lines = std::collections::BTreeMap::new();
    for ((j, k), inv) in abs.transitions() {
        let start = [
            centre(j)[0],
            centre(j)[1] + if j == r(1) { off } else { 0.0 },
        ];
        let line = Line {
            from: start,
            to: centre(k),
            drift: 0.0,
            allowed: inv.iter().copied().collect(),
        };
        lines.insert((j, k), line);
    }
    with_lines(&spec, &strategy, layout, &lines, 3, f)
}

/// Drives from r0's centre until the robot leaves r0 → r2's controller; returns the events of
/// that step and the pose it was taken at.
fn leave_the_crossing(setup: &Setup<'_>) -> (Vec<String>, [f64; 3], Transition) {
    let x0 = [0.5, 0.5, 0.0];
    let mut ex = Executor::new(setup, x0).expect("a covered start");
    let crossing = ex.transition().unwrap();
    assert_eq!((crossing.region, crossing.action), (R0, RegionId::new(2)));
    let mut at = x0;
    drive(
        &mut ex,
        x0,
        0.01,
        |_| false,
        |ex, _| {
            at = ex.pose();
            ex.transition() == Some(crossing)
        },
    );
    let events = ex.report().events.iter().map(describe).collect();
    (events, at, ex.transition().unwrap())
}

fn describe(e: &Event<'_>) -> String {
    match e {
        Event::Sensed { region, .. } => format!("sensed {}", region.index()),
        Event::Completed(t) => format!("completed {}", t.action.index()),
        Event::Started { mid_flight, .. } => format!("started (mid-flight {mid_flight})"),
        Event::Visited(r) => format!("visited {}", r.index()),
        Event::Moved { .. } => "moved".into(),
        _ => "other".into(),
    }
}

#[test]
fn a_completion_sensed_from_the_pose_through_a_relaxed_invariant_has_a_funnel() {
    // The moves out of r1 start on the crossing's path: the robot, sensed in r1, is in their
    // inlet (within 0.2 m of r1's centre) and the strategy's state in r1 has its controller.
    with_three_squares(0.0, |setup| {
        let (events, x, next) = leave_the_crossing(setup);
        assert_eq!(events[0], "sensed 1", "{events:?}");
        assert!(events.contains(&"visited 1".to_string()), "{events:?}");
        assert_eq!((next.pred, next.region), (Some(R0), R1));
        assert!(
            (1.3 - 1e-9..=1.7).contains(&x[0]),
            "sensed outside the inlet: {x:?}"
        );
        // The closed loop: no violation, and the patrol goes on.
        let run = simulate_into(
            setup,
            vec![0.5, 0.5, 0.0],
            Environment::Random {
                seed: 1,
                mean_interval: 5.0,
            },
            20.0,
            0.01,
            10,
            &mut |_| {},
        );
        assert!(run.violations.is_empty(), "{:?}", run.violations);
        assert!(run.sensed > 0 && run.visits.contains(&RegionId::new(2)));
    });
    // Off the path, no controller out of r1 holds the robot: r1 is not sensed, and the
    // crossing runs to its end in r2.
    with_three_squares(0.4, |setup| {
        let (events, x, next) = leave_the_crossing(setup);
        assert!(
            ["sensed 2", "completed 2"].contains(&events[0].as_str()),
            "{events:?}"
        );
        assert_eq!((next.pred, next.region), (Some(R0), RegionId::new(2)));
        assert!(x[0] >= 2.3 - 1e-9, "{x:?}");
    });
}

/// Read only at completions, the sensors are still read at a completion sensed from the pose:
/// at a pose in a region the invariant allows, the step may read them, with that region's
/// completion (what the simulated world checks its values against).
#[test]
fn a_completion_that_may_be_sensed_is_a_time_to_read_the_sensors() {
    with_three_squares(0.0, |immediate| {
        let setup = Setup {
            reaction: Reaction::AtCompletion,
            layout: immediate.layout.clone(),
            ..*immediate
        };
        let x0 = [0.5, 0.5, 0.0];
        let ex = Executor::new(&setup, x0).expect("a covered start");
        assert_eq!((ex.sensing(&x0), ex.reads_sensors(&x0)), (None, false));
        let in_r1 = [1.1, 0.5, 0.0];
        assert_eq!(ex.sensing(&in_r1), Some(R1));
        assert!(ex.reads_sensors(&in_r1));
        assert_eq!(
            setup.layout.region_of(&ex.inputs_for(&in_r1, &[])),
            Some(R1)
        );
        assert_eq!(setup.layout.region_of(&ex.inputs_for(&x0, &[])), Some(R0));
    });
}
