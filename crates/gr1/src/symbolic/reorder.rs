//! Dynamic variable reordering: Rudell's sifting on blocks of adjacent levels, built on
//! `oxidd-reorder`'s swap of two adjacent levels.
//!
//! The encoding keeps every spec variable's unprimed and primed copies next to each other
//! (a block of two levels, unprimed on top), so priming stays a shift by one level; sifting
//! therefore moves whole blocks. Each block in turn (largest first) is moved through every
//! position, towards the nearer end first, and put back where the diagram was smallest (at
//! most [`MAX_SIFTED_BLOCKS`] blocks per pass). A direction is abandoned once the diagram
//! grows past `max_growth` times the best size seen, once the nodes on the side the block
//! moves away from (which no later swap in that direction changes) already reach the best
//! size, and whenever it would come close to the manager's capacity (a level swap that runs
//! out of nodes aborts the process, so we never let it). A pass reports its net effect as
//! block swaps, so that [`undo`] can take it back when its order turns out to make the
//! fixpoint's work larger (see `Encoding::reorder_now`).

use oxidd::{HasLevel, LevelNo, Manager};
use oxidd_core::LevelView;
use std::time::Instant;

/// Limits of one sifting pass.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SiftLimits {
    /// Stop moving a block in a direction once the size exceeds this factor times the best.
    pub max_growth: f64,
    /// Never let the node count pass this (a safe fraction of the manager's capacity).
    pub hard_cap: usize,
    /// Give up (leaving a valid, possibly partly improved order) at this instant (the user's
    /// time limit).
    pub deadline: Option<Instant>,
    /// Give up once the swaps have touched this many nodes (the sum, over the swaps, of the
    /// nodes of the two blocks swapped): a budget in work, not in time, so that the order
    /// reached — and with it every strategy extracted — does not depend on the machine's
    /// speed or load.
    pub budget: u64,
}

/// What a sifting pass did.
#[derive(Debug)]
pub(crate) struct Sifted {
    /// Live nodes before the pass.
    pub before: usize,
    /// Live nodes after it.
    pub after: usize,
    /// Work spent, in the units of [`SiftLimits::budget`].
    pub spent: u64,
    /// The pass's net effect as block swaps: `p` swaps the blocks at positions p and p + 1.
    /// Applied in order to the order before the pass, they give the order after it; in
    /// reverse ([`undo`]) they give back the order before.
    pub swaps: Vec<u32>,
}

/// A pass sifts at most this many blocks, the largest (CUDD's `siftMaxVar`): every block
/// sifted costs a look at every level whatever it moves (the node count, the bound of its
/// first move, a collection), which the work budget does not see, so a pass over all the
/// blocks is quadratic in their number (10,000 variables: 10⁸ level looks).
const MAX_SIFTED_BLOCKS: usize = 1000;

/// Sifts blocks of `block` adjacent levels.
pub(crate) fn sift<M>(m: &mut M, block: u32, limits: SiftLimits) -> Sifted
where
    M: Manager,
    M::InnerNode: HasLevel,
{
    m.reorder(|m| {
        m.gc();
        let before = m.num_inner_nodes();
        let levels = m.num_levels();
        let blocks = levels / block;
        let mut swaps = Vec::new();
        if blocks < 2 {
            return Sifted {
                before,
                after: before,
                spent: 0,
                swaps,
            };
        }
        let mut spent: u64 = 0;
        let out_of_budget = |spent: u64| {
            spent >= limits.budget || limits.deadline.is_some_and(|d| Instant::now() >= d)
        };
        let block_size = |m: &M, b: u32| -> usize {
            (0..block)
                .map(|k| level_len(m, b * block + k))
                .sum::<usize>()
        };
        // Blocks are identified by the variable at their top level.
        let mut todo: Vec<(usize, u32)> = (0..blocks)
            .map(|b| (block_size(m, b), m.level_to_var(b * block)))
            .filter(|&(s, _)| s > 0)
            .collect();
        todo.sort_by_key(|&(s, _)| std::cmp::Reverse(s));
        todo.truncate(MAX_SIFTED_BLOCKS);
        for (_, var) in todo {
            if out_of_budget(spent) {
                break;
            }
            let start = m.var_to_level(var) / block;
            let mut pos = start;
            // The node count, kept up to date from the two blocks each swap changes (a swap
            // touches no other level; `num_inner_nodes` would lock every level per step).
            let mut size = m.num_inner_nodes();
            let mut best = size;
            let mut best_pos = pos;
            let down_first = blocks - 1 - pos < pos;
            for phase in 0..2 {
                let down = (phase == 0) == down_first;
                // Lower bound on the size at any position further on: the nodes on the
                // side the block moves away from (levels a swap does not involve keep their
                // nodes, and the blocks the moving one has passed stay put from then on).
                let mut bound: usize = if down {
                    (0..pos).map(|b| block_size(m, b)).sum()
                } else {
                    (pos + 1..blocks).map(|b| block_size(m, b)).sum()
                };
                loop {
                    if out_of_budget(spent) || bound >= best {
                        break;
                    }
                    let next = if down {
                        if pos + 1 >= blocks {
                            break;
                        }
                        pos + 1
                    } else {
                        if pos == 0 {
                            break;
                        }
                        pos - 1
                    };
                    let upper = pos.min(next);
                    // A swap at most adds twice the nodes of the levels involved.
                    let touched = pair_size(m, upper, block);
                    if size + 2 * touched > limits.hard_cap {
                        break;
                    }
                    spent += touched as u64;
                    swap_blocks(m, upper, block);
                    pos = next;
                    let (moved, passed) = if down {
                        (block_size(m, upper + 1), block_size(m, upper))
                    } else {
                        (block_size(m, upper), block_size(m, upper + 1))
                    };
                    size = size - touched + moved + passed;
                    bound += passed;
                    debug_assert_eq!(size, m.num_inner_nodes());
                    if size < best {
                        best = size;
                        best_pos = pos;
                    }
                    if size as f64 > best as f64 * limits.max_growth {
                        break;
                    }
                }
            }
            // Back to the best position (sizes on the way were all seen, so within the cap).
            while pos < best_pos {
                swap_blocks(m, pos, block);
                pos += 1;
            }
            while pos > best_pos {
                swap_blocks(m, pos - 1, block);
                pos -= 1;
            }
            // The block's net move, from `start` to `best_pos`.
            if best_pos > start {
                swaps.extend(start..best_pos);
            } else {
                swaps.extend((best_pos..start).rev());
            }
            m.gc();
        }
        Sifted {
            before,
            after: m.num_inner_nodes(),
            spent,
            swaps,
        }
    })
}

/// Applies the block `swaps` in reverse, which takes the order back to where it was before
/// they were made (a swap of two adjacent blocks is its own inverse). When the diagram
/// could pass `hard_cap` nodes on the way, the swaps undone so far are made again (their
/// sizes were just seen), and the result is `false`: the order is then as it was on entry.
pub(crate) fn undo<M>(m: &mut M, swaps: &[u32], block: u32, hard_cap: usize) -> bool
where
    M: Manager,
    M::InnerNode: HasLevel,
{
    m.reorder(|m| {
        m.gc();
        let mut size = m.num_inner_nodes();
        for (done, &p) in swaps.iter().rev().enumerate() {
            // A swap at most adds twice the nodes of the levels involved.
            let touched = pair_size(m, p, block);
            if size + 2 * touched > hard_cap {
                apply(m, &swaps[swaps.len() - done..], block);
                return false;
            }
            swap_blocks(m, p, block);
            size = size - touched + pair_size(m, p, block);
        }
        true
    })
}

/// Applies `swaps` in order (to take back an [`undo`]: the sizes on the way are the ones
/// it saw).
pub(crate) fn redo<M>(m: &mut M, swaps: &[u32], block: u32)
where
    M: Manager,
    M::InnerNode: HasLevel,
{
    m.reorder(|m| {
        m.gc();
        apply(m, swaps, block)
    });
}

/// Makes the block `swaps` in order (inside `Manager::reorder`).
fn apply<M>(m: &M, swaps: &[u32], block: u32)
where
    M: Manager,
    M::InnerNode: HasLevel,
{
    for &p in swaps {
        swap_blocks(m, p, block);
    }
}

/// Nodes of the blocks at positions `p` and `p + 1`.
fn pair_size<M: Manager>(m: &M, p: u32, block: u32) -> usize {
    (p * block..(p + 2) * block).map(|l| level_len(m, l)).sum()
}

fn level_len<M: Manager>(m: &M, level: LevelNo) -> usize {
    LevelView::len(&m.level(level))
}

/// Swaps the block at block position `p` with the one below it.
fn swap_blocks<M>(m: &M, p: u32, block: u32)
where
    M: Manager,
    M::InnerNode: HasLevel,
{
    let base = p * block;
    // Bubble each level of the lower block up past the upper block.
    for j in 0..block {
        let mut l = base + block + j;
        while l > base + j {
            // SAFETY: called inside `Manager::reorder` on a manager we hold exclusively
            // (`sift` takes `&mut M`); no other operation runs concurrently.
            unsafe { oxidd_reorder::level_down(m, l - 1) };
            l -= 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oxidd::bcdd::BCDDFunction;
    use oxidd::{BooleanFunction, Function, ManagerRef};

    /// ⋁ᵢ aᵢ ∧ bᵢ over the order a₀ … a₃ b₀ … b₃ (exponential; pairing aᵢ with bᵢ makes it
    /// linear), with the manager's order as the variable at each level.
    fn badly_ordered() -> (oxidd::bcdd::BCDDManagerRef, BCDDFunction) {
        let mref = oxidd::bcdd::new_manager(1 << 16, 1 << 10, 1);
        // Operations lock the manager themselves: only the variables are made under the lock.
        let (vars, mut f) = mref.with_manager_exclusive(|m| {
            let vars: Vec<BCDDFunction> = m
                .add_vars(8)
                .map(|v| BCDDFunction::var(m, v).unwrap())
                .collect();
            (vars, BCDDFunction::f(m))
        });
        for i in 0..4 {
            f = f.or(&vars[i].and(&vars[4 + i]).unwrap()).unwrap();
        }
        (mref, f)
    }

    fn order(mref: &oxidd::bcdd::BCDDManagerRef) -> Vec<oxidd::VarNo> {
        mref.with_manager_shared(|m| (0..m.num_levels()).map(|l| m.level_to_var(l)).collect())
    }

    fn truth_table(f: &BCDDFunction) -> Vec<bool> {
        (0u32..256)
            .map(|bits| f.eval((0..8).map(|v| (v, bits >> v & 1 == 1))))
            .collect()
    }

    /// [`badly_ordered`], its order, and one sifting pass over it (levels sifted singly).
    fn sifted() -> (
        oxidd::bcdd::BCDDManagerRef,
        BCDDFunction,
        Vec<oxidd::VarNo>,
        Sifted,
    ) {
        let (mref, f) = badly_ordered();
        let start = order(&mref);
        let limits = SiftLimits {
            max_growth: 2.0,
            hard_cap: 1 << 15,
            deadline: None,
            budget: u64::MAX,
        };
        let pass = mref.with_manager_exclusive(|m| sift(m, 1, limits));
        (mref, f, start, pass)
    }

    /// A sift's swaps, undone, give back the order before it, and redone the order after
    /// it; the function never changes.
    #[test]
    fn undo_and_redo_move_between_the_two_orders() {
        let (mref, f, start, pass) = sifted();
        let table = truth_table(&f);
        assert!(pass.after < pass.before, "{pass:?}");
        let sifted = order(&mref);
        assert_ne!(sifted, start);
        assert!(mref.with_manager_exclusive(|m| undo(m, &pass.swaps, 1, 1 << 15)));
        assert_eq!(order(&mref), start);
        assert_eq!(
            f.node_count(),
            pass.before + 1,
            "inner nodes and the terminal"
        );
        mref.with_manager_exclusive(|m| redo(m, &pass.swaps, 1));
        assert_eq!(order(&mref), sifted);
        assert_eq!(truth_table(&f), table);
    }

    /// An undo that would pass the cap leaves the order as it found it.
    #[test]
    fn undo_over_the_cap_changes_nothing() {
        let (mref, f, _, pass) = sifted();
        let sifted = order(&mref);
        // Room for the sifted diagram, not for the way back to the exponential one.
        let cap = pass.after + 4;
        assert!(!mref.with_manager_exclusive(|m| undo(m, &pass.swaps, 1, cap)));
        assert_eq!(order(&mref), sifted);
        assert_eq!(f.node_count(), pass.after + 1);
    }
}
