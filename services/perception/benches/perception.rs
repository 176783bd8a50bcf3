//! Speed of both perception algorithms on one core, and, on the same frames, a standard
//! implementation (imageproc's Canny + Hough `detect_lines`) for comparison of speed and accuracy.
//!
//! Targets: laser <= 50 us per 361-beam scan; vision <= 4 ms per 640x480 frame.
//! Accuracy figures (heading RMS against the synthetic frames' truth) are printed before the timings.
//! Run: `cargo bench -p perception` (release profile, single-threaded).

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use image::GrayImage;
use imageproc::edges::canny;
use imageproc::hough::{LineDetectionOptions, detect_lines};
use perception::carmen::read_log;
use perception::laser::{ScanGeometry, WallExtractor};
use perception::synth::frame::{FrameLook, FrameTruth, StairPose, Staircase, render_frame};
use perception::synth::scan::{Pose2, ScanNoise, Stairwell, render_scan};
use perception::vision::{CameraModel, EdgeDetector, EdgeThresholds, StairEdgeDetector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn config() -> (perception::PerceptionParams, stair_config::robot::RobotModel) {
    let dir = stair_config::ConfigDir::at(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config"));
    (
        dir.load(perception::PerceptionParams::FILE).unwrap(),
        dir.load("robot.toml").unwrap(),
    )
}

fn laser(c: &mut Criterion) {
    let (p, robot) = config();
    let mut ex = WallExtractor::new(p.laser.clone(), ScanGeometry::from_robot(&robot.sensors.laser));
    let geometry = *ex.geometry();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let scans: Vec<Vec<f64>> = (0..32)
        .map(|_| {
            let pose = Pose2 {
                x_m: rng.random_range(0.0..2.5),
                y_m: rng.random_range(-0.35..0.35),
                heading_rad: rng.random_range(-30.0f64..30.0).to_radians(),
            };
            render_scan(
                &Stairwell::paper(),
                pose,
                &geometry,
                361,
                &ScanNoise::LMS200,
                &mut rng,
            )
            .0
        })
        .collect();
    let mut k = 0usize;
    c.bench_function("laser/stairwell_361_beams", |b| {
        b.iter(|| {
            k = (k + 1) % scans.len();
            black_box(ex.observe_seq(black_box(&scans[k]), k as u64).ok())
        })
    });
    let log = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/carmen/infinite-corridor-two-wall-scans.log");
    if let Ok(carmen) = read_log(&log) {
        let g = ScanGeometry {
            resolution_deg: 1.0,
            max_range_m: 8.0,
            mount_forward_m: 0.0,
        };
        let mut ex = WallExtractor::new(p.laser, g);
        let scans: Vec<Vec<f64>> = carmen
            .into_iter()
            .filter_map(|s| s.data.ok())
            .map(|d| d.ranges)
            .collect();
        let mut k = 0usize;
        c.bench_function("laser/carmen_corridor_180_beams", |b| {
            b.iter(|| {
                k = (k + 1) % scans.len();
                black_box(ex.observe_seq(black_box(&scans[k]), k as u64).ok())
            })
        });
    }
}

struct Frames {
    camera: CameraModel,
    images: Vec<Vec<u8>>,
    truth: Vec<FrameTruth>,
}

fn frames() -> Frames {
    let (_, robot) = config();
    let camera = CameraModel::from_robot(&robot.sensors.camera);
    let mut rng = ChaCha8Rng::seed_from_u64(2002);
    let (mut images, mut truth) = (vec![], vec![]);
    for _ in 0..16 {
        let pose = StairPose {
            x_m: rng.random_range(0.3..1.5),
            y_m: rng.random_range(-0.3..0.3),
            heading_rad: rng.random_range(-25.0f64..25.0).to_radians(),
        };
        let (img, t) = render_frame(&Staircase::paper(), pose, &camera, &FrameLook::INDOOR, &mut rng);
        images.push(img);
        truth.push(t);
    }
    Frames {
        camera,
        images,
        truth,
    }
}

/// The standard pipeline: imageproc's Canny (Gaussian sigma 1.4, Sobel) and Hough line detection
/// (1 px x 1 deg accumulator), each line turned into a heading by the same camera mapping as ours
/// and the frame's heading taken as the median over the lines below the horizon.
fn baseline_heading(camera: &CameraModel, img: &GrayImage, low: f32, high: f32) -> Option<f64> {
    let edges = canny(img, low, high);
    let lines = detect_lines(
        &edges,
        LineDetectionOptions {
            vote_threshold: 60,
            suppression_radius: 8,
        },
    );
    let v0 = camera.horizon_row();
    let mut headings: Vec<f64> = lines
        .iter()
        .filter_map(|l| {
            // x cos(m) + y sin(m) = r.
            let m = (l.angle_in_degrees as f64).to_radians();
            if m.sin().abs() < 0.5 {
                return None;
            }
            let k = -m.cos() / m.sin();
            let v_m = (l.r as f64 - camera.cx * m.cos()) / m.sin();
            if v_m - v0 < 8.0 {
                return None;
            }
            let h = camera.heading_of_line(k, v_m);
            (h.abs() <= std::f64::consts::FRAC_PI_4).then_some(h)
        })
        .collect();
    if headings.is_empty() {
        return None;
    }
    headings.sort_by(f64::total_cmp);
    Some(headings[headings.len() / 2])
}

fn vision(c: &mut Criterion) {
    let (p, _) = config();
    let f = frames();
    let mut ours = StairEdgeDetector::new(f.camera, p.vision.clone());
    // imageproc's Sobel reads 8 units per grey level per pixel; same thresholds as ours.
    let (low, high) = (
        8.0 * p.vision.low_threshold as f32,
        8.0 * p.vision.high_threshold as f32,
    );
    let gray: Vec<GrayImage> = f
        .images
        .iter()
        .map(|i| GrayImage::from_raw(640, 480, i.clone()).expect("640x480"))
        .collect();

    // Accuracy of both on the same frames.
    let rms = |errs: &[f64]| (errs.iter().map(|e| e * e).sum::<f64>() / errs.len().max(1) as f64).sqrt();
    let (mut e_ours, mut e_base) = (vec![], vec![]);
    for (k, t) in f.truth.iter().enumerate() {
        if let Ok(o) = ours.observe(&f.images[k]) {
            e_ours.push((o.heading_rad - t.heading_rad).to_degrees());
        }
        if let Some(h) = baseline_heading(&f.camera, &gray[k], low, high) {
            e_base.push((h - t.heading_rad).to_degrees());
        }
    }
    eprintln!(
        "vision accuracy on {} synthetic frames: ours heading RMS {:.3} deg ({} observed); \
         imageproc canny+hough heading RMS {:.3} deg ({} observed)",
        f.images.len(),
        rms(&e_ours),
        e_ours.len(),
        rms(&e_base),
        e_base.len()
    );

    let mut k = 0usize;
    c.bench_function("vision/ours_full_frame", |b| {
        b.iter(|| {
            k = (k + 1) % f.images.len();
            black_box(ours.observe(black_box(&f.images[k])).ok())
        })
    });
    let mut edges = EdgeDetector::default();
    let t = EdgeThresholds {
        low: p.vision.low_threshold,
        high: p.vision.high_threshold,
        max_edge_angle_rad: (p.vision.max_edge_angle_deg + 15.0).to_radians(),
    };
    c.bench_function("vision/ours_edges_only", |b| {
        b.iter(|| {
            k = (k + 1) % f.images.len();
            black_box(edges.detect(black_box(&f.images[k]), 640, 480, &t))
        })
    });
    c.bench_function("vision/imageproc_canny_only", |b| {
        b.iter(|| {
            k = (k + 1) % gray.len();
            black_box(canny(black_box(&gray[k]), low, high))
        })
    });
    c.bench_function("vision/imageproc_canny_hough_full_frame", |b| {
        b.iter(|| {
            k = (k + 1) % gray.len();
            black_box(baseline_heading(&f.camera, black_box(&gray[k]), low, high))
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = laser, vision
}
criterion_main!(benches);
