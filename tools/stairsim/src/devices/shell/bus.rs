//! The CAN devices on the simulated bus: frames over iceoryx2 (`shm_types::topics::CAN_BUS`).
//!
//! Every node of the bus publishes on the topic and reads it; a node skips the frames it sent
//! itself (a CAN controller does not receive its own frames), recognised by the header's source,
//! so each process on the bus must run under its own name.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use shm_types::{SourceId, topics};
use stair_runtime::{Flow, Runtime, Stamp, Wake, clock};

use crate::devices::{CanDevices, CanInputs, from_bus, to_bus};

/// Run `devices` on the bus of `rt`'s namespace until `stop` is set or a termination signal
/// arrives. `inputs` is asked for the sensor values on every tick (`tick`: the granularity of the
/// devices' own schedules; 1 ms keeps a 200 Hz gyro on time).
pub fn run_can_devices(
    rt: &Runtime,
    devices: &Mutex<CanDevices>,
    mut inputs: impl FnMut(&CanDevices) -> CanInputs,
    tick: Duration,
    stop: &AtomicBool,
) -> anyhow::Result<()> {
    let rx = rt.subscriber(&topics::CAN_BUS, None)?;
    let tx = rt.publisher(&topics::CAN_BUS)?;
    let own = SourceId::of(rt.name());
    let mut out = Vec::new();
    rt.run(&[&rx], &[tick], |wake| {
        let now = clock::monotonic_ns();
        let mut d = devices.lock().unwrap_or_else(|e| e.into_inner());
        match wake {
            Wake::Data(_) => {
                while let Some(s) = rx.receive()? {
                    if s.header().source != own {
                        d.on_frame(&from_bus(&s), now, &mut out);
                    }
                }
            }
            Wake::Timer(_) => {
                if stop.load(Ordering::Relaxed) {
                    return Ok(Flow::Stop);
                }
                let i = inputs(&d);
                d.tick(now, &i, &mut out);
            }
            Wake::Deadline(_) => {}
        }
        drop(d);
        for f in out.drain(..) {
            tx.send(Stamp::sensor(now), &to_bus(&f))?;
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}
