//! Coverage of the start regions (issue 17): coverage funnels ([`funnels::cover`], LQR-trees)
//! grown on the funnels of the initial transitions (those of the strategy's initial states,
//! which an execution starts with) until the share `[coverage] target` of
//! mission.toml of sampled start poses — (x, y) uniform in the region's interior, at least two
//! minimum turning radii from its boundary, θ uniform — lies in a slice of one of them, or the
//! budget `max_funnels` is spent. Funnels start from one draw of 4,000 poses; the share is
//! measured on a second draw of 1,000, and the report's `coverage.start` on a third. Their
//! time counts as funnel time ([`crate::simulate::Controllers::start_coverage`]).

use crate::error::Error;
use crate::mission::Mission;
use crate::plan::Log;
use crate::simulate::Interior;
use funnels::{CoverBudget, Funnel, FunnelBuilder};
use planner::algorithm::{Outcome, Verdict};
use planner::walk::{RegionId, Transition};
use std::collections::BTreeSet;

/// Start poses drawn per start region that coverage funnels start from.
pub const GROWTH_SAMPLES: u64 = 4000;
/// Start poses drawn per start region to measure the growth's coverage on.
pub const VALIDATION_SAMPLES: u64 = 1000;
/// The first seeds of those two draws (the report's measure draws from seed 1 on).
const GROWTH_SEED: u64 = 1 << 32;
const VALIDATION_SEED: u64 = 1 << 33;

/// Grows coverage funnels on the initial transitions' funnels of an implementable `outcome`,
/// region by region, within the mission's `[coverage]` settings (module documentation).
pub fn grow_start_cover(
    mission: &Mission,
    outcome: &mut Outcome<Funnel>,
    builder: &FunnelBuilder<'_>,
    progress: Option<fn(usize, usize)>,
    log: Log<'_>,
) -> Result<(), Error> {
    let settings = mission.coverage;
    if outcome.verdict != Verdict::Implementable || settings.target <= 0.0 {
        return Ok(());
    }
    let initial = initial_transitions(outcome)?;
    let starts: BTreeSet<RegionId> = initial.iter().map(|t| t.region).collect();
    // The budget counts the coverage funnels the library has, cached ones included, so a
    // rerun reaches the same library.
    let grown: usize = outcome.controllers.values().map(|f| f.cover.len()).sum();
    let mut left = settings.max_funnels.saturating_sub(grown);
    for region in starts {
        let name = outcome.abstraction.name(region).to_string();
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
        let mut hosts: Vec<&mut Funnel> = outcome
            .controllers
            .iter_mut()
            .filter(|(t, _)| initial.contains(t) && t.region == region)
            .map(|(_, f)| f)
            .collect();
        let budget = CoverBudget {
            fraction: settings.target,
            max_funnels: left,
            max_attempts: 2 * left,
        };
        let bar = progress
            .as_ref()
            .map(|p| p as &(dyn Fn(usize, usize) + Sync));
        let growth = builder.grow_cover(&mut hosts, &samples, &validation, &budget, bar);
        outcome.funnel_time += std::time::Duration::from_secs_f64(growth.seconds);
        left -= growth.added;
        log(&format!(
            "coverage of {name}: {} coverage funnels ({} states tried, {} SDPs) in {:.1} s; sampled start poses covered {:.1} % → {:.1} %",
            growth.added,
            growth.attempts,
            growth.sdps,
            growth.seconds,
            100.0 * growth.covered_before as f64 / growth.samples.max(1) as f64,
            100.0 * growth.covered as f64 / growth.samples.max(1) as f64,
        ));
        if let Some(why) = &growth.last_failure {
            log(&format!(
                "  the last state without a coverage funnel: {why}"
            ));
        }
    }
    Ok(())
}

/// The transitions an execution starts with: those of the strategy's initial states (the
/// region and the active controller's target, no predecessor).
fn initial_transitions(outcome: &Outcome<Funnel>) -> Result<BTreeSet<Transition>, Error> {
    let Some(strategy) = &outcome.strategy else {
        return Ok(BTreeSet::new());
    };
    let layout = abstraction::Layout::of(&outcome.spec, outcome.abstraction.regions())
        .map_err(Error::Internal)?;
    Ok(strategy
        .initial
        .iter()
        .filter_map(|&n| {
            let state = &strategy.nodes[n].state;
            Some(Transition {
                pred: None,
                region: layout.region_of(state)?,
                action: layout.action_of(state)?,
            })
        })
        .collect())
}
