//! GR(1) synthesis for dynabs, usable on its own as a slugs-compatible engine.
//!
//! - [`spec`]: the typed specification (variables, a formula DAG, six sections);
//! - [`parse`]: `.slugsin` and `.structuredslugs` parsers, errors with file, line and column;
//! - [`strategy`]: explicit strategies (Mealy machines with the goal counter as memory) and
//!   counter-strategies, with slugs' JSON and text layouts.

pub mod check;
pub mod error;
pub mod explicit;
pub mod parse;
pub mod spec;
pub mod strategy;
pub mod symbolic;
pub mod write;

pub use error::ParseError;
pub use spec::{InitSemantics, Spec};
