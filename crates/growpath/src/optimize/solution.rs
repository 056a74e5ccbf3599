//! What the optimisation of one path is asked and what it returns: the method, the settings of
//! the penalty loop (12) and of the augmented Lagrangian, and the solution with its diagnostics
//! (cf. scipy's `OptimizeResult`). Shared by [`super::penalty`], [`super::augmented`] and
//! [`super::local_solve`].

use crate::objective::cost::CostValue;
use crate::optimize::bfgs::{BfgsOptions, BfgsResult, LineSearchMethod};

/// How the gradient and the line search are done.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Exact gradient and a golden-section line search to a bracket of 1e-3.
    Fast,
    /// The paper's procedure: central finite differences with step `1e-10 ||C||` and golden section.
    Paper,
}

/// The solver of the constrained mode's hard constraints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConstrainedSolver {
    /// The penalty loop (12) as a warm start, then the augmented Lagrangian over BFGS ([`super::augmented`]).
    Augmented,
    /// Trust-region sequential quadratic programming with an l1 merit function ([`super::sqp`]).
    Sqp,
}

impl ConstrainedSolver {
    /// The solver of a problem file's `optimizer.constrained_solver` value.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "augmented" => Some(ConstrainedSolver::Augmented),
            "sqp" => Some(ConstrainedSolver::Sqp),
            _ => None,
        }
    }

    /// The name of a problem file's `optimizer.constrained_solver` (and of results.json's
    /// `constraints.solver`).
    pub fn name(self) -> &'static str {
        match self {
            ConstrainedSolver::Augmented => "augmented",
            ConstrainedSolver::Sqp => "sqp",
        }
    }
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
    /// The solver of the hard constraints (constrained mode only).
    pub constrained_solver: ConstrainedSolver,
    /// Where the SQP does not converge, the augmented Lagrangian continues from its end
    /// (`optimize::sqp::solve_path_sqp_with`); `false`: the solve ends with the SQP's result.
    pub augmented_fallback: bool,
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
            constrained_solver: ConstrainedSolver::Sqp,
            augmented_fallback: true,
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
    pub constraints: Option<ConstraintReport>,
    /// The augmented Lagrangian's final multipliers, `rho`, constraint instants and BFGS state
    /// (constrained mode), from which a re-solve continues.
    pub terms: Option<crate::objective::cost::AugmentedTerms>,
    /// The boundary postures the path ends at, when a posture was free (`objective::pose_goal`).
    pub postures: Option<BoundaryPostures>,
}

impl PathSolution {
    /// This solution as the continuation of `earlier` (a warm start, or an earlier round of the
    /// same solve): `earlier`'s runs first, its initial cost, and its constraint counts
    /// (evaluations, pair evaluations, outer iterations) added to this one's.
    pub fn continuing(mut self, earlier: PathSolution) -> Self {
        let mut runs = earlier.runs;
        runs.append(&mut self.runs);
        self.runs = runs;
        self.initial_cost = earlier.initial_cost;
        if let (Some(before), Some(after)) = (&earlier.constraints, &mut self.constraints) {
            after.pair_evaluations += before.pair_evaluations;
            after.evaluations += before.evaluations;
            after.outer_iterations += before.outer_iterations;
        }
        self
    }

    /// How far the solution is from what its problem requires, the measure that ranks the
    /// candidates of a search in which none converged: in the constrained mode the largest
    /// violation of any constraint family, each scaled by its limit or margin (the one number
    /// the solver drives below its tolerance, comparable across families), in the paper's
    /// penalty mode `J_o` (its obstacle term, zero exactly when no body pair overlaps at a sample).
    pub fn violation(&self) -> f64 {
        match &self.constraints {
            Some(report) => report.max_violation.iter().cloned().fold(0.0, f64::max),
            None => self.cost.obstacle,
        }
    }

    /// Whether this solution violates less than `other` ([`Self::violation`]; on a tie, the
    /// smaller `J_d`, as among converged paths).
    pub fn violates_less_than(&self, other: &PathSolution) -> bool {
        self.violation().total_cmp(&other.violation()).then(self.cost.dynamic.total_cmp(&other.cost.dynamic)).is_lt()
    }

    /// The problem whose boundary positions are this path's: `problem` itself, or with free
    /// postures a copy at the solved postures (what sampling or certifying the path needs).
    pub fn problem_at_postures<'a>(&self, problem: &'a crate::problem::PlanningProblem) -> std::borrow::Cow<'a, crate::problem::PlanningProblem> {
        match &self.postures {
            Some(p) => std::borrow::Cow::Owned(problem.at_postures(&p.start, &p.goal)),
            None => std::borrow::Cow::Borrowed(problem),
        }
    }
}

/// The boundary postures of a solve with free postures, and how well they meet their poses.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundaryPostures {
    /// `theta(0)` and `theta(T)` of the path (a fixed one is the problem's).
    pub start: Vec<f64>,
    pub goal: Vec<f64>,
    /// `(|e_pos| m, |e_rot| rad)` of each free posture's frame (`[start, goal]`; `None`: fixed).
    pub pose_errors: [Option<(f64, f64)>; 2],
    /// Every free posture's errors within its tolerances.
    pub within_tolerance: bool,
}

/// How well a path meets the hard constraints.
#[derive(Clone, Debug, PartialEq)]
pub struct ConstraintReport {
    /// Largest violation `max(0, g_i)` of the original (untightened, scaled) constraints of each
    /// family of `CONSTRAINT_FAMILIES`, over all samples.
    pub max_violation: [f64; 4],
    /// All of them within the tolerance.
    pub feasible: bool,
    /// Smallest clearance (Euclidean distance, or minus the penetration) over the samples and the
    /// obstacle pairs (m) (only pairs the ball bound cannot clear are evaluated; infinite if there
    /// are no pairs).
    pub min_clearance: f64,
    /// The same over the self pairs (their margin is `HardConstraints::self_clearance`).
    pub min_self_clearance: f64,
    /// Outer iterations (BFGS runs) and the final penalty `rho`.
    pub outer_iterations: usize,
    pub rho: f64,
    /// Constraint instants between the samples (`cost::ConstraintInstant`, added by the certificate).
    pub instants: usize,
    /// Limit windows between the samples (`terms::LimitInstant`, added by `search::limits`).
    pub limit_instants: usize,
    /// Exact pair evaluations (GJK runs) and cost evaluations of the augmented Lagrangian.
    pub pair_evaluations: u64,
    pub evaluations: u64,
    /// The solver whose answer this is (the augmented Lagrangian where it continued after the SQP).
    pub solver: ConstrainedSolver,
}

/// BFGS settings of a method. Both search along each BFGS direction for the line minimum (the
/// paper's way): `paper` by golden section to a bracket of 1e-8, `fast` by Brent's method (the
/// same bracketing, then parabolic steps) to 1e-3, which with its exact gradient needs far fewer
/// evaluations (about 9 per line search against golden section's 20 at the same tolerance). A line
/// search that merely meets the Wolfe conditions, or a line minimum located only to 1e-2, leads on
/// the paper's example to other local optima: the growth distance has kinks where a body's active
/// facet changes.
pub fn bfgs_options(options: &OptimizerOptions) -> BfgsOptions {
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
