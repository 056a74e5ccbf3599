//! Free boundary postures of tool-pose goals: the posture at `t = T` (and at `t = 0` for a
//! `[motion.start] pose`) is a variable of the optimisation, constrained to put a frame at the
//! requested pose, so that `J_d` chooses the posture on the pose's manifold (for the Panda's 7
//! joints and a 6-D pose, a curve of self-motions) instead of the IK solution.
//!
//! Variables: `x = [C (the free coefficients, n (k - 1)) | q_start (n, if free) | q_goal (n, if
//! free)]` ([`PlanningProblem::variable_len`]). A boundary position enters the path only through
//! the boundary elimination of eq. (6) (`[C_k, C_k+1, C_k+2] = from_state [theta(T), 0, 0] +
//! from_free [C_k-2, C_k-1]` at rest), which is affine, so the gradient of `J_d` and of every
//! sampled constraint with respect to `q_goal` is the chain rule through the same elimination
//! (`SplineSpace::pull_back_boundary_positions`): exact, with no new sweep over the samples.
//! The cost is evaluated by `hard_constraints::evaluate_augmented` with the boundary states replaced in the
//! workspace (`CostWorkspace::boundary`), so the samples at `t = 0` and `t = T` (which are the
//! boundary postures) carry the joint limits and the clearance margin of the posture too.
//!
//! Constraints: the pose error `e(q) = (p(q) - p*, log(R(q) R*^T))` (position in m, rotation
//! vector in the world frame, rad) is six equality constraints `h_i = s_i e_i = 0` of the
//! Powell-Hestenes-Rockafellar augmented Lagrangian (`psi = lambda h + rho h^2 / 2`, update
//! `lambda <- lambda + rho h`; `optimize::augmented`), scaled by `s_i = sqrt(3) tol / tol_i`
//! (`tol` the constraints' tolerance, `tol_i` the pose's position or orientation tolerance):
//! the augmented Lagrangian stops at `|h_i| <= tol`, which then means `|e_pos| <= tol_pos` and
//! `|e_rot| <= tol_rot`. Equalities rather than `|e| <= tol_i` inequalities: the tolerances
//! default to 1e-6 and an inequality that tight is as stiff as an equality, with a kink. The
//! Jacobian: `de_pos/dq = J_v` (the frame origin's linear velocity per joint, from the joint
//! twists), `de_rot/dq = J_l^-1(e_rot) J_w` with `J_l^-1(phi) = I - [phi]/2 + (1/theta^2 -
//! (1 + cos theta) / (2 theta sin theta)) [phi]^2`, the inverse left Jacobian of SO(3) (`dE =
//! [w] E dt` for `E = R R*^T`), exact away from `theta = pi`.
//!
//! In the SQP (`optimize::sqp`, the default solver) the same constraints are rows of each QP
//! (`objective::linearize::posture_rows`: an equality as the rows `h <= 0` and `-h <= 0`, whose l1 penalty is
//! `|h|`), and the sampled rows get their posture columns from the same elimination
//! (`objective::linearize`).
//!
//! Joint limits: the samples at `t = 0` and `t = T` are the postures, so with the joint limits
//! constrained (`HardConstraints::joint_limits`) they hold for a free posture too; without, each
//! free posture gets the limits as `2 n` inequality constraints of its own
//! (`(q_i - upper_i)/s_i + tol <= 0` and `(lower_i - q_i)/s_i + tol <= 0`, as in `cost`), so
//! that a free posture never leaves the limits the IK kept.
//!
//! A free posture is a constraint, so a problem of the paper's penalty mode with one is solved
//! in the constrained mode (`PlanningProblem::with_free_postures`, `HardConstraints::
//! for_free_postures`: joint limits and contact-free clearance, no velocity or torque limits).
//! The penalty warm start (`optimize::local_solve`) keeps the postures at their initial values
//! (the IK solutions); the SQP or the augmented Lagrangian then frees them.

use nalgebra::{DMatrix, Matrix3, Vector3, Vector6};

use crate::objective::cost::{boundary_position_gradients, phr, AugmentedTerms, CostValue, CostWorkspace};
use crate::objective::hard_constraints::evaluate_augmented;
use crate::path::spline::BoundaryState;
use crate::problem::{PlanningProblem, PoseBoundary};
use crate::robot::inverse_kinematics::frame_pose_and_jacobian;
use crate::robot::kinematics::KinematicsData;
use crate::robot::model::RobotModel;

/// Pose constraints per free posture (position, then orientation).
pub const POSE_CONSTRAINTS: usize = 6;

/// Whether the free postures carry the joint limits as constraints of their own (the sampled
/// joint limits are off).
fn own_joint_limits(problem: &PlanningProblem) -> bool {
    !problem.constraints.as_ref().is_some_and(|h| h.joint_limits)
}

/// Number of constraints of the free postures (and of their multipliers): per free posture the
/// six pose equalities, then with [`own_joint_limits`] `2 n` joint-limit inequalities.
pub fn pose_constraint_count(problem: &PlanningProblem) -> usize {
    let per_posture = POSE_CONSTRAINTS + if own_joint_limits(problem) { 2 * problem.dof() } else { 0 };
    per_posture * problem.free_postures.iter().flatten().count()
}

/// One constraint of a free posture: a pose equality `h = 0` or a joint-limit inequality `g <= 0`,
/// its value and its gradient with respect to the posture (`variable` is the index of the
/// posture's first joint in `x`).
#[derive(Clone, Debug)]
pub struct PostureConstraint {
    pub value: f64,
    pub equality: bool,
    pub variable: usize,
    /// `d value / d q_j` of the posture's joints.
    pub gradient: Vec<f64>,
}

/// Every constraint of the free postures at `x`, start first (the order of the multipliers).
pub fn posture_constraints(problem: &PlanningProblem, x: &[f64]) -> Vec<PostureConstraint> {
    let n = problem.dof();
    let tolerance = problem.constraints.as_ref().map_or(1e-6, |h| h.tolerance);
    let q = postures(problem, x);
    let mut out = Vec::with_capacity(pose_constraint_count(problem));
    let mut variable = problem.free_len();
    for (end, free) in problem.free_postures.iter().enumerate() {
        let Some(boundary) = free else { continue };
        let (e, jacobian) = pose_error_with_jacobian(&problem.model, boundary, &q[end]);
        for (i, s) in constraint_scales(boundary, tolerance).iter().enumerate() {
            out.push(PostureConstraint { value: s * e[i], equality: true, variable, gradient: (0..n).map(|j| s * jacobian[(i, j)]).collect() });
        }
        if own_joint_limits(problem) {
            for (i, joint) in problem.model.joints.iter().enumerate() {
                let scale = problem.position_scale(i);
                for (limit, sign) in [(joint.upper, 1.0), (joint.lower, -1.0)] {
                    let mut gradient = vec![0.0; n];
                    // An infinite limit: -1, constant (as `cost` leaves it out).
                    let value = if limit.is_finite() {
                        gradient[i] = sign / scale;
                        sign * (q[end][i] - limit) / scale + tolerance
                    } else {
                        -1.0
                    };
                    out.push(PostureConstraint { value, equality: false, variable, gradient });
                }
            }
        }
        variable += n;
    }
    out
}

/// The PHR term of a posture constraint and its derivative by the value: `lambda h + rho h^2 / 2`
/// for an equality, `cost`'s inequality term otherwise.
fn posture_term(c: &PostureConstraint, lambda: f64, rho: f64) -> (f64, f64) {
    if c.equality {
        (lambda * c.value + 0.5 * rho * c.value * c.value, lambda + rho * c.value)
    } else {
        phr(c.value, lambda, rho)
    }
}

/// The multiplier update of the free postures' constraints at `x` (`lambda <- lambda + rho h`,
/// `lambda <- max(0, lambda + rho g)`), returning their part of the measure `V` (`|h|`,
/// `|min(-g, lambda / rho)|`).
pub fn update_posture_multipliers(problem: &PlanningProblem, x: &[f64], multipliers: &mut [f64], rho: f64) -> f64 {
    let mut measure: f64 = 0.0;
    for (lambda, c) in multipliers.iter_mut().zip(posture_constraints(problem, x)) {
        if c.equality {
            *lambda += rho * c.value;
            measure = measure.max(c.value.abs());
        } else {
            *lambda = (*lambda + rho * c.value).max(0.0);
            measure = measure.max((-c.value).min(*lambda / rho).abs());
        }
    }
    measure
}

/// `J_l^-1(phi)`, the inverse left Jacobian of SO(3) at the rotation vector `phi`.
fn left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let k = phi.cross_matrix();
    // 1/theta^2 - (1 + cos)/(2 theta sin) = 1/12 + theta^2/720 + O(theta^4).
    let c = if theta < 1e-4 { 1.0 / 12.0 + theta * theta / 720.0 } else { 1.0 / (theta * theta) - (1.0 + theta.cos()) / (2.0 * theta * theta.sin()) };
    Matrix3::identity() - 0.5 * k + c * k * k
}

/// The pose error `e(q) = (p(q) - p*, log(R(q) R*^T))` of a boundary's frame and its Jacobian
/// `de/dq` (6 x n, position rows first).
pub fn pose_error_with_jacobian(model: &RobotModel, boundary: &PoseBoundary, q: &[f64]) -> (Vector6<f64>, DMatrix<f64>) {
    let mut data = KinematicsData::new(model);
    let (pose, mut jacobian) = frame_pose_and_jacobian(model, &mut data, &boundary.target, q);
    let position = pose.translation.vector - boundary.target.pose.translation.vector;
    let rotation: Vector3<f64> = (pose.rotation * boundary.target.pose.rotation.inverse()).scaled_axis();
    let to_log = left_jacobian_inverse(&rotation);
    for j in 0..model.dof() {
        let w = Vector3::new(jacobian[(3, j)], jacobian[(4, j)], jacobian[(5, j)]);
        jacobian.fixed_view_mut::<3, 1>(3, j).copy_from(&(to_log * w));
    }
    (Vector6::new(position.x, position.y, position.z, rotation.x, rotation.y, rotation.z), jacobian)
}

/// Reached pose errors `(|e_pos| m, |e_rot| rad)` of a boundary at `q`.
pub fn reached_pose_error(model: &RobotModel, boundary: &PoseBoundary, q: &[f64]) -> (f64, f64) {
    let (e, _) = pose_error_with_jacobian(model, boundary, q);
    (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
}

/// The scales `s_i = sqrt(3) tolerance / tol_i` of the six constraints of a boundary.
fn constraint_scales(boundary: &PoseBoundary, tolerance: f64) -> [f64; POSE_CONSTRAINTS] {
    let (p, r) = (3f64.sqrt() * tolerance / boundary.position_tolerance, 3f64.sqrt() * tolerance / boundary.orientation_tolerance);
    [p, p, p, r, r, r]
}

/// The boundary postures `[q_start, q_goal]` of the variables `x`: a free one from `x`, a fixed
/// one the problem's.
pub fn postures(problem: &PlanningProblem, x: &[f64]) -> [Vec<f64>; 2] {
    let n = problem.dof();
    let mut offset = problem.free_len();
    let fixed = [&problem.start.position, &problem.goal.position];
    let mut out = [Vec::new(), Vec::new()];
    for (end, free) in problem.free_postures.iter().enumerate() {
        out[end] = match free {
            Some(_) => {
                offset += n;
                x[offset - n..offset].to_vec()
            }
            None => fixed[end].clone(),
        };
    }
    out
}

/// The variables of a solve from the free coefficients `coefficients`: they, then the problem's
/// boundary positions of the free postures (their initial values).
pub fn initial_variables(problem: &PlanningProblem, coefficients: &[f64]) -> Vec<f64> {
    assert_eq!(coefficients.len(), problem.free_len(), "initial_variables: expected the free coefficients");
    let mut x = coefficients.to_vec();
    for (end, free) in problem.free_postures.iter().enumerate() {
        if free.is_some() {
            x.extend_from_slice(if end == 0 { &problem.start.position } else { &problem.goal.position });
        }
    }
    x
}

/// The index in the variables `x` of each free posture's first joint (`[start, goal]`; `None`:
/// fixed).
pub fn posture_slots(problem: &PlanningProblem) -> [Option<usize>; 2] {
    let mut next = problem.free_len();
    let mut slots = [None, None];
    for (end, free) in problem.free_postures.iter().enumerate() {
        if free.is_some() {
            slots[end] = Some(next);
            next += problem.dof();
        }
    }
    slots
}

/// Step (rad) of the central differences of the pose equalities' Jacobian rows.
const CURVATURE_STEP: f64 = 1e-5;

/// `hessian` (over every variable) plus the curvature of the free postures' pose equalities in
/// the SQP's Lagrangian, `sum_k lambda_k d^2 h_k / dq^2` on each posture's block (central
/// differences of the exact Jacobian rows of [`posture_constraints`]), symmetrised and made
/// positive semidefinite (its negative eigenvalues dropped: the QP needs a convex model).
/// `multipliers[k]`: the net multiplier of constraint `k` of [`posture_constraints`] (the
/// inequalities, linear, add nothing). Without it the Gauss-Newton model of `J_d` misses how
/// the pose bends a step along a posture's self-motion: on a Panda pose goal each step overshot
/// by about 3/4 (the steps' signs alternating, the l1 merit's ratio 0.26).
pub fn with_pose_curvature(problem: &PlanningProblem, x: &[f64], multipliers: &[f64], hessian: &DMatrix<f64>) -> DMatrix<f64> {
    let n = problem.dof();
    let mut out = hessian.clone();
    for first in posture_slots(problem).into_iter().flatten() {
        let eigen = pose_curvature(problem, x, multipliers, first).symmetric_eigen();
        let kept = DMatrix::from_diagonal(&eigen.eigenvalues.map(|v| v.max(0.0)));
        let convex = &eigen.eigenvectors * kept * eigen.eigenvectors.transpose();
        let mut block = out.view_mut((first, first), (n, n));
        block += convex;
    }
    out
}

/// `sum_k lambda_k d^2 h_k / dq^2` over the pose equalities of the posture whose first joint is
/// `x[first]` (central differences of their exact Jacobian rows), symmetrised.
fn pose_curvature(problem: &PlanningProblem, x: &[f64], multipliers: &[f64], first: usize) -> DMatrix<f64> {
    let n = problem.dof();
    let base = posture_constraints(problem, x);
    let mut block = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        let shifted = |sign: f64| {
            let mut y = x.to_vec();
            y[first + j] += sign * CURVATURE_STEP;
            posture_constraints(problem, &y)
        };
        let (plus, minus) = (shifted(1.0), shifted(-1.0));
        for (k, c) in base.iter().enumerate() {
            if !c.equality || c.variable != first || multipliers[k] == 0.0 {
                continue;
            }
            for i in 0..n {
                block[(i, j)] += multipliers[k] * (plus[k].gradient[i] - minus[k].gradient[i]) / (2.0 * CURVATURE_STEP);
            }
        }
    }
    0.5 * (&block + block.transpose())
}

/// Moves each free posture of `x` by the least-norm Gauss-Newton step of its pose error,
/// `dq = -J^+ e(q)` (`J = de/dq`, 6 x n; `J^T (J J^T)^-1` where it has full row rank): the
/// second-order correction of an SQP step (Nocedal and Wright, Numerical Optimization, 2nd ed.,
/// sec. 18.3). The QP's step meets the linearised pose equalities, but where it moves a posture
/// along its self-motion (a 7-joint arm's null space) the pose map's curvature leaves an error
/// of the order of the step squared; without the correction each step removed only about 40 %
/// of the error (a linear crawl, the l1 merit's ratio 0.44 step after step).
pub fn correct_postures(problem: &PlanningProblem, x: &mut [f64]) {
    let n = problem.dof();
    for (slot, boundary) in posture_slots(problem).into_iter().zip(&problem.free_postures) {
        let (Some(first), Some(boundary)) = (slot, boundary) else { continue };
        let (error, jacobian) = pose_error_with_jacobian(&problem.model, boundary, &x[first..first + n]);
        // The least-norm least-squares step (singular values below 1e-9 of the largest dropped:
        // a frame whose pose fewer joints than six move, or a singular posture).
        let svd = jacobian.svd(true, true);
        let cutoff = 1e-9 * svd.singular_values.max();
        let Ok(step) = svd.solve(&nalgebra::DVector::from_column_slice(error.as_slice()), cutoff) else { continue };
        x[first..first + n].iter_mut().zip(step.iter()).for_each(|(q, d)| *q -= d);
    }
}

/// The problem with its boundary positions where the variables `x` put the free postures (as
/// `PathSolution::problem_at_postures` does with a solution's): the path whose certificate the
/// SQP's window check takes; the problem itself without free postures.
pub fn problem_at_variables<'a>(problem: &'a PlanningProblem, x: &[f64]) -> std::borrow::Cow<'a, PlanningProblem> {
    if !problem.has_free_postures() {
        return std::borrow::Cow::Borrowed(problem);
    }
    let [start, goal] = postures(problem, x);
    std::borrow::Cow::Owned(problem.at_postures(&start, &goal))
}

/// The boundary states of the path at the variables `x`: the problem's, with the positions of
/// the free postures from `x` (for `CostWorkspace::boundary`).
pub fn boundary_states(problem: &PlanningProblem, x: &[f64]) -> [BoundaryState; 2] {
    let [q_start, q_goal] = postures(problem, x);
    let (mut start, mut goal) = (problem.start.clone(), problem.goal.clone());
    start.position.clone_from(&q_start);
    goal.position.clone_from(&q_goal);
    [start, goal]
}

/// After an evaluation with gradient (`ws.full_gradient` filled, boundary states replaced): the
/// derivatives by the free postures into their slots of `gradient` (over every variable).
pub fn add_posture_gradients(problem: &PlanningProblem, ws: &CostWorkspace, gradient: &mut [f64]) {
    let n = problem.dof();
    let (mut g_start, mut g_goal) = (vec![0.0; n], vec![0.0; n]);
    boundary_position_gradients(problem, ws, &mut g_start, &mut g_goal);
    for (slot, g) in posture_slots(problem).iter().zip([&g_start, &g_goal]) {
        if let Some(first) = slot {
            gradient[*first..first + n].copy_from_slice(g);
        }
    }
}

/// The augmented-Lagrangian function of the constrained mode over the variables `x` (the free
/// coefficients, then the free postures): `hard_constraints::evaluate_augmented` at the boundary postures of
/// `x`, plus the terms of the postures' constraints ([`posture_constraints`]: `lambda h + rho h^2
/// / 2` of each pose equality, the PHR term of each own joint limit), with its exact gradient;
/// `values` are `evaluate_augmented`'s (the sampled constraints and instants). Without free postures it is
/// `evaluate_augmented`, bit for bit.
pub fn evaluate_with_free_postures(problem: &PlanningProblem, x: &[f64], terms: &AugmentedTerms, ws: &mut CostWorkspace, gradient: Option<&mut [f64]>, values: Option<&mut [f64]>) -> CostValue {
    if !problem.has_free_postures() {
        return evaluate_augmented(problem, x, terms, ws, gradient, values);
    }
    let (n, c) = (problem.dof(), problem.free_len());
    assert_eq!(x.len(), problem.variable_len(), "evaluate_with_free_postures: x has the wrong length");
    ws.boundary = Some(boundary_states(problem, x));
    let coefficients = &x[..c];
    let mut value;
    let mut gradient = gradient;
    match gradient.as_deref_mut() {
        Some(g) => {
            let (g_coefficients, g_postures) = g.split_at_mut(c);
            value = evaluate_augmented(problem, coefficients, terms, ws, Some(g_coefficients), values);
            let (mut g_start, mut g_goal) = (vec![0.0; n], vec![0.0; n]);
            boundary_position_gradients(problem, ws, &mut g_start, &mut g_goal);
            let mut offset = 0;
            for (end, free) in problem.free_postures.iter().enumerate() {
                if free.is_some() {
                    g_postures[offset..offset + n].copy_from_slice(if end == 0 { &g_start } else { &g_goal });
                    offset += n;
                }
            }
        }
        None => value = evaluate_augmented(problem, coefficients, terms, ws, None, values),
    }
    ws.boundary = None;
    for (i, c) in posture_constraints(problem, x).iter().enumerate() {
        let lambda = terms.pose_multipliers.get(i).copied().unwrap_or(0.0);
        let (psi, d) = posture_term(c, lambda, terms.rho);
        value.total += psi;
        if let (Some(g), true) = (gradient.as_deref_mut(), d != 0.0) {
            for (j, dc) in c.gradient.iter().enumerate() {
                g[c.variable + j] += d * dc;
            }
        }
    }
    value
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::spline::{initial_guess, BoundaryState};
    use crate::problem::{ActuatorLimits, HardConstraints, Obstacle};
    use crate::robot::inverse_kinematics::{frame_pose, PoseTarget};
    use crate::robot::model::park3r;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn offset() -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::new(0.3, 0.05, 0.0), UnitQuaternion::from_euler_angles(0.2, -0.1, 0.3))
    }

    /// park3r from rest to rest with the goal a pose of a frame on link 3 (reached at `q_goal`),
    /// a box near the path, joint limits that bind, and the margin 0.05 m.
    fn problem(start_free: bool) -> PlanningProblem {
        problem_with(start_free, true)
    }

    fn problem_with(start_free: bool, joint_limits: bool) -> PlanningProblem {
        let model = park3r();
        let q_goal = vec![1.0, 0.5, 0.5];
        let q_start = vec![-1.0, -0.5, -0.5];
        let boundary = |q: &[f64]| PoseBoundary { target: PoseTarget { link: 2, offset: offset(), pose: frame_pose(&model, 2, &offset(), q) }, position_tolerance: 1e-6, orientation_tolerance: 1e-6 };
        let cube = crate::geometry::convex::ConvexBody::cuboid(&Isometry3::identity(), &nalgebra::Vector3::new(0.1, 0.1, 0.1), nalgebra::Point3::origin());
        let mut p = PlanningProblem::new(
            model.clone(),
            vec![Obstacle { name: "cube".into(), body: cube, pose: Isometry3::translation(0.7, 0.0, 0.9), robot_body: false }],
            BoundaryState::at_rest(q_start.clone()),
            BoundaryState::at_rest(q_goal.clone()),
            ActuatorLimits { torque: vec![1000.0, 150.0, 50.0], velocity: vec![2.5, 12.0, 12.0], jerk: vec![1000.0; 3] },
            1.0,
            8,
            24,
        )
        .with_constraints(Some(HardConstraints { clearance: 0.3, joint_limits, ..HardConstraints::default() }));
        for joint in &mut p.model.joints {
            (joint.lower, joint.upper) = (-3.0, 3.0);
        }
        // Joint 3's upper limit just above the goal (its limit constraint active at the goal).
        p.model.joints[2].upper = 0.5 + 1e-3;
        p.with_free_postures([start_free.then(|| boundary(&q_start)), Some(boundary(&q_goal))])
    }

    #[test]
    fn the_pose_curvature_matches_second_differences_and_its_added_part_is_convex() {
        // park3r's goal pose with random multipliers at postures off the goal: the curvature
        // block equals the second differences of sum_k lambda_k h_k, and what is added to the
        // Hessian is positive semidefinite and equals the block where the block is.
        let p = problem(false);
        let first = posture_slots(&p)[1].unwrap();
        let coefficients = initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let mut convex_blocks = 0;
        for trial in 0..12 {
            let mut x = initial_variables(&p, &coefficients);
            (0..3).for_each(|j| x[first + j] += 0.2 * ((trial * 3 + j) as f64 * 1.7).sin());
            let multipliers: Vec<f64> = (0..pose_constraint_count(&p)).map(|k| ((trial * 11 + k) as f64 * 0.9).cos()).collect();
            let block = pose_curvature(&p, &x, &multipliers, first);
            let lagrangian = |y: &[f64]| posture_constraints(&p, y).iter().zip(&multipliers).filter(|(c, _)| c.equality).map(|(c, m)| m * c.value).sum::<f64>();
            let h = 1e-4;
            for i in 0..3 {
                for j in 0..3 {
                    let at = |si: f64, sj: f64| {
                        let mut y = x.clone();
                        y[first + i] += si * h;
                        y[first + j] += sj * h;
                        lagrangian(&y)
                    };
                    let fd = (at(1.0, 1.0) - at(1.0, -1.0) - at(-1.0, 1.0) + at(-1.0, -1.0)) / (4.0 * h * h);
                    assert!((fd - block[(i, j)]).abs() <= 1e-4 * (1.0 + fd.abs()), "trial {trial}, ({i}, {j}): {} vs {fd}", block[(i, j)]);
                }
            }
            let zero = DMatrix::zeros(x.len(), x.len());
            let added = with_pose_curvature(&p, &x, &multipliers, &zero);
            let eigen = added.clone().symmetric_eigen();
            assert!(eigen.eigenvalues.iter().all(|v| *v >= -1e-9 * (1.0 + block.norm())), "{:?}", eigen.eigenvalues);
            if block.clone().symmetric_eigen().eigenvalues.iter().all(|v| *v >= 0.0) {
                convex_blocks += 1;
                assert!((added.view((first, first), (3, 3)) - &block).norm() <= 1e-9 * (1.0 + block.norm()));
            }
        }
        assert!(convex_blocks > 0 && convex_blocks < 12, "{convex_blocks} of 12 blocks convex: both cases unmet");
    }

    #[test]
    fn the_posture_correction_removes_a_small_pose_error_to_its_square() {
        // park3r's goal posture moved by delta: one correction leaves a pose error of the order
        // of delta^2 (Gauss-Newton on a pose that is reached: quadratic), so ten times smaller a
        // move leaves at least fifty times smaller an error (three joints for six equalities: the
        // least-squares step, exact where the pose is reached).
        let p = problem(false);
        let first = posture_slots(&p)[1].unwrap();
        let boundary = p.free_postures[1].as_ref().unwrap();
        let coefficients = initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let corrected_error = |delta: f64| {
            let mut x = initial_variables(&p, &coefficients);
            (0..3).for_each(|j| x[first + j] += delta * [0.8, -0.6, 0.5][j]);
            let before = pose_error_with_jacobian(&p.model, boundary, &x[first..first + 3]).0.norm();
            correct_postures(&p, &mut x);
            (before, pose_error_with_jacobian(&p.model, boundary, &x[first..first + 3]).0.norm())
        };
        let (before_large, after_large) = corrected_error(1e-2);
        let (before_small, after_small) = corrected_error(1e-3);
        assert!(before_large > 1e-3 && after_large < 1e-2 * before_large, "{before_large} -> {after_large}");
        assert!(after_small < after_large / 50.0, "{after_large} at 1e-2, {after_small} at 1e-3 (before: {before_small})");
    }

    #[test]
    fn the_rotation_log_jacobian_matches_central_differences() {
        let p = problem(false);
        let boundary = p.free_postures[1].as_ref().unwrap();
        // Away from the target (a rotation error of about 0.6 rad), and at it.
        for q in [vec![0.7, 0.1, 0.9], vec![1.0, 0.5, 0.5]] {
            let (_, jacobian) = pose_error_with_jacobian(&p.model, boundary, &q);
            for j in 0..3 {
                let h = 1e-6;
                let (mut plus, mut minus) = (q.clone(), q.clone());
                plus[j] += h;
                minus[j] -= h;
                let fd = (pose_error_with_jacobian(&p.model, boundary, &plus).0 - pose_error_with_jacobian(&p.model, boundary, &minus).0) / (2.0 * h);
                for i in 0..6 {
                    assert!((fd[i] - jacobian[(i, j)]).abs() <= 1e-8 * (1.0 + fd[i].abs()), "q {q:?}, row {i}, joint {j}: exact {} vs differences {}", jacobian[(i, j)], fd[i]);
                }
            }
        }
        assert!(reached_pose_error(&p.model, boundary, &[1.0, 0.5, 0.5]).0 < 1e-12);
    }

    #[test]
    fn the_extended_gradient_matches_central_differences() {
        for (start_free, joint_limits) in [(false, true), (true, true), (true, false)] {
            let p = problem_with(start_free, joint_limits);
            assert_eq!(pose_constraint_count(&p), (1 + start_free as usize) * if joint_limits { 6 } else { 12 });
            let coefficients = initial_guess(p.space(), &p.start, &p.goal, p.samples());
            // Postures off the pose (pose terms active) and coefficients off the initial guess.
            let mut x = initial_variables(&p, &coefficients);
            for (i, v) in x.iter_mut().enumerate() {
                *v += 0.05 * ((i * 7) as f64).sin();
            }
            assert_eq!(x.len(), p.variable_len());
            let mut terms = AugmentedTerms::new(&p, 50.0);
            terms.multipliers.iter_mut().enumerate().for_each(|(i, m)| *m = if i % 3 == 0 { 0.4 } else { 0.0 });
            let constraints = posture_constraints(&p, &x);
            terms.pose_multipliers.resize(pose_constraint_count(&p), 0.0);
            terms.pose_multipliers.iter_mut().zip(&constraints).enumerate().for_each(|(i, (m, c))| *m = if c.equality { 0.1 * i as f64 - 0.3 } else { 0.2 });
            assert!(joint_limits || constraints.iter().any(|c| !c.equality && c.value > -0.2 / 50.0), "a joint-limit term is active");
            let mut ws = CostWorkspace::new(&p);
            let mut g = vec![0.0; x.len()];
            let value = evaluate_with_free_postures(&p, &x, &terms, &mut ws, Some(&mut g), None);
            assert!(value.total != value.dynamic);
            for i in 0..x.len() {
                let h = 1e-6;
                let mut xp = x.clone();
                xp[i] += h;
                let fp = evaluate_with_free_postures(&p, &xp, &terms, &mut ws, None, None).total;
                xp[i] -= 2.0 * h;
                let fm = evaluate_with_free_postures(&p, &xp, &terms, &mut ws, None, None).total;
                let fd = (fp - fm) / (2.0 * h);
                assert!((fd - g[i]).abs() <= 1e-5 * (1.0 + fd.abs()), "start free {start_free}, joint limits {joint_limits}, variable {i} of {}: exact {} vs differences {fd}", x.len(), g[i]);
            }
        }
    }

    #[test]
    fn the_linearised_rows_over_the_postures_match_central_differences() {
        // The SQP's linearisation with free postures (`objective::linearize` and
        // [`posture_rows`]): J_d's gradient, every sampled row (joint limits at t = 0 and T,
        // clearance near the cube) and the pose rows, over the coefficients and both postures.
        use crate::objective::linearize::{constraints_per_sample, linearize, posture_rows, ConstraintRow, NearActive};
        for joint_limits in [true, false] {
            let p = problem_with(true, joint_limits);
            let coefficients = initial_guess(p.space(), &p.start, &p.goal, p.samples());
            let mut x = initial_variables(&p, &coefficients);
            for (i, v) in x.iter_mut().enumerate() {
                *v += 0.05 * ((i * 7) as f64).sin();
            }
            // (Positive multipliers: every pair evaluated in full, its value exact.)
            let mut terms = AugmentedTerms::new(&p, 1.0);
            terms.multipliers.iter_mut().for_each(|m| *m = 1.0);
            let mut ws = CostWorkspace::new(&p);
            let near = NearActive { limits: 0.5, clearance: 0.2 };
            let lin = linearize(&p, &x, &[], near, &mut ws);
            let count = terms.constraint_count();
            let posture = posture_rows(&p, &x, near.limits, count);
            let constraints = posture_constraints(&p, &x);
            assert_eq!(posture.iter().filter(|r| constraints[r.index - count].equality).count(), 24, "two rows per pose equality");
            let (samples, last) = (p.samples(), constraints_per_sample(&p));
            let at_ends = |r: &&ConstraintRow| r.index < last || (r.index >= samples * last && r.index < count);
            assert!(lin.rows.iter().filter(at_ends).any(|r| r.gradient[p.free_len()..].iter().any(|g| *g != 0.0)), "a row at t = 0 or T depends on its posture");
            let mut values = vec![0.0; count];
            let value = evaluate_with_free_postures(&p, &x, &terms, &mut ws, None, Some(&mut values));
            assert!((lin.cost.dynamic - value.dynamic).abs() <= 1e-12 * value.dynamic);
            for row in &lin.rows {
                assert!((row.value - values[row.index]).abs() <= 1e-14 * (1.0 + row.value.abs()), "row {}", row.index);
            }
            let h = 1e-6;
            let (mut plus, mut minus) = (vec![0.0; count], vec![0.0; count]);
            for i in 0..x.len() {
                let mut xp = x.clone();
                xp[i] += h;
                let fp = evaluate_with_free_postures(&p, &xp, &terms, &mut ws, None, Some(&mut plus)).dynamic;
                let rows_plus = posture_rows(&p, &xp, near.limits, count);
                xp[i] -= 2.0 * h;
                let fm = evaluate_with_free_postures(&p, &xp, &terms, &mut ws, None, Some(&mut minus)).dynamic;
                let rows_minus = posture_rows(&p, &xp, near.limits, count);
                assert_eq!((rows_plus.len(), rows_minus.len()), (posture.len(), posture.len()));
                let fd = (fp - fm) / (2.0 * h);
                assert!((fd - lin.gradient[i]).abs() <= 1e-6 * (1.0 + fd.abs()), "J_d, variable {i}: exact {} vs differences {fd}", lin.gradient[i]);
                for row in &lin.rows {
                    let fd = (plus[row.index] - minus[row.index]) / (2.0 * h);
                    assert!((fd - row.gradient[i]).abs() <= 1e-5 * (1.0 + fd.abs()), "row {}, variable {i}: exact {} vs differences {fd}", row.index, row.gradient[i]);
                }
                for (j, row) in posture.iter().enumerate() {
                    let fd = (rows_plus[j].value - rows_minus[j].value) / (2.0 * h);
                    assert!((fd - row.gradient[i]).abs() <= 1e-6 * (1.0 + fd.abs()), "pose row {j} (index {}), variable {i}: exact {} vs differences {fd}", row.index, row.gradient[i]);
                }
            }
        }
    }

    #[test]
    fn without_free_postures_it_is_evaluate_augmented_bit_for_bit() {
        let p = problem(false).with_free_postures([None, None]);
        let x: Vec<f64> = initial_guess(p.space(), &p.start, &p.goal, p.samples()).iter().map(|v| v + 0.01).collect();
        let terms = AugmentedTerms::new(&p, 10.0);
        let mut ws = CostWorkspace::new(&p);
        let (mut a, mut b) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        let va = evaluate_with_free_postures(&p, &x, &terms, &mut ws, Some(&mut a), None);
        let vb = evaluate_augmented(&p, &x, &terms, &mut ws, Some(&mut b), None);
        assert_eq!(va, vb);
        assert_eq!(a, b);
    }
}
