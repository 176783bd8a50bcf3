//! Going past the paper: the tracks' own acceleration, known from their measured speed
//! (`sensors/motor_feedback`), subtracted from the tilt reading.
//!
//! The TCM2 is a fluid pendulum: it reads the direction of the specific force `f = g ẑ + a`, so a
//! robot that speeds up by 1 m/s² reads 5.8° of extra pitch. Most of a climb's acceleration is the
//! tracks' own: driving off, the landing slow-down, speed corrections, and the pitch-up onto the
//! flight, where the body turns about y while moving (`ω × v`). All of it follows from the speed
//! the drives report, `v = (v_L + v_R)/2` along body x, and the gyro rates:
//! `a_B = v̇ x̂ + ω × (v x̂) = (v̇, ω_z v, −ω_y v)`. What it leaves out (slip between track and
//! ground, the bumps of the nosings) is left to the filter's velocity state and its noise.
//!
//! The fluid settles with a first-order lag τ (robot.toml `sensors.tilt.lag_s`). For the climb's
//! slow changes (the pitch-up onto the flight takes a second or two) a first-order lag reads like a
//! delay of τ: the reading says where gravity was τ ago, so it is fused at its time less τ
//! ([`TrackMotion::reading_time`], `motion.delay_by_lag`); fused at its own time, the pitch-up at
//! 20°/s read 2° low, and the filter carried that for seconds onto the flight. For the same reason
//! what the reading carries is the LAGGED acceleration; subtracting the raw one would add the
//! difference. The lag is
//! applied here too: the speed's difference quotient between reports, low-passed with the same τ
//! (the low-pass also smooths the drives' velocity quantum, 0.4 mm/s per 10 ms cycle). The
//! acceleration is kept for a second, so a tilt sample is compensated with the value at the time it
//! was taken, not at its arrival.
//!
//! Deterministic and clock-free like the rest of the crate: every input carries its time.

use std::collections::VecDeque;

use nalgebra::Vector3;

use crate::measurement::{TiltMeasurement, TiltObservation};
use crate::params::MotionSettings;
use crate::status::Rejection;

/// How far back accelerations are kept for tilt samples that arrive late (the TCM2's word spends
/// about 30 ms on its 9600 baud line; a second is far beyond any delay that is fused).
const KEEP_S: f64 = 1.0;
/// Entries kept at most, whatever the feedback rate (100 Hz CAN cycle: 100 per second).
const KEEP_MAX: usize = 512;

/// A tilt reading with the tracks' acceleration removed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compensated {
    pub pitch_rad: f64,
    pub roll_rad: f64,
    /// Variance to add to the reading's own (rad²): the part of the subtracted acceleration that
    /// may be wrong (`motion.residual_fraction`).
    pub extra_variance_rad2: f64,
    /// The acceleration that was removed, body frame, m/s².
    pub acceleration_m_s2: Vector3<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Lowpass {
    t: f64,
    speed: f64,
    /// The lagged body acceleration, m/s².
    accel_lp: Vector3<f64>,
}

/// The tracks' acceleration as the tilt sensor feels it, from the drives' speed reports.
#[derive(Debug, Clone)]
pub struct TrackMotion {
    settings: MotionSettings,
    state: Option<Lowpass>,
    /// (time, lagged body acceleration) of the recent feedback samples, oldest first.
    recent: VecDeque<(f64, Vector3<f64>)>,
}

impl TrackMotion {
    pub fn new(settings: MotionSettings) -> Self {
        Self {
            settings,
            state: None,
            recent: VecDeque::with_capacity(KEEP_MAX + 1),
        }
    }

    pub fn settings(&self) -> &MotionSettings {
        &self.settings
    }

    /// The time a tilt reading taken at `measured_s` is fused at: less the fluid's lag when
    /// `motion.delay_by_lag` (module docs).
    pub fn reading_time(&self, measured_s: f64) -> f64 {
        if self.settings.delay_by_lag {
            measured_s - self.settings.tilt_lag_s
        } else {
            measured_s
        }
    }

    /// One drive report: the left and right track speeds (m/s) at `t` (s), and the body rates then
    /// (rad/s, bias removed) for the turn's part. A report that is not finite or not later than the
    /// last is refused and changes nothing; one after a silence longer than
    /// `motion.max_feedback_age_s` restarts the low-pass (nothing is known of the speed between).
    pub fn push(
        &mut self,
        t: f64,
        left_m_s: f64,
        right_m_s: f64,
        rates_rad_s: [f64; 3],
    ) -> Result<(), Rejection> {
        let rates = Vector3::from(rates_rad_s);
        if !(t.is_finite()
            && left_m_s.is_finite()
            && right_m_s.is_finite()
            && rates.iter().all(|x| x.is_finite()))
        {
            return Err(Rejection::NonFinite);
        }
        let speed = 0.5 * (left_m_s + right_m_s);
        let centripetal = Vector3::new(0.0, rates.z * speed, -rates.y * speed);
        let tau = self.settings.tilt_lag_s;
        let next = match self.state {
            Some(s) if t <= s.t => return Err(Rejection::TimeNotIncreasing),
            Some(s) if t - s.t <= self.settings.max_feedback_age_s => {
                let dt = t - s.t;
                let mut accel = Vector3::new((speed - s.speed) / dt, 0.0, 0.0);
                if self.settings.centripetal {
                    accel += centripetal;
                }
                let a = if tau > 0.0 { 1.0 - (-dt / tau).exp() } else { 1.0 };
                let accel_lp = s.accel_lp + (accel - s.accel_lp) * a;
                self.recent.push_back((t, accel_lp));
                Lowpass { t, speed, accel_lp }
            }
            _ => {
                // The first report, or one after a silence: at rest as far as is known.
                self.recent.clear();
                self.recent.push_back((t, Vector3::zeros()));
                Lowpass {
                    t,
                    speed,
                    accel_lp: Vector3::zeros(),
                }
            }
        };
        self.state = Some(next);
        while self.recent.len() > KEEP_MAX || self.recent.front().is_some_and(|(t0, _)| t - t0 > KEEP_S) {
            self.recent.pop_front();
        }
        Ok(())
    }

    /// The lagged body acceleration at `t` (the latest report at or before it), m/s²; `None` when
    /// no report is that recent (`motion.max_feedback_age_s`) or `t` is older than those kept.
    pub fn acceleration_at(&self, t: f64) -> Option<Vector3<f64>> {
        if !t.is_finite() {
            return None;
        }
        let i = self.recent.partition_point(|(t0, _)| *t0 <= t + 1e-9);
        let &(t0, a) = self.recent.get(i.checked_sub(1)?)?;
        (t - t0 <= self.settings.max_feedback_age_s).then_some(a)
    }

    /// A drive report as [`TrackMotion::push`] takes it, the body rates from the latest raw gyro
    /// sample less the estimated bias (`None`: no estimate yet, zero bias).
    pub fn push_report(
        &mut self,
        t: f64,
        left_m_s: f64,
        right_m_s: f64,
        raw_gyro_rad_s: [f64; 3],
        bias_rad_s: Option<Vector3<f64>>,
    ) -> Result<(), Rejection> {
        let b = bias_rad_s.unwrap_or_else(Vector3::zeros);
        let rates = [0, 1, 2].map(|k| raw_gyro_rad_s[k] - b[k]);
        self.push(t, left_m_s, right_m_s, rates)
    }

    /// An inclinometer reading (pitch, roll, rad, with `variance_rad2` each) taken at `measured_s`
    /// as the filter's tilt measurement: the tracks' acceleration at `measured_s` taken out when a
    /// recent drive report allows (its residual added to the variance), fused at
    /// [`TrackMotion::reading_time`] of `stamp_s` (the time the caller fuses it at: its measured
    /// time, or its arrival where late fusion is off). Returns whether it was compensated. What the
    /// estimator process and the fast-mode stack both call.
    pub fn inclinometer_measurement(
        &self,
        measured_s: f64,
        stamp_s: f64,
        pitch_rad: f64,
        roll_rad: f64,
        variance_rad2: f64,
        gravity: f64,
    ) -> (TiltMeasurement, bool) {
        let (pitch, roll, var, compensated) = match self.compensate(measured_s, pitch_rad, roll_rad, gravity)
        {
            Some(c) => (
                c.pitch_rad,
                c.roll_rad,
                variance_rad2 + c.extra_variance_rad2,
                true,
            ),
            None => (pitch_rad, roll_rad, variance_rad2, false),
        };
        let m = TiltMeasurement {
            t: self.reading_time(stamp_s),
            observation: TiltObservation::Angles {
                pitch_rad: pitch,
                roll_rad: roll,
                variance_rad2: var,
            },
        };
        (m, compensated)
    }

    /// The reading (pitch, roll of the specific force, rad) taken at `t` with the tracks'
    /// acceleration removed; `None` when there is no recent feedback or the compensation is off.
    pub fn compensate(&self, t: f64, pitch_rad: f64, roll_rad: f64, gravity: f64) -> Option<Compensated> {
        if !self.settings.enabled {
            return None;
        }
        let a = self.acceleration_at(t)?;
        let up = remove_acceleration(&up_from_angles(pitch_rad, roll_rad), &a, gravity)?;
        let (pitch, roll) = angles_from_up(&up);
        let spread = self.settings.residual_fraction * a.norm() / gravity;
        Some(Compensated {
            pitch_rad: pitch,
            roll_rad: roll,
            extra_variance_rad2: spread * spread,
            acceleration_m_s2: a,
        })
    }
}

/// The unit up direction an inclinometer's pitch (`asin(u_x)`) and roll (`atan2(u_y, u_z)`) describe.
pub fn up_from_angles(pitch_rad: f64, roll_rad: f64) -> Vector3<f64> {
    let (sp, cp) = pitch_rad.sin_cos();
    let (sr, cr) = roll_rad.sin_cos();
    Vector3::new(sp, cp * sr, cp * cr)
}

/// Pitch and roll of a unit up direction, the inverse of [`up_from_angles`].
pub fn angles_from_up(up: &Vector3<f64>) -> (f64, f64) {
    (up.x.clamp(-1.0, 1.0).asin(), up.y.atan2(up.z))
}

/// Gravity's direction from a specific-force direction `n` (unit, body frame) and the body's
/// acceleration `a` (m/s², body frame): `f = g u + a` with `|u| = 1`, so `|f|` is the root of
/// `| |f| n − a | = g` and `u = (|f| n − a)/g`. `None` when no such `|f|` exists (an acceleration
/// that the reading cannot contain, such as more than g straight across it).
pub fn remove_acceleration(n: &Vector3<f64>, a: &Vector3<f64>, gravity: f64) -> Option<Vector3<f64>> {
    let na = n.dot(a);
    let disc = na * na - a.norm_squared() + gravity * gravity;
    if disc.is_nan() || disc < 0.0 {
        return None;
    }
    let f = na + disc.sqrt();
    if f <= 0.0 {
        return None;
    }
    let u = (n * f - a) / gravity;
    let norm = u.norm();
    (norm > 0.5).then(|| u / norm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use stair_config::robot::GRAVITY;

    fn settings(lag: f64) -> MotionSettings {
        MotionSettings {
            enabled: true,
            delay_by_lag: true,
            centripetal: true,
            tilt_lag_s: lag,
            max_feedback_age_s: 0.05,
            residual_fraction: 0.3,
        }
    }

    /// What a fluid inclinometer at `pitch` reads while the body accelerates by `a` (body frame).
    fn reading(pitch: f64, a: &Vector3<f64>) -> (f64, f64) {
        let f = up_from_angles(pitch, 0.0) * GRAVITY + a;
        angles_from_up(&f.normalize())
    }

    #[test]
    fn a_known_acceleration_is_removed_exactly() {
        for (pitch, a) in [
            (0.0, Vector3::new(1.0, 0.0, 0.0)),
            (0.6, Vector3::new(-2.0, 0.0, 0.0)),
            (0.6, Vector3::new(0.5, 0.3, -0.4)),
            (-0.3, Vector3::new(3.0, -1.0, 2.0)),
        ] {
            let (p, r) = reading(pitch, &a);
            assert!((p - pitch).abs() > 0.01, "the acceleration shows as tilt");
            let u = remove_acceleration(&up_from_angles(p, r), &a, GRAVITY).unwrap();
            let (pc, rc) = angles_from_up(&u);
            assert!((pc - pitch).abs() < 1e-12 && rc.abs() < 1e-12, "{pc} {rc}");
        }
        // More than g straight across the reading cannot be in it.
        let n = Vector3::z();
        assert!(remove_acceleration(&n, &Vector3::new(12.0, 0.0, 0.0), GRAVITY).is_none());
    }

    #[test]
    fn the_longitudinal_acceleration_is_lagged_as_the_fluid_is() {
        // Speed ramps at 1 m/s² from 0.5 s: the lagged acceleration is 1 − e^(−t/τ) of it, and
        // matches a first-order lag of the true acceleration sampled at the CAN cycle.
        let tau = 0.1;
        let mut m = TrackMotion::new(settings(tau));
        let dt = 0.01;
        for k in 0..=200 {
            let t = k as f64 * dt;
            let v = (t - 0.5).max(0.0);
            m.push(t, v, v, [0.0; 3]).unwrap();
        }
        let a = m.acceleration_at(2.0).unwrap();
        assert!((a.x - 1.0).abs() < 0.01, "{a}");
        let mut m = TrackMotion::new(settings(tau));
        for k in 0..=60 {
            let t = k as f64 * dt;
            let v = (t - 0.5).max(0.0);
            m.push(t, v, v, [0.0; 3]).unwrap();
        }
        // 0.1 s (one τ) into the ramp: about 1 − 1/e of it.
        let a = m.acceleration_at(0.6).unwrap().x;
        assert!((a - (1.0 - (-1.0f64).exp())).abs() < 0.06, "{a}");
        assert!(
            m.acceleration_at(0.6 + 0.06).is_none(),
            "older than the age limit"
        );
        assert!(
            m.acceleration_at(0.3).unwrap().x.abs() < 1e-12,
            "before the ramp: nothing"
        );
    }

    #[test]
    fn turning_while_moving_is_centripetal() {
        // 0.5 m/s, pitching up at 0.3 rad/s (onto the flight) and turning at 0.1 rad/s.
        let mut m = TrackMotion::new(settings(0.0));
        for k in 0..50 {
            m.push(k as f64 * 0.01, 0.5, 0.5, [0.0, 0.3, 0.1]).unwrap();
        }
        let a = m.acceleration_at(0.49).unwrap();
        assert!((a - Vector3::new(0.0, 0.05, -0.15)).norm() < 1e-12, "{a}");
    }

    #[test]
    fn a_ramp_read_by_a_lagged_pendulum_is_compensated() {
        // The whole chain: a 2 m/s² start on a 30° slope read by a fluid with 0.1 s lag (as the
        // simulator's TCM2 does), compensated from 100 Hz speed reports.
        let (tau, pitch, dt) = (0.1, 30f64.to_radians(), 0.001);
        let mut m = TrackMotion::new(settings(tau));
        let mut fluid = up_from_angles(pitch, 0.0);
        let mut worst_raw = 0.0f64;
        let mut worst = 0.0f64;
        for k in 0..=1500 {
            let t = k as f64 * dt;
            let accel = if (0.5..1.0).contains(&t) { 2.0 } else { 0.0 };
            let f = (up_from_angles(pitch, 0.0) * GRAVITY + Vector3::new(accel, 0.0, 0.0)).normalize();
            fluid += (f - fluid) * (1.0 - (-dt / tau).exp());
            let v = 2.0 * (t - 0.5).clamp(0.0, 0.5);
            if k % 10 == 0 {
                m.push(t, v, v, [0.0; 3]).unwrap();
                let (p, r) = angles_from_up(&fluid.normalize());
                worst_raw = worst_raw.max((p - pitch).abs());
                let c = m.compensate(t, p, r, GRAVITY).unwrap();
                worst = worst.max((c.pitch_rad - pitch).abs());
            }
        }
        assert!(worst_raw.to_degrees() > 8.0, "{}", worst_raw.to_degrees());
        assert!(worst.to_degrees() < 0.6, "{}", worst.to_degrees());
    }

    #[test]
    fn bad_reports_are_refused_and_a_silence_restarts() {
        let mut m = TrackMotion::new(settings(0.1));
        m.push(1.0, 0.5, 0.5, [0.0; 3]).unwrap();
        assert_eq!(m.push(1.0, 0.5, 0.5, [0.0; 3]), Err(Rejection::TimeNotIncreasing));
        assert_eq!(m.push(0.5, 0.5, 0.5, [0.0; 3]), Err(Rejection::TimeNotIncreasing));
        assert_eq!(m.push(1.01, f64::NAN, 0.5, [0.0; 3]), Err(Rejection::NonFinite));
        assert_eq!(
            m.push(f64::INFINITY, 0.5, 0.5, [0.0; 3]),
            Err(Rejection::NonFinite)
        );
        m.push(1.01, 1.5, 1.5, [0.0; 3]).unwrap();
        // A 1 m/s step in 10 ms, through the 0.1 s lag: a tenth of the 100 m/s².
        assert!(
            m.acceleration_at(1.01).unwrap().x > 5.0,
            "{:?}",
            m.acceleration_at(1.01)
        );
        // One second later: no jump is inferred across the silence.
        m.push(2.01, 0.5, 0.5, [0.0; 3]).unwrap();
        assert_eq!(m.acceleration_at(2.01), Some(Vector3::zeros()));
        assert!(m.acceleration_at(1.5).is_none());
        assert!(m.compensate(2.5, 0.1, 0.0, GRAVITY).is_none(), "stale");
    }
}
