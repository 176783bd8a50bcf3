//! Laser heading on real scans: the MIT Infinite Corridor scans in which both corridor walls are
//! clean straight lines (Radish data set, via the PLE paper's corrected logs; see
//! ../shared/data/README.md). The .tsv gives each scan's right and left wall direction in the laser
//! frame (deg, CCW). A wall at direction `phi` in the laser frame means the robot points `-phi` off
//! the corridor's axis, so the expected heading (our convention: CCW positive) is `-phi` mod 90 deg.

use std::path::PathBuf;

use perception::angle::wrap_quarter;
use perception::carmen::read_log;
use perception::replay::replay_scans;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/carmen")
        .join(name)
}

fn params() -> perception::PerceptionParams {
    let dir = stair_config::ConfigDir::at(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config"));
    dir.load(perception::PerceptionParams::FILE)
        .expect("config/perception.toml loads")
}

struct Truth {
    right_deg: f64,
    left_deg: f64,
    width_m: f64,
}

fn truth() -> Vec<Truth> {
    let text = std::fs::read_to_string(data("infinite-corridor-two-wall-scans.tsv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split('\t').map(|t| t.parse().unwrap()).collect();
            Truth {
                right_deg: f[1],
                left_deg: f[2],
                width_m: f[3],
            }
        })
        .collect()
}

#[test]
fn two_wall_corridor_heading_within_one_degree_rms() {
    let scans = read_log(&data("infinite-corridor-two-wall-scans.log")).unwrap();
    let truth = truth();
    assert_eq!(scans.len(), truth.len());
    let p = params();
    let report = replay_scans(&scans, &p.laser, 8.0);
    let (mut sq, mut n, mut width_sq, mut widths) = (0.0, 0, 0.0, 0);
    for (rec, t) in report.scans.iter().zip(&truth) {
        let expected = wrap_quarter(-(0.5 * (t.right_deg + t.left_deg)).to_radians()).to_degrees();
        let Some(h) = rec.heading_deg else {
            eprintln!("scan {}: no observation {:?}", rec.index, rec.reject);
            continue;
        };
        let err = wrap_quarter((h - expected).to_radians()).to_degrees();
        if err.abs() > 1.5 {
            eprintln!(
                "scan {}: heading {h:.2} expected {expected:.2} ({} segments)",
                rec.index, rec.segments
            );
        }
        sq += err * err;
        n += 1;
        if let (Some(l), Some(r)) = (rec.d_left_m, rec.d_right_m) {
            width_sq += (l + r - t.width_m).powi(2);
            widths += 1;
        }
    }
    let rms = (sq / n as f64).sqrt();
    let width_rms = (width_sq / widths.max(1) as f64).sqrt();
    eprintln!(
        "heading RMS {rms:.3} deg over {n} of {} scans; width RMS {width_rms:.3} m over {widths}",
        truth.len()
    );
    assert!(n as f64 >= 0.98 * truth.len() as f64, "observed only {n}");
    assert!(rms <= 1.0, "heading RMS {rms:.3} deg");
    assert!(
        widths as f64 >= 0.9 * truth.len() as f64,
        "both walls in only {widths}"
    );
    assert!(width_rms <= 0.10, "corridor width RMS {width_rms:.3} m");
}
