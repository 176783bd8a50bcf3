//! The laser process (`acq-laser`): bring the LMS-200 up, publish every scan on `sensors/scan`
//! stamped when it was taken (its telegram's last byte less its time on the line), and bring it up
//! again whenever the stream is lost (the loop: [`crate::serial_process`]).

use std::path::Path;
use std::time::Duration;

use shm_types::topics;
use stair_protocols::lms200::RangeFormat;
use stair_runtime::{Runtime, Stamp, Telemetry};
use tracing::warn;

use super::{LaserError, LaserSettings, Lms200Driver, TimedScan, to_message};
use crate::housekeeping::CounterMirror;
use crate::serial::Idle;
use crate::serial_process::{self, Failure, SerialSensor};

impl SerialSensor for Lms200Driver {
    type Settings = LaserSettings;
    /// A scan and the range format it was decoded with.
    type Sample = (TimedScan, RangeFormat);
    type Error = LaserError;
    const NAME: &'static str = "LMS-200";

    fn open(device: &Path, settings: LaserSettings) -> Result<Self, LaserError> {
        Lms200Driver::open(device, settings)
    }

    fn bring_up(&mut self, idle: Idle<'_>) -> Result<(), LaserError> {
        Lms200Driver::bring_up(self, idle)
    }

    fn poll(&mut self, max_wait: Duration) -> Result<Option<Self::Sample>, LaserError> {
        Ok(self.poll_scan(max_wait)?.map(|s| (s, self.format())))
    }

    fn failure(e: &LaserError) -> Failure<'_> {
        match e {
            LaserError::Interrupted => Failure::Interrupted,
            LaserError::Serial(e) => Failure::Line(e),
            _ => Failure::Device,
        }
    }

    fn mirror_counters(&self, mirror: &mut CounterMirror, t: &mut Telemetry) {
        let c = self.counters();
        mirror.set(t, "telegrams", c.parser.telegrams_ok);
        mirror.set(t, "crc_errors", c.parser.crc_errors);
        mirror.set(t, "resyncs", c.parser.resyncs);
        mirror.set(t, "bytes_skipped", c.parser.bytes_skipped);
        mirror.set(t, "timeouts", c.stream_timeouts);
        mirror.set(t, "bringups", c.bringups);
        mirror.set(t, "scan_rejected", c.rejected);
    }

    fn stop(&mut self) {
        let _ = self.stop_stream(&mut || true);
    }
}

/// Run until a termination signal.
pub fn run(rt: &Runtime, device: &Path, settings: &LaserSettings) -> anyhow::Result<()> {
    let publisher = rt.publisher(&topics::LASER_SCAN)?;
    serial_process::run::<Lms200Driver>(rt, device, settings, |(s, format)| {
        match to_message(&s.scan, settings, format) {
            Ok(msg) => publisher.send(Stamp::sensor(s.t_ns), &msg)?,
            Err(e) => {
                rt.telemetry().reject("scan_refused");
                warn!("scan refused: {e}");
            }
        }
        Ok(())
    })
}
