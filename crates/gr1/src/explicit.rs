//! A brute-force explicit-state GR(1) solver for small specifications: the oracle of the
//! symbolic engine's property tests.
//!
//! It shares no code with the symbolic engine (nor with [`crate::check`]): every state and
//! every transition is enumerated, formulas are evaluated by one forward pass over the
//! formula DAG, and the winning region is the classic three-nested fixpoint, computed on
//! plain `Vec<bool>` sets:
//!
//! Z = νZ. ∧ⱼ μY. ∨ᵢ νX. cpre((Jˢⱼ ∧ Z') ∨ Y' ∨ (¬Jᵉᵢ ∧ X'))
//!
//! where the livenesses are predicates over transitions (s, s') and a state s is in cpre(T)
//! iff for every next input x' allowed by ρe(s, x') there is a next output y' such that
//! ρs(s, s') holds and (s, s') ∈ T, with s' = (x', y'). A state where ρe allows no move is
//! therefore winning (the environment is stuck), one where some allowed move has no ρs
//! response is losing.
//!
//! [`synthesize`] and [`counter_synthesize`] build explicit (counter-)strategies from the
//! fixpoint's layers and from the dual fixpoint; the property tests feed them to
//! [`crate::check`], so the solver and the checker cross-validate each other.
//!
//! States are numbered by their bits: bit k of a state index is the value of the k-th
//! variable of [`Spec::state_order`] (inputs first, then outputs).
//!
//! The cost is about 2^(2n) formula evaluations for n variables, plus the fixpoint over all
//! stored transitions, so it is meant for specs of up to ~10 variables; more than 16 are
//! refused. ρe is evaluated with the primed outputs false: it must not mention them (the
//! parsers enforce this).

use crate::spec::{InitSemantics, Node, NodeId, Spec};
use crate::strategy::{CounterStrategy, Machine, MachineNode, Strategy};
use std::collections::HashMap;

/// The largest number of Boolean variables [`solve`] accepts.
pub const MAX_VARIABLES: usize = 16;

/// The specification is too large for brute force.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the specification is too large for the explicit solver: {0}")]
pub struct TooLarge(pub String);

/// Whether `spec` is realizable under `semantics`, by explicit enumeration.
///
/// Default semantics: every initial input x allowed by θe must admit an output y with
/// θs(x, y) from which the system wins; robotics semantics: every state allowed by θe ∧ θs
/// must be winning.
///
/// ```
/// use gr1::explicit::solve;
/// use gr1::InitSemantics;
/// // The output must stay constant and be true infinitely often: only the initial choice
/// // matters, and only default semantics lets the system make it.
/// let text = "[OUTPUT]\ny\n[SYS_TRANS]\n! ^ y y'\n[SYS_LIVENESS]\ny\n";
/// let spec = gr1::parse::slugsin::parse_str("constant.slugsin", text).unwrap();
/// assert_eq!(solve(&spec, InitSemantics::Default), Ok(true));
/// assert_eq!(solve(&spec, InitSemantics::Robotics), Ok(false));
/// ```
pub fn solve(spec: &Spec, semantics: InitSemantics) -> Result<bool, TooLarge> {
    let game = Game::build(spec)?;
    let win = game.winning();
    Ok(game.initial_states(&win, semantics).is_some())
}

/// The system's winning region: entry s is whether the system wins from state s (bit k of s
/// = the k-th variable of [`Spec::state_order`]), regardless of the initial conditions.
pub fn winning_states(spec: &Spec) -> Result<Vec<bool>, TooLarge> {
    Ok(Game::build(spec)?.winning())
}

/// A winning strategy of the environment (a proof of unrealizability), built from the dual
/// fixpoint μZ̄. ∨ⱼ νȲ. ∧ᵢ μX̄. epre((¬Jˢⱼ ∨ Z̄') ∧ Ȳ' ∧ (Jᵉᵢ ∨ X̄')) (memory: the guarantee
/// kept false and the assumption pursued), or `None` if `spec` is realizable under
/// `semantics`. Meant to cross-check [`crate::check::check`].
pub fn counter_synthesize(
    spec: &Spec,
    semantics: InitSemantics,
) -> Result<Option<CounterStrategy>, TooLarge> {
    Ok(Game::build(spec)?.extract_counter(spec, semantics))
}

/// The environment's winning region by the dual fixpoint (see [`counter_synthesize`]); it
/// must be the complement of [`winning_states`].
pub fn losing_states(spec: &Spec) -> Result<Vec<bool>, TooLarge> {
    let game = Game::build(spec)?;
    let levels = game.env_levels();
    Ok((0..game.states)
        .map(|s| levels.last().is_some_and(|ys| ys.iter().any(|y| y[s])))
        .collect())
}

/// A winning strategy of the system, built from the fixpoint's layers (memory: the index of
/// the guarantee pursued, in [`crate::strategy::StrategyNode::rank`]), or `None` if `spec` is unrealizable
/// under `semantics`. Meant to cross-check [`crate::check::check`].
pub fn synthesize(spec: &Spec, semantics: InitSemantics) -> Result<Option<Strategy>, TooLarge> {
    Ok(Game::build(spec)?.extract(spec, semantics))
}

/// All states and transitions of a spec.
struct Game {
    n: usize,
    ni: usize,
    states: usize,
    /// θe and θs per state.
    env_init: Vec<bool>,
    sys_init: Vec<bool>,
    /// `moves[s]`: one entry per next input allowed by ρe(s, ·), each the list of the
    /// transitions allowed by ρs (possibly empty).
    moves: Vec<Vec<Vec<Transition>>>,
    /// Numbers of livenesses (at least 1: an empty section means one `TRUE`).
    assumptions: usize,
    guarantees: usize,
}

#[derive(Clone, Copy)]
struct Transition {
    target: usize,
    /// Bit i: Jᵉᵢ holds on the transition.
    env: u64,
    /// Bit j: Jˢⱼ holds on the transition.
    sys: u64,
}

/// Values of every node of the formula DAG on one transition (s, s').
struct Evaluator {
    nodes: Vec<Node>,
    /// Variable id → bit in a state index.
    bit: Vec<usize>,
    vals: Vec<bool>,
}

impl Evaluator {
    fn run(&mut self, s: usize, next: usize) {
        for k in 0..self.nodes.len() {
            let v = match self.nodes[k] {
                Node::Const(b) => b,
                Node::Var { var, primed } => {
                    let state = if primed { next } else { s };
                    state >> self.bit[var] & 1 == 1
                }
                Node::Not(a) => !self.vals[a.index()],
                Node::And(a, b) => self.vals[a.index()] && self.vals[b.index()],
                Node::Or(a, b) => self.vals[a.index()] || self.vals[b.index()],
                Node::Xor(a, b) => self.vals[a.index()] ^ self.vals[b.index()],
                Node::Iff(a, b) => self.vals[a.index()] == self.vals[b.index()],
                Node::Implies(a, b) => !self.vals[a.index()] || self.vals[b.index()],
            };
            self.vals[k] = v;
        }
    }

    fn all(&self, roots: &[NodeId]) -> bool {
        roots.iter().all(|r| self.vals[r.index()])
    }

    /// Bit k set iff `roots[k]` holds; an empty list counts as one `TRUE`.
    fn mask(&self, roots: &[NodeId]) -> u64 {
        if roots.is_empty() {
            return 1;
        }
        roots
            .iter()
            .enumerate()
            .filter(|(_, r)| self.vals[r.index()])
            .fold(0, |m, (k, _)| m | 1 << k)
    }
}

impl Game {
    fn build(spec: &Spec) -> Result<Game, TooLarge> {
        let n = spec.variables.len();
        if n > MAX_VARIABLES {
            return Err(TooLarge(format!(
                "{n} Boolean variables (at most {MAX_VARIABLES})"
            )));
        }
        if spec.env_liveness.len() > 64 || spec.sys_liveness.len() > 64 {
            return Err(TooLarge(
                "more than 64 liveness formulas in a section".into(),
            ));
        }
        let roots = |clauses: &[crate::spec::Clause]| -> Vec<NodeId> {
            clauses.iter().map(|c| c.root).collect()
        };
        let (env_init, sys_init) = (roots(&spec.env_init), roots(&spec.sys_init));
        let (env_trans, sys_trans) = (roots(&spec.env_trans), roots(&spec.sys_trans));
        let (env_live, sys_live) = (roots(&spec.env_liveness), roots(&spec.sys_liveness));
        let mut bit = vec![0; n];
        for (k, v) in spec.state_order().into_iter().enumerate() {
            bit[v] = k;
        }
        let mut ev = Evaluator {
            nodes: spec.exprs.nodes().to_vec(),
            bit,
            vals: vec![false; spec.exprs.len()],
        };
        let ni = spec.inputs().len();
        let states = 1usize << n;
        let mut game = Game {
            n,
            ni,
            states,
            env_init: Vec::with_capacity(states),
            sys_init: Vec::with_capacity(states),
            moves: Vec::with_capacity(states),
            assumptions: env_live.len().max(1),
            guarantees: sys_live.len().max(1),
        };
        for s in 0..states {
            ev.run(s, 0);
            game.env_init.push(ev.all(&env_init));
            game.sys_init.push(ev.all(&sys_init));
            let mut moves = Vec::new();
            for x in 0..1usize << ni {
                ev.run(s, x);
                if !ev.all(&env_trans) {
                    continue;
                }
                let mut responses = Vec::new();
                for y in 0..1usize << (n - ni) {
                    let next = x | (y << ni);
                    ev.run(s, next);
                    if ev.all(&sys_trans) {
                        responses.push(Transition {
                            target: next,
                            env: ev.mask(&env_live),
                            sys: ev.mask(&sys_live),
                        });
                    }
                }
                moves.push(responses);
            }
            game.moves.push(moves);
        }
        Ok(game)
    }

    /// cpre(T): the states from which the system can force one step into T, whatever the
    /// environment's next input.
    fn cpre(&self, t: impl Fn(&Transition) -> bool) -> Vec<bool> {
        self.moves
            .iter()
            .map(|moves| moves.iter().all(|responses| responses.iter().any(&t)))
            .collect()
    }

    /// νX. cpre((Jˢⱼ ∧ Z') ∨ Y' ∨ (¬Jᵉᵢ ∧ X')).
    fn x_fixpoint(&self, z: &[bool], y: &[bool], j: usize, i: usize) -> Vec<bool> {
        let mut x = vec![true; self.states];
        loop {
            let x_next = self.cpre(|t| {
                (t.sys >> j & 1 == 1 && z[t.target])
                    || y[t.target]
                    || (t.env >> i & 1 == 0 && x[t.target])
            });
            if x_next == x {
                return x;
            }
            x = x_next;
        }
    }

    /// The iterations of μY for guarantee j under `z`: layer r holds, per assumption i, the
    /// set X computed with Y = the union of layer r − 1 (empty for r = 0). The unions grow
    /// strictly; the last one is μY.
    fn layers(&self, z: &[bool], j: usize) -> Vec<Vec<Vec<bool>>> {
        let mut layers = Vec::new();
        let mut y = vec![false; self.states];
        loop {
            let xs: Vec<Vec<bool>> = (0..self.assumptions)
                .map(|i| self.x_fixpoint(z, &y, j, i))
                .collect();
            let y_next: Vec<bool> = (0..self.states).map(|s| xs.iter().any(|x| x[s])).collect();
            if y_next == y {
                return layers;
            }
            layers.push(xs);
            y = y_next;
        }
    }

    fn union(layer: Option<&Vec<Vec<bool>>>, s: usize) -> bool {
        layer.is_some_and(|xs| xs.iter().any(|x| x[s]))
    }

    fn winning(&self) -> Vec<bool> {
        let mut z = vec![true; self.states];
        loop {
            let mut z_next = vec![true; self.states];
            for j in 0..self.guarantees {
                let layers = self.layers(&z, j);
                for (s, w) in z_next.iter_mut().enumerate() {
                    *w &= Self::union(layers.last(), s);
                }
            }
            if z_next == z {
                return z;
            }
            z = z_next;
        }
    }

    /// The initial states the system must be able to start from, or `None` if it cannot.
    fn initial_states(&self, win: &[bool], semantics: InitSemantics) -> Option<Vec<usize>> {
        let ni = self.ni;
        match semantics {
            InitSemantics::Default => (0..1usize << ni)
                .filter(|&x| self.env_init[x])
                .map(|x| {
                    (0..1usize << (self.n - ni))
                        .map(|y| x | (y << ni))
                        .find(|&s| self.sys_init[s] && win[s])
                })
                .collect(),
            InitSemantics::Robotics => (0..self.states)
                .filter(|&s| self.env_init[s] && self.sys_init[s])
                .map(|s| win[s].then_some(s))
                .collect(),
        }
    }

    /// epre(T): the states from which the environment can force one step into T: some next
    /// input allowed by ρe after which every response allowed by ρs is in T (vacuously if
    /// there is none).
    fn epre(&self, t: impl Fn(&Transition) -> bool) -> Vec<bool> {
        self.moves
            .iter()
            .map(|moves| moves.iter().any(|responses| responses.iter().all(&t)))
            .collect()
    }

    /// The layers of μX̄. epre((¬Jˢⱼ ∨ Z̄') ∧ Ȳ' ∧ (Jᵉᵢ ∨ X̄')), each cumulative; the last is
    /// the fixpoint (no layer if it is empty).
    fn env_x_layers(&self, zbar: &[bool], ybar: &[bool], j: usize, i: usize) -> Vec<Vec<bool>> {
        let mut layers: Vec<Vec<bool>> = Vec::new();
        loop {
            let below = layers.last();
            let next = self.epre(|t| {
                (t.sys >> j & 1 == 0 || zbar[t.target])
                    && ybar[t.target]
                    && (t.env >> i & 1 == 1 || below.is_some_and(|x| x[t.target]))
            });
            if Some(&next) == layers.last() || (layers.is_empty() && next.iter().all(|&b| !b)) {
                return layers;
            }
            layers.push(next);
        }
    }

    /// νȲ. ∧ᵢ μX̄. …: where the environment can keep guarantee j false forever (or reach
    /// `zbar`) while satisfying every assumption.
    fn env_y(&self, zbar: &[bool], j: usize) -> Vec<bool> {
        let mut ybar = vec![true; self.states];
        loop {
            let mut next = vec![true; self.states];
            for i in 0..self.assumptions {
                let layers = self.env_x_layers(zbar, &ybar, j, i);
                for (s, w) in next.iter_mut().enumerate() {
                    *w &= layers.last().is_some_and(|x| x[s]);
                }
            }
            if next == ybar {
                return ybar;
            }
            ybar = next;
        }
    }

    /// The dual fixpoint μZ̄. ∨ⱼ νȲ. ∧ᵢ μX̄. epre(…), by levels: level k holds, per
    /// guarantee j, Ȳ computed with Z̄ = the union of level k − 1.
    fn env_levels(&self) -> Vec<Vec<Vec<bool>>> {
        let mut levels: Vec<Vec<Vec<bool>>> = Vec::new();
        let mut zbar = vec![false; self.states];
        loop {
            let ys: Vec<Vec<bool>> = (0..self.guarantees).map(|j| self.env_y(&zbar, j)).collect();
            let next: Vec<bool> = (0..self.states).map(|s| ys.iter().any(|y| y[s])).collect();
            if next == zbar {
                return levels;
            }
            levels.push(ys);
            zbar = next;
        }
    }

    /// A counter-strategy built from the dual fixpoint, or `None` if the system wins.
    /// Memory: the guarantee j kept false at the current level, the assumption i pursued.
    fn extract_counter(&self, spec: &Spec, semantics: InitSemantics) -> Option<CounterStrategy> {
        let levels = self.env_levels();
        let lost: Vec<bool> = (0..self.states)
            .map(|s| levels.last().is_some_and(|ys| ys.iter().any(|y| y[s])))
            .collect();
        let initial_states = self.losing_initial_states(&lost, semantics)?;
        let rank = |s: usize| levels.iter().position(|ys| ys.iter().any(|y| y[s]));
        let fresh_goal = |s: usize, k: usize| {
            levels[k]
                .iter()
                .position(|y| y[s])
                .expect("the level contains the state")
        };
        let zbar_below = |k: usize| -> Vec<bool> {
            (0..self.states)
                .map(|s| k > 0 && levels[k - 1].iter().any(|y| y[s]))
                .collect()
        };
        let mut cache: HashMap<(usize, usize, usize), Vec<Vec<bool>>> = HashMap::new();
        let initial = initial_states.iter().map(|&s| {
            let k = rank(s).expect("initial states are lost");
            (s, vec![fresh_goal(s, k), 0])
        });
        let expand = |s: usize, memory: &[usize]| {
            let (j, i) = (memory[0], memory[1]);
            let k = rank(s).expect("counter-strategy states are lost");
            let zbar = zbar_below(k);
            let ybar = &levels[k][j];
            let layers = cache
                .entry((k, j, i))
                .or_insert_with(|| self.env_x_layers(&zbar, ybar, j, i));
            let m = layers
                .iter()
                .position(|x| x[s])
                .expect("the state is in every X̄ of its Ȳ");
            let below = m.checked_sub(1).map(|q| &layers[q]);
            let step = |t: &Transition| {
                (t.sys >> j & 1 == 0 || zbar[t.target])
                    && ybar[t.target]
                    && (t.env >> i & 1 == 1 || below.is_some_and(|x| x[t.target]))
            };
            let responses = self.moves[s]
                .iter()
                .find(|responses| responses.iter().all(step))
                .expect("the layer's states can force the step");
            let next = |t: &Transition| match rank(t.target) {
                Some(k2) if k2 < k => vec![fresh_goal(t.target, k2), 0],
                _ if t.env >> i & 1 == 1 => vec![j, (i + 1) % self.assumptions],
                _ => vec![j, i],
            };
            responses.iter().map(|t| (t.target, next(t))).collect()
        };
        Some(self.machine(spec, initial, expand))
    }

    /// The initial states of a counter-strategy, or `None` if the environment does not win
    /// from the initial conditions: under default semantics every output allowed by θs with
    /// the first input whose outputs are all lost, under robotics semantics the first lost
    /// state allowed by θe ∧ θs.
    fn losing_initial_states(&self, lost: &[bool], semantics: InitSemantics) -> Option<Vec<usize>> {
        let ni = self.ni;
        let outputs = 1usize << (self.n - ni);
        match semantics {
            InitSemantics::Default => {
                let x = (0..1usize << ni).find(|&x| {
                    self.env_init[x]
                        && (0..outputs).all(|y| !self.sys_init[x | y << ni] || lost[x | y << ni])
                })?;
                let states = (0..outputs).map(|y| x | y << ni);
                Some(states.filter(|&s| self.sys_init[s]).collect())
            }
            InitSemantics::Robotics => {
                let s = (0..self.states).find(|&s| self.env_init[s] && self.sys_init[s] && lost[s]);
                Some(vec![s?])
            }
        }
    }

    /// The classic memory-j strategy: at a state of rank r for guarantee j (in X for the
    /// smallest such assumption i), reach Jˢⱼ inside Z (then pursue j + 1), or lower the rank,
    /// or stay in the same X on a transition that violates Jᵉᵢ.
    fn extract(&self, spec: &Spec, semantics: InitSemantics) -> Option<Strategy> {
        let z = self.winning();
        let initial_states = self.initial_states(&z, semantics)?;
        let layers: Vec<_> = (0..self.guarantees).map(|j| self.layers(&z, j)).collect();
        let expand = |s: usize, memory: &[usize]| {
            let j = memory[0];
            let r = layers[j]
                .iter()
                .position(|xs| xs.iter().any(|x| x[s]))
                .expect("a winning state has a rank for every guarantee");
            let i = layers[j][r]
                .iter()
                .position(|x| x[s])
                .expect("the rank's layer contains the state");
            let below = r.checked_sub(1).map(|q| &layers[j][q]);
            let x = &layers[j][r][i];
            let respond = |responses: &Vec<Transition>| {
                let pick = |good: &dyn Fn(&Transition) -> bool| responses.iter().find(|t| good(t));
                if let Some(t) = pick(&|t| t.sys >> j & 1 == 1 && z[t.target]) {
                    (t.target, vec![(j + 1) % self.guarantees])
                } else if let Some(t) = pick(&|t| Self::union(below, t.target)) {
                    (t.target, vec![j])
                } else {
                    let t = pick(&|t| t.env >> i & 1 == 0 && x[t.target])
                        .expect("a state of the layer can force one of the three cases");
                    (t.target, vec![j])
                }
            };
            self.moves[s].iter().map(respond).collect()
        };
        let initial = initial_states.iter().map(|&s| (s, vec![0]));
        Some(self.machine(spec, initial, expand))
    }

    /// The machine of the nodes (state, memory) met breadth-first from `initial`, numbered in
    /// the order they are met; `expand` lists a node's successors.
    fn machine<N: MachineNode>(
        &self,
        spec: &Spec,
        initial: impl Iterator<Item = (usize, Vec<usize>)>,
        mut expand: impl FnMut(usize, &[usize]) -> Vec<(usize, Vec<usize>)>,
    ) -> Machine<N> {
        let mut id: HashMap<(usize, Vec<usize>), usize> = HashMap::new();
        let mut keys: Vec<(usize, Vec<usize>)> = Vec::new();
        let mut number = |key: (usize, Vec<usize>), keys: &mut Vec<_>| {
            *id.entry(key.clone()).or_insert_with(|| {
                keys.push(key);
                keys.len() - 1
            })
        };
        let initial = initial.map(|key| number(key, &mut keys)).collect();
        // Nodes are expanded in the order they are numbered: breadth-first.
        let mut successors: Vec<Vec<usize>> = Vec::new();
        while let Some((s, memory)) = keys.get(successors.len()).cloned() {
            let next = expand(s, &memory).into_iter();
            successors.push(next.map(|key| number(key, &mut keys)).collect());
        }
        let nodes = keys.into_iter().zip(successors).map(|((s, memory), succ)| {
            N::new(
                &memory,
                (0..self.n).map(|k| s >> k & 1 == 1).collect(),
                succ,
            )
        });
        Machine {
            variables: spec
                .state_order()
                .into_iter()
                .map(|v| spec.variables[v].name.clone())
                .collect(),
            num_inputs: self.ni,
            nodes: nodes.collect(),
            initial,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::slugsin::parse_str;

    fn spec(text: &str) -> Spec {
        parse_str("test.slugsin", text).expect("test spec parses")
    }

    fn both(text: &str) -> (bool, bool) {
        let s = spec(text);
        (
            solve(&s, InitSemantics::Default).unwrap(),
            solve(&s, InitSemantics::Robotics).unwrap(),
        )
    }

    const ARBITER: &str = "[INPUT]\nr1\nr2\n[OUTPUT]\ng1\ng2\n[SYS_TRANS]\n! & g1' g2'\n\
                           [SYS_LIVENESS]\n| ! r1' g1'\n| ! r2' g2'\n";

    #[test]
    fn arbiter_is_realizable() {
        assert_eq!(both(ARBITER), (true, true));
        // Every state is winning: the system alternates the grants.
        assert!(winning_states(&spec(ARBITER)).unwrap().iter().all(|&w| w));
    }

    #[test]
    fn arbiter_granting_both_at_once_is_unrealizable() {
        let text = "[INPUT]\nr1\nr2\n[OUTPUT]\ng1\ng2\n[SYS_TRANS]\n! & g1' g2'\n\
                    [SYS_LIVENESS]\n| ! & r1' r2' & g1' g2'\n";
        assert_eq!(both(text), (false, false));
        assert!(winning_states(&spec(text)).unwrap().iter().all(|&w| !w));
        // Unless the environment promises to drop one request infinitely often.
        let assumed = format!("{text}[ENV_LIVENESS]\n! & r1' r2'\n");
        assert_eq!(both(&assumed), (true, true));
    }

    #[test]
    fn initial_choice_only_under_default_semantics() {
        // Declared output first: the state order is still inputs, then outputs.
        let text = "[OUTPUT]\ny\n[INPUT]\nx\n[SYS_TRANS]\n! ^ y y'\n[SYS_LIVENESS]\ny\n";
        assert_eq!(both(text), (true, false));
        // Index = x | y << 1: exactly the states with y = 1 win.
        assert_eq!(
            winning_states(&spec(text)).unwrap(),
            vec![false, false, true, true]
        );
        // Forcing the initial output to 0 makes it unrealizable under both.
        let forced = format!("{text}[SYS_INIT]\n! y\n");
        assert_eq!(both(&forced), (false, false));
    }

    #[test]
    fn primed_variables_in_livenesses() {
        // y copies the previous input; the guarantee wants y' = x' on the transition, which
        // an alternating environment prevents forever.
        let text = "[INPUT]\nx\n[OUTPUT]\ny\n[SYS_TRANS]\n! ^ y' x\n[SYS_LIVENESS]\n! ^ y' x'\n";
        assert_eq!(both(text), (false, false));
        // If the environment must repeat its input infinitely often, the system wins.
        let assumed = format!("{text}[ENV_LIVENESS]\n! ^ x x'\n");
        assert_eq!(both(&assumed), (true, true));
        // The same guarantee read in the current state (y = x) is also lost: the state
        // after the environment alternates has y ≠ x.
        let unprimed = "[INPUT]\nx\n[OUTPUT]\ny\n[SYS_TRANS]\n! ^ y' x\n[SYS_LIVENESS]\n! ^ y x\n";
        assert_eq!(both(unprimed), (false, false));
        // But "y' equals the current x" holds on every transition.
        let mixed = "[INPUT]\nx\n[OUTPUT]\ny\n[SYS_TRANS]\n! ^ y' x\n[SYS_LIVENESS]\n! ^ y' x\n";
        assert_eq!(both(mixed), (true, true));
    }

    #[test]
    fn deadlocks() {
        // The environment has no legal move: the system wins even an impossible guarantee.
        assert_eq!(
            both("[INPUT]\nx\n[OUTPUT]\ny\n[ENV_TRANS]\n0\n[SYS_LIVENESS]\n0\n"),
            (true, true)
        );
        // The system has no legal move.
        assert_eq!(
            both("[INPUT]\nx\n[OUTPUT]\ny\n[SYS_TRANS]\n0\n"),
            (false, false)
        );
        // ... only after the input x' = 1.
        let text = "[INPUT]\nx\n[OUTPUT]\ny\n[SYS_TRANS]\n! x'\n";
        assert_eq!(both(text), (false, false));
        // ... which the environment may never choose.
        assert_eq!(both(&format!("{text}[ENV_TRANS]\n! x'\n")), (true, true));
        // No initial input: vacuously realizable.
        assert_eq!(
            both("[INPUT]\nx\n[OUTPUT]\ny\n[ENV_INIT]\n0\n[SYS_TRANS]\n0\n"),
            (true, true)
        );
        // No initial output under default semantics.
        assert_eq!(
            both("[INPUT]\nx\n[OUTPUT]\ny\n[SYS_INIT]\n0\n"),
            (false, true)
        );
    }

    #[test]
    fn assumptions_and_guarantees_interact() {
        // Guarantee □◇g, but g may only rise while the request r is up; the environment
        // must raise r infinitely often.
        let text = "[INPUT]\nr\n[OUTPUT]\ng\n[SYS_TRANS]\n| ! g' r'\n[SYS_LIVENESS]\ng'\n";
        assert_eq!(both(text), (false, false));
        assert_eq!(both(&format!("{text}[ENV_LIVENESS]\nr'\n")), (true, true));
        // Two guarantees that need the two inputs, each promised infinitely often.
        let two = "[INPUT]\na\nb\n[OUTPUT]\nu\nv\n[SYS_TRANS]\n| ! u' a'\n| ! v' b'\n\
                   [ENV_LIVENESS]\na'\nb'\n[SYS_LIVENESS]\nu'\nv'\n";
        assert_eq!(both(two), (true, true));
        // The environment may also keep a and b exclusive forever: still fine.
        assert_eq!(
            both(&format!("{two}[ENV_TRANS]\n! & a' b'\n")),
            (true, true)
        );
        // But if u needs both inputs at once and the environment keeps them exclusive, no.
        let exclusive = "[INPUT]\na\nb\n[OUTPUT]\nu\n[SYS_TRANS]\n| ! u' & a' b'\n\
                         [ENV_TRANS]\n! & a' b'\n[ENV_LIVENESS]\na'\nb'\n[SYS_LIVENESS]\nu'\n";
        assert_eq!(both(exclusive), (false, false));
    }

    #[test]
    fn too_large() {
        let names: String = (0..17).map(|k| format!("v{k}\n")).collect();
        let s = spec(&format!("[INPUT]\n{names}"));
        assert!(matches!(
            solve(&s, InitSemantics::Default),
            Err(TooLarge(_))
        ));
        assert!(winning_states(&s).is_err());
    }

    /// A random formula over variable indices and primes, fitted to a section afterwards.
    #[derive(Clone, Debug)]
    enum E {
        Const(bool),
        Var(usize, bool),
        Not(Box<E>),
        And(Box<E>, Box<E>),
        Or(Box<E>, Box<E>),
        Xor(Box<E>, Box<E>),
    }

    fn expr() -> impl proptest::strategy::Strategy<Value = E> {
        use proptest::prelude::*;
        let leaf = prop_oneof![
            1 => any::<bool>().prop_map(E::Const),
            6 => (0..6usize, any::<bool>()).prop_map(|(v, p)| E::Var(v, p)),
        ];
        leaf.prop_recursive(3, 12, 2, |inner| {
            prop_oneof![
                inner.clone().prop_map(|a| E::Not(Box::new(a))),
                (inner.clone(), inner.clone()).prop_map(|(a, b)| E::And(Box::new(a), Box::new(b))),
                (inner.clone(), inner.clone()).prop_map(|(a, b)| E::Or(Box::new(a), Box::new(b))),
                (inner.clone(), inner).prop_map(|(a, b)| E::Xor(Box::new(a), Box::new(b))),
            ]
        })
    }

    /// Adds `e` to the arena, fitting its variables to what `section` allows.
    fn build(spec: &mut Spec, section: crate::spec::Section, e: &E) -> NodeId {
        use crate::spec::{Section, VarKind};
        match e {
            E::Const(b) => spec.exprs.constant(*b),
            E::Var(v, p) => {
                let (mut v, mut p) = (v % spec.variables.len(), *p);
                let ni = spec.inputs().len();
                match section {
                    Section::EnvInit => (v, p) = (v % ni, false),
                    Section::SysInit => p = false,
                    Section::EnvTrans if spec.variables[v].kind == VarKind::Output => p = false,
                    _ => {}
                }
                spec.exprs.var(v, p)
            }
            E::Not(a) => {
                let a = build(spec, section, a);
                spec.exprs.not(a)
            }
            E::And(a, b) | E::Or(a, b) | E::Xor(a, b) => {
                let (a2, b2) = (build(spec, section, a), build(spec, section, b));
                match e {
                    E::And(..) => spec.exprs.and(a2, b2),
                    E::Or(..) => spec.exprs.or(a2, b2),
                    _ => spec.exprs.xor(a2, b2),
                }
            }
        }
    }

    fn random_spec(inputs: usize, outputs: usize, sections: &[Vec<E>; 6]) -> Spec {
        use crate::spec::{Section, SourceLoc, VarKind};
        let mut spec = Spec::default();
        for k in 0..inputs {
            spec.add_variable(format!("x{k}"), VarKind::Input).unwrap();
        }
        for k in 0..outputs {
            spec.add_variable(format!("y{k}"), VarKind::Output).unwrap();
        }
        for (section, clauses) in Section::ALL.into_iter().zip(sections) {
            for (line, e) in clauses.iter().enumerate() {
                let root = build(&mut spec, section, e);
                let loc = SourceLoc {
                    line: line as u32 + 1,
                    col: 1,
                };
                spec.push(section, root, loc);
            }
        }
        assert!(spec.first_disallowed_occurrence().is_none());
        spec
    }

    proptest::prop_compose! {
        /// A random spec with 1–3 inputs and outputs and a few clauses per section.
        fn arb_spec()(
            inputs in 1..4usize,
            outputs in 1..4usize,
            env_init in proptest::collection::vec(expr(), 0..2),
            sys_init in proptest::collection::vec(expr(), 0..2),
            env_trans in proptest::collection::vec(expr(), 0..3),
            sys_trans in proptest::collection::vec(expr(), 0..3),
            env_live in proptest::collection::vec(expr(), 0..3),
            sys_live in proptest::collection::vec(expr(), 0..3),
        ) -> Spec {
            random_spec(inputs, outputs, &[env_init, sys_init, env_trans, sys_trans, env_live, sys_live])
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(96))]

        /// The explicit solver and the checker agree: whenever the fixpoint says realizable,
        /// the strategy built from its layers passes the independent checker, and removing
        /// one move from it makes the checker fail.
        #[test]
        fn extracted_strategies_pass_the_checker(
            spec in arb_spec(),
        ) {
            let win = winning_states(&spec).unwrap();
            let lost = losing_states(&spec).unwrap();
            proptest::prop_assert!(win.iter().zip(&lost).all(|(w, l)| w != l), "the dual fixpoint is not the complement");
            for semantics in [InitSemantics::Default, InitSemantics::Robotics] {
                let realizable = solve(&spec, semantics).unwrap();
                let strategy = synthesize(&spec, semantics).unwrap();
                let counter = counter_synthesize(&spec, semantics).unwrap();
                proptest::prop_assert_eq!(realizable, strategy.is_some());
                proptest::prop_assert_eq!(realizable, counter.is_none());
                if let Some(strategy) = strategy {
                    let checked = crate::check::check(&spec, &strategy, semantics);
                    proptest::prop_assert!(checked.is_ok(), "{:?}: {}", semantics, checked.unwrap_err());
                    if let Some(u) = (0..strategy.nodes.len()).find(|&u| !strategy.nodes[u].successors.is_empty()) {
                        let mut broken = strategy.clone();
                        broken.nodes[u].successors.pop();
                        proptest::prop_assert!(crate::check::check(&spec, &broken, semantics).is_err());
                    }
                }
                if let Some(counter) = counter {
                    let checked = crate::check::check(&spec, &counter, semantics);
                    proptest::prop_assert!(checked.is_ok(), "{:?}: {}\n{}", semantics, checked.unwrap_err(), counter.to_text());
                    // (Removing a node's only response could leave a legitimate trap.)
                    if let Some(u) = (0..counter.nodes.len()).find(|&u| counter.nodes[u].successors.len() > 1) {
                        let mut broken = counter.clone();
                        broken.nodes[u].successors.pop();
                        proptest::prop_assert!(crate::check::check(&spec, &broken, semantics).is_err());
                    }
                }
            }
        }

        /// The symbolic BDD engine against this brute-force solver: same winning region, same
        /// verdict under both semantics, and its strategies pass the independent checker.
        #[test]
        fn symbolic_engine_agrees_with_brute_force(
            spec in arb_spec(),
        ) {
            use crate::symbolic::{Options, Solver};
            let win = winning_states(&spec).unwrap();
            let order = spec.state_order();
            for semantics in [InitSemantics::Default, InitSemantics::Robotics] {
                let options = Options { semantics, exact_winning_region: true, ..Options::default() };
                let solver = Solver::new(&spec, &options).unwrap();
                proptest::prop_assert_eq!(solver.realizable(), solve(&spec, semantics).unwrap());
                for (index, &w) in win.iter().enumerate() {
                    let mut values = vec![false; spec.variables.len()];
                    for (k, &v) in order.iter().enumerate() {
                        values[v] = index >> k & 1 == 1;
                    }
                    proptest::prop_assert_eq!(solver.is_winning(&values), w, "state {}", index);
                }
                if let Some(strategy) = solver.strategy(&spec).unwrap() {
                    let checked = crate::check::check(&spec, &strategy, semantics);
                    proptest::prop_assert!(checked.is_ok(), "{:?}: {}", semantics, checked.unwrap_err());
                }
                if let Some(counter) = solver.counter_strategy(&spec).unwrap() {
                    let checked = crate::check::check(&spec, &counter, semantics);
                    proptest::prop_assert!(checked.is_ok(), "{:?}: {}\n{}", semantics, checked.unwrap_err(), counter.to_text());
                }
            }
        }
    }
}
