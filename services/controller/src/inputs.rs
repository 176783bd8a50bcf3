//! The controller's inputs for one step, as plain values, and the checks they must pass.
//!
//! The caller (the controller process, or the simulator's in-process mode) gathers the latest value
//! of each input and passes its age at the time of the step; the controller has no clock of its own.

use crate::centering::CentreObservation;
use crate::rejection::Rejection;

/// The attitude estimate the heading controller acts on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// Pitch, nose up positive, rad (climbing the flight: about +alpha).
    pub pitch_rad: f64,
    /// Heading theta relative to the staircase's x axis, CCW positive, rad. Model-based algorithm:
    /// the estimator's; baseline: vision's (see [`crate::baseline`]).
    pub heading_rad: f64,
    /// Yaw rate omega_veh, CCW positive, rad/s: the estimator's bias-corrected gyro z rate.
    pub yaw_rate_rad_s: f64,
    /// How old the estimate is at the step's time, s.
    pub age_s: f64,
}

/// The wall ahead at the top of the flight, as the laser sees it (a segment perpendicular to travel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallAhead {
    /// Distance from the laser to the wall along the direction of travel, m (the controller moves it
    /// by its own commanded forward speed times `age_s`).
    pub distance_m: f64,
    pub age_s: f64,
}

/// Everything one control step needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    /// Step time, s (monotonic; any origin).
    pub time_s: f64,
    pub attitude: Option<Attitude>,
    /// The latest ln(d_L/d_R) (laser or vision), if any.
    pub centre: Option<CentreObservation>,
    pub wall_ahead: Option<WallAhead>,
}

/// The limits the attitude is checked against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeLimits {
    pub max_age_s: f64,
    pub max_abs_heading_rad: f64,
    pub max_abs_yaw_rate_rad_s: f64,
}

/// Wraps an angle into [-pi, pi).
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
}

/// The attitude, with its heading wrapped into [-pi, pi), or why it cannot be used.
pub fn check_attitude(a: Option<&Attitude>, lim: &AttitudeLimits) -> Result<Attitude, Rejection> {
    let a = a.ok_or(Rejection::AttitudeMissing)?;
    let values = [a.pitch_rad, a.heading_rad, a.yaw_rate_rad_s, a.age_s];
    if !values.iter().all(|v| v.is_finite()) || a.age_s < 0.0 {
        return Err(Rejection::AttitudeNotFinite);
    }
    if a.age_s > lim.max_age_s {
        return Err(Rejection::AttitudeStale);
    }
    if a.pitch_rad.abs() > std::f64::consts::FRAC_PI_2 {
        return Err(Rejection::PitchOutOfRange);
    }
    let heading_rad = wrap_angle(a.heading_rad);
    if heading_rad.abs() > lim.max_abs_heading_rad {
        return Err(Rejection::HeadingOutOfRange);
    }
    if a.yaw_rate_rad_s.abs() > lim.max_abs_yaw_rate_rad_s {
        return Err(Rejection::YawRateOutOfRange);
    }
    Ok(Attitude { heading_rad, ..*a })
}

/// The wall-ahead distance if it is finite, inside `(0, max_range_m]` and not older than `max_age_s`.
pub fn check_wall(w: &WallAhead, max_range_m: f64, max_age_s: f64) -> Result<f64, Rejection> {
    if !w.distance_m.is_finite() || !w.age_s.is_finite() || w.age_s < 0.0 {
        Err(Rejection::WallAheadNotFinite)
    } else if w.distance_m <= 0.0 || w.distance_m > max_range_m {
        Err(Rejection::WallAheadOutOfRange)
    } else if w.age_s > max_age_s {
        Err(Rejection::WallAheadStale)
    } else {
        Ok(w.distance_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: AttitudeLimits = AttitudeLimits {
        max_age_s: 0.1,
        max_abs_heading_rad: 0.8,
        max_abs_yaw_rate_rad_s: 3.0,
    };

    fn att(pitch: f64, heading: f64, rate: f64, age: f64) -> Attitude {
        Attitude {
            pitch_rad: pitch,
            heading_rad: heading,
            yaw_rate_rad_s: rate,
            age_s: age,
        }
    }

    #[test]
    fn each_bad_attitude_has_its_reason() {
        let cases = [
            (att(f64::NAN, 0.0, 0.0, 0.0), Rejection::AttitudeNotFinite),
            (att(0.0, f64::INFINITY, 0.0, 0.0), Rejection::AttitudeNotFinite),
            (att(0.0, 0.0, 0.0, -0.01), Rejection::AttitudeNotFinite),
            (att(0.0, 0.0, 0.0, 0.2), Rejection::AttitudeStale),
            (att(2.0, 0.0, 0.0, 0.0), Rejection::PitchOutOfRange),
            (att(0.0, 1.0, 0.0, 0.0), Rejection::HeadingOutOfRange),
            (att(0.0, 0.0, -4.0, 0.0), Rejection::YawRateOutOfRange),
        ];
        for (a, why) in cases {
            assert_eq!(check_attitude(Some(&a), &LIM), Err(why), "{a:?}");
        }
        assert_eq!(check_attitude(None, &LIM), Err(Rejection::AttitudeMissing));
    }

    #[test]
    fn heading_is_wrapped_before_the_range_check() {
        let tau = std::f64::consts::TAU;
        let ok = check_attitude(Some(&att(0.4, 0.1 + tau, 0.0, 0.0)), &LIM).unwrap();
        assert!((ok.heading_rad - 0.1).abs() < 1e-12);
        assert!((wrap_angle(-0.1 - 2.0 * tau) + 0.1).abs() < 1e-12);
    }

    #[test]
    fn wall_ahead_checks() {
        let w = |d, a| WallAhead {
            distance_m: d,
            age_s: a,
        };
        assert_eq!(check_wall(&w(2.0, 0.1), 8.0, 0.5), Ok(2.0));
        assert_eq!(
            check_wall(&w(f64::NAN, 0.1), 8.0, 0.5),
            Err(Rejection::WallAheadNotFinite)
        );
        assert_eq!(
            check_wall(&w(0.0, 0.1), 8.0, 0.5),
            Err(Rejection::WallAheadOutOfRange)
        );
        assert_eq!(
            check_wall(&w(9.0, 0.1), 8.0, 0.5),
            Err(Rejection::WallAheadOutOfRange)
        );
        assert_eq!(check_wall(&w(2.0, 0.6), 8.0, 0.5), Err(Rejection::WallAheadStale));
    }
}
