//! The `rapier` model: the floating roll as a rapier3d-f64 rigid body.
