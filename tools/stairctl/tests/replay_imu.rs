//! `stairctl replay imu` as a user runs it, on the BROAD trial the estimator issue names: the filter
//! meets its accuracy targets and writes one orientation row per input sample.

use std::path::Path;
use std::process::Command;

#[test]
fn broad_trial_14_meets_the_targets_and_writes_every_row() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/broad/14_undisturbed_slow_translation_with_breaks_B.csv.gz");
    let out = std::env::temp_dir().join(format!("replay-imu-{}.csv", std::process::id()));
    let run = Command::new(env!("CARGO_BIN_EXE_stairctl"))
        .args(["replay", "imu", "--json", "--csv"])
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let inclination = v["inclination_rmse_deg"].as_f64().unwrap();
    let heading = v["heading_rmse_deg"].as_f64().unwrap();
    assert!(inclination <= 0.8, "inclination RMSE {inclination}");
    assert!(heading <= 0.5, "heading RMSE {heading}");
    let csv = std::fs::read_to_string(&out).unwrap();
    std::fs::remove_file(&out).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t_s,qw,qx,qy,qz"));
    assert_eq!(lines.count() as u64, v["samples"].as_u64().unwrap());
}
