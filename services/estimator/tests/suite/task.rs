//! The estimator process's task on messages: what the process publishes and checkpoints for what it
//! receives, without a process.

use crate::common;

use estimator::task::{EstimatorTask, Start};
use shm_types::{
    EstimatorStatus, GyroSample, Header, LaserWalls, Message, MotorFeedback, ObservationStatus, TiltSample,
};
use stair_config::ConfigDir;
use stair_config::robot::RobotModel;

const MS: u64 = 1_000_000;

fn robot() -> RobotModel {
    ConfigDir::discover(None).unwrap().load("robot.toml").unwrap()
}

fn header(acquired_ns: u64) -> Header {
    Header {
        seq: 1,
        acquired_ns,
        published_ns: acquired_ns,
        origin_ns: acquired_ns,
        ..Header::default()
    }
}

fn gyro(z: f64) -> GyroSample {
    let mut g = GyroSample::zeroed();
    g.rates_rad_s[2] = z;
    g
}

fn level_tilt() -> TiltSample {
    let mut t = TiltSample::zeroed();
    t.valid = 1;
    t
}

fn walls(heading_rad: f64) -> LaserWalls {
    let mut w = LaserWalls::zeroed();
    w.status = ObservationStatus::HEADING_ONLY;
    w.heading_rad = heading_rad;
    w.heading_var_rad2 = 0.5f64.to_radians().powi(2);
    w
}

/// A still robot for `seconds`: gyros at the robot's rate, tilt at 16 Hz, a laser heading at 5 Hz.
/// Returns the last published estimate, if any.
fn still(
    task: &mut EstimatorTask,
    from_ns: u64,
    seconds: f64,
    heading_rad: f64,
) -> Option<shm_types::AttitudeEstimate> {
    let period_ns = (1e9 / robot().sensors.gyro.rate_hz) as u64;
    let n = (seconds * 1e9) as u64 / period_ns;
    let mut last = None;
    for k in 1..=n {
        let t = from_ns + k * period_ns;
        if k % (62_500_000 / period_ns).max(1) == 0 {
            task.on_tilt(&level_tilt(), &header(t));
        }
        if k % (200_000_000 / period_ns).max(1) == 0 {
            task.on_laser(&walls(heading_rad), &header(t));
        }
        // A real gyro's noise: a gyro that repeats one value is taken for a frozen one.
        let mut g = gyro(0.0);
        g.rates_rad_s = [0, 1, 2].map(|axis| 1e-4 * (((k * (3 + axis)) % 7) as f64 - 3.0));
        if let Ok(Some(out)) = task.on_gyro(&g, &header(t)) {
            assert_eq!(out.checkpoint.valid_at_ns, t);
            last = out.attitude.or(last);
        }
    }
    last
}

#[test]
fn an_active_task_converges_on_the_headings_and_an_inactive_one_publishes_nothing() {
    let p = common::params();
    let mut task = EstimatorTask::new(&p, &robot(), None, 0);
    assert_eq!(task.start(), Start::Cold);
    assert!(
        still(&mut task, 0, 3.0, 0.1).is_none(),
        "inactive: nothing published"
    );
    task.set_active(true);
    let a = still(&mut task, 3_000 * MS, 2.0, 0.1).expect("active: estimates published");
    assert_eq!(a.status, EstimatorStatus::OK);
    assert!((a.heading_rad - 0.1).abs() < 0.01, "heading {}", a.heading_rad);
    assert!(a.pitch_rad.abs() < 0.01 && a.roll_rad.abs() < 0.01);
}

#[test]
fn a_fresh_checkpoint_resumes_warm_and_a_stale_one_starts_cold() {
    let p = common::params();
    let mut first = EstimatorTask::new(&p, &robot(), None, 0);
    first.set_active(true);
    let mut checkpoint = None;
    let period_ns = (1e9 / robot().sensors.gyro.rate_hz) as u64;
    still(&mut first, 0, 4.0, -0.2);
    let t = 4_000 * MS + period_ns;
    if let Ok(Some(out)) = first.on_gyro(&gyro(0.0), &header(t)) {
        checkpoint = Some(out.checkpoint);
    }
    let c = checkpoint.expect("a checkpoint");

    let fresh_ns = t + (0.5 * p.process.resume_max_age_s * 1e9) as u64;
    let mut warm = EstimatorTask::new(&p, &robot(), Some(&c), fresh_ns);
    assert!(
        matches!(warm.start(), Start::Resumed { .. }),
        "{:?}",
        warm.start()
    );
    warm.set_active(true);
    let out = warm
        .on_gyro(&gyro(0.0), &header(fresh_ns))
        .expect("accepted")
        .expect("an estimate at once: no convergence from scratch");
    let a = out.attitude.expect("active");
    assert!(
        (a.heading_rad + 0.2).abs() < 0.02,
        "resumed heading {}",
        a.heading_rad
    );
    assert_eq!(out.checkpoint.generation, c.generation + 1);

    let stale_ns = t + (2.0 * p.process.resume_max_age_s * 1e9) as u64 + 1;
    let cold = EstimatorTask::new(&p, &robot(), Some(&c), stale_ns);
    assert_eq!(cold.start(), Start::Cold);
}

#[test]
fn faulty_samples_are_refused_with_their_reason() {
    let p = common::params();
    let mut task = EstimatorTask::new(&p, &robot(), None, 0);
    let mut g = gyro(0.0);
    g.flags = GyroSample::BOARD_FAULT;
    assert_eq!(task.on_gyro(&g, &header(MS)).unwrap_err(), "gyro_board_fault");
    assert_eq!(
        task.on_gyro(&gyro(f64::NAN), &header(2 * MS)).unwrap_err(),
        "non_finite"
    );
    // Tilt, drive reports and headings are held until due (published + align_inputs_s) and
    // refused, if at all, at the gyro sample that applies them.
    let mut t = level_tilt();
    (t.valid, t.error_code) = (0, 2);
    task.on_tilt(&t, &header(3 * MS));
    // A silent drive's report is left out, not refused.
    let mut fb = MotorFeedback::zeroed();
    fb.faults = MotorFeedback::LEFT_SILENT;
    fb.left_m_s = f64::NAN;
    task.on_motor_feedback(&fb, &header(4 * MS));
    // A scan without a wall carries no heading: nothing to fuse, nothing refused.
    let mut w = walls(0.3);
    w.status = ObservationStatus::NO_OBSERVATION;
    task.on_laser(&w, &header(5 * MS));
    assert_eq!(task.held(), 3);
    assert_eq!(
        task.drain_refused().count(),
        0,
        "nothing is refused before it is applied"
    );
    let _ = task.on_gyro(&gyro(0.0), &header(3 * MS));
    assert_eq!(task.held(), 3, "none is due yet");
    let _ = task.on_gyro(&gyro(0.0), &header(5 * MS + align_ns(&p)));
    assert_eq!(task.held(), 0);
    assert_eq!(task.drain_refused().collect::<Vec<_>>(), [("saturated", 1)]);
    assert_eq!(task.drain_not_held().count(), 0);
}

fn align_ns(p: &estimator::EstimatorParams) -> u64 {
    (p.process.align_inputs_s * 1e9).round() as u64
}

#[test]
fn inputs_are_applied_at_the_gyro_sample_they_are_due_at_whatever_their_arrival() {
    // The same inputs, one run with each tilt and heading handed over as soon as it is published,
    // one with each handed over after the next gyro sample (a slower hop, or a wake-up that took
    // the gyro first): the same estimates.
    let p = common::params();
    let period_ns = (1e9 / robot().sensors.gyro.rate_hz) as u64;
    let lag_ns = align_ns(&p);
    assert!(lag_ns > 0 && lag_ns < period_ns);
    let run = |late: bool| {
        let mut task = EstimatorTask::new(&p, &robot(), None, 0);
        task.set_active(true);
        let mut out = Vec::new();
        let mut queue: Vec<(u64, Header)> = Vec::new();
        for k in 1..=800u64 {
            let t = k * period_ns;
            // Published within the lag before this sample: due only at the next one.
            if k % 12 == 0 {
                let h = header(t - lag_ns / 2);
                if late {
                    queue.push((k, h))
                } else {
                    task.on_tilt(&level_tilt(), &h)
                }
            }
            if late {
                for (_, h) in queue.extract_if(.., |(at, _)| *at < k) {
                    task.on_tilt(&level_tilt(), &h);
                    task.on_laser(&walls(0.05), &h);
                }
            } else if k % 12 == 0 {
                task.on_laser(&walls(0.05), &header(t - lag_ns / 2));
            }
            let g = gyro(1e-4 * ((k % 5) as f64 - 2.0));
            if let Ok(Some(o)) = task.on_gyro(&g, &header(t)) {
                out.extend(o.attitude.map(|a| (a.q_jpl, a.covariance)));
            }
        }
        assert_eq!(task.drain_not_held().count(), 0, "no input was late");
        out
    };
    let (prompt, slower) = (run(false), run(true));
    assert!(prompt.len() > 500, "converged and published");
    assert_eq!(prompt, slower);
}

#[test]
fn silent_gyros_coast_and_an_active_task_says_degraded() {
    let p = common::params();
    let mut task = EstimatorTask::new(&p, &robot(), None, 0);
    task.set_active(true);
    still(&mut task, 0, 4.0, 0.0).expect("converged");
    let a = task.on_gyro_silent(4_500 * MS).expect("an estimate while active");
    assert_eq!(a.status, EstimatorStatus::DEGRADED);
    task.set_active(false);
    assert!(task.on_gyro_silent(4_600 * MS).is_none());
}
