//! Hard constraints by trust-region sequential quadratic programming on the constraint Jacobians,
//! with an l1 penalty merit function: the method of TrajOpt (Schulman et al., "Motion planning
//! with sequential convex optimization and convex collision checking", IJRR 2014), here with the
//! paper's dynamic cost `J_d` (eq. (2)) instead of a path-length cost.
//!
//! The constraints are those of [`super::augmented`] (joint, velocity and torque limits and the
//! clearance margin at every sample, plus the certificate's constraint instants), in the same
//! scaled, tightened form `g_i(x) <= 0`. The merit function is the exact l1 penalty
//!
//! `phi(x) = J_d(x) + mu sum_i max(0, g_i(x))`,
//!
//! exact for `mu` above the largest multiplier. Each iteration linearises at `x`
//! ([`crate::objective::linearize::linearize`]): `J_d` with its exact gradient `g` and the
//! Gauss-Newton Hessian `H = 2 R^T R` of its residuals (torques, velocities and jerks over their
//! limits, each weighted by the root of its trapezoid weight; the torques' Jacobian rows take one
//! adjoint sweep of the dynamics each), and the near-active constraints with their gradient rows
//! (limits within 0.1 of binding, pairs within [`NEAR_CLEARANCE`] of the margin: one full GJK run
//! with its gradient each; of those, only the rows a step within the trust region can make active,
//! [`rows_trust`], the others proven far by bounds before their distance is computed). The convex
//! subproblem
//!
//! `min_d g^T d + 1/2 d^T H d + mu sum_j t_j  s.t.  g_j + G_j d <= t_j, t_j >= 0, |d|_inf <= Delta`
//!
//! (the linearised constraints with slacks, a box trust region) is a QP ([`super::qp`]: a dual
//! active-set method, Goldfarb and Idnani's with the l1 rows as bounded multipliers). Its
//! optimum predicts the merit's decrease; the step is kept when the true decrease is at least
//! [`ACCEPT_RATIO`] of it, and the trust region grows or shrinks with the ratio. When the
//! predicted decrease falls below [`STATIONARY`] (relative), the penalty is multiplied by
//! [`PENALTY_FACTOR`] if a constraint is still violated, else the solve has converged (as it has
//! at a feasible point whose trust region shrank below [`KINK_TRUST`]).
//!
//! Each iteration costs one linearisation (the trial point's: its values decide the ratio, and
//! when the step is kept its rows are the next model's), so evaluations = iterations + 1. A row
//! that no step in the trust box can violate is left out of the QP (exact: [`super::qp::solve_qp`]).
//!
//! Why this instead of the augmented Lagrangian: the augmented Lagrangian's outer loop solves a
//! BFGS problem to its stop rule for each multiplier update, tens of line searches of about 9
//! evaluations each, and the first from a BFGS matrix that knows nothing of `J_d`'s curvature;
//! here Gauss-Newton is that curvature from the first step, the constraints enter the step
//! through their Jacobians instead of through penalty terms BFGS must learn, and the QP (49 free
//! coefficients for the Panda cells, tens to a few hundred rows) costs milliseconds. Measured on
//! examples/panda_table.toml (hard limits, 1 cm margin, one local solve with the certificate's
//! rounds): 93 evaluations (54 of them the short penalty loop's) against the augmented
//! Lagrangian's 3302, J_d 1.16288 against 1.16289.
//!
//! Start: `local_solve` runs a short penalty loop (12) first (stop rule at 1e-3): from the
//! straight-line initial guess alone, the l1 merit stalled inside the beam and pillar of
//! `benchmarks/cells` (the clearance of deeply overlapping polytopes has kinks, and at a kink
//! the linearisation predicts a decrease no step achieves) and found worse optima in the shelf
//! cells (+19 %, +22 % J_d). Where the SQP still does not converge, the augmented Lagrangian
//! continues from its end ([`solve_path_sqp_with`]).
//!
//! Free boundary postures (tool-pose goals, `objective::pose_goal`): the variables are the free
//! coefficients and then the free postures, `d` spans both and the trust box bounds both. The
//! sampled rows and `J_d`'s residuals reach the postures through the boundary elimination of
//! eq. (6) (`objective::linearize`'s pull-back, exact); the six pose equalities `h = s e(q) = 0`
//! of each free posture are rows `h + G d <= t`, `-h - G d <= t'` with the exact Jacobian `G`
//! (`linearize::posture_rows`), so the merit's `mu sum max(0, g)` is `mu |h|` for them (the l1
//! exact penalty of an equality), and the postures' own joint limits (without sampled joint
//! limits) rows as well. Converged also needs each reached pose within its tolerances. The
//! pose map is curved where a step moves a posture along its self-motion, so two terms of
//! Nocedal and Wright's SQP (Numerical Optimization, 2nd ed., ch. 18) keep the convergence fast
//! there: the QP's Hessian carries the pose equalities' curvature in the Lagrangian,
//! `sum_k lambda_k d^2 h_k / dq^2` with the last QP's multipliers
//! (`pose_goal::with_pose_curvature`), and each trial point's postures get the second-order
//! correction back onto their poses (`pose_goal::correct_postures`, [`corrected_trial`]). Without
//! them a Panda pose goal's SQP crawled (each step removed about 40 % of the pose error, then,
//! with the correction alone, overshot along the self-motion by 3/4, the merit's ratio 0.26); over
//! the automatic searches of the six pose-goal cells they cut the SQP iterations from 2,878 to
//! 2,298, the best J_d the same or lower.
//!
//! The margin between the samples: `search::certify` passes a [`WindowCheck`] (its certificate),
//! which the SQP runs once its steps have become small ([`CHECK_DECREASE`]), going on with the
//! constraint windows it adds (rows: each at its window's instant of least clearance); where the
//! certificate of the converged path still finds a pair too close, `search::hold_margin::hold_margin`
//! adds windows and calls [`solve_path_sqp_with`] again, warm. With free postures the check
//! certifies the path at the postures reached (it was left out before, and nearly every pose-goal
//! solve then took that warm re-solve: panda_wall_pose's automatic search ran 30 SQP solves of
//! 415 iterations, 17 of 283 with the check).

use crate::objective::cost::{AugmentedTerms, CostValue, CostWorkspace};
use crate::objective::hard_constraints::evaluate_augmented;
use crate::objective::linearize::{free_row, linearize_within, posture_multipliers, posture_rows, ConstraintRow, Linearization, NearActive};
use crate::objective::limit_instants::{limit_instant_rows, row_joints, LimitPath};
use crate::objective::pose_goal::{correct_postures, evaluate_with_free_postures, initial_variables, pose_constraint_count, with_pose_curvature};
use crate::optimize::augmented::{describe_pose_errors, reached_postures, report, solve_path_augmented_with};
use crate::optimize::bfgs::{BfgsResult, BfgsStatus, LineSearchRecord};
use crate::optimize::qp::solve_qp;
use crate::optimize::solution::{ConstrainedSolver, OptimizerOptions, PathSolution, PenaltyRun};
use crate::problem::PlanningProblem;

/// Initial penalty `mu`, its factor and its largest value.
pub const INITIAL_PENALTY: f64 = 10.0;
pub const PENALTY_FACTOR: f64 = 10.0;
pub const MAX_PENALTY: f64 = 1e6;
/// Trust region (box half-width on the free coefficients, rad or m): initial, least, largest.
pub const INITIAL_TRUST: f64 = 0.1;
pub const MIN_TRUST: f64 = 1e-7;
pub const MAX_TRUST: f64 = 1.0;
/// A step is kept when the merit's true decrease is at least this fraction of the predicted one.
pub const ACCEPT_RATIO: f64 = 0.1;
/// The trust region doubles after a step at its bound with at least this ratio, and is
/// quartered after a ratio below [`SHRINK_RATIO`].
pub const EXPAND_RATIO: f64 = 0.75;
pub const SHRINK_RATIO: f64 = 0.25;
/// After a stationary point with a constraint violated, the penalty grows and the trust region
/// is widened to at least this.
pub const PENALTY_TRUST: f64 = 1e-3;
/// Stationary: the predicted decrease is below this times `1 + phi`.
pub const STATIONARY: f64 = 1e-9;
/// A point meeting every constraint is taken as converged once the trust region has shrunk
/// below this (rad or m), as well as at [`STATIONARY`]: the trust region shrinks only after
/// refused steps, and near the margin those come from kinks of the clearance constraints (a
/// window's instant of least clearance jumping between two local minima, two polytopes' closest
/// features changing) that no smaller step resolves. Measured on the Panda cells of
/// `benchmarks/cells`: from there the trust region was quartered down to [`MIN_TRUST`] over 15-25
/// more evaluations per run, each lowering J_d by about 1e-6 (relative); stopping here, the
/// SQP of a whole certified solve takes 16-35 evaluations instead of 39-108 and J_d moves by
/// -0.013 to +0.13 %.
pub const KINK_TRUST: f64 = 1e-3;
/// Pairs within this distance of the margin are linearised (m).
pub const NEAR_CLEARANCE: f64 = 0.05;
/// Limits within this (scaled) distance of binding are linearised.
pub const NEAR_LIMITS: f64 = 0.1;
/// QP iterations at most per solve.
pub const MAX_ITERATIONS: usize = 150;

/// Adds to `terms` the constraint windows a path needs for the margin between the samples
/// (`search::certify`: where its certificate finds a pair too close) and returns how many it
/// added; given the SQP's variables (the free coefficients, then any free postures).
pub type WindowCheck<'a> = dyn Fn(&[f64], &mut AugmentedTerms) -> usize + 'a;

/// At the first feasible point whose predicted decrease is below this (relative, as
/// [`STATIONARY`]), the SQP runs its [`WindowCheck`] (once per solve) and goes on with the
/// windows it adds, instead of converging first and being solved again with them: its last
/// iterations (each of a relative decrease below this) are then made with the windows in place.
pub const CHECK_DECREASE: f64 = 1e-4;

/// The SQP solve of one constrained problem from the free coefficients `start`.
pub fn solve_path_sqp(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions) -> PathSolution {
    solve_path_sqp_with(problem, start, options, None)
}

/// The largest trust region a linearisation made while the trust region is `trust` can be used
/// with: it becomes the model after a kept step, which at most doubles the region (to
/// [`MAX_TRUST`]), a penalty increase widens it to [`PENALTY_TRUST`], and every other update
/// shrinks it. Its rows are those that a step within this can make active
/// (`objective::linearize::linearize_within`); a wider region re-linearises (see `sqp_solve`).
fn rows_trust(trust: f64) -> f64 {
    (2.0 * trust).min(MAX_TRUST).max(PENALTY_TRUST)
}

/// [`linearize_within`] with the constraint instants of `terms`: the clearance instants', then
/// the limit instants' rows (`objective::limit_instants`).
fn linearize_terms(problem: &PlanningProblem, x: &[f64], terms: &AugmentedTerms, near: NearActive, trust: f64, ws: &mut CostWorkspace) -> Linearization {
    let mut lin = linearize_within(problem, x, &terms.instants, near, trust, ws);
    if !terms.limit_instants.is_empty() {
        let hard = problem.constraints.clone().unwrap_or_default();
        let rows = limit_instant_rows(&mut LimitPath { problem, full: &ws.full, dynamics: &mut ws.dynamics }, &hard, terms);
        for ((index, value, mut full_row), w) in rows.into_iter().zip(&terms.limit_instants) {
            lin.rows.push(ConstraintRow { index, value, gradient: free_row(problem, &mut full_row, row_joints(problem, w)) });
        }
    }
    if problem.has_free_postures() {
        lin.rows.extend(posture_rows(problem, x, near.limits, terms.constraint_count()));
    }
    lin
}

/// The trial point `x + d` of a QP step of size `step_size` (`|d|_inf`), its free postures moved
/// back onto their poses by the second-order correction (`pose_goal::correct_postures`) where
/// that correction is at most half the step: a larger one means the pose's linearisation is far
/// off (a singular posture), and the step is tried as it is.
fn corrected_trial(problem: &PlanningProblem, trial: Vec<f64>, step_size: f64) -> Vec<f64> {
    if !problem.has_free_postures() {
        return trial;
    }
    let mut corrected = trial.clone();
    correct_postures(problem, &mut corrected);
    let correction = corrected.iter().zip(&trial).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    if correction <= 0.5 * step_size { corrected } else { trial }
}

fn merit(lin: &Linearization, penalty: f64) -> f64 {
    lin.cost.dynamic + penalty * lin.violation()
}

/// [`solve_path_sqp`] continuing from `terms` (its penalty `rho` as `mu`, and its constraint
/// instants: the certificate's re-solve), or from [`INITIAL_PENALTY`] without instants. The
/// solution keeps its final terms (zero multipliers, `rho = mu`) for a re-solve.
///
/// Where the SQP does not converge (it crawls with a tiny trust region where a violated
/// clearance has a kink: two polytopes' closest features changing, or a window's instant of least
/// clearance jumping; seen on the paper's example with `clearance = 0`), the augmented Lagrangian
/// continues from its end ([`solve_path_augmented_with`], with the SQP's instants and the initial
/// `rho` of [`super::augmented`] at that point), and the solution says so.
pub fn solve_path_sqp_with(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions, terms: Option<AugmentedTerms>) -> PathSolution {
    solve_path_sqp_checked_with(problem, start, options, terms, None)
}

/// [`solve_path_sqp_with`] with the window check `check` (see [`CHECK_DECREASE`]).
pub fn solve_path_sqp_checked_with(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions, terms: Option<AugmentedTerms>, check: Option<&WindowCheck>) -> PathSolution {
    let (sqp, end) = sqp_solve(problem, start, terms, check);
    if sqp.converged {
        return sqp;
    }
    if let SqpEnd::Infeasible { violation } = end {
        if violation >= LOCALLY_INFEASIBLE {
            let message = format!("{}: locally infeasible (a stationary point of the l1 merit at the largest penalty, violated by more than {LOCALLY_INFEASIBLE:.0e}), the augmented Lagrangian not tried", sqp.message);
            return PathSolution { message, ..sqp };
        }
    }
    if !options.augmented_fallback {
        let message = format!("{}: the augmented Lagrangian not tried (no fallback asked for)", sqp.message);
        return PathSolution { message, ..sqp };
    }
    // With free postures, the augmented Lagrangian frees them again from where the SQP left them.
    let at_postures = sqp.problem_at_postures(problem);
    let problem: &PlanningProblem = &at_postures;
    let mut terms = sqp.terms.clone().expect("the SQP keeps its terms");
    let mut values = vec![0.0; terms.constraint_count()];
    let value = evaluate_augmented(problem, &sqp.free, &terms, &mut CostWorkspace::new(problem), None, Some(&mut values));
    let squared_violation: f64 = values.iter().map(|g| g.max(0.0).powi(2)).sum();
    terms.rho = (2.0 * options.initial_penalty_ratio * value.dynamic.max(1e-12) / squared_violation.max(1e-2)).max(1e-8);
    let augmented = solve_path_augmented_with(problem, &sqp.free, options, Some(terms));
    let message = format!("{} (after the SQP: {})", augmented.message, sqp.message);
    PathSolution { message, ..augmented.continuing(sqp) }
}

/// How [`sqp_solve`] ended where it did not converge.
#[derive(Clone, Copy, Debug, PartialEq)]
enum SqpEnd {
    /// Converged, or stopped for another reason (the iteration limit, a QP failure).
    Other,
    /// Stationary for the l1 merit at [`MAX_PENALTY`] with the constraints violated by `violation`
    /// (the largest scaled violation): a local minimiser of the violation, not a feasible point.
    Infeasible { violation: f64 },
}

/// The largest scaled violation at which an SQP that is stationary at [`MAX_PENALTY`] is handed
/// to the augmented Lagrangian; above it the solve stops there (see
/// [`solve_path_sqp_checked_with`]), cold or warm (a re-solve of `search::hold_margin::hold_margin`).
/// Measured on the 12 cells of benchmarks/cells (2026-12-22, against the previous build, one
/// constrained local solve and the automatic search of each): the same J_d, best J_d, classes and
/// optima on every cell; the automatic search 1.10x faster (geometric mean; panda_shelves 1.69x:
/// its refinement "shelf left side" (-1, +1, -1) ended the SQP at 0.145 and then spent about 2 s
/// of augmented Lagrangian to fail at 0.040; panda_bins 1.70x). Warm re-solves were left out at
/// first, as panda_compartments' local solve reached its optimum only through the augmented
/// Lagrangian after a warm SQP that ended so at 0.125; since the warm start's Wolfe line searches
/// (`optimize::local_solve::warm_start_bfgs_options`) that solve converges in the SQP (0.3 s, J_d
/// 1.575 instead of 1.654 after 5-8 s), and stopping warm re-solves too took its automatic search
/// from 40 to 4.6 s when it was measured (with the curvature 0.9 then; a refinement's hold round
/// had run the augmented Lagrangian for some 35 s), the same best optimum; the 11 other cells
/// gave the same best J_d, classes, optima and full solves. Why 3e-2 (it was 1e-2): the rescues
/// by the augmented Lagrangian seen end the SQP at 3.3e-3, 9.5e-3 and 1.1e-2 (the paper's example
/// at c = 1 mm and c = 0, combination local (3); the last one stopped at 1e-2 once the warm start
/// changed), the locally infeasible ends seen at 4.4e-2 and above (panda_compartments'
/// refinements and restarts 4.7e-2-0.14, panda_beam 0.41, panda_shelves 0.145); at 3e-2 the 12
/// cells and 6 pose-goal cells give the same searches as at 1e-2.
pub const LOCALLY_INFEASIBLE: f64 = 3e-2;

/// The SQP over the variables `x` (the free coefficients `start`, then the free postures from
/// the problem's boundary positions, `objective::pose_goal`): with free postures the pose
/// equalities and the postures' own joint limits are rows of every QP
/// (`linearize::posture_rows`), the trust region bounds the postures' steps as the
/// coefficients', and the window check is given the variables (it certifies the path at the
/// postures they hold).
fn sqp_solve(problem: &PlanningProblem, start: &[f64], terms: Option<AugmentedTerms>, mut check: Option<&WindowCheck>) -> (PathSolution, SqpEnd) {
    let hard = problem.constraints.clone().unwrap_or_default();
    let warm = terms.is_some();
    let mut terms = terms.unwrap_or_else(|| AugmentedTerms::new(problem, INITIAL_PENALTY));
    terms.multipliers.iter_mut().for_each(|m| *m = 0.0);
    terms.inverse_hessian = None;
    let mut penalty = if warm { terms.rho.max(INITIAL_PENALTY) } else { INITIAL_PENALTY };
    let near = NearActive { limits: NEAR_LIMITS, clearance: NEAR_CLEARANCE };
    let mut ws = CostWorkspace::new(problem);
    let mut x = initial_variables(problem, start);
    let mut trust = if warm { 0.1 * INITIAL_TRUST } else { INITIAL_TRUST };
    let mut lin = linearize_terms(problem, &x, &terms, near, rows_trust(trust), &mut ws);
    let mut evaluations = 1usize;
    let initial_cost = lin.cost;
    let mut runs: Vec<PenaltyRun> = Vec::new();
    let mut history: Vec<LineSearchRecord> = Vec::new();
    let mut round_evaluations = 1usize;
    let mut iterations = 0usize;
    let mut qp_iterations = 0u64;
    let mut failure: Option<String> = None;
    let mut infeasible = false;
    let mut converged = false;
    // The QP's last multipliers of the pose equalities (`objective::pose_goal::with_pose_curvature`).
    let mut pose_multipliers = vec![0.0; pose_constraint_count(problem)];
    let finish_round = |runs: &mut Vec<PenaltyRun>, history: &mut Vec<LineSearchRecord>, round_evaluations: &mut usize, x: &[f64], cost: CostValue, penalty: f64, status: BfgsStatus| {
        runs.push(PenaltyRun { obstacle_weight: penalty, augmented: true, bfgs: BfgsResult { x: x.to_vec(), cost, status, history: std::mem::take(history), evaluations: *round_evaluations } });
        *round_evaluations = 0;
    };
    loop {
        if iterations >= MAX_ITERATIONS {
            failure = Some(format!("iteration limit ({MAX_ITERATIONS}) reached"));
            break;
        }
        iterations += 1;
        if trust > lin.trust {
            // Not reached by the trust updates (`rows_trust`); kept so that the QP always has
            // every row its box needs.
            lin = linearize_terms(problem, &x, &terms, near, rows_trust(trust), &mut ws);
            evaluations += 1;
            round_evaluations += 1;
        }
        let phi = merit(&lin, penalty);
        let curved;
        let hessian = if problem.has_free_postures() && pose_multipliers.iter().any(|m| *m != 0.0) {
            curved = with_pose_curvature(problem, &x, &pose_multipliers, &lin.gauss_newton);
            &curved
        } else {
            &lin.gauss_newton
        };
        let Some(qp) = solve_qp(hessian, &lin.gradient, &lin.rows, penalty, trust) else {
            trust *= SHRINK_RATIO;
            if trust < MIN_TRUST {
                failure = Some("the QP solver failed at every trust region".to_string());
                break;
            }
            continue;
        };
        qp_iterations += qp.iterations as u64;
        if problem.has_free_postures() {
            pose_multipliers = posture_multipliers(problem, &lin.rows, &qp.multipliers, terms.constraint_count());
        }
        let predicted = penalty * lin.violation() - qp.objective;
        if predicted <= CHECK_DECREASE * (1.0 + phi.abs()) && lin.max_value() <= hard.tolerance {
            if let Some(windows) = check.take() {
                if windows(&x, &mut terms) > 0 {
                    trust = 0.1 * INITIAL_TRUST;
                    lin = linearize_terms(problem, &x, &terms, near, rows_trust(trust), &mut ws);
                    evaluations += 1;
                    round_evaluations += 1;
                    continue;
                }
            }
        }
        if predicted <= STATIONARY * (1.0 + phi.abs()) || trust < MIN_TRUST || (trust < KINK_TRUST && lin.max_value() <= hard.tolerance) {
            // Stationary for this penalty.
            let cost = CostValue { total: phi, ..lin.cost };
            if lin.max_value() <= hard.tolerance {
                finish_round(&mut runs, &mut history, &mut round_evaluations, &x, cost, penalty, BfgsStatus::Converged);
                converged = true;
                break;
            }
            finish_round(&mut runs, &mut history, &mut round_evaluations, &x, cost, penalty, BfgsStatus::Converged);
            if penalty >= MAX_PENALTY {
                failure = Some(format!("constraints violated at the largest penalty {MAX_PENALTY:.0e}"));
                infeasible = true;
                break;
            }
            penalty *= PENALTY_FACTOR;
            trust = trust.max(PENALTY_TRUST);
            continue;
        }
        let step_size = qp.step.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        let trial = corrected_trial(problem, x.iter().zip(&qp.step).map(|(a, d)| a + d).collect(), step_size);
        let next = linearize_terms(problem, &trial, &terms, near, rows_trust(trust), &mut ws);
        evaluations += 1;
        round_evaluations += 1;
        let actual = phi - merit(&next, penalty);
        let ratio = actual / predicted;
        if ratio >= ACCEPT_RATIO {
            x = trial;
            lin = next;
            history.push(LineSearchRecord { cost: CostValue { total: merit(&lin, penalty), ..lin.cost }, gradient_norm: lin.gradient.iter().map(|g| g * g).sum::<f64>().sqrt(), decrease: actual, step: step_size, evaluations: 1 });
            if ratio >= EXPAND_RATIO && step_size >= 0.5 * trust {
                trust = (2.0 * trust).min(MAX_TRUST);
            }
        }
        if ratio < SHRINK_RATIO {
            trust = SHRINK_RATIO * step_size.min(trust);
        }
    }
    if failure.is_some() {
        let cost = CostValue { total: merit(&lin, penalty), ..lin.cost };
        finish_round(&mut runs, &mut history, &mut round_evaluations, &x, cost, penalty, BfgsStatus::MaxLineSearches);
    }
    // The report from every constraint's value (the instants' after the samples').
    terms.rho = penalty;
    let mut values = vec![0.0; terms.constraint_count()];
    let value = evaluate_with_free_postures(problem, &x, &terms, &mut ws, None, Some(&mut values));
    let mut constraint_report = report(problem, &values, &terms, runs.len(), penalty);
    constraint_report.pair_evaluations = ws.pair_evaluations;
    constraint_report.evaluations = evaluations as u64;
    constraint_report.solver = ConstrainedSolver::Sqp;
    let reached = reached_postures(problem, &x);
    let poses_met = reached.as_ref().is_none_or(|r| r.within_tolerance);
    let converged = converged && constraint_report.feasible && poses_met;
    let worst = constraint_report.max_violation.iter().cloned().fold(0.0, f64::max);
    let message = match (&failure, converged) {
        (None, false) if !poses_met => format!("the pose of a free boundary posture is not reached to its tolerance by the SQP: {}", describe_pose_errors(reached.as_ref().unwrap())),
        (None, true) => format!("hard constraints met (SQP, {iterations} QP iterations, {evaluations} evaluations, {qp_iterations} QP solver iterations, penalty {penalty:.0e}, largest violation {worst:.1e})"),
        (Some(why), _) => format!("hard constraints not met by the SQP: {why} (largest violation {worst:.3e}, {iterations} QP iterations)"),
        (None, false) => format!("hard constraints not met by the SQP: largest violation {worst:.3e} above the tolerance {:.0e}", hard.tolerance),
    };
    let cost = CostValue { total: value.dynamic, dynamic: value.dynamic, obstacle: value.obstacle };
    x.truncate(problem.free_len());
    let end = if infeasible { SqpEnd::Infeasible { violation: worst } } else { SqpEnd::Other };
    (PathSolution { free: x, cost, initial_cost, runs, converged, message, constraints: Some(constraint_report), terms: Some(terms), postures: reached }, end)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{paper_example, HardConstraints};
    use crate::objective::linearize::ConstraintRow;
    use crate::search::certify::{certify, CertifyOptions};
    use crate::search::hold_margin::solve_path_certified;
    use nalgebra::DMatrix;

    #[test]
    fn paper_example_with_a_centimetre_margin_meets_every_constraint() {
        // The paper's example (global path's seeds), hard limits and a 1 cm margin: the SQP meets
        // every constraint at the samples, the margin is certified over [0, T] to within 0.1 mm,
        // and J_d is within 1 % of the augmented Lagrangian's, in far fewer evaluations.
        let p = paper_example(20, 100).with_constraints(Some(HardConstraints { clearance: 0.01, ..HardConstraints::default() }));
        let sqp = solve_path_certified(&p, &OptimizerOptions { constrained_solver: ConstrainedSolver::Sqp, ..OptimizerOptions::default() });
        let augmented = solve_path_certified(&p, &OptimizerOptions { constrained_solver: ConstrainedSolver::Augmented, ..OptimizerOptions::default() });
        let report = sqp.constraints.clone().unwrap();
        assert!(sqp.converged && report.feasible, "{}: {report:?}", sqp.message);
        assert!(report.max_violation.iter().all(|v| *v <= 0.0), "{report:?}");
        let certificate = certify(&p, &sqp.free, &CertifyOptions::for_problem(&p));
        assert!(certificate.certified && certificate.min_clearance >= 0.01 - 1e-4, "{certificate:?}");
        let (ours, theirs) = (sqp.cost.dynamic, augmented.cost.dynamic);
        assert!(augmented.converged, "{}", augmented.message);
        assert!(ours <= 1.01 * theirs, "J_d {ours} (SQP) vs {theirs} (augmented Lagrangian)");
        let evaluations = |s: &PathSolution| s.runs.iter().map(|r| r.bfgs.evaluations).sum::<usize>();
        assert!(evaluations(&sqp) * 4 < evaluations(&augmented), "evaluations {} (SQP) vs {} (augmented)", evaluations(&sqp), evaluations(&augmented));
    }

    #[test]
    fn the_window_check_runs_once_and_its_windows_are_held() {
        // A check that adds, for every pair, a window over the whole motion: called once (at the
        // first feasible point with small steps), and the solve goes on to meet those windows.
        use crate::objective::cost::ConstraintInstant;
        let p = paper_example(8, 40).with_constraints(Some(HardConstraints { clearance: 0.01, ..HardConstraints::default() }));
        let options = OptimizerOptions { constrained_solver: ConstrainedSolver::Sqp, ..OptimizerOptions::default() };
        let start = crate::path::spline::initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let calls = std::cell::Cell::new(0);
        let check = |_: &[f64], terms: &mut AugmentedTerms| {
            calls.set(calls.get() + 1);
            (0..p.body_pairs().len()).filter(|&pair| terms.add_instant(ConstraintInstant { start: 0.0, end: p.time(), pair })).count()
        };
        let solution = crate::optimize::local_solve::solve_path_warm_started_with(&p, &start, &options, &|_| Vec::new(), Some(&check));
        assert_eq!(calls.get(), 1);
        assert!(solution.converged, "{}", solution.message);
        let terms = solution.terms.clone().unwrap();
        assert_eq!(terms.instants.len(), p.body_pairs().len());
        let mut values = vec![0.0; terms.constraint_count()];
        evaluate_augmented(&p, &solution.free, &terms, &mut CostWorkspace::new(&p), None, Some(&mut values));
        let tolerance = p.constraints.as_ref().unwrap().tolerance;
        let instants = &values[values.len() - terms.instants.len()..];
        assert!(instants.iter().all(|g| *g <= tolerance), "{instants:?}");
        assert!(instants.iter().any(|g| *g > -0.01), "a window must bind: {instants:?}");
    }

    #[test]
    fn the_same_bits_on_every_run() {
        let p = paper_example(8, 40).with_constraints(Some(HardConstraints { clearance: 0.01, ..HardConstraints::default() }));
        let options = OptimizerOptions { constrained_solver: ConstrainedSolver::Sqp, ..OptimizerOptions::default() };
        let (one, two) = (solve_path_certified(&p, &options), solve_path_certified(&p, &options));
        assert_eq!(one.free, two.free);
        assert_eq!(one.cost, two.cost);
    }

    /// A 7-joint arm with the Panda's axes and offsets (z, y, z, -y, z, -y, z; boxes for links):
    /// one joint of self-motion at a pose goal.
    fn seven_joint_arm() -> crate::robot::model::RobotModel {
        use crate::robot::model::{Inertia, Joint, JointType, Link, RobotModel};
        use nalgebra::{Isometry3, Point3, Unit, Vector3};
        let placements = [(0.0, 0.0, 0.333), (0.0, 0.0, 0.0), (0.0, 0.0, 0.316), (0.0825, 0.0, 0.0), (-0.0825, 0.0, 0.384), (0.0, 0.0, 0.0), (0.088, 0.0, 0.0)];
        let axes = [Vector3::z(), Vector3::y(), Vector3::z(), -Vector3::y(), Vector3::z(), -Vector3::y(), Vector3::z()];
        let joints = placements.iter().zip(axes).enumerate().map(|(i, (&(x, y, z), axis))| Joint { name: format!("joint{}", i + 1), joint_type: JointType::Revolute, placement: Isometry3::translation(x, y, z), axis: Unit::new_normalize(axis), lower: -2.8, upper: 2.8 }).collect();
        let links = (0..7).map(|i| {
            let (size, centre) = (Vector3::new(0.08, 0.08, 0.15), Vector3::new(0.0, 0.0, 0.075));
            Link { name: format!("link{}", i + 1), inertia: Inertia::homogeneous_box(3.0 - 0.3 * i as f64, size, centre), bodies: vec![crate::geometry::convex::ConvexBody::cuboid(&Isometry3::translation(centre.x, centre.y, centre.z), &(size / 2.0), Point3::from(centre))] }
        }).collect();
        RobotModel { name: "seven".into(), joints, links, dependents: Vec::new(), gravity: Vector3::new(0.0, 0.0, -9.81) }
    }

    #[test]
    fn a_redundant_pose_goal_converges_in_few_iterations() {
        // The 7-joint arm from rest to a tool pose, its goal posture free along the self-motion:
        // with the second-order correction of the posture the SQP meets the pose and stops in 10
        // evaluations (without it, 51: each step removed about 40 % of the pose error).
        use crate::path::spline::BoundaryState;
        use crate::problem::{ActuatorLimits, PlanningProblem, PoseBoundary};
        use crate::robot::inverse_kinematics::{frame_pose, PoseTarget};
        let model = seven_joint_arm();
        let q_start = vec![0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8];
        let q_goal = vec![1.2, 0.3, -0.4, -1.5, 0.5, 1.9, 0.2];
        let offset = nalgebra::Isometry3::translation(0.0, 0.0, 0.2);
        let target = PoseTarget { link: 6, offset, pose: frame_pose(&model, 6, &offset, &q_goal) };
        // The IK start of the goal posture: off the goal along every joint (as an IK branch is).
        let guess: Vec<f64> = q_goal.iter().enumerate().map(|(j, q)| q + 0.05 * (j as f64 - 3.0)).collect();
        let limits = ActuatorLimits { torque: vec![87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0], velocity: vec![2.0; 7], jerk: vec![5000.0; 7] };
        let p = PlanningProblem::new(model, Vec::new(), BoundaryState::at_rest(q_start), BoundaryState::at_rest(guess), limits, 2.0, 6, 24)
            .with_constraints(Some(HardConstraints::default()))
            .with_free_postures([None, Some(PoseBoundary { target, position_tolerance: 1e-6, orientation_tolerance: 1e-6 })]);
        let solution = solve_path_sqp(&p, &crate::path::spline::initial_guess(p.space(), &p.start, &p.goal, p.samples()), &OptimizerOptions::default());
        assert!(solution.converged, "{}", solution.message);
        assert_eq!(solution.constraints.as_ref().unwrap().solver, ConstrainedSolver::Sqp);
        let (position, orientation) = solution.postures.as_ref().unwrap().pose_errors[1].unwrap();
        assert!(position <= 1e-6 && orientation <= 1e-6, "{position} m, {orientation} rad");
        let evaluations = solution.constraints.as_ref().unwrap().evaluations;
        assert!(evaluations <= 20, "{evaluations} evaluations: {}", solution.message);
    }

    #[test]
    fn a_free_goal_posture_is_solved_by_the_sqp_to_the_same_bits_on_one_and_two_threads() {
        // park3r with the goal a pose of a frame on its second link (joint 3 free on the pose's
        // manifold), velocity limits that bind: the SQP answers with the pose met to 1e-6 m and
        // rad, certified, and in pools of one and two threads with the same bits.
        use crate::problem::PoseBoundary;
        use crate::robot::inverse_kinematics::{frame_pose, PoseTarget};
        let fixed = crate::optimize::augmented::tests::problem();
        let offset = nalgebra::Isometry3::translation(0.2, 0.0, 0.1);
        let target = PoseTarget { link: 1, offset, pose: frame_pose(&fixed.model, 1, &offset, &fixed.goal.position) };
        let p = fixed.with_free_postures([None, Some(PoseBoundary { target: target.clone(), position_tolerance: 1e-6, orientation_tolerance: 1e-6 })]);
        let options = OptimizerOptions::default();
        let solve = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| solve_path_certified(&p, &options))
        };
        let (one, two) = (solve(1), solve(2));
        assert!(one.converged, "{}", one.message);
        assert_eq!(one.constraints.as_ref().unwrap().solver, ConstrainedSolver::Sqp, "{}", one.message);
        let postures = one.postures.clone().unwrap();
        let (position, orientation) = postures.pose_errors[1].unwrap();
        assert!(position <= 1e-6 && orientation <= 1e-6, "{postures:?}");
        let at = one.problem_at_postures(&p);
        assert!(certify(&at, &one.free, &CertifyOptions::for_problem(&at)).certified);
        assert_eq!((one.free, one.cost, one.postures), (two.free, two.cost, two.postures));
    }

    #[test]
    fn qp_meets_its_kkt_conditions_on_a_tiny_problem() {
        // min (d1 - 1)^2 + (d2 - 2)^2 (as g^T d + 1/2 d^T H d) s.t. d1 + d2 <= 1 (row value -1,
        // gradient (1, 1)), a large penalty and a wide trust region: d = (0, 1), multiplier 2.
        let hessian = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 2.0]);
        let gradient = [-2.0, -4.0];
        let rows = [ConstraintRow { index: 0, value: -1.0, gradient: vec![1.0, 1.0] }];
        let qp = solve_qp(&hessian, &gradient, &rows, 100.0, 10.0).unwrap();
        assert!((qp.step[0] - 0.0).abs() < 1e-6 && (qp.step[1] - 1.0).abs() < 1e-6, "{qp:?}");
        // Stationarity: g + H d + lambda G = 0; complementarity; feasibility.
        for i in 0..2 {
            let residual = gradient[i] + 2.0 * qp.step[i] + qp.multipliers[0] * rows[0].gradient[i];
            assert!(residual.abs() < 1e-6, "stationarity {i}: {residual}");
        }
        assert!((qp.multipliers[0] - 2.0).abs() < 1e-6, "{qp:?}");
        assert!(qp.slacks[0] < 1e-9);
        // A small penalty: the constraint is given up where its price exceeds mu = 1.
        let qp = solve_qp(&hessian, &gradient, &rows, 1.0, 10.0).unwrap();
        assert!((qp.multipliers[0] - 1.0).abs() < 1e-6 && qp.slacks[0] > 0.1, "{qp:?}");
        // The trust region binds: |d| <= 0.25.
        let qp = solve_qp(&hessian, &gradient, &[], 1.0, 0.25).unwrap();
        assert!(qp.step.iter().all(|d| (d - 0.25).abs() < 1e-6), "{qp:?}");
    }

    #[test]
    fn a_locally_infeasible_problem_stops_in_the_sqp() {
        // park3r's joint 2 needs about 177 N m against gravity at rest at the start: a 100 N m limit
        // is violated there whatever the path. The SQP ends stationary at the largest penalty with
        // the violation above LOCALLY_INFEASIBLE and says so; the augmented Lagrangian is not run.
        let mut p = crate::optimize::augmented::tests::problem();
        p.limits.torque[1] = 100.0;
        let start = crate::path::spline::initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let solution = solve_path_sqp(&p, &start, &OptimizerOptions::default());
        let report = solution.constraints.as_ref().unwrap();
        assert!(!solution.converged && solution.message.contains("locally infeasible"), "{}", solution.message);
        assert_eq!(report.solver, ConstrainedSolver::Sqp, "{}", solution.message);
        assert!(report.max_violation.iter().cloned().fold(0.0, f64::max) >= LOCALLY_INFEASIBLE, "{report:?}");
        // A warm re-solve from there (as `search::hold_margin::hold_margin` makes) stops so as well.
        let again = solve_path_sqp_with(&p, &solution.free, &OptimizerOptions::default(), solution.terms.clone());
        assert!(!again.converged && again.message.contains("locally infeasible"), "{}", again.message);
        assert_eq!(again.constraints.as_ref().unwrap().solver, ConstrainedSolver::Sqp, "{}", again.message);
    }

    #[test]
    fn without_the_fallback_a_slightly_infeasible_sqp_is_not_handed_to_the_augmented_lagrangian() {
        // A torque limit on park3r's joint 2 just under the ~177 N m it needs at rest at the
        // start: the SQP ends stationary at the largest penalty with a violation below
        // LOCALLY_INFEASIBLE, so by default the augmented Lagrangian continues; with
        // `augmented_fallback: false` (polish restarts, `search::automatic`) the SQP's result stands.
        let mut p = crate::optimize::augmented::tests::problem();
        let start = crate::path::spline::initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let mut ws = CostWorkspace::new(&p);
        let traj = crate::objective::cost::sample_trajectory(&p, &start, &mut ws);
        let at_rest = traj.torque[0][1].abs();
        p.limits.torque[1] = at_rest * (1.0 - 3e-3);
        let with = solve_path_sqp(&p, &start, &OptimizerOptions::default());
        let without = solve_path_sqp(&p, &start, &OptimizerOptions { augmented_fallback: false, ..OptimizerOptions::default() });
        assert!(!with.converged && !without.converged, "{} / {}", with.message, without.message);
        assert_eq!(with.constraints.as_ref().unwrap().solver, ConstrainedSolver::Augmented, "{}", with.message);
        assert_eq!(without.constraints.as_ref().unwrap().solver, ConstrainedSolver::Sqp, "{}", without.message);
        assert!(without.message.contains("the augmented Lagrangian not tried"), "{}", without.message);
        let worst = without.constraints.as_ref().unwrap().max_violation.iter().cloned().fold(0.0, f64::max);
        assert!(worst > 0.0 && worst < LOCALLY_INFEASIBLE, "largest violation {worst}");
    }
}
