//! The project's scenario file loads and validates; bad values are refused with the key.

use crate::common;
use common::*;
use stairsim::Scenario;

#[test]
fn paper_staircase_loads_and_is_the_papers_staircase() {
    let s = scenario();
    assert_eq!(
        (s.staircase.rise_m, s.staircase.run_m, s.staircase.width_m),
        (0.15, 0.30, 1.50)
    );
    assert!((12..=14).contains(&s.staircase.steps));
}

#[test]
fn unknown_keys_and_bad_values_are_refused_with_their_key() {
    let path = config().path("scenarios/paper_staircase.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let typo = text.replace("rise_m = 0.15", "rise_m = 0.15\nrize_m = 0.15");
    let e = stair_config::parse::<Scenario>(&path, &typo).unwrap_err();
    assert!(e.to_string().contains("rize_m"), "{e}");
    let bad = text.replace("physics_step_s = 0.001", "physics_step_s = 0.01");
    let e = stair_config::parse::<Scenario>(&path, &bad).unwrap_err();
    assert!(e.to_string().contains("run.physics_step_s"), "{e}");
}
