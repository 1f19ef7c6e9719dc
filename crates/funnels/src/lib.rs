//! Atomic controllers for dynabs (DeCastro, Raman, Kress-Gazit, ICRA 2015, Sec. II-D, IV-A,
//! IV-B.2): for a transition r_i → r_j a nominal trajectory, TVLQR along it, and a funnel
//! V(t, x̃) = x̃ᵀS(t)x̃ ≤ ρ(t) certified by SOS programs (clarabel) over whole knot intervals, every slice
//! inside the allowed regions, the outlet inside the target; a Monte Carlo cross-check of every
//! funnel; sequential composition (entry windows and exact ellipsoid containment,
//! Definition 4.1); coverage funnels (LQR-trees, [`cover`]), which make reactive composition
//! (Definition 4.2) dense; funnel trees where one entry window cannot cover a
//! contract ([`tree`]); the minimal funnel of problem (5) and the invariant Π̂_inv
//! of eq. (6); funnel construction as a pure, serializable job ([`job`]).
//!
//! Entry point: [`FunnelBuilder`]. The crate knows nothing about GR(1).
//!
//! What is proved for a returned funnel, for the unicycle with its disturbance bound
//! (‖(w_x, w_y)‖ ≤ d_v, |w_ω| ≤ d_ω, [`Disturbance`]) and for **every time t**, not only at
//! knots ([`proof`]):
//! - V̇ ≤ ρ̇ on {V = ρ(t)} for every disturbance within the bound, V = ξᵀS_b(t)ξ in the nominal's
//!   body frame with S_b and ρ linear between knots, the law u = u₀ − K_kξ with one body-frame
//!   gain per knot interval: one SOS program per interval (a multiplier shared by both ends;
//!   the condition is affine in the interval's time), the true unicycle dynamics through the
//!   cubic Taylor forms of sin and cos plus their Lagrange remainders, the disturbance through
//!   AM–GM terms the program chooses; the certificate is re-validated from its own numbers;
//! - the input never saturates on any slice of any interval (so the certificate, written for
//!   the unsaturated law, is the closed loop's);
//! - every slice, at every time (the slices swept between grid points), lies inside the
//!   allowed regions minus obstacles; the outlet inside the target;
//! - the entry window covers the start contract (sequential composition, [`entry`]).
//!
//! [`Funnel::prove`] re-checks all of this from a funnel's stored numbers without an SDP
//! (about 2 ms a funnel): a funnel read from a file is never trusted without it. Not bounded
//! rigorously: floating-point rounding (a relative margin of 1e-9 is kept); the Monte Carlo
//! check is sampled, not a proof.

pub mod builder;
pub mod cover;
pub mod dynamics;
pub mod entry;
pub mod funnel;
pub mod job;
pub mod pass;
pub mod plan;
pub mod poly;
pub mod proof;
pub mod sos;
pub mod trajectory;
pub mod tree;
pub mod verify;

pub use builder::{
    Funnel, FunnelBuilder, FunnelFailure, MinimalFunnel, RegionIdx, Settings, Start,
};
pub use cover::{CoverBudget, CoverGrowth, Covering, Join};
pub use dynamics::{
    wrap_angle, Control, Disturbance, Dynamics, Gain, LinearSystem, SpeedTracking, Unicycle,
};
pub use funnel::{Ellipsoid, McReport, Slice};
pub use job::{FunnelJob, JobContext, JobOutcome};
pub use verify::ProofReport;
