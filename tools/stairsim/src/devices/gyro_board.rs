//! The gyro board on the CAN bus: three rate words as its TPDO1 at the gyro rate
//! (frame layout: `stair_protocols::can::GyroFrameFormat`), with its fault hooks.

use stair_protocols::can::{CanError, CanFrame, GyroFrameFormat};

/// Faults of the board, set by the simulator's fault injection (or a test).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GyroFaults {
    /// The board sends nothing (power lost, transceiver dead).
    pub silent: bool,
    /// Per axis: repeat the word it had when the fault began, whatever the rate.
    pub stuck: [bool; 3],
    /// Per axis: a bias step added to the measured rate, deg/s.
    pub bias_step_deg_s: [f64; 3],
}

/// The emulated board.
#[derive(Debug, Clone)]
pub struct GyroBoard {
    format: GyroFrameFormat,
    period_ns: u64,
    next_ns: u64,
    sequence: u8,
    last_counts: [i16; 3],
    held: [Option<i16>; 3],
    pub faults: GyroFaults,
    /// Frames sent.
    pub frames: u64,
}

impl GyroBoard {
    /// A board at `node_id` with words of `resolution_deg_s` (robot.toml `sensors.gyro`), sending at
    /// `rate_hz` from `start_ns` on.
    pub fn new(node_id: u8, resolution_deg_s: f64, rate_hz: f64, start_ns: u64) -> Result<Self, CanError> {
        Ok(Self {
            format: GyroFrameFormat::new(node_id, resolution_deg_s)?,
            period_ns: (1e9 / rate_hz.max(1.0)) as u64,
            next_ns: start_ns,
            sequence: 0,
            last_counts: [0; 3],
            held: [None; 3],
            faults: GyroFaults::default(),
            frames: 0,
        })
    }

    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The frame due at `now_ns`, if one is, measuring `rates_deg_s` (body x, y, z).
    pub fn tick(&mut self, now_ns: u64, rates_deg_s: [f64; 3]) -> Option<CanFrame> {
        if now_ns < self.next_ns {
            return None;
        }
        // Keep the board's own clock: a late tick sends one frame, not a burst.
        self.next_ns = (self.next_ns + self.period_ns).max(now_ns + self.period_ns / 2);
        self.sample(rates_deg_s)
    }

    /// One sample now, off the board's own schedule: the realtime simulator clocks the board from
    /// the physics' gyro samples (each already the mean rate over its interval), so each physics
    /// sample becomes exactly one frame, none repeated or skipped by two clocks beating.
    pub fn sample(&mut self, rates_deg_s: [f64; 3]) -> Option<CanFrame> {
        for axis in 0..3 {
            if !self.faults.stuck[axis] {
                self.held[axis] = None;
            } else if self.held[axis].is_none() {
                self.held[axis] = Some(self.last_counts[axis]);
            }
        }
        let biased = [0, 1, 2].map(|a| rates_deg_s[a] + self.faults.bias_step_deg_s[a]);
        let mut sample = self.format.sample_from_rates(self.sequence, biased);
        for axis in 0..3 {
            if let Some(c) = self.held[axis] {
                sample.counts[axis] = c;
            }
        }
        self.last_counts = sample.counts;
        self.sequence = self.sequence.wrapping_add(1);
        if self.faults.silent {
            return None;
        }
        self.frames += 1;
        Some(self.format.encode(&sample))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn board() -> GyroBoard {
        GyroBoard::new(16, 0.00625, 200.0, 0).unwrap()
    }

    #[test]
    fn sends_at_its_rate_with_a_running_sequence() {
        let mut b = board();
        let f = GyroFrameFormat::new(16, 0.00625).unwrap();
        let mut got = Vec::new();
        for ms in 0..100 {
            if let Some(frame) = b.tick(ms * MS, [1.0, -2.0, 0.5]) {
                got.push(f.decode(&frame).unwrap());
            }
        }
        assert_eq!(got.len(), 20);
        assert!(got.windows(2).all(|w| w[1].lost_since(&w[0]) == 0));
        assert_eq!(f.rates_deg_s(&got[0]), [Some(1.0), Some(-2.0), Some(0.5)]);
    }

    #[test]
    fn stuck_axis_bias_step_and_silence() {
        let mut b = board();
        let f = GyroFrameFormat::new(16, 0.00625).unwrap();
        let rate = |b: &mut GyroBoard, t, r| b.tick(t, r).map(|fr| f.rates_deg_s(&f.decode(&fr).unwrap()));
        rate(&mut b, 0, [1.0, 1.0, 1.0]);
        b.faults.stuck[2] = true;
        b.faults.bias_step_deg_s[0] = 0.5;
        let r = rate(&mut b, 5 * MS, [2.0, 2.0, 2.0]).unwrap();
        assert_eq!(r, [Some(2.5), Some(2.0), Some(1.0)]);
        b.faults.silent = true;
        assert!(rate(&mut b, 10 * MS, [2.0; 3]).is_none());
        b.faults = GyroFaults::default();
        let fr = b.tick(15 * MS, [3.0; 3]).unwrap();
        let s = f.decode(&fr).unwrap();
        assert_eq!(
            s.sequence, 3,
            "the counter ran on while silent: the gap is visible"
        );
        assert_eq!(f.rates_deg_s(&s)[2], Some(3.0), "unstuck");
    }
}
