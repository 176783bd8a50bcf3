//! The robot as its engineers know it (`config/robot.toml`): body, tracks, motors, arms and the
//! mounting and data-sheet figures of every sensor.
//!
//! The heading controller builds its model from these numbers, and the simulator uses the same
//! numbers as its plant, so a change to the robot is made in one place. What only the simulator may
//! know (disturbance levels, staircase truth, sensor imperfections beyond the data sheet) lives in
//! the simulator's scenario files instead, out of every algorithm's reach.

use serde::Deserialize;

use crate::{Validate, Validator};

/// Standard gravity, m/s^2.
pub const GRAVITY: f64 = 9.80665;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotModel {
    pub body: Body,
    pub tracks: Tracks,
    pub motor: Motor,
    pub arms: Arms,
    pub sensors: Sensors,
    pub drives: Drives,
}

/// The chassis (paper section 2.1: about 20 kg, 60 x 50 x 17 cm).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Body {
    pub mass_kg: f64,
    pub length_m: f64,
    pub width_m: f64,
    pub height_m: f64,
    /// I_z: yaw moment of inertia about the vertical axis through the centre of rotation O.
    pub yaw_inertia_kg_m2: f64,
    /// d_CG: longitudinal distance from the centre of rotation O (below, behind) to the centre of gravity.
    pub cg_to_rotation_centre_m: f64,
    /// Height of the centre of gravity above the track contact plane.
    pub cg_height_m: f64,
}

/// The two main tracks (paper: 7.5 cm wide, 1 cm cleats every 4 cm).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tracks {
    /// b: distance between the track centre lines.
    pub separation_m: f64,
    pub width_m: f64,
    /// L: length of track in contact with the ground (on stairs, the span over the nosings).
    pub contact_length_m: f64,
    pub cleat_height_m: f64,
    pub cleat_pitch_m: f64,
    /// r_s: radius of the sprocket driving the track.
    pub sprocket_radius_m: f64,
    /// n_g: motor revolutions per sprocket revolution.
    pub gear_ratio: f64,
    /// mu: lateral resistance coefficient of the tracks on the stair nosings (turning resistance).
    pub lateral_resistance_coeff: f64,
    /// Top track speed on flat ground (paper: about 2.0 m/s).
    pub max_speed_m_s: f64,
    /// Largest track acceleration the drives are allowed to command.
    pub max_accel_m_s2: f64,
}

/// Each track's motor and its drive's velocity loop (paper eqs. 23-25).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// k_p of the drive's PD velocity loop, N m per rad/s of motor speed error (= k_mc, eq. 25).
    pub kp_nm_per_rad_s: f64,
    /// k_d of the drive's PD velocity loop, N m s per rad/s.
    pub kd_nm_s_per_rad_s: f64,
    /// tau: first-order lag of the motor (paper: rise time about 20 ms).
    pub lag_s: f64,
    /// Motor torque limit.
    pub max_torque_nm: f64,
}

/// The front arms (flippers).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arms {
    pub length_m: f64,
    /// Arm angle used to get onto the first step (positive: raised forward, above the body plane).
    pub forward_angle_deg: f64,
    /// Arm angle on the flight (flat, for traction).
    pub flat_angle_deg: f64,
    pub max_rate_deg_s: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensors {
    pub gyro: Gyro,
    pub tilt: Tilt,
    pub laser: Laser,
    pub camera: Camera,
}

/// Three Systron-Donner QRS11 rate gyros on a CAN board.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gyro {
    pub rate_hz: f64,
    pub range_deg_s: f64,
    /// Angle random walk (white rate noise density), deg/s/sqrt(Hz).
    pub noise_density_deg_s_rt_hz: f64,
    /// Bias random walk, deg/s/sqrt(s).
    pub bias_random_walk_deg_s_rt_s: f64,
    /// Bias at power-on, 1-sigma, deg/s.
    pub initial_bias_sigma_deg_s: f64,
    /// LSB of the board's 16-bit rate words, deg/s.
    pub resolution_deg_s: f64,
    /// CAN node id of the gyro board.
    pub can_node_id: u8,
}

/// The TCM2-50's 2-axis electrolytic inclinometer (serial).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tilt {
    pub rate_hz: f64,
    pub range_deg: f64,
    pub noise_deg: f64,
    /// Settling time constant of the electrolyte.
    pub lag_s: f64,
    pub baud: u32,
}

/// The SICK LMS-200, scanning in the plane perpendicular to the robot's vertical axis.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Laser {
    pub beams: u16,
    pub resolution_deg: f64,
    pub max_range_m: f64,
    pub accuracy_m: f64,
    /// Serial rate after the bring-up (the scan rate follows from it).
    pub baud: u32,
    /// Mounting: forward of the centre of rotation, and above the track plane.
    pub forward_m: f64,
    pub height_m: f64,
}

/// The forward-looking 640x480 B/W camera (pinhole model).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    pub width_px: u32,
    pub height_px: u32,
    pub rate_hz: f64,
    pub focal_length_px: f64,
    /// Mounting: forward of O, above the track plane, and pitched down from the body's x axis.
    pub forward_m: f64,
    pub height_m: f64,
    pub pitch_down_deg: f64,
}

/// The two CiA 402 motor drives on the CAN bus (profile velocity mode), one per track.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drives {
    /// CANopen node ids of the left and right track's drive.
    pub left_node_id: u8,
    pub right_node_id: u8,
    /// Motor speed of one count of the drives' velocity objects (0x60FF target, 0x606C actual), rpm.
    pub velocity_unit_rpm: f64,
}

impl RobotModel {
    /// Weight W = m g.
    pub fn weight_n(&self) -> f64 {
        self.body.mass_kg * GRAVITY
    }

    /// Drive velocity counts (0x60FF / 0x606C) per m/s of track speed: track speed over the
    /// sprocket radius is sprocket rad/s, times the gear ratio motor rad/s, in rpm over the unit.
    /// The drives and their emulation in the simulator convert with this one factor.
    pub fn drive_counts_per_m_s(&self) -> f64 {
        let motor_rad_s = self.tracks.gear_ratio / self.tracks.sprocket_radius_m;
        motor_rad_s * 60.0 / (2.0 * core::f64::consts::PI) / self.drives.velocity_unit_rpm
    }
}

impl Validate for RobotModel {
    fn validate(&self, v: &mut Validator) {
        v.section("body", &self.body);
        v.section("tracks", &self.tracks);
        v.section("motor", &self.motor);
        v.section("arms", &self.arms);
        v.section("sensors", &self.sensors);
        v.section("drives", &self.drives);
        v.ensure(
            "tracks.separation_m",
            self.tracks.separation_m <= self.body.width_m,
            "the tracks cannot be further apart than the body is wide",
        );
    }
}

impl Validate for Drives {
    fn validate(&self, v: &mut Validator) {
        v.range_int("left_node_id", self.left_node_id, 1, 127);
        v.range_int("right_node_id", self.right_node_id, 1, 127);
        v.ensure(
            "right_node_id",
            self.right_node_id != self.left_node_id,
            "the two drives need different node ids",
        );
        v.range("velocity_unit_rpm", self.velocity_unit_rpm, 1e-3, 100.0);
    }
}

impl Validate for Body {
    fn validate(&self, v: &mut Validator) {
        v.range("mass_kg", self.mass_kg, 1.0, 500.0);
        v.range("length_m", self.length_m, 0.1, 3.0);
        v.range("width_m", self.width_m, 0.1, 3.0);
        v.range("height_m", self.height_m, 0.05, 2.0);
        v.range("yaw_inertia_kg_m2", self.yaw_inertia_kg_m2, 0.01, 500.0);
        v.range("cg_to_rotation_centre_m", self.cg_to_rotation_centre_m, 0.0, 1.0);
        v.range("cg_height_m", self.cg_height_m, 0.0, 1.0);
    }
}

impl Validate for Tracks {
    fn validate(&self, v: &mut Validator) {
        v.range("separation_m", self.separation_m, 0.05, 3.0);
        v.range("width_m", self.width_m, 0.01, 0.5);
        v.range("contact_length_m", self.contact_length_m, 0.05, 3.0);
        v.range("cleat_height_m", self.cleat_height_m, 0.0, 0.1);
        v.range("cleat_pitch_m", self.cleat_pitch_m, 0.005, 0.5);
        v.range("sprocket_radius_m", self.sprocket_radius_m, 0.005, 0.5);
        v.range("gear_ratio", self.gear_ratio, 1.0, 1000.0);
        v.range(
            "lateral_resistance_coeff",
            self.lateral_resistance_coeff,
            0.0,
            2.0,
        );
        v.range("max_speed_m_s", self.max_speed_m_s, 0.05, 10.0);
        v.range("max_accel_m_s2", self.max_accel_m_s2, 0.05, 50.0);
    }
}

impl Validate for Motor {
    fn validate(&self, v: &mut Validator) {
        v.range("kp_nm_per_rad_s", self.kp_nm_per_rad_s, 1e-6, 100.0);
        v.range("kd_nm_s_per_rad_s", self.kd_nm_s_per_rad_s, 0.0, 100.0);
        v.range("lag_s", self.lag_s, 0.001, 0.2);
        v.range("max_torque_nm", self.max_torque_nm, 0.001, 1000.0);
    }
}

impl Validate for Arms {
    fn validate(&self, v: &mut Validator) {
        v.range("length_m", self.length_m, 0.05, 2.0);
        v.range("forward_angle_deg", self.forward_angle_deg, -90.0, 90.0);
        v.range("flat_angle_deg", self.flat_angle_deg, -90.0, 90.0);
        v.range("max_rate_deg_s", self.max_rate_deg_s, 1.0, 720.0);
    }
}

impl Validate for Sensors {
    fn validate(&self, v: &mut Validator) {
        v.section("gyro", &self.gyro);
        v.section("tilt", &self.tilt);
        v.section("laser", &self.laser);
        v.section("camera", &self.camera);
    }
}

impl Validate for Gyro {
    fn validate(&self, v: &mut Validator) {
        v.range("rate_hz", self.rate_hz, 10.0, 2000.0);
        v.range("range_deg_s", self.range_deg_s, 10.0, 2000.0);
        v.range(
            "noise_density_deg_s_rt_hz",
            self.noise_density_deg_s_rt_hz,
            0.0,
            1.0,
        );
        v.range(
            "bias_random_walk_deg_s_rt_s",
            self.bias_random_walk_deg_s_rt_s,
            0.0,
            1.0,
        );
        v.range(
            "initial_bias_sigma_deg_s",
            self.initial_bias_sigma_deg_s,
            0.0,
            10.0,
        );
        v.range("resolution_deg_s", self.resolution_deg_s, 1e-5, 1.0);
        v.range_int("can_node_id", self.can_node_id, 1, 127);
    }
}

impl Validate for Tilt {
    fn validate(&self, v: &mut Validator) {
        v.range("rate_hz", self.rate_hz, 0.5, 100.0);
        v.range("range_deg", self.range_deg, 5.0, 90.0);
        v.range("noise_deg", self.noise_deg, 0.0, 5.0);
        v.range("lag_s", self.lag_s, 0.0, 2.0);
        v.ensure(
            "baud",
            STANDARD_BAUDS.contains(&self.baud),
            format!("{} is not a standard rate", self.baud),
        );
    }
}

impl Validate for Laser {
    fn validate(&self, v: &mut Validator) {
        v.ensure(
            "beams",
            matches!(self.beams, 181 | 361 | 401 | 721),
            format!("{} is not an LMS-200 variant (181, 361, 401 or 721)", self.beams),
        );
        v.range("resolution_deg", self.resolution_deg, 0.25, 1.0);
        v.range("max_range_m", self.max_range_m, 1.0, 80.0);
        v.range("accuracy_m", self.accuracy_m, 0.0, 0.1);
        v.ensure(
            "baud",
            matches!(self.baud, 9600 | 19200 | 38400 | 500_000),
            format!(
                "{} is not an LMS-200 rate (9600, 19200, 38400, 500000)",
                self.baud
            ),
        );
        v.range("forward_m", self.forward_m, -1.0, 1.0);
        v.range("height_m", self.height_m, 0.0, 1.0);
    }
}

impl Validate for Camera {
    fn validate(&self, v: &mut Validator) {
        v.range_int("width_px", self.width_px, 16, 4096);
        v.range_int("height_px", self.height_px, 16, 4096);
        v.range("rate_hz", self.rate_hz, 0.5, 120.0);
        v.range("focal_length_px", self.focal_length_px, 50.0, 10000.0);
        v.range("forward_m", self.forward_m, -1.0, 1.0);
        v.range("height_m", self.height_m, 0.0, 1.0);
        v.range("pitch_down_deg", self.pitch_down_deg, -45.0, 90.0);
    }
}

const STANDARD_BAUDS: [u32; 8] = [1200, 2400, 4800, 9600, 19200, 38400, 57600, 115_200];
