//! `stairctl check-config [--config DIR]`: load every project file (the process set's, the
//! algorithms' and each profile's overlays of them, and every simulator scenario under
//! `scenarios/`, the sweep's included) and report what is wrong.

use std::path::{Path, PathBuf};

use stair_config::ipc::IpcConfig;
use stair_config::processes::ProcessSet;
use stair_config::robot::RobotModel;
use stair_config::{ConfigDir, ConfigError};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Configuration directory (default: $STAIR_CONFIG_DIR, else the nearest config/).
    #[arg(long)]
    config: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let mut failed = 0;
    let mut report = |path: &Path, result: Result<(), ConfigError>| match result {
        Ok(()) => println!("ok      {}", path.display()),
        Err(e) => {
            failed += 1;
            println!("{e}");
        }
    };
    let base: [(&str, Check); 3] = [
        ("robot.toml", |p| stair_config::load::<RobotModel>(p).map(drop)),
        ("ipc.toml", |p| stair_config::load::<IpcConfig>(p).map(drop)),
        ("processes.toml", |p| {
            stair_config::load::<ProcessSet>(p).map(drop)
        }),
    ];
    for (name, check) in base {
        report(&dir.path(name), check(&dir.path(name)));
    }
    // The algorithms' files: the base ones, then each profile's overlays of them.
    let algorithms: [(&str, Check); 3] = [
        (perception::PerceptionParams::FILE, |p| {
            stair_config::load::<perception::PerceptionParams>(p).map(drop)
        }),
        ("estimator.toml", |p| {
            stair_config::load::<estimator::EstimatorParams>(p).map(drop)
        }),
        (controller::CONFIG_FILE, |p| {
            stair_config::load::<controller::ControllerParams>(p).map(drop)
        }),
    ];
    let profiles: Vec<Option<String>> = std::iter::once(None)
        .chain(dir.profiles().into_iter().map(Some))
        .collect();
    for profile in &profiles {
        for (name, check) in algorithms {
            let path = profile
                .as_deref()
                .map_or_else(|| dir.path(name), |p| dir.profile_path(p, name));
            // A profile that does not overlay a file runs the base one, checked already.
            if profile.is_none() || path != dir.path(name) {
                report(&path, check(&path));
            }
        }
    }
    for path in scenario_files(&dir.path("scenarios")) {
        report(
            &path,
            stair_config::load::<stairsim::scenario::Scenario>(&path).map(drop),
        );
    }
    if failed > 0 {
        return Err(crate::exit::config_refused(format!(
            "{failed} configuration file(s) refused"
        )));
    }
    Ok(())
}

/// Every `*.toml` under `dir` and its subdirectories, sorted.
fn scenario_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut dirs = vec![dir.to_path_buf()];
    while let Some(d) = dirs.pop() {
        for entry in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = entry.path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                files.push(p);
            }
        }
    }
    files.sort();
    files
}

/// Load one file as its type, keeping only the verdict.
type Check = fn(&Path) -> Result<(), ConfigError>;
