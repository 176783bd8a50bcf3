//! The status of every process of the set, from its heartbeats over a window.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use shm_types::{Heartbeat, SourceId};

/// One process as the heartbeats of a window show it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessStatus {
    pub name: String,
    pub pid: u32,
    pub cores: Vec<usize>,
    pub state: String,
    /// Restarts the supervisor reports for it (`restart:<name>` counters of its heartbeat).
    pub restarts: u64,
    pub heartbeat_age_ms: f64,
    pub rate_in_hz: f64,
    pub rate_out_hz: f64,
    pub rejected: u64,
    pub deadline_misses: u64,
    pub counters: BTreeMap<String, u64>,
    /// Samples this process's subscribers lost, by topic and publisher.
    pub losses: Vec<Loss>,
}

/// The samples one process lost of one topic from one publisher.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Loss {
    pub topic: String,
    /// The publishing process's name (`#` and the source id in hex when no heartbeat names it).
    pub publisher: String,
    pub lost: u64,
}

/// The object `stairctl status --json` prints and the link serves at `stair/<robot>/status`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StatusReport {
    pub processes: Vec<ProcessStatus>,
}

/// Per process: the first and the last heartbeat of a window, with their publish times (rates
/// need two).
#[derive(Debug, Clone, Default)]
pub struct HeartbeatWindow {
    seen: BTreeMap<String, Seen>,
}

#[derive(Debug, Clone, Copy)]
struct Seen {
    first: Heartbeat,
    first_ns: u64,
    last: Heartbeat,
    last_ns: u64,
}

impl HeartbeatWindow {
    /// A heartbeat published at `published_ns`.
    pub fn observe(&mut self, hb: &Heartbeat, published_ns: u64) {
        self.seen
            .entry(hb.process.as_str().to_string())
            .and_modify(|s| (s.last, s.last_ns) = (*hb, published_ns))
            .or_insert(Seen {
                first: *hb,
                first_ns: published_ns,
                last: *hb,
                last_ns: published_ns,
            });
    }

    pub fn is_empty(&self) -> bool {
        self.seen.is_empty()
    }

    /// Keep what `newer` saw of each process, and what only this window saw of the others: a
    /// process that fell silent keeps its last row, its heartbeat age growing.
    pub fn update(&mut self, newer: HeartbeatWindow) {
        self.seen.extend(newer.seen);
    }

    /// Start a new window that begins with each process's last heartbeat (rolling rates).
    pub fn roll(&mut self) {
        for s in self.seen.values_mut() {
            (s.first, s.first_ns) = (s.last, s.last_ns);
        }
    }

    /// The status at `now_ns` (CLOCK_MONOTONIC).
    pub fn report(&self, now_ns: u64) -> StatusReport {
        let restarts = self.supervisor_restarts();
        let names: BTreeMap<u32, String> = self.seen.keys().map(|n| (SourceId::of(n).0, n.clone())).collect();
        let processes = self
            .seen
            .iter()
            .map(|(name, s)| {
                let dt = s.last_ns.saturating_sub(s.first_ns) as f64 / 1e9;
                let rate = |a: u64, b: u64| {
                    if dt > 0.0 {
                        b.saturating_sub(a) as f64 / dt
                    } else {
                        0.0
                    }
                };
                let last = &s.last;
                ProcessStatus {
                    name: name.clone(),
                    pid: last.pid,
                    cores: (0..64).filter(|c| last.core_mask & (1 << c) != 0).collect(),
                    state: last.state.name().to_string(),
                    restarts: restarts.get(name).copied().unwrap_or(0),
                    heartbeat_age_ms: now_ns.saturating_sub(s.last_ns) as f64 / 1e6,
                    rate_in_hz: rate(s.first.samples_in, last.samples_in),
                    rate_out_hz: rate(s.first.samples_out, last.samples_out),
                    rejected: last.rejected,
                    deadline_misses: last.deadline_misses,
                    counters: last
                        .counters
                        .iter()
                        .filter(|c| !c.name.is_empty())
                        .map(|c| (c.name.as_str().to_string(), c.value))
                        .collect(),
                    losses: losses(last, &names),
                }
            })
            .collect();
        StatusReport { processes }
    }

    /// The supervisor reports restarts as counters named `restart:<process>` in its own heartbeat.
    fn supervisor_restarts(&self) -> BTreeMap<String, u64> {
        self.seen
            .get("supervisor")
            .map(|s| {
                s.last
                    .counters
                    .iter()
                    .filter_map(|c| Some((c.name.as_str().strip_prefix("restart:")?.to_string(), c.value)))
                    .collect()
            })
            .unwrap_or_default()
    }
}

/// The losses a heartbeat reports, the publishers named after the processes seen.
fn losses(hb: &Heartbeat, names: &BTreeMap<u32, String>) -> Vec<Loss> {
    let mut rows: Vec<Loss> = hb
        .losses
        .iter()
        .filter(|l| !l.topic.is_empty())
        .map(|l| Loss {
            topic: l.topic.as_str().to_string(),
            publisher: names
                .get(&l.source.0)
                .cloned()
                .unwrap_or_else(|| format!("#{:08x}", l.source.0)),
            lost: l.lost,
        })
        .collect();
    // Pairs beyond the heartbeat's table are only in the total; show them as such, not as nothing.
    let total = hb.counter("samples_lost");
    let listed: u64 = rows.iter().map(|l| l.lost).sum();
    if total > listed {
        rows.push(Loss {
            topic: "(other)".into(),
            publisher: "(other)".into(),
            lost: total - listed,
        });
    }
    rows
}

#[cfg(test)]
mod tests {
    use shm_types::{FixedName, Message, NamedCounter, ProcessState, PublisherLoss};

    use super::*;

    fn heartbeat(name: &str, samples_in: u64, counters: &[(&str, u64)]) -> Heartbeat {
        let mut hb = Heartbeat::zeroed();
        hb.process = FixedName::new(name);
        hb.pid = 7;
        hb.state = ProcessState::ACTIVE;
        hb.core_mask = 0b10;
        hb.samples_in = samples_in;
        for (slot, (n, v)) in hb.counters.iter_mut().zip(counters) {
            *slot = NamedCounter {
                name: FixedName::new(n),
                value: *v,
            };
        }
        hb
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn rates_restarts_and_losses_come_from_the_window() {
        let mut w = HeartbeatWindow::default();
        w.observe(&heartbeat("estimator", 100, &[]), 1000 * MS);
        let mut last = heartbeat("estimator", 300, &[("samples_lost", 5)]);
        last.losses[0] = PublisherLoss {
            topic: FixedName::new("sensors/gyro"),
            source: SourceId::of("acq-can"),
            _reserved: 0,
            lost: 3,
        };
        w.observe(&last, 1200 * MS);
        w.observe(&heartbeat("acq-can", 0, &[]), 1200 * MS);
        w.observe(
            &heartbeat("supervisor", 0, &[("restart:estimator", 2)]),
            1250 * MS,
        );
        let report = w.report(1300 * MS);
        let est = report.processes.iter().find(|p| p.name == "estimator").unwrap();
        assert_eq!(est.rate_in_hz, 1000.0, "200 samples in 200 ms");
        assert_eq!(est.restarts, 2);
        assert_eq!(est.cores, [1]);
        assert_eq!(est.state, "active");
        assert!((est.heartbeat_age_ms - 100.0).abs() < 1e-9);
        assert_eq!(
            est.losses,
            [
                Loss {
                    topic: "sensors/gyro".into(),
                    publisher: "acq-can".into(),
                    lost: 3
                },
                Loss {
                    topic: "(other)".into(),
                    publisher: "(other)".into(),
                    lost: 2
                }
            ]
        );
    }

    #[test]
    fn the_report_reads_back_from_its_json() {
        let mut w = HeartbeatWindow::default();
        w.observe(&heartbeat("controller", 1, &[("phase", 3)]), MS);
        let report = w.report(2 * MS);
        let json = serde_json::to_string(&report).unwrap();
        assert!(
            json.starts_with("{\"processes\":[{\"name\":\"controller\""),
            "{json}"
        );
        assert_eq!(serde_json::from_str::<StatusReport>(&json).unwrap(), report);
    }

    #[test]
    fn a_silent_process_keeps_its_last_row_when_windows_are_merged() {
        let mut all = HeartbeatWindow::default();
        all.observe(&heartbeat("perception", 1, &[]), MS);
        let mut newer = HeartbeatWindow::default();
        newer.observe(&heartbeat("estimator", 1, &[]), 5 * MS);
        all.update(newer);
        let names: Vec<String> = all.report(6 * MS).processes.into_iter().map(|p| p.name).collect();
        assert_eq!(names, ["estimator", "perception"]);
    }
}
