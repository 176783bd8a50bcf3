//! The simulator's samples as the messages the acquisition processes publish for them. On the robot
//! the acquisition processes build the same messages from the devices' wire formats (the LMS-200's
//! telegram, the frame grabber's buffer).

use shm_types::{CameraFrame, FRAME_HEIGHT, FRAME_WIDTH, LASER_BEAMS, LaserScan, Message};
use stairsim::sensors::camera::Frame;
use stairsim::sensors::laser::{NO_ECHO_MM, Scan};

/// The scan as `sensors/laser_scan`: ranges in mm, the LMS-200's no-echo code where nothing came
/// back (beam 0 to the right, at -90 deg).
pub fn scan_message(scan: &Scan) -> LaserScan {
    let mut m = LaserScan::zeroed();
    let n = scan.ranges_mm.len().min(LASER_BEAMS);
    for (out, &mm) in m.ranges_mm.iter_mut().zip(&scan.ranges_mm[..n]) {
        *out = if mm == NO_ECHO_MM {
            LaserScan::NO_ECHO_MM
        } else {
            mm
        };
    }
    m.count = n as u16;
    m.start_angle_rad = -std::f32::consts::FRAC_PI_2;
    m.resolution_rad = scan.resolution_rad as f32;
    m.max_range_mm = LaserScan::NO_ECHO_MM - 1;
    m
}

/// The frame into `out` as `sensors/image` carries it; `false` (nothing written) for a frame of
/// another size than the camera's.
pub fn fill_frame(frame: &Frame, out: &mut CameraFrame) -> bool {
    if frame.width as usize != FRAME_WIDTH
        || frame.height as usize != FRAME_HEIGHT
        || frame.pixels.len() != out.pixels.len()
    {
        return false;
    }
    out.width = frame.width;
    out.height = frame.height;
    out.frame_number = out.frame_number.wrapping_add(1);
    out.pixels.copy_from_slice(&frame.pixels);
    true
}
