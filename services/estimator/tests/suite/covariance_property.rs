//! Property: whatever mix of good and faulty input the filter is fed (NaN, infinities, saturated
//! and out-of-range readings, stamps that jump back and forward, a frozen gyro, wild measurements,
//! silences), its covariance stays finite, symmetric and positive definite, every refusal is
//! counted, and after a faulty input the estimate is never reported OK.

use crate::common;

use common::{Sim, settings};
use estimator::{AttitudeFilter, JplQuat, Status, TiltMeasurement, TiltObservation};
use nalgebra::Vector3;
use proptest::prelude::*;

const DT: f64 = 0.005;

#[derive(Debug, Clone)]
enum Op {
    /// A good gyro sample, or one spoilt: 0 good, 1 NaN, 2 infinite, 3 beyond range, 4 stamp back,
    /// 5 stamp far ahead, 6 the previous value repeated (frozen).
    Gyro(u8),
    /// An accelerometer tilt: 0 good, 1 NaN, 2 saturated, 3 zero, 4 far off g, 5 wild direction,
    /// 6 bad variance.
    Accel(u8, f64),
    /// An inclinometer tilt: 0 good, 1 NaN, 2 pinned at the limit, 3 beyond it, 4 wild.
    Angles(u8, f64),
    /// A heading: 0 good, 1 NaN, 2 wild, 3 stamped in the future, 4 stamped long ago.
    Heading(u8, f64),
    /// The shell coasts this far ahead (a silence).
    Coast(f64),
    /// Good gyro samples for this long (s), letting the filter run.
    Run(f64),
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        4 => (0u8..7).prop_map(Op::Gyro),
        2 => (0u8..7, -1.0f64..1.0).prop_map(|(k, x)| Op::Accel(k, x)),
        2 => (0u8..5, -1.0f64..1.0).prop_map(|(k, x)| Op::Angles(k, x)),
        2 => (0u8..5, -1.0f64..1.0).prop_map(|(k, x)| Op::Heading(k, x)),
        1 => (0.0f64..0.5).prop_map(Op::Coast),
        2 => (0.0f64..1.0).prop_map(Op::Run),
    ]
}

fn started() -> (AttitudeFilter, Sim) {
    let q0 = JplQuat::from_yaw_pitch_roll(0.2, 0.5, -0.1);
    let mut sim = Sim::new(
        q0,
        Vector3::new(0.002, -0.001, 0.003),
        |t| Vector3::new(0.05 * t.sin(), 0.2 * (0.7 * t).cos(), 0.1),
        3,
    );
    sim.gyro_sigma = 0.01f64.to_radians() * (1.0 / DT).sqrt();
    let mut s = settings();
    s.limits.accel_range_m_s2 = 16.0 * 9.80665;
    // The velocity state on, as in a replay, so it is exercised too.
    s.velocity_sigma = 0.05;
    let mut f = AttitudeFilter::new(s);
    f.update_tilt(&sim.tilt_angles(0.003)).unwrap();
    f.update_heading(&sim.heading(0.01)).unwrap();
    for k in 1..=200 {
        let g = sim.step(DT);
        f.propagate(sim.t, g).unwrap();
        if k % 20 == 0 {
            f.update_tilt(&sim.specific_force(0.01)).unwrap();
        }
    }
    (f, sim)
}

fn healthy(f: &AttitudeFilter) -> Result<(), TestCaseError> {
    let p = f.error_covariance().expect("stays initialised");
    prop_assert!(p.iter().all(|x| x.is_finite()), "{p}");
    prop_assert!((p - p.transpose()).abs().max() <= 1e-12 * p.abs().max());
    prop_assert!(p.cholesky().is_some(), "not positive definite: {p}");
    let e = f.estimate().expect("an estimate without NaN");
    prop_assert!(e.q.is_finite() && e.covariance.cholesky().is_some());
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn covariance_stays_positive_definite_and_faults_degrade(ops in prop::collection::vec(op(), 1..120)) {
        let (mut f, mut sim) = started();
        let mut last_good = sim.step(DT);
        f.propagate(sim.t, last_good).unwrap();
        for op in ops {
            let refused_before = total_refused(&f);
            let mut fault = false;
            match op {
                Op::Gyro(k) => {
                    let g = sim.step(DT);
                    let (t, rates) = match k {
                        0 => (sim.t, g),
                        1 => (sim.t, [f64::NAN, g[1], g[2]]),
                        2 => (sim.t, [g[0], f64::INFINITY, g[2]]),
                        3 => (sim.t, [g[0], g[1], 10.0]),
                        4 => (sim.t - 3.0, g),
                        5 => (sim.t + 500.0, g),
                        _ => (sim.t, last_good),
                    };
                    fault = (1..=5).contains(&k);
                    if f.propagate(t, rates).is_ok() {
                        last_good = rates;
                    }
                }
                Op::Accel(k, x) => {
                    let mut m = sim.specific_force(0.01);
                    if let TiltObservation::SpecificForce { body_m_s2, variance_rad2 } = &mut m.observation {
                        match k {
                            1 => body_m_s2[1] = f64::NAN,
                            2 => body_m_s2[2] = 16.0 * 9.80665,
                            3 => *body_m_s2 = [0.0; 3],
                            4 => body_m_s2.iter_mut().for_each(|a| *a *= 3.0),
                            5 => *body_m_s2 = [9.8 * x, 9.8 * (1.0 - x * x).sqrt(), 0.5],
                            6 => *variance_rad2 = -x.abs(),
                            _ => {}
                        }
                    }
                    fault = matches!(k, 1 | 2 | 3 | 6);
                    let _ = f.update_tilt(&m);
                }
                Op::Angles(k, x) => {
                    let mut m: TiltMeasurement = sim.tilt_angles(0.003);
                    if let TiltObservation::Angles { pitch_rad, roll_rad, .. } = &mut m.observation {
                        match k {
                            1 => *pitch_rad = f64::NAN,
                            2 => *roll_rad = -50f64.to_radians(),
                            3 => *pitch_rad = 1.2,
                            4 => *roll_rad += 0.8 * x,
                            _ => {}
                        }
                    }
                    fault = (1..=3).contains(&k);
                    let _ = f.update_tilt(&m);
                }
                Op::Heading(k, x) => {
                    let mut h = sim.heading(0.01);
                    match k {
                        1 => h.heading_rad = f64::NAN,
                        2 => h.heading_rad += 3.0 * x,
                        3 => h.t += 100.0,
                        4 => h.t -= 100.0,
                        _ => {}
                    }
                    fault = k == 1;
                    let _ = f.update_heading(&h);
                }
                Op::Coast(dt) => f.coast(sim.t + dt),
                Op::Run(seconds) => {
                    for _ in 0..(seconds / DT) as usize {
                        let g = sim.step(DT);
                        if f.propagate(sim.t, g).is_ok() {
                            last_good = g;
                        }
                    }
                }
            }
            healthy(&f)?;
            if fault {
                prop_assert!(total_refused(&f) > refused_before, "{op:?} not counted");
                let status = f.estimate().unwrap().status;
                prop_assert!(status != Status::Ok, "{op:?}: still {status:?}");
            }
        }
    }
}

fn total_refused(f: &AttitudeFilter) -> u64 {
    let c = f.counters();
    c.gyro.rejected.total()
        + c.tilt.rejected.total()
        + c.laser_heading.rejected.total()
        + c.vision_heading.rejected.total()
        + c.other_heading.rejected.total()
}
