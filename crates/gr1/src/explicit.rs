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
//! States are numbered by their bits: bit k of a state index is the value of the k-th
//! variable of [`Spec::state_order`] (inputs first, then outputs).
//!
//! The cost is about 2^(2n) formula evaluations for n variables, plus the fixpoint over all
//! stored transitions, so it is meant for specs of up to ~10 variables; more than 16 are
//! refused. ρe is evaluated with the primed outputs false: it must not mention them (the
//! parsers enforce this).

use crate::spec::{InitSemantics, Node, NodeId, Spec};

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
    let ni = game.ni;
    let outputs = 1usize << (game.n - ni);
    Ok(match semantics {
        InitSemantics::Default => (0..1usize << ni).all(|x| {
            // θe reads only inputs: evaluate it at (x, y = 0).
            !game.env_init[x]
                || (0..outputs).any(|y| {
                    let s = x | (y << ni);
                    game.sys_init[s] && win[s]
                })
        }),
        InitSemantics::Robotics => {
            (0..game.states).all(|s| !(game.env_init[s] && game.sys_init[s]) || win[s])
        }
    })
}

/// The system's winning region: entry s is whether the system wins from state s (bit k of s
/// = the k-th variable of [`Spec::state_order`]), regardless of the initial conditions.
pub fn winning_states(spec: &Spec) -> Result<Vec<bool>, TooLarge> {
    Ok(Game::build(spec)?.winning())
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

    fn winning(&self) -> Vec<bool> {
        let mut z = vec![true; self.states];
        loop {
            let mut z_next = vec![true; self.states];
            for j in 0..self.guarantees {
                let mut y = vec![false; self.states];
                loop {
                    let mut y_next = vec![false; self.states];
                    for i in 0..self.assumptions {
                        let mut x = vec![true; self.states];
                        loop {
                            let x_next = self.cpre(|t| {
                                (t.sys >> j & 1 == 1 && z[t.target])
                                    || y[t.target]
                                    || (t.env >> i & 1 == 0 && x[t.target])
                            });
                            if x_next == x {
                                break;
                            }
                            x = x_next;
                        }
                        for (a, b) in y_next.iter_mut().zip(&x) {
                            *a |= *b;
                        }
                    }
                    if y_next == y {
                        break;
                    }
                    y = y_next;
                }
                for (a, b) in z_next.iter_mut().zip(&y) {
                    *a &= *b;
                }
            }
            if z_next == z {
                return z;
            }
            z = z_next;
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
        assert_eq!(both("[INPUT]\nx\n[OUTPUT]\ny\n[SYS_TRANS]\n0\n"), (false, false));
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
        assert_eq!(both(&format!("{two}[ENV_TRANS]\n! & a' b'\n")), (true, true));
        // But if u needs both inputs at once and the environment keeps them exclusive, no.
        let exclusive = "[INPUT]\na\nb\n[OUTPUT]\nu\n[SYS_TRANS]\n| ! u' & a' b'\n\
                         [ENV_TRANS]\n! & a' b'\n[ENV_LIVENESS]\na'\nb'\n[SYS_LIVENESS]\nu'\n";
        assert_eq!(both(exclusive), (false, false));
    }

    #[test]
    fn too_large() {
        let names: String = (0..17).map(|k| format!("v{k}\n")).collect();
        let s = spec(&format!("[INPUT]\n{names}"));
        assert!(matches!(solve(&s, InitSemantics::Default), Err(TooLarge(_))));
        assert!(winning_states(&s).is_err());
    }
}
