//! When a climb is over: the one set of end conditions both the fast mode and the realtime binary
//! apply, step by step, to the ground truth, so the two modes cannot drift apart.
//!
//! In order of precedence at each step: reached the top (on the landing and slower than
//! `stopped_speed_m_s` for [`STOPPED_ON_LANDING_S`]), tipped (pitch or roll beyond the scenario's
//! limits), left the flight (heading beyond `max_heading_deg` while on the stairs, or more than
//! [`SLID_BACK_M`] behind the start), stuck (no forward progress of `stuck_progress_m` for
//! `stuck_time_s`), timed out (`max_time_s`).
//!
//! The one difference between the modes is when the stuck clock starts. In fast mode the software
//! commands from the first step, so it starts at once. In realtime the process set takes seconds to
//! start, bring its sensors up and converge before the first command, and a robot standing still
//! for that long is not stuck: [`Referee::waiting_for_first_motion`] starts the clock only when the
//! robot first moves.

use crate::metrics::Outcome;
use crate::scenario::RunParams;
use crate::truth::Truth;
use crate::vehicle::Phase;

/// Time on the landing below the stopped speed that counts as "stopped at the top", s.
pub const STOPPED_ON_LANDING_S: f64 = 0.3;
/// Behind the start pose by more than this the robot has slid back off the stairs, m.
pub const SLID_BACK_M: f64 = 1.0;

/// Watches one climb's truth and says when and how it ended.
#[derive(Debug, Clone)]
pub struct Referee {
    run: RunParams,
    start_x: f64,
    wait_for_motion: bool,
    moved: bool,
    best_x: f64,
    best_x_t: f64,
    still_on_landing_s: f64,
}

impl Referee {
    /// A referee for a climb that starts at `start_x` (the start pose's x in S) under `run`'s limits;
    /// the stuck clock runs from t = 0.
    pub fn new(run: &RunParams, start_x: f64) -> Self {
        Self {
            run: run.clone(),
            start_x,
            wait_for_motion: false,
            moved: true,
            best_x: start_x,
            best_x_t: 0.0,
            still_on_landing_s: 0.0,
        }
    }

    /// The stuck clock starts only once the robot has first moved (ground speed above the stopped
    /// speed, or forward of the start by the stuck progress).
    pub fn waiting_for_first_motion(mut self) -> Self {
        self.wait_for_motion = true;
        self.moved = false;
        self
    }

    /// Bound the climb at `max_time_s` of simulated time instead of the scenario's.
    pub fn with_max_time(mut self, max_time_s: f64) -> Self {
        self.run.max_time_s = max_time_s;
        self
    }

    /// The time bound in force, s.
    pub fn max_time_s(&self) -> f64 {
        self.run.max_time_s
    }

    /// Has the robot moved yet (always true unless waiting for the first motion)?
    pub fn has_moved(&self) -> bool {
        self.moved
    }

    /// The truth after a physics step of `dt`: `Some(outcome)` once the climb is over.
    pub fn check(&mut self, truth: &Truth, dt: f64) -> Option<Outcome> {
        let run = &self.run;
        let t = truth.t;
        if !self.moved {
            self.moved =
                truth.speed.abs() > run.stopped_speed_m_s || truth.x > self.start_x + run.stuck_progress_m;
            self.best_x = self.best_x.max(truth.x);
            self.best_x_t = t;
        }
        if truth.x > self.best_x + run.stuck_progress_m {
            self.best_x = truth.x;
            self.best_x_t = t;
        }
        if truth.phase == Phase::Landing && truth.speed.abs() < run.stopped_speed_m_s {
            self.still_on_landing_s += dt;
        } else {
            self.still_on_landing_s = 0.0;
        }
        if self.still_on_landing_s >= STOPPED_ON_LANDING_S {
            return Some(Outcome::ReachedTop);
        }
        if truth.pitch.abs() > run.max_pitch_deg.to_radians()
            || truth.roll.abs() > run.max_roll_deg.to_radians()
        {
            return Some(Outcome::Tipped);
        }
        let on_stairs =
            matches!(truth.phase, Phase::Mounting | Phase::Flight | Phase::Cresting) && truth.x > 0.0;
        if (on_stairs && truth.heading.abs() > run.max_heading_deg.to_radians())
            || truth.x < self.start_x - SLID_BACK_M
        {
            return Some(Outcome::LeftFlight);
        }
        if t - self.best_x_t > run.stuck_time_s {
            return Some(Outcome::Stuck);
        }
        if t >= run.max_time_s {
            return Some(Outcome::TimedOut);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run() -> RunParams {
        RunParams {
            physics_step_s: 0.001,
            max_time_s: 100.0,
            stuck_time_s: 5.0,
            stuck_progress_m: 0.05,
            stopped_speed_m_s: 0.02,
            max_pitch_deg: 60.0,
            max_roll_deg: 30.0,
            max_heading_deg: 60.0,
            truth_period_s: 0.05,
        }
    }

    fn at(t: f64, x: f64, speed: f64) -> Truth {
        Truth {
            t,
            x,
            y: 0.0,
            z: 0.0,
            heading: 0.0,
            yaw_zyx: 0.0,
            yaw_rate: 0.0,
            pitch: 0.0,
            roll: 0.0,
            speed,
            d_left: 0.5,
            d_right: 0.5,
            phase: Phase::Approach,
            progress: 0.0,
            arm: 0.0,
            track_speed: [0.0; 2],
            wall_contacts: 0,
        }
    }

    /// Standing still from t = 0 to `until`, 10 ms steps; the first outcome, if any.
    fn stand(r: &mut Referee, from: f64, until: f64, x: f64) -> Option<(f64, Outcome)> {
        let mut t = from;
        while t < until {
            t += 0.01;
            if let Some(o) = r.check(&at(t, x, 0.0), 0.01) {
                return Some((t, o));
            }
        }
        None
    }

    #[test]
    fn fast_mode_is_stuck_after_standing_still_for_the_stuck_time() {
        let mut r = Referee::new(&run(), -1.0);
        let (t, o) = stand(&mut r, 0.0, 20.0, -1.0).expect("an outcome");
        assert_eq!(o, Outcome::Stuck);
        assert!((t - 5.0).abs() < 0.02, "{t}");
    }

    #[test]
    fn realtime_stuck_clock_waits_for_the_first_motion() {
        let mut r = Referee::new(&run(), -1.0).waiting_for_first_motion();
        assert_eq!(
            stand(&mut r, 0.0, 30.0, -1.0),
            None,
            "no stuck verdict before the robot moved"
        );
        assert!(!r.has_moved());
        // It moves forward a little at t = 30 s, then stops: stuck 5 s after the last progress.
        assert_eq!(r.check(&at(30.01, -0.9, 0.1), 0.01), None);
        assert!(r.has_moved());
        let (t, o) = stand(&mut r, 30.01, 60.0, -0.9).expect("an outcome");
        assert_eq!(o, Outcome::Stuck);
        assert!((t - 35.01).abs() < 0.02, "{t}");
    }

    #[test]
    fn stopped_on_the_landing_is_the_top_and_tipping_fails() {
        let mut r = Referee::new(&run(), -1.0);
        let mut landing = at(1.0, 3.0, 0.0);
        landing.phase = Phase::Landing;
        assert_eq!(r.check(&landing, 0.1), None);
        assert_eq!(r.check(&landing, 0.1), None);
        assert_eq!(r.check(&landing, 0.1), Some(Outcome::ReachedTop));
        let mut r = Referee::new(&run(), -1.0);
        let mut tipped = at(1.0, 1.0, 0.3);
        tipped.pitch = 61f64.to_radians();
        assert_eq!(r.check(&tipped, 0.01), Some(Outcome::Tipped));
    }

    #[test]
    fn the_time_bound_can_be_replaced() {
        let mut r = Referee::new(&run(), -1.0)
            .waiting_for_first_motion()
            .with_max_time(2.0);
        let (t, o) = stand(&mut r, 0.0, 10.0, -1.0).expect("an outcome");
        assert_eq!(o, Outcome::TimedOut);
        assert!((t - 2.0).abs() < 0.02, "{t}");
    }
}
