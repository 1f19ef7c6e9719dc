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
//! | [`Part::Waits`], a failed reactive composition (Definition 4.2) | □¬(y_m ∧ π_j ∧ π_ak ∧ ○π_j ∧ ○π_ab) (without y_m when π_i is `True`) | `SYS_TRANS` |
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
    /// A failed reactive composition (Definition 4.2): no mid-flight switch from the active
    /// move to the given action before the move completes.
    Waits,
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

/// How the region completions and activations are encoded (`encoding` in `mission.toml`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Encoding {
    /// One completion proposition per region (named like the region) and one activation
    /// proposition per action target (`a_REGION`), with "exactly one" constraints: the
    /// paper's encoding.
    OneHot,
    /// ⌈log₂ n⌉ bits (at least one) for the region the robot is in ([`REGION_BITS`], the code of region
    /// `r` is [`RegionId::index`]) and as many for the region the active controller heads
    /// for ([`HEADING_BITS`]); the codes that name no region (and, for the activation, no
    /// action target) are excluded by an assumption and a guarantee.
    Binary,
    /// [`Encoding::Binary`] from [`AUTO_BINARY_FROM`] regions on, else one-hot.
    #[default]
    Auto,
}

/// The smallest number of regions for which [`Encoding::Auto`] is binary. Measured with
/// `dynabs synth` (release build): binary is 4× faster on the paper's inspection task (8
/// regions: 0.08 s vs 0.32 s) and on the 3 × 3 grid (0.11 s vs 0.47 s), and the gap grows
/// with the map (6 × 6: 0.75 s vs 22.5 s); below 8 regions both take a few hundredths of a
/// second and the difference is within the noise. One-hot stays the paper's encoding for
/// small maps (and the one its examples' tests compare with the original implementation).
pub const AUTO_BINARY_FROM: usize = 8;

/// The base name of the completion bits of the binary encoding: `robot.region@0.0.MAX`,
/// `robot.region@1`, … (slugs' names for the bits of an integer 0…MAX, least significant
/// first; a `.` cannot occur in a region, sensor or action name, so no name clashes).
pub const REGION_BITS: &str = "robot.region";

/// The base name of the activation bits of the binary encoding (like [`REGION_BITS`]).
pub const HEADING_BITS: &str = "robot.heading";

impl Encoding {
    /// The encoding used for an abstraction of `regions` regions: [`Encoding::OneHot`] or
    /// [`Encoding::Binary`].
    pub fn resolve(self, regions: usize) -> Encoding {
        match self {
            Encoding::Auto if regions >= AUTO_BINARY_FROM => Encoding::Binary,
            Encoding::Auto => Encoding::OneHot,
            e => e,
        }
    }

    /// Its name in `mission.toml`.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::OneHot => "one-hot",
            Encoding::Binary => "binary",
            Encoding::Auto => "auto",
        }
    }

    /// The encoding called `name` in `mission.toml`.
    pub fn from_name(name: &str) -> Option<Encoding> {
        [Encoding::OneHot, Encoding::Binary, Encoding::Auto]
            .into_iter()
            .find(|e| e.name() == name)
    }
}

/// The number of bits of a code for `n` values: ⌈log₂ n⌉, and at least one (so a binary
/// encoding always has its bits, even for a map of one region).
pub fn code_width(n: usize) -> usize {
    ((usize::BITS - n.saturating_sub(1).leading_zeros()) as usize).max(1)
}

/// The names of the bits of `base` for the codes 0…n−1, least significant first:
/// `base@0.0.MAX`, `base@1`, … with MAX = n − 1 (slugs' names for an integer 0…MAX; 1 for
/// one value).
pub fn code_bit_names(base: &str, n: usize) -> Vec<String> {
    let max = n.saturating_sub(1).max(1);
    (0..code_width(n))
        .map(|i| match i {
            0 => format!("{base}@0.0.{max}"),
            _ => format!("{base}@{i}"),
        })
        .collect()
}

/// The bit `name` is of the code `base` (`base@0.0.MAX` is bit 0, `base@i` bit i).
pub(crate) fn code_bit(name: &str, base: &str) -> Option<usize> {
    let rest = name.strip_prefix(base)?.strip_prefix('@')?;
    if rest.starts_with("0.") {
        return Some(0);
    }
    rest.parse().ok().filter(|&i| i > 0)
}

/// The spec variables of an abstraction (see [`ControlledAbstraction::declare`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Vars {
    /// The completions and activations.
    pub regions: RegionVars,
    /// y_m for each of [`ControlledAbstraction::memories`].
    pub memory: Vec<VarId>,
}

/// The variables of the completions and activations, in one of the two encodings.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RegionVars {
    /// [`Encoding::OneHot`].
    OneHot {
        /// π_i for each region.
        completion: Vec<VarId>,
        /// π_ai for each region that some action leads to.
        activation: Vec<Option<VarId>>,
    },
    /// [`Encoding::Binary`].
    Binary {
        /// The bits of the region the robot is in (least significant first).
        completion: Vec<VarId>,
        /// The bits of the active controller's target (none when no action exists).
        activation: Vec<VarId>,
        /// The number of regions (codes 0…regions−1 name them).
        regions: usize,
    },
}

impl Vars {
    /// π_i (`○π_i` when `primed`) as a formula.
    pub fn at(&self, a: &mut ExprArena, i: RegionId, primed: bool) -> NodeId {
        match &self.regions {
            RegionVars::OneHot { completion, .. } => a.var(completion[i.index()], primed),
            RegionVars::Binary { completion, .. } => code_is(a, completion, i.index(), primed),
        }
    }

    /// π_aj (`○π_aj` when `primed`) as a formula; `j` must be an action target.
    pub fn heading(&self, a: &mut ExprArena, j: RegionId, primed: bool) -> NodeId {
        match &self.regions {
            RegionVars::OneHot { activation, .. } => a.var(
                activation[j.index()].expect("action target has an activation"),
                primed,
            ),
            RegionVars::Binary { activation, .. } => code_is(a, activation, j.index(), primed),
        }
    }
}

/// `bits` (least significant first) hold `code`.
fn code_is(a: &mut ExprArena, bits: &[VarId], code: usize, primed: bool) -> NodeId {
    let lits: Vec<NodeId> = bits
        .iter()
        .enumerate()
        .rev()
        .map(|(k, &b)| {
            let x = a.var(b, primed);
            if code >> k & 1 == 1 {
                x
            } else {
                a.not(x)
            }
        })
        .collect();
    a.and_all(lits)
}

/// `bits` (least significant first) hold a code below `n` (`TRUE` when every code is).
fn code_below(a: &mut ExprArena, bits: &[VarId], n: usize, primed: bool) -> NodeId {
    if n >= 1usize.checked_shl(bits.len() as u32).unwrap_or(usize::MAX) {
        return a.constant(true);
    }
    // From the least significant bit up: below(k) says bits[..=k] < n's bits[..=k].
    let mut below = a.constant(false);
    for (k, &b) in bits.iter().enumerate() {
        let x = a.var(b, primed);
        let nx = a.not(x);
        below = if n >> k & 1 == 1 {
            a.or(nx, below)
        } else {
            a.and(nx, below)
        };
    }
    below
}

impl ControlledAbstraction {
    /// Declares the completion variables (inputs), the activation and memory propositions
    /// (outputs) in `spec`, in the abstraction's [`Encoding`] (see
    /// [`ControlledAbstraction::encoding`]). Fails on a name already declared.
    pub fn declare(&self, spec: &mut Spec) -> Result<Vars, gr1::spec::DuplicateVariable> {
        self.declare_as(spec, self.resolved_encoding())
    }

    /// [`ControlledAbstraction::declare`] in `encoding`.
    pub(crate) fn declare_as(
        &self,
        spec: &mut Spec,
        encoding: Encoding,
    ) -> Result<Vars, gr1::spec::DuplicateVariable> {
        let n = self.regions().len();
        let targets = self.action_targets();
        let regions = match encoding.resolve(n) {
            Encoding::Binary => {
                let mut bits = |base: &str, kind| {
                    code_bit_names(base, n)
                        .into_iter()
                        .map(|b| spec.add_variable(b, kind))
                        .collect::<Result<Vec<_>, _>>()
                };
                let completion = bits(REGION_BITS, VarKind::Input)?;
                let activation = if targets.is_empty() {
                    Vec::new()
                } else {
                    bits(HEADING_BITS, VarKind::Output)?
                };
                RegionVars::Binary {
                    completion,
                    activation,
                    regions: n,
                }
            }
            _ => {
                let completion = self
                    .regions()
                    .iter()
                    .map(|r| spec.add_variable(r.clone(), VarKind::Input))
                    .collect::<Result<Vec<_>, _>>()?;
                let mut activation = vec![None; n];
                for &j in &targets {
                    activation[j.index()] =
                        Some(spec.add_variable(activation_name(self.name(j)), VarKind::Output)?);
                }
                RegionVars::OneHot {
                    completion,
                    activation,
                }
            }
        };
        let memory = self
            .memories()
            .iter()
            .map(|m| spec.add_variable(m.name.clone(), VarKind::Output))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Vars { regions, memory })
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
        // Exactly one completion and one activation.
        match &vars.regions {
            RegionVars::OneHot {
                completion,
                activation,
            } => {
                // Mutual exclusion (exactly one), like the original spec writes it.
                let activations: Vec<VarId> = activation.iter().flatten().copied().collect();
                for (part, vs, init, trans) in [
                    (
                        Part::CompletionMutex,
                        completion,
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
            }
            RegionVars::Binary {
                completion,
                activation,
                regions,
            } => {
                // The codes that name no region, or (activations) no action target.
                let targets = self.action_targets();
                for (section, primed) in [(Section::EnvInit, false), (Section::EnvTrans, true)] {
                    let f = code_below(a, completion, *regions, primed);
                    if a.node(f) != gr1::spec::Node::Const(true) {
                        add(Part::CompletionMutex, section, f, String::new());
                    }
                }
                if !activation.is_empty() {
                    for (section, primed) in [(Section::SysInit, false), (Section::SysTrans, true)]
                    {
                        let mut parts = vec![code_below(a, activation, *regions, primed)];
                        for j in self.region_ids().filter(|j| !targets.contains(j)) {
                            let is = code_is(a, activation, j.index(), primed);
                            parts.push(a.not(is));
                        }
                        let f = a.and_all(parts);
                        if a.node(f) != gr1::spec::Node::Const(true) {
                            add(Part::ActivationMutex, section, f, String::new());
                        }
                    }
                }
            }
        }
        // (2) ψ_t, and its first-state copy.
        for i in self.region_ids() {
            for (section, primed) in [(Section::SysTrans, true), (Section::SysInit, false)] {
                let here = vars.at(a, i, primed);
                let acts: Vec<NodeId> = self
                    .actions(i)
                    .iter()
                    .map(|&j| vars.heading(a, j, primed))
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
            let here = vars.at(a, i, false);
            let go = vars.heading(a, j, false);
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
            let here = vars.at(a, j, false);
            let go = vars.heading(a, k, false);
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
            let pi1 = vars.at(a, mem.pred, true);
            let pj1 = vars.at(a, mem.region, true);
            let set_or_keep = a.or(pi1, y);
            let stay = a.or(pi1, pj1);
            let body = a.and(set_or_keep, stay);
            let f = a.iff(body, y1);
            add(Part::MemoryUpdate, Section::SysTrans, f, mem.name.clone());
            let pi = vars.at(a, mem.pred, false);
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
                let cond = self.on_path(a, vars, p, j, primed);
                let go = vars.heading(a, k, primed);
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
        // Failed reactive compositions: no switch from π_ak to π_ab while π_j still holds.
        let waits: Vec<(Transition, RegionId)> = self.waits().collect();
        for (
            Transition {
                pred: p,
                region: j,
                action: k,
            },
            b,
        ) in waits
        {
            let cond = self.on_path(a, vars, p, j, false);
            let go = vars.heading(a, k, false);
            let still = vars.at(a, j, true);
            let switch = vars.heading(a, b, true);
            let f = a.and_all(vec![cond, go, still, switch]);
            let f = a.not(f);
            let about = format!(
                "{}, {} → {}{}",
                self.name(j),
                activation_name(self.name(k)),
                activation_name(self.name(b)),
                p.map(|p| format!(" | {}", self.name(p)))
                    .unwrap_or_default()
            );
            add(Part::Waits, Section::SysTrans, f, about);
        }
        // (4) restricted by (8).
        let mut disjuncts = Vec::new();
        for k in self.action_targets() {
            let go = vars.heading(a, k, false);
            let go1 = vars.heading(a, k, true);
            let done = vars.at(a, k, true);
            let quit = a.not(go1);
            let progress = a.or(done, quit);
            let mut d = a.and(go, progress);
            let blocked: Vec<NodeId> = self
                .removed_transitions()
                .filter(|t| t.action == k)
                .map(|t| self.on_path(a, vars, t.pred, t.region, false))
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

    /// y_m ∧ π_j (just π_j when `pred` is `None`): the robot in π_j after `pred`, at the next
    /// state when `primed`.
    fn on_path(
        &self,
        a: &mut ExprArena,
        vars: &Vars,
        pred: Option<RegionId>,
        j: RegionId,
        primed: bool,
    ) -> NodeId {
        let here = vars.at(a, j, primed);
        match pred {
            Some(p) => {
                let y = a.var(vars.memory[self.memory_index(p, j)], primed);
                a.and(y, here)
            }
            None => here,
        }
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
        // The codes are compared bit by bit (○region = heading in (4), region and heading in
        // (3)): the static order interleaves their bits, most significant first.
        if let RegionVars::Binary {
            completion,
            activation,
            ..
        } = &vars.regions
        {
            spec.interleave = vec![completion.clone(), activation.clone()];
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
        // A sensor or action named like an activation clashes in either encoding (the
        // binary one has no `a_REGION` variable, but the mission would mean something else
        // in the other encoding).
        let targets = self.action_targets();
        let is_activation = |v: &str| {
            v.strip_prefix("a_")
                .and_then(|r| self.region_id(r))
                .is_some_and(|r| targets.contains(&r))
        };
        let clash = mission
            .sensors
            .iter()
            .chain(&mission.actions)
            .find_map(|d| {
                let v = d.variable_names().into_iter().find(|v| is_activation(v))?;
                Some((v, (d.loc.line, d.loc.col)))
            });
        let declared = match clash {
            Some((name, at)) => Err((name, Some(at))),
            None => self.declare(&mut spec).map_err(|e| {
                let d = mission
                    .sensors
                    .iter()
                    .chain(&mission.actions)
                    .find(|d| d.variable_names().contains(&e.0));
                (e.0, d.map(|d| (d.loc.line, d.loc.col)))
            }),
        };
        let vars = declared.map_err(|(name, at)| {
            let (line, col) = at.unwrap_or((0, 0));
            MissionError::new(
                &mission.file,
                line,
                col,
                format!(
                    "`{name}` is the name of a proposition of the abstraction (a_REGION is an activation, m_… a memory); rename it"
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
        // The binary encoding's codes: (value, whether any bit is declared).
        let mut codes = [(0usize, false); 2];
        for (name, &b) in variables.iter().zip(state) {
            let bit = [REGION_BITS, HEADING_BITS]
                .iter()
                .enumerate()
                .find_map(|(q, base)| Some((q, code_bit(name, base)?)));
            if let Some((q, i)) = bit {
                codes[q].1 = true;
                if b && i < usize::BITS as usize {
                    codes[q].0 |= 1 << i;
                }
                continue;
            }
            if !b {
                continue;
            }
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
        // The binary encoding's codes.
        let n = self.regions().len();
        for ((code, declared), out) in codes.into_iter().zip([&mut here, &mut heading]) {
            if declared && code < n {
                out.push(self.name(RegionId::new(code)));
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
    let items: Vec<NodeId> = set.iter().map(|&l| vars.at(a, l, true)).collect();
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
