//! Re-checking the controller library of a `dynabs run` output folder without trusting
//! anything in it: the strategy against the adapted spec (the independent checker), a funnel
//! for every transition the strategy uses, every funnel's proof and Monte Carlo figures, the
//! composition of consecutive funnels (`planner::library`).

use crate::error::Error;
use crate::funnel_file::load_library;
use gr1::spec::InitSemantics;
use gr1::strategy::Strategy;
use planner::walk::{used_transitions, RegionId, Transition};
use std::collections::BTreeMap;
use std::path::Path;

/// Re-checks the controller library in `out` (an output folder of `dynabs run`) without
/// trusting anything in it.
pub fn verify(out: &Path) -> Result<Verification, Error> {
    if !out.is_dir() {
        return Err(Error::BadInput(format!(
            "{}: not an output folder of `dynabs run` ({})",
            out.display(),
            files::check(out)
                .err()
                .map_or("not a folder".into(), |e| e.to_string())
        )));
    }
    // Wait for a run that is writing this folder: never read half of one run and half of another.
    let _lock = crate::output::OutDir::open(out, &[], &[])?;
    let lib = load_library(&out.join("funnels.json")).map_err(Error::BadInput)?;
    let m = &lib.mission;
    let file = out.join("funnels.json").display().to_string();
    let map = workspace::Map::from_toml_str(&m.map, &file)
        .map_err(|e| Error::BadInput(format!("{file}: the stored map: {e}")))?;
    let id = |name: &str| m.regions.iter().position(|r| r == name).map(RegionId::new);
    let mut failures = Vec::new();
    let mut library: BTreeMap<Transition, funnels::Funnel> = BTreeMap::new();
    for ((pred, region, action), f) in &lib.funnels {
        let t = (
            pred.as_deref().map(|p| id(p).ok_or(p)).transpose(),
            id(region).ok_or(region.as_str()),
            id(action).ok_or(action.as_str()),
        );
        match t {
            (Ok(pred), Ok(region), Ok(action)) => {
                library.insert(
                    Transition {
                        pred,
                        region,
                        action,
                    },
                    f.clone(),
                );
            }
            _ => failures.push(format!(
                "transition ({}, {region}, {action}): names a region the abstraction does not have",
                pred.as_deref().unwrap_or("·")
            )),
        }
    }
    let name = |r: RegionId| m.regions.get(r.index()).map_or("?", |s| s.as_str());
    let describe = |t: &Transition| t.named(name);
    let builder = funnels::FunnelBuilder::new(&map, &m.robot, funnels::Settings::default());
    for f in planner::library::check_library(&builder, &library) {
        failures.push(format!("funnel {}: {}", describe(&f.transition), f.reason));
    }
    let strategy_lines = check_strategy(out, m, &library, &describe)?;
    failures.extend(strategy_lines);
    let intervals: usize = library
        .values()
        .flat_map(|f| f.members())
        .map(|f| f.certificates.len())
        .sum();
    let cover: usize = library.values().map(|f| f.cover.len()).sum();
    let summary = format!(
        "{} funnels and {cover} coverage funnels with their joins ({intervals} knot intervals proved in continuous time), robust to ‖w_xy‖ ≤ {} m/s, |w_ω| ≤ {} rad/s; strategy checked; every used transition has a funnel; composition holds",
        library.len(),
        m.robot.disturbance.velocity,
        m.robot.disturbance.turn_rate
    );
    Ok(Verification { failures, summary })
}

/// What `verify` found.
pub struct Verification {
    /// One line per failure, naming the transition (or the strategy) and what failed.
    pub failures: Vec<String>,
    /// What holds when there is no failure.
    pub summary: String,
}

/// The strategy against the adapted spec, and a library funnel for each transition it uses.
fn check_strategy(
    out: &Path,
    m: &crate::funnel_file::StoredMission,
    library: &BTreeMap<Transition, funnels::Funnel>,
    describe: &dyn Fn(&Transition) -> String,
) -> Result<Vec<String>, Error> {
    let spec = gr1::parse::parse_file(&out.join("abstraction.slugsin"))?;
    let path = out.join("strategy.json");
    let text = crate::error::read_text(&path)?;
    let strategy = Strategy::from_json(&text)
        .map_err(|e| Error::BadInput(format!("{}: {e}", path.display())))?;
    let semantics = match m.init.as_str() {
        "robotics" => InitSemantics::Robotics,
        _ => InitSemantics::Default,
    };
    let mut lines = Vec::new();
    if let Err(e) = gr1::check::check(&spec, &strategy, semantics) {
        lines.push(format!("strategy: {e}"));
        return Ok(lines);
    }
    let layout = match abstraction::Layout::of(&spec, &m.regions) {
        Ok(layout) => layout,
        Err(e) => {
            lines.push(format!("strategy: {e}"));
            return Ok(lines);
        }
    };
    match used_transitions(&strategy, &layout) {
        Err(e) => lines.push(format!("strategy: {e}")),
        Ok(used) => lines.extend(
            used.iter()
                .filter(|t| !library.contains_key(t))
                .map(|t| format!("transition {}: no funnel in the library", describe(t))),
        ),
    }
    Ok(lines)
}
