//! The tilt process (`acq-tilt`): bring the TCM2 up, publish every word with pitch and roll on
//! `sensors/tilt` stamped when it was measured (its line's end less its time on the line), and bring
//! it up again when the stream is lost.

use std::path::Path;
use std::time::Duration;

use shm_types::{ProcessState, topics};
use stair_runtime::{Runtime, Stamp};
use tracing::{info, warn};

use super::{Tcm2Driver, TiltError, TiltSettings, to_message};
use crate::housekeeping::{CounterMirror, Housekeeping};
use crate::laser::process::pause;

const RETRY: Duration = Duration::from_millis(200);

/// Run until a termination signal.
pub fn run(rt: &Runtime, device: &Path, settings: &TiltSettings) -> anyhow::Result<()> {
    let publisher = rt.publisher(&topics::TILT)?;
    let mut hk = Housekeeping::new(rt);
    let mut mirror = CounterMirror::default();
    let mut driver: Option<Tcm2Driver> = None;
    let mut streaming = false;
    let mut ever_streamed = false;
    rt.set_state(ProcessState::STARTING);
    while hk.tick() {
        let d = match driver.as_mut() {
            Some(d) => d,
            None => match Tcm2Driver::open(device, settings.clone()) {
                Ok(d) => driver.insert(d),
                Err(e) => {
                    warn!(device = %device.display(), "cannot open the TCM2's line: {e}");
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
                    info!("TCM2 streaming");
                    streaming = true;
                    ever_streamed = true;
                    rt.set_state(ProcessState::ACTIVE);
                }
                Err(TiltError::Interrupted) => break,
                Err(TiltError::Serial(e)) => {
                    warn!("TCM2 line failed: {e}; reopening");
                    driver = None;
                }
                Err(e) => {
                    warn!("TCM2 bring-up failed: {e}; retrying");
                    rt.telemetry().count("bringup_failures", 1);
                    pause(&mut hk, RETRY);
                }
            }
            continue;
        }
        match d.poll_word(Duration::from_millis(20)) {
            Ok(Some(w)) => {
                if let Some(msg) = to_message(&w.word) {
                    if msg.valid == 0 {
                        rt.telemetry().count("tilt_invalid", 1);
                    }
                    publisher.send(Stamp::sensor(w.t_ns), &msg)?;
                }
            }
            Ok(None) => {}
            Err(TiltError::Serial(e)) => {
                warn!("TCM2 line failed: {e}; reopening");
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
        mirror.set(&mut t, "sentences", c.parser.sentences_ok);
        mirror.set(&mut t, "checksum_errors", c.parser.checksum_errors);
        mirror.set(
            &mut t,
            "malformed",
            c.parser.malformed + c.parser.garbled + c.parser.truncated,
        );
        mirror.set(&mut t, "resyncs", c.parser.resyncs);
        mirror.set(&mut t, "bytes_skipped", c.parser.bytes_skipped);
        mirror.set(&mut t, "timeouts", c.stream_timeouts);
        mirror.set(&mut t, "bringups", c.bringups);
        mirror.set(&mut t, "no_tilt_fields", c.no_tilt);
    }
    if let Some(d) = driver.as_mut() {
        let _ = d.halt();
    }
    Ok(())
}
