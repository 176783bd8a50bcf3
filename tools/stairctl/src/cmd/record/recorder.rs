//! The recorder: every topic of the running set into one MCAP file, through the Foxglove sink and
//! the `foxglove` crate's MCAP writer, so a recording holds the channels a live view serves.
//!
//! Log times are wall-clock, so Foxglove shows the date and time of the climb; the monotonic stamps
//! stay in the payloads (`header`), and the metadata record `stair.clock` holds the offset between
//! the two clocks ([`ClockOffset`]).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use foxglove::{McapWriteOptions, McapWriter, McapWriterHandle};
use stair_runtime::Runtime;
use stair_runtime::clock::monotonic_ns;

use super::taps::{Taps, TopicStats};
use crate::cmd::foxglove::{ClockOffset, FoxgloveSink, Pacing, ViewHealth};
use stairsim::scenario::StaircaseParams;

/// The summary `finish` returns and `stairctl record` prints.
#[derive(Debug, Clone)]
pub struct RecordStats {
    pub path: PathBuf,
    pub topics: Vec<TopicStats>,
    /// Topics that could not be subscribed (for example all subscriber slots taken), with why.
    pub not_recorded: Vec<(&'static str, String)>,
}

impl RecordStats {
    pub fn written(&self) -> u64 {
        self.topics.iter().map(|t| t.written).sum()
    }
}

impl std::fmt::Display for RecordStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{}: {} messages", self.path.display(), self.written())?;
        writeln!(
            f,
            "{:<28} {:>9} {:>9} {:>9} {:>9} {:>9}",
            "topic", "received", "written", "decimated", "lost", "rejected"
        )?;
        for t in &self.topics {
            let rejected: u64 = t.rejected.values().sum();
            writeln!(
                f,
                "{:<28} {:>9} {:>9} {:>9} {:>9} {:>9}",
                t.topic, t.received, t.written, t.decimated, t.lost, rejected
            )?;
        }
        for (topic, why) in &self.not_recorded {
            writeln!(f, "not recorded: {topic}: {why}")?;
        }
        Ok(())
    }
}

/// Records every topic of the running set into one MCAP file: each topic's own JSON (a JSON Schema
/// per type) and Foxglove's types beside them, readable by Foxglove and by `stairctl replay run`.
///
/// Not a loop of its own: the caller calls [`Recorder::poll`] from its loop (`stairctl record`
/// every 10 ms; `stairctl climb` beside its own work) and [`Recorder::finish`] at the end.
pub struct Recorder {
    sink: FoxgloveSink,
    taps: Taps<FoxgloveSink>,
    mcap: McapWriterHandle<BufWriter<File>>,
    path: PathBuf,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// Create `path` and subscribe to every topic. `camera_every`: write every Nth camera frame
    /// (at least 1). `stairs`: the staircase to draw once the world shows it is simulated.
    pub fn new(
        rt: &Runtime,
        path: &Path,
        camera_every: u32,
        stairs: Option<StaircaseParams>,
    ) -> anyhow::Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let ctx = foxglove::Context::new();
        let options = McapWriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .library(concat!("stairctl ", env!("CARGO_PKG_VERSION")));
        let mcap = McapWriter::with_options(options)
            .context(&ctx)
            .create(BufWriter::new(file))
            .with_context(|| format!("starting {}", path.display()))?;
        let clock = ClockOffset::now();
        mcap.write_metadata(ClockOffset::METADATA_NAME, clock.metadata())
            .context("writing the clock offset")?;
        // Every attitude becomes a transform: a recording is read at leisure.
        let pacing = Pacing {
            transform_period_ns: 0,
            summary_period_ns: 1_000_000_000,
        };
        let mut sink = FoxgloveSink::new(&ctx, clock, pacing, stairs)?;
        let taps = Taps::new(rt, &mut sink, camera_every)?;
        Ok(Self {
            sink,
            taps,
            mcap,
            path: path.to_path_buf(),
        })
    }

    /// Take everything queued on every topic and write it; never waits. Returns the samples
    /// written.
    pub fn poll(&mut self) -> anyhow::Result<usize> {
        let n = self.taps.poll(&mut self.sink)?;
        let health = ViewHealth {
            clients: 0,
            samples_lost: self.taps.lost(),
        };
        self.sink.tick(monotonic_ns(), health);
        Ok(n)
    }

    /// Write the MCAP summary (indexes, statistics) and close the file.
    pub fn finish(mut self) -> anyhow::Result<RecordStats> {
        self.poll()?;
        let stats = RecordStats {
            path: self.path.clone(),
            topics: self.taps.stats(),
            not_recorded: std::mem::take(&mut self.taps.not_tapped),
        };
        drop(self.taps);
        self.mcap
            .close()
            .with_context(|| format!("finishing {}", self.path.display()))?;
        Ok(stats)
    }
}
