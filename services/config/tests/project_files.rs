//! The project's own configuration files parse and validate, and each kind of bad file is refused
//! with the file, the key and the reason.

use std::path::{Path, PathBuf};

use stair_config::ipc::IpcConfig;
use stair_config::processes::ProcessSet;
use stair_config::robot::RobotModel;
use stair_config::{ConfigDir, ConfigError, parse};

fn project_config() -> ConfigDir {
    ConfigDir::at(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config"))
}

fn robot_text() -> String {
    std::fs::read_to_string(project_config().path("robot.toml")).unwrap()
}

fn problems(e: &ConfigError) -> Vec<(String, String)> {
    e.problems()
}

#[test]
fn project_files_are_valid() {
    let dir = project_config();
    let robot: RobotModel = dir.load("robot.toml").unwrap();
    assert_eq!(robot.body.mass_kg, 20.0);
    assert_eq!(robot.sensors.laser.beams, 361);
    let _: IpcConfig = dir.load("ipc.toml").unwrap();
    let set: ProcessSet = dir.load("processes.toml").unwrap();
    assert!(set.processes.iter().any(|p| p.name == "estimator"));
    let chain = set
        .supervisor
        .drive_chain
        .as_ref()
        .expect("the project set has a drive chain");
    assert!(set.process(&chain.estimator).unwrap().lifecycle);
    assert!(set.process(&chain.controller).unwrap().lifecycle);
    assert!(!set.process("perception").unwrap().lifecycle);
}

fn processes_text() -> String {
    std::fs::read_to_string(project_config().path("processes.toml")).unwrap()
}

fn process_problems(text: &str) -> Vec<(String, String)> {
    problems(&parse::<ProcessSet>(Path::new("processes.toml"), text).unwrap_err())
}

#[test]
fn per_process_restart_limits_override_the_supervisor_defaults() {
    let text = processes_text().replace(
        "heartbeat_deadline_ms = 300\n",
        "heartbeat_deadline_ms = 300\nrestart_limits = { backoff_initial_ms = 5, backoff_max_ms = 50, max_restarts = 2, window_ms = 1000 }\n",
    );
    let set = parse::<ProcessSet>(Path::new("processes.toml"), &text).unwrap();
    let laser = set.process("acq-laser").unwrap();
    assert_eq!(set.restart_limits(laser).max_restarts, 2);
    let estimator = set.process("estimator").unwrap();
    assert_eq!(set.restart_limits(estimator), set.supervisor.restart_limits);
}

#[test]
fn a_drive_chain_must_name_managed_processes() {
    let text = processes_text().replace("controller = \"controller\"", "controller = \"perception\"");
    let p = process_problems(&text);
    assert_eq!(p[0].0, "supervisor.drive_chain.controller", "{p:?}");
    assert!(p[0].1.contains("lifecycle = true"), "{p:?}");
    let text = processes_text().replace("estimator = \"estimator\"", "estimator = \"nobody\"");
    let p = process_problems(&text);
    assert_eq!(p[0].0, "supervisor.drive_chain.estimator", "{p:?}");
}

#[test]
fn a_permit_renewed_slower_than_it_expires_is_refused() {
    let text = processes_text().replace("permit_renew_period_ms = 50", "permit_renew_period_ms = 200");
    let p = process_problems(&text);
    assert_eq!(p[0].0, "supervisor.drive_chain.permit_renew_period_ms", "{p:?}");
}

#[test]
fn inconsistent_restart_limits_and_deadlines_are_refused() {
    let text = processes_text()
        .replace("backoff_max_ms = 2000", "backoff_max_ms = 10")
        .replace("heartbeat_deadline_ms = 100\n", "heartbeat_deadline_ms = 40\n");
    let keys: Vec<_> = process_problems(&text).into_iter().map(|p| p.0).collect();
    assert!(
        keys.contains(&"supervisor.restart_limits.backoff_max_ms".to_string()),
        "{keys:?}"
    );
    assert!(
        keys.contains(&"process[5].heartbeat_deadline_ms".to_string()),
        "{keys:?}"
    );
}

#[test]
fn unknown_key_names_file_and_key() {
    let text = robot_text().replace("mass_kg = 20.0", "mass_kg = 20.0\nmas_kg = 3.0");
    let file = PathBuf::from("robot.toml");
    let err = parse::<RobotModel>(&file, &text).unwrap_err();
    let p = problems(&err);
    assert_eq!(p.len(), 1);
    assert_eq!(p[0].0, "body.mas_kg");
    assert!(p[0].1.contains("unknown field"), "{}", p[0].1);
    assert!(
        err.to_string()
            .starts_with("robot.toml: body.mas_kg: unknown field"),
        "{err}"
    );
}

#[test]
fn wrong_type_names_the_key() {
    let text = robot_text().replace("mass_kg = 20.0", "mass_kg = \"heavy\"");
    let err = parse::<RobotModel>(Path::new("robot.toml"), &text).unwrap_err();
    let p = problems(&err);
    assert_eq!(p[0].0, "body.mass_kg");
    assert!(p[0].1.contains("invalid type"), "{}", p[0].1);
}

#[test]
fn missing_key_is_reported() {
    let text: String = robot_text()
        .lines()
        .filter(|l| !l.starts_with("mass_kg"))
        .map(|l| format!("{l}\n"))
        .collect();
    let err = parse::<RobotModel>(Path::new("robot.toml"), &text).unwrap_err();
    let p = problems(&err);
    assert!(p[0].1.contains("missing field `mass_kg`"), "{p:?}");
    assert_eq!(p[0].0, "body.mass_kg");
    // A whole section missing is named as itself, not as the file's root.
    let full = robot_text();
    let start = full.find("[body]").expect("robot.toml has [body]");
    let end = start + full[start..].find("\n[").expect("a section after [body]") + 1;
    let text = format!("{}{}", &full[..start], &full[end..]);
    let err = parse::<RobotModel>(Path::new("robot.toml"), &text).unwrap_err();
    let p = problems(&err);
    assert_eq!(
        p[0],
        ("body".to_string(), "missing field `body`".to_string()),
        "{p:?}"
    );
}

#[test]
fn out_of_range_values_are_all_reported() {
    let text = robot_text()
        .replace("mass_kg = 20.0", "mass_kg = -2.0")
        .replace("lag_s = 0.020", "lag_s = 5.0");
    let err = parse::<RobotModel>(Path::new("robot.toml"), &text).unwrap_err();
    let keys: Vec<_> = problems(&err).into_iter().map(|p| p.0).collect();
    assert_eq!(keys, ["body.mass_kg", "motor.lag_s"]);
    let msg = err.to_string();
    assert!(
        msg.contains("robot.toml: body.mass_kg: -2 is outside [1, 500]"),
        "{msg}"
    );
}

#[test]
fn syntax_error_names_the_file() {
    let err = parse::<RobotModel>(Path::new("robot.toml"), "[body\nmass_kg = 1").unwrap_err();
    assert!(err.to_string().starts_with("robot.toml: .: "), "{err}");
}

#[test]
fn missing_file_names_the_file() {
    let err = stair_config::load::<RobotModel>(Path::new("/nonexistent/robot.toml")).unwrap_err();
    assert!(err.to_string().starts_with("/nonexistent/robot.toml: "), "{err}");
}

#[test]
fn duplicate_process_names_are_refused() {
    let text = r#"
[runtime]
heartbeat_period_ms = 50
latency_snapshot_period_ms = 1000
lock_memory = false
[supervisor]
tick_period_ms = 10
startup_timeout_ms = 1000
node_scan_period_ms = 100
adopt_window_ms = 100
lifecycle_retry_ms = 100
stop_timeout_ms = 1000
[supervisor.restart_limits]
backoff_initial_ms = 10
backoff_max_ms = 100
max_restarts = 3
window_ms = 1000
[[process]]
name = "estimator"
executable = "estimator"
heartbeat_deadline_ms = 100
[[process]]
name = "estimator"
executable = "estimator"
heartbeat_deadline_ms = 100
restart = "sometimes"
"#;
    // The bad enum value is a schema error and is reported first.
    let err = parse::<ProcessSet>(Path::new("processes.toml"), text).unwrap_err();
    assert_eq!(problems(&err)[0].0, "process[1].restart", "{err}");
    let err = parse::<ProcessSet>(
        Path::new("processes.toml"),
        &text.replace("restart = \"sometimes\"\n", ""),
    )
    .unwrap_err();
    assert_eq!(problems(&err)[0].0, "process[1].name", "{err}");
}

#[test]
fn bad_prefix_is_refused() {
    let text = "prefix = \"a/b\"\nroot_path = \"/tmp/iceoryx2/\"\ncreation_timeout_ms = 500\ncleanup_dead_nodes = true\n";
    let err = parse::<IpcConfig>(Path::new("ipc.toml"), text).unwrap_err();
    assert_eq!(problems(&err)[0].0, "prefix");
}

#[test]
fn the_prefix_variable_replaces_the_files_prefix() {
    // One test owns the variable; it is process-wide.
    // SAFETY: no other test of this binary reads or writes STAIR_IPC_PREFIX.
    unsafe { std::env::set_var(stair_config::ipc::PREFIX_ENV, "run42_") };
    let ipc = IpcConfig::load(&project_config()).unwrap();
    assert_eq!(ipc.prefix, "run42_");
    unsafe { std::env::set_var(stair_config::ipc::PREFIX_ENV, "bad/prefix") };
    let err = IpcConfig::load(&project_config()).unwrap_err().to_string();
    assert!(
        err.contains("STAIR_IPC_PREFIX") && err.contains("bad/prefix"),
        "{err}"
    );
    unsafe { std::env::remove_var(stair_config::ipc::PREFIX_ENV) };
}

/// The process set's text with `key = value` of process `name`'s entry replaced by `line`.
fn with_entry_line(text: &str, name: &str, old: &str, new: &str) -> String {
    let at = text.find(&format!("name = \"{name}\"")).expect("the entry");
    let rel = text[at..].find(old).expect("the line in the entry");
    format!("{}{new}{}", &text[..at + rel], &text[at + rel + old.len()..])
}

#[test]
fn a_spinner_sharing_a_core_with_another_priority_is_refused() {
    // The hot chain spins on core 1 at priority 0; a controller at 70 there would never be
    // yielded the core by the other two, nor yield it to them.
    let text = with_entry_line(
        &processes_text(),
        "controller",
        "priority = 0\n",
        "priority = 70\n",
    );
    let p = process_problems(&text);
    assert!(
        p.iter().any(|(k, r)| k.ends_with(".wait")
            && r.contains("\"estimator\" spins")
            && r.contains("priority 70")),
        "{p:?}"
    );
    // One priority for the three: accepted.
    let text = with_entry_line(&text, "estimator", "priority = 0\n", "priority = 70\n");
    let text = with_entry_line(&text, "acq-can", "priority = 0\n", "priority = 70\n");
    parse::<ProcessSet>(Path::new("processes.toml"), &text).unwrap();
}

#[test]
fn spin_windows_are_checked_against_the_strategy() {
    // The CAN owner (process[0]) spins by default.
    let spin = |keys: &str| with_entry_line(&processes_text(), "acq-can", "wait = \"spin\"\n", keys);
    let p = process_problems(&spin("wait = \"spin_then_block\"\nspin_window_us = 0\n"));
    assert!(p.iter().any(|(k, _)| k == "process[0].spin_window_us"), "{p:?}");
    let p = process_problems(&spin("wait = \"spin\"\nspin_window_us = 150\n"));
    assert!(
        p.iter()
            .any(|(k, r)| k == "process[0].spin_window_us" && r.contains("spin_then_block")),
        "{p:?}"
    );
    assert!(parse::<ProcessSet>(Path::new("processes.toml"), &spin("wait = \"spinning\"\n")).is_err());
}
