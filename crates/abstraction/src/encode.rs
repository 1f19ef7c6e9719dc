//! The LTL encoding of a [`ControlledAbstraction`] (paper Sec. III and IV-B 3) into GR(1):
//!
//! φ' = (φ_e ∧ ψ_tc ∧ ψ_g) → (φ_s ∧ ψ_t)
//!
//! | part | formula | section |
//! |---|---|---|
//! | [`Part::CompletionMutex`] | exactly one π_i holds | `ENV_INIT`, `ENV_TRANS` (primed) |
//! | [`Part::ActivationMutex`] | exactly one π_aj holds | `SYS_INIT`, `SYS_TRANS` (primed) |
//! | [`Part::Transitions`], eq. (2) ψ_t | □(○π_i → ∨_{δ_r(π_i,π_aj)≠∅} ○π_aj) | `SYS_TRANS`; its unprimed copy in `SYS_INIT` covers the first state |
//! | [`Part::Invariant`], eq. (3) ψ_tc | □(π_i ∧ π_aj → ∨_{π_ℓ∈Π_inv(π_i,π_aj)} ○π_ℓ), i ≠ j | `ENV_TRANS` |
//! | [`Part::StayPut`], eq. (3) for the self-loop | □(π_i ∧ π_ai → ○π_i) | `ENV_TRANS` |
//! | [`Part::Fairness`], eqs. (4), (8) ψ_g | □◇ ∨_k (π_ak ∧ ¬B_k ∧ ○(π_k ∨ ¬π_ak)) | `ENV_LIVENESS` |
//! | [`Part::MemoryUpdate`], eq. (7) first conjunct | □((○π_i ∨ y_m) ∧ ○(π_i ∨ π_j) ↔ ○y_m); initially y_m ↔ π_i | `SYS_TRANS`, `SYS_INIT` |
//! | [`Part::ConditionedInvariant`], eq. (7) second conjunct | □(y_m ∧ π_j ∧ π_ak → ∨_{π_ℓ∈Π̂_inv(π_j,π_ak∣π_i)} ○π_ℓ) | `ENV_TRANS` |
//! | [`Part::Removed`], a removed transition leaves δ_r | □¬(○(y_m ∧ π_j) ∧ ○π_ak) (without y_m when π_i is `True`) | `SYS_TRANS` (and `SYS_INIT` without y_m) |
//!
//! Two readings of the paper are made precise here:
//!
//! - Eq. (7) *relaxes* the invariant on the path π_i, π_j, π_k. Added as a plain conjunct next
//!   to (3) it would change nothing (it is implied by (3), whose disjunction is smaller), so
//!   the (3) conjunct of (π_j, π_ak) is guarded by ¬y_m for each memory that conditions it:
//!   □(π_j ∧ π_ak ∧ ¬y_m → ∨ Π_inv). With pred `None` (the paper's `True`) Π̂_inv replaces
//!   Π_inv outright. On the paper's inspection spec both readings give the same verdict and
//!   winning region (see the crate's tests), but only this one lets the planner's new
//!   controller be used.
//! - Eq. (8) keeps every disjunct of (4) except on the failed paths: B_k is the disjunction of
//!   y_m ∧ π_j over the removed triples (π_i, π_j, π_ak) (just π_j when π_i is `None`).
//!
//! The memory y_m of (π_i, π_j) starts as π_i: the robot that starts in r_i has "come from"
//! r_i, so the first move out of r_i is conditioned like any other.
//!
//! Variable names: the completion of region `r` is `r`, its activation `a_r`, and the
//! memory for (π_i, π_j) is `m_<i>_<j>`.

use crate::error::MissionError;
use crate::lang::MissionSpec;
use crate::model::{ControlledAbstraction, RegionId, Transition};
use gr1::spec::{ExprArena, NodeId, Section, SourceLoc, Spec, VarId, VarKind};

/// The name of the activation proposition π_ar of region `r`.
pub fn activation_name(region: &str) -> String {
    format!("a_{region}")
}

/// Which part of the encoding a formula is (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Part {
    /// Completions are mutually exclusive and one holds.
    CompletionMutex,
    /// Activations are mutually exclusive and one holds.
    ActivationMutex,
    /// Eq. (2), ψ_t.
    Transitions,
    /// Eq. (3), ψ_tc, for a move between two regions.
    Invariant,
    /// Eq. (3), ψ_tc, for the self-loop: the completion persists while its own activation is
    /// held.
    StayPut,
    /// Eq. (4) ψ_g, restricted by eq. (8).
    Fairness,
    /// Eq. (7), first conjunct: the update of a memory proposition.
    MemoryUpdate,
    /// Eq. (7), second conjunct: a conditioned invariant Π̂_inv.
    ConditionedInvariant,
    /// The infeasible case of Sec. IV-B 3: a removed transition may no longer be activated
    /// (after its predecessor), so a strategy cannot rest on a controller that does not exist.
    Removed,
}

/// One formula of the encoding.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Formula {
    /// What it encodes.
    pub part: Part,
    /// Where it goes.
    pub section: Section,
    /// The formula in the spec's arena.
    pub root: NodeId,
    /// The regions it is about, e.g. `r3, a_r1` (for reports and tests).
    pub about: String,
}

/// The spec variables of an abstraction (see [`ControlledAbstraction::declare`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Vars {
    /// π_i for each region.
    pub completion: Vec<VarId>,
    /// π_ai for each region that some action leads to.
    pub activation: Vec<Option<VarId>>,
    /// y_m for each of [`ControlledAbstraction::memories`].
    pub memory: Vec<VarId>,
}

impl ControlledAbstraction {
    /// Declares the completion propositions (inputs), the activation and memory propositions
    /// (outputs) in `spec`. Fails on a name already declared.
    pub fn declare(&self, spec: &mut Spec) -> Result<Vars, gr1::spec::DuplicateVariable> {
        let completion = self
            .regions()
            .iter()
            .map(|r| spec.add_variable(r.clone(), VarKind::Input))
            .collect::<Result<Vec<_>, _>>()?;
        let targets = self.action_targets();
        let mut activation = vec![None; self.regions().len()];
        for &j in &targets {
            activation[j.index()] =
                Some(spec.add_variable(activation_name(self.name(j)), VarKind::Output)?);
        }
        let memory = self
            .memories()
            .iter()
            .map(|m| spec.add_variable(m.name.clone(), VarKind::Output))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Vars {
            completion,
            activation,
            memory,
        })
    }

    /// Every formula of the encoding, built in `spec.exprs` (not pushed).
    pub fn formulas(&self, spec: &mut Spec, vars: &Vars) -> Vec<Formula> {
        let a = &mut spec.exprs;
        let mut out = Vec::new();
        let mut add = |part, section, root, about: String| {
            out.push(Formula {
                part,
                section,
                root,
                about,
            })
        };
        // π_i and π_ai as spec variables.
        let completion = |i: RegionId| vars.completion[i.index()];
        let act =
            |j: RegionId| vars.activation[j.index()].expect("action target has an activation");
        // Mutual exclusion (exactly one), like the original spec writes it.
        let completions: Vec<VarId> = vars.completion.clone();
        let activations: Vec<VarId> = vars.activation.iter().flatten().copied().collect();
        for (part, vs, init, trans) in [
            (
                Part::CompletionMutex,
                &completions,
                Section::EnvInit,
                Section::EnvTrans,
            ),
            (
                Part::ActivationMutex,
                &activations,
                Section::SysInit,
                Section::SysTrans,
            ),
        ] {
            if vs.is_empty() {
                continue;
            }
            for (section, primed) in [(init, false), (trans, true)] {
                for f in exactly_one(a, vs, primed) {
                    add(part, section, f, String::new());
                }
            }
        }
        // (2) ψ_t, and its first-state copy.
        for i in self.region_ids() {
            for (section, primed) in [(Section::SysTrans, true), (Section::SysInit, false)] {
                let here = a.var(completion(i), primed);
                let acts: Vec<NodeId> = self
                    .actions(i)
                    .iter()
                    .map(|&j| a.var(act(j), primed))
                    .collect();
                let any = a.or_all(acts);
                let f = a.implies(here, any);
                add(Part::Transitions, section, f, self.name(i).to_string());
            }
        }
        // (3) ψ_tc and staying put, guarded by the memories of their conditioned invariants.
        let transitions: Vec<((RegionId, RegionId), Vec<RegionId>)> = self
            .transitions()
            .map(|(k, s)| (k, s.iter().copied().collect()))
            .collect();
        for ((i, j), inv) in transitions {
            let base: Vec<RegionId> = self
                .conditioned_invariant(None, i, j)
                .map(|s| s.iter().copied().collect())
                .unwrap_or(inv);
            let guards: Vec<NodeId> = self
                .conditioned_invariants()
                .filter_map(|(t, _)| match t.pred {
                    Some(p) if t.region == i && t.action == j => Some(p),
                    _ => None,
                })
                .map(|p| {
                    let m = self.memory_index(p, i);
                    let y = a.var(vars.memory[m], false);
                    a.not(y)
                })
                .collect();
            let here = a.var(completion(i), false);
            let go = a.var(act(j), false);
            let mut lhs = a.and(here, go);
            for g in guards {
                lhs = a.and(lhs, g);
            }
            let rhs = next_in(a, vars, &base);
            let f = a.implies(lhs, rhs);
            let part = if i == j {
                Part::StayPut
            } else {
                Part::Invariant
            };
            let about = format!("{}, {}", self.name(i), activation_name(self.name(j)));
            add(part, Section::EnvTrans, f, about);
        }
        // (7), second conjunct.
        let conditioned: Vec<(Transition, Vec<RegionId>)> = self
            .conditioned_invariants()
            .map(|(k, s)| (k, s.iter().copied().collect()))
            .collect();
        for (
            Transition {
                pred: p,
                region: j,
                action: k,
            },
            set,
        ) in conditioned
        {
            let Some(p) = p else { continue };
            let y = a.var(vars.memory[self.memory_index(p, j)], false);
            let here = a.var(completion(j), false);
            let go = a.var(act(k), false);
            let l1 = a.and(y, here);
            let lhs = a.and(l1, go);
            let rhs = next_in(a, vars, &set);
            let f = a.implies(lhs, rhs);
            let about = format!(
                "{}, {} | {}",
                self.name(j),
                activation_name(self.name(k)),
                self.name(p)
            );
            add(Part::ConditionedInvariant, Section::EnvTrans, f, about);
        }
        // (7), first conjunct, and the memory's first value.
        for (m, mem) in self.memories().iter().enumerate() {
            let y = a.var(vars.memory[m], false);
            let y1 = a.var(vars.memory[m], true);
            let pi1 = a.var(completion(mem.pred), true);
            let pj1 = a.var(completion(mem.region), true);
            let set_or_keep = a.or(pi1, y);
            let stay = a.or(pi1, pj1);
            let body = a.and(set_or_keep, stay);
            let f = a.iff(body, y1);
            add(Part::MemoryUpdate, Section::SysTrans, f, mem.name.clone());
            let pi = a.var(completion(mem.pred), false);
            let f0 = a.iff(y, pi);
            add(Part::MemoryUpdate, Section::SysInit, f0, mem.name.clone());
        }
        // Removed transitions leave δ_r: □¬(○(y_m ∧ π_j) ∧ ○π_ak), and its first-state copy
        // when the removal holds whatever the predecessor. Without this a strategy could keep
        // activating a controller that cannot complete and win only because the fairness
        // assumption (8) is then violated.
        let removed: Vec<Transition> = self.removed_transitions().collect();
        for Transition {
            pred: p,
            region: j,
            action: k,
        } in removed
        {
            let sections: &[(Section, bool)] = match p {
                Some(_) => &[(Section::SysTrans, true)],
                None => &[(Section::SysTrans, true), (Section::SysInit, false)],
            };
            for &(section, primed) in sections {
                let here = a.var(completion(j), primed);
                let cond = match p {
                    Some(p) => {
                        let y = a.var(vars.memory[self.memory_index(p, j)], primed);
                        a.and(y, here)
                    }
                    None => here,
                };
                let go = a.var(act(k), primed);
                let both = a.and(cond, go);
                let f = a.not(both);
                let about = format!(
                    "{}, {}{}",
                    self.name(j),
                    activation_name(self.name(k)),
                    p.map(|p| format!(" | {}", self.name(p)))
                        .unwrap_or_default()
                );
                add(Part::Removed, section, f, about);
            }
        }
        // (4) restricted by (8).
        let mut disjuncts = Vec::new();
        for k in self.action_targets() {
            let go = a.var(act(k), false);
            let go1 = a.var(act(k), true);
            let done = a.var(completion(k), true);
            let quit = a.not(go1);
            let progress = a.or(done, quit);
            let mut d = a.and(go, progress);
            let blocked: Vec<NodeId> = self
                .removed_transitions()
                .filter(|t| t.action == k)
                .map(
                    |Transition {
                         pred: p, region: j, ..
                     }| {
                        let here = a.var(completion(j), false);
                        match p {
                            Some(p) => {
                                let y = a.var(vars.memory[self.memory_index(p, j)], false);
                                a.and(y, here)
                            }
                            None => here,
                        }
                    },
                )
                .collect();
            if !blocked.is_empty() {
                let b = a.or_all(blocked);
                let nb = a.not(b);
                d = a.and(d, nb);
            }
            disjuncts.push(d);
        }
        if !disjuncts.is_empty() {
            let f = a.or_all(disjuncts);
            add(Part::Fairness, Section::EnvLiveness, f, String::new());
        }
        out
    }

    fn memory_index(&self, pred: RegionId, region: RegionId) -> usize {
        self.memories()
            .iter()
            .position(|m| m.pred == pred && m.region == region)
            .expect("every adaptation with a predecessor has its memory")
    }

    /// Pushes every formula of the encoding into `spec` (its variables declared by
    /// [`ControlledAbstraction::declare`]).
    pub fn encode_into(&self, spec: &mut Spec, vars: &Vars) {
        for f in self.formulas(spec, vars) {
            spec.push(f.section, f.root, SourceLoc::default());
        }
    }

    /// The GR(1) spec of `mission` over this abstraction: the mission's sensors, actions and
    /// statements, plus the encoding (see the module docs).
    ///
    /// ```
    /// use abstraction::{ControlledAbstraction, MissionSpec, RegionId};
    /// use gr1::symbolic::{Options, Solver};
    /// let r = RegionId::new;
    /// let edges = [(r(0), r(1)), (r(0), r(2)), (r(1), r(2))];
    /// let abs = ControlledAbstraction::topology(["r1", "r2", "r3"], &edges).unwrap();
    /// let mission = MissionSpec::parse("fig1.spec", "\
    /// sensors: person
    /// assumptions:
    ///   initially r1
    ///   always next(not r1) -> next(not person)
    ///   always eventually not person
    /// guarantees:
    ///   initially heading(r1)
    ///   always heading(r1) and next(r1 and person) -> next(heading(r1))
    ///   always eventually r2
    /// ", &abs).unwrap();
    /// let spec = abs.encode(&mission).unwrap();
    /// assert_eq!(spec.inputs().len(), 4); // person, r1, r2, r3
    /// assert!(Solver::new(&spec, &Options::default()).unwrap().realizable());
    /// ```
    pub fn encode(&self, mission: &MissionSpec) -> Result<Spec, MissionError> {
        let mut spec = Spec::default();
        mission.declare(&mut spec)?;
        let vars = self.declare(&mut spec).map_err(|e| {
            let d = mission
                .sensors
                .iter()
                .chain(&mission.actions)
                .find(|d| d.variable_names().contains(&e.0));
            let (line, col) = d.map_or((0, 0), |d| (d.loc.line, d.loc.col));
            MissionError::new(
                &mission.file,
                line,
                col,
                format!(
                    "`{}` is the name of a proposition of the abstraction (a_REGION is an activation, m_… a memory); rename it",
                    e.0
                ),
            )
        })?;
        mission.compile_into(&mut spec, self)?;
        self.encode_into(&mut spec, &vars);
        Ok(spec)
    }

    /// A readable label of an explicit state (`variables` as in a
    /// [`gr1::strategy::Strategy`]): `in r1, heading r2`, then `; ` and the other true
    /// propositions (sensors, actions, memories), e.g. `in r1, heading r1; person`.
    pub fn state_label(&self, variables: &[String], state: &[bool]) -> String {
        let mut here = Vec::new();
        let mut heading = Vec::new();
        let mut other = Vec::new();
        for (name, _) in variables.iter().zip(state).filter(|(_, &b)| b) {
            if self.region_id(name).is_some() {
                here.push(name.as_str());
            } else if let Some(r) = name
                .strip_prefix("a_")
                .filter(|r| self.region_id(r).is_some())
            {
                heading.push(r);
            } else {
                other.push(name.as_str());
            }
        }
        let join = |v: &[&str]| {
            if v.is_empty() {
                "?".to_string()
            } else {
                v.join("+")
            }
        };
        let mut s = format!("in {}, heading {}", join(&here), join(&heading));
        if !other.is_empty() {
            s.push_str("; ");
            s.push_str(&other.join(" "));
        }
        s
    }
}

/// ∨_{ℓ ∈ set} ○π_ℓ
fn next_in(a: &mut ExprArena, vars: &Vars, set: &[RegionId]) -> NodeId {
    let items: Vec<NodeId> = set
        .iter()
        .map(|&l| a.var(vars.completion[l.index()], true))
        .collect();
    a.or_all(items)
}

/// "Exactly one of `vs`" as clauses: one at-least-one, then x_i → ¬∨_{j≠i} x_j.
fn exactly_one(a: &mut ExprArena, vs: &[VarId], primed: bool) -> Vec<NodeId> {
    let lits: Vec<NodeId> = vs.iter().map(|&v| a.var(v, primed)).collect();
    let mut out = vec![a.or_all(lits.clone())];
    if lits.len() > 1 {
        for (i, &x) in lits.iter().enumerate() {
            let others: Vec<NodeId> = lits
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, &y)| y)
                .collect();
            let any = a.or_all(others);
            let none = a.not(any);
            out.push(a.implies(x, none));
        }
    }
    out
}
