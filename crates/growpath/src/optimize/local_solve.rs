//! One local optimum of one problem (one choice of seed points): the paper's penalty loop (12)
//! ([`super::penalty`]), or in the constrained mode the penalty loop as a warm start followed by
//! the constrained solver (`OptimizerOptions::constrained_solver`): the SQP ([`super::sqp`],
//! free boundary postures of pose goals included), or the augmented Lagrangian of the hard
//! constraints ([`super::augmented`]).

use crate::objective::cost::ConstraintInstant;
use crate::optimize::augmented::{solve_path_augmented, solve_path_augmented_with_instants};
use crate::optimize::bfgs::{BfgsOptions, LineSearchMethod};
use crate::optimize::penalty::{penalty_loop, penalty_loop_with};
use crate::optimize::solution::{bfgs_options, ConstrainedSolver, Method, OptimizerOptions, PathSolution};
use crate::optimize::sqp::{solve_path_sqp, solve_path_sqp_checked_with, WindowCheck};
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
/// constrained solver (`OptimizerOptions::constrained_solver`) from its optimum.
pub fn solve_path_warm_started(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions) -> PathSolution {
    solve_path_warm_started_with(problem, start, options, &|_| Vec::new(), None)
}

/// [`solve_path_warm_started`] whose augmented Lagrangian has, from its start, the constraint
/// instants `instants` gives for the penalty loop's optimum (`search::certify` places them where
/// that path cuts a corner between the samples); the SQP starts without them
/// ([`solve_path_sqp_warm_started`]) and adds those of `check` once its steps have become small
/// (`sqp::CHECK_DECREASE`).
pub fn solve_path_warm_started_with(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions, instants: &dyn Fn(&[f64]) -> Vec<ConstraintInstant>, check: Option<&WindowCheck>) -> PathSolution {
    if problem.constraints.is_some() && options.constrained_solver == ConstrainedSolver::Sqp {
        return solve_path_sqp_warm_started(problem, start, options, check);
    }
    if problem.constraints.is_some() && options.penalty_warm_start {
        // (Free boundary postures stay at their initial values, the IK solutions, here.)
        let mut unconstrained = problem.clone().with_constraints(None);
        unconstrained.free_postures = [None, None];
        let warm = solve_path_from(&unconstrained, start, options);
        let solution = solve_path_augmented_with_instants(problem, &warm.free, options, instants(&warm.free));
        let message = format!("{} (from the penalty loop's optimum: {})", solution.message, warm.message);
        return PathSolution { message, ..solution.continuing(warm) };
    }
    solve_path_from(problem, start, options)
}

/// The SQP of the constrained mode from `start`: with `penalty_warm_start`, first a short penalty
/// loop (12) without the hard constraints (its BFGS runs stopped at the relative decrease
/// [`SQP_WARM_START_DECREASE`] instead of `relative_decrease`, with the line search of
/// [`warm_start_bfgs_options`]), which moves the path out of the obstacles the way the paper's
/// method does (the seed points' growth distances), then the SQP from its end. From the
/// straight-line guess alone, the SQP's l1 merit stalled in the beam and pillar cells of
/// `benchmarks/cells` (the clearance of deeply overlapping polytopes has kinks) and found worse
/// optima in the shelf cells (+19 % and +22 % J_d).
fn solve_path_sqp_warm_started(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions, check: Option<&WindowCheck>) -> PathSolution {
    let sqp = |start: &[f64]| solve_path_sqp_checked_with(problem, start, options, None, check);
    if !options.penalty_warm_start {
        return sqp(start);
    }
    // (Free boundary postures stay at their initial values, the IK solutions, here; the SQP
    // frees them.)
    let mut unconstrained = problem.clone().with_constraints(None);
    unconstrained.free_postures = [None, None];
    let warm_options = OptimizerOptions { relative_decrease: SQP_WARM_START_DECREASE, ..*options };
    let warm = penalty_loop_with(&unconstrained, start, &warm_options, warm_start_bfgs_options(&warm_options));
    let solution = sqp(&warm.free);
    let message = format!("{} (from a short penalty loop: {})", solution.message, warm.message);
    PathSolution { message, ..solution.continuing(warm) }
}

/// The stop rule (11)'s `epsilon` in the SQP's warm start ([`solve_path_sqp_warm_started`]).
pub const SQP_WARM_START_DECREASE: f64 = 1e-3;

/// The Wolfe curvature constant `c2` of the warm start's line searches. Measured on the 12 cells
/// of `benchmarks/cells` and 6 of them with the goal as a tool pose (2026-12-22, one local solve
/// each against the line minima): with 0.1 J_d is the same or lower on 13 of the 18 and at most
/// +0.022 % higher on the others (panda_compartments 2.773 -> 1.575, panda_bins 1.1297 ->
/// 1.0707, the UR5 pillar's pose goal 0.7919 -> 0.5063), one solve 1.14x sooner (geometric mean
/// over 17, 0.70-1.6x; panda_compartments 2.2x). 0.9 was faster still but ended panda_shelves'
/// pose goal in another class (1.0094 -> 1.3736) and panda_wall's +0.07 %; 0.5 no better; line
/// minima to 1e-2 or 3e-2 instead lost ur5_pillar's optimum (and at 3e-2 panda_beam's).
pub const WARM_START_WOLFE_CURVATURE: f64 = 0.1;

/// The BFGS options of the SQP's warm start: with the `fast` method, its budgets but the strong
/// Wolfe line search (curvature [`WARM_START_WOLFE_CURVATURE`]) instead of the line minimum (the
/// `paper` method keeps its own). The warm start only has to bring the path out of the obstacles
/// to a relative decrease of 1e-3, and the SQP finishes the optimum; the line minimum (Brent to
/// 1e-3, 16-20 evaluations per line search) is what the paper's own loop needs to reach the
/// paper's optima ([`bfgs_options`]), not this one.
pub fn warm_start_bfgs_options(options: &OptimizerOptions) -> BfgsOptions {
    match options.method {
        Method::Fast => BfgsOptions { line_search: LineSearchMethod::StrongWolfe, wolfe_curvature: WARM_START_WOLFE_CURVATURE, ..bfgs_options(options) },
        Method::Paper => bfgs_options(options),
    }
}

/// Optimises the path of one problem from the free coefficients `start`: the paper's penalty
/// loop, or with hard constraints (`problem.constraints`) the augmented Lagrangian.
pub fn solve_path_from(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions) -> PathSolution {
    if problem.constraints.is_some() {
        return match options.constrained_solver {
            ConstrainedSolver::Augmented => solve_path_augmented(problem, start, options),
            ConstrainedSolver::Sqp => solve_path_sqp(problem, start, options),
        };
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

    #[test]
    fn the_sqps_warm_start_makes_wolfe_line_searches_in_fewer_evaluations_and_the_sqp_converges_from_it() {
        use crate::problem::{paper_example, HardConstraints};
        let p = paper_example(8, 40).with_constraints(Some(HardConstraints { clearance: 0.01, ..HardConstraints::default() }));
        let options = OptimizerOptions::default();
        let start = initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let unconstrained = p.clone().with_constraints(None);
        let warm_options = OptimizerOptions { relative_decrease: SQP_WARM_START_DECREASE, ..options };
        let wolfe = penalty_loop_with(&unconstrained, &start, &warm_options, warm_start_bfgs_options(&warm_options));
        let minima = penalty_loop(&unconstrained, &start, &warm_options);
        let evaluations = |s: &PathSolution| s.runs.iter().map(|r| r.bfgs.evaluations).sum::<usize>();
        assert!(evaluations(&wolfe) < evaluations(&minima), "warm start evaluations: Wolfe {}, line minima {}", evaluations(&wolfe), evaluations(&minima));
        let (from_wolfe, from_minima) = (solve_path_sqp(&p, &wolfe.free, &options), solve_path_sqp(&p, &minima.free, &options));
        assert!(from_wolfe.converged && from_minima.converged, "{} / {}", from_wolfe.message, from_minima.message);
        // Both end at a local optimum, not necessarily the same one (here 0.21979 against 0.21927:
        // the growth distance's kinks make the local solves chaotic); which start ends better is
        // measured over the cells (`WARM_START_WOLFE_CURVATURE`), not asserted on one problem.
        let (a, b) = (from_wolfe.cost.dynamic, from_minima.cost.dynamic);
        // `solve_path` runs this warm start: its first runs are those of `wolfe`, bit for bit.
        let solved = solve_path(&p, &options);
        assert!(solved.converged, "{}", solved.message);
        assert_eq!(solved.cost.dynamic.to_bits(), a.to_bits());
        let first: Vec<usize> = solved.runs[..wolfe.runs.len()].iter().map(|r| r.bfgs.evaluations).collect();
        assert_eq!(first, wolfe.runs.iter().map(|r| r.bfgs.evaluations).collect::<Vec<_>>());
        println!("warm start evaluations: Wolfe {}, line minima {}; J_d {a:.6} vs {b:.6}", evaluations(&wolfe), evaluations(&minima));
    }

    #[test]
    fn a_free_goal_posture_meets_the_pose_and_lowers_j_d() {
        use crate::problem::PoseBoundary;
        use crate::robot::inverse_kinematics::{frame_pose, PoseTarget};
        // A frame on the second link: its pose fixes joints 1 and 2 and leaves joint 3 to J_d.
        let fixed = problem();
        let offset = nalgebra::Isometry3::translation(0.2, 0.0, 0.1);
        let target = PoseTarget { link: 1, offset, pose: frame_pose(&fixed.model, 1, &offset, &fixed.goal.position) };
        let free = fixed.clone().with_free_postures([None, Some(PoseBoundary { target: target.clone(), position_tolerance: 1e-6, orientation_tolerance: 1e-6 })]);
        let options = OptimizerOptions::default();
        let (at_ik, chosen) = (solve_path(&fixed, &options), solve_path(&free, &options));
        assert!(at_ik.converged && chosen.converged, "{} / {}", at_ik.message, chosen.message);
        let postures = chosen.postures.clone().expect("the solved postures");
        assert!(postures.within_tolerance, "{postures:?}");
        let reached = frame_pose(&free.model, 1, &offset, &postures.goal);
        assert!((reached.translation.vector - target.pose.translation.vector).norm() <= 1e-6);
        assert!(reached.rotation.angle_to(&target.pose.rotation) <= 1e-6);
        assert_eq!(postures.start, free.start.position);
        assert!((postures.goal[2] - fixed.goal.position[2]).abs() > 1e-2, "joint 3 moved: {:?}", postures.goal);
        assert!(chosen.cost.dynamic < at_ik.cost.dynamic * (1.0 - 1e-3), "J_d free {} vs fixed {}", chosen.cost.dynamic, at_ik.cost.dynamic);
        // The path ends at the solved posture, at rest.
        let at = chosen.problem_at_postures(&free);
        let mut ws = CostWorkspace::new(&at);
        let traj = crate::objective::cost::sample_trajectory(&at, &chosen.free, &mut ws);
        let last = traj.position.last().unwrap();
        assert!(last.iter().zip(&postures.goal).all(|(a, b)| (a - b).abs() < 1e-12), "{last:?} vs {:?}", postures.goal);
        assert!(traj.velocity.last().unwrap().iter().all(|v| v.abs() < 1e-9));
        println!("J_d fixed at IK {:.6}, free {:.6}; goal {:?} -> {:?}", at_ik.cost.dynamic, chosen.cost.dynamic, fixed.goal.position, postures.goal);
        // The SQP answered (the default solver, free postures included), and the augmented
        // Lagrangian (the fallback) finds the same optimum.
        assert_eq!(chosen.constraints.as_ref().unwrap().solver, ConstrainedSolver::Sqp, "{}", chosen.message);
        let augmented = solve_path(&free, &OptimizerOptions { constrained_solver: ConstrainedSolver::Augmented, ..options });
        assert!(augmented.converged, "{}", augmented.message);
        assert_eq!(augmented.constraints.as_ref().unwrap().solver, ConstrainedSolver::Augmented);
        let (sqp, al) = (chosen.cost.dynamic, augmented.cost.dynamic);
        assert!((sqp - al).abs() <= 1e-3 * al, "J_d {sqp} (SQP) vs {al} (augmented Lagrangian)");
    }
}
