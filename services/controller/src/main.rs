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

use controller::ControllerParams;
use controller::task::{ControllerTask, Publish};
use shm_types::{ProcessState, topics};
use stair_config::robot::RobotModel;
use stair_runtime::lifecycle::{LifecycleEndpoint, process_name};
use stair_runtime::{Flow, Runtime, Stamp, Wake, clock};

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
    let mut task = ControllerTask::new(&robot, &params)?;
    let rt = Runtime::from_config(&process_name("controller"), &dir)?;

    let lifecycle = LifecycleEndpoint::open(&rt)?;
    let stale = Duration::from_secs_f64(params.inputs.attitude_max_age_s);
    let attitude = rt.subscriber(&topics::ATTITUDE, Some(stale))?;
    let laser = rt.subscriber(&topics::LASER_WALLS, None)?;
    let vision = rt.subscriber(&topics::VISION_EDGES, None)?;
    let tracks = rt.publisher(&topics::TRACK_COMMAND)?;
    let period_hist = rt
        .telemetry()
        .histogram(shm_types::LatencyKind::PERIOD, topics::TRACK_COMMAND.name);
    let mut last_publish_ns = 0u64;
    rt.set_state(ProcessState::INACTIVE);

    // The period histogram measures the control period's jitter in operation: intervals between
    // two steps of an active controller on OK estimates. A step forced by a silent attitude, or on
    // a coasting (DEGRADED) estimate, and the gap before it are faults of their own (counted as
    // `attitude_silent`, and in the estimator's status), not jitter.
    let mut publish = |p: &Publish| -> anyhow::Result<()> {
        let now = clock::monotonic_ns();
        if p.operating && last_publish_ns != 0 {
            rt.telemetry().record(period_hist, now - last_publish_ns);
        }
        last_publish_ns = if p.operating { now } else { 0 };
        // Stamped with the step's own time: a recording then holds what each command was computed
        // for, and a replay steps at it.
        let stamp = Stamp {
            acquired_ns: p.at_ns,
            origin_ns: p.origin_ns(),
        };
        tracks.send(stamp, &p.command)?;
        Ok(())
    };

    let take_observations = |task: &mut ControllerTask| -> anyhow::Result<()> {
        while let Some(w) = laser.receive()? {
            task.on_laser(&w, w.header());
        }
        while let Some(e) = vision.receive()? {
            task.on_vision(&e, e.header());
        }
        Ok(())
    };
    rt.run(&[&lifecycle, &attitude, &laser, &vision], &[], |wake| {
        match wake {
            Wake::Data(i) if i.is(&lifecycle) => {
                let mut active = task.active();
                lifecycle.serve_standard(&mut active, || task.reset())?;
                task.set_active(active);
            }
            Wake::Data(i) if i.is(&attitude) => {
                // Observations queued first: one published before a step's time is then always
                // held before the step, however the wake-ups batched (as a replay holds it).
                take_observations(&mut task)?;
                while let Some(a) = attitude.receive()? {
                    if !task.on_attitude(&a, a.header()) {
                        rt.telemetry().count("attitude_unusable", 1);
                    }
                }
                if let Some(p) = task.step_if_due(clock::monotonic_ns()) {
                    if let Some(fault) = p.fault {
                        rt.telemetry().reject(fault);
                    }
                    publish(&p)?;
                }
            }
            Wake::Data(i) if i.is(&laser) || i.is(&vision) => take_observations(&mut task)?,
            Wake::Deadline(i) if i.is(&attitude) => {
                take_observations(&mut task)?;
                rt.telemetry().count("attitude_silent", 1);
                publish(&task.on_attitude_silent(clock::monotonic_ns()))?;
            }
            Wake::Data(_) | Wake::Deadline(_) => return Err(wake.unrouted()),
            Wake::Timer(_) => {}
        }
        for (reason, n) in task.drain_not_held() {
            rt.telemetry().count(reason, n);
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}
