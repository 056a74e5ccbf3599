//! One evaluation of J (and of J with its exact gradient) on the paper's example at the point of
//! `growpath bench` section 2 (the initial guess, seeds of the first combination, `w_o` of the
//! paper's rule), repeated, for instruction counts:
//!
//!     cargo build --release --example cost_eval -p growpath
//!     valgrind --tool=callgrind target/release/examples/cost_eval [value|gradient|both] [repeats]
//!
//! Prints J and the gradient's norm, so that a change of the arithmetic shows.

use growpath::objective::cost::{evaluate, evaluate_with_gradient, CostWorkspace};
use growpath::problem::paper_example;
use growpath::path::spline::initial_guess;
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map(String::as_str).unwrap_or("both").to_string();
    let repeats: usize = args.get(2).map(|t| t.parse().expect("repeats")).unwrap_or(1000);
    let problem = paper_example(20, 100);
    let free = initial_guess(problem.space(), &problem.start, &problem.goal, problem.samples());
    let mut ws = CostWorkspace::new(&problem);
    let at_zero = evaluate(&problem, &free, 0.0, &mut ws);
    let weight = 100.0 * at_zero.dynamic / at_zero.obstacle;
    let mut gradient = vec![0.0; free.len()];
    let mut value = at_zero;
    for _ in 0..repeats {
        if what == "value" || what == "both" {
            value = evaluate(&problem, black_box(&free), weight, &mut ws);
        }
        if what == "gradient" || what == "both" {
            value = evaluate_with_gradient(&problem, black_box(&free), weight, &mut ws, black_box(&mut gradient));
        }
    }
    let norm = gradient.iter().map(|g| g * g).sum::<f64>().sqrt();
    println!("J = {:.17e} (J_d {:.17e}, J_o {:.17e}), |grad| = {:.17e}", value.total, value.dynamic, value.obstacle, norm);
}
