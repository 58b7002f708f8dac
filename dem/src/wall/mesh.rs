//! PLACEHOLDER
use super::Touches;
use glam::DVec3;
#[derive(Clone, Debug)]
pub struct TriangleMesh;
impl TriangleMesh {
    pub fn touches(&self, _c: DVec3, _r: f64, _o: &mut Touches) {}
    pub fn distance_bound(&self, _p: DVec3) -> f64 {
        0.0
    }
}
