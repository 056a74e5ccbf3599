//! Jerk-limited retiming along a fixed geometric path: the limits of [`crate::retiming`] plus
//! `|qddd_i| <= j_i^max`, from rest to rest.
//!
//! # Why not TOPP-RA
//! TOPP-RA's `sddot` is piecewise constant, so the joint acceleration jumps at every grid point
//! and the jerk is impulsive. Here the time law is smooth: `x(s) = sdot^2` is a clamped cubic
//! B-spline in `s` ([`TimeLaw`], `M` uniform intervals on `[0, k]`, non-negative control
//! points), so `x''` and the jerk are continuous. The path must be at rest at both ends
//! (`q_s = 0` there, as the planner's paths are): the joints then start and stop with zero
//! velocity and acceleration whatever `x(0)`, `x(k)` are, so these are free (a jerk-limited
//! start from `x(0) = 0` would be needlessly slow: with `q - q(0) ~ s^3` the fastest start has
//! `s ~ t`). With `sddot = x'/2` and `sdddot = sdot x''/2`:
//!
//! ```text
//! qd   = q_s sqrt(x)                                         (linear in x under the square)
//! qdd  = q_s x'/2 + q_ss x                                   (linear)
//! tau  = a x'/2 + b x + c                                    (linear; a, b, c as in retiming)
//! qddd = sqrt(x) L(x),  L(x) = q_sss x + 3/2 q_ss x' + 1/2 q_s x''   (not convex)
//! time = int_0^k ds / sqrt(x)                                (convex in x)
//! ```
//!
//! # Method: convex-concave procedure (sequential convex programming, feasible iterates)
//! The jerk limit `|L(x)| <= J / sqrt(x)` has a convex right-hand side; its tangent at the
//! previous iterate `x_k`, `h_k(x) = J x_k^(-1/2) (3 x_k - x) / (2 x_k) <= J / sqrt(x)`, gives the
//! linear inner approximation `|L(x)| <= h_k(x)`, which `x_k` meets whenever it meets the limit.
//! Each iteration minimises the (convex) time over the linear limits and that approximation at
//! `checks_per_interval` points of every interval: the time as `sum_q W_q t_q` with
//! `t_q >= x(s_q)^(-1/2)` (power cones `(x, t, 1)`, exponent 1/3) on a Gauss rule, solved by
//! Clarabel (interior point). Every iterate is feasible at the checked points and the time never
//! rises; `h_k >= 0` also keeps `x <= 3 x_k`, a built-in trust region.
//! Start: the B-spline with all inner control points equal, slowed uniformly until it meets
//! every limit. Without the jerk rows the subproblem would be unbounded near the ends, where
//! `q_s -> 0`; the jerk rows bound it.
//!
//! # Uniform time scaling (the guarantee between the checked points)
//! `t -> lambda t` maps `x -> x / lambda^2`, so `qd / lambda`, `qdd / lambda^2`,
//! `qddd / lambda^3` and `tau -> (tau - c) / lambda^2 + c` (the torque moves towards the gravity
//! torque, which meets its limit wherever any motion does). The final law is scaled by the
//! smallest `lambda >= 1` for which every limit holds at `verification_per_interval` points of
//! every interval ([`TimeLaw::slowdown`]).
//!
//! The time is computed with the substitution `s = a + (b - a)(3 w^2 - 2 w^3)` on every piece,
//! which removes the `1 / sqrt(s)` singularity of the integrand at the rest-to-rest ends (where
//! `x ~ x'(0) s`), and Gauss-Legendre nodes in `w`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use crate::dynamics::DynamicsData;
use crate::retiming::{
    infeasible_error, input_error, retime, scaled, GeometricPath, PathPoint, RetimedSamples, Retiming, RetimingError, RetimingLimits, RetimingOptions,
};

/// Gauss-Legendre nodes and weights on `[0, 1]`, 4 and 8 points.
const GAUSS4: [(f64, f64); 4] = [
    (0.069_431_844_202_973_71, 0.173_927_422_568_726_93),
    (0.330_009_478_207_571_9, 0.326_072_577_431_273_07),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_07),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_93),
];
const GAUSS8: [(f64, f64); 8] = [
    (0.019_855_071_751_231_856, 0.050_614_268_145_188_13),
    (0.101_666_761_293_186_63, 0.111_190_517_226_687_24),
    (0.237_233_795_041_835_5, 0.156_853_322_938_943_64),
    (0.408_282_678_752_175_1, 0.181_341_891_689_181_0),
    (0.591_717_321_247_824_9, 0.181_341_891_689_181_0),
    (0.762_766_204_958_164_5, 0.156_853_322_938_943_64),
    (0.898_333_238_706_813_4, 0.111_190_517_226_687_24),
    (0.980_144_928_248_768_1, 0.050_614_268_145_188_13),
];

/// A final slow-down above `1 + REFINE_TOLERANCE` adds the points where the limits are exceeded
/// to the checks and iterates again, at most `MAX_REFINEMENTS` times.
const REFINE_TOLERANCE: f64 = 1e-4;
const MAX_REFINEMENTS: usize = 4;

/// Pieces per spline interval of the time table that [`TimeLaw::path_state`] inverts.
const TABLE_PIECES: usize = 8;

/// `(s, ds/dw)` of the substitution `s = a + (b - a)(3 w^2 - 2 w^3)` (see the module notes).
fn smoothstep(a: f64, b: f64, w: f64) -> (f64, f64) {
    (a + (b - a) * w * w * (3.0 - 2.0 * w), 6.0 * (b - a) * w * (1.0 - w))
}

// ---------------------------------------------------------------------------------------------
// The time law

/// `x(s) = sdot^2` as a clamped cubic B-spline on `M` uniform intervals of `[0, length]`:
/// `M + 3` control points, `x(0)` the first and `x(length)` the last.
#[derive(Clone, Debug)]
pub struct TimeLaw {
    pub length: f64,
    pub intervals: usize,
    pub controls: Vec<f64>,
    knots: Vec<f64>,
    /// Time at the start of every table piece (`intervals * TABLE_PIECES + 1` entries).
    table: Vec<f64>,
}

/// The four basis functions non-zero at `s`: the first control index and
/// `derivatives[order][m]` for orders 0, 1, 2.
#[derive(Clone, Copy, Debug)]
pub struct CubicBasis {
    pub first: usize,
    pub derivatives: [[f64; 4]; 3],
}

impl CubicBasis {
    /// `(x, x', x'')` for control points `controls`.
    pub fn apply(&self, controls: &[f64]) -> [f64; 3] {
        let c = &controls[self.first..self.first + 4];
        self.derivatives.map(|d| d.iter().zip(c).map(|(d, c)| d * c).sum())
    }
}

impl TimeLaw {
    pub fn new(length: f64, intervals: usize, controls: Vec<f64>) -> Self {
        assert!(intervals >= 1 && controls.len() == intervals + 3, "time law: M + 3 control points");
        let h = length / intervals as f64;
        let knots = (0..intervals + 7).map(|i| if i <= 3 { 0.0 } else if i >= intervals + 3 { length } else { (i - 3) as f64 * h }).collect();
        let mut law = TimeLaw { length, intervals, controls, knots, table: Vec::new() };
        law.table = law.time_table();
        law
    }

    fn h(&self) -> f64 {
        self.length / self.intervals as f64
    }

    /// The basis at `s` (clamped to `[0, length]`): derivatives of the B-splines by the
    /// recurrence of Piegl & Tiller, *The NURBS Book*, algorithm A2.3, degree 3, order 2.
    pub fn basis(&self, s: f64) -> CubicBasis {
        const P: usize = 3;
        let s = s.clamp(0.0, self.length);
        let interval = ((s / self.h()).floor().max(0.0) as usize).min(self.intervals - 1);
        let span = interval + P;
        let u = &self.knots;
        let mut ndu = [[0.0; 4]; 4];
        let (mut left, mut right) = ([0.0; 4], [0.0; 4]);
        ndu[0][0] = 1.0;
        for j in 1..=P {
            left[j] = s - u[span + 1 - j];
            right[j] = u[span + j] - s;
            let mut saved = 0.0;
            for r in 0..j {
                ndu[j][r] = right[r + 1] + left[j - r];
                let temp = ndu[r][j - 1] / ndu[j][r];
                ndu[r][j] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            ndu[j][j] = saved;
        }
        let mut derivatives = [[0.0; 4]; 3];
        for j in 0..=P {
            derivatives[0][j] = ndu[j][P];
        }
        for r in 0..=P {
            let mut a = [[0.0; 4]; 2];
            let (mut s1, mut s2) = (0, 1);
            a[0][0] = 1.0;
            for k in 1..=2 {
                let mut d = 0.0;
                let rk = r as isize - k as isize;
                let pk = P - k;
                if rk >= 0 {
                    a[s2][0] = a[s1][0] / ndu[pk + 1][rk as usize];
                    d = a[s2][0] * ndu[rk as usize][pk];
                }
                let j1 = if rk >= -1 { 1 } else { (-rk) as usize };
                let j2 = if r as isize - 1 <= pk as isize { k - 1 } else { P - r };
                for j in j1..=j2 {
                    let row = (rk + j as isize) as usize;
                    a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][row];
                    d += a[s2][j] * ndu[row][pk];
                }
                if r <= pk {
                    a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
                    d += a[s2][k] * ndu[r][pk];
                }
                derivatives[k][r] = d;
                std::mem::swap(&mut s1, &mut s2);
            }
        }
        let mut factor = P as f64;
        for (k, row) in derivatives.iter_mut().enumerate().skip(1) {
            row.iter_mut().for_each(|v| *v *= factor);
            factor *= (P - k) as f64;
        }
        CubicBasis { first: span - P, derivatives }
    }

    /// `(x, x', x'')` at `s`.
    pub fn evaluate(&self, s: f64) -> [f64; 3] {
        self.basis(s).apply(&self.controls)
    }

    /// `int_a^b ds / sqrt(x)` on a piece inside one spline interval (8 substituted Gauss nodes).
    fn elapsed(&self, a: f64, b: f64) -> f64 {
        GAUSS8
            .iter()
            .map(|&(w, weight)| {
                let (s, ds) = smoothstep(a, b, w);
                weight * ds / self.evaluate(s)[0].max(0.0).sqrt()
            })
            .sum()
    }

    fn piece_start(&self, piece: usize) -> f64 {
        if piece == self.intervals * TABLE_PIECES {
            self.length
        } else {
            self.h() * piece as f64 / TABLE_PIECES as f64
        }
    }

    fn time_table(&self) -> Vec<f64> {
        let pieces = self.intervals * TABLE_PIECES;
        let mut table = vec![0.0; pieces + 1];
        for p in 0..pieces {
            table[p + 1] = table[p] + self.elapsed(self.piece_start(p), self.piece_start(p + 1));
        }
        table
    }

    /// Time to traverse the whole path.
    pub fn total_time(&self) -> f64 {
        *self.table.last().unwrap()
    }

    /// Time at which the motion passes `s`.
    pub fn time_at(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.length);
        let pieces = self.intervals * TABLE_PIECES;
        let piece = ((s / self.h() * TABLE_PIECES as f64).floor() as usize).min(pieces - 1);
        self.table[piece] + self.elapsed(self.piece_start(piece), s)
    }

    /// `(s, sdot, sddot, sdddot)` at time `t` (clamped to `[0, total_time]`): `s` by bisection on
    /// the time of its table piece, then `sdot = sqrt(x)`, `sddot = x'/2`, `sdddot = sdot x''/2`.
    pub fn path_state(&self, t: f64) -> (f64, f64, f64, f64) {
        let t = t.clamp(0.0, self.total_time());
        let pieces = self.intervals * TABLE_PIECES;
        let piece = self.table.partition_point(|&ti| ti <= t).saturating_sub(1).min(pieces - 1);
        let (mut lo, mut hi) = (self.piece_start(piece), self.piece_start(piece + 1));
        let start = lo;
        let target = t - self.table[piece];
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if self.elapsed(start, mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let s = 0.5 * (lo + hi);
        let [x, x1, x2] = self.evaluate(s);
        let sd = x.max(0.0).sqrt();
        (s, sd, 0.5 * x1, 0.5 * sd * x2)
    }

    /// The same motion run `lambda` times slower (`x / lambda^2`).
    fn slowed(&self, lambda: f64) -> TimeLaw {
        TimeLaw::new(self.length, self.intervals, self.controls.iter().map(|c| c / (lambda * lambda)).collect())
    }
}

// ---------------------------------------------------------------------------------------------
// Options, result

#[derive(Clone, Debug, PartialEq)]
pub struct JerkRetimingOptions {
    /// The TOPP-RA retiming without jerk limits, run first (same limits, safety factor): its
    /// diagnostics for infeasible limits and the reference time. Start and end speed must be 0.
    pub reference: RetimingOptions,
    /// Intervals `M` of the B-spline `x(s)`.
    pub spline_intervals: usize,
    /// Points of every interval where the convex subproblems enforce the limits (both ends).
    pub checks_per_interval: usize,
    /// Points of every interval where the final uniform time scaling enforces them.
    pub verification_per_interval: usize,
    /// Stop when an iteration lowers the time by less than this fraction.
    pub relative_tolerance: f64,
    pub max_iterations: usize,
}

impl Default for JerkRetimingOptions {
    fn default() -> Self {
        JerkRetimingOptions {
            reference: RetimingOptions::default(),
            spline_intervals: 200,
            checks_per_interval: 5,
            verification_per_interval: 64,
            relative_tolerance: 1e-5,
            max_iterations: 60,
        }
    }
}

/// The jerk-limited motion.
#[derive(Clone, Debug)]
pub struct JerkLimitedRetiming {
    /// The final time law (after the uniform scaling).
    pub law: TimeLaw,
    pub total_time: f64,
    /// The uniform slow-down `lambda >= 1` applied to the last iterate.
    pub time_scale: f64,
    /// Convex subproblems solved.
    pub iterations: usize,
    /// Time of the start and of every iterate, before the uniform scaling.
    pub time_history: Vec<f64>,
    /// TOPP-RA under the same limits without the jerk limits.
    pub without_jerk: Retiming,
    pub message: String,
}

impl JerkLimitedRetiming {
    /// The trajectory at the instants `times` (clamped to `[0, total_time]`), with the jerk.
    pub fn sample(&self, path: &GeometricPath, times: &[f64]) -> RetimedSamples {
        let mut data = DynamicsData::new(&path.model);
        let mut out = RetimedSamples::default();
        for &t in times {
            let (s, sd, sdd, sddd) = self.law.path_state(t);
            out.push(path, &mut data, t.clamp(0.0, self.total_time), (s, sd, sdd), Some(sddd));
        }
        out
    }

    /// `count >= 2` evenly spaced instants over `[0, total_time]`.
    pub fn sample_uniform(&self, path: &GeometricPath, count: usize) -> RetimedSamples {
        let count = count.max(2);
        let times: Vec<f64> = (0..count).map(|m| self.total_time * m as f64 / (count - 1) as f64).collect();
        self.sample(path, &times)
    }
}

// ---------------------------------------------------------------------------------------------
// The limits at the checked points

/// The scaled limits (infinite: none).
struct Limits {
    torque: Vec<f64>,
    velocity: Vec<f64>,
    acceleration: Vec<f64>,
    jerk: Vec<f64>,
}

/// A point of the path where the limits are enforced: its dynamics and the B-spline basis there.
#[derive(Clone)]
struct Check {
    point: PathPoint,
    basis: CubicBasis,
    /// The largest `x` the velocity limits allow (infinite: none).
    velocity_x: f64,
}

fn checks(path: &GeometricPath, law: &TimeLaw, per_interval: usize, velocity: &[f64]) -> Vec<Check> {
    let mut data = DynamicsData::new(&path.model);
    let count = law.intervals * (per_interval - 1);
    (0..=count)
        .map(|m| {
            let s = if m == count { law.length } else { law.length * m as f64 / count as f64 };
            let point = path.point(&mut data, s);
            let velocity_x = (0..path.dof())
                .filter(|&j| velocity[j].is_finite() && point.q_s[j] != 0.0)
                .map(|j| (velocity[j] / point.q_s[j]).powi(2))
                .fold(f64::INFINITY, f64::min);
            Check { basis: law.basis(s), point, velocity_x }
        })
        .collect()
}

/// `L_j(x) = q_sss x + 3/2 q_ss x' + 1/2 q_s x''` (joint jerk = `sqrt(x) L_j`).
fn jerk_factor(p: &PathPoint, j: usize, [x, x1, x2]: [f64; 3]) -> f64 {
    p.q_sss[j] * x + 1.5 * p.q_ss[j] * x1 + 0.5 * p.q_s[j] * x2
}

/// The smallest `lambda` (any positive value; infinite if none) with which `controls / lambda^2`
/// meets every limit at `check`: `lambda^2 >= x / x_v`, `|qdd| / alpha`,
/// `lambda^3 >= |qddd| / j`, and for the torque `|(tau - c) / lambda^2 + c| <= tau^max`.
fn check_slowdown(check: &Check, controls: &[f64], limits: &Limits) -> f64 {
    let p = &check.point;
    let [x, x1, x2] = check.basis.apply(controls);
    let x = x.max(0.0);
    let mut square = if check.velocity_x.is_finite() { x / check.velocity_x } else { 0.0 };
    let mut cube = 0.0_f64;
    for j in 0..p.a.len() {
        square = square.max((p.q_s[j] * 0.5 * x1 + p.q_ss[j] * x).abs() / limits.acceleration[j]);
        cube = cube.max((x.sqrt() * jerk_factor(p, j, [x, x1, x2])).abs() / limits.jerk[j]);
        let (limit, c) = (limits.torque[j], p.c[j]);
        if !limit.is_finite() {
            continue;
        }
        if c.abs() > limit {
            return f64::INFINITY;
        }
        // tau(mu) = mu dynamic + c for mu = 1 / lambda^2 in (0, mu_max].
        let dynamic = p.a[j] * 0.5 * x1 + p.b[j] * x;
        let room = if dynamic > 0.0 { limit - c } else { limit + c };
        if dynamic != 0.0 {
            square = if room > 0.0 { square.max(dynamic.abs() / room) } else { f64::INFINITY };
        }
    }
    square.sqrt().max(cube.cbrt())
}

/// [`check_slowdown`] over all `checks`.
fn slowdown(checks: &[Check], controls: &[f64], limits: &Limits) -> f64 {
    checks.iter().map(|c| check_slowdown(c, controls, limits)).fold(0.0, f64::max)
}

// ---------------------------------------------------------------------------------------------
// The convex subproblem

/// Gauss nodes of the time integral: `(basis, weight)` with `time = sum weight x^(-1/2)`.
fn time_nodes(law: &TimeLaw) -> Vec<(CubicBasis, f64)> {
    let h = law.h();
    (0..law.intervals)
        .flat_map(|i| {
            GAUSS4.iter().map(move |&(w, weight)| {
                let (s, ds) = smoothstep(i as f64 * h, (i + 1) as f64 * h, w);
                (s, weight * ds)
            })
        })
        .map(|(s, weight)| (law.basis(s), weight))
        .collect()
}

fn quadrature_time(nodes: &[(CubicBasis, f64)], controls: &[f64]) -> f64 {
    nodes.iter().map(|(b, w)| w / b.apply(controls)[0].max(0.0).sqrt()).sum()
}

/// Sparse rows `A z <= b` under construction, over the variables `z`.
#[derive(Default)]
struct Rows {
    rows: Vec<usize>,
    cols: Vec<usize>,
    values: Vec<f64>,
    rhs: Vec<f64>,
}

impl Rows {
    fn push(&mut self, entries: impl IntoIterator<Item = (usize, f64)>, rhs: f64) {
        let row = self.rhs.len();
        for (col, value) in entries {
            if value != 0.0 {
                self.rows.push(row);
                self.cols.push(col);
                self.values.push(value);
            }
        }
        self.rhs.push(rhs);
    }

    /// The row `(g . (x, x', x'')) <= rhs` of a check, divided by `scale > 0`, over the variables
    /// `z_i = controls_i / units_i`; dropped if it does not involve them.
    fn push_check(&mut self, basis: &CubicBasis, g: [f64; 3], rhs: f64, scale: f64, units: &[f64]) {
        let coefficients: [f64; 4] = std::array::from_fn(|m| units[basis.first + m] * (0..3).map(|o| g[o] * basis.derivatives[o][m]).sum::<f64>() / scale);
        if coefficients.iter().all(|c| c.abs() < 1e-14) {
            return;
        }
        self.push((0..4).map(|m| (basis.first + m, coefficients[m])), rhs / scale);
    }
}

/// One convex-concave iteration: the fastest law meeting the linear limits and the jerk limits'
/// inner approximation at `previous`; `None` if the solver fails.
fn subproblem(checks: &[Check], nodes: &[(CubicBasis, f64)], previous: &[f64], limits: &Limits) -> Option<Vec<f64>> {
    let controls = previous.len();
    // Each control point in units of its previous value (the iterate is z = 1), floored.
    let largest = previous.iter().fold(0.0_f64, |m, c| m.max(*c));
    let units: Vec<f64> = previous.iter().map(|c| c.max(1e-6 * largest)).collect();
    let mut rows = Rows::default();
    for j in 0..controls {
        rows.push([(j, -1.0)], 0.0);
    }
    for check in checks {
        let (p, b) = (&check.point, &check.basis);
        if check.velocity_x.is_finite() {
            rows.push_check(b, [1.0, 0.0, 0.0], check.velocity_x, check.velocity_x, &units);
        }
        let xk = b.apply(previous)[0];
        for j in 0..p.a.len() {
            for sign in [1.0, -1.0] {
                let torque = limits.torque[j];
                if torque.is_finite() {
                    rows.push_check(b, [sign * p.b[j], sign * 0.5 * p.a[j], 0.0], torque - sign * p.c[j], torque, &units);
                }
                let alpha = limits.acceleration[j];
                if alpha.is_finite() {
                    rows.push_check(b, [sign * p.q_ss[j], sign * 0.5 * p.q_s[j], 0.0], alpha, alpha, &units);
                }
                // +-L(x) + J/2 x_k^(-3/2) x <= 3/2 J x_k^(-1/2), scaled by the right-hand side.
                let jerk = limits.jerk[j];
                if jerk.is_finite() && xk > 0.0 {
                    let rhs = 1.5 * jerk / xk.sqrt();
                    let g = [sign * p.q_sss[j] + 0.5 * jerk * xk.powf(-1.5), sign * 1.5 * p.q_ss[j], sign * 0.5 * p.q_s[j]];
                    rows.push_check(b, g, rhs, rhs, &units);
                }
            }
        }
    }
    let linear = rows.rhs.len();
    // Power cones (x_q / x_q^k, t_q, 1): t_q >= (x_q / x_q^k)^(-1/2), x_q^k at the previous iterate.
    let node_x: Vec<f64> = nodes.iter().map(|(b, _)| b.apply(&units)[0]).collect();
    for (q, (b, _)) in nodes.iter().enumerate() {
        rows.push((0..4).map(|m| (b.first + m, -b.derivatives[0][m] * units[b.first + m] / node_x[q])), 0.0);
        rows.push([(controls + q, -1.0)], 0.0);
        rows.push(std::iter::empty(), 1.0);
    }
    let variables = controls + nodes.len();
    let time = quadrature_time(nodes, &units);
    let mut objective = vec![0.0; variables];
    for (q, (_, w)) in nodes.iter().enumerate() {
        objective[controls + q] = w / (node_x[q].sqrt() * time);
    }
    let mut cones = vec![SupportedConeT::NonnegativeConeT(linear)];
    cones.extend(std::iter::repeat_n(SupportedConeT::PowerConeT(1.0 / 3.0), nodes.len()));
    let a = CscMatrix::new_from_triplets(rows.rhs.len(), variables, rows.rows, rows.cols, rows.values);
    let p = CscMatrix::zeros((variables, variables));
    let settings = DefaultSettings { verbose: false, max_iter: 200, ..DefaultSettings::default() };
    let mut solver = DefaultSolver::new(&p, &objective, &a, &rows.rhs, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        _ => return None,
    }
    Some(solver.solution.x[..controls].iter().zip(&units).map(|(z, u)| (z * u).max(0.0)).collect())
}

// ---------------------------------------------------------------------------------------------
// The retiming

/// Retimes `path` from rest to rest under `limits` and the jerk limits `jerk` (one per joint,
/// positive, infinite for none, at least one finite); see the module documentation.
pub fn retime_jerk_limited(path: &GeometricPath, limits: &RetimingLimits, jerk: &[f64], options: &JerkRetimingOptions) -> Result<JerkLimitedRetiming, RetimingError> {
    let n = path.dof();
    let factor = options.reference.safety_factor;
    let jerk = scaled(&Some(jerk.to_vec()), n, 1.0, "jerk")?;
    if jerk.iter().all(|j| !j.is_finite()) {
        return Err(input_error("jerk limits: at least one joint needs a finite limit (leave them out for none)".into()));
    }
    if options.reference.start_speed != 0.0 || options.reference.end_speed != 0.0 {
        return Err(input_error("jerk limits: only rest-to-rest retiming (start and end speed 0) is supported".into()));
    }
    if options.spline_intervals < 2 || options.checks_per_interval < 2 || options.verification_per_interval < 2 {
        return Err(input_error(format!(
            "jerk retiming: at least 2 spline intervals and 2 checks per interval, got {}, {} and {}",
            options.spline_intervals, options.checks_per_interval, options.verification_per_interval
        )));
    }
    // TOPP-RA first: it validates the other limits and names the joint and place if they are infeasible.
    let without_jerk = retime(path, limits, &options.reference)?;
    let limits = Limits {
        torque: scaled(&limits.torque, n, factor, "torque")?,
        velocity: scaled(&limits.velocity, n, factor, "velocity")?,
        acceleration: scaled(&limits.acceleration, n, factor, "acceleration")?,
        jerk: jerk.iter().map(|j| j * factor).collect(),
    };
    let m = options.spline_intervals;
    let law = TimeLaw::new(path.length(), m, vec![1.0; m + 3]);
    let mut checked = checks(path, &law, options.checks_per_interval, &limits.velocity);
    let speed_scale = checked.iter().flat_map(|c| c.point.q_s.iter()).fold(0.0_f64, |m, v| m.max(v.abs()));
    for (end, check) in [("start", &checked[0]), ("end", &checked[checked.len() - 1])] {
        let moving = check.point.q_s.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        if moving > 1e-9 * speed_scale {
            return Err(input_error(format!(
                "jerk limits: the path must be at rest at its {end} (q_s = 0, so that the joints start and stop with zero velocity and acceleration whatever sdot is), got |q_s| = {moving:.3e}"
            )));
        }
    }
    let lambda = slowdown(&checked, &law.controls, &limits);
    if !lambda.is_finite() {
        return Err(infeasible_error("jerk retiming: no uniform slow-down of a smooth rest-to-rest law meets the limits (a torque limit equals the gravity torque somewhere)".into()));
    }
    // A hair slower than the limits allow, so that the first subproblem has an interior.
    let mut controls: Vec<f64> = law.controls.iter().map(|c| c / (lambda * lambda * 1.001)).collect();
    let nodes = time_nodes(&law);
    let verification = checks(path, &law, options.verification_per_interval, &limits.velocity);
    let mut time_history = vec![quadrature_time(&nodes, &controls)];
    let mut iterations = 0;
    let mut time_scale;
    let mut refinements = 0;
    loop {
        let mut round = 0;
        while round < options.max_iterations {
            let Some(next) = subproblem(&checked, &nodes, &controls, &limits) else { break };
            round += 1;
            let time = quadrature_time(&nodes, &next);
            let last = *time_history.last().unwrap();
            if !(time < last) {
                break;
            }
            time_history.push(time);
            controls = next;
            if last - time < options.relative_tolerance * last {
                break;
            }
        }
        iterations += round;
        if iterations == 0 {
            return Err(infeasible_error("jerk retiming: the convex solver failed on the first subproblem".into()));
        }
        time_scale = slowdown(&verification, &controls, &limits).max(1.0);
        if time_scale <= 1.0 + REFINE_TOLERANCE || refinements == MAX_REFINEMENTS {
            break;
        }
        // Enforce the limits also where the verification found them exceeded, from the slowed
        // law (which meets them at every verification point, so at every check).
        checked.extend(verification.iter().filter(|c| check_slowdown(c, &controls, &limits) > 1.0 + 0.5 * REFINE_TOLERANCE).cloned());
        controls.iter_mut().for_each(|c| *c /= time_scale * time_scale);
        time_history.push(quadrature_time(&nodes, &controls));
        refinements += 1;
    }
    let law = TimeLaw::new(path.length(), m, controls).slowed(time_scale);
    let total_time = law.total_time();
    let reference = without_jerk.total_time;
    let message = format!(
        "jerk-limited along the path: {total_time:.6} s, {:+.2} % against {reference:.6} s without jerk limits (TOPP-RA); x = sdot^2 a cubic B-spline of {m} intervals, {iterations} convex-concave iterations, limits enforced at {} points per interval ({} added in {refinements} refinements), then slowed uniformly by {time_scale:.6} to meet them at {} points per interval; safety factor {factor}",
        100.0 * (total_time / reference - 1.0),
        options.checks_per_interval,
        checked.len() - (m * (options.checks_per_interval - 1) + 1),
        options.verification_per_interval,
    );
    Ok(JerkLimitedRetiming { law, total_time, time_scale, iterations, time_history, without_jerk, message })
}
