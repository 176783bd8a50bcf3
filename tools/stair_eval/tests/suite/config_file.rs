//! config/eval.toml loads, validates and refuses what it should.

use std::path::Path;

use stair_config::ConfigDir;
use stair_eval::{Algorithm, EvalParams, Setup};

fn dir() -> ConfigDir {
    ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"))
}

#[test]
fn the_shipped_file_loads_and_every_algorithm_builds() {
    let _: EvalParams = dir().load(EvalParams::FILE).unwrap();
    let s = Setup::load(&dir()).unwrap();
    for a in Algorithm::ALL {
        s.stack(a).unwrap();
    }
    use estimator::params::FuseAt;
    let (paper, base, beyond) = (
        s.profile(Algorithm::Paper),
        s.profile(Algorithm::Baseline),
        s.profile(Algorithm::Beyond),
    );
    assert_eq!(
        base.perception.process.vision_rate_hz,
        base.controller.baseline.rate_hz
    );
    assert!(!base.perception.process.laser && paper.perception.process.laser);
    assert_eq!(base.controller.algorithm, controller::Algorithm::Baseline);
    assert_eq!(paper.controller.algorithm, controller::Algorithm::ModelBased);
    assert_eq!(paper.estimator.process.fuse_headings_at, FuseAt::Arrival);
    assert_eq!(beyond.estimator.process.fuse_headings_at, FuseAt::Measurement);
    assert!(!paper.controller.sequencer.landing_slow_down && beyond.controller.sequencer.landing_slow_down);
    assert_eq!(beyond.perception.process.vision_rate_hz, 30.0, "every frame");
    assert!(beyond.controller.speeds.climb_m_s > paper.controller.speeds.climb_m_s);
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
    // A profile whose overlay makes the controller's configuration inconsistent is refused, with
    // the overlay's file and key.
    let tmp = std::env::temp_dir().join(format!("stair-eval-profile-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    copy_dir(dir().root(), &tmp);
    std::fs::write(
        tmp.join("profiles/beyond/controller.toml"),
        "extends = \"../../controller.toml\"\n[speeds]\nlanding_m_s = 1.9\n",
    )
    .unwrap();
    let err = Setup::load(&ConfigDir::at(&tmp)).unwrap_err().to_string();
    assert!(
        err.contains("profiles/beyond/controller.toml") && err.contains("landing_m_s"),
        "{err}"
    );
    std::fs::remove_dir_all(&tmp).unwrap();
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if e.file_type().unwrap().is_dir() {
            copy_dir(&src, &dst);
        } else {
            std::fs::copy(&src, &dst).unwrap();
        }
    }
}
