//! Telegram framing: header, length, CRC.

use super::{HEADER_LEN, LmsError, MAX_PAYLOAD_LEN, STX, TRAILER_LEN, crc16};

/// One telegram whose framing and CRC were valid: the address byte and the payload (CMD through
/// STATUS). What the payload means is decided by [`super::HostCommand::decode`] or
/// [`super::LmsReply::decode`], so the framing layer stays the same in both directions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Telegram {
    pub address: u8,
    pub payload: Vec<u8>,
}

impl Telegram {
    /// The command (or reply) code, the first payload byte (always present in a parsed telegram).
    pub fn command(&self) -> Option<u8> {
        self.payload.first().copied()
    }

    /// The complete wire bytes of this telegram.
    pub fn encode(&self) -> Result<Vec<u8>, LmsError> {
        encode_telegram(self.address, &self.payload)
    }
}

/// Frames `payload` (CMD through STATUS) for `address`: STX, address, LEN, payload, CRC.
///
/// Rejects payloads that no LMS would accept (empty, longer than 812 bytes) so the simulator cannot
/// send what a driver must refuse.
pub fn encode_telegram(address: u8, payload: &[u8]) -> Result<Vec<u8>, LmsError> {
    if payload.is_empty() || payload.len() > MAX_PAYLOAD_LEN {
        return Err(LmsError::PayloadLength(payload.len()));
    }
    let len = payload.len() as u16;
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len() + TRAILER_LEN);
    out.extend_from_slice(&[STX, address]);
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc16(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_status_request() {
        assert_eq!(
            encode_telegram(0x00, &[0x31]).unwrap(),
            [0x02, 0x00, 0x01, 0x00, 0x31, 0x15, 0x12]
        );
    }

    #[test]
    fn rejects_impossible_lengths() {
        assert_eq!(encode_telegram(0, &[]), Err(LmsError::PayloadLength(0)));
        assert_eq!(encode_telegram(0, &[0; 813]), Err(LmsError::PayloadLength(813)));
        assert!(encode_telegram(0, &[0; 812]).is_ok());
    }
}
