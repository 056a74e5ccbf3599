//! One local optimum of one problem (one choice of seed points): the paper's penalty loop (12)
//! ([`super::penalty`]), or in the constrained mode the penalty loop as a warm start followed by
//! the augmented Lagrangian of the hard constraints ([`super::augmented`]).

use crate::objective::cost::ConstraintInstant;
use crate::optimize::augmented::{solve_path_augmented, solve_path_augmented_with_instants};
use crate::optimize::penalty::penalty_loop;
use crate::optimize::solution::{OptimizerOptions, PathSolution};
use crate::path::spline::initial_guess;
use crate::problem::PlanningProblem;

/// Optimises the path of one problem (one choice of seed points) from the paper's initial guess.
///
/// In the constrained mode with `penalty_warm_start`, the penalty loop (12) of the same problem
/// without the hard constraints runs first, and the augmented Lagrangian starts from its optimum
/// (whether or not that loop converged): the penalty loop pushes the path out of the obstacles
/// before the multipliers see any violation, and the augmented Lagrangian then only has to move
/// it to the margin and within the limits. The solution's runs are the penalty loop's followed by
/// the augmented Lagrangian's, and `initial_cost` is the penalty loop's.
pub fn solve_path(problem: &PlanningProblem, options: &OptimizerOptions) -> PathSolution {
    let start = initial_guess(problem.space(), &problem.start, &problem.goal, problem.samples());
    solve_path_warm_started(problem, &start, options)
}

/// [`solve_path`] from the free coefficients `start` instead of the initial guess: in the
/// constrained mode with `penalty_warm_start`, the penalty loop from `start` first, then the
/// augmented Lagrangian from its optimum.
pub fn solve_path_warm_started(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions) -> PathSolution {
    solve_path_warm_started_with(problem, start, options, &|_| Vec::new())
}

/// [`solve_path_warm_started`] whose augmented Lagrangian has, from its start, the constraint
/// instants `instants` gives for the penalty loop's optimum (`search::certify` places them where
/// that path cuts a corner between the samples).
pub fn solve_path_warm_started_with(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions, instants: &dyn Fn(&[f64]) -> Vec<ConstraintInstant>) -> PathSolution {
    if problem.constraints.is_some() && options.penalty_warm_start {
        let unconstrained = problem.clone().with_constraints(None);
        let warm = solve_path_from(&unconstrained, start, options);
        let mut solution = solve_path_augmented_with_instants(problem, &warm.free, options, instants(&warm.free));
        let mut runs = warm.runs;
        runs.append(&mut solution.runs);
        solution.runs = runs;
        solution.initial_cost = warm.initial_cost;
        solution.message = format!("{} (from the penalty loop's optimum: {})", solution.message, warm.message);
        return solution;
    }
    solve_path_from(problem, start, options)
}

/// Optimises the path of one problem from the free coefficients `start`: the paper's penalty
/// loop, or with hard constraints (`problem.constraints`) the augmented Lagrangian.
pub fn solve_path_from(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions) -> PathSolution {
    if problem.constraints.is_some() {
        return solve_path_augmented(problem, start, options);
    }
    penalty_loop(problem, start, options)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::cost::CostWorkspace;
    use crate::optimize::augmented::tests::problem;

    #[test]
    fn velocity_limit_is_met_exactly() {
        // The straight-line path needs |qd_1| up to 1.875 * 2 = 3.75 rad/s > 2.5: the limit binds.
        let p = problem();
        let solution = solve_path(&p, &OptimizerOptions::default());
        let report = solution.constraints.clone().unwrap();
        assert!(solution.converged, "{}", solution.message);
        assert!(report.feasible && report.max_violation.iter().all(|&v| v <= 0.0), "{report:?}");
        let mut ws = CostWorkspace::new(&p);
        let traj = crate::objective::cost::sample_trajectory(&p, &solution.free, &mut ws);
        let peak = traj.velocity.iter().map(|v| v[0].abs()).fold(0.0, f64::max);
        assert!(peak <= 2.5 && peak > 2.5 * (1.0 - 1e-4), "peak |qd_1| = {peak}");
    }
}
