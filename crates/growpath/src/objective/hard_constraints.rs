//! The hard constraints of the constrained mode as the augmented-Lagrangian function
//! `L = J_d + sum_i psi(g_i)` (`evaluate_augmented`), with per-sample constraints
//! `g_i(q, qd, tau) <= 0` and the Powell-Hestenes-Rockafellar term
//! `psi = (max(0, lambda + rho g)^2 - lambda^2) / (2 rho)`; its exact gradient goes through the
//! per-sample chain rule of [`crate::objective::cost`]. Constraint instants
//! ([`ConstraintInstant`]) add clearance constraints between the samples, each at the instant of
//! least clearance of its pair within its window (located at every evaluation), so that the
//! margin holds where the sampled path would cut a corner.

use crate::geometry::convex::ConvexBody;
use crate::objective::far_pairs::SKIP_SLACK;
use crate::objective::limit_instants::{limit_instant_terms, LimitPath};
pub use crate::objective::terms::{constraint_family, constraints_per_sample, AugmentedTerms, ConstraintInstant, CONSTRAINT_FAMILIES};
pub(crate) use crate::objective::terms::phr;
use crate::robot::dynamics::{rnea, rnea_adjoint};
use crate::geometry::distance::{distance_until, DistanceGradient};
use crate::geometry::growth::{growth_function, growth_function_with_gradient, PoseGradient};
use crate::robot::kinematics::forward_kinematics;
use crate::problem::{HardConstraints, PairOther, PlanningProblem};
use crate::path::spline::{local_basis, LocalBasis, SUPPORT};
use nalgebra::Isometry3;

use crate::objective::cost::{accumulate_sample_gradient, add_pair_gradient, bounding_ball_distance, dynamic_integrands_side_by_side, expand_all, pair_bodies, pair_scale, pull_back, refresh_link_poses, take_lane, CostValue, CostWorkspace};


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
pub(crate) fn place_at(problem: &PlanningProblem, ws: &mut CostWorkspace, basis: &LocalBasis) {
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
pub(crate) fn clearance_at(problem: &PlanningProblem, ws: &mut CostWorkspace, p_index: usize, t: f64, at_least: f64) -> f64 {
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
pub(crate) fn least_clearance_instant(problem: &PlanningProblem, ws: &mut CostWorkspace, w: &ConstraintInstant) -> f64 {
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


/// The clearance of a pair for the margin constraint, from its full GJK run `gjk`: the Euclidean
/// distance when the bodies are apart, `(sigma* - 1)(d_A + d_B) <= 0` when they overlap (both
/// vanish at contact); with `gradient`, also its derivatives with respect to both poses.
pub(crate) fn pair_clearance(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>, gjk: &DistanceGradient, gradient: bool) -> (f64, Option<(PoseGradient, PoseGradient)>) {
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
        let scale = problem.position_scale(i);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::cost::{dynamic_integrand, evaluate_state, SampleState};

    fn clear(state: &mut SampleState) {
        for v in [&mut state.q, &mut state.qd, &mut state.qdd, &mut state.jerk] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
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

    #[test]
    fn samples_side_by_side_give_the_bits_of_one_sample_at_a_time() {
        // An odd and an even number of samples (the last pair has one sample or two).
        for samples in [100, 99] {
            let problem = crate::problem::paper_example(20, samples);
            let free: Vec<f64> = crate::path::spline::initial_guess(problem.space(), &problem.start, &problem.goal, samples).iter().enumerate().map(|(i, c)| c + 0.05 * (1.3 * i as f64).sin()).collect();
            let (mut side_by_side, mut one_at_a_time) = (vec![0.0; free.len()], vec![0.0; free.len()]);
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
