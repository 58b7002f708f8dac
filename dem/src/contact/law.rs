//! The force of one contact: Hertz normal force with restitution damping and no tension
//! clipping, Mindlin tangential spring with history, damping and Coulomb limit (LIGGGHTS scheme),
//! and the two rolling-resistance models.

use glam::DVec3;

use crate::material::PairLaw;

/// The Hertz–Mindlin law for `L` contacts side by side, in structure-of-arrays form so that
/// the compiler evaluates the lanes with SIMD instructions. Vectors are stored by component
/// (`[x, y, z]`, each `[f64; L]`). The pair loop fills whole batches; walls use one lane.
#[derive(Clone, Copy, Debug)]
pub struct ContactLanes<const L: usize> {
    /// Unit normal from j to i.
    pub normal: [[f64; L]; 3],
    /// Overlap δ > 0, m.
    pub overlap_m: [f64; L],
    /// Effective radius R*, m.
    pub radius_eff_m: [f64; L],
    /// Effective mass m*, kg.
    pub mass_eff_kg: [f64; L],
    /// Velocity of i's contact point relative to j's, m/s.
    pub velocity_m_s: [[f64; L]; 3],
    /// E* of the pair's law, Pa.
    pub e_star_pa: [f64; L],
    /// −2√(5/6) β of the pair's law.
    pub damping_factor: [f64; L],
    /// St/Sn of the pair's law.
    pub tangential_stiffness_ratio: [f64; L],
    /// √(St/Sn) of the pair's law.
    pub tangential_damping_ratio: [f64; L],
    /// μs of the pair's law.
    pub friction: [f64; L],
    /// Tangential displacement history, m (read and updated).
    pub shear_m: [[f64; L]; 3],
    /// Output: normal force along n, N (positive repulsive; slightly negative at the very end of
    /// unloading, as there is no tension clipping).
    pub normal_n: [f64; L],
    /// Output: tangential force on i, N.
    pub tangential_n: [[f64; L]; 3],
    /// Output: Hertz normal stiffness Sn = 2 E* √(R* δ), N/m.
    pub normal_stiffness_n_per_m: [f64; L],
}

impl<const L: usize> Default for ContactLanes<L> {
    fn default() -> Self {
        let zero = [0.0; L];
        Self {
            normal: [zero; 3],
            overlap_m: zero,
            radius_eff_m: zero,
            mass_eff_kg: zero,
            velocity_m_s: [zero; 3],
            e_star_pa: zero,
            damping_factor: zero,
            tangential_stiffness_ratio: zero,
            tangential_damping_ratio: zero,
            friction: zero,
            shear_m: [zero; 3],
            normal_n: zero,
            tangential_n: [zero; 3],
            normal_stiffness_n_per_m: zero,
        }
    }
}

impl<const L: usize> ContactLanes<L> {
    /// Sets the law coefficients of lane `l`.
    #[inline(always)]
    pub fn set_law(&mut self, l: usize, law: &PairLaw) {
        self.e_star_pa[l] = law.e_star_pa;
        self.damping_factor[l] = law.damping_factor;
        self.tangential_stiffness_ratio[l] = law.tangential_stiffness_ratio;
        self.tangential_damping_ratio[l] = law.tangential_damping_ratio;
        self.friction[l] = law.friction;
    }

    /// Evaluates every lane: normal force (Hertz with restitution damping), and with
    /// `TANGENTIAL` the Mindlin spring with damping, the Coulomb limit μs|Fn| on the whole
    /// tangential force and, when sliding, the spring reset to carry the limited force alone
    /// (LIGGGHTS' scheme, PHYSICS.md §2).
    #[inline(always)]
    pub fn evaluate<const TANGENTIAL: bool>(&mut self, dt_s: f64) {
        for l in 0..L {
            let n = [self.normal[0][l], self.normal[1][l], self.normal[2][l]];
            let v = [
                self.velocity_m_s[0][l],
                self.velocity_m_s[1][l],
                self.velocity_m_s[2][l],
            ];
            let overlap = self.overlap_m[l];
            let sn = 2.0 * self.e_star_pa[l] * (self.radius_eff_m[l] * overlap).sqrt();
            let vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
            // δ̇ = −vn (approach is positive); the damping coefficient is positive for e < 1.
            let normal_damping = self.damping_factor[l] * (sn * self.mass_eff_kg[l]).sqrt();
            let normal_n = (2.0 / 3.0) * sn * overlap - normal_damping * vn;
            self.normal_n[l] = normal_n;
            self.normal_stiffness_n_per_m[l] = sn;
            if TANGENTIAL {
                let vt = [v[0] - vn * n[0], v[1] - vn * n[1], v[2] - vn * n[2]];
                let mut xi = [
                    self.shear_m[0][l] + vt[0] * dt_s,
                    self.shear_m[1][l] + vt[1] * dt_s,
                    self.shear_m[2][l] + vt[2] * dt_s,
                ];
                let xn = xi[0] * n[0] + xi[1] * n[1] + xi[2] * n[2];
                for c in 0..3 {
                    xi[c] -= xn * n[c];
                }
                let st = sn * self.tangential_stiffness_ratio[l];
                let tangential_damping = normal_damping * self.tangential_damping_ratio[l];
                // Spring plus damping: the Coulomb limit bounds the whole tangential force.
                let trial = [
                    -st * xi[0] - tangential_damping * vt[0],
                    -st * xi[1] - tangential_damping * vt[1],
                    -st * xi[2] - tangential_damping * vt[2],
                ];
                let limit = self.friction[l] * normal_n.abs();
                let trial_sq = trial[0] * trial[0] + trial[1] * trial[1] + trial[2] * trial[2];
                let sliding = trial_sq > limit * limit;
                // Gross sliding: the force scaled to the limit and carried by the spring alone
                // (no damping while sliding). Both branches are computed: SIMD lanes differ.
                let scale = if sliding {
                    limit / trial_sq.max(f64::MIN_POSITIVE).sqrt()
                } else {
                    1.0
                };
                let spring_reset = -1.0 / st;
                for c in 0..3 {
                    let f = trial[c] * scale;
                    self.tangential_n[c][l] = f;
                    self.shear_m[c][l] = if sliding { f * spring_reset } else { xi[c] };
                }
            }
        }
    }
}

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

/// Hertz–Mindlin force on i of one contact (one lane of [`ContactLanes`]).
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
    let mut c = ContactLanes::<1>::default();
    for k in 0..3 {
        c.normal[k][0] = n[k];
        c.velocity_m_s[k][0] = relative_velocity_m_s[k];
        c.shear_m[k][0] = shear_m[k];
    }
    c.overlap_m[0] = overlap_m;
    c.radius_eff_m[0] = radius_eff_m;
    c.mass_eff_kg[0] = mass_eff_kg;
    c.set_law(0, law);
    c.evaluate::<TANGENTIAL>(dt_s);
    if TANGENTIAL {
        *shear_m = DVec3::new(c.shear_m[0][0], c.shear_m[1][0], c.shear_m[2][0]);
    }
    ContactForce {
        normal_n: c.normal_n[0],
        tangential_n: DVec3::new(
            c.tangential_n[0][0],
            c.tangential_n[1][0],
            c.tangential_n[2][0],
        ),
        normal_stiffness_n_per_m: c.normal_stiffness_n_per_m[0],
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
