//! The world as the realtime binary runs it: the physics, the CAN devices, the referee and the
//! metrics, advanced to a clock the caller passes in. No I/O: the shell owns the ptys and the bus
//! and hands this the monotonic time, the frames from the bus and the arm set-point.

use shm_types::SimTruth;
use stair_config::robot::RobotModel;
use stair_protocols::can::{CanError, CanFrame};

use crate::devices::CanDevices;
use crate::ending::Referee;
use crate::metrics::{ClimbReport, MetricAccumulator, Outcome};
use crate::scenario::Scenario;
use crate::sensors::camera::Frame;
use crate::sensors::laser::Scan;
use crate::sensors::tilt::TiltSample;
use crate::simulator::{Delivery, Simulator};
use crate::truth::Truth;
use crate::vehicle::Command;

/// Most physics steps taken in one wake-up. Behind by more than this, the simulated clock slips
/// against the wall clock (counted as an overrun) rather than racing to catch up, which would
/// starve the bus and the ptys in the same loop.
pub const MAX_CATCH_UP_STEPS: u64 = 50;

/// One recorded truth instant, with what the drives commanded then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRecord {
    pub truth: Truth,
    /// Left, right drive motor command, counts.
    pub motor_command_counts: [i32; 2],
    /// Monotonic time of this instant, ns.
    pub at_ns: u64,
}

impl TruthRecord {
    /// The wire form (`topics::SIM_TRUTH`); `flight_length_m` scales the progress fraction.
    pub fn to_message(&self, flight_length_m: f64) -> SimTruth {
        let t = &self.truth;
        SimTruth {
            t_s: t.t,
            position_m: [t.x, t.y, t.z],
            heading_rad: t.heading,
            pitch_rad: t.pitch,
            roll_rad: t.roll,
            yaw_rate_rad_s: t.yaw_rate,
            speed_m_s: t.speed,
            d_left_m: t.d_left,
            d_right_m: t.d_right,
            progress_m: t.progress * flight_length_m,
            wall_contacts: t.wall_contacts,
            phase: t.phase.code(),
            _reserved: [0; 3],
            motor_command_counts: self.motor_command_counts,
        }
    }
}

/// What one wake-up produced, for the shell to put on the wires. Reused between wake-ups.
#[derive(Debug, Default)]
pub struct Outputs {
    /// Frames for the bus, each with the monotonic time it describes.
    pub can: Vec<(u64, CanFrame)>,
    /// The newest tilt sample and scan of this wake-up (the device emulators hold only the latest).
    pub tilt: Option<TiltSample>,
    pub scan: Option<Scan>,
    /// Rendered camera frames, with their exposure time (monotonic ns).
    pub frames: Vec<(u64, Frame)>,
    /// Truth at the scenario's truth period.
    pub truth: Vec<TruthRecord>,
}

impl Outputs {
    pub fn clear(&mut self) {
        self.can.clear();
        self.tilt = None;
        self.scan = None;
        self.frames.clear();
        self.truth.clear();
    }
}

/// Counters of the realtime loop.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct LoopStats {
    /// Physics steps taken.
    pub steps: u64,
    /// Wake-ups that hit [`MAX_CATCH_UP_STEPS`] and let the simulated clock slip.
    pub overruns: u64,
    /// Total slip of the simulated clock behind the wall clock, s.
    pub slipped_s: f64,
    /// Most steps taken in one wake-up.
    pub max_steps_per_wake: u64,
}

/// The world stepped in real time.
#[derive(Debug)]
pub struct World {
    sim: Simulator,
    pub can: CanDevices,
    referee: Referee,
    metrics: MetricAccumulator,
    counts_per_m_s: f64,
    /// Monotonic time of simulated t = 0, ns (moves forward when the clock slips).
    epoch_ns: u64,
    arm_rad: f64,
    truth_every: u64,
    flight_length_m: f64,
    series: Vec<TruthRecord>,
    outcome: Option<Outcome>,
    seed: u64,
    pub stats: LoopStats,
}

impl World {
    /// The world of `scenario` with `robot`, `seed`, simulated t = 0 at monotonic `start_ns`; the run
    /// ends at `max_time_s` of simulated time at the latest.
    pub fn new(
        scenario: &Scenario,
        robot: &RobotModel,
        seed: u64,
        start_ns: u64,
        max_time_s: f64,
    ) -> Result<Self, CanError> {
        let mut sim = Simulator::new(scenario, robot, seed);
        sim.set_serial_line_delays(false);
        let stairs = sim.staircase().clone();
        let referee = Referee::new(&scenario.run, sim.start.0)
            .waiting_for_first_motion()
            .with_max_time(max_time_s);
        let dt = sim.physics_step();
        Ok(Self {
            can: CanDevices::from_robot(robot, start_ns)?,
            referee,
            metrics: MetricAccumulator::new(stairs.last_nosing_x()),
            counts_per_m_s: robot.drive_counts_per_m_s(),
            epoch_ns: start_ns,
            arm_rad: scenario.start.arm_angle_deg.to_radians(),
            truth_every: ((scenario.run.truth_period_s / dt).round() as u64).max(1),
            flight_length_m: stairs.flight_length(),
            series: Vec::new(),
            outcome: None,
            seed,
            stats: LoopStats::default(),
            sim,
        })
    }

    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    pub fn flight_length_m(&self) -> f64 {
        self.flight_length_m
    }

    /// The monotonic time of simulated time `t_s`.
    pub fn monotonic_ns(&self, t_s: f64) -> u64 {
        self.epoch_ns + (t_s * 1e9).round() as u64
    }

    /// The arm set-point from now on, rad (non-finite values are refused: `false`).
    pub fn set_arm(&mut self, arm_rad: f64) -> bool {
        if arm_rad.is_finite() {
            self.arm_rad = arm_rad;
        }
        arm_rad.is_finite()
    }

    pub fn arm(&self) -> f64 {
        self.arm_rad
    }

    /// The outcome, once the climb is over.
    pub fn outcome(&self) -> Option<Outcome> {
        self.outcome
    }

    /// The recorded truth series (one record every truth period).
    pub fn series(&self) -> &[TruthRecord] {
        &self.series
    }

    /// The physics' command now: track speeds from the drives' motor commands.
    pub fn command(&self) -> Command {
        let [l, r] = self
            .can
            .motor_commands()
            .map(|c| f64::from(c) / self.counts_per_m_s);
        Command {
            left_m_s: l,
            right_m_s: r,
            arm_rad: self.arm_rad,
        }
    }

    fn actual_counts(&self) -> [i32; 2] {
        self.sim.vehicle().state.track_speed.map(|v| {
            let c = (v * self.counts_per_m_s).round();
            if c.is_finite() {
                c.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
            } else {
                0
            }
        })
    }

    /// A frame from the bus master at `now_ns`; the drives' answers go to `out`.
    pub fn on_can_frame(&mut self, frame: &CanFrame, now_ns: u64, out: &mut Outputs) {
        let mut answers = Vec::new();
        self.can.on_frame(frame, now_ns, &mut answers);
        out.can.extend(answers.into_iter().map(|f| (now_ns, f)));
    }

    /// Step the physics until it has caught up with `now_ns` (at most [`MAX_CATCH_UP_STEPS`]),
    /// then let the drives' schedules run. `wants_frames`: render camera frames.
    pub fn advance(&mut self, now_ns: u64, wants_frames: bool, out: &mut Outputs) {
        if self.outcome.is_some() {
            return;
        }
        let dt = self.sim.physics_step();
        let target = now_ns.saturating_sub(self.epoch_ns) as f64 * 1e-9;
        let mut steps = 0;
        let mut deliveries = Vec::with_capacity(8);
        let mut can = Vec::new();
        while self.sim.time() + dt <= target + 1e-9 && self.outcome.is_none() {
            if steps == MAX_CATCH_UP_STEPS {
                let behind = target - self.sim.time();
                self.epoch_ns += (behind * 1e9) as u64;
                self.stats.overruns += 1;
                self.stats.slipped_s += behind;
                break;
            }
            let actual = self.actual_counts();
            for (d, v) in self.can.drives.iter_mut().zip(actual) {
                d.set_actual_velocity(v);
            }
            let cmd = self.command();
            self.sim.step(&cmd, &mut |_| wants_frames, &mut deliveries);
            steps += 1;
            self.stats.steps += 1;
            let t = self.sim.time();
            for d in deliveries.drain(..) {
                match d {
                    Delivery::Gyro(g) => {
                        let rates = g.rate_rad_s.map(f64::to_degrees);
                        if let Some(f) = self.can.gyro.sample(rates) {
                            can.push((self.monotonic_ns(g.measured_s), f));
                        }
                    }
                    Delivery::Tilt(s) => out.tilt = Some(s),
                    Delivery::Scan(s) => out.scan = Some(s),
                    Delivery::Frame(f) => out.frames.push((self.monotonic_ns(f.captured_s), f)),
                }
            }
            let truth = self.sim.truth();
            self.metrics.add(&truth, dt);
            let record = TruthRecord {
                truth,
                motor_command_counts: self.can.motor_commands(),
                at_ns: self.monotonic_ns(t),
            };
            if self.stats.steps.is_multiple_of(self.truth_every) {
                self.series.push(record);
                out.truth.push(record);
            }
            self.outcome = self.referee.check(&truth, dt);
            if self.outcome.is_some() {
                self.series.push(record);
                out.truth.push(record);
            }
        }
        self.stats.max_steps_per_wake = self.stats.max_steps_per_wake.max(steps);
        out.can.extend(can);
        // Drive heartbeats and boot-up messages on the wall clock.
        let mut frames = Vec::new();
        for d in &mut self.can.drives {
            d.tick(now_ns, &mut frames);
        }
        out.can.extend(frames.into_iter().map(|f| (now_ns, f)));
    }

    /// Give a published frame's buffer back to the renderer.
    pub fn recycle_frame(&mut self, frame: Frame) {
        self.sim.recycle_frame(frame);
    }

    /// End the run from outside (a signal, the wall-clock bound) unless it is already over.
    pub fn end(&mut self, outcome: Outcome) {
        self.outcome.get_or_insert(outcome);
    }

    /// The climb's report (without the truth series: see [`World::series`]).
    pub fn report(&self) -> ClimbReport {
        let outcome = self.outcome.unwrap_or(Outcome::Interrupted);
        let mut r = self
            .metrics
            .report(outcome, self.seed, self.sim.time(), self.flight_length_m);
        r.wall_contacts = self.sim.truth().wall_contacts;
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stair_config::ConfigDir;

    fn world(start_ns: u64) -> World {
        let dir = ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"));
        let robot: RobotModel = dir.load("robot.toml").unwrap();
        let scenario: Scenario = dir.load("scenarios/paper_staircase.toml").unwrap();
        World::new(&scenario, &robot, 1, start_ns, 100.0).unwrap()
    }

    #[test]
    fn the_physics_keeps_up_with_the_clock_and_slips_when_far_behind() {
        let start = 1_000_000_000;
        let mut w = world(start);
        let mut out = Outputs::default();
        w.advance(start + 20_000_000, false, &mut out);
        assert_eq!(w.stats.steps, 20, "1 ms steps up to 20 ms");
        assert_eq!(w.stats.overruns, 0);
        // Gyro frames at 200 Hz (every 5 ms), stamped at their sample instants.
        assert_eq!(w.can.gyro.frames, 4);
        let first = out.can.iter().map(|(t, _)| *t).min();
        assert_eq!(first, Some(start + 5_000_000));
        assert_eq!(out.truth.len(), (20 / w.truth_every) as usize);
        // A second behind: one wake-up takes the cap, the rest is slip.
        out.clear();
        w.advance(start + 1_020_000_000, false, &mut out);
        assert_eq!(w.stats.steps, 20 + MAX_CATCH_UP_STEPS);
        assert_eq!(w.stats.overruns, 1);
        assert!((w.stats.slipped_s - 0.95).abs() < 1e-6, "{}", w.stats.slipped_s);
        out.clear();
        w.advance(start + 1_021_000_000, false, &mut out);
        assert_eq!(
            w.stats.steps,
            20 + MAX_CATCH_UP_STEPS + 1,
            "back in step after the slip"
        );
    }

    #[test]
    fn tracks_stand_still_until_the_drives_are_enabled_and_the_arm_set_point_is_held() {
        let mut w = world(0);
        assert_eq!(w.command().left_m_s, 0.0);
        assert_eq!(w.command().right_m_s, 0.0);
        assert!(w.set_arm(0.3));
        assert!(!w.set_arm(f64::NAN));
        assert_eq!(w.command().arm_rad, 0.3);
        let mut out = Outputs::default();
        w.advance(200_000_000, false, &mut out);
        let t = w.series().last().unwrap().truth;
        assert!(t.speed.abs() < 1e-3, "{}", t.speed);
        assert_eq!(w.outcome(), None, "not stuck: it has not moved yet");
        assert_eq!(w.report().outcome, Outcome::Interrupted);
    }
}
