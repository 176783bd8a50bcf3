//! The pure part of V4L2 capture: which negotiated formats are accepted, the one copy of a frame's
//! luma into the published sample, sequence gaps, the buffer timestamp, and the reopen backoff.
//! No I/O here; the ioctls are in [`super::v4l2`].

use std::time::Duration;

use shm_types::{FRAME_HEIGHT, FRAME_WIDTH};

/// A V4L2 pixel format code from its four characters (`v4l2_fourcc`).
pub const fn fourcc(code: &[u8; 4]) -> u32 {
    (code[0] as u32) | ((code[1] as u32) << 8) | ((code[2] as u32) << 16) | ((code[3] as u32) << 24)
}

/// 8-bit greyscale, one byte a pixel: what the robot's camera and the simulator deliver.
pub const GREY: u32 = fourcc(b"GREY");
/// Packed 4:2:2 `Y0 U Y1 V`: what most webcams (and vivid) stream; the luma is every other byte.
pub const YUYV: u32 = fourcc(b"YUYV");

/// A pixel format code as its four characters, for logs and the probe ("GREY", "YUYV").
pub fn fourcc_name(code: u32) -> String {
    code.to_le_bytes()
        .iter()
        .map(|&b| {
            if b.is_ascii_graphic() || b == b' ' {
                b as char
            } else {
                '?'
            }
        })
        .collect()
}

/// The part of `v4l2_pix_format` the capture needs, as the driver returned it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixFormat {
    pub width: u32,
    pub height: u32,
    pub pixelformat: u32,
    /// Bytes from one row to the next (0: the driver left it to us, i.e. packed rows).
    pub bytesperline: u32,
    pub sizeimage: u32,
}

/// How the bytes of an accepted format become the published 8-bit luma.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Packing {
    /// One byte a pixel, copied as is.
    Grey,
    /// Two bytes a pixel; the luma is the first of each pair.
    Yuyv,
}

/// An accepted format: packing and row stride in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub packing: Packing,
    pub stride: usize,
}

impl Layout {
    /// Bytes a complete frame occupies in the driver's buffer (the last row need not be padded).
    pub fn frame_bytes(&self) -> usize {
        let row = FRAME_WIDTH * self.bytes_per_pixel();
        self.stride * (FRAME_HEIGHT - 1) + row
    }

    fn bytes_per_pixel(&self) -> usize {
        match self.packing {
            Packing::Grey => 1,
            Packing::Yuyv => 2,
        }
    }
}

/// Why a format the driver chose is refused (counted, never published).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FormatRejection {
    #[error("the driver gives {0}x{1}, not {FRAME_WIDTH}x{FRAME_HEIGHT}")]
    Size(u32, u32),
    #[error("the driver gives pixel format {}, neither GREY nor YUYV", fourcc_name(*.0))]
    PixelFormat(u32),
    #[error("row stride {0} is shorter than a row")]
    Stride(u32),
    #[error("image size {0} is shorter than a frame")]
    ImageSize(u32),
}

impl FormatRejection {
    /// The counter name the heartbeat carries.
    pub fn reason(&self) -> &'static str {
        match self {
            Self::Size(..) => "format_size",
            Self::PixelFormat(_) => "format_pixel",
            Self::Stride(_) | Self::ImageSize(_) => "format_layout",
        }
    }
}

/// Accept the driver's format if its frames can become a `CameraFrame`: 640x480, GREY or YUYV, rows
/// at least as long as the width. Anything a driver forces instead is refused, not rescaled.
pub fn accept(f: &PixFormat) -> Result<Layout, FormatRejection> {
    if f.width as usize != FRAME_WIDTH || f.height as usize != FRAME_HEIGHT {
        return Err(FormatRejection::Size(f.width, f.height));
    }
    let packing = match f.pixelformat {
        GREY => Packing::Grey,
        YUYV => Packing::Yuyv,
        other => return Err(FormatRejection::PixelFormat(other)),
    };
    let row = FRAME_WIDTH * if packing == Packing::Grey { 1 } else { 2 };
    let stride = if f.bytesperline == 0 {
        row
    } else {
        f.bytesperline as usize
    };
    if stride < row {
        return Err(FormatRejection::Stride(f.bytesperline));
    }
    let layout = Layout { packing, stride };
    if f.sizeimage != 0 && (f.sizeimage as usize) < layout.frame_bytes() {
        return Err(FormatRejection::ImageSize(f.sizeimage));
    }
    Ok(layout)
}

/// Why a dequeued buffer was not published.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameRejection {
    #[error("buffer holds {0} bytes, a frame needs {1}")]
    Short(usize, usize),
    #[error("the driver flagged the buffer as corrupted")]
    Corrupted,
    #[error("frame is {0}x{1}, not {FRAME_WIDTH}x{FRAME_HEIGHT}")]
    Size(u32, u32),
}

impl FrameRejection {
    /// The counter name the heartbeat carries.
    pub fn reason(&self) -> &'static str {
        match self {
            Self::Short(..) => "frame_short",
            Self::Corrupted => "frame_error",
            Self::Size(..) => "frame_size",
        }
    }
}

/// Copy a frame's luma from the driver's buffer `src` into `dst` (the published sample's pixels):
/// the one copy a frame gets. GREY rows are copied as they are, YUYV rows reduced to every other
/// byte; a row stride longer than the row is skipped.
pub fn copy_luma(layout: &Layout, src: &[u8], dst: &mut [u8]) -> Result<(), FrameRejection> {
    let need = layout.frame_bytes();
    if src.len() < need {
        return Err(FrameRejection::Short(src.len(), need));
    }
    debug_assert_eq!(dst.len(), FRAME_WIDTH * FRAME_HEIGHT);
    for (row, out) in dst.chunks_exact_mut(FRAME_WIDTH).take(FRAME_HEIGHT).enumerate() {
        let start = row * layout.stride;
        match layout.packing {
            Packing::Grey => out.copy_from_slice(&src[start..start + FRAME_WIDTH]),
            Packing::Yuyv => {
                let line = &src[start..start + 2 * FRAME_WIDTH];
                for (o, pair) in out.iter_mut().zip(line.chunks_exact(2)) {
                    *o = pair[0];
                }
            }
        }
    }
    Ok(())
}

/// Counts the frames a driver dropped from the gaps in its buffer sequence numbers.
#[derive(Debug, Clone, Copy, Default)]
pub struct SequenceGaps {
    last: Option<u32>,
}

impl SequenceGaps {
    /// Frames missing between the previous buffer and this one. The counter wraps at 2^32; a
    /// sequence that goes back or repeats (a driver restarted its count) starts over and counts
    /// nothing, rather than a bogus four billion.
    pub fn observe(&mut self, sequence: u32) -> u32 {
        let dropped = match self.last {
            Some(last) => {
                let step = sequence.wrapping_sub(last);
                if step == 0 || step > u32::MAX / 2 {
                    0
                } else {
                    step - 1
                }
            }
            None => 0,
        };
        self.last = Some(sequence);
        dropped
    }

    /// A new stream: the next sequence number is not compared with the old stream's.
    pub fn reset(&mut self) {
        self.last = None;
    }
}

/// `V4L2_BUF_FLAG_TIMESTAMP_MASK`: the buffer flags' bits that say which clock stamped it.
pub const BUF_FLAG_TIMESTAMP_MASK: u32 = 0xe000;
/// `V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC`: the timestamp is CLOCK_MONOTONIC, the project's clock.
pub const BUF_FLAG_TIMESTAMP_MONOTONIC: u32 = 0x2000;
/// `V4L2_BUF_FLAG_ERROR`: the driver says the data may be corrupted.
pub const BUF_FLAG_ERROR: u32 = 0x40;

/// Which clock a published frame's acquisition time came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeSource {
    /// The driver's CLOCK_MONOTONIC buffer timestamp (when the frame was captured).
    Driver,
    /// The time the buffer was dequeued: the driver's timestamp is on another clock or missing.
    Dequeue,
    /// The driver's CLOCK_MONOTONIC timestamp was later than the dequeue (vivid stamps a frame with
    /// the scheduled end of its frame period, a period ahead of delivering it): a frame cannot have
    /// been taken after it arrived, so it is stamped at the dequeue.
    DriverAhead,
}

/// A frame's acquisition time on CLOCK_MONOTONIC, ns: the driver's buffer timestamp when its flags
/// say it is monotonic and it is set, else `dequeued_ns` (later than the exposure by the driver's
/// latency, so the caller counts it); never later than `dequeued_ns`.
pub fn acquired_ns(flags: u32, tv_sec: i64, tv_usec: i64, dequeued_ns: u64) -> (u64, TimeSource) {
    let monotonic = flags & BUF_FLAG_TIMESTAMP_MASK == BUF_FLAG_TIMESTAMP_MONOTONIC;
    let valid = tv_sec > 0 && (0..1_000_000).contains(&tv_usec) || tv_sec == 0 && tv_usec > 0;
    if monotonic && valid {
        let ns = (tv_sec as u64)
            .saturating_mul(1_000_000_000)
            .saturating_add(tv_usec as u64 * 1_000);
        if ns > dequeued_ns {
            (dequeued_ns, TimeSource::DriverAhead)
        } else {
            (ns, TimeSource::Driver)
        }
    } else {
        (dequeued_ns, TimeSource::Dequeue)
    }
}

/// Exponential backoff between attempts to open a device that failed or vanished.
#[derive(Debug, Clone, Copy)]
pub struct Backoff {
    initial: Duration,
    max: Duration,
    next: Duration,
}

impl Backoff {
    pub fn new(initial: Duration, max: Duration) -> Self {
        Self {
            initial,
            max: max.max(initial),
            next: initial,
        }
    }

    /// The wait before the next attempt; each failure doubles it up to the maximum.
    pub fn fail(&mut self) -> Duration {
        let wait = self.next;
        self.next = (self.next * 2).min(self.max);
        wait
    }

    /// The device works again: the next failure waits the initial time.
    pub fn reset(&mut self) {
        self.next = self.initial;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt(width: u32, height: u32, pixelformat: u32, bytesperline: u32) -> PixFormat {
        PixFormat {
            width,
            height,
            pixelformat,
            bytesperline,
            sizeimage: 0,
        }
    }

    #[test]
    fn fourcc_matches_the_kernel() {
        assert_eq!(GREY, 0x5945_5247);
        assert_eq!(YUYV, 0x5659_5559);
        assert_eq!(fourcc_name(YUYV), "YUYV");
        assert_eq!(fourcc_name(0x0000_0001), "????");
    }

    #[test]
    fn formats_accepted_and_refused() {
        assert_eq!(
            accept(&fmt(640, 480, GREY, 640)),
            Ok(Layout {
                packing: Packing::Grey,
                stride: 640
            })
        );
        assert_eq!(
            accept(&fmt(640, 480, GREY, 0)),
            Ok(Layout {
                packing: Packing::Grey,
                stride: 640
            })
        );
        assert_eq!(
            accept(&fmt(640, 480, YUYV, 1280)),
            Ok(Layout {
                packing: Packing::Yuyv,
                stride: 1280
            })
        );
        assert_eq!(
            accept(&fmt(640, 480, GREY, 704)),
            Ok(Layout {
                packing: Packing::Grey,
                stride: 704
            })
        );
        assert_eq!(
            accept(&fmt(320, 240, GREY, 320)),
            Err(FormatRejection::Size(320, 240))
        );
        assert_eq!(
            accept(&fmt(640, 360, YUYV, 1280)),
            Err(FormatRejection::Size(640, 360))
        );
        let mjpg = fourcc(b"MJPG");
        assert_eq!(
            accept(&fmt(640, 480, mjpg, 0)),
            Err(FormatRejection::PixelFormat(mjpg))
        );
        assert_eq!(
            accept(&fmt(640, 480, YUYV, 640)),
            Err(FormatRejection::Stride(640))
        );
        let short = PixFormat {
            sizeimage: 1000,
            ..fmt(640, 480, GREY, 640)
        };
        assert_eq!(accept(&short), Err(FormatRejection::ImageSize(1000)));
        assert_eq!(FormatRejection::Size(1, 1).reason(), "format_size");
    }

    #[test]
    fn grey_is_copied_as_is_and_padding_skipped() {
        let layout = accept(&fmt(640, 480, GREY, 648)).unwrap();
        let src: Vec<u8> = (0..layout.frame_bytes())
            .map(|i| ((i % 648) % 251) as u8)
            .collect();
        let mut dst = vec![0u8; FRAME_WIDTH * FRAME_HEIGHT];
        copy_luma(&layout, &src, &mut dst).unwrap();
        for row in [0, 1, 479] {
            for col in [0, 1, 639] {
                assert_eq!(dst[row * 640 + col], (col % 251) as u8);
            }
        }
    }

    #[test]
    fn yuyv_reduced_to_luma() {
        let layout = accept(&fmt(640, 480, YUYV, 1280)).unwrap();
        // Y = (x + y) mod 256, chroma 0x80 everywhere.
        let mut src = vec![0x80u8; 1280 * 480];
        for y in 0..480 {
            for x in 0..640 {
                src[y * 1280 + 2 * x] = ((x + y) % 256) as u8;
            }
        }
        let mut dst = vec![0u8; FRAME_WIDTH * FRAME_HEIGHT];
        copy_luma(&layout, &src, &mut dst).unwrap();
        for (i, &p) in dst.iter().enumerate() {
            assert_eq!(p, ((i % 640 + i / 640) % 256) as u8, "pixel {i}");
        }
    }

    #[test]
    fn a_short_buffer_is_refused() {
        let layout = accept(&fmt(640, 480, GREY, 640)).unwrap();
        let mut dst = vec![0u8; FRAME_WIDTH * FRAME_HEIGHT];
        assert_eq!(
            copy_luma(&layout, &[0; 1000], &mut dst),
            Err(FrameRejection::Short(1000, 307_200))
        );
    }

    #[test]
    fn gaps_counted_across_wrap_and_restart() {
        let mut g = SequenceGaps::default();
        assert_eq!(g.observe(10), 0);
        assert_eq!(g.observe(11), 0);
        assert_eq!(g.observe(14), 2);
        assert_eq!(g.observe(14), 0);
        assert_eq!(g.observe(3), 0, "a restarted count is not four billion drops");
        assert_eq!(g.observe(4), 0);
        let mut w = SequenceGaps::default();
        w.observe(u32::MAX - 1);
        assert_eq!(w.observe(1), 2, "MAX and 0 were dropped");
        w.reset();
        assert_eq!(w.observe(100), 0);
    }

    #[test]
    fn monotonic_driver_timestamps_used_else_dequeue_time() {
        let mono = BUF_FLAG_TIMESTAMP_MONOTONIC;
        let later = 20_000_000_000;
        assert_eq!(
            acquired_ns(mono, 12, 345_678, later),
            (12_345_678_000, TimeSource::Driver)
        );
        assert_eq!(
            acquired_ns(mono | BUF_FLAG_ERROR, 1, 0, later),
            (1_000_000_000, TimeSource::Driver)
        );
        // Stamped after it was dequeued: at the dequeue.
        assert_eq!(
            acquired_ns(mono, 12, 0, 11_000_000_000),
            (11_000_000_000, TimeSource::DriverAhead)
        );
        // Unknown clock, copied from the writer (0x4000), zero or garbage: the dequeue time.
        assert_eq!(acquired_ns(0, 12, 0, 99), (99, TimeSource::Dequeue));
        assert_eq!(acquired_ns(0x4000, 12, 0, 99), (99, TimeSource::Dequeue));
        assert_eq!(acquired_ns(mono, 0, 0, 99), (99, TimeSource::Dequeue));
        assert_eq!(acquired_ns(mono, -5, 0, 99), (99, TimeSource::Dequeue));
        assert_eq!(acquired_ns(mono, 5, 1_000_000, 99), (99, TimeSource::Dequeue));
    }

    #[test]
    fn backoff_doubles_to_the_cap_and_resets() {
        let ms = Duration::from_millis;
        let mut b = Backoff::new(ms(100), ms(350));
        assert_eq!(
            [b.fail(), b.fail(), b.fail(), b.fail()],
            [ms(100), ms(200), ms(350), ms(350)]
        );
        b.reset();
        assert_eq!(b.fail(), ms(100));
    }
}
