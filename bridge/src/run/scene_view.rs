//! The scene's walls as Foxglove scene entities (`/scene`), each in its body's frame so that
//! `/tf` moves it.

use glam::{DQuat, DVec3};
use hpgr_dem::{Dem, WallShape};

use crate::record::foxglove_messages::{SceneEntity, SceneUpdate};
use crate::record::scene::{color, cube, cylinder, entity, identity, pose, triangles, update};

/// Side of the square drawn for an infinite plane, m.
const PLANE_SIZE_M: f64 = 1.0;

fn quaternion_xyzw(q: DQuat) -> [f64; 4] {
    [q.x, q.y, q.z, q.w]
}

/// One entity per wall of `dem`, in the frame of its body.
pub fn scene_update(dem: &Dem) -> SceneUpdate {
    let names = dem.body_names();
    let steel = color(0.55, 0.58, 0.62, 0.6);
    let entities: Vec<SceneEntity> = dem
        .walls()
        .iter()
        .map(|w| {
            let e = entity(&names[w.body], &w.name, true);
            match &w.shape {
                WallShape::Plane(p) => {
                    // A thin square in the plane, centred on its point.
                    let q = DQuat::from_rotation_arc(DVec3::Z, p.normal());
                    e.with_cube(cube(
                        pose(p.point().to_array(), quaternion_xyzw(q)),
                        [PLANE_SIZE_M, PLANE_SIZE_M, 1e-3],
                        steel,
                    ))
                }
                WallShape::Polygon(p) => {
                    let v: Vec<[f64; 3]> = p.vertices().iter().map(|v| v.to_array()).collect();
                    let indices: Vec<u32> = (1..v.len().saturating_sub(1) as u32)
                        .flat_map(|k| [0, k, k + 1])
                        .collect();
                    e.with_triangles(triangles(identity(), &v, &indices, steel))
                }
                WallShape::Roll(r) => {
                    // Foxglove's cylinder axis is z; the roll's is local y.
                    let q = DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
                    let centre = [0.0, 0.5 * (r.y_min_m() + r.y_max_m()), 0.0];
                    e.with_cylinder(cylinder(
                        pose(centre, quaternion_xyzw(q)),
                        2.0 * r.max_radius_m(),
                        r.y_max_m() - r.y_min_m(),
                        steel,
                    ))
                }
                WallShape::Flange(f) => {
                    let q = DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
                    e.with_cylinder(cylinder(
                        pose([0.0, f.y_m(), 0.0], quaternion_xyzw(q)),
                        2.0 * f.outer_radius_m(),
                        1e-3,
                        steel,
                    ))
                }
                WallShape::Mesh(m) => {
                    // Its bounding box: the recording stays small.
                    let (lo, hi) = m.bounding_box();
                    e.with_cube(cube(
                        pose((0.5 * (lo + hi)).to_array(), [0.0, 0.0, 0.0, 1.0]),
                        (hi - lo).to_array(),
                        steel,
                    ))
                }
            }
            .build()
        })
        .collect();
    update(entities)
}
