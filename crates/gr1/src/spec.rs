//! The typed GR(1) specification that every parser produces and every engine consumes.
//!
//! A [`Spec`] is a set of Boolean [`Variable`]s (environment inputs 𝒳 and system outputs 𝒴, in
//! declaration order) and six sections of formulas. Formulas live in one [`ExprArena`]: a DAG of
//! [`Node`]s in which every child has a smaller [`NodeId`] than its parent, so any forward pass
//! over the arena is a topological order (no recursion, hence no stack overflow on deep inputs).
//! The memo buffers of `.slugsin` (`$ N …` / `? i`) map to shared nodes.
//!
//! The GR(1) formula is φ = (θe ∧ □ρe ∧ ∧ᵢ □◇Jᵉᵢ) → (θs ∧ □ρs ∧ ∧ⱼ □◇Jˢⱼ) (paper, Sec. II-B).
//! Liveness formulas may mention primed variables: they are predicates over transitions.
//!
//! ```
//! use gr1::spec::{Spec, VarKind};
//! let mut spec = Spec::default();
//! let req = spec.add_variable("req", VarKind::Input).unwrap();
//! let grant = spec.add_variable("grant", VarKind::Output).unwrap();
//! // □◇(req → grant')
//! let r = spec.exprs.var(req, false);
//! let g = spec.exprs.var(grant, true);
//! let goal = spec.exprs.implies(r, g);
//! spec.push(gr1::spec::Section::SysLiveness, goal, Default::default());
//! assert_eq!(spec.sys_liveness.len(), 1);
//! ```

use std::collections::HashMap;
use std::fmt;

/// Whether a variable is controlled by the environment (input) or the system (output).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum VarKind {
    /// An environment proposition x ∈ 𝒳.
    Input,
    /// A system proposition y ∈ 𝒴.
    Output,
}

/// Index of a variable in [`Spec::variables`].
pub type VarId = usize;

/// A Boolean proposition of the specification.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Variable {
    /// The name as written (integer bits are named like slugs does: `x@0.MIN.MAX`, `x@1`, …).
    pub name: String,
    /// Input or output.
    pub kind: VarKind,
}

/// Index of a node in an [`ExprArena`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u32);

impl NodeId {
    /// The position of the node in the arena.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// One node of a Boolean formula DAG. Children always have smaller ids than the node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// `TRUE` (`1`) or `FALSE` (`0`).
    Const(bool),
    /// A variable; `primed` means its value in the next state (x').
    Var {
        /// The variable.
        var: VarId,
        /// Next-state copy.
        primed: bool,
    },
    /// ¬a
    Not(NodeId),
    /// a ∧ b
    And(NodeId, NodeId),
    /// a ∨ b
    Or(NodeId, NodeId),
    /// a ⊕ b
    Xor(NodeId, NodeId),
    /// a ↔ b
    Iff(NodeId, NodeId),
    /// a → b
    Implies(NodeId, NodeId),
}

impl Node {
    /// The operands of this node, left to right (none for constants and variables).
    pub fn children(self) -> impl DoubleEndedIterator<Item = NodeId> {
        let (a, b) = match self {
            Node::Const(_) | Node::Var { .. } => (None, None),
            Node::Not(a) => (Some(a), None),
            Node::And(a, b)
            | Node::Or(a, b)
            | Node::Xor(a, b)
            | Node::Iff(a, b)
            | Node::Implies(a, b) => (Some(a), Some(b)),
        };
        a.into_iter().chain(b)
    }
}

/// Hash-consed storage of formula nodes (structurally equal nodes are stored once).
#[derive(Clone, Debug, Default)]
pub struct ExprArena {
    nodes: Vec<Node>,
    index: HashMap<Node, NodeId>,
}

impl ExprArena {
    /// Adds a node (or returns the id of an equal node already stored).
    ///
    /// # Panics
    /// If a child id is not smaller than the arena's length (the DAG invariant).
    pub fn add(&mut self, node: Node) -> NodeId {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let n = self.nodes.len() as u32;
        for c in node.children() {
            assert!(c.0 < n, "child {} of a new node must exist", c.0);
        }
        let id = NodeId(n);
        self.nodes.push(node);
        self.index.insert(node, id);
        id
    }

    /// The node stored at `id`.
    pub fn node(&self, id: NodeId) -> Node {
        self.nodes[id.index()]
    }

    /// All nodes, children before parents.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Number of stored nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether no node is stored.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The constant `value`.
    pub fn constant(&mut self, value: bool) -> NodeId {
        self.add(Node::Const(value))
    }
    /// The variable `var`, primed or not.
    pub fn var(&mut self, var: VarId, primed: bool) -> NodeId {
        self.add(Node::Var { var, primed })
    }
    /// ¬a
    pub fn not(&mut self, a: NodeId) -> NodeId {
        self.add(Node::Not(a))
    }
    /// a ∧ b
    pub fn and(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.add(Node::And(a, b))
    }
    /// a ∨ b
    pub fn or(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.add(Node::Or(a, b))
    }
    /// a ⊕ b
    pub fn xor(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.add(Node::Xor(a, b))
    }
    /// a ↔ b
    pub fn iff(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.add(Node::Iff(a, b))
    }
    /// a → b
    pub fn implies(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.add(Node::Implies(a, b))
    }
    /// The conjunction of all `items` (`TRUE` when empty).
    pub fn and_all(&mut self, items: impl IntoIterator<Item = NodeId>) -> NodeId {
        let mut acc: Option<NodeId> = None;
        for x in items {
            acc = Some(match acc {
                None => x,
                Some(a) => self.and(a, x),
            });
        }
        acc.unwrap_or_else(|| self.constant(true))
    }
    /// The disjunction of all `items` (`FALSE` when empty).
    pub fn or_all(&mut self, items: impl IntoIterator<Item = NodeId>) -> NodeId {
        let mut acc: Option<NodeId> = None;
        for x in items {
            acc = Some(match acc {
                None => x,
                Some(a) => self.or(a, x),
            });
        }
        acc.unwrap_or_else(|| self.constant(false))
    }

    /// The ids of all nodes reachable from `roots`, in increasing order (a topological order).
    ///
    /// The cost is that of the cone, not of the arena: the nodes are taken largest id first
    /// from a heap (children have smaller ids than their parents, so a node's last copy is
    /// popped after every parent pushed one, and equal ids come out together). A flag per
    /// arena node made one cone per clause quadratic in specs of many small clauses.
    pub fn cone(&self, roots: &[NodeId]) -> Vec<NodeId> {
        let mut heap: std::collections::BinaryHeap<NodeId> = roots.iter().copied().collect();
        let mut out: Vec<NodeId> = Vec::new();
        while let Some(id) = heap.pop() {
            if out.last() == Some(&id) {
                continue;
            }
            out.push(id);
            heap.extend(self.nodes[id.index()].children());
        }
        out.reverse();
        out
    }
}

/// A position in a source file (1-based line and column; 0 for formulas built in code).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct SourceLoc {
    /// Line number, starting at 1.
    pub line: u32,
    /// Column (in characters), starting at 1.
    pub col: u32,
}

impl fmt::Display for SourceLoc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.col)
    }
}

/// One line of a section: a formula and where it came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Clause {
    /// The formula.
    pub root: NodeId,
    /// Where it was written.
    pub loc: SourceLoc,
}

/// The six formula sections of a GR(1) specification.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Section {
    /// θe: over unprimed inputs.
    EnvInit,
    /// θs: over unprimed inputs and outputs.
    SysInit,
    /// ρe: over unprimed variables and primed inputs.
    EnvTrans,
    /// ρs: over all variables, primed or not.
    SysTrans,
    /// Jᵉᵢ: one assumption per clause, over transitions.
    EnvLiveness,
    /// Jˢⱼ: one guarantee per clause, over transitions.
    SysLiveness,
}

impl Section {
    /// All sections in slugs' order.
    pub const ALL: [Section; 6] = [
        Section::EnvInit,
        Section::SysInit,
        Section::EnvTrans,
        Section::SysTrans,
        Section::EnvLiveness,
        Section::SysLiveness,
    ];

    /// The section header as written in `.slugsin` files, e.g. `ENV_INIT`.
    pub fn header(self) -> &'static str {
        match self {
            Section::EnvInit => "ENV_INIT",
            Section::SysInit => "SYS_INIT",
            Section::EnvTrans => "ENV_TRANS",
            Section::SysTrans => "SYS_TRANS",
            Section::EnvLiveness => "ENV_LIVENESS",
            Section::SysLiveness => "SYS_LIVENESS",
        }
    }

    /// Whether a variable of `kind` (primed or not) may occur in this section (slugs' rules).
    pub fn allows(self, kind: VarKind, primed: bool) -> bool {
        match self {
            Section::EnvInit => !primed && kind == VarKind::Input,
            Section::SysInit => !primed,
            Section::EnvTrans => !(primed && kind == VarKind::Output),
            Section::SysTrans | Section::EnvLiveness | Section::SysLiveness => true,
        }
    }
}

/// A GR(1) specification over Boolean variables.
#[derive(Clone, Debug, Default)]
pub struct Spec {
    /// Inputs and outputs in declaration order.
    pub variables: Vec<Variable>,
    /// Storage of every formula of the spec.
    pub exprs: ExprArena,
    /// θe (conjoined).
    pub env_init: Vec<Clause>,
    /// θs (conjoined).
    pub sys_init: Vec<Clause>,
    /// ρe (conjoined).
    pub env_trans: Vec<Clause>,
    /// ρs (conjoined).
    pub sys_trans: Vec<Clause>,
    /// Jᵉ: each clause is one □◇ assumption.
    pub env_liveness: Vec<Clause>,
    /// Jˢ: each clause is one □◇ guarantee.
    pub sys_liveness: Vec<Clause>,
    /// Words to lay out bit by bit in the static variable order: each word's bits, least
    /// significant first. The words' bits go into one block, most significant weight first
    /// and within a weight in the order of the words (`x₃ y₃ x₂ y₂ …`), where the order would
    /// have put the first of them: the order in which comparisons of the words (`x = y'`,
    /// `x ≠ c`) have diagrams linear in the width. Not part of the spec's meaning, not written
    /// by [`crate::write`] (a spec read from a file has none); set by the compilers that know
    /// which words are compared (the binary region encoding).
    pub interleave: Vec<Vec<VarId>>,
    /// Variable names to ids, kept by [`Spec::add_variable`] (see [`NameIndex`]).
    names: NameIndex,
}

/// The names of [`Spec::variables`] to their ids: declaring and looking up a variable cost
/// a hash, not a scan of the variables (which made parsing quadratic in their number).
///
/// `Spec::variables` is a public field: the index trusts only what it can check. It covers
/// the variables declared through [`Spec::add_variable`]; when the vector's length differs
/// from the index's (variables pushed directly), lookups scan the vector and the next
/// declaration rebuilds the index; a hit is checked against the variable's name. (A variable
/// renamed in place is not found under its new name.)
#[derive(Clone, Default)]
struct NameIndex(HashMap<String, VarId>);

impl fmt::Debug for NameIndex {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "NameIndex({} names)", self.0.len())
    }
}

/// Declaring a variable twice.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("variable `{0}` is declared twice")]
pub struct DuplicateVariable(pub String);

impl Spec {
    /// Declares a new variable.
    pub fn add_variable(
        &mut self,
        name: impl Into<String>,
        kind: VarKind,
    ) -> Result<VarId, DuplicateVariable> {
        let name = name.into();
        if self.names.0.len() != self.variables.len() {
            self.names.0 = self
                .variables
                .iter()
                .enumerate()
                .map(|(v, var)| (var.name.clone(), v))
                .collect();
        }
        // Two variables of one name (pushed directly) leave the index shorter: scan then.
        if self.names.0.contains_key(&name)
            || self.names.0.len() != self.variables.len()
                && self.variables.iter().any(|v| v.name == name)
        {
            return Err(DuplicateVariable(name));
        }
        let id = self.variables.len();
        self.variables.push(Variable {
            name: name.clone(),
            kind,
        });
        self.names.0.insert(name, id);
        Ok(id)
    }

    /// The variable called `name` (the first one, should `variables` hold two).
    pub fn variable(&self, name: &str) -> Option<VarId> {
        if self.names.0.len() == self.variables.len() {
            let hit = self.names.0.get(name).copied();
            if hit.is_none_or(|v| self.variables[v].name == name) {
                return hit;
            }
        }
        self.variables.iter().position(|v| v.name == name)
    }

    /// Ids of the inputs, in declaration order.
    pub fn inputs(&self) -> Vec<VarId> {
        self.of_kind(VarKind::Input)
    }

    /// Ids of the outputs, in declaration order.
    pub fn outputs(&self) -> Vec<VarId> {
        self.of_kind(VarKind::Output)
    }

    fn of_kind(&self, kind: VarKind) -> Vec<VarId> {
        (0..self.variables.len())
            .filter(|&v| self.variables[v].kind == kind)
            .collect()
    }

    /// Variables in the order of explicit-state vectors: inputs, then outputs.
    pub fn state_order(&self) -> Vec<VarId> {
        let mut v = self.inputs();
        v.extend(self.outputs());
        v
    }

    /// The clauses of one section.
    pub fn section(&self, s: Section) -> &[Clause] {
        match s {
            Section::EnvInit => &self.env_init,
            Section::SysInit => &self.sys_init,
            Section::EnvTrans => &self.env_trans,
            Section::SysTrans => &self.sys_trans,
            Section::EnvLiveness => &self.env_liveness,
            Section::SysLiveness => &self.sys_liveness,
        }
    }

    /// Appends a clause to a section.
    pub fn push(&mut self, s: Section, root: NodeId, loc: SourceLoc) {
        let clause = Clause { root, loc };
        match s {
            Section::EnvInit => self.env_init.push(clause),
            Section::SysInit => self.sys_init.push(clause),
            Section::EnvTrans => self.env_trans.push(clause),
            Section::SysTrans => self.sys_trans.push(clause),
            Section::EnvLiveness => self.env_liveness.push(clause),
            Section::SysLiveness => self.sys_liveness.push(clause),
        }
    }

    /// The first variable occurrence that the section does not allow (e.g. a primed output in
    /// `ENV_TRANS`), with its clause.
    pub fn first_disallowed_occurrence(&self) -> Option<(Section, Clause, VarId, bool)> {
        for s in Section::ALL {
            for c in self.section(s) {
                for id in self.exprs.cone(&[c.root]) {
                    if let Node::Var { var, primed } = self.exprs.node(id) {
                        if !s.allows(self.variables[var].kind, primed) {
                            return Some((s, *c, var, primed));
                        }
                    }
                }
            }
        }
        None
    }
}

/// Evaluates the formula `root` on an assignment: `value(var, primed)` gives each variable's
/// value. Iterative over the formula's cone, so it works on arbitrarily deep formulas.
///
/// ```
/// use gr1::spec::{eval, ExprArena};
/// let mut a = ExprArena::default();
/// let x = a.var(0, false);
/// let y = a.var(0, true);
/// let f = a.xor(x, y);
/// assert!(eval(&a, f, |_, primed| primed));
/// assert!(!eval(&a, f, |_, _| true));
/// ```
pub fn eval(arena: &ExprArena, root: NodeId, mut value: impl FnMut(VarId, bool) -> bool) -> bool {
    let cone = arena.cone(&[root]);
    let mut vals: HashMap<NodeId, bool> = HashMap::with_capacity(cone.len());
    for id in cone {
        let v = match arena.node(id) {
            Node::Const(b) => b,
            Node::Var { var, primed } => value(var, primed),
            Node::Not(a) => !vals[&a],
            Node::And(a, b) => vals[&a] && vals[&b],
            Node::Or(a, b) => vals[&a] || vals[&b],
            Node::Xor(a, b) => vals[&a] ^ vals[&b],
            Node::Iff(a, b) => vals[&a] == vals[&b],
            Node::Implies(a, b) => !vals[&a] || vals[&b],
        };
        vals.insert(id, v);
    }
    vals[&root]
}

/// Which initial states the system must win from (slugs' two semantics).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum InitSemantics {
    /// slugs' default: ∀x. θe(x) → ∃y. θs(x, y) ∧ W(x, y) — the system picks its initial outputs.
    #[default]
    Default,
    /// slugs' `--sysInitRoboticsSemantics`: ∀x, y. θe(x, y) ∧ θs(x, y) → W(x, y) — every
    /// admitted initial state must be winning.
    Robotics,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cone as it was computed before: a flag per node of the arena.
    fn dense_cone(arena: &ExprArena, roots: &[NodeId]) -> Vec<NodeId> {
        let mut seen = vec![false; arena.len()];
        let mut stack = roots.to_vec();
        while let Some(id) = stack.pop() {
            if !std::mem::replace(&mut seen[id.index()], true) {
                stack.extend(arena.node(id).children());
            }
        }
        (0..arena.len() as u32)
            .filter(|&i| seen[i as usize])
            .map(NodeId)
            .collect()
    }

    /// The heap-ordered cone is the reachable set in increasing order, each node once, with
    /// shared subformulas, repeated roots and roots inside other roots' cones.
    #[test]
    fn cone_is_the_reachable_set_in_increasing_order() {
        let mut a = ExprArena::default();
        let (x, y, z) = (a.var(0, false), a.var(1, false), a.var(2, true));
        let xy = a.and(x, y);
        let not_xy = a.not(xy);
        let f = a.or(xy, not_xy);
        let g = a.xor(y, z);
        let h = a.iff(f, g);
        let t = a.constant(true);
        for roots in [vec![h], vec![g, f, g], vec![xy, h, x], vec![t, z], vec![]] {
            assert_eq!(a.cone(&roots), dense_cone(&a, &roots), "{roots:?}");
        }
    }

    /// Declaring and looking up variables goes through the name index, and stays right when
    /// `variables` is changed directly.
    #[test]
    fn variables_are_found_by_name_however_they_were_added() {
        let mut s = Spec::default();
        for i in 0..1000 {
            let kind = if i % 2 == 0 {
                VarKind::Input
            } else {
                VarKind::Output
            };
            assert_eq!(s.add_variable(format!("v{i}"), kind), Ok(i));
        }
        assert_eq!(s.variable("v737"), Some(737));
        assert_eq!(s.variable("w"), None);
        assert_eq!(
            s.add_variable("v5", VarKind::Input),
            Err(DuplicateVariable("v5".into()))
        );
        // Pushed directly: found by a scan, and the next declaration sees it.
        s.variables.push(Variable {
            name: "direct".into(),
            kind: VarKind::Input,
        });
        assert_eq!(s.variable("direct"), Some(1000));
        assert!(s.add_variable("direct", VarKind::Output).is_err());
        assert_eq!(s.add_variable("after", VarKind::Output), Ok(1001));
        assert_eq!(
            (s.variable("after"), s.variable("direct")),
            (Some(1001), Some(1000))
        );
        // Renamed in place: the index's hit is checked against the name.
        s.variables[3].name = "renamed".into();
        assert_eq!(s.variable("v3"), None);
        // A second variable of a name, pushed directly: lookups give the first, and the
        // name stays taken.
        s.variables.push(Variable {
            name: "v0".into(),
            kind: VarKind::Output,
        });
        assert_eq!(s.variable("v0"), Some(0));
        assert!(s.add_variable("v0", VarKind::Input).is_err());
        assert_eq!(s.add_variable("fresh", VarKind::Input), Ok(1003));
        assert_eq!(s.variable("fresh"), Some(1003));
    }
}
