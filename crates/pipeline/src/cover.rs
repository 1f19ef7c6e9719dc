//! Coverage of the start regions and of the mid-flight switches (issue 17): coverage funnels
//! ([`funnels::cover`], LQR-trees)
//! grown on the funnels of the initial transitions (those of the strategy's initial states,
//! which an execution starts with) until the share `[coverage] target` of
//! mission.toml of sampled start poses — (x, y) uniform in the region's interior, at least two
//! minimum turning radii from its boundary, θ uniform — lies in a slice of one of them, or the
//! budget `max_funnels` is spent. Funnels start from one draw of 4,000 poses; the share is
//! measured on a second draw of 1,000, and the report's `coverage.start` on a third
//! ([`crate::simulate::Controllers::start_coverage`]). Their time counts as funnel time.
//!
//! *Switches* (reactive composition, Definition 4.2, made dense). For each mid-flight switch
//! of a strategy — the controller of (π_i, π_j, π_k) active, a sensor change makes the
//! strategy head for π_k' instead — the states are drawn on the slices of the active
//! funnel's members that lie in r_j ([`Funnel::slice_states`]: where a robot following it may
//! be when the change comes), and coverage funnels of the new transition (π_i, π_j, π_k') are
//! grown from them, at most `switch_funnels` per switch, until the `target` share of a second
//! draw lies in one of its inlets; the executor then switches at once from every covered
//! state. [`switch_coverage`] measures switches on a third draw: that measure decides whether
//! a switch composes ([`crate::compose`], inside Algorithm 1), and is the report's
//! `coverage.switches`. Both growths run there, once every transition of a strategy has its
//! funnel, the start regions first.

use crate::error::Error;
use crate::mission::Mission;
use crate::plan::Log;
use crate::simulate::Interior;
use funnels::{CoverBudget, Covering, Funnel, FunnelBuilder};
use planner::walk::{RegionId, Switch, Transition};
use std::collections::{BTreeMap, BTreeSet};

/// Start poses drawn per start region that coverage funnels start from.
pub const GROWTH_SAMPLES: u64 = 4000;
/// Start poses drawn per start region to measure the growth's coverage on.
pub const VALIDATION_SAMPLES: u64 = 1000;
/// The first seeds of those two draws (the report's measure draws from seed 1 on).
const GROWTH_SEED: u64 = 1 << 32;
const VALIDATION_SEED: u64 = 1 << 33;
/// States drawn per mid-flight switch that coverage funnels start from.
pub const SWITCH_GROWTH_SAMPLES: usize = 1000;
/// States drawn per mid-flight switch to measure the growth on.
pub const SWITCH_VALIDATION_SAMPLES: usize = 500;
/// The bases of those two draws' seeds, offset by each switch's own [`switch_seed`] (the
/// report's measure from base 1).
const SWITCH_GROWTH_SEED: u64 = 3 << 32;
const SWITCH_VALIDATION_SEED: u64 = 5 << 32;
/// A switch's growth stops once a batch adds less than this share of its validation states
/// per coverage funnel (most of what is left is not coverable, or costs more funnels than it
/// is worth: a switch that leaves a funnel which itself covers a whole room needs a room's
/// worth of coverage funnels).
const SWITCH_MIN_GAIN: f64 = 0.01;
/// How a switch of the final strategy is handled (report.json's `handled_by`) with coverage
/// off.
pub const DEFERRED: &str =
    "executor: the switch waits until the robot is in an inlet of the new funnel, else for the completion";
/// How a switch out of a stay below the coverage target is handled.
pub const DEFERRED_STAY: &str =
    "executor: a switch out of a stay waits until the robot is in an inlet of the new funnel, else for the stay's end";
/// How a switch below the coverage target that the specification needs is handled.
pub const DEFERRED_REQUIRED: &str =
    "executor: the specification needs this switch (with a wait for the completion it is unrealizable); it waits until the robot is in an inlet of the new funnel, else for the completion";
/// How a switch that failed reactive composition is handled (report.json's `handled_by`).
pub const WAITS: &str =
    "specification: the strategy waits for the active move's completion before this switch";

/// Grows coverage funnels on the funnels of the `initial` transitions (those an execution
/// starts with) in `controllers`, region by region, within the mission's `[coverage]`
/// settings (module documentation).
pub fn grow_start_cover(
    mission: &Mission,
    controllers: &mut BTreeMap<Transition, Funnel>,
    initial: &[Transition],
    builder: &FunnelBuilder<'_>,
    progress: Option<fn(usize, usize)>,
    log: Log<'_>,
) {
    let settings = mission.coverage;
    if settings.target <= 0.0 {
        return;
    }
    let starts: BTreeSet<RegionId> = initial.iter().map(|t| t.region).collect();
    // The budget counts the coverage funnels the library has, cached ones included, so a
    // rerun reaches the same library.
    let grown: usize = controllers.values().map(|f| f.cover.len()).sum();
    let mut left = settings.max_funnels.saturating_sub(grown);
    for region in starts {
        let name = mission.abstraction.name(region).to_string();
        let Ok(interior) = Interior::of(mission, builder.robot(), &name) else {
            continue;
        };
        let draw = |seed: u64, n: u64| -> Result<Vec<[f64; 3]>, Error> {
            (0..n).map(|k| interior.draw(seed + k)).collect()
        };
        let (Ok(samples), Ok(validation)) = (
            draw(GROWTH_SEED, GROWTH_SAMPLES),
            draw(VALIDATION_SEED, VALIDATION_SAMPLES),
        ) else {
            log(&format!(
                "coverage: {name} has no interior two minimum turning radii from its boundary; no coverage funnels"
            ));
            continue;
        };
        let mut hosts: Vec<&mut Funnel> = controllers
            .iter_mut()
            .filter(|(t, _)| initial.contains(t) && t.region == region)
            .map(|(_, f)| f)
            .collect();
        let budget = CoverBudget {
            fraction: settings.target,
            max_funnels: left,
            max_attempts: 2 * left,
            min_gain: 0.0,
        };
        let bar = progress
            .as_ref()
            .map(|p| p as &(dyn Fn(usize, usize) + Sync));
        let growth = builder.grow_cover(&mut hosts, &samples, &validation, &budget, bar);
        left -= growth.added;
        log(&format!(
            "coverage of {name}: {} coverage funnels ({} states tried, {} SDPs) in {:.1} s; sampled start poses covered {:.1} % → {:.1} %",
            growth.added,
            growth.attempts,
            growth.sdps,
            growth.seconds,
            100.0 * growth.share(growth.covered_before),
            100.0 * growth.share(growth.covered),
        ));
        if let Some(why) = &growth.last_failure {
            log(&format!(
                "  the last state without a coverage funnel: {why}"
            ));
        }
    }
}

/// A switch's own seed offset (FNV-1a over its four region indices): its draws do not depend
/// on which other switches a strategy has, so a measure can be reused across iterations.
fn switch_seed(s: &Switch) -> u64 {
    let t = s.from;
    let words = [
        t.pred.map_or(0, |p| p.index() as u64 + 1),
        t.region.index() as u64,
        t.action.index() as u64,
        s.to.index() as u64,
    ];
    words.iter().fold(0xcbf2_9ce4_8422_2325, |h: u64, &w| {
        (h ^ w).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// `n` states of switch `s`: on the slices of the active transition's funnel members, inside
/// the region the switch happens in (module documentation). Empty when the active transition
/// has no funnel.
fn switch_states(
    mission: &Mission,
    controllers: &BTreeMap<Transition, Funnel>,
    s: &Switch,
    n: usize,
    seed: u64,
) -> Vec<[f64; 3]> {
    let seed = seed.wrapping_add(switch_seed(s));
    let (Some(from), Some(region)) = (
        controllers.get(&s.from),
        mission
            .map
            .region_index(mission.abstraction.name(s.from.region)),
    ) else {
        return Vec::new();
    };
    let map = &mission.map;
    from.slice_states(n, seed, |x| {
        map.region_containing([x[0], x[1]]) == Some(region)
    })
}

/// Grows coverage funnels of the new transition of each of `switches` for which `grow` holds,
/// on the states of its active funnel in the switch's region, within the mission's
/// `[coverage]` settings (module documentation).
pub fn grow_switch_cover(
    mission: &Mission,
    controllers: &mut BTreeMap<Transition, Funnel>,
    switches: &[Switch],
    grow: impl Fn(&Switch) -> bool,
    builder: &FunnelBuilder<'_>,
    progress: Option<fn(usize, usize)>,
    log: Log<'_>,
) {
    let settings = mission.coverage;
    if settings.target <= 0.0 || settings.switch_funnels == 0 {
        return;
    }
    let budget = CoverBudget {
        fraction: settings.target,
        max_funnels: settings.switch_funnels,
        max_attempts: 2 * settings.switch_funnels,
        min_gain: SWITCH_MIN_GAIN,
    };
    let bar = progress
        .as_ref()
        .map(|p| p as &(dyn Fn(usize, usize) + Sync));
    let chosen: Vec<&Switch> = switches.iter().filter(|s| grow(s)).collect();
    if chosen.is_empty() {
        return;
    }
    let mut tally = Tally::default();
    for s in chosen {
        let draw = |n: usize, seed: u64| switch_states(mission, controllers, s, n, seed);
        let samples = draw(SWITCH_GROWTH_SAMPLES, SWITCH_GROWTH_SEED);
        let validation = draw(SWITCH_VALIDATION_SAMPLES, SWITCH_VALIDATION_SEED);
        let Some(host) = controllers.get_mut(&s.target()) else {
            continue;
        };
        if validation.is_empty() {
            continue;
        }
        let g = builder.grow_cover(&mut [host], &samples, &validation, &budget, bar);
        let share = |c: usize| g.share(c);
        tally.add(&g, share(g.covered) >= settings.target);
        if share(g.covered) < settings.target {
            let name = |r: RegionId| mission.abstraction.name(r);
            log(&format!(
                "  switch {} → {} below the target: {:.1} % → {:.1} % ({} coverage funnels; last failure: {})",
                s.from.named(name),
                name(s.to),
                100.0 * share(g.covered_before),
                100.0 * share(g.covered),
                g.added,
                g.last_failure.as_deref().unwrap_or("none"),
            ));
        }
    }
    log(&tally.line());
}

/// The switches' growths in sum, for the log.
#[derive(Default)]
struct Tally {
    measured: usize,
    met: usize,
    added: usize,
    attempts: usize,
    sdps: usize,
    seconds: f64,
    /// Sums of the covered shares before and after.
    before: f64,
    after: f64,
}

impl Tally {
    fn add(&mut self, g: &funnels::CoverGrowth, met: bool) {
        let share = |c: usize| g.share(c);
        self.measured += 1;
        self.met += usize::from(met);
        self.added += g.added;
        self.attempts += g.attempts;
        self.sdps += g.sdps;
        self.seconds += g.seconds;
        self.before += share(g.covered_before);
        self.after += share(g.covered);
    }

    fn line(&self) -> String {
        let n = self.measured.max(1) as f64;
        format!(
            "switch coverage: {} mid-flight switches grown, {} at the target; {} coverage funnels ({} states tried, {} SDPs) in {:.1} s; sampled states covered {:.1} % → {:.1} % (mean over those switches)",
            self.measured,
            self.met,
            self.added,
            self.attempts,
            self.sdps,
            self.seconds,
            100.0 * self.before / n,
            100.0 * self.after / n,
        )
    }
}

/// How much of a mid-flight switch's states the new transition's funnel covers
/// ([`switch_coverage`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SwitchCoverage {
    /// The switch.
    pub switch: Switch,
    /// The share of the sampled states inside an inlet of the new transition's funnel (None:
    /// no state sampled).
    pub fraction: Option<f64>,
    /// How many states were sampled.
    pub samples: usize,
}

/// Each of `switches`, measured on `samples` states drawn from `seed` on (offset by the
/// switch's own seed; sampled, not proved: the share of the active funnel's states in the
/// switch's region that lie in a slice of the new transition's funnel members).
pub fn switch_coverage(
    mission: &Mission,
    controllers: &BTreeMap<Transition, Funnel>,
    switches: &[Switch],
    samples: usize,
    seed: u64,
) -> Vec<SwitchCoverage> {
    switches
        .iter()
        .map(|s| {
            let xs = switch_states(mission, controllers, s, samples, seed);
            let covered = controllers.get(&s.target()).map_or(0, |f| {
                Covering::of([f]).flags(&xs).iter().filter(|&&c| c).count()
            });
            SwitchCoverage {
                switch: *s,
                fraction: (!xs.is_empty()).then(|| covered as f64 / xs.len() as f64),
                samples: xs.len(),
            }
        })
        .collect()
}
