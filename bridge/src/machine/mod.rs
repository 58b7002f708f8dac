//! The HPGR machine (PHYSICS.md §5–§7): the `[machine]` scene section ([`schema`]), the
//! geometry, feed, floating roll and press it generates ([`generate`]), its sensors
//! ([`sensors`]), and its result over the steady window ([`steady`], [`summary`]).

pub mod generate;
pub mod schema;
pub mod sensors;
pub mod steady;
pub mod summary;

pub use generate::{expand, Generation, MachineError, MachineLayout};
pub use sensors::{MachineSensors, SensorBlock, StepObservation, SENSOR_FIELDS};
pub use summary::MachineSummary;
