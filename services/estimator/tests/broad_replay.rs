//! The filter on real data: BROAD trial 14 (Laidig et al., Data 2021, CC BY 4.0), with the shipped
//! configuration. Targets: inclination RMSE <= 0.8 deg, heading RMSE <= 0.5 deg over the movement samples.

use std::path::PathBuf;

use estimator::EstimatorParams;
use estimator::replay::{self, read_log, replay_settings};
use stair_config::ConfigDir;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/broad")
        .join(name)
}

#[test]
fn trial_14_meets_the_accuracy_targets() {
    let params: EstimatorParams = ConfigDir::discover(None).unwrap().load("estimator.toml").unwrap();
    let samples = read_log(&data("14_undisturbed_slow_translation_with_breaks_B.csv.gz")).unwrap();
    assert_eq!(samples.len(), 55402);
    let out = replay::run(&samples, replay_settings(&params), &params.replay);
    let m = out.metrics;
    println!(
        "BROAD 14: inclination RMSE {:.3} deg, heading RMSE {:.3} deg over {} samples",
        m.inclination_rmse_deg, m.heading_rmse_deg, m.scored
    );
    println!("counters: {:?}", out.counters);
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
}
