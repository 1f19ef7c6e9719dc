//! The encoding of each equation on the paper's Fig. 2 example (regions π_1..π_4, actions a1,
//! a2), checked by MEANING: every formula is evaluated on every assignment of the current and
//! next values and compared with the paper's formula written as a Rust predicate.

use abstraction::{ControlledAbstraction, Formula, Part, RegionId, Vars};
use gr1::spec::{eval, Section, Spec};

/// Fig. 2a: from π_3 under a1 the robot may cross π_2 (Π_inv = {π_3, π_1, π_2}); from π_3
/// under a2 it goes straight (Π_inv = {π_3, π_2}); from π_2 under a1, Π_inv = {π_2, π_1}.
fn fig2() -> ControlledAbstraction {
    let mut abs = ControlledAbstraction::new(["p1", "p2", "p3", "p4"]).unwrap();
    abs.add_transition("p3", "p1", ["p3", "p1", "p2"]).unwrap();
    abs.add_transition("p3", "p2", ["p3", "p2"]).unwrap();
    abs.add_transition("p2", "p1", ["p2", "p1"]).unwrap();
    abs
}

struct Encoded {
    spec: Spec,
    formulas: Vec<Formula>,
}

fn encode(abs: &ControlledAbstraction) -> Encoded {
    let mut spec = Spec::default();
    let vars: Vars = abs.declare(&mut spec).unwrap();
    let formulas = abs.formulas(&mut spec, &vars);
    Encoded { spec, formulas }
}

/// A valuation of current and next values: bit 2v is v, bit 2v+1 is v'.
struct Val<'a> {
    spec: &'a Spec,
    bits: u64,
}

impl Val<'_> {
    /// The value of `name` (a region `p1`, an activation `a1` for `a_p1`, a memory `m`).
    fn get(&self, name: &str, primed: bool) -> bool {
        let full = match name {
            "a1" => "a_p1",
            "a2" => "a_p2",
            "m" => "m_p3_p2",
            n => n,
        };
        let v = self
            .spec
            .variable(full)
            .unwrap_or_else(|| panic!("no {full}"));
        self.bits >> (2 * v + primed as usize) & 1 == 1
    }
    fn x(&self, n: &str) -> bool {
        self.get(n, false)
    }
    fn nx(&self, n: &str) -> bool {
        self.get(n, true)
    }
}

/// Checks that the conjunction of `roots` means `expected` on every assignment.
fn same_meaning(e: &Encoded, roots: &[gr1::spec::NodeId], expected: impl Fn(&Val) -> bool) {
    assert!(!roots.is_empty(), "no formula selected");
    let n = e.spec.variables.len();
    assert!(n <= 10);
    for bits in 0..(1u64 << (2 * n)) {
        let val = Val {
            spec: &e.spec,
            bits,
        };
        let got = roots.iter().all(|&r| {
            eval(&e.spec.exprs, r, |v, p| {
                bits >> (2 * v + p as usize) & 1 == 1
            })
        });
        assert_eq!(got, expected(&val), "assignment {bits:#b}");
    }
}

fn select(e: &Encoded, part: Part, section: Section, about: &str) -> Vec<gr1::spec::NodeId> {
    e.formulas
        .iter()
        .filter(|f| f.part == part && f.section == section && f.about == about)
        .map(|f| f.root)
        .collect()
}

fn imp(a: bool, b: bool) -> bool {
    !a || b
}

#[test]
fn activations_exist_only_for_action_targets() {
    let e = encode(&fig2());
    let names: Vec<&str> = e.spec.variables.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["p1", "p2", "p3", "p4", "a_p1", "a_p2"]);
    assert_eq!(e.spec.inputs().len(), 4);
}

#[test]
fn eq2_psi_t_next_completion_allows_only_defined_actions() {
    let e = encode(&fig2());
    // ψ_t = □(○π_3 → ○π_a1 ∨ ○π_a2)  (the paper's example)
    let f = select(&e, Part::Transitions, Section::SysTrans, "p3");
    same_meaning(&e, &f, |v| imp(v.nx("p3"), v.nx("a1") || v.nx("a2")));
    // and from π_2 only a1
    let f = select(&e, Part::Transitions, Section::SysTrans, "p2");
    same_meaning(&e, &f, |v| imp(v.nx("p2"), v.nx("a1")));
    // π_1 has no action: being there next is not allowed to the system at all
    let f = select(&e, Part::Transitions, Section::SysTrans, "p1");
    same_meaning(&e, &f, |v| !v.nx("p1"));
    // the same at the first state, over current values
    let f = select(&e, Part::Transitions, Section::SysInit, "p3");
    same_meaning(&e, &f, |v| imp(v.x("p3"), v.x("a1") || v.x("a2")));
}

#[test]
fn eq3_psi_tc_invariants() {
    let e = encode(&fig2());
    // □(π_3 ∧ π_a1 → ○π_3 ∨ ○π_1 ∨ ○π_2)
    let f = select(&e, Part::Invariant, Section::EnvTrans, "p3, a_p1");
    same_meaning(&e, &f, |v| {
        imp(
            v.x("p3") && v.x("a1"),
            v.nx("p3") || v.nx("p1") || v.nx("p2"),
        )
    });
    // □(π_3 ∧ π_a2 → ○π_3 ∨ ○π_2)
    let f = select(&e, Part::Invariant, Section::EnvTrans, "p3, a_p2");
    same_meaning(&e, &f, |v| {
        imp(v.x("p3") && v.x("a2"), v.nx("p3") || v.nx("p2"))
    });
    // □(π_2 ∧ π_a1 → ○π_2 ∨ ○π_1)
    let f = select(&e, Part::Invariant, Section::EnvTrans, "p2, a_p1");
    same_meaning(&e, &f, |v| {
        imp(v.x("p2") && v.x("a1"), v.nx("p2") || v.nx("p1"))
    });
    // exactly the paper's three conjuncts
    assert_eq!(
        e.formulas
            .iter()
            .filter(|f| f.part == Part::Invariant)
            .count(),
        3
    );
}

#[test]
fn eq4_psi_g_fairness() {
    let e = encode(&fig2());
    // □◇((π_a1 ∧ ○(π_1 ∨ ¬π_a1)) ∨ (π_a2 ∧ ○(π_2 ∨ ¬π_a2)))
    let f = select(&e, Part::Fairness, Section::EnvLiveness, "");
    same_meaning(&e, &f, |v| {
        (v.x("a1") && (v.nx("p1") || !v.nx("a1"))) || (v.x("a2") && (v.nx("p2") || !v.nx("a2")))
    });
    assert_eq!(e.spec.env_liveness.len(), 0, "formulas() does not push");
}

#[test]
fn mutual_exclusion_of_completions_and_activations() {
    let e = encode(&fig2());
    let one = |xs: [bool; 4]| xs.iter().filter(|&&b| b).count() == 1;
    let f = select(&e, Part::CompletionMutex, Section::EnvTrans, "");
    same_meaning(&e, &f, |v| {
        one([v.nx("p1"), v.nx("p2"), v.nx("p3"), v.nx("p4")])
    });
    let f = select(&e, Part::CompletionMutex, Section::EnvInit, "");
    same_meaning(&e, &f, |v| {
        one([v.x("p1"), v.x("p2"), v.x("p3"), v.x("p4")])
    });
    let f = select(&e, Part::ActivationMutex, Section::SysTrans, "");
    same_meaning(&e, &f, |v| v.nx("a1") != v.nx("a2"));
    let f = select(&e, Part::ActivationMutex, Section::SysInit, "");
    same_meaning(&e, &f, |v| v.x("a1") != v.x("a2"));
}

#[test]
fn staying_put_is_the_self_loop_invariant() {
    // The topology graph of Fig. 2's regions in a chain p1 - p2 - p3, plus self-loops.
    let r = RegionId::new;
    let edges = [(r(0), r(1)), (r(1), r(2))];
    let abs = ControlledAbstraction::topology(["p1", "p2", "p3"], &edges).unwrap();
    let e = encode(&abs);
    let f = select(&e, Part::StayPut, Section::EnvTrans, "p2, a_p2");
    same_meaning(&e, &f, |v| {
        imp(v.x("p2") && v.get("a_p2", false), v.nx("p2"))
    });
    // topology graph: Π_inv(π_i, π_aj) = {π_i, π_j}
    let f = select(&e, Part::Invariant, Section::EnvTrans, "p2, a_p3");
    same_meaning(&e, &f, |v| {
        imp(v.x("p2") && v.get("a_p3", false), v.nx("p2") || v.nx("p3"))
    });
}

/// P_fail = {(π_3, π_2, π_a1)}, feasible: coming from π_3 into π_2, the move toward π_1 may
/// swing back through π_3: Π̂_inv(π_2, π_a1 | π_3) = {π_1, π_2, π_3}.
fn fig2_relaxed() -> (ControlledAbstraction, abstraction::Adaptation) {
    let mut abs = fig2();
    let added = abs.relax_invariant(Some("p3"), "p2", "p1", ["p3"]).unwrap();
    (abs, added)
}

#[test]
fn eq7_memory_update() {
    let (abs, added) = fig2_relaxed();
    assert_eq!(added.memory.as_deref(), Some("m_p3_p2"));
    assert!(added.new_memory);
    let e = encode(&abs);
    // □((○π_3 ∨ y_m3) ∧ ○(π_3 ∨ π_2) ↔ ○y_m3)
    let f = select(&e, Part::MemoryUpdate, Section::SysTrans, "m_p3_p2");
    same_meaning(&e, &f, |v| {
        ((v.nx("p3") || v.x("m")) && (v.nx("p3") || v.nx("p2"))) == v.nx("m")
    });
    // the memory starts as "in π_3"
    let f = select(&e, Part::MemoryUpdate, Section::SysInit, "m_p3_p2");
    same_meaning(&e, &f, |v| v.x("m") == v.x("p3"));
}

#[test]
fn eq7_memory_tracks_the_predecessor_along_a_run() {
    let (abs, _) = fig2_relaxed();
    let e = encode(&abs);
    let upd = select(&e, Part::MemoryUpdate, Section::SysTrans, "m_p3_p2")[0];
    let p = |n: &str| e.spec.variable(n).unwrap();
    let m = p("m_p3_p2");
    // regions visited, one per step: start in π_3, move to π_2, stay, go to π_1, π_2 again.
    let run = ["p3", "p2", "p2", "p1", "p2"];
    let mut y = true; // initially y ↔ π_3
    let mut memory = vec![y];
    for w in run.windows(2) {
        // the unique next value allowed by the update
        let next: Vec<bool> = [false, true]
            .into_iter()
            .filter(|&y1| {
                eval(&e.spec.exprs, upd, |v, primed| {
                    if v == m {
                        if primed {
                            y1
                        } else {
                            y
                        }
                    } else {
                        let region = if primed { w[1] } else { w[0] };
                        v == p(region)
                    }
                })
            })
            .collect();
        assert_eq!(next.len(), 1);
        y = next[0];
        memory.push(y);
    }
    // y ∧ π_2 holds exactly while the robot is in π_2 having come from π_3
    assert_eq!(memory, [true, true, true, false, false]);
}

#[test]
fn eq7_conditioned_invariant_relaxes_only_the_path_from_the_predecessor() {
    let (abs, added) = fig2_relaxed();
    assert_eq!(
        added.to_string(),
        "relaxed Π̂_inv(p2, a_p1 | p3) = {p1, p2, p3} (was {p1, p2}); new memory m_p3_p2"
    );
    let e = encode(&abs);
    // □(y_m3 ∧ π_2 ∧ π_a1 → ○π_1 ∨ ○π_2 ∨ ○π_3)
    let f = select(
        &e,
        Part::ConditionedInvariant,
        Section::EnvTrans,
        "p2, a_p1 | p3",
    );
    same_meaning(&e, &f, |v| {
        imp(
            v.x("m") && v.x("p2") && v.x("a1"),
            v.nx("p1") || v.nx("p2") || v.nx("p3"),
        )
    });
    // All ENV_TRANS constraints of the move (π_2, π_a1) together: ○π_3 is possible exactly
    // after coming from π_3; otherwise the topology invariant {π_2, π_1} still holds.
    let mut f = select(&e, Part::Invariant, Section::EnvTrans, "p2, a_p1");
    f.extend(select(
        &e,
        Part::ConditionedInvariant,
        Section::EnvTrans,
        "p2, a_p1 | p3",
    ));
    same_meaning(&e, &f, |v| {
        let allowed = if v.x("m") {
            v.nx("p1") || v.nx("p2") || v.nx("p3")
        } else {
            v.nx("p1") || v.nx("p2")
        };
        imp(v.x("p2") && v.x("a1"), allowed)
    });
    // other moves are untouched
    let f = select(&e, Part::Invariant, Section::EnvTrans, "p3, a_p2");
    same_meaning(&e, &f, |v| {
        imp(v.x("p3") && v.x("a2"), v.nx("p3") || v.nx("p2"))
    });
}

#[test]
fn eq8_removed_transition_leaves_the_fairness_only_on_its_path() {
    let mut abs = fig2();
    let removed = abs.remove_transition(Some("p3"), "p2", "p1").unwrap();
    assert_eq!(
        removed.to_string(),
        "removed δ_r(p2, a_p1) after p3 from the fairness assumption; new memory m_p3_p2"
    );
    let e = encode(&abs);
    let f = select(&e, Part::Fairness, Section::EnvLiveness, "");
    same_meaning(&e, &f, |v| {
        (v.x("a1") && !(v.x("m") && v.x("p2")) && (v.nx("p1") || !v.nx("a1")))
            || (v.x("a2") && (v.nx("p2") || !v.nx("a2")))
    });
    // the invariant still bounds where the robot may go meanwhile
    let f = select(&e, Part::Invariant, Section::EnvTrans, "p2, a_p1");
    same_meaning(&e, &f, |v| {
        imp(v.x("p2") && v.x("a1"), v.nx("p2") || v.nx("p1"))
    });
    // the system may no longer activate the move on that path (next state)
    let f = select(&e, Part::Removed, Section::SysTrans, "p2, a_p1 | p3");
    same_meaning(&e, &f, |v| !(v.nx("m") && v.nx("p2") && v.nx("a1")));
    assert!(select(&e, Part::Removed, Section::SysInit, "p2, a_p1 | p3").is_empty());
    // removing again changes nothing
    let again = abs.remove_transition(Some("p3"), "p2", "p1").unwrap();
    assert!(matches!(
        again.kind,
        abstraction::AdaptationKind::Removed { already: true }
    ));
    assert!(!again.new_memory);
}

#[test]
fn eq8_without_predecessor_removes_the_move_everywhere() {
    let mut abs = fig2();
    abs.remove_transition(None::<&str>, "p3", "p2").unwrap();
    assert!(abs.memories().is_empty());
    let e = encode(&abs);
    let f = select(&e, Part::Fairness, Section::EnvLiveness, "");
    same_meaning(&e, &f, |v| {
        (v.x("a1") && (v.nx("p1") || !v.nx("a1")))
            || (v.x("a2") && !v.x("p3") && (v.nx("p2") || !v.nx("a2")))
    });
    let f = select(&e, Part::Removed, Section::SysTrans, "p3, a_p2");
    same_meaning(&e, &f, |v| !(v.nx("p3") && v.nx("a2")));
    let f = select(&e, Part::Removed, Section::SysInit, "p3, a_p2");
    same_meaning(&e, &f, |v| !(v.x("p3") && v.x("a2")));
}

#[test]
fn relaxation_without_predecessor_replaces_the_invariant() {
    let mut abs = fig2();
    let a = abs
        .relax_invariant(None::<&str>, "p3", "p2", ["p4"])
        .unwrap();
    assert!(a.memory.is_none());
    let e = encode(&abs);
    let f = select(&e, Part::Invariant, Section::EnvTrans, "p3, a_p2");
    same_meaning(&e, &f, |v| {
        imp(
            v.x("p3") && v.x("a2"),
            v.nx("p2") || v.nx("p3") || v.nx("p4"),
        )
    });
}

/// A failed reactive composition: in p3 with a1 active, no switch to a2 before the
/// completion (π_3 still holds next), whatever the predecessor; after a predecessor, only on
/// its memory. Switches at a completion, and the other direction, stay allowed.
#[test]
fn waits_forbids_only_the_mid_flight_switch() {
    let mut abs = fig2();
    let w = abs
        .wait_for_completion(None::<&str>, "p3", "p1", "p2")
        .unwrap();
    assert_eq!(
        w.to_string(),
        "a_p1 waits for its completion in p3 before a switch to a_p2"
    );
    let e = encode(&abs);
    let f = select(&e, Part::Waits, Section::SysTrans, "p3, a_p1 → a_p2");
    same_meaning(&e, &f, |v| {
        !(v.x("p3") && v.x("a1") && v.nx("p3") && v.nx("a2"))
    });
    let again = abs
        .wait_for_completion(None::<&str>, "p3", "p1", "p2")
        .unwrap();
    assert!(matches!(
        again.kind,
        abstraction::AdaptationKind::Waits { already: true, .. }
    ));
    let mut abs = fig2();
    let w = abs
        .wait_for_completion(Some("p1"), "p3", "p2", "p1")
        .unwrap();
    assert_eq!((w.memory.as_deref(), w.new_memory), (Some("m_p1_p3"), true));
    let e = encode(&abs);
    let f = select(&e, Part::Waits, Section::SysTrans, "p3, a_p2 → a_p1 | p1");
    same_meaning(&e, &f, |v| {
        !(v.x("m_p1_p3") && v.x("p3") && v.x("a2") && v.nx("p3") && v.nx("a1"))
    });
    // Only between actions of the region.
    let e = abs
        .wait_for_completion(None::<&str>, "p2", "p1", "p3")
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "the abstraction has no transition from `p2` under the action toward `p3`"
    );
}

#[test]
fn adaptation_errors() {
    let mut abs = fig2();
    let e = abs
        .relax_invariant(Some("p3"), "p1", "p2", ["p3"])
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "the abstraction has no transition from `p1` under the action toward `p2`"
    );
    let e = abs
        .relax_invariant(Some("p9"), "p2", "p1", ["p3"])
        .unwrap_err();
    assert_eq!(e.to_string(), "unknown region `p9`");
    let e = abs
        .relax_invariant(Some("p3"), "p2", "p1", ["nowhere"])
        .unwrap_err();
    assert_eq!(e.to_string(), "unknown region `nowhere`");
    assert!(abs.memories().is_empty(), "failed updates change nothing");
    assert!(ControlledAbstraction::new(["a", "a"]).is_err());
    assert!(ControlledAbstraction::new(["next"]).is_err());
}

/// Region names with underscores can spell the same memory name for two pairs: m_a_b_c is
/// (a, b_c) and (a_b, c). The second one gets a suffix, so the two memories stay distinct.
#[test]
fn memory_names_stay_distinct() {
    let r = RegionId::new;
    let edges = [(r(0), r(1)), (r(2), r(3))];
    let mut abs = ControlledAbstraction::topology(["a", "b_c", "a_b", "c"], &edges).unwrap();
    abs.relax_invariant(Some("a"), "b_c", "b_c", ["a"]).unwrap();
    abs.relax_invariant(Some("a_b"), "c", "c", ["a_b"]).unwrap();
    let names: Vec<&str> = abs.memories().iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["m_a_b_c", "m_a_b_c_2"]);
}
