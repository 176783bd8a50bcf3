//! The plane the stair edges lie in, as the rocking body sees it, and what the frame says of it.
//!
//! The paper takes the body plane parallel to the nosings' plane. A tracked robot rocks on the
//! nosings, though: rolled by phi relative to them, the edges leave the body plane, tilt in the
//! image and read as heading, and not equally: an edge d ahead of a camera h above the nosings
//! moves by about `(d / h) phi` (measured on the simulator's frames: 1 deg of roll, 2.2 deg RMS of
//! heading error). That difference between near and far edges is what makes the roll observable
//! in the frame itself: each edge's body-plane heading is `h_i = theta - g_i phi`, with the gain
//! `g_i = dh_i/dphi` known from the edge's place in the image, and a weighted line fit over the
//! edges gives both theta and phi ([`fit_heading_and_roll`]).
//!
//! Why not the estimator's attitude instead: gravity says the edges are level, but on a 33 deg
//! flight most nosings in view are near the camera's own height, where "level" and "in this image
//! line's plane through the camera" are almost the same constraint; a 0.3 deg tilt error (the
//! inclinometer's mounting tolerance) then gave 1.9 deg of heading error. The fit needs no input
//! but the frame.
//!
//! A pitch of the body relative to the nosings (the lift of the front over a nosing) rotates about
//! the edges' own direction and leaves the heading alone to first order; it is not fitted.

use nalgebra::Vector3;

use super::StairEdge;

/// The nosings' plane in the body frame: the body rolled by `roll_rad` (left side up) relative to
/// it, no pitch relative to it. Roll 0 is the paper's assumption.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NosingPlane {
    pub roll_rad: f64,
}

impl NosingPlane {
    /// The plane's normal in the body frame (x forward, y left, z up): `Rx(-roll) z`.
    pub fn normal(&self) -> Vector3<f64> {
        let (s, c) = self.roll_rad.sin_cos();
        Vector3::new(0.0, s, c)
    }

    /// The stair edges' unit direction (pointing left) in this plane for a heading: the body-plane
    /// heading model `atan2(m_x, m_y) = heading` of the estimator.
    pub fn edge_direction(&self, heading_rad: f64) -> Vector3<f64> {
        let n = self.normal();
        let (s, c) = heading_rad.sin_cos();
        Vector3::new(s, c, -(n.x * s + n.y * c) / n.z).normalize()
    }
}

/// The line fit's settings (`[vision]` in perception.toml).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollFit {
    /// The gains of the edges used must spread by at least this (weighted standard deviation),
    /// else roll and heading cannot be told apart and the roll is taken as 0.
    pub min_gain_spread: f64,
    /// A fitted roll beyond this is not rocking: the fit is refused.
    pub max_roll_rad: f64,
}

/// Weighted least squares of `h_i = heading - g_i roll` over the edges marked used, weights
/// `weight(e)`: `(heading, roll)`, or `None` with fewer than 3 edges, gains that do not spread,
/// or a roll beyond the bound.
pub fn fit_heading_and_roll(
    edges: &[StairEdge],
    weight: impl Fn(&StairEdge) -> f64,
    fit: &RollFit,
) -> Option<(f64, f64)> {
    let (mut sw, mut sg, mut sgg, mut sh, mut sgh, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0);
    for e in edges.iter().filter(|e| e.used) {
        let w = weight(e);
        sw += w;
        sg += w * e.roll_gain;
        sgg += w * e.roll_gain * e.roll_gain;
        sh += w * e.heading_rad;
        sgh += w * e.roll_gain * e.heading_rad;
        n += 1;
    }
    if n < 3 || sw <= 0.0 {
        return None;
    }
    let (mean_g, mean_h) = (sg / sw, sh / sw);
    let var_g = sgg / sw - mean_g * mean_g;
    if var_g.is_nan() || var_g < fit.min_gain_spread * fit.min_gain_spread {
        return None;
    }
    let slope = (sgh / sw - mean_g * mean_h) / var_g;
    let roll = -slope;
    (roll.abs() <= fit.max_roll_rad).then_some((mean_h - slope * mean_g, roll))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edge(heading_deg: f64, gain: f64) -> StairEdge {
        StairEdge {
            start: [0.0; 2],
            end: [0.0; 2],
            slope: 0.0,
            v_at_centre: 0.0,
            heading_rad: heading_deg.to_radians(),
            sigma: 1.0,
            horizontal_length_px: 100.0,
            rms_px: 0.1,
            pixels: 100,
            roll_gain: gain,
            used: true,
        }
    }

    const FIT: RollFit = RollFit {
        min_gain_spread: 0.5,
        max_roll_rad: 0.1,
    };

    #[test]
    fn the_fit_separates_heading_and_roll() {
        // theta 2 deg, roll 1.5 deg: h_i = 2 - 1.5 g_i.
        let edges: Vec<StairEdge> = [1.4, 2.5, 3.6, 5.3, 8.6]
            .iter()
            .map(|&g| edge(2.0 - 1.5 * g, g))
            .collect();
        let (theta, roll) = fit_heading_and_roll(&edges, |_| 1.0, &FIT).unwrap();
        assert!((theta.to_degrees() - 2.0).abs() < 1e-9, "{}", theta.to_degrees());
        assert!((roll.to_degrees() - 1.5).abs() < 1e-9, "{}", roll.to_degrees());
    }

    #[test]
    fn the_fit_refuses_what_it_cannot_tell_apart() {
        let same_gain: Vec<StairEdge> = (0..5).map(|_| edge(1.0, 2.0)).collect();
        assert_eq!(fit_heading_and_roll(&same_gain, |_| 1.0, &FIT), None);
        let two = [edge(0.0, 1.0), edge(-3.0, 4.0)];
        assert_eq!(fit_heading_and_roll(&two, |_| 1.0, &FIT), None);
        // 20 deg of "roll" is not rocking.
        let steep: Vec<StairEdge> = [1.0, 3.0, 6.0].iter().map(|&g| edge(-20.0 * g, g)).collect();
        assert_eq!(fit_heading_and_roll(&steep, |_| 1.0, &FIT), None);
    }

    proptest::proptest! {
        /// Any heading and roll within the bound come back from noiseless edges with spread
        /// gains, whatever the weights; outliers marked unused change nothing.
        #[test]
        fn the_fit_recovers_any_heading_and_roll(
            theta in -0.7f64..0.7,
            roll in -0.09f64..0.09,
            gains in proptest::collection::vec(0.5f64..12.0, 3..20),
            weights in proptest::collection::vec(0.1f64..10.0, 20),
        ) {
            let spread = {
                let m = gains.iter().sum::<f64>() / gains.len() as f64;
                (gains.iter().map(|g| (g - m).powi(2)).sum::<f64>() / gains.len() as f64).sqrt()
            };
            proptest::prop_assume!(spread > 1.0);
            let mut edges: Vec<StairEdge> = gains
                .iter()
                .map(|&g| edge((theta - g * roll).to_degrees(), g))
                .collect();
            let mut outlier = edge(40.0, 3.0);
            outlier.used = false;
            edges.push(outlier);
            let weight = |e: &StairEdge| weights[(e.roll_gain * 7.0) as usize % weights.len()];
            // Weights as uneven as these can shrink the weighted spread to ~0.26 (19 equal near
            // gains heavy, one far gain light): the bound here stays below that.
            let fit = RollFit { min_gain_spread: 0.1, ..FIT };
            let (t, r) = fit_heading_and_roll(&edges, weight, &fit).unwrap();
            proptest::prop_assert!((t - theta).abs() < 1e-9 && (r - roll).abs() < 1e-9);
        }
    }

    #[test]
    fn edges_lie_in_the_plane_and_read_back_as_the_heading() {
        let plane = NosingPlane { roll_rad: 0.03 };
        for h in [-0.7f64, -0.1, 0.0, 0.2, 0.7] {
            let m = plane.edge_direction(h);
            assert!(m.dot(&plane.normal()).abs() < 1e-12);
            assert!((m.x.atan2(m.y) - h).abs() < 1e-12);
        }
        assert_eq!(NosingPlane::default().normal(), Vector3::z());
    }
}
