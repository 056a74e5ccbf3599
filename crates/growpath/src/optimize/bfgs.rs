//! BFGS quasi-Newton minimisation (Fletcher), as the paper uses it (section 4): the search direction
//! from the inverse-Hessian approximation, a line search along it, and the stop rule (11)
//! `(J^{i-1} - J^i) / J^{i-1} <= epsilon`, `J^i` the value at the `i`-th line-search minimum.

use nalgebra::{DMatrix, DVector};

use crate::objective::cost::CostValue;
use crate::optimize::line_search::{brent, golden_section, strong_wolfe, LineSearchOutcome};

/// A function to minimise, with the parts of the cost it reports.
pub trait Objective {
    /// The value at `x` (the line searches call this).
    fn value(&mut self, x: &[f64]) -> f64;
    /// The value, its parts and the gradient at `x`.
    fn value_and_gradient(&mut self, x: &[f64], gradient: &mut [f64]) -> CostValue;
    /// The `attempt`-th fallback gradient at `x` (central differences with growing steps), for
    /// when even steepest descent along the exact gradient finds no decrease: at a kink the exact
    /// gradient is one side's, central differences reaching across it average both sides. `None`
    /// (the default) when the objective has none or the attempts are used up.
    fn kink_gradient(&mut self, _x: &[f64], _gradient: &mut [f64], _attempt: usize) -> Option<CostValue> {
        None
    }
}

/// Which line search BFGS uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineSearchMethod {
    /// Bracketing and golden-section search on values only (the paper).
    GoldenSection,
    /// The same bracketing, then Brent's method (golden section with parabolic steps), on values only.
    Brent,
    /// Strong Wolfe conditions with cubic interpolation, on values and slopes.
    StrongWolfe,
}

/// Settings of one BFGS run.
#[derive(Clone, Copy, Debug)]
pub struct BfgsOptions {
    pub line_search: LineSearchMethod,
    /// `epsilon` of the stop rule (11).
    pub relative_decrease: f64,
    pub max_line_searches: usize,
    /// Evaluation budget of one line search.
    pub max_line_search_evaluations: usize,
    /// Curvature constant `c2` of the Wolfe conditions (smaller: closer to an exact line minimum).
    pub wolfe_curvature: f64,
    /// The golden-section and Brent searches end when the line minimum is located to this times
    /// the step.
    pub golden_section_tolerance: f64,
}

impl Default for BfgsOptions {
    fn default() -> Self {
        BfgsOptions { line_search: LineSearchMethod::StrongWolfe, relative_decrease: 1e-12, max_line_searches: 2000, max_line_search_evaluations: 60, wolfe_curvature: 0.9, golden_section_tolerance: 1e-8 }
    }
}

/// The state after one line search (one row of the paper's Fig. 4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineSearchRecord {
    /// `J`, `J_d` and `J_o` at the line-search minimum.
    pub cost: CostValue,
    /// `|grad J|` there.
    pub gradient_norm: f64,
    /// `J^{i-1} - J^i`.
    pub decrease: f64,
    /// Accepted step along the search direction.
    pub step: f64,
    /// Cost evaluations this line search used (value-only and gradient evaluations).
    pub evaluations: usize,
}

/// How a BFGS run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BfgsStatus {
    /// The stop rule (11) held.
    Converged,
    /// The gradient vanished exactly.
    ZeroGradient,
    /// The line search found no decrease, even along steepest descent.
    LineSearchFailed,
    /// The line search found no decrease along steepest descent of the exact gradient nor of any
    /// fallback gradient of [`Objective::kink_gradient`]: a kink that is a local minimum to the
    /// line search's resolution (how BFGS ends on nonsmooth functions, Lewis & Overton 2013).
    StalledAtKink,
    /// The line-search budget ran out.
    MaxLineSearches,
}

impl BfgsStatus {
    pub fn converged(self) -> bool {
        matches!(self, BfgsStatus::Converged | BfgsStatus::ZeroGradient | BfgsStatus::StalledAtKink)
    }
    pub fn message(self) -> &'static str {
        match self {
            BfgsStatus::Converged => "relative decrease of J below the tolerance (stop rule (11))",
            BfgsStatus::ZeroGradient => "the gradient vanished",
            BfgsStatus::LineSearchFailed => "the line search found no decrease along the BFGS or steepest-descent direction",
            BfgsStatus::StalledAtKink => "at a kink, a local minimum to the line search's resolution: no decrease along steepest descent of the exact gradient nor of central differences reaching across it",
            BfgsStatus::MaxLineSearches => "the line-search budget ran out before the stop rule held",
        }
    }
}

/// Result of one BFGS run, with its own diagnostics.
#[derive(Clone, Debug)]
pub struct BfgsResult {
    pub x: Vec<f64>,
    pub cost: CostValue,
    pub status: BfgsStatus,
    pub history: Vec<LineSearchRecord>,
    /// All cost evaluations of the run, including the first.
    pub evaluations: usize,
}

/// Minimises `objective` from `x0` by BFGS.
pub fn minimize(objective: &mut impl Objective, x0: &[f64], options: &BfgsOptions) -> BfgsResult {
    let dim = x0.len();
    let mut x = DVector::from_column_slice(x0);
    let mut gradient = DVector::zeros(dim);
    let mut cost = objective.value_and_gradient(x.as_slice(), gradient.as_mut_slice());
    let mut evaluations = 1;
    let mut inverse_hessian = DMatrix::<f64>::identity(dim, dim);
    let mut fresh_hessian = true;
    let mut history = Vec::new();
    let mut trial = DVector::zeros(dim);
    let mut trial_gradient = DVector::zeros(dim);
    let mut kink_attempts = 0;
    let status = loop {
        if gradient.iter().all(|g| *g == 0.0) {
            break BfgsStatus::ZeroGradient;
        }
        if history.len() >= options.max_line_searches {
            break BfgsStatus::MaxLineSearches;
        }
        let mut direction = -(&inverse_hessian * &gradient);
        let mut slope = direction.dot(&gradient);
        if !(slope < 0.0) {
            inverse_hessian.fill_with_identity();
            fresh_hessian = true;
            direction = -gradient.clone();
            slope = direction.dot(&gradient);
        }
        // The first step of a fresh approximation is scaled to move about one unit.
        let initial_step = if fresh_hessian { (1.0 / direction.norm()).min(1.0) } else { 1.0 };
        let (outcome, last_cost) = search(objective, options, &x, &direction, cost.total, slope, initial_step, &mut trial, &mut trial_gradient);
        evaluations += outcome.evaluations;
        if !outcome.success || !(outcome.value < cost.total) {
            if fresh_hessian {
                // Rule (11) with no decrease found: even the first-order decrease over the whole
                // first step is below epsilon J, so none the search could find would count.
                if -slope * initial_step <= options.relative_decrease * cost.total.abs() {
                    break BfgsStatus::Converged;
                }
                if let Some(kink_cost) = objective.kink_gradient(x.as_slice(), gradient.as_mut_slice(), kink_attempts) {
                    kink_attempts += 1;
                    evaluations += 1;
                    cost = kink_cost;
                    continue;
                }
                break if kink_attempts > 0 { BfgsStatus::StalledAtKink } else { BfgsStatus::LineSearchFailed };
            }
            inverse_hessian.fill_with_identity();
            fresh_hessian = true;
            continue;
        }
        let step = &direction * outcome.step;
        let new_x = &x + &step;
        let new_cost = match last_cost {
            // The strong-Wolfe search ended on the accepted point: its gradient is in `trial_gradient`.
            Some(cost) if outcome.accepted_last => cost,
            _ => {
                evaluations += 1;
                objective.value_and_gradient(new_x.as_slice(), trial_gradient.as_mut_slice())
            }
        };
        let change = &trial_gradient - &gradient;
        update_inverse_hessian(&mut inverse_hessian, &step, &change, fresh_hessian);
        fresh_hessian = false;
        kink_attempts = 0;
        let decrease = cost.total - new_cost.total;
        history.push(LineSearchRecord { cost: new_cost, gradient_norm: trial_gradient.norm(), decrease, step: outcome.step, evaluations: outcome.evaluations });
        let previous = cost.total;
        x = new_x;
        gradient.copy_from(&trial_gradient);
        cost = new_cost;
        if decrease / previous.abs() <= options.relative_decrease {
            break BfgsStatus::Converged;
        }
    };
    BfgsResult { x: x.as_slice().to_vec(), cost, status, history, evaluations }
}

#[allow(clippy::too_many_arguments)]
fn search(
    objective: &mut impl Objective,
    options: &BfgsOptions,
    x: &DVector<f64>,
    direction: &DVector<f64>,
    value: f64,
    slope: f64,
    initial_step: f64,
    trial: &mut DVector<f64>,
    trial_gradient: &mut DVector<f64>,
) -> (LineSearchOutcome, Option<CostValue>) {
    let budget = options.max_line_search_evaluations;
    match options.line_search {
        LineSearchMethod::GoldenSection | LineSearchMethod::Brent => {
            let phi = |alpha: f64| {
                trial.copy_from(x);
                trial.axpy(alpha, direction, 1.0);
                objective.value(trial.as_slice())
            };
            let search = if options.line_search == LineSearchMethod::Brent { brent } else { golden_section };
            (search(phi, value, initial_step, options.golden_section_tolerance, budget), None)
        }
        LineSearchMethod::StrongWolfe => {
            let mut last_cost = None;
            let phi = |alpha: f64| {
                trial.copy_from(x);
                trial.axpy(alpha, direction, 1.0);
                let cost = objective.value_and_gradient(trial.as_slice(), trial_gradient.as_mut_slice());
                last_cost = Some(cost);
                (cost.total, trial_gradient.dot(direction))
            };
            let outcome = strong_wolfe(phi, value, slope, initial_step, 1e-4, options.wolfe_curvature, budget);
            (outcome, last_cost)
        }
    }
}

/// The BFGS update of the inverse Hessian (Nocedal & Wright, eq. (6.17)), with the first
/// approximation scaled by `y·s / y·y` (eq. (6.20)); skipped when the curvature `y·s` is not positive.
fn update_inverse_hessian(h: &mut DMatrix<f64>, step: &DVector<f64>, change: &DVector<f64>, first: bool) {
    let curvature = change.dot(step);
    if !(curvature > 1e-300) {
        return;
    }
    if first {
        *h *= curvature / change.dot(change);
    }
    let rho = 1.0 / curvature;
    let h_y = &*h * change;
    let y_h_y = change.dot(&h_y);
    // H+ = H - rho (s (Hy)^T + (Hy) s^T) + (rho^2 y^T H y + rho) s s^T
    h.ger(-rho, step, &h_y, 1.0);
    h.ger(-rho, &h_y, step, 1.0);
    h.ger(rho * rho * y_h_y + rho, step, step, 1.0);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rosenbrock function in `n` dimensions.
    struct Rosenbrock;

    impl Objective for Rosenbrock {
        fn value(&mut self, x: &[f64]) -> f64 {
            x.windows(2).map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2)).sum()
        }
        fn value_and_gradient(&mut self, x: &[f64], g: &mut [f64]) -> CostValue {
            g.iter_mut().for_each(|v| *v = 0.0);
            for i in 0..x.len() - 1 {
                let r = x[i + 1] - x[i] * x[i];
                g[i] += -400.0 * x[i] * r - 2.0 * (1.0 - x[i]);
                g[i + 1] += 200.0 * r;
            }
            let v = self.value(x);
            CostValue { total: v, dynamic: v, obstacle: 0.0 }
        }
    }

    /// `10 |y| + (x - 1)^2`, whose gradient on the kink `y = 0` is reported from the side `y > 0`.
    struct Kinked {
        central_differences: bool,
    }

    impl Objective for Kinked {
        fn value(&mut self, x: &[f64]) -> f64 {
            10.0 * x[1].abs() + (x[0] - 1.0).powi(2)
        }
        fn value_and_gradient(&mut self, x: &[f64], g: &mut [f64]) -> CostValue {
            g[0] = 2.0 * (x[0] - 1.0);
            g[1] = if x[1] < 0.0 { -10.0 } else { 10.0 };
            let v = self.value(x);
            CostValue { total: v, dynamic: v, obstacle: 0.0 }
        }
        fn kink_gradient(&mut self, x: &[f64], g: &mut [f64], attempt: usize) -> Option<CostValue> {
            if !self.central_differences || attempt > 0 {
                return None;
            }
            for i in 0..2 {
                let (mut plus, mut minus) = (x.to_vec(), x.to_vec());
                plus[i] += 1e-6;
                minus[i] -= 1e-6;
                g[i] = (self.value(&plus) - self.value(&minus)) / 2e-6;
            }
            let v = self.value(x);
            Some(CostValue { total: v, dynamic: v, obstacle: 0.0 })
        }
    }

    /// `1 + |x - 1|^2`: a minimum value that rounding can hide a small decrease in.
    struct Bowl;

    impl Objective for Bowl {
        fn value(&mut self, x: &[f64]) -> f64 {
            1.0 + x.iter().map(|v| (v - 1.0).powi(2)).sum::<f64>()
        }
        fn value_and_gradient(&mut self, x: &[f64], g: &mut [f64]) -> CostValue {
            g.iter_mut().zip(x).for_each(|(g, v)| *g = 2.0 * (v - 1.0));
            let v = self.value(x);
            CostValue { total: v, dynamic: v, obstacle: 0.0 }
        }
    }

    #[test]
    fn no_decrease_at_a_minimum_to_rounding_is_convergence() {
        // 1e-9 from the minimum: J = 1 to rounding, slope -1.2e-17, no trial can come out lower.
        let result = minimize(&mut Bowl, &[1.0 + 1e-9; 3], &BfgsOptions { line_search: LineSearchMethod::Brent, ..BfgsOptions::default() });
        assert!(result.history.is_empty(), "{:?}", result.history);
        assert_eq!(result.status, BfgsStatus::Converged);
    }

    #[test]
    fn central_differences_lead_off_a_kink_where_the_one_sided_gradient_stalls() {
        let options = BfgsOptions { line_search: LineSearchMethod::Brent, golden_section_tolerance: 1e-6, ..BfgsOptions::default() };
        let stalled = minimize(&mut Kinked { central_differences: false }, &[3.0, 0.0], &options);
        assert_eq!(stalled.status, BfgsStatus::LineSearchFailed);
        assert_eq!(stalled.x, vec![3.0, 0.0]);
        let result = minimize(&mut Kinked { central_differences: true }, &[3.0, 0.0], &options);
        assert!((result.x[0] - 1.0).abs() < 1e-5 && result.x[1].abs() < 1e-5, "{:?} {:?}", result.x, result.status);
    }

    #[test]
    fn both_line_searches_minimise_rosenbrock() {
        for line_search in [LineSearchMethod::StrongWolfe, LineSearchMethod::GoldenSection, LineSearchMethod::Brent] {
            let options = BfgsOptions { line_search, relative_decrease: 1e-14, max_line_searches: 500, max_line_search_evaluations: 80, ..BfgsOptions::default() };
            let result = minimize(&mut Rosenbrock, &[-1.2, 1.0, -0.5, 0.8], &options);
            assert!(result.status.converged(), "{line_search:?}: {:?}", result.status);
            for xi in &result.x {
                assert!((xi - 1.0).abs() < 1e-4, "{line_search:?}: {:?}", result.x);
            }
            assert!(result.history.windows(2).all(|w| w[1].cost.total <= w[0].cost.total));
        }
    }
}
