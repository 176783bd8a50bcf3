//! The perception process's task on messages: the observation published for each scan and frame,
//! without a process.

use std::path::PathBuf;

use perception::laser::ScanGeometry;
use perception::synth::scan::{Pose2, ScanNoise, Stairwell, render_scan};
use perception::task::PerceptionTask;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use shm_types::{CameraFrame, LaserScan, Message, ObservationStatus};
use stair_config::robot::RobotModel;

fn params() -> (perception::PerceptionParams, RobotModel) {
    let dir = stair_config::ConfigDir::at(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config"));
    (
        dir.load(perception::PerceptionParams::FILE).unwrap(),
        dir.load("robot.toml").unwrap(),
    )
}

fn task() -> (PerceptionTask, RobotModel) {
    let (p, robot) = params();
    (PerceptionTask::new(&robot, &p), robot)
}

/// The scan message the acquisition process publishes for `ranges_m` (millimetres, 8191 = no echo).
fn scan_message(ranges_m: &[f64]) -> LaserScan {
    let mut s = LaserScan::zeroed();
    for (out, r) in s.ranges_mm.iter_mut().zip(ranges_m) {
        *out = (r * 1000.0).round().min(8191.0) as u16;
    }
    s.count = ranges_m.len() as u16;
    s
}

#[test]
fn a_stairwell_scan_gives_the_walls_heading_and_both_distances() {
    let (mut task, robot) = task();
    let geometry = ScanGeometry::from_robot(&robot.sensors.laser);
    let pose = Pose2 {
        x_m: 1.0,
        y_m: 0.2,
        heading_rad: 5f64.to_radians(),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (ranges, truth) = render_scan(
        &Stairwell::paper(),
        pose,
        &geometry,
        361,
        &ScanNoise::LMS200,
        &mut rng,
    );
    let o = task
        .on_scan(&scan_message(&ranges), 7)
        .expect("well formed")
        .expect("laser on");
    assert!(o.nothing_seen.is_none());
    let w = o.message;
    assert_eq!(w.status, ObservationStatus::OK);
    assert!(
        (w.heading_rad - truth.heading_rad).abs() < 1f64.to_radians(),
        "{} vs {}",
        w.heading_rad,
        truth.heading_rad
    );
    assert!((w.d_left_m - truth.d_left_m).abs() < 0.03 && (w.d_right_m - truth.d_right_m).abs() < 0.03);
}

#[test]
fn a_scan_of_nothing_is_published_with_its_reason() {
    let (mut task, _) = task();
    let o = task
        .on_scan(&scan_message(&[8.191; 361]), 1)
        .expect("well formed")
        .expect("laser on");
    assert_eq!(o.message.status, ObservationStatus::NO_OBSERVATION);
    assert_ne!(o.message.reason, 0);
    assert!(o.nothing_seen.is_some());
}

#[test]
fn malformed_samples_are_refused() {
    let (mut task, _) = task();
    let mut empty = scan_message(&[]);
    assert_eq!(task.on_scan(&empty, 1).unwrap_err(), "scan_malformed");
    empty.count = u16::MAX;
    assert_eq!(task.on_scan(&empty, 2).unwrap_err(), "scan_malformed");
    let mut f = CameraFrame::zeroed();
    f.width = 320;
    f.height = shm_types::FRAME_HEIGHT as u32;
    assert_eq!(task.on_frame(&f, 0).unwrap_err(), "frame_malformed");
    f.width = shm_types::FRAME_WIDTH as u32;
    let o = task
        .on_frame(&f, 0)
        .expect("a black frame is well formed")
        .expect("due");
    assert_eq!(o.message.status, ObservationStatus::NO_OBSERVATION);
}

#[test]
fn frames_are_taken_at_the_vision_rate_and_a_process_without_laser_ignores_scans() {
    let (mut p, robot) = params();
    p.process.vision_rate_hz = 10.0;
    p.process.laser = false;
    let mut task = PerceptionTask::new(&robot, &p);
    // A 30 Hz camera with a millisecond of jitter: every third frame is taken.
    let jittered = |k: u64| k * 33_333_333 + if k.is_multiple_of(2) { 1_000_000 } else { 0 };
    let taken = (0..30u64).filter(|&k| task.frame_due(jittered(k))).count();
    assert_eq!(taken, 10);
    assert!(task.on_scan(&scan_message(&[1.0; 361]), 1).unwrap().is_none());
    // At the camera's own rate every frame is, jitter or not.
    p.process.vision_rate_hz = 30.0;
    let mut every = PerceptionTask::new(&robot, &p);
    assert!((0..30u64).all(|k| every.frame_due(jittered(k))));
}
