//! The actuator gate: the last link of the safety chain before the motor drives.
//!
//! A track command reaches the drives only while all of these hold, re-checked on every arrival,
//! every permit change and every CAN cycle:
//! - the command is fresh: published no longer ago than the deadline (a hung or dead controller
//!   stops the robot within the deadline plus one CAN cycle);
//! - the controller says it is [`ControlMode::ACTIVE`] (inactive and stopping commands are zero);
//! - the supervisor's permit is granted and not expired;
//! - both drives are heard (a silent drive cannot be steered with, so neither track moves);
//! - the speeds are finite numbers.
//!
//! Otherwise the gate commands zero at once, with the reason. Forwarded speeds are scaled so the
//! faster track is within the robot's top speed (scaling both keeps the commanded curvature, which
//! clipping one track would not), then [`AccelLimiter`] limits how fast a track may *speed up*.
//! Slowing down is never delayed: the gate must be able to stop at once, and the drives' own
//! deceleration ramps shape the physical stop.
//!
//! Pure: times are passed in as CLOCK_MONOTONIC nanoseconds.

use shm_types::ControlMode;

/// What the gate enforces (from `acquisition.toml` and `robot.toml`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateLimits {
    /// A command older than this (since its publication) is stale, ns.
    pub deadline_ns: u64,
    /// Top track speed, m/s (robot.toml `tracks.max_speed_m_s`).
    pub max_speed_m_s: f64,
    /// Largest track acceleration, m/s^2 (robot.toml `tracks.max_accel_m_s2`).
    pub max_accel_m_s2: f64,
}

/// The newest track command the gate has received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandSeen {
    pub left_m_s: f64,
    pub right_m_s: f64,
    pub mode: ControlMode,
    /// When the controller published it (its header's `published_ns`).
    pub published_ns: u64,
}

/// The newest drive permit the gate has received.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PermitSeen {
    pub granted: bool,
    pub valid_until_ns: u64,
}

/// Everything the decision depends on, at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateInputs {
    pub now_ns: u64,
    pub command: Option<CommandSeen>,
    pub permit: Option<PermitSeen>,
    /// Both drives are heard and operation-enabled.
    pub drives_ready: bool,
}

/// Why the gate holds zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HoldReason {
    NoCommand,
    /// The newest command is older than the deadline.
    StaleCommand,
    /// The controller is not active (inactive or stopping on purpose).
    NotActive,
    NoPermit,
    PermitRevoked,
    PermitExpired,
    /// A speed is NaN or infinite: rejected, never clamped into a plausible number.
    NotFinite,
    /// A drive is silent, faulted or not yet enabled.
    DrivesNotReady,
}

impl HoldReason {
    /// The telemetry counter name of this reason.
    pub fn counter(self) -> &'static str {
        match self {
            HoldReason::NoCommand => "hold_no_command",
            HoldReason::StaleCommand => "hold_stale",
            HoldReason::NotActive => "hold_inactive",
            HoldReason::NoPermit | HoldReason::PermitRevoked | HoldReason::PermitExpired => "hold_permit",
            HoldReason::NotFinite => "hold_not_finite",
            HoldReason::DrivesNotReady => "hold_drives",
        }
    }
}

/// The gate's verdict.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GateDecision {
    /// Send these speeds (already within the top speed; acceleration is limited afterwards).
    Forward { left_m_s: f64, right_m_s: f64 },
    /// Send zero.
    Hold(HoldReason),
}

impl GateDecision {
    pub fn is_forward(&self) -> bool {
        matches!(self, GateDecision::Forward { .. })
    }

    /// The target speeds (zero when holding).
    pub fn speeds(&self) -> [f64; 2] {
        match *self {
            GateDecision::Forward { left_m_s, right_m_s } => [left_m_s, right_m_s],
            GateDecision::Hold(_) => [0.0, 0.0],
        }
    }
}

/// Decide what reaches the drives now. Checks run from the most to the least fundamental, so the
/// reason reported is the one an operator must fix first.
pub fn decide(limits: &GateLimits, input: &GateInputs) -> GateDecision {
    let Some(permit) = input.permit else {
        return GateDecision::Hold(HoldReason::NoPermit);
    };
    if !permit.granted {
        return GateDecision::Hold(HoldReason::PermitRevoked);
    }
    if input.now_ns >= permit.valid_until_ns {
        return GateDecision::Hold(HoldReason::PermitExpired);
    }
    let Some(cmd) = input.command else {
        return GateDecision::Hold(HoldReason::NoCommand);
    };
    if input.now_ns.saturating_sub(cmd.published_ns) > limits.deadline_ns {
        return GateDecision::Hold(HoldReason::StaleCommand);
    }
    if cmd.mode != ControlMode::ACTIVE {
        return GateDecision::Hold(HoldReason::NotActive);
    }
    if !(cmd.left_m_s.is_finite() && cmd.right_m_s.is_finite()) {
        return GateDecision::Hold(HoldReason::NotFinite);
    }
    if !input.drives_ready {
        return GateDecision::Hold(HoldReason::DrivesNotReady);
    }
    let fastest = cmd.left_m_s.abs().max(cmd.right_m_s.abs());
    let scale = if fastest > limits.max_speed_m_s {
        limits.max_speed_m_s / fastest
    } else {
        1.0
    };
    GateDecision::Forward {
        left_m_s: cmd.left_m_s * scale,
        right_m_s: cmd.right_m_s * scale,
    }
}

/// Limits how fast each track speeds up between successive writes to the drives; slowing down
/// (toward zero, or to zero on a reversal) passes at once.
#[derive(Debug, Clone, PartialEq)]
pub struct AccelLimiter {
    max_accel_m_s2: f64,
    /// Longest interval credited to one step, so a pause never licenses a jump.
    max_dt_ns: u64,
    last: [f64; 2],
    last_ns: u64,
}

impl AccelLimiter {
    /// A limiter whose last output was zero at `now_ns`.
    pub fn new(max_accel_m_s2: f64, max_dt_ns: u64, now_ns: u64) -> Self {
        Self {
            max_accel_m_s2,
            max_dt_ns,
            last: [0.0; 2],
            last_ns: now_ns,
        }
    }

    /// The speeds to write at `now_ns` for targets `target` (m/s); remembers them as the last output.
    pub fn apply(&mut self, target: [f64; 2], now_ns: u64) -> [f64; 2] {
        let dt_s = now_ns.saturating_sub(self.last_ns).min(self.max_dt_ns) as f64 * 1e-9;
        let step = self.max_accel_m_s2 * dt_s;
        let out = [0, 1].map(|i| limit_speed_up(self.last[i], target[i], step));
        self.last = out;
        self.last_ns = now_ns;
        out
    }

    /// The last speeds written.
    pub fn last(&self) -> [f64; 2] {
        self.last
    }
}

/// One track: from `previous` toward `target`, speeding up by at most `max_step`.
fn limit_speed_up(previous: f64, target: f64, max_step: f64) -> f64 {
    let same_direction = previous != 0.0 && target.signum() == previous.signum();
    if target == 0.0 || (same_direction && target.abs() <= previous.abs()) {
        return target;
    }
    // A reversal first drops to zero (slowing down), then speeds up the other way.
    let base = if same_direction { previous } else { 0.0 };
    if target > base {
        target.min(base + max_step)
    } else {
        target.max(base - max_step)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn limits() -> GateLimits {
        GateLimits {
            deadline_ns: 100 * MS,
            max_speed_m_s: 2.0,
            max_accel_m_s2: 4.0,
        }
    }

    fn good(now_ns: u64) -> GateInputs {
        GateInputs {
            now_ns,
            command: Some(CommandSeen {
                left_m_s: 0.5,
                right_m_s: 0.4,
                mode: ControlMode::ACTIVE,
                published_ns: now_ns - 10 * MS,
            }),
            permit: Some(PermitSeen {
                granted: true,
                valid_until_ns: now_ns + 500 * MS,
            }),
            drives_ready: true,
        }
    }

    #[test]
    fn a_fresh_active_permitted_command_passes_unchanged() {
        let d = decide(&limits(), &good(1_000 * MS));
        assert_eq!(
            d,
            GateDecision::Forward {
                left_m_s: 0.5,
                right_m_s: 0.4
            }
        );
    }

    #[test]
    fn every_broken_condition_holds_zero_with_its_reason() {
        let now = 1_000 * MS;
        let mut cases: Vec<(GateInputs, HoldReason)> = Vec::new();
        let mut i = good(now);
        i.command = None;
        cases.push((i, HoldReason::NoCommand));
        let mut i = good(now);
        i.command.as_mut().unwrap().published_ns = now - 101 * MS;
        cases.push((i, HoldReason::StaleCommand));
        for mode in [ControlMode::INACTIVE, ControlMode::STOPPING, ControlMode(7)] {
            let mut i = good(now);
            i.command.as_mut().unwrap().mode = mode;
            cases.push((i, HoldReason::NotActive));
        }
        let mut i = good(now);
        i.permit = None;
        cases.push((i, HoldReason::NoPermit));
        let mut i = good(now);
        i.permit.as_mut().unwrap().granted = false;
        cases.push((i, HoldReason::PermitRevoked));
        let mut i = good(now);
        i.permit.as_mut().unwrap().valid_until_ns = now;
        cases.push((i, HoldReason::PermitExpired));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut i = good(now);
            i.command.as_mut().unwrap().right_m_s = bad;
            cases.push((i, HoldReason::NotFinite));
        }
        let mut i = good(now);
        i.drives_ready = false;
        cases.push((i, HoldReason::DrivesNotReady));
        for (input, reason) in cases {
            let d = decide(&limits(), &input);
            assert_eq!(d, GateDecision::Hold(reason), "{input:?}");
            assert_eq!(d.speeds(), [0.0, 0.0]);
        }
    }

    #[test]
    fn the_deadline_is_inclusive_and_a_future_stamp_is_fresh() {
        let now = 1_000 * MS;
        let mut i = good(now);
        i.command.as_mut().unwrap().published_ns = now - 100 * MS;
        assert!(decide(&limits(), &i).is_forward());
        i.command.as_mut().unwrap().published_ns = now + 5 * MS;
        assert!(decide(&limits(), &i).is_forward());
    }

    #[test]
    fn over_speed_scales_both_tracks_keeping_the_curvature() {
        let mut i = good(1_000 * MS);
        let c = i.command.as_mut().unwrap();
        c.left_m_s = 4.0;
        c.right_m_s = -2.0;
        assert_eq!(
            decide(&limits(), &i),
            GateDecision::Forward {
                left_m_s: 2.0,
                right_m_s: -1.0
            }
        );
    }

    #[test]
    fn speeding_up_is_limited_slowing_down_is_not() {
        let mut l = AccelLimiter::new(4.0, 100 * MS, 0);
        // 10 ms at 4 m/s^2: 0.04 m/s per step.
        let out = l.apply([1.0, -1.0], 10 * MS);
        assert!(
            (out[0] - 0.04).abs() < 1e-12 && (out[1] + 0.04).abs() < 1e-12,
            "{out:?}"
        );
        let mut t = 10 * MS;
        for _ in 0..30 {
            t += 10 * MS;
            l.apply([1.0, -1.0], t);
        }
        assert!((l.last()[0] - 1.0).abs() < 1e-12, "{:?}", l.last());
        // Stop at once.
        assert_eq!(l.apply([0.0, 0.0], t + MS), [0.0, 0.0]);
        // A reversal drops to zero first, then speeds up the other way.
        let mut l = AccelLimiter::new(4.0, 100 * MS, 0);
        let mut t = 0;
        for _ in 0..50 {
            t += 10 * MS;
            l.apply([1.0, 1.0], t);
        }
        let out = l.apply([-1.0, 0.5], t + 10 * MS);
        assert!((out[0] + 0.04).abs() < 1e-12, "{out:?}");
        assert_eq!(out[1], 0.5, "slowing down in the same direction passes at once");
    }

    #[test]
    fn a_long_pause_licenses_no_jump() {
        let mut l = AccelLimiter::new(4.0, 100 * MS, 0);
        let out = l.apply([2.0, 2.0], 10_000 * MS);
        assert!((out[0] - 0.4).abs() < 1e-12, "{out:?}");
    }
}
