//! Joint, velocity and torque limits between the samples: the constraint instants of the limits
//! (`terms::LimitInstant`, the counterpart of the clearance's `terms::ConstraintInstant`).
//!
//! A limit instant is the constraint `max_t g(t) <= 0` over a window `[start, end]` (where
//! `search::limits` found the path past a limit between two samples), `g` one joint's limit
//! constraint in the scaled, tightened form of the samples' (`hard_constraints::evaluate_augmented`):
//! `(q - upper)/s + tol`, `(lower - q)/s + tol`, `+-qd/omega^c - 1 + tol`, `+-tau/tau^c - 1 + tol`.
//! The instant of the largest `g` in the window is located anew at every evaluation (a grid of
//! [`WINDOW_POINTS`] intervals, then [`WINDOW_STEPS`] golden-section steps), and the
//! constraint's gradient is that of `g` at that instant (the envelope theorem). Their
//! multipliers follow the clearance instants' in `AugmentedTerms::multipliers`, and their values
//! follow the clearance instants' in `hard_constraints::evaluate_augmented`'s `values`.

use crate::objective::terms::{phr, AugmentedTerms, LimitInstant, LimitQuantity};
use crate::path::spline::{add_state_row, local_basis, LocalBasis};
use crate::problem::{HardConstraints, PlanningProblem};
use crate::robot::dynamics::{rnea, rnea_adjoint, DynamicsData};

/// Grid intervals, then golden-section steps, locating the instant of the largest value in a window.
pub const WINDOW_POINTS: usize = 12;
pub const WINDOW_STEPS: usize = 24;

/// The path of the constraints: the full coefficient rows (joint-major, `k + 5` each) and the
/// dynamics' buffers for the torques.
pub struct LimitPath<'a> {
    pub problem: &'a PlanningProblem,
    pub full: &'a [f64],
    pub dynamics: &'a mut DynamicsData,
}

impl LimitPath<'_> {
    fn basis_at(&self, t: f64) -> LocalBasis {
        let space = self.problem.space();
        let k = space.knot_intervals();
        local_basis(k, (t * space.beta()).clamp(0.0, k as f64))
    }

    /// `(q, qd, qdd)` of every joint at `basis`.
    fn state(&self, basis: &LocalBasis) -> [Vec<f64>; 3] {
        let space = self.problem.space();
        let f = space.full_len();
        let n = self.problem.dof();
        let mut state = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        for joint in 0..n {
            let [q, qd, qdd, _] = space.evaluate_basis(&self.full[joint * f..(joint + 1) * f], basis);
            (state[0][joint], state[1][joint], state[2][joint]) = (q, qd, qdd);
        }
        state
    }

    /// The value `g` of the limit constraint of `w` at the instant `t` (scaled, tightened).
    fn value_at(&mut self, tolerance: f64, w: &LimitInstant, t: f64) -> f64 {
        let problem = self.problem;
        let basis = self.basis_at(t);
        let space = problem.space();
        let f = space.full_len();
        let row = &self.full[w.joint * f..(w.joint + 1) * f];
        let sign = if w.upper { 1.0 } else { -1.0 };
        match w.quantity {
            LimitQuantity::Position => {
                let q = space.evaluate_basis(row, &basis)[0];
                let joint = &problem.model.joints[w.joint];
                let g = if w.upper { q - joint.upper } else { joint.lower - q };
                g / problem.position_scale(w.joint) + tolerance
            }
            LimitQuantity::Velocity => sign * space.evaluate_basis(row, &basis)[1] / problem.limits.velocity[w.joint] - 1.0 + tolerance,
            LimitQuantity::Torque => {
                let [q, qd, qdd] = self.state(&basis);
                let tau = rnea(&problem.model, self.dynamics, &q, &qd, &qdd)[w.joint];
                sign * tau / problem.limits.torque[w.joint] - 1.0 + tolerance
            }
        }
    }

    /// The instant of the largest constraint value of `w` in its window: a grid, then golden
    /// section between the best grid point's neighbours.
    fn largest_value_instant(&mut self, tolerance: f64, w: &LimitInstant) -> f64 {
        let h = (w.end - w.start) / WINDOW_POINTS as f64;
        let mut best = (w.start, f64::NEG_INFINITY);
        for i in 0..=WINDOW_POINTS {
            let t = w.start + h * i as f64;
            let g = self.value_at(tolerance, w, t);
            if g > best.1 {
                best = (t, g);
            }
        }
        let (mut lo, mut hi) = ((best.0 - h).max(w.start), (best.0 + h).min(w.end));
        let ratio = 0.5 * (5f64.sqrt() - 1.0);
        let (mut x1, mut x2) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
        let (mut g1, mut g2) = (self.value_at(tolerance, w, x1), self.value_at(tolerance, w, x2));
        for _ in 0..WINDOW_STEPS {
            if g1 > g2 {
                hi = x2;
                (x2, g2) = (x1, g1);
                x1 = hi - ratio * (hi - lo);
                g1 = self.value_at(tolerance, w, x1);
            } else {
                lo = x1;
                (x1, g1) = (x2, g2);
                x2 = lo + ratio * (hi - lo);
                g2 = self.value_at(tolerance, w, x2);
            }
        }
        for (t, g) in [(x1, g1), (x2, g2)] {
            if g > best.1 {
                best = (t, g);
            }
        }
        best.0
    }

    /// The constraint of `w` at its located instant: `(instant, value)`.
    pub fn located(&mut self, tolerance: f64, w: &LimitInstant) -> (f64, f64) {
        let t = self.largest_value_instant(tolerance, w);
        (t, self.value_at(tolerance, w, t))
    }

    /// Adds `factor` times `dg/dC` of the constraint of `w` at the instant `t` into the full
    /// coefficient row `full_row`.
    pub fn add_gradient(&mut self, w: &LimitInstant, t: f64, factor: f64, full_row: &mut [f64]) {
        let problem = self.problem;
        let space = problem.space();
        let basis = self.basis_at(t);
        let sign = if w.upper { 1.0 } else { -1.0 };
        match w.quantity {
            LimitQuantity::Position => add_state_row(space, &basis, w.joint, [factor * sign / problem.position_scale(w.joint), 0.0, 0.0, 0.0], full_row),
            LimitQuantity::Velocity => add_state_row(space, &basis, w.joint, [0.0, factor * sign / problem.limits.velocity[w.joint], 0.0, 0.0], full_row),
            LimitQuantity::Torque => {
                let n = problem.dof();
                let [q, qd, qdd] = self.state(&basis);
                rnea(&problem.model, self.dynamics, &q, &qd, &qdd);
                let mut weights = vec![0.0; n];
                weights[w.joint] = factor * sign / problem.limits.torque[w.joint];
                let (mut gq, mut gqd, mut gqdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
                rnea_adjoint(&problem.model, self.dynamics, &qd, &weights, &mut gq, &mut gqd, &mut gqdd);
                for j in 0..n {
                    add_state_row(space, &basis, j, [gq[j], gqd[j], gqdd[j], 0.0], full_row);
                }
            }
        }
    }
}

/// The joints whose coefficient blocks the gradient row of a limit instant fills.
pub fn row_joints(problem: &PlanningProblem, w: &LimitInstant) -> std::ops::Range<usize> {
    match w.quantity {
        LimitQuantity::Torque => 0..problem.dof(),
        _ => w.joint..w.joint + 1,
    }
}

/// The limit instants as rows of the SQP's linearisation at the same path, each however far from
/// binding: `(index, value, full gradient row)`, the index and value those of
/// [`limit_instant_terms`]'s values.
pub fn limit_instant_rows(path: &mut LimitPath, hard: &HardConstraints, terms: &AugmentedTerms) -> Vec<(usize, f64, Vec<f64>)> {
    let offset = terms.limit_offset();
    let mut rows = Vec::new();
    for (j, w) in terms.limit_instants.iter().enumerate() {
        let (t, value) = path.located(hard.tolerance, w);
        let mut full_row = vec![0.0; path.full.len()];
        path.add_gradient(w, t, 1.0, &mut full_row);
        rows.push((offset + j, value, full_row));
    }
    rows
}

/// The limit instants' part of the augmented Lagrangian (`hard_constraints::evaluate_augmented`, after the
/// clearance instants): `psi` summed, with `full_gradient` its gradient added there (full rows),
/// each value into `values` after the clearance instants'.
pub fn limit_instant_terms(path: &mut LimitPath, hard: &HardConstraints, terms: &AugmentedTerms, mut full_gradient: Option<&mut [f64]>, mut values: Option<&mut [f64]>) -> f64 {
    let offset = terms.limit_offset();
    let mut psi = 0.0;
    for (j, w) in terms.limit_instants.iter().enumerate() {
        let (t, g) = path.located(hard.tolerance, w);
        let (p, d) = phr(g, terms.multipliers[offset + j], terms.rho);
        if let (Some(full_gradient), true) = (full_gradient.as_deref_mut(), d != 0.0) {
            path.add_gradient(w, t, d, full_gradient);
        }
        if let Some(v) = values.as_deref_mut() {
            v[offset + j] = g;
        }
        psi += p;
    }
    psi
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::cost::CostWorkspace;
    use crate::objective::hard_constraints::evaluate_augmented;
    use crate::objective::linearize::free_row;
    use crate::path::spline::{initial_guess, BoundaryState};
    use crate::problem::{ActuatorLimits, HardConstraints};
    use crate::robot::model::park3r;

    /// park3r with finite joint limits, low torque limits and one limit instant of each kind.
    fn problem_with_instants() -> (PlanningProblem, AugmentedTerms, Vec<f64>) {
        let mut model = park3r();
        for joint in &mut model.joints {
            (joint.lower, joint.upper) = (-1.1, 1.1);
        }
        let p = PlanningProblem::new(
            model,
            vec![],
            BoundaryState::at_rest(vec![-1.0, -0.5, -0.5]),
            BoundaryState::at_rest(vec![1.0, 0.5, 0.5]),
            ActuatorLimits { torque: vec![1000.0, 150.0, 50.0], velocity: vec![2.5, 12.0, 12.0], jerk: vec![1000.0; 3] },
            1.0,
            8,
            12,
        )
        .with_constraints(Some(HardConstraints::default()));
        let mut free = initial_guess(p.space(), &p.start, &p.goal, p.samples());
        for (i, v) in free.iter_mut().enumerate() {
            *v += 0.2 * (i as f64 * 1.3).sin();
        }
        let mut terms = AugmentedTerms::new(&p, 20.0);
        for (quantity, joint, upper) in [(LimitQuantity::Position, 0, true), (LimitQuantity::Velocity, 0, true), (LimitQuantity::Torque, 1, false), (LimitQuantity::Torque, 2, true)] {
            assert!(terms.add_limit_instant(LimitInstant { start: 0.3, end: 0.7, joint, quantity, upper }));
        }
        // A clearance-free problem: a multiplier on every instant.
        let offset = terms.limit_offset();
        terms.multipliers[offset..].iter_mut().enumerate().for_each(|(i, m)| *m = 0.5 + i as f64);
        (p, terms, free)
    }

    #[test]
    fn limit_instants_gradient_matches_central_differences() {
        let (p, terms, free) = problem_with_instants();
        let mut ws = CostWorkspace::new(&p);
        let mut g = vec![0.0; free.len()];
        evaluate_augmented(&p, &free, &terms, &mut ws, Some(&mut g), None);
        let mut without = terms.clone();
        without.limit_instants.clear();
        without.multipliers.truncate(terms.limit_offset());
        let mut g_without = vec![0.0; free.len()];
        evaluate_augmented(&p, &free, &without, &mut ws, Some(&mut g_without), None);
        assert!(g.iter().zip(&g_without).any(|(a, b)| (a - b).abs() > 1e-3), "the instants must move the gradient");
        for i in 0..free.len() {
            let h = 1e-6;
            let mut x = free.clone();
            x[i] += h;
            let fp = evaluate_augmented(&p, &x, &terms, &mut ws, None, None).total;
            x[i] -= 2.0 * h;
            let fm = evaluate_augmented(&p, &x, &terms, &mut ws, None, None).total;
            let fd = (fp - fm) / (2.0 * h);
            assert!((fd - g[i]).abs() <= 1e-5 * (1.0 + fd.abs()), "coefficient {i}: exact {} vs differences {fd}", g[i]);
        }
    }

    #[test]
    fn limit_instant_rows_match_the_values_and_central_differences() {
        let (p, terms, free) = problem_with_instants();
        let mut ws = CostWorkspace::new(&p);
        let value_of = |ws: &mut CostWorkspace, x: &[f64]| {
            let mut values = vec![0.0; terms.constraint_count()];
            evaluate_augmented(&p, x, &terms, ws, None, Some(&mut values));
            values[terms.limit_offset()..].to_vec()
        };
        let full = p.space().expand(&free, &p.start, &p.goal);
        let full: Vec<f64> = (0..3).flat_map(|i| full.row(i).iter().cloned().collect::<Vec<_>>()).collect();
        let mut dynamics = DynamicsData::new(&p.model);
        let hard = p.constraints.clone().unwrap();
        let rows = limit_instant_rows(&mut LimitPath { problem: &p, full: &full, dynamics: &mut dynamics }, &hard, &terms);
        let values = value_of(&mut ws, &free);
        assert_eq!(rows.len(), 4);
        for (j, (index, value, full_row)) in rows.into_iter().enumerate() {
            assert_eq!(index, terms.limit_offset() + j);
            assert_eq!(value, values[j]);
            let mut full_row = full_row;
            let gradient = free_row(&p, &mut full_row, 0..3);
            for i in 0..free.len() {
                let h = 1e-6;
                let mut x = free.clone();
                x[i] += h;
                let plus = value_of(&mut ws, &x)[j];
                x[i] -= 2.0 * h;
                let minus = value_of(&mut ws, &x)[j];
                let fd = (plus - minus) / (2.0 * h);
                assert!((fd - gradient[i]).abs() <= 1e-5 * (1.0 + fd.abs()), "row {j} coefficient {i}: {} vs {fd}", gradient[i]);
            }
        }
    }

    #[test]
    fn a_clearance_instant_added_after_limit_instants_keeps_their_multipliers_last() {
        let (_, mut terms, _) = problem_with_instants();
        let before: Vec<f64> = terms.multipliers[terms.limit_offset()..].to_vec();
        assert!(terms.add_instant(crate::objective::cost::ConstraintInstant { start: 0.1, end: 0.2, pair: 0 }));
        assert_eq!(&terms.multipliers[terms.limit_offset()..], &before[..]);
        assert_eq!(terms.instant_family(terms.limit_offset() - 1), 3);
        assert_eq!(terms.instant_family(terms.limit_offset() + 2), LimitQuantity::Torque.family());
    }
}
