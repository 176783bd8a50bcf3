//! The supervisor's decisions replayed on synthetic event sequences: starting, adopting, restart
//! policy and limits, hang detection, the estimator -> controller lifecycle and the drive permit.

use crate::common;

use common::{MS, SET, TICK, World};
use shm_types::{EstimatorStatus, LifecycleCommand, ProcessState};
use supervisor::{Action, Ended, Event, Phase, Report};

const ACTIVE: ProcessState = ProcessState::ACTIVE;
const INACTIVE: ProcessState = ProcessState::INACTIVE;

/// The whole set up, the chain active and the permit granted.
fn up() -> World {
    let mut w = World::new(SET);
    assert!(
        w.run_until(2_000, World::permit_valid).is_some(),
        "the chain comes up"
    );
    w
}

#[test]
fn the_set_starts_after_the_adoption_window_each_process_once() {
    let mut w = World::new(SET);
    w.run_ms(90);
    assert!(w.log.iter().all(|(_, a)| !matches!(a, Action::Start { .. })));
    w.run_ms(30);
    for name in ["estimator", "controller", "worker"] {
        assert_eq!(w.starts_of(name), [(1_100 * MS, false)], "{name}");
    }
}

#[test]
fn the_controller_is_activated_only_once_the_estimator_is_ok() {
    let mut w = World::new(SET);
    w.attitude = EstimatorStatus::INITIALISING;
    w.run_ms(1_000);
    assert_eq!(w.state("estimator"), Some(ACTIVE));
    assert_eq!(w.state("controller"), Some(INACTIVE), "configured, not activated");
    assert!(w.first_permit(0, true).is_none());
    assert!(
        w.requests_to("controller", 0)
            .iter()
            .all(|r| r.1 == LifecycleCommand::CONFIGURE)
    );
    let ok_at = w.now;
    w.attitude = EstimatorStatus::OK;
    let took = w.run_until(500, World::permit_valid).expect("permit granted");
    assert!(took <= 50 * MS, "one round trip of lifecycle: {} ms", took / MS);
    let activations: Vec<_> = w
        .requests_to("controller", 0)
        .into_iter()
        .filter(|r| r.1 == LifecycleCommand::ACTIVATE)
        .collect();
    assert_eq!(activations.len(), 1);
    assert!(activations[0].0 > ok_at, "activated after the first OK attitude");
    let granted = w.first_permit(0, true).unwrap();
    assert!(
        granted > activations[0].0,
        "granted after the controller answered ACTIVE"
    );
}

#[test]
fn a_granted_permit_is_renewed_and_never_lapses_while_the_chain_is_healthy() {
    let mut w = up();
    for _ in 0..300 {
        w.step();
        assert!(w.permit_valid(), "at {} ms", w.now / MS);
    }
    assert_eq!(
        w.reports_since(0)
            .iter()
            .filter(|r| matches!(r.1, Report::Permit { .. }))
            .count(),
        1
    );
}

#[test]
fn killing_the_estimator_revokes_the_permit_at_once_then_the_chain_comes_back() {
    let mut w = up();
    let killed_at = w.now;
    let old = w.kill("estimator");
    w.step();
    let tick = w.now;
    let first: Vec<_> = w.since(tick).map(|(_, a)| *a).collect();
    let permit = first
        .iter()
        .position(|a| matches!(a, Action::Permit(p) if p.granted == 0));
    let deactivate = first.iter().position(
        |a| matches!(a, Action::Request { command, .. } if *command == LifecycleCommand::DEACTIVATE),
    );
    let (Some(permit), Some(deactivate)) = (permit, deactivate) else {
        panic!("revocation and deactivation in the first tick: {first:?}");
    };
    assert!(permit < deactivate, "the revocation goes out first");
    assert_eq!(tick - killed_at, TICK);
    assert!(!w.permit_valid());
    w.run_ms(30);
    assert_eq!(w.state("controller"), Some(INACTIVE));
    let back = w.run_until(1_000, World::permit_valid).expect("chain back");
    assert!(back < 200 * MS, "{} ms", back / MS);
    assert_ne!(w.pid("estimator"), Some(old));
    assert_eq!(w.starts_of("estimator").len(), 2);
    assert_eq!(
        w.starts_of("controller").len(),
        1,
        "the controller itself is not restarted"
    );
    assert_eq!(w.state("controller"), Some(ACTIVE));
}

#[test]
fn an_estimator_whose_status_stays_invalid_is_lost_and_restarted() {
    let mut w = up();
    let t = w.now;
    w.attitude = EstimatorStatus::INVALID;
    w.run_until(500, |w| {
        w.reports_since(t)
            .iter()
            .any(|r| matches!(r.1, Report::EstimatorLost { .. }))
    })
    .unwrap();
    let lost = w.now - t;
    assert!((300 * MS..=330 * MS).contains(&lost), "{} ms", lost / MS);
    assert!(!w.permit_valid());
    w.run_ms(50);
    assert_eq!(w.starts_of("estimator").len(), 2, "killed and started again");
    w.attitude = EstimatorStatus::OK;
    assert!(w.run_until(1_000, World::permit_valid).is_some());
}

#[test]
fn an_estimator_degraded_too_long_stops_the_robot_without_a_restart() {
    let mut w = up();
    let t = w.now;
    w.attitude = EstimatorStatus::DEGRADED;
    w.run_ms(1_000);
    assert!(
        w.permit_valid(),
        "DEGRADED within the degraded timeout is tolerated"
    );
    w.run_until(1_000, |w| !w.permit_valid()).expect("permit revoked");
    let stopped = w.now - t;
    assert!(
        (1_500 * MS..=1_800 * MS).contains(&stopped),
        "{} ms",
        stopped / MS
    );
    w.run_ms(2_000);
    assert_eq!(
        w.starts_of("estimator").len(),
        1,
        "alive and degraded: not restarted"
    );
    assert!(!w.permit_valid());
    w.attitude = EstimatorStatus::OK;
    assert!(
        w.run_until(1_000, World::permit_valid).is_some(),
        "OK again: the robot may go on"
    );
}

#[test]
fn an_invalid_attitude_revokes_the_permit_at_once() {
    let mut w = up();
    w.attitude = EstimatorStatus::INVALID;
    w.step();
    assert!(!w.permit_valid());
    assert_eq!(
        w.requests_to("controller", w.now)[0].1,
        LifecycleCommand::DEACTIVATE
    );
}

#[test]
fn a_dead_controller_revokes_the_permit_and_is_restarted_and_reactivated() {
    let mut w = up();
    let t = w.now;
    w.kill("controller");
    w.step();
    assert!(!w.permit_valid());
    assert!(w.run_until(1_000, World::permit_valid).is_some());
    assert_eq!(w.starts_of("controller").len(), 2);
    assert_eq!(w.starts_of("estimator").len(), 1);
    let cmds: Vec<_> = w.requests_to("controller", t).into_iter().map(|r| r.1).collect();
    assert_eq!(cmds, [LifecycleCommand::CONFIGURE, LifecycleCommand::ACTIVATE]);
}

#[test]
fn a_stopped_process_is_killed_after_its_heartbeat_deadline_and_restarted() {
    let mut w = up();
    let old = w.pid("worker").unwrap();
    w.sigstop("worker");
    let t = w.now;
    let killed = w
        .run_until(1_000, |w| {
            w.since(t)
                .any(|(_, a)| matches!(a, Action::Kill { pid, .. } if *pid == old))
        })
        .unwrap();
    // The deadline (150 ms) counts from the last heartbeat, up to one period (50 ms) before the stop.
    assert!((100 * MS..=170 * MS).contains(&killed), "{} ms", killed / MS);
    assert!(
        w.reports_since(t)
            .iter()
            .any(|r| matches!(r.1, Report::Hung { pid, .. } if pid == old))
    );
    w.run_ms(30);
    assert!(w.pid("worker").is_some_and(|p| p != old), "restarted");
}

#[test]
fn a_process_that_never_heartbeats_is_killed_after_the_startup_timeout() {
    let mut w = World::new(SET);
    w.run_ms(110);
    w.sigstop("worker");
    let t = w.now;
    let killed = w
        .run_until(2_000, |w| {
            w.since(t).any(|(_, a)| matches!(a, Action::Kill { .. }))
        })
        .unwrap();
    assert!((990 * MS..=1_010 * MS).contains(&killed), "{} ms", killed / MS);
}

#[test]
fn the_restart_limit_is_honoured_with_a_doubling_backoff() {
    let mut w = up();
    let mut delays = Vec::new();
    for _ in 0..3 {
        w.kill("worker");
        let t = w.now;
        w.run_until(1_000, |w| w.pid("worker").is_some()).unwrap();
        delays.push((w.now - t) / MS);
        w.run_ms(100);
    }
    assert_eq!(delays, [20, 40, 80]);
    w.kill("worker");
    w.run_ms(1_000);
    assert_eq!(w.sup.phase(w.id("worker")), Phase::GaveUp);
    assert!(
        w.reports_since(0)
            .iter()
            .any(|r| matches!(r.1, Report::GaveUp { restarts: 3, .. }))
    );
    assert_eq!(w.starts_of("worker").len(), 4);
    assert_eq!(w.sup.gave_up(), 1);
    assert!(w.permit_valid(), "giving up on a worker does not touch the chain");
}

#[test]
fn a_clean_exit_is_final_under_on_failure_but_restarted_under_always() {
    let mut w = up();
    w.exit("worker", 0);
    w.exit("controller", 0);
    w.run_ms(500);
    assert_eq!(w.sup.phase(w.id("worker")), Phase::Finished(Ended::Exited(0)));
    assert_eq!(w.starts_of("worker").len(), 1);
    assert_eq!(w.starts_of("controller").len(), 2);
    w.exit("estimator", 3);
    w.run_ms(500);
    assert_eq!(w.starts_of("estimator").len(), 2);
}

#[test]
fn a_process_that_cannot_be_started_is_retried_then_given_up() {
    let mut w = World::new(SET);
    w.unstartable.push(w.id("worker"));
    w.run_ms(2_000);
    assert_eq!(w.starts_of("worker").len(), 4, "the first start and 3 restarts");
    assert_eq!(w.sup.phase(w.id("worker")), Phase::GaveUp);
}

#[test]
fn a_running_set_is_adopted_not_started_twice() {
    let mut w = World::new(SET);
    let pids: Vec<u32> = [("estimator", ACTIVE), ("controller", ACTIVE), ("worker", ACTIVE)]
        .into_iter()
        .map(|(n, s)| w.preexisting(n, s))
        .collect();
    let took = w.run_until(1_000, World::permit_valid).expect("permit granted");
    assert!(took < 150 * MS, "{} ms", took / MS);
    w.run_ms(500);
    assert!(w.log.iter().all(|(_, a)| !matches!(a, Action::Start { .. })));
    let adopted = w
        .reports_since(0)
        .into_iter()
        .filter(|r| matches!(r.1, Report::Adopted { .. }))
        .count();
    assert_eq!(adopted, 3);
    assert!(
        w.requests_to("controller", 0).is_empty(),
        "already active: nothing to send"
    );
    assert_eq!(w.pid("worker"), Some(pids[2]));
    // An adopted process that dies is restarted like any other.
    w.kill("worker");
    w.run_ms(50);
    assert_eq!(w.starts_of("worker"), [(w.log.last().unwrap().0 - 30 * MS, true)]);
}

#[test]
fn adoption_through_the_node_list_needs_no_heartbeat_first() {
    let mut w = World::new(SET);
    let id = w.id("worker");
    w.sup.on_event(w.now, Event::Adopt { id, pid: 4242 });
    w.run_ms(500);
    assert!(w.starts_of("worker").is_empty());
    // It never heartbeats: after the startup timeout it is killed and restarted.
    w.run_ms(1_000);
    assert!(
        w.log
            .iter()
            .any(|(_, a)| matches!(a, Action::Kill { pid: 4242, .. }))
    );
}

#[test]
fn late_heartbeats_of_a_dead_instance_are_ignored_but_a_second_instance_is_reported() {
    let mut w = up();
    let id = w.id("worker");
    let old = w.kill("worker");
    let hb = |pid| Event::Heartbeat {
        id,
        pid,
        state: ACTIVE,
        core_mask: 0,
        at_ns: 0,
    };
    w.sup.on_event(w.now, hb(old));
    w.run_ms(100);
    w.sup.on_event(w.now, hb(old));
    w.sup.on_event(w.now, hb(9_999));
    w.sup.on_event(w.now, hb(9_999));
    w.step();
    let foreign: Vec<_> = w
        .reports_since(0)
        .into_iter()
        .filter_map(|r| match r.1 {
            Report::Foreign { pid, .. } => Some(pid),
            _ => None,
        })
        .collect();
    assert_eq!(foreign, [9_999], "reported once");
}

#[test]
fn an_unanswered_lifecycle_request_is_retried_with_its_id_until_answered() {
    let mut w = World::new(SET);
    w.mute.push(w.id("controller"));
    w.run_ms(700);
    let reqs = w.requests_to("controller", 0);
    assert!(reqs.len() >= 5, "{reqs:?}");
    assert!(
        !reqs[0].2
            && reqs[1..]
                .iter()
                .all(|r| r.2 && r.1 == LifecycleCommand::CONFIGURE)
    );
    let gaps: Vec<u64> = reqs.windows(2).map(|p| (p[1].0 - p[0].0) / MS).collect();
    assert!(gaps.iter().all(|&g| g == 100), "{gaps:?}");
    w.mute.clear();
    assert!(w.run_until(500, World::permit_valid).is_some());
}

#[test]
fn a_refused_activation_is_asked_again_with_a_new_request() {
    let mut w = World::new(SET);
    w.refuse_activate.push(w.id("controller"));
    w.run_ms(800);
    assert!(!w.permit_valid());
    let activations: Vec<_> = w
        .requests_to("controller", 0)
        .into_iter()
        .filter(|r| r.1 == LifecycleCommand::ACTIVATE)
        .collect();
    assert!(
        activations.len() >= 4 && activations.iter().all(|r| !r.2),
        "{activations:?}"
    );
    assert!(
        w.reports_since(0)
            .iter()
            .any(|r| matches!(r.1, Report::Refused { .. }))
    );
    w.refuse_activate.clear();
    assert!(w.run_until(300, World::permit_valid).is_some());
}

#[test]
fn shutdown_revokes_the_permit_deactivates_and_restarts_nothing() {
    let mut w = up();
    let actions = w.sup.shutdown(w.now);
    assert!(
        matches!(actions.iter().find(|a| matches!(a, Action::Permit(_))), Some(Action::Permit(p)) if p.granted == 0)
    );
    let deactivated = actions
        .iter()
        .filter(|a| matches!(a, Action::Request { command, .. } if *command == LifecycleCommand::DEACTIVATE))
        .count();
    assert_eq!(deactivated, 2);
    assert_eq!(w.sup.watched().len(), 3, "every instance is to be terminated");
    w.kill("worker");
    w.run_ms(500);
    assert_eq!(w.sup.phase(w.id("worker")), Phase::Stopped);
    assert_eq!(w.starts_of("worker").len(), 1);
}

#[test]
fn request_ids_never_repeat_across_supervisor_restarts() {
    let ids = |w: &World| -> Vec<u64> {
        w.log
            .iter()
            .filter_map(|(_, a)| match a {
                Action::Request { request_id, .. } => Some(*request_id),
                _ => None,
            })
            .collect()
    };
    let mut first = World::at(SET, 1_000 * MS);
    first.run_ms(1_000);
    let mut second = World::at(SET, 2_001 * MS);
    second.run_ms(1_000);
    let (a, b) = (ids(&first), ids(&second));
    assert!(!a.is_empty() && !b.is_empty());
    assert!(b.iter().min() > a.iter().max());
}

#[test]
fn a_pause_of_the_whole_machine_kills_nobody_but_a_real_hang_is_still_caught() {
    let mut w = up();
    let pids: Vec<_> = ["worker", "estimator", "controller"].map(|n| w.pid(n)).to_vec();
    // Everything, the supervisor included, is frozen for 300 ms (twice the longest deadline).
    let t = w.now;
    w.now += 300 * MS;
    w.run_ms(200);
    assert_eq!(
        ["worker", "estimator", "controller"].map(|n| w.pid(n)).to_vec(),
        pids,
        "nobody was killed for the machine's pause"
    );
    assert!(
        w.reports_since(t)
            .iter()
            .any(|r| matches!(r.1, Report::Stalled { gap_ns } if gap_ns >= 290 * MS))
    );
    assert!(w.permit_valid(), "the chain stays up");
    // A process that hangs after the pause is still found by its deadline.
    let old = pids[0].unwrap();
    w.sigstop("worker");
    assert!(
        w.run_until(1_000, |w| w.pid("worker").is_some_and(|p| p != old))
            .is_some()
    );
}
