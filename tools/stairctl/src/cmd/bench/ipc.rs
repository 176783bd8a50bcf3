//! `stairctl bench ipc`: the one-way latency of a hop between two processes, through bare iceoryx2
//! and through the project's runtime, alternated in rounds so machine drift hits both alike.
//!
//! The hop measured is the same in both: the publisher stamps the time right before `send`, then
//! notifies; the subscriber process sleeps in a WaitSet, wakes, receives, and subtracts the stamp
//! from CLOCK_MONOTONIC. Writing the payload is not part of the hop.

use std::io::Read;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use iceoryx2::prelude::*;
use shm_types::topics::bench;
use shm_types::{BenchSmall, CameraFrame, Message, Topic};
use stair_config::ConfigDir;
use stair_config::ipc::IpcConfig;
use stair_runtime::telemetry::histogram_from_hex;
use stair_runtime::{LatencySummary, Publisher, Runtime, RuntimeOptions, Stamp, clock, realtime};

use super::peer::Path;
use super::report::{IpcReport, PayloadResult, Setup};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Samples per payload and path.
    #[arg(long, default_value_t = 5000)]
    count: usize,
    /// Time between samples, microseconds.
    #[arg(long, default_value_t = 1000)]
    interval_us: u64,
    /// Alternations between bare and runtime.
    #[arg(long, default_value_t = 20)]
    rounds: usize,
    /// Core of the publishing process (this one).
    #[arg(long, default_value_t = 0)]
    pub_core: usize,
    /// Core of the two receiving processes.
    #[arg(long, default_value_t = 1)]
    sub_core: usize,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Configuration directory (default: $STAIR_CONFIG_DIR, else the nearest config/).
    #[arg(long)]
    config: Option<PathBuf>,
}

type BarePublisher<T> = iceoryx2::port::publisher::Publisher<ipc::Service, T, u64>;
type BareNotifier = iceoryx2::port::notifier::Notifier<ipc::Service>;
type BareData<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, u64>;
type BareEvent = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// The services of a bare topic: iceoryx2 with a u64 send time as user header, the topic's sizes.
pub(super) fn bare_services<T: Message>(
    node: &Node<ipc::Service>,
    topic: &Topic<T>,
) -> anyhow::Result<(BareData<T>, BareEvent)> {
    let name: ServiceName = topic.name.try_into().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let q = topic.qos;
    let data = node
        .service_builder(&name)
        .publish_subscribe::<T>()
        .user_header::<u64>()
        .max_publishers(q.max_publishers)
        .max_subscribers(q.max_subscribers)
        .max_nodes(q.max_nodes)
        .subscriber_max_buffer_size(q.subscriber_buffer.max(q.recorder_buffer))
        .history_size(q.history)
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("{}: {e:?}", topic.name))?;
    let event = node
        .service_builder(&name)
        .event()
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("{}: {e:?}", topic.name))?;
    Ok((data, event))
}

pub(super) struct BareSender<T: Message> {
    data: BareData<T>,
    publisher: BarePublisher<T>,
    notifier: BareNotifier,
    _event: BareEvent,
}

impl<T: Message> BareSender<T> {
    pub(super) fn new(node: &Node<ipc::Service>, topic: &Topic<T>) -> anyhow::Result<Self> {
        let (data, event) = bare_services(node, topic)?;
        let publisher = data
            .publisher_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        Ok(Self {
            data,
            publisher,
            notifier,
            _event: event,
        })
    }

    pub(super) fn subscribers(&self) -> usize {
        self.data.dynamic_config().number_of_subscribers()
    }

    /// Fill the payload with `fill`, stamp, send, notify.
    pub(super) fn send(&self, fill: u8) -> anyhow::Result<()> {
        let mut sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        // SAFETY: every byte of the payload is written; the types are plain numbers, valid for any
        // byte pattern (the `Message` contract covers zero; a uniform fill is as valid).
        let mut sample = unsafe {
            core::ptr::write_bytes(
                sample.payload_mut().as_mut_ptr().cast::<u8>(),
                fill,
                size_of::<T>(),
            );
            sample.assume_init()
        };
        *sample.user_header_mut() = clock::monotonic_ns();
        sample.send().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        self.notifier.notify().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        Ok(())
    }
}

pub(super) struct Peer {
    child: Child,
    path: Path,
}

impl Peer {
    /// The receiving process, pinned to `core`; `spin`: a bare peer that polls instead of sleeping.
    pub(super) fn spawn(
        path: Path,
        core: usize,
        prefix: &str,
        config: &ConfigDir,
        spin: bool,
    ) -> anyhow::Result<Self> {
        let exe = std::env::current_exe()?;
        let path_arg = match path {
            Path::Bare => "bare",
            Path::Runtime => "runtime",
        };
        let child = Command::new(exe)
            .args(["bench", "ipc-peer", "--path", path_arg, "--prefix", prefix])
            .args(["--core", &core.to_string()])
            .args(spin.then_some("--spin"))
            .arg("--config")
            .arg(config.root())
            .stdout(Stdio::piped())
            .spawn()
            .context("starting the bench peer")?;
        Ok(Self { child, path })
    }

    /// SIGTERM, then the two histograms the peer printed.
    pub(super) fn finish(
        mut self,
    ) -> anyhow::Result<(hdrhistogram::Histogram<u64>, hdrhistogram::Histogram<u64>)> {
        // SAFETY: kill with a child's pid and a valid signal number.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let mut out = String::new();
        self.child
            .stdout
            .take()
            .expect("piped")
            .read_to_string(&mut out)?;
        let status = self.child.wait()?;
        if !status.success() {
            bail!("the {:?} peer failed: {status}", self.path);
        }
        let v: serde_json::Value = serde_json::from_str(out.trim()).context("peer output")?;
        let h = |k: &str| {
            v[k].as_str()
                .and_then(histogram_from_hex)
                .with_context(|| format!("peer histogram {k}"))
        };
        Ok((h("small")?, h("frame")?))
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.rounds > 0 && args.count >= args.rounds,
        "--count must be at least --rounds"
    );
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let mut ipc: IpcConfig = dir.load("ipc.toml")?;
    // A namespace of its own: the bench never meets a running set.
    ipc.prefix = format!("bench{}_", std::process::id());

    let bare_peer = Peer::spawn(Path::Bare, args.sub_core, &ipc.prefix, &dir, false)?;
    let runtime_peer = Peer::spawn(Path::Runtime, args.sub_core, &ipc.prefix, &dir, false)?;
    realtime::apply("bench-publisher", &[args.pub_core], 0, false);

    let config = stair_runtime::iceoryx::iceoryx2_config(&ipc)?;
    let node = NodeBuilder::new()
        .name(&"bench-bare-pub".try_into()?)
        .config(&config)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let bare_small = BareSender::new(&node, &bench::SMALL_BARE)?;
    let bare_frame = BareSender::new(&node, &bench::FRAME_BARE)?;
    let rt = Runtime::start("bench-runtime-pub", &ipc, RuntimeOptions::default())?;
    let rt_small = rt.publisher(&bench::SMALL)?;
    let rt_frame = rt.publisher(&bench::FRAME)?;

    let deadline = Instant::now() + Duration::from_secs(10);
    while bare_small.subscribers() == 0
        || bare_frame.subscribers() == 0
        || rt_small.connected_subscribers() == 0
        || rt_frame.connected_subscribers() == 0
    {
        anyhow::ensure!(
            Instant::now() < deadline,
            "the bench peers did not connect within 10 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }

    let per_round = args.count / args.rounds;
    let interval = Duration::from_micros(args.interval_us);
    let mut pacer = Pacer::new(interval);
    for round in 0..args.rounds {
        let fill = round as u8;
        pacer.repeat(per_round, || bare_small.send(fill))?;
        pacer.repeat(per_round, || send_small(&rt, &rt_small, round))?;
        pacer.repeat(per_round, || bare_frame.send(fill))?;
        pacer.repeat(per_round, || send_frame(&rt, &rt_frame, fill))?;
    }
    std::thread::sleep(Duration::from_millis(100));
    let (bare_s, bare_f) = bare_peer.finish()?;
    let (rt_s, rt_f) = runtime_peer.finish()?;
    drop((bare_small, bare_frame, rt_small, rt_frame, rt, node));
    stair_runtime::iceoryx::remove_prefix_leftovers(&ipc.prefix)?;

    let report = IpcReport {
        small: PayloadResult::new(
            size_of::<BenchSmall>(),
            LatencySummary::of(&bare_s),
            LatencySummary::of(&rt_s),
        ),
        frame: PayloadResult::new(
            size_of::<CameraFrame>(),
            LatencySummary::of(&bare_f),
            LatencySummary::of(&rt_f),
        ),
        setup: Setup {
            publisher_core: Some(args.pub_core),
            subscriber_core: Some(args.sub_core),
            interval_us: args.interval_us,
            rounds: args.rounds,
            cores_online: cores_online(),
        },
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        report.print_table();
    }
    Ok(())
}

/// Cores the machine has online (not the affinity mask, which this process narrowed to one core).
fn cores_online() -> usize {
    // SAFETY: sysconf only reads a system value.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(1)
}

fn send_small(rt: &Runtime, p: &Publisher<BenchSmall>, round: usize) -> anyhow::Result<()> {
    let v = BenchSmall {
        seq: round as u64,
        data: [round as u64; 7],
    };
    p.send(Stamp::sensor(clock::monotonic_ns()), &v)?;
    heartbeat_if_due(rt)
}

fn send_frame(rt: &Runtime, p: &Publisher<CameraFrame>, fill: u8) -> anyhow::Result<()> {
    let mut frame = p.loan()?;
    frame.pixels.fill(fill);
    p.publish(frame, Stamp::sensor(clock::monotonic_ns()))?;
    heartbeat_if_due(rt)
}

/// The runtime path runs with its heartbeat on, at the configured period.
fn heartbeat_if_due(rt: &Runtime) -> anyhow::Result<()> {
    thread_local!(static LAST: core::cell::Cell<u64> = const { core::cell::Cell::new(0) });
    let now = clock::monotonic_ns();
    let period = rt.options().heartbeat_period.as_nanos() as u64;
    if now.saturating_sub(LAST.get()) >= period {
        LAST.set(now);
        rt.publish_heartbeat()?;
    }
    Ok(())
}

/// Sends at a fixed rate, sleeping between sends.
pub(super) struct Pacer {
    interval: Duration,
    next: Instant,
}

impl Pacer {
    pub(super) fn new(interval: Duration) -> Self {
        Self {
            interval,
            next: Instant::now(),
        }
    }

    pub(super) fn repeat(
        &mut self,
        n: usize,
        mut f: impl FnMut() -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        for _ in 0..n {
            let now = Instant::now();
            if self.next > now {
                std::thread::sleep(self.next - now);
            }
            f()?;
            self.next = Instant::now().max(self.next) + self.interval;
        }
        Ok(())
    }
}
