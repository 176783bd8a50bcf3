//! The PNI TCM2 driver: halt, configure, start continuous output, then parse output words.
//!
//! Bring-up: `h` (the TCM2 may be streaming since power-on; what it still sends is drained), then
//! `sp=<rate>`, `sdo=t` (standard output words), `ep=e`, `er=e` (pitch and roll on), each
//! confirmed by its `:` response, then `go`. Output words go through `stair_protocols`' line
//! parser, which checks the checksum and every field and resynchronises on the next `$`. No valid
//! word for the stream timeout is reported, and the process runs the bring-up again.

use std::path::Path;
use std::time::Duration;

use stair_protocols::tcm2::{
    OutputField, OutputFormat, OutputWord, Tcm2Command, Tcm2Counters, Tcm2Event, Tcm2Parser, Tcm2Response,
};
use stair_runtime::clock;

use crate::serial::{Idle, SerialError, SerialLine, line_time_ns};

/// What the driver asks of the TCM2 and how long it waits.
#[derive(Debug, Clone, PartialEq)]
pub struct TiltSettings {
    pub baud: u32,
    /// Output rate, Hz (the TCM2 sends at most 8 words per second).
    pub rate_hz: u8,
    pub response_timeout: Duration,
    pub stream_timeout: Duration,
    pub retries: u32,
}

/// Why the driver gave up on an operation.
#[derive(Debug, thiserror::Error)]
pub enum TiltError {
    #[error(transparent)]
    Serial(#[from] SerialError),
    #[error("no response to `{0}`")]
    NoResponse(String),
    #[error("`{command}` refused with E{code:03X}")]
    Refused { command: String, code: u16 },
    #[error("no valid output word for {0:?}")]
    StreamTimeout(Duration),
    #[error("interrupted")]
    Interrupted,
}

/// Everything the driver counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TiltCounters {
    pub parser: Tcm2Counters,
    /// Words handed out.
    pub words: u64,
    /// Valid words without both pitch and roll (fields disabled on the device).
    pub no_tilt: u64,
    pub stream_timeouts: u64,
    pub bringups: u64,
}

/// An output word and when it was measured (CLOCK_MONOTONIC ns): when its line ended, less the
/// sentence's time on the line.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedWord {
    pub word: OutputWord,
    pub t_ns: u64,
}

const SLICE: Duration = Duration::from_millis(20);

/// The driver of one TCM2 on one serial line.
#[derive(Debug)]
pub struct Tcm2Driver {
    line: SerialLine,
    settings: TiltSettings,
    parser: Tcm2Parser,
    counters: TiltCounters,
    last_word_ns: u64,
    buf: Vec<u8>,
}

impl Tcm2Driver {
    pub fn open(path: &Path, settings: TiltSettings) -> Result<Self, TiltError> {
        Ok(Self {
            line: SerialLine::open(path, settings.baud)?,
            settings,
            parser: Tcm2Parser::new(),
            counters: TiltCounters::default(),
            last_word_ns: clock::monotonic_ns(),
            buf: vec![0; 1024],
        })
    }

    pub fn counters(&self) -> TiltCounters {
        TiltCounters {
            parser: self.parser.counters(),
            ..self.counters
        }
    }

    /// Read for `d`, keeping nothing (output still in flight after `h`).
    fn drain(&mut self, d: Duration, idle: Idle<'_>) -> Result<(), TiltError> {
        let start = clock::monotonic_ns();
        while clock::monotonic_ns() - start < d.as_nanos() as u64 {
            if !idle() {
                return Err(TiltError::Interrupted);
            }
            let n = self.line.read_some(&mut self.buf, SLICE)?;
            let _ = self.parser.push(&self.buf[..n]).count();
        }
        Ok(())
    }

    /// Send `command` and wait for its `:` response.
    fn command(&mut self, command: Tcm2Command, idle: Idle<'_>) -> Result<Tcm2Response, TiltError> {
        for _ in 0..=self.settings.retries {
            self.line.write_all(&command.encode())?;
            let start = clock::monotonic_ns();
            while clock::monotonic_ns() - start < self.settings.response_timeout.as_nanos() as u64 {
                if !idle() {
                    return Err(TiltError::Interrupted);
                }
                let n = self.line.read_some(&mut self.buf, SLICE)?;
                let events: Vec<_> = self.parser.push(&self.buf[..n]).collect();
                for e in events {
                    if let Tcm2Event::Response(r) = e {
                        if let Tcm2Response::Error(code) = r {
                            return Err(TiltError::Refused {
                                command: command.text(),
                                code: code.0,
                            });
                        }
                        return Ok(r);
                    }
                }
            }
        }
        Err(TiltError::NoResponse(command.text()))
    }

    /// Halt, configure and start the output; see the module documentation.
    pub fn bring_up(&mut self, idle: Idle<'_>) -> Result<(), TiltError> {
        self.counters.bringups += 1;
        self.line.write_all(&Tcm2Command::Halt.encode())?;
        // A word in flight at 9600 baud takes up to 60 ms; its end is what remains.
        self.drain(Duration::from_millis(100), idle)?;
        self.line.clear_input()?;
        for c in [
            Tcm2Command::SampleRate(self.settings.rate_hz.clamp(1, 8)),
            Tcm2Command::SetOutputFormat(OutputFormat::Standard),
            Tcm2Command::Enable(OutputField::Pitch, true),
            Tcm2Command::Enable(OutputField::Roll, true),
        ] {
            self.command(c, idle)?;
        }
        self.line.write_all(&Tcm2Command::Go.encode())?;
        self.last_word_ns = clock::monotonic_ns();
        Ok(())
    }

    /// Wait up to `max_wait` for the next output word with pitch and roll. `Ok(None)`: nothing yet;
    /// `Err(StreamTimeout)`: nothing valid for the stream timeout (run the bring-up again).
    pub fn poll_word(&mut self, max_wait: Duration) -> Result<Option<TimedWord>, TiltError> {
        let n = self.line.read_some(&mut self.buf, max_wait)?;
        let t_ns = clock::monotonic_ns();
        let events: Vec<_> = self.parser.push(&self.buf[..n]).collect();
        let mut newest = None;
        for e in events {
            if let Tcm2Event::Output(word) = e {
                if word.pitch_deg.is_some() && word.roll_deg.is_some() {
                    self.counters.words += 1;
                    let line_ns = line_time_ns(word.encode().len(), self.line.baud());
                    newest = Some(TimedWord {
                        word,
                        t_ns: t_ns.saturating_sub(line_ns),
                    });
                } else {
                    self.counters.no_tilt += 1;
                }
            }
        }
        if newest.is_some() {
            self.last_word_ns = t_ns;
        } else if t_ns - self.last_word_ns > self.settings.stream_timeout.as_nanos() as u64 {
            self.counters.stream_timeouts += 1;
            self.last_word_ns = t_ns;
            return Err(TiltError::StreamTimeout(self.settings.stream_timeout));
        }
        Ok(newest)
    }

    /// Halt the output, best effort.
    pub fn halt(&mut self) -> Result<(), TiltError> {
        Ok(self.line.write_all(&Tcm2Command::Halt.encode())?)
    }
}
