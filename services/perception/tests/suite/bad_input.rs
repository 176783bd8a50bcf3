//! Bad input never panics and never yields an invented heading: each case gives a clear "no
//! observation" with its reason. Random scans and frames never panic (proptest).

use std::path::PathBuf;

use perception::laser::{LaserReject, ScanGeometry, WallExtractor};
use perception::vision::{CameraModel, StairEdgeDetector, VisionReject};
use proptest::prelude::*;

fn config() -> (perception::PerceptionParams, stair_config::robot::RobotModel) {
    let dir = stair_config::ConfigDir::at(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config"));
    (
        dir.load(perception::PerceptionParams::FILE).unwrap(),
        dir.load("robot.toml").unwrap(),
    )
}

fn laser() -> WallExtractor {
    let (p, robot) = config();
    WallExtractor::new(p.laser, ScanGeometry::from_robot(&robot.sensors.laser))
}

fn vision() -> StairEdgeDetector {
    let (p, robot) = config();
    StairEdgeDetector::new(CameraModel::from_robot(&robot.sensors.camera), p.vision)
}

fn laser_reason(ranges: &[f64]) -> LaserReject {
    laser().observe_seq(ranges, 0).expect_err("no observation").reason
}

#[test]
fn bad_scans_are_refused_with_their_reason() {
    assert_eq!(laser_reason(&[]), LaserReject::EmptyScan);
    assert_eq!(laser_reason(&[8.0; 361]), LaserReject::AllMaxRange);
    assert_eq!(laser_reason(&[81.91; 361]), LaserReject::AllMaxRange);
    assert_eq!(laser_reason(&[f64::NAN; 361]), LaserReject::AbsurdValues);
    assert_eq!(laser_reason(&[-1.0; 361]), LaserReject::AbsurdValues);
    assert_eq!(laser_reason(&[1e12; 361]), LaserReject::AbsurdValues);
    assert_eq!(laser_reason(&[f64::INFINITY; 361]), LaserReject::AbsurdValues);
    assert_eq!(laser_reason(&[0.0; 361]), LaserReject::TooFewPoints);
    let mut few = vec![8.0; 361];
    few[100..105].fill(1.0);
    assert_eq!(laser_reason(&few), LaserReject::TooFewPoints);
    assert_eq!(laser_reason(&[1.0; 722]), LaserReject::TooManyBeams);
    // Points everywhere but no line: ranges scattered at random between 0.5 and 7.5 m.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let scattered: Vec<f64> = (0..361)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            0.5 + 7.0 * (state >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect();
    assert_eq!(laser_reason(&scattered), LaserReject::NoSegment);
}

#[test]
fn a_few_nan_readings_in_a_good_scan_are_skipped_not_fatal() {
    // A corridor: walls at y = +-0.75 m.
    let ranges: Vec<f64> = (0..361)
        .map(|i| {
            let a = (-90.0 + 0.5 * i as f64).to_radians();
            if i % 40 == 0 {
                f64::NAN
            } else {
                (0.75 / a.sin().abs()).min(8.0)
            }
        })
        .collect();
    let w = laser().observe_seq(&ranges, 0).expect("observed despite NaNs");
    assert!(w.heading_rad.abs().to_degrees() < 0.5);
    assert!(w.beams.absurd == 10);
}

fn vision_reason(pixels: &[u8]) -> VisionReject {
    vision().observe(pixels).expect_err("no observation").reason
}

#[test]
fn bad_frames_are_refused_with_their_reason() {
    let n = 640 * 480;
    assert_eq!(vision_reason(&[]), VisionReject::WrongSize);
    assert_eq!(vision_reason(&vec![100; n - 1]), VisionReject::WrongSize);
    assert_eq!(vision_reason(&vec![0; n]), VisionReject::Black);
    assert_eq!(vision_reason(&vec![3; n]), VisionReject::Black);
    assert_eq!(vision_reason(&vec![255; n]), VisionReject::Saturated);
    assert_eq!(vision_reason(&vec![128; n]), VisionReject::LowContrast);
    // Contrast but only vertical structure (no stair edge can be near vertical): no edges.
    let stripes: Vec<u8> = (0..n)
        .map(|i| if (i % 640) / 80 % 2 == 0 { 60 } else { 180 })
        .collect();
    assert_eq!(vision_reason(&stripes), VisionReject::NoEdges);
    // Horizontal structure above the horizon only (the ceiling, not the stairs): no stair edges.
    let sky: Vec<u8> = (0..n)
        .map(|i| {
            if i / 640 < 40 {
                60
            } else if i / 640 < 80 {
                180
            } else {
                60
            }
        })
        .collect();
    assert_eq!(vision_reason(&sky), VisionReject::NoStairEdges);
}

#[test]
fn a_wrongly_sized_camera_model_is_refused_not_a_panic() {
    let (p, robot) = config();
    let mut cam = CameraModel::from_robot(&robot.sensors.camera);
    cam.width = 2;
    let mut det = StairEdgeDetector::new(cam, p.vision);
    assert_eq!(
        det.observe(&[0; 960]).unwrap_err().reason,
        VisionReject::WrongSize
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_scans_never_panic(ranges in prop::collection::vec(
        prop_oneof![
            4 => 0.0f64..10.0,
            1 => Just(f64::NAN),
            1 => Just(81.91f64),
            1 => Just(-3.0f64),
            1 => Just(f64::INFINITY),
        ],
        0..400,
    ), seq in any::<u64>()) {
        match laser().observe_seq(&ranges, seq) {
            Ok(w) => {
                prop_assert!(w.heading_rad.is_finite() && w.heading_rad.abs() <= std::f64::consts::FRAC_PI_4);
                prop_assert!(w.heading_variance_rad2.is_finite() && w.heading_variance_rad2 > 0.0);
                prop_assert!(w.d_left_m.is_none_or(|d| d.is_finite() && d > 0.0));
                prop_assert!(w.d_right_m.is_none_or(|d| d.is_finite() && d > 0.0));
            }
            Err(e) => prop_assert!(e.beams.total == ranges.len()),
        }
    }

    #[test]
    fn random_small_frames_never_panic(
        w in 0usize..40, h in 0usize..40, seed in any::<u64>(), kind in 0u8..3
    ) {
        let (p, robot) = config();
        let mut cam = CameraModel::from_robot(&robot.sensors.camera);
        (cam.width, cam.height, cam.cx, cam.cy) = (w, h, w as f64 / 2.0, h as f64 / 2.0);
        let mut det = StairEdgeDetector::new(cam, p.vision);
        let mut state = seed | 1;
        let pixels: Vec<u8> = (0..w * h).map(|i| {
            state ^= state << 13; state ^= state >> 7; state ^= state << 17;
            match kind { 0 => state as u8, 1 => if (i / w.max(1)) % 5 == 0 { 200 } else { 40 }, _ => (state % 3) as u8 * 120 }
        }).collect();
        if let Ok(o) = det.observe(&pixels) {
            prop_assert!(o.heading_rad.is_finite() && o.heading_variance_rad2 > 0.0 && o.merit > 0.0);
        }
    }

}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_full_frames_never_panic(seed in any::<u64>()) {
        let mut det = vision();
        let mut state = seed | 1;
        let pixels: Vec<u8> = (0..640 * 480).map(|_| {
            state ^= state << 13; state ^= state >> 7; state ^= state << 17;
            state as u8
        }).collect();
        if let Ok(o) = det.observe(&pixels) {
            prop_assert!(o.heading_rad.is_finite() && o.heading_rad.abs() <= std::f64::consts::FRAC_PI_4);
        }
    }
}
