//! The population-balance model of the hybrid HPGR model (PHYSICS.md §8): size classes, the
//! breakage and selection functions, and Reid's analytic solution of the batch grinding equations
//! per axial section of the rolls.
//!
//! - [`sizes`]: the size classes (sieve sizes down to a pan) and a distribution over them;
//! - [`breakage`]: King's non-normalisable breakage function and its class matrix b_ij;
//! - [`selection`]: the Herbst–Fuerstenau specific selection function s_i^E;
//! - [`reid`]: Reid's solution of dw_i/dτ = Σ_{j<i} b_ij k_j w_j − k_i w_i.

pub mod breakage;
pub mod reid;
pub mod selection;
pub mod sizes;

pub use breakage::KingBreakage;
pub use reid::ReidSolution;
pub use selection::HerbstFuerstenau;
pub use sizes::SizeClasses;

/// Bad input to the population-balance model: the quantity and what is wrong with it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{quantity}: {message}")]
pub struct PbmError {
    /// The quantity (with its unit), e.g. `sieve sizes (mm)`.
    pub quantity: String,
    /// What is wrong.
    pub message: String,
}

pub(crate) fn pbm_err<T>(quantity: &str, message: impl Into<String>) -> Result<T, PbmError> {
    Err(PbmError {
        quantity: quantity.into(),
        message: message.into(),
    })
}
