//! The perception process for real: scans and frames published on the sensor topics come back as
//! wall and stair-edge observations that carry their source's times, and malformed input is refused
//! and counted, never published.

use std::time::Duration;

use perception::laser::ScanGeometry;
use perception::synth::frame::{FrameLook, StairPose, Staircase, render_frame};
use perception::synth::scan::{Pose2, ScanNoise, Stairwell, render_scan};
use perception::vision::CameraModel;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use shm_types::{LaserScan, Message, ObservationStatus, topics};
use stair_config::robot::RobotModel;
use stair_runtime::{Runtime, RuntimeOptions, Stamp, clock};
use system_tests::{Namespace, binary, config_dir, eventually};

fn robot() -> RobotModel {
    config_dir().load("robot.toml").unwrap()
}

fn laser_scan(ranges_m: &[f64]) -> LaserScan {
    let mut scan = LaserScan::zeroed();
    for (slot, r) in scan.ranges_mm.iter_mut().zip(ranges_m) {
        *slot = (r * 1000.0).round().clamp(0.0, f64::from(LaserScan::NO_ECHO_MM)) as u16;
    }
    scan.count = ranges_m.len() as u16;
    scan.start_angle_rad = (-90f32).to_radians();
    scan.resolution_rad = 0.5f32.to_radians();
    scan.max_range_mm = 8000;
    scan
}

#[test]
fn scans_and_frames_become_observations_with_their_source_times() {
    let mut ns = Namespace::new("perc");
    let rt = Runtime::start("test-sensors", &ns.ipc, RuntimeOptions::default()).unwrap();
    let scans = rt.publisher(&topics::LASER_SCAN).unwrap();
    let frames = rt.publisher(&topics::CAMERA).unwrap();
    let walls = rt.subscriber(&topics::LASER_WALLS, None).unwrap();
    let edges = rt.subscriber(&topics::VISION_EDGES, None).unwrap();
    let heartbeats = rt.subscriber(&topics::HEARTBEAT, None).unwrap();
    let p = ns.spawn(ns.command(binary("perception")));
    assert!(eventually(Duration::from_secs(10), || scans
        .connected_subscribers()
        == 1
        && frames.connected_subscribers() == 1));

    let robot = robot();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let heading = 6f64.to_radians();
    let geometry = ScanGeometry::from_robot(&robot.sensors.laser);
    let pose = Pose2 {
        x_m: 1.0,
        y_m: 0.2,
        heading_rad: heading,
    };
    let (ranges, truth) = render_scan(
        &Stairwell::paper(),
        pose,
        &geometry,
        361,
        &ScanNoise::LMS200,
        &mut rng,
    );
    let acquired = clock::monotonic_ns();
    let origin = acquired - 1_000_000;
    scans
        .send(
            Stamp {
                acquired_ns: acquired,
                origin_ns: origin,
            },
            &laser_scan(&ranges),
        )
        .unwrap();

    let camera = CameraModel::from_robot(&robot.sensors.camera);
    let stair_pose = StairPose {
        x_m: 0.8,
        y_m: -0.1,
        heading_rad: heading,
    };
    let (pixels, _) = render_frame(
        &Staircase::paper(),
        stair_pose,
        &camera,
        &FrameLook::INDOOR,
        &mut rng,
    );
    let mut frame = frames.loan().unwrap();
    frame.width = shm_types::FRAME_WIDTH as u32;
    frame.height = shm_types::FRAME_HEIGHT as u32;
    frame.pixels.copy_from_slice(&pixels);
    let frame_time = clock::monotonic_ns();
    frames.publish(frame, Stamp::sensor(frame_time)).unwrap();

    let (mut wall, mut edge) = (None, None);
    assert!(eventually(Duration::from_secs(10), || {
        if let Some(w) = walls.receive().unwrap() {
            wall = Some((*w, *w.header()));
        }
        if let Some(e) = edges.receive().unwrap() {
            edge = Some((*e, *e.header()));
        }
        wall.is_some() && edge.is_some()
    }));
    let (w, wh) = wall.unwrap();
    assert_eq!(w.status, ObservationStatus::OK);
    assert!(
        (w.heading_rad - truth.heading_rad).abs() < 1f64.to_radians(),
        "{w:?}"
    );
    assert!(
        (w.d_left_m / w.d_right_m - truth.d_left_m / truth.d_right_m).abs() < 0.1,
        "{w:?} {truth:?}"
    );
    assert_eq!(
        (wh.acquired_ns, wh.origin_ns),
        (acquired, origin),
        "the scan's times are carried"
    );
    let (e, eh) = edge.unwrap();
    assert!(e.status.has_heading(), "{e:?}");
    assert!((e.heading_rad - heading).abs() < 1.5f64.to_radians(), "{e:?}");
    assert_eq!((eh.acquired_ns, eh.origin_ns), (frame_time, frame_time));

    // A malformed scan is refused and counted in the heartbeat, and nothing is published for it.
    let mut bad = laser_scan(&ranges);
    bad.count = 0;
    scans.send(Stamp::sensor(clock::monotonic_ns()), &bad).unwrap();
    let mut rejected = 0;
    assert!(eventually(Duration::from_secs(5), || {
        while let Some(hb) = heartbeats.receive().unwrap() {
            if hb.process.as_str() == "perception" {
                rejected = hb.rejected;
            }
        }
        rejected == 1
    }));
    assert!(
        walls.receive().unwrap().is_none(),
        "no observation is invented for a malformed scan"
    );
    ns.signal(p, libc::SIGTERM);
    let (_, err, code) = ns
        .wait(p, Duration::from_secs(5))
        .expect("perception exits on SIGTERM");
    assert_eq!(code, Some(0), "{err}");
}
