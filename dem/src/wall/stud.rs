//! A solid cylindrical stud in its own coordinates, shared by the studs of rolls and flanges.
//!
//! A stud is a solid circular cylinder of radius `stud_radius_m` whose axis runs along the stud
//! coordinate t (m) from its bottom disc at t = `bottom_m` to its top disc at t = `top_m`; a
//! point's lateral offset from the axis is a 2D vector (m) in the plane normal to the axis. The
//! caller maps its own frame to (t, lateral) and the result back. The bottom disc is taken to be
//! buried in the surface the stud stands on: a point below it within the footprint gets no
//! result (the carrying surface handles it), and the bottom rim only counts for a point beside
//! and below it.

use glam::DVec2;

/// Closest point of a stud to a query point, in stud coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StudClosest {
    /// Axial coordinate t of the closest point, m.
    pub t_m: f64,
    /// Lateral offset of the closest point from the stud's axis, m.
    pub lateral_m: DVec2,
    /// Axial component of the unit normal out of the stud at the closest point.
    pub normal_t: f64,
    /// Lateral components of the unit normal out of the stud at the closest point.
    pub normal_lateral: DVec2,
    /// Distance from the query point to the stud's surface, m; negative inside the stud.
    pub signed_m: f64,
}

/// The closest point of the stud from `bottom_m` to `top_m` (m, along t) of `stud_radius_m` (m)
/// to the point at axial coordinate `t_m` (m) and lateral offset `lateral` (m), if that point is
/// nearer than `reach_m` (m; a sphere's radius) to the surface: over the top disc, beside the
/// side, off the top rim or the (buried) bottom rim, or inside the stud (out through the nearer
/// of the top and the side). `eps_m` (m) is the lateral offset below which the offset has no
/// usable direction (a point on the axis inside the stud then leaves along +lateral x).
pub(crate) fn closest_on_stud(
    t_m: f64,
    lateral: DVec2,
    bottom_m: f64,
    top_m: f64,
    stud_radius_m: f64,
    reach_m: f64,
    eps_m: f64,
) -> Option<StudClosest> {
    let lateral_len_m = lateral.length();
    let closest = |t_c: f64, lateral_c: DVec2, normal_t: f64, normal_lateral: DVec2, signed_m| {
        Some(StudClosest {
            t_m: t_c,
            lateral_m: lateral_c,
            normal_t,
            normal_lateral,
            signed_m,
        })
    };
    if t_m >= top_m && lateral_len_m <= stud_radius_m {
        // Over the top disc.
        let distance_m = t_m - top_m;
        if distance_m >= reach_m {
            return None;
        }
        closest(top_m, lateral, 1.0, DVec2::ZERO, distance_m)
    } else if lateral_len_m >= stud_radius_m {
        let dir = lateral / lateral_len_m;
        if t_m >= bottom_m && t_m < top_m {
            // Beside the side.
            let distance_m = lateral_len_m - stud_radius_m;
            if distance_m >= reach_m {
                return None;
            }
            closest(t_m, dir * stud_radius_m, 0.0, dir, distance_m)
        } else {
            // Off a rim: the top one above, the buried bottom one below.
            let t_c = if t_m >= top_m { top_m } else { bottom_m };
            let delta = DVec2::new(t_m - t_c, lateral_len_m - stud_radius_m);
            let distance_m = delta.length();
            if distance_m >= reach_m {
                return None;
            }
            let n = delta / distance_m;
            closest(t_c, dir * stud_radius_m, n.x, dir * n.y, distance_m)
        }
    } else if t_m >= bottom_m {
        // Inside the stud: out through the nearer of the top and the side.
        let depth_top_m = top_m - t_m;
        let depth_side_m = stud_radius_m - lateral_len_m;
        if depth_top_m <= depth_side_m {
            closest(top_m, lateral, 1.0, DVec2::ZERO, -depth_top_m)
        } else {
            let dir = if lateral_len_m > eps_m {
                lateral / lateral_len_m
            } else {
                DVec2::X
            };
            closest(t_m, dir * stud_radius_m, 0.0, dir, -depth_side_m)
        }
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_five_regions() {
        // A stud of radius 0.01 from t = 0 to t = 0.02.
        let at = |t: f64, x: f64, y: f64| {
            closest_on_stud(t, DVec2::new(x, y), 0.0, 0.02, 0.01, 0.05, 1e-12)
        };
        let top = at(0.023, 0.004, 0.0).unwrap();
        assert_eq!((top.t_m, top.normal_t), (0.02, 1.0));
        assert!((top.signed_m - 0.003).abs() < 1e-15);
        let side = at(0.01, 0.0, -0.013).unwrap();
        assert_eq!(side.normal_lateral, DVec2::new(0.0, -1.0));
        assert!((side.signed_m - 0.003).abs() < 1e-15);
        // Off the top rim by (0.003, 0.004): distance 0.005, normal (0.6, 0.8).
        let rim = at(0.023, 0.014, 0.0).unwrap();
        assert!((rim.signed_m - 0.005).abs() < 1e-15);
        assert!((rim.normal_t - 0.6).abs() < 1e-14);
        assert!((rim.normal_lateral - DVec2::new(0.8, 0.0)).length() < 1e-14);
        // Inside, 2 mm under the top and 7 mm from the side: out through the top.
        let inside = at(0.018, 0.003, 0.0).unwrap();
        assert!((inside.signed_m + 0.002).abs() < 1e-15);
        assert_eq!(inside.normal_t, 1.0);
        // Below the bottom within the footprint: left to the carrying surface.
        assert!(at(-0.001, 0.002, 0.0).is_none());
        // Out of reach.
        assert!(at(0.071, 0.0, 0.0).is_none());
    }
}
