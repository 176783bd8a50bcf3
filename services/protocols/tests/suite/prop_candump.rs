//! Property tests of the `candump -L` parser and the bus audit: any text, never a panic; any
//! frame written in candump's notation reads back as itself.

use crate::common;

use proptest::prelude::*;
use stair_protocols::can::CanFrame;
use stair_protocols::can::GyroFrameFormat;
use stair_protocols::can::audit::{AuditParams, BusAudit};
use stair_protocols::can::candump::{LoggedFrame, format_standard, parse_line};

fn params() -> AuditParams {
    AuditParams {
        gyro: GyroFrameFormat::new(16, 0.00625).unwrap(),
        drives: [1, 2],
        master_node: 100,
        motion_grace_ns: 50_000_000,
    }
}

/// Lines near the format: a timestamp, an interface, an id, `#` and hex, with any of it garbled.
fn near_line() -> impl Strategy<Value = String> {
    (
        "[(]?[0-9]{0,12}[.]?[0-9]{0,10}[)]?",
        "[ ]{0,2}[a-z0-9]{0,6}[ ]{0,2}",
        "[0-9A-Fa-f]{0,9}",
        "#{0,2}[Rr_.]?",
        "[0-9A-Fa-f._R]{0,20}",
        "( [RT]| x)?",
    )
        .prop_map(|(a, b, c, d, e, f)| format!("{a}{b}{c}{d}{e}{f}"))
}

proptest! {
    #![proptest_config(common::proptest_config(1024))]

    #[test]
    fn the_parser_never_panics_on_any_text(line in ".{0,80}") {
        let _ = parse_line(&line);
    }

    #[test]
    fn the_parser_never_panics_near_the_format(line in near_line()) {
        if let Ok(Some(l)) = parse_line(&line)
            && let LoggedFrame::Standard(f) = l.frame
        {
            prop_assert!(f.id <= CanFrame::MAX_ID && f.len <= 8);
        }
    }

    #[test]
    fn standard_frames_read_back(id in 0u16..0x800, data in prop::collection::vec(any::<u8>(), 0..=8),
                                 t in 0u64..4_000_000_000_000_000_000) {
        let f = CanFrame::new(id, &data).unwrap();
        let text = format_standard(t, "can0", &f);
        let l = parse_line(&text).unwrap().unwrap();
        prop_assert_eq!(l.frame, LoggedFrame::Standard(f));
        prop_assert_eq!(l.time_ns, t / 1_000 * 1_000);
    }

    #[test]
    fn the_audit_never_panics(lines in prop::collection::vec(near_line(), 0..40),
                              frames in prop::collection::vec((0u16..0x800, prop::collection::vec(any::<u8>(), 0..=8)), 0..40)) {
        let mut text = lines.join("\n");
        for (i, (id, data)) in frames.iter().enumerate() {
            text.push('\n');
            text += &format_standard(i as u64 * 1_000_000, "vcan0", &CanFrame::new(*id, data).unwrap());
        }
        let r = BusAudit::run(params(), &text);
        prop_assert!(r.lines >= frames.len());
    }
}
