//! The climb sequence (paper section 7, plus the slow-down before the landing it names as future work).
//!
//! Approach: arms forward, drive slowly to the first step, holding the heading (or straight, with
//! `steer_before_flight` off, as the paper's robot did). Mount: the pitch rises
//! as the arms lift the nose onto the first step; once the pitch has been above the climbing threshold
//! for a hold time the robot is on the flight. Climb: the heading and centering controllers steer;
//! after a configured distance or time on the flight the arms go flat for traction. Levelling: near
//! the top the tilt levels out; once it has stayed level for a hold time the climb is done and the
//! tracks stop.
//!
//! Beyond the paper: while climbing, the laser (scanning parallel to the flight) sees the wall at the
//! far side of the landing as a segment perpendicular to the direction of travel. Its distance ramps
//! the forward speed linearly from the climb speed down to the landing speed between two configured
//! distances, so the robot reaches the landing slowly instead of abruptly; the commanded speed at the
//! moment the tilt first levels out is reported as the landing speed.
//!
//! Distance on the flight is the integral of the commanded forward speed (the controller has no
//! odometry input); with track slip it over-estimates, which only makes the arms go flat a bit early.

use stair_config::robot::Arms;

use crate::params::{SequencerParams, Speeds};

/// Why a climb was aborted (the tracks stop and the arms stay where they are).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AbortReason {
    /// The pitch never rose: no step where one was expected.
    ApproachTimeout,
    /// The robot did not get onto the flight.
    MountTimeout,
    /// The top was never detected.
    ClimbTimeout,
    /// Pitch above the abort threshold: tipping backwards.
    PitchTooSteep,
}

impl AbortReason {
    /// How the reason is reported (`stairctl eval`, logs).
    pub fn name(self) -> &'static str {
        match self {
            Self::ApproachTimeout => "approach_timeout",
            Self::MountTimeout => "mount_timeout",
            Self::ClimbTimeout => "climb_timeout",
            Self::PitchTooSteep => "pitch_too_steep",
        }
    }
}

/// Where in the climb the robot is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Approach,
    Mount,
    Climb,
    Levelling,
    Done,
    Aborted(AbortReason),
}

impl Phase {
    /// Done or aborted: the tracks stay stopped until the controller is reset.
    pub fn is_terminal(self) -> bool {
        matches!(self, Phase::Done | Phase::Aborted(_))
    }

    pub fn name(self) -> &'static str {
        match self {
            Phase::Approach => "approach",
            Phase::Mount => "mount",
            Phase::Climb => "climb",
            Phase::Levelling => "levelling",
            Phase::Done => "done",
            Phase::Aborted(_) => "aborted",
        }
    }
}

/// What steers the robot in a phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Steering {
    /// Keep the heading at 0 (toward the stairs); no centering yet.
    HoldHeading,
    /// Equal track speeds, no feedback: the paper's approach and first step, before "the robot
    /// would start the control algorithm" (its section 7).
    Straight,
    /// Heading and centering control (the climbing algorithm).
    Climb,
    /// No motion.
    Stop,
}

/// The sequencer's inputs for one step (already checked by the caller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequencerInput {
    pub time_s: f64,
    pub pitch_rad: f64,
    /// Distance to the wall ahead, if a fresh valid observation exists.
    pub wall_ahead_m: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequencerOutput {
    pub phase: Phase,
    pub steering: Steering,
    /// Forward speed V the track speeds are built around, m/s.
    pub forward_speed_m_s: f64,
    pub arm_angle_deg: f64,
}

/// Reported when the tilt first levels out at the top.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingReport {
    pub time_s: f64,
    /// The commanded forward speed at that moment.
    pub forward_speed_m_s: f64,
    /// Whether the wall ahead was seen (and so the slow-down ran) before the landing.
    pub wall_seen: bool,
    /// Commanded distance travelled on the flight.
    pub distance_on_flight_m: f64,
}

/// The fixed settings of a sequencer.
#[derive(Debug, Clone, PartialEq)]
struct Settings {
    p: SequencerParams,
    approach_m_s: f64,
    climb_m_s: f64,
    landing_m_s: f64,
    accel_m_s2: f64,
    arm_forward_deg: f64,
    arm_flat_deg: f64,
}

/// What changes during a climb.
#[derive(Debug, Clone, PartialEq)]
struct State {
    phase: Phase,
    phase_start_s: Option<f64>,
    last_time_s: Option<f64>,
    hold_since_s: Option<f64>,
    climb_start_s: f64,
    distance_m: f64,
    arms_flat: bool,
    arm_angle_deg: f64,
    speed_m_s: f64,
    landing_cap_m_s: f64,
    wall_seen: bool,
    landing: Option<LandingReport>,
}

impl State {
    fn initial(s: &Settings) -> Self {
        Self {
            phase: Phase::Approach,
            phase_start_s: None,
            last_time_s: None,
            hold_since_s: None,
            climb_start_s: 0.0,
            distance_m: 0.0,
            arms_flat: false,
            arm_angle_deg: s.arm_forward_deg,
            speed_m_s: 0.0,
            landing_cap_m_s: f64::INFINITY,
            wall_seen: false,
            landing: None,
        }
    }
}

/// The climb sequence state machine.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequencer {
    cfg: Settings,
    s: State,
}

impl Sequencer {
    /// `climb_m_s` is the algorithm's speed on the flight; `accel_m_s2` the slew limit of the forward speed.
    pub fn new(p: &SequencerParams, speeds: &Speeds, climb_m_s: f64, accel_m_s2: f64, arms: &Arms) -> Self {
        let cfg = Settings {
            p: p.clone(),
            approach_m_s: speeds.approach_m_s,
            climb_m_s,
            landing_m_s: speeds.landing_m_s.min(climb_m_s),
            accel_m_s2,
            arm_forward_deg: arms.forward_angle_deg,
            arm_flat_deg: arms.flat_angle_deg,
        };
        let s = State::initial(&cfg);
        Self { cfg, s }
    }

    /// Start over at the approach (a new climb).
    pub fn reset(&mut self) {
        self.s = State::initial(&self.cfg);
    }

    pub fn phase(&self) -> Phase {
        self.s.phase
    }

    pub fn landing(&self) -> Option<LandingReport> {
        self.s.landing
    }

    /// Commanded distance travelled on the flight so far.
    pub fn distance_on_flight_m(&self) -> f64 {
        self.s.distance_m
    }

    /// Stop at once (used by the caller when its inputs fail for too long); the phase is kept.
    pub fn stopped_output(&mut self) -> SequencerOutput {
        self.s.speed_m_s = 0.0;
        SequencerOutput {
            phase: self.s.phase,
            steering: Steering::Stop,
            forward_speed_m_s: 0.0,
            arm_angle_deg: self.s.arm_angle_deg,
        }
    }

    pub fn update(&mut self, input: &SequencerInput) -> SequencerOutput {
        let t = input.time_s;
        let dt = self.s.last_time_s.map_or(0.0, |last| (t - last).max(0.0));
        self.s.last_time_s = Some(t);
        let since = t - *self.s.phase_start_s.get_or_insert(t);
        let pitch_deg = input.pitch_rad.to_degrees();
        if matches!(self.s.phase, Phase::Climb | Phase::Levelling) {
            self.s.distance_m += self.s.speed_m_s * dt;
        }
        if !self.s.phase.is_terminal() && pitch_deg > self.cfg.p.abort_pitch_deg {
            self.enter(Phase::Aborted(AbortReason::PitchTooSteep), t);
        }
        match self.s.phase {
            Phase::Approach => {
                if pitch_deg >= self.cfg.p.mount_pitch_deg {
                    self.enter(Phase::Mount, t);
                } else if since > self.cfg.p.approach_timeout_s {
                    self.enter(Phase::Aborted(AbortReason::ApproachTimeout), t);
                }
            }
            Phase::Mount => {
                if self.held(
                    pitch_deg >= self.cfg.p.climb_pitch_deg,
                    t,
                    self.cfg.p.climb_hold_s,
                ) {
                    self.enter(Phase::Climb, t);
                    self.s.climb_start_s = t;
                    self.s.distance_m = 0.0;
                } else if since > self.cfg.p.mount_timeout_s {
                    self.enter(Phase::Aborted(AbortReason::MountTimeout), t);
                }
            }
            Phase::Climb => {
                let top_armed = self.s.distance_m >= self.cfg.p.top_armed_after_m;
                if top_armed && pitch_deg < self.cfg.p.level_pitch_deg {
                    self.s.phase = Phase::Levelling;
                    self.s.hold_since_s = Some(t);
                    self.s.landing = Some(LandingReport {
                        time_s: t,
                        forward_speed_m_s: self.s.speed_m_s,
                        wall_seen: self.s.wall_seen,
                        distance_on_flight_m: self.s.distance_m,
                    });
                } else if t - self.s.climb_start_s > self.cfg.p.climb_timeout_s {
                    self.enter(Phase::Aborted(AbortReason::ClimbTimeout), t);
                }
            }
            Phase::Levelling => {
                if pitch_deg >= self.cfg.p.level_pitch_deg {
                    // A bump on the last nosing, not the top yet.
                    self.s.phase = Phase::Climb;
                    self.s.hold_since_s = None;
                } else if self.held(true, t, self.cfg.p.level_hold_s) {
                    self.enter(Phase::Done, t);
                }
            }
            Phase::Done | Phase::Aborted(_) => {}
        }
        self.arms(t);
        self.speed(input.wall_ahead_m, dt);
        SequencerOutput {
            phase: self.s.phase,
            steering: match self.s.phase {
                Phase::Approach | Phase::Mount if self.cfg.p.steer_before_flight => Steering::HoldHeading,
                Phase::Approach | Phase::Mount => Steering::Straight,
                Phase::Climb | Phase::Levelling => Steering::Climb,
                Phase::Done | Phase::Aborted(_) => Steering::Stop,
            },
            forward_speed_m_s: self.s.speed_m_s,
            arm_angle_deg: self.s.arm_angle_deg,
        }
    }

    fn enter(&mut self, phase: Phase, t: f64) {
        self.s.phase = phase;
        self.s.phase_start_s = Some(t);
        self.s.hold_since_s = None;
    }

    /// Whether `cond` has held continuously for `hold_s` (tracked in `hold_since_s`).
    fn held(&mut self, cond: bool, t: f64, hold_s: f64) -> bool {
        if !cond {
            self.s.hold_since_s = None;
            return false;
        }
        t - *self.s.hold_since_s.get_or_insert(t) >= hold_s
    }

    fn arms(&mut self, t: f64) {
        match self.s.phase {
            Phase::Approach | Phase::Mount => self.s.arm_angle_deg = self.cfg.arm_forward_deg,
            Phase::Climb => {
                let far = self.s.distance_m >= self.cfg.p.arms_flat_after_m;
                let long = t - self.s.climb_start_s >= self.cfg.p.arms_flat_after_s;
                self.s.arms_flat |= far || long;
                self.s.arm_angle_deg = if self.s.arms_flat {
                    self.cfg.arm_flat_deg
                } else {
                    self.cfg.arm_forward_deg
                };
            }
            Phase::Levelling | Phase::Done => self.s.arm_angle_deg = self.cfg.arm_flat_deg,
            // Moving the arms in a fault could make things worse: keep them where they are.
            Phase::Aborted(_) => {}
        }
    }

    fn speed(&mut self, wall_ahead_m: Option<f64>, dt: f64) {
        // Armed with the top detection: at the foot of the flight the tilted scan plane sees the
        // first steps as a wall ahead (~1-2 m), and a stale such reading at the start of the climb
        // latched the landing speed for the whole flight in the realtime set.
        let armed = self.s.distance_m >= self.cfg.p.top_armed_after_m;
        if let (Some(d), Phase::Climb | Phase::Levelling, true) = (wall_ahead_m, self.s.phase, armed) {
            self.s.wall_seen = true;
            let span = self.cfg.p.slow_down_wall_m - self.cfg.p.landing_wall_m;
            let frac = ((d - self.cfg.p.landing_wall_m) / span).clamp(0.0, 1.0);
            let cap = self.cfg.landing_m_s + (self.cfg.climb_m_s - self.cfg.landing_m_s) * frac;
            // Latched: a noisy or lost wall must not speed the robot up again.
            self.s.landing_cap_m_s = self.s.landing_cap_m_s.min(cap);
        }
        let target = match self.s.phase {
            Phase::Approach | Phase::Mount => self.cfg.approach_m_s,
            Phase::Climb => self.cfg.climb_m_s.min(self.s.landing_cap_m_s),
            Phase::Levelling => self.cfg.landing_m_s,
            Phase::Done | Phase::Aborted(_) => {
                self.s.speed_m_s = 0.0;
                return;
            }
        };
        let step = self.cfg.accel_m_s2 * dt;
        self.s.speed_m_s += (target - self.s.speed_m_s).clamp(-step, step);
    }
}
