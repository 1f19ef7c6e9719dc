//! The BDD encoding of a [`Spec`]: a manager, one BDD variable per spec variable and copy
//! (unprimed, primed), the cubes the fixpoints quantify over, and the six sections as BDDs.
//!
//! Variable order: spec variables in declaration order, each unprimed copy directly followed
//! by its primed copy (interleaved x/x'), so priming a set moves every node one level down
//! and stays linear in size.

use super::SynthError;
use crate::spec::{Node, NodeId, Spec, VarKind};
use oxidd::bcdd::{BCDDFunction, BCDDManagerRef};
use oxidd::{BooleanFunction, BooleanFunctionQuant, FunctionSubst, Manager, ManagerRef, Subst};

/// A Boolean function of the game, represented as a BDD with complement edges.
pub type Bdd = BCDDFunction;

/// Turns an allocation failure (the node table is full) into a [`SynthError`].
pub(crate) fn oom<T>(r: oxidd::util::AllocResult<T>) -> Result<T, SynthError> {
    r.map_err(|_| SynthError::NodeLimit)
}

/// The spec as BDDs over interleaved unprimed/primed variables.
pub struct Encoding {
    pub(crate) manager: BCDDManagerRef,
    /// `vars[v]` = (unprimed, primed) BDD variable of spec variable v.
    pub(crate) vars: Vec<(Bdd, Bdd)>,
    /// Conjunction of the primed inputs (for ∀x').
    pub(crate) post_inputs: Bdd,
    /// Conjunction of the primed outputs (for ∃y').
    pub(crate) post_outputs: Bdd,
    /// Conjunction of the unprimed inputs.
    pub(crate) pre_inputs: Bdd,
    /// Conjunction of the unprimed outputs.
    pub(crate) pre_outputs: Bdd,
    /// x ↦ x' for every variable: primes a set of states.
    prime: Subst<Bdd>,
    /// θe
    pub(crate) env_init: Bdd,
    /// θs
    pub(crate) sys_init: Bdd,
    /// ρe
    pub(crate) env_trans: Bdd,
    /// ρs
    pub(crate) sys_trans: Bdd,
    /// Jᵉᵢ (at least one: `TRUE` when the spec has none)
    pub(crate) env_live: Vec<Bdd>,
    /// Jˢⱼ (at least one: `TRUE` when the spec has none)
    pub(crate) sys_live: Vec<Bdd>,
}

impl Encoding {
    /// Builds the BDDs of `spec` in a manager holding at most `max_nodes` inner nodes.
    pub fn new(spec: &Spec, max_nodes: usize) -> Result<Encoding, SynthError> {
        let n = spec.variables.len();
        let capacity = max_nodes.clamp(1 << 10, u32::MAX as usize >> 1) as u32;
        // A large apply cache pays on large games but costs its allocation on small ones.
        let cache = (spec.exprs.len() * 256)
            .next_power_of_two()
            .clamp(1 << 14, 1 << 22)
            .min(capacity as usize);
        let manager = oxidd::bcdd::new_manager(capacity as usize, cache, 1);
        let flat: Vec<Bdd> = manager.with_manager_exclusive(|m| {
            let range = m.add_vars(2 * n as u32);
            range
                .map(|i| oom(Bdd::var(m, i)))
                .collect::<Result<Vec<_>, _>>()
        })?;
        let vars: Vec<(Bdd, Bdd)> = (0..n)
            .map(|v| (flat[2 * v].clone(), flat[2 * v + 1].clone()))
            .collect();
        let kinds: Vec<VarKind> = spec.variables.iter().map(|v| v.kind).collect();
        let t = manager.with_manager_shared(|m| Bdd::t(m));
        let cube = |kind: VarKind, primed: bool| -> Result<Bdd, SynthError> {
            let mut c = t.clone();
            for (v, k) in kinds.iter().enumerate() {
                if *k == kind {
                    let b = if primed { &vars[v].1 } else { &vars[v].0 };
                    c = oom(c.and(b))?;
                }
            }
            Ok(c)
        };
        let post_inputs = cube(VarKind::Input, true)?;
        let post_outputs = cube(VarKind::Output, true)?;
        let pre_inputs = cube(VarKind::Input, false)?;
        let pre_outputs = cube(VarKind::Output, false)?;
        let prime = Subst::new(
            (0..n as u32).map(|v| 2 * v).collect::<Vec<_>>(),
            vars.iter().map(|(_, p)| p.clone()).collect::<Vec<_>>(),
        );
        let mut enc = Encoding {
            manager,
            vars,
            post_inputs,
            post_outputs,
            pre_inputs,
            pre_outputs,
            prime,
            env_init: t.clone(),
            sys_init: t.clone(),
            env_trans: t.clone(),
            sys_trans: t.clone(),
            env_live: Vec::new(),
            sys_live: Vec::new(),
        };
        let all_roots: Vec<NodeId> = crate::spec::Section::ALL
            .iter()
            .flat_map(|&s| spec.section(s).iter().map(|c| c.root))
            .collect();
        let bdds = enc.formula_bdds(spec, &all_roots)?;
        let get = |id: NodeId| bdds[id.index()].clone().expect("root is in the cone");
        let conj = |clauses: &[crate::spec::Clause]| -> Result<Bdd, SynthError> {
            let mut acc = t.clone();
            for c in clauses {
                acc = oom(acc.and(&get(c.root)))?;
            }
            Ok(acc)
        };
        enc.env_init = conj(&spec.env_init)?;
        enc.sys_init = conj(&spec.sys_init)?;
        enc.env_trans = conj(&spec.env_trans)?;
        enc.sys_trans = conj(&spec.sys_trans)?;
        let live = |clauses: &[crate::spec::Clause]| -> Vec<Bdd> {
            if clauses.is_empty() {
                vec![t.clone()]
            } else {
                clauses.iter().map(|c| get(c.root)).collect()
            }
        };
        enc.env_live = live(&spec.env_liveness);
        enc.sys_live = live(&spec.sys_liveness);
        Ok(enc)
    }

    /// BDDs of every node in the cone of `roots` (indexed by node id), built bottom-up.
    fn formula_bdds(&self, spec: &Spec, roots: &[NodeId]) -> Result<Vec<Option<Bdd>>, SynthError> {
        let mut out: Vec<Option<Bdd>> = vec![None; spec.exprs.len()];
        let t = self.tru();
        let f = self.fals();
        for id in spec.exprs.cone(roots) {
            let g = |n: NodeId| out[n.index()].as_ref().expect("children first");
            let b = match spec.exprs.node(id) {
                Node::Const(true) => t.clone(),
                Node::Const(false) => f.clone(),
                Node::Var { var, primed } => {
                    if primed {
                        self.vars[var].1.clone()
                    } else {
                        self.vars[var].0.clone()
                    }
                }
                Node::Not(a) => oom(g(a).not())?,
                Node::And(a, b) => oom(g(a).and(g(b)))?,
                Node::Or(a, b) => oom(g(a).or(g(b)))?,
                Node::Xor(a, b) => oom(g(a).xor(g(b)))?,
                Node::Iff(a, b) => oom(g(a).equiv(g(b)))?,
                Node::Implies(a, b) => oom(g(a).imp(g(b)))?,
            };
            out[id.index()] = Some(b);
        }
        Ok(out)
    }

    /// The constant `TRUE`.
    pub fn tru(&self) -> Bdd {
        self.manager.with_manager_shared(|m| Bdd::t(m))
    }

    /// The constant `FALSE`.
    pub fn fals(&self) -> Bdd {
        self.manager.with_manager_shared(|m| Bdd::f(m))
    }

    /// S(x, y) ↦ S(x', y'): the set of states as a set of next states.
    pub fn prime(&self, s: &Bdd) -> Result<Bdd, SynthError> {
        oom(s.substitute(&self.prime))
    }

    /// The controllable predecessor of a transition target T(s, s'):
    /// cpre(T) = ∀x'. ρe → ∃y'. ρs ∧ T — the states from which the system can force a
    /// transition in T whatever legal input the environment picks.
    pub fn cpre(&self, target: &Bdd) -> Result<Bdd, SynthError> {
        let moves = oom(self.sys_trans.apply_exists(
            oxidd::BooleanOperator::And,
            target,
            &self.post_outputs,
        ))?;
        oom(self
            .env_trans
            .apply_forall(oxidd::BooleanOperator::Imp, &moves, &self.post_inputs))
    }

    /// The environment's predecessor of a transition target T(s, s'):
    /// epre(T) = ∃x'. ρe ∧ ∀y'. ρs → T — the dual of [`Encoding::cpre`].
    pub fn epre(&self, target: &Bdd) -> Result<Bdd, SynthError> {
        let forced = oom(self.sys_trans.apply_forall(
            oxidd::BooleanOperator::Imp,
            target,
            &self.post_outputs,
        ))?;
        oom(self
            .env_trans
            .apply_exists(oxidd::BooleanOperator::And, &forced, &self.post_inputs))
    }

    /// Number of inner nodes alive in the manager.
    pub fn live_nodes(&self) -> usize {
        self.manager.with_manager_shared(|m| m.num_inner_nodes())
    }

    /// Collects unreferenced nodes.
    pub fn gc(&self) {
        self.manager.with_manager_shared(|m| {
            m.gc();
        });
    }

    /// Number of spec variables.
    pub fn num_vars(&self) -> usize {
        self.vars.len()
    }

    /// The cube (conjunction of literals) of a full or partial assignment: `values[k]` is the
    /// value of spec variable `vars[k]`, primed or not.
    pub fn minterm(
        &self,
        vars: &[usize],
        values: &[bool],
        primed: bool,
    ) -> Result<Bdd, SynthError> {
        let mut c = self.tru();
        for (&v, &b) in vars.iter().zip(values) {
            let x = if primed {
                &self.vars[v].1
            } else {
                &self.vars[v].0
            };
            c = if b {
                oom(c.and(x))?
            } else {
                and_not(&c, x)?
            };
        }
        Ok(c)
    }

    /// One satisfying assignment of `f` on the given spec variables (unprimed or primed);
    /// variables `f` does not constrain are set to false. `None` when `f` is false.
    pub fn pick(&self, f: &Bdd, vars: &[usize], primed: bool) -> Option<Vec<bool>> {
        let cube = f.pick_cube(|_, _, _| false)?;
        Some(
            vars.iter()
                .map(|&v| {
                    let level = 2 * v + primed as usize;
                    matches!(cube.get(level), Some(oxidd::util::OptBool::True))
                })
                .collect(),
        )
    }

    /// Every assignment of `vars` (primed or not) that extends to a satisfying assignment of
    /// `f` (the projection of `f` onto `vars`), each once.
    pub fn enumerate(
        &self,
        f: &Bdd,
        vars: &[usize],
        primed: bool,
    ) -> Result<Vec<Vec<bool>>, SynthError> {
        let mut out = Vec::new();
        let mut rest = f.clone();
        while let Some(a) = self.pick(&rest, vars, primed) {
            let m = self.minterm(vars, &a, primed)?;
            rest = and_not(&rest, &m)?;
            out.push(a);
        }
        Ok(out)
    }

    /// ∃ over the given cube.
    pub fn exists(&self, f: &Bdd, cube: &Bdd) -> Result<Bdd, SynthError> {
        oom(f.exists(cube))
    }

    /// ∀ over the given cube.
    pub fn forall(&self, f: &Bdd, cube: &Bdd) -> Result<Bdd, SynthError> {
        oom(f.forall(cube))
    }
}

/// a ∧ ¬b (oxidd's strict implication `b < a`).
pub fn and_not(a: &Bdd, b: &Bdd) -> Result<Bdd, SynthError> {
    oom(b.imp_strict(a))
}

/// Whether `f` is the constant true.
pub fn is_true(f: &Bdd) -> bool {
    f.valid()
}

/// Whether `f` is the constant false.
pub fn is_false(f: &Bdd) -> bool {
    !f.satisfiable()
}
