//! `stairctl`: the one command-line tool for people operating the stair-climbing stack.
//!
//! Each subcommand lives in its own module under `cmd/` and is a thin layer over a library: the
//! numbers it prints come from the same code the processes run.

mod cmd;

use clap::Parser;

#[derive(Debug, Parser)]
#[command(
    name = "stairctl",
    version,
    about = "Operate, measure and test the stair-climbing stack"
)]
struct Cli {
    #[command(subcommand)]
    command: cmd::Command,
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("STAIR_LOG").unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    cmd::run(cli.command)
}
