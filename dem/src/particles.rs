//! Particle storage: spheres in structure-of-arrays form, with stable ids.

use glam::DVec3;

/// One sphere to insert, in the units of its fields.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewParticle {
    /// Radius, m.
    pub radius_m: f64,
    /// Material index in the scene's material table.
    pub material: u16,
    /// Centre position, m.
    pub position_m: DVec3,
    /// Velocity, m/s.
    pub velocity_m_s: DVec3,
    /// Angular velocity, rad/s.
    pub spin_rad_s: DVec3,
}

/// All particles, structure of arrays; index `i` is a slot, `id[i]` the stable identity.
///
/// Slots are renumbered by insertion, deletion and the periodic spatial re-sort; ids never are.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ParticleSet {
    /// Stable id of each particle.
    pub id: Vec<u64>,
    /// Radius, m.
    pub radius_m: Vec<f64>,
    /// Mass, kg.
    pub mass_kg: Vec<f64>,
    /// 1 / mass, 1/kg.
    pub inv_mass_per_kg: Vec<f64>,
    /// 1 / moment of inertia (solid sphere, 2/5 m r²), 1/(kg·m²).
    pub inv_inertia_per_kg_m2: Vec<f64>,
    /// Material index.
    pub material: Vec<u16>,
    /// Centre position, m.
    pub position_m: Vec<DVec3>,
    /// Velocity, m/s.
    pub velocity_m_s: Vec<DVec3>,
    /// Angular velocity, rad/s.
    pub spin_rad_s: Vec<DVec3>,
    /// Total force of the last force evaluation, N.
    pub force_n: Vec<DVec3>,
    /// Total torque of the last force evaluation, N·m.
    pub torque_nm: Vec<DVec3>,
    /// Specific fracture energy Em of the Tavares model, lowered by damage, J/kg; infinite for a
    /// particle that does not break (another material, below the smallest breakable size, or
    /// breakage off).
    pub fracture_energy_j_per_kg: Vec<f64>,
    /// Peak specific stressing energy of the current stressing event, J/kg (zero between events).
    pub stressing_peak_j_per_kg: Vec<f64>,
    /// Radius of the particle's mass at its density, m: a fragment inserted smaller (so that its
    /// overlaps store no more energy than its event released) grows back towards it; equal to
    /// `radius_m` for every other particle.
    pub full_radius_m: Vec<f64>,
    /// Elastic energy a shrunk fragment's growth may still add to its contacts, J (its mass
    /// share of the energy its event supplied, less what it started with; zero for others).
    pub growth_budget_j: Vec<f64>,
    /// Made unbreakable by the Dmin rule (docs/physics.md §4.5): it was predicted to break, its
    /// progeny would have included a fragment below Dmin, so it stays whole and its
    /// `fracture_energy_j_per_kg` is infinite from then on.
    pub unbreakable: Vec<bool>,
    /// Id given to the next inserted particle.
    pub next_id: u64,
}

impl ParticleSet {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// True when there is no particle.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Appends a particle of density `density_kg_m3` and returns its id.
    pub fn push(&mut self, p: &NewParticle, density_kg_m3: f64) -> u64 {
        let mass = density_kg_m3 * sphere_volume_m3(2.0 * p.radius_m);
        let id = self.next_id;
        self.next_id += 1;
        self.id.push(id);
        self.radius_m.push(p.radius_m);
        self.mass_kg.push(mass);
        self.inv_mass_per_kg.push(1.0 / mass);
        self.inv_inertia_per_kg_m2
            .push(1.0 / (0.4 * mass * p.radius_m * p.radius_m));
        self.material.push(p.material);
        self.position_m.push(p.position_m);
        self.velocity_m_s.push(p.velocity_m_s);
        self.spin_rad_s.push(p.spin_rad_s);
        self.force_n.push(DVec3::ZERO);
        self.torque_nm.push(DVec3::ZERO);
        self.fracture_energy_j_per_kg.push(f64::INFINITY);
        self.stressing_peak_j_per_kg.push(0.0);
        self.full_radius_m.push(p.radius_m);
        self.growth_budget_j.push(0.0);
        self.unbreakable.push(false);
        id
    }

    /// Keeps the particles for which `keep[i]` is true, in order. Returns, for each new slot, the
    /// slot it had before.
    pub fn retain(&mut self, keep: &[bool]) -> Vec<u32> {
        let new_to_old: Vec<u32> = (0..self.len() as u32)
            .filter(|&i| keep[i as usize])
            .collect();
        self.permute(&new_to_old);
        new_to_old
    }

    /// Reorders (and possibly drops) slots: new slot `k` takes old slot `new_to_old[k]`.
    pub fn permute(&mut self, new_to_old: &[u32]) {
        fn gather<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            *v = order.iter().map(|&o| v[o as usize]).collect();
        }
        gather(&mut self.id, new_to_old);
        gather(&mut self.radius_m, new_to_old);
        gather(&mut self.mass_kg, new_to_old);
        gather(&mut self.inv_mass_per_kg, new_to_old);
        gather(&mut self.inv_inertia_per_kg_m2, new_to_old);
        gather(&mut self.material, new_to_old);
        gather(&mut self.position_m, new_to_old);
        gather(&mut self.velocity_m_s, new_to_old);
        gather(&mut self.spin_rad_s, new_to_old);
        gather(&mut self.force_n, new_to_old);
        gather(&mut self.torque_nm, new_to_old);
        gather(&mut self.fracture_energy_j_per_kg, new_to_old);
        gather(&mut self.stressing_peak_j_per_kg, new_to_old);
        gather(&mut self.full_radius_m, new_to_old);
        gather(&mut self.growth_budget_j, new_to_old);
        gather(&mut self.unbreakable, new_to_old);
    }

    /// Total kinetic energy (translation and rotation), J.
    pub fn kinetic_energy_j(&self) -> f64 {
        (0..self.len())
            .map(|i| {
                0.5 * self.mass_kg[i] * self.velocity_m_s[i].length_squared()
                    + 0.5 * self.spin_rad_s[i].length_squared() / self.inv_inertia_per_kg_m2[i]
            })
            .sum()
    }

    /// Total mass, kg.
    pub fn total_mass_kg(&self) -> f64 {
        self.mass_kg.iter().sum()
    }

    /// Smallest radius, m (infinite when empty).
    pub fn min_radius_m(&self) -> f64 {
        self.radius_m.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Largest radius, m (zero when empty).
    pub fn max_radius_m(&self) -> f64 {
        self.radius_m.iter().copied().fold(0.0, f64::max)
    }
}

/// Volume of a sphere of diameter `diameter_m` (m), m³: π d³ / 6. The one formula of a
/// particle's volume (and, times its density, its mass) in the workspace.
pub fn sphere_volume_m3(diameter_m: f64) -> f64 {
    std::f64::consts::FRAC_PI_6 * diameter_m * diameter_m * diameter_m
}
