//! Bad input is refused with a reason, counted, and never produces a NaN; gaps and stuck axes are
//! propagated with honestly growing uncertainty and a degraded status.

use crate::common;

use common::{Sim, settings};
use estimator::{
    AttitudeFilter, Degradation, HeadingMeasurement, HeadingModel, HeadingSource, JplQuat, Rejection, Status,
    TiltMeasurement, TiltObservation,
};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DT: f64 = 0.005;

fn running_filter(seconds: f64) -> (AttitudeFilter, Sim) {
    let q0 = JplQuat::from_yaw_pitch_roll(0.1, 0.5, 0.0);
    let mut sim = Sim::new(
        q0,
        Vector3::zeros(),
        |t| Vector3::new(0.02 * t.sin(), 0.03, -0.02),
        9,
    );
    sim.gyro_sigma = 0.01f64.to_radians() * (1.0 / DT).sqrt();
    let mut f = AttitudeFilter::new(settings());
    f.update_tilt(&sim.tilt_angles(0.003)).unwrap();
    f.update_heading(&sim.heading(0.01)).unwrap();
    for k in 1..=(seconds / DT) as usize {
        let g = sim.step(DT);
        f.propagate(sim.t, g).unwrap();
        if k % 20 == 0 {
            f.update_tilt(&sim.tilt_angles(0.003)).unwrap();
            f.update_heading(&sim.heading(0.01)).unwrap();
        }
    }
    (f, sim)
}

#[test]
fn bad_gyro_samples_are_refused_and_counted() {
    let (mut f, sim) = running_filter(2.0);
    let before = f.estimate().unwrap();
    let t = sim.t;
    assert_eq!(
        f.propagate(t + DT, [f64::NAN, 0.0, 0.0]),
        Err(Rejection::NonFinite)
    );
    assert_eq!(
        f.propagate(t + DT, [0.0, f64::INFINITY, 0.0]),
        Err(Rejection::NonFinite)
    );
    assert_eq!(f.propagate(f64::NAN, [0.0, 0.0, 0.0]), Err(Rejection::NonFinite));
    assert_eq!(f.propagate(t + DT, [0.0, 0.0, 5.0]), Err(Rejection::OutOfRange)); // 286 deg/s > 200
    assert_eq!(f.propagate(t, [0.0; 3]), Err(Rejection::TimeNotIncreasing));
    assert_eq!(f.propagate(t - 1.0, [0.0; 3]), Err(Rejection::TimeNotIncreasing));
    let after = f.estimate().unwrap();
    assert_eq!(
        (after.q, after.covariance, after.gyro_bias_rad_s),
        (before.q, before.covariance, before.gyro_bias_rad_s),
        "refused samples change nothing"
    );
    // But faulty ones make the estimate say it is degraded for a while.
    assert_eq!(after.status, Status::Degraded(Degradation::InputFault));
    let r = &f.counters().gyro.rejected;
    assert_eq!(
        (r.get(Rejection::NonFinite), r.get(Rejection::OutOfRange)),
        (3, 1)
    );
    assert_eq!(r.get(Rejection::TimeNotIncreasing), 2);
}

#[test]
fn bad_tilt_and_heading_samples_are_refused_and_counted() {
    let (mut f, mut sim) = running_filter(1.0);
    let before = f.estimate().unwrap();
    let angles = |p: f64, r: f64, v: f64| TiltMeasurement {
        t: sim.t,
        observation: TiltObservation::Angles {
            pitch_rad: p,
            roll_rad: r,
            variance_rad2: v,
        },
    };
    assert_eq!(
        f.update_tilt(&angles(f64::NAN, 0.0, 1e-4)),
        Err(Rejection::NonFinite)
    );
    assert_eq!(
        f.update_tilt(&angles(0.5, 0.0, -1e-4)),
        Err(Rejection::InvalidVariance)
    );
    assert_eq!(
        f.update_tilt(&angles(0.5, 0.0, 0.0)),
        Err(Rejection::InvalidVariance)
    );
    assert_eq!(
        f.update_tilt(&angles(0.5, 0.0, f64::INFINITY)),
        Err(Rejection::NonFinite)
    );
    assert_eq!(f.update_tilt(&angles(1.0, 0.0, 1e-4)), Err(Rejection::OutOfRange)); // 57 deg > 50
    let force = |a: [f64; 3]| TiltMeasurement {
        t: sim.t,
        observation: TiltObservation::SpecificForce {
            body_m_s2: a,
            variance_rad2: 1e-4,
        },
    };
    assert_eq!(f.update_tilt(&force([0.0, 0.0, 0.0])), Err(Rejection::OutOfRange));
    assert_eq!(
        f.update_tilt(&force([0.0, f64::NAN, 9.8])),
        Err(Rejection::NonFinite)
    );
    assert_eq!(
        f.update_tilt(&force([0.0, 0.0, 16.0])), // 63 % above g
        Err(Rejection::BodyAcceleration)
    );
    let heading = |h: f64, v: f64, t: f64| HeadingMeasurement {
        t,
        heading_rad: h,
        variance_rad2: v,
        source: HeadingSource::Vision,
        model: HeadingModel::Yaw,
    };
    assert_eq!(
        f.update_heading(&heading(f64::NAN, 1e-4, sim.t)),
        Err(Rejection::NonFinite)
    );
    assert_eq!(
        f.update_heading(&heading(0.1, 1e-4, f64::NAN)),
        Err(Rejection::NonFinite)
    );
    assert_eq!(
        f.update_heading(&heading(0.1, 0.0, sim.t)),
        Err(Rejection::InvalidVariance)
    );
    let after = f.estimate().unwrap();
    assert_eq!((after.q, after.covariance), (before.q, before.covariance));
    assert_eq!(after.status, Status::Degraded(Degradation::InputFault));
    assert_eq!(f.counters().tilt.rejected.total(), 8);
    assert_eq!(f.counters().vision_heading.rejected.total(), 3);
    // Headings far out of (−π, π] are wrapped, not refused: 2π + true is the true heading.
    let h = heading(std::f64::consts::TAU + sim.yaw(), 1e-4, sim.t);
    assert!(f.update_heading(&h).is_ok());
    let _ = sim.step(DT);
}

#[test]
fn a_gyro_gap_grows_the_covariance_honestly_and_degrades_the_status() {
    let (mut f, mut sim) = running_filter(3.0);
    let e0 = f.estimate().unwrap();
    assert_eq!(e0.status, Status::Ok);
    let t0 = sim.t;
    // The gyro goes silent for 1 s; the shell coasts at 100 Hz.
    let mut sigma_prev = e0.heading_sigma_rad;
    for k in 1..=100 {
        f.coast(t0 + k as f64 * 0.01);
        let e = f.estimate().unwrap();
        assert!(e.heading_sigma_rad >= sigma_prev - 1e-15);
        sigma_prev = e.heading_sigma_rad;
        if k > 10 {
            assert_eq!(e.status, Status::Degraded(Degradation::GyroGap));
        }
    }
    let e1 = f.estimate().unwrap();
    // Zero-rate hold over 1 s with a 30 deg/s unknown rate: about 30 deg of 1-σ, nothing invented.
    assert!(
        e1.heading_sigma_rad > 20f64.to_radians(),
        "{}",
        e1.heading_sigma_rad.to_degrees()
    );
    assert!(e1.q.angle_to(&e0.q) < 1e-12, "zero-rate hold keeps the attitude");
    // The gyro returns (the truth moved meanwhile).
    for _ in 0..200 {
        let _ = sim.step(DT);
    }
    let g = sim.step(DT);
    assert!(f.propagate(sim.t, g).unwrap().after_gap);
    assert_eq!(f.counters().gyro_gaps, 1);
    // Absolute updates pull it back (no gating trouble: the covariance admits the error).
    for k in 1..=(2.0 / DT) as usize {
        let g = sim.step(DT);
        f.propagate(sim.t, g).unwrap();
        if k % 20 == 0 {
            f.update_tilt(&sim.tilt_angles(0.003)).unwrap();
            f.update_heading(&sim.heading(0.01)).unwrap();
        }
    }
    let e2 = f.estimate().unwrap();
    assert!(e2.q.angle_to(&sim.q) < 0.01, "{}", e2.q.angle_to(&sim.q));
    assert_eq!(e2.status, Status::Ok);
}

#[test]
fn a_gap_without_coasting_is_caught_by_the_next_sample() {
    let (mut f, mut sim) = running_filter(1.0);
    for _ in 0..40 {
        let _ = sim.step(DT); // 0.2 s lost
    }
    let g = sim.step(DT);
    let out = f.propagate(sim.t, g).unwrap();
    assert!(out.after_gap);
    let e = f.estimate().unwrap();
    assert_eq!(e.status, Status::Degraded(Degradation::GyroGap));
    assert!(e.heading_sigma_rad > 5f64.to_radians());
}

#[test]
fn a_stuck_axis_is_dropped_counted_and_its_uncertainty_grows() {
    let (mut f, mut sim) = running_filter(2.0);
    let sigma0 = f.estimate().unwrap().covariance[(2, 2)].sqrt();
    let stuck_value = 0.0123;
    let mut stuck_seen = 0;
    for _ in 0..300 {
        let mut g = sim.step(DT);
        g[2] = stuck_value;
        let out = f.propagate(sim.t, g).unwrap();
        stuck_seen += usize::from(out.stuck_axes[2]);
        assert!(!out.stuck_axes[0] && !out.stuck_axes[1]);
    }
    // Detected after stuck_samples = 100 repeats; the 200 samples after are dropped on z.
    assert_eq!(stuck_seen, 200);
    assert_eq!(f.counters().gyro.rejected.get(Rejection::StuckAxis), 200);
    let e = f.estimate().unwrap();
    assert_eq!(e.status, Status::Degraded(Degradation::GyroAxisStuck));
    assert!(e.covariance[(2, 2)].sqrt() > 10.0 * sigma0);
    // The axis moves again: trusted from the next sample on.
    let g = sim.step(DT);
    assert!(!f.propagate(sim.t, g).unwrap().stuck_axes[2]);
}

#[test]
fn random_garbage_never_panics_and_never_yields_a_nan() {
    let (mut f, mut sim) = running_filter(0.5);
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let specials = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        0.0,
        -0.0,
        1e308,
        -1e308,
        1e-308,
    ];
    let pick = |rng: &mut ChaCha8Rng, normal: f64| {
        if rng.random_bool(0.2) {
            specials[rng.random_range(0..specials.len())]
        } else {
            normal
        }
    };
    for _ in 0..5000 {
        let g = sim.step(DT);
        let t = if rng.random_bool(0.05) {
            sim.t - rng.random::<f64>()
        } else {
            sim.t
        };
        let g = [pick(&mut rng, g[0]), pick(&mut rng, g[1]), pick(&mut rng, g[2])];
        let _ = f.propagate(pick(&mut rng, t), g);
        if rng.random_bool(0.1) {
            let mut m = sim.tilt_angles(0.003);
            let back = rng.random::<f64>() * 0.6;
            m.t = pick(&mut rng, sim.t - back);
            if let TiltObservation::Angles {
                pitch_rad,
                variance_rad2,
                ..
            } = &mut m.observation
            {
                let jump = rng.random::<f64>() - 0.5;
                *pitch_rad = pick(&mut rng, *pitch_rad + jump);
                *variance_rad2 = pick(&mut rng, *variance_rad2);
            }
            let _ = f.update_tilt(&m);
        }
        if rng.random_bool(0.1) {
            let mut m = sim.heading(0.01);
            let back = rng.random::<f64>() * 0.6;
            m.t = pick(&mut rng, sim.t - back);
            let jump = 3.0 * (rng.random::<f64>() - 0.5);
            m.heading_rad = pick(&mut rng, m.heading_rad + jump);
            m.variance_rad2 = pick(&mut rng, m.variance_rad2);
            let _ = f.update_heading(&m);
        }
        if rng.random_bool(0.01) {
            f.coast(sim.t + rng.random::<f64>());
        }
        let e = f.estimate().expect("stays initialised");
        assert!(e.q.is_finite() && e.covariance.iter().all(|x| x.is_finite()));
        assert!(e.heading_rad.is_finite() && e.pitch_rad.is_finite() && e.roll_rad.is_finite());
        assert!(e.gyro_bias_rad_s.iter().all(|x| x.is_finite()));
        assert!(e.covariance.cholesky().is_some());
    }
    let c = f.counters();
    assert!(
        c.gyro.rejected.total() > 500
            && c.tilt.rejected.total() > 50
            && c.laser_heading.rejected.total() > 50
    );
}

/// The faulty inputs of issue 14: each refused under its reason, counted, and the estimate
/// reported degraded (not confident) meanwhile.
mod faults {
    use super::*;

    fn assert_degraded_by_fault(f: &AttitudeFilter) {
        assert_eq!(
            f.estimate().unwrap().status,
            Status::Degraded(Degradation::InputFault)
        );
    }

    /// Runs on with good samples until the hold has passed: the status is OK again.
    fn recovers(f: &mut AttitudeFilter, sim: &mut Sim) {
        for k in 1..=400 {
            let g = sim.step(DT);
            f.propagate(sim.t, g).unwrap();
            if k % 20 == 0 {
                f.update_tilt(&sim.tilt_angles(0.003)).unwrap();
                f.update_heading(&sim.heading(0.01)).unwrap();
            }
        }
        let e = f.estimate().unwrap();
        assert_eq!(e.status, Status::Ok);
        assert!(e.q.angle_to(&sim.q) < 0.01, "{}", e.q.angle_to(&sim.q));
    }

    #[test]
    fn a_saturated_accelerometer_is_refused() {
        let (mut f, mut sim) = running_filter(1.0);
        assert_eq!(f.estimate().unwrap().status, Status::Ok);
        let mut s = *f.settings();
        s.limits.accel_range_m_s2 = 16.0 * 9.80665;
        let mut f2 = AttitudeFilter::resume(s, &f.estimate().unwrap()).unwrap();
        let mut m = sim.specific_force(0.003);
        if let TiltObservation::SpecificForce { body_m_s2, .. } = &mut m.observation {
            body_m_s2[0] = 16.0 * 9.80665; // pinned at full scale
        }
        assert_eq!(f2.update_tilt(&m), Err(Rejection::Saturated));
        assert_eq!(f2.counters().tilt.rejected.get(Rejection::Saturated), 1);
        assert_degraded_by_fault(&f2);
        // The robot's inclinometer pins its angles at its ±50° range.
        let pinned = TiltMeasurement {
            t: sim.t,
            observation: TiltObservation::Angles {
                pitch_rad: 50f64.to_radians(),
                roll_rad: 0.0,
                variance_rad2: 1e-4,
            },
        };
        assert_eq!(f.update_tilt(&pinned), Err(Rejection::Saturated));
        assert_degraded_by_fault(&f);
        recovers(&mut f, &mut sim);
        // Or the sensor says so itself (the TCM2's E002), and the shell refuses it for it.
        f.refuse_tilt(Rejection::Saturated);
        assert_eq!(f.counters().tilt.rejected.get(Rejection::Saturated), 2);
        assert_degraded_by_fault(&f);
    }

    #[test]
    fn a_nan_is_refused_and_degrades_for_the_hold() {
        let (mut f, mut sim) = running_filter(1.0);
        let t = sim.t;
        assert_eq!(
            f.propagate(t + DT, [0.0, f64::NAN, 0.0]),
            Err(Rejection::NonFinite)
        );
        assert_degraded_by_fault(&f);
        recovers(&mut f, &mut sim);
    }

    #[test]
    fn a_stamp_that_jumps_forward_is_refused_then_a_confirmed_new_time_line_is_followed() {
        let (mut f, mut sim) = running_filter(1.0);
        let before = f.estimate().unwrap();
        let t0 = sim.t;
        // One wild stamp, 1000 s ahead, among good samples: refused, nothing moves.
        let g = sim.step(DT);
        assert_eq!(f.propagate(t0 + 1000.0, g), Err(Rejection::TimeJump));
        assert_eq!(f.estimate().unwrap().q, before.q);
        assert_degraded_by_fault(&f);
        let g = sim.step(DT);
        f.propagate(sim.t, g).unwrap();
        assert_eq!(f.counters().gyro.rejected.get(Rejection::TimeJump), 1);
        // The clock really jumps by 1000 s and stays there: refused until 20 samples agree, then
        // followed (no lock-out), degraded as after a gap, with the attitude's uncertainty grown.
        let offset = 1000.0;
        let mut refused = 0;
        for _ in 0..30 {
            let g = sim.step(DT);
            if f.propagate(sim.t + offset, g).is_err() {
                refused += 1;
            }
        }
        assert_eq!(refused, 20);
        assert_eq!(f.counters().gyro_rebases, 1);
        let e = f.estimate().unwrap();
        assert_eq!(e.status, Status::Degraded(Degradation::GyroGap));
        assert!(e.tilt_sigma_rad > 5.0 * before.tilt_sigma_rad);
        assert!(e.covariance.cholesky().is_some());
        // The other sensors' stamps jumped with it.
        for k in 1..=400 {
            let g = sim.step(DT);
            f.propagate(sim.t + offset, g).unwrap();
            if k % 20 == 0 {
                let mut m = sim.tilt_angles(0.003);
                m.t += offset;
                f.update_tilt(&m).unwrap();
                let mut h = sim.heading(0.01);
                h.t += offset;
                f.update_heading(&h).unwrap();
            }
        }
        let e = f.estimate().unwrap();
        assert_eq!(e.status, Status::Ok);
        assert!(e.q.angle_to(&sim.q) < 0.01);
    }

    #[test]
    fn a_stamp_that_jumps_back_is_refused() {
        let (mut f, mut sim) = running_filter(1.0);
        let g = sim.step(DT);
        assert_eq!(f.propagate(sim.t - 5.0, g), Err(Rejection::TimeNotIncreasing));
        assert_degraded_by_fault(&f);
        // The clock went back 5 s for good: the refused sample above and 19 after it agree, then
        // the new time line is followed.
        let mut refused = 0;
        for _ in 0..30 {
            let g = sim.step(DT);
            refused += usize::from(f.propagate(sim.t - 5.0, g).is_err());
        }
        assert_eq!(refused, 19);
        assert_eq!(f.counters().gyro.rejected.get(Rejection::TimeNotIncreasing), 20);
        assert_eq!(f.counters().gyro_rebases, 1);
        assert!(f.estimate().unwrap().covariance.cholesky().is_some());
    }

    #[test]
    fn a_gyro_frozen_at_one_value_is_stuck_on_every_axis() {
        let (mut f, mut sim) = running_filter(1.0);
        let sigma0 = f.estimate().unwrap().heading_sigma_rad;
        let frozen = sim.step(DT);
        for _ in 0..200 {
            let _ = sim.step(DT);
            let out = f.propagate(sim.t, frozen).unwrap();
            let _ = out;
        }
        // 100 repeats make it stuck; the 100 samples after are each dropped on all three axes.
        assert_eq!(f.counters().gyro.rejected.get(Rejection::StuckAxis), 300);
        let e = f.estimate().unwrap();
        assert_eq!(e.status, Status::Degraded(Degradation::GyroAxisStuck));
        assert!(e.heading_sigma_rad > 3.0 * sigma0);
        assert!(e.covariance.cholesky().is_some());
        recovers(&mut f, &mut sim);
    }
}
