//! The TCM2 against the manual's example output words (shared/data/tcm2/test_vectors.txt).

use crate::common;

use stair_protocols::tcm2::{
    ErrorCode, NmeaHeading, OutputWord, Tcm2Event, Tcm2Parser, checksum, parse_line,
};

fn vectors() -> Vec<String> {
    String::from_utf8(common::read_data("tcm2/test_vectors.txt"))
        .unwrap()
        .lines()
        .filter(|l| l.starts_with('$'))
        .map(str::to_string)
        .collect()
}

#[test]
fn all_vectors_parse_stream_and_re_encode() {
    let lines = vectors();
    assert_eq!(lines.len(), 4, "vector file changed");
    let mut stream = Vec::new();
    for line in &lines {
        let event = parse_line(line.as_bytes()).unwrap_or_else(|e| panic!("{line}: {e}"));
        let encoded = match &event {
            Tcm2Event::Output(w) => w.encode(),
            Tcm2Event::Heading(h) => h.encode(),
            Tcm2Event::Response(_) => panic!("{line} is not a response"),
        };
        assert_eq!(encoded, format!("{line}\r\n").into_bytes());
        stream.extend_from_slice(&encoded);
    }
    let mut p = Tcm2Parser::new();
    assert_eq!(p.push(&stream).count(), 4);
    assert_eq!(p.counters().sentences_ok, 4);
    assert_eq!(p.counters().bytes_skipped, 0);
}

#[test]
fn manual_example_fields() {
    let line = "$C328.3P28.4R-12.4X55.11Y12.33Z-18.43T22.3E001*29";
    assert_eq!(checksum(&line.as_bytes()[1..line.len() - 3]), 0x29);
    let Ok(Tcm2Event::Output(w)) = parse_line(line.as_bytes()) else {
        panic!()
    };
    assert_eq!(
        w,
        OutputWord {
            heading_deg: Some(328.3),
            pitch_deg: Some(28.4),
            roll_deg: Some(-12.4),
            magnetic_ut: [Some(55.11), Some(12.33), Some(-18.43)],
            temperature: Some(22.3),
            error: Some(ErrorCode(0x001)),
        }
    );
    // E001 (distortion): tilt still usable, heading not.
    assert_eq!(w.valid_tilt_deg(), Some((28.4, -12.4)));
    assert_eq!(w.valid_heading_deg(), None);
}

#[test]
fn omitted_fields_and_nmea() {
    let Ok(Tcm2Event::Output(w)) = parse_line(b"$C328.3T22.3*2E") else {
        panic!()
    };
    assert_eq!(
        (w.heading_deg, w.pitch_deg, w.temperature, w.error),
        (Some(328.3), None, Some(22.3), None)
    );
    assert_eq!(w.valid_tilt_deg(), None);
    assert_eq!(w.valid_heading_deg(), Some(328.3));
    assert_eq!(
        parse_line(b"$HCHDM,182.3,M*21"),
        Ok(Tcm2Event::Heading(NmeaHeading { heading_deg: 182.3 }))
    );
    assert_eq!(
        parse_line(b"$C255.5*6A").map(|e| matches!(e, Tcm2Event::Output(_))),
        Ok(true)
    );
}
