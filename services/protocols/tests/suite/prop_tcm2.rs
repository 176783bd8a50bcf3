//! Property tests of the TCM2 line parsers and codecs against bad input.

use crate::common;

use proptest::prelude::*;
use stair_protocols::tcm2::{
    ErrorCode, OutputField, OutputFormat, OutputWord, Param, Tcm2Command, Tcm2CommandParser, Tcm2Event,
    Tcm2Parser,
};

/// A value the device could print with `decimals` decimals, within `[lo, hi]`.
fn fixed(lo: i32, hi: i32, decimals: i32) -> impl Strategy<Value = Option<f64>> {
    let scale = 10f64.powi(decimals);
    prop::option::of((lo..=hi).prop_map(move |n| f64::from(n) / scale))
}

fn output_word() -> impl Strategy<Value = OutputWord> {
    (
        fixed(0, 3599, 1),
        fixed(-900, 900, 1),
        fixed(-900, 900, 1),
        [
            fixed(-10000, 10000, 2),
            fixed(-10000, 10000, 2),
            fixed(-10000, 10000, 2),
        ],
        fixed(-400, 850, 1),
        prop::option::of((0u16..0x1000).prop_map(ErrorCode)),
    )
        .prop_filter("a sentence has at least one field", |w| {
            w.0.is_some()
                || w.1.is_some()
                || w.2.is_some()
                || w.3.iter().any(Option::is_some)
                || w.4.is_some()
                || w.5.is_some()
        })
        .prop_map(
            |(heading_deg, pitch_deg, roll_deg, magnetic_ut, temperature, error)| OutputWord {
                heading_deg,
                pitch_deg,
                roll_deg,
                magnetic_ut,
                temperature,
                error,
            },
        )
}

/// Garbage without line terminators, so it can never complete a line on its own.
fn garbage() -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(
        any::<u8>().prop_filter("no terminators", |b| *b != b'\r' && *b != b'\n'),
        0..40,
    )
}

fn outputs(parser: &mut Tcm2Parser, chunks: &[&[u8]]) -> Vec<OutputWord> {
    chunks
        .iter()
        .flat_map(|c| parser.push(c).collect::<Vec<_>>())
        .filter_map(|e| match e {
            Tcm2Event::Output(w) => Some(w),
            _ => None,
        })
        .collect()
}

/// Every field `got` reports is the one `original` has: a resync may lose fields, never alter one.
fn genuine_subset(got: &OutputWord, original: &OutputWord) -> bool {
    fn ok<T: PartialEq>(g: &Option<T>, o: &Option<T>) -> bool {
        g.is_none() || g == o
    }
    ok(&got.heading_deg, &original.heading_deg)
        && ok(&got.pitch_deg, &original.pitch_deg)
        && ok(&got.roll_deg, &original.roll_deg)
        && (0..3).all(|i| ok(&got.magnetic_ut[i], &original.magnetic_ut[i]))
        && ok(&got.temperature, &original.temperature)
        && ok(&got.error, &original.error)
}

fn command() -> impl Strategy<Value = Tcm2Command> {
    let field = prop::sample::select(vec![
        OutputField::Compass,
        OutputField::Pitch,
        OutputField::Roll,
        OutputField::MagX,
        OutputField::MagY,
        OutputField::MagZ,
        OutputField::Temperature,
        OutputField::Ei,
    ]);
    prop_oneof![
        prop::sample::select(vec![
            Tcm2Command::Go,
            Tcm2Command::Halt,
            Tcm2Command::SingleOutput,
            Tcm2Command::CompassOnly,
            Tcm2Command::MagnetometerOnly,
            Tcm2Command::InclinometerOnly,
            Tcm2Command::TemperatureOnly,
            Tcm2Command::WarmReboot,
            Tcm2Command::Calibrate,
            Tcm2Command::SetOutputFormat(OutputFormat::Standard),
            Tcm2Command::SetOutputFormat(OutputFormat::Nmea),
            Tcm2Command::SetOutputFormat(OutputFormat::Mouse),
            Tcm2Command::Query(Param::SampleRate),
            Tcm2Command::Query(Param::OutputFormat),
        ]),
        any::<u8>().prop_map(Tcm2Command::SampleRate),
        any::<bool>().prop_map(Tcm2Command::MultiPointCalibration),
        any::<bool>().prop_map(Tcm2Command::AutoCalibration),
        (field.clone(), any::<bool>()).prop_map(|(f, on)| Tcm2Command::Enable(f, on)),
        field.prop_map(|f| Tcm2Command::Query(Param::Enable(f))),
    ]
}

proptest! {
    #![proptest_config(common::proptest_config(256))]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..1024), cuts in prop::collection::vec(any::<usize>(), 0..6)) {
        let mut p = Tcm2Parser::new();
        let n: usize = common::chunks(&bytes, &cuts).iter().map(|c| p.push(c).count()).sum();
        let c = p.counters();
        prop_assert_eq!((c.sentences_ok + c.responses_ok) as usize, n);
        let mut commands = Tcm2CommandParser::new();
        let _ = commands.push(&bytes).count();
    }

    #[test]
    fn words_round_trip_among_garbage(
        words in prop::collection::vec((garbage(), output_word()), 1..6),
        cuts in prop::collection::vec(any::<usize>(), 0..8),
    ) {
        let mut stream = Vec::new();
        for (g, w) in &words {
            stream.extend_from_slice(g);
            stream.extend_from_slice(&w.encode());
        }
        let got = outputs(&mut Tcm2Parser::new(), &common::chunks(&stream, &cuts));
        let want: Vec<OutputWord> = words.into_iter().map(|(_, w)| w).collect();
        prop_assert_eq!(got, want);
    }

    #[test]
    fn a_bit_flip_never_alters_a_field(word in output_word(), at in any::<prop::sample::Index>(), bit in 0u8..8, next in output_word()) {
        let mut stream = word.encode();
        let i = at.index(stream.len() - 2); // not the terminator itself
        stream[i] ^= 1 << bit;
        stream.extend_from_slice(&next.encode());
        let got = outputs(&mut Tcm2Parser::new(), &[&stream]);
        prop_assert!(!got.is_empty() && got.last() == Some(&next), "next word lost: {:?}", got);
        for w in &got[..got.len() - 1] {
            prop_assert!(genuine_subset(w, &word), "corrupted word emitted: {:?} from {:?}", w, word);
        }
    }

    #[test]
    fn truncated_word_is_dropped(word in output_word(), cut in any::<prop::sample::Index>(), next in output_word()) {
        let full = word.encode();
        let mut stream = full[..cut.index(full.len() - 2)].to_vec();
        stream.extend_from_slice(&next.encode());
        prop_assert_eq!(outputs(&mut Tcm2Parser::new(), &[&stream]), vec![next]);
    }

    #[test]
    fn words_split_at_every_byte_boundary(a in output_word(), b in output_word()) {
        let stream = [a.encode(), b.encode()].concat();
        for k in 0..=stream.len() {
            let got = outputs(&mut Tcm2Parser::new(), &[&stream[..k], &stream[k..]]);
            prop_assert_eq!(&got, &vec![a, b]);
        }
    }

    #[test]
    fn commands_round_trip(commands in prop::collection::vec(command(), 1..8), cuts in prop::collection::vec(any::<usize>(), 0..8)) {
        let stream: Vec<u8> = commands.iter().flat_map(|c| { let mut v = c.encode(); v.push(b'\n'); v }).collect();
        let mut p = Tcm2CommandParser::new();
        let got: Vec<Tcm2Command> = common::chunks(&stream, &cuts)
            .iter()
            .flat_map(|c| p.push(c).collect::<Vec<_>>())
            .map(|r| r.unwrap())
            .collect();
        prop_assert_eq!(got, commands);
    }
}
