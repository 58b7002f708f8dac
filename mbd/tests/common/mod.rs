//! Shared by the MBD models' tests: a unit taken to step mode, and single-variable get/set.

#![allow(dead_code)] // Each test file uses what it needs.

use hpgr_mbd::floating_roll::{RollIntegrator, RollUnit};
use hpgr_mbd::{CoSimulationUnit, LifeCycle};

/// A unit of model `I` set up from t = 0 and in step mode, with parameters `params`
/// (vr, value) applied in initialization.
pub fn stepping<I: RollIntegrator>(params: &[(u32, f64)]) -> RollUnit<I> {
    let mut u = RollUnit::<I>::new();
    u.setup(0.0, None, None).unwrap();
    u.enter_initialization().unwrap();
    let (vrs, vals): (Vec<u32>, Vec<f64>) = params.iter().copied().unzip();
    u.set_real(&vrs, &vals).unwrap();
    u.exit_initialization().unwrap();
    assert_eq!(u.life_cycle(), LifeCycle::Stepping);
    u
}

/// The value of variable `r`.
pub fn get(u: &impl CoSimulationUnit, r: u32) -> f64 {
    let mut v = [0.0];
    u.get_real(&[r], &mut v).unwrap();
    v[0]
}

/// Sets variable `r` to `value`.
pub fn set(u: &mut impl CoSimulationUnit, r: u32, value: f64) {
    u.set_real(&[r], &[value]).unwrap();
}
