//! Angle helpers shared by the laser and vision algorithms.
//!
//! Both algorithms reduce wall or edge directions modulo a quarter turn (paper section 4: walls are
//! parallel or perpendicular to the flight), so averaging must be circular with period pi/2: a plain
//! mean of +44 deg and -44 deg would give 0 deg instead of the correct +-45 deg.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// Wrap `a` into [-pi/4, pi/4): the heading a wall direction implies when walls may be parallel or
/// perpendicular to the flight (the paper's `mod(theta_wall, pi/2)`, centred on 0).
pub fn wrap_quarter(a: f64) -> f64 {
    (a + FRAC_PI_4).rem_euclid(FRAC_PI_2) - FRAC_PI_4
}

/// Wrap `a` into [-pi/2, pi/2): the direction of an undirected line.
pub fn wrap_half(a: f64) -> f64 {
    (a + FRAC_PI_2).rem_euclid(PI) - FRAC_PI_2
}

/// Wrap `a` into [-pi, pi).
pub fn wrap_full(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// Weighted circular mean of angles defined modulo pi/2, in [-pi/4, pi/4).
///
/// Each angle is mapped to the unit circle at four times its value, so that angles a quarter turn
/// apart coincide; the weighted vector sum's direction divided by four is the mean. Returns `None`
/// when the weights are not positive or the vectors cancel (no meaningful mean).
pub fn quarter_circular_mean(items: impl IntoIterator<Item = (f64, f64)>) -> Option<f64> {
    let (mut s, mut c, mut w_sum) = (0.0, 0.0, 0.0);
    for (angle, w) in items {
        if !(w.is_finite() && w > 0.0 && angle.is_finite()) {
            continue;
        }
        s += w * (4.0 * angle).sin();
        c += w * (4.0 * angle).cos();
        w_sum += w;
    }
    if w_sum <= 0.0 || (s * s + c * c).sqrt() < 1e-9 * w_sum {
        return None;
    }
    Some(wrap_quarter(s.atan2(c) / 4.0))
}

/// Signed difference `a - b` of two angles defined modulo pi/2, in [-pi/4, pi/4).
pub fn quarter_diff(a: f64, b: f64) -> f64 {
    wrap_quarter(a - b)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEG: f64 = PI / 180.0;

    #[test]
    fn wrap_quarter_folds_perpendicular_walls_onto_parallel_ones() {
        assert!((wrap_quarter(3.0 * DEG) - 3.0 * DEG).abs() < 1e-12);
        assert!((wrap_quarter(93.0 * DEG) - 3.0 * DEG).abs() < 1e-12);
        assert!((wrap_quarter(-87.0 * DEG) - 3.0 * DEG).abs() < 1e-12);
        assert!((wrap_quarter(46.0 * DEG) + 44.0 * DEG).abs() < 1e-12);
        let w = wrap_quarter(45.0 * DEG);
        assert!((-FRAC_PI_4..FRAC_PI_4).contains(&w));
    }

    #[test]
    fn circular_mean_near_the_wrap_is_not_zero() {
        let m = quarter_circular_mean([(44.0 * DEG, 1.0), (-44.0 * DEG, 1.0)]).unwrap();
        assert!((m.abs() - 45.0 * DEG).abs() < 1e-9, "{}", m / DEG);
        let m = quarter_circular_mean([(2.0 * DEG, 3.0), (-DEG, 1.0)]).unwrap();
        assert!((m - 1.25 * DEG).abs() < 0.01 * DEG, "{}", m / DEG);
    }

    #[test]
    fn circular_mean_of_nothing_is_none() {
        assert!(quarter_circular_mean(std::iter::empty()).is_none());
        assert!(quarter_circular_mean([(0.1, 0.0), (f64::NAN, 1.0)]).is_none());
    }

    #[test]
    fn wrap_half_and_full() {
        assert!((wrap_half(100.0 * DEG) + 80.0 * DEG).abs() < 1e-12);
        assert!((wrap_full(190.0 * DEG) + 170.0 * DEG).abs() < 1e-12);
        assert!((quarter_diff(44.0 * DEG, -44.0 * DEG) + 2.0 * DEG).abs() < 1e-12);
    }
}
