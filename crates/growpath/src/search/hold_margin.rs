//! The local solve that holds the clearance margin at every instant of `[0, T]`: constraint
//! windows placed up front where the penalty loop's optimum cuts a corner between the samples,
//! the certificate of `search::certify` run inside the SQP and after the solve, and warm
//! re-solves with the windows it finds (and the limit windows of `search::limits`) until the
//! path is certified.

use crate::objective::cost::{AugmentedTerms, ConstraintInstant};
use crate::objective::pose_goal::problem_at_variables;
use crate::optimize::augmented::solve_path_augmented_with;
use crate::optimize::local_solve::{solve_path_from, solve_path_warm_started_with};
use crate::optimize::solution::{ConstrainedSolver, OptimizerOptions, PathSolution};
use crate::optimize::sqp::solve_path_sqp_with;
use crate::path::spline::initial_guess;
use crate::problem::PlanningProblem;
use crate::search::certify::{certify, Certificate, CertifyOptions, Violation};
use crate::search::limits::{add_limit_instants, certify_limits, hold_limits_options, LimitCertificate, LimitOptions};

/// Re-solves of [`solve_path_certified`] with added constraint instants, at most.
pub const MAX_INSTANT_ROUNDS: usize = 8;

/// A local solve whose clearance margin holds at every instant of `[0, T]`, not only at the
/// samples: [`crate::optimize::local_solve::solve_path`] (its augmented Lagrangian starting with the
/// windows of [`windows_up_front`]), then (constrained mode) while the certificate finds a pair closer than
/// `HardConstraints::certified_margin` between the samples, a constraint instant
/// (`objective::cost::ConstraintInstant`: the least clearance of that pair over the sampling
/// interval and its neighbours) for each, and the augmented Lagrangian again, warm (multipliers,
/// `rho`, earlier instants and the BFGS matrix kept), up to [`MAX_INSTANT_ROUNDS`] times. The
/// sampled constraints hold the margin at the samples; between them the path may cut a corner
/// (near contact the clearance of two polytopes has sharp minima, an edge passing an edge), and
/// each instant holds the deepest cut of one pair wherever it moves within its window. With the
/// SQP (`optimize::sqp`), the certificate also runs once inside the first solve, when its steps
/// have become small (`sqp::CHECK_DECREASE`), and the solve goes on with the windows it adds: on the
/// Panda cells of `benchmarks/cells` the path is then certified after one SQP run (two on
/// panda_shelves) instead of 2-5. The paper's penalty mode is [`solve_path`] unchanged. The runs
/// are the first solve's, then each re-solve's.
pub fn solve_path_certified(problem: &PlanningProblem, options: &OptimizerOptions) -> PathSolution {
    let start = initial_guess(problem.space(), &problem.start, &problem.goal, problem.samples());
    solve_path_certified_warm_started(problem, &start, options)
}

/// [`solve_path_certified`] from the free coefficients `start`: the penalty loop from there
/// (`optimize::local_solve::solve_path_warm_started`), the augmented Lagrangian with the
/// constraint windows of [`windows_up_front`] from its start, and then [`hold_margin`].
pub fn solve_path_certified_warm_started(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions) -> PathSolution {
    hold_margin(problem, first_solve(problem, start, options), options)
}

/// The solve before [`hold_margin`]'s rounds: from `start`, with the windows of
/// [`windows_up_front`] and the SQP's [`window_check`].
fn first_solve(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions) -> PathSolution {
    solve_path_warm_started_with(problem, start, options, &|warm| windows_up_front(problem, warm), Some(&window_check(problem)))
}

/// The SQP's window check (`optimize::sqp::WindowCheck`): the windows of the certificate and the
/// limit certificate of the path at the variables (with free postures, the path at the postures
/// the solve has reached, as `hold_margin`'s).
fn window_check(problem: &PlanningProblem) -> impl Fn(&[f64], &mut AugmentedTerms) -> usize + '_ {
    move |x: &[f64], terms: &mut AugmentedTerms| {
        let at = problem_at_variables(problem, x);
        let free = &x[..problem.free_len()];
        add_windows(&at, &certify(&at, free, &hold_margin_certificate(&at)), terms) + add_limit_instants(&at, &certify_limits(&at, free, &hold_limits_options()), terms)
    }
}

/// [`solve_path_certified`] from the free coefficients `start` ([`solve_path_from`]).
pub fn solve_path_certified_from(problem: &PlanningProblem, start: &[f64], options: &OptimizerOptions) -> PathSolution {
    hold_margin(problem, solve_path_from(problem, start, options), options)
}

/// How much deeper than at its samples a sampling interval's least clearance must be for a
/// constraint window to be placed there before the first augmented solve (m).
pub const CORNER_CUT: f64 = 1e-4;
/// At most this many windows are placed before the first augmented solve (the deepest cuts).
pub const MAX_WINDOWS_UP_FRONT: usize = 16;

/// Constraint windows for the augmented Lagrangian's start `free` (the penalty loop's optimum):
/// where the certificate finds a pair below the margin between the samples and deeper than at
/// them (by [`CORNER_CUT`]): a corner the sampled constraints alone would let the path cut.
pub fn windows_up_front(problem: &PlanningProblem, free: &[f64]) -> Vec<ConstraintInstant> {
    let certificate = certify(problem, free, &CertifyOptions { tighten_depth: 0, ..CertifyOptions::for_problem(problem) });
    let mut cuts: Vec<&Violation> = certificate.violations.iter().filter(|v| v.clearance < v.sampled - CORNER_CUT).collect();
    cuts.sort_by(|a, b| (a.clearance - a.sampled).total_cmp(&(b.clearance - b.sampled)));
    let h = problem.time() / problem.samples() as f64;
    let mut windows: Vec<ConstraintInstant> = Vec::new();
    for v in cuts.into_iter().take(MAX_WINDOWS_UP_FRONT) {
        let m = ((v.time / h).floor() as usize).min(problem.samples() - 1);
        let window = ConstraintInstant { start: (m as f64 * h - h).max(0.0), end: ((m + 1) as f64 * h + h).min(problem.time()), pair: v.pair };
        if !windows.contains(&window) {
            windows.push(window);
        }
    }
    windows
}

/// A solution of the constrained mode made to hold the margin at every instant: certified, and
/// re-solved warm with constraint windows where the certificate finds the path too close, and
/// limit windows where `search::limits` finds it past a joint, velocity or torque limit
/// (up to `MAX_INSTANT_ROUNDS` rounds). The penalty mode's solution is returned as it is.
pub fn hold_margin(problem: &PlanningProblem, solution: PathSolution, options: &OptimizerOptions) -> PathSolution {
    hold(problem, solution, options, Rounds::Solve).0
}

/// [`hold_margin`] with its certificates at the precision `rounds` (none at [`Rounds::Solve`],
/// nor in the penalty mode).
fn hold(problem: &PlanningProblem, solution: PathSolution, options: &OptimizerOptions, rounds: Rounds) -> (PathSolution, Option<PathCertificates>) {
    if problem.constraints.is_none() {
        return (solution, None);
    }
    refine_by_instants(problem, solution, options, rounds)
}

/// A path's certificates as the report gives them: the clearance's (`search::certify` with
/// [`CertifyOptions::for_problem`]) and the limits' ([`LimitOptions::default`]), of the path at
/// the postures its solve reached.
#[derive(Clone, Debug)]
pub struct PathCertificates {
    pub clearance: Certificate,
    pub limits: LimitCertificate,
}

/// [`solve_path_certified`] with the certificates of the path it returns, at the report's
/// precision (`None` in the penalty mode, or where the last round re-solved the path and left it
/// uncertified): the hold loop's rounds run at that precision, whose extra bisections only
/// tighten the reported minima (the violations, and so the rounds and the path, are the same),
/// so that the caller need not certify the path again (Python's report did: 2.1 ms of a 28 ms
/// solve on panda_wall).
pub fn solve_path_certified_with_certificates(problem: &PlanningProblem, options: &OptimizerOptions) -> (PathSolution, Option<PathCertificates>) {
    let start = initial_guess(problem.space(), &problem.start, &problem.goal, problem.samples());
    hold(problem, first_solve(problem, &start, options), options, Rounds::Report)
}

/// The precision of [`hold_margin`]'s certificates.
#[derive(Clone, Copy, PartialEq)]
enum Rounds {
    /// Enough to decide the rounds (no tightening of proven intervals, no located worst limit).
    Solve,
    /// The report's ([`PathCertificates`]).
    Report,
}

/// The certificate of [`hold_margin`]'s rounds: without the extra bisections of proven
/// intervals (they tighten the reported minimum only: a proven interval's halves stay proven, so
/// the violations and `certified` are the same).
fn hold_margin_certificate(problem: &PlanningProblem) -> CertifyOptions {
    CertifyOptions { tighten_depth: 0, ..CertifyOptions::for_problem(problem) }
}

/// A constraint window for each violation of `certificate` (the sampling interval of the
/// violation and its two neighbours; where the pair has that window already, its least
/// clearance there being another local minimum, the interval alone, then narrower windows about
/// the violation), added to `terms`; returns how many were added.
fn add_windows(problem: &PlanningProblem, certificate: &Certificate, terms: &mut AugmentedTerms) -> usize {
    let h = problem.time() / problem.samples() as f64;
    let mut added = 0;
    for v in &certificate.violations {
        let m = ((v.time / h).floor() as usize).min(problem.samples() - 1);
        let (ta, tb) = (m as f64 * h, (m + 1) as f64 * h);
        let windows = [(ta - h, tb + h), (ta, tb), (v.time - h / 8.0, v.time + h / 8.0), (v.time - h / 64.0, v.time + h / 64.0)];
        for (start, end) in windows {
            if terms.add_instant(ConstraintInstant { start: start.max(0.0), end: end.min(problem.time()), pair: v.pair }) {
                added += 1;
                break;
            }
        }
    }
    added
}

fn refine_by_instants(problem: &PlanningProblem, mut solution: PathSolution, options: &OptimizerOptions, rounds: Rounds) -> (PathSolution, Option<PathCertificates>) {
    let (certify_options, limit_options) = match rounds {
        Rounds::Solve => (hold_margin_certificate(problem), hold_limits_options()),
        Rounds::Report => (CertifyOptions::for_problem(problem), LimitOptions::default()),
    };
    for _ in 0..MAX_INSTANT_ROUNDS {
        // With free boundary postures, the path ends where the solve left them (and a re-solve
        // frees them again from there).
        let at_postures = solution.problem_at_postures(problem);
        let problem: &PlanningProblem = &at_postures;
        let certificate = certify(problem, &solution.free, &certify_options);
        let limits = certify_limits(problem, &solution.free, &limit_options);
        let certified = |clearance: Certificate, limits: LimitCertificate| Some(PathCertificates { clearance, limits }).filter(|_| rounds == Rounds::Report);
        if ((certificate.certified || certificate.violations.is_empty()) && limits.held()) || !solution.converged {
            return (solution, certified(certificate, limits));
        }
        let Some(mut terms) = solution.terms.take() else { return (solution, certified(certificate, limits)) };
        if add_windows(problem, &certificate, &mut terms) + add_limit_instants(problem, &limits, &mut terms) == 0 {
            solution.terms = Some(terms);
            return (solution, certified(certificate, limits));
        }
        // (The re-solve without the SQP's window check: on panda_shelves, the one cell re-solved,
        // the check found nothing new and only cost a certificate.)
        let next = match options.constrained_solver {
            ConstrainedSolver::Augmented => solve_path_augmented_with(problem, &solution.free, options, Some(terms)),
            ConstrainedSolver::Sqp => solve_path_sqp_with(problem, &solution.free, options, Some(terms)),
        };
        let message = format!("{} (after adding constraint instants)", next.message);
        solution = PathSolution { message, ..next.continuing(solution) };
    }
    (solution, None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimize::solution::OptimizerOptions;
    use crate::search::certify::tests::{plate, problem};
    use crate::problem::PairOther;

    #[test]
    fn a_free_goal_posture_gets_its_windows_inside_the_first_sqp() {
        // park3r passing the thin plate with few samples (the path cuts it between them), its
        // goal a pose of link 3's frame (the goal posture free): the SQP's window check certifies
        // the path at the postures it has reached, so the solve holds the margin without a
        // re-solve (before, free postures had no window check and every such solve took a hold
        // round: a warm SQP from a small trust region).
        use crate::problem::PoseBoundary;
        use crate::robot::inverse_kinematics::{frame_pose, PoseTarget};
        let margin = Some(crate::problem::HardConstraints { clearance: 0.01, ..crate::problem::HardConstraints::default() });
        let fixed = problem(vec![plate(0.7)], 12).with_constraints(margin);
        let offset = nalgebra::Isometry3::translation(0.5, 0.0, 0.0);
        let target = PoseTarget { link: 2, offset, pose: frame_pose(&fixed.model, 2, &offset, &fixed.goal.position) };
        let p = fixed.with_free_postures([None, Some(PoseBoundary { target, position_tolerance: 1e-6, orientation_tolerance: 1e-6 })]);
        let solution = solve_path_certified(&p, &OptimizerOptions::default());
        assert!(solution.converged, "{}", solution.message);
        assert!(!solution.message.contains("after adding constraint instants"), "a hold round ran: {}", solution.message);
        let at = solution.problem_at_postures(&p);
        let certificate = certify(&at, &solution.free, &CertifyOptions::for_problem(&at));
        assert!(certificate.certified, "{certificate:?}");
        assert!(solution.constraints.as_ref().unwrap().instants > 0, "no window was needed: the test shows nothing");
    }

    #[test]
    fn windows_are_placed_up_front_where_the_path_cuts_a_corner() {
        // The thin plate passed between the samples: a window for the pair that meets it, around
        // the sampling interval of the pass; the plate beyond reach: none.
        let margin = Some(crate::problem::HardConstraints { clearance: 0.01, ..crate::problem::HardConstraints::default() });
        let p = problem(vec![plate(0.7)], 3).with_constraints(margin.clone());
        let free = initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let windows = windows_up_front(&p, &free);
        assert!(!windows.is_empty() && windows.len() <= MAX_WINDOWS_UP_FRONT, "{windows:?}");
        for w in &windows {
            assert!(w.start < 0.5 && 0.5 < w.end, "{w:?}");
            assert!(matches!(p.body_pairs()[w.pair].other, PairOther::Obstacle(0)));
        }
        let far = problem(vec![plate(1.3)], 20).with_constraints(margin);
        assert!(windows_up_front(&far, &initial_guess(far.space(), &far.start, &far.goal, far.samples())).is_empty());
    }
}
