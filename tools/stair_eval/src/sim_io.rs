//! The simulator's side of the wiring: its sensor samples as the libraries' inputs, and the
//! controller's command as the simulator's. On the robot the acquisition processes do the same
//! conversions from the devices' wire formats.

use controller::CommandStatus;
use stairsim::sensors::laser::{NO_ECHO_MM, Scan};

/// The scan's ranges in metres for the laser wall extractor (beam 0 to the right); the LMS
/// "no echo" code becomes the scanner's maximum range, which the extractor counts as no echo.
pub fn scan_ranges_m(scan: &Scan, max_range_m: f64, out: &mut Vec<f64>) {
    out.clear();
    out.extend(scan.ranges_mm.iter().map(|&mm| {
        if mm == NO_ECHO_MM {
            max_range_m
        } else {
            f64::from(mm) / 1000.0
        }
    }));
}

/// The controller's command as track speed and arm set-points. A stopped command is exactly zero
/// speed (the drives then hold the robot).
pub fn sim_command(cmd: &controller::Command) -> stairsim::Command {
    let stopped = cmd.status == CommandStatus::Stopped;
    stairsim::Command {
        left_m_s: if stopped { 0.0 } else { cmd.left_m_s },
        right_m_s: if stopped { 0.0 } else { cmd.right_m_s },
        arm_rad: cmd.arm_angle_deg.to_radians(),
    }
}
