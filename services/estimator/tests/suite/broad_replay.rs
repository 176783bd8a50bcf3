//! The filter on real data: BROAD (Laidig et al., Data 2021, CC BY 4.0), with the shipped
//! configuration at the robot's rates (tilt and heading at 10 Hz). Targets (issue 14): inclination
//! RMSE over the movement samples at most VQF 6D's on every BROAD trial we have, heading RMSE at
//! most 0.5 deg. VQF's figures are constants here so the tests need no Python: they were measured
//! by `stairctl bench imu` (PyPI `vqf` 2.1.2 through `bench/vqf_broad.py`), which scores both on the
//! same samples: the movement samples where ours has an estimate (the excerpt starts in motion and
//! ours initialises 0.1 s in; on all its movement samples VQF scores 0.711 deg).

use std::path::PathBuf;

use estimator::EstimatorParams;
use estimator::replay::{self, TiltRate, run_file, run_file_at, write_csv};
use stair_config::ConfigDir;

const TRIAL_14: &str = "14_undisturbed_slow_translation_with_breaks_B.csv.gz";
const EXCERPT_05: &str = "05_excerpt_t60-80s.csv";
/// VQF 6D inclination RMSE (deg) on the same files and samples, same metric (`stairctl bench imu`).
const VQF_6D_14: f64 = 0.413;
const VQF_6D_05: f64 = 0.637;
/// At full rate ours has an estimate from the first samples on: VQF on those (`--tilt-rate full`).
const VQF_6D_05_FULL: f64 = 0.708;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/broad")
        .join(name)
}

fn params() -> EstimatorParams {
    ConfigDir::discover(None).unwrap().load("estimator.toml").unwrap()
}

/// Ours against VQF 6D, printed with the margin.
fn check_against_vqf(name: &str, m: &replay::BroadMetrics, vqf: f64) {
    println!(
        "BROAD {name}: inclination RMSE {:.3} deg (VQF 6D {vqf:.3}, ratio {:.2}, margin {:.3} deg), heading RMSE {:.3} deg over {} movement samples",
        m.inclination_rmse_deg,
        m.inclination_rmse_deg / vqf,
        vqf - m.inclination_rmse_deg,
        m.heading_rmse_deg,
        m.scored
    );
    assert!(m.inclination_rmse_deg <= vqf, "{name}: {m:?}");
    assert!(m.heading_rmse_deg <= 0.5, "{name}: {m:?}");
}

#[test]
fn trial_14_meets_the_accuracy_targets() {
    let out = run_file(&data(TRIAL_14), &params()).unwrap();
    let m = out.metrics;
    println!("tilt {:?}", out.counters.tilt);
    check_against_vqf("14", &m, VQF_6D_14);
    // Measured 0.339 deg: a regression beyond 0.36 fails here before it reaches VQF's figure.
    assert!(m.inclination_rmse_deg <= 0.36, "{m:?}");
    assert_eq!(out.rows.len(), 55402);
    assert_eq!(m.missing_estimate, 0);
    assert!(m.scored > 25_000);
    assert!(
        out.rows
            .iter()
            .flat_map(|r| r.q_es)
            .all(|q| q.coords.iter().all(|x| x.is_finite()))
    );
    assert_eq!(out.counters.gyro.rejected.total(), 0);
}

#[test]
fn the_trial_05_excerpt_meets_the_accuracy_targets() {
    // It starts in motion with the gyro biases unknown (no rest before it), and rests from 68.1 to
    // 76.0 s: the filter must converge while moving.
    let m = run_file(&data(EXCERPT_05), &params()).unwrap().metrics;
    check_against_vqf("05 excerpt", &m, VQF_6D_05);
    // Measured 0.384 deg.
    assert!(m.inclination_rmse_deg <= 0.41, "{m:?}");
}

#[test]
fn the_full_rate_accelerometer_meets_the_targets_too() {
    // Every accelerometer sample as a tilt measurement (285.7 Hz) instead of 10 Hz blocks: the
    // same noise density, so the same information per second.
    for (name, vqf) in [(TRIAL_14, VQF_6D_14), (EXCERPT_05, VQF_6D_05_FULL)] {
        let out = run_file_at(&data(name), &params(), TiltRate::Full).unwrap();
        assert!(out.counters.tilt.accepted > 5000, "{:?}", out.counters.tilt);
        check_against_vqf(&format!("{} at full rate", &name[..2]), &out.metrics, vqf);
    }
}

#[test]
fn late_headings_in_a_replay_cost_little() {
    // The 20 s excerpt (kept short for debug builds) with every heading delivered 80 ms after it
    // was taken, against the same run with no delay.
    let file = data("05_excerpt_t60-80s.csv");
    let on_time = run_file(&file, &params()).unwrap().metrics;
    let mut p = params();
    p.replay.heading_delay_s = 0.08;
    let out = run_file(&file, &p).unwrap();
    println!(
        "BROAD 05 excerpt, headings on time: {on_time:?}\n                  80 ms late: {:?}",
        out.metrics
    );
    assert!(out.counters.other_heading.fused_late > 150);
    assert!(out.metrics.heading_rmse_deg <= on_time.heading_rmse_deg + 0.05);
    assert!(out.metrics.inclination_rmse_deg <= on_time.inclination_rmse_deg + 0.05);
}

#[test]
fn excerpt_with_a_rest_replays_and_writes_csv() {
    let out = run_file(&data("05_excerpt_t60-80s.csv"), &params()).unwrap();
    println!("BROAD 05 excerpt: {:?}", out.metrics);
    // It starts in motion: the first ~0.1 s (before a tilt block and a heading pair up) has no estimate.
    assert!(out.metrics.scored > 3000 && out.metrics.missing_estimate < 50);
    assert!(out.metrics.inclination_rmse_deg < 2.0 && out.metrics.heading_rmse_deg < 1.0);
    let mut csv = Vec::new();
    write_csv(&out.rows, &mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t_s,qw,qx,qy,qz"));
    assert_eq!(lines.count(), out.rows.len());
    let _ = replay::ReplayRow { t_s: 0.0, q_es: None };
}
