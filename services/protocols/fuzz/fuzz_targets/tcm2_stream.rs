//! Arbitrary bytes, split at data-chosen points, through the TCM2 output and command parsers.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stair_protocols::tcm2::{Tcm2CommandParser, Tcm2Event, Tcm2Parser, parse_line};

fuzz_target!(|data: &[u8]| {
    let (split, bytes) = match data.split_first() {
        Some((s, rest)) => (usize::from(*s) + 1, rest),
        None => return,
    };
    let mut parser = Tcm2Parser::new();
    let mut emitted = 0u64;
    for chunk in bytes.chunks(split) {
        for event in parser.push(chunk) {
            emitted += 1;
            // An output word the parser accepted re-encodes to a line the parser accepts again.
            if let Tcm2Event::Output(w) = event {
                let line = w.encode();
                assert!(parse_line(&line[..line.len() - 2]).is_ok());
            }
        }
    }
    let c = parser.counters();
    assert_eq!(c.sentences_ok + c.responses_ok, emitted);
    let mut commands = Tcm2CommandParser::new();
    for chunk in bytes.chunks(split) {
        for command in commands.push(chunk).flatten() {
            let wire = command.encode();
            assert_eq!(
                stair_protocols::tcm2::Tcm2Command::parse(&wire[..wire.len() - 1]),
                Ok(command)
            );
        }
    }
});
