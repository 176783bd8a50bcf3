//! The subcommands. Each module owns its clap arguments and a `run` function; add a variant here
//! and a line in [`run`] to register one.

use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check that the configuration directory loads and validates.
    CheckConfig(check_config::Args),
    /// Benchmarks that measure the project's code beside a peer implementation in the same run.
    #[command(subcommand)]
    Bench(bench::BenchTarget),
    /// Every process of the running set: state, cores, heartbeat age, rates, counters.
    Status(status::Args),
    /// Latency histograms of the running set, merged from the live snapshots.
    Latency(latency::Args),
    /// Run the supervisor (and through it the whole set) in the foreground until Ctrl-C.
    Up(up::Args),
    /// An operator command to a robot through its ground-station link: stop, or climb.
    Operator(remote::CommandArgs),
    /// Inject a process fault into the running set: kill, stop or continue one process.
    Fault(fault::Args),
    /// Bring up a serial device (LMS-200, TCM2) as the driver does; print samples and counters.
    Probe(probe::Args),
    /// Replay recorded sensor logs through the perception and estimation libraries.
    #[command(subcommand)]
    Replay(replay::ReplayTarget),
    /// Seeded simulated climbs of the calibrated staircase, scored as the paper's Table 1.
    Eval(eval::Args),
    /// The main job: the simulator and the whole process set climb the staircase; metrics,
    /// latency, plots, recording.
    Climb(climb::Args),
    /// Run a timed plan of process kills and stops and simulator faults against the running set.
    Chaos(chaos::Args),
    /// Record every topic of the running set into an MCAP file (Foxglove Studio) until Ctrl-C.
    Record(record::Args),
    /// Serve the running set live to Foxglove (WebSocket): scan, camera, attitude, staircase,
    /// estimates, commands, heartbeats, logs, latency.
    View(view::Args),
    /// PNG plots of a climb's run directory: heading, centring, latency.
    Plot(plot::Args),
    /// Shell completions (bash, zsh, fish) and man pages, from this CLI's own definition.
    Completions(completions::Args),
}

pub use view::server_events as view_server_events;

pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::CheckConfig(a) => check_config::run(a),
        Command::Bench(t) => bench::run(t),
        Command::Status(a) => status::run(a),
        Command::Latency(a) => latency::run(a),
        Command::Up(a) => up::run(a),
        Command::Operator(a) => remote::run_command(a),
        Command::Fault(a) => fault::run(a),
        Command::Probe(a) => probe::run(a),
        Command::Replay(t) => replay::run(t),
        Command::Eval(a) => eval::run(a),
        Command::Climb(a) => climb::run(a),
        Command::Chaos(a) => chaos::run(a),
        Command::Record(a) => record::run(a),
        Command::View(a) => view::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Completions(a) => completions::run(a),
    }
}

mod bench;
mod chaos;
mod check_config;
mod climb;
mod completions;
mod eval;
mod fault;
mod foxglove;
mod latency;
mod observe;
mod plot;
mod probe;
mod record;
mod remote;
mod replay;
mod status;
mod up;
mod view;
