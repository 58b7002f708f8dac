//! The force of one contact: Hertz normal force with restitution damping and no tension
//! clipping, Mindlin tangential spring with history, damping and Coulomb limit (LIGGGHTS scheme),
//! and the two rolling-resistance models.

use glam::DVec3;

use crate::material::PairLaw;

/// Normal and tangential force on body i of one contact.
#[derive(Clone, Copy, Debug)]
pub struct ContactForce {
    /// Normal force along n (from j to i), N; positive is repulsive. It may be slightly
    /// negative at the end of unloading: there is no tension clipping.
    pub normal_n: f64,
    /// Tangential force on i, N.
    pub tangential_n: DVec3,
    /// Hertz normal stiffness Sn = 2 E* √(R* δ), N/m (used by the EPSD rolling model).
    pub normal_stiffness_n_per_m: f64,
}

/// Hertz–Mindlin force on i.
///
/// `n`: unit normal from j to i; `overlap_m` > 0; `relative_velocity_m_s`: velocity of i's
/// contact point relative to j's; `shear_m`: tangential displacement history (updated).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn hertz_mindlin<const TANGENTIAL: bool>(
    law: &PairLaw,
    n: DVec3,
    overlap_m: f64,
    radius_eff_m: f64,
    mass_eff_kg: f64,
    relative_velocity_m_s: DVec3,
    dt_s: f64,
    shear_m: &mut DVec3,
) -> ContactForce {
    let sqrt_rd = (radius_eff_m * overlap_m).sqrt();
    let sn = 2.0 * law.e_star_pa * sqrt_rd;
    let vn = relative_velocity_m_s.dot(n);
    // δ̇ = −vn (approach is positive); the damping coefficient is positive for e < 1.
    let normal_damping = law.damping_factor * (sn * mass_eff_kg).sqrt();
    let normal_n = (2.0 / 3.0) * sn * overlap_m - normal_damping * vn;
    let mut tangential_n = DVec3::ZERO;
    if TANGENTIAL {
        let vt = relative_velocity_m_s - vn * n;
        let mut xi = *shear_m + vt * dt_s;
        xi -= xi.dot(n) * n;
        let st = sn * law.tangential_stiffness_ratio;
        // Spring plus damping: the Coulomb limit bounds the whole tangential force.
        let trial = -st * xi - (normal_damping * law.tangential_damping_ratio) * vt;
        let limit = law.friction * normal_n.abs();
        let trial_sq = trial.length_squared();
        if trial_sq > limit * limit {
            // Gross sliding: the force scaled to the Coulomb limit and carried by the spring
            // alone (no damping while sliding).
            tangential_n = trial * (limit / trial_sq.sqrt());
            xi = tangential_n * (-1.0 / st);
        } else {
            tangential_n = trial;
        }
        *shear_m = xi;
    }
    ContactForce {
        normal_n,
        tangential_n,
        normal_stiffness_n_per_m: sn,
    }
}

/// EPSD (type C) rolling torque on i (the torque on j is its negative).
///
/// `relative_spin_rad_s` = ωi − ωj; `rolling_nm`: the spring torque history (updated);
/// `rolling_inertia_kg_m2`: the effective rolling inertia (1/(Ii + mi ri²) + 1/(Ij + mj rj²))⁻¹.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn epsd_torque(
    law: &PairLaw,
    damping_ratio: f64,
    n: DVec3,
    contact: &ContactForce,
    radius_eff_m: f64,
    relative_spin_rad_s: DVec3,
    rolling_inertia_kg_m2: f64,
    dt_s: f64,
    rolling_nm: &mut DVec3,
) -> DVec3 {
    // Secant Hertz stiffness Fn/δ = (2/3) Sn stands for the linear kn of Ai et al.
    let kn = (2.0 / 3.0) * contact.normal_stiffness_n_per_m;
    let mu_r = law.rolling_friction;
    let kr = 2.25 * kn * mu_r * mu_r * radius_eff_m * radius_eff_m;
    let wt = relative_spin_rad_s - relative_spin_rad_s.dot(n) * n;
    let mut spring = *rolling_nm - kr * wt * dt_s;
    spring -= spring.dot(n) * n;
    let limit = mu_r * radius_eff_m * contact.normal_n.abs();
    let spring_sq = spring.length_squared();
    let torque = if spring_sq > limit * limit {
        spring *= limit / spring_sq.sqrt();
        spring
    } else {
        spring - damping_ratio * 2.0 * (rolling_inertia_kg_m2 * kr).sqrt() * wt
    };
    *rolling_nm = spring;
    torque
}

/// Unit vector along `spin`, or zero for no spin (the constant-torque model's direction).
#[inline(always)]
pub fn spin_direction(spin_rad_s: DVec3) -> DVec3 {
    let len_sq = spin_rad_s.length_squared();
    if len_sq > 0.0 {
        spin_rad_s * (1.0 / len_sq.sqrt())
    } else {
        DVec3::ZERO
    }
}
