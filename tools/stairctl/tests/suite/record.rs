//! `stairctl record` end to end: a real recorder process in a private iceoryx2 namespace, samples
//! published from this test, Ctrl-C, and the MCAP file read back as Foxglove would.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read as _};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use shm_types::{GyroSample, TiltSample, topics};
use stair_config::ipc::PREFIX_ENV;
use stair_config::locate::CONFIG_DIR_ENV;
use stair_runtime::{Runtime, Stamp, clock};

use crate::common;

use common::{Namespace, config_dir, wait_connected};

const STAIRCTL: &str = env!("CARGO_BIN_EXE_stairctl");

#[test]
fn records_published_samples_until_ctrl_c_and_foxglove_can_read_them() {
    let mut ns = Namespace::new("rec");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.mcap");

    let child = Command::new(STAIRCTL)
        .args(["record", file.to_str().unwrap(), "--camera-every", "2"])
        .env(PREFIX_ENV, &ns.ipc.prefix)
        .env(CONFIG_DIR_ENV, config_dir().root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    ns.children.push(child);
    // Subscribing to every topic takes a while (two iceoryx2 services each); the recorder says
    // when it has.
    let started = Instant::now();
    let mut stderr = BufReader::new(ns.children[0].stderr.take().unwrap());
    let mut ready = String::new();
    stderr.read_line(&mut ready).unwrap();
    assert!(ready.starts_with("recording to"), "{ready}");
    eprintln!("recorder ready after {:?}", started.elapsed());

    let rt = Runtime::observer("record-test-pub", &ns.ipc).unwrap();
    let gyro = rt.publisher(&topics::GYRO).unwrap();
    let tilt = rt.publisher(&topics::TILT).unwrap();
    let camera = rt.publisher(&topics::CAMERA).unwrap();
    wait_connected(&gyro, "the recorder");
    wait_connected(&tilt, "the recorder");
    wait_connected(&camera, "the recorder");

    let mut sent_gyro = Vec::new();
    for i in 0..50u32 {
        let g = GyroSample {
            rates_rad_s: [0.001 * f64::from(i), -0.5, 1.0 / 3.0],
            board_seq: 1000 + i,
            flags: i % 2,
        };
        gyro.send(Stamp::sensor(clock::monotonic_ns()), &g).unwrap();
        sent_gyro.push(g);
        if i % 2 == 0 && i < 40 {
            let t = TiltSample {
                pitch_rad: 0.01 * f64::from(i),
                valid: 1,
                ..TiltSample::default()
            };
            tilt.send(Stamp::sensor(clock::monotonic_ns()), &t).unwrap();
        }
        // Paced so that each subscriber buffer (gyro 8, tilt 4) covers 40 ms without a poll.
        std::thread::sleep(Duration::from_millis(5));
    }
    // Camera frames: one buffered per reader, so paced well apart.
    for i in 0..6u8 {
        let mut f = camera.loan().unwrap();
        f.width = 640;
        f.height = 480;
        f.frame_number = u32::from(i);
        f.pixels.fill(i * 40);
        camera.publish(f, Stamp::sensor(clock::monotonic_ns())).unwrap();
        std::thread::sleep(Duration::from_millis(60));
    }
    std::thread::sleep(Duration::from_millis(100));

    let child = &mut ns.children[0];
    // SAFETY: kill with our child's pid and a valid signal number.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let end = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < end, "stairctl record did not stop on SIGINT");
        std::thread::sleep(Duration::from_millis(10));
    };
    let out = ns.children.pop().unwrap().wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let mut err = String::new();
    stderr.read_to_string(&mut err).unwrap();
    assert!(status.success(), "{status}: {err}");
    assert!(
        stdout.contains("sensors/gyro") && stdout.contains("sensors/image"),
        "{stdout}"
    );

    let gyro_row: Vec<&str> = stdout
        .lines()
        .find(|l| l.starts_with("sensors/gyro "))
        .unwrap()
        .split_whitespace()
        .collect();
    // received, written, decimated, lost, rejected
    assert_eq!(gyro_row[1..], ["50", "50", "0", "0", "0"], "{stdout}");

    let bytes = std::fs::read(&file).unwrap();
    // The summary (written by `finish`, so Ctrl-C ended the file properly) lists every topic
    // that carried a message, in its own schema or Foxglove's.
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary section");
    let channels: BTreeMap<&str, (&str, &str)> = summary
        .channels
        .values()
        .map(|c| {
            (
                c.topic.as_str(),
                (
                    c.schema.as_ref().map_or("", |s| s.name.as_str()),
                    c.message_encoding.as_str(),
                ),
            )
        })
        .collect();
    assert_eq!(channels["sensors/gyro"], ("stair.GyroSample", "json"));
    assert_eq!(channels["sensors/tilt"], ("stair.TiltSample", "json"));
    assert_eq!(channels["sensors/image"], ("foxglove.RawImage", "protobuf"));

    // The offset between the clocks, as a metadata record.
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == "stair.clock")
        .expect("the stair.clock metadata record");
    let clock = mcap::read::metadata(&bytes, index).unwrap();
    let offset: i128 = clock.metadata["unix_minus_monotonic_ns"].parse().unwrap();

    let mut by_topic: BTreeMap<String, Vec<mcap::Message>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        by_topic.entry(m.channel.topic.clone()).or_default().push(m);
    }
    let counts: BTreeMap<&str, usize> = by_topic.iter().map(|(k, v)| (k.as_str(), v.len())).collect();
    assert_eq!(counts.get("sensors/gyro"), Some(&50), "{counts:?}");
    assert_eq!(counts.get("sensors/tilt"), Some(&20), "{counts:?}");
    // Every 2nd of 6 frames.
    assert_eq!(counts.get("sensors/image"), Some(&3), "{counts:?}");

    for (m, sent) in by_topic["sensors/gyro"].iter().zip(&sent_gyro) {
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        assert_eq!(v["board_seq"], sent.board_seq);
        assert_eq!(v["flags"], sent.flags);
        let rates: Vec<f64> = serde_json::from_value(v["rates_rad_s"].clone()).unwrap();
        // Written exactly (shortest round-trip form); serde_json's default parser may be 1 ulp off.
        for (got, want) in rates.iter().zip(sent.rates_rad_s) {
            assert!(
                (got - want).abs() <= f64::EPSILON * want.abs(),
                "{rates:?} vs {:?}",
                sent.rates_rad_s
            );
        }
        // Wall-clock log times: the monotonic publish stamp moved by the recorded offset.
        let published = v["header"]["published_ns"].as_u64().unwrap();
        assert_eq!(i128::from(m.log_time), i128::from(published) + offset);
        assert!(
            m.log_time > 1_700_000_000_000_000_000,
            "a date after 2023: {}",
            m.log_time
        );
    }
    for (m, expected_level) in by_topic["sensors/image"].iter().zip([0u8, 80, 160]) {
        let f = <foxglove::messages::RawImage as foxglove::Decode>::decode(&m.data[..]).unwrap();
        assert_eq!((f.width, f.height, f.encoding.as_str()), (640, 480, "mono8"));
        assert_eq!(f.data.len(), 640 * 480);
        assert!(f.data.iter().all(|&p| p == expected_level));
    }
}
