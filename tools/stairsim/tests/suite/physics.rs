//! Physics invariants of the plant.

use crate::common;
use common::*;
use stairsim::vehicle::Phase;
use stairsim::{Command, Outcome, Simulator, run_climb};

#[test]
fn with_no_disturbance_a_perfect_start_and_equal_speeds_the_robot_climbs_straight() {
    let rep = run_climb(&quiet_scenario(), &robot(), 7, &mut OpenLoop::new(0.5));
    assert_eq!(rep.outcome, Outcome::ReachedTop);
    assert_eq!(rep.wall_contacts, 0);
    for t in &rep.truth {
        assert!(t.heading.abs() < 1e-12 && t.y.abs() < 1e-12, "{t:?}");
    }
    assert_eq!(rep.theta_rms_deg, Some(0.0));
    let v = rep.v_eff_cm_s.unwrap();
    assert!(
        v > 20.0 && v < 50.0,
        "commanded 50 cm/s, slip and drive droop cost some: {v}"
    );
}

#[test]
fn speeds_stay_within_the_drive_limits_and_below_the_command_on_the_flight() {
    let robot = robot();
    let mut a = OpenLoop::new(1.2);
    let rep = run_climb(&scenario(), &robot, 3, &mut a);
    let vmax = robot.tracks.max_speed_m_s;
    for t in &rep.truth {
        assert!(t.speed.abs() <= vmax + 0.05, "{t:?}");
        assert!(t.track_speed.iter().all(|s| s.abs() <= vmax + 0.05), "{t:?}");
        if t.phase == Phase::Flight {
            assert!(
                t.speed < 1.2,
                "gravity and slip: ground speed below the command on the flight {t:?}"
            );
        }
    }
}

/// The paper's open-loop model: theta'' = (k_grav/I_z) theta - (k_veh/I_z) theta'. Its unstable
/// eigenvalue must show in the simulated heading with equal track commands on the flight (turning
/// resistance off, since the paper carries it as a constant input, not a damping).
#[test]
fn open_loop_heading_diverges_at_the_rate_of_the_paper_model() {
    let mut robot = robot();
    robot.tracks.lateral_resistance_coeff = 0.0;
    let scenario = quiet_scenario();
    let mut sim = Simulator::new(&scenario, &robot, 1);
    let cmd = climb_onto_the_flight(&mut sim);
    let mut out = Vec::new();
    sim.vehicle_mut().state.theta = 0.5f64.to_radians();
    let mut samples = Vec::new();
    for k in 0..2500 {
        sim.step(&cmd, &mut |_| false, &mut out);
        out.clear();
        if k % 100 == 0 {
            samples.push((sim.time(), sim.truth().heading));
        }
    }
    let (t0, th0) = samples[5];
    let (t1, th1) = *samples.last().unwrap();
    let measured = (th1 / th0).ln() / (t1 - t0);
    let model = sim.vehicle().model.clone();
    let predicted = model.open_loop_divergence_rate(sim.staircase().inclination());
    eprintln!("open-loop divergence: measured {measured:.4} 1/s, paper model {predicted:.4} 1/s");
    assert!(th1 > th0, "the heading error grows by itself");
    assert!(
        (measured - predicted).abs() < 0.2 * predicted,
        "measured {measured:.4} 1/s, paper model {predicted:.4} 1/s"
    );
}

/// Climbs straight (open loop) until well onto the flight with the arms flat; returns the command
/// it holds there. The heading is held at 0 on the way, whatever torques the scenario has.
fn climb_onto_the_flight(sim: &mut Simulator) -> Command {
    use stairsim::Autonomy;
    let mut a = OpenLoop::new(0.4);
    let mut out = Vec::new();
    let mut cmd = Command::default();
    while !(sim.truth().phase == Phase::Flight && sim.truth().x > 1.2 && sim.truth().arm.abs() < 1e-6) {
        if ((sim.time() * 1000.0).round() as u64).is_multiple_of(33) {
            cmd = a.command(sim.time());
        }
        sim.step(&cmd, &mut |_| false, &mut out);
        for d in out.drain(..) {
            if let stairsim::Delivery::Tilt(s) = d {
                a.on_tilt(sim.time(), &s);
            }
        }
        let st = &mut sim.vehicle_mut().state;
        (st.y, st.theta, st.omega, st.v_lat) = (0.0, 0.0, 0.0, 0.0);
        assert!(sim.time() < 20.0);
    }
    cmd
}

/// The grip asymmetry is one of cleats on edges (paper section 6.3: the force passes "almost
/// continuously when the vehicle is facing directly up the stairs, and never when the vehicle is
/// facing slightly angled"). Straight up the flight it turns the robot as much as a torque that
/// ignores the cleats; turned 25 deg across the edges it hardly turns it at all.
#[test]
fn the_grip_asymmetry_turns_the_robot_only_as_far_as_the_cleats_engage() {
    // Heading change over 60 ms from `theta0_deg` on the flight, same seed, same torque series
    // (short, so that straight up the flight the heading it makes stays inside the cleats band).
    let turn = |theta0_deg: f64, torque: bool, follows: bool| {
        let mut s = quiet_scenario();
        s.disturbance.yaw_torque = scenario().disturbance.yaw_torque;
        if !torque {
            s.disturbance.yaw_torque.std_at_ref_nm = 0.0;
        }
        s.disturbance.yaw_torque.follows_cleat_engagement = follows;
        let mut sim = Simulator::new(&s, &robot(), 3);
        let cmd = climb_onto_the_flight(&mut sim);
        sim.vehicle_mut().state.theta = theta0_deg.to_radians();
        let mut out = Vec::new();
        for _ in 0..60 {
            sim.step(&cmd, &mut |_| false, &mut out);
            out.clear();
        }
        (sim.truth().heading - theta0_deg.to_radians()).to_degrees()
    };
    let by_torque =
        |theta0_deg: f64, follows: bool| turn(theta0_deg, true, follows) - turn(theta0_deg, false, follows);
    let (straight_follows, straight_full) = (by_torque(0.0, true), by_torque(0.0, false));
    let (angled_follows, angled_full) = (by_torque(25.0, true), by_torque(25.0, false));
    eprintln!(
        "turn by the torque: straight {straight_follows:.3} / {straight_full:.3} deg, \
         at 25 deg {angled_follows:.3} / {angled_full:.3} deg (engagement-following / full)"
    );
    assert!(
        straight_full.abs() > 0.2,
        "the torque turns the robot: {straight_full} deg"
    );
    assert!(
        (straight_follows - straight_full).abs() < 0.1 * straight_full.abs(),
        "straight up, the cleats engage: {straight_follows} against {straight_full} deg"
    );
    assert!(angled_full.abs() > 0.5, "{angled_full} deg");
    assert!(
        angled_follows.abs() < 0.1 * angled_full.abs(),
        "across the edges the cleats skate: {angled_follows} against {angled_full} deg"
    );
}

#[test]
fn without_the_arms_the_first_riser_stops_the_robot() {
    let mut a = OpenLoop::new(0.5);
    a.flat_after_s = -1.0;
    struct Flat(OpenLoop);
    impl stairsim::Autonomy for Flat {
        fn command(&mut self, t: f64) -> Command {
            Command {
                arm_rad: 0.0,
                ..self.0.command(t)
            }
        }
    }
    let rep = run_climb(&quiet_scenario(), &robot(), 1, &mut Flat(a));
    assert_eq!(rep.outcome, Outcome::Stuck);
    let last = rep.truth.last().unwrap();
    assert!(last.x < 0.0 && last.pitch.abs() < 0.05, "{last:?}");
}

/// A robot put down at an angle meets the first riser with one arm before the other. That arm
/// rides onto the nosing while the other track is still on the floor; the first must not then be
/// judged against the riser from the body's mean pitch (below the nosing it already rides) and
/// stopped there for good, as it was: every open-loop start at 9 deg got stuck at the first step.
#[test]
fn a_robot_meeting_the_first_riser_at_an_angle_still_gets_onto_the_flight() {
    for heading_deg in [-9.0, -5.0, 5.0, 9.0] {
        let mut s = quiet_scenario();
        s.start.heading_deg = heading_deg;
        let rep = run_climb(&s, &robot(), 1, &mut OpenLoop::new(0.3));
        let on_flight = rep
            .truth
            .iter()
            .any(|t| t.phase == Phase::Flight && t.pitch > 20f64.to_radians() && t.x > 0.3);
        assert!(
            on_flight,
            "{heading_deg} deg: {:?}, last {:?}",
            rep.outcome,
            rep.truth.last()
        );
    }
}

#[test]
fn walls_cannot_be_passed_and_each_scrape_is_counted() {
    let mut s = quiet_scenario();
    s.start.lateral_offset_m = 0.4;
    s.start.heading_deg = 20.0;
    let rep = run_climb(&s, &robot(), 1, &mut OpenLoop::new(0.5));
    assert!(rep.wall_contacts >= 1, "{:?}", rep.outcome);
    let half = 0.75;
    for t in &rep.truth {
        // O stays at least half the body's width (minus a little penetration) from the wall.
        assert!(
            t.d_left > 0.25 * t.heading.cos() - 0.05 && t.d_right > 0.2,
            "{t:?}"
        );
        assert!(t.y < half);
    }
}

#[test]
fn the_same_seed_gives_the_same_climb_and_another_seed_does_not() {
    let (s, r) = (scenario(), robot());
    let a = run_climb(&s, &r, 11, &mut OpenLoop::new(0.6));
    let b = run_climb(&s, &r, 11, &mut OpenLoop::new(0.6));
    let c = run_climb(&s, &r, 12, &mut OpenLoop::new(0.6));
    assert_eq!(a, b);
    assert_ne!(a.truth, c.truth);
}
