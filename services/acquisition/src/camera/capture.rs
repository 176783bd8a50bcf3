//! `source = "v4l2"`: the process loop over a V4L2 capture node. Open and negotiate, stream, and
//! on any failure (a missing node, a refused format, ENODEV or EIO, a stream that stalls) close
//! the node and open it again after a backoff; the heartbeat goes on throughout, and the process
//! never exits for a device's sake. STARTING until the first frame, ACTIVE while frames come,
//! DEGRADED while a frame is overdue or the device is being reopened.
//!
//! The loop sleeps in `poll(2)` on the V4L2 fd (at most [`POLL`], for the heartbeat), so a frame
//! is published as soon as the driver completes it. It does not sleep in the runtime's WaitSet,
//! which attaches only iceoryx2 listeners; [`Housekeeping`] keeps the heartbeat, latency snapshots
//! and signal handling going instead, as in the serial processes.
//!
//! Counters in the heartbeat: `frames_dropped` (sequence gaps), `time_from_dequeue` (frames whose
//! driver timestamp was not CLOCK_MONOTONIC, stamped at dequeue instead), `time_ahead` (a
//! monotonic stamp later than the dequeue, clamped to it), `opened`, `frame_overdue`,
//! and as rejections the reason a device or frame was refused (`open_failed`, `format_size`,
//! `format_pixel`, `device_gone`, `device_io`, `stalled`, `frame_short`, `frame_error`, ...).

use std::path::PathBuf;
use std::time::Duration;

use shm_types::{FRAME_HEIGHT, FRAME_WIDTH, ProcessState, topics};
use stair_runtime::{Publisher, Runtime, Stamp, clock};
use tracing::{info, warn};

use super::format::{self, Backoff, SequenceGaps, TimeSource};
use super::v4l2::{Capture, CaptureError, Frame};
use crate::config::CameraParams;
use crate::housekeeping::Housekeeping;
use shm_types::CameraFrame;

/// The longest the loop sleeps in `poll(2)` before it looks at the heartbeat again.
const POLL: Duration = Duration::from_millis(20);

/// What the capture loop needs from `[camera]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub device: PathBuf,
    pub buffers: u32,
    /// The frame rate asked of the driver (robot.toml `[sensors.camera] rate_hz`).
    pub rate_hz: f64,
    pub frame_deadline: Duration,
    pub stall_timeout: Duration,
    pub backoff_initial: Duration,
    pub backoff_max: Duration,
}

impl Settings {
    pub fn from_params(p: &CameraParams, rate_hz: f64, device: Option<&str>) -> Self {
        Self {
            device: PathBuf::from(device.unwrap_or(&p.device)),
            buffers: p.buffers,
            rate_hz,
            frame_deadline: p.frame_deadline(),
            stall_timeout: Duration::from_millis(p.stall_timeout_ms),
            backoff_initial: Duration::from_millis(p.backoff_initial_ms),
            backoff_max: Duration::from_millis(p.backoff_max_ms),
        }
    }
}

/// Run until a termination signal.
pub fn run(rt: &Runtime, s: &Settings) -> anyhow::Result<()> {
    let publisher = rt.publisher(&topics::CAMERA)?;
    let mut hk = Housekeeping::new(rt);
    let mut backoff = Backoff::new(s.backoff_initial, s.backoff_max);
    let mut streamed = false;
    let mut last_reason = "";
    rt.set_state(ProcessState::STARTING);
    while hk.tick() {
        let failure = match Capture::open(&s.device, s.buffers, Some(s.rate_hz)) {
            Ok(mut cap) => {
                let f = cap.format();
                info!(
                    device = %s.device.display(),
                    driver = cap.info().driver,
                    format = format::fourcc_name(f.pixelformat),
                    stride = f.bytesperline,
                    buffers = cap.buffer_count(),
                    interval = ?cap.frame_interval(),
                    "streaming"
                );
                rt.telemetry().count("opened", 1);
                last_reason = "";
                match stream(rt, &mut hk, &mut cap, &publisher, s, &mut streamed, &mut backoff)? {
                    None => break,
                    Some(e) => e,
                }
            }
            Err(e) => e,
        };
        let reason = failure.reason();
        rt.telemetry().reject(reason);
        // One line per kind of failure, not one per retry.
        if reason != last_reason {
            warn!(device = %s.device.display(), "{failure}: {}; reopening with backoff", source_text(&failure));
            last_reason = reason;
        }
        rt.set_state(if streamed {
            ProcessState::DEGRADED
        } else {
            ProcessState::STARTING
        });
        if !sleep(&mut hk, backoff.fail()) {
            break;
        }
    }
    Ok(())
}

fn source_text(e: &CaptureError) -> String {
    std::error::Error::source(e)
        .map(|s| s.to_string())
        .unwrap_or_default()
}

/// Sleep `d` with the heartbeat going; `false` if a termination signal came.
fn sleep(hk: &mut Housekeeping<'_>, d: Duration) -> bool {
    let until = clock::monotonic_ns() + d.as_nanos() as u64;
    loop {
        if !hk.tick() {
            return false;
        }
        let now = clock::monotonic_ns();
        if now >= until {
            return true;
        }
        std::thread::sleep(Duration::from_nanos(until - now).min(POLL));
    }
}

/// Stream until the device fails (`Some(why)`) or a termination signal (`None`).
fn stream(
    rt: &Runtime,
    hk: &mut Housekeeping<'_>,
    cap: &mut Capture,
    publisher: &Publisher<CameraFrame>,
    s: &Settings,
    streamed: &mut bool,
    backoff: &mut Backoff,
) -> anyhow::Result<Option<CaptureError>> {
    let mut gaps = SequenceGaps::default();
    let mut last_frame_ns = clock::monotonic_ns();
    let mut overdue = false;
    let layout = cap.layout();
    loop {
        if !hk.tick() {
            return Ok(None);
        }
        match cap.wait(POLL) {
            Ok(true) => {}
            Ok(false) => {}
            Err(e) => return Ok(Some(e)),
        }
        loop {
            let published = cap.dequeue(|frame| publish(rt, publisher, &layout, &mut gaps, frame));
            match published {
                Ok(None) => break,
                Ok(Some(outcome)) => {
                    if outcome? {
                        last_frame_ns = clock::monotonic_ns();
                        overdue = false;
                        *streamed = true;
                        backoff.reset();
                        rt.set_state(ProcessState::ACTIVE);
                    }
                }
                Err(e) => return Ok(Some(e)),
            }
        }
        let silent = Duration::from_nanos(clock::monotonic_ns().saturating_sub(last_frame_ns));
        if silent > s.frame_deadline && !overdue {
            overdue = true;
            rt.telemetry().count("frame_overdue", 1);
            rt.telemetry().deadline_misses += 1;
            if *streamed {
                rt.set_state(ProcessState::DEGRADED);
            }
        }
        if silent > s.stall_timeout {
            return Ok(Some(CaptureError::Io {
                op: "stalled: no frame within stall_timeout_ms",
                err: std::io::Error::from(std::io::ErrorKind::TimedOut),
            }));
        }
    }
}

/// Publish one dequeued buffer: `Ok(true)` if published, `Ok(false)` if refused (counted).
fn publish(
    rt: &Runtime,
    publisher: &Publisher<CameraFrame>,
    layout: &format::Layout,
    gaps: &mut SequenceGaps,
    frame: &Frame<'_>,
) -> anyhow::Result<bool> {
    // The driver's stamps and the dequeue time are machine time; the stack's are world time (the
    // same at a real-time factor of 1).
    rt.telemetry().cycle_start_ns = clock::from_machine_ns(frame.dequeued_ns);
    rt.telemetry().samples_in += 1;
    let dropped = gaps.observe(frame.sequence);
    if dropped > 0 {
        rt.telemetry().count("frames_dropped", u64::from(dropped));
    }
    let outcome = (|| {
        if frame.flags & format::BUF_FLAG_ERROR != 0 {
            rt.telemetry().reject(format::FrameRejection::Corrupted.reason());
            return Ok(false);
        }
        let mut out = publisher.loan()?;
        if let Err(e) = format::copy_luma(layout, frame.data, &mut out.pixels) {
            rt.telemetry().reject(e.reason());
            return Ok(false);
        }
        out.width = FRAME_WIDTH as u32;
        out.height = FRAME_HEIGHT as u32;
        out.frame_number = frame.sequence;
        let (acquired, source) =
            format::acquired_ns(frame.flags, frame.tv_sec, frame.tv_usec, frame.dequeued_ns);
        match source {
            TimeSource::Driver => {}
            TimeSource::Dequeue => rt.telemetry().count("time_from_dequeue", 1),
            TimeSource::DriverAhead => rt.telemetry().count("time_ahead", 1),
        }
        publisher.publish(out, Stamp::sensor(clock::from_machine_ns(acquired)))?;
        Ok(true)
    })();
    rt.telemetry().cycle_start_ns = 0;
    outcome
}
