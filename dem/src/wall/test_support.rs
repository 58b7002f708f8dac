//! Helpers shared by the wall shapes' unit tests.

use glam::DVec3;

/// Asserts that `a` and `b` are within `tol` of each other (Euclidean distance).
#[track_caller]
pub(crate) fn close3(a: DVec3, b: DVec3, tol: f64) {
    assert!((a - b).length() <= tol, "{a} vs {b}");
}

/// Asserts that `a` and `b` are within `tol` of each other.
#[track_caller]
pub(crate) fn close(a: f64, b: f64, tol: f64) {
    assert!((a - b).abs() <= tol, "{a} vs {b}");
}
