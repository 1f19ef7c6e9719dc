//! Algorithm 1 of the paper: synthesize a strategy on the abstraction, implement every
//! transition it uses with an atomic controller, adapt the abstraction where that fails, and
//! re-synthesize — reusing every controller already verified.
//!
//! - [`walk`]: which transitions (predecessor, region, action) a strategy uses — the work list
//!   of atomCtrl(𝒜);
//! - [`algorithm`]: the loop itself, generic over how controllers are built;
//! - [`funnel_impl`]: the controller builder of `dynabs run`: verified funnels;
//! - [`library`]: re-checking a controller library without trusting it (`dynabs verify`).

pub mod algorithm;
pub mod funnel_impl;
pub mod library;
pub mod walk;
