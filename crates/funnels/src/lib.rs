pub mod dynamics;
pub mod funnel;
pub mod poly;
pub mod sos;
pub mod trajectory;
