//! Host->LMS commands: the subset a driver needs to bring an LMS-200 up and stream scans.

use super::reply::ConfigBlock;
use super::{HOST_TO_LMS_ADDRESS, LmsError, encode_telegram};

/// Serial rates the LMS can be switched to with mode-switch telegram 0x20 (sicktoolbox
/// `sick_lms_2xx_baud_t`). The LMS powers up at 9600; after its ACK the host changes its own rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BaudRate {
    B9600,
    B19200,
    B38400,
    /// Needs RS-422 and a custom divisor on the host side.
    B500000,
}

impl BaudRate {
    /// The mode byte of telegram 0x20 that selects this rate.
    pub fn mode_code(self) -> u8 {
        match self {
            BaudRate::B38400 => 0x40,
            BaudRate::B19200 => 0x41,
            BaudRate::B9600 => 0x42,
            BaudRate::B500000 => 0x48,
        }
    }

    fn from_mode_code(code: u8) -> Option<Self> {
        Some(match code {
            0x40 => BaudRate::B38400,
            0x41 => BaudRate::B19200,
            0x42 => BaudRate::B9600,
            0x48 => BaudRate::B500000,
            _ => return None,
        })
    }

    /// Bits per second, for configuring the host's port.
    pub fn bits_per_second(self) -> u32 {
        match self {
            BaudRate::B9600 => 9600,
            BaudRate::B19200 => 19_200,
            BaudRate::B38400 => 38_400,
            BaudRate::B500000 => 500_000,
        }
    }

    /// The rate for a configured bits-per-second figure (config/robot.toml `sensors.laser.baud`).
    pub fn from_bits_per_second(bps: u32) -> Option<Self> {
        [
            BaudRate::B9600,
            BaudRate::B19200,
            BaudRate::B38400,
            BaudRate::B500000,
        ]
        .into_iter()
        .find(|b| b.bits_per_second() == bps)
    }
}

/// Operating modes of telegram 0x20 that this project uses. Other modes (mean values, subranges,
/// field modes) are rejected by [`HostCommand::decode`] with [`LmsError::UnsupportedMode`], so the
/// simulator answers them as a real LMS would answer a mode it cannot enter, instead of guessing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum OperatingMode {
    /// 0x00 + 8-byte password: needed before configuration telegram 0x77.
    Installation { password: [u8; 8] },
    /// 0x24: stream every scan's measured values continuously (0xB0 replies without request).
    StreamAllValues,
    /// 0x25: measured values only on request 0x30 (power-on default; also "stop streaming").
    ValuesOnRequest,
    /// 0x40/0x41/0x42/0x48: change the serial rate.
    Baud(BaudRate),
}

impl OperatingMode {
    /// The mode byte (second payload byte of telegram 0x20).
    pub fn code(self) -> u8 {
        match self {
            OperatingMode::Installation { .. } => 0x00,
            OperatingMode::StreamAllValues => 0x24,
            OperatingMode::ValuesOnRequest => 0x25,
            OperatingMode::Baud(b) => b.mode_code(),
        }
    }
}

/// A host->LMS command. Encoding gives complete telegrams (address 0x00, CRC); decoding takes the
/// payload of a [`super::Telegram`] and is what the simulator's LMS runs on every host telegram.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HostCommand {
    /// 0x20: switch operating mode (also the baud-rate switch).
    SwitchMode(OperatingMode),
    /// 0x30 0x01: send the measured values of one complete scan.
    RequestScan,
    /// 0x31: request the status block (reply 0xB1).
    RequestStatus,
    /// 0x3A: request the type string (reply 0xBA), e.g. "LMS200;30106".
    RequestType,
    /// 0x3B: set the variant: scan angle in degrees (100 or 180) and resolution in 1/100 degree
    /// (25, 50 or 100). Checked by the device, not here: the reply says whether it was accepted.
    SetVariant { angle_deg: u16, resolution_cdeg: u16 },
    /// 0x74: read the configuration block (reply 0xF4).
    RequestConfig,
    /// 0x77: write the configuration block (installation mode only; reply 0xF7). The way to set
    /// measuring units (mm or cm) and the measuring mode that decides the range bit width.
    Configure(ConfigBlock),
}

impl HostCommand {
    /// Payload bytes (CMD and data; host telegrams carry no status byte).
    pub fn payload(&self) -> Vec<u8> {
        match self {
            HostCommand::SwitchMode(mode) => {
                let mut p = vec![0x20, mode.code()];
                if let OperatingMode::Installation { password } = mode {
                    p.extend_from_slice(password);
                }
                p
            }
            HostCommand::RequestScan => vec![0x30, 0x01],
            HostCommand::RequestStatus => vec![0x31],
            HostCommand::RequestType => vec![0x3A],
            HostCommand::SetVariant {
                angle_deg,
                resolution_cdeg,
            } => {
                let mut p = vec![0x3B];
                p.extend_from_slice(&angle_deg.to_le_bytes());
                p.extend_from_slice(&resolution_cdeg.to_le_bytes());
                p
            }
            HostCommand::RequestConfig => vec![0x74],
            HostCommand::Configure(block) => {
                let mut p = vec![0x77];
                p.extend_from_slice(block.bytes());
                p
            }
        }
    }

    /// The complete telegram to write to the LMS.
    pub fn encode(&self) -> Vec<u8> {
        // Every payload built above is 1..=35 bytes, so framing cannot fail.
        encode_telegram(HOST_TO_LMS_ADDRESS, &self.payload()).expect("host payloads are short")
    }

    /// The reply code the LMS answers this command with (request code + 0x80).
    pub fn reply_code(&self) -> u8 {
        self.payload()[0] | 0x80
    }

    /// Decodes a host telegram's payload; unknown commands and modes are rejected with the code.
    pub fn decode(payload: &[u8]) -> Result<Self, LmsError> {
        let (&cmd, data) = payload.split_first().ok_or(LmsError::Empty)?;
        let expect = |n: usize| {
            if data.len() == n {
                Ok(())
            } else {
                Err(LmsError::WrongLength {
                    command: cmd,
                    expected: n + 1,
                    got: payload.len(),
                })
            }
        };
        match cmd {
            0x20 => {
                let (&mode, params) = data.split_first().ok_or(LmsError::WrongLength {
                    command: cmd,
                    expected: 2,
                    got: payload.len(),
                })?;
                let needed = if mode == 0x00 { 10 } else { 2 };
                if payload.len() != needed {
                    return Err(LmsError::WrongLength {
                        command: cmd,
                        expected: needed,
                        got: payload.len(),
                    });
                }
                let mode = match mode {
                    0x00 => {
                        let mut password = [0u8; 8];
                        password.copy_from_slice(params);
                        OperatingMode::Installation { password }
                    }
                    0x24 => OperatingMode::StreamAllValues,
                    0x25 => OperatingMode::ValuesOnRequest,
                    other => OperatingMode::Baud(
                        BaudRate::from_mode_code(other).ok_or(LmsError::UnsupportedMode(other))?,
                    ),
                };
                Ok(HostCommand::SwitchMode(mode))
            }
            0x30 => {
                expect(1)?;
                if data[0] != 0x01 {
                    return Err(LmsError::UnsupportedRequest(data[0]));
                }
                Ok(HostCommand::RequestScan)
            }
            0x31 => expect(0).map(|_| HostCommand::RequestStatus),
            0x3A => expect(0).map(|_| HostCommand::RequestType),
            0x3B => {
                expect(4)?;
                Ok(HostCommand::SetVariant {
                    angle_deg: u16::from_le_bytes([data[0], data[1]]),
                    resolution_cdeg: u16::from_le_bytes([data[2], data[3]]),
                })
            }
            0x74 => expect(0).map(|_| HostCommand::RequestConfig),
            0x77 => Ok(HostCommand::Configure(ConfigBlock::new(data)?)),
            other => Err(LmsError::UnknownCommand(other)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn baud_codes_match_sicktoolbox() {
        assert_eq!(BaudRate::B38400.mode_code(), 0x40);
        assert_eq!(BaudRate::B19200.mode_code(), 0x41);
        assert_eq!(BaudRate::B9600.mode_code(), 0x42);
        assert_eq!(BaudRate::B500000.mode_code(), 0x48);
        assert_eq!(BaudRate::from_bits_per_second(38_400), Some(BaudRate::B38400));
        assert_eq!(BaudRate::from_bits_per_second(57_600), None);
    }

    #[test]
    fn decode_rejects_with_reason() {
        assert_eq!(HostCommand::decode(&[]), Err(LmsError::Empty));
        assert_eq!(
            HostCommand::decode(&[0x20, 0x27]),
            Err(LmsError::UnsupportedMode(0x27))
        );
        assert_eq!(
            HostCommand::decode(&[0x30, 0x03]),
            Err(LmsError::UnsupportedRequest(0x03))
        );
        assert_eq!(HostCommand::decode(&[0x99]), Err(LmsError::UnknownCommand(0x99)));
        assert_eq!(
            HostCommand::decode(&[0x31, 0x00]),
            Err(LmsError::WrongLength {
                command: 0x31,
                expected: 1,
                got: 2
            })
        );
        assert!(matches!(
            HostCommand::decode(&[0x20, 0x00, b'S']),
            Err(LmsError::WrongLength { .. })
        ));
        assert!(matches!(
            HostCommand::decode(&[0x20]),
            Err(LmsError::WrongLength { .. })
        ));
    }

    #[test]
    fn reply_code_follows_0x80_rule() {
        assert_eq!(HostCommand::RequestScan.reply_code(), 0xB0);
        assert_eq!(
            HostCommand::SwitchMode(OperatingMode::StreamAllValues).reply_code(),
            0xA0
        );
        assert_eq!(
            HostCommand::SetVariant {
                angle_deg: 180,
                resolution_cdeg: 50
            }
            .reply_code(),
            0xBB
        );
    }
}
