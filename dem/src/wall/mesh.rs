//! Triangle-mesh walls (from STL): two-sided triangles with face, edge and vertex contacts and
//! no double counting across neighbouring triangles.
//!
//! # Contacts
//!
//! For each triangle near a sphere the closest point is found and classified as lying in the
//! face interior, on an edge or at a vertex. A point within round-off (64 ulps of the mesh's
//! coordinate scale) of an edge or vertex is classified onto it, and edge points are computed
//! from the edge's lower vertex index, so that neighbouring triangles agree on the feature and
//! get bit-identical points.
//!
//! A face-interior contact is always kept. An edge or vertex contact of triangle `T` is kept only
//! when no other triangle sharing that edge or vertex *beats* it. `S` beats `T` when `S` is
//! closer to the centre by more than a tolerance (`1e-12·radius` plus round-off), or is within
//! the tolerance and comes first by feature kind (face, then edge, then vertex), then — at the
//! same feature, hence the same point — by lower triangle index, or — at different features —
//! by smaller in-plane offset (distance from its point to the centre's projection onto the plane
//! of a triangle sharing its feature), then lower index. So among triangles sharing a feature at
//! the same point only the lowest index keeps it, and a neighbour whose closest point lies in its
//! face interior at the same distance always wins. An edge contact within about `1e-5·radius` of
//! an end is compared with the whole fan of triangles around that vertex, since there nearly the
//! same point can be found on different edges of the fan.
//!
//! The geometry of a kept edge or vertex contact (point, normal, overlap) is the exact closest
//! point among the triangles it was compared with, so the classification never moves a contact.
//!
//! Consequences: a sphere over a flat tessellated surface has exactly one contact wherever it is,
//! with the overlap and normal of the analytic plane; outside a convex mesh a sphere has exactly
//! one contact (one edge contact on a convex ridge, one vertex contact at a corner); a sphere in
//! a concave corner has one face contact per face.
//!
//! # Queries
//!
//! A uniform grid over the mesh's bounding box lists the triangles whose bounding boxes overlap
//! each cell (CSR layout); a query visits only the cells the sphere's bounding box overlaps and
//! examines each triangle once, without allocating.

use std::collections::HashMap;
use std::fmt;
use std::sync::Arc;

use glam::DVec3;

use super::{Touches, WallTouch};

/// Weld tolerance relative to the bounding-box diagonal: vertices closer than this (in every
/// coordinate) are merged.
const WELD_RELATIVE: f64 = 1e-9;
/// A triangle whose height is below this fraction of its longest edge is rejected as degenerate.
const MIN_HEIGHT_RELATIVE: f64 = 1e-10;
/// Tie tolerance for distances, relative to the sphere radius.
const TIE_RELATIVE_TO_RADIUS: f64 = 1e-12;
/// Round-off allowance, in units of `f64::EPSILON` times the mesh's coordinate scale.
const ROUND_OFF_ULPS: f64 = 64.0;
/// An edge contact closer to an end than this factor times `sqrt(radius × tie tolerance)` is
/// compared with the whole fan of triangles around that vertex.
const NEAR_VERTEX_FACTOR: f64 = 16.0;
/// Slack of the "projection inside the triangle" test of contact geometry, as a fraction of the
/// round-off length (a few ulps of the coordinates).
const INSIDE_SLACK_OF_ROUND_OFF: f64 = 1.0 / 16.0;
/// Most grid cells per triangle (plus a constant), bounding memory.
const MAX_CELLS_PER_TRIANGLE: u64 = 4;
/// Most cell entries per triangle (plus a constant), bounding memory.
const MAX_ENTRIES_PER_TRIANGLE: u64 = 16;
/// Constant allowance added to the grid's cell and entry limits.
const GRID_ALLOWANCE: u64 = 1024;
/// Factor by which the cell size grows while the grid is too large.
const CELL_GROWTH: f64 = 1.25;

/// The feature of a triangle a closest point lies on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Feature {
    /// The face interior.
    Face,
    /// An edge (mesh edge index).
    Edge(u32),
    /// A vertex (mesh vertex index).
    Vertex(u32),
}

impl Feature {
    /// Tie-break rank: faces first, then edges, then vertices.
    fn rank(self) -> u8 {
        match self {
            Feature::Face => 0,
            Feature::Edge(_) => 1,
            Feature::Vertex(_) => 2,
        }
    }
}

/// Closest point of one triangle to a query point.
#[derive(Clone, Copy, Debug)]
struct Closest {
    /// Closest point on the triangle, m.
    point: DVec3,
    /// Distance from the query point to `point`, m.
    distance_m: f64,
    /// Feature `point` lies on.
    feature: Feature,
}

/// One triangle of the mesh.
#[derive(Clone, Copy, Debug)]
struct Face {
    /// Mesh vertex indices, counter-clockwise about `normal`.
    vertices: [u32; 3],
    /// Mesh edge indices: edge `k` joins `vertices[k]` and `vertices[(k + 1) % 3]`.
    edges: [u32; 3],
    /// Unit normal (right-handed with the vertex order).
    normal: DVec3,
    /// Unit in-plane normal of edge `k`, pointing into the triangle.
    edge_inward: [DVec3; 3],
}

/// Uniform grid of triangle lists over the mesh's bounding box.
#[derive(Clone, Debug)]
struct Grid {
    /// Corner of cell (0, 0, 0), m.
    origin: DVec3,
    /// Inverse of the cell edge length, 1/m.
    inv_cell_m: f64,
    /// Cells along x, y, z.
    dims: [u32; 3],
    /// CSR offsets into `cell_faces`, one per cell plus one.
    cell_start: Vec<u32>,
    /// Triangle indices of every cell, ascending within a cell.
    cell_faces: Vec<u32>,
    /// Per triangle, the lowest cell (x, y, z) its bounding box overlaps.
    face_cell_min: Vec<[u32; 3]>,
}

impl Grid {
    /// Cell coordinates containing `point`, clamped to the grid.
    fn cell_of(&self, point: DVec3) -> [u32; 3] {
        let scaled = (point - self.origin) * self.inv_cell_m;
        let axis = |x: f64, n: u32| x.floor().clamp(0.0, f64::from(n - 1)) as u32;
        [
            axis(scaled.x, self.dims[0]),
            axis(scaled.y, self.dims[1]),
            axis(scaled.z, self.dims[2]),
        ]
    }

    /// Linear index of cell (x, y, z).
    fn index(&self, x: u32, y: u32, z: u32) -> usize {
        (z as usize * self.dims[1] as usize + y as usize) * self.dims[0] as usize + x as usize
    }

    /// Builds the grid for triangles with bounding boxes `boxes` inside `[lo, hi]`.
    fn build(lo: DVec3, hi: DVec3, boxes: &[(DVec3, DVec3)]) -> Grid {
        let extent = hi - lo;
        let n = boxes.len() as u64;
        let max_cells = MAX_CELLS_PER_TRIANGLE * n + GRID_ALLOWANCE;
        let max_entries = MAX_ENTRIES_PER_TRIANGLE * n + GRID_ALLOWANCE;
        let mean_size_m = boxes
            .iter()
            .map(|(a, b)| (*b - *a).max_element())
            .sum::<f64>()
            / boxes.len() as f64;
        let mut cell_m = mean_size_m.max(extent.max_element() * 1e-6);
        loop {
            let dims_of = |e: f64| ((e / cell_m).ceil().max(1.0)).min(f64::from(u32::MAX)) as u32;
            let dims = [dims_of(extent.x), dims_of(extent.y), dims_of(extent.z)];
            let cells = dims.iter().map(|&d| u64::from(d)).product::<u64>();
            if cells > max_cells {
                cell_m *= CELL_GROWTH;
                continue;
            }
            let mut grid = Grid {
                origin: lo,
                inv_cell_m: 1.0 / cell_m,
                dims,
                cell_start: Vec::new(),
                cell_faces: Vec::new(),
                face_cell_min: Vec::with_capacity(boxes.len()),
            };
            let ranges: Vec<([u32; 3], [u32; 3])> = boxes
                .iter()
                .map(|(a, b)| (grid.cell_of(*a), grid.cell_of(*b)))
                .collect();
            let entries: u64 = ranges
                .iter()
                .map(|(a, b)| (0..3).map(|k| u64::from(b[k] - a[k] + 1)).product::<u64>())
                .sum();
            if entries > max_entries {
                cell_m *= CELL_GROWTH;
                continue;
            }
            let mut counts = vec![0u32; cells as usize + 1];
            for (a, b) in &ranges {
                for z in a[2]..=b[2] {
                    for y in a[1]..=b[1] {
                        for x in a[0]..=b[0] {
                            counts[grid.index(x, y, z) + 1] += 1;
                        }
                    }
                }
            }
            for k in 1..counts.len() {
                counts[k] += counts[k - 1];
            }
            let mut fill = counts.clone();
            let mut cell_faces = vec![0u32; entries as usize];
            for (face, (a, b)) in ranges.iter().enumerate() {
                for z in a[2]..=b[2] {
                    for y in a[1]..=b[1] {
                        for x in a[0]..=b[0] {
                            let cell = grid.index(x, y, z);
                            cell_faces[fill[cell] as usize] = face as u32;
                            fill[cell] += 1;
                        }
                    }
                }
            }
            grid.cell_start = counts;
            grid.cell_faces = cell_faces;
            grid.face_cell_min = ranges.iter().map(|(a, _)| *a).collect();
            return grid;
        }
    }
}

/// A rigid triangle mesh in its body's local frame (coordinates in m): two-sided triangles with
/// welded vertices, edge and vertex adjacency and a uniform grid for queries. Cloning shares the
/// (immutable) mesh data.
#[derive(Clone)]
pub struct TriangleMesh {
    /// The mesh proper, shared between clones.
    data: Arc<MeshData>,
}

/// The data of a [`TriangleMesh`].
struct MeshData {
    /// Welded vertex positions, m.
    positions: Vec<DVec3>,
    /// Triangles, indexed as given to [`TriangleMesh::new`].
    faces: Vec<Face>,
    /// Mesh edges as (lower, higher) vertex index.
    edges: Vec<[u32; 2]>,
    /// CSR offsets into `edge_faces`, one per edge plus one.
    edge_face_start: Vec<u32>,
    /// Triangles sharing each edge, ascending.
    edge_faces: Vec<u32>,
    /// CSR offsets into `vertex_faces`, one per vertex plus one.
    vertex_face_start: Vec<u32>,
    /// Triangles sharing each vertex, ascending.
    vertex_faces: Vec<u32>,
    /// Lower corner of the bounding box, m.
    bbox_min: DVec3,
    /// Upper corner of the bounding box, m.
    bbox_max: DVec3,
    /// Round-off length of the mesh's coordinates, m: the snapping band of edges and vertices
    /// and part of the distance tie tolerance.
    round_off_m: f64,
    /// Triangle lists per cell.
    grid: Grid,
}

impl fmt::Debug for TriangleMesh {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let data = &self.data;
        f.debug_struct("TriangleMesh")
            .field("triangles", &data.faces.len())
            .field("vertices", &data.positions.len())
            .field("edges", &data.edges.len())
            .field("bbox_min", &data.bbox_min)
            .field("bbox_max", &data.bbox_max)
            .field("grid_dims", &data.grid.dims)
            .finish_non_exhaustive()
    }
}

/// Builds CSR lists `owner → faces` from `(owner, face)` pairs given in ascending face order.
fn csr(
    owner_count: usize,
    pairs: impl Iterator<Item = (u32, u32)> + Clone,
) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; owner_count + 1];
    for (owner, _) in pairs.clone() {
        start[owner as usize + 1] += 1;
    }
    for k in 1..start.len() {
        start[k] += start[k - 1];
    }
    let mut fill = start.clone();
    let mut items = vec![0u32; start[owner_count] as usize];
    for (owner, face) in pairs {
        items[fill[owner as usize] as usize] = face;
        fill[owner as usize] += 1;
    }
    (start, items)
}

impl TriangleMesh {
    /// Builds a mesh from triangles in the local frame (vertices in m; the vertex order sets
    /// each triangle's normal but both sides touch).
    ///
    /// Vertices closer than `1e-9` of the bounding-box diagonal (in every coordinate) are welded
    /// to build the adjacency. Fails, naming the triangle index, on an empty mesh, a non-finite
    /// vertex, or a degenerate (zero-area, after welding) triangle.
    pub fn new(triangles: Vec<[DVec3; 3]>) -> Result<Self, String> {
        if triangles.is_empty() {
            return Err("triangle mesh has no triangles".to_owned());
        }
        if triangles.len() > u32::MAX as usize / 3 {
            return Err(format!(
                "triangle mesh has {} triangles, more than supported",
                triangles.len()
            ));
        }
        for (index, tri) in triangles.iter().enumerate() {
            if let Some(k) = tri.iter().position(|v| !v.is_finite()) {
                return Err(format!(
                    "triangle {index}: vertex {k} is not finite: {}",
                    tri[k]
                ));
            }
        }
        let (raw_min, raw_max) = triangles.iter().flatten().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), v| (lo.min(*v), hi.max(*v)),
        );
        let diagonal_m = (raw_max - raw_min).length();
        if diagonal_m.is_nan() || diagonal_m <= 0.0 {
            return Err("triangle 0 is degenerate: all vertices of the mesh coincide".to_owned());
        }
        let weld_m = WELD_RELATIVE * diagonal_m;

        // Weld: each vertex joins an existing one within `weld_m` (max norm) in its own or a
        // neighbouring quantisation cell, or starts a new one. Two vertices in one cell are
        // within the tolerance, so a cell holds at most one.
        let mut positions: Vec<DVec3> = Vec::new();
        let mut by_key: HashMap<[i64; 3], u32> = HashMap::new();
        let mut face_vertices: Vec<[u32; 3]> = Vec::with_capacity(triangles.len());
        for tri in &triangles {
            let mut ids = [0u32; 3];
            for (id, v) in ids.iter_mut().zip(tri) {
                let q = ((*v - raw_min) / weld_m).round();
                let key = [q.x as i64, q.y as i64, q.z as i64];
                let mut found = by_key.get(&key).copied();
                if found.is_none() {
                    'search: for dz in -1..=1 {
                        for dy in -1..=1 {
                            for dx in -1..=1 {
                                let near = [key[0] + dx, key[1] + dy, key[2] + dz];
                                if let Some(&other) = by_key.get(&near) {
                                    if (positions[other as usize] - *v).abs().max_element()
                                        <= weld_m
                                    {
                                        found = Some(other);
                                        break 'search;
                                    }
                                }
                            }
                        }
                    }
                }
                *id = match found {
                    Some(other) => other,
                    None => {
                        let new = positions.len() as u32;
                        positions.push(*v);
                        by_key.insert(key, new);
                        new
                    }
                };
            }
            face_vertices.push(ids);
        }

        // Faces and edges.
        let mut faces = Vec::with_capacity(triangles.len());
        let mut edges: Vec<[u32; 2]> = Vec::new();
        let mut edge_ids: HashMap<[u32; 2], u32> = HashMap::new();
        for (index, ids) in face_vertices.iter().enumerate() {
            for (j, k) in [(0, 1), (1, 2), (2, 0)] {
                if ids[j] == ids[k] {
                    return Err(format!(
                        "triangle {index} is degenerate: its vertices {j} and {k} coincide \
                         (within the weld tolerance {weld_m:e} m): {:?}",
                        triangles[index]
                    ));
                }
            }
            let p = ids.map(|i| positions[i as usize]);
            let cross = (p[1] - p[0]).cross(p[2] - p[0]);
            let longest_m = (0..3)
                .map(|k| (p[(k + 1) % 3] - p[k]).length())
                .fold(0.0, f64::max);
            // |cross| = longest edge × height.
            if cross.length() <= MIN_HEIGHT_RELATIVE * longest_m * longest_m || cross.is_nan() {
                return Err(format!(
                    "triangle {index} is degenerate (zero area): {:?}",
                    triangles[index]
                ));
            }
            let normal = cross.normalize();
            let mut face_edges = [0u32; 3];
            let mut edge_inward = [DVec3::ZERO; 3];
            for k in 0..3 {
                let (a, b) = (ids[k], ids[(k + 1) % 3]);
                let key = [a.min(b), a.max(b)];
                face_edges[k] = *edge_ids.entry(key).or_insert_with(|| {
                    edges.push(key);
                    (edges.len() - 1) as u32
                });
                edge_inward[k] = normal.cross(p[(k + 1) % 3] - p[k]).normalize();
            }
            faces.push(Face {
                vertices: *ids,
                edges: face_edges,
                normal,
                edge_inward,
            });
        }

        let (edge_face_start, edge_faces) = csr(
            edges.len(),
            faces
                .iter()
                .enumerate()
                .flat_map(|(f, face)| face.edges.map(|e| (e, f as u32))),
        );
        let (vertex_face_start, vertex_faces) = csr(
            positions.len(),
            faces
                .iter()
                .enumerate()
                .flat_map(|(f, face)| face.vertices.map(|v| (v, f as u32))),
        );

        let (bbox_min, bbox_max) = positions.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), v| (lo.min(*v), hi.max(*v)),
        );
        let scale_m = (bbox_max - bbox_min)
            .length()
            .max(bbox_min.abs().max(bbox_max.abs()).max_element());
        let round_off_m = ROUND_OFF_ULPS * f64::EPSILON * scale_m;

        let boxes: Vec<(DVec3, DVec3)> = faces
            .iter()
            .map(|face: &Face| {
                let p = face.vertices.map(|i| positions[i as usize]);
                (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]))
            })
            .collect();
        let grid = Grid::build(bbox_min, bbox_max, &boxes);

        Ok(Self {
            data: Arc::new(MeshData {
                positions,
                faces,
                edges,
                edge_face_start,
                edge_faces,
                vertex_face_start,
                vertex_faces,
                bbox_min,
                bbox_max,
                round_off_m,
                grid,
            }),
        })
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.data.faces.len()
    }

    /// Number of vertices after welding.
    pub fn vertex_count(&self) -> usize {
        self.data.positions.len()
    }

    /// Axis-aligned bounding box (lower corner, upper corner) of the mesh, local frame, m.
    pub fn bounding_box(&self) -> (DVec3, DVec3) {
        (self.data.bbox_min, self.data.bbox_max)
    }

    /// A lower bound of the distance from `point` (local frame) to the mesh, m: the distance to
    /// the mesh's bounding box, 0 inside it.
    pub fn distance_bound(&self, point: DVec3) -> f64 {
        (self.data.bbox_min - point)
            .max(point - self.data.bbox_max)
            .max(DVec3::ZERO)
            .length()
    }

    /// Appends to `out` the touches of a sphere of `radius_m` centred at `centre` (local frame,
    /// m) with the mesh (both sides of every triangle), without double counting across
    /// neighbouring triangles (see the module notes); each touch's element is its triangle
    /// index. Does not allocate.
    pub fn touches(&self, centre: DVec3, radius_m: f64, out: &mut Touches) {
        self.data.touches_counted(centre, radius_m, out);
    }
}

impl MeshData {
    /// [`TriangleMesh::touches`], returning the number of triangles examined.
    fn touches_counted(&self, centre: DVec3, radius_m: f64, out: &mut Touches) -> usize {
        if radius_m.is_nan() || radius_m <= 0.0 || !centre.is_finite() {
            return 0;
        }
        let reach = DVec3::splat(radius_m);
        let (lo, hi) = (centre - reach, centre + reach);
        if hi.cmplt(self.bbox_min).any() || lo.cmpgt(self.bbox_max).any() {
            return 0;
        }
        let tolerance_m = TIE_RELATIVE_TO_RADIUS * radius_m + self.round_off_m;
        let near_vertex_m = NEAR_VERTEX_FACTOR * (radius_m * tolerance_m).sqrt();
        let grid = &self.grid;
        let (cmin, cmax) = (grid.cell_of(lo), grid.cell_of(hi));
        let mut examined = 0;
        for z in cmin[2]..=cmax[2] {
            for y in cmin[1]..=cmax[1] {
                for x in cmin[0]..=cmax[0] {
                    let cell = grid.index(x, y, z);
                    let list = &grid.cell_faces
                        [grid.cell_start[cell] as usize..grid.cell_start[cell + 1] as usize];
                    for &face in list {
                        // Examine a triangle only in the first query cell it is listed in.
                        let first = grid.face_cell_min[face as usize];
                        if x != first[0].max(cmin[0])
                            || y != first[1].max(cmin[1])
                            || z != first[2].max(cmin[2])
                        {
                            continue;
                        }
                        examined += 1;
                        self.touch_face(
                            face as usize,
                            centre,
                            radius_m,
                            tolerance_m,
                            near_vertex_m,
                            out,
                        );
                    }
                }
            }
        }
        examined
    }

    /// Pushes the touch of triangle `face`, if it touches and is not double counted.
    fn touch_face(
        &self,
        face: usize,
        centre: DVec3,
        radius_m: f64,
        tolerance_m: f64,
        near_vertex_m: f64,
        out: &mut Touches,
    ) {
        let tri = &self.faces[face];
        let height_m = tri
            .normal
            .dot(centre - self.positions[tri.vertices[0] as usize]);
        if height_m.abs() >= radius_m {
            return;
        }
        let closest = self.closest(face, centre);
        if closest.distance_m >= radius_m {
            return;
        }
        let (point, normal, distance_m) = if closest.feature == Feature::Face {
            self.face_geometry(face, centre)
        } else {
            let sharers = self.sharers(&closest, near_vertex_m);
            if !self.keeps(face, &closest, centre, tolerance_m, sharers) {
                return;
            }
            // Snapping makes a contact near a feature count as that feature's; its geometry is
            // the exact closest point among the triangles it was compared with, a face interior
            // preferred within the tolerance (over a flat region the distances of a face point
            // and a nearby edge point are equal to round-off).
            let mut nearest = self.exact_geometry(face, centre);
            let mut nearest_inside = nearest.3.then_some(nearest);
            for &other in sharers {
                let candidate = self.exact_geometry(other as usize, centre);
                if candidate.2 < nearest.2 {
                    nearest = candidate;
                }
                if candidate.3 && nearest_inside.is_none_or(|best| candidate.2 < best.2) {
                    nearest_inside = Some(candidate);
                }
            }
            let best = match nearest_inside {
                Some(inside) if inside.2 <= nearest.2 + tolerance_m => inside,
                _ => nearest,
            };
            (best.0, best.1, best.2)
        };
        out.push(WallTouch {
            element: face as u32,
            point,
            normal,
            overlap_m: radius_m - distance_m,
        });
    }

    /// Contact geometry of `centre` with the plane of triangle `face`: (point, unit normal
    /// towards the centre, distance in m).
    fn face_geometry(&self, face: usize, centre: DVec3) -> (DVec3, DVec3, f64) {
        let tri = &self.faces[face];
        let height_m = tri
            .normal
            .dot(centre - self.positions[tri.vertices[0] as usize]);
        let normal = if height_m >= 0.0 {
            tri.normal
        } else {
            -tri.normal
        };
        (centre - tri.normal * height_m, normal, height_m.abs())
    }

    /// Exact contact geometry of `centre` with triangle `face`, without snapping: (closest
    /// point, unit normal towards the centre, distance in m, whether the point is in the face
    /// interior). A projection inside the triangle to a few ulps of the coordinates counts as
    /// inside.
    fn exact_geometry(&self, face: usize, centre: DVec3) -> (DVec3, DVec3, f64, bool) {
        let tri = &self.faces[face];
        let p = tri.vertices.map(|i| self.positions[i as usize]);
        let slack_m = self.round_off_m * INSIDE_SLACK_OF_ROUND_OFF;
        if (0..3).all(|k| tri.edge_inward[k].dot(centre - p[k]) >= -slack_m) {
            let (point, normal, distance_m) = self.face_geometry(face, centre);
            return (point, normal, distance_m, true);
        }
        let projection = centre - tri.normal * tri.normal.dot(centre - p[0]);
        let mut best = p[0];
        let mut best_offset_m = f64::INFINITY;
        for k in 0..3 {
            let (a, b) = (p[k], p[(k + 1) % 3]);
            let along = b - a;
            let t = ((centre - a).dot(along) / along.length_squared()).clamp(0.0, 1.0);
            let point = a + along * t;
            let offset_m = point.distance(projection);
            if offset_m < best_offset_m {
                (best, best_offset_m) = (point, offset_m);
            }
        }
        let distance_m = centre.distance(best);
        if distance_m > 0.0 {
            (best, (centre - best) / distance_m, distance_m, false)
        } else {
            let (_, normal, _) = self.face_geometry(face, centre);
            (best, normal, 0.0, false)
        }
    }

    /// The triangles an edge or vertex contact is compared with: those sharing the edge, or
    /// the fan around the vertex, or (for an edge point within `near_vertex_m` of an end) the
    /// fan around that end, since there nearly the same point can be found on other edges of
    /// the fan. Empty for a face contact.
    fn sharers(&self, closest: &Closest, near_vertex_m: f64) -> &[u32] {
        let fan = |v: u32| {
            let v = v as usize;
            &self.vertex_faces
                [self.vertex_face_start[v] as usize..self.vertex_face_start[v + 1] as usize]
        };
        match closest.feature {
            Feature::Face => &[],
            Feature::Vertex(v) => fan(v),
            Feature::Edge(e) => {
                let [u, v] = self.edges[e as usize];
                let to_u_m = closest.point.distance(self.positions[u as usize]);
                let to_v_m = closest.point.distance(self.positions[v as usize]);
                if to_u_m.min(to_v_m) <= near_vertex_m {
                    fan(if to_u_m <= to_v_m { u } else { v })
                } else {
                    let e = e as usize;
                    &self.edge_faces
                        [self.edge_face_start[e] as usize..self.edge_face_start[e + 1] as usize]
                }
            }
        }
    }

    /// True when the edge or vertex contact `closest` of triangle `face` is kept: no other
    /// triangle of `sharers` beats it (see the module notes).
    fn keeps(
        &self,
        face: usize,
        closest: &Closest,
        centre: DVec3,
        tolerance_m: f64,
        sharers: &[u32],
    ) -> bool {
        let rank = closest.feature.rank();
        let mut own_offset_m = None;
        for &other in sharers {
            let other = other as usize;
            if other == face {
                continue;
            }
            let tri = &self.faces[other];
            let height_m = tri
                .normal
                .dot(centre - self.positions[tri.vertices[0] as usize]);
            if height_m.abs() > closest.distance_m + tolerance_m {
                continue;
            }
            let theirs = self.closest(other, centre);
            if theirs.distance_m < closest.distance_m - tolerance_m {
                return false;
            }
            if theirs.distance_m > closest.distance_m + tolerance_m {
                continue;
            }
            let their_rank = theirs.feature.rank();
            if their_rank != rank {
                if their_rank < rank {
                    return false;
                }
                continue;
            }
            // The same feature gives the same point (computed canonically): lowest index wins.
            if theirs.feature == closest.feature {
                if other < face {
                    return false;
                }
                continue;
            }
            let mine = *own_offset_m.get_or_insert_with(|| self.feature_offset(closest, centre));
            let their_offset_m = self.feature_offset(&theirs, centre);
            if their_offset_m < mine || (their_offset_m == mine && other < face) {
                return false;
            }
        }
        true
    }

    /// The in-plane offset of an edge or vertex contact: the least distance from the contact
    /// point to the projection of `centre` onto the plane of a triangle sharing its feature, m.
    /// It depends only on the feature and the centre, and orders, to first order, equally
    /// distant contacts at different points.
    fn feature_offset(&self, closest: &Closest, centre: DVec3) -> f64 {
        let faces = match closest.feature {
            Feature::Face => return 0.0,
            Feature::Edge(e) => {
                let e = e as usize;
                &self.edge_faces
                    [self.edge_face_start[e] as usize..self.edge_face_start[e + 1] as usize]
            }
            Feature::Vertex(v) => {
                let v = v as usize;
                &self.vertex_faces
                    [self.vertex_face_start[v] as usize..self.vertex_face_start[v + 1] as usize]
            }
        };
        faces
            .iter()
            .map(|&f| {
                let tri = &self.faces[f as usize];
                let height_m = tri
                    .normal
                    .dot(centre - self.positions[tri.vertices[0] as usize]);
                (centre - tri.normal * height_m).distance(closest.point)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Closest point of triangle `face` to `point`, with its feature.
    fn closest(&self, face: usize, point: DVec3) -> Closest {
        let tri = &self.faces[face];
        let p = tri.vertices.map(|i| self.positions[i as usize]);
        let height_m = tri.normal.dot(point - p[0]);
        let inside = (0..3).all(|k| tri.edge_inward[k].dot(point - p[k]) > self.round_off_m);
        let projection = point - tri.normal * height_m;
        if inside {
            return Closest {
                point: projection,
                distance_m: height_m.abs(),
                feature: Feature::Face,
            };
        }
        // The boundary point closest to the projection (in-plane distances keep the first-order
        // difference that the 3-D distances would round away).
        let mut best = self.edge_closest(tri.edges[0], point);
        let mut best_offset_m = best.0.distance(projection);
        for &edge in &tri.edges[1..] {
            let candidate = self.edge_closest(edge, point);
            let offset_m = candidate.0.distance(projection);
            if offset_m < best_offset_m {
                (best, best_offset_m) = (candidate, offset_m);
            }
        }
        Closest {
            point: best.0,
            distance_m: best.0.distance(point),
            feature: best.1,
        }
    }

    /// Closest point of mesh edge `edge` to `point`, snapped to an end within round-off, with
    /// its feature. Computed from the edge's lower vertex, so that every triangle sharing the
    /// edge gets the same bits.
    fn edge_closest(&self, edge: u32, point: DVec3) -> (DVec3, Feature) {
        let [u, v] = self.edges[edge as usize];
        let (a, b) = (self.positions[u as usize], self.positions[v as usize]);
        let along = b - a;
        let length_m = along.length();
        let t = (point - a).dot(along) / (length_m * length_m);
        if t * length_m <= self.round_off_m {
            (a, Feature::Vertex(u))
        } else if (1.0 - t) * length_m <= self.round_off_m {
            (b, Feature::Vertex(v))
        } else {
            (a + along * t, Feature::Edge(edge))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIGHT: f64 = 1e-12;

    fn v(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }

    fn touches_of(mesh: &TriangleMesh, centre: DVec3, radius_m: f64) -> Touches {
        let mut out = Touches::new();
        mesh.touches(centre, radius_m, &mut out);
        out
    }

    /// A flat `nx × ny` grid of unit squares in z = 0, two triangles each, diagonals alternating.
    fn flat_grid(nx: usize, ny: usize) -> Vec<[DVec3; 3]> {
        let mut tris = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = (i as f64, j as f64);
                let (a, b, c, d) = (
                    v(x, y, 0.0),
                    v(x + 1.0, y, 0.0),
                    v(x + 1.0, y + 1.0, 0.0),
                    v(x, y + 1.0, 0.0),
                );
                if (i + j) % 2 == 0 {
                    tris.push([a, b, c]);
                    tris.push([a, c, d]);
                } else {
                    tris.push([a, b, d]);
                    // Reversed winding: the normal points down; both sides touch anyway.
                    tris.push([b, d, c]);
                }
            }
        }
        tris
    }

    /// The 12 triangles of the cube [-1, 1]³.
    fn cube() -> Vec<[DVec3; 3]> {
        let c = |i: usize| {
            v(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            )
        };
        let quads = [
            [0, 1, 3, 2],
            [4, 6, 7, 5],
            [0, 4, 5, 1],
            [2, 3, 7, 6],
            [0, 2, 6, 4],
            [1, 5, 7, 3],
        ];
        quads
            .iter()
            .flat_map(|q| [[c(q[0]), c(q[1]), c(q[2])], [c(q[0]), c(q[2]), c(q[3])]])
            .collect()
    }

    fn assert_close(a: DVec3, b: DVec3, what: &str) {
        assert!((a - b).abs().max_element() <= TIGHT, "{what}: {a} vs {b}");
    }

    /// Checks that every centre over a flat mesh in z = 0 has exactly the analytic plane's touch.
    fn check_flat(mesh: &TriangleMesh, xy: &[(f64, f64)]) {
        let radius_m = 0.5;
        for &(x, y) in xy {
            for z in [0.45, 0.3, 0.2, 0.05, 1e-9, -1e-9, -0.05, -0.2, -0.3, -0.45] {
                let centre = v(x, y, z);
                let out = touches_of(mesh, centre, radius_m);
                assert_eq!(out.len(), 1, "centre {centre}: {:?}", out.as_slice());
                let t = out.as_slice()[0];
                let what = format!("centre {centre}");
                assert!(
                    (t.overlap_m - (radius_m - z.abs())).abs() <= TIGHT,
                    "{what}: {t:?}"
                );
                assert_close(t.normal, v(0.0, 0.0, z.signum()), &what);
                assert_close(t.point, v(x, y, 0.0), &what);
            }
        }
    }

    /// Lattice positions of an `n × n` unit grid, their edge midpoints and points near them.
    fn probe_positions(n: usize) -> Vec<(f64, f64)> {
        let mut xy = Vec::new();
        let offsets = [
            0.0, 1e-15, -1e-15, 1e-13, -1e-13, 1e-12, -1e-12, 1e-9, -1e-9, 1e-6, -1e-6, 1e-3, -1e-3,
        ];
        let anchors: Vec<(f64, f64)> = (0..=2 * n)
            .flat_map(|i| (0..=2 * n).map(move |j| (i as f64 * 0.5, j as f64 * 0.5)))
            .collect();
        let nf = n as f64;
        for &(ax, ay) in &anchors {
            for &dx in &offsets {
                for &dy in &[0.0, dx, -dx] {
                    let (x, y) = (ax + dx, ay + dy);
                    if (0.0..=nf).contains(&x) && (0.0..=nf).contains(&y) {
                        xy.push((x, y));
                    }
                }
            }
        }
        // Deterministic pseudo-random points.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        for _ in 0..300 {
            xy.push((uniform(&mut state) * nf, uniform(&mut state) * nf));
        }
        xy
    }

    #[test]
    fn closest_point_face_edge_vertex() {
        let mesh = TriangleMesh::new(vec![[v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0)]])
            .expect("mesh");
        let c = mesh.data.closest(0, v(0.25, 0.25, 0.3));
        assert_eq!(c.feature, Feature::Face);
        assert_eq!(c.point, v(0.25, 0.25, 0.0));
        assert_eq!(c.distance_m, 0.3);

        let c = mesh.data.closest(0, v(0.5, -0.2, 0.1));
        assert!(matches!(c.feature, Feature::Edge(_)));
        assert_eq!(c.point, v(0.5, 0.0, 0.0));
        assert!((c.distance_m - 0.05f64.sqrt()).abs() <= TIGHT);

        let c = mesh.data.closest(0, v(0.8, 0.8, -0.1));
        assert!(matches!(c.feature, Feature::Edge(_)));
        assert_close(c.point, v(0.5, 0.5, 0.0), "hypotenuse");

        let c = mesh.data.closest(0, v(-0.1, -0.2, 0.2));
        assert!(matches!(c.feature, Feature::Vertex(_)));
        assert_eq!(c.point, DVec3::ZERO);
        assert!((c.distance_m - 0.09f64.sqrt()).abs() <= TIGHT);

        let c = mesh.data.closest(0, v(1.5, -0.5, 0.0));
        assert_eq!(c.feature, Feature::Vertex(1));
        assert_eq!(c.point, v(1.0, 0.0, 0.0));

        // The touches agree.
        let out = touches_of(&mesh, v(0.5, -0.2, 0.1), 0.3);
        assert_eq!(out.len(), 1);
        let t = out.as_slice()[0];
        assert_eq!(t.element, 0);
        assert!((t.overlap_m - (0.3 - 0.05f64.sqrt())).abs() <= TIGHT);
        assert_close(t.normal, v(0.0, -0.2, 0.1) / 0.05f64.sqrt(), "edge normal");
        let out = touches_of(&mesh, v(-0.1, -0.2, 0.2), 0.31);
        assert_eq!(out.len(), 1);
        assert_close(
            out.as_slice()[0].normal,
            v(-0.1, -0.2, 0.2) / 0.09f64.sqrt(),
            "vertex",
        );
        assert!(touches_of(&mesh, v(-0.1, -0.2, 0.2), 0.29).is_empty());
    }

    #[test]
    fn two_sided() {
        let mesh = TriangleMesh::new(vec![[v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0)]])
            .expect("mesh");
        for z in [0.1, -0.1] {
            let out = touches_of(&mesh, v(0.2, 0.2, z), 0.25);
            assert_eq!(out.len(), 1);
            let t = out.as_slice()[0];
            assert_close(t.normal, v(0.0, 0.0, z.signum()), "normal");
            assert!((t.overlap_m - 0.15).abs() <= TIGHT);
        }
        // Centre on the plane: overlap is the radius.
        let out = touches_of(&mesh, v(0.2, 0.2, 0.0), 0.25);
        assert_eq!(out.len(), 1);
        assert!((out.as_slice()[0].overlap_m - 0.25).abs() <= TIGHT);
    }

    #[test]
    fn flat_square_of_two_triangles_matches_plane() {
        let mesh = TriangleMesh::new(flat_grid(1, 1)).expect("mesh");
        assert_eq!(mesh.triangle_count(), 2);
        assert_eq!(mesh.vertex_count(), 4);
        check_flat(&mesh, &probe_positions(1));
    }

    #[test]
    fn flat_grid_of_32_triangles_matches_plane() {
        let mesh = TriangleMesh::new(flat_grid(4, 4)).expect("mesh");
        assert_eq!(mesh.triangle_count(), 32);
        assert_eq!(mesh.vertex_count(), 25);
        check_flat(&mesh, &probe_positions(4));
    }

    #[test]
    fn flat_grid_far_from_origin_matches_plane() {
        let shift = v(1000.0, -2000.0, 0.0);
        let tris: Vec<[DVec3; 3]> = flat_grid(4, 4)
            .into_iter()
            .map(|t| t.map(|p| p + shift))
            .collect();
        let mesh = TriangleMesh::new(tris).expect("mesh");
        let xy: Vec<(f64, f64)> = probe_positions(4)
            .into_iter()
            .map(|(x, y)| (x + shift.x, y + shift.y))
            .collect();
        check_flat(&mesh, &xy);
    }

    /// A deterministic xorshift generator of uniform numbers in [0, 1).
    fn uniform(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn irregular_flat_mesh_matches_plane_near_every_feature() {
        // A 6 × 6 grid with interior vertices jittered in the plane and random diagonals: fans
        // of uneven, narrow and wide angles.
        let n = 6;
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut grid = vec![DVec3::ZERO; (n + 1) * (n + 1)];
        for j in 0..=n {
            for i in 0..=n {
                let interior = i > 0 && i < n && j > 0 && j < n;
                let (dx, dy) = if interior {
                    (
                        0.6 * uniform(&mut state) - 0.3,
                        0.6 * uniform(&mut state) - 0.3,
                    )
                } else {
                    (0.0, 0.0)
                };
                grid[j * (n + 1) + i] = v(i as f64 + dx, j as f64 + dy, 0.0);
            }
        }
        let at = |i: usize, j: usize| grid[j * (n + 1) + i];
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                if uniform(&mut state) < 0.5 {
                    tris.extend([[a, b, c], [a, c, d]]);
                } else {
                    tris.extend([[a, b, d], [b, c, d]]);
                }
            }
        }
        let mesh = TriangleMesh::new(tris.clone()).expect("mesh");
        // Probe around every vertex and every edge midpoint, in random directions, at distances
        // from 1e-16 to 1e-2 m.
        let mut anchors: Vec<DVec3> = grid.clone();
        for t in &tris {
            for k in 0..3 {
                anchors.push(0.5 * (t[k] + t[(k + 1) % 3]));
            }
        }
        let mut xy = Vec::new();
        for anchor in anchors {
            xy.push((anchor.x, anchor.y));
            for exponent in 2..=16 {
                let angle = std::f64::consts::TAU * uniform(&mut state);
                let r = 10f64.powi(-exponent);
                let (x, y) = (anchor.x + r * angle.cos(), anchor.y + r * angle.sin());
                if (0.0..=n as f64).contains(&x) && (0.0..=n as f64).contains(&y) {
                    xy.push((x, y));
                }
            }
        }
        check_flat(&mesh, &xy);
    }

    #[test]
    fn nearly_coincident_vertices_are_welded() {
        // The second triangle's copies of the shared edge are off by 1e-12 m.
        let e = 1e-12;
        let tris = vec![
            [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(1.0, 1.0, 0.0)],
            [v(e, -e, 0.0), v(1.0 - e, 1.0 + e, 0.0), v(0.0, 1.0, 0.0)],
        ];
        let mesh = TriangleMesh::new(tris).expect("mesh");
        assert_eq!(mesh.vertex_count(), 4);
        let out = touches_of(&mesh, v(0.5, 0.5, 0.2), 0.5);
        assert_eq!(out.len(), 1);
        assert!((out.as_slice()[0].overlap_m - 0.3).abs() <= TIGHT);
    }

    /// Two unit-wide faces meeting along the x axis at a right angle: the ridge z = -|y|.
    fn ridge() -> Vec<[DVec3; 3]> {
        let (a, b) = (v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0));
        let (c, d) = (v(2.0, 1.0, -1.0), v(0.0, 1.0, -1.0));
        let (e, f) = (v(2.0, -1.0, -1.0), v(0.0, -1.0, -1.0));
        vec![[a, b, c], [a, c, d], [b, a, f], [b, f, e]]
    }

    #[test]
    fn convex_ridge_gives_one_edge_touch() {
        let mesh = TriangleMesh::new(ridge()).expect("mesh");
        let radius_m = 0.5;
        for (x, y, z) in [
            (1.0, 0.0, 0.3),
            (0.5, 0.1, 0.3),
            (1.7, -0.2, 0.25),
            (2.0, 0.0, 0.4),
            (1.0, 0.0, 1e-6),
        ] {
            let centre = v(x, y, z);
            let out = touches_of(&mesh, centre, radius_m);
            assert_eq!(out.len(), 1, "centre {centre}: {:?}", out.as_slice());
            let t = out.as_slice()[0];
            let what = format!("centre {centre}");
            let r = (y * y + z * z).sqrt();
            assert_close(t.point, v(x, 0.0, 0.0), &what);
            assert_close(t.normal, v(0.0, y, z) / r, &what);
            assert!((t.overlap_m - (radius_m - r)).abs() <= TIGHT, "{what}");
        }
        // In a face's region: one face touch with that face's normal.
        let centre = v(1.0, 0.5, -0.3);
        let out = touches_of(&mesh, centre, radius_m);
        assert_eq!(out.len(), 1);
        let t = out.as_slice()[0];
        let n = v(0.0, 1.0, 1.0) / 2f64.sqrt();
        assert_close(t.normal, n, "face normal");
        assert!((t.overlap_m - (radius_m - centre.dot(n))).abs() <= TIGHT);
    }

    #[test]
    fn concave_corner_gives_two_face_touches() {
        // The floor z = 0 (y ≥ 0) and the wall y = 0 (z ≥ 0).
        let (a, b) = (v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0));
        let tris = vec![
            [a, b, v(2.0, 1.0, 0.0)],
            [a, v(2.0, 1.0, 0.0), v(0.0, 1.0, 0.0)],
            [a, b, v(2.0, 0.0, 1.0)],
            [a, v(2.0, 0.0, 1.0), v(0.0, 0.0, 1.0)],
        ];
        let mesh = TriangleMesh::new(tris).expect("mesh");
        for (centre, radius_m) in [
            (v(1.0, 0.3, 0.2), 0.4),
            (v(1.5, 0.1, 0.1), 0.3),
            (v(1.0, 0.5, 0.5), 0.6),
        ] {
            let out = touches_of(&mesh, centre, radius_m);
            assert_eq!(out.len(), 2, "centre {centre}: {:?}", out.as_slice());
            let mut seen = [false; 2];
            for t in out.as_slice() {
                let (axis, height) = if t.normal.z > 0.5 {
                    (0, centre.z)
                } else {
                    (1, centre.y)
                };
                seen[axis] = true;
                let n = if axis == 0 { DVec3::Z } else { DVec3::Y };
                assert_close(t.normal, n, "normal");
                assert!((t.overlap_m - (radius_m - height)).abs() <= TIGHT);
            }
            assert_eq!(seen, [true, true]);
        }
    }

    #[test]
    fn cube_corner_edge_and_face() {
        let mesh = TriangleMesh::new(cube()).expect("mesh");
        assert_eq!(mesh.triangle_count(), 12);
        assert_eq!(mesh.vertex_count(), 8);
        assert_eq!(mesh.bounding_box(), (DVec3::splat(-1.0), DVec3::splat(1.0)));
        let radius_m = 0.4;
        // Every corner, from outside along the diagonal.
        for i in 0..8 {
            let corner = v(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            for offset in [v(0.2, 0.2, 0.2), v(0.1, 0.2, 0.25)] {
                let centre = corner + offset * corner;
                let out = touches_of(&mesh, centre, radius_m);
                assert_eq!(out.len(), 1, "centre {centre}: {:?}", out.as_slice());
                let t = out.as_slice()[0];
                let what = format!("centre {centre}");
                assert_close(t.point, corner, &what);
                assert_close(t.normal, (offset * corner).normalize(), &what);
                assert!(
                    (t.overlap_m - (radius_m - offset.length())).abs() <= TIGHT,
                    "{what}"
                );
                assert!(mesh.data.closest(t.element as usize, centre).feature.rank() == 2);
            }
        }
        // Over an edge of the cube, and over a face's diagonal.
        let centre = v(0.3, 1.2, 1.1);
        let out = touches_of(&mesh, centre, radius_m);
        assert_eq!(out.len(), 1);
        let d = v(0.0, 0.2, 0.1);
        assert_close(out.as_slice()[0].normal, d.normalize(), "cube edge");
        assert!((out.as_slice()[0].overlap_m - (radius_m - d.length())).abs() <= TIGHT);
        for centre in [v(0.0, 0.0, 1.25), v(0.3, 0.3, -1.25), v(-0.5, 1.25, 0.5)] {
            let out = touches_of(&mesh, centre, radius_m);
            assert_eq!(out.len(), 1, "centre {centre}");
            assert!((out.as_slice()[0].overlap_m - 0.15).abs() <= TIGHT);
        }
        // Inside the cube near a face (two-sided): one touch, normal inward.
        let out = touches_of(&mesh, v(0.2, 0.1, 0.8), radius_m);
        assert_eq!(out.len(), 1);
        assert_close(out.as_slice()[0].normal, -DVec3::Z, "inside");
    }

    /// The cube [-1, 1]³ with every face split into `k × k` squares of two triangles.
    fn subdivided_cube(k: usize) -> Vec<[DVec3; 3]> {
        let mut tris = Vec::new();
        for axis in 0..3 {
            for side in [-1.0, 1.0] {
                let point = |i: usize, j: usize| {
                    let (s, t) = (
                        -1.0 + 2.0 * i as f64 / k as f64,
                        -1.0 + 2.0 * j as f64 / k as f64,
                    );
                    let mut p = [0.0; 3];
                    p[axis] = side;
                    p[(axis + 1) % 3] = s;
                    p[(axis + 2) % 3] = t;
                    DVec3::from_array(p)
                };
                for i in 0..k {
                    for j in 0..k {
                        let (a, b) = (point(i, j), point(i + 1, j));
                        let (c, d) = (point(i + 1, j + 1), point(i, j + 1));
                        if (i + j) % 2 == 0 {
                            tris.extend([[a, b, c], [a, c, d]]);
                        } else {
                            tris.extend([[a, b, d], [b, c, d]]);
                        }
                    }
                }
            }
        }
        tris
    }

    #[test]
    fn convex_polyhedron_has_one_touch_with_exact_distance() {
        // Outside a convex body the closest point is unique: exactly one touch, whose overlap and
        // normal are those of the analytic box, near faces, internal edges, cube edges, corners.
        let mesh = TriangleMesh::new(subdivided_cube(3)).expect("mesh");
        assert_eq!(mesh.vertex_count(), 56);
        let radius_m = 0.3;
        let mut state = 0x1234_5678_9abc_def1_u64;
        let mut centres = Vec::new();
        let lattice = [-1.0, -1.0 / 3.0, 1.0 / 3.0, 1.0];
        for &x in &lattice {
            for &y in &lattice {
                for &z in &lattice {
                    let p = v(x, y, z);
                    if p.abs().max_element() == 1.0 {
                        centres.push(p);
                    }
                }
            }
        }
        let surface_points = centres.len();
        for _ in 0..2000 {
            centres.push(v(
                4.0 * uniform(&mut state) - 2.0,
                4.0 * uniform(&mut state) - 2.0,
                4.0 * uniform(&mut state) - 2.0,
            ));
        }
        let mut checked = 0;
        for (index, base) in centres.iter().enumerate() {
            let offsets: Vec<DVec3> = if index < surface_points {
                // Lattice points on the surface: push outwards along random directions.
                (0..20)
                    .map(|_| {
                        let d = v(
                            uniform(&mut state) - 0.5,
                            uniform(&mut state) - 0.5,
                            uniform(&mut state) - 0.5,
                        );
                        d * 10f64.powi(-(uniform(&mut state) * 12.0) as i32 - 1)
                    })
                    .collect()
            } else {
                vec![DVec3::ZERO]
            };
            for offset in offsets {
                let centre = *base + offset;
                let nearest = centre.clamp(DVec3::splat(-1.0), DVec3::splat(1.0));
                let distance_m = centre.distance(nearest);
                if distance_m == 0.0 || distance_m >= radius_m {
                    continue;
                }
                let out = touches_of(&mesh, centre, radius_m);
                assert_eq!(out.len(), 1, "centre {centre}: {:?}", out.as_slice());
                let t = out.as_slice()[0];
                let what = format!("centre {centre}");
                assert!(
                    (t.overlap_m - (radius_m - distance_m)).abs() <= TIGHT,
                    "{what}"
                );
                // The direction of a tiny distance carries the round-off of the point.
                assert!(
                    (t.normal - (centre - nearest) / distance_m).length()
                        <= TIGHT + 1e-14 / distance_m,
                    "{what}: {t:?}"
                );
                checked += 1;
            }
        }
        assert!(checked > 500, "{checked}");
    }

    /// A UV sphere of radius 1 m: `around` meridians, `rings` latitude bands, pole fans. Its
    /// quads are planar, so the mesh is convex with flat diagonal edges.
    fn uv_sphere(around: usize, rings: usize) -> Vec<[DVec3; 3]> {
        let point = |i: usize, j: usize| {
            let (theta, phi) = (
                std::f64::consts::PI * j as f64 / rings as f64,
                std::f64::consts::TAU * (i % around) as f64 / around as f64,
            );
            v(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            )
        };
        let mut tris = Vec::new();
        for i in 0..around {
            tris.push([point(0, 0), point(i, 1), point(i + 1, 1)]);
            tris.push([
                point(0, rings),
                point(i + 1, rings - 1),
                point(i, rings - 1),
            ]);
            for j in 1..rings - 1 {
                let (a, b) = (point(i, j), point(i + 1, j));
                let (c, d) = (point(i + 1, j + 1), point(i, j + 1));
                if (i + j) % 2 == 0 {
                    tris.extend([[a, d, c], [a, c, b]]);
                } else {
                    tris.extend([[a, d, b], [b, d, c]]);
                }
            }
        }
        tris
    }

    #[test]
    fn convex_sphere_mesh_matches_brute_force() {
        let tris = uv_sphere(20, 10);
        let mesh = TriangleMesh::new(tris).expect("mesh");
        assert_eq!(mesh.vertex_count(), 20 * 9 + 2);
        let radius_m = 0.3;
        let mut state = 0x0bad_cafe_dead_beef_u64;
        let mut centres = Vec::new();
        // Near every vertex and edge midpoint, pushed out along random directions.
        let mut anchors = mesh.data.positions.clone();
        for &[u, w] in &mesh.data.edges {
            anchors.push(0.5 * (mesh.data.positions[u as usize] + mesh.data.positions[w as usize]));
        }
        for anchor in anchors {
            for _ in 0..10 {
                let d = v(
                    uniform(&mut state) - 0.5,
                    uniform(&mut state) - 0.5,
                    uniform(&mut state) - 0.5,
                );
                let scale = 10f64.powi(-(uniform(&mut state) * 15.0) as i32);
                centres.push(anchor * (1.0 + 0.2 * uniform(&mut state) * scale) + d * scale);
            }
        }
        for _ in 0..5000 {
            let d = v(
                uniform(&mut state) - 0.5,
                uniform(&mut state) - 0.5,
                uniform(&mut state) - 0.5,
            );
            centres.push(d.normalize() * (1.0 + 0.3 * uniform(&mut state)));
        }
        let mut checked = 0;
        for centre in centres {
            let (nearest, distance_m) = (0..mesh.triangle_count())
                .map(|f| mesh.data.exact_geometry(f, centre))
                .fold((DVec3::ZERO, f64::INFINITY), |best, g| {
                    if g.2 < best.1 {
                        (g.0, g.2)
                    } else {
                        best
                    }
                });
            let outside = (0..mesh.triangle_count()).any(|f| {
                let tri = &mesh.data.faces[f];
                tri.normal
                    .dot(centre - mesh.data.positions[tri.vertices[0] as usize])
                    > 0.0
            });
            if !outside || distance_m >= radius_m || distance_m < 1e-13 {
                continue;
            }
            let out = touches_of(&mesh, centre, radius_m);
            assert_eq!(out.len(), 1, "centre {centre}: {:?}", out.as_slice());
            let t = out.as_slice()[0];
            let what = format!("centre {centre}: {t:?}");
            assert!(
                (t.overlap_m - (radius_m - distance_m)).abs() <= TIGHT,
                "{what}"
            );
            assert!((t.point - nearest).length() <= 1e-9, "{what}");
            assert!(t.normal.dot(centre - t.point) > 0.0, "{what}");
            checked += 1;
        }
        assert!(checked > 3000, "{checked}");
    }

    #[test]
    fn distance_bound_is_a_lower_bound() {
        let mesh = TriangleMesh::new(cube()).expect("mesh");
        assert_eq!(mesh.distance_bound(v(0.0, 0.0, 0.0)), 0.0);
        assert_eq!(mesh.distance_bound(v(3.0, 0.0, 0.0)), 2.0);
        assert!((mesh.distance_bound(v(2.0, 2.0, 1.0)) - 2f64.sqrt()).abs() <= TIGHT);
        // Far away: no touch, nothing examined.
        let mut out = Touches::new();
        assert_eq!(
            mesh.data.touches_counted(v(5.0, 0.0, 0.0), 1.0, &mut out),
            0
        );
        assert!(out.is_empty());
    }

    #[test]
    fn construction_errors_name_the_triangle() {
        assert!(TriangleMesh::new(Vec::new()).is_err());
        let good = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0)];
        let repeated = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(1.0, 0.0, 0.0)];
        let err = TriangleMesh::new(vec![good, good, repeated]).expect_err("repeated vertex");
        assert!(err.contains("triangle 2"), "{err}");
        let collinear = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(2.0, 0.0, 0.0)];
        let err = TriangleMesh::new(vec![good, collinear]).expect_err("collinear");
        assert!(err.contains("triangle 1"), "{err}");
        assert!(err.contains("zero area"), "{err}");
        let nan = [v(0.0, f64::NAN, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0)];
        let err = TriangleMesh::new(vec![good, nan]).expect_err("NaN");
        assert!(err.contains("triangle 1"), "{err}");
    }

    /// A closed cylinder surface of radius 1 m along z, `around × along` quads.
    fn cylinder(around: usize, along: usize, length_m: f64) -> Vec<[DVec3; 3]> {
        let point = |i: usize, j: usize| {
            let angle = std::f64::consts::TAU * (i % around) as f64 / around as f64;
            v(angle.cos(), angle.sin(), length_m * j as f64 / along as f64)
        };
        let mut tris = Vec::new();
        for j in 0..along {
            for i in 0..around {
                let (a, b, c, d) = (
                    point(i, j),
                    point(i + 1, j),
                    point(i + 1, j + 1),
                    point(i, j + 1),
                );
                tris.push([a, b, c]);
                tris.push([a, c, d]);
            }
        }
        tris
    }

    #[test]
    fn large_mesh_query_examines_only_nearby_triangles() {
        let mesh = TriangleMesh::new(cylinder(100, 50, 5.0)).expect("mesh");
        assert_eq!(mesh.triangle_count(), 10_000);
        assert_eq!(mesh.vertex_count(), 100 * 51);
        // Triangles are about 0.063 m × 0.1 m; a sphere of 0.05 m inside, against the wall.
        let radius_m = 0.05;
        let mut total = 0;
        let mut state = 7u64;
        for k in 0..1000 {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            let angle = (state >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU;
            let z = 0.2 + 4.6 * (k as f64 / 1000.0);
            let centre = v(0.97 * angle.cos(), 0.97 * angle.sin(), z);
            let mut out = Touches::new();
            let examined = mesh.data.touches_counted(centre, radius_m, &mut out);
            assert!(examined <= 100, "examined {examined}");
            assert!(!out.is_empty(), "no touch at {centre}");
            for t in out.as_slice() {
                assert!(t.overlap_m > 0.0 && t.overlap_m < 0.03);
            }
            total += examined;
        }
        assert!(
            total <= 50 * 1000,
            "mean examined {}",
            total as f64 / 1000.0
        );
        // The whole query loop stays fast (loosely: 10^5 queries well under a few seconds).
        let start = std::time::Instant::now();
        let mut out = Touches::new();
        let mut count = 0usize;
        for k in 0..100_000 {
            let angle = k as f64 * 0.001;
            out.clear();
            mesh.touches(
                v(0.97 * angle.cos(), 0.97 * angle.sin(), 2.5),
                radius_m,
                &mut out,
            );
            count += out.len();
        }
        assert!(count >= 100_000);
        assert!(start.elapsed().as_secs_f64() < 5.0, "{:?}", start.elapsed());
    }
}
