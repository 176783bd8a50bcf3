//! Gyro board frames into `shm_types::GyroSample` (rad/s), with lost frames counted from the
//! board's sequence counter.
//!
//! The sequence counter also guards against frames on the board's id that are not the board's:
//! another node (or a random flood, `cangen -g 0`) that sends eight bytes on the COB-ID with the
//! reserved bits clear decodes as rates. A frame further ahead of the previous one than the
//! largest plausible gap is held, not published, until the next frame follows it by one: a
//! board that really lost frames (or restarted) is followed again one sample later, a stray frame
//! is never published (unless its counter happens to fall within the gap, a chance of
//! `max_gap / 256`). A confirmed jump counts as `gyro_seq_jump`, not as lost frames: a restarted
//! board and a long outage look alike.

use stair_protocols::can::{CanError, CanFrame, GyroFrameFormat, GyroSample as BoardSample};

/// Why a frame on the board's id gave no sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum GyroReject {
    #[error("{0}")]
    Frame(#[from] CanError),
    /// The counter jumped past the plausible gap: held until the next frame confirms it.
    #[error("sequence counter jumped by {0}")]
    SequenceJump(u8),
}

impl GyroReject {
    /// The telemetry counter of the reason.
    pub fn counter(&self) -> &'static str {
        match self {
            GyroReject::Frame(_) => "gyro_bad_frame",
            GyroReject::SequenceJump(_) => "gyro_seq_jump",
        }
    }
}

/// Decodes the board's frames; remembers the previous sample to count gaps.
#[derive(Debug, Clone)]
pub struct GyroDecoder {
    format: GyroFrameFormat,
    last: Option<BoardSample>,
    /// A frame whose counter jumped, waiting for its successor to confirm it.
    held: Option<BoardSample>,
    /// Frames missing between received ones may be at most this many (255: no check).
    max_gap: u8,
    /// Frames missing between received ones (from the sequence counter).
    pub lost: u64,
}

impl GyroDecoder {
    /// For the board at `node_id` with words of `resolution_deg_s` (robot.toml `sensors.gyro`).
    pub fn new(node_id: u8, resolution_deg_s: f64) -> Result<Self, CanError> {
        Ok(Self {
            format: GyroFrameFormat::new(node_id, resolution_deg_s)?,
            last: None,
            held: None,
            max_gap: u8::MAX,
            lost: 0,
        })
    }

    /// Hold frames that skip more than `max_gap` samples (acquisition.toml `[can] gyro_max_gap`)
    /// until the next one confirms them.
    pub fn with_max_gap(mut self, max_gap: u8) -> Self {
        self.max_gap = max_gap;
        self
    }

    /// `None` for frames that are not the board's; the sample, or why the frame was refused.
    ///
    /// An axis the board marks invalid makes the sample a [`shm_types::GyroSample::BOARD_FAULT`]
    /// with that axis at 0: readers must not use the rates then (the flag, not the number, says
    /// so). Saturated axes carry the clamped rate and their flag.
    pub fn decode(&mut self, frame: &CanFrame) -> Option<Result<shm_types::GyroSample, GyroReject>> {
        if frame.id != self.format.cob_id() {
            return None;
        }
        let board = match self.format.decode(frame) {
            Ok(s) => s,
            Err(e) => return Some(Err(e.into())),
        };
        let confirmed = self.held.take().is_some_and(|h| board.lost_since(&h) == 0);
        if let Some(prev) = self.last
            && !confirmed
        {
            let gap = board.lost_since(&prev);
            if self.max_gap != u8::MAX && gap > self.max_gap {
                self.held = Some(board);
                return Some(Err(GyroReject::SequenceJump(gap)));
            }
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

    #[test]
    fn a_stray_frame_on_the_board_id_is_held_and_a_real_jump_confirmed() {
        let f = GyroFrameFormat::new(16, 0.00625).unwrap();
        let mut d = GyroDecoder::new(16, 0.00625).unwrap().with_max_gap(10);
        let frame = |seq| f.encode(&f.sample_from_rates(seq, [0.0; 3]));
        for seq in 0..3 {
            d.decode(&frame(seq)).unwrap().unwrap();
        }
        // A stray frame far ahead: held, the board's next frame goes on as if it never was.
        assert_eq!(d.decode(&frame(200)), Some(Err(GyroReject::SequenceJump(197))));
        d.decode(&frame(3)).unwrap().unwrap();
        assert_eq!(d.lost, 0);
        // A gap within the bound: published, counted.
        d.decode(&frame(9)).unwrap().unwrap();
        assert_eq!(d.lost, 5);
        // A real jump (the board restarted at 0): one frame held, its successor confirms it.
        assert!(matches!(
            d.decode(&frame(100)),
            Some(Err(GyroReject::SequenceJump(_)))
        ));
        d.decode(&frame(101)).unwrap().unwrap();
        d.decode(&frame(102)).unwrap().unwrap();
        assert_eq!(d.lost, 5);
        assert_eq!(GyroReject::SequenceJump(1).counter(), "gyro_seq_jump");
    }
}
