//! The simulated robot: the unicycle x' = v cos θ + w_x, y' = v sin θ + w_y, θ' = ω + w_ω
//! under a command held over the step and an additive disturbance (w_x, w_y, w_ω) held with
//! it ([`funnels::Disturbance`]). The executor never calls it: a real robot moves itself.

use crate::executor::Command;
use funnels::{Dynamics, Unicycle};
use nalgebra::DVector;

/// The pose after `command.dt` from `pose` under `command` and the disturbance `w`: exact for
/// the turn rate ω + w_ω held over the step (the unicycle's closed form), the drift
/// (w_x, w_y) added.
pub fn integrate(pose: [f64; 3], command: Command, w: [f64; 3]) -> [f64; 3] {
    let robot = Unicycle::new(command.v, f64::INFINITY);
    let x = DVector::from_column_slice(&pose);
    let u = DVector::from_element(1, command.omega + w[2]);
    let next = robot.step(&x, &u, command.dt);
    [
        next[0] + w[0] * command.dt,
        next[1] + w[1] * command.dt,
        next[2],
    ]
}
