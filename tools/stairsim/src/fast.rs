//! Fast in-process mode: a whole climb in one call, the robot's software plugged in as an
//! [`Autonomy`]. No processes, no ptys, no clock: many climbs per second for evaluation, and the
//! same sensor timing as the realtime set.

use stair_config::robot::RobotModel;

use crate::metrics::{ClimbReport, MetricAccumulator, Outcome};
use crate::scenario::Scenario;
use crate::sensors::camera::Frame;
use crate::sensors::gyro::GyroSample;
use crate::sensors::laser::Scan;
use crate::sensors::tilt::TiltSample;
use crate::simulator::{Delivery, Simulator};
use crate::vehicle::{Command, Phase};

/// The robot's software as the simulator sees it. Every callback gets `t`, the simulated time at
/// which the sample reaches the software (its `measured_s` says when it was taken); samples arrive
/// in delivery order, and `command` is polled after the samples of the same instant.
pub trait Autonomy {
    /// How often `command` is polled (s); `None`: at every physics step. The last command is held
    /// between polls (zero-order hold, as the drives do).
    fn command_period_s(&self) -> Option<f64> {
        None
    }
    fn on_gyro(&mut self, _t: f64, _sample: &GyroSample) {}
    fn on_tilt(&mut self, _t: f64, _sample: &TiltSample) {}
    fn on_scan(&mut self, _t: f64, _scan: &Scan) {}
    /// Asked at each camera capture instant (30 Hz); the frame is rendered only when this says so.
    fn wants_frame(&self, _t: f64) -> bool {
        false
    }
    fn on_frame(&mut self, _t: f64, _frame: &Frame) {}
    /// Track speed and arm set-points from now on.
    fn command(&mut self, t: f64) -> Command;
}

/// Run one climb of `scenario` with `robot` and `seed` against `autonomy`.
pub fn run_climb(
    scenario: &Scenario,
    robot: &RobotModel,
    seed: u64,
    autonomy: &mut impl Autonomy,
) -> ClimbReport {
    let mut sim = Simulator::new(scenario, robot, seed);
    let run = &scenario.run;
    let dt = sim.physics_step();
    let stairs = sim.staircase().clone();
    let mut metrics = MetricAccumulator::new(stairs.last_nosing_x());
    let truth_every = ((run.truth_period_s / dt).round() as u64).max(1);
    let period = autonomy.command_period_s().filter(|p| p.is_finite() && *p > 0.0);
    let mut next_poll = 0.0;
    let mut cmd = Command::default();
    let mut out = Vec::with_capacity(8);
    let mut series = Vec::new();
    let mut best_x = sim.start.0;
    let mut best_x_t = 0.0;
    let mut still_on_landing = 0.0;
    let mut step: u64 = 0;
    let outcome = loop {
        let t = sim.time();
        if period.is_none() || t + 1e-9 >= next_poll {
            cmd = autonomy.command(t);
            next_poll += period.unwrap_or(dt);
        }
        {
            let a = &*autonomy;
            sim.step(&cmd, &mut |t| a.wants_frame(t), &mut out);
        }
        let t = sim.time();
        for d in out.drain(..) {
            match d {
                Delivery::Gyro(s) => autonomy.on_gyro(t, &s),
                Delivery::Tilt(s) => autonomy.on_tilt(t, &s),
                Delivery::Scan(s) => autonomy.on_scan(t, &s),
                Delivery::Frame(f) => {
                    autonomy.on_frame(t, &f);
                    sim.recycle_frame(f);
                }
            }
        }
        step += 1;
        let truth = sim.truth();
        metrics.add(&truth, dt);
        if step.is_multiple_of(truth_every) {
            series.push(truth);
        }
        if truth.x > best_x + run.stuck_progress_m {
            best_x = truth.x;
            best_x_t = t;
        }
        if truth.phase == Phase::Landing && truth.speed.abs() < run.stopped_speed_m_s {
            still_on_landing += dt;
        } else {
            still_on_landing = 0.0;
        }
        if still_on_landing >= 0.3 {
            break Outcome::ReachedTop;
        }
        if truth.pitch.abs() > run.max_pitch_deg.to_radians()
            || truth.roll.abs() > run.max_roll_deg.to_radians()
        {
            break Outcome::Tipped;
        }
        let on_stairs =
            matches!(truth.phase, Phase::Mounting | Phase::Flight | Phase::Cresting) && truth.x > 0.0;
        if (on_stairs && truth.heading.abs() > run.max_heading_deg.to_radians())
            || truth.x < sim.start.0 - 1.0
        {
            break Outcome::LeftFlight;
        }
        if t - best_x_t > run.stuck_time_s {
            break Outcome::Stuck;
        }
        if t >= run.max_time_s {
            break Outcome::TimedOut;
        }
    };
    let truth = sim.truth();
    series.push(truth);
    let mut report = metrics.report(outcome, seed, sim.time(), stairs.flight_length());
    report.wall_contacts = truth.wall_contacts;
    report.truth = series;
    report
}
