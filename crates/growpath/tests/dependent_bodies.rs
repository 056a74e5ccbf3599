//! Dependent bodies (mimic joints of chain joints) in the objective: the paper's arm with a
//! "finger" on link 2 that follows joint 3 (`q = -0.8 q_3 + 0.3`), whose box meets the
//! obstacles and link 1, and a "fingertip" on the finger that follows joint 2; the exact gradients of `J` (obstacle and self-collision terms) and of
//! the augmented Lagrangian (clearance and torque constraints) against central differences, and
//! the clearance certificate of a path with it.

use growpath::geometry::convex::ConvexBody;
use growpath::objective::cost::{evaluate, evaluate_with_gradient, AugmentedTerms, CostWorkspace};
use growpath::objective::hard_constraints::evaluate_augmented;
use growpath::path::spline::initial_guess;
use growpath::problem::{paper_example, HardConstraints, PairOther, PlanningProblem};
use growpath::robot::model::{DependentBody, Inertia, Joint, JointType, Link};
use growpath::search::certify::{certify, CertifyOptions};
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

/// The paper's example with a finger on link 2 following joint 3, and self-collision pairs
/// (link 1, finger) and (link 3, finger).
fn with_finger(knot_intervals: usize, samples: usize) -> PlanningProblem {
    let mut problem = paper_example(knot_intervals, samples);
    let model = &mut problem.model;
    let placement = Isometry3::from_parts(Translation3::new(0.45, 0.08, 0.0), UnitQuaternion::from_euler_angles(0.3, -0.2, 0.1));
    let joint = Joint { name: "finger".into(), joint_type: JointType::Revolute, placement, axis: Unit::new_normalize(Vector3::new(0.2, 0.1, 1.0)), lower: f64::NEG_INFINITY, upper: f64::INFINITY };
    model.dependents.push(DependentBody { joint, parent: Some(1), master: 2, multiplier: -0.8, offset: 0.3 });
    let centre = Vector3::new(0.2, 0.0, 0.0);
    let half = Vector3::new(0.2, 0.04, 0.04);
    model.links.push(Link {
        name: "finger".into(),
        inertia: Inertia::homogeneous_box(8.0, half * 2.0, centre),
        bodies: vec![ConvexBody::cuboid(&Isometry3::translation(centre.x, centre.y, centre.z), &half, Point3::from(centre))],
    });
    // A fingertip on the finger (link 3) following joint 2: a dependent body on a dependent body.
    let placement = Isometry3::from_parts(Translation3::new(0.4, 0.0, 0.02), UnitQuaternion::from_euler_angles(-0.2, 0.1, 0.4));
    let joint = Joint { name: "fingertip".into(), joint_type: JointType::Revolute, placement, axis: Unit::new_normalize(Vector3::new(0.1, 1.0, 0.3)), lower: f64::NEG_INFINITY, upper: f64::INFINITY };
    model.dependents.push(DependentBody { joint, parent: Some(3), master: 1, multiplier: 1.3, offset: -0.2 });
    let (centre, half) = (Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.1, 0.03, 0.03));
    model.links.push(Link {
        name: "fingertip".into(),
        inertia: Inertia::homogeneous_box(3.0, half * 2.0, centre),
        bodies: vec![ConvexBody::cuboid(&Isometry3::translation(centre.x, centre.y, centre.z), &half, Point3::from(centre))],
    });
    model.check().unwrap();
    let problem = rebuild(problem);
    problem.with_self_collision(SELF_PAIRS.to_vec())
}

/// Self-collision pairs: link 1 and link 3 against the finger, links 1 and 2 against the fingertip.
const SELF_PAIRS: [(usize, usize); 4] = [(0, 3), (2, 3), (0, 4), (1, 4)];

/// The problem made anew from its parts (the body pairs follow the model's links).
fn rebuild(p: PlanningProblem) -> PlanningProblem {
    PlanningProblem::new(p.model.clone(), p.obstacles.clone(), p.start.clone(), p.goal.clone(), p.limits.clone(), p.space().time(), p.space().knot_intervals(), p.samples())
}

fn perturbed_guess(problem: &PlanningProblem) -> Vec<f64> {
    let mut x = initial_guess(problem.space(), &problem.start, &problem.goal, problem.samples());
    for (i, v) in x.iter_mut().enumerate() {
        *v += 0.05 * (1.3 * i as f64).sin();
    }
    x
}

/// Largest relative error of `gradient` against central differences of `f`.
fn worst_error(x: &[f64], gradient: &[f64], mut f: impl FnMut(&[f64]) -> f64) -> f64 {
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for c in 0..x.len() {
        let (mut plus, mut minus) = (x.to_vec(), x.to_vec());
        plus[c] += h;
        minus[c] -= h;
        let fd = (f(&plus) - f(&minus)) / (2.0 * h);
        worst = worst.max((fd - gradient[c]).abs() / (1.0 + gradient[c].abs()));
    }
    worst
}

#[test]
fn the_finger_is_checked_against_obstacles_and_links() {
    let problem = with_finger(12, 60);
    let finger = problem.model.dof();
    let pairs = problem.body_pairs();
    assert!(pairs.iter().any(|p| p.link == finger && matches!(p.other, PairOther::Obstacle(_))));
    assert!(pairs.iter().any(|p| matches!(p.other, PairOther::Body { link, .. } if link == finger)));
    assert!(pairs.iter().any(|p| p.link == finger + 1 && matches!(p.other, PairOther::Obstacle(_))));
    // The finger changes J_d (its mass loads the joints) and J_o (it meets an obstacle).
    let x = perturbed_guess(&problem);
    let plain = paper_example(12, 60);
    let (with, without) = (evaluate(&problem, &x, 1.0, &mut CostWorkspace::new(&problem)), evaluate(&plain, &x, 1.0, &mut CostWorkspace::new(&plain)));
    assert!(with.dynamic > without.dynamic * 1.01, "J_d {} vs {}", with.dynamic, without.dynamic);
    assert!(with.obstacle > without.obstacle + 1e-4, "J_o {} vs {}", with.obstacle, without.obstacle);
}

#[test]
fn exact_gradient_with_a_dependent_body_matches_central_differences() {
    let problem = with_finger(12, 60);
    let x = perturbed_guess(&problem);
    let mut ws = CostWorkspace::new(&problem);
    let weight = 30.0;
    let mut gradient = vec![0.0; x.len()];
    let value = evaluate_with_gradient(&problem, &x, weight, &mut ws, &mut gradient);
    assert_eq!(value, evaluate(&problem, &x, weight, &mut ws));
    assert!(value.obstacle > 0.0);
    let worst = worst_error(&x, &gradient, |y| evaluate(&problem, y, weight, &mut ws).total);
    println!("J: largest relative gradient error {worst:e}");
    assert!(worst < 1e-6, "largest relative gradient error {worst:e}");
}

#[test]
fn augmented_gradient_with_a_dependent_body_matches_central_differences() {
    let constraints = HardConstraints { clearance: 0.05, ..HardConstraints::default() };
    let mut problem = with_finger(12, 60).with_constraints(Some(constraints));
    // Torque limits low enough to be active, so that their adjoint sweep enters the gradient.
    problem.limits.torque = vec![300.0, 300.0, 60.0];
    let x = perturbed_guess(&problem);
    let mut ws = CostWorkspace::new(&problem);
    let mut terms = AugmentedTerms::new(&problem, 10.0);
    terms.multipliers.iter_mut().for_each(|m| *m = 1.0);
    let mut gradient = vec![0.0; x.len()];
    let value = evaluate_augmented(&problem, &x, &terms, &mut ws, Some(&mut gradient), None);
    assert!(value.total > value.dynamic);
    let worst = worst_error(&x, &gradient, |y| evaluate_augmented(&problem, y, &terms, &mut ws, None, None).total);
    println!("augmented Lagrangian: largest relative gradient error {worst:e}");
    assert!(worst < 1e-6, "largest relative gradient error {worst:e}");
}

#[test]
fn the_certificate_finds_the_finger_on_a_colliding_path_and_proves_a_clear_one() {
    // The straight line sweeps link 3 and the finger through the obstacles: overlap found.
    let problem = with_finger(12, 60).with_constraints(Some(HardConstraints { clearance: 0.01, ..HardConstraints::default() }));
    let x = initial_guess(problem.space(), &problem.start, &problem.goal, problem.samples());
    let certificate = certify(&problem, &x, &CertifyOptions::default());
    assert!(!certificate.certified && certificate.penetration.is_some());
    // Without obstacles, a short motion that keeps the finger clear of links 1 and 3 is proven.
    let mut clear = with_finger(12, 60);
    clear.obstacles.clear();
    clear.start.position = vec![0.0, -0.3, -0.6];
    clear.goal.position = vec![0.5, 0.3, -0.9];
    let clear = rebuild(clear).with_self_collision(SELF_PAIRS.to_vec()).with_constraints(Some(HardConstraints { clearance: 0.01, ..HardConstraints::default() }));
    let x = initial_guess(clear.space(), &clear.start, &clear.goal, clear.samples());
    let certificate = certify(&clear, &x, &CertifyOptions::default());
    assert!(certificate.certified && certificate.min_clearance > 0.0, "{certificate:?}");
}
