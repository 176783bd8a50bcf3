//! CANopen (CiA 301) services the robot uses: NMT, heartbeat, SYNC and expedited SDO.

use super::{CanError, CanFrame, check_node};

/// What a COB-ID carries, under the CiA 301 predefined connection set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CobFunction {
    Nmt,
    Sync,
    Emergency(u8),
    /// TPDO 1..=4 of a node (node -> bus).
    Tpdo(u8, u8),
    /// RPDO 1..=4 of a node (bus -> node).
    Rpdo(u8, u8),
    /// SDO server -> client (0x580 + node).
    SdoResponse(u8),
    /// SDO client -> server (0x600 + node).
    SdoRequest(u8),
    /// Heartbeat / boot-up (0x700 + node).
    Heartbeat(u8),
}

impl CobFunction {
    /// Classifies an 11-bit id; `None` for ids outside the predefined set (e.g. node 0 slots).
    pub fn of(id: u16) -> Option<Self> {
        if id == 0x000 {
            return Some(CobFunction::Nmt);
        }
        if id == 0x080 {
            return Some(CobFunction::Sync);
        }
        let node = (id & 0x7F) as u8;
        if node == 0 || id > CanFrame::MAX_ID {
            return None;
        }
        Some(match id & 0x780 {
            0x080 => CobFunction::Emergency(node),
            0x180 => CobFunction::Tpdo(1, node),
            0x200 => CobFunction::Rpdo(1, node),
            0x280 => CobFunction::Tpdo(2, node),
            0x300 => CobFunction::Rpdo(2, node),
            0x380 => CobFunction::Tpdo(3, node),
            0x400 => CobFunction::Rpdo(3, node),
            0x480 => CobFunction::Tpdo(4, node),
            0x500 => CobFunction::Rpdo(4, node),
            0x580 => CobFunction::SdoResponse(node),
            0x600 => CobFunction::SdoRequest(node),
            0x700 => CobFunction::Heartbeat(node),
            _ => return None,
        })
    }

    /// The 11-bit id of this function (the inverse of [`CobFunction::of`]), so receive filters
    /// and test frames are derived from the same table the decoders use instead of hand-typed ids;
    /// `None` for a node outside 1..=127 or a PDO number outside 1..=4.
    pub fn id(self) -> Option<u16> {
        let node_based = |base: u16, node: u8| (1..=127).contains(&node).then(|| base + u16::from(node));
        let pdo = |n: u8, first: u16| (1..=4).contains(&n).then(|| first + 0x100 * u16::from(n - 1));
        match self {
            CobFunction::Nmt => Some(0x000),
            CobFunction::Sync => Some(0x080),
            CobFunction::Emergency(node) => node_based(0x080, node),
            CobFunction::Tpdo(n, node) => node_based(pdo(n, 0x180)?, node),
            CobFunction::Rpdo(n, node) => node_based(pdo(n, 0x200)?, node),
            CobFunction::SdoResponse(node) => node_based(0x580, node),
            CobFunction::SdoRequest(node) => node_based(0x600, node),
            CobFunction::Heartbeat(node) => node_based(0x700, node),
        }
    }
}

/// NMT command specifiers (frame 0x000, `[cs, node]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtCommand {
    Start,
    Stop,
    EnterPreOperational,
    ResetNode,
    ResetCommunication,
}

impl NmtCommand {
    pub fn code(self) -> u8 {
        match self {
            NmtCommand::Start => 0x01,
            NmtCommand::Stop => 0x02,
            NmtCommand::EnterPreOperational => 0x80,
            NmtCommand::ResetNode => 0x81,
            NmtCommand::ResetCommunication => 0x82,
        }
    }

    fn from_code(c: u8) -> Result<Self, CanError> {
        Ok(match c {
            0x01 => NmtCommand::Start,
            0x02 => NmtCommand::Stop,
            0x80 => NmtCommand::EnterPreOperational,
            0x81 => NmtCommand::ResetNode,
            0x82 => NmtCommand::ResetCommunication,
            other => return Err(CanError::UnknownNmtCommand(other)),
        })
    }
}

/// NMT state a node reports in its heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtState {
    /// The one-time boot-up message.
    BootUp,
    Stopped,
    Operational,
    PreOperational,
}

impl NmtState {
    pub fn code(self) -> u8 {
        match self {
            NmtState::BootUp => 0x00,
            NmtState::Stopped => 0x04,
            NmtState::Operational => 0x05,
            NmtState::PreOperational => 0x7F,
        }
    }
}

/// NMT command to one node, or to all with `node == 0`.
pub fn encode_nmt(command: NmtCommand, node: u8) -> Result<CanFrame, CanError> {
    if node > 127 {
        return Err(CanError::BadNodeId(node));
    }
    CanFrame::new(0x000, &[command.code(), node])
}

/// Decodes an NMT frame into the command and the addressed node (0 = all).
pub fn decode_nmt(frame: &CanFrame) -> Result<(NmtCommand, u8), CanError> {
    let [cs, node] = frame.expect::<2>(0x000, "2")?;
    if node > 127 {
        return Err(CanError::BadNodeId(node));
    }
    Ok((NmtCommand::from_code(cs)?, node))
}

/// Heartbeat (or boot-up, state [`NmtState::BootUp`]) of `node`.
pub fn encode_heartbeat(node: u8, state: NmtState) -> Result<CanFrame, CanError> {
    CanFrame::new(0x700 + u16::from(check_node(node)?), &[state.code()])
}

/// Decodes a heartbeat into the sender and its state. Bit 7 is ignored: node-guarding replies
/// share this COB-ID and use it as a toggle bit.
pub fn decode_heartbeat(frame: &CanFrame) -> Result<(u8, NmtState), CanError> {
    let Some(CobFunction::Heartbeat(node)) = CobFunction::of(frame.id) else {
        return Err(CanError::UnexpectedId(frame.id));
    };
    let [state] = frame.expect::<1>(frame.id, "1")?;
    let state = match state & 0x7F {
        0x00 => NmtState::BootUp,
        0x04 => NmtState::Stopped,
        0x05 => NmtState::Operational,
        0x7F => NmtState::PreOperational,
        other => return Err(CanError::UnknownNmtState(other)),
    };
    Ok((node, state))
}

/// SYNC (0x080), with the optional CiA 301 v4.2 counter byte.
pub fn encode_sync(counter: Option<u8>) -> CanFrame {
    let data: &[u8] = match &counter {
        Some(c) => std::slice::from_ref(c),
        None => &[],
    };
    CanFrame::new(0x080, data).expect("SYNC is short")
}

/// Decodes a SYNC frame, returning its counter if it has one.
pub fn decode_sync(frame: &CanFrame) -> Result<Option<u8>, CanError> {
    let payload = frame.payload()?;
    if frame.id != 0x080 {
        return Err(CanError::WrongId {
            expected: 0x080,
            got: frame.id,
        });
    }
    match payload {
        [] => Ok(None),
        [c] => Ok(Some(*c)),
        _ => Err(CanError::WrongLength {
            expected: "0 or 1",
            got: frame.len,
        }),
    }
}

/// Data of an expedited SDO transfer: 1 to 4 bytes, little-endian on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SdoData {
    len: u8,
    bytes: [u8; 4],
}

impl SdoData {
    pub fn new(data: &[u8]) -> Result<Self, CanError> {
        if data.is_empty() || data.len() > 4 {
            return Err(CanError::SdoDataLength(data.len()));
        }
        let mut bytes = [0u8; 4];
        bytes[..data.len()].copy_from_slice(data);
        Ok(SdoData {
            len: data.len() as u8,
            bytes,
        })
    }

    pub fn u8(v: u8) -> Self {
        SdoData {
            len: 1,
            bytes: [v, 0, 0, 0],
        }
    }

    pub fn i8(v: i8) -> Self {
        Self::u8(v as u8)
    }

    pub fn u16(v: u16) -> Self {
        let [a, b] = v.to_le_bytes();
        SdoData {
            len: 2,
            bytes: [a, b, 0, 0],
        }
    }

    pub fn u32(v: u32) -> Self {
        SdoData {
            len: 4,
            bytes: v.to_le_bytes(),
        }
    }

    pub fn i32(v: i32) -> Self {
        SdoData {
            len: 4,
            bytes: v.to_le_bytes(),
        }
    }

    pub fn bytes(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }

    /// The value zero-extended to 32 bits.
    pub fn as_u32(&self) -> u32 {
        u32::from_le_bytes(self.bytes)
    }

    /// The value sign-extended from its own width (i8, i16, i24, i32).
    pub fn as_i32(&self) -> i32 {
        let shift = 32 - 8 * u32::from(self.len);
        ((self.as_u32() << shift) as i32) >> shift
    }
}

/// A 32-bit SDO abort code (CiA 301); a few that a drive or the simulator answers with are named.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SdoAbortCode(pub u32);

impl SdoAbortCode {
    pub const TIMEOUT: Self = SdoAbortCode(0x0504_0000);
    pub const INVALID_COMMAND_SPECIFIER: Self = SdoAbortCode(0x0504_0001);
    pub const WRITE_ONLY: Self = SdoAbortCode(0x0601_0001);
    pub const READ_ONLY: Self = SdoAbortCode(0x0601_0002);
    pub const NO_SUCH_OBJECT: Self = SdoAbortCode(0x0602_0000);
    pub const LENGTH_MISMATCH: Self = SdoAbortCode(0x0607_0010);
    pub const NO_SUCH_SUBINDEX: Self = SdoAbortCode(0x0609_0011);
    pub const VALUE_RANGE_EXCEEDED: Self = SdoAbortCode(0x0609_0030);
    pub const GENERAL_ERROR: Self = SdoAbortCode(0x0800_0000);
    pub const DEVICE_STATE: Self = SdoAbortCode(0x0800_0022);
}

/// Client -> server SDO (0x600 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoRequest {
    /// Expedited download (write): command byte 0x2F/0x2B/0x27/0x23 for 1/2/3/4 bytes.
    Download { index: u16, subindex: u8, data: SdoData },
    /// Upload (read) initiate: 0x40.
    Upload { index: u16, subindex: u8 },
    Abort {
        index: u16,
        subindex: u8,
        code: SdoAbortCode,
    },
}

/// Server -> client SDO (0x580 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoResponse {
    /// Download confirmed: 0x60.
    Downloaded { index: u16, subindex: u8 },
    /// Expedited upload: 0x4F/0x4B/0x47/0x43 for 1/2/3/4 bytes (0x42, size not given, = 4 bytes).
    Uploaded { index: u16, subindex: u8, data: SdoData },
    Abort {
        index: u16,
        subindex: u8,
        code: SdoAbortCode,
    },
}

fn sdo_frame(id: u16, cmd: u8, index: u16, subindex: u8, data: [u8; 4]) -> CanFrame {
    let [lo, hi] = index.to_le_bytes();
    CanFrame {
        id,
        len: 8,
        data: [cmd, lo, hi, subindex, data[0], data[1], data[2], data[3]],
    }
}

/// Expedited command byte for `len` data bytes on top of a base specifier (0x20 or 0x40).
fn expedited_cmd(base: u8, len: u8) -> u8 {
    base | ((4 - len) << 2) | 0x03
}

/// Data length of an expedited command byte with specifier `base`, if it is one.
fn expedited_len(cmd: u8, base: u8) -> Option<u8> {
    match cmd & !0x0C {
        c if c == base | 0x03 => Some(4 - ((cmd >> 2) & 0x03)),
        c if c == base | 0x02 && cmd & 0x0C == 0 => Some(4),
        _ => None,
    }
}

pub fn encode_sdo_request(node: u8, request: &SdoRequest) -> Result<CanFrame, CanError> {
    let id = 0x600 + u16::from(check_node(node)?);
    Ok(match *request {
        SdoRequest::Download {
            index,
            subindex,
            data,
        } => sdo_frame(id, expedited_cmd(0x20, data.len), index, subindex, data.bytes),
        SdoRequest::Upload { index, subindex } => sdo_frame(id, 0x40, index, subindex, [0; 4]),
        SdoRequest::Abort {
            index,
            subindex,
            code,
        } => sdo_frame(id, 0x80, index, subindex, code.0.to_le_bytes()),
    })
}

pub fn encode_sdo_response(node: u8, response: &SdoResponse) -> Result<CanFrame, CanError> {
    let id = 0x580 + u16::from(check_node(node)?);
    Ok(match *response {
        SdoResponse::Downloaded { index, subindex } => sdo_frame(id, 0x60, index, subindex, [0; 4]),
        SdoResponse::Uploaded {
            index,
            subindex,
            data,
        } => sdo_frame(id, expedited_cmd(0x40, data.len), index, subindex, data.bytes),
        SdoResponse::Abort {
            index,
            subindex,
            code,
        } => sdo_frame(id, 0x80, index, subindex, code.0.to_le_bytes()),
    })
}

/// Splits an 8-byte SDO frame into (node, command byte, index, subindex, data) after checking the
/// id range `base + 1 ..= base + 127`.
fn sdo_parts(frame: &CanFrame, base: u16) -> Result<(u8, u8, u16, u8, [u8; 4]), CanError> {
    let payload = frame.payload()?;
    if !(base + 1..=base + 127).contains(&frame.id) {
        return Err(CanError::UnexpectedId(frame.id));
    }
    let p: [u8; 8] = payload.try_into().map_err(|_| CanError::WrongLength {
        expected: "8",
        got: frame.len,
    })?;
    Ok((
        (frame.id - base) as u8,
        p[0],
        u16::from_le_bytes([p[1], p[2]]),
        p[3],
        [p[4], p[5], p[6], p[7]],
    ))
}

/// Decodes what a client sent to node `n` (the simulated drive's side). Segmented and block
/// transfers are rejected with their command byte.
pub fn decode_sdo_request(frame: &CanFrame) -> Result<(u8, SdoRequest), CanError> {
    let (node, cmd, index, subindex, d) = sdo_parts(frame, 0x600)?;
    let request = match cmd {
        0x40 => SdoRequest::Upload { index, subindex },
        0x80 => SdoRequest::Abort {
            index,
            subindex,
            code: SdoAbortCode(u32::from_le_bytes(d)),
        },
        _ => {
            let len = expedited_len(cmd, 0x20).ok_or(CanError::UnsupportedSdo(cmd))?;
            let data = SdoData::new(&d[..usize::from(len)])?;
            SdoRequest::Download {
                index,
                subindex,
                data,
            }
        }
    };
    Ok((node, request))
}

/// Decodes what node `n` answered (the driver's side).
pub fn decode_sdo_response(frame: &CanFrame) -> Result<(u8, SdoResponse), CanError> {
    let (node, cmd, index, subindex, d) = sdo_parts(frame, 0x580)?;
    let response = match cmd {
        0x60 => SdoResponse::Downloaded { index, subindex },
        0x80 => SdoResponse::Abort {
            index,
            subindex,
            code: SdoAbortCode(u32::from_le_bytes(d)),
        },
        _ => {
            let len = expedited_len(cmd, 0x40).ok_or(CanError::UnsupportedSdo(cmd))?;
            let data = SdoData::new(&d[..usize::from(len)])?;
            SdoResponse::Uploaded {
                index,
                subindex,
                data,
            }
        }
    };
    Ok((node, response))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(f: &CanFrame) -> String {
        let data: String = f.payload().unwrap().iter().map(|b| format!("{b:02X}")).collect();
        format!("{:03X}#{data}", f.id)
    }

    #[test]
    fn cob_ids_round_trip_through_the_function_table() {
        for id in 0..=CanFrame::MAX_ID {
            if let Some(f) = CobFunction::of(id) {
                assert_eq!(f.id(), Some(id), "{f:?}");
            }
        }
        assert_eq!(CobFunction::Tpdo(1, 16).id(), Some(0x190));
        assert_eq!(CobFunction::Rpdo(4, 2).id(), Some(0x502));
        assert_eq!(CobFunction::Heartbeat(0).id(), None);
        assert_eq!(CobFunction::Tpdo(5, 1).id(), None);
    }

    #[test]
    fn public_enable_sequence_bytes() {
        // The cansend lines in shared/reference/can-and-serial.md.
        let w = |index, data| {
            encode_sdo_request(
                1,
                &SdoRequest::Download {
                    index,
                    subindex: 0,
                    data,
                },
            )
            .unwrap()
        };
        assert_eq!(hex(&w(0x6060, SdoData::i8(3))), "601#2F60600003000000");
        assert_eq!(hex(&w(0x6040, SdoData::u16(0x06))), "601#2B40600006000000");
        assert_eq!(hex(&w(0x6040, SdoData::u16(0x07))), "601#2B40600007000000");
        assert_eq!(hex(&w(0x6040, SdoData::u16(0x0F))), "601#2B4060000F000000");
        assert_eq!(hex(&w(0x60FF, SdoData::i32(-100))), "601#23FF60009CFFFFFF");
        assert_eq!(hex(&encode_nmt(NmtCommand::Start, 1).unwrap()), "000#0101");
        assert_eq!(hex(&encode_nmt(NmtCommand::Start, 0x0A).unwrap()), "000#010A");
        assert_eq!(hex(&encode_heartbeat(0x0A, NmtState::BootUp).unwrap()), "70A#00");
    }

    #[test]
    fn sdo_round_trips_and_rejections() {
        let reqs = [
            SdoRequest::Download {
                index: 0x6040,
                subindex: 0,
                data: SdoData::u16(0x0F),
            },
            SdoRequest::Download {
                index: 0x2000,
                subindex: 3,
                data: SdoData::new(&[1, 2, 3]).unwrap(),
            },
            SdoRequest::Upload {
                index: 0x6041,
                subindex: 0,
            },
            SdoRequest::Abort {
                index: 0x6041,
                subindex: 0,
                code: SdoAbortCode::TIMEOUT,
            },
        ];
        for r in reqs {
            assert_eq!(
                decode_sdo_request(&encode_sdo_request(5, &r).unwrap()),
                Ok((5, r))
            );
        }
        let resps = [
            SdoResponse::Downloaded {
                index: 0x6040,
                subindex: 0,
            },
            SdoResponse::Uploaded {
                index: 0x606C,
                subindex: 0,
                data: SdoData::i32(-5),
            },
            SdoResponse::Uploaded {
                index: 0x6061,
                subindex: 0,
                data: SdoData::i8(-1),
            },
            SdoResponse::Abort {
                index: 0x1234,
                subindex: 1,
                code: SdoAbortCode::NO_SUCH_OBJECT,
            },
        ];
        for r in resps {
            assert_eq!(
                decode_sdo_response(&encode_sdo_response(5, &r).unwrap()),
                Ok((5, r))
            );
        }
        let mut seg = encode_sdo_request(5, &reqs[0]).unwrap();
        seg.data[0] = 0x21; // segmented download initiate
        assert_eq!(decode_sdo_request(&seg), Err(CanError::UnsupportedSdo(0x21)));
        let mut short = encode_sdo_request(5, &reqs[0]).unwrap();
        short.len = 7;
        assert!(matches!(
            decode_sdo_request(&short),
            Err(CanError::WrongLength { .. })
        ));
        let resp_on_req_id = encode_sdo_response(5, &resps[0]).unwrap();
        assert_eq!(
            decode_sdo_request(&resp_on_req_id),
            Err(CanError::UnexpectedId(0x585))
        );
        let size_not_given = CanFrame::new(0x585, &[0x42, 0x6C, 0x60, 0, 1, 2, 3, 4]).unwrap();
        let (_, SdoResponse::Uploaded { data, .. }) = decode_sdo_response(&size_not_given).unwrap() else {
            panic!()
        };
        assert_eq!(data.bytes(), &[1, 2, 3, 4]);
    }

    #[test]
    fn sdo_data_sign_extension() {
        assert_eq!(SdoData::i8(-3).as_i32(), -3);
        assert_eq!(SdoData::u16(0xFFFE).as_i32(), -2);
        assert_eq!(SdoData::u16(0xFFFE).as_u32(), 0xFFFE);
        assert_eq!(SdoData::i32(i32::MIN).as_i32(), i32::MIN);
        assert_eq!(SdoData::new(&[]), Err(CanError::SdoDataLength(0)));
    }

    #[test]
    fn nmt_heartbeat_sync_rejections() {
        assert_eq!(
            decode_nmt(&CanFrame::new(0, &[0x03, 1]).unwrap()),
            Err(CanError::UnknownNmtCommand(3))
        );
        assert!(matches!(
            decode_nmt(&CanFrame::new(0, &[0x01]).unwrap()),
            Err(CanError::WrongLength { .. })
        ));
        assert_eq!(
            decode_nmt(&CanFrame::new(0, &[0x81, 0]).unwrap()),
            Ok((NmtCommand::ResetNode, 0))
        );
        assert_eq!(
            decode_heartbeat(&CanFrame::new(0x710, &[0x85]).unwrap()),
            Ok((16, NmtState::Operational))
        );
        assert_eq!(
            decode_heartbeat(&CanFrame::new(0x710, &[0x06]).unwrap()),
            Err(CanError::UnknownNmtState(6))
        );
        assert_eq!(
            decode_heartbeat(&CanFrame::new(0x610, &[0x05]).unwrap()),
            Err(CanError::UnexpectedId(0x610))
        );
        assert_eq!(
            encode_heartbeat(0, NmtState::Operational),
            Err(CanError::BadNodeId(0))
        );
        assert_eq!(decode_sync(&encode_sync(Some(7))), Ok(Some(7)));
        assert_eq!(decode_sync(&encode_sync(None)), Ok(None));
        assert!(decode_sync(&CanFrame::new(0x080, &[1, 2]).unwrap()).is_err());
    }

    #[test]
    fn cob_ids_classify() {
        assert_eq!(CobFunction::of(0x190), Some(CobFunction::Tpdo(1, 16)));
        assert_eq!(CobFunction::of(0x201), Some(CobFunction::Rpdo(1, 1)));
        assert_eq!(CobFunction::of(0x581), Some(CobFunction::SdoResponse(1)));
        assert_eq!(CobFunction::of(0x77F), Some(CobFunction::Heartbeat(127)));
        assert_eq!(CobFunction::of(0x081), Some(CobFunction::Emergency(1)));
        assert_eq!(CobFunction::of(0x180), None);
        assert_eq!(CobFunction::of(0x7E5), None);
    }
}
