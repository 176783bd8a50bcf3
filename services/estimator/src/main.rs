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

use estimator::EstimatorParams;
use estimator::task::{EstimatorTask, Start};
use shm_types::{ProcessState, topics};
use stair_config::robot::RobotModel;
use stair_runtime::Input;
use stair_runtime::checkpoint::CheckpointStore;
use stair_runtime::lifecycle::{LifecycleEndpoint, process_name};
use stair_runtime::{Flow, Runtime, Stamp, Wake, clock};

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
    let rt = Runtime::from_config(&process_name("estimator"), &dir)?;

    let lifecycle = LifecycleEndpoint::open(&rt)?;
    let tilt = rt.subscriber(&topics::TILT, None)?;
    let laser = rt.subscriber(&topics::LASER_WALLS, None)?;
    let vision = rt.subscriber(&topics::VISION_EDGES, None)?;
    let motor = rt.subscriber(&topics::MOTOR_FEEDBACK, None)?;
    // The gyro last: every other input published after the first gyro sample this process
    // receives is then received too (the task drops those published before it), so where a
    // recording's replay starts is fixed by the gyro stream alone.
    let gyro_deadline = Duration::from_secs_f64(params.process.gyro_deadline_s);
    let gyro = rt.subscriber(&topics::GYRO, Some(gyro_deadline))?;
    let attitude = rt.publisher(&topics::ATTITUDE)?;
    let mut store = CheckpointStore::open(&rt)?;

    let mut task = EstimatorTask::new(&params, &robot, Some(&store.load()), clock::monotonic_ns());
    match task.start() {
        Start::Resumed { age_s } => tracing::info!(age_s, "resumed warm from the checkpoint"),
        Start::Cold => tracing::info!("no fresh checkpoint: initialising from the first tilt and heading"),
    }
    rt.set_state(ProcessState::INACTIVE);

    let take_others = |task: &mut EstimatorTask| -> anyhow::Result<()> {
        while let Some(s) = tilt.receive()? {
            task.on_tilt(&s, s.header());
        }
        while let Some(fb) = motor.receive()? {
            task.on_motor_feedback(&fb, fb.header());
        }
        while let Some(w) = laser.receive()? {
            task.on_laser(&w, w.header());
        }
        while let Some(e) = vision.receive()? {
            task.on_vision(&e, e.header());
        }
        Ok(())
    };
    let inputs: [&dyn Input; 6] = [&lifecycle, &gyro, &tilt, &laser, &vision, &motor];
    rt.run(&inputs, &[], |wake| {
        match wake {
            Wake::Data(i) if i.is(&lifecycle) => {
                let mut active = task.active();
                lifecycle.serve_standard(&mut active, || task.reset())?;
                task.set_active(active);
            }
            Wake::Data(i) if i.is(&gyro) => {
                // Whatever else is queued first: an input published before a gyro sample's time
                // is then always held before that sample is taken, however the wake-ups batched,
                // so it is applied where a replay applies it.
                take_others(&mut task)?;
                while let Some(sample) = gyro.receive()? {
                    match task.on_gyro(&sample, sample.header()) {
                        Ok(Some(out)) => {
                            store.store(&out.checkpoint);
                            if let Some(msg) = out.attitude {
                                attitude.send(Stamp::derived_from(sample.header()), &msg)?;
                            }
                        }
                        Ok(None) => {}
                        Err(reason) => rt.telemetry().reject(reason),
                    }
                }
            }
            Wake::Data(i)
                if [&tilt as &dyn Input, &motor, &laser, &vision]
                    .iter()
                    .any(|x| i.is(*x)) =>
            {
                take_others(&mut task)?;
            }
            Wake::Deadline(i) if i.is(&gyro) => {
                take_others(&mut task)?;
                let now = clock::monotonic_ns();
                rt.telemetry().count("gyro_silent", 1);
                if let Some(msg) = task.on_gyro_silent(now) {
                    attitude.send(Stamp::sensor(now), &msg)?;
                }
            }
            Wake::Data(_) | Wake::Deadline(_) => return Err(wake.unrouted()),
            Wake::Timer(_) => {}
        }
        // Refusals of held inputs happen when they are applied, at a later gyro sample.
        for (reason, n) in task.drain_refused() {
            rt.telemetry().reject_n(reason, n);
        }
        for (reason, n) in task.drain_not_held() {
            rt.telemetry().count(reason, n);
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}
