//! Raw sensor samples, as the acquisition processes decode them from the devices.

use iceoryx2::prelude::ZeroCopySend;

/// One reading of the three QRS11 rate gyros (body frame, bias not removed).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("stair.GyroSample.v1")]
#[repr(C)]
pub struct GyroSample {
    /// Angular rate about body x, y, z, rad/s.
    pub rates_rad_s: [f64; 3],
    /// Board sequence counter (wraps), to detect lost CAN frames.
    pub board_seq: u32,
    /// [`GyroSample::SATURATED_X`] and the other flag bits.
    pub flags: u32,
}

impl GyroSample {
    pub const SATURATED_X: u32 = 1 << 0;
    pub const SATURATED_Y: u32 = 1 << 1;
    pub const SATURATED_Z: u32 = 1 << 2;
    /// The board reported an internal fault; the rates must not be used.
    pub const BOARD_FAULT: u32 = 1 << 3;
}

/// One TCM2 inclinometer reading.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("stair.TiltSample.v1")]
#[repr(C)]
pub struct TiltSample {
    /// Pitch, positive nose up, rad.
    pub pitch_rad: f64,
    /// Roll, positive right side down, rad.
    pub roll_rad: f64,
    /// The TCM2 error field (E code), 0 when absent.
    pub error_code: u16,
    /// 1 when pitch and roll may be used; 0 when the sensor flagged the tilt out of range.
    pub valid: u8,
    pub _reserved: [u8; 5],
}

/// The number of beams of the LMS-200's 180 deg / 0.5 deg variant.
pub const LASER_BEAMS: usize = 361;

/// One LMS-200 scan: ranges and the geometry needed to interpret them.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("stair.LaserScan.v1")]
#[repr(C)]
pub struct LaserScan {
    /// Range per beam in millimetres; [`LaserScan::NO_ECHO_MM`] where nothing came back.
    pub ranges_mm: [u16; LASER_BEAMS],
    /// Number of valid entries of `ranges_mm` (181 or 361).
    pub count: u16,
    /// Angle of beam 0, counterclockwise from straight ahead (the LMS-200: -90 deg), rad.
    pub start_angle_rad: f32,
    /// Angle between neighbouring beams, rad.
    pub resolution_rad: f32,
    /// Largest range the scanner reports as a measurement, mm.
    pub max_range_mm: u16,
    /// The telegram's status byte.
    pub status: u8,
    pub _reserved: u8,
}

impl LaserScan {
    /// The 13-bit "no echo / out of range" value of the LMS-200.
    pub const NO_ECHO_MM: u16 = 8191;
}

/// Width and height of a camera frame.
pub const FRAME_WIDTH: usize = 640;
pub const FRAME_HEIGHT: usize = 480;

/// One 640x480 8-bit grayscale camera frame, row-major, published zero-copy (300 KB).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("stair.CameraFrame.v1")]
#[repr(C)]
pub struct CameraFrame {
    pub width: u32,
    pub height: u32,
    /// Frame counter of the camera (wraps).
    pub frame_number: u32,
    pub exposure_us: u32,
    pub pixels: [u8; FRAME_WIDTH * FRAME_HEIGHT],
}

/// One classic CAN 2.0A frame, as carried by the simulated bus over iceoryx2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.CanFrame.v1")]
#[repr(C)]
pub struct CanFrame {
    /// 11-bit identifier.
    pub id: u16,
    /// Data length 0..=8.
    pub len: u8,
    pub _reserved: u8,
    pub data: [u8; 8],
}

/// What the two motor drives report (CiA 402 TPDOs), gathered by the CAN owner.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("stair.MotorFeedback.v1")]
#[repr(C)]
pub struct MotorFeedback {
    /// Actual track speeds, m/s.
    pub left_m_s: f64,
    pub right_m_s: f64,
    /// The speeds last written to the drives, m/s (after the actuator gate).
    pub commanded_left_m_s: f64,
    pub commanded_right_m_s: f64,
    /// CiA 402 statuswords of the left and right drive.
    pub statusword: [u16; 2],
    /// Bit 0: left drive silent (heartbeat lost); bit 1: right; bit 2: gate holding zero.
    pub faults: u32,
}

impl MotorFeedback {
    pub const LEFT_SILENT: u32 = 1 << 0;
    pub const RIGHT_SILENT: u32 = 1 << 1;
    pub const GATE_HOLDING: u32 = 1 << 2;
}
