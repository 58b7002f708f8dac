//! Infinite two-sided plane.
//!
//! Like the primitive walls of LIGGGHTS, the plane repels a sphere from whichever side its centre
//! is on, so a plane has no inside and can be used as a thin baffle as well as a floor.

use glam::DVec3;

use super::{Touches, WallTouch};

/// An infinite, two-sided plane through `point` with unit `normal` (local frame).
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    point: DVec3,
    normal: DVec3,
}

impl Plane {
    /// A plane through `point` (m) perpendicular to `normal` (any non-zero length; normalised
    /// here). Fails on non-finite input or a zero normal.
    pub fn new(point: DVec3, normal: DVec3) -> Result<Self, String> {
        if !point.is_finite() {
            return Err(format!("plane point {point} is not finite"));
        }
        if !normal.is_finite() {
            return Err(format!("plane normal {normal} is not finite"));
        }
        let length = normal.length();
        // A normal this short has lost its direction to round-off.
        if length <= 1e-300 || !length.is_finite() {
            return Err(format!("plane normal {normal} has no usable length"));
        }
        Ok(Self {
            point,
            normal: normal / length,
        })
    }

    /// A point on the plane, local frame, m.
    pub fn point(&self) -> DVec3 {
        self.point
    }

    /// Unit normal of the plane (its sign only orients the plane; contacts use either side).
    pub fn normal(&self) -> DVec3 {
        self.normal
    }

    /// Signed distance from `point` to the plane along `normal`, m.
    pub fn signed_distance_m(&self, point: DVec3) -> f64 {
        (point - self.point).dot(self.normal)
    }

    /// Appends the touch (element 0) of a sphere of `radius_m` centred at `centre` (local frame),
    /// if it overlaps the plane.
    pub fn touches(&self, centre: DVec3, radius_m: f64, out: &mut Touches) {
        let signed_m = self.signed_distance_m(centre);
        let distance_m = signed_m.abs();
        if distance_m >= radius_m {
            return;
        }
        // Two-sided: push towards the side the centre is on; a centre exactly on the plane
        // takes the +normal side so the result is still a unit vector.
        let normal = if signed_m < 0.0 {
            -self.normal
        } else {
            self.normal
        };
        out.push(WallTouch {
            element: 0,
            point: centre - signed_m * self.normal,
            normal,
            overlap_m: radius_m - distance_m,
        });
    }

    /// Distance from `point` (local frame) to the plane, m (exact).
    pub fn distance_bound(&self, point: DVec3) -> f64 {
        self.signed_distance_m(point).abs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wall::test_support::{close, close3};

    fn floor() -> Plane {
        // A tilted plane through (1, 2, 3) so the test exercises the general case.
        Plane::new(DVec3::new(1.0, 2.0, 3.0), DVec3::new(0.0, 3.0, 4.0)).unwrap()
    }

    #[test]
    fn normal_is_normalised() {
        close3(floor().normal(), DVec3::new(0.0, 0.6, 0.8), 1e-15);
    }

    #[test]
    fn touch_on_positive_side() {
        let plane = floor();
        let n = DVec3::new(0.0, 0.6, 0.8);
        let foot = DVec3::new(1.5, 2.0 + 0.8, 3.0 - 0.6); // on the plane
        let centre = foot + 0.3 * n;
        let mut out = Touches::new();
        plane.touches(centre, 0.5, &mut out);
        assert_eq!(out.len(), 1);
        let t = out.as_slice()[0];
        assert_eq!(t.element, 0);
        close3(t.point, foot, 1e-14);
        close3(t.normal, n, 1e-15);
        close(t.overlap_m, 0.2, 1e-14);
    }

    #[test]
    fn touch_on_negative_side() {
        let plane = floor();
        let n = DVec3::new(0.0, 0.6, 0.8);
        let foot = DVec3::new(-2.0, 2.0, 3.0);
        let centre = foot - 0.1 * n;
        let mut out = Touches::new();
        plane.touches(centre, 0.25, &mut out);
        assert_eq!(out.len(), 1);
        let t = out.as_slice()[0];
        close3(t.point, foot, 1e-14);
        close3(t.normal, -n, 1e-15);
        close(t.overlap_m, 0.15, 1e-14);
    }

    #[test]
    fn centre_on_plane_gets_full_overlap() {
        let plane = floor();
        let mut out = Touches::new();
        plane.touches(DVec3::new(1.0, 2.0, 3.0), 0.01, &mut out);
        let t = out.as_slice()[0];
        close3(t.normal, DVec3::new(0.0, 0.6, 0.8), 1e-15);
        close(t.overlap_m, 0.01, 1e-15);
    }

    #[test]
    fn no_touch_beyond_radius() {
        let plane = floor();
        let n = DVec3::new(0.0, 0.6, 0.8);
        let mut out = Touches::new();
        plane.touches(DVec3::new(1.0, 2.0, 3.0) + 0.5001 * n, 0.5, &mut out);
        plane.touches(DVec3::new(1.0, 2.0, 3.0) - 0.5001 * n, 0.5, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn bound_is_exact_distance() {
        let plane = floor();
        let n = DVec3::new(0.0, 0.6, 0.8);
        let p = DVec3::new(7.0, -1.0, 2.0);
        let d = (p - DVec3::new(1.0, 2.0, 3.0)).dot(n).abs();
        close(plane.distance_bound(p), d, 1e-14);
    }

    #[test]
    fn rejects_bad_input() {
        assert!(Plane::new(DVec3::ZERO, DVec3::ZERO).is_err());
        assert!(Plane::new(DVec3::ZERO, DVec3::new(f64::NAN, 0.0, 1.0)).is_err());
        assert!(Plane::new(DVec3::splat(f64::INFINITY), DVec3::Y).is_err());
    }
}
