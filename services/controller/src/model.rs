//! The continuous yaw model of the robot climbing stairs (paper eqs. 25-34, NOTES.md section 4).
//!
//! States `x1 = theta` (heading, rad, CCW positive) and `x2 = omega_veh` (yaw rate, rad/s, CCW
//! positive); input `u = omega_veh,des` (rad/s). The drives' velocity loops make the yaw torque about
//! the centre of rotation O proportional to the yaw-rate error, `T_O = k_veh (u - omega_veh)`, and the
//! weight acting at the centre of gravity, d_CG ahead of O on a slope of inclination alpha, pushes
//! the heading further away from straight up (an inverted pendulum):
//!
//! ```text
//! I_z d(omega)/dt = k_veh (u - omega) + k_grav sin(theta) + tau_d,   k_grav = m g d_CG sin(alpha)
//! ```
//!
//! **Sign convention.** The paper writes `omega_veh = (V_L - V_R) / b`, i.e. it measures heading
//! clockwise. The project measures heading counterclockwise (positive = pointing left of straight up),
//! so here `omega_veh = d(theta)/dt = (V_R - V_L) / b`: a positive yaw rate means the RIGHT track is
//! faster. The gravity term is destabilising in either convention (it has the sign of theta).
//!
//! **Turning resistance.** `tau_d` is the external yaw torque; the tracks' lateral resistance gives
//! `tau_d = -M_r sign(omega)`. The extracted paper text reads `M_r = mu W / 2L`, which is not even a
//! torque (N/m); this module implements Wong's skid-steer result `M_r = mu W L / 4` (two tracks each
//! carrying W/2 spread uniformly over the contact length L: `4 * mu (W / 2L) * (L/2)^2 / 2`). Like the
//! paper, the controller treats it as a constant disturbance input and leaves it to the integrator; it
//! is not fed forward, because its sign follows the (noisy) yaw rate.

use nalgebra::{Matrix2, Vector2};
use stair_config::robot::{GRAVITY, RobotModel};

/// The physical constants of the linearised yaw model, derived from `robot.toml`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingModel {
    /// I_z, kg m^2.
    pub yaw_inertia_kg_m2: f64,
    /// k_veh = (k_mc / 2) (b n_g / r_s)^2: yaw torque per yaw-rate error, N m s.
    pub k_veh: f64,
    /// k_grav = m g d_CG sin(alpha): destabilising yaw torque per radian of heading, N m.
    pub k_grav: f64,
    /// M_r = mu W L / 4: magnitude of the turning resistance, N m.
    pub turning_resistance_nm: f64,
    /// b: track separation, m (converts a yaw rate into a track speed difference).
    pub track_separation_m: f64,
}

impl HeadingModel {
    /// The model of `robot` on a staircase of inclination `inclination_rad`.
    pub fn new(robot: &RobotModel, inclination_rad: f64) -> Self {
        let t = &robot.tracks;
        let k_mc = robot.motor.kp_nm_per_rad_s;
        let lever = t.separation_m * t.gear_ratio / t.sprocket_radius_m;
        Self {
            yaw_inertia_kg_m2: robot.body.yaw_inertia_kg_m2,
            k_veh: 0.5 * k_mc * lever * lever,
            k_grav: robot.body.mass_kg * GRAVITY * robot.body.cg_to_rotation_centre_m * inclination_rad.sin(),
            turning_resistance_nm: t.lateral_resistance_coeff * robot.weight_n() * t.contact_length_m / 4.0,
            track_separation_m: t.separation_m,
        }
    }

    /// A = [[0, 1], [k_grav / I_z, -k_veh / I_z]].
    pub fn a(&self) -> Matrix2<f64> {
        let iz = self.yaw_inertia_kg_m2;
        Matrix2::new(0.0, 1.0, self.k_grav / iz, -self.k_veh / iz)
    }

    /// Input vector of u = omega_veh,des: [0, k_veh / I_z].
    pub fn b(&self) -> Vector2<f64> {
        Vector2::new(0.0, self.k_veh / self.yaw_inertia_kg_m2)
    }

    /// Input vector of an external yaw torque tau_d (N m): [0, 1 / I_z].
    pub fn disturbance_input(&self) -> Vector2<f64> {
        Vector2::new(0.0, 1.0 / self.yaw_inertia_kg_m2)
    }

    /// dx/dt of the linear model for state `x`, command `u` and external torque `tau_d`.
    pub fn derivative(&self, x: &Vector2<f64>, u: f64, tau_d: f64) -> Vector2<f64> {
        self.a() * x + self.b() * u + self.disturbance_input() * tau_d
    }

    /// The two open-loop poles (real: the discriminant k_veh^2 + 4 k_grav I_z is positive), ascending.
    ///
    /// With k_grav > 0 the larger one is positive: the heading diverges without feedback.
    pub fn open_loop_poles(&self) -> [f64; 2] {
        let a = self.k_veh / self.yaw_inertia_kg_m2;
        let c = self.k_grav / self.yaw_inertia_kg_m2;
        // s^2 + a s - c = 0
        let root = (a * a + 4.0 * c).sqrt();
        [(-a - root) / 2.0, (-a + root) / 2.0]
    }

    /// Converts a yaw rate into the track speed difference V_R - V_L (m/s) that produces it.
    pub fn track_speed_difference(&self, yaw_rate_rad_s: f64) -> f64 {
        yaw_rate_rad_s * self.track_separation_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> RobotModel {
        stair_config::ConfigDir::discover(None)
            .unwrap()
            .load("robot.toml")
            .unwrap()
    }

    #[test]
    fn constants_follow_the_paper_formulas_from_robot_toml() {
        let r = robot();
        let alpha = (15.0f64 / 30.0).atan();
        let m = HeadingModel::new(&r, alpha);
        // robot.toml comments: k_veh = 38.5 N m s, M_r = 8.1 N m.
        assert!((m.k_veh - 38.53).abs() < 0.05, "k_veh {}", m.k_veh);
        assert!(
            (m.turning_resistance_nm - 8.09).abs() < 0.02,
            "M_r {}",
            m.turning_resistance_nm
        );
        let k_grav = 20.0 * GRAVITY * 0.10 * alpha.sin();
        assert!((m.k_grav - k_grav).abs() < 1e-9);
    }

    #[test]
    fn open_loop_is_an_inverted_pendulum_on_the_slope_and_stable_on_the_flat() {
        let r = robot();
        let on_stairs = HeadingModel::new(&r, (0.5f64).atan()).open_loop_poles();
        assert!(on_stairs[1] > 0.0, "expected an unstable pole, got {on_stairs:?}");
        assert!(on_stairs[0] < -30.0);
        // The poles are the eigenvalues of A.
        let m = HeadingModel::new(&r, (0.5f64).atan());
        let det = m.a().determinant();
        assert!((on_stairs[0] * on_stairs[1] - det).abs() < 1e-9);
        let flat = HeadingModel::new(&r, 0.0).open_loop_poles();
        assert!(
            flat[1].abs() < 1e-12,
            "no gravity term on the flat: a pure integrator"
        );
    }
}
