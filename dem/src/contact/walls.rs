//! The particle–wall loop: each particle against its wall candidates.

use glam::DVec3;

use super::law::{epsd_torque, hertz_mindlin};
use super::pairs::{LoopSettings, ParticleView};
use super::rolling_tag;
use crate::body::{BodyState, Wrench};
use crate::neighbor::WallHistory;
use crate::wall::Touches;
use crate::Wall;

/// Adds the wall contacts of particle `i` to `force`/`torque`, updates each candidate's history
/// and writes the wrench each candidate puts on its wall's body (force, torque about the body
/// origin, rolling torque separately).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn particle_walls<const TANGENTIAL: bool, const ROLLING: u8>(
    p: &ParticleView,
    s: &LoopSettings,
    walls: &[Wall],
    bodies: &[BodyState],
    i: usize,
    candidate_wall: &[u32],
    history: &mut [WallHistory],
    wrench_out: &mut [Wrench],
    force: &mut DVec3,
    torque: &mut DVec3,
) {
    let xi = p.position_m[i];
    let vi = p.velocity_m_s[i];
    let wi = p.spin_rad_s[i];
    let ri = p.radius_m[i];
    let mi = p.mass_kg[i];
    let mut touches = Touches::new();
    for (c, &w) in candidate_wall.iter().enumerate() {
        let wall = &walls[w as usize];
        let body = &bodies[wall.body];
        touches.clear();
        wall.shape.touches(body.to_local(xi), ri, &mut touches);
        let old = history[c];
        let mut new = WallHistory::default();
        let mut wrench = Wrench::default();
        for t in touches.as_slice() {
            let n = body.orientation * t.normal;
            let point = body.to_world(t.point);
            let lever = ri - t.overlap_m;
            let v_rel = vi - lever * wi.cross(n) - body.point_velocity(point);
            let law = s.laws.law(p.material[i], wall.material);
            let (mut shear, mut rolling) = old.find(t.element);
            let cf =
                hertz_mindlin::<TANGENTIAL>(law, n, t.overlap_m, ri, mi, v_rel, s.dt_s, &mut shear);
            let f = cf.normal_n * n + cf.tangential_n;
            let mut rolling_torque = DVec3::ZERO;
            if ROLLING == rolling_tag::CONSTANT_TORQUE {
                rolling_torque =
                    -(law.rolling_friction * cf.normal_n.abs() * lever) * p.spin_direction[i];
            } else if ROLLING == rolling_tag::EPSD {
                rolling_torque = epsd_torque(
                    law,
                    s.rolling_damping_ratio,
                    n,
                    &cf,
                    ri,
                    wi - body.spin_rad_s,
                    1.4 * mi * ri * ri,
                    s.dt_s,
                    &mut rolling,
                );
            }
            *force += f;
            *torque += rolling_torque;
            if TANGENTIAL {
                *torque -= lever * n.cross(cf.tangential_n);
            }
            wrench.force_n -= f;
            wrench.torque_nm -= (point - body.position_m).cross(f);
            wrench.rolling_torque_nm -= rolling_torque;
            let k = new.len as usize;
            new.element[k] = t.element;
            new.shear_m[k] = shear;
            new.rolling_nm[k] = rolling;
            new.len += 1;
        }
        history[c] = new;
        wrench_out[c] = wrench;
    }
}
