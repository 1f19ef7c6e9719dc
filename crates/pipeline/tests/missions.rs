//! Mission folders and the mission language: the bundled examples, and bad input with clear
//! errors (file, line, column, the unknown name).

use abstraction::{ControlledAbstraction, MissionSpec, RegionId};
use gr1::spec::{eval, Section};
use gr1::symbolic::{Options, Solver};
use pipeline::Mission;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn three() -> ControlledAbstraction {
    let r = RegionId::new;
    let edges = [(r(0), r(1)), (r(0), r(2)), (r(1), r(2))];
    ControlledAbstraction::topology(["r1", "r2", "r3"], &edges).unwrap()
}

/// The minimum width, over all directions, of the free part of a region (sampled on a grid).
fn free_min_width(map: &workspace::Map, name: &str) -> f64 {
    let idx = map.region_index(name).unwrap();
    let (lo, hi) = map.bounds();
    let h = 0.03;
    let mut pts = Vec::new();
    let mut x = lo[0];
    while x <= hi[0] {
        let mut y = lo[1];
        while y <= hi[1] {
            if map.region_containing([x, y]) == Some(idx) && map.is_free([x, y]) {
                pts.push((x, y));
            }
            y += h;
        }
        x += h;
    }
    assert!(pts.len() > 100);
    (0..180)
        .map(|k| {
            let a = (k as f64).to_radians();
            let (c, s) = (a.cos(), a.sin());
            let proj = pts.iter().map(|&(x, y)| x * c + y * s);
            let (mn, mx) = proj.fold((f64::MAX, f64::MIN), |(mn, mx), p| (mn.min(p), mx.max(p)));
            mx - mn
        })
        .fold(f64::MAX, f64::min)
}

fn parse_err(text: &str) -> String {
    MissionSpec::parse("m.spec", text, &three())
        .unwrap_err()
        .to_string()
}

#[test]
fn three_regions_example_gives_the_fig1a_controller() {
    let m = Mission::load(root().join("examples/three-regions")).unwrap();
    assert_eq!(m.name, "three-regions");
    assert_eq!(
        m.map.adjacency_names(),
        [("r1", "r2"), ("r1", "r3"), ("r2", "r3")]
    );
    // r2 is narrower than the turning radius: the robot cannot stay inside it
    let r2 = &m.map.regions()[1].polygon;
    let xs: Vec<f64> = r2.exterior().points().map(|p| p.x()).collect();
    let width =
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!(width < 2.0 * (m.robot.v / m.robot.omega_max));
    let spec = m.encode(&m.abstraction).unwrap();
    let solver = Solver::new(&spec, &Options::default()).unwrap();
    assert!(solver.realizable());
    let strategy = solver.strategy(&spec).unwrap().unwrap();
    gr1::check::check(&spec, &strategy, m.init).unwrap();
    // Fig. 1a: once in r2 the controller stays there (every state reachable from a state in
    // r2 heading r2 is in r2 heading r2).
    let label = |i: usize| {
        m.abstraction
            .state_label(&strategy.variables, &strategy.nodes[i].state)
    };
    let stay: Vec<usize> = (0..strategy.nodes.len())
        .filter(|&i| label(i) == "in r2, heading r2")
        .collect();
    let all: Vec<String> = (0..strategy.nodes.len())
        .map(|i| format!("{i}: {} -> {:?}", label(i), strategy.nodes[i].successors))
        .collect();
    assert!(!stay.is_empty(), "{all:#?}");
    for &i in &stay {
        for &s in &strategy.nodes[i].successors {
            assert!(stay.contains(&s), "{} → {}", label(i), label(s));
        }
    }
    // and waiting in r1 while a person is there
    assert!((0..strategy.nodes.len()).any(|i| label(i) == "in r1, heading r1; person"));
}

#[test]
fn inspection_example_loads_with_the_documented_robot() {
    let m = Mission::load(root().join("examples/inspection")).unwrap();
    assert_eq!(m.regions.len(), 8);
    let r = m.robot.v / m.robot.omega_max;
    assert!((r - 0.5 / 1.5).abs() < 1e-12);
    // The documented narrowest widths of the free parts of the regions.
    let width = |name: &str| free_min_width(&m.map, name);
    for (region, documented) in [
        ("target1", 2.06),
        ("target2", 0.75),
        ("r12", 3.01),
        ("r23", 3.80),
    ] {
        let w = width(region);
        assert!((w - documented).abs() < 0.06, "{region}: {w}");
    }
    // A nominal U-turn spans 2R across at its tightest radius R, plus the path's clearance on
    // both sides: none fits in T2; the corridors have room for one.
    let settings = funnels::Settings::default();
    let tight = m.robot.v / (settings.tight_turn_fraction * m.robot.omega_max);
    let span = 2.0 * tight + 2.0 * settings.clearance;
    assert!(width("target2") < span, "{span}");
    assert!(span < width("r12") && span < width("r23"));
    assert_eq!(m.spec.sensors.len(), 4);
    assert_eq!(m.spec.statements.len(), 21);
}

#[test]
fn unknown_names_are_reported_with_line_column_and_suggestion() {
    let e = parse_err("sensors: person\nguarantees:\n  always eventually r4\n");
    assert_eq!(
        e,
        "m.spec:3:21: unknown name `r4` (did you mean `r1`?): not a region, a sensor or an action"
    );
    let e = parse_err("guarantees:\n  always next(r1) -> next(heading(r7))\n");
    assert_eq!(
        e,
        "m.spec:2:35: unknown region `r7` in heading(…) (did you mean `r1`?)"
    );
    let e = parse_err("guarantees:\n  always eventually camera\n");
    assert!(e.starts_with("m.spec:2:21: unknown name `camera`"), "{e}");
}

#[test]
fn syntax_errors_point_into_the_source_even_across_lines() {
    let e = parse_err("guarantees:\n  always (r1 or\n     r2 and) -> r3\n");
    assert_eq!(e, "m.spec:3:12: missing operand before `)`");
    let e = parse_err("guarantees:\n  always r1 r2\n");
    assert_eq!(e, "m.spec:2:13: expected an operator before `r2`");
    let e = parse_err("guarantees:\n  eventually r2\n");
    assert!(
        e.starts_with("m.spec:2:3: `eventually` alone is not GR(1)"),
        "{e}"
    );
    let e = parse_err("guarantees:\n  r2\n");
    assert!(e.starts_with("m.spec:2:3: a statement starts with"), "{e}");
    let e = parse_err("always eventually r2\n");
    assert!(e.contains("outside any section"), "{e}");
    let e = parse_err("guarantees:\n  always next r2\n");
    assert_eq!(e, "m.spec:2:10: `next` needs parentheses: `next(F)`");
    let e = parse_err("guarantees:\n  always eventually (always r2)\n");
    assert!(e.starts_with("m.spec:2:22: `always` can only begin"), "{e}");
}

#[test]
fn sections_reject_what_their_player_cannot_see() {
    let e = parse_err("assumptions:\n  always r1 -> next(heading(r2))\n");
    assert_eq!(
        e,
        "m.spec:2:3: an assumption cannot mention the robot's next move `next(heading(r2))`: the environment moves first"
    );
    let e = parse_err("assumptions:\n  initially heading(r1)\n");
    assert!(
        e.contains("cannot mention the robot's `heading(r1)`"),
        "{e}"
    );
    let e = parse_err("guarantees:\n  initially next(r1)\n");
    assert!(
        e.contains("`initially` is about the first state only"),
        "{e}"
    );
}

#[test]
fn declarations_are_checked() {
    assert!(parse_err("sensors: r1\n").contains("`r1` is a region of the map"));
    assert!(parse_err("sensors: a, a\n").contains("declared twice"));
    assert!(parse_err("sensors: always\n").contains("not a valid name"));
    assert!(parse_err("sensors: level: 3...1\n").contains("needs MIN < MAX"));
    // a user name that is the abstraction's own
    let e = parse_err("sensors: a_r1\nguarantees:\n  always eventually r2\n");
    assert_eq!(
        e,
        "m.spec:1:10: `a_r1` is the name of a proposition of the abstraction (a_REGION is an activation, m_… a memory); rename it"
    );
}

#[test]
fn words_symbols_and_integers_mean_what_they_say() {
    let text = "\
sensors: level: 0...2, alarm
actions: beep
assumptions:
  always next(level) = level + 1 or next(level) = level or (alarm and level' = 0)
guarantees:
  always (alarm and not beep) -> next(beep)
  always eventually level >= 2 -> r3
  always eventually true
";
    let abs = three();
    let m = MissionSpec::parse("m.spec", text, &abs).unwrap();
    let spec = abs.encode(&m).unwrap();
    // level has 2 bits, and the range limit 0..2 is added for its current and next value
    assert!(spec.variable("level@0.0.2").is_some() && spec.variable("level@1").is_some());
    let env_init = spec.section(Section::EnvInit).len();
    let limit = spec.env_init[0].root; // level <= 2, declared first
    let l0 = spec.variable("level@0.0.2").unwrap();
    let l1 = spec.variable("level@1").unwrap();
    assert!(eval(&spec.exprs, limit, |v, _| v == l1));
    assert!(!eval(&spec.exprs, limit, |v, _| v == l0 || v == l1));
    assert!(env_init >= 2);
    // `(alarm and not beep) -> next(beep)` is the first SYS_TRANS clause
    let g = spec.sys_trans[0].root;
    let (alarm, beep) = (
        spec.variable("alarm").unwrap(),
        spec.variable("beep").unwrap(),
    );
    let at = |a: bool, b: bool, b1: bool| {
        eval(&spec.exprs, g, |v, p| match (v, p) {
            (v, false) if v == alarm => a,
            (v, false) if v == beep => b,
            (v, true) if v == beep => b1,
            _ => false,
        })
    };
    assert!(!at(true, false, false));
    assert!(at(true, false, true) && at(true, true, false) && at(false, false, false));
    assert!(Solver::new(&spec, &Options::default())
        .unwrap()
        .realizable());
}

fn write_mission(dir: &Path, toml: &str, spec: &str) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::copy(
        root().join("examples/three-regions/map.toml"),
        dir.join("map.toml"),
    )
    .unwrap();
    std::fs::write(dir.join("mission.toml"), toml).unwrap();
    std::fs::write(dir.join("m.spec"), spec).unwrap();
}

fn load_err(name: &str, toml: &str, spec: &str) -> String {
    let dir = std::env::temp_dir().join(format!(
        "abstraction-missions-{}-{name}",
        std::process::id()
    ));
    write_mission(&dir, toml, spec);
    let e = Mission::load(&dir).unwrap_err().to_string();
    let _ = std::fs::remove_dir_all(&dir);
    e.replace(&dir.display().to_string(), "DIR")
}

const ROBOT: &str = "[robot]\nmodel = \"unicycle\"\nv = 0.5\nomega_max = 1.0\n";

#[test]
fn bad_mission_files() {
    let spec = "guarantees:\n  always eventually r2\n";
    let ok = format!("map = \"map.toml\"\nspec = \"m.spec\"\n{ROBOT}");
    let e = load_err("v", &ok.replace("v = 0.5", "v = -0.5"), spec);
    assert_eq!(
        e,
        "DIR/mission.toml:5:5: v must be a positive number of m/s, got -0.5"
    );
    let e = load_err("w", &ok.replace("omega_max = 1.0", "omega_max = 0.0"), spec);
    assert_eq!(
        e,
        "DIR/mission.toml:6:13: omega_max must be a positive number of rad/s, got 0"
    );
    let e = load_err("speed", &format!("{ok}speed_feedback = 0.5\n"), spec);
    assert_eq!(
        e,
        "DIR/mission.toml:7:18: speed_feedback must be a number of m/s in [0, 0.5), got 0.5"
    );
    let e = load_err(
        "dist",
        &format!("{ok}[robot.disturbance]\nturn_rate = -1\n"),
        spec,
    );
    assert_eq!(
        e,
        "DIR/mission.toml:8:13: disturbance turn_rate must be a number of rad/s in [0, 1), got -1"
    );
    let e = load_err("model", &ok.replace("\"unicycle\"", "\"car\""), spec);
    assert!(
        e.starts_with("DIR/mission.toml:4:9: unknown robot model `car`"),
        "{e}"
    );
    let e = load_err("map", &ok.replace("map.toml", "nomap.toml"), spec);
    assert_eq!(
        e,
        "DIR/mission.toml:1:7: the map file `DIR/nomap.toml` not found"
    );
    let e = load_err("spec", &ok.replace("m.spec", "none.spec"), spec);
    assert!(
        e.starts_with("DIR/mission.toml:2:8: the spec file `DIR/none.spec` not found"),
        "{e}"
    );
    let e = load_err(
        "switch",
        &format!("{ok}[coverage]\nswitch_funnels = -3\n"),
        spec,
    );
    assert_eq!(
        e,
        "DIR/mission.toml:8:18: coverage switch_funnels must be a non-negative integer, got -3"
    );
    let e = load_err("target", &format!("{ok}[coverage]\ntarget = 1.5\n"), spec);
    assert_eq!(
        e,
        "DIR/mission.toml:8:10: coverage target must be a share in [0, 1], got 1.5"
    );
    let e = load_err("field", &format!("{ok}colour = 3\n"), spec);
    assert!(
        e.starts_with("DIR/mission.toml:7:1:") && e.contains("colour"),
        "{e}"
    );
    let e = load_err("encoding", &format!("encoding = \"unary\"\n{ok}"), spec);
    assert_eq!(
        e,
        "DIR/mission.toml:1:12: unknown encoding `unary` (\"one-hot\", \"binary\" or \"auto\")"
    );
    let e = load_err("norobot", "map = \"map.toml\"\nspec = \"m.spec\"\n", spec);
    assert!(e.contains("robot"), "{e}");
    let e = load_err(
        "regions",
        &format!("regions = [\"r1\", \"r9\"]\n{ok}"),
        spec,
    );
    assert!(
        e.starts_with("DIR/mission.toml:1:11: unknown region `r9`"),
        "{e}"
    );
    let e = load_err(
        "badspec",
        &ok,
        "guarantees:\n  always eventually r2 or person\n",
    );
    assert!(
        e.starts_with("DIR/m.spec:2:27: unknown name `person`"),
        "{e}"
    );
    let dir =
        std::env::temp_dir().join(format!("abstraction-missions-{}-none", std::process::id()));
    let e = Mission::load(&dir).unwrap_err().to_string();
    assert!(e.contains("mission.toml: not found"), "{e}");
}
