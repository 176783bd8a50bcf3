//! Initialisation: the first attitude from the first tilt and heading, the first bias from rest.
//!
//! Tilt gives pitch and roll, the heading gives yaw; the gyro gives nothing absolute. While the
//! robot sits still before the start (every gyro axis within a small spread), the mean rate IS the
//! bias and the mean tilt is better than any single one, so both are averaged over the still window.
//!
//! While the robot has been still since the gyros started but not yet for `rest_min_s`, the first
//! estimate waits for the window to complete: initialised earlier, the bias would start from its
//! power-on prior (0.5 deg/s) and the first tilt readings of the drive-off, which the fluid
//! inclinometer takes as several degrees of pitch, would be fused into the pitch and bias with the
//! initial covariance's weight (the realtime set's tilt words arrive ~0.9 s after the gyros).
//! Once the robot has moved, nothing is waited for.

use nalgebra::{Matrix3, Vector3};

use crate::measurement::{ValidHeading, ValidTilt};
use crate::params::FilterSettings;
use crate::propagation::Matrix6;
use crate::quat::JplQuat;
use crate::state::CoreState;
use crate::update::HeadingModel;

#[derive(Debug, Clone, Copy, PartialEq)]
struct RestWindow {
    start_t: f64,
    last_t: f64,
    n: u32,
    sum: Vector3<f64>,
    min: Vector3<f64>,
    max: Vector3<f64>,
    up_sum: Vector3<f64>,
    up_n: u32,
}

impl RestWindow {
    fn start(t: f64, rate: &Vector3<f64>) -> Self {
        Self {
            start_t: t,
            last_t: t,
            n: 1,
            sum: *rate,
            min: *rate,
            max: *rate,
            up_sum: Vector3::zeros(),
            up_n: 0,
        }
    }

    fn duration(&self) -> f64 {
        self.last_t - self.start_t
    }
}

/// Collects what the first estimate is built from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Initialiser {
    tilt: Option<(f64, ValidTilt)>,
    heading: Option<(f64, ValidHeading)>,
    rest: Option<RestWindow>,
    /// The last still window that lasted long enough, kept when the robot moves again.
    completed: Option<RestWindow>,
    /// A still window has been broken by motion: no rest is waited for any more.
    moved: bool,
}

impl Initialiser {
    pub(crate) fn add_gyro(&mut self, t: f64, rate: &Vector3<f64>, s: &FilterSettings) {
        match &mut self.rest {
            Some(w) => {
                let min = w.min.inf(rate);
                let max = w.max.sup(rate);
                if (max - min).max() > s.rest_max_spread {
                    self.moved = true;
                    if w.duration() >= s.rest_min_s {
                        self.completed = Some(*w);
                    }
                    self.rest = Some(RestWindow::start(t, rate));
                } else {
                    w.min = min;
                    w.max = max;
                    w.sum += rate;
                    w.n += 1;
                    w.last_t = t;
                }
            }
            None => self.rest = Some(RestWindow::start(t, rate)),
        }
    }

    pub(crate) fn add_tilt(&mut self, t: f64, tilt: ValidTilt) {
        self.tilt = Some((t, tilt));
        if let Some(w) = &mut self.rest {
            w.up_sum += tilt.up_in_body();
            w.up_n += 1;
        }
    }

    pub(crate) fn add_heading(&mut self, t: f64, heading: ValidHeading) {
        self.heading = Some((t, heading));
    }

    /// The first state, once a tilt and a heading close enough in time are at hand. `now` is the
    /// latest time the filter has seen (the state is stamped with it; the motion since the
    /// measurements is covered by the init margins of the covariance).
    pub(crate) fn try_initialise(&self, now: f64, s: &FilterSettings) -> Option<CoreState> {
        let (t_tilt, tilt) = self.tilt?;
        let (t_head, heading) = self.heading?;
        if (t_tilt - t_head).abs() > s.init_max_pairing_s {
            return None;
        }
        if !self.moved && self.rest.is_some_and(|w| w.duration() < s.rest_min_s) {
            return None;
        }
        let still_now = self.rest.filter(|w| w.duration() >= s.rest_min_s);
        let rest = still_now.or(self.completed);
        // The averaged tilt only while still now: after motion, the latest sample is the truth.
        let up = match still_now {
            Some(w) if w.up_n > 0 => w.up_sum.normalize(),
            _ => tilt.up_in_body(),
        };
        let pitch = up.x.clamp(-1.0, 1.0).asin();
        let roll = up.y.atan2(up.z);
        let yaw = match heading.model {
            HeadingModel::Yaw => heading.heading,
            // BodyPlane measures atan(tan ψ cos θ) at zero roll.
            HeadingModel::BodyPlane => heading.heading.sin().atan2(heading.heading.cos() * pitch.cos()),
        };
        let q = JplQuat::from_yaw_pitch_roll(yaw, pitch, roll);

        let tilt_var = tilt.variance() + s.init_tilt_sigma.powi(2);
        let head_var = heading.var + s.init_heading_sigma.powi(2);
        let p_global = Matrix3::from_diagonal(&Vector3::new(tilt_var, tilt_var, head_var));
        let c = q.rotation_matrix();
        let p_body = c * p_global * c.transpose();
        let (bias, bias_sigma) = match rest {
            Some(w) => (w.sum / f64::from(w.n), s.rest_bias_sigma),
            None => (Vector3::zeros(), s.init_bias_sigma),
        };
        let mut p = Matrix6::zeros();
        p.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&((p_body + p_body.transpose()) * 0.5));
        for i in 3..6 {
            p[(i, i)] = bias_sigma * bias_sigma;
        }
        let t = now.max(t_tilt).max(t_head);
        Some(CoreState::new(t, q, bias, p, s))
    }
}
