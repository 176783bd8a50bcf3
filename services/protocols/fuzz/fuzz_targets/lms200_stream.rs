//! Arbitrary bytes, split at data-chosen points, through both LMS-200 parsers and every decoder.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stair_protocols::lms200::{
    HostCommand, Lms200Event, Lms200Parser, LmsReply, RangeFormat, encode_telegram,
};

const FORMATS: [RangeFormat; 4] = [
    RangeFormat::Bits13,
    RangeFormat::Bits14,
    RangeFormat::Bits15,
    RangeFormat::Bits16,
];

fuzz_target!(|data: &[u8]| {
    let (split, bytes) = match data.split_first() {
        Some((s, rest)) => (usize::from(*s) + 1, rest),
        None => return,
    };
    for mut parser in [Lms200Parser::for_replies(), Lms200Parser::for_commands()] {
        let mut telegrams = 0u64;
        let mut check = |e: Lms200Event| {
            if let Lms200Event::Telegram(t) = e {
                telegrams += 1;
                // Whatever was emitted must have been sent byte for byte.
                let wire = encode_telegram(t.address, &t.payload).expect("emitted payloads are framable");
                assert!(bytes.windows(wire.len()).any(|w| w == wire.as_slice()));
                let _ = HostCommand::decode(&t.payload);
                for f in FORMATS {
                    if let Ok(LmsReply::Scan(s)) = LmsReply::decode(&t.payload, f) {
                        assert_eq!(LmsReply::Scan(s).payload(f).unwrap(), t.payload);
                    }
                }
            }
        };
        for chunk in bytes.chunks(split) {
            parser.push(chunk).for_each(&mut check);
        }
        parser.flush().for_each(&mut check);
        assert_eq!(parser.counters().telegrams_ok, telegrams);
        assert_eq!(parser.buffered(), 0);
    }
});
