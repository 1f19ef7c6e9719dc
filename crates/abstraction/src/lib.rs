//! The controlled discrete abstraction of dynabs and its GR(1) encoding, after DeCastro,
//! Raman and Kress-Gazit, "Dynamics-driven adaptive abstraction for reactive high-level
//! mission and motion planning" (ICRA 2015), Sec. II-C, III and IV-B.
//!
//! - [`model`]: [`ControlledAbstraction`] S_r = (𝒳_c, 𝒴, δ_r, Π_inv), the topology graph,
//!   conditioned invariants Π̂_inv and removed transitions (the planner's adaptation API);
//! - [`encode`]: the formulas (2), (3), (4), (7), (8) and [`ControlledAbstraction::encode`];
//! - [`lang`]: the mission language over region names, sensors and actions ([`MissionSpec`]);
//!
//! ```
//! use abstraction::{ControlledAbstraction, MissionSpec, RegionId};
//! let edge = (RegionId::new(0), RegionId::new(1));
//! let abs = ControlledAbstraction::topology(["r1", "r2"], &[edge]).unwrap();
//! let mission = MissionSpec::parse("m.spec", "\
//! guarantees:
//!   always eventually r1
//!   always eventually r2
//! ", &abs).unwrap();
//! let spec = abs.encode(&mission).unwrap();
//! let text = gr1::write::slugsin(&spec);
//! assert!(text.contains("[ENV_LIVENESS]"));
//! ```

pub mod encode;
pub mod error;
pub mod lang;
pub mod layout;
pub mod model;

pub use encode::{
    activation_name, Encoding, Formula, Part, RegionVars, Vars, AUTO_BINARY_FROM, HEADING_BITS,
    REGION_BITS,
};
pub use error::MissionError;
pub use lang::{Form, MissionSpec, Side};
pub use layout::{Layout, Slots};
pub use model::{
    AbstractionError, Adaptation, AdaptationKind, ControlledAbstraction, Memory, RegionId,
    RegionRef, RegionSet, Transition,
};
