//! Particle factories: spheres inserted into a region at a mass rate or up to a mass.
//!
//! A factory inserts at the scheduled times `start_s + k · period_s` (k = 0, 1, …). At each
//! one it owes the mass of its target up to the end of the coming period:
//! `rate · (t_k − start_s + period_s)` (capped by the total) for [`FactoryTarget::MassRate`],
//! the whole mass for [`FactoryTarget::UpToMass`], and for [`FactoryTarget::KeepMass`] (choke
//! feeding) what it inserted so far plus the shortfall of the mass present in its control region
//! below the set mass. It inserts particles while the mass inserted
//! plus half the next particle's mass does not exceed the mass owed, so that after each insertion
//! the mass inserted is within half a particle's mass of the mass owed.
//!
//! Each particle's size class is drawn from the size distribution (by number; fractions by
//! volume are converted with p_i ∝ f_i / d_i³) before it is placed, and a particle that cannot be
//! placed stays the next one, so a crowded region does not bias the sizes towards small ones.
//! Placement is random sequential addition: a centre is drawn uniformly among those where the
//! sphere lies fully inside the region, and kept if the sphere overlaps neither an existing
//! particle nor one inserted before it; after [`ATTEMPTS_PER_PARTICLE`] rejected draws the
//! insertion stops and the mass still owed is carried over to the next insertion time (and
//! reported by [`FactoryState::unplaced_kg`]). Overlap with walls is not checked: the region
//! must be clear of walls. With a periodic boundary the solver adds the images of the particles
//! near it to the spheres to avoid, so a region may span the whole periodic cell.

use std::collections::HashMap;

use glam::DVec3;

use crate::particles::NewParticle;
use crate::region::Region;
use crate::rng::SplitMix64;
use crate::DemError;

/// Rejected centre draws after which a particle is given up for this insertion time.
pub const ATTEMPTS_PER_PARTICLE: u32 = 1000;

/// Particles placed between two questions of [`FactorySpec::insertions_until`] whether to stop.
pub const STOP_PROBE_PARTICLES: usize = 4096;

/// One size class of a distribution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SizeClass {
    /// Sphere diameter, m.
    pub diameter_m: f64,
    /// Share of this class (by volume or by number, see [`FractionBasis`]); the shares of a
    /// distribution are normalised by their sum.
    pub fraction: f64,
}

/// What the fractions of a [`SizeDistribution`] measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FractionBasis {
    /// Share of the volume (equivalently of the mass, one material) inserted.
    #[default]
    Volume,
    /// Share of the number of particles inserted.
    Number,
}

/// Discrete sphere-size distribution.
#[derive(Clone, Debug, PartialEq)]
pub struct SizeDistribution {
    /// The classes (at least one).
    pub classes: Vec<SizeClass>,
    /// What the fractions measure.
    pub basis: FractionBasis,
}

impl SizeDistribution {
    /// A single diameter, m.
    pub fn mono(diameter_m: f64) -> Self {
        Self {
            classes: vec![SizeClass {
                diameter_m,
                fraction: 1.0,
            }],
            basis: FractionBasis::Number,
        }
    }

    /// Checks diameters and fractions; the error text names the class.
    pub fn validate(&self) -> Result<(), DemError> {
        if self.classes.is_empty() {
            return Err(DemError::InvalidInput(
                "size distribution has no class".into(),
            ));
        }
        for (k, c) in self.classes.iter().enumerate() {
            if !(c.diameter_m > 0.0 && c.diameter_m.is_finite()) {
                return Err(DemError::InvalidInput(format!(
                    "size class {k}: diameter must be positive, got {} m",
                    c.diameter_m
                )));
            }
            if !(c.fraction >= 0.0 && c.fraction.is_finite()) {
                return Err(DemError::InvalidInput(format!(
                    "size class {k}: fraction must be ≥ 0, got {}",
                    c.fraction
                )));
            }
        }
        if self.classes.iter().map(|c| c.fraction).sum::<f64>() <= 0.0 {
            return Err(DemError::InvalidInput(
                "size distribution: the fractions sum to zero".into(),
            ));
        }
        Ok(())
    }

    /// Probability of each class per particle drawn (sums to 1).
    pub fn number_probabilities(&self) -> Vec<f64> {
        let w: Vec<f64> = self
            .classes
            .iter()
            .map(|c| match self.basis {
                FractionBasis::Number => c.fraction,
                FractionBasis::Volume => c.fraction / c.diameter_m.powi(3),
            })
            .collect();
        let sum: f64 = w.iter().sum();
        w.iter().map(|x| x / sum).collect()
    }

    /// Mean volume of a particle drawn from the distribution, m³ (by number).
    pub fn mean_particle_volume_m3(&self) -> f64 {
        let probs = self.number_probabilities();
        self.classes
            .iter()
            .zip(probs)
            .map(|(c, p)| p * crate::sphere_volume_m3(c.diameter_m))
            .sum()
    }

    /// Largest diameter, m.
    pub fn max_diameter_m(&self) -> f64 {
        self.classes
            .iter()
            .map(|c| c.diameter_m)
            .fold(0.0, f64::max)
    }

    /// Smallest diameter, m.
    pub fn min_diameter_m(&self) -> f64 {
        self.classes
            .iter()
            .map(|c| c.diameter_m)
            .fold(f64::INFINITY, f64::min)
    }
}

/// How much a factory inserts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FactoryTarget {
    /// A steady mass rate, kg/s, optionally stopping at a total mass, kg.
    MassRate {
        /// Mass rate, kg/s.
        kg_per_s: f64,
        /// Total mass after which the factory stops, kg (`None`: never stops).
        total_kg: Option<f64>,
    },
    /// This much mass, kg, as soon as it can be placed (at the first insertion time and, for
    /// what did not fit, the following ones).
    UpToMass {
        /// Mass, kg.
        kg: f64,
    },
    /// Keeps the mass of the particles of its material whose centres lie in `control` at `kg` (a
    /// choke-fed hopper; other materials, such as column-pressure particles, are not counted): at
    /// each insertion time it inserts the shortfall. The caller (the solver) counts the mass
    /// present before each insertion ([`FactoryState::set_control_mass_kg`]).
    KeepMass {
        /// Set mass in the control region, kg.
        kg: f64,
        /// The region whose content is kept (world frame), e.g. the hopper.
        control: Region,
    },
}

/// A particle factory: where, what and how much it inserts.
#[derive(Clone, Debug, PartialEq)]
pub struct FactorySpec {
    /// Name used in errors and reports.
    pub name: String,
    /// Region the particles are inserted in (each sphere fully inside it).
    pub region: Region,
    /// Material index of the particles.
    pub material: u16,
    /// Sizes of the particles.
    pub sizes: SizeDistribution,
    /// How much is inserted.
    pub target: FactoryTarget,
    /// Initial velocity of every particle, m/s.
    pub velocity_m_s: DVec3,
    /// Time between insertions, s.
    pub period_s: f64,
    /// Time of the first insertion, s.
    pub start_s: f64,
    /// Seed of the factory's random number generator.
    pub seed: u64,
}

impl FactorySpec {
    /// Checks the settings (the material index is checked by the solver); the error names the
    /// factory and the setting.
    pub fn validate(&self) -> Result<(), DemError> {
        let named = |e: DemError| DemError::InvalidInput(format!("factory `{}`: {e}", self.name));
        self.region.validate().map_err(named)?;
        self.sizes.validate().map_err(named)?;
        let bad = |msg: String| {
            Err(DemError::InvalidInput(format!(
                "factory `{}`: {msg}",
                self.name
            )))
        };
        let d_max = self.sizes.max_diameter_m();
        if !self.region.fits_sphere(0.5 * d_max) {
            return bad(format!(
                "the largest sphere ({d_max} m diameter) does not fit in the region"
            ));
        }
        match self.target {
            FactoryTarget::MassRate { kg_per_s, total_kg } => {
                if !(kg_per_s > 0.0 && kg_per_s.is_finite()) {
                    return bad(format!("mass rate must be positive, got {kg_per_s} kg/s"));
                }
                if let Some(t) = total_kg {
                    if !(t > 0.0 && t.is_finite()) {
                        return bad(format!("total mass must be positive, got {t} kg"));
                    }
                }
            }
            FactoryTarget::UpToMass { kg } => {
                if !(kg > 0.0 && kg.is_finite()) {
                    return bad(format!("mass must be positive, got {kg} kg"));
                }
            }
            FactoryTarget::KeepMass { kg, control } => {
                if !(kg > 0.0 && kg.is_finite()) {
                    return bad(format!("set mass must be positive, got {kg} kg"));
                }
                control.validate().map_err(|e| {
                    DemError::InvalidInput(format!("factory `{}`: control region: {e}", self.name))
                })?;
            }
        }
        if !(self.period_s > 0.0 && self.period_s.is_finite()) {
            return bad(format!(
                "insertion period must be positive, got {} s",
                self.period_s
            ));
        }
        if !(self.start_s >= 0.0 && self.start_s.is_finite()) {
            return bad(format!("start time must be ≥ 0, got {} s", self.start_s));
        }
        if !self.velocity_m_s.is_finite() {
            return bad("initial velocity must be finite".into());
        }
        Ok(())
    }

    /// The particles due by `time_s` (s): none before the next scheduled insertion time, else
    /// those owed at the latest scheduled time not after `time_s` (earlier scheduled times
    /// that were skipped are merged into it). Existing particles (centres, m, and radii, m)
    /// are avoided; the particles returned avoid each other and lie fully inside the region.
    /// `state` must have been made for this spec by [`FactoryState::new`].
    pub fn insertions(
        &self,
        state: &mut FactoryState,
        time_s: f64,
        existing_positions_m: &[DVec3],
        existing_radii_m: &[f64],
    ) -> Vec<NewParticle> {
        self.insertions_until(
            state,
            time_s,
            existing_positions_m,
            existing_radii_m,
            &|| false,
        )
    }

    /// As [`FactorySpec::insertions`], asking `stop` every [`STOP_PROBE_PARTICLES`] particles
    /// whether to stop: when it says so, the insertion ends with what it placed and the mass
    /// still owed is carried over as for a particle that did not fit (a stop signal during an
    /// insertion of millions of particles is honoured within milliseconds).
    pub fn insertions_until(
        &self,
        state: &mut FactoryState,
        time_s: f64,
        existing_positions_m: &[DVec3],
        existing_radii_m: &[f64],
        stop: &dyn Fn() -> bool,
    ) -> Vec<NewParticle> {
        let mut out = Vec::new();
        let Some(next) = state.next_time_s(self) else {
            return out;
        };
        if time_s < next {
            return out;
        }
        // The latest scheduled time k with start + k·period ≤ time_s.
        let mut k = state.insertions_done;
        let ahead = ((time_s - self.start_s) / self.period_s).floor();
        if ahead.is_finite() && ahead >= k as f64 {
            k = ahead as u64;
        }
        while k > state.insertions_done && self.scheduled_time_s(k) > time_s {
            k -= 1;
        }
        let t_k = self.scheduled_time_s(k);
        state.insertions_done = k + 1;
        let owed_kg = self.owed_kg(t_k, state);
        let probs = self.sizes.number_probabilities();
        let mass_of = |class: usize| {
            let d = self.sizes.classes[class].diameter_m;
            state.density_kg_m3 * crate::sphere_volume_m3(d)
        };

        let mut grid = PlacementGrid::new(
            &self.region,
            0.5 * self.sizes.max_diameter_m(),
            existing_positions_m,
            existing_radii_m,
        );
        let mut placed_all = true;
        while state.inserted_kg + 0.5 * mass_of(state.next_class) <= owed_kg {
            if out.len() % STOP_PROBE_PARTICLES == STOP_PROBE_PARTICLES - 1 && stop() {
                placed_all = false;
                break;
            }
            let r = 0.5 * self.sizes.classes[state.next_class].diameter_m;
            let mut placed = None;
            for _ in 0..ATTEMPTS_PER_PARTICLE {
                let x = self.region.sample_inner(&mut state.rng, r);
                if self.region.contains_sphere(x, r) && grid.is_free(x, r) {
                    placed = Some(x);
                    break;
                }
            }
            let Some(x) = placed else {
                placed_all = false;
                break;
            };
            grid.insert(x, r);
            out.push(NewParticle {
                radius_m: r,
                material: self.material,
                position_m: x,
                velocity_m_s: self.velocity_m_s,
                spin_rad_s: DVec3::ZERO,
            });
            state.inserted_kg += mass_of(state.next_class);
            state.inserted_count += 1;
            state.next_class = draw_class(&probs, &mut state.rng);
        }
        if placed_all {
            state.unplaced_kg = 0.0;
            if self.total_kg().is_some_and(|total| owed_kg >= total) {
                state.finished = true;
            }
        } else {
            state.unplaced_kg = (owed_kg - state.inserted_kg).max(0.0);
            state.failed_insertions += 1;
        }
        out
    }

    /// How many particles the factory inserts in a run of `duration_s` (s) with particles of
    /// `density_kg_m3` (kg/m³): its mass over the run (a mass-rate factory's rate up to its
    /// total, an up-to-mass factory's mass, a keep-mass factory's kept mass, which it holds at
    /// once) over the mean particle mass. An expected count, not a bound: the sizes are drawn.
    pub fn expected_particles(&self, duration_s: f64, density_kg_m3: f64) -> f64 {
        let mass_kg = match self.target {
            FactoryTarget::MassRate { kg_per_s, total_kg } => {
                let m = kg_per_s * (duration_s - self.start_s + self.period_s).max(0.0);
                total_kg.map_or(m, |t| m.min(t))
            }
            FactoryTarget::UpToMass { kg } => kg,
            FactoryTarget::KeepMass { kg, .. } => kg,
        };
        mass_kg / (density_kg_m3 * self.sizes.mean_particle_volume_m3())
    }

    /// The region whose content a [`FactoryTarget::KeepMass`] factory keeps.
    pub fn control_region(&self) -> Option<Region> {
        match self.target {
            FactoryTarget::KeepMass { control, .. } => Some(control),
            _ => None,
        }
    }

    /// Time of the k-th scheduled insertion, s.
    fn scheduled_time_s(&self, k: u64) -> f64 {
        self.start_s + k as f64 * self.period_s
    }

    /// The total mass the factory inserts, kg (`None`: no limit).
    pub fn total_kg(&self) -> Option<f64> {
        match self.target {
            FactoryTarget::MassRate { total_kg, .. } => total_kg,
            FactoryTarget::UpToMass { kg } => Some(kg),
            FactoryTarget::KeepMass { .. } => None,
        }
    }

    /// Mass owed (inserted so far included) by an insertion at the scheduled time `t_s`, kg.
    fn owed_kg(&self, t_s: f64, state: &FactoryState) -> f64 {
        match self.target {
            FactoryTarget::MassRate { kg_per_s, total_kg } => {
                let m = kg_per_s * (t_s - self.start_s + self.period_s);
                total_kg.map_or(m, |t| m.min(t))
            }
            FactoryTarget::UpToMass { kg } => kg,
            FactoryTarget::KeepMass { kg, .. } => {
                state.inserted_kg + (kg - state.control_mass_kg).max(0.0)
            }
        }
    }
}

/// Draws a class index from the probabilities `probs` (summing to 1).
fn draw_class(probs: &[f64], rng: &mut SplitMix64) -> usize {
    let u = rng.next_f64();
    let mut acc = 0.0;
    for (k, p) in probs.iter().enumerate() {
        acc += p;
        if u < acc {
            return k;
        }
    }
    // Round-off left u ≥ the sum: the last class with a non-zero probability.
    probs.iter().rposition(|p| *p > 0.0).unwrap_or(0)
}

/// The changing part of a factory: its random generator, what it inserted, when it inserts
/// next. Part of the solver state, so a snapshot restores it bit for bit.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FactoryState {
    rng: SplitMix64,
    density_kg_m3: f64,
    next_class: usize,
    insertions_done: u64,
    inserted_kg: f64,
    inserted_count: u64,
    unplaced_kg: f64,
    failed_insertions: u64,
    finished: bool,
    control_mass_kg: f64,
}

impl FactoryState {
    /// Whether this state can be of a factory of `spec` (read back from a file, it may be
    /// damaged): its next size class is one of the spec's.
    pub fn fits(&self, spec: &FactorySpec) -> bool {
        self.next_class < spec.sizes.classes.len()
    }

    /// The state of `spec` before its first insertion, for particles of `density_kg_m3` (kg/m³,
    /// the density of the spec's material). `spec` must be valid ([`FactorySpec::validate`]).
    pub fn new(spec: &FactorySpec, density_kg_m3: f64) -> Self {
        let mut rng = SplitMix64::new(spec.seed);
        let next_class = draw_class(&spec.sizes.number_probabilities(), &mut rng);
        Self {
            rng,
            density_kg_m3,
            next_class,
            insertions_done: 0,
            inserted_kg: 0.0,
            inserted_count: 0,
            unplaced_kg: 0.0,
            failed_insertions: 0,
            finished: false,
            control_mass_kg: 0.0,
        }
    }

    /// Time of the next insertion, s (`None` once the factory has inserted all it will).
    pub fn next_time_s(&self, spec: &FactorySpec) -> Option<f64> {
        (!self.finished).then(|| spec.scheduled_time_s(self.insertions_done))
    }

    /// Mass inserted so far, kg.
    pub fn inserted_kg(&self) -> f64 {
        self.inserted_kg
    }

    /// Particles inserted so far.
    pub fn inserted_count(&self) -> u64 {
        self.inserted_count
    }

    /// Mass owed at the last insertion that could not be placed (carried over to the next
    /// insertion time), kg; zero when everything owed was placed.
    pub fn unplaced_kg(&self) -> f64 {
        self.unplaced_kg
    }

    /// Number of insertion times at which not everything owed could be placed.
    pub fn failed_insertions(&self) -> u64 {
        self.failed_insertions
    }

    /// Sets the mass now in the control region of a [`FactoryTarget::KeepMass`] factory, kg.
    pub fn set_control_mass_kg(&mut self, kg: f64) {
        self.control_mass_kg = kg;
    }

    /// True once the factory has inserted its total mass.
    pub fn is_finished(&self) -> bool {
        self.finished
    }
}

/// A hashed cell grid of the spheres near a region, for the overlap test of new spheres.
///
/// The cell side is at least the largest diameter present, so a sphere can only overlap spheres
/// whose centres lie in its own cell or the 26 around it.
pub(crate) struct PlacementGrid {
    origin_m: DVec3,
    inv_cell_per_m: f64,
    cells: HashMap<[i64; 3], Vec<u32>>,
    position_m: Vec<DVec3>,
    radius_m: Vec<f64>,
}

impl PlacementGrid {
    /// The grid of the existing spheres that a sphere of at most `max_new_radius_m` inside
    /// `region` could touch.
    fn new(region: &Region, max_new_radius_m: f64, positions_m: &[DVec3], radii_m: &[f64]) -> Self {
        let (lo, hi) = region.bounding_box();
        let mut position_m = Vec::new();
        let mut radius_m = Vec::new();
        for (x, r) in positions_m.iter().zip(radii_m) {
            let outside = (lo - *x).max(*x - hi).max(DVec3::ZERO);
            if outside.length_squared() < (r + max_new_radius_m).powi(2) {
                position_m.push(*x);
                radius_m.push(*r);
            }
        }
        let max_r = radius_m.iter().copied().fold(max_new_radius_m, f64::max);
        let mut grid = Self::empty(lo, max_r);
        for (x, r) in position_m.into_iter().zip(radius_m) {
            grid.insert(x, r);
        }
        grid
    }

    /// An empty grid anchored at `origin_m` for spheres of radius up to `max_radius_m` (m).
    pub(crate) fn empty(origin_m: DVec3, max_radius_m: f64) -> Self {
        Self {
            origin_m,
            inv_cell_per_m: 1.0 / (2.0 * max_radius_m),
            cells: HashMap::new(),
            position_m: Vec::new(),
            radius_m: Vec::new(),
        }
    }

    fn cell(&self, x: DVec3) -> [i64; 3] {
        let c = ((x - self.origin_m) * self.inv_cell_per_m).floor();
        [c.x as i64, c.y as i64, c.z as i64]
    }

    /// Adds a sphere; its radius must not exceed the largest the grid was made for.
    pub(crate) fn insert(&mut self, x: DVec3, r: f64) {
        let k = self.position_m.len() as u32;
        self.position_m.push(x);
        self.radius_m.push(r);
        let cell = self.cell(x);
        self.cells.entry(cell).or_default().push(k);
    }

    /// True when a sphere of radius `r` at `x` overlaps none of the grid's spheres.
    fn is_free(&self, x: DVec3, r: f64) -> bool {
        self.deepest_overlap(x, r).is_none()
    }

    /// The grid sphere that a sphere of radius `r` (m) at `x` overlaps most deeply: its index
    /// (in the order inserted) and the overlap r + r_j − |x − x_j|, m; `None` if it overlaps none.
    pub(crate) fn deepest_overlap(&self, x: DVec3, r: f64) -> Option<(usize, f64)> {
        let mut deepest: Option<(usize, f64)> = None;
        let [cx, cy, cz] = self.cell(x);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(list) = self.cells.get(&[cx + dx, cy + dy, cz + dz]) else {
                        continue;
                    };
                    for &j in list {
                        let j = j as usize;
                        let reach = r + self.radius_m[j];
                        let d_sq = (x - self.position_m[j]).length_squared();
                        if d_sq < reach * reach {
                            let overlap_m = reach - d_sq.sqrt();
                            if deepest.is_none_or(|(_, o)| overlap_m > o) {
                                deepest = Some((j, overlap_m));
                            }
                        }
                    }
                }
            }
        }
        deepest
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DENSITY: f64 = 2500.0;

    fn sphere_mass(d: f64) -> f64 {
        DENSITY * crate::sphere_volume_m3(d)
    }

    fn spec(target: FactoryTarget, sizes: SizeDistribution) -> FactorySpec {
        FactorySpec {
            name: "test".into(),
            region: Region::Box {
                min_m: DVec3::new(0.0, 0.0, 0.0),
                max_m: DVec3::new(0.1, 0.1, 0.1),
            },
            material: 0,
            sizes,
            target,
            velocity_m_s: DVec3::new(0.0, 0.0, -1.0),
            period_s: 0.01,
            start_s: 0.0,
            seed: 42,
        }
    }

    #[test]
    fn inserted_particles_are_inside_and_do_not_overlap() {
        let sizes = SizeDistribution {
            classes: vec![
                SizeClass {
                    diameter_m: 0.004,
                    fraction: 0.5,
                },
                SizeClass {
                    diameter_m: 0.008,
                    fraction: 0.5,
                },
            ],
            basis: FractionBasis::Volume,
        };
        let mut f = spec(
            FactoryTarget::MassRate {
                kg_per_s: 1.0,
                total_kg: None,
            },
            sizes,
        );
        f.region = Region::Cylinder {
            centre_m: DVec3::new(0.05, 0.05, 0.05),
            axis: DVec3::new(0.0, 1.0, 1.0),
            radius_m: 0.03,
            length_m: 0.08,
        };
        f.validate().unwrap();
        let mut state = FactoryState::new(&f, DENSITY);
        // Existing particles, some of them straddling the region's boundary.
        let mut positions: Vec<DVec3> = (0..30)
            .map(|k| DVec3::new(0.05, 0.02 + 0.002 * k as f64, 0.05))
            .collect();
        let mut radii = vec![0.003; positions.len()];
        for step in 0..5 {
            let new = f.insertions(&mut state, step as f64 * f.period_s, &positions, &radii);
            assert!(!new.is_empty(), "step {step}: {state:?}");
            for p in &new {
                assert!(f.region.contains_sphere(p.position_m, p.radius_m));
                assert_eq!(p.velocity_m_s, f.velocity_m_s);
                positions.push(p.position_m);
                radii.push(p.radius_m);
            }
        }
        // The existing chain overlaps itself on purpose; check new spheres against all.
        let all: Vec<(DVec3, f64)> = positions.iter().copied().zip(radii).collect();
        for i in 30..all.len() {
            for j in 0..i {
                let d = (all[i].0 - all[j].0).length();
                assert!(d >= all[i].1 + all[j].1, "{i} and {j} overlap");
            }
        }
    }

    #[test]
    fn mass_rate_is_met_within_one_particle() {
        let d = 0.005;
        let rate = 0.5;
        let f = spec(
            FactoryTarget::MassRate {
                kg_per_s: rate,
                total_kg: None,
            },
            SizeDistribution::mono(d),
        );
        let mut state = FactoryState::new(&f, DENSITY);
        let mut positions = Vec::new();
        let mut radii = Vec::new();
        // Called every 1 ms; insertions happen every 10 ms.
        for step in 0..200 {
            // Mid-way between the 1 ms calls' grid points, clear of the insertion times.
            let t = step as f64 * 1e-3 + 1e-4;
            for p in f.insertions(&mut state, t, &positions, &radii) {
                positions.push(p.position_m);
                radii.push(p.radius_m);
            }
            // Owed up to the end of the current period.
            let owed = rate * ((t / f.period_s).floor() + 1.0) * f.period_s;
            assert!(
                (state.inserted_kg() - owed).abs() <= sphere_mass(d),
                "t = {t}: inserted {} kg, owed {owed} kg",
                state.inserted_kg()
            );
            assert_eq!(state.unplaced_kg(), 0.0);
        }
        let total: f64 = radii.iter().map(|r| sphere_mass(2.0 * r)).sum();
        assert!((total - state.inserted_kg()).abs() < 1e-12);
        assert_eq!(state.inserted_count() as usize, radii.len());
    }

    /// An insertion of many particles asks whether to stop as it goes, and a stop carries the
    /// rest over as a particle that does not fit does.
    #[test]
    fn an_insertion_stops_when_asked_and_carries_the_rest_over() {
        let d = 0.001;
        let count = 3 * STOP_PROBE_PARTICLES;
        let kg = count as f64 * sphere_mass(d);
        let f = spec(FactoryTarget::UpToMass { kg }, SizeDistribution::mono(d));
        let mut state = FactoryState::new(&f, DENSITY);
        let asked = std::cell::Cell::new(0);
        let stop_at_second = || {
            asked.set(asked.get() + 1);
            asked.get() >= 2
        };
        let first = f.insertions_until(&mut state, 0.0, &[], &[], &stop_at_second);
        assert_eq!(first.len(), 2 * STOP_PROBE_PARTICLES - 1);
        assert!((state.unplaced_kg() + state.inserted_kg() - kg).abs() < 1e-9 * kg);
        assert!(!state.is_finished());
        let rest = f.insertions(&mut state, f.period_s, &[], &[]);
        assert_eq!(first.len() + rest.len(), count);
        assert!(state.is_finished());
        // The size distribution's mean and the expected count agree with what was inserted.
        let expected = f.expected_particles(1.0, DENSITY);
        assert!(
            (expected - count as f64).abs() < 1e-6 * expected,
            "{expected}"
        );
    }

    #[test]
    fn up_to_mass_stops_and_carries_over_what_does_not_fit() {
        let d = 0.01;
        // 0.1 m box holds a few hundred 10 mm spheres by random sequential addition; ask for
        // more than fits.
        let kg = 2000.0 * sphere_mass(d);
        let f = spec(FactoryTarget::UpToMass { kg }, SizeDistribution::mono(d));
        let mut state = FactoryState::new(&f, DENSITY);
        let first = f.insertions(&mut state, 0.0, &[], &[]);
        assert!(!first.is_empty() && first.len() < 2000);
        assert!(state.unplaced_kg() > 0.0);
        assert_eq!(state.failed_insertions(), 1);
        assert!(
            (state.unplaced_kg() + state.inserted_kg() - kg).abs() < 1e-9 * kg,
            "unplaced mass is carried"
        );
        assert!(!state.is_finished());
        // Not due again before the next period.
        assert!(f.insertions(&mut state, 0.005, &[], &[]).is_empty());
        // With the region emptied, the rest is inserted over the following periods.
        let mut t = 0.0;
        while !state.is_finished() {
            t += f.period_s;
            f.insertions(&mut state, t, &[], &[]);
            assert!(t < 1.0, "never finished");
        }
        assert!((state.inserted_kg() - kg).abs() <= 0.5 * sphere_mass(d));
        assert_eq!(state.next_time_s(&f), None);
        assert!(f.insertions(&mut state, t + 1.0, &[], &[]).is_empty());
    }

    #[test]
    fn keep_mass_inserts_the_shortfall_of_its_control_region() {
        let d = 0.005;
        let set_kg = 100.0 * sphere_mass(d);
        let control = Region::Box {
            min_m: DVec3::new(0.0, 0.0, -0.1),
            max_m: DVec3::splat(0.1),
        };
        let f = spec(
            FactoryTarget::KeepMass {
                kg: set_kg,
                control,
            },
            SizeDistribution::mono(d),
        );
        f.validate().unwrap();
        let mut state = FactoryState::new(&f, DENSITY);
        let mut positions: Vec<DVec3> = Vec::new();
        let mut radii: Vec<f64> = Vec::new();
        let present = |positions: &[DVec3]| {
            positions.iter().filter(|x| control.contains(**x)).count() as f64 * sphere_mass(d)
        };
        for k in 0..6 {
            state.set_control_mass_kg(present(&positions));
            for p in f.insertions(&mut state, k as f64 * f.period_s, &positions, &radii) {
                positions.push(p.position_m);
                radii.push(p.radius_m);
            }
            // Within half a particle of the set mass after each insertion.
            assert!(
                (present(&positions) - set_kg).abs() <= 0.5 * sphere_mass(d) + 1e-15,
                "insertion {k}: {} kg present, set {set_kg} kg",
                present(&positions)
            );
            // Discharge 30 particles below the control region between insertions.
            for x in positions.iter_mut().take(30 * (k + 1)).skip(30 * k) {
                x.z = -1.0;
            }
        }
        assert!((state.inserted_kg() - 250.0 * sphere_mass(d)).abs() <= sphere_mass(d));
        assert!(!state.is_finished());
        assert_eq!(f.total_kg(), None);
    }

    fn class_counts(basis: FractionBasis) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let diameters = [0.002, 0.004, 0.006];
        let fractions = [0.2, 0.3, 0.5];
        let sizes = SizeDistribution {
            classes: diameters
                .iter()
                .zip(fractions)
                .map(|(&diameter_m, fraction)| SizeClass {
                    diameter_m,
                    fraction,
                })
                .collect(),
            basis,
        };
        let mut f = spec(
            FactoryTarget::MassRate {
                kg_per_s: 2.0,
                total_kg: None,
            },
            sizes,
        );
        f.region = Region::Box {
            min_m: DVec3::ZERO,
            max_m: DVec3::splat(0.2),
        };
        let mut state = FactoryState::new(&f, DENSITY);
        let mut number = [0.0; 3];
        let mut volume = [0.0; 3];
        // Empty region each time: only the size draws matter.
        for k in 0..400 {
            for p in f.insertions(&mut state, k as f64 * f.period_s, &[], &[]) {
                let c = diameters
                    .iter()
                    .position(|d| (d - 2.0 * p.radius_m).abs() < 1e-12)
                    .unwrap();
                number[c] += 1.0;
                volume[c] += p.radius_m.powi(3);
            }
        }
        let n: f64 = number.iter().sum();
        let v: f64 = volume.iter().sum();
        assert!(n > 10_000.0, "{n} particles");
        (
            number.iter().map(|x| x / n).collect(),
            volume.iter().map(|x| x / v).collect(),
            fractions.to_vec(),
        )
    }

    #[test]
    fn size_fractions_by_number_match() {
        let (number, _, wanted) = class_counts(FractionBasis::Number);
        for (got, want) in number.iter().zip(wanted) {
            assert!((got - want).abs() < 0.02, "{number:?}");
        }
    }

    #[test]
    fn size_fractions_by_volume_match() {
        let (_, volume, wanted) = class_counts(FractionBasis::Volume);
        for (got, want) in volume.iter().zip(wanted) {
            assert!((got - want).abs() < 0.03, "{volume:?}");
        }
    }

    #[test]
    fn invalid_specs_are_refused() {
        let mut f = spec(
            FactoryTarget::UpToMass { kg: 1.0 },
            SizeDistribution::mono(0.5),
        );
        assert!(f
            .validate()
            .unwrap_err()
            .to_string()
            .contains("does not fit"));
        f.sizes = SizeDistribution::mono(0.01);
        f.period_s = 0.0;
        assert!(f.validate().unwrap_err().to_string().contains("period"));
        f.period_s = 0.01;
        f.target = FactoryTarget::MassRate {
            kg_per_s: -1.0,
            total_kg: None,
        };
        assert!(f.validate().is_err());
    }
}
