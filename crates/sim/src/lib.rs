//! Closed-loop simulation: the high-level strategy picks controllers, the controllers drive the
//! continuous robot, the robot's position decides the completion propositions, a script (or a
//! random process that respects the assumptions) sets the sensors, and a runtime monitor
//! reports every violation of the spec's safety, of a funnel, or of a region invariant.
//!
//! - [`executor`]: the executor, what a real robot runs: pose and sensors in, (v, ω) out;
//! - [`monitor`]: the runtime monitor, which checks what the executor did;
//! - [`run`]: the simulation loop ([`run::simulate_into`]) and the shared types;
//! - [`plant`]: the simulated unicycle with its disturbance;
//! - [`events`]: environment event scripts (`events.toml`);
//! - [`funnel`]: verified funnels as the executor's atomic controllers.

pub mod events;
pub mod executor;
pub mod funnel;
pub mod monitor;
pub mod plant;
mod rules;
pub mod run;
mod world;
