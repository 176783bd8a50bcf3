//! The camera process (`acq-camera`): frames from the simulator's frame grabber topic
//! (`sim/camera`) into `sensors/image`, zero-copy on the way out: each frame is copied once, from
//! the grabber's shared-memory sample straight into a loaned `CameraFrame` sample, never through
//! the stack or the heap.
//!
//! The acquisition time is the grabber's (the header's `acquired_ns`, the simulated exposure), as
//! a V4L2 buffer timestamp would be on the robot, so the loop latency counts the grab-to-publish
//! hop too. No V4L2 source yet: the camera of the paper is analog behind a frame grabber, and the
//! crates for V4L2 (`v4l`) need the system's videodev headers and were not brought in here.

use std::time::Duration;

use shm_types::{CameraFrame, FRAME_HEIGHT, FRAME_WIDTH, ProcessState, topics};
use stair_runtime::{Flow, Runtime, Stamp, Wake};
use tracing::warn;

/// Why a grabbed frame was not published.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameRejection {
    #[error("frame is {0}x{1}, not {FRAME_WIDTH}x{FRAME_HEIGHT}")]
    Size(u32, u32),
}

/// Check a grabbed frame before it is published.
pub fn check(frame: &CameraFrame) -> Result<(), FrameRejection> {
    if frame.width as usize != FRAME_WIDTH || frame.height as usize != FRAME_HEIGHT {
        return Err(FrameRejection::Size(frame.width, frame.height));
    }
    Ok(())
}

/// Run until a termination signal; `deadline`: longest gap between frames before the process
/// reports itself degraded.
pub fn run(rt: &Runtime, deadline: Duration) -> anyhow::Result<()> {
    let grabber = rt.subscriber(&topics::SIM_CAMERA, Some(deadline))?;
    let publisher = rt.publisher(&topics::CAMERA)?;
    rt.set_state(ProcessState::STARTING);
    rt.run(&[&grabber], &[], |wake| {
        match wake {
            Wake::Data(_) => {
                if let Some(frame) = grabber.receive_latest()? {
                    if let Err(e) = check(&frame) {
                        rt.telemetry().reject("frame_size");
                        warn!("{e}");
                        return Ok(Flow::Continue);
                    }
                    let mut out = publisher.loan()?;
                    out.width = frame.width;
                    out.height = frame.height;
                    out.frame_number = frame.frame_number;
                    out.exposure_us = frame.exposure_us;
                    out.pixels.copy_from_slice(&frame.pixels);
                    publisher.publish(out, Stamp::sensor(frame.header().acquired_ns))?;
                    rt.set_state(ProcessState::ACTIVE);
                }
            }
            Wake::Deadline(_) => rt.set_state(ProcessState::DEGRADED),
            Wake::Timer(_) => {}
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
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
