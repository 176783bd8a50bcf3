//! The simulator's scenario (`config/scenarios/*.toml`): the staircase as built, where the robot
//! starts, and everything about the world and the plant that only the simulator may know —
//! disturbance levels, the slip model, wall contact, sensor imperfections beyond the data sheet.
//!
//! No algorithm may read these files: perception, estimator and controller know the robot from
//! `robot.toml` and must discover the rest through the sensors, exactly as on the real robot.

use serde::Deserialize;
use stair_config::{Validate, Validator};

/// One climbing scenario (one file under `config/scenarios/`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub staircase: StaircaseParams,
    pub start: StartParams,
    pub run: RunParams,
    pub plant: PlantParams,
    pub slip: SlipParams,
    pub disturbance: DisturbanceParams,
    pub wall: WallParams,
    pub sensors: SensorImperfections,
}

/// The staircase as built (frame S: origin on the centre line at the foot of the first riser).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaircaseParams {
    pub rise_m: f64,
    pub run_m: f64,
    /// Clear width between the two side walls.
    pub width_m: f64,
    /// Number of risers; the top of the last riser is the landing.
    pub steps: u32,
    /// Distance from the last nosing to the wall at the far end of the landing.
    pub landing_depth_m: f64,
    /// Length of the floor (between the same side walls) in front of the first riser.
    pub approach_length_m: f64,
    /// Height of the walls above the surface they stand on (what the camera sees above is dark).
    pub wall_height_m: f64,
}

/// Where the robot is put down: its centre of rotation O, measured from the foot of the first riser.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartParams {
    /// Horizontal distance from O back to the first riser (O starts at x = -distance).
    pub distance_to_first_riser_m: f64,
    pub lateral_offset_m: f64,
    pub heading_deg: f64,
    /// Per-seed random perturbation of the placement (1-sigma), as a person putting it down would.
    pub lateral_sigma_m: f64,
    pub heading_sigma_deg: f64,
    /// Arm angle at power-on.
    pub arm_angle_deg: f64,
}

/// How a climb is stepped and when it is over.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunParams {
    /// Physics step (1 ms or finer).
    pub physics_step_s: f64,
    pub max_time_s: f64,
    /// A climb with no forward progress of `stuck_progress_m` for this long has failed.
    pub stuck_time_s: f64,
    pub stuck_progress_m: f64,
    /// On the landing, below this ground speed the robot counts as stopped.
    pub stopped_speed_m_s: f64,
    /// Tipped: pitch or roll beyond these.
    pub max_pitch_deg: f64,
    pub max_roll_deg: f64,
    /// Left the flight: heading beyond this on the stairs (sideways on a flight a tracked robot rolls off).
    pub max_heading_deg: f64,
    /// Decimation of the recorded truth time series (one sample every this many seconds).
    pub truth_period_s: f64,
}

/// Plant facts the engineers do not model (the robot.toml numbers are the rest of the plant).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantParams {
    /// Rotor inertia reflected to the track plus the track and sprocket masses, per side.
    pub track_equivalent_mass_kg: f64,
    /// Rolling resistance of the running gear, as a fraction of the normal load.
    pub rolling_resistance_coeff: f64,
    /// Pitch/heave/roll response of the body to its support (track compliance, body inertia).
    pub support_response_hz: f64,
    pub support_damping_ratio: f64,
    /// Height of riser the front of a track can still mount without the arms (front sprocket).
    pub front_climb_height_m: f64,
    /// Lateral sliding speed at which the lateral track friction is fully developed.
    pub lateral_slide_ref_m_s: f64,
}

/// Track-stair traction (see `vehicle::slip`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlipParams {
    /// Friction of the tracks on the flat floor and landing.
    pub floor_friction_coeff: f64,
    /// Friction of rubber sliding along nosings when the cleats do not engage.
    pub nosing_friction_coeff: f64,
    /// Extra traction when cleats hook the step edges (robot facing up the flight).
    pub cleat_traction_coeff: f64,
    /// Half-width (1/e) of the heading band in which the cleats engage.
    pub cleat_engagement_deg: f64,
    /// Nosings under one track (and its flat arm) for full cleat engagement.
    pub full_engagement_nosings: f64,
    /// Slip ratio scale s0 of F = F_max tanh(s / s0): facing up the flight, and angled.
    pub slip_scale_straight: f64,
    pub slip_scale_angled: f64,
    pub slip_scale_floor: f64,
    /// s0 grows by this fraction per m/s of track speed (cleats skip at speed).
    pub slip_speed_gain_per_m_s: f64,
    /// Below this track speed the slip ratio is taken relative to it (standstill is well defined).
    pub slip_speed_floor_m_s: f64,
}

/// Random disturbances from the track-stair contact.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceParams {
    /// Speed at which the `*_at_ref` amplitudes apply.
    pub ref_speed_m_s: f64,
    /// Scale of all disturbances while no track is on the stairs (flat floor, landing).
    pub flat_ground_scale: f64,
    pub yaw_torque: YawTorqueNoise,
    pub nosing_kick: NosingKick,
    pub roll: RollNoise,
}

/// Continuous yaw torque from uneven cleat engagement (Ornstein-Uhlenbeck).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YawTorqueNoise {
    pub std_at_ref_nm: f64,
    /// std ~ (v / v_ref)^exponent.
    pub speed_exponent: f64,
    pub correlation_time_at_ref_s: f64,
    /// correlation time ~ (v_ref / v)^exponent (disturbances come per step passed).
    pub correlation_speed_exponent: f64,
    /// The asymmetry is one of cleat forces, so it acts only as far as the cleats engage the
    /// edges (`slip::cleat_engagement`, both tracks' mean): straight up the flight in full, at
    /// 12 deg of heading about a third, turned across the edges hardly at all.
    pub follows_cleat_engagement: bool,
}

/// A kick each time the front of one track comes down on a nosing.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NosingKick {
    /// Yaw angular impulse per kick (1-sigma).
    pub yaw_impulse_std_at_ref_nm_s: f64,
    /// Lift of that track's front per kick (mean of a half-normal).
    pub bump_height_at_ref_m: f64,
    pub speed_exponent: f64,
    /// Decay time of the bump.
    pub bump_decay_s: f64,
}

/// Rocking of the body in roll from the two tracks meeting the stairs unevenly.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RollNoise {
    pub std_at_ref_deg: f64,
    pub speed_exponent: f64,
    pub correlation_time_s: f64,
}

/// Contact with the stairwell walls (penalty model).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallParams {
    pub stiffness_n_m: f64,
    pub damping_n_s_m: f64,
    /// Friction of the body/arms sliding along drywall.
    pub friction_coeff: f64,
    /// A contact is counted again only after this long free of the wall.
    pub contact_release_s: f64,
}

/// Sensor imperfections beyond the data sheet (the data sheet figures are in robot.toml).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorImperfections {
    pub gyro: GyroImperfections,
    pub tilt: TiltImperfections,
    pub laser: LaserImperfections,
    pub camera: CameraImperfections,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroImperfections {
    /// Scale-factor error per axis (1-sigma, fraction).
    pub scale_error_sigma: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TiltImperfections {
    /// 1.0: the electrolyte responds to body acceleration like a pendulum (it cannot tell it from tilt).
    pub acceleration_sensitivity: f64,
    /// Mounting offset of pitch and roll (1-sigma per seed).
    pub mounting_bias_sigma_deg: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaserImperfections {
    /// Range noise 1-sigma as a multiple of robot.toml's accuracy.
    pub noise_scale: f64,
    /// Probability that a beam returns no echo (dark or glancing surfaces).
    pub dropout_probability: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraImperfections {
    /// Pixel noise 1-sigma, grey levels.
    pub pixel_noise_std: f64,
    /// Capture to delivery (frame grabber).
    pub latency_s: f64,
    /// Light direction (towards the light, frame S; normalised on use) and shading levels.
    pub light_direction: [f64; 3],
    pub ambient: f64,
    pub albedo_treads: f64,
    pub albedo_risers: f64,
    pub albedo_walls: f64,
    pub albedo_nosing: f64,
    /// Width of the dark nosing strip on tread and riser.
    pub nosing_band_m: f64,
    /// Grey level above the walls (unlit ceiling).
    pub background_level: u8,
}

impl Validate for Scenario {
    fn validate(&self, v: &mut Validator) {
        v.section("staircase", &self.staircase);
        v.section("start", &self.start);
        v.section("run", &self.run);
        v.section("plant", &self.plant);
        v.section("slip", &self.slip);
        v.section("disturbance", &self.disturbance);
        v.section("wall", &self.wall);
        v.section("sensors", &self.sensors);
        let half = self.staircase.width_m / 2.0;
        v.ensure(
            "start.lateral_offset_m",
            self.start.lateral_offset_m.abs() < half - 0.2,
            "the robot must start between the walls",
        );
        v.ensure(
            "start.distance_to_first_riser_m",
            self.start.distance_to_first_riser_m < self.staircase.approach_length_m - 0.5,
            "the robot must start on the approach floor",
        );
    }
}

impl Validate for StaircaseParams {
    fn validate(&self, v: &mut Validator) {
        v.range("rise_m", self.rise_m, 0.05, 0.25);
        v.range("run_m", self.run_m, 0.15, 0.6);
        v.range("width_m", self.width_m, 0.6, 5.0);
        v.range_int("steps", self.steps, 2, 40);
        v.range("landing_depth_m", self.landing_depth_m, 0.8, 10.0);
        v.range("approach_length_m", self.approach_length_m, 1.0, 20.0);
        v.range("wall_height_m", self.wall_height_m, 0.5, 10.0);
    }
}

impl Validate for StartParams {
    fn validate(&self, v: &mut Validator) {
        v.range(
            "distance_to_first_riser_m",
            self.distance_to_first_riser_m,
            0.45,
            10.0,
        );
        v.range("lateral_offset_m", self.lateral_offset_m, -2.0, 2.0);
        v.range("heading_deg", self.heading_deg, -45.0, 45.0);
        v.range("lateral_sigma_m", self.lateral_sigma_m, 0.0, 0.3);
        v.range("heading_sigma_deg", self.heading_sigma_deg, 0.0, 20.0);
        v.range("arm_angle_deg", self.arm_angle_deg, -90.0, 90.0);
    }
}

impl Validate for RunParams {
    fn validate(&self, v: &mut Validator) {
        v.range("physics_step_s", self.physics_step_s, 1e-4, 1e-3);
        v.range("max_time_s", self.max_time_s, 1.0, 3600.0);
        v.range("stuck_time_s", self.stuck_time_s, 0.5, 600.0);
        v.range("stuck_progress_m", self.stuck_progress_m, 0.001, 1.0);
        v.range("stopped_speed_m_s", self.stopped_speed_m_s, 0.001, 0.5);
        v.range("max_pitch_deg", self.max_pitch_deg, 30.0, 90.0);
        v.range("max_roll_deg", self.max_roll_deg, 10.0, 90.0);
        v.range("max_heading_deg", self.max_heading_deg, 20.0, 90.0);
        v.range("truth_period_s", self.truth_period_s, 1e-3, 1.0);
    }
}

impl Validate for PlantParams {
    fn validate(&self, v: &mut Validator) {
        v.range(
            "track_equivalent_mass_kg",
            self.track_equivalent_mass_kg,
            0.05,
            50.0,
        );
        v.range(
            "rolling_resistance_coeff",
            self.rolling_resistance_coeff,
            0.0,
            0.5,
        );
        v.range("support_response_hz", self.support_response_hz, 0.5, 30.0);
        v.range("support_damping_ratio", self.support_damping_ratio, 0.1, 3.0);
        v.range("front_climb_height_m", self.front_climb_height_m, 0.0, 0.2);
        v.range("lateral_slide_ref_m_s", self.lateral_slide_ref_m_s, 0.001, 1.0);
    }
}

impl Validate for SlipParams {
    fn validate(&self, v: &mut Validator) {
        v.range("floor_friction_coeff", self.floor_friction_coeff, 0.05, 2.0);
        v.range("nosing_friction_coeff", self.nosing_friction_coeff, 0.0, 2.0);
        v.range("cleat_traction_coeff", self.cleat_traction_coeff, 0.0, 3.0);
        v.range("cleat_engagement_deg", self.cleat_engagement_deg, 0.5, 45.0);
        v.range("full_engagement_nosings", self.full_engagement_nosings, 1.0, 6.0);
        v.range("slip_scale_straight", self.slip_scale_straight, 0.005, 1.0);
        v.range("slip_scale_angled", self.slip_scale_angled, 0.005, 2.0);
        v.range("slip_scale_floor", self.slip_scale_floor, 0.005, 1.0);
        v.range("slip_speed_gain_per_m_s", self.slip_speed_gain_per_m_s, 0.0, 10.0);
        v.range("slip_speed_floor_m_s", self.slip_speed_floor_m_s, 0.05, 1.0);
        v.ensure(
            "nosing_friction_coeff",
            self.nosing_friction_coeff + self.cleat_traction_coeff > 0.0,
            "a robot without any traction on the nosings cannot climb",
        );
    }
}

impl Validate for DisturbanceParams {
    fn validate(&self, v: &mut Validator) {
        v.range("ref_speed_m_s", self.ref_speed_m_s, 0.05, 3.0);
        v.range("flat_ground_scale", self.flat_ground_scale, 0.0, 1.0);
        v.section("yaw_torque", &self.yaw_torque);
        v.section("nosing_kick", &self.nosing_kick);
        v.section("roll", &self.roll);
    }
}

impl Validate for YawTorqueNoise {
    fn validate(&self, v: &mut Validator) {
        v.range("std_at_ref_nm", self.std_at_ref_nm, 0.0, 100.0);
        v.range("speed_exponent", self.speed_exponent, 0.0, 4.0);
        v.range(
            "correlation_time_at_ref_s",
            self.correlation_time_at_ref_s,
            0.005,
            10.0,
        );
        v.range(
            "correlation_speed_exponent",
            self.correlation_speed_exponent,
            0.0,
            2.0,
        );
    }
}

impl Validate for NosingKick {
    fn validate(&self, v: &mut Validator) {
        v.range(
            "yaw_impulse_std_at_ref_nm_s",
            self.yaw_impulse_std_at_ref_nm_s,
            0.0,
            20.0,
        );
        v.range("bump_height_at_ref_m", self.bump_height_at_ref_m, 0.0, 0.05);
        v.range("speed_exponent", self.speed_exponent, 0.0, 4.0);
        v.range("bump_decay_s", self.bump_decay_s, 0.005, 2.0);
    }
}

impl Validate for RollNoise {
    fn validate(&self, v: &mut Validator) {
        v.range("std_at_ref_deg", self.std_at_ref_deg, 0.0, 10.0);
        v.range("speed_exponent", self.speed_exponent, 0.0, 4.0);
        v.range("correlation_time_s", self.correlation_time_s, 0.005, 10.0);
    }
}

impl Validate for WallParams {
    fn validate(&self, v: &mut Validator) {
        v.range("stiffness_n_m", self.stiffness_n_m, 1e3, 1e5);
        v.range("damping_n_s_m", self.damping_n_s_m, 0.0, 2e3);
        v.range("friction_coeff", self.friction_coeff, 0.0, 2.0);
        v.range("contact_release_s", self.contact_release_s, 0.0, 5.0);
    }
}

impl Validate for SensorImperfections {
    fn validate(&self, v: &mut Validator) {
        v.section("gyro", &self.gyro);
        v.section("tilt", &self.tilt);
        v.section("laser", &self.laser);
        v.section("camera", &self.camera);
    }
}

impl Validate for GyroImperfections {
    fn validate(&self, v: &mut Validator) {
        v.range("scale_error_sigma", self.scale_error_sigma, 0.0, 0.1);
    }
}

impl Validate for TiltImperfections {
    fn validate(&self, v: &mut Validator) {
        v.range(
            "acceleration_sensitivity",
            self.acceleration_sensitivity,
            0.0,
            2.0,
        );
        v.range("mounting_bias_sigma_deg", self.mounting_bias_sigma_deg, 0.0, 5.0);
    }
}

impl Validate for LaserImperfections {
    fn validate(&self, v: &mut Validator) {
        v.range("noise_scale", self.noise_scale, 0.0, 10.0);
        v.range("dropout_probability", self.dropout_probability, 0.0, 0.5);
    }
}

impl Validate for CameraImperfections {
    fn validate(&self, v: &mut Validator) {
        v.range("pixel_noise_std", self.pixel_noise_std, 0.0, 50.0);
        v.range("latency_s", self.latency_s, 0.0, 0.5);
        let l = self.light_direction;
        v.ensure(
            "light_direction",
            l.iter().all(|c| c.is_finite()) && (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]) > 1e-6,
            "must be a finite, non-zero vector",
        );
        v.range("ambient", self.ambient, 0.0, 255.0);
        for (k, a) in [
            ("albedo_treads", self.albedo_treads),
            ("albedo_risers", self.albedo_risers),
            ("albedo_walls", self.albedo_walls),
            ("albedo_nosing", self.albedo_nosing),
        ] {
            v.range(k, a, 0.0, 255.0);
        }
        v.range("nosing_band_m", self.nosing_band_m, 0.0, 0.1);
    }
}

impl Scenario {
    /// Load `config/scenarios/<name>.toml` from the discovered configuration directory.
    pub fn load(name: &str) -> Result<Self, stair_config::ConfigError> {
        stair_config::ConfigDir::discover(None)?.load(&format!("scenarios/{name}.toml"))
    }
}
