//! Latency histograms and counters of one process, and their encoding into heartbeats and latency
//! snapshots.
//!
//! Histograms are cumulative since the process started: a snapshot lost to a full buffer loses
//! nothing, and a reader merges the newest snapshot of each (process, channel) pair. A restart shows
//! as a new `started_ns`.

use std::cell::RefCell;
use std::rc::Rc;

use flate2::{Compress, Compression, FlushCompress, Status};
use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Deserializer, Serializer, V2DeflateSerializer, V2Serializer};
use shm_types::{
    FixedName, Heartbeat, LatencyKind, LatencySnapshot, Message, NamedCounter, ProcessState, PublisherLoss,
    ResourceUsage, SourceId,
};

/// Largest latency a histogram records, ns; larger values are clamped (and visible as the max).
pub const HISTOGRAM_MAX_NS: u64 = 10_000_000_000;
/// Significant figures of every histogram.
pub const HISTOGRAM_SIGFIG: u8 = 3;

/// A new histogram with the project's range and precision.
pub fn new_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, HISTOGRAM_MAX_NS, HISTOGRAM_SIGFIG)
        .expect("static histogram bounds are valid")
}

/// Handle of one histogram in a [`Telemetry`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HistogramId(usize);

#[derive(Debug)]
struct Channel {
    kind: LatencyKind,
    name: FixedName,
    /// When the histogram was created: the start of the window its cumulative counts cover.
    since_ns: u64,
    histogram: Histogram<u64>,
}

/// Counters and histograms of one process; shared by its ports (single-threaded, like the ports).
#[derive(Debug)]
pub struct Telemetry {
    pub process: FixedName,
    pub pid: u32,
    pub started_ns: u64,
    pub state: ProcessState,
    pub samples_in: u64,
    pub samples_out: u64,
    pub rejected: u64,
    pub deadline_misses: u64,
    pub core_mask: u64,
    /// Wake-up time of the cycle being processed (0 outside the event loop).
    pub cycle_start_ns: u64,
    /// Publication to wake-up of the newest sample received in the cycle being processed: how
    /// long the freshest data waited, which tells a spinner where it stands in its core's round.
    pub cycle_newest_wait_ns: Option<u64>,
    channels: Vec<Channel>,
    counters: Vec<NamedCounter>,
    /// Losses by (topic, publisher), at most [`Heartbeat::MAX_LOSSES`] pairs; the counter
    /// `samples_lost` holds the total over all pairs, including any beyond the table.
    losses: Vec<PublisherLoss>,
    /// Snapshots that did not fit [`LatencySnapshot::CAPACITY`] (never expected; counted, not hidden).
    pub oversize_snapshots: u64,
    /// Page faults, CPU, allocations, memory locking and the wait strategy, for the heartbeat.
    pub resources: ResourceUsage,
    /// The event loop thread's allocation count when the loop started (None: not counted).
    loop_allocations_base: Option<u64>,
    encoder: SnapshotEncoder,
}

pub type SharedTelemetry = Rc<RefCell<Telemetry>>;

impl Telemetry {
    pub fn new(process: &str, started_ns: u64) -> Self {
        Self {
            process: FixedName::new(process),
            pid: std::process::id(),
            started_ns,
            state: ProcessState::STARTING,
            samples_in: 0,
            samples_out: 0,
            rejected: 0,
            deadline_misses: 0,
            core_mask: 0,
            cycle_start_ns: 0,
            cycle_newest_wait_ns: None,
            channels: Vec::new(),
            // Full size from the start: a counter's first use must not allocate on the hot path.
            counters: Vec::with_capacity(Heartbeat::MAX_COUNTERS),
            losses: Vec::with_capacity(Heartbeat::MAX_LOSSES),
            oversize_snapshots: 0,
            resources: ResourceUsage::default(),
            loop_allocations_base: None,
            encoder: SnapshotEncoder::new(),
        }
    }

    /// The event loop starts: allocations from here on are the loop's (`base`: the thread's
    /// count now, None when the binary does not count them).
    pub fn loop_started(&mut self, base: Option<u64>) {
        self.loop_allocations_base = base;
        self.resources.allocations_counted = u8::from(base.is_some());
    }

    /// Refresh the resource usage from the OS and the allocator (before each heartbeat).
    pub fn update_resources(&mut self, usage: crate::resources::Usage, thread_allocations: Option<u64>) {
        let r = &mut self.resources;
        r.page_faults_minor = usage.page_faults_minor;
        r.page_faults_major = usage.page_faults_major;
        r.cpu_ns = usage.cpu_ns;
        if let (Some(base), Some(now)) = (self.loop_allocations_base, thread_allocations) {
            r.loop_allocations = now.saturating_sub(base);
        }
    }

    /// The histogram of (`kind`, `channel`), created on first use.
    pub fn histogram(&mut self, kind: LatencyKind, channel: &str) -> HistogramId {
        let name = FixedName::new(channel);
        if let Some(i) = self
            .channels
            .iter()
            .position(|c| c.kind == kind && c.name == name)
        {
            return HistogramId(i);
        }
        self.channels.push(Channel {
            kind,
            name,
            since_ns: crate::clock::monotonic_ns(),
            histogram: new_histogram(),
        });
        HistogramId(self.channels.len() - 1)
    }

    /// Record one interval of world time, ns (0 and values beyond the range are clamped, never
    /// dropped). Hops, processing and the loop are the machine's costs and are kept in machine time
    /// (the same at a real-time factor of 1); a period is the world's and stays world time.
    pub fn record(&mut self, id: HistogramId, ns: u64) {
        let c = &mut self.channels[id.0];
        let ns = if c.kind == LatencyKind::PERIOD {
            ns
        } else {
            crate::clock::real_ns(ns)
        };
        c.histogram.saturating_record(ns.clamp(1, HISTOGRAM_MAX_NS));
    }

    pub fn histogram_of(&self, id: HistogramId) -> &Histogram<u64> {
        &self.channels[id.0].histogram
    }

    /// Add `by` to the named counter (created on first use; at most [`Heartbeat::MAX_COUNTERS`]).
    pub fn count(&mut self, name: &str, by: u64) {
        let key = FixedName::new(name);
        if let Some(c) = self.counters.iter_mut().find(|c| c.name == key) {
            c.value += by;
        } else if self.counters.len() < Heartbeat::MAX_COUNTERS {
            self.counters.push(NamedCounter { name: key, value: by });
        }
    }

    pub fn counter(&self, name: &str) -> u64 {
        let key = FixedName::new(name);
        self.counters
            .iter()
            .find(|c| c.name == key)
            .map_or(0, |c| c.value)
    }

    /// Count `n` samples of `topic` lost from publisher `source` (gaps in its sequence numbers).
    pub fn lost(&mut self, topic: &str, source: SourceId, n: u64) {
        if n == 0 {
            return;
        }
        self.count("samples_lost", n);
        let topic = FixedName::new(topic);
        if let Some(l) = self
            .losses
            .iter_mut()
            .find(|l| l.topic == topic && l.source == source)
        {
            l.lost += n;
        } else if self.losses.len() < Heartbeat::MAX_LOSSES {
            self.losses.push(PublisherLoss {
                topic,
                source,
                _reserved: 0,
                lost: n,
            });
        }
    }

    /// Losses by (topic, publisher) so far.
    pub fn losses(&self) -> &[PublisherLoss] {
        &self.losses
    }

    /// Count a rejected input under its reason.
    pub fn reject(&mut self, reason: &str) {
        self.reject_n(reason, 1);
    }

    /// `n` inputs refused for the same `reason` at once (a task's drained tally).
    pub fn reject_n(&mut self, reason: &str, n: u64) {
        if n == 0 {
            return;
        }
        self.rejected += n;
        self.count(reason, n);
    }

    pub fn heartbeat(&self) -> Heartbeat {
        let mut hb = Heartbeat::zeroed();
        hb.process = self.process;
        hb.pid = self.pid;
        hb.state = self.state;
        hb.started_ns = self.started_ns;
        hb.samples_in = self.samples_in;
        hb.samples_out = self.samples_out;
        hb.rejected = self.rejected;
        hb.deadline_misses = self.deadline_misses;
        hb.core_mask = self.core_mask;
        for (slot, c) in hb.counters.iter_mut().zip(&self.counters) {
            *slot = *c;
        }
        for (slot, l) in hb.losses.iter_mut().zip(&self.losses) {
            *slot = *l;
        }
        hb.resources = self.resources;
        hb
    }

    /// Encode every histogram that has data into `out` (one snapshot each).
    pub fn snapshots(&mut self, taken_ns: u64, mut out: impl FnMut(&LatencySnapshot)) {
        let mut snapshot = LatencySnapshot::zeroed();
        snapshot.process = self.process;
        snapshot.pid = self.pid;
        snapshot.started_ns = self.started_ns;
        snapshot.taken_ns = taken_ns;
        let mut oversize = 0;
        for c in self.channels.iter().filter(|c| !c.histogram.is_empty()) {
            let buf = match self.encoder.encode(&c.histogram) {
                Some(buf) if buf.len() <= LatencySnapshot::CAPACITY => buf,
                _ => {
                    oversize += 1;
                    continue;
                }
            };
            snapshot.channel = c.name;
            snapshot.kind = c.kind;
            snapshot.since_ns = c.since_ns;
            snapshot.encoded_len = buf.len() as u32;
            snapshot.encoded[..buf.len()].copy_from_slice(buf);
            snapshot.encoded[buf.len()..].fill(0);
            out(&snapshot);
        }
        self.oversize_snapshots += oversize;
    }
}

/// hdrhistogram's V2-deflate encoding (the format its `Deserializer` reads) with every buffer and
/// the deflate state kept from one snapshot to the next.
///
/// hdrhistogram's own `V2DeflateSerializer` builds a new zlib encoder per call: about 300 KB of
/// deflate state (miniz_oxide's dictionary, hash chains and code and output buffers) allocated,
/// zeroed and freed for every histogram of every snapshot, once a second in every process, the
/// hot chain's included. Without the locked process's malloc settings (`realtime`: no trim) glibc
/// handed that memory back at each free and the next snapshot faulted it in again page by page;
/// with them the allocations and the zeroing remained. Here the same format comes from one
/// `Compress`, reset between histograms, into buffers that grow once.
struct SnapshotEncoder {
    v2: V2Serializer,
    plain: Vec<u8>,
    packed: Vec<u8>,
    deflate: Compress,
}

impl std::fmt::Debug for SnapshotEncoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SnapshotEncoder")
            .field("plain", &self.plain.capacity())
            .field("packed", &self.packed.capacity())
            .finish_non_exhaustive()
    }
}

/// hdrhistogram's cookie of a V2 histogram compressed with deflate (`0x1c849304 | 0x10`; the
/// crate keeps it private).
const V2_DEFLATE_COOKIE: u32 = 0x1c84_9314;

impl SnapshotEncoder {
    fn new() -> Self {
        Self {
            v2: V2Serializer::new(),
            plain: Vec::new(),
            packed: Vec::new(),
            deflate: Compress::new(Compression::default(), true),
        }
    }

    /// The encoded histogram, or `None` if it cannot be encoded (never expected).
    fn encode(&mut self, h: &Histogram<u64>) -> Option<&[u8]> {
        self.plain.clear();
        self.v2.serialize(h, &mut self.plain).ok()?;
        self.packed.clear();
        self.packed.extend_from_slice(&V2_DEFLATE_COOKIE.to_be_bytes());
        self.packed.extend_from_slice(&[0; 4]);
        self.deflate.reset();
        // Deflate's worst case is a few bytes per 16 KB block over the input; grown once, kept.
        self.packed.reserve(self.plain.len() + self.plain.len() / 8 + 64);
        let mut consumed = 0;
        loop {
            let before = self.deflate.total_in();
            let status = self
                .deflate
                .compress_vec(&self.plain[consumed..], &mut self.packed, FlushCompress::Finish)
                .ok()?;
            consumed += (self.deflate.total_in() - before) as usize;
            match status {
                Status::StreamEnd => break,
                // Out of room: grow and go on (a histogram larger than any before).
                Status::Ok | Status::BufError => self.packed.reserve(self.packed.capacity().max(64)),
            }
        }
        let len = u32::try_from(self.packed.len() - 8).ok()?;
        self.packed[4..8].copy_from_slice(&len.to_be_bytes());
        Some(&self.packed)
    }
}

/// Why a latency snapshot could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    #[error("encoded length {0} exceeds the snapshot's capacity")]
    Length(u32),
    #[error("not a V2 histogram: {0:?}")]
    Decode(hdrhistogram::serialization::DeserializeError),
}

/// The histogram carried by a snapshot.
pub fn decode_snapshot(s: &LatencySnapshot) -> Result<Histogram<u64>, SnapshotError> {
    let len = s.encoded_len as usize;
    if len > LatencySnapshot::CAPACITY {
        return Err(SnapshotError::Length(s.encoded_len));
    }
    Deserializer::new()
        .deserialize(&mut &s.encoded[..len])
        .map_err(SnapshotError::Decode)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drained_tally_of_refusals_counts_as_that_many_rejections_under_its_reason() {
        let mut t = Telemetry::new("estimator", 1);
        t.reject("tilt_not_finite");
        t.reject_n("tilt_not_finite", 3);
        t.reject_n("heading_out_of_range", 0);
        assert_eq!(t.rejected, 4);
        assert_eq!(t.counter("tilt_not_finite"), 4);
        let hb = t.heartbeat();
        assert_eq!(hb.rejected, 4);
        assert!(
            !hb.counters
                .iter()
                .any(|c| c.name == FixedName::new("heading_out_of_range")),
            "no slot spent on a reason that refused nothing"
        );
    }

    #[test]
    fn the_kept_encoder_writes_what_hdrhistogram_reads_histogram_after_histogram() {
        let mut encoder = SnapshotEncoder::new();
        let mut small = new_histogram();
        small.record(1_234).unwrap();
        let mut wide = new_histogram();
        for i in 0..50_000u64 {
            wide.record(1 + i * i % 9_000_000_000).unwrap();
        }
        // Small, then one that needs more room than any before, then small again: the state is
        // reset between them and the buffers grow once.
        let first = encoder.encode(&small).unwrap().to_vec();
        for h in [&wide, &small, &wide] {
            let bytes = encoder.encode(h).unwrap();
            let back: Histogram<u64> = Deserializer::new().deserialize(&mut &bytes[..]).unwrap();
            assert_eq!(&back, h);
            // hdrhistogram's own encoder reads the same (both deflate at the default level).
            let mut theirs = Vec::new();
            V2DeflateSerializer::new().serialize(h, &mut theirs).unwrap();
            let theirs: Histogram<u64> = Deserializer::new().deserialize(&mut &theirs[..]).unwrap();
            assert_eq!(back, theirs);
        }
        assert_eq!(
            encoder.encode(&small).unwrap(),
            &first[..],
            "deterministic across resets"
        );
        let capacity = encoder.packed.capacity();
        encoder.encode(&wide).unwrap();
        assert_eq!(encoder.packed.capacity(), capacity, "no growth once sized");
    }

    #[test]
    fn snapshot_round_trip_preserves_the_distribution() {
        let mut t = Telemetry::new("estimator", 42);
        let hop = t.histogram(LatencyKind::HOP, "sensors/gyro");
        let proc_ = t.histogram(LatencyKind::PROCESSING, "estimator/attitude");
        for i in 1..=10_000u64 {
            t.record(hop, i * 1_000);
        }
        t.record(proc_, 5_000);
        assert_eq!(
            t.histogram(LatencyKind::HOP, "sensors/gyro"),
            hop,
            "same channel, same histogram"
        );
        let mut snaps = Vec::new();
        t.snapshots(7, |s| snaps.push(*s));
        assert_eq!(snaps.len(), 2);
        let s = &snaps[0];
        assert_eq!(
            (s.process.as_str(), s.channel.as_str(), s.kind),
            ("estimator", "sensors/gyro", LatencyKind::HOP)
        );
        assert_eq!((s.started_ns, s.taken_ns), (42, 7));
        let h = decode_snapshot(s).unwrap();
        let original = t.histogram_of(hop);
        assert_eq!(h.len(), 10_000);
        for q in [0.5, 0.99, 0.999, 1.0] {
            assert_eq!(h.value_at_quantile(q), original.value_at_quantile(q));
        }
    }

    #[test]
    fn corrupted_snapshot_is_an_error_not_a_panic() {
        let mut s = LatencySnapshot::zeroed();
        s.encoded_len = 100;
        s.encoded[..100].fill(0xAB);
        assert!(decode_snapshot(&s).is_err());
        s.encoded_len = u32::MAX;
        assert!(matches!(decode_snapshot(&s), Err(SnapshotError::Length(_))));
    }

    #[test]
    fn heartbeat_carries_counters_and_rejections() {
        let mut t = Telemetry::new("perception", 1);
        t.reject("no_edges");
        t.reject("no_edges");
        t.count("frames", 5);
        let hb = t.heartbeat();
        assert_eq!(hb.rejected, 2);
        assert_eq!(hb.counters[0].name.as_str(), "no_edges");
        assert_eq!(hb.counters[0].value, 2);
        assert_eq!(hb.counters[1].value, 5);
        assert!(hb.counters[2].name.is_empty());
    }

    #[test]
    fn losses_are_kept_per_topic_and_publisher_and_totalled() {
        let mut t = Telemetry::new("acq-can", 1);
        let (a, b) = (SourceId::of("stairsim"), SourceId::of("other"));
        t.lost("can/bus", a, 3);
        t.lost("can/bus", b, 0);
        t.lost("can/bus", a, 2);
        t.lost("sensors/gyro", b, 1);
        for i in 0..20 {
            t.lost("sim/fault", SourceId::of(&format!("p{i}")), 1);
        }
        let hb = t.heartbeat();
        assert_eq!(
            (
                hb.losses[0].topic.as_str(),
                hb.losses[0].source,
                hb.losses[0].lost
            ),
            ("can/bus", a, 5)
        );
        assert_eq!(
            (hb.losses[1].topic.as_str(), hb.losses[1].lost),
            ("sensors/gyro", 1)
        );
        assert!(hb.losses.iter().all(|l| !l.topic.is_empty()), "table full");
        assert_eq!(t.losses().len(), Heartbeat::MAX_LOSSES);
        // The total keeps what the table could not hold.
        assert_eq!(t.counter("samples_lost"), 5 + 1 + 20);
    }

    #[test]
    fn a_snapshot_carries_its_window() {
        let before = crate::clock::monotonic_ns();
        let mut t = Telemetry::new("x", 0);
        let h = t.histogram(LatencyKind::HOP, "sensors/gyro");
        t.record(h, 10);
        let mut snaps = Vec::new();
        let taken = crate::clock::monotonic_ns();
        t.snapshots(taken, |s| snaps.push(*s));
        assert!(
            snaps[0].since_ns >= before && snaps[0].since_ns <= taken,
            "{:?}",
            snaps[0].since_ns
        );
        assert_eq!(snaps[0].taken_ns, taken);
    }

    #[test]
    fn extreme_latencies_are_clamped_not_lost() {
        let mut t = Telemetry::new("x", 0);
        let h = t.histogram(LatencyKind::LOOP, "loop");
        t.record(h, 0);
        t.record(h, u64::MAX);
        assert_eq!(t.histogram_of(h).len(), 2);
    }
}

/// The percentiles every latency report shows, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencySummary {
    pub count: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl LatencySummary {
    pub fn of(h: &Histogram<u64>) -> Self {
        let us = |ns: u64| ns as f64 / 1_000.0;
        Self {
            count: h.len(),
            p50_us: us(h.value_at_quantile(0.50)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
        }
    }
}

/// Hex of a V2-deflate serialised histogram, for passing histograms between processes as text.
pub fn histogram_to_hex(h: &Histogram<u64>) -> String {
    let mut buf = Vec::new();
    V2DeflateSerializer::new()
        .serialize(h, &mut buf)
        .expect("serialising into a Vec cannot fail");
    buf.iter().map(|b| format!("{b:02x}")).collect()
}

/// The inverse of [`histogram_to_hex`]; `None` for anything that is not such a histogram.
pub fn histogram_from_hex(s: &str) -> Option<Histogram<u64>> {
    if !s.len().is_multiple_of(2) || !s.is_ascii() {
        return None;
    }
    let bytes: Option<Vec<u8>> = (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).ok())
        .collect();
    Deserializer::new().deserialize(&mut &bytes?[..]).ok()
}

#[cfg(test)]
mod summary_tests {
    use super::*;

    #[test]
    fn hex_round_trip_and_summary() {
        let mut h = new_histogram();
        for v in [1_000u64, 2_000, 3_000, 1_000_000] {
            h.record(v).unwrap();
        }
        let back = histogram_from_hex(&histogram_to_hex(&h)).unwrap();
        assert_eq!(back, h);
        let s = LatencySummary::of(&back);
        assert_eq!(s.count, 4);
        assert!((s.p50_us - 2.0).abs() < 0.01, "{s:?}");
        assert!((s.max_us - 1000.0).abs() < 1.0, "{s:?}");
        assert!(histogram_from_hex("zz").is_none());
        assert!(histogram_from_hex("abc").is_none());
    }
}
