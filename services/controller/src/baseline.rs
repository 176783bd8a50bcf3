//! The previous algorithm (the paper's reference \[3\]), kept so Table 1 can be reproduced side by side.
//!
//! It ran on vision alone at about 4 Hz: the heading and the centre position both came from the stair
//! edges in one camera frame, 0.25 s apart. A kinematic proportional law turned the heading error into
//! a yaw-rate command, `u = -Kp (theta - r)`, and a separate rule steered toward the centre by changing
//! the heading reference continuously with the centre position, `r = k_c ln(d_L/d_R)` clamped to
//! `+-r_max` (positive ln: right of centre, so turn left: a positive reference). Changing the reference
//! all the time is what made its heading oscillate widely (paper Fig. 8).
//!
//! **4 Hz, two places.** (1) The caller must feed it vision observations only (vision heading in place
//! of the fused heading, vision d_L/d_R as the centre observation), decimated to the old rate; the
//! [`Decimator`] here is the helper for that (`if dec.due(t) { latest = vision_sample }`). (2) The
//! baseline itself recomputes its command only at `baseline.rate_hz` and holds it in between, even
//! when stepped at the controller's rate, as the old loop did.

use crate::params::BaselineParams;

/// Passes one event per period: the 4 Hz sampler of the old vision loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Decimator {
    period_s: f64,
    next_due_s: Option<f64>,
}

impl Decimator {
    pub fn new(rate_hz: f64) -> Self {
        Self {
            period_s: 1.0 / rate_hz,
            next_due_s: None,
        }
    }

    /// Whether an event at `time_s` is due; the first call always is. Due times advance on a fixed
    /// grid (no drift from late calls), skipping missed periods instead of bursting to catch up.
    pub fn due(&mut self, time_s: f64) -> bool {
        match self.next_due_s {
            Some(next) if time_s < next => false,
            Some(next) => {
                let missed = ((time_s - next) / self.period_s).floor();
                self.next_due_s = Some(next + (missed + 1.0) * self.period_s);
                true
            }
            None => {
                self.next_due_s = Some(time_s + self.period_s);
                true
            }
        }
    }

    pub fn reset(&mut self) {
        self.next_due_s = None;
    }
}

/// The old proportional heading law with its continuous centre rule, at its own rate.
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineController {
    heading_gain: f64,
    centre_gain_rad: f64,
    max_reference_rad: f64,
    max_yaw_rate_rad_s: f64,
    decimator: Decimator,
    held_command_rad_s: f64,
    held_reference_rad: f64,
}

/// One step's result (held between the baseline's own updates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaselineOutput {
    pub yaw_rate_cmd_rad_s: f64,
    pub reference_rad: f64,
    /// Whether the command was recomputed this step.
    pub updated: bool,
}

impl BaselineController {
    /// `max_yaw_rate_rad_s` is the same actuator limit the model-based controller uses.
    pub fn new(p: &BaselineParams, max_yaw_rate_rad_s: f64) -> Self {
        Self {
            heading_gain: p.heading_gain_per_s,
            centre_gain_rad: p.centre_gain_deg.to_radians(),
            max_reference_rad: p.max_reference_deg.to_radians(),
            max_yaw_rate_rad_s,
            decimator: Decimator::new(p.rate_hz),
            held_command_rad_s: 0.0,
            held_reference_rad: 0.0,
        }
    }

    /// The command at `time_s` from the (vision) heading and, if fresh, the (vision) ln(d_L/d_R);
    /// `centring` false keeps the reference at 0 (before the robot is on the flight).
    pub fn step(
        &mut self,
        time_s: f64,
        heading_rad: f64,
        ln_ratio: Option<f64>,
        centring: bool,
    ) -> BaselineOutput {
        let updated = self.decimator.due(time_s);
        if updated {
            let r = match (centring, ln_ratio) {
                (true, Some(c)) => {
                    (self.centre_gain_rad * c).clamp(-self.max_reference_rad, self.max_reference_rad)
                }
                _ => 0.0,
            };
            let u = -self.heading_gain * (heading_rad - r);
            self.held_reference_rad = r;
            self.held_command_rad_s = u.clamp(-self.max_yaw_rate_rad_s, self.max_yaw_rate_rad_s);
        }
        BaselineOutput {
            yaw_rate_cmd_rad_s: self.held_command_rad_s,
            reference_rad: self.held_reference_rad,
            updated,
        }
    }

    pub fn reset(&mut self) {
        self.decimator.reset();
        self.held_command_rad_s = 0.0;
        self.held_reference_rad = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> BaselineParams {
        BaselineParams {
            rate_hz: 4.0,
            heading_gain_per_s: 1.5,
            centre_gain_deg: 15.0,
            max_reference_deg: 15.0,
            climb_m_s: 0.3,
            max_age_s: 0.6,
        }
    }

    #[test]
    fn decimator_passes_four_events_per_second_from_a_thirty_hertz_stream() {
        let mut d = Decimator::new(4.0);
        let passed = (0..300).filter(|k| d.due(*k as f64 / 30.0)).count();
        assert_eq!(passed, 40, "10 s at 4 Hz");
    }

    #[test]
    fn decimator_skips_missed_periods_instead_of_bursting() {
        let mut d = Decimator::new(4.0);
        assert!(d.due(0.0));
        assert!(d.due(1.0)); // 3 periods missed
        assert!(!d.due(1.1), "no burst of catch-up events");
        assert!(d.due(1.25));
    }

    #[test]
    fn command_is_proportional_and_held_between_updates() {
        let mut b = BaselineController::new(&params(), 1.0);
        let out = b.step(0.0, 0.1, None, true);
        assert!(out.updated);
        assert!((out.yaw_rate_cmd_rad_s + 0.15).abs() < 1e-12, "u = -Kp theta");
        // A different heading 1/30 s later does not change the held command.
        let out = b.step(1.0 / 30.0, -0.3, None, true);
        assert!(!out.updated);
        assert!((out.yaw_rate_cmd_rad_s + 0.15).abs() < 1e-12);
        // Saturated at the next update.
        assert_eq!(b.step(0.25, -2.0, None, true).yaw_rate_cmd_rad_s, 1.0);
    }

    #[test]
    fn centre_position_moves_the_reference_toward_the_centre_line_clamped() {
        let mut b = BaselineController::new(&params(), 1.0);
        // Right of centre (ln > 0): turn left, positive reference.
        let out = b.step(0.0, 0.0, Some(0.5), true);
        assert!((out.reference_rad - 7.5f64.to_radians()).abs() < 1e-12);
        assert!(out.yaw_rate_cmd_rad_s > 0.0, "CCW: turn left");
        let out = b.step(0.25, 0.0, Some(-3.0), true);
        assert!((out.reference_rad + 15f64.to_radians()).abs() < 1e-12);
        assert_eq!(b.step(0.5, 0.0, Some(-3.0), false).reference_rad, 0.0);
    }
}
