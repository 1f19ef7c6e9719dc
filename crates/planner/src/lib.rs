//! Algorithm 1 of the paper: synthesize a strategy on the abstraction, implement every
//! transition it uses with an atomic controller, adapt the abstraction where that fails, and
//! re-synthesize — reusing every controller already verified.
//!
//! - [`walk`]: which transitions (predecessor, region, action) a strategy uses — the work list
//!   of atomCtrl(𝒜);
//! - [`algorithm`]: the loop itself, generic over how controllers are built.

pub mod algorithm;
pub mod walk;
