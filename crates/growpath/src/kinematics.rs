//! Forward kinematics of the serial chain: link poses and the world-frame twists of the joints.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::model::{Joint, JointType, RobotModel};

/// Workspace of forward kinematics for one model.
#[derive(Clone, Debug)]
pub struct KinematicsData {
    /// World pose of each link frame.
    pub link_poses: Vec<Isometry3<f64>>,
    /// World-frame unit twist of each joint `(angular, linear)`: moving joint `j` at unit speed moves
    /// every link `i >= j` with angular velocity `angular` and origin velocity `linear`
    /// (revolute: `(a, p × a)` for axis `a` through point `p`; prismatic: `(0, a)`).
    pub joint_twists: Vec<(Vector3<f64>, Vector3<f64>)>,
}

impl KinematicsData {
    pub fn new(model: &RobotModel) -> Self {
        let n = model.dof();
        KinematicsData { link_poses: vec![Isometry3::identity(); n], joint_twists: vec![(Vector3::zeros(), Vector3::zeros()); n] }
    }
}

/// The motion of a joint at coordinate `q`: the pose of its child link in the joint frame.
pub fn joint_motion(joint: &Joint, q: f64) -> Isometry3<f64> {
    match joint.joint_type {
        JointType::Revolute => Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&joint.axis, q)),
        JointType::Prismatic => Isometry3::from_parts(Translation3::from(joint.axis.into_inner() * q), UnitQuaternion::identity()),
    }
}

/// World-frame unit twist of a joint whose child link has world pose `link_pose`.
///
/// The joint motion keeps its axis fixed, and the link origin lies on the axis of a revolute joint,
/// so the axis is the link's rotation applied to the joint-frame axis, through the link origin.
fn joint_twist(joint: &Joint, link_pose: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let axis = link_pose.rotation * joint.axis.into_inner();
    match joint.joint_type {
        JointType::Revolute => (axis, link_pose.translation.vector.cross(&axis)),
        JointType::Prismatic => (Vector3::zeros(), axis),
    }
}

/// Fills `data.link_poses` and `data.joint_twists` for joint positions `q`.
pub fn forward_kinematics(model: &RobotModel, data: &mut KinematicsData, q: &[f64]) {
    assert_eq!(q.len(), model.dof(), "forward_kinematics: q has the wrong length");
    let mut parent = Isometry3::identity();
    for (i, joint) in model.joints.iter().enumerate() {
        let pose = parent * joint.placement * joint_motion(joint, q[i]);
        data.link_poses[i] = pose;
        data.joint_twists[i] = joint_twist(joint, &pose);
        parent = pose;
    }
}
