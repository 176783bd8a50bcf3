//! Microsecond-precise timers for the WaitSet: a `timerfd` per periodic timer, and one armed for
//! the moment a periodic input's spin must start.
//!
//! The WaitSet's own intervals and timeouts go through `epoll_wait`, whose timeout is whole
//! milliseconds (iceoryx2 rounds up): a 250 us timer fired once a millisecond, four times late
//! (the simulator's physics tick ran in 1 ms bursts), and a loop that asked to wake 150 us before
//! a sample woke after it. A timerfd is an hrtimer, exact to the scheduler's wake-up latency.

use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};

use crate::fd_input::FdWaitable;

#[derive(Debug)]
pub(super) struct TimerFd {
    fd: OwnedFd,
    pub(super) waitable: FdWaitable,
}

impl TimerFd {
    pub(super) fn new() -> std::io::Result<Self> {
        // SAFETY: timerfd_create takes a clock id and flags; the result is checked before use.
        let raw =
            unsafe { libc::timerfd_create(libc::CLOCK_MONOTONIC, libc::TFD_NONBLOCK | libc::TFD_CLOEXEC) };
        if raw < 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: `raw` is a fresh fd owned by nobody else.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };
        Ok(Self {
            waitable: FdWaitable::of(&fd)?,
            fd,
        })
    }

    /// Fire at `at_ns` on the machine's CLOCK_MONOTONIC (0: disarm).
    pub(super) fn arm_at(&self, at_ns: u64) {
        self.set(at_ns, 0);
    }

    /// Fire every `period_ns` from now on (machine time).
    pub(super) fn arm_every(&self, period_ns: u64) {
        let period_ns = period_ns.max(1);
        self.set(crate::clock::machine_monotonic_ns() + period_ns, period_ns);
    }

    fn set(&self, at_ns: u64, period_ns: u64) {
        let ts = |ns: u64| libc::timespec {
            tv_sec: (ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (ns % 1_000_000_000) as libc::c_long,
        };
        let spec = libc::itimerspec {
            it_interval: ts(period_ns),
            it_value: ts(at_ns),
        };
        // SAFETY: a valid itimerspec and a null old-value pointer; errors cannot occur for a valid
        // timerfd and are harmless (the loop then wakes on its inputs as without a spin).
        unsafe {
            libc::timerfd_settime(
                self.fd.as_raw_fd(),
                libc::TFD_TIMER_ABSTIME,
                &spec,
                core::ptr::null_mut(),
            );
        }
    }

    /// Consume an expiry, so the WaitSet does not wake again for it.
    pub(super) fn clear(&self) {
        let mut expirations = 0u64;
        // SAFETY: reads 8 bytes into a u64; non-blocking, so nothing to read is EAGAIN.
        unsafe {
            libc::read(
                self.fd.as_raw_fd(),
                (&mut expirations as *mut u64).cast(),
                core::mem::size_of::<u64>(),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn readable(t: &TimerFd) -> bool {
        let mut p = libc::pollfd {
            fd: t.fd.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd.
        unsafe { libc::poll(&mut p, 1, 0) > 0 }
    }

    #[test]
    fn fires_at_the_armed_time_and_clears() {
        let t = TimerFd::new().unwrap();
        let now = crate::clock::machine_monotonic_ns();
        t.arm_at(now + 2_000_000);
        assert!(!readable(&t));
        std::thread::sleep(std::time::Duration::from_millis(5));
        assert!(readable(&t));
        t.clear();
        assert!(!readable(&t));
        t.arm_at(now + 1_000_000_000);
        t.arm_at(0);
        std::thread::sleep(std::time::Duration::from_millis(2));
        assert!(!readable(&t), "disarmed");
    }

    #[test]
    fn a_periodic_timer_keeps_firing() {
        let t = TimerFd::new().unwrap();
        t.arm_every(1_000_000);
        for _ in 0..3 {
            std::thread::sleep(std::time::Duration::from_millis(3));
            assert!(readable(&t));
            t.clear();
        }
    }
}
