//! Two stacks on one climb: one drives, the other shadows it on exactly the same sensor samples
//! (its commands are computed and dropped). Comparing two estimator configurations over separate
//! climbs compares two trajectories as much as two estimators: a better pitch estimate moves the
//! climb sequence's transitions (they watch the pitch), the climb takes another path, and its
//! heading error, say, changes with the path. With a shadow, both estimators see the same
//! path, so the difference is theirs alone.

use stairsim::sensors::camera::Frame;
use stairsim::sensors::gyro::GyroSample;
use stairsim::sensors::laser::Scan;
use stairsim::sensors::tilt::TiltSample;
use stairsim::{Autonomy, ClimbReport, TrackFeedback, run_climb_observed};

use crate::Algorithm;
use crate::accuracy::{AccuracyTracker, EstimatorAccuracy};
use crate::run::{BIAS_SAMPLE_PERIOD_S, Setup, SetupError};
use crate::stack::Stack;

/// The driving stack and its shadow.
#[derive(Debug)]
pub struct Shadowed {
    pub driver: Stack,
    pub shadow: Stack,
}

impl Autonomy for Shadowed {
    fn command_period_s(&self) -> Option<f64> {
        self.driver.command_period_s()
    }
    fn track_feedback_period_s(&self) -> Option<f64> {
        self.driver.track_feedback_period_s()
    }
    fn on_tracks(&mut self, t: f64, s: &TrackFeedback) {
        self.driver.on_tracks(t, s);
        self.shadow.on_tracks(t, s);
    }
    fn on_gyro(&mut self, t: f64, s: &GyroSample) {
        self.driver.on_gyro(t, s);
        self.shadow.on_gyro(t, s);
    }
    fn on_tilt(&mut self, t: f64, s: &TiltSample) {
        self.driver.on_tilt(t, s);
        self.shadow.on_tilt(t, s);
    }
    fn on_scan(&mut self, t: f64, s: &Scan) {
        self.driver.on_scan(t, s);
        self.shadow.on_scan(t, s);
    }
    /// Both are asked (their frame decimators keep time by being asked); the driver decides. With
    /// the same pipeline they agree.
    fn wants_frame(&self, t: f64) -> bool {
        let wanted = self.driver.wants_frame(t);
        let _ = self.shadow.wants_frame(t);
        wanted
    }
    fn on_frame(&mut self, t: f64, f: &Frame) {
        self.driver.on_frame(t, f);
        self.shadow.on_frame(t, f);
    }
    fn command(&mut self, t: f64) -> stairsim::Command {
        let _ = self.shadow.command(t);
        self.driver.command(t)
    }
}

impl Setup {
    /// Climb `seed` with `algorithm` driven by this setup, `shadow`'s stack riding along on the
    /// same samples: the simulator's report and both estimators' accuracy (driver's, shadow's).
    pub fn climb_shadowed(
        &self,
        shadow: &Setup,
        algorithm: Algorithm,
        seed: u64,
    ) -> Result<(ClimbReport, EstimatorAccuracy, EstimatorAccuracy), SetupError> {
        let mut both = Shadowed {
            driver: self.stack(algorithm)?,
            shadow: shadow.stack(algorithm)?,
        };
        both.driver.enable_log();
        both.shadow.enable_log();
        let mut a = AccuracyTracker::new(BIAS_SAMPLE_PERIOD_S);
        let mut b = AccuracyTracker::new(BIAS_SAMPLE_PERIOD_S);
        let report = run_climb_observed(&self.scenario, &self.robot, seed, &mut both, &mut |sim, s| {
            a.observe(sim, &s.driver);
            b.observe(sim, &s.shadow);
        });
        Ok((report, a.finish(), b.finish()))
    }
}
