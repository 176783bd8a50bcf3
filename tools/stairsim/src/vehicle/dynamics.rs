//! The equations of motion of the tracked vehicle on the staircase, stepped at a fixed rate.
//!
//! Planar motion in the support plane (the plane the tracks rest in, inclined by `slope` along S's x):
//!
//! ```text
//! m dv/dt      = F_L + F_R - m g sin(slope) cos(theta) - F_roll + F_wall,x          (+ m omega v_lat)
//! m dv_lat/dt  = m g sin(slope) sin(theta) - F_lat + F_wall,y                       (- m omega v)
//! I_z domega/dt = (b/2)(F_R - F_L) + m g d_CG sin(slope) sin(theta) - M_r + T_dist + M_wall
//! ```
//!
//! This is paper eq. 32 with T_O = (b/2)(F_R - F_L) in the team's counter-clockwise convention
//! (omega = (V_R - V_L)/b; the paper writes (V_L - V_R)/b with its own sign). The track forces are
//! not assumed: each track's speed is a state driven by its motor torque (`drives`) against the
//! traction force (`slip`), so T_O = k_veh (omega_des - omega) emerges as the stiff-drive limit.
//!
//! Turning resistance. Implemented: M_r = (mu N L / 4) * u / sqrt(u^2 + v_s^2 + v_e^2) with u = |omega| L/4,
//! the lateral sliding speed at the mean lever arm L/4 of a uniformly loaded track, v_s the tracks'
//! longitudinal slip speed and v_e the shear-deformation speed (`lateral_slide_ref_m_s`). Turning
//! from rest this is Wong's skid-steer result mu W L / 4, opposing omega; the paper's extracted
//! "mu W / 2L" is not even a moment (N/m), so it is read as a garbled mu W L / 4. While the tracks slip
//! along the flight, Coulomb friction points along the total sliding velocity (friction circle),
//! so the resistance becomes viscous instead of locking small heading errors: that is why the real
//! robot behaves as the paper's inverted pendulum. Lateral sliding is resisted the same way.

use nalgebra::{Rotation3, Vector3};
use rand_chacha::ChaCha8Rng;

use super::contact::{ContactCounter, PlanarState, WallTouch, wall_forces};
use super::disturbance::Disturbances;
use super::drives::TrackDrive;
use super::model::VehicleModel;
use super::slip::{ContactState, Traction};
use super::support::{BarPose, rest_pose, riser_contact};
use crate::geometry::Staircase;
use crate::scenario::Scenario;

/// What the robot commands: left and right track speed set-points (m/s, positive forward) and the
/// arm angle set-point (rad, positive raised above the track line).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    pub left_m_s: f64,
    pub right_m_s: f64,
    pub arm_rad: f64,
}

/// Phase of a climb, from the geometry of the support.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Phase {
    /// On the floor in front of the stairs.
    Approach,
    /// Getting onto the first steps (arms or tracks on the first nosing, rear still low).
    Mounting,
    /// Lying on the nosings of the flight.
    Flight,
    /// Front past the last nosing, still pitched up.
    Cresting,
    /// Past the last nosing with the tilt levelled out.
    Landing,
}

impl Phase {
    /// The phase's code on the wire (`SimTruth::phase`): the one mapping from this enum to
    /// `shm_types::SimPhase`'s codes, so readers of the truth topic decode it without this crate.
    pub fn code(self) -> u8 {
        use shm_types::SimPhase;
        match self {
            Phase::Approach => SimPhase::APPROACH,
            Phase::Mounting => SimPhase::MOUNTING,
            Phase::Flight => SimPhase::FLIGHT,
            Phase::Cresting => SimPhase::CRESTING,
            Phase::Landing => SimPhase::LANDING,
        }
    }
}

/// The complete mechanical state.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleState {
    /// Horizontal position of the centre of rotation O in S.
    pub x: f64,
    pub y: f64,
    /// Heading in the support plane (rad, counter-clockwise positive) and yaw rate about body z.
    pub theta: f64,
    pub omega: f64,
    /// Ground velocity along body x and body y, m/s.
    pub v: f64,
    pub v_lat: f64,
    /// Track surface speeds (what the encoders see), left and right.
    pub track_speed: [f64; 2],
    pub track_force: [f64; 2],
    pub drives: [TrackDrive; 2],
    pub arm: f64,
    /// Support-plane inclination along x, its height at O, and roll (left side up positive), with rates.
    pub slope: f64,
    pub slope_rate: f64,
    pub z: f64,
    pub z_rate: f64,
    pub roll: f64,
    pub roll_rate: f64,
    /// Quasi-static rest poses of the two tracks this step.
    pub bars: [BarPose; 2],
    pub riser_depth: [f64; 2],
    pub touch: WallTouch,
}

/// The vehicle on a staircase.
#[derive(Debug, Clone)]
pub struct Vehicle {
    pub model: VehicleModel,
    pub state: VehicleState,
    stairs: Staircase,
    scenario: Scenario,
    disturbances: Disturbances,
    rng: ChaCha8Rng,
    pub wall_counters: [ContactCounter; 3],
    front_step: [i64; 2],
    last_riser_depth: [f64; 2],
    t: f64,
}

const SIDE: [f64; 2] = [1.0, -1.0];

impl Vehicle {
    /// A vehicle at rest at the start pose (already perturbed by the caller).
    pub fn new(
        model: VehicleModel,
        stairs: Staircase,
        scenario: Scenario,
        start: (f64, f64, f64),
        rng: ChaCha8Rng,
    ) -> Self {
        let arm = scenario.start.arm_angle_deg.to_radians();
        let state = VehicleState {
            x: start.0,
            y: start.1,
            theta: start.2,
            omega: 0.0,
            v: 0.0,
            v_lat: 0.0,
            track_speed: [0.0; 2],
            track_force: [0.0; 2],
            drives: [TrackDrive::default(); 2],
            arm,
            slope: 0.0,
            slope_rate: 0.0,
            z: 0.0,
            z_rate: 0.0,
            roll: 0.0,
            roll_rate: 0.0,
            bars: [BarPose::default(); 2],
            riser_depth: [0.0; 2],
            touch: WallTouch::default(),
        };
        let mut v = Self {
            model,
            state,
            stairs,
            scenario,
            disturbances: Disturbances::default(),
            rng,
            wall_counters: [ContactCounter::default(); 3],
            front_step: [0; 2],
            last_riser_depth: [0.0; 2],
            t: 0.0,
        };
        v.settle();
        v.front_step = [0, 1].map(|i| v.front_step_index(i));
        v
    }

    pub fn staircase(&self) -> &Staircase {
        &self.stairs
    }

    pub fn time(&self) -> f64 {
        self.t
    }

    /// Put the body onto its rest pose at once (start-up).
    fn settle(&mut self) {
        let (slope, z, roll) = self.support_targets();
        let s = &mut self.state;
        (s.slope, s.z, s.roll) = (slope, z, roll);
    }

    /// Horizontal x of track `i`'s station of O.
    fn track_x(&self, i: usize) -> f64 {
        let s = &self.state;
        s.x - SIDE[i] * self.model.track_separation / 2.0 * s.theta.sin() * s.slope.cos()
    }

    fn front_step_index(&self, i: usize) -> i64 {
        let s = &self.state;
        let front = self.track_x(i) + self.model.bar.front * s.theta.cos() * s.slope.cos();
        (front / self.stairs.run).floor() as i64
    }

    /// Rest poses of both tracks -> target slope, height and roll of the body (bumps included).
    fn support_targets(&mut self) -> (f64, f64, f64) {
        let s = &self.state;
        let (theta, arm) = (s.theta, s.arm);
        // Each track is judged from its own pose on the stairs (its rest pose of the last step),
        // not from the body's: at an angle to the first riser one track's arm is on the nosing
        // while the other is still on the floor, and the body's mean pitch would put the first
        // track's outline below the nosing it already rides, blocking it there for good.
        let blocked = [0, 1].map(|i| {
            let m = &self.model;
            let own = &s.bars[i];
            riser_contact(
                &self.stairs,
                &m.bar,
                self.track_x(i),
                own.z,
                own.slope,
                theta,
                arm,
                m.front_climb_height,
            )
        });
        let bars = [0, 1].map(|i| {
            rest_pose(
                &self.stairs,
                &self.model.bar,
                self.track_x(i),
                theta,
                arm,
                blocked[i].1,
            )
        });
        self.state.riser_depth = [blocked[0].0, blocked[1].0];
        self.state.bars = bars;
        let b = self.model.track_separation;
        let slope = 0.5 * (bars[0].slope + bars[1].slope);
        let plane_diff = -slope.tan() * b * theta.sin();
        let roll_geo = (((bars[0].z - bars[1].z) - plane_diff) / b)
            .clamp(-1.0, 1.0)
            .asin();
        let d = &self.disturbances;
        let pitch_bump = 0.5 * (d.bump[0] + d.bump[1]) / self.model.contact_length;
        let roll_bump = 0.5 * (d.bump[0] - d.bump[1]) / b + d.roll;
        let z = 0.5 * (bars[0].z + bars[1].z) + 0.25 * (d.bump[0] + d.bump[1]);
        (slope + pitch_bump, z, roll_geo + roll_bump)
    }

    /// Advance by `dt` under `cmd`.
    pub fn step(&mut self, cmd: &Command, dt: f64) {
        let m = self.model.clone();
        // Arms: rate-limited toward the set-point.
        let arm_target = if cmd.arm_rad.is_finite() {
            cmd.arm_rad.clamp(-1.5, 1.5)
        } else {
            self.state.arm
        };
        let max_step = m.arm_rate * dt;
        self.state.arm += (arm_target - self.state.arm).clamp(-max_step, max_step);

        // Support: second-order response toward the quasi-static rest pose.
        let (slope_t, z_t, roll_t) = self.support_targets();
        let (w, zeta) = (m.support_omega, m.support_damping);
        let s = &mut self.state;
        for (x, rate, target) in [
            (&mut s.slope, &mut s.slope_rate, slope_t),
            (&mut s.z, &mut s.z_rate, z_t),
            (&mut s.roll, &mut s.roll_rate, roll_t),
        ] {
            *rate += (w * w * (target - *x) - 2.0 * zeta * w * *rate) * dt;
            *x += *rate * dt;
        }

        let s = self.state.clone();
        let (sin_sl, cos_sl) = s.slope.sin_cos();
        let (sin_th, cos_th) = s.theta.sin_cos();
        let normal = m.weight() * cos_sl.max(0.0);
        let half_b = m.track_separation / 2.0;
        let ground = [s.v - s.omega * half_b, s.v + s.omega * half_b];
        let commands = [cmd.left_m_s, cmd.right_m_s];

        // Drives and tracks: implicit step of each track's speed against its traction.
        let mut force = [0.0; 2];
        let mut slip_speed = 0.0;
        let mut engagement = 0.0;
        let mut drives = s.drives;
        let mut track_speed = s.track_speed;
        for i in 0..2 {
            let torque = drives[i].step(&m.drive, commands[i], track_speed[i], dt);
            let bar = &s.bars[i];
            let contact = ContactState {
                normal_load: normal / 2.0,
                nosings: bar.nosings,
                on_stairs: bar.on_stairs,
            };
            let traction = Traction::new(&self.scenario.slip, &contact, s.theta, track_speed[i]);
            engagement += 0.5 * traction.engagement;
            let (f, df) = traction.force(track_speed[i], ground[i]);
            let drive_force = torque * m.drive.force_per_torque();
            let dv = dt * (drive_force - f) / (m.track_mass + dt * df);
            track_speed[i] += dv;
            force[i] = f + df * dv;
            slip_speed += 0.5 * (track_speed[i] - ground[i]).abs();
        }

        // Disturbances and nosing kicks.
        let on_stairs = 0.5 * (s.bars[0].on_stairs + s.bars[1].on_stairs);
        self.disturbances
            .step(&self.scenario.disturbance, s.v, on_stairs, dt, &mut self.rng);
        let mut impulse = 0.0;
        for i in 0..2 {
            let k = self.front_step_index(i);
            if k > self.front_step[i] && k >= 0 && (k as usize) < self.stairs.steps {
                impulse += self
                    .disturbances
                    .nosing_kick(&self.scenario.disturbance, i, s.v, &mut self.rng);
            }
            self.front_step[i] = k;
        }

        // Contacts: walls, and risers a track cannot mount.
        let planar = PlanarState {
            x: s.x,
            y: s.y,
            theta: s.theta,
            cos_slope: cos_sl,
            v: s.v,
            v_lat: s.v_lat,
            omega: s.omega,
        };
        let wp = &self.scenario.wall;
        let (mut ext, touch) = wall_forces(wp, &self.stairs, &planar, &m.footprint(s.arm));
        let riser_depth = self.state.riser_depth;
        for i in 0..2 {
            let depth = riser_depth[i];
            if depth > 0.0 {
                let rate = (depth - self.last_riser_depth[i]) / dt;
                let push = (wp.stiffness_n_m * depth + wp.damping_n_s_m * rate).max(0.0);
                ext.add(planar.force_at(m.bar.front, SIDE[i] * half_b, -push, 0.0));
            }
        }
        self.last_riser_depth = riser_depth;

        // Resistances (friction circle: sliding along the flight frees the tracks sideways).
        let mu_n = m.lateral_resistance_coeff * normal;
        let lever = m.contact_length / 4.0;
        let u = s.omega * lever;
        let ve2 = slip_speed * slip_speed + m.lateral_slide_ref * m.lateral_slide_ref;
        let turning = mu_n * lever * u / (u * u + ve2).sqrt();
        let lateral = mu_n * s.v_lat / (s.v_lat * s.v_lat + ve2).sqrt();
        let rolling = m.rolling_resistance * normal * (s.v / 0.05).tanh();
        let gravity_along = m.weight() * sin_sl;

        let fx = force[0] + force[1] - gravity_along * cos_th - rolling + ext.fx;
        let fy = gravity_along * sin_th - lateral + ext.fy;
        let grip = if self.scenario.disturbance.yaw_torque.follows_cleat_engagement {
            engagement
        } else {
            1.0
        };
        let mz = half_b * (force[1] - force[0]) + m.weight() * m.cg_ahead * sin_sl * sin_th - turning
            + grip * self.disturbances.yaw_torque
            + ext.mz;

        let st = &mut self.state;
        st.drives = drives;
        st.track_speed = track_speed;
        st.track_force = force;
        st.touch = touch;
        st.v += (fx / m.mass + s.omega * s.v_lat) * dt;
        st.v_lat += (fy / m.mass - s.omega * s.v) * dt;
        st.omega += (mz * dt + impulse) / m.yaw_inertia;
        st.theta += st.omega * dt;
        let (sin_th, cos_th) = st.theta.sin_cos();
        st.x += (st.v * cos_th - st.v_lat * sin_th) * cos_sl * dt;
        st.y += (st.v * sin_th + st.v_lat * cos_th) * dt;

        self.t += dt;
        let release = wp.contact_release_s;
        let t = self.t;
        for (c, on) in self
            .wall_counters
            .iter_mut()
            .zip([touch.left, touch.right, touch.top])
        {
            c.update(t, on, release);
        }
    }

    /// Orientation of the body in S: R_SB = Ry(-slope) Rz(theta) Rx(roll).
    pub fn orientation(&self) -> Rotation3<f64> {
        let s = &self.state;
        Rotation3::from_axis_angle(&Vector3::y_axis(), -s.slope)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), s.theta)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), s.roll)
    }

    /// Position of O (on the track line) in S.
    pub fn position(&self) -> Vector3<f64> {
        Vector3::new(self.state.x, self.state.y, self.state.z)
    }

    /// A point fixed in the body (body frame, from O) expressed in S.
    pub fn body_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.position() + self.orientation() * p
    }

    /// Total wall contacts so far (left, right and top walls).
    pub fn wall_contacts(&self) -> u32 {
        self.wall_counters.iter().map(|c| c.count).sum()
    }

    /// Phase of the climb from the support geometry.
    pub fn phase(&self) -> Phase {
        let s = &self.state;
        let alpha = self.stairs.inclination();
        let last = self.stairs.last_nosing_x();
        let front = s.x + self.model.bar.front * s.theta.cos() * s.slope.cos();
        let on_stairs = s.bars[0].on_stairs.max(s.bars[1].on_stairs);
        if s.x > last && s.slope < 0.5 * alpha {
            Phase::Landing
        } else if front > last + 0.02 && s.x > 0.0 {
            Phase::Cresting
        } else if (s.slope - alpha).abs() < 3f64.to_radians() && s.x > 0.0 {
            Phase::Flight
        } else if s.slope > 1f64.to_radians() || on_stairs > 0.0 || s.x > 0.0 {
            Phase::Mounting
        } else {
            Phase::Approach
        }
    }
}
