//! `dynabs verify OUT_DIR`: re-checks the controller library of a `dynabs run` without
//! trusting anything in it — the strategy against the adapted spec (the independent checker),
//! a funnel for every transition the strategy uses, every funnel's proof and Monte Carlo
//! figures, the composition of consecutive funnels (`planner::library`). Exit code 0 when
//! everything holds, 1 with one line per failure, 2 when the folder cannot be read.

use crate::exit::CliError;
use crate::funnel_file::load_library;
use clap::Args;
use gr1::spec::InitSemantics;
use gr1::strategy::Strategy;
use planner::walk::{used_transitions, RegionId, UsedTransition};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `dynabs verify`.
#[derive(Args, Debug)]
pub struct VerifyArgs {
    /// The output folder of `dynabs run` (funnels.json, abstraction.slugsin, strategy.json).
    pub out: PathBuf,
}

/// Runs `dynabs verify`.
pub fn run(args: &VerifyArgs) -> Result<ExitCode, CliError> {
    if !args.out.is_dir() {
        return Err(CliError::BadInput(format!(
            "{}: not an output folder of `dynabs run` ({})",
            args.out.display(),
            files::check(&args.out)
                .err()
                .map_or("not a folder".into(), |e| e.to_string())
        )));
    }
    // Wait for a run that is writing this folder: never read half of one run and half of another.
    let _lock = crate::output::OutDir::open(&args.out, &[], &[])?;
    let lib = load_library(&args.out.join("funnels.json")).map_err(CliError::BadInput)?;
    let m = &lib.mission;
    let file = args.out.join("funnels.json").display().to_string();
    let map = workspace::Map::from_toml_str(&m.map, &file)
        .map_err(|e| CliError::BadInput(format!("{file}: the stored map: {e}")))?;
    let id = |name: &str| m.regions.iter().position(|r| r == name);
    let mut failures = Vec::new();
    let mut library: BTreeMap<UsedTransition, funnels::Funnel> = BTreeMap::new();
    for ((pred, region, action), f) in &lib.funnels {
        let t = (
            pred.as_deref().map(|p| id(p).ok_or(p)).transpose(),
            id(region).ok_or(region.as_str()),
            id(action).ok_or(action.as_str()),
        );
        match t {
            (Ok(pred), Ok(region), Ok(action)) => {
                library.insert(
                    UsedTransition {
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
    let name = |r: RegionId| m.regions.get(r).map_or("?", |s| s.as_str());
    let describe = |t: &UsedTransition| {
        format!(
            "({}, {}, {})",
            t.pred.map_or("·", name),
            name(t.region),
            name(t.action)
        )
    };
    let settings = funnels::Settings::default();
    for f in planner::library::check_library(&map, &m.robot, &settings, &library) {
        failures.push(format!("funnel {}: {}", describe(&f.transition), f.reason));
    }
    let strategy_lines = check_strategy(args, m, &library, &describe)?;
    failures.extend(strategy_lines);
    let intervals: usize = library
        .values()
        .flat_map(|f| f.tree())
        .map(|f| f.certificates.len())
        .sum();
    if failures.is_empty() {
        println!(
            "verified: {} funnels ({intervals} knot intervals proved in continuous time), robust to ‖w_xy‖ ≤ {} m/s, |w_ω| ≤ {} rad/s; strategy checked; every used transition has a funnel; composition holds",
            library.len(),
            m.robot.disturbance.velocity,
            m.robot.disturbance.turn_rate
        );
        Ok(ExitCode::SUCCESS)
    } else {
        for f in &failures {
            println!("FAILED {f}");
        }
        println!("{} failures", failures.len());
        Ok(ExitCode::from(1))
    }
}

/// The strategy against the adapted spec, and a library funnel for each transition it uses.
fn check_strategy(
    args: &VerifyArgs,
    m: &crate::funnel_file::StoredMission,
    library: &BTreeMap<UsedTransition, funnels::Funnel>,
    describe: &dyn Fn(&UsedTransition) -> String,
) -> Result<Vec<String>, CliError> {
    let spec = gr1::parse::parse_file(&args.out.join("abstraction.slugsin"))?;
    let path = args.out.join("strategy.json");
    let text = crate::exit::read_text(&path)?;
    let strategy = Strategy::from_json(&text)
        .map_err(|e| CliError::BadInput(format!("{}: {e}", path.display())))?;
    let semantics = match m.init.as_str() {
        "robotics" => InitSemantics::Robotics,
        _ => InitSemantics::Default,
    };
    let mut lines = Vec::new();
    if let Err(e) = gr1::check::check_strategy(&spec, &strategy, semantics) {
        lines.push(format!("strategy: {e}"));
        return Ok(lines);
    }
    let var = |name: &str| strategy.variables.iter().position(|v| v == name);
    let completion: Vec<Option<usize>> = m.regions.iter().map(|r| var(r)).collect();
    let activation: Vec<Option<usize>> = m
        .regions
        .iter()
        .map(|r| var(&abstraction::activation_name(r)))
        .collect();
    let region_of = |s: &[bool]| completion.iter().position(|k| k.is_some_and(|k| s[k]));
    let action_of = |s: &[bool]| activation.iter().position(|k| k.is_some_and(|k| s[k]));
    match used_transitions(&strategy, &region_of, &action_of) {
        Err(e) => lines.push(format!("strategy: {e}")),
        Ok(used) => lines.extend(
            used.iter()
                .filter(|t| !library.contains_key(t))
                .map(|t| format!("transition {}: no funnel in the library", describe(t))),
        ),
    }
    Ok(lines)
}
