//! The controller process: attitude estimates and wall/edge observations in, track commands out at
//! the control rate, as the only publisher on the track-command topic.
//!
//! It steps on new attitude estimates, decimated to the control rate, so a command is computed as
//! soon as the estimate it depends on exists, and carries that estimate's origin time (the gyro
//! sample's): the actuator gate measures sensor-to-command latency from it. Managed by the
//! supervisor: only an ACTIVE controller's commands are marked ACTIVE; otherwise it publishes zero
//! speeds the gate will not forward. When the attitude falls silent it keeps stepping without it, so
//! the library holds, then stops the tracks.

/// Counts allocations, so the heartbeat can show the hot path makes none.
#[global_allocator]
static ALLOC: stair_runtime::CountingAllocator = stair_runtime::CountingAllocator;

use std::time::Duration;

use controller::{
    Algorithm, Attitude, CentreObservation, Command, CommandStatus, Controller, ControllerParams, Decimator,
    Inputs, Phase, WallAhead,
};
use shm_types::{
    AttitudeEstimate, ControlMode, EstimatorStatus, Header, LaserWalls, Message, ObservationStatus,
    ProcessState, TrackCommand, VisionEdges, topics,
};
use stair_config::robot::RobotModel;
use stair_runtime::lifecycle::{LifecycleEndpoint, process_name};
use stair_runtime::{Flow, Runtime, Stamp, Wake, clock};

fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// Command line of the `controller` binary (the supervisor passes `--config DIR`).
#[derive(Debug, clap::Parser)]
#[command(
    name = "controller",
    version,
    about = "Heading, centering and the climb sequence: the only publisher of track commands"
)]
struct Cli {
    #[command(flatten)]
    process: stair_runtime::cli::ProcessArgs,
}

fn main() -> std::process::ExitCode {
    stair_runtime::init_logging();
    let cli: Cli = stair_runtime::cli::parse();
    stair_runtime::cli::report("controller", run(&cli))
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    let dir = cli.process.config_dir()?;
    let robot: RobotModel = dir.load("robot.toml")?;
    let params: ControllerParams = dir.load("controller.toml")?;
    let mut control = Controller::new(&robot, &params)?;
    let rt = Runtime::from_config(&process_name("controller"), &dir)?;

    let lifecycle = LifecycleEndpoint::open(&rt)?;
    let stale = Duration::from_secs_f64(params.inputs.attitude_max_age_s);
    let attitude = rt.subscriber(&topics::ATTITUDE, Some(stale))?;
    let laser = rt.subscriber(&topics::LASER_WALLS, None)?;
    let vision = rt.subscriber(&topics::VISION_EDGES, None)?;
    let tracks = rt.publisher(&topics::TRACK_COMMAND)?;
    let period_s = control.period_s();
    let gyro_period_s = 1.0 / robot.sensors.gyro.rate_hz;
    let period_hist = rt
        .telemetry()
        .histogram(shm_types::LatencyKind::PERIOD, topics::TRACK_COMMAND.name);

    let mut latest = Latest::default();
    let mut baseline_rate = Decimator::new(params.baseline.rate_hz);
    let mut active = false;
    let mut last_step: Option<f64> = None;
    let mut last_publish_ns = 0u64;
    rt.set_state(ProcessState::INACTIVE);

    // The period histogram measures the control period's jitter in operation: intervals between
    // two steps of an active controller on OK estimates. A step forced by a silent attitude, or on
    // a coasting (DEGRADED) estimate, and the gap before it are faults of their own (counted as
    // `attitude_silent`, and in the estimator's status), not jitter.
    let mut publish = |cmd: &Command, stamp: Stamp, active: bool, operating: bool| -> anyhow::Result<()> {
        let now = clock::monotonic_ns();
        if operating && last_publish_ns != 0 {
            rt.telemetry().record(period_hist, now - last_publish_ns);
        }
        last_publish_ns = if operating { now } else { 0 };
        tracks.send(stamp, &track_command(cmd, active))?;
        Ok(())
    };

    rt.run(&[&lifecycle, &attitude, &laser, &vision], &[], |wake| {
        match wake {
            Wake::Data(0) => {
                lifecycle.serve_standard(&mut active, || control.reset())?;
            }
            Wake::Data(1) => {
                while let Some(a) = attitude.receive()? {
                    if a.status == EstimatorStatus::INVALID || a.status == EstimatorStatus::INITIALISING {
                        rt.telemetry().count("attitude_unusable", 1);
                        continue;
                    }
                    latest.attitude = Some((*a, *a.header()));
                }
                let Some((a, h)) = latest.attitude else {
                    return Ok(Flow::Continue);
                };
                let t = secs(h.acquired_ns);
                // Decimate to the control period, a whole number of gyro periods (half a gyro
                // period of slack for the gyro's own jitter).
                if last_step.is_some_and(|last| t - last < period_s - 0.5 * gyro_period_s) {
                    return Ok(Flow::Continue);
                }
                last_step = Some(t);
                let inputs = latest.inputs(&params, &mut baseline_rate, clock::monotonic_ns(), Some(&a));
                let cmd = control.step(&inputs);
                if let Some(fault) = cmd.fault {
                    rt.telemetry().reject(fault.name());
                }
                // In operation: an active controller stepping on a healthy estimate.
                let operating = active && a.status == EstimatorStatus::OK;
                publish(&cmd, Stamp::derived_from(&h), active, operating)?;
            }
            Wake::Data(2) => {
                while let Some(w) = laser.receive()? {
                    latest.laser = Some((*w, *w.header()));
                }
            }
            Wake::Data(_) => {
                while let Some(e) = vision.receive()? {
                    latest.vision = Some((*e, *e.header()));
                }
            }
            Wake::Deadline(_) => {
                // No estimate for longer than the controller accepts: step without one (the library
                // holds the last command briefly, then stops), so the tracks never run on stale data.
                let now = clock::monotonic_ns();
                let inputs = latest.inputs(&params, &mut baseline_rate, now, None);
                let cmd = control.step(&inputs);
                rt.telemetry().count("attitude_silent", 1);
                publish(&cmd, Stamp::sensor(now), active, false)?;
            }
            Wake::Timer(_) => {}
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}

/// The newest sample of each input.
#[derive(Default)]
struct Latest {
    attitude: Option<(AttitudeEstimate, Header)>,
    laser: Option<(LaserWalls, Header)>,
    vision: Option<(VisionEdges, Header)>,
}

impl Latest {
    /// The library's inputs at `now_ns`. The paper's algorithm steers on the fused estimate; the
    /// baseline (paper's reference [3]) on the vision heading alone at its 4 Hz, with pitch (for the
    /// climb sequence) and yaw rate still from the estimate.
    fn inputs(
        &self,
        params: &ControllerParams,
        baseline_rate: &mut Decimator,
        now_ns: u64,
        attitude: Option<&AttitudeEstimate>,
    ) -> Inputs {
        let age = |h: &Header| secs(now_ns.saturating_sub(h.acquired_ns));
        let estimate = attitude
            .zip(self.attitude.as_ref().map(|(_, h)| h))
            .map(|(a, h)| Attitude {
                pitch_rad: a.pitch_rad,
                heading_rad: a.heading_rad,
                yaw_rate_rad_s: a.rates_rad_s[2],
                age_s: age(h),
            });
        let laser_ok = self
            .laser
            .as_ref()
            .filter(|(w, _)| w.status == ObservationStatus::OK);
        let vision_ok = self
            .vision
            .as_ref()
            .filter(|(e, _)| e.status == ObservationStatus::OK);
        let (attitude, centre) = match params.algorithm {
            Algorithm::ModelBased => {
                let centre = laser_ok
                    .map(|(w, h)| ((w.d_left_m / w.d_right_m).ln(), h))
                    .or_else(|| vision_ok.map(|(e, h)| (e.d_ratio.ln(), h)))
                    .map(|(ln_ratio, h)| CentreObservation {
                        ln_ratio,
                        age_s: age(h),
                    });
                (estimate, centre)
            }
            Algorithm::Baseline => {
                let vision = self
                    .vision
                    .as_ref()
                    .filter(|(e, h)| e.status.has_heading() && baseline_rate.due(secs(h.acquired_ns)));
                let attitude = vision.zip(estimate).map(|((e, h), est)| Attitude {
                    heading_rad: e.heading_rad,
                    age_s: age(h),
                    ..est
                });
                let centre = vision_ok.map(|(e, h)| CentreObservation {
                    ln_ratio: e.d_ratio.ln(),
                    age_s: age(h),
                });
                (attitude, centre)
            }
        };
        let wall_ahead = self
            .laser
            .as_ref()
            .filter(|(w, _)| w.status.has_heading() && w.wall_ahead_m > 0.0)
            .map(|(w, h)| WallAhead {
                distance_m: w.wall_ahead_m,
                age_s: age(h),
            });
        Inputs {
            time_s: secs(now_ns),
            attitude,
            centre,
            wall_ahead,
        }
    }
}

/// The message for `cmd`: marked ACTIVE only while the supervisor has activated the controller and
/// the library computed (or briefly holds) a command; otherwise zero speeds.
fn track_command(cmd: &Command, active: bool) -> TrackCommand {
    let mut m = TrackCommand::zeroed();
    m.arm_angle_rad = cmd.arm_angle_deg.to_radians();
    m.phase = phase_code(cmd.phase);
    m.mode = match (active, cmd.status) {
        (false, _) => ControlMode::INACTIVE,
        (true, CommandStatus::Stopped) => ControlMode::STOPPING,
        (true, _) => ControlMode::ACTIVE,
    };
    if m.mode == ControlMode::ACTIVE {
        m.left_m_s = cmd.left_m_s;
        m.right_m_s = cmd.right_m_s;
    }
    m
}

/// The phase as one byte for the message (and the tools).
pub fn phase_code(p: Phase) -> u8 {
    match p {
        Phase::Approach => 0,
        Phase::Mount => 1,
        Phase::Climb => 2,
        Phase::Levelling => 3,
        Phase::Done => 4,
        Phase::Aborted(_) => 5,
    }
}
