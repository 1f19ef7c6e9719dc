//! `dynabs funnels MISSION_DIR --transition FROM:TO [--predecessor P]`: one funnel, for
//! debugging a transition. Without a predecessor it starts anywhere in FROM (an initial
//! transition); with one, the funnel P → FROM is built first and FROM → TO starts from its
//! outlet (sequential composition). The invariant is {FROM, TO} unless `--allowed` names
//! regions. Writes an SVG of the funnels' xy-projections over the map.

use crate::exit::CliError;
use clap::Args;
use funnels::{Funnel, FunnelBuilder, Settings, Start};
use pipeline::output::{check_output, write_atomic};
use pipeline::pictures::draw_funnel;
use pipeline::plan::mission_inputs;
use pipeline::Mission;
use std::path::PathBuf;
use std::process::ExitCode;
use viz::svg::{Canvas, Style};
use workspace::{Map, RegionSet};

/// Arguments of `dynabs funnels`.
#[derive(Args)]
pub struct FunnelsArgs {
    /// A mission folder (mission.toml, map, spec).
    pub mission: PathBuf,
    /// The move, as FROM:TO region names (FROM:FROM is a self-loop).
    #[arg(long)]
    pub transition: String,
    /// The region the robot came from (its funnel into FROM is built first).
    #[arg(long)]
    pub predecessor: Option<String>,
    /// The invariant, as comma-separated region names (default: FROM,TO).
    #[arg(long)]
    pub allowed: Option<String>,
    /// The SVG to write (default: MISSION_DIR/out/funnel-FROM-TO.svg).
    #[arg(long)]
    pub svg: Option<PathBuf>,
}

fn region(map: &Map, name: &str) -> Result<usize, CliError> {
    map.region_index(name).ok_or_else(|| {
        CliError::BadInput(format!(
            "--transition/--predecessor/--allowed: no region `{name}` in the map"
        ))
    })
}

fn summary(name: &str, f: &Funnel) -> String {
    format!(
        "{name}: {:.1} s, {} knots, ρ(0) = {:.4}, ρ(T) = {:.4}, entry window {} steps, {} SDPs ({:.2} s), Monte Carlo {} samples, {} escapes, {} left the invariant, {} missed the target",
        f.trajectory.duration(),
        f.knots.len(),
        f.rho_at(0),
        f.rho_at(f.trajectory.len()),
        f.entry_steps,
        f.sdp_count,
        f.sdp_time,
        f.mc.samples,
        f.mc.escapes,
        f.mc.left_allowed,
        f.mc.missed_target
    )
}

/// Runs `dynabs funnels`.
pub fn run(args: &FunnelsArgs) -> Result<ExitCode, CliError> {
    let mission = Mission::load(&args.mission)?;
    let map = &mission.map;
    let (from, to) = args.transition.split_once(':').ok_or_else(|| {
        CliError::BadInput(format!(
            "--transition `{}`: expected FROM:TO",
            args.transition
        ))
    })?;
    let (from, to) = (region(map, from)?, region(map, to)?);
    let allowed = match &args.allowed {
        Some(list) => RegionSet::from_indices(
            list.split(',')
                .map(|n| region(map, n.trim()))
                .collect::<Result<Vec<_>, _>>()?,
        ),
        None => RegionSet::from_indices([from, to]),
    };
    let name = |r: usize| map.regions()[r].name.clone();
    let svg = args.svg.clone().unwrap_or_else(|| {
        args.mission
            .join("out")
            .join(format!("funnel-{}-{}.svg", name(from), name(to)))
    });
    if let Some(dir) = svg.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| {
            CliError::BadInput(format!("{}: cannot create the folder: {e}", dir.display()))
        })?;
    }
    let inputs = mission_inputs(&mission);
    check_output(
        &svg,
        &inputs.iter().map(|p| p.as_path()).collect::<Vec<_>>(),
    )?;
    let builder = FunnelBuilder::new(map, &mission.robot, Settings::default());
    let mut canvas = Canvas::new(map, 800.0);
    canvas.map(map);
    for r in allowed.iter() {
        canvas.polygon(&map.regions()[r].polygon, &Style::filled("#fdae6b", 0.35));
    }
    let mut line = 0;
    let start = match &args.predecessor {
        None => Start::Region(from),
        Some(p) => {
            let p = region(map, p)?;
            let pred_allowed = RegionSet::from_indices([p, from]);
            match builder.build(&Start::Region(p), from, &pred_allowed) {
                Ok(f) => {
                    let text = summary(&format!("{} → {}", name(p), name(from)), &f);
                    println!("{text}");
                    draw_funnel(&mut canvas, &f, "#6baed6");
                    canvas.caption(line, &text);
                    line += 1;
                    Start::Outlet(f.outlet())
                }
                Err(e) => {
                    return Err(CliError::BadInput(format!(
                        "the predecessor's funnel {} → {} failed: {e}",
                        name(p),
                        name(from)
                    )))
                }
            }
        }
    };
    let label = format!("{} → {}", name(from), name(to));
    let code = match builder.build(&start, to, &allowed) {
        Ok(f) => {
            let text = summary(&label, &f);
            println!("{text}");
            draw_funnel(&mut canvas, &f, "#2171b5");
            canvas.caption(line, &text);
            0
        }
        Err(e) => {
            let text = format!("{label}: no funnel: {e}");
            println!("{text}");
            if let Start::Outlet(o) = &start {
                if let Some(e) = o.xy_projection() {
                    canvas.ellipse(e.center(), e.matrix(), &Style::filled("#d62728", 0.6));
                }
            }
            canvas.caption(line, &text);
            1
        }
    };
    write_atomic(&svg, canvas.finish().as_bytes())?;
    println!("picture: {}", svg.display());
    Ok(ExitCode::from(code))
}
