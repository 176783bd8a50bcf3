//! The supervisor against real processes (`fake_service`): restarts after SIGKILL within 500 ms,
//! hang detection of a SIGSTOPped process through its heartbeat deadline, the restart limit, the
//! estimator -> controller lifecycle and the drive permit, the operator's STOP and CLIMB, and
//! adoption of a running set by a restarted supervisor. Every test ends by stopping the set and checking that nothing is left.
//!
//! Run with `--nocapture` to see the measured latencies.

#[path = "supervisor/rig.rs"]
mod rig;

use std::path::Path;
use std::time::Duration;

use iceoryx2::prelude::*;
use shm_types::{
    EstimatorCheckpoint, Header, LifecycleCommand, OperatorCommand, ProcessState, TrackCommand, topics,
};
use stair_runtime::clock;
use supervisor::shell::procs;

use rig::*;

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
    a_stopped_worker_is_replaced("stop", "");
}

/// A spinning process keeps its heartbeat on the clock, so a stopped one is found by the same
/// deadline as a sleeping one; and it ends on the supervisor's SIGTERM (`rig.finish`).
#[test]
fn a_stopped_spinning_process_is_detected_as_fast_as_a_sleeping_one() {
    let wait = a_stopped_worker_is_replaced("stopspin", "cores = [0]\nwait = \"spin\"\n");
    assert_eq!(wait, "spin");
}

/// SIGSTOP the worker (set up with `extra` keys): the supervisor finds it hung by its heartbeat
/// deadline and replaces it. Returns the wait strategy its heartbeat reported.
fn a_stopped_worker_is_replaced(name: &str, extra: &str) -> &'static str {
    let mut rig = Rig::start(name, &set_toml(0, extra));
    assert!(rig.wait(Duration::from_secs(5), |s| s.last("worker").is_some()));
    let wait = rig.seen.last("worker").unwrap().resources.wait_strategy_name();
    let old = rig.pid("worker");
    let t0 = clock::monotonic_ns();
    assert!(procs::signal(old, libc::SIGSTOP));
    assert!(rig.wait(Duration::from_secs(3), |s| {
        s.replacement("worker", old, t0).is_some()
    }));
    let detected = rig.seen.replacement("worker", old, t0).unwrap().0 - t0;
    eprintln!(
        "{wait}: SIGSTOP -> new instance heartbeating: {:.1} ms (deadline 150 ms)",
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
    wait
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

/// An operator's STOP (published as the ground-station link does) holds the climb: the permit
/// revoked at once, the controller deactivated, answered held=1, and so it stays. A CLIMB sends the
/// controller a RESET (its climb sequence starts over), activates it again, and the permit follows;
/// the client's retry of the CLIMB is answered again without a second RESET.
#[test]
fn an_operator_stop_holds_the_climb_and_a_climb_resets_the_controller_and_resumes() {
    let mut rig = Rig::start("operator", &set_toml(0, ""));
    rig.wait_chain_up();
    let controller = rig.pid("controller");
    let t0 = rig.operator(1, OperatorCommand::STOP);
    assert!(
        rig.wait(Duration::from_secs(2), |s| {
            s.permits.iter().any(|p| p.0 > t0 && p.1.granted == 0)
                && s.response("controller", ProcessState::INACTIVE, t0).is_some()
                && !s.operator_answers(1).is_empty()
        }),
        "{}",
        rig.log_text()
    );
    let s = &rig.seen;
    let revoked = s.permits.iter().find(|p| p.0 > t0 && p.1.granted == 0).unwrap().0;
    let deactivated = s.response("controller", ProcessState::INACTIVE, t0).unwrap();
    let answer = s.operator_answers(1)[0];
    assert_eq!(
        (answer.command, answer.accepted, answer.held),
        (OperatorCommand::STOP, 1, 1)
    );
    eprintln!(
        "operator STOP -> permit revoked {:.1} ms, controller inactive {:.1} ms",
        ms(revoked - t0),
        ms(deactivated - t0)
    );
    assert!(
        revoked - t0 < 100 * MS,
        "revoked at once: {:.1} ms",
        ms(revoked - t0)
    );
    rig.watch_for(Duration::from_millis(300));
    let s = &rig.seen;
    assert!(
        s.permits.iter().filter(|p| p.0 > t0).all(|p| p.1.granted == 0),
        "held"
    );
    assert!(s.request("controller", LifecycleCommand::ACTIVATE, t0).is_none());
    assert_eq!(s.last("controller").unwrap().state, ProcessState::INACTIVE);
    assert_eq!(s.last("estimator").unwrap().state, ProcessState::ACTIVE);

    let t1 = rig.operator(2, OperatorCommand::CLIMB);
    assert!(
        rig.wait(Duration::from_secs(2), |s| {
            s.permit_valid() && s.permits.iter().any(|p| p.0 > t1 && p.1.granted == 1)
        }),
        "{}",
        rig.log_text()
    );
    let s = &rig.seen;
    let (reset_at, reset_id) = s
        .request("controller", LifecycleCommand::RESET, t1)
        .expect("a RESET for the controller");
    assert!(
        s.responses
            .iter()
            .any(|(_, r)| r.process.as_str() == "controller" && r.request_id == reset_id && r.accepted == 1),
        "the controller carried out the RESET"
    );
    let (activated_at, _) = s.request("controller", LifecycleCommand::ACTIVATE, t1).unwrap();
    let granted = s.permits.iter().find(|p| p.0 > t1 && p.1.granted == 1).unwrap().0;
    eprintln!(
        "operator CLIMB -> RESET sent {:.1} ms, ACTIVATE sent {:.1} ms, permit granted {:.1} ms",
        ms(reset_at - t1),
        ms(activated_at - t1),
        ms(granted - t1)
    );
    assert!(reset_at < activated_at && activated_at < granted);
    let answer = s.operator_answers(2)[0];
    assert_eq!(
        (answer.command, answer.accepted, answer.held),
        (OperatorCommand::CLIMB, 1, 0)
    );

    // The client retries: answered alike, not carried out again.
    rig.operator(2, OperatorCommand::CLIMB);
    assert!(rig.wait(Duration::from_secs(1), |s| s.operator_answers(2).len() == 2));
    rig.watch_for(Duration::from_millis(200));
    let s = &rig.seen;
    assert_eq!(s.operator_answers(2)[1], answer);
    let resets: std::collections::BTreeSet<u64> = s
        .requests
        .iter()
        .filter(|(at, r)| *at > t1 && r.command == LifecycleCommand::RESET)
        .map(|(_, r)| r.request_id)
        .collect();
    assert_eq!(resets.len(), 1, "one RESET for one CLIMB");
    assert!(s.permit_valid());
    assert_eq!(rig.pid("controller"), controller, "reset, not restarted");
    assert!(
        rig.wait(Duration::from_secs(1), |s| s.counter("operator_commands")
            == Some(2)),
        "{:?}",
        rig.seen.last("supervisor").map(|h| h.counters)
    );
    rig.finish();
}

#[test]
fn a_restarted_supervisor_adopts_the_running_set() {
    let mut rig = Rig::start("adopt", &set_toml(0, ""));
    rig.wait_chain_up();
    let names = SET;
    let before: Vec<u32> = names.iter().map(|n| rig.pid(n)).collect();
    // While a supervisor is alive, a second one refuses to start.
    let mut second = rig.ns.command(SUPERVISOR);
    second.env("STAIR_CONFIG_DIR", &rig.dir);
    let second = rig.ns.spawn(second);
    let (_, err, code) = rig
        .ns
        .wait(second, Duration::from_secs(10))
        .expect("refuses and exits");
    // Exit 5 ("any other failure", stair_runtime::cli): not a usage or configuration error, so
    // systemd's Restart= tries again (the other may be gone by then).
    assert_eq!(code, Some(i32::from(stair_runtime::cli::OTHER_EXIT)), "{err}");
    assert!(err.contains("another supervisor"), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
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

/// The supervisor speaks systemd's notification protocol to a `$NOTIFY_SOCKET` this test binds (as
/// systemd would for `Type=notify`): READY=1 once the set is up, STATUS= with the set's state,
/// WATCHDOG=1 at least twice per `$WATCHDOG_USEC`, fed by its own loop (it stops while the
/// supervisor is SIGSTOPped, and resumes after SIGCONT), STOPPING=1 on SIGTERM; the children never
/// see the socket.
#[test]
fn the_supervisor_notifies_systemd_ready_status_and_watchdog() {
    use std::os::unix::net::UnixDatagram;
    let sock_dir = std::env::temp_dir().join(format!("stair-notify-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&sock_dir);
    std::fs::create_dir_all(&sock_dir).unwrap();
    let path = sock_dir.join("notify");
    let listener = UnixDatagram::bind(&path).unwrap();
    listener
        .set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    const WATCHDOG_US: u64 = 300_000;
    let env = vec![
        ("NOTIFY_SOCKET".to_string(), path.display().to_string()),
        ("WATCHDOG_USEC".to_string(), WATCHDOG_US.to_string()),
    ];
    let mut rig = Rig::start_with_env("supnotify", &set_toml(0, ""), env);
    // Every datagram, each line with its arrival time.
    let mut lines: Vec<(std::time::Instant, String)> = Vec::new();
    let drain = |lines: &mut Vec<(std::time::Instant, String)>, for_: Duration| {
        let end = std::time::Instant::now() + for_;
        let mut buf = [0u8; 4096];
        while std::time::Instant::now() < end {
            if let Ok(n) = listener.recv(&mut buf) {
                let now = std::time::Instant::now();
                for l in String::from_utf8_lossy(&buf[..n]).lines() {
                    lines.push((now, l.to_string()));
                }
            }
        }
    };
    drain(&mut lines, Duration::from_millis(200));
    rig.wait_chain_up();
    // The rhythm is measured once the set is up: while it starts, the loop forks three children
    // in one step (on a loaded machine 60-75 ms each), and the datagrams sent while the test waited
    // for the chain queue in the socket and are stamped when read. Only a continuous drain's
    // arrival times show the feeding rhythm.
    let continuous = lines.len();
    drain(&mut lines, Duration::from_millis(1200));
    let text: Vec<&str> = lines.iter().map(|(_, l)| l.as_str()).collect();
    assert_eq!(text.iter().filter(|l| **l == "READY=1").count(), 1, "{text:?}");
    assert!(text.contains(&"STATUS=3/3 running, permit granted"), "{text:?}");
    let feeds: Vec<std::time::Instant> = lines[continuous..]
        .iter()
        .filter(|(_, l)| l == "WATCHDOG=1")
        .map(|(t, _)| *t)
        .collect();
    assert!(feeds.len() >= 6, "fed about every 150 ms: {}", feeds.len());
    let gap = feeds.windows(2).map(|w| w[1] - w[0]).max().unwrap();
    assert!(gap < Duration::from_micros(WATCHDOG_US), "longest gap {gap:?}");

    // A stopped supervisor's loop does not run, and nothing feeds the watchdog.
    let sup = rig.supervisor.unwrap();
    lines.clear();
    rig.ns.signal(sup, libc::SIGSTOP);
    drain(&mut lines, Duration::from_millis(600));
    assert!(!lines.iter().any(|(_, l)| l == "WATCHDOG=1"), "{lines:?}");
    rig.ns.signal(sup, libc::SIGCONT);
    drain(&mut lines, Duration::from_millis(400));
    assert!(
        lines.iter().any(|(_, l)| l == "WATCHDOG=1"),
        "fed again: {lines:?}"
    );

    // No child inherited the socket.
    for name in SET {
        let environ = std::fs::read(format!("/proc/{}/environ", rig.pid(name))).unwrap();
        assert!(
            !environ
                .split(|&b| b == 0)
                .any(|v| v.starts_with(b"NOTIFY_SOCKET=")),
            "{name} inherited NOTIFY_SOCKET"
        );
    }
    rig.ns.signal(sup, libc::SIGTERM);
    lines.clear();
    drain(&mut lines, Duration::from_millis(300));
    assert!(lines.iter().any(|(_, l)| l == "STOPPING=1"), "{lines:?}");
    rig.finish();
    let _ = std::fs::remove_dir_all(&sock_dir);
}

#[test]
fn the_test_config_is_a_valid_process_set() {
    let set: stair_config::processes::ProcessSet =
        stair_config::parse(Path::new("processes.toml"), &set_toml(0, "")).unwrap();
    assert_eq!(set.processes.len(), 3);
}
