//! Publish-subscribe through the runtime between real processes: samples arrive in order with sane
//! headers, a late subscriber joins cleanly, a dead subscriber does not disturb the publisher, and
//! incompatible settings fail with a clear error instead of a panic.

use std::io::{BufRead, BufReader};
use std::time::Duration;

use iceoryx2::prelude::*;
use shm_types::{GyroSample, Message, topics};
use stair_runtime::{Runtime, RuntimeOptions, Stamp, clock};
use system_tests::{Namespace, eventually};

const PEER: &str = env!("CARGO_BIN_EXE_pubsub_peer");

fn runtime(ns: &Namespace, name: &str) -> Runtime {
    Runtime::start(name, &ns.ipc, RuntimeOptions::default()).expect("runtime starts")
}

/// Start a peer publishing gyro samples at 1 kHz until stopped, once it reports its publisher ready.
fn spawn_gyro_publisher(ns: &mut Namespace) -> usize {
    let mut cmd = ns.command(PEER);
    cmd.args(["publish", "--topic", "gyro", "--interval-ms", "1"]);
    let p = ns.spawn(cmd);
    let mut ready = String::new();
    BufReader::new(ns.child(p).stdout.as_mut().unwrap())
        .read_line(&mut ready)
        .unwrap();
    assert_eq!(ready.trim(), "ready");
    p
}

#[test]
fn samples_cross_processes_in_order_with_stamped_headers() {
    let mut ns = Namespace::new("order");
    let rt = runtime(&ns, "test-sub");
    let sub = rt.subscriber(&topics::GYRO, None).unwrap();
    let start = clock::monotonic_ns();
    let mut cmd = ns.command(PEER);
    cmd.args([
        "publish",
        "--topic",
        "gyro",
        "--count",
        "200",
        "--interval-ms",
        "1",
    ]);
    let p = ns.spawn(cmd);
    let mut seqs = Vec::new();
    assert!(eventually(Duration::from_secs(10), || {
        while let Some(s) = sub.receive().unwrap() {
            let h = *s.header();
            assert!(h.acquired_ns >= start && h.published_ns >= h.acquired_ns, "{h:?}");
            assert_eq!(h.origin_ns, h.acquired_ns, "a sensor sample is its own origin");
            assert!(s.received_ns() >= h.published_ns);
            seqs.push(h.seq);
        }
        seqs.len() >= 150 && ns.child(p).try_wait().unwrap().is_some()
    }));
    assert!(
        seqs.windows(2).all(|w| w[1] > w[0]),
        "sequence numbers increase: {seqs:?}"
    );
    let t = rt.telemetry();
    assert_eq!(t.samples_in as usize, seqs.len());
}

/// Three processes publish on `can/bus`, as the bus's nodes do, each numbering its own samples.
/// Losses are counted per publisher: while the reader keeps up, the interleaved sequences count as
/// nothing lost; when it stops reading, each publisher's overwritten samples are counted exactly
/// (the gaps in that publisher's sequence), and the heartbeat names topic and publisher.
#[test]
fn losses_are_counted_per_publisher_on_a_shared_topic() {
    use std::collections::BTreeMap;
    let mut ns = Namespace::new("loss");
    let rt = runtime(&ns, "bus-reader");
    let sub = rt.subscriber(&topics::CAN_BUS, None).unwrap();
    let names = ["node-a", "node-b", "node-c"];
    for (i, name) in names.iter().enumerate() {
        let mut cmd = ns.command(PEER);
        cmd.args(["publish", "--topic", "can", "--interval-ms", "1", "--name", name]);
        let p = ns.spawn(cmd);
        let mut ready = String::new();
        BufReader::new(ns.child(p).stdout.as_mut().unwrap())
            .read_line(&mut ready)
            .unwrap();
        assert_eq!(ready.trim(), "ready");
        // Staggered starts: the three sequences are far apart, as on the real bus.
        std::thread::sleep(Duration::from_millis(40 * (i as u64 + 1)));
    }
    // Per publisher: first and last sequence number seen, and how many samples arrived.
    let mut seen: BTreeMap<u32, (u64, u64, u64)> = BTreeMap::new();
    let mut cross_publisher_gaps = 0u64;
    let mut previous = 0u64;
    let mut drain = |seen: &mut BTreeMap<u32, (u64, u64, u64)>, for_: Duration| {
        let end = std::time::Instant::now() + for_;
        while std::time::Instant::now() < end {
            while let Some(s) = sub.receive().unwrap() {
                let h = *s.header();
                let e = seen.entry(h.source.0).or_insert((h.seq, h.seq, 0));
                e.1 = h.seq;
                e.2 += 1;
                // What the old single-counter accounting counted.
                if previous != 0 && h.seq > previous + 1 {
                    cross_publisher_gaps += h.seq - previous - 1;
                }
                previous = h.seq;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    };
    let true_losses = |seen: &BTreeMap<u32, (u64, u64, u64)>| -> BTreeMap<u32, u64> {
        seen.iter()
            .map(|(&s, &(first, last, n))| (s, last - first + 1 - n))
            .collect()
    };
    let counted = |rt: &Runtime| -> BTreeMap<u32, u64> {
        let mut m: BTreeMap<u32, u64> = seen_sources(names);
        for l in rt.telemetry().losses() {
            assert_eq!(l.topic.as_str(), topics::CAN_BUS.name);
            *m.entry(l.source.0).or_default() += l.lost;
        }
        m
    };

    // Phase 1: the reader keeps up.
    drain(&mut seen, Duration::from_millis(400));
    assert_eq!(seen.len(), 3, "every publisher heard: {seen:?}");
    assert_eq!(
        counted(&rt),
        true_losses(&seen),
        "losses are exactly the per-publisher gaps"
    );
    let quiet: u64 = true_losses(&seen).values().sum();

    // Phase 2: the reader stops for 300 ms; each publisher's 64-sample buffer overflows.
    std::thread::sleep(Duration::from_millis(300));
    drain(&mut seen, Duration::from_millis(200));
    let truth = true_losses(&seen);
    assert_eq!(counted(&rt), truth, "losses are exactly the per-publisher gaps");
    for (source, lost) in &truth {
        assert!(
            *lost >= 100,
            "publisher {source:08x} lost its overwritten samples: {truth:?}"
        );
    }
    let total: u64 = truth.values().sum();
    assert_eq!(rt.telemetry().counter("samples_lost"), total);
    assert!(
        cross_publisher_gaps > 10 * total.max(quiet),
        "one counter across publishers would have claimed {cross_publisher_gaps} lost, the truth is {total}"
    );
    // The heartbeat carries the table for `stairctl status`.
    let hb = rt.telemetry().heartbeat();
    let listed: Vec<_> = hb.losses.iter().filter(|l| !l.topic.is_empty()).collect();
    assert_eq!(listed.len(), 3, "{listed:?}");
}

/// The source ids of the named publishers, each with no loss yet.
fn seen_sources<const N: usize>(names: [&str; N]) -> std::collections::BTreeMap<u32, u64> {
    names.iter().map(|n| (shm_types::SourceId::of(n).0, 0)).collect()
}

#[test]
fn a_late_subscriber_joins_a_running_stream() {
    let mut ns = Namespace::new("late");
    spawn_gyro_publisher(&mut ns);
    std::thread::sleep(Duration::from_millis(200));
    let rt = runtime(&ns, "late-sub");
    let sub = rt.subscriber(&topics::GYRO, None).unwrap();
    let mut first = None;
    let mut n = 0;
    assert!(eventually(Duration::from_secs(5), || {
        while let Some(s) = sub.receive().unwrap() {
            first.get_or_insert(s.header().seq);
            n += 1;
        }
        n >= 50
    }));
    assert!(
        first.unwrap() > 50,
        "no history on sensor topics: it starts at the live stream"
    );
}

#[test]
fn a_late_subscriber_of_a_state_topic_gets_the_latest_value_at_once() {
    let mut ns = Namespace::new("hist");
    let rt = runtime(&ns, "state-pub");
    let publisher = rt.publisher(&topics::ATTITUDE).unwrap();
    for i in 0..5 {
        let mut v = shm_types::AttitudeEstimate::zeroed();
        v.heading_rad = f64::from(i);
        publisher.send(Stamp::sensor(clock::monotonic_ns()), &v).unwrap();
    }
    let mut cmd = ns.command(PEER);
    cmd.args(["subscribe", "--topic", "attitude", "--count", "1"]);
    let s = ns.spawn(cmd);
    assert!(eventually(Duration::from_secs(10), || publisher
        .connected_subscribers()
        == 1));
    // The history is handed over on the publisher's next send, which also wakes the reader.
    let mut next = shm_types::AttitudeEstimate::zeroed();
    next.heading_rad = 6.0;
    publisher
        .send(Stamp::sensor(clock::monotonic_ns()), &next)
        .unwrap();
    let Some((out, err, code)) = ns.wait(s, Duration::from_secs(10)) else {
        ns.signal(s, libc::SIGKILL);
        let r = ns.wait(s, Duration::from_secs(2));
        panic!("subscriber did not exit: {r:?}");
    };
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(
        out.split_whitespace().next(),
        Some("5"),
        "the sample sent before it connected (seq 5) comes first: {out}"
    );
}

#[test]
fn a_subscriber_that_dies_does_not_disturb_the_publisher() {
    let mut ns = Namespace::new("dies");
    let rt = runtime(&ns, "steady-pub");
    let publisher = rt.publisher(&topics::GYRO).unwrap();
    let mut cmd = ns.command(PEER);
    cmd.args(["subscribe", "--topic", "gyro", "--name", "doomed-sub"]);
    let s = ns.spawn(cmd);
    assert!(eventually(Duration::from_secs(5), || publisher
        .connected_subscribers()
        == 1));
    let send = || publisher.send(Stamp::sensor(clock::monotonic_ns()), &GyroSample::default());
    for _ in 0..20 {
        send().unwrap();
    }
    ns.signal(s, libc::SIGKILL);
    ns.wait(s, Duration::from_secs(5))
        .expect("killed subscriber is reaped");
    // The publisher keeps sending as if nothing happened ...
    for _ in 0..100 {
        send().unwrap();
    }
    // ... the dead node is seen and cleaned up, freeing its subscriber slot ...
    let mut dead = 0;
    assert!(eventually(Duration::from_secs(5), || {
        Node::<ipc::Service>::list(rt.ipc_config(), |state| {
            if let NodeState::Dead(view) = state {
                dead += 1;
                let _ = view.try_remove_stale_resources();
            }
            CallbackProgression::Continue
        })
        .unwrap();
        publisher.connected_subscribers() == 0
    }));
    // ... and a new subscriber receives what is sent next.
    let sub_rt = runtime(&ns, "new-sub");
    let sub = sub_rt.subscriber(&topics::GYRO, None).unwrap();
    send().unwrap();
    assert!(eventually(Duration::from_secs(2), || sub
        .receive()
        .unwrap()
        .is_some()));
}

#[test]
fn a_second_publisher_on_the_track_commands_is_refused_with_a_clear_error() {
    let mut ns = Namespace::new("excl");
    let rt = runtime(&ns, "controller");
    let _only = rt.publisher(&topics::TRACK_COMMAND).unwrap();
    let mut cmd = ns.command(PEER);
    cmd.args(["publish", "--topic", "tracks", "--name", "stray"]);
    let p = ns.spawn(cmd);
    let (_, err, code) = ns
        .wait(p, Duration::from_secs(10))
        .expect("stray publisher exits");
    assert_eq!(code, Some(1), "an error exit, not a panic (101): {err}");
    assert!(
        err.contains("control/tracks") && err.contains("no further publisher"),
        "{err}"
    );
}

#[test]
fn opening_a_topic_with_another_type_fails_with_a_clear_error() {
    let ns = Namespace::new("type");
    let rt = runtime(&ns, "typed");
    let _gyro = rt.publisher(&topics::GYRO).unwrap();
    // The same name with a different payload: a programming error that must be reported, not panic.
    let wrong: shm_types::Topic<shm_types::TiltSample> =
        shm_types::Topic::new(topics::GYRO.name, topics::GYRO.qos);
    let err = rt.subscriber(&wrong, None).unwrap_err().to_string();
    assert!(
        err.contains("sensors/gyro") && err.contains("different message type"),
        "{err}"
    );
}

#[test]
fn a_namespace_leaves_no_shared_memory_behind() {
    let prefix;
    {
        let ns = Namespace::new("leak");
        prefix = ns.prefix().to_string();
        let rt = runtime(&ns, "leaker");
        let _p = rt.publisher(&topics::GYRO).unwrap();
        assert!(!ns.shm_files().is_empty(), "the topic lives in /dev/shm");
    }
    let left: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_silent_input_wakes_the_loop_through_its_deadline() {
    let ns = Namespace::new("dead");
    let rt = runtime(&ns, "waiting");
    let sub = rt
        .subscriber(&topics::GYRO, Some(Duration::from_millis(20)))
        .unwrap();
    let start = std::time::Instant::now();
    let mut woke = Vec::new();
    rt.run(&[&sub], &[], |w| {
        woke.push(w);
        Ok(if matches!(w, stair_runtime::Wake::Deadline(i) if i.is(&sub)) {
            stair_runtime::Flow::Stop
        } else {
            stair_runtime::Flow::Continue
        })
    })
    .unwrap();
    assert!(start.elapsed() >= Duration::from_millis(20) && start.elapsed() < Duration::from_secs(2));
    assert_eq!(
        woke.last(),
        Some(&stair_runtime::Wake::Deadline(stair_runtime::InputId::of(&sub)))
    );
    assert_eq!(rt.telemetry().deadline_misses, 1);
}

#[test]
fn sigterm_ends_a_process_cleanly() {
    let mut ns = Namespace::new("term");
    let p = spawn_gyro_publisher(&mut ns);
    ns.signal(p, libc::SIGTERM);
    let (_, err, code) = ns.wait(p, Duration::from_secs(5)).expect("exits on SIGTERM");
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn sigstop_and_sigcont_do_not_end_a_process() {
    let mut ns = Namespace::new("cont");
    let rt = runtime(&ns, "cont-sub");
    let sub = rt.subscriber(&topics::GYRO, None).unwrap();
    let mut cmd = ns.command(PEER);
    cmd.args(["publish", "--topic", "gyro", "--interval-ms", "1"]);
    let p = ns.spawn(cmd);
    assert!(eventually(Duration::from_secs(5), || sub
        .receive()
        .unwrap()
        .is_some()));
    ns.signal(p, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(50));
    ns.signal(p, libc::SIGCONT);
    std::thread::sleep(Duration::from_millis(100));
    assert!(
        ns.child(p).try_wait().unwrap().is_none(),
        "the interrupted wait resumed"
    );
    while sub.receive().unwrap().is_some() {}
    assert!(
        eventually(Duration::from_secs(2), || sub.receive().unwrap().is_some()),
        "and it publishes on"
    );
}
