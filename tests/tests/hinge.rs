//! A hinged body of the DEM bed (`hpgr_bridge::cosim::hinge`, the spring-loaded cheek plates'
//! mechanism) against statics: an ore sphere resting on a floor hinged about +y at x = 0, at
//! x = d from the hinge, held by a preloaded torsional spring–damper (k, T_pre, c).
//!
//! The sphere's weight W turns the floor down about the hinge by θ = (W d − T_pre) / k once its
//! moment exceeds the preload, and not at all while the preload holds the floor on its stop. The
//! angle is kept tiny (1e-4 rad) so that the sphere barely rolls (a few µm over the test); the
//! angle comes out within 1e-3 of the statics (measured: 7e-5).

use glam::DVec3;
use hpgr_bridge::cosim::{Bed, DemBed, Hinge, RollMotion};
use hpgr_bridge::springs::TorsionalSpring;
use hpgr_dem::wall::ConvexPolygon;
use hpgr_dem::{BodySpec, BodyState, Dem, DemConfig, MaterialTable, RollingModel, Wall, WallShape};
use hpgr_mbd::floating_roll::RollState;
use hpgr_tests::{interaction, ore, sphere, sphere_mass_kg, steel, GRAVITY_M_S2, ORE, STEEL};

const RADIUS_M: f64 = 0.005;
/// Lever of the sphere about the hinge, m.
const LEVER_M: f64 = 0.05;
const DT_S: f64 = 2e-6;
/// Coupling interval: 100 DEM steps (the bed updates the hinge every 10).
const H_S: f64 = 100.0 * DT_S;
/// The hinged floor: 5 g, 0.1 m long, I = m l²/3.
const FLOOR_INERTIA_KG_M2: f64 = 5e-3 * 0.1 * 0.1 / 3.0;
const FLOOR: usize = 2;

fn weight_moment_n_m() -> f64 {
    sphere_mass_kg(&ore(), RADIUS_M) * GRAVITY_M_S2 * LEVER_M
}

/// The scene: frame (0), an idle floating body (1), the hinged floor (2); the sphere just touching
/// the floor at x = d.
fn dem() -> Dem {
    let materials = MaterialTable::new(vec![ore(), steel()], |_, _| {
        Some(interaction(0.2, 0.5, 0.0))
    })
    .unwrap();
    let config = DemConfig {
        gravity_m_s2: DVec3::new(0.0, 0.0, -GRAVITY_M_S2),
        dt_s: DT_S,
        skin_m: 0.5e-3,
        rolling: RollingModel::None,
        periodic: None,
        resort_every_rebuilds: 20,
    };
    let bodies = ["frame", "roll", "floor"]
        .iter()
        .enumerate()
        .map(|(k, name)| BodySpec {
            name: (*name).into(),
            state: BodyState::at_rest(DVec3::X * if k == 1 { 1.0 } else { 0.0 }),
        })
        .collect();
    let floor = ConvexPolygon::new(&[
        DVec3::new(0.0, -0.02, 0.0),
        DVec3::new(0.1, -0.02, 0.0),
        DVec3::new(0.1, 0.02, 0.0),
        DVec3::new(0.0, 0.02, 0.0),
    ])
    .unwrap();
    let walls = vec![Wall {
        name: "floor".into(),
        body: FLOOR,
        material: STEEL,
        shape: WallShape::Polygon(floor),
    }];
    let mut dem = Dem::new(config, materials, bodies, walls).unwrap();
    dem.add_particle(&sphere(
        RADIUS_M,
        ORE,
        DVec3::new(LEVER_M, 0.0, RADIUS_M),
        DVec3::ZERO,
    ))
    .unwrap();
    dem
}

/// The floor's hinge: +y through the origin (a positive angle lowers the floor at x > 0).
fn hinge(stiffness_n_m_per_rad: f64, preload_n_m: f64) -> Hinge {
    // About critical damping of the floor with the sphere on it.
    let inertia = FLOOR_INERTIA_KG_M2 + sphere_mass_kg(&ore(), RADIUS_M) * LEVER_M * LEVER_M;
    let damping = 2.0 * (stiffness_n_m_per_rad * inertia).sqrt();
    Hinge {
        body: FLOOR,
        axis: DVec3::Y,
        inertia_kg_m2: FLOOR_INERTIA_KG_M2,
        spring: TorsionalSpring::new(stiffness_n_m_per_rad, damping, preload_n_m, 0.0).unwrap(),
        min_angle_rad: 0.0,
        max_angle_rad: 0.1,
    }
}

/// Advances the bed by `intervals` coupling intervals; the floor's angle after each, rad.
fn advance(bed: &mut DemBed<'_>, intervals: usize) -> Vec<f64> {
    let motion = RollMotion {
        start: RollState::default(),
    };
    (0..intervals)
        .map(|_| {
            bed.advance(&motion, H_S).unwrap();
            bed.hinge_states()[0].angle_rad
        })
        .collect()
}

#[test]
fn the_sphere_turns_the_hinged_floor_to_the_static_angle() {
    let w_d = weight_moment_n_m();
    let preload = 0.5 * w_d;
    // θ = (W d − T_pre)/k = 1e-4 rad.
    let stiffness = (w_d - preload) / 1e-4;
    let mut dem = dem();
    let mut bed = DemBed::new(&mut dem, 1, vec![(DVec3::ZERO, DVec3::ZERO); 3])
        .unwrap()
        .with_hinges(vec![hinge(stiffness, preload)])
        .unwrap();
    // 0.1 s: about ten periods of the floor with the sphere on it, critically damped.
    let angles = advance(&mut bed, 500);
    let expected = (w_d - preload) / stiffness;
    let last = &angles[400..];
    let mean = last.iter().sum::<f64>() / last.len() as f64;
    assert!(
        (mean / expected - 1.0).abs() < 1e-3,
        "angle {mean:.6e} rad, statics {expected:.6e} rad"
    );
    let spread = last.iter().fold(0.0f64, |m, a| m.max((a - mean).abs()));
    assert!(spread < 0.01 * expected, "still moving: ±{spread:.3e} rad");
    // The sphere barely rolled: the lever is d to 1e-3.
    let x = bed.dem().particles().position_m[0].x;
    assert!((x / LEVER_M - 1.0).abs() < 1e-3, "sphere at x = {x} m");
}

#[test]
fn the_preload_holds_the_floor_on_its_stop() {
    let w_d = weight_moment_n_m();
    let mut dem = dem();
    let mut bed = DemBed::new(&mut dem, 1, vec![(DVec3::ZERO, DVec3::ZERO); 3])
        .unwrap()
        .with_hinges(vec![hinge(1.0, 1.5 * w_d)])
        .unwrap();
    let angles = advance(&mut bed, 250);
    assert!(angles.iter().all(|&a| a == 0.0), "the floor left its stop");
    // The floor carried the sphere: its torque about the hinge is the weight's moment.
    let motion = RollMotion {
        start: RollState::default(),
    };
    let load = bed.advance(&motion, H_S).unwrap();
    let torque = load.wrenches[FLOOR].torque_nm.y;
    assert!(
        (torque / w_d - 1.0).abs() < 0.01,
        "torque {torque:.4e} N·m, W d {w_d:.4e} N·m"
    );
}

#[test]
fn a_rollback_with_a_hinge_continues_bit_for_bit() {
    let w_d = weight_moment_n_m();
    let mut dem = dem();
    let mut bed = DemBed::new(&mut dem, 1, vec![(DVec3::ZERO, DVec3::ZERO); 3])
        .unwrap()
        .with_hinges(vec![hinge(0.5 * w_d / 1e-4, 0.5 * w_d)])
        .unwrap();
    // Snapshot while the floor is still moving.
    advance(&mut bed, 30);
    let snapshot = bed.get_state();
    let first = advance(&mut bed, 20);
    let first_position = bed.dem().particles().position_m[0];
    bed.set_state(&snapshot).unwrap();
    let again = advance(&mut bed, 20);
    assert_eq!(first, again);
    assert_eq!(first_position, bed.dem().particles().position_m[0]);
    assert!(first.iter().any(|&a| a != first[0]), "the floor was moving");
}
