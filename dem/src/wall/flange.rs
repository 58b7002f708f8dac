//! Flat annulus normal to the local y axis (a roll's flange or cheek plate), two-sided, zero
//! thickness, with optional studs on one face.
//!
//! The annulus is computed in the meridian half-plane (ρ = √(x² + z²), y), where it is the
//! segment ρ ∈ [inner, outer] at y = y_m; the result is rotated back to the particle's azimuth.
//!
//! Studs (see [`FlangeStuds`]) are solid cylinders with their axis along y, standing on the face
//! plane and pointing towards +y or −y, laid in rings on a band of the face. Azimuths θ are
//! measured in the local x–z plane from +x towards +z, so stud `k` of a ring of radius ρ_j with
//! n_j studs stands at (ρ_j cos θ, y_m, ρ_j sin θ), θ = 2π k / n_j.
//!
//! Elements: 0 is the annulus, 1 + (the number of studs on rings 0..j) + k is stud `k` of ring
//! `j`. The distance bound depends only on a point's radius and y, with or without studs, so it
//! is invariant under rotation about y.

use std::f64::consts::{PI, TAU};

use glam::{DVec2, DVec3};

use super::stud::closest_on_stud;
use super::{Touches, WallTouch};

/// Relative size (of the flange's outer radius) below which an offset has no usable direction.
const DIRECTION_EPS: f64 = 1e-12;

/// Relative slack of the stud-spacing check, so that exactly touching studs are accepted.
const SPACING_SLACK: f64 = 1e-12;

/// The side of a flange its studs stand on, and the direction they point to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StudFacing {
    /// The studs stand on the face towards +y and point to +y.
    PlusY,
    /// The studs stand on the face towards −y and point to −y.
    MinusY,
}

impl StudFacing {
    /// +1 for [`StudFacing::PlusY`], −1 for [`StudFacing::MinusY`].
    pub fn sign(self) -> f64 {
        match self {
            StudFacing::PlusY => 1.0,
            StudFacing::MinusY => -1.0,
        }
    }
}

/// Studs on one face of a flange, as specified; [`Flange::with_studs`] lays them out.
///
/// Rule: the pitch is s = √((π d²/4) / f), one stud footprint per square cell of side s; ring j
/// stands at ρ_j = `inner_radius_m` + s/2 + j · s for as long as ρ_j ≤ outer − d/2 (the
/// flange's outer radius), with n_j = round(2π ρ_j / s) studs, at least 1. The fraction f holds
/// on each ring's annulus of width s up to the rounding of n_j.
#[derive(Clone, Debug, PartialEq)]
pub struct FlangeStuds {
    /// Stud diameter d, m.
    pub diameter_m: f64,
    /// Stud height h above the face, m.
    pub height_m: f64,
    /// Fraction f of the studded band covered by stud footprints, in (0, π/4].
    pub covered_fraction: f64,
    /// Inner radius of the studded band, m; the band ends at the flange's outer radius.
    pub inner_radius_m: f64,
    /// The face the studs stand on.
    pub facing: StudFacing,
}

/// Studs laid out on a flange: the specification and what the contact search precomputes.
#[derive(Clone, Debug, PartialEq)]
struct StudRings {
    spec: FlangeStuds,
    /// Radial distance between rings (and the pitch around a ring before rounding), m.
    pitch_m: f64,
    /// Radius of ring j's stud axes, m.
    radii_m: Vec<f64>,
    /// Studs on ring j.
    counts: Vec<u32>,
    /// Number of studs on the rings before ring j.
    offsets: Vec<u32>,
    /// (x, z) of every stud's axis, ring after ring, m.
    centres_m: Vec<DVec2>,
}

impl StudRings {
    fn new(spec: FlangeStuds, flange_inner_m: f64, flange_outer_m: f64) -> Result<Self, String> {
        let d_m = spec.diameter_m;
        if !(d_m.is_finite() && d_m > 0.0) {
            return Err(format!(
                "flange stud diameter {d_m} m must be finite and > 0"
            ));
        }
        let h_m = spec.height_m;
        if !(h_m.is_finite() && h_m > 0.0) {
            return Err(format!("flange stud height {h_m} m must be finite and > 0"));
        }
        let f = spec.covered_fraction;
        // π/4 is the densest square lattice: touching studs.
        if !(f > 0.0 && f <= PI / 4.0) {
            return Err(format!(
                "flange stud covered fraction {f} must be in (0, π/4]"
            ));
        }
        let band_m = spec.inner_radius_m;
        if !(band_m.is_finite() && band_m >= flange_inner_m && band_m < flange_outer_m) {
            return Err(format!(
                "flange stud band inner radius {band_m} m must lie in the flange, \
                 [{flange_inner_m} m, {flange_outer_m} m)"
            ));
        }
        let pitch_m = (PI * d_m * d_m / 4.0 / f).sqrt();
        let last_m = flange_outer_m - 0.5 * d_m;
        let mut radii_m = Vec::new();
        while band_m + 0.5 * pitch_m + radii_m.len() as f64 * pitch_m <= last_m {
            radii_m.push(band_m + 0.5 * pitch_m + radii_m.len() as f64 * pitch_m);
        }
        if radii_m.is_empty() {
            return Err(format!(
                "the band {band_m} m..{flange_outer_m} m holds no ring of studs of {d_m} m at \
                 pitch {pitch_m} m (the first ring would stand at {} m)",
                band_m + 0.5 * pitch_m
            ));
        }
        // Adjacent rings are a pitch s ≥ d apart (f ≤ π/4), so only a ring's own neighbours
        // can overlap.
        let mut counts = Vec::with_capacity(radii_m.len());
        let mut offsets = Vec::with_capacity(radii_m.len());
        let mut centres_m = Vec::new();
        for (j, &rho_m) in radii_m.iter().enumerate() {
            let n = (TAU * rho_m / pitch_m).round().clamp(1.0, 1e9) as u32;
            if n >= 2 && 2.0 * rho_m * (PI / n as f64).sin() < d_m * (1.0 - SPACING_SLACK) {
                return Err(format!(
                    "{n} studs of {d_m} m on ring {j} (radius {rho_m} m) overlap: covered \
                     fraction {f} is too high there"
                ));
            }
            let total = centres_m.len() as u64 + n as u64;
            if total >= u32::MAX as u64 {
                return Err(format!(
                    "{total} flange studs do not fit the u32 element ids"
                ));
            }
            offsets.push(centres_m.len() as u32);
            counts.push(n);
            for k in 0..n {
                let (sin, cos) = (TAU * k as f64 / n as f64).sin_cos();
                centres_m.push(DVec2::new(rho_m * cos, rho_m * sin));
            }
        }
        Ok(Self {
            spec,
            pitch_m,
            radii_m,
            counts,
            offsets,
            centres_m,
        })
    }

    /// The touch of stud `k` of ring `ring` with a sphere whose centre is at `t_m` (m, ≥ 0)
    /// in front of the face at `face_y_m` (m), if any.
    #[allow(clippy::too_many_arguments)]
    fn stud_touch(
        &self,
        ring: usize,
        k: usize,
        centre: DVec3,
        t_m: f64,
        face_y_m: f64,
        radius_m: f64,
        eps_m: f64,
    ) -> Option<WallTouch> {
        let index = self.offsets[ring] as usize + k;
        let axis = self.centres_m[index];
        let lateral = DVec2::new(centre.x - axis.x, centre.z - axis.y);
        let c = closest_on_stud(
            t_m,
            lateral,
            0.0,
            self.spec.height_m,
            0.5 * self.spec.diameter_m,
            radius_m,
            eps_m,
        )?;
        let sign = self.spec.facing.sign();
        Some(WallTouch {
            element: 1 + index as u32,
            point: DVec3::new(
                axis.x + c.lateral_m.x,
                face_y_m + sign * c.t_m,
                axis.y + c.lateral_m.y,
            ),
            normal: DVec3::new(c.normal_lateral.x, sign * c.normal_t, c.normal_lateral.y),
            overlap_m: radius_m - c.signed_m,
        })
    }

    /// Appends the touches of a sphere with the studs, visiting only the rings and the studs
    /// (by azimuth) it can reach. A centre behind the face (on the far side from the studs)
    /// gets none: the annulus handles it.
    fn touches(
        &self,
        centre: DVec3,
        rho_m: f64,
        face_y_m: f64,
        radius_m: f64,
        eps_m: f64,
        out: &mut Touches,
    ) {
        let t_m = self.spec.facing.sign() * (centre.y - face_y_m);
        if t_m < 0.0 || t_m - radius_m >= self.spec.height_m {
            return;
        }
        // Rings: a stud's points lie within d/2 of its ring's radius, the sphere's within its
        // radius of the centre's.
        let stud_radius_m = 0.5 * self.spec.diameter_m;
        let reach_m = radius_m + stud_radius_m;
        let first_m = self.radii_m[0];
        let lo = ((rho_m - reach_m - first_m) / self.pitch_m).ceil().max(0.0);
        let hi = ((rho_m + reach_m - first_m) / self.pitch_m)
            .floor()
            .min((self.radii_m.len() - 1) as f64);
        if lo > hi {
            return;
        }
        // Around: the sphere's points lie within `sphere_reach` of its azimuth, a stud's within
        // asin(d / 2ρ_j) of its own; a sphere enclosing the axis reaches every azimuth.
        let theta_rad = centre.z.atan2(centre.x);
        let sphere_reach_rad = if rho_m > radius_m {
            (radius_m / rho_m).asin()
        } else {
            PI
        };
        for ring in lo as usize..=hi as usize {
            let ring_m = self.radii_m[ring];
            if (rho_m - ring_m).abs() >= reach_m {
                continue;
            }
            let half_angle_rad = (stud_radius_m / ring_m).min(1.0).asin();
            // Slightly widened so that round-off never drops a stud at the edge of reach.
            let reach_rad = (sphere_reach_rad + half_angle_rad) * (1.0 + 1e-9);
            let n = self.counts[ring] as i64;
            let step_rad = TAU / n as f64;
            let (k_first, count) = if reach_rad >= PI {
                (0, n)
            } else {
                let k_centre = theta_rad / step_rad;
                let k_lo = (k_centre - reach_rad / step_rad).ceil() as i64;
                let k_hi = (k_centre + reach_rad / step_rad).floor() as i64;
                (k_lo, (k_hi - k_lo + 1).min(n))
            };
            for i in 0..count {
                let k = (k_first + i).rem_euclid(n) as usize;
                if let Some(touch) =
                    self.stud_touch(ring, k, centre, t_m, face_y_m, radius_m, eps_m)
                {
                    out.push(touch);
                }
            }
        }
    }

    /// Distance from the meridian point (`rho_m`, `y_m`) to the meridian rectangle that holds
    /// every stud (the band's radii up to the flange's `outer_m`, the face at `face_y_m` to the
    /// stud tops), m: a lower bound of the distance to any stud.
    fn box_distance_m(&self, rho_m: f64, y_m: f64, face_y_m: f64, outer_m: f64) -> f64 {
        let tip_y_m = face_y_m + self.spec.facing.sign() * self.spec.height_m;
        let (y_lo, y_hi) = (face_y_m.min(tip_y_m), face_y_m.max(tip_y_m));
        let gap_rho = (self.spec.inner_radius_m - rho_m)
            .max(rho_m - outer_m)
            .max(0.0);
        let gap_y = (y_lo - y_m).max(y_m - y_hi).max(0.0);
        gap_rho.hypot(gap_y)
    }
}

/// A flat annulus in the plane y = `y_m` (local frame) between two radii about the y axis,
/// optionally with studs on one face.
#[derive(Clone, Debug, PartialEq)]
pub struct Flange {
    y_m: f64,
    inner_radius_m: f64,
    outer_radius_m: f64,
    studs: Option<StudRings>,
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
            studs: None,
        })
    }

    /// This flange with studs on one face, laid out by the rule of [`FlangeStuds`]. Fails on
    /// non-positive sizes, a fraction outside (0, π/4], a band not inside the flange or too
    /// narrow for one ring, or neighbouring studs of a ring that overlap after rounding.
    pub fn with_studs(mut self, studs: FlangeStuds) -> Result<Self, String> {
        self.studs = Some(StudRings::new(
            studs,
            self.inner_radius_m,
            self.outer_radius_m,
        )?);
        Ok(self)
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

    /// The studs as specified, if any.
    pub fn studs(&self) -> Option<&FlangeStuds> {
        self.studs.as_ref().map(|s| &s.spec)
    }

    /// Radii of the stud rings' axes, m, innermost first (empty without studs).
    pub fn stud_ring_radii_m(&self) -> &[f64] {
        self.studs.as_ref().map_or(&[], |s| &s.radii_m)
    }

    /// Studs on each ring, innermost first (empty without studs).
    pub fn stud_ring_counts(&self) -> &[u32] {
        self.studs.as_ref().map_or(&[], |s| &s.counts)
    }

    /// Contact element of stud `k` of ring `ring` (0 is the annulus); `None` when there is no
    /// such stud.
    pub fn stud_element(&self, ring: usize, k: u32) -> Option<u32> {
        let s = self.studs.as_ref()?;
        (ring < s.counts.len() && k < s.counts[ring]).then(|| 1 + s.offsets[ring] + k)
    }

    /// Largest distance of a surface point (stud tops included) from the local origin, m.
    pub fn extent_m(&self) -> f64 {
        let tip_y_m = self.studs.as_ref().map_or(self.y_m, |s| {
            self.y_m + s.spec.facing.sign() * s.spec.height_m
        });
        self.outer_radius_m.hypot(self.y_m.abs().max(tip_y_m.abs()))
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

    /// Appends the touches of a sphere of `radius_m` centred at `centre` (local frame): the
    /// annulus (element 0) and each stud it overlaps.
    pub fn touches(&self, centre: DVec3, radius_m: f64, out: &mut Touches) {
        let rho_m = centre.x.hypot(centre.z);
        self.annulus_touch(centre, rho_m, radius_m, out);
        if let Some(studs) = &self.studs {
            let eps_m = DIRECTION_EPS * self.outer_radius_m;
            studs.touches(centre, rho_m, self.y_m, radius_m, eps_m, out);
        }
    }

    /// Appends the touch of the annulus (element 0), if the sphere overlaps it.
    fn annulus_touch(&self, centre: DVec3, rho_m: f64, radius_m: f64, out: &mut Touches) {
        let dy_m = centre.y - self.y_m;
        if dy_m.abs() >= radius_m {
            return;
        }
        let (closest, delta) = self.closest_2d(rho_m, centre.y);
        let distance_m = delta.length();
        if distance_m >= radius_m {
            return;
        }
        // Unit radial direction of the particle; on the axis any azimuth serves (the rim is
        // then equally near everywhere).
        let radial = if rho_m > DIRECTION_EPS * self.outer_radius_m {
            DVec3::new(centre.x / rho_m, 0.0, centre.z / rho_m)
        } else {
            DVec3::X
        };
        let face_normal = if dy_m < 0.0 { -DVec3::Y } else { DVec3::Y };
        // Over the face (or on the rim) the normal is exactly axial.
        let normal = if closest.x == rho_m || distance_m <= DIRECTION_EPS * self.outer_radius_m {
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

    /// A lower bound of the distance from `point` (local frame) to the flange, m: the exact
    /// distance to the annulus, or with studs the lesser of it and the distance to the meridian
    /// rectangle that holds them. It depends only on the radius and y of the point, hence is
    /// invariant under rotation about y.
    pub fn distance_bound(&self, point: DVec3) -> f64 {
        let rho_m = point.x.hypot(point.z);
        let annulus_m = self.closest_2d(rho_m, point.y).1.length();
        match &self.studs {
            None => annulus_m,
            Some(s) => {
                annulus_m.min(s.box_distance_m(rho_m, point.y, self.y_m, self.outer_radius_m))
            }
        }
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

    /// The test flange with studs of 20 mm × 10 mm covering 0.2 of the band from ρ = 0.4 m,
    /// on the face towards `facing`: pitch s = √(π · 1e-4 / 0.2) = 39.63 mm, rings at
    /// 0.4198, 0.4594, 0.4991, 0.5387, 0.5783 m (≤ 0.6 − 0.01) with 67, 73, 79, 85, 92 studs.
    fn studded(facing: StudFacing) -> Flange {
        flange()
            .with_studs(FlangeStuds {
                diameter_m: 0.02,
                height_m: 0.01,
                covered_fraction: 0.2,
                inner_radius_m: 0.4,
                facing,
            })
            .unwrap()
    }

    fn all_touches(f: &Flange, centre: DVec3, radius_m: f64) -> Vec<WallTouch> {
        let mut out = Touches::new();
        f.touches(centre, radius_m, &mut out);
        let mut v = out.as_slice().to_vec();
        v.sort_by_key(|t| t.element);
        v
    }

    /// Axis (x, z) of stud `k` of ring `ring`, by the rule, and its unit radial direction.
    fn stud_axis(f: &Flange, ring: usize, k: u32) -> (DVec3, DVec3) {
        let n = f.stud_ring_counts()[ring];
        let theta = TAU * k as f64 / n as f64;
        let radial = DVec3::new(theta.cos(), 0.0, theta.sin());
        (radial * f.stud_ring_radii_m()[ring], radial)
    }

    #[test]
    fn stud_rings_follow_the_rule() {
        let f = studded(StudFacing::PlusY);
        let pitch = (PI * 1e-4 / 0.2_f64).sqrt();
        assert_eq!(f.stud_ring_counts(), &[67, 73, 79, 85, 92]);
        for (j, (&rho, &n)) in f
            .stud_ring_radii_m()
            .iter()
            .zip(f.stud_ring_counts())
            .enumerate()
        {
            close(rho, 0.4 + pitch * (0.5 + j as f64), 1e-15);
            assert_eq!(n, (TAU * rho / pitch).round() as u32);
        }
        // The next ring would stand past 0.6 − d/2.
        assert!(0.4 + 5.5 * pitch > 0.59);
        // Each ring's studs cover f of its annulus of width s, up to the rounding of n.
        let footprint = PI * 1e-4;
        let mut covered = 0.0;
        let mut band = 0.0;
        for (&rho, &n) in f.stud_ring_radii_m().iter().zip(f.stud_ring_counts()) {
            let ring_fraction = n as f64 * footprint / (TAU * rho * pitch);
            assert!((ring_fraction / 0.2 - 1.0).abs() < 0.02, "{ring_fraction}");
            covered += n as f64 * footprint;
            band += TAU * rho * pitch;
        }
        assert!((covered / band / 0.2 - 1.0).abs() < 0.01);
        // Element ids: ring by ring after the annulus.
        assert_eq!(f.stud_element(0, 0), Some(1));
        assert_eq!(f.stud_element(1, 0), Some(68));
        assert_eq!(f.stud_element(4, 91), Some(1 + 67 + 73 + 79 + 85 + 91));
        assert_eq!(f.stud_element(4, 92), None);
        assert_eq!(f.stud_element(5, 0), None);
        // Stud tops at y = 0.51: the farthest point is on the outer rim at the tops.
        close(f.extent_m(), 0.6_f64.hypot(0.51), 1e-15);
        close(
            studded(StudFacing::MinusY).extent_m(),
            0.6_f64.hypot(0.5),
            1e-15,
        );
    }

    #[test]
    fn sphere_on_a_stud_top() {
        let f = studded(StudFacing::PlusY);
        let (axis, radial) = stud_axis(&f, 2, 5);
        // 3 mm off the axis sideways, 4 mm above the top (y = 0.51): overlap 1 mm, normal +y.
        let c = axis + radial * 0.003 + DVec3::Y * 0.514;
        let v = all_touches(&f, c, 0.005);
        assert_eq!(v.len(), 1, "{v:?}");
        assert_eq!(Some(v[0].element), f.stud_element(2, 5));
        close3(v[0].point, axis + radial * 0.003 + DVec3::Y * 0.51, 1e-15);
        close3(v[0].normal, DVec3::Y, 1e-15);
        close(v[0].overlap_m, 0.001, 1e-15);
        // Studs facing −y stand on the other face: their tops at y = 0.49.
        let g = studded(StudFacing::MinusY);
        let v = all_touches(&g, axis + DVec3::Y * 0.487, 0.005);
        assert_eq!(v.len(), 1, "{v:?}");
        assert_eq!(Some(v[0].element), g.stud_element(2, 5));
        close3(v[0].point, axis + DVec3::Y * 0.49, 1e-15);
        close3(v[0].normal, -DVec3::Y, 1e-15);
        close(v[0].overlap_m, 0.002, 1e-15);
    }

    #[test]
    fn sphere_beside_a_stud_and_at_its_rim() {
        let f = studded(StudFacing::PlusY);
        let (axis, radial) = stud_axis(&f, 3, 40);
        // Beside the side: 13 mm out radially, 5 mm in front of the face (out of the face's
        // reach): 3 mm from the side.
        let c = axis + radial * 0.013 + DVec3::Y * 0.505;
        let v = all_touches(&f, c, 0.004);
        assert_eq!(v.len(), 1, "{v:?}");
        assert_eq!(Some(v[0].element), f.stud_element(3, 40));
        close3(v[0].point, axis + radial * 0.01 + DVec3::Y * 0.505, 1e-15);
        close3(v[0].normal, radial, 1e-15);
        close(v[0].overlap_m, 0.001, 1e-15);
        // The top rim: 3 mm over the top, 4 mm out from the side: distance 5 mm.
        let c = axis + radial * 0.014 + DVec3::Y * 0.513;
        let v = all_touches(&f, c, 0.006);
        assert_eq!(v.len(), 1, "{v:?}");
        close3(v[0].point, axis + radial * 0.01 + DVec3::Y * 0.51, 1e-15);
        close3(v[0].normal, radial * 0.8 + DVec3::Y * 0.6, 1e-14);
        close(v[0].overlap_m, 0.001, 1e-14);
        // In the corner of the side and the face: both touch.
        let c = axis + radial * 0.013 + DVec3::Y * 0.502;
        let v = all_touches(&f, c, 0.004);
        assert_eq!(v.len(), 2, "{v:?}");
        assert_eq!(v[0].element, 0);
        close(v[0].overlap_m, 0.002, 1e-15);
        close3(v[1].normal, radial, 1e-15);
        close(v[1].overlap_m, 0.001, 1e-15);
    }

    #[test]
    fn behind_the_face_and_between_studs_only_the_face() {
        let f = studded(StudFacing::PlusY);
        let (axis, _) = stud_axis(&f, 1, 10);
        // 2 mm behind the face, right under the stud: the face alone.
        let c = axis + DVec3::Y * 0.498;
        let v = all_touches(&f, c, 0.005);
        assert_eq!(v.len(), 1, "{v:?}");
        assert_eq!(v[0].element, 0);
        close3(v[0].normal, -DVec3::Y, 1e-15);
        close(v[0].overlap_m, 0.003, 1e-15);
        // The same centre is 2 mm into a stud facing −y: out through its top (8 mm away).
        let g = studded(StudFacing::MinusY);
        let v = all_touches(&g, c, 0.005);
        assert_eq!(v.len(), 2, "{v:?}");
        assert_eq!(Some(v[1].element), g.stud_element(1, 10));
        close3(v[1].normal, -DVec3::Y, 1e-15);
        close(v[1].overlap_m, 0.013, 1e-15);
        // Halfway between rings 1 and 2 (s/2 = 19.8 mm from either ring's axes, so at least
        // 9.8 mm from any stud) and between two studs' azimuths: the face alone.
        let rho = 0.5 * (f.stud_ring_radii_m()[1] + f.stud_ring_radii_m()[2]);
        let theta = TAU * 10.5 / 73.0;
        let c = DVec3::new(rho * theta.cos(), 0.503, rho * theta.sin());
        let v = all_touches(&f, c, 0.005);
        assert_eq!(v.len(), 1, "{v:?}");
        assert_eq!(v[0].element, 0);
        close3(v[0].normal, DVec3::Y, 1e-15);
        close(v[0].overlap_m, 0.002, 1e-15);
    }

    /// Every stud touch found by checking every stud, for comparison with the search.
    fn brute_force(f: &Flange, centre: DVec3, radius_m: f64) -> Vec<WallTouch> {
        let plain = Flange {
            studs: None,
            ..f.clone()
        };
        let mut v = all_touches(&plain, centre, radius_m);
        let s = f.studs.as_ref().unwrap();
        let t_m = s.spec.facing.sign() * (centre.y - f.y_m);
        if t_m >= 0.0 {
            for ring in 0..s.counts.len() {
                for k in 0..s.counts[ring] as usize {
                    let eps_m = DIRECTION_EPS * f.outer_radius_m;
                    v.extend(s.stud_touch(ring, k, centre, t_m, f.y_m, radius_m, eps_m));
                }
            }
        }
        v
    }

    #[test]
    fn stud_search_matches_brute_force_and_bound_holds() {
        let mut rng = SplitMix64::new(17);
        // Also few, large studs on a full disc whose band starts at the axis.
        let few = Flange::new(-0.1, 0.0, 0.3)
            .unwrap()
            .with_studs(FlangeStuds {
                diameter_m: 0.08,
                height_m: 0.05,
                covered_fraction: 0.3,
                inner_radius_m: 0.0,
                facing: StudFacing::MinusY,
            })
            .unwrap();
        let flanges = [studded(StudFacing::PlusY), studded(StudFacing::MinusY), few];
        let mut multi = 0;
        for f in &flanges {
            for _ in 0..20_000 {
                let rho = rng.uniform(0.0, 0.65);
                let theta = rng.uniform(-PI, PI);
                let y = f.y_m() + rng.uniform(-0.06, 0.06);
                let centre = DVec3::new(rho * theta.cos(), y, rho * theta.sin());
                let radius = rng.uniform(0.001, 0.03);
                let found = all_touches(f, centre, radius);
                let mut expected = brute_force(f, centre, radius);
                expected.sort_by(|a, b| b.overlap_m.total_cmp(&a.overlap_m));
                expected.truncate(crate::wall::MAX_TOUCHES_PER_WALL);
                expected.sort_by_key(|t| t.element);
                assert_eq!(found, expected, "centre {centre}, radius {radius}");
                multi += usize::from(found.len() > 1);
                // The bound is below the true distance (≤ 0 inside a stud).
                let distance = brute_force(f, centre, 10.0)
                    .iter()
                    .map(|t| 10.0 - t.overlap_m)
                    .fold(f64::INFINITY, f64::min);
                let bound = f.distance_bound(centre);
                assert!(bound <= distance.max(0.0) + 1e-14, "at {centre}");
                let rotated = glam::DQuat::from_rotation_y(rng.uniform(0.0, TAU)) * centre;
                close(f.distance_bound(rotated), bound, 1e-14);
            }
        }
        assert!(multi > 500, "only {multi} multi-touch samples");
    }

    #[test]
    fn rejects_bad_studs() {
        let spec = FlangeStuds {
            diameter_m: 0.02,
            height_m: 0.01,
            covered_fraction: 0.2,
            inner_radius_m: 0.4,
            facing: StudFacing::PlusY,
        };
        let with = |change: &dyn Fn(&mut FlangeStuds)| {
            let mut s = spec.clone();
            change(&mut s);
            flange().with_studs(s)
        };
        assert!(with(&|_| {}).is_ok());
        assert!(with(&|s| s.diameter_m = 0.0).is_err());
        assert!(with(&|s| s.height_m = -0.01).is_err());
        assert!(with(&|s| s.covered_fraction = 0.0).is_err());
        assert!(with(&|s| s.covered_fraction = 0.8).is_err());
        // The band must lie in the annulus and hold a ring: 0.58 + s/2 > 0.59.
        assert!(with(&|s| s.inner_radius_m = 0.1).is_err());
        assert!(with(&|s| s.inner_radius_m = 0.58).is_err());
        // Densest packing (f = π/4, s = d) from ρ = 0.25: ring 0 at 0.26 m holds
        // round(2π · 0.26 / 0.02) = 82 studs whose axes are 2 · 0.26 · sin(π/82) = 19.92 mm
        // apart, less than their diameter.
        let dense = |inner: f64| {
            Flange::new(0.0, 0.2, 0.6).unwrap().with_studs(FlangeStuds {
                covered_fraction: PI / 4.0,
                inner_radius_m: inner,
                ..spec.clone()
            })
        };
        let e = dense(0.25).unwrap_err();
        assert!(e.contains("overlap"), "{e}");
    }
}
