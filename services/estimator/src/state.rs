//! The filter's state and the one function that advances it by an event (a gyro sample, a coasting
//! step, a measurement). The history replays the same function, so live fusion and late fusion cannot
//! drift apart.
//!
//! # Tilt fusion robust to acceleration: the body's velocity as a state
//!
//! A tilt sensor (an accelerometer, or the TCM2's fluid) measures the direction of the specific
//! force `f = g ẑ + a`, so every acceleration of the body reads as tilt: on stairs the jolts of the
//! nosings, in a hand-held IMU log the hand's motion. Seen one sample at a time that error is
//! degrees, and it is not white: it persists for as long as the acceleration does, which a
//! per-sample noise figure cannot describe, so a plain update either follows it or (with a tight
//! gate) refuses whole stretches of motion and drifts on the gyros. What IS known of the motion is
//! that its accelerations integrate to a velocity that stays bounded: a body that climbs a flight
//! or is moved about a room does not speed up for ever. So the filter also carries the velocity
//! `v` (in G, m/s): each tilt sample's specific force, rotated by the estimated attitude, less
//! gravity, is integrated into it over the sample's interval, and the velocity is then held to zero
//! by a pseudo-measurement of a Gauss-Markov velocity (`velocity.sigma_m_s`, correlated over
//! `velocity.tau_s`, so its per-sample variance is `σ² · 2τ / Δt`: as much information per second
//! whatever the tilt rate). An attitude error `δθ` leaks gravity into the integrated velocity
//! (`δv̇ = −Ĉᵀ⌊f×⌋ δθ`, the covariance carries the link), so the velocity pseudo-measurement
//! corrects the attitude, while a passing acceleration cancels in the integral. The effect is a
//! second-order low-pass of the acceleration (as VQF's low-pass in a quasi-inertial frame), inside
//! the Kalman filter: the bias is estimated with it, and nothing lags. On the robot the tracks'
//! own acceleration is subtracted from the reading first (`motion`), so the velocity left is the
//! residual one (slip, bumps), which is even better bounded. The direct direction update stays,
//! with its noise grown by the specific force's departure from g (`tilt.accel_norm_gain`) and by
//! an innovation that its noise cannot explain (`tilt.inflate_above_chi2`, `update::apply_robust`).

use nalgebra::{Matrix3, Vector3};

use crate::measurement::{ValidHeading, ValidTilt};
use crate::params::FilterSettings;
use crate::propagation::{Matrix6, Matrix9, propagate_covariance_full, rotate, transition};
use crate::quat::{JplQuat, skew};
use crate::status::Rejection;
use crate::update::{self, Innovation, Linearised, Nominal, UpdateError};

/// A gyro sample that passed its checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GyroStep {
    pub t: f64,
    /// Raw rate, rad/s.
    pub rate: Vector3<f64>,
    /// Axes whose reading is usable (false: stuck).
    pub trusted: [bool; 3],
    /// The interval before this sample was a gap: it is propagated blind, at zero rate.
    pub gap: bool,
}

/// Something that advances the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Event {
    /// The state the history starts from (initialisation or resume).
    Start {
        t: f64,
    },
    Gyro(GyroStep),
    /// No gyro data up to `t`: propagate blind at zero rate (the shell calls this during gaps).
    Coast {
        t: f64,
    },
    Tilt {
        t: f64,
        tilt: ValidTilt,
    },
    Heading {
        t: f64,
        heading: ValidHeading,
    },
}

impl Event {
    pub(crate) fn t(&self) -> f64 {
        match *self {
            Event::Start { t } | Event::Coast { t } | Event::Tilt { t, .. } | Event::Heading { t, .. } => t,
            Event::Gyro(g) => g.t,
        }
    }
}

/// Attitude, bias, covariance and what propagation needs to continue (all `Copy`, so the history can
/// keep one per event).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CoreState {
    pub t: f64,
    /// `^B_G q̄`.
    pub q: JplQuat,
    /// Gyro bias estimate b̂, rad/s.
    pub bias: Vector3<f64>,
    /// The body's velocity in G integrated from the tilt sensor's specific force (see the module
    /// docs), m/s. On the robot it is what is left after the tracks' own acceleration.
    pub v: Vector3<f64>,
    /// Covariance of `[δθ (body frame); Δb; δv]`.
    pub p: Matrix9,
    /// Time of the last tilt sample integrated into `v` (`−∞`: none yet, the velocity restarts).
    pub last_tilt_t: f64,
    /// The last gyro sample's raw rate and usable axes: held to advance to a measurement's time.
    pub hold_rate: Vector3<f64>,
    pub hold_trusted: [bool; 3],
    /// Per body axis, how long its rate has been unknown so far (s).
    pub blind_s: [f64; 3],
    pub last_gap_t: f64,
    pub last_recovery_t: f64,
    /// When an absolute heading was last fused (the state's start counts as one: it was
    /// initialised from a heading, or restored from a checkpoint that had one).
    pub last_heading_t: f64,
    pub recoveries: u64,
}

impl CoreState {
    /// A state from an attitude and bias with covariance `p6`; the velocity starts at zero with the
    /// bounded-velocity prior (`velocity.sigma_m_s`), uncorrelated.
    pub(crate) fn new(t: f64, q: JplQuat, bias: Vector3<f64>, p6: Matrix6, s: &FilterSettings) -> Self {
        let mut p = Matrix9::zeros();
        p.fixed_view_mut::<6, 6>(0, 0).copy_from(&p6);
        let v0 = velocity_prior_variance(s);
        for i in 6..9 {
            p[(i, i)] = v0;
        }
        Self {
            t,
            q,
            bias,
            v: Vector3::zeros(),
            p,
            last_tilt_t: f64::NEG_INFINITY,
            hold_rate: bias,
            hold_trusted: [true; 3],
            blind_s: [0.0; 3],
            last_gap_t: f64::NEG_INFINITY,
            last_recovery_t: f64::NEG_INFINITY,
            last_heading_t: t,
            recoveries: 0,
        }
    }

    pub(crate) fn is_finite(&self) -> bool {
        self.t.is_finite()
            && self.q.is_finite()
            && self.bias.iter().all(|x| x.is_finite())
            && self.v.iter().all(|x| x.is_finite())
            && self.p.iter().all(|x| x.is_finite())
    }

    /// The attitude and bias block of the covariance (what is published and checkpointed).
    pub(crate) fn p6(&self) -> Matrix6 {
        self.p.fixed_view::<6, 6>(0, 0).into()
    }

    /// Propagate `dt` seconds with the raw `rate`, ignoring the axes that are not `trusted`.
    ///
    /// An untrusted axis is propagated at zero compensated rate; its bias no longer enters its angle
    /// (Ψ's column is zeroed, since F's −I becomes −S with S selecting the used axes), and its angle
    /// variance grows as (σ_u T)² over the T seconds it has been blind: an unknown but steady rate.
    pub(crate) fn step(&mut self, rate: &Vector3<f64>, trusted: [bool; 3], dt: f64, s: &FilterSettings) {
        if dt <= 0.0 {
            return;
        }
        let mut w = rate - self.bias;
        for (i, &ok) in trusted.iter().enumerate() {
            if !ok {
                w[i] = 0.0;
            }
        }
        self.q = rotate(&self.q, &w, dt);
        let (mut phi, mut qd) = transition(&w, dt, &s.noise);
        for (i, &ok) in trusted.iter().enumerate() {
            if !ok {
                for r in 0..3 {
                    phi[(r, 3 + i)] = 0.0;
                    // Nor does the bias noise enter the blind angle.
                    qd[(i, 3 + r)] = 0.0;
                    qd[(3 + r, i)] = 0.0;
                }
            }
        }
        self.p = propagate_covariance_full(&self.p, &phi, &qd);
        let su2 = s.unknown_rate_sigma * s.unknown_rate_sigma;
        for (i, &ok) in trusted.iter().enumerate() {
            if ok {
                self.blind_s[i] = 0.0;
            } else {
                let t0 = self.blind_s[i];
                let t1 = t0 + dt;
                self.p[(i, i)] += su2 * (t1 * t1 - t0 * t0);
                self.blind_s[i] = t1;
            }
        }
        self.t += dt;
    }

    fn advance_to(&mut self, t: f64, s: &FilterSettings) {
        if t > self.t {
            let (rate, trusted) = (self.hold_rate, self.hold_trusted);
            self.step(&rate, trusted, t - self.t, s);
        }
    }

    fn fuse<const M: usize>(
        &mut self,
        lin: Option<Linearised<M>>,
        gate: Option<f64>,
        inflate_above: Option<f64>,
    ) -> Result<Innovation, Rejection> {
        let lin = lin.ok_or(Rejection::IllConditioned)?;
        let mut x = Nominal {
            q: self.q,
            bias: self.bias,
            velocity: self.v,
        };
        let result = update::apply_robust(&mut x, &mut self.p, &lin, gate, inflate_above);
        (self.q, self.bias, self.v) = (x.q, x.bias, x.velocity);
        result.map_err(|e| match e {
            UpdateError::SingularInnovation => Rejection::Numerical,
            UpdateError::Gated(_) => Rejection::Gated,
        })
    }

    /// Integrate the specific force `f` (body frame, m/s²) of a tilt sample taken at `t` into the
    /// velocity over the interval since the previous sample, then hold the velocity to zero with
    /// the bounded-velocity pseudo-measurement (module docs). The first sample, or one after a
    /// longer silence than `velocity.max_interval_s` (nothing is known of the motion in between),
    /// restarts the velocity at zero with its prior. Nothing is done with the velocity off.
    fn integrate_velocity(&mut self, t: f64, f: &Vector3<f64>, s: &FilterSettings) -> Result<(), Rejection> {
        if s.velocity_sigma <= 0.0 {
            return Ok(());
        }
        let dt = t - self.last_tilt_t;
        self.last_tilt_t = t;
        if !(dt > 0.0 && dt <= s.velocity_max_interval_s) {
            self.restart_velocity(s);
            return Ok(());
        }
        // v ← v + (Ĉᵀ f − g ẑ) Δt; its error δv ← δv − Ĉᵀ⌊f×⌋Δt δθ + n_v.
        let c_t = self.q.rotation_matrix().transpose();
        self.v += (c_t * f - Vector3::z() * s.gravity) * dt;
        let a: Matrix3<f64> = -(c_t * skew(f)) * dt;
        let mut phi = Matrix9::identity();
        phi.fixed_view_mut::<3, 3>(6, 0).copy_from(&a);
        let mut p = phi * self.p * phi.transpose();
        let qv = s.velocity_walk * s.velocity_walk * dt;
        for i in 6..9 {
            p[(i, i)] += qv;
        }
        self.p = (p + p.transpose()) * 0.5;
        let var = s.velocity_sigma * s.velocity_sigma * 2.0 * s.velocity_tau_s / dt;
        let lin = update::velocity(&self.v, &Vector3::zeros(), var);
        self.fuse(Some(lin), None, None).map(|_| ())
    }

    /// Velocity back to zero with its prior and no correlation (nothing is known of it).
    fn restart_velocity(&mut self, s: &FilterSettings) {
        self.v = Vector3::zeros();
        let v0 = velocity_prior_variance(s);
        for i in 0..9 {
            for j in 6..9 {
                self.p[(i, j)] = 0.0;
                self.p[(j, i)] = 0.0;
            }
        }
        for i in 6..9 {
            self.p[(i, i)] = v0;
        }
    }

    /// Apply `event`. Measurements are gated with `gate` (`None`: ungated). On `Err` the state may be
    /// partly advanced: callers apply events to a copy and keep it only on success.
    pub(crate) fn apply(
        &mut self,
        event: &Event,
        gate: Option<f64>,
        s: &FilterSettings,
    ) -> Result<Option<Innovation>, Rejection> {
        let result = match *event {
            Event::Start { .. } => Ok(None),
            Event::Gyro(g) => {
                let dt = g.t - self.t;
                if g.gap {
                    self.step(&self.bias.clone(), [false; 3], dt, s);
                    self.last_gap_t = g.t;
                } else {
                    self.step(&g.rate, g.trusted, dt, s);
                }
                self.t = self.t.max(g.t);
                self.hold_rate = g.rate;
                self.hold_trusted = g.trusted;
                Ok(None)
            }
            Event::Coast { t } => {
                self.step(&self.bias.clone(), [false; 3], t - self.t, s);
                self.last_gap_t = self.t;
                // Until the gyro returns, any advance to a measurement's time is blind too.
                self.hold_trusted = [false; 3];
                Ok(None)
            }
            Event::Tilt { t, tilt } => {
                self.advance_to(t, s);
                self.integrate_velocity(t, &tilt.specific_force(s.gravity), s)?;
                match tilt {
                    ValidTilt::Up { dir, var, .. } => self.fuse(
                        Some(update::gravity_direction(&self.q, &dir, var.sqrt())),
                        gate,
                        s.tilt_inflate_above_chi2,
                    ),
                    ValidTilt::Angles { pitch, roll, var } => self.fuse(
                        update::tilt_angles(&self.q, pitch, roll, var, var),
                        gate,
                        s.tilt_inflate_above_chi2,
                    ),
                }
                .map(Some)
            }
            Event::Heading { t, heading } => {
                self.advance_to(t, s);
                let lin = update::heading(
                    &self.q,
                    heading.heading,
                    heading.var,
                    heading.model,
                    s.heading_min_cos_pitch,
                );
                let fused = self.fuse(lin, gate, None);
                if fused.is_ok() {
                    self.last_heading_t = t;
                }
                fused.map(Some)
            }
        };
        // Propagation keeps P positive definite by construction (Φ P Φᵀ + Q_d, Q_d ⪰ 0): a cheap
        // check suffices there; an update subtracts information, so it gets the full Cholesky test.
        let full = matches!(event, Event::Tilt { .. } | Event::Heading { .. });
        self.keep_covariance_healthy(full, s);
        result
    }

    /// Symmetric, finite and positive definite, or rebuilt: the diagonal is kept (floored) and the
    /// correlations dropped, which can only make the filter more cautious. Counted and timestamped
    /// so the status can say so.
    pub(crate) fn keep_covariance_healthy(&mut self, full: bool, s: &FilterSettings) {
        let healthy = self.p.iter().all(|x| x.is_finite())
            && (0..9).all(|i| self.p[(i, i)] > 0.0)
            && (!full || self.p.cholesky().is_some());
        if healthy {
            return;
        }
        let fallback = initial_diagonal(s);
        let mut rebuilt = Matrix9::zeros();
        for i in 0..9 {
            let d = self.p[(i, i)];
            rebuilt[(i, i)] = if d.is_finite() {
                d.abs().max(s.min_variance)
            } else {
                fallback[i]
            };
        }
        self.p = rebuilt;
        self.recoveries += 1;
        self.last_recovery_t = self.t;
    }

    /// Attitude covariance expressed in the global frame (δθ_G = R_GL δθ_B).
    pub(crate) fn attitude_covariance_global(&self) -> Matrix3<f64> {
        let r = self.q.rotation_matrix().transpose();
        let pa: Matrix3<f64> = self.p.fixed_view::<3, 3>(0, 0).into();
        r * pa * r.transpose()
    }
}

/// The diagonal a covariance falls back to when nothing of it can be kept.
fn initial_diagonal(s: &FilterSettings) -> [f64; 9] {
    let t = s
        .init_tilt_sigma
        .max(s.init_heading_sigma)
        .powi(2)
        .max(s.min_variance);
    let b = s.init_bias_sigma.powi(2).max(s.min_variance);
    let v = velocity_prior_variance(s);
    [t, t, t, b, b, b, v, v, v]
}

/// The velocity's variance when nothing is known of it: its Gauss-Markov variance (1 m²/s² with
/// the velocity off, where it is never used).
fn velocity_prior_variance(s: &FilterSettings) -> f64 {
    if s.velocity_sigma > 0.0 {
        (s.velocity_sigma * s.velocity_sigma).max(s.min_variance)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{EstimatorParams, SensorLimits};

    fn settings() -> FilterSettings {
        let p: EstimatorParams = stair_config::ConfigDir::discover(None)
            .unwrap()
            .load("estimator.toml")
            .unwrap();
        FilterSettings::new(
            &p,
            SensorLimits {
                gyro_range_rad_s: 3.0,
                tilt_range_rad: 1.0,
                accel_range_m_s2: f64::INFINITY,
            },
        )
    }

    #[test]
    fn a_covariance_that_lost_positive_definiteness_is_rebuilt_and_counted() {
        let s = settings();
        let mut st = CoreState::new(
            1.0,
            JplQuat::identity(),
            Vector3::zeros(),
            Matrix6::identity() * 1e-4,
            &s,
        );
        st.p[(0, 1)] = 1.0; // |correlation| > 1
        st.p[(1, 0)] = 1.0;
        st.keep_covariance_healthy(true, &s);
        assert!(st.p.cholesky().is_some());
        assert_eq!(st.p[(0, 0)], 1e-4);
        assert_eq!((st.recoveries, st.last_recovery_t), (1, 1.0));
        st.p[(4, 4)] = f64::NAN;
        st.p[(2, 2)] = -3e-5;
        st.keep_covariance_healthy(true, &s);
        assert!(st.p.cholesky().is_some() && st.p.iter().all(|x| x.is_finite()));
        assert_eq!(st.p[(2, 2)], 3e-5);
        assert_eq!(st.recoveries, 2);
        // A healthy one is left alone.
        let before = st.p;
        st.keep_covariance_healthy(true, &s);
        assert_eq!((st.p, st.recoveries), (before, 2));
    }

    #[test]
    fn blind_axes_grow_as_an_unknown_constant_rate() {
        let s = settings();
        let mut st = CoreState::new(
            0.0,
            JplQuat::identity(),
            Vector3::zeros(),
            Matrix6::identity() * 1e-8,
            &s,
        );
        for _ in 0..100 {
            st.step(&Vector3::new(0.0, 0.0, 0.3), [true, true, false], 0.01, &s);
        }
        let su = s.unknown_rate_sigma;
        // After 1 s blind on z: variance ≈ (σ_u · 1 s)², not σ_u² · dt · 1 s.
        assert!(
            (st.p[(2, 2)] / (su * su) - 1.0).abs() < 0.01,
            "{}",
            st.p[(2, 2)] / (su * su)
        );
        assert!(st.p[(0, 0)] < 1e-6);
        // Its bias no longer couples into its angle.
        assert!(st.p[(2, 5)].abs() < 1e-12);
    }
}
