//! The PNI TCM2 tilt sensor: the driver ([`driver`]), the sample it publishes, and the process
//! (`acq-tilt`, [`process`]).

pub mod driver;
pub mod process;

use std::time::Duration;

use shm_types::TiltSample;
use stair_config::robot::Tilt;
use stair_protocols::tcm2::OutputWord;

pub use driver::{Tcm2Driver, TiltCounters, TiltError, TiltSettings, TimedWord};

use crate::config::TiltParams;

/// The driver's settings from robot.toml (`sensors.tilt`) and acquisition.toml (`[tilt]`).
pub fn settings(tilt: &Tilt, params: &TiltParams) -> TiltSettings {
    TiltSettings {
        baud: tilt.baud,
        rate_hz: tilt.rate_hz.round().clamp(1.0, 8.0) as u8,
        response_timeout: Duration::from_millis(params.response_timeout_ms),
        stream_timeout: Duration::from_millis(params.stream_timeout_ms),
        retries: params.request_retries,
    }
}

/// The message for a word that has pitch and roll (`None` otherwise). Signs pass through: the
/// TCM2 reports pitch positive nose up and roll positive right side down, the message's
/// convention. `valid` is 0 when the error field says the inclinometer is out of range (E002) or
/// the calibration memory failed; the angles are then what the device printed (pinned at its
/// range) and must not be used.
pub fn to_message(word: &OutputWord) -> Option<TiltSample> {
    let (pitch, roll) = (word.pitch_deg?, word.roll_deg?);
    let error = word.error.map_or(0, |e| e.0);
    Some(TiltSample {
        pitch_rad: pitch.to_radians(),
        roll_rad: roll.to_radians(),
        error_code: error,
        valid: u8::from(word.valid_tilt_deg().is_some()),
        _reserved: [0; 5],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use stair_protocols::tcm2::{Tcm2Event, parse_line};

    fn word(line: &[u8]) -> OutputWord {
        let Ok(Tcm2Event::Output(w)) = parse_line(line) else {
            panic!()
        };
        w
    }

    #[test]
    fn words_become_samples() {
        let s = to_message(&word(b"$C328.3P28.4R-12.4X55.11Y12.33Z-18.43T22.3E001*29")).unwrap();
        assert!((s.pitch_rad - 28.4f64.to_radians()).abs() < 1e-12);
        assert!((s.roll_rad + 12.4f64.to_radians()).abs() < 1e-12);
        assert_eq!(
            (s.error_code, s.valid),
            (1, 1),
            "E001 (distortion) leaves tilt usable"
        );
        let out = to_message(&word(b"$C93.3P-4.2R12.8E002*31")).unwrap();
        assert_eq!((out.error_code, out.valid), (2, 0));
        assert!(to_message(&word(b"$C328.3T22.3*2E")).is_none());
    }
}
