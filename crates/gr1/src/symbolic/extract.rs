//! Extraction of explicit strategies from the symbolic fixpoints.
//!
//! System: per goal j, a positional strategy that picks, for each state and environment
//! input, a move of the earliest recorded (Y-iteration, assumption) entry that offers one —
//! the earliest entries are the closest to the goal. The memory is the goal counter; it
//! advances when a move satisfies Jˢⱼ (moves that do are preferred).
//!
//! Environment: the dual fixpoint ¬W = μZ̄. ∨ⱼ νȲ. ∧ᵢ μX̄. epre((¬Jˢⱼ ∨ Z̄') ∧ Ȳ' ∧ (Jᵉᵢ ∨ X̄')),
//! kept ring by ring. The memory is the blocked guarantee j and the assumption i that the
//! environment satisfies next.

use super::encoding::{and_not, is_false, oom, Bdd};
use super::{Explored, Solver, Stats, SynthError};
use crate::spec::{InitSemantics, Spec};
use crate::strategy::{CounterNode, CounterStrategy, Strategy, StrategyNode};
use oxidd::{BooleanFunction, BooleanFunctionQuant};
use std::collections::hash_map::Entry;
use std::collections::{HashMap, VecDeque};

/// The memory an explicit (counter-)strategy may take while it is explored, in bytes: its
/// states (each a vector of one byte per variable, held twice: in its node and as the key
/// of the index) and its edges. A spec of many variables with few constraints has
/// astronomically many states (10,000 unconstrained inputs: 2^10,000 initial states), and
/// the exploration ran until an allocation failed, which aborts the process; past this
/// budget it stops as it does at `Options::max_strategy_states`, and
/// [`Solver::strategy`](super::Solver::strategy) fails with [`SynthError::StrategyMemory`].
/// A fixed figure, not the machine's free memory, so that whether a strategy is extracted
/// does not depend on the machine. 1 GiB holds 2.3 M states of 100 variables (more than
/// `dynabs`' default `--max-strategy-states`, 10⁶), 53,000 of 10,000; the JSON layout of a
/// strategy takes about as much again.
pub const MAX_STRATEGY_BYTES: usize = 1 << 30;

/// Bytes of one explored state besides its two vectors of values (its node, the index's
/// entry and key, the queue, the allocator's headers), an estimate from above.
const STATE_OVERHEAD: usize = 256;

/// Bytes of one edge (a successor's number, with room for the vector's growth).
const EDGE_BYTES: usize = 16;

/// What an exploration may hold: at most `states` states (the caller's limit, or fewer
/// when the memory budget holds fewer) and `budget` bytes in all.
#[derive(Clone, Copy, Debug)]
struct Room {
    /// The caller's limit on states.
    limit: usize,
    /// `limit`, or the states that fit in `budget` when fewer.
    states: usize,
    /// Bytes of one state.
    state_bytes: usize,
    /// The memory budget ([`MAX_STRATEGY_BYTES`] but in tests).
    budget: usize,
    /// Number of variables (for the error).
    variables: usize,
}

impl Room {
    fn new(limit: usize, variables: usize, budget: usize) -> Room {
        let state_bytes = 2 * variables + STATE_OVERHEAD;
        Room {
            limit,
            states: limit.min(budget / state_bytes),
            state_bytes,
            budget,
            variables,
        }
    }

    /// Whether `states` falls short of the caller's limit because of the memory budget.
    fn memory_bound(&self) -> bool {
        self.states < self.limit
    }

    /// The error of an exploration that reached `states` states and could not go on.
    fn error(&self, states: usize, out_of_memory: bool) -> SynthError {
        if out_of_memory {
            SynthError::StrategyMemory {
                states,
                variables: self.variables,
                bytes: self.budget,
            }
        } else {
            SynthError::StrategyTooLarge(self.limit)
        }
    }

    /// `Encoding::enumerate`'s `StrategyTooLarge` (more assignments than `self.states`) as
    /// the error of this exploration.
    fn enumerated<T>(&self, r: Result<T, SynthError>) -> Result<T, SynthError> {
        match r {
            Err(SynthError::StrategyTooLarge(_)) => {
                Err(self.error(self.states, self.memory_bound()))
            }
            other => other,
        }
    }
}

/// An exploration's result: the explored machine and, when it is a prefix, the error that
/// names the limit it stopped at (`StrategyTooLarge` for the caller's limit,
/// `StrategyMemory` for `MAX_STRATEGY_BYTES`).
pub(crate) struct Outcome<T> {
    pub explored: Explored<T>,
    pub shortfall: Option<SynthError>,
}

/// The nodes a breadth-first exploration has met, numbered in the order it met them, and
/// the ones whose successors are still to be found (shared by both extractions).
struct Search<K, N> {
    nodes: Vec<N>,
    index: HashMap<K, usize>,
    queue: VecDeque<usize>,
    /// Bytes taken so far (see [`MAX_STRATEGY_BYTES`]).
    bytes: usize,
    /// Bytes of one state.
    state_bytes: usize,
    /// Bytes allowed.
    budget: usize,
}

impl<K: Eq + std::hash::Hash, N> Search<K, N> {
    fn new(room: &Room) -> Self {
        Search {
            nodes: Vec::new(),
            index: HashMap::new(),
            queue: VecDeque::new(),
            bytes: 0,
            state_bytes: room.state_bytes,
            budget: room.budget,
        }
    }

    /// The number of the node under `key`; when there is none yet, `node` makes it and it
    /// is queued for exploration.
    fn intern(&mut self, key: K, node: impl FnOnce() -> N) -> usize {
        match self.index.entry(key) {
            Entry::Occupied(e) => *e.get(),
            Entry::Vacant(e) => {
                let id = self.nodes.len();
                e.insert(id);
                self.nodes.push(node());
                self.queue.push_back(id);
                self.bytes += self.state_bytes;
                id
            }
        }
    }

    /// Why the exploration must stop before expanding another node, if it must: more than
    /// `room.states` states (`Some(false)`, or `Some(true)` when the memory budget set that
    /// number), or more than the memory budget in bytes (`Some(true)`).
    fn full(&self, room: &Room) -> Option<bool> {
        if self.nodes.len() > room.states {
            Some(room.memory_bound())
        } else if self.bytes > self.budget {
            Some(true)
        } else {
            None
        }
    }
}

/// Variable bookkeeping shared by both extractions.
struct Layout {
    order: Vec<usize>,
    inputs: Vec<usize>,
    outputs: Vec<usize>,
    names: Vec<String>,
}

impl Layout {
    fn new(spec: &Spec) -> Layout {
        let order = spec.state_order();
        let names = order
            .iter()
            .map(|&v| spec.variables[v].name.clone())
            .collect();
        Layout {
            inputs: spec.inputs(),
            outputs: spec.outputs(),
            order,
            names,
        }
    }

    fn join(&self, x: &[bool], y: &[bool]) -> Vec<bool> {
        let mut s = x.to_vec();
        s.extend_from_slice(y);
        s
    }
}

/// f(s, s') at the state `pre` and the next state `post` (values in `l.order`).
fn eval_transition(f: &Bdd, l: &Layout, pre: &[bool], post: &[bool]) -> bool {
    let args = l
        .order
        .iter()
        .zip(pre)
        .map(|(&v, &b)| (2 * v as u32, b))
        .chain(
            l.order
                .iter()
                .zip(post)
                .map(|(&v, &b)| (2 * v as u32 + 1, b)),
        );
    f.eval(args)
}

/// The system's strategy, explored breadth-first until it has more than `limit` states or
/// takes more than `budget` bytes ([`MAX_STRATEGY_BYTES`]).
pub(crate) fn strategy(
    solver: &Solver,
    spec: &Spec,
    limit: usize,
    budget: usize,
) -> Result<Outcome<Strategy>, SynthError> {
    let enc = &solver.enc;
    let room = Room::new(limit, spec.variables.len(), budget);
    let w = solver.winning_region();
    let mut stats = Stats::default();
    let mut positional = Vec::with_capacity(enc.sys_live.len());
    for j in 0..enc.sys_live.len() {
        let mut entries = Vec::new();
        solver.goal_attractor(&mut stats, w, j, Some(&mut entries))?;
        let mut covered = enc.fals();
        let mut strat = enc.fals();
        for paths in entries {
            let cases = and_not(&enc.exists(&paths, &enc.post_outputs)?, &covered)?;
            strat = oom(strat.or(&oom(cases.and(&paths))?))?;
            covered = oom(covered.or(&cases))?;
        }
        positional.push(strat);
    }
    let l = Layout::new(spec);
    let mut search: Search<(Vec<bool>, usize), StrategyNode> = Search::new(&room);
    let intern = |search: &mut Search<_, _>, state: Vec<bool>, rank: usize| {
        search.intern((state.clone(), rank), || StrategyNode {
            rank,
            state,
            successors: Vec::new(),
        })
    };
    let mut initial = Vec::new();
    match solver.semantics {
        InitSemantics::Default => {
            let good = oom(enc.sys_init.and(w))?;
            let xs = enc.enumerate(&enc.env_init, &l.inputs, false, room.states);
            for x in room.enumerated(xs)? {
                let cx = enc.minterm(&l.inputs, &x, false)?;
                let choices = oom(good.and(&cx))?;
                let y = enc
                    .pick(&choices, &l.outputs, false)
                    .expect("realizable: every initial input has a winning output");
                initial.push(intern(&mut search, l.join(&x, &y), 0));
            }
        }
        InitSemantics::Robotics => {
            let init = oom(enc.env_init.and(&enc.sys_init))?;
            let states = enc.enumerate(&init, &l.order, false, room.states);
            for s in room.enumerated(states)? {
                initial.push(intern(&mut search, s, 0));
            }
        }
    }
    let goals = enc.sys_live.len();
    // The cubes of the environment's inputs x', shared by every state that allows them.
    let mut input_cubes: HashMap<Vec<bool>, Bdd> = HashMap::new();
    let mut frontier = None;
    let mut out_of_memory = false;
    while let Some(id) = search.queue.pop_front() {
        solver.check_time()?;
        if let Some(memory) = search.full(&room) {
            (frontier, out_of_memory) = (Some(id), memory);
            break;
        }
        let (state, rank) = (search.nodes[id].state.clone(), search.nodes[id].rank);
        let cube = enc.minterm(&l.order, &state, false)?;
        let env_moves = oom(enc.env_trans.restrict(&cube))?;
        let strat_here = oom(positional[rank].restrict(&cube))?;
        let goal_here = oom(enc.sys_live[rank].restrict(&cube))?;
        let moves_x = match enc.enumerate(&env_moves, &l.inputs, true, room.states) {
            Err(SynthError::StrategyTooLarge(_)) => {
                (frontier, out_of_memory) = (Some(id), room.memory_bound());
                break;
            }
            other => other?,
        };
        let mut succ = Vec::new();
        for x in moves_x {
            let cx = match input_cubes.get(&x) {
                Some(c) => c.clone(),
                None => {
                    if input_cubes.len() >= INPUT_CUBES_KEPT {
                        input_cubes.clear();
                    }
                    let c = enc.minterm(&l.inputs, &x, true)?;
                    input_cubes.insert(x.clone(), c.clone());
                    c
                }
            };
            let moves = oom(strat_here.restrict(&cx))?;
            assert!(
                !is_false(&moves),
                "the strategy is total on the winning region"
            );
            let reaching = oom(moves.and(&oom(goal_here.restrict(&cx))?))?;
            let pick_from = if is_false(&reaching) {
                &moves
            } else {
                &reaching
            };
            let y = enc.pick(pick_from, &l.outputs, true).expect("satisfiable");
            let next = l.join(&x, &y);
            // The move satisfies Jˢ exactly when one could: `reaching` holds the moves that do.
            let reached = !is_false(&reaching);
            let next_rank = if reached { (rank + 1) % goals } else { rank };
            succ.push(intern(&mut search, next, next_rank));
        }
        search.bytes += EDGE_BYTES * succ.len();
        search.nodes[id].successors = succ;
    }
    let expanded = frontier.unwrap_or(search.nodes.len());
    let shortfall = frontier.map(|_| room.error(search.nodes.len(), out_of_memory));
    let strategy = Strategy {
        variables: l.names,
        num_inputs: l.inputs.len(),
        nodes: search.nodes,
        initial,
    };
    Ok(Outcome {
        explored: Explored {
            machine: strategy,
            expanded,
            complete: frontier.is_none(),
        },
        shortfall,
    })
}

/// The input cubes [`strategy`] keeps at most (it starts afresh when full): each state
/// restricts its moves by the cube of every input it allows, and inputs repeat from state to
/// state. Building them anew was a quarter of AMBA-2's extraction time.
const INPUT_CUBES_KEPT: usize = 1 << 12;

/// The rings of the environment's fixpoint for one outer iteration k.
struct Ring {
    /// Z̄_{k-1}: the states lost for the system at an earlier ring.
    below: Bdd,
    /// For each guarantee j: Ȳⱼ and, for each assumption i, the increasing X̄ rings.
    goals: Vec<(Bdd, Vec<Vec<Bdd>>)>,
    /// Z̄_k
    all: Bdd,
}

fn env_rings(solver: &Solver) -> Result<Vec<Ring>, SynthError> {
    let enc = &solver.enc;
    let mut rings: Vec<Ring> = Vec::new();
    let mut zbar = enc.fals();
    loop {
        let z_next = enc.prime(&zbar)?;
        let mut goals = Vec::new();
        let mut all = zbar.clone();
        for j in 0..enc.sys_live.len() {
            // (¬Jˢⱼ ∨ Z̄')
            let escape = oom(enc.sys_live[j].imp(&z_next))?;
            let mut ybar = enc.tru();
            loop {
                solver.check_time()?;
                let y_next = enc.prime(&ybar)?;
                let keep = oom(escape.and(&y_next))?;
                let mut new_y = enc.tru();
                let mut per_i = Vec::new();
                for i in 0..enc.env_live.len() {
                    let mut x = enc.fals();
                    let mut xr = Vec::new();
                    loop {
                        let x_next = enc.prime(&x)?;
                        let progress = oom(enc.env_live[i].or(&x_next))?;
                        let target = oom(keep.and(&progress))?;
                        let new_x = enc.epre(&target)?;
                        if new_x == x {
                            break;
                        }
                        xr.push(new_x.clone());
                        x = new_x;
                    }
                    new_y = oom(new_y.and(&x))?;
                    per_i.push(xr);
                }
                if new_y == ybar {
                    goals.push((ybar.clone(), per_i));
                    break;
                }
                ybar = new_y;
            }
            all = oom(all.or(&goals[j].0))?;
        }
        if all == zbar {
            return Ok(rings);
        }
        rings.push(Ring {
            below: zbar,
            goals,
            all: all.clone(),
        });
        zbar = all;
    }
}

/// The environment's strategy, explored as [`strategy`] is.
pub(crate) fn counter_strategy(
    solver: &Solver,
    spec: &Spec,
    limit: usize,
    budget: usize,
) -> Result<Outcome<CounterStrategy>, SynthError> {
    let enc = &solver.enc;
    let room = Room::new(limit, spec.variables.len(), budget);
    let rings = env_rings(solver)?;
    let lost = rings
        .last()
        .map(|r| r.all.clone())
        .unwrap_or_else(|| enc.fals());
    let l = Layout::new(spec);
    let holds = |f: &Bdd, s: &[bool]| -> bool {
        f.eval(l.order.iter().zip(s).map(|(&v, &b)| (2 * v as u32, b)))
    };
    // The ring of a state and the first guarantee it can block there.
    let ring_of = |s: &[bool]| rings.iter().position(|r| holds(&r.all, s));
    let goal_of = |k: usize, s: &[bool]| rings[k].goals.iter().position(|(y, _)| holds(y, s));
    let mut search: Search<(Vec<bool>, usize, usize), CounterNode> = Search::new(&room);
    let intern = |search: &mut Search<_, _>, state: Vec<bool>, goal: usize, assumption: usize| {
        search.intern((state.clone(), goal, assumption), || CounterNode {
            goal,
            assumption,
            state,
            successors: Vec::new(),
        })
    };
    let mut initial = Vec::new();
    let start = |search: &mut Search<_, _>, s: Vec<bool>| -> usize {
        let k = ring_of(&s).expect("initial state is losing for the system");
        let j = goal_of(k, &s).expect("a ring state blocks some goal");
        intern(search, s, j, 0)
    };
    match solver.semantics {
        InitSemantics::Default => {
            // An input x with θe(x) such that every y with θs(x, y) is lost.
            let not_lost = oom(lost.not())?;
            let escape = oom(enc.sys_init.and(&not_lost))?;
            let some_escape = enc.exists(&escape, &enc.pre_outputs)?;
            let bad_x = and_not(&enc.env_init, &some_escape)?;
            if let Some(x) = enc.pick(&bad_x, &l.inputs, false) {
                let cx = enc.minterm(&l.inputs, &x, false)?;
                let ys = oom(enc.sys_init.and(&cx))?;
                let ys = enc.enumerate(&ys, &l.outputs, false, room.states);
                for y in room.enumerated(ys)? {
                    initial.push(start(&mut search, l.join(&x, &y)));
                }
            }
        }
        InitSemantics::Robotics => {
            let init = oom(enc.env_init.and(&enc.sys_init))?;
            let bad = oom(init.and(&lost))?;
            if let Some(s) = enc.pick(&bad, &l.order, false) {
                initial.push(start(&mut search, s));
            }
        }
    }
    let assumptions = enc.env_live.len();
    let mut forcing: HashMap<(usize, usize, usize, usize), Bdd> = HashMap::new();
    let mut frontier = None;
    let mut out_of_memory = false;
    while let Some(id) = search.queue.pop_front() {
        solver.check_time()?;
        if let Some(memory) = search.full(&room) {
            (frontier, out_of_memory) = (Some(id), memory);
            break;
        }
        let node = &search.nodes[id];
        let (state, goal, assumption) = (node.state.clone(), node.goal, node.assumption);
        let k = ring_of(&state).expect("nodes stay in the losing region");
        let ring = &rings[k];
        let (ybar, per_i) = &ring.goals[goal];
        let xr = &per_i[assumption];
        let r = xr.iter().position(|x| holds(x, &state)).expect("Ȳ ⊆ X̄ᵢ");
        // The states from which the environment forces (ring k, goal, assumption, step r)
        // closer, as a function of (state, x'): the same for every node there, so built once.
        let forced = match forcing.entry((k, goal, assumption, r)) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => {
                // Target: (¬Jˢⱼ ∨ Z̄_{k-1}') ∧ Ȳ' ∧ (Jᵉᵢ ∨ X̄_{r-1}')
                let escape = oom(enc.sys_live[goal].imp(&enc.prime(&ring.below)?))?;
                let inner = if r == 0 {
                    enc.fals()
                } else {
                    enc.prime(&xr[r - 1])?
                };
                let progress = oom(enc.env_live[assumption].or(&inner))?;
                let target = oom(oom(escape.and(&enc.prime(ybar)?))?.and(&progress))?;
                let forced = oom(enc.sys_trans.apply_forall(
                    oxidd::BooleanOperator::Imp,
                    &target,
                    &enc.post_outputs,
                ))?;
                e.insert(oom(enc.env_trans.and(&forced))?)
            }
        };
        let cube = enc.minterm(&l.order, &state, false)?;
        let choice = oom(forced.restrict(&cube))?;
        let x = enc
            .pick(&choice, &l.inputs, true)
            .expect("the environment has a forcing input");
        let cx = enc.minterm(&l.inputs, &x, true)?;
        let responses = oom(oom(enc.sys_trans.restrict(&cube))?.restrict(&cx))?;
        let responses_y = match enc.enumerate(&responses, &l.outputs, true, room.states) {
            Err(SynthError::StrategyTooLarge(_)) => {
                (frontier, out_of_memory) = (Some(id), room.memory_bound());
                break;
            }
            other => other?,
        };
        let mut succ = Vec::new();
        for y in responses_y {
            let next = l.join(&x, &y);
            let hit = eval_transition(&enc.env_live[assumption], &l, &state, &next);
            let next_assumption = if hit {
                (assumption + 1) % assumptions
            } else {
                assumption
            };
            let k2 = ring_of(&next).expect("successors stay in the losing region");
            let next_goal = if k2 == k {
                goal
            } else {
                goal_of(k2, &next).expect("ring state")
            };
            succ.push(intern(&mut search, next, next_goal, next_assumption));
        }
        search.bytes += EDGE_BYTES * succ.len();
        search.nodes[id].successors = succ;
    }
    let expanded = frontier.unwrap_or(search.nodes.len());
    let shortfall = frontier.map(|_| room.error(search.nodes.len(), out_of_memory));
    let counter = CounterStrategy {
        variables: l.names,
        num_inputs: l.inputs.len(),
        nodes: search.nodes,
        initial,
    };
    Ok(Outcome {
        explored: Explored {
            machine: counter,
            expanded,
            complete: frontier.is_none(),
        },
        shortfall,
    })
}
