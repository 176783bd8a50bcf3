//! `stairctl check-config [--config DIR]`: load every project file and report what is wrong.

use std::path::PathBuf;

use stair_config::ConfigDir;
use stair_config::ipc::IpcConfig;
use stair_config::processes::ProcessSet;
use stair_config::robot::RobotModel;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Configuration directory (default: $STAIR_CONFIG_DIR, else the nearest config/).
    #[arg(long)]
    config: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let mut failed = 0;
    let mut report = |name: &str, result: Result<(), stair_config::ConfigError>| match result {
        Ok(()) => println!("ok      {}", dir.path(name).display()),
        Err(e) => {
            failed += 1;
            println!("{e}");
        }
    };
    report("robot.toml", dir.load::<RobotModel>("robot.toml").map(drop));
    report("ipc.toml", dir.load::<IpcConfig>("ipc.toml").map(drop));
    report(
        "processes.toml",
        dir.load::<ProcessSet>("processes.toml").map(drop),
    );
    if failed > 0 {
        return Err(crate::exit::config_refused(format!(
            "{failed} configuration file(s) refused"
        )));
    }
    Ok(())
}
