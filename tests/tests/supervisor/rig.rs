//! The supervisor test rig: a private namespace, a process set of fake services, the supervisor
//! started on it, and an observer of the set's heartbeats, lifecycle and permit that also speaks
//! for the operator (STOP, CLIMB).

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use shm_types::{
    DrivePermit, EstimatorStatus, FixedName, Heartbeat, LifecycleRequest, LifecycleResponse, Message,
    OperatorCommand, OperatorRequest, OperatorResponse, ProcessState, topics,
};
use stair_runtime::{Publisher, Runtime, Stamp, Subscriber, clock};
use supervisor::shell::procs;
use system_tests::{Namespace, config_dir, eventually};

pub const SUPERVISOR: &str = env!("CARGO_BIN_EXE_test_supervisor");
pub const FAKE: &str = env!("CARGO_BIN_EXE_fake_service");
pub const MS: u64 = 1_000_000;
/// The processes `set_toml` always has.
pub const SET: [&str; 3] = ["estimator", "controller", "worker"];

/// The process set of these tests: a fake estimator (OK `ok_after_ms` after activation), a fake
/// controller, a worker, and `extra` entries; the project's supervisor timing and restart limits.
pub fn set_toml(ok_after_ms: u64, extra: &str) -> String {
    format!(
        r#"
[runtime]
heartbeat_period_ms = 50
latency_snapshot_period_ms = 1000
lock_memory = false

[supervisor]
tick_period_ms = 10
startup_timeout_ms = 3000
node_scan_period_ms = 100
adopt_window_ms = 150
lifecycle_retry_ms = 100
stop_timeout_ms = 2000

[supervisor.restart_limits]
backoff_initial_ms = 20
backoff_max_ms = 2000
max_restarts = 5
window_ms = 60000

[supervisor.drive_chain]
estimator = "estimator"
controller = "controller"
estimator_ok_timeout_ms = 300
estimator_degraded_timeout_ms = 1500
permit_validity_ms = 200
permit_renew_period_ms = 50

[[process]]
name = "estimator"
executable = "{FAKE}"
args = ["--lifecycle", "--attitude", "--ok-after-ms", "{ok_after_ms}"]
restart = "always"
heartbeat_deadline_ms = 150
lifecycle = true

[[process]]
name = "controller"
executable = "{FAKE}"
args = ["--lifecycle"]
restart = "always"
heartbeat_deadline_ms = 150
lifecycle = true

[[process]]
name = "worker"
executable = "{FAKE}"
restart = "always"
heartbeat_deadline_ms = 150
{extra}
"#
    )
}

/// What the observer saw.
#[derive(Debug, Default)]
pub struct Seen {
    /// name -> (published, heartbeat), in arrival order.
    pub heartbeats: BTreeMap<String, Vec<(u64, Heartbeat)>>,
    pub permits: Vec<(u64, DrivePermit)>,
    pub responses: Vec<(u64, LifecycleResponse)>,
    /// The supervisor's lifecycle requests.
    pub requests: Vec<(u64, LifecycleRequest)>,
    /// The supervisor's answers to operators.
    pub operator_answers: Vec<(u64, OperatorResponse)>,
    pub first_ok_attitude: Option<u64>,
}

impl Seen {
    pub fn last(&self, name: &str) -> Option<&Heartbeat> {
        self.heartbeats.get(name)?.last().map(|h| &h.1)
    }

    pub fn pids(&self, name: &str) -> BTreeSet<u32> {
        self.heartbeats
            .get(name)
            .map(|v| v.iter().map(|h| h.1.pid).collect())
            .unwrap_or_default()
    }

    /// First heartbeat of `name` from another pid than `old`, published after `t`.
    pub fn replacement(&self, name: &str, old: u32, t: u64) -> Option<(u64, Heartbeat)> {
        self.heartbeats
            .get(name)?
            .iter()
            .find(|(at, h)| *at > t && h.pid != old)
            .copied()
    }

    pub fn counter(&self, name: &str) -> Option<u64> {
        let hb = self.last("supervisor")?;
        hb.counters
            .iter()
            .find(|c| c.name.as_str() == name)
            .map(|c| c.value)
    }

    pub fn permit_valid(&self) -> bool {
        self.permits
            .last()
            .is_some_and(|(_, p)| p.granted == 1 && p.valid_until_ns > clock::monotonic_ns())
    }

    /// The first lifecycle request for `process` with `command` published after `t`.
    pub fn request(&self, process: &str, command: shm_types::LifecycleCommand, t: u64) -> Option<(u64, u64)> {
        self.requests
            .iter()
            .find(|(at, r)| *at > t && r.target.as_str() == process && r.command == command)
            .map(|(at, r)| (*at, r.request_id))
    }

    /// The answers to the operator's request `request_id`.
    pub fn operator_answers(&self, request_id: u64) -> Vec<OperatorResponse> {
        self.operator_answers
            .iter()
            .filter(|a| a.1.request_id == request_id)
            .map(|a| a.1)
            .collect()
    }

    /// First response of `process` with `state` published after `t`.
    pub fn response(&self, process: &str, state: ProcessState, t: u64) -> Option<u64> {
        self.responses
            .iter()
            .find(|(at, r)| *at > t && r.process.as_str() == process && r.state == state && r.accepted == 1)
            .map(|r| r.0)
    }
}

pub struct Observer {
    pub rt: Runtime,
    pub heartbeats: Subscriber<Heartbeat>,
    pub permits: Subscriber<DrivePermit>,
    pub responses: Subscriber<LifecycleResponse>,
    pub attitude: Subscriber<shm_types::AttitudeEstimate>,
    pub requests: Subscriber<LifecycleRequest>,
    pub operator: Publisher<OperatorRequest>,
    pub operator_answers: Subscriber<OperatorResponse>,
}

/// A supervisor under test, its set, an observer and a private configuration directory.
pub struct Rig {
    pub observer: Option<Observer>,
    pub seen: Seen,
    pub supervisor: Option<usize>,
    pub dir: PathBuf,
    pub log: PathBuf,
    /// Extra environment of every supervisor this rig starts.
    pub env: Vec<(String, String)>,
    // Last: dropping it kills what is left and removes the namespace's shared memory.
    pub ns: Namespace,
}

impl Rig {
    /// Start a supervisor over `processes_toml` and wait until it heartbeats.
    pub fn start(tag: &str, processes_toml: &str) -> Self {
        Self::start_with_env(tag, processes_toml, Vec::new())
    }

    /// [`Rig::start`] with extra environment for the supervisor.
    pub fn start_with_env(tag: &str, processes_toml: &str, env: Vec<(String, String)>) -> Self {
        let ns = Namespace::new(tag);
        let dir = std::env::temp_dir().join(format!("stair-sup-{}", ns.prefix()));
        std::fs::create_dir_all(&dir).unwrap();
        for entry in std::fs::read_dir(config_dir().root()).unwrap() {
            let p = entry.unwrap().path();
            if p.extension().is_some_and(|e| e == "toml") {
                std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
            }
        }
        std::fs::write(dir.join("processes.toml"), processes_toml).unwrap();
        let log = dir.join("supervisor.log");
        let mut rig = Self {
            observer: None,
            seen: Seen::default(),
            supervisor: None,
            dir,
            log,
            env,
            ns,
        };
        rig.start_supervisor();
        assert!(
            eventually(Duration::from_secs(10), || rig.supervisor_node_alive()),
            "the supervisor starts"
        );
        // The supervisor creates the services; the observer only opens them.
        std::thread::sleep(Duration::from_millis(100));
        let rt = Runtime::observer("test-observer", &rig.ns.ipc).unwrap();
        rig.observer = Some(Observer {
            heartbeats: rt.subscriber(&topics::HEARTBEAT, None).unwrap(),
            permits: rt.subscriber(&topics::DRIVE_PERMIT, None).unwrap(),
            responses: rt.subscriber(&topics::LIFECYCLE_RESPONSE, None).unwrap(),
            attitude: rt.subscriber(&topics::ATTITUDE, None).unwrap(),
            requests: rt.subscriber(&topics::LIFECYCLE_REQUEST, None).unwrap(),
            operator: rt.publisher(&topics::OPERATOR_REQUEST).unwrap(),
            operator_answers: rt.subscriber(&topics::OPERATOR_RESPONSE, None).unwrap(),
            rt,
        });
        assert!(rig.wait(Duration::from_secs(5), |s| s.last("supervisor").is_some()));
        rig
    }

    pub fn start_supervisor(&mut self) {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.log)
            .unwrap();
        let mut cmd = self.ns.command(SUPERVISOR);
        cmd.env("STAIR_CONFIG_DIR", &self.dir)
            .env("STAIR_LOG", "info")
            .envs(self.env.iter().map(|(k, v)| (k, v)))
            .stdout(log.try_clone().unwrap())
            .stderr(log);
        self.supervisor = Some(self.ns.spawn(cmd));
    }

    pub fn supervisor_node_alive(&self) -> bool {
        let cfg = stair_runtime::iceoryx::iceoryx2_config(&self.ns.ipc).unwrap();
        let mut alive = false;
        Node::<ipc::Service>::list(&cfg, |s| {
            if let NodeState::Alive(v) = s {
                alive |= v
                    .details()
                    .as_ref()
                    .is_some_and(|d| d.name().as_str() == "supervisor");
            }
            CallbackProgression::Continue
        })
        .unwrap();
        alive
    }

    /// Take in everything the observer's subscribers hold.
    pub fn pump(&mut self) {
        let Some(o) = &self.observer else { return };
        while let Some(h) = o.heartbeats.receive().unwrap() {
            let e = (h.header().published_ns, *h);
            self.seen
                .heartbeats
                .entry(h.process.as_str().to_string())
                .or_default()
                .push(e);
        }
        while let Some(p) = o.permits.receive().unwrap() {
            self.seen.permits.push((p.header().published_ns, *p));
        }
        while let Some(r) = o.responses.receive().unwrap() {
            self.seen.responses.push((r.header().published_ns, *r));
        }
        while let Some(r) = o.requests.receive().unwrap() {
            self.seen.requests.push((r.header().published_ns, *r));
        }
        while let Some(a) = o.operator_answers.receive().unwrap() {
            self.seen.operator_answers.push((a.header().published_ns, *a));
        }
        while let Some(a) = o.attitude.receive().unwrap() {
            if a.status == EstimatorStatus::OK && self.seen.first_ok_attitude.is_none() {
                self.seen.first_ok_attitude = Some(a.header().published_ns);
            }
        }
    }

    /// Publish an operator's request, as the ground-station link or a tool does; returns when.
    pub fn operator(&self, request_id: u64, command: OperatorCommand) -> u64 {
        let mut r = OperatorRequest::zeroed();
        r.request_id = request_id;
        r.origin = FixedName::new("system-test");
        r.command = command;
        let now = clock::monotonic_ns();
        let o = self.observer.as_ref().expect("observing");
        o.operator.send(Stamp::sensor(now), &r).unwrap();
        now
    }

    /// Observe until `cond` holds or `timeout` passes.
    pub fn wait(&mut self, timeout: Duration, mut cond: impl FnMut(&Seen) -> bool) -> bool {
        let end = std::time::Instant::now() + timeout;
        loop {
            self.pump();
            if cond(&self.seen) {
                return true;
            }
            if std::time::Instant::now() > end {
                return false;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Observe for `d`.
    pub fn watch_for(&mut self, d: Duration) {
        self.wait(d, |_| false);
    }

    /// The permit is granted and every process of the test set heartbeats: the permit needs only
    /// the estimator and the controller, so the worker may come up after it.
    pub fn wait_chain_up(&mut self) {
        assert!(
            self.wait(Duration::from_secs(10), |s| {
                s.permit_valid() && SET.iter().all(|n| s.last(n).is_some())
            }),
            "the chain comes up, the permit is granted and the set heartbeats\n{}",
            self.log_text()
        );
    }

    pub fn pid(&self, name: &str) -> u32 {
        self.seen.last(name).expect("heartbeating").pid
    }

    /// Processes of this namespace running under `name` (from their environment).
    pub fn instances(&self, name: &str) -> Vec<u32> {
        procs::scan_environments(self.ns.prefix(), &[name])
            .remove(name)
            .unwrap_or_default()
    }

    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// SIGKILL `name` and wait for its replacement: kill -> first heartbeat of the new instance,
    /// and kill -> the new instance's runtime start, ns.
    pub fn kill_and_time_restart(&mut self, name: &str) -> (u64, u64) {
        let old = self.pid(name);
        let t0 = clock::monotonic_ns();
        assert!(procs::signal(old, libc::SIGKILL));
        assert!(
            self.wait(Duration::from_secs(3), |s| s.replacement(name, old, t0).is_some()),
            "{name} restarted\n{}",
            self.log_text()
        );
        let (at, hb) = self.seen.replacement(name, old, t0).unwrap();
        (at - t0, hb.started_ns.saturating_sub(t0))
    }

    /// Stop the set through the supervisor (SIGTERM) and check that it exits cleanly and leaves
    /// no process and no shared memory but iceoryx2's one management segment behind.
    pub fn finish(mut self) {
        self.observer = None;
        let sup = self.supervisor.take().expect("a supervisor runs");
        self.ns.signal(sup, libc::SIGTERM);
        let (_, _, code) = self
            .ns
            .wait(sup, Duration::from_secs(10))
            .expect("the supervisor stops the set and exits");
        assert_eq!(code, Some(0), "{}", self.log_text());
        for name in ["estimator", "controller", "worker"] {
            assert!(self.instances(name).is_empty(), "{name} still runs");
        }
        let left: Vec<_> = self
            .ns
            .shm_files()
            .into_iter()
            .filter(|p| !p.to_string_lossy().ends_with("global_mgmt"))
            .collect();
        assert!(
            left.is_empty(),
            "stale shared memory: {left:?}\n{}",
            self.log_text()
        );
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        self.observer = None;
        if let Some(sup) = self.supervisor.take() {
            self.ns.signal(sup, libc::SIGTERM);
            let _ = self.ns.wait(sup, Duration::from_secs(5));
        }
        // Whatever a killed supervisor left running.
        let all = procs::scan_environments(
            self.ns.prefix(),
            &[
                "estimator",
                "controller",
                "worker",
                "crasher",
                "finisher",
                "missing",
            ],
        );
        for pid in all.values().flatten() {
            procs::signal(*pid, libc::SIGKILL);
        }
        eventually(Duration::from_secs(2), || {
            all.values().flatten().all(|p| !procs::is_alive(*p))
        });
        if std::thread::panicking() {
            eprintln!("--- supervisor log ---\n{}", self.log_text());
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

pub fn ms(ns: u64) -> f64 {
    ns as f64 / 1e6
}
