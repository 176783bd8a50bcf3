//! [`Stack`]: the robot's software as one [`Autonomy`] — the real perception, estimator and
//! controller libraries, wired as the processes wire them, fed only with the simulator's sensor
//! samples.
//!
//! Timing. Each sample reaches the software at the time the simulator delivers it (its device's
//! own delay: the laser's telegram, the camera's frame grabber, the tilt sensor's serial word).
//! Perception runs on it at once and its result reaches the estimator `delays.*` later (the compute
//! time). The estimator fuses a result at its `stamp`: the sample's own time when late
//! measurements are handled, its arrival time otherwise. Gyros are propagated as they arrive, and
//! the controller is stepped at its own rate with whatever has arrived by then.

use std::cell::RefCell;

use controller::{Algorithm as ControlLaw, Controller, ControllerParams, Decimator, Inputs};
use estimator::{AttitudeFilter, FilterSettings, MotionSettings, TrackMotion};
use perception::PerceptionParams;
use perception::laser::{LaserOutcome, ScanGeometry, WallExtractor};
use perception::vision::{CameraModel, StairEdgeDetector, VisionOutcome};
use serde::Serialize;
use stair_config::robot::RobotModel;
use stairsim::sensors::camera::Frame;
use stairsim::sensors::gyro::GyroSample;
use stairsim::sensors::laser::Scan;
use stairsim::sensors::tilt::TiltSample;
use stairsim::{Autonomy, TrackFeedback};

use crate::Algorithm;
use crate::delay::DelayLine;
use crate::params::{DelayParams, EvalParams, WiringParams};
use crate::sim_io::{scan_ranges_m, sim_command};
use crate::wiring::{self, Stamped};

/// What one algorithm runs, resolved from the configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Pipeline {
    pub algorithm: Algorithm,
    /// Frames processed per second; `None`: every frame.
    pub vision_rate_hz: Option<f64>,
    pub use_laser: bool,
    /// The attitude Kalman filter (model-based algorithms); without it the controller acts on vision.
    pub use_filter: bool,
    pub fuse_at_measurement_time: bool,
    pub landing_slow_down: bool,
    /// Vision fits the body's roll on the nosings (perception.toml `fit_plane_roll`, replaced here).
    pub fit_plane_roll: bool,
    pub controller: ControllerParams,
}

impl Pipeline {
    /// The pipeline of `algorithm`: its profile in `eval` applied to `base` (config/controller.toml).
    pub fn new(algorithm: Algorithm, eval: &EvalParams, base: &ControllerParams) -> Self {
        // At the camera's own 30 Hz every frame is taken without a decimator: frames land on the
        // 1 ms physics grid up to a millisecond early, and a fixed 30 Hz grid would drop them.
        let decimated = |hz: f64| (hz < 29.999).then_some(hz);
        match algorithm {
            Algorithm::Baseline => Self {
                algorithm,
                vision_rate_hz: Some(base.baseline.rate_hz),
                use_laser: false,
                use_filter: false,
                fuse_at_measurement_time: false,
                landing_slow_down: false,
                // The previous algorithm's vision, as published.
                fit_plane_roll: false,
                controller: base.clone(),
            },
            Algorithm::Paper | Algorithm::Beyond => {
                let p = if algorithm == Algorithm::Paper {
                    &eval.paper
                } else {
                    &eval.beyond
                };
                Self {
                    algorithm,
                    vision_rate_hz: decimated(p.vision_rate_hz),
                    use_laser: p.use_laser,
                    use_filter: true,
                    fuse_at_measurement_time: p.fuse_at_measurement_time,
                    landing_slow_down: p.landing_slow_down,
                    fit_plane_roll: p.fit_plane_roll,
                    controller: p.controller.apply(base),
                }
            }
        }
    }
}

/// Counts of what went through the pipeline in one climb.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct PipelineStats {
    pub scans: u64,
    pub laser_observations: u64,
    pub frames: u64,
    pub vision_observations: u64,
    /// Headings and tilts fused by the estimator, and refused by it (gate, range, age).
    pub headings_fused: u64,
    pub headings_refused: u64,
    pub headings_fused_late: u64,
    pub tilts_fused: u64,
    pub tilts_refused: u64,
    /// Tilt readings with the tracks' acceleration taken out (estimator.toml `[motion]`).
    pub tilts_compensated: u64,
    /// Held back while the estimator waited for a still start.
    pub held_for_rest: u64,
    /// Inputs the controller refused (attitude, centre, wall ahead), over all steps.
    pub controller_rejections: u64,
}

/// A perception result or a tilt reading on its way to the estimator.
#[derive(Debug, Clone)]
enum Observation {
    Tilt(TiltSample),
    Laser { measured_s: f64, outcome: LaserOutcome },
    Vision { measured_s: f64, outcome: VisionOutcome },
}

/// The robot's software in the simulator's fast mode.
#[derive(Debug)]
pub struct Stack {
    pipeline: Pipeline,
    wiring: WiringParams,
    delays: DelayParams,
    laser: WallExtractor,
    laser_geometry: ScanGeometry,
    ranges: Vec<f64>,
    vision: StairEdgeDetector,
    frame_gate: Option<RefCell<Decimator>>,
    filter: Option<AttitudeFilter>,
    /// The tracks' acceleration from the drive reports, taken out of the tilt readings.
    motion: TrackMotion,
    gyro_rad_s: [f64; 3],
    controller: Controller,
    tilt_sigma_rad: f64,
    pending: DelayLine<Observation>,
    first_gyro_s: Option<f64>,
    gyro_z_rad_s: f64,
    /// Baseline inputs: the latest tilt pitch and vision heading.
    tilt_pitch: Option<Stamped<f64>>,
    vision_heading: Option<Stamped<f64>>,
    /// ln(d_L/d_R) of the latest laser scan and of the latest frame (`None` when that scan or frame
    /// did not see both walls).
    laser_centre: Option<Stamped<f64>>,
    vision_centre: Option<Stamped<f64>>,
    wall_ahead: Option<Stamped<f64>>,
    stats: PipelineStats,
    last_command: Option<controller::Command>,
    log: Option<Vec<LogEntry>>,
}

/// One line of the optional event log (for diagnosis and plots; off by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LogEntry {
    /// A perception result handed over at `t`, taken at `measured_s`.
    Laser {
        t: f64,
        measured_s: f64,
        heading_rad: f64,
        ln_ratio: Option<f64>,
    },
    Vision {
        t: f64,
        measured_s: f64,
        heading_rad: f64,
        ln_ratio: Option<f64>,
    },
    /// A controller step: the attitude it acted on and what it commanded.
    Step {
        t: f64,
        heading_rad: Option<f64>,
        yaw_rate_rad_s: Option<f64>,
        reference_rad: f64,
        yaw_rate_cmd_rad_s: f64,
        forward_m_s: f64,
    },
}

impl Stack {
    /// The stack for `pipeline` on `robot`, the estimator told `tilt_sigma_rad` for each
    /// inclinometer reading (estimator.toml `process.tilt_sigma_deg`, as the estimator process) and
    /// taking the tracks' acceleration out of it as `motion` says; fails only if the controller's
    /// design fails.
    pub fn new(
        pipeline: Pipeline,
        robot: &RobotModel,
        perception: &PerceptionParams,
        filter: &FilterSettings,
        tilt_sigma_rad: f64,
        motion: MotionSettings,
        eval: &EvalParams,
    ) -> Result<Self, controller::DesignError> {
        let law = if pipeline.use_filter {
            ControlLaw::ModelBased
        } else {
            ControlLaw::Baseline
        };
        let controller = Controller::with_algorithm(robot, &pipeline.controller, law)?;
        let laser_geometry = ScanGeometry::from_robot(&robot.sensors.laser);
        Ok(Self {
            laser: WallExtractor::new(perception.laser.clone(), laser_geometry),
            laser_geometry,
            ranges: Vec::with_capacity(robot.sensors.laser.beams as usize),
            vision: StairEdgeDetector::new(
                CameraModel::from_robot(&robot.sensors.camera),
                perception::vision::VisionParams {
                    fit_plane_roll: pipeline.fit_plane_roll,
                    ..perception.vision.clone()
                },
            ),
            frame_gate: pipeline.vision_rate_hz.map(|hz| RefCell::new(Decimator::new(hz))),
            filter: pipeline.use_filter.then(|| AttitudeFilter::new(*filter)),
            motion: TrackMotion::new(motion),
            gyro_rad_s: [0.0; 3],
            controller,
            tilt_sigma_rad,
            wiring: eval.wiring.clone(),
            delays: eval.delays.clone(),
            pipeline,
            pending: DelayLine::default(),
            first_gyro_s: None,
            gyro_z_rad_s: 0.0,
            tilt_pitch: None,
            vision_heading: None,
            laser_centre: None,
            vision_centre: None,
            wall_ahead: None,
            stats: PipelineStats::default(),
            last_command: None,
            log: None,
        })
    }

    /// Record every perception result and controller step from now on (see [`LogEntry`]).
    pub fn enable_log(&mut self) {
        self.log.get_or_insert_with(Vec::new);
    }

    pub fn log(&self) -> &[LogEntry] {
        self.log.as_deref().unwrap_or(&[])
    }

    fn record(&mut self, e: LogEntry) {
        if let Some(l) = &mut self.log {
            l.push(e);
        }
    }

    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    pub fn stats(&self) -> PipelineStats {
        let mut s = self.stats;
        s.controller_rejections = self.controller.rejections().total();
        if let Some(f) = &self.filter {
            let c = f.counters();
            s.headings_fused = c.laser_heading.accepted + c.vision_heading.accepted;
            s.headings_refused = c.laser_heading.rejected.total() + c.vision_heading.rejected.total();
            s.headings_fused_late = c.laser_heading.fused_late + c.vision_heading.fused_late;
            s.tilts_fused = c.tilt.accepted;
            s.tilts_refused = c.tilt.rejected.total();
        }
        s
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    pub fn filter(&self) -> Option<&AttitudeFilter> {
        self.filter.as_ref()
    }

    /// The last command the controller gave.
    pub fn last_command(&self) -> Option<&controller::Command> {
        self.last_command.as_ref()
    }

    /// The time an observation taken at `measured_s` and arriving at `now_s` is fused at.
    fn stamp(&self, measured_s: f64, now_s: f64) -> f64 {
        if self.pipeline.fuse_at_measurement_time {
            measured_s
        } else {
            now_s
        }
    }

    /// Whether the estimator may take absolute measurements yet (a still start first).
    fn rested(&self, now_s: f64) -> bool {
        self.first_gyro_s
            .is_some_and(|t0| now_s - t0 >= self.wiring.rest_before_fusing_s)
    }

    /// Hand every result that is ready by `now_s` to the estimator and the controller's inputs.
    fn release(&mut self, now_s: f64) {
        while let Some(obs) = self.pending.pop_due(now_s) {
            match obs {
                Observation::Tilt(s) => self.take_tilt(&s, now_s),
                Observation::Laser { measured_s, outcome } => {
                    if let Ok(walls) = outcome {
                        self.take_laser(&walls, measured_s, now_s);
                    }
                }
                Observation::Vision { measured_s, outcome } => {
                    if let Ok(edges) = outcome {
                        self.take_vision(&edges, measured_s, now_s);
                    }
                }
            }
        }
    }

    fn take_tilt(&mut self, s: &TiltSample, now_s: f64) {
        if s.out_of_range {
            // As the estimator process: the TCM2's E002 is a saturated inclinometer.
            if let Some(f) = &mut self.filter
                && self.first_gyro_s.is_some()
            {
                f.refuse_tilt(estimator::Rejection::Saturated);
            }
            return;
        }
        let stamp = self.stamp(s.measured_s, now_s);
        self.tilt_pitch = Some(Stamped::new(stamp, s.pitch_rad));
        let rested = self.rested(now_s);
        if let Some(f) = &mut self.filter {
            if !rested {
                self.stats.held_for_rest += 1;
                return;
            }
            let (m, compensated) = wiring::compensated_tilt_measurement(
                &self.motion,
                s.pitch_rad,
                s.roll_rad,
                self.tilt_sigma_rad,
                s.measured_s,
                stamp,
            );
            self.stats.tilts_compensated += u64::from(compensated);
            let _ = f.update_tilt(&m);
        }
    }

    fn take_laser(&mut self, walls: &perception::laser::LaserWalls, measured_s: f64, now_s: f64) {
        self.record(LogEntry::Laser {
            t: now_s,
            measured_s,
            heading_rad: walls.heading_rad,
            ln_ratio: wiring::laser_centre(walls),
        });
        let stamp = self.stamp(measured_s, now_s);
        let rested = self.rested(now_s);
        let Some(f) = &mut self.filter else { return };
        if !rested {
            self.stats.held_for_rest += 1;
            return;
        }
        let _ = f.update_heading(&wiring::laser_heading(walls, stamp));
        self.laser_centre = wiring::laser_centre(walls).map(|c| Stamped::new(stamp, c));
        // As the controller process: the latest scan's wall ahead, if it has one. (The sequencer
        // uses it only on the flight; there, with the scan plane parallel to the flight, the across
        // segment is the wall at the top of the landing.)
        if self.pipeline.landing_slow_down {
            self.wall_ahead = walls.wall_ahead_m().map(|d| Stamped::new(stamp, d));
        }
    }

    fn take_vision(&mut self, edges: &perception::vision::StairEdges, measured_s: f64, now_s: f64) {
        self.record(LogEntry::Vision {
            t: now_s,
            measured_s,
            heading_rad: edges.heading_rad,
            ln_ratio: wiring::vision_centre(edges),
        });
        let stamp = self.stamp(measured_s, now_s);
        let rested = self.rested(now_s);
        match &mut self.filter {
            None => {
                // The previous algorithm: vision is the heading (and the centre), unfiltered.
                self.vision_heading = Some(Stamped::new(measured_s, edges.heading_rad));
                self.vision_centre = wiring::vision_centre(edges).map(|c| Stamped::new(measured_s, c));
            }
            Some(f) => {
                if !rested {
                    self.stats.held_for_rest += 1;
                    return;
                }
                let _ = f.update_heading(&wiring::vision_heading(edges, stamp));
                self.vision_centre = wiring::vision_centre(edges).map(|c| Stamped::new(stamp, c));
            }
        }
    }

    /// The controller's inputs at `now_s`.
    fn inputs(&self, now_s: f64) -> Inputs {
        let attitude = match &self.filter {
            Some(f) => f
                .estimate()
                .and_then(|e| wiring::controller_attitude(&e, self.gyro_z_rad_s, now_s)),
            None => match (self.vision_heading, self.tilt_pitch) {
                (Some(h), Some(p)) => Some(controller::Attitude {
                    pitch_rad: p.value,
                    heading_rad: h.value,
                    yaw_rate_rad_s: self.gyro_z_rad_s,
                    age_s: h.age(now_s),
                }),
                _ => None,
            },
        };
        let centre = match self.filter {
            Some(_) => wiring::model_based_centre(self.laser_centre, self.vision_centre),
            None => self.vision_centre,
        };
        Inputs {
            time_s: now_s,
            attitude,
            centre: centre.map(|c| wiring::centre_observation(&c, now_s)),
            wall_ahead: self.wall_ahead.map(|w| wiring::wall_ahead(&w, now_s)),
        }
    }
}

impl Autonomy for Stack {
    fn command_period_s(&self) -> Option<f64> {
        Some(self.controller.period_s())
    }

    fn track_feedback_period_s(&self) -> Option<f64> {
        // Only the filter uses them (the baseline has none).
        self.filter
            .is_some()
            .then_some(self.wiring.motor_feedback_period_s)
    }

    fn on_tracks(&mut self, t: f64, s: &TrackFeedback) {
        let estimate = self.filter.as_ref().and_then(AttitudeFilter::estimate);
        let _ = wiring::push_track_feedback(
            &mut self.motion,
            s.measured_s,
            s.left_m_s,
            s.right_m_s,
            self.gyro_rad_s,
            estimate.as_ref(),
        );
        self.release(t);
    }

    fn on_gyro(&mut self, t: f64, s: &GyroSample) {
        self.first_gyro_s.get_or_insert(s.measured_s);
        self.gyro_z_rad_s = s.rate_rad_s[2];
        self.gyro_rad_s = s.rate_rad_s;
        if let Some(f) = &mut self.filter {
            let _ = f.propagate(s.measured_s, s.rate_rad_s);
        }
        self.release(t);
    }

    fn on_tilt(&mut self, t: f64, s: &TiltSample) {
        self.pending.push(t + self.delays.tilt_s, Observation::Tilt(*s));
        self.release(t);
    }

    fn on_scan(&mut self, t: f64, scan: &Scan) {
        if !self.pipeline.use_laser {
            return;
        }
        self.stats.scans += 1;
        scan_ranges_m(scan, self.laser_geometry.max_range_m, &mut self.ranges);
        let outcome = self.laser.observe_seq(&self.ranges, self.stats.scans);
        self.stats.laser_observations += u64::from(outcome.is_ok());
        let obs = Observation::Laser {
            measured_s: scan.measured_s,
            outcome,
        };
        self.pending.push(t + self.delays.laser_s, obs);
        self.release(t);
    }

    fn wants_frame(&self, t: f64) -> bool {
        self.frame_gate.as_ref().is_none_or(|g| g.borrow_mut().due(t))
    }

    fn on_frame(&mut self, t: f64, frame: &Frame) {
        self.stats.frames += 1;
        let outcome = self.vision.observe(&frame.pixels);
        self.stats.vision_observations += u64::from(outcome.is_ok());
        let obs = Observation::Vision {
            measured_s: frame.captured_s,
            outcome,
        };
        self.pending.push(t + self.delays.vision_s, obs);
        self.release(t);
    }

    fn command(&mut self, t: f64) -> stairsim::Command {
        self.release(t);
        let inputs = self.inputs(t);
        let cmd = self.controller.step(&inputs);
        self.record(LogEntry::Step {
            t,
            heading_rad: inputs.attitude.map(|a| a.heading_rad),
            yaw_rate_rad_s: inputs.attitude.map(|a| a.yaw_rate_rad_s),
            reference_rad: cmd.heading_reference_rad,
            yaw_rate_cmd_rad_s: cmd.yaw_rate_cmd_rad_s,
            forward_m_s: cmd.forward_speed_m_s,
        });
        self.last_command = Some(cmd);
        sim_command(&cmd)
    }
}
