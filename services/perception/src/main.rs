//! The perception process: laser scans and camera frames in, wall and stair-edge observations out.
//!
//! Thin by design: the algorithms are the library's; this file converts messages, calls them, and
//! publishes. Each observation carries its source sample's acquisition and origin times, so the
//! estimator can fuse it at the time it was taken. A frame that arrives while an older one waits is
//! the one processed (the camera topic buffers one frame, `receive_latest` drains the rest).

/// Counts allocations, so the heartbeat can show the hot path makes none.
#[global_allocator]
static ALLOC: stair_runtime::CountingAllocator = stair_runtime::CountingAllocator;

use std::time::Duration;

use perception::PerceptionParams;
use perception::laser::{LaserOutcome, ScanGeometry, WallExtractor};
use perception::vision::{CameraModel, StairEdgeDetector, VisionOutcome};
use shm_types::{CameraFrame, LaserScan, Message, ObservationStatus, ProcessState, topics};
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
    let geometry = ScanGeometry::from_robot(&robot.sensors.laser);
    let mut laser = WallExtractor::new(params.laser.clone(), geometry);
    let mut vision = StairEdgeDetector::new(
        CameraModel::from_robot(&robot.sensors.camera),
        params.vision.clone(),
    );
    let mut ranges = Vec::with_capacity(shm_types::LASER_BEAMS);
    rt.set_state(ProcessState::ACTIVE);

    rt.run(&[&scans, &frames], &[], |wake| {
        match wake {
            Wake::Data(0) => {
                while let Some(scan) = scans.receive()? {
                    let Some(()) = scan_ranges(&scan, &mut ranges) else {
                        rt.telemetry().reject("scan_malformed");
                        continue;
                    };
                    let outcome = laser.observe_seq(&ranges, scan.header().seq);
                    let msg = walls_message(&outcome);
                    if let Err(no) = &outcome {
                        rt.telemetry().count(no.reason.name(), 1);
                    }
                    walls_out.send(Stamp::derived_from(scan.header()), &msg)?;
                }
            }
            Wake::Data(_) => {
                if let Some(frame) = frames.receive_latest()? {
                    if !frame_is_well_formed(&frame) {
                        rt.telemetry().reject("frame_malformed");
                        return Ok(Flow::Continue);
                    }
                    let outcome = vision.observe(&frame.pixels);
                    if let Err(no) = &outcome {
                        rt.telemetry().count(no.reason.name(), 1);
                    }
                    edges_out.send(Stamp::derived_from(frame.header()), &edges_message(&outcome))?;
                }
            }
            Wake::Deadline(i) => {
                rt.telemetry()
                    .count(if i == 0 { "laser_silent" } else { "camera_silent" }, 1);
                rt.set_state(ProcessState::DEGRADED);
                return Ok(Flow::Continue);
            }
            Wake::Timer(_) => {}
        }
        rt.set_state(ProcessState::ACTIVE);
        Ok(Flow::Continue)
    })?;
    Ok(())
}

/// The scan's ranges in metres (no-echo stays at its 8.191 m value: the library treats readings at
/// or beyond the maximum range as no echo); `None` for a scan whose beam count is impossible.
fn scan_ranges(scan: &LaserScan, out: &mut Vec<f64>) -> Option<()> {
    let n = usize::from(scan.count);
    if n == 0 || n > scan.ranges_mm.len() {
        return None;
    }
    out.clear();
    out.extend(scan.ranges_mm[..n].iter().map(|&mm| f64::from(mm) / 1000.0));
    Some(())
}

fn frame_is_well_formed(frame: &CameraFrame) -> bool {
    frame.width as usize == shm_types::FRAME_WIDTH && frame.height as usize == shm_types::FRAME_HEIGHT
}

fn walls_message(outcome: &LaserOutcome) -> shm_types::LaserWalls {
    let mut m = shm_types::LaserWalls::zeroed();
    match outcome {
        Ok(w) => {
            m.heading_rad = w.heading_rad;
            m.heading_var_rad2 = w.heading_variance_rad2;
            m.d_left_m = w.d_left_m.unwrap_or(0.0);
            m.d_right_m = w.d_right_m.unwrap_or(0.0);
            m.wall_ahead_m = w.wall_ahead_m().unwrap_or(0.0);
            m.segments = w.segments.len().min(usize::from(u16::MAX)) as u16;
            m.status = if w.centre_ratio().is_some() {
                ObservationStatus::OK
            } else {
                ObservationStatus::HEADING_ONLY
            };
        }
        Err(no) => {
            m.status = ObservationStatus::NO_OBSERVATION;
            m.reason = no.reason as u8 + 1;
        }
    }
    m
}

fn edges_message(outcome: &VisionOutcome) -> shm_types::VisionEdges {
    let mut m = shm_types::VisionEdges::zeroed();
    match outcome {
        Ok(e) => {
            m.heading_rad = e.heading_rad;
            m.heading_var_rad2 = e.heading_variance_rad2;
            m.merit = e.merit;
            m.d_ratio = e.centre_ratio().unwrap_or(0.0);
            m.edges = e.edges.len().min(usize::from(u16::MAX)) as u16;
            m.status = if e.centre_ratio().is_some() {
                ObservationStatus::OK
            } else {
                ObservationStatus::HEADING_ONLY
            };
        }
        Err(no) => {
            m.status = ObservationStatus::NO_OBSERVATION;
            m.reason = no.reason as u8 + 1;
        }
    }
    m
}
