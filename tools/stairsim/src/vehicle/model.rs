//! The plant's constants, derived once from `robot.toml` (the robot as its engineers know it) and
//! the scenario's plant section (what they do not model).

use stair_config::robot::{GRAVITY, RobotModel};

use super::drives::DriveModel;
use super::support::BarGeometry;
use crate::scenario::Scenario;

/// Everything the physics needs about the robot, in SI units and radians.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleModel {
    pub mass: f64,
    pub yaw_inertia: f64,
    pub cg_ahead: f64,
    pub track_separation: f64,
    pub contact_length: f64,
    /// mu of the turning-resistance formula M_r = mu N L / 4.
    pub lateral_resistance_coeff: f64,
    pub body_length: f64,
    pub body_width: f64,
    pub arm_length: f64,
    pub arm_rate: f64,
    pub drive: DriveModel,
    pub track_mass: f64,
    pub rolling_resistance: f64,
    pub support_omega: f64,
    pub support_damping: f64,
    pub front_climb_height: f64,
    pub lateral_slide_ref: f64,
    pub bar: BarGeometry,
}

impl VehicleModel {
    pub fn new(robot: &RobotModel, scenario: &Scenario) -> Self {
        let half_contact = robot.tracks.contact_length_m / 2.0;
        Self {
            mass: robot.body.mass_kg,
            yaw_inertia: robot.body.yaw_inertia_kg_m2,
            cg_ahead: robot.body.cg_to_rotation_centre_m,
            track_separation: robot.tracks.separation_m,
            contact_length: robot.tracks.contact_length_m,
            lateral_resistance_coeff: robot.tracks.lateral_resistance_coeff,
            body_length: robot.body.length_m,
            body_width: robot.body.width_m,
            arm_length: robot.arms.length_m,
            arm_rate: robot.arms.max_rate_deg_s.to_radians(),
            drive: DriveModel::new(robot),
            track_mass: scenario.plant.track_equivalent_mass_kg,
            rolling_resistance: scenario.plant.rolling_resistance_coeff,
            support_omega: 2.0 * std::f64::consts::PI * scenario.plant.support_response_hz,
            support_damping: scenario.plant.support_damping_ratio,
            front_climb_height: scenario.plant.front_climb_height_m,
            lateral_slide_ref: scenario.plant.lateral_slide_ref_m_s,
            bar: BarGeometry {
                rear: -half_contact,
                front: half_contact,
                arm_length: robot.arms.length_m,
                cg_ahead: robot.body.cg_to_rotation_centre_m,
                cg_height: robot.body.cg_height_m,
            },
        }
    }

    pub fn weight(&self) -> f64 {
        self.mass * GRAVITY
    }

    /// k_veh of paper eq. 31: (k_mc / 2) (b n_g / r_s)^2, the yaw damping the drives give.
    pub fn k_veh(&self) -> f64 {
        let r = self.track_separation * self.drive.motor_per_track;
        self.drive.kp / 2.0 * r * r
    }

    /// k_grav of paper eq. 33 on a flight of inclination `alpha`: m g d_CG sin(alpha).
    pub fn k_grav(&self, alpha: f64) -> f64 {
        self.weight() * self.cg_ahead * alpha.sin()
    }

    /// The unstable eigenvalue of the paper's open-loop heading model [[0, 1], [k_grav/I_z, -k_veh/I_z]].
    pub fn open_loop_divergence_rate(&self, alpha: f64) -> f64 {
        let a = self.k_veh() / self.yaw_inertia;
        let g = self.k_grav(alpha) / self.yaw_inertia;
        0.5 * (-a + (a * a + 4.0 * g).sqrt())
    }

    /// Footprint corners (body x, body y) of body plus arms at `arm_angle` (for wall contact).
    pub fn footprint(&self, arm_angle: f64) -> [(f64, f64); 4] {
        let rear = -self.body_length / 2.0;
        let front = (self.body_length / 2.0).max(self.bar.front + self.arm_length * arm_angle.cos().max(0.0));
        let half = self.body_width / 2.0;
        [(front, half), (front, -half), (rear, half), (rear, -half)]
    }
}
