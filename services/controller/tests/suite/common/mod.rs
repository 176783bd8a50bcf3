//! Shared helpers of the integration tests: the real config files and the continuous plant model.
#![allow(dead_code)]

use controller::{ControllerParams, HeadingModel};
use nalgebra::Vector2;
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;

pub fn robot() -> RobotModel {
    ConfigDir::discover(None).unwrap().load("robot.toml").unwrap()
}

pub fn params() -> ControllerParams {
    ConfigDir::discover(None)
        .unwrap()
        .load(controller::CONFIG_FILE)
        .unwrap()
}

pub fn params_at(rate_hz: f64) -> ControllerParams {
    ControllerParams { rate_hz, ..params() }
}

pub fn model(p: &ControllerParams) -> HeadingModel {
    HeadingModel::new(&robot(), p.stair_inclination_deg.to_radians())
}

/// One RK4 step of the continuous linear model with u and tau_d held.
pub fn rk4(m: &HeadingModel, x: &Vector2<f64>, u: f64, tau_d: f64, h: f64) -> Vector2<f64> {
    let f = |x: &Vector2<f64>| m.derivative(x, u, tau_d);
    let k1 = f(x);
    let k2 = f(&(x + k1 * (h / 2.0)));
    let k3 = f(&(x + k2 * (h / 2.0)));
    let k4 = f(&(x + k3 * h));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

/// Integrate the continuous model over `period` with `substeps` RK4 steps (u held: a zero-order hold).
pub fn integrate(
    m: &HeadingModel,
    x: &Vector2<f64>,
    u: f64,
    tau_d: f64,
    period: f64,
    substeps: usize,
) -> Vector2<f64> {
    let h = period / substeps as f64;
    (0..substeps).fold(*x, |x, _| rk4(m, &x, u, tau_d, h))
}

/// The period a controller with `p` runs at on the configured robot (a whole number of gyro
/// periods).
pub fn period(p: &ControllerParams) -> f64 {
    p.period_s(robot().sensors.gyro.rate_hz)
}
