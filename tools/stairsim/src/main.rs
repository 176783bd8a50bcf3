//! `stairsim [--config DIR] [--scenario PATH] [--seed S] [--max-time-s T] [--metrics FILE]
//! [--truth-csv FILE] [--core N] [--priority P] [--camera-output DEV]`: the simulated robot and staircase in real time, for the production process
//! set (see `stairsim::realtime`).
//!
//! Exit code: 0 the robot reached the top, 1 any other outcome (failed, timed out, interrupted),
//! 2 an error.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;
use stair_runtime::Runtime;
use stairsim::realtime::{self, RealtimeOptions};
use stairsim::{Outcome, Scenario};

/// Added to the scenario's `run.max_time_s` for the default bound: the process set starts, its
/// sensors come up (the LMS-200's bring-up at 9600 baud alone takes a few seconds) and the
/// estimator converges before the first command.
const STARTUP_ALLOWANCE_S: f64 = 30.0;

#[derive(Debug, Parser)]
#[command(
    name = "stairsim",
    version,
    about = "The simulated robot and staircase in real time, for the production process set"
)]
struct Args {
    /// Configuration directory (default: $STAIR_CONFIG_DIR or the nearest config/).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Scenario file (default: scenarios/paper_staircase.toml in the configuration directory).
    #[arg(long)]
    scenario: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Bound on the whole run, s (default: the scenario's run.max_time_s + 30 s of startup).
    #[arg(long)]
    max_time_s: Option<f64>,
    /// Write the metrics here (JSON).
    #[arg(long)]
    metrics: Option<PathBuf>,
    /// Write the truth series here (CSV).
    #[arg(long)]
    truth_csv: Option<PathBuf>,
    /// Pin the simulator (and its device threads) to this core.
    #[arg(long)]
    core: Option<usize>,
    /// Run it at this SCHED_FIFO priority (1-99; where the OS refuses, a warning and the normal
    /// scheduler). The simulator stands in for hardware, whose clocks no software delays, so it
    /// belongs above the set's priorities.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    priority: Option<u8>,
    /// Write the camera frames (640x480 GREY) to a V4L2 node instead of the sim/camera topic:
    /// the capture node acq-camera reads (the output node looping into it is found: the same
    /// node for v4l2loopback, the instance's output node for vivid) or an output node.
    #[arg(long)]
    camera_output: Option<PathBuf>,
    /// Put the gyro board and the drives on this kernel CAN interface (e.g. vcan0) instead of
    /// the shared-memory CAN bus; acq-can then needs `[can] backend = "socketcan"` on it.
    #[arg(long, value_name = "IF")]
    can: Option<String>,
}

fn run(args: &Args) -> anyhow::Result<Outcome> {
    // First, so the device threads started below inherit the core and the policy.
    if args.core.is_some() || args.priority.is_some() {
        let cores: Vec<usize> = args.core.into_iter().collect();
        stair_runtime::realtime::apply("stairsim", &cores, args.priority.unwrap_or(0), false);
    }
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let robot: RobotModel = dir.load("robot.toml")?;
    let scenario: Scenario = match &args.scenario {
        Some(path) => stair_config::load(path)?,
        None => dir.load("scenarios/paper_staircase.toml")?,
    };
    let max_time_s = args
        .max_time_s
        .unwrap_or(scenario.run.max_time_s + STARTUP_ALLOWANCE_S);
    anyhow::ensure!(
        max_time_s.is_finite() && max_time_s > 0.0,
        "--max-time-s must be positive, not {max_time_s}"
    );
    let rt = Runtime::from_config("stairsim", &dir)?;
    let opts = RealtimeOptions {
        seed: args.seed,
        max_time_s,
        camera_output: args.camera_output.clone(),
        can: args.can.clone(),
    };
    let result = realtime::run(&rt, &robot, &scenario, &opts)?;
    if let Some(path) = &args.metrics {
        result
            .metrics
            .write(path)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    if let Some(path) = &args.truth_csv {
        realtime::write_truth_csv(path, &result.series)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    eprintln!("{}", result.metrics.summary());
    Ok(result.metrics.report.outcome)
}

fn main() -> ExitCode {
    stair_runtime::init_logging();
    let args: Args = stair_runtime::cli::parse();
    // Exit codes as every binary's (stair_runtime::cli): 1 the climb did not reach the top.
    match run(&args) {
        Ok(Outcome::ReachedTop) => ExitCode::SUCCESS,
        Ok(_) => ExitCode::from(stair_runtime::cli::NOT_COMPLETED_EXIT),
        Err(e) => {
            eprintln!("stairsim: {e:#}");
            ExitCode::from(stair_runtime::cli::exit_code(&e))
        }
    }
}
