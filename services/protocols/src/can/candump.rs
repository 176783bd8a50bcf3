//! The `candump -L` log format of can-utils, parsed.
//!
//! One frame per line: `(1700000000.123456) vcan0 123#DEADBEEF`, the receive time in seconds, the
//! interface, then the frame as can-utils prints it (`lib.c`, `sprint_canframe`):
//!
//! | text | frame |
//! |---|---|
//! | `123#DEADBEEF` | 11-bit id (3 hex digits), 0-8 data bytes |
//! | `12345678#00` | 29-bit id (8 hex digits) |
//! | `20000080#0000000000000000` | error frame (8 hex digits with `CAN_ERR_FLAG`) |
//! | `123#R`, `123#R4` | remote request, optionally with its DLC |
//! | `123##1DEADBEEF` | CAN FD (flags nibble, up to 64 bytes): not part of this robot's bus |
//! | `123#1122334455667788_B` | classic frame with a raw DLC above 8 (`-8`) |
//!
//! Data bytes may be separated by `.` (cansend's notation). The parser is pure and total: any
//! line gives a frame or a reason, never a panic (a property test holds it to that), so an
//! independent tool's recording can be checked against the project's decoders line by line.

use super::kernel_error::{CAN_ERR_FLAG, KernelErrorFrame};
use super::{CanError, CanFrame};

/// A frame as the log records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoggedFrame {
    /// A classic data frame with an 11-bit id: what the robot's bus carries.
    Standard(CanFrame),
    /// A data frame with a 29-bit id.
    Extended { id: u32, len: u8, data: [u8; 8] },
    /// A remote transmission request.
    Remote { id: u32, extended: bool, len: u8 },
    /// A kernel error report.
    Error(KernelErrorFrame),
    /// A CAN FD frame (id and length only).
    Fd { id: u32, len: u8 },
}

/// One parsed line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogLine<'a> {
    /// Receive time, ns since the epoch of the recorder's clock (candump: CLOCK_REALTIME).
    pub time_ns: u64,
    pub interface: &'a str,
    pub frame: LoggedFrame,
}

/// Why a line is not a `candump -L` frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LogError {
    #[error("no `(seconds.fraction)` timestamp")]
    NoTimestamp,
    #[error("timestamp is not `seconds.fraction`")]
    BadTimestamp,
    #[error("no interface name")]
    NoInterface,
    #[error("no `ID#DATA` frame")]
    NoFrame,
    #[error("identifier is not 3 or 8 hex digits")]
    BadId,
    #[error("data is not pairs of hex digits")]
    BadData,
    #[error("more data bytes than the frame type carries")]
    TooLong,
    #[error("remote request DLC is not a hex digit 0-8")]
    BadRemoteLength,
    #[error("unexpected text after the frame")]
    TrailingText,
    #[error("frame: {0}")]
    Frame(#[from] CanError),
}

impl LogError {
    /// A short name, for counts in reports.
    pub fn reason(&self) -> &'static str {
        match self {
            LogError::NoTimestamp => "no_timestamp",
            LogError::BadTimestamp => "bad_timestamp",
            LogError::NoInterface => "no_interface",
            LogError::NoFrame => "no_frame",
            LogError::BadId => "bad_id",
            LogError::BadData => "bad_data",
            LogError::TooLong => "too_long",
            LogError::BadRemoteLength => "bad_remote_length",
            LogError::TrailingText => "trailing_text",
            LogError::Frame(_) => "bad_frame",
        }
    }
}

/// Parses one line; `Ok(None)` for an empty line.
pub fn parse_line(line: &str) -> Result<Option<LogLine<'_>>, LogError> {
    let line = line.trim();
    if line.is_empty() {
        return Ok(None);
    }
    let rest = line.strip_prefix('(').ok_or(LogError::NoTimestamp)?;
    let (stamp, rest) = rest.split_once(')').ok_or(LogError::NoTimestamp)?;
    let time_ns = parse_time(stamp)?;
    let mut fields = rest.split_ascii_whitespace();
    let interface = fields.next().ok_or(LogError::NoInterface)?;
    let frame_text = fields.next().ok_or(LogError::NoFrame)?;
    // candump -L writes nothing after the frame except, for `-x` logs, "R" or "T" (direction).
    match fields.next() {
        None | Some("R" | "T") => {}
        Some(_) => return Err(LogError::TrailingText),
    }
    if fields.next().is_some() {
        return Err(LogError::TrailingText);
    }
    Ok(Some(LogLine {
        time_ns,
        interface,
        frame: parse_frame(frame_text)?,
    }))
}

fn parse_time(s: &str) -> Result<u64, LogError> {
    let (secs, frac) = s.split_once('.').ok_or(LogError::BadTimestamp)?;
    let digits = |t: &str| !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit());
    if !digits(secs) || !digits(frac) || frac.len() > 9 {
        return Err(LogError::BadTimestamp);
    }
    let secs: u64 = secs.parse().map_err(|_| LogError::BadTimestamp)?;
    let mut nanos: u64 = frac.parse().map_err(|_| LogError::BadTimestamp)?;
    for _ in frac.len()..9 {
        nanos *= 10;
    }
    secs.checked_mul(1_000_000_000)
        .and_then(|s| s.checked_add(nanos))
        .ok_or(LogError::BadTimestamp)
}

fn hex_u32(s: &str) -> Option<u32> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    u32::from_str_radix(s, 16).ok()
}

/// Data bytes of `s` (hex pairs, optionally `.`-separated), at most `max`.
fn parse_data(s: &str, max: usize, out: &mut [u8]) -> Result<usize, LogError> {
    let bytes: Vec<u8> = s.bytes().filter(|&b| b != b'.').collect();
    if !bytes.len().is_multiple_of(2) || !bytes.iter().all(u8::is_ascii_hexdigit) {
        return Err(LogError::BadData);
    }
    let n = bytes.len() / 2;
    if n > max {
        return Err(LogError::TooLong);
    }
    for (i, pair) in bytes.chunks(2).enumerate() {
        let text = core::str::from_utf8(pair).map_err(|_| LogError::BadData)?;
        if let Some(slot) = out.get_mut(i) {
            *slot = u8::from_str_radix(text, 16).map_err(|_| LogError::BadData)?;
        }
    }
    Ok(n)
}

/// Parses the `ID#DATA` part of a line.
pub fn parse_frame(s: &str) -> Result<LoggedFrame, LogError> {
    let (id_text, body) = s.split_once('#').ok_or(LogError::NoFrame)?;
    let extended = match id_text.len() {
        3 => false,
        8 => true,
        _ => return Err(LogError::BadId),
    };
    let id = hex_u32(id_text).ok_or(LogError::BadId)?;
    if !extended && id > u32::from(CanFrame::MAX_ID) {
        return Err(LogError::BadId);
    }
    if let Some(fd) = body.strip_prefix('#') {
        let mut chars = fd.chars();
        match chars.next() {
            Some(c) if c.is_ascii_hexdigit() => {}
            _ => return Err(LogError::BadData),
        }
        let mut sink = [0u8; 64];
        let len = parse_data(chars.as_str(), 64, &mut sink)?;
        return Ok(LoggedFrame::Fd { id, len: len as u8 });
    }
    if let Some(r) = body.strip_prefix('R').or_else(|| body.strip_prefix('r')) {
        let len = match r {
            "" => 0,
            t if t.len() == 1 => match hex_u32(t) {
                Some(v) if v <= 8 => v as u8,
                _ => return Err(LogError::BadRemoteLength),
            },
            _ => return Err(LogError::BadRemoteLength),
        };
        return Ok(LoggedFrame::Remote { id, extended, len });
    }
    // A raw DLC 9..15 after `_` (candump -8): the frame still carries 8 bytes.
    let data_text = match body.split_once('_') {
        Some((d, dlc)) => {
            match hex_u32(dlc) {
                Some(9..=15) if dlc.len() == 1 => {}
                _ => return Err(LogError::BadData),
            }
            d
        }
        None => body,
    };
    let mut data = [0u8; 8];
    let len = parse_data(data_text, 8, &mut data)? as u8;
    if extended && id & CAN_ERR_FLAG != 0 {
        return KernelErrorFrame::from_raw(id, &data[..usize::from(len)])
            .map(LoggedFrame::Error)
            .ok_or(LogError::BadId);
    }
    if extended {
        return Ok(LoggedFrame::Extended {
            id: id & 0x1FFF_FFFF,
            len,
            data,
        });
    }
    Ok(LoggedFrame::Standard(CanFrame::new(
        id as u16,
        &data[..usize::from(len)],
    )?))
}

/// The `candump -L` text of a standard frame, as can-utils prints it (for tests and tools that
/// write logs the same tools read).
pub fn format_standard(time_ns: u64, interface: &str, frame: &CanFrame) -> String {
    let data: String = frame
        .payload()
        .unwrap_or(&[])
        .iter()
        .map(|b| format!("{b:02X}"))
        .collect();
    format!(
        "({}.{:06}) {interface} {:03X}#{data}",
        time_ns / 1_000_000_000,
        (time_ns % 1_000_000_000) / 1_000,
        frame.id
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::kernel_error::ErrorClass;

    #[test]
    fn the_forms_candump_writes() {
        let l = parse_line("(1700000000.123456) vcan0 123#DEADBEEF")
            .unwrap()
            .unwrap();
        assert_eq!(l.time_ns, 1_700_000_000_123_456_000);
        assert_eq!(l.interface, "vcan0");
        assert_eq!(
            l.frame,
            LoggedFrame::Standard(CanFrame::new(0x123, &[0xDE, 0xAD, 0xBE, 0xEF]).unwrap())
        );
        let l = parse_line("(0.5) can0 701#").unwrap().unwrap();
        assert_eq!(l.time_ns, 500_000_000);
        assert_eq!(l.frame, LoggedFrame::Standard(CanFrame::new(0x701, &[]).unwrap()));
        assert!(matches!(
            parse_frame("12345678#0011").unwrap(),
            LoggedFrame::Extended {
                id: 0x1234_5678,
                len: 2,
                ..
            }
        ));
        match parse_frame("20000080#0000000000000000").unwrap() {
            LoggedFrame::Error(e) => assert_eq!(e.classes().collect::<Vec<_>>(), vec![ErrorClass::BusError]),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            parse_frame("123#R").unwrap(),
            LoggedFrame::Remote {
                id: 0x123,
                extended: false,
                len: 0
            }
        );
        assert_eq!(
            parse_frame("123#R4").unwrap(),
            LoggedFrame::Remote {
                id: 0x123,
                extended: false,
                len: 4
            }
        );
        assert_eq!(
            parse_frame("123##1DEADBEEF").unwrap(),
            LoggedFrame::Fd { id: 0x123, len: 4 }
        );
        assert_eq!(
            parse_frame("123#DE.AD.BE.EF").unwrap(),
            parse_frame("123#DEADBEEF").unwrap()
        );
        assert!(matches!(
            parse_frame("123#1122334455667788_B").unwrap(),
            LoggedFrame::Standard(f) if f.len == 8
        ));
        assert_eq!(parse_line("   ").unwrap(), None);
        assert!(parse_line("(1.0) vcan0 123#00 R").unwrap().is_some());
    }

    #[test]
    fn what_it_refuses() {
        let err = |l: &str| parse_line(l).unwrap_err();
        assert_eq!(err("vcan0 123#00"), LogError::NoTimestamp);
        assert_eq!(err("(1) vcan0 123#00"), LogError::BadTimestamp);
        assert_eq!(err("(1.x) vcan0 123#00"), LogError::BadTimestamp);
        assert_eq!(
            err("(99999999999999999999.0) vcan0 123#00"),
            LogError::BadTimestamp
        );
        assert_eq!(err("(1.0)"), LogError::NoInterface);
        assert_eq!(err("(1.0) vcan0"), LogError::NoFrame);
        assert_eq!(err("(1.0) vcan0 12#00"), LogError::BadId);
        assert_eq!(err("(1.0) vcan0 800#00"), LogError::BadId);
        assert_eq!(err("(1.0) vcan0 123#0"), LogError::BadData);
        assert_eq!(err("(1.0) vcan0 123#GG"), LogError::BadData);
        assert_eq!(err("(1.0) vcan0 123#001122334455667788"), LogError::TooLong);
        assert_eq!(err("(1.0) vcan0 123#R9"), LogError::BadRemoteLength);
        assert_eq!(err("(1.0) vcan0 123#00 extra"), LogError::TrailingText);
        assert_eq!(err("(1.0) vcan0 123#00_3"), LogError::BadData);
    }

    #[test]
    fn format_round_trips() {
        let f = CanFrame::new(0x190, &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap();
        let text = format_standard(1_700_000_000_123_456_000, "vcan0", &f);
        assert_eq!(text, "(1700000000.123456) vcan0 190#0102030405060708");
        let l = parse_line(&text).unwrap().unwrap();
        assert_eq!(l.frame, LoggedFrame::Standard(f));
        assert_eq!(l.time_ns, 1_700_000_000_123_456_000);
    }
}
