//! The controller process for real: once activated it commands the tracks at the control rate from
//! the attitude estimates, each command carrying its estimate's origin time; before activation its
//! commands are inactive zeros; when the estimates stop it stops the tracks.

use std::time::{Duration, Instant};

use shm_types::{
    AttitudeEstimate, ControlMode, EstimatorStatus, FixedName, LifecycleCommand, LifecycleRequest, Message,
    TrackCommand, topics,
};
use stair_runtime::{Runtime, RuntimeOptions, Stamp, clock};
use system_tests::{Namespace, binary, eventually};

#[test]
fn commands_at_the_control_rate_when_active_and_stops_when_the_estimate_is_lost() {
    let mut ns = Namespace::new("ctl");
    let rt = Runtime::start("test-estimator", &ns.ipc, RuntimeOptions::default()).unwrap();
    let attitude = rt.publisher(&topics::ATTITUDE).unwrap();
    let lifecycle = rt.publisher(&topics::LIFECYCLE_REQUEST).unwrap();
    let commands = rt.subscriber(&topics::TRACK_COMMAND, None).unwrap();
    let _ctl = ns.spawn(ns.command(binary("controller")));
    assert!(eventually(Duration::from_secs(10), || attitude
        .connected_subscribers()
        == 1));

    let mut estimate = AttitudeEstimate::zeroed();
    estimate.q_jpl = [0.0, 0.0, 0.0, 1.0];
    estimate.status = EstimatorStatus::OK;
    let mut received: Vec<(TrackCommand, shm_types::Header)> = Vec::new();
    let mut sent_origins = Vec::new();
    let pump = |duration: Duration, publish: bool, received: &mut Vec<_>, sent_origins: &mut Vec<u64>| {
        let start = Instant::now();
        while start.elapsed() < duration {
            if publish {
                let now = clock::monotonic_ns();
                let origin = now - 2_000_000;
                sent_origins.push(origin);
                attitude
                    .send(
                        Stamp {
                            acquired_ns: now,
                            origin_ns: origin,
                        },
                        &estimate,
                    )
                    .unwrap();
            }
            while let Some(c) = commands.receive().unwrap() {
                received.push((*c, *c.header()));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    };

    pump(Duration::from_millis(400), true, &mut received, &mut sent_origins);
    assert!(!received.is_empty(), "commands are published before activation");
    assert!(
        received
            .iter()
            .all(|(c, _)| c.mode == ControlMode::INACTIVE && c.left_m_s == 0.0),
        "inactive commands are zero"
    );

    let mut request = LifecycleRequest::zeroed();
    request.target = FixedName::new("controller");
    request.request_id = 1;
    request.command = LifecycleCommand::ACTIVATE;
    lifecycle
        .send(Stamp::sensor(clock::monotonic_ns()), &request)
        .unwrap();
    received.clear();
    pump(
        Duration::from_millis(1000),
        true,
        &mut received,
        &mut sent_origins,
    );
    let active: Vec<_> = received
        .iter()
        .filter(|(c, _)| c.mode == ControlMode::ACTIVE)
        .collect();
    assert!(
        active.len() >= 20 && active.len() <= 40,
        "about 30 commands/s: {}",
        active.len()
    );
    let (last, header) = active.last().unwrap();
    assert!(
        last.left_m_s > 0.05 && last.right_m_s > 0.05,
        "driving toward the stairs: {last:?}"
    );
    assert!(
        sent_origins.contains(&header.origin_ns),
        "a command carries its estimate's origin time"
    );

    // The estimator falls silent: within the stale limit plus the hold, the tracks are stopped.
    received.clear();
    pump(
        Duration::from_millis(600),
        false,
        &mut received,
        &mut sent_origins,
    );
    let stopped_at = received.iter().position(|(c, _)| c.mode != ControlMode::ACTIVE);
    let (c, _) = received[stopped_at.expect("the controller stops")];
    assert_eq!((c.left_m_s, c.right_m_s), (0.0, 0.0));
    assert!(
        received.last().unwrap().0.mode != ControlMode::ACTIVE,
        "and stays stopped"
    );
}
