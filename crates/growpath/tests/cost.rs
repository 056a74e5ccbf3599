//! The objective (10) and its gradients on the paper's example (`problem::paper_example`: the
//! seed points of the global path, Table 3, first row).

use growpath::objective::cost::{evaluate, evaluate_with_gradient, finite_difference_gradient, sample_trajectory, CostWorkspace};
use growpath::problem::{paper_example, PlanningProblem};
use growpath::path::spline::initial_guess;

/// A point near the initial guess, moved so that no coefficient sits at a special value.
fn perturbed_guess(problem: &PlanningProblem) -> Vec<f64> {
    let mut x = initial_guess(problem.space(), &problem.start, &problem.goal, problem.samples());
    for (i, v) in x.iter_mut().enumerate() {
        *v += 0.05 * (1.3 * i as f64).sin();
    }
    x
}

#[test]
fn the_initial_guess_collides_with_the_obstacles() {
    // Table 2 puts the obstacles on link 3 of the straight-line path.
    let problem = paper_example(20, 100);
    let x = initial_guess(problem.space(), &problem.start, &problem.goal, problem.samples());
    let cost = evaluate(&problem, &x, 1.0, &mut CostWorkspace::new(&problem));
    assert!(cost.obstacle > 1e-3, "J_o at the straight line: {}", cost.obstacle);
    assert!(cost.dynamic > 0.1 && cost.dynamic < 10.0, "J_d at the straight line: {}", cost.dynamic);
}

#[test]
fn exact_gradient_matches_central_differences() {
    let problem = paper_example(20, 100);
    let x = perturbed_guess(&problem);
    let mut ws = CostWorkspace::new(&problem);
    let weight = 30.0;
    let mut gradient = vec![0.0; x.len()];
    let value = evaluate_with_gradient(&problem, &x, weight, &mut ws, &mut gradient);
    assert_eq!(value, evaluate(&problem, &x, weight, &mut ws), "value and gradient evaluation agree on J");
    assert!(value.obstacle > 0.0, "the check must cover the obstacle term");
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for c in 0..x.len() {
        let (mut plus, mut minus) = (x.clone(), x.clone());
        plus[c] += h;
        minus[c] -= h;
        let fd = (evaluate(&problem, &plus, weight, &mut ws).total - evaluate(&problem, &minus, weight, &mut ws).total) / (2.0 * h);
        worst = worst.max((fd - gradient[c]).abs() / (1.0 + gradient[c].abs()));
    }
    assert!(worst < 1e-6, "largest relative gradient error {worst:e}");
}

#[test]
fn local_support_differences_equal_full_differences() {
    // The paper's finite differences re-evaluate only the samples a coefficient touches: the
    // result must equal central differences of the whole objective with the same step.
    let problem = paper_example(12, 60);
    let x = perturbed_guess(&problem);
    let mut ws = CostWorkspace::new(&problem);
    let weight = 5.0;
    let relative_step = 1e-5;
    let mut gradient = vec![0.0; x.len()];
    finite_difference_gradient(&problem, &x, weight, relative_step, &mut ws, &mut gradient);
    let step = relative_step * x.iter().map(|v| v * v).sum::<f64>().sqrt();
    for c in 0..x.len() {
        let (mut plus, mut minus) = (x.clone(), x.clone());
        plus[c] += step;
        minus[c] -= step;
        let full = (evaluate(&problem, &plus, weight, &mut ws).total - evaluate(&problem, &minus, weight, &mut ws).total) / (2.0 * step);
        assert!((full - gradient[c]).abs() <= 1e-7 * (1.0 + full.abs()), "coefficient {c}: {full} vs {}", gradient[c]);
    }
}

#[test]
fn dynamic_index_is_the_trapezoid_rule_of_the_sampled_trajectory() {
    let problem = paper_example(20, 100);
    let x = perturbed_guess(&problem);
    let mut ws = CostWorkspace::new(&problem);
    let cost = evaluate(&problem, &x, 1.0, &mut ws);
    let traj = sample_trajectory(&problem, &x, &mut ws);
    let l = problem.samples();
    let limits = &problem.limits;
    let integrand: Vec<f64> = (0..=l)
        .map(|m| (0..3).map(|i| (traj.torque[m][i] / limits.torque[i]).powi(2) + (traj.velocity[m][i] / limits.velocity[i]).powi(2) + (traj.jerk[m][i] / limits.jerk[i]).powi(2)).sum())
        .collect();
    let trapezoid = (integrand.iter().sum::<f64>() - 0.5 * (integrand[0] + integrand[l])) * problem.time() / l as f64;
    assert!((trapezoid - cost.dynamic).abs() <= 1e-12 * cost.dynamic);
}
