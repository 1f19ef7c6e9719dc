//! Mission folders: `mission.toml` names the robot, the map and the mission spec.
//!
//! ```toml
//! name = "three-regions"              # optional
//! map = "map.toml"                    # a workspace map (TOML, or LTLMoP .regions / .json)
//! spec = "three-regions.spec"         # the mission language (see `lang`)
//! regions = ["r1", "r2", "r3"]        # optional: the map regions the abstraction uses
//! init = "default"                    # optional: "default" or "robotics" (slugs' semantics)
//! encoding = "auto"                   # optional: "one-hot", "binary" or "auto" (the default:
//!                                     # binary from abstraction::AUTO_BINARY_FROM regions on)
//!
//! [robot]
//! model = "unicycle"                  # x' = v cos θ, y' = v sin θ, θ' = ω, |ω| ≤ omega_max
//! v = 0.5                             # nominal forward speed, m/s
//! omega_max = 1.0                     # turn-rate bound, rad/s
//! speed_feedback = 0.1                # optional: the feedback may set the speed in v ± this
//!                                     # (m/s, in [0, v); 0: fixed speed, the paper's robot)
//!
//! [robot.disturbance]                 # optional: bounds the funnels are proved robust to
//! velocity = 0.025                    # ‖(w_x, w_y)‖ ≤ this, m/s (x' = v cos θ + w_x, ...)
//! turn_rate = 0.05                    # |w_ω| ≤ this, rad/s (θ' = ω + w_ω)
//!
//! [coverage]                          # optional: coverage funnels (start region, switches)
//! target = 0.9                        # the share of sampled start poses (interior, any
//!                                     # heading) to cover, and of each mid-flight switch's
//!                                     # sampled states, in [0, 1] (0: no coverage funnels)
//! max_funnels = 400                   # at most this many coverage funnels for the start
//!                                     # region, cached ones included (a work budget)
//! switch_funnels = 12                 # at most this many coverage funnels grown per
//!                                     # mid-flight switch in a run (a work budget)
//! ```
//!
//! Paths are relative to the folder. Every error names the file and the line.
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("pipeline-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! std::fs::write(dir.join("map.toml"), r#"
//! [[regions]]
//! name = "a"
//! points = [[0, 0], [1, 0], [1, 1], [0, 1]]
//! [[regions]]
//! name = "b"
//! points = [[1, 0], [2, 0], [2, 1], [1, 1]]
//! "#).unwrap();
//! std::fs::write(dir.join("m.spec"), "guarantees:\n  always eventually b\n").unwrap();
//! std::fs::write(dir.join("mission.toml"),
//!     "map = \"map.toml\"\nspec = \"m.spec\"\n[robot]\nmodel = \"unicycle\"\nv = 0.5\nomega_max = 0\n").unwrap();
//! let err = pipeline::mission::Mission::load(&dir).unwrap_err();
//! assert!(err.to_string().ends_with("mission.toml:6:13: omega_max must be a positive number of rad/s, got 0"));
//! ```

use abstraction::{ControlledAbstraction, Encoding, MissionError, MissionSpec};
use funnels::{Disturbance, Unicycle};
use gr1::spec::{InitSemantics, Spec};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// A loaded mission folder.
#[derive(Clone, Debug)]
pub struct Mission {
    /// The folder.
    pub dir: PathBuf,
    /// Its name (`name` in mission.toml, else the folder's name).
    pub name: String,
    /// The robot.
    pub robot: Unicycle,
    /// The workspace map.
    pub map: workspace::Map,
    /// The map file.
    pub map_file: PathBuf,
    /// The regions of the abstraction (all of the map's unless mission.toml lists them).
    pub regions: Vec<String>,
    /// The initial abstraction (the topology graph over `regions`).
    pub abstraction: ControlledAbstraction,
    /// The mission specification.
    pub spec: MissionSpec,
    /// The spec file.
    pub spec_file: PathBuf,
    /// Which initial states must be winning.
    pub init: InitSemantics,
    /// How far the start region's coverage is grown (`[coverage]`).
    pub coverage: CoverageSettings,
}

/// `[coverage]` of mission.toml: how far coverage funnels ([`funnels::cover`]) are grown on
/// the initial transitions' funnels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoverageSettings {
    /// The share of sampled start poses to cover (0: none are grown).
    pub target: f64,
    /// At most this many coverage funnels on the initial transitions (cached ones included).
    pub max_funnels: usize,
    /// At most this many coverage funnels grown for each mid-flight switch in a run.
    pub switch_funnels: usize,
}

impl Default for CoverageSettings {
    fn default() -> Self {
        CoverageSettings {
            target: 0.9,
            max_funnels: 400,
            switch_funnels: 12,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MissionFile {
    name: Option<String>,
    map: Spanned<String>,
    spec: Spanned<String>,
    regions: Option<Spanned<Vec<String>>>,
    init: Option<Spanned<String>>,
    encoding: Option<Spanned<String>>,
    robot: Spanned<RobotFile>,
    coverage: Option<CoverageFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CoverageFile {
    target: Option<Spanned<f64>>,
    max_funnels: Option<Spanned<i64>>,
    switch_funnels: Option<Spanned<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    model: Spanned<String>,
    v: Spanned<f64>,
    omega_max: Spanned<f64>,
    speed_feedback: Option<Spanned<f64>>,
    disturbance: Option<DisturbanceFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DisturbanceFile {
    velocity: Option<Spanned<f64>>,
    turn_rate: Option<Spanned<f64>>,
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, byte: usize) -> (u32, u32) {
    let before = &text[..byte.min(text.len())];
    let line = before.matches('\n').count() as u32 + 1;
    let col = before.rsplit('\n').next().unwrap_or("").chars().count() as u32 + 1;
    (line, col)
}

/// `dir/name`, when it is a readable file inside the mission folder `dir` (after following
/// `..` and symbolic links): a mission names its own files, and an error message never shows
/// a line of a file elsewhere (`spec = "../../etc/shadow"`).
fn inside(dir: &Path, name: &str, key: &str) -> Result<PathBuf, String> {
    let path = dir.join(name);
    files::check(&path).map_err(|e| format!("the {key} file `{}` {e}", path.display()))?;
    let (Ok(root), Ok(real)) = (dir.canonicalize(), path.canonicalize()) else {
        return Err(format!(
            "the {key} file `{}` cannot be resolved",
            path.display()
        ));
    };
    if !real.starts_with(&root) {
        return Err(format!(
            "the {key} file `{name}` is outside the mission folder {}: copy it into the folder",
            dir.display()
        ));
    }
    Ok(path)
}

/// `[coverage]`, checked: the target in [0, 1], the budget a non-negative integer.
fn coverage_settings(
    file: Option<&CoverageFile>,
    at: &dyn Fn(std::ops::Range<usize>, String) -> MissionError,
) -> Result<CoverageSettings, MissionError> {
    let mut c = CoverageSettings::default();
    let Some(file) = file else {
        return Ok(c);
    };
    if let Some(t) = &file.target {
        let x = *t.get_ref();
        if !(0.0..=1.0).contains(&x) {
            return Err(at(
                t.span(),
                format!("coverage target must be a share in [0, 1], got {x}"),
            ));
        }
        c.target = x;
    }
    let count = |m: &Option<Spanned<i64>>, key: &str| -> Result<Option<usize>, MissionError> {
        m.as_ref()
            .map(|m| {
                usize::try_from(*m.get_ref()).map_err(|_| {
                    at(
                        m.span(),
                        format!(
                            "coverage {key} must be a non-negative integer, got {}",
                            m.get_ref()
                        ),
                    )
                })
            })
            .transpose()
    };
    if let Some(n) = count(&file.max_funnels, "max_funnels")? {
        c.max_funnels = n;
    }
    if let Some(n) = count(&file.switch_funnels, "switch_funnels")? {
        c.switch_funnels = n;
    }
    Ok(c)
}

impl Mission {
    /// Loads `dir/mission.toml`, the map and the spec it names.
    pub fn load(dir: impl AsRef<Path>) -> Result<Mission, MissionError> {
        let dir = dir.as_ref().to_path_buf();
        let toml_path = dir.join("mission.toml");
        let file = toml_path.display().to_string();
        let bytes = files::read(&toml_path).map_err(|e| MissionError::unreadable(&file, &e))?;
        let text = gr1::error::decode_utf8(&file, &bytes)?;
        let at = |span: std::ops::Range<usize>, msg: String| {
            let (l, c) = line_col(&text, span.start);
            MissionError::new(&file, l, c, msg)
        };
        let mf: MissionFile = toml::from_str(&text).map_err(|e| {
            let msg = e.message().trim().to_string();
            match e.span() {
                Some(s) => at(s, msg),
                None => MissionError::new(&file, 0, 0, msg),
            }
        })?;
        let robot = &mf.robot.get_ref();
        if robot.model.get_ref() != "unicycle" {
            return Err(at(
                robot.model.span(),
                format!(
                    "unknown robot model `{}` (supported: \"unicycle\")",
                    robot.model.get_ref()
                ),
            ));
        }
        for (value, what, unit) in [
            (&robot.v, "v", "m/s"),
            (&robot.omega_max, "omega_max", "rad/s"),
        ] {
            let x = *value.get_ref();
            if !(x.is_finite() && x > 0.0) {
                return Err(at(
                    value.span(),
                    format!("{what} must be a positive number of {unit}, got {x}"),
                ));
            }
        }
        let (v, omega_max) = (*robot.v.get_ref(), *robot.omega_max.get_ref());
        let bound = |d: Option<&Spanned<f64>>, what: &str, unit: &str, below: f64| match d {
            None => Ok(0.0),
            Some(x) => {
                let y = *x.get_ref();
                if y.is_finite() && y >= 0.0 && y < below {
                    Ok(y)
                } else {
                    Err(at(
                        x.span(),
                        format!("{what} must be a number of {unit} in [0, {below}), got {y}"),
                    ))
                }
            }
        };
        let d = robot.disturbance.as_ref();
        let disturbance = Disturbance {
            velocity: bound(
                d.and_then(|d| d.velocity.as_ref()),
                "disturbance velocity",
                "m/s",
                v,
            )?,
            turn_rate: bound(
                d.and_then(|d| d.turn_rate.as_ref()),
                "disturbance turn_rate",
                "rad/s",
                omega_max,
            )?,
        };
        let speed_feedback = bound(robot.speed_feedback.as_ref(), "speed_feedback", "m/s", v)?;
        let robot = Unicycle::new(v, omega_max)
            .with_disturbance(disturbance)
            .with_speed_feedback(speed_feedback);
        let init = match mf.init.as_ref() {
            None => InitSemantics::Default,
            Some(s) => match s.get_ref().as_str() {
                "default" => InitSemantics::Default,
                "robotics" => InitSemantics::Robotics,
                other => {
                    return Err(at(
                        s.span(),
                        format!("unknown init semantics `{other}` (\"default\" or \"robotics\")"),
                    ))
                }
            },
        };
        let map_file = inside(&dir, mf.map.get_ref(), "map").map_err(|m| at(mf.map.span(), m))?;
        let map = workspace::Map::from_file(&map_file).map_err(|e| MissionError {
            limit: matches!(e.kind, workspace::MapErrorKind::InputLimit(_)),
            ..MissionError::new(&e.file, e.line.unwrap_or(0) as u32, 0, e.kind.to_string())
        })?;
        let regions: Vec<String> = match &mf.regions {
            None => map.region_names().iter().map(|s| s.to_string()).collect(),
            Some(r) if r.get_ref().is_empty() => return Err(at(
                r.span(),
                "`regions` must name at least one region of the map (or be left out: all of them)"
                    .into(),
            )),
            Some(r) => r.get_ref().clone(),
        };
        let encoding = match mf.encoding.as_ref() {
            None => Encoding::Auto,
            Some(s) => Encoding::from_name(s.get_ref()).ok_or_else(|| {
                at(
                    s.span(),
                    format!(
                        "unknown encoding `{}` (\"one-hot\", \"binary\" or \"auto\")",
                        s.get_ref()
                    ),
                )
            })?,
        };
        let abstraction = ControlledAbstraction::from_map_regions(&map, &regions).map_err(|e| {
            let span = mf.regions.as_ref().map_or(mf.map.span(), |r| r.span());
            at(
                span,
                format!("{e} (in the regions of {})", map_file.display()),
            )
        })?;
        if let Some((r, clash)) = regions
            .iter()
            .find_map(|r| Some((r, abstraction::lang::abstraction_clash(r, &regions)?)))
        {
            let span = mf.regions.as_ref().map_or(mf.map.span(), |r| r.span());
            return Err(at(
                span,
                format!(
                    "region `{r}` of {} has the name of {clash}: rename it",
                    map_file.display()
                ),
            ));
        }
        let abstraction = abstraction.with_encoding(encoding);
        let coverage = coverage_settings(mf.coverage.as_ref(), &at)?;
        let spec_file =
            inside(&dir, mf.spec.get_ref(), "spec").map_err(|m| at(mf.spec.span(), m))?;
        let spec_name = spec_file.display().to_string();
        let spec_bytes = files::read(&spec_file).map_err(|e| MissionError {
            limit: matches!(e, files::ReadError::TooLarge { .. }),
            ..at(mf.spec.span(), format!("the spec file `{spec_name}` {e}"))
        })?;
        let spec_text = gr1::error::decode_utf8(&spec_name, &spec_bytes)?;
        let spec = MissionSpec::parse(&spec_name, &spec_text, &abstraction)?;
        let name = mf.name.unwrap_or_else(|| {
            dir.canonicalize()
                .ok()
                .and_then(|d| d.file_name().map(|s| s.to_string_lossy().into_owned()))
                .unwrap_or_else(|| "mission".into())
        });
        Ok(Mission {
            dir,
            name,
            robot,
            map,
            map_file,
            regions,
            abstraction,
            spec,
            spec_file,
            init,
            coverage,
        })
    }

    /// The GR(1) spec of the mission over `abs` (the initial abstraction or an adapted one).
    pub fn encode(&self, abs: &ControlledAbstraction) -> Result<Spec, MissionError> {
        abs.encode(&self.spec)
    }
}
