//! `stairctl record FILE [--duration-s S] [--camera-every N]`: every topic of the running set into
//! an MCAP file for Foxglove, until Ctrl-C or the duration: the channels `stairctl view` serves.

pub(crate) mod codec;
pub(crate) mod fields;
mod recorder;
pub(crate) mod taps;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2_bb_posix::signal::SignalHandler;

#[allow(unused_imports)] // the API `stairctl climb` uses
pub use recorder::{RecordStats, Recorder};
#[allow(unused_imports)]
pub use taps::TopicStats;

use super::observe::observer;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP file to write (overwritten).
    file: PathBuf,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[arg(long)]
    duration_s: Option<f64>,
    /// Write every Nth camera frame: raw 640x480 mono8 at 30 Hz is 9 MB/s, 10 makes it 0.9 MB/s
    /// (before zstd), still enough to see what the robot saw.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    camera_every: u32,
    #[arg(long)]
    config: Option<PathBuf>,
}

/// How often the topics are drained: well inside the smallest subscriber buffer at its rate.
const POLL_PERIOD: Duration = Duration::from_millis(10);

pub fn run(args: Args) -> anyhow::Result<()> {
    let duration = match args.duration_s {
        Some(s) if !(s.is_finite() && s > 0.0) => anyhow::bail!("--duration-s must be positive, got {s}"),
        Some(s) => Some(Duration::from_secs_f64(s)),
        None => None,
    };
    // The observer runtime has the termination signals captured (iceoryx2's handler), so Ctrl-C
    // ends this loop and the file gets its summary instead of the process dying mid-chunk.
    let rt = observer(args.config.as_deref(), "record")?;
    // The simulator's default staircase, drawn if the world turns out to be simulated.
    let stairs = super::foxglove::staircase(args.config.as_deref(), None).ok();
    let mut recorder = Recorder::new(&rt, &args.file, args.camera_every, stairs)?;
    eprintln!("recording to {} (Ctrl-C to stop)", args.file.display());
    let start = Instant::now();
    while !SignalHandler::termination_requested() && duration.is_none_or(|d| start.elapsed() < d) {
        recorder.poll()?;
        std::thread::sleep(POLL_PERIOD);
    }
    let stats = recorder.finish()?;
    print!("{stats}");
    Ok(())
}
