//! The particle–particle loop over the Verlet list.
//!
//! Pass one, per owner particle: every listed pair's force; the owner side is summed at once,
//! the partner side is stored per pair. Pass two (in `solver`) gathers the stored partner sides
//! through the reverse list, in pair order. No particle is written by two threads and every
//! sum has a fixed order, so results do not depend on the thread count.

use glam::DVec3;

use super::law::{epsd_torque, hertz_mindlin};
use super::rolling_tag;
use crate::material::MaterialTable;
use crate::neighbor::Periodic;

/// Read-only particle data the contact loops need, by slot.
#[derive(Clone, Copy)]
pub struct ParticleView<'a> {
    /// Centre positions, m.
    pub position_m: &'a [DVec3],
    /// Velocities, m/s.
    pub velocity_m_s: &'a [DVec3],
    /// Angular velocities, rad/s.
    pub spin_rad_s: &'a [DVec3],
    /// Unit spin directions (constant-torque rolling model only; else empty).
    pub spin_direction: &'a [DVec3],
    /// Radii, m.
    pub radius_m: &'a [f64],
    /// Masses, kg.
    pub mass_kg: &'a [f64],
    /// Inverse masses, 1/kg.
    pub inv_mass_per_kg: &'a [f64],
    /// Material indices.
    pub material: &'a [u16],
}

/// Settings of the contact loops for one force evaluation.
#[derive(Clone, Copy)]
pub struct LoopSettings<'a> {
    /// Contact laws by material pair.
    pub laws: &'a MaterialTable,
    /// Time step, s.
    pub dt_s: f64,
    /// EPSD viscous damping ratio.
    pub rolling_damping_ratio: f64,
    /// Periodic boundary, when the kernel is the periodic one.
    pub periodic: Option<Periodic>,
    /// Gravitational acceleration, m/s².
    pub gravity_m_s2: DVec3,
}

/// Mutable pair data of one owner chunk.
pub struct PairChunk<'a> {
    /// Slot of the chunk's first owner.
    pub first: usize,
    /// Force on each owner (written: gravity plus owner sides), N.
    pub force_n: &'a mut [DVec3],
    /// Torque on each owner (written), N·m.
    pub torque_nm: &'a mut [DVec3],
    /// Tangential history of the chunk's pairs.
    pub shear_m: &'a mut [DVec3],
    /// EPSD history of the chunk's pairs (empty unless EPSD).
    pub rolling_nm: &'a mut [DVec3],
    /// Force on the partner of each pair (written), N.
    pub partner_force_n: &'a mut [DVec3],
    /// Torque on the partner of each pair (written), N·m.
    pub partner_torque_nm: &'a mut [DVec3],
}

/// Pass one over the owners of `chunk`; `offsets`/`partner` are the pair list's CSR.
#[inline(never)]
pub fn owner_pass<const TANGENTIAL: bool, const ROLLING: u8, const PERIODIC: bool>(
    p: &ParticleView,
    s: &LoopSettings,
    offsets: &[u32],
    partner: &[u32],
    chunk: PairChunk,
) {
    let pair_base = offsets[chunk.first] as usize;
    let dt = s.dt_s;
    for local in 0..chunk.force_n.len() {
        let i = chunk.first + local;
        let xi = p.position_m[i];
        let vi = p.velocity_m_s[i];
        let wi = p.spin_rad_s[i];
        let ri = p.radius_m[i];
        let inv_mi = p.inv_mass_per_kg[i];
        let mat_i = p.material[i];
        let mut force = p.mass_kg[i] * s.gravity_m_s2;
        let mut torque = DVec3::ZERO;
        for k in offsets[i] as usize..offsets[i + 1] as usize {
            let kl = k - pair_base;
            let j = partner[k] as usize;
            let mut d = xi - p.position_m[j];
            if PERIODIC {
                if let Some(pb) = s.periodic {
                    d = pb.minimum_image(d);
                }
            }
            let rj = p.radius_m[j];
            let rsum = ri + rj;
            let dist_sq = d.length_squared();
            if dist_sq >= rsum * rsum {
                chunk.shear_m[kl] = DVec3::ZERO;
                if ROLLING == rolling_tag::EPSD {
                    chunk.rolling_nm[kl] = DVec3::ZERO;
                }
                chunk.partner_force_n[kl] = DVec3::ZERO;
                chunk.partner_torque_nm[kl] = DVec3::ZERO;
                continue;
            }
            let dist = dist_sq.sqrt();
            let n = d / dist;
            let overlap = rsum - dist;
            let lever_i = ri - 0.5 * overlap;
            let lever_j = rj - 0.5 * overlap;
            let radius_eff = ri * rj / rsum;
            let mass_eff = 1.0 / (inv_mi + p.inv_mass_per_kg[j]);
            let wj = p.spin_rad_s[j];
            let v_rel = vi - p.velocity_m_s[j] - (lever_i * wi + lever_j * wj).cross(n);
            let law = s.laws.law(mat_i, p.material[j]);
            let c = hertz_mindlin::<TANGENTIAL>(
                law,
                n,
                overlap,
                radius_eff,
                mass_eff,
                v_rel,
                dt,
                &mut chunk.shear_m[kl],
            );
            let f = c.normal_n * n + c.tangential_n;
            let mut torque_i = DVec3::ZERO;
            let mut torque_j = DVec3::ZERO;
            if TANGENTIAL {
                let arm = -n.cross(c.tangential_n);
                torque_i = lever_i * arm;
                torque_j = lever_j * arm;
            }
            if ROLLING == rolling_tag::CONSTANT_TORQUE {
                let m = law.rolling_friction * c.normal_n.abs();
                torque_i -= (m * lever_i) * p.spin_direction[i];
                torque_j -= (m * lever_j) * p.spin_direction[j];
            } else if ROLLING == rolling_tag::EPSD {
                let inertia_i = 1.4 * p.mass_kg[i] * ri * ri;
                let inertia_j = 1.4 * p.mass_kg[j] * rj * rj;
                let m = epsd_torque(
                    law,
                    s.rolling_damping_ratio,
                    n,
                    &c,
                    radius_eff,
                    wi - wj,
                    inertia_i * inertia_j / (inertia_i + inertia_j),
                    dt,
                    &mut chunk.rolling_nm[kl],
                );
                torque_i += m;
                torque_j -= m;
            }
            force += f;
            torque += torque_i;
            chunk.partner_force_n[kl] = -f;
            chunk.partner_torque_nm[kl] = torque_j;
        }
        chunk.force_n[local] = force;
        chunk.torque_nm[local] = torque;
    }
}
