//! A latency snapshot: every histogram of a process encoded for `system/latency`, as each process
//! does once a second. Ours keeps the deflate state and buffers across snapshots; beside it, in the
//! same run, hdrhistogram's own `V2DeflateSerializer`, new per histogram as the runtime used it
//! before (a fresh zlib encoder each call). The same V2 format on the wire.
//!
//! Run: `cargo bench -p stair_runtime --bench snapshot`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hdrhistogram::serialization::{Serializer, V2DeflateSerializer};
use shm_types::LatencyKind;
use stair_runtime::{HistogramId, Telemetry};

/// The estimator's histograms after a climb: hops of 20-400 us, processing of 5-60 us.
fn telemetry() -> (Telemetry, Vec<HistogramId>) {
    let mut t = Telemetry::new("estimator", 1);
    let mut ids = Vec::new();
    for (kind, channel, lo, span) in [
        (LatencyKind::HOP, "sensors/gyro", 20_000u64, 380_000u64),
        (LatencyKind::HOP, "sensors/tilt", 30_000, 300_000),
        (LatencyKind::HOP, "perception/laser", 25_000, 200_000),
        (LatencyKind::PROCESSING, "estimator/attitude", 5_000, 55_000),
    ] {
        let id = t.histogram(kind, channel);
        for i in 0..20_000u64 {
            t.record(id, lo + (i * 7919) % span);
        }
        ids.push(id);
    }
    (t, ids)
}

fn snapshot(c: &mut Criterion) {
    let mut g = c.benchmark_group("latency_snapshot_4_histograms");
    let (mut ours, _) = telemetry();
    g.bench_function("ours_kept_encoder", |b| {
        b.iter(|| {
            let mut bytes = 0;
            ours.snapshots(black_box(7), |s| bytes += s.encoded_len);
            bytes
        })
    });
    let (theirs, ids) = telemetry();
    let histograms: Vec<_> = ids.iter().map(|&id| theirs.histogram_of(id).clone()).collect();
    g.bench_function("hdrhistogram_serializer_per_histogram", |b| {
        b.iter(|| {
            let mut bytes = 0;
            for h in &histograms {
                let mut buf = Vec::with_capacity(8192);
                V2DeflateSerializer::new()
                    .serialize(black_box(h), &mut buf)
                    .unwrap();
                bytes += buf.len();
            }
            bytes
        })
    });
    g.finish();
}

criterion_group!(benches, snapshot);
criterion_main!(benches);
