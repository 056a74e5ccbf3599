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
//! [`evaluate`], [`evaluate_with_gradient`] and [`evaluate_augmented`] run the kinematics and
//! dynamics of two samples at a time, one per SIMD lane ([`crate::robot::lanes`]), with the bits of one
//! sample at a time (the paper's finite differences, [`finite_difference_gradient`], one at a time).
//!
//! Self-collision: when the problem has self-collision link pairs (`PlanningProblem::
//! with_self_collision`), `J_o` also sums `D^P(R_a,b, R_b,c)^2` over the bodies of every such pair
//! of links, `J_o = sum_m [sum_j sum_i D^P(R_i, O_j)^2 + sum_(a,b) sum D^P(R_a, R_b)^2]`; both
//! bodies move, so the gradient pairs `grad_a` with the joints up to link `a` and `grad_b` with
//! the joints up to link `b`. Without pairs (the paper's problem) `J_o` is unchanged bit for bit.
//!
//! Hard constraints (`evaluate_augmented`): the augmented-Lagrangian function of the constrained
//! mode, `L = J_d + sum_i psi(g_i)`, with per-sample constraints `g_i(q, qd, tau) <= 0` and the
//! Powell-Hestenes-Rockafellar term `psi = (max(0, lambda + rho g)^2 - lambda^2) / (2 rho)`;
//! its exact gradient goes through the same per-sample chain rule. Constraint instants
//! ([`ConstraintInstant`]) add clearance constraints between the samples, each at the instant of
//! least clearance of its pair within its window (located at every evaluation), so that the
//! margin holds where the sampled path would cut a corner.

use crate::geometry::convex::ConvexBody;
use crate::objective::far_pairs::{separation_along, FarPairCache, SKIP_SLACK};
use crate::objective::limit_instants::{limit_instant_terms, LimitPath};
pub use crate::objective::terms::{constraint_family, constraints_per_sample, AugmentedTerms, ConstraintInstant, CONSTRAINT_FAMILIES};
pub(crate) use crate::objective::terms::phr;
use crate::robot::dynamics::{rnea, rnea_adjoint, DynamicsData};
use crate::geometry::distance::{distance_at_least, distance_until, DistanceGradient};
use crate::geometry::growth::{bounding_balls_disjoint, growth_function, growth_function_with_gradient, penetration_growth_distance, seed_balls_disjoint_at, use_closed_form, PairGrowth, PoseGradient};
use crate::geometry::frame::{frame, Frame};
use crate::robot::kinematics::{forward_kinematics, KinematicsData};
use crate::robot::lanes::{from_lanes, splat, F64x2, Real, SimdValue};
use crate::robot::model::JointType;
use crate::problem::{BodyPair, HardConstraints, PairOther, PlanningProblem};
use crate::path::spline::{add_state_row, local_basis, BoundaryState, LocalBasis, SUPPORT};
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
    full_gradient: Vec<f64>,
    state: SampleState,
    /// Derivatives of one sample's contribution with respect to q, qd, qdd and jerk.
    sample_gradient: SampleState,
    /// The weights of a vector-Jacobian product of the dynamics (`dF_d/dtau` of one sample times
    /// its weight, or the torque-limit terms of the augmented Lagrangian).
    torque_weights: Vec<f64>,
    /// That product's result, for terms that add to `sample_gradient`.
    adjoint: SampleState,
    /// Two samples' kinematics and dynamics side by side (`J`, its gradient and the augmented
    /// Lagrangian run them so).
    pair: SamplePair,
    /// Broad phase of the obstacle term: world centre and radius of each obstacle's bounding
    /// ball (fixed), the obstacles (ascending) whose ball meets the arm's reach (fixed, see
    /// [`obstacles_within_reach`]), each link body's ball at the current sample (link-major),
    /// and the obstacles to try at the current sample.
    obstacle_balls: Vec<(Point3<f64>, f64)>,
    obstacles_within_reach: Vec<usize>,
    /// The obstacles' poses as rotation-matrix frames and their world seed points (fixed), for
    /// the growth solve.
    obstacle_frames: Vec<Frame>,
    obstacle_seeds: Vec<Point3<f64>>,
    /// The links' world poses at the current sample, made once from the kinematics' frames for the
    /// pair functions that take poses (`refresh_link_poses`).
    link_poses: Vec<Isometry3<f64>>,
    body_balls: Vec<(Point3<f64>, f64)>,
    obstacles_near_arm: Vec<usize>,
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
    position_weights: Vec<f64>,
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
fn position_weights(problem: &PlanningProblem) -> Vec<f64> {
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
struct SamplePair {
    states: [SampleState; 2],
    dynamics: DynamicsData<F64x2>,
    /// The kinematics of each lane, handed to `CostWorkspace::dynamics` by [`take_lane`].
    kinematics: [KinematicsData; 2],
    q: Vec<F64x2>,
    qd: Vec<F64x2>,
    qdd: Vec<F64x2>,
    jerk: Vec<F64x2>,
    torque_weights: Vec<F64x2>,
    /// The sample gradients of `F_d` (`dynamic_integrand`'s), jerk included.
    adjoint_q: Vec<F64x2>,
    adjoint_qd: Vec<F64x2>,
    adjoint_qdd: Vec<F64x2>,
    adjoint_jerk: Vec<F64x2>,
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
fn expand_all(problem: &PlanningProblem, free: &[f64], ws: &mut CostWorkspace) {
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
fn evaluate_state(problem: &PlanningProblem, full: &[f64], m: usize, state: &mut SampleState) {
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
fn torque_weights<T: Real>(problem: &PlanningProblem, scale: T, tau: &[T], weights: &mut [T]) {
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
fn dynamic_integrand(problem: &PlanningProblem, ws: &mut CostWorkspace, gradient: Option<f64>) -> f64 {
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
fn dynamic_integrands_side_by_side(problem: &PlanningProblem, ws: &mut CostWorkspace, first: usize, scales: Option<[f64; 2]>) -> [f64; 2] {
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
fn take_lane(problem: &PlanningProblem, ws: &mut CostWorkspace, lane: usize, gradient: bool) {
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
fn pair_scale(problem: &PlanningProblem, pair: &BodyPair) -> f64 {
    let a = &problem.model.links[pair.link].bodies[pair.body];
    let b = match pair.other {
        PairOther::Obstacle(j) => &problem.obstacles[j].body,
        PairOther::Body { link, body } => &problem.model.links[link].bodies[body],
    };
    a.half_diameter() + b.half_diameter()
}

/// The two bodies of a pair and their world poses at the current sample.
fn pair_bodies<'a>(problem: &'a PlanningProblem, link_poses: &[Isometry3<f64>], pair: &BodyPair) -> (&'a ConvexBody, Isometry3<f64>, &'a ConvexBody, Isometry3<f64>) {
    let a = &problem.model.links[pair.link].bodies[pair.body];
    let pose_a = link_poses[pair.link];
    match pair.other {
        PairOther::Obstacle(j) => (a, pose_a, &problem.obstacles[j].body, problem.obstacles[j].pose),
        PairOther::Body { link, body } => (a, pose_a, &problem.model.links[link].bodies[body], link_poses[link]),
    }
}

/// Fills `ws.link_poses` from the current sample's link frames.
fn refresh_link_poses(ws: &mut CostWorkspace) {
    let kinematics = &ws.dynamics.kinematics;
    ws.link_poses.clear();
    ws.link_poses.extend((0..kinematics.link_frames.len()).map(|i| kinematics.link_pose(i)));
}

/// Adds `factor d f / dq` of a function `f` of a pair's poses (gradients `grad_a`, `grad_b`) into
/// `g_q`: body A moves with the joints up to its link, body B (if a link body) with the joints up
/// to its own (a dependent body's: up to its parent, and its master through its own joint).
fn add_pair_gradient(problem: &PlanningProblem, kinematics: &KinematicsData, pair: &BodyPair, grad_a: &PoseGradient, grad_b: &PoseGradient, factor: f64, g_q: &mut [f64]) {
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
fn accumulate_sample_gradient(problem: &PlanningProblem, ws: &mut CostWorkspace, m: usize) {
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

fn pull_back(problem: &PlanningProblem, ws: &CostWorkspace, gradient: &mut [f64]) {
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

// ------------------------------------------------------------------------------------------
// Hard constraints: the augmented-Lagrangian function of the constrained mode.

/// Grid intervals, then golden-section steps, locating the instant of least clearance in a window.
pub const WINDOW_POINTS: usize = 12;
pub const WINDOW_STEPS: usize = 24;

/// The spline basis at instant `t`.
pub(crate) fn basis_at(problem: &PlanningProblem, t: f64) -> LocalBasis {
    let space = problem.space();
    let k = space.knot_intervals();
    local_basis(k, (t * space.beta()).clamp(0.0, k as f64))
}

/// Places the arm at the instant of `basis`: `ws.state.q`, its kinematics and `ws.link_poses`.
fn place_at(problem: &PlanningProblem, ws: &mut CostWorkspace, basis: &LocalBasis) {
    let space = problem.space();
    let f = space.full_len();
    for joint in 0..problem.dof() {
        ws.state.q[joint] = space.evaluate_basis(&ws.full[joint * f..(joint + 1) * f], basis)[0];
    }
    forward_kinematics(&problem.model, &mut ws.dynamics.kinematics, &ws.state.q);
    refresh_link_poses(ws);
}

/// The clearance of pair `p_index` at instant `t` (the constraint's `c`: distance, or minus the
/// penetration growth distance on overlap), or `f64::INFINITY` where GJK proves it at least
/// `at_least` (> 0; its run stopped there: the instant is not the least, so its value is not needed).
fn clearance_at(problem: &PlanningProblem, ws: &mut CostWorkspace, p_index: usize, t: f64, at_least: f64) -> f64 {
    let space = problem.space();
    let (f, basis) = (space.full_len(), basis_at(problem, t));
    for joint in 0..problem.dof() {
        ws.state.q[joint] = space.evaluate_basis(&ws.full[joint * f..(joint + 1) * f], &basis)[0];
    }
    forward_kinematics(&problem.model, &mut ws.dynamics.kinematics, &ws.state.q);
    // Only the pair's link poses.
    let pair = &problem.body_pairs()[p_index];
    let kinematics = &ws.dynamics.kinematics;
    let a = &problem.model.links[pair.link].bodies[pair.body];
    let pose_a = kinematics.link_pose(pair.link);
    let (b, pose_b) = match pair.other {
        PairOther::Obstacle(j) => (&problem.obstacles[j].body, problem.obstacles[j].pose),
        PairOther::Body { link, body } => (&problem.model.links[link].bodies[body], kinematics.link_pose(link)),
    };
    let stop_at = if at_least > 0.0 { at_least } else { f64::INFINITY };
    let d = distance_until(a, &pose_a, b, &pose_b, stop_at, false).distance.lower;
    if d >= stop_at {
        return f64::INFINITY;
    }
    if d > 0.0 { d } else { (growth_function(a, &pose_a, b, &pose_b) - 1.0) * (a.half_diameter() + b.half_diameter()) }
}

/// The instant of least clearance of the window's pair in the window. A new point's GJK stops
/// once it proves the point beaten: at the grid's best so far, and in the golden section just
/// above the point it is compared with (so every comparison, and the instant, is that of full
/// runs; the value of a beaten point is never used).
fn least_clearance_instant(problem: &PlanningProblem, ws: &mut CostWorkspace, w: &ConstraintInstant) -> f64 {
    let h = (w.end - w.start) / WINDOW_POINTS as f64;
    let mut best = (w.start, f64::INFINITY);
    for i in 0..=WINDOW_POINTS {
        let t = w.start + h * i as f64;
        let c = clearance_at(problem, ws, w.pair, t, best.1);
        if c < best.1 {
            best = (t, c);
        }
    }
    let (mut lo, mut hi) = ((best.0 - h).max(w.start), (best.0 + h).min(w.end));
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
    let mut c1 = clearance_at(problem, ws, w.pair, x1, f64::INFINITY);
    let mut c2 = clearance_at(problem, ws, w.pair, x2, c1.next_up());
    for _ in 0..WINDOW_STEPS {
        if c1 < c2 {
            hi = x2;
            (x2, c2) = (x1, c1);
            x1 = hi - ratio * (hi - lo);
            c1 = clearance_at(problem, ws, w.pair, x1, c2.next_up());
        } else {
            lo = x1;
            (x1, c1) = (x2, c2);
            x2 = lo + ratio * (hi - lo);
            c2 = clearance_at(problem, ws, w.pair, x2, c1.next_up());
        }
    }
    for (t, c) in [(x1, c1), (x2, c2)] {
        if c < best.1 {
            best = (t, c);
        }
    }
    best.0
}

/// How a clearance constraint uses the far-pair cache ([`FarPairCache`]): not at all (the
/// constraint instants, between the samples), recording its bound at sample `m`, or also
/// skipping the pair where the cache proves it beyond the margin.
#[derive(Clone, Copy, Debug)]
enum SampleCache {
    None,
    Record(usize),
    SkipAndRecord(usize),
}

/// A lower bound on the distance of two placed bodies: the distance of their bounding balls.
fn bounding_ball_distance(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> f64 {
    ((pose_b * b.ball_centre) - (pose_a * a.ball_centre)).norm() - a.ball_radius - b.ball_radius
}

/// The clearance of a pair for the margin constraint, from its full GJK run `gjk`: the Euclidean
/// distance when the bodies are apart, `(sigma* - 1)(d_A + d_B) <= 0` when they overlap (both
/// vanish at contact); with `gradient`, also its derivatives with respect to both poses.
fn pair_clearance(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>, gjk: &DistanceGradient, gradient: bool) -> (f64, Option<(PoseGradient, PoseGradient)>) {
    if gjk.distance.lower > 0.0 {
        return (gjk.distance.lower, gradient.then_some((gjk.grad_a, gjk.grad_b)));
    }
    let scale = a.half_diameter() + b.half_diameter();
    if gradient {
        let g = growth_function_with_gradient(a, pose_a, b, pose_b);
        ((g.sigma - 1.0) * scale, Some((g.grad_a * scale, g.grad_b * scale)))
    } else {
        ((growth_function(a, pose_a, b, pose_b) - 1.0) * scale, None)
    }
}

/// The constraint values of one sample (scaled, tightened by the tolerance: see `augmented`),
/// with `psi` summed, `J_o`'s part, and with `gradient` the derivatives added into
/// `ws.sample_gradient`. Torques and link poses come from `dynamic_integrand` of the same sample.
fn constraint_sample(problem: &PlanningProblem, hard: &HardConstraints, ws: &mut CostWorkspace, m: usize, terms: &AugmentedTerms, gradient: bool, values: Option<&mut [f64]>) -> (f64, f64) {
    let n = problem.dof();
    let per_sample = constraints_per_sample(problem);
    let lambda = &terms.multipliers[m * per_sample..(m + 1) * per_sample];
    let rho = terms.rho;
    let tol = hard.tolerance;
    let mut empty: [f64; 0] = [];
    let out: &mut [f64] = values.unwrap_or(&mut empty);
    let record = out.len() == per_sample;
    let mut psi = 0.0;
    let mut obstacle = 0.0;
    // Joint, velocity and torque limits: g = (x - limit) / scale + tol for both signs. The torque
    // limits' weights are gathered in `torque_weights` for one adjoint sweep of the dynamics.
    ws.torque_weights.iter_mut().for_each(|w| *w = 0.0);
    for i in 0..n {
        let joint = &problem.model.joints[i];
        let q = ws.state.q[i];
        let scale = joint.upper.abs().max(joint.lower.abs()).max(1.0);
        let scale = if scale.is_finite() { scale } else { 1.0 };
        for (slot, enabled, g, sign) in [
            (i, hard.joint_limits && joint.upper.is_finite(), (q - joint.upper) / scale + tol, 1.0),
            (n + i, hard.joint_limits && joint.lower.is_finite(), (joint.lower - q) / scale + tol, -1.0),
        ] {
            let g = if enabled { g } else { -1.0 };
            if record { out[slot] = g; }
            if enabled {
                let (p, d) = phr(g, lambda[slot], rho);
                psi += p;
                if gradient && d != 0.0 { ws.sample_gradient.q[i] += sign * d / scale; }
            }
        }
        let v = problem.limits.velocity[i];
        let qd = ws.state.qd[i];
        for (slot, sign) in [(2 * n + i, 1.0), (3 * n + i, -1.0)] {
            let enabled = hard.velocity_limits;
            let g = if enabled { sign * qd / v - 1.0 + tol } else { -1.0 };
            if record { out[slot] = g; }
            if enabled {
                let (p, d) = phr(g, lambda[slot], rho);
                psi += p;
                if gradient && d != 0.0 { ws.sample_gradient.qd[i] += sign * d / v; }
            }
        }
        let t = problem.limits.torque[i];
        let tau = ws.dynamics.tau[i];
        for (slot, sign) in [(4 * n + i, 1.0), (5 * n + i, -1.0)] {
            let enabled = hard.torque_limits;
            let g = if enabled { sign * tau / t - 1.0 + tol } else { -1.0 };
            if record { out[slot] = g; }
            if enabled {
                let (p, d) = phr(g, lambda[slot], rho);
                psi += p;
                if gradient && d != 0.0 {
                    ws.torque_weights[i] += sign * d / t;
                }
            }
        }
    }
    if gradient && ws.torque_weights.iter().any(|w| *w != 0.0) {
        // The adjoint sweep reads the link states of the sample's `rnea`, which ran in a lane.
        let a = &mut ws.adjoint;
        rnea(&problem.model, &mut ws.dynamics, &ws.state.q, &ws.state.qd, &ws.state.qdd);
        rnea_adjoint(&problem.model, &mut ws.dynamics, &ws.state.qd, &ws.torque_weights, &mut a.q, &mut a.qd, &mut a.qdd);
        for j in 0..n {
            ws.sample_gradient.q[j] += a.q[j];
            ws.sample_gradient.qd[j] += a.qd[j];
            ws.sample_gradient.qdd[j] += a.qdd[j];
        }
    }
    // Clearance: g = (c_min - c) / (d_A + d_B) + tol, c the pair's clearance (`pair_clearance`).
    // Where the values are recorded, every pair is computed (their bounds kept for later).
    refresh_link_poses(ws);
    let cache = if record { SampleCache::Record(m) } else { SampleCache::SkipAndRecord(m) };
    for p_index in 0..problem.body_pairs().len() {
        let slot = 6 * n + p_index;
        let (g, p, o) = clearance_constraint(problem, hard, ws, p_index, lambda[slot], rho, gradient, cache);
        if record { out[slot] = g; }
        psi += p;
        obstacle += o;
    }
    (psi, obstacle)
}

/// The clearance constraint `g = (c_min - c) / (d_A + d_B) + tol` of pair `p_index` at the link
/// poses in `ws.link_poses` (`c_min` = `HardConstraints::solved_margin`): `(g, psi, its J_o part)`,
/// with `gradient` adding `dpsi/dq` into `ws.sample_gradient.q`. Without a multiplier, a lower
/// bound of the distance of at least the required one (the balls', else GJK's, stopped as soon as
/// it proves one) means psi = 0 exactly, and `g` is at most this (negative) value; a GJK run that
/// does not prove it is the full one.
fn clearance_constraint(problem: &PlanningProblem, hard: &HardConstraints, ws: &mut CostWorkspace, p_index: usize, lambda: f64, rho: f64, gradient: bool, sample: SampleCache) -> (f64, f64, f64) {
    let pair = &problem.body_pairs()[p_index];
    let scale = pair_scale(problem, pair);
    let required = hard.solved_margin(problem.is_self_pair(pair)) + hard.tolerance * scale;
    let inactive = lambda == 0.0;
    if let (SampleCache::SkipAndRecord(m), true) = (sample, inactive) {
        if ws.far_pairs.proves_beyond(m, p_index, &ws.state.q, required) {
            // psi = 0 and no gradient, as below; g is below -SKIP_SLACK / scale (not recorded).
            return (-SKIP_SLACK / scale, 0.0, 0.0);
        }
    }
    let (a, pose_a, b, pose_b) = pair_bodies(problem, &ws.link_poses, pair);
    let record = |ws: &mut CostWorkspace, lower: f64| {
        if let SampleCache::Record(m) | SampleCache::SkipAndRecord(m) = sample {
            ws.far_pairs.record(m, p_index, &ws.state.q, lower);
        }
    };
    if inactive {
        let balls = bounding_ball_distance(a, &pose_a, b, &pose_b);
        if balls >= required {
            record(ws, balls);
            return ((required - balls) / scale, 0.0, 0.0);
        }
    }
    ws.pair_evaluations += 1;
    let gjk = distance_until(a, &pose_a, b, &pose_b, if inactive { required } else { f64::INFINITY }, gradient);
    record(ws, gjk.distance.lower);
    if inactive && gjk.distance.lower >= required {
        return ((required - gjk.distance.lower) / scale, 0.0, 0.0);
    }
    let (clearance, pose_gradients) = pair_clearance(a, &pose_a, b, &pose_b, &gjk, gradient);
    let obstacle = if clearance < 0.0 { clearance * clearance } else { 0.0 };
    let g = (required - clearance) / scale;
    let (p, d) = phr(g, lambda, rho);
    if let (Some((grad_a, grad_b)), true) = (pose_gradients, d != 0.0) {
        add_pair_gradient(problem, &ws.dynamics.kinematics, pair, &grad_a, &grad_b, -d / scale, &mut ws.sample_gradient.q);
    }
    (g, p, obstacle)
}

/// The clearance constraints of the constraint instants (after the samples' blocks in
/// `values`): psi summed, with `gradient` added into `ws.full_gradient`.
fn instant_constraints(problem: &PlanningProblem, hard: &HardConstraints, ws: &mut CostWorkspace, terms: &AugmentedTerms, gradient: bool, mut values: Option<&mut [f64]>) -> f64 {
    let f = problem.space().full_len();
    let offset = constraints_per_sample(problem) * (problem.samples() + 1);
    let mut psi = 0.0;
    for (j, w) in terms.instants.iter().enumerate() {
        let t = least_clearance_instant(problem, ws, w);
        let basis = basis_at(problem, t);
        place_at(problem, ws, &basis);
        ws.sample_gradient.q.iter_mut().for_each(|g| *g = 0.0);
        let (g, p, _) = clearance_constraint(problem, hard, ws, w.pair, terms.multipliers[offset + j], terms.rho, gradient, SampleCache::None);
        if let Some(v) = values.as_deref_mut() {
            v[offset + j] = g;
        }
        psi += p;
        if gradient {
            let g = &ws.sample_gradient;
            for joint in 0..problem.dof() {
                let row = &mut ws.full_gradient[joint * f + basis.first..joint * f + basis.first + SUPPORT];
                for (r, b) in row.iter_mut().zip(&basis.derivatives[0]) {
                    *r += g.q[joint] * b;
                }
            }
        }
    }
    psi
}

/// The augmented-Lagrangian function of the constrained mode at `free`:
/// `total = J_d + sum psi`, `dynamic = J_d`, `obstacle = J_o` (all body pairs, the paper's
/// `sum D^P^2`, reported, not weighted). With `gradient`, its exact gradient; with `values`
/// (length `constraints_per_sample * (l + 1)`), every constraint value (a pair that the ball
/// bound shows clear gets that bound, not its exact value), the instants' after the samples'.
pub fn evaluate_augmented(problem: &PlanningProblem, free: &[f64], terms: &AugmentedTerms, ws: &mut CostWorkspace, mut gradient: Option<&mut [f64]>, mut values: Option<&mut [f64]>) -> CostValue {
    let hard = problem.constraints.clone().unwrap_or_default();
    let per_sample = constraints_per_sample(problem);
    expand_all(problem, free, ws);
    let with_gradient = gradient.is_some();
    if with_gradient {
        ws.full_gradient.iter_mut().for_each(|g| *g = 0.0);
    }
    let (mut dynamic, mut psi, mut obstacle) = (0.0, 0.0, 0.0);
    let last = problem.samples();
    for first in (0..=last).step_by(2) {
        let weights = [problem.trapezoid_weight(first), problem.trapezoid_weight(last.min(first + 1))];
        let integrands = dynamic_integrands_side_by_side(problem, ws, first, with_gradient.then_some(weights));
        for (lane, m) in (first..=last.min(first + 1)).enumerate() {
            take_lane(problem, ws, lane, with_gradient);
            ws.state.clone_from(&ws.pair.states[lane]);
            dynamic += weights[lane] * integrands[lane];
            let block = values.as_deref_mut().map(|v| &mut v[m * per_sample..(m + 1) * per_sample]);
            let (p, o) = constraint_sample(problem, &hard, ws, m, terms, with_gradient, block);
            psi += p;
            obstacle += o;
            if with_gradient {
                accumulate_sample_gradient(problem, ws, m);
            }
        }
    }
    psi += instant_constraints(problem, &hard, ws, terms, with_gradient, values.as_deref_mut());
    if !terms.limit_instants.is_empty() {
        let mut path = LimitPath { problem, full: &ws.full, dynamics: &mut ws.dynamics };
        psi += limit_instant_terms(&mut path, &hard, terms, with_gradient.then_some(&mut ws.full_gradient[..]), values);
    }
    if let Some(g) = gradient.as_deref_mut() {
        pull_back(problem, ws, g);
    }
    CostValue { total: dynamic + psi, dynamic, obstacle }
}

// ------------------------------------------------------------------------------------------
// Hard constraints linearised: values with gradient rows (the sequential quadratic programme,
// `optimize::sqp`).

/// One constraint linearised at a path: its value `g` (scaled and tightened as in
/// [`evaluate_augmented`]), its index in the layout of [`evaluate_augmented`]'s `values` (the
/// samples' blocks, then the instants), and its gradient row with respect to the free coefficients.
#[derive(Clone, Debug)]
pub struct ConstraintRow {
    pub index: usize,
    pub value: f64,
    pub gradient: Vec<f64>,
}

/// `J_d` of eq. (2) at a path with its exact gradient, the Gauss-Newton approximation of its
/// Hessian, and the near-active constraints with their gradient rows.
#[derive(Clone, Debug)]
pub struct Linearization {
    /// `total = dynamic = J_d`; `obstacle` the paper's `J_o` over the rows' overlapping pairs.
    pub cost: CostValue,
    pub gradient: Vec<f64>,
    /// `2 sum_r grad r grad r^T` over the residuals `r` of `J_d = sum_r r^2`:
    /// `sqrt(h_m) tau_i / tau^c_i`, `sqrt(h_m) omega_i / omega^c_i`, `sqrt(h_m) zeta_i / zeta^c_i`.
    pub gauss_newton: nalgebra::DMatrix<f64>,
    /// Every constraint with `g > -near` (limits) or a clearance within `near_clearance` of the
    /// margin, and every constraint instant; a constraint left out has `g <= -near < 0`, or (at a
    /// sample) cannot be made active by a step within `trust`.
    pub rows: Vec<ConstraintRow>,
    /// The largest trust-region half-width (`|d|_inf`) the rows hold every needed row for
    /// ([`linearize_within`]; infinite: every near-active row).
    pub trust: f64,
}

impl Linearization {
    /// `sum_i max(0, g_i)` over all constraints (the rows hold every positive one).
    pub fn violation(&self) -> f64 {
        self.rows.iter().map(|r| r.value.max(0.0)).sum()
    }
    /// `max_i g_i`, at most 0 without a violated row.
    pub fn max_value(&self) -> f64 {
        self.rows.iter().map(|r| r.value).fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Which constraints [`linearize`] returns as rows.
#[derive(Clone, Copy, Debug)]
pub struct NearActive {
    /// Joint, velocity and torque limits with `g > -limits` (scaled units).
    pub limits: f64,
    /// Clearance constraints of pairs closer than the margin plus this (m).
    pub clearance: f64,
}

/// The free-coefficient row of the full coefficient row `full_row`, whose non-zeros lie in the
/// blocks of the joints `joints` (its pull-back through the boundary elimination), into `out`,
/// and those blocks of `full_row` cleared. The other joints' entries are zero, as their pull-back
/// of a zero block is (`+0`: a sum with `+0` is never `-0`).
fn pull_back_row(problem: &PlanningProblem, full_row: &mut [f64], joints: std::ops::Range<usize>, out: &mut [f64]) {
    let space = problem.space();
    let (m, f) = (space.free_len(), space.full_len());
    out.iter_mut().for_each(|v| *v = 0.0);
    for joint in joints {
        let block = &mut full_row[joint * f..(joint + 1) * f];
        space.pull_back_joint(block, &mut out[joint * m..(joint + 1) * m]);
        block.iter_mut().for_each(|v| *v = 0.0);
    }
}

/// [`pull_back_row`] into a new row.
pub(crate) fn free_row(problem: &PlanningProblem, full_row: &mut [f64], joints: std::ops::Range<usize>) -> Vec<f64> {
    let mut out = vec![0.0; problem.dof() * problem.space().free_len()];
    pull_back_row(problem, full_row, joints, &mut out);
    out
}

/// The Gauss-Newton matrix `2 sum_r r r^T` built one residual row at a time, with the bits of
/// `DMatrix::ger(2, r, r, 1)` per row in the same order, in a fraction of its work: only the upper
/// triangle and only the columns of non-zero entries of `r` are updated. Each entry `(i, j)`,
/// `i <= j`, gets the very operation of `ger`, `h_ij += (2 r_j) r_i`; a skipped product is `+-0`
/// and leaves the entry as the addition would (the entries start at `+0`, and a sum is never
/// `-0`: `+0 + -0 = +0`, `x + -x = +0`); and the lower
/// triangle of `ger`, `h_ji += (2 r_i) r_j`, is the same rounding of `2 r_i r_j` (doubling is exact),
/// so [`GaussNewton::finish`] copies it.
struct GaussNewton {
    matrix: nalgebra::DMatrix<f64>,
}

impl GaussNewton {
    fn new(variables: usize) -> Self {
        GaussNewton { matrix: nalgebra::DMatrix::zeros(variables, variables) }
    }

    /// Adds `2 r r^T` (upper triangle). Between the first and the last non-zero entry of `r`,
    /// a column is updated over the whole span (its zero products change nothing, as above), so
    /// that the loop runs over contiguous memory.
    fn add(&mut self, r: &[f64]) {
        let len = r.len();
        let Some(first) = r.iter().position(|v| *v != 0.0) else { return };
        let h = self.matrix.as_mut_slice();
        for j in first..len {
            if r[j] == 0.0 {
                continue;
            }
            let two_rj = 2.0 * r[j];
            for (entry, ri) in h[j * len + first..=j * len + j].iter_mut().zip(&r[first..=j]) {
                *entry += two_rj * ri;
            }
        }
    }

    /// The symmetric matrix.
    fn finish(mut self) -> nalgebra::DMatrix<f64> {
        let len = self.matrix.nrows();
        let h = self.matrix.as_mut_slice();
        for j in 0..len {
            for i in 0..j {
                h[i * len + j] = h[j * len + i];
            }
        }
        self.matrix
    }
}

/// The clearance constraint of pair `p_index` at the link poses in `ws.link_poses` as a row
/// (value `g = (c_min - c)/(d_A + d_B) + tol` as in `clearance_constraint`, and `dg/dq` in `g_q`),
/// or `None` when the far-pair cache, the balls, the cache's separating direction or GJK prove
/// the pair at least `near` beyond the margin (GJK stops there). At a sample (`Some(m)`,
/// positions `ws.state.q`), the cache is asked first and given the bounds and directions found.
/// A row's GJK run never reaches its stop, so it is the full run whatever `near` is.
fn clearance_row(problem: &PlanningProblem, hard: &HardConstraints, ws: &mut CostWorkspace, p_index: usize, near: f64, sample: Option<usize>, g_q: &mut [f64]) -> Option<(f64, f64)> {
    let pair = &problem.body_pairs()[p_index];
    let scale = pair_scale(problem, pair);
    let required = hard.solved_margin(problem.is_self_pair(pair)) + hard.tolerance * scale;
    let far = required + near;
    if let Some(m) = sample {
        if ws.far_pairs.proves_beyond(m, p_index, &ws.state.q, far) {
            return None;
        }
    }
    let (a, pose_a, b, pose_b) = pair_bodies(problem, &ws.link_poses, pair);
    let record = |ws: &mut CostWorkspace, lower: f64| {
        if let Some(m) = sample {
            ws.far_pairs.record(m, p_index, &ws.state.q, lower);
        }
    };
    let balls = bounding_ball_distance(a, &pose_a, b, &pose_b);
    if balls >= far {
        record(ws, balls);
        return None;
    }
    if let Some(n) = sample.and_then(|m| ws.far_pairs.direction(m, p_index)) {
        // The bodies' projections onto the last separating direction: a certified lower bound,
        // beyond `far` by the slack of the far-pair cache (GJK, run, would prove `far`).
        let separation = separation_along(a, &pose_a, b, &pose_b, &n);
        if separation > far + SKIP_SLACK {
            record(ws, separation);
            return None;
        }
    }
    ws.pair_evaluations += 1;
    let gjk = distance_until(a, &pose_a, b, &pose_b, far, true);
    record(ws, gjk.distance.lower);
    if let (Some(m), true) = (sample, gjk.distance.lower > 0.0) {
        ws.far_pairs.keep_direction(m, p_index, gjk.grad_b.linear);
    }
    if gjk.distance.lower >= far {
        return None;
    }
    Some(clearance_row_value(problem, ws, pair, (a, &pose_a, b, &pose_b), &gjk, required, scale, g_q))
}

/// The clearance row of `pair` from its GJK run `gjk` (`g = (required - c)/scale`, `dg/dq` in
/// `g_q`) and its penalty term `c^2` on overlap.
#[allow(clippy::too_many_arguments)]
fn clearance_row_value(problem: &PlanningProblem, ws: &CostWorkspace, pair: &BodyPair, (a, pose_a, b, pose_b): (&ConvexBody, &Isometry3<f64>, &ConvexBody, &Isometry3<f64>), gjk: &DistanceGradient, required: f64, scale: f64, g_q: &mut [f64]) -> (f64, f64) {
    let (clearance, pose_gradients) = pair_clearance(a, pose_a, b, pose_b, gjk, true);
    g_q.iter_mut().for_each(|v| *v = 0.0);
    if let Some((grad_a, grad_b)) = pose_gradients {
        add_pair_gradient(problem, &ws.dynamics.kinematics, pair, &grad_a, &grad_b, -1.0 / scale, g_q);
    }
    let obstacle = if clearance < 0.0 { clearance * clearance } else { 0.0 };
    ((required - clearance) / scale, obstacle)
}

/// How far beyond the margin (m) a pair at a sample must be for no step in a trust box of
/// half-width `trust` to make its clearance row matter: the QP leaves out a row with
/// `g + trust |grad g|_1 <= 0` (no step in the box can make it active). With
/// `g = (c_min - c)/(d_A + d_B)` and `|grad g|_1 <= w_m G / (d_A + d_B)` ([`position_weights`],
/// [`FarPairCache::gradient_bound`]), a clearance `c >= c_min + trust w_m G` is such a row; a
/// bound that proves `c` above this plus [`SKIP_SLACK`] proves it of GJK's value too (as the
/// far-pair cache's skips). The relative widening covers the rounding of the QP's test.
/// Infinite (no pruning) for an infinite `trust` or without a gradient bound.
fn trust_reach(trust: f64, position_weight: f64, gradient_bound: Option<f64>) -> f64 {
    match gradient_bound {
        Some(bound) if trust.is_finite() => trust * position_weight * bound * (1.0 + 1e-9) + SKIP_SLACK,
        _ => f64::INFINITY,
    }
}

/// Whether a limit row `(value, gradient)` can matter in a QP whose trust box is at most `trust`
/// wide: not when `value + trust |gradient|_1 <= 0` (widened as in [`trust_reach`]).
fn reachable(value: f64, gradient: &[f64], trust: f64) -> bool {
    !trust.is_finite() || value + trust * gradient.iter().map(|g| g.abs()).sum::<f64>() * (1.0 + 1e-9) > 0.0
}

/// The rows `+-x / limit - 1 + tolerance <= 0` (indices `slots`: the upper, then the lower bound)
/// of a quantity `x` with gradient row `row`, those with `g > -near` that a step within `trust`
/// can make active ([`reachable`]).
#[allow(clippy::too_many_arguments)]
fn push_limit_rows(rows: &mut Vec<ConstraintRow>, x: f64, row: &[f64], limit: f64, slots: [usize; 2], tolerance: f64, near: f64, trust: f64) {
    for (index, sign) in slots.into_iter().zip([1.0, -1.0]) {
        let g = sign * x / limit - 1.0 + tolerance;
        if g > -near {
            let gradient: Vec<f64> = row.iter().map(|v| sign * v / limit).collect();
            if reachable(g, &gradient, trust) {
                rows.push(ConstraintRow { index, value: g, gradient });
            }
        }
    }
}

/// The joints whose blocks a clearance row of `pair` can fill: those that move either body.
/// (A dependent body moves with its master joint, anywhere in the chain: then every joint.)
fn pair_joints(problem: &PlanningProblem, pair: &BodyPair) -> std::ops::Range<usize> {
    if !problem.model.dependents.is_empty() {
        return 0..problem.dof();
    }
    match pair.other {
        PairOther::Obstacle(_) => 0..pair.link + 1,
        PairOther::Body { link, .. } => 0..pair.link.max(link) + 1,
    }
}

/// `J_d` (eq. (2)) at `free` with its exact gradient and Gauss-Newton Hessian, and the
/// near-active hard constraints (`near`) at the samples plus every constraint instant of
/// `instants` (each at its window's instant of least clearance, located anew), with their
/// gradient rows (`optimize::sqp`). The rows' values are those of [`evaluate_augmented`]'s
/// `values` (same scaling, tightening and indices). Two samples at a time, one per SIMD lane (the
/// bits of one at a time); the torque rows and residuals take one adjoint sweep of the dynamics
/// per torque (`dtau_i / d(q, qd, qdd)`) for both. Every near-active row, however far a step
/// would have to go to make it active: [`linearize_within`] without a trust region.
pub fn linearize(problem: &PlanningProblem, free: &[f64], instants: &[ConstraintInstant], near: NearActive, ws: &mut CostWorkspace) -> Linearization {
    linearize_within(problem, free, instants, near, f64::INFINITY, ws)
}

/// [`linearize`] for QPs whose trust box is at most `trust` wide (`|d|_inf <= trust`): a sample's
/// row that no step in such a box can make active (`g + trust |grad g|_1 <= 0`, which the QP
/// leaves out) is left out here too, a clearance row before its distance is computed where the
/// far-pair cache or the bounding balls prove its pair beyond [`trust_reach`] (else GJK stops
/// there). The rows that remain, the cost, the gradient and the Gauss-Newton matrix have the bits
/// of [`linearize`]'s; the constraint instants are all rows.
pub fn linearize_within(problem: &PlanningProblem, free: &[f64], instants: &[ConstraintInstant], near: NearActive, trust: f64, ws: &mut CostWorkspace) -> Linearization {
    let hard = problem.constraints.clone().unwrap_or_default();
    let n = problem.dof();
    let per_sample = constraints_per_sample(problem);
    let variables = free.len();
    expand_all(problem, free, ws);
    ws.full_gradient.iter_mut().for_each(|g| *g = 0.0);
    let mut full_row = vec![0.0; ws.full.len()];
    let mut gauss_newton = GaussNewton::new(variables);
    let mut rows = Vec::new();
    let mut g_q = vec![0.0; n];
    let (mut dynamic, mut obstacle) = (0.0, 0.0);
    let lanes = || vec![F64x2::splat(0.0); n];
    let mut unit = lanes();
    // Per torque i, dtau_i/d(q, qd, qdd) of two samples side by side.
    let (mut tau_q, mut tau_qd, mut tau_qdd) = (vec![lanes(); n], vec![lanes(); n], vec![lanes(); n]);
    let (mut tau_row, mut qd_row, mut residual) = (vec![0.0; variables], vec![0.0; variables], vec![0.0; variables]);
    // Two samples at a time, one per SIMD lane, with the bits of one at a time (as `evaluate_augmented`).
    let last = problem.samples();
    for first in (0..=last).step_by(2) {
        let weights = [problem.trapezoid_weight(first), problem.trapezoid_weight(last.min(first + 1))];
        let integrands = dynamic_integrands_side_by_side(problem, ws, first, Some(weights));
        // dtau_i/d(q, qd, qdd) by one adjoint sweep per torque, for both samples.
        for i in 0..n {
            unit.iter_mut().for_each(|u| *u = F64x2::splat(0.0));
            unit[i] = F64x2::splat(1.0);
            let pair = &mut ws.pair;
            rnea_adjoint(&problem.model, &mut pair.dynamics, &pair.qd, &unit, &mut tau_q[i], &mut tau_qd[i], &mut tau_qdd[i]);
        }
        for (lane, m) in (first..=last.min(first + 1)).enumerate() {
            take_lane(problem, ws, lane, true);
            ws.state.clone_from(&ws.pair.states[lane]);
            let weight = weights[lane];
            dynamic += weight * integrands[lane];
            accumulate_sample_gradient(problem, ws, m);
            let basis = problem.sample_basis(m);
            let root = weight.sqrt();
            let block = m * per_sample;
            // Torque residuals and limits.
            for i in 0..n {
                for j in 0..n {
                    add_state_row(problem.space(), basis, j, [tau_q[i][j].extract(lane), tau_qd[i][j].extract(lane), tau_qdd[i][j].extract(lane), 0.0], &mut full_row);
                }
                pull_back_row(problem, &mut full_row, 0..n, &mut tau_row);
                let limit = problem.limits.torque[i];
                residual.iter_mut().zip(&tau_row).for_each(|(r, v)| *r = v * root / limit);
                gauss_newton.add(&residual);
                if hard.torque_limits {
                    push_limit_rows(&mut rows, ws.dynamics.tau[i], &tau_row, limit, [block + 4 * n + i, block + 5 * n + i], hard.tolerance, near.limits, trust);
                }
            }
            // Velocity and jerk residuals (linear in the coefficients), joint and velocity limits.
            for i in 0..n {
                let (v_limit, j_limit) = (problem.limits.velocity[i], problem.limits.jerk[i]);
                add_state_row(problem.space(), basis, i, [0.0, 1.0, 0.0, 0.0], &mut full_row);
                pull_back_row(problem, &mut full_row, i..i + 1, &mut qd_row);
                add_state_row(problem.space(), basis, i, [0.0, 0.0, 0.0, root / j_limit], &mut full_row);
                residual.iter_mut().zip(&qd_row).for_each(|(r, v)| *r = v * root / v_limit);
                gauss_newton.add(&residual);
                pull_back_row(problem, &mut full_row, i..i + 1, &mut residual);
                gauss_newton.add(&residual);
                if hard.velocity_limits {
                    push_limit_rows(&mut rows, ws.state.qd[i], &qd_row, v_limit, [block + 2 * n + i, block + 3 * n + i], hard.tolerance, near.limits, trust);
                }
                let joint = &problem.model.joints[i];
                if hard.joint_limits {
                    let scale = joint.upper.abs().max(joint.lower.abs()).max(1.0);
                    let scale = if scale.is_finite() { scale } else { 1.0 };
                    let q = ws.state.q[i];
                    for (slot, finite, g, sign) in [(i, joint.upper.is_finite(), (q - joint.upper) / scale + hard.tolerance, 1.0), (n + i, joint.lower.is_finite(), (joint.lower - q) / scale + hard.tolerance, -1.0)] {
                        if finite && g > -near.limits {
                            add_state_row(problem.space(), basis, i, [sign / scale, 0.0, 0.0, 0.0], &mut full_row);
                            let gradient = free_row(problem, &mut full_row, i..i + 1);
                            if reachable(g, &gradient, trust) {
                                rows.push(ConstraintRow { index: block + slot, value: g, gradient });
                            }
                        }
                    }
                }
            }
            // Clearance: the pairs within `near.clearance` of the margin and within a step's reach.
            refresh_link_poses(ws);
            let position_weight = ws.position_weights[m];
            for (p_index, pair) in problem.body_pairs().iter().enumerate() {
                let near_pair = near.clearance.min(trust_reach(trust, position_weight, ws.far_pairs.gradient_bound(p_index)));
                if let Some((g, o)) = clearance_row(problem, &hard, ws, p_index, near_pair, Some(m), &mut g_q) {
                    obstacle += o;
                    for j in 0..n {
                        add_state_row(problem.space(), basis, j, [g_q[j], 0.0, 0.0, 0.0], &mut full_row);
                    }
                    rows.push(ConstraintRow { index: block + 6 * n + p_index, value: g, gradient: free_row(problem, &mut full_row, pair_joints(problem, pair)) });
                }
            }
        }
    }
    // The constraint instants, each a row (however far).
    let offset = per_sample * (problem.samples() + 1);
    for (j, w) in instants.iter().enumerate() {
        let t = least_clearance_instant(problem, ws, w);
        let basis = basis_at(problem, t);
        place_at(problem, ws, &basis);
        if let Some((g, _)) = clearance_row(problem, &hard, ws, w.pair, f64::INFINITY, None, &mut g_q) {
            for joint in 0..n {
                add_state_row(problem.space(), &basis, joint, [g_q[joint], 0.0, 0.0, 0.0], &mut full_row);
            }
            rows.push(ConstraintRow { index: offset + j, value: g, gradient: free_row(problem, &mut full_row, pair_joints(problem, &problem.body_pairs()[w.pair])) });
        }
    }
    let mut gradient = vec![0.0; variables];
    pull_back(problem, ws, &mut gradient);
    Linearization { cost: CostValue { total: dynamic, dynamic, obstacle }, gradient, gauss_newton: gauss_newton.finish(), rows, trust }
}

/// The sampled trajectory of a path: for each sample `t`, `q`, `qd`, `qdd`, jerk and torques.
#[derive(Clone, Debug, Default)]
pub struct SampledTrajectory {
    pub time: Vec<f64>,
    pub position: Vec<Vec<f64>>,
    pub velocity: Vec<Vec<f64>>,
    pub acceleration: Vec<Vec<f64>>,
    pub jerk: Vec<Vec<f64>>,
    pub torque: Vec<Vec<f64>>,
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

    // ----------------------------------------------------------------------------------
    // The linearisation as it was before the Gauss-Newton matrix was built by triangle and
    // sparsity and before rows were decided from bounds: a dense `ger` per residual, every pair
    // within `near.clearance` of the margin by a full GJK run. `linearize_within` must give its
    // bits (the same rows, or fewer where no step in the trust box can make one active).

    /// The free-coefficient row of a full coefficient row (its pull-back through the boundary
    /// elimination), and `full_row` cleared.
    fn reference_free_row(problem: &PlanningProblem, full_row: &mut [f64]) -> Vec<f64> {
        let space = problem.space();
        let (m, f) = (space.free_len(), space.full_len());
        let mut out = vec![0.0; problem.dof() * m];
        for joint in 0..problem.dof() {
            space.pull_back_joint(&full_row[joint * f..(joint + 1) * f], &mut out[joint * m..(joint + 1) * m]);
        }
        full_row.iter_mut().for_each(|v| *v = 0.0);
        out
    }

    /// The clearance constraint of pair `p_index` at the link poses in `ws.link_poses` as a row
    /// (value `g = (c_min - c)/(d_A + d_B) + tol` as in `clearance_constraint`, and `dg/dq` in `g_q`),
    /// or `None` when the balls or GJK prove the pair at least `near` beyond the margin.
    fn reference_clearance_row(problem: &PlanningProblem, hard: &HardConstraints, ws: &mut CostWorkspace, p_index: usize, near: f64, g_q: &mut [f64]) -> Option<(f64, f64)> {
        let pair = &problem.body_pairs()[p_index];
        let (a, pose_a, b, pose_b) = pair_bodies(problem, &ws.link_poses, pair);
        let scale = a.half_diameter() + b.half_diameter();
        let required = hard.solved_margin(problem.is_self_pair(pair)) + hard.tolerance * scale;
        let far = required + near;
        if bounding_ball_distance(a, &pose_a, b, &pose_b) >= far {
            return None;
        }
        ws.pair_evaluations += 1;
        let gjk = distance_until(a, &pose_a, b, &pose_b, far, true);
        if gjk.distance.lower >= far {
            return None;
        }
        Some(clearance_row_value(problem, ws, pair, (a, &pose_a, b, &pose_b), &gjk, required, scale, g_q))
    }

    /// `J_d` (eq. (2)) at `free` with its exact gradient and Gauss-Newton Hessian, and the
    /// near-active hard constraints (`near`) at the samples plus every constraint instant of
    /// `instants` (each at its window's instant of least clearance, located anew), with their
    /// gradient rows (`optimize::sqp`). The rows' values are those of [`evaluate_augmented`]'s
    /// `values` (same scaling, tightening and indices). One sample at a time; a torque row and the
    /// torque residuals take one adjoint sweep of the dynamics each (`dtau_i / d(q, qd, qdd)`).
    fn linearize_reference(problem: &PlanningProblem, free: &[f64], instants: &[ConstraintInstant], near: NearActive, ws: &mut CostWorkspace) -> Linearization {
        let hard = problem.constraints.clone().unwrap_or_default();
        let n = problem.dof();
        let per_sample = constraints_per_sample(problem);
        let variables = free.len();
        expand_all(problem, free, ws);
        ws.full_gradient.iter_mut().for_each(|g| *g = 0.0);
        let mut full_row = vec![0.0; ws.full.len()];
        let mut gauss_newton = nalgebra::DMatrix::<f64>::zeros(variables, variables);
        let mut rows = Vec::new();
        let mut g_q = vec![0.0; n];
        let (mut dynamic, mut obstacle) = (0.0, 0.0);
        let mut unit = vec![0.0; n];
        let (mut dq, mut dqd, mut dqdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for m in 0..=problem.samples() {
            evaluate_state(problem, &ws.full, m, &mut ws.state);
            for v in [&mut ws.sample_gradient.q, &mut ws.sample_gradient.qd, &mut ws.sample_gradient.qdd, &mut ws.sample_gradient.jerk] {
                v.iter_mut().for_each(|x| *x = 0.0);
            }
            let weight = problem.trapezoid_weight(m);
            dynamic += weight * dynamic_integrand(problem, ws, Some(weight));
            accumulate_sample_gradient(problem, ws, m);
            let basis = problem.sample_basis(m).clone();
            let root = weight.sqrt();
            let block = m * per_sample;
            // Torque residuals and limits: dtau_i/d(q, qd, qdd) by one adjoint sweep each.
            for i in 0..n {
                unit.iter_mut().for_each(|u| *u = 0.0);
                unit[i] = 1.0;
                rnea_adjoint(&problem.model, &mut ws.dynamics, &ws.state.qd, &unit, &mut dq, &mut dqd, &mut dqdd);
                for j in 0..n {
                    add_state_row(problem.space(), &basis, j, [dq[j], dqd[j], dqdd[j], 0.0], &mut full_row);
                }
                let tau_row = reference_free_row(problem, &mut full_row);
                let limit = problem.limits.torque[i];
                let r_row = nalgebra::DVector::from_iterator(variables, tau_row.iter().map(|v| v * root / limit));
                gauss_newton.ger(2.0, &r_row, &r_row, 1.0);
                if hard.torque_limits {
                    let tau = ws.dynamics.tau[i];
                    for (slot, sign) in [(4 * n + i, 1.0), (5 * n + i, -1.0)] {
                        let g = sign * tau / limit - 1.0 + hard.tolerance;
                        if g > -near.limits {
                            rows.push(ConstraintRow { index: block + slot, value: g, gradient: tau_row.iter().map(|v| sign * v / limit).collect() });
                        }
                    }
                }
            }
            // Velocity and jerk residuals (linear in the coefficients), joint and velocity limits.
            for i in 0..n {
                let (v_limit, j_limit) = (problem.limits.velocity[i], problem.limits.jerk[i]);
                add_state_row(problem.space(), &basis, i, [0.0, 1.0, 0.0, 0.0], &mut full_row);
                let qd_row = reference_free_row(problem, &mut full_row);
                add_state_row(problem.space(), &basis, i, [0.0, 0.0, 0.0, root / j_limit], &mut full_row);
                let jerk_row = nalgebra::DVector::from_vec(reference_free_row(problem, &mut full_row));
                let r_row = nalgebra::DVector::from_iterator(variables, qd_row.iter().map(|v| v * root / v_limit));
                gauss_newton.ger(2.0, &r_row, &r_row, 1.0);
                gauss_newton.ger(2.0, &jerk_row, &jerk_row, 1.0);
                if hard.velocity_limits {
                    let qd = ws.state.qd[i];
                    for (slot, sign) in [(2 * n + i, 1.0), (3 * n + i, -1.0)] {
                        let g = sign * qd / v_limit - 1.0 + hard.tolerance;
                        if g > -near.limits {
                            rows.push(ConstraintRow { index: block + slot, value: g, gradient: qd_row.iter().map(|v| sign * v / v_limit).collect() });
                        }
                    }
                }
                let joint = &problem.model.joints[i];
                if hard.joint_limits {
                    let scale = joint.upper.abs().max(joint.lower.abs()).max(1.0);
                    let scale = if scale.is_finite() { scale } else { 1.0 };
                    let q = ws.state.q[i];
                    for (slot, finite, g, sign) in [(i, joint.upper.is_finite(), (q - joint.upper) / scale + hard.tolerance, 1.0), (n + i, joint.lower.is_finite(), (joint.lower - q) / scale + hard.tolerance, -1.0)] {
                        if finite && g > -near.limits {
                            add_state_row(problem.space(), &basis, i, [sign / scale, 0.0, 0.0, 0.0], &mut full_row);
                            rows.push(ConstraintRow { index: block + slot, value: g, gradient: reference_free_row(problem, &mut full_row) });
                        }
                    }
                }
            }
            // Clearance: the pairs within `near.clearance` of the margin.
            refresh_link_poses(ws);
            for p_index in 0..problem.body_pairs().len() {
                if let Some((g, o)) = reference_clearance_row(problem, &hard, ws, p_index, near.clearance, &mut g_q) {
                    obstacle += o;
                    for j in 0..n {
                        add_state_row(problem.space(), &basis, j, [g_q[j], 0.0, 0.0, 0.0], &mut full_row);
                    }
                    rows.push(ConstraintRow { index: block + 6 * n + p_index, value: g, gradient: reference_free_row(problem, &mut full_row) });
                }
            }
        }
        // The constraint instants, each a row (however far).
        let offset = per_sample * (problem.samples() + 1);
        for (j, w) in instants.iter().enumerate() {
            let t = least_clearance_instant(problem, ws, w);
            let basis = basis_at(problem, t);
            place_at(problem, ws, &basis);
            if let Some((g, _)) = reference_clearance_row(problem, &hard, ws, w.pair, f64::INFINITY, &mut g_q) {
                for joint in 0..n {
                    add_state_row(problem.space(), &basis, joint, [g_q[joint], 0.0, 0.0, 0.0], &mut full_row);
                }
                rows.push(ConstraintRow { index: offset + j, value: g, gradient: reference_free_row(problem, &mut full_row) });
            }
        }
        let mut gradient = vec![0.0; variables];
        pull_back(problem, ws, &mut gradient);
        Linearization { cost: CostValue { total: dynamic, dynamic, obstacle }, gradient, gauss_newton, rows, trust: f64::INFINITY }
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

    /// `evaluate_augmented` one sample at a time, the loop the two-lane pass replaces.
    fn augmented_one_sample_at_a_time(problem: &PlanningProblem, free: &[f64], terms: &AugmentedTerms, ws: &mut CostWorkspace, gradient: &mut [f64], values: &mut [f64]) -> CostValue {
        let hard = problem.constraints.clone().unwrap_or_default();
        let per_sample = constraints_per_sample(problem);
        expand_all(problem, free, ws);
        ws.full_gradient.iter_mut().for_each(|g| *g = 0.0);
        let (mut dynamic, mut psi, mut obstacle) = (0.0, 0.0, 0.0);
        for m in 0..=problem.samples() {
            evaluate_state(problem, &ws.full, m, &mut ws.state);
            let weight = problem.trapezoid_weight(m);
            clear(&mut ws.sample_gradient);
            dynamic += weight * dynamic_integrand(problem, ws, Some(weight));
            let (p, o) = constraint_sample(problem, &hard, ws, m, terms, true, Some(&mut values[m * per_sample..(m + 1) * per_sample]));
            psi += p;
            obstacle += o;
            accumulate_sample_gradient(problem, ws, m);
        }
        pull_back(problem, ws, gradient);
        CostValue { total: dynamic + psi, dynamic, obstacle }
    }

    /// The rows of `pruned` are rows of `full` with the same bits, in the same order, and every
    /// row of `full` left out cannot enter a QP in a box of half-width `trust`
    /// (`value + trust |gradient|_1 <= 0`, the test of `optimize::sqp`'s QP); the cost, gradient
    /// and Gauss-Newton matrix are the same bits.
    fn assert_same_rows_or_unreachable(full: &Linearization, pruned: &Linearization, trust: f64) -> usize {
        assert_eq!(full.cost, pruned.cost);
        assert_eq!(full.gradient, pruned.gradient);
        assert_eq!(full.gauss_newton, pruned.gauss_newton);
        let mut kept = pruned.rows.iter().peekable();
        let mut left_out = 0;
        for row in &full.rows {
            match kept.peek() {
                Some(k) if k.index == row.index => {
                    assert_eq!((k.value, &k.gradient), (row.value, &row.gradient), "row {}", row.index);
                    kept.next();
                }
                _ => {
                    let reach = row.value + trust * row.gradient.iter().map(|g| g.abs()).sum::<f64>();
                    assert!(reach <= 0.0, "row {} (value {}) left out but reachable: {reach}", row.index, row.value);
                    left_out += 1;
                }
            }
        }
        assert!(kept.next().is_none(), "a row that the full linearisation does not have");
        left_out
    }

    /// Problems with torque, velocity and clearance rows, overlapping and separated pairs,
    /// self-collision and constraint instants, at points near and far from each other.
    fn linearization_cases() -> Vec<(usize, PlanningProblem, Vec<ConstraintInstant>, Vec<f64>)> {
        let cube = ConvexBody::cuboid(&Isometry3::identity(), &nalgebra::Vector3::new(0.1, 0.1, 0.1), Point3::origin());
        let mut near_box = crate::optimize::augmented::tests::problem().with_constraints(Some(HardConstraints { clearance: 0.3, ..HardConstraints::default() }));
        near_box.limits.torque = vec![1000.0, 150.0, 50.0];
        near_box.obstacles = vec![crate::problem::Obstacle { name: "cube".into(), body: cube, pose: Isometry3::translation(0.7, 0.0, 0.7), robot_body: false }];
        let near_box = near_box.with_self_collision(vec![(0, 2)]);
        let paper = crate::problem::paper_example(8, 24).with_self_collision(vec![(0, 2)]).with_constraints(Some(HardConstraints { clearance: 0.02, ..HardConstraints::default() }));
        let mut cases = Vec::new();
        for (problem_index, (p, instants)) in [(near_box, vec![ConstraintInstant { start: 0.4, end: 0.6, pair: 0 }]), (paper, vec![ConstraintInstant { start: 0.2, end: 0.3, pair: 1 }])].into_iter().enumerate() {
            let x0: Vec<f64> = crate::path::spline::initial_guess(p.space(), &p.start, &p.goal, p.samples()).iter().enumerate().map(|(i, v)| v + 0.05 * ((i * 7) as f64).sin()).collect();
            for (step, size) in [0.0, 1e-6, 1e-4, 1e-3, 1e-2, 0.1].into_iter().enumerate() {
                let x = x0.iter().enumerate().map(|(i, v)| v + size * ((step * 13 + i) as f64 * 0.9).sin()).collect();
                cases.push((problem_index, p.clone(), instants.clone(), x));
            }
        }
        cases
    }

    #[test]
    fn linearization_has_the_bits_of_the_dense_reference() {
        let near = NearActive { limits: 0.5, clearance: 0.2 };
        for (_, p, instants, x) in linearization_cases() {
            let mut ws = CostWorkspace::new(&p);
            let reference = linearize_reference(&p, &x, &instants, near, &mut CostWorkspace::new(&p));
            let ours = linearize(&p, &x, &instants, near, &mut ws);
            assert!(reference.rows.len() > 10);
            assert_eq!(assert_same_rows_or_unreachable(&reference, &ours, f64::INFINITY), 0);
        }
    }

    #[test]
    fn rows_left_out_within_a_trust_region_are_those_no_step_in_it_can_make_active() {
        // Along a sequence of points (the far-pair cache warm from the earlier ones, as in the
        // SQP), for trust regions wide and narrow: the rows are the full computation's or rows
        // it has that the QP would leave out, and the QP's step is the same bits.
        let near = NearActive { limits: 0.5, clearance: 0.2 };
        let mut left_out = 0;
        let mut pair_evaluations = (0, 0);
        for trust in [f64::INFINITY, 0.3, 1e-2, 1e-3, 1e-4, 1e-6] {
            let mut workspaces: Vec<(usize, CostWorkspace)> = Vec::new();
            for (problem_index, p, instants, x) in linearization_cases() {
                if !workspaces.iter().any(|(i, _)| *i == problem_index) {
                    workspaces.push((problem_index, CostWorkspace::new(&p)));
                }
                let ws = &mut workspaces.iter_mut().find(|(i, _)| *i == problem_index).unwrap().1;
                let mut reference_ws = CostWorkspace::new(&p);
                let full = linearize_reference(&p, &x, &instants, near, &mut reference_ws);
                let before = ws.pair_evaluations;
                let pruned = linearize_within(&p, &x, &instants, near, trust, ws);
                pair_evaluations.0 += reference_ws.pair_evaluations;
                pair_evaluations.1 += ws.pair_evaluations - before;
                assert_eq!(pruned.trust, trust);
                let out = assert_same_rows_or_unreachable(&full, &pruned, trust);
                if trust.is_infinite() {
                    assert_eq!(out, 0);
                }
                left_out += out;
                if trust.is_finite() {
                    for box_size in [trust, 0.5 * trust] {
                        let a = crate::optimize::qp::solve_qp(&full.gauss_newton, &full.gradient, &full.rows, 100.0, box_size).expect("a QP solution");
                        let b = crate::optimize::qp::solve_qp(&pruned.gauss_newton, &pruned.gradient, &pruned.rows, 100.0, box_size).expect("a QP solution");
                        assert_eq!(a.step, b.step, "trust {trust}, box {box_size}");
                        assert_eq!(a.objective, b.objective);
                    }
                }
            }
        }
        assert!(left_out > 100, "rows left out: {left_out}");
        assert!(pair_evaluations.1 * 2 < pair_evaluations.0, "GJK runs {} (pruned) vs {} (full)", pair_evaluations.1, pair_evaluations.0);
    }

    #[test]
    fn position_weights_bound_the_motion_of_the_positions_under_a_box_step() {
        // |q_j(t_m; x + d) - q_j(t_m; x)| <= |d|_inf w_m, with equality for d = sign pattern.
        let p = crate::problem::paper_example(8, 24);
        let ws = CostWorkspace::new(&p);
        let x: Vec<f64> = crate::path::spline::initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let positions = |x: &[f64]| sample_trajectory(&p, x, &mut CostWorkspace::new(&p)).position;
        let base = positions(&x);
        let mut tight: f64 = 0.0;
        for trial in 0..40 {
            let d: Vec<f64> = (0..x.len()).map(|i| 1e-3 * ((trial * 31 + i * 7) as f64 * 0.77).sin().signum()).collect();
            let moved = positions(&x.iter().zip(&d).map(|(a, b)| a + b).collect::<Vec<f64>>());
            for m in 0..=p.samples() {
                for j in 0..p.dof() {
                    let change = (moved[m][j] - base[m][j]).abs();
                    assert!(change <= 1e-3 * ws.position_weights[m] * (1.0 + 1e-9) + 1e-15, "sample {m}, joint {j}: {change} > {}", 1e-3 * ws.position_weights[m]);
                    if ws.position_weights[m] > 0.1 {
                        tight = tight.max(change / (1e-3 * ws.position_weights[m]));
                    }
                }
            }
        }
        assert!(tight > 0.5, "the bound is far from tight: {tight}");
    }

    #[test]
    fn clearance_rows_gradients_are_within_their_bound() {
        // |grad g|_1 <= w_m G / (d_A + d_B) for every clearance row of separated bodies, and the
        // bound is not loose by orders of magnitude.
        let near = NearActive { limits: 0.5, clearance: 0.2 };
        let mut tight: f64 = 0.0;
        let mut checked = 0;
        for (_, p, _, x) in linearization_cases() {
            let mut ws = CostWorkspace::new(&p);
            let lin = linearize(&p, &x, &[], near, &mut ws);
            let hard = p.constraints.clone().unwrap();
            let per_sample = constraints_per_sample(&p);
            for row in &lin.rows {
                let (m, i) = (row.index / per_sample, row.index % per_sample);
                if constraint_family(&p, i) != 3 {
                    continue;
                }
                let p_index = i - 6 * p.dof();
                let scale = pair_scale(&p, &p.body_pairs()[p_index]);
                let clearance = hard.solved_margin(p.is_self_pair(&p.body_pairs()[p_index])) + hard.tolerance * scale - row.value * scale;
                if clearance <= 0.0 {
                    continue;
                }
                let bound = ws.position_weights[m] * ws.far_pairs.gradient_bound(p_index).unwrap() / scale;
                let norm: f64 = row.gradient.iter().map(|g| g.abs()).sum();
                assert!(norm <= bound * (1.0 + 1e-12), "row {}: |grad|_1 {norm} > {bound}", row.index);
                tight = tight.max(norm / bound);
                checked += 1;
            }
        }
        assert!(checked > 50 && tight > 0.05, "{checked} rows, tightest {tight}");
    }

    #[test]
    fn constrained_solves_are_the_same_bits_on_one_and_two_threads() {
        // The SQP with its pruned linearisations inside the certificate's rounds, in pools of one
        // and two threads (the global search runs solves so).
        use crate::optimize::solution::{ConstrainedSolver, OptimizerOptions};
        let p = crate::problem::paper_example(8, 40).with_constraints(Some(HardConstraints { clearance: 0.01, ..HardConstraints::default() }));
        let options = OptimizerOptions { constrained_solver: ConstrainedSolver::Sqp, ..OptimizerOptions::default() };
        let solve = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| crate::search::certify::solve_path_certified(&p, &options))
        };
        let (one, two) = (solve(1), solve(2));
        assert!(one.converged, "{}", one.message);
        assert_eq!(one.free, two.free);
        assert_eq!(one.cost, two.cost);
    }

    #[test]
    fn linearized_rows_match_central_differences() {
        // park3r near a box with a 0.3 m margin (clearance rows active, some overlapping), torque
        // limits below the gravity torques (torque rows), a constraint instant, and the exact
        // values of `evaluate_augmented` (positive multipliers: every pair evaluated in full).
        let cube = ConvexBody::cuboid(&Isometry3::identity(), &nalgebra::Vector3::new(0.1, 0.1, 0.1), Point3::origin());
        let mut p = crate::optimize::augmented::tests::problem().with_constraints(Some(HardConstraints { clearance: 0.3, ..HardConstraints::default() }));
        p.limits.torque = vec![1000.0, 150.0, 50.0];
        p.obstacles = vec![crate::problem::Obstacle { name: "cube".into(), body: cube, pose: Isometry3::translation(0.7, 0.0, 0.7), robot_body: false }];
        let p = p.with_self_collision(vec![(0, 2)]);
        let x: Vec<f64> = crate::path::spline::initial_guess(p.space(), &p.start, &p.goal, p.samples()).iter().enumerate().map(|(i, v)| v + 0.05 * ((i * 7) as f64).sin()).collect();
        let mut terms = AugmentedTerms::new(&p, 1.0);
        terms.add_instant(ConstraintInstant { start: 0.4, end: 0.6, pair: 0 });
        terms.multipliers.iter_mut().for_each(|m| *m = 1.0);
        let mut ws = CostWorkspace::new(&p);
        let near = NearActive { limits: 0.5, clearance: 0.2 };
        let lin = linearize(&p, &x, &terms.instants, near, &mut ws);
        let count = terms.constraint_count();
        let mut values = vec![0.0; count];
        let value = evaluate_augmented(&p, &x, &terms, &mut ws, None, Some(&mut values));
        assert!((lin.cost.dynamic - value.dynamic).abs() <= 1e-12 * value.dynamic, "J_d {} vs {}", lin.cost.dynamic, value.dynamic);
        let families: std::collections::BTreeSet<usize> = lin.rows.iter().filter(|r| r.index < count - 1).map(|r| constraint_family(&p, r.index % constraints_per_sample(&p))).collect();
        assert_eq!(families.len(), 3, "rows of the velocity, torque and clearance families (no joint limits in park3r): {families:?}");
        assert!(lin.rows.iter().any(|r| r.index == count - 1), "the instant's row");
        assert!(lin.rows.iter().any(|r| r.value > 0.0) && lin.rows.iter().any(|r| r.value < 0.0));
        for row in &lin.rows {
            // (One sample at a time against two side by side: equal to rounding.)
            assert!((row.value - values[row.index]).abs() <= 1e-14 * (1.0 + row.value.abs()), "row {}: {} vs {}", row.index, row.value, values[row.index]);
        }
        let h = 1e-6;
        let mut plus = vec![0.0; count];
        let mut minus = vec![0.0; count];
        for i in 0..x.len() {
            let mut xp = x.clone();
            xp[i] += h;
            let fp = evaluate_augmented(&p, &xp, &terms, &mut ws, None, Some(&mut plus)).dynamic;
            xp[i] -= 2.0 * h;
            let fm = evaluate_augmented(&p, &xp, &terms, &mut ws, None, Some(&mut minus)).dynamic;
            let fd = (fp - fm) / (2.0 * h);
            assert!((fd - lin.gradient[i]).abs() <= 1e-6 * (1.0 + fd.abs()), "J_d, coefficient {i}: exact {} vs differences {fd}", lin.gradient[i]);
            for row in &lin.rows {
                let fd = (plus[row.index] - minus[row.index]) / (2.0 * h);
                assert!((fd - row.gradient[i]).abs() <= 1e-5 * (1.0 + fd.abs()), "row {} (value {}), coefficient {i}: exact {} vs differences {fd}", row.index, row.value, row.gradient[i]);
            }
        }
        // The Gauss-Newton matrix: symmetric, positive semi-definite, and exact on the velocity and
        // jerk parts: with torque limits so high that the torque terms vanish, it is J_d's Hessian.
        let gn = &lin.gauss_newton;
        assert!((gn - gn.transpose()).abs().max() <= 1e-12 * gn.abs().max());
        assert!(gn.clone().symmetric_eigenvalues().min() >= -1e-9 * gn.abs().max());
        let mut free_of_torque = p.clone();
        free_of_torque.limits.torque = vec![1e9; 3];
        let gn = linearize(&free_of_torque, &x, &[], near, &mut ws).gauss_newton;
        let mut g_plus = vec![0.0; x.len()];
        let mut g_minus = vec![0.0; x.len()];
        for i in 0..x.len() {
            let mut xp = x.clone();
            xp[i] += 1e-4;
            g_plus.copy_from_slice(&linearize(&free_of_torque, &xp, &[], near, &mut ws).gradient);
            xp[i] -= 2e-4;
            g_minus.copy_from_slice(&linearize(&free_of_torque, &xp, &[], near, &mut ws).gradient);
            for j in 0..x.len() {
                let fd = (g_plus[j] - g_minus[j]) / 2e-4;
                assert!((fd - gn[(j, i)]).abs() <= 1e-6 * (1.0 + fd.abs()), "Hessian ({j}, {i}): Gauss-Newton {} vs differences {fd}", gn[(j, i)]);
            }
        }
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
            // The augmented Lagrangian with every constraint's multiplier positive, so that the
            // limit terms, the torque limits' own adjoint sweep and the clearance all enter.
            let problem = problem.with_constraints(Some(HardConstraints { clearance: 0.05, ..HardConstraints::default() }));
            let count = constraints_per_sample(&problem) * (samples + 1);
            // (g is about -0.8 for the torques here: multipliers up to 18.5 make lambda + rho g > 0.)
            let terms = AugmentedTerms { multipliers: (0..count).map(|i| 0.5 + 3.0 * (i % 7) as f64).collect(), rho: 10.0, instants: Vec::new(), limit_instants: Vec::new(), inverse_hessian: None, pose_multipliers: Vec::new() };
            let mut ws = CostWorkspace::new(&problem);
            let (mut values, mut reference_values) = (vec![0.0; count], vec![0.0; count]);
            let value = evaluate_augmented(&problem, &free, &terms, &mut ws, Some(&mut side_by_side), Some(&mut values));
            let reference = augmented_one_sample_at_a_time(&problem, &free, &terms, &mut ws, &mut one_at_a_time, &mut reference_values);
            assert!(reference.total != reference.dynamic, "the constraint terms must enter");
            assert_eq!(value, reference, "augmented, l = {samples}");
            assert_eq!(side_by_side, one_at_a_time, "augmented gradient, l = {samples}");
            assert_eq!(values, reference_values, "constraint values, l = {samples}");
        }
    }
}
