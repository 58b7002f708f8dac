//! Small helpers that build Foxglove scene messages for [`Recorder::write_scene`]
//! (lengths in m, colours as RGBA in 0..=1).
//!
//! ```
//! use hpgr_bridge::record::scene;
//!
//! let roll = scene::entity("floating_roll", "floating_roll_body", true).with_cylinder(
//!     scene::cylinder(scene::identity(), 1.4, 0.8, scene::color(0.6, 0.6, 0.65, 1.0)),
//! );
//! let update = scene::update(vec![roll.build()]);
//! assert_eq!(update.entities[0].cylinders.len(), 1);
//! ```
//!
//! [`Recorder::write_scene`]: super::Recorder::write_scene

use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, Point3, Pose, SceneEntity, SceneUpdate,
    TriangleListPrimitive, Vector3,
};

use super::writer::{quaternion, vector3};

/// A pose: position in m and orientation as a unit quaternion (x, y, z, w).
pub fn pose(translation_m: [f64; 3], rotation_xyzw: [f64; 4]) -> Pose {
    Pose {
        position: Some(vector3(translation_m)),
        orientation: Some(quaternion(rotation_xyzw)),
    }
}

/// The identity pose (at the frame's origin, not rotated).
pub fn identity() -> Pose {
    pose([0.0; 3], [0.0, 0.0, 0.0, 1.0])
}

/// A colour, red, green, blue and alpha (opacity) in 0..=1.
pub fn color(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// A box centred at `pose`, edge lengths `size_m` (x, y, z) in m.
pub fn cube(pose: Pose, size_m: [f64; 3], color: Color) -> CubePrimitive {
    CubePrimitive {
        pose: Some(pose),
        size: Some(vector3(size_m)),
        color: Some(color),
    }
}

/// A circular cylinder centred at `pose` with its axis along the pose's z axis: diameter and
/// length in m.
pub fn cylinder(pose: Pose, diameter_m: f64, length_m: f64, color: Color) -> CylinderPrimitive {
    CylinderPrimitive {
        pose: Some(pose),
        size: Some(Vector3 {
            x: diameter_m,
            y: diameter_m,
            z: length_m,
        }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(color),
    }
}

/// A triangle mesh: vertices in m (relative to `pose`) and, if not empty, indices into them, three
/// per triangle (empty: the vertices taken three by three).
pub fn triangles(
    pose: Pose,
    vertices_m: &[[f64; 3]],
    indices: &[u32],
    color: Color,
) -> TriangleListPrimitive {
    TriangleListPrimitive {
        pose: Some(pose),
        points: vertices_m
            .iter()
            .map(|v| Point3 {
                x: v[0],
                y: v[1],
                z: v[2],
            })
            .collect(),
        color: Some(color),
        colors: Vec::new(),
        indices: indices.to_vec(),
    }
}

/// Starts a scene entity `id` drawn in frame `frame_id`. With `frame_locked` it follows that frame
/// as the frame moves (through `/tf`); without, it stays where it was drawn.
pub fn entity(frame_id: &str, id: &str, frame_locked: bool) -> EntityBuilder {
    EntityBuilder(SceneEntity {
        frame_id: frame_id.to_string(),
        id: id.to_string(),
        frame_locked,
        ..Default::default()
    })
}

/// Builds a [`SceneEntity`] primitive by primitive (see [`entity`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EntityBuilder(SceneEntity);

impl EntityBuilder {
    /// Adds a box.
    pub fn with_cube(mut self, cube: CubePrimitive) -> Self {
        self.0.cubes.push(cube);
        self
    }

    /// Adds a cylinder.
    pub fn with_cylinder(mut self, cylinder: CylinderPrimitive) -> Self {
        self.0.cylinders.push(cylinder);
        self
    }

    /// Adds a triangle mesh.
    pub fn with_triangles(mut self, triangles: TriangleListPrimitive) -> Self {
        self.0.triangles.push(triangles);
        self
    }

    /// The entity (its timestamp is left empty: [`Recorder::write_scene`] sets it to the log
    /// time).
    ///
    /// [`Recorder::write_scene`]: super::Recorder::write_scene
    pub fn build(self) -> SceneEntity {
        self.0
    }
}

/// A scene update that adds or replaces `entities` (entities are matched by id).
pub fn update(entities: Vec<SceneEntity>) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}
