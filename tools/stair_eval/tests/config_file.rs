//! config/eval.toml loads, validates and refuses what it should.

use std::path::Path;

use stair_config::ConfigDir;
use stair_eval::{Algorithm, EvalParams, Setup};

fn dir() -> ConfigDir {
    ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"))
}

#[test]
fn the_shipped_file_loads_and_every_algorithm_builds() {
    let p: EvalParams = dir().load(EvalParams::FILE).unwrap();
    assert!(p.beyond.fuse_at_measurement_time && !p.paper.fuse_at_measurement_time);
    let s = Setup::load(&dir()).unwrap();
    for a in Algorithm::ALL {
        s.stack(a).unwrap();
    }
    let base = s.pipeline(Algorithm::Baseline);
    assert_eq!(base.vision_rate_hz, Some(s.controller.baseline.rate_hz));
    assert!(!base.use_laser && !base.use_filter);
    assert_eq!(s.pipeline(Algorithm::Beyond).vision_rate_hz, None, "every frame");
}

#[test]
fn unknown_keys_bad_ranges_and_bad_overrides_are_refused_with_their_key() {
    let text = std::fs::read_to_string(dir().path(EvalParams::FILE)).unwrap();
    let file = Path::new(EvalParams::FILE);
    let unknown = text.replace("[delays]", "[delays]\nsurprise = 1");
    let err = stair_config::parse::<EvalParams>(file, &unknown).unwrap_err();
    assert!(err.to_string().contains("surprise"), "{err}");
    let bad = text.replace("vision_s = ", "vision_s = -");
    let err = stair_config::parse::<EvalParams>(file, &bad).unwrap_err();
    assert!(err.to_string().contains("delays.vision_s"), "{err}");
    // An override that makes the controller's configuration inconsistent is refused by Setup.
    let d = dir();
    let mut eval: EvalParams = d.load(EvalParams::FILE).unwrap();
    eval.beyond.controller.landing_m_s = Some(1.9);
    let err = Setup::from_parts(
        d.load("robot.toml").unwrap(),
        d.load("scenarios/paper_staircase.toml").unwrap(),
        d.load(perception::PerceptionParams::FILE).unwrap(),
        &d.load("estimator.toml").unwrap(),
        d.load(controller::CONFIG_FILE).unwrap(),
        eval,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("beyond.controller") && err.contains("landing_m_s"),
        "{err}"
    );
}
