//! An independent, explicit-state checker of strategies and counter-strategies.
//!
//! This module is the test oracle of the symbolic engine: it shares no code with it (no BDDs),
//! only the specification AST ([`crate::spec`]) and the machine types ([`crate::strategy`]).
//!
//! [`check`] proves that a [`Machine`] wins the GR(1) game of a [`Spec`] for the player it
//! plays ([`MachineNode::PLAYER`]), in three parts written once for both players:
//!
//! 1. shape: its variables are the spec's, inputs then outputs ([`Spec::state_order`]), its
//!    states and node ids fit;
//! 2. moves: its initial nodes, and the successors of every reachable node, are each a legal
//!    round of play (θe ∧ θs, resp. ρe ∧ ρs, hold), and the machine answers every choice of
//!    the opponent: the initial nodes cover every initial situation the opponent may pick under
//!    the chosen [`InitSemantics`], and a node's successors every move the opponent may make.
//!    A system's node has a successor for every next input allowed by ρe; an environment's
//!    node fixes one next input allowed by ρe and has a successor for every response allowed
//!    by ρs, or none at all if some input allowed by ρe admits no response (a trap);
//! 3. liveness: no reachable cycle is won by the opponent. The environment wins a cycle on
//!    which every assumption Jᵉᵢ holds (on some edge each) and some guarantee Jˢⱼ never does;
//!    the system wins every other cycle (livenesses are predicates over transitions).
//!
//! [`check`] takes a [`Strategy`](crate::strategy::Strategy) or a
//! [`CounterStrategy`](crate::strategy::CounterStrategy) (one machine type, by the side it
//! plays); [`check_prefix`] checks a machine explored only partly.
//!
//! Input assignments are never enumerated blindly (specs can have 35 inputs): the legal moves
//! are the models of a conjunction of clauses, found by a DPLL-style split over the free bits
//! with three-valued evaluation that abandons a branch as soon as a clause is false and stops
//! splitting as soon as every clause is true. Each clause is compiled once into a flat program
//! over its own cone of the formula DAG.

use crate::spec::{InitSemantics, Node, NodeId, Section, SourceLoc, Spec};
use crate::strategy::{Machine, MachineNode, Player};
use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::fmt::Write as _;

/// What a successful check looked at.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CheckReport {
    /// Nodes in the (counter-)strategy.
    pub nodes: usize,
    /// Nodes reachable from the initial nodes (the ones checked).
    pub reachable_nodes: usize,
    /// Edges between reachable nodes (each checked against ρe, ρs and the livenesses).
    pub edges: usize,
    /// Initial nodes.
    pub initial_nodes: usize,
    /// Opponent moves enumerated to prove that no move is missing: next inputs allowed by ρe
    /// (strategy) or system responses allowed by ρs (counter-strategy), plus initial choices.
    pub moves_enumerated: usize,
    /// Strongly connected components with at least one internal edge that the liveness
    /// analysis examined (summed over all the restricted graphs).
    pub cyclic_components: usize,
    /// Whether the liveness (cycle) conditions were checked: only on a complete machine, not
    /// on a prefix ([`check_prefix`]).
    pub liveness_checked: bool,
}

/// Why a (counter-)strategy does not win. The messages name nodes by id, states as
/// `name=0/1`, and clauses by section, position and source line.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CheckFailure {
    /// The specification breaks the section rules (e.g. a primed output in `ENV_TRANS`).
    #[error("the specification cannot be checked: {0}")]
    Spec(String),
    /// The strategy's variables, state lengths or node ids do not fit the specification.
    #[error("the strategy does not fit the specification: {0}")]
    Shape(String),
    /// The initial nodes are wrong or incomplete.
    #[error("initial nodes: {message}")]
    Initial {
        /// The offending initial node, if one is to blame.
        node: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// A reachable node has a missing or an illegal successor.
    #[error("node {node}: {message}")]
    Transition {
        /// The node.
        node: usize,
        /// What is wrong.
        message: String,
    },
    /// Some infinite play is lost by the player the strategy is for.
    #[error("liveness: {message}")]
    Liveness {
        /// A cycle of node ids (first = last) that witnesses the losing play.
        cycle: Vec<usize>,
        /// What is wrong.
        message: String,
    },
}

/// Checks that `machine` wins `spec` under `semantics` for the player it plays (see the module
/// docs for what is verified). A strategy of the system must answer every environment move and
/// win every fair play; a counter-strategy (a proof of unrealizability) must answer every
/// system move and win every play. Under [`InitSemantics::Default`] a counter-strategy's every
/// initial input comes with every system choice y allowed by θs (with no initial node at all,
/// some input allowed by θe must admit no y); under [`InitSemantics::Robotics`] one admitted
/// initial state suffices.
///
/// ```
/// use gr1::check::check;
/// use gr1::strategy::{Strategy, StrategyNode};
/// use gr1::InitSemantics;
/// // □◇(r' → g'): grant whenever requested.
/// let text = "[INPUT]\nr\n[OUTPUT]\ng\n[SYS_LIVENESS]\n| ! r' g'\n";
/// let spec = gr1::parse::slugsin::parse_str("arbiter.slugsin", text).unwrap();
/// let node = |r: bool| StrategyNode { rank: 0, state: vec![r, true], successors: vec![0, 1] };
/// let strategy = Strategy {
///     variables: vec!["r".into(), "g".into()],
///     num_inputs: 1,
///     nodes: vec![node(false), node(true)],
///     initial: vec![0, 1],
/// };
/// let report = check(&spec, &strategy, InitSemantics::Default).unwrap();
/// assert_eq!(report.edges, 4);
/// // Without the node for r=1, the environment's request is not answered.
/// let mut broken = strategy.clone();
/// broken.nodes[0].successors = vec![0];
/// assert!(check(&spec, &broken, InitSemantics::Default).is_err());
/// ```
pub fn check<N: MachineNode>(
    spec: &Spec,
    machine: &Machine<N>,
    semantics: InitSemantics,
) -> Result<CheckReport, CheckFailure> {
    check_prefix(spec, machine, semantics, machine.nodes.len())
}

/// [`check`] on a machine explored only partly (e.g. one too large to build in full, see
/// `Solver::strategy_prefix`): nodes with an id `≥ expanded` are the frontier, their
/// successors are not known. Checked: the shape, the initial nodes, and the moves of every
/// reachable node before the frontier. Not checked unless `expanded` covers every node:
/// liveness, which needs every cycle ([`CheckReport::liveness_checked`] says which).
pub fn check_prefix<N: MachineNode>(
    spec: &Spec,
    machine: &Machine<N>,
    semantics: InitSemantics,
    expanded: usize,
) -> Result<CheckReport, CheckFailure> {
    let game = Game::new(spec)?;
    let nodes: Vec<(&[bool], &[usize])> = machine
        .nodes
        .iter()
        .map(|n| (n.state(), n.successors()))
        .collect();
    let player = N::PLAYER;
    game.check_shape(machine, &nodes)?;
    let mut report = CheckReport {
        nodes: nodes.len(),
        initial_nodes: machine.initial.len(),
        ..CheckReport::default()
    };
    game.check_initial(&nodes, &machine.initial, player, semantics, &mut report)?;
    let graph = game.explore(&nodes, &machine.initial);
    game.check_moves(&nodes, &graph, player, expanded, &mut report)?;
    report.reachable_nodes = graph.order.len();
    report.edges = graph.edges.len();
    if expanded >= nodes.len() {
        game.check_liveness(&nodes, &graph, player, &mut report)?;
        report.liveness_checked = true;
    }
    Ok(report)
}

// ---------------------------------------------------------------------------------------------
// Three-valued evaluation of compiled clauses.

const FALSE: u8 = 0;
const TRUE: u8 = 1;
const UNKNOWN: u8 = 2;

/// One instruction of a compiled formula; operands are indices of earlier instructions.
#[derive(Clone, Copy, Debug)]
enum Op {
    Const(u8),
    Slot(u32),
    Not(u32),
    And(u32, u32),
    Or(u32, u32),
    Xor(u32, u32),
    Iff(u32, u32),
    Implies(u32, u32),
}

/// A formula compiled over its cone: the last instruction is the root. The assignment it
/// reads has 2n slots: slot p is the p-th variable of the state order, slot n + p its primed
/// copy; each slot holds [`FALSE`], [`TRUE`] or [`UNKNOWN`].
#[derive(Clone, Debug)]
struct Prog {
    ops: Vec<Op>,
    /// The slots the formula reads, sorted.
    slots: Vec<u32>,
}

/// Three-valued ∧ (`dominant` FALSE) or ∨ (`dominant` TRUE): the dominant value absorbs, two
/// copies of the other give it, anything else is UNKNOWN.
fn lattice(a: u8, b: u8, dominant: u8) -> u8 {
    if a == dominant || b == dominant {
        dominant
    } else if a == UNKNOWN || b == UNKNOWN {
        UNKNOWN
    } else {
        a
    }
}

/// Three-valued ⊕ (`same` 0) or ↔ (`same` 1): UNKNOWN if either is.
fn parity(a: u8, b: u8, same: u8) -> u8 {
    if a == UNKNOWN || b == UNKNOWN {
        UNKNOWN
    } else {
        u8::from(a == b) ^ 1 ^ same
    }
}

impl Prog {
    fn eval(&self, asg: &[u8], buf: &mut Vec<u8>) -> u8 {
        buf.clear();
        for op in &self.ops {
            let v = match *op {
                Op::Const(b) => b,
                Op::Slot(s) => asg[s as usize],
                Op::Not(a) => match buf[a as usize] {
                    UNKNOWN => UNKNOWN,
                    a => 1 - a,
                },
                Op::And(a, b) => lattice(buf[a as usize], buf[b as usize], FALSE),
                Op::Or(a, b) => lattice(buf[a as usize], buf[b as usize], TRUE),
                Op::Xor(a, b) => parity(buf[a as usize], buf[b as usize], 0),
                Op::Iff(a, b) => parity(buf[a as usize], buf[b as usize], 1),
                // a → b is ¬a ∨ b.
                Op::Implies(a, b) => match buf[a as usize] {
                    UNKNOWN => lattice(UNKNOWN, buf[b as usize], TRUE),
                    a => lattice(1 - a, buf[b as usize], TRUE),
                },
            };
            buf.push(v);
        }
        *buf.last()
            .expect("a compiled formula has at least one instruction")
    }
}

/// Compiles formulas of one spec.
struct Compiler<'a> {
    spec: &'a Spec,
    /// Variable id → position in the state order.
    position: Vec<u32>,
    n: u32,
    /// Scratch: arena node → instruction index in the formula being compiled.
    local: Vec<u32>,
}

impl<'a> Compiler<'a> {
    fn new(spec: &'a Spec) -> Self {
        let mut position = vec![0; spec.variables.len()];
        for (p, v) in spec.state_order().into_iter().enumerate() {
            position[v] = p as u32;
        }
        Compiler {
            spec,
            position,
            n: spec.variables.len() as u32,
            local: vec![0; spec.exprs.len()],
        }
    }

    /// The slot of `var` (its primed copy when `primed`).
    fn slot(&self, var: usize, primed: bool) -> u32 {
        self.position[var] + if primed { self.n } else { 0 }
    }

    fn compile(&mut self, root: NodeId) -> Prog {
        let cone = self.spec.exprs.cone(&[root]);
        let mut ops = Vec::with_capacity(cone.len());
        let mut slots = Vec::new();
        for (k, &id) in cone.iter().enumerate() {
            self.local[id.index()] = k as u32;
            let l = |c: NodeId| self.local[c.index()];
            ops.push(match self.spec.exprs.node(id) {
                Node::Const(b) => Op::Const(b as u8),
                Node::Var { var, primed } => {
                    let slot = self.position[var] + if primed { self.n } else { 0 };
                    slots.push(slot);
                    Op::Slot(slot)
                }
                Node::Not(a) => Op::Not(l(a)),
                Node::And(a, b) => Op::And(l(a), l(b)),
                Node::Or(a, b) => Op::Or(l(a), l(b)),
                Node::Xor(a, b) => Op::Xor(l(a), l(b)),
                Node::Iff(a, b) => Op::Iff(l(a), l(b)),
                Node::Implies(a, b) => Op::Implies(l(a), l(b)),
            });
        }
        debug_assert_eq!(cone.last(), Some(&root));
        slots.sort_unstable();
        slots.dedup();
        Prog { ops, slots }
    }

    fn constant_true() -> Prog {
        Prog {
            ops: vec![Op::Const(TRUE)],
            slots: Vec::new(),
        }
    }
}

/// A cube of literals (slot, value) that must hold for an item (a clause, a disjunct) to
/// matter: a clause is true, a disjunct false, as soon as one of its literals is known to be
/// false. At most 64 literals (any part of a guard is a guard).
type Guard = Vec<(u32, u8)>;

/// The literals of the conjunction `root` (∧ flattened; iteratively), into `out`.
fn conjunct_literals(compiler: &Compiler, root: NodeId, out: &mut Guard) {
    let a = &compiler.spec.exprs;
    let mut stack = vec![root];
    while let Some(id) = stack.pop() {
        match a.node(id) {
            Node::And(x, y) => stack.extend([y, x]),
            Node::Var { var, primed } => out.push((compiler.slot(var, primed), TRUE)),
            Node::Not(x) => {
                if let Node::Var { var, primed } = a.node(x) {
                    out.push((compiler.slot(var, primed), FALSE));
                }
            }
            _ => {}
        }
    }
}

/// The disjuncts of `root` (∨ flattened; iteratively), in order.
fn disjuncts(compiler: &Compiler, root: NodeId) -> Vec<NodeId> {
    let a = &compiler.spec.exprs;
    let (mut out, mut stack) = (Vec::new(), vec![root]);
    while let Some(id) = stack.pop() {
        match a.node(id) {
            Node::Or(x, y) => stack.extend([y, x]),
            _ => out.push(id),
        }
    }
    out
}

/// The guard of a clause: the literals that make it true when one is false (the premise of
/// `a → b`, the negated literals of a disjunction, the conjuncts of `¬(a ∧ …)`).
fn clause_guard(compiler: &Compiler, root: NodeId) -> Guard {
    let a = &compiler.spec.exprs;
    let mut guard = Guard::new();
    match a.node(root) {
        Node::Implies(x, _) => conjunct_literals(compiler, x, &mut guard),
        Node::Not(x) => conjunct_literals(compiler, x, &mut guard),
        Node::Or(..) => {
            for d in disjuncts(compiler, root) {
                match a.node(d) {
                    Node::Var { var, primed } => guard.push((compiler.slot(var, primed), FALSE)),
                    Node::Not(x) => conjunct_literals(compiler, x, &mut guard),
                    Node::Implies(x, _) => conjunct_literals(compiler, x, &mut guard),
                    _ => {}
                }
            }
        }
        _ => {}
    }
    guard
}

/// Items (clauses of a conjunction, disjuncts of a liveness) indexed by their guards, so
/// that an assignment finds the few whose guard may hold without evaluating the others: on
/// the binary region encodings (one clause per transition, all guarded by the bits of the
/// current region and action) a node's moves are checked in a lookup, not a pass over
/// every clause.
#[derive(Default)]
struct GuardIndex {
    /// Items without a guard: always candidates.
    always: Vec<u32>,
    /// Items by the slots of their guard.
    groups: Vec<GuardGroup>,
}

struct GuardGroup {
    /// The slots of the guards, sorted.
    slots: Vec<u32>,
    /// The items by the values their guard requires (bit i: slot i's value).
    by_key: HashMap<u64, Vec<u32>>,
    /// Every item of the group, in order.
    all: Vec<u32>,
}

impl GuardIndex {
    /// The index of items with these guards (an empty guard: always a candidate).
    fn new(guards: Vec<Guard>) -> GuardIndex {
        let mut index = GuardIndex::default();
        let mut group_of: HashMap<Vec<u32>, usize> = HashMap::new();
        'items: for (item, mut guard) in guards.into_iter().enumerate() {
            let item = item as u32;
            guard.sort_unstable();
            guard.dedup();
            if guard.windows(2).any(|w| w[0].0 == w[1].0) {
                continue 'items; // x ∧ ¬x: the guard never holds
            }
            guard.truncate(64);
            if guard.is_empty() {
                index.always.push(item);
                continue;
            }
            let slots: Vec<u32> = guard.iter().map(|&(s, _)| s).collect();
            let key = guard
                .iter()
                .enumerate()
                .fold(0u64, |k, (i, &(_, v))| k | u64::from(v) << i);
            let g = *group_of.entry(slots.clone()).or_insert_with(|| {
                index.groups.push(GuardGroup {
                    slots,
                    by_key: HashMap::new(),
                    all: Vec::new(),
                });
                index.groups.len() - 1
            });
            let group = &mut index.groups[g];
            group.by_key.entry(key).or_default().push(item);
            group.all.push(item);
        }
        index
    }

    /// The items whose guard holds or is not known to fail on `asg`, in increasing order.
    fn candidates(&self, asg: &[u8], out: &mut Vec<u32>) {
        out.clear();
        out.extend_from_slice(&self.always);
        for g in &self.groups {
            let mut key = 0u64;
            let mut known = true;
            for (i, &s) in g.slots.iter().enumerate() {
                match asg[s as usize] {
                    UNKNOWN => {
                        known = false;
                        break;
                    }
                    v => key |= u64::from(v) << i,
                }
            }
            if !known {
                out.extend_from_slice(&g.all);
            } else if let Some(items) = g.by_key.get(&key) {
                out.extend_from_slice(items);
            }
        }
        out.sort_unstable();
    }
}

/// A conjunction of clauses, each remembered with its section, position and line.
struct Conj {
    clauses: Vec<Prog>,
    names: Vec<String>,
    index: GuardIndex,
}

impl Conj {
    fn new(compiler: &mut Compiler, sections: &[Section]) -> Conj {
        let mut clauses = Vec::new();
        let mut names = Vec::new();
        let mut guards = Vec::new();
        for &s in sections {
            for (k, c) in compiler.spec.section(s).iter().enumerate() {
                clauses.push(compiler.compile(c.root));
                names.push(clause_name(s, k, c.loc));
                guards.push(clause_guard(compiler, c.root));
            }
        }
        Conj {
            clauses,
            names,
            index: GuardIndex::new(guards),
        }
    }

    /// The first clause that is false on the (complete enough) assignment.
    fn first_false(&self, asg: &[u8], buf: &mut Vec<u8>) -> Option<&str> {
        let mut candidates = Vec::new();
        self.index.candidates(asg, &mut candidates);
        candidates
            .into_iter()
            .find(|&k| self.clauses[k as usize].eval(asg, buf) == FALSE)
            .map(|k| self.names[k as usize].as_str())
    }

    /// The first assignment of the `slots` of `asg` (made unknown; no clause may read another
    /// unknown slot) that satisfies all clauses and is not in `have`; counts the assignments
    /// enumerated.
    fn unanswered(
        &self,
        asg: &mut [u8],
        slots: std::ops::Range<usize>,
        have: &HashSet<&[bool]>,
        report: &mut CheckReport,
    ) -> Option<Vec<bool>> {
        asg[slots.clone()].fill(UNKNOWN);
        let mut missing = None;
        let free = Game::slots(slots.clone());
        self.for_each_model(asg, &free, &mut Vec::new(), &mut |a| {
            report.moves_enumerated += 1;
            let values = Game::read(a, slots.clone());
            let found = have.contains(&values[..]);
            missing = (!found).then_some(values);
            found
        });
        missing
    }

    /// Calls `visit` on every total assignment of the `free` slots (set to [`UNKNOWN`] by the
    /// caller; every other slot the clauses read must be known) that satisfies all clauses,
    /// until `visit` returns `false`. Returns whether the enumeration ran to its end.
    fn for_each_model(
        &self,
        asg: &mut [u8],
        free: &[u32],
        buf: &mut Vec<u8>,
        visit: &mut dyn FnMut(&[u8]) -> bool,
    ) -> bool {
        debug_assert!(free.iter().all(|&s| asg[s as usize] == UNKNOWN));
        // The clauses whose guard fails on the known slots are true whatever the free ones.
        let mut all = Vec::new();
        self.index.candidates(asg, &mut all);
        let all: Vec<usize> = all.into_iter().map(|k| k as usize).collect();
        self.split(all, None, asg, free, buf, visit)
    }

    fn split(
        &self,
        pending: Vec<usize>,
        changed: Option<u32>,
        asg: &mut [u8],
        free: &[u32],
        buf: &mut Vec<u8>,
        visit: &mut dyn FnMut(&[u8]) -> bool,
    ) -> bool {
        let mut undecided = Vec::new();
        for c in pending {
            let prog = &self.clauses[c];
            let value = match changed {
                // A clause that does not read the slot just assigned is still undecided.
                Some(s) if prog.slots.binary_search(&s).is_err() => UNKNOWN,
                _ => prog.eval(asg, buf),
            };
            match value {
                FALSE => return true,
                TRUE => {}
                _ => undecided.push(c),
            }
        }
        let Some(&first) = undecided.first() else {
            return complete(asg, free, visit);
        };
        let slot = self.clauses[first]
            .slots
            .iter()
            .copied()
            .find(|&s| asg[s as usize] == UNKNOWN)
            .expect("an undecided clause reads an unassigned slot");
        debug_assert!(
            free.contains(&slot),
            "clause reads a slot outside the split"
        );
        for value in [FALSE, TRUE] {
            asg[slot as usize] = value;
            if !self.split(undecided.clone(), Some(slot), asg, free, buf, visit) {
                asg[slot as usize] = UNKNOWN;
                return false;
            }
        }
        asg[slot as usize] = UNKNOWN;
        true
    }
}

/// Enumerates every completion of the still-unknown `free` slots (all clauses are true).
fn complete(asg: &mut [u8], free: &[u32], visit: &mut dyn FnMut(&[u8]) -> bool) -> bool {
    let Some(k) = free.iter().position(|&s| asg[s as usize] == UNKNOWN) else {
        return visit(asg);
    };
    let slot = free[k] as usize;
    for value in [FALSE, TRUE] {
        asg[slot] = value;
        if !complete(asg, &free[k + 1..], visit) {
            asg[slot] = UNKNOWN;
            return false;
        }
    }
    asg[slot] = UNKNOWN;
    true
}

fn clause_name(section: Section, index: usize, loc: SourceLoc) -> String {
    if loc.line == 0 {
        format!("{} clause #{}", section.header(), index + 1)
    } else {
        format!(
            "{} clause #{} (line {})",
            section.header(),
            index + 1,
            loc.line
        )
    }
}

// ---------------------------------------------------------------------------------------------
// The game of one spec.

/// One liveness formula over transitions, as its disjuncts indexed by their guards.
struct Liveness {
    terms: Vec<Prog>,
    index: GuardIndex,
    name: String,
}

impl Liveness {
    fn new(compiler: &mut Compiler, root: NodeId, name: String) -> Liveness {
        let roots = disjuncts(compiler, root);
        let guards = roots
            .iter()
            .map(|&t| {
                let mut g = Guard::new();
                conjunct_literals(compiler, t, &mut g);
                g
            })
            .collect();
        Liveness {
            terms: roots.iter().map(|&t| compiler.compile(t)).collect(),
            index: GuardIndex::new(guards),
            name,
        }
    }

    /// Whether the (complete) assignment satisfies it.
    fn holds(&self, asg: &[u8], candidates: &mut Vec<u32>, buf: &mut Vec<u8>) -> bool {
        self.index.candidates(asg, candidates);
        candidates
            .iter()
            .any(|&k| self.terms[k as usize].eval(asg, buf) == TRUE)
    }
}

/// The reachable part of a (counter-)strategy graph.
struct Graph {
    /// Reachable node ids in discovery order; `local[id]` is the position in `order`.
    order: Vec<usize>,
    /// For each local node: (local target, edge index), in successor order.
    adj: Vec<Vec<(usize, usize)>>,
    /// Edge index → (local source, local target).
    edges: Vec<(usize, usize)>,
}

struct Game<'a> {
    names: Vec<&'a str>,
    ni: usize,
    n: usize,
    env_init: Conj,
    sys_init: Conj,
    both_init: Conj,
    /// No clause: what the system picks when the environment picked everything.
    none: Conj,
    env_trans: Conj,
    sys_trans: Conj,
    assumptions: Vec<Liveness>,
    guarantees: Vec<Liveness>,
}

impl<'a> Game<'a> {
    fn new(spec: &'a Spec) -> Result<Game<'a>, CheckFailure> {
        if let Some((section, clause, var, primed)) = spec.first_disallowed_occurrence() {
            return Err(CheckFailure::Spec(format!(
                "{} may not mention `{}{}` (line {})",
                section.header(),
                spec.variables[var].name,
                if primed { "'" } else { "" },
                clause.loc.line
            )));
        }
        let order = spec.state_order();
        let mut compiler = Compiler::new(spec);
        let mut livenesses = |section: Section, what: &str| -> Vec<Liveness> {
            let clauses = spec.section(section);
            if clauses.is_empty() {
                return vec![Liveness {
                    terms: vec![Compiler::constant_true()],
                    index: GuardIndex::new(vec![Guard::new()]),
                    name: format!("the implicit {what} TRUE (no {} clause)", section.header()),
                }];
            }
            clauses
                .iter()
                .enumerate()
                .map(|(k, c)| {
                    let name = format!("{what} {}", clause_name(section, k, c.loc));
                    Liveness::new(&mut compiler, c.root, name)
                })
                .collect()
        };
        let assumptions = livenesses(Section::EnvLiveness, "assumption");
        let guarantees = livenesses(Section::SysLiveness, "guarantee");
        Ok(Game {
            names: order
                .iter()
                .map(|&v| spec.variables[v].name.as_str())
                .collect(),
            ni: spec.inputs().len(),
            n: order.len(),
            env_init: Conj::new(&mut compiler, &[Section::EnvInit]),
            sys_init: Conj::new(&mut compiler, &[Section::SysInit]),
            both_init: Conj::new(&mut compiler, &[Section::EnvInit, Section::SysInit]),
            none: Conj::new(&mut compiler, &[]),
            env_trans: Conj::new(&mut compiler, &[Section::EnvTrans]),
            sys_trans: Conj::new(&mut compiler, &[Section::SysTrans]),
            assumptions,
            guarantees,
        })
    }

    fn check_shape<N>(
        &self,
        m: &Machine<N>,
        nodes: &[(&[bool], &[usize])],
    ) -> Result<(), CheckFailure> {
        let (variables, num_inputs, initial) = (&m.variables, m.num_inputs, &m.initial);
        let shape = |m: String| Err(CheckFailure::Shape(m));
        if variables.len() != self.n || variables.iter().zip(&self.names).any(|(a, b)| a != b) {
            return shape(format!(
                "its variables are [{}], the specification's (inputs, then outputs) are [{}]",
                variables.join(", "),
                self.names.join(", ")
            ));
        }
        if num_inputs != self.ni {
            return shape(format!(
                "it declares {num_inputs} inputs, the specification has {}",
                self.ni
            ));
        }
        for (id, (state, succ)) in nodes.iter().enumerate() {
            if state.len() != self.n {
                return shape(format!(
                    "node {id} has {} values, the specification has {} variables",
                    state.len(),
                    self.n
                ));
            }
            if let Some(s) = succ.iter().find(|&&s| s >= nodes.len()) {
                return shape(format!(
                    "node {id} has successor {s}, but there are only {} nodes",
                    nodes.len()
                ));
            }
        }
        if let Some(i) = initial.iter().find(|&&i| i >= nodes.len()) {
            return shape(format!(
                "initial node {i} does not exist (there are {} nodes)",
                nodes.len()
            ));
        }
        Ok(())
    }

    /// `name=0/1` for the variables in `range` of the state order.
    fn show_part(&self, values: &[bool], offset: usize) -> String {
        let mut out = String::new();
        for (k, &b) in values.iter().enumerate() {
            if k > 0 {
                out.push_str(", ");
            }
            let _ = write!(out, "{}={}", self.names[offset + k], b as u8);
        }
        if out.is_empty() {
            out.push_str("(no variables)");
        }
        out
    }

    fn show(&self, state: &[bool]) -> String {
        self.show_part(state, 0)
    }

    /// A fresh assignment: current state `state` (or unknown), next state unknown.
    fn assignment(&self, state: Option<&[bool]>) -> Vec<u8> {
        let mut asg = vec![UNKNOWN; 2 * self.n];
        if let Some(state) = state {
            self.set(&mut asg, 0, state);
        }
        asg
    }

    fn set(&self, asg: &mut [u8], offset: usize, values: &[bool]) {
        for (k, &b) in values.iter().enumerate() {
            asg[offset + k] = b as u8;
        }
    }

    fn read(asg: &[u8], slots: std::ops::Range<usize>) -> Vec<bool> {
        asg[slots].iter().map(|&v| v == TRUE).collect()
    }

    fn slots(range: std::ops::Range<usize>) -> Vec<u32> {
        range.map(|s| s as u32).collect()
    }

    fn explore(&self, nodes: &[(&[bool], &[usize])], initial: &[usize]) -> Graph {
        let mut local = vec![usize::MAX; nodes.len()];
        let mut order = Vec::new();
        let mut queue = VecDeque::new();
        for &i in initial {
            if local[i] == usize::MAX {
                local[i] = order.len();
                order.push(i);
                queue.push_back(i);
            }
        }
        while let Some(u) = queue.pop_front() {
            for &v in nodes[u].1 {
                if local[v] == usize::MAX {
                    local[v] = order.len();
                    order.push(v);
                    queue.push_back(v);
                }
            }
        }
        let mut adj = vec![Vec::new(); order.len()];
        let mut edges = Vec::new();
        for (lu, &u) in order.iter().enumerate() {
            for &v in nodes[u].1 {
                adj[lu].push((local[v], edges.len()));
                edges.push((lu, local[v]));
            }
        }
        Graph { order, adj, edges }
    }

    /// Per liveness, per edge: whether the transition satisfies it.
    fn edge_labels(
        &self,
        nodes: &[(&[bool], &[usize])],
        graph: &Graph,
        livenesses: &[Liveness],
    ) -> Vec<Vec<bool>> {
        let mut labels = vec![Vec::with_capacity(graph.edges.len()); livenesses.len()];
        let mut asg = self.assignment(None);
        let (mut candidates, mut buf) = (Vec::new(), Vec::new());
        for &(u, v) in &graph.edges {
            self.set(&mut asg, 0, nodes[graph.order[u]].0);
            self.set(&mut asg, self.n, nodes[graph.order[v]].0);
            for (l, live) in labels.iter_mut().zip(livenesses) {
                l.push(live.holds(&asg, &mut candidates, &mut buf));
            }
        }
        labels
    }

    fn describe_nodes(&self, nodes: &[(&[bool], &[usize])], cycle: &[usize]) -> String {
        const SHOWN: usize = 12;
        let mut out = String::new();
        for (k, &id) in cycle.iter().enumerate() {
            if k == SHOWN {
                let _ = write!(out, " → … ({} more)", cycle.len() - SHOWN);
                break;
            }
            if k > 0 {
                out.push_str(" → ");
            }
            let _ = write!(out, "{id} ({})", self.show(nodes[id].0));
        }
        out
    }

    // --- moves --------------------------------------------------------------------------------

    /// The initial nodes, as one round of play from nothing: the environment picks the
    /// initial inputs (θe), then the system the outputs (θs); under robotics semantics the
    /// environment picks the whole state (θe ∧ θs).
    fn check_initial(
        &self,
        nodes: &[(&[bool], &[usize])],
        initial: &[usize],
        player: Player,
        semantics: InitSemantics,
        report: &mut CheckReport,
    ) -> Result<(), CheckFailure> {
        let (split, env, sys, no_target) = match semantics {
            InitSemantics::Default => (
                self.ni,
                (&self.env_init, "ENV_INIT"),
                (&self.sys_init, "SYS_INIT"),
                "every initial input allowed by ENV_INIT admits an initial output allowed by \
                 SYS_INIT",
            ),
            InitSemantics::Robotics => (
                self.n,
                (&self.both_init, "ENV_INIT and SYS_INIT"),
                (&self.none, "nothing"),
                "the environment must show an initial state allowed by ENV_INIT and SYS_INIT \
                 that it wins (robotics semantics)",
            ),
        };
        let round = Round {
            from: None,
            at: 0,
            split,
            n: self.n,
            env,
            sys,
            verbs: ["start with", "start with"],
            no_target,
        };
        let mut asg = self.assignment(None);
        self.check_round(&round, &mut asg, initial, nodes, player, report)
    }

    /// The successors of every reachable node before the frontier `expanded`, each node's as
    /// one round of play: the environment picks the next inputs (ρe), then the system the
    /// next outputs (ρs).
    fn check_moves(
        &self,
        nodes: &[(&[bool], &[usize])],
        graph: &Graph,
        player: Player,
        expanded: usize,
        report: &mut CheckReport,
    ) -> Result<(), CheckFailure> {
        for &u in graph.order.iter().filter(|&&u| u < expanded) {
            let (state, succ) = nodes[u];
            let round = Round {
                from: Some((u, state)),
                at: self.n,
                split: self.ni,
                n: self.n,
                env: (&self.env_trans, "ENV_TRANS"),
                sys: (&self.sys_trans, "SYS_TRANS"),
                verbs: ["move to", "respond with"],
                no_target: "after every move allowed by ENV_TRANS the system has a response \
                            allowed by SYS_TRANS (or the environment has no move at all)",
            };
            let mut asg = self.assignment(Some(state));
            self.check_round(&round, &mut asg, succ, nodes, player, report)?;
        }
        Ok(())
    }

    /// Checks that `targets` are legal outcomes of `round` and answer every pick of the
    /// opponent of `player`.
    fn check_round(
        &self,
        round: &Round,
        asg: &mut [u8],
        targets: &[usize],
        nodes: &[(&[bool], &[usize])],
        player: Player,
        report: &mut CheckReport,
    ) -> Result<(), CheckFailure> {
        let mut buf = Vec::new();
        for &v in targets {
            self.set(asg, round.at, nodes[v].0);
            let conjs = [round.env.0, round.sys.0];
            if let Some(c) = conjs.iter().find_map(|c| c.first_false(asg, &mut buf)) {
                let what = format!("{} violates {c}", round.name(self, v, nodes));
                return Err(round.fail(self, Some(v), what));
            }
        }
        match player {
            Player::System => self.check_env_answered(round, asg, targets, nodes, report),
            Player::Environment => self.check_sys_answered(round, asg, targets, nodes, report),
        }
    }

    /// The system's machine: every pick of the environment is the start of some target.
    fn check_env_answered(
        &self,
        round: &Round,
        asg: &mut [u8],
        targets: &[usize],
        nodes: &[(&[bool], &[usize])],
        report: &mut CheckReport,
    ) -> Result<(), CheckFailure> {
        let have: HashSet<&[bool]> = targets
            .iter()
            .map(|&v| &nodes[v].0[..round.split])
            .collect();
        asg[round.sys_slots()].fill(FALSE);
        let Some(x) = round
            .env
            .0
            .unanswered(asg, round.env_slots(), &have, report)
        else {
            return Ok(());
        };
        let what = format!(
            "the environment may {} {} (allowed by {}), but no {} has these values",
            round.verbs[0],
            self.show_part(&x, 0),
            round.env.1,
            round.target()
        );
        Err(round.fail(self, None, what))
    }

    /// The environment's machine: the targets make one pick of the environment (or several,
    /// for the initial nodes), and for each every response of the system is a target; without
    /// targets, some pick of the environment must leave the system no response.
    fn check_sys_answered(
        &self,
        round: &Round,
        asg: &mut [u8],
        targets: &[usize],
        nodes: &[(&[bool], &[usize])],
        report: &mut CheckReport,
    ) -> Result<(), CheckFailure> {
        if targets.is_empty() && !self.env_can_trap(round, asg) {
            let what = format!("there is no {}, but {}", round.target(), round.no_target);
            return Err(round.fail(self, None, what));
        }
        let mut picks: BTreeMap<&[bool], HashSet<&[bool]>> = BTreeMap::new();
        for &v in targets {
            let (x, y) = nodes[v].0.split_at(round.split);
            picks.entry(x).or_default().insert(y);
            if round.from.is_some() && picks.len() > 1 {
                let (a, b) = (
                    round.name(self, targets[0], nodes),
                    round.name(self, v, nodes),
                );
                let what =
                    format!("{a} and {b} have different inputs: the environment must fix one move");
                return Err(round.fail(self, None, what));
            }
        }
        for (x, ys) in picks {
            self.set(asg, round.at, x);
            if let Some(y) = round.sys.0.unanswered(asg, round.sys_slots(), &ys, report) {
                let what = format!(
                    "when the environment picks {}, the system may {} {} (allowed by {}), but \
                     no {} has these values",
                    self.show_part(x, 0),
                    round.verbs[1],
                    self.show_part(&y, round.split),
                    round.sys.1,
                    round.target()
                );
                return Err(round.fail(self, None, what));
            }
        }
        Ok(())
    }

    /// Whether some pick of the environment in `round` leaves the system no response.
    fn env_can_trap(&self, round: &Round, asg: &mut [u8]) -> bool {
        asg[round.sys_slots()].fill(FALSE);
        asg[round.env_slots()].fill(UNKNOWN);
        let (env_free, sys_free) = (
            Self::slots(round.env_slots()),
            Self::slots(round.sys_slots()),
        );
        let mut trapped = false;
        round
            .env
            .0
            .for_each_model(asg, &env_free, &mut Vec::new(), &mut |a| {
                let mut inner = a.to_vec();
                inner[round.sys_slots()].fill(UNKNOWN);
                trapped =
                    round
                        .sys
                        .0
                        .for_each_model(&mut inner, &sys_free, &mut Vec::new(), &mut |_| false);
                !trapped
            });
        trapped
    }

    // --- liveness -----------------------------------------------------------------------------

    /// No reachable cycle is won by the opponent of `player`: for the system, none misses a
    /// guarantee while it hits every assumption; for the environment, none hits every
    /// guarantee, and none misses an assumption.
    fn check_liveness(
        &self,
        nodes: &[(&[bool], &[usize])],
        graph: &Graph,
        player: Player,
        report: &mut CheckReport,
    ) -> Result<(), CheckFailure> {
        let env = self.edge_labels(nodes, graph, &self.assumptions);
        let sys = self.edge_labels(nodes, graph, &self.guarantees);
        let count = &mut report.cyclic_components;
        let show = |cycle: &[usize]| self.describe_nodes(nodes, cycle);
        let failure = match player {
            Player::System => self.guarantees.iter().zip(&sys).find_map(|(g, missed)| {
                let cycle = find_cycle(graph, Some(missed), &env, count)?;
                let message = format!(
                    "{} is never satisfied on the reachable cycle {}, on which every environment \
                     assumption holds infinitely often",
                    g.name,
                    show(&cycle)
                );
                Some((cycle, message))
            }),
            Player::Environment => find_cycle(graph, None, &sys, count)
                .map(|cycle| {
                    let message = format!(
                        "the system can satisfy every guarantee by looping through {}",
                        show(&cycle)
                    );
                    (cycle, message)
                })
                .or_else(|| {
                    self.assumptions.iter().zip(&env).find_map(|(a, missed)| {
                        let cycle = find_cycle(graph, Some(missed), &[], count)?;
                        let message = format!(
                            "the environment violates {} forever on the reachable cycle {}",
                            a.name,
                            show(&cycle)
                        );
                        Some((cycle, message))
                    })
                }),
        };
        match failure {
            Some((cycle, message)) => Err(CheckFailure::Liveness { cycle, message }),
            None => Ok(()),
        }
    }
}

/// One round of play: from a node's state (its successors) or from nothing (the initial
/// nodes), the environment picks its part of the new state, then the system the rest.
struct Round<'g> {
    /// The node and its state, or none for the initial nodes.
    from: Option<(usize, &'g [bool])>,
    /// Where the new state sits in the assignment: 0 (initial) or n (next state).
    at: usize,
    /// How many of the new state's `n` variables the environment picks.
    split: usize,
    n: usize,
    /// What the environment's and the system's picks must satisfy, with the rules' names.
    env: (&'g Conj, &'static str),
    sys: (&'g Conj, &'static str),
    /// The environment's and the system's picks in messages.
    verbs: [&'static str; 2],
    /// Why a machine of the environment without targets fails.
    no_target: &'static str,
}

impl Round<'_> {
    fn env_slots(&self) -> std::ops::Range<usize> {
        self.at..self.at + self.split
    }

    fn sys_slots(&self) -> std::ops::Range<usize> {
        self.at + self.split..self.at + self.n
    }

    fn target(&self) -> &'static str {
        match self.from {
            Some(_) => "successor",
            None => "initial node",
        }
    }

    /// `successor 2 (r=1, g=0)`.
    fn name(&self, game: &Game, v: usize, nodes: &[(&[bool], &[usize])]) -> String {
        format!("{} {v} ({})", self.target(), game.show(nodes[v].0))
    }

    /// The failure `what`, blaming node `from` (a move) or the initial node `culprit`.
    fn fail(&self, game: &Game, culprit: Option<usize>, what: String) -> CheckFailure {
        match self.from {
            Some((node, state)) => CheckFailure::Transition {
                node,
                message: format!("at ({}), {what}", game.show(state)),
            },
            None => CheckFailure::Initial {
                node: culprit,
                message: what,
            },
        }
    }
}

/// A cycle (node ids, first = last) of the graph restricted to the edges without the label
/// `avoid`, with an edge for each of `hits`, if there is one; counts the components examined.
fn find_cycle(
    graph: &Graph,
    avoid: Option<&[bool]>,
    hits: &[Vec<bool>],
    components: &mut usize,
) -> Option<Vec<usize>> {
    let keep = |e: usize| avoid.is_none_or(|a| !a[e]);
    let comp = sccs(&graph.adj, &keep);
    for summary in summarize(graph, &comp, &keep, hits) {
        *components += 1;
        let witnesses: Option<Vec<usize>> = summary.labelled.iter().copied().collect();
        if let Some(mut through) = witnesses {
            if through.is_empty() {
                through.push(summary.first_edge);
            }
            let cycle = witness_cycle(graph, &comp, &keep, &through);
            return Some(cycle.iter().map(|&l| graph.order[l]).collect());
        }
    }
    None
}

// ---------------------------------------------------------------------------------------------
// Graph algorithms (iterative, no recursion).

/// Strongly connected components of the graph restricted to the edges `keep` accepts
/// (iterative Tarjan). Returns the component of each node.
fn sccs(adj: &[Vec<(usize, usize)>], keep: &dyn Fn(usize) -> bool) -> Vec<usize> {
    const NONE: usize = usize::MAX;
    let n = adj.len();
    let mut index = vec![NONE; n];
    let mut low = vec![0; n];
    let mut on_stack = vec![false; n];
    let mut stack = Vec::new();
    let mut comp = vec![NONE; n];
    let mut next_index = 0;
    let mut next_comp = 0;
    // The explicit call stack: (node, position in its adjacency list).
    let mut calls: Vec<(usize, usize)> = Vec::new();
    for root in 0..n {
        if index[root] != NONE {
            continue;
        }
        index[root] = next_index;
        low[root] = next_index;
        next_index += 1;
        stack.push(root);
        on_stack[root] = true;
        calls.push((root, 0));
        while let Some(&(v, pos)) = calls.last() {
            if pos < adj[v].len() {
                calls.last_mut().expect("non-empty").1 += 1;
                let (w, e) = adj[v][pos];
                if !keep(e) {
                    continue;
                }
                if index[w] == NONE {
                    index[w] = next_index;
                    low[w] = next_index;
                    next_index += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    calls.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                calls.pop();
                if let Some(&(parent, _)) = calls.last() {
                    low[parent] = low[parent].min(low[v]);
                }
                if low[v] == index[v] {
                    loop {
                        let w = stack.pop().expect("Tarjan stack holds v");
                        on_stack[w] = false;
                        comp[w] = next_comp;
                        if w == v {
                            break;
                        }
                    }
                    next_comp += 1;
                }
            }
        }
    }
    comp
}

/// Whether edge `e` is kept and inside one component.
fn internal(graph: &Graph, comp: &[usize], keep: &dyn Fn(usize) -> bool, e: usize) -> bool {
    let (u, v) = graph.edges[e];
    keep(e) && comp[u] == comp[v]
}

/// A component with at least one internal kept edge.
struct Summary {
    /// Its first internal kept edge.
    first_edge: usize,
    /// For each label, its first internal kept edge carrying the label.
    labelled: Vec<Option<usize>>,
}

/// One pass over the edges: the components that contain a cycle of kept edges, in order of
/// their first internal edge, with which labels their internal edges carry.
fn summarize(
    graph: &Graph,
    comp: &[usize],
    keep: &dyn Fn(usize) -> bool,
    labels: &[Vec<bool>],
) -> Vec<Summary> {
    let mut position = vec![usize::MAX; graph.order.len()];
    let mut out: Vec<Summary> = Vec::new();
    for e in 0..graph.edges.len() {
        if !internal(graph, comp, keep, e) {
            continue;
        }
        let c = comp[graph.edges[e].0];
        if position[c] == usize::MAX {
            position[c] = out.len();
            out.push(Summary {
                first_edge: e,
                labelled: vec![None; labels.len()],
            });
        }
        let summary = &mut out[position[c]];
        for (slot, hits) in summary.labelled.iter_mut().zip(labels) {
            if slot.is_none() && hits[e] {
                *slot = Some(e);
            }
        }
    }
    out
}

/// A cycle (local node ids, first = last) through the given internal edges of one component,
/// joined by shortest paths of internal kept edges.
fn witness_cycle(
    graph: &Graph,
    comp: &[usize],
    keep: &dyn Fn(usize) -> bool,
    through: &[usize],
) -> Vec<usize> {
    let start = graph.edges[through[0]].0;
    let mut cycle = vec![start];
    let mut at = start;
    for &e in through {
        let (u, v) = graph.edges[e];
        cycle.extend(path(graph, comp, keep, at, u));
        cycle.push(v);
        at = v;
    }
    cycle.extend(path(graph, comp, keep, at, start));
    cycle
}

/// A shortest path from `from` to `to` over internal kept edges, without `from` itself.
fn path(
    graph: &Graph,
    comp: &[usize],
    keep: &dyn Fn(usize) -> bool,
    from: usize,
    to: usize,
) -> Vec<usize> {
    if from == to {
        return Vec::new();
    }
    let mut parent: HashMap<usize, usize> = HashMap::new();
    let mut queue = VecDeque::from([from]);
    while let Some(u) = queue.pop_front() {
        for &(v, e) in &graph.adj[u] {
            if !internal(graph, comp, keep, e) || v == from || parent.contains_key(&v) {
                continue;
            }
            parent.insert(v, u);
            if v == to {
                let mut out = vec![to];
                let mut at = to;
                while let Some(&p) = parent.get(&at) {
                    if p == from {
                        break;
                    }
                    out.push(p);
                    at = p;
                }
                out.reverse();
                return out;
            }
            queue.push_back(v);
        }
    }
    unreachable!("nodes of one strongly connected component are connected")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::slugsin::parse_str;
    use crate::strategy::{CounterNode, CounterStrategy, Strategy, StrategyNode};

    fn spec(text: &str) -> Spec {
        parse_str("test.slugsin", text).expect("test spec parses")
    }

    fn bits(s: &str) -> Vec<bool> {
        s.chars().map(|c| c == '1').collect()
    }

    /// A strategy over inputs r, outputs g; nodes are (state bits, successors).
    fn strategy(nodes: &[(&str, &[usize])], initial: &[usize]) -> Strategy {
        Strategy {
            variables: vec!["r".into(), "g".into()],
            num_inputs: 1,
            nodes: nodes
                .iter()
                .map(|&(s, succ)| StrategyNode {
                    rank: 0,
                    state: bits(s),
                    successors: succ.to_vec(),
                })
                .collect(),
            initial: initial.to_vec(),
        }
    }

    fn counter(nodes: &[(&str, &[usize])], initial: &[usize]) -> CounterStrategy {
        CounterStrategy {
            variables: vec!["r".into(), "g".into()],
            num_inputs: 1,
            nodes: nodes
                .iter()
                .map(|&(s, succ)| CounterNode {
                    goal: 0,
                    assumption: 0,
                    state: bits(s),
                    successors: succ.to_vec(),
                })
                .collect(),
            initial: initial.to_vec(),
        }
    }

    /// Grant exactly when requested; the grant must drop infinitely often, and the
    /// environment promises to drop the request infinitely often.
    const FOLLOW: &str = "[INPUT]\nr\n[OUTPUT]\ng\n[ENV_LIVENESS]\n! r'\n[SYS_TRANS]\n| ! r' g'\n\
                          [SYS_LIVENESS]\n! g'\n";

    /// g' = r': node 0 = (r=0, g=0), node 1 = (r=1, g=1).
    fn follow() -> Strategy {
        strategy(&[("00", &[0, 1]), ("11", &[0, 1])], &[0, 1])
    }

    fn message(e: CheckFailure) -> String {
        e.to_string()
    }

    #[test]
    fn accepts_a_winning_strategy() {
        let s = spec(FOLLOW);
        let report = check(&s, &follow(), InitSemantics::Default).unwrap();
        assert_eq!(report.nodes, 2);
        assert_eq!(report.reachable_nodes, 2);
        assert_eq!(report.edges, 4);
        // Two initial inputs plus two moves at each node.
        assert_eq!(report.moves_enumerated, 6);
        // The self-loop at node 1 misses the guarantee but also the assumption: allowed.
        assert_eq!(report.cyclic_components, 1);
        assert!(crate::explicit::solve(&s, InitSemantics::Default).unwrap());
    }

    /// A prefix is checked on its expanded nodes only, and never for liveness.
    #[test]
    fn prefixes_check_moves_before_the_frontier() {
        let s = spec(FOLLOW);
        // Node 1 is the frontier: no successors yet. Its missing moves are not an error.
        let mut st = follow();
        st.nodes[1].successors.clear();
        let report = check_prefix(&s, &st, InitSemantics::Default, 1).unwrap();
        assert!(!report.liveness_checked);
        assert_eq!(report.reachable_nodes, 2);
        // The same machine, claimed complete, is rejected.
        assert!(check(&s, &st, InitSemantics::Default).is_err());
        // A wrong move before the frontier is still caught.
        st.nodes[0].successors = vec![0];
        let e = check_prefix(&s, &st, InitSemantics::Default, 1).unwrap_err();
        assert!(matches!(e, CheckFailure::Transition { node: 0, .. }), "{e}");
        // Complete machines are checked for liveness.
        let full = check_prefix(&s, &follow(), InitSemantics::Default, 2).unwrap();
        assert!(full.liveness_checked);
    }

    #[test]
    fn rejects_a_dropped_successor() {
        let mut st = follow();
        st.nodes[0].successors = vec![0];
        let e = check(&spec(FOLLOW), &st, InitSemantics::Default).unwrap_err();
        assert!(matches!(e, CheckFailure::Transition { node: 0, .. }), "{e}");
        assert_eq!(
            message(e),
            "node 0: at (r=0, g=0), the environment may move to r=1 (allowed by ENV_TRANS), but \
             no successor has these values"
        );
    }

    #[test]
    fn rejects_a_successor_violating_sys_trans() {
        // Node 2 = (r=1, g=0): a request left unanswered.
        let st = strategy(
            &[("00", &[0, 2]), ("11", &[0, 1]), ("10", &[0, 1])],
            &[0, 1],
        );
        let e = check(&spec(FOLLOW), &st, InitSemantics::Default).unwrap_err();
        assert!(matches!(e, CheckFailure::Transition { node: 0, .. }), "{e}");
        let m = message(e);
        assert!(m.contains("successor 2 (r=1, g=0)"), "{m}");
        assert!(m.contains("SYS_TRANS clause #1 (line 8)"), "{m}");
    }

    #[test]
    fn rejects_a_move_the_environment_cannot_make() {
        // The environment must drop a request right after making it.
        let text = format!("{FOLLOW}[ENV_TRANS]\n| ! r ! r'\n");
        let s = spec(&text);
        let e = check(&s, &follow(), InitSemantics::Default).unwrap_err();
        assert!(matches!(e, CheckFailure::Transition { node: 1, .. }), "{e}");
        assert!(message(e).contains("ENV_TRANS clause #1 (line 12)"));
        let fixed = strategy(&[("00", &[0, 1]), ("11", &[0])], &[0, 1]);
        check(&s, &fixed, InitSemantics::Default).unwrap();
    }

    #[test]
    fn rejects_a_cycle_that_avoids_a_guarantee() {
        // Always grant: the guarantee ¬g' never holds although ¬r' does.
        let st = strategy(&[("01", &[0, 1]), ("11", &[0, 1])], &[0, 1]);
        let e = check(&spec(FOLLOW), &st, InitSemantics::Default).unwrap_err();
        let CheckFailure::Liveness { cycle, message } = e else {
            panic!("expected a liveness failure, got {e}");
        };
        assert!(
            message.contains("guarantee SYS_LIVENESS clause #1 (line 10)"),
            "{message}"
        );
        assert_eq!(cycle.first(), cycle.last());
        assert!(
            cycle.contains(&0),
            "the cycle must reach the node with r=0: {cycle:?}"
        );
    }

    #[test]
    fn initial_coverage() {
        let s = spec(FOLLOW);
        let mut st = follow();
        st.initial = vec![0];
        let e = check(&s, &st, InitSemantics::Default).unwrap_err();
        assert!(matches!(e, CheckFailure::Initial { node: None, .. }), "{e}");
        assert!(message(e).contains("start with r=1"));
        // Robotics semantics needs every state, e.g. (r=1, g=0), as an initial node.
        let e = check(&s, &follow(), InitSemantics::Robotics).unwrap_err();
        assert!(message(e).contains("may start with r=0, g=1 (allowed by ENV_INIT and SYS_INIT)"));
        let all = strategy(
            &[
                ("00", &[0, 1]),
                ("11", &[0, 1]),
                ("01", &[0, 1]),
                ("10", &[0, 1]),
            ],
            &[0, 1, 2, 3],
        );
        check(&s, &all, InitSemantics::Robotics).unwrap();
        // An initial node must satisfy SYS_INIT.
        let init = spec(&format!("{FOLLOW}[SYS_INIT]\n! g\n"));
        let e = check(&init, &all, InitSemantics::Robotics).unwrap_err();
        assert!(
            matches!(e, CheckFailure::Initial { node: Some(1), .. }),
            "{e}"
        );
        assert!(message(e).contains("SYS_INIT clause #1 (line 12)"));
    }

    #[test]
    fn rejects_a_wrong_shape() {
        let s = spec(FOLLOW);
        let mut st = follow();
        st.variables.swap(0, 1);
        assert!(matches!(
            check(&s, &st, InitSemantics::Default),
            Err(CheckFailure::Shape(_))
        ));
        let mut st = follow();
        st.nodes[1].successors.push(7);
        assert!(matches!(
            check(&s, &st, InitSemantics::Default),
            Err(CheckFailure::Shape(_))
        ));
        let mut st = follow();
        st.num_inputs = 2;
        assert!(matches!(
            check(&s, &st, InitSemantics::Default),
            Err(CheckFailure::Shape(_))
        ));
    }

    #[test]
    fn environment_deadlock_and_unreachable_nodes() {
        // No legal environment move: nodes without successors win.
        let s = spec("[INPUT]\nr\n[OUTPUT]\ng\n[ENV_TRANS]\n0\n[SYS_LIVENESS]\n0\n");
        // Node 2 is unreachable garbage and is not checked.
        let st = strategy(&[("00", &[]), ("10", &[]), ("11", &[2])], &[0, 1]);
        let report = check(&s, &st, InitSemantics::Default).unwrap();
        assert_eq!((report.reachable_nodes, report.edges), (2, 0));
        // With legal moves, a node without successors misses them.
        let e = check(&spec(FOLLOW), &st, InitSemantics::Default).unwrap_err();
        assert!(matches!(e, CheckFailure::Transition { node: 0, .. }), "{e}");
    }

    #[test]
    fn many_inputs_are_enumerated_lazily() {
        // 40 inputs, but ENV_TRANS pins all of them to the output: one legal move per node.
        let n = 40;
        let mut text = String::from("[INPUT]\n");
        for k in 0..n {
            text.push_str(&format!("x{k}\n"));
        }
        text.push_str("[OUTPUT]\ny\n[ENV_INIT]\n");
        for k in 0..n {
            text.push_str(&format!("! x{k}\n"));
        }
        text.push_str("[ENV_TRANS]\n");
        for k in 0..n {
            text.push_str(&format!("! ^ x{k}' y\n"));
        }
        text.push_str("[SYS_TRANS]\n! ^ y' ! y\n[SYS_LIVENESS]\ny'\n");
        let s = spec(&text);
        let mut variables: Vec<String> = (0..n).map(|k| format!("x{k}")).collect();
        variables.push("y".into());
        // ENV_TRANS forces x' = y (all 40 bits), SYS_TRANS forces y' = ¬y.
        let node = |x: bool, y: bool, succ: usize| StrategyNode {
            rank: 0,
            state: [vec![x; n], vec![y]].concat(),
            successors: vec![succ],
        };
        // (x=0…0, y=0) → (0…0, y=1) → (1…1, y=0) → (0…0, y=1): node 2's successor must
        // be node 1; node 0 (y=0) breaks y' = ¬y.
        let st = Strategy {
            variables,
            num_inputs: n,
            nodes: vec![
                node(false, false, 1),
                node(false, true, 2),
                node(true, false, 0),
            ],
            initial: vec![0],
        };
        let e = check(&s, &st, InitSemantics::Default).unwrap_err();
        assert!(matches!(e, CheckFailure::Transition { node: 2, .. }), "{e}");
        assert!(message(e).contains("SYS_TRANS"));
        let mut fixed = st.clone();
        fixed.nodes[2].successors = vec![1];
        let report = check(&s, &fixed, InitSemantics::Default).unwrap();
        // One initial input and one move per node, out of 2^40 assignments.
        assert_eq!(report.moves_enumerated, 1 + 3);
    }

    // --- counter-strategies ---------------------------------------------------------------

    /// Grant every request, and drop the grant infinitely often: the environment requests
    /// forever.
    const GREEDY: &str = "[INPUT]\nr\n[OUTPUT]\ng\n[SYS_TRANS]\n| ! r' g'\n[SYS_LIVENESS]\n! g'\n";

    fn request_forever() -> CounterStrategy {
        counter(&[("10", &[1]), ("11", &[1])], &[0, 1])
    }

    #[test]
    fn accepts_a_winning_counterstrategy() {
        let s = spec(GREEDY);
        let report = check(&s, &request_forever(), InitSemantics::Default).unwrap();
        assert_eq!((report.reachable_nodes, report.edges), (2, 2));
        assert!(!crate::explicit::solve(&s, InitSemantics::Default).unwrap());
        // Robotics semantics: one losing initial state suffices.
        let mut one = request_forever();
        one.initial = vec![1];
        check(&s, &one, InitSemantics::Robotics).unwrap();
        // Default semantics: the system picks the initial output, so both must be there.
        let e = check(&s, &one, InitSemantics::Default).unwrap_err();
        assert!(message(e).contains("may start with g=0"));
    }

    #[test]
    fn rejects_a_counterstrategy_the_system_escapes() {
        // The environment sometimes drops the request: the system drops the grant then.
        let cs = counter(
            &[("10", &[1]), ("11", &[2, 3]), ("00", &[1]), ("01", &[1])],
            &[0, 1],
        );
        let e = check(&spec(GREEDY), &cs, InitSemantics::Default).unwrap_err();
        let CheckFailure::Liveness { cycle, message } = e else {
            panic!("expected a liveness failure, got {e}");
        };
        assert!(message.contains("satisfy every guarantee"), "{message}");
        assert!(cycle.contains(&2), "{cycle:?}");
    }

    #[test]
    fn rejects_a_counterstrategy_violating_an_assumption() {
        let s = spec(&format!("{GREEDY}[ENV_LIVENESS]\n! r'\n"));
        let e = check(&s, &request_forever(), InitSemantics::Default).unwrap_err();
        let CheckFailure::Liveness { message, .. } = e else {
            panic!("expected a liveness failure, got {e}");
        };
        assert!(
            message.contains("assumption ENV_LIVENESS clause #1 (line 10)"),
            "{message}"
        );
        assert!(crate::explicit::solve(&s, InitSemantics::Default).unwrap());
    }

    #[test]
    fn counterstrategy_moves() {
        let s = spec(GREEDY);
        // After r' = 0 the system may answer g' = 0 or g' = 1: both must be successors.
        let cs = counter(&[("10", &[1]), ("11", &[2]), ("00", &[1])], &[0, 1]);
        let e = check(&s, &cs, InitSemantics::Default).unwrap_err();
        assert!(matches!(e, CheckFailure::Transition { node: 1, .. }), "{e}");
        assert!(message(e).contains("respond with g=1"));
        // Successors with different inputs.
        let cs = counter(&[("10", &[1]), ("11", &[1, 2]), ("01", &[1])], &[0, 1]);
        let e = check(&s, &cs, InitSemantics::Default).unwrap_err();
        assert!(message(e).contains("different inputs"));
        // A successor the system may not choose.
        let cs = counter(&[("10", &[0, 1]), ("11", &[1])], &[0, 1]);
        let e = check(&s, &cs, InitSemantics::Default).unwrap_err();
        assert!(matches!(e, CheckFailure::Transition { node: 0, .. }), "{e}");
        assert!(message(e).contains("violates SYS_TRANS clause #1 (line 6)"));
        // A node without successors is only fine if the system can be trapped.
        let cs = counter(&[("10", &[]), ("11", &[])], &[0, 1]);
        assert!(check(&s, &cs, InitSemantics::Default).is_err());
        let trap = spec("[INPUT]\nr\n[OUTPUT]\ng\n[SYS_TRANS]\n! r'\n");
        check(&trap, &cs, InitSemantics::Default).unwrap();
        assert!(!crate::explicit::solve(&trap, InitSemantics::Default).unwrap());
    }

    #[test]
    fn counterstrategy_initial_nodes() {
        // No initial output exists: the environment wins without moving.
        let s = spec("[INPUT]\nr\n[OUTPUT]\ng\n[SYS_INIT]\n& g ! r\n");
        let empty = counter(&[], &[]);
        check(&s, &empty, InitSemantics::Default).unwrap();
        assert!(check(&spec(GREEDY), &empty, InitSemantics::Default).is_err());
        assert!(check(&s, &empty, InitSemantics::Robotics).is_err());
        // The environment's initial input must satisfy ENV_INIT.
        let s = spec(&format!("{GREEDY}[ENV_INIT]\n! r\n"));
        let e = check(&s, &request_forever(), InitSemantics::Default).unwrap_err();
        assert!(
            matches!(e, CheckFailure::Initial { node: Some(0), .. }),
            "{e}"
        );
        assert!(message(e).contains("ENV_INIT clause #1 (line 10)"));
    }

    // --- tampered machines, either player ------------------------------------------------

    /// `m` with a new node of state `state` (a copy of `from`'s memory) as the first successor
    /// of node `from`.
    fn redirect<N: MachineNode + Clone>(m: &Machine<N>, from: usize, state: &str) -> Machine<N> {
        let mut m = m.clone();
        let memory = m.nodes[from].memory();
        m.nodes.push(N::new(&memory, bits(state), vec![from]));
        m.nodes[from].successors_mut()[0] = m.nodes.len() - 1;
        m
    }

    /// The explicit solver's strategy for FOLLOW and counter-strategy for GREEDY.
    fn built() -> (Strategy, CounterStrategy) {
        let semantics = InitSemantics::Default;
        let st = crate::explicit::synthesize(&spec(FOLLOW), semantics).unwrap();
        let cs = crate::explicit::counter_synthesize(&spec(GREEDY), semantics).unwrap();
        (
            st.expect("FOLLOW is realizable"),
            cs.expect("GREEDY is not"),
        )
    }

    /// An edge to a state that breaks ρs (r'=1, g'=0), or ρe, is caught for both players.
    #[test]
    fn rejects_an_edge_changed_to_an_illegal_move() {
        fn illegal<N: MachineNode + Clone>(s: &Spec, m: &Machine<N>, state: &str) -> String {
            check(s, m, InitSemantics::Default).unwrap();
            let from = m.initial[0];
            let e = check(s, &redirect(m, from, state), InitSemantics::Default).unwrap_err();
            assert!(
                matches!(e, CheckFailure::Transition { node, .. } if node == from),
                "{e}"
            );
            message(e)
        }
        let (st, cs) = built();
        assert!(illegal(&spec(FOLLOW), &st, "10").contains("violates SYS_TRANS clause #1"));
        assert!(illegal(&spec(GREEDY), &cs, "10").contains("violates SYS_TRANS clause #1"));
        // ρe: the environment may not raise the request twice in a row.
        let no_repeat = "[ENV_TRANS]\n| ! r ! r'\n";
        let s = spec(&format!("{FOLLOW}{no_repeat}"));
        let st = crate::explicit::synthesize(&s, InitSemantics::Default)
            .unwrap()
            .unwrap();
        let from = st
            .initial
            .iter()
            .copied()
            .find(|&i| st.nodes[i].state[0])
            .unwrap();
        let e = check(&s, &redirect(&st, from, "11"), InitSemantics::Default).unwrap_err();
        assert!(message(e).contains("violates ENV_TRANS clause #1"));
        let s = spec(&format!("{GREEDY}{no_repeat}"));
        let e = check(&s, &cs, InitSemantics::Default).unwrap_err();
        assert!(
            message(e).contains("violates ENV_TRANS clause #1"),
            "{cs:?}"
        );
    }

    /// A built strategy whose loop misses the guarantee (it always grants) is rejected.
    #[test]
    fn rejects_a_built_strategy_whose_loop_misses_a_goal() {
        let (mut st, _) = built();
        st.nodes.iter_mut().for_each(|n| n.state[1] = true);
        let e = check(&spec(FOLLOW), &st, InitSemantics::Default).unwrap_err();
        let CheckFailure::Liveness { cycle, message } = e else {
            panic!("expected a liveness failure, got {e}");
        };
        assert!(
            message.contains("guarantee SYS_LIVENESS clause #1"),
            "{message}"
        );
        assert!(
            cycle.len() >= 2 && cycle.first() == cycle.last(),
            "{cycle:?}"
        );
    }

    /// A built counter-strategy that lets the system win is rejected: on a loop that
    /// satisfies every guarantee, or that breaks an assumption.
    #[test]
    fn rejects_a_built_counterstrategy_that_lets_the_system_win() {
        let (_, cs) = built();
        // Without SYS_TRANS the system may drop the grant: the same moves now miss responses,
        // and once they are added (g'=0 answered too) the system satisfies its guarantee.
        let free = spec("[INPUT]\nr\n[OUTPUT]\ng\n[SYS_LIVENESS]\n! g'\n");
        assert!(matches!(
            check(&free, &cs, InitSemantics::Default),
            Err(CheckFailure::Transition { .. })
        ));
        let answered = counter(&[("10", &[0, 1]), ("11", &[0, 1])], &[0, 1]);
        let e = check(&free, &answered, InitSemantics::Default).unwrap_err();
        assert!(message(e).contains("satisfy every guarantee"));
        // The environment must drop the request infinitely often: requesting forever loses.
        let assumed = spec(&format!("{GREEDY}[ENV_LIVENESS]\n! r'\n"));
        let e = check(&assumed, &cs, InitSemantics::Default).unwrap_err();
        assert!(message(e).contains("violates assumption ENV_LIVENESS clause #1"));
    }

    #[test]
    fn rejects_specs_breaking_section_rules() {
        let mut s = spec(GREEDY);
        let g = s.variable("g").unwrap();
        let bad = s.exprs.var(g, true);
        s.push(Section::EnvTrans, bad, SourceLoc { line: 3, col: 1 });
        assert!(matches!(
            check(&s, &follow(), InitSemantics::Default),
            Err(CheckFailure::Spec(_))
        ));
    }

    /// A shift register of 15 of 20 inputs: 32,768 reachable nodes, 65,536 edges.
    /// `cargo test -p gr1 --lib check::tests::speed -- --ignored --nocapture`
    #[test]
    #[ignore = "timing only"]
    fn speed() {
        let (n, shifted) = (20, 15);
        let mut text = String::from("[INPUT]\n");
        (0..n).for_each(|k| text.push_str(&format!("x{k}\n")));
        text.push_str("[OUTPUT]\ny\n[ENV_INIT]\n");
        (0..n).for_each(|k| text.push_str(&format!("! x{k}\n")));
        text.push_str("[ENV_TRANS]\n");
        for k in 1..n {
            let from = if k < shifted { k - 1 } else { k };
            text.push_str(&format!("! ^ x{k}' x{from}\n"));
        }
        text.push_str("[SYS_TRANS]\n! ^ y' x0'\n[ENV_LIVENESS]\nx0'\n[SYS_LIVENESS]\ny'\n");
        let s = spec(&text);
        let mask = (1usize << shifted) - 1;
        let nodes = (0..1usize << shifted)
            .map(|v| {
                let mut state: Vec<bool> = (0..n).map(|k| k < shifted && v >> k & 1 == 1).collect();
                state.push(v & 1 == 1);
                StrategyNode {
                    rank: 0,
                    state,
                    successors: vec![(v << 1) & mask, ((v << 1) & mask) | 1],
                }
            })
            .collect();
        let mut variables: Vec<String> = (0..n).map(|k| format!("x{k}")).collect();
        variables.push("y".into());
        let st = Strategy {
            variables,
            num_inputs: n,
            nodes,
            initial: vec![0],
        };
        let start = std::time::Instant::now();
        let report = check(&s, &st, InitSemantics::Default).unwrap();
        eprintln!("{report:?} in {:?}", start.elapsed());
        assert_eq!(report.edges, 1 << (shifted + 1));
    }
}
