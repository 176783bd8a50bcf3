//! The health of a kernel CAN interface as the CAN owner sees it through its socket, and when to
//! reopen it. Pure: errno classes and times in, decisions out; the socket shell
//! (`can::socket`) acts on them.
//!
//! What the kernel does (`net/can/raw.c`, `af_can.c`): when the interface goes down
//! (`ip link set can0 down`) a bound raw socket gets `ENETDOWN` once on its next read, and every
//! write fails with `ENETDOWN` while it stays down; the socket stays bound and works again once
//! the interface is up. When the interface is removed the socket is unbound (`ENODEV` on the next
//! read, `ENXIO` on writes) and must be opened anew, by name, once an interface of that name
//! exists again. So: a downed link keeps its socket and is known to be back at the first write
//! or read that succeeds; a vanished one (or any unexpected error) closes the socket and reopens
//! it with exponential backoff. Either way the link counts as down until I/O succeeds again.

/// What an I/O error means for the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IoClass {
    /// Nothing to read, or the socket's send buffer is full for a moment.
    WouldBlock,
    /// `ENETDOWN`: the interface is down; the socket stays usable.
    LinkDown,
    /// `ENOBUFS`: the interface's transmit queue is full (a real controller that cannot get on
    /// the bus, e.g. no other node acknowledges); the frame is lost, the link is not down.
    TxQueueFull,
    /// `ENODEV`, `ENXIO` and anything unexpected: the socket is no good; open a new one.
    Gone,
}

/// Classifies an I/O error of the CAN socket.
pub fn classify(error: &std::io::Error) -> IoClass {
    if error.kind() == std::io::ErrorKind::WouldBlock {
        return IoClass::WouldBlock;
    }
    match error.raw_os_error() {
        Some(libc::EAGAIN | libc::EINTR) => IoClass::WouldBlock,
        Some(libc::ENETDOWN) => IoClass::LinkDown,
        Some(libc::ENOBUFS) => IoClass::TxQueueFull,
        _ => IoClass::Gone,
    }
}

/// Whether the link carries frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Health {
    /// Not yet confirmed since start-up (the interface may be missing).
    Starting,
    Up,
    /// Down since this time (ns).
    Down {
        since_ns: u64,
    },
}

/// What changed, for the shell to log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// First I/O that succeeded since start-up.
    FirstUp,
    /// I/O succeeds again after the link was down this long.
    Recovered { down_ns: u64 },
    /// The link just went down.
    WentDown,
    /// Nothing the operator needs to hear of.
    None,
}

/// Cumulative counts, for the heartbeat.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounts {
    /// Times the link went down after having been up.
    pub downs: u64,
    /// Total time down over the recovered episodes, ns.
    pub down_ns: u64,
    /// Sockets opened after the first (reopens after the interface vanished).
    pub reopens: u64,
    /// Frames the transmit queue refused.
    pub tx_dropped: u64,
    /// The newest recovery's time down, ns.
    pub last_down_ns: u64,
}

/// Reopen backoff bounds (acquisition.toml `[can] reopen_backoff_min_ms`, `_max_ms`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    pub min_ns: u64,
    pub max_ns: u64,
}

/// The link's health and the socket's open/closed schedule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkMonitor {
    backoff: Backoff,
    health: Health,
    open: bool,
    next_open_ns: u64,
    delay_ns: u64,
    opened_once: bool,
    counts: LinkCounts,
}

impl LinkMonitor {
    /// Closed, with an open due at once.
    pub fn new(backoff: Backoff, now_ns: u64) -> Self {
        Self {
            backoff,
            health: Health::Starting,
            open: false,
            next_open_ns: now_ns,
            delay_ns: backoff.min_ns,
            opened_once: false,
            counts: LinkCounts::default(),
        }
    }

    pub fn health(&self) -> Health {
        self.health
    }

    pub fn is_up(&self) -> bool {
        self.health == Health::Up
    }

    pub fn is_open(&self) -> bool {
        self.open
    }

    pub fn counts(&self) -> LinkCounts {
        self.counts
    }

    /// The socket is closed and its next open attempt is due.
    pub fn open_due(&self, now_ns: u64) -> bool {
        !self.open && now_ns >= self.next_open_ns
    }

    /// An open attempt failed: the next one after the doubled delay (bounded); returns that delay.
    pub fn open_failed(&mut self, now_ns: u64) -> u64 {
        let delay = self.delay_ns;
        self.next_open_ns = now_ns.saturating_add(delay);
        self.delay_ns = delay
            .saturating_mul(2)
            .clamp(self.backoff.min_ns, self.backoff.max_ns);
        delay
    }

    /// A socket was opened and configured.
    pub fn opened(&mut self) {
        if self.opened_once {
            self.counts.reopens += 1;
        }
        self.opened_once = true;
        self.open = true;
        self.delay_ns = self.backoff.min_ns;
    }

    /// A read or write succeeded: the link carries frames.
    pub fn io_ok(&mut self, now_ns: u64) -> Change {
        let change = match self.health {
            Health::Up => return Change::None,
            Health::Starting => Change::FirstUp,
            Health::Down { since_ns } => {
                let down_ns = now_ns.saturating_sub(since_ns);
                self.counts.down_ns += down_ns;
                self.counts.last_down_ns = down_ns;
                Change::Recovered { down_ns }
            }
        };
        self.health = Health::Up;
        change
    }

    /// A read or write failed with `class`. Returns whether the socket must be closed now (the
    /// shell drops it; the next open is due after the current backoff delay).
    pub fn io_failed(&mut self, class: IoClass, now_ns: u64) -> (Change, bool) {
        match class {
            IoClass::WouldBlock => (Change::None, false),
            IoClass::TxQueueFull => {
                self.counts.tx_dropped += 1;
                (Change::None, false)
            }
            IoClass::LinkDown => (self.went_down(now_ns), false),
            IoClass::Gone => {
                let change = self.went_down(now_ns);
                self.open = false;
                self.next_open_ns = now_ns.saturating_add(self.delay_ns);
                (change, true)
            }
        }
    }

    fn went_down(&mut self, now_ns: u64) -> Change {
        match self.health {
            Health::Up => {
                self.counts.downs += 1;
                self.health = Health::Down { since_ns: now_ns };
                Change::WentDown
            }
            Health::Starting | Health::Down { .. } => Change::None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn monitor() -> LinkMonitor {
        LinkMonitor::new(
            Backoff {
                min_ns: 100 * MS,
                max_ns: 1_000 * MS,
            },
            0,
        )
    }

    #[test]
    fn errno_classes() {
        let e = |n| std::io::Error::from_raw_os_error(n);
        assert_eq!(classify(&e(libc::EAGAIN)), IoClass::WouldBlock);
        assert_eq!(classify(&e(libc::ENETDOWN)), IoClass::LinkDown);
        assert_eq!(classify(&e(libc::ENOBUFS)), IoClass::TxQueueFull);
        assert_eq!(classify(&e(libc::ENODEV)), IoClass::Gone);
        assert_eq!(classify(&e(libc::ENXIO)), IoClass::Gone);
        assert_eq!(classify(&e(libc::EIO)), IoClass::Gone);
    }

    #[test]
    fn a_missing_interface_at_start_is_retried_with_doubling_backoff() {
        let mut m = monitor();
        assert!(m.open_due(0));
        let delays: Vec<u64> = (0..6).map(|_| m.open_failed(0) / MS).collect();
        assert_eq!(delays, [100, 200, 400, 800, 1000, 1000]);
        assert!(!m.open_due(999 * MS) && m.open_due(1_000 * MS));
        m.opened();
        assert_eq!(m.health(), Health::Starting);
        assert_eq!(m.io_ok(1_200 * MS), Change::FirstUp);
        assert!(m.is_up());
        assert_eq!(m.counts(), LinkCounts::default());
    }

    #[test]
    fn a_downed_link_keeps_its_socket_and_recovers_at_the_first_success() {
        let mut m = monitor();
        m.opened();
        m.io_ok(0);
        assert_eq!(m.io_failed(IoClass::LinkDown, 10 * MS), (Change::WentDown, false));
        assert_eq!(m.io_failed(IoClass::LinkDown, 20 * MS), (Change::None, false));
        assert!(!m.is_up() && m.is_open());
        assert_eq!(m.io_ok(510 * MS), Change::Recovered { down_ns: 500 * MS });
        let c = m.counts();
        assert_eq!(
            (c.downs, c.down_ns, c.last_down_ns, c.reopens),
            (1, 500 * MS, 500 * MS, 0)
        );
    }

    #[test]
    fn a_vanished_interface_closes_the_socket_and_reopens() {
        let mut m = monitor();
        m.opened();
        m.io_ok(0);
        assert_eq!(m.io_failed(IoClass::Gone, 10 * MS), (Change::WentDown, true));
        assert!(!m.is_open() && !m.open_due(50 * MS) && m.open_due(110 * MS));
        m.open_failed(110 * MS);
        assert!(m.open_due(210 * MS));
        m.opened();
        assert!(!m.is_up(), "open is not up: the first I/O says so");
        assert_eq!(m.io_ok(300 * MS), Change::Recovered { down_ns: 290 * MS });
        assert_eq!(m.counts().reopens, 1);
        assert_eq!(m.io_failed(IoClass::TxQueueFull, 400 * MS), (Change::None, false));
        assert_eq!(m.counts().tx_dropped, 1);
        assert!(m.is_up());
    }
}
