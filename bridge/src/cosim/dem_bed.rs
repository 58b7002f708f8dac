//! The DEM as the bed of the coupling: the floating roll is one of the solver's bodies, posed from
//! the MBD's state; every other body follows its prescribed velocities.

use glam::{DQuat, DVec3};
use hpgr_dem::{BodyMotion, BodyState, Dem};
use hpgr_mbd::floating_roll::RollState;

use super::bed::{Bed, BedLoad, BedState, RollMotion};
use super::CosimError;

/// The DEM solver as a [`Bed`] (borrowed for the run: it stays the scene's when the run ends).
///
/// The floating roll's body is posed as `position = p0 + x e_x`, `orientation = R_z(ψ) R_y(θ) q0`
/// (p0, q0: its pose when the bed is made, where the MBD unit's x, ψ and spin angle θ are zero;
/// its axis q0 e_y along y, as the scene checks), with velocity `ẋ e_x` and angular velocity
/// `ψ̇ e_z + R_z(ψ) ω e_y`. The load on the roll is the solver's impulse-averaged wrench on that
/// body, rolling-resistance couples included: force x, moment z about its origin (the roll
/// centre), torque about the roll axis (at the interval's mid-skew).
pub struct DemBed<'a> {
    dem: &'a mut Dem,
    floating_body: usize,
    base_position_m: DVec3,
    base_orientation: DQuat,
    /// Prescribed (velocity m/s, angular velocity rad/s) of every body (the floating one's unused).
    prescribed: Vec<(DVec3, DVec3)>,
}

impl<'a> DemBed<'a> {
    /// The bed of `dem` whose body `floating_body` is the floating roll (at its pose at x = 0,
    /// ψ = 0 now); every other body `b` moves with `prescribed[b]`.
    pub fn new(
        dem: &'a mut Dem,
        floating_body: usize,
        prescribed: Vec<(DVec3, DVec3)>,
    ) -> Result<Self, CosimError> {
        let base = *dem.bodies().get(floating_body).ok_or_else(|| {
            CosimError::Settings(format!("the DEM has no body number {floating_body}"))
        })?;
        if prescribed.len() != dem.bodies().len() {
            return Err(CosimError::Settings(format!(
                "{} prescribed motions for {} bodies",
                prescribed.len(),
                dem.bodies().len()
            )));
        }
        Ok(Self {
            dem,
            floating_body,
            base_position_m: base.position_m,
            base_orientation: base.orientation,
            prescribed,
        })
    }

    /// The solver.
    pub fn dem(&self) -> &Dem {
        self.dem
    }

    /// The solver, mutably (between steps).
    pub fn dem_mut(&mut self) -> &mut Dem {
        self.dem
    }

    /// Index of the floating roll's body.
    pub fn floating_body(&self) -> usize {
        self.floating_body
    }

    /// The floating body's pose and velocity for roll state `s`.
    pub fn body_state(&self, s: &RollState) -> BodyState {
        let skew = DQuat::from_rotation_z(s.psi_rad);
        BodyState {
            position_m: self.base_position_m + DVec3::X * s.x_m,
            orientation: (skew * DQuat::from_rotation_y(s.spin_angle_rad) * self.base_orientation)
                .normalize(),
            velocity_m_s: DVec3::X * s.v_x_m_per_s,
            spin_rad_s: DVec3::Z * s.psi_rate_rad_per_s + skew * (DVec3::Y * s.spin_rate_rad_per_s),
        }
    }
}

impl Bed for DemBed<'_> {
    fn dt_s(&self) -> f64 {
        self.dem.config().dt_s
    }

    fn time_s(&self) -> f64 {
        self.dem.time_s()
    }

    fn body_names(&self) -> Vec<String> {
        self.dem.body_names().to_vec()
    }

    fn advance(&mut self, motion: &RollMotion, h_s: f64) -> Result<BedLoad, CosimError> {
        let time_s = self.dem.time_s();
        let dem_err = |source| CosimError::Dem { time_s, source };
        for b in 0..self.dem.bodies().len() {
            let body_motion = if b == self.floating_body {
                BodyMotion {
                    start: self.body_state(&motion.start),
                    end: self.body_state(&motion.at(h_s)),
                    duration_s: h_s,
                }
            } else {
                let (velocity_m_s, spin_rad_s) = self.prescribed[b];
                let state = BodyState {
                    velocity_m_s,
                    spin_rad_s,
                    ..self.dem.bodies()[b]
                };
                BodyMotion::steady(state, h_s)
            };
            self.dem.set_body_motion(b, body_motion).map_err(dem_err)?;
        }
        let report = self.dem.advance(h_s).map_err(dem_err)?;
        let w = report.wrench[self.floating_body];
        // The roll feels the rolling-resistance couples too (they are kept apart in the wrench
        // only so that power can exclude them, as EDEM's does).
        let torque_nm = w.torque_nm + w.rolling_torque_nm;
        let axis = DQuat::from_rotation_z(motion.at(0.5 * h_s).psi_rad) * DVec3::Y;
        Ok(BedLoad {
            force_x_n: w.force_n.x,
            moment_z_n_m: torque_nm.z,
            torque_spin_n_m: torque_nm.dot(axis),
            wrenches: report.wrench,
            force_profile_n: report.force_profile_n,
        })
    }

    fn get_state(&self) -> BedState {
        BedState(Box::new(self.dem.get_state()))
    }

    fn set_state(&mut self, state: &BedState) -> Result<(), CosimError> {
        let dem_state = state
            .0
            .downcast_ref::<hpgr_dem::DemState>()
            .ok_or_else(|| CosimError::State("the snapshot is not a DEM bed's".into()))?;
        let time_s = dem_state.time_s;
        self.dem
            .set_state(dem_state.clone())
            .map_err(|source| CosimError::Dem { time_s, source })
    }
}
