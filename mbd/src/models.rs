//! The registry of in-process MBD models: what `--mbd` and the scene's `[mbd] model` choose from,
//! and what the `hpgr-mbd` process serves.

use std::fmt;
use std::str::FromStr;

use crate::analytic::AnalyticRoll;
use crate::contract::CoSimulationUnit;
use crate::rapier::RapierRoll;

/// An in-process model of the floating roll.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ModelKind {
    /// [`RapierRoll`] (the default): the floating roll as a rapier3d-f64 rigid body.
    Rapier,
    /// [`AnalyticRoll`]: the reference integrator of the floating-roll equations.
    Analytic,
}

impl ModelKind {
    /// Every model, in the order `--help` lists them; the first is the default.
    pub const ALL: &'static [ModelKind] = &[ModelKind::Rapier, ModelKind::Analytic];

    /// The name used on the command line and in scenes.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Rapier => "rapier",
            ModelKind::Analytic => "analytic",
        }
    }

    /// A new unit of this model, in state `Instantiated`.
    pub fn instantiate(self) -> Box<dyn CoSimulationUnit> {
        match self {
            ModelKind::Rapier => Box::new(RapierRoll::new()),
            ModelKind::Analytic => Box::new(AnalyticRoll::new()),
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ModelKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ModelKind::ALL
            .iter()
            .copied()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = ModelKind::ALL.iter().map(|k| k.name()).collect();
                format!(
                    "unknown MBD model `{s}`: expected one of {}",
                    names.join(", ")
                )
            })
    }
}
