//! The robot's bus: a kernel CAN interface through a raw socketcan socket. A thin shell around
//! the pure parts: the receive filter ([`ReceiveFilter`]), the link's health and reopen schedule
//! ([`LinkMonitor`]), error-frame classification (`stair_protocols::can::kernel_error`) and the
//! receive-time conversion ([`realtime_to_monotonic`]).
//!
//! The socket is configured with:
//! - `CAN_RAW_FILTER`: exactly the ids the CAN owner consumes, so foreign traffic is dropped in
//!   the kernel and never competes with the gyro board's frames for the socket's queue;
//! - `CAN_RAW_ERR_FILTER` = all classes: the controller's error reports arrive as error frames;
//! - `SO_TIMESTAMPNS`: each frame's kernel receive time comes with it (`recvmsg`), so a sample is
//!   stamped when the frame arrived, not when the process got to it;
//! - non-blocking; `CAN_RAW_LOOPBACK` on and `CAN_RAW_RECV_OWN_MSGS` off (the defaults): other
//!   sockets on this machine (a simulator, candump) see the master's frames, the master does not.
//!
//! The socket wakes the process's event loop like any subscriber: its fd is watched by an
//! [`FdInput`], which stays the same input across the socket's reopens.

use std::cell::RefCell;
use std::time::SystemTime;

use socketcan::{CanSocket, EmbeddedFrame, Frame, Socket, SocketOptions, StandardId};
use stair_protocols::can::kernel_error::CAN_ERR_MASK;
use stair_protocols::can::{CanFrame, KernelErrorFrame};
use std::os::fd::AsRawFd;

use stair_runtime::{FdInput, Input, clock};
use tracing::{debug, error, info, warn};

use super::bus::{BusError, CanBus, Received};
use super::filters::ReceiveFilter;
use super::link::{Backoff, Change, IoClass, LinkCounts, LinkMonitor, classify};

/// A frame's kernel receive time (CLOCK_REALTIME, as `SO_TIMESTAMPNS` gives it) on
/// CLOCK_MONOTONIC, by the offset between the two clocks sampled now. Never later than
/// `mono_now_ns` (a frame cannot arrive in the future; a realtime clock step between the frame
/// and the read would otherwise make it so) and never before 0.
pub fn realtime_to_monotonic(stamp_real_ns: u64, real_now_ns: u64, mono_now_ns: u64) -> u64 {
    let age = real_now_ns.saturating_sub(stamp_real_ns);
    mono_now_ns.saturating_sub(age)
}

fn realtime_ns(t: SystemTime) -> Option<u64> {
    t.duration_since(SystemTime::UNIX_EPOCH)
        .ok()
        .and_then(|d| u64::try_from(d.as_nanos()).ok())
}

fn realtime_now_ns() -> u64 {
    realtime_ns(SystemTime::now()).unwrap_or(0)
}

struct Inner {
    socket: Option<CanSocket>,
    link: LinkMonitor,
    last_open_error: Option<String>,
}

/// A kernel CAN interface, opened by name and reopened when it vanishes.
pub struct SocketCanBus {
    interface: String,
    filter: ReceiveFilter,
    inner: RefCell<Inner>,
    /// What the event loop sleeps on: readable whenever the current socket is.
    wake: FdInput,
}

impl core::fmt::Debug for SocketCanBus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SocketCanBus")
            .field("interface", &self.interface)
            .field("filter", &self.filter)
            .finish()
    }
}

impl SocketCanBus {
    /// The bus on `interface`, opened at once if it can be; if not, an error line naming the
    /// interface and retries from [`CanBus::maintain`] with `backoff` (never an exit: the
    /// process heartbeats meanwhile, STARTING). `Err` only when the process cannot create the
    /// epoll instance its event loop waits on (out of file descriptors).
    pub fn new(interface: &str, filter: ReceiveFilter, backoff: Backoff) -> std::io::Result<Self> {
        let bus = Self {
            interface: interface.to_string(),
            filter,
            inner: RefCell::new(Inner {
                socket: None,
                link: LinkMonitor::new(backoff, clock::monotonic_ns()),
                last_open_error: None,
            }),
            wake: FdInput::new(&format!("CAN {interface}"))?,
        };
        bus.maintain(clock::monotonic_ns());
        Ok(bus)
    }

    pub fn interface(&self) -> &str {
        &self.interface
    }

    /// A socket on the interface, configured as the module documentation says.
    pub fn open_socket(interface: &str, filter: &ReceiveFilter) -> std::io::Result<CanSocket> {
        let s = CanSocket::open(interface)?;
        s.set_nonblocking(true)?;
        s.set_filters(&filter.kernel_filters())?;
        s.set_error_filter(CAN_ERR_MASK)?;
        s.set_recv_timestamp(true)?;
        Ok(s)
    }

    fn log_change(&self, change: Change, cause: &str) {
        let i = &self.interface;
        match change {
            Change::FirstUp => info!(interface = %i, "CAN interface up"),
            Change::WentDown => warn!(interface = %i, "CAN link down ({cause}): the tracks are held at zero"),
            Change::Recovered { down_ns } => info!(
                interface = %i,
                down_ms = down_ns / 1_000_000,
                "CAN link up again after {} ms",
                down_ns / 1_000_000
            ),
            Change::None => {}
        }
    }

    /// Act on a failed read or write.
    fn failed(&self, inner: &mut Inner, e: &std::io::Error) {
        let now = clock::monotonic_ns();
        let (change, close) = inner.link.io_failed(classify(e), now);
        if close {
            inner.socket = None;
            debug!(interface = %self.interface, "CAN socket closed ({e}); reopening");
        }
        self.log_change(change, &e.to_string());
    }
}

impl CanBus for SocketCanBus {
    fn maintain(&self, now_ns: u64) {
        let mut inner = self.inner.borrow_mut();
        if !inner.link.open_due(now_ns) {
            return;
        }
        match Self::open_socket(&self.interface, &self.filter) {
            Ok(s) => {
                if let Err(e) = self.wake.watch(s.as_raw_fd()) {
                    // Cannot happen for a fresh socket; without it frames would wait for the
                    // CAN cycle's drain, so say so.
                    warn!(interface = %self.interface, "CAN socket not watched ({e}); frames wait for the CAN cycle");
                }
                inner.socket = Some(s);
                inner.link.opened();
                if inner.last_open_error.take().is_some() {
                    info!(interface = %self.interface, "CAN interface opened");
                }
            }
            Err(e) => {
                let delay_ms = inner.link.open_failed(now_ns) / 1_000_000;
                let text = e.to_string();
                // One line per distinct reason, not one per retry.
                if inner.last_open_error.as_deref() != Some(text.as_str()) {
                    error!(
                        interface = %self.interface,
                        "CAN interface {}: cannot open ({text}); retrying with backoff (next in {delay_ms} ms)",
                        self.interface
                    );
                    inner.last_open_error = Some(text);
                }
            }
        }
    }

    fn send(&self, frame: &CanFrame) -> Result<(), BusError> {
        let data = frame.payload().map_err(|_| BusError::BadFrame(frame.id))?;
        let id = StandardId::new(frame.id).ok_or(BusError::BadFrame(frame.id))?;
        let f = socketcan::CanFrame::new(id, data).ok_or(BusError::BadFrame(frame.id))?;
        let mut inner = self.inner.borrow_mut();
        let Some(socket) = inner.socket.as_ref() else {
            return Ok(());
        };
        match socket.write_frame(&f) {
            Ok(()) => {
                let change = inner.link.io_ok(clock::monotonic_ns());
                self.log_change(change, "");
            }
            Err(e) => self.failed(&mut inner, &e),
        }
        Ok(())
    }

    fn receive(&self) -> Result<Option<Received>, BusError> {
        let mut inner = self.inner.borrow_mut();
        let Some(socket) = inner.socket.as_ref() else {
            return Ok(None);
        };
        let (frame, stamps) = match socket.read_frame_with_timestamps() {
            Ok(r) => r,
            // A datagram that is not one classic frame (the kernel sends none such to a socket
            // without CAN_RAW_FD_FRAMES): consumed, counted.
            Err(e) if e.kind() == std::io::ErrorKind::InvalidData => return Ok(Some(Received::Foreign)),
            Err(e) => {
                if classify(&e) != IoClass::WouldBlock {
                    self.failed(&mut inner, &e);
                }
                return Ok(None);
            }
        };
        let change = inner.link.io_ok(clock::monotonic_ns());
        self.log_change(change, "");
        // The kernel's stamp is machine time; the set reads world time (the same at a real-time
        // factor of 1, the robot's).
        let machine_now = clock::machine_monotonic_ns();
        let at = clock::from_machine_ns(match stamps.socket.and_then(realtime_ns) {
            Some(real) => realtime_to_monotonic(real, realtime_now_ns(), machine_now),
            None => machine_now,
        });
        Ok(Some(match frame {
            socketcan::CanFrame::Data(d) if !d.is_extended() => {
                match CanFrame::new(d.raw_id() as u16, d.data()) {
                    Ok(f) => Received::Frame(f, at),
                    Err(_) => Received::Foreign,
                }
            }
            socketcan::CanFrame::Error(e) => match KernelErrorFrame::from_raw(e.id_word(), e.data()) {
                Some(k) => Received::Error(k),
                None => Received::Foreign,
            },
            _ => Received::Foreign,
        }))
    }

    fn input(&self) -> &dyn Input {
        &self.wake
    }

    fn link_up(&self) -> bool {
        self.inner.borrow().link.is_up()
    }

    fn link_counts(&self) -> LinkCounts {
        self.inner.borrow().link.counts()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn receive_times_move_to_the_monotonic_clock() {
        // A frame 2 ms old on the realtime clock is 2 ms old on the monotonic one.
        assert_eq!(
            realtime_to_monotonic(1_000_998_000_000, 1_001_000_000_000, 5_000_000_000),
            4_998_000_000
        );
        // A stamp "in the future" (realtime stepped back since) is taken as now.
        assert_eq!(realtime_to_monotonic(2_000, 1_000, 77), 77);
        assert_eq!(realtime_to_monotonic(0, u64::MAX, 10), 0);
    }

    #[test]
    fn a_missing_interface_is_retried_not_an_error() {
        // This machine's kernel may have no CAN at all: the bus is created, closed, link down.
        let filter = ReceiveFilter::for_can_owner(
            &crate::can::MasterParams {
                link: crate::can::LinkParams {
                    master_node_id: 100,
                    drive_heartbeat_ms: 20,
                    drive_consumer_timeout_ms: 60,
                    silent_ns: 1,
                    sdo_timeout_ns: 1,
                    sdo_retries: 0,
                },
                master_heartbeat_ns: 1,
                nodes: [1, 2],
                counts_per_m_s: 1.0,
            },
            0x190,
        );
        let bus = SocketCanBus::new(
            "can-none",
            filter,
            Backoff {
                min_ns: 1_000_000,
                max_ns: 2_000_000,
            },
        )
        .unwrap();
        assert!(!bus.link_up());
        bus.send(&CanFrame::new(0x701, &[5]).unwrap()).unwrap();
        assert_eq!(bus.receive().unwrap(), None);
        bus.maintain(clock::monotonic_ns() + 10_000_000);
        assert!(!bus.link_up());
    }
}
