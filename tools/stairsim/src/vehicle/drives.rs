//! One track's motor drive (paper eqs. 23-25): a PD velocity loop on the motor speed, a motor whose
//! torque follows the loop's demand with a first-order lag (the ~20 ms rise time), torque and speed
//! limits, and a set-point ramp at the allowed acceleration — all from `robot.toml`.
//!
//! The drive produces a motor torque; what the track does with it (the force on the ground and the
//! track's own speed, which differs from the ground speed by the slip) is integrated by
//! `vehicle::dynamics`, because the track speed is coupled to the ground through traction.

use stair_config::robot::RobotModel;

/// Drive constants in track units (m, m/s, N), derived once from the robot model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveModel {
    /// Motor rad/s per track m/s: n_g / r_s.
    pub motor_per_track: f64,
    pub kp: f64,
    pub kd: f64,
    pub lag_s: f64,
    pub max_torque: f64,
    pub max_speed: f64,
    pub max_accel: f64,
}

impl DriveModel {
    pub fn new(robot: &RobotModel) -> Self {
        Self {
            motor_per_track: robot.tracks.gear_ratio / robot.tracks.sprocket_radius_m,
            kp: robot.motor.kp_nm_per_rad_s,
            kd: robot.motor.kd_nm_s_per_rad_s,
            lag_s: robot.motor.lag_s,
            max_torque: robot.motor.max_torque_nm,
            max_speed: robot.tracks.max_speed_m_s,
            max_accel: robot.tracks.max_accel_m_s2,
        }
    }

    /// Track force per N m of motor torque (n_g / r_s, paper eq. 29).
    pub fn force_per_torque(&self) -> f64 {
        self.motor_per_track
    }
}

/// State of one drive.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackDrive {
    /// The ramped set-point the loop tracks, m/s of track.
    pub setpoint: f64,
    /// Motor torque after the lag, N m.
    pub torque: f64,
    last_error: f64,
}

impl TrackDrive {
    /// Advance the drive by `dt` given the commanded track speed and the measured track speed
    /// (the motor encoder sees the track, not the ground). Returns the motor torque for this step.
    pub fn step(&mut self, m: &DriveModel, command: f64, track_speed: f64, dt: f64) -> f64 {
        let target = if command.is_finite() {
            command.clamp(-m.max_speed, m.max_speed)
        } else {
            0.0
        };
        let max_dv = m.max_accel * dt;
        self.setpoint += (target - self.setpoint).clamp(-max_dv, max_dv);
        let error = (self.setpoint - track_speed) * m.motor_per_track;
        let demand = m.kp * error + m.kd * (error - self.last_error) / dt;
        self.last_error = error;
        let demand = demand.clamp(-m.max_torque, m.max_torque);
        self.torque += (demand - self.torque) * (dt / m.lag_s).min(1.0);
        self.torque
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> DriveModel {
        DriveModel {
            motor_per_track: 12.0 / 0.045,
            kp: 0.006,
            kd: 0.0,
            lag_s: 0.02,
            max_torque: 1.0,
            max_speed: 2.0,
            max_accel: 4.0,
        }
    }

    #[test]
    fn setpoint_is_ramped_and_limited() {
        let m = model();
        let mut d = TrackDrive::default();
        d.step(&m, 5.0, 0.0, 0.1);
        assert!((d.setpoint - 0.4).abs() < 1e-12, "4 m/s^2 for 0.1 s");
        for _ in 0..100 {
            d.step(&m, 5.0, 0.0, 0.1);
        }
        assert_eq!(d.setpoint, 2.0);
        d.step(&m, f64::NAN, 0.0, 0.1);
        assert!(d.setpoint < 2.0, "a non-finite command is treated as stop");
    }

    #[test]
    fn torque_lags_and_saturates() {
        let m = model();
        let mut d = TrackDrive {
            setpoint: 1.0,
            ..Default::default()
        };
        let t1 = d.step(&m, 1.0, 0.0, 0.001);
        assert!(t1 > 0.0 && t1 < 0.1, "first-order lag: {t1}");
        for _ in 0..500 {
            d.step(&m, 1.0, 0.0, 0.001);
        }
        assert!((d.torque - 1.0).abs() < 1e-6, "saturated at max torque");
    }
}
