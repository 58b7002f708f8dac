//! The particle–particle loop over the Verlet list.
//!
//! Pass one, per chunk of owner particles: every listed pair's force; the owner side and the
//! partner side of a pair inside the chunk are summed in place, the partner side of a pair
//! reaching into another chunk is stored per pair. Pass two (in `solver`) gathers the stored
//! partner sides through the reverse list, in pair order. Chunks depend on the particle count
//! only, no particle is written by two threads and every sum has a fixed order, so results do
//! not depend on the thread count.

use glam::DVec3;

use super::law::{epsd_torque, hertz_mindlin};
use super::{rolling_tag, Kinematics};
use crate::material::MaterialTable;
use crate::neighbor::Periodic;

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
    /// Force on each particle of the chunk (written: gravity plus the pairs inside the chunk), N.
    pub force_n: &'a mut [DVec3],
    /// Torque on each particle of the chunk (written), N·m.
    pub torque_nm: &'a mut [DVec3],
    /// Tangential history of the chunk's pairs.
    pub shear_m: &'a mut [DVec3],
    /// EPSD history of the chunk's pairs (empty unless EPSD).
    pub rolling_nm: &'a mut [DVec3],
    /// The chunk's partner-buffer segment: force on the partner of each crossing pair (written), N.
    pub partner_force_n: &'a mut [DVec3],
    /// The chunk's partner-buffer segment: torque on the partner of each crossing pair, N·m.
    pub partner_torque_nm: &'a mut [DVec3],
    /// First partner-buffer slot of the segment.
    pub cross_base: usize,
}

/// Pass one over the owners of `chunk`; `offsets`/`partner` are the pair list's CSR.
#[inline(never)]
pub fn owner_pass<const TANGENTIAL: bool, const ROLLING: u8, const PERIODIC: bool>(
    p: &[Kinematics],
    s: &LoopSettings,
    offsets: &[u32],
    partner: &[u32],
    cross_slot: &[u32],
    chunk: PairChunk,
) {
    let pair_base = offsets[chunk.first] as usize;
    let dt = s.dt_s;
    let len = chunk.force_n.len();
    for local in 0..len {
        chunk.force_n[local] = p[chunk.first + local].mass_kg * s.gravity_m_s2;
        chunk.torque_nm[local] = DVec3::ZERO;
    }
    chunk.partner_force_n.fill(DVec3::ZERO);
    chunk.partner_torque_nm.fill(DVec3::ZERO);
    for local in 0..len {
        let i = chunk.first + local;
        let pi = &p[i];
        let (xi, vi, wi, ri) = (pi.position_m, pi.velocity_m_s, pi.spin_rad_s, pi.radius_m);
        let mut force = DVec3::ZERO;
        let mut torque = DVec3::ZERO;
        for k in offsets[i] as usize..offsets[i + 1] as usize {
            let kl = k - pair_base;
            let j = partner[k] as usize;
            let pj = &p[j];
            let mut d = xi - pj.position_m;
            if PERIODIC {
                if let Some(pb) = s.periodic {
                    d = pb.minimum_image(d);
                }
            }
            let rj = pj.radius_m;
            let rsum = ri + rj;
            let dist_sq = d.length_squared();
            if dist_sq >= rsum * rsum {
                chunk.shear_m[kl] = DVec3::ZERO;
                if ROLLING == rolling_tag::EPSD {
                    chunk.rolling_nm[kl] = DVec3::ZERO;
                }
                continue;
            }
            let dist = dist_sq.sqrt();
            // One division, not glam's three.
            let n = d * (1.0 / dist);
            let overlap = rsum - dist;
            let lever_i = ri - 0.5 * overlap;
            let lever_j = rj - 0.5 * overlap;
            let radius_eff = ri * rj / rsum;
            let mass_eff = 1.0 / (pi.inv_mass_per_kg + pj.inv_mass_per_kg);
            let wj = pj.spin_rad_s;
            let v_rel = vi - pj.velocity_m_s - (lever_i * wi + lever_j * wj).cross(n);
            let law = s.laws.law(pi.material, pj.material);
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
                torque_i -= (m * lever_i) * pi.spin_direction;
                torque_j -= (m * lever_j) * pj.spin_direction;
            } else if ROLLING == rolling_tag::EPSD {
                let inertia_i = 1.4 * pi.mass_kg * ri * ri;
                let inertia_j = 1.4 * pj.mass_kg * rj * rj;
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
            let j_local = j.wrapping_sub(chunk.first);
            if j_local < len {
                chunk.force_n[j_local] -= f;
                chunk.torque_nm[j_local] += torque_j;
            } else {
                let slot = cross_slot[k] as usize - chunk.cross_base;
                chunk.partner_force_n[slot] = -f;
                chunk.partner_torque_nm[slot] = torque_j;
            }
        }
        chunk.force_n[local] += force;
        chunk.torque_nm[local] += torque;
    }
}
