//! CAN: the frame value type, CANopen (CiA 301) services, CiA 402 drive profile, and the gyro
//! board's rate frame.
//!
//! No socket here: the acquisition process moves [`CanFrame`]s between this code and socketcan (on
//! the robot) or the simulator's virtual bus, so everything above the socket is testable on a
//! machine without kernel CAN.

pub mod audit;
pub mod candump;
mod canopen;
mod cia402;
mod gyro;
pub mod kernel_error;

pub use canopen::{
    CobFunction, NmtCommand, NmtState, SdoAbortCode, SdoData, SdoRequest, SdoResponse, decode_heartbeat,
    decode_nmt, decode_sdo_request, decode_sdo_response, decode_sync, encode_heartbeat, encode_nmt,
    encode_sdo_request, encode_sdo_response, encode_sync,
};
pub use cia402::{
    Cia402State, ControlCommand, ModeOfOperation, Rpdo1, Tpdo1, controlword, next_controlword, objects,
};
pub use gyro::{GyroFrameFormat, GyroSample};
pub use kernel_error::{ErrorClass, KernelErrorFrame};

/// Why a CAN frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CanError {
    #[error("identifier 0x{0:X} is not an 11-bit standard id")]
    IdOutOfRange(u16),
    #[error("data length {0} exceeds 8")]
    LengthOutOfRange(u8),
    #[error("frame id 0x{got:03X}, expected 0x{expected:03X}")]
    WrongId { expected: u16, got: u16 },
    #[error("frame id 0x{0:03X} is not of the expected kind")]
    UnexpectedId(u16),
    #[error("data length {got}, expected {expected}")]
    WrongLength { expected: &'static str, got: u8 },
    #[error("node id {0} outside 1..=127")]
    BadNodeId(u8),
    #[error("unknown NMT command specifier 0x{0:02X}")]
    UnknownNmtCommand(u8),
    #[error("unknown NMT state 0x{0:02X}")]
    UnknownNmtState(u8),
    #[error("SDO command byte 0x{0:02X} is not an expedited transfer this crate supports")]
    UnsupportedSdo(u8),
    #[error("SDO data length {0} outside 1..=4")]
    SdoDataLength(usize),
    #[error("reserved status bits 0x{0:02X} set")]
    ReservedBits(u8),
    #[error("statusword 0x{0:04X} matches no CiA 402 state")]
    UnknownStatusword(u16),
    #[error("gyro resolution must be finite and positive")]
    BadResolution,
}

/// A classic CAN 2.0A data frame: 11-bit id, up to 8 data bytes. A plain value so it converts to
/// and from socketcan's or the virtual bus's frame type without this crate depending on either.
///
/// Fields are public for that conversion; every decoder re-checks `id <= 0x7FF` and `len <= 8`, so
/// a frame built by hand with bad fields is rejected, never misread. Equality ignores the bytes
/// beyond `len` (they are not on the wire).
#[derive(Debug, Clone, Copy, Default)]
pub struct CanFrame {
    pub id: u16,
    pub len: u8,
    pub data: [u8; 8],
}

impl CanFrame {
    fn wire_data(&self) -> &[u8] {
        &self.data[..usize::from(self.len.min(8))]
    }
}

impl PartialEq for CanFrame {
    fn eq(&self, other: &Self) -> bool {
        self.id == other.id && self.len == other.len && self.wire_data() == other.wire_data()
    }
}

impl Eq for CanFrame {}

impl std::hash::Hash for CanFrame {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        (self.id, self.len, self.wire_data()).hash(state);
    }
}

impl CanFrame {
    /// Largest standard identifier.
    pub const MAX_ID: u16 = 0x7FF;

    /// A frame with `data` (at most 8 bytes) on `id` (at most 0x7FF).
    pub fn new(id: u16, data: &[u8]) -> Result<Self, CanError> {
        if id > Self::MAX_ID {
            return Err(CanError::IdOutOfRange(id));
        }
        if data.len() > 8 {
            return Err(CanError::LengthOutOfRange(data.len().min(255) as u8));
        }
        let mut bytes = [0u8; 8];
        bytes[..data.len()].copy_from_slice(data);
        Ok(CanFrame {
            id,
            len: data.len() as u8,
            data: bytes,
        })
    }

    /// The data bytes (`len` of them), after checking the frame is well-formed.
    pub fn payload(&self) -> Result<&[u8], CanError> {
        if self.id > Self::MAX_ID {
            return Err(CanError::IdOutOfRange(self.id));
        }
        if self.len > 8 {
            return Err(CanError::LengthOutOfRange(self.len));
        }
        Ok(&self.data[..usize::from(self.len)])
    }

    /// The payload if the frame has exactly `id` and `N` data bytes.
    pub(crate) fn expect<const N: usize>(&self, id: u16, what: &'static str) -> Result<[u8; N], CanError> {
        let payload = self.payload()?;
        if self.id != id {
            return Err(CanError::WrongId {
                expected: id,
                got: self.id,
            });
        }
        payload.try_into().map_err(|_| CanError::WrongLength {
            expected: what,
            got: self.len,
        })
    }
}

pub(crate) fn check_node(node: u8) -> Result<u8, CanError> {
    if (1..=127).contains(&node) {
        Ok(node)
    } else {
        Err(CanError::BadNodeId(node))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_invariants() {
        assert_eq!(CanFrame::new(0x800, &[]), Err(CanError::IdOutOfRange(0x800)));
        assert_eq!(CanFrame::new(0x10, &[0; 9]), Err(CanError::LengthOutOfRange(9)));
        let f = CanFrame::new(0x7FF, &[1, 2, 3]).unwrap();
        assert_eq!(f.payload().unwrap(), &[1, 2, 3]);
        let bad = CanFrame {
            id: 0x10,
            len: 12,
            data: [0; 8],
        };
        assert_eq!(bad.payload(), Err(CanError::LengthOutOfRange(12)));
    }
}
