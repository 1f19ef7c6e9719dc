//! The BDD encoding of a [`Spec`]: a manager, one BDD variable per spec variable and copy
//! (unprimed, primed), the cubes the fixpoints quantify over, and the six sections as BDDs.
//!
//! Variable order: each unprimed copy directly followed by its primed copy (interleaved
//! x/x'), so priming a set moves every node one level down and stays linear in size. The
//! spec variables start in a static order ([`StaticOrder`]) and are then sifted as blocks
//! (x, x') whenever the diagram doubles ([`Encoding::maybe_reorder`]); a sift is kept only
//! when a probe cpre does not get more expensive (`Encoding::reorder_now`). BDD variable
//! numbers never change (2v unprimed, 2v + 1 primed); only their levels do.

use super::order::{variable_order, StaticOrder};
use super::partition::Partition;
use super::reorder::{self, SiftLimits};
use super::SynthError;
use crate::spec::{Node, NodeId, Spec};
use oxidd::bcdd::{BCDDFunction, BCDDManagerRef};
use oxidd::{
    BooleanFunction, BooleanFunctionQuant, Function, FunctionSubst, Manager, ManagerRef, Subst,
};
use std::cell::{Cell, RefCell};
use std::collections::HashMap;
use std::time::{Duration, Instant};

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
    /// ρe and ρs split into their state invariants and steps (for [`Encoding::cpre`]).
    factored: Factored,
    /// Jᵉᵢ (at least one: `TRUE` when the spec has none)
    pub(crate) env_live: Vec<Bdd>,
    /// Jˢⱼ (at least one: `TRUE` when the spec has none)
    pub(crate) sys_live: Vec<Bdd>,
    /// ρs as clusters with an early quantification schedule (for [`Encoding::cpre`]).
    pub(crate) partition: Option<Partition>,
    /// Automatic sifting.
    pub(crate) auto: AutoReorder,
    /// Entries of the apply cache (every collection clears them all).
    cache_entries: usize,
}

/// A transition relation split into the clauses that mention no primed variable (a state
/// invariant I(s)) and the others (the step R(s, s')): ρ = I ∧ R.
struct Split {
    invariant: Bdd,
    step: Bdd,
}

/// ρe = Iₑ ∧ Rₑ and ρs = Iₛ ∧ Rₛ, plus the states where the environment has no step.
///
/// The invariants do not depend on the primed variables, so they leave the quantifiers of
/// cpre (see [`Encoding::cpre`]) and the relational product runs on the step Rₛ alone,
/// which is smaller: GenBuf's 1128 pairwise mutual exclusions of its acknowledgements are
/// all invariant clauses (ρs 6400 nodes, Rₛ 2541). Measured (GenBuf-48, cpre time summed
/// over the run): 6.3 s with ρs, 4.3 s with Rₛ. ρ itself is built as I ∧ R from the two
/// parts (release, one run each, against conjoining all clauses in one sequence: AMBA-16
/// encoding 7.9 s → 0.5 s and solving 36 s → 23 s; AMBA-13 and AMBA-15 > 60 s → 18 s and
/// 55 s; GenBuf-48 unchanged).
struct Factored {
    env: Split,
    sys: Split,
    /// ∀x'. ¬Rₑ
    env_stuck: Bdd,
}

/// Settings of the encoding (a subset of [`super::Options`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct EncodingOptions {
    pub max_nodes: usize,
    pub reorder: bool,
    pub static_order: StaticOrder,
    pub deadline: Option<Instant>,
    pub partition: bool,
}

/// State of automatic reordering (CUDD's "autodyn"): sift when the live nodes pass the
/// threshold, then set the threshold to twice the size after sifting.
pub(crate) struct AutoReorder {
    enabled: bool,
    /// Sifting held off for a while (see [`Encoding::without_sifting`]).
    paused: Cell<bool>,
    /// Sift once this many nodes are alive.
    next: Cell<usize>,
    /// The first value of `next`, and its least (`FIRST_REORDER`, `FIRST_REORDER_PER_LEVEL`).
    first: usize,
    /// `next` is this many times the size after the last sift: 2 (CUDD's ratio) after a
    /// sift that paid, `UNPAID_BACKOFF` times the previous factor after one that did not
    /// (`SIFT_PAID`), at most `MAX_GROWTH`.
    growth: Cell<usize>,
    /// Collect garbage once the manager holds this many nodes (live or dead).
    gc_next: Cell<usize>,
    /// While the spec's BDDs are built, the sifting threshold is checked whenever the
    /// manager reaches it (a collection is cheap then); in the fixpoint only at collections.
    building: Cell<bool>,
    /// While building: the manager size (live and dead nodes) at which to check `next`
    /// (a collection costs a sweep of the apply cache, so checks are spaced out).
    sift_check: Cell<usize>,
    capacity: usize,
    deadline: Option<Instant>,
    /// Size of the last large fixpoint result that made [`Encoding::maybe_reorder_after`]
    /// check the threshold (0 after a sift).
    big_checked: Cell<usize>,
    /// Nodes created by the real work so far (growth of the node table between looks).
    created: Cell<u64>,
    /// The node table's size (live and dead) at the last look.
    seen: Cell<usize>,
    /// The block swaps of the sifts made while the spec's BDDs were built, not judged yet
    /// (see [`Encoding::judge_building_sifts`]).
    unjudged: RefCell<Vec<u32>>,
    /// The target of the latest cpre: the probe that judges a sift in the fixpoint.
    probe: RefCell<Option<Bdd>>,
    pub(crate) count: Cell<usize>,
    /// Sifts taken back because the probe's work did not drop.
    pub(crate) undone: Cell<usize>,
    pub(crate) time: Cell<Duration>,
}

/// Clusters of ρs grow up to this many nodes.
const DEFAULT_CLUSTER: usize = 1000;

/// See [`Encoding::conjoin_group`]: the nodes a group's conjunction in the spec's order may
/// create. The corpus's largest groups create less than half of it (GenBuf-96's 1.1 M, the
/// 7×5 factory assembly lines' 0.6 M); a chain of k clauses about 3k² (3 M for k = 1000).
const CONJOIN_ALLOW: u64 = 1 << 21;

/// Sifting starts at this many nodes (CUDD starts at 4004), or at `FIRST_REORDER_PER_LEVEL`
/// nodes per level when that is more.
const FIRST_REORDER: usize = 1 << 13;

/// See `FIRST_REORDER`. Every level holds its variable's node and a node of its cube, whatever
/// the order, and a sift costs level swaps in proportion to the levels: a diagram of a few
/// nodes per level has little to gain. A spec of 10,000 variables with one clause per pair
/// holds 3 nodes per level; sifting it spent 1.5 s to gain nothing. (The bound changes
/// nothing below 512 variables, the whole corpus.)
const FIRST_REORDER_PER_LEVEL: usize = 8;

/// The most nodes the BDD engine can number (oxidd's index-based manager: 32-bit node ids,
/// one bit of which tags complement edges, and the terminal): larger `max_nodes` are taken
/// as this.
const MAX_CAPACITY: usize = (u32::MAX >> 1) as usize;

/// Bytes per node of oxidd's node table (two 32-bit child edges, a 32-bit reference count
/// and a 32-bit level), which it reserves in full when the manager is made: 1 GiB for the
/// default `max_nodes` (2²⁶), 32 GiB for `MAX_CAPACITY`.
const NODE_SLOT_BYTES: usize = 16;

/// Garbage allowed, as a multiple of the live nodes, before a collection.
const GC_FACTOR: usize = 3;

/// Garbage allowed before a collection, at least (collections clear the apply cache, and
/// the cache's hits across fixpoint iterations pay more than a compact node table).
const GC_MIN: usize = 1 << 20;

/// While building, the sifting threshold is checked at most once per this fraction of the
/// apply cache's entries allocated.
const SIFT_CHECK_GAP: usize = 32;

/// In the fixpoint, the sifting threshold is also checked (at the cost of a collection, which
/// clears the apply cache) once the node table, garbage included, holds this many times the
/// threshold; otherwise only when garbage forces a collection (`GC_MIN`). Without it, AMBA-7's
/// ν X grew to 40k-node sets with 10-s cpre calls while the diagram waited for a million nodes
/// of garbage before it was sifted. Measured with the invariants factored out of cpre
/// (release, one run each): 4 → AMBA-5 2.3 s, GenBuf-48 14.4 s; 8 → 1.4 s, 9.3 s (AMBA-8
/// 25 s, AMBA-12 17.5 s, both out of reach before); 16 → 2.0 s, 8.8 s (AMBA-8 and AMBA-12
/// beyond 60 s).
const SIFT_CHECK_FACTOR: usize = 8;

/// Sifting passes repeat while one shrinks the diagram below this fraction of its size.
const SIFT_CONVERGE: f64 = 0.95;

/// A sifting run that leaves more than this fraction of the diagram did not pay: what
/// made the diagram grow were the sets the fixpoint keeps (recycled ν X iterates, the
/// per-goal results), not a bad order, and sifting again at twice the size would not pay
/// either. The next threshold is then put `UNPAID_BACKOFF` times as far off as the last one
/// (up to `MAX_GROWTH` times the size). GenBuf-48's fixpoint sifted at 11k, 22k and 50k
/// nodes for gains of 6 %, 0.3 % and 0 % (2.1 s for the last two). Measured with a backoff
/// of 2 (release, median of 3, against a threshold of always twice the size): GenBuf-48
/// 9.9 → 7.5 s, GenBuf-32 4.0 → 3.6 s, AMBA-10 6.3 → 5.3 s; AMBA-5, -8 and -12 within 8 %
/// either way.
const SIFT_PAID: f64 = 0.9;

/// See `SIFT_PAID`. Measured (release, median of 3 interleaved runs, backoff 2 → 4):
/// GenBuf-48 6.3 → 4.9 s, AMBA-12 8.1 → 7.4 s, AMBA-10 5.7 → 5.4 s, AMBA-8 2.8 → 3.0 s,
/// AMBA-5, GenBuf-32 and cinderella n6c1_14 unchanged; one run each: AMBA-16 19.2 → 17.2 s,
/// AMBA-14 13.7 → 13.0 s, GenBuf-80 21.4 → 20.4 s, AMBA-15 and GenBuf-64 within 8 %.
const UNPAID_BACKOFF: usize = 4;

/// A block stops moving in a direction once the diagram is this many times the smallest
/// size seen in the block's sift (CUDD's default is 1.2). Measured (release, 1.2 → 1.1,
/// median of 3 interleaved runs): AMBA-5 1.44 → 1.25 s, AMBA-8 2.85 → 2.32 s, GenBuf-32
/// 2.97 → 2.72 s, the others within noise or better; one run each: AMBA-14 15.0 → 12.3 s,
/// AMBA-16 19.9 → 18.2 s, GenBuf-64 11.9 → 11.1 s. 1.05 was better on some (AMBA-10,
/// GenBuf-48) and worse on others (AMBA-8 3.9 s, AMBA-16, GenBuf-64).
const SIFT_MAX_GROWTH: f64 = 1.1;

/// Taking the sifts made during the encoding back may grow the diagram to this many times
/// its size on the way (see [`Encoding::judge_building_sifts`]); beyond it, the static
/// order is not tried: a sift that cut the diagram that much is trusted. At the end of the
/// encoding (release, one run each), the static order is 1.8 times the sifted size in
/// GenBuf-48 and GenBuf-64 (and the probe prefers it: 377 against 1006 new nodes, 489
/// against 1416), 5.5 times in AMBA-12, 6.3 in AMBA-10 and 38 in AMBA-16 (where the probe
/// prefers the sifted order 3 to 18 times over; trying the static order cost AMBA-16 5.6 s).
const STATIC_CAP: usize = 4;

/// Upper bound of [`AutoReorder::growth`].
const MAX_GROWTH: usize = 64;

/// A sifting run (all its passes) may touch this many nodes in level swaps, plus
/// `REORDER_RATIO` times the nodes the real work has created so far.
const REORDER_ALLOW: u64 = 4_000_000;

/// See `REORDER_ALLOW`.
const REORDER_RATIO: f64 = 1.0;

impl AutoReorder {
    /// Counts the node table's growth since the last look as nodes created.
    fn look(&self, nodes: usize) {
        let grown = nodes.saturating_sub(self.seen.get()) as u64;
        self.created.set(self.created.get() + grown);
        self.seen.set(nodes);
    }
}

impl Encoding {
    /// Builds the BDDs of `spec` in a manager holding at most `max_nodes` inner nodes (at
    /// least 1024, at most 2³¹ − 1). [`SynthError::NodeTableTooLarge`] when the system does
    /// not grant the memory of that node table (16 bytes a node, reserved up front).
    pub fn new(spec: &Spec, max_nodes: usize) -> Result<Encoding, SynthError> {
        Encoding::with_options(
            spec,
            EncodingOptions {
                max_nodes,
                reorder: true,
                static_order: StaticOrder::default(),
                deadline: None,
                partition: false,
            },
        )
    }

    pub(crate) fn with_options(spec: &Spec, opts: EncodingOptions) -> Result<Encoding, SynthError> {
        let n = spec.variables.len();
        let capacity = opts.max_nodes.clamp(1 << 10, MAX_CAPACITY) as u32;
        // oxidd reserves the whole node table at once, and a failed allocation aborts the
        // process: ask for the same block first (untouched, so it costs no memory).
        let table = capacity as usize * NODE_SLOT_BYTES;
        if Vec::<u8>::new().try_reserve_exact(table).is_err() {
            return Err(SynthError::NodeTableTooLarge {
                nodes: capacity as usize,
                bytes: table,
            });
        }
        // The apply cache is cleared by every garbage collection, and collections are rare
        // (see `GC_MIN`), so it is sized for the game: about 16k entries per BDD variable.
        let cache = (n * 2 * (1 << 14))
            .next_power_of_two()
            .clamp(1 << 18, 1 << 22)
            .min(capacity as usize);
        let manager = oxidd::bcdd::new_manager(capacity as usize, cache, 1);
        let order = variable_order(spec, opts.static_order);
        let flat: Vec<Bdd> = manager.with_manager_exclusive(|m| {
            let range = m.add_vars(2 * n as u32);
            // Variable numbers stay 2v (unprimed) and 2v + 1 (primed); only levels move.
            let levels: Vec<u32> = order
                .iter()
                .flat_map(|&v| [2 * v as u32, 2 * v as u32 + 1])
                .collect();
            oxidd_reorder::set_var_order_seq(m, &levels);
            range
                .map(|i| oom(Bdd::var(m, i)))
                .collect::<Result<Vec<_>, _>>()
        })?;
        let vars: Vec<(Bdd, Bdd)> = (0..n)
            .map(|v| (flat[2 * v].clone(), flat[2 * v + 1].clone()))
            .collect();
        let t = manager.with_manager_shared(|m| Bdd::t(m));
        let first_reorder = FIRST_REORDER.max(FIRST_REORDER_PER_LEVEL.saturating_mul(2 * n));
        let prime = Subst::new(
            (0..n as u32).map(|v| 2 * v).collect::<Vec<_>>(),
            vars.iter().map(|(_, p)| p.clone()).collect::<Vec<_>>(),
        );
        let mut enc = Encoding {
            manager,
            vars,
            // The cubes are built below, once the variables' levels are known.
            post_inputs: t.clone(),
            post_outputs: t.clone(),
            pre_inputs: t.clone(),
            pre_outputs: t.clone(),
            prime,
            env_init: t.clone(),
            sys_init: t.clone(),
            env_trans: t.clone(),
            sys_trans: t.clone(),
            factored: Factored {
                env: Split {
                    invariant: t.clone(),
                    step: t.clone(),
                },
                sys: Split {
                    invariant: t.clone(),
                    step: t.clone(),
                },
                env_stuck: t.clone(),
            },
            env_live: Vec::new(),
            sys_live: Vec::new(),
            partition: None,
            cache_entries: cache,
            auto: AutoReorder {
                enabled: opts.reorder,
                paused: Cell::new(false),
                next: Cell::new(first_reorder),
                growth: Cell::new(2),
                gc_next: Cell::new(0),
                building: Cell::new(true),
                sift_check: Cell::new(first_reorder),
                first: first_reorder,
                capacity: capacity as usize,
                deadline: opts.deadline,
                big_checked: Cell::new(0),
                created: Cell::new(0),
                seen: Cell::new(0),
                unjudged: RefCell::new(Vec::new()),
                probe: RefCell::new(None),
                count: Cell::new(0),
                undone: Cell::new(0),
                time: Cell::new(Duration::ZERO),
            },
        };
        // Each cube from its deepest variable up, so that every literal adds one node on top
        // (in declaration order each conjunction walked the whole cube so far, and left it
        // behind as garbage: quadratic in the number of variables).
        let (inputs, outputs) = (spec.inputs(), spec.outputs());
        enc.post_inputs = enc.positive_cube(&inputs, true)?;
        enc.post_outputs = enc.positive_cube(&outputs, true)?;
        enc.pre_inputs = enc.positive_cube(&inputs, false)?;
        enc.pre_outputs = enc.positive_cube(&outputs, false)?;
        let mut roots: Vec<NodeId> = Vec::new();
        for s in crate::spec::Section::ALL {
            roots.extend(spec.section(s).iter().map(|c| c.root));
        }
        let bdds = enc.formula_bdds(spec, &roots)?;
        let get = |id: NodeId| bdds[&id].clone();
        let conj = |enc: &Encoding, clauses: &[crate::spec::Clause]| -> Result<Bdd, SynthError> {
            enc.conjoin(spec, clauses, get)
        };
        enc.env_init = conj(&enc, &spec.env_init)?;
        enc.sys_init = conj(&enc, &spec.sys_init)?;
        let split = |clauses: &[crate::spec::Clause]| -> Result<Split, SynthError> {
            let (inv, step): (Vec<_>, Vec<_>) = clauses
                .iter()
                .cloned()
                .partition(|c| !mentions_primed(spec, c.root));
            Ok(Split {
                invariant: conj(&enc, &inv)?,
                step: conj(&enc, &step)?,
            })
        };
        let env = split(&spec.env_trans)?;
        let sys = split(&spec.sys_trans)?;
        let env_stuck = oom(oom(env.step.not())?.forall(&enc.post_inputs))?;
        enc.env_trans = oom(env.invariant.and(&env.step))?;
        enc.sys_trans = oom(sys.invariant.and(&sys.step))?;
        enc.factored = Factored {
            env,
            sys,
            env_stuck,
        };
        if opts.partition {
            let clauses: Vec<Bdd> = spec.sys_trans.iter().map(|c| get(c.root)).collect();
            let max_cluster = DEFAULT_CLUSTER;
            enc.partition = Some(Partition::new(
                spec,
                &clauses,
                &enc.vars,
                &t,
                max_cluster,
                || enc.maybe_reorder(),
            )?);
        }
        let live = |clauses: &[crate::spec::Clause]| -> Vec<Bdd> {
            if clauses.is_empty() {
                vec![t.clone()]
            } else {
                clauses.iter().map(|c| get(c.root)).collect()
            }
        };
        enc.env_live = live(&spec.env_liveness);
        enc.sys_live = live(&spec.sys_liveness);
        drop(bdds);
        enc.auto.building.set(false);
        Ok(enc)
    }

    /// The conjunction of the `clauses`' BDDs (`get`), grouped by shared variables: the
    /// clauses of each connected group (clauses linked by a variable, primed or not) are
    /// conjoined in the spec's order ([`Encoding::conjoin_group`]), and then the groups, the
    /// one with the deepest top variable first. A conjunction walks, and rebuilds, the
    /// accumulated conjunction down to the levels of the new part, so conjoining disjoint
    /// clauses from the top level down was quadratic in their number (a spec of many
    /// per-variable clauses); a group above the accumulated conjunction only walks its own
    /// nodes.
    fn conjoin(
        &self,
        spec: &Spec,
        clauses: &[crate::spec::Clause],
        get: impl Fn(NodeId) -> Bdd,
    ) -> Result<Bdd, SynthError> {
        let top = |f: &Bdd| f.with_manager_shared(|m, e| m.get_node(e).level());
        let mut parts: Vec<(u32, Bdd)> = Vec::new();
        for group in support_groups(spec, clauses) {
            let bdds: Vec<Bdd> = group.iter().map(|&c| get(clauses[c].root)).collect();
            let f = self.conjoin_group(bdds, CONJOIN_ALLOW)?;
            parts.push((top(&f), f));
        }
        // Stable: groups with the same top keep the spec's order.
        parts.sort_by_key(|(level, _)| std::cmp::Reverse(*level));
        let mut parts = parts.into_iter().map(|(_, f)| f);
        let Some(mut acc) = parts.next() else {
            return Ok(self.tru());
        };
        for f in parts {
            acc = oom(acc.and(&f))?;
            self.maybe_reorder()?;
        }
        Ok(acc)
    }

    /// The conjunction of one group of clauses, in the spec's order while that is cheap: the
    /// intermediate diagrams of that order are the ones the sifting thresholds were measured
    /// on (putting AMBA-16's clauses deepest first made its solving four times slower; its
    /// and GenBuf's transition relations are one group each). Once the conjunctions have
    /// created more than `allow` nodes (`CONJOIN_ALLOW`), the spec's order is taken to be the
    /// quadratic case (a chain of clauses xᵢ₊₁' ↔ xᵢ from the top level down, where every
    /// conjunction rebuilds the whole conjunction so far) and the remaining clauses are
    /// conjoined deepest top first, then with the part done. The count is of nodes, not
    /// time, so the order of conjunction does not depend on the machine.
    fn conjoin_group(&self, clauses: Vec<Bdd>, allow: u64) -> Result<Bdd, SynthError> {
        let start = self.created_so_far();
        let mut acc = self.tru();
        let mut rest = clauses.into_iter();
        for f in rest.by_ref() {
            acc = oom(acc.and(&f))?;
            self.maybe_reorder()?;
            if self.created_so_far() - start > allow {
                break;
            }
        }
        let top = |f: &Bdd| f.with_manager_shared(|m, e| m.get_node(e).level());
        let mut deep: Vec<(u32, Bdd)> = rest.map(|f| (top(&f), f)).collect();
        if deep.is_empty() {
            return Ok(acc);
        }
        deep.sort_by_key(|(level, _)| std::cmp::Reverse(*level));
        let mut low = self.tru();
        for (_, f) in deep {
            low = oom(low.and(&f))?;
            self.maybe_reorder()?;
        }
        let out = oom(acc.and(&low))?;
        self.maybe_reorder()?;
        Ok(out)
    }

    /// Nodes created so far by the real work (see [`AutoReorder::created`]).
    fn created_so_far(&self) -> u64 {
        let nodes = self
            .manager
            .with_manager_shared(|m| m.approx_num_inner_nodes());
        self.auto.look(nodes);
        self.auto.created.get()
    }

    /// The conjunction of the unprimed or primed copies of `vars`.
    fn positive_cube(&self, vars: &[usize], primed: bool) -> Result<Bdd, SynthError> {
        self.minterm(vars, &vec![true; vars.len()], primed)
    }

    /// BDDs of the `roots`, built bottom-up over their cone; every intermediate BDD is
    /// dropped as soon as its last parent is built.
    fn formula_bdds(
        &self,
        spec: &Spec,
        roots: &[NodeId],
    ) -> Result<HashMap<NodeId, Bdd>, SynthError> {
        let cone = spec.exprs.cone(roots);
        let children = |id: NodeId| -> [Option<NodeId>; 2] {
            match spec.exprs.node(id) {
                Node::Const(_) | Node::Var { .. } => [None, None],
                Node::Not(a) => [Some(a), None],
                Node::And(a, b)
                | Node::Or(a, b)
                | Node::Xor(a, b)
                | Node::Iff(a, b)
                | Node::Implies(a, b) => [Some(a), Some(b)],
            }
        };
        // Remaining uses of each node: parents in the cone, plus one per root occurrence.
        let mut uses = vec![0u32; spec.exprs.len()];
        for &id in &cone {
            for c in children(id).into_iter().flatten() {
                uses[c.index()] += 1;
            }
        }
        for r in roots {
            uses[r.index()] += 1;
        }
        let mut out: Vec<Option<Bdd>> = vec![None; spec.exprs.len()];
        let t = self.tru();
        let f = self.fals();
        for id in cone {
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
            for c in children(id).into_iter().flatten() {
                uses[c.index()] -= 1;
                if uses[c.index()] == 0 {
                    out[c.index()] = None;
                }
            }
            out[id.index()] = Some(b);
            self.maybe_reorder()?;
        }
        Ok(roots
            .iter()
            .map(|&r| (r, out[r.index()].clone().expect("root built")))
            .collect())
    }

    /// Collects garbage when enough of it has accumulated, and sifts when the live nodes have
    /// passed the automatic threshold (and reordering is on).
    pub(crate) fn maybe_reorder(&self) -> Result<(), SynthError> {
        let a = &self.auto;
        let nodes = self
            .manager
            .with_manager_shared(|m| m.approx_num_inner_nodes());
        let sifting = a.enabled && !a.paused.get();
        let check_sift = sifting
            && (a.building.get() && nodes >= a.sift_check.get()
                || nodes >= SIFT_CHECK_FACTOR.saturating_mul(a.next.get()));
        if nodes < a.gc_next.get() && !check_sift {
            return Ok(());
        }
        self.collect_and_check(sifting);
        Ok(())
    }

    /// [`Encoding::maybe_reorder`] after a fixpoint step that produced the state set
    /// `result`. A set of more than half the sifting threshold is a reason to check the
    /// threshold now: the next relational product runs on it, and when the order suits it
    /// badly that single product can blow up long before garbage forces a collection.
    /// AMBA-9: the first iterate of a ν X has 47k nodes at a threshold of 57k, and the second
    /// cpre did not end within 60 s; with this check the diagram is sifted there and the
    /// game is solved in 12 s. A set is checked again only once it is half as large again.
    pub(crate) fn maybe_reorder_after(&self, result: &Bdd) -> Result<(), SynthError> {
        let a = &self.auto;
        let sifting = a.enabled && !a.paused.get();
        let size = result.node_count();
        if sifting && 2 * size > a.next.get() && 2 * size > 3 * a.big_checked.get() {
            a.big_checked.set(size);
            self.collect_and_check(sifting);
            return Ok(());
        }
        self.maybe_reorder()
    }

    /// Collects garbage, resets the collection threshold, and sifts if the live nodes have
    /// passed the sifting threshold.
    fn collect_and_check(&self, sifting: bool) {
        let a = &self.auto;
        // Garbage collection clears the whole apply cache: only once garbage dominates.
        self.gc();
        let live = self.live_nodes();
        a.gc_next.set(live + self.gc_slack(live));
        a.sift_check
            .set(a.next.get().max(live + self.cache_entries / SIFT_CHECK_GAP));
        if sifting && live >= a.next.get() {
            self.reorder_now();
        }
    }

    /// Runs `f` with automatic sifting held off (garbage is still collected). Strategy
    /// extraction runs so: it repeats fixpoints whose order was already sifted, and the
    /// sifting budget (a share of the time spent so far) would grow with a long extraction
    /// while buying little (measured on GenBuf-48: 58 % of an extraction's time was sifting).
    pub(crate) fn without_sifting<T>(&self, f: impl FnOnce() -> T) -> T {
        let before = self.auto.paused.replace(true);
        let out = f();
        self.auto.paused.set(before);
        out
    }

    /// Garbage allowed on top of `live` nodes before the next collection.
    fn gc_slack(&self, live: usize) -> usize {
        GC_MIN.min(self.auto.capacity / 4).max(GC_FACTOR * live)
    }

    /// Sifts now (when reordering is on and there is room in the manager), within a work
    /// budget: a fixed allowance plus the nodes the real work has created so far (see
    /// [`SiftLimits::budget`]; a budget in time made the order, and the strategies, depend on
    /// the machine's load).
    ///
    /// Sifting makes the live diagram small, which is not the same as making the fixpoint's
    /// work small: most of that work is the intermediate nodes of cpre's relational product,
    /// garbage that no sift sees. So a sift in the fixpoint is judged by a probe, the latest
    /// cpre target, run before and after: the sift is kept only when the nodes the probe
    /// creates do not grow, and otherwise taken back ([`reorder::undo`]). The probe's count
    /// of new nodes is deterministic, like the budget. Sifts made while the spec is built,
    /// before there is any cpre, are judged at the first one
    /// ([`Encoding::judge_building_sifts`]).
    ///
    /// GenBuf-48 shows the gap: sifting there halved the live nodes and doubled cpre's
    /// time (the and-exists created 1.75 M new nodes over the run against 0.71 M in the
    /// static order), because it spread the selector bits `SLC` among the 48 senders.
    pub(crate) fn reorder_now(&self) {
        let a = &self.auto;
        if !a.enabled {
            return;
        }
        let t0 = Instant::now();
        let live = self.live_nodes();
        // A level swap that runs out of nodes aborts: sift only with ample room.
        if live * 4 > a.capacity {
            a.next.set(usize::MAX);
            return;
        }
        let probe = if a.building.get() {
            None
        } else {
            a.probe.borrow().clone()
        };
        let work_before = probe.as_ref().and_then(|t| self.probe_work(t));
        let mut budget = REORDER_ALLOW + (REORDER_RATIO * a.created.get() as f64) as u64;
        let mut after;
        let mut first = None;
        let mut swaps = Vec::new();
        loop {
            let limits = SiftLimits {
                max_growth: SIFT_MAX_GROWTH,
                hard_cap: a.capacity / 2,
                deadline: a.deadline,
                budget,
            };
            let pass = self
                .manager
                .with_manager_exclusive(|m| reorder::sift(m, 2, limits));
            first.get_or_insert(pass.before);
            after = pass.after;
            swaps.extend(pass.swaps);
            budget = budget.saturating_sub(pass.spent);
            // Sift again while a pass still gains (CUDD's "converging" sifting).
            if pass.after as f64 > SIFT_CONVERGE * pass.before as f64 || budget == 0 {
                break;
            }
        }
        let before = first.unwrap_or(after);
        let mut paid = after as f64 <= SIFT_PAID * before as f64;
        if a.building.get() {
            a.unjudged.borrow_mut().extend(swaps);
        } else if let (Some(t), Some(old)) = (&probe, work_before) {
            let kept = self.probe_work(t).is_some_and(|new| new <= old);
            if !kept {
                // The path back is the sift's own, whose sizes were all within its cap.
                let cap = a.capacity / 2;
                self.manager
                    .with_manager_exclusive(|m| reorder::undo(m, &swaps, 2, cap));
                after = self.live_nodes();
                paid = false;
                a.undone.set(a.undone.get() + 1);
            }
        }
        self.rearm(after, paid);
        a.count.set(a.count.get() + 1);
        a.time.set(a.time.get() + t0.elapsed());
    }

    /// Sets the thresholds after a sift (or after taking one back) that left `size` live
    /// nodes: the next sift at twice the size when it `paid`, otherwise at `UNPAID_BACKOFF`
    /// times the last factor (at most `MAX_GROWTH`).
    fn rearm(&self, size: usize, paid: bool) {
        let a = &self.auto;
        let growth = if paid {
            2
        } else {
            (UNPAID_BACKOFF * a.growth.get()).min(MAX_GROWTH)
        };
        a.growth.set(growth);
        a.seen.set(size);
        a.next.set((growth * size).max(a.first));
        a.sift_check.set(a.next.get());
        a.gc_next.set(size + self.gc_slack(size));
        a.big_checked.set(0);
    }

    /// The nodes that cpre(`target`) creates in the current order (its result is dropped);
    /// `None` when the manager is full. The count is only comparable between runs on a
    /// collected table: callers make sure of it (collections clear the apply cache, so they
    /// are not repeated here when one has just run).
    fn probe_work(&self, target: &Bdd) -> Option<usize> {
        let nodes = || {
            self.manager
                .with_manager_shared(|m| m.approx_num_inner_nodes())
        };
        let start = nodes();
        self.cpre_unprobed(target).ok().map(|_| nodes() - start)
    }

    /// Judges the sifts made while the spec's BDDs were built (see [`Encoding::reorder_now`])
    /// with the first cpre `target`: they are taken back, to the static order, when the
    /// probe creates fewer nodes there. The way back may not grow the diagram past
    /// `STATIC_CAP` times its size; otherwise the sifted order stays.
    fn judge_building_sifts(&self, target: &Bdd) {
        let swaps = std::mem::take(&mut *self.auto.unjudged.borrow_mut());
        if swaps.is_empty() {
            return;
        }
        let t0 = Instant::now();
        self.gc();
        let cap = (STATIC_CAP * self.live_nodes()).min(self.auto.capacity / 2);
        let Some(sifted) = self.probe_work(target) else {
            return;
        };
        let back = self
            .manager
            .with_manager_exclusive(|m| reorder::undo(m, &swaps, 2, cap));
        let a = &self.auto;
        let unsifted = back
            && self
                .probe_work(target)
                .is_some_and(|unsifted| unsifted < sifted);
        if back && !unsifted {
            self.manager
                .with_manager_exclusive(|m| reorder::redo(m, &swaps, 2));
        }
        self.gc();
        let live = self.live_nodes();
        if unsifted {
            // Like a sift that did not pay: the live size misleads here, so the next sift
            // waits until the diagram has grown well past it.
            a.undone.set(a.undone.get() + 1);
            self.rearm(live, false);
        } else {
            a.seen.set(live);
            a.gc_next.set(live + self.gc_slack(live));
        }
        a.time.set(a.time.get() + t0.elapsed());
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
    ///
    /// Computed with the invariants taken out of the quantifiers (the private `Factored`):
    /// with M = ∃y'. Rₛ ∧ T, ∀x'. (Iₑ ∧ Rₑ → Iₛ ∧ M) = ¬Iₑ ∨ ((Iₛ ∨ ∀x'. ¬Rₑ) ∧ ∀x'. (Rₑ → M)),
    /// because ∀x' distributes over the conjunction (¬Rₑ ∨ Iₛ) ∧ (¬Rₑ ∨ M).
    pub fn cpre(&self, target: &Bdd) -> Result<Bdd, SynthError> {
        if self.auto.enabled {
            self.judge_building_sifts(target);
            self.auto.probe.replace(Some(target.clone()));
        }
        self.cpre_unprobed(target)
    }

    /// [`Encoding::cpre`] without the bookkeeping of automatic sifting.
    fn cpre_unprobed(&self, target: &Bdd) -> Result<Bdd, SynthError> {
        let f = &self.factored;
        let moves = match &self.partition {
            Some(p) => p.and_exists(target)?,
            None => oom(f.sys.step.apply_exists(
                oxidd::BooleanOperator::And,
                target,
                &self.post_outputs,
            ))?,
        };
        let answered =
            oom(f
                .env
                .step
                .apply_forall(oxidd::BooleanOperator::Imp, &moves, &self.post_inputs))?;
        let kept = oom(f.sys.invariant.or(&f.env_stuck))?;
        oom(f.env.invariant.imp(&oom(kept.and(&answered))?))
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
        let after = self.manager.with_manager_shared(|m| {
            self.auto.look(m.approx_num_inner_nodes());
            m.gc();
            m.approx_num_inner_nodes()
        });
        self.auto.seen.set(after);
    }

    /// Number of spec variables.
    pub fn num_vars(&self) -> usize {
        self.vars.len()
    }
    /// The cube (conjunction of literals) of a full or partial assignment: `values[k]` is the
    /// value of spec variable `vars[k]`, primed or not. Built from the deepest level up, so
    /// each literal adds one node above the cube so far: linear in the number of literals.
    pub fn minterm(
        &self,
        vars: &[usize],
        values: &[bool],
        primed: bool,
    ) -> Result<Bdd, SynthError> {
        let levels = self.levels_of(vars, primed);
        let mut literals: Vec<(u32, &Bdd, bool)> = vars
            .iter()
            .zip(values)
            .zip(levels)
            .map(|((&v, &b), level)| {
                let x = if primed {
                    &self.vars[v].1
                } else {
                    &self.vars[v].0
                };
                (level, x, b)
            })
            .collect();
        literals.sort_unstable_by_key(|l| std::cmp::Reverse(l.0));
        let mut c = self.tru();
        for (_, x, b) in literals {
            c = if b { oom(x.and(&c))? } else { and_not(&c, x)? };
        }
        Ok(c)
    }

    /// The current levels of the unprimed or primed copies of `vars`.
    fn levels_of(&self, vars: &[usize], primed: bool) -> Vec<u32> {
        self.manager.with_manager_shared(|m| {
            vars.iter()
                .map(|&v| m.var_to_level((2 * v + primed as usize) as oxidd::VarNo))
                .collect()
        })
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
    /// `f` (the projection of `f` onto `vars`), each once, in the lexicographic order of
    /// `vars` (false first), whatever the variables' levels: the successors of a strategy's
    /// state, and with them the numbering of its states, do not change when sifting moves
    /// levels. More than `limit` of them end the walk with
    /// [`SynthError::StrategyTooLarge`]: explicit strategies are built from these lists, and
    /// a state can have exponentially many successors.
    ///
    /// A depth-first walk of the diagram: a node of one of `vars` branches, a node of any
    /// other variable is projected away (the disjunction of its cofactors), a variable the
    /// diagram skips takes both values. The cost is the size of the walked diagram plus the
    /// output, not a full apply per assignment.
    pub fn enumerate(
        &self,
        f: &Bdd,
        vars: &[usize],
        primed: bool,
        limit: usize,
    ) -> Result<Vec<Vec<bool>>, SynthError> {
        // (level, position in `vars`), top level first.
        let mut by_level: Vec<(u32, usize)> =
            self.levels_of(vars, primed).into_iter().zip(0..).collect();
        by_level.sort_unstable();
        let mut out = Vec::new();
        let mut values = vec![false; vars.len()];
        // Depth first with an explicit stack (a spec of many variables would overflow the
        // call stack): (function, how many of `by_level` are decided, the value of the last
        // one decided). Every path sets every position of `values` on its way down.
        let mut stack: Vec<(Bdd, usize, bool)> = vec![(f.clone(), 0, false)];
        while let Some((mut g, k, bit)) = stack.pop() {
            if k > 0 {
                values[by_level[k - 1].1] = bit;
            }
            let Some(&(level, _)) = by_level.get(k) else {
                if is_false(&g) {
                    continue;
                }
                if out.len() == limit {
                    return Err(SynthError::StrategyTooLarge(limit));
                }
                out.push(values.clone());
                continue;
            };
            // Variables outside `vars` above the next one of them: project them away.
            let mut top = g.with_manager_shared(|m, e| m.get_node(e).level());
            while top < level {
                let (hi, lo) = g.cofactors().expect("an inner node");
                g = oom(lo.or(&hi))?;
                top = g.with_manager_shared(|m, e| m.get_node(e).level());
            }
            if is_false(&g) {
                continue;
            }
            let (hi, lo) = if top == level {
                g.cofactors().expect("an inner node")
            } else {
                (g.clone(), g)
            };
            // The low branch first, as the values' order has it.
            stack.push((hi, k + 1, true));
            stack.push((lo, k + 1, false));
        }
        // The walk yields them in the order of the levels.
        out.sort_unstable();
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

/// The `clauses` (their positions) grouped into the connected components of shared
/// variables (primed or not), each group in the spec's order, the groups in the order of
/// their first clauses. Clauses without variables form a group each.
fn support_groups(spec: &Spec, clauses: &[crate::spec::Clause]) -> Vec<Vec<usize>> {
    // Union-find over the variables; each clause joins its variables.
    let mut parent: Vec<usize> = (0..spec.variables.len()).collect();
    fn find(parent: &mut [usize], mut v: usize) -> usize {
        while parent[v] != v {
            parent[v] = parent[parent[v]];
            v = parent[v];
        }
        v
    }
    let first_var: Vec<Option<usize>> = clauses
        .iter()
        .map(|c| {
            let mut first = None;
            for id in spec.exprs.cone(&[c.root]) {
                if let Node::Var { var, .. } = spec.exprs.node(id) {
                    let r = find(&mut parent, var);
                    match first {
                        None => first = Some(r),
                        Some(f) => {
                            let f = find(&mut parent, f);
                            parent[r] = f;
                        }
                    }
                }
            }
            first
        })
        .collect();
    let mut group_of_root: HashMap<usize, usize> = HashMap::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (c, first) in first_var.into_iter().enumerate() {
        let g = match first {
            Some(v) => {
                let r = find(&mut parent, v);
                *group_of_root.entry(r).or_insert_with(|| {
                    groups.push(Vec::new());
                    groups.len() - 1
                })
            }
            None => {
                groups.push(Vec::new());
                groups.len() - 1
            }
        };
        groups[g].push(c);
    }
    groups
}

/// Whether the formula at `root` mentions a primed variable.
fn mentions_primed(spec: &Spec, root: NodeId) -> bool {
    spec.exprs
        .cone(&[root])
        .into_iter()
        .any(|id| matches!(spec.exprs.node(id), Node::Var { primed: true, .. }))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn encoding(text: &str) -> (Spec, Encoding) {
        let spec = crate::parse::slugsin::parse_str("t", text).unwrap();
        let enc = Encoding::new(&spec, 1 << 16).unwrap();
        (spec, enc)
    }

    /// `enumerate` is the projection onto the asked variables, each assignment once, whatever
    /// the level order: compared with brute force over all assignments of a, b, c.
    #[test]
    fn enumerate_is_the_projection() {
        let (spec, enc) = encoding("[INPUT]\na\nb\nc\n[OUTPUT]\ny\n");
        let [a, b, c, y] = [0, 1, 2, 3].map(|v| enc.vars[v].0.clone());
        // f = (a ∨ y) ∧ (b ⊕ c): depends on y (projected away) and skips nothing in {a, c}.
        let f = a.or(&y).unwrap().and(&b.xor(&c).unwrap()).unwrap();
        let inputs = spec.inputs();
        for vars in [
            vec![inputs[0], inputs[2]],
            vec![inputs[2], inputs[0]],
            inputs.clone(),
        ] {
            let got = enc.enumerate(&f, &vars, false, usize::MAX).unwrap();
            let mut want = Vec::new();
            for bits in 0u32..(1 << vars.len()) {
                let values: Vec<bool> = (0..vars.len()).map(|k| bits >> k & 1 == 1).collect();
                let cube = enc.minterm(&vars, &values, false).unwrap();
                if !is_false(&f.and(&cube).unwrap()) {
                    want.push(values);
                }
            }
            // In the lexicographic order of `vars`, whatever their levels.
            want.sort();
            assert_eq!(got, want, "vars {vars:?}");
        }
        // A variable the function does not mention takes both values.
        assert_eq!(
            enc.enumerate(&a, &inputs[..2], false, usize::MAX)
                .unwrap()
                .len(),
            2
        );
        assert_eq!(
            enc.enumerate(&enc.fals(), &inputs, false, 9).unwrap().len(),
            0
        );
        // More assignments than the limit: an error, not a partial list.
        assert_eq!(
            enc.enumerate(&enc.tru(), &inputs, false, 7),
            Err(SynthError::StrategyTooLarge(7))
        );
        assert_eq!(
            enc.enumerate(&enc.tru(), &inputs, false, 8).unwrap().len(),
            8
        );
    }

    /// The factored cpre equals ∀x'. ρe → ∃y'. ρs ∧ T on a game with invariant clauses on
    /// both sides (with states where the environment has no step: a ∧ b), for targets
    /// built from every variable.
    #[test]
    fn factored_cpre_is_the_controllable_predecessor() {
        let text =
            "[INPUT]\na\nb\n[OUTPUT]\nx\ny\n[ENV_TRANS]\n| a b\n| ! a ! b'\n| ! & a b & a' ! a'\n\
                    [SYS_TRANS]\n| ! x ! y\n| ! a' x'\n| ! & b y y'\n";
        let (_, enc) = encoding(text);
        let [a, b, x, y] = [0, 1, 2, 3].map(|v| enc.vars[v].clone());
        let plain = |t: &Bdd| -> Bdd {
            let moves = enc
                .sys_trans
                .and(t)
                .unwrap()
                .exists(&enc.post_outputs)
                .unwrap();
            enc.env_trans
                .imp(&moves)
                .unwrap()
                .forall(&enc.post_inputs)
                .unwrap()
        };
        let targets = [
            enc.tru(),
            enc.fals(),
            x.1.clone(),
            a.1.xor(&y.1).unwrap(),
            x.0.and(&b.1).unwrap().or(&y.1.not().unwrap()).unwrap(),
            a.0.equiv(&x.1)
                .unwrap()
                .and(&b.1.imp(&y.1).unwrap())
                .unwrap(),
        ];
        for t in &targets {
            assert!(enc.cpre(t).unwrap() == plain(t));
        }
        // The clauses were split: each side has a non-trivial invariant and step.
        assert!(!is_true(&enc.factored.env.invariant) && !is_true(&enc.factored.env.step));
        assert!(!is_true(&enc.factored.sys.invariant) && !is_true(&enc.factored.sys.step));
        assert!(enc.factored.env_stuck == a.0.and(&b.0).unwrap());
    }

    /// A minterm holds exactly at its assignment.
    #[test]
    fn minterm_holds_at_one_assignment() {
        let (spec, enc) = encoding("[INPUT]\na\nb\n[OUTPUT]\ny\n");
        let order = spec.state_order();
        let m = enc.minterm(&order, &[true, false, true], true).unwrap();
        assert_eq!(
            enc.enumerate(&m, &order, true, 2).unwrap(),
            vec![vec![true, false, true]]
        );
        assert_eq!(enc.enumerate(&m, &order, false, 8).unwrap().len(), 8);
    }

    /// A spec of `inputs` x0, x1, … and `outputs` y0, y1, … with `lines` in `section`.
    fn wide_spec(
        inputs: usize,
        outputs: usize,
        section: &str,
        lines: impl Iterator<Item = String>,
    ) -> Spec {
        let mut rest = format!("[{section}]\n");
        for line in lines {
            rest += &line;
            rest.push('\n');
        }
        crate::symbolic::tests::free_spec(inputs, outputs, &rest)
    }

    /// 10,000 variables, without clauses and with one clause yᵢ' ↔ xᵢ' per pair, encode in a
    /// few nodes per variable, and unsifted. Before, each cube was built from its top
    /// variable down (every conjunction rebuilt the cube so far: 4 × 5000² / 2 = 50 M nodes
    /// created), the clauses were conjoined from the top level down (quadratic again), and
    /// the diagram of a few nodes per level was sifted, to no gain (55 to 98 s and 1.6 GB in
    /// all; now 0.2 to 0.4 s and 100 MB).
    #[test]
    fn ten_thousand_trivial_variables_encode_in_linear_work() {
        let n = 5000;
        let copies = || (0..n).map(|i| format!("! ^ y{i}' x{i}'"));
        for spec in [
            wide_spec(n, n, "SYS_TRANS", std::iter::empty()),
            wide_spec(n, n, "SYS_TRANS", copies()),
        ] {
            let enc = Encoding::new(&spec, 1 << 22).unwrap();
            let created = enc.created_so_far();
            // The variables and the cubes alone take 4 nodes per variable.
            assert!(created <= 8 * 2 * n as u64, "{created} nodes created");
            assert_eq!(enc.auto.count.get(), 0, "sifted");
            // Each cube is one node per variable (and the terminal).
            for cube in [&enc.post_inputs, &enc.pre_outputs] {
                assert_eq!(cube.node_count(), n + 1);
            }
            // ρs is the conjunction of the clauses: all pairs equal, or one differs.
            let at = |flip: Option<usize>| {
                let value = |i: usize| i % 7 == 3;
                enc.sys_trans.eval((0..2 * n).flat_map(|v| {
                    // xᵢ is variable i, yᵢ variable n + i; yᵢ' = xᵢ' but for pair `flip`.
                    let i = v % n;
                    let primed = value(i) ^ (v >= n && flip == Some(i));
                    [(2 * v as u32, false), (2 * v as u32 + 1, primed)]
                }))
            };
            assert!(at(None));
            assert_eq!(at(Some(17)), spec.sys_trans.is_empty());
        }
    }

    /// `enumerate` walks 30,000 variables without recursion (a test thread's stack is 2 MiB).
    #[test]
    fn enumerate_walks_many_variables_without_recursion() {
        let n = 30_000;
        let spec = wide_spec(n, 1, "SYS_TRANS", std::iter::empty());
        let enc = Encoding::new(&spec, 1 << 20).unwrap();
        let inputs = spec.inputs();
        assert_eq!(
            enc.enumerate(&enc.tru(), &inputs, true, 1),
            Err(SynthError::StrategyTooLarge(1))
        );
        let values: Vec<bool> = (0..n).map(|i| i % 3 == 0).collect();
        let m = enc.minterm(&inputs, &values, true).unwrap();
        assert_eq!(enc.enumerate(&m, &inputs, true, 1).unwrap(), vec![values]);
    }

    /// The cubes are the conjunctions of their literals whatever the order of the levels.
    #[test]
    fn cubes_are_the_conjunctions_of_their_variables() {
        let spec = wide_spec(
            6,
            5,
            "SYS_TRANS",
            ["| ! y4' x0", "^ x5' y1"].into_iter().map(String::from),
        );
        let enc = Encoding::new(&spec, 1 << 16).unwrap();
        let conj = |vars: &[usize], primed: bool| {
            vars.iter().fold(enc.tru(), |c, &v| {
                let x = if primed {
                    &enc.vars[v].1
                } else {
                    &enc.vars[v].0
                };
                c.and(x).unwrap()
            })
        };
        let (inputs, outputs) = (spec.inputs(), spec.outputs());
        assert!(enc.post_inputs == conj(&inputs, true));
        assert!(enc.pre_inputs == conj(&inputs, false));
        assert!(enc.post_outputs == conj(&outputs, true));
        assert!(enc.pre_outputs == conj(&outputs, false));
    }

    /// Clauses fall into the groups of shared variables (primed or not), in the spec's order;
    /// a clause without variables is a group alone.
    #[test]
    fn clauses_are_grouped_by_shared_variables() {
        let lines = ["| x0 x1", "y0", "| x1 y1'", "! y2", "1", "| y2' y0"];
        let spec = wide_spec(2, 3, "SYS_TRANS", lines.into_iter().map(String::from));
        assert_eq!(
            support_groups(&spec, &spec.sys_trans),
            vec![vec![0, 2], vec![1, 3, 5], vec![4]]
        );
        assert!(support_groups(&spec, &[]).is_empty());
    }

    /// A chain of clauses yᵢ₊₁' ↔ yᵢ from the top level down rebuilds the whole conjunction
    /// at every clause in the spec's order (3k² nodes for k clauses); past its allowance the
    /// group goes on deepest clause first: the same BDD, for a small fraction of the work.
    #[test]
    fn a_chain_of_clauses_past_its_allowance_is_conjoined_deepest_first() {
        let k = 400;
        let chain = (0..k).map(|i| format!("! ^ y{}' y{i}", i + 1));
        let spec = wide_spec(0, k + 1, "SYS_TRANS", chain);
        let enc = Encoding::new(&spec, 1 << 22).unwrap();
        let roots: Vec<NodeId> = spec.sys_trans.iter().map(|c| c.root).collect();
        let bdds = enc.formula_bdds(&spec, &roots).unwrap();
        let clauses = || roots.iter().map(|r| bdds[r].clone()).collect::<Vec<_>>();
        let work = |allow: u64| {
            enc.gc();
            let before = enc.created_so_far();
            let f = enc.conjoin_group(clauses(), allow).unwrap();
            (f, enc.created_so_far() - before)
        };
        let (switched, little) = work(1000);
        let (plain, much) = work(u64::MAX);
        assert!(switched == plain && plain == enc.sys_trans);
        assert!(20 * little < much, "{little} nodes against {much}");
    }

    /// A `max_nodes` whose node table the system does not grant is an error, not the abort of
    /// a failed allocation; values beyond the engine's node ids are taken as its maximum.
    #[test]
    fn an_impossible_node_table_is_an_error() {
        let spec = crate::parse::slugsin::parse_str("t", "[INPUT]\na\n[OUTPUT]\ny\n").unwrap();
        for max_nodes in [1 << 31, usize::MAX] {
            match Encoding::new(&spec, max_nodes) {
                // A system that grants 32 GiB of address space.
                Ok(enc) => assert_eq!(enc.auto.capacity, MAX_CAPACITY),
                Err(e) => {
                    assert_eq!(
                        e,
                        SynthError::NodeTableTooLarge {
                            nodes: MAX_CAPACITY,
                            bytes: MAX_CAPACITY * NODE_SLOT_BYTES
                        }
                    );
                    assert!(e.to_string().contains("--max-nodes"), "{e}");
                }
            }
        }
    }
}
