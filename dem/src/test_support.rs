//! Scenes shared by the crate's unit tests.

use glam::DVec3;

use crate::wall::Plane;
use crate::{
    BodySpec, BodyState, Dem, DemConfig, Interaction, Material, MaterialTable, Wall, WallShape,
};

/// A solver with one soft glass material (E = 10 MPa, e = 0.5, μ = 0.3), a floor plane z = 0 on
/// a fixed body, dt = 20 µs, a 1 mm skin, and no particles.
pub(crate) fn glass_on_floor() -> Dem {
    let glass = Material {
        name: "glass".into(),
        density_kg_m3: 2500.0,
        youngs_modulus_pa: 1e7,
        poisson_ratio: 0.25,
    };
    let materials = MaterialTable::new(vec![glass], |_, _| {
        Some(Interaction {
            restitution: 0.5,
            friction: 0.3,
            rolling_friction: 0.0,
        })
    })
    .unwrap();
    let floor = Wall {
        name: "floor".into(),
        body: 0,
        material: 0,
        shape: WallShape::Plane(Plane::new(DVec3::ZERO, DVec3::Z).unwrap()),
    };
    let config = DemConfig {
        dt_s: 2e-5,
        skin_m: 1e-3,
        ..DemConfig::default()
    };
    let frame = BodySpec {
        name: "frame".into(),
        state: BodyState::at_rest(DVec3::ZERO),
    };
    Dem::new(config, materials, vec![frame], vec![floor]).unwrap()
}
