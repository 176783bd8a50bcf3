//! LMS->host replies.

use super::scan::{RangeFormat, RangeUnit, Scan, StatusByte};
use super::{LMS_TO_HOST_ADDRESS, LmsError, encode_telegram};

/// Result byte of the mode-switch reply 0xA0 (gearbox `MODE_SWITCH_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ModeSwitchResult {
    Ok,
    BadPassword,
    LmsFault,
    /// Any other code: kept so the driver can report it; never treated as success.
    Other(u8),
}

impl ModeSwitchResult {
    fn code(self) -> u8 {
        match self {
            ModeSwitchResult::Ok => 0x00,
            ModeSwitchResult::BadPassword => 0x01,
            ModeSwitchResult::LmsFault => 0x02,
            ModeSwitchResult::Other(c) => c,
        }
    }

    fn from_code(c: u8) -> Self {
        match c {
            0x00 => ModeSwitchResult::Ok,
            0x01 => ModeSwitchResult::BadPassword,
            0x02 => ModeSwitchResult::LmsFault,
            c => ModeSwitchResult::Other(c),
        }
    }
}

/// The device configuration block of telegrams 0x74/0xF4/0x77/0xF7, kept as bytes because its
/// length differs between firmware versions (32 bytes in the USick driver, 34 in sicktoolbox) and
/// the host must write back what it read, changing only what it means to.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ConfigBlock(Vec<u8>);

impl ConfigBlock {
    const MEASURING_MODE: usize = 5;
    const UNITS: usize = 6;
    const AVAILABILITY: usize = 4;

    /// Wraps a block read from the LMS (or built by the simulator); 32 or 34 bytes.
    pub fn new(bytes: &[u8]) -> Result<Self, LmsError> {
        if bytes.len() != 32 && bytes.len() != 34 {
            return Err(LmsError::ConfigBlockLength(bytes.len()));
        }
        Ok(ConfigBlock(bytes.to_vec()))
    }

    pub fn bytes(&self) -> &[u8] {
        &self.0
    }

    /// Block D: measuring mode (range bit width and flag meaning).
    pub fn measuring_mode(&self) -> u8 {
        self.0[Self::MEASURING_MODE]
    }

    pub fn set_measuring_mode(&mut self, mode: u8) {
        self.0[Self::MEASURING_MODE] = mode;
    }

    /// The range format the measuring mode implies, if it is a range mode.
    pub fn range_format(&self) -> Option<RangeFormat> {
        RangeFormat::from_measuring_mode(self.measuring_mode())
    }

    /// Block E: measured-value unit (0x00 cm, 0x01 mm); `None` for any other byte.
    pub fn units(&self) -> Option<RangeUnit> {
        match self.0[Self::UNITS] {
            0x00 => Some(RangeUnit::Centimetre),
            0x01 => Some(RangeUnit::Millimetre),
            _ => None,
        }
    }

    pub fn set_units(&mut self, unit: RangeUnit) {
        self.0[Self::UNITS] = match unit {
            RangeUnit::Centimetre => 0x00,
            RangeUnit::Millimetre => 0x01,
        };
    }

    /// Block C: availability level (bit 1 = real-time indices appended to scans).
    pub fn availability(&self) -> u8 {
        self.0[Self::AVAILABILITY]
    }
}

/// The status block of reply 0xB1, kept whole; the accessors read the fields sicktoolbox reads
/// (offsets in the payload, where the reply code is byte 0).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StatusReport {
    /// Payload bytes 1.. up to (not including) the status byte; at least `MIN_BLOCK_LEN` long,
    /// which is why it is private.
    block: Vec<u8>,
    pub status: StatusByte,
}

impl StatusReport {
    /// Smallest block that holds every field read here (boot-PROM version ends at payload byte 130).
    pub const MIN_BLOCK_LEN: usize = 130;
    /// Block length the simulator sends. UNVERIFIED: sicktoolbox reads up to byte 130 and skips
    /// fields beyond; 152 is the length in the LMS telegram listing as remembered, not sourced.
    pub const SIM_BLOCK_LEN: usize = 152;

    /// The raw block (payload bytes 1 up to the status byte), for fields not decoded here.
    pub fn block(&self) -> &[u8] {
        &self.block
    }

    fn at(&self, payload_offset: usize) -> u8 {
        self.block[payload_offset - 1]
    }

    fn u16_at(&self, payload_offset: usize) -> u16 {
        u16::from_le_bytes([self.at(payload_offset), self.at(payload_offset + 1)])
    }

    /// System software version, 7 ASCII bytes.
    pub fn software_version(&self) -> &[u8] {
        &self.block[0..7]
    }

    pub fn operating_mode(&self) -> u8 {
        self.at(8)
    }

    /// Device status byte of the block: non-zero means the LMS reports an error.
    pub fn device_error(&self) -> bool {
        self.at(9) != 0
    }

    pub fn measuring_mode(&self) -> u8 {
        self.at(102)
    }

    pub fn scan_angle_deg(&self) -> u16 {
        self.u16_at(107)
    }

    pub fn resolution_cdeg(&self) -> u16 {
        self.u16_at(109)
    }

    /// Unit byte (0 cm, 1 mm).
    pub fn units(&self) -> u8 {
        self.at(122)
    }

    /// A block for the simulator with the fields above set and everything else zero.
    pub fn for_simulator(
        operating_mode: u8,
        measuring_mode: u8,
        scan_angle_deg: u16,
        resolution_cdeg: u16,
        unit: RangeUnit,
    ) -> Self {
        let mut block = vec![0u8; Self::SIM_BLOCK_LEN];
        block[0..7].copy_from_slice(b"V02.10 ");
        let mut set = |offset: usize, v: u8| block[offset - 1] = v;
        set(8, operating_mode);
        set(102, measuring_mode);
        set(107, scan_angle_deg.to_le_bytes()[0]);
        set(108, scan_angle_deg.to_le_bytes()[1]);
        set(109, resolution_cdeg.to_le_bytes()[0]);
        set(110, resolution_cdeg.to_le_bytes()[1]);
        set(122, u8::from(unit == RangeUnit::Millimetre));
        StatusReport {
            block,
            status: StatusByte(0x10),
        }
    }
}

/// An LMS->host reply. Every reply ends with the status byte.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LmsReply {
    /// 0xA0: answer to mode switch 0x20.
    ModeSwitch {
        result: ModeSwitchResult,
        status: StatusByte,
    },
    /// 0xB0: measured values.
    Scan(Scan),
    /// 0xB1: status block.
    Status(StatusReport),
    /// 0xBA: type string, e.g. "LMS200;30106" (ASCII, kept as bytes).
    Type {
        type_string: Vec<u8>,
        status: StatusByte,
    },
    /// 0xBB: answer to variant switch 0x3B; `accepted` is data byte 0x01 (gearbox, sicktoolbox).
    Variant {
        accepted: bool,
        angle_deg: u16,
        resolution_cdeg: u16,
        status: StatusByte,
    },
    /// 0xF4: configuration block read with 0x74.
    Config { block: ConfigBlock, status: StatusByte },
    /// 0xF7: answer to configuration write 0x77; `accepted` is data byte 0x01.
    ConfigWritten {
        accepted: bool,
        block: ConfigBlock,
        status: StatusByte,
    },
    /// 0x92: the LMS did not understand the command (data, if any, is not interpreted).
    IncorrectCommand,
}

impl LmsReply {
    /// The reply code (first payload byte).
    pub fn code(&self) -> u8 {
        match self {
            LmsReply::ModeSwitch { .. } => 0xA0,
            LmsReply::Scan(_) => 0xB0,
            LmsReply::Status(_) => 0xB1,
            LmsReply::Type { .. } => 0xBA,
            LmsReply::Variant { .. } => 0xBB,
            LmsReply::Config { .. } => 0xF4,
            LmsReply::ConfigWritten { .. } => 0xF7,
            LmsReply::IncorrectCommand => 0x92,
        }
    }

    /// Payload bytes (reply code through status byte). `format` is needed only for scans.
    pub fn payload(&self, format: RangeFormat) -> Result<Vec<u8>, LmsError> {
        let mut p = vec![self.code()];
        match self {
            LmsReply::ModeSwitch { result, status } => p.extend_from_slice(&[result.code(), status.0]),
            LmsReply::Scan(scan) => scan.encode_into(format, &mut p)?,
            LmsReply::Status(report) => {
                p.extend_from_slice(&report.block);
                p.push(report.status.0);
            }
            LmsReply::Type { type_string, status } => {
                p.extend_from_slice(type_string);
                p.push(status.0);
            }
            LmsReply::Variant {
                accepted,
                angle_deg,
                resolution_cdeg,
                status,
            } => {
                p.push(u8::from(*accepted));
                p.extend_from_slice(&angle_deg.to_le_bytes());
                p.extend_from_slice(&resolution_cdeg.to_le_bytes());
                p.push(status.0);
            }
            LmsReply::Config { block, status } => {
                p.extend_from_slice(block.bytes());
                p.push(status.0);
            }
            LmsReply::ConfigWritten {
                accepted,
                block,
                status,
            } => {
                p.push(u8::from(*accepted));
                p.extend_from_slice(block.bytes());
                p.push(status.0);
            }
            LmsReply::IncorrectCommand => {}
        }
        Ok(p)
    }

    /// The complete telegram (address 0x80, CRC), as the simulator writes it.
    pub fn encode(&self, format: RangeFormat) -> Result<Vec<u8>, LmsError> {
        encode_telegram(LMS_TO_HOST_ADDRESS, &self.payload(format)?)
    }

    /// Decodes an LMS telegram's payload. `format` is the range format of the measuring mode the
    /// driver configured; it only matters for 0xB0.
    pub fn decode(payload: &[u8], format: RangeFormat) -> Result<Self, LmsError> {
        let (&code, data) = payload.split_first().ok_or(LmsError::Empty)?;
        let wrong = |expected: usize| LmsError::WrongLength {
            command: code,
            expected,
            got: payload.len(),
        };
        let status = |d: &[u8]| StatusByte(d[d.len() - 1]);
        match code {
            0xA0 => match data {
                [result, s] => Ok(LmsReply::ModeSwitch {
                    result: ModeSwitchResult::from_code(*result),
                    status: StatusByte(*s),
                }),
                _ => Err(wrong(3)),
            },
            0xB0 => Scan::decode(data, format).map(LmsReply::Scan),
            0xB1 => {
                if data.len() < StatusReport::MIN_BLOCK_LEN + 1 {
                    return Err(wrong(StatusReport::MIN_BLOCK_LEN + 2));
                }
                let block = data[..data.len() - 1].to_vec();
                Ok(LmsReply::Status(StatusReport {
                    block,
                    status: status(data),
                }))
            }
            0xBA => {
                if data.is_empty() {
                    return Err(wrong(2));
                }
                Ok(LmsReply::Type {
                    type_string: data[..data.len() - 1].to_vec(),
                    status: status(data),
                })
            }
            0xBB => match data {
                [ok, a0, a1, r0, r1, s] => Ok(LmsReply::Variant {
                    accepted: *ok == 0x01,
                    angle_deg: u16::from_le_bytes([*a0, *a1]),
                    resolution_cdeg: u16::from_le_bytes([*r0, *r1]),
                    status: StatusByte(*s),
                }),
                _ => Err(wrong(7)),
            },
            0xF4 => {
                if data.is_empty() {
                    return Err(wrong(34));
                }
                let block = ConfigBlock::new(&data[..data.len() - 1])?;
                Ok(LmsReply::Config {
                    block,
                    status: status(data),
                })
            }
            0xF7 => {
                if data.len() < 2 {
                    return Err(wrong(35));
                }
                let block = ConfigBlock::new(&data[1..data.len() - 1])?;
                Ok(LmsReply::ConfigWritten {
                    accepted: data[0] == 0x01,
                    block,
                    status: status(data),
                })
            }
            0x92 => Ok(LmsReply::IncorrectCommand),
            other => Err(LmsError::UnknownCommand(other)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_block_units_and_mode() {
        assert_eq!(ConfigBlock::new(&[0; 33]), Err(LmsError::ConfigBlockLength(33)));
        let mut block = ConfigBlock::new(&[0; 32]).unwrap();
        assert_eq!(block.units(), Some(RangeUnit::Centimetre));
        block.set_units(RangeUnit::Millimetre);
        block.set_measuring_mode(0x04);
        assert_eq!(block.units(), Some(RangeUnit::Millimetre));
        assert_eq!(block.range_format(), Some(RangeFormat::Bits14));
        assert_eq!(block.bytes()[6], 0x01);
    }

    #[test]
    fn replies_round_trip() {
        let block = ConfigBlock::new(&[7; 34]).unwrap();
        let replies = [
            LmsReply::ModeSwitch {
                result: ModeSwitchResult::BadPassword,
                status: StatusByte(0x10),
            },
            LmsReply::Status(StatusReport::for_simulator(
                0x25,
                0x00,
                180,
                50,
                RangeUnit::Millimetre,
            )),
            LmsReply::Type {
                type_string: b"LMS200;30106".to_vec(),
                status: StatusByte(0),
            },
            LmsReply::Variant {
                accepted: true,
                angle_deg: 180,
                resolution_cdeg: 50,
                status: StatusByte(0x10),
            },
            LmsReply::Config {
                block: block.clone(),
                status: StatusByte(0x10),
            },
            LmsReply::ConfigWritten {
                accepted: true,
                block,
                status: StatusByte(0x10),
            },
            LmsReply::IncorrectCommand,
        ];
        for r in replies {
            let p = r.payload(RangeFormat::Bits13).unwrap();
            assert_eq!(LmsReply::decode(&p, RangeFormat::Bits13).unwrap(), r, "{r:?}");
        }
    }

    #[test]
    fn status_report_fields() {
        let r = StatusReport::for_simulator(0x24, 0x00, 100, 25, RangeUnit::Millimetre);
        assert_eq!((r.operating_mode(), r.measuring_mode()), (0x24, 0x00));
        assert_eq!((r.scan_angle_deg(), r.resolution_cdeg(), r.units()), (100, 25, 1));
        assert!(!r.device_error());
        assert_eq!(r.software_version(), b"V02.10 ");
    }

    #[test]
    fn short_replies_are_rejected() {
        assert!(matches!(
            LmsReply::decode(&[0xA0, 0x00], RangeFormat::Bits13),
            Err(LmsError::WrongLength { .. })
        ));
        assert!(matches!(
            LmsReply::decode(&[0xB1, 0, 0], RangeFormat::Bits13),
            Err(LmsError::WrongLength { .. })
        ));
        assert!(matches!(
            LmsReply::decode(&[0xBB, 1, 0], RangeFormat::Bits13),
            Err(LmsError::WrongLength { .. })
        ));
        assert_eq!(
            LmsReply::decode(&[0xC4, 0], RangeFormat::Bits13),
            Err(LmsError::UnknownCommand(0xC4))
        );
    }
}
