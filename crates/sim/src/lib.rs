//! Closed-loop simulation: the high-level strategy picks controllers, the controllers drive the
//! continuous robot, the robot's position decides the completion propositions, a script (or a
//! random process that respects the assumptions) sets the sensors, and a runtime monitor
//! reports every violation of the spec's safety, of a funnel, or of a region invariant.
//!
//! - [`events`]: environment event scripts (`events.toml`);
//! - [`run`]: the executor and the monitor;
//! - [`funnel`]: verified funnels as the executor's atomic controllers.

pub mod events;
pub mod funnel;
pub mod run;
