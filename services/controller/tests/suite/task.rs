//! The controller process's task on messages: what the process publishes for what it receives,
//! without a process (the same methods the process, the fast-mode harness and replay call).

use crate::common;

use controller::task::ControllerTask;
use controller::{Algorithm, ControllerParams};
use shm_types::{
    AttitudeEstimate, ControlMode, EstimatorStatus, Header, Message, ObservationStatus, VisionEdges,
};

const MS: u64 = 1_000_000;

fn header(acquired_ns: u64) -> Header {
    Header {
        seq: 1,
        acquired_ns,
        published_ns: acquired_ns,
        origin_ns: acquired_ns,
        source: Default::default(),
        flags: 0,
    }
}

fn estimate(status: EstimatorStatus, heading_rad: f64) -> AttitudeEstimate {
    let mut a = AttitudeEstimate::zeroed();
    a.status = status;
    a.heading_rad = heading_rad;
    a.q_jpl[3] = 1.0;
    a
}

fn task(params: &ControllerParams) -> ControllerTask {
    ControllerTask::new(&common::robot(), params).expect("the shipped design places its poles")
}

/// Feed an OK estimate at `t_ns` and step.
fn step(task: &mut ControllerTask, a: &AttitudeEstimate, t_ns: u64) -> Option<controller::task::Publish> {
    assert!(task.on_attitude(a, &header(t_ns)));
    task.step_if_due(t_ns)
}

#[test]
fn estimates_are_decimated_to_the_control_period_and_commands_derive_from_them() {
    let params = common::params();
    let mut t = task(&params);
    t.set_active(true);
    let gyro_period_ns = (1e9 / common::robot().sensors.gyro.rate_hz) as u64;
    let period_ns = (1e9 / params.rate_hz) as u64;
    let a = estimate(EstimatorStatus::OK, 0.0);
    let mut steps = Vec::new();
    for k in 0..200u64 {
        let at = 1_000 * MS + k * gyro_period_ns;
        if let Some(p) = step(&mut t, &a, at) {
            assert_eq!(p.derived_from.map(|h| h.acquired_ns), Some(at));
            assert!(p.operating);
            steps.push(at);
        }
    }
    assert!(steps.len() > 2, "{steps:?}");
    for w in steps.windows(2) {
        let gap = w[1] - w[0];
        assert!(
            gap + gyro_period_ns / 2 >= period_ns && gap < period_ns + gyro_period_ns,
            "steps {gap} ns apart against a period of {period_ns} ns"
        );
    }
}

#[test]
fn an_unusable_estimate_is_not_taken_and_an_inactive_controller_commands_nothing() {
    let mut t = task(&common::params());
    for s in [EstimatorStatus::INVALID, EstimatorStatus::INITIALISING] {
        assert!(!t.on_attitude(&estimate(s, 0.0), &header(MS)));
    }
    assert!(t.step_if_due(MS).is_none(), "no estimate taken yet");
    let p = step(&mut t, &estimate(EstimatorStatus::OK, 0.0), 2 * MS).expect("a first step");
    assert_eq!(p.command.mode, ControlMode::INACTIVE);
    assert_eq!((p.command.left_m_s, p.command.right_m_s), (0.0, 0.0));
    assert!(!p.operating);
}

#[test]
fn a_silent_attitude_steps_without_it_and_the_tracks_stop() {
    let mut t = task(&common::params());
    t.set_active(true);
    step(&mut t, &estimate(EstimatorStatus::OK, 0.0), 1_000 * MS).expect("a step");
    let mut last = None;
    for k in 1..100u64 {
        let p = t.on_attitude_silent(1_000 * MS + k * 35 * MS);
        assert!(p.derived_from.is_none() && !p.operating);
        last = Some(p.command);
    }
    let c = last.unwrap();
    assert_ne!(c.mode, ControlMode::ACTIVE, "held briefly, then stopped: {c:?}");
    assert_eq!((c.left_m_s, c.right_m_s), (0.0, 0.0));
}

#[test]
fn a_centre_ratio_that_is_not_a_distance_ratio_is_never_steered_on() {
    // On the flight (the estimates pitched 30 deg up) the baseline moves its reference with every
    // centre it takes (the paper's reference [3]), so the command shows whether one was taken. A
    // frame flagged OK whose ratio is zero, negative or not finite must steer exactly as a frame
    // with no centre at all.
    let params = ControllerParams {
        algorithm: Algorithm::Baseline,
        ..common::params()
    };
    let run = |status: ObservationStatus, d_ratio: f64| {
        let mut t = task(&params);
        t.set_active(true);
        let mut e = VisionEdges::zeroed();
        (e.status, e.d_ratio) = (status, d_ratio);
        // Two seconds of steps (the speed ramps up from rest), a fresh frame before each.
        let mut last = None;
        for k in 0..57u64 {
            let at = 1_000 * MS + k * 35 * MS;
            t.on_vision(&e, &header(at - 10 * MS));
            let mut a = estimate(EstimatorStatus::OK, 0.0);
            a.pitch_rad = 30f64.to_radians();
            last = step(&mut t, &a, at).map(|p| p.command);
        }
        let c = last.expect("a step");
        (c.left_m_s, c.right_m_s)
    };
    let none = run(ObservationStatus::HEADING_ONLY, 0.0);
    for r in [0.0, -0.5, f64::NAN, f64::INFINITY] {
        assert_eq!(run(ObservationStatus::OK, r), none, "d_L/d_R {r}");
    }
    // A real one off centre does change the command (the test can fail).
    assert_ne!(run(ObservationStatus::OK, 0.3), none);
}

#[test]
fn the_baseline_steers_on_the_vision_heading_not_the_estimate() {
    let params = ControllerParams {
        algorithm: Algorithm::Baseline,
        ..common::params()
    };
    let run = |vision_heading: f64| {
        let mut t = task(&params);
        t.set_active(true);
        let mut e = VisionEdges::zeroed();
        e.status = ObservationStatus::HEADING_ONLY;
        e.heading_rad = vision_heading;
        t.on_vision(&e, &header(990 * MS));
        let p = step(&mut t, &estimate(EstimatorStatus::OK, 0.0), 1_000 * MS).unwrap();
        p.command.right_m_s - p.command.left_m_s
    };
    assert!(run(0.1) != run(-0.1), "the vision heading drives the turn");
}

/// Between two of its 4 Hz updates the baseline holds its command: a step without a fresh frame is
/// not a step without an attitude. (The process once dropped the attitude between updates, so the
/// library stopped the tracks three steps in seven.)
#[test]
fn the_baseline_keeps_driving_between_its_updates() {
    let params = ControllerParams {
        algorithm: Algorithm::Baseline,
        ..common::params()
    };
    let mut t = task(&params);
    t.set_active(true);
    let mut e = VisionEdges::zeroed();
    e.status = ObservationStatus::HEADING_ONLY;
    let mut modes = Vec::new();
    for k in 0..86u64 {
        let at = 1_000 * MS + k * 35 * MS;
        if k % 3 == 0 {
            t.on_vision(&e, &header(at - 10 * MS));
        }
        let mut a = estimate(EstimatorStatus::OK, 0.0);
        a.pitch_rad = 30f64.to_radians();
        let p = step(&mut t, &a, at).expect("a step");
        assert_eq!(p.fault, None, "step {k}");
        modes.push(p.command.mode);
    }
    assert!(modes.iter().all(|&m| m == ControlMode::ACTIVE), "{modes:?}");
}

#[test]
fn an_observation_is_seen_from_the_step_it_is_due_at_whatever_its_arrival() {
    // The baseline on the flight moves its reference with every centre it takes, so the commands
    // show which step saw which frame. One run hands each frame over as soon as it is published,
    // one just after the step it was published before (a slower hop, still inside the lag): the
    // same commands. A frame handed over after the step it was due at is taken at once, and
    // counted late.
    let params = ControllerParams {
        algorithm: Algorithm::Baseline,
        ..common::params()
    };
    let lag_ns = (params.inputs.align_observations_s * 1e9).round() as u64;
    assert!(lag_ns > 0 && lag_ns < 35 * MS);
    let mut pitched = estimate(EstimatorStatus::OK, 0.0);
    pitched.pitch_rad = 30f64.to_radians();
    // `after_steps`: 0 before the next step, 1 after it, 2 after the one after.
    let run = |after_steps: usize| {
        let mut t = task(&params);
        t.set_active(true);
        let mut commands = Vec::new();
        let mut in_flight = std::collections::VecDeque::new();
        for k in 0..57u64 {
            let at = 1_000 * MS + k * 35 * MS;
            let mut e = VisionEdges::zeroed();
            (e.status, e.d_ratio) = (ObservationStatus::OK, 1.0 + 0.01 * k as f64);
            // Published within the lag before this step: due only at the next one.
            let published = at - lag_ns / 2;
            let mut h = header(published - 20 * MS);
            h.published_ns = published;
            in_flight.push_back((e, h, after_steps));
            let hand_over =
                |t: &mut ControllerTask,
                 in_flight: &mut std::collections::VecDeque<(VisionEdges, Header, usize)>| {
                    while in_flight.front().is_some_and(|(_, _, wait)| *wait <= 1) {
                        let (e, h, _) = in_flight.pop_front().unwrap();
                        t.on_vision(&e, &h);
                    }
                    in_flight
                        .iter_mut()
                        .for_each(|(_, _, wait)| *wait = wait.saturating_sub(1));
                };
            if after_steps == 0 {
                hand_over(&mut t, &mut in_flight);
            }
            commands.extend(step(&mut t, &pitched, at).map(|p| (p.command.left_m_s, p.command.right_m_s)));
            if after_steps > 0 {
                hand_over(&mut t, &mut in_flight);
            }
        }
        (commands, t.drain_not_held().collect::<Vec<_>>())
    };
    let (prompt, none_late) = run(0);
    let (slower, still_none_late) = run(1);
    assert!(none_late.is_empty() && still_none_late.is_empty());
    assert_eq!(prompt, slower, "handed over after a step it was not yet due at");
    assert!(
        prompt.windows(2).any(|w| w[0] != w[1]),
        "the frames move the commands"
    );
    let (stalled, late) = run(2);
    assert!(
        matches!(late.as_slice(), [("input_late", n)] if *n > 50),
        "{late:?}"
    );
    assert_ne!(stalled, prompt, "a late frame is seen a step later");
}
