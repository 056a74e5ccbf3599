//! The discrete objective `J = J_d + w_o J_o` of Park (1997), eq. (10), and its gradient with
//! respect to the free spline coefficients.
//!
//! - `J_d = sum_m h_m F_d(t_m)` (trapezoid weights `h_m`), with
//!   `F_d = sum_i (tau_i/tau_i^c)^2 + (omega_i/omega_i^c)^2 + (zeta_i/zeta_i^c)^2` (eq. (2));
//! - `J_o = sum_m sum_j sum_i D^P(R_i(t_m), O_j)^2` (eq. (3)).
//!
//! Both are sums over the samples, and a coefficient `C_ij` moves only the samples in
//! `j - 3 < s < j + 3`: the exact gradient accumulates each sample's derivatives into the six
//! coefficients that are non-zero there, and the paper's finite-difference gradient re-evaluates
//! only the samples a perturbed coefficient touches. The work grows linearly with `k` and `l`.
//! [`evaluate`], [`evaluate_with_gradient`] and [`crate::objective::hard_constraints::evaluate_augmented`] run the kinematics and
//! dynamics of two samples at a time, one per SIMD lane ([`crate::robot::lanes`]), with the bits of one
//! sample at a time (the paper's finite differences, [`finite_difference_gradient`], one at a time).
//!
//! The hard constraints are in [`crate::objective::hard_constraints`] (the augmented Lagrangian) and
//! [`crate::objective::linearize`] (their rows for the SQP).
//!
//! Self-collision: when the problem has self-collision link pairs (`PlanningProblem::
//! with_self_collision`), `J_o` also sums `D^P(R_a,b, R_b,c)^2` over the bodies of every such pair
//! of links, `J_o = sum_m [sum_j sum_i D^P(R_i, O_j)^2 + sum_(a,b) sum D^P(R_a, R_b)^2]`; both
//! bodies move, so the gradient pairs `grad_a` with the joints up to link `a` and `grad_b` with
//! the joints up to link `b`. Without pairs (the paper's problem) `J_o` is unchanged bit for bit.
//!

use crate::geometry::convex::ConvexBody;
use crate::objective::far_pairs::FarPairCache;
pub use crate::objective::terms::{constraint_family, constraints_per_sample, AugmentedTerms, ConstraintInstant, CONSTRAINT_FAMILIES};
pub(crate) use crate::objective::terms::phr;
use crate::robot::dynamics::{rnea, rnea_adjoint, DynamicsData};
use crate::geometry::distance::distance_at_least;
use crate::geometry::growth::{bounding_balls_disjoint, growth_function_with_gradient, penetration_growth_distance, seed_balls_disjoint_at, use_closed_form, PairGrowth, PoseGradient};
use crate::geometry::frame::{frame, Frame};
use crate::robot::kinematics::KinematicsData;
use crate::robot::lanes::{from_lanes, splat, F64x2, Real, SimdValue};
use crate::robot::model::JointType;
use crate::problem::{BodyPair, PairOther, PlanningProblem};
use crate::path::spline::{BoundaryState, SUPPORT};
use nalgebra::{Isometry3, Point3};

/// Value of the objective and its two parts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CostValue {
    /// `J = J_d + w_o J_o`.
    pub total: f64,
    /// `J_d`, the dynamic performance index.
    pub dynamic: f64,
    /// `J_o`, the sum of squared penetration growth distances (m^2).
    pub obstacle: f64,
}

/// Joint state at one sample: position, velocity, acceleration and jerk.
#[derive(Clone, Debug)]
pub struct SampleState {
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub jerk: Vec<f64>,
}

impl SampleState {
    fn zeros(n: usize) -> Self {
        SampleState { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], jerk: vec![0.0; n] }
    }
}

/// Reusable buffers of the cost evaluation for one problem (one per thread).
#[derive(Clone, Debug)]
pub struct CostWorkspace {
    /// Inverse dynamics, which also leaves the link poses and joint twists of the sample.
    pub(crate) dynamics: DynamicsData,
    /// Full coefficient rows, joint after joint, `k + 5` each.
    pub(crate) full: Vec<f64>,
    /// Gradient with respect to `full`.
    pub(crate) full_gradient: Vec<f64>,
    pub(crate) state: SampleState,
    /// Derivatives of one sample's contribution with respect to q, qd, qdd and jerk.
    pub(crate) sample_gradient: SampleState,
    /// The weights of a vector-Jacobian product of the dynamics (`dF_d/dtau` of one sample times
    /// its weight, or the torque-limit terms of the augmented Lagrangian).
    pub(crate) torque_weights: Vec<f64>,
    /// That product's result, for terms that add to `sample_gradient`.
    pub(crate) adjoint: SampleState,
    /// Two samples' kinematics and dynamics side by side (`J`, its gradient and the augmented
    /// Lagrangian run them so).
    pub(crate) pair: SamplePair,
    /// Broad phase of the obstacle term: world centre and radius of each obstacle's bounding
    /// ball (fixed), the obstacles (ascending) whose ball meets the arm's reach (fixed, see
    /// [`obstacles_within_reach`]), each link body's ball at the current sample (link-major),
    /// and the obstacles to try at the current sample.
    pub(crate) obstacle_balls: Vec<(Point3<f64>, f64)>,
    pub(crate) obstacles_within_reach: Vec<usize>,
    /// The obstacles' poses as rotation-matrix frames and their world seed points (fixed), for
    /// the growth solve.
    pub(crate) obstacle_frames: Vec<Frame>,
    pub(crate) obstacle_seeds: Vec<Point3<f64>>,
    /// The links' world poses at the current sample, made once from the kinematics' frames for the
    /// pair functions that take poses (`refresh_link_poses`).
    pub(crate) link_poses: Vec<Isometry3<f64>>,
    pub(crate) body_balls: Vec<(Point3<f64>, f64)>,
    pub(crate) obstacles_near_arm: Vec<usize>,
    /// Exact pair evaluations (GJK runs) of the clearance constraints so far.
    pub pair_evaluations: u64,
    /// Boundary states `[start, goal]` that replace the problem's in the expansion of the
    /// coefficients (the free postures of `objective::pose_goal`); `None`: the problem's.
    pub boundary: Option<[BoundaryState; 2]>,
    /// Distance bounds of the clearance constraints at the samples, from earlier evaluations
    /// (constrained mode; empty otherwise).
    pub far_pairs: FarPairCache,
    /// Per sample, a bound on `sum_c |dq_j(t_m)/dC_j,c|` over a joint's free coefficients (the
    /// same for every joint; see [`position_weights`]).
    pub(crate) position_weights: Vec<f64>,
}

impl CostWorkspace {
    pub fn new(problem: &PlanningProblem) -> Self {
        let n = problem.dof();
        let full_len = n * problem.space().full_len();
        CostWorkspace {
            dynamics: DynamicsData::new(&problem.model),
            full: vec![0.0; full_len],
            full_gradient: vec![0.0; full_len],
            state: SampleState::zeros(n),
            sample_gradient: SampleState::zeros(n),
            torque_weights: vec![0.0; n],
            adjoint: SampleState::zeros(n),
            pair: SamplePair::new(problem),
            obstacle_balls: problem.obstacles.iter().map(|o| (o.pose * o.body.ball_centre, o.body.ball_radius)).collect(),
            obstacles_within_reach: obstacles_within_reach(problem),
            obstacle_frames: problem.obstacles.iter().map(|o| frame(&o.pose)).collect(),
            obstacle_seeds: problem.obstacles.iter().map(|o| o.pose * o.body.seed()).collect(),
            link_poses: Vec::with_capacity(n),
            body_balls: Vec::with_capacity(problem.model.links.iter().map(|l| l.bodies.len()).sum()),
            obstacles_near_arm: Vec::with_capacity(problem.obstacles.len()),
            pair_evaluations: 0,
            boundary: None,
            far_pairs: FarPairCache::new(problem),
            position_weights: position_weights(problem),
        }
    }
}

/// Per sample `m`, an upper bound of `sum_c |dq_j(t_m)/dC_j,c|` over the free coefficients of a
/// joint, and of the same sum over a row [`linearize`] pulls back from `q_j`'s basis (with its
/// rounding): `sum_s |B_s(t_m)| sum_c |P_(first+s),c|`, `P` the boundary elimination's pull-back
/// (the same for every joint). A step `d` with `|d|_inf <= Delta` moves `q_j(t_m)` by at most
/// `Delta` times it.
pub(crate) fn position_weights(problem: &PlanningProblem) -> Vec<f64> {
    let space = problem.space();
    let (m, f) = (space.free_len(), space.full_len());
    let (mut unit, mut pulled) = (vec![0.0; f], vec![0.0; m]);
    let column_sums: Vec<f64> = (0..f)
        .map(|i| {
            unit.iter_mut().enumerate().for_each(|(k, u)| *u = if k == i { 1.0 } else { 0.0 });
            space.pull_back_joint(&unit, &mut pulled);
            pulled.iter().map(|v| v.abs()).sum::<f64>()
        })
        .collect();
    (0..=problem.samples())
        .map(|sample| {
            let basis = problem.sample_basis(sample);
            basis.derivatives[0].iter().enumerate().map(|(s, b)| b.abs() * column_sums[basis.first + s]).sum::<f64>()
        })
        .collect()
}

/// Two samples whose kinematics, inverse dynamics and its adjoint run side by side, one in each
/// lane of [`F64x2`] (each lane has the bits of the one-sample code): the states, and the lanes'
/// inputs and outputs of `rnea` and `rnea_adjoint`.
#[derive(Clone, Debug)]
pub(crate) struct SamplePair {
    pub(crate) states: [SampleState; 2],
    pub(crate) dynamics: DynamicsData<F64x2>,
    /// The kinematics of each lane, handed to `CostWorkspace::dynamics` by [`take_lane`].
    pub(crate) kinematics: [KinematicsData; 2],
    pub(crate) q: Vec<F64x2>,
    pub(crate) qd: Vec<F64x2>,
    pub(crate) qdd: Vec<F64x2>,
    pub(crate) jerk: Vec<F64x2>,
    pub(crate) torque_weights: Vec<F64x2>,
    /// The sample gradients of `F_d` (`dynamic_integrand`'s), jerk included.
    pub(crate) adjoint_q: Vec<F64x2>,
    pub(crate) adjoint_qd: Vec<F64x2>,
    pub(crate) adjoint_qdd: Vec<F64x2>,
    pub(crate) adjoint_jerk: Vec<F64x2>,
}

impl SamplePair {
    fn new(problem: &PlanningProblem) -> Self {
        let n = problem.dof();
        let lanes = || vec![F64x2::splat(0.0); n];
        SamplePair {
            states: [SampleState::zeros(n), SampleState::zeros(n)],
            dynamics: DynamicsData::new(&problem.model),
            kinematics: [KinematicsData::new(&problem.model), KinematicsData::new(&problem.model)],
            q: lanes(),
            qd: lanes(),
            qdd: lanes(),
            jerk: lanes(),
            torque_weights: lanes(),
            adjoint_q: lanes(),
            adjoint_qd: lanes(),
            adjoint_qdd: lanes(),
            adjoint_jerk: lanes(),
        }
    }
}

/// Fills the full coefficient rows of every joint from the free coefficients.
pub(crate) fn expand_all(problem: &PlanningProblem, free: &[f64], ws: &mut CostWorkspace) {
    for joint in 0..problem.dof() {
        expand_one(problem, free, ws, joint);
    }
}

fn expand_one(problem: &PlanningProblem, free: &[f64], ws: &mut CostWorkspace, joint: usize) {
    let space = problem.space();
    let (m, f) = (space.free_len(), space.full_len());
    let (start, goal) = match &ws.boundary {
        Some([start, goal]) => (start, goal),
        None => (&problem.start, &problem.goal),
    };
    space.expand_joint(&free[joint * m..(joint + 1) * m], start, goal, joint, &mut ws.full[joint * f..(joint + 1) * f]);
}

/// After an evaluation with gradient: the derivatives of the evaluated function with respect to
/// the boundary positions `theta(0)` and `theta(T)` of every joint (exact, through the boundary
/// elimination, `SplineSpace::pull_back_boundary_positions`), into `start` and `goal`.
pub fn boundary_position_gradients(problem: &PlanningProblem, ws: &CostWorkspace, start: &mut [f64], goal: &mut [f64]) {
    let space = problem.space();
    let f = space.full_len();
    for joint in 0..problem.dof() {
        (start[joint], goal[joint]) = space.pull_back_boundary_positions(&ws.full_gradient[joint * f..(joint + 1) * f]);
    }
}

/// Joint positions and time derivatives at sample `m` (eqs. (5), (7)-(9)) of the full
/// coefficient rows `full`, into `state`.
pub(crate) fn evaluate_state(problem: &PlanningProblem, full: &[f64], m: usize, state: &mut SampleState) {
    let space = problem.space();
    let f = space.full_len();
    let basis = problem.sample_basis(m);
    for joint in 0..problem.dof() {
        let [q, qd, qdd, jerk] = space.evaluate_basis(&full[joint * f..(joint + 1) * f], basis);
        state.q[joint] = q;
        state.qd[joint] = qd;
        state.qdd[joint] = qdd;
        state.jerk[joint] = jerk;
    }
}

/// `F_d` of eq. (2) from the joint torques, velocities and jerks (one sample, or lanes of them).
fn integrand_value<T: Real>(problem: &PlanningProblem, tau: &[T], qd: &[T], jerk: &[T]) -> T {
    let limits = &problem.limits;
    let square = |x: T| x * x;
    let mut value = T::zero();
    for i in 0..problem.dof() {
        value += square(tau[i] / splat(limits.torque[i])) + square(qd[i] / splat(limits.velocity[i])) + square(jerk[i] / splat(limits.jerk[i]));
    }
    value
}

/// `scale dF_d/dtau_i = 2 scale tau_i / tau_c,i^2`, the weights of the adjoint sweep, into `weights`.
pub(crate) fn torque_weights<T: Real>(problem: &PlanningProblem, scale: T, tau: &[T], weights: &mut [T]) {
    for ((w, t), c) in weights.iter_mut().zip(tau).zip(&problem.limits.torque) {
        *w = splat::<T>(2.0) * scale * *t / splat(c * c);
    }
}

/// Adds `scale` times the derivatives of `F_d`'s velocity and jerk terms to `g_qd` and `g_jerk`.
fn add_velocity_and_jerk_gradient<T: Real>(problem: &PlanningProblem, qd: &[T], jerk: &[T], scale: T, g_qd: &mut [T], g_jerk: &mut [T]) {
    let limits = &problem.limits;
    let two_scale = splat::<T>(2.0) * scale;
    for i in 0..problem.dof() {
        g_qd[i] += two_scale * qd[i] / splat(limits.velocity[i] * limits.velocity[i]);
        g_jerk[i] += two_scale * jerk[i] / splat(limits.jerk[i] * limits.jerk[i]);
    }
}

/// `F_d(t_m)` of eq. (2) for the state in `ws`; with `gradient`, also its derivatives, written
/// into `ws.sample_gradient` (`q`, `qd`, `qdd` overwritten, `qd` and `jerk` then added to) scaled by
/// `scale`. The torque part is the vector-Jacobian product `w^T dtau/d(q, qd, qdd)` with
/// `w_i = 2 scale tau_i / tau_c,i^2`, by the adjoint sweep of the same `rnea` call.
pub(crate) fn dynamic_integrand(problem: &PlanningProblem, ws: &mut CostWorkspace, gradient: Option<f64>) -> f64 {
    let state = &ws.state;
    rnea(&problem.model, &mut ws.dynamics, &state.q, &state.qd, &state.qdd);
    let tau = ws.dynamics.tau.as_slice();
    let value = integrand_value(problem, tau, &state.qd, &state.jerk);
    if let Some(scale) = gradient {
        torque_weights(problem, scale, tau, &mut ws.torque_weights);
        let g = &mut ws.sample_gradient;
        rnea_adjoint(&problem.model, &mut ws.dynamics, &state.qd, &ws.torque_weights, &mut g.q, &mut g.qd, &mut g.qdd);
        add_velocity_and_jerk_gradient(problem, &state.qd, &state.jerk, scale, &mut g.qd, &mut g.jerk);
    }
    value
}

/// [`dynamic_integrand`] of samples `first` and `first + 1` (the second lane repeats the last
/// sample when `first` is `l`) side by side in `ws.pair`, with `scales` the samples' gradient
/// scales; [`take_lane`] then hands each sample to the one-sample code.
pub(crate) fn dynamic_integrands_side_by_side(problem: &PlanningProblem, ws: &mut CostWorkspace, first: usize, scales: Option<[f64; 2]>) -> [f64; 2] {
    let pair = &mut ws.pair;
    for (lane, state) in pair.states.iter_mut().enumerate() {
        evaluate_state(problem, &ws.full, (first + lane).min(problem.samples()), state);
    }
    let [one, two] = &pair.states;
    for i in 0..problem.dof() {
        pair.q[i] = from_lanes(&[one.q[i], two.q[i]]);
        pair.qd[i] = from_lanes(&[one.qd[i], two.qd[i]]);
        pair.qdd[i] = from_lanes(&[one.qdd[i], two.qdd[i]]);
        pair.jerk[i] = from_lanes(&[one.jerk[i], two.jerk[i]]);
    }
    rnea(&problem.model, &mut pair.dynamics, &pair.q, &pair.qd, &pair.qdd);
    pair.dynamics.kinematics.split_lanes(&mut pair.kinematics);
    let tau = pair.dynamics.tau.as_slice();
    let values = integrand_value(problem, tau, &pair.qd, &pair.jerk);
    if let Some(scales) = scales {
        let scales = from_lanes(&scales);
        torque_weights(problem, scales, tau, &mut pair.torque_weights);
        rnea_adjoint(&problem.model, &mut pair.dynamics, &pair.qd, &pair.torque_weights, &mut pair.adjoint_q, &mut pair.adjoint_qd, &mut pair.adjoint_qdd);
        // The jerk terms start from zero, as the one-sample code's cleared gradient does.
        pair.adjoint_jerk.iter_mut().for_each(|g| *g = F64x2::splat(0.0));
        add_velocity_and_jerk_gradient(problem, &pair.qd, &pair.jerk, scales, &mut pair.adjoint_qd, &mut pair.adjoint_jerk);
    }
    [values.extract(0), values.extract(1)]
}

/// Puts lane `lane` of `ws.pair` where the one-sample code reads it: the torques and kinematics
/// into `ws.dynamics` (the kinematics by exchanging workspaces, as the lane's are not read again),
/// and with `gradient` the sample's [`dynamic_integrand`] gradient into `ws.sample_gradient`.
pub(crate) fn take_lane(problem: &PlanningProblem, ws: &mut CostWorkspace, lane: usize, gradient: bool) {
    std::mem::swap(&mut ws.dynamics.kinematics, &mut ws.pair.kinematics[lane]);
    let pair = &ws.pair;
    for (tau, lanes) in ws.dynamics.tau.iter_mut().zip(pair.dynamics.tau.iter()) {
        *tau = lanes.extract(lane);
    }
    if gradient {
        let g = &mut ws.sample_gradient;
        for i in 0..problem.dof() {
            g.q[i] = pair.adjoint_q[i].extract(lane);
            g.qd[i] = pair.adjoint_qd[i].extract(lane);
            g.qdd[i] = pair.adjoint_qdd[i].extract(lane);
            g.jerk[i] = pair.adjoint_jerk[i].extract(lane);
        }
    }
}

/// `sum_j sum_i D^P(R_i, O_j)^2` at the state in `ws` (sample `m`, joint positions `ws.state.q`),
/// whose link poses the inverse dynamics of the same sample left in `ws.dynamics.kinematics` (so
/// `dynamic_integrand` or `take_lane` runs first); with `gradient`, adds its derivative with
/// respect to `q`, scaled by `scale`, into `ws.sample_gradient.q`. A pair that the far-pair cache
/// proves apart is skipped (`D^P = 0`, as computed); the bounds of the tests that prove a pair
/// apart are kept for the next evaluation.
fn obstacle_term(problem: &PlanningProblem, ws: &mut CostWorkspace, m: usize, gradient: Option<f64>) -> f64 {
    if problem.obstacles.is_empty() {
        return 0.0;
    }
    broad_phase(problem, ws);
    let kinematics = &ws.dynamics.kinematics;
    let mut value = 0.0;
    let mut body_index = 0;
    let q = &ws.state.q;
    for (link_index, link) in problem.model.links.iter().enumerate() {
        let link_frame = &kinematics.link_frames[link_index];
        // Its pose, made when a ray-cast pair of this link first needs it.
        let mut link_pose = None;
        for body in &link.bodies {
            let (body_centre, body_radius) = ws.body_balls[body_index];
            body_index += 1;
            let body_seed = link_frame * body.seed();
            for &obstacle_index in &ws.obstacles_near_arm {
                // Pairs are link body-major, then obstacle (`PlanningProblem::body_pairs`), less the allowed ones.
                let Some(p_index) = problem.obstacle_pair_index(body_index - 1, obstacle_index) else {
                    continue;
                };
                if ws.far_pairs.proves_beyond(m, p_index, q, 0.0) {
                    continue;
                }
                let obstacle = &problem.obstacles[obstacle_index];
                // Disjoint bounding balls: D^P = 0 exactly, as penetration_growth_distance would find.
                let (obstacle_centre, obstacle_radius) = ws.obstacle_balls[obstacle_index];
                let centres = (body_centre - obstacle_centre).norm_squared();
                if centres > (body_radius + obstacle_radius).powi(2) {
                    ws.far_pairs.record(m, p_index, q, centres.sqrt() - body_radius - obstacle_radius);
                    continue;
                }
                // The rest of penetration_growth_distance (its vertex-mean ball test is the one above).
                if seed_balls_disjoint_at(body, &body_seed, &obstacle.body, &ws.obstacle_seeds[obstacle_index]) {
                    ws.far_pairs.record(m, p_index, q, (body_seed - ws.obstacle_seeds[obstacle_index]).norm() - body.max_vertex_distance_from_seed() - obstacle.body.max_vertex_distance_from_seed());
                    continue;
                }
                let obstacle_frame = &ws.obstacle_frames[obstacle_index];
                if !use_closed_form(body, &obstacle.body) {
                    if let Some(lower) = proven_apart(body, link_pose.get_or_insert_with(|| kinematics.link_pose(link_index)), &obstacle.body, &obstacle.pose) {
                        ws.far_pairs.record(m, p_index, q, lower);
                        continue;
                    }
                }
                let size = body.half_diameter() + obstacle.body.half_diameter();
                let Some(pair) = PairGrowth::overlapping(body, link_frame, &obstacle.body, obstacle_frame) else {
                    continue;
                };
                let depth = size * (1.0 - pair.sigma);
                value += depth * depth;
                if let Some(scale) = gradient {
                    // d(D^2) = 2 D (d_A + d_B) (-d sigma).
                    let growth = pair.gradient();
                    let factor = -2.0 * scale * depth * size;
                    let g_q = &mut ws.sample_gradient.q;
                    kinematics.for_each_link_twist(&problem.model, link_index, |joint, angular, linear| {
                        g_q[joint] += factor * (growth.grad_a.angular.dot(angular) + growth.grad_a.linear.dot(linear));
                    });
                }
            }
        }
    }
    value
}

/// GJK's positive lower bound of the distance of two bodies, where it proves them apart
/// (`sigma* > 1`, `D^P = 0`). Used before the ray cast of a pair (not `use_closed_form`): a
/// separating plane takes a few support points, the ray cast's `sigma*` to 1e-12 many more;
/// closed-form (box) pairs are cheaper as they are.
fn proven_apart(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> Option<f64> {
    distance_at_least(a, pose_a, b, pose_b, f64::MIN_POSITIVE)
}

/// `d_A + d_B` of a pair, the scale of its clearance constraint.
pub(crate) fn pair_scale(problem: &PlanningProblem, pair: &BodyPair) -> f64 {
    let a = &problem.model.links[pair.link].bodies[pair.body];
    let b = match pair.other {
        PairOther::Obstacle(j) => &problem.obstacles[j].body,
        PairOther::Body { link, body } => &problem.model.links[link].bodies[body],
    };
    a.half_diameter() + b.half_diameter()
}

/// The two bodies of a pair and their world poses at the current sample.
pub(crate) fn pair_bodies<'a>(problem: &'a PlanningProblem, link_poses: &[Isometry3<f64>], pair: &BodyPair) -> (&'a ConvexBody, Isometry3<f64>, &'a ConvexBody, Isometry3<f64>) {
    let a = &problem.model.links[pair.link].bodies[pair.body];
    let pose_a = link_poses[pair.link];
    match pair.other {
        PairOther::Obstacle(j) => (a, pose_a, &problem.obstacles[j].body, problem.obstacles[j].pose),
        PairOther::Body { link, body } => (a, pose_a, &problem.model.links[link].bodies[body], link_poses[link]),
    }
}

/// Fills `ws.link_poses` from the current sample's link frames.
pub(crate) fn refresh_link_poses(ws: &mut CostWorkspace) {
    let kinematics = &ws.dynamics.kinematics;
    ws.link_poses.clear();
    ws.link_poses.extend((0..kinematics.link_frames.len()).map(|i| kinematics.link_pose(i)));
}

/// Adds `factor d f / dq` of a function `f` of a pair's poses (gradients `grad_a`, `grad_b`) into
/// `g_q`: body A moves with the joints up to its link, body B (if a link body) with the joints up
/// to its own (a dependent body's: up to its parent, and its master through its own joint).
pub(crate) fn add_pair_gradient(problem: &PlanningProblem, kinematics: &KinematicsData, pair: &BodyPair, grad_a: &PoseGradient, grad_b: &PoseGradient, factor: f64, g_q: &mut [f64]) {
    kinematics.for_each_link_twist(&problem.model, pair.link, |joint, angular, linear| {
        g_q[joint] += factor * (grad_a.angular.dot(angular) + grad_a.linear.dot(linear));
    });
    if let PairOther::Body { link, .. } = pair.other {
        kinematics.for_each_link_twist(&problem.model, link, |joint, angular, linear| {
            g_q[joint] += factor * (grad_b.angular.dot(angular) + grad_b.linear.dot(linear));
        });
    }
}

/// `sum D^P(R_a, R_b)^2` over the bodies of the self-collision link pairs at the state in `ws`
/// (link poses from the inverse dynamics of the same sample); with `gradient`, adds its
/// derivative with respect to `q`, scaled by `scale`, into `ws.sample_gradient.q`. Zero, exactly,
/// when the problem has no self-collision pairs.
fn self_collision_term(problem: &PlanningProblem, ws: &mut CostWorkspace, m: usize, gradient: Option<f64>) -> f64 {
    if !problem.has_link_pairs() {
        return 0.0;
    }
    refresh_link_poses(ws);
    let kinematics = &ws.dynamics.kinematics;
    let q = &ws.state.q;
    let mut value = 0.0;
    for (p_index, pair) in problem.body_pairs().iter().enumerate().filter(|(_, p)| matches!(p.other, PairOther::Body { .. })) {
        if ws.far_pairs.proves_beyond(m, p_index, q, 0.0) {
            continue;
        }
        let (a, pose_a, b, pose_b) = pair_bodies(problem, &ws.link_poses, pair);
        if bounding_balls_disjoint(a, &pose_a, b, &pose_b) {
            ws.far_pairs.record(m, p_index, q, bounding_ball_distance(a, &pose_a, b, &pose_b));
            continue;
        }
        if let Some(lower) = (!use_closed_form(a, b)).then(|| proven_apart(a, &pose_a, b, &pose_b)).flatten() {
            ws.far_pairs.record(m, p_index, q, lower);
            continue;
        }
        let depth = penetration_growth_distance(a, &pose_a, b, &pose_b);
        if depth <= 0.0 {
            continue;
        }
        value += depth * depth;
        if let Some(scale) = gradient {
            let growth = growth_function_with_gradient(a, &pose_a, b, &pose_b);
            add_pair_gradient(problem, kinematics, pair, &growth.grad_a, &growth.grad_b, -2.0 * scale * depth * (a.half_diameter() + b.half_diameter()), &mut ws.sample_gradient.q);
        }
    }
    value
}

/// The obstacles whose bounding ball meets the ball about the first joint's origin that holds
/// the link bodies in every configuration: a revolute joint keeps its distances to that origin,
/// so link `i`'s body ball lies within `sum_{1 < j <= i} |placement_j| + |ball centre| + radius`
/// of it. A prismatic joint reaches anywhere (joint limits do not bind the penalty mode), and
/// then every obstacle is within reach; so does a model with dependent bodies (not bounded here).
fn obstacles_within_reach(problem: &PlanningProblem) -> Vec<usize> {
    let model = &problem.model;
    let all: Vec<usize> = (0..problem.obstacles.len()).collect();
    if model.joints.is_empty() || !model.dependents.is_empty() || model.joints.iter().any(|j| j.joint_type == JointType::Prismatic) {
        return all;
    }
    let origin = Point3::from(model.joints[0].placement.translation.vector);
    let mut chain = 0.0;
    let mut reach: f64 = 0.0;
    for (i, link) in model.links.iter().enumerate() {
        if i > 0 {
            chain += model.joints[i].placement.translation.vector.norm();
        }
        for body in &link.bodies {
            reach = reach.max(chain + body.ball_centre.coords.norm() + body.ball_radius);
        }
    }
    all.into_iter().filter(|&o| {
        let (centre, radius) = (problem.obstacles[o].pose * problem.obstacles[o].body.ball_centre, problem.obstacles[o].body.ball_radius);
        (centre - origin).norm() <= (reach + radius) * (1.0 + 1e-12)
    }).collect()
}

/// The bounding balls of the link bodies at the current sample, and the obstacles to try: those
/// within reach, and when there are more of them than link bodies, only those whose ball meets
/// the ball around all the link bodies (about their mean centre); an obstacle beyond reach
/// costs nothing, one within reach but far from the arm one distance test per sample.
fn broad_phase(problem: &PlanningProblem, ws: &mut CostWorkspace) {
    let kinematics = &ws.dynamics.kinematics;
    ws.body_balls.clear();
    for (link, frame) in problem.model.links.iter().zip(&kinematics.link_frames) {
        ws.body_balls.extend(link.bodies.iter().map(|b| (frame * b.ball_centre, b.ball_radius)));
    }
    ws.obstacles_near_arm.clear();
    if ws.obstacles_within_reach.len() <= ws.body_balls.len() {
        ws.obstacles_near_arm.extend_from_slice(&ws.obstacles_within_reach);
        return;
    }
    let count = ws.body_balls.len().max(1) as f64;
    let centre = Point3::from(ws.body_balls.iter().fold(nalgebra::Vector3::zeros(), |acc, (c, _)| acc + c.coords) / count);
    let radius = ws.body_balls.iter().map(|(c, r)| (c - centre).norm() + r).fold(0.0, f64::max);
    for &index in &ws.obstacles_within_reach {
        let (c, r) = ws.obstacle_balls[index];
        if (c - centre).norm_squared() <= (radius + r).powi(2) {
            ws.obstacles_near_arm.push(index);
        }
    }
}

/// One sample's part of `J_d` (trapezoid-weighted) and of `J_o`.
fn sample_contribution(problem: &PlanningProblem, ws: &mut CostWorkspace, m: usize) -> (f64, f64) {
    evaluate_state(problem, &ws.full, m, &mut ws.state);
    let dynamic = problem.trapezoid_weight(m) * dynamic_integrand(problem, ws, None);
    let obstacle = obstacle_term(problem, ws, m, None) + self_collision_term(problem, ws, m, None);
    (dynamic, obstacle)
}

/// The objective (10) at the free coefficients `free`, with obstacle weight `w_o`.
pub fn evaluate(problem: &PlanningProblem, free: &[f64], obstacle_weight: f64, ws: &mut CostWorkspace) -> CostValue {
    expand_all(problem, free, ws);
    let (mut dynamic, mut obstacle) = (0.0, 0.0);
    let last = problem.samples();
    for first in (0..=last).step_by(2) {
        let integrands = dynamic_integrands_side_by_side(problem, ws, first, None);
        for (lane, m) in (first..=last.min(first + 1)).enumerate() {
            take_lane(problem, ws, lane, false);
            ws.state.q.copy_from_slice(&ws.pair.states[lane].q);
            dynamic += problem.trapezoid_weight(m) * integrands[lane];
            obstacle += obstacle_term(problem, ws, m, None) + self_collision_term(problem, ws, m, None);
        }
    }
    CostValue { total: dynamic + obstacle_weight * obstacle, dynamic, obstacle }
}

/// The objective (10) and its exact gradient with respect to the free coefficients.
pub fn evaluate_with_gradient(problem: &PlanningProblem, free: &[f64], obstacle_weight: f64, ws: &mut CostWorkspace, gradient: &mut [f64]) -> CostValue {
    expand_all(problem, free, ws);
    ws.full_gradient.iter_mut().for_each(|g| *g = 0.0);
    let (mut dynamic, mut obstacle) = (0.0, 0.0);
    let last = problem.samples();
    for first in (0..=last).step_by(2) {
        let weights = [problem.trapezoid_weight(first), problem.trapezoid_weight(last.min(first + 1))];
        let integrands = dynamic_integrands_side_by_side(problem, ws, first, Some(weights));
        for (lane, m) in (first..=last.min(first + 1)).enumerate() {
            take_lane(problem, ws, lane, true);
            ws.state.q.copy_from_slice(&ws.pair.states[lane].q);
            dynamic += weights[lane] * integrands[lane];
            obstacle += obstacle_term(problem, ws, m, Some(obstacle_weight)) + self_collision_term(problem, ws, m, Some(obstacle_weight));
            accumulate_sample_gradient(problem, ws, m);
        }
    }
    pull_back(problem, ws, gradient);
    CostValue { total: dynamic + obstacle_weight * obstacle, dynamic, obstacle }
}

/// Chain rule from a sample's state derivatives to the six coefficients non-zero there.
pub(crate) fn accumulate_sample_gradient(problem: &PlanningProblem, ws: &mut CostWorkspace, m: usize) {
    let space = problem.space();
    let (f, beta) = (space.full_len(), space.beta());
    let basis = problem.sample_basis(m);
    let g = &ws.sample_gradient;
    for joint in 0..problem.dof() {
        let by_order = [g.q[joint], g.qd[joint] * beta, g.qdd[joint] * beta * beta, g.jerk[joint] * beta * beta * beta];
        let row = &mut ws.full_gradient[joint * f + basis.first..joint * f + basis.first + SUPPORT];
        for (order, weight) in by_order.iter().enumerate() {
            for (r, b) in row.iter_mut().zip(&basis.derivatives[order]) {
                *r += weight * b;
            }
        }
    }
}

pub(crate) fn pull_back(problem: &PlanningProblem, ws: &CostWorkspace, gradient: &mut [f64]) {
    let space = problem.space();
    let (m, f) = (space.free_len(), space.full_len());
    for joint in 0..problem.dof() {
        space.pull_back_joint(&ws.full_gradient[joint * f..(joint + 1) * f], &mut gradient[joint * m..(joint + 1) * m]);
    }
}

/// The samples whose state depends on free coefficient `C_j` (`1 <= j <= k - 1`): those with
/// `j - 3 < s < j + 3`, widened to the ends when `C_j` enters the boundary elimination.
fn samples_touched(problem: &PlanningProblem, j: usize) -> std::ops::RangeInclusive<usize> {
    let k = problem.space().knot_intervals();
    let l = problem.samples();
    let lower = if j <= 2 { 0.0 } else { (j - 3) as f64 };
    let upper = if j + 2 >= k { k as f64 } else { (j + 3) as f64 };
    let to_sample = |s: f64| s * l as f64 / k as f64;
    // Strict inequalities: a sample exactly at s = j +- 3 is not moved by C_j.
    let first = if j <= 2 { 0 } else { to_sample(lower).floor() as usize + 1 };
    let last = if j + 2 >= k { l } else { (to_sample(upper).ceil() as usize).saturating_sub(1).min(l) };
    first..=last
}

/// The paper's gradient (section 4): central differences with step `relative_step * ||C||_2`,
/// perturbing one free coefficient at a time and re-evaluating only the samples it touches.
pub fn finite_difference_gradient(problem: &PlanningProblem, free: &[f64], obstacle_weight: f64, relative_step: f64, ws: &mut CostWorkspace, gradient: &mut [f64]) -> CostValue {
    let value = evaluate(problem, free, obstacle_weight, ws);
    let norm = free.iter().map(|c| c * c).sum::<f64>().sqrt();
    let step = relative_step * if norm > 0.0 { norm } else { 1.0 };
    let per_joint = problem.space().free_len();
    let mut perturbed = free.to_vec();
    for joint in 0..problem.dof() {
        for c in 0..per_joint {
            let index = joint * per_joint + c;
            let samples = samples_touched(problem, c + 1);
            let mut part = |delta: f64, ws: &mut CostWorkspace| {
                perturbed[index] = free[index] + delta;
                expand_one(problem, &perturbed, ws, joint);
                samples.clone().map(|m| sample_contribution(problem, ws, m)).map(|(d, o)| d + obstacle_weight * o).sum::<f64>()
            };
            let plus = part(step, ws);
            let minus = part(-step, ws);
            perturbed[index] = free[index];
            expand_one(problem, &perturbed, ws, joint);
            gradient[index] = (plus - minus) / (2.0 * step);
        }
    }
    value
}

#[derive(Clone, Debug, Default)]
pub struct SampledTrajectory {
    pub time: Vec<f64>,
    pub position: Vec<Vec<f64>>,
    pub velocity: Vec<Vec<f64>>,
    pub acceleration: Vec<Vec<f64>>,
    pub jerk: Vec<Vec<f64>>,
    pub torque: Vec<Vec<f64>>,
}

/// A lower bound on the distance of two placed bodies: the distance of their bounding balls.
pub(crate) fn bounding_ball_distance(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> f64 {
    ((pose_b * b.ball_centre) - (pose_a * a.ball_centre)).norm() - a.ball_radius - b.ball_radius
}

/// The joint states and torques of a path at the `l + 1` samples.
pub fn sample_trajectory(problem: &PlanningProblem, free: &[f64], ws: &mut CostWorkspace) -> SampledTrajectory {
    expand_all(problem, free, ws);
    let mut out = SampledTrajectory::default();
    for m in 0..=problem.samples() {
        evaluate_state(problem, &ws.full, m, &mut ws.state);
        rnea(&problem.model, &mut ws.dynamics, &ws.state.q, &ws.state.qd, &ws.state.qdd);
        out.time.push(problem.sample_time(m));
        out.position.push(ws.state.q.clone());
        out.velocity.push(ws.state.qd.clone());
        out.acceleration.push(ws.state.qdd.clone());
        out.jerk.push(ws.state.jerk.clone());
        out.torque.push(ws.dynamics.tau.as_slice().to_vec());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::model::park3r;
    use crate::problem::ActuatorLimits;
    use crate::path::spline::BoundaryState;

    #[test]
    fn samples_touched_matches_the_support_of_each_coefficient() {
        let problem = PlanningProblem::new(
            park3r(),
            vec![],
            BoundaryState::at_rest(vec![0.0; 3]),
            BoundaryState::at_rest(vec![1.0; 3]),
            ActuatorLimits { torque: vec![1.0; 3], velocity: vec![1.0; 3], jerk: vec![1.0; 3] },
            1.0,
            20,
            100,
        );
        // k = 20, l = 100: s_m = m / 5. C_10 touches 7 < s < 13, i.e. m = 36..=64.
        assert_eq!(samples_touched(&problem, 10), 36..=64);
        // C_1 enters the start elimination (C_-2..C_0, support down to s = 0) and reaches s < 4.
        assert_eq!(samples_touched(&problem, 1), 0..=19);
        assert_eq!(samples_touched(&problem, 19), 81..=100);
        assert_eq!(samples_touched(&problem, 17), 71..=99);
    }

    #[test]
    fn obstacles_beyond_reach_meet_no_link_body_in_any_configuration() {
        use crate::geometry::convex::ConvexBody;
        use crate::problem::Obstacle;
        use nalgebra::Vector3;
        let model = park3r();
        let cube = |x: f64, z: f64| Obstacle {
            name: "cube".into(),
            body: ConvexBody::cuboid(&Isometry3::identity(), &Vector3::new(0.05, 0.05, 0.05), Point3::origin()),
            pose: Isometry3::translation(x, 0.1, z),
            robot_body: false,
        };
        // Cubes on a line out from the base, 0.25 m apart, to 4 m.
        let obstacles: Vec<Obstacle> = (0..16).map(|i| cube(0.25 * i as f64, 0.5)).collect();
        let limits = ActuatorLimits { torque: vec![1.0; 3], velocity: vec![1.0; 3], jerk: vec![1.0; 3] };
        let problem = PlanningProblem::new(model.clone(), obstacles, BoundaryState::at_rest(vec![0.0; 3]), BoundaryState::at_rest(vec![1.0; 3]), limits, 1.0, 20, 100);
        let within = obstacles_within_reach(&problem);
        let mut met = vec![false; problem.obstacles.len()];
        let mut kinematics = KinematicsData::new(&model);
        for step in 0..4000 {
            let q: Vec<f64> = (0..3).map(|j| 7.0 * ((step * (j + 2)) as f64 * 0.37 + j as f64).sin()).collect();
            crate::robot::kinematics::forward_kinematics(&model, &mut kinematics, &q);
            for (link, frame) in model.links.iter().zip(&kinematics.link_frames) {
                for b in &link.bodies {
                    for (o, obstacle) in problem.obstacles.iter().enumerate() {
                        let gap = ((frame * b.ball_centre) - obstacle.pose * obstacle.body.ball_centre).norm() - b.ball_radius - obstacle.body.ball_radius;
                        met[o] |= gap <= 0.0;
                    }
                }
            }
        }
        for (o, &was_met) in met.iter().enumerate() {
            assert!(!was_met || within.contains(&o), "obstacle {o} is met by a link body but left out");
        }
        assert!(within.len() < problem.obstacles.len(), "some obstacles are beyond reach: {within:?}");
        assert!(met.iter().filter(|&&m| m).count() >= within.len() - 2, "the reach is tight: met {met:?}, within {within:?}");
    }

    fn clear(state: &mut SampleState) {
        for v in [&mut state.q, &mut state.qd, &mut state.qdd, &mut state.jerk] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
    }

    /// `evaluate_with_gradient` one sample at a time ([`dynamic_integrand`] in `f64`), the loop
    /// the two-lane pass replaces.
    fn one_sample_at_a_time(problem: &PlanningProblem, free: &[f64], obstacle_weight: f64, ws: &mut CostWorkspace, gradient: &mut [f64]) -> CostValue {
        expand_all(problem, free, ws);
        ws.full_gradient.iter_mut().for_each(|g| *g = 0.0);
        let (mut dynamic, mut obstacle) = (0.0, 0.0);
        for m in 0..=problem.samples() {
            evaluate_state(problem, &ws.full, m, &mut ws.state);
            clear(&mut ws.sample_gradient);
            let weight = problem.trapezoid_weight(m);
            dynamic += weight * dynamic_integrand(problem, ws, Some(weight));
            obstacle += obstacle_term(problem, ws, m, Some(obstacle_weight)) + self_collision_term(problem, ws, m, Some(obstacle_weight));
            accumulate_sample_gradient(problem, ws, m);
        }
        pull_back(problem, ws, gradient);
        CostValue { total: dynamic + obstacle_weight * obstacle, dynamic, obstacle }
    }

    #[test]
    fn samples_side_by_side_give_the_bits_of_one_sample_at_a_time() {
        // An odd and an even number of samples (the last pair has one sample or two).
        for samples in [100, 99] {
            let problem = crate::problem::paper_example(20, samples);
            let free: Vec<f64> = crate::path::spline::initial_guess(problem.space(), &problem.start, &problem.goal, samples).iter().enumerate().map(|(i, c)| c + 0.05 * (1.3 * i as f64).sin()).collect();
            let mut ws = CostWorkspace::new(&problem);
            let (mut side_by_side, mut one_at_a_time) = (vec![0.0; free.len()], vec![0.0; free.len()]);
            let value = evaluate_with_gradient(&problem, &free, 30.0, &mut ws, &mut side_by_side);
            let reference = one_sample_at_a_time(&problem, &free, 30.0, &mut ws, &mut one_at_a_time);
            assert!(reference.obstacle > 0.0, "the check must cover the obstacle term");
            assert_eq!(value, reference, "l = {samples}");
            assert_eq!(side_by_side, one_at_a_time, "l = {samples}");
            assert_eq!(evaluate(&problem, &free, 30.0, &mut ws), reference, "l = {samples}");
        }
    }
}
