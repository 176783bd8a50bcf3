//! The CAN devices on a kernel CAN interface (`stairsim --can vcan0`): every frame between the
//! master and the simulated gyro board and drives goes through the kernel's CAN stack, as on the
//! robot, and can-utils (`candump`, `cansend`, `cangen`) sit on the same bus.
//!
//! The socket keeps the kernel's defaults that make a bus of it: `CAN_RAW_LOOPBACK` on, so the
//! master's socket on this machine receives the devices' frames, and `CAN_RAW_RECV_OWN_MSGS` off,
//! so the devices never read their own. Its receive filter passes only what the devices consume
//! (NMT, the drives' RPDO1 and SDO requests, heartbeats for the drives' consumer heartbeat), so a
//! flood of foreign frames costs the simulated hardware nothing, as it costs a real board's CAN
//! controller nothing. A downed interface drops frames until it is up again; a vanished one is
//! reopened by name.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use socketcan::{CanSocket, EmbeddedFrame, Frame, Socket, SocketOptions, StandardId};
use stair_config::robot::RobotModel;
use stair_protocols::can::kernel_error::{CAN_EFF_FLAG, CAN_RTR_FLAG, CAN_SFF_MASK};
use stair_protocols::can::{CanFrame, CobFunction};
use stair_runtime::{Flow, Runtime, Wake, clock};
use tracing::{info, warn};

use crate::devices::{CanDevices, CanInputs};

/// Delay between reopen attempts of a vanished interface.
const REOPEN_NS: u64 = 200_000_000;
/// Frames taken per call at most, so a burst cannot stall the physics.
const MAX_PER_DRAIN: usize = 256;

/// `(can_id, can_mask)` receive filters for the simulated devices of `robot`: NMT, each drive's
/// RPDO1 and SDO requests as exact standard data frames, and every heartbeat (the drives watch
/// the master's, whose node id is the master's configuration, not the robot's).
pub fn device_filters(robot: &RobotModel) -> Vec<(u32, u32)> {
    let exact = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    let mut out = vec![(0x000, exact)];
    for node in [robot.drives.left_node_id, robot.drives.right_node_id] {
        for f in [CobFunction::Rpdo(1, node), CobFunction::SdoRequest(node)] {
            if let Some(id) = f.id() {
                out.push((u32::from(id), exact));
            }
        }
    }
    // 0x700..=0x77F: the heartbeat block (the node-id bits free in the mask).
    out.push((0x700, 0x780 | CAN_EFF_FLAG | CAN_RTR_FLAG));
    out
}

/// Counts of the port, for the simulator's log.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PortCounts {
    pub sent: u64,
    pub received: u64,
    /// Frames dropped because the interface was down, gone or its queue full.
    pub dropped: u64,
    pub reopens: u64,
}

/// The simulator's socket on a kernel CAN interface.
#[derive(Debug)]
pub struct SocketCanPort {
    interface: String,
    filters: Vec<(u32, u32)>,
    socket: Option<CanSocket>,
    next_open_ns: u64,
    down: bool,
    pub counts: PortCounts,
}

impl SocketCanPort {
    /// Opens `interface` (an error naming it if it does not exist: the simulator is started on a
    /// bus that is there).
    pub fn open(interface: &str, filters: Vec<(u32, u32)>) -> anyhow::Result<Self> {
        let socket = Self::socket(interface, &filters)
            .map_err(|e| anyhow::anyhow!("CAN interface {interface}: {e}"))?;
        info!(interface, "simulated CAN devices on the kernel's CAN interface");
        Ok(Self {
            interface: interface.to_string(),
            filters,
            socket: Some(socket),
            next_open_ns: 0,
            down: false,
            counts: PortCounts::default(),
        })
    }

    fn socket(interface: &str, filters: &[(u32, u32)]) -> std::io::Result<CanSocket> {
        let s = CanSocket::open(interface)?;
        s.set_nonblocking(true)?;
        s.set_filters(filters)?;
        Ok(s)
    }

    /// An I/O error: a vanished interface closes the socket for a reopen, a downed one drops.
    fn failed(&mut self, e: &std::io::Error, now_ns: u64) {
        match e.raw_os_error() {
            Some(libc::EAGAIN | libc::EINTR) => {}
            Some(libc::ENETDOWN | libc::ENOBUFS) => {
                if !self.down {
                    warn!(interface = %self.interface, "CAN interface down: frames dropped ({e})");
                }
                self.down = true;
            }
            _ => {
                warn!(interface = %self.interface, "CAN socket lost ({e}): reopening");
                self.socket = None;
                self.down = true;
                self.next_open_ns = now_ns + REOPEN_NS;
            }
        }
    }

    fn up(&mut self) {
        if self.down {
            info!(interface = %self.interface, "CAN interface carries frames again");
        }
        self.down = false;
    }

    /// Reopens a vanished interface when due.
    pub fn maintain(&mut self, now_ns: u64) {
        if self.socket.is_some() || now_ns < self.next_open_ns {
            return;
        }
        match Self::socket(&self.interface, &self.filters) {
            Ok(s) => {
                self.socket = Some(s);
                self.counts.reopens += 1;
            }
            Err(_) => self.next_open_ns = now_ns + REOPEN_NS,
        }
    }

    /// Sends a frame; while the interface is down or gone the frame is dropped (a device on a
    /// dead bus cannot send either).
    pub fn send(&mut self, frame: &CanFrame, now_ns: u64) {
        let built = frame
            .payload()
            .ok()
            .zip(StandardId::new(frame.id))
            .and_then(|(data, id)| socketcan::CanFrame::new(id, data));
        let (Some(f), Some(socket)) = (built, self.socket.as_ref()) else {
            self.counts.dropped += 1;
            return;
        };
        match socket.write_frame(&f) {
            Ok(()) => {
                self.counts.sent += 1;
                self.up();
            }
            Err(e) => {
                self.counts.dropped += 1;
                self.failed(&e, now_ns);
            }
        }
    }

    /// Takes the frames received since the last call (at most a bounded burst) into `f`.
    pub fn drain(&mut self, now_ns: u64, mut f: impl FnMut(&CanFrame)) {
        for _ in 0..MAX_PER_DRAIN {
            let Some(socket) = self.socket.as_ref() else {
                return;
            };
            match socket.read_frame() {
                Ok(socketcan::CanFrame::Data(d)) if !d.is_extended() => {
                    self.up();
                    if let Ok(frame) = CanFrame::new(d.raw_id() as u16, d.data()) {
                        self.counts.received += 1;
                        f(&frame);
                    }
                }
                Ok(_) => self.up(),
                Err(e) => {
                    if e.kind() != std::io::ErrorKind::WouldBlock {
                        self.failed(&e, now_ns);
                    }
                    return;
                }
            }
        }
    }
}

/// Run `devices` on kernel CAN interface `interface` until `stop` is set or a termination signal
/// arrives: the socket twin of [`super::run_can_devices`], for tests on a real CAN stack.
pub fn run_can_devices_on_socket(
    rt: &Runtime,
    interface: &str,
    robot: &RobotModel,
    devices: &Mutex<CanDevices>,
    mut inputs: impl FnMut(&CanDevices) -> CanInputs,
    tick: Duration,
    stop: &AtomicBool,
) -> anyhow::Result<PortCounts> {
    let mut port = SocketCanPort::open(interface, device_filters(robot))?;
    let mut out = Vec::new();
    rt.run(&[], &[tick], |_wake: Wake| {
        if stop.load(Ordering::Relaxed) {
            return Ok(Flow::Stop);
        }
        let now = clock::monotonic_ns();
        port.maintain(now);
        let mut d = devices.lock().unwrap_or_else(|e| e.into_inner());
        port.drain(now, |f| d.on_frame(f, now, &mut out));
        let i = inputs(&d);
        d.tick(now, &i, &mut out);
        drop(d);
        for f in out.drain(..) {
            port.send(&f, now);
        }
        Ok(Flow::Continue)
    })?;
    Ok(port.counts)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn passes(filters: &[(u32, u32)], id: u32) -> bool {
        filters.iter().any(|&(f, m)| id & m == f & m)
    }

    #[test]
    fn the_devices_hear_the_master_and_nothing_else_of_theirs() {
        let robot: RobotModel = stair_config::ConfigDir::at(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config"),
        )
        .load("robot.toml")
        .unwrap();
        let f = device_filters(&robot);
        let (l, r) = (robot.drives.left_node_id, robot.drives.right_node_id);
        for id in [0x000, 0x200 + u32::from(l), 0x600 + u32::from(r), 0x764, 0x701] {
            assert!(passes(&f, id), "0x{id:03X}");
        }
        // Their own TPDOs and SDO answers, the gyro board's frame, foreign ids: not.
        for id in [
            0x180 + u32::from(l),
            0x580 + u32::from(r),
            0x190,
            0x123,
            0x7F0 | CAN_EFF_FLAG,
        ] {
            assert!(!passes(&f, id), "0x{id:03X}");
        }
    }
}
