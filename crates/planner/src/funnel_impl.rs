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
//! Funnel trees (LQR-trees, `funnels::tree`): when a transition's single funnel
//! fails only because no entry window covers its start contract, the contract is split into
//! parts that cover it, each with its own funnel ending in the same goal contract; the tree is
//! one controller (`Funnel::branches`), remembered like any funnel. [`tree_counts`] gives
//! the report's figures.

use crate::algorithm::Implementer;
use crate::walk::{RegionId, Transition};
use funnels::{Ellipsoid, Funnel, FunnelBuilder, FunnelJob, RegionIdx, Start};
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

/// Remembered results: what [`FunnelImplementer::preload`] takes and
/// [`FunnelImplementer::memo`] gives.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Memo {
    /// Funnels and failures.
    pub attempts: Vec<Attempt>,
    /// Problems (5).
    pub minimal: Vec<MinimalAttempt>,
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
    /// recomputed when needed), with a warning naming it in the returned list.
    pub fn preload(&mut self, mut memo: Memo) -> Vec<String> {
        memo.dedup();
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
        self.preloaded.attempts.extend(memo.attempts);
        self.preloaded.minimal.extend(memo.minimal);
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
    /// the attempts and problems (5) that built those funnels take them over with their
    /// coverage, and each is recorded again, so that a later run recalls the funnel with its
    /// coverage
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
        // Problem (5)'s funnels that implement a transition (repairs, relaxed invariants).
        let mut changed = Vec::new();
        for m in &mut self.memo.minimal {
            let (Some(own), Some((f, _))) = (library.get(&m.transition), &mut m.result) else {
                continue;
            };
            if own.cover.len() > f.cover.len() && own.same_funnel(f) {
                *f = own.clone();
                changed.push(m.clone());
            }
        }
        for m in &changed {
            self.emit(Record::Minimal(m));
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

    /// The contract the funnels of `t` start from, once fixed (None: anywhere in its region).
    pub fn start_contract(&self, t: &Transition) -> Option<Ellipsoid> {
        self.contracts.get(&crate::library::start_key(t)).cloned()
    }

    fn goal_contract(&self, t: &Transition) -> Option<Ellipsoid> {
        self.contracts.get(&crate::library::goal_key(t)).cloned()
    }

    fn start(&self, contract: &Option<Ellipsoid>, t: &Transition) -> Start {
        match contract {
            Some(e) => Start::Outlet(e.clone()),
            None => Start::Region(self.map_index(t.region)),
        }
    }

    /// The contracts that implementing `t` now would fix.
    fn would_fix(&self, t: &Transition) -> Vec<ContractKey> {
        let mut keys = vec![crate::library::start_key(t)];
        if t.action != t.region {
            keys.push(crate::library::goal_key(t));
        }
        keys.retain(|k| !self.contracts.contains_key(k));
        keys
    }

    /// Fixes the contracts a verified funnel of `t` defines (its inlet contract, its outlet).
    fn record(&mut self, t: &Transition, f: &Funnel) {
        if let Some(c) = f.start_contract() {
            self.contracts
                .entry(crate::library::start_key(t))
                .or_insert_with(|| c.clone());
        }
        if t.action != t.region {
            self.contracts
                .entry(crate::library::goal_key(t))
                .or_insert_with(|| f.outlet());
        }
    }

    /// The map index of abstraction region `r`.
    fn map_index(&self, r: RegionId) -> RegionIdx {
        self.to_map[r.index()]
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

    fn minimal(&mut self, t: &Transition) -> Option<(Funnel, Vec<RegionId>)> {
        let (start, goal) = (self.start_contract(t), self.goal_contract(t));
        // As for attempts: the one with the most coverage funnels, among equals the first.
        let remembered = self
            .preloaded
            .minimal
            .iter()
            .rev()
            .filter(|m| {
                m.transition == *t
                    && same_contract(m.start.as_ref(), start.as_ref())
                    && same_contract(m.goal.as_ref(), goal.as_ref())
            })
            .max_by_key(|m| m.result.as_ref().map_or(0, |(f, _)| f.cover.len()));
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

impl FunnelImplementer<'_> {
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

impl Memo {
    /// Drops the entries a recall never picks (so they are not re-validated for nothing): of
    /// the entries for the same transition, invariant and contracts — the same funnel read
    /// from `funnels.json` and from the shared journal, or recorded again with coverage funnels
    /// — only the one with the most coverage funnels is kept, among equals the first.
    pub fn dedup(&mut self) {
        let cover = |f: Option<&Funnel>| f.map_or(0, |f| f.cover.len());
        keep_best(
            &mut self.attempts,
            |a, b| {
                a.transition == b.transition
                    && a.allowed == b.allowed
                    && same_contract(a.start.as_ref(), b.start.as_ref())
                    && same_contract(a.goal.as_ref(), b.goal.as_ref())
            },
            |a| cover(a.result.as_ref().ok()),
        );
        keep_best(
            &mut self.minimal,
            |a, b| {
                a.transition == b.transition
                    && same_contract(a.start.as_ref(), b.start.as_ref())
                    && same_contract(a.goal.as_ref(), b.goal.as_ref())
            },
            |m| cover(m.result.as_ref().map(|(f, _)| f)),
        );
    }
}

/// Keeps, of each class of `same` items, the first with the highest `score`, in order.
fn keep_best<T>(items: &mut Vec<T>, same: impl Fn(&T, &T) -> bool, score: impl Fn(&T) -> usize) {
    let best: Vec<bool> = (0..items.len())
        .map(|i| {
            let (x, sx) = (&items[i], score(&items[i]));
            items
                .iter()
                .enumerate()
                .all(|(j, y)| j == i || !same(x, y) || score(y) < sx || (score(y) == sx && j > i))
        })
        .collect();
    let mut best = best.into_iter();
    items.retain(|_| best.next().unwrap_or(false));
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

#[cfg(test)]
mod tests {
    use super::keep_best;

    /// Of each class (same tens digit), the first with the highest score (the units digit)
    /// stays, in order.
    #[test]
    fn keep_best_keeps_the_first_best_of_each_class() {
        let mut items = vec![12, 35, 17, 31, 17, 40, 35];
        keep_best(&mut items, |a, b| a / 10 == b / 10, |a| a % 10);
        assert_eq!(items, vec![35, 17, 40]);
    }
}
