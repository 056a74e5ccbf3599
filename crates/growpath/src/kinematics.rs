//! Forward kinematics of the serial chain: link poses and the world-frame twists of the joints.

use nalgebra::{Isometry3, Vector3};

use crate::model::RobotModel;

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

/// Fills `data.link_poses` and `data.joint_twists` for joint positions `q`.
pub fn forward_kinematics(model: &RobotModel, data: &mut KinematicsData, q: &[f64]) {
    let _ = (model, data, q);
    todo!()
}
