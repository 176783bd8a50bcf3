//! The model-based heading controller (paper section 6.2): `u = -K x_aug`, saturated, with
//! anti-windup by conditional integration.
//!
//! `x_aug = [x_I, theta, omega]`: the integral of the heading error against the centering reference,
//! the heading from the estimator, and the yaw rate (the estimator's bias-corrected gyro z rate). The
//! reference enters only through the integrator, as in the paper's eq. 38, so the integrator both
//! removes the constant turning resistance and makes theta follow r without steady-state error.
//!
//! Anti-windup: when the command saturates, the integrator is not advanced in the direction that
//! would push the command deeper into saturation (conditional integration). It is the simplest scheme
//! that keeps `x_I` bounded without a second tuning constant (back-calculation would need one).

use nalgebra::{Complex, RowVector3, Vector3};

use crate::discretize::{AugmentedModel, DiscreteModel};
use crate::model::HeadingModel;
use crate::params::HeadingParams;
use crate::poles::{DesignError, ackermann, discrete_poles};

/// Everything the design produced, kept for inspection and tests.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadingDesign {
    pub model: HeadingModel,
    pub discrete: DiscreteModel,
    pub augmented: AugmentedModel,
    /// The desired closed-loop poles in the z plane.
    pub poles: [Complex<f64>; 3],
    /// K = [K_I, K_theta, K_omega].
    pub gains: RowVector3<f64>,
}

impl HeadingDesign {
    /// Discretise `model` at `period_s`, augment with the integrator, and place the poles of `spec`.
    pub fn new(model: &HeadingModel, spec: &HeadingParams, period_s: f64) -> Result<Self, DesignError> {
        let discrete = DiscreteModel::new(model, period_s);
        let augmented = discrete.augmented();
        let poles = discrete_poles(spec, period_s);
        let gains = ackermann(&augmented, &poles)?;
        Ok(Self {
            model: *model,
            discrete,
            augmented,
            poles,
            gains,
        })
    }

    /// `Phi_aug - Gamma_aug K`: the closed loop while the command is not saturated.
    pub fn closed_loop(&self) -> nalgebra::Matrix3<f64> {
        self.augmented.phi - self.augmented.gamma * self.gains
    }
}

/// One step's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingOutput {
    /// The yaw-rate command after saturation, rad/s (CCW positive).
    pub yaw_rate_cmd_rad_s: f64,
    /// Whether the saturation was active this step.
    pub saturated: bool,
}

/// The running heading controller: gains, limit and the integral state.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadingController {
    gains: RowVector3<f64>,
    period_s: f64,
    max_yaw_rate_rad_s: f64,
    integral: f64,
}

impl HeadingController {
    pub fn new(design: &HeadingDesign, spec: &HeadingParams) -> Self {
        Self {
            gains: design.gains,
            period_s: design.augmented.period_s,
            max_yaw_rate_rad_s: spec.max_yaw_rate_deg_s.to_radians(),
            integral: 0.0,
        }
    }

    /// One control step: the command for this period from heading `theta`, yaw rate `omega` and
    /// reference `r` (rad, rad/s, rad), then the integrator update `x_I += T (theta - r)`.
    pub fn step(&mut self, theta: f64, omega: f64, r: f64) -> HeadingOutput {
        let x = Vector3::new(self.integral, theta, omega);
        let unsaturated = -(self.gains * x)[0];
        let u = unsaturated.clamp(-self.max_yaw_rate_rad_s, self.max_yaw_rate_rad_s);
        let saturated = u != unsaturated;
        let increment = self.period_s * (theta - r);
        // The increment moves the next command by -K_I * increment; skip it if that deepens saturation.
        let deepens = saturated && (-self.gains[0] * increment) * unsaturated > 0.0;
        if !deepens {
            self.integral += increment;
        }
        HeadingOutput {
            yaw_rate_cmd_rad_s: u,
            saturated,
        }
    }

    /// Start a fresh climb: the integral of an earlier phase says nothing about this one.
    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    pub fn integral(&self) -> f64 {
        self.integral
    }

    pub fn gains(&self) -> RowVector3<f64> {
        self.gains
    }

    pub fn max_yaw_rate_rad_s(&self) -> f64 {
        self.max_yaw_rate_rad_s
    }

    pub fn period_s(&self) -> f64 {
        self.period_s
    }
}
