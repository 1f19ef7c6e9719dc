//! Symbolic GR(1) synthesis on BDDs (`oxidd`, complement edges).
//!
//! The winning region is the 3-nested fixpoint of Bloem et al. (2012), with liveness over
//! transitions (the paper's eqs. (4) and (8) put primed variables into liveness formulas):
//!
//! W = νZ. ∧ⱼ μY. ∨ᵢ νX. cpre( (Jˢⱼ ∧ Z') ∨ Y' ∨ (¬Jᵉᵢ ∧ X') )
//!
//! where cpre(T) = ∀x'. ρe → ∃y'. ρs ∧ T ([`Encoding::cpre`]). The spec is realizable when the
//! initial states are winning under the chosen [`InitSemantics`].
//!
//! ```
//! use gr1::symbolic::{Options, Solver};
//! let spec = gr1::parse::slugsin::parse_str("arbiter", "\
//! [INPUT]\nreq\n[OUTPUT]\ngrant\n[SYS_LIVENESS]\n| ! req grant\n").unwrap();
//! let solver = Solver::new(&spec, &Options::default()).unwrap();
//! assert!(solver.realizable());
//! let strategy = solver.strategy(&spec).unwrap().expect("realizable");
//! assert!(!strategy.nodes.is_empty());
//! ```

mod encoding;
mod extract;
mod order;
mod partition;
mod reorder;

pub use encoding::{Bdd, Encoding};
pub use extract::MAX_STRATEGY_BYTES;
pub use order::StaticOrder;

use crate::spec::{InitSemantics, Spec};
use crate::strategy::{CounterStrategy, Strategy};
use encoding::{is_false, is_true, oom};
use oxidd::BooleanFunction;
use std::time::{Duration, Instant};

/// Why synthesis stopped without an answer.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SynthError {
    /// The BDD node table reached its limit (`--max-nodes`).
    #[error("the BDD node limit was reached (raise --max-nodes)")]
    NodeLimit,
    /// The time limit passed.
    #[error("the time limit was reached (raise --timeout)")]
    Timeout,
    /// An explicit strategy would have more states than [`Options::max_strategy_states`].
    #[error("the explicit strategy has more than {0} states (raise --max-strategy-states)")]
    StrategyTooLarge(usize),
    /// An explicit strategy would take more than [`MAX_STRATEGY_BYTES`] (`bytes`): more than
    /// `states` states of `variables` variables, whatever [`Options::max_strategy_states`]
    /// allows.
    #[error(
        "the explicit strategy does not fit in the {} MiB kept for explicit strategies: more \
         than {states} states of {variables} variables (--max-strategy-states cannot go \
         beyond that)",
        bytes >> 20
    )]
    StrategyMemory {
        /// The states explored when the budget ran out.
        states: usize,
        /// Variables of the spec (one byte each per state).
        variables: usize,
        /// The budget, [`MAX_STRATEGY_BYTES`].
        bytes: usize,
    },
    /// The node table that [`Options::max_nodes`] asks for (`nodes` nodes, `bytes` bytes,
    /// reserved in one piece before synthesis starts) is more memory than the system grants.
    #[error(
        "a BDD node table for {nodes} nodes ({} MiB) cannot be allocated on this system \
         (lower --max-nodes)",
        bytes >> 20
    )]
    NodeTableTooLarge {
        /// Nodes asked for (`max_nodes`, within the engine's 2³¹ − 1).
        nodes: usize,
        /// Bytes of that table.
        bytes: usize,
    },
}

/// The whole machine of an exploration, or the error naming the limit it stopped at.
fn complete<T>(outcome: extract::Outcome<T>) -> Result<T, SynthError> {
    match outcome.shortfall {
        None => Ok(outcome.explored.machine),
        Some(e) => Err(e),
    }
}

/// A (counter-)strategy explored breadth-first up to a size limit.
#[derive(Clone, Debug)]
pub struct Explored<T> {
    /// The machine; nodes with an id `≥ expanded` have no successors yet.
    pub machine: T,
    /// How many nodes (the first ones) have their successors.
    pub expanded: usize,
    /// Whether every node is expanded: the machine is the whole strategy.
    pub complete: bool,
}

impl<T> Explored<T> {
    /// The whole machine, or [`SynthError::StrategyTooLarge`] (with `limit`) if it is a prefix.
    pub fn into_complete(self, limit: usize) -> Result<T, SynthError> {
        if self.complete {
            Ok(self.machine)
        } else {
            Err(SynthError::StrategyTooLarge(limit))
        }
    }
}

/// Settings of a synthesis run.
#[derive(Clone, Debug)]
pub struct Options {
    /// Which initial states must be winning.
    pub semantics: InitSemantics,
    /// Upper bound on live BDD nodes (the manager's capacity, taken as at least 1024 and at
    /// most 2³¹ − 1). Its node table, 16 bytes a node, is reserved (not touched) up front:
    /// [`SynthError::NodeTableTooLarge`] when the system does not grant that.
    pub max_nodes: usize,
    /// Upper bound on the states of an extracted explicit (counter-)strategy; whatever it
    /// says, the exploration also stops at [`MAX_STRATEGY_BYTES`].
    pub max_strategy_states: usize,
    /// Give up at this instant.
    pub deadline: Option<Instant>,
    /// Compute the exact winning region even when the initial states are already lost
    /// (otherwise an unrealizable spec stops at the first outer iteration that proves it).
    pub exact_winning_region: bool,
    /// Dynamic variable reordering (sifting of x/x' blocks when the diagram doubles).
    pub reorder: bool,
    /// The initial variable order.
    pub static_order: StaticOrder,
    /// Use a conjunctively partitioned ρs with early quantification in cpre (off by
    /// default: with the FORCE order and sifting the monolithic ρs is small, and the
    /// relational product with it was faster on AMBA and GenBuf).
    pub partition: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            semantics: InitSemantics::Default,
            max_nodes: 1 << 26,
            max_strategy_states: usize::MAX,
            deadline: None,
            exact_winning_region: false,
            reorder: true,
            static_order: StaticOrder::default(),
            partition: false,
        }
    }
}

/// Figures of a run.
#[derive(Clone, Debug, Default)]
pub struct Stats {
    /// Iterations of the outermost (ν Z) fixpoint.
    pub outer_iterations: usize,
    /// Applications of the controllable predecessor.
    pub cpre_calls: usize,
    /// Largest number of nodes seen in the BDD manager: live ones plus garbage not yet
    /// collected (collections are rare, see `encoding.rs`), i.e. what the node table held.
    pub peak_nodes: usize,
    /// Time spent building the BDDs of the spec.
    pub encode_time: Duration,
    /// Time spent in the fixpoint.
    pub solve_time: Duration,
    /// Sifting passes run (during the encoding and the fixpoint).
    pub reorderings: usize,
    /// Sifting passes taken back: their order made a probe cpre create more nodes.
    pub reorderings_undone: usize,
    /// Time spent sifting (and judging the sifts).
    pub reorder_time: Duration,
}

/// A solved GR(1) game: verdict, winning region, and what is needed to extract strategies.
pub struct Solver {
    pub(crate) enc: Encoding,
    pub(crate) semantics: InitSemantics,
    pub(crate) deadline: Option<Instant>,
    pub(crate) max_strategy_states: usize,
    winning: Bdd,
    exact: bool,
    realizable: bool,
    stats: Stats,
}

impl Solver {
    /// Encodes `spec` and decides its realizability.
    pub fn new(spec: &Spec, options: &Options) -> Result<Solver, SynthError> {
        let t0 = Instant::now();
        let enc = Encoding::with_options(
            spec,
            encoding::EncodingOptions {
                max_nodes: options.max_nodes,
                reorder: options.reorder,
                static_order: options.static_order,
                deadline: options.deadline,
                partition: options.partition,
            },
        )?;
        let encode_time = t0.elapsed();
        let mut solver = Solver {
            winning: enc.fals(),
            enc,
            semantics: options.semantics,
            deadline: options.deadline,
            max_strategy_states: options.max_strategy_states,
            exact: false,
            realizable: false,
            stats: Stats {
                encode_time,
                ..Stats::default()
            },
        };
        let t1 = Instant::now();
        solver.solve(options.exact_winning_region)?;
        solver.stats.solve_time = t1.elapsed();
        solver.stats.reorderings = solver.enc.auto.count.get();
        solver.stats.reorderings_undone = solver.enc.auto.undone.get();
        solver.stats.reorder_time = solver.enc.auto.time.get();
        Ok(solver)
    }

    /// Whether the system has a winning strategy.
    pub fn realizable(&self) -> bool {
        self.realizable
    }

    /// Figures of the run.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// The winning region W (exact when realizable or when `exact_winning_region` was set;
    /// otherwise a superset that already misses an initial state).
    pub fn winning_region(&self) -> &Bdd {
        &self.winning
    }

    /// Whether the state with these variable values (indexed by [`VarId`](crate::spec::VarId))
    /// is in [`Solver::winning_region`].
    pub fn is_winning(&self, values: &[bool]) -> bool {
        self.winning
            .eval(values.iter().enumerate().map(|(v, &b)| (2 * v as u32, b)))
    }

    /// Whether [`Solver::winning_region`] is exact.
    pub fn winning_region_is_exact(&self) -> bool {
        self.exact
    }

    /// Why the environment assumptions admit no run at all, if they do not: then every spec is
    /// "realizable", but only vacuously, and a user wants to know.
    pub fn vacuous_assumptions(&self) -> Result<Option<&'static str>, SynthError> {
        let e = &self.enc;
        if is_false(&e.env_init) {
            return Ok(Some("ENV_INIT is unsatisfiable"));
        }
        if is_false(&e.env_trans) {
            return Ok(Some("ENV_TRANS allows no environment move from any state"));
        }
        let can_move = e.exists(&e.env_trans, &e.post_inputs)?;
        let init = oom(e.env_init.and(&e.sys_init))?;
        if is_false(&oom(init.and(&can_move))?) {
            return Ok(Some(
                "ENV_TRANS allows the environment no move from any initial state",
            ));
        }
        Ok(None)
    }

    /// The encoding (for queries on the winning region).
    pub fn encoding(&self) -> &Encoding {
        &self.enc
    }

    /// An explicit winning strategy of the system. `None` when unrealizable;
    /// [`SynthError::StrategyTooLarge`] beyond [`Options::max_strategy_states`],
    /// [`SynthError::StrategyMemory`] beyond [`MAX_STRATEGY_BYTES`].
    pub fn strategy(&self, spec: &Spec) -> Result<Option<Strategy>, SynthError> {
        if !self.realizable {
            return Ok(None);
        }
        let outcome = self.enc.without_sifting(|| {
            extract::strategy(self, spec, self.max_strategy_states, MAX_STRATEGY_BYTES)
        })?;
        complete(outcome).map(Some)
    }

    /// The system's winning strategy explored breadth-first up to `max_states` states (plus
    /// the successors of the last node expanded), or fewer when more would not fit in
    /// [`MAX_STRATEGY_BYTES`]: the part of a strategy too large to build in full that the
    /// explicit checker can still verify ([`crate::check::check_prefix`]).
    /// `None` when unrealizable.
    pub fn strategy_prefix(
        &self,
        spec: &Spec,
        max_states: usize,
    ) -> Result<Option<Explored<Strategy>>, SynthError> {
        if !self.realizable {
            return Ok(None);
        }
        self.enc
            .without_sifting(|| extract::strategy(self, spec, max_states, MAX_STRATEGY_BYTES))
            .map(|o| Some(o.explored))
    }

    /// An explicit winning strategy of the environment. `None` when realizable;
    /// [`SynthError::StrategyTooLarge`] beyond [`Options::max_strategy_states`],
    /// [`SynthError::StrategyMemory`] beyond [`MAX_STRATEGY_BYTES`].
    pub fn counter_strategy(&self, spec: &Spec) -> Result<Option<CounterStrategy>, SynthError> {
        if self.realizable {
            return Ok(None);
        }
        let outcome = self.enc.without_sifting(|| {
            extract::counter_strategy(self, spec, self.max_strategy_states, MAX_STRATEGY_BYTES)
        })?;
        complete(outcome).map(Some)
    }

    /// The environment's winning strategy explored as [`Solver::strategy_prefix`] explores
    /// the system's. `None` when realizable.
    pub fn counter_strategy_prefix(
        &self,
        spec: &Spec,
        max_states: usize,
    ) -> Result<Option<Explored<CounterStrategy>>, SynthError> {
        if self.realizable {
            return Ok(None);
        }
        self.enc
            .without_sifting(|| {
                extract::counter_strategy(self, spec, max_states, MAX_STRATEGY_BYTES)
            })
            .map(|o| Some(o.explored))
    }

    pub(crate) fn check_time(&self) -> Result<(), SynthError> {
        match self.deadline {
            Some(d) if Instant::now() >= d => Err(SynthError::Timeout),
            _ => Ok(()),
        }
    }

    fn note_nodes(&self, stats: &mut Stats) {
        let n = self.enc.live_nodes();
        stats.peak_nodes = stats.peak_nodes.max(n);
    }

    /// Whether the initial states are winning if the winning region were `w`.
    pub(crate) fn initial_condition(&self, w: &Bdd) -> Result<bool, SynthError> {
        let e = &self.enc;
        Ok(match self.semantics {
            // ∀x. θe → ∃y. θs ∧ W
            InitSemantics::Default => {
                let sys = oom(e.sys_init.and(w))?;
                let some_y = e.exists(&sys, &e.pre_outputs)?;
                let ok = oom(e.env_init.imp(&some_y))?;
                is_true(&e.forall(&ok, &e.pre_inputs)?)
            }
            // ∀x, y. θe ∧ θs → W
            InitSemantics::Robotics => {
                let init = oom(e.env_init.and(&e.sys_init))?;
                is_true(&oom(init.imp(w))?)
            }
        })
    }

    fn solve(&mut self, exact: bool) -> Result<(), SynthError> {
        let mut stats = std::mem::take(&mut self.stats);
        let result = self.solve_with(exact, &mut stats);
        self.stats = stats;
        result
    }

    fn solve_with(&mut self, exact: bool, stats: &mut Stats) -> Result<(), SynthError> {
        let mut z = self.enc.tru();
        // The X fixpoints of the previous outer iteration, per goal (see `Recycle`).
        let mut memo: Vec<Recycle> = vec![Recycle::default(); self.enc.sys_live.len()];
        loop {
            self.check_time()?;
            stats.outer_iterations += 1;
            let mut next = z.clone();
            for (j, recycle) in memo.iter_mut().enumerate() {
                let y = self.goal_attractor_with(stats, &next, j, None, Some(recycle))?;
                next = oom(next.and(&y))?;
                if is_false(&next) {
                    break;
                }
            }
            let done = next == z;
            z = next;
            self.enc.gc();
            self.note_nodes(stats);
            if done {
                break;
            }
            // Z only shrinks and always contains W: once the initial states are lost, they
            // stay lost.
            if !exact && !self.initial_condition(&z)? {
                self.winning = z;
                self.realizable = false;
                return Ok(());
            }
        }
        self.realizable = self.initial_condition(&z)?;
        self.winning = z;
        self.exact = true;
        Ok(())
    }

    /// μY. ∨ᵢ νX. Z ∧ cpre((Jˢⱼ ∧ Z') ∨ Y' ∨ (¬Jᵉᵢ ∧ X')): the states from which the system
    /// can force a visit of goal j into Z (with each X inside Z; at Z = W the same sets as
    /// without, see [`Solver::goal_attractor_with`]). With `record`, stores the transition
    /// sets of every (Y-iteration, i) in order (the strategy for goal j prefers earlier
    /// entries).
    pub(crate) fn goal_attractor(
        &self,
        stats: &mut Stats,
        z: &Bdd,
        j: usize,
        record: Option<&mut Vec<Bdd>>,
    ) -> Result<Bdd, SynthError> {
        self.goal_attractor_with(stats, z, j, record, None)
    }

    /// [`Solver::goal_attractor`], starting each ν X from the recycled fixpoint of the
    /// previous outer iteration when `recycle` holds one, and storing the new ones there.
    ///
    /// Without `record`, the Y steps are Gauss–Seidel: each ν X of a step targets Y ∨ the
    /// X's of the assumptions before it in the same step. Every such X is inside the least
    /// fixpoint (it is a ν X of a Y inside it), so Y still rises to the same least fixpoint,
    /// in fewer steps; a step that adds nothing has used the plain Y throughout, so the
    /// stopping test is unchanged. Recycling stays valid: the schedule is the same in every
    /// outer iteration and monotone in Z. Measured (cpre calls): GenBuf-48 1976 → 1484,
    /// AMBA-10 722 → 616.
    ///
    /// Every ν X is taken inside Z: νX. Z ∧ cpre(…), iterated down from Z (or from the
    /// recycled X ∧ Z) instead of from TRUE. This changes no result the solver uses. The
    /// operator is still monotone and below the unrestricted one, so Z still only shrinks
    /// and still contains the winning region W; and at Z = W both give the same X. There,
    /// the unrestricted X lies inside W: from it the system forces a visit of Jˢⱼ ∧ W, or of
    /// Y (an attractor of that visit, so winning), or keeps the play in ¬Jᵉᵢ for ever
    /// (the environment then loses). So the outer fixpoint, and every strategy built at W,
    /// are unchanged, while each X starts from a set that a first cpre from TRUE would
    /// have to find. Measured (cpre calls): GenBuf-48 1484 → 817, AMBA-10 616 → 509.
    fn goal_attractor_with(
        &self,
        stats: &mut Stats,
        z: &Bdd,
        j: usize,
        mut record: Option<&mut Vec<Bdd>>,
        mut recycle: Option<&mut Recycle>,
    ) -> Result<Bdd, SynthError> {
        let mut fresh: Vec<Vec<Bdd>> = Vec::new();
        let z_next = self.enc.prime(z)?;
        let live = oom(self.enc.sys_live[j].and(&z_next))?;
        let mut y = self.enc.fals();
        for k in 0.. {
            let y_next = self.enc.prime(&y)?;
            let mut live_y = oom(live.or(&y_next))?;
            let mut good = y.clone();
            let mut xs = Vec::with_capacity(self.enc.env_live.len());
            for i in 0..self.enc.env_live.len() {
                let not_ji = oom(self.enc.env_live[i].not())?;
                let mut x = match recycle.as_deref().and_then(|r| r.start(k, i)) {
                    Some(old) => oom(old.and(z))?,
                    None => z.clone(),
                };
                let mut paths;
                loop {
                    self.check_time()?;
                    let x_next = self.enc.prime(&x)?;
                    let stay = oom(x_next.and(&not_ji))?;
                    paths = oom(live_y.or(&stay))?;
                    let new_x = oom(self.enc.cpre(&paths)?.and(z))?;
                    stats.cpre_calls += 1;
                    self.note_nodes(stats);
                    self.enc.maybe_reorder_after(&new_x)?;
                    if new_x == x {
                        break;
                    }
                    x = new_x;
                }
                self.note_nodes(stats);
                if let Some(rec) = record.as_deref_mut() {
                    rec.push(oom(paths.and(&self.enc.sys_trans))?);
                }
                let grown = oom(good.or(&x))?;
                // Gauss–Seidel: the next assumption's ν X already aims at what this one
                // added (not when recording: the strategy's ranks follow the plain steps).
                if record.is_none() && grown != good && i + 1 < self.enc.env_live.len() {
                    live_y = oom(live.or(&self.enc.prime(&grown)?))?;
                }
                good = grown;
                xs.push(x);
            }
            if recycle.is_some() {
                fresh.push(xs);
            }
            if good == y {
                if let Some(r) = recycle.as_deref_mut() {
                    r.steps = fresh;
                }
                return Ok(y);
            }
            y = good;
        }
        unreachable!("the Y fixpoint ends")
    }
}

/// Fixpoint recycling across outer iterations. Z only shrinks from one outer iteration to the
/// next (also goal by goal: goal j's Z in iteration t+1 is inside its Z in iteration t), so by
/// induction the k-th Y iterate and each ν X inside it shrink too, and so does the operator
/// of each ν X. The old X of the same (Y step k, assumption i) is a fixpoint of the old
/// operator, hence F(X_old) ⊆ X_old for the new one F, and iterating F from X_old decreases
/// to the new greatest fixpoint, in fewer steps than from TRUE (the start is X_old ∧ Z, also
/// above the new fixpoint, which lies inside both). Past the old Y sequence's end
/// its last X serves (that Y was already the old fixpoint, above every new Y iterate).
/// Measured (cpre calls, median time of 3): AMBA-5 540 → 382 calls (time unchanged),
/// GenBuf-32 1596 → 1336 calls, 7.9 s → 6.2 s.
#[derive(Clone, Default)]
struct Recycle {
    /// `steps[k][i]`: ν X of Y step k and environment assumption i.
    steps: Vec<Vec<Bdd>>,
}

impl Recycle {
    fn start(&self, k: usize, i: usize) -> Option<Bdd> {
        let step = self.steps.get(k).or(self.steps.last())?;
        step.get(i).cloned()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A node limit ends synthesis with `SynthError::NodeLimit` (never an abort, also not
    /// from sifting, which only runs with ample room in the manager).
    #[test]
    fn vacuous_assumptions_are_detected() {
        let vacuous = |text: &str| {
            let spec = crate::parse::slugsin::parse_str("t", text).unwrap();
            let solver = Solver::new(&spec, &Options::default()).unwrap();
            solver.vacuous_assumptions().unwrap()
        };
        let base = "[INPUT]\nx\n[OUTPUT]\ny\n[SYS_LIVENESS]\n& y ! y\n";
        assert_eq!(vacuous(base), None);
        assert!(vacuous(&format!("{base}[ENV_INIT]\n& x ! x\n"))
            .unwrap()
            .contains("ENV_INIT"));
        assert!(vacuous(&format!("{base}[ENV_TRANS]\n0\n"))
            .unwrap()
            .contains("no environment move"));
        assert!(vacuous(&format!("{base}[ENV_INIT]\nx\n[ENV_TRANS]\n! x\n"))
            .unwrap()
            .contains("initial"));
    }

    /// Beyond the state limit, `strategy` is an error and `strategy_prefix` a checkable prefix.
    #[test]
    fn strategies_beyond_the_limit_are_prefixes() {
        // Four free inputs, the output copies the first from the second step on: 16 initial
        // states (y = 0) and 8 more with a = y = 1.
        let text = "[INPUT]\na\nb\nc\nd\n[OUTPUT]\ny\n[SYS_TRANS]\n! ^ y' a'\n";
        let spec = crate::parse::slugsin::parse_str("t", text).unwrap();
        let options = Options {
            max_strategy_states: 20,
            ..Options::default()
        };
        let solver = Solver::new(&spec, &options).unwrap();
        assert_eq!(
            solver.strategy(&spec).err(),
            Some(SynthError::StrategyTooLarge(20))
        );
        let prefix = solver.strategy_prefix(&spec, 20).unwrap().unwrap();
        assert!(!prefix.complete);
        assert!(prefix.expanded >= 1 && prefix.expanded < prefix.machine.nodes.len());
        let report = crate::check::check_prefix(
            &spec,
            &prefix.machine,
            InitSemantics::Default,
            prefix.expanded,
        )
        .unwrap();
        assert!(!report.liveness_checked);
        let full = solver.strategy_prefix(&spec, 100).unwrap().unwrap();
        assert!(full.complete);
        assert_eq!(full.machine.nodes.len(), 24);
        assert!(
            crate::check::check(&spec, &full.machine, InitSemantics::Default)
                .unwrap()
                .liveness_checked
        );
    }

    #[test]
    fn node_limit_is_an_error() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/corpus/slugs/amba/amba_3.slugsin");
        let Ok(spec) = crate::parse::parse_file(&path) else {
            eprintln!("corpus not found: skipped");
            return;
        };
        for max_nodes in [2_000, 20_000] {
            let options = Options {
                max_nodes,
                ..Options::default()
            };
            assert_eq!(
                Solver::new(&spec, &options).err(),
                Some(SynthError::NodeLimit)
            );
        }
        let solver = Solver::new(&spec, &Options::default()).expect("fits");
        assert!(solver.realizable());
    }

    /// `inputs` free inputs x0, … and `outputs` outputs y0, …, with `rest` appended.
    pub(crate) fn free_spec(inputs: usize, outputs: usize, rest: &str) -> Spec {
        let mut text = String::from("[INPUT]\n");
        for i in 0..inputs {
            text += &format!("x{i}\n");
        }
        text += "[OUTPUT]\n";
        for i in 0..outputs {
            text += &format!("y{i}\n");
        }
        text += rest;
        crate::parse::slugsin::parse_str("free", &text).unwrap()
    }

    /// The error that ends an exploration, if any.
    fn shortfall<T>(r: Result<extract::Outcome<T>, SynthError>) -> Option<SynthError> {
        r.map_or_else(Some, |o| o.shortfall)
    }

    /// An explicit strategy stops at its memory budget with `StrategyMemory` (it ran until an
    /// allocation failed, which aborted the process), and at the caller's state limit, when
    /// that comes first, with `StrategyTooLarge`. Here with a budget of 1 or 2 MiB instead of
    /// `MAX_STRATEGY_BYTES`.
    #[test]
    fn strategies_stop_at_their_memory_budget() {
        let state_bytes = |variables: usize| 2 * variables + 256;
        // 2^16 initial states: more than fit.
        let spec = free_spec(16, 1, "");
        let solver = Solver::new(&spec, &Options::default()).unwrap();
        match shortfall(extract::strategy(&solver, &spec, usize::MAX, 1 << 20)) {
            Some(SynthError::StrategyMemory {
                states,
                variables: 17,
                bytes,
            }) => {
                assert_eq!(bytes, 1 << 20);
                assert_eq!(states, (1 << 20) / state_bytes(17));
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            shortfall(extract::strategy(&solver, &spec, 100, 1 << 20)),
            Some(SynthError::StrategyTooLarge(100))
        );
        // 1024 states, each with 1024 successors: the edges run out of room first.
        let spec = free_spec(10, 1, "");
        let solver = Solver::new(&spec, &Options::default()).unwrap();
        let outcome = extract::strategy(&solver, &spec, usize::MAX, 2 << 20).unwrap();
        assert!(matches!(
            outcome.shortfall,
            Some(SynthError::StrategyMemory { states, .. }) if states <= (2 << 20) / state_bytes(11)
        ));
        assert!(!outcome.explored.complete);
        // Within `MAX_STRATEGY_BYTES` the whole strategy is there (y stays false).
        let strategy = solver.strategy(&spec).unwrap().expect("realizable");
        assert_eq!(strategy.nodes.len(), 1024);
        assert!(strategy.nodes.iter().all(|n| n.successors.len() == 1024));
        // The environment's side: 2^16 outputs answer the first input, and all lose.
        let spec = free_spec(1, 16, "[SYS_LIVENESS]\n0\n");
        let solver = Solver::new(&spec, &Options::default()).unwrap();
        assert!(!solver.realizable());
        assert!(matches!(
            shortfall(extract::counter_strategy(
                &solver,
                &spec,
                usize::MAX,
                1 << 20
            )),
            Some(SynthError::StrategyMemory { variables: 17, .. })
        ));
    }

    /// 10,000 free variables with `MAX_STRATEGY_BYTES` (`dynabs gr1 --strategy` aborted on
    /// them): a `StrategyMemory` error, for the system and for the environment. Slow: the
    /// 53,008 initial states that fit are enumerated first (0.3 GB).
    #[test]
    #[ignore]
    fn ten_thousand_free_variables_have_no_explicit_strategy() {
        let spec = free_spec(5000, 5000, "");
        let solver = Solver::new(&spec, &Options::default()).unwrap();
        let e = solver.strategy(&spec).unwrap_err();
        assert!(
            matches!(
                e,
                SynthError::StrategyMemory {
                    variables: 10_000,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("--max-strategy-states"), "{e}");
        let spec = free_spec(5000, 5000, "[SYS_LIVENESS]\n0\n");
        let solver = Solver::new(&spec, &Options::default()).unwrap();
        assert!(matches!(
            solver.counter_strategy(&spec),
            Err(SynthError::StrategyMemory { .. })
        ));
    }
}
