//! The project's `config/perception.toml` loads and validates, and bad values are refused with the key.

use std::path::{Path, PathBuf};

use perception::PerceptionParams;
use stair_config::{ConfigDir, parse};

fn dir() -> ConfigDir {
    ConfigDir::at(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config"))
}

#[test]
fn project_file_loads() {
    let p: PerceptionParams = dir().load(PerceptionParams::FILE).unwrap();
    assert!(p.laser.fit_threshold_m > 0.0);
    assert!(p.laser.mth_error_fraction <= 1.0);
}

#[test]
fn unknown_keys_and_bad_ranges_are_refused() {
    let text = std::fs::read_to_string(dir().path(PerceptionParams::FILE)).unwrap();
    let file = PathBuf::from(PerceptionParams::FILE);
    let typo = text.replace("fit_tries =", "fit_trys =");
    let e = parse::<PerceptionParams>(&file, &typo).unwrap_err();
    assert!(e.to_string().contains("fit_trys"), "{e}");
    let bad = text.replace("mth_error_fraction = 0.5", "mth_error_fraction = 1.5");
    let e = parse::<PerceptionParams>(&file, &bad).unwrap_err();
    assert!(e.to_string().contains("laser.mth_error_fraction"), "{e}");
}
