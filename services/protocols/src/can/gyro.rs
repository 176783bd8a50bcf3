//! The gyro board's rate frame (three Systron-Donner QRS11 on a custom CAN board).
//!
//! The board is custom, so this crate defines its frame; the simulator and the acquisition driver
//! both use this one definition. Choice, in CANopen terms: the board transmits it as its TPDO1, on
//! COB-ID `0x180 + can_node_id` (config/robot.toml `sensors.gyro.can_node_id`, 16 -> 0x190), once
//! per sample at `sensors.gyro.rate_hz`, 8 data bytes:
//!
//! | bytes | field                                                                  |
//! |-------|------------------------------------------------------------------------|
//! | 0-1   | rate x, i16 LE, counts of `resolution_deg_s` (body frame B, x forward) |
//! | 2-3   | rate y, i16 LE                                                         |
//! | 4-5   | rate z, i16 LE                                                         |
//! | 6     | sequence counter, u8, +1 per sample, wrapping                          |
//! | 7     | status: bit 0-2 axis x/y/z valid, bit 3-5 axis x/y/z saturated, 6-7 reserved (0) |
//!
//! Rates are right-handed about the body axes, counterclockwise positive, deg/s before scaling.
//! "Saturated" means the true rate is at or beyond the transmitted value (the board clamps to
//! +-32767 counts); "valid" false means the axis reading must not be used at all.

use super::{CanError, CanFrame, check_node};

/// The frame layout bound to one board: node id and count size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroFrameFormat {
    node_id: u8,
    resolution_deg_s: f64,
}

/// One decoded gyro sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct GyroSample {
    pub sequence: u8,
    /// Raw counts per axis (x, y, z).
    pub counts: [i16; 3],
    pub valid: [bool; 3],
    pub saturated: [bool; 3],
}

const RESERVED_BITS: u8 = 0xC0;

impl GyroFrameFormat {
    /// `node_id` 1..=127, `resolution_deg_s` finite and positive (robot.toml: 16, 0.00625).
    pub fn new(node_id: u8, resolution_deg_s: f64) -> Result<Self, CanError> {
        check_node(node_id)?;
        if !(resolution_deg_s.is_finite() && resolution_deg_s > 0.0) {
            return Err(CanError::BadResolution);
        }
        Ok(GyroFrameFormat {
            node_id,
            resolution_deg_s,
        })
    }

    /// The frame's COB-ID (TPDO1 of the board).
    pub fn cob_id(&self) -> u16 {
        0x180 + u16::from(self.node_id)
    }

    pub fn resolution_deg_s(&self) -> f64 {
        self.resolution_deg_s
    }

    /// Encodes a sample as the board would.
    pub fn encode(&self, sample: &GyroSample) -> CanFrame {
        let mut data = [0u8; 8];
        for (axis, c) in sample.counts.iter().enumerate() {
            data[2 * axis..2 * axis + 2].copy_from_slice(&c.to_le_bytes());
        }
        data[6] = sample.sequence;
        data[7] = (0..3)
            .map(|a| (u8::from(sample.valid[a]) << a) | (u8::from(sample.saturated[a]) << (a + 3)))
            .fold(0, |acc, b| acc | b);
        CanFrame {
            id: self.cob_id(),
            len: 8,
            data,
        }
    }

    /// Builds the sample a board measuring `rates_deg_s` would send: rounded to counts, clamped to
    /// +-32767 with the saturated bit set, non-finite rates marked invalid. For the simulator.
    pub fn sample_from_rates(&self, sequence: u8, rates_deg_s: [f64; 3]) -> GyroSample {
        let mut sample = GyroSample {
            sequence,
            counts: [0; 3],
            valid: [false; 3],
            saturated: [false; 3],
        };
        for (axis, &rate) in rates_deg_s.iter().enumerate() {
            if !rate.is_finite() {
                continue;
            }
            let counts = (rate / self.resolution_deg_s).round();
            let limit = f64::from(i16::MAX);
            sample.valid[axis] = true;
            sample.saturated[axis] = counts.abs() >= limit;
            sample.counts[axis] = counts.clamp(-limit, limit) as i16;
        }
        sample
    }

    /// Decodes a frame from this board; any other id, a length other than 8 or reserved status
    /// bits set is rejected (a different firmware's frame must not be read as rates).
    pub fn decode(&self, frame: &CanFrame) -> Result<GyroSample, CanError> {
        let d = frame.expect::<8>(self.cob_id(), "8")?;
        let status = d[7];
        if status & RESERVED_BITS != 0 {
            return Err(CanError::ReservedBits(status & RESERVED_BITS));
        }
        let bit = |b: u8| status & (1 << b) != 0;
        Ok(GyroSample {
            sequence: d[6],
            counts: [0, 1, 2].map(|a| i16::from_le_bytes([d[2 * a], d[2 * a + 1]])),
            valid: [bit(0), bit(1), bit(2)],
            saturated: [bit(3), bit(4), bit(5)],
        })
    }

    /// Rate of each axis in deg/s, `None` where the board marked it invalid.
    pub fn rates_deg_s(&self, sample: &GyroSample) -> [Option<f64>; 3] {
        [0, 1, 2].map(|a| sample.valid[a].then(|| f64::from(sample.counts[a]) * self.resolution_deg_s))
    }

    /// Rate of each axis in rad/s (what the estimator uses), `None` where invalid.
    pub fn rates_rad_s(&self, sample: &GyroSample) -> [Option<f64>; 3] {
        self.rates_deg_s(sample).map(|r| r.map(f64::to_radians))
    }
}

impl GyroSample {
    /// Samples lost between `previous` and this one, from the wrapping sequence counter (0 when
    /// consecutive; a repeated counter reads as 255 lost, which the driver treats as a restart).
    pub fn lost_since(&self, previous: &GyroSample) -> u8 {
        self.sequence.wrapping_sub(previous.sequence).wrapping_sub(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn format() -> GyroFrameFormat {
        GyroFrameFormat::new(16, 0.00625).unwrap()
    }

    #[test]
    fn layout_is_as_documented() {
        let f = format();
        let s = GyroSample {
            sequence: 7,
            counts: [1, -2, 0x1234],
            valid: [true, true, false],
            saturated: [false, true, false],
        };
        let frame = f.encode(&s);
        assert_eq!(frame.id, 0x190);
        assert_eq!(
            frame.payload().unwrap(),
            &[0x01, 0x00, 0xFE, 0xFF, 0x34, 0x12, 7, 0b0001_0011]
        );
        assert_eq!(f.decode(&frame), Ok(s));
        let rates = f.rates_deg_s(&s);
        assert_eq!(rates[0], Some(0.00625));
        assert_eq!(rates[1], Some(-0.0125));
        assert_eq!(rates[2], None);
    }

    #[test]
    fn rates_saturate_and_round() {
        let f = format();
        let s = f.sample_from_rates(0, [250.0, -0.003, f64::NAN]);
        assert_eq!(s.counts, [32767, 0, 0]);
        assert_eq!(s.saturated, [true, false, false]);
        assert_eq!(s.valid, [true, true, false]);
        let s = f.sample_from_rates(0, [-204.8, 100.0, 0.0]);
        assert_eq!(s.counts[0], -32767);
        assert!(s.saturated[0]);
        assert_eq!(s.counts[1], 16000);
    }

    #[test]
    fn rejects_foreign_frames() {
        let f = format();
        let good = f.encode(&f.sample_from_rates(1, [0.0; 3]));
        let mut other_node = good;
        other_node.id = 0x191;
        assert_eq!(
            f.decode(&other_node),
            Err(CanError::WrongId {
                expected: 0x190,
                got: 0x191
            })
        );
        let mut short = good;
        short.len = 6;
        assert!(matches!(
            f.decode(&short),
            Err(CanError::WrongLength { got: 6, .. })
        ));
        let mut reserved = good;
        reserved.data[7] |= 0x80;
        assert_eq!(f.decode(&reserved), Err(CanError::ReservedBits(0x80)));
        assert_eq!(GyroFrameFormat::new(0, 0.1), Err(CanError::BadNodeId(0)));
        assert_eq!(GyroFrameFormat::new(16, 0.0), Err(CanError::BadResolution));
    }

    #[test]
    fn sequence_gaps() {
        let a = GyroSample {
            sequence: 254,
            counts: [0; 3],
            valid: [true; 3],
            saturated: [false; 3],
        };
        let b = GyroSample { sequence: 1, ..a };
        assert_eq!(b.lost_since(&a), 2);
        assert_eq!(GyroSample { sequence: 255, ..a }.lost_since(&a), 0);
    }
}
