//! Atomic controllers for dynabs (DeCastro, Raman, Kress-Gazit, ICRA 2015, Sec. II-D, IV-A,
//! IV-B.2): for a transition r_i → r_j a nominal trajectory, TVLQR along it, and a funnel
//! V(t, x̃) = x̃ᵀS(t)x̃ ≤ ρ(t) certified by SOS programs (clarabel) at time knots, every slice
//! inside the allowed regions, the outlet inside the target; a Monte Carlo cross-check of every
//! funnel; sequential composition (entry windows and exact ellipsoid containment,
//! Definition 4.1); what reactive composition (Definition 4.2) is built from — inner tubes,
//! bridges and takeovers ([`tube`]); funnel trees where one entry window cannot cover a
//! contract ([`tree`]); the minimal funnel of problem (5) and the invariant Π̂_inv
//! of eq. (6); a persistent cache.
//!
//! Entry point: [`FunnelBuilder`]. The crate knows nothing about GR(1).
//!
//! What is proved for a returned funnel (ρ linear between knots t_k):
//! - at both ends of every knot interval, V̇ ≤ ρ̇ on {V = ρ} for the true unicycle dynamics
//!   (cubic Taylor form plus a rigorous remainder bound; SOS with an S-procedure multiplier,
//!   the numerical certificate validated a posteriori, see [`sos`]);
//! - the TVLQR input never saturates on the funnel at any grid point (so the certificate,
//!   written for the unsaturated law, applies to the saturated one);
//! - every grid-point slice's xy-projection is inside the allowed regions minus obstacles,
//!   the outlet inside the target.
//!
//! Not proved: the decrease condition *between* knot ends (checked by the Monte Carlo run at
//! every grid time), and geometry between grid points (10 ms apart).

pub mod builder;
pub mod cache;
pub mod dynamics;
pub mod entry;
pub mod funnel;
pub mod pass;
pub mod plan;
pub mod poly;
pub mod proof;
pub mod sos;
pub mod trajectory;
pub mod tree;
pub mod tube;
pub mod verify;

pub use builder::{
    Funnel, FunnelBuilder, FunnelFailure, MinimalFunnel, RegionIdx, Settings, Start,
};
pub use dynamics::{wrap_angle, Disturbance, Dynamics, LinearSystem, Unicycle};
pub use funnel::{Ellipsoid, McReport, Slice};
pub use tube::Tube;
