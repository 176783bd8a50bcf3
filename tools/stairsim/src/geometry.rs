//! The staircase in frame S (x up the flight, y left, z up; origin on the centre line at the foot of
//! the first riser): the surface profile (floor, treads, landing), the nosings, the walls.
//!
//! Riser `i` (1-based) stands at `x = (i-1) run` from height `(i-1) rise` to `i rise`; its nosing, the
//! edge the tracks ride on, is at `((i-1) run, i rise)`. The tread of riser `i` runs to the next riser;
//! the top of the last riser is the landing, which ends at the top wall. The approach floor (z = 0)
//! lies in front of the first riser between the same side walls.

use crate::scenario::StaircaseParams;

/// Derived geometry of one staircase; cheap to query, used by physics and every sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct Staircase {
    pub rise: f64,
    pub run: f64,
    pub width: f64,
    pub steps: usize,
    /// x of the wall at the far end of the landing.
    pub top_wall_x: f64,
    /// x where the approach floor (and the side walls) begin.
    pub floor_start_x: f64,
    pub wall_height: f64,
    /// Nosing positions (x, z), first to last.
    pub nosings: Vec<(f64, f64)>,
}

impl Staircase {
    pub fn new(p: &StaircaseParams) -> Self {
        let steps = p.steps as usize;
        let nosings = (1..=steps)
            .map(|i| ((i - 1) as f64 * p.run_m, i as f64 * p.rise_m))
            .collect();
        let last_x = (steps - 1) as f64 * p.run_m;
        Self {
            rise: p.rise_m,
            run: p.run_m,
            width: p.width_m,
            steps,
            top_wall_x: last_x + p.landing_depth_m,
            floor_start_x: -p.approach_length_m,
            wall_height: p.wall_height_m,
            nosings,
        }
    }

    /// Inclination of the flight (the line through the nosings), rad.
    pub fn inclination(&self) -> f64 {
        (self.rise / self.run).atan()
    }

    /// x of the last nosing (the edge of the landing).
    pub fn last_nosing_x(&self) -> f64 {
        self.nosings[self.steps - 1].0
    }

    /// Height of the landing.
    pub fn landing_z(&self) -> f64 {
        self.steps as f64 * self.rise
    }

    /// Length of the staircase for V_eff: the straight line from the foot of the first riser to the
    /// last nosing. A property of the building alone, so every algorithm is scored against the same
    /// number.
    pub fn flight_length(&self) -> f64 {
        self.last_nosing_x().hypot(self.landing_z())
    }

    /// Half the clear width: the walls are at y = +-half_width.
    pub fn half_width(&self) -> f64 {
        self.width / 2.0
    }

    /// Height of the walking surface (floor, tread or landing) at `x`.
    pub fn surface_z(&self, x: f64) -> f64 {
        if x < 0.0 {
            return 0.0;
        }
        let i = (x / self.run).floor() as usize + 1;
        i.min(self.steps) as f64 * self.rise
    }

    /// Index range of nosings whose x lies in `[x0, x1]`.
    pub fn nosings_between(&self, x0: f64, x1: f64) -> std::ops::Range<usize> {
        if x1 < 0.0 || x0 > self.last_nosing_x() {
            return 0..0;
        }
        let lo = (x0 / self.run).ceil().max(0.0) as usize;
        let hi = ((x1 / self.run).floor() as isize + 1).clamp(0, self.steps as isize) as usize;
        lo.min(hi)..hi
    }

    /// Perpendicular distances from a point at lateral position `y` to the left and right walls.
    pub fn wall_distances(&self, y: f64) -> (f64, f64) {
        (self.half_width() - y, self.half_width() + y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn surface_steps_up_at_each_riser() {
        let s = stairs();
        assert_eq!(s.surface_z(-0.01), 0.0);
        assert!((s.surface_z(0.01) - 0.15).abs() < 1e-12);
        assert!((s.surface_z(0.31) - 0.30).abs() < 1e-12);
        assert!((s.surface_z(50.0) - s.landing_z()).abs() < 1e-12);
        assert!((s.inclination().to_degrees() - 26.565).abs() < 1e-3);
    }

    #[test]
    fn nosing_ranges() {
        let s = stairs();
        assert_eq!(s.nosings_between(-1.0, -0.1), 0..0);
        assert_eq!(s.nosings_between(-0.1, 0.35), 0..2);
        assert!(s.nosings_between(0.31, 0.59).is_empty());
        assert_eq!(s.nosings_between(3.5, 9.0), 12..13);
        assert!((s.flight_length() - (3.6f64).hypot(1.95)).abs() < 1e-12);
    }
}
