//! Flat annulus normal to the local y axis (a roll's cheek plate), two-sided, zero thickness.
//!
//! Everything is computed in the meridian half-plane (ρ = √(x² + z²), y), where the annulus is
//! the segment ρ ∈ [inner, outer] at y = y_m; the result is rotated back to the particle's
//! azimuth. This makes the distance bound invariant under rotation about y.

use glam::{DVec2, DVec3};

use super::{Touches, WallTouch};

/// A flat annulus in the plane y = `y_m` (local frame) between two radii about the y axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Flange {
    y_m: f64,
    inner_radius_m: f64,
    outer_radius_m: f64,
}

impl Flange {
    /// An annulus at axial position `y_m` (m) from `inner_radius_m` to `outer_radius_m` (m);
    /// an inner radius of 0 gives a full disc. Needs 0 ≤ inner < outer, all finite.
    pub fn new(y_m: f64, inner_radius_m: f64, outer_radius_m: f64) -> Result<Self, String> {
        if !y_m.is_finite() {
            return Err(format!("flange position y = {y_m} m is not finite"));
        }
        if !(inner_radius_m.is_finite() && inner_radius_m >= 0.0) {
            return Err(format!(
                "flange inner radius {inner_radius_m} m must be finite and ≥ 0"
            ));
        }
        if !(outer_radius_m.is_finite() && outer_radius_m > inner_radius_m) {
            return Err(format!(
                "flange outer radius {outer_radius_m} m must be finite and above the inner \
                 radius {inner_radius_m} m"
            ));
        }
        Ok(Self {
            y_m,
            inner_radius_m,
            outer_radius_m,
        })
    }

    /// Axial position of the annulus' plane, local frame, m.
    pub fn y_m(&self) -> f64 {
        self.y_m
    }

    /// Inner radius, m (0 for a full disc).
    pub fn inner_radius_m(&self) -> f64 {
        self.inner_radius_m
    }

    /// Outer radius, m.
    pub fn outer_radius_m(&self) -> f64 {
        self.outer_radius_m
    }

    /// Closest point in the meridian half-plane (ρ, y) of the point at radius `rho_m` and
    /// axial position `y_m`, and the offset from it to the point.
    fn closest_2d(&self, rho_m: f64, y_m: f64) -> (DVec2, DVec2) {
        let closest = DVec2::new(
            rho_m.clamp(self.inner_radius_m, self.outer_radius_m),
            self.y_m,
        );
        (closest, DVec2::new(rho_m, y_m) - closest)
    }

    /// Appends the touch (element 0) of a sphere of `radius_m` centred at `centre` (local
    /// frame), if it overlaps the annulus.
    pub fn touches(&self, centre: DVec3, radius_m: f64, out: &mut Touches) {
        let dy_m = centre.y - self.y_m;
        if dy_m.abs() >= radius_m {
            return;
        }
        let rho_m = centre.x.hypot(centre.z);
        let (closest, delta) = self.closest_2d(rho_m, centre.y);
        let distance_m = delta.length();
        if distance_m >= radius_m {
            return;
        }
        // Unit radial direction of the particle; on the axis any azimuth serves (the rim is
        // then equally near everywhere).
        let radial = if rho_m > 1e-12 * self.outer_radius_m {
            DVec3::new(centre.x / rho_m, 0.0, centre.z / rho_m)
        } else {
            DVec3::X
        };
        let face_normal = if dy_m < 0.0 { -DVec3::Y } else { DVec3::Y };
        // Over the face (or on the rim) the normal is exactly axial.
        let normal = if closest.x == rho_m || distance_m <= 1e-12 * self.outer_radius_m {
            face_normal
        } else {
            radial * (delta.x / distance_m) + DVec3::Y * (delta.y / distance_m)
        };
        out.push(WallTouch {
            element: 0,
            point: radial * closest.x + DVec3::Y * closest.y,
            normal,
            overlap_m: radius_m - distance_m,
        });
    }

    /// Distance from `point` (local frame) to the annulus, m (exact, depends only on the radius
    /// and y of the point, hence invariant under rotation about y).
    pub fn distance_bound(&self, point: DVec3) -> f64 {
        self.closest_2d(point.x.hypot(point.z), point.y).1.length()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use crate::wall::test_support::{close, close3};

    fn flange() -> Flange {
        Flange::new(0.5, 0.2, 0.6).unwrap()
    }

    fn one_touch(f: &Flange, centre: DVec3, radius_m: f64) -> WallTouch {
        let mut out = Touches::new();
        f.touches(centre, radius_m, &mut out);
        assert_eq!(out.len(), 1, "centre {centre}");
        out.as_slice()[0]
    }

    #[test]
    fn face_touch_both_sides() {
        let f = flange();
        let t = one_touch(&f, DVec3::new(0.3, 0.52, -0.1), 0.05);
        assert_eq!(t.element, 0);
        close3(t.point, DVec3::new(0.3, 0.5, -0.1), 1e-15);
        close3(t.normal, DVec3::Y, 1e-15);
        close(t.overlap_m, 0.03, 1e-15);

        let t = one_touch(&f, DVec3::new(-0.2, 0.47, 0.25), 0.05);
        close3(t.point, DVec3::new(-0.2, 0.5, 0.25), 1e-15);
        close3(t.normal, -DVec3::Y, 1e-15);
        close(t.overlap_m, 0.02, 1e-15);
    }

    #[test]
    fn outer_rim_touch() {
        let f = flange();
        // Radius 0.63 at azimuth (0.6, 0.8) in x–z, 0.04 above: offset (0.03, 0.04), length 0.05.
        let t = one_touch(&f, DVec3::new(0.63 * 0.6, 0.54, 0.63 * 0.8), 0.06);
        close3(t.point, DVec3::new(0.36, 0.5, 0.48), 1e-15);
        close3(t.normal, DVec3::new(0.6 * 0.6, 0.8, 0.6 * 0.8), 1e-14);
        close(t.overlap_m, 0.01, 1e-14);
    }

    #[test]
    fn inner_rim_touch() {
        let f = flange();
        // Radius 0.17 along −z, 0.04 below: offset (−0.03, −0.04) from the inner rim.
        let t = one_touch(&f, DVec3::new(0.0, 0.46, -0.17), 0.06);
        close3(t.point, DVec3::new(0.0, 0.5, -0.2), 1e-15);
        close3(t.normal, DVec3::new(0.0, -0.8, 0.6), 1e-14);
        close(t.overlap_m, 0.01, 1e-14);
    }

    #[test]
    fn axis_of_annulus() {
        let f = flange();
        // On the axis the whole inner rim is equally near: one touch, at distance √(0.2²+0.1²).
        let t = one_touch(&f, DVec3::new(0.0, 0.6, 0.0), 0.25);
        close(t.overlap_m, 0.25 - 0.05_f64.sqrt(), 1e-15);
        close(t.point.x.hypot(t.point.z), 0.2, 1e-15);
        close(t.normal.length(), 1.0, 1e-15);
        // A full disc: the axis point is on the face.
        let disc = Flange::new(0.0, 0.0, 1.0).unwrap();
        let t = one_touch(&disc, DVec3::new(0.0, -0.1, 0.0), 0.2);
        close3(t.point, DVec3::ZERO, 1e-15);
        close3(t.normal, -DVec3::Y, 1e-15);
    }

    #[test]
    fn no_touch_beyond() {
        let f = flange();
        let mut out = Touches::new();
        f.touches(DVec3::new(0.3, 0.5501, 0.0), 0.05, &mut out);
        f.touches(DVec3::new(0.0, 0.5, 0.6501), 0.05, &mut out);
        f.touches(DVec3::new(0.1499, 0.5, 0.0), 0.05, &mut out);
        f.touches(DVec3::new(0.63 * 0.6, 0.54, 0.63 * 0.8), 0.0499, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn bound_exact_and_rotation_invariant() {
        let f = flange();
        let mut rng = SplitMix64::new(3);
        for _ in 0..20_000 {
            let p = DVec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(0.0, 1.0),
                rng.uniform(-1.0, 1.0),
            );
            let bound = f.distance_bound(p);
            // The touch of a large sphere reports the same (exact) distance.
            let t = one_touch(&f, p, 10.0);
            close(10.0 - t.overlap_m, bound, 1e-13);
            let angle = rng.uniform(0.0, std::f64::consts::TAU);
            let rotated = glam::DQuat::from_rotation_y(angle) * p;
            close(f.distance_bound(rotated), bound, 1e-13);
        }
        // Against sampled annulus points.
        for _ in 0..100 {
            let p = DVec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(0.0, 1.0),
                rng.uniform(-1.0, 1.0),
            );
            let bound = f.distance_bound(p);
            for _ in 0..1000 {
                let r = rng.uniform(0.2, 0.6);
                let a = rng.uniform(0.0, std::f64::consts::TAU);
                let q = DVec3::new(r * a.cos(), 0.5, r * a.sin());
                assert!(bound <= p.distance(q) + 1e-15);
            }
        }
    }

    #[test]
    fn rejects_bad_input() {
        assert!(Flange::new(0.0, -0.1, 1.0).is_err());
        assert!(Flange::new(0.0, 1.0, 1.0).is_err());
        assert!(Flange::new(f64::NAN, 0.0, 1.0).is_err());
        assert!(Flange::new(0.0, 0.0, f64::INFINITY).is_err());
    }
}
