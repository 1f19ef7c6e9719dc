//! atomCtrl with verified funnels: the [`Implementer`] of Algorithm 1 backed by the `funnels`
//! crate (nominal trajectory, TVLQR, SOS-certified funnel, Monte Carlo cross-check).
//!
//! The funnel of (π_i, π_j, π_ak) starts from the outlet L_ij(T) of a funnel already built for
//! the move π_i → π_j (sequential composition, Definition 4); transitions out of initial states
//! start anywhere in r_j. The abstraction's regions are matched to the map's by name.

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
    /// Every verified funnel, by transition (the latest one wins).
    built: BTreeMap<UsedTransition, Funnel>,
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
            built: BTreeMap::new(),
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
        let from_pred = t.pred.and_then(|i| {
            self.built
                .iter()
                .find(|(k, _)| k.region == i && k.action == t.region)
                .map(|(_, f)| Start::Outlet(f.outlet()))
        });
        from_pred.unwrap_or(Start::Region(self.to_map[t.region]))
    }

    fn to_map_set(&self, regions: &[RegionId]) -> RegionSet {
        RegionSet::from_indices(regions.iter().map(|&r| self.to_map[r]))
    }

    fn from_map(&self, m: usize) -> Option<RegionId> {
        self.to_map.iter().position(|&x| x == m)
    }
}

impl Implementer for FunnelImplementer<'_> {
    type Controller = Funnel;

    fn implement(&mut self, t: &UsedTransition, allowed: &[RegionId]) -> Result<Funnel, String> {
        if let Some(f) = self.preloaded.get(&(*t, allowed.to_vec())) {
            self.cache_hits += 1;
            self.built.insert(*t, f.clone());
            return Ok(f.clone());
        }
        let start = self.start(t);
        match self
            .builder
            .build(&start, self.to_map[t.action], &self.to_map_set(allowed))
        {
            Ok(f) => {
                self.built.insert(*t, f.clone());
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
        let minimal = match self.start(t) {
            Start::Outlet(outlet) => self.builder.minimal_funnel(&outlet, target).ok()?,
            Start::Region(r) => {
                // No predecessor outlet (an initial state): the smallest set to start from is
                // the region itself, so take a funnel over the free workspace and its regions.
                let all = self.map.all_regions();
                let f = self.builder.build(&Start::Region(r), target, &all).ok()?;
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
            .filter_map(|&m| self.from_map(m))
            .collect();
        self.built.insert(*t, minimal.funnel.clone());
        Some((minimal.funnel, touched))
    }
}
