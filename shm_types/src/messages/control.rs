//! Track commands and the supervisor's drive permit.

use iceoryx2::prelude::ZeroCopySend;

/// What the controller is doing, carried with every track command; the actuator gate forwards only
/// commands whose mode is [`ControlMode::ACTIVE`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.ControlMode.v1")]
#[repr(C)]
pub struct ControlMode(pub u8);

impl ControlMode {
    /// Not configured or deactivated: the command is zero and must not be forwarded.
    pub const INACTIVE: Self = Self(0);
    pub const ACTIVE: Self = Self(1);
    /// Active but stopping on purpose (stale inputs, top reached): zero speeds.
    pub const STOPPING: Self = Self(2);
}

/// A command for the two tracks and the arms.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("stair.TrackCommand.v1")]
#[repr(C)]
pub struct TrackCommand {
    /// Track speed set-points, m/s, positive forward.
    pub left_m_s: f64,
    pub right_m_s: f64,
    /// Arm angle set-point, rad, positive raised forward.
    pub arm_angle_rad: f64,
    pub mode: ControlMode,
    /// The climb sequencer's phase (controller-defined code).
    pub phase: u8,
    pub _reserved: [u8; 6],
}

/// The supervisor's permission to drive: the actuator gate forwards commands only while it holds a
/// granted permit that has not expired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.DrivePermit.v1")]
#[repr(C)]
pub struct DrivePermit {
    /// The permit expires at this CLOCK_MONOTONIC time unless renewed.
    pub valid_until_ns: u64,
    /// Increments whenever the supervisor changes its decision (grant or revoke).
    pub epoch: u64,
    /// 1 granted, 0 revoked.
    pub granted: u8,
    pub _reserved: [u8; 7],
}
