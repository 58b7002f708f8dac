//! Bodies: the rigid frames that walls are attached to, moved by the caller between steps.

use glam::{DMat3, DQuat, DVec3};

/// Pose and velocity of a body at one instant, world frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BodyState {
    /// Position of the body origin, m.
    pub position_m: DVec3,
    /// Orientation (local → world).
    pub orientation: DQuat,
    /// Velocity of the body origin, m/s.
    pub velocity_m_s: DVec3,
    /// Angular velocity, rad/s (world frame).
    pub spin_rad_s: DVec3,
}

impl Default for BodyState {
    fn default() -> Self {
        Self::at_rest(DVec3::ZERO)
    }
}

impl BodyState {
    /// A body at rest at `position_m` with the identity orientation.
    pub fn at_rest(position_m: DVec3) -> Self {
        Self {
            position_m,
            orientation: DQuat::IDENTITY,
            velocity_m_s: DVec3::ZERO,
            spin_rad_s: DVec3::ZERO,
        }
    }

    /// Moves the state on by `dt_s` at constant velocity and angular velocity (exact for that motion).
    pub fn advanced_by(&self, dt_s: f64) -> Self {
        Self {
            position_m: self.position_m + self.velocity_m_s * dt_s,
            orientation: (rotation_from_vector(self.spin_rad_s * dt_s) * self.orientation)
                .normalize(),
            ..*self
        }
    }

    /// A point of the body's local frame, in the world frame, m.
    #[inline]
    pub fn to_world(&self, local: DVec3) -> DVec3 {
        self.position_m + self.orientation * local
    }

    /// A world point in the body's local frame, m.
    #[inline]
    pub fn to_local(&self, world: DVec3) -> DVec3 {
        self.orientation.inverse() * (world - self.position_m)
    }

    /// Velocity of the body material at the world point `world`, m/s.
    #[inline]
    pub fn point_velocity(&self, world: DVec3) -> DVec3 {
        self.velocity_m_s + self.spin_rad_s.cross(world - self.position_m)
    }
}

/// A body state prepared for many point transforms (the contact loop): the rotation as a
/// matrix, and skipped altogether for the identity orientation.
#[derive(Clone, Copy, Debug)]
pub struct BodyFrame {
    /// The state it was made from.
    pub state: BodyState,
    rotation: DMat3,
    identity: bool,
}

impl BodyFrame {
    /// The frame of `state`.
    pub fn new(state: BodyState) -> Self {
        Self {
            state,
            rotation: DMat3::from_quat(state.orientation),
            identity: state.orientation == DQuat::IDENTITY,
        }
    }

    /// A world point in the body's local frame, m.
    #[inline(always)]
    pub fn to_local(&self, world: DVec3) -> DVec3 {
        let r = world - self.state.position_m;
        if self.identity {
            r
        } else {
            self.rotation.transpose() * r
        }
    }

    /// A local direction in the world frame.
    #[inline(always)]
    pub fn rotate_to_world(&self, local: DVec3) -> DVec3 {
        if self.identity {
            local
        } else {
            self.rotation * local
        }
    }

    /// A local point in the world frame, m.
    #[inline(always)]
    pub fn to_world(&self, local: DVec3) -> DVec3 {
        self.state.position_m + self.rotate_to_world(local)
    }
}

/// The rotation by the rotation vector `v` (axis × angle, rad).
pub fn rotation_from_vector(v: DVec3) -> DQuat {
    let angle = v.length();
    if angle < 1e-300 {
        DQuat::IDENTITY
    } else {
        DQuat::from_axis_angle(v / angle, angle)
    }
}

/// The motion of a body over one coupling interval [t, t + H]: its state at both ends.
///
/// Inside the interval the position follows the cubic Hermite curve through both ends' positions
/// and velocities; the angular velocity is linear in time and the orientation integrates it
/// (exact for rotation about a fixed axis).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyMotion {
    /// State at the start of the interval.
    pub start: BodyState,
    /// State at the end of the interval.
    pub end: BodyState,
    /// Interval length H, s.
    pub duration_s: f64,
}

impl BodyMotion {
    /// A body that stays in `state` (moving at its velocity) over `duration_s`.
    pub fn steady(state: BodyState, duration_s: f64) -> Self {
        Self {
            start: state,
            end: state.advanced_by(duration_s),
            duration_s,
        }
    }

    /// The state `elapsed_s` into the interval.
    pub fn at(&self, elapsed_s: f64) -> BodyState {
        let h = self.duration_s;
        if h <= 0.0 {
            return self.end;
        }
        let s = (elapsed_s / h).clamp(0.0, 1.0);
        let (p0, p1) = (self.start.position_m, self.end.position_m);
        let (v0, v1) = (self.start.velocity_m_s * h, self.end.velocity_m_s * h);
        let s2 = s * s;
        let s3 = s2 * s;
        let position_m = p0 * (2.0 * s3 - 3.0 * s2 + 1.0)
            + v0 * (s3 - 2.0 * s2 + s)
            + p1 * (-2.0 * s3 + 3.0 * s2)
            + v1 * (s3 - s2);
        let velocity_m_s = (p0 * (6.0 * s2 - 6.0 * s)
            + v0 * (3.0 * s2 - 4.0 * s + 1.0)
            + p1 * (-6.0 * s2 + 6.0 * s)
            + v1 * (3.0 * s2 - 2.0 * s))
            / h;
        let (w0, w1) = (self.start.spin_rad_s, self.end.spin_rad_s);
        let spin_rad_s = w0 + (w1 - w0) * s;
        let t = s * h;
        let turned = w0 * t + (w1 - w0) * (t * t / (2.0 * h));
        let orientation = (rotation_from_vector(turned) * self.start.orientation).normalize();
        BodyState {
            position_m,
            orientation,
            velocity_m_s,
            spin_rad_s,
        }
    }
}

/// Force and torque that the particles exert on a body, averaged over an interval.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wrench {
    /// Force, N.
    pub force_n: DVec3,
    /// Torque about the body origin, N·m, without rolling resistance.
    pub torque_nm: DVec3,
    /// Torque of the rolling resistance alone, N·m (excluded from `torque_nm`, as EDEM does for
    /// power).
    pub rolling_torque_nm: DVec3,
}

impl Wrench {
    /// `self + other × scale`, field by field.
    pub fn add_scaled(&mut self, other: &Wrench, scale: f64) {
        self.force_n += other.force_n * scale;
        self.torque_nm += other.torque_nm * scale;
        self.rolling_torque_nm += other.rolling_torque_nm * scale;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_is_exact_for_constant_velocity_and_spin() {
        let start = BodyState {
            position_m: DVec3::new(1.0, 2.0, 3.0),
            orientation: DQuat::from_rotation_x(0.3),
            velocity_m_s: DVec3::new(0.5, -1.0, 0.25),
            spin_rad_s: DVec3::new(0.0, 10.0, 0.0),
        };
        let m = BodyMotion::steady(start, 1e-3);
        let mid = m.at(0.4e-3);
        let exact = start.advanced_by(0.4e-3);
        assert!((mid.position_m - exact.position_m).length() < 1e-15);
        assert!((mid.velocity_m_s - exact.velocity_m_s).length() < 1e-12);
        assert!(mid.orientation.abs_diff_eq(exact.orientation, 1e-14));
    }

    #[test]
    fn point_velocity_includes_rotation() {
        let s = BodyState {
            spin_rad_s: DVec3::new(0.0, 0.0, 2.0),
            ..BodyState::at_rest(DVec3::ZERO)
        };
        let v = s.point_velocity(DVec3::new(1.0, 0.0, 0.0));
        assert!((v - DVec3::new(0.0, 2.0, 0.0)).length() < 1e-15);
    }
}
