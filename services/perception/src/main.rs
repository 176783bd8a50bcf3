//! The perception process: laser scans and camera frames in, wall and stair-edge observations out.
//!
//! Thin by design: what it does with a sample is `perception::task`; this file opens the ports,
//! hands each sample to the task and publishes. A frame that arrives while an older one waits is
//! the one processed (the camera topic buffers one frame, `receive_latest` drains the rest).

/// Counts allocations, so the heartbeat can show the hot path makes none.
#[global_allocator]
static ALLOC: stair_runtime::CountingAllocator = stair_runtime::CountingAllocator;

use std::time::Duration;

use perception::PerceptionParams;
use perception::task::PerceptionTask;
use shm_types::{ProcessState, topics};
use stair_config::robot::RobotModel;
use stair_runtime::{Flow, Runtime, Stamp, Wake, lifecycle::process_name};

/// A sensor silent for this long makes the process report itself degraded.
const SENSOR_DEADLINE: Duration = Duration::from_millis(500);

/// Command line of the `perception` binary (the supervisor passes `--config DIR`).
#[derive(Debug, clap::Parser)]
#[command(
    name = "perception",
    version,
    about = "Laser walls and vision stair edges: scans and frames in, heading and centre observations out"
)]
struct Cli {
    #[command(flatten)]
    process: stair_runtime::cli::ProcessArgs,
}

fn main() -> std::process::ExitCode {
    stair_runtime::init_logging();
    let cli: Cli = stair_runtime::cli::parse();
    stair_runtime::cli::report("perception", run(&cli))
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    let dir = cli.process.config_dir()?;
    let robot: RobotModel = dir.load("robot.toml")?;
    let params: PerceptionParams = dir.load(PerceptionParams::FILE)?;
    let rt = Runtime::from_config(&process_name("perception"), &dir)?;

    let scans = rt.subscriber(&topics::LASER_SCAN, Some(SENSOR_DEADLINE))?;
    let frames = rt.subscriber(&topics::CAMERA, Some(SENSOR_DEADLINE))?;
    let walls_out = rt.publisher(&topics::LASER_WALLS)?;
    let edges_out = rt.publisher(&topics::VISION_EDGES)?;
    let mut task = PerceptionTask::new(&robot, &params);
    rt.set_state(ProcessState::ACTIVE);

    let counted = |nothing_seen: Option<&'static str>| {
        if let Some(reason) = nothing_seen {
            rt.telemetry().count(reason, 1);
        }
    };
    rt.run(&[&scans, &frames], &[], |wake| {
        match wake {
            Wake::Data(i) if i.is(&scans) => {
                while let Some(scan) = scans.receive()? {
                    match task.on_scan(&scan, scan.header().seq) {
                        Ok(Some(o)) => {
                            counted(o.nothing_seen);
                            walls_out.send(Stamp::derived_from(scan.header()), &o.message)?;
                        }
                        Ok(None) => {}
                        Err(reason) => rt.telemetry().reject(reason),
                    }
                }
            }
            Wake::Data(i) if i.is(&frames) => {
                if let Some(frame) = frames.receive_latest()? {
                    match task.on_frame(&frame, frame.header().acquired_ns) {
                        Ok(Some(o)) => {
                            counted(o.nothing_seen);
                            edges_out.send(Stamp::derived_from(frame.header()), &o.message)?;
                        }
                        Ok(None) => {}
                        Err(reason) => {
                            rt.telemetry().reject(reason);
                            return Ok(Flow::Continue);
                        }
                    }
                }
            }
            Wake::Deadline(i) => {
                let silent = if i.is(&scans) {
                    "laser_silent"
                } else {
                    "camera_silent"
                };
                rt.telemetry().count(silent, 1);
                rt.set_state(ProcessState::DEGRADED);
                return Ok(Flow::Continue);
            }
            Wake::Data(_) => return Err(wake.unrouted()),
            Wake::Timer(_) => {}
        }
        rt.set_state(ProcessState::ACTIVE);
        Ok(Flow::Continue)
    })?;
    Ok(())
}
