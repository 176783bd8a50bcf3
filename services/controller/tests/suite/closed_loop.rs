//! The whole controller steering a simulated robot on the flight: heading on the model with its
//! nonlinear terms (sin theta, turning resistance opposing the rotation), lateral position from the
//! forward speed, and d_L/d_R observed at 10 Hz. Checks the signs end to end: a robot that starts
//! near the right wall is brought back toward the centre line, never into a wall.

use crate::common;

use controller::{Algorithm, Attitude, CentreObservation, Controller, ControllerParams, Inputs, Phase};
use nalgebra::Vector2;

const HALF_WIDTH_M: f64 = 0.75; // the paper's 1.5 m stairwell

struct Trace {
    y: Vec<f64>,
    theta: Vec<f64>,
    phases: Vec<Phase>,
}

fn climb(p: &ControllerParams, algorithm: Algorithm, y0: f64, theta0: f64, seconds: f64) -> Trace {
    let robot = common::robot();
    let m = common::model(p);
    let mut c = Controller::with_algorithm(&robot, p, algorithm).unwrap();
    let alpha = p.stair_inclination_deg.to_radians();
    let (mut x, mut y) = (Vector2::new(theta0, 0.0), y0);
    let mut centre: Option<(f64, f64)> = None; // (ln ratio, time)
    let mut out = Trace {
        y: vec![],
        theta: vec![],
        phases: vec![],
    };
    let dt = common::period(p);
    for k in 0..(seconds * p.rate_hz) as usize {
        let t = k as f64 * dt;
        if k % (p.rate_hz as usize / 10) == 0 {
            centre = Some((((HALF_WIDTH_M - y) / (HALF_WIDTH_M + y)).ln(), t));
        }
        let cmd = c.step(&Inputs {
            time_s: t,
            attitude: Some(Attitude {
                pitch_rad: alpha,
                heading_rad: x[0],
                yaw_rate_rad_s: x[1],
                age_s: 0.0,
            }),
            centre: centre.map(|(l, at)| CentreObservation {
                ln_ratio: l,
                age_s: t - at,
            }),
            wall_ahead: None,
        });
        // Yaw: the linear model plus its nonlinear parts, substepped.
        let u = cmd.yaw_rate_cmd_rad_s;
        let v = 0.5 * (cmd.left_m_s + cmd.right_m_s);
        assert!((cmd.right_m_s - cmd.left_m_s - u * robot.tracks.separation_m).abs() < 1e-12);
        let h = dt / 20.0;
        for _ in 0..20 {
            let resist = -m.turning_resistance_nm * (x[1] / 0.02).tanh();
            let gravity_nonlinear = m.k_grav * (x[0].sin() - x[0]);
            let d = m.derivative(&x, u, resist + gravity_nonlinear);
            x += d * h;
            y += v * x[0].sin() * h;
        }
        out.y.push(y);
        out.theta.push(x[0]);
        if out.phases.last() != Some(&cmd.phase) {
            out.phases.push(cmd.phase);
        }
    }
    out
}

#[test]
fn model_based_brings_a_robot_near_the_right_wall_back_to_the_centre_line() {
    let p = common::params();
    let y0 = -0.30; // right of centre: ln(d_L/d_R) = 0.85, past the engage threshold
    let tr = climb(&p, Algorithm::ModelBased, y0, 0.0, 20.0);
    assert!(tr.phases.contains(&Phase::Climb));
    assert!(tr.y.iter().all(|y| y.abs() < 0.45), "never within 5 cm of a wall");
    let release_y = HALF_WIDTH_M * (p.centering.release_ln_ratio / 2.0).tanh();
    let end = *tr.y.last().unwrap();
    assert!(
        end.abs() < release_y + 0.05,
        "ends near the centre: y = {end:.3} m"
    );
    // It turned left (positive heading) to get there, and ends facing up the stairs.
    let peak = tr.theta.iter().copied().fold(f64::MIN, f64::max);
    assert!(peak > 0.5 * p.centering.reference_angle_deg.to_radians());
    assert!(tr.theta.last().unwrap().abs() < 1f64.to_radians());
}

#[test]
fn model_based_holds_the_heading_against_an_initial_error_and_the_turning_resistance() {
    let p = common::params();
    let tr = climb(&p, Algorithm::ModelBased, 0.0, 8f64.to_radians(), 10.0);
    let tail = &tr.theta[tr.theta.len() - 60..];
    assert!(
        tail.iter().all(|t| t.abs() < 0.5f64.to_radians()),
        "settles within 0.5 deg"
    );
}

#[test]
fn the_baseline_also_steers_toward_the_centre() {
    let p = common::params();
    let tr = climb(&p, Algorithm::Baseline, -0.30, 0.0, 30.0);
    assert!(tr.y.iter().all(|y| y.abs() < 0.5));
    assert!(
        tr.y.last().unwrap().abs() < 0.15,
        "y = {:.3}",
        tr.y.last().unwrap()
    );
}
