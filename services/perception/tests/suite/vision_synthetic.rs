//! Vision stair edges against exact truth: frames ray-cast from the paper's staircase (15 cm rise,
//! 30 cm run, 1.5 m wide) through the robot's camera of config/robot.toml (500 px focal length,
//! pitched 15 deg down, 20 cm above the nosings), with Lambertian shading, per-step albedo
//! variation, blur and sensor noise. (The simulator's renderer will replace these frames; its
//! target is a heading RMS of 1.5 deg.)

use std::path::PathBuf;

use perception::synth::frame::{FrameLook, StairPose, Staircase, render_frame};
use perception::vision::{CameraModel, StairEdgeDetector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn detector() -> StairEdgeDetector {
    let dir = stair_config::ConfigDir::at(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config"));
    let p: perception::PerceptionParams = dir.load(perception::PerceptionParams::FILE).unwrap();
    let robot: stair_config::robot::RobotModel = dir.load("robot.toml").unwrap();
    StairEdgeDetector::new(CameraModel::from_robot(&robot.sensors.camera), p.vision)
}

#[test]
fn heading_rms_within_one_degree_and_wall_distances_mostly_within_five_percent() {
    let mut det = detector();
    let cam = *det.camera();
    let mut rng = ChaCha8Rng::seed_from_u64(2002);
    let frames = 10;
    let (mut sq, mut nees, mut rel) = (0.0, 0.0, Vec::new());
    for _ in 0..frames {
        let pose = StairPose {
            x_m: rng.random_range(0.3..1.5),
            y_m: rng.random_range(-0.3..0.3),
            heading_rad: rng.random_range(-25.0f64..25.0).to_radians(),
        };
        let (img, truth) = render_frame(&Staircase::paper(), pose, &cam, &FrameLook::INDOOR, &mut rng);
        let o = det.observe(&img).expect("a staircase frame is observed");
        let err = o.heading_rad - truth.heading_rad;
        sq += err * err;
        nees += err * err / o.heading_variance_rad2;
        assert!(o.merit > 0.0 && o.edges.iter().filter(|e| e.used).count() >= 2);
        for (got, want) in [(o.d_left_m, truth.d_left_m), (o.d_right_m, truth.d_right_m)] {
            if let Some(d) = got {
                rel.push(((d - want) / want).abs());
            }
        }
    }
    let rms = (sq / frames as f64).sqrt().to_degrees();
    rel.sort_by(f64::total_cmp);
    let (walls, median, worst) = (rel.len(), rel[rel.len() / 2], rel[rel.len() - 1]);
    eprintln!(
        "vision: heading RMS {rms:.3} deg, mean NEES {:.2}, {walls} wall distances in {frames} frames, \
         median error {:.1} %, worst {:.1} %",
        nees / frames as f64,
        100.0 * median,
        100.0 * worst
    );
    assert!(rms <= 1.0, "heading RMS {rms:.3} deg");
    assert!(nees / (frames as f64) < 1.5, "variance too optimistic");
    assert!(
        walls >= frames / 2,
        "only {walls} wall distances in {frames} frames"
    );
    // A wall contact is where an edge ends; an edge broken off by noise near the wall can still
    // pass for one, so single values can be off by more, but most are within 5 %.
    assert!(median <= 0.05, "median wall distance error {median:.3}");
    assert!(worst <= 0.3, "worst wall distance error {worst:.3}");
}

#[test]
fn both_walls_in_view_give_the_centre_ratio() {
    // Far enough down the flight and straight up it, both walls' contacts are in the image.
    let mut det = detector();
    let cam = *det.camera();
    let mut both = 0;
    for (k, (y, heading_deg)) in [(0.15, 2.0), (-0.2, -3.0), (0.0, 0.0), (0.1, -1.0)]
        .into_iter()
        .enumerate()
    {
        let mut rng = ChaCha8Rng::seed_from_u64(7 + k as u64);
        let pose = StairPose {
            x_m: 0.4,
            y_m: y,
            heading_rad: f64::to_radians(heading_deg),
        };
        let (img, truth) = render_frame(&Staircase::paper(), pose, &cam, &FrameLook::INDOOR, &mut rng);
        let o = det.observe(&img).unwrap();
        if let Some(ratio) = o.centre_ratio() {
            both += 1;
            let want = truth.d_left_m / truth.d_right_m;
            assert!(
                (ratio.ln() - want.ln()).abs() < 0.1,
                "ratio {ratio:.3} want {want:.3}"
            );
        }
    }
    assert!(both >= 2, "both walls in only {both} of 4 frames");
}

#[test]
fn dimmer_lower_contrast_frames_still_give_the_heading() {
    // The paper's reason for a low threshold: shadowy, low-contrast stairwells.
    let mut det = detector();
    let cam = *det.camera();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let look = FrameLook {
        exposure: 90.0,
        ambient: 0.7,
        albedo_jitter: 0.08,
        noise: 2.5,
    };
    let pose = StairPose {
        x_m: 0.8,
        y_m: 0.05,
        heading_rad: 0.2,
    };
    let (img, truth) = render_frame(&Staircase::paper(), pose, &cam, &look, &mut rng);
    let o = det.observe(&img).expect("observed");
    assert!((o.heading_rad - truth.heading_rad).abs().to_degrees() < 1.0);
}
