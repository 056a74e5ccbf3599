//! Placements of bodies: by rotation matrix ([`Frame`], what the kinematics, the dynamics and
//! the growth solve compose) or by unit quaternion (`Isometry3`, what the support maps take).

use nalgebra::{Isometry3, IsometryMatrix3, UnitQuaternion};

/// A placement by rotation matrix and translation.
pub type Frame<T = f64> = IsometryMatrix3<T>;

/// The pose (unit quaternion rotation) of a frame.
pub fn pose_of(frame: &Frame) -> Isometry3<f64> {
    Isometry3::from_parts(frame.translation, UnitQuaternion::from_rotation_matrix(&frame.rotation))
}

/// The [`Frame`] of a pose.
#[inline]
pub fn frame(pose: &Isometry3<f64>) -> Frame {
    Frame::from_parts(pose.translation, pose.rotation.to_rotation_matrix())
}
