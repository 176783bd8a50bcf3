//! The SICK LMS-200: the driver ([`driver`]), the scan message it publishes, and the process
//! (`acq-laser`, [`process`]).

pub mod driver;
pub mod process;

use std::time::Duration;

use shm_types::{LASER_BEAMS, LaserScan};
use stair_config::robot::Laser;
use stair_protocols::lms200::{BaudRate, RangeFormat, Scan};

pub use driver::{LaserCounters, LaserError, LaserSettings, Lms200Driver, TimedScan};

use crate::config::SerialDeviceParams;

/// The driver's settings from robot.toml (`sensors.laser`) and acquisition.toml (`[laser]`).
pub fn settings(laser: &Laser, params: &SerialDeviceParams) -> Result<LaserSettings, String> {
    let baud = BaudRate::from_bits_per_second(laser.baud)
        .ok_or_else(|| format!("{} is not an LMS-200 rate", laser.baud))?;
    let resolution_cdeg = (laser.resolution_deg * 100.0).round() as u16;
    let angle_deg = (f64::from(laser.beams - 1) * laser.resolution_deg).round() as u16;
    Ok(LaserSettings {
        baud,
        angle_deg,
        resolution_cdeg,
        response_timeout: Duration::from_millis(params.response_timeout_ms),
        mode_switch_timeout: Duration::from_millis(params.mode_switch_timeout_ms),
        baud_settle: Duration::from_millis(params.baud_settle_ms),
        stream_timeout: Duration::from_millis(params.stream_timeout_ms),
        retries: params.request_retries,
    })
}

/// Why a decoded scan cannot become a [`LaserScan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ScanRejection {
    #[error("{0} beams do not fit the message's {LASER_BEAMS}")]
    TooManyBeams(usize),
    #[error("{0} beams: not the configured variant")]
    WrongBeamCount(usize),
}

/// The message for `scan`, measured with `settings`' variant in `format`. Beams without echo carry
/// [`LaserScan::NO_ECHO_MM`]; beam 0 points to the robot's right (SICK convention).
pub fn to_message(
    scan: &Scan,
    settings: &LaserSettings,
    format: RangeFormat,
) -> Result<LaserScan, ScanRejection> {
    let n = scan.ranges_mm.len();
    if n > LASER_BEAMS {
        return Err(ScanRejection::TooManyBeams(n));
    }
    let expected = usize::from(settings.angle_deg * 100 / settings.resolution_cdeg.max(1)) + 1;
    if n != expected {
        return Err(ScanRejection::WrongBeamCount(n));
    }
    let mut ranges_mm = [LaserScan::NO_ECHO_MM; LASER_BEAMS];
    for (slot, &r) in ranges_mm.iter_mut().zip(&scan.ranges_mm) {
        *slot = if r == Scan::NO_ECHO {
            LaserScan::NO_ECHO_MM
        } else {
            r.min(LaserScan::NO_ECHO_MM - 1)
        };
    }
    Ok(LaserScan {
        ranges_mm,
        count: n as u16,
        start_angle_rad: (-f64::from(settings.angle_deg) / 2.0).to_radians() as f32,
        resolution_rad: (f64::from(settings.resolution_cdeg) / 100.0).to_radians() as f32,
        max_range_mm: format.no_echo_raw().min(LaserScan::NO_ECHO_MM) - 1,
        status: scan.status.0,
        _reserved: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use stair_protocols::lms200::{RangeUnit, StatusByte};

    fn settings() -> LaserSettings {
        LaserSettings {
            baud: BaudRate::B38400,
            angle_deg: 180,
            resolution_cdeg: 50,
            response_timeout: Duration::ZERO,
            mode_switch_timeout: Duration::ZERO,
            baud_settle: Duration::ZERO,
            stream_timeout: Duration::ZERO,
            retries: 0,
        }
    }

    #[test]
    fn scans_become_messages_or_are_refused() {
        let mut ranges: Vec<u16> = (0..361).map(|i| 500 + i).collect();
        ranges[7] = Scan::NO_ECHO;
        let scan = Scan {
            flags: vec![0; 361],
            ranges_mm: ranges,
            unit: RangeUnit::Millimetre,
            partial_scan_index: 0,
            realtime_index: None,
            status: StatusByte(0x10),
        };
        let m = to_message(&scan, &settings(), RangeFormat::Bits13).unwrap();
        assert_eq!((m.count, m.ranges_mm[0], m.ranges_mm[360]), (361, 500, 860));
        assert_eq!(m.ranges_mm[7], LaserScan::NO_ECHO_MM);
        assert!((f64::from(m.start_angle_rad) + std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(m.max_range_mm, 8190);
        let short = Scan {
            ranges_mm: vec![1; 181],
            flags: vec![0; 181],
            ..scan
        };
        assert_eq!(
            to_message(&short, &settings(), RangeFormat::Bits13),
            Err(ScanRejection::WrongBeamCount(181))
        );
    }
}
