//! The hard constraints linearised at a path (the sequential quadratic programme,
//! `optimize::sqp`): each constraint's value with its gradient row over the free coefficients,
//! the cost's gradient and the Gauss-Newton matrix of `J_d`; rows that no step of a trust
//! region can make active left out, by the bounds of the far-pair cache.

use crate::geometry::convex::ConvexBody;
use crate::objective::far_pairs::{separation_along, SKIP_SLACK};
pub use crate::objective::terms::{constraint_family, constraints_per_sample, AugmentedTerms, ConstraintInstant, CONSTRAINT_FAMILIES};
use crate::robot::dynamics::rnea_adjoint;
use crate::geometry::distance::{distance_until, DistanceGradient};
use crate::robot::lanes::{F64x2, SimdValue};
use crate::problem::{BodyPair, HardConstraints, PairOther, PlanningProblem};
use crate::path::spline::add_state_row;
use nalgebra::Isometry3;

use crate::objective::cost::{accumulate_sample_gradient, add_pair_gradient, bounding_ball_distance, dynamic_integrands_side_by_side, expand_all, pair_bodies, pair_scale, pull_back, refresh_link_poses, take_lane, CostValue, CostWorkspace};
use crate::objective::hard_constraints::{basis_at, least_clearance_instant, pair_clearance, place_at};
use crate::objective::pose_goal::{add_posture_gradients, boundary_states, pose_constraint_count, posture_constraints, posture_slots};


/// One constraint linearised at a path: its value `g` (scaled and tightened as in
/// [`evaluate_augmented`](crate::objective::hard_constraints::evaluate_augmented)), its index in the layout of [`evaluate_augmented`](crate::objective::hard_constraints::evaluate_augmented)'s `values` (the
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
/// With free boundary postures (`objective::pose_goal`), `out` spans every variable
/// (`PlanningProblem::variable_len`) and gets each joint's derivatives by its free postures too,
/// through the same elimination (`SplineSpace::pull_back_boundary_positions`).
fn pull_back_row(problem: &PlanningProblem, full_row: &mut [f64], joints: std::ops::Range<usize>, out: &mut [f64]) {
    let space = problem.space();
    let (m, f) = (space.free_len(), space.full_len());
    let slots = posture_slots(problem);
    out.iter_mut().for_each(|v| *v = 0.0);
    for joint in joints {
        let block = &mut full_row[joint * f..(joint + 1) * f];
        space.pull_back_joint(block, &mut out[joint * m..(joint + 1) * m]);
        if slots.iter().any(Option::is_some) {
            let by_position = space.pull_back_boundary_positions(block);
            for (slot, d) in slots.iter().zip([by_position.0, by_position.1]) {
                if let Some(first) = slot {
                    out[first + joint] = d;
                }
            }
        }
        block.iter_mut().for_each(|v| *v = 0.0);
    }
}

/// [`pull_back_row`] into a new row (over every variable).
pub(crate) fn free_row(problem: &PlanningProblem, full_row: &mut [f64], joints: std::ops::Range<usize>) -> Vec<f64> {
    let mut out = vec![0.0; problem.variable_len()];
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
/// wide: not when `value + trust |gradient|_1 <= 0` (widened as in `trust_reach`).
pub(crate) fn reachable(value: f64, gradient: &[f64], trust: f64) -> bool {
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
/// gradient rows (`optimize::sqp`). The rows' values are those of [`evaluate_augmented`](crate::objective::hard_constraints::evaluate_augmented)'s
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
/// far-pair cache or the bounding balls prove its pair beyond `trust_reach` (else GJK stops
/// there). The rows that remain, the cost, the gradient and the Gauss-Newton matrix have the bits
/// of [`linearize`]'s; the constraint instants are all rows.
pub fn linearize_within(problem: &PlanningProblem, free: &[f64], instants: &[ConstraintInstant], near: NearActive, trust: f64, ws: &mut CostWorkspace) -> Linearization {
    let hard = problem.constraints.clone().unwrap_or_default();
    let n = problem.dof();
    let per_sample = constraints_per_sample(problem);
    let variables = free.len();
    if problem.has_free_postures() {
        assert_eq!(variables, problem.variable_len(), "linearize: with free postures, x is the coefficients and the postures");
        ws.boundary = Some(boundary_states(problem, free));
    }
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
                    let scale = problem.position_scale(i);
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
    if problem.has_free_postures() {
        add_posture_gradients(problem, ws, &mut gradient);
        ws.boundary = None;
    }
    Linearization { cost: CostValue { total: dynamic, dynamic, obstacle }, gradient, gauss_newton: gauss_newton.finish(), rows, trust }
}

/// The free postures' constraints at `x` as rows of the SQP's QP (`optimize::sqp`) over every
/// variable, with indices from `first_index`: each pose equality `h = 0` as the two rows
/// `h <= 0` and `-h <= 0` (the l1 merit then counts `|h|`, and the QP's slacks make it the
/// exact penalty of the equality), with its exact Jacobian (`pose_goal::pose_error_with_jacobian`); each
/// own joint limit (without sampled joint limits) as one row where it is within `near_limits` of binding.
pub fn posture_rows(problem: &PlanningProblem, x: &[f64], near_limits: f64, first_index: usize) -> Vec<ConstraintRow> {
    let n = problem.dof();
    let mut rows = Vec::new();
    for (k, c) in posture_constraints(problem, x).into_iter().enumerate() {
        let mut gradient = vec![0.0; x.len()];
        gradient[c.variable..c.variable + n].copy_from_slice(&c.gradient);
        let index = first_index + k;
        if c.equality {
            rows.push(ConstraintRow { index, value: -c.value, gradient: gradient.iter().map(|g| -g).collect() });
            rows.push(ConstraintRow { index, value: c.value, gradient });
        } else if c.value > -near_limits {
            rows.push(ConstraintRow { index, value: c.value, gradient });
        }
    }
    rows
}

/// The net multiplier of each constraint of `pose_goal::posture_constraints` from a QP's
/// multipliers of the rows of [`posture_rows`] (`rows`, with `multipliers` in the same order; the
/// posture rows are those with an index from `first_index`): an equality's two rows `-h <= 0`
/// (first) and `h <= 0` give `mu_+ - mu_-` (`pose_goal::with_pose_curvature`'s multipliers).
pub fn posture_multipliers(problem: &PlanningProblem, rows: &[ConstraintRow], multipliers: &[f64], first_index: usize) -> Vec<f64> {
    let mut out = vec![0.0; pose_constraint_count(problem)];
    let mut seen = vec![false; out.len()];
    for (row, mu) in rows.iter().zip(multipliers) {
        let Some(k) = row.index.checked_sub(first_index).filter(|k| *k < out.len()) else { continue };
        out[k] += if seen[k] { *mu } else { -*mu };
        seen[k] = true;
    }
    out
}

/// The sampled trajectory of a path: for each sample `t`, `q`, `qd`, `qdd`, jerk and torques.
#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::cost::{dynamic_integrand, evaluate_state, sample_trajectory};
    use crate::objective::hard_constraints::evaluate_augmented;
    use nalgebra::Point3;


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
    /// gradient rows (`optimize::sqp`). The rows' values are those of [`evaluate_augmented`](crate::objective::hard_constraints::evaluate_augmented)'s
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
                    let scale = problem.position_scale(i);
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
            pool.install(|| crate::search::hold_margin::solve_path_certified(&p, &options))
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
}
