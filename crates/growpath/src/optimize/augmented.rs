//! Hard constraints by an augmented Lagrangian (Powell-Hestenes-Rockafellar) over BFGS.
//!
//! The constrained mode (`PlanningProblem::constraints`) imposes, at every sample `t_m`, the
//! inequality constraints `g_i(x) <= 0` (scaled to be dimensionless, `x` the free coefficients):
//!
//! | family | constraints (per joint `i`) | scale |
//! |---|---|---|
//! | joint limits | `(q_i - upper_i)/s_i`, `(lower_i - q_i)/s_i` | `s_i = max(1, |lower_i|, |upper_i|)` |
//! | velocity limits | `qd_i/omega^c_i - 1`, `-qd_i/omega^c_i - 1` | |
//! | torque limits | `tau_i/tau^c_i - 1`, `-tau_i/tau^c_i - 1` | |
//! | clearance | `(c_min - c)/(d_A + d_B)` per body pair | |
//!
//! The clearance `c` of a pair is its Euclidean distance when the bodies are apart (GJK, see
//! `distance`) and `(sigma* - 1)(d_A + d_B) < 0` when they overlap (minus the paper's `D^P`);
//! both vanish at contact, so `c` is continuous. It is imposed over every link body with every
//! obstacle and every body pair of the self-collision link pairs; `c >= c_min >= 0` means the
//! bodies are at least `c_min` apart at the sample.
//!
//! Method: minimise `L(x) = J_d(x) + sum_i psi_i(x)` with
//! `psi_i = (max(0, lambda_i + rho g_i)^2 - lambda_i^2) / (2 rho)` by the existing BFGS (exact
//! gradient, golden-section line search), then update `lambda_i <- max(0, lambda_i + rho g_i)`,
//! and multiply `rho` by 10 when the constraint measure `V = max_i |min(-g_i, lambda_i / rho)|`
//! (violation and complementarity) did not shrink to a quarter of its previous value; stop when
//! `V <= tolerance` after a BFGS run that met its stop rule. To meet the constraints exactly, each
//! `g_i` is tightened by the tolerance (`g_i + tolerance`): a solution within the tolerance of the
//! tightened constraints satisfies the original ones with `g_i <= 0`. The result reports the
//! largest violation of the original constraints per family; `converged` is false unless they
//! are all within the tolerance (`feasible`). Initial `rho`: such that the penalty equals
//! `initial_penalty_ratio * J_d` at the initial guess (as the paper's initial `w_o`), with the
//! squared violation counted at least `1e-2`. The loop gives up after 6 outer iterations without
//! the measure falling below 0.9 of its best (a local minimum of the violation: reported as not
//! converged, like a path of the penalty mode that keeps `J_o` above its tolerance).
//!
//! Free boundary postures (`objective::pose_goal`): the variables are the free coefficients
//! followed by the free postures (from the problem's boundary positions), the pose errors are
//! equality constraints `h = 0` with `lambda <- lambda + rho h` and `|h|` in the measure `V` (and,
//! without sampled joint limits, the postures' own limits, inequalities as above), and
//! `converged` also needs each reached pose within its tolerances (`PathSolution::postures`).

use crate::optimize::bfgs::{minimize_from, Objective};
use crate::objective::cost::{constraint_family, constraints_per_sample, AugmentedTerms, ConstraintInstant, CostValue, CostWorkspace, CONSTRAINT_FAMILIES};
use crate::objective::pose_goal::{evaluate_with_free_postures, initial_variables, pose_constraint_count, postures, reached_pose_error, update_posture_multipliers};
use crate::optimize::solution::{bfgs_options, BoundaryPostures, ConstrainedSolver, ConstraintReport, OptimizerOptions, PathSolution, PenaltyRun};
use crate::problem::PlanningProblem;

/// The outer loop gives up (infeasible local minimum) after this many outer iterations without
/// the constraint measure falling below 0.9 of its best.
const STALL_LIMIT: usize = 6;

struct AugmentedCost<'a> {
    problem: &'a PlanningProblem,
    workspace: CostWorkspace,
    terms: AugmentedTerms,
}

impl Objective for AugmentedCost<'_> {
    fn value(&mut self, x: &[f64]) -> f64 {
        evaluate_with_free_postures(self.problem, x, &self.terms, &mut self.workspace, None, None).total
    }
    fn value_and_gradient(&mut self, x: &[f64], gradient: &mut [f64]) -> CostValue {
        evaluate_with_free_postures(self.problem, x, &self.terms, &mut self.workspace, Some(gradient), None)
    }

    /// Central differences with the relative steps of [`KINK_STEPS`] (as the penalty loop's
    /// `fast` mode): the augmented Lagrangian has kinks too (the growth distance's active facet,
    /// the instant of least clearance of a constraint instant moving to another local minimum).
    fn kink_gradient(&mut self, x: &[f64], gradient: &mut [f64], attempt: usize) -> Option<CostValue> {
        let step = KINK_STEPS.get(attempt)? * x.iter().map(|v| v * v).sum::<f64>().sqrt().max(1.0);
        let mut probe = x.to_vec();
        for i in 0..x.len() {
            probe[i] = x[i] + step;
            let plus = self.value(&probe);
            probe[i] = x[i] - step;
            let minus = self.value(&probe);
            probe[i] = x[i];
            gradient[i] = (plus - minus) / (2.0 * step);
        }
        Some(evaluate_with_free_postures(self.problem, x, &self.terms, &mut self.workspace, None, None))
    }
}

/// Relative steps of the central differences BFGS falls back on where its line search finds no
/// decrease (the penalty loop's, `optimize::penalty`).
const KINK_STEPS: [f64; 3] = [1e-7, 1e-5, 1e-3];

/// The constraint values at `x` (tightened, scaled) with the current terms.
fn values_at(objective: &mut AugmentedCost, x: &[f64], values: &mut [f64]) -> CostValue {
    evaluate_with_free_postures(objective.problem, x, &objective.terms, &mut objective.workspace, None, Some(values))
}

/// The report of the original constraints from tightened values (the samples' and the instants').
pub fn report(problem: &PlanningProblem, values: &[f64], terms: &AugmentedTerms, outer_iterations: usize, rho: f64) -> ConstraintReport {
    let hard = problem.constraints.clone().unwrap_or_default();
    let per_sample = constraints_per_sample(problem);
    let samples_block = per_sample * (problem.samples() + 1);
    let mut max_violation = [0.0f64; 4];
    let (mut min_clearance, mut min_self_clearance) = (f64::INFINITY, f64::INFINITY);
    for (index, g) in values.iter().enumerate() {
        let family = if index < samples_block { constraint_family(problem, index % per_sample) } else { terms.instant_family(index) };
        max_violation[family] = max_violation[family].max(g - hard.tolerance);
        if let Some(p) = terms.clearance_pair(problem, index) {
            let pair = &problem.body_pairs()[p];
            let a = &problem.model.links[pair.link].bodies[pair.body];
            let b = match pair.other {
                crate::problem::PairOther::Obstacle(j) => &problem.obstacles[j].body,
                crate::problem::PairOther::Body { link, body } => &problem.model.links[link].bodies[body],
            };
            let scale = a.half_diameter() + b.half_diameter();
            // g = (c_min - c)/scale + tol.
            if index < samples_block {
                let self_pair = problem.is_self_pair(pair);
                let clearance = hard.solved_margin(self_pair) - (g - hard.tolerance) * scale;
                let least = if self_pair { &mut min_self_clearance } else { &mut min_clearance };
                *least = least.min(clearance);
            }
        }
    }
    let feasible = max_violation.iter().all(|&v| v <= hard.tolerance);
    ConstraintReport { max_violation, feasible, min_clearance, min_self_clearance, outer_iterations, rho, instants: terms.instants.len(), limit_instants: terms.limit_instants.len(), pair_evaluations: 0, evaluations: 0, solver: ConstrainedSolver::Augmented }
}

/// The augmented-Lagrangian solve of one constrained problem from the free coefficients `start`.
pub fn solve_path_augmented(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions) -> PathSolution {
    solve_path_augmented_with(problem, start, options, None)
}

/// [`solve_path_augmented`] continuing from `terms` (multipliers, `rho` and constraint instants
/// of an earlier solve, extended by new instants: the certificate's re-solve), or from zero
/// multipliers and the initial `rho` of the module documentation. The solution keeps its final
/// terms (`PathSolution::terms`).
pub fn solve_path_augmented_with(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions, terms: Option<AugmentedTerms>) -> PathSolution {
    let warm = terms.is_some();
    solve(problem, start, options, terms.unwrap_or_else(|| AugmentedTerms::new(problem, 1.0)), warm)
}

/// [`solve_path_augmented`] with constraint instants from the start (zero multipliers, the
/// initial `rho` of the module documentation).
pub fn solve_path_augmented_with_instants(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions, instants: Vec<ConstraintInstant>) -> PathSolution {
    let mut terms = AugmentedTerms::new(problem, 1.0);
    for instant in instants {
        terms.add_instant(instant);
    }
    solve(problem, start, options, terms, false)
}

/// The outer loop from `terms`; `warm`: keep their `rho` (else set it from the start's violation).
fn solve(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions, mut terms: AugmentedTerms, warm: bool) -> PathSolution {
    let hard = problem.constraints.clone().unwrap_or_default();
    terms.pose_multipliers.resize(pose_constraint_count(problem), 0.0);
    let start = &initial_variables(problem, start)[..];
    let count = terms.constraint_count();
    let mut objective = AugmentedCost { problem, workspace: CostWorkspace::new(problem), terms };
    let mut values = vec![0.0; count];
    let initial = values_at(&mut objective, start, &mut values);
    if !warm {
        let squared_violation: f64 = values.iter().map(|g| g.max(0.0).powi(2)).sum();
        objective.terms.rho = (2.0 * options.initial_penalty_ratio * initial.dynamic.max(1e-12) / squared_violation.max(1e-2)).max(1e-8);
    }
    let initial_cost = values_at(&mut objective, start, &mut values);
    let bfgs_options = bfgs_options(options);
    let mut x = start.to_vec();
    let mut runs = Vec::new();
    let mut previous_measure = f64::INFINITY;
    // Stall detection: outer iterations since the measure last fell below 0.9 of its best.
    let (mut best_measure, mut stalled) = (f64::INFINITY, 0usize);
    loop {
        let warm = objective.terms.inverse_hessian.take();
        let (bfgs, inverse_hessian) = minimize_from(&mut objective, &x, &bfgs_options, warm);
        objective.terms.inverse_hessian = Some(inverse_hessian);
        x.clone_from(&bfgs.x);
        let run_converged = bfgs.status.converged();
        let rho = objective.terms.rho;
        runs.push(PenaltyRun { obstacle_weight: rho, augmented: true, bfgs });
        let cost = values_at(&mut objective, &x, &mut values);
        // Multiplier update and the measure V = max |min(-g, lambda / rho)|.
        let mut measure: f64 = 0.0;
        for (lambda, g) in objective.terms.multipliers.iter_mut().zip(&values) {
            *lambda = (*lambda + rho * g).max(0.0);
            measure = measure.max((-g).min(*lambda / rho).abs());
        }
        measure = measure.max(update_posture_multipliers(problem, &x, &mut objective.terms.pose_multipliers, rho));
        let mut report = report(problem, &values, &objective.terms, runs.len(), rho);
        let done = measure <= hard.tolerance && run_converged;
        if measure < 0.9 * best_measure {
            best_measure = measure;
            stalled = 0;
        } else {
            stalled += 1;
        }
        if done || runs.len() >= options.max_outer_iterations || stalled >= STALL_LIMIT {
            let worst = report.max_violation.iter().cloned().fold(0.0, f64::max);
            let worst_family = CONSTRAINT_FAMILIES[report.max_violation.iter().enumerate().fold(0, |b, (i, v)| if *v > report.max_violation[b] { i } else { b })];
            let reached = reached_postures(problem, &x);
            let poses_met = reached.as_ref().is_none_or(|r| r.within_tolerance);
            let converged = report.feasible && run_converged && done && poses_met;
            let message = if !poses_met {
                format!("the pose of a free boundary posture is not reached to its tolerance after {} outer iterations: {}", runs.len(), describe_pose_errors(reached.as_ref().unwrap()))
            } else if converged {
                format!("hard constraints met (augmented Lagrangian, {} outer iterations, largest violation {worst:.1e})", runs.len())
            } else if !report.feasible {
                format!("hard constraints not met after {} outer iterations: largest violation {worst:.3e} ({worst_family}) above the tolerance {:.0e}", runs.len(), hard.tolerance)
            } else {
                format!("constraints met but not converged after {} outer iterations (measure {measure:.2e}, last BFGS run: {})", runs.len(), runs.last().unwrap().bfgs.status.message())
            };
            // `total` with the multipliers the last run used would differ; report J_d + psi now.
            report.pair_evaluations = objective.workspace.pair_evaluations;
            report.evaluations = runs.iter().map(|r| r.bfgs.evaluations as u64).sum();
            x.truncate(problem.free_len());
            return PathSolution { free: x, cost, initial_cost, runs, converged, message, constraints: Some(report), terms: Some(objective.terms), postures: reached };
        }
        if measure > 0.25 * previous_measure {
            objective.terms.rho = (rho * 10.0).min(1e12);
        }
        previous_measure = measure;
    }
}

/// The boundary postures at the variables `x` and their reached pose errors (`None` without free
/// postures).
pub(crate) fn reached_postures(problem: &PlanningProblem, x: &[f64]) -> Option<BoundaryPostures> {
    if !problem.has_free_postures() {
        return None;
    }
    let [start, goal] = postures(problem, x);
    let mut pose_errors = [None, None];
    let mut within_tolerance = true;
    for (end, free) in problem.free_postures.iter().enumerate() {
        if let Some(boundary) = free {
            let (position, orientation) = reached_pose_error(&problem.model, boundary, if end == 0 { &start } else { &goal });
            within_tolerance &= position <= boundary.position_tolerance && orientation <= boundary.orientation_tolerance;
            pose_errors[end] = Some((position, orientation));
        }
    }
    Some(BoundaryPostures { start, goal, pose_errors, within_tolerance })
}

pub(crate) fn describe_pose_errors(postures: &BoundaryPostures) -> String {
    let parts: Vec<String> = ["start", "goal"].iter().zip(&postures.pose_errors).filter_map(|(name, e)| e.map(|(p, o)| format!("{name} {p:.2e} m, {o:.2e} rad"))).collect();
    parts.join("; ")
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::objective::cost::AugmentedTerms;
    use crate::objective::hard_constraints::evaluate_augmented;
    use crate::robot::model::park3r;
    use crate::problem::{ActuatorLimits, HardConstraints};
    use crate::path::spline::{initial_guess, BoundaryState};

    /// park3r between two rest postures, torque limits on and a 2.5 rad/s velocity limit on joint 1.
    pub(crate) fn problem() -> PlanningProblem {
        PlanningProblem::new(
            park3r(),
            vec![],
            BoundaryState::at_rest(vec![-1.0, -0.5, -0.5]),
            BoundaryState::at_rest(vec![1.0, 0.5, 0.5]),
            ActuatorLimits { torque: vec![1000.0, 1000.0, 200.0], velocity: vec![2.5, 12.0, 12.0], jerk: vec![1000.0; 3] },
            1.0,
            8,
            24,
        )
        .with_self_collision(vec![(0, 2)])
        .with_constraints(Some(HardConstraints { torque_limits: true, ..HardConstraints::default() }))
    }

    /// The exact gradient of the augmented Lagrangian at `x` against central differences (1e-5).
    fn assert_gradient_matches_central_differences(p: &PlanningProblem, x: &[f64], terms: &AugmentedTerms, case: &str) {
        let mut ws = CostWorkspace::new(p);
        let mut g = vec![0.0; x.len()];
        evaluate_augmented(p, x, terms, &mut ws, Some(&mut g), None);
        for i in 0..x.len() {
            let h = 1e-6;
            let mut xp = x.to_vec();
            xp[i] += h;
            let fp = evaluate_augmented(p, &xp, terms, &mut ws, None, None).total;
            xp[i] -= 2.0 * h;
            let fm = evaluate_augmented(p, &xp, terms, &mut ws, None, None).total;
            let fd = (fp - fm) / (2.0 * h);
            assert!((fd - g[i]).abs() <= 1e-5 * (1.0 + fd.abs()), "{case}, coefficient {i}: exact {} vs differences {fd}", g[i]);
        }
    }

    #[test]
    fn augmented_gradient_matches_central_differences() {
        // Torque limits below the gravity torques of joints 2 and 3, so that the torque terms
        // (their adjoint sweep) are active in the check.
        let mut p = problem();
        p.limits.torque = vec![1000.0, 150.0, 50.0];
        let x: Vec<f64> = initial_guess(p.space(), &p.start, &p.goal, p.samples()).iter().enumerate().map(|(i, v)| v + 0.05 * ((i * 7) as f64).sin()).collect();
        let count = constraints_per_sample(&p) * (p.samples() + 1);
        let terms = AugmentedTerms { multipliers: (0..count).map(|i| if i % 3 == 0 { 0.3 } else { 0.0 }).collect(), rho: 50.0, instants: Vec::new(), limit_instants: Vec::new(), inverse_hessian: None, pose_multipliers: Vec::new() };
        assert_gradient_matches_central_differences(&p, &x, &terms, "torque limits");
    }

    #[test]
    fn clearance_gradient_matches_central_differences() {
        // A box near the path and a 0.3 m margin: first apart from every link (Euclidean
        // clearances active), then where a link passes through it (overlaps active too).
        for (centre, overlapping) in [([0.7, 0.0, 0.9], false), ([0.7, 0.0, 0.55], true)] {
            let cube = crate::geometry::convex::ConvexBody::cuboid(&nalgebra::Isometry3::identity(), &nalgebra::Vector3::new(0.1, 0.1, 0.1), nalgebra::Point3::origin());
            let mut p = problem().with_constraints(Some(HardConstraints { clearance: 0.3, ..HardConstraints::default() }));
            p.obstacles = vec![crate::problem::Obstacle { name: "cube".into(), body: cube, pose: nalgebra::Isometry3::translation(centre[0], centre[1], centre[2]), robot_body: false }];
            let p = p.with_self_collision(vec![(0, 2)]);
            let x: Vec<f64> = initial_guess(p.space(), &p.start, &p.goal, p.samples()).iter().enumerate().map(|(i, v)| v + 0.05 * ((i * 7) as f64).sin()).collect();
            let count = constraints_per_sample(&p) * (p.samples() + 1);
            let terms = AugmentedTerms { multipliers: vec![0.5; count], rho: 50.0, instants: Vec::new(), limit_instants: Vec::new(), inverse_hessian: None, pose_multipliers: Vec::new() };
            let mut ws = CostWorkspace::new(&p);
            let mut values = vec![0.0; count];
            let value = evaluate_augmented(&p, &x, &terms, &mut ws, None, Some(&mut values));
            let per_sample = constraints_per_sample(&p);
            let obstacle_slots = 6 * p.dof()..6 * p.dof() + p.model.links.len();
            let active = values.chunks(per_sample).flat_map(|c| c[obstacle_slots.clone()].to_vec()).filter(|g| *g > -0.5 / 50.0).count();
            assert_eq!(value.obstacle > 0.0, overlapping, "centre {centre:?}: J_o {}", value.obstacle);
            assert!(active > 0, "centre {centre:?}: no active obstacle clearance");
            assert_gradient_matches_central_differences(&p, &x, &terms, &format!("centre {centre:?}"));
        }
    }

    #[test]
    fn self_collision_term_and_its_gradient() {
        // Link 3 folded back onto link 1 (q_3 near -2.7): the pair (link 1, link 3) overlaps.
        let make = |pairs: Vec<(usize, usize)>| PlanningProblem::new(
            park3r(),
            vec![],
            BoundaryState::at_rest(vec![0.0, 0.3, -2.95]),
            BoundaryState::at_rest(vec![0.5, 0.2, -2.9]),
            ActuatorLimits { torque: vec![1000.0; 3], velocity: vec![12.0; 3], jerk: vec![1000.0; 3] },
            1.0,
            6,
            12,
        )
        .with_self_collision(pairs);
        let (without, with) = (make(vec![]), make(vec![(0, 2)]));
        let x = initial_guess(with.space(), &with.start, &with.goal, with.samples());
        let mut ws = CostWorkspace::new(&with);
        assert_eq!(crate::objective::cost::evaluate(&without, &x, 1.0, &mut ws).obstacle, 0.0);
        let mut g = vec![0.0; x.len()];
        let value = crate::objective::cost::evaluate_with_gradient(&with, &x, 1.0, &mut ws, &mut g);
        assert!(value.obstacle > 1e-4, "J_o = {}", value.obstacle);
        for i in 0..x.len() {
            let h = 1e-7;
            let mut xp = x.clone();
            xp[i] += h;
            let fp = crate::objective::cost::evaluate(&with, &xp, 1.0, &mut ws).total;
            xp[i] -= 2.0 * h;
            let fm = crate::objective::cost::evaluate(&with, &xp, 1.0, &mut ws).total;
            let fd = (fp - fm) / (2.0 * h);
            assert!((fd - g[i]).abs() <= 1e-5 * (1.0 + fd.abs()), "coefficient {i}: exact {} vs differences {fd}", g[i]);
        }
    }
}
