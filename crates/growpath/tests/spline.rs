//! The quintic B-spline path against independent formulas.

use growpath::path::spline::{initial_guess, local_basis, quintic_polynomial, BoundaryState, SplineSpace};

/// Cardinal quintic B-spline with support [0, 6], from the truncated-power formula
/// `N(u) = 1/120 sum_i (-1)^i C(6, i) (u - i)_+^5`, and its derivatives.
fn cardinal(u: f64, order: usize) -> f64 {
    let binomial = [1.0, 6.0, 15.0, 20.0, 15.0, 6.0, 1.0];
    let falling = [1.0, 5.0, 20.0, 60.0, 120.0, 120.0];
    (0..7)
        .map(|i| {
            let x = u - i as f64;
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            if x > 0.0 { sign * binomial[i] * falling[order] * x.powi(5 - order as i32) } else { 0.0 }
        })
        .sum::<f64>()
        / 120.0
}

#[test]
fn local_basis_matches_the_truncated_power_formula() {
    let k = 7;
    for step in 0..=700 {
        let s = step as f64 * 0.01;
        let basis = local_basis(k, s);
        for m in 0..6 {
            let j = basis.first as f64 - 2.0 + m as f64;
            for order in 0..4 {
                let expected = cardinal(s - j + 3.0, order);
                assert!((basis.derivatives[order][m] - expected).abs() < 1e-12, "s={s} j={j} order={order}");
            }
        }
        let sum: f64 = basis.derivatives[0].iter().sum();
        assert!((sum - 1.0).abs() < 1e-14, "partition of unity at s={s}");
    }
}

fn states() -> (BoundaryState, BoundaryState) {
    let start = BoundaryState { position: vec![0.3, -1.0], velocity: vec![0.5, 0.0], acceleration: vec![-2.0, 1.0] };
    let goal = BoundaryState { position: vec![1.2, 0.4], velocity: vec![-0.25, 1.5], acceleration: vec![0.0, 3.0] };
    (start, goal)
}

#[test]
fn eliminated_coefficients_meet_the_boundary_conditions() {
    let (start, goal) = states();
    for k in [3, 4, 20] {
        let space = SplineSpace::new(k, 1.7);
        let free: Vec<f64> = (0..2 * (k - 1)).map(|i| (i as f64 * 0.77).sin()).collect();
        let full = space.expand(&free, &start, &goal);
        for joint in 0..2 {
            let row: Vec<f64> = full.row(joint).iter().copied().collect();
            let a = space.evaluate_row(&row, 0.0);
            let b = space.evaluate_row(&row, k as f64);
            let expected_a = [start.position[joint], start.velocity[joint], start.acceleration[joint]];
            let expected_b = [goal.position[joint], goal.velocity[joint], goal.acceleration[joint]];
            for r in 0..3 {
                assert!((a[r] - expected_a[r]).abs() < 1e-11, "k={k} start order {r}: {} vs {}", a[r], expected_a[r]);
                assert!((b[r] - expected_b[r]).abs() < 1e-11, "k={k} end order {r}: {} vs {}", b[r], expected_b[r]);
            }
        }
    }
}

#[test]
fn pull_back_is_the_transpose_of_the_elimination() {
    let (start, goal) = states();
    let k = 9;
    let space = SplineSpace::new(k, 2.0);
    let free0: Vec<f64> = (0..k - 1).map(|i| (i as f64).cos()).collect();
    let weights: Vec<f64> = (0..k + 5).map(|i| (i as f64 * 1.3).sin()).collect();
    let objective = |free: &[f64]| {
        let mut full = vec![0.0; k + 5];
        space.expand_joint(free, &start, &goal, 0, &mut full);
        full.iter().zip(&weights).map(|(f, w)| f * w).sum::<f64>()
    };
    let mut gradient = vec![0.0; k - 1];
    space.pull_back_joint(&weights, &mut gradient);
    for c in 0..k - 1 {
        let mut plus = free0.clone();
        let mut minus = free0.clone();
        plus[c] += 1e-6;
        minus[c] -= 1e-6;
        let fd = (objective(&plus) - objective(&minus)) / 2e-6;
        assert!((fd - gradient[c]).abs() < 1e-8, "coefficient {c}: {fd} vs {}", gradient[c]);
    }
}

#[test]
fn every_derivative_of_a_row_matches_the_truncated_power_formula() {
    // Orders 0 to 5 of a spline with arbitrary coefficients, in time (beta^r d^r/ds^r), off the
    // knots: the sum of the coefficients times the cardinal spline's derivatives; orders 0 to 3
    // as evaluate_row gives them.
    let (k, time) = (7, 1.7);
    let space = SplineSpace::new(k, time);
    let row: Vec<f64> = (0..k + 5).map(|c| ((c * 7 + 3) % 11) as f64 * 0.3 - 1.4).collect();
    for step in 0..=530 {
        let s = step as f64 * 0.0131 + 0.0005;
        let all = space.evaluate_row_to_fifth(&row, s);
        let low = space.evaluate_row(&row, s);
        for order in 0..6 {
            let expected: f64 = row.iter().enumerate().map(|(c, x)| x * cardinal(s - (c as f64 - 2.0) + 3.0, order)).sum::<f64>() * space.beta().powi(order as i32);
            assert!((all[order] - expected).abs() < 1e-10 * (1.0 + expected.abs()), "s={s} order={order}: {} vs {expected}", all[order]);
            if order < 4 {
                assert!((all[order] - low[order]).abs() < 1e-10 * (1.0 + expected.abs()), "s={s} order={order}");
            }
        }
    }
}

#[test]
fn initial_guess_reproduces_the_quintic_polynomial_exactly() {
    let (start, goal) = states();
    let (k, time) = (20, 1.3);
    let space = SplineSpace::new(k, time);
    let free = initial_guess(&space, &start, &goal, 100);
    let full = space.expand(&free, &start, &goal);
    for joint in 0..2 {
        let row: Vec<f64> = full.row(joint).iter().copied().collect();
        for step in 0..=50 {
            let t = time * step as f64 / 50.0;
            let value = space.evaluate_row(&row, t * space.beta())[0];
            assert!((value - quintic_polynomial(&start, &goal, time, joint, t)).abs() < 1e-10, "joint {joint} t={t}");
        }
    }
}

#[test]
fn quintic_polynomial_meets_its_boundary_states() {
    let (start, goal) = states();
    let time = 0.8;
    for joint in 0..2 {
        let f = |t: f64| quintic_polynomial(&start, &goal, time, joint, t);
        let h = 1e-4;
        let derivative = |t: f64| (f(t + h) - f(t - h)) / (2.0 * h);
        let second = |t: f64| (f(t + h) - 2.0 * f(t) + f(t - h)) / (h * h);
        assert!((f(0.0) - start.position[joint]).abs() < 1e-12 && (f(time) - goal.position[joint]).abs() < 1e-12);
        assert!((derivative(0.0) - start.velocity[joint]).abs() < 1e-6 && (derivative(time) - goal.velocity[joint]).abs() < 1e-6);
        assert!((second(0.0) - start.acceleration[joint]).abs() < 1e-4 && (second(time) - goal.acceleration[joint]).abs() < 1e-4);
    }
}
