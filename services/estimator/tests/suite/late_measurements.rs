//! Late headings (a laser scan or a camera frame is processed before it arrives) are fused at the
//! time they were taken, through the history.

use crate::common;

use std::collections::VecDeque;

use common::{Sim, heading_error, settings};
use estimator::{AttitudeFilter, Fused, HeadingMeasurement, JplQuat, Rejection};
use nalgebra::Vector3;

const DT: f64 = 0.005;

/// The robot turning on the stairs: about 30°/s of yaw with a wobble, pitched 30°.
fn turning_sim(seed: u64) -> Sim {
    let q0 = JplQuat::from_yaw_pitch_roll(0.0, 30f64.to_radians(), 0.0);
    let mut sim = Sim::new(
        q0,
        Vector3::new(0.003, -0.004, 0.005),
        |t| {
            Vector3::new(
                0.05 * (1.3 * t).sin(),
                0.08 * (0.7 * t).cos(),
                0.5 + 0.3 * (0.4 * t).sin(),
            )
        },
        seed,
    );
    sim.gyro_sigma = 0.01f64.to_radians() * (1.0 / DT).sqrt();
    sim
}

/// Run 30 s; headings are taken at 10 Hz and delivered `delay` later, stamped with the time they
/// were taken (`handle_late`) or with their arrival time (as a filter without a history would have
/// to). Returns the heading RMSE over the last 20 s, rad.
fn heading_rmse(delay: f64, handle_late: bool) -> f64 {
    let mut sim = turning_sim(11);
    let mut f = AttitudeFilter::new(settings());
    f.update_tilt(&sim.tilt_angles(0.2f64.to_radians())).unwrap();
    f.update_heading(&sim.heading(0.5f64.to_radians())).unwrap();
    let mut in_flight: VecDeque<(f64, HeadingMeasurement)> = VecDeque::new();
    let (mut sq, mut n) = (0.0, 0);
    for k in 1..=(30.0 / DT) as usize {
        let g = sim.step(DT);
        f.propagate(sim.t, g).unwrap();
        if k % 20 == 0 {
            let _ = f.update_tilt(&sim.tilt_angles(0.2f64.to_radians()));
            let m = sim.heading(0.5f64.to_radians());
            in_flight.push_back((sim.t + delay, m));
        }
        while in_flight.front().is_some_and(|(due, _)| *due <= sim.t + 1e-9) {
            let (due, mut m) = in_flight.pop_front().unwrap();
            if !handle_late {
                m.t = due;
            }
            let _ = f.update_heading(&m);
        }
        if sim.t > 10.0 {
            let e = heading_error(&f.estimate().unwrap().q, &sim.q);
            sq += e * e;
            n += 1;
        }
    }
    (sq / n as f64).sqrt()
}

#[test]
fn late_headings_fused_at_their_time_beat_fusing_them_on_arrival() {
    let delay = 0.08;
    let with = heading_rmse(delay, true);
    let without = heading_rmse(delay, false);
    let on_time = heading_rmse(0.0, true);
    println!(
        "heading RMSE, 80 ms delay, ~30 deg/s yaw: fused at measurement time {:.3} deg, on arrival {:.3} deg \
         (no delay: {:.3} deg)",
        with.to_degrees(),
        without.to_degrees(),
        on_time.to_degrees()
    );
    assert!(without > 3.0 * with, "with {with}, without {without}");
    assert!(
        with < 1.5 * on_time + 0.02f64.to_radians(),
        "late fusion should cost almost nothing"
    );
}

#[test]
fn a_late_measurement_gives_exactly_the_in_order_result() {
    let mut sim = turning_sim(3);
    let mut on_time = AttitudeFilter::new(settings());
    on_time.update_tilt(&sim.tilt_angles(0.01)).unwrap();
    on_time.update_heading(&sim.heading(0.01)).unwrap();
    let mut late = on_time.clone();
    let mut pending = None;
    for k in 1..=400 {
        let g = sim.step(DT);
        on_time.propagate(sim.t, g).unwrap();
        late.propagate(sim.t, g).unwrap();
        if k == 100 {
            // Taken between two gyro samples.
            let mut m = sim.heading(0.01);
            m.t -= 0.4 * DT;
            on_time.update_heading(&m).unwrap();
            pending = Some(m);
        }
        if k == 116 {
            // 80 ms later, after a tilt update that happened in between.
            let r = late.update_heading(&pending.take().unwrap()).unwrap();
            assert!(matches!(r, Fused::Updated { late: true, .. }), "{r:?}");
        }
        if k == 110 {
            let m = sim.tilt_angles(0.01);
            on_time.update_tilt(&m).unwrap();
            late.update_tilt(&m).unwrap();
        }
    }
    let (a, b) = (on_time.estimate().unwrap(), late.estimate().unwrap());
    assert!(a.q.angle_to(&b.q) < 1e-12, "{}", a.q.angle_to(&b.q));
    assert!((a.gyro_bias_rad_s - b.gyro_bias_rad_s).norm() < 1e-15);
    assert!((a.covariance - b.covariance).abs().max() < 1e-15);
    assert_eq!(late.counters().laser_heading.fused_late, 1);
}

#[test]
fn a_measurement_slightly_ahead_of_the_gyro_is_held_then_slotted() {
    let mut sim = turning_sim(4);
    let mut a = AttitudeFilter::new(settings());
    a.update_tilt(&sim.tilt_angles(0.01)).unwrap();
    a.update_heading(&sim.heading(0.01)).unwrap();
    let mut b = a.clone();
    for _ in 0..50 {
        let g = sim.step(DT);
        a.propagate(sim.t, g).unwrap();
        b.propagate(sim.t, g).unwrap();
    }
    let g_next = sim.step(DT);
    let mut m = sim.heading(0.01);
    m.t = sim.t - 0.5 * DT; // stamped after the last gyro sample b has seen
    // a: gyro first, then the measurement (in order). b: the measurement first, then the gyro.
    a.propagate(sim.t, g_next).unwrap();
    a.update_heading(&m).unwrap();
    b.update_heading(&m).unwrap();
    b.propagate(sim.t, g_next).unwrap();
    let (ea, eb) = (a.estimate().unwrap(), b.estimate().unwrap());
    // b advanced to the measurement at the held rate, a at the new sample's rate: equal to first order.
    assert!(ea.q.angle_to(&eb.q) < 1e-4, "{}", ea.q.angle_to(&eb.q));
    // Beyond the lead allowance (20 ms) it is refused.
    let mut far = sim.heading(0.01);
    far.t = sim.t + 0.05;
    assert_eq!(b.update_heading(&far), Err(Rejection::TooEarly));
}

#[test]
fn a_measurement_older_than_the_history_is_refused() {
    let mut sim = turning_sim(5);
    let mut f = AttitudeFilter::new(settings());
    f.update_tilt(&sim.tilt_angles(0.01)).unwrap();
    f.update_heading(&sim.heading(0.01)).unwrap();
    let old = sim.heading(0.01);
    for _ in 0..400 {
        let g = sim.step(DT);
        f.propagate(sim.t, g).unwrap();
    }
    // 2 s old, the history spans 0.5 s.
    assert_eq!(f.update_heading(&old), Err(Rejection::TooOld));
    assert_eq!(f.counters().laser_heading.rejected.get(Rejection::TooOld), 1);
    assert!(
        f.history_len() <= (0.5 / DT) as usize + 2,
        "history bounded: {}",
        f.history_len()
    );
}
