//! Outlets: regions where particles leave the simulation.
//!
//! The solver applies its outlets at the start of a sub-step every [`OUTLET_INTERVAL_STEPS`]
//! sub-steps and whenever a factory inserts: every particle whose centre lies inside an outlet's
//! region (boundary included) is removed, and counted by the first outlet (in the order they
//! were added) that contains it.

use glam::DVec3;

use crate::region::Region;
use crate::DemError;

/// Sub-steps between two applications of the outlets (they are also applied whenever a
/// factory inserts).
pub const OUTLET_INTERVAL_STEPS: u64 = 100;

/// An outlet: a named region whose particles are removed.
#[derive(Clone, Debug, PartialEq)]
pub struct OutletSpec {
    /// Name used in errors and reports.
    pub name: String,
    /// Particles whose centre lies in this region are removed.
    pub region: Region,
}

impl OutletSpec {
    /// Checks the region; the error names the outlet.
    pub fn validate(&self) -> Result<(), DemError> {
        self.region
            .validate()
            .map_err(|e| DemError::InvalidInput(format!("outlet `{}`: {e}", self.name)))
    }

    /// For each centre (m), whether this outlet removes it.
    pub fn selects(&self, positions_m: &[DVec3]) -> Vec<bool> {
        positions_m
            .iter()
            .map(|x| self.region.contains(*x))
            .collect()
    }
}

/// What an outlet has removed so far. Part of the solver state.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OutletState {
    removed_kg: f64,
    removed_count: u64,
}

impl OutletState {
    /// Counts `count` particles of total mass `mass_kg` (kg) as removed.
    pub fn record(&mut self, count: usize, mass_kg: f64) {
        self.removed_count += count as u64;
        self.removed_kg += mass_kg;
    }

    /// Mass removed so far, kg.
    pub fn removed_kg(&self) -> f64 {
        self.removed_kg
    }

    /// Particles removed so far.
    pub fn removed_count(&self) -> u64 {
        self.removed_count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selects_the_centres_inside() {
        let o = OutletSpec {
            name: "drain".into(),
            region: Region::Box {
                min_m: DVec3::new(-1.0, -1.0, -1.0),
                max_m: DVec3::new(1.0, 1.0, 0.0),
            },
        };
        o.validate().unwrap();
        let sel = o.selects(&[DVec3::new(0.0, 0.0, -0.5), DVec3::new(0.0, 0.0, 0.5)]);
        assert_eq!(sel, vec![true, false]);
        let mut s = OutletState::default();
        s.record(2, 0.5);
        s.record(1, 0.25);
        assert_eq!(s.removed_count(), 3);
        assert_eq!(s.removed_kg(), 0.75);
    }

    use crate::factory::{FactorySpec, FactoryTarget, SizeDistribution};
    use crate::{Dem, NewParticle};

    fn solver() -> Dem {
        crate::test_support::glass_on_floor()
    }

    #[test]
    fn an_outlet_removes_and_counts() {
        let mut dem = solver();
        let mut mass_inside = 0.0;
        for k in 0..10 {
            let x = DVec3::new(0.02 * k as f64, 0.0, 0.1);
            dem.add_particle(&NewParticle {
                radius_m: 0.004,
                material: 0,
                position_m: x,
                velocity_m_s: DVec3::ZERO,
                spin_rad_s: DVec3::ZERO,
            })
            .unwrap();
            if x.x > 0.09 {
                mass_inside += dem.particles().mass_kg[k];
            }
        }
        dem.add_outlet(OutletSpec {
            name: "right".into(),
            region: Region::Box {
                min_m: DVec3::new(0.09, -1.0, -1.0),
                max_m: DVec3::new(1.0, 1.0, 1.0),
            },
        })
        .unwrap();
        dem.advance(10.0 * dem.config().dt_s).unwrap();
        assert_eq!(dem.particles().len(), 5);
        assert_eq!(dem.outlet_states()[0].removed_count(), 5);
        assert!((dem.removed_mass_kg()[0] - mass_inside).abs() < 1e-15);
        assert!(dem.particles().position_m.iter().all(|x| x.x < 0.09));
    }

    #[test]
    fn factory_and_outlet_in_the_solver_keep_mass_and_restore_bit_for_bit() {
        let mut dem = solver();
        dem.add_factory(FactorySpec {
            name: "feed".into(),
            region: Region::Box {
                min_m: DVec3::new(-0.05, -0.05, 0.05),
                max_m: DVec3::new(0.05, 0.05, 0.1),
            },
            material: 0,
            sizes: SizeDistribution::mono(0.006),
            target: FactoryTarget::MassRate {
                kg_per_s: 2.0,
                total_kg: None,
            },
            velocity_m_s: DVec3::new(1.0, 0.0, 0.0),
            period_s: 2e-3,
            start_s: 0.0,
            seed: 3,
        })
        .unwrap();
        dem.add_outlet(OutletSpec {
            name: "side".into(),
            region: Region::Box {
                min_m: DVec3::new(0.045, -1.0, -1.0),
                max_m: DVec3::new(1.0, 1.0, 1.0),
            },
        })
        .unwrap();
        let h = 500.0 * dem.config().dt_s;
        dem.advance(h).unwrap();
        let snapshot = dem.get_state();
        dem.advance(h).unwrap();
        dem.advance(h).unwrap();
        let inserted = dem.inserted_mass_kg()[0];
        let removed = dem.removed_mass_kg()[0];
        assert!(inserted > 0.0 && removed > 0.0, "{inserted} {removed}");
        let present = dem.particles().total_mass_kg();
        assert!((inserted - removed - present).abs() < 1e-12 * inserted);
        // 2 kg/s over 30 ms: 15 insertions (0, 2, … 28 ms), each owing up to the end of its
        // 2 ms period.
        let owed = 2.0 * 15.0 * 2e-3;
        let particle = 2500.0 * crate::sphere_volume_m3(0.006);
        assert!((inserted - owed).abs() <= particle, "{inserted} vs {owed}");
        let end = dem.particles().clone();
        dem.set_state(snapshot).unwrap();
        dem.advance(h).unwrap();
        dem.advance(h).unwrap();
        assert_eq!(dem.particles().position_m, end.position_m);
        assert_eq!(dem.particles().id, end.id);
        assert_eq!(dem.inserted_mass_kg()[0], inserted);
        assert_eq!(dem.removed_mass_kg()[0], removed);
    }
}
