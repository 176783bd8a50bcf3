//! From the physics' samples to what the wire-level devices are fed, and from the fault state to
//! the devices' fault switches. Pure conversions; the shell does the locking.

use crate::devices::faults::LineFaults;
use crate::devices::lms200::LaserInput;
use crate::devices::tcm2::Tcm2Input;
use crate::sensors::laser::Scan;
use crate::sensors::tilt::TiltSample;
use crate::truth::Truth;

use super::faults::LineState;

/// The LMS-200's input from a scan: the same millimetre ranges, the same beam order.
pub fn laser_input(scan: &Scan) -> LaserInput {
    LaserInput {
        ranges_mm: scan.ranges_mm.clone(),
        resolution_cdeg: (scan.resolution_rad.to_degrees() * 100.0).round() as u16,
    }
}

/// The TCM2's input from a tilt sample, with the compass heading from the truth (the TCM2's compass
/// is not modelled beyond this: degrees clockwise from the staircase's x axis, 0..360).
///
/// Both use the same roll sign (left side up = right side down, positive). A sample the model
/// flags out of range is pushed just past the device's range so the device flags E002 itself.
pub fn tilt_input(sample: &TiltSample, truth: &Truth, range_deg: f64) -> Tcm2Input {
    let past = |a: f64| {
        let d = a.to_degrees();
        if sample.out_of_range && d.abs() >= range_deg - 1e-9 {
            d.signum() * (range_deg + 0.1)
        } else {
            d
        }
    };
    Tcm2Input {
        heading_deg: (-truth.heading.to_degrees()).rem_euclid(360.0),
        pitch_deg: past(sample.pitch_rad),
        roll_deg: past(sample.roll_rad),
        ..Tcm2Input::default()
    }
}

/// Set both directions of a serial line to `state` (dropout is the line's own switch).
pub fn set_line_faults(tx: &mut LineFaults, rx: &mut LineFaults, state: &LineState) {
    for f in [tx, rx] {
        f.garble_probability = state.garble_probability;
        f.loss_probability = state.loss_probability;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::laser::NO_ECHO_MM;

    #[test]
    fn a_scan_becomes_the_devices_ranges() {
        let scan = Scan {
            measured_s: 0.0,
            resolution_rad: 0.5f64.to_radians(),
            ranges_mm: vec![1234, NO_ECHO_MM, 8000],
        };
        let input = laser_input(&scan);
        assert_eq!(input.resolution_cdeg, 50);
        assert_eq!(input.ranges_mm, vec![1234, NO_ECHO_MM, 8000]);
    }

    #[test]
    fn an_out_of_range_tilt_is_flagged_by_the_device_range() {
        let mut s = TiltSample {
            measured_s: 0.0,
            pitch_rad: 50f64.to_radians(),
            roll_rad: 2f64.to_radians(),
            out_of_range: true,
        };
        let truth = crate::truth::Truth {
            t: 0.0,
            x: 0.0,
            y: 0.0,
            z: 0.0,
            heading: 10f64.to_radians(),
            yaw_zyx: 0.0,
            yaw_rate: 0.0,
            pitch: 0.0,
            roll: 0.0,
            speed: 0.0,
            d_left: 0.5,
            d_right: 0.5,
            phase: crate::vehicle::Phase::Approach,
            progress: 0.0,
            arm: 0.0,
            track_speed: [0.0; 2],
            wall_contacts: 0,
        };
        let i = tilt_input(&s, &truth, 50.0);
        assert!(i.pitch_deg > 50.0 && (i.roll_deg - 2.0).abs() < 1e-9);
        assert!(
            (i.heading_deg - 350.0).abs() < 1e-9,
            "CCW heading 10 deg is compass 350"
        );
        s.out_of_range = false;
        assert!((tilt_input(&s, &truth, 50.0).pitch_deg - 50.0).abs() < 1e-9);
    }
}
