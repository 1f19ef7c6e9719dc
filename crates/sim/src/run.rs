//! The simulation loop and the types the executor, the monitor and their users share.
//!
//! Semantics (the paper's Sec. III, motions of arbitrary duration): see [`crate::executor`]
//! for what the executor decides and guarantees, [`crate::monitor`] for what the runtime
//! monitor checks. [`simulate_into`] closes the loop: at every step the simulated environment
//! gives the sensor values, the [`Executor`] the command, the unicycle ([`crate::plant`]) moves
//! under it with a disturbance drawn for the step, the [`Monitor`] checks the step, and the
//! sample is recorded.

use crate::events::Script;
use crate::executor::Executor;
use crate::monitor::Monitor;
use crate::world::World;
use gr1::spec::Spec;
use gr1::strategy::Strategy;
use planner::walk::{RegionId, Transition};

/// What the simulator needs of an atomic controller (a verified funnel).
pub trait AtomicController {
    /// Duration T of the nominal trajectory.
    fn duration(&self) -> f64;
    /// The command (v, ω) for a robot at `x` at controller time `t`, saturated to the robot's
    /// bounds (the executor applies it as it is).
    fn command(&self, t: f64, x: &[f64]) -> [f64; 2];
    /// Whether `x` lies in the funnel slice at controller time `t`.
    fn in_funnel(&self, t: f64, x: &[f64]) -> bool;
    /// The controller time to start at for a robot at `x` (a constant-speed robot enters a
    /// funnel where its along-track position matches), or None when `x` is outside the inlet.
    fn entry(&self, x: &[f64]) -> Option<f64> {
        self.in_funnel(0.0, x).then_some(0.0)
    }
    /// Whether the invariant of this transition allows the robot in region `r`.
    fn allows_region(&self, r: RegionId) -> bool;
}

/// Where the propositions sit in a strategy state: the encoder's one layout.
pub use abstraction::Layout;

/// The initial strategy node an execution from `x0` starts at: one whose region is the region
/// `x0` is in and whose first controller has `x0` in its inlet. `None` when there is none:
/// the start is not covered by the library (no guarantee holds from there).
pub fn covering_initial(setup: &Setup<'_>, x0: &[f64]) -> Option<usize> {
    let region = setup.library.region_at(x0)?;
    let layout = &setup.layout;
    setup.strategy.initial.iter().copied().find(|&n| {
        let s = &setup.strategy.nodes[n].state;
        let key = match (layout.region_of(s), layout.action_of(s)) {
            (Some(r), Some(action)) if r == region => Transition {
                pred: None,
                region,
                action,
            },
            _ => return false,
        };
        setup
            .library
            .controller(&key)
            .is_some_and(|c| c.entry(x0).is_some())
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
    /// The controller library: where a pose is, the controller of a transition.
    pub library: &'a dyn Library<'a>,
    /// When sensor changes reach the strategy.
    pub reaction: Reaction,
    /// Bounds (‖(w_x, w_y)‖, |w_ω|) of the disturbance drawn at every step, uniformly in the
    /// disc and the interval (zero: the exact model).
    pub disturbance: [f64; 2],
    /// Region names by id, for the monitor's messages.
    pub region_names: &'a [String],
}

/// A region's name (`no region` outside every region) for the monitor's messages.
pub(crate) fn region_name(names: &[String], r: Option<RegionId>) -> String {
    match r {
        Some(r) => names
            .get(r.index())
            .cloned()
            .unwrap_or_else(|| format!("region {r}")),
        None => "no region".into(),
    }
}

/// A transition as `(pred, region → action)` with region names.
pub(crate) fn describe(names: &[String], t: &Transition) -> String {
    let pred = t
        .pred
        .map_or_else(|| "·".to_string(), |p| region_name(names, Some(p)));
    format!(
        "({pred}, {} → {})",
        region_name(names, Some(t.region)),
        region_name(names, Some(t.action))
    )
}

/// The controller library as the executor reads it. A trait rather than three closures so
/// that a library can own its controllers and hand out references to them for as long as it
/// is borrowed (the Python executor keeps one beside the plan it borrows from).
pub trait Library<'a> {
    /// Which region a continuous state is in.
    fn region_at(&self, x: &[f64]) -> Option<RegionId>;
    /// The controller of a transition.
    fn controller(&'a self, t: &Transition) -> Option<&'a dyn AtomicController>;
}

/// A [`Library`] of two closures (tests and small setups).
pub struct Closures<R, C> {
    /// [`Library::region_at`].
    pub region_at: R,
    /// [`Library::controller`].
    pub controller: C,
}

impl<'a, R, C> Library<'a> for Closures<R, C>
where
    R: Fn(&[f64]) -> Option<RegionId>,
    C: Fn(&Transition) -> Option<&'a dyn AtomicController>,
{
    fn region_at(&self, x: &[f64]) -> Option<RegionId> {
        (self.region_at)(x)
    }

    fn controller(&'a self, t: &Transition) -> Option<&'a dyn AtomicController> {
        (self.controller)(t)
    }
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
    /// At every step, with reactive composition (Definition 4.2) by coverage: a change that
    /// keeps the active controller's action is taken at once; one that changes it while the
    /// active controller runs (a mid-flight switch) is taken as soon as the robot's state lies
    /// in an inlet of the new transition's controller (a slice of one of its members,
    /// coverage funnels included: `funnels::cover`), at once where the switch is covered;
    /// until then the active controller goes on, and at its completion the change is read as
    /// with `AtCompletion`. Every switch thus happens inside a verified inlet.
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
    /// Mid-flight switches taken (into the new transition's controller).
    pub switches: usize,
    /// Mid-flight switches deferred to the active controller's completion (the robot was in
    /// no inlet of the new controller up to then).
    pub deferred: usize,
    /// The longest wait between a sensor change and the switch that implemented it (s).
    pub max_switch_latency: f64,
    /// Completions sensed from the pose before the active controller's end (into the next
    /// transition's controller).
    pub sensed: usize,
}

/// A small deterministic generator (xorshift64*), so runs are reproducible from a seed.
pub struct Rng(u64);

impl Rng {
    /// A generator from `seed` (0 is taken as 1: xorshift has no zero state).
    pub fn new(seed: u64) -> Rng {
        Rng(seed.max(1))
    }
    /// A generator from `seed` hashed first (the SplitMix64 finalizer), so that nearby seeds —
    /// k, k + 1, or k and k + 2³² — start streams that are not correlated (xorshift's early
    /// outputs of states that differ in a few bits are).
    pub fn hashed(seed: u64) -> Rng {
        let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        Rng::new(z ^ (z >> 31))
    }
    pub(crate) fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A generator of its own, derived from this one's state.
    pub(crate) fn split(&self) -> Rng {
        Rng(self.0 ^ 0x9E37_79B9_7F4A_7C15)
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

/// The recorded samples: every `every`-th step, thinned evenly beyond [`MAX_KEPT_SAMPLES`].
struct Recorder {
    samples: Vec<Sample>,
    stride: usize,
    every: usize,
    steps: usize,
    recorded: usize,
}

impl Recorder {
    fn new(every: usize) -> Recorder {
        Recorder {
            samples: Vec::new(),
            stride: 1,
            every: every.max(1),
            steps: 0,
            recorded: 0,
        }
    }

    /// Counts a step and records `sample()` on the steps that are due, streaming it to `sink`.
    fn step(&mut self, sample: impl FnOnce() -> Sample, sink: &mut dyn FnMut(&Sample)) {
        let due = self.steps.is_multiple_of(self.every);
        self.steps += 1;
        if !due {
            return;
        }
        let sample = sample();
        sink(&sample);
        self.keep(sample);
        self.recorded += 1;
    }

    /// Keeps `sample` when it falls on the stride, halving the kept ones when full.
    fn keep(&mut self, sample: Sample) {
        if !self.recorded.is_multiple_of(self.stride) {
            return;
        }
        if self.samples.len() == MAX_KEPT_SAMPLES {
            let mut k = 0;
            self.samples.retain(|_| {
                k += 1;
                k % 2 == 1
            });
            self.stride *= 2;
            if !self.recorded.is_multiple_of(self.stride) {
                return;
            }
        }
        self.samples.push(sample);
    }

    /// The monitor's findings with the samples.
    fn into_run(self, mut run: Run) -> Run {
        run.samples = self.samples;
        run.sample_stride = self.stride;
        run
    }
}

/// Simulates from the continuous state `x0` for `t_end` seconds with step `dt`, recording a
/// sample every `record_every` steps and handing each to `sink` as it is taken (to stream a
/// trajectory file: memory stays bounded however long the run). `x0` is a unicycle pose
/// (x, y, θ).
pub fn simulate_into<'a>(
    setup: &Setup<'a>,
    x0: Vec<f64>,
    env: Environment<'_>,
    t_end: f64,
    dt: f64,
    record_every: usize,
    sink: &mut dyn FnMut(&Sample),
) -> Run {
    let mut pose: [f64; 3] = x0.try_into().expect("a unicycle pose (x, y, θ)");
    let mut monitor = Monitor::new(setup);
    let mut recorder = Recorder::new(record_every);
    let mut ex = match Executor::new(setup, pose) {
        Ok(ex) => ex,
        Err(e) => {
            monitor.stopped(0.0, &e);
            return recorder.into_run(monitor.finish_stopped());
        }
    };
    monitor.start(&ex);
    let (mut world, mut disturbance) = World::new(env, setup);
    while ex.time() < t_end {
        let sensors = world.sense(&ex, &pose, dt);
        let outcome = ex.step(pose, &sensors, dt);
        world.observe(ex.report(), sensors);
        monitor.step(&ex, pose, &outcome);
        let Ok(command) = outcome else {
            return recorder.into_run(monitor.finish_stopped());
        };
        recorder.step(|| sample(&ex, pose), sink);
        pose = crate::plant::integrate(pose, command, disturbance.draw(setup.disturbance));
    }
    recorder.into_run(monitor.finish())
}

/// The sample of the executor's last step, taken at `pose`.
fn sample(ex: &Executor<'_, '_>, pose: [f64; 3]) -> Sample {
    Sample {
        t: ex.report().t,
        x: pose.to_vec(),
        node: ex.node(),
        sensors: ex.sensors().to_vec(),
        region: ex.region(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn violations_name_regions() {
        let names = ["r1".to_string(), "target1".to_string()];
        let (r1, target1) = (RegionId::new(0), RegionId::new(1));
        let t = Transition::new(None, r1, target1);
        assert_eq!(describe(&names, &t), "(·, r1 → target1)");
        assert_eq!(region_name(&names, None), "no region");
        let back = Transition::new(Some(r1), target1, r1);
        assert_eq!(describe(&names, &back), "(r1, target1 → r1)");
    }
}
