//! Finite, flat, convex polygon (two-sided), with face, edge and vertex contacts.
//!
//! The polygon is one contact element: the closest point of a convex set to a sphere centre is
//! unique, so a sphere has at most one touch with it wherever that point falls (face, edge or
//! vertex), and its tangential history survives the sphere rolling over an edge.

use glam::DVec3;

use super::{Touches, WallTouch};

/// Relative tolerance of the planarity and convexity checks (fraction of the polygon's size).
const SHAPE_TOL: f64 = 1e-6;

/// A flat convex polygon in the local frame, two-sided.
#[derive(Clone, Debug, PartialEq)]
pub struct ConvexPolygon {
    /// Vertices in order, m, projected onto the best-fit plane.
    vertices: Vec<DVec3>,
    /// Unit in-plane normal of each edge `i` (from vertex `i` to `i + 1`), pointing inwards.
    edge_inward: Vec<DVec3>,
    /// Unit normal of the polygon's plane, oriented so the vertices wind anticlockwise about it.
    normal: DVec3,
    /// Centroid of the vertices, m: the centre of the bounding sphere.
    centre: DVec3,
    /// Radius of the bounding sphere about `centre`, m.
    bounding_radius_m: f64,
}

impl ConvexPolygon {
    /// A polygon from at least 3 vertices in order around it (m, either winding). The vertices
    /// must be coplanar and the polygon convex, both within a relative tolerance of 1e-6 of its
    /// size; collinear vertices are accepted, repeated ones and self-intersection are not.
    pub fn new(vertices: &[DVec3]) -> Result<Self, String> {
        let n = vertices.len();
        if n < 3 {
            return Err(format!("a polygon needs at least 3 vertices, got {n}"));
        }
        if let Some(v) = vertices.iter().find(|v| !v.is_finite()) {
            return Err(format!("polygon vertex {v} is not finite"));
        }
        let centre = vertices.iter().copied().sum::<DVec3>() / n as f64;
        let size_m = vertices
            .iter()
            .map(|v| v.distance(centre))
            .fold(0.0, f64::max);
        if size_m <= 0.0 {
            return Err("polygon vertices all coincide".to_string());
        }
        let tol_m = SHAPE_TOL * size_m;

        // Newell's method: the area vector, robust for any planar polygon and oriented by the
        // winding, so either winding gives a consistent inward side for every edge.
        let mut area_vector = DVec3::ZERO;
        for i in 0..n {
            let a = vertices[i] - centre;
            let b = vertices[(i + 1) % n] - centre;
            area_vector += a.cross(b);
        }
        let twice_area_m2 = area_vector.length();
        if twice_area_m2 <= 2.0 * tol_m * size_m {
            return Err(format!(
                "polygon is degenerate: area {:e} m² for size {size_m:e} m",
                0.5 * twice_area_m2
            ));
        }
        let normal = area_vector / twice_area_m2;

        for (i, v) in vertices.iter().enumerate() {
            let off_m = (*v - centre).dot(normal);
            if off_m.abs() > tol_m {
                return Err(format!(
                    "polygon vertex {i} ({v}) is {off_m:e} m off the plane of the others"
                ));
            }
        }
        // Project onto the plane so the face test and the edge tests agree exactly.
        let flat: Vec<DVec3> = vertices
            .iter()
            .map(|v| *v - (*v - centre).dot(normal) * normal)
            .collect();

        let mut edge_inward = Vec::with_capacity(n);
        for i in 0..n {
            let edge = flat[(i + 1) % n] - flat[i];
            let length_m = edge.length();
            if length_m <= tol_m {
                return Err(format!(
                    "polygon edge {i} (vertex {i} to {}) has length {length_m:e} m",
                    (i + 1) % n
                ));
            }
            edge_inward.push(normal.cross(edge) / length_m);
        }
        // Convex iff every vertex is on the inner side of every edge; unlike a turn-sign test
        // this also rejects star polygons.
        for i in 0..n {
            for (j, v) in flat.iter().enumerate() {
                let side_m = (*v - flat[i]).dot(edge_inward[i]);
                if side_m < -tol_m {
                    return Err(format!(
                        "polygon is not convex: vertex {j} is {:e} m outside edge {i}",
                        -side_m
                    ));
                }
            }
        }
        let bounding_radius_m = flat.iter().map(|v| v.distance(centre)).fold(0.0, f64::max);
        Ok(Self {
            vertices: flat,
            edge_inward,
            normal,
            centre,
            bounding_radius_m,
        })
    }

    /// The vertices in the given order (projected onto the polygon's plane), local frame, m.
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices
    }

    /// Unit normal of the polygon's plane; the vertices wind anticlockwise about it.
    pub fn normal(&self) -> DVec3 {
        self.normal
    }

    /// Closest point of the filled polygon to `point` (local frame), m.
    pub fn closest_point(&self, point: DVec3) -> DVec3 {
        self.closest_point_and_face(point).0
    }

    /// The closest point, and whether it lies inside the face (not on the boundary).
    fn closest_point_and_face(&self, point: DVec3) -> (DVec3, bool) {
        let signed_m = (point - self.centre).dot(self.normal);
        let projected = point - signed_m * self.normal;
        let inside = self
            .vertices
            .iter()
            .zip(&self.edge_inward)
            .all(|(v, inward)| (projected - *v).dot(*inward) >= 0.0);
        if inside {
            return (projected, true);
        }
        // Outside the face the closest point is on the boundary: the nearest of all edges.
        let n = self.vertices.len();
        let mut best = self.vertices[0];
        let mut best_d2 = f64::INFINITY;
        for i in 0..n {
            let a = self.vertices[i];
            let edge = self.vertices[(i + 1) % n] - a;
            let s = ((projected - a).dot(edge) / edge.length_squared()).clamp(0.0, 1.0);
            let candidate = a + s * edge;
            let d2 = candidate.distance_squared(projected);
            if d2 < best_d2 {
                best_d2 = d2;
                best = candidate;
            }
        }
        (best, false)
    }

    /// Appends the touch (element 0) of a sphere of `radius_m` centred at `centre` (local
    /// frame), if it overlaps the polygon.
    pub fn touches(&self, centre: DVec3, radius_m: f64, out: &mut Touches) {
        let signed_m = (centre - self.centre).dot(self.normal);
        // Plane first (no square root), then the bounding sphere, before the edge loop.
        if signed_m.abs() >= radius_m || self.distance_bound(centre) >= radius_m {
            return;
        }
        let (point, on_face) = self.closest_point_and_face(centre);
        let delta = centre - point;
        let distance_m = delta.length();
        if distance_m >= radius_m {
            return;
        }
        // On the face, or so close to the boundary that `delta` has no direction left: use the
        // face normal on the side of the centre (+normal when exactly on it).
        let normal = if on_face || distance_m <= 1e-12 * self.bounding_radius_m {
            if signed_m < 0.0 {
                -self.normal
            } else {
                self.normal
            }
        } else {
            delta / distance_m
        };
        out.push(WallTouch {
            element: 0,
            point,
            normal,
            overlap_m: radius_m - distance_m,
        });
    }

    /// A lower bound of the distance from `point` (local frame) to the polygon, m: the larger
    /// of the distance to its plane and the distance to its bounding sphere.
    pub fn distance_bound(&self, point: DVec3) -> f64 {
        let plane_m = (point - self.centre).dot(self.normal).abs();
        let sphere_m = point.distance(self.centre) - self.bounding_radius_m;
        plane_m.max(sphere_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use crate::wall::test_support::{close, close3};

    /// The unit square [0,1]×[0,1] in the plane z = 2, clockwise seen from +z.
    fn square() -> ConvexPolygon {
        ConvexPolygon::new(&[
            DVec3::new(0.0, 0.0, 2.0),
            DVec3::new(0.0, 1.0, 2.0),
            DVec3::new(1.0, 1.0, 2.0),
            DVec3::new(1.0, 0.0, 2.0),
        ])
        .unwrap()
    }

    fn one_touch(poly: &ConvexPolygon, centre: DVec3, radius_m: f64) -> WallTouch {
        let mut out = Touches::new();
        poly.touches(centre, radius_m, &mut out);
        assert_eq!(out.len(), 1, "centre {centre}");
        out.as_slice()[0]
    }

    #[test]
    fn winding_sets_normal() {
        close3(square().normal(), -DVec3::Z, 1e-15);
        let ccw = ConvexPolygon::new(&[
            DVec3::new(0.0, 0.0, 2.0),
            DVec3::new(1.0, 0.0, 2.0),
            DVec3::new(1.0, 1.0, 2.0),
        ])
        .unwrap();
        close3(ccw.normal(), DVec3::Z, 1e-15);
    }

    #[test]
    fn face_touch_both_sides() {
        let poly = square();
        let t = one_touch(&poly, DVec3::new(0.3, 0.6, 2.1), 0.25);
        assert_eq!(t.element, 0);
        close3(t.point, DVec3::new(0.3, 0.6, 2.0), 1e-15);
        close3(t.normal, DVec3::Z, 1e-15);
        close(t.overlap_m, 0.15, 1e-14);

        let t = one_touch(&poly, DVec3::new(0.7, 0.2, 1.8), 0.25);
        close3(t.point, DVec3::new(0.7, 0.2, 2.0), 1e-15);
        close3(t.normal, -DVec3::Z, 1e-15);
        close(t.overlap_m, 0.05, 1e-14);
    }

    #[test]
    fn edge_touch() {
        let poly = square();
        // Beyond the edge x = 1, 0.3 out and 0.4 above: distance 0.5.
        let t = one_touch(&poly, DVec3::new(1.3, 0.5, 2.4), 0.6);
        close3(t.point, DVec3::new(1.0, 0.5, 2.0), 1e-15);
        close3(t.normal, DVec3::new(0.6, 0.0, 0.8), 1e-15);
        close(t.overlap_m, 0.1, 1e-14);
    }

    #[test]
    fn vertex_touch() {
        let poly = square();
        // Beyond the corner (0,0): offset (-0.2, -0.2, -0.1), distance 0.3.
        let t = one_touch(&poly, DVec3::new(-0.2, -0.2, 1.9), 0.35);
        close3(t.point, DVec3::new(0.0, 0.0, 2.0), 1e-15);
        close3(t.normal, DVec3::new(-2.0, -2.0, -1.0) / 3.0, 1e-15);
        close(t.overlap_m, 0.05, 1e-14);
    }

    #[test]
    fn in_plane_edge_touch() {
        let poly = square();
        let t = one_touch(&poly, DVec3::new(0.5, 1.2, 2.0), 0.3);
        close3(t.point, DVec3::new(0.5, 1.0, 2.0), 1e-15);
        close3(t.normal, DVec3::Y, 1e-15);
        close(t.overlap_m, 0.1, 1e-14);
    }

    #[test]
    fn no_touch_beyond() {
        let poly = square();
        let mut out = Touches::new();
        // Above the face, past the edge, past the vertex: each just out of reach.
        poly.touches(DVec3::new(0.5, 0.5, 2.3001), 0.3, &mut out);
        poly.touches(DVec3::new(1.3, 0.5, 2.4), 0.4999, &mut out);
        poly.touches(DVec3::new(-0.2, -0.2, 1.9), 0.2999, &mut out);
        // Close to the plane but far from the polygon.
        poly.touches(DVec3::new(3.0, 0.5, 2.0), 0.5, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn tilted_pentagon_edge() {
        // A regular pentagon of circumradius 1 in a tilted plane; the sphere sits beyond the
        // middle of edge 0, so the closest point is that edge's midpoint.
        let u = DVec3::new(1.0, 1.0, 0.0).normalize();
        let v = DVec3::new(-1.0, 1.0, 1.0).normalize();
        let n = u.cross(v);
        let origin = DVec3::new(0.5, -1.0, 3.0);
        let verts: Vec<DVec3> = (0..5)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / 5.0;
                origin + a.cos() * u + a.sin() * v
            })
            .collect();
        let poly = ConvexPolygon::new(&verts).unwrap();
        close3(poly.normal(), n, 1e-14);
        let mid = 0.5 * (verts[0] + verts[1]);
        let outward = (mid - origin).normalize();
        let dir = (0.6 * outward + 0.8 * n).normalize();
        let t = one_touch(&poly, mid + 0.1 * dir, 0.15);
        close3(t.point, mid, 1e-14);
        close3(t.normal, dir, 1e-13);
        close(t.overlap_m, 0.05, 1e-14);
    }

    #[test]
    fn rejects_bad_polygons() {
        let z = 0.0;
        let bad_count = [DVec3::ZERO, DVec3::X];
        assert!(ConvexPolygon::new(&bad_count).is_err());
        let non_planar = [
            DVec3::new(0.0, 0.0, z),
            DVec3::new(1.0, 0.0, z),
            DVec3::new(1.0, 1.0, 0.01),
            DVec3::new(0.0, 1.0, z),
        ];
        assert!(ConvexPolygon::new(&non_planar).is_err());
        let concave = [
            DVec3::new(0.0, 0.0, z),
            DVec3::new(2.0, 0.0, z),
            DVec3::new(1.0, 0.5, z),
            DVec3::new(2.0, 2.0, z),
            DVec3::new(0.0, 2.0, z),
        ];
        assert!(ConvexPolygon::new(&concave).is_err());
        let star: Vec<DVec3> = (0..5)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * (2 * k) as f64 / 5.0;
                DVec3::new(a.cos(), a.sin(), z)
            })
            .collect();
        assert!(ConvexPolygon::new(&star).is_err());
        let collinear = [DVec3::ZERO, DVec3::X, 2.0 * DVec3::X];
        assert!(ConvexPolygon::new(&collinear).is_err());
        let repeated = [DVec3::ZERO, DVec3::X, DVec3::X, DVec3::Y];
        assert!(ConvexPolygon::new(&repeated).is_err());
        // Collinear extra vertex on an edge and a tiny planarity error are fine.
        let ok = [
            DVec3::new(0.0, 0.0, z),
            DVec3::new(0.5, 0.0, 1e-9),
            DVec3::new(1.0, 0.0, z),
            DVec3::new(0.0, 1.0, z),
        ];
        assert!(ConvexPolygon::new(&ok).is_ok());
    }

    #[test]
    fn bound_below_true_distance() {
        let poly = ConvexPolygon::new(&[
            // In the plane z = 0.1 x − 0.05 y + 0.1.
            DVec3::new(-1.0, 0.0, 0.0),
            DVec3::new(1.0, -0.5, 0.225),
            DVec3::new(1.5, 1.0, 0.2),
            DVec3::new(0.0, 2.0, 0.0),
        ])
        .unwrap();
        let mut rng = SplitMix64::new(7);
        for _ in 0..20_000 {
            let p = DVec3::new(
                rng.uniform(-4.0, 4.0),
                rng.uniform(-4.0, 4.0),
                rng.uniform(-4.0, 4.0),
            );
            let exact = p.distance(poly.closest_point(p));
            assert!(poly.distance_bound(p) <= exact + 1e-12, "at {p}");
            // The touch with a large sphere reports the same distance.
            let t = one_touch(&poly, p, 100.0);
            close(100.0 - t.overlap_m, exact, 1e-12);
        }
    }

    #[test]
    fn closest_point_is_closest() {
        // Against dense sampling of the filled polygon (a triangle fan from its centre).
        let verts = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(2.5, 1.0, 0.5),
            DVec3::new(0.5, 1.5, 0.75),
        ];
        let poly = ConvexPolygon::new(&verts).unwrap();
        let mut rng = SplitMix64::new(11);
        for _ in 0..200 {
            let p = DVec3::new(
                rng.uniform(-2.0, 4.0),
                rng.uniform(-2.0, 4.0),
                rng.uniform(-2.0, 2.0),
            );
            let exact = p.distance(poly.closest_point(p));
            let mut sampled = f64::INFINITY;
            for _ in 0..2000 {
                // Random convex combination of the vertices lies in the polygon.
                let w: [f64; 4] = [
                    rng.next_f64(),
                    rng.next_f64(),
                    rng.next_f64(),
                    rng.next_f64(),
                ];
                let s: f64 = w.iter().sum();
                let q = (0..4).map(|i| verts[i] * (w[i] / s)).sum::<DVec3>();
                sampled = sampled.min(p.distance(q));
            }
            assert!(exact <= sampled + 1e-12, "at {p}: {exact} > {sampled}");
        }
    }
}
