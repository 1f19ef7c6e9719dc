//! What a run says about itself: report.json and the summary printed at the end.

use crate::mission::Mission;
use funnels::Funnel;
use planner::algorithm::{Outcome, Verdict};
use planner::funnel_impl::FunnelImplementer;
use planner::walk::{RegionId, Transition};
use serde_json::json;
use std::fmt::Write as _;
use std::path::Path;

/// The sampled coverage of a run for report.json (`coverage`; sampled, not proved).
#[derive(Clone, Copy)]
pub struct CoverageMeasures<'c> {
    /// `coverage.start` (None: not implementable, or a start region with no interior).
    pub start: Option<&'c crate::simulate::Coverage>,
    /// `coverage.switches`.
    pub switches: &'c SwitchMeasures,
    /// The mission's coverage target: a switch of the strategy below it is deferred by the
    /// executor.
    pub target: f64,
}

/// The mid-flight switches of a run, measured for report.json (sampled, not proved).
pub struct SwitchMeasures {
    /// Those of the final strategy, on the draw their composition was decided on
    /// ([`crate::compose`]).
    pub allowed: Vec<crate::cover::SwitchCoverage>,
    /// Those that failed reactive composition and now wait for the completion (the
    /// abstraction's waits), on a draw of their own.
    pub waiting: Vec<crate::cover::SwitchCoverage>,
}

impl SwitchMeasures {
    /// The switches of `outcome`, measured on the final library.
    pub fn of(mission: &Mission, outcome: &Outcome<Funnel>) -> SwitchMeasures {
        use crate::compose::{MEASURE_SAMPLES, MEASURE_SEED};
        let measure = |switches: &[planner::walk::Switch]| {
            crate::cover::switch_coverage(
                mission,
                &outcome.controllers,
                switches,
                MEASURE_SAMPLES,
                MEASURE_SEED,
            )
        };
        let waiting: Vec<planner::walk::Switch> = outcome
            .abstraction
            .waits()
            .map(|(from, to)| planner::walk::Switch { from, to })
            .collect();
        SwitchMeasures {
            allowed: measure(&outcome.switches),
            waiting: measure(&waiting),
        }
    }
}

/// report.json: the verdict, the iterations of Algorithm 1, every funnel with this run's proof
/// and Monte Carlo figures, failures, reactive composition, the simulation and the times.
pub fn report_json(
    outcome: &Outcome<Funnel>,
    implementer: &FunnelImplementer<'_>,
    robot: &funnels::Unicycle,
    run: Option<&sim::run::Run>,
    why: Option<&crate::explain::Unrealizability>,
    coverage: &CoverageMeasures<'_>,
    total: f64,
) -> serde_json::Value {
    let CoverageMeasures {
        start: coverage,
        switches,
        target,
    } = *coverage;
    let abs = &outcome.abstraction;
    let name = |r: RegionId| abs.name(r).to_string();
    let triple = |t: &Transition| json!({ "pred": t.pred.map(name), "region": name(t.region), "action": name(t.action) });
    // Funnel trees (funnels::tree): a single funnel has no branches.
    let tree_branches = |f: &Funnel| f.tree().count() * usize::from(!f.branches.is_empty());
    // Coverage funnels grown on the initial transitions of region r (funnels::cover).
    let cover_funnels = |r: RegionId| -> usize {
        let initial = outcome.controllers.iter();
        initial
            .filter(|(t, _)| t.pred.is_none() && t.region == r)
            .map(|(_, f)| f.cover.len())
            .sum()
    };
    let (trees, branches) = planner::funnel_impl::tree_counts(outcome.controllers.values());
    let trees_json = json!({ "transitions": trees, "branches": branches });
    // A switch of the strategy not covered to the target (none is with a target of 0, and
    // one with no state sampled is not measured) is out of a stay or needed by the
    // specification, and deferred by the executor where it is uncovered
    // (crate::cover::DEFERRED_*); one that failed composition otherwise waits for the
    // completion (crate::cover::WAITS).
    let switch_json = |c: &crate::cover::SwitchCoverage, waits: bool| {
        let below = c.fraction.is_none_or(|f| f < target);
        let handled = match (waits, target <= 0.0, below, c.switch.from.is_stay()) {
            (true, ..) => Some(crate::cover::WAITS),
            (false, true, ..) => Some(crate::cover::DEFERRED),
            (false, false, true, true) => Some(crate::cover::DEFERRED_STAY),
            (false, false, true, false) => Some(crate::cover::DEFERRED_REQUIRED),
            (false, false, false, _) => None,
        };
        json!({
            "from": triple(&c.switch.from),
            "to": name(c.switch.to),
            "region": name(c.switch.from.region),
            "fraction": c.fraction,
            "samples": c.samples,
            "handled_by": handled,
        })
    };
    let switch_ref =
        |s: &planner::walk::Switch| json!({ "from": triple(&s.from), "to": name(s.to) });
    let switches_json: Vec<serde_json::Value> =
        (switches.allowed.iter().map(|c| switch_json(c, false)))
            .chain(switches.waiting.iter().map(|c| switch_json(c, true)))
            .collect();
    json!({
        "robot": {
            "v": robot.v,
            "omega_max": robot.omega_max,
            "speed_feedback": robot.speed_feedback,
            "disturbance": { "velocity": robot.disturbance.velocity, "turn_rate": robot.disturbance.turn_rate },
        },
        "realizable": outcome.verdict != Verdict::Unrealizable,
        "implementable": outcome.verdict == Verdict::Implementable,
        "realizability_calls": outcome.realizability_calls,
        "memory_propositions": abs.memories().iter().map(|m| m.name.clone()).collect::<Vec<_>>(),
        "iterations": outcome.iterations.iter().map(|it| json!({
            "p_fail": it.p_fail.iter().map(triple).collect::<Vec<_>>(),
            "adaptations": it.adaptations.iter().map(|a| a.to_string()).collect::<Vec<_>>(),
            "repaired": it.repaired.iter().map(triple).collect::<Vec<_>>(),
            "mid_flight_switches": it.switches,
            "p_compose": it.p_compose.iter().map(switch_ref).collect::<Vec<_>>(),
            "required_switches": it.required.iter().map(switch_ref).collect::<Vec<_>>(),
            "synthesis_time_s": it.synthesis_time.as_secs_f64(),
            "funnels_computed": it.funnels_computed,
            "funnels_reused": it.funnels_reused,
            "strategy_states": it.strategy_states,
            "memory_propositions": it.memory_propositions,
        })).collect::<Vec<_>>(),
        "funnels": outcome.controllers.iter().map(|(t, f)| json!({
            "transition": triple(t),
            // Built (proved by construction) or re-proved in this run; this run's Monte Carlo.
            "verified": f.mc.passed(),
            "proof": "continuous",
            "proof_intervals": f.members().map(|b| b.certificates.len()).sum::<usize>(),
            "sdp_count": f.sdp_count,
            "mc_samples": f.mc.samples,
            "mc_escapes": f.mc.escapes,
            "inlet_volume": f.inlet_volume(),
            "duration_s": f.trajectory.duration(),
            "tree_branches": tree_branches(f),
            "coverage_funnels": f.cover.len(),
        })).collect::<Vec<_>>(),
        "funnel_trees": trees_json,
        // Sampled, not proved: the share of start poses in the initial funnels' inlets (their
        // members' slices, coverage funnels included), and of each mid-flight switch's states
        // in the new transition's inlets.
        "coverage": {
            "start": coverage.map(|c| json!({ name(c.region): { "fraction": c.fraction, "samples": c.samples, "coverage_funnels": cover_funnels(c.region) } })),
            "switches": switches_json,
        },
        "failures": implementer.failures.iter().map(|(t, why)| json!({ "transition": triple(t), "reason": why })).collect::<Vec<_>>(),
        "funnels_from_cache": implementer.cache_hits,
        "unrealizable": why.map(|w| json!({
            "after_iteration": w.after_iteration,
            "adaptations": w.adaptations,
            "counterstrategy_states": w.counter.as_ref().map(|c| c.nodes.len()),
            "first_moves": w.first_moves,
        })),
        "simulation": run.map(|r| json!({
            "seconds": r.samples.last().map_or(0.0, |s| s.t),
            "visits": r.visits.iter().map(|&v| name(v)).collect::<Vec<_>>(),
            "violations": r.violations.iter().map(|v| format!("{:.2} s {:?}: {}", v.t, v.kind, v.message)).collect::<Vec<_>>(),
            "mid_flight_switches": r.switches,
            "deferred_switches": r.deferred,
            "sensed_completions": r.sensed,
        })),
        "time_s": {
            "total": total,
            "synthesis": outcome.synthesis_time.as_secs_f64(),
            "funnels": outcome.funnel_time.as_secs_f64(),
        },
    })
}

/// The summary `dynabs run` prints: verdict, why it is unrealizable, the iterations, the
/// funnels, the simulation, the times and the outputs.
pub fn summary(
    mission: &Mission,
    outcome: &Outcome<Funnel>,
    run: Option<&sim::run::Run>,
    why: Option<&crate::explain::Unrealizability>,
    out: &Path,
    total: f64,
) -> String {
    let mut text = String::new();
    write_summary(&mut text, mission, outcome, run, why, out, total).expect("writing to a String");
    text
}

fn write_summary(
    w: &mut String,
    mission: &Mission,
    outcome: &Outcome<Funnel>,
    run: Option<&sim::run::Run>,
    why: Option<&crate::explain::Unrealizability>,
    out: &Path,
    total: f64,
) -> std::fmt::Result {
    writeln!(w, "mission {}: {:?}", mission.name, outcome.verdict)?;
    if let Some(u) = why {
        match u.after_iteration {
            Some(i) => writeln!(
                w,
                "unrealizable after the adaptations of iteration {i}:\n  {}",
                u.adaptations.join("\n  ")
            )?,
            None => writeln!(w, "the original specification is unrealizable")?,
        }
        match &u.counter {
            Some(c) if c.nodes.is_empty() => writeln!(
                w,
                "the environment wins at once: no initial state of the robot is winning"
            )?,
            Some(c) => writeln!(
                w,
                "the environment wins ({} counter-strategy states, checked), e.g.:\n  {}",
                c.nodes.len(),
                u.first_moves.join("\n  → ")
            )?,
            None => writeln!(w, "(the counter-strategy is too large to extract)")?,
        }
    }
    writeln!(w, "realizability calls: {}", outcome.realizability_calls)?;
    writeln!(w, "\n  memory propositions | synthesis time (s)")?;
    for it in &outcome.iterations {
        writeln!(
            w,
            "  {:>19} | {:.3}",
            it.memory_propositions,
            it.synthesis_time.as_secs_f64()
        )?;
    }
    let escapes: usize = outcome
        .controllers
        .values()
        .flat_map(|f| f.tree())
        .map(|f| f.mc.escapes)
        .sum();
    writeln!(
        w,
        "\nfunnels: {} verified, {} Monte Carlo escapes",
        outcome.controllers.len(),
        escapes
    )?;
    let (trees, branches) = planner::funnel_impl::tree_counts(outcome.controllers.values());
    if trees > 0 {
        writeln!(w, "funnel trees: {trees} transitions ({branches} branches)")?;
    }
    if let Some(r) = run {
        writeln!(
            w,
            "simulation: {:.0} s, {} regions visited, {} monitor violations",
            r.samples.last().map_or(0.0, |s| s.t),
            r.visits.len(),
            r.violations.len()
        )?;
    }
    writeln!(
        w,
        "time: {total:.1} s in all, of which Algorithm 1 {:.1} s ({:.1} s synthesis, {:.1} s funnels and coverage)",
        outcome.synthesis_time.as_secs_f64() + outcome.funnel_time.as_secs_f64(),
        outcome.synthesis_time.as_secs_f64(),
        outcome.funnel_time.as_secs_f64()
    )?;
    let mut files = vec![
        "report.json",
        "funnels.json",
        "abstraction.slugsin",
        "map.svg",
        "funnels.svg",
    ];
    if outcome.strategy.is_some() {
        files.extend(["strategy.json", "strategy.dot"]);
    }
    if why.is_some_and(|u| u.counter.is_some()) {
        files.push("counterstrategy.json");
    }
    if run.is_some() {
        files.push("run.svg");
    }
    writeln!(w, "outputs in {}: {}", out.display(), files.join(" "))?;
    Ok(())
}
