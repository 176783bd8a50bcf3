//! `stairctl up [--sim] [--config DIR]`: run the supervisor in the foreground until Ctrl-C.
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
    /// Run against the simulator: passed on as the supervisor's --sim (every process of the set
    /// gets STAIR_SIM=1).
    #[arg(long)]
    sim: bool,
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
    }
    let err = cmd.exec();
    Err(err).with_context(|| format!("running {}", exe.display()))
}

fn supervisor_executable() -> Option<PathBuf> {
    super::climb::launch::sibling_executable("supervisor", SUPERVISOR_ENV)
}
