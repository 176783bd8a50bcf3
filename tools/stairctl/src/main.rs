//! `stairctl`: the one command-line tool for people operating the stair-climbing stack.
//!
//! Each subcommand lives in its own module under `cmd/` and is a thin layer over a library: the
//! numbers it prints come from the same code the processes run.

mod cmd;
mod exit;

use std::process::ExitCode;

#[derive(Debug, clap::Parser)]
#[command(
    name = "stairctl",
    version,
    about = "Operate, measure and test the stair-climbing stack"
)]
struct Cli {
    #[command(subcommand)]
    command: cmd::Command,
}

/// The CLI's definition, for what is generated from it (completions, man pages).
pub(crate) fn cli_command() -> clap::Command {
    <Cli as clap::CommandFactory>::command()
}

/// Counts allocations: the bench's stages run in this binary and report them like the set does.
#[global_allocator]
static ALLOC: stair_runtime::CountingAllocator = stair_runtime::CountingAllocator;

/// Exit codes: see [`exit`] and the README's table.
fn main() -> ExitCode {
    // The Foxglove server's refusals are only logged: `view` counts them from the log.
    stair_runtime::init_logging_with(cmd::view_server_events());
    let cli: Cli = stair_runtime::cli::parse();
    exit::report(cmd::run(cli.command))
}
