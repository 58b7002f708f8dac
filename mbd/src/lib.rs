//! # hpgr-mbd — the multibody (MBD) side of the HPGR co-simulator
//!
//! This crate holds the FMU-style co-simulation contract that every MBD model implements
//! ([`contract`]: [`ModelDescription`], [`CoSimulationUnit`], the [`LifeCycle`] state machine and
//! [`MbdError`]) and the models behind it. So far there is one model:
//!
//! - [`AnalyticRoll`] ([`analytic`]): the floating roll of PHYSICS.md §6 (translation x along the
//!   machine's x axis and skew ψ about z) integrated with fixed-step RK4, independent of any physics
//!   engine, as the reference for verifying the other models.
//!
//! Units are SI throughout (m, s, kg, N, N·m, rad); every variable's unit is also stated in its
//! [`Variable::unit`]. The crate knows nothing of the DEM solver (`hpgr-dem`): the bridge connects
//! them.

#![warn(missing_docs)]

pub mod analytic;
pub mod contract;
pub mod floating_roll;
pub mod models;
pub mod process;
pub mod rapier;

pub use analytic::AnalyticRoll;
pub use contract::{
    Causality, CoSimulationUnit, LifeCycle, MbdError, ModelDescription, StepOutcome, UnitState,
    Variable,
};
pub use models::ModelKind;
