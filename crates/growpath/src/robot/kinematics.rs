//! Forward kinematics of the serial chain: link frames and the world-frame twists of the joints.
//!
//! The link frames are composed as rotation matrices (what the dynamics and the growth solve use):
//! a placement with the identity rotation (every joint of the paper's arm) only moves the origin,
//! and a revolute joint about a coordinate axis of its frame (the usual case) mixes two columns of
//! the rotation. Quaternion poses are made on demand ([`KinematicsData::link_pose`]).
//!
//! The number type `T` is `f64` or lanes of several samples ([`crate::robot::lanes`]).

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::geometry::frame::{pose_of, Frame};
use crate::robot::lanes::{identity, matrix_by_lane, sin_cos, splat, splat_matrix, splat_vector, zeros, Real};
use crate::robot::model::{Joint, JointType, RobotModel};

/// Workspace of forward kinematics for one model.
#[derive(Clone, Debug)]
pub struct KinematicsData<T: Real = f64> {
    /// World frame of each link.
    pub link_frames: Vec<Frame<T>>,
    /// World-frame unit twist of each joint `(angular, linear)`: moving joint `j` at unit speed moves
    /// every link `i >= j` with angular velocity `angular` and origin velocity `linear`
    /// (revolute: `(a, p × a)` for axis `a` through point `p`; prismatic: `(0, a)`).
    pub joint_twists: Vec<(Vector3<T>, Vector3<T>)>,
    /// World-frame unit twist `S_d` of each dependent body's own joint (its link,
    /// `link_frames[n + d]`, moves with `S_d` times `multiplier * qd_master`).
    pub dependent_twists: Vec<(Vector3<T>, Vector3<T>)>,
}

impl<T: Real> KinematicsData<T> {
    pub fn new(model: &RobotModel) -> Self {
        let (n, d) = (model.dof(), model.dependents.len());
        KinematicsData {
            link_frames: vec![Frame::identity(); model.link_count()],
            joint_twists: vec![(Vector3::zeros(), Vector3::zeros()); n],
            dependent_twists: vec![(Vector3::zeros(), Vector3::zeros()); d],
        }
    }

    /// Writes the frames and twists of each lane into the one-sample workspace of that lane
    /// (`out` has `T::LANES` of them).
    pub fn split_lanes(&self, out: &mut [KinematicsData]) {
        assert_eq!(out.len(), T::LANES, "split_lanes: one workspace per lane");
        let n = self.joint_twists.len();
        for (i, frame) in self.link_frames.iter().enumerate().take(n) {
            let (rotation, translation) = (frame.rotation.matrix(), &frame.translation.vector);
            let (angular, linear) = &self.joint_twists[i];
            for (lane, data) in out.iter_mut().enumerate() {
                let lane_frame = &mut data.link_frames[i];
                // Lane `lane` of a rotation matrix is one.
                for (entry, value) in lane_frame.rotation.matrix_mut_unchecked().iter_mut().zip(rotation.iter()) {
                    *entry = value.extract(lane);
                }
                for k in 0..3 {
                    lane_frame.translation.vector[k] = translation[k].extract(lane);
                    data.joint_twists[i].0[k] = angular[k].extract(lane);
                    data.joint_twists[i].1[k] = linear[k].extract(lane);
                }
            }
        }
        if !self.dependent_twists.is_empty() {
            self.split_dependent_lanes(out);
        }
    }

    /// [`Self::split_lanes`] of the dependent bodies' frames and twists.
    #[inline(never)]
    fn split_dependent_lanes(&self, out: &mut [KinematicsData]) {
        let n = self.joint_twists.len();
        for (d, (angular, linear)) in self.dependent_twists.iter().enumerate() {
            let frame = &self.link_frames[n + d];
            let (rotation, translation) = (frame.rotation.matrix(), &frame.translation.vector);
            for (lane, data) in out.iter_mut().enumerate() {
                let lane_frame = &mut data.link_frames[n + d];
                for (entry, value) in lane_frame.rotation.matrix_mut_unchecked().iter_mut().zip(rotation.iter()) {
                    *entry = value.extract(lane);
                }
                for k in 0..3 {
                    lane_frame.translation.vector[k] = translation[k].extract(lane);
                    data.dependent_twists[d].0[k] = angular[k].extract(lane);
                    data.dependent_twists[d].1[k] = linear[k].extract(lane);
                }
            }
        }
    }
}

impl KinematicsData {
    /// The world pose of link `i` (its frame with the rotation as a unit quaternion).
    pub fn link_pose(&self, i: usize) -> Isometry3<f64> {
        pose_of(&self.link_frames[i])
    }

    /// Calls `f(joint, angular, linear)` for every joint that moves link `link`, with the world
    /// twist the link gets per unit speed of that joint (the link's geometric Jacobian, column by
    /// column): for a dependent body, `multiplier_e * S_e` for the master of its own joint and of
    /// each dependent body it hangs from (`RobotModel::mimic_path`), then `S_j` for the chain
    /// joints `j` up to the link (or up to the chain link it hangs from). A joint called more
    /// than once gets the sum of the parts.
    #[inline]
    pub fn for_each_link_twist(&self, model: &RobotModel, link: usize, mut f: impl FnMut(usize, &Vector3<f64>, &Vector3<f64>)) {
        for d in model.mimic_path(link) {
            let (body, (angular, linear)) = (&model.dependents[d], &self.dependent_twists[d]);
            f(body.master, &(angular * body.multiplier), &(linear * body.multiplier));
        }
        if let Some(last) = model.rigid_through(link) {
            for joint in 0..=last {
                let (angular, linear) = &self.joint_twists[joint];
                f(joint, angular, linear);
            }
        }
    }
}

/// The motion of a joint at coordinate `q`: the pose of its child link in the joint frame.
pub fn joint_motion(joint: &Joint, q: f64) -> Isometry3<f64> {
    match joint.joint_type {
        JointType::Revolute => Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&joint.axis, q)),
        JointType::Prismatic => Isometry3::from_parts(Translation3::from(joint.axis.into_inner() * q), UnitQuaternion::identity()),
    }
}

/// `(k, sign)` when `axis` is `sign e_k`, a coordinate axis.
fn coordinate_axis(axis: &Unit<Vector3<f64>>) -> Option<(usize, f64)> {
    let a = axis.as_ref();
    let unit = |k: usize| a[k].abs() == 1.0 && a[(k + 1) % 3] == 0.0 && a[(k + 2) % 3] == 0.0;
    if unit(2) {
        Some((2, a.z))
    } else if unit(0) {
        Some((0, a.x))
    } else if unit(1) {
        Some((1, a.y))
    } else {
        None
    }
}

/// `rotation <- rotation * Rot(axis, angle)`. About a coordinate axis `e_k` only the other two
/// columns change: `Rot(e_k, angle)` maps `e_i` to `c e_i + s e_j` and `e_j` to `c e_j - s e_i`
/// for `(i, j, k)` cyclic (`coordinate` is [`coordinate_axis`] of `axis`). About another axis
/// the rotation is made lane by lane.
#[inline(always)]
fn rotate_about<T: Real>(rotation: &mut Matrix3<T>, axis: &Unit<Vector3<f64>>, coordinate: Option<(usize, f64)>, angle: T) {
    match coordinate {
        Some((k, sign)) => {
            let (s, c) = sin_cos(angle);
            let (i, j, s) = ((k + 1) % 3, (k + 2) % 3, s * splat(sign));
            let (col_i, col_j) = (rotation.column(i).into_owned(), rotation.column(j).into_owned());
            rotation.set_column(i, &(col_i * c + col_j * s));
            rotation.set_column(j, &(col_j * c - col_i * s));
        }
        None => *rotation *= matrix_by_lane::<T>(|lane| *Rotation3::from_axis_angle(axis, angle.extract(lane)).matrix()),
    }
}

/// One joint of the composition: moves `(rotation, translation)` from the parent link frame to
/// the joint's child link frame at coordinate `q`, and returns the joint's world twist (the
/// chain's loop in [`forward_kinematics`] does the same).
#[inline(always)]
fn joint_step<T: Real>(joint: &Joint, rotation: &mut Matrix3<T>, translation: &mut Vector3<T>, q: T) -> (Vector3<T>, Vector3<T>) {
    *translation += *rotation * splat_vector::<T>(&joint.placement.translation.vector);
    if joint.placement.rotation != UnitQuaternion::identity() {
        *rotation *= splat_matrix::<T>(joint.placement.rotation.to_rotation_matrix().matrix());
    }
    let coordinate = coordinate_axis(&joint.axis);
    let axis = match coordinate {
        Some((k, sign)) => rotation.column(k) * splat::<T>(sign),
        None => *rotation * splat_vector::<T>(joint.axis.as_ref()),
    };
    match joint.joint_type {
        JointType::Revolute => {
            rotate_about(rotation, &joint.axis, coordinate, q);
            // The axis is fixed by the joint's own rotation, and it passes through the origin.
            (axis, translation.cross(&axis))
        }
        JointType::Prismatic => {
            *translation += axis * q;
            (zeros(), axis)
        }
    }
}

/// Fills `data.link_frames`, `data.joint_twists` and `data.dependent_twists` for joint positions
/// `q`: `T_i = T_{i-1} * placement_i * motion_i(q_i)`, then each dependent body's
/// `T_{n+d} = T_{p_d} * placement_d * motion_d(multiplier q_master + offset)`.
pub fn forward_kinematics<T: Real>(model: &RobotModel, data: &mut KinematicsData<T>, q: &[T]) {
    assert_eq!(q.len(), model.dof(), "forward_kinematics: q has the wrong length");
    let mut rotation: Matrix3<T> = identity();
    let mut translation: Vector3<T> = zeros();
    // The chain's loop is `joint_step` written out (inlined, it cost the cost function 3% more
    // instructions).
    for (i, joint) in model.joints.iter().enumerate() {
        translation += rotation * splat_vector::<T>(&joint.placement.translation.vector);
        if joint.placement.rotation != UnitQuaternion::identity() {
            rotation *= splat_matrix::<T>(joint.placement.rotation.to_rotation_matrix().matrix());
        }
        let coordinate = coordinate_axis(&joint.axis);
        let axis = match coordinate {
            Some((k, sign)) => rotation.column(k) * splat::<T>(sign),
            None => rotation * splat_vector::<T>(joint.axis.as_ref()),
        };
        match joint.joint_type {
            JointType::Revolute => {
                rotate_about(&mut rotation, &joint.axis, coordinate, q[i]);
                // The axis is fixed by the joint's own rotation, and it passes through the origin.
                data.joint_twists[i] = (axis, translation.cross(&axis));
            }
            JointType::Prismatic => {
                translation += axis * q[i];
                data.joint_twists[i] = (zeros(), axis);
            }
        }
        data.link_frames[i] = Frame::from_parts(Translation3::from(translation), Rotation3::from_matrix_unchecked(rotation));
    }
    if !model.dependents.is_empty() {
        dependent_kinematics(model, data, q);
    }
}

/// The dependent bodies' part of [`forward_kinematics`] (kept out of line, so that the chain's
/// part inlines where it did).
#[inline(never)]
fn dependent_kinematics<T: Real>(model: &RobotModel, data: &mut KinematicsData<T>, q: &[T]) {
    let n = model.dof();
    for (d, body) in model.dependents.iter().enumerate() {
        let (mut rotation, mut translation): (Matrix3<T>, Vector3<T>) = match body.parent {
            Some(p) => (*data.link_frames[p].rotation.matrix(), data.link_frames[p].translation.vector),
            None => (identity(), zeros()),
        };
        let q_d = q[body.master] * splat::<T>(body.multiplier) + splat::<T>(body.offset);
        data.dependent_twists[d] = joint_step(&body.joint, &mut rotation, &mut translation, q_d);
        data.link_frames[n + d] = Frame::from_parts(Translation3::from(translation), Rotation3::from_matrix_unchecked(rotation));
    }
}
