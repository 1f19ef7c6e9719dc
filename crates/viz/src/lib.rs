//! Writers of pictures and graphs: DOT of explicit strategies (this module), SVG of maps,
//! funnels and closed-loop runs.

pub mod dot;
pub mod plot;
pub mod svg;
