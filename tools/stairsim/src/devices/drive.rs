//! A CiA 402 motor drive on the CAN bus: NMT, expedited SDO, the power state machine, profile
//! velocity through RPDO1/TPDO1, its heartbeat, and a consumer heartbeat on the bus master.
//!
//! The drive's motor follows the target velocity only in Operation enabled, NMT operational and a
//! velocity mode; otherwise it is commanded to zero. When the master's heartbeat (configured in
//! 0x1016:01 as `master id << 16 | timeout ms`) stays away past its timeout, the drive reacts as
//! CiA 301/402 drives do by default: emergency 0x8130, fault (motor stopped), NMT pre-operational.
//! Monitoring starts with the first master heartbeat received, as CiA 301 specifies.
//!
//! The physics feeds the motor's actual velocity back in ([`Cia402Drive::set_actual_velocity`]);
//! the drive reports it in TPDO1 after every RPDO1 it receives.

use stair_protocols::can::{
    CanFrame, Cia402State, CobFunction, ModeOfOperation, NmtCommand, NmtState, Rpdo1, SdoAbortCode, SdoData,
    SdoRequest, SdoResponse, Tpdo1, decode_heartbeat, decode_nmt, decode_sdo_request, encode_heartbeat,
    encode_sdo_response, objects,
};

/// Device type 0x1000: CiA 402, servo drive.
const DEVICE_TYPE_VALUE: u32 = 0x0002_0192;
/// Emergency error code "life guard error or heartbeat error" (CiA 301).
const EMCY_HEARTBEAT: u16 = 0x8130;

/// Faults of the drive, set by the simulator's fault injection (or a test).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DriveFaults {
    /// The drive sends nothing (its transmitter failed) but still acts on what it receives.
    pub mute: bool,
}

/// The emulated drive.
#[derive(Debug, Clone)]
pub struct Cia402Drive {
    node: u8,
    nmt: NmtState,
    state: Cia402State,
    last_controlword: u16,
    mode: i8,
    target: i32,
    actual: i32,
    producer_heartbeat_ms: u16,
    consumer: u32,
    master_last_ns: Option<u64>,
    next_heartbeat_ns: u64,
    boot_sent: bool,
    pub faults: DriveFaults,
    /// Heartbeat consumer timeouts that stopped the motor.
    pub heartbeat_timeouts: u64,
    /// RPDO1 frames acted on.
    pub rpdos: u64,
}

impl Cia402Drive {
    /// A drive at `node` that has just powered up (it sends its boot-up message on the first tick,
    /// then waits in pre-operational, Switch on disabled, with no heartbeat until configured).
    pub fn new(node: u8) -> Self {
        Self {
            node,
            nmt: NmtState::PreOperational,
            state: Cia402State::SwitchOnDisabled,
            last_controlword: 0,
            mode: 0,
            target: 0,
            actual: 0,
            producer_heartbeat_ms: 0,
            consumer: 0,
            master_last_ns: None,
            next_heartbeat_ns: 0,
            boot_sent: false,
            faults: DriveFaults::default(),
            heartbeat_timeouts: 0,
            rpdos: 0,
        }
    }

    pub fn node(&self) -> u8 {
        self.node
    }

    pub fn nmt_state(&self) -> NmtState {
        self.nmt
    }

    pub fn state(&self) -> Cia402State {
        self.state
    }

    /// What the drive commands its motor, in velocity counts: the target while it may move, else 0.
    pub fn motor_command(&self) -> i32 {
        let velocity_mode = matches!(
            ModeOfOperation::from_code(self.mode),
            ModeOfOperation::ProfileVelocity
                | ModeOfOperation::CyclicSyncVelocity
                | ModeOfOperation::VelocityMode
        );
        if self.state.is_enabled() && self.nmt == NmtState::Operational && velocity_mode {
            self.target
        } else {
            0
        }
    }

    /// The motor's actual velocity from the physics, counts.
    pub fn set_actual_velocity(&mut self, counts: i32) {
        self.actual = counts;
    }

    fn statusword(&self) -> u16 {
        // Bit 9 remote: the drive is controlled over the bus.
        self.state.statusword() | 0x0200
    }

    fn send(&self, frame: Option<CanFrame>, out: &mut Vec<CanFrame>) {
        if let Some(f) = frame
            && !self.faults.mute
        {
            out.push(f);
        }
    }

    /// Lose operational state or the master: fault reaction (motor stopped).
    fn fault(&mut self) {
        if !matches!(self.state, Cia402State::Fault | Cia402State::SwitchOnDisabled) {
            self.state = Cia402State::Fault;
        }
        self.target = 0;
    }

    /// Act on a frame from the bus; answers go to `out`.
    pub fn on_frame(&mut self, frame: &CanFrame, now_ns: u64, out: &mut Vec<CanFrame>) {
        let master = (self.consumer >> 16) as u8 & 0x7F;
        match CobFunction::of(frame.id) {
            Some(CobFunction::Nmt) => {
                if let Ok((cmd, node)) = decode_nmt(frame)
                    && (node == 0 || node == self.node)
                {
                    self.on_nmt(cmd, now_ns, out);
                }
            }
            Some(CobFunction::Heartbeat(n))
                if n == master && master != 0 && decode_heartbeat(frame).is_ok() =>
            {
                self.master_last_ns = Some(now_ns);
            }
            Some(CobFunction::SdoRequest(n)) if n == self.node => {
                if let Ok((_, request)) = decode_sdo_request(frame) {
                    let response = self.on_sdo(request);
                    self.send(encode_sdo_response(self.node, &response).ok(), out);
                }
            }
            Some(CobFunction::Rpdo(1, n)) if n == self.node && self.nmt == NmtState::Operational => {
                if let Ok(pdo) = Rpdo1::decode(frame, self.node) {
                    self.rpdos += 1;
                    self.write_controlword(pdo.controlword);
                    self.target = pdo.target_velocity;
                    let tpdo = Tpdo1 {
                        statusword: self.statusword(),
                        actual_velocity: self.actual,
                    };
                    self.send(tpdo.encode(self.node).ok(), out);
                }
            }
            _ => {}
        }
    }

    fn on_nmt(&mut self, cmd: NmtCommand, now_ns: u64, out: &mut Vec<CanFrame>) {
        match cmd {
            NmtCommand::Start => self.nmt = NmtState::Operational,
            NmtCommand::Stop | NmtCommand::EnterPreOperational => {
                if self.nmt == NmtState::Operational && self.state.is_enabled() {
                    self.fault();
                }
                self.nmt = if cmd == NmtCommand::Stop {
                    NmtState::Stopped
                } else {
                    NmtState::PreOperational
                };
            }
            NmtCommand::ResetNode | NmtCommand::ResetCommunication => {
                let (faults, timeouts, rpdos) = (self.faults, self.heartbeat_timeouts, self.rpdos);
                let actual = self.actual;
                if cmd == NmtCommand::ResetNode {
                    *self = Self::new(self.node);
                } else {
                    self.fault();
                    self.nmt = NmtState::PreOperational;
                    self.producer_heartbeat_ms = 0;
                    self.consumer = 0;
                    self.master_last_ns = None;
                    self.boot_sent = false;
                }
                (self.faults, self.heartbeat_timeouts, self.rpdos, self.actual) =
                    (faults, timeouts, rpdos, actual);
                self.tick(now_ns, out);
            }
        }
    }

    fn write_controlword(&mut self, cw: u16) {
        self.state = self.state.on_controlword(self.last_controlword, cw);
        self.last_controlword = cw;
    }

    fn on_sdo(&mut self, request: SdoRequest) -> SdoResponse {
        let (index, subindex) = match request {
            SdoRequest::Download { index, subindex, .. } | SdoRequest::Upload { index, subindex } => {
                (index, subindex)
            }
            SdoRequest::Abort { index, subindex, .. } => {
                return SdoResponse::Abort {
                    index,
                    subindex,
                    code: SdoAbortCode::GENERAL_ERROR,
                };
            }
        };
        let abort = |code| SdoResponse::Abort {
            index,
            subindex,
            code,
        };
        match request {
            SdoRequest::Upload { .. } => {
                let data = match (index, subindex) {
                    (0x1000, 0) => SdoData::u32(DEVICE_TYPE_VALUE),
                    (0x1016, 0) => SdoData::u8(1),
                    (0x1016, 1) => SdoData::u32(self.consumer),
                    (0x1017, 0) => SdoData::u16(self.producer_heartbeat_ms),
                    (objects::CONTROLWORD, 0) => SdoData::u16(self.last_controlword),
                    (objects::STATUSWORD, 0) => SdoData::u16(self.statusword()),
                    (objects::MODES_OF_OPERATION, 0) | (objects::MODES_OF_OPERATION_DISPLAY, 0) => {
                        SdoData::i8(self.mode)
                    }
                    (objects::TARGET_VELOCITY, 0) => SdoData::i32(self.target),
                    (objects::VELOCITY_ACTUAL, 0) => SdoData::i32(self.actual),
                    (0x1000 | 0x1016 | 0x1017 | 0x6040 | 0x6041 | 0x6060 | 0x6061 | 0x60FF | 0x606C, _) => {
                        return abort(SdoAbortCode::NO_SUCH_SUBINDEX);
                    }
                    _ => return abort(SdoAbortCode::NO_SUCH_OBJECT),
                };
                SdoResponse::Uploaded {
                    index,
                    subindex,
                    data,
                }
            }
            SdoRequest::Download { data, .. } => {
                let len = data.bytes().len();
                let need = |n: usize| {
                    if len == n {
                        Ok(())
                    } else {
                        Err(SdoAbortCode::LENGTH_MISMATCH)
                    }
                };
                let result = match (index, subindex) {
                    (0x1016, 1) => need(4).map(|_| self.consumer = data.as_u32()),
                    (0x1017, 0) => need(2).map(|_| self.producer_heartbeat_ms = data.as_u32() as u16),
                    (objects::CONTROLWORD, 0) => {
                        need(2).map(|_| self.write_controlword(data.as_u32() as u16))
                    }
                    (objects::MODES_OF_OPERATION, 0) => need(1).and_then(|_| {
                        let m = data.as_i32() as i8;
                        match ModeOfOperation::from_code(m) {
                            ModeOfOperation::Other(_) => Err(SdoAbortCode::VALUE_RANGE_EXCEEDED),
                            _ => {
                                self.mode = m;
                                Ok(())
                            }
                        }
                    }),
                    (objects::TARGET_VELOCITY, 0) => need(4).map(|_| self.target = data.as_i32()),
                    (0x1000 | 0x6041 | 0x6061 | 0x606C, 0) => Err(SdoAbortCode::READ_ONLY),
                    _ => Err(SdoAbortCode::NO_SUCH_OBJECT),
                };
                match result {
                    Ok(()) => SdoResponse::Downloaded { index, subindex },
                    Err(code) => abort(code),
                }
            }
            SdoRequest::Abort { .. } => unreachable!("handled above"),
        }
    }

    /// Time passes: boot-up, heartbeat, and the consumer heartbeat check.
    pub fn tick(&mut self, now_ns: u64, out: &mut Vec<CanFrame>) {
        if !self.boot_sent {
            self.boot_sent = true;
            self.send(encode_heartbeat(self.node, NmtState::BootUp).ok(), out);
            self.next_heartbeat_ns = now_ns;
        }
        let timeout_ms = u64::from(self.consumer & 0xFFFF);
        if let Some(last) = self.master_last_ns
            && timeout_ms > 0
            && now_ns.saturating_sub(last) > timeout_ms * 1_000_000
        {
            self.master_last_ns = None; // one event per loss; monitoring resumes with the next heartbeat
            self.heartbeat_timeouts += 1;
            self.fault();
            if self.nmt == NmtState::Operational {
                self.nmt = NmtState::PreOperational;
            }
            let mut emcy = [0u8; 8];
            emcy[..2].copy_from_slice(&EMCY_HEARTBEAT.to_le_bytes());
            emcy[2] = 0x11; // error register: generic + communication
            self.send(CanFrame::new(0x080 + u16::from(self.node), &emcy).ok(), out);
        }
        if self.producer_heartbeat_ms > 0 && now_ns >= self.next_heartbeat_ns {
            let period = u64::from(self.producer_heartbeat_ms) * 1_000_000;
            self.next_heartbeat_ns = (self.next_heartbeat_ns + period).max(now_ns + period / 2);
            self.send(encode_heartbeat(self.node, self.nmt).ok(), out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stair_protocols::can::{encode_nmt, encode_sdo_request};

    const MS: u64 = 1_000_000;

    fn sdo(drive: &mut Cia402Drive, request: SdoRequest) -> SdoResponse {
        let mut out = Vec::new();
        drive.on_frame(&encode_sdo_request(drive.node(), &request).unwrap(), 0, &mut out);
        stair_protocols::can::decode_sdo_response(&out[0]).unwrap().1
    }

    fn write(drive: &mut Cia402Drive, index: u16, subindex: u8, data: SdoData) -> SdoResponse {
        sdo(
            drive,
            SdoRequest::Download {
                index,
                subindex,
                data,
            },
        )
    }

    fn enabled_drive() -> Cia402Drive {
        let mut d = Cia402Drive::new(1);
        write(&mut d, 0x1016, 1, SdoData::u32((100 << 16) | 100));
        write(&mut d, 0x6060, 0, SdoData::i8(3));
        let mut out = Vec::new();
        d.on_frame(&encode_nmt(NmtCommand::Start, 1).unwrap(), 0, &mut out);
        for cw in [0x06, 0x07, 0x0F] {
            write(&mut d, 0x6040, 0, SdoData::u16(cw));
        }
        assert_eq!(d.state(), Cia402State::OperationEnabled);
        d
    }

    #[test]
    fn the_public_enable_sequence_enables_and_rpdo_drives_the_motor() {
        let mut d = enabled_drive();
        let mut out = Vec::new();
        let rpdo = Rpdo1 {
            controlword: 0x0F,
            target_velocity: 1234,
        };
        d.set_actual_velocity(1000);
        d.on_frame(&rpdo.encode(1).unwrap(), 0, &mut out);
        assert_eq!(d.motor_command(), 1234);
        let t = Tpdo1::decode(&out[0], 1).unwrap();
        assert_eq!(t.actual_velocity, 1000);
        assert_eq!(t.state(), Ok(Cia402State::OperationEnabled));
    }

    #[test]
    fn the_motor_stops_when_the_master_heartbeat_stops() {
        let mut d = enabled_drive();
        let mut out = Vec::new();
        let hb = encode_heartbeat(100, NmtState::Operational).unwrap();
        let rpdo = Rpdo1 {
            controlword: 0x0F,
            target_velocity: 500,
        };
        for ms in (0..200).step_by(20) {
            d.on_frame(&hb, ms * MS, &mut out);
            d.on_frame(&rpdo.encode(1).unwrap(), ms * MS, &mut out);
            d.tick(ms * MS, &mut out);
            assert_eq!(d.motor_command(), 500, "at {ms} ms");
        }
        // Last heartbeat at 180 ms: still running at 280, stopped after 280.
        d.tick(280 * MS, &mut out);
        assert_eq!(d.motor_command(), 500);
        out.clear();
        d.tick(281 * MS, &mut out);
        assert_eq!(d.motor_command(), 0);
        assert_eq!(d.state(), Cia402State::Fault);
        assert_eq!(d.nmt_state(), NmtState::PreOperational);
        assert_eq!(out[0].id, 0x081, "emergency");
        assert_eq!(d.heartbeat_timeouts, 1);
        // RPDOs are ignored in pre-operational: nothing restarts the motor but a new enable.
        d.on_frame(&rpdo.encode(1).unwrap(), 300 * MS, &mut out);
        assert_eq!(d.motor_command(), 0);
    }

    #[test]
    fn sdo_rejections_and_mute() {
        let mut d = Cia402Drive::new(2);
        assert!(matches!(
            write(&mut d, 0x6041, 0, SdoData::u16(0)),
            SdoResponse::Abort {
                code: SdoAbortCode::READ_ONLY,
                ..
            }
        ));
        assert!(matches!(
            write(&mut d, 0x6060, 0, SdoData::i8(1)),
            SdoResponse::Abort {
                code: SdoAbortCode::VALUE_RANGE_EXCEEDED,
                ..
            }
        ));
        assert!(matches!(
            write(&mut d, 0x60FF, 0, SdoData::u16(1)),
            SdoResponse::Abort {
                code: SdoAbortCode::LENGTH_MISMATCH,
                ..
            }
        ));
        assert!(matches!(
            sdo(
                &mut d,
                SdoRequest::Upload {
                    index: 0x2000,
                    subindex: 0
                }
            ),
            SdoResponse::Abort {
                code: SdoAbortCode::NO_SUCH_OBJECT,
                ..
            }
        ));
        let mut out = Vec::new();
        d.tick(0, &mut out);
        assert_eq!(decode_heartbeat(&out[0]), Ok((2, NmtState::BootUp)));
        write(&mut d, 0x1017, 0, SdoData::u16(10));
        d.faults.mute = true;
        out.clear();
        for ms in 0..100 {
            d.tick(ms * MS, &mut out);
        }
        assert!(out.is_empty(), "a mute drive sends nothing");
    }
}
