//! The mission pipeline of dynabs as a library: load a mission, run Algorithm 1 with verified
//! funnels ([`plan`]), keep the controller library on disk ([`funnel_file`], the shared
//! [`journal`]), re-check a library without trusting it ([`verify`]), simulate the closed
//! loop ([`simulate`]), explain an unrealizable outcome ([`explain`]) and report ([`report`],
//! [`pictures`]). [`run::run`] is the main job end to end. The binary `dynabs` and the Python
//! module are thin layers over it.
//!
//! Invariant: every file this crate writes goes through [`output`] (atomic, never over an
//! input, interruption only between writes), and every file it reads through `files` (bounded,
//! errors naming the cause); nothing read from a file is used before it is re-validated.

pub mod bench;
pub mod compose;
pub mod cover;
pub mod error;
pub mod explain;
pub mod funnel_file;
pub mod grid;
pub mod journal;
pub mod mission;
pub mod output;
pub mod pictures;
pub mod plan;
pub mod report;
pub mod run;
pub mod simulate;
pub mod verify;

pub use error::{checked, read_text, Error};
pub use mission::Mission;
pub use plan::{Cache, Log, PlanOptions};
pub use run::{Plan, RunOptions};
