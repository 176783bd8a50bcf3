//! Scanline fill of convex polygons into an 8-bit image (pixel centres at integer + 0.5).

/// Fill the convex polygon `pts` (pixel coordinates, any winding) with `level`.
pub fn fill_convex(pixels: &mut [u8], width: usize, height: usize, pts: &[(f64, f64)], level: u8) {
    if pts.len() < 3 {
        return;
    }
    let (mut vmin, mut vmax) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in pts {
        vmin = vmin.min(p.1);
        vmax = vmax.max(p.1);
    }
    let first = ((vmin - 0.5).ceil().max(0.0)) as usize;
    let last = (vmax - 0.5).floor().min(height as f64 - 1.0);
    if last < 0.0 {
        return;
    }
    let last = last as usize;
    for row in first..=last.min(height - 1) {
        let yc = row as f64 + 0.5;
        let (mut xl, mut xr) = (f64::INFINITY, f64::NEG_INFINITY);
        let n = pts.len();
        for k in 0..n {
            let (a, b) = (pts[k], pts[(k + 1) % n]);
            if (a.1 <= yc && b.1 > yc) || (b.1 <= yc && a.1 > yc) {
                let x = a.0 + (yc - a.1) * (b.0 - a.0) / (b.1 - a.1);
                xl = xl.min(x);
                xr = xr.max(x);
            }
        }
        if xl > xr {
            continue;
        }
        let c0 = (xl - 0.5).ceil().max(0.0);
        let c1 = (xr - 0.5).floor().min(width as f64 - 1.0);
        if c1 < c0 {
            continue;
        }
        let start = row * width;
        pixels[start + c0 as usize..=start + c1 as usize].fill(level);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fills_exactly_the_covered_pixel_centres() {
        let mut px = vec![0u8; 10 * 10];
        fill_convex(
            &mut px,
            10,
            10,
            &[(2.0, 2.0), (6.0, 2.0), (6.0, 5.0), (2.0, 5.0)],
            9,
        );
        let count = px.iter().filter(|&&p| p == 9).count();
        assert_eq!(count, 4 * 3);
        assert_eq!(px[2 * 10 + 2], 9);
        assert_eq!(px[5 * 10 + 2], 0);
        fill_convex(&mut px, 10, 10, &[(-50.0, -50.0), (50.0, -50.0), (0.0, 500.0)], 1);
        assert!(px.contains(&1));
    }
}
