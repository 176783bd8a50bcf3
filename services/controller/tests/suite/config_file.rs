//! config/controller.toml loads, validates, and builds a controller against config/robot.toml.

use crate::common;

use std::path::Path;

use controller::{Algorithm, Controller, ControllerParams};

#[test]
fn the_shipped_config_loads_and_designs_a_controller() {
    let p = common::params();
    assert_eq!(p.algorithm, Algorithm::ModelBased);
    assert_eq!(p.rate_hz, 30.0);
    let c = Controller::new(&common::robot(), &p).expect("design");
    // 30 Hz on 200 Hz gyros: the nearest whole number of gyro periods, 7 (35 ms).
    assert!((c.period_s() - 7.0 / 200.0).abs() < 1e-15, "{}", c.period_s());
    let b = Controller::with_algorithm(&common::robot(), &p, Algorithm::Baseline).unwrap();
    assert_eq!(b.algorithm(), Algorithm::Baseline);
}

fn text() -> String {
    let dir = stair_config::ConfigDir::discover(None).unwrap();
    std::fs::read_to_string(dir.path(controller::CONFIG_FILE)).unwrap()
}

fn parse(text: &str) -> Result<ControllerParams, stair_config::ConfigError> {
    stair_config::parse(Path::new("controller.toml"), text)
}

#[test]
fn a_release_threshold_outside_the_engage_threshold_is_refused_by_key() {
    let bad = text().replace("release_ln_ratio = 0.25", "release_ln_ratio = 0.9");
    let err = parse(&bad).unwrap_err();
    let keys: Vec<_> = err.problems().into_iter().map(|(k, _)| k).collect();
    assert!(keys.contains(&"centering.release_ln_ratio".to_string()), "{err}");
}

#[test]
fn unknown_keys_and_unknown_algorithms_are_refused() {
    let bad = text().replace("[speeds]", "[speeds]\nturbo = true");
    assert!(parse(&bad).unwrap_err().to_string().contains("turbo"));
    let bad = text().replace("algorithm = \"model_based\"", "algorithm = \"magic\"");
    assert!(parse(&bad).is_err());
}

#[test]
fn a_rate_up_to_one_kilohertz_is_accepted_and_beyond_refused() {
    let fast = text().replace("rate_hz = 30.0", "rate_hz = 1000.0");
    let p = parse(&fast).unwrap();
    Controller::new(&common::robot(), &p).expect("1 kHz design");
    let too_fast = text().replace("rate_hz = 30.0", "rate_hz = 2000.0");
    assert!(parse(&too_fast).is_err());
}
