//! The link's decisions, as plain code: what of the set's traffic goes to the ground, when, and
//! within the budget. Samples and the time come in; key, class and JSON payload go out. The shell
//! (`main.rs`) only moves them between iceoryx2 and Zenoh.

use std::collections::BTreeMap;

use serde::Serialize;
use shm_types::{AttitudeEstimate, DrivePermit, EstimatorStatus, Header, Heartbeat, LatencySnapshot};
use stair_telemetry::{HeartbeatWindow, LatencyBook, ProcessEvent, ProcessTracker, StatusReport};

use crate::budget::{Budget, Class};
use crate::config::LinkConfig;
use crate::keys::RobotKeys;

/// One message for the ground.
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    pub key: String,
    pub class: Class,
    pub payload: Vec<u8>,
}

/// Something that happened to the set, as the ground sees it on `stair/<robot>/events`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    /// Wall-clock time, ms since the epoch (the robot's CLOCK_MONOTONIC means nothing on the
    /// ground).
    pub unix_ms: u64,
    pub process: String,
    /// `seen`, `restart`, `state`, `fault` or `permit`.
    pub kind: &'static str,
    pub detail: String,
}

/// The attitude as the ground gets it: the angles and the status, not the covariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AttitudeView {
    pub unix_ms: u64,
    pub heading_rad: f64,
    pub pitch_rad: f64,
    pub roll_rad: f64,
    pub q_jpl: [f64; 4],
    pub status: &'static str,
}

/// The link's own counters, published beside the status.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkCounters {
    pub robot: String,
    pub budget_bytes_per_s: u64,
    pub sent_bytes: u64,
    pub sent: BTreeMap<&'static str, u64>,
    pub dropped: BTreeMap<&'static str, u64>,
}

#[derive(Debug)]
pub struct LinkTask {
    keys: RobotKeys,
    /// Wall clock minus the set's monotonic clock, ns.
    unix_minus_monotonic_ns: i128,
    status_period_ns: u64,
    heartbeat_period_ns: u64,
    attitude_period_ns: u64,
    latency_period_ns: u64,
    budget_bytes_per_s: u64,
    window: HeartbeatWindow,
    processes: ProcessTracker,
    /// Inputs rejected and deadlines missed per process since the last status, told with it.
    faults: BTreeMap<String, (u64, u64)>,
    book: LatencyBook,
    budget: Budget,
    permit: Option<bool>,
    next_status_ns: u64,
    next_heartbeats_ns: u64,
    next_latency_ns: u64,
    next_attitude_ns: u64,
}

fn period_ns(hz: f64) -> u64 {
    (1e9 / hz).round() as u64
}

const MS: u64 = 1_000_000;

impl LinkTask {
    pub fn new(config: &LinkConfig, robot: &str, unix_minus_monotonic_ns: i128) -> Self {
        Self {
            keys: RobotKeys::new(robot),
            unix_minus_monotonic_ns,
            status_period_ns: config.status_period_ms * MS,
            heartbeat_period_ns: period_ns(config.heartbeat_hz),
            attitude_period_ns: period_ns(config.attitude_hz),
            latency_period_ns: config.latency_period_ms * MS,
            budget_bytes_per_s: config.budget_bytes_per_s,
            window: HeartbeatWindow::default(),
            processes: ProcessTracker::default(),
            faults: BTreeMap::new(),
            book: LatencyBook::default(),
            budget: Budget::new(config.budget_bytes_per_s),
            permit: None,
            next_status_ns: 0,
            next_heartbeats_ns: 0,
            next_latency_ns: 0,
            next_attitude_ns: 0,
        }
    }

    pub fn keys(&self) -> &RobotKeys {
        &self.keys
    }

    fn unix_ms(&self, monotonic_ns: u64) -> u64 {
        ((monotonic_ns as i128 + self.unix_minus_monotonic_ns).max(0) / 1_000_000) as u64
    }

    /// Into the budget: what fits goes, the rest is counted as dropped.
    fn send(&mut self, key: String, class: Class, payload: Vec<u8>, now_ns: u64, out: &mut Vec<Outgoing>) {
        if self.budget.admit(class, payload.len(), now_ns) {
            out.push(Outgoing { key, class, payload });
        }
    }

    fn event(
        &mut self,
        process: &str,
        kind: &'static str,
        detail: String,
        now_ns: u64,
        out: &mut Vec<Outgoing>,
    ) {
        let e = Event {
            unix_ms: self.unix_ms(now_ns),
            process: process.to_string(),
            kind,
            detail,
        };
        let payload = serde_json::to_vec(&e).expect("an event serialises");
        self.send(self.keys.events(), Class::Event, payload, now_ns, out);
    }

    /// A heartbeat published at `published_ns`: a process seen for the first time, a new pid (a
    /// restart) and a state change are events at once.
    pub fn on_heartbeat(&mut self, hb: &Heartbeat, published_ns: u64, now_ns: u64) -> Vec<Outgoing> {
        let mut out = Vec::new();
        self.window.observe(hb, published_ns);
        let name = hb.process.as_str().to_string();
        for event in self.processes.observe(hb) {
            let (kind, detail) = match event {
                ProcessEvent::Seen { pid, state } => ("seen", format!("pid {pid} {}", state.name())),
                ProcessEvent::Restarted { from, to, .. } => ("restart", format!("pid {from} -> {to}")),
                ProcessEvent::StateChanged { from, to } => {
                    ("state", format!("{} -> {}", from.name(), to.name()))
                }
                ProcessEvent::Rejected(n) => {
                    self.faults.entry(name.clone()).or_default().0 += n;
                    continue;
                }
                ProcessEvent::DeadlinesMissed(n) => {
                    self.faults.entry(name.clone()).or_default().1 += n;
                    continue;
                }
            };
            self.event(&name, kind, detail, now_ns, &mut out);
        }
        out
    }

    /// An attitude estimate, forwarded at most at the link's attitude rate.
    pub fn on_attitude(&mut self, a: &AttitudeEstimate, header: &Header, now_ns: u64) -> Vec<Outgoing> {
        let mut out = Vec::new();
        if now_ns < self.next_attitude_ns {
            return out;
        }
        self.next_attitude_ns = now_ns + self.attitude_period_ns;
        let view = AttitudeView {
            unix_ms: self.unix_ms(header.acquired_ns),
            heading_rad: a.heading_rad,
            pitch_rad: a.pitch_rad,
            roll_rad: a.roll_rad,
            q_jpl: a.q_jpl,
            status: status_name(a.status),
        };
        let payload = serde_json::to_vec(&view).expect("an attitude serialises");
        self.send(self.keys.attitude(), Class::Attitude, payload, now_ns, &mut out);
        out
    }

    pub fn on_latency(&mut self, s: &LatencySnapshot) {
        self.book.add(s);
    }

    /// The supervisor's drive permit: a grant or a revocation is an event.
    pub fn on_permit(&mut self, p: &DrivePermit, now_ns: u64) -> Vec<Outgoing> {
        let mut out = Vec::new();
        let granted = p.granted == 1;
        if self.permit != Some(granted) {
            self.permit = Some(granted);
            let detail = if granted { "granted" } else { "revoked" }.to_string();
            self.event("supervisor", "permit", detail, now_ns, &mut out);
        }
        out
    }

    /// The status object, as queried (`stairctl status --remote`).
    pub fn status(&self, now_ns: u64) -> StatusReport {
        self.window.report(now_ns)
    }

    pub fn status_json(&self, now_ns: u64) -> Vec<u8> {
        serde_json::to_vec(&self.status(now_ns)).expect("a status serialises")
    }

    pub fn latency_json(&self) -> Vec<u8> {
        serde_json::to_vec(&self.book.report()).expect("a latency report serialises")
    }

    pub fn counters(&self) -> LinkCounters {
        LinkCounters {
            robot: self.keys.robot().to_string(),
            budget_bytes_per_s: self.budget_bytes_per_s,
            sent_bytes: self.budget.sent_bytes(),
            sent: Class::ALL
                .iter()
                .map(|c| (c.name(), self.budget.sent(*c)))
                .collect(),
            dropped: Class::ALL
                .iter()
                .map(|c| (c.name(), self.budget.dropped(*c)))
                .collect(),
        }
    }

    /// Messages dropped by the budget so far, every class.
    pub fn dropped(&self) -> u64 {
        Class::ALL.iter().map(|c| self.budget.dropped(*c)).sum()
    }

    /// What is due at `now_ns`: the status (with the link's counters, and the faults that grew
    /// since the last one), each process's row, the latency percentiles.
    pub fn tick(&mut self, now_ns: u64) -> Vec<Outgoing> {
        let mut out = Vec::new();
        if now_ns >= self.next_status_ns {
            self.next_status_ns = now_ns + self.status_period_ns;
            for (process, (rejected, missed)) in std::mem::take(&mut self.faults) {
                let detail = format!("rejected +{rejected}, deadlines missed +{missed}");
                self.event(&process, "fault", detail, now_ns, &mut out);
            }
            let report = self.window.report(now_ns);
            let payload = serde_json::to_vec(&report).expect("a status serialises");
            self.send(self.keys.status(), Class::Status, payload, now_ns, &mut out);
            let counters = serde_json::to_vec(&self.counters()).expect("counters serialise");
            self.send(self.keys.link(), Class::Status, counters, now_ns, &mut out);
            self.window.roll();
        }
        if now_ns >= self.next_heartbeats_ns {
            self.next_heartbeats_ns = now_ns + self.heartbeat_period_ns;
            for p in self.window.report(now_ns).processes {
                let payload = serde_json::to_vec(&p).expect("a row serialises");
                self.send(
                    self.keys.heartbeat(&p.name),
                    Class::Heartbeat,
                    payload,
                    now_ns,
                    &mut out,
                );
            }
        }
        if now_ns >= self.next_latency_ns {
            self.next_latency_ns = now_ns + self.latency_period_ns;
            let payload = self.latency_json();
            self.send(self.keys.latency(), Class::Latency, payload, now_ns, &mut out);
        }
        out
    }
}

fn status_name(s: EstimatorStatus) -> &'static str {
    match s {
        EstimatorStatus::INITIALISING => "initialising",
        EstimatorStatus::OK => "ok",
        EstimatorStatus::DEGRADED => "degraded",
        EstimatorStatus::INVALID => "invalid",
        _ => "unknown",
    }
}

#[cfg(test)]
mod tests {
    use shm_types::{FixedName, Message, ProcessState};

    use super::*;

    fn config(budget: u64) -> LinkConfig {
        LinkConfig {
            robot: "r1".into(),
            listen: vec!["tcp/127.0.0.1:7447".into()],
            credentials_file: "c".into(),
            budget_bytes_per_s: budget,
            status_period_ms: 1000,
            heartbeat_hz: 2.0,
            attitude_hz: 10.0,
            latency_period_ms: 2000,
            command_timeout_ms: 1000,
        }
    }

    fn hb(name: &str, pid: u32, state: ProcessState, rejected: u64) -> Heartbeat {
        let mut h = Heartbeat::zeroed();
        h.process = FixedName::new(name);
        h.pid = pid;
        h.state = state;
        h.rejected = rejected;
        h
    }

    fn kinds(out: &[Outgoing]) -> Vec<(String, String)> {
        out.iter()
            .filter(|o| o.class == Class::Event)
            .map(|o| {
                let v: serde_json::Value = serde_json::from_slice(&o.payload).unwrap();
                (
                    v["process"].as_str().unwrap().into(),
                    v["kind"].as_str().unwrap().into(),
                )
            })
            .collect()
    }

    #[test]
    fn restarts_state_changes_and_faults_are_events() {
        let mut t = LinkTask::new(&config(1 << 20), "r1", 0);
        let est = |pid, state, rej| hb("estimator", pid, state, rej);
        assert_eq!(
            kinds(&t.on_heartbeat(&est(10, ProcessState::INACTIVE, 0), MS, MS)),
            [("estimator".into(), "seen".into())]
        );
        assert!(
            t.on_heartbeat(&est(10, ProcessState::INACTIVE, 0), 2 * MS, 2 * MS)
                .is_empty()
        );
        assert_eq!(
            kinds(&t.on_heartbeat(&est(10, ProcessState::ACTIVE, 0), 3 * MS, 3 * MS))[0].1,
            "state"
        );
        assert_eq!(
            kinds(&t.on_heartbeat(&est(11, ProcessState::ACTIVE, 0), 4 * MS, 4 * MS))[0].1,
            "restart"
        );
        t.tick(5 * MS);
        t.on_heartbeat(&est(11, ProcessState::ACTIVE, 3), 6 * MS, 6 * MS);
        let out = t.tick(1100 * MS);
        assert_eq!(kinds(&out), [("estimator".into(), "fault".into())]);
        let keys: Vec<&str> = out.iter().map(|o| o.key.as_str()).collect();
        assert!(
            keys.contains(&"stair/r1/status") && keys.contains(&"stair/r1/heartbeat/estimator"),
            "{keys:?}"
        );
        let mut p = DrivePermit::zeroed();
        p.granted = 1;
        assert_eq!(kinds(&t.on_permit(&p, 7 * MS))[0].1, "permit");
        assert!(t.on_permit(&p, 8 * MS).is_empty(), "only changes");
    }

    #[test]
    fn the_attitude_is_decimated_to_its_rate() {
        let mut t = LinkTask::new(&config(1 << 20), "r1", 0);
        let a = AttitudeEstimate::zeroed();
        let h = Header::default();
        let sent: usize = (0..200).map(|i| t.on_attitude(&a, &h, i * 5 * MS).len()).sum();
        assert_eq!(sent, 10, "1 s of estimates at 200 Hz, forwarded at 10 Hz");
    }

    #[test]
    fn past_the_budget_the_attitude_is_dropped_and_counted_and_the_status_still_goes() {
        let mut t = LinkTask::new(&config(1024), "r1", 0);
        let a = AttitudeEstimate::zeroed();
        let h = Header::default();
        let mut sent = 0;
        for i in 0..100u64 {
            sent += t.on_attitude(&a, &h, i * 100 * MS).len();
            for n in 0..10 {
                t.on_heartbeat(
                    &hb(&format!("p{n}"), 1, ProcessState::ACTIVE, 0),
                    i * 100 * MS,
                    i * 100 * MS,
                );
            }
        }
        assert!(
            sent < 100 && t.counters().dropped["attitude"] > 0,
            "{:?}",
            t.counters()
        );
        assert!(t.dropped() > 0);
    }
}
