//! The controlled discrete abstraction S_r = (𝒳_c, 𝒴, δ_r, Π_inv) of Definition 3, with the
//! conditioned invariants Π̂_inv(π_j, π_ak | π_i) and the removed transitions of Sec. IV-B,
//! and the waits of failed reactive compositions (Definition 4.2: no mid-flight switch from a
//! move to another action before the move completes).
//!
//! Regions are identified by [`RegionId`] (their index in [`ControlledAbstraction::regions`]),
//! or by name wherever a [`RegionRef`] is accepted. For each region r_i there is a completion
//! proposition π_i ∈ 𝒳_c ("the robot is in r_i") and, if some transition leads to r_i, an
//! activation proposition π_ai ∈ 𝒴 ("the controller toward r_i is active"). A transition
//! δ_r(π_i, π_aj) = π_j is written `(i, j)`: from region i under the action toward j.
//!
//! ```
//! use abstraction::{ControlledAbstraction, RegionId};
//! let r = RegionId::new;
//! // r1 - r2 - r3 in a row: the topology graph with self-loops (Sec. IV-B 1).
//! let edges = [(r(0), r(1)), (r(1), r(2))];
//! let mut abs = ControlledAbstraction::topology(["r1", "r2", "r3"], &edges).unwrap();
//! assert_eq!(abs.actions(r(1)), &[r(0), r(1), r(2)]);
//! assert_eq!(abs.invariant(r(0), r(1)).unwrap(), &[r(0), r(1)].into_iter().collect());
//! // Feasible failure (eq. (7)): having come from r1 into r2, the move back to r1 also
//! // crosses r3.
//! let added = abs.relax_invariant(Some("r1"), "r2", "r1", ["r3"]).unwrap();
//! assert_eq!(added.memory.as_deref(), Some("m_r1_r2"));
//! assert_eq!(added.to_string(),
//!     "relaxed Π̂_inv(r2, a_r1 | r1) = {r1, r2, r3} (was {r1, r2}); new memory m_r1_r2");
//! // Infeasible failure (eq. (8)): from r3 into r2, the move toward r1 never completes.
//! let removed = abs.remove_transition(Some("r3"), "r2", "r1").unwrap();
//! assert_eq!(removed.memory.as_deref(), Some("m_r3_r2"));
//! assert_eq!(abs.memories().len(), 2);
//! // Failed reactive composition: from r1 into r2, heading for r3, the strategy waits for the
//! // completion before it turns back toward r1.
//! let waits = abs.wait_for_completion(Some("r1"), "r2", "r3", "r1").unwrap();
//! assert_eq!(waits.to_string(),
//!     "a_r3 waits for its completion in r2 before a switch to a_r1 after r1; existing memory m_r1_r2");
//! ```

use crate::encode::Encoding;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

/// A region of the abstraction: its index in [`ControlledAbstraction::regions`] (the
/// abstraction numbers its regions in the mission's order). Not a map index: the map's
/// numbering (`funnels::RegionIdx`) is another type, and the two meet only by name.
/// Formatted (`{}` and `{:?}`) as the plain number, as messages have always shown it.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RegionId(usize);

impl RegionId {
    /// The region at position `index` of [`ControlledAbstraction::regions`] (or of the
    /// region list an abstraction is made from).
    pub const fn new(index: usize) -> RegionId {
        RegionId(index)
    }

    /// The position in [`ControlledAbstraction::regions`], to index vectors kept per region
    /// of the abstraction.
    pub const fn index(self) -> usize {
        self.0
    }
}

impl fmt::Display for RegionId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.0, f)
    }
}

impl fmt::Debug for RegionId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(&self.0, f)
    }
}

/// A set of regions (sorted).
pub type RegionSet = BTreeSet<RegionId>;

/// A transition δ_r(π_j, π_ak) as met after arriving from π_i: the triple (π_i, π_j, π_ak)
/// that atomic controllers implement, P_fail lists and the adaptations condition on. The one
/// transition type of the crates above (`planner`, `sim`, `pipeline`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Transition {
    /// π_i: where the robot came from (`None`, the paper's `True`: an initial state).
    pub pred: Option<RegionId>,
    /// π_j: where the robot is.
    pub region: RegionId,
    /// π_ak: the region the active controller heads for (`region` itself: stay).
    pub action: RegionId,
}

impl Transition {
    /// (π_i, π_j, π_ak).
    pub fn new(pred: Option<RegionId>, region: RegionId, action: RegionId) -> Transition {
        Transition {
            pred,
            region,
            action,
        }
    }

    /// Whether the active controller stays in its region (the self-loop π_ak = π_j).
    pub fn is_stay(&self) -> bool {
        self.action == self.region
    }

    /// "(π_i, π_j, π_ak)" with the regions named by `name` ("·" for an initial state's π_i).
    pub fn named<S: std::fmt::Display>(&self, name: impl Fn(RegionId) -> S) -> String {
        let pred = self
            .pred
            .map_or_else(|| "·".to_string(), |p| name(p).to_string());
        format!("({pred}, {}, {})", name(self.region), name(self.action))
    }
}

/// Words of the mission language that cannot name a region, sensor or action.
pub const RESERVED: &[&str] = &[
    "not",
    "and",
    "or",
    "true",
    "false",
    "TRUE",
    "FALSE",
    "next",
    "X",
    "always",
    "eventually",
    "initially",
    "heading",
    "sensors",
    "actions",
    "assumptions",
    "guarantees",
];

/// Whether `name` can be a region, sensor or action name: a letter or `_`, then letters,
/// digits or `_`, and not a word of the mission language.
pub fn is_valid_name(name: &str) -> bool {
    let mut cs = name.chars();
    cs.next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && cs.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !RESERVED.contains(&name)
}

/// A problem with an abstraction or one of its updates.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AbstractionError {
    /// No region has this name.
    #[error("unknown region `{0}`")]
    UnknownRegion(String),
    /// A region index out of range.
    #[error("no region has index {0}")]
    BadRegionId(RegionId),
    /// Two regions share a name.
    #[error("region `{0}` is named twice")]
    DuplicateRegion(String),
    /// A region name that the mission language cannot write.
    #[error("region name `{0}` is not usable in a mission (a letter or `_`, then letters, digits or `_`; not a keyword such as `next` or `always`)")]
    BadRegionName(String),
    /// δ_r(π_i, π_aj) is undefined.
    #[error(
        "the abstraction has no transition from `{region}` under the action toward `{action}`"
    )]
    NoTransition {
        /// π_i (or π_j of a failed triple).
        region: String,
        /// The action's target.
        action: String,
    },
}

/// A region given by index or by name.
pub trait RegionRef {
    /// The region's index in `abs`.
    fn resolve(&self, abs: &ControlledAbstraction) -> Result<RegionId, AbstractionError>;
}

impl RegionRef for RegionId {
    fn resolve(&self, abs: &ControlledAbstraction) -> Result<RegionId, AbstractionError> {
        if self.index() < abs.regions.len() {
            Ok(*self)
        } else {
            Err(AbstractionError::BadRegionId(*self))
        }
    }
}

impl RegionRef for &str {
    fn resolve(&self, abs: &ControlledAbstraction) -> Result<RegionId, AbstractionError> {
        abs.region_id(self)
            .ok_or_else(|| AbstractionError::UnknownRegion(self.to_string()))
    }
}

impl RegionRef for String {
    fn resolve(&self, abs: &ControlledAbstraction) -> Result<RegionId, AbstractionError> {
        self.as_str().resolve(abs)
    }
}

impl RegionRef for &String {
    fn resolve(&self, abs: &ControlledAbstraction) -> Result<RegionId, AbstractionError> {
        self.as_str().resolve(abs)
    }
}

/// A memory proposition y_m ∈ 𝒴 of eq. (7): true while the robot is in `pred` or has moved
/// from `pred` directly into `region` (and stayed there). One per (predecessor, region) pair,
/// shared by every adaptation of moves out of `region` conditioned on `pred`.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Memory {
    /// π_i: the predecessor region.
    pub pred: RegionId,
    /// π_j: the region the failed move starts in.
    pub region: RegionId,
    /// The proposition's name in the encoded spec: `m_<pred>_<region>`.
    pub name: String,
}

/// What an adaptation did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum AdaptationKind {
    /// Feasible case: Π̂_inv(π_j, π_ak | π_i) was set (eq. (7)).
    Relaxed {
        /// The invariant that applied before (names, sorted by region index).
        before: Vec<String>,
        /// The conditioned invariant now in force.
        after: Vec<String>,
    },
    /// Infeasible case: the move no longer counts toward the fairness assumption (eq. (8)).
    Removed {
        /// Whether it had been removed before (then nothing changed).
        already: bool,
    },
    /// Failed reactive composition (Definition 4.2): while the move is active and has not
    /// completed, the system may no longer switch to the action toward `to`
    /// ([`ControlledAbstraction::wait_for_completion`]).
    Waits {
        /// The action the strategy may no longer switch to mid-flight.
        to: String,
        /// Whether it had been forbidden before (then nothing changed).
        already: bool,
    },
}

/// The record of one adaptation, for the planner's report.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Adaptation {
    /// π_i, the predecessor (`None`: the move starts in an initial state, the paper's `True`).
    pub pred: Option<String>,
    /// π_j, the region the move starts in.
    pub region: String,
    /// The target of the action π_ak.
    pub action: String,
    /// What changed.
    pub kind: AdaptationKind,
    /// The memory proposition the adaptation is conditioned on (none when `pred` is `None`).
    pub memory: Option<String>,
    /// Whether that memory proposition was added by this adaptation.
    pub new_memory: bool,
}

impl fmt::Display for Adaptation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let cond = match &self.pred {
            Some(p) => format!(" | {p}"),
            None => String::new(),
        };
        match &self.kind {
            AdaptationKind::Relaxed { before, after } => write!(
                f,
                "relaxed Π̂_inv({}, a_{}{cond}) = {{{}}} (was {{{}}})",
                self.region,
                self.action,
                after.join(", "),
                before.join(", ")
            )?,
            AdaptationKind::Removed { already } => write!(
                f,
                "removed δ_r({}, a_{}){} from the fairness assumption{}",
                self.region,
                self.action,
                match &self.pred {
                    Some(p) => format!(" after {p}"),
                    None => String::new(),
                },
                if *already { " (already removed)" } else { "" }
            )?,
            AdaptationKind::Waits { to, already } => write!(
                f,
                "a_{} waits for its completion in {} before a switch to a_{to}{}{}",
                self.action,
                self.region,
                match &self.pred {
                    Some(p) => format!(" after {p}"),
                    None => String::new(),
                },
                if *already { " (already waiting)" } else { "" }
            )?,
        }
        if let Some(m) = &self.memory {
            write!(
                f,
                "; {} memory {m}",
                if self.new_memory { "new" } else { "existing" }
            )?;
        }
        Ok(())
    }
}

/// The controlled discrete abstraction S_r = (𝒳_c, 𝒴, δ_r, Π_inv) of Definition 3, plus the
/// adaptations of Sec. IV-B (conditioned invariants Π̂_inv and removed transitions) and the
/// waits of failed reactive compositions.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ControlledAbstraction {
    regions: Vec<String>,
    /// δ_r as the sorted action targets available in each region.
    actions: Vec<Vec<RegionId>>,
    /// Π_inv(π_i, π_aj), keyed by (i, j).
    invariants: BTreeMap<(RegionId, RegionId), RegionSet>,
    /// Π̂_inv(π_j, π_ak | π_i), keyed by (pred i, j, k); pred `None` replaces Π_inv outright.
    conditioned: BTreeMap<Transition, RegionSet>,
    /// Failed triples (π_i, π_j, π_ak) whose problem (5) was infeasible.
    removed: BTreeSet<Transition>,
    /// Mid-flight switches that failed reactive composition: while (π_i, π_j, π_ak) is
    /// active, no switch to the second action before the completion.
    waits: BTreeSet<(Transition, RegionId)>,
    memories: Vec<Memory>,
    /// How [`ControlledAbstraction::encode`] writes completions and activations.
    encoding: Encoding,
}

impl ControlledAbstraction {
    /// An abstraction over `regions` without any transition yet (add them with
    /// [`ControlledAbstraction::add_transition`]).
    pub fn new<S: Into<String>>(
        regions: impl IntoIterator<Item = S>,
    ) -> Result<Self, AbstractionError> {
        let regions: Vec<String> = regions.into_iter().map(Into::into).collect();
        for (i, r) in regions.iter().enumerate() {
            if !is_valid_name(r) {
                return Err(AbstractionError::BadRegionName(r.clone()));
            }
            if regions[..i].contains(r) {
                return Err(AbstractionError::DuplicateRegion(r.clone()));
            }
        }
        Ok(ControlledAbstraction {
            actions: vec![Vec::new(); regions.len()],
            regions,
            invariants: BTreeMap::new(),
            conditioned: BTreeMap::new(),
            removed: BTreeSet::new(),
            waits: BTreeSet::new(),
            memories: Vec::new(),
            encoding: Encoding::default(),
        })
    }

    /// The initial abstraction of Sec. IV-B 1: the topology graph. For every edge {i, j} both
    /// moves i → j and j → i, and in every region the self-loop ("stay"), each with the
    /// minimal invariant Π_inv(π_i, π_aj) = {π_i, π_j}.
    pub fn topology<S: Into<String>>(
        regions: impl IntoIterator<Item = S>,
        edges: &[(RegionId, RegionId)],
    ) -> Result<Self, AbstractionError> {
        let mut abs = Self::new(regions)?;
        for i in abs.region_ids() {
            abs.add_transition(i, i, [i])?;
        }
        for &(i, j) in edges {
            abs.add_transition(i, j, [i, j])?;
            abs.add_transition(j, i, [i, j])?;
        }
        Ok(abs)
    }

    /// The topology graph of a workspace map (all its regions, [`workspace::Map::adjacency`]).
    pub fn from_map(map: &workspace::Map) -> Result<Self, AbstractionError> {
        let names: Vec<&str> = map.region_names();
        Self::from_map_regions(map, &names)
    }

    /// The topology graph of the map restricted to the regions `names` (in that order).
    pub fn from_map_regions<S: AsRef<str>>(
        map: &workspace::Map,
        names: &[S],
    ) -> Result<Self, AbstractionError> {
        let mut index = Vec::with_capacity(names.len());
        for n in names {
            let n = n.as_ref();
            index.push(
                map.region_index(n)
                    .ok_or_else(|| AbstractionError::UnknownRegion(n.to_string()))?,
            );
        }
        let pos = |m: usize| index.iter().position(|&x| x == m).map(RegionId);
        let edges: Vec<(RegionId, RegionId)> = map
            .adjacency()
            .into_iter()
            .filter_map(|(a, b)| Some((pos(a)?, pos(b)?)))
            .collect();
        Self::topology(names.iter().map(|n| n.as_ref().to_string()), &edges)
    }

    /// Adds (or replaces) the transition δ_r(π_from, π_a_to) = π_to with the invariant
    /// Π_inv(π_from, π_a_to) = `invariant` ∪ {π_from, π_to}.
    pub fn add_transition<R: RegionRef>(
        &mut self,
        from: impl RegionRef,
        to: impl RegionRef,
        invariant: impl IntoIterator<Item = R>,
    ) -> Result<(), AbstractionError> {
        let (i, j) = (from.resolve(self)?, to.resolve(self)?);
        let mut set = self.resolve_set(invariant)?;
        set.insert(i);
        set.insert(j);
        if let Err(p) = self.actions[i.index()].binary_search(&j) {
            self.actions[i.index()].insert(p, j);
        }
        self.invariants.insert((i, j), set);
        Ok(())
    }

    fn resolve_set<R: RegionRef>(
        &self,
        items: impl IntoIterator<Item = R>,
    ) -> Result<RegionSet, AbstractionError> {
        items.into_iter().map(|r| r.resolve(self)).collect()
    }

    /// How the encoding writes the completions and activations (as chosen; see
    /// [`Encoding::resolve`] for what [`Encoding::Auto`] becomes).
    pub fn encoding(&self) -> Encoding {
        self.encoding
    }

    /// The encoding actually used for this abstraction: [`Encoding::OneHot`] or
    /// [`Encoding::Binary`].
    pub fn resolved_encoding(&self) -> Encoding {
        self.encoding.resolve(self.regions.len())
    }

    /// Chooses how the completions and activations are encoded (kept by adaptations).
    pub fn set_encoding(&mut self, encoding: Encoding) {
        self.encoding = encoding;
    }

    /// The abstraction with `encoding`.
    pub fn with_encoding(mut self, encoding: Encoding) -> Self {
        self.encoding = encoding;
        self
    }

    /// Region names, by [`RegionId`].
    pub fn regions(&self) -> &[String] {
        &self.regions
    }

    /// Every region, in order.
    pub fn region_ids(&self) -> impl DoubleEndedIterator<Item = RegionId> + ExactSizeIterator {
        (0..self.regions.len()).map(RegionId)
    }

    /// The region called `name`.
    pub fn region_id(&self, name: &str) -> Option<RegionId> {
        self.regions.iter().position(|r| r == name).map(RegionId)
    }

    /// The name of region `i` (panics on a bad index).
    pub fn name(&self, i: RegionId) -> &str {
        &self.regions[i.index()]
    }

    /// The targets j of the actions available in region i: δ_r(π_i, π_aj) is defined.
    pub fn actions(&self, i: RegionId) -> &[RegionId] {
        self.actions
            .get(i.index())
            .map(Vec::as_slice)
            .unwrap_or(&[])
    }

    /// Regions that some action leads to: those with an activation proposition π_aj ∈ 𝒴.
    pub fn action_targets(&self) -> Vec<RegionId> {
        let set: RegionSet = self.actions.iter().flatten().copied().collect();
        set.into_iter().collect()
    }

    /// δ_r(π_i, π_aj): `Some(j)` if defined.
    pub fn transition(&self, i: RegionId, j: RegionId) -> Option<RegionId> {
        self.actions(i).binary_search(&j).ok().map(|_| j)
    }

    /// Π_inv(π_i, π_aj), if the transition exists.
    pub fn invariant(&self, i: RegionId, j: RegionId) -> Option<&RegionSet> {
        self.invariants.get(&(i, j))
    }

    /// Every transition with its invariant, as ((i, j), Π_inv(π_i, π_aj)).
    pub fn transitions(&self) -> impl Iterator<Item = ((RegionId, RegionId), &RegionSet)> {
        self.invariants.iter().map(|(&k, v)| (k, v))
    }

    /// Every conditioned invariant as ((pred i, j, k), Π̂_inv(π_j, π_ak | π_i)).
    pub fn conditioned_invariants(&self) -> impl Iterator<Item = (Transition, &RegionSet)> {
        self.conditioned.iter().map(|(&k, v)| (k, v))
    }

    /// Π̂_inv(π_j, π_ak | π_i), if set.
    pub fn conditioned_invariant(
        &self,
        pred: Option<RegionId>,
        j: RegionId,
        k: RegionId,
    ) -> Option<&RegionSet> {
        self.conditioned.get(&Transition::new(pred, j, k))
    }

    /// The failed triples (π_i, π_j, π_ak) removed from the fairness assumption (eq. (8)).
    pub fn removed_transitions(&self) -> impl Iterator<Item = Transition> + '_ {
        self.removed.iter().copied()
    }

    /// The mid-flight switches forbidden before a completion: (the active triple
    /// (π_i, π_j, π_ak), the action it may not switch to).
    pub fn waits(&self) -> impl Iterator<Item = (Transition, RegionId)> + '_ {
        self.waits.iter().copied()
    }

    /// The memory propositions added by adaptations, in the order they were added.
    pub fn memories(&self) -> &[Memory] {
        &self.memories
    }

    /// The memory proposition for (π_i, π_j), if one was added.
    pub fn memory(&self, pred: RegionId, region: RegionId) -> Option<&Memory> {
        self.memories
            .iter()
            .find(|m| m.pred == pred && m.region == region)
    }

    /// The invariant in force for the move (j, k) after predecessor `pred`.
    pub fn effective_invariant(
        &self,
        pred: Option<RegionId>,
        j: RegionId,
        k: RegionId,
    ) -> Option<&RegionSet> {
        let base = self
            .conditioned
            .get(&Transition::new(None, j, k))
            .or_else(|| self.invariants.get(&(j, k)));
        match pred {
            Some(_) => self.conditioned.get(&Transition::new(pred, j, k)).or(base),
            None => base,
        }
    }

    fn names(&self, set: &RegionSet) -> Vec<String> {
        set.iter().map(|&r| self.name(r).to_string()).collect()
    }

    fn check_move(&self, j: RegionId, k: RegionId) -> Result<(), AbstractionError> {
        match self.transition(j, k) {
            Some(_) => Ok(()),
            None => Err(AbstractionError::NoTransition {
                region: self.name(j).to_string(),
                action: self.name(k).to_string(),
            }),
        }
    }

    fn ensure_memory(&mut self, pred: Option<RegionId>, j: RegionId) -> (Option<String>, bool) {
        let Some(i) = pred else {
            return (None, false);
        };
        if let Some(m) = self.memory(i, j) {
            return (Some(m.name.clone()), false);
        }
        // m_<pred>_<region>, made unique: with underscores in region names two pairs can
        // spell the same name (m_a_b_c is (a, b_c) and (a_b, c)).
        let base = format!("m_{}_{}", self.name(i), self.name(j));
        let taken = |n: &str| {
            self.memories.iter().any(|m| m.name == n) || self.regions.iter().any(|r| r == n)
        };
        let name = std::iter::once(base.clone())
            .chain((2..).map(|k| format!("{base}_{k}")))
            .find(|n| !taken(n))
            .expect("an unused name exists");
        self.memories.push(Memory {
            pred: i,
            region: j,
            name: name.clone(),
        });
        (Some(name), true)
    }

    /// The feasible case of Sec. IV-B 3 (Algorithm 1, line 10): the move from region `region`
    /// (π_j) under the action toward `action` (π_ak), after arriving from `pred` (π_i), may
    /// cross the regions `allowed` (Π̂_inv(π_j, π_ak | π_i) of eq. (6); π_j and π_k are always
    /// included, and so is the invariant that applied before). Adds the memory proposition
    /// y_mi for (π_i, π_j) if it is new, and the conjuncts of eq. (7) at encoding time.
    ///
    /// `pred = None` stands for the paper's `(True, π_j, π_ak)` (a move out of an initial
    /// state): the relaxation then applies whatever the predecessor, without memory.
    /// Relaxing the same triple again widens its invariant (union).
    pub fn relax_invariant<P: RegionRef, R: RegionRef>(
        &mut self,
        pred: Option<P>,
        region: impl RegionRef,
        action: impl RegionRef,
        allowed: impl IntoIterator<Item = R>,
    ) -> Result<Adaptation, AbstractionError> {
        let pred = pred.map(|p| p.resolve(self)).transpose()?;
        let (j, k) = (region.resolve(self)?, action.resolve(self)?);
        self.check_move(j, k)?;
        let mut set = self.resolve_set(allowed)?;
        let before = self
            .effective_invariant(pred, j, k)
            .cloned()
            .unwrap_or_default();
        set.extend(before.iter().copied());
        set.insert(j);
        set.insert(k);
        let (memory, new_memory) = self.ensure_memory(pred, j);
        self.conditioned
            .insert(Transition::new(pred, j, k), set.clone());
        Ok(Adaptation {
            pred: pred.map(|i| self.name(i).to_string()),
            region: self.name(j).to_string(),
            action: self.name(k).to_string(),
            kind: AdaptationKind::Relaxed {
                before: self.names(&before),
                after: self.names(&set),
            },
            memory,
            new_memory,
        })
    }

    /// The infeasible case of Sec. IV-B 3 (Algorithm 1, line 12): the move from `region`
    /// (π_j) toward `action` (π_ak) after `pred` (π_i) cannot be implemented, so it no longer
    /// counts as progress in the fairness assumption (eq. (8)); ψ_tc still bounds where the
    /// robot may go meanwhile. Adds the memory proposition for (π_i, π_j) if it is new.
    /// `pred = None` removes the move whatever the predecessor.
    pub fn remove_transition<P: RegionRef>(
        &mut self,
        pred: Option<P>,
        region: impl RegionRef,
        action: impl RegionRef,
    ) -> Result<Adaptation, AbstractionError> {
        let pred = pred.map(|p| p.resolve(self)).transpose()?;
        let (j, k) = (region.resolve(self)?, action.resolve(self)?);
        self.check_move(j, k)?;
        let (memory, new_memory) = self.ensure_memory(pred, j);
        let already = !self.removed.insert(Transition::new(pred, j, k));
        Ok(Adaptation {
            pred: pred.map(|i| self.name(i).to_string()),
            region: self.name(j).to_string(),
            action: self.name(k).to_string(),
            kind: AdaptationKind::Removed { already },
            memory,
            new_memory,
        })
    }

    /// A failed reactive composition (Definition 4.2; the paper's Definition 4 asks for both
    /// compositions): the funnels of the move toward `to` do not cover the states the robot
    /// may be in while the move (π_i, π_j, π_ak) is active, so the strategy must wait for that
    /// move's completion before it switches to `to`. Encoded as the guarantee
    /// □¬(π_j ∧ π_ak ∧ y_m ∧ ○π_j ∧ ○π_a`to`) (without y_m when `pred` is `None`: whatever the
    /// predecessor). Adds the memory proposition for (π_i, π_j) if it is new.
    ///
    /// A self-loop's completion is not seen in the abstraction (π_j holds throughout), so
    /// forbidding a switch out of a stay forbids leaving the stay toward `to` at all.
    pub fn wait_for_completion<P: RegionRef>(
        &mut self,
        pred: Option<P>,
        region: impl RegionRef,
        action: impl RegionRef,
        to: impl RegionRef,
    ) -> Result<Adaptation, AbstractionError> {
        let pred = pred.map(|p| p.resolve(self)).transpose()?;
        let (j, k, b) = (
            region.resolve(self)?,
            action.resolve(self)?,
            to.resolve(self)?,
        );
        self.check_move(j, k)?;
        self.check_move(j, b)?;
        let (memory, new_memory) = self.ensure_memory(pred, j);
        let already = !self.waits.insert((Transition::new(pred, j, k), b));
        Ok(Adaptation {
            pred: pred.map(|i| self.name(i).to_string()),
            region: self.name(j).to_string(),
            action: self.name(k).to_string(),
            kind: AdaptationKind::Waits {
                to: self.name(b).to_string(),
                already,
            },
            memory,
            new_memory,
        })
    }
}
