//! The Hertz–Mindlin contact law (PHYSICS.md §2) and the loops that apply it.
//!
//! `law.rs` holds the force of one contact; `pairs.rs` the particle–particle loop over the
//! Verlet list; `walls.rs` the particle–wall loop. Both loops are generic over the scene's
//! [`Features`] so that a feature the scene does not use costs nothing.

use glam::DVec3;

pub mod law;
pub mod pairs;
pub mod walls;

/// Rolling-resistance model of a scene.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum RollingModel {
    /// No rolling resistance.
    #[default]
    None,
    /// EDEM "standard" / LIGGGHTS `cdt` (type A): constant torque μr |Fn| R' against the
    /// body's own spin.
    ConstantTorque,
    /// Elastic–plastic spring–dashpot (type C, Ai et al. 2011), with viscous damping ratio
    /// `damping_ratio` below full mobilisation.
    Epsd {
        /// Viscous damping ratio η of the rolling dashpot (dimensionless).
        damping_ratio: f64,
    },
}

/// Const tags of the rolling model, for kernel specialisation.
pub mod rolling_tag {
    /// No rolling resistance.
    pub const NONE: u8 = 0;
    /// Constant directional torque.
    pub const CONSTANT_TORQUE: u8 = 1;
    /// Elastic–plastic spring–dashpot.
    pub const EPSD: u8 = 2;
}

impl RollingModel {
    /// The const tag of this model.
    pub fn tag(&self) -> u8 {
        match self {
            RollingModel::None => rolling_tag::NONE,
            RollingModel::ConstantTorque => rolling_tag::CONSTANT_TORQUE,
            RollingModel::Epsd { .. } => rolling_tag::EPSD,
        }
    }

    /// η of the EPSD model (zero for the others).
    pub fn damping_ratio(&self) -> f64 {
        match self {
            RollingModel::Epsd { damping_ratio } => *damping_ratio,
            _ => 0.0,
        }
    }
}

/// The features a scene uses, fixed at scene load; they select the specialised kernel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Features {
    /// Tangential (Mindlin) force with history: off when every friction coefficient is zero.
    pub tangential: bool,
    /// Rolling-resistance model.
    pub rolling: RollingModel,
    /// Periodic boundary along one axis.
    pub periodic: bool,
}

/// What the contact loops read of one particle, packed into two cache lines so that a partner
/// costs two line fetches, not one per array. Refreshed from the particle arrays after every
/// drift and every slot renumbering.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(64))]
pub struct Kinematics {
    /// Centre position, m.
    pub position_m: DVec3,
    /// Radius, m.
    pub radius_m: f64,
    /// Velocity, m/s.
    pub velocity_m_s: DVec3,
    /// 1 / mass, 1/kg.
    pub inv_mass_per_kg: f64,
    /// Angular velocity, rad/s.
    pub spin_rad_s: DVec3,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Unit vector along the spin (zero without spin), for the constant-torque rolling model.
    pub spin_direction: DVec3,
    /// Material index.
    pub material: u16,
}

impl Kinematics {
    /// The packed data of a particle; `spin_direction` is left zero unless `with_direction`.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        position_m: DVec3,
        velocity_m_s: DVec3,
        spin_rad_s: DVec3,
        radius_m: f64,
        mass_kg: f64,
        inv_mass_per_kg: f64,
        material: u16,
        with_direction: bool,
    ) -> Self {
        Self {
            position_m,
            radius_m,
            velocity_m_s,
            inv_mass_per_kg,
            spin_rad_s,
            mass_kg,
            spin_direction: if with_direction {
                law::spin_direction(spin_rad_s)
            } else {
                DVec3::ZERO
            },
            material,
        }
    }
}
