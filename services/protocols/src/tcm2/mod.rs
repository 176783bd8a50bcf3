//! PNI TCM2 / TCM2-50 tilt sensor and compass: ASCII protocol at 9600 baud.
//!
//! Device->host: standard output words `$C<h>P<p>R<r>X<x>Y<y>Z<z>T<t>E<eee>*<cs>\r\n` (any field may be
//! disabled and is then omitted; `E` appears only when an error exists), the NMEA form
//! `$HCHDM,<h>,M*<cs>`, and `:`-prefixed responses to commands. Host->device: short commands ended by
//! `\r` (`go`, `h`, `s?`, `sp=8`, ...). Facts and sources: `shared/reference/tcm2.md`.

mod command;
mod parser;
mod sentence;

pub use command::{OutputField, OutputFormat, Param, Tcm2Command, Tcm2Response};
pub use parser::{Tcm2CommandCounters, Tcm2CommandParser, Tcm2Counters, Tcm2Event, Tcm2Parser, parse_line};
pub use sentence::{NmeaHeading, OutputWord, checksum};

/// Longest line either parser accepts (the longest full output word is about 55 bytes).
pub const MAX_LINE_LEN: usize = 96;

/// Why a TCM2 line was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Tcm2Error {
    #[error("line does not start with '$' or ':'")]
    NoStart,
    #[error("no '*' checksum delimiter")]
    NoChecksum,
    #[error("checksum field is not two hex digits")]
    BadChecksumField,
    #[error("checksum mismatch: sent {sent:02X}, computed {computed:02X}")]
    ChecksumMismatch { sent: u8, computed: u8 },
    #[error("field '{0}' malformed")]
    BadField(char),
    #[error("field '{0}' repeated or out of order")]
    FieldOrder(char),
    #[error("unknown field letter '{0}'")]
    UnknownField(char),
    #[error("field '{0}' outside its physical range")]
    OutOfRange(char),
    #[error("sentence has no fields")]
    NoFields,
    #[error("NMEA sentence is not $HCHDM,<heading>,M")]
    BadNmea,
    #[error("error code is not 3 hex digits")]
    BadErrorCode,
    #[error("malformed ':' response")]
    BadResponse,
    #[error("unknown command")]
    UnknownCommand,
    #[error("bad command argument")]
    BadArgument,
    #[error("line longer than {MAX_LINE_LEN} bytes")]
    LineTooLong,
    #[error("non-printable byte inside a line")]
    NonPrintable,
}

/// The `E` field: three hex digits, 12 bits (manual p.14). Only bits with a sourced meaning have
/// accessors; the others are kept in the raw value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ErrorCode(pub u16);

impl ErrorCode {
    pub const EEPROM1: u16 = 0x800;
    pub const EEPROM2: u16 = 0x400;
    pub const COMMAND_PARAMETER_INVALID: u16 = 0x040;
    pub const COMMAND_INVALID: u16 = 0x010;
    pub const MAGNETOMETER_OUT_OF_RANGE: u16 = 0x004;
    pub const INCLINOMETER_OUT_OF_RANGE: u16 = 0x002;
    /// Distortion, per the manual's `E001` example; the TCM2.5 table calls this bit reserved, so its
    /// meaning on the TCM2-50 is UNVERIFIED. Treated as making the heading suspect.
    pub const DISTORTION: u16 = 0x001;

    pub fn has(self, bit: u16) -> bool {
        self.0 & bit != 0
    }

    /// Calibration memory failed: nothing the sensor computes from it can be trusted.
    pub fn eeprom_failure(self) -> bool {
        self.has(Self::EEPROM1 | Self::EEPROM2)
    }

    /// Whether pitch and roll may be used: not when the inclinometer is out of range (the manual says
    /// to disregard tilt and compass then) or the EEPROM failed.
    pub fn tilt_valid(self) -> bool {
        !self.has(Self::INCLINOMETER_OUT_OF_RANGE) && !self.eeprom_failure()
    }

    /// Whether the heading may be used: it also needs tilt (for tilt compensation), an in-range
    /// magnetometer and no distortion.
    pub fn heading_valid(self) -> bool {
        self.tilt_valid() && !self.has(Self::MAGNETOMETER_OUT_OF_RANGE | Self::DISTORTION)
    }

    pub(crate) fn parse(hex: &[u8]) -> Result<Self, Tcm2Error> {
        if hex.len() != 3 {
            return Err(Tcm2Error::BadErrorCode);
        }
        let mut v = 0u16;
        for &c in hex {
            v = (v << 4) | u16::from(hex_digit(c).ok_or(Tcm2Error::BadErrorCode)?);
        }
        Ok(ErrorCode(v))
    }

    pub(crate) fn write(self, out: &mut Vec<u8>) {
        for shift in [8, 4, 0] {
            out.push(HEX_UPPER[usize::from((self.0 >> shift) & 0xF)]);
        }
    }
}

const HEX_UPPER: &[u8; 16] = b"0123456789ABCDEF";

fn hex_digit(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'A'..=b'F' => Some(c - b'A' + 10),
        b'a'..=b'f' => Some(c - b'a' + 10),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_bits_follow_the_manual() {
        let tilt = ErrorCode::parse(b"002").unwrap();
        assert!(!tilt.tilt_valid() && !tilt.heading_valid());
        let mag = ErrorCode::parse(b"004").unwrap();
        assert!(mag.tilt_valid() && !mag.heading_valid());
        assert!(ErrorCode::parse(b"010").unwrap().has(ErrorCode::COMMAND_INVALID));
        assert!(
            ErrorCode::parse(b"040")
                .unwrap()
                .has(ErrorCode::COMMAND_PARAMETER_INVALID)
        );
        assert!(ErrorCode::parse(b"C00").unwrap().eeprom_failure());
        assert!(!ErrorCode::parse(b"800").unwrap().tilt_valid());
        assert!(ErrorCode::parse(b"000").unwrap().heading_valid());
        assert_eq!(ErrorCode::parse(b"0G0"), Err(Tcm2Error::BadErrorCode));
        assert_eq!(ErrorCode::parse(b"0000"), Err(Tcm2Error::BadErrorCode));
        let mut out = Vec::new();
        ErrorCode(0xC06).write(&mut out);
        assert_eq!(out, b"C06");
    }
}
