//! Random disturbances from the track-stair contact, all growing with speed (paper section 6.1:
//! "the magnitude of these disturbances increases with the stair climbing speed").
//!
//! - A continuous yaw torque (Ornstein-Uhlenbeck): the two tracks' cleats engage the edges unevenly.
//!   Its std grows as `(v / v_ref)^p`; its correlation time shrinks as `(v_ref / v)^q`, because the
//!   unevenness is renewed with every step the robot passes.
//! - A kick at every nosing a track's front comes down on: a random yaw impulse and a lift of that
//!   track's front that decays (the pitch and roll bumps of riding over the nosings).
//! - A roll rocking (Ornstein-Uhlenbeck) from the two tracks meeting the stairs at different phases.
//!
//! On flat ground everything is scaled by `flat_ground_scale`.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::scenario::DisturbanceParams;

/// State of the disturbance processes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Disturbances {
    /// Unit-variance OU driving the yaw torque.
    yaw_unit: f64,
    /// Unit-variance OU driving roll.
    roll_unit: f64,
    /// Front lift of the left and right track from nosing kicks, m.
    pub bump: [f64; 2],
    /// Yaw torque this step, N m.
    pub yaw_torque: f64,
    /// Roll offset this step, rad.
    pub roll: f64,
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

impl Disturbances {
    /// Speed scaling `(|v| / v_ref)^exponent`, and the stairs/flat-ground factor.
    fn scale(p: &DisturbanceParams, speed: f64, exponent: f64, on_stairs: f64) -> f64 {
        let site = p.flat_ground_scale + (1.0 - p.flat_ground_scale) * on_stairs.clamp(0.0, 1.0);
        (speed.abs() / p.ref_speed_m_s).powf(exponent) * site
    }

    /// Advance the continuous processes by `dt` at ground speed `speed`.
    pub fn step(&mut self, p: &DisturbanceParams, speed: f64, on_stairs: f64, dt: f64, rng: &mut ChaCha8Rng) {
        let yt = &p.yaw_torque;
        let v = speed.abs().max(0.02);
        let tau = yt.correlation_time_at_ref_s * (p.ref_speed_m_s / v).powf(yt.correlation_speed_exponent);
        self.yaw_unit = ou_step(self.yaw_unit, tau, dt, rng);
        self.yaw_torque =
            yt.std_at_ref_nm * Self::scale(p, speed, yt.speed_exponent, on_stairs) * self.yaw_unit;
        let r = &p.roll;
        self.roll_unit = ou_step(self.roll_unit, r.correlation_time_s, dt, rng);
        self.roll = r.std_at_ref_deg.to_radians()
            * Self::scale(p, speed, r.speed_exponent, on_stairs)
            * self.roll_unit;
        let decay = (-dt / p.nosing_kick.bump_decay_s).exp();
        for b in &mut self.bump {
            *b *= decay;
        }
    }

    /// Track `side` (0 left, 1 right) came down on a nosing at ground speed `speed`: returns the yaw
    /// angular impulse (N m s) and adds the lift.
    pub fn nosing_kick(
        &mut self,
        p: &DisturbanceParams,
        side: usize,
        speed: f64,
        rng: &mut ChaCha8Rng,
    ) -> f64 {
        let k = &p.nosing_kick;
        let s = Self::scale(p, speed, k.speed_exponent, 1.0);
        let lift = k.bump_height_at_ref_m * s * gauss(rng).abs() * (std::f64::consts::PI / 2.0).sqrt();
        self.bump[side] += lift;
        let impulse = k.yaw_impulse_std_at_ref_nm_s * s * gauss(rng);
        // Keep the stream aligned whatever the amplitudes are (determinism across parameter sets).
        let _: f64 = rng.random();
        impulse
    }
}

/// Exact discretisation of a unit-variance OU process with correlation time `tau`.
fn ou_step(x: f64, tau: f64, dt: f64, rng: &mut ChaCha8Rng) -> f64 {
    let a = (-dt / tau).exp();
    a * x + (1.0 - a * a).sqrt() * gauss(rng)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{NosingKick, RollNoise, YawTorqueNoise};
    use rand::SeedableRng;

    fn params() -> DisturbanceParams {
        DisturbanceParams {
            ref_speed_m_s: 0.5,
            flat_ground_scale: 0.2,
            yaw_torque: YawTorqueNoise {
                follows_cleat_engagement: false,
                std_at_ref_nm: 2.0,
                speed_exponent: 1.5,
                correlation_time_at_ref_s: 0.3,
                correlation_speed_exponent: 1.0,
            },
            nosing_kick: NosingKick {
                yaw_impulse_std_at_ref_nm_s: 0.3,
                bump_height_at_ref_m: 0.005,
                speed_exponent: 1.0,
                bump_decay_s: 0.1,
            },
            roll: RollNoise {
                std_at_ref_deg: 1.0,
                speed_exponent: 1.0,
                correlation_time_s: 0.2,
            },
        }
    }

    fn torque_std(speed: f64) -> f64 {
        let p = params();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut d = Disturbances::default();
        let n = 200_000;
        let mut acc = 0.0;
        for _ in 0..n {
            d.step(&p, speed, 1.0, 0.001, &mut rng);
            acc += d.yaw_torque * d.yaw_torque;
        }
        (acc / n as f64).sqrt()
    }

    #[test]
    fn yaw_torque_grows_with_speed_as_configured() {
        let slow = torque_std(0.25);
        let reference = torque_std(0.5);
        assert!((reference - 2.0).abs() < 0.25, "{reference}");
        let expected = 2.0 * 0.5f64.powf(1.5);
        assert!((slow - expected).abs() < 0.15, "{slow} vs {expected}");
    }
}
