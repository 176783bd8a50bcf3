//! The simulator proper: the vehicle and its sensors stepped together at the physics rate, with
//! every sensor sample produced at its own rate and delivered when the real device would have it
//! (gyro at once over CAN, tilt after its serial output word, laser after its telegram, camera after
//! the frame grabber). No clock, no I/O: the fast mode drives it in a loop, and the realtime
//! binary will drive it from a timer.

use std::collections::VecDeque;

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use stair_config::robot::RobotModel;

use crate::geometry::Staircase;
use crate::scenario::Scenario;
use crate::sensors::Pose;
use crate::sensors::camera::{CameraModel, Frame};
use crate::sensors::gyro::{GyroModel, GyroSample};
use crate::sensors::laser::{LaserModel, Scan};
use crate::sensors::tilt::{TiltModel, TiltSample};
use crate::truth::Truth;
use crate::vehicle::{Command, Vehicle, VehicleModel};

/// A sensor sample handed to the robot's software.
#[derive(Debug, Clone, PartialEq)]
pub enum Delivery {
    Gyro(GyroSample),
    Tilt(TiltSample),
    Scan(Scan),
    Frame(Frame),
}

/// Independent seeds for each random stream, derived from the run's seed (SplitMix64), so adding
/// noise to one sensor never changes another's.
pub fn sub_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(stream + 1));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Vehicle plus sensors on one staircase.
#[derive(Debug)]
pub struct Simulator {
    vehicle: Vehicle,
    gyro: GyroModel,
    tilt: TiltModel,
    laser: LaserModel,
    camera: CameraModel,
    dt: f64,
    steps: u64,
    gyro_k: u64,
    tilt_k: u64,
    laser_k: u64,
    camera_k: u64,
    pending: VecDeque<(f64, Delivery)>,
    spare_frames: Vec<Frame>,
    serial_delays: bool,
    last_position: Vector3<f64>,
    last_velocity: Vector3<f64>,
    /// Start pose actually used (x, y, heading), after the per-seed perturbation.
    pub start: (f64, f64, f64),
}

impl Simulator {
    pub fn new(scenario: &Scenario, robot: &RobotModel, seed: u64) -> Self {
        let stairs = Staircase::new(&scenario.staircase);
        let mut placement = ChaCha8Rng::seed_from_u64(sub_seed(seed, 0));
        let mut g = || -> f64 { StandardNormal.sample(&mut placement) };
        let st = &scenario.start;
        let start = (
            -st.distance_to_first_riser_m,
            st.lateral_offset_m + st.lateral_sigma_m * g(),
            (st.heading_deg + st.heading_sigma_deg * g()).to_radians(),
        );
        let model = VehicleModel::new(robot, scenario);
        let rng = ChaCha8Rng::seed_from_u64(sub_seed(seed, 1));
        let vehicle = Vehicle::new(model, stairs.clone(), scenario.clone(), start, rng);
        let sensors = &robot.sensors;
        let imp = &scenario.sensors;
        let mut sim = Self {
            gyro: GyroModel::new(&sensors.gyro, &imp.gyro, sub_seed(seed, 2)),
            tilt: TiltModel::new(&sensors.tilt, &imp.tilt, sub_seed(seed, 3)),
            laser: LaserModel::new(&sensors.laser, &imp.laser, sub_seed(seed, 4)),
            camera: CameraModel::new(&sensors.camera, &imp.camera, &stairs, sub_seed(seed, 5)),
            vehicle,
            dt: scenario.run.physics_step_s,
            steps: 0,
            gyro_k: 0,
            tilt_k: 0,
            laser_k: 0,
            camera_k: 0,
            pending: VecDeque::new(),
            spare_frames: Vec::new(),
            serial_delays: true,
            last_position: Vector3::zeros(),
            last_velocity: Vector3::zeros(),
            start,
        };
        sim.last_position = sim.vehicle.position();
        let pose = sim.pose();
        sim.tilt.advance(0.0, &pose.rotation, &Vector3::zeros());
        sim.gyro.sample(0.0, &pose.rotation);
        sim
    }

    pub fn time(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    pub fn physics_step(&self) -> f64 {
        self.dt
    }

    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// Mutable access to the plant, for tests that set up a state directly and for fault injection.
    pub fn vehicle_mut(&mut self) -> &mut Vehicle {
        &mut self.vehicle
    }

    pub fn staircase(&self) -> &Staircase {
        self.vehicle.staircase()
    }

    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    pub fn laser(&self) -> &LaserModel {
        &self.laser
    }

    pub fn gyro(&self) -> &GyroModel {
        &self.gyro
    }

    pub fn pose(&self) -> Pose {
        Pose {
            rotation: self.vehicle.orientation(),
            position: self.vehicle.position(),
        }
    }

    pub fn truth(&self) -> Truth {
        Truth::of(&self.vehicle)
    }

    /// Whether the serial lines' transmission delays are modelled here (the default: tilt words and
    /// laser telegrams are delivered when their last byte would have arrived). The realtime binary
    /// turns this off: there the samples go to device emulators on paced pseudo-terminals, the line
    /// itself takes that time, and modelling it here too would count it twice. Off, a tilt sample
    /// is handed over when measured and a scan when its sweep is complete.
    pub fn set_serial_line_delays(&mut self, modelled: bool) {
        self.serial_delays = modelled;
    }

    /// Give a delivered frame's buffer back for reuse.
    pub fn recycle_frame(&mut self, frame: Frame) {
        if self.spare_frames.len() < 4 {
            self.spare_frames.push(frame);
        }
    }

    fn queue(&mut self, at: f64, d: Delivery) {
        let pos = self
            .pending
            .iter()
            .position(|(t, _)| *t > at)
            .unwrap_or(self.pending.len());
        self.pending.insert(pos, (at, d));
    }

    /// One physics step under `cmd`. Samples due now are appended to `out` in delivery order;
    /// `wants_frame(t)` is asked at each camera capture time and a frame is rendered only if it says so.
    pub fn step(&mut self, cmd: &Command, wants_frame: &mut dyn FnMut(f64) -> bool, out: &mut Vec<Delivery>) {
        self.vehicle.step(cmd, self.dt);
        self.steps += 1;
        let t = self.time();
        let eps = 1e-9;
        let pose = self.pose();
        let velocity = (pose.position - self.last_position) / self.dt;
        let accel = (velocity - self.last_velocity) / self.dt;
        self.last_position = pose.position;
        self.last_velocity = velocity;
        let accel = if self.steps > 2 { accel } else { Vector3::zeros() };
        self.tilt.advance(self.dt, &pose.rotation, &accel);

        if t + eps >= (self.gyro_k + 1) as f64 * self.gyro.period_s {
            self.gyro_k += 1;
            out.push(Delivery::Gyro(self.gyro.sample(t, &pose.rotation)));
        }
        if t + eps >= (self.tilt_k + 1) as f64 * self.tilt.period_s {
            self.tilt_k += 1;
            let s = self.tilt.sample(t);
            let delay = if self.serial_delays {
                self.tilt.delivery_delay_s
            } else {
                0.0
            };
            self.queue(t + delay, Delivery::Tilt(s));
        }
        if t + eps >= self.laser.acquisition_time(self.laser_k) {
            let scan = self.laser.scan(t, self.vehicle.staircase(), &pose);
            let at = if self.serial_delays {
                self.laser.delivery_time(self.laser_k).max(t)
            } else {
                t
            };
            self.laser_k += 1;
            self.queue(at, Delivery::Scan(scan));
        }
        if t + eps >= (self.camera_k + 1) as f64 * self.camera.period_s {
            self.camera_k += 1;
            if wants_frame(t) {
                let mut frame = self
                    .spare_frames
                    .pop()
                    .unwrap_or_else(|| self.camera.blank_frame());
                self.camera.render(t, &pose, &mut frame);
                self.queue(t + self.camera.latency_s, Delivery::Frame(frame));
            }
        }
        while self.pending.front().is_some_and(|(at, _)| *at <= t + eps) {
            if let Some((_, d)) = self.pending.pop_front() {
                out.push(d);
            }
        }
    }
}
