//! Shared test fixtures: the project's robot and scenario, and simple autonomies.
#![allow(dead_code)]

use stair_config::ConfigDir;
use stair_config::robot::RobotModel;
use stairsim::sensors::gyro::GyroSample;
use stairsim::sensors::tilt::TiltSample;
use stairsim::{Autonomy, Command, Scenario};

pub fn config() -> ConfigDir {
    ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"))
}

pub fn robot() -> RobotModel {
    config().load("robot.toml").unwrap()
}

pub fn scenario() -> Scenario {
    config().load("scenarios/paper_staircase.toml").unwrap()
}

/// The scenario with every disturbance off and a perfect start.
pub fn quiet_scenario() -> Scenario {
    let mut s = scenario();
    s.start.lateral_sigma_m = 0.0;
    s.start.heading_sigma_deg = 0.0;
    let d = &mut s.disturbance;
    d.yaw_torque.std_at_ref_nm = 0.0;
    d.nosing_kick.yaw_impulse_std_at_ref_nm_s = 0.0;
    d.nosing_kick.bump_height_at_ref_m = 0.0;
    d.roll.std_at_ref_deg = 0.0;
    s
}

/// Equal track speeds, arms forward until on the flight, then flat; stop when the tilt levels out
/// after having been on the slope. Uses only the tilt sensor (like the paper's climb sequence).
#[derive(Debug, Default)]
pub struct OpenLoop {
    pub speed: f64,
    pub on_slope: bool,
    pub levelled: bool,
    pub tilt: Option<TiltSample>,
    pub gyro_z_integral: f64,
    pub last_gyro_t: f64,
    pub flat_after_s: f64,
    pub slope_since: Option<f64>,
}

impl OpenLoop {
    pub fn new(speed: f64) -> Self {
        Self {
            speed,
            flat_after_s: 1.5,
            ..Default::default()
        }
    }
    fn arm(&self, t: f64) -> f64 {
        match self.slope_since {
            Some(t0) if t - t0 > self.flat_after_s => 0.0,
            _ => 35f64.to_radians(),
        }
    }
    fn sequence(&mut self, t: f64) {
        if let Some(s) = self.tilt {
            let pitch = s.pitch_rad.to_degrees();
            if pitch > 15.0 && self.slope_since.is_none() {
                self.slope_since = Some(t);
                self.on_slope = true;
            }
            if self.on_slope && self.slope_since.is_some_and(|t0| t - t0 > 3.0) && pitch.abs() < 5.0 {
                self.levelled = true;
            }
        }
    }
}

impl Autonomy for OpenLoop {
    fn command_period_s(&self) -> Option<f64> {
        Some(1.0 / 30.0)
    }
    fn on_tilt(&mut self, _t: f64, s: &TiltSample) {
        self.tilt = Some(*s);
    }
    fn on_gyro(&mut self, t: f64, s: &GyroSample) {
        self.gyro_z_integral += s.rate_rad_s[2] * (t - self.last_gyro_t);
        self.last_gyro_t = t;
    }
    fn command(&mut self, t: f64) -> Command {
        self.sequence(t);
        let v = if self.levelled { 0.0 } else { self.speed };
        Command {
            left_m_s: v,
            right_m_s: v,
            arm_rad: self.arm(t),
        }
    }
}

/// A proportional heading-and-centering controller on integrated gyro yaw and a perfect heading
/// reference at start (for sanity checks of the plant, not a product algorithm).
#[derive(Debug)]
pub struct Proportional {
    pub base: OpenLoop,
    pub k_heading: f64,
}

impl Autonomy for Proportional {
    fn command_period_s(&self) -> Option<f64> {
        Some(1.0 / 30.0)
    }
    fn on_tilt(&mut self, t: f64, s: &TiltSample) {
        self.base.on_tilt(t, s);
    }
    fn on_gyro(&mut self, t: f64, s: &GyroSample) {
        self.base.on_gyro(t, s);
    }
    fn command(&mut self, t: f64) -> Command {
        let mut c = self.base.command(t);
        let turn = -self.k_heading * self.base.gyro_z_integral * 0.425 / 2.0;
        c.left_m_s -= turn;
        c.right_m_s += turn;
        c
    }
}
