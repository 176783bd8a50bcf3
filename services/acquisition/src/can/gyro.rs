//! Gyro board frames into `shm_types::GyroSample` (rad/s), with lost frames counted from the
//! board's sequence counter.

use stair_protocols::can::{CanError, CanFrame, GyroFrameFormat, GyroSample as BoardSample};

/// Decodes the board's frames; remembers the previous sample to count gaps.
#[derive(Debug, Clone)]
pub struct GyroDecoder {
    format: GyroFrameFormat,
    last: Option<BoardSample>,
    /// Frames missing between received ones (from the sequence counter).
    pub lost: u64,
}

impl GyroDecoder {
    /// For the board at `node_id` with words of `resolution_deg_s` (robot.toml `sensors.gyro`).
    pub fn new(node_id: u8, resolution_deg_s: f64) -> Result<Self, CanError> {
        Ok(Self {
            format: GyroFrameFormat::new(node_id, resolution_deg_s)?,
            last: None,
            lost: 0,
        })
    }

    /// `None` for frames that are not the board's; the sample, or why the frame was refused.
    ///
    /// An axis the board marks invalid makes the sample a [`shm_types::GyroSample::BOARD_FAULT`]
    /// with that axis at 0: readers must not use the rates then (the flag, not the number, says
    /// so). Saturated axes carry the clamped rate and their flag.
    pub fn decode(&mut self, frame: &CanFrame) -> Option<Result<shm_types::GyroSample, CanError>> {
        if frame.id != self.format.cob_id() {
            return None;
        }
        let board = match self.format.decode(frame) {
            Ok(s) => s,
            Err(e) => return Some(Err(e)),
        };
        if let Some(prev) = self.last {
            let gap = board.lost_since(&prev);
            // A repeated counter reads as 255 lost: the board restarted, nothing was lost.
            if gap != u8::MAX {
                self.lost += u64::from(gap);
            }
        }
        self.last = Some(board);
        let rates = self.format.rates_rad_s(&board);
        let mut flags = 0;
        for (axis, bit) in [
            shm_types::GyroSample::SATURATED_X,
            shm_types::GyroSample::SATURATED_Y,
            shm_types::GyroSample::SATURATED_Z,
        ]
        .into_iter()
        .enumerate()
        {
            if board.saturated[axis] {
                flags |= bit;
            }
        }
        if rates.iter().any(Option::is_none) {
            flags |= shm_types::GyroSample::BOARD_FAULT;
        }
        Some(Ok(shm_types::GyroSample {
            rates_rad_s: rates.map(|r| r.unwrap_or(0.0)),
            board_seq: u32::from(board.sequence),
            flags,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_flags_and_gaps() {
        let f = GyroFrameFormat::new(16, 0.00625).unwrap();
        let mut d = GyroDecoder::new(16, 0.00625).unwrap();
        let frame = |seq, rates| f.encode(&f.sample_from_rates(seq, rates));
        let s = d.decode(&frame(0, [57.2957795, 0.0, -300.0])).unwrap().unwrap();
        assert!((s.rates_rad_s[0] - 1.0).abs() < 1e-4, "{s:?}");
        assert_eq!(s.flags, shm_types::GyroSample::SATURATED_Z);
        d.decode(&frame(3, [0.0; 3])).unwrap().unwrap();
        assert_eq!(d.lost, 2);
        let s = d.decode(&frame(4, [0.0, f64::NAN, 0.0])).unwrap().unwrap();
        assert_eq!(s.flags, shm_types::GyroSample::BOARD_FAULT);
        assert_eq!(s.rates_rad_s[1], 0.0);
        assert!(d.decode(&CanFrame::new(0x191, &[0; 8]).unwrap()).is_none());
        let mut bad = frame(5, [0.0; 3]);
        bad.len = 6;
        assert!(matches!(d.decode(&bad), Some(Err(_))));
    }
}
