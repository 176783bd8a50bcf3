//! systemd's service notification protocol (sd_notify), spoken by the supervisor so the unit in
//! deploy/ can be `Type=notify` with a watchdog.
//!
//! - `READY=1` once the set is up: every process has been started once (running, or ended and not
//!   restarted by its policy, or given up on: the start-up is over either way, and `STATUS=` says
//!   which).
//! - `WATCHDOG=1` from the supervisor's own loop, on its tick, at least twice per `$WATCHDOG_USEC`:
//!   a supervisor whose loop hangs stops feeding it, and systemd restarts it (the set keeps running
//!   and the new supervisor adopts it).
//! - `STATUS=` the set's state in one line, whenever it changes (`systemctl status stair`).
//! - `STOPPING=1` when the set is being stopped.
//!
//! `$NOTIFY_SOCKET` (a path, or `@name` for an abstract socket) and `$WATCHDOG_USEC` (with
//! `$WATCHDOG_PID`, when set, naming this process) are read once; without `$NOTIFY_SOCKET` nothing is
//! sent. The children never inherit them (`procs::spawn`): the service's main process is the one
//! that notifies.
//!
//! The protocol's text is built by pure functions of the [`Supervisor`]'s state ([`SetStatus`]);
//! [`Notifier`] only decides when to send and sends.

use std::os::unix::net::UnixDatagram;
use std::time::Duration;

use crate::{Phase, Supervisor};

/// The environment variables of the protocol, which children must not inherit.
pub const NOTIFY_ENV: [&str; 3] = ["NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID"];

/// What the set looks like, for `STATUS=` and readiness.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SetStatus {
    pub total: usize,
    pub running: usize,
    /// Not yet started, starting, or waiting to be restarted.
    pub starting: usize,
    /// Ended and not restarted by policy.
    pub finished: usize,
    pub gave_up: Vec<String>,
    /// `None`: the set has no drive chain.
    pub permit: Option<bool>,
    /// An operator's STOP (or `hold_at_start`) holds the climb.
    pub held: bool,
    /// Every process was started at least once.
    pub up: bool,
}

impl SetStatus {
    pub fn of(s: &Supervisor) -> Self {
        let (mut running, mut starting, mut finished, mut gave_up) = (0, 0, 0, Vec::new());
        let mut never_started = false;
        for id in s.ids() {
            match s.phase(id) {
                Phase::Running(_) => running += 1,
                Phase::Waiting { restart, .. } | Phase::Starting { restart } => {
                    starting += 1;
                    never_started |= !restart;
                }
                Phase::Killing { .. } => starting += 1,
                Phase::Finished(_) | Phase::Stopped => finished += 1,
                Phase::GaveUp => gave_up.push(s.name(id).to_string()),
            }
        }
        Self {
            total: s.len(),
            running,
            starting,
            finished,
            gave_up,
            permit: s.has_drive_chain().then(|| s.permit_granted()),
            held: s.operator_held(),
            up: !never_started,
        }
    }

    /// The `STATUS=` line: "7/7 running, permit granted", "5/7 running, 1 starting, gave up on
    /// acq-camera, permit revoked", "7/7 running, held by operator" (the permit revoked by a STOP).
    pub fn line(&self) -> String {
        let mut parts = vec![format!("{}/{} running", self.running, self.total)];
        if self.starting > 0 {
            parts.push(format!("{} starting", self.starting));
        }
        if self.finished > 0 {
            parts.push(format!("{} ended", self.finished));
        }
        if !self.gave_up.is_empty() {
            parts.push(format!("gave up on {}", self.gave_up.join(" ")));
        }
        match self.permit {
            Some(_) if self.held => parts.push("held by operator".into()),
            Some(true) => parts.push("permit granted".into()),
            Some(false) => parts.push("permit revoked".into()),
            None => {}
        }
        parts.join(", ")
    }
}

/// The watchdog interval systemd expects for this process: `$WATCHDOG_USEC`, if `$WATCHDOG_PID` is
/// unset or names `pid`.
pub fn watchdog_interval(usec: Option<&str>, watchdog_pid: Option<&str>, pid: u32) -> Option<Duration> {
    if watchdog_pid.is_some_and(|p| p.trim().parse::<u32>().ok() != Some(pid)) {
        return None;
    }
    let us: u64 = usec?.trim().parse().ok().filter(|&us| us > 0)?;
    Some(Duration::from_micros(us))
}

/// Sends the set's notifications to systemd, when they are due.
#[derive(Debug)]
pub struct Notifier {
    socket: Option<(UnixDatagram, String)>,
    /// Feed the watchdog this often (half of systemd's interval).
    feed_every_ns: Option<u64>,
    last_feed_ns: u64,
    ready: bool,
    last_status: String,
}

impl Notifier {
    /// From `$NOTIFY_SOCKET`, `$WATCHDOG_USEC` and `$WATCHDOG_PID`; a socket that cannot be made is
    /// a warning, not a failure (the set runs the same without systemd).
    pub fn from_env() -> Self {
        let var = |k: &str| std::env::var(k).ok();
        let socket = var("NOTIFY_SOCKET").filter(|s| !s.is_empty()).and_then(|addr| {
            UnixDatagram::unbound()
                .map_err(|e| tracing::warn!("sd_notify: no datagram socket: {e}"))
                .ok()
                .map(|s| (s, addr))
        });
        let interval = watchdog_interval(
            var("WATCHDOG_USEC").as_deref(),
            var("WATCHDOG_PID").as_deref(),
            std::process::id(),
        );
        if socket.is_some() {
            tracing::info!(watchdog = ?interval, "sd_notify: notifying systemd");
        }
        Self {
            socket,
            feed_every_ns: interval.map(|d| d.as_nanos() as u64 / 2),
            last_feed_ns: 0,
            ready: false,
            last_status: String::new(),
        }
    }

    /// After each tick of the loop, at machine time `now_ns`: `READY=1` once the set is up,
    /// `STATUS=` when it changed, `WATCHDOG=1` when due (the loop ran, so the supervisor is alive).
    pub fn update(&mut self, now_ns: u64, s: &Supervisor) {
        if self.socket.is_none() {
            return;
        }
        let status = SetStatus::of(s);
        let line = status.line();
        let mut msg = Vec::new();
        if status.up && !self.ready {
            self.ready = true;
            msg.push("READY=1".to_string());
        }
        if line != self.last_status {
            msg.push(format!("STATUS={line}"));
            self.last_status = line;
        }
        if let Some(every) = self.feed_every_ns
            && now_ns.saturating_sub(self.last_feed_ns) >= every
        {
            self.last_feed_ns = now_ns;
            msg.push("WATCHDOG=1".into());
        }
        if !msg.is_empty() {
            self.send(&msg.join("\n"));
        }
    }

    /// The set is being stopped.
    pub fn stopping(&mut self) {
        self.send("STOPPING=1\nSTATUS=stopping the set");
    }

    fn send(&self, text: &str) {
        let Some((socket, addr)) = &self.socket else {
            return;
        };
        let result = match addr.strip_prefix('@') {
            Some(name) => {
                use std::os::linux::net::SocketAddrExt;
                std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes())
                    .and_then(|a| socket.send_to_addr(text.as_bytes(), &a))
            }
            None => socket.send_to(text.as_bytes(), addr),
        };
        if let Err(e) = result {
            tracing::warn!("sd_notify to {addr}: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_watchdog_interval_is_for_this_process_only() {
        assert_eq!(
            watchdog_interval(Some("2000000"), None, 7),
            Some(Duration::from_secs(2))
        );
        assert_eq!(
            watchdog_interval(Some("2000000"), Some("7"), 7),
            Some(Duration::from_secs(2))
        );
        assert_eq!(watchdog_interval(Some("2000000"), Some("8"), 7), None);
        assert_eq!(watchdog_interval(Some("0"), None, 7), None);
        assert_eq!(watchdog_interval(Some("x"), None, 7), None);
        assert_eq!(watchdog_interval(None, None, 7), None);
    }

    #[test]
    fn the_status_line_says_what_is_not_running() {
        let s = SetStatus {
            total: 7,
            running: 5,
            starting: 1,
            finished: 0,
            gave_up: vec!["acq-camera".into()],
            permit: Some(false),
            held: false,
            up: true,
        };
        assert_eq!(
            s.line(),
            "5/7 running, 1 starting, gave up on acq-camera, permit revoked"
        );
        let all = SetStatus {
            running: 7,
            starting: 0,
            gave_up: vec![],
            permit: Some(true),
            ..s
        };
        assert_eq!(all.line(), "7/7 running, permit granted");
        let held = SetStatus {
            permit: Some(false),
            held: true,
            ..all
        };
        assert_eq!(held.line(), "7/7 running, held by operator");
    }
}
