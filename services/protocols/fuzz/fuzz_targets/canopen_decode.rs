//! Arbitrary CAN frames (any id, any length byte) through every CAN decoder.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stair_protocols::can::{
    CanFrame, Cia402State, CobFunction, GyroFrameFormat, Rpdo1, Tpdo1, decode_heartbeat, decode_nmt,
    decode_sdo_request, decode_sdo_response, decode_sync, encode_sdo_request, encode_sdo_response,
};

fuzz_target!(|data: &[u8]| {
    if data.len() < 11 {
        return;
    }
    let mut bytes = [0u8; 8];
    bytes.copy_from_slice(&data[3..11]);
    let frame = CanFrame {
        id: u16::from_le_bytes([data[0], data[1]]),
        len: data[2],
        data: bytes,
    };
    let _ = (
        decode_nmt(&frame),
        decode_heartbeat(&frame),
        decode_sync(&frame),
        CobFunction::of(frame.id),
    );
    if let Ok((node, req)) = decode_sdo_request(&frame) {
        let again = encode_sdo_request(node, &req).unwrap();
        assert_eq!(decode_sdo_request(&again), Ok((node, req)));
    }
    if let Ok((node, resp)) = decode_sdo_response(&frame) {
        let again = encode_sdo_response(node, &resp).unwrap();
        assert_eq!(decode_sdo_response(&again), Ok((node, resp)));
    }
    let node = (data[0] & 0x7F).max(1);
    if let Ok(t) = Tpdo1::decode(&frame, node) {
        let _ = t.state();
        assert_eq!(t.encode(node).unwrap(), frame);
    }
    if let Ok(r) = Rpdo1::decode(&frame, node) {
        assert_eq!(r.encode(node).unwrap(), frame);
    }
    if let Ok(state) = Cia402State::from_statusword(u16::from_le_bytes([bytes[0], bytes[1]])) {
        let _ = state.on_controlword(
            u16::from_le_bytes([bytes[2], bytes[3]]),
            u16::from_le_bytes([bytes[4], bytes[5]]),
        );
    }
    let gyro = GyroFrameFormat::new(node, 0.00625).unwrap();
    if let Ok(sample) = gyro.decode(&frame) {
        assert_eq!(gyro.encode(&sample), frame);
        let _ = gyro.rates_rad_s(&sample);
    }
});
