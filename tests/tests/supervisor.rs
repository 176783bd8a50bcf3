//! The supervisor against real processes (`fake_service`): restarts after SIGKILL within 500 ms,
//! hang detection of a SIGSTOPped process through its heartbeat deadline, the restart limit, the
//! estimator -> controller lifecycle and the drive permit, and adoption of a running set by a
//! restarted supervisor. Every test ends by stopping the set and checking that nothing is left.
//!
//! Run with `--nocapture` to see the measured latencies.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use shm_types::{
    DrivePermit, EstimatorCheckpoint, EstimatorStatus, Header, Heartbeat, LifecycleResponse, ProcessState,
    TrackCommand, topics,
};
use stair_runtime::{Runtime, Subscriber, clock};
use supervisor::shell::procs;
use system_tests::{Namespace, config_dir, eventually};

const SUPERVISOR: &str = env!("CARGO_BIN_EXE_test_supervisor");
const FAKE: &str = env!("CARGO_BIN_EXE_fake_service");
const MS: u64 = 1_000_000;

/// The process set of these tests: a fake estimator (OK `ok_after_ms` after activation), a fake
/// controller, a worker, and `extra` entries; the project's supervisor timing and restart limits.
fn set_toml(ok_after_ms: u64, extra: &str) -> String {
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
struct Seen {
    /// name -> (published, heartbeat), in arrival order.
    heartbeats: BTreeMap<String, Vec<(u64, Heartbeat)>>,
    permits: Vec<(u64, DrivePermit)>,
    responses: Vec<(u64, LifecycleResponse)>,
    first_ok_attitude: Option<u64>,
}

impl Seen {
    fn last(&self, name: &str) -> Option<&Heartbeat> {
        self.heartbeats.get(name)?.last().map(|h| &h.1)
    }

    fn pids(&self, name: &str) -> BTreeSet<u32> {
        self.heartbeats
            .get(name)
            .map(|v| v.iter().map(|h| h.1.pid).collect())
            .unwrap_or_default()
    }

    /// First heartbeat of `name` from another pid than `old`, published after `t`.
    fn replacement(&self, name: &str, old: u32, t: u64) -> Option<(u64, Heartbeat)> {
        self.heartbeats
            .get(name)?
            .iter()
            .find(|(at, h)| *at > t && h.pid != old)
            .copied()
    }

    fn counter(&self, name: &str) -> Option<u64> {
        let hb = self.last("supervisor")?;
        hb.counters
            .iter()
            .find(|c| c.name.as_str() == name)
            .map(|c| c.value)
    }

    fn permit_valid(&self) -> bool {
        self.permits
            .last()
            .is_some_and(|(_, p)| p.granted == 1 && p.valid_until_ns > clock::monotonic_ns())
    }

    /// First response of `process` with `state` published after `t`.
    fn response(&self, process: &str, state: ProcessState, t: u64) -> Option<u64> {
        self.responses
            .iter()
            .find(|(at, r)| *at > t && r.process.as_str() == process && r.state == state && r.accepted == 1)
            .map(|r| r.0)
    }
}

struct Observer {
    rt: Runtime,
    heartbeats: Subscriber<Heartbeat>,
    permits: Subscriber<DrivePermit>,
    responses: Subscriber<LifecycleResponse>,
    attitude: Subscriber<shm_types::AttitudeEstimate>,
}

/// A supervisor under test, its set, an observer and a private configuration directory.
struct Rig {
    observer: Option<Observer>,
    seen: Seen,
    supervisor: Option<usize>,
    dir: PathBuf,
    log: PathBuf,
    // Last: dropping it kills what is left and removes the namespace's shared memory.
    ns: Namespace,
}

impl Rig {
    /// Start a supervisor over `processes_toml` and wait until it heartbeats.
    fn start(tag: &str, processes_toml: &str) -> Self {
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
            rt,
        });
        assert!(rig.wait(Duration::from_secs(5), |s| s.last("supervisor").is_some()));
        rig
    }

    fn start_supervisor(&mut self) {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.log)
            .unwrap();
        let mut cmd = self.ns.command(SUPERVISOR);
        cmd.env("STAIR_CONFIG_DIR", &self.dir)
            .env("STAIR_LOG", "info")
            .stdout(log.try_clone().unwrap())
            .stderr(log);
        self.supervisor = Some(self.ns.spawn(cmd));
    }

    fn supervisor_node_alive(&self) -> bool {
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
    fn pump(&mut self) {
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
        while let Some(a) = o.attitude.receive().unwrap() {
            if a.status == EstimatorStatus::OK && self.seen.first_ok_attitude.is_none() {
                self.seen.first_ok_attitude = Some(a.header().published_ns);
            }
        }
    }

    /// Observe until `cond` holds or `timeout` passes.
    fn wait(&mut self, timeout: Duration, mut cond: impl FnMut(&Seen) -> bool) -> bool {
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
    fn watch_for(&mut self, d: Duration) {
        self.wait(d, |_| false);
    }

    fn wait_chain_up(&mut self) {
        assert!(
            self.wait(Duration::from_secs(10), Seen::permit_valid),
            "the chain comes up and the permit is granted\n{}",
            self.log_text()
        );
    }

    fn pid(&self, name: &str) -> u32 {
        self.seen.last(name).expect("heartbeating").pid
    }

    /// Processes of this namespace running under `name` (from their environment).
    fn instances(&self, name: &str) -> Vec<u32> {
        procs::scan_environments(self.ns.prefix(), &[name])
            .remove(name)
            .unwrap_or_default()
    }

    fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// SIGKILL `name` and wait for its replacement: kill -> first heartbeat of the new instance,
    /// and kill -> the new instance's runtime start, ns.
    fn kill_and_time_restart(&mut self, name: &str) -> (u64, u64) {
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
    fn finish(mut self) {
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

fn ms(ns: u64) -> f64 {
    ns as f64 / 1e6
}

#[test]
fn a_killed_process_is_restarted_within_500_ms() {
    let mut rig = Rig::start("kill", &set_toml(0, ""));
    rig.wait_chain_up();
    let mut heartbeat_ms = Vec::new();
    for round in 0..3 {
        for name in ["worker", "controller", "estimator"] {
            let (to_heartbeat, to_start) = rig.kill_and_time_restart(name);
            eprintln!(
                "restart {round} of {name}: kill -> runtime start {:.1} ms, -> first heartbeat {:.1} ms",
                ms(to_start),
                ms(to_heartbeat)
            );
            assert!(to_heartbeat < 500 * MS, "{name}: {:.1} ms", ms(to_heartbeat));
            heartbeat_ms.push(ms(to_heartbeat));
            rig.wait_chain_up();
        }
    }
    heartbeat_ms.sort_by(f64::total_cmp);
    eprintln!(
        "kill -> first heartbeat of the new instance over {} restarts: median {:.1} ms, max {:.1} ms",
        heartbeat_ms.len(),
        heartbeat_ms[heartbeat_ms.len() / 2],
        heartbeat_ms[heartbeat_ms.len() - 1]
    );
    // The counters reach the tools with the supervisor's next heartbeats; give a loaded machine time.
    assert!(rig.wait(Duration::from_secs(3), |s| {
        ["worker", "controller", "estimator"]
            .iter()
            .all(|n| s.counter(&format!("restart:{n}")) == Some(3))
    }));
    rig.finish();
}

#[test]
fn a_stopped_process_is_detected_by_its_heartbeat_deadline_and_restarted() {
    let mut rig = Rig::start("stop", &set_toml(0, ""));
    assert!(rig.wait(Duration::from_secs(5), |s| s.last("worker").is_some()));
    let old = rig.pid("worker");
    let t0 = clock::monotonic_ns();
    assert!(procs::signal(old, libc::SIGSTOP));
    assert!(rig.wait(Duration::from_secs(3), |s| {
        s.replacement("worker", old, t0).is_some()
    }));
    let detected = rig.seen.replacement("worker", old, t0).unwrap().0 - t0;
    eprintln!(
        "SIGSTOP -> new instance heartbeating: {:.1} ms (deadline 150 ms)",
        ms(detected)
    );
    // Detected through the deadline (150 ms after the last heartbeat, at most 50 ms before the
    // stop), not through an exit: a stopped process never exits.
    assert!(detected >= 100 * MS, "{:.1} ms", ms(detected));
    assert!(detected < 700 * MS, "{:.1} ms", ms(detected));
    assert!(!procs::is_alive(old), "the stopped instance was killed");
    assert_eq!(rig.instances("worker").len(), 1);
    assert!(rig.log_text().contains("hung"));
    rig.finish();
}

/// A stop shorter than the heartbeat deadline is no hang: after SIGCONT the same instance carries
/// on (the runtime resumes an interrupted wait).
#[test]
fn a_process_stopped_shorter_than_its_deadline_resumes_after_sigcont() {
    let mut rig = Rig::start("cont", &set_toml(0, ""));
    assert!(rig.wait(Duration::from_secs(5), |s| s.last("worker").is_some()));
    let pid = rig.pid("worker");
    assert!(procs::signal(pid, libc::SIGSTOP));
    std::thread::sleep(Duration::from_millis(30));
    assert!(procs::signal(pid, libc::SIGCONT));
    rig.watch_for(Duration::from_millis(500));
    assert_eq!(rig.pid("worker"), pid, "the same instance heartbeats");
    assert_eq!(rig.seen.counter("restart:worker"), Some(0));
    rig.finish();
}

#[test]
fn the_restart_limit_is_honoured() {
    let limits = "restart_limits = { backoff_initial_ms = 10, backoff_max_ms = 40, max_restarts = 2, window_ms = 10000 }";
    let extra = format!(
        r#"
[[process]]
name = "crasher"
executable = "{FAKE}"
args = ["--exit-after-ms", "100", "--exit-code", "3"]
restart = "on-failure"
heartbeat_deadline_ms = 150
{limits}

[[process]]
name = "finisher"
executable = "{FAKE}"
args = ["--exit-after-ms", "100"]
restart = "on-failure"
heartbeat_deadline_ms = 150
{limits}

[[process]]
name = "missing"
executable = "/nonexistent/fake_service"
restart = "always"
heartbeat_deadline_ms = 150
{limits}
"#
    );
    let mut rig = Rig::start("limit", &set_toml(0, &extra));
    assert!(
        rig.wait(Duration::from_secs(5), |s| s.counter("gave_up") == Some(2)),
        "{}",
        rig.log_text()
    );
    rig.watch_for(Duration::from_millis(400));
    let s = &rig.seen;
    assert_eq!(s.pids("crasher").len(), 3, "started once and restarted twice");
    assert_eq!(s.counter("restart:crasher"), Some(2));
    assert_eq!(s.counter("restart:missing"), Some(2));
    assert_eq!(
        s.pids("finisher").len(),
        1,
        "a clean exit is not restarted under on-failure"
    );
    assert_eq!(s.counter("restart:finisher"), Some(0));
    assert_eq!(s.counter("gave_up"), Some(2));
    assert_eq!(s.last("supervisor").unwrap().state, ProcessState::DEGRADED);
    assert!(s.permit_valid(), "the chain is not affected");
    rig.finish();
}

#[test]
fn the_controller_is_activated_only_after_the_estimator_is_ok() {
    let mut rig = Rig::start("order", &set_toml(400, ""));
    // The supervisor created the services: control/tracks allows exactly one publisher, and the
    // checkpoint blackboard exists with a zeroed entry for the estimator to open.
    let node = rig.observer.as_ref().unwrap().rt.node();
    let tracks = node
        .service_builder(&topics::TRACK_COMMAND.name.try_into().unwrap())
        .publish_subscribe::<TrackCommand>()
        .user_header::<Header>()
        .open()
        .unwrap();
    assert_eq!(tracks.static_config().max_publishers(), 1);
    let checkpoint = node
        .service_builder(&topics::ESTIMATOR_CHECKPOINT.try_into().unwrap())
        .blackboard_opener::<u64>()
        .open()
        .unwrap();
    let reader = checkpoint.reader_builder().create().unwrap();
    assert_eq!(
        reader.entry::<EstimatorCheckpoint>(&0).unwrap().get().valid_at_ns,
        0
    );
    drop((reader, checkpoint, tracks));

    rig.wait_chain_up();
    let s = &rig.seen;
    let estimator_active = s
        .response("estimator", ProcessState::ACTIVE, 0)
        .expect("estimator activated");
    let controller_configured = s
        .response("controller", ProcessState::INACTIVE, 0)
        .expect("controller configured");
    let ok = s.first_ok_attitude.expect("an OK attitude");
    let controller_active = s
        .response("controller", ProcessState::ACTIVE, 0)
        .expect("controller activated");
    let granted = s.permits.iter().find(|p| p.1.granted == 1).unwrap().0;
    eprintln!(
        "estimator active -> OK {:.1} ms -> controller active {:.1} ms -> permit {:.1} ms",
        ms(ok - estimator_active),
        ms(controller_active - ok),
        ms(granted - controller_active)
    );
    assert!(controller_configured < ok, "configured early, activated late");
    assert!(ok - estimator_active >= 400 * MS);
    assert!(
        controller_active > ok,
        "the controller is activated only after the estimator is OK"
    );
    assert!(
        granted > controller_active,
        "the permit follows the controller's activation"
    );
    assert!(
        s.permits
            .iter()
            .filter(|p| p.0 < controller_active)
            .all(|p| p.1.granted == 0)
    );
    rig.finish();
}

#[test]
fn killing_the_estimator_revokes_the_permit_and_deactivates_the_controller_then_both_come_back() {
    let mut rig = Rig::start("chain", &set_toml(100, ""));
    rig.wait_chain_up();
    let controller = rig.pid("controller");
    let estimator = rig.pid("estimator");
    let t0 = clock::monotonic_ns();
    assert!(procs::signal(estimator, libc::SIGKILL));
    assert!(rig.wait(Duration::from_secs(2), |s| {
        s.permits.iter().any(|p| p.0 > t0 && p.1.granted == 0)
    }));
    let revoked = rig
        .seen
        .permits
        .iter()
        .find(|p| p.0 > t0 && p.1.granted == 0)
        .unwrap()
        .0;
    assert!(
        rig.wait(Duration::from_secs(5), |s| {
            s.response("controller", ProcessState::ACTIVE, t0).is_some() && s.permit_valid()
        }),
        "{}",
        rig.log_text()
    );
    let s = &rig.seen;
    let deactivated = s
        .response("controller", ProcessState::INACTIVE, t0)
        .expect("controller deactivated");
    let estimator_back = s
        .response("estimator", ProcessState::ACTIVE, t0)
        .expect("estimator active again");
    let reactivated = s.response("controller", ProcessState::ACTIVE, t0).unwrap();
    let granted = s.permits.iter().find(|p| p.0 > t0 && p.1.granted == 1).unwrap().0;
    eprintln!(
        "estimator SIGKILL -> permit revoked {:.1} ms, controller inactive {:.1} ms, estimator active \
         again {:.1} ms, controller active {:.1} ms, permit granted {:.1} ms",
        ms(revoked - t0),
        ms(deactivated - t0),
        ms(estimator_back - t0),
        ms(reactivated - t0),
        ms(granted - t0)
    );
    assert!(
        revoked - t0 < 100 * MS,
        "revoked at once: {:.1} ms",
        ms(revoked - t0)
    );
    assert!(deactivated < estimator_back && estimator_back < reactivated && reactivated < granted);
    assert_ne!(rig.pid("estimator"), estimator);
    assert_eq!(
        rig.pid("controller"),
        controller,
        "the controller was not restarted"
    );
    rig.finish();
}

#[test]
fn a_restarted_supervisor_adopts_the_running_set() {
    let mut rig = Rig::start("adopt", &set_toml(0, ""));
    rig.wait_chain_up();
    let names = ["estimator", "controller", "worker"];
    let before: Vec<u32> = names.iter().map(|n| rig.pid(n)).collect();
    // While a supervisor is alive, a second one refuses to start.
    let mut second = rig.ns.command(SUPERVISOR);
    second.env("STAIR_CONFIG_DIR", &rig.dir);
    let second = rig.ns.spawn(second);
    let (_, err, code) = rig
        .ns
        .wait(second, Duration::from_secs(10))
        .expect("refuses and exits");
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("another supervisor"), "{err}");
    let sup = rig.supervisor.take().unwrap();
    rig.ns.signal(sup, libc::SIGKILL);
    rig.ns
        .wait(sup, Duration::from_secs(5))
        .expect("the supervisor is dead");
    let t_dead = clock::monotonic_ns();
    rig.watch_for(Duration::from_millis(400));
    for (n, pid) in names.iter().zip(&before) {
        let last = rig.seen.heartbeats[*n].last().unwrap();
        assert!(
            last.0 > t_dead && last.1.pid == *pid,
            "{n} survived the supervisor"
        );
    }
    assert!(
        !rig.seen.permit_valid(),
        "without a supervisor the permit expires"
    );

    rig.start_supervisor();
    let t_restart = clock::monotonic_ns();
    rig.wait_chain_up();
    eprintln!(
        "supervisor restarted -> permit granted again {:.1} ms",
        ms(rig.seen.permits.last().unwrap().0 - t_restart)
    );
    rig.watch_for(Duration::from_millis(500));
    for (n, pid) in names.iter().zip(&before) {
        assert_eq!(rig.pid(n), *pid, "{n} adopted, not restarted");
        assert_eq!(rig.instances(n), [*pid], "{n}: no duplicate");
        assert_eq!(rig.seen.counter(&format!("restart:{n}")), Some(0));
    }
    assert_eq!(rig.seen.counter("adopted"), Some(3));

    // An adopted process is not the new supervisor's child: its death is seen all the same.
    let (to_heartbeat, _) = rig.kill_and_time_restart("worker");
    eprintln!(
        "adopted worker SIGKILL -> new instance heartbeating {:.1} ms",
        ms(to_heartbeat)
    );
    assert!(to_heartbeat < 500 * MS);
    rig.finish();
}

/// The supervisor's own wait loop ends only on SIGINT/SIGTERM: stopping and continuing it (a
/// debugger, `stairctl fault stop supervisor`) does not stop the set.
#[test]
fn a_stopped_and_continued_supervisor_carries_on() {
    let mut rig = Rig::start("supcont", &set_toml(0, ""));
    rig.wait_chain_up();
    let sup = rig.supervisor.unwrap();
    let before: Vec<u32> = ["estimator", "controller", "worker"]
        .iter()
        .map(|n| rig.pid(n))
        .collect();
    for _ in 0..3 {
        rig.ns.signal(sup, libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(50));
        rig.ns.signal(sup, libc::SIGCONT);
        rig.watch_for(Duration::from_millis(100));
    }
    let t = clock::monotonic_ns();
    rig.wait_chain_up();
    assert!(rig.wait(Duration::from_secs(1), |s| {
        s.heartbeats
            .get("supervisor")
            .is_some_and(|v| v.last().unwrap().0 > t)
    }));
    assert!(
        rig.ns.child(sup).try_wait().unwrap().is_none(),
        "the supervisor still runs"
    );
    let after: Vec<u32> = ["estimator", "controller", "worker"]
        .iter()
        .map(|n| rig.pid(n))
        .collect();
    assert_eq!(before, after);
    rig.finish();
}

#[test]
fn the_test_config_is_a_valid_process_set() {
    let set: stair_config::processes::ProcessSet =
        stair_config::parse(Path::new("processes.toml"), &set_toml(0, "")).unwrap();
    assert_eq!(set.processes.len(), 3);
}
