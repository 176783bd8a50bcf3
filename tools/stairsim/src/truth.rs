//! Ground truth: what really happened, for scoring and plots. Never fed to an algorithm.

use serde::Serialize;

use crate::sensors::pitch_roll;
use crate::vehicle::{Phase, Vehicle};

/// The truth at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Truth {
    pub t: f64,
    /// Position of O in S, m.
    pub x: f64,
    pub y: f64,
    pub z: f64,
    /// Heading theta: yaw in the support plane (the flight's plane on the stairs), rad, CCW positive.
    /// This is the paper's theta (what the laser and vision measure and what the gravity torque
    /// depends on). `yaw_zyx` is the ZYX Euler yaw of the same attitude (atan2(R10, R00)).
    pub heading: f64,
    pub yaw_zyx: f64,
    pub yaw_rate: f64,
    /// Pitch (nose up) and roll (left side up), rad.
    pub pitch: f64,
    pub roll: f64,
    /// Ground speed along body x, m/s.
    pub speed: f64,
    /// Perpendicular distances from O to the left and right walls, m.
    pub d_left: f64,
    pub d_right: f64,
    pub phase: Phase,
    /// Fraction of the flight climbed: x / x_last_nosing (0 at the first riser, 1 at the last nosing).
    pub progress: f64,
    pub arm: f64,
    pub track_speed: [f64; 2],
    pub wall_contacts: u32,
}

impl Truth {
    pub fn of(v: &Vehicle) -> Self {
        let s = &v.state;
        let r = v.orientation();
        let (pitch, roll) = pitch_roll(&r);
        let m = r.matrix();
        let stairs = v.staircase();
        let (d_left, d_right) = stairs.wall_distances(s.y);
        Self {
            t: v.time(),
            x: s.x,
            y: s.y,
            z: s.z,
            heading: s.theta,
            yaw_zyx: m[(1, 0)].atan2(m[(0, 0)]),
            yaw_rate: s.omega,
            pitch,
            roll,
            speed: s.v,
            d_left,
            d_right,
            phase: v.phase(),
            progress: s.x / stairs.last_nosing_x(),
            arm: s.arm,
            track_speed: s.track_speed,
            wall_contacts: v.wall_contacts(),
        }
    }

    /// ln(d_L / d_R): positive when the robot is right of the centre line.
    pub fn ln_dl_dr(&self) -> f64 {
        (self.d_left.max(1e-3) / self.d_right.max(1e-3)).ln()
    }
}
