//! `AnalyticRoll`: the floating roll of PHYSICS.md §6, integrated independently of any physics
//! engine, as the reference model for verification.
//!
//! # Degrees of freedom and sign convention
//!
//! The roll centre translates along the machine x axis (coordinate `x`, m) and skews about the
//! vertical z axis (angle `ψ`, rad, right-handed about +z). The floating roll moves along **+x away
//! from the gap**. The two bearings sit at y = ∓b/2: the drive side (DS) at y = −b/2, the non-drive
//! side (NDS) at y = +b/2, so the bearing-end displacements are
//!
//! ```text
//! x_DS  = x + (b/2) ψ
//! x_NDS = x − (b/2) ψ
//! ```
//!
//! Force inputs, all in N, held constant over each `do_step`:
//!
//! - `bed_force_x_n` — x component of the bed (DEM) force on the roll; positive along +x (the bed
//!   pushes the roll away from the gap).
//! - `cylinder_force_ds_n`, `cylinder_force_nds_n` — magnitude of the force of each cylinder on its
//!   bearing; **positive pushes the roll towards the gap, i.e. along −x**.
//! - `bed_moment_z_n_m` — z component of the bed moment about the roll centre, N·m (right-handed).
//!
//! Equations of motion (M = `mass_kg`, I_z = `yaw_inertia_kg_m2`, b = `bearing_spacing_m`):
//!
//! ```text
//! M   ẍ = F_bed,x − F_DS − F_NDS + F_stop
//! I_z ψ̈ = M_bed,z − (b/2)(F_DS − F_NDS)
//! ```
//!
//! # Zero-gap end stop
//!
//! The stop `x ≥ x_min` is a **stiff penalty spring–damper** on the centre translation (no moment):
//!
//! ```text
//! F_stop = max(0, k_stop (x_min − x) − c_stop ẋ)   if x < x_min, else 0
//! ```
//!
//! with `stop_stiffness_n_per_m` (default 1e10 N/m, ten times the bed stiffness ~1e9 N/m of
//! PHYSICS.md §6) and `stop_damping_n_s_per_m` (default 1e7 N·s/m, about critical for 3 t on 1e10
//! N/m). The reaction only pushes (never pulls), so the roll can leave the stop freely. With a
//! penalty the roll penetrates slightly below `x_min`: by F/k_stop in equilibrium, e.g. 0.11 mm
//! under the 1.12 MN of the pilot base case. A penalty was chosen over an exact inelastic stop
//! because it keeps the right-hand side continuous in the state, which fixed-step RK4 needs, and
//! because its reaction force is a well-defined output.
//!
//! # Integration
//!
//! Each `do_step(t, h)` takes `n = max(16, ceil(h / max_substep_s))` equal classical RK4
//! sub-steps (`max_substep_s` default 1e-5 s, well below the stop's period 2π√(M/k_stop) ≈ 3.4 ms).
//! RK4 integrates the stop-free motion under constant forces (a quadratic in t) exactly up to
//! rounding. The outputs `stop_force_n` (at the step end) and `stop_force_mean_n` (the step's
//! impulse divided by h, by the RK4 quadrature of the same stages) report the stop reaction.
//!
//! This model never returns [`StepOutcome::Discard`]: it has no error estimate to reject a step
//! by. A step whose result is non-finite returns [`MbdError::NonFinite`] and is not taken.
//!
//! `get_state` / `set_state` snapshot the whole model (time, state, parameters, inputs, outputs)
//! and restore it bit for bit.

use crate::contract::{
    Causality, CoSimulationUnit, LifeCycle, MbdError, ModelDescription, StepOutcome, UnitState,
    Variable,
};

/// The model name of [`AnalyticRoll`] in its [`ModelDescription`] and snapshots.
pub const MODEL_NAME: &str = "analytic_roll";

/// Minimum number of RK4 sub-steps per `do_step`.
pub const MIN_SUBSTEPS: usize = 16;

/// Value references of [`AnalyticRoll`]'s variables.
pub mod vr {
    /// Parameter: roll assembly mass M, kg.
    pub const MASS_KG: u32 = 0;
    /// Parameter: yaw (skew) moment of inertia about z through the roll centre I_z, kg·m².
    pub const YAW_INERTIA_KG_M2: u32 = 1;
    /// Parameter: bearing spacing b, m.
    pub const BEARING_SPACING_M: u32 = 2;
    /// Parameter: zero-gap end stop position x_min, m.
    pub const X_MIN_M: u32 = 3;
    /// Parameter: initial roll-centre position x(t0), m.
    pub const X_INITIAL_M: u32 = 4;
    /// Parameter: initial velocity ẋ(t0), m/s.
    pub const V_X_INITIAL_M_PER_S: u32 = 5;
    /// Parameter: initial skew angle ψ(t0), rad.
    pub const PSI_INITIAL_RAD: u32 = 6;
    /// Parameter: initial skew rate ψ̇(t0), rad/s.
    pub const PSI_RATE_INITIAL_RAD_PER_S: u32 = 7;
    /// Parameter: end-stop penalty stiffness k_stop, N/m.
    pub const STOP_STIFFNESS_N_PER_M: u32 = 8;
    /// Parameter: end-stop penalty damping c_stop, N·s/m.
    pub const STOP_DAMPING_N_S_PER_M: u32 = 9;
    /// Parameter: largest RK4 sub-step, s.
    pub const MAX_SUBSTEP_S: u32 = 10;

    /// Input: bed force along x on the roll (positive along +x, away from the gap), N.
    pub const BED_FORCE_X_N: u32 = 100;
    /// Input: bed moment about z through the roll centre, N·m.
    pub const BED_MOMENT_Z_N_M: u32 = 101;
    /// Input: drive-side cylinder force (positive pushes towards the gap, along −x), N.
    pub const CYLINDER_FORCE_DS_N: u32 = 102;
    /// Input: non-drive-side cylinder force (positive pushes towards the gap, along −x), N.
    pub const CYLINDER_FORCE_NDS_N: u32 = 103;

    /// Output: roll-centre position x, m.
    pub const X_M: u32 = 200;
    /// Output: roll-centre velocity ẋ, m/s.
    pub const V_X_M_PER_S: u32 = 201;
    /// Output: skew angle ψ, rad.
    pub const PSI_RAD: u32 = 202;
    /// Output: skew rate ψ̇, rad/s.
    pub const PSI_RATE_RAD_PER_S: u32 = 203;
    /// Output: drive-side bearing displacement x_DS = x + (b/2)ψ, m.
    pub const X_DS_M: u32 = 204;
    /// Output: non-drive-side bearing displacement x_NDS = x − (b/2)ψ, m.
    pub const X_NDS_M: u32 = 205;
    /// Output: end-stop reaction force at the current time (along +x, ≥ 0), N.
    pub const STOP_FORCE_N: u32 = 206;
    /// Output: end-stop reaction averaged over the last step (impulse / h), N.
    pub const STOP_FORCE_MEAN_N: u32 = 207;

    /// Local: the unit's current time, s.
    pub const TIME_S: u32 = 300;
}

/// Everything the model's behaviour depends on; a clone is the `get_state` snapshot.
#[derive(Clone, Debug, PartialEq)]
struct Core {
    /// Current time, s.
    time_s: f64,
    /// State [x (m), ẋ (m/s), ψ (rad), ψ̇ (rad/s)].
    y: [f64; 4],
    mass_kg: f64,
    yaw_inertia_kg_m2: f64,
    bearing_spacing_m: f64,
    x_min_m: f64,
    x_initial_m: f64,
    v_x_initial_m_per_s: f64,
    psi_initial_rad: f64,
    psi_rate_initial_rad_per_s: f64,
    stop_stiffness_n_per_m: f64,
    stop_damping_n_s_per_m: f64,
    max_substep_s: f64,
    bed_force_x_n: f64,
    bed_moment_z_n_m: f64,
    cylinder_force_ds_n: f64,
    cylinder_force_nds_n: f64,
    stop_force_mean_n: f64,
}

impl Core {
    fn from_description(md: &ModelDescription) -> Self {
        let start = |vr: u32| md.by_value_reference(vr).map_or(0.0, |v| v.start);
        let mut c = Core {
            time_s: 0.0,
            y: [0.0; 4],
            mass_kg: start(vr::MASS_KG),
            yaw_inertia_kg_m2: start(vr::YAW_INERTIA_KG_M2),
            bearing_spacing_m: start(vr::BEARING_SPACING_M),
            x_min_m: start(vr::X_MIN_M),
            x_initial_m: start(vr::X_INITIAL_M),
            v_x_initial_m_per_s: start(vr::V_X_INITIAL_M_PER_S),
            psi_initial_rad: start(vr::PSI_INITIAL_RAD),
            psi_rate_initial_rad_per_s: start(vr::PSI_RATE_INITIAL_RAD_PER_S),
            stop_stiffness_n_per_m: start(vr::STOP_STIFFNESS_N_PER_M),
            stop_damping_n_s_per_m: start(vr::STOP_DAMPING_N_S_PER_M),
            max_substep_s: start(vr::MAX_SUBSTEP_S),
            bed_force_x_n: start(vr::BED_FORCE_X_N),
            bed_moment_z_n_m: start(vr::BED_MOMENT_Z_N_M),
            cylinder_force_ds_n: start(vr::CYLINDER_FORCE_DS_N),
            cylinder_force_nds_n: start(vr::CYLINDER_FORCE_NDS_N),
            stop_force_mean_n: 0.0,
        };
        c.reset_state();
        c
    }

    /// Sets the dynamic state from the initial-value parameters.
    fn reset_state(&mut self) {
        self.y = [
            self.x_initial_m,
            self.v_x_initial_m_per_s,
            self.psi_initial_rad,
            self.psi_rate_initial_rad_per_s,
        ];
        self.stop_force_mean_n = self.stop_force(&self.y);
    }

    fn stop_force(&self, y: &[f64; 4]) -> f64 {
        if y[0] < self.x_min_m {
            (self.stop_stiffness_n_per_m * (self.x_min_m - y[0])
                - self.stop_damping_n_s_per_m * y[1])
                .max(0.0)
        } else {
            0.0
        }
    }

    /// Time derivative of the state and the stop force at that state.
    fn rhs(&self, y: &[f64; 4]) -> ([f64; 4], f64) {
        let f_stop = self.stop_force(y);
        let a = (self.bed_force_x_n - self.cylinder_force_ds_n - self.cylinder_force_nds_n
            + f_stop)
            / self.mass_kg;
        let alpha = (self.bed_moment_z_n_m
            - 0.5
                * self.bearing_spacing_m
                * (self.cylinder_force_ds_n - self.cylinder_force_nds_n))
            / self.yaw_inertia_kg_m2;
        ([y[1], a, y[3], alpha], f_stop)
    }

    fn get(&self, vr: u32) -> Option<f64> {
        let half_b = 0.5 * self.bearing_spacing_m;
        Some(match vr {
            vr::MASS_KG => self.mass_kg,
            vr::YAW_INERTIA_KG_M2 => self.yaw_inertia_kg_m2,
            vr::BEARING_SPACING_M => self.bearing_spacing_m,
            vr::X_MIN_M => self.x_min_m,
            vr::X_INITIAL_M => self.x_initial_m,
            vr::V_X_INITIAL_M_PER_S => self.v_x_initial_m_per_s,
            vr::PSI_INITIAL_RAD => self.psi_initial_rad,
            vr::PSI_RATE_INITIAL_RAD_PER_S => self.psi_rate_initial_rad_per_s,
            vr::STOP_STIFFNESS_N_PER_M => self.stop_stiffness_n_per_m,
            vr::STOP_DAMPING_N_S_PER_M => self.stop_damping_n_s_per_m,
            vr::MAX_SUBSTEP_S => self.max_substep_s,
            vr::BED_FORCE_X_N => self.bed_force_x_n,
            vr::BED_MOMENT_Z_N_M => self.bed_moment_z_n_m,
            vr::CYLINDER_FORCE_DS_N => self.cylinder_force_ds_n,
            vr::CYLINDER_FORCE_NDS_N => self.cylinder_force_nds_n,
            vr::X_M => self.y[0],
            vr::V_X_M_PER_S => self.y[1],
            vr::PSI_RAD => self.y[2],
            vr::PSI_RATE_RAD_PER_S => self.y[3],
            vr::X_DS_M => self.y[0] + half_b * self.y[2],
            vr::X_NDS_M => self.y[0] - half_b * self.y[2],
            vr::STOP_FORCE_N => self.stop_force(&self.y),
            vr::STOP_FORCE_MEAN_N => self.stop_force_mean_n,
            vr::TIME_S => self.time_s,
            _ => return None,
        })
    }

    /// Sets a parameter or input; returns false if `vr` is not settable.
    fn set(&mut self, vr: u32, value: f64) -> bool {
        let slot = match vr {
            vr::MASS_KG => &mut self.mass_kg,
            vr::YAW_INERTIA_KG_M2 => &mut self.yaw_inertia_kg_m2,
            vr::BEARING_SPACING_M => &mut self.bearing_spacing_m,
            vr::X_MIN_M => &mut self.x_min_m,
            vr::X_INITIAL_M => &mut self.x_initial_m,
            vr::V_X_INITIAL_M_PER_S => &mut self.v_x_initial_m_per_s,
            vr::PSI_INITIAL_RAD => &mut self.psi_initial_rad,
            vr::PSI_RATE_INITIAL_RAD_PER_S => &mut self.psi_rate_initial_rad_per_s,
            vr::STOP_STIFFNESS_N_PER_M => &mut self.stop_stiffness_n_per_m,
            vr::STOP_DAMPING_N_S_PER_M => &mut self.stop_damping_n_s_per_m,
            vr::MAX_SUBSTEP_S => &mut self.max_substep_s,
            vr::BED_FORCE_X_N => &mut self.bed_force_x_n,
            vr::BED_MOMENT_Z_N_M => &mut self.bed_moment_z_n_m,
            vr::CYLINDER_FORCE_DS_N => &mut self.cylinder_force_ds_n,
            vr::CYLINDER_FORCE_NDS_N => &mut self.cylinder_force_nds_n,
            _ => return false,
        };
        *slot = value;
        true
    }

    /// Integrates over [t, t + h] with `n` RK4 sub-steps; returns the end state and the mean
    /// stop force over the step.
    fn integrate(&self, h_s: f64) -> ([f64; 4], f64) {
        let n = ((h_s / self.max_substep_s).ceil() as usize).max(MIN_SUBSTEPS);
        let dt = h_s / n as f64;
        let mut y = self.y;
        let mut impulse = 0.0;
        let add = |y: &[f64; 4], k: &[f64; 4], s: f64| {
            [
                y[0] + s * k[0],
                y[1] + s * k[1],
                y[2] + s * k[2],
                y[3] + s * k[3],
            ]
        };
        for _ in 0..n {
            let (k1, f1) = self.rhs(&y);
            let (k2, f2) = self.rhs(&add(&y, &k1, 0.5 * dt));
            let (k3, f3) = self.rhs(&add(&y, &k2, 0.5 * dt));
            let (k4, f4) = self.rhs(&add(&y, &k3, dt));
            for i in 0..4 {
                y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            impulse += dt / 6.0 * (f1 + 2.0 * f2 + 2.0 * f3 + f4);
        }
        (y, impulse / h_s)
    }

    /// Checks the parameters, naming the first bad one.
    fn validate(&self, md: &ModelDescription) -> Result<(), MbdError> {
        let bad = |vr: u32, value: f64, reason: &str| MbdError::InvalidValue {
            name: md
                .by_value_reference(vr)
                .map_or_else(|| vr.to_string(), |v| v.name.clone()),
            value,
            reason: reason.to_string(),
        };
        for (vr, v) in [
            (vr::MASS_KG, self.mass_kg),
            (vr::YAW_INERTIA_KG_M2, self.yaw_inertia_kg_m2),
            (vr::BEARING_SPACING_M, self.bearing_spacing_m),
            (vr::MAX_SUBSTEP_S, self.max_substep_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(vr, v, "must be finite and > 0"));
            }
        }
        for (vr, v) in [
            (vr::STOP_STIFFNESS_N_PER_M, self.stop_stiffness_n_per_m),
            (vr::STOP_DAMPING_N_S_PER_M, self.stop_damping_n_s_per_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(vr, v, "must be finite and >= 0"));
            }
        }
        Ok(())
    }
}

/// The floating roll (translation x, skew ψ) as a [`CoSimulationUnit`], integrated with fixed-step
/// RK4; see the [module documentation](self) for the equations, sign convention and end stop.
#[derive(Debug)]
pub struct AnalyticRoll {
    description: ModelDescription,
    life_cycle: LifeCycle,
    stop_time_s: Option<f64>,
    core: Core,
}

impl Default for AnalyticRoll {
    fn default() -> Self {
        Self::new()
    }
}

impl AnalyticRoll {
    /// A new unit in state `Instantiated`, with every variable at its start value.
    pub fn new() -> Self {
        let description = Self::describe();
        let core = Core::from_description(&description);
        Self {
            description,
            life_cycle: LifeCycle::Instantiated,
            stop_time_s: None,
            core,
        }
    }

    /// The model description of [`AnalyticRoll`] (value references in [`vr`]).
    #[rustfmt::skip] // A table: one variable per two lines.
    pub fn describe() -> ModelDescription {
        use Causality::{Input, Local, Output, Parameter};
        let v = Variable::new;
        ModelDescription {
            model_name: MODEL_NAME.to_string(),
            variables: vec![
                v("mass_kg", vr::MASS_KG, Parameter, "kg", 3000.0,
                  "floating roll assembly mass M (assumed 3000 kg, PHYSICS.md §5)"),
                v("yaw_inertia_kg_m2", vr::YAW_INERTIA_KG_M2, Parameter, "kg.m2", 250.0,
                  "yaw inertia I_z about z through the roll centre (assumed; a 3 t solid roll \
                   of D 1 m, L 0.32 m gives 213 kg.m2)"),
                v("bearing_spacing_m", vr::BEARING_SPACING_M, Parameter, "m", 0.72,
                  "bearing spacing b (assumed L + 0.4 m with L = 0.32 m)"),
                v("x_min_m", vr::X_MIN_M, Parameter, "m", 0.0,
                  "zero-gap end stop: the roll centre stays at x >= x_min (penalty spring-damper)"),
                v("x_initial_m", vr::X_INITIAL_M, Parameter, "m", 0.0,
                  "initial roll-centre position x(t0)"),
                v("v_x_initial_m_per_s", vr::V_X_INITIAL_M_PER_S, Parameter, "m/s", 0.0,
                  "initial roll-centre velocity"),
                v("psi_initial_rad", vr::PSI_INITIAL_RAD, Parameter, "rad", 0.0,
                  "initial skew angle about z"),
                v("psi_rate_initial_rad_per_s", vr::PSI_RATE_INITIAL_RAD_PER_S, Parameter, "rad/s", 0.0,
                  "initial skew rate"),
                v("stop_stiffness_n_per_m", vr::STOP_STIFFNESS_N_PER_M, Parameter, "N/m", 1e10,
                  "end-stop penalty stiffness k_stop"),
                v("stop_damping_n_s_per_m", vr::STOP_DAMPING_N_S_PER_M, Parameter, "N.s/m", 1e7,
                  "end-stop penalty damping c_stop (acts only in contact; the stop never pulls)"),
                v("max_substep_s", vr::MAX_SUBSTEP_S, Parameter, "s", 1e-5,
                  "largest RK4 sub-step; each do_step takes at least 16 sub-steps"),
                v("bed_force_x_n", vr::BED_FORCE_X_N, Input, "N", 0.0,
                  "bed force on the roll along x; positive along +x, away from the gap"),
                v("bed_moment_z_n_m", vr::BED_MOMENT_Z_N_M, Input, "N.m", 0.0,
                  "bed moment on the roll about z through its centre"),
                v("cylinder_force_ds_n", vr::CYLINDER_FORCE_DS_N, Input, "N", 0.0,
                  "drive-side (y = -b/2) cylinder force; positive pushes towards the gap (-x)"),
                v("cylinder_force_nds_n", vr::CYLINDER_FORCE_NDS_N, Input, "N", 0.0,
                  "non-drive-side (y = +b/2) cylinder force; positive pushes towards the gap (-x)"),
                v("x_m", vr::X_M, Output, "m", 0.0, "roll-centre position x"),
                v("v_x_m_per_s", vr::V_X_M_PER_S, Output, "m/s", 0.0, "roll-centre velocity"),
                v("psi_rad", vr::PSI_RAD, Output, "rad", 0.0, "skew angle about z"),
                v("psi_rate_rad_per_s", vr::PSI_RATE_RAD_PER_S, Output, "rad/s", 0.0, "skew rate"),
                v("x_ds_m", vr::X_DS_M, Output, "m", 0.0,
                  "drive-side bearing displacement x + (b/2) psi"),
                v("x_nds_m", vr::X_NDS_M, Output, "m", 0.0,
                  "non-drive-side bearing displacement x - (b/2) psi"),
                v("stop_force_n", vr::STOP_FORCE_N, Output, "N", 0.0,
                  "end-stop reaction along +x at the current time (>= 0)"),
                v("stop_force_mean_n", vr::STOP_FORCE_MEAN_N, Output, "N", 0.0,
                  "end-stop reaction averaged over the last step (impulse / h)"),
                v("time_s", vr::TIME_S, Local, "s", 0.0, "the unit's current time"),
            ],
        }
    }
}

impl CoSimulationUnit for AnalyticRoll {
    fn model_description(&self) -> &ModelDescription {
        &self.description
    }

    fn life_cycle(&self) -> LifeCycle {
        self.life_cycle
    }

    fn setup(
        &mut self,
        start_s: f64,
        stop_s: Option<f64>,
        _tolerance: Option<f64>,
    ) -> Result<(), MbdError> {
        self.life_cycle.require("setup", LifeCycle::SETUP)?;
        if !start_s.is_finite() {
            return Err(MbdError::InvalidValue {
                name: "start_s".into(),
                value: start_s,
                reason: "must be finite".into(),
            });
        }
        if let Some(stop) = stop_s {
            if !(stop.is_finite() && stop >= start_s) {
                return Err(MbdError::InvalidValue {
                    name: "stop_s".into(),
                    value: stop,
                    reason: format!("must be finite and >= start_s = {start_s} s"),
                });
            }
        }
        self.core.time_s = start_s;
        self.stop_time_s = stop_s;
        self.life_cycle = LifeCycle::SetUp;
        Ok(())
    }

    fn enter_initialization(&mut self) -> Result<(), MbdError> {
        self.life_cycle.advance(
            "enter_initialization",
            LifeCycle::ENTER_INITIALIZATION,
            LifeCycle::Initializing,
        )?;
        self.core.reset_state();
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), MbdError> {
        self.life_cycle
            .require("exit_initialization", LifeCycle::EXIT_INITIALIZATION)?;
        self.core.validate(&self.description)?;
        self.core.reset_state();
        self.life_cycle = LifeCycle::Stepping;
        Ok(())
    }

    fn set_real(&mut self, value_references: &[u32], values: &[f64]) -> Result<(), MbdError> {
        self.life_cycle.require("set_real", LifeCycle::SET_REAL)?;
        if value_references.len() != values.len() {
            return Err(MbdError::LengthMismatch {
                call: "set_real",
                value_references: value_references.len(),
                values: values.len(),
            });
        }
        let mut any_parameter = false;
        for (&r, &value) in value_references.iter().zip(values) {
            let var = self.description.require(r)?;
            let not_settable = |why: String| MbdError::NotSettable {
                name: var.name.clone(),
                value_reference: r,
                causality: var.causality,
                why,
            };
            match var.causality {
                Causality::Output | Causality::Local => {
                    return Err(not_settable(format!(
                        "by the master: it is an {}",
                        var.causality
                    )))
                }
                Causality::Parameter => {
                    if !LifeCycle::SET_PARAMETER.contains(&self.life_cycle) {
                        return Err(not_settable(format!(
                            "while the unit is {}: parameters are fixed once stepping",
                            self.life_cycle
                        )));
                    }
                    any_parameter = true;
                }
                Causality::Input => {}
            }
            if !value.is_finite() {
                return Err(MbdError::InvalidValue {
                    name: var.name.clone(),
                    value,
                    reason: "must be finite".into(),
                });
            }
        }
        let mut core = self.core.clone();
        for (&r, &value) in value_references.iter().zip(values) {
            // All value references were checked settable above.
            let _ = core.set(r, value);
        }
        if any_parameter {
            core.reset_state();
        }
        self.core = core;
        Ok(())
    }

    fn get_real(&self, value_references: &[u32], values: &mut [f64]) -> Result<(), MbdError> {
        self.life_cycle.require("get_real", LifeCycle::GET_REAL)?;
        if value_references.len() != values.len() {
            return Err(MbdError::LengthMismatch {
                call: "get_real",
                value_references: value_references.len(),
                values: values.len(),
            });
        }
        for &r in value_references {
            self.description.require(r)?;
        }
        for (&r, out) in value_references.iter().zip(values.iter_mut()) {
            *out = self.core.get(r).ok_or(MbdError::UnknownValueReference(r))?;
        }
        Ok(())
    }

    fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<StepOutcome, MbdError> {
        self.life_cycle.require("do_step", LifeCycle::DO_STEP)?;
        if !(h_s.is_finite() && h_s > 0.0) {
            return Err(MbdError::InvalidValue {
                name: "h_s".into(),
                value: h_s,
                reason: "the step size must be finite and > 0".into(),
            });
        }
        let unit_time = self.core.time_s;
        if !t_s.is_finite() || (t_s - unit_time).abs() > 1e-9 * (1.0 + unit_time.abs()) {
            return Err(MbdError::TimeMismatch {
                t_s,
                unit_time_s: unit_time,
            });
        }
        let end_s = t_s + h_s;
        if let Some(stop_s) = self.stop_time_s {
            if end_s > stop_s + 1e-9 * (1.0 + stop_s.abs()) {
                return Err(MbdError::PastStopTime { end_s, stop_s });
            }
        }
        let (y, mean_stop) = self.core.integrate(h_s);
        if !(y.iter().all(|v| v.is_finite()) && mean_stop.is_finite()) {
            return Err(MbdError::NonFinite { t_s, h_s });
        }
        self.core.y = y;
        self.core.stop_force_mean_n = mean_stop;
        self.core.time_s = end_s;
        Ok(StepOutcome::Ok)
    }

    fn get_state(&self) -> Result<UnitState, MbdError> {
        self.life_cycle.require("get_state", LifeCycle::STATE)?;
        Ok(UnitState::new(MODEL_NAME, self.core.clone()))
    }

    fn set_state(&mut self, state: &UnitState) -> Result<(), MbdError> {
        self.life_cycle.require("set_state", LifeCycle::STATE)?;
        let core: &Core = state.data(MODEL_NAME)?;
        self.core = core.clone();
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), MbdError> {
        self.life_cycle
            .advance("terminate", LifeCycle::TERMINATE, LifeCycle::Terminated)
    }
}
