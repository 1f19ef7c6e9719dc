//! Re-checking a controller library without trusting anything in it (`dynabs verify`): every
//! funnel's proof from its own numbers ([`funnels::Funnel::prove`]), its Monte Carlo figures
//! against a fresh run of the same deterministic check, and the sequential composition of
//! consecutive funnels (Definition 4.1: the outlet of every funnel of π_i → π_j lies in the start
//! contract of every funnel that leaves π_j after π_i, whose entry window covers it).

use crate::walk::{RegionId, Transition};
use funnels::{Funnel, FunnelBuilder};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// One failure: the transition and what failed.
#[derive(Debug, Clone, PartialEq)]
pub struct LibraryFailure {
    /// The transition whose funnel failed.
    pub transition: Transition,
    /// What failed.
    pub reason: String,
}

/// Where the funnels of `t` end: the start contract of their successors, keyed by the arrival
/// (π_i, π_j) (a stay returns into its own start contract).
pub fn goal_key(t: &Transition) -> (Option<RegionId>, RegionId) {
    if t.is_stay() {
        (t.pred, t.region)
    } else {
        (Some(t.region), t.action)
    }
}

/// Where the funnels of `t` start.
pub fn start_key(t: &Transition) -> (Option<RegionId>, RegionId) {
    (t.pred, t.region)
}

/// Re-checks every funnel of `library` on the builder's map for its robot (the Monte Carlo
/// check with its settings' sample count and seed, which must reproduce the stored figures
/// exactly) and the composition of consecutive funnels. Empty when everything holds.
pub fn check_library(
    builder: &FunnelBuilder<'_>,
    library: &BTreeMap<Transition, Funnel>,
) -> Vec<LibraryFailure> {
    let entries: Vec<(&Transition, &Funnel)> = library.iter().collect();
    let mut failures: Vec<LibraryFailure> = entries
        .par_iter()
        .filter_map(|(t, f)| {
            check_funnel(builder, f).err().map(|reason| LibraryFailure {
                transition: **t,
                reason,
            })
        })
        .collect();
    for (t1, f1) in &entries {
        for (t2, f2) in &entries {
            if goal_key(t1) != start_key(t2) {
                continue;
            }
            let Some(contract) = f2.start_contract() else {
                continue;
            };
            if let Some(b) = f1
                .tree()
                .position(|b| !contract.contains_ellipsoid(&b.outlet()))
            {
                failures.push(LibraryFailure {
                    transition: **t1,
                    reason: format!(
                        "{}the outlet is not inside the start contract of the funnel of its successor ({:?}, {}, {})",
                        if b > 0 { format!("branch {b}: ") } else { String::new() },
                        t2.pred,
                        t2.region,
                        t2.action
                    ),
                });
            }
        }
    }
    failures
}

/// The proof and the Monte Carlo figures of one funnel (its tree branches and its coverage
/// funnels, [`funnels::cover`]).
pub fn check_funnel(builder: &FunnelBuilder<'_>, f: &Funnel) -> Result<(), String> {
    let (map, robot, settings) = (builder.map(), builder.robot(), builder.settings());
    f.prove(map, robot)?;
    if !builder.tree_covers(f) {
        return Err("the branches' start contracts do not cover the tree's start contract".into());
    }
    let members: Vec<&Funnel> = f.members().collect();
    members
        .par_iter()
        .enumerate()
        .try_for_each(|(b, member)| {
            let mc = member.monte_carlo(map, robot, settings.mc_samples, settings.seed, 1.0);
            if !mc.passed() {
                return Err(f.member_error(b, format!("the Monte Carlo check fails: {mc:?}")));
            }
            if mc != member.mc {
                return Err(f.member_error(b, format!(
                    "the stored Monte Carlo figures ({} samples, {} escapes, max V/ρ {}) are not this check's ({} samples, {} escapes, max V/ρ {})",
                    member.mc.samples, member.mc.escapes, member.mc.max_level, mc.samples, mc.escapes, mc.max_level
                )));
            }
            Ok(())
        })
}
