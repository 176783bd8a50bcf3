//! The climb sequence on synthetic pitch profiles, through the whole controller.

use crate::common;

use controller::{
    AbortReason, Attitude, CommandStatus, Controller, ControllerParams, Inputs, Phase, WallAhead,
};

const ALPHA_DEG: f64 = 26.565;

/// A staircase climb seen by the tilt sensor: flat, nose up onto the first step, on the flight, level.
fn pitch_deg(t: f64) -> f64 {
    match t {
        t if t < 2.0 => 0.0,
        t if t < 3.0 => ALPHA_DEG * (t - 2.0),
        t if t < 10.0 => ALPHA_DEG + 1.5 * (7.0 * t).sin(), // bumps on the nosings
        t if t < 10.5 => ALPHA_DEG * (10.5 - t) / 0.5,
        _ => 0.0,
    }
}

fn inputs(t: f64, pitch_deg: f64, wall: Option<f64>) -> Inputs {
    Inputs {
        time_s: t,
        attitude: Some(Attitude {
            pitch_rad: pitch_deg.to_radians(),
            heading_rad: 0.0,
            yaw_rate_rad_s: 0.0,
            age_s: 0.005,
        }),
        centre: None,
        wall_ahead: wall.map(|d| WallAhead {
            distance_m: d,
            age_s: 0.05,
        }),
    }
}

struct Run {
    phases: Vec<Phase>,
    trace: Vec<(f64, controller::Command)>,
}

fn run(
    p: &ControllerParams,
    seconds: f64,
    pitch: impl Fn(f64) -> f64,
    wall: impl Fn(f64) -> Option<f64>,
) -> (Run, Controller) {
    let mut c = Controller::new(&common::robot(), p).unwrap();
    let mut phases = Vec::new();
    let mut trace = Vec::new();
    for k in 0..(seconds / common::period(p)) as usize {
        let t = k as f64 * common::period(p);
        let cmd = c.step(&inputs(t, pitch(t), wall(t)));
        if phases.last() != Some(&cmd.phase) {
            phases.push(cmd.phase);
        }
        trace.push((t, cmd));
    }
    (Run { phases, trace }, c)
}

fn at(run: &Run, t: f64) -> controller::Command {
    run.trace.iter().find(|(time, _)| *time >= t).unwrap().1
}

#[test]
fn a_climb_goes_through_every_phase_in_order() {
    let p = common::params();
    let robot = common::robot();
    let (run, c) = run(&p, 14.0, pitch_deg, |_| None);
    assert_eq!(
        run.phases,
        [
            Phase::Approach,
            Phase::Mount,
            Phase::Climb,
            Phase::Levelling,
            Phase::Done
        ]
    );
    // Approach: arms forward, approach speed (after the slew from standstill).
    let approach = at(&run, 1.5);
    assert_eq!(approach.arm_angle_deg, robot.arms.forward_angle_deg);
    assert!((approach.forward_speed_m_s - p.speeds.approach_m_s).abs() < 1e-9);
    // On the flight: climb speed, and the arms flat after the configured distance/time.
    let climbing = at(&run, 8.0);
    assert_eq!(climbing.phase, Phase::Climb);
    assert!((climbing.forward_speed_m_s - p.speeds.climb_m_s).abs() < 1e-9);
    assert_eq!(climbing.arm_angle_deg, robot.arms.flat_angle_deg);
    let first_flat = run
        .trace
        .iter()
        .find(|(_, c)| c.phase == Phase::Climb && c.arm_angle_deg == 0.0)
        .unwrap();
    let climb_start = run.trace.iter().find(|(_, c)| c.phase == Phase::Climb).unwrap().0;
    assert!(first_flat.0 - climb_start < p.sequencer.arms_flat_after_s + 0.05);
    // The end: stopped, done, and a landing report (no wall seen: the paper's abrupt landing).
    let end = run.trace.last().unwrap().1;
    assert_eq!(
        (end.left_m_s, end.right_m_s, end.status),
        (0.0, 0.0, CommandStatus::Stopped)
    );
    let landing = c.landing().expect("landing report");
    assert!(!landing.wall_seen);
    assert!((landing.forward_speed_m_s - p.speeds.climb_m_s).abs() < 1e-9);
    assert!(landing.time_s > 10.0 && landing.time_s < 10.5);
}

#[test]
fn done_only_after_the_pitch_stays_level_for_the_hold_time() {
    let p = common::params();
    let (run, _) = run(&p, 14.0, pitch_deg, |_| None);
    let levelling = run
        .trace
        .iter()
        .find(|(_, c)| c.phase == Phase::Levelling)
        .unwrap()
        .0;
    let done = run.trace.iter().find(|(_, c)| c.phase == Phase::Done).unwrap().0;
    let held = done - levelling;
    assert!(
        held >= p.sequencer.level_hold_s - 1e-9 && held < p.sequencer.level_hold_s + 0.05,
        "{held}"
    );
}

#[test]
fn a_dip_in_pitch_on_the_flight_is_not_the_top() {
    let p = common::params();
    // A short dip below the level threshold mid-flight (a bad tilt reading, a big bump).
    let dip = |t: f64| {
        if (7.0..7.2).contains(&t) {
            2.0
        } else {
            pitch_deg(t)
        }
    };
    let (run, _) = run(&p, 14.0, dip, |_| None);
    assert_eq!(
        run.phases,
        [
            Phase::Approach,
            Phase::Mount,
            Phase::Climb,
            Phase::Levelling,
            Phase::Climb,
            Phase::Levelling,
            Phase::Done
        ]
    );
    assert_eq!(at(&run, 8.0).phase, Phase::Climb);
}

#[test]
fn the_wall_ahead_slows_the_robot_to_the_landing_speed() {
    let p = common::params();
    // The wall at the top is seen from t = 4 s at 4.5 m, and is inside landing_wall_m by t = 8 s.
    let wall = |t: f64| (t >= 4.0).then(|| (4.5 - 0.75 * (t - 4.0)).max(0.5));
    let (run, c) = run(&p, 14.0, pitch_deg, wall);
    let landing = c.landing().unwrap();
    assert!(landing.wall_seen);
    assert!(
        (landing.forward_speed_m_s - p.speeds.landing_m_s).abs() < 1e-6,
        "{landing:?}"
    );
    // The speed never increases once the slow-down started, and respects the slew limit.
    let climb: Vec<_> = run
        .trace
        .iter()
        .filter(|(t, c)| *t > 4.0 && c.phase == Phase::Climb)
        .collect();
    for w in climb.windows(2) {
        let dv = w[1].1.forward_speed_m_s - w[0].1.forward_speed_m_s;
        assert!(
            dv <= 1e-12 && -dv <= p.speeds.accel_m_s2 * common::period(&p) + 1e-12,
            "dv {dv}"
        );
    }
}

#[test]
fn the_first_steps_seen_as_a_wall_at_the_foot_of_the_flight_do_not_slow_the_climb() {
    let p = common::params();
    let (clear, _) = run(&p, 14.0, pitch_deg, |_| None);
    let start = clear
        .trace
        .iter()
        .find(|(_, c)| c.phase == Phase::Climb)
        .expect("climbs")
        .0;
    // A wall 1.5 m ahead all through the approach, the mount and the first 0.3 s of the flight
    // (the tilted scan plane hitting the first risers), then nothing.
    let (steps, _) = run(&p, 14.0, pitch_deg, move |t| (t < start + 0.3).then_some(1.5));
    let top = |r: &Run| {
        r.trace
            .iter()
            .filter(|(_, c)| c.phase == Phase::Climb)
            .map(|(_, c)| c.forward_speed_m_s)
            .fold(0.0, f64::max)
    };
    assert!(top(&clear) > p.speeds.landing_m_s);
    assert!(
        (top(&steps) - top(&clear)).abs() < 1e-9,
        "climb speed {} with the early wall, {} without",
        top(&steps),
        top(&clear)
    );
}

#[test]
fn no_pitch_rise_aborts_the_approach_after_its_timeout() {
    let p = common::params();
    let (run, _) = run(&p, p.sequencer.approach_timeout_s + 1.0, |_| 0.0, |_| None);
    assert_eq!(
        run.phases,
        [Phase::Approach, Phase::Aborted(AbortReason::ApproachTimeout)]
    );
    let end = run.trace.last().unwrap().1;
    assert_eq!((end.left_m_s, end.right_m_s), (0.0, 0.0));
}

#[test]
fn tipping_backwards_aborts_and_keeps_the_arms_where_they_are() {
    let p = common::params();
    let steep = |t: f64| if t < 6.0 { pitch_deg(t) } else { 45.0 };
    let (run, _) = run(&p, 8.0, steep, |_| None);
    assert_eq!(
        *run.phases.last().unwrap(),
        Phase::Aborted(AbortReason::PitchTooSteep)
    );
    let before = at(&run, 5.9).arm_angle_deg;
    let end = run.trace.last().unwrap().1;
    assert_eq!(end.arm_angle_deg, before);
    assert_eq!(end.forward_speed_m_s, 0.0);
}

#[test]
fn reset_starts_a_new_climb() {
    let p = common::params();
    let (_, mut c) = run(&p, 14.0, pitch_deg, |_| None);
    assert_eq!(c.phase(), Phase::Done);
    c.reset();
    assert_eq!(c.phase(), Phase::Approach);
    assert!(c.landing().is_none());
    let cmd = c.step(&inputs(100.0, 0.0, None));
    assert_eq!(cmd.phase, Phase::Approach);
    assert_eq!(cmd.status, CommandStatus::Active);
}

/// The paper's robot drove onto the first step before it "would start the control algorithm":
/// with `steer_before_flight` off a robot put down 5 deg off the stairs drives straight on until
/// it is on the flight, and steers from then on; with it on, it turns toward the stairs at once.
#[test]
fn before_the_flight_the_tracks_run_straight_unless_told_to_hold_the_heading() {
    for steer in [false, true] {
        let mut p = common::params();
        p.sequencer.steer_before_flight = steer;
        let mut c = Controller::new(&common::robot(), &p).unwrap();
        let (mut before, mut on_flight) = (Vec::new(), Vec::new());
        for k in 0..(6.0 / common::period(&p)) as usize {
            let t = k as f64 * common::period(&p);
            let mut i = inputs(t, pitch_deg(t), None);
            if let Some(a) = i.attitude.as_mut() {
                a.heading_rad = 5f64.to_radians();
            }
            let cmd = c.step(&i);
            let difference = cmd.right_m_s - cmd.left_m_s;
            match cmd.phase {
                Phase::Approach | Phase::Mount if cmd.forward_speed_m_s > 0.05 => before.push(difference),
                Phase::Climb => on_flight.push(difference),
                _ => {}
            }
        }
        assert!(!before.is_empty() && !on_flight.is_empty(), "steer {steer}");
        let straight = before.iter().all(|d| d.abs() < 1e-12);
        assert_eq!(straight, !steer, "steer {steer}: {before:?}");
        // Positive heading (CCW) is corrected clockwise: the left track faster.
        assert!(
            on_flight.iter().any(|d| *d < -0.01),
            "steer {steer}: {on_flight:?}"
        );
    }
}
