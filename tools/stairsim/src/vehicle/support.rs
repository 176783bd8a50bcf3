//! How the staircase holds the robot up: the pitch and height of each track from the profile.
//!
//! Each track is a rigid bar (its contact length, rear end to the arm pivot at the front) with the
//! arm hinged at the front at the commanded angle (positive: raised above the bar line). Resting
//! under gravity, the pose is the one that puts the centre of gravity lowest while the outline stays
//! on or above every nosing and every flat surface under its ends — on the flight that is the line
//! through the nosings, at the bottom it is the rear on the floor and the arms on the first nosing,
//! and at the top the robot tips onto the landing as soon as its CG passes the last nosing.
//!
//! Solved in the x-z plane of S (the profile depends on x only) per track, with the track's x-extent
//! foreshortened by the heading. A coarse scan over the slope followed by a golden-section refine
//! finds the global optimum even when it jumps (cresting). The body follows this quasi-static pose
//! through a second-order response (`vehicle::dynamics`), so tipping takes time and gyros see it.

use crate::geometry::Staircase;

/// The bar geometry of one track (stations along the track from O, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarGeometry {
    /// Rear end of the contact (negative).
    pub rear: f64,
    /// Front end: the arm pivot.
    pub front: f64,
    pub arm_length: f64,
    /// d_CG ahead of O along the track, and height of the CG above the track line.
    pub cg_ahead: f64,
    pub cg_height: f64,
}

/// Where one track rests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BarPose {
    /// Slope of the track line in the x-z plane (= inclination of the support plane), rad.
    pub slope: f64,
    /// Height of the track line at the track's station of O.
    pub z: f64,
    /// Nosings touching the track (or its arm while that lies within 10 deg of the track line).
    pub nosings: f64,
    /// Share of the touching contacts that are nosings (the rest are flat floor or landing).
    pub on_stairs: f64,
}

const TOUCH_M: f64 = 0.005;
const SCAN_MIN: f64 = -50.0 * std::f64::consts::PI / 180.0;
const SCAN_MAX: f64 = 60.0 * std::f64::consts::PI / 180.0;
const SCAN_STEPS: usize = 23;
const REFINE_ITERS: usize = 22;

/// Evaluate the lowest O height and CG height of a bar at slope `beta`.
struct Eval<'a> {
    stairs: &'a Staircase,
    g: &'a BarGeometry,
    x_o: f64,
    fore: f64,
    arm_angle: f64,
    /// First nosing the track is pressing against from the front: it and everything beyond are
    /// out of reach (the track is in front of that riser, not on it).
    blocked: Option<usize>,
}

impl Eval<'_> {
    fn surface(&self, x: f64) -> f64 {
        match self.blocked {
            Some(i) if x >= self.stairs.nosings[i].0 => {
                self.stairs.surface_z(self.stairs.nosings[i].0 - 1e-9)
            }
            _ => self.stairs.surface_z(x),
        }
    }

    fn reachable(&self, range: std::ops::Range<usize>) -> std::ops::Range<usize> {
        match self.blocked {
            Some(b) => range.start.min(b)..range.end.min(b),
            None => range,
        }
    }

    /// (height of O on the track line, CG height) for slope `beta`.
    fn at(&self, beta: f64) -> (f64, f64) {
        let (s, c) = beta.sin_cos();
        let t = s / c;
        let xr = self.x_o + self.g.rear * self.fore * c;
        let xp = self.x_o + self.g.front * self.fore * c;
        let st = self.stairs;
        let mut req = self.surface(xr) - (xr - self.x_o) * t;
        req = req.max(self.surface(xp) - (xp - self.x_o) * t);
        for i in self.reachable(st.nosings_between(xr, xp)) {
            let (nx, nz) = st.nosings[i];
            req = req.max(nz - (nx - self.x_o) * t);
        }
        let gamma = beta + self.arm_angle;
        let (gs, gc) = gamma.sin_cos();
        if gc > 0.05 {
            let tg = gs / gc;
            let xt = xp + self.g.arm_length * self.fore * gc;
            let base = (xp - self.x_o) * t;
            req = req.max(self.surface(xt) - base - (xt - xp) * tg);
            for i in self.reachable(st.nosings_between(xp, xt)) {
                let (nx, nz) = st.nosings[i];
                req = req.max(nz - base - (nx - xp) * tg);
            }
        }
        let cg = req + self.g.cg_ahead * self.fore * s + self.g.cg_height * c;
        (req, cg)
    }

    /// Contacts touching the solved pose.
    fn contacts(&self, beta: f64, z: f64) -> (f64, f64) {
        let (s, c) = beta.sin_cos();
        let t = s / c;
        let st = self.stairs;
        let xr = self.x_o + self.g.rear * self.fore * c;
        let xp = self.x_o + self.g.front * self.fore * c;
        let line = |x: f64| z + (x - self.x_o) * t;
        let mut nosings = 0.0;
        let mut flat = 0.0;
        for x in [xr, xp] {
            if line(x) - st.surface_z(x) < TOUCH_M {
                flat += 1.0;
            }
        }
        for i in st.nosings_between(xr, xp) {
            let (nx, nz) = st.nosings[i];
            if line(nx) - nz < TOUCH_M {
                nosings += 1.0;
            }
        }
        if self.arm_angle.abs() < 10f64.to_radians() {
            let gamma = beta + self.arm_angle;
            let (gs, gc) = gamma.sin_cos();
            let xt = xp + self.g.arm_length * self.fore * gc;
            for i in st.nosings_between(xp + 1e-9, xt) {
                let (nx, nz) = st.nosings[i];
                if line(xp) + (nx - xp) * gs / gc - nz < TOUCH_M {
                    nosings += 1.0;
                }
            }
        }
        let total = nosings + flat;
        (nosings, if total > 0.0 { nosings / total } else { 0.0 })
    }
}

/// Rest pose of one track whose station of O is at horizontal `x_o`, heading `theta` (in-plane),
/// with nosings from `blocked` on out of reach (see [`riser_contact`]).
pub fn rest_pose(
    stairs: &Staircase,
    g: &BarGeometry,
    x_o: f64,
    theta: f64,
    arm_angle: f64,
    blocked: Option<usize>,
) -> BarPose {
    let e = Eval {
        stairs,
        g,
        x_o,
        fore: theta.cos().abs().max(0.05),
        arm_angle,
        blocked,
    };
    let step = (SCAN_MAX - SCAN_MIN) / (SCAN_STEPS - 1) as f64;
    let mut best = (SCAN_MIN, f64::INFINITY);
    for k in 0..SCAN_STEPS {
        let b = SCAN_MIN + step * k as f64;
        let cg = e.at(b).1;
        if cg < best.1 {
            best = (b, cg);
        }
    }
    // Golden-section refine within one scan step either side of the best sample.
    let (mut lo, mut hi) = (best.0 - step, best.0 + step);
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = hi - r * (hi - lo);
    let mut x2 = lo + r * (hi - lo);
    let (mut f1, mut f2) = (e.at(x1).1, e.at(x2).1);
    for _ in 0..REFINE_ITERS {
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - r * (hi - lo);
            f1 = e.at(x1).1;
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + r * (hi - lo);
            f2 = e.at(x2).1;
        }
    }
    let mut beta = 0.5 * (lo + hi);
    if best.1 < e.at(beta).1 {
        beta = best.0;
    }
    let z = e.at(beta).0;
    let (nosings, on_stairs) = e.contacts(beta, z);
    BarPose {
        slope: beta,
        z,
        nosings,
        on_stairs,
    }
}

/// How far the front of a track has pushed into a riser it cannot mount (metres, 0 when free), and
/// the first such riser's nosing index.
///
/// The outline (track line and arm line, from the current body pose) is checked at each riser it
/// spans: if it meets the riser more than `climb_height` below the nosing, the track is pressing
/// against the riser face, not riding over its edge. The depth is how far beyond the riser the low
/// part of the outline reaches.
#[allow(clippy::too_many_arguments)]
pub fn riser_contact(
    stairs: &Staircase,
    g: &BarGeometry,
    x_o: f64,
    z_o: f64,
    slope: f64,
    theta: f64,
    arm_angle: f64,
    climb_height: f64,
) -> (f64, Option<usize>) {
    let fore = theta.cos().abs().max(0.05);
    let (s, c) = slope.sin_cos();
    let t = s / c;
    let xp = x_o + g.front * fore * c;
    let zp = z_o + (xp - x_o) * t;
    let gamma = slope + arm_angle;
    let (gs, gc) = gamma.sin_cos();
    let (xt, tg) = if gc > 0.05 {
        (xp + g.arm_length * fore * gc, gs / gc)
    } else {
        (xp, 0.0)
    };
    let height = |x: f64| {
        if x <= xp {
            z_o + (x - x_o) * t
        } else {
            zp + (x - xp) * tg
        }
    };
    let mut depth: f64 = 0.0;
    let mut first = None;
    for i in stairs.nosings_between(x_o, xt) {
        let (rx, nz) = stairs.nosings[i];
        let limit = nz - climb_height;
        if height(rx) >= limit {
            continue;
        }
        // The low part runs from the riser to where the outline rises above the limit (or its end).
        let mut reach = xt;
        if rx <= xp && t > 1e-9 {
            let cross = x_o + (limit - z_o) / t;
            if cross < xp {
                reach = cross;
            } else if tg > 1e-9 {
                reach = (xp + (limit - zp) / tg).min(xt);
            }
        } else if rx > xp && tg > 1e-9 {
            reach = (xp + (limit - zp) / tg).min(xt);
        }
        depth = depth.max(reach - rx);
        first = first.or(Some(i));
    }
    (depth.max(0.0), first)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::StaircaseParams;

    fn stairs() -> Staircase {
        Staircase::new(&StaircaseParams {
            rise_m: 0.15,
            run_m: 0.30,
            width_m: 1.5,
            steps: 13,
            landing_depth_m: 1.5,
            approach_length_m: 4.0,
            wall_height_m: 2.5,
        })
    }

    const BAR: BarGeometry = BarGeometry {
        rear: -0.275,
        front: 0.275,
        arm_length: 0.35,
        cg_ahead: 0.1,
        cg_height: 0.085,
    };

    #[test]
    fn flat_on_the_floor_and_on_the_landing() {
        let s = stairs();
        let p = rest_pose(&s, &BAR, -1.5, 0.0, 0.6, None);
        assert!(p.slope.abs() < 1e-4 && p.z.abs() < 1e-6, "{p:?}");
        assert_eq!(p.on_stairs, 0.0);
        let p = rest_pose(&s, &BAR, s.last_nosing_x() + 0.8, 0.0, 0.0, None);
        assert!(
            p.slope.abs() < 1e-4 && (p.z - s.landing_z()).abs() < 1e-6,
            "{p:?}"
        );
    }

    #[test]
    fn on_the_flight_along_the_nosings() {
        let s = stairs();
        let p = rest_pose(&s, &BAR, 1.65, 0.0, 0.0, None);
        assert!((p.slope - s.inclination()).abs() < 1e-4, "{p:?}");
        let pitch_line = 0.15 + 1.65 * 0.5;
        assert!((p.z - pitch_line).abs() < 1e-4, "{p:?}");
        assert!(p.nosings >= 2.0 && p.on_stairs == 1.0, "{p:?}");
    }

    #[test]
    fn raised_arms_lift_the_front_onto_the_first_step() {
        let s = stairs();
        let before = rest_pose(&s, &BAR, -0.5, 0.0, 35f64.to_radians(), None);
        let mounting = rest_pose(&s, &BAR, -0.35, 0.0, 35f64.to_radians(), None);
        assert!(before.slope.abs() < 1e-4);
        assert!(mounting.slope > 0.1, "{mounting:?}");
    }

    #[test]
    fn tips_over_the_last_nosing_when_the_cg_passes_it() {
        let s = stairs();
        let x_last = s.last_nosing_x();
        let behind = rest_pose(&s, &BAR, x_last - 0.2, 0.0, 0.0, None);
        let ahead = rest_pose(&s, &BAR, x_last + 0.05, 0.0, 0.0, None);
        assert!(behind.slope > 0.3, "{behind:?}");
        assert!(ahead.slope < 0.1, "{ahead:?}");
    }

    #[test]
    fn flat_arms_are_blocked_by_the_first_riser() {
        let s = stairs();
        let front = BAR.front + BAR.arm_length;
        let x_o = 0.02 - front;
        let (d, first) = riser_contact(&s, &BAR, x_o, 0.0, 0.0, 0.0, 0.0, 0.05);
        assert!((d - 0.02).abs() < 1e-9 && first == Some(0), "{d}");
        let blocked = rest_pose(&s, &BAR, x_o, 0.0, 0.0, first);
        assert!(
            blocked.slope.abs() < 1e-4,
            "in front of the riser, not on it: {blocked:?}"
        );
        let raised = riser_contact(&s, &BAR, x_o, 0.0, 0.0, 0.0, 35f64.to_radians(), 0.05);
        assert_eq!(raised, (0.0, None));
    }
}
