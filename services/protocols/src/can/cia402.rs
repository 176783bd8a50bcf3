//! CiA 402 drive profile: objects, the power state machine, and the velocity PDOs.

use super::{CanError, CanFrame, check_node};

/// Object dictionary indices of the CiA 402 objects the velocity loop uses.
pub mod objects {
    pub const CONTROLWORD: u16 = 0x6040;
    pub const STATUSWORD: u16 = 0x6041;
    pub const MODES_OF_OPERATION: u16 = 0x6060;
    pub const MODES_OF_OPERATION_DISPLAY: u16 = 0x6061;
    pub const VELOCITY_ACTUAL: u16 = 0x606C;
    pub const TARGET_VELOCITY: u16 = 0x60FF;
    /// RPDO1 mapping (0x1600) entries: controlword (16 bit), target velocity (32 bit).
    pub const RPDO1_MAPPING: [u32; 2] = [0x6040_0010, 0x60FF_0020];
    /// TPDO1 mapping (0x1A00) entries: statusword (16 bit), velocity actual (32 bit).
    pub const TPDO1_MAPPING: [u32; 2] = [0x6041_0010, 0x606C_0020];
}

/// Controlword values of the CiA 402 device control commands.
pub mod controlword {
    pub const SHUTDOWN: u16 = 0x0006;
    pub const SWITCH_ON: u16 = 0x0007;
    /// Same bits as [`SWITCH_ON`]; from Operation enabled it disables operation.
    pub const DISABLE_OPERATION: u16 = 0x0007;
    pub const ENABLE_OPERATION: u16 = 0x000F;
    pub const DISABLE_VOLTAGE: u16 = 0x0000;
    pub const QUICK_STOP: u16 = 0x0002;
    /// Acts on the rising edge of bit 7.
    pub const FAULT_RESET: u16 = 0x0080;
}

/// Modes of operation (0x6060, INT8) for velocity control.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ModeOfOperation {
    VelocityMode,
    ProfileVelocity,
    CyclicSyncVelocity,
    /// Any other mode (position, torque, homing, manufacturer-specific).
    Other(i8),
}

impl ModeOfOperation {
    pub fn code(self) -> i8 {
        match self {
            ModeOfOperation::VelocityMode => 2,
            ModeOfOperation::ProfileVelocity => 3,
            ModeOfOperation::CyclicSyncVelocity => 9,
            ModeOfOperation::Other(c) => c,
        }
    }

    pub fn from_code(c: i8) -> Self {
        match c {
            2 => ModeOfOperation::VelocityMode,
            3 => ModeOfOperation::ProfileVelocity,
            9 => ModeOfOperation::CyclicSyncVelocity,
            c => ModeOfOperation::Other(c),
        }
    }
}

/// The CiA 402 power state machine's states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cia402State {
    NotReadyToSwitchOn,
    SwitchOnDisabled,
    ReadyToSwitchOn,
    SwitchedOn,
    OperationEnabled,
    QuickStopActive,
    FaultReactionActive,
    Fault,
}

impl Cia402State {
    /// The state a statusword reports (bits 0-3, 5, 6 per CiA 402); `Err` for bit patterns the
    /// profile does not define, so a garbled statusword never reads as "enabled".
    pub fn from_statusword(sw: u16) -> Result<Self, CanError> {
        Ok(match (sw & 0x004F, sw & 0x006F) {
            (0x0000, _) => Cia402State::NotReadyToSwitchOn,
            (0x0040, _) => Cia402State::SwitchOnDisabled,
            (_, 0x0021) => Cia402State::ReadyToSwitchOn,
            (_, 0x0023) => Cia402State::SwitchedOn,
            (_, 0x0027) => Cia402State::OperationEnabled,
            (_, 0x0007) => Cia402State::QuickStopActive,
            (0x000F, _) => Cia402State::FaultReactionActive,
            (0x0008, _) => Cia402State::Fault,
            _ => return Err(CanError::UnknownStatusword(sw)),
        })
    }

    /// The minimal statusword of this state, as the simulated drive reports it (callers may OR in
    /// bit 4 voltage enabled, bit 9 remote, bit 10 target reached).
    pub fn statusword(self) -> u16 {
        match self {
            Cia402State::NotReadyToSwitchOn => 0x0000,
            Cia402State::SwitchOnDisabled => 0x0040,
            Cia402State::ReadyToSwitchOn => 0x0021,
            Cia402State::SwitchedOn => 0x0023,
            Cia402State::OperationEnabled => 0x0027,
            Cia402State::QuickStopActive => 0x0007,
            Cia402State::FaultReactionActive => 0x000F,
            Cia402State::Fault => 0x0008,
        }
    }

    /// Whether the drive follows velocity commands in this state.
    pub fn is_enabled(self) -> bool {
        self == Cia402State::OperationEnabled
    }

    /// The state a drive moves to when it receives `cw` after `previous` (the previous controlword
    /// matters only for the fault-reset edge). Automatic transitions (Not ready -> Switch on
    /// disabled after self-test, Fault reaction -> Fault) are the simulator's to time, not this
    /// function's. Quick stop -> Operation enabled (transition 16) is allowed, as for quick-stop
    /// option codes 5-8.
    pub fn on_controlword(self, previous: u16, cw: u16) -> Self {
        use Cia402State::*;
        let command = ControlCommand::from_controlword(previous, cw);
        match (self, command) {
            (Fault, Some(ControlCommand::FaultReset)) => SwitchOnDisabled,
            (Fault | FaultReactionActive | NotReadyToSwitchOn, _) => self,
            (_, None | Some(ControlCommand::FaultReset)) => self,
            (ReadyToSwitchOn | SwitchedOn, Some(ControlCommand::QuickStop)) => SwitchOnDisabled,
            (_, Some(ControlCommand::DisableVoltage)) => SwitchOnDisabled,
            (SwitchOnDisabled, Some(ControlCommand::Shutdown)) => ReadyToSwitchOn,
            (SwitchOnDisabled, _) => self,
            (ReadyToSwitchOn, Some(ControlCommand::SwitchOn)) => SwitchedOn,
            (ReadyToSwitchOn | SwitchedOn, Some(ControlCommand::EnableOperation)) => OperationEnabled,
            (SwitchedOn | OperationEnabled, Some(ControlCommand::Shutdown)) => ReadyToSwitchOn,
            (OperationEnabled, Some(ControlCommand::SwitchOn)) => SwitchedOn,
            (OperationEnabled, Some(ControlCommand::QuickStop)) => QuickStopActive,
            (QuickStopActive, Some(ControlCommand::EnableOperation)) => OperationEnabled,
            _ => self,
        }
    }
}

/// Device control commands, decoded from controlword bits 0-3 and 7 (CiA 402 table).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControlCommand {
    Shutdown,
    /// Also "disable operation" when sent in Operation enabled.
    SwitchOn,
    EnableOperation,
    DisableVoltage,
    QuickStop,
    FaultReset,
}

impl ControlCommand {
    /// The command in `cw`, given the previous controlword (fault reset is an edge on bit 7).
    pub fn from_controlword(previous: u16, cw: u16) -> Option<Self> {
        if cw & 0x0080 != 0 {
            return (previous & 0x0080 == 0).then_some(ControlCommand::FaultReset);
        }
        Some(match cw & 0x000F {
            c if c & 0x0002 == 0 => ControlCommand::DisableVoltage,
            c if c & 0x0006 == 0x0002 => ControlCommand::QuickStop,
            0x0006 | 0x000E => ControlCommand::Shutdown,
            0x0007 => ControlCommand::SwitchOn,
            0x000F => ControlCommand::EnableOperation,
            _ => return None,
        })
    }
}

/// The controlword that moves a drive in `state` one step toward Operation enabled, given the
/// controlword sent last (needed to make a fault reset a rising edge: in Fault this alternates
/// 0x0000 and 0x0080). `None` where the drive moves on its own (Not ready, Fault reaction): send
/// nothing new, or keep a safe word.
pub fn next_controlword(state: Cia402State, previous: u16) -> Option<u16> {
    use Cia402State::*;
    Some(match state {
        NotReadyToSwitchOn | FaultReactionActive => return None,
        SwitchOnDisabled => controlword::SHUTDOWN,
        ReadyToSwitchOn => controlword::SWITCH_ON,
        SwitchedOn | OperationEnabled => controlword::ENABLE_OPERATION,
        // Back through Switch on disabled: re-enabling after a quick stop is an explicit restart.
        QuickStopActive => controlword::DISABLE_VOLTAGE,
        Fault if previous & controlword::FAULT_RESET != 0 => controlword::DISABLE_VOLTAGE,
        Fault => controlword::FAULT_RESET,
    })
}

/// RPDO1 (0x200 + node, 6 bytes): controlword u16 LE, target velocity i32 LE. Velocity units are
/// the drive's (0x60FF as configured), passed through unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rpdo1 {
    pub controlword: u16,
    pub target_velocity: i32,
}

/// TPDO1 (0x180 + node, 6 bytes): statusword u16 LE, velocity actual i32 LE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Tpdo1 {
    pub statusword: u16,
    pub actual_velocity: i32,
}

fn pdo_bytes(word: u16, value: i32) -> [u8; 6] {
    let [a, b] = word.to_le_bytes();
    let [c, d, e, f] = value.to_le_bytes();
    [a, b, c, d, e, f]
}

impl Rpdo1 {
    pub fn encode(&self, node: u8) -> Result<CanFrame, CanError> {
        CanFrame::new(
            0x200 + u16::from(check_node(node)?),
            &pdo_bytes(self.controlword, self.target_velocity),
        )
    }

    pub fn decode(frame: &CanFrame, node: u8) -> Result<Self, CanError> {
        let p = frame.expect::<6>(0x200 + u16::from(check_node(node)?), "6")?;
        Ok(Rpdo1 {
            controlword: u16::from_le_bytes([p[0], p[1]]),
            target_velocity: i32::from_le_bytes([p[2], p[3], p[4], p[5]]),
        })
    }
}

impl Tpdo1 {
    pub fn encode(&self, node: u8) -> Result<CanFrame, CanError> {
        CanFrame::new(
            0x180 + u16::from(check_node(node)?),
            &pdo_bytes(self.statusword, self.actual_velocity),
        )
    }

    pub fn decode(frame: &CanFrame, node: u8) -> Result<Self, CanError> {
        let p = frame.expect::<6>(0x180 + u16::from(check_node(node)?), "6")?;
        Ok(Tpdo1 {
            statusword: u16::from_le_bytes([p[0], p[1]]),
            actual_velocity: i32::from_le_bytes([p[2], p[3], p[4], p[5]]),
        })
    }

    /// The drive state the statusword reports.
    pub fn state(&self) -> Result<Cia402State, CanError> {
        Cia402State::from_statusword(self.statusword)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Cia402State::*;

    #[test]
    fn statuswords_decode() {
        assert_eq!(Cia402State::from_statusword(0x0027), Ok(OperationEnabled));
        assert_eq!(Cia402State::from_statusword(0x0037), Ok(OperationEnabled));
        assert_eq!(Cia402State::from_statusword(0x0637), Ok(OperationEnabled));
        assert_eq!(Cia402State::from_statusword(0x0250), Ok(SwitchOnDisabled));
        assert_eq!(Cia402State::from_statusword(0x0231), Ok(ReadyToSwitchOn));
        assert_eq!(Cia402State::from_statusword(0x0233), Ok(SwitchedOn));
        assert_eq!(Cia402State::from_statusword(0x0017), Ok(QuickStopActive));
        assert_eq!(Cia402State::from_statusword(0x0218), Ok(Fault));
        assert_eq!(Cia402State::from_statusword(0x001F), Ok(FaultReactionActive));
        assert_eq!(
            Cia402State::from_statusword(0x0001),
            Err(CanError::UnknownStatusword(0x0001))
        );
        for s in [
            NotReadyToSwitchOn,
            SwitchOnDisabled,
            ReadyToSwitchOn,
            SwitchedOn,
            OperationEnabled,
            QuickStopActive,
            FaultReactionActive,
            Fault,
        ] {
            assert_eq!(Cia402State::from_statusword(s.statusword()), Ok(s));
        }
    }

    #[test]
    fn next_controlword_drives_a_simulated_drive_to_enabled() {
        for start in [
            SwitchOnDisabled,
            ReadyToSwitchOn,
            SwitchedOn,
            QuickStopActive,
            Fault,
            OperationEnabled,
        ] {
            let (mut state, mut previous) = (start, 0u16);
            for _ in 0..6 {
                let cw = next_controlword(state, previous).unwrap();
                state = state.on_controlword(previous, cw);
                previous = cw;
            }
            assert_eq!(state, OperationEnabled, "from {start:?}");
        }
        assert_eq!(next_controlword(NotReadyToSwitchOn, 0), None);
    }

    #[test]
    fn fault_reset_needs_an_edge() {
        assert_eq!(Fault.on_controlword(0x0080, 0x0080), Fault);
        assert_eq!(Fault.on_controlword(0x0000, 0x0080), SwitchOnDisabled);
        assert_eq!(Fault.on_controlword(0x0000, 0x000F), Fault);
    }

    #[test]
    fn stopping_transitions() {
        assert_eq!(
            OperationEnabled.on_controlword(0x0F, controlword::QUICK_STOP),
            QuickStopActive
        );
        assert_eq!(
            OperationEnabled.on_controlword(0x0F, controlword::DISABLE_VOLTAGE),
            SwitchOnDisabled
        );
        assert_eq!(
            OperationEnabled.on_controlword(0x0F, controlword::DISABLE_OPERATION),
            SwitchedOn
        );
        assert_eq!(
            OperationEnabled.on_controlword(0x0F, controlword::SHUTDOWN),
            ReadyToSwitchOn
        );
        assert_eq!(
            SwitchOnDisabled.on_controlword(0, controlword::ENABLE_OPERATION),
            SwitchOnDisabled
        );
        assert_eq!(
            QuickStopActive.on_controlword(0x02, controlword::DISABLE_VOLTAGE),
            SwitchOnDisabled
        );
    }

    #[test]
    fn pdos_round_trip_and_reject() {
        let r = Rpdo1 {
            controlword: 0x000F,
            target_velocity: -1234,
        };
        let f = r.encode(3).unwrap();
        assert_eq!(f.id, 0x203);
        assert_eq!(f.payload().unwrap(), &[0x0F, 0x00, 0x2E, 0xFB, 0xFF, 0xFF]);
        assert_eq!(Rpdo1::decode(&f, 3), Ok(r));
        assert_eq!(
            Rpdo1::decode(&f, 4),
            Err(CanError::WrongId {
                expected: 0x204,
                got: 0x203
            })
        );
        let t = Tpdo1 {
            statusword: 0x0627,
            actual_velocity: 99,
        };
        let f = t.encode(3).unwrap();
        assert_eq!(Tpdo1::decode(&f, 3), Ok(t));
        assert_eq!(Tpdo1::decode(&f, 3).unwrap().state(), Ok(OperationEnabled));
        let mut short = f;
        short.len = 5;
        assert!(matches!(
            Tpdo1::decode(&short, 3),
            Err(CanError::WrongLength { .. })
        ));
        assert_eq!(ModeOfOperation::from_code(3), ModeOfOperation::ProfileVelocity);
        assert_eq!(ModeOfOperation::from_code(-1).code(), -1);
    }
}
