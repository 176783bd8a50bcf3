//! The one small CAN bus trait and its two backends.
//!
//! Everything above the bus (the CANopen master, the gyro decoding, the gate) sees only
//! [`CanBus`] and `stair_protocols` frames, so it runs the same on the robot's kernel CAN and on the
//! simulator's bus, and is tested here on a machine whose kernel has no CAN.

use shm_types::{Header, SourceId, topics};
use stair_protocols::can::CanFrame;
use stair_runtime::{Input, Publisher, Runtime, Stamp, Subscriber, clock};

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

/// A CAN bus as the acquisition process uses it: send a frame, take received ones.
pub trait CanBus {
    fn send(&self, frame: &CanFrame) -> Result<(), BusError>;
    /// The next frame received (not sent by this node), with its receive time (CLOCK_MONOTONIC ns).
    fn receive(&self) -> Result<Option<(CanFrame, u64)>, BusError>;
    /// What the event loop can sleep on until frames arrive; `None` for backends that must be
    /// polled on a timer.
    fn input(&self) -> Option<&dyn Input>;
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

/// The simulator's bus: every node publishes on and reads `topics::CAN_BUS`.
pub struct IceoryxBus {
    tx: Publisher<shm_types::CanFrame>,
    rx: Subscriber<shm_types::CanFrame>,
    own: SourceId,
}

impl core::fmt::Debug for IceoryxBus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("IceoryxBus").field("own", &self.own).finish()
    }
}

impl IceoryxBus {
    pub fn open(rt: &Runtime) -> Result<Self, BusError> {
        Ok(Self {
            tx: rt.publisher(&topics::CAN_BUS)?,
            rx: rt.subscriber(&topics::CAN_BUS, None)?,
            own: SourceId::of(rt.name()),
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

    fn receive(&self) -> Result<Option<(CanFrame, u64)>, BusError> {
        while let Some(s) = self.rx.receive()? {
            if !self.is_own(s.header()) {
                return Ok(Some((from_message(&s), s.received_ns())));
            }
        }
        Ok(None)
    }

    fn input(&self) -> Option<&dyn Input> {
        Some(&self.rx)
    }
}

/// A kernel CAN interface (the robot). Non-blocking: the process drains it on a timer, because a
/// socket cannot join the runtime's WaitSet.
#[derive(Debug)]
pub struct SocketCanBus {
    socket: socketcan::CanSocket,
}

impl SocketCanBus {
    pub fn open(interface: &str) -> Result<Self, BusError> {
        use socketcan::Socket;
        let socket = socketcan::CanSocket::open(interface)?;
        socket.set_nonblocking(true)?;
        Ok(Self { socket })
    }
}

impl CanBus for SocketCanBus {
    fn send(&self, frame: &CanFrame) -> Result<(), BusError> {
        use socketcan::{EmbeddedFrame, Socket, StandardId};
        let data = frame.payload().map_err(|_| BusError::BadFrame(frame.id))?;
        let id = StandardId::new(frame.id).ok_or(BusError::BadFrame(frame.id))?;
        let f = socketcan::CanFrame::new(id, data).ok_or(BusError::BadFrame(frame.id))?;
        Ok(self.socket.write_frame(&f)?)
    }

    fn receive(&self) -> Result<Option<(CanFrame, u64)>, BusError> {
        use socketcan::{EmbeddedFrame, Frame, Socket};
        loop {
            match self.socket.read_frame() {
                Ok(socketcan::CanFrame::Data(d)) if !d.is_extended() => {
                    let Ok(f) = CanFrame::new(d.raw_id() as u16, d.data()) else {
                        continue;
                    };
                    return Ok(Some((f, clock::monotonic_ns())));
                }
                // Extended ids, remote and error frames are not part of this robot's protocol.
                Ok(_) => continue,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) => return Err(e.into()),
            }
        }
    }

    fn input(&self) -> Option<&dyn Input> {
        None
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

    #[test]
    fn opening_a_missing_interface_is_an_error_not_a_panic() {
        // This machine has no kernel CAN: the open fails with a reason.
        assert!(SocketCanBus::open("can-none").is_err());
    }
}
