//! Cross-crate verification tests live in `tests/`; this library holds their shared helpers.
//!
//! The helpers build small DEM scenes (ore spheres, steel walls), give the analytic reference
//! values the tests compare against (elastic Hertz impact, effective properties of docs/physics.md
//! §2), and step a scene through one contact while recording what the tests measure.

use glam::DVec3;
use hpgr_dem::wall::Plane;
use hpgr_dem::{
    BodySpec, BodyState, Dem, DemConfig, Interaction, Material, MaterialTable, NewParticle,
    RollingModel, StepReport, Wall, WallShape,
};

/// Standard gravity, m/s².
pub const GRAVITY_M_S2: f64 = 9.81;

/// Index of the ore in [`ore_and_steel`].
pub const ORE: u16 = 0;

/// Index of the steel in [`ore_and_steel`].
pub const STEEL: u16 = 1;

/// The iron ore pellet feed of docs/physics.md §3.
pub fn ore() -> Material {
    Material {
        name: "ore".into(),
        density_kg_m3: 3011.0,
        youngs_modulus_pa: 5.0e9,
        poisson_ratio: 0.25,
    }
}

/// The roll and wall steel of docs/physics.md §3.
pub fn steel() -> Material {
    Material {
        name: "steel".into(),
        density_kg_m3: 7800.0,
        youngs_modulus_pa: 2.1e11,
        poisson_ratio: 0.3,
    }
}

/// Contact coefficients: restitution, static friction, rolling friction.
pub fn interaction(restitution: f64, friction: f64, rolling_friction: f64) -> Interaction {
    Interaction {
        restitution,
        friction,
        rolling_friction,
    }
}

/// The table [ore ([`ORE`]), steel ([`STEEL`])] with the same coefficients for every pair.
pub fn ore_and_steel(coefficients: Interaction) -> MaterialTable {
    MaterialTable::new(vec![ore(), steel()], |_, _| Some(coefficients)).expect("valid materials")
}

/// Effective Young's modulus of a contact, 1/E* = (1−νa²)/Ea + (1−νb²)/Eb, Pa (docs/physics.md §2).
pub fn effective_modulus_pa(a: &Material, b: &Material) -> f64 {
    1.0 / ((1.0 - a.poisson_ratio.powi(2)) / a.youngs_modulus_pa
        + (1.0 - b.poisson_ratio.powi(2)) / b.youngs_modulus_pa)
}

/// Mass of a solid sphere, kg.
pub fn sphere_mass_kg(material: &Material, radius_m: f64) -> f64 {
    material.density_kg_m3 * hpgr_dem::sphere_volume_m3(2.0 * radius_m)
}

/// Hertz normal force (4/3) E* √R* δ^{3/2}, N.
pub fn hertz_force_n(e_star_pa: f64, radius_eff_m: f64, overlap_m: f64) -> f64 {
    4.0 / 3.0 * e_star_pa * radius_eff_m.sqrt() * overlap_m.powf(1.5)
}

/// Static Hertz overlap under a normal load, δ = (3 F / (4 E* √R*))^{2/3}, m.
pub fn hertz_overlap_m(e_star_pa: f64, radius_eff_m: f64, force_n: f64) -> f64 {
    (3.0 * force_n / (4.0 * e_star_pa * radius_eff_m.sqrt())).powf(2.0 / 3.0)
}

/// An elastic Hertz impact: effective modulus, radius and mass, and the normal approach speed.
#[derive(Clone, Copy, Debug)]
pub struct ElasticHertz {
    /// Effective Young's modulus E*, Pa.
    pub e_star_pa: f64,
    /// Effective radius R*, m.
    pub radius_eff_m: f64,
    /// Effective mass m*, kg.
    pub mass_eff_kg: f64,
    /// Normal approach speed v, m/s.
    pub speed_m_s: f64,
}

impl ElasticHertz {
    /// Contact duration t_c = 2.868 (m*² / (R* E*² v))^{1/5}, s.
    pub fn contact_time_s(&self) -> f64 {
        2.868
            * (self.mass_eff_kg.powi(2)
                / (self.radius_eff_m * self.e_star_pa.powi(2) * self.speed_m_s))
                .powf(0.2)
    }

    /// Largest overlap δmax = (15 m* v² / (16 E* √R*))^{2/5}, m.
    pub fn max_overlap_m(&self) -> f64 {
        (15.0 * self.mass_eff_kg * self.speed_m_s.powi(2)
            / (16.0 * self.e_star_pa * self.radius_eff_m.sqrt()))
        .powf(0.4)
    }

    /// Largest force, (4/3) E* √R* δmax^{3/2}, N.
    pub fn peak_force_n(&self) -> f64 {
        hertz_force_n(self.e_star_pa, self.radius_eff_m, self.max_overlap_m())
    }
}

/// |measured − expected| / |expected|.
pub fn relative_error(measured: f64, expected: f64) -> f64 {
    ((measured - expected) / expected).abs()
}

/// Solver settings for the verification scenes: `dt_s`, `gravity_m_s2`, a 1 mm skin, no
/// rolling resistance, no periodic boundary and no spatial re-sort (slots stay in insertion
/// order, so a test can address its particles by slot).
pub fn config(dt_s: f64, gravity_m_s2: DVec3) -> DemConfig {
    DemConfig {
        gravity_m_s2,
        dt_s,
        skin_m: 1.0e-3,
        rolling: RollingModel::None,
        periodic: None,
        resort_every_rebuilds: 0,
    }
}

/// A body at rest at the origin with the identity orientation.
pub fn fixed_body(name: &str) -> BodySpec {
    BodySpec {
        name: name.into(),
        state: BodyState::at_rest(DVec3::ZERO),
    }
}

/// A plane wall through `point_m` with `normal` on `body`, of `material`.
pub fn plane_wall(name: &str, body: usize, material: u16, point_m: DVec3, normal: DVec3) -> Wall {
    Wall {
        name: name.into(),
        body,
        material,
        shape: WallShape::Plane(Plane::new(point_m, normal).expect("valid plane")),
    }
}

/// A sphere of `radius_m` and `material` at `position_m` moving at `velocity_m_s`, not spinning.
pub fn sphere(radius_m: f64, material: u16, position_m: DVec3, velocity_m_s: DVec3) -> NewParticle {
    NewParticle {
        radius_m,
        material,
        position_m,
        velocity_m_s,
        spin_rad_s: DVec3::ZERO,
    }
}

/// Runs `f` on a rayon pool of `threads` threads (a small scene runs fastest on one).
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

/// What one contact did, measured step by step.
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactRecord {
    /// Largest overlap at a step end, m.
    pub max_overlap_m: f64,
    /// Largest normal force at a step end, N.
    pub peak_force_n: f64,
    /// Time the overlap became positive (linear interpolation between steps), s.
    pub start_s: f64,
    /// Time the overlap returned to zero (linear interpolation between steps), s.
    pub end_s: f64,
}

impl ContactRecord {
    /// Contact duration, s.
    pub fn contact_time_s(&self) -> f64 {
        self.end_s - self.start_s
    }
}

/// Steps `dem` one time step at a time through one contact, from before it starts to the step
/// at which it ends. `overlap_m(dem)` is the contact's overlap (negative when apart) and
/// `force_n(dem, report)` its normal force after a step. Panics when the contact has not ended
/// within `max_steps`.
pub fn track_contact(
    dem: &mut Dem,
    max_steps: usize,
    overlap_m: impl Fn(&Dem) -> f64,
    force_n: impl Fn(&Dem, &StepReport) -> f64,
) -> ContactRecord {
    let dt = dem.config().dt_s;
    let mut record = ContactRecord::default();
    let mut started = false;
    let mut before = overlap_m(dem);
    assert!(before <= 0.0, "the contact must start apart");
    for _ in 0..max_steps {
        let t0 = dem.time_s();
        let report = dem.advance(dt).expect("step");
        let now = overlap_m(dem);
        // Fraction of the step at which the overlap crosses zero.
        let crossing = |a: f64, b: f64| t0 + dt * a / (a - b);
        if !started && now > 0.0 {
            started = true;
            record.start_s = crossing(before, now);
        }
        if started {
            if now <= 0.0 {
                record.end_s = crossing(before, now);
                return record;
            }
            record.max_overlap_m = record.max_overlap_m.max(now);
            record.peak_force_n = record.peak_force_n.max(force_n(dem, &report));
        }
        before = now;
    }
    panic!("the contact did not end within {max_steps} steps");
}

/// Every particle's id, position, velocity, spin, radius, fracture energy and unbreakable flag as
/// raw bits, in slot order (for bit-for-bit comparisons).
pub fn particle_state_bits(dem: &Dem) -> Vec<u64> {
    let p = dem.particles();
    let mut bits = Vec::new();
    for i in 0..p.len() {
        bits.push(p.id[i]);
        for v in [p.position_m[i], p.velocity_m_s[i], p.spin_rad_s[i]] {
            bits.extend(v.to_array().map(f64::to_bits));
        }
        bits.push(p.radius_m[i].to_bits());
        bits.push(p.fracture_energy_j_per_kg[i].to_bits());
        bits.push(p.unbreakable[i] as u64);
    }
    bits
}
