//! The SICK LMS-200 driver: bring-up, then the continuous stream of 0xB0 telegrams.
//!
//! Bring-up, as sicktoolbox and Player do it, made robust to a scanner in any state:
//! 1. Find the rate the LMS is at: at each candidate rate (the target first, then 9600, the
//!    power-on rate, then the others) ask it to stop streaming (0x20 0x25) and wait for its
//!    acknowledgement. A restarted driver meets a scanner still streaming at 38400.
//! 2. If it is not at the configured rate, switch it (0x20 0x40 ...), change the host's rate after
//!    the reply, let the line settle, and check with a status request (0x31).
//! 3. Variant 180 deg / 0.5 deg (0x3B), checked in the reply.
//! 4. Units: read the configuration (0x74); if it is not millimetres, enter installation mode with
//!    the default password and write it back with mm (0x77).
//! 5. Stream all values continuously (0x20 0x24).
//!
//! Streaming: bytes go through `stair_protocols`' parser, which resynchronises by itself on garbage
//! and bad CRCs (counted); when no valid scan arrives for the stream timeout the driver reports it,
//! and the process runs the bring-up again, without restarting.

use std::path::Path;
use std::time::Duration;

use stair_protocols::lms200::{
    BaudRate, DEFAULT_PASSWORD, HEADER_LEN, HostCommand, Lms200Counters, Lms200Event, Lms200Parser, LmsReply,
    ModeSwitchResult, OperatingMode, RangeFormat, RangeUnit, Scan, TRAILER_LEN,
};
use stair_runtime::clock;

use crate::serial::{Idle, SerialError, SerialLine, line_time_ns};

/// What the driver asks of the scanner and how long it waits.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserSettings {
    pub baud: BaudRate,
    pub angle_deg: u16,
    pub resolution_cdeg: u16,
    pub response_timeout: Duration,
    pub mode_switch_timeout: Duration,
    pub baud_settle: Duration,
    pub stream_timeout: Duration,
    pub retries: u32,
}

/// Why the driver gave up on an operation.
#[derive(Debug, thiserror::Error)]
pub enum LaserError {
    #[error(transparent)]
    Serial(#[from] SerialError),
    #[error("no reply 0x{code:02X} within the timeout")]
    NoReply { code: u8 },
    #[error("the LMS answered NAK to 0x{command:02X}")]
    Nak { command: u8 },
    #[error("the LMS refused: {0}")]
    Refused(&'static str),
    #[error("no answer at any baud rate")]
    NotFound,
    #[error("no valid scan for {0:?}")]
    StreamTimeout(Duration),
    #[error("interrupted")]
    Interrupted,
}

/// Everything the driver counts, for the heartbeat and `stairctl probe`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LaserCounters {
    pub parser: Lms200Counters,
    /// Scans decoded and handed out.
    pub scans: u64,
    /// 0xB0 telegrams with a valid CRC whose content did not decode.
    pub rejected: u64,
    pub stream_timeouts: u64,
    pub bringups: u64,
}

/// A scan and when it was taken (CLOCK_MONOTONIC ns): when its telegram's last byte was read, less
/// the telegram's time on the line (the LMS-200 sends a scan when its sweep is done; the
/// 13 ms sweep itself is not taken off).
#[derive(Debug, Clone, PartialEq)]
pub struct TimedScan {
    pub scan: Scan,
    pub t_ns: u64,
}

/// The driver of one LMS-200 on one serial line.
#[derive(Debug)]
pub struct Lms200Driver {
    line: SerialLine,
    settings: LaserSettings,
    parser: Lms200Parser,
    format: RangeFormat,
    counters: LaserCounters,
    last_scan_ns: u64,
    last_byte_ns: u64,
    /// No stream is running: a NAK can only be an answer.
    quiet_line: bool,
    buf: Vec<u8>,
}

/// How long one read waits at most, so the idle hook runs often.
const SLICE: Duration = Duration::from_millis(20);
/// Silence after which a partly received telegram is given up (no LMS pauses inside a telegram;
/// a loaded host may pause its reader for a few tens of milliseconds, which must not cost a scan).
const MID_TELEGRAM_SILENCE_NS: u64 = 150_000_000;
/// The same while waiting for a reply: replies are short, and a false start must not outlast the
/// response timeout.
const REPLY_SILENCE_NS: u64 = 40_000_000;

impl Lms200Driver {
    /// Open the line at the LMS's power-on rate.
    pub fn open(path: &Path, settings: LaserSettings) -> Result<Self, LaserError> {
        Ok(Self {
            line: SerialLine::open(path, BaudRate::B9600.bits_per_second())?,
            settings,
            parser: Lms200Parser::for_replies(),
            format: RangeFormat::Bits13,
            counters: LaserCounters::default(),
            last_scan_ns: clock::monotonic_ns(),
            last_byte_ns: 0,
            quiet_line: false,
            buf: vec![0; 4096],
        })
    }

    pub fn counters(&self) -> LaserCounters {
        LaserCounters {
            parser: self.parser.counters(),
            ..self.counters
        }
    }

    /// The range format the configured measuring mode gives.
    pub fn format(&self) -> RangeFormat {
        self.format
    }

    pub fn baud(&self) -> u32 {
        self.line.baud()
    }

    /// Read for up to `max_wait` and parse. When the line has been quiet for `silence_ns` while
    /// the parser holds a partial candidate, that candidate is given up: a false start (STX and a
    /// plausible length inside range data) would otherwise wait for bytes that never come and hide
    /// the reply behind it.
    fn read_events(&mut self, max_wait: Duration, silence_ns: u64) -> Result<Vec<Lms200Event>, LaserError> {
        let n = self.line.read_some(&mut self.buf, max_wait)?;
        let now = clock::monotonic_ns();
        if n > 0 {
            self.last_byte_ns = now;
        }
        let quiet = now.saturating_sub(self.last_byte_ns) > silence_ns;
        Ok(if n == 0 && quiet && self.parser.buffered() > 0 {
            self.parser.flush().collect()
        } else {
            self.parser.push(&self.buf[..n]).collect()
        })
    }

    /// Send `command` and wait for its reply telegram; other telegrams (scans still streaming) are
    /// skipped. A NAK or a timeout is retried up to `tries` times in all.
    fn transact(
        &mut self,
        command: &HostCommand,
        timeout: Duration,
        tries: u32,
        idle: Idle<'_>,
    ) -> Result<LmsReply, LaserError> {
        let code = command.reply_code();
        let mut last_err = LaserError::NoReply { code };
        for _ in 0..tries.max(1) {
            self.line.write_all(&command.encode())?;
            let start = clock::monotonic_ns();
            let limit = timeout.as_nanos() as u64;
            'wait: while clock::monotonic_ns() - start < limit {
                if !idle() {
                    return Err(LaserError::Interrupted);
                }
                for e in self.read_events(SLICE, REPLY_SILENCE_NS)? {
                    match e {
                        // While scans may still stream, a NAK byte is indistinguishable from
                        // range data between telegrams: only a quiet line's NAK is an answer.
                        Lms200Event::Nak if self.quiet_line => {
                            last_err = LaserError::Nak {
                                command: command.payload()[0],
                            };
                            break 'wait;
                        }
                        Lms200Event::Telegram(t) if t.command() == Some(code) => {
                            match LmsReply::decode(&t.payload, self.format) {
                                Ok(reply) => return Ok(reply),
                                Err(_) => self.counters.rejected += 1,
                            }
                        }
                        _ => {}
                    }
                }
            }
        }
        Err(last_err)
    }

    fn switch_mode(
        &mut self,
        mode: OperatingMode,
        timeout: Duration,
        tries: u32,
        idle: Idle<'_>,
    ) -> Result<(), LaserError> {
        match self.transact(&HostCommand::SwitchMode(mode), timeout, tries, idle)? {
            LmsReply::ModeSwitch {
                result: ModeSwitchResult::Ok,
                ..
            } => Ok(()),
            LmsReply::ModeSwitch { .. } => Err(LaserError::Refused("mode switch")),
            _ => Err(LaserError::NoReply { code: 0xA0 }),
        }
    }

    fn use_rate(&mut self, baud: BaudRate) -> Result<(), LaserError> {
        self.line.set_baud(baud.bits_per_second())?;
        clock::sleep(self.settings.baud_settle);
        self.line.clear_input()?;
        let _ = self.parser.flush().count();
        Ok(())
    }

    /// Find the scanner, configure it and start the stream; see the module documentation.
    pub fn bring_up(&mut self, idle: Idle<'_>) -> Result<(), LaserError> {
        self.counters.bringups += 1;
        self.quiet_line = false;
        let s = self.settings.clone();
        let candidates = [
            s.baud,
            BaudRate::B9600,
            BaudRate::B38400,
            BaudRate::B19200,
            BaudRate::B500000,
        ];
        let mut found = None;
        for (i, &rate) in candidates.iter().enumerate() {
            if candidates[..i].contains(&rate) {
                continue;
            }
            self.use_rate(rate)?;
            match self.switch_mode(OperatingMode::ValuesOnRequest, s.response_timeout, 1, idle) {
                Ok(()) => {
                    found = Some(rate);
                    break;
                }
                Err(LaserError::Interrupted) => return Err(LaserError::Interrupted),
                Err(_) => {}
            }
        }
        let found = found.ok_or(LaserError::NotFound)?;
        self.quiet_line = true;
        let tries = s.retries + 1;
        if found != s.baud {
            self.switch_mode(OperatingMode::Baud(s.baud), s.mode_switch_timeout, tries, idle)?;
            self.use_rate(s.baud)?;
            match self.transact(&HostCommand::RequestStatus, s.response_timeout, tries, idle)? {
                LmsReply::Status(_) => {}
                _ => return Err(LaserError::NoReply { code: 0xB1 }),
            }
        }
        let variant = HostCommand::SetVariant {
            angle_deg: s.angle_deg,
            resolution_cdeg: s.resolution_cdeg,
        };
        match self.transact(&variant, s.response_timeout, tries, idle)? {
            LmsReply::Variant {
                accepted: true,
                angle_deg,
                resolution_cdeg,
                ..
            } if (angle_deg, resolution_cdeg) == (s.angle_deg, s.resolution_cdeg) => {}
            _ => return Err(LaserError::Refused("variant")),
        }
        let LmsReply::Config { mut block, .. } =
            self.transact(&HostCommand::RequestConfig, s.response_timeout, tries, idle)?
        else {
            return Err(LaserError::NoReply { code: 0xF4 });
        };
        if block.units() != Some(RangeUnit::Millimetre) || block.range_format().is_none() {
            let password = DEFAULT_PASSWORD;
            self.switch_mode(
                OperatingMode::Installation { password },
                s.mode_switch_timeout,
                tries,
                idle,
            )?;
            block.set_units(RangeUnit::Millimetre);
            if block.range_format().is_none() {
                block.set_measuring_mode(0x00);
            }
            match self.transact(
                &HostCommand::Configure(block.clone()),
                s.mode_switch_timeout,
                tries,
                idle,
            )? {
                LmsReply::ConfigWritten { accepted: true, .. } => {}
                _ => return Err(LaserError::Refused("configuration (mm units)")),
            }
        }
        self.format = block.range_format().unwrap_or(RangeFormat::Bits13);
        self.switch_mode(OperatingMode::StreamAllValues, s.mode_switch_timeout, tries, idle)?;
        self.quiet_line = false;
        self.last_scan_ns = clock::monotonic_ns();
        Ok(())
    }

    /// Wait up to `max_wait` for the next scan of the stream. `Ok(None)`: nothing yet;
    /// `Err(StreamTimeout)`: nothing valid for the stream timeout (run the bring-up again).
    pub fn poll_scan(&mut self, max_wait: Duration) -> Result<Option<TimedScan>, LaserError> {
        let events = self.read_events(max_wait, MID_TELEGRAM_SILENCE_NS)?;
        let t_ns = clock::monotonic_ns();
        let mut newest = None;
        for e in events {
            let Lms200Event::Telegram(t) = e else { continue };
            if t.command() != Some(0xB0) {
                continue;
            }
            match LmsReply::decode(&t.payload, self.format) {
                Ok(LmsReply::Scan(scan)) => {
                    self.counters.scans += 1;
                    let wire = HEADER_LEN + t.payload.len() + TRAILER_LEN;
                    let taken_ns = t_ns.saturating_sub(line_time_ns(wire, self.line.baud()));
                    newest = Some(TimedScan { scan, t_ns: taken_ns });
                }
                _ => self.counters.rejected += 1,
            }
        }
        if newest.is_some() {
            self.last_scan_ns = t_ns;
        } else if t_ns - self.last_scan_ns > self.settings.stream_timeout.as_nanos() as u64 {
            self.counters.stream_timeouts += 1;
            self.last_scan_ns = t_ns;
            return Err(LaserError::StreamTimeout(self.settings.stream_timeout));
        }
        Ok(newest)
    }

    /// Stop the stream (0x20 0x25), best effort: what a probe does before it exits.
    pub fn stop_stream(&mut self, idle: Idle<'_>) -> Result<(), LaserError> {
        self.switch_mode(
            OperatingMode::ValuesOnRequest,
            self.settings.response_timeout,
            2,
            idle,
        )
    }
}
