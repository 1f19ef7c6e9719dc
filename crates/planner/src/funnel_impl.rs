//! atomCtrl with verified funnels: the [`Implementer`] of Algorithm 1 backed by the `funnels`
//! crate (nominal trajectory, TVLQR, SOS-certified funnel, Monte Carlo cross-check).
//!
//! Sequential composition (Definition 4) by contracts: every arrival (π_i, π_j) has one small
//! ellipsoid E_ij in r_j, fixed by the first funnel that needs it. Every funnel of a move
//! π_i → π_j (whatever came before π_i) ends at E_ij's center with its outlet inside E_ij, and
//! every funnel of (π_i, π_j, π_ak) starts at E_ij's center with its inlet containing E_ij, so
//! any outlet L_ij(T) lies in every successor's inlet. A self-loop (π_ak = π_j) returns into
//! E_ij: its outlet lies in its own inlet and in those of the moves that follow it. Initial
//! transitions (no π_i) share E_·j: a small ellipsoid about the first one's start pose. The
//! abstraction's regions are matched to the map's by name.

use crate::algorithm::Implementer;
use crate::walk::{RegionId, UsedTransition};
use funnels::{Funnel, FunnelBuilder, Start};
use std::collections::BTreeMap;
use workspace::RegionSet;

/// Builds funnels for the transitions of a strategy, remembering every verified one.
pub struct FunnelImplementer<'a> {
    builder: FunnelBuilder<'a>,
    map: &'a workspace::Map,
    /// Map index of each abstraction region.
    to_map: Vec<usize>,
    /// E_ij by (π_i, π_j): where funnels of the move π_i → π_j end and funnels from π_j
    /// after π_i start.
    contracts: BTreeMap<(Option<RegionId>, RegionId), funnels::Ellipsoid>,
    /// Failure messages, by transition (for the report).
    pub failures: BTreeMap<UsedTransition, String>,
    /// Whether each call ran the SOS search (false: taken from `preloaded`).
    preloaded: BTreeMap<(UsedTransition, Vec<RegionId>), Funnel>,
    /// How many funnels came from the preloaded cache.
    pub cache_hits: usize,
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
            preloaded: BTreeMap::new(),
            cache_hits: 0,
        })
    }

    /// Funnels verified in an earlier run (same map, robot and settings), by transition and
    /// invariant: they are reused instead of recomputed.
    pub fn preload(
        &mut self,
        funnels: impl IntoIterator<Item = ((UsedTransition, Vec<RegionId>), Funnel)>,
    ) {
        self.preloaded.extend(funnels);
    }

    /// The builder's fingerprint (map, robot, settings): the cache key of a funnel file.
    pub fn fingerprint(&self) -> String {
        self.builder.fingerprint()
    }

    fn start(&self, t: &UsedTransition) -> Start {
        match self.contracts.get(&(t.pred, t.region)) {
            Some(e) => Start::Outlet(e.clone()),
            None => Start::Region(self.to_map[t.region]),
        }
    }

    /// The contract the funnel of `t` must end in, when already fixed.
    fn goal(&self, t: &UsedTransition) -> Option<funnels::Ellipsoid> {
        if t.action == t.region {
            self.contracts.get(&(t.pred, t.region)).cloned()
        } else {
            self.contracts.get(&(Some(t.region), t.action)).cloned()
        }
    }

    /// Fixes the contracts a verified funnel of `t` defines (its inlet contract, its outlet).
    fn record(&mut self, t: &UsedTransition, f: &Funnel) {
        if let Some(c) = &f.inlet_contract {
            self.contracts
                .entry((t.pred, t.region))
                .or_insert_with(|| c.clone());
        }
        if t.action != t.region {
            self.contracts
                .entry((Some(t.region), t.action))
                .or_insert_with(|| f.outlet());
        }
    }

    fn to_map_set(&self, regions: &[RegionId]) -> RegionSet {
        RegionSet::from_indices(regions.iter().map(|&r| self.to_map[r]))
    }

    fn abstraction_id(&self, m: usize) -> Option<RegionId> {
        self.to_map.iter().position(|&x| x == m)
    }
}

impl Implementer for FunnelImplementer<'_> {
    type Controller = Funnel;

    fn implement(&mut self, t: &UsedTransition, allowed: &[RegionId]) -> Result<Funnel, String> {
        if let Some(f) = self.preloaded.get(&(*t, allowed.to_vec())) {
            self.cache_hits += 1;
            let f = f.clone();
            self.record(t, &f);
            return Ok(f);
        }
        let start = self.start(t);
        let goal = self.goal(t);
        match self.builder.build_to(
            &start,
            goal.as_ref(),
            self.to_map[t.action],
            &self.to_map_set(allowed),
        ) {
            Ok(f) => {
                self.record(t, &f);
                Ok(f)
            }
            Err(e) => {
                self.failures.insert(*t, e.to_string());
                Err(e.to_string())
            }
        }
    }

    fn minimal(&mut self, t: &UsedTransition) -> Option<(Funnel, Vec<RegionId>)> {
        let target = self.to_map[t.action];
        let goal = self.goal(t);
        let minimal = match self.start(t) {
            Start::Outlet(outlet) => self
                .builder
                .minimal_funnel_to(&outlet, goal.as_ref(), target)
                .ok()?,
            Start::Region(r) => {
                // No predecessor outlet (an initial state): the smallest set to start from is
                // the region itself, so take a funnel over the free workspace and its regions.
                let all = self.map.all_regions();
                let f = self
                    .builder
                    .build_to(&Start::Region(r), goal.as_ref(), target, &all)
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
            .filter_map(|&m| self.abstraction_id(m))
            .collect();
        self.record(t, &minimal.funnel);
        Some((minimal.funnel, touched))
    }
}
