//! The recorder: one subscriber per topic of the system, every sample written to an MCAP file.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use mcap::records::MessageHeader;
use shm_types::{Header, Message, Topic, TopicVisitor, topics};
use stair_runtime::{Runtime, Subscriber};

use super::codec::{Codec, Encoded, Rejected, codec_for};

type McapWriter = mcap::Writer<BufWriter<File>>;

/// What was recorded on one topic.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicStats {
    pub topic: &'static str,
    /// Samples taken from the subscriber.
    pub received: u64,
    /// Samples written (to at least one channel).
    pub written: u64,
    /// Camera samples received but not written (only every Nth is).
    pub decimated: u64,
    /// Samples missed: gaps in a publisher's sequence numbers (overwritten in the subscriber's
    /// buffer before a poll took them, or lost upstream).
    pub lost: u64,
    /// Samples (or one of their views) refused as malformed, by reason.
    pub rejected: BTreeMap<&'static str, u64>,
}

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

fn reason(r: Rejected) -> &'static str {
    match r {
        Rejected::FrameSize => "frame_size",
        Rejected::BeamCount => "beam_count",
        Rejected::ScanGeometry => "scan_geometry",
        Rejected::WrongType => "wrong_type",
    }
}

/// One topic: its subscriber, its channels and its counters, with the payload type erased.
trait Tap {
    fn drain(&mut self, writer: &mut McapWriter, scratch: &mut Encoded) -> anyhow::Result<usize>;
    fn stats(&self) -> &TopicStats;
}

struct TypedTap<T: Message> {
    sub: Subscriber<T>,
    codec: Codec,
    channels: Vec<u16>,
    /// Write every `every`-th sample (1 unless the codec is decimated).
    every: u64,
    /// The last sequence number seen per publisher (source), to count gaps.
    last_seq: BTreeMap<u32, u64>,
    stats: TopicStats,
}

impl<T: Message> Tap for TypedTap<T> {
    fn drain(&mut self, writer: &mut McapWriter, scratch: &mut Encoded) -> anyhow::Result<usize> {
        let mut written = 0;
        while let Some(sample) = self.sub.receive()? {
            self.stats.received += 1;
            let h = sample.header();
            if let Some(prev) = self.last_seq.insert(h.source.0, h.seq)
                && h.seq > prev + 1
            {
                self.stats.lost += h.seq - prev - 1;
            }
            if !(self.stats.received - 1).is_multiple_of(self.every) {
                self.stats.decimated += 1;
                continue;
            }
            let header: Header = *sample.header();
            scratch.clear();
            let outcome = (self.codec.encode)(&*sample as &dyn std::any::Any, &header, scratch);
            drop(sample);
            if let Err(r) = outcome {
                *self.stats.rejected.entry(reason(r)).or_default() += 1;
            }
            if scratch.is_empty() {
                continue;
            }
            for (view, json) in scratch.drain(..) {
                let data = serde_json::to_vec(&json)?;
                let mcap_header = MessageHeader {
                    channel_id: self.channels[view],
                    // MCAP sequence numbers are 32-bit; the full seq is in the JSON header.
                    sequence: header.seq as u32,
                    log_time: header.published_ns,
                    publish_time: header.acquired_ns,
                };
                writer
                    .write_to_known_channel(&mcap_header, &data)
                    .with_context(|| format!("writing a {} message", self.stats.topic))?;
            }
            self.stats.written += 1;
            written += 1;
        }
        Ok(written)
    }

    fn stats(&self) -> &TopicStats {
        &self.stats
    }
}

/// Records every topic of the running set into one MCAP file (JSON messages, a JSON Schema per
/// type), readable by Foxglove Studio.
///
/// Not a loop of its own: the caller calls [`Recorder::poll`] from its loop (`stairctl record`
/// every 10 ms; `stairctl climb` beside its own work) and [`Recorder::finish`] at the end. Every
/// topic is subscribed up front; a topic whose publisher appears later is recorded from then on
/// (the subscriber opens or creates the service with the topic's QoS, as every process does).
pub struct Recorder {
    writer: McapWriter,
    taps: Vec<Box<dyn Tap>>,
    scratch: Encoded,
    path: PathBuf,
    not_recorded: Vec<(&'static str, String)>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

struct Subscribe<'a> {
    rt: &'a Runtime,
    writer: &'a mut McapWriter,
    camera_every: u64,
    taps: Vec<Box<dyn Tap>>,
    not_recorded: Vec<(&'static str, String)>,
}

impl TopicVisitor for Subscribe<'_> {
    type Error = anyhow::Error;

    fn visit<T: Message>(&mut self, topic: &Topic<T>) -> anyhow::Result<()> {
        let Some(codec) = codec_for::<T>() else {
            self.not_recorded
                .push((topic.name, "no codec for its message type".into()));
            return Ok(());
        };
        let sub = match self.rt.recorder_subscriber(topic) {
            Ok(s) => s,
            Err(e) => {
                self.not_recorded.push((topic.name, e.to_string()));
                return Ok(());
            }
        };
        let mut channels = Vec::new();
        for view in (codec.views)() {
            let schema = serde_json::to_vec(&view.schema)?;
            let schema_id = self.writer.add_schema(&view.schema_name, "jsonschema", &schema)?;
            let name = format!("{}{}", topic.name, view.suffix);
            channels.push(
                self.writer
                    .add_channel(schema_id, &name, "json", &BTreeMap::new())?,
            );
        }
        self.taps.push(Box::new(TypedTap {
            sub,
            codec,
            channels,
            every: if codec.decimated { self.camera_every } else { 1 },
            last_seq: BTreeMap::new(),
            stats: TopicStats {
                topic: topic.name,
                ..TopicStats::default()
            },
        }));
        Ok(())
    }
}

impl Recorder {
    /// Create `path` and subscribe to every topic. `camera_every`: write every Nth camera frame
    /// (at least 1).
    pub fn new(rt: &Runtime, path: &Path, camera_every: u32) -> anyhow::Result<Self> {
        anyhow::ensure!(
            camera_every >= 1,
            "camera_every must be at least 1, got {camera_every}"
        );
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .library(concat!("stairctl ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))?;
        let mut visitor = Subscribe {
            rt,
            writer: &mut writer,
            camera_every: u64::from(camera_every),
            taps: Vec::new(),
            not_recorded: Vec::new(),
        };
        topics::visit_all(&mut visitor)?;
        let Subscribe {
            taps, not_recorded, ..
        } = visitor;
        Ok(Self {
            writer,
            taps,
            scratch: Vec::new(),
            path: path.to_path_buf(),
            not_recorded,
        })
    }

    /// Take everything queued on every topic and write it; never waits. Returns the samples
    /// written.
    pub fn poll(&mut self) -> anyhow::Result<usize> {
        let mut n = 0;
        for tap in &mut self.taps {
            n += tap.drain(&mut self.writer, &mut self.scratch)?;
        }
        Ok(n)
    }

    /// Write the MCAP summary (indexes, statistics) and close the file.
    pub fn finish(mut self) -> anyhow::Result<RecordStats> {
        self.poll()?;
        self.writer
            .finish()
            .with_context(|| format!("finishing {}", self.path.display()))?;
        Ok(RecordStats {
            path: self.path.clone(),
            topics: self.taps.iter().map(|t| t.stats().clone()).collect(),
            not_recorded: std::mem::take(&mut self.not_recorded),
        })
    }
}
