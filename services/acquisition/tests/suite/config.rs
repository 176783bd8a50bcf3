//! `config/acquisition.toml` loads and validates; bad values are refused with the key.

use std::path::Path;

use acquisition::AcquisitionConfig;
use acquisition::config::CanBackend;
use stair_config::robot::RobotModel;
use stair_config::{ConfigDir, parse};

fn dir() -> ConfigDir {
    ConfigDir::at(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config"))
}

#[test]
fn the_project_file_loads() {
    let c: AcquisitionConfig = dir().load("acquisition.toml").unwrap();
    assert_eq!(c.gate.command_deadline_ms, 100);
    assert_eq!(c.can.backend, CanBackend::Iceoryx);
    let robot: RobotModel = dir().load("robot.toml").unwrap();
    assert_ne!(robot.drives.left_node_id, robot.drives.right_node_id);
    // 2 m/s at the track: 533 rad/s at the motor, 5093 rpm.
    assert!((robot.drive_counts_per_m_s() * 2.0 - 5093.0).abs() < 1.0);
}

#[test]
fn inconsistent_values_are_refused_with_their_keys() {
    let text = std::fs::read_to_string(dir().path("acquisition.toml")).unwrap();
    let bad = text.replace("can_cycle_ms = 10 ", "can_cycle_ms = 150 ").replace(
        "drive_consumer_timeout_ms = 60 ",
        "drive_consumer_timeout_ms = 30",
    );
    let err = parse::<AcquisitionConfig>(Path::new("acquisition.toml"), &bad).unwrap_err();
    let keys: Vec<String> = err.problems().into_iter().map(|(k, _)| k).collect();
    assert!(keys.contains(&"gate.can_cycle_ms".to_string()), "{keys:?}");
    assert!(
        keys.contains(&"can.drive_consumer_timeout_ms".to_string()),
        "{keys:?}"
    );
    let unknown = text.replace("[camera]", "[camera]\nfps = 3");
    assert!(parse::<AcquisitionConfig>(Path::new("acquisition.toml"), &unknown).is_err());
}
