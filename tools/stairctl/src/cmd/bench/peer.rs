//! The receiving process of `bench ipc`: records one-way latencies until SIGTERM, then prints its
//! histograms as one JSON line on stdout.

use std::path::PathBuf;

use anyhow::Context;
use iceoryx2::prelude::*;
use shm_types::topics::bench;
use shm_types::{Message, Topic};
use stair_config::ConfigDir;
use stair_config::ipc::IpcConfig;
use stair_runtime::telemetry::{histogram_to_hex, new_histogram};
use stair_runtime::{Flow, Runtime, RuntimeOptions, Wake, clock, realtime};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Path {
    Bare,
    Runtime,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long, value_enum)]
    path: Path,
    #[arg(long)]
    core: Option<usize>,
    #[arg(long)]
    prefix: String,
    /// Poll the subscribers (yielding the core between polls) instead of sleeping in a WaitSet:
    /// bare iceoryx2 as a spinning stage uses it.
    #[arg(long)]
    spin: bool,
    #[arg(long)]
    config: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let dir = ConfigDir::discover(args.config.as_deref())?;
    let mut ipc: IpcConfig = dir.load("ipc.toml")?;
    ipc.prefix = args.prefix.clone();
    let cores: Vec<usize> = args.core.into_iter().collect();
    let (small, frame) = match args.path {
        Path::Bare => {
            realtime::apply("bench-bare-peer", &cores, 0, false);
            bare(&ipc, args.spin)?
        }
        Path::Runtime => runtime(&ipc, cores)?,
    };
    println!(
        "{}",
        serde_json::json!({ "small": histogram_to_hex(&small), "frame": histogram_to_hex(&frame) })
    );
    Ok(())
}

type Histogram = hdrhistogram::Histogram<u64>;

/// Plain iceoryx2, as its examples use it: a subscriber and a listener per service, one WaitSet;
/// or, `spin`, the subscribers polled until SIGTERM.
fn bare(ipc: &IpcConfig, spin: bool) -> anyhow::Result<(Histogram, Histogram)> {
    let config = stair_runtime::iceoryx::iceoryx2_config(ipc)?;
    let node = NodeBuilder::new()
        .name(&"bench-bare-peer".try_into()?)
        .config(&config)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let (small_sub, small_listener) = bare_ports(&node, &bench::SMALL_BARE)?;
    let (frame_sub, frame_listener) = bare_ports(&node, &bench::FRAME_BARE)?;
    if spin {
        let (mut hs, mut hf) = (new_histogram(), new_histogram());
        while !iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
            let mut any = false;
            while let Ok(Some(s)) = small_sub.receive() {
                let now = clock::monotonic_ns();
                hs.saturating_record(now.saturating_sub(*s.user_header()).max(1));
                any = true;
            }
            while let Ok(Some(s)) = frame_sub.receive() {
                let now = clock::monotonic_ns();
                hf.saturating_record(now.saturating_sub(*s.user_header()).max(1));
                any = true;
            }
            if !any {
                // SAFETY: no arguments; cannot fail on Linux.
                unsafe { libc::sched_yield() };
            }
        }
        return Ok((hs, hf));
    }
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let small_guard = waitset
        .attach_notification(&small_listener)
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let frame_guard = waitset
        .attach_notification(&frame_listener)
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let (mut hs, mut hf) = (new_histogram(), new_histogram());
    waitset
        .wait_and_process(|id| {
            if id.has_event_from(&small_guard) {
                let _ = small_listener.try_wait(|_| {});
                while let Ok(Some(s)) = small_sub.receive() {
                    let now = clock::monotonic_ns();
                    hs.saturating_record(now.saturating_sub(*s.user_header()).max(1));
                }
            } else if id.has_event_from(&frame_guard) {
                let _ = frame_listener.try_wait(|_| {});
                while let Ok(Some(s)) = frame_sub.receive() {
                    let now = clock::monotonic_ns();
                    hf.saturating_record(now.saturating_sub(*s.user_header()).max(1));
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    Ok((hs, hf))
}

type BareSubscriber<T> = iceoryx2::port::subscriber::Subscriber<ipc::Service, T, u64>;
type BareListener = iceoryx2::port::listener::Listener<ipc::Service>;

fn bare_ports<T: Message>(
    node: &Node<ipc::Service>,
    topic: &Topic<T>,
) -> anyhow::Result<(BareSubscriber<T>, BareListener)> {
    let (data, event) = super::ipc::bare_services(node, topic)?;
    let sub = data
        .subscriber_builder()
        .buffer_size(topic.qos.subscriber_buffer)
        .create()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let listener = event
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    // The ports keep the services alive; the factories may go.
    Ok((sub, listener))
}

/// The project's runtime: typed subscribers, the runtime's event loop, heartbeats and histograms on.
fn runtime(ipc: &IpcConfig, cores: Vec<usize>) -> anyhow::Result<(Histogram, Histogram)> {
    let rt = Runtime::start(
        "bench-runtime-peer",
        ipc,
        RuntimeOptions {
            cores,
            ..RuntimeOptions::default()
        },
    )?;
    let small = rt.subscriber(&bench::SMALL, None)?;
    let frame = rt.subscriber(&bench::FRAME, None)?;
    let (mut hs, mut hf) = (new_histogram(), new_histogram());
    rt.run(&[&small, &frame], &[], |wake| {
        match wake {
            Wake::Data(i) if i.is(&small) => {
                while let Some(s) = small.receive()? {
                    hs.saturating_record(s.hop_ns().max(1));
                }
            }
            Wake::Data(i) if i.is(&frame) => {
                while let Some(s) = frame.receive()? {
                    hf.saturating_record(s.hop_ns().max(1));
                }
            }
            Wake::Data(_) => return Err(wake.unrouted()),
            Wake::Deadline(_) | Wake::Timer(_) => {}
        }
        Ok(Flow::Continue)
    })
    .context("bench peer event loop")?;
    Ok((hs, hf))
}
