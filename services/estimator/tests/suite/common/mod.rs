//! A synthetic robot for the filter's tests: a known attitude trajectory, a gyro with a known bias
//! and white noise, an inclinometer and a heading sensor, all seeded.

#![allow(dead_code)]

use estimator::params::{EstimatorParams, FilterSettings, SensorLimits};
use estimator::{HeadingMeasurement, HeadingModel, HeadingSource, JplQuat, TiltMeasurement, TiltObservation};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;

pub fn params() -> EstimatorParams {
    ConfigDir::discover(None).unwrap().load("estimator.toml").unwrap()
}

/// The shipped settings with the robot's sensor ranges.
pub fn settings() -> FilterSettings {
    let dir = ConfigDir::discover(None).unwrap();
    let robot: RobotModel = dir.load("robot.toml").unwrap();
    FilterSettings::new(&params(), SensorLimits::from_robot(&robot))
}

pub struct Sim {
    pub t: f64,
    /// True `^B_G q̄`.
    pub q: JplQuat,
    pub bias: Vector3<f64>,
    /// True body rate as a function of time.
    pub rate: Box<dyn Fn(f64) -> Vector3<f64>>,
    pub gyro_sigma: f64,
    pub rng: ChaCha8Rng,
}

impl Sim {
    pub fn new(
        q: JplQuat,
        bias: Vector3<f64>,
        rate: impl Fn(f64) -> Vector3<f64> + 'static,
        seed: u64,
    ) -> Self {
        Self {
            t: 0.0,
            q,
            bias,
            rate: Box::new(rate),
            gyro_sigma: 0.0,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    fn gauss(&mut self, sigma: f64) -> f64 {
        if sigma == 0.0 {
            0.0
        } else {
            Normal::new(0.0, sigma).unwrap().sample(&mut self.rng)
        }
    }

    /// Advance the truth by `dt` (fine sub-steps, midpoint rate) and return the gyro reading at the new
    /// time: the mean true rate over the interval plus the bias and white noise.
    pub fn step(&mut self, dt: f64) -> [f64; 3] {
        let n = 20;
        let h = dt / n as f64;
        let mut mean = Vector3::zeros();
        for k in 0..n {
            let w = (self.rate)(self.t + (k as f64 + 0.5) * h);
            self.q = JplQuat::from_rotation_vector(&(w * h)).mul(&self.q).normalized();
            mean += w / n as f64;
        }
        self.t += dt;
        let s = self.gyro_sigma;
        let noise = Vector3::new(self.gauss(s), self.gauss(s), self.gauss(s));
        (mean + self.bias + noise).into()
    }

    pub fn tilt_angles(&mut self, sigma: f64) -> TiltMeasurement {
        let (_, p, r) = self.q.yaw_pitch_roll();
        TiltMeasurement {
            t: self.t,
            observation: TiltObservation::Angles {
                pitch_rad: p + self.gauss(sigma),
                roll_rad: r + self.gauss(sigma),
                variance_rad2: sigma * sigma,
            },
        }
    }

    pub fn specific_force(&mut self, sigma_rad: f64) -> TiltMeasurement {
        let up = self.q.rotation_matrix() * Vector3::z();
        let tilt = Vector3::new(
            self.gauss(sigma_rad),
            self.gauss(sigma_rad),
            self.gauss(sigma_rad),
        );
        let a = (up + tilt.cross(&up)).normalize() * 9.80665;
        TiltMeasurement {
            t: self.t,
            observation: TiltObservation::SpecificForce {
                body_m_s2: a.into(),
                variance_rad2: sigma_rad * sigma_rad,
            },
        }
    }

    pub fn yaw(&self) -> f64 {
        self.q.yaw_pitch_roll().0
    }

    pub fn heading(&mut self, sigma: f64) -> HeadingMeasurement {
        HeadingMeasurement {
            t: self.t,
            heading_rad: self.yaw() + self.gauss(sigma),
            variance_rad2: sigma * sigma,
            source: HeadingSource::Laser,
            model: HeadingModel::Yaw,
        }
    }
}

/// Signed heading error of an estimate, rad.
pub fn heading_error(est: &JplQuat, truth: &JplQuat) -> f64 {
    estimator::quat::wrap_angle(est.yaw_pitch_roll().0 - truth.yaw_pitch_roll().0)
}
