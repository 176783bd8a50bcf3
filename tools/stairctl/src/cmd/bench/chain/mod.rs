//! `stairctl bench chain`: the hot chain (gyro frame -> CAN owner -> estimator -> controller ->
//! actuator gate) as four processes on the project's runtime, at the gyro's rate, once per wait
//! strategy; beside it, in the same run, bare iceoryx2 with the same strategy and Cyclone DDS's
//! `ddsperf` one-way where it is installed.
//!
//! Layout: the source (the gyro board's stand-in) on `--source-core`, the three hot stages on
//! `--hot-core`, all at one priority (a spinning stage yields its core only to stages of its own
//! priority): SCHED_FIFO 80 where the OS grants it, SCHED_OTHER when they spin. Each strategy is
//! measured after a warm-up: its histograms are the difference of two snapshots, its CPU the
//! difference of two heartbeats.

mod dds;
pub mod stage;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use serde::Serialize;
use shm_types::topics::{self, bench};
use shm_types::{Heartbeat, LatencySnapshot};
use stair_config::ConfigDir;
use stair_config::ipc::IpcConfig;
use stair_config::processes::WaitStrategy;
use stair_runtime::{LatencySummary, Runtime, realtime};

use self::stage::Stage;
use super::ipc::{BareSender, Pacer, Peer};
use super::peer::Path;
use crate::cmd::latency::{LatencyBook, Latest, Percentiles};

const STRATEGIES: [WaitStrategy; 3] = [
    WaitStrategy::Block,
    WaitStrategy::SpinThenBlock,
    WaitStrategy::Spin,
];
/// The source's SCHED_FIFO priority, above the hot stages' (the gyro board is hardware).
const SOURCE_PRIORITY: u8 = 85;
/// The hot stages' SCHED_FIFO priority when they sleep between samples.
const DEFAULT_HOT_PRIORITY: u8 = 80;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Loops measured per strategy (after a warm-up of a fifth as many).
    #[arg(long, default_value_t = 5000)]
    count: u64,
    /// The source's rate, Hz (the robot's gyro board: 200; the bench: 1000).
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// Only these strategies (default: all three).
    #[arg(long, value_parser = stage::parse_wait)]
    strategy: Vec<WaitStrategy>,
    /// The spin window of `spin_then_block`, us.
    #[arg(long, default_value_t = 150)]
    spin_window_us: u64,
    #[arg(long, default_value_t = 1)]
    hot_core: usize,
    /// The hot stages' one SCHED_FIFO priority, 0 for SCHED_OTHER. Default: 80 for `block` and
    /// `spin_then_block`, 0 for `spin`: a core of SCHED_FIFO spinners is taken from them for up to
    /// 50 ms of every second (the kernel's fair server, `sched_rt_runtime_us`) whenever an
    /// ordinary task waits on it, and the gyro's frames pile up meanwhile.
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..85))]
    hot_priority: Option<u8>,
    #[arg(long, default_value_t = 0)]
    source_core: usize,
    /// Leave out bare iceoryx2 and DDS.
    #[arg(long)]
    no_peers: bool,
    /// Measure each strategy twice, the second time with `stairctl view` serving the chain's
    /// namespace (pinned to the source core) and a Python Foxglove client subscribed to every
    /// channel: what a live view costs the hot chain.
    #[arg(long)]
    with_view: bool,
    /// With `--with-view`: rounds per strategy, each a chain without the view and one with it,
    /// alternated so the machine's drift hits both alike; the medians are compared.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=20))]
    view_rounds: u32,
    /// With `--with-view`: the view serves no client, so what is measured is its subscribers and
    /// its drain alone.
    #[arg(long)]
    view_idle: bool,
    /// Print one JSON object instead of the tables.
    #[arg(long)]
    json: bool,
    #[arg(long)]
    config: Option<PathBuf>,
}

/// One strategy's chain.
#[derive(Debug, Serialize)]
pub struct ChainResult {
    /// Sensor receipt at the CAN owner to the CAN write at its gate.
    #[serde(rename = "loop")]
    pub loop_: Percentiles,
    /// Publish to receive, per hop (`"<topic> -> <stage>"`).
    pub hops: BTreeMap<String, Percentiles>,
    /// Publish to the receiving stage's wake-up (or poll), per hop.
    pub wake: BTreeMap<String, Percentiles>,
    /// What each publish cost its publisher (send and notify).
    pub notify: BTreeMap<String, Percentiles>,
    /// CPU of the three hot stages together, % of one core.
    pub cpu_percent: f64,
    pub cpu_percent_by_stage: BTreeMap<String, f64>,
    /// Allocations while handling data in the hot stages during the measurement (must be 0);
    /// `None` if a stage did not count them.
    pub hot_path_allocations: Option<u64>,
    /// Page faults of the hot stages during the measurement.
    pub page_faults: u64,
    /// Moves each hot stage made in its core's round since it started (the runtime's
    /// `turn_moves`: a spinner two turns behind its input sleeps once to be queued again).
    pub turn_moves: BTreeMap<String, u64>,
}

#[derive(Debug, Serialize)]
pub struct Peers {
    /// One hop of bare iceoryx2 (publish, notify, receive) by strategy; `spin_then_block` is
    /// measured as `block`: a bare hop has no chain whose answer a window could catch.
    pub iceoryx2_bare: BTreeMap<String, Percentiles>,
    /// Cyclone DDS one-way (`ddsperf` round trip / 2, 12 B), when installed.
    pub dds: Option<Percentiles>,
    /// Why `dds` is missing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dds_absent: Option<String>,
}

/// One round of `--with-view`: the loop without the view, then with it.
#[derive(Debug, Serialize)]
pub struct ViewRound {
    pub without: Percentiles,
    pub with: Percentiles,
}

/// One strategy's loop without and with a live view attached (`--with-view`): medians over the
/// rounds of each condition's p50 and p99, and their ratios (with / without).
#[derive(Debug, Serialize)]
pub struct ViewCost {
    pub rounds: Vec<ViewRound>,
    pub without_p50_us: f64,
    pub with_p50_us: f64,
    pub without_p99_us: f64,
    pub with_p99_us: f64,
    pub p50_ratio: f64,
    pub p99_ratio: f64,
}

impl ViewCost {
    fn of(rounds: Vec<ViewRound>) -> Self {
        let median = |f: &dyn Fn(&ViewRound) -> f64| {
            let mut v: Vec<f64> = rounds.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (without_p50_us, with_p50_us) = (median(&|r| r.without.p50_us), median(&|r| r.with.p50_us));
        let (without_p99_us, with_p99_us) = (median(&|r| r.without.p99_us), median(&|r| r.with.p99_us));
        Self {
            p50_ratio: with_p50_us / without_p50_us,
            p99_ratio: with_p99_us / without_p99_us,
            without_p50_us,
            with_p50_us,
            without_p99_us,
            with_p99_us,
            rounds,
        }
    }
}

#[derive(Debug, Serialize)]
pub struct Report {
    #[serde(flatten)]
    pub strategies: BTreeMap<String, ChainResult>,
    pub peers: Peers,
    /// By strategy, with `--with-view`.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub view: BTreeMap<String, ViewCost>,
    pub setup: serde_json::Value,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let strategies = if args.strategy.is_empty() {
        STRATEGIES.to_vec()
    } else {
        args.strategy.clone()
    };
    let mut report = Report {
        strategies: BTreeMap::new(),
        peers: Peers {
            iceoryx2_bare: BTreeMap::new(),
            dds: None,
            dds_absent: None,
        },
        view: BTreeMap::new(),
        setup: serde_json::json!({
            "rate_hz": args.rate_hz,
            "count": args.count,
            "hot_core": args.hot_core,
            "source_core": args.source_core,
            "hot_priority": args.hot_priority.map_or("by strategy: 80, spin 0".into(), serde_json::Value::from),
            "spin_window_us": args.spin_window_us,
            "cores_online": std::thread::available_parallelism().map_or(0, |n| n.get()),
        }),
    };
    for (k, s) in strategies.iter().enumerate() {
        if !args.json {
            eprintln!("chain: {} ...", s.name());
        }
        let r = run_chain(&dir, &args, *s, k, false)?;
        if args.with_view {
            let mut rounds = Vec::new();
            for round in 0..args.view_rounds as usize {
                if !args.json {
                    eprintln!(
                        "chain: {}, round {} without and with a live view ...",
                        s.name(),
                        round + 1
                    );
                }
                // A prefix of its own for every chain of the run.
                let id = STRATEGIES.len() * (1 + 2 * round) + 2 * k;
                rounds.push(ViewRound {
                    without: run_chain(&dir, &args, *s, id, false)?.loop_,
                    with: run_chain(&dir, &args, *s, id + 1, true)?.loop_,
                });
            }
            report.view.insert(s.name().to_string(), ViewCost::of(rounds));
        }
        report.strategies.insert(s.name().to_string(), r);
    }
    if !args.no_peers {
        for s in &strategies {
            if !args.json {
                eprintln!("bare iceoryx2: {} ...", s.name());
            }
            let p = run_bare(&dir, &args, *s)?;
            report.peers.iceoryx2_bare.insert(s.name().to_string(), p);
        }
        match dds::one_way(&args) {
            Ok(p) => report.peers.dds = Some(p),
            Err(why) => report.peers.dds_absent = Some(why),
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report);
    }
    Ok(())
}

/// The children of one measurement: terminated (SIGTERM, then reaped) however it ends.
struct Children(Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in &self.0 {
            // SAFETY: kill with a child's pid and a valid signal.
            unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
        }
        let deadline = Instant::now() + Duration::from_secs(3);
        for c in &mut self.0 {
            while c.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(5));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn spawn_stage(
    dir: &ConfigDir,
    args: &Args,
    prefix: &str,
    stage: Stage,
    wait: WaitStrategy,
) -> anyhow::Result<Child> {
    let (core, priority, wait, window) = match stage {
        Stage::Source => (args.source_core, SOURCE_PRIORITY, WaitStrategy::Block, 0),
        _ => {
            let window = if wait == WaitStrategy::SpinThenBlock {
                args.spin_window_us
            } else {
                0
            };
            (args.hot_core, hot_priority(args, wait), wait, window)
        }
    };
    let stage_arg = match stage {
        Stage::Source => "source",
        Stage::Acq => "acq",
        Stage::Estimator => "estimator",
        Stage::Controller => "controller",
    };
    Command::new(std::env::current_exe()?)
        .args(["bench", "chain-stage", "--stage", stage_arg, "--prefix", prefix])
        .args(["--wait", wait.name(), "--spin-window-us", &window.to_string()])
        .args(["--core", &core.to_string(), "--priority", &priority.to_string()])
        .args(["--rate-hz", &args.rate_hz.to_string()])
        .arg("--config")
        .arg(dir.root())
        .stdout(Stdio::null())
        .spawn()
        .with_context(|| format!("starting bench stage {stage_arg}"))
}

/// The hot stages' priority for `wait`: `--hot-priority`, else SCHED_FIFO 80 for the strategies
/// that sleep and SCHED_OTHER for `spin`.
fn hot_priority(args: &Args, wait: WaitStrategy) -> u8 {
    args.hot_priority.unwrap_or(match wait {
        WaitStrategy::Spin => 0,
        WaitStrategy::Block | WaitStrategy::SpinThenBlock => DEFAULT_HOT_PRIORITY,
    })
}

/// What the observer has seen of the chain so far.
#[derive(Default)]
struct Seen {
    book: LatencyBook,
    heartbeats: BTreeMap<String, Heartbeat>,
}

impl Seen {
    fn loops(&self) -> u64 {
        self.latest()
            .iter()
            .find(|((_, kind, _), _)| *kind == "loop")
            .map_or(0, |(_, h)| h.len())
    }

    fn latest(&self) -> Latest {
        self.book.merged()
    }
}

/// `stairctl view` in the chain's namespace, on the source core, and a client that takes every
/// channel it serves; both are the caller's children from then on.
fn spawn_view(dir: &ConfigDir, args: &Args, prefix: &str, children: &mut Children) -> anyhow::Result<()> {
    use std::io::BufRead as _;
    let mut view = Command::new(std::env::current_exe()?)
        .args([
            "view",
            "--bind",
            "127.0.0.1:0",
            "--core",
            &args.source_core.to_string(),
        ])
        .arg("--config")
        .arg(dir.root())
        .env(stair_config::ipc::PREFIX_ENV, prefix)
        .stdout(Stdio::piped())
        .spawn()
        .context("starting stairctl view")?;
    let mut out = std::io::BufReader::new(view.stdout.take().context("the view's stdout")?);
    children.0.push(view);
    let mut line = String::new();
    out.read_line(&mut line)?;
    let url = line
        .split_whitespace()
        .nth(1)
        .filter(|u| u.starts_with("ws://"))
        .with_context(|| format!("the view did not say where it serves: {line:?}"))?
        .to_string();
    std::thread::spawn(move || for _ in out.lines() {});
    if args.view_idle {
        return Ok(());
    }
    let client = dir.root().join("../tests/peers/foxglove_client.py");
    let client = Command::new("python3")
        .arg(&client)
        .arg(&url)
        .args([
            "--all",
            "--quiet",
            "--count",
            "1000000000",
            "--timeout-s",
            "100000",
        ])
        .args(["--core", &args.source_core.to_string()])
        .stdout(Stdio::null())
        .spawn()
        .with_context(|| {
            format!(
                "starting {} (bash tests/peers/setup.sh installs its modules)",
                client.display()
            )
        })?;
    children.0.push(client);
    Ok(())
}

fn run_chain(
    dir: &ConfigDir,
    args: &Args,
    wait: WaitStrategy,
    k: usize,
    with_view: bool,
) -> anyhow::Result<ChainResult> {
    let mut ipc: IpcConfig = dir.load("ipc.toml")?;
    ipc.prefix = format!("bch{}s{k}_", std::process::id());
    let mut children = Children(Vec::new());
    for stage in [Stage::Acq, Stage::Estimator, Stage::Controller, Stage::Source] {
        children.0.push(spawn_stage(dir, args, &ipc.prefix, stage, wait)?);
    }
    // The view joins once the chain runs (after its warm-up), as an operator's would: started in
    // the same instant as the stages, its opening of every topic races theirs (see the runtime's
    // `retry_open`).
    let mut view = Children(Vec::new());
    let observer = Runtime::observer("bench-chain-observer", &ipc)?;
    let latency = observer.subscriber(&topics::LATENCY, None)?;
    let heartbeats = observer.subscriber(&topics::HEARTBEAT, None)?;
    let mut seen = Seen::default();
    let mut drain = |seen: &mut Seen| -> anyhow::Result<()> {
        while let Some(s) = latency.receive()? {
            let snap: LatencySnapshot = *s;
            seen.book.add(&snap);
        }
        while let Some(h) = heartbeats.receive()? {
            seen.heartbeats.insert(h.process.as_str().to_string(), *h);
        }
        Ok(())
    };
    let warm_up = (args.count / 5).max(50);
    let patience = Duration::from_secs_f64(10.0 + 3.0 * (warm_up + args.count) as f64 / args.rate_hz);
    let started = Instant::now();
    let mut wait_for =
        |seen: &mut Seen, drain: &mut dyn FnMut(&mut Seen) -> anyhow::Result<()>, loops: u64| {
            while seen.loops() < loops {
                anyhow::ensure!(
                    started.elapsed() < patience,
                    "the {} chain measured {} of {loops} loops in {:.0} s",
                    wait.name(),
                    seen.loops(),
                    patience.as_secs_f64()
                );
                for c in &mut children.0 {
                    if let Some(status) = c.try_wait()? {
                        anyhow::bail!("a bench stage exited: {status}");
                    }
                }
                std::thread::sleep(Duration::from_millis(50));
                drain(seen)?;
            }
            Ok(())
        };
    wait_for(&mut seen, &mut drain, warm_up)?;
    let mut warmed = warm_up;
    if with_view {
        spawn_view(dir, args, &ipc.prefix, &mut view)?;
        warmed += warm_up;
        wait_for(&mut seen, &mut drain, warmed)?;
    }
    let (before, hb_before, t0) = (seen.latest(), seen.heartbeats.clone(), Instant::now());
    wait_for(&mut seen, &mut drain, warmed + args.count)?;
    // The newest snapshots and heartbeats lag by up to a period: take them once more.
    std::thread::sleep(Duration::from_millis(300));
    drain(&mut seen)?;
    let (after, hb_after, wall) = (seen.latest(), seen.heartbeats.clone(), t0.elapsed());
    drop(view);
    drop(children);
    drop((latency, heartbeats, observer));
    stair_runtime::iceoryx::remove_prefix_leftovers(&ipc.prefix)?;
    Ok(chain_result(&before, &after, &hb_before, &hb_after, wall))
}

fn chain_result(
    before: &Latest,
    after: &Latest,
    hb_before: &BTreeMap<String, Heartbeat>,
    hb_after: &BTreeMap<String, Heartbeat>,
    wall: Duration,
) -> ChainResult {
    let window = |key: &(String, &'static str, String), h: &Histogram<u64>| -> Percentiles {
        let mut h = h.clone();
        if let Some(b) = before.get(key) {
            let _ = h.subtract(b);
        }
        LatencySummary::of(&h).into()
    };
    let hot = |process: &str| process != Stage::Source.name();
    let mut r = ChainResult {
        loop_: Percentiles::from(LatencySummary::of(&stair_runtime::telemetry::new_histogram())),
        hops: BTreeMap::new(),
        wake: BTreeMap::new(),
        notify: BTreeMap::new(),
        cpu_percent: 0.0,
        cpu_percent_by_stage: BTreeMap::new(),
        hot_path_allocations: Some(0),
        page_faults: 0,
        turn_moves: BTreeMap::new(),
    };
    for (key, h) in after {
        let (process, kind, channel) = key;
        let chain_topic = [
            topics::CAN_BUS.name,
            topics::GYRO.name,
            topics::ATTITUDE.name,
            topics::TRACK_COMMAND.name,
        ]
        .contains(&channel.as_str());
        let p = window(key, h);
        match *kind {
            "loop" => r.loop_ = p,
            "hop" if chain_topic => {
                r.hops.insert(format!("{channel} -> {process}"), p);
            }
            "wake" if chain_topic => {
                r.wake.insert(format!("{channel} -> {process}"), p);
            }
            "notify" if chain_topic && hot(process) => {
                r.notify.insert(format!("{process}: {channel}"), p);
            }
            _ => {}
        }
    }
    for (process, a) in hb_after.iter().filter(|(p, _)| hot(p)) {
        let Some(b) = hb_before.get(process) else { continue };
        let cpu =
            a.resources.cpu_ns.saturating_sub(b.resources.cpu_ns) as f64 / wall.as_nanos() as f64 * 100.0;
        r.turn_moves.insert(process.clone(), a.counter("turn_moves"));
        r.cpu_percent += cpu;
        r.cpu_percent_by_stage.insert(process.clone(), cpu);
        let allocs = a
            .resources
            .hot_path_allocations
            .saturating_sub(b.resources.hot_path_allocations);
        r.hot_path_allocations = r
            .hot_path_allocations
            .filter(|_| a.resources.allocations_counted == 1)
            .map(|n| n + allocs);
        r.page_faults += (a.resources.page_faults_minor + a.resources.page_faults_major)
            .saturating_sub(b.resources.page_faults_minor + b.resources.page_faults_major);
    }
    r
}

/// One bare iceoryx2 hop, source core to hot core, at the chain's rate.
fn run_bare(dir: &ConfigDir, args: &Args, wait: WaitStrategy) -> anyhow::Result<Percentiles> {
    let mut ipc: IpcConfig = dir.load("ipc.toml")?;
    ipc.prefix = format!("bchb{}{}_", std::process::id(), wait.name().len());
    let peer = Peer::spawn(
        Path::Bare,
        args.hot_core,
        &ipc.prefix,
        dir,
        wait == WaitStrategy::Spin,
    )?;
    realtime::apply("bench-chain-bare-pub", &[args.source_core], 0, false);
    let config = stair_runtime::iceoryx::iceoryx2_config(&ipc)?;
    let node = NodeBuilder::new()
        .name(&"bench-chain-bare-pub".try_into()?)
        .config(&config)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let sender = BareSender::new(&node, &bench::SMALL_BARE)?;
    let deadline = Instant::now() + Duration::from_secs(10);
    while sender.subscribers() == 0 {
        anyhow::ensure!(
            Instant::now() < deadline,
            "the bare peer did not connect within 10 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    // Let the frame topic connect too, so the peer never waits on it.
    std::thread::sleep(Duration::from_millis(50));
    let mut pacer = Pacer::new(Duration::from_secs_f64(1.0 / args.rate_hz));
    pacer.repeat((args.count / 5).max(50) as usize + args.count as usize, || {
        sender.send(1)
    })?;
    std::thread::sleep(Duration::from_millis(50));
    let (small, _frame) = peer.finish()?;
    drop((sender, node));
    stair_runtime::iceoryx::remove_prefix_leftovers(&ipc.prefix)?;
    Ok(LatencySummary::of(&small).into())
}

fn print_report(r: &Report) {
    let row = |name: &str, p: &Percentiles| {
        println!(
            "  {name:44} {:>7} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
            p.count, p.p50_us, p.p99_us, p.p999_us, p.max_us
        );
    };
    for (name, c) in &r.strategies {
        println!(
            "{name}: cpu {:.1} % of a core (hot stages), {} hot-path allocations, {} page faults",
            c.cpu_percent,
            c.hot_path_allocations
                .map_or("uncounted".into(), |n| n.to_string()),
            c.page_faults
        );
        println!(
            "  {:44} {:>7} {:>9} {:>9} {:>9} {:>9}",
            "", "count", "p50 us", "p99 us", "p99.9 us", "max us"
        );
        row("loop", &c.loop_);
        for (hop, p) in &c.hops {
            row(hop, p);
        }
    }
    println!("peers");
    for (name, p) in &r.peers.iceoryx2_bare {
        row(&format!("iceoryx2 bare, one hop, {name}"), p);
    }
    match (&r.peers.dds, &r.peers.dds_absent) {
        (Some(p), _) => row("Cyclone DDS ddsperf, one-way", p),
        (None, Some(why)) => println!("  Cyclone DDS: {why}"),
        _ => {}
    }
    if !r.view.is_empty() {
        println!("the loop without and with a live view (stairctl view and a client taking every channel)");
    }
    for (name, v) in &r.view {
        for (i, round) in v.rounds.iter().enumerate() {
            row(&format!("{name}, round {}, without", i + 1), &round.without);
            row(&format!("{name}, round {}, with the view", i + 1), &round.with);
        }
        println!(
            "  {name}: median p50 {:.1} -> {:.1} us (x{:.2}), median p99 {:.1} -> {:.1} us (x{:.2})",
            v.without_p50_us, v.with_p50_us, v.p50_ratio, v.without_p99_us, v.with_p99_us, v.p99_ratio
        );
    }
}
