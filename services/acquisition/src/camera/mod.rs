//! The camera process (`acq-camera`): frames into `sensors/image`, zero-copy on the way out (each
//! frame is copied once, from its source's memory straight into a loaned `CameraFrame` sample,
//! never through the stack or the heap). The source is `[camera] source` in acquisition.toml:
//!
//! * [`sim`]: the simulator's frame grabber topic `sim/camera`;
//! * [`capture`]: a V4L2 capture node (the robot's frame grabber, or the simulator's frames through
//!   a loopback node): mmap streaming, 640x480 GREY or YUYV reduced to luma, the driver's
//!   CLOCK_MONOTONIC buffer timestamp as the acquisition time, sequence gaps counted as dropped
//!   frames, and a failing or vanished device reopened with backoff while the heartbeat goes on.
//!
//! [`format`] is the pure part (what is accepted, the luma copy, gaps, times); [`v4l2`] and
//! [`sys`] the thin ioctl shell (why no V4L2 crate: see [`v4l2`]).

pub mod capture;
pub mod format;
pub mod sim;
pub mod sys;
pub mod v4l2;

use shm_types::{CameraFrame, FRAME_HEIGHT, FRAME_WIDTH};
use stair_runtime::Runtime;

use crate::config::{CameraParams, CameraSource};
pub use format::FrameRejection;

/// Check a grabbed frame before it is published.
pub fn check(frame: &CameraFrame) -> Result<(), FrameRejection> {
    if frame.width as usize != FRAME_WIDTH || frame.height as usize != FRAME_HEIGHT {
        return Err(FrameRejection::Size(frame.width, frame.height));
    }
    Ok(())
}

/// Run the configured source until a termination signal; `rate_hz` is the camera's frame rate
/// (robot.toml), `device` overrides the configured V4L2 node.
pub fn run(rt: &Runtime, params: &CameraParams, rate_hz: f64, device: Option<&str>) -> anyhow::Result<()> {
    match params.source {
        CameraSource::Sim => sim::run(rt, params.frame_deadline()),
        CameraSource::V4l2 => {
            let settings = capture::Settings::from_params(params, rate_hz, device);
            capture::run(rt, &settings)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::Message;

    #[test]
    fn only_full_frames_pass() {
        let mut f = CameraFrame::zeroed();
        assert_eq!(check(&f), Err(FrameRejection::Size(0, 0)));
        f.width = 640;
        f.height = 480;
        assert_eq!(check(&f), Ok(()));
    }
}
