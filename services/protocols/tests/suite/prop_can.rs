//! Property tests of the CAN decoders against arbitrary frames.

use crate::common;

use proptest::prelude::*;
use stair_protocols::can::{
    CanFrame, Cia402State, CobFunction, GyroFrameFormat, GyroSample, Rpdo1, SdoData, SdoRequest, SdoResponse,
    Tpdo1, decode_heartbeat, decode_nmt, decode_sdo_request, decode_sdo_response, decode_sync,
    encode_sdo_request, encode_sdo_response, next_controlword,
};

fn any_frame() -> impl Strategy<Value = CanFrame> {
    prop_oneof![
        (any::<u16>(), any::<u8>(), any::<[u8; 8]>()).prop_map(|(id, len, data)| CanFrame { id, len, data }),
        (0u16..0x800, 0u8..=8, any::<[u8; 8]>()).prop_map(|(id, len, data)| CanFrame { id, len, data }),
        (0u8..=8, any::<[u8; 8]>()).prop_map(|(len, data)| CanFrame { id: 0x190, len, data }),
    ]
}

fn sdo_data() -> impl Strategy<Value = SdoData> {
    prop::collection::vec(any::<u8>(), 1..=4).prop_map(|v| SdoData::new(&v).unwrap())
}

proptest! {
    #![proptest_config(common::proptest_config(512))]

    #[test]
    fn decoders_never_panic_and_gyro_accepts_only_its_frame(frame in any_frame()) {
        let gyro = GyroFrameFormat::new(16, 0.00625).unwrap();
        let _ = (decode_nmt(&frame), decode_heartbeat(&frame), decode_sync(&frame));
        let _ = (decode_sdo_request(&frame), decode_sdo_response(&frame), CobFunction::of(frame.id));
        let _ = (Rpdo1::decode(&frame, 16), Tpdo1::decode(&frame, 16));
        if let Ok(sample) = gyro.decode(&frame) {
            prop_assert!(frame.id == 0x190 && frame.len == 8 && frame.data[7] & 0xC0 == 0);
            prop_assert_eq!(gyro.encode(&sample), frame);
        }
    }

    #[test]
    fn gyro_samples_round_trip(seq in any::<u8>(), counts in any::<[i16; 3]>(), valid in any::<[bool; 3]>(), saturated in any::<[bool; 3]>()) {
        let gyro = GyroFrameFormat::new(16, 0.00625).unwrap();
        let s = GyroSample { sequence: seq, counts, valid, saturated };
        prop_assert_eq!(gyro.decode(&gyro.encode(&s)), Ok(s));
    }

    #[test]
    fn gyro_rates_quantise_within_half_a_count(rates in any::<[f64; 3]>().prop_map(|r| r.map(|x| (x % 1.0) * 200.0))) {
        let gyro = GyroFrameFormat::new(16, 0.00625).unwrap();
        let s = gyro.sample_from_rates(0, rates);
        let back = gyro.rates_deg_s(&gyro.decode(&gyro.encode(&s)).unwrap());
        for a in 0..3 {
            prop_assert!((back[a].unwrap() - rates[a]).abs() <= 0.5 * 0.00625 + 1e-12);
        }
    }

    #[test]
    fn sdo_and_pdo_round_trip(node in 1u8..=127, index in any::<u16>(), sub in any::<u8>(), data in sdo_data(), cw in any::<u16>(), v in any::<i32>()) {
        let req = SdoRequest::Download { index, subindex: sub, data };
        prop_assert_eq!(decode_sdo_request(&encode_sdo_request(node, &req).unwrap()), Ok((node, req)));
        let resp = SdoResponse::Uploaded { index, subindex: sub, data };
        prop_assert_eq!(decode_sdo_response(&encode_sdo_response(node, &resp).unwrap()), Ok((node, resp)));
        let r = Rpdo1 { controlword: cw, target_velocity: v };
        prop_assert_eq!(Rpdo1::decode(&r.encode(node).unwrap(), node), Ok(r));
        let t = Tpdo1 { statusword: cw, actual_velocity: v };
        prop_assert_eq!(Tpdo1::decode(&t.encode(node).unwrap(), node), Ok(t));
    }

    #[test]
    fn statusword_decoding_is_consistent(sw in any::<u16>()) {
        if let Ok(state) = Cia402State::from_statusword(sw) {
            prop_assert_eq!(Cia402State::from_statusword(state.statusword()), Ok(state));
        }
    }

    #[test]
    fn any_reachable_state_is_driven_to_operation_enabled(sw in any::<u16>(), previous in any::<u16>()) {
        let Ok(mut state) = Cia402State::from_statusword(sw) else { return Ok(()) };
        if matches!(state, Cia402State::NotReadyToSwitchOn | Cia402State::FaultReactionActive) {
            return Ok(()); // these leave on their own, not by command
        }
        let mut previous = previous;
        for _ in 0..6 {
            let cw = next_controlword(state, previous).unwrap();
            state = state.on_controlword(previous, cw);
            previous = cw;
        }
        prop_assert_eq!(state, Cia402State::OperationEnabled);
    }
}
