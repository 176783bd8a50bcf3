//! Contact of the robot's footprint (body plus arms) with the stairwell walls, and of a track's front
//! with a riser it cannot mount.
//!
//! Penalty model: a corner that has crossed a wall by `d` is pushed back with `k d + c d'` along the
//! wall's normal, and drags along the wall with Coulomb friction. Applied at the corner, the force
//! both slows the robot and yaws it (a front corner on the left wall turns the robot right), which is
//! what a drywall stairwell does to a robot that drifts into it.

use crate::geometry::Staircase;
use crate::scenario::WallParams;

/// A planar force on the body: components along body x and y (in the support plane), and the
/// moment about the body's vertical axis through O.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyForce {
    pub fx: f64,
    pub fy: f64,
    pub mz: f64,
}

impl BodyForce {
    pub fn add(&mut self, o: BodyForce) {
        self.fx += o.fx;
        self.fy += o.fy;
        self.mz += o.mz;
    }
}

/// The planar pose and velocity of the body needed for contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarState {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    /// Cosine of the support plane's inclination (foreshortens body x in S's x).
    pub cos_slope: f64,
    pub v: f64,
    pub v_lat: f64,
    pub omega: f64,
}

impl PlanarState {
    /// Horizontal S position of body point (xi, eta) in the support plane.
    pub fn point(&self, xi: f64, eta: f64) -> (f64, f64) {
        let (s, c) = self.theta.sin_cos();
        (
            self.x + (xi * c - eta * s) * self.cos_slope,
            self.y + xi * s + eta * c,
        )
    }

    /// Horizontal S velocity of body point (xi, eta).
    pub fn point_velocity(&self, xi: f64, eta: f64) -> (f64, f64) {
        let (vx, vy) = (self.v - self.omega * eta, self.v_lat + self.omega * xi);
        let (s, c) = self.theta.sin_cos();
        ((vx * c - vy * s) * self.cos_slope, vx * s + vy * c)
    }

    /// A horizontal S force (fx, fy) applied at body point (xi, eta), as a body force.
    pub fn force_at(&self, xi: f64, eta: f64, fx: f64, fy: f64) -> BodyForce {
        let (s, c) = self.theta.sin_cos();
        let bx = fx * c * self.cos_slope + fy * s;
        let by = -fx * s * self.cos_slope + fy * c;
        BodyForce {
            fx: bx,
            fy: by,
            mz: xi * by - eta * bx,
        }
    }
}

/// Which walls a footprint touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WallTouch {
    pub left: bool,
    pub right: bool,
    pub top: bool,
}

/// Penalty contact of the footprint corners with the left, right and top walls.
pub fn wall_forces(
    p: &WallParams,
    stairs: &Staircase,
    st: &PlanarState,
    corners: &[(f64, f64); 4],
) -> (BodyForce, WallTouch) {
    let half = stairs.half_width();
    let mut total = BodyForce::default();
    let mut touch = WallTouch::default();
    let smooth_sign = |v: f64| (v / 0.01).tanh();
    for &(xi, eta) in corners {
        let (px, py) = st.point(xi, eta);
        let (vx, vy) = st.point_velocity(xi, eta);
        // Side walls: normal along y.
        for (wall_y, dir) in [(half, 1.0), (-half, -1.0)] {
            let depth = (py - wall_y) * dir;
            if depth > 0.0 {
                let normal = (p.stiffness_n_m * depth + p.damping_n_s_m * vy * dir).max(0.0);
                let friction = -p.friction_coeff * normal * smooth_sign(vx);
                total.add(st.force_at(xi, eta, friction, -dir * normal));
                if dir > 0.0 {
                    touch.left = true;
                } else {
                    touch.right = true;
                }
            }
        }
        let depth = px - stairs.top_wall_x;
        if depth > 0.0 {
            let normal = (p.stiffness_n_m * depth + p.damping_n_s_m * vx).max(0.0);
            let friction = -p.friction_coeff * normal * smooth_sign(vy);
            total.add(st.force_at(xi, eta, -normal, friction));
            touch.top = true;
        }
    }
    (total, touch)
}

/// Counts separate contacts with one wall: a new contact is counted only after the robot has been
/// free of that wall for `release_s`, so one scrape is one contact however much it chatters.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactCounter {
    pub count: u32,
    touching: bool,
    free_since: Option<f64>,
    ever: bool,
}

impl ContactCounter {
    pub fn update(&mut self, t: f64, touching: bool, release_s: f64) {
        if touching {
            let released = match self.free_since {
                Some(since) => t - since >= release_s,
                None => !self.ever,
            };
            if !self.touching && released {
                self.count += 1;
            }
            self.free_since = None;
            self.ever = true;
        } else if self.touching {
            self.free_since = Some(t);
        }
        self.touching = touching;
    }

    pub fn touching(&self) -> bool {
        self.touching
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::StaircaseParams;

    fn setup() -> (WallParams, Staircase) {
        let w = WallParams {
            stiffness_n_m: 2e4,
            damping_n_s_m: 300.0,
            friction_coeff: 0.4,
            contact_release_s: 0.3,
        };
        let s = Staircase::new(&StaircaseParams {
            rise_m: 0.15,
            run_m: 0.3,
            width_m: 1.5,
            steps: 13,
            landing_depth_m: 1.5,
            approach_length_m: 4.0,
            wall_height_m: 2.5,
        });
        (w, s)
    }

    #[test]
    fn front_left_corner_on_the_left_wall_turns_the_robot_right_and_slows_it() {
        let (w, s) = setup();
        let st = PlanarState {
            x: 1.0,
            y: 0.5,
            theta: 0.2,
            cos_slope: 0.9,
            v: 0.5,
            v_lat: 0.0,
            omega: 0.0,
        };
        let corners = [(0.3, 0.25), (0.3, -0.25), (-0.3, 0.25), (-0.3, -0.25)];
        let (f, touch) = wall_forces(&w, &s, &st, &corners);
        assert!(touch.left && !touch.right && !touch.top);
        assert!(f.mz < 0.0, "clockwise: {f:?}");
        assert!(f.fx < 0.0, "friction and the normal both cost speed: {f:?}");
    }

    #[test]
    fn a_chattering_scrape_counts_once() {
        let mut c = ContactCounter::default();
        for (t, on) in [(0.0, true), (0.1, false), (0.15, true), (0.2, false), (1.0, true)] {
            c.update(t, on, 0.3);
        }
        assert_eq!(c.count, 2);
    }
}
