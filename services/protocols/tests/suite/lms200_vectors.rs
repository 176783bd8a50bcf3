//! The LMS-200 against real and published byte vectors (shared/data/sick).

use crate::common;

use stair_protocols::lms200::{
    BaudRate, DEFAULT_PASSWORD, HostCommand, Lms200Event, Lms200Parser, LmsReply, ModeSwitchResult,
    OperatingMode, RangeFormat, RangeUnit, Scan, StatusByte, Telegram, crc16,
};

/// (name, bytes) of every line of command_telegrams_computed.txt. Names are separated from the hex
/// by the fixed 23-column layout of the file (the names contain spaces and hex-looking words).
fn vectors() -> Vec<(String, Vec<u8>)> {
    let text = String::from_utf8(common::read_data("sick/command_telegrams_computed.txt")).unwrap();
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let at = l.find(" 02 ").expect("telegram starts with STX") + 1;
            (l[..at].trim().to_string(), common::parse_hex(&l[at..]))
        })
        .collect()
}

fn expected_command(name: &str) -> HostCommand {
    use HostCommand::*;
    match name {
        "monitor stream 0x24" => SwitchMode(OperatingMode::StreamAllValues),
        "stop stream 0x25" => SwitchMode(OperatingMode::ValuesOnRequest),
        "38400" => SwitchMode(OperatingMode::Baud(BaudRate::B38400)),
        "19200" => SwitchMode(OperatingMode::Baud(BaudRate::B19200)),
        "9600" => SwitchMode(OperatingMode::Baud(BaudRate::B9600)),
        "500k" => SwitchMode(OperatingMode::Baud(BaudRate::B500000)),
        "status 0x31" => RequestStatus,
        "type 0x3A" => RequestType,
        "install mode" => SwitchMode(OperatingMode::Installation {
            password: DEFAULT_PASSWORD,
        }),
        "variant 180/0.5" => SetVariant {
            angle_deg: 180,
            resolution_cdeg: 50,
        },
        "variant 180/1" => SetVariant {
            angle_deg: 180,
            resolution_cdeg: 100,
        },
        "variant 100/0.25" => SetVariant {
            angle_deg: 100,
            resolution_cdeg: 25,
        },
        "req values 0x30 0x01" => RequestScan,
        other => panic!("vector {other:?} has no expected command"),
    }
}

fn only_telegram(parser: &mut Lms200Parser, bytes: &[u8]) -> Telegram {
    let mut events: Vec<_> = parser.push(bytes).collect();
    events.extend(parser.flush());
    match events.as_slice() {
        [Lms200Event::Telegram(t)] => t.clone(),
        other => panic!("expected one telegram, got {other:?}"),
    }
}

#[test]
fn every_published_vector_has_a_valid_crc_and_round_trips() {
    let all = vectors();
    assert_eq!(all.len(), 15, "vector file changed");
    for (name, bytes) in all {
        let n = bytes.len();
        assert_eq!(
            crc16(&bytes[..n - 2]),
            u16::from_le_bytes([bytes[n - 2], bytes[n - 1]]),
            "{name}"
        );
        if bytes[1] == 0x00 {
            let t = only_telegram(&mut Lms200Parser::for_commands(), &bytes);
            let command = HostCommand::decode(&t.payload).unwrap();
            assert_eq!(command, expected_command(&name), "{name}");
            assert_eq!(command.encode(), bytes, "{name}: encoding");
        } else {
            let t = only_telegram(&mut Lms200Parser::for_replies(), &bytes);
            let reply = LmsReply::decode(&t.payload, RangeFormat::Bits13).unwrap();
            let status = if name.ends_with("status10") { 0x10 } else { 0x00 };
            assert_eq!(
                reply,
                LmsReply::ModeSwitch {
                    result: ModeSwitchResult::Ok,
                    status: StatusByte(status)
                }
            );
            assert_eq!(
                reply.encode(RangeFormat::Bits13).unwrap(),
                bytes,
                "{name}: encoding"
            );
        }
    }
}

#[test]
fn real_ack_capture_yields_ack_then_reply() {
    // escrowdis/fusion lrf_controller.h ACK_baudrate[]: the handshake byte before the reply.
    let capture = common::parse_hex("06 02 80 03 00 A0 00 10 16 0A");
    let mut p = Lms200Parser::for_replies();
    let events: Vec<_> = p.push(&capture).collect();
    assert_eq!(events[0], Lms200Event::Ack);
    assert!(matches!(&events[1], Lms200Event::Telegram(t) if t.payload == [0xA0, 0x00, 0x10]));
}

fn real_scan_bytes() -> Vec<u8> {
    let bin = common::read_data("sick/usick_sim361.bin");
    let txt = String::from_utf8(common::read_data("sick/usick_sim361.txt")).unwrap();
    // The text copy keeps the source's one '*' separator; both must be the same telegram.
    assert_eq!(common::parse_hex(&txt.replace('*', " ")), bin);
    bin
}

#[test]
fn real_732_byte_scan_telegram() {
    let bytes = real_scan_bytes();
    assert_eq!(bytes.len(), 732);
    assert_eq!(&bytes[..7], &[0x02, 0x80, 0xD6, 0x02, 0xB0, 0x69, 0x41]);
    assert_eq!(crc16(&bytes[..730]), 0x4764);

    let t = only_telegram(&mut Lms200Parser::for_replies(), &bytes);
    assert_eq!(t.payload.len(), 726);

    // Default 8 m measuring mode: 13-bit ranges, flags above. 89 values carry flag bit 13 (field A).
    let LmsReply::Scan(s13) = LmsReply::decode(&t.payload, RangeFormat::Bits13).unwrap() else {
        panic!()
    };
    assert_eq!(s13.ranges_mm.len(), 361);
    assert_eq!(
        (s13.unit, s13.partial_scan_index, s13.status),
        (RangeUnit::Millimetre, 0, StatusByte(0x10))
    );
    assert_eq!(s13.realtime_index, None);
    assert_eq!((s13.ranges_mm[0], s13.ranges_mm[360]), (2251, 1304));
    assert_eq!(*s13.ranges_mm.iter().min().unwrap(), 407);
    assert_eq!(*s13.ranges_mm.iter().max().unwrap(), 4769);
    assert_eq!(s13.flags.iter().filter(|&&f| f == 0b001).count(), 89);
    assert!(s13.flags.iter().all(|&f| f <= 1));
    assert!(!s13.ranges_mm.contains(&Scan::NO_ECHO));

    // Read as 14-bit (16 m modes) the same words are plain ranges 1304..9007 mm with no flags: the
    // reading the reference's "ranges 1304..9007 mm" corresponds to.
    let LmsReply::Scan(s14) = LmsReply::decode(&t.payload, RangeFormat::Bits14).unwrap() else {
        panic!()
    };
    assert_eq!(*s14.ranges_mm.iter().min().unwrap(), 1304);
    assert_eq!(*s14.ranges_mm.iter().max().unwrap(), 9007);
    assert!(s14.flags.iter().all(|&f| f == 0));

    // Encoding the decoded scan gives back the exact bytes, in both readings.
    for (format, scan) in [(RangeFormat::Bits13, s13), (RangeFormat::Bits14, s14)] {
        assert_eq!(LmsReply::Scan(scan).encode(format).unwrap(), bytes);
    }
}

#[test]
fn real_scan_split_at_every_byte_boundary() {
    let bytes = real_scan_bytes();
    let mut stream = bytes.clone();
    stream.extend_from_slice(&bytes);
    for k in 0..=stream.len() {
        let mut p = Lms200Parser::for_replies();
        let mut n = 0;
        for chunk in [&stream[..k], &stream[k..]] {
            for e in p.push(chunk) {
                assert!(matches!(&e, Lms200Event::Telegram(t) if t.payload == bytes[4..730]));
                n += 1;
            }
        }
        assert_eq!(n, 2, "split at {k}");
        assert_eq!(p.counters().bytes_skipped, 0);
    }
}

#[test]
fn every_single_bit_flip_of_the_real_scan_is_rejected() {
    // The CRC is linear and detects every single-bit error; flips in STX, address or LEN must not
    // produce a telegram either (the rescan of the remaining bytes finds nothing valid).
    let bytes = real_scan_bytes();
    let good = Lms200Parser::for_replies().push(&bytes).count();
    assert_eq!(good, 1);
    for byte in 0..bytes.len() {
        for bit in 0..8 {
            let mut bad = bytes.clone();
            bad[byte] ^= 1 << bit;
            let mut p = Lms200Parser::for_replies();
            let mut telegrams = p
                .push(&bad)
                .filter(|e| matches!(e, Lms200Event::Telegram(_)))
                .count();
            telegrams += p
                .flush()
                .filter(|e| matches!(e, Lms200Event::Telegram(_)))
                .count();
            assert_eq!(telegrams, 0, "flip byte {byte} bit {bit} accepted");
        }
    }
}

#[test]
fn scan_for_configured_laser_encodes_and_decodes() {
    // What the simulator will send for robot.toml's laser: 361 beams, mm, 8 m (13-bit) mode.
    let ranges: Vec<u16> = (0..361)
        .map(|i| if i % 50 == 0 { Scan::NO_ECHO } else { 500 + 20 * i })
        .collect();
    let scan = Scan {
        flags: vec![0; ranges.len()],
        ranges_mm: ranges,
        unit: RangeUnit::Millimetre,
        partial_scan_index: 0,
        realtime_index: None,
        status: StatusByte(0x10),
    };
    let wire = LmsReply::Scan(scan.clone()).encode(RangeFormat::Bits13).unwrap();
    assert_eq!(wire.len(), 732);
    let t = only_telegram(&mut Lms200Parser::for_replies(), &wire);
    assert_eq!(
        LmsReply::decode(&t.payload, RangeFormat::Bits13).unwrap(),
        LmsReply::Scan(scan)
    );
}
