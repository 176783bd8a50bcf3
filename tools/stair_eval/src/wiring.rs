//! The glue between the libraries, in one place: perception results to estimator updates and
//! centering observations, the estimate to the controller's attitude, the laser's wall ahead.
//!
//! These functions take and return only the libraries' own types (no simulator type appears), so
//! the perception, estimator and controller processes can call exactly the same functions on what
//! they receive over shared memory. Times are seconds on one clock; "stamp" is the time an
//! observation is fused at (its sample's time when late measurements are handled, its arrival
//! otherwise).

use controller::{Attitude, CentreObservation, WallAhead};
use estimator::{
    AttitudeEstimate, HeadingMeasurement, HeadingModel, HeadingSource, TiltMeasurement, TiltObservation,
    TrackMotion,
};
use perception::laser::LaserWalls;
use perception::vision::StairEdges;

/// The laser's heading as an estimator update. The scan plane is the body plane, and the walls'
/// lines are the flight's directions seen in it: the [`HeadingModel::BodyPlane`] measurement.
pub fn laser_heading(walls: &LaserWalls, stamp_s: f64) -> HeadingMeasurement {
    HeadingMeasurement {
        t: stamp_s,
        heading_rad: walls.heading_rad,
        variance_rad2: walls.heading_variance_rad2,
        source: HeadingSource::Laser,
        model: HeadingModel::BodyPlane,
    }
}

/// The vision heading as an estimator update: stair edges run along the staircase's y axis in a
/// plane parallel to the body, which is again the [`HeadingModel::BodyPlane`] measurement.
pub fn vision_heading(edges: &StairEdges, stamp_s: f64) -> HeadingMeasurement {
    HeadingMeasurement {
        t: stamp_s,
        heading_rad: edges.heading_rad,
        variance_rad2: edges.heading_variance_rad2,
        source: HeadingSource::Vision,
        model: HeadingModel::BodyPlane,
    }
}

/// An inclinometer reading (pitch nose up, roll left side up, rad) as an estimator update.
pub fn tilt_measurement(pitch_rad: f64, roll_rad: f64, sigma_rad: f64, stamp_s: f64) -> TiltMeasurement {
    TiltMeasurement {
        t: stamp_s,
        observation: TiltObservation::Angles {
            pitch_rad,
            roll_rad,
            variance_rad2: sigma_rad * sigma_rad,
        },
    }
}

/// An inclinometer reading taken at `measured_s` as an estimator update for `stamp_s`, with the
/// tracks' acceleration taken out of it and fused at `stamp_s` less the fluid's lag (estimator.toml
/// `[motion]`, [`TrackMotion::inclinometer_measurement`], which the estimator process calls too);
/// returns whether it was compensated.
pub fn compensated_tilt_measurement(
    motion: &TrackMotion,
    pitch_rad: f64,
    roll_rad: f64,
    sigma_rad: f64,
    measured_s: f64,
    stamp_s: f64,
) -> (TiltMeasurement, bool) {
    motion.inclinometer_measurement(
        measured_s,
        stamp_s,
        pitch_rad,
        roll_rad,
        sigma_rad * sigma_rad,
        stair_config::robot::GRAVITY,
    )
}

/// A drive report (track speeds, m/s, at `t`) into the tracks' motion, with the body rates the
/// estimate implies from the latest raw gyro sample (for the turn's part).
pub fn push_track_feedback(
    motion: &mut TrackMotion,
    t: f64,
    left_m_s: f64,
    right_m_s: f64,
    raw_gyro_rad_s: [f64; 3],
    estimate: Option<&AttitudeEstimate>,
) -> Result<(), estimator::Rejection> {
    motion.push_report(
        t,
        left_m_s,
        right_m_s,
        raw_gyro_rad_s,
        estimate.map(|e| e.gyro_bias_rad_s),
    )
}

/// ln(d_L / d_R) from the laser, when both side walls were seen.
pub fn laser_centre(walls: &LaserWalls) -> Option<f64> {
    walls
        .centre_ratio()
        .filter(|r| r.is_finite() && *r > 0.0)
        .map(f64::ln)
}

/// ln(d_L / d_R) from vision, when both walls' contacts were seen.
pub fn vision_centre(edges: &StairEdges) -> Option<f64> {
    edges
        .centre_ratio()
        .filter(|r| r.is_finite() && *r > 0.0)
        .map(f64::ln)
}

/// The heading the controller acts on: the support-plane yaw, i.e. the direction of the
/// staircase's y axis seen in the body's x-y plane (the same quantity laser and vision measure and
/// the gravity torque depends on), not the ZYX yaw of the estimate, which differs on a slope by
/// `atan(tan(theta) / cos(alpha))`.
pub fn body_plane_heading(est: &AttitudeEstimate) -> Option<f64> {
    estimator::update::predicted_heading(&est.q, HeadingModel::BodyPlane)
}

/// The controller's attitude input from the estimate at `now_s`: heading as [`body_plane_heading`],
/// pitch from the estimate, yaw rate = the latest gyro z rate less the estimated bias.
pub fn controller_attitude(est: &AttitudeEstimate, gyro_z_rad_s: f64, now_s: f64) -> Option<Attitude> {
    let heading_rad = body_plane_heading(est)?;
    Some(Attitude {
        pitch_rad: est.pitch_rad,
        heading_rad,
        yaw_rate_rad_s: gyro_z_rad_s - est.gyro_bias_rad_s.z,
        age_s: (now_s - est.t).max(0.0),
    })
}

/// A value with the time it is stamped at, for ages at the controller's step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped<T> {
    pub stamp_s: f64,
    pub value: T,
}

impl<T: Copy> Stamped<T> {
    pub fn new(stamp_s: f64, value: T) -> Self {
        Self { stamp_s, value }
    }

    pub fn age(&self, now_s: f64) -> f64 {
        (now_s - self.stamp_s).max(0.0)
    }
}

/// The model-based algorithm's centre observation, as the controller process chooses it: the
/// laser's ln(d_L/d_R) when its latest scan saw both walls (millimetre ranges to both walls), else
/// vision's when its latest frame saw both walls' contacts.
pub fn model_based_centre(laser: Option<Stamped<f64>>, vision: Option<Stamped<f64>>) -> Option<Stamped<f64>> {
    laser.or(vision)
}

/// The centering observation at `now_s`.
pub fn centre_observation(c: &Stamped<f64>, now_s: f64) -> CentreObservation {
    CentreObservation {
        ln_ratio: c.value,
        age_s: c.age(now_s),
    }
}

/// The wall-ahead observation at `now_s`.
pub fn wall_ahead(w: &Stamped<f64>, now_s: f64) -> WallAhead {
    WallAhead {
        distance_m: w.value,
        age_s: w.age(now_s),
    }
}
