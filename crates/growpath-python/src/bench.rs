//! Timing loops for `growpath bench` (python/growpath/bench.py). What takes microseconds is timed
//! here, in Rust, so that the Python call overhead stays out of the figures: each function runs
//! `inner` calls per repeat and returns the median over `repeats` of the time per call (ns),
//! with the last result so that the caller can check what was timed.

use std::hint::black_box;
use std::time::Instant;

use growpath::objective::cost::{evaluate, evaluate_with_gradient, finite_difference_gradient, CostWorkspace};
use growpath::geometry::growth;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::planner::PyPlanner;

/// Median over `repeats` of the time per call of `f`, called `inner` times per repeat (ns).
fn median_ns(repeats: usize, inner: usize, mut f: impl FnMut()) -> f64 {
    let (repeats, inner) = (repeats.max(1), inner.max(1));
    let mut times: Vec<f64> = (0..repeats)
        .map(|_| {
            let began = Instant::now();
            for _ in 0..inner {
                f();
            }
            began.elapsed().as_secs_f64() * 1e9 / inner as f64
        })
        .collect();
    median(&mut times)
}

/// bench_growth(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b, what, repeats, inner)
///     -> (median ns per call, sigma*)
///
/// Arguments as for growth_function; `what` is "value" (growth_function), "gradient"
/// (growth_function_with_gradient) or "penetration" (penetration_growth_distance, with its broad
/// phase; returns D^P instead of sigma*). The bodies are built once, outside the timing.
#[pyfunction]
#[pyo3(signature = (vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b, what="value", repeats=11, inner=10000))]
#[allow(clippy::too_many_arguments)]
fn bench_growth(
    vertices_a: Vec<[f64; 3]>,
    seed_a: [f64; 3],
    pose_a: [[f64; 4]; 4],
    vertices_b: Vec<[f64; 3]>,
    seed_b: [f64; 3],
    pose_b: [[f64; 4]; 4],
    what: &str,
    repeats: usize,
    inner: usize,
) -> PyResult<(f64, f64)> {
    let (a, pa, b, pb) = crate::growth::args(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b)?;
    let mut out = 0.0;
    let ns = match what {
        "value" => median_ns(repeats, inner, || out = growth::growth_function(black_box(&a), black_box(&pa), black_box(&b), black_box(&pb))),
        "gradient" => median_ns(repeats, inner, || out = black_box(growth::growth_function_with_gradient(black_box(&a), black_box(&pa), black_box(&b), black_box(&pb))).sigma),
        "penetration" => median_ns(repeats, inner, || out = growth::penetration_growth_distance(black_box(&a), black_box(&pa), black_box(&b), black_box(&pb))),
        other => return Err(PyValueError::new_err(format!("what must be 'value', 'gradient' or 'penetration', got {other:?}"))),
    };
    Ok((ns, out))
}

/// bench_cost(planner, free, obstacle_weight, what, finite_difference_step, repeats, inner)
///     -> (median ns per call, J)
///
/// One evaluation of the objective (10) at `free`: `what` is "value" (J only), "gradient" (J and
/// its exact gradient) or "finite_difference" (J and the paper's local-support central
/// differences with relative step `finite_difference_step`). One workspace, made outside the timing.
#[pyfunction]
#[pyo3(signature = (planner, free, obstacle_weight, what="gradient", finite_difference_step=1e-10, repeats=11, inner=100))]
#[allow(clippy::too_many_arguments)]
fn bench_cost(planner: &PyPlanner, free: Vec<f64>, obstacle_weight: f64, what: &str, finite_difference_step: f64, repeats: usize, inner: usize) -> PyResult<(f64, f64)> {
    let problem = &planner.problem;
    if free.len() != problem.free_len() {
        return Err(PyValueError::new_err(format!("expected {} free coefficients, got {}", problem.free_len(), free.len())));
    }
    let mut ws = CostWorkspace::new(problem);
    let mut gradient = vec![0.0; free.len()];
    let mut total = 0.0;
    let ns = match what {
        "value" => median_ns(repeats, inner, || total = evaluate(problem, black_box(&free), obstacle_weight, &mut ws).total),
        "gradient" => median_ns(repeats, inner, || total = evaluate_with_gradient(problem, black_box(&free), obstacle_weight, &mut ws, black_box(&mut gradient)).total),
        "finite_difference" => median_ns(repeats, inner, || {
            total = finite_difference_gradient(problem, black_box(&free), obstacle_weight, finite_difference_step, &mut ws, black_box(&mut gradient)).total
        }),
        other => return Err(PyValueError::new_err(format!("what must be 'value', 'gradient' or 'finite_difference', got {other:?}"))),
    };
    Ok((ns, total))
}

/// Medians of the time per call (ns) of several functions timed in interleaved rounds: each
/// round runs a batch of `inner` calls of each in turn, so that a change of the machine's speed
/// during the measurement (this one's varies) falls on all of them alike.
fn interleaved_medians_ns(repeats: usize, batches: &mut [(usize, &mut dyn FnMut())]) -> Vec<f64> {
    let mut times: Vec<Vec<f64>> = vec![Vec::with_capacity(repeats); batches.len()];
    for _ in 0..repeats.max(1) {
        for ((inner, f), t) in batches.iter_mut().zip(times.iter_mut()) {
            let inner = (*inner).max(1);
            let began = Instant::now();
            for _ in 0..inner {
                f();
            }
            t.push(began.elapsed().as_secs_f64() * 1e9 / inner as f64);
        }
    }
    times.iter_mut().map(|t| median(t)).collect()
}

fn median(times: &mut [f64]) -> f64 {
    times.sort_by(f64::total_cmp);
    let mid = times.len() / 2;
    if times.len() % 2 == 1 { times[mid] } else { 0.5 * (times[mid - 1] + times[mid]) }
}

/// bench_cost_side_by_side(planner, free, obstacle_weight, repeats, inner, finite_difference_inner,
///     finite_difference_step) -> (J ns, J + gradient ns, J + finite differences ns)
///
/// The three evaluations of `bench_cost` at `free`, timed in interleaved rounds (batches of
/// `inner`, `inner` and `finite_difference_inner` calls), medians over `repeats` rounds.
#[pyfunction]
#[pyo3(signature = (planner, free, obstacle_weight, repeats=21, inner=100, finite_difference_inner=5, finite_difference_step=1e-10))]
fn bench_cost_side_by_side(planner: &PyPlanner, free: Vec<f64>, obstacle_weight: f64, repeats: usize, inner: usize, finite_difference_inner: usize, finite_difference_step: f64) -> PyResult<(f64, f64, f64)> {
    let problem = &planner.problem;
    if free.len() != problem.free_len() {
        return Err(PyValueError::new_err(format!("expected {} free coefficients, got {}", problem.free_len(), free.len())));
    }
    // One workspace (and gradient) per function, each made outside the timing.
    let (mut ws_value, mut ws_exact, mut ws_differences) = (CostWorkspace::new(problem), CostWorkspace::new(problem), CostWorkspace::new(problem));
    let (mut exact_gradient, mut differences_gradient) = (vec![0.0; free.len()], vec![0.0; free.len()]);
    let mut value = || {
        black_box(evaluate(problem, black_box(&free), obstacle_weight, &mut ws_value));
    };
    let mut exact = || {
        black_box(evaluate_with_gradient(problem, black_box(&free), obstacle_weight, &mut ws_exact, &mut exact_gradient));
    };
    let mut differences = || {
        black_box(finite_difference_gradient(problem, black_box(&free), obstacle_weight, finite_difference_step, &mut ws_differences, &mut differences_gradient));
    };
    let ns = interleaved_medians_ns(repeats, &mut [(inner, &mut value), (inner, &mut exact), (finite_difference_inner, &mut differences)]);
    Ok((ns[0], ns[1], ns[2]))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(bench_growth, m)?)?;
    m.add_function(wrap_pyfunction!(bench_cost, m)?)?;
    m.add_function(wrap_pyfunction!(bench_cost_side_by_side, m)?)?;
    Ok(())
}
