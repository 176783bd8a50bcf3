//! The recorder: every topic of the running set into one MCAP file, through the taps' MCAP sink.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use mcap::records::MessageHeader;
use shm_types::Header;
use stair_runtime::Runtime;

use super::codec::View;
use super::taps::{Sink, Taps, TopicStats};

type McapWriter = mcap::Writer<BufWriter<File>>;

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

/// The MCAP file as a sink: every view of every topic is a channel, JSON with its JSON Schema.
struct McapSink {
    writer: McapWriter,
}

impl Sink for McapSink {
    fn add_channel(&mut self, topic: &str, view: &View) -> anyhow::Result<Option<usize>> {
        let schema = serde_json::to_vec(&view.schema)?;
        let schema_id = self.writer.add_schema(&view.schema_name, "jsonschema", &schema)?;
        let name = format!("{topic}{}", view.suffix);
        let id = self
            .writer
            .add_channel(schema_id, &name, "json", &BTreeMap::new())?;
        Ok(Some(usize::from(id)))
    }

    fn write(&mut self, channel: usize, header: &Header, json: &[u8]) -> anyhow::Result<()> {
        let mcap_header = MessageHeader {
            channel_id: channel as u16,
            // MCAP sequence numbers are 32-bit; the full seq is in the JSON header.
            sequence: header.seq as u32,
            log_time: header.published_ns,
            publish_time: header.acquired_ns,
        };
        self.writer
            .write_to_known_channel(&mcap_header, json)
            .context("writing an MCAP message")?;
        Ok(())
    }
}

/// Records every topic of the running set into one MCAP file (JSON messages, a JSON Schema per
/// type), readable by Foxglove Studio.
///
/// Not a loop of its own: the caller calls [`Recorder::poll`] from its loop (`stairctl record`
/// every 10 ms; `stairctl climb` beside its own work) and [`Recorder::finish`] at the end.
pub struct Recorder {
    sink: McapSink,
    taps: Taps<McapSink>,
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
    /// (at least 1).
    pub fn new(rt: &Runtime, path: &Path, camera_every: u32) -> anyhow::Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .library(concat!("stairctl ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))?;
        let mut sink = McapSink { writer };
        let taps = Taps::new(rt, &mut sink, camera_every)?;
        Ok(Self {
            sink,
            taps,
            path: path.to_path_buf(),
        })
    }

    /// Take everything queued on every topic and write it; never waits. Returns the samples
    /// written.
    pub fn poll(&mut self) -> anyhow::Result<usize> {
        self.taps.poll(&mut self.sink)
    }

    /// Write the MCAP summary (indexes, statistics) and close the file.
    pub fn finish(mut self) -> anyhow::Result<RecordStats> {
        self.poll()?;
        self.sink
            .writer
            .finish()
            .with_context(|| format!("finishing {}", self.path.display()))?;
        Ok(RecordStats {
            path: self.path.clone(),
            topics: self.taps.stats(),
            not_recorded: std::mem::take(&mut self.taps.not_tapped),
        })
    }
}
