//! Regions of space where factories insert particles and outlets remove them.

use glam::DVec3;

use crate::rng::SplitMix64;
use crate::DemError;

/// A region of space, world frame: an axis-aligned box or a finite circular cylinder.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Region {
    /// The axis-aligned box `min_m ≤ p ≤ max_m` (component-wise), m.
    Box {
        /// Lowest corner, m.
        min_m: DVec3,
        /// Highest corner, m.
        max_m: DVec3,
    },
    /// The cylinder of `radius_m` and `length_m` (m) about the line through `centre_m` along
    /// `axis` (any non-zero vector; only its direction counts), centred on `centre_m`.
    Cylinder {
        /// Centre of the cylinder (middle of its axis), m.
        centre_m: DVec3,
        /// Direction of the axis (normalised where used).
        axis: DVec3,
        /// Radius, m.
        radius_m: f64,
        /// Length along the axis, m.
        length_m: f64,
    },
}

impl Region {
    /// Checks that the region is finite and not empty; the error text names what is wrong.
    pub fn validate(&self) -> Result<(), DemError> {
        match *self {
            Region::Box { min_m, max_m } => {
                if !(min_m.is_finite() && max_m.is_finite()) {
                    return Err(DemError::InvalidInput(
                        "box region corners must be finite".into(),
                    ));
                }
                if !(max_m.cmpgt(min_m).all()) {
                    return Err(DemError::InvalidInput(format!(
                        "box region: max {max_m} m must exceed min {min_m} m in every coordinate"
                    )));
                }
            }
            Region::Cylinder {
                centre_m,
                axis,
                radius_m,
                length_m,
            } => {
                if !(centre_m.is_finite() && axis.is_finite()) {
                    return Err(DemError::InvalidInput(
                        "cylinder region centre and axis must be finite".into(),
                    ));
                }
                if axis.length_squared() < 1e-300 {
                    return Err(DemError::InvalidInput(
                        "cylinder region axis must be a non-zero vector".into(),
                    ));
                }
                if !(radius_m > 0.0 && radius_m.is_finite()) {
                    return Err(DemError::InvalidInput(format!(
                        "cylinder region radius must be positive, got {radius_m} m"
                    )));
                }
                if !(length_m > 0.0 && length_m.is_finite()) {
                    return Err(DemError::InvalidInput(format!(
                        "cylinder region length must be positive, got {length_m} m"
                    )));
                }
            }
        }
        Ok(())
    }

    /// True when the point `p` (m) lies inside the region or on its boundary.
    pub fn contains(&self, p: DVec3) -> bool {
        self.contains_sphere(p, 0.0)
    }

    /// True when the whole sphere of `radius_m` centred at `p` (m) lies inside the region.
    pub fn contains_sphere(&self, p: DVec3, radius_m: f64) -> bool {
        match *self {
            Region::Box { min_m, max_m } => {
                let r = DVec3::splat(radius_m);
                p.cmpge(min_m + r).all() && p.cmple(max_m - r).all()
            }
            Region::Cylinder {
                centre_m,
                axis,
                radius_m: rc,
                length_m,
            } => {
                let a = axis.normalize();
                let d = p - centre_m;
                let along = d.dot(a);
                let radial_sq = (d - along * a).length_squared();
                let rr = rc - radius_m;
                along.abs() <= 0.5 * length_m - radius_m && rr >= 0.0 && radial_sq <= rr * rr
            }
        }
    }

    /// Volume, m³.
    pub fn volume_m3(&self) -> f64 {
        match *self {
            Region::Box { min_m, max_m } => (max_m - min_m).element_product(),
            Region::Cylinder {
                radius_m, length_m, ..
            } => std::f64::consts::PI * radius_m * radius_m * length_m,
        }
    }

    /// The smallest axis-aligned box holding the region: (lowest corner, highest corner), m.
    pub fn bounding_box(&self) -> (DVec3, DVec3) {
        match *self {
            Region::Box { min_m, max_m } => (min_m, max_m),
            Region::Cylinder {
                centre_m,
                axis,
                radius_m,
                length_m,
            } => {
                let a = axis.normalize();
                // Half extent of the end discs along each world axis: r √(1 − a_k²).
                let disc = (DVec3::ONE - a * a).max(DVec3::ZERO);
                let disc = DVec3::new(disc.x.sqrt(), disc.y.sqrt(), disc.z.sqrt()) * radius_m;
                let half = a.abs() * (0.5 * length_m) + disc;
                (centre_m - half, centre_m + half)
            }
        }
    }

    /// True when a sphere of `radius_m` fits inside the region at some position.
    pub fn fits_sphere(&self, radius_m: f64) -> bool {
        match *self {
            Region::Box { min_m, max_m } => ((max_m - min_m) * 0.5).min_element() >= radius_m,
            Region::Cylinder {
                radius_m: rc,
                length_m,
                ..
            } => rc >= radius_m && 0.5 * length_m >= radius_m,
        }
    }

    /// A point drawn uniformly from the region, m.
    pub fn sample(&self, rng: &mut SplitMix64) -> DVec3 {
        self.sample_inner(rng, 0.0)
    }

    /// A point drawn uniformly from the centres where a sphere of `radius_m` lies fully inside
    /// the region, m. The region must fit the sphere ([`Region::fits_sphere`]); if it does not,
    /// the point returned lies on the region's middle and the sphere sticks out.
    pub fn sample_inner(&self, rng: &mut SplitMix64, radius_m: f64) -> DVec3 {
        match *self {
            Region::Box { min_m, max_m } => {
                let r = DVec3::splat(radius_m);
                let lo = (min_m + r).min(0.5 * (min_m + max_m));
                let hi = (max_m - r).max(lo);
                let u = DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64());
                (lo + u * (hi - lo)).clamp(lo, hi)
            }
            Region::Cylinder {
                centre_m,
                axis,
                radius_m: rc,
                length_m,
            } => {
                let a = axis.normalize();
                let (e1, e2) = a.any_orthonormal_pair();
                let half = (0.5 * length_m - radius_m).max(0.0);
                let rr = (rc - radius_m).max(0.0);
                // Uniform over the disc: r = R √u. Shrunk by a few ulps so that round-off in
                // the rotation to the world frame cannot push the sphere out.
                let rad = rr * rng.next_f64().sqrt() * (1.0 - 8.0 * f64::EPSILON);
                let angle = std::f64::consts::TAU * rng.next_f64();
                let along = half * (2.0 * rng.next_f64() - 1.0) * (1.0 - 8.0 * f64::EPSILON);
                centre_m + a * along + e1 * (rad * angle.cos()) + e2 * (rad * angle.sin())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_lie_inside_and_fill_the_region() {
        let mut rng = SplitMix64::new(7);
        let regions = [
            Region::Box {
                min_m: DVec3::new(-1.0, 0.0, 2.0),
                max_m: DVec3::new(1.0, 0.5, 3.0),
            },
            Region::Cylinder {
                centre_m: DVec3::new(0.1, 0.2, 0.3),
                axis: DVec3::new(1.0, 1.0, 0.0),
                radius_m: 0.2,
                length_m: 0.6,
            },
        ];
        for region in regions {
            region.validate().unwrap();
            let (lo, hi) = region.bounding_box();
            let mut sum = DVec3::ZERO;
            let n = 20_000;
            for _ in 0..n {
                let p = region.sample_inner(&mut rng, 0.05);
                assert!(region.contains_sphere(p, 0.05), "{region:?}: {p}");
                assert!(region.contains(p));
                assert!(p.cmpge(lo).all() && p.cmple(hi).all());
                sum += p;
            }
            // The mean of a uniform sample is the centroid.
            let centroid = match region {
                Region::Box { min_m, max_m } => 0.5 * (min_m + max_m),
                Region::Cylinder { centre_m, .. } => centre_m,
            };
            assert!((sum / n as f64 - centroid).length() < 0.01);
        }
    }

    #[test]
    fn cylinder_bounding_box_and_volume() {
        let c = Region::Cylinder {
            centre_m: DVec3::ZERO,
            axis: DVec3::Z,
            radius_m: 1.0,
            length_m: 4.0,
        };
        let (lo, hi) = c.bounding_box();
        assert!((lo - DVec3::new(-1.0, -1.0, -2.0)).length() < 1e-15);
        assert!((hi - DVec3::new(1.0, 1.0, 2.0)).length() < 1e-15);
        assert!((c.volume_m3() - 4.0 * std::f64::consts::PI).abs() < 1e-12);
        assert!(!c.contains(DVec3::new(0.8, 0.8, 0.0)));
        assert!(c.contains(DVec3::new(0.7, 0.7, 1.9)));
    }

    #[test]
    fn invalid_regions_are_refused() {
        let bad_box = Region::Box {
            min_m: DVec3::ZERO,
            max_m: DVec3::new(1.0, 0.0, 1.0),
        };
        assert!(bad_box.validate().is_err());
        let bad_cyl = Region::Cylinder {
            centre_m: DVec3::ZERO,
            axis: DVec3::ZERO,
            radius_m: 1.0,
            length_m: 1.0,
        };
        assert!(bad_cyl.validate().is_err());
    }
}
