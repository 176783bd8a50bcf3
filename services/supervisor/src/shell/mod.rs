//! The supervisor's shell: configuration, iceoryx2, child processes and the run loop around the
//! pure [`Supervisor`](crate::Supervisor).
//!
//! Stopping: SIGINT or SIGTERM stops the set in order (permit revoked, managed processes
//! deactivated, SIGTERM last-to-first, SIGKILL after `stop_timeout_ms`). SIGKILL of the supervisor,
//! or its crash, leaves the set running; the next supervisor adopts it.

mod ipc;
pub mod procs;
mod step;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use shm_types::ProcessState;
use stair_config::ConfigDir;
use stair_config::ipc::IpcConfig;
use stair_config::processes::ProcessSet;
use stair_runtime::{Flow, Runtime, RuntimeOptions, Wake, clock};
use tracing::info;

pub use step::{ChildEnv, Shell, restart_counter};

/// The supervisor's node and heartbeat name.
pub const NAME: &str = "supervisor";

/// Set to 1 for every process when the set runs against the simulator (`--sim`).
pub const SIM_ENV: &str = "STAIR_SIM";

/// Command line of the `supervisor` binary.
#[derive(Debug, clap::Parser)]
#[command(
    name = "supervisor",
    version,
    about = "Start and watch the stair-climbing process set"
)]
pub struct Args {
    /// Configuration directory [default: $STAIR_CONFIG_DIR, else the nearest config/ above the
    /// current directory, else /etc/stair]; every child is started with `--config` and this
    /// directory.
    #[arg(long, value_name = "DIR")]
    pub config: Option<PathBuf>,
    /// The set runs against the simulator: every process gets STAIR_SIM=1 (also set by
    /// STAIR_SIM=1 in the supervisor's own environment).
    #[arg(long)]
    pub sim: bool,
}

/// Entry point of the `supervisor` binary.
pub fn main() -> ExitCode {
    stair_runtime::init_logging();
    let args: Args = stair_runtime::cli::parse();
    stair_runtime::cli::report(NAME, run(args))
}

/// Supervise the set until SIGINT/SIGTERM, then stop it.
pub fn run(args: Args) -> anyhow::Result<()> {
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let ipc_cfg = IpcConfig::load(&dir)?;
    let set: ProcessSet = dir.load("processes.toml")?;
    let sim = args.sim || std::env::var(SIM_ENV).is_ok_and(|v| v == "1");
    let iox = stair_runtime::iceoryx::iceoryx2_config(&ipc_cfg)?;
    let prefix = ipc_cfg.prefix.clone();

    let (nodes, _) = ipc::scan_nodes(&iox);
    if let Some(other) = nodes
        .iter()
        .find(|n| n.alive && n.name == NAME && n.pid != std::process::id() && procs::is_alive(n.pid))
    {
        anyhow::bail!(
            "another supervisor (pid {}) runs in namespace {prefix:?}; not starting a second one",
            other.pid
        );
    }

    let options = RuntimeOptions {
        cores: set.supervisor.cores.clone(),
        ..RuntimeOptions::for_process(&set, NAME)
    };
    let rt = Runtime::start(NAME, &ipc_cfg, options)?;
    let _services = ipc::create_services(&rt).context("creating the set's services")?;
    let ports = ipc::Ports::open(&rt)?;
    let config_dir = std::fs::canonicalize(dir.root()).unwrap_or_else(|_| dir.root().to_path_buf());
    let env = ChildEnv {
        prefix: prefix.clone(),
        config_dir: config_dir.to_string_lossy().into_owned(),
        sim,
    };
    let mut shell = Shell::new(&set, env, iox, clock::monotonic_ns());
    shell.register_counters(&rt);
    shell.adopt_running();
    rt.set_state(ProcessState::ACTIVE);
    info!(
        namespace = prefix,
        processes = set.processes.len(),
        sim,
        config = %config_dir.display(),
        "supervising"
    );
    if sim {
        info!("simulation mode: every process gets {SIM_ENV}=1 (the simulator itself is not started yet)");
    }

    let tick = Duration::from_millis(set.supervisor.tick_period_ms);
    let mut notifier = crate::notify::Notifier::from_env();
    {
        // Every input's notification steps the supervisor (an operator's STOP is acted on at
        // once), and so does every tick. The runtime's loop carries on after a SIGSTOP/SIGCONT
        // (`stairctl fault stop`) and ends only on SIGINT/SIGTERM, which then stops the set below.
        let mut on_wake = |tick: bool| {
            shell.step(&rt, &ports, tick);
            // On the tick: the watchdog is fed by the loop itself, so a hung loop starves it.
            // Machine time: systemd's interval does not scale with a simulation's real-time factor.
            if tick {
                notifier.update(clock::machine_monotonic_ns(), &shell.core);
            }
        };
        on_wake(true);
        rt.run(
            &[&ports.heartbeats, &ports.responses, &ports.operator],
            &[tick],
            |wake| {
                on_wake(matches!(wake, Wake::Timer(_)));
                Ok(Flow::Continue)
            },
        )?;
    }
    notifier.stopping();
    info!("termination requested: stopping the set");
    shell.shutdown(&rt, &ports, Duration::from_millis(set.supervisor.stop_timeout_ms));
    info!("set stopped");
    Ok(())
}
