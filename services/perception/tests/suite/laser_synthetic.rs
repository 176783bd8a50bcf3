//! Laser walls against exact truth: synthetic scans of the paper's stairwell (two side walls 1.5 m
//! apart, a wall across the top), SICK-like noise (+-5 mm uniform), random no-echo beams and gaps.

use std::path::PathBuf;

use perception::angle::wrap_quarter;
use perception::laser::{LaserWalls, ScanGeometry, WallExtractor, WallRole};
use perception::synth::scan::{Obstacle, Pose2, ScanNoise, Stairwell, render_scan};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn extractor() -> WallExtractor {
    let dir = stair_config::ConfigDir::at(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config"));
    let p: perception::PerceptionParams = dir.load(perception::PerceptionParams::FILE).unwrap();
    let robot: stair_config::robot::RobotModel = dir.load("robot.toml").unwrap();
    WallExtractor::new(p.laser, ScanGeometry::from_robot(&robot.sensors.laser))
}

fn random_pose(rng: &mut ChaCha8Rng, max_heading_deg: f64) -> Pose2 {
    Pose2 {
        x_m: rng.random_range(0.0..2.5),
        y_m: rng.random_range(-0.35..0.35),
        heading_rad: rng.random_range(-max_heading_deg..max_heading_deg).to_radians(),
    }
}

struct Errors {
    heading_sq: f64,
    n: usize,
    worst_ratio_err: f64,
    both: usize,
}

fn run(well: &Stairwell, scans: usize, max_heading_deg: f64, seed: u64) -> Errors {
    let mut ex = extractor();
    let geometry = *ex.geometry();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut e = Errors {
        heading_sq: 0.0,
        n: 0,
        worst_ratio_err: 0.0,
        both: 0,
    };
    for k in 0..scans {
        let pose = random_pose(&mut rng, max_heading_deg);
        let (ranges, truth) = render_scan(well, pose, &geometry, 361, &ScanNoise::LMS200, &mut rng);
        let w: LaserWalls = ex
            .observe_seq(&ranges, k as u64)
            .expect("a stairwell scan is observed");
        let err = wrap_quarter(w.heading_rad - truth.heading_rad).to_degrees();
        e.heading_sq += err * err;
        e.n += 1;
        if well.left_wall && well.right_wall {
            let (l, r) = (w.d_left_m.expect("left wall"), w.d_right_m.expect("right wall"));
            let rel = |got: f64, want: f64| ((got - want) / want).abs();
            e.worst_ratio_err = e
                .worst_ratio_err
                .max(rel(l, truth.d_left_m))
                .max(rel(r, truth.d_right_m));
            e.worst_ratio_err = e
                .worst_ratio_err
                .max(rel(l / r, truth.d_left_m / truth.d_right_m));
            e.both += 1;
        }
    }
    e
}

#[test]
fn stairwell_heading_rms_within_one_degree_and_distances_within_five_percent() {
    let e = run(&Stairwell::paper(), 300, 30.0, 7);
    let rms = (e.heading_sq / e.n as f64).sqrt();
    eprintln!(
        "heading RMS {rms:.3} deg, worst d_L/d_R/ratio error {:.2} %",
        100.0 * e.worst_ratio_err
    );
    assert!(rms <= 1.0, "heading RMS {rms:.3} deg");
    assert_eq!(e.both, 300);
    assert!(
        e.worst_ratio_err <= 0.05,
        "worst relative distance error {:.3}",
        e.worst_ratio_err
    );
}

#[test]
fn clutter_against_the_walls_does_not_bias_heading_or_distances() {
    let mut well = Stairwell::paper();
    well.obstacles = vec![
        Obstacle {
            x_min: 1.0,
            x_max: 1.3,
            y_min: 0.55,
            y_max: 0.75,
        },
        Obstacle {
            x_min: 2.2,
            x_max: 2.3,
            y_min: -0.75,
            y_max: -0.6,
        },
        Obstacle {
            x_min: 3.0,
            x_max: 3.1,
            y_min: -0.1,
            y_max: 0.0,
        },
    ];
    let e = run(&well, 200, 25.0, 11);
    let rms = (e.heading_sq / e.n as f64).sqrt();
    eprintln!(
        "clutter: heading RMS {rms:.3} deg, worst distance error {:.2} %",
        100.0 * e.worst_ratio_err
    );
    assert!(rms <= 1.0, "heading RMS {rms:.3} deg");
    assert!(
        e.worst_ratio_err <= 0.05,
        "worst relative distance error {:.3}",
        e.worst_ratio_err
    );
}

#[test]
fn a_missing_wall_gives_heading_but_no_ratio() {
    let mut well = Stairwell::paper();
    well.left_wall = false;
    let mut ex = extractor();
    let geometry = *ex.geometry();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let pose = Pose2 {
        x_m: 1.0,
        y_m: 0.1,
        heading_rad: 10f64.to_radians(),
    };
    let (ranges, truth) = render_scan(&well, pose, &geometry, 361, &ScanNoise::LMS200, &mut rng);
    let w = ex.observe_seq(&ranges, 0).unwrap();
    assert!(w.d_left_m.is_none(), "{:?}", w.d_left_m);
    assert!((w.d_right_m.unwrap() - truth.d_right_m).abs() < 0.03);
    assert!(w.centre_ratio().is_none());
    assert!((w.heading_rad - truth.heading_rad).abs().to_degrees() < 1.0);
    // The error statistics over many poses hold with one wall too.
    let e = run(&well, 100, 30.0, 5);
    assert!((e.heading_sq / e.n as f64).sqrt() <= 1.0);
}

#[test]
fn the_top_wall_counts_for_heading_not_for_distances() {
    // Only the wall across the top is visible: the heading comes from it (mod 90 deg), no distances.
    let well = Stairwell {
        width_m: 1.5,
        left_wall: false,
        right_wall: false,
        left_wall_end_x_m: None,
        top_wall_x_m: Some(2.0),
        obstacles: vec![],
    };
    let mut ex = extractor();
    let geometry = *ex.geometry();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for h in [-40.0f64, -12.0, 0.0, 7.5, 33.0, 44.0] {
        let pose = Pose2 {
            x_m: 0.5,
            y_m: 0.0,
            heading_rad: h.to_radians(),
        };
        let (ranges, truth) = render_scan(&well, pose, &geometry, 361, &ScanNoise::LMS200, &mut rng);
        let w = ex.observe_seq(&ranges, 1).unwrap();
        let err = wrap_quarter(w.heading_rad - truth.heading_rad).to_degrees();
        assert!(err.abs() < 1.0, "heading {h}: error {err}");
        assert!(w.d_left_m.is_none() && w.d_right_m.is_none());
        assert!(w.segments.iter().any(|s| s.role == WallRole::Across));
    }
}

#[test]
fn the_wall_ahead_is_measured_along_the_flight() {
    let well = Stairwell {
        top_wall_x_m: Some(3.0),
        ..Stairwell::paper()
    };
    let mut ex = extractor();
    let geometry = *ex.geometry();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for h in [-20.0f64, 0.0, 15.0] {
        let pose = Pose2 {
            x_m: 1.0,
            y_m: 0.1,
            heading_rad: h.to_radians(),
        };
        let (ranges, _) = render_scan(&well, pose, &geometry, 361, &ScanNoise::LMS200, &mut rng);
        let w = ex.observe_seq(&ranges, 2).unwrap();
        let ahead = w.wall_ahead_m().expect("the top wall is in view");
        assert!(
            (ahead - 2.0).abs() < 0.03,
            "heading {h}: wall ahead {ahead} m, want 2.0 m"
        );
    }
    let no_top = Stairwell {
        top_wall_x_m: None,
        ..Stairwell::paper()
    };
    let pose = Pose2 {
        x_m: 1.0,
        y_m: 0.0,
        heading_rad: 0.0,
    };
    let (ranges, _) = render_scan(&no_top, pose, &geometry, 361, &ScanNoise::LMS200, &mut rng);
    assert_eq!(ex.observe_seq(&ranges, 3).unwrap().wall_ahead_m(), None);
}

#[test]
fn headings_near_plus_minus_45_average_correctly() {
    // At 44.5 deg the side walls imply +44.5 but noise spreads segments across the wrap at +-45:
    // the circular mean must stay near +-45, never collapse towards 0.
    let mut ex = extractor();
    let geometry = *ex.geometry();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for k in 0..20 {
        let pose = Pose2 {
            x_m: 1.0,
            y_m: 0.0,
            heading_rad: 44.7f64.to_radians(),
        };
        let (ranges, truth) = render_scan(
            &Stairwell::paper(),
            pose,
            &geometry,
            361,
            &ScanNoise::LMS200,
            &mut rng,
        );
        let w = ex.observe_seq(&ranges, k).unwrap();
        let err = wrap_quarter(w.heading_rad - truth.heading_rad).to_degrees();
        assert!(err.abs() < 1.0, "error {err}");
    }
}

#[test]
fn the_reported_variance_is_honest() {
    // Normalised errors err^2 / variance must not average above 1 (the Kalman filter must not trust
    // the laser more than it deserves); the configured floor (real walls are never exactly
    // parallel) makes it well below 1 on these perfect walls, but the sigma stays useful (< 1 deg).
    let mut ex = extractor();
    let geometry = *ex.geometry();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut nees = 0.0;
    for k in 0..200 {
        let pose = random_pose(&mut rng, 30.0);
        let (ranges, truth) = render_scan(
            &Stairwell::paper(),
            pose,
            &geometry,
            361,
            &ScanNoise::LMS200,
            &mut rng,
        );
        let w = ex.observe_seq(&ranges, k).unwrap();
        let err = wrap_quarter(w.heading_rad - truth.heading_rad);
        nees += err * err / w.heading_variance_rad2;
        assert!(w.heading_variance_rad2.sqrt().to_degrees() < 1.0);
    }
    let mean = nees / 200.0;
    eprintln!("mean normalised squared heading error {mean:.3}");
    assert!((0.001..1.0).contains(&mean), "{mean}");
}

#[test]
fn the_same_scan_and_sequence_number_give_the_same_result() {
    let mut ex = extractor();
    let geometry = *ex.geometry();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let pose = Pose2 {
        x_m: 1.0,
        y_m: 0.2,
        heading_rad: -0.2,
    };
    let (ranges, _) = render_scan(
        &Stairwell::paper(),
        pose,
        &geometry,
        361,
        &ScanNoise::LMS200,
        &mut rng,
    );
    let a = ex.observe_seq(&ranges, 42).unwrap();
    let _ = ex.observe_seq(&ranges, 7).unwrap();
    let b = ex.observe_seq(&ranges, 42).unwrap();
    assert_eq!(a, b);
}
