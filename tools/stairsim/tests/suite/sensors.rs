//! Sensor statistics match their configuration, and the camera shows the nosings where they project.

use crate::common;
use common::*;
use nalgebra::{Rotation3, Vector3};
use stairsim::sensors::Pose;
use stairsim::sensors::camera::CameraModel;
use stairsim::sensors::gyro::GyroModel;
use stairsim::sensors::laser::{LaserModel, NO_ECHO_MM};
use stairsim::sensors::tilt::TiltModel;
use stairsim::{Scenario, Simulator, Staircase};

fn std(xs: &[f64]) -> f64 {
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt()
}

#[test]
fn gyro_white_noise_and_bias_drift_match_robot_toml() {
    let robot = robot();
    let cfg = &robot.sensors.gyro;
    let imp = &scenario().sensors.gyro;
    let r = Rotation3::identity();
    // White noise: one unit, 20 s at rate, stationary.
    let mut g = GyroModel::new(cfg, imp, 5);
    let n = (20.0 * cfg.rate_hz) as usize;
    let z: Vec<f64> = (1..=n)
        .map(|k| g.sample(k as f64 / cfg.rate_hz, &r).rate_rad_s[2].to_degrees())
        .collect();
    let expected = cfg.noise_density_deg_s_rt_hz * cfg.rate_hz.sqrt();
    let measured = std(&z[1..]);
    assert!(
        (measured - expected).abs() < 0.1 * expected,
        "noise {measured} vs {expected} deg/s"
    );
    // Bias random walk: across units, the bias change over T has std sigma_w sqrt(T).
    let t_end = 30.0;
    let drifts: Vec<f64> = (0..300)
        .map(|seed| {
            let mut g = GyroModel::new(cfg, imp, 1000 + seed);
            g.sample(0.0, &r);
            let b0 = g.bias_deg_s[0];
            let steps = (t_end * cfg.rate_hz) as usize;
            for k in 1..=steps {
                g.sample(k as f64 / cfg.rate_hz, &r);
            }
            g.bias_deg_s[0] - b0
        })
        .collect();
    let expected = cfg.bias_random_walk_deg_s_rt_s * t_end.sqrt();
    let measured = std(&drifts);
    assert!(
        (measured - expected).abs() < 0.15 * expected,
        "drift {measured} vs {expected}"
    );
}

#[test]
fn gyro_reports_the_true_rate_quantised_and_saturates() {
    let robot = robot();
    let mut cfg = robot.sensors.gyro.clone();
    cfg.noise_density_deg_s_rt_hz = 0.0;
    cfg.initial_bias_sigma_deg_s = 0.0;
    cfg.bias_random_walk_deg_s_rt_s = 0.0;
    let mut imp = scenario().sensors.gyro;
    imp.scale_error_sigma = 0.0;
    let mut g = GyroModel::new(&cfg, &imp, 1);
    let rate = 30f64.to_radians();
    g.sample(0.0, &Rotation3::identity());
    let s = g.sample(
        0.005,
        &Rotation3::from_axis_angle(&Vector3::z_axis(), rate * 0.005),
    );
    assert!((s.rate_rad_s[2] - rate).abs() <= cfg.resolution_deg_s.to_radians() / 2.0 + 1e-12);
    assert!((s.rate_rad_s[2].to_degrees() / cfg.resolution_deg_s - s.counts[2] as f64).abs() < 1e-6);
    let fast = g.sample(
        0.010,
        &Rotation3::from_axis_angle(&Vector3::x_axis(), 300f64.to_radians() * 0.005),
    );
    assert!(fast.saturated[0] && (fast.rate_rad_s[0].to_degrees() - cfg.range_deg_s).abs() < 0.01);
}

#[test]
fn tilt_reads_pitch_feels_acceleration_and_flags_out_of_range() {
    let robot = robot();
    let cfg = &robot.sensors.tilt;
    let mut imp = scenario().sensors.tilt;
    imp.mounting_bias_sigma_deg = 0.0;
    let pitched = Rotation3::from_axis_angle(&Vector3::y_axis(), -(20f64.to_radians()));
    let mut t = TiltModel::new(cfg, &imp, 3);
    for _ in 0..2000 {
        t.advance(0.001, &pitched, &Vector3::zeros());
    }
    let readings: Vec<f64> = (0..400)
        .map(|k| t.sample(k as f64).pitch_rad.to_degrees())
        .collect();
    let mean = readings.iter().sum::<f64>() / readings.len() as f64;
    assert!((mean - 20.0).abs() < 0.05, "{mean}");
    assert!(
        (std(&readings) - cfg.noise_deg).abs() < 0.03,
        "{}",
        std(&readings)
    );
    // Level but braking at 2 m/s^2: the electrolyte swings forward and reads nose down.
    let mut t = TiltModel::new(cfg, &imp, 3);
    for _ in 0..2000 {
        t.advance(0.001, &Rotation3::identity(), &Vector3::new(-2.0, 0.0, 0.0));
    }
    let braking: f64 = (0..200)
        .map(|k| t.sample(k as f64).pitch_rad.to_degrees())
        .sum::<f64>()
        / 200.0;
    assert!(
        (braking + (2.0f64 / 9.80665).atan().to_degrees()).abs() < 0.1,
        "{braking}"
    );
    let steep = Rotation3::from_axis_angle(&Vector3::y_axis(), -(55f64.to_radians()));
    let mut t = TiltModel::new(cfg, &imp, 3);
    t.advance(0.001, &steep, &Vector3::zeros());
    let s = t.sample(0.0);
    assert!(s.out_of_range && (s.pitch_rad.to_degrees() - cfg.range_deg).abs() < 1e-9);
}

fn start_pose(s: &Scenario) -> (Staircase, Pose) {
    let sim = Simulator::new(s, &robot(), 1);
    (sim.staircase().clone(), sim.pose())
}

#[test]
fn laser_noise_matches_its_accuracy_and_the_side_beams_see_the_walls() {
    let robot = robot();
    let s = quiet_scenario();
    let (stairs, pose) = start_pose(&s);
    let mut imp = s.sensors.laser.clone();
    imp.dropout_probability = 0.0;
    let mut laser = LaserModel::new(&robot.sensors.laser, &imp, 9);
    let truth = laser.true_ranges(&stairs, &pose);
    assert!(
        (truth[0].unwrap() - 0.75).abs() < 1e-9,
        "beam 0 to the right wall: {:?}",
        truth[0]
    );
    assert!(
        (truth[360].unwrap() - 0.75).abs() < 1e-9,
        "beam 360 to the left wall"
    );
    let mut residuals = Vec::new();
    for k in 0..40 {
        let scan = laser.scan(k as f64, &stairs, &pose);
        for (i, t) in truth.iter().enumerate() {
            match t {
                Some(r) => residuals.push(scan.ranges_mm[i] as f64 / 1000.0 - r),
                None => assert_eq!(scan.ranges_mm[i], NO_ECHO_MM),
            }
        }
    }
    let expected = robot.sensors.laser.accuracy_m;
    assert!(
        (std(&residuals) - expected).abs() < 0.05 * expected,
        "{}",
        std(&residuals)
    );
    // From the floor the level scan plane (20 cm up) passes over the 15 cm first riser and meets the second.
    let ahead = truth[180].unwrap();
    let expected = 1.0 + stairs.run - robot.sensors.laser.forward_m;
    assert!((ahead - expected).abs() < 1e-9, "second riser ahead: {ahead}");
}

#[test]
fn camera_shows_dark_nosing_edges_where_the_nosings_project() {
    let robot = robot();
    let s = quiet_scenario();
    let (stairs, pose) = start_pose(&s);
    let mut cam = CameraModel::new(&robot.sensors.camera, &s.sensors.camera, &stairs, 2);
    let mut frame = cam.blank_frame();
    cam.render(0.0, &pose, &mut frame);
    let mean3 = |u: f64, v: f64| {
        let (u, v) = (u as usize, v as usize);
        let mut acc = 0.0;
        for dv in 0..3 {
            for du in 0..3 {
                acc += frame.pixel(u + du - 1, v + dv - 1) as f64;
            }
        }
        acc / 9.0
    };
    let mut checked = 0;
    for k in 1..4 {
        let (x, z) = stairs.nosings[k];
        // From 20 cm up, the steps ahead rise above the camera: their risers face it. Just below the
        // nosing is the dark band; the middle of the riser is lit.
        let (u, v) = cam.project(&pose, &Vector3::new(x, 0.0, z - 0.008)).unwrap();
        let (ur, vr) = cam
            .project(&pose, &Vector3::new(x, 0.0, z - 0.5 * stairs.rise))
            .unwrap();
        if !(2.0..=477.0).contains(&v) || vr > 477.0 {
            continue;
        }
        let (edge, riser) = (mean3(u, v), mean3(ur, vr));
        assert!(
            edge < 60.0 && riser > edge + 20.0,
            "nosing {k}: edge {edge} at ({u:.0},{v:.0}), riser {riser}"
        );
        checked += 1;
    }
    assert!(checked >= 2, "at least two nosings in view");
    let centre = frame.pixel(320, 470) as f64;
    assert!(
        centre > 150.0,
        "the floor in front of the robot is lit like a tread: {centre}"
    );
}
