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

use super::encoding::{and_not, is_false, oom, Bdd, Encoding};
use super::{Explored, Solver, Stats, SynthError};
use crate::spec::{InitSemantics, Spec};
use crate::strategy::{CounterStrategy, Machine, MachineNode, Strategy};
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
struct Search<N> {
    nodes: Vec<N>,
    index: HashMap<(Vec<bool>, Vec<usize>), usize>,
    queue: VecDeque<usize>,
    /// Bytes taken so far (see [`MAX_STRATEGY_BYTES`]).
    bytes: usize,
    /// Bytes of one state.
    state_bytes: usize,
    /// Bytes allowed.
    budget: usize,
}

impl<N: MachineNode> Search<N> {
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

    /// The number of the node of `state` and `memory`; when there is none yet, it is made
    /// and queued for exploration.
    fn intern(&mut self, state: Vec<bool>, memory: Vec<usize>) -> usize {
        match self.index.entry((state.clone(), memory.clone())) {
            Entry::Occupied(e) => *e.get(),
            Entry::Vacant(e) => {
                let id = self.nodes.len();
                e.insert(id);
                self.nodes.push(N::new(&memory, state, Vec::new()));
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

    /// The state and memory of node `id`.
    fn node(&self, id: usize) -> (Vec<bool>, Vec<usize>) {
        (self.nodes[id].state().to_vec(), self.nodes[id].memory())
    }
}

/// A node's successors, or `None` when they are more than an exploration may hold.
type Expansion = Result<Option<Vec<usize>>, SynthError>;

/// `Encoding::enumerate`'s assignments, or `None` when they are more than its limit.
fn fitting(r: Result<Vec<Vec<bool>>, SynthError>) -> Result<Option<Vec<Vec<bool>>>, SynthError> {
    match r {
        Err(SynthError::StrategyTooLarge(_)) => Ok(None),
        other => other.map(Some),
    }
}

/// Expands the queued nodes of `search` breadth-first with `expand`, until none is left or
/// the exploration is full (the rest are then its frontier): the explored machine.
fn explore<N: MachineNode>(
    solver: &Solver,
    room: &Room,
    l: &Layout,
    (mut search, initial): (Search<N>, Vec<usize>),
    mut expand: impl FnMut(&mut Search<N>, usize) -> Expansion,
) -> Result<Outcome<Machine<N>>, SynthError> {
    // The first node not expanded, and whether the memory budget stopped there.
    let mut stop = None;
    while let Some(id) = search.queue.pop_front() {
        solver.check_time()?;
        if let Some(memory) = search.full(room) {
            stop = Some((id, memory));
            break;
        }
        let Some(succ) = expand(&mut search, id)? else {
            stop = Some((id, room.memory_bound()));
            break;
        };
        search.bytes += EDGE_BYTES * succ.len();
        *search.nodes[id].successors_mut() = succ;
    }
    let shortfall = stop.map(|(_, memory)| room.error(search.nodes.len(), memory));
    let explored = Explored {
        expanded: stop.map_or(search.nodes.len(), |(id, _)| id),
        complete: stop.is_none(),
        machine: Machine {
            variables: l.names.clone(),
            num_inputs: l.inputs.len(),
            nodes: search.nodes,
            initial,
        },
    };
    Ok(Outcome {
        explored,
        shortfall,
    })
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
    let positional = positional(solver)?;
    let l = Layout::new(spec);
    let mut search = Search::new(&room);
    let initial = strategy_initial_states(solver, &l, &room)?
        .into_iter()
        .map(|s| search.intern(s, vec![0]))
        .collect();
    let goals = enc.sys_live.len();
    // The cubes of the environment's inputs x', shared by every state that allows them.
    let mut input_cubes: HashMap<Vec<bool>, Bdd> = HashMap::new();
    explore(solver, &room, &l, (search, initial), |search, id| {
        let (state, memory) = search.node(id);
        let rank = memory[0];
        let cube = enc.minterm(&l.order, &state, false)?;
        let env_moves = oom(enc.env_trans.restrict(&cube))?;
        let strat_here = oom(positional[rank].restrict(&cube))?;
        let goal_here = oom(enc.sys_live[rank].restrict(&cube))?;
        let Some(moves_x) = fitting(enc.enumerate(&env_moves, &l.inputs, true, room.states))?
        else {
            return Ok(None);
        };
        let mut succ = Vec::new();
        for x in moves_x {
            let cx = input_cube(enc, &l, &mut input_cubes, &x)?;
            let moves = oom(strat_here.restrict(&cx))?;
            assert!(
                !is_false(&moves),
                "the strategy is total on the winning region"
            );
            let reaching = oom(moves.and(&oom(goal_here.restrict(&cx))?))?;
            // The move satisfies Jˢ exactly when one could: `reaching` holds the moves that do.
            let reached = !is_false(&reaching);
            let pick_from = if reached { &reaching } else { &moves };
            let y = enc.pick(pick_from, &l.outputs, true).expect("satisfiable");
            let next_rank = if reached { (rank + 1) % goals } else { rank };
            succ.push(search.intern(l.join(&x, &y), vec![next_rank]));
        }
        Ok(Some(succ))
    })
}

/// Per goal j, the positional strategy: for each state and input, the moves of the earliest
/// recorded (Y-iteration, assumption) entry that offers one.
fn positional(solver: &Solver) -> Result<Vec<Bdd>, SynthError> {
    let enc = &solver.enc;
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
    Ok(positional)
}

/// The strategy's initial states: a winning output for each initial input, or every
/// initial state under robotics semantics.
fn strategy_initial_states(
    solver: &Solver,
    l: &Layout,
    room: &Room,
) -> Result<Vec<Vec<bool>>, SynthError> {
    let enc = &solver.enc;
    match solver.semantics {
        InitSemantics::Default => {
            let good = oom(enc.sys_init.and(solver.winning_region()))?;
            let xs = enc.enumerate(&enc.env_init, &l.inputs, false, room.states);
            let mut states = Vec::new();
            for x in room.enumerated(xs)? {
                let cx = enc.minterm(&l.inputs, &x, false)?;
                let choices = oom(good.and(&cx))?;
                let y = enc
                    .pick(&choices, &l.outputs, false)
                    .expect("realizable: every initial input has a winning output");
                states.push(l.join(&x, &y));
            }
            Ok(states)
        }
        InitSemantics::Robotics => {
            let init = oom(enc.env_init.and(&enc.sys_init))?;
            room.enumerated(enc.enumerate(&init, &l.order, false, room.states))
        }
    }
}

/// The cube of the next inputs `x`, from `cubes` when it is there.
fn input_cube(
    enc: &Encoding,
    l: &Layout,
    cubes: &mut HashMap<Vec<bool>, Bdd>,
    x: &[bool],
) -> Result<Bdd, SynthError> {
    if let Some(c) = cubes.get(x) {
        return Ok(c.clone());
    }
    if cubes.len() >= INPUT_CUBES_KEPT {
        cubes.clear();
    }
    let c = enc.minterm(&l.inputs, x, true)?;
    cubes.insert(x.to_vec(), c.clone());
    Ok(c)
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
    let l = Layout::new(spec);
    let holds = |f: &Bdd, s: &[bool]| -> bool {
        f.eval(l.order.iter().zip(s).map(|(&v, &b)| (2 * v as u32, b)))
    };
    // The ring of a state and the first guarantee it can block there.
    let ring_of = |s: &[bool]| rings.iter().position(|r| holds(&r.all, s));
    let goal_of = |k: usize, s: &[bool]| rings[k].goals.iter().position(|(y, _)| holds(y, s));
    let mut search = Search::new(&room);
    let mut initial = Vec::new();
    for s in counter_initial_states(solver, &rings, &l, &room)? {
        let k = ring_of(&s).expect("initial state is losing for the system");
        let j = goal_of(k, &s).expect("a ring state blocks some goal");
        initial.push(search.intern(s, vec![j, 0]));
    }
    let assumptions = enc.env_live.len();
    let mut forcing: HashMap<(usize, usize, usize, usize), Bdd> = HashMap::new();
    explore(solver, &room, &l, (search, initial), |search, id| {
        let (state, memory) = search.node(id);
        let (goal, assumption) = (memory[0], memory[1]);
        let k = ring_of(&state).expect("nodes stay in the losing region");
        let xr = &rings[k].goals[goal].1[assumption];
        let r = xr.iter().position(|x| holds(x, &state)).expect("Ȳ ⊆ X̄ᵢ");
        // The states from which the environment forces (ring k, goal, assumption, step r)
        // closer, as a function of (state, x'): the same for every node there, so built once.
        let forced = match forcing.entry((k, goal, assumption, r)) {
            Entry::Occupied(e) => e.into_mut(),
            Entry::Vacant(e) => e.insert(forcing_moves(solver, &rings[k], goal, assumption, r)?),
        };
        let cube = enc.minterm(&l.order, &state, false)?;
        let choice = oom(forced.restrict(&cube))?;
        let x = enc
            .pick(&choice, &l.inputs, true)
            .expect("the environment has a forcing input");
        let cx = enc.minterm(&l.inputs, &x, true)?;
        let responses = oom(oom(enc.sys_trans.restrict(&cube))?.restrict(&cx))?;
        let Some(responses_y) = fitting(enc.enumerate(&responses, &l.outputs, true, room.states))?
        else {
            return Ok(None);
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
            succ.push(search.intern(next, vec![next_goal, next_assumption]));
        }
        Ok(Some(succ))
    })
}

/// The counter-strategy's initial states: every initial output with an input whose outputs
/// are all lost, or one lost initial state under robotics semantics; none when the system
/// wins from the initial states.
fn counter_initial_states(
    solver: &Solver,
    rings: &[Ring],
    l: &Layout,
    room: &Room,
) -> Result<Vec<Vec<bool>>, SynthError> {
    let enc = &solver.enc;
    let lost = rings.last().map_or_else(|| enc.fals(), |r| r.all.clone());
    match solver.semantics {
        InitSemantics::Default => {
            // An input x with θe(x) such that every y with θs(x, y) is lost.
            let not_lost = oom(lost.not())?;
            let escape = oom(enc.sys_init.and(&not_lost))?;
            let some_escape = enc.exists(&escape, &enc.pre_outputs)?;
            let bad_x = and_not(&enc.env_init, &some_escape)?;
            let Some(x) = enc.pick(&bad_x, &l.inputs, false) else {
                return Ok(Vec::new());
            };
            let cx = enc.minterm(&l.inputs, &x, false)?;
            let ys = oom(enc.sys_init.and(&cx))?;
            let ys = enc.enumerate(&ys, &l.outputs, false, room.states);
            Ok(room.enumerated(ys)?.iter().map(|y| l.join(&x, y)).collect())
        }
        InitSemantics::Robotics => {
            let init = oom(enc.env_init.and(&enc.sys_init))?;
            let bad = oom(init.and(&lost))?;
            Ok(enc.pick(&bad, &l.order, false).into_iter().collect())
        }
    }
}

/// The moves (state, x') by which the environment forces the step r of ring `ring`'s X̄ rings
/// for `goal` and `assumption` closer: ρe ∧ ∀y'. ρs → target, with the target
/// (¬Jˢⱼ ∨ Z̄_{k-1}') ∧ Ȳ' ∧ (Jᵉᵢ ∨ X̄_{r-1}').
fn forcing_moves(
    solver: &Solver,
    ring: &Ring,
    goal: usize,
    assumption: usize,
    r: usize,
) -> Result<Bdd, SynthError> {
    let enc = &solver.enc;
    let (ybar, per_i) = &ring.goals[goal];
    let xr = &per_i[assumption];
    let escape = oom(enc.sys_live[goal].imp(&enc.prime(&ring.below)?))?;
    let inner = if r == 0 {
        enc.fals()
    } else {
        enc.prime(&xr[r - 1])?
    };
    let progress = oom(enc.env_live[assumption].or(&inner))?;
    let target = oom(oom(escape.and(&enc.prime(ybar)?))?.and(&progress))?;
    let forced =
        oom(enc
            .sys_trans
            .apply_forall(oxidd::BooleanOperator::Imp, &target, &enc.post_outputs))?;
    oom(enc.env_trans.and(&forced))
}
