//! SICK LMS-200 serial protocol (RS-232/RS-422 telegrams).
//!
//! Framing: `STX(0x02) | ADR | LEN lo hi | CMD | DATA.. | [STATUS] | CRC lo hi`, `LEN` counting the bytes
//! from `CMD` up to the status byte, the CRC covering everything before it. Host->LMS telegrams carry
//! address 0x00, LMS->host telegrams 0x80; a reply's command code is the request's plus 0x80. Before a
//! reply the LMS sends one handshake byte, `ACK` 0x06 or `NAK` 0x15.
//!
//! Facts and sources: `shared/reference/sick-lms200.md`. Layers, bottom up:
//! * [`crc16`]: the SICK CRC (not a table CRC).
//! * [`encode_telegram`] / [`Lms200Parser`]: framing, in both directions.
//! * [`HostCommand`] / [`LmsReply`]: the payloads this project uses, typed.

mod command;
mod crc;
mod parser;
mod reply;
mod scan;
mod telegram;

pub use command::{BaudRate, HostCommand, OperatingMode};
pub use crc::crc16;
pub use parser::{Lms200Counters, Lms200Event, Lms200Parser};
pub use reply::{ConfigBlock, LmsReply, ModeSwitchResult, StatusReport};
pub use scan::{RangeFormat, RangeUnit, RealtimeIndex, Scan, StatusByte};
pub use telegram::{Telegram, encode_telegram};

/// Start of every telegram.
pub const STX: u8 = 0x02;
/// Handshake byte the LMS sends before a reply it accepted.
pub const ACK: u8 = 0x06;
/// Handshake byte the LMS sends when it rejected the telegram (bad CRC, unknown command).
pub const NAK: u8 = 0x15;
/// Address byte of host->LMS telegrams (the LMS's own address, 0 on a point-to-point line).
pub const HOST_TO_LMS_ADDRESS: u8 = 0x00;
/// Address byte of LMS->host telegrams (0x80 | LMS address).
pub const LMS_TO_HOST_ADDRESS: u8 = 0x80;
/// Largest `LEN` (CMD through STATUS) any LMS-2xx driver accepts (sicktoolbox, gearbox: 812).
pub const MAX_PAYLOAD_LEN: usize = 812;
/// STX + ADR + LEN(2).
pub const HEADER_LEN: usize = 4;
/// CRC(2).
pub const TRAILER_LEN: usize = 2;
/// Default password for installation mode (sicktoolbox, Player).
pub const DEFAULT_PASSWORD: [u8; 8] = *b"SICK_LMS";

/// Why an LMS-200 telegram or payload was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LmsError {
    #[error("payload length {0} outside 1..=812")]
    PayloadLength(usize),
    #[error("empty payload (no command byte)")]
    Empty,
    #[error("unknown or unsupported command code 0x{0:02X}")]
    UnknownCommand(u8),
    #[error("unsupported operating mode 0x{0:02X}")]
    UnsupportedMode(u8),
    #[error("unsupported request-values subcommand 0x{0:02X}")]
    UnsupportedRequest(u8),
    #[error("command 0x{command:02X}: payload is {got} bytes, expected {expected}")]
    WrongLength {
        command: u8,
        expected: usize,
        got: usize,
    },
    #[error("measured values: count word says {count} values but the payload holds {payload} bytes")]
    CountMismatch { count: usize, payload: usize },
    #[error("measured values: unit bits 0b{0:02b} are neither cm (00) nor mm (01)")]
    UnknownUnit(u8),
    #[error("value {value} does not fit the {bits}-bit range field")]
    RangeTooLarge { value: u32, bits: u8 },
    #[error("flags 0x{flags:X} do not fit beside a {bits}-bit range")]
    FlagsTooLarge { flags: u8, bits: u8 },
    #[error("{value} cm does not fit a u16 in millimetres")]
    RangeNotRepresentable { value: u16 },
    #[error("{0} values: the LMS sends at most 1023 per telegram (and 812 payload bytes)")]
    TooManyValues(usize),
    #[error("ranges and flags have different lengths ({ranges} vs {flags})")]
    FlagsLength { ranges: usize, flags: usize },
    #[error("configuration block of {0} bytes; firmware variants use 32 or 34")]
    ConfigBlockLength(usize),
}
