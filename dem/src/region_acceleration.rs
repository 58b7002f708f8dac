//! An extra acceleration of the particles inside a region, on top of gravity (LIGGGHTS's
//! `fix addforce` with a region): e.g. the equivalent overburden pressure on a hopper column,
//! where the particles of the column's top layer weigh more so that the column below carries the
//! weight of the part of the hopper that is not simulated.

use glam::DVec3;

use crate::region::Region;
use crate::DemError;

/// Particles whose centres lie in `region` accelerate by `acceleration_m_s2` more than gravity
/// alone gives them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionAcceleration {
    /// Where the acceleration acts (world frame).
    pub region: Region,
    /// The extra acceleration, m/s².
    pub acceleration_m_s2: DVec3,
}

impl RegionAcceleration {
    /// Checks the region and that the acceleration is finite.
    pub fn validate(&self) -> Result<(), DemError> {
        self.region.validate()?;
        if !self.acceleration_m_s2.is_finite() {
            return Err(DemError::InvalidInput(format!(
                "region acceleration {} m/s² is not finite",
                self.acceleration_m_s2
            )));
        }
        Ok(())
    }

    /// The acceleration of a particle at `position_m` besides its contacts: `gravity_m_s2`,
    /// plus the extra one inside the region, m/s².
    #[inline]
    pub fn total_at(zone: &Option<Self>, gravity_m_s2: DVec3, position_m: DVec3) -> DVec3 {
        match zone {
            Some(z) if z.region.contains(position_m) => gravity_m_s2 + z.acceleration_m_s2,
            _ => gravity_m_s2,
        }
    }
}
