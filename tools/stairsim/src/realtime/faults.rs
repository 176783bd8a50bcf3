//! Fault requests from `topics::SIM_FAULT`: checked, held with their expiry, and folded into the
//! state each device should be in now. Pure: the shell applies [`FaultState`] to the devices.
//!
//! A request replaces an active fault of the same device, kind and axis (a new duration, a new
//! magnitude); `CLEAR` removes the device's faults (`all`: every device's). A request that cannot
//! be applied is rejected with a [`FaultRejection`] and counted, never guessed at.

use shm_types::{SimFault, SimFaultCode, SimFaultDevice};

use crate::devices::gyro_board::GyroFaults;

/// A device that can be faulted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Device {
    Laser,
    Camera,
    Tilt,
    Gyro,
    /// 0 left, 1 right.
    Drive(usize),
}

impl Device {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            SimFaultDevice::LASER => Self::Laser,
            SimFaultDevice::CAMERA => Self::Camera,
            SimFaultDevice::TILT => Self::Tilt,
            SimFaultDevice::GYRO => Self::Gyro,
            SimFaultDevice::DRIVE_LEFT => Self::Drive(0),
            SimFaultDevice::DRIVE_RIGHT => Self::Drive(1),
            _ => return None,
        })
    }
}

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// The device is gone: a dead serial line, no frames, a silent gyro board, a mute drive.
    Dropout,
    /// Serial lines: each byte has one bit flipped with this probability.
    Garble(f64),
    /// Serial lines: each byte is lost with this probability.
    LoseBytes(f64),
    /// Gyro: the axis repeats its last word.
    StuckAxis(usize),
    /// Gyro: a step added to the axis' rate, deg/s.
    BiasStep(usize, f64),
}

impl Kind {
    /// Same slot: a new request of this kind replaces the old one.
    fn same_slot(&self, other: &Kind) -> bool {
        match (self, other) {
            (Kind::StuckAxis(a), Kind::StuckAxis(b)) | (Kind::BiasStep(a, _), Kind::BiasStep(b, _)) => a == b,
            _ => std::mem::discriminant(self) == std::mem::discriminant(other),
        }
    }
}

/// Why a fault request was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultRejection {
    #[error("unknown device {0:?}")]
    UnknownDevice(String),
    #[error("unknown fault code {0}")]
    UnknownCode(u8),
    #[error("{0} cannot have fault {1}")]
    NotApplicable(&'static str, &'static str),
    #[error("axis {0} is not 0, 1 or 2")]
    Axis(u8),
    #[error("magnitude {0} is out of range")]
    Magnitude(f64),
}

impl FaultRejection {
    /// Short reason for counters.
    pub fn reason(&self) -> &'static str {
        match self {
            Self::UnknownDevice(_) => "fault_unknown_device",
            Self::UnknownCode(_) => "fault_unknown_code",
            Self::NotApplicable(..) => "fault_not_applicable",
            Self::Axis(_) => "fault_axis",
            Self::Magnitude(_) => "fault_magnitude",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Active {
    device: Device,
    kind: Kind,
    until_ns: Option<u64>,
}

/// One serial line's faults.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LineState {
    pub dropout: bool,
    pub garble_probability: f64,
    pub loss_probability: f64,
}

/// What every device should be doing now.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultState {
    pub laser: LineState,
    pub tilt: LineState,
    pub camera_dropout: bool,
    pub gyro: GyroFaults,
    /// Left, right: the drive sends nothing.
    pub drive_mute: [bool; 2],
}

/// The active faults and the counts of requests.
#[derive(Debug, Clone, Default)]
pub struct FaultTable {
    active: Vec<Active>,
    /// Requests applied (faults set or cleared).
    pub applied: u64,
    /// Requests refused.
    pub rejected: u64,
    /// Faults that ended by their duration.
    pub expired: u64,
}

fn name(d: Device) -> &'static str {
    match d {
        Device::Laser => SimFaultDevice::LASER,
        Device::Camera => SimFaultDevice::CAMERA,
        Device::Tilt => SimFaultDevice::TILT,
        Device::Gyro => SimFaultDevice::GYRO,
        Device::Drive(0) => SimFaultDevice::DRIVE_LEFT,
        Device::Drive(_) => SimFaultDevice::DRIVE_RIGHT,
    }
}

/// A checked request.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Request {
    ClearAll,
    Clear(Device),
    Set(Device, Kind),
}

fn parse(f: &SimFault) -> Result<Request, FaultRejection> {
    let device_name = f.device.as_str();
    if f.fault == SimFaultCode::CLEAR && device_name == SimFaultDevice::ALL {
        return Ok(Request::ClearAll);
    }
    let device =
        Device::parse(device_name).ok_or_else(|| FaultRejection::UnknownDevice(device_name.into()))?;
    let serial = matches!(device, Device::Laser | Device::Tilt);
    let axis = || {
        if f.axis <= 2 {
            Ok(usize::from(f.axis))
        } else {
            Err(FaultRejection::Axis(f.axis))
        }
    };
    let probability = || {
        if (0.0..=1.0).contains(&f.magnitude) {
            Ok(f.magnitude)
        } else {
            Err(FaultRejection::Magnitude(f.magnitude))
        }
    };
    let not = || FaultRejection::NotApplicable(name(device), SimFaultCode::name(f.fault));
    let kind = match f.fault {
        SimFaultCode::CLEAR => return Ok(Request::Clear(device)),
        SimFaultCode::DROPOUT => Kind::Dropout,
        SimFaultCode::GARBLE if serial => Kind::Garble(probability()?),
        SimFaultCode::LOSE_BYTES if serial => Kind::LoseBytes(probability()?),
        SimFaultCode::STUCK_AXIS if device == Device::Gyro => Kind::StuckAxis(axis()?),
        SimFaultCode::BIAS_STEP if device == Device::Gyro => {
            if !f.magnitude.is_finite() {
                return Err(FaultRejection::Magnitude(f.magnitude));
            }
            Kind::BiasStep(axis()?, f.magnitude.to_degrees())
        }
        SimFaultCode::GARBLE
        | SimFaultCode::LOSE_BYTES
        | SimFaultCode::STUCK_AXIS
        | SimFaultCode::BIAS_STEP => {
            return Err(not());
        }
        other => return Err(FaultRejection::UnknownCode(other)),
    };
    Ok(Request::Set(device, kind))
}

impl FaultTable {
    /// Apply request `f` received at `now_ns`.
    pub fn request(&mut self, f: &SimFault, now_ns: u64) -> Result<(), FaultRejection> {
        let parsed = parse(f).inspect_err(|_| self.rejected += 1)?;
        self.applied += 1;
        match parsed {
            Request::ClearAll => self.active.clear(),
            Request::Clear(device) => self.active.retain(|a| a.device != device),
            Request::Set(device, kind) => {
                self.active
                    .retain(|a| !(a.device == device && a.kind.same_slot(&kind)));
                let until_ns = (f.duration_ns > 0).then(|| now_ns.saturating_add(f.duration_ns));
                self.active.push(Active {
                    device,
                    kind,
                    until_ns,
                });
            }
        }
        Ok(())
    }

    /// End the faults whose duration is over at `now_ns`; true if any ended.
    pub fn expire(&mut self, now_ns: u64) -> bool {
        let before = self.active.len();
        self.active.retain(|a| a.until_ns.is_none_or(|u| now_ns < u));
        let ended = before - self.active.len();
        self.expired += ended as u64;
        ended > 0
    }

    /// Faults active now.
    pub fn active_count(&self) -> usize {
        self.active.len()
    }

    /// The state every device should be in.
    pub fn state(&self) -> FaultState {
        let mut s = FaultState::default();
        for a in &self.active {
            let line = match a.device {
                Device::Laser => Some(&mut s.laser),
                Device::Tilt => Some(&mut s.tilt),
                _ => None,
            };
            match (a.device, a.kind, line) {
                (_, Kind::Dropout, Some(l)) => l.dropout = true,
                (_, Kind::Garble(p), Some(l)) => l.garble_probability = p,
                (_, Kind::LoseBytes(p), Some(l)) => l.loss_probability = p,
                (Device::Camera, Kind::Dropout, _) => s.camera_dropout = true,
                (Device::Gyro, Kind::Dropout, _) => s.gyro.silent = true,
                (Device::Gyro, Kind::StuckAxis(i), _) => s.gyro.stuck[i] = true,
                (Device::Gyro, Kind::BiasStep(i, b), _) => s.gyro.bias_step_deg_s[i] = b,
                (Device::Drive(i), Kind::Dropout, _) => s.drive_mute[i] = true,
                _ => {}
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::FixedName;

    fn fault(device: &str, code: u8, axis: u8, magnitude: f64, duration_ns: u64) -> SimFault {
        SimFault {
            device: FixedName::new(device),
            fault: code,
            axis,
            magnitude,
            duration_ns,
            ..Default::default()
        }
    }

    #[test]
    fn faults_apply_expire_and_clear() {
        let mut t = FaultTable::default();
        t.request(&fault("laser", SimFaultCode::GARBLE, 0, 0.1, 0), 0)
            .unwrap();
        t.request(&fault("gyro", SimFaultCode::BIAS_STEP, 2, 0.01, 1_000), 0)
            .unwrap();
        t.request(&fault("drive-right", SimFaultCode::DROPOUT, 0, 0.0, 0), 0)
            .unwrap();
        let s = t.state();
        assert_eq!(s.laser.garble_probability, 0.1);
        assert!((s.gyro.bias_step_deg_s[2] - 0.01f64.to_degrees()).abs() < 1e-12);
        assert_eq!(s.drive_mute, [false, true]);
        assert!(!t.expire(999));
        assert!(t.expire(1_000), "the bias step lasted 1000 ns");
        assert_eq!(t.state().gyro.bias_step_deg_s, [0.0; 3]);
        t.request(&fault("laser", SimFaultCode::CLEAR, 0, 0.0, 0), 2_000)
            .unwrap();
        assert_eq!(t.state().laser, LineState::default());
        assert_eq!(t.state().drive_mute, [false, true], "only the laser was cleared");
        t.request(&fault("all", SimFaultCode::CLEAR, 0, 0.0, 0), 2_000)
            .unwrap();
        assert_eq!(t.state(), FaultState::default());
        assert_eq!((t.applied, t.rejected, t.expired), (5, 0, 1));
    }

    #[test]
    fn a_new_request_replaces_the_same_slot_only() {
        let mut t = FaultTable::default();
        t.request(&fault("gyro", SimFaultCode::STUCK_AXIS, 0, 0.0, 0), 0)
            .unwrap();
        t.request(&fault("gyro", SimFaultCode::STUCK_AXIS, 1, 0.0, 0), 0)
            .unwrap();
        t.request(&fault("gyro", SimFaultCode::STUCK_AXIS, 1, 0.0, 0), 0)
            .unwrap();
        assert_eq!(t.active_count(), 2);
        assert_eq!(t.state().gyro.stuck, [true, true, false]);
    }

    #[test]
    fn impossible_requests_are_refused_and_counted() {
        let mut t = FaultTable::default();
        let bad = [
            fault("toaster", SimFaultCode::DROPOUT, 0, 0.0, 0),
            fault("laser", 0, 0, 0.0, 0),
            fault("laser", 99, 0, 0.0, 0),
            fault("camera", SimFaultCode::GARBLE, 0, 0.1, 0),
            fault("gyro", SimFaultCode::STUCK_AXIS, 3, 0.0, 0),
            fault("tilt", SimFaultCode::LOSE_BYTES, 0, 1.5, 0),
            fault("gyro", SimFaultCode::BIAS_STEP, 0, f64::NAN, 0),
            fault("all", SimFaultCode::DROPOUT, 0, 0.0, 0),
        ];
        for f in &bad {
            assert!(t.request(f, 0).is_err(), "{f:?}");
        }
        assert_eq!((t.applied, t.rejected), (0, bad.len() as u64));
        assert_eq!(t.state(), FaultState::default());
    }
}
