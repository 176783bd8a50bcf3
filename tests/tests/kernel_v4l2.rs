//! `acq-camera` against real V4L2 drivers, in the virtual machine whose stock kernel has them
//! (`tests/vm`; this machine's kernel has no V4L2). Each test needs a node named by the harness and
//! is skipped, with a printed reason, when it is not set:
//!
//! * `STAIR_TEST_V4L2_CAPTURE=/dev/videoX`: vivid's capture node (streams 640x480 GREY);
//! * `STAIR_TEST_V4L2_LOOP=/dev/videoY`: a v4l2loopback node (`exclusive_caps=0`), written by the
//!   simulator's own sink (`stairsim::realtime::camera_sink`) and read by `acq-camera`.
//!
//! Run them one at a time (`--test-threads 1`): the loop tests share one node, whose format stays
//! fixed while anyone holds it open. Timeouts are generous: the guest is emulated, ~16x slower.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use shm_types::{CameraFrame, FRAME_HEIGHT, FRAME_WIDTH, Header, Heartbeat, ProcessState, topics};
use stair_runtime::{Runtime, RuntimeOptions, Subscriber, clock};
use stairsim::realtime::camera_sink::{self, V4l2Sink};
use system_tests::{Namespace, binary, config_dir, copy_tree, eventually};

/// The node a test needs, or `None` (and the skip printed) where the harness did not set it.
fn node(var: &str) -> Option<PathBuf> {
    match std::env::var_os(var) {
        Some(v) if !v.is_empty() => Some(PathBuf::from(v)),
        _ => {
            println!("skipped: {var} not set");
            None
        }
    }
}

/// A copy of the project's configuration with `[camera] source = "v4l2"` and `device`.
fn camera_config(tag: &str, device: &Path) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kernel_v4l2_{}_{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    copy_tree(config_dir().root(), &dir);
    let file = dir.join("acquisition.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    let patched = text
        .replacen("source = \"sim\"", "source = \"v4l2\"", 1)
        .replacen(
            "device = \"/dev/video0\"",
            &format!("device = \"{}\"", device.display()),
            1,
        );
    assert_ne!(text, patched, "acquisition.toml [camera] has source and device");
    std::fs::write(&file, patched).unwrap();
    dir
}

/// What a test keeps of a published frame.
#[derive(Debug, Clone, Copy)]
struct Seen {
    width: u32,
    height: u32,
    frame_number: u32,
    header: Header,
    /// The written pattern it is, unchanged ([`which_pattern`]).
    pattern: Option<u8>,
    head: [u8; 8],
}

/// `acq-camera` on `device` in its own namespace, and a reader of its frames and heartbeats.
struct Camera {
    ns: Namespace,
    /// The node the subscribers live on.
    _rt: Runtime,
    frames: Subscriber<CameraFrame>,
    heartbeats: Subscriber<Heartbeat>,
    last: Option<Heartbeat>,
    config: PathBuf,
}

impl Camera {
    fn start(tag: &str, device: &Path) -> Self {
        let ns = Namespace::new(tag);
        let config = camera_config(tag, device);
        let rt = Runtime::start("test-camera-reader", &ns.ipc, RuntimeOptions::default()).unwrap();
        let frames = rt.subscriber(&topics::CAMERA, None).unwrap();
        let heartbeats = rt.subscriber(&topics::HEARTBEAT, None).unwrap();
        let mut cam = Self {
            ns,
            _rt: rt,
            frames,
            heartbeats,
            last: None,
            config,
        };
        let mut cmd = cam.ns.command(binary("acquisition"));
        cmd.args(["--bus", "camera"])
            .env("STAIR_CONFIG_DIR", &cam.config)
            .env("STAIR_LOG", "info");
        cam.ns.spawn(cmd);
        cam
    }

    /// The newest heartbeat of acq-camera (kept across calls).
    fn heartbeat(&mut self) -> Option<Heartbeat> {
        while let Some(h) = self.heartbeats.receive().unwrap() {
            if h.process.as_str() == "acq-camera" {
                self.last = Some(*h);
            }
        }
        self.last
    }

    fn counter(&mut self, name: &str) -> u64 {
        self.heartbeat().map_or(0, |h| h.counter(name))
    }

    fn counters(&mut self) -> String {
        self.heartbeat().map_or("no heartbeat".into(), |h| {
            let list: Vec<String> = h
                .counters
                .iter()
                .filter(|c| !c.name.is_empty())
                .map(|c| format!("{}={}", c.name.as_str(), c.value))
                .collect();
            format!(
                "state {:?} in {} out {} rejected {} deadline misses {} [{}]",
                h.state,
                h.samples_in,
                h.samples_out,
                h.rejected,
                h.deadline_misses,
                list.join(" ")
            )
        })
    }

    /// Up to `n` frames, waiting at most `timeout`; only what the tests check is kept (a subscriber
    /// may borrow only a few shared-memory samples at once).
    fn frames(&mut self, n: usize, timeout: Duration) -> Vec<Seen> {
        let end = Instant::now() + timeout;
        let mut out = Vec::new();
        while out.len() < n && Instant::now() < end {
            match self.frames.receive().unwrap() {
                Some(f) => out.push(Seen {
                    width: f.width,
                    height: f.height,
                    frame_number: f.frame_number,
                    header: *f.header(),
                    pattern: which_pattern(&f),
                    head: f.pixels[..8].try_into().unwrap(),
                }),
                None => std::thread::sleep(Duration::from_millis(5)),
            }
            let _ = self.heartbeat();
        }
        out
    }

    /// The process still runs (it must never exit for a device's sake).
    fn alive(&mut self) -> bool {
        self.ns.child(0).try_wait().unwrap().is_none()
    }

    /// Stop it and return its log.
    fn stop(mut self) -> String {
        self.ns.signal(0, libc::SIGTERM);
        let (_, err, _) = self.ns.wait(0, Duration::from_secs(30)).unwrap_or_default();
        let _ = std::fs::remove_dir_all(&self.config);
        err
    }
}

/// The test pattern `offset` as an 8-bit 640x480 image: (7x + 3y + offset) mod 256.
fn pattern(offset: u8) -> Vec<u8> {
    (0..FRAME_WIDTH * FRAME_HEIGHT)
        .map(|i| ((7 * (i % FRAME_WIDTH) + 3 * (i / FRAME_WIDTH) + offset as usize) % 256) as u8)
        .collect()
}

/// A writer thread on the loop node: frame k is `pattern(k)` in the given format, at ~30 Hz.
struct Writer {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<u64>>,
}

impl Writer {
    fn start(node: &Path, width: u32, height: u32, fourcc: u32) -> Self {
        let mut sink = V4l2Sink::open_format(node, width, height, fourcc)
            .unwrap_or_else(|e| panic!("writer on {}: {e}", node.display()));
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut k: u8 = 0;
            let (w, h) = (width as usize, height as usize);
            while !flag.load(Ordering::Relaxed) {
                let luma: Vec<u8> = (0..w * h)
                    .map(|i| ((7 * (i % w) + 3 * (i / w) + k as usize) % 256) as u8)
                    .collect();
                let bytes = if fourcc == camera_sink::YUYV {
                    // Chroma bytes 0x00 / 0xFF, so a capture that kept them could not pass.
                    luma.iter()
                        .enumerate()
                        .flat_map(|(i, &y)| [y, if i % 2 == 0 { 0x00 } else { 0xFF }])
                        .collect()
                } else {
                    luma
                };
                sink.write(&bytes).expect("loop node write");
                k = k.wrapping_add(1);
                std::thread::sleep(Duration::from_millis(33));
            }
            sink.stats.written
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }

    /// Stop writing and close the node; the frames written.
    fn stop(mut self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap()
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Every published frame is one of the written patterns, unchanged: `Some(offset)`.
fn which_pattern(frame: &CameraFrame) -> Option<u8> {
    let offset = frame.pixels[0];
    (frame.pixels[..] == pattern(offset)[..]).then_some(offset)
}

#[test]
fn acq_camera_captures_vivid_with_monotonic_driver_timestamps() {
    let Some(dev) = node("STAIR_TEST_V4L2_CAPTURE") else {
        return;
    };
    let mut cam = Camera::start("vivid", &dev);
    let frames = cam.frames(10, Duration::from_secs(90));
    let now = clock::monotonic_ns();
    let summary = cam.counters();
    println!("vivid {}: {} frames; {summary}", dev.display(), frames.len());
    assert!(
        frames.len() >= 5,
        "only {} frames from vivid; {summary}",
        frames.len()
    );
    let mut prev: Option<(u64, u32)> = None;
    for f in &frames {
        assert_eq!((f.width, f.height), (640, 480));
        let h = &f.header;
        assert!(h.acquired_ns <= h.published_ns, "acquired after published: {h:?}");
        assert!(h.acquired_ns <= now, "acquired in the future: {h:?}");
        assert!(
            now - h.acquired_ns < 60_000_000_000,
            "not a CLOCK_MONOTONIC stamp of this run: {} ns before now",
            now - h.acquired_ns
        );
        if let Some((t, seq)) = prev {
            assert!(h.acquired_ns > t, "stamps increase");
            assert!(f.frame_number > seq, "the driver's sequence increases");
        }
        prev = Some((h.acquired_ns, f.frame_number));
    }
    assert_eq!(
        cam.counter("time_from_dequeue"),
        0,
        "vivid stamps its buffers with CLOCK_MONOTONIC: {summary}"
    );
    assert!(cam.alive());
    let log = cam.stop();
    assert!(log.contains("streaming"), "{log}");
}

#[test]
fn the_loop_publishes_the_written_frames_unchanged() {
    let Some(dev) = node("STAIR_TEST_V4L2_LOOP") else {
        return;
    };
    let writer = Writer::start(&dev, 640, 480, camera_sink::GREY);
    let mut cam = Camera::start("loop", &dev);
    let frames = cam.frames(10, Duration::from_secs(90));
    let summary = cam.counters();
    println!("loop {}: {} frames; {summary}", dev.display(), frames.len());
    assert!(
        frames.len() >= 5,
        "{} frames through the loop; {summary}",
        frames.len()
    );
    for f in &frames {
        assert!(
            f.pattern.is_some(),
            "frame {} is not a written pattern (first bytes {:?})",
            f.frame_number,
            f.head
        );
    }
    println!(
        "written {}, time_from_dequeue {} (v4l2loopback 0.12 does not flag its stamps monotonic)",
        writer.stop(),
        cam.counter("time_from_dequeue")
    );
    cam.stop();
}

#[test]
fn yuyv_is_reduced_to_luma() {
    let Some(dev) = node("STAIR_TEST_V4L2_LOOP") else {
        return;
    };
    let writer = Writer::start(&dev, 640, 480, camera_sink::YUYV);
    let mut cam = Camera::start("yuyv", &dev);
    let frames = cam.frames(5, Duration::from_secs(90));
    let summary = cam.counters();
    assert!(frames.len() >= 3, "{} YUYV frames; {summary}", frames.len());
    for f in &frames {
        assert!(
            f.pattern.is_some(),
            "frame {} is not the written luma (first bytes {:?})",
            f.frame_number,
            f.head
        );
    }
    writer.stop();
    let log = cam.stop();
    assert!(log.contains("YUYV"), "negotiated YUYV: {log}");
}

#[test]
fn a_wrong_size_is_refused_and_counted_never_published() {
    let Some(dev) = node("STAIR_TEST_V4L2_LOOP") else {
        return;
    };
    let writer = Writer::start(&dev, 320, 240, camera_sink::GREY);
    let mut cam = Camera::start("size", &dev);
    assert!(
        eventually(Duration::from_secs(60), || cam.counter("format_size") >= 2),
        "the 320x240 format refused repeatedly: {}",
        cam.counters()
    );
    let frames = cam.frames(1, Duration::from_secs(2));
    assert!(frames.is_empty(), "a 320x240 frame was published");
    let h = cam.heartbeat().unwrap();
    assert_eq!(h.state, ProcessState::STARTING, "{}", cam.counters());
    assert_eq!(h.samples_out, 0);
    assert!(cam.alive());
    println!("wrong size: {}", cam.counters());
    writer.stop();
    let log = cam.stop();
    assert!(log.contains("320x240"), "{log}");
}

#[test]
fn a_missing_then_stalled_device_is_reopened_with_the_heartbeat_going_on() {
    let Some(dev) = node("STAIR_TEST_V4L2_LOOP") else {
        return;
    };
    // The node acq-camera is told to open does not exist yet.
    let link = std::env::temp_dir().join(format!("kernel_v4l2_{}_video", std::process::id()));
    let _ = std::fs::remove_file(&link);
    let mut cam = Camera::start("vanish", &link);
    assert!(
        eventually(Duration::from_secs(60), || cam.counter("open_failed") >= 3),
        "retries opening the missing node: {}",
        cam.counters()
    );
    let h = cam.heartbeat().expect("heartbeats while the node is missing");
    assert_eq!(h.state, ProcessState::STARTING);
    assert!(cam.alive(), "never exits for a missing device");

    // The node appears: streaming within the backoff (2 s at most) and the start-up.
    std::os::unix::fs::symlink(&dev, &link).unwrap();
    let writer = Writer::start(&dev, 640, 480, camera_sink::GREY);
    let t0 = Instant::now();
    assert!(
        !cam.frames(3, Duration::from_secs(60)).is_empty(),
        "frames once the node exists: {}",
        cam.counters()
    );
    println!("node appeared: first frame after {:?}", t0.elapsed());

    // The writer stops: no frames (DEGRADED), then the stream is taken as stalled and the node
    // reopened with backoff (v4l2loopback refuses a reader until a writer is back).
    writer.stop();
    assert!(
        eventually(Duration::from_secs(60), || cam
            .heartbeat()
            .is_some_and(|h| h.state == ProcessState::DEGRADED)),
        "degraded while no frames come: {}",
        cam.counters()
    );
    assert!(
        eventually(Duration::from_secs(60), || cam.counter("device_io") >= 2),
        "the stalled stream closed and reopened: {}",
        cam.counters()
    );
    let opened = cam.counter("opened");
    let writer = Writer::start(&dev, 640, 480, camera_sink::GREY);
    let t1 = Instant::now();
    let back = cam.frames(3, Duration::from_secs(60));
    println!(
        "stalled and back: frames {} after {:?}, opened {} -> {}; {}",
        back.len(),
        t1.elapsed(),
        opened,
        cam.counter("opened"),
        cam.counters()
    );
    assert!(!back.is_empty(), "frames again after the stall");
    assert!(cam.counter("opened") > opened, "streaming from a reopened node");
    assert!(
        eventually(Duration::from_secs(30), || cam
            .heartbeat()
            .is_some_and(|h| h.state == ProcessState::ACTIVE)),
        "{}",
        cam.counters()
    );
    assert!(cam.alive());
    writer.stop();
    cam.stop();
    let _ = std::fs::remove_file(&link);
}

/// Needs no V4L2 at all, so it runs on every machine: a node that never appears.
#[test]
fn a_missing_node_is_retried_with_backoff_and_the_heartbeat_going_on() {
    let missing = std::env::temp_dir().join(format!("kernel_v4l2_{}_never", std::process::id()));
    let mut cam = Camera::start("missing", &missing);
    assert!(
        eventually(Duration::from_secs(30), || cam.counter("open_failed") >= 3),
        "retries opening the missing node: {}",
        cam.counters()
    );
    let h = cam.heartbeat().expect("heartbeats while the node is missing");
    assert_eq!(h.state, ProcessState::STARTING);
    assert_eq!(h.samples_out, 0);
    assert!(cam.alive(), "never exits for a missing device");
    let log = cam.stop();
    // One warning for the kind of failure, not one per retry.
    assert_eq!(log.matches("reopening with backoff").count(), 1, "{log}");
}
