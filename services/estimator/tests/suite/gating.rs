//! Mahalanobis gating: outliers are refused and counted, normal samples pass with the χ² statistics
//! a consistent filter must show, and a filter that is itself wrong recovers through the override.

use crate::common;

use common::{Sim, heading_error, settings};
use estimator::{AttitudeFilter, Fused, JplQuat, Rejection, TiltObservation};
use nalgebra::Vector3;

const DT: f64 = 0.005;

fn sim() -> Sim {
    let q0 = JplQuat::from_yaw_pitch_roll(0.0, 0.5, 0.1);
    let mut s = Sim::new(
        q0,
        Vector3::new(0.002, 0.0, -0.003),
        |t| Vector3::new(0.0, 0.05, 0.2 * (0.5 * t).sin()),
        21,
    );
    s.gyro_sigma = 0.01f64.to_radians() * (1.0 / DT).sqrt();
    s
}

/// Run `seconds` with 10 Hz tilt and heading; returns the mean heading d² of the accepted updates.
fn run(f: &mut AttitudeFilter, s: &mut Sim, seconds: f64) -> f64 {
    let (mut sum, mut n) = (0.0, 0);
    for k in 1..=(seconds / DT) as usize {
        let g = s.step(DT);
        f.propagate(s.t, g).unwrap();
        if k % 20 == 0 {
            let _ = f.update_tilt(&s.tilt_angles(0.2f64.to_radians()));
            if let Ok(Fused::Updated { mahalanobis_sq, .. }) = f.update_heading(&s.heading(1f64.to_radians()))
            {
                sum += mahalanobis_sq;
                n += 1;
            }
        }
    }
    sum / n.max(1) as f64
}

fn started() -> (AttitudeFilter, Sim) {
    let mut s = sim();
    let mut f = AttitudeFilter::new(settings());
    f.update_tilt(&s.tilt_angles(0.2f64.to_radians())).unwrap();
    f.update_heading(&s.heading(1f64.to_radians())).unwrap();
    (f, s)
}

#[test]
fn accepted_innovations_have_chi_square_statistics() {
    let (mut f, mut s) = started();
    run(&mut f, &mut s, 5.0);
    let mean_d2 = run(&mut f, &mut s, 30.0);
    // 1 degree of freedom: E[d²] = 1 for a consistent filter (the gyro noise it assumes is twice the
    // simulated one, so a little below 1).
    assert!((0.5..1.3).contains(&mean_d2), "mean d² = {mean_d2}");
    assert!(f.counters().laser_heading.rejected.get(Rejection::Gated) <= 2);
}

#[test]
fn a_heading_outlier_is_refused_and_changes_nothing() {
    let (mut f, mut s) = started();
    run(&mut f, &mut s, 5.0);
    let before = f.estimate().unwrap();
    let mut wild = s.heading(1f64.to_radians());
    wild.heading_rad += 20f64.to_radians(); // a wall misread as the stairwell
    assert_eq!(f.update_heading(&wild), Err(Rejection::Gated));
    assert_eq!(f.estimate().unwrap(), before);
    assert_eq!(f.counters().laser_heading.rejected.get(Rejection::Gated), 1);
}

#[test]
fn a_tilt_outlier_is_refused() {
    let (mut f, mut s) = started();
    run(&mut f, &mut s, 5.0);
    let mut wild = s.tilt_angles(0.2f64.to_radians());
    if let TiltObservation::Angles { roll_rad, .. } = &mut wild.observation {
        *roll_rad += 5f64.to_radians();
    }
    let before = f.counters().tilt.rejected.get(Rejection::Gated);
    assert_eq!(f.update_tilt(&wild), Err(Rejection::Gated));
    assert_eq!(f.counters().tilt.rejected.get(Rejection::Gated), before + 1);
}

#[test]
fn a_wrong_filter_recovers_through_the_gate_override() {
    // Initialised 40° off in heading with a confident covariance: every honest heading fails the gate.
    let mut s = sim();
    let mut f = AttitudeFilter::new(settings());
    f.update_tilt(&s.tilt_angles(0.2f64.to_radians())).unwrap();
    let mut wrong = s.heading(1e-3);
    wrong.heading_rad += 40f64.to_radians();
    f.update_heading(&wrong).unwrap();
    assert!(heading_error(&f.estimate().unwrap().q, &s.q).abs() > 39f64.to_radians());
    run(&mut f, &mut s, 20.0);
    let c = f.counters().laser_heading;
    assert!(c.rejected.get(Rejection::Gated) >= 30, "{c:?}");
    assert!(c.gate_overrides >= 1, "{c:?}");
    let err = heading_error(&f.estimate().unwrap().q, &s.q).abs();
    assert!(err < 1f64.to_radians(), "still {} deg off", err.to_degrees());
}
