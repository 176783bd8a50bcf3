//! A device's file descriptor as an input of the event loop: a CAN socket (or any pollable fd)
//! wakes the process the way a subscriber's notification does, with no polling timer.
//!
//! A device may be closed and reopened while the loop runs (a CAN interface that vanished and came
//! back gets a new socket), but the loop's WaitSet attachments are fixed when it starts. So the
//! WaitSet sleeps on an epoll instance that lives as long as the input, and the device's current
//! fd is registered in it ([`FdInput::watch`]); the epoll fd is readable whenever the registered
//! fd is. Closing a registered fd removes it from the epoll set by itself.

use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::time::Duration;

use iceoryx2_bb_posix::file_descriptor::{FileDescriptor, FileDescriptorBased};
use iceoryx2_bb_posix::file_descriptor_set::SynchronousMultiplexing;

use crate::port::{Input, Waitable};

/// The stable, waitable stand-in for a device fd that may come and go.
pub struct FdInput {
    name: String,
    epoll: OwnedFd,
    waitable: FdWaitable,
}

/// An fd in the form iceoryx2's reactor takes; non-owning (its owner closes it).
#[derive(Debug)]
pub(crate) struct FdWaitable(FileDescriptor);

impl FdWaitable {
    /// `Err` only for a negative fd.
    pub(crate) fn of(fd: &OwnedFd) -> std::io::Result<Self> {
        FileDescriptor::non_owning_new(fd.as_raw_fd())
            .map(Self)
            .ok_or_else(|| std::io::Error::other("iceoryx2 refused the fd"))
    }
}

impl FileDescriptorBased for FdWaitable {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.0
    }
}

impl SynchronousMultiplexing for FdWaitable {}

impl core::fmt::Debug for FdInput {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("FdInput")
            .field("name", &self.name)
            .field("epoll", &self.epoll.as_raw_fd())
            .finish()
    }
}

impl FdInput {
    /// An input named `name` (for logs) with no device registered yet.
    pub fn new(name: &str) -> std::io::Result<Self> {
        // SAFETY: epoll_create1 takes only flags; the result is checked before use.
        let raw = unsafe { libc::epoll_create1(libc::EPOLL_CLOEXEC) };
        if raw < 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: `raw` is a freshly created fd that nothing else owns.
        let epoll = unsafe { OwnedFd::from_raw_fd(raw) };
        Ok(Self {
            name: name.to_string(),
            waitable: FdWaitable::of(&epoll)?,
            epoll,
        })
    }

    /// Wake the loop whenever `fd` is readable (level-triggered: data left unread wakes it again).
    pub fn watch(&self, fd: RawFd) -> std::io::Result<()> {
        let mut ev = libc::epoll_event {
            events: libc::EPOLLIN as u32,
            u64: fd as u64,
        };
        // SAFETY: `ev` is a valid event for the duration of the call; both fds are checked by the
        // kernel.
        let rc = unsafe { libc::epoll_ctl(self.epoll.as_raw_fd(), libc::EPOLL_CTL_ADD, fd, &mut ev) };
        if rc == 0 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() == Some(libc::EEXIST) {
            return Ok(());
        }
        Err(e)
    }

    /// Stop watching `fd` (before it is closed; a closed fd leaves the set by itself).
    pub fn unwatch(&self, fd: RawFd) {
        // SAFETY: a null event is allowed for EPOLL_CTL_DEL; errors (not registered) are harmless.
        unsafe {
            libc::epoll_ctl(
                self.epoll.as_raw_fd(),
                libc::EPOLL_CTL_DEL,
                fd,
                core::ptr::null_mut(),
            );
        }
    }

    /// A registered fd is readable now.
    pub fn is_ready(&self) -> bool {
        let mut pfd = libc::pollfd {
            fd: self.epoll.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd, a zero timeout.
        unsafe { libc::poll(&mut pfd, 1, 0) > 0 && pfd.revents & libc::POLLIN != 0 }
    }
}

impl Input for FdInput {
    fn name(&self) -> &str {
        &self.name
    }
    fn waitable(&self) -> &dyn Waitable {
        &self.waitable
    }
    /// Nothing to consume: the handler reads the device, which is what clears readiness.
    fn clear_wake(&self) -> Result<(), String> {
        Ok(())
    }
    fn has_data(&self) -> bool {
        self.is_ready()
    }
    fn deadline(&self) -> Option<Duration> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::os::unix::net::UnixStream;

    #[test]
    fn readiness_follows_the_watched_fd_across_a_reopen() {
        let input = FdInput::new("pair").unwrap();
        assert!(!input.is_ready(), "nothing registered");
        let (mut a, b) = UnixStream::pair().unwrap();
        input.watch(b.as_raw_fd()).unwrap();
        input.watch(b.as_raw_fd()).unwrap(); // twice is fine
        assert!(!input.is_ready());
        a.write_all(b"x").unwrap();
        assert!(input.is_ready());
        // The device goes away: its fd closes, and the input is quiet again.
        drop(b);
        drop(a);
        assert!(!input.is_ready());
        // A new device on a new fd.
        let (mut c, d) = UnixStream::pair().unwrap();
        input.watch(d.as_raw_fd()).unwrap();
        c.write_all(b"y").unwrap();
        assert!(input.is_ready());
        input.unwatch(d.as_raw_fd());
        assert!(!input.is_ready());
    }
}
