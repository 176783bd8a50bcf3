//! The simulator's own topics: ground truth, fault requests and where its devices are.

use iceoryx2::prelude::ZeroCopySend;

use crate::FixedName;

/// The simulated world's true state, for evaluation and plots only (no algorithm subscribes to it).
///
/// v2: the drives' motor commands, so a test sees when the tracks were told to stop.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("stair.SimTruth.v2")]
#[repr(C)]
pub struct SimTruth {
    /// Simulation time, s.
    pub t_s: f64,
    /// Position in the staircase frame, m (x up the flight, y left, z up).
    pub position_m: [f64; 3],
    pub heading_rad: f64,
    pub pitch_rad: f64,
    pub roll_rad: f64,
    pub yaw_rate_rad_s: f64,
    pub speed_m_s: f64,
    pub d_left_m: f64,
    pub d_right_m: f64,
    /// Distance climbed along the flight, m: the fraction of the flight climbed (x over the last
    /// nosing's x) times the flight's length; negative before the first riser.
    pub progress_m: f64,
    pub wall_contacts: u32,
    /// Phase of the climb, one of [`SimPhase`]'s codes.
    pub phase: u8,
    pub _reserved: [u8; 3],
    /// What the left and right drive command their motors now, drive velocity counts (0 when the
    /// drive may not move: not enabled, not operational, faulted).
    pub motor_command_counts: [i32; 2],
}

/// The codes of [`SimTruth::phase`]: the simulator's climb phase, from the support geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimPhase;

impl SimPhase {
    /// On the floor in front of the stairs.
    pub const APPROACH: u8 = 0;
    /// Getting onto the first steps.
    pub const MOUNTING: u8 = 1;
    /// Lying on the nosings of the flight.
    pub const FLIGHT: u8 = 2;
    /// Front past the last nosing, still pitched up.
    pub const CRESTING: u8 = 3;
    /// Past the last nosing with the tilt levelled out.
    pub const LANDING: u8 = 4;

    /// The phase's name (as the simulator's CSV and `stairctl` print it); "unknown" for other codes.
    pub fn name(code: u8) -> &'static str {
        match code {
            Self::APPROACH => "approach",
            Self::MOUNTING => "mounting",
            Self::FLIGHT => "flight",
            Self::CRESTING => "cresting",
            Self::LANDING => "landing",
            _ => "unknown",
        }
    }
}

/// A fault the simulator injects on request (the operator's `stairctl chaos`).
///
/// Which `fault` applies to which `device` (names in [`SimFaultDevice`], codes in [`SimFaultCode`]):
///
/// | fault | devices | `axis` | `magnitude` |
/// |---|---|---|---|
/// | `DROPOUT` | laser, tilt (the line goes dead), camera (no frames), gyro (board silent), drive-left/right (drive sends nothing) | - | - |
/// | `GARBLE` | laser, tilt: bytes get one bit flipped, both directions | - | probability per byte, 0..1 |
/// | `LOSE_BYTES` | laser, tilt: bytes lost, both directions | - | probability per byte, 0..1 |
/// | `STUCK_AXIS` | gyro: the axis repeats its last word | 0 x, 1 y, 2 z | - |
/// | `BIAS_STEP` | gyro: a step added to the axis' rate | 0 x, 1 y, 2 z | rad/s |
/// | `CLEAR` | the named device, or every device for `SimFaultDevice::ALL` | - | - |
///
/// A request the simulator cannot apply (unknown device or code, a fault the device does not have,
/// an axis beyond 2, a probability outside 0..1) is rejected and counted, not guessed at.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("stair.SimFault.v1")]
#[repr(C)]
pub struct SimFault {
    /// The device, one of [`SimFaultDevice`]'s names.
    pub device: FixedName,
    /// One of [`SimFaultCode`]'s codes.
    pub fault: u8,
    pub axis: u8,
    pub _reserved: [u8; 6],
    /// Fault magnitude where one applies (garble or loss probability, bias step in rad/s).
    pub magnitude: f64,
    /// How long the fault lasts, ns (0: until cleared).
    pub duration_ns: u64,
}

/// The codes of [`SimFault::fault`]. 0 is no fault, so an all-zero request is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimFaultCode;

impl SimFaultCode {
    pub const DROPOUT: u8 = 1;
    pub const GARBLE: u8 = 2;
    pub const LOSE_BYTES: u8 = 3;
    pub const STUCK_AXIS: u8 = 4;
    pub const BIAS_STEP: u8 = 5;
    pub const CLEAR: u8 = 6;

    /// Every code with its name (`stairctl chaos` spells them so).
    pub const NAMES: [(u8, &'static str); 6] = [
        (Self::DROPOUT, "dropout"),
        (Self::GARBLE, "garble"),
        (Self::LOSE_BYTES, "lose-bytes"),
        (Self::STUCK_AXIS, "stuck-axis"),
        (Self::BIAS_STEP, "bias-step"),
        (Self::CLEAR, "clear"),
    ];

    /// The code of a name from [`Self::NAMES`].
    pub fn from_name(name: &str) -> Option<u8> {
        Self::NAMES.iter().find(|(_, n)| *n == name).map(|(c, _)| *c)
    }

    /// The name of a code ("unknown" for other codes).
    pub fn name(code: u8) -> &'static str {
        Self::NAMES
            .iter()
            .find(|(c, _)| *c == code)
            .map_or("unknown", |(_, n)| n)
    }
}

/// The device names of [`SimFault::device`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimFaultDevice;

impl SimFaultDevice {
    pub const LASER: &'static str = "laser";
    pub const CAMERA: &'static str = "camera";
    pub const TILT: &'static str = "tilt";
    pub const GYRO: &'static str = "gyro";
    pub const DRIVE_LEFT: &'static str = "drive-left";
    pub const DRIVE_RIGHT: &'static str = "drive-right";
    /// Only with `CLEAR`: every device.
    pub const ALL: &'static str = "all";
    pub const NAMES: [&'static str; 7] = [
        Self::LASER,
        Self::CAMERA,
        Self::TILT,
        Self::GYRO,
        Self::DRIVE_LEFT,
        Self::DRIVE_RIGHT,
        Self::ALL,
    ];
}

/// Where the simulator's serial devices are, so the acquisition processes can open them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("stair.SimDevices.v1")]
#[repr(C)]
pub struct SimDevices {
    /// Path of the LMS-200's pseudo-terminal.
    pub laser_tty: [u8; 64],
    /// Path of the TCM2's pseudo-terminal.
    pub tilt_tty: [u8; 64],
    pub simulator: FixedName,
}
