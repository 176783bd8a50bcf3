//! `stairctl view` end to end: a real view process in a private iceoryx2 namespace, samples
//! published from this test, and an independent client (Python `websockets` and Google's
//! protobuf runtime, `tests/peers/foxglove_client.py`) that subscribes over the Foxglove
//! WebSocket protocol and decodes what it receives with the schemas the server advertised.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use estimator::quat::JplQuat;
use serde_json::Value;
use shm_types::{AttitudeEstimate, FixedName, Heartbeat, LaserScan, Message, ProcessState, topics};
use stair_config::ipc::PREFIX_ENV;
use stair_config::locate::CONFIG_DIR_ENV;
use stair_runtime::{Runtime, Stamp, clock};

use crate::common;

use common::{Namespace, config_dir, root, wait_connected};

const STAIRCTL: &str = env!("CARGO_BIN_EXE_stairctl");

/// The peers must be installed: `bash tests/peers/setup.sh` (`.ci/run` runs it).
fn python_with_peers() -> &'static str {
    let ok = Command::new("python3")
        .args(["-c", "import websockets, google.protobuf"])
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        ok,
        "python3 with websockets and protobuf is needed: bash tests/peers/setup.sh"
    );
    "python3"
}

fn start_view(ns: &mut Namespace, extra: &[&str]) -> u16 {
    let mut child = Command::new(STAIRCTL)
        .args(["view", "--bind", "127.0.0.1:0", "--transform-hz", "1000"])
        .args(extra)
        // The refusals the tests provoke are counted from the server's events either way; the
        // thousands of lines they would log are left out of the test's output.
        .env("STAIR_LOG", "warn,foxglove::websocket::connected_client=off")
        .env(PREFIX_ENV, &ns.ipc.prefix)
        .env(CONFIG_DIR_ENV, config_dir().root())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    ns.children.push(child);
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let port = line
        .strip_prefix("serving ws://127.0.0.1:")
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no port in {line:?}"));
    // Its stdout passed on (the summary at the end), so the view never blocks on a full pipe.
    std::thread::spawn(move || {
        for l in stdout.lines().map_while(Result::ok) {
            eprintln!("view: {l}");
        }
    });
    port
}

fn heartbeat(process: &str, pid: u32, state: ProcessState) -> Heartbeat {
    Heartbeat {
        process: FixedName::new(process),
        pid,
        state,
        ..Heartbeat::default()
    }
}

/// A scan whose ranges say which beam they are (beam i at 1 + i mm), beam 3 with no echo.
fn scan() -> LaserScan {
    let mut s = LaserScan {
        count: 181,
        start_angle_rad: -std::f32::consts::FRAC_PI_2,
        resolution_rad: std::f32::consts::PI / 180.0,
        max_range_mm: 8000,
        ..LaserScan::zeroed()
    };
    for i in 0..181 {
        s.ranges_mm[i] = 1000 + i as u16;
    }
    s.ranges_mm[3] = LaserScan::NO_ECHO_MM;
    s
}

#[test]
fn a_python_foxglove_client_decodes_the_scan_the_transform_and_the_logs() {
    let python = python_with_peers();
    let mut ns = Namespace::new("view");
    let port = start_view(&mut ns, &[]);

    let mut client = Command::new(python)
        .arg(root().join("tests/peers/foxglove_client.py"))
        .arg(format!("ws://127.0.0.1:{port}"))
        .args(["--topic", "sensors/scan/foxglove", "--topic", "transforms"])
        .args([
            "--topic",
            "estimator/attitude",
            "--topic",
            "log",
            "--topic",
            "view/status",
        ])
        .args(["--count", "3", "--timeout-s", "20", "--malformed", "4"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = client.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    ns.children.push(client);

    let rt = Runtime::observer("view-test-pub", &ns.ipc).unwrap();
    let scans = rt.publisher(&topics::LASER_SCAN).unwrap();
    let attitude = rt.publisher(&topics::ATTITUDE).unwrap();
    let heartbeats = rt.publisher(&topics::HEARTBEAT).unwrap();
    wait_connected(&scans, "the view");
    wait_connected(&attitude, "the view");
    wait_connected(&heartbeats, "the view");
    let (yaw, pitch) = (0.3f64, 0.2f64);
    let q = JplQuat::from_yaw_pitch_roll(yaw, pitch, 0.0);
    let att = AttitudeEstimate {
        q_jpl: [q.v.x, q.v.y, q.v.z, q.w],
        heading_rad: yaw,
        pitch_rad: pitch,
        ..AttitudeEstimate::zeroed()
    };
    // Publishing starts once the client has subscribed, so it sees the first heartbeat's event.
    let mut lines = Vec::new();
    let subscribed = Instant::now() + Duration::from_secs(20);
    while !lines
        .iter()
        .any(|l: &String| l.contains("\"subscribed\"") && l.contains("\"log\""))
    {
        assert!(
            Instant::now() < subscribed,
            "the client never subscribed: {lines:#?}"
        );
        if let Ok(l) = rx.recv_timeout(Duration::from_millis(100)) {
            lines.push(l);
        }
    }
    let end = Instant::now() + Duration::from_secs(20);
    let mut i = 0u32;
    let status = loop {
        if let Some(s) = ns.children[1].try_wait().unwrap() {
            break s;
        }
        if Instant::now() > end {
            let got: Vec<String> = rx.try_iter().collect();
            // SAFETY: kill with our child's pid and a valid signal number.
            unsafe { libc::kill(ns.children[0].id() as i32, libc::SIGINT) };
            std::thread::sleep(Duration::from_secs(2));
            panic!("the client never had its messages; it printed {got:#?}");
        }
        let now = clock::monotonic_ns();
        scans.send(Stamp::sensor(now), &scan()).unwrap();
        attitude.send(Stamp::sensor(now), &att).unwrap();
        // The estimator is seen, goes active, then restarts under a new pid: three log events.
        let (pid, state) = match i / 10 {
            0 => (100, ProcessState::INACTIVE),
            1 => (100, ProcessState::ACTIVE),
            _ => (200, ProcessState::ACTIVE),
        };
        heartbeats
            .send(Stamp::sensor(now), &heartbeat("estimator", pid, state))
            .unwrap();
        i += 1;
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "client: {status}");
    lines.extend(rx.try_iter());
    let mut by_topic: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    let mut statuses = 0;
    for l in &lines {
        let v: Value = serde_json::from_str(l).unwrap();
        if v.get("subscribed").is_some() {
            continue;
        }
        if v.get("status").is_some() {
            statuses += 1;
            continue;
        }
        by_topic
            .entry(v["topic"].as_str().unwrap().into())
            .or_default()
            .push(v);
    }
    // The malformed messages were refused with an error status each it could parse as a
    // request, and the connection kept serving.
    assert!(statuses >= 1, "no status for the malformed messages: {lines:#?}");

    let s = &by_topic["sensors/scan/foxglove"][0];
    assert_eq!(s["schema"], "foxglove.LaserScan");
    let ranges = s["message"]["ranges"].as_array().unwrap();
    assert_eq!(ranges.len(), 181);
    assert_eq!(ranges[0].as_f64(), Some(1.0));
    assert_eq!(ranges[180].as_f64(), Some(1.18));
    assert_eq!(ranges[3], "Infinity", "no echo is no range");
    assert_eq!(s["message"]["frame_id"], "laser");

    let tf = &by_topic["transforms"][0];
    assert_eq!(tf["schema"], "foxglove.FrameTransforms");
    let body = &tf["message"]["transforms"][0];
    assert_eq!(
        (body["parent_frame_id"].as_str(), body["child_frame_id"].as_str()),
        (Some("stairs"), Some("base_link"))
    );
    let r = &body["rotation"];
    let get = |k: &str| r[k].as_f64().unwrap_or(0.0);
    let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        get("w"),
        get("x"),
        get("y"),
        get("z"),
    ));
    let fwd = rot * nalgebra::Vector3::x();
    assert!(
        (fwd.z - pitch.sin()).abs() < 1e-9 && (fwd.y.atan2(fwd.x) - yaw).abs() < 1e-9,
        "{fwd:?}"
    );
    // Foxglove shows wall-clock time: the stamp is this year, not the machine's uptime.
    let stamp = body["timestamp"].as_str().unwrap();
    assert!(stamp.starts_with("20") && !stamp.starts_with("1970"), "{stamp}");

    let a = &by_topic["estimator/attitude"][0];
    assert_eq!(a["schema"], "stair.AttitudeEstimate");
    assert_eq!(a["message"]["heading_rad"].as_f64(), Some(yaw));

    let logs: Vec<(&str, &str)> = by_topic["log"]
        .iter()
        .map(|l| {
            (
                l["message"]["level"].as_str().unwrap_or(""),
                l["message"]["message"].as_str().unwrap(),
            )
        })
        .collect();
    assert!(logs[0].1.starts_with("seen: pid 100"), "{logs:?}");
    assert!(logs[1].1 == "inactive -> active", "{logs:?}");
    assert!(logs[2].1.starts_with("restarted: pid 100 -> 200"), "{logs:?}");
    // The server refused the four malformed messages, and the view counted them.
    let status = &by_topic["view/status"].last().unwrap()["message"];
    assert!(status["client_messages_refused"].as_u64() >= Some(4), "{status}");
    assert_eq!(status["clients"], 1, "{status}");
    assert_eq!(status["samples_lost"], 0, "{status}");

    // foxglove.Log's levels, by the names protobuf's runtime gives them.
    assert_eq!(
        (logs[0].0, logs[1].0, logs[2].0),
        ("INFO", "INFO", "ERROR"),
        "{logs:?}"
    );
}

fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap()
}

fn client(python: &str, port: u16, args: &[&str]) -> Command {
    let mut c = Command::new(python);
    c.arg(root().join("tests/peers/foxglove_client.py"))
        .arg(format!("ws://127.0.0.1:{port}"))
        .args(args)
        .stdout(Stdio::piped());
    c
}

/// A client on a dead link and a client flooding subscriptions, beside one that reads: the
/// reader keeps getting scans, the view's memory stays bounded by its backlog, and the refusals
/// and the full outbox are counted.
#[test]
fn a_stalled_client_and_a_subscription_flood_neither_block_nor_grow_the_view() {
    let python = python_with_peers();
    let mut ns = Namespace::new("vslow");
    // Every camera frame served, 64 messages queued per client: at most ~20 MB held for one
    // stalled client.
    let port = start_view(&mut ns, &["--camera-every", "1", "--backlog", "64"]);
    let view_pid = ns.children[0].id();

    let rt = Runtime::observer("view-slow-pub", &ns.ipc).unwrap();
    let camera = rt.publisher(&topics::CAMERA).unwrap();
    let scans = rt.publisher(&topics::LASER_SCAN).unwrap();
    wait_connected(&camera, "the view");
    wait_connected(&scans, "the view");
    let publish = |n: u32| {
        for i in 0..n {
            let mut f = camera.loan().unwrap();
            f.width = 640;
            f.height = 480;
            f.frame_number = i;
            f.pixels.fill(i as u8);
            let now = clock::monotonic_ns();
            camera.publish(f, Stamp::sensor(now)).unwrap();
            scans.send(Stamp::sensor(now), &scan()).unwrap();
            std::thread::sleep(Duration::from_millis(33));
        }
    };

    let mut stalled = client(python, port, &["--stall", "--timeout-s", "120"])
        .spawn()
        .unwrap();
    let mut out = BufReader::new(stalled.stdout.take().unwrap());
    ns.children.push(stalled);
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    assert!(line.contains("subscribed"), "{line}");
    publish(30);
    let rss_stalled = rss_kib(view_pid);

    // The flood, then a reader: 3 s of scans (about 90) and the view's status.
    let flooder = client(python, port, &["--topic", "view/status", "--flood", "20000"])
        .args(["--count", "2", "--timeout-s", "30"])
        // It prints a status line per refusal: into a pipe nobody reads, it would block.
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    ns.children.push(flooder);
    // The reader's lines go to a file: a pipe nobody drains until the end would stall it too.
    let dir = tempfile::tempdir().unwrap();
    let reader_out = dir.path().join("reader.jsonl");
    let reader = client(
        python,
        port,
        &["--topic", "sensors/scan/foxglove", "--topic", "view/status"],
    )
    .args(["--count", "3", "--timeout-s", "60"])
    .stdout(std::fs::File::create(&reader_out).unwrap())
    .spawn()
    .unwrap();
    ns.children.push(reader);
    let end = Instant::now() + Duration::from_secs(20);
    while ns.children[3].try_wait().unwrap().is_none() {
        assert!(
            Instant::now() < end,
            "the reader was starved: {}",
            std::fs::read_to_string(&reader_out).unwrap()
        );
        publish(10);
    }
    publish(60);
    let rss_after = rss_kib(view_pid);

    let status = ns.children.pop().unwrap().wait().unwrap();
    assert!(status.success(), "reader: {status}");
    let lines = std::fs::read_to_string(&reader_out).unwrap();
    let statuses: Vec<Value> = lines
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(|v| v["topic"] == "view/status")
        .map(|v| v["message"].clone())
        .collect();
    let scans_read = lines
        .lines()
        .filter(|l| l.contains("\"sensors/scan/foxglove\""))
        .count();
    assert!(scans_read >= 3, "{lines}");
    let last = statuses.last().unwrap();
    // Half the flood names channels that do not exist: each is refused with an error status and
    // counted. (Once more error statuses are queued for the flooder than its connection holds,
    // the server drops it; whether that happens before the reader is done depends on the
    // scheduler, so it is not asserted. The flooder is killed with the namespace.)
    assert!(last["client_messages_refused"].as_u64() > Some(16), "{last}");
    assert!(last["outbox_full_reports"].as_u64() >= Some(1), "{last}");
    // Bounded: the stalled client's backlog (64 frames of 300 KB) and the flood leave the view
    // well under 100 MB more than it held once the stalled client's queue had filled.
    assert!(
        rss_after < rss_stalled + 100 * 1024,
        "the view grew from {rss_stalled} KiB to {rss_after} KiB"
    );
    eprintln!("view RSS: {rss_stalled} KiB with a stalled client, {rss_after} KiB after the flood; {last}");
}
