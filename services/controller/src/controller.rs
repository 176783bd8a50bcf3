//! The whole stair controller: input checks, climb sequence, heading and centering (or the baseline),
//! and the conversion of a yaw-rate command into left and right track speeds.
//!
//! **Track speeds.** `V_L = V - u b / 2`, `V_R = V + u b / 2` with `u` the yaw-rate command (CCW
//! positive), so `(V_R - V_L) / b = u`. This is the paper's eq. 26 with the project's CCW heading
//! convention: the paper's `(V_L - V_R) / b` measures the yaw rate clockwise. If a track would exceed
//! the robot's top speed, the forward speed gives way, never the steering.
//!
//! **Bad input.** A step whose time or attitude cannot be used is refused and counted; the last good
//! command is held for `inputs.hold_last_command_s` (rounded down to whole steps), then the tracks are
//! stopped, until good input returns. Nothing is integrated from refused input. The command is never
//! NaN: a non-finite result (a bug) is caught, counted and replaced by a stop.

use crate::baseline::BaselineController;
use crate::centering::{CenteringController, CenteringState, check_centre};
use crate::heading::{HeadingController, HeadingDesign};
use crate::inputs::{AttitudeLimits, Inputs, check_attitude, check_wall};
use crate::model::HeadingModel;
use crate::params::{Algorithm, ControllerParams};
use crate::poles::DesignError;
use crate::rejection::{Rejection, RejectionCounts};
use crate::sequencer::{LandingReport, Phase, Sequencer, SequencerInput, SequencerOutput, Steering};
use stair_config::robot::RobotModel;

/// Whether the command drives, repeats an earlier one, or stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandStatus {
    /// Computed from this step's inputs.
    Active,
    /// This step's input was refused; the last good command is repeated (briefly).
    Holding,
    /// Tracks at zero: the climb is done or aborted, or input has been bad for too long.
    Stopped,
}

/// The command for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub left_m_s: f64,
    pub right_m_s: f64,
    /// Target angle of the front arms (the arm drive applies its own rate limit).
    pub arm_angle_deg: f64,
    pub phase: Phase,
    pub status: CommandStatus,
    /// Why this step's input was refused, when it was.
    pub fault: Option<Rejection>,
    /// The forward speed V and yaw-rate command u the track speeds were built from.
    pub forward_speed_m_s: f64,
    pub yaw_rate_cmd_rad_s: f64,
    pub heading_reference_rad: f64,
    pub saturated: bool,
    pub centering: CenteringState,
}

/// The stair controller; build it once at start-up and call [`Controller::step`] at `rate_hz`.
#[derive(Debug, Clone)]
pub struct Controller {
    algorithm: Algorithm,
    period_s: f64,
    design: HeadingDesign,
    heading: HeadingController,
    centering: CenteringController,
    baseline: BaselineController,
    baseline_max_age_s: f64,
    sequencer: Sequencer,
    attitude_limits: AttitudeLimits,
    laser_max_range_m: f64,
    wall_max_age_s: f64,
    /// controller.toml `sequencer.landing_slow_down`: the wall ahead reaches the sequencer.
    landing_slow_down: bool,
    max_track_speed_m_s: f64,
    track_separation_m: f64,
    max_held_steps: u32,

    last_time_s: Option<f64>,
    last_phase: Phase,
    last_good: Option<Command>,
    held_steps: u32,
    counts: RejectionCounts,
}

impl Controller {
    /// The controller for `robot` with the algorithm named in `params`.
    pub fn new(robot: &RobotModel, params: &ControllerParams) -> Result<Self, DesignError> {
        Self::with_algorithm(robot, params, params.algorithm)
    }

    /// The controller for `robot` running `algorithm`, whatever `params.algorithm` says.
    pub fn with_algorithm(
        robot: &RobotModel,
        params: &ControllerParams,
        algorithm: Algorithm,
    ) -> Result<Self, DesignError> {
        let period_s = params.period_s(robot.sensors.gyro.rate_hz);
        let model = HeadingModel::new(robot, params.stair_inclination_deg.to_radians());
        let design = HeadingDesign::new(&model, &params.heading, period_s)?;
        let heading = HeadingController::new(&design, &params.heading);
        let climb_m_s = match algorithm {
            Algorithm::ModelBased => params.speeds.climb_m_s,
            Algorithm::Baseline => params.baseline.climb_m_s,
        };
        let accel = params.speeds.accel_m_s2.min(robot.tracks.max_accel_m_s2);
        let attitude_max_age_s = match algorithm {
            Algorithm::ModelBased => params.inputs.attitude_max_age_s,
            Algorithm::Baseline => params.baseline.max_age_s,
        };
        Ok(Self {
            algorithm,
            period_s,
            baseline: BaselineController::new(&params.baseline, heading.max_yaw_rate_rad_s()),
            heading,
            design,
            centering: CenteringController::new(&params.centering),
            baseline_max_age_s: params.baseline.max_age_s,
            sequencer: Sequencer::new(&params.sequencer, &params.speeds, climb_m_s, accel, &robot.arms),
            attitude_limits: AttitudeLimits {
                max_age_s: attitude_max_age_s,
                max_abs_heading_rad: params.inputs.max_abs_heading_deg.to_radians(),
                max_abs_yaw_rate_rad_s: robot.sensors.gyro.range_deg_s.to_radians(),
            },
            laser_max_range_m: robot.sensors.laser.max_range_m,
            wall_max_age_s: params.sequencer.wall_max_age_s,
            landing_slow_down: params.sequencer.landing_slow_down,
            max_track_speed_m_s: robot.tracks.max_speed_m_s,
            track_separation_m: robot.tracks.separation_m,
            max_held_steps: (params.inputs.hold_last_command_s * params.rate_hz + 1e-9).floor() as u32,
            last_time_s: None,
            last_phase: Phase::Approach,
            last_good: None,
            held_steps: 0,
            counts: RejectionCounts::default(),
        })
    }

    /// One control step.
    pub fn step(&mut self, inputs: &Inputs) -> Command {
        let t = inputs.time_s;
        let checked = self
            .check_time(t)
            .and_then(|()| check_attitude(inputs.attitude.as_ref(), &self.attitude_limits));
        let attitude = match checked {
            Ok(a) => a,
            Err(why) => return self.refuse(why),
        };
        self.last_time_s = Some(t);
        // The wall observation is up to wall_max_age_s old: move it by the distance driven since.
        let driven_speed = self.last_good.map_or(0.0, |c| c.forward_speed_m_s.max(0.0));
        let wall_ahead_m = inputs
            .wall_ahead
            .filter(|_| self.landing_slow_down)
            .and_then(|w| {
                check_wall(&w, self.laser_max_range_m, self.wall_max_age_s)
                    .map(|d| (d - driven_speed * w.age_s).max(0.0))
                    .map_err(|why| self.counts.record(why))
                    .ok()
            });
        let seq = self.sequencer.update(&SequencerInput {
            time_s: t,
            pitch_rad: attitude.pitch_rad,
            wall_ahead_m,
        });
        let on_flight = matches!(seq.phase, Phase::Climb | Phase::Levelling);
        if on_flight && !matches!(self.last_phase, Phase::Climb | Phase::Levelling) {
            // The integral of the approach says nothing about the slope; start the climb clean.
            self.heading.reset();
            self.centering.reset();
        }
        self.last_phase = seq.phase;

        let (u, r, saturated) = match (seq.steering, self.algorithm) {
            (Steering::Stop | Steering::Straight, _) => (0.0, 0.0, false),
            (steering, Algorithm::ModelBased) => {
                let r = if steering == Steering::Climb {
                    let out = self.centering.update(t, inputs.centre);
                    if let Some(why) = out.rejected {
                        self.counts.record(why);
                    }
                    out.reference_rad
                } else {
                    0.0
                };
                let h = self
                    .heading
                    .step(attitude.heading_rad, attitude.yaw_rate_rad_s, r);
                (h.yaw_rate_cmd_rad_s, r, h.saturated)
            }
            (steering, Algorithm::Baseline) => {
                let climbing = steering == Steering::Climb;
                let centre = inputs.centre.and_then(|c| {
                    let max_abs = self.centering.max_abs_ln_ratio();
                    match check_centre(&c, max_abs, self.baseline_max_age_s) {
                        Ok(v) => Some(v),
                        Err(why) => {
                            if climbing {
                                self.counts.record(why);
                            }
                            None
                        }
                    }
                });
                let b = self.baseline.step(t, attitude.heading_rad, centre, climbing);
                let limit = self.heading.max_yaw_rate_rad_s();
                (
                    b.yaw_rate_cmd_rad_s,
                    b.reference_rad,
                    b.yaw_rate_cmd_rad_s.abs() >= limit,
                )
            }
        };
        let cmd = self.command(&seq, u, r, saturated);
        if ![
            cmd.left_m_s,
            cmd.right_m_s,
            cmd.arm_angle_deg,
            cmd.forward_speed_m_s,
            cmd.yaw_rate_cmd_rad_s,
        ]
        .iter()
        .all(|v| v.is_finite())
        {
            return self.refuse(Rejection::CommandNotFinite);
        }
        self.held_steps = 0;
        self.last_good = Some(cmd);
        cmd
    }

    fn check_time(&self, t: f64) -> Result<(), Rejection> {
        if !t.is_finite() {
            Err(Rejection::TimeNotFinite)
        } else if self.last_time_s.is_some_and(|last| t < last) {
            Err(Rejection::TimeWentBackwards)
        } else {
            Ok(())
        }
    }

    /// Count `why`, then hold the last good command for a few steps, then stop.
    fn refuse(&mut self, why: Rejection) -> Command {
        self.counts.record(why);
        if let Some(last) = self.last_good.filter(|_| self.held_steps < self.max_held_steps) {
            self.held_steps += 1;
            return Command {
                status: CommandStatus::Holding,
                fault: Some(why),
                ..last
            };
        }
        self.last_good = None;
        let seq = self.sequencer.stopped_output();
        Command {
            status: CommandStatus::Stopped,
            fault: Some(why),
            ..self.command(&seq, 0.0, 0.0, false)
        }
    }

    /// Track speeds from V and u; the forward speed yields if a track would exceed the top speed.
    fn command(&self, seq: &SequencerOutput, u: f64, r: f64, saturated: bool) -> Command {
        let vmax = self.max_track_speed_m_s;
        let half = (u * self.track_separation_m / 2.0).clamp(-vmax, vmax);
        let room = vmax - half.abs();
        let v = seq.forward_speed_m_s.clamp(-room, room);
        let stopped = seq.steering == Steering::Stop;
        Command {
            left_m_s: v - half,
            right_m_s: v + half,
            arm_angle_deg: seq.arm_angle_deg,
            phase: seq.phase,
            status: if stopped {
                CommandStatus::Stopped
            } else {
                CommandStatus::Active
            },
            fault: None,
            forward_speed_m_s: v,
            yaw_rate_cmd_rad_s: u,
            heading_reference_rad: r,
            saturated,
            centering: self.centering.state(),
        }
    }

    /// Start a new climb from the approach (counters are kept: they describe the process's life).
    pub fn reset(&mut self) {
        self.heading.reset();
        self.centering.reset();
        self.baseline.reset();
        self.sequencer.reset();
        self.last_time_s = None;
        self.last_phase = Phase::Approach;
        self.last_good = None;
        self.held_steps = 0;
    }

    pub fn algorithm(&self) -> Algorithm {
        self.algorithm
    }

    /// The control period the heading controller was designed for; call `step` at this period.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    pub fn phase(&self) -> Phase {
        self.sequencer.phase()
    }

    /// The speed at which the robot reached the landing, once it has.
    pub fn landing(&self) -> Option<LandingReport> {
        self.sequencer.landing()
    }

    pub fn rejections(&self) -> &RejectionCounts {
        &self.counts
    }

    /// The heading design computed at start-up (model, discretisation, poles, gains).
    pub fn design(&self) -> &HeadingDesign {
        &self.design
    }

    /// The heading controller's integral state (for telemetry and tests).
    pub fn heading_integral(&self) -> f64 {
        self.heading.integral()
    }
}
