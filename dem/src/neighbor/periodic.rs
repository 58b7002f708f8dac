//! A periodic boundary along one axis (for roll slices).

use glam::DVec3;

/// Periodicity along one coordinate axis: positions live in [lo, hi) and distances use the
/// minimum image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Periodic {
    /// Axis index: 0 = x, 1 = y, 2 = z.
    pub axis: usize,
    /// Lower bound, m.
    pub lo_m: f64,
    /// Upper bound, m.
    pub hi_m: f64,
}

impl Periodic {
    /// Period length, m.
    #[inline]
    pub fn length_m(&self) -> f64 {
        self.hi_m - self.lo_m
    }

    /// `p` moved by whole periods into [lo, hi).
    #[inline]
    pub fn wrap(&self, mut p: DVec3) -> DVec3 {
        let l = self.length_m();
        let c = p[self.axis];
        if c < self.lo_m || c >= self.hi_m {
            let mut w = c - ((c - self.lo_m) / l).floor() * l;
            if w >= self.hi_m {
                w -= l;
            }
            p[self.axis] = w;
        }
        p
    }

    /// The minimum image of the separation `d`.
    #[inline(always)]
    pub fn minimum_image(&self, mut d: DVec3) -> DVec3 {
        let l = self.length_m();
        let c = d[self.axis];
        d[self.axis] = c - l * (c / l).round();
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_and_takes_minimum_image() {
        let p = Periodic {
            axis: 1,
            lo_m: -0.5,
            hi_m: 0.5,
        };
        assert!((p.wrap(DVec3::new(0.0, 0.7, 0.0)).y - (-0.3)).abs() < 1e-15);
        assert!((p.wrap(DVec3::new(0.0, -1.7, 0.0)).y - 0.3).abs() < 1e-15);
        assert!((p.minimum_image(DVec3::new(0.0, 0.9, 0.0)).y + 0.1).abs() < 1e-15);
    }
}
