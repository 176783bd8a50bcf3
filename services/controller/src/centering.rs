//! The centering controller (paper section 6.3): a step function of ln(d_L / d_R) with hysteresis that
//! produces the heading controller's reference.
//!
//! Inside a safe band around the centre line the reference is 0: facing straight up the stairs is
//! what keeps the cleats working, so the robot is steered only when it nears a wall. Past the engage
//! threshold the reference turns the robot back toward the centre line by a fixed angle; it returns
//! to 0 only once the robot is back inside the (smaller) release threshold, so noise around a
//! threshold cannot make the reference chatter.
//!
//! Signs: ln(d_L/d_R) > 0 means the robot is right of the centre line, so it must turn left, which is
//! a positive (CCW) heading reference.
//!
//! Observations arrive slower than the control rate (laser ~5-10 Hz, vision ~4 Hz); the caller passes
//! the latest one with its age every step. Stale, non-finite or absurd observations are refused with
//! a reason; with no fresh observation for longer than `max_age_s` the reference returns to 0 (facing
//! straight up is the nominal, safest heading) until a fresh one arrives.

use crate::params::CenteringParams;
use crate::rejection::Rejection;

/// A centre-position observation: ln(d_L / d_R) and how old it is at the time of the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentreObservation {
    pub ln_ratio: f64,
    pub age_s: f64,
}

/// The observation's ln(d_L/d_R) if it is finite, not absurd (`|ln| <= max_abs`) and not stale.
pub fn check_centre(o: &CentreObservation, max_abs: f64, max_age_s: f64) -> Result<f64, Rejection> {
    if !o.ln_ratio.is_finite() || !o.age_s.is_finite() || o.age_s < 0.0 {
        Err(Rejection::CentreNotFinite)
    } else if o.ln_ratio.abs() > max_abs {
        Err(Rejection::CentreOutOfRange)
    } else if o.age_s > max_age_s {
        Err(Rejection::CentreStale)
    } else {
        Ok(o.ln_ratio)
    }
}

/// Which way the centering controller is steering.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CenteringState {
    /// Inside the safe band (or no fresh information): reference 0.
    Centred,
    /// The robot was too far right: reference +angle (turn left).
    SteeringLeft,
    /// The robot was too far left: reference -angle (turn right).
    SteeringRight,
}

/// The hysteresis with its freshness bookkeeping.
#[derive(Debug, Clone, PartialEq)]
pub struct CenteringController {
    engage: f64,
    release: f64,
    reference_rad: f64,
    max_abs: f64,
    max_age_s: f64,
    state: CenteringState,
    /// Acquisition time (in step time) of the newest accepted observation.
    last_accepted_s: Option<f64>,
}

/// One step's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CenteringOutput {
    pub reference_rad: f64,
    pub state: CenteringState,
    /// Why this step's observation was not used, if it was not.
    pub rejected: Option<Rejection>,
}

impl CenteringController {
    pub fn new(p: &CenteringParams) -> Self {
        Self {
            engage: p.engage_ln_ratio,
            release: p.release_ln_ratio,
            reference_rad: p.reference_angle_deg.to_radians(),
            max_abs: p.max_abs_ln_ratio,
            max_age_s: p.max_age_s,
            state: CenteringState::Centred,
            last_accepted_s: None,
        }
    }

    /// The reference for the step at `now_s` given the latest observation, if any.
    pub fn update(&mut self, now_s: f64, obs: Option<CentreObservation>) -> CenteringOutput {
        let rejected = match obs {
            None => Some(Rejection::CentreMissing),
            Some(o) => match self.check(&o) {
                Ok(()) => {
                    self.last_accepted_s = Some(now_s - o.age_s);
                    self.apply(o.ln_ratio);
                    None
                }
                Err(r) => Some(r),
            },
        };
        let fresh = self.last_accepted_s.is_some_and(|t| now_s - t <= self.max_age_s);
        if !fresh {
            self.state = CenteringState::Centred;
        }
        CenteringOutput {
            reference_rad: self.reference(),
            state: self.state,
            rejected,
        }
    }

    fn check(&self, o: &CentreObservation) -> Result<(), Rejection> {
        check_centre(o, self.max_abs, self.max_age_s).map(|_| ())
    }

    /// The hysteresis itself.
    fn apply(&mut self, c: f64) {
        use CenteringState::*;
        self.state = match self.state {
            _ if c >= self.engage => SteeringLeft,
            _ if c <= -self.engage => SteeringRight,
            SteeringLeft if c > self.release => SteeringLeft,
            SteeringRight if c < -self.release => SteeringRight,
            _ => Centred,
        };
    }

    /// The largest |ln(d_L/d_R)| accepted.
    pub fn max_abs_ln_ratio(&self) -> f64 {
        self.max_abs
    }

    pub fn reference(&self) -> f64 {
        match self.state {
            CenteringState::Centred => 0.0,
            CenteringState::SteeringLeft => self.reference_rad,
            CenteringState::SteeringRight => -self.reference_rad,
        }
    }

    pub fn state(&self) -> CenteringState {
        self.state
    }

    /// Forget everything (a new climb).
    pub fn reset(&mut self) {
        self.state = CenteringState::Centred;
        self.last_accepted_s = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> CenteringParams {
        CenteringParams {
            engage_ln_ratio: 0.7,
            release_ln_ratio: 0.25,
            reference_angle_deg: 10.0,
            max_abs_ln_ratio: 3.0,
            max_age_s: 0.5,
        }
    }

    fn obs(c: f64) -> Option<CentreObservation> {
        Some(CentreObservation {
            ln_ratio: c,
            age_s: 0.0,
        })
    }

    #[test]
    fn engages_past_the_threshold_and_releases_only_inside_the_release_band() {
        let mut c = CenteringController::new(&params());
        let r10 = 10f64.to_radians();
        let seq = [
            (0.5, 0.0),
            (0.71, r10),
            (0.5, r10),
            (0.3, r10),
            (0.24, 0.0),
            (-0.69, 0.0),
            (-0.7, -r10),
        ];
        for (i, (x, want)) in seq.into_iter().enumerate() {
            let out = c.update(i as f64 * 0.1, obs(x));
            assert_eq!(out.reference_rad, want, "step {i}: ln ratio {x}");
            assert_eq!(out.rejected, None);
        }
        // Jumping straight from one side to beyond the other engage threshold switches sides.
        assert_eq!(c.update(1.0, obs(0.9)).state, CenteringState::SteeringLeft);
    }

    #[test]
    fn noise_around_the_engage_threshold_does_not_chatter() {
        let mut c = CenteringController::new(&params());
        let mut switches = 0;
        let mut last = c.reference();
        // 0.7 +- 0.3: crosses the engage threshold on about every other sample, never the release one.
        for k in 0..1000 {
            let noise = 0.3 * ((k * 7919 % 1000) as f64 / 500.0 - 1.0);
            let r = c.update(k as f64 * 0.033, obs(0.7 + noise)).reference_rad;
            if r != last {
                switches += 1;
                last = r;
            }
        }
        assert_eq!(switches, 1, "exactly one engage, no release");
    }

    #[test]
    fn bad_observations_are_refused_with_a_reason_and_keep_the_state() {
        let mut c = CenteringController::new(&params());
        c.update(0.0, obs(1.0));
        let cases = [
            (obs(f64::NAN), Rejection::CentreNotFinite),
            (obs(5.0), Rejection::CentreOutOfRange),
            (
                Some(CentreObservation {
                    ln_ratio: -1.0,
                    age_s: 0.6,
                }),
                Rejection::CentreStale,
            ),
            (
                Some(CentreObservation {
                    ln_ratio: -1.0,
                    age_s: -1.0,
                }),
                Rejection::CentreNotFinite,
            ),
        ];
        for (o, why) in cases {
            let out = c.update(0.1, o);
            assert_eq!(out.rejected, Some(why));
            assert_eq!(out.state, CenteringState::SteeringLeft);
        }
    }

    #[test]
    fn without_fresh_observations_the_reference_returns_to_zero() {
        let mut c = CenteringController::new(&params());
        assert_eq!(c.update(0.0, obs(1.0)).state, CenteringState::SteeringLeft);
        // The same observation, getting older, is still used until it is stale.
        let held = Some(CentreObservation {
            ln_ratio: 1.0,
            age_s: 0.4,
        });
        assert_eq!(c.update(0.4, held).state, CenteringState::SteeringLeft);
        let out = c.update(0.6, None);
        assert_eq!(out.state, CenteringState::Centred);
        assert_eq!(out.rejected, Some(Rejection::CentreMissing));
    }
}
