//! The penalty loop (12) of Park (1997), section 4: minimise `J = J_d + w_o J_o` by BFGS; while
//! `J_o` exceeds its tolerance, multiply `w_o` and run BFGS again from the last optimum.

use crate::objective::cost::{evaluate, evaluate_with_gradient, finite_difference_gradient, CostValue, CostWorkspace};
use crate::optimize::bfgs::{minimize, BfgsOptions, BfgsStatus, Objective};
use crate::optimize::solution::{bfgs_options, Method, OptimizerOptions, PathSolution, PenaltyRun};
use crate::problem::PlanningProblem;

/// Relative steps of the central differences `fast` falls back on, one after the other, when BFGS
/// stalls at a kink ([`Objective::kink_gradient`]). A step must reach across the kink, which the
/// line searches located only to their tolerance: on the paper's local (2) path 1e-10 and 1e-7
/// stall where 1e-5 goes on to the paper's optimum.
const KINK_STEPS: [f64; 3] = [1e-7, 1e-5, 1e-3];

/// The objective `J` of one problem with a fixed `w_o`, for BFGS.
struct PenalisedCost<'a> {
    problem: &'a PlanningProblem,
    workspace: CostWorkspace,
    obstacle_weight: f64,
    method: Method,
    finite_difference_step: f64,
}

impl Objective for PenalisedCost<'_> {
    fn value(&mut self, x: &[f64]) -> f64 {
        evaluate(self.problem, x, self.obstacle_weight, &mut self.workspace).total
    }

    fn value_and_gradient(&mut self, x: &[f64], gradient: &mut [f64]) -> CostValue {
        match self.method {
            Method::Fast => evaluate_with_gradient(self.problem, x, self.obstacle_weight, &mut self.workspace, gradient),
            Method::Paper => finite_difference_gradient(self.problem, x, self.obstacle_weight, self.finite_difference_step, &mut self.workspace, gradient),
        }
    }

    fn kink_gradient(&mut self, x: &[f64], gradient: &mut [f64], attempt: usize) -> Option<CostValue> {
        let step = *KINK_STEPS.get(attempt).filter(|_| self.method == Method::Fast)?;
        Some(finite_difference_gradient(self.problem, x, self.obstacle_weight, step, &mut self.workspace, gradient))
    }
}

/// The initial `w_o` of the paper: `w_o J_o = ratio J_d` at the initial guess. When the initial
/// guess is collision-free (`J_o = 0`) the same ratio is applied to a violation of the size of the
/// tolerance, `w_o = ratio J_d / obstacle_tolerance`.
fn initial_obstacle_weight(initial: &CostValue, options: &OptimizerOptions) -> f64 {
    let reference = if initial.obstacle > 0.0 { initial.obstacle } else { options.obstacle_tolerance };
    (options.initial_penalty_ratio * initial.dynamic / reference).max(f64::MIN_POSITIVE)
}

/// The penalty loop (12) from the free coefficients `start` (the problem's hard constraints, if
/// any, are not looked at: see [`crate::optimize::local_solve`]).
pub fn penalty_loop(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions) -> PathSolution {
    penalty_loop_with(problem, start, options, bfgs_options(options))
}

/// [`penalty_loop`] whose BFGS runs use `bfgs_options` (their line search, stop rule and
/// budgets) instead of those `options` imply.
pub fn penalty_loop_with(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions, bfgs_options: BfgsOptions) -> PathSolution {
    let mut objective = PenalisedCost { problem, workspace: CostWorkspace::new(problem), obstacle_weight: 0.0, method: options.method, finite_difference_step: options.finite_difference_step };
    let unweighted = evaluate(problem, start, 0.0, &mut objective.workspace);
    objective.obstacle_weight = initial_obstacle_weight(&unweighted, options);
    let initial_cost = CostValue { total: unweighted.dynamic + objective.obstacle_weight * unweighted.obstacle, ..unweighted };
    let mut x = start.to_vec();
    let mut runs = Vec::new();
    loop {
        let bfgs = minimize(&mut objective, &x, &bfgs_options);
        x.clone_from(&bfgs.x);
        let cost = bfgs.cost;
        let run_converged = bfgs.status.converged();
        runs.push(PenaltyRun { obstacle_weight: objective.obstacle_weight, augmented: false, bfgs });
        if cost.obstacle <= options.obstacle_tolerance {
            let status = runs.last().unwrap().bfgs.status;
            let message = match (status, run_converged) {
                (BfgsStatus::Converged, _) => "J_o within tolerance (penalty loop (12))".to_string(),
                (_, true) => format!("J_o within tolerance (penalty loop (12)); last BFGS run: {}", status.message()),
                (_, false) => format!("J_o within tolerance, but the last BFGS run stopped early: {}", status.message()),
            };
            return PathSolution { free: x, cost, initial_cost, runs, converged: run_converged, message, constraints: None, terms: None, postures: None };
        }
        if runs.len() >= options.max_bfgs_runs {
            let message = format!("J_o = {:.3e} still above the tolerance {:.1e} after {} BFGS runs", cost.obstacle, options.obstacle_tolerance, runs.len());
            return PathSolution { free: x, cost, initial_cost, runs, converged: false, message, constraints: None, terms: None, postures: None };
        }
        objective.obstacle_weight *= options.penalty_factor;
    }
}
