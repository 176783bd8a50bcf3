//! The filter finds a constant gyro bias from 10 Hz absolute updates (paper Fig. 4), and starts up
//! as it should: from the first tilt and heading, or from rest.

use crate::common;

use common::{Sim, settings};
use estimator::{AttitudeFilter, Fused, JplQuat, Status};
use nalgebra::Vector3;

const GYRO_HZ: f64 = 200.0;

/// A robot standing on the stairs (pitch 30°, heading 0.2 rad), absolute updates at 10 Hz.
fn run_static(
    bias: Vector3<f64>,
    seconds: f64,
    report_at: &[f64],
) -> (AttitudeFilter, Sim, Vec<(f64, Vector3<f64>)>) {
    let q0 = JplQuat::from_yaw_pitch_roll(0.2, 30f64.to_radians(), 0.05);
    let mut sim = Sim::new(q0, bias, |_| Vector3::zeros(), 7);
    sim.gyro_sigma = 0.01f64.to_radians() * GYRO_HZ.sqrt(); // QRS11 density 0.01 deg/s/√Hz
    let mut f = AttitudeFilter::new(settings());
    // Measurements first: no still period yet, so the initial bias is zero and must be learnt.
    assert_eq!(
        f.update_tilt(&sim.tilt_angles(0.2f64.to_radians())).unwrap(),
        Fused::ForInitialisation
    );
    assert_eq!(
        f.update_heading(&sim.heading(1f64.to_radians())).unwrap(),
        Fused::ForInitialisation
    );
    assert!(f.is_initialised());
    assert_eq!(f.estimate().unwrap().gyro_bias_rad_s, Vector3::zeros());
    let mut trace = Vec::new();
    let mut next_report = 0;
    let n = (seconds * GYRO_HZ) as usize;
    for k in 1..=n {
        let g = sim.step(1.0 / GYRO_HZ);
        f.propagate(sim.t, g).unwrap();
        if k % 20 == 0 {
            let _ = f.update_tilt(&sim.tilt_angles(0.2f64.to_radians()));
            let _ = f.update_heading(&sim.heading(1f64.to_radians()));
        }
        if next_report < report_at.len() && sim.t >= report_at[next_report] - 1e-9 {
            trace.push((sim.t, f.estimate().unwrap().gyro_bias_rad_s - bias));
            next_report += 1;
        }
    }
    (f, sim, trace)
}

#[test]
fn constant_bias_is_estimated_within_0_05_deg_s_in_30_s() {
    // About the QRS11's power-on bias (0.5 deg/s, the filter's prior 1-σ) on every axis.
    let bias = Vector3::new(0.4, -0.6, 0.5).map(f64::to_radians);
    let (f, sim, trace) = run_static(bias, 30.0, &[1.0, 2.0, 5.0, 10.0, 20.0, 30.0]);
    for (t, err) in &trace {
        let e = err.map(f64::to_degrees);
        println!(
            "t = {t:5.1} s: bias error [{:+.4} {:+.4} {:+.4}] deg/s",
            e.x, e.y, e.z
        );
    }
    let first = trace[0].1.amax();
    let last = trace.last().unwrap().1;
    assert!(
        first > 0.1f64.to_radians(),
        "not converged after 1 s yet: that is what this test shows"
    );
    assert!(
        last.amax() < 0.05f64.to_radians(),
        "bias error {:?} deg/s",
        last.map(f64::to_degrees)
    );
    let est = f.estimate().unwrap();
    assert_eq!(est.status, Status::Ok);
    assert!(est.q.angle_to(&sim.q) < 0.3f64.to_radians());
    // The filter's own uncertainty agrees: each bias 1-σ is below 0.05 deg/s.
    for i in 3..6 {
        assert!(est.covariance[(i, i)].sqrt() < 0.05f64.to_radians());
    }
    assert_eq!(f.counters().gyro.rejected.total(), 0);
    println!(
        "tilt {:?}, heading {:?}",
        f.counters().tilt,
        f.counters().laser_heading
    );
}

#[test]
fn initialising_until_a_tilt_and_a_heading_are_paired() {
    let mut f = AttitudeFilter::new(settings());
    assert_eq!(f.status(), Status::Initialising);
    assert!(f.estimate().is_none());
    let q0 = JplQuat::from_yaw_pitch_roll(-0.3, 0.4, 0.1);
    let mut sim = Sim::new(q0, Vector3::zeros(), |_| Vector3::zeros(), 1);
    f.update_tilt(&sim.tilt_angles(1e-3)).unwrap();
    assert!(f.estimate().is_none());
    // A heading 2 s later does not pair with a stale tilt (max_pairing_s = 0.5).
    for _ in 0..400 {
        let g = sim.step(0.005);
        f.propagate(sim.t, g).unwrap();
    }
    f.update_heading(&sim.heading(1e-3)).unwrap();
    assert!(!f.is_initialised());
    f.update_tilt(&sim.tilt_angles(1e-3)).unwrap();
    let e = f.estimate().expect("paired now");
    assert!(e.q.angle_to(&sim.q) < 0.01);
    assert!((e.heading_rad + 0.3).abs() < 0.01 && (e.pitch_rad - 0.4).abs() < 0.01);
}

#[test]
fn a_still_start_measures_the_bias_at_initialisation() {
    let bias = Vector3::new(0.4, -0.7, 0.3).map(f64::to_radians);
    let q0 = JplQuat::from_yaw_pitch_roll(0.0, 0.5, 0.0);
    let mut sim = Sim::new(q0, bias, |_| Vector3::zeros(), 3);
    sim.gyro_sigma = 0.01f64.to_radians() * GYRO_HZ.sqrt();
    let mut f = AttitudeFilter::new(settings());
    for _ in 0..(2.0 * GYRO_HZ) as usize {
        let g = sim.step(1.0 / GYRO_HZ);
        f.propagate(sim.t, g).unwrap();
    }
    f.update_tilt(&sim.tilt_angles(0.2f64.to_radians())).unwrap();
    f.update_heading(&sim.heading(1f64.to_radians())).unwrap();
    let e = f.estimate().unwrap();
    let err = (e.gyro_bias_rad_s - bias).amax().to_degrees();
    assert!(err < 0.02, "bias from 2 s of rest off by {err} deg/s");
}

/// The realtime set: the first tilt and heading arrive 0.9 s after the gyros started, the robot
/// still. The filter waits for the still window (estimator.toml `rest_min_s` = 1.0) instead of
/// starting from the bias prior, so the bias is known before the robot drives off.
#[test]
fn a_still_start_waits_for_its_rest_window_before_initialising() {
    let bias = Vector3::new(-1.0, 0.3, -0.2).map(f64::to_radians);
    let q0 = JplQuat::from_yaw_pitch_roll(0.0, 0.0, 0.0);
    let mut sim = Sim::new(q0, bias, |_| Vector3::zeros(), 11);
    sim.gyro_sigma = 0.01f64.to_radians() * GYRO_HZ.sqrt();
    let mut f = AttitudeFilter::new(settings());
    let run = |f: &mut AttitudeFilter, sim: &mut Sim, seconds: f64| {
        for _ in 0..(seconds * GYRO_HZ).round() as usize {
            let g = sim.step(1.0 / GYRO_HZ);
            f.propagate(sim.t, g).unwrap();
        }
    };
    run(&mut f, &mut sim, 0.9);
    f.update_tilt(&sim.tilt_angles(0.2f64.to_radians())).unwrap();
    f.update_heading(&sim.heading(1f64.to_radians())).unwrap();
    assert!(!f.is_initialised(), "0.9 s of a 1.0 s still window: wait");
    assert_eq!(f.status(), Status::Initialising);
    run(&mut f, &mut sim, 0.15);
    f.update_heading(&sim.heading(1f64.to_radians())).unwrap();
    let e = f.estimate().expect("the window is complete: initialised");
    let err = (e.gyro_bias_rad_s - bias).amax().to_degrees();
    assert!(err < 0.05, "bias from the 1.05 s rest off by {err} deg/s");
}

/// Once the robot has moved, no rest is waited for: the first pair initialises at once.
#[test]
fn a_moving_start_initialises_at_the_first_pair() {
    let q0 = JplQuat::from_yaw_pitch_roll(0.0, 0.2, 0.0);
    let mut sim = Sim::new(
        q0,
        Vector3::zeros(),
        |t| Vector3::new(0.0, 0.3 * (5.0 * t).sin(), 0.0),
        12,
    );
    sim.gyro_sigma = 0.01f64.to_radians() * GYRO_HZ.sqrt();
    let mut f = AttitudeFilter::new(settings());
    for _ in 0..(0.5 * GYRO_HZ) as usize {
        let g = sim.step(1.0 / GYRO_HZ);
        f.propagate(sim.t, g).unwrap();
    }
    f.update_tilt(&sim.tilt_angles(0.2f64.to_radians())).unwrap();
    f.update_heading(&sim.heading(1f64.to_radians())).unwrap();
    assert!(f.is_initialised(), "moving: nothing to wait for");
}

#[test]
fn accelerometer_tilt_converges_and_rejects_body_acceleration() {
    let q0 = JplQuat::from_yaw_pitch_roll(0.1, 0.3, -0.2);
    let mut sim = Sim::new(
        q0,
        Vector3::zeros(),
        |t| Vector3::new(0.0, 0.2 * (t).sin(), 0.1),
        5,
    );
    // A noiseless gyro would repeat 0.0 on x while y and z move: the stuck-axis detector (rightly)
    // drops such an axis, so the gyro gets its real noise.
    sim.gyro_sigma = 0.01f64.to_radians() * GYRO_HZ.sqrt();
    let mut f = AttitudeFilter::new(settings());
    f.update_tilt(&sim.specific_force(0.01)).unwrap();
    f.update_heading(&sim.heading(0.01)).unwrap();
    for k in 1..=2000 {
        let g = sim.step(0.005);
        f.propagate(sim.t, g).unwrap();
        if k % 20 == 0 {
            f.update_tilt(&sim.specific_force(0.01)).unwrap();
            f.update_heading(&sim.heading(0.01)).unwrap();
        }
    }
    let e = f.estimate().unwrap();
    let (_, p, r) = sim.q.yaw_pitch_roll();
    assert!((e.pitch_rad - p).abs() < 0.005 && (e.roll_rad - r).abs() < 0.005);
    assert!(
        e.tilt_sigma_rad < 0.005,
        "10 s of 10 Hz tilt at 0.01 rad is averaged: {}",
        e.tilt_sigma_rad
    );
    assert_eq!(f.counters().gyro.rejected.total(), 0);
    // 1.6 g: the robot is being hit or shaken, not tilted. (Up to 1.5 g a sample is taken with its
    // noise grown by the excess: see `tilt.accel_norm_gain`.)
    let mut shaken = sim.specific_force(0.01);
    if let estimator::TiltObservation::SpecificForce { body_m_s2, .. } = &mut shaken.observation {
        for x in body_m_s2.iter_mut() {
            *x *= 1.6;
        }
    }
    assert_eq!(
        f.update_tilt(&shaken),
        Err(estimator::Rejection::BodyAcceleration)
    );
    assert_eq!(
        f.counters()
            .tilt
            .rejected
            .get(estimator::Rejection::BodyAcceleration),
        1
    );
}

#[test]
fn resume_continues_from_a_published_estimate() {
    let (f, _, _) = run_static(Vector3::new(0.01, 0.0, -0.01), 5.0, &[]);
    let e = f.estimate().unwrap();
    let g = AttitudeFilter::resume(*f.settings(), &e).unwrap();
    assert_eq!(g.estimate().unwrap().q, e.q);
    assert_eq!(g.estimate().unwrap().gyro_bias_rad_s, e.gyro_bias_rad_s);
    let mut broken = e;
    broken.covariance[(0, 0)] = -1.0;
    assert!(AttitudeFilter::resume(*f.settings(), &broken).is_none());
    broken = e;
    broken.q.w = f64::NAN;
    assert!(AttitudeFilter::resume(*f.settings(), &broken).is_none());
}

#[test]
fn without_absolute_headings_the_status_says_the_heading_is_unobserved_until_one_comes() {
    let bias = Vector3::new(0.1, -0.1, 0.1).map(f64::to_radians);
    let (mut f, mut sim, _) = run_static(bias, 5.0, &[]);
    assert_eq!(f.status(), Status::Ok);
    let limit = settings().max_heading_fix_age_s;
    let mut degraded_after = None;
    for k in 1..=(3.0 * GYRO_HZ) as usize {
        let g = sim.step(1.0 / GYRO_HZ);
        f.propagate(sim.t, g).unwrap();
        if k % 20 == 0 {
            // The tilt sensor still works: only the walls are unseen.
            let _ = f.update_tilt(&sim.tilt_angles(0.2f64.to_radians()));
        }
        if degraded_after.is_none() && f.status() != Status::Ok {
            degraded_after = Some(k as f64 / GYRO_HZ);
        }
    }
    let after = degraded_after.expect("degraded without headings");
    assert!(
        (after - limit).abs() <= 0.1,
        "degraded {after:.2} s after the last heading (limit {limit} s)"
    );
    assert_eq!(f.status().name(), "degraded_heading_unobserved");
    let _ = f.update_heading(&sim.heading(1f64.to_radians()));
    assert_eq!(f.status(), Status::Ok, "one heading is enough to be OK again");
}
