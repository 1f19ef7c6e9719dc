//! Reactive composition (Definition 4.2) inside Algorithm 1: [`Composing`] is the funnel
//! implementer with [`Implementer::compose`] made real. Once every transition a strategy uses
//! has its funnel, each mid-flight switch gets coverage funnels of its new transition grown
//! on the active funnel's states in the switch's region ([`grow_switch_cover`]), and is then
//! measured on the draw the report shows ([`switch_coverage`], seed 1): a switch below the
//! mission's `[coverage] target` fails, and Algorithm 1 makes the strategy wait for the active
//! move's completion before it (`abstraction::ControlledAbstraction::wait_for_completion`),
//! except out of a stay and where the specification needs the switch, which the executor
//! defers.
//!
//! Coverage is grown once per switch and run, and not at all for a new transition recalled
//! from the cache with its coverage funnels (grown by an earlier run), nor for any switch
//! while nothing was computed and some recalled funnel carries coverage (a rerun of the same
//! library). A rerun decides on the library it recalled. Measures are kept while the two
//! funnels of a switch are unchanged (coverage only grows: a member count and an inlet volume
//! tell), and the start regions are not grown again for the same initial funnels.

use crate::cover::{grow_start_cover, grow_switch_cover, switch_coverage, SwitchCoverage};
use crate::mission::Mission;
use crate::plan::Log;
use funnels::Funnel;
use planner::algorithm::Implementer;
use planner::funnel_impl::FunnelImplementer;
use planner::walk::{RegionId, Switch, Transition};
use std::collections::{BTreeMap, BTreeSet};

/// States drawn per switch for its composition verdict (the report's `coverage.switches`
/// draw).
pub const MEASURE_SAMPLES: usize = 1000;
/// The first seed of that draw.
pub const MEASURE_SEED: u64 = 1;

/// The funnel implementer, composing mid-flight switches by coverage (module documentation).
pub struct Composing<'i, 'm> {
    inner: &'i mut FunnelImplementer<'m>,
    mission: &'m Mission,
    progress: Option<fn(usize, usize)>,
    log: Log<'i>,
    /// Funnels computed so far (not recalled).
    computed: usize,
    /// Switches whose coverage was grown in this run (on their target transitions).
    grown: BTreeSet<Switch>,
    /// Each switch's last measure, with the stamps of its two funnels then.
    measured: BTreeMap<Switch, (Stamps, SwitchCoverage)>,
    /// The initial funnels' stamps after the last start coverage growth.
    started: Option<Vec<(Transition, Stamp)>>,
}

/// What tells a funnel from its grown self: its member count and inlet volume (None: no
/// funnel).
type Stamp = Option<(usize, u64)>;
/// The stamps of a switch's active and new funnels.
type Stamps = (Stamp, Stamp);

fn stamp(f: Option<&Funnel>) -> Stamp {
    f.map(|f| (f.members().count(), f.inlet_volume().to_bits()))
}

impl<'i, 'm> Composing<'i, 'm> {
    /// `inner`, composing switches by the coverage settings of `mission`.
    pub fn new(
        inner: &'i mut FunnelImplementer<'m>,
        mission: &'m Mission,
        progress: Option<fn(usize, usize)>,
        log: Log<'i>,
    ) -> Self {
        Composing {
            inner,
            mission,
            progress,
            log,
            computed: 0,
            grown: BTreeSet::new(),
            measured: BTreeMap::new(),
            started: None,
        }
    }

    /// Grows the start coverage on the `initial` funnels unless they are those of the last
    /// growth.
    fn cover_starts(
        &mut self,
        initial: &[Transition],
        controllers: &mut BTreeMap<Transition, Funnel>,
    ) {
        let stamps = |c: &BTreeMap<Transition, Funnel>| -> Vec<(Transition, Stamp)> {
            initial.iter().map(|t| (*t, stamp(c.get(t)))).collect()
        };
        if self.started.as_ref() == Some(&stamps(controllers)) {
            return;
        }
        grow_start_cover(
            self.mission,
            controllers,
            initial,
            self.inner.builder(),
            self.progress,
            self.log,
        );
        self.started = Some(stamps(controllers));
    }

    /// The measure of every switch of `switches` ([`switch_coverage`] on the report's draw),
    /// measured again only where one of its funnels changed.
    fn measure(
        &mut self,
        switches: &[Switch],
        controllers: &BTreeMap<Transition, Funnel>,
    ) -> Vec<SwitchCoverage> {
        let stamps = |s: &Switch| -> Stamps {
            (
                stamp(controllers.get(&s.from)),
                stamp(controllers.get(&s.target())),
            )
        };
        let stale: Vec<Switch> = switches
            .iter()
            .filter(|s| self.measured.get(s).is_none_or(|(k, _)| *k != stamps(s)))
            .copied()
            .collect();
        let fresh = switch_coverage(
            self.mission,
            controllers,
            &stale,
            MEASURE_SAMPLES,
            MEASURE_SEED,
        );
        for c in fresh {
            self.measured.insert(c.switch, (stamps(&c.switch), c));
        }
        switches
            .iter()
            .map(|s| self.measured[s].1.clone())
            .collect()
    }

    /// `jobs` jobs run by `run`, the computed ones (not recalled) counted.
    fn counted<R>(&mut self, jobs: usize, run: impl FnOnce(&mut FunnelImplementer<'m>) -> R) -> R {
        let before = self.inner.recalled();
        let results = run(self.inner);
        self.computed += jobs - (self.inner.recalled() - before);
        results
    }

    /// The switches of `switches` that get coverage funnels now (module documentation).
    fn to_grow(
        &self,
        switches: &[Switch],
        controllers: &BTreeMap<Transition, Funnel>,
    ) -> BTreeSet<Switch> {
        // Coverage funnels not grown in this run were recalled with their funnel.
        let recalled = |t: &Transition| {
            controllers.get(t).is_some_and(|f| {
                !f.cover.is_empty() && !self.grown.iter().any(|g| g.target() == *t)
            })
        };
        let rerun = self.computed == 0 && self.grown.is_empty() && controllers.keys().any(recalled);
        if rerun {
            return BTreeSet::new();
        }
        switches
            .iter()
            .filter(|s| !self.grown.contains(s) && !recalled(&s.target()))
            .copied()
            .collect()
    }
}

impl Implementer for Composing<'_, '_> {
    type Controller = Funnel;

    fn implement(&mut self, t: &Transition, allowed: &[RegionId]) -> Result<Funnel, String> {
        self.counted(1, |inner| inner.implement(t, allowed))
    }

    fn implement_all(
        &mut self,
        jobs: &[(Transition, Vec<RegionId>)],
    ) -> Vec<Result<Funnel, String>> {
        self.counted(jobs.len(), |inner| inner.implement_all(jobs))
    }

    fn recalled(&self) -> usize {
        self.inner.recalled()
    }

    fn minimal(&mut self, t: &Transition) -> Option<(Funnel, Vec<RegionId>)> {
        self.inner.minimal(t)
    }

    fn compose(
        &mut self,
        initial: &[Transition],
        switches: &[Switch],
        controllers: &mut BTreeMap<Transition, Funnel>,
    ) -> Vec<Switch> {
        // The start regions first: their coverage funnels widen the states of the switches
        // out of the initial transitions.
        self.cover_starts(initial, controllers);
        let target = self.mission.coverage.target;
        if target <= 0.0 || switches.is_empty() {
            // Coverage is off: the executor defers every switch it cannot take at once.
            return Vec::new();
        }
        let grow = self.to_grow(switches, controllers);
        grow_switch_cover(
            self.mission,
            controllers,
            switches,
            |s| grow.contains(s),
            self.inner.builder(),
            self.progress,
            self.log,
        );
        self.grown.extend(grow);
        let measured = self.measure(switches, controllers);
        let failed: Vec<Switch> = measured
            .iter()
            .filter(|c| c.fraction.is_none_or(|f| f < target))
            .map(|c| c.switch)
            .collect();
        let stays = failed.iter().filter(|s| s.from.is_stay()).count();
        (self.log)(&format!(
            "reactive composition: {} of {} mid-flight switches below the coverage target ({} out of a stay, deferred by the executor)",
            failed.len(),
            switches.len(),
            stays,
        ));
        failed
    }
}
