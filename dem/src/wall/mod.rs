//! Walls: rigid surfaces attached to bodies.
//!
//! Every shape is described in its body's local frame; the solver transforms a particle centre into
//! that frame, asks the shape for its touches, and transforms them back. A shape never sees the
//! body's pose or velocity.
//!
//! Each touch names the *element* of the wall it belongs to (a triangle, a stud, the roll's base
//! surface …): the solver keeps the tangential history of a contact under (wall, element).

pub mod flange;
pub mod mesh;
pub mod plane;
pub mod polygon;
pub mod roll;
pub mod stl;
mod stud;
#[cfg(test)]
pub(crate) mod test_support;

use glam::DVec3;

pub use flange::{Flange, FlangeStuds, StudFacing};
pub use mesh::TriangleMesh;
pub use plane::Plane;
pub use polygon::ConvexPolygon;
pub use roll::{Roll, StudPattern};

/// One contact of a sphere with a wall element, in the wall's local frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallTouch {
    /// Element of the wall touched; the key of the contact's tangential history.
    pub element: u32,
    /// Closest point on the wall surface, local frame, m.
    pub point: DVec3,
    /// Unit normal from the wall towards the sphere centre.
    pub normal: DVec3,
    /// Overlap (radius minus centre-to-surface distance), m; always > 0 in a touch.
    pub overlap_m: f64,
}

/// Most touches one sphere can have with one wall in a step (a roll surface plus studs, a mesh
/// corner …). Touches beyond it are dropped, the deepest kept.
pub const MAX_TOUCHES_PER_WALL: usize = 4;

/// A fixed-capacity list of touches (no allocation in the contact loop).
#[derive(Clone, Copy, Debug)]
pub struct Touches {
    len: usize,
    items: [WallTouch; MAX_TOUCHES_PER_WALL],
}

impl Default for Touches {
    fn default() -> Self {
        Self::new()
    }
}

impl Touches {
    /// An empty list.
    pub const fn new() -> Self {
        const NONE: WallTouch = WallTouch {
            element: 0,
            point: DVec3::ZERO,
            normal: DVec3::Z,
            overlap_m: 0.0,
        };
        Self {
            len: 0,
            items: [NONE; MAX_TOUCHES_PER_WALL],
        }
    }

    /// Removes every touch.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Adds a touch; when full, it replaces the shallowest one if it is deeper.
    pub fn push(&mut self, touch: WallTouch) {
        if self.len < MAX_TOUCHES_PER_WALL {
            self.items[self.len] = touch;
            self.len += 1;
            return;
        }
        let (shallowest, _) =
            self.items
                .iter()
                .enumerate()
                .fold((0, f64::INFINITY), |best, (k, t)| {
                    if t.overlap_m < best.1 {
                        (k, t.overlap_m)
                    } else {
                        best
                    }
                });
        if touch.overlap_m > self.items[shallowest].overlap_m {
            self.items[shallowest] = touch;
        }
    }

    /// The touches found.
    pub fn as_slice(&self) -> &[WallTouch] {
        &self.items[..self.len]
    }

    /// Number of touches.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there is no touch.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// The geometry of one wall, in its body's local frame.
#[derive(Clone, Debug)]
pub enum WallShape {
    /// Infinite plane (two-sided).
    Plane(Plane),
    /// Finite convex polygon (two-sided), with edge and vertex contacts.
    Polygon(ConvexPolygon),
    /// Surface of revolution about the local y axis with an axial radius profile and studs.
    Roll(Roll),
    /// Flat annulus normal to the local y axis, with optional studs on one face.
    Flange(Flange),
    /// Triangle mesh (from STL), with edge and vertex contacts and no double counting.
    Mesh(TriangleMesh),
}

impl WallShape {
    /// Appends to `out` the touches of a sphere of `radius_m` centred at `centre` (local frame).
    pub fn touches(&self, centre: DVec3, radius_m: f64, out: &mut Touches) {
        match self {
            WallShape::Plane(s) => s.touches(centre, radius_m, out),
            WallShape::Polygon(s) => s.touches(centre, radius_m, out),
            WallShape::Roll(s) => s.touches(centre, radius_m, out),
            WallShape::Flange(s) => s.touches(centre, radius_m, out),
            WallShape::Mesh(s) => s.touches(centre, radius_m, out),
        }
    }

    /// A lower bound of the distance from `point` (local frame) to the surface, m (≤ 0 inside).
    /// A sphere whose centre has a bound above its radius plus the skin cannot touch the wall
    /// before the next neighbour rebuild.
    pub fn distance_bound(&self, point: DVec3) -> f64 {
        match self {
            WallShape::Plane(s) => s.distance_bound(point),
            WallShape::Polygon(s) => s.distance_bound(point),
            WallShape::Roll(s) => s.distance_bound(point),
            WallShape::Flange(s) => s.distance_bound(point),
            WallShape::Mesh(s) => s.distance_bound(point),
        }
    }

    /// Largest distance of a surface point from the local origin, m (infinite for a plane):
    /// how far a rotation of the body can move the surface, per radian.
    pub fn extent_m(&self) -> f64 {
        match self {
            WallShape::Plane(_) => f64::INFINITY,
            WallShape::Polygon(s) => s.vertices().iter().map(|v| v.length()).fold(0.0, f64::max),
            WallShape::Roll(s) => s
                .envelope_radius_m()
                .hypot(s.y_min_m().abs().max(s.y_max_m().abs())),
            WallShape::Flange(s) => s.extent_m(),
            WallShape::Mesh(s) => {
                let (lo, hi) = s.bounding_box();
                lo.abs().max(hi.abs()).length()
            }
        }
    }

    /// True when `distance_bound` does not change under rotation about the local y axis: rolls
    /// and flanges. Their studs stand at discrete azimuths, but the bound only measures the
    /// distance to a rotation-invariant envelope that holds them (a cylinder about the roll, a
    /// meridian rectangle swept about a flange's axis), a function of the point's radius and y
    /// alone. Spinning such a body about its y axis does not invalidate the candidate list.
    pub fn bound_is_symmetric_about_y(&self) -> bool {
        matches!(self, WallShape::Roll(_) | WallShape::Flange(_))
    }
}
