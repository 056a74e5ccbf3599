//! The SQP's convex subproblem ([`super::sqp`]): an l1-penalised QP in a box trust region
//!
//! `min_d g^T d + 1/2 d^T H d + mu sum_j max(0, c_j + a_j^T d)  s.t.  |d|_inf <= Delta`,
//!
//! (`H` the Gauss-Newton Hessian of `J_d`, `a_j` the gradient rows of the near-active
//! constraints with values `c_j`), solved by the dual active-set method of Goldfarb and Idnani
//! ("A numerically stable dual method for solving strictly convex quadratic programs", Math.
//! Programming 27, 1983), extended to the l1 rows by bounded multipliers, and by Clarabel's
//! interior point where that fails (and as the tests' reference).
//!
//! The l1 rows. `mu max(0, z) = mu z + mu max(0, -z)`: a row is kept in one of two modes, the
//! constraint `z_j <= 0` with a multiplier in `[0, mu]` (lower), or the linear term `mu a_j` in
//! the objective and the reversed constraint `-z_j <= 0` with a multiplier in `[0, mu]` (upper,
//! the row violated at the optimum). The dual method starts from the unconstrained minimum with
//! every row in the lower mode (multipliers 0: dual feasible) and adds the most violated
//! constraint (distance `violation / |a_j|` in `d`) until none is violated. A multiplier that
//! reaches `mu` on the way flips its row to the other mode (the linear term absorbs `mu a_j`,
//! the reversed constraint starts at multiplier 0 and is inactive): the current point stays the
//! minimiser over the active set, and the dual objective still increases. The box rows are
//! ordinary constraints with unbounded multipliers. The factorisation is Goldfarb and Idnani's
//! `J = L^-T Q`, `J^T N = [R; 0]` (`H = L L^T`), updated by Givens rotations when a
//! constraint is added or dropped; at the end two steps of iterative refinement on the final
//! active set, and a check of the KKT conditions (else the interior point is used).
//!
//! Why hand-written: the crates that exist are no fit. `quadprog` (Goldfarb-Idnani, pure Rust) is
//! GPL-2.0 (this crate is MIT); `osqp` (ADMM, first order) is typically accurate to 1e-3 to 1e-5
//! without its polishing, not the 1e-9 the SQP's predicted decreases need; `quadprogpp` (bindings
//! to QuadProg++, on ndarray 0.15) has no l1 rows, and Goldfarb-Idnani needs a strictly convex
//! objective, so its slacks must be variables with a small curvature (1e-8): n + r variables
//! instead of n (35 free coefficients on the cells, r up to 230 rows), and an objective off by up
//! to 1.5e-5 relative. Measured on the SQP's own QPs (recorded from one certified solve each,
//! hard limits, 1 cm margin; callgrind, instructions per QP, the rows no step in the box can
//! violate left out for every solver):
//!
//! | cell | QPs | Clarabel (before) | QuadProg++, slacks as variables | this module |
//! |---|---|---|---|---|
//! | benchmarks/cells/panda_pillar.toml | 108 | 10.2e6 | 6.4e6 | 1.19e6 |
//! | benchmarks/cells/panda_shelves.toml | 58 | 16.5e6 | 79e6 | 0.99e6 |
//!
//! The whole certified solve: panda_pillar 3.26e9 -> 2.28e9 instructions, panda_shelves
//! 3.10e9 -> 2.21e9. No QP of either fell back to Clarabel.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;

use crate::objective::linearize::ConstraintRow;

/// The optimum of the convex subproblem.
#[derive(Clone, Debug)]
pub struct QpStep {
    /// The step `d` in the free coefficients.
    pub step: Vec<f64>,
    /// The slacks `t_j` of the rows (their linearised violations).
    pub slacks: Vec<f64>,
    /// The multipliers of the rows `g_j + G_j d <= t_j` (at most `mu`).
    pub multipliers: Vec<f64>,
    /// `g^T d + 1/2 d^T H d + mu sum t_j` at the optimum.
    pub objective: f64,
    /// The solver's iterations: constraints added and dropped (active set), or interior-point
    /// iterations (where the active-set method failed).
    pub iterations: u32,
    /// Which method solved it.
    pub method: QpMethod,
}

/// The method that solved a QP.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpMethod {
    ActiveSet,
    InteriorPoint,
}

/// Solves `min_d gradient^T d + 1/2 d^T hessian d + penalty sum_j t_j` subject to
/// `row_j.value + row_j.gradient^T d <= t_j`, `t_j >= 0` and `|d_i| <= trust`: by the dual
/// active-set method, else by Clarabel (the figures in the module's doc). A row that no step in the box can violate
/// (`value + trust |gradient|_1 <= 0`) has `t_j = 0` and no multiplier whatever `d`: it is
/// left out of the QP (its slack and multiplier are 0). `None` when neither reports a solution.
pub fn solve_qp(hessian: &DMatrix<f64>, gradient: &[f64], rows: &[ConstraintRow], penalty: f64, trust: f64) -> Option<QpStep> {
    let reachable: Vec<usize> = (0..rows.len()).filter(|&j| rows[j].value + trust * rows[j].gradient.iter().map(|g| g.abs()).sum::<f64>() > 0.0).collect();
    let kept: Vec<&ConstraintRow> = reachable.iter().map(|&j| &rows[j]).collect();
    let step = solve_active_set(hessian, gradient, &kept, penalty, trust).or_else(|| solve_interior_point(hessian, gradient, &kept, penalty, trust))?;
    let mut multipliers = vec![0.0; rows.len()];
    for (k, &j) in reachable.iter().enumerate() {
        multipliers[j] = step.multipliers[k];
    }
    let slacks = rows.iter().map(|row| linearised(row, &step.step).max(0.0)).collect();
    Some(QpStep { slacks, multipliers, ..step })
}

/// [`solve_qp`] by Clarabel's interior point alone (every row passed): the reference.
pub fn solve_qp_interior_point(hessian: &DMatrix<f64>, gradient: &[f64], rows: &[ConstraintRow], penalty: f64, trust: f64) -> Option<QpStep> {
    let all: Vec<&ConstraintRow> = rows.iter().collect();
    solve_interior_point(hessian, gradient, &all, penalty, trust)
}

/// [`solve_qp`] by the dual active-set method alone (every row passed), `None` where it fails.
pub fn solve_qp_active_set(hessian: &DMatrix<f64>, gradient: &[f64], rows: &[ConstraintRow], penalty: f64, trust: f64) -> Option<QpStep> {
    let all: Vec<&ConstraintRow> = rows.iter().collect();
    solve_active_set(hessian, gradient, &all, penalty, trust)
}

fn linearised(row: &ConstraintRow, step: &[f64]) -> f64 {
    row.value + dot(&row.gradient, step)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The objective `g^T d + 1/2 d^T H d + mu sum_j max(0, c_j + a_j^T d)` at `step`.
pub fn qp_objective(hessian: &DMatrix<f64>, gradient: &[f64], rows: &[&ConstraintRow], penalty: f64, step: &[f64]) -> f64 {
    let n = step.len();
    let quadratic: f64 = (0..n).map(|i| step[i] * (gradient[i] + 0.5 * (0..n).map(|j| hessian[(i, j)] * step[j]).sum::<f64>())).sum();
    quadratic + penalty * rows.iter().map(|row| linearised(row, step).max(0.0)).sum::<f64>()
}

/// The Hessian's regularisation (both methods): `1e-10 (1 + max_i |H_ii|)` on the diagonal.
fn regularisation(hessian: &DMatrix<f64>) -> f64 {
    1e-10 * (1.0 + (0..hessian.nrows()).map(|i| hessian[(i, i)].abs()).fold(0.0, f64::max))
}

fn finish(hessian: &DMatrix<f64>, gradient: &[f64], rows: &[&ConstraintRow], penalty: f64, trust: f64, step: &[f64], multipliers: Vec<f64>, iterations: u32, method: QpMethod) -> QpStep {
    let step: Vec<f64> = step.iter().map(|d| d.clamp(-trust, trust)).collect();
    // The slacks at the (clamped) step: the linearised violations.
    let slacks: Vec<f64> = rows.iter().map(|row| linearised(row, &step).max(0.0)).collect();
    let objective = qp_objective(hessian, gradient, rows, penalty, &step);
    QpStep { step, slacks, multipliers, objective, iterations, method }
}

/// The dual method's state: constraints `n_i^T d >= b_i`, rows `0..r` (with their modes), then
/// the box, `-d_i >= -Delta` at `r + 2i` and `d_i >= -Delta` at `r + 2i + 1`.
struct DualActiveSet<'a> {
    rows: &'a [&'a ConstraintRow],
    penalty: f64,
    trust: f64,
    n: usize,
    /// The Hessian's diagonal shift (0 where it is positive definite).
    shift: f64,
    /// `+1` lower mode (`n = -a_j`, `b = c_j`), `-1` upper (`n = a_j`, `b = -c_j`).
    sign: Vec<f64>,
    /// The linear term: the gradient plus `mu a_j` of every row in the upper mode.
    linear: Vec<f64>,
    /// `J = L^-T Q` (columns), `R` upper triangular in its first `q` columns.
    j: DMatrix<f64>,
    r: DMatrix<f64>,
    /// The active constraints in the order of `R`'s columns, and their multipliers.
    active: Vec<usize>,
    multipliers: Vec<f64>,
    is_active: Vec<bool>,
    x: Vec<f64>,
    /// `|a_j|` of the rows, and each constraint's violation tolerance (distance in `d`).
    row_norms: Vec<f64>,
    tolerance: Vec<f64>,
    changes: u32,
}

/// Relative tolerance of a violation (distance in `d`, relative to `Delta + |c_j| / |a_j|`).
const VIOLATION_TOLERANCE: f64 = 1e-14;
/// A new constraint whose normal lies in the span of the active ones to this relative precision
/// (in the metric of `H^-1`) is treated as dependent: no full step.
const DEPENDENCE: f64 = 1e-10;

fn solve_active_set(hessian: &DMatrix<f64>, gradient: &[f64], rows: &[&ConstraintRow], penalty: f64, trust: f64) -> Option<QpStep> {
    let mut solver = DualActiveSet::new(hessian, gradient, rows, penalty, trust)?;
    solver.solve()?;
    solver.refine(hessian);
    solver.refine(hessian);
    let multipliers = solver.row_multipliers();
    solver.kkt_holds(hessian).then(|| finish(hessian, gradient, rows, penalty, trust, &solver.x, multipliers, solver.changes, QpMethod::ActiveSet))
}

/// Givens rotation `(c, s)` with `c a + s b = h`, `-s a + c b = 0`.
fn givens(a: f64, b: f64) -> (f64, f64) {
    let h = a.hypot(b);
    if h == 0.0 {
        (1.0, 0.0)
    } else {
        (a / h, b / h)
    }
}

/// Columns `k`, `l` of `m` replaced by `c m_k + s m_l`, `-s m_k + c m_l`.
fn rotate_columns(m: &mut DMatrix<f64>, k: usize, l: usize, c: f64, s: f64) {
    let rows = m.nrows();
    let (a, b) = m.as_mut_slice().split_at_mut(l * rows);
    let (ck, cl) = (&mut a[k * rows..(k + 1) * rows], &mut b[..rows]);
    for (x, y) in ck.iter_mut().zip(cl.iter_mut()) {
        let (u, v) = (*x, *y);
        *x = c * u + s * v;
        *y = -s * u + c * v;
    }
}

impl<'a> DualActiveSet<'a> {
    fn new(hessian: &DMatrix<f64>, gradient: &[f64], rows: &'a [&'a ConstraintRow], penalty: f64, trust: f64) -> Option<Self> {
        let n = gradient.len();
        // The Hessian as it is where it is positive definite (the Gauss-Newton Hessians of
        // the cells are: eigenvalues 0.07 to 1.2), else with the interior point's regularisation.
        let (l, shift) = match hessian.clone().cholesky() {
            Some(c) => (c.unpack(), 0.0),
            None => {
                let shift = regularisation(hessian);
                (DMatrix::from_fn(n, n, |i, k| hessian[(i, k)] + if i == k { shift } else { 0.0 }).cholesky()?.unpack(), shift)
            }
        };
        // J = L^-T: the inverse of the upper triangle L^T.
        let j = l.transpose().solve_upper_triangular(&DMatrix::identity(n, n))?;
        // The unconstrained minimum -H^-1 g = -J J^T g.
        let jtg = j.tr_mul(&nalgebra::DVector::from_column_slice(gradient));
        let x: Vec<f64> = (j.clone() * jtg).iter().map(|v| -v).collect();
        let row_norms: Vec<f64> = rows.iter().map(|row| dot(&row.gradient, &row.gradient).sqrt().max(1e-300)).collect();
        let mut tolerance: Vec<f64> = rows.iter().zip(&row_norms).map(|(row, norm)| VIOLATION_TOLERANCE * (trust + row.value.abs() / norm)).collect();
        tolerance.extend(std::iter::repeat_n(VIOLATION_TOLERANCE * trust, 2 * n));
        let m = rows.len() + 2 * n;
        Some(DualActiveSet {
            rows,
            penalty,
            trust,
            n,
            shift,
            sign: vec![1.0; rows.len()],
            linear: gradient.to_vec(),
            j,
            r: DMatrix::zeros(n, n),
            active: Vec::with_capacity(n),
            multipliers: Vec::with_capacity(n),
            is_active: vec![false; m],
            x,
            row_norms,
            tolerance,
            changes: 0,
        })
    }

    fn count(&self) -> usize {
        self.rows.len() + 2 * self.n
    }

    fn is_row(&self, i: usize) -> bool {
        i < self.rows.len()
    }

    /// `n_i^T x - b_i` (negative: violated) and `|n_i|`.
    fn slack(&self, i: usize, x: &[f64]) -> (f64, f64) {
        if self.is_row(i) {
            (-self.sign[i] * linearised(self.rows[i], x), self.row_norms[i])
        } else {
            let k = i - self.rows.len();
            let v = x[k / 2];
            (if k % 2 == 0 { self.trust - v } else { self.trust + v }, 1.0)
        }
    }

    /// `J^T n_i`.
    fn project(&self, i: usize, out: &mut [f64]) {
        let n = self.n;
        let js = self.j.as_slice();
        if self.is_row(i) {
            let (a, sign) = (&self.rows[i].gradient, -self.sign[i]);
            for (k, o) in out.iter_mut().enumerate() {
                *o = sign * dot(&js[k * n..(k + 1) * n], a);
            }
        } else {
            let k = i - self.rows.len();
            let (row, sign) = (k / 2, if k % 2 == 0 { -1.0 } else { 1.0 });
            for (c, o) in out.iter_mut().enumerate() {
                *o = sign * js[c * n + row];
            }
        }
    }

    /// The normal `n_i` added to `out` times `scale`.
    fn add_normal(&self, i: usize, scale: f64, out: &mut [f64]) {
        if self.is_row(i) {
            let s = -self.sign[i] * scale;
            for (o, a) in out.iter_mut().zip(&self.rows[i].gradient) {
                *o += s * a;
            }
        } else {
            let k = i - self.rows.len();
            out[k / 2] += if k % 2 == 0 { -scale } else { scale };
        }
    }

    /// The most violated inactive constraint (relative to its tolerance), if any.
    fn most_violated(&self) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for i in 0..self.count() {
            if self.is_active[i] {
                continue;
            }
            let (s, norm) = self.slack(i, &self.x);
            let distance = -s / norm;
            if distance > self.tolerance[i] && best.is_none_or(|(_, d)| distance > d) {
                best = Some((i, distance));
            }
        }
        best
    }

    /// Row `i` to its other mode: the linear term takes `mu a_i`.
    fn flip(&mut self, i: usize) {
        let s = self.sign[i] * self.penalty;
        for (c, a) in self.linear.iter_mut().zip(&self.rows[i].gradient) {
            *c += s * a;
        }
        self.sign[i] = -self.sign[i];
    }

    /// The Goldfarb-Idnani iterations; `None` on failure (infeasible box, iteration limit).
    fn solve(&mut self) -> Option<()> {
        let n = self.n;
        let limit = 10 * (self.count() + n) + 100;
        let mut d = vec![0.0; n];
        let mut z = vec![0.0; n];
        let mut r = vec![0.0; n];
        'outer: loop {
            let Some((p, _)) = self.most_violated() else { return Some(()) };
            let mut multiplier = 0.0;
            loop {
                self.changes += 1;
                if self.changes as usize > limit {
                    return None;
                }
                let q = self.active.len();
                self.project(p, &mut d);
                // z = J2 d2 (the primal direction), r = R^-1 d1 (the active multipliers' rate).
                z.iter_mut().for_each(|v| *v = 0.0);
                for k in q..n {
                    let col = &self.j.as_slice()[k * n..(k + 1) * n];
                    for (zi, ji) in z.iter_mut().zip(col) {
                        *zi += d[k] * ji;
                    }
                }
                for k in (0..q).rev() {
                    let mut v = d[k];
                    for l in k + 1..q {
                        v -= self.r[(k, l)] * r[l];
                    }
                    r[k] = v / self.r[(k, k)];
                }
                let d2: f64 = d[q..].iter().map(|v| v * v).sum();
                let dd: f64 = d.iter().map(|v| v * v).sum();
                // The partial step: an active multiplier reaching 0 (or mu, rows).
                let mut partial = f64::INFINITY;
                let mut leaving: Option<(usize, bool)> = None;
                for k in 0..q {
                    let bound = if r[k] > 0.0 {
                        Some((self.multipliers[k] / r[k], false))
                    } else if r[k] < 0.0 && self.is_row(self.active[k]) {
                        Some(((self.penalty - self.multipliers[k]) / -r[k], true))
                    } else {
                        None
                    };
                    if let Some((t, upper)) = bound {
                        if t < partial {
                            partial = t.max(0.0);
                            leaving = Some((k, upper));
                        }
                    }
                }
                let own_bound = if self.is_row(p) { (self.penalty - multiplier).max(0.0) } else { f64::INFINITY };
                let (s_p, _) = self.slack(p, &self.x);
                let full = if d2 > DEPENDENCE * DEPENDENCE * dd { (-s_p / d2).max(0.0) } else { f64::INFINITY };
                let t = partial.min(own_bound).min(full);
                if !t.is_finite() {
                    return None;
                }
                // The step: x += t z, active multipliers -= t r, the new one += t.
                for (xi, zi) in self.x.iter_mut().zip(&z) {
                    *xi += t * zi;
                }
                for k in 0..q {
                    self.multipliers[k] -= t * r[k];
                }
                multiplier += t;
                if t == full {
                    self.add(p, multiplier, &mut d);
                    continue 'outer;
                }
                if t == own_bound {
                    self.flip(p);
                    continue 'outer;
                }
                let (k, upper) = leaving.expect("a partial step has a leaving constraint");
                let i = self.active[k];
                self.drop(k);
                if upper {
                    self.flip(i);
                }
            }
        }
    }

    /// Adds constraint `p` with its multiplier; `d = J^T n_p` (destroyed).
    fn add(&mut self, p: usize, multiplier: f64, d: &mut [f64]) {
        let (n, q) = (self.n, self.active.len());
        for k in (q + 1..n).rev() {
            if d[k] != 0.0 {
                let (c, s) = givens(d[k - 1], d[k]);
                d[k - 1] = c * d[k - 1] + s * d[k];
                d[k] = 0.0;
                rotate_columns(&mut self.j, k - 1, k, c, s);
            }
        }
        for (k, v) in d.iter().enumerate().take(q + 1) {
            self.r[(k, q)] = *v;
        }
        self.active.push(p);
        self.multipliers.push(multiplier);
        self.is_active[p] = true;
    }

    /// Drops the active constraint at position `k`; `R` back to upper triangular by rotations.
    fn drop(&mut self, k: usize) {
        let q = self.active.len();
        let i = self.active.remove(k);
        self.multipliers.remove(k);
        self.is_active[i] = false;
        for col in k + 1..q {
            for row in 0..=col {
                self.r[(row, col - 1)] = self.r[(row, col)];
            }
        }
        for row in 0..q {
            self.r[(row, q - 1)] = 0.0;
        }
        for l in k..q - 1 {
            let (c, s) = givens(self.r[(l, l)], self.r[(l + 1, l)]);
            for col in l..q - 1 {
                let (a, b) = (self.r[(l, col)], self.r[(l + 1, col)]);
                self.r[(l, col)] = c * a + s * b;
                self.r[(l + 1, col)] = -s * a + c * b;
            }
            self.r[(l + 1, l)] = 0.0;
            rotate_columns(&mut self.j, l, l + 1, c, s);
        }
    }

    /// One step of iterative refinement of the KKT system on the active set:
    /// `H x + c = N u`, `N^T x = b`, in the coordinates `x = J y` (`J^T H J = I`).
    fn refine(&mut self, hessian: &DMatrix<f64>) {
        let (n, q) = (self.n, self.active.len());
        // rho = H x + c - N u; e = N^T x - b (the active slacks).
        let mut rho: Vec<f64> = (0..n).map(|i| self.linear[i] + self.shift * self.x[i] + (0..n).map(|k| hessian[(i, k)] * self.x[k]).sum::<f64>()).collect();
        for k in 0..q {
            self.add_normal(self.active[k], -self.multipliers[k], &mut rho);
        }
        let e: Vec<f64> = self.active.iter().map(|&i| self.slack(i, &self.x).0).collect();
        // J^T rho, then dy1 = -R^-T e, dy2 = -(J^T rho)_2, du = R^-1 (dy1 + (J^T rho)_1).
        let js = self.j.as_slice();
        let jr: Vec<f64> = (0..n).map(|k| dot(&js[k * n..(k + 1) * n], &rho)).collect();
        let mut dy = vec![0.0; n];
        for k in 0..q {
            let mut v = -e[k];
            for l in 0..k {
                v -= self.r[(l, k)] * dy[l];
            }
            dy[k] = v / self.r[(k, k)];
        }
        for k in q..n {
            dy[k] = -jr[k];
        }
        let mut du = vec![0.0; q];
        for k in (0..q).rev() {
            let mut v = dy[k] + jr[k];
            for l in k + 1..q {
                v -= self.r[(k, l)] * du[l];
            }
            du[k] = v / self.r[(k, k)];
        }
        for k in 0..n {
            let col = &js[k * n..(k + 1) * n];
            for (xi, ji) in self.x.iter_mut().zip(col) {
                *xi += dy[k] * ji;
            }
        }
        for k in 0..q {
            self.multipliers[k] += du[k];
        }
    }

    /// The multipliers of the rows `c_j + a_j^T d <= t_j` in `[0, mu]`.
    fn row_multipliers(&self) -> Vec<f64> {
        let mut out: Vec<f64> = self.sign.iter().map(|&s| if s > 0.0 { 0.0 } else { self.penalty }).collect();
        for (k, &i) in self.active.iter().enumerate() {
            if self.is_row(i) {
                let u = self.multipliers[k].clamp(0.0, self.penalty);
                out[i] = if self.sign[i] > 0.0 { u } else { self.penalty - u };
            }
        }
        out
    }

    /// Every constraint met to its tolerance, every multiplier within its bounds (to 1e-9 mu).
    fn kkt_holds(&self, hessian: &DMatrix<f64>) -> bool {
        let n = self.n;
        let mut rho: Vec<f64> = (0..n).map(|i| self.linear[i] + self.shift * self.x[i] + (0..n).map(|k| hessian[(i, k)] * self.x[k]).sum::<f64>()).collect();
        let mut scale = self.linear.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for k in 0..self.active.len() {
            self.add_normal(self.active[k], -self.multipliers[k], &mut rho);
            scale = scale.max(self.multipliers[k].abs() * self.slack(self.active[k], &self.x).1);
        }
        let stationary = rho.iter().all(|v| v.abs() <= 1e-9 * scale.max(1e-300));
        let feasible = (0..self.count()).all(|i| -self.slack(i, &self.x).0 / self.slack(i, &self.x).1 <= 10.0 * self.tolerance[i]);
        let slack = 1e-9 * self.penalty.max(1.0);
        let bounded = self.active.iter().zip(&self.multipliers).all(|(&i, &u)| u >= -slack && (!self.is_row(i) || u <= self.penalty + slack));
        stationary && feasible && bounded && self.x.iter().all(|v| v.is_finite())
    }
}

fn solve_interior_point(hessian: &DMatrix<f64>, gradient: &[f64], rows: &[&ConstraintRow], penalty: f64, trust: f64) -> Option<QpStep> {
    interior_point(hessian, gradient, rows, penalty, trust, DefaultSettings { verbose: false, max_iter: 200, ..DefaultSettings::default() })
}

/// Clarabel on the QP with the slacks as variables: `P` the upper triangle of the (regularised)
/// Hessian, zero on the slacks; `A x + s = b`, `s >= 0`: the rows, the slacks' signs, the box.
pub(crate) fn interior_point(hessian: &DMatrix<f64>, gradient: &[f64], rows: &[&ConstraintRow], penalty: f64, trust: f64, settings: DefaultSettings<f64>) -> Option<QpStep> {
    let n = gradient.len();
    let r = rows.len();
    let variables = n + r;
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    let regular = regularisation(hessian);
    for j in 0..n {
        for i in 0..=j {
            let v = hessian[(i, j)] + if i == j { regular } else { 0.0 };
            if v != 0.0 {
                pi.push(i);
                pj.push(j);
                pv.push(v);
            }
        }
    }
    let p = CscMatrix::new_from_triplets(variables, variables, pi, pj, pv);
    let mut q = gradient.to_vec();
    q.extend(std::iter::repeat_n(penalty, r));
    let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (j, row) in rows.iter().enumerate() {
        for (i, v) in row.gradient.iter().enumerate() {
            if *v != 0.0 {
                ai.push(j);
                aj.push(i);
                av.push(*v);
            }
        }
        ai.push(j);
        aj.push(n + j);
        av.push(-1.0);
        b.push(-row.value);
    }
    for j in 0..r {
        ai.push(r + j);
        aj.push(n + j);
        av.push(-1.0);
        b.push(0.0);
    }
    for i in 0..n {
        for (k, sign) in [(0, 1.0), (1, -1.0)] {
            ai.push(2 * r + 2 * i + k);
            aj.push(i);
            av.push(sign);
            b.push(trust);
        }
    }
    let constraints = b.len();
    let a = CscMatrix::new_from_triplets(constraints, variables, ai, aj, av);
    let cones = [SupportedConeT::NonnegativeConeT(constraints)];
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    let solution = &solver.solution;
    if !matches!(solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
        return None;
    }
    let multipliers = solution.z[..r].to_vec();
    Some(finish(hessian, gradient, rows, penalty, trust, &solution.x[..n], multipliers, solution.iterations, QpMethod::InteriorPoint))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::cost::CostWorkspace;
    use crate::objective::linearize::{linearize, NearActive};
    use crate::path::spline::initial_guess;
    use crate::problem::{paper_example, HardConstraints};

    /// Clarabel to tight tolerances: the reference.
    fn reference(hessian: &DMatrix<f64>, gradient: &[f64], rows: &[ConstraintRow], penalty: f64, trust: f64) -> QpStep {
        let all: Vec<&ConstraintRow> = rows.iter().collect();
        let tight = DefaultSettings { verbose: false, max_iter: 500, tol_gap_abs: 1e-13, tol_gap_rel: 1e-13, tol_feas: 1e-13, tol_ktratio: 1e-11, ..DefaultSettings::default() };
        interior_point(hessian, gradient, &all, penalty, trust, tight).expect("Clarabel solves the reference")
    }

    /// The KKT conditions of the l1 QP at `qp`: multipliers in `[0, mu]`, 0 on rows strictly
    /// met and `mu` on rows violated (complementarity), the step in the box, and stationarity
    /// `g + H d + sum_j lambda_j a_j = -nu` with a box multiplier `nu_i` of the right sign, zero
    /// where `|d_i| < Delta`.
    fn assert_kkt(qp: &QpStep, hessian: &DMatrix<f64>, gradient: &[f64], rows: &[ConstraintRow], penalty: f64, trust: f64) {
        let n = gradient.len();
        let scale = 1.0 + gradient.iter().fold(0.0f64, |m, g| m.max(g.abs())) + penalty * rows.iter().map(|r| r.gradient.iter().fold(0.0f64, |m, g| m.max(g.abs()))).fold(0.0, f64::max);
        let tolerance = 1e-8 * scale;
        assert!(qp.step.iter().all(|d| d.abs() <= trust), "outside the box: {:?}", qp.step);
        let mut residual: Vec<f64> = (0..n).map(|i| gradient[i] + (0..n).map(|k| hessian[(i, k)] * qp.step[k]).sum::<f64>()).collect();
        for (row, &lambda) in rows.iter().zip(&qp.multipliers) {
            assert!((-1e-9 * penalty..=penalty * (1.0 + 1e-9)).contains(&lambda), "multiplier {lambda} outside [0, {penalty}]");
            let z = row.value + dot(&row.gradient, &qp.step);
            let row_scale = 1e-9 * (1.0 + row.value.abs() + trust * row.gradient.iter().map(|g| g.abs()).sum::<f64>());
            if z < -row_scale {
                assert!(lambda.abs() <= 1e-7 * penalty, "row met strictly ({z:e}) with multiplier {lambda}");
            }
            if z > row_scale {
                assert!((lambda - penalty).abs() <= 1e-7 * penalty, "row violated ({z:e}) with multiplier {lambda} below mu");
            }
            for (r, g) in residual.iter_mut().zip(&row.gradient) {
                *r += lambda * g;
            }
        }
        for (i, (&d, &r)) in qp.step.iter().zip(&residual).enumerate() {
            let at_upper = d >= trust * (1.0 - 1e-9);
            let at_lower = d <= -trust * (1.0 - 1e-9);
            let ok = if at_upper { r <= tolerance } else if at_lower { r >= -tolerance } else { r.abs() <= tolerance };
            assert!(ok, "stationarity {i}: residual {r:e} at d {d:e} (box {trust:e}, tolerance {tolerance:e})");
        }
        let slacks: f64 = rows.iter().map(|row| (row.value + dot(&row.gradient, &qp.step)).max(0.0)).sum();
        assert!((qp.objective - qp_objective(hessian, gradient, &rows.iter().collect::<Vec<_>>(), penalty, &qp.step)).abs() <= 1e-12 * (1.0 + qp.objective.abs()) + 1e-12 * penalty * slacks);
    }

    /// The active-set solution (no fallback) against the reference: the same objective to 1e-9
    /// relative and never worse (any step's l1 objective is at least the optimum), and the KKT
    /// conditions.
    fn assert_matches_reference(hessian: &DMatrix<f64>, gradient: &[f64], rows: &[ConstraintRow], penalty: f64, trust: f64) -> QpStep {
        let ours = solve_qp_active_set(hessian, gradient, rows, penalty, trust).expect("the active-set method solves it");
        let theirs = reference(hessian, gradient, rows, penalty, trust);
        let scale = 1.0 + theirs.objective.abs();
        // Never worse, but for the rounding of the rows' linearised values (on the active
        // rows, +-1e-16 each, times mu in the objective).
        let rounding: f64 = rows.iter().map(|row| row.gradient.len() as f64 * f64::EPSILON * (row.value.abs() + row.gradient.iter().zip(&ours.step).map(|(a, d)| (a * d).abs()).sum::<f64>())).sum();
        assert!(ours.objective <= theirs.objective + 1e-12 * scale + penalty * rounding, "active set {:.15e} above the interior point {:.15e}", ours.objective, theirs.objective);
        assert!(ours.objective >= theirs.objective - 1e-9 * scale, "active set {:.15e} far below the interior point {:.15e}", ours.objective, theirs.objective);
        assert_kkt(&ours, hessian, gradient, rows, penalty, trust);
        // Through solve_qp (unreachable rows left out): the same step, and still no fallback.
        let filtered = solve_qp(hessian, gradient, rows, penalty, trust).unwrap();
        assert_eq!(filtered.method, QpMethod::ActiveSet);
        assert!((filtered.objective - ours.objective).abs() <= 1e-12 * scale, "{} vs {}", filtered.objective, ours.objective);
        assert_kkt(&filtered, hessian, gradient, rows, penalty, trust);
        ours
    }

    /// A deterministic generator (xorshift64*), uniform in [-1, 1).
    struct Random(u64);
    impl Random {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    fn row(value: f64, gradient: &[f64]) -> ConstraintRow {
        ConstraintRow { index: 0, value, gradient: gradient.to_vec() }
    }

    #[test]
    fn random_qps_of_the_sqps_shape_match_the_interior_point() {
        // 49 coefficients, a Gauss-Newton Hessian 2 R^T R of 150 residuals, 300 rows in runs of
        // nearly parallel ones (a pair's clearance at neighbouring samples), values from
        // violated to far; trust regions from 1 to 1e-6 and penalties 10 to 1e4.
        let (n, residuals, r) = (49, 150, 300);
        let mut random = Random(0x9E37_79B9_7F4A_7C15);
        for case in 0..12 {
            let jacobian = DMatrix::from_fn(residuals, n, |_, _| random.next());
            let hessian = 2.0 * jacobian.tr_mul(&jacobian) / residuals as f64;
            let gradient: Vec<f64> = (0..n).map(|_| random.next()).collect();
            let mut rows = Vec::new();
            while rows.len() < r {
                let base: Vec<f64> = (0..n).map(|_| random.next()).collect();
                let value = 0.3 * random.next() - 0.1;
                for k in 0..5 {
                    let gradient: Vec<f64> = base.iter().map(|b| b + 0.01 * k as f64 * random.next()).collect();
                    rows.push(ConstraintRow { index: rows.len(), value: value + 0.01 * k as f64, gradient });
                }
            }
            let trust = [1.0, 0.1, 1e-2, 1e-4, 1e-6, 0.3][case % 6];
            let penalty = [10.0, 1e4][case / 6];
            let qp = assert_matches_reference(&hessian, &gradient, &rows, penalty, trust);
            assert!(qp.multipliers.iter().any(|m| *m > 0.0), "case {case}: some row binds");
        }
    }

    #[test]
    fn the_paper_examples_linearisations_match_the_interior_point() {
        // The SQP's own QPs: the paper's example with a 1 cm margin, linearised at the straight
        // initial guess (inside the obstacles: violated rows, an infeasible linearisation the
        // slacks absorb) and half-way to its solution, every trust region and penalty the SQP uses.
        let p = paper_example(20, 100).with_constraints(Some(HardConstraints { clearance: 0.01, ..HardConstraints::default() }));
        let start = initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let near = NearActive { limits: 0.1, clearance: 0.05 };
        let mut ws = CostWorkspace::new(&p);
        let lin = linearize(&p, &start, &[], near, &mut ws);
        assert!(lin.rows.len() > 20 && lin.rows.iter().any(|r| r.value > 0.0), "{} rows", lin.rows.len());
        for penalty in [10.0, 1e3, 1e6] {
            for trust in [1.0, 0.1, 1e-3, 1e-7] {
                let qp = assert_matches_reference(&lin.gauss_newton, &lin.gradient, &lin.rows, penalty, trust);
                // Half-way along the step, linearised again.
                if trust == 0.1 && penalty == 10.0 {
                    let midway: Vec<f64> = start.iter().zip(&qp.step).map(|(x, d)| x + 0.5 * d).collect();
                    let lin = linearize(&p, &midway, &[], near, &mut ws);
                    for trust in [0.1, 1e-2, 1e-5] {
                        assert_matches_reference(&lin.gauss_newton, &lin.gradient, &lin.rows, penalty, trust);
                    }
                }
            }
        }
    }

    #[test]
    fn redundant_rows_share_the_multiplier() {
        // min |d - (2, 2, 2)|^2 s.t. d1 + d2 <= 1, given three times (twice as is, once doubled):
        // d = (0.5, 0.5, 2), and the rows' multipliers (the third counted twice) sum to 3.
        let hessian = DMatrix::from_diagonal_element(3, 3, 2.0);
        let gradient = [-4.0, -4.0, -4.0];
        let rows = [row(-1.0, &[1.0, 1.0, 0.0]), row(-1.0, &[1.0, 1.0, 0.0]), row(-2.0, &[2.0, 2.0, 0.0])];
        let qp = assert_matches_reference(&hessian, &gradient, &rows, 100.0, 10.0);
        assert!((qp.step[0] - 0.5).abs() < 1e-12 && (qp.step[1] - 0.5).abs() < 1e-12 && (qp.step[2] - 2.0).abs() < 1e-12, "{qp:?}");
        let total = qp.multipliers[0] + qp.multipliers[1] + 2.0 * qp.multipliers[2];
        assert!((total - 3.0).abs() < 1e-10, "{qp:?}");
    }

    #[test]
    fn an_empty_row_set_is_the_box_constrained_minimum() {
        // min (d1 - 3)^2 + (d2 + 0.1)^2 + d1 d2 in |d| <= 1: d1 at the bound, d2 free.
        let hessian = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        let gradient = [-6.0, 0.2];
        let qp = assert_matches_reference(&hessian, &gradient, &[], 10.0, 1.0);
        // d1 = 1, 2 d2 + d1 + 0.2 = 0: d2 = -0.6.
        assert!((qp.step[0] - 1.0).abs() < 1e-14 && (qp.step[1] + 0.6).abs() < 1e-12, "{qp:?}");
        assert!(qp.slacks.is_empty() && qp.multipliers.is_empty());
    }

    #[test]
    fn an_infeasible_linearisation_is_absorbed_by_the_slacks() {
        // d1 <= -1 and d1 >= 1 at once, and d2 <= -5 beyond the box |d| <= 2: the slacks take
        // the violations. mu = 10: the contradictory pair costs 2 mu wherever d1 lies in [-1, 1],
        // the quadratic (d1 - 0.5)^2 decides d1 = 0.5; d2 = -2 with slack 3, every multiplier mu.
        let hessian = DMatrix::from_diagonal_element(2, 2, 2.0);
        let gradient = [-1.0, 0.0];
        let rows = [row(1.0, &[1.0, 0.0]), row(1.0, &[-1.0, 0.0]), row(5.0, &[0.0, 1.0])];
        let qp = assert_matches_reference(&hessian, &gradient, &rows, 10.0, 2.0);
        assert!((qp.step[0] - 0.5).abs() < 1e-12 && (qp.step[1] + 2.0).abs() < 1e-14, "{qp:?}");
        assert!((qp.slacks[0] - 1.5).abs() < 1e-12 && (qp.slacks[1] - 0.5).abs() < 1e-12 && (qp.slacks[2] - 3.0).abs() < 1e-12, "{qp:?}");
        assert!(qp.multipliers.iter().all(|m| (m - 10.0).abs() < 1e-12), "{qp:?}");
        // mu = 1: d2 = -1/2, where the row's price mu equals the quadratic's slope.
        let qp = assert_matches_reference(&hessian, &gradient, &rows, 1.0, 2.0);
        assert!((qp.step[0] - 0.5).abs() < 1e-12 && (qp.step[1] + 0.5).abs() < 1e-12, "{qp:?}");
    }

    #[test]
    fn a_row_active_at_a_corner_of_the_box() {
        // min |d - (5, 5)|^2 in |d| <= 1 with d1 + d2 <= 2: the row and both bounds meet at (1, 1)
        // (three constraints active in two dimensions: degenerate). Then the row cuts the corner,
        // d1 + d2 <= 1.5: d = (0.75, 0.75) on the row alone.
        let hessian = DMatrix::from_diagonal_element(2, 2, 2.0);
        let gradient = [-10.0, -10.0];
        for penalty in [1.0, 100.0] {
            let qp = assert_matches_reference(&hessian, &gradient, &[row(-2.0, &[1.0, 1.0])], penalty, 1.0);
            assert!((qp.step[0] - 1.0).abs() < 1e-14 && (qp.step[1] - 1.0).abs() < 1e-14, "{qp:?}");
        }
        let qp = assert_matches_reference(&hessian, &gradient, &[row(-1.5, &[1.0, 1.0])], 100.0, 1.0);
        assert!((qp.step[0] - 0.75).abs() < 1e-12 && (qp.step[1] - 0.75).abs() < 1e-12 && (qp.multipliers[0] - 8.5).abs() < 1e-10, "{qp:?}");
        // A penalty below the row's price: the row is given up (multiplier mu), the box binds.
        let qp = assert_matches_reference(&hessian, &gradient, &[row(-1.5, &[1.0, 1.0])], 1.0, 1.0);
        assert!((qp.step[0] - 1.0).abs() < 1e-14 && (qp.multipliers[0] - 1.0).abs() < 1e-12, "{qp:?}");
    }
}
