//! Inverse dynamics by the recursive Newton-Euler algorithm (outward and inward iteration, Craig),
//! `tau = M(q) qdd + V(q, qd) + G(q)` (Park 1997, eq. (1)), and its exact derivatives.
//!
//! The recursion runs in world-frame spatial vectors (Featherstone's "base coordinates"): a motion
//! vector is `(angular; linear velocity of the body point at the world origin)`, a force vector
//! `(moment about the world origin; force)`. Joint axes are the world twists `S_i` of
//! [`KinematicsData::joint_twists`]. Gravity enters as the base acceleration `(0; -g)`.
//!
//! The derivatives are forward-mode tangents of this recursion, one joint direction at a time,
//! simplified by hand: a change of `q_k` moves every link `i >= k` rigidly with twist `S_k`, so
//! `dS_i/dq_k = S_k × S_i` and `dI_i/dq_k = S_k ×* I_i - I_i S_k ×`. Each direction costs `O(n)`,
//! all of them `O(n^2)`, with no allocation.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3, Vector6};

use crate::kinematics::{forward_kinematics, KinematicsData};
use crate::model::{Inertia, RobotModel};

/// A spatial motion vector `(angular; linear)`, world frame, at the world origin.
type Motion = Vector6<f64>;
/// A spatial force vector `(moment; force)`, world frame, about the world origin.
type Force = Vector6<f64>;
/// A spatial inertia, mapping a [`Motion`] to a momentum [`Force`].
type SpatialInertia = Matrix6<f64>;

/// Workspace and results of inverse dynamics for one model.
#[derive(Clone, Debug)]
pub struct DynamicsData {
    /// Joint torques (forces for prismatic joints).
    pub tau: DVector<f64>,
    /// `d tau / d q`, `d tau / d qd`, `d tau / d qdd` (= M(q)); filled by `rnea_derivatives`.
    pub dtau_dq: DMatrix<f64>,
    pub dtau_dqd: DMatrix<f64>,
    pub dtau_dqdd: DMatrix<f64>,
    /// Link poses and joint twists of the last call.
    pub kinematics: KinematicsData,
    /// Joint twists `S_i` as spatial vectors.
    axes: Vec<Motion>,
    /// Link spatial inertias `I_i`, world frame.
    inertias: Vec<SpatialInertia>,
    /// Link spatial velocities `v_i`.
    velocities: Vec<Motion>,
    /// Link spatial accelerations `a_i`, gravity included.
    accelerations: Vec<Motion>,
    /// Link momenta `I_i v_i`.
    momenta: Vec<Force>,
    /// Net force on each link, `f_i = I_i a_i + v_i ×* I_i v_i`.
    link_forces: Vec<Force>,
    /// Force transmitted by joint `i`, `F_i = sum_{j >= i} f_j`.
    joint_forces: Vec<Force>,
    /// Tangent scratch: the tangent link force of each link for one joint direction.
    tangent_forces: Vec<Force>,
}

impl DynamicsData {
    pub fn new(model: &RobotModel) -> Self {
        let n = model.dof();
        DynamicsData {
            tau: DVector::zeros(n),
            dtau_dq: DMatrix::zeros(n, n),
            dtau_dqd: DMatrix::zeros(n, n),
            dtau_dqdd: DMatrix::zeros(n, n),
            kinematics: KinematicsData::new(model),
            axes: vec![Motion::zeros(); n],
            inertias: vec![SpatialInertia::zeros(); n],
            velocities: vec![Motion::zeros(); n],
            accelerations: vec![Motion::zeros(); n],
            momenta: vec![Force::zeros(); n],
            link_forces: vec![Force::zeros(); n],
            joint_forces: vec![Force::zeros(); n],
            tangent_forces: vec![Force::zeros(); n],
        }
    }
}

fn spatial(angular: &Vector3<f64>, linear: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(angular.x, angular.y, angular.z, linear.x, linear.y, linear.z)
}

fn angular_part(x: &Vector6<f64>) -> Vector3<f64> {
    x.fixed_rows::<3>(0).into_owned()
}

fn linear_part(x: &Vector6<f64>) -> Vector3<f64> {
    x.fixed_rows::<3>(3).into_owned()
}

/// Motion cross product `m1 × m2` (the rate of `m2` carried along by the motion `m1`).
fn cross_motion(m1: &Motion, m2: &Motion) -> Motion {
    let (w1, v1, w2, v2) = (angular_part(m1), linear_part(m1), angular_part(m2), linear_part(m2));
    spatial(&w1.cross(&w2), &(w1.cross(&v2) + v1.cross(&w2)))
}

/// Force cross product `m ×* f` (the rate of `f` carried along by the motion `m`).
fn cross_force(m: &Motion, f: &Force) -> Force {
    let (w, v, n, f) = (angular_part(m), linear_part(m), angular_part(f), linear_part(f));
    spatial(&(w.cross(&n) + v.cross(&f)), &w.cross(&f))
}

/// World-frame spatial inertia of a link with mass properties `inertia` and world pose `pose`:
/// `[[I_c + m [c]×[c]×ᵀ, m [c]×], [m [c]×ᵀ, m 1]]` for the world centre of mass `c`.
fn world_spatial_inertia(inertia: &Inertia, pose: &nalgebra::Isometry3<f64>) -> SpatialInertia {
    let rotation = pose.rotation.to_rotation_matrix().into_inner();
    let com = pose * nalgebra::Point3::from(inertia.com);
    let c = com.coords.cross_matrix();
    let m = inertia.mass;
    let rotational: Matrix3<f64> = rotation * inertia.rotational * rotation.transpose() - c * c * m;
    let mut spatial_inertia = SpatialInertia::zeros();
    spatial_inertia.fixed_view_mut::<3, 3>(0, 0).copy_from(&rotational);
    spatial_inertia.fixed_view_mut::<3, 3>(0, 3).copy_from(&(c * m));
    spatial_inertia.fixed_view_mut::<3, 3>(3, 0).copy_from(&(c.transpose() * m));
    spatial_inertia.fixed_view_mut::<3, 3>(3, 3).copy_from(&(Matrix3::identity() * m));
    spatial_inertia
}

fn check_lengths(model: &RobotModel, data: &DynamicsData, q: &[f64], qd: &[f64], qdd: &[f64]) {
    let n = model.dof();
    assert!(q.len() == n && qd.len() == n && qdd.len() == n, "rnea: q, qd and qdd must have {n} entries");
    assert_eq!(data.tau.len(), n, "rnea: the DynamicsData was made for another model");
}

/// Outward iteration: joint twists, link inertias, velocities, accelerations and net link forces.
fn outward_pass(model: &RobotModel, data: &mut DynamicsData, q: &[f64], qd: &[f64], qdd: &[f64]) {
    forward_kinematics(model, &mut data.kinematics, q);
    let mut velocity = Motion::zeros();
    let mut acceleration = spatial(&Vector3::zeros(), &-model.gravity);
    for i in 0..model.dof() {
        let (angular, linear) = data.kinematics.joint_twists[i];
        let axis = spatial(&angular, &linear);
        let inertia = world_spatial_inertia(&model.links[i].inertia, &data.kinematics.link_poses[i]);
        velocity += axis * qd[i];
        acceleration += axis * qdd[i] + cross_motion(&velocity, &axis) * qd[i];
        let momentum = inertia * velocity;
        data.link_forces[i] = inertia * acceleration + cross_force(&velocity, &momentum);
        data.axes[i] = axis;
        data.inertias[i] = inertia;
        data.velocities[i] = velocity;
        data.accelerations[i] = acceleration;
        data.momenta[i] = momentum;
    }
}

/// Inward iteration: joint forces `F_i` and torques `tau_i = S_i · F_i`.
fn inward_pass(data: &mut DynamicsData) {
    let mut joint_force = Force::zeros();
    for i in (0..data.axes.len()).rev() {
        joint_force += data.link_forces[i];
        data.joint_forces[i] = joint_force;
        data.tau[i] = data.axes[i].dot(&joint_force);
    }
}

/// Joint torques for positions `q`, velocities `qd` and accelerations `qdd`; fills `data.tau`.
pub fn rnea<'a>(model: &RobotModel, data: &'a mut DynamicsData, q: &[f64], qd: &[f64], qdd: &[f64]) -> &'a DVector<f64> {
    check_lengths(model, data, q, qd, qdd);
    outward_pass(model, data, q, qd, qdd);
    inward_pass(data);
    &data.tau
}

/// `M = d tau / d qdd` from composite inertias: `M_ik = S_i · (sum_{j >= max(i,k)} I_j) S_k`.
fn mass_matrix(data: &mut DynamicsData) {
    let n = data.axes.len();
    let mut composite = SpatialInertia::zeros();
    for k in (0..n).rev() {
        composite += data.inertias[k];
        let force = composite * data.axes[k];
        for i in 0..=k {
            let m_ik = data.axes[i].dot(&force);
            data.dtau_dqdd[(i, k)] = m_ik;
            data.dtau_dqdd[(k, i)] = m_ik;
        }
    }
}

/// Sums the tangent link forces of links `k..n` inward and writes `S_i · (tangent joint force)` into
/// column `k` of `out`; joints `i < k` see the tangent force of joint `k` plus `upstream_extra`.
fn write_tangent_torques(axes: &[Motion], tangent_forces: &[Force], k: usize, upstream_extra: &Force, out: &mut DMatrix<f64>) {
    let mut joint_force = Force::zeros();
    for i in (k..axes.len()).rev() {
        joint_force += tangent_forces[i];
        out[(i, k)] = axes[i].dot(&joint_force);
    }
    let upstream = joint_force + upstream_extra;
    for (i, axis) in axes.iter().enumerate().take(k) {
        out[(i, k)] = axis.dot(&upstream);
    }
}

/// `d tau / d qd_k`: `dv_i = S_k`, `da_k = v_k × S_k`, `da_i = da_{i-1} + (S_k × S_i) qd_i` for `i > k`,
/// `df_i = I_i da_i + S_k ×* I_i v_i + v_i ×* I_i S_k`.
#[allow(clippy::needless_range_loop)] // `i` indexes several per-link arrays
fn velocity_derivatives(data: &mut DynamicsData, qd: &[f64]) {
    let n = data.axes.len();
    for k in 0..n {
        let axis_k = data.axes[k];
        let mut d_acceleration = cross_motion(&data.velocities[k], &axis_k);
        for i in k..n {
            if i > k {
                d_acceleration += cross_motion(&axis_k, &data.axes[i]) * qd[i];
            }
            let inertia = &data.inertias[i];
            data.tangent_forces[i] =
                inertia * d_acceleration + cross_force(&axis_k, &data.momenta[i]) + cross_force(&data.velocities[i], &(inertia * axis_k));
        }
        write_tangent_torques(&data.axes, &data.tangent_forces, k, &Force::zeros(), &mut data.dtau_dqd);
    }
}

/// `d tau / d q_k`. With `w = -S_k × v_k` (the tangent velocity minus the rigid carry `S_k × v_i`)
/// and `e_i = da_i - S_k × a_i` (`e_k = -S_k × a_k`, `e_i = e_{i-1} + (w × S_i) qd_i`), the tangent
/// link force is `df_i = S_k ×* f_i + g_i` with `g_i = I_i e_i + w ×* I_i v_i + v_i ×* I_i w`, and
/// `dtau_i = S_i · sum_{j >= i} g_j` for `i >= k` (the rigid carry of `F_i` is orthogonal to the
/// carried `S_i`), `dtau_i = S_i · (S_k ×* F_k + sum_{j >= k} g_j)` for `i < k`.
#[allow(clippy::needless_range_loop)] // `i` indexes several per-link arrays
fn position_derivatives(data: &mut DynamicsData, qd: &[f64]) {
    let n = data.axes.len();
    for k in 0..n {
        let axis_k = data.axes[k];
        let w = -cross_motion(&axis_k, &data.velocities[k]);
        let mut e = -cross_motion(&axis_k, &data.accelerations[k]);
        for i in k..n {
            if i > k {
                e += cross_motion(&w, &data.axes[i]) * qd[i];
            }
            let inertia = &data.inertias[i];
            data.tangent_forces[i] = inertia * e + cross_force(&w, &data.momenta[i]) + cross_force(&data.velocities[i], &(inertia * w));
        }
        let carried_joint_force = cross_force(&axis_k, &data.joint_forces[k]);
        write_tangent_torques(&data.axes, &data.tangent_forces, k, &carried_joint_force, &mut data.dtau_dq);
    }
}

/// Torques and their exact derivatives with respect to `q`, `qd`, `qdd`; fills all of `data`.
pub fn rnea_derivatives(model: &RobotModel, data: &mut DynamicsData, q: &[f64], qd: &[f64], qdd: &[f64]) {
    check_lengths(model, data, q, qd, qdd);
    outward_pass(model, data, q, qd, qdd);
    inward_pass(data);
    mass_matrix(data);
    velocity_derivatives(data, qd);
    position_derivatives(data, qd);
}
