//! The simulator's own topics: ground truth, fault requests and where its devices are.

use iceoryx2::prelude::ZeroCopySend;

use crate::FixedName;

/// The simulated world's true state, for evaluation and plots only (no algorithm subscribes to it).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("stair.SimTruth.v1")]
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
    /// Distance travelled along the flight, m.
    pub progress_m: f64,
    pub wall_contacts: u32,
    /// The simulator's phase code (approach, first step, flight, landing, done, failed).
    pub phase: u8,
    pub _reserved: [u8; 3],
}

/// A fault the simulator injects on request (the operator's `stairctl chaos`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("stair.SimFault.v1")]
#[repr(C)]
pub struct SimFault {
    /// The device: "laser", "camera", "tilt", "gyro", "drive-left", "drive-right".
    pub device: FixedName,
    /// The simulator's fault code (drop out, garble, stuck axis, bias step, silent, clear).
    pub fault: u8,
    pub axis: u8,
    pub _reserved: [u8; 6],
    /// Fault magnitude where one applies (garble probability, bias step in rad/s).
    pub magnitude: f64,
    /// How long the fault lasts, ns (0: until cleared).
    pub duration_ns: u64,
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
