//! atomCtrl with verified funnels: the [`Implementer`] of Algorithm 1 backed by the `funnels`
//! crate (nominal trajectory, TVLQR, SOS-certified funnel, Monte Carlo cross-check).
//!
//! Sequential composition (Definition 4) by contracts: every arrival (π_i, π_j) has one small
//! ellipsoid E_ij in r_j, fixed by the first funnel that needs it. Every funnel of a move
//! π_i → π_j (whatever came before π_i) ends at E_ij's center with its outlet inside E_ij, and
//! every funnel of (π_i, π_j, π_ak) enters through E_ij (its entry window covers E_ij, see
//! `funnels::entry`), so any outlet L_ij(T) lies in every successor's inlet. A self-loop
//! (π_ak = π_j) returns into E_ij: its outlet lies in its own inlet and in those of the moves
//! that follow it. Initial transitions (no π_i) share E_·j: a small ellipsoid about the first
//! one's start pose. The abstraction's regions are matched to the map's by name.
//!
//! Funnels of one strategy are built in waves, in parallel: a wave takes, in walk order, every
//! transition whose contracts are fixed or that is the first to fix them (a later transition
//! that would fix the same contract waits for the next wave), so the result is the one of the
//! sequential walk. Every attempt (funnel or failure) and every minimal funnel is remembered
//! with the contracts it was computed for: [`FunnelImplementer::memo`] is what a later run
//! preloads, and a remembered attempt is reused only when its contracts are the current ones.
//!
//! Funnel trees (LQR-trees, `funnels::tree`): when a transition's or a bridge's single funnel
//! fails only because no entry window covers its start contract, the contract is split into
//! parts that cover it, each with its own funnel ending in the same goal contract; the tree is
//! one controller (`Funnel::branches`), remembered like any funnel. [`tree_counts`] gives
//! the report's figures.

use crate::algorithm::{Bridges, Implementer};
use crate::walk::{RegionId, Switch, Transition};
use funnels::{Ellipsoid, Funnel, FunnelBuilder, FunnelJob, McReport, RegionIdx, Start, Tube};
use rayon::prelude::*;
use std::collections::{BTreeMap, BTreeSet};
use workspace::RegionSet;

/// Key of a contract: the arrival (π_i, π_j).
type ContractKey = (Option<RegionId>, RegionId);

/// One remembered attempt: the transition, its invariant, the contracts it started from and
/// had to end in, and what came out.
#[derive(Clone, Debug, PartialEq)]
pub struct Attempt {
    /// The transition.
    pub transition: Transition,
    /// The invariant it was built in.
    pub allowed: Vec<RegionId>,
    /// The start contract (None: anywhere in the region).
    pub start: Option<Ellipsoid>,
    /// The goal contract (None: free end).
    pub goal: Option<Ellipsoid>,
    /// The verified funnel, or why none was found.
    pub result: Result<Funnel, String>,
}

/// One remembered problem (5): as [`Attempt`], with the minimal funnel and the regions it
/// touches (None: infeasible).
#[derive(Clone, Debug, PartialEq)]
pub struct MinimalAttempt {
    /// The transition.
    pub transition: Transition,
    /// The start contract.
    pub start: Option<Ellipsoid>,
    /// The goal contract.
    pub goal: Option<Ellipsoid>,
    /// The minimal funnel and Π̂_inv by (6), or None when infeasible.
    pub result: Option<(Funnel, Vec<RegionId>)>,
}

/// One remembered inner tube ([`funnels::tube`]) of the funnel of `transition` built from the
/// contracts `start` and `goal`.
#[derive(Clone, Debug, PartialEq)]
pub struct TubeAttempt {
    /// The transition of the funnel.
    pub transition: Transition,
    /// The funnel's start contract.
    pub start: Option<Ellipsoid>,
    /// The funnel's goal contract.
    pub goal: Option<Ellipsoid>,
    /// The tube, or why none was certified.
    pub result: Result<Tube, String>,
}

/// One remembered bridge: the switch, the grid index of the active funnel it leaves from, its
/// start contract (the tube slice there), its goal contract and invariant, and the result.
#[derive(Clone, Debug, PartialEq)]
pub struct BridgeAttempt {
    /// The switch.
    pub switch: Switch,
    /// Grid index of the active funnel at which the bridge takes over.
    pub index: usize,
    /// The tube slice at that index.
    pub start: Ellipsoid,
    /// The goal contract of the transition that takes over.
    pub goal: Option<Ellipsoid>,
    /// Its invariant.
    pub allowed: Vec<RegionId>,
    /// The verified bridge, or why none was found.
    pub result: Result<Funnel, String>,
}

/// One remembered takeover check: the new transition's own funnel (built from the contracts
/// in force, `goal` among them) contains the tube slice `start` at grid index `index` of the
/// active funnel, and the Monte Carlo check from that slice.
#[derive(Clone, Debug, PartialEq)]
pub struct TakeoverAttempt {
    /// The switch.
    pub switch: Switch,
    /// Grid index of the active funnel.
    pub index: usize,
    /// The tube slice there.
    pub start: Ellipsoid,
    /// The goal contract of the transition that takes over.
    pub goal: Option<Ellipsoid>,
    /// Its Monte Carlo check from the slice.
    pub mc: McReport,
}

/// Remembered results: what [`FunnelImplementer::preload`] takes and
/// [`FunnelImplementer::memo`] gives.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Memo {
    /// Funnels and failures.
    pub attempts: Vec<Attempt>,
    /// Problems (5).
    pub minimal: Vec<MinimalAttempt>,
    /// Inner tubes of the funnels that bridges leave.
    pub tubes: Vec<TubeAttempt>,
    /// Bridges (reactive composition).
    pub bridges: Vec<BridgeAttempt>,
    /// Takeovers by the new transition's own funnel.
    pub takeovers: Vec<TakeoverAttempt>,
}

/// Builds funnels for the transitions of a strategy, remembering every verified one.
pub struct FunnelImplementer<'a> {
    builder: FunnelBuilder<'a>,
    map: &'a workspace::Map,
    /// Map index of each abstraction region (by [`RegionId::index`]).
    to_map: Vec<RegionIdx>,
    /// E_ij by (π_i, π_j): where funnels of the move π_i → π_j end and funnels from π_j
    /// after π_i start.
    contracts: BTreeMap<ContractKey, Ellipsoid>,
    /// Failure messages, by transition (for the report).
    pub failures: BTreeMap<Transition, String>,
    /// Results of an earlier run (same map, robot and settings).
    preloaded: Memo,
    /// Everything computed or reused in this run.
    memo: Memo,
    /// How many results came from the preloaded memo.
    pub cache_hits: usize,
    /// Called with (settled, total) as the funnels of a batch are settled.
    progress: Option<Progress<'a>>,
    /// Called with every result computed in this run, as soon as it exists.
    on_record: Option<OnRecord<'a>>,
    /// Time between bridge times along a funnel (s): the latency of a mid-flight switch.
    pub bridge_spacing: f64,
    /// At most this many bridges per switch (the first ones along the funnel).
    pub max_bridges: usize,
    /// Let the new transition's own funnel take over where one of its slices contains the
    /// tube slice (no bridge to build).
    pub takeovers: bool,
}

/// A progress callback: (funnels settled, funnels in the batch).
pub type Progress<'a> = Box<dyn Fn(usize, usize) + Send + Sync + 'a>;

/// A result computed in this run (not recalled from a preloaded memo), as soon as it exists.
#[derive(Clone, Copy, Debug)]
pub enum Record<'r> {
    /// A funnel attempt (from a worker thread, as the funnel is proved or fails).
    Attempt(&'r Attempt),
    /// A problem (5).
    Minimal(&'r MinimalAttempt),
    /// A bridge.
    Bridge(&'r BridgeAttempt),
}

/// A callback per new result (the incremental cache of a run, so a killed run resumes).
pub type OnRecord<'a> = Box<dyn Fn(Record<'_>) + Send + Sync + 'a>;

/// Approximate equality of contracts (a JSON round trip may move the last bit).
fn same_contract(a: Option<&Ellipsoid>, b: Option<&Ellipsoid>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => a.approx_eq(b),
        _ => false,
    }
}

impl<'a> FunnelImplementer<'a> {
    /// `regions` are the abstraction's region names, in its order.
    pub fn new(
        builder: FunnelBuilder<'a>,
        map: &'a workspace::Map,
        regions: &[String],
    ) -> Result<Self, String> {
        let to_map = regions
            .iter()
            .map(|r| {
                map.region_index(r)
                    .ok_or_else(|| format!("region `{r}` is not in the map"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(FunnelImplementer {
            builder,
            map,
            to_map,
            contracts: BTreeMap::new(),
            failures: BTreeMap::new(),
            preloaded: Memo::default(),
            memo: Memo::default(),
            cache_hits: 0,
            progress: None,
            on_record: None,
            bridge_spacing: 2.0,
            max_bridges: 6,
            takeovers: true,
        })
    }

    /// Reports (settled, total) while the funnels of a batch are computed (from worker
    /// threads, as each one finishes).
    pub fn on_progress(&mut self, f: impl Fn(usize, usize) + Send + Sync + 'a) {
        self.progress = Some(Box::new(f));
    }

    /// Hands every result computed from now on to `f` as soon as it exists — from worker
    /// threads for funnels built in parallel — for example to save it at once.
    pub fn on_record(&mut self, f: impl Fn(Record<'_>) + Send + Sync + 'a) {
        self.on_record = Some(Box::new(f));
    }

    fn emit(&self, r: Record<'_>) {
        if let Some(f) = &self.on_record {
            f(r);
        }
    }

    /// Results of an earlier run with the same map, robot and settings (same
    /// [`FunnelImplementer::fingerprint`]): reused when their contracts are the current ones.
    /// Nothing read is trusted: every funnel is re-proved from its own numbers
    /// ([`Funnel::prove`]) and its Monte Carlo check is run again, which must pass and give the
    /// stored figures ([`crate::library::check_funnel`]); a funnel that fails is dropped (and so
    /// recomputed when needed), with a warning naming it in the returned list. Inner tubes and takeover checks are not taken
    /// from the file: they are recomputed.
    pub fn preload(&mut self, mut memo: Memo) -> Vec<String> {
        let recheck = |f: &Funnel| crate::library::check_funnel(&self.builder, f);
        let name = |t: &Transition| self.describe(t);
        let mut warnings = Vec::new();
        keep_proved(
            &mut memo.attempts,
            &mut warnings,
            |a| {
                let f = a.result.as_ref().ok()?;
                Some((f, format!("the cached funnel of {}", name(&a.transition))))
            },
            &recheck,
        );
        keep_proved(
            &mut memo.minimal,
            &mut warnings,
            |m| {
                let (f, _) = m.result.as_ref()?;
                Some((
                    f,
                    format!("the cached minimal funnel of {}", name(&m.transition)),
                ))
            },
            &recheck,
        );
        keep_proved(
            &mut memo.bridges,
            &mut warnings,
            |b| {
                let f = b.result.as_ref().ok()?;
                Some((
                    f,
                    format!("a cached bridge leaving {}", name(&b.switch.from)),
                ))
            },
            &recheck,
        );
        self.preloaded.attempts.extend(memo.attempts);
        self.preloaded.minimal.extend(memo.minimal);
        self.preloaded.bridges.extend(memo.bridges);
        warnings
    }

    /// "(π_i, π_j, π_ak)" with region names.
    fn describe(&self, t: &Transition) -> String {
        let name = |r: RegionId| {
            self.to_map
                .get(r.index())
                .and_then(|&m| self.map.regions().get(m))
                .map_or_else(|| format!("region {r}"), |g| g.name.clone())
        };
        t.named(name)
    }

    /// Coverage funnels grown on `library`'s funnels after Algorithm 1 (`funnels::cover`):
    /// the attempts that built those funnels take them over with their coverage, and each is
    /// recorded again, so that a later run recalls the funnel with its coverage
    /// ([`FunnelImplementer::preload`] re-validates every member).
    pub fn adopt_cover(&mut self, library: &BTreeMap<Transition, Funnel>) {
        let mut changed = Vec::new();
        for a in &mut self.memo.attempts {
            let (Some(own), Ok(f)) = (library.get(&a.transition), &a.result) else {
                continue;
            };
            if own.cover.len() > f.cover.len() && own.same_funnel(f) {
                a.result = Ok(own.clone());
                changed.push(a.clone());
            }
        }
        for a in &changed {
            self.emit(Record::Attempt(a));
        }
    }

    /// The funnel builder every job of this implementer uses.
    pub fn builder(&self) -> &FunnelBuilder<'a> {
        &self.builder
    }

    /// Every attempt and problem (5) of this run, with its contracts: the cache of a later run.
    pub fn memo(&self) -> &Memo {
        &self.memo
    }

    /// The builder's fingerprint (map, robot, settings): the cache key of a funnel file.
    pub fn fingerprint(&self) -> String {
        self.builder.fingerprint()
    }

    fn start_key(t: &Transition) -> ContractKey {
        (t.pred, t.region)
    }

    /// The contract the funnel of `t` ends in (a self-loop returns into its own start one).
    fn goal_key(t: &Transition) -> ContractKey {
        if t.action == t.region {
            (t.pred, t.region)
        } else {
            (Some(t.region), t.action)
        }
    }

    /// The contract the funnels of `t` start from, once fixed (None: anywhere in its region).
    pub fn start_contract(&self, t: &Transition) -> Option<Ellipsoid> {
        self.contracts.get(&Self::start_key(t)).cloned()
    }

    fn goal_contract(&self, t: &Transition) -> Option<Ellipsoid> {
        self.contracts.get(&Self::goal_key(t)).cloned()
    }

    fn start(&self, contract: &Option<Ellipsoid>, t: &Transition) -> Start {
        match contract {
            Some(e) => Start::Outlet(e.clone()),
            None => Start::Region(self.map_index(t.region)),
        }
    }

    /// The contracts that implementing `t` now would fix.
    fn would_fix(&self, t: &Transition) -> Vec<ContractKey> {
        let mut keys = vec![Self::start_key(t)];
        if t.action != t.region {
            keys.push(Self::goal_key(t));
        }
        keys.retain(|k| !self.contracts.contains_key(k));
        keys
    }

    /// Fixes the contracts a verified funnel of `t` defines (its inlet contract, its outlet).
    fn record(&mut self, t: &Transition, f: &Funnel) {
        if let Some(c) = f.start_contract() {
            self.contracts
                .entry(Self::start_key(t))
                .or_insert_with(|| c.clone());
        }
        if t.action != t.region {
            self.contracts
                .entry(Self::goal_key(t))
                .or_insert_with(|| f.outlet());
        }
    }

    /// The map index of abstraction region `r`.
    fn map_index(&self, r: RegionId) -> RegionIdx {
        self.to_map[r.index()]
    }

    fn to_map_set(&self, regions: &[RegionId]) -> RegionSet {
        RegionSet::from_indices(regions.iter().map(|&r| self.map_index(r)))
    }

    fn abstraction_id(&self, m: RegionIdx) -> Option<RegionId> {
        self.to_map.iter().position(|&x| x == m).map(RegionId::new)
    }

    /// A preloaded attempt for `t` in `allowed` with the current contracts.
    fn recall(
        &self,
        t: &Transition,
        allowed: &[RegionId],
        start: &Option<Ellipsoid>,
        goal: &Option<Ellipsoid>,
    ) -> Option<Result<Funnel, String>> {
        // The same funnel may be cached with and without coverage funnels: the most wins
        // (among equals, the first: `max_by_key` keeps the last of the reversed order).
        self.preloaded
            .attempts
            .iter()
            .rev()
            .filter(|a| {
                a.transition == *t
                    && a.allowed == allowed
                    && same_contract(a.start.as_ref(), start.as_ref())
                    && same_contract(a.goal.as_ref(), goal.as_ref())
            })
            .max_by_key(|a| a.result.as_ref().map_or(0, |f| f.cover.len()))
            .map(|a| a.result.clone())
    }

    /// Takes the result of one attempt: contracts, failures, memo.
    fn settle(
        &mut self,
        t: &Transition,
        allowed: &[RegionId],
        start: Option<Ellipsoid>,
        goal: Option<Ellipsoid>,
        result: Result<Funnel, String>,
    ) -> Result<Funnel, String> {
        match &result {
            Ok(f) => self.record(t, f),
            Err(e) => {
                self.failures.insert(*t, e.clone());
            }
        }
        self.memo.attempts.push(Attempt {
            transition: *t,
            allowed: allowed.to_vec(),
            start,
            goal,
            result: result.clone(),
        });
        result
    }
}

impl Implementer for FunnelImplementer<'_> {
    type Controller = Funnel;

    fn recalled(&self) -> usize {
        self.cache_hits
    }

    fn implement(&mut self, t: &Transition, allowed: &[RegionId]) -> Result<Funnel, String> {
        self.implement_all(&[(*t, allowed.to_vec())])
            .pop()
            .expect("one job, one result")
    }

    fn implement_all(
        &mut self,
        jobs: &[(Transition, Vec<RegionId>)],
    ) -> Vec<Result<Funnel, String>> {
        let mut results: Vec<Option<Result<Funnel, String>>> = vec![None; jobs.len()];
        let mut pending: Vec<usize> = (0..jobs.len()).collect();
        let settled = std::sync::atomic::AtomicUsize::new(0);
        let progress = self.progress.take();
        let tick = |n: usize| {
            let done = settled.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n;
            if let Some(p) = &progress {
                p(done, jobs.len());
            }
        };
        while !pending.is_empty() {
            // This wave: in walk order, every job whose contracts no earlier pending job
            // fixes. Jobs remembered from an earlier run are settled in order on the way.
            let mut claimed: BTreeSet<ContractKey> = BTreeSet::new();
            let mut wave: Vec<(usize, Option<Ellipsoid>, Option<Ellipsoid>)> = Vec::new();
            let mut deferred = Vec::new();
            for &j in &pending {
                let (t, allowed) = &jobs[j];
                let fixes = self.would_fix(t);
                if fixes.iter().any(|k| claimed.contains(k)) {
                    claimed.extend(fixes);
                    deferred.push(j);
                    continue;
                }
                let (start, goal) = (self.start_contract(t), self.goal_contract(t));
                if let Some(r) = self.recall(t, allowed, &start, &goal) {
                    self.cache_hits += 1;
                    results[j] = Some(self.settle(t, allowed, start, goal, r));
                    tick(1);
                    continue;
                }
                claimed.extend(fixes);
                wave.push((j, start, goal));
            }
            let built: Vec<Result<Funnel, String>> = wave
                .par_iter()
                .map(|(j, start, goal)| {
                    let (t, allowed) = &jobs[*j];
                    let job = FunnelJob {
                        start: self.start(start, t),
                        goal: goal.clone(),
                        target: self.map_index(t.action),
                        allowed: allowed.iter().map(|&r| self.map_index(r)).collect(),
                    };
                    let r = job.run(&self.builder);
                    self.emit(Record::Attempt(&Attempt {
                        transition: *t,
                        allowed: allowed.clone(),
                        start: start.clone(),
                        goal: goal.clone(),
                        result: r.clone(),
                    }));
                    tick(1);
                    r
                })
                .collect();
            for ((j, start, goal), r) in wave.into_iter().zip(built) {
                let (t, allowed) = &jobs[j];
                results[j] = Some(self.settle(t, allowed, start, goal, r));
            }
            pending = deferred;
        }
        self.progress = progress;
        results
            .into_iter()
            .map(|r| r.expect("every job settled"))
            .collect()
    }

    /// Bridges (see [`funnels::tube`]): for each switch, the inner tube of the active funnel,
    /// then one bridge every [`FunnelImplementer::bridge_spacing`] seconds along it (where the
    /// tube lies inside the new transition's invariant), each a verified funnel from the tube
    /// slice to the new transition's target, ending inside the contract its successors enter
    /// through (as the new transition's own funnel does), checked by Monte Carlo. All tubes are
    /// certified in parallel, then all bridges.
    fn bridges(
        &mut self,
        switches: &[(Switch, Vec<RegionId>)],
        controllers: &BTreeMap<Transition, Funnel>,
    ) -> BTreeMap<Switch, Bridges<Funnel>> {
        let mut out: BTreeMap<Switch, Bridges<Funnel>> = BTreeMap::new();
        let mut sources: Vec<(Transition, &Funnel)> = Vec::new();
        for (s, _) in switches {
            match controllers.get(&s.from) {
                Some(f) if !sources.iter().any(|(t, _)| *t == s.from) => sources.push((s.from, f)),
                Some(_) => {}
                None => {
                    out.insert(
                        *s,
                        Bridges {
                            bridges: Vec::new(),
                            missing: vec![(0.0, "no controller for the active transition".into())],
                        },
                    );
                }
            }
        }
        let tubes = self.tubes(&sources);
        let mut jobs = Vec::new();
        for (s, allowed) in switches {
            let Some(k) = sources.iter().position(|(t, _)| *t == s.from) else {
                continue;
            };
            let entry = out.entry(*s).or_insert_with(|| Bridges {
                bridges: Vec::new(),
                missing: Vec::new(),
            });
            match &tubes[k] {
                Err(e) => entry.missing.push((0.0, e.clone())),
                Ok(tube) => {
                    let sibling = controllers.get(&s.target());
                    let (j, direct, checked, missing) =
                        self.bridge_jobs(s, sources[k].1, tube, allowed, sibling);
                    self.memo.takeovers.extend(checked);
                    entry.missing.extend(missing);
                    entry.bridges.extend(direct);
                    jobs.extend(j);
                }
            }
        }
        let dt_of = |s: &Switch| controllers.get(&s.from).map_or(0.0, |f| f.trajectory.dt);
        for ((s, i, ..), r) in self.build_bridges(jobs) {
            let t = i as f64 * dt_of(&s);
            let entry = out.get_mut(&s).expect("every switch has an entry");
            match r {
                Ok(f) => entry.bridges.push((t, f)),
                Err(e) => entry.missing.push((t, e)),
            }
        }
        for b in out.values_mut() {
            b.bridges.sort_by(|a, b| a.0.total_cmp(&b.0));
            b.missing.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        out
    }

    fn minimal(&mut self, t: &Transition) -> Option<(Funnel, Vec<RegionId>)> {
        let (start, goal) = (self.start_contract(t), self.goal_contract(t));
        let remembered = self.preloaded.minimal.iter().find(|m| {
            m.transition == *t
                && same_contract(m.start.as_ref(), start.as_ref())
                && same_contract(m.goal.as_ref(), goal.as_ref())
        });
        let (result, recalled) = match remembered {
            Some(m) => {
                self.cache_hits += 1;
                (m.result.clone(), true)
            }
            None => (self.solve_minimal(t, &start, &goal), false),
        };
        if let Some((f, _)) = &result {
            self.record(t, f);
        }
        let attempt = MinimalAttempt {
            transition: *t,
            start,
            goal,
            result: result.clone(),
        };
        if !recalled {
            self.emit(Record::Minimal(&attempt));
        }
        self.memo.minimal.push(attempt);
        result
    }
}

/// How many of `funnels` are trees and how many branches they have in all:
/// (trees, branches).
pub fn tree_counts<'f>(funnels: impl IntoIterator<Item = &'f Funnel>) -> (usize, usize) {
    funnels
        .into_iter()
        .filter(|f| !f.branches.is_empty())
        .fold((0, 0), |(t, b), f| (t + 1, b + 1 + f.branches.len()))
}

/// One bridge to build: the switch, the grid index, the tube slice, the goal contract, the
/// invariant (abstraction ids).
type BridgeJob = (Switch, usize, Ellipsoid, Option<Ellipsoid>, Vec<RegionId>);

/// What one switch needs: bridge jobs, takeovers (time, funnel), the takeover checks made,
/// the times left out with the reason.
type JobsOf = (
    Vec<BridgeJob>,
    Vec<(f64, Funnel)>,
    Vec<TakeoverAttempt>,
    Vec<(f64, String)>,
);

impl FunnelImplementer<'_> {
    /// The inner tubes of the funnels of `sources` (recalled, or certified in parallel).
    fn tubes(&mut self, sources: &[(Transition, &Funnel)]) -> Vec<Result<Tube, String>> {
        let keys: Vec<(Option<Ellipsoid>, Option<Ellipsoid>)> = sources
            .iter()
            .map(|(t, _)| (self.start_contract(t), self.goal_contract(t)))
            .collect();
        let recalled: Vec<Option<Result<Tube, String>>> = sources
            .iter()
            .zip(&keys)
            .map(|((t, _), (start, goal))| {
                self.preloaded
                    .tubes
                    .iter()
                    .find(|a| {
                        a.transition == *t
                            && same_contract(a.start.as_ref(), start.as_ref())
                            && same_contract(a.goal.as_ref(), goal.as_ref())
                    })
                    .map(|a| a.result.clone())
            })
            .collect();
        self.cache_hits += recalled.iter().filter(|r| r.is_some()).count();
        let builder = &self.builder;
        let results: Vec<Result<Tube, String>> = sources
            .par_iter()
            .zip(recalled)
            .map(|((_, f), r)| r.unwrap_or_else(|| builder.inner_tube(f)))
            .collect();
        for (((t, _), (start, goal)), r) in sources.iter().zip(keys).zip(&results) {
            self.memo.tubes.push(TubeAttempt {
                transition: *t,
                start,
                goal,
                result: r.clone(),
            });
        }
        results
    }

    /// The bridge jobs of one switch leaving funnel `f` (tube `tube`): one every
    /// [`FunnelImplementer::bridge_spacing`] seconds of `f` while the tube slice lies inside
    /// r_j (Definition 4.2 asks for nothing more) and inside the invariant of the transition
    /// that takes over; the times left out, with the reason.
    fn bridge_jobs(
        &self,
        s: &Switch,
        f: &Funnel,
        tube: &Tube,
        allowed: &[RegionId],
        sibling: Option<&Funnel>,
    ) -> JobsOf {
        let target = s.target();
        let Some(goal) = self.goal_contract(&target) else {
            return (
                Vec::new(),
                Vec::new(),
                Vec::new(),
                vec![(
                    0.0,
                    format!("no contract for the arrival of {target:?} yet"),
                )],
            );
        };
        let dt = f.trajectory.dt;
        let step = ((self.bridge_spacing / dt).round() as usize).max(1);
        let set = self.map.allowed(&self.to_map_set(allowed));
        let here = self.map.allowed(&self.to_map_set(&[s.from.region]));
        let end = f.trajectory.len().min(tube.valid_until);
        let mut jobs = Vec::new();
        let mut takeovers = Vec::new();
        let mut missing = Vec::new();
        let mut checked = Vec::new();
        let mut i = step;
        while i < end && jobs.len() + takeovers.len() < self.max_bridges {
            let slice = tube.slice(f, i).expect("index below valid_until");
            let e = slice.xy_projection();
            if !e.as_ref().is_some_and(|e| here.contains_ellipse(e)) {
                // Definition 4.2 asks for switches while the robot is in r_j only; past r_j
                // the switch waits for the completion.
            } else if let Some(g) = sibling.filter(|g| {
                // Checked by Monte Carlo like every funnel: samples of the slice entered
                // where the executor would enter them (remembered with the contracts).
                if !(self.takeovers && g.takeover_of(&slice, 8).is_some()) {
                    return false;
                }
                let mc = self
                    .preloaded
                    .takeovers
                    .iter()
                    .find(|a| {
                        a.switch == *s
                            && a.index == i
                            && same_contract(Some(&a.start), Some(&slice))
                            && same_contract(a.goal.as_ref(), Some(&goal))
                    })
                    .map(|a| a.mc.clone())
                    .unwrap_or_else(|| {
                        g.monte_carlo_from(
                            self.map,
                            self.builder.robot(),
                            &slice,
                            self.builder.settings().mc_samples,
                            self.builder.settings().seed ^ i as u64,
                        )
                    });
                let passed = mc.passed();
                checked.push(TakeoverAttempt {
                    switch: *s,
                    index: i,
                    start: slice.clone(),
                    goal: Some(goal.clone()),
                    mc,
                });
                passed
            }) {
                // The new transition's own funnel contains the slice: it takes over directly.
                takeovers.push((i as f64 * dt, g.clone()));
            } else if e.as_ref().is_some_and(|e| set.contains_ellipse(e)) {
                jobs.push((*s, i, slice, Some(goal.clone()), allowed.to_vec()));
            } else {
                missing.push((
                    i as f64 * dt,
                    "the reach set there is not inside the invariant of the new transition".into(),
                ));
            }
            i += step;
        }
        if end < f.trajectory.len() {
            missing.push((
                end as f64 * dt,
                "from here on the inner tube is not certified (input saturation)".into(),
            ));
        }
        (jobs, takeovers, checked, missing)
    }

    /// Builds the bridges of `jobs` (recalled when remembered with the same contracts), in
    /// parallel.
    fn build_bridges(&mut self, jobs: Vec<BridgeJob>) -> Vec<(BridgeJob, Result<Funnel, String>)> {
        let recalled: Vec<Option<Result<Funnel, String>>> = jobs
            .iter()
            .map(|(s, i, start, goal, allowed)| {
                self.preloaded
                    .bridges
                    .iter()
                    .find(|b| {
                        b.switch == *s
                            && b.index == *i
                            && b.allowed == *allowed
                            && same_contract(Some(&b.start), Some(start))
                            && same_contract(b.goal.as_ref(), goal.as_ref())
                    })
                    .map(|b| b.result.clone())
            })
            .collect();
        self.cache_hits += recalled.iter().filter(|r| r.is_some()).count();
        let total = jobs.len();
        let settled = std::sync::atomic::AtomicUsize::new(0);
        let progress = self.progress.take();
        let results: Vec<Result<Funnel, String>> = jobs
            .par_iter()
            .zip(recalled)
            .map(|((s, i, start, goal, allowed), r)| {
                let recalled = r.is_some();
                // A single funnel, not a tree: a bridge that cannot be built leaves its slot to
                // the next bridge time (or the switch waits for the completion), and trees
                // for bridges took the inspection task's bridges from 59.9 s to 82.2 s without
                // making one more switch composable.
                let r = r.unwrap_or_else(|| {
                    self.builder
                        .build_to(
                            &Start::Outlet(start.clone()),
                            goal.as_ref(),
                            self.map_index(s.to),
                            &self.to_map_set(allowed),
                        )
                        .map_err(|e| e.to_string())
                });
                if !recalled {
                    self.emit(Record::Bridge(&BridgeAttempt {
                        switch: *s,
                        index: *i,
                        start: start.clone(),
                        goal: goal.clone(),
                        allowed: allowed.clone(),
                        result: r.clone(),
                    }));
                }
                let done = settled.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                if let Some(p) = &progress {
                    p(done, total);
                }
                r
            })
            .collect();
        self.progress = progress;
        for (job, r) in jobs.iter().zip(&results) {
            self.memo.bridges.push(BridgeAttempt {
                switch: job.0,
                index: job.1,
                start: job.2.clone(),
                goal: job.3.clone(),
                allowed: job.4.clone(),
                result: r.clone(),
            });
        }
        jobs.into_iter().zip(results).collect()
    }

    /// Problem (5) for `t` from its start contract (or, initially, its whole region).
    fn solve_minimal(
        &self,
        t: &Transition,
        start: &Option<Ellipsoid>,
        goal: &Option<Ellipsoid>,
    ) -> Option<(Funnel, Vec<RegionId>)> {
        let target = self.map_index(t.action);
        // W: the abstraction's regions minus obstacles.
        let all = RegionSet::from_indices(self.to_map.iter().copied());
        let minimal = match self.start(start, t) {
            Start::Outlet(outlet) => self
                .builder
                .minimal_funnel_to(&outlet, goal.as_ref(), target, &all)
                .ok()?,
            region => {
                // No predecessor outlet (an initial state): the smallest set to start from is
                // the region itself, so take a funnel over the free workspace and its regions.
                let f = self
                    .builder
                    .build_to(&region, goal.as_ref(), target, &all)
                    .ok()?;
                let invariant: Vec<usize> = f.regions_touched(self.map).iter().collect();
                funnels::MinimalFunnel {
                    volume: f.volume_sum(),
                    invariant,
                    funnel: f,
                }
            }
        };
        let touched: Vec<RegionId> = minimal
            .invariant
            .iter()
            // Slices lie inside W; another region can only be met on W's boundary.
            .filter_map(|&m| self.abstraction_id(m))
            .collect();
        Some((minimal.funnel, touched))
    }
}

/// Keeps the items whose funnel (if any) passes `recheck` (in parallel); for each dropped one, a
/// warning "<what> is dropped: <why>".
fn keep_proved<T: Sync>(
    items: &mut Vec<T>,
    warnings: &mut Vec<String>,
    funnel: impl Fn(&T) -> Option<(&Funnel, String)> + Sync,
    recheck: &(impl Fn(&Funnel) -> Result<(), String> + Sync),
) {
    let verdicts: Vec<Option<String>> = items
        .par_iter()
        .map(|t| {
            let (f, what) = funnel(t)?;
            recheck(f).err().map(|e| format!("{what} is dropped: {e}"))
        })
        .collect();
    let mut verdicts = verdicts.into_iter();
    items.retain(|_| match verdicts.next().flatten() {
        Some(w) => {
            warnings.push(w);
            false
        }
        None => true,
    });
}
