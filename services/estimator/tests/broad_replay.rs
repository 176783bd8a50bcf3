//! The filter on real data: BROAD (Laidig et al., Data 2021, CC BY 4.0), with the shipped
//! configuration. Targets on trial 14: inclination RMSE <= 0.8 deg, heading RMSE <= 0.5 deg over the
//! movement samples. (VQF 6D on the same file: 0.41 deg inclination, see bench/vqf_broad.py.)

use std::path::PathBuf;

use estimator::EstimatorParams;
use estimator::replay::{self, run_file, write_csv};
use stair_config::ConfigDir;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/broad")
        .join(name)
}

fn params() -> EstimatorParams {
    ConfigDir::discover(None).unwrap().load("estimator.toml").unwrap()
}

#[test]
fn trial_14_meets_the_accuracy_targets() {
    let out = run_file(
        &data("14_undisturbed_slow_translation_with_breaks_B.csv.gz"),
        &params(),
    )
    .unwrap();
    let m = out.metrics;
    println!(
        "BROAD 14: inclination RMSE {:.3} deg, heading RMSE {:.3} deg over {} movement samples",
        m.inclination_rmse_deg, m.heading_rmse_deg, m.scored
    );
    println!("tilt {:?}", out.counters.tilt);
    assert_eq!(out.rows.len(), 55402);
    assert_eq!(m.missing_estimate, 0);
    assert!(m.scored > 25_000);
    assert!(m.inclination_rmse_deg <= 0.8, "{m:?}");
    assert!(m.heading_rmse_deg <= 0.5, "{m:?}");
    assert!(
        out.rows
            .iter()
            .flat_map(|r| r.q_es)
            .all(|q| q.coords.iter().all(|x| x.is_finite()))
    );
    assert_eq!(out.counters.gyro.rejected.total(), 0);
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
