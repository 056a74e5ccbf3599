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

use crate::dynamics::{rnea, rnea_adjoint, DynamicsData};
use crate::growth::{growth_function, growth_function_with_gradient, seed_balls_disjoint};
use crate::problem::PlanningProblem;
use crate::spline::SUPPORT;
use nalgebra::Point3;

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
    dynamics: DynamicsData,
    /// Full coefficient rows, joint after joint, `k + 5` each.
    full: Vec<f64>,
    /// Gradient with respect to `full`.
    full_gradient: Vec<f64>,
    state: SampleState,
    /// Derivatives of one sample's contribution with respect to q, qd, qdd and jerk.
    sample_gradient: SampleState,
    /// `dF_d/dtau` of one sample (times its weight): the weights of the vector-Jacobian product.
    torque_weights: Vec<f64>,
    /// Broad phase of the obstacle term: world centre and radius of each obstacle's bounding
    /// ball (fixed), of each link body's at the current sample (link-major), and the obstacles
    /// (ascending) whose ball meets the ball around all the link bodies at the current sample.
    obstacle_balls: Vec<(Point3<f64>, f64)>,
    body_balls: Vec<(Point3<f64>, f64)>,
    obstacles_near_arm: Vec<usize>,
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
            obstacle_balls: problem.obstacles.iter().map(|o| (o.pose * o.body.ball_centre, o.body.ball_radius)).collect(),
            body_balls: Vec::with_capacity(problem.model.links.iter().map(|l| l.bodies.len()).sum()),
            obstacles_near_arm: Vec::with_capacity(problem.obstacles.len()),
        }
    }

    /// The joint state of the last sample evaluated.
    pub fn state(&self) -> &SampleState {
        &self.state
    }
    /// The joint torques of the last sample evaluated.
    pub fn torques(&self) -> &[f64] {
        self.dynamics.tau.as_slice()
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
    space.expand_joint(&free[joint * m..(joint + 1) * m], &problem.start, &problem.goal, joint, &mut ws.full[joint * f..(joint + 1) * f]);
}

/// Joint positions and time derivatives at sample `m` (eqs. (5), (7)-(9)).
fn evaluate_state(problem: &PlanningProblem, ws: &mut CostWorkspace, m: usize) {
    let space = problem.space();
    let f = space.full_len();
    let basis = problem.sample_basis(m);
    for joint in 0..problem.dof() {
        let [q, qd, qdd, jerk] = space.evaluate_basis(&ws.full[joint * f..(joint + 1) * f], basis);
        ws.state.q[joint] = q;
        ws.state.qd[joint] = qd;
        ws.state.qdd[joint] = qdd;
        ws.state.jerk[joint] = jerk;
    }
}

/// `F_d(t_m)` of eq. (2) for the state in `ws`; with `gradient`, also its derivatives, written
/// into `ws.sample_gradient` (`q`, `qd`, `qdd` overwritten, `qd` and `jerk` then added to) scaled by
/// `scale`. The torque part is the vector-Jacobian product `w^T dtau/d(q, qd, qdd)` with
/// `w_i = 2 scale tau_i / tau_c,i^2`, by the adjoint sweep of the same `rnea` call.
fn dynamic_integrand(problem: &PlanningProblem, ws: &mut CostWorkspace, gradient: Option<f64>) -> f64 {
    let limits = &problem.limits;
    let state = &ws.state;
    rnea(&problem.model, &mut ws.dynamics, &state.q, &state.qd, &state.qdd);
    let tau = &ws.dynamics.tau;
    let mut value = 0.0;
    for i in 0..problem.dof() {
        value += (tau[i] / limits.torque[i]).powi(2) + (state.qd[i] / limits.velocity[i]).powi(2) + (state.jerk[i] / limits.jerk[i]).powi(2);
    }
    if let Some(scale) = gradient {
        for (w, (t, c)) in ws.torque_weights.iter_mut().zip(tau.iter().zip(&limits.torque)) {
            *w = 2.0 * scale * t / (c * c);
        }
        let g = &mut ws.sample_gradient;
        rnea_adjoint(&problem.model, &mut ws.dynamics, &state.qd, &ws.torque_weights, &mut g.q, &mut g.qd, &mut g.qdd);
        for i in 0..problem.dof() {
            g.qd[i] += 2.0 * scale * state.qd[i] / (limits.velocity[i] * limits.velocity[i]);
            g.jerk[i] += 2.0 * scale * state.jerk[i] / (limits.jerk[i] * limits.jerk[i]);
        }
    }
    value
}

/// `sum_j sum_i D^P(R_i, O_j)^2` at the state in `ws`, whose link poses the inverse dynamics of
/// the same sample left in `ws.dynamics.kinematics` (so `dynamic_integrand` runs first); with
/// `gradient`, adds its derivative with respect to `q`, scaled by `scale`, into `ws.sample_gradient.q`.
fn obstacle_term(problem: &PlanningProblem, ws: &mut CostWorkspace, gradient: Option<f64>) -> f64 {
    if problem.obstacles.is_empty() {
        return 0.0;
    }
    broad_phase(problem, ws);
    let kinematics = &ws.dynamics.kinematics;
    let mut value = 0.0;
    let mut body_index = 0;
    for (link_index, link) in problem.model.links.iter().enumerate() {
        let link_pose = &kinematics.link_poses[link_index];
        for body in &link.bodies {
            let (body_centre, body_radius) = ws.body_balls[body_index];
            body_index += 1;
            for &obstacle_index in &ws.obstacles_near_arm {
                let obstacle = &problem.obstacles[obstacle_index];
                // Disjoint bounding balls: D^P = 0 exactly, as penetration_growth_distance would find.
                let (obstacle_centre, obstacle_radius) = ws.obstacle_balls[obstacle_index];
                if (body_centre - obstacle_centre).norm_squared() > (body_radius + obstacle_radius).powi(2) {
                    continue;
                }
                // The rest of penetration_growth_distance (its vertex-mean ball test is the one above).
                if seed_balls_disjoint(body, link_pose, &obstacle.body, &obstacle.pose) {
                    continue;
                }
                let size = body.half_diameter() + obstacle.body.half_diameter();
                let depth = size * (1.0 - growth_function(body, link_pose, &obstacle.body, &obstacle.pose)).max(0.0);
                if depth <= 0.0 {
                    continue;
                }
                value += depth * depth;
                if let Some(scale) = gradient {
                    // d(D^2) = 2 D (d_A + d_B) (-d sigma).
                    let growth = growth_function_with_gradient(body, link_pose, &obstacle.body, &obstacle.pose);
                    let factor = -2.0 * scale * depth * (body.half_diameter() + obstacle.body.half_diameter());
                    for joint in 0..=link_index {
                        let (angular, linear) = &kinematics.joint_twists[joint];
                        ws.sample_gradient.q[joint] += factor * (growth.grad_a.angular.dot(angular) + growth.grad_a.linear.dot(linear));
                    }
                }
            }
        }
    }
    value
}

/// The bounding balls of the link bodies at the current sample, and which obstacles' balls meet
/// the ball around all of them (about their mean centre): an obstacle far from every link then
/// costs one distance test per sample.
fn broad_phase(problem: &PlanningProblem, ws: &mut CostWorkspace) {
    let kinematics = &ws.dynamics.kinematics;
    ws.body_balls.clear();
    for (link, pose) in problem.model.links.iter().zip(&kinematics.link_poses) {
        ws.body_balls.extend(link.bodies.iter().map(|b| (pose * b.ball_centre, b.ball_radius)));
    }
    let count = ws.body_balls.len().max(1) as f64;
    let centre = Point3::from(ws.body_balls.iter().fold(nalgebra::Vector3::zeros(), |acc, (c, _)| acc + c.coords) / count);
    let radius = ws.body_balls.iter().map(|(c, r)| (c - centre).norm() + r).fold(0.0, f64::max);
    ws.obstacles_near_arm.clear();
    for (index, (c, r)) in ws.obstacle_balls.iter().enumerate() {
        if (c - centre).norm_squared() <= (radius + r).powi(2) {
            ws.obstacles_near_arm.push(index);
        }
    }
}

/// One sample's part of `J_d` (trapezoid-weighted) and of `J_o`.
fn sample_contribution(problem: &PlanningProblem, ws: &mut CostWorkspace, m: usize) -> (f64, f64) {
    evaluate_state(problem, ws, m);
    let dynamic = problem.trapezoid_weight(m) * dynamic_integrand(problem, ws, None);
    let obstacle = obstacle_term(problem, ws, None);
    (dynamic, obstacle)
}

/// The objective (10) at the free coefficients `free`, with obstacle weight `w_o`.
pub fn evaluate(problem: &PlanningProblem, free: &[f64], obstacle_weight: f64, ws: &mut CostWorkspace) -> CostValue {
    expand_all(problem, free, ws);
    let (mut dynamic, mut obstacle) = (0.0, 0.0);
    for m in 0..=problem.samples() {
        let (d, o) = sample_contribution(problem, ws, m);
        dynamic += d;
        obstacle += o;
    }
    CostValue { total: dynamic + obstacle_weight * obstacle, dynamic, obstacle }
}

/// The objective (10) and its exact gradient with respect to the free coefficients.
pub fn evaluate_with_gradient(problem: &PlanningProblem, free: &[f64], obstacle_weight: f64, ws: &mut CostWorkspace, gradient: &mut [f64]) -> CostValue {
    expand_all(problem, free, ws);
    ws.full_gradient.iter_mut().for_each(|g| *g = 0.0);
    let (mut dynamic, mut obstacle) = (0.0, 0.0);
    for m in 0..=problem.samples() {
        evaluate_state(problem, ws, m);
        clear(&mut ws.sample_gradient);
        let weight = problem.trapezoid_weight(m);
        dynamic += weight * dynamic_integrand(problem, ws, Some(weight));
        obstacle += obstacle_term(problem, ws, Some(obstacle_weight));
        accumulate_sample_gradient(problem, ws, m);
    }
    pull_back(problem, ws, gradient);
    CostValue { total: dynamic + obstacle_weight * obstacle, dynamic, obstacle }
}

fn clear(state: &mut SampleState) {
    for v in [&mut state.q, &mut state.qd, &mut state.qdd, &mut state.jerk] {
        v.iter_mut().for_each(|x| *x = 0.0);
    }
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
        evaluate_state(problem, ws, m);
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
    use crate::model::park3r;
    use crate::problem::ActuatorLimits;
    use crate::spline::BoundaryState;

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
}
