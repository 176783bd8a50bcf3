//! `source = "sim"`: frames from the simulator's frame grabber topic (`sim/camera`) into
//! `sensors/image`, copied once from the grabber's shared-memory sample straight into the loan.
//!
//! The acquisition time is the grabber's (the header's `acquired_ns`, the simulated exposure), as
//! the V4L2 buffer timestamp is on the robot, so the loop latency counts the grab-to-publish hop.

use std::time::Duration;

use shm_types::{ProcessState, topics};
use stair_runtime::{Flow, Runtime, Stamp, Wake};
use tracing::warn;

use super::check;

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
                        rt.telemetry().reject(e.reason());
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
