//! `stairctl view [--bind ADDR:PORT]`: the running set of this namespace, live in Foxglove.
//!
//! An observer like `record`, through the same taps and the same sink: every topic's own JSON on a
//! channel of its name, plus Foxglove's types derived from the samples (see [`super::foxglove`]). The official `foxglove`
//! crate serves them over its WebSocket server (`foxglove.sdk.v1`): open Foxglove, "Open
//! connection", `ws://ADDR:PORT`.
//!
//! The view is a separate process with its own subscribers: a slow or absent client costs the robot
//! nothing. The server keeps at most `--backlog` messages per client and drops the oldest beyond
//! that; the subscribers overwrite their oldest samples the same way (counted as lost).

mod server_counters;

pub use server_counters::{SERVER, layer as server_events};

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use iceoryx2_bb_posix::signal::SignalHandler;
use stair_runtime::clock::monotonic_ns;

use super::foxglove::{ClockOffset, FoxgloveSink, Pacing, ViewHealth, staircase};
use super::observe::observer;
use super::record::taps::Taps;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Address and port to serve on; port 0 takes a free one (printed). A robot serves on its
    /// own address, never on 0.0.0.0 unless the network is trusted: the protocol has no
    /// authentication.
    #[arg(long, default_value = "127.0.0.1:8765")]
    bind: String,
    /// Serve every Nth camera frame (30 Hz / 6 = 5 Hz, 1.5 MB/s of mono8 per client).
    #[arg(long, default_value_t = 6, value_parser = clap::value_parser!(u32).range(1..))]
    camera_every: u32,
    /// The body's transform, at most this often (Hz).
    #[arg(long, default_value_t = 30.0)]
    transform_hz: f64,
    /// Messages queued per client before the oldest are dropped.
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u32).range(16..=65536))]
    backlog: u32,
    /// The staircase drawn when the world is simulated (default: the simulator's default,
    /// scenarios/paper_staircase.toml of the configuration directory).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Pin the view to this core: on a robot, one the hot chain does not use.
    #[arg(long)]
    core: Option<usize>,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[arg(long)]
    duration_s: Option<f64>,
    #[arg(long)]
    config: Option<PathBuf>,
}

/// How often the topics are drained: well inside the smallest subscriber buffer at its rate.
const POLL_PERIOD: Duration = Duration::from_millis(10);

fn split_bind(bind: &str) -> anyhow::Result<(String, u16)> {
    let addr: std::net::SocketAddr = bind
        .parse()
        .with_context(|| format!("--bind {bind}: expected ADDR:PORT, for example 127.0.0.1:8765"))?;
    Ok((addr.ip().to_string(), addr.port()))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (host, port) = split_bind(&args.bind)?;
    let duration = match args.duration_s {
        Some(s) if !(s.is_finite() && s > 0.0) => anyhow::bail!("--duration-s must be positive, got {s}"),
        Some(s) => Some(Duration::from_secs_f64(s)),
        None => None,
    };
    anyhow::ensure!(
        args.transform_hz.is_finite() && args.transform_hz > 0.0,
        "--transform-hz must be positive, got {}",
        args.transform_hz
    );
    let stairs = staircase(args.config.as_deref(), args.scenario.as_deref())?;
    if let Some(core) = args.core {
        let report = stair_runtime::realtime::apply("view", &[core], 0, false);
        tracing::info!(?report, "view pinned");
    }
    let rt = observer(args.config.as_deref(), "view")?;

    let ctx = foxglove::Context::new();
    let clock = ClockOffset::now();
    let pacing = Pacing {
        transform_period_ns: (1e9 / args.transform_hz) as u64,
        summary_period_ns: 1_000_000_000,
    };
    let mut sink = FoxgloveSink::new(&ctx, clock, pacing, Some(stairs))?;
    let mut taps = Taps::new(&rt, &mut sink, args.camera_every)?;
    let server = foxglove::WebSocketServer::new()
        .name("stairctl view")
        .context(sink.context())
        .bind(host.clone(), port)
        .message_backlog_size(args.backlog as usize)
        .start_blocking()
        .with_context(|| format!("serving on {}", args.bind))?;
    // The line a script (and the tests) wait for; the port is the real one when --bind asked 0.
    println!("serving ws://{host}:{} (Ctrl-C to stop)", server.port());
    use std::io::Write as _;
    std::io::stdout().flush()?;
    for (topic, why) in &taps.not_tapped {
        eprintln!("not served: {topic}: {why}");
    }

    let start = Instant::now();
    while !SignalHandler::termination_requested() && duration.is_none_or(|d| start.elapsed() < d) {
        taps.poll(&mut sink)?;
        let health = ViewHealth {
            clients: server.client_count(),
            samples_lost: taps.lost(),
        };
        sink.tick(monotonic_ns(), health);
        std::thread::sleep(POLL_PERIOD);
    }
    server.stop().wait_blocking();
    println!("{:<28} {:>9} {:>9} {:>9}", "topic", "received", "encoded", "lost");
    for t in taps.stats().iter().filter(|t| t.received > 0) {
        println!("{:<28} {:>9} {:>9} {:>9}", t.topic, t.received, t.written, t.lost);
    }
    println!(
        "{} logs; {} transforms paced out; rejected {:?}; {} client messages refused; {} outbox-full reports",
        sink.counters.logs,
        sink.counters.transforms_skipped,
        sink.counters.rejected,
        server_counters::SERVER.refused(),
        server_counters::SERVER.outbox_full_reports()
    );
    Ok(())
}
