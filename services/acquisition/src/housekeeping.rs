//! What a process whose loop blocks on a serial line (not on the runtime's WaitSet) must still do:
//! publish its heartbeat and latency snapshots on time, notice a termination request, and mirror
//! its drivers' running totals into the runtime's named counters.

use std::time::Duration;

use stair_runtime::{Runtime, Telemetry, clock};

/// Heartbeat, latency and signal handling for a serial-line process.
#[derive(Debug)]
pub struct Housekeeping<'a> {
    rt: &'a Runtime,
    next_heartbeat_ns: u64,
    next_latency_ns: u64,
    stopping: bool,
}

impl<'a> Housekeeping<'a> {
    pub fn new(rt: &'a Runtime) -> Self {
        let now = clock::monotonic_ns();
        Self {
            rt,
            next_heartbeat_ns: now,
            next_latency_ns: now + rt.options().latency_period.as_nanos() as u64,
            stopping: false,
        }
    }

    /// Publish what is due; `false` once a termination signal arrived (stop the loop).
    pub fn tick(&mut self) -> bool {
        if self.stopping || self.rt.node().wait(Duration::ZERO).is_err() {
            self.stopping = true;
            return false;
        }
        let now = clock::monotonic_ns();
        if now >= self.next_heartbeat_ns {
            self.next_heartbeat_ns = now + self.rt.options().heartbeat_period.as_nanos() as u64;
            if let Err(e) = self.rt.publish_heartbeat() {
                tracing::warn!("heartbeat: {e}");
            }
        }
        if now >= self.next_latency_ns {
            self.next_latency_ns = now + self.rt.options().latency_period.as_nanos() as u64;
            if let Err(e) = self.rt.publish_latency() {
                tracing::warn!("latency snapshot: {e}");
            }
        }
        true
    }

    pub fn stopping(&self) -> bool {
        self.stopping
    }
}

/// Mirrors cumulative totals kept by a library into the runtime's named counters (which add).
#[derive(Debug, Default)]
pub struct CounterMirror {
    last: Vec<(&'static str, u64)>,
}

impl CounterMirror {
    /// Bring counter `name` up to `value` (a total that only grows).
    pub fn set(&mut self, t: &mut Telemetry, name: &'static str, value: u64) {
        let slot = match self.last.iter().position(|(n, _)| *n == name) {
            Some(i) => &mut self.last[i].1,
            None => {
                self.last.push((name, 0));
                &mut self.last.last_mut().expect("just pushed").1
            }
        };
        if value > *slot {
            t.count(name, value - *slot);
            *slot = value;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirror_adds_only_the_growth() {
        let mut t = Telemetry::new("x", 0);
        let mut m = CounterMirror::default();
        m.set(&mut t, "crc_errors", 3);
        m.set(&mut t, "crc_errors", 3);
        m.set(&mut t, "crc_errors", 5);
        assert_eq!(t.counter("crc_errors"), 5);
        m.set(&mut t, "resyncs", 0);
        assert_eq!(t.counter("resyncs"), 0);
    }
}
