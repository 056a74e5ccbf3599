//! Inverse kinematics: joint positions that put a frame of the arm at a given pose.
//!
//! Damped least squares (Levenberg-Marquardt) on the pose error
//! `e = (p* - p(q), log(R* R(q)^T))` (position in m, rotation as a world-frame rotation vector in
//! rad), with the step `dq = J^T (J J^T + lambda^2 I)^-1 e_c` from the geometric Jacobian of the
//! frame (the joint twists of forward kinematics), `e_c` the error clamped to 0.1 m and 0.5 rad
//! (Buss's clamped DLS: far targets are approached in steps the linearisation holds for), each
//! step projected onto the joint limits; the damping halves after a step that lowers `|e|` and
//! grows fourfold after one that does not.
//! Solves start from the given posture and from deterministic restarts spread over the joint
//! limits (a Halton sequence), so that the same request gives the same answers.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix6, Vector3, Vector6};

use crate::robot::kinematics::{forward_kinematics, KinematicsData};
use crate::robot::model::RobotModel;

/// The pose wanted for a frame rigidly attached to link `link`.
#[derive(Clone, Debug)]
pub struct PoseTarget {
    /// Index of the moving link that carries the frame.
    pub link: usize,
    /// The frame's pose in the link frame.
    pub offset: Isometry3<f64>,
    /// The pose wanted for the frame, in the base frame.
    pub pose: Isometry3<f64>,
}

/// Settings of [`solve_pose`].
#[derive(Clone, Debug)]
pub struct IkOptions {
    /// Largest position error accepted (m).
    pub position_tolerance: f64,
    /// Largest orientation error accepted (rad).
    pub orientation_tolerance: f64,
    /// Iterations per start.
    pub max_iterations: usize,
    /// Starts besides the given posture.
    pub restarts: usize,
    /// Initial damping `lambda`.
    pub damping: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions { position_tolerance: 1e-6, orientation_tolerance: 1e-6, max_iterations: 500, restarts: 8, damping: 1e-2 }
    }
}

/// The result of one start.
#[derive(Clone, Debug)]
pub struct IkSolution {
    pub q: Vec<f64>,
    /// `|p* - p(q)|` (m).
    pub position_error: f64,
    /// The angle of `R* R(q)^T` (rad).
    pub orientation_error: f64,
    pub iterations: usize,
    /// Both errors within their tolerances.
    pub converged: bool,
    /// 0 for the given posture, `r` for restart `r`.
    pub start: usize,
}

/// The frame's pose at `q`, and the 6 x n geometric Jacobian (linear rows first) of the frame's
/// origin velocity and angular velocity.
pub fn frame_pose_and_jacobian(model: &RobotModel, data: &mut KinematicsData, target: &PoseTarget, q: &[f64]) -> (Isometry3<f64>, DMatrix<f64>) {
    forward_kinematics(model, data, q);
    let pose = data.link_pose(target.link) * target.offset;
    let origin = pose.translation.vector;
    let mut jacobian = DMatrix::zeros(6, model.dof());
    for j in 0..=target.link {
        let (angular, linear) = &data.joint_twists[j];
        let velocity = linear + angular.cross(&origin);
        jacobian.fixed_view_mut::<3, 1>(0, j).copy_from(&velocity);
        jacobian.fixed_view_mut::<3, 1>(3, j).copy_from(angular);
    }
    (pose, jacobian)
}

/// The pose error `(p* - p, log(R* R^T))`.
fn pose_error(target: &Isometry3<f64>, pose: &Isometry3<f64>) -> Vector6<f64> {
    let position = target.translation.vector - pose.translation.vector;
    let rotation: Vector3<f64> = (target.rotation * pose.rotation.inverse()).scaled_axis();
    Vector6::new(position.x, position.y, position.z, rotation.x, rotation.y, rotation.z)
}

/// Largest position error (m) and orientation error (rad) one step aims to remove.
const STEP_POSITION: f64 = 0.1;
const STEP_ORIENTATION: f64 = 0.5;

/// The error with its position and orientation parts shortened to the step limits.
fn clamped(error: &Vector6<f64>) -> Vector6<f64> {
    let mut out = *error;
    for (offset, limit) in [(0, STEP_POSITION), (3, STEP_ORIENTATION)] {
        let norm = error.fixed_rows::<3>(offset).norm();
        if norm > limit {
            out.fixed_rows_mut::<3>(offset).scale_mut(limit / norm);
        }
    }
    out
}

fn clamp_to_limits(model: &RobotModel, q: &mut [f64]) {
    for (x, joint) in q.iter_mut().zip(&model.joints) {
        *x = x.clamp(joint.lower, joint.upper);
    }
}

/// The `index`-th point of the Halton sequence in base `base`, in (0, 1).
fn halton(mut index: usize, base: usize) -> f64 {
    let (mut result, mut fraction) = (0.0, 1.0);
    while index > 0 {
        fraction /= base as f64;
        result += fraction * (index % base) as f64;
        index /= base;
    }
    result
}

const PRIMES: [usize; 12] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37];

/// Start `r` (0: `q_start`; else a Halton point in the limits, `q_start + (h - 1/2) 2 pi` for an
/// unlimited joint).
fn start_posture(model: &RobotModel, q_start: &[f64], r: usize) -> Vec<f64> {
    if r == 0 {
        return q_start.to_vec();
    }
    model
        .joints
        .iter()
        .enumerate()
        .map(|(j, joint)| {
            let h = halton(r, PRIMES[j % PRIMES.len()]);
            if joint.lower.is_finite() && joint.upper.is_finite() {
                joint.lower + h * (joint.upper - joint.lower)
            } else {
                q_start[j] + (h - 0.5) * 2.0 * std::f64::consts::PI
            }
        })
        .collect()
}

/// Damped least squares from one start posture.
fn solve_from(model: &RobotModel, target: &PoseTarget, q0: Vec<f64>, options: &IkOptions, start: usize) -> IkSolution {
    let mut data = KinematicsData::new(model);
    let mut q = q0;
    clamp_to_limits(model, &mut q);
    let (pose, mut jacobian) = frame_pose_and_jacobian(model, &mut data, target, &q);
    let mut error = pose_error(&target.pose, &pose);
    let mut damping = options.damping;
    let mut iterations = 0;
    let done = |e: &Vector6<f64>| {
        e.fixed_rows::<3>(0).norm() <= options.position_tolerance && e.fixed_rows::<3>(3).norm() <= options.orientation_tolerance
    };
    while iterations < options.max_iterations && !done(&error) {
        iterations += 1;
        let jjt: Matrix6<f64> = Matrix6::from_iterator((&jacobian * jacobian.transpose()).iter().copied());
        let system = jjt + Matrix6::identity() * (damping * damping);
        let Some(cholesky) = system.cholesky() else { break };
        let y = cholesky.solve(&clamped(&error));
        let step: DVector<f64> = jacobian.transpose() * DVector::from_column_slice(y.as_slice());
        let mut candidate: Vec<f64> = q.iter().zip(step.iter()).map(|(x, dx)| x + dx).collect();
        clamp_to_limits(model, &mut candidate);
        let (new_pose, new_jacobian) = frame_pose_and_jacobian(model, &mut data, target, &candidate);
        let new_error = pose_error(&target.pose, &new_pose);
        if new_error.norm() < error.norm() {
            (q, jacobian, error) = (candidate, new_jacobian, new_error);
            damping = (damping * 0.5).max(1e-9);
        } else {
            damping *= 4.0;
            if damping > 1e6 {
                break; // no descent even with tiny steps: a local minimum of |e| (or a limit)
            }
        }
    }
    IkSolution {
        position_error: error.fixed_rows::<3>(0).norm(),
        orientation_error: error.fixed_rows::<3>(3).norm(),
        converged: done(&error),
        q,
        iterations,
        start,
    }
}

/// One solution per start: `q_start` first, then `options.restarts` restarts.
pub fn solve_pose(model: &RobotModel, target: &PoseTarget, q_start: &[f64], options: &IkOptions) -> Vec<IkSolution> {
    assert_eq!(q_start.len(), model.dof(), "solve_pose: q_start has the wrong length");
    assert!(target.link < model.dof(), "solve_pose: no link {}", target.link);
    (0..=options.restarts).map(|r| solve_from(model, target, start_posture(model, q_start, r), options, r)).collect()
}

/// The converged solution nearest to `q_start` (Euclidean in joint space; the first start wins
/// ties), if any.
pub fn nearest_solution<'a>(solutions: &'a [IkSolution], q_start: &[f64]) -> Option<&'a IkSolution> {
    let distance = |s: &IkSolution| s.q.iter().zip(q_start).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
    solutions.iter().filter(|s| s.converged).fold(None, |best: Option<&IkSolution>, s| match best {
        Some(b) if distance(b) <= distance(s) => Some(b),
        _ => Some(s),
    })
}

/// The pose of `target`'s frame at `q` (forward kinematics).
pub fn frame_pose(model: &RobotModel, link: usize, offset: &Isometry3<f64>, q: &[f64]) -> Isometry3<f64> {
    let mut data = KinematicsData::new(model);
    forward_kinematics(model, &mut data, q);
    data.link_pose(link) * offset
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::model::park3r;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn reaches_poses_of_the_paper_arm_from_other_postures() {
        let model = park3r();
        let offset = Isometry3::from_parts(Translation3::new(0.5, 0.0, 0.0), UnitQuaternion::identity());
        for (truth, start) in [([0.3, -0.4, 0.9], [0.0, 0.0, 0.0]), ([-1.2, 0.7, -0.5], [0.5, -0.2, 0.3]), ([2.0, 0.1, 1.4], [-2.0, 0.0, 0.0])] {
            let target = PoseTarget { link: 2, offset, pose: frame_pose(&model, 2, &offset, &truth) };
            let solutions = solve_pose(&model, &target, &start, &IkOptions::default());
            let best = nearest_solution(&solutions, &start).expect("a solution");
            let reached = frame_pose(&model, 2, &offset, &best.q);
            assert!((reached.translation.vector - target.pose.translation.vector).norm() <= 1e-6);
            assert!(reached.rotation.angle_to(&target.pose.rotation) <= 1e-6);
            assert!(best.position_error <= 1e-6 && best.orientation_error <= 1e-6);
        }
    }

    #[test]
    fn an_unreachable_pose_does_not_converge() {
        let model = park3r();
        let target = PoseTarget {
            link: 2,
            offset: Isometry3::identity(),
            pose: Isometry3::from_parts(Translation3::new(3.0, 0.0, 0.0), UnitQuaternion::identity()),
        };
        let solutions = solve_pose(&model, &target, &[0.0; 3], &IkOptions::default());
        assert_eq!(solutions.len(), 9);
        assert!(solutions.iter().all(|s| !s.converged && s.position_error > 1.0));
        assert!(nearest_solution(&solutions, &[0.0; 3]).is_none());
    }

    #[test]
    fn solutions_are_deterministic_and_within_the_limits() {
        let mut model = park3r();
        for joint in &mut model.joints {
            joint.lower = -1.0;
            joint.upper = 1.0;
        }
        let offset = Isometry3::identity();
        let target = PoseTarget { link: 2, offset, pose: frame_pose(&model, 2, &offset, &[0.8, -0.9, 0.95]) };
        let a = solve_pose(&model, &target, &[0.0; 3], &IkOptions::default());
        let b = solve_pose(&model, &target, &[0.0; 3], &IkOptions::default());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.q, y.q);
            assert!(x.q.iter().all(|v| (-1.0..=1.0).contains(v)));
        }
        assert!(nearest_solution(&a, &[0.0; 3]).is_some());
    }
}
