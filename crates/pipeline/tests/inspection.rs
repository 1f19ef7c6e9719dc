//! The paper's inspection task: the encoding of `examples/inspection` against the hand-written
//! encoding of the original implementation (`tests/data/original_adapted.slugsin`, from
//! `shared/examples/inspection/`), before and after the adaptation P_fail = {(r12, target1, a_r12)}.
//!
//! The original names completions `Xc` and activations `X`; here they are `X` and `a_X`, and
//! the memory `y1` is `m_r12_target1`. States are compared on the shared variables over every
//! well-formed state (one completion, one activation that δ_r allows there, any sensors, any
//! memory value): the states any run is in. The original leaves the first state free of the
//! mutual exclusions (it constrains only the primed values), so states outside that set are
//! initial there but not here.

use abstraction::ControlledAbstraction;
use gr1::spec::{eval, Section, Spec};
use gr1::symbolic::{Options, Solver};
use pipeline::Mission;
use std::path::PathBuf;

const CHAIN: [&str; 8] = [
    "r1", "target1", "r12", "target2", "r23", "target3", "r34", "target4",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The example, in the one-hot encoding the original implementation uses (the binary one is
/// compared with it in `abstraction`'s tests).
fn mission() -> Mission {
    let mut m = Mission::load(root().join("examples/inspection")).unwrap();
    m.abstraction.set_encoding(abstraction::Encoding::OneHot);
    m
}

fn original(adapted: bool) -> Spec {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/original_adapted.slugsin");
    let mut text = std::fs::read_to_string(path).unwrap();
    if !adapted {
        // "Remove those two lines and y1 and you have the un-adapted encoding."
        for line in [
            "| ! & & y1 target1c r12 | | r1c' target1c' r12c'\n",
            "| & ! & | r12c' y1 | r12c' target1c' ! y1' & & | r12c' y1 | r12c' target1c' y1'\n",
            "y1\n",
        ] {
            assert!(text.contains(line));
            text = text.replacen(line, "", 1);
        }
    }
    gr1::parse::slugsin::parse_str("original_adapted.slugsin", &text).unwrap()
}

fn solve(spec: &Spec) -> Solver {
    let options = Options {
        exact_winning_region: true,
        ..Options::default()
    };
    Solver::new(spec, &options).unwrap()
}

/// The original's name of one of our variables.
fn original_name(ours: &str) -> String {
    if let Some(r) = ours.strip_prefix("a_") {
        r.to_string()
    } else if ours == "m_r12_target1" {
        "y1".into()
    } else if CHAIN.contains(&ours) {
        format!("{ours}c")
    } else {
        ours.into()
    }
}

/// θe ∧ θs at a state.
fn initial(spec: &Spec, values: &[bool]) -> bool {
    [Section::EnvInit, Section::SysInit].iter().all(|&s| {
        spec.section(s)
            .iter()
            .all(|c| eval(&spec.exprs, c.root, |v, _| values[v]))
    })
}

/// Compares the winning regions, and the winning initial states, of our spec and the
/// original's over all well-formed states. Returns the number of states compared.
fn compare(abs: &ControlledAbstraction, ours: &Spec, theirs: &Spec, same_init: bool) -> usize {
    let (so, st) = (solve(ours), solve(theirs));
    assert!(so.realizable() && st.realizable());
    assert_eq!(ours.variables.len(), theirs.variables.len());
    // our variable index → theirs
    let map: Vec<usize> = ours
        .variables
        .iter()
        .map(|v| {
            let n = original_name(&v.name);
            theirs
                .variable(&n)
                .unwrap_or_else(|| panic!("the original has no `{n}`"))
        })
        .collect();
    let var = |n: &str| ours.variable(n).unwrap();
    let memory = ours.variable("m_r12_target1");
    let mut compared = 0;
    let mut losing = 0;
    for defects in 0..16u32 {
        for i in abs.region_ids() {
            let region = abs.name(i);
            for &j in abs.actions(i) {
                let mut init_ours = [false; 2];
                let mut init_theirs = [false; 2];
                for m in [false, true] {
                    if memory.is_none() && m {
                        continue;
                    }
                    let mut vo = vec![false; ours.variables.len()];
                    for d in 0..4 {
                        vo[var(&format!("defect{}", d + 1))] = defects >> d & 1 == 1;
                    }
                    vo[var(region)] = true;
                    vo[var(&format!("a_{}", abs.name(j)))] = true;
                    if let Some(mv) = memory {
                        vo[mv] = m;
                    }
                    let mut vt = vec![false; theirs.variables.len()];
                    for (o, &t) in map.iter().enumerate() {
                        vt[t] = vo[o];
                    }
                    let (wo, wt) = (so.is_winning(&vo), st.is_winning(&vt));
                    losing += usize::from(!wo);
                    assert_eq!(
                        wo,
                        wt,
                        "winning differs at {region}, a_{}, defects {defects:04b}, memory {m}",
                        abs.name(j)
                    );
                    init_ours[m as usize] = wo && initial(ours, &vo);
                    init_theirs[m as usize] = wt && initial(theirs, &vt);
                    compared += 1;
                }
                if same_init {
                    // winning initial states, the memory (not a mission variable) quantified
                    assert_eq!(
                        init_ours.iter().any(|&b| b),
                        init_theirs.iter().any(|&b| b),
                        "initial winning differs at {region}, a_{}, defects {defects:04b}",
                        abs.name(j)
                    );
                }
            }
        }
    }
    // On this mission the system wins from every well-formed state, in both encodings.
    assert_eq!(losing, 0);
    compared
}

/// The example's mission with the original's initial conditions instead of "start in r1 with
/// no defect": not in r23, target3, r34, target4, and not heading there.
fn with_original_init(m: &Mission, abs: &ControlledAbstraction) -> Spec {
    let text = std::fs::read_to_string(&m.spec_file).unwrap();
    let line = "  initially r1 and not (defect1 or defect2 or defect3 or defect4)\n";
    assert!(text.contains(line));
    let text = text.replacen(
        line,
        "  initially not (r23 or target3 or r34 or target4)\n",
        1,
    ) + "  initially not (heading(r23) or heading(target3) or heading(r34) or heading(target4))\n";
    let spec = abstraction::MissionSpec::parse("original-init.spec", &text, abs).unwrap();
    abs.encode(&spec).unwrap()
}

#[test]
fn unadapted_inspection_is_realizable() {
    let m = mission();
    assert_eq!(m.abstraction.regions(), CHAIN);
    let spec = m.encode(&m.abstraction).unwrap();
    assert!(Solver::new(&spec, &Options::default())
        .unwrap()
        .realizable());
    // and written as .slugsin it reads back to the same verdict
    let text = gr1::write::slugsin(&spec);
    let back = gr1::parse::slugsin::parse_str("inspection.slugsin", &text).unwrap();
    assert!(Solver::new(&back, &Options::default())
        .unwrap()
        .realizable());
}

#[test]
fn unadapted_inspection_matches_the_original_without_its_adaptation() {
    let m = mission();
    let theirs = original(false);
    let ours = m.encode(&m.abstraction).unwrap();
    let n = compare(&m.abstraction, &ours, &theirs, false);
    assert_eq!(n, 16 * (2 * 2 + 6 * 3));
    let ours = with_original_init(&m, &m.abstraction);
    compare(&m.abstraction, &ours, &theirs, true);
}

#[test]
fn adapted_inspection_matches_the_original() {
    let m = mission();
    let mut abs = m.abstraction.clone();
    let added = abs
        .relax_invariant(Some("r12"), "target1", "r12", ["r1", "target1", "r12"])
        .unwrap();
    assert_eq!(
        added.to_string(),
        "relaxed Π̂_inv(target1, a_r12 | r12) = {r1, target1, r12} (was {target1, r12}); new memory m_r12_target1"
    );
    let theirs = original(true);
    let ours = m.encode(&abs).unwrap();
    let n = compare(&abs, &ours, &theirs, false);
    assert_eq!(n, 2 * 16 * (2 * 2 + 6 * 3));
    let ours = with_original_init(&m, &abs);
    compare(&abs, &ours, &theirs, true);
}
