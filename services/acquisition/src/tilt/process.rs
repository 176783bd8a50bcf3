//! The tilt process (`acq-tilt`): bring the TCM2 up, publish every word with pitch and roll on
//! `sensors/tilt` stamped when it was measured (its line's end less its time on the line), and bring
//! it up again when the stream is lost (the loop: [`crate::serial_process`]).

use std::path::Path;
use std::time::Duration;

use shm_types::topics;
use stair_runtime::{Runtime, Stamp, Telemetry};

use super::{Tcm2Driver, TiltError, TiltSettings, TimedWord, to_message};
use crate::housekeeping::CounterMirror;
use crate::serial::Idle;
use crate::serial_process::{self, Failure, SerialSensor};

impl SerialSensor for Tcm2Driver {
    type Settings = TiltSettings;
    type Sample = TimedWord;
    type Error = TiltError;
    const NAME: &'static str = "TCM2";

    fn open(device: &Path, settings: TiltSettings) -> Result<Self, TiltError> {
        Tcm2Driver::open(device, settings)
    }

    fn bring_up(&mut self, idle: Idle<'_>) -> Result<(), TiltError> {
        Tcm2Driver::bring_up(self, idle)
    }

    fn poll(&mut self, max_wait: Duration) -> Result<Option<TimedWord>, TiltError> {
        self.poll_word(max_wait)
    }

    fn failure(e: &TiltError) -> Failure<'_> {
        match e {
            TiltError::Interrupted => Failure::Interrupted,
            TiltError::Serial(e) => Failure::Line(e),
            _ => Failure::Device,
        }
    }

    fn mirror_counters(&self, mirror: &mut CounterMirror, t: &mut Telemetry) {
        let c = self.counters();
        let p = &c.parser;
        mirror.set(t, "sentences", p.sentences_ok);
        mirror.set(t, "checksum_errors", p.checksum_errors);
        mirror.set(t, "malformed", p.malformed + p.garbled + p.truncated);
        mirror.set(t, "resyncs", p.resyncs);
        mirror.set(t, "bytes_skipped", p.bytes_skipped);
        mirror.set(t, "timeouts", c.stream_timeouts);
        mirror.set(t, "bringups", c.bringups);
        mirror.set(t, "no_tilt_fields", c.no_tilt);
    }

    fn stop(&mut self) {
        let _ = self.halt();
    }
}

/// Run until a termination signal.
pub fn run(rt: &Runtime, device: &Path, settings: &TiltSettings) -> anyhow::Result<()> {
    let publisher = rt.publisher(&topics::TILT)?;
    serial_process::run::<Tcm2Driver>(rt, device, settings, |w| {
        if let Some(msg) = to_message(&w.word) {
            if msg.valid == 0 {
                rt.telemetry().count("tilt_invalid", 1);
            }
            publisher.send(Stamp::sensor(w.t_ns), &msg)?;
        }
        Ok(())
    })
}
