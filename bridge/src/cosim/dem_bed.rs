//! The DEM as the bed of the coupling: the floating roll is one of the solver's bodies, posed from
//! the MBD's state; hinged bodies (spring-loaded cheek plates) turn as the bed integrates them;
//! every other body follows its prescribed velocities.

use glam::{DQuat, DVec3};
use hpgr_dem::{BodyMotion, BodyState, Dem, DemState};
use hpgr_mbd::floating_roll::RollState;

use super::bed::{decode, encode, Bed, BedLoad, BedState, RollMotion};
use super::hinge::{Hinge, HingeState};
use super::CosimError;

/// DEM steps per hinge update at most: the hinge sees the bed's torque this often.
pub const HINGE_SUBSTEP_STEPS: u64 = 10;

/// The hinged bodies of a bed: each hinge, its pose at θ = 0 and its state.
struct Hinges {
    hinges: Vec<Hinge>,
    bases: Vec<BodyState>,
    states: Vec<HingeState>,
}

/// A [`DemBed`]'s snapshot: the solver's and the hinges' states.
#[derive(serde::Serialize, serde::Deserialize)]
struct DemBedState {
    dem: DemState,
    hinges: Vec<HingeState>,
}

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
    /// Prescribed (velocity m/s, angular velocity rad/s) of every body (the floating one's and
    /// the hinged ones' unused).
    prescribed: Vec<(DVec3, DVec3)>,
    hinges: Hinges,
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
            hinges: Hinges {
                hinges: Vec::new(),
                bases: Vec::new(),
                states: Vec::new(),
            },
        })
    }

    /// The bed with `hinges` turning their bodies (each at θ = 0 now); none may be the floating
    /// roll or repeat a body.
    pub fn with_hinges(mut self, hinges: Vec<Hinge>) -> Result<Self, CosimError> {
        let bodies = self.dem.bodies();
        for (k, h) in hinges.iter().enumerate() {
            if h.body >= bodies.len() || h.body == self.floating_body {
                return Err(CosimError::Settings(format!(
                    "hinge {k}: body {} is not a body of the DEM other than the floating roll",
                    h.body
                )));
            }
            if hinges[..k].iter().any(|o| o.body == h.body) {
                return Err(CosimError::Settings(format!(
                    "hinge {k}: body {} has another hinge",
                    h.body
                )));
            }
        }
        self.hinges.bases = hinges.iter().map(|h| bodies[h.body]).collect();
        self.hinges.states = vec![HingeState::default(); hinges.len()];
        self.hinges.hinges = hinges;
        Ok(self)
    }

    /// The hinges' current states, in the order given to [`DemBed::with_hinges`].
    pub fn hinge_states(&self) -> &[HingeState] {
        &self.hinges.states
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
        if self.hinges.hinges.is_empty() {
            return self.advance_piece(motion, 0.0, h_s);
        }
        // The hinges take the bed's torque every few DEM steps; the load is the pieces' mean.
        let steps = super::bed::whole_steps(h_s, self.dt_s())?;
        let pieces = steps.div_ceil(HINGE_SUBSTEP_STEPS);
        let mut load = BedLoad::default();
        let mut done_steps = 0;
        for k in 0..pieces {
            let piece_steps = (steps - done_steps) / (pieces - k);
            let (start_s, piece_s) = (
                h_s * done_steps as f64 / steps as f64,
                h_s * piece_steps as f64 / steps as f64,
            );
            let piece = self.advance_piece(motion, start_s, piece_s)?;
            let Hinges { hinges, states, .. } = &mut self.hinges;
            for (h, state) in hinges.iter().zip(states.iter_mut()) {
                *state = h.advanced(state, h.bed_torque_n_m(&piece.wrenches[h.body]), piece_s);
            }
            add_scaled(&mut load, &piece, piece_s / h_s);
            done_steps += piece_steps;
        }
        Ok(load)
    }

    fn get_state(&self) -> BedState {
        BedState(Box::new(DemBedState {
            dem: self.dem.get_state(),
            hinges: self.hinges.states.clone(),
        }))
    }

    fn set_state(&mut self, state: &BedState) -> Result<(), CosimError> {
        let state = state
            .0
            .downcast_ref::<DemBedState>()
            .ok_or_else(|| CosimError::State("the snapshot is not a DEM bed's".into()))?;
        if state.hinges.len() != self.hinges.states.len() {
            return Err(CosimError::State(format!(
                "the snapshot has {} hinges, the bed {}",
                state.hinges.len(),
                self.hinges.states.len()
            )));
        }
        let time_s = state.dem.time_s;
        self.dem
            .set_state(state.dem.clone())
            .map_err(|source| CosimError::Dem { time_s, source })?;
        self.hinges.states.clone_from(&state.hinges);
        Ok(())
    }

    fn serialize_state(&self, state: &BedState) -> Result<Vec<u8>, CosimError> {
        let state = state
            .0
            .downcast_ref::<DemBedState>()
            .ok_or_else(|| CosimError::State("the snapshot is not a DEM bed's".into()))?;
        encode(state)
    }

    fn deserialize_state(&self, bytes: &[u8]) -> Result<BedState, CosimError> {
        let state = decode::<DemBedState>(bytes, "DEM bed")?;
        // A state read back from a file may not hold together: refused here, not a panic later.
        let time_s = state.dem.time_s;
        self.dem
            .check_state(&state.dem)
            .map_err(|source| CosimError::Dem { time_s, source })?;
        Ok(BedState(Box::new(state)))
    }
}

impl DemBed<'_> {
    /// Advances the DEM over `[start_s, start_s + h_s]` of the coupling interval of `motion`:
    /// the floating roll on that part of its motion, the hinged bodies turning at their rates,
    /// the others on their prescribed velocities.
    fn advance_piece(
        &mut self,
        motion: &RollMotion,
        start_s: f64,
        h_s: f64,
    ) -> Result<BedLoad, CosimError> {
        let time_s = self.dem.time_s();
        let dem_err = |source| CosimError::Dem { time_s, source };
        for b in 0..self.dem.bodies().len() {
            let body_motion = if b == self.floating_body {
                BodyMotion {
                    start: self.body_state(&motion.at(start_s)),
                    end: self.body_state(&motion.at(start_s + h_s)),
                    duration_s: h_s,
                }
            } else if let Some(k) = self.hinges.hinges.iter().position(|h| h.body == b) {
                self.hinges.hinges[k].motion(&self.hinges.bases[k], &self.hinges.states[k], h_s)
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
        let axis = DQuat::from_rotation_z(motion.at(start_s + 0.5 * h_s).psi_rad) * DVec3::Y;
        Ok(BedLoad {
            force_x_n: w.force_n.x,
            moment_z_n_m: torque_nm.z,
            torque_spin_n_m: torque_nm.dot(axis),
            wrenches: report.wrench,
            force_profile_n: report.force_profile_n,
        })
    }
}

/// `sum += piece × weight`, field by field (the lists sized on the first piece).
fn add_scaled(sum: &mut BedLoad, piece: &BedLoad, weight: f64) {
    sum.force_x_n += piece.force_x_n * weight;
    sum.moment_z_n_m += piece.moment_z_n_m * weight;
    sum.torque_spin_n_m += piece.torque_spin_n_m * weight;
    sum.wrenches
        .resize(piece.wrenches.len(), hpgr_dem::Wrench::default());
    for (s, p) in sum.wrenches.iter_mut().zip(&piece.wrenches) {
        s.add_scaled(p, weight);
    }
    sum.force_profile_n.resize(piece.force_profile_n.len(), 0.0);
    for (s, p) in sum.force_profile_n.iter_mut().zip(&piece.force_profile_n) {
        *s += p * weight;
    }
}
