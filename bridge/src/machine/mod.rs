//! The HPGR machine (PHYSICS.md §5–§7): the `[machine]` scene section, the geometry and feed it
//! generates, its sensors, and its result over the steady window.

pub mod summary;

pub use summary::MachineSummary;
