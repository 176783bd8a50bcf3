//! The LMS-200 and TCM2 drivers against the simulator's device emulators on pseudo-terminals,
//! through real serial I/O (termios, rates, timeouts), and against the real recorded bytes.

use std::path::Path;
use std::time::{Duration, Instant};

use acquisition::AcquisitionConfig;
use acquisition::laser::{self, LaserError, Lms200Driver};
use acquisition::tilt::{self, Tcm2Driver, TiltError};
use stair_config::robot::RobotModel;
use stair_protocols::lms200::{Lms200Event, Lms200Parser, LmsReply, RangeFormat, RangeUnit};
use stairsim::devices::lms200::{LaserInput, Lms200Device, LmsMode};
use stairsim::devices::shell::PtyDevice;
use stairsim::devices::tcm2::{Tcm2Device, Tcm2Input, Tcm2Params};
use stairsim::devices::{Chunk, SerialDevice};

fn config() -> (RobotModel, AcquisitionConfig) {
    let dir = stair_config::ConfigDir::at(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config"));
    (
        dir.load("robot.toml").unwrap(),
        dir.load("acquisition.toml").unwrap(),
    )
}

fn laser_settings() -> laser::LaserSettings {
    let (robot, acq) = config();
    let mut s = laser::settings(&robot.sensors.laser, &acq.laser).unwrap();
    s.stream_timeout = Duration::from_millis(500);
    s
}

fn ramp() -> LaserInput {
    LaserInput {
        ranges_mm: (0..361).map(|i| 1000 + 7 * i as u16).collect(),
        resolution_cdeg: 50,
    }
}

fn keep_going() -> impl FnMut() -> bool {
    || true
}

/// Scans until `n` arrived or `timeout` passed, with their times.
fn scans(d: &mut Lms200Driver, n: usize, timeout: Duration) -> Vec<laser::TimedScan> {
    let end = Instant::now() + timeout;
    let mut got = Vec::new();
    while got.len() < n && Instant::now() < end {
        match d.poll_scan(Duration::from_millis(20)) {
            Ok(Some(s)) => got.push(s),
            Ok(None) => {}
            Err(e) => panic!("{e}"),
        }
    }
    got
}

#[test]
fn lms200_bring_up_stream_garble_dropout_and_recovery() {
    let mut device = Lms200Device::new();
    device.set_input(ramp());
    let pty = PtyDevice::spawn(device, 1).unwrap();
    let settings = laser_settings();
    let mut d = Lms200Driver::open(pty.path(), settings.clone()).unwrap();
    d.bring_up(&mut keep_going()).unwrap();
    {
        let l = pty.line();
        assert_eq!(l.device.mode(), LmsMode::Streaming);
        assert_eq!(l.device.baud(), 38_400);
        assert_eq!(l.device.variant(), (180, 50));
        assert_eq!(l.device.units(), Some(RangeUnit::Millimetre));
    }
    assert_eq!(d.baud(), 38_400);
    let got = scans(&mut d, 4, Duration::from_secs(3));
    assert_eq!(got.len(), 4);
    for s in &got {
        assert_eq!(s.scan.ranges_mm, ramp().ranges_mm);
        let msg = laser::to_message(&s.scan, &settings, d.format()).unwrap();
        assert_eq!(msg.count, 361);
    }
    // A scan is stamped when it was taken, its telegram's 190.6 ms on the line before it was read.
    let next = scans(&mut d, 1, Duration::from_secs(1));
    let read_ns = stair_runtime::clock::monotonic_ns();
    let stamp_age_ms = (read_ns - next[0].t_ns) as f64 / 1e6;
    assert!((185.0..260.0).contains(&stamp_age_ms), "{stamp_age_ms} ms");
    // 732 bytes at 38400 baud: 190.6 ms per scan.
    let mean_ms = (got[3].t_ns - got[0].t_ns) as f64 / 3.0 / 1e6;
    println!("LMS-200 scan period over the pty at 38400 baud: {mean_ms:.1} ms");
    assert!((170.0..300.0).contains(&mean_ms), "{mean_ms} ms");

    // Garbled bytes: the parser resynchronises, and no damaged scan gets through.
    pty.line().tx_faults.garble_probability = 0.0005;
    let got = scans(&mut d, 8, Duration::from_secs(4));
    pty.line().tx_faults.clear();
    assert!(got.len() >= 4, "{} scans", got.len());
    assert!(got.iter().all(|s| s.scan.ranges_mm == ramp().ranges_mm));
    let c = d.counters();
    assert!(c.parser.crc_errors > 0 && c.parser.resyncs > 0, "{c:?}");
    println!(
        "garbled: {} CRC errors, {} resyncs, {} bytes skipped",
        c.parser.crc_errors, c.parser.resyncs, c.parser.bytes_skipped
    );

    // The scanner disappears: a stream timeout, then (back again) a new bring-up without a restart.
    pty.line().dropout = true;
    let start = Instant::now();
    let err = loop {
        match d.poll_scan(Duration::from_millis(20)) {
            Err(e) => break e,
            Ok(_) => assert!(start.elapsed() < Duration::from_secs(3)),
        }
    };
    assert!(matches!(err, LaserError::StreamTimeout(_)), "{err}");
    pty.line().dropout = false;
    // It was power-cycled meanwhile: 9600 baud, values on request, centimetres.
    pty.line().device.power_cycle();
    d.bring_up(&mut keep_going()).unwrap();
    assert_eq!(scans(&mut d, 2, Duration::from_secs(2)).len(), 2);
    assert_eq!(d.counters().bringups, 2);
    assert_eq!(d.counters().stream_timeouts, 1);
}

#[test]
fn lms200_a_restarted_driver_finds_the_scanner_still_streaming_at_38400() {
    let mut device = Lms200Device::new();
    device.set_input(ramp());
    let pty = PtyDevice::spawn(device, 2).unwrap();
    let mut first = Lms200Driver::open(pty.path(), laser_settings()).unwrap();
    first.bring_up(&mut keep_going()).unwrap();
    drop(first); // killed: the LMS keeps streaming at 38400
    let mut second = Lms200Driver::open(pty.path(), laser_settings()).unwrap();
    second.bring_up(&mut keep_going()).unwrap();
    assert_eq!(scans(&mut second, 2, Duration::from_secs(2)).len(), 2);
    assert_eq!(second.baud(), 38_400);
    assert_eq!(second.counters().bringups, 1);
}

/// Sends recorded bytes over and over, split in odd pieces, whatever the host says.
struct Replay {
    bytes: Vec<u8>,
    at: usize,
    baud: u32,
}

impl SerialDevice for Replay {
    fn receive(&mut self, _bytes: &[u8], _now_ns: u64) {}
    fn transmit(&mut self, _now_ns: u64, line_idle: bool) -> Option<Chunk> {
        if !line_idle {
            return None;
        }
        let n = 37.min(self.bytes.len() - self.at);
        let chunk = self.bytes[self.at..self.at + n].to_vec();
        self.at = (self.at + n) % self.bytes.len();
        Some(Chunk {
            bytes: chunk,
            baud: self.baud,
        })
    }
    fn baud(&self) -> u32 {
        self.baud
    }
}

fn shared_data(rel: &str) -> Vec<u8> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn lms200_the_real_732_byte_telegram_through_the_driver() {
    let real = shared_data("sick/usick_sim361.bin");
    // Garbage and a cut-off telegram before it, as a driver meets a line it joins mid-stream.
    let mut stream = vec![0x55, 0x02, 0x80, 0xD6];
    stream.extend_from_slice(&real[..300]);
    stream.extend_from_slice(&real);
    let pty = PtyDevice::spawn(
        Replay {
            bytes: stream,
            at: 0,
            baud: 9600,
        },
        3,
    )
    .unwrap();
    let mut settings = laser_settings();
    settings.stream_timeout = Duration::from_secs(5);
    let mut d = Lms200Driver::open(pty.path(), settings).unwrap();
    let got = scans(&mut d, 2, Duration::from_secs(5));
    assert_eq!(got.len(), 2);
    let Some(Lms200Event::Telegram(t)) = Lms200Parser::for_replies().push(&real).next() else {
        panic!()
    };
    let LmsReply::Scan(expected) = LmsReply::decode(&t.payload, RangeFormat::Bits13).unwrap() else {
        panic!()
    };
    assert_eq!(got[0].scan, expected);
    assert_eq!(got[0].scan.ranges_mm.len(), 361);
    assert!(d.counters().parser.resyncs >= 1);
}

fn tilt_settings() -> tilt::TiltSettings {
    let (robot, acq) = config();
    let mut s = tilt::settings(&robot.sensors.tilt, &acq.tilt);
    s.stream_timeout = Duration::from_millis(500);
    s
}

fn words(d: &mut Tcm2Driver, n: usize, timeout: Duration) -> Vec<tilt::TimedWord> {
    let end = Instant::now() + timeout;
    let mut got = Vec::new();
    while got.len() < n && Instant::now() < end {
        match d.poll_word(Duration::from_millis(20)) {
            Ok(Some(w)) => got.push(w),
            Ok(None) => {}
            Err(e) => panic!("{e}"),
        }
    }
    got
}

#[test]
fn tcm2_bring_up_stream_out_of_range_and_recovery() {
    let mut device = Tcm2Device::new(Tcm2Params::default());
    device.set_input(Tcm2Input {
        pitch_deg: 31.25,
        roll_deg: -4.5,
        ..Tcm2Input::default()
    });
    let pty = PtyDevice::spawn(device, 4).unwrap();
    let mut d = Tcm2Driver::open(pty.path(), tilt_settings()).unwrap();
    d.bring_up(&mut keep_going()).unwrap();
    let got = words(&mut d, 5, Duration::from_secs(3));
    assert_eq!(got.len(), 5);
    assert!(pty.line().device.is_continuous());
    assert_eq!(pty.line().device.rate_hz(), 8);
    let s = tilt::to_message(&got[0].word).unwrap();
    assert!(
        (s.pitch_rad.to_degrees() - 31.2).abs() < 0.051 && s.valid == 1,
        "{s:?}"
    );
    let period_ms = (got[4].t_ns - got[0].t_ns) as f64 / 4.0 / 1e6;
    println!("TCM2 word period over the pty: {period_ms:.1} ms (8 Hz)");
    // The device paces at 8 Hz; a loaded machine can only make the reader late, never early.
    assert!((100.0..250.0).contains(&period_ms), "{period_ms}");

    pty.line().device.set_input(Tcm2Input {
        pitch_deg: 55.0,
        ..Tcm2Input::default()
    });
    let w = words(&mut d, 2, Duration::from_secs(2));
    let s = tilt::to_message(&w[1].word).unwrap();
    assert_eq!((s.valid, s.error_code), (0, 2), "E002: tilt out of range");

    pty.line().tx_faults.garble_probability = 0.01;
    let _ = words(&mut d, 8, Duration::from_secs(2));
    pty.line().tx_faults.clear();
    assert!(
        d.counters().parser.checksum_errors + d.counters().parser.malformed + d.counters().parser.garbled > 0
    );

    pty.line().dropout = true;
    let start = Instant::now();
    let err = loop {
        match d.poll_word(Duration::from_millis(20)) {
            Err(e) => break e,
            Ok(_) => assert!(start.elapsed() < Duration::from_secs(3)),
        }
    };
    assert!(matches!(err, TiltError::StreamTimeout(_)));
    pty.line().dropout = false;
    d.bring_up(&mut keep_going()).unwrap();
    assert_eq!(words(&mut d, 2, Duration::from_secs(2)).len(), 2);
}

#[test]
fn tcm2_the_manual_vectors_through_the_driver() {
    let text = String::from_utf8(shared_data("tcm2/test_vectors.txt")).unwrap();
    let mut stream = Vec::new();
    for line in text.lines().filter(|l| l.starts_with('$')) {
        stream.extend_from_slice(line.split_whitespace().next().unwrap().as_bytes());
        stream.extend_from_slice(b"\r\n");
    }
    let pty = PtyDevice::spawn(
        Replay {
            bytes: stream,
            at: 0,
            baud: 9600,
        },
        5,
    )
    .unwrap();
    let mut d = Tcm2Driver::open(pty.path(), tilt_settings()).unwrap();
    let got = words(&mut d, 1, Duration::from_secs(3));
    let w = &got[0].word;
    assert_eq!((w.pitch_deg, w.roll_deg), (Some(28.4), Some(-12.4)));
    assert!(
        d.counters().no_tilt <= 3,
        "heading-only words are counted, not published"
    );
}
