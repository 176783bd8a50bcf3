//! The operator's STOP and CLIMB replayed on the pure supervisor: the hold (controller inactive, no
//! permit), a new climb (RESET, ACTIVATE, then the permit), repeated requests, refusals, and
//! `hold_at_start`.

use crate::common;

use common::{MS, SET, World};
use shm_types::{LifecycleCommand, OperatorCommand, ProcessState};
use supervisor::notify::SetStatus;
use supervisor::{Action, Report, Verdict};

const STOP: OperatorCommand = OperatorCommand::STOP;
const CLIMB: OperatorCommand = OperatorCommand::CLIMB;
const RESET: LifecycleCommand = LifecycleCommand::RESET;
const ACTIVATE: LifecycleCommand = LifecycleCommand::ACTIVATE;

/// The whole set up, the chain active and the permit granted.
fn up() -> World {
    let mut w = World::new(SET);
    assert!(
        w.run_until(2_000, World::permit_valid).is_some(),
        "the chain comes up"
    );
    w
}

/// The test set with `hold_at_start = true`.
fn held_at_start() -> String {
    SET.replace(
        "stop_timeout_ms = 1000\n",
        "stop_timeout_ms = 1000\nhold_at_start = true\n",
    )
}

/// The test set without its drive chain.
fn without_chain() -> String {
    let from = SET.find("[supervisor.drive_chain]").unwrap();
    let to = SET.find("[[process]]").unwrap();
    format!("{}{}", &SET[..from], &SET[to..])
}

/// The commands sent to `name` since `t`, first sends only (no retries).
fn commands_to(w: &World, name: &str, t: u64) -> Vec<LifecycleCommand> {
    w.requests_to(name, t)
        .into_iter()
        .filter(|r| !r.2)
        .map(|r| r.1)
        .collect()
}

fn operator_reports(w: &World) -> Vec<Report> {
    w.reports_since(0)
        .into_iter()
        .map(|r| r.1)
        .filter(|r| matches!(r, Report::Operator { .. }))
        .collect()
}

#[test]
fn a_stop_revokes_the_permit_at_once_deactivates_the_controller_and_holds() {
    let mut w = up();
    w.operator("stairctl", 1, STOP);
    w.step();
    let first: Vec<Action> = w.since(w.now).map(|(_, a)| *a).collect();
    let at = |f: &dyn Fn(&Action) -> bool| first.iter().position(f);
    let revoked = at(&|a| matches!(a, Action::Permit(p) if p.granted == 0));
    let answered = at(&|a| {
        matches!(a, Action::OperatorAnswer { request_id: 1, command, accepted: true, held: true }
            if *command == STOP)
    });
    let ctl = w.id("controller");
    let deactivated = at(&|a| {
        matches!(a, Action::Request { id, command, .. }
            if *id == ctl && *command == LifecycleCommand::DEACTIVATE)
    });
    let (Some(revoked), Some(answered), Some(deactivated)) = (revoked, answered, deactivated) else {
        panic!("revocation, answer and deactivation in the first tick: {first:?}");
    };
    assert!(
        revoked < answered && answered < deactivated,
        "the revocation goes out first, then the answer: {first:?}"
    );
    assert!(!w.permit_valid());
    assert!(w.sup.operator_held());
    let t = w.now;
    w.run_ms(2_000);
    assert!(
        w.permits_since(t).iter().all(|p| p.1.granted == 0),
        "held across ticks"
    );
    assert_eq!(w.state("controller"), Some(ProcessState::INACTIVE));
    assert_eq!(
        w.state("estimator"),
        Some(ProcessState::ACTIVE),
        "the estimator carries on"
    );
    assert!(!commands_to(&w, "controller", t).contains(&ACTIVATE));
    assert_eq!(SetStatus::of(&w.sup).line(), "3/3 running, held by operator");
    assert!(matches!(
        operator_reports(&w)[..],
        [Report::Operator {
            verdict: Verdict::Accepted,
            held: true,
            repeat: false,
            ..
        }]
    ));
}

#[test]
fn a_climb_resets_the_controller_then_activates_it_and_the_permit_follows() {
    let mut w = up();
    w.operator("stairctl", 1, STOP);
    w.run_ms(300);
    let t = w.now;
    w.operator("stairctl", 2, CLIMB);
    let took = w.run_until(1_000, World::permit_valid).expect("the permit again");
    assert!(took <= 50 * MS, "two lifecycle round trips: {} ms", took / MS);
    assert!(!w.sup.operator_held());
    assert_eq!(commands_to(&w, "controller", t), [RESET, ACTIVATE]);
    assert!(
        commands_to(&w, "estimator", t).is_empty(),
        "the estimator is left alone"
    );
    let reqs = w.requests_to("controller", t);
    let granted = w.first_permit(t, true).unwrap();
    assert!(
        reqs[0].0 < reqs[1].0 && reqs[1].0 < granted,
        "{reqs:?} then {granted}"
    );
    assert_eq!(w.answers_since(t), [(t + 10 * MS, 2, CLIMB, true, false)]);
    assert_eq!(SetStatus::of(&w.sup).line(), "3/3 running, permit granted");
}

#[test]
fn a_climb_while_climbing_starts_the_sequence_over() {
    let mut w = up();
    let t = w.now;
    w.operator("link", 1, CLIMB);
    w.step();
    assert!(
        !w.permit_valid(),
        "not driven on the old sequence while it is reset"
    );
    assert_eq!(commands_to(&w, "controller", t), [RESET]);
    assert!(w.run_until(1_000, World::permit_valid).is_some());
    assert_eq!(commands_to(&w, "controller", t), [RESET, ACTIVATE]);
}

#[test]
fn a_repeated_request_is_answered_again_but_carried_out_once() {
    let mut w = up();
    w.operator("link", 7, STOP);
    w.step();
    let t = w.now + 1; // after the STOP's tick
    w.operator("link", 8, CLIMB);
    w.step();
    w.operator("link", 8, CLIMB); // the client's retry
    assert!(w.run_until(1_000, World::permit_valid).is_some());
    w.operator("link", 8, CLIMB);
    w.operator("link", 7, STOP); // a very late retry: answered as then, not carried out
    w.run_ms(500);
    assert!(w.permit_valid(), "the old STOP was not carried out again");
    assert!(!w.sup.operator_held());
    let answers: Vec<_> = w
        .answers_since(t)
        .into_iter()
        .map(|a| (a.1, a.2, a.3, a.4))
        .collect();
    assert_eq!(
        answers,
        [
            (8, CLIMB, true, false),
            (8, CLIMB, true, false),
            (8, CLIMB, true, false),
            (7, STOP, true, true),
        ]
    );
    let resets = w
        .requests_to("controller", t)
        .into_iter()
        .filter(|r| r.1 == RESET)
        .count();
    assert_eq!(resets, 1, "one RESET for one CLIMB");
    let repeats = operator_reports(&w)
        .iter()
        .filter(|r| matches!(r, Report::Operator { repeat: true, .. }))
        .count();
    assert_eq!(repeats, 3);
    // The same id from another sender is another request.
    w.operator("stairctl", 8, STOP);
    w.step();
    assert!(w.sup.operator_held() && !w.permit_valid());
}

#[test]
fn an_unknown_command_is_refused_and_changes_nothing() {
    let mut w = up();
    let t = w.now;
    w.operator("link", 1, OperatorCommand(9));
    w.run_ms(200);
    assert_eq!(
        w.answers_since(t),
        [(t + 10 * MS, 1, OperatorCommand(9), false, false)]
    );
    assert!(w.permit_valid());
    assert!(commands_to(&w, "controller", t).is_empty());
    assert!(matches!(
        operator_reports(&w)[..],
        [Report::Operator {
            verdict: Verdict::UnknownCommand,
            ..
        }]
    ));
}

#[test]
fn without_a_drive_chain_both_commands_are_refused() {
    let mut w = World::new(&without_chain());
    w.run_ms(500);
    let t = w.now;
    w.operator("link", 1, STOP);
    w.operator("link", 2, CLIMB);
    w.run_ms(200);
    let answers: Vec<_> = w.answers_since(t).into_iter().map(|a| (a.1, a.3, a.4)).collect();
    assert_eq!(answers, [(1, false, false), (2, false, false)]);
    assert!(!w.sup.operator_held());
    assert!(commands_to(&w, "controller", t).is_empty(), "no RESET");
    assert!(operator_reports(&w).iter().all(|r| matches!(
        r,
        Report::Operator {
            verdict: Verdict::NoDriveChain,
            ..
        }
    )));
}

#[test]
fn hold_at_start_waits_for_a_climb() {
    let mut w = World::new(&held_at_start());
    assert!(w.sup.operator_held());
    w.run_ms(2_000);
    assert!(w.first_permit(0, true).is_none(), "no permit while held");
    assert_eq!(w.state("estimator"), Some(ProcessState::ACTIVE));
    assert_eq!(
        w.state("controller"),
        Some(ProcessState::INACTIVE),
        "configured, not activated"
    );
    assert_eq!(commands_to(&w, "controller", 0), [LifecycleCommand::CONFIGURE]);
    let t = w.now;
    w.operator("link", 1, CLIMB);
    assert!(w.run_until(500, World::permit_valid).is_some());
    assert_eq!(commands_to(&w, "controller", t), [RESET, ACTIVATE]);
}

#[test]
fn a_climb_during_the_adoption_window_still_resets_an_adopted_controller() {
    let mut w = World::new(SET);
    for name in ["estimator", "controller", "worker"] {
        w.preexisting(name, ProcessState::ACTIVE);
    }
    w.operator("link", 1, CLIMB);
    assert!(w.run_until(1_000, World::permit_valid).is_some());
    assert_eq!(commands_to(&w, "controller", 0), [RESET, ACTIVATE]);
}
