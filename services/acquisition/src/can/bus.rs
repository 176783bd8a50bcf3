//! The one small CAN bus trait and its two backends: the simulator's iceoryx2 bus here, the
//! kernel's socketcan in [`super::socket`].
//!
//! Everything above the bus (the CANopen master, the gyro decoding, the gate) sees only
//! [`CanBus`] and `stair_protocols` frames, so it runs the same on the robot's kernel CAN and on the
//! simulator's bus, and is tested here on a machine whose kernel has no CAN.

use shm_types::{Header, SourceId, topics};
use stair_protocols::can::{CanFrame, KernelErrorFrame};
use stair_runtime::{Input, Publisher, Runtime, Stamp, Subscriber, clock};

use super::filters::ReceiveFilter;
use super::link::LinkCounts;

/// Why a bus operation failed.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("CAN socket: {0}")]
    Socket(#[from] std::io::Error),
    #[error("simulated bus: {0}")]
    Ipc(#[from] stair_runtime::RuntimeError),
    #[error("frame id 0x{0:X} or length does not fit a CAN 2.0A frame")]
    BadFrame(u16),
}

/// What the bus delivered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Received {
    /// A classic data frame that passed the receive filter, with its receive time
    /// (CLOCK_MONOTONIC ns; on socketcan the kernel's).
    Frame(CanFrame, u64),
    /// The controller's error report (socketcan with `CAN_RAW_ERR_FILTER`).
    Error(KernelErrorFrame),
    /// Something that is not a classic 11-bit data frame (extended id, remote request, a length
    /// the kernel should never deliver): counted, never decoded.
    Foreign,
}

/// A CAN bus as the acquisition process uses it: send a frame, take received ones, keep the
/// link alive.
///
/// A downed or vanished link is not an error of these calls: sends are dropped and nothing is
/// received while it lasts, [`CanBus::link_up`] says so, and [`CanBus::maintain`] brings it back,
/// so the process keeps its heartbeat and its gate running through it.
pub trait CanBus {
    /// Send a frame (dropped while the link is down). `Err` only for a frame no bus can carry.
    fn send(&self, frame: &CanFrame) -> Result<(), BusError>;
    /// The next thing received, not sent by this node.
    fn receive(&self) -> Result<Option<Received>, BusError>;
    /// What the event loop sleeps on until frames arrive.
    fn input(&self) -> &dyn Input;
    /// Called every CAN cycle: reopen a closed socket when its backoff allows.
    fn maintain(&self, _now_ns: u64) {}
    /// The link carries frames (the newest I/O succeeded).
    fn link_up(&self) -> bool {
        true
    }
    /// Cumulative link events, for the heartbeat.
    fn link_counts(&self) -> LinkCounts {
        LinkCounts::default()
    }
}

/// The bus message of a protocol frame.
pub fn to_message(f: &CanFrame) -> shm_types::CanFrame {
    shm_types::CanFrame {
        id: f.id,
        len: f.len,
        _reserved: 0,
        data: f.data,
    }
}

/// The protocol frame of a bus message (every decoder re-checks id and length).
pub fn from_message(m: &shm_types::CanFrame) -> CanFrame {
    CanFrame {
        id: m.id,
        len: m.len,
        data: m.data,
    }
}

/// The simulator's bus: every node publishes on and reads `topics::CAN_BUS`. The receive filter
/// is applied here as the kernel applies it to a socket, so both backends deliver the same frames.
pub struct IceoryxBus {
    tx: Publisher<shm_types::CanFrame>,
    rx: Subscriber<shm_types::CanFrame>,
    own: SourceId,
    filter: ReceiveFilter,
}

impl core::fmt::Debug for IceoryxBus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("IceoryxBus").field("own", &self.own).finish()
    }
}

impl IceoryxBus {
    pub fn open(rt: &Runtime, filter: ReceiveFilter) -> Result<Self, BusError> {
        Ok(Self {
            tx: rt.publisher(&topics::CAN_BUS)?,
            rx: rt.subscriber(&topics::CAN_BUS, None)?,
            own: SourceId::of(rt.name()),
            filter,
        })
    }

    fn is_own(&self, h: &Header) -> bool {
        // A CAN controller does not receive its own frames; neither does a node of this bus.
        h.source == self.own
    }
}

impl CanBus for IceoryxBus {
    fn send(&self, frame: &CanFrame) -> Result<(), BusError> {
        let now = clock::monotonic_ns();
        Ok(self.tx.send(Stamp::sensor(now), &to_message(frame))?)
    }

    fn receive(&self) -> Result<Option<Received>, BusError> {
        while let Some(s) = self.rx.receive()? {
            if !self.is_own(s.header()) && self.filter.accepts(s.id) {
                return Ok(Some(Received::Frame(from_message(&s), s.received_ns())));
            }
        }
        Ok(None)
    }

    fn input(&self) -> &dyn Input {
        &self.rx
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_convert_both_ways() {
        let f = CanFrame::new(0x190, &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap();
        let m = to_message(&f);
        assert_eq!((m.id, m.len, m.data), (0x190, 8, [1, 2, 3, 4, 5, 6, 7, 8]));
        assert_eq!(from_message(&m), f);
    }
}
