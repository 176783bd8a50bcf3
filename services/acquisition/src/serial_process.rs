//! The loop of a process that owns one serial sensor (`acq-laser`, `acq-tilt`): open the line,
//! bring the device up, publish what it streams, and start over from whichever step failed, with
//! the heartbeat kept going throughout (the loop blocks on the line, not on the runtime's WaitSet).
//!
//! The process is STARTING until the first stream, ACTIVE while streaming, and DEGRADED while it
//! brings a lost stream back.

use std::path::Path;
use std::time::Duration;

use shm_types::ProcessState;
use stair_runtime::{Runtime, Telemetry};
use tracing::{info, warn};

use crate::housekeeping::{CounterMirror, Housekeeping};
use crate::serial::{Idle, SerialError};

/// How long to wait before retrying an open or a bring-up that failed (the device may still be
/// booting).
const RETRY: Duration = Duration::from_millis(200);
/// The longest a poll of the stream blocks, so the heartbeat stays on time.
const POLL: Duration = Duration::from_millis(20);

/// How a driver's error is handled.
#[derive(Debug)]
pub enum Failure<'a> {
    /// A termination signal arrived during the bring-up.
    Interrupted,
    /// The line itself failed: reopen it.
    Line(&'a SerialError),
    /// The device misbehaved: bring it up again.
    Device,
}

/// What the loop needs of a serial sensor's driver.
pub trait SerialSensor: Sized {
    type Settings: Clone;
    type Sample;
    type Error: std::fmt::Display;
    /// The device's name in the log.
    const NAME: &'static str;

    fn open(device: &Path, settings: Self::Settings) -> Result<Self, Self::Error>;
    fn bring_up(&mut self, idle: Idle<'_>) -> Result<(), Self::Error>;
    /// The next sample, waiting up to `max_wait`.
    fn poll(&mut self, max_wait: Duration) -> Result<Option<Self::Sample>, Self::Error>;
    fn failure(e: &Self::Error) -> Failure<'_>;
    /// Bring the heartbeat's counters up to the driver's running totals.
    fn mirror_counters(&self, mirror: &mut CounterMirror, t: &mut Telemetry);
    /// Leave the device quiet for whoever opens the line next (best effort).
    fn stop(&mut self);
}

/// Run until a termination signal, handing each sample to `publish`.
pub fn run<S: SerialSensor>(
    rt: &Runtime,
    device: &Path,
    settings: &S::Settings,
    mut publish: impl FnMut(S::Sample) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut hk = Housekeeping::new(rt);
    let mut mirror = CounterMirror::default();
    let mut driver: Option<S> = None;
    let mut streaming = false;
    let mut ever_streamed = false;
    rt.set_state(ProcessState::STARTING);
    while hk.tick() {
        let d = match driver.as_mut() {
            Some(d) => d,
            None => match S::open(device, settings.clone()) {
                Ok(d) => driver.insert(d),
                Err(e) => {
                    warn!(device = %device.display(), "cannot open the {}'s line: {e}", S::NAME);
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
                    info!("{} streaming", S::NAME);
                    streaming = true;
                    ever_streamed = true;
                    rt.set_state(ProcessState::ACTIVE);
                }
                Err(e) => match S::failure(&e) {
                    Failure::Interrupted => break,
                    Failure::Line(e) => {
                        warn!("{} line failed: {e}; reopening", S::NAME);
                        driver = None;
                    }
                    Failure::Device => {
                        warn!("{} bring-up failed: {e}; retrying", S::NAME);
                        rt.telemetry().count("bringup_failures", 1);
                        pause(&mut hk, RETRY);
                    }
                },
            }
            continue;
        }
        match d.poll(POLL) {
            Ok(Some(sample)) => publish(sample)?,
            Ok(None) => {}
            Err(e) => match S::failure(&e) {
                Failure::Line(e) => {
                    warn!("{} line failed: {e}; reopening", S::NAME);
                    driver = None;
                    streaming = false;
                    continue;
                }
                Failure::Interrupted | Failure::Device => {
                    warn!("{e}: resynchronising by a new bring-up");
                    streaming = false;
                }
            },
        }
        d.mirror_counters(&mut mirror, &mut rt.telemetry());
    }
    if let Some(d) = driver.as_mut() {
        d.stop();
    }
    Ok(())
}

/// Sleep `d` in short steps, keeping the heartbeat going.
fn pause(hk: &mut Housekeeping<'_>, d: Duration) {
    let steps = (d.as_millis() / 10).max(1);
    for _ in 0..steps {
        if !hk.tick() {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}
