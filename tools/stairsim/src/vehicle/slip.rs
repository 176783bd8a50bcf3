//! Track-stair traction: how much of the drive's force reaches the stairs, and at what slip.
//!
//! Nearly all the force a track puts into a flight goes through cleats pushing against step edges
//! (paper section 6.3). Facing straight up, each track spans two to three nosings and a cleat is
//! almost always hooked on one; angled, the cleats meet the edges obliquely and skate along them.
//! So the traction limit and the slip both depend sharply on the heading:
//!
//! ```text
//! engagement  c(theta) = exp(-(theta / theta_c)^2) * min(1, n_nosings / n_full)
//! F_max       = N (mu_nosing + mu_cleat c)                    (on the stairs; mu_floor on flat ground)
//! slip scale  s0 = (s0_angled + (s0_straight - s0_angled) c) (1 + k_v |V_track|)
//! force       F  = F_max tanh(s / s0),   s = (V_track - V_ground) / max(|V_track|, |V_ground|, v_floor)
//! ```
//!
//! The slip-ratio form (a smooth Janosi-Hanamoto curve) makes slip velocity proportional to speed,
//! and `k_v` adds the cleats' tendency to skip over edges at speed. The heading and the number of
//! nosings under a track (more with the arms flat) both come from the geometry each step.

use crate::scenario::SlipParams;

/// Traction available to one track at this instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Traction {
    pub max_force: f64,
    pub slip_scale: f64,
    /// `cleat_engagement` of this track: what else acts through the cleats (the grip asymmetry)
    /// scales with it too.
    pub engagement: f64,
    speed_floor: f64,
}

/// What the geometry says about one track's contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactState {
    /// Normal load on this track, N.
    pub normal_load: f64,
    /// Nosings under the track (and its arm when flat).
    pub nosings: f64,
    /// Fraction of the load carried by nosings rather than flat floor or landing (0..1).
    pub on_stairs: f64,
}

/// Cleat engagement in [0, 1] for heading `theta` (rad) and `nosings` under the track.
pub fn cleat_engagement(p: &SlipParams, theta: f64, nosings: f64) -> f64 {
    let band = p.cleat_engagement_deg.to_radians();
    (-(theta / band).powi(2)).exp() * (nosings / p.full_engagement_nosings).min(1.0)
}

impl Traction {
    pub fn new(p: &SlipParams, contact: &ContactState, theta: f64, track_speed: f64) -> Self {
        let c = cleat_engagement(p, theta, contact.nosings);
        let w = contact.on_stairs.clamp(0.0, 1.0);
        let mu_stairs = p.nosing_friction_coeff + p.cleat_traction_coeff * c;
        let s0_stairs = p.slip_scale_angled + (p.slip_scale_straight - p.slip_scale_angled) * c;
        let mu = (1.0 - w) * p.floor_friction_coeff + w * mu_stairs;
        let s0 = ((1.0 - w) * p.slip_scale_floor + w * s0_stairs)
            * (1.0 + p.slip_speed_gain_per_m_s * track_speed.abs());
        Self {
            max_force: mu * contact.normal_load.max(0.0),
            slip_scale: s0,
            engagement: c,
            speed_floor: p.slip_speed_floor_m_s,
        }
    }

    /// Slip ratio of a track moving at `track` over ground moving at `ground`.
    pub fn slip_ratio(&self, track: f64, ground: f64) -> f64 {
        (track - ground) / track.abs().max(ground.abs()).max(self.speed_floor)
    }

    /// Force on the ground and its derivative with respect to the track speed (for the implicit step).
    pub fn force(&self, track: f64, ground: f64) -> (f64, f64) {
        let denom = track.abs().max(ground.abs()).max(self.speed_floor) * self.slip_scale;
        let x = (track - ground) / denom;
        let th = x.tanh();
        (self.max_force * th, self.max_force * (1.0 - th * th) / denom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> SlipParams {
        SlipParams {
            floor_friction_coeff: 0.9,
            nosing_friction_coeff: 0.5,
            cleat_traction_coeff: 0.8,
            cleat_engagement_deg: 6.0,
            full_engagement_nosings: 3.0,
            slip_scale_straight: 0.04,
            slip_scale_angled: 0.3,
            slip_scale_floor: 0.03,
            slip_speed_gain_per_m_s: 0.5,
            slip_speed_floor_m_s: 0.2,
        }
    }

    const STAIRS: ContactState = ContactState {
        normal_load: 88.0,
        nosings: 3.0,
        on_stairs: 1.0,
    };

    /// Slip ratio needed to climb (44 N per track on the paper's flight) at a heading.
    fn climbing_slip(theta_deg: f64) -> f64 {
        let t = Traction::new(&params(), &STAIRS, theta_deg.to_radians(), 0.5);
        t.slip_scale * (44.0 / t.max_force).atanh()
    }

    #[test]
    fn slip_grows_sharply_off_straight() {
        let s0 = climbing_slip(0.0);
        let s5 = climbing_slip(5.0);
        let s10 = climbing_slip(10.0);
        assert!(s0 < 0.03, "{s0}");
        assert!(s5 > 2.0 * s0, "{s5} vs {s0}");
        assert!(s10 > 5.0 * s0, "{s10} vs {s0}");
    }

    #[test]
    fn force_is_odd_and_bounded() {
        let t = Traction::new(&params(), &STAIRS, 0.0, 1.0);
        let (f1, d1) = t.force(1.0, 0.9);
        let (f2, _) = t.force(0.9, 1.0);
        assert!((f1 + f2).abs() < 1e-9);
        assert!(f1 > 0.0 && f1 < t.max_force && d1 > 0.0);
        assert!(t.force(10.0, -10.0).0 <= t.max_force);
    }
}
