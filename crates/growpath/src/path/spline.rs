//! Quintic B-spline joint paths with fixed motion time (Park 1997, eqs. (4)-(9)).
//!
//! The path parameter is `s = beta t`, `s in [0, k]`, `beta = k / T`. Joint `i` follows
//! `theta_i(t) = sum_{j=-2}^{k+2} C_ij B_j(s)` (5), where `B_j` is the uniform quintic B-spline
//! centred at `s = j` with support `(j - 3, j + 3)`. The boundary conditions (4) (position,
//! velocity and acceleration at both ends) fix `C_-2..C_0` and `C_k..C_k+2`, leaving the free
//! coefficients `C_1..C_{k-1}` (6): a point of `R^{n(k-1)}` is a fixed-time point-to-point motion.
//!
//! Storage: a full coefficient row of a joint has `k + 5` entries, entry `c` holding `C_{c-2}`.
//! A free-coefficient vector is joint-major: entry `i (k - 1) + (j - 1)` holds `C_ij`.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix3x2, Vector3};

/// Number of basis functions that are non-zero on one knot interval (degree + 1).
pub const SUPPORT: usize = 6;

/// The smallest number of knot intervals `k` for which the two boundary eliminations are
/// independent: the start uses `C_1, C_2` and the end `C_{k-2}, C_{k-1}` as free coefficients.
pub const MIN_KNOT_INTERVALS: usize = 3;

/// Power-basis coefficients of the six quintic B-spline pieces on one knot interval, scaled by
/// 120: for local `t in [0, 1]` on interval `[i, i+1]`, row `r` is `B_{i-2+r}(i + t)`.
const PIECES: [[f64; 6]; 6] = [
    [1.0, -5.0, 10.0, -10.0, 5.0, -1.0],
    [26.0, -50.0, 20.0, 20.0, -20.0, 5.0],
    [66.0, 0.0, -60.0, 0.0, 30.0, -10.0],
    [26.0, 50.0, 20.0, -20.0, -20.0, 10.0],
    [1.0, 5.0, 10.0, 10.0, 5.0, -5.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
];

/// Values and `s`-derivatives up to the third of the six B-splines that are non-zero at `s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalBasis {
    /// Full-row index (`j + 2`) of the first of the six basis functions.
    pub first: usize,
    /// `derivatives[r][m]` is `d^r B_{first-2+m} / ds^r` at `s`.
    pub derivatives: [[f64; SUPPORT]; 4],
}

/// The basis functions of a spline with `k` knot intervals that are non-zero at `s in [0, k]`.
pub fn local_basis(k: usize, s: f64) -> LocalBasis {
    let interval = (s.floor().max(0.0) as usize).min(k - 1);
    let t = s - interval as f64;
    let mut derivatives = [[0.0; SUPPORT]; 4];
    for (row, piece) in PIECES.iter().enumerate() {
        let mut coefficients = *piece;
        for order in 0..4 {
            derivatives[order][row] = horner(&coefficients[..SUPPORT - order], t) / 120.0;
            differentiate(&mut coefficients);
        }
    }
    LocalBasis { first: interval, derivatives }
}

fn horner(coefficients: &[f64], t: f64) -> f64 {
    coefficients.iter().rev().fold(0.0, |acc, c| acc * t + c)
}

/// Replaces power-basis coefficients `c_0..c_5` by those of the derivative.
fn differentiate(coefficients: &mut [f64; 6]) {
    for p in 0..5 {
        coefficients[p] = coefficients[p + 1] * (p + 1) as f64;
    }
    coefficients[5] = 0.0;
}

/// Position, velocity and acceleration of every joint at one end of the motion (eq. (4)).
#[derive(Clone, Debug, PartialEq)]
pub struct BoundaryState {
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub acceleration: Vec<f64>,
}

impl BoundaryState {
    /// At rest at `position`.
    pub fn at_rest(position: Vec<f64>) -> Self {
        let n = position.len();
        BoundaryState { position, velocity: vec![0.0; n], acceleration: vec![0.0; n] }
    }
}

/// One end's elimination: `[C_a, C_a+1, C_a+2] = from_state [theta, theta'/beta, theta''/beta^2]
/// + from_free [C_b, C_b+1]`, with the two free coefficients next to the eliminated ones.
#[derive(Clone, Copy, Debug)]
struct EndElimination {
    from_state: Matrix3<f64>,
    from_free: Matrix3x2<f64>,
}

impl EndElimination {
    /// `basis` holds the `s`-derivatives of the five functions that do not vanish at the end,
    /// `eliminated` and `free` say which of those five columns are solved for and which stay free.
    fn new(basis: &[[f64; SUPPORT]; 4], eliminated: [usize; 3], free: [usize; 2]) -> Self {
        let solve_for = Matrix3::from_fn(|r, c| basis[r][eliminated[c]]);
        let given = Matrix3x2::from_fn(|r, c| basis[r][free[c]]);
        let inverse = solve_for.try_inverse().expect("the quintic B-spline boundary system is regular");
        EndElimination { from_state: inverse, from_free: -inverse * given }
    }
}

/// The quintic B-spline space of one problem: `k` knot intervals over the motion time `T`, with
/// the boundary conditions eliminated (eq. (6)).
#[derive(Clone, Debug)]
pub struct SplineSpace {
    knot_intervals: usize,
    time: f64,
    start: EndElimination,
    end: EndElimination,
}

impl SplineSpace {
    /// Panics if `knot_intervals < MIN_KNOT_INTERVALS` or `time` is not positive.
    pub fn new(knot_intervals: usize, time: f64) -> Self {
        assert!(knot_intervals >= MIN_KNOT_INTERVALS, "quintic B-spline path needs k >= {MIN_KNOT_INTERVALS}");
        assert!(time > 0.0 && time.is_finite(), "motion time must be positive");
        let k = knot_intervals;
        // At s = 0 (interval 0, t = 0) the columns are C_-2..C_3; C_3 vanishes there with its
        // first four derivatives. At s = k (interval k-1, t = 1) they are C_{k-3}..C_{k+2}.
        let at_start = local_basis(k, 0.0).derivatives;
        let at_end = local_basis(k, k as f64).derivatives;
        SplineSpace {
            knot_intervals: k,
            time,
            start: EndElimination::new(&at_start, [0, 1, 2], [3, 4]),
            end: EndElimination::new(&at_end, [3, 4, 5], [1, 2]),
        }
    }

    pub fn knot_intervals(&self) -> usize {
        self.knot_intervals
    }
    pub fn time(&self) -> f64 {
        self.time
    }
    /// `beta = k / T`, the factor of each time derivative (eqs. (7)-(9)).
    pub fn beta(&self) -> f64 {
        self.knot_intervals as f64 / self.time
    }
    /// Coefficients per joint, `k + 5`.
    pub fn full_len(&self) -> usize {
        self.knot_intervals + 5
    }
    /// Free coefficients per joint, `k - 1`.
    pub fn free_len(&self) -> usize {
        self.knot_intervals - 1
    }

    /// Scaled boundary values `[theta, theta'/beta, theta''/beta^2]` of one joint in `s`-units.
    fn scaled_state(&self, state: &BoundaryState, joint: usize) -> Vector3<f64> {
        let beta = self.beta();
        Vector3::new(state.position[joint], state.velocity[joint] / beta, state.acceleration[joint] / (beta * beta))
    }

    /// Full coefficient row of one joint from its free coefficients and boundary states.
    pub fn expand_joint(&self, free: &[f64], start: &BoundaryState, goal: &BoundaryState, joint: usize, full: &mut [f64]) {
        let k = self.knot_intervals;
        debug_assert_eq!(free.len(), k - 1);
        full[3..k + 2].copy_from_slice(free);
        let head = self.start.from_state * self.scaled_state(start, joint) + self.start.from_free * nalgebra::Vector2::new(free[0], free[1]);
        let tail = self.end.from_state * self.scaled_state(goal, joint) + self.end.from_free * nalgebra::Vector2::new(free[k - 3], free[k - 2]);
        full[0..3].copy_from_slice(head.as_slice());
        full[k + 2..k + 5].copy_from_slice(tail.as_slice());
    }

    /// The full `n x (k + 5)` coefficient matrix from a joint-major free-coefficient vector.
    pub fn expand(&self, free: &[f64], start: &BoundaryState, goal: &BoundaryState) -> DMatrix<f64> {
        let n = start.position.len();
        let mut full = DMatrix::zeros(n, self.full_len());
        let mut row = vec![0.0; self.full_len()];
        for joint in 0..n {
            self.expand_joint(&free[joint * self.free_len()..(joint + 1) * self.free_len()], start, goal, joint, &mut row);
            full.row_mut(joint).iter_mut().zip(&row).for_each(|(f, r)| *f = *r);
        }
        full
    }

    /// Chain rule through the elimination: from the gradient with respect to a joint's full
    /// coefficient row to the gradient with respect to its free coefficients.
    pub fn pull_back_joint(&self, full_gradient: &[f64], free_gradient: &mut [f64]) {
        let k = self.knot_intervals;
        free_gradient.copy_from_slice(&full_gradient[3..k + 2]);
        let head = Vector3::new(full_gradient[0], full_gradient[1], full_gradient[2]);
        let tail = Vector3::new(full_gradient[k + 2], full_gradient[k + 3], full_gradient[k + 4]);
        let head_free = self.start.from_free.transpose() * head;
        let tail_free = self.end.from_free.transpose() * tail;
        free_gradient[0] += head_free[0];
        free_gradient[1] += head_free[1];
        free_gradient[k - 3] += tail_free[0];
        free_gradient[k - 2] += tail_free[1];
    }

    /// Chain rule through the elimination to the boundary positions: from the gradient with
    /// respect to a joint's full coefficient row to `(d/d theta(0), d/d theta(T))` of that joint
    /// (the boundary velocities and accelerations held). The eliminated coefficients are affine in
    /// the boundary state (`[C_a, C_a+1, C_a+2] = from_state [theta, ...] + from_free [...]`), so
    /// this is exact: the first column of `from_state` against the three eliminated entries.
    pub fn pull_back_boundary_positions(&self, full_gradient: &[f64]) -> (f64, f64) {
        let k = self.knot_intervals;
        let head = Vector3::new(full_gradient[0], full_gradient[1], full_gradient[2]);
        let tail = Vector3::new(full_gradient[k + 2], full_gradient[k + 3], full_gradient[k + 4]);
        (self.start.from_state.column(0).dot(&head), self.end.from_state.column(0).dot(&tail))
    }

    /// Joint value and time derivatives up to the third at path parameter `s`, from a full row.
    pub fn evaluate_row(&self, full: &[f64], s: f64) -> [f64; 4] {
        self.evaluate_basis(full, &local_basis(self.knot_intervals, s))
    }

    /// Joint value and every non-zero time derivative (orders `0..=5`) at path parameter `s`, from
    /// a full row (at a knot, the one-sided value of the interval `s` starts, as
    /// [`local_basis`] takes it).
    pub fn evaluate_row_to_fifth(&self, full: &[f64], s: f64) -> [f64; 6] {
        let k = self.knot_intervals;
        let interval = (s.floor().max(0.0) as usize).min(k - 1);
        let t = s - interval as f64;
        let (beta, coefficients) = (self.beta(), &full[interval..interval + SUPPORT]);
        let mut out = [0.0; 6];
        for (piece, c) in PIECES.iter().zip(coefficients) {
            let mut power = *piece;
            let mut scale = c / 120.0;
            for (order, value) in out.iter_mut().enumerate() {
                *value += scale * horner(&power[..SUPPORT - order], t);
                differentiate(&mut power);
                scale *= beta;
            }
        }
        out
    }

    /// Joint value and time derivatives up to the third from a full row and a basis table entry.
    pub fn evaluate_basis(&self, full: &[f64], basis: &LocalBasis) -> [f64; 4] {
        let beta = self.beta();
        let coefficients = &full[basis.first..basis.first + SUPPORT];
        let mut out = [0.0; 4];
        let mut scale = 1.0;
        for order in 0..4 {
            out[order] = scale * basis.derivatives[order].iter().zip(coefficients).map(|(b, c)| b * c).sum::<f64>();
            scale *= beta;
        }
        out
    }

    /// Free coefficients of the path nearest in least squares, over `fit_points` evenly spaced
    /// instants, to `reference(joint, t)`, with the boundary states held exactly.
    pub fn fit(&self, start: &BoundaryState, goal: &BoundaryState, fit_points: usize, reference: impl Fn(usize, f64) -> f64) -> Vec<f64> {
        let n = start.position.len();
        let (m, k) = (self.free_len(), self.knot_intervals);
        let mut free = vec![0.0; n * m];
        let mut row = vec![0.0; self.full_len()];
        for joint in 0..n {
            // The path is affine in the free coefficients: value = offset + design * free.
            let value_at = |free_joint: &[f64], row: &mut Vec<f64>, s: f64| {
                self.expand_joint(free_joint, start, goal, joint, row);
                self.evaluate_row(row, s)[0]
            };
            let points: Vec<f64> = (0..fit_points).map(|p| k as f64 * p as f64 / (fit_points - 1) as f64).collect();
            let zero = vec![0.0; m];
            let offset: Vec<f64> = points.iter().map(|&s| value_at(&zero, &mut row, s)).collect();
            let mut design = DMatrix::zeros(fit_points, m);
            let mut unit = vec![0.0; m];
            for c in 0..m {
                unit[c] = 1.0;
                for (p, &s) in points.iter().enumerate() {
                    design[(p, c)] = value_at(&unit, &mut row, s) - offset[p];
                }
                unit[c] = 0.0;
            }
            let target = DVector::from_iterator(fit_points, points.iter().zip(&offset).map(|(&s, o)| reference(joint, s / self.beta()) - o));
            let solution = design.svd(true, true).solve(&target, 1e-14).expect("least-squares fit of the initial path");
            free[joint * m..(joint + 1) * m].copy_from_slice(solution.as_slice());
        }
        free
    }
}

/// Adds `factor` times the chain rule of one instant's state derivatives (`by_order[joint]` with
/// respect to q, qd, qdd, jerk) into the full coefficient row `full_row` (as `objective::cost`'s sample gradients), `f = k + 5` entries per joint.
pub fn add_state_row(space: &SplineSpace, basis: &LocalBasis, joint: usize, by_order: [f64; 4], full_row: &mut [f64]) {
    let (f, beta) = (space.full_len(), space.beta());
    let scaled = [by_order[0], by_order[1] * beta, by_order[2] * beta * beta, by_order[3] * beta * beta * beta];
    let row = &mut full_row[joint * f + basis.first..joint * f + basis.first + SUPPORT];
    for (order, weight) in scaled.iter().enumerate() {
        if *weight != 0.0 {
            for (r, b) in row.iter_mut().zip(&basis.derivatives[order]) {
                *r += weight * b;
            }
        }
    }
}


/// Joint `i` of the quintic polynomial that meets both boundary states in time `T`: the straight
/// line in joint space with the minimum-jerk time profile when both ends are at rest.
pub fn quintic_polynomial(start: &BoundaryState, goal: &BoundaryState, time: f64, joint: usize, t: f64) -> f64 {
    let (p0, v0, a0) = (start.position[joint], start.velocity[joint] * time, start.acceleration[joint] * time * time);
    let (p1, v1, a1) = (goal.position[joint], goal.velocity[joint] * time, goal.acceleration[joint] * time * time);
    // Hermite quintic on tau in [0, 1] with the end values and (time-scaled) derivatives.
    let c3 = 10.0 * (p1 - p0) - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1;
    let c4 = -15.0 * (p1 - p0) + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1;
    let c5 = 6.0 * (p1 - p0) - 3.0 * (v0 + v1) - 0.5 * (a0 - a1);
    let tau = t / time;
    p0 + tau * (v0 + tau * (0.5 * a0 + tau * (c3 + tau * (c4 + tau * c5))))
}

/// The paper's initial guess (PAPER.md, section 4): the quintic polynomial path projected onto
/// the spline space by least squares at the `l + 1` samples (and never fewer than `2k` points).
pub fn initial_guess(space: &SplineSpace, start: &BoundaryState, goal: &BoundaryState, samples: usize) -> Vec<f64> {
    let points = (samples + 1).max(2 * space.knot_intervals());
    space.fit(start, goal, points, |joint, t| quintic_polynomial(start, goal, space.time(), joint, t))
}
