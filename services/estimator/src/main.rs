//! The estimator process: gyro, tilt and heading observations in, the attitude estimate out at the
//! gyro rate, the filter's state checkpointed in shared memory every cycle. The drives' track
//! speeds (`sensors/motor_feedback`) come in too: their acceleration is taken out of each tilt
//! reading (`estimator::motion`).
//!
//! Managed by the supervisor: it runs the filter from start-up (so it converges while waiting),
//! publishes only while ACTIVE, and a restarted estimator resumes from the last checkpoint when it is
//! fresh, instead of converging again.

/// Counts allocations, so the heartbeat can show the hot path makes none.
#[global_allocator]
static ALLOC: stair_runtime::CountingAllocator = stair_runtime::CountingAllocator;

use std::time::Duration;

use estimator::update::predicted_heading;
use estimator::{
    AttitudeFilter, EstimatorParams, FilterSettings, HeadingMeasurement, HeadingModel, HeadingSource,
    JplQuat, MotionSettings, Rejection, SensorLimits, Status, TrackMotion,
};
use shm_types::{
    EstimatorCheckpoint, EstimatorStatus, GyroSample, Message, MotorFeedback, ProcessState, topics,
};
use stair_config::robot::{GRAVITY, RobotModel};
use stair_runtime::Input;
use stair_runtime::checkpoint::CheckpointStore;
use stair_runtime::lifecycle::{LifecycleEndpoint, process_name};
use stair_runtime::{Flow, Runtime, Stamp, Wake, clock};

fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// Command line of the `estimator` binary (the supervisor passes `--config DIR`).
#[derive(Debug, clap::Parser)]
#[command(
    name = "estimator",
    version,
    about = "The attitude Kalman filter: gyros, tilt and headings in, the attitude estimate out"
)]
struct Cli {
    #[command(flatten)]
    process: stair_runtime::cli::ProcessArgs,
}

fn main() -> std::process::ExitCode {
    stair_runtime::init_logging();
    let cli: Cli = stair_runtime::cli::parse();
    stair_runtime::cli::report("estimator", run(&cli))
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    let dir = cli.process.config_dir()?;
    let robot: RobotModel = dir.load("robot.toml")?;
    let params: EstimatorParams = dir.load("estimator.toml")?;
    let settings = FilterSettings::new(&params, SensorLimits::from_robot(&robot));
    let rt = Runtime::from_config(&process_name("estimator"), &dir)?;

    let lifecycle = LifecycleEndpoint::open(&rt)?;
    let gyro_deadline = Duration::from_secs_f64(params.process.gyro_deadline_s);
    let gyro = rt.subscriber(&topics::GYRO, Some(gyro_deadline))?;
    let tilt = rt.subscriber(&topics::TILT, None)?;
    let laser = rt.subscriber(&topics::LASER_WALLS, None)?;
    let vision = rt.subscriber(&topics::VISION_EDGES, None)?;
    let motor = rt.subscriber(&topics::MOTOR_FEEDBACK, None)?;
    let attitude = rt.publisher(&topics::ATTITUDE)?;
    let mut store = CheckpointStore::open(&rt)?;

    let mut filter = resume(&store.load(), settings, params.process.resume_max_age_s).unwrap_or_else(|| {
        tracing::info!("no fresh checkpoint: initialising from the first tilt and heading");
        AttitudeFilter::new(settings)
    });
    let tilt_var = params.process.tilt_sigma_deg.to_radians().powi(2);
    let mut motion = TrackMotion::new(MotionSettings::new(&params, &robot));
    let mut last_rates = [0.0; 3];
    let mut active = false;
    let mut generation = store.load().generation;
    rt.set_state(ProcessState::INACTIVE);

    let inputs: [&dyn Input; 6] = [&lifecycle, &gyro, &tilt, &laser, &vision, &motor];
    rt.run(&inputs, &[], |wake| {
        match wake {
            Wake::Data(0) => {
                lifecycle.serve_standard(&mut active, || filter.reset())?;
            }
            Wake::Data(1) => {
                while let Some(sample) = gyro.receive()? {
                    if sample.flags & GyroSample::BOARD_FAULT != 0 {
                        rt.telemetry().reject("gyro_board_fault");
                        continue;
                    }
                    let t = secs(sample.header().acquired_ns);
                    if let Err(r) = filter.propagate(t, sample.rates_rad_s) {
                        rt.telemetry().reject(r.name());
                        continue;
                    }
                    last_rates = sample.rates_rad_s;
                    let Some(estimate) = filter.estimate() else {
                        continue;
                    };
                    generation += 1;
                    store.store(&checkpoint(&estimate, sample.header().acquired_ns, generation));
                    if active {
                        let msg = message(&estimate, &sample.rates_rad_s);
                        attitude.send(Stamp::derived_from(sample.header()), &msg)?;
                    }
                }
            }
            Wake::Data(2) => {
                while let Some(s) = tilt.receive()? {
                    if s.valid == 0 {
                        // E002 (out of range, the angles pinned at the limit) is a saturated
                        // inclinometer; any other flagged fault leaves the angles unusable too.
                        let r = if s.error_code == 2 {
                            Rejection::Saturated
                        } else {
                            Rejection::OutOfRange
                        };
                        filter.refuse_tilt(r);
                        rt.telemetry().reject(r.name());
                        continue;
                    }
                    // The tracks' acceleration out, fused at its time less the fluid's lag.
                    let t = secs(s.header().acquired_ns);
                    let (m, _) =
                        motion.inclinometer_measurement(t, t, s.pitch_rad, s.roll_rad, tilt_var, GRAVITY);
                    if let Err(r) = filter.update_tilt(&m) {
                        rt.telemetry().reject(r.name());
                    }
                }
            }
            Wake::Data(5) => {
                while let Some(fb) = motor.receive()? {
                    // A silent drive's speed is not known: its report is not used.
                    if fb.faults & (MotorFeedback::LEFT_SILENT | MotorFeedback::RIGHT_SILENT) != 0 {
                        continue;
                    }
                    let bias = filter.estimate().map(|e| e.gyro_bias_rad_s);
                    let t = secs(fb.header().acquired_ns);
                    if let Err(r) = motion.push_report(t, fb.left_m_s, fb.right_m_s, last_rates, bias) {
                        rt.telemetry().reject(r.name());
                    }
                }
            }
            Wake::Data(i) => {
                // Laser walls (3) and vision edges (4): the heading each saw in its body plane, fused at
                // the time its scan or frame was taken (its processing delay is absorbed by the history).
                let heading = |h: &shm_types::Header, heading_rad, var, source| HeadingMeasurement {
                    t: secs(h.acquired_ns),
                    heading_rad,
                    variance_rad2: var,
                    source,
                    model: HeadingModel::BodyPlane,
                };
                let mut fuse = |m: HeadingMeasurement| {
                    if let Err(r) = filter.update_heading(&m) {
                        rt.telemetry().reject(r.name());
                    }
                };
                if i == 3 {
                    while let Some(w) = laser.receive()? {
                        if w.status.has_heading() {
                            fuse(heading(
                                w.header(),
                                w.heading_rad,
                                w.heading_var_rad2,
                                HeadingSource::Laser,
                            ));
                        }
                    }
                } else {
                    while let Some(e) = vision.receive()? {
                        if e.status.has_heading() {
                            fuse(heading(
                                e.header(),
                                e.heading_rad,
                                e.heading_var_rad2,
                                HeadingSource::Vision,
                            ));
                        }
                    }
                }
            }
            Wake::Deadline(_) => {
                // The gyros fell silent: coast (the covariance grows honestly) and say so.
                filter.coast(secs(clock::monotonic_ns()));
                rt.telemetry().count("gyro_silent", 1);
                if active && let Some(estimate) = filter.estimate() {
                    let mut msg = message(&estimate, &[0.0; 3]);
                    msg.status = EstimatorStatus::DEGRADED;
                    let now = clock::monotonic_ns();
                    attitude.send(Stamp::sensor(now), &msg)?;
                }
            }
            Wake::Timer(_) => {}
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}

/// The published estimate. Its heading is the one perception and the controller mean: measured in
/// the body plane (parallel to the flight on the stairs), the paper's theta.
fn message(e: &estimator::AttitudeEstimate, raw_rates: &[f64; 3]) -> shm_types::AttitudeEstimate {
    let mut m = shm_types::AttitudeEstimate::zeroed();
    m.q_jpl = [e.q.v.x, e.q.v.y, e.q.v.z, e.q.w];
    for (i, raw) in raw_rates.iter().enumerate() {
        m.gyro_bias_rad_s[i] = e.gyro_bias_rad_s[i];
        m.rates_rad_s[i] = raw - e.gyro_bias_rad_s[i];
    }
    for r in 0..6 {
        for c in 0..6 {
            m.covariance[r * 6 + c] = e.covariance[(r, c)];
        }
    }
    m.heading_rad = predicted_heading(&e.q, HeadingModel::BodyPlane).unwrap_or(e.heading_rad);
    m.pitch_rad = e.pitch_rad;
    m.roll_rad = e.roll_rad;
    m.status = match e.status {
        Status::Initialising => EstimatorStatus::INITIALISING,
        Status::Ok => EstimatorStatus::OK,
        Status::Degraded(_) => EstimatorStatus::DEGRADED,
    };
    m
}

fn checkpoint(e: &estimator::AttitudeEstimate, valid_at_ns: u64, generation: u64) -> EstimatorCheckpoint {
    let mut c = EstimatorCheckpoint::zeroed();
    c.valid_at_ns = valid_at_ns;
    c.q_jpl = [e.q.v.x, e.q.v.y, e.q.v.z, e.q.w];
    c.gyro_bias_rad_s = e.gyro_bias_rad_s.into();
    for r in 0..6 {
        for col in 0..6 {
            c.covariance[r * 6 + col] = e.covariance[(r, col)];
        }
    }
    c.generation = generation;
    c
}

/// The filter resumed from `c` if it is fresh and usable.
fn resume(c: &EstimatorCheckpoint, settings: FilterSettings, max_age_s: f64) -> Option<AttitudeFilter> {
    let age = secs(clock::monotonic_ns().saturating_sub(c.valid_at_ns));
    if c.valid_at_ns == 0 || age > max_age_s {
        return None;
    }
    let q = JplQuat::new(c.q_jpl[0], c.q_jpl[1], c.q_jpl[2], c.q_jpl[3]);
    let (heading, pitch, roll) = q.yaw_pitch_roll();
    let from = estimator::AttitudeEstimate {
        t: secs(c.valid_at_ns),
        q,
        heading_rad: heading,
        pitch_rad: pitch,
        roll_rad: roll,
        gyro_bias_rad_s: c.gyro_bias_rad_s.into(),
        covariance: nalgebra::Matrix6::from_row_slice(&c.covariance),
        heading_sigma_rad: 0.0,
        tilt_sigma_rad: 0.0,
        status: Status::Ok,
    };
    let filter = AttitudeFilter::resume(settings, &from)?;
    tracing::info!(age_s = age, "resumed warm from the checkpoint");
    Some(filter)
}
