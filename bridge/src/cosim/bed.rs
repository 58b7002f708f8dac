//! The bed side of the coupling: what the floating roll presses on. [`Bed`] is the step/state
//! vocabulary the master drives; [`SpringBed`] is an analytic bed (a Winkler spring–damper
//! foundation along the roll) for verifying the coupling, and [`crate::cosim::DemBed`] is the
//! particle bed.

use std::any::Any;

use hpgr_dem::Wrench;
use hpgr_mbd::floating_roll::RollState;
use hpgr_mbd::state_bytes;

use super::CosimError;

/// The motion of the floating roll over one coupling interval as the bed is given it: the pose at
/// the interval's start moved on at constant velocity (zero velocities hold the pose).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RollMotion {
    /// Pose at the start and the (constant) velocities over the interval.
    pub start: RollState,
}

impl RollMotion {
    /// The roll's state `elapsed_s` into the interval.
    pub fn at(&self, elapsed_s: f64) -> RollState {
        let s = &self.start;
        RollState {
            x_m: s.x_m + s.v_x_m_per_s * elapsed_s,
            psi_rad: s.psi_rad + s.psi_rate_rad_per_s * elapsed_s,
            spin_angle_rad: s.spin_angle_rad + s.spin_rate_rad_per_s * elapsed_s,
            ..*s
        }
    }
}

/// What the bed did to the roll over an interval: impulse averages.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BedLoad {
    /// Mean force on the floating roll along x (positive away from the gap), N.
    pub force_x_n: f64,
    /// Mean moment on the floating roll about z through its centre, N·m.
    pub moment_z_n_m: f64,
    /// Mean torque on the floating roll about its axis (+y), N·m.
    pub torque_spin_n_m: f64,
    /// Mean wrench on every body of the bed, in [`Bed::body_names`] order (for the record).
    pub wrenches: Vec<Wrench>,
    /// The DEM's force profile over the interval, N (empty without one; see
    /// `hpgr_dem::profile`).
    pub force_profile_n: Vec<f64>,
}

/// An opaque snapshot of a bed, from [`Bed::get_state`].
pub struct BedState(pub(crate) Box<dyn Any + Send>);

/// The bed unit of the coupling: advanced by the master over each interval with the roll's motion
/// given, it returns the interval's mean load on the roll.
pub trait Bed: Send {
    /// The bed's own time step, s: every coupling interval is a whole number of them.
    fn dt_s(&self) -> f64;

    /// The bed's current time, s.
    fn time_s(&self) -> f64;

    /// Names of the bodies whose wrenches [`BedLoad::wrenches`] lists.
    fn body_names(&self) -> Vec<String>;

    /// Advances by `h_s` (a whole number of [`Bed::dt_s`]) with the floating roll moving as
    /// `motion`; returns the interval's mean load.
    fn advance(&mut self, motion: &RollMotion, h_s: f64) -> Result<BedLoad, CosimError>;

    /// A snapshot of the whole bed state.
    fn get_state(&self) -> BedState;

    /// Restores a snapshot of this bed; the run continues bit for bit.
    fn set_state(&mut self, state: &BedState) -> Result<(), CosimError>;

    /// A snapshot of this bed as bytes, for a checkpoint file.
    fn serialize_state(&self, state: &BedState) -> Result<Vec<u8>, CosimError>;

    /// The snapshot that [`Bed::serialize_state`] of this kind of bed turned into `bytes`.
    fn deserialize_state(&self, bytes: &[u8]) -> Result<BedState, CosimError>;
}

/// `value` as bytes ([`hpgr_mbd::state_bytes`], the encoding of every serialized state).
pub(crate) fn encode<T: serde::Serialize>(value: &T) -> Result<Vec<u8>, CosimError> {
    state_bytes::to_bytes(value).map_err(|e| CosimError::State(format!("serializing: {e}")))
}

/// The `T` that [`encode`] turned into `bytes`; `what` names it in the error.
pub(crate) fn decode<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
    what: &str,
) -> Result<T, CosimError> {
    state_bytes::from_bytes(bytes)
        .map_err(|e| CosimError::State(format!("the serialized {what} state cannot be read: {e}")))
}

/// An analytic bed: a Winkler foundation of spring–dampers under the roll, uniform along the roll
/// length L, in contact where it is compressed.
///
/// At axial position y the roll surface sits at `x − y ψ` and moves at `ẋ − y ψ̇`; the bed surface
/// is at `x_c + s y` (`contact_x_m`, `contact_slope`: a bed thicker at one end is an uneven load
/// along the roll). Where the compression `δ(y) = x_c + s y − (x − y ψ)` is positive the bed pushes
/// the roll along +x with `(k/L) δ − (c/L)(ẋ − y ψ̇)` per unit length; the integrals over the
/// contact part of [−L/2, L/2] are exact. The mean over an interval is the midpoint rule over
/// sub-steps of `dt_s` (second order; the DEM samples its forces once per sub-step, at its end).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpringBed {
    /// Total stiffness k (all of the roll in contact), N/m.
    pub stiffness_n_per_m: f64,
    /// Total damping c, N·s/m.
    pub damping_n_s_per_m: f64,
    /// Bed surface position at y = 0, m: the roll touches it at x = x_c.
    pub contact_x_m: f64,
    /// Slope of the bed surface along the roll dx_c/dy (dimensionless).
    pub contact_slope: f64,
    /// Length of roll in contact L, m.
    pub length_m: f64,
    /// Sub-step of the bed, s.
    pub dt_s: f64,
    /// Current time, s.
    pub time_s: f64,
}

impl SpringBed {
    /// The bed's force along x and moment about z on the roll in state `s`, N and N·m.
    pub fn load_at(&self, s: &RollState) -> (f64, f64) {
        let half = 0.5 * self.length_m;
        let a = self.contact_x_m - s.x_m;
        let c = self.contact_slope + s.psi_rad;
        // Where δ(y) = a + c y > 0 inside [−L/2, L/2].
        let (y0, y1) = if c == 0.0 {
            if a > 0.0 {
                (-half, half)
            } else {
                return (0.0, 0.0);
            }
        } else {
            let root = -a / c;
            let (lo, hi) = if c > 0.0 {
                (root.max(-half), half)
            } else {
                (-half, root.min(half))
            };
            if hi <= lo {
                return (0.0, 0.0);
            }
            (lo, hi)
        };
        let k_per_m = self.stiffness_n_per_m / self.length_m;
        let c_per_m = self.damping_n_s_per_m / self.length_m;
        let m0 = y1 - y0;
        let m1 = 0.5 * (y1 * y1 - y0 * y0);
        let m2 = (y1 * y1 * y1 - y0 * y0 * y0) / 3.0;
        // f(y) = k'(a + c y) − c'(ẋ − y ψ̇); force ∫f, moment about z of +x forces −∫ y f.
        let force = k_per_m * (a * m0 + c * m1)
            - c_per_m * (s.v_x_m_per_s * m0 - s.psi_rate_rad_per_s * m1);
        let moment = -(k_per_m * (a * m1 + c * m2)
            - c_per_m * (s.v_x_m_per_s * m1 - s.psi_rate_rad_per_s * m2));
        (force, moment)
    }
}

impl Bed for SpringBed {
    fn dt_s(&self) -> f64 {
        self.dt_s
    }

    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn body_names(&self) -> Vec<String> {
        vec!["floating_roll".to_string()]
    }

    fn advance(&mut self, motion: &RollMotion, h_s: f64) -> Result<BedLoad, CosimError> {
        let n = whole_steps(h_s, self.dt_s)?;
        let dt = h_s / n as f64;
        let (mut force, mut moment) = (0.0, 0.0);
        for i in 0..n {
            let (f, m) = self.load_at(&motion.at((i as f64 + 0.5) * dt));
            force += f;
            moment += m;
        }
        self.time_s += h_s;
        let force_x_n = force / n as f64;
        let moment_z_n_m = moment / n as f64;
        let wrench = Wrench {
            force_n: glam::DVec3::new(force_x_n, 0.0, 0.0),
            torque_nm: glam::DVec3::new(0.0, 0.0, moment_z_n_m),
            ..Wrench::default()
        };
        Ok(BedLoad {
            force_x_n,
            moment_z_n_m,
            torque_spin_n_m: 0.0,
            wrenches: vec![wrench],
            force_profile_n: Vec::new(),
        })
    }

    fn get_state(&self) -> BedState {
        BedState(Box::new(self.clone()))
    }

    fn set_state(&mut self, state: &BedState) -> Result<(), CosimError> {
        let bed = state
            .0
            .downcast_ref::<SpringBed>()
            .ok_or_else(|| CosimError::State("the snapshot is not a spring bed's".into()))?;
        *self = bed.clone();
        Ok(())
    }

    fn serialize_state(&self, state: &BedState) -> Result<Vec<u8>, CosimError> {
        let bed = state
            .0
            .downcast_ref::<SpringBed>()
            .ok_or_else(|| CosimError::State("the snapshot is not a spring bed's".into()))?;
        encode(bed)
    }

    fn deserialize_state(&self, bytes: &[u8]) -> Result<BedState, CosimError> {
        Ok(BedState(Box::new(decode::<SpringBed>(
            bytes,
            "spring bed",
        )?)))
    }
}

/// The number of steps of `dt_s` in `h_s`, or an error when `h_s` is not a whole multiple.
pub(crate) fn whole_steps(h_s: f64, dt_s: f64) -> Result<u64, CosimError> {
    let n = (h_s / dt_s).round();
    if !(n >= 1.0 && (n * dt_s - h_s).abs() <= 1e-9 * h_s) {
        return Err(CosimError::Settings(format!(
            "coupling interval {h_s} s is not a whole number of bed time steps of {dt_s} s"
        )));
    }
    Ok(n as u64)
}
