//! `stairctl up [--sim] [--config DIR]`: run the supervisor in the foreground until Ctrl-C.
//!
//! With `--sim` the simulator (`stairsim`) is started first, in this terminal's process group, so
//! Ctrl-C ends the world and the set together; it ends by itself when the robot reaches the top, and
//! the set keeps running (without sensors) until Ctrl-C. `stairctl climb --sim` is the job that
//! climbs and measures; `up --sim` is for watching and poking a running set by hand.
//!
//! stairctl replaces itself with the supervisor (exec), so Ctrl-C (SIGINT) reaches the supervisor
//! directly and it stops the set in order: permit revoked, managed processes deactivated, every
//! process terminated. The processes themselves run in their own process groups and never see the
//! terminal's Ctrl-C; if the supervisor is killed instead, they keep running and the next
//! `stairctl up` adopts them.

use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::Command;

use anyhow::Context;

/// Overrides where the supervisor executable is (default: beside stairctl, then PATH).
const SUPERVISOR_ENV: &str = "STAIR_SUPERVISOR";

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run against the simulator: start `stairsim` first and pass --sim on to the supervisor
    /// (every process of the set gets STAIR_SIM=1).
    #[arg(long)]
    sim: bool,
    /// The simulator's seed (with --sim).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Configuration directory (default: $STAIR_CONFIG_DIR, else the nearest config/).
    #[arg(long)]
    config: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let exe = supervisor_executable().context(
        "the supervisor executable was found neither beside stairctl nor on PATH \
         (build it with `cargo build --release -p supervisor`, or set STAIR_SUPERVISOR)",
    )?;
    let mut cmd = Command::new(&exe);
    if let Some(dir) = &args.config {
        cmd.arg("--config").arg(dir);
    }
    if args.sim {
        cmd.arg("--sim");
        let sim = super::climb::launch::sibling_executable("stairsim", "STAIR_SIMULATOR")
            .context("the stairsim executable was found neither beside stairctl nor on PATH")?;
        let mut world = Command::new(sim);
        world.arg("--seed").arg(args.seed.to_string());
        if let Some(dir) = &args.config {
            world.arg("--config").arg(dir);
        }
        // After the exec below the simulator is the supervisor's child; the supervisor reaps it
        // like any child that is not one of the set's.
        world.spawn().context("starting the simulator")?;
    }
    let err = cmd.exec();
    Err(err).with_context(|| format!("running {}", exe.display()))
}

fn supervisor_executable() -> Option<PathBuf> {
    super::climb::launch::sibling_executable("supervisor", SUPERVISOR_ENV)
}
