//! The executor and its runtime monitor.
//!
//! Semantics (the paper's Sec. III, motions of arbitrary duration): the strategy's completion
//! input π_k becomes true when the active controller κ_jk has run to its end (its outlet lies
//! in r_k); a self-loop controller restarts when it ends. The strategy takes a step at every
//! completion and at every change of the sensors; when its step changes the activation, the
//! controller of the new transition takes over from the robot's current state — at a
//! completion, or mid-flight through a bridge (reactive composition, Definition 4.2, see
//! [`Reaction::Immediate`]).
//!
//! The monitor reports: a robot state outside the active funnel, a switch to a controller
//! whose inlet does not contain the robot (reactive / sequential composition), a region not in
//! the active invariant, a controller that ends outside its target region, a strategy step
//! that violates the system's safety ρs, and an environment move the strategy has no answer to
//! (the assumptions were violated).

use crate::events::Script;
use gr1::spec::{eval, Spec};
use gr1::strategy::Strategy;
use planner::walk::{RegionId, Switch, UsedTransition};

/// What the simulator needs of an atomic controller (a verified funnel).
pub trait AtomicController {
    /// Duration T of the nominal trajectory.
    fn duration(&self) -> f64;
    /// The closed-loop state after `dt` from state `x` at controller time `t`, under the
    /// additive disturbance `w` = (w_x, w_y, w_ω) held over the step.
    fn step(&self, t: f64, x: &[f64], dt: f64, w: [f64; 3]) -> Vec<f64>;
    /// Whether `x` lies in the funnel slice at controller time `t`.
    fn in_funnel(&self, t: f64, x: &[f64]) -> bool;
    /// The controller time to start at for a robot at `x` (a constant-speed robot enters a
    /// funnel where its along-track position matches), or None when `x` is outside the inlet.
    fn entry(&self, x: &[f64]) -> Option<f64> {
        self.in_funnel(0.0, x).then_some(0.0)
    }
    /// Whether the invariant of this transition allows the robot in region `r`.
    fn allows_region(&self, r: RegionId) -> bool;
    /// Whether mid-flight switches may leave this controller, as entered last, through the
    /// bridges of its transition (a funnel tree entered by a branch other than the one the
    /// bridges leave from may not: the switch waits for the completion).
    fn bridgeable(&self) -> bool {
        true
    }
}

/// Where the propositions sit in a strategy state (inputs then outputs).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layout {
    /// State index of the completion π_r of each region.
    pub completion: Vec<usize>,
    /// State index of the activation π_ar of each region (`None`: no action leads there).
    pub activation: Vec<Option<usize>>,
    /// Sensor names and their state indices.
    pub sensors: Vec<(String, usize)>,
    /// Number of inputs of a state (inputs come first).
    pub num_inputs: usize,
}

impl Layout {
    /// The region a strategy state has completed.
    pub fn region_of(&self, s: &[bool]) -> Option<RegionId> {
        self.completion.iter().position(|&k| s[k])
    }

    /// The region a strategy state activates the controller for.
    pub fn action_of(&self, s: &[bool]) -> Option<RegionId> {
        self.activation.iter().position(|k| k.is_some_and(|k| s[k]))
    }
}

/// The initial strategy node an execution from `x0` starts at: one whose region is the region
/// `x0` is in and whose first controller has `x0` in its inlet. `None` when there is none:
/// the start is not covered by the library (no guarantee holds from there).
pub fn covering_initial(setup: &Setup<'_>, x0: &[f64]) -> Option<usize> {
    let region = (setup.region_at)(x0)?;
    let layout = &setup.layout;
    setup.strategy.initial.iter().copied().find(|&n| {
        let s = &setup.strategy.nodes[n].state;
        let key = match (layout.region_of(s), layout.action_of(s)) {
            (Some(r), Some(action)) if r == region => UsedTransition {
                pred: None,
                region,
                action,
            },
            _ => return false,
        };
        (setup.controller)(&key).is_some_and(|c| c.entry(x0).is_some())
    })
}

/// Where the sensor values come from.
pub enum Environment<'a> {
    /// A script; sensors it never sets keep the initial state's values. A scripted change
    /// the assumptions (ρe) forbid in the current state is held back until they allow it.
    Script(&'a Script),
    /// Random changes that respect ρe: on average one every `mean_interval` seconds.
    Random {
        /// Seed of the generator.
        seed: u64,
        /// Mean time between changes (s).
        mean_interval: f64,
    },
}

/// Everything the executor reads.
pub struct Setup<'a> {
    /// The encoded spec (for the monitor's ρs and for random events' ρe).
    pub spec: &'a Spec,
    /// The strategy.
    pub strategy: &'a Strategy,
    /// Proposition positions.
    pub layout: Layout,
    /// Which region a continuous state is in.
    pub region_at: &'a dyn Fn(&[f64]) -> Option<RegionId>,
    /// The controller library.
    pub controller: &'a dyn Fn(&UsedTransition) -> Option<&'a dyn AtomicController>,
    /// The bridges (reactive composition, Definition 4.2): for a switch and a controller time
    /// τ of the active controller, the first bridge at a time ≥ τ and the bridge itself.
    pub bridge: &'a BridgeLookup<'a>,
    /// When sensor changes reach the strategy.
    pub reaction: Reaction,
    /// Bounds (‖(w_x, w_y)‖, |w_ω|) of the disturbance drawn at every step, uniformly in the
    /// disc and the interval (zero: the exact model).
    pub disturbance: [f64; 2],
    /// Region names by id, for the monitor's messages.
    pub region_names: &'a [String],
}

impl Setup<'_> {
    fn name(&self, r: Option<RegionId>) -> String {
        region_name(self.region_names, r)
    }

    fn describe(&self, t: &UsedTransition) -> String {
        describe(self.region_names, t)
    }
}

/// A region's name (`no region` outside every region) for the monitor's messages.
fn region_name(names: &[String], r: Option<RegionId>) -> String {
    match r {
        Some(r) => names
            .get(r)
            .cloned()
            .unwrap_or_else(|| format!("region {r}")),
        None => "no region".into(),
    }
}

/// A transition as `(pred, region → action)` with region names.
fn describe(names: &[String], t: &UsedTransition) -> String {
    let pred = t
        .pred
        .map_or_else(|| "·".to_string(), |p| region_name(names, Some(p)));
    format!(
        "({pred}, {} → {})",
        region_name(names, Some(t.region)),
        region_name(names, Some(t.action))
    )
}

/// Finds, for a switch and a controller time τ of the active controller, the first bridge at a
/// time ≥ τ: (its time, the bridge).
pub type BridgeLookup<'a> = dyn Fn(&Switch, f64) -> Option<(f64, &'a dyn AtomicController)> + 'a;

/// No bridges: every mid-flight switch waits for the active controller's completion.
pub fn no_bridges<'a>(_: &Switch, _: f64) -> Option<(f64, &'a dyn AtomicController)> {
    None
}

/// When the executor reads the sensors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Reaction {
    /// When the active controller completes (the robot has reached its target): every switch
    /// of controller then happens at an outlet, where sequential composition (Definition 4.1,
    /// proved for every funnel) guarantees the next funnel's inlet. A change is delayed by at
    /// most one transition.
    #[default]
    AtCompletion,
    /// At every step, with reactive composition (Definition 4.2) through bridges: a change
    /// that keeps the active controller's action is taken at once; one that changes it while
    /// the active controller runs (a mid-flight switch) keeps following the active funnel up
    /// to the next bridge time of that switch ([`Setup::bridge`]) and takes the bridge there —
    /// the latency is at most the bridge spacing (2 s in `dynabs`). Where no later bridge
    /// exists, and during a bridge (bridges have no bridges of their own), the change is
    /// read when the active controller completes, as with `AtCompletion`. Every switch thus
    /// happens inside a verified inlet.
    Immediate,
}

/// One recorded instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// The robot's state.
    pub x: Vec<f64>,
    /// The strategy node.
    pub node: usize,
    /// Sensor values.
    pub sensors: Vec<bool>,
    /// The region the robot is in.
    pub region: Option<RegionId>,
}

/// The kinds of violation the monitor knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ViolationKind {
    /// No controller in the library for a transition the strategy takes.
    NoController,
    /// The robot left the active funnel.
    LeftFunnel,
    /// A controller took over outside its inlet.
    NotInInlet,
    /// The robot entered a region outside the transition's invariant (or no region).
    OutsideInvariant,
    /// A controller ended with the robot outside its target region.
    MissedTarget,
    /// A strategy step violates ρs.
    SafetyViolated,
    /// The strategy has no successor for the sensed inputs.
    NoStrategyMove,
}

/// One violation.
#[derive(Clone, Debug, PartialEq)]
pub struct Violation {
    /// When.
    pub t: f64,
    /// What kind.
    pub kind: ViolationKind,
    /// Details.
    pub message: String,
}

/// At most this many samples stay in [`Run::samples`] (thinned evenly beyond it): memory does
/// not grow with the simulated time; [`simulate_into`] streams every sample.
pub const MAX_KEPT_SAMPLES: usize = 20_000;

/// At most this many region completions stay in [`Run::visits`] (the first ones).
pub const MAX_KEPT_VISITS: usize = 100_000;

/// A simulated execution.
#[derive(Clone, Debug, Default)]
pub struct Run {
    /// Recorded states: every recorded one up to [`MAX_KEPT_SAMPLES`], evenly thinned
    /// beyond (every 2nd, 4th, … one, the same stride over the whole run).
    pub samples: Vec<Sample>,
    /// Every `sample_stride`-th recorded state is in `samples`.
    pub sample_stride: usize,
    /// What the monitor found (at most one per kind and transition, to keep reports short).
    pub violations: Vec<Violation>,
    /// Regions completed, in order (the first [`MAX_KEPT_VISITS`]).
    pub visits: Vec<RegionId>,
    /// How many regions were completed in all.
    pub visits_total: usize,
    /// Mid-flight switches taken through a bridge.
    pub switches: usize,
    /// Mid-flight switches deferred to the active controller's completion (no bridge ahead).
    pub deferred: usize,
    /// The longest wait between a sensor change and the bridge that implemented it (s).
    pub max_switch_latency: f64,
}

/// A small deterministic generator (xorshift64*), so runs are reproducible from a seed.
pub struct Rng(u64);

impl Rng {
    /// A generator from `seed` (0 is taken as 1: xorshift has no zero state).
    pub fn new(seed: u64) -> Rng {
        Rng(seed.max(1))
    }
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A disturbance uniform in the disc ‖(w_x, w_y)‖ ≤ bounds[0] and |w_ω| ≤ bounds[1].
    fn draw(&mut self, bounds: [f64; 2]) -> [f64; 3] {
        if bounds == [0.0, 0.0] {
            return [0.0; 3];
        }
        let r = bounds[0] * self.uniform().sqrt();
        let a = 2.0 * std::f64::consts::PI * self.uniform();
        [
            r * a.cos(),
            r * a.sin(),
            bounds[1] * (2.0 * self.uniform() - 1.0),
        ]
    }
}

struct Active<'a> {
    key: UsedTransition,
    controller: &'a dyn AtomicController,
    started: f64,
    /// A bridge (no bridges of its own).
    bridge: bool,
}

impl Run {
    /// Keeps `sample` when it falls on the stride, halving the kept ones when full.
    fn keep(&mut self, sample: Sample, recorded: usize) {
        if !recorded.is_multiple_of(self.sample_stride) {
            return;
        }
        if self.samples.len() == MAX_KEPT_SAMPLES {
            let mut k = 0;
            self.samples.retain(|_| {
                k += 1;
                k % 2 == 1
            });
            self.sample_stride *= 2;
            if !recorded.is_multiple_of(self.sample_stride) {
                return;
            }
        }
        self.samples.push(sample);
    }

    fn visit(&mut self, r: RegionId) {
        self.visits_total += 1;
        if self.visits.len() < MAX_KEPT_VISITS {
            self.visits.push(r);
        }
    }
}

/// Simulates from the continuous state `x0` for `t_end` seconds with step `dt`, recording a
/// sample every `record_every` steps (see [`simulate_into`]).
pub fn simulate<'a>(
    setup: &Setup<'a>,
    x0: Vec<f64>,
    env: Environment<'_>,
    t_end: f64,
    dt: f64,
    record_every: usize,
) -> Run {
    simulate_into(setup, x0, env, t_end, dt, record_every, &mut |_| {})
}

/// [`simulate`], handing every recorded sample to `sink` as it is taken (to stream a
/// trajectory file: memory stays bounded however long the run).
pub fn simulate_into<'a>(
    setup: &Setup<'a>,
    x0: Vec<f64>,
    env: Environment<'_>,
    t_end: f64,
    dt: f64,
    record_every: usize,
    sink: &mut dyn FnMut(&Sample),
) -> Run {
    let mut run = Run {
        sample_stride: 1,
        ..Run::default()
    };
    let mut recorded = 0usize;
    let strategy = setup.strategy;
    let layout = &setup.layout;
    let ni = layout.num_inputs;
    let mut rng = match env {
        Environment::Random { seed, .. } => Rng::new(seed),
        Environment::Script(_) => Rng(1),
    };
    // A generator of its own, so the events of a seed do not depend on the disturbance.
    let mut disturbance = Rng(rng.0 ^ 0x9E37_79B9_7F4A_7C15);
    let region_of_state = |s: &[bool]| layout.region_of(s);
    let action_of_state = |s: &[bool]| layout.action_of(s);
    let violation = |run: &mut Run, t: f64, kind: ViolationKind, message: String| {
        if run.violations.len() < 1000 {
            run.violations.push(Violation { t, kind, message });
        }
    };
    // The initial node: one whose completion is the region the robot starts in, preferably
    // one whose controller's inlet holds the start (else the monitor reports NotInInlet).
    let start_region = (setup.region_at)(&x0);
    let in_region = strategy.initial.iter().copied().find(|&n| {
        region_of_state(&strategy.nodes[n].state) == start_region && start_region.is_some()
    });
    let Some(first) = covering_initial(setup, &x0).or(in_region) else {
        violation(
            &mut run,
            0.0,
            ViolationKind::NoStrategyMove,
            format!(
                "no initial strategy state for the start region {}",
                setup.name(start_region)
            ),
        );
        return run;
    };
    let mut node = first;
    let mut x = x0;
    let mut sensors: Vec<bool> = layout
        .sensors
        .iter()
        .map(|&(_, k)| strategy.nodes[node].state[k])
        .collect();
    let mut pred: Option<RegionId> = None;
    let mut active: Option<Active<'a>> = None;
    let mut t = 0.0;
    let mut last_decision = 0.0;
    let mut step_no = 0usize;
    // A sensor change the strategy has not read (random environments), and since when a
    // mid-flight switch has been waiting.
    let mut held: Option<Vec<bool>> = None;
    let mut waiting_since: Option<f64> = None;
    // Starts (or keeps) the controller of the current node.
    let activate = |node: usize,
                    pred: Option<RegionId>,
                    t: f64,
                    x: &[f64],
                    active: &mut Option<Active<'a>>,
                    run: &mut Run| {
        let s = &strategy.nodes[node].state;
        let (Some(region), Some(action)) = (region_of_state(s), action_of_state(s)) else {
            run.violations.push(Violation {
                t,
                kind: ViolationKind::NoStrategyMove,
                message: format!("strategy node {node} names no region or no action"),
            });
            return false;
        };
        let key = UsedTransition {
            pred,
            region,
            action,
        };
        if active
            .as_ref()
            .is_some_and(|a| a.key.region == region && a.key.action == action)
        {
            return true;
        }
        match (setup.controller)(&key) {
            Some(c) => {
                let entry = c.entry(x);
                if entry.is_none() && run.violations.len() < 1000 {
                    run.violations.push(Violation {
                        t,
                        kind: ViolationKind::NotInInlet,
                        message: format!("switched to {} outside its inlet", setup.describe(&key)),
                    });
                }
                *active = Some(Active {
                    key,
                    controller: c,
                    started: t - entry.unwrap_or(0.0),
                    bridge: false,
                });
                true
            }
            None => {
                run.violations.push(Violation {
                    t,
                    kind: ViolationKind::NoController,
                    message: format!("no controller for {}", setup.describe(&key)),
                });
                false
            }
        }
    };
    if !activate(node, pred, t, &x, &mut active, &mut run) {
        return run;
    }
    run.visit(start_region.expect("checked"));
    while t < t_end {
        let a = active.as_ref().expect("a controller is active");
        let tau = t - a.started;
        // The controller's completion.
        let mut completed: Option<RegionId> = None;
        if tau >= a.controller.duration() {
            let here = (setup.region_at)(&x);
            if here != Some(a.key.action) {
                violation(
                    &mut run,
                    t,
                    ViolationKind::MissedTarget,
                    format!("{} ended in {}", setup.describe(&a.key), setup.name(here)),
                );
            }
            completed = Some(a.key.action);
        }
        // Environment: scripted or random sensor changes, read at every step or only when a
        // controller completes.
        let decision = completed.is_some() || setup.reaction == Reaction::Immediate;
        let current = &strategy.nodes[node].state;
        // The next inputs for sensor values `cand` (with the completion, if any).
        let next_inputs = |cand: &[bool]| {
            let mut next = current[..ni].to_vec();
            for (k, &(_, idx)) in layout.sensors.iter().enumerate() {
                next[idx] = cand[k];
            }
            if let Some(c) = completed {
                for (r, &idx) in layout.completion.iter().enumerate() {
                    next[idx] = r == c;
                }
            }
            next
        };
        let mut new_sensors = sensors.clone();
        match env {
            Environment::Script(script) if decision => {
                // A scripted value takes effect as soon as the assumptions allow it (a defect
                // at T2 is seen when the robot is near T2): until then it is held back.
                let mut wanted = sensors.clone();
                for (k, (name, _)) in layout.sensors.iter().enumerate() {
                    if let Some(v) = script.value_at(name, t) {
                        wanted[k] = v;
                    }
                }
                if wanted != sensors
                    && env_allows(setup.spec, strategy, current, &next_inputs(&wanted))
                {
                    new_sensors = wanted;
                }
            }
            Environment::Random { mean_interval, .. } if decision => {
                // A change not read yet (a deferred switch) stands while the assumptions allow
                // it.
                if let Some(h) = held.take() {
                    if env_allows(setup.spec, strategy, current, &next_inputs(&h)) {
                        new_sensors = h;
                    }
                }
                // A change since the last decision point, at the given mean rate.
                let waited = (t - last_decision).max(dt);
                let p = 1.0 - (-waited / mean_interval.max(dt)).exp();
                if !layout.sensors.is_empty() && rng.uniform() < p {
                    let options: Vec<Vec<bool>> = (0..1u64 << layout.sensors.len().min(16))
                        .map(|bits| {
                            (0..layout.sensors.len())
                                .map(|k| bits >> k & 1 == 1)
                                .collect::<Vec<bool>>()
                        })
                        .filter(|cand| {
                            env_allows(setup.spec, strategy, current, &next_inputs(cand))
                        })
                        .collect();
                    if !options.is_empty() {
                        new_sensors = options[(rng.next() % options.len() as u64) as usize].clone();
                    }
                }
            }
            _ => {}
        }
        if decision {
            last_decision = t;
        }
        // Where the integration must stop for a bridge a deferred switch waits for.
        let mut stop_at: Option<f64> = None;
        if new_sensors != sensors || completed.is_some() {
            let inputs = next_inputs(&new_sensors);
            let current = current.clone();
            let next = strategy.nodes[node]
                .successors
                .iter()
                .copied()
                .find(|&m| strategy.nodes[m].state[..ni] == inputs[..]);
            let Some(m) = next else {
                violation(
                    &mut run,
                    t,
                    ViolationKind::NoStrategyMove,
                    format!("strategy node {node} has no successor for the sensed inputs"),
                );
                return run;
            };
            // A mid-flight switch (the action changes, no completion): only through a bridge,
            // at its time; until then (or, with no bridge ahead, until the completion) the
            // strategy does not read the change.
            let mut bridge_now: Option<&'a dyn AtomicController> = None;
            let mut hold = false;
            let a = active.as_ref().expect("a controller is active");
            let to = action_of_state(&strategy.nodes[m].state);
            if let (None, Some(to)) = (completed, to.filter(|&to| to != a.key.action)) {
                let tau = t - a.started;
                let next_bridge = if a.bridge || !a.controller.bridgeable() {
                    None
                } else {
                    (setup.bridge)(&Switch { from: a.key, to }, tau - 1e-9)
                };
                match next_bridge {
                    Some((tb, c)) if tb <= tau + 1e-9 => bridge_now = Some(c),
                    Some((tb, _)) => {
                        hold = true;
                        stop_at = Some(a.started + tb);
                    }
                    None => hold = true,
                }
            }
            if hold {
                waiting_since.get_or_insert(t);
                if matches!(env, Environment::Random { .. }) {
                    held = Some(new_sensors);
                }
            } else {
                if !sys_allows(setup.spec, strategy, &current, &strategy.nodes[m].state) {
                    violation(
                        &mut run,
                        t,
                        ViolationKind::SafetyViolated,
                        format!("step {node} → {m} violates ρs"),
                    );
                }
                let old_region = region_of_state(&current);
                let new_region = region_of_state(&strategy.nodes[m].state);
                if new_region != old_region {
                    pred = old_region;
                    if let Some(r) = new_region {
                        run.visit(r);
                    }
                }
                node = m;
                sensors = new_sensors;
                held = None;
                if completed.is_some() {
                    active = None;
                    if waiting_since.take().is_some() {
                        run.deferred += 1;
                    }
                }
                if completed.is_none() && bridge_now.is_none() {
                    // The change no longer needs a switch.
                    waiting_since = None;
                }
                if let (Some(c), Some(region), Some(action)) = (bridge_now, new_region, to) {
                    let key = UsedTransition {
                        pred,
                        region,
                        action,
                    };
                    let entry = c.entry(&x);
                    if entry.is_none() {
                        violation(
                            &mut run,
                            t,
                            ViolationKind::NotInInlet,
                            format!("bridge to {} taken outside its inlet", setup.describe(&key)),
                        );
                    }
                    active = Some(Active {
                        key,
                        controller: c,
                        started: t - entry.unwrap_or(0.0),
                        bridge: true,
                    });
                    run.switches += 1;
                    let waited = t - waiting_since.take().unwrap_or(t);
                    run.max_switch_latency = run.max_switch_latency.max(waited);
                } else if !activate(node, pred, t, &x, &mut active, &mut run) {
                    return run;
                }
            }
        }
        let a = active.as_ref().expect("a controller is active");
        let tau = t - a.started;
        if step_no.is_multiple_of(record_every.max(1)) {
            let sample = Sample {
                t,
                x: x.clone(),
                node,
                sensors: sensors.clone(),
                region: (setup.region_at)(&x),
            };
            sink(&sample);
            run.keep(sample, recorded);
            recorded += 1;
        }
        if !a.controller.in_funnel(tau, &x) {
            violation(
                &mut run,
                t,
                ViolationKind::LeftFunnel,
                format!(
                    "left the funnel of {} at τ = {tau:.2} s",
                    setup.describe(&a.key)
                ),
            );
        }
        match (setup.region_at)(&x) {
            Some(r) if a.controller.allows_region(r) => {}
            other => violation(
                &mut run,
                t,
                ViolationKind::OutsideInvariant,
                format!("in {} during {}", setup.name(other), setup.describe(&a.key)),
            ),
        }
        let mut h = dt.min((a.controller.duration() - tau).max(1e-9));
        if let Some(stop) = stop_at.filter(|&s| s > t + 1e-12) {
            h = h.min(stop - t);
        }
        let w = disturbance.draw(setup.disturbance);
        x = a.controller.step(tau, &x, h, w);
        t += h;
        step_no += 1;
    }
    dedup(&mut run.violations);
    run
}

/// Keeps the first violation of each kind per message prefix (a funnel left for a second is
/// one event, not a thousand).
fn dedup(v: &mut Vec<Violation>) {
    let mut seen = std::collections::HashSet::new();
    v.retain(|x| {
        seen.insert((
            x.kind,
            x.message.split(" at ").next().unwrap_or("").to_string(),
        ))
    });
}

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

fn env_allows(spec: &Spec, _strategy: &Strategy, pre: &[bool], next_inputs: &[bool]) -> bool {
    let order = spec.state_order();
    let mut post = pre.to_vec();
    post[..next_inputs.len()].copy_from_slice(next_inputs);
    spec.env_trans
        .iter()
        .all(|c| eval(&spec.exprs, c.root, |v, p| value(&order, pre, &post, v, p)))
}

fn sys_allows(spec: &Spec, _strategy: &Strategy, pre: &[bool], post: &[bool]) -> bool {
    let order = spec.state_order();
    spec.sys_trans
        .iter()
        .all(|c| eval(&spec.exprs, c.root, |v, p| value(&order, pre, post, v, p)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn violations_name_regions() {
        let names = ["r1".to_string(), "target1".to_string()];
        let t = UsedTransition {
            pred: None,
            region: 0,
            action: 1,
        };
        assert_eq!(describe(&names, &t), "(·, r1 → target1)");
        assert_eq!(region_name(&names, None), "no region");
        let back = UsedTransition {
            pred: Some(0),
            region: 1,
            action: 0,
        };
        assert_eq!(describe(&names, &back), "(r1, target1 → r1)");
    }
}
