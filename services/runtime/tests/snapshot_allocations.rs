//! A latency snapshot allocates nothing once the first one sized its buffers: the snapshots run
//! once a second inside every process, the hot chain's included, and each of hdrhistogram's own
//! encoders is some 300 KB of deflate state allocated, zeroed and freed per histogram. Counted
//! with the runtime's own allocator, as the services count theirs.

use hdrhistogram::serialization::{Serializer, V2DeflateSerializer};
use shm_types::LatencyKind;
use stair_runtime::resources::thread_allocations;
use stair_runtime::{CountingAllocator, Telemetry};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

fn allocations_during(f: impl FnOnce()) -> u64 {
    let before = thread_allocations().expect("the counting allocator is installed");
    f();
    thread_allocations().unwrap() - before
}

#[test]
fn a_snapshot_after_the_first_allocates_nothing_where_hdrhistograms_encoder_allocates_per_histogram() {
    let mut t = Telemetry::new("estimator", 1);
    let ids: Vec<_> = [
        "sensors/gyro",
        "sensors/tilt",
        "perception/laser",
        "estimator/attitude",
    ]
    .into_iter()
    .map(|c| t.histogram(LatencyKind::HOP, c))
    .collect();
    let record = |t: &mut Telemetry, n: u64| {
        for (k, &id) in ids.iter().enumerate() {
            for i in 0..n {
                t.record(id, 20_000 + (i * 7919 * (k as u64 + 1)) % 400_000);
            }
        }
    };
    record(&mut t, 5_000);
    let mut sent = 0;
    t.snapshots(1, |_| sent += 1);
    assert_eq!(sent, 4);
    record(&mut t, 5_000);
    let ours = allocations_during(|| t.snapshots(2, |_| sent += 1));
    assert_eq!(sent, 8);
    assert_eq!(ours, 0, "a steady-state snapshot allocated");

    let histograms: Vec<_> = ids.iter().map(|&id| t.histogram_of(id).clone()).collect();
    let mut buf = Vec::with_capacity(65_536);
    let theirs = allocations_during(|| {
        for h in &histograms {
            buf.clear();
            V2DeflateSerializer::new().serialize(h, &mut buf).unwrap();
        }
    });
    println!("figure: allocations per 4-histogram snapshot: ours {ours}, hdrhistogram's encoder {theirs}");
    assert!(theirs >= 4, "the peer allocates per histogram: {theirs}");
}
