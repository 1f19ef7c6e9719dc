//! The binary encoding against the one-hot one (issue 20): the same formulas by meaning on
//! every well-formed assignment, and on missions (the paper's two examples, unadapted and
//! adapted, and small grids) the same verdict and the same winning region state by state,
//! with each encoding's strategy (or counter-strategy) checked against its own spec.

use abstraction::{
    ControlledAbstraction, Encoding, Layout, MissionSpec, Part, RegionId, HEADING_BITS, REGION_BITS,
};
use gr1::spec::{eval, NodeId, Section, Spec};
use gr1::symbolic::{Options, Solver};
use gr1::InitSemantics;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A well-formed situation: region, action, memories (current and next), other variables.
#[derive(Clone, Debug)]
struct Situation {
    region: [RegionId; 2],
    action: [RegionId; 2],
    memory: [Vec<bool>; 2],
    /// Values of the mission's own variables (sensors, actions) by name, current and next.
    other: BTreeMap<String, [bool; 2]>,
}

/// The value of every variable of `spec` (in `encoding`) in `s`, by variable id, for the
/// current (`false`) or next (`true`) state.
fn values(abs: &ControlledAbstraction, spec: &Spec, s: &Situation, next: bool) -> Vec<bool> {
    let t = usize::from(next);
    let mut v = vec![false; spec.variables.len()];
    let set = |v: &mut Vec<bool>, name: &str, b: bool| {
        let id = spec
            .variable(name)
            .unwrap_or_else(|| panic!("no variable `{name}`"));
        v[id] = b;
    };
    match abs.resolved_encoding() {
        Encoding::Binary => {
            let n = abs.regions().len();
            for (base, r) in [(REGION_BITS, s.region[t]), (HEADING_BITS, s.action[t])] {
                for (i, b) in abstraction::encode::code_bit_names(base, n)
                    .iter()
                    .enumerate()
                {
                    set(&mut v, b, r.index() >> i & 1 == 1);
                }
            }
        }
        _ => {
            set(&mut v, abs.name(s.region[t]), true);
            set(&mut v, &format!("a_{}", abs.name(s.action[t])), true);
        }
    }
    for (m, &b) in abs.memories().iter().zip(&s.memory[t]) {
        set(&mut v, &m.name, b);
    }
    for (name, b) in &s.other {
        set(&mut v, name, b[t]);
    }
    v
}

/// Every (region, action) with δ_r defined.
fn moves(abs: &ControlledAbstraction) -> Vec<(RegionId, RegionId)> {
    abs.region_ids()
        .flat_map(|i| abs.actions(i).iter().map(move |&j| (i, j)))
        .collect()
}

/// The conjunction of the formulas of each (part, section, about), per encoding.
type Groups = BTreeMap<(String, String, String), Vec<NodeId>>;

fn groups(abs: &ControlledAbstraction) -> (Spec, Groups) {
    let mut spec = Spec::default();
    let vars = abs.declare(&mut spec).unwrap();
    let mut out = Groups::new();
    for f in abs.formulas(&mut spec, &vars) {
        let key = (
            format!("{:?}", f.part),
            format!("{:?}", f.section),
            f.about.clone(),
        );
        out.entry(key).or_default().push(f.root);
    }
    (spec, out)
}

/// Every formula of the encoding means the same in both encodings on every well-formed pair
/// of states; returns the number of assignments compared.
fn same_formulas(abs: &ControlledAbstraction) -> usize {
    let one = abs.clone().with_encoding(Encoding::OneHot);
    let bin = abs.clone().with_encoding(Encoding::Binary);
    let (so, go) = groups(&one);
    let (sb, gb) = groups(&bin);
    // The same parts, except the binary mutual exclusions where every code is valid.
    let mutex = |k: &(String, String, String)| k.0.ends_with("Mutex");
    for k in go.keys().filter(|k| !mutex(k)) {
        assert!(gb.contains_key(k), "binary has no {k:?}");
    }
    for k in gb.keys() {
        assert!(go.contains_key(k), "one-hot has no {k:?}");
    }
    // Every well-formed state: one region, one action target (δ_r need not allow it).
    let targets = abs.action_targets();
    let mv: Vec<(RegionId, RegionId)> = abs
        .region_ids()
        .flat_map(|i| targets.iter().map(move |&j| (i, j)))
        .collect();
    let m = abs.memories().len();
    let mut compared = 0;
    for &(i, j) in &mv {
        for &(i1, j1) in &mv {
            for mem in 0..1u32 << (2 * m) {
                let bits = |k: u32| (0..m).map(|b| mem >> (b as u32 + k) & 1 == 1).collect();
                let s = Situation {
                    region: [i, i1],
                    action: [j, j1],
                    memory: [bits(0), bits(m as u32)],
                    other: BTreeMap::new(),
                };
                let (co, no) = (values(&one, &so, &s, false), values(&one, &so, &s, true));
                let (cb, nb) = (values(&bin, &sb, &s, false), values(&bin, &sb, &s, true));
                for (key, ro) in &go {
                    let holds = |spec: &Spec, roots: &[NodeId], c: &[bool], n: &[bool]| {
                        roots
                            .iter()
                            .all(|&r| eval(&spec.exprs, r, |v, p| if p { n[v] } else { c[v] }))
                    };
                    let rb = gb.get(key).map_or(&[][..], Vec::as_slice);
                    assert_eq!(
                        holds(&so, ro, &co, &no),
                        holds(&sb, rb, &cb, &nb),
                        "{key:?} differs at {s:?}"
                    );
                    compared += 1;
                }
            }
        }
    }
    // The binary mutual exclusions reject the codes that name no region or no action target.
    let n = abs.regions().len();
    let width = abstraction::encode::code_width(n);
    let targets = abs.action_targets();
    for (base, part, section, valid) in [
        (
            REGION_BITS,
            Part::CompletionMutex,
            Section::EnvTrans,
            (0..n).collect::<Vec<_>>(),
        ),
        (
            HEADING_BITS,
            Part::ActivationMutex,
            Section::SysTrans,
            targets.iter().map(|r| r.index()).collect(),
        ),
    ] {
        let key = (format!("{part:?}"), format!("{section:?}"), String::new());
        let roots = gb.get(&key).cloned().unwrap_or_default();
        let names = abstraction::encode::code_bit_names(base, n);
        for code in 0..1usize << width {
            let mut next = vec![false; sb.variables.len()];
            for (i, b) in names.iter().enumerate() {
                next[sb.variable(b).unwrap()] = code >> i & 1 == 1;
            }
            let ok = roots
                .iter()
                .all(|&r| eval(&sb.exprs, r, |v, p| p && next[v]));
            assert_eq!(ok, valid.contains(&code), "{base} = {code}");
        }
    }
    compared
}

/// P_fail-style adaptations on every kind: a relaxed invariant after a predecessor, one
/// without, a removed transition after a predecessor and one without; failed reactive
/// compositions (waits) after a predecessor and without.
fn adapt(
    abs: &mut ControlledAbstraction,
    relax: &[(&str, &str, &str, &str)],
    remove: &[(&str, &str, &str)],
    waits: &[(&str, &str, &str, &str)],
) {
    for &(p, j, k, to) in waits {
        let pred = (!p.is_empty()).then_some(p);
        abs.wait_for_completion(pred, j, k, to).unwrap();
    }
    for &(p, j, k, extra) in relax {
        let pred = (!p.is_empty()).then_some(p);
        abs.relax_invariant(pred, j, k, [extra]).unwrap();
    }
    for &(p, j, k) in remove {
        let pred = (!p.is_empty()).then_some(p);
        abs.remove_transition(pred, j, k).unwrap();
    }
}

fn chain(n: usize) -> ControlledAbstraction {
    let names: Vec<String> = (1..=n).map(|i| format!("p{i}")).collect();
    let edges: Vec<(RegionId, RegionId)> = (1..n)
        .map(|i| (RegionId::new(i - 1), RegionId::new(i)))
        .collect();
    ControlledAbstraction::topology(names, &edges).unwrap()
}

#[test]
fn every_formula_means_the_same_in_both_encodings() {
    // Five regions in a row (3 bits: codes 5..7 invalid), adapted in every way.
    let mut abs = chain(5);
    adapt(
        &mut abs,
        &[("p1", "p2", "p3", "p4"), ("", "p4", "p5", "p3")],
        &[("p3", "p2", "p1"), ("", "p5", "p4")],
        &[("p1", "p2", "p3", "p1"), ("", "p4", "p4", "p5")],
    );
    assert_eq!(abs.memories().len(), 2);
    assert!(same_formulas(&abs) > 1000);
    // Fig. 2's abstraction: p4 is no action's target (its activation code is invalid).
    let mut fig2 = ControlledAbstraction::new(["p1", "p2", "p3", "p4"]).unwrap();
    fig2.add_transition("p3", "p1", ["p3", "p1", "p2"]).unwrap();
    fig2.add_transition("p3", "p2", ["p3", "p2"]).unwrap();
    fig2.add_transition("p2", "p1", ["p2", "p1"]).unwrap();
    fig2.relax_invariant(Some("p3"), "p2", "p1", ["p3"])
        .unwrap();
    assert!(same_formulas(&fig2) > 0);
}

#[test]
fn auto_is_binary_from_the_threshold() {
    assert_eq!(
        Encoding::Auto.resolve(abstraction::AUTO_BINARY_FROM - 1),
        Encoding::OneHot
    );
    assert_eq!(
        Encoding::Auto.resolve(abstraction::AUTO_BINARY_FROM),
        Encoding::Binary
    );
    assert_eq!(Encoding::OneHot.resolve(1000), Encoding::OneHot);
    assert_eq!(Encoding::Binary.resolve(2), Encoding::Binary);
    for e in [Encoding::OneHot, Encoding::Binary, Encoding::Auto] {
        assert_eq!(Encoding::from_name(e.name()), Some(e));
    }
    assert_eq!(Encoding::from_name("unary"), None);
}

/// Solves `text` over `abs` in both encodings: the same verdict, the same winning region on
/// every well-formed state (sensors and actions of the mission free), each machine checked.
/// Returns the verdict.
fn same_game(abs: &ControlledAbstraction, text: &str, semantics: InitSemantics) -> bool {
    let options = Options {
        semantics,
        exact_winning_region: true,
        ..Options::default()
    };
    let mut solved = Vec::new();
    for encoding in [Encoding::OneHot, Encoding::Binary] {
        let abs = abs.clone().with_encoding(encoding);
        let mission = MissionSpec::parse("m.spec", text, &abs).unwrap();
        let spec = abs.encode(&mission).unwrap();
        let solver = Solver::new(&spec, &options).unwrap();
        if solver.realizable() {
            let strategy = solver.strategy(&spec).unwrap().unwrap();
            gr1::check::check(&spec, &strategy, semantics).unwrap();
            // Every state of the strategy names a region and an action δ_r allows there.
            let layout = Layout::of(&spec, abs.regions()).unwrap();
            for node in &strategy.nodes {
                let i = layout.region_of(&node.state).expect("a region");
                let j = layout.action_of(&node.state).expect("an action");
                assert!(
                    abs.transition(i, j).is_some(),
                    "{encoding:?}: {i} under {j}"
                );
            }
        } else {
            let counter = solver.counter_strategy(&spec).unwrap().unwrap();
            gr1::check::check(&spec, &counter, semantics).unwrap();
        }
        let others: Vec<String> = mission
            .sensors
            .iter()
            .chain(&mission.actions)
            .map(|d| {
                assert!(d.range.is_none(), "Boolean sensors and actions only");
                d.name.clone()
            })
            .collect();
        solved.push((abs, spec, solver, others));
    }
    let realizable = solved[0].2.realizable();
    assert_eq!(realizable, solved[1].2.realizable(), "the same verdict");
    let others = solved[0].3.clone();
    let m = abs.memories().len();
    for (i, j) in moves(abs) {
        for bits in 0..1u32 << (others.len() + m) {
            let s = Situation {
                region: [i; 2],
                action: [j; 2],
                memory: [(0..m).map(|b| bits >> b & 1 == 1).collect(), vec![false; m]],
                other: others
                    .iter()
                    .enumerate()
                    .map(|(k, o)| (o.clone(), [bits >> (m + k) & 1 == 1, false]))
                    .collect(),
            };
            let win: Vec<bool> = solved
                .iter()
                .map(|(abs, spec, solver, _)| solver.is_winning(&values(abs, spec, &s, false)))
                .collect();
            assert_eq!(win[0], win[1], "winning differs at {s:?}");
        }
    }
    realizable
}

fn three_regions() -> (ControlledAbstraction, String) {
    let dir = root().join("examples/three-regions");
    let map = workspace::Map::from_file(dir.join("map.toml")).unwrap();
    let abs = ControlledAbstraction::from_map(&map).unwrap();
    let text = std::fs::read_to_string(dir.join("three-regions.spec")).unwrap();
    (abs, text)
}

fn inspection() -> (ControlledAbstraction, String) {
    let dir = root().join("examples/inspection");
    let map = workspace::Map::from_file(dir.join("inspection.toml")).unwrap();
    let chain = [
        "r1", "target1", "r12", "target2", "r23", "target3", "r34", "target4",
    ];
    let abs = ControlledAbstraction::from_map_regions(&map, &chain).unwrap();
    let text = std::fs::read_to_string(dir.join("inspection.spec")).unwrap();
    (abs, text)
}

#[test]
fn fig1_three_regions_in_both_encodings() {
    let (abs, text) = three_regions();
    assert!(same_game(&abs, &text, InitSemantics::Default));
    // Fig. 1b's adaptation: the robot cannot stay in r2; while heading for r2 it may drift
    // through r3 (feasible), and after r1 the stay in r2 is not implementable (removed).
    let mut adapted = abs.clone();
    adapt(
        &mut adapted,
        &[("r1", "r2", "r2", "r3")],
        &[("r3", "r2", "r2")],
        &[],
    );
    same_game(&adapted, &text, InitSemantics::Default);
    // Removing every stay in r2 makes `always next(r2) -> next(heading(r2))` a trap.
    let mut removed = abs.clone();
    adapt(&mut removed, &[], &[("", "r2", "r2")], &[]);
    same_game(&removed, &text, InitSemantics::Robotics);
}

#[test]
fn inspection_in_both_encodings_before_and_after_the_papers_adaptation() {
    let (abs, text) = inspection();
    assert!(same_game(&abs, &text, InitSemantics::Default));
    // P_fail = {(r12, target1, a_r12)}, feasible with Π̂_inv = {r1, target1, r12} (the
    // original implementation's adaptation), then an infeasible one.
    let mut adapted = abs.clone();
    adapt(&mut adapted, &[("r12", "target1", "r12", "r1")], &[], &[]);
    assert!(same_game(&adapted, &text, InitSemantics::Default));
    // Failed reactive compositions: the strategy waits for completions before switching
    // (still realizable: completions come).
    let mut waiting = adapted.clone();
    adapt(
        &mut waiting,
        &[],
        &[],
        &[
            ("target1", "r12", "target2", "target1"),
            ("", "r12", "target1", "target2"),
        ],
    );
    assert!(same_game(&waiting, &text, InitSemantics::Default));
    adapt(&mut adapted, &[], &[("r23", "target2", "r12")], &[]);
    same_game(&adapted, &text, InitSemantics::Default);
}

#[test]
fn grids_in_both_encodings() {
    for n in [2usize, 3] {
        let names: Vec<String> = (0..n * n)
            .map(|k| format!("c{}_{}", k % n, k / n))
            .collect();
        let mut edges = Vec::new();
        for k in 0..n * n {
            if k % n + 1 < n {
                edges.push((RegionId::new(k), RegionId::new(k + 1)));
            }
            if k + n < n * n {
                edges.push((RegionId::new(k), RegionId::new(k + n)));
            }
        }
        let abs = ControlledAbstraction::topology(names.clone(), &edges).unwrap();
        let last = &names[n * n - 1];
        let text = format!(
            "sensors: alarm\nassumptions:\n  initially c0_0 and not alarm\n  always eventually not alarm\nguarantees:\n  always eventually alarm or c0_0\n  always eventually alarm or {last}\n  always next(alarm) -> not next(heading({last}))\n"
        );
        assert!(same_game(&abs, &text, InitSemantics::Default));
        // A guarantee that cannot hold: never heading for the goal.
        let bad = format!("{text}  always not heading({last})\n");
        assert!(!same_game(&abs, &bad, InitSemantics::Default));
    }
}

#[test]
fn binary_missions_report_the_same_errors() {
    let (abs, _) = three_regions();
    for text in [
        "assumptions:\n  initially next(r1)\n",
        "assumptions:\n  always next(heading(r2))\n",
        "sensors: a_r1\nguarantees:\n  always eventually r1\n",
        "guarantees:\n  always eventually r9\n",
    ] {
        let errors: Vec<String> = [Encoding::OneHot, Encoding::Binary]
            .map(|e| {
                let abs = abs.clone().with_encoding(e);
                MissionSpec::parse("m.spec", text, &abs)
                    .unwrap_err()
                    .to_string()
            })
            .to_vec();
        assert_eq!(errors[0], errors[1], "{text}");
    }
}
