//! The penalty loop (12) of Park (1997), section 4: minimise `J = J_d + w_o J_o` by BFGS; while
//! `J_o` exceeds its tolerance, multiply `w_o` and run BFGS again from the last optimum.

use crate::bfgs::{minimize, BfgsOptions, BfgsResult, BfgsStatus, LineSearchMethod, Objective};
use crate::cost::{evaluate, evaluate_with_gradient, finite_difference_gradient, CostValue, CostWorkspace};
use crate::problem::PlanningProblem;
use crate::spline::initial_guess;

/// How the gradient and the line search are done.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Exact gradient and a golden-section line search to a bracket of 1e-3.
    Fast,
    /// The paper's procedure: central finite differences with step `1e-10 ||C||` and golden section.
    Paper,
}

/// Settings of the whole optimisation of one path.
#[derive(Clone, Copy, Debug)]
pub struct OptimizerOptions {
    pub method: Method,
    /// `epsilon` of the stop rule (11).
    pub relative_decrease: f64,
    /// The loop stops once `J_o <= obstacle_tolerance` (m^2).
    pub obstacle_tolerance: f64,
    /// Factor applied to `w_o` after a BFGS run that left `J_o` above the tolerance.
    pub penalty_factor: f64,
    /// Initial `w_o` such that `w_o J_o = initial_penalty_ratio * J_d` at the initial guess.
    pub initial_penalty_ratio: f64,
    pub max_bfgs_runs: usize,
    /// Per BFGS run.
    pub max_line_searches: usize,
    /// Relative step of the finite differences of `Method::Paper`.
    pub finite_difference_step: f64,
    /// Outer iterations (multiplier updates) of the augmented Lagrangian of the constrained mode.
    pub max_outer_iterations: usize,
    /// Constrained mode, from the initial guess: run the penalty loop (12) first (without the
    /// hard constraints) and start the augmented Lagrangian from its optimum.
    pub penalty_warm_start: bool,
}

impl Default for OptimizerOptions {
    fn default() -> Self {
        OptimizerOptions {
            method: Method::Fast,
            relative_decrease: 1e-12,
            obstacle_tolerance: 1e-5,
            penalty_factor: 100.0,
            initial_penalty_ratio: 100.0,
            max_bfgs_runs: 8,
            max_line_searches: 2000,
            finite_difference_step: 1e-10,
            max_outer_iterations: 40,
            penalty_warm_start: true,
        }
    }
}

/// One BFGS run of the penalty loop.
#[derive(Clone, Debug)]
pub struct PenaltyRun {
    /// `w_o` during a penalty run, `rho` during an augmented-Lagrangian run.
    pub obstacle_weight: f64,
    /// Whether this run minimised the augmented Lagrangian of the hard constraints.
    pub augmented: bool,
    pub bfgs: BfgsResult,
}

/// An optimised path and how it was found (cf. scipy's `OptimizeResult`).
#[derive(Clone, Debug)]
pub struct PathSolution {
    /// Free coefficients `C_i1..C_i,k-1`, joint-major.
    pub free: Vec<f64>,
    /// `J_d` and `J_o` at the solution (`total` with the last `w_o`).
    pub cost: CostValue,
    /// Cost at the initial guess, with the initial `w_o`.
    pub initial_cost: CostValue,
    pub runs: Vec<PenaltyRun>,
    /// `J_o <= obstacle_tolerance` and the last BFGS run met its stop rule.
    pub converged: bool,
    pub message: String,
    /// Hard-constraint report of the constrained mode (`None` in the paper's penalty mode).
    pub constraints: Option<crate::augmented::ConstraintReport>,
}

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

/// BFGS settings of a method. Both search along each BFGS direction for the line minimum (the
/// paper's way): `paper` by golden section to a bracket of 1e-8, `fast` by Brent's method (the
/// same bracketing, then parabolic steps) to 1e-3, which with its exact gradient needs far fewer
/// evaluations (about 9 per line search against golden section's 20 at the same tolerance). A line
/// search that merely meets the Wolfe conditions, or a line minimum located only to 1e-2, leads on
/// the paper's example to other local optima: the growth distance has kinks where a body's active
/// facet changes.
pub(crate) fn bfgs_options(options: &OptimizerOptions) -> BfgsOptions {
    let (line_search, golden_section_tolerance, max_line_search_evaluations) = match options.method {
        Method::Fast => (LineSearchMethod::Brent, 1e-3, 40),
        Method::Paper => (LineSearchMethod::GoldenSection, 1e-8, 200),
    };
    BfgsOptions {
        line_search,
        relative_decrease: options.relative_decrease,
        max_line_searches: options.max_line_searches,
        max_line_search_evaluations,
        golden_section_tolerance,
        ..BfgsOptions::default()
    }
}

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
    if problem.constraints.is_some() && options.penalty_warm_start {
        let unconstrained = problem.clone().with_constraints(None);
        let warm = solve_path_from(&unconstrained, &start, options);
        let mut solution = crate::augmented::solve_path_augmented(problem, &warm.free, options);
        let mut runs = warm.runs;
        runs.append(&mut solution.runs);
        solution.runs = runs;
        solution.initial_cost = warm.initial_cost;
        solution.message = format!("{} (from the penalty loop's optimum: {})", solution.message, warm.message);
        return solution;
    }
    solve_path_from(problem, &start, options)
}

/// Optimises the path of one problem from the free coefficients `start`: the paper's penalty
/// loop, or with hard constraints (`problem.constraints`) the augmented Lagrangian of `augmented`.
pub fn solve_path_from(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions) -> PathSolution {
    if problem.constraints.is_some() {
        return crate::augmented::solve_path_augmented(problem, start, options);
    }
    let mut objective = PenalisedCost { problem, workspace: CostWorkspace::new(problem), obstacle_weight: 0.0, method: options.method, finite_difference_step: options.finite_difference_step };
    let unweighted = evaluate(problem, start, 0.0, &mut objective.workspace);
    objective.obstacle_weight = initial_obstacle_weight(&unweighted, options);
    let initial_cost = CostValue { total: unweighted.dynamic + objective.obstacle_weight * unweighted.obstacle, ..unweighted };
    let bfgs_options = bfgs_options(options);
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
            return PathSolution { free: x, cost, initial_cost, runs, converged: run_converged, message, constraints: None };
        }
        if runs.len() >= options.max_bfgs_runs {
            let message = format!("J_o = {:.3e} still above the tolerance {:.1e} after {} BFGS runs", cost.obstacle, options.obstacle_tolerance, runs.len());
            return PathSolution { free: x, cost, initial_cost, runs, converged: false, message, constraints: None };
        }
        objective.obstacle_weight *= options.penalty_factor;
    }
}
