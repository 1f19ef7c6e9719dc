//! The pictures of a run: the map, the funnels over it (the paper's Fig. 5) and the simulated
//! execution (Fig. 6).

use crate::error::Error;
use crate::mission::Mission;
use crate::output::OutDir;
use funnels::Funnel;
use planner::algorithm::Outcome;
use planner::funnel_impl::FunnelImplementer;
use viz::svg::{Canvas, Style};

/// Writes map.svg and funnels.svg (every funnel's slices, adapted invariants shaded, the
/// start contracts of failed transitions) into `out`.
pub fn write_pictures(
    mission: &Mission,
    outcome: &Outcome<Funnel>,
    implementer: &FunnelImplementer<'_>,
    out: &OutDir,
) -> Result<(), Error> {
    let map = &mission.map;
    let mut canvas = Canvas::new(map, 800.0);
    canvas.map(map);
    out.write("map.svg", canvas.finish().as_bytes())?;
    // funnels.svg: every funnel's slices; adapted invariants highlighted (the paper's Fig. 5).
    let abs = &outcome.abstraction;
    let mut canvas = Canvas::new(map, 800.0);
    canvas.map(map);
    for (_, set) in abs.conditioned_invariants() {
        for &r in set.iter() {
            if let Some(m) = map.region_index(abs.name(r)) {
                canvas.polygon(&map.regions()[m].polygon, &Style::filled("#fdae6b", 0.35));
            }
        }
    }
    for (t, f) in &outcome.controllers {
        let adapted = abs
            .conditioned_invariant(t.pred, t.region, t.action)
            .is_some();
        let colour = if adapted { "#d62728" } else { "#2171b5" };
        // A funnel tree: every branch.
        for branch in f.tree() {
            draw_funnel(&mut canvas, branch, colour);
        }
    }
    // Where the failed transitions had to start (their start contracts), in red.
    for t in implementer.failures.keys() {
        if let Some(e) = implementer
            .start_contract(t)
            .and_then(|c| c.xy_projection())
        {
            canvas.ellipse(e.center(), e.matrix(), &Style::filled("#d62728", 0.8));
            let c = e.center();
            canvas.text(
                [c[0] + 0.1, c[1] + 0.1],
                &format!("✗ {}", abs.name(t.action)),
                9.0,
                "#d62728",
            );
        }
    }
    canvas.caption(
        0,
        &format!(
            "{} funnels (red: adapted invariant); adapted invariants shaded; ✗: start of a failed transition, by its target",
            outcome.controllers.len()
        ),
    );
    out.write("funnels.svg", canvas.finish().as_bytes())?;
    Ok(())
}

/// A funnel over the map: a dozen slices' xy-projections and the nominal path.
pub fn draw_funnel(canvas: &mut Canvas, f: &Funnel, colour: &str) {
    let step = (f.trajectory.len() / 12).max(1);
    for i in (0..=f.trajectory.len()).step_by(step) {
        if let Some(e) = f.slice_at(i).xy_projection() {
            canvas.ellipse(e.center(), e.matrix(), &Style::filled(colour, 0.12));
        }
    }
    // About 200 points per path (the grid has one every 10 ms), and always the end.
    let states = &f.trajectory.states;
    let every = (states.len() / 200).max(1);
    let path: Vec<[f64; 2]> = states
        .iter()
        .step_by(every)
        .chain(states.last())
        .map(|s| [s[0], s[1]])
        .collect();
    canvas.polyline(&path, &Style::stroke(colour, 1.2));
}

/// run.svg: the simulated execution, red while some sensor is true (the paper's Fig. 6).
pub fn run_svg(mission: &Mission, run: &sim::run::Run) -> String {
    let map = &mission.map;
    let mut canvas = Canvas::new(map, 800.0);
    canvas.map(map);
    let mut segment: Vec<[f64; 2]> = Vec::new();
    let mut alarmed = false;
    for s in &run.samples {
        let now = s.sensors.iter().any(|&b| b);
        if now != alarmed && !segment.is_empty() {
            let colour = if alarmed { "#d62728" } else { "#08519c" };
            segment.push([s.x[0], s.x[1]]);
            canvas.polyline(&segment, &Style::stroke(colour, 2.0));
            segment = vec![[s.x[0], s.x[1]]];
        }
        alarmed = now;
        segment.push([s.x[0], s.x[1]]);
    }
    if segment.len() > 1 {
        canvas.polyline(
            &segment,
            &Style::stroke(if alarmed { "#d62728" } else { "#08519c" }, 2.0),
        );
    }
    if let Some(s) = run.samples.first() {
        canvas.dot([s.x[0], s.x[1]], 4.0, "#000");
    }
    canvas.caption(
        0,
        &format!(
            "simulated {:.0} s; red: a sensor is true; {} monitor violations",
            run.samples.last().map_or(0.0, |s| s.t),
            run.violations.len()
        ),
    );
    canvas.finish()
}
