//! `stairctl replay imu` and `stairctl bench imu` as a user runs them, on the BROAD files: the
//! filter meets its accuracy targets at the robot's rates and at the accelerometer's full rate,
//! writes one orientation row per input sample, and the benchmark puts VQF 6D beside it (or says
//! why it cannot).

use std::path::{Path, PathBuf};
use std::process::Command;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/broad")
        .join(name)
}

const TRIAL_14: &str = "14_undisturbed_slow_translation_with_breaks_B.csv.gz";
/// VQF 6D on trial 14 (`stairctl bench imu`, vqf 2.1.2): the target.
const VQF_6D_14: f64 = 0.413;

fn stairctl(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_stairctl"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn broad_trial_14_meets_the_targets_and_writes_every_row() {
    let out = std::env::temp_dir().join(format!("replay-imu-{}.csv", std::process::id()));
    let csv = data(TRIAL_14);
    let run = stairctl(&[
        "replay",
        "imu",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(v["tilt_rate"], "10 Hz", "the robot's rate by default");
    let inclination = v["inclination_rmse_deg"].as_f64().unwrap();
    let heading = v["heading_rmse_deg"].as_f64().unwrap();
    assert!(inclination <= VQF_6D_14, "inclination RMSE {inclination}");
    assert!(heading <= 0.5, "heading RMSE {heading}");
    let csv = std::fs::read_to_string(&out).unwrap();
    std::fs::remove_file(&out).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t_s,qw,qx,qy,qz"));
    assert_eq!(lines.count() as u64, v["samples"].as_u64().unwrap());
}

#[test]
fn the_full_rate_accelerometer_is_taken_as_the_tilt_sensor_on_request() {
    let csv = data(TRIAL_14);
    let run = stairctl(&[
        "replay",
        "imu",
        "--json",
        "--tilt-rate",
        "full",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(v["tilt_rate"], "full");
    let inclination = v["inclination_rmse_deg"].as_f64().unwrap();
    assert!(inclination <= VQF_6D_14, "inclination RMSE {inclination}");
    // A rate that is neither a number nor `full` is a usage error.
    let bad = stairctl(&[
        "replay",
        "imu",
        "--tilt-rate",
        "fast",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("expected `full`"));
}

/// A Python without site packages: `vqf` cannot be imported there.
fn python_without_vqf() -> PathBuf {
    let p = std::env::temp_dir().join(format!("python-without-vqf-{}", std::process::id()));
    std::fs::write(&p, "#!/bin/sh\nexec python3 -S \"$@\"\n").unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

fn bench(python: &Path) -> serde_json::Value {
    let run = stairctl(&["bench", "imu", "--json", "--python", python.to_str().unwrap()]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    serde_json::from_slice(&run.stdout).unwrap()
}

#[test]
fn the_bench_without_vqf_says_why_and_still_scores_ours_on_every_trial() {
    let py = python_without_vqf();
    let v = bench(&py);
    let _ = std::fs::remove_file(&py);
    assert_eq!(v["vqf"]["ran"], false);
    let note = v["vqf"]["note"].as_str().unwrap();
    assert!(note.contains("vqf") && note.contains("not installed"), "{note}");
    let trials = v["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 2, "trial 14 and the trial 05 excerpt: {trials:?}");
    for t in trials {
        assert!(t["ours"]["inclination_rmse_deg"].as_f64().unwrap() < 0.5, "{t}");
        assert!(t["vqf_6d_inclination_rmse_deg"].is_null() && t["ratio"].is_null());
    }
    // Without any Python at all, likewise.
    let v = bench(Path::new("/nonexistent/python3"));
    assert_eq!(v["vqf"]["ran"], false);
}

#[test]
fn the_bench_puts_vqf_beside_ours_where_python_vqf_is_installed() {
    let probe = Command::new("python3").args(["-c", "import vqf, numpy"]).output();
    if !probe.as_ref().is_ok_and(|o| o.status.success()) {
        println!("skipped: python3 with `vqf` and `numpy` is not available (pip install vqf numpy)");
        return;
    }
    let v = bench(Path::new("python3"));
    assert_eq!(v["vqf"]["ran"], true, "{v}");
    for t in v["trials"].as_array().unwrap() {
        let ratio = t["ratio"].as_f64().unwrap();
        println!("{}: ratio {ratio:.2}", t["file"]);
        assert!(ratio <= 1.0, "ours is worse than VQF 6D on {t}");
    }
}
