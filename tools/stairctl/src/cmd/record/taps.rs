//! Every topic of the running set, tapped: one subscriber per topic, each sample counted, decimated
//! where its codec says so, and handed to a [`Sink`]. The MCAP recorder and the live Foxglove view
//! are two sinks of this one mechanism, so they see the same samples and count losses alike.

use std::any::Any;
use std::collections::BTreeMap;

use shm_types::{Header, Message, Topic, TopicVisitor, topics};
use stair_runtime::{Runtime, Subscriber};

use super::codec::{Codec, Encoded, View, codec_for};

/// Where the tapped samples go.
pub trait Sink {
    /// A channel for one view of a topic, or `None` when this sink does not carry that view (the
    /// live view serves the Foxglove types itself, from [`Sink::observe`]).
    fn add_channel(&mut self, topic: &str, view: &View) -> anyhow::Result<Option<usize>>;
    /// Whether anyone reads `channel` now: a sample no channel wants is not encoded at all.
    fn wants(&self, _channel: usize) -> bool {
        true
    }
    /// One sample's JSON on one of its channels.
    fn write(&mut self, channel: usize, header: &Header, json: &[u8]) -> anyhow::Result<()>;
    /// Every sample that passed decimation, typed, for a sink that derives messages of its own;
    /// true if it wrote one.
    fn observe(&mut self, _topic: &'static str, _sample: &dyn Any, _header: &Header) -> bool {
        false
    }
}

/// What one topic delivered.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicStats {
    pub topic: &'static str,
    /// Samples taken from the subscriber.
    pub received: u64,
    /// Samples written (to at least one channel, their own or one derived from them).
    pub written: u64,
    /// Camera samples received but not written (only every Nth is).
    pub decimated: u64,
    /// Samples missed: gaps in a publisher's sequence numbers (overwritten in the subscriber's
    /// buffer before a poll took them, or lost upstream).
    pub lost: u64,
    /// Samples (or one of their views) refused as malformed, by reason.
    pub rejected: BTreeMap<&'static str, u64>,
}

/// One topic: its subscriber, its channels and its counters, with the payload type erased.
trait Tap<S> {
    fn drain(&mut self, sink: &mut S, scratch: &mut Encoded) -> anyhow::Result<usize>;
    fn stats(&self) -> &TopicStats;
}

struct TypedTap<T: Message> {
    sub: Subscriber<T>,
    codec: Codec,
    /// The sink's channel of each view, `None` where the sink does not carry it.
    channels: Vec<Option<usize>>,
    /// Take every `every`-th sample (1 unless the codec is decimated).
    every: u64,
    /// The last sequence number seen per publisher (source), to count gaps.
    last_seq: BTreeMap<u32, u64>,
    stats: TopicStats,
}

impl<T: Message, S: Sink> Tap<S> for TypedTap<T> {
    fn drain(&mut self, sink: &mut S, scratch: &mut Encoded) -> anyhow::Result<usize> {
        let mut written = 0;
        while let Some(sample) = self.sub.receive()? {
            self.stats.received += 1;
            let header: Header = *sample.header();
            if let Some(prev) = self.last_seq.insert(header.source.0, header.seq)
                && header.seq > prev + 1
            {
                self.stats.lost += header.seq - prev - 1;
            }
            if !(self.stats.received - 1).is_multiple_of(self.every) {
                self.stats.decimated += 1;
                continue;
            }
            let derived = sink.observe(self.stats.topic, &*sample as &dyn Any, &header);
            if !self.channels.iter().flatten().any(|&c| sink.wants(c)) {
                if derived {
                    self.stats.written += 1;
                    written += 1;
                }
                continue;
            }
            scratch.clear();
            let outcome = (self.codec.encode)(&*sample as &dyn Any, &header, scratch);
            drop(sample);
            if let Err(r) = outcome {
                *self.stats.rejected.entry(r.reason()).or_default() += 1;
            }
            let mut any = derived;
            for (view, json) in scratch.drain(..) {
                let Some(channel) = self.channels[view] else {
                    continue;
                };
                sink.write(channel, &header, &serde_json::to_vec(&json)?)?;
                any = true;
            }
            if any {
                self.stats.written += 1;
                written += 1;
            }
        }
        Ok(written)
    }

    fn stats(&self) -> &TopicStats {
        &self.stats
    }
}

/// Every topic of the set, subscribed up front and drained into a sink on each [`Taps::poll`].
///
/// Not a loop of its own: the caller polls from its loop. A topic whose publisher appears later is
/// delivered from then on (the subscriber opens or creates the service with the topic's QoS, as
/// every process does).
pub struct Taps<S> {
    taps: Vec<Box<dyn Tap<S>>>,
    scratch: Encoded,
    /// Topics that could not be subscribed (for example all subscriber slots taken), with why.
    pub not_tapped: Vec<(&'static str, String)>,
}

impl<S> std::fmt::Debug for Taps<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Taps")
            .field("topics", &self.taps.len())
            .field("not_tapped", &self.not_tapped)
            .finish()
    }
}

struct Subscribe<'a, S> {
    rt: &'a Runtime,
    sink: &'a mut S,
    camera_every: u64,
    taps: Vec<Box<dyn Tap<S>>>,
    not_tapped: Vec<(&'static str, String)>,
}

impl<S: Sink + 'static> TopicVisitor for Subscribe<'_, S> {
    type Error = anyhow::Error;

    fn visit<T: Message>(&mut self, topic: &Topic<T>) -> anyhow::Result<()> {
        let Some(codec) = codec_for::<T>() else {
            self.not_tapped
                .push((topic.name, "no codec for its message type".into()));
            return Ok(());
        };
        let sub = match self.rt.recorder_subscriber(topic) {
            Ok(s) => s,
            Err(e) => {
                self.not_tapped.push((topic.name, e.to_string()));
                return Ok(());
            }
        };
        let channels = (codec.views)()
            .iter()
            .map(|view| self.sink.add_channel(topic.name, view))
            .collect::<anyhow::Result<_>>()?;
        self.taps.push(Box::new(TypedTap::<T> {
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

impl<S: Sink + 'static> Taps<S> {
    /// Subscribe to every topic, adding each topic's channels to `sink`. `camera_every`: take
    /// every Nth camera frame (at least 1).
    pub fn new(rt: &Runtime, sink: &mut S, camera_every: u32) -> anyhow::Result<Self> {
        anyhow::ensure!(
            camera_every >= 1,
            "camera_every must be at least 1, got {camera_every}"
        );
        let mut visitor = Subscribe {
            rt,
            sink,
            camera_every: u64::from(camera_every),
            taps: Vec::new(),
            not_tapped: Vec::new(),
        };
        topics::visit_all(&mut visitor)?;
        Ok(Self {
            taps: visitor.taps,
            scratch: Vec::new(),
            not_tapped: visitor.not_tapped,
        })
    }

    /// Take everything queued on every topic into `sink`; never waits. Returns the samples
    /// written.
    pub fn poll(&mut self, sink: &mut S) -> anyhow::Result<usize> {
        let mut n = 0;
        for tap in &mut self.taps {
            n += tap.drain(sink, &mut self.scratch)?;
        }
        Ok(n)
    }

    /// Samples lost over every topic so far.
    pub fn lost(&self) -> u64 {
        self.taps.iter().map(|t| t.stats().lost).sum()
    }

    pub fn stats(&self) -> Vec<TopicStats> {
        self.taps.iter().map(|t| t.stats().clone()).collect()
    }
}
