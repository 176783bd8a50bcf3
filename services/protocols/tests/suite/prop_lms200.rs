//! Property tests of the LMS-200 stream parser and codecs against bad input.

use crate::common;

use proptest::prelude::*;
use stair_protocols::lms200::{
    BaudRate, HostCommand, Lms200Event, Lms200Parser, LmsReply, OperatingMode, RangeFormat, RangeUnit, Scan,
    StatusByte, encode_telegram,
};

/// Every telegram payload the parser emitted for `chunks`, after the line went idle.
fn payloads(parser: &mut Lms200Parser, chunks: &[&[u8]]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut take = |e: Lms200Event| {
        if let Lms200Event::Telegram(t) = e {
            out.push(t.payload)
        }
    };
    for c in chunks {
        parser.push(c).for_each(&mut take);
    }
    parser.flush().for_each(&mut take);
    out
}

fn payload() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        4 => prop::collection::vec(any::<u8>(), 1..64),
        1 => prop::collection::vec(any::<u8>(), 700..=812),
    ]
}

fn garbage() -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(any::<u8>(), 0..48)
}

fn cuts() -> impl Strategy<Value = Vec<usize>> {
    prop::collection::vec(any::<usize>(), 0..8)
}

fn host_command() -> impl Strategy<Value = HostCommand> {
    let baud = prop_oneof![
        Just(BaudRate::B9600),
        Just(BaudRate::B19200),
        Just(BaudRate::B38400),
        Just(BaudRate::B500000)
    ];
    prop_oneof![
        any::<[u8; 8]>()
            .prop_map(|password| HostCommand::SwitchMode(OperatingMode::Installation { password })),
        Just(HostCommand::SwitchMode(OperatingMode::StreamAllValues)),
        Just(HostCommand::SwitchMode(OperatingMode::ValuesOnRequest)),
        baud.prop_map(|b| HostCommand::SwitchMode(OperatingMode::Baud(b))),
        Just(HostCommand::RequestScan),
        Just(HostCommand::RequestStatus),
        Just(HostCommand::RequestType),
        Just(HostCommand::RequestConfig),
        (any::<u16>(), any::<u16>()).prop_map(|(angle_deg, resolution_cdeg)| HostCommand::SetVariant {
            angle_deg,
            resolution_cdeg
        }),
    ]
}

fn scan13() -> impl Strategy<Value = Scan> {
    let beam = prop_oneof![9 => 0u16..8191, 1 => Just(Scan::NO_ECHO)];
    (
        prop::collection::vec((beam, 0u8..8), 0..=401),
        any::<u8>(),
        0u8..4,
    )
        .prop_map(|(beams, status, partial)| Scan {
            ranges_mm: beams.iter().map(|b| b.0).collect(),
            flags: beams.iter().map(|b| b.1).collect(),
            unit: RangeUnit::Millimetre,
            partial_scan_index: partial,
            realtime_index: None,
            status: StatusByte(status),
        })
}

proptest! {
    #![proptest_config(common::proptest_config(256))]

    #[test]
    fn random_bytes_never_panic_and_emit_only_bytes_that_were_sent(
        bytes in prop::collection::vec(any::<u8>(), 0..2048),
        cuts in cuts(),
    ) {
        let mut p = Lms200Parser::for_replies();
        let got = payloads(&mut p, &common::chunks(&bytes, &cuts));
        for payload in &got {
            let wire = encode_telegram(0x80, payload).unwrap();
            prop_assert!(bytes.windows(wire.len()).any(|w| w == wire.as_slice()));
            for format in [RangeFormat::Bits13, RangeFormat::Bits14, RangeFormat::Bits15, RangeFormat::Bits16] {
                let _ = LmsReply::decode(payload, format);
            }
        }
        prop_assert_eq!(p.counters().telegrams_ok, got.len() as u64);
        prop_assert_eq!(p.buffered(), 0);
    }

    #[test]
    fn valid_frames_between_garbage_are_all_found_in_order(
        frames in prop::collection::vec((garbage(), payload()), 1..5),
        tail in garbage(),
        cuts in cuts(),
    ) {
        let mut stream = Vec::new();
        for (g, p) in &frames {
            stream.extend_from_slice(g);
            stream.extend_from_slice(&encode_telegram(0x80, p).unwrap());
        }
        stream.extend_from_slice(&tail);
        let got = payloads(&mut Lms200Parser::for_replies(), &common::chunks(&stream, &cuts));
        let want: Vec<Vec<u8>> = frames.into_iter().map(|(_, p)| p).collect();
        prop_assert_eq!(got, want);
    }

    #[test]
    fn truncated_frame_is_dropped_and_the_next_one_taken(
        first in payload(), cut in any::<prop::sample::Index>(), next in payload(), cuts in cuts(),
    ) {
        let a = encode_telegram(0x80, &first).unwrap();
        let mut stream = a[..cut.index(a.len())].to_vec();
        stream.extend_from_slice(&encode_telegram(0x80, &next).unwrap());
        let got = payloads(&mut Lms200Parser::for_replies(), &common::chunks(&stream, &cuts));
        prop_assert_eq!(got, vec![next]);
    }

    #[test]
    fn a_bit_flip_rejects_that_frame_only(
        first in payload(), at in any::<prop::sample::Index>(), bit in 0u8..8, next in payload(),
    ) {
        let mut stream = encode_telegram(0x80, &first).unwrap();
        let i = at.index(stream.len());
        stream[i] ^= 1 << bit;
        stream.extend_from_slice(&encode_telegram(0x80, &next).unwrap());
        let got = payloads(&mut Lms200Parser::for_replies(), &[&stream]);
        prop_assert_eq!(got, vec![next]);
    }

    #[test]
    fn wrong_crc_and_oversize_length_are_counted(first in payload(), delta in 1u16.., len in 813u16..) {
        let mut bad_crc = encode_telegram(0x80, &first).unwrap();
        let n = bad_crc.len();
        let crc = u16::from_le_bytes([bad_crc[n - 2], bad_crc[n - 1]]).wrapping_add(delta);
        bad_crc[n - 2..].copy_from_slice(&crc.to_le_bytes());
        let mut oversize = vec![0x02, 0x80];
        oversize.extend_from_slice(&len.to_le_bytes());
        let good = encode_telegram(0x80, &[0xA0, 0x00, 0x10]).unwrap();
        let stream = [bad_crc, oversize, good].concat();
        let mut p = Lms200Parser::for_replies();
        prop_assert_eq!(payloads(&mut p, &[&stream]), vec![vec![0xA0, 0x00, 0x10]]);
        let c = p.counters();
        prop_assert!(c.crc_errors >= 1);
        prop_assert!(c.oversize_lengths >= 1);
        prop_assert_eq!(c.telegrams_ok, 1);
    }

    #[test]
    fn host_commands_round_trip_through_the_command_parser(
        commands in prop::collection::vec(host_command(), 1..6), cuts in cuts(),
    ) {
        let stream: Vec<u8> = commands.iter().flat_map(HostCommand::encode).collect();
        let got = payloads(&mut Lms200Parser::for_commands(), &common::chunks(&stream, &cuts));
        let decoded: Vec<HostCommand> = got.iter().map(|p| HostCommand::decode(p).unwrap()).collect();
        prop_assert_eq!(decoded, commands);
    }

    #[test]
    fn scans_round_trip(scan in scan13(), cuts in cuts()) {
        let wire = LmsReply::Scan(scan.clone()).encode(RangeFormat::Bits13).unwrap();
        let got = payloads(&mut Lms200Parser::for_replies(), &common::chunks(&wire, &cuts));
        prop_assert_eq!(got.len(), 1);
        prop_assert_eq!(LmsReply::decode(&got[0], RangeFormat::Bits13).unwrap(), LmsReply::Scan(scan));
    }

    #[test]
    fn payload_decoders_never_panic(payload in prop::collection::vec(any::<u8>(), 0..900)) {
        let _ = HostCommand::decode(&payload);
        for format in [RangeFormat::Bits13, RangeFormat::Bits14, RangeFormat::Bits15, RangeFormat::Bits16] {
            if let Ok(LmsReply::Scan(s)) = LmsReply::decode(&payload, format) {
                // A scan that decoded re-encodes to the very same bytes: nothing was invented or lost.
                prop_assert_eq!(LmsReply::Scan(s).payload(format).unwrap(), payload.clone());
            }
        }
    }
}

#[test]
fn three_frames_split_at_every_byte_boundary() {
    let frames = [
        vec![0xA0, 0x00, 0x10],
        vec![0xB0, 0x01, 0x40, 0x02, 0x80, 0x10],
        vec![0xBB, 1, 0xB4, 0, 0x32, 0, 0x10],
    ];
    let stream: Vec<u8> = frames
        .iter()
        .flat_map(|p| encode_telegram(0x80, p).unwrap())
        .collect();
    for i in 0..=stream.len() {
        for j in i..=stream.len() {
            let got = payloads(
                &mut Lms200Parser::for_replies(),
                &[&stream[..i], &stream[i..j], &stream[j..]],
            );
            assert_eq!(got, frames, "split at {i}, {j}");
        }
    }
}
