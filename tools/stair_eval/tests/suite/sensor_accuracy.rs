//! The laser against the simulator's own laser model (perception's targets: heading error RMS
//! <= 1.0 deg, d_L/d_R within 5 %), on the flight and on the approach floor. Vision against the
//! simulator's camera is perception's own test (`services/perception/tests/suite/vision_stairsim.rs`).
//!
//! Poses on the calibrated staircase: O on the nosing line of the flight (the body plane is the
//! nosings' plane) and on the approach floor, across the stairwell and +-12 deg of heading; scans
//! come from stairsim's laser model with its noise, ground truth from the pose.

use nalgebra::{Rotation3, Vector3};
use perception::laser::{ScanGeometry, WallExtractor};
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;
use stairsim::sensors::Pose;
use stairsim::sensors::laser::LaserModel;
use stairsim::{Scenario, Staircase};

struct Fixture {
    robot: RobotModel,
    scenario: Scenario,
    perception: perception::PerceptionParams,
    stairs: Staircase,
}

fn fixture() -> Fixture {
    let dir = ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"));
    let scenario: Scenario = dir.load("scenarios/paper_staircase.toml").unwrap();
    Fixture {
        robot: dir.load("robot.toml").unwrap(),
        stairs: Staircase::new(&scenario.staircase),
        perception: dir.load(perception::PerceptionParams::FILE).unwrap(),
        scenario,
    }
}

/// The body on the flight at (x, y), heading `theta`, rolled by `roll` (rad).
fn on_flight(stairs: &Staircase, x: f64, y: f64, theta: f64, roll: f64) -> Pose {
    let alpha = stairs.inclination();
    Pose {
        rotation: Rotation3::from_axis_angle(&Vector3::y_axis(), -alpha)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), theta)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), roll),
        position: Vector3::new(x, y, stairs.rise + x * alpha.tan()),
    }
}

fn on_floor(x: f64, y: f64, theta: f64) -> Pose {
    Pose {
        rotation: Rotation3::from_axis_angle(&Vector3::z_axis(), theta),
        position: Vector3::new(x, y, 0.0),
    }
}

/// Poses on the flight: 10 stations from 0.2 to 2.9 m, 5 lateral positions, 5 headings.
fn flight_poses() -> impl Iterator<Item = (f64, f64, f64)> {
    (0..10).flat_map(|i| {
        (0..5).flat_map(move |j| {
            (0..5).map(move |k| {
                (
                    0.2 + 0.3 * i as f64,
                    -0.3 + 0.15 * j as f64,
                    (-12.0 + 6.0 * k as f64).to_radians(),
                )
            })
        })
    })
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn laser_heading_and_wall_ratio_on_simulated_scans() {
    let f = fixture();
    let mut laser = LaserModel::new(&f.robot.sensors.laser, &f.scenario.sensors.laser, 4);
    let geometry = ScanGeometry::from_robot(&f.robot.sensors.laser);
    let mut walls = WallExtractor::new(f.perception.laser.clone(), geometry);
    let floor = (0..3).flat_map(|i| {
        (0..5).map(move |j| {
            (
                -1.0 + 0.3 * i as f64,
                -0.3 + 0.15 * j as f64,
                (6.0 * j as f64 - 12.0).to_radians(),
            )
        })
    });
    let poses: Vec<(Pose, f64)> = flight_poses()
        .map(|(x, y, t)| (on_flight(&f.stairs, x, y, t, 0.0), t))
        .chain(floor.map(|(x, y, t)| (on_floor(x, y, t), t)))
        .collect();
    let (mut sq, mut ratio_err, mut ranges) = (0.0, Vec::new(), Vec::new());
    for (seq, (pose, theta)) in poses.iter().enumerate() {
        let scan = laser.scan(0.0, &f.stairs, pose);
        // As perception receives it: millimetres, no echo at the LMS-200's 8.191 m code.
        let msg = stair_eval::sim_io::scan_message(&scan);
        ranges.clear();
        ranges.extend(
            msg.ranges_mm[..usize::from(msg.count)]
                .iter()
                .map(|&mm| f64::from(mm) / 1000.0),
        );
        let o = walls
            .observe_seq(&ranges, seq as u64)
            .unwrap_or_else(|e| panic!("pose {pose:?}: {e}"));
        sq += (o.heading_rad - theta).powi(2);
        let (dl, dr) = (0.75 - pose.position.y, 0.75 + pose.position.y);
        let ratio = o.centre_ratio().expect("both walls in every scan");
        ratio_err.push((ratio / (dl / dr) - 1.0).abs());
    }
    let rms = (sq / poses.len() as f64).sqrt().to_degrees();
    let worst = quantile(&mut ratio_err, 1.0);
    eprintln!(
        "laser on {} simulated scans: heading RMS {rms:.3} deg, d_L/d_R error median {:.2} % worst {:.2} %",
        poses.len(),
        100.0 * quantile(&mut ratio_err, 0.5),
        100.0 * worst
    );
    assert!(rms <= 1.0, "laser heading RMS {rms:.3} deg");
    assert!(worst <= 0.05, "laser d_L/d_R off by {:.1} %", 100.0 * worst);
}
