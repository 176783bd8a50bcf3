//! The audit against hand-built logs: a clean bring-up and drive, and each kind of violation.

use super::*;
use crate::can::candump::format_standard;
use crate::can::canopen::{SdoData, encode_heartbeat, encode_sdo_request, encode_sdo_response};
use crate::can::cia402::controlword;

fn params() -> AuditParams {
    AuditParams {
        gyro: GyroFrameFormat::new(16, 0.00625).unwrap(),
        drives: [1, 2],
        master_node: 100,
        motion_grace_ns: 50_000_000,
    }
}

struct Log(String, u64);
impl Log {
    fn push(&mut self, f: CanFrame) {
        self.1 += 1_000_000;
        self.0 += &format_standard(self.1, "vcan0", &f);
        self.0.push('\n');
    }
    fn tpdo(&mut self, node: u8, s: Cia402State) {
        self.push(
            Tpdo1 {
                statusword: s.statusword(),
                actual_velocity: 0,
            }
            .encode(node)
            .unwrap(),
        );
    }
    fn rpdo(&mut self, node: u8, cw: u16, v: i32) {
        self.push(
            Rpdo1 {
                controlword: cw,
                target_velocity: v,
            }
            .encode(node)
            .unwrap(),
        );
    }
}

#[test]
fn an_enable_sequence_and_motion_pass() {
    use Cia402State::*;
    let p = params();
    let mut log = Log(String::new(), 1_700_000_000_000_000_000);
    log.push(encode_heartbeat(1, NmtState::BootUp).unwrap());
    log.push(encode_heartbeat(100, NmtState::Operational).unwrap());
    for seq in 0..5u8 {
        let seq = if seq == 4 { 6 } else { seq }; // one gap of two
        log.push(p.gyro.encode(&p.gyro.sample_from_rates(seq, [0.0; 3])));
    }
    let w = |cw: u16| SdoRequest::Download {
        index: objects::CONTROLWORD,
        subindex: 0,
        data: SdoData::u16(cw),
    };
    log.push(
        encode_sdo_request(
            1,
            &SdoRequest::Upload {
                index: 0x6041,
                subindex: 0,
            },
        )
        .unwrap(),
    );
    log.push(
        encode_sdo_response(
            1,
            &SdoResponse::Uploaded {
                index: 0x6041,
                subindex: 0,
                data: SdoData::u16(SwitchOnDisabled.statusword()),
            },
        )
        .unwrap(),
    );
    for cw in [
        controlword::SHUTDOWN,
        controlword::SWITCH_ON,
        controlword::ENABLE_OPERATION,
    ] {
        log.push(encode_sdo_request(1, &w(cw)).unwrap());
        log.push(
            encode_sdo_response(
                1,
                &SdoResponse::Downloaded {
                    index: objects::CONTROLWORD,
                    subindex: 0,
                },
            )
            .unwrap(),
        );
    }
    // A late answer to the device-type probe after the master moved on: not a violation.
    log.push(
        encode_sdo_request(
            2,
            &SdoRequest::Upload {
                index: 0x1000,
                subindex: 0,
            },
        )
        .unwrap(),
    );
    log.push(encode_sdo_request(2, &w(controlword::SHUTDOWN)).unwrap());
    log.push(
        encode_sdo_response(
            2,
            &SdoResponse::Uploaded {
                index: 0x1000,
                subindex: 0,
                data: SdoData::u32(0x0002_0192),
            },
        )
        .unwrap(),
    );
    // The device-type probe repeated after a timeout, and both answered (the first late): each
    // request has its answer, not a violation.
    let probe = SdoRequest::Upload {
        index: 0x1000,
        subindex: 0,
    };
    let device_type = SdoResponse::Uploaded {
        index: 0x1000,
        subindex: 0,
        data: SdoData::u32(0x0002_0192),
    };
    log.push(encode_sdo_request(1, &probe).unwrap());
    log.push(encode_sdo_request(1, &probe).unwrap());
    log.push(encode_sdo_response(1, &device_type).unwrap());
    log.push(encode_sdo_response(1, &device_type).unwrap());
    // A slow drive: a write answered only after the master sent twenty other requests (retried
    // probes, as in the emulated guest) is still an answer to a request.
    let write = SdoRequest::Download {
        index: 0x60FF,
        subindex: 0,
        data: SdoData::u32(0),
    };
    log.push(encode_sdo_request(1, &write).unwrap());
    for _ in 0..20 {
        log.push(encode_sdo_request(1, &probe).unwrap());
    }
    log.push(
        encode_sdo_response(
            1,
            &SdoResponse::Downloaded {
                index: 0x60FF,
                subindex: 0,
            },
        )
        .unwrap(),
    );
    for _ in 0..20 {
        log.push(encode_sdo_response(1, &device_type).unwrap());
    }
    log.tpdo(1, OperationEnabled);
    log.rpdo(1, controlword::ENABLE_OPERATION, 500);
    log.rpdo(1, controlword::ENABLE_OPERATION, -20);
    log.tpdo(1, Fault); // a fault may come at any time
    log.rpdo(1, controlword::ENABLE_OPERATION, 500); // within the grace: the master had not seen it
    log.0 += "(1700000001.000000) vcan0 20000080#0000000000000000\n";
    log.0 += "(1700000001.000001) vcan0 7F0#0102\n";
    let r = BusAudit::run(p, &log.0);
    assert!(r.passed(), "{:#?}", r.violations);
    assert_eq!(r.gyro.samples, 5);
    assert_eq!((r.gyro.gaps, r.gyro.lost), (1, 2));
    let d = &r.drives[0];
    assert_eq!(
        d.transitions.iter().map(|t| t.to).collect::<Vec<_>>(),
        vec![SwitchOnDisabled, OperationEnabled, Fault]
    );
    assert_eq!(
        (d.rpdos, d.min_target_velocity, d.max_target_velocity),
        (3, Some(-20), Some(500))
    );
    assert_eq!(r.error_classes.get("bus_error"), Some(&1));
    assert_eq!(r.by_kind.get(&(FrameKind::Foreign, None)), Some(&1));
    assert_eq!(r.by_kind.get(&(FrameKind::Gyro, None)), Some(&5));
}

#[test]
fn frames_are_described() {
    let p = params();
    let g = p.gyro.encode(&p.gyro.sample_from_rates(7, [1.0, 0.0, -2.0]));
    assert_eq!(describe(&p, &g), "gyro seq 7 rates [1.000, 0.000, -2.000] deg/s");
    let hb = encode_heartbeat(100, NmtState::Operational).unwrap();
    assert_eq!(describe(&p, &hb), "node 100 heartbeat Operational");
    let short = CanFrame::new(0x181, &[0x27]).unwrap();
    assert!(describe(&p, &short).contains("does not decode"));
    assert_eq!(
        describe(&p, &CanFrame::new(0x7F0, &[]).unwrap()),
        "foreign id 0x7F0 len 0"
    );
}

#[test]
fn violations_are_found() {
    use Cia402State::*;
    let p = params();
    let mut log = Log(String::new(), 0);
    log.tpdo(2, SwitchOnDisabled);
    log.tpdo(2, OperationEnabled); // no controlword sent: not a transition
    log.tpdo(2, Fault);
    // An answer to nothing asked, once the master has asked something.
    log.push(
        encode_sdo_request(
            2,
            &SdoRequest::Upload {
                index: 0x1000,
                subindex: 0,
            },
        )
        .unwrap(),
    );
    log.push(
        encode_sdo_response(
            2,
            &SdoResponse::Downloaded {
                index: 0x6040,
                subindex: 0,
            },
        )
        .unwrap(),
    );
    log.1 += 100_000_000;
    log.rpdo(2, controlword::ENABLE_OPERATION, 10); // moving a faulted drive past the grace
    let mut bad_gyro = p.gyro.encode(&p.gyro.sample_from_rates(0, [0.0; 3]));
    bad_gyro.len = 5;
    log.push(bad_gyro);
    log.push(CanFrame::new(0x182, &[0x27, 0, 0]).unwrap()); // TPDO1 of 3 bytes
    log.0 += "garbage\n";
    let r = BusAudit::run(p, &log.0);
    assert!(!r.passed());
    assert_eq!(r.violation_count, 5, "{:#?}", r.violations);
    assert_eq!(r.malformed_lines.get("no_timestamp"), Some(&1));
    assert!(r.violations[0].what.contains("OperationEnabled"));
    assert_eq!(r.violations[0].line, 2);
}
