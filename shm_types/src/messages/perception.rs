//! Heading and centre-position observations from the laser walls and the camera's stair edges.

use iceoryx2::prelude::ZeroCopySend;

/// Why a scan or frame gave no usable observation (or `Ok` when it did).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.ObservationStatus.v1")]
#[repr(C)]
pub struct ObservationStatus(pub u8);

impl ObservationStatus {
    pub const OK: Self = Self(0);
    /// Heading is valid but d_L/d_R is not (a wall is missing).
    pub const HEADING_ONLY: Self = Self(1);
    pub const NO_OBSERVATION: Self = Self(2);

    pub fn has_heading(self) -> bool {
        self == Self::OK || self == Self::HEADING_ONLY
    }
}

/// The laser's view of the stairwell walls (paper section 4).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("stair.LaserWalls.v1")]
#[repr(C)]
pub struct LaserWalls {
    /// Robot heading relative to the staircase, rad, CCW positive.
    pub heading_rad: f64,
    /// Variance of `heading_rad`, rad^2, from the line fits' residuals.
    pub heading_var_rad2: f64,
    /// Perpendicular distances to the left and right walls, m (0 when not seen).
    pub d_left_m: f64,
    pub d_right_m: f64,
    /// Distance to the wall at the top of the flight along the heading, m (0 when not seen).
    pub wall_ahead_m: f64,
    pub segments: u16,
    pub status: ObservationStatus,
    /// The library's reason code when `status` is `NO_OBSERVATION`.
    pub reason: u8,
    pub _reserved: u32,
}

/// The camera's stair-edge observation (paper section 3).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("stair.VisionEdges.v1")]
#[repr(C)]
pub struct VisionEdges {
    /// Robot heading relative to the staircase, rad, CCW positive (merit-weighted over the edges).
    pub heading_rad: f64,
    /// Variance of `heading_rad`, rad^2, derived from the figure of merit.
    pub heading_var_rad2: f64,
    /// Figure of merit G = sum(L_h) / sum(sigma).
    pub merit: f64,
    /// d_L / d_R from the edges' end points (0 when not available).
    pub d_ratio: f64,
    pub edges: u16,
    pub status: ObservationStatus,
    pub reason: u8,
    pub _reserved: u32,
}
