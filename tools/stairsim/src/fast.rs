//! Fast in-process mode: a whole climb in one call, the robot's software plugged in as an
//! [`Autonomy`]. No processes, no ptys, no clock: many climbs per second for evaluation, and the
//! same sensor timing as the realtime set.

use stair_config::robot::RobotModel;

use crate::ending::Referee;
use crate::metrics::{ClimbReport, MetricAccumulator};
use crate::scenario::Scenario;
use crate::sensors::camera::Frame;
use crate::sensors::gyro::GyroSample;
use crate::sensors::laser::Scan;
use crate::sensors::tilt::TiltSample;
use crate::simulator::{Delivery, Simulator};
use crate::vehicle::Command;

/// What the two drives report of their tracks (the realtime set's `sensors/motor_feedback`, from
/// the drives' TPDOs): the track speeds the motor encoders see, not the ground speed (slip is
/// between them), at the drives' velocity resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackFeedback {
    pub measured_s: f64,
    pub left_m_s: f64,
    pub right_m_s: f64,
}

/// The robot's software as the simulator sees it. Every callback gets `t`, the simulated time at
/// which the sample reaches the software (its `measured_s` says when it was taken); samples arrive
/// in delivery order, and `command` is polled after the samples of the same instant.
pub trait Autonomy {
    /// How often `command` is polled (s); `None`: at every physics step. The last command is held
    /// between polls (zero-order hold, as the drives do).
    fn command_period_s(&self) -> Option<f64> {
        None
    }
    /// How often the drives' track speeds are delivered to [`Autonomy::on_tracks`] (s; the CAN
    /// owner's cycle in the realtime set); `None`: never.
    fn track_feedback_period_s(&self) -> Option<f64> {
        None
    }
    fn on_tracks(&mut self, _t: f64, _sample: &TrackFeedback) {}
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
    run_climb_observed(scenario, robot, seed, autonomy, &mut |_, _| {})
}

/// [`run_climb`], with `observe(simulator, autonomy)` called after each physics step once the
/// step's samples are delivered: for scoring the software's internal state (its attitude
/// estimate, its gyro bias estimates) against what only the simulator knows (the true attitude,
/// `Simulator::gyro().bias_deg_s`). The observer sees both; the autonomy still sees only samples.
pub fn run_climb_observed<A: Autonomy>(
    scenario: &Scenario,
    robot: &RobotModel,
    seed: u64,
    autonomy: &mut A,
    observe: &mut dyn FnMut(&Simulator, &A),
) -> ClimbReport {
    let mut sim = Simulator::new(scenario, robot, seed);
    let run = &scenario.run;
    let dt = sim.physics_step();
    let stairs = sim.staircase().clone();
    let mut metrics = MetricAccumulator::new(stairs.last_nosing_x());
    let truth_every = ((run.truth_period_s / dt).round() as u64).max(1);
    let period = autonomy.command_period_s().filter(|p| p.is_finite() && *p > 0.0);
    let feedback_period = autonomy
        .track_feedback_period_s()
        .filter(|p| p.is_finite() && *p > 0.0);
    let counts_per_m_s = robot.drive_counts_per_m_s();
    let mut next_feedback = 0.0;
    let mut next_poll = 0.0;
    let mut cmd = Command::default();
    let mut out = Vec::with_capacity(8);
    let mut series = Vec::new();
    let mut referee = Referee::new(run, sim.start.0);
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
        if let Some(p) = feedback_period
            && t + 1e-9 >= next_feedback
        {
            // As the drives report it: whole velocity counts (`RobotModel::drive_counts_per_m_s`).
            let [l, r] = sim
                .vehicle()
                .state
                .track_speed
                .map(|v| (v * counts_per_m_s).round() / counts_per_m_s);
            autonomy.on_tracks(
                t,
                &TrackFeedback {
                    measured_s: t,
                    left_m_s: l,
                    right_m_s: r,
                },
            );
            next_feedback += p;
        }
        observe(&sim, autonomy);
        step += 1;
        let truth = sim.truth();
        metrics.add(&truth, dt);
        if step.is_multiple_of(truth_every) {
            series.push(truth);
        }
        if let Some(outcome) = referee.check(&truth, dt) {
            break outcome;
        }
    };
    let truth = sim.truth();
    series.push(truth);
    let mut report = metrics.report(outcome, seed, sim.time(), stairs.flight_length());
    report.wall_contacts = truth.wall_contacts;
    report.truth = series;
    report
}
