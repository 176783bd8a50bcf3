//! stairctl's exit codes (README "Exit codes"), each from the command a person would type, and the
//! one line on stderr that names what is wrong. Nothing here reaches a running set: every case fails
//! before a node exists, or its node is refused.

use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Output};

use stair_config::ipc::PREFIX_ENV;
use stair_config::locate::CONFIG_DIR_ENV;

const STAIRCTL: &str = env!("CARGO_BIN_EXE_stairctl");

fn stairctl(args: &[&str], env: &[(&str, &str)]) -> Output {
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    // A namespace of this call's own: nothing it opens can meet another run's, and what the
    // iceoryx2 node leaves behind is removed once the call is over.
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let prefix = format!("tx{}n{n}_", std::process::id());
    let mut c = Command::new(STAIRCTL);
    c.args(args).env_remove(CONFIG_DIR_ENV).env(PREFIX_ENV, &prefix);
    for (k, v) in env {
        c.env(k, v);
    }
    let out = c.output().expect("stairctl runs");
    let _ = stair_runtime::iceoryx::remove_prefix_leftovers(&prefix);
    out
}

/// A copy of the project's configuration files in a temporary directory.
fn config_copy() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    for f in ["robot.toml", "ipc.toml", "processes.toml"] {
        std::fs::copy(src.join(f), dir.path().join(f)).unwrap();
    }
    std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
    dir
}

/// The code and stderr, with the checks every failure shares: no panic, one line (a
/// configuration error may list several problems, one line each), naming `what`.
fn failed(out: &Output, code: i32, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.contains(what), "names {what:?}: {err}");
    err
}

/// A command that succeeded (exit 0), its stdout as JSON.
fn succeeded_json(out: &Output) -> serde_json::Value {
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn an_unknown_flag_is_a_usage_error() {
    let out = stairctl(&["status", "--bogus"], &[]);
    failed(&out, 2, "--bogus");
    let out = stairctl(&["no-such-command"], &[]);
    failed(&out, 2, "no-such-command");
}

#[test]
fn help_and_version_succeed() {
    let out = stairctl(&["--version"], &[]);
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("stairctl "));
    let out = stairctl(&["status", "--help"], &[]);
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stdout).contains("--config"));
}

#[test]
fn a_missing_configuration_directory_is_a_configuration_error() {
    let out = stairctl(&["status", "--config", "/nonexistent/stair"], &[]);
    failed(&out, 3, "/nonexistent/stair");
    let out = stairctl(&["check-config"], &[(CONFIG_DIR_ENV, "/nonexistent/env")]);
    failed(&out, 3, "/nonexistent/env");
}

#[test]
fn a_refused_file_is_a_configuration_error() {
    let dir = config_copy();
    let robot = dir.path().join("robot.toml");
    let text = std::fs::read_to_string(&robot).unwrap();
    std::fs::write(&robot, text.replacen("mass_kg", "mas_kg", 1)).unwrap();
    let out = stairctl(&["check-config", "--config", dir.path().to_str().unwrap()], &[]);
    assert_eq!(out.status.code(), Some(3));
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(
        report.contains("robot.toml: body.mas_kg: unknown field"),
        "{report}"
    );
    failed(&out, 3, "refused");
}

#[test]
fn an_unreadable_file_is_a_configuration_error() {
    let dir = config_copy();
    let ipc = dir.path().join("ipc.toml");
    std::fs::set_permissions(&ipc, std::fs::Permissions::from_mode(0o000)).unwrap();
    let mut c = Command::new(STAIRCTL);
    c.args(["status", "--config"])
        .arg(dir.path())
        .env(PREFIX_ENV, "txperm_");
    // SAFETY: getuid has no preconditions.
    if unsafe { libc::getuid() } == 0 {
        // root reads any file: run as `nobody` so the permission is what it is for the robot user.
        c.uid(65534).gid(65534);
    }
    let out = c.output().unwrap();
    let _ = stair_runtime::iceoryx::remove_prefix_leftovers("txperm_");
    let err = failed(&out, 3, "ipc.toml");
    assert!(err.contains("ermission denied"), "{err}");
}

#[test]
fn a_prefix_iceoryx2_rejects_is_a_configuration_error() {
    for bad in ["a/b", "with space", "", "x".repeat(40).as_str()] {
        let out = stairctl(&["status"], &[(PREFIX_ENV, bad)]);
        failed(&out, 3, "STAIR_IPC_PREFIX");
    }
}

#[test]
fn an_ipc_setup_failure_is_a_runtime_error() {
    // iceoryx2 cannot create its root below a character device.
    let dir = config_copy();
    let ipc = dir.path().join("ipc.toml");
    let text = std::fs::read_to_string(&ipc).unwrap();
    let text: String = text
        .lines()
        .map(|l| {
            if l.starts_with("root_path") {
                "root_path = \"/dev/null/iceoryx2/\"".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&ipc, text).unwrap();
    let out = stairctl(&["status", "--config", dir.path().to_str().unwrap()], &[]);
    failed(&out, 4, "iceoryx2 node");
}

#[test]
fn a_profile_overlay_with_a_bad_value_is_refused_by_check_config_with_its_file_and_key() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let dir = tempfile::tempdir().unwrap();
    for f in [
        "robot.toml",
        "ipc.toml",
        "processes.toml",
        "perception.toml",
        "estimator.toml",
        "controller.toml",
    ] {
        std::fs::copy(src.join(f), dir.path().join(f)).unwrap();
    }
    let paper = dir.path().join("profiles/paper");
    std::fs::create_dir_all(&paper).unwrap();
    std::fs::write(
        paper.join("perception.toml"),
        "extends = \"../../perception.toml\"\n[process]\nvision_rate_hz = 300.0\n",
    )
    .unwrap();
    let out = stairctl(&["check-config", "--config", dir.path().to_str().unwrap()], &[]);
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(
        report.contains("profiles/paper/perception.toml: process.vision_rate_hz:"),
        "{report}"
    );
    assert!(
        report.contains("ok      ") && report.contains("controller.toml"),
        "{report}"
    );
    failed(&out, 3, "refused");
}

#[test]
fn eval_compare_puts_each_table_1_row_beside_its_simulated_algorithm() {
    let short = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/scenarios/short_flight.toml");
    let out = stairctl(
        &[
            "eval",
            "--runs",
            "1",
            "--compare",
            "--json",
            "--scenario",
            short.to_str().unwrap(),
        ],
        &[],
    );
    let v = succeeded_json(&out);
    for (row, algorithm, robot) in [
        ("baseline", "baseline", [24.0, 8.5, 0.93]),
        ("paper", "paper", [48.0, 7.2, 0.64]),
    ] {
        let cells = v["calibration"][row].as_array().unwrap_or_else(|| panic!("{v}"));
        assert_eq!(cells.len(), 3, "{v}");
        for (cell, (key, paper)) in cells.iter().zip(
            ["v_eff_cm_s", "theta_rms_deg", "ln_dl_dr_rms"]
                .into_iter()
                .zip(robot),
        ) {
            assert_eq!(cell["metric"], key, "{cell}");
            assert_eq!(cell["paper"], paper, "{cell}");
            let simulated = v[algorithm][key].as_f64().unwrap_or_else(|| panic!("{v}"));
            assert_eq!(cell["simulated"].as_f64(), Some(simulated), "{cell}");
            let ratio = cell["ratio"].as_f64().unwrap();
            assert!((ratio - simulated / paper).abs() < 1e-9, "{cell}");
            assert_eq!(cell["within_tolerance"], (ratio - 1.0).abs() <= 0.25, "{cell}");
        }
    }
    assert!(
        v["calibration"].get("beyond").is_none(),
        "beyond has no row of its own: {v}"
    );
}

#[test]
fn eval_takes_a_scenario_file_and_refuses_a_bad_one_with_its_key() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let short = src.join("scenarios/short_flight.toml");
    let out = stairctl(
        &[
            "eval",
            "--runs",
            "1",
            "--json",
            "--scenario",
            short.to_str().unwrap(),
        ],
        &[],
    );
    let v = succeeded_json(&out);
    assert_eq!(v["paper"]["climbs"][0]["outcome"], "ReachedTop", "{v}");
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("steep.toml");
    std::fs::write(
        &bad,
        format!("extends = \"{}\"\n[staircase]\nrise_m = -0.2\n", short.display()),
    )
    .unwrap();
    let out = stairctl(&["eval", "--runs", "1", "--scenario", bad.to_str().unwrap()], &[]);
    failed(&out, 3, "staircase.rise_m");
}

#[test]
fn eval_sweeps_a_directory_of_scenarios_and_names_why_a_climb_was_given_up() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/scenarios");
    let dir = tempfile::tempdir().unwrap();
    for name in ["short_flight.toml", "sweep/too_high_riser.toml"] {
        let file = src.join(name);
        // The copies extend their originals' bases, named by absolute path.
        let text: String = std::fs::read_to_string(&file)
            .unwrap()
            .lines()
            .map(
                |line| match line.strip_prefix("extends = \"").and_then(|r| r.split_once('"')) {
                    Some((base, rest)) => {
                        let base = file.parent().unwrap().join(base);
                        format!("extends = {:?}{rest}\n", base.display().to_string())
                    }
                    None => format!("{line}\n"),
                },
            )
            .collect();
        std::fs::write(dir.path().join(Path::new(name).file_name().unwrap()), text).unwrap();
    }
    let out = stairctl(
        &[
            "eval",
            "--runs",
            "1",
            "--json",
            "--scenarios",
            dir.path().to_str().unwrap(),
        ],
        &[],
    );
    let v = succeeded_json(&out);
    let s = v["scenarios"].as_array().expect("scenarios");
    assert_eq!(s.len(), 2, "{v}");
    assert_eq!(s[0]["scenario"], "short_flight");
    assert_eq!(s[0]["paper"]["climbs"][0]["outcome"], "ReachedTop", "{v}");
    // A riser the arms cannot get the robot over: the sequencer gives up and says why.
    let refused = &s[1]["paper"]["climbs"][0];
    assert_eq!(refused["completed"], false, "{refused}");
    assert!(refused["abort_reason"].is_string(), "{refused}");
    assert_eq!(v["overall"]["paper"]["runs"], 2);
    assert_eq!(v["overall"]["paper"]["completed_fraction"], 0.5);
    // A bad file in the directory is refused with its name and key.
    std::fs::write(dir.path().join("zz_bad.toml"), "[staircase]\nrise_m = -0.2\n").unwrap();
    let out = stairctl(
        &["eval", "--runs", "1", "--scenarios", dir.path().to_str().unwrap()],
        &[],
    );
    failed(&out, 3, "zz_bad.toml");
}
