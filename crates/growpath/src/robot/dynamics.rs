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
//!
//! The cost of Park (1997) needs only the vector-Jacobian products `w^T dtau/d(q, qd, qdd)`:
//! [`rnea_vjp`] (and [`rnea_adjoint`] after an [`rnea`] call) gives them in `O(n)` by the reverse
//! (adjoint) sweep of the recursion, derived below at [`rnea_adjoint`].
//!
//! Link inertias are kept in the `(m, c, I_c)` form (mass, world centre of mass, world rotational
//! inertia about it) and applied to a motion without forming the 6x6 spatial matrix; only
//! [`rnea_derivatives`] builds the matrices for its tangent sweeps and composite inertias.
//!
//! [`rnea`] and [`rnea_adjoint`] take the number type `T` of [`crate::robot::lanes`]: `f64`, or the lanes
//! of several samples computed side by side.
//!
//! Dependent bodies ([`crate::robot::model::DependentBody`], mimic joints): body `d` is a node of
//! the tree on link `p_d` (a chain link or an earlier dependent body), with joint twist `S_d` and
//! joint rates `qd_d = m qd_k`, `qdd_d = m qdd_k` (`m` its multiplier, `k` its master):
//! `v_d = v_p + S_d qd_d`, `a_d = a_p + S_d qdd_d + (v_d × S_d) qd_d`, `f_d = I_d a_d + v_d ×* I_d v_d`.
//! Its joint transmits `F_d = f_d + sum of its children's F`, which loads its parent (every chain
//! joint up to the chain link it hangs from), and its generalized force `tau_d = S_d · F_d` adds
//! `m tau_d` to the master's torque (the mimic chain rule: the virtual work
//! `tau_d dq_d = m tau_d dq_k`). Without dependent bodies every operation is the chain's.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3, Vector6};

use crate::geometry::frame::Frame;
use crate::robot::kinematics::{forward_kinematics, KinematicsData};
use crate::robot::lanes::{splat, splat_matrix, splat_vector, zeros, Real};
use crate::robot::model::{Inertia, RobotModel};

/// A spatial motion vector `(angular; linear)`, world frame, at the world origin.
type Motion<T = f64> = Vector6<T>;
/// A spatial force vector `(moment; force)`, world frame, about the world origin.
type Force<T = f64> = Vector6<T>;
/// A spatial inertia, mapping a [`Motion`] to a momentum [`Force`].
type SpatialInertia = Matrix6<f64>;

/// Workspace and results of inverse dynamics for one model.
#[derive(Clone, Debug)]
pub struct DynamicsData<T: Real = f64> {
    /// Joint torques (forces for prismatic joints).
    pub tau: DVector<T>,
    /// `d tau / d q`, `d tau / d qd`, `d tau / d qdd` (= M(q)); filled by `rnea_derivatives`.
    pub dtau_dq: DMatrix<f64>,
    pub dtau_dqd: DMatrix<f64>,
    pub dtau_dqdd: DMatrix<f64>,
    /// Link frames and joint twists of the last call.
    pub kinematics: KinematicsData<T>,
    /// Joint twists `S_i` as spatial vectors.
    axes: Vec<Motion<T>>,
    /// Link inertias `I_i`, world frame, `(m, c, I_c)` form.
    inertias: Vec<WorldInertia<T>>,
    /// The same as 6x6 matrices, for `rnea_derivatives` only.
    spatial_inertias: Vec<SpatialInertia>,
    /// Link spatial velocities `v_i`.
    velocities: Vec<Motion<T>>,
    /// Link spatial accelerations `a_i`, gravity included.
    accelerations: Vec<Motion<T>>,
    /// Link momenta `I_i v_i`.
    momenta: Vec<Force<T>>,
    /// Net force on each link, `f_i = I_i a_i + v_i ×* I_i v_i`.
    link_forces: Vec<Force<T>>,
    /// Force transmitted by joint `i`, `F_i = sum_{j >= i} f_j`.
    joint_forces: Vec<Force<T>>,
    /// Tangent scratch: the tangent link force of each link for one joint direction.
    tangent_forces: Vec<Force>,
    /// Adjoint scratch of `rnea_adjoint`: the weighted axis sums `W_i = sum_{j <= i} w_j S_j`,
    /// `I_i W_i` and the direct velocity adjoint `B_i` (see there).
    weighted_axes: Vec<Motion<T>>,
    adjoint_accelerations: Vec<Force<T>>,
    adjoint_velocities: Vec<Force<T>>,
    /// The dependent bodies' `S_d`, inertias, `v_d`, `a_d`, momenta, net forces `f_d`, and the
    /// adjoint's `W_d`, `A_d`, `B_d` (one entry per dependent body, as the chain's above).
    dependents: Vec<DependentState<T>>,
}

/// The state of one dependent body in the recursion (see the module documentation).
#[derive(Clone, Copy, Debug)]
struct DependentState<T: Real> {
    axis: Motion<T>,
    inertia: WorldInertia<T>,
    velocity: Motion<T>,
    acceleration: Motion<T>,
    momentum: Force<T>,
    force: Force<T>,
    /// `F_d`: its own force and its children's.
    joint_force: Force<T>,
    weighted_axis: Motion<T>,
    adjoint_acceleration: Force<T>,
    adjoint_velocity: Force<T>,
    /// The adjoint's subtree sums `P_d`, `Q_d`, `R_d` (see `rnea_adjoint`).
    subtree_p: Force<T>,
    subtree_q: Force<T>,
    subtree_r: Force<T>,
    /// `dL/dq_d`, `dL/dqd_d`, `dL/dqdd_d` of its own coordinate (before the chain rule).
    products: [T; 3],
}

impl<T: Real> DependentState<T> {
    fn zero() -> Self {
        DependentState {
            axis: zeros(),
            inertia: WorldInertia::zero(),
            velocity: zeros(),
            acceleration: zeros(),
            momentum: zeros(),
            force: zeros(),
            joint_force: zeros(),
            weighted_axis: zeros(),
            adjoint_acceleration: zeros(),
            adjoint_velocity: zeros(),
            subtree_p: zeros(),
            subtree_q: zeros(),
            subtree_r: zeros(),
            products: [T::zero(); 3],
        }
    }
}

impl<T: Real> DynamicsData<T> {
    pub fn new(model: &RobotModel) -> Self {
        let n = model.dof();
        DynamicsData {
            tau: DVector::zeros(n),
            dtau_dq: DMatrix::zeros(n, n),
            dtau_dqd: DMatrix::zeros(n, n),
            dtau_dqdd: DMatrix::zeros(n, n),
            kinematics: KinematicsData::new(model),
            axes: vec![Motion::zeros(); n],
            inertias: vec![WorldInertia::zero(); n],
            spatial_inertias: vec![SpatialInertia::zeros(); n],
            velocities: vec![Motion::zeros(); n],
            accelerations: vec![Motion::zeros(); n],
            momenta: vec![Force::zeros(); n],
            link_forces: vec![Force::zeros(); n],
            joint_forces: vec![Force::zeros(); n],
            tangent_forces: vec![Force::zeros(); n],
            weighted_axes: vec![Motion::zeros(); n],
            adjoint_accelerations: vec![Force::zeros(); n],
            adjoint_velocities: vec![Force::zeros(); n],
            dependents: vec![DependentState::zero(); model.dependents.len()],
        }
    }
}

#[inline(always)]
fn spatial<T: Real>(angular: &Vector3<T>, linear: &Vector3<T>) -> Vector6<T> {
    Vector6::new(angular.x, angular.y, angular.z, linear.x, linear.y, linear.z)
}

#[inline(always)]
fn angular_part<T: Real>(x: &Vector6<T>) -> Vector3<T> {
    x.fixed_rows::<3>(0).into_owned()
}

#[inline(always)]
fn linear_part<T: Real>(x: &Vector6<T>) -> Vector3<T> {
    x.fixed_rows::<3>(3).into_owned()
}

/// Motion cross product `m1 × m2` (the rate of `m2` carried along by the motion `m1`).
#[inline(always)]
fn cross_motion<T: Real>(m1: &Motion<T>, m2: &Motion<T>) -> Motion<T> {
    let (w1, v1, w2, v2) = (angular_part(m1), linear_part(m1), angular_part(m2), linear_part(m2));
    spatial(&w1.cross(&w2), &(w1.cross(&v2) + v1.cross(&w2)))
}

/// Force cross product `m ×* f` (the rate of `f` carried along by the motion `m`).
#[inline(always)]
fn cross_force<T: Real>(m: &Motion<T>, f: &Force<T>) -> Force<T> {
    let (w, v, n, f) = (angular_part(m), linear_part(m), angular_part(f), linear_part(f));
    spatial(&(w.cross(&n) + v.cross(&f)), &w.cross(&f))
}

/// Mass properties of a link in the world frame: mass `m`, centre of mass `c` and rotational
/// inertia `I_c` about it in world axes. As a spatial inertia about the world origin it maps a
/// motion `(w; v)` to the momentum `(I_c w + c × p; p)`, `p = m (v - c × w)` (the linear momentum
/// of the centre of mass, which moves at `v + w × c`).
#[derive(Clone, Copy, Debug)]
struct WorldInertia<T: Real> {
    mass: T,
    com: Vector3<T>,
    rotational: Matrix3<T>,
}

impl<T: Real> WorldInertia<T> {
    fn zero() -> Self {
        WorldInertia { mass: T::zero(), com: Vector3::zeros(), rotational: Matrix3::zeros() }
    }

    /// The link's mass properties `inertia` (link frame) at world frame `frame`.
    #[inline(always)]
    fn new(inertia: &Inertia, frame: &Frame<T>) -> Self {
        let rotation = frame.rotation.matrix();
        let com = rotation * splat_vector(&inertia.com) + frame.translation.vector;
        WorldInertia { mass: splat(inertia.mass), com, rotational: rotation * splat_matrix(&inertia.rotational) * rotation.transpose() }
    }

    /// [`Self::new`] with `R I_c R^T` summed entry by entry: the dependent bodies' (a second
    /// caller of nalgebra's matrix product made it stop inlining in the chain's outward pass).
    fn by_entries(inertia: &Inertia, frame: &Frame<T>) -> Self {
        let rotation = frame.rotation.matrix();
        let com = rotation * splat_vector(&inertia.com) + frame.translation.vector;
        let local = &inertia.rotational;
        let rotational = Matrix3::from_fn(|r, c| {
            let mut sum = T::zero();
            for i in 0..3 {
                for j in 0..3 {
                    sum += rotation[(r, i)] * splat::<T>(local[(i, j)]) * rotation[(c, j)];
                }
            }
            sum
        });
        WorldInertia { mass: splat(inertia.mass), com, rotational }
    }

    /// `I m`, the momentum of the motion `m`.
    #[inline(always)]
    fn apply(&self, m: &Motion<T>) -> Force<T> {
        let (w, v) = (angular_part(m), linear_part(m));
        let p = (v - self.com.cross(&w)) * self.mass;
        spatial(&(self.rotational * w + self.com.cross(&p)), &p)
    }

}

impl WorldInertia<f64> {
    /// The 6x6 matrix `[[I_c + m [c]×[c]×ᵀ, m [c]×], [m [c]×ᵀ, m 1]]`.
    fn matrix(&self) -> SpatialInertia {
        let c = self.com.cross_matrix();
        let m = self.mass;
        let mut spatial_inertia = SpatialInertia::zeros();
        spatial_inertia.fixed_view_mut::<3, 3>(0, 0).copy_from(&(self.rotational - c * c * m));
        spatial_inertia.fixed_view_mut::<3, 3>(0, 3).copy_from(&(c * m));
        spatial_inertia.fixed_view_mut::<3, 3>(3, 0).copy_from(&(c.transpose() * m));
        spatial_inertia.fixed_view_mut::<3, 3>(3, 3).copy_from(&(Matrix3::identity() * m));
        spatial_inertia
    }
}

fn check_lengths<T: Real>(model: &RobotModel, data: &DynamicsData<T>, q: &[T], qd: &[T], qdd: &[T]) {
    let n = model.dof();
    assert!(q.len() == n && qd.len() == n && qdd.len() == n, "rnea: q, qd and qdd must have {n} entries");
    assert_eq!(data.tau.len(), n, "rnea: the DynamicsData was made for another model");
}

/// Outward iteration: joint twists, link inertias, velocities, accelerations and net link forces.
fn outward_pass<T: Real>(model: &RobotModel, data: &mut DynamicsData<T>, q: &[T], qd: &[T], qdd: &[T]) {
    forward_kinematics(model, &mut data.kinematics, q);
    let mut velocity: Motion<T> = zeros();
    let mut acceleration = spatial(&zeros(), &-splat_vector(&model.gravity));
    for i in 0..model.dof() {
        let (angular, linear) = data.kinematics.joint_twists[i];
        let axis = spatial(&angular, &linear);
        let inertia = WorldInertia::new(&model.links[i].inertia, &data.kinematics.link_frames[i]);
        velocity += axis * qd[i];
        acceleration += axis * qdd[i] + cross_motion(&velocity, &axis) * qd[i];
        let momentum = inertia.apply(&velocity);
        data.link_forces[i] = inertia.apply(&acceleration) + cross_force(&velocity, &momentum);
        data.axes[i] = axis;
        data.inertias[i] = inertia;
        data.velocities[i] = velocity;
        data.accelerations[i] = acceleration;
        data.momenta[i] = momentum;
    }
    if !model.dependents.is_empty() {
        dependent_outward_pass(model, data, qd, qdd);
    }
}

/// The dependent bodies' part of the outward iteration (out of line: see `forward_kinematics`).
#[inline(never)]
fn dependent_outward_pass<T: Real>(model: &RobotModel, data: &mut DynamicsData<T>, qd: &[T], qdd: &[T]) {
    let n = model.dof();
    for (d, body) in model.dependents.iter().enumerate() {
        let (velocity_up, acceleration_up) = match body.parent {
            Some(p) if p < n => (data.velocities[p], data.accelerations[p]),
            Some(p) => (data.dependents[p - n].velocity, data.dependents[p - n].acceleration),
            None => (zeros(), spatial(&zeros(), &-splat_vector(&model.gravity))),
        };
        let (angular, linear) = data.kinematics.dependent_twists[d];
        let axis = spatial(&angular, &linear);
        let multiplier = splat::<T>(body.multiplier);
        let (qd_d, qdd_d) = (qd[body.master] * multiplier, qdd[body.master] * multiplier);
        let inertia = WorldInertia::by_entries(&model.links[n + d].inertia, &data.kinematics.link_frames[n + d]);
        let velocity = velocity_up + axis * qd_d;
        let acceleration = acceleration_up + axis * qdd_d + cross_motion(&velocity, &axis) * qd_d;
        let momentum = inertia.apply(&velocity);
        let state = &mut data.dependents[d];
        state.force = inertia.apply(&acceleration) + cross_force(&velocity, &momentum);
        (state.axis, state.inertia, state.velocity, state.acceleration, state.momentum) = (axis, inertia, velocity, acceleration, momentum);
    }
}

/// Inward iteration: the dependent bodies' joint forces `F_d` (children first), the chain's
/// joint forces `F_i` (with the `F_d` of the dependent bodies on links `>= i`) and torques
/// `tau_i = S_i · F_i`, then each master's `m_d S_d · F_d`.
fn inward_pass<T: Real>(model: &RobotModel, data: &mut DynamicsData<T>) {
    let n = data.axes.len();
    if !model.dependents.is_empty() {
        return inward_pass_with_dependents(model, data);
    }
    let mut joint_force: Force<T> = zeros();
    for i in (0..n).rev() {
        joint_force += data.link_forces[i];
        data.joint_forces[i] = joint_force;
        data.tau[i] = data.axes[i].dot(&joint_force);
    }
}

/// [`inward_pass`] of a model with dependent bodies (out of line: see `forward_kinematics`).
#[inline(never)]
fn inward_pass_with_dependents<T: Real>(model: &RobotModel, data: &mut DynamicsData<T>) {
    let n = data.axes.len();
    for state in data.dependents.iter_mut() {
        state.joint_force = state.force;
    }
    for (d, body) in model.dependents.iter().enumerate().rev() {
        if let Some(e) = body.parent.and_then(|p| p.checked_sub(n)) {
            let force = data.dependents[d].joint_force;
            data.dependents[e].joint_force += force;
        }
    }
    let mut joint_force: Force<T> = zeros();
    for i in (0..n).rev() {
        joint_force += data.link_forces[i];
        for (body, state) in model.dependents.iter().zip(&data.dependents) {
            if body.parent == Some(i) {
                joint_force += state.joint_force;
            }
        }
        data.joint_forces[i] = joint_force;
        data.tau[i] = data.axes[i].dot(&joint_force);
    }
    for (body, state) in model.dependents.iter().zip(&data.dependents) {
        data.tau[body.master] += state.axis.dot(&state.joint_force) * splat::<T>(body.multiplier);
    }
}

/// Joint torques for positions `q`, velocities `qd` and accelerations `qdd`; fills `data.tau`.
pub fn rnea<'a, T: Real>(model: &RobotModel, data: &'a mut DynamicsData<T>, q: &[T], qd: &[T], qdd: &[T]) -> &'a DVector<T> {
    check_lengths(model, data, q, qd, qdd);
    outward_pass(model, data, q, qd, qdd);
    inward_pass(model, data);
    &data.tau
}

/// `M = d tau / d qdd` from composite inertias: `M_ik = S_i · (sum_{j >= max(i,k)} I_j) S_k`.
fn mass_matrix(data: &mut DynamicsData) {
    let n = data.axes.len();
    let mut composite = SpatialInertia::zeros();
    for k in (0..n).rev() {
        composite += data.spatial_inertias[k];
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
            let inertia = &data.spatial_inertias[i];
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
            let inertia = &data.spatial_inertias[i];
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
    inward_pass(model, data);
    if !model.dependents.is_empty() {
        derivatives_by_adjoint(model, data, qd);
        return;
    }
    for (matrix, inertia) in data.spatial_inertias.iter_mut().zip(&data.inertias) {
        *matrix = inertia.matrix();
    }
    mass_matrix(data);
    velocity_derivatives(data, qd);
    position_derivatives(data, qd);
}

/// The derivatives of a model with dependent bodies, row by row: row `i` of each matrix is the
/// adjoint sweep ([`rnea_adjoint`]) with the weights `e_i` (the tangent sweeps above are written
/// for a serial chain).
fn derivatives_by_adjoint(model: &RobotModel, data: &mut DynamicsData, qd: &[f64]) {
    let n = model.dof();
    let mut unit = vec![0.0; n];
    let (mut row_q, mut row_qd, mut row_qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        unit[i] = 1.0;
        rnea_adjoint(model, data, qd, &unit, &mut row_q, &mut row_qd, &mut row_qdd);
        unit[i] = 0.0;
        for j in 0..n {
            data.dtau_dq[(i, j)] = row_q[j];
            data.dtau_dqd[(i, j)] = row_qd[j];
            data.dtau_dqdd[(i, j)] = row_qdd[j];
        }
    }
}

/// The vector-Jacobian products of the last [`rnea`] call on `data` (same `qd`): writes
/// `out_q = w^T dtau/dq`, `out_qd = w^T dtau/dqd` and `out_qdd = w^T dtau/dqdd = w^T M` for the
/// weights `w`, in `O(n)`.
///
/// # Derivation
/// `L = w · tau = sum_i w_i S_i · F_i = sum_j W_j · f_j` with `W_j = sum_{i <= j} w_i S_i`. With the
/// identities `m · (v ×* f) = -(v × m) · f` and `I` symmetric, a change of the link state gives
/// `W_j · df_j = A_j · da_j + B_j · dv_j` with `A_j = I_j W_j` and `B_j = -W_j ×* I_j v_j - I_j (v_j × W_j)`.
/// Reverse accumulation through `a_j = a_{j-1} + S_j qdd_j + (v_j × S_j) qd_j` and
/// `v_j = v_{j-1} + S_j qd_j` gives the adjoints `P_j = sum_{i >= j} A_i` of `a_j` and
/// `Q_j = sum_{i >= j} (B_i + qd_i S_i ×* P_i)` of `v_j`, hence
/// `dL/dqdd_k = S_k · P_k` and `dL/dqd_k = S_k · Q_k + (v_k × S_k) · P_k`.
/// A change of `q_k` moves links `j >= k` rigidly with twist `S_k`, plus (as in
/// `position_derivatives`) the velocity change `u = -S_k × v_{k-1}` and the acceleration change
/// `-S_k × a_{k-1} + u × (v_j - v_{k-1})` against the rigid carry; the carry of `W_j` and `f_j` cancels
/// in `W_j · f_j` except for the part of `W_j` upstream of `k`, so with `R_k = sum_{j >= k} (B_j + v_j ×* A_j)`
/// `dL/dq_k = (S_k ×* F_k) · W_{k-1} - P_k · (S_k × a_{k-1} + u × v_{k-1}) + R_k · u`.
///
/// A dependent body `d` on link `p` is a node of the tree with weight `m w_k` (its torque adds
/// `m tau_d` to `tau_k`): `W_d = W_p + m w_k S_d`, and its `A_d`, `B_d` as a link's. The sums
/// above run over subtrees (the links "after" a joint are its descendants; `k - 1` is its
/// parent): `P_d`, `Q_d`, `R_d` over `d` and the dependent bodies below it, which join the sums
/// of its parent. Upstream joints move it as they move their other descendants (rigidly, with
/// the same `u`); its own coordinate gets the formulas above with `k = d`, and the chain rule
/// `q_d = m q_k + offset` adds `m` times them to the master's.
#[allow(clippy::too_many_arguments)]
pub fn rnea_adjoint<T: Real>(model: &RobotModel, data: &mut DynamicsData<T>, qd: &[T], weights: &[T], out_q: &mut [T], out_qd: &mut [T], out_qdd: &mut [T]) {
    let n = model.dof();
    assert!(qd.len() == n && weights.len() == n && out_q.len() == n && out_qd.len() == n && out_qdd.len() == n, "rnea_adjoint: every vector must have {n} entries");
    assert_eq!(data.tau.len(), n, "rnea_adjoint: the DynamicsData was made for another model");
    // Forward: W_j, A_j, B_j.
    let mut weighted: Motion<T> = zeros();
    for j in 0..n {
        weighted += data.axes[j] * weights[j];
        let inertia = &data.inertias[j];
        let velocity = &data.velocities[j];
        data.weighted_axes[j] = weighted;
        data.adjoint_accelerations[j] = inertia.apply(&weighted);
        data.adjoint_velocities[j] = -cross_force(&weighted, &data.momenta[j]) - inertia.apply(&cross_motion(velocity, &weighted));
    }
    if !model.dependents.is_empty() {
        dependent_adjoints(model, data, weights, qd);
    }
    // Backward: P_k, Q_k, R_k and the products.
    let (mut p, mut q_adj, mut r): (Force<T>, Force<T>, Force<T>) = (zeros(), zeros(), zeros());
    for k in (0..n).rev() {
        let axis = &data.axes[k];
        let velocity = &data.velocities[k];
        let a_j = &data.adjoint_accelerations[k];
        p += a_j;
        for (body, state) in model.dependents.iter().zip(&data.dependents) {
            if body.parent == Some(k) {
                p += state.subtree_p;
                q_adj += state.subtree_q;
                r += state.subtree_r;
            }
        }
        q_adj += data.adjoint_velocities[k] + cross_force(axis, &p) * qd[k];
        out_qdd[k] = axis.dot(&p);
        if k == 0 {
            // The base: v_{-1} = 0 and W_{-1} = 0, so u = 0 and R_0 is not needed; a_{-1} = (0; -g).
            let gravity = spatial(&zeros(), &-splat_vector(&model.gravity));
            out_qd[0] = axis.dot(&q_adj);
            out_q[0] = -p.dot(&cross_motion(axis, &gravity));
            break;
        }
        r += data.adjoint_velocities[k] + cross_force(velocity, a_j);
        // The upstream link's state, by reference (copying the three spatial vectors cost more
        // than the products below).
        let (v_up, a_up, w_up) = (&data.velocities[k - 1], &data.accelerations[k - 1], &data.weighted_axes[k - 1]);
        let u = -cross_motion(axis, v_up);
        out_qd[k] = axis.dot(&q_adj) + u.dot(&p);
        out_q[k] = cross_force(axis, &data.joint_forces[k]).dot(w_up) - p.dot(&(cross_motion(axis, a_up) + cross_motion(&u, v_up))) + r.dot(&u);
    }
    if !model.dependents.is_empty() {
        add_dependent_adjoints(model, data, out_q, out_qd, out_qdd);
    }
}

/// The dependent bodies' part of [`rnea_adjoint`], before the chain's backward sweep (out of
/// line: see `forward_kinematics`): their `W_d`, `A_d`, `B_d`, the subtree sums `P_d = sum A`, `Q_d = sum (B + qd S ×* P)`, `R_d = sum (B + v ×* A)` (children
/// first, each added to its parent's), and each body's own `dL/dq_d`, `dL/dqd_d`, `dL/dqdd_d` by
/// the chain's formulas with `k = d` (`F_d` its joint force), kept in the states until
/// [`add_dependent_adjoints`] (the chain's sweep writes `out_*` first).
#[inline(never)]
fn dependent_adjoints<T: Real>(model: &RobotModel, data: &mut DynamicsData<T>, weights: &[T], qd: &[T]) {
    let n = model.dof();
    let gravity = spatial(&zeros(), &-splat_vector(&model.gravity));
    for (d, body) in model.dependents.iter().enumerate() {
        let upstream = match body.parent {
            Some(p) if p < n => data.weighted_axes[p],
            Some(p) => data.dependents[p - n].weighted_axis,
            None => zeros(),
        };
        let state = &mut data.dependents[d];
        let weighted = upstream + state.axis * (weights[body.master] * splat::<T>(body.multiplier));
        state.weighted_axis = weighted;
        state.adjoint_acceleration = state.inertia.apply(&weighted);
        state.adjoint_velocity = -cross_force(&weighted, &state.momentum) - state.inertia.apply(&cross_motion(&state.velocity, &weighted));
    }
    for state in data.dependents.iter_mut() {
        state.subtree_p = state.adjoint_acceleration;
        state.subtree_q = state.adjoint_velocity;
        state.subtree_r = state.adjoint_velocity + cross_force(&state.velocity, &state.adjoint_acceleration);
    }
    for (d, body) in model.dependents.iter().enumerate().rev() {
        let qd_d = qd[body.master] * splat::<T>(body.multiplier);
        let (v_up, a_up, w_up) = match body.parent {
            Some(p) if p < n => (data.velocities[p], data.accelerations[p], data.weighted_axes[p]),
            Some(p) => (data.dependents[p - n].velocity, data.dependents[p - n].acceleration, data.dependents[p - n].weighted_axis),
            None => (zeros(), gravity, zeros()),
        };
        let state = &mut data.dependents[d];
        let (axis, p) = (state.axis, state.subtree_p);
        state.subtree_q += cross_force(&axis, &p) * qd_d;
        let (q_adj, r) = (state.subtree_q, state.subtree_r);
        let u = -cross_motion(&axis, &v_up);
        let d_qdd = axis.dot(&p);
        let d_qd = axis.dot(&q_adj) + u.dot(&p);
        let d_q = cross_force(&axis, &state.joint_force).dot(&w_up) - p.dot(&(cross_motion(&axis, &a_up) + cross_motion(&u, &v_up))) + r.dot(&u);
        state.products = [d_q, d_qd, d_qdd];
        if let Some(e) = body.parent.and_then(|p| p.checked_sub(n)) {
            let (p, q, r) = (state.subtree_p, state.subtree_q, state.subtree_r);
            let parent = &mut data.dependents[e];
            parent.subtree_p += p;
            parent.subtree_q += q;
            parent.subtree_r += r;
        }
    }
}

/// Adds `m_d` times each dependent body's own products (left by [`dependent_adjoints`]) to its
/// master's: the chain rule of `q_d = m_d q_k + offset`.
#[inline(never)]
fn add_dependent_adjoints<T: Real>(model: &RobotModel, data: &DynamicsData<T>, out_q: &mut [T], out_qd: &mut [T], out_qdd: &mut [T]) {
    for (body, state) in model.dependents.iter().zip(&data.dependents) {
        let multiplier = splat::<T>(body.multiplier);
        let [d_q, d_qd, d_qdd] = state.products;
        out_q[body.master] += d_q * multiplier;
        out_qd[body.master] += d_qd * multiplier;
        out_qdd[body.master] += d_qdd * multiplier;
    }
}

/// Torques (into `data.tau`) and the vector-Jacobian products `w^T dtau/dq`, `w^T dtau/dqd`,
/// `w^T dtau/dqdd` for the weights `w` (see [`rnea_adjoint`]): [`rnea`] then [`rnea_adjoint`].
#[allow(clippy::too_many_arguments)]
pub fn rnea_vjp(model: &RobotModel, data: &mut DynamicsData, q: &[f64], qd: &[f64], qdd: &[f64], weights: &[f64], out_q: &mut [f64], out_qd: &mut [f64], out_qdd: &mut [f64]) {
    rnea(model, data, q, qd, qdd);
    rnea_adjoint(model, data, qd, weights, out_q, out_qd, out_qdd);
}
