//! The laser process (`acq-laser`): bring the LMS-200 up, publish every scan on `sensors/scan`
//! stamped when it was taken (its telegram's last byte less its time on the line), and bring it up
//! again whenever the stream is lost.

use std::path::Path;
use std::time::Duration;

use shm_types::{ProcessState, topics};
use stair_runtime::{Runtime, Stamp};
use tracing::{info, warn};

use super::{LaserError, LaserSettings, Lms200Driver, to_message};
use crate::housekeeping::{CounterMirror, Housekeeping};

/// How long to wait before retrying a bring-up that failed (the scanner may still be booting).
const RETRY: Duration = Duration::from_millis(200);

/// Run until a termination signal.
pub fn run(rt: &Runtime, device: &Path, settings: &LaserSettings) -> anyhow::Result<()> {
    let publisher = rt.publisher(&topics::LASER_SCAN)?;
    let mut hk = Housekeeping::new(rt);
    let mut mirror = CounterMirror::default();
    let mut driver: Option<Lms200Driver> = None;
    let mut streaming = false;
    let mut ever_streamed = false;
    rt.set_state(ProcessState::STARTING);
    while hk.tick() {
        let d = match driver.as_mut() {
            Some(d) => d,
            None => match Lms200Driver::open(device, settings.clone()) {
                Ok(d) => driver.insert(d),
                Err(e) => {
                    warn!(device = %device.display(), "cannot open the laser's line: {e}");
                    pause(&mut hk, RETRY);
                    continue;
                }
            },
        };
        if !streaming {
            rt.set_state(if ever_streamed {
                ProcessState::DEGRADED
            } else {
                ProcessState::STARTING
            });
            match d.bring_up(&mut || hk.tick()) {
                Ok(()) => {
                    info!(baud = d.baud(), "LMS-200 streaming");
                    streaming = true;
                    ever_streamed = true;
                    rt.set_state(ProcessState::ACTIVE);
                }
                Err(LaserError::Interrupted) => break,
                Err(LaserError::Serial(e)) => {
                    warn!("laser line failed: {e}; reopening");
                    driver = None;
                }
                Err(e) => {
                    warn!("LMS-200 bring-up failed: {e}; retrying");
                    rt.telemetry().count("bringup_failures", 1);
                    pause(&mut hk, RETRY);
                }
            }
            continue;
        }
        match d.poll_scan(Duration::from_millis(20)) {
            Ok(Some(s)) => match to_message(&s.scan, settings, d.format()) {
                Ok(msg) => publisher.send(Stamp::sensor(s.t_ns), &msg)?,
                Err(e) => {
                    rt.telemetry().reject("scan_refused");
                    warn!("scan refused: {e}");
                }
            },
            Ok(None) => {}
            Err(LaserError::Serial(e)) => {
                warn!("laser line failed: {e}; reopening");
                driver = None;
                streaming = false;
                continue;
            }
            Err(e) => {
                warn!("{e}: resynchronising by a new bring-up");
                streaming = false;
            }
        }
        let c = d.counters();
        let mut t = rt.telemetry();
        mirror.set(&mut t, "telegrams", c.parser.telegrams_ok);
        mirror.set(&mut t, "crc_errors", c.parser.crc_errors);
        mirror.set(&mut t, "resyncs", c.parser.resyncs);
        mirror.set(&mut t, "bytes_skipped", c.parser.bytes_skipped);
        mirror.set(&mut t, "timeouts", c.stream_timeouts);
        mirror.set(&mut t, "bringups", c.bringups);
        mirror.set(&mut t, "scan_rejected", c.rejected);
    }
    if let Some(d) = driver.as_mut() {
        // Leave the scanner quiet for whoever opens the line next.
        let _ = d.stop_stream(&mut || true);
    }
    Ok(())
}

/// Sleep `d` in short steps, keeping the heartbeat going.
pub(crate) fn pause(hk: &mut Housekeeping<'_>, d: Duration) {
    let steps = (d.as_millis() / 10).max(1);
    for _ in 0..steps {
        if !hk.tick() {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}
