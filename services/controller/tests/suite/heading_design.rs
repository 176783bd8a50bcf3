//! The heading design against its model: poles, discretisation, open loop, step and disturbance
//! responses, anti-windup.

use crate::common;

use controller::heading::{HeadingController, HeadingDesign};
use controller::poles::discrete_poles;
use controller::{ControllerParams, HeadingModel};
use nalgebra::{Complex, Vector2};

fn design(p: &ControllerParams) -> (HeadingModel, HeadingDesign) {
    let m = common::model(p);
    let d = HeadingDesign::new(&m, &p.heading, 1.0 / p.rate_hz).expect("design");
    (m, d)
}

fn sorted(mut v: Vec<Complex<f64>>) -> Vec<Complex<f64>> {
    v.sort_by(|a, b| (a.re, a.im).partial_cmp(&(b.re, b.im)).unwrap());
    v
}

#[test]
fn closed_loop_poles_land_where_the_config_puts_them_at_every_rate() {
    for rate in [10.0, 30.0, 100.0, 1000.0] {
        let p = common::params_at(rate);
        let (_, d) = design(&p);
        let eig = sorted(d.closed_loop().complex_eigenvalues().iter().copied().collect());
        let want = sorted(discrete_poles(&p.heading, 1.0 / p.rate_hz).to_vec());
        for (e, w) in eig.iter().zip(&want) {
            // Relative to the distance from z = 1 (at 1 kHz all poles crowd near 1).
            let scale = (Complex::new(1.0, 0.0) - w).norm();
            assert!(
                (e - w).norm() < 1e-6 * scale,
                "{rate} Hz: eigenvalue {e} vs desired {w}"
            );
        }
        // And back in the s plane: ln(z) / T gives the configured zeta and omega_n.
        let s = want
            .iter()
            .map(|z| z.ln() / (1.0 / p.rate_hz))
            .find(|s| s.im > 0.0)
            .unwrap();
        assert!((s.norm() - p.heading.natural_frequency_rad_s).abs() < 1e-9);
        assert!((-s.re / s.norm() - p.heading.damping_ratio).abs() < 1e-9);
    }
}

#[test]
fn zoh_matches_a_fine_rk4_integration_of_the_continuous_model() {
    for rate in [30.0, 1000.0] {
        let p = common::params_at(rate);
        let (m, d) = design(&p);
        let cases = [
            (Vector2::new(0.1, 0.0), 0.0, 0.0),
            (Vector2::new(-0.05, 0.3), 0.7, 0.0),
            (Vector2::zeros(), 0.0, 8.1),
        ];
        for (x0, u, tau) in cases {
            let discrete = d.discrete.step(&x0, u, tau);
            let fine = common::integrate(&m, &x0, u, tau, 1.0 / p.rate_hz, 2000);
            let err = (discrete - fine).amax();
            assert!(
                err < 1e-10 * (1.0 + fine.amax()),
                "{rate} Hz {x0:?} u={u} tau={tau}: {discrete} vs {fine}"
            );
        }
        // Many periods in a row stay on the continuous trajectory too.
        let (mut xd, mut xc) = (Vector2::new(0.02, 0.0), Vector2::new(0.02, 0.0));
        for k in 0..(rate as usize) {
            let u = 0.3 * (k as f64 * 0.1).sin();
            xd = d.discrete.step(&xd, u, 0.0);
            xc = common::integrate(&m, &xc, u, 0.0, 1.0 / p.rate_hz, 50);
        }
        assert!((xd - xc).amax() < 1e-9, "{rate} Hz after 1 s: {xd} vs {xc}");
    }
}

#[test]
fn the_open_loop_diverges_on_the_slope() {
    let p = common::params();
    let (m, d) = design(&p);
    let [_, unstable] = m.open_loop_poles();
    assert!(unstable > 0.0);
    let eig = d.discrete.phi.complex_eigenvalues();
    let z = eig.iter().map(|z| z.re).fold(f64::MIN, f64::max);
    assert!(
        (z - (unstable * (1.0 / p.rate_hz)).exp()).abs() < 1e-12,
        "discrete pole e^(sT)"
    );
    // 1 deg of heading error, no steering: it grows by itself.
    let mut x = Vector2::new(1f64.to_radians(), 0.0);
    for _ in 0..(30 * 10) {
        x = d.discrete.step(&x, 0.0, 0.0);
    }
    assert!(
        x[0] > 5.0 * 1f64.to_radians(),
        "heading after 10 s open loop: {} deg",
        x[0].to_degrees()
    );
}

/// Closed loop on the continuous model (RK4 between control steps); returns the heading trace.
fn closed_loop(
    p: &ControllerParams,
    x0: Vector2<f64>,
    r: f64,
    tau: f64,
    seconds: f64,
) -> (Vec<f64>, HeadingController) {
    let (m, d) = design(p);
    let mut c = HeadingController::new(&d, &p.heading);
    let mut x = x0;
    let mut trace = Vec::new();
    for _ in 0..(seconds * p.rate_hz) as usize {
        let u = c.step(x[0], x[1], r).yaw_rate_cmd_rad_s;
        x = common::integrate(&m, &x, u, tau, 1.0 / p.rate_hz, 20);
        trace.push(x[0]);
    }
    (trace, c)
}

#[test]
fn a_reference_step_is_tracked_without_steady_state_error() {
    let p = common::params();
    let r = 5f64.to_radians();
    let (trace, c) = closed_loop(&p, Vector2::zeros(), r, 0.0, 8.0);
    let last = *trace.last().unwrap();
    assert!(
        (last - r).abs() < 1e-4 * r,
        "final heading {} deg",
        last.to_degrees()
    );
    let peak = trace.iter().copied().fold(f64::MIN, f64::max);
    assert!(peak < 1.25 * r, "overshoot {:.0} %", 100.0 * (peak / r - 1.0));
    // Settled (within 2 %) well within the 4 / (zeta omega_n) = 1.9 s scale plus the third pole.
    let settle = trace.iter().rposition(|h| (h - r).abs() > 0.02 * r).unwrap() as f64 / p.rate_hz;
    assert!(settle < 4.0, "2 % settling time {settle:.2} s");
    // At rest the integrator supplies exactly the yaw-rate command that holds the slope's torque.
    let (_, d) = design(&p);
    let u_hold = -d.model.k_grav * r / d.model.k_veh;
    let k = c.gains();
    assert!((-(k[0] * c.integral() + k[1] * r) - u_hold).abs() < 1e-5);
}

#[test]
fn a_constant_turning_resistance_is_rejected_by_the_integrator() {
    let p = common::params();
    let (m, _) = design(&p);
    let tau = -m.turning_resistance_nm; // the resistance as a constant input, like the paper
    let (trace, _) = closed_loop(&p, Vector2::zeros(), 0.0, tau, 8.0);
    let peak = trace.iter().map(|h| h.abs()).fold(0.0, f64::max);
    assert!(peak > 1e-3, "the disturbance must actually move the heading");
    assert!(
        trace.last().unwrap().abs() < 1e-4 * peak,
        "residual {} of peak {peak}",
        trace.last().unwrap()
    );
}

#[test]
fn an_initial_heading_error_is_removed_at_one_kilohertz_too() {
    let p = common::params_at(1000.0);
    let (trace, _) = closed_loop(&p, Vector2::new(10f64.to_radians(), 0.0), 0.0, 0.0, 6.0);
    assert!(trace.last().unwrap().abs() < 1e-3 * 10f64.to_radians());
}

#[test]
fn anti_windup_keeps_the_integral_bounded_under_saturation() {
    let p = common::params();
    let (_, d) = design(&p);
    let mut c = HeadingController::new(&d, &p.heading);
    // Heading stuck at 30 deg (as if blocked): the command saturates from the first step.
    let theta = 30f64.to_radians();
    for _ in 0..3000 {
        let out = c.step(theta, 0.0, 0.0);
        assert!(out.saturated);
        assert_eq!(out.yaw_rate_cmd_rad_s, -c.max_yaw_rate_rad_s());
    }
    let unbounded = 3000.0 * (1.0 / p.rate_hz) * theta;
    assert!(
        c.integral().abs() <= (1.0 / p.rate_hz) * theta,
        "integral {} (would be {unbounded})",
        c.integral()
    );
    // Once the heading comes back the integrator works again.
    c.step(-0.01, 0.0, 0.0);
    assert!(c.integral() < 0.0);
}

#[test]
fn a_saturating_disturbance_is_recovered_without_a_windup_overshoot() {
    let p = common::params();
    let (m, d) = design(&p);
    let mut c = HeadingController::new(&d, &p.heading);
    let mut x = Vector2::zeros();
    let mut peak_after = 0.0f64;
    // 1 s of a torque beyond the actuator's authority (k_veh u_max ~ 40 N m), then nothing.
    for k in 0..(8 * 30) {
        let tau = if k < 30 { 50.0 } else { 0.0 };
        let u = c.step(x[0], x[1], 0.0).yaw_rate_cmd_rad_s;
        x = common::integrate(&m, &x, u, tau, 1.0 / p.rate_hz, 20);
        if k > 45 {
            peak_after = peak_after.max(-x[0]);
        }
        assert!(c.integral().abs() < 1.0, "integral {}", c.integral());
    }
    assert!(x[0].abs() < 1e-3, "recovered: {} deg", x[0].to_degrees());
    assert!(
        peak_after < 5f64.to_radians(),
        "undershoot {} deg",
        peak_after.to_degrees()
    );
}
