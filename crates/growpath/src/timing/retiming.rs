//! Time-optimal motion along a fixed geometric path: the future work of Park (1997), section 6.
//!
//! # Problem
//! The optimal path of [`crate::optimize::penalty`] is a quintic B-spline `q(s)`, `s in [0, k]` the paper's
//! path parameter (`s = beta t` on the original fixed-time motion). Here `s` keeps that meaning but
//! its time law `s(t)` is free: with `x = sdot^2` and `u = sddot`, the joint velocity is
//! `q_s sdot`, the acceleration `q_s u + q_ss x`, and the torque (eq. (1))
//!
//! ```text
//! tau(s) = a(s) u + b(s) x + c(s),   a = M q_s,   b = M q_ss + C(q, q_s) q_s,   c = g(q),
//! ```
//!
//! obtained from three calls of [`rnea`]: `c = rnea(q, 0, 0)`, `a = rnea(q, 0, q_s) - c`,
//! `b = rnea(q, q_s, q_ss) - c` (the velocity term of `rnea(q, qd, qdd) = M qdd + C(q, qd) qd + g`
//! is quadratic in `qd`, so it scales exactly with `sdot^2`). Limits: `|tau_i| <= tau_i^max`,
//! `|q_s,i| sdot <= omega_i^max` (a bound on `x` alone), optionally `|qdd_i| <= alpha_i^max`; the
//! path speed is prescribed at both ends (zero by default). Jerk limits are not handled here: they
//! are not convex in `(u, x)` and the piecewise-constant `u` of this scheme has unbounded jerk at
//! the grid points; [`crate::timing::jerk_retiming`] adds them with a smooth time law.
//!
//! # Method: TOPP-RA (Pham & Pham 2018, reachability analysis)
//! The path is cut into `N` equal intervals, `s_0 = 0 < ... < s_N = k`, with `x_i = sdot(s_i)^2`
//! and a constant `u_i` on `[s_i, s_{i+1}]`, so `x_{i+1} = x_i + 2 Delta u_i` and `x` is linear in
//! `s` on each interval. Stage `i` constrains `(u_i, x_i)` by the limits at `checks_per_interval`
//! evenly spaced points of its interval, both ends included: at the fraction `theta` the state of
//! the piecewise motion is `(u_i, x_i + 2 theta Delta u_i)`, linear in `(u_i, x_i)`. With 2 points
//! this is toppra's "interpolation" discretisation; the resampled motion then meets the limits at
//! every grid point from both sides, and in between up to the curvature of `tau(s)` on the interval.
//! 1. Backward pass: the controllable sets `K_N = {x_end}`, `K_i = [min, max] x` over the stage-`i`
//!    constraints with `x + 2 Delta u in K_{i+1}` (two 2-D LPs per stage, [`solve_lp2`]).
//! 2. Forward pass: from `x_0 = sdot_start^2 in K_0`, greedily the largest `u_i` with
//!    `x_{i+1} in K_{i+1}` (a 1-D LP, an interval intersection).
//! 3. Time: `t_{i+1} = t_i + 2 Delta / (sqrt(x_i) + sqrt(x_{i+1}))`.
//!
//! The result is time-optimal among motions of this discretisation; the minimum time converges
//! (like `1/N`) as `N` grows. A `safety_factor < 1` scales every limit for extra margin.
//!
//! Why more than two checks per interval (default 9): the paper's paths start and stop at rest
//! with zero acceleration, so `q_s ~ d^2` at a distance `d` from either end, the maximum-velocity
//! curve is unbounded there and the optimal `x ~ 1/d`. Near the ends the interval `j` steps from
//! the end spans a fixed fraction `1/j` of `d` whatever `N` is, so the excess of the linear-`x`
//! motion between checked points does not shrink with a finer grid (about 2 % on the paper's
//! global path with 2 checks, for N = 500..2000), only with more checks per interval: it falls
//! like `1/(checks - 1)^2` (0.6 % with 3, 0.16 % with 5, 0.04 % with 9). The joint velocity still
//! starts and ends at zero, and the time to leave either end is finite.
//!
//! The 2-D LP ([`solve_lp2`]) is Seidel's incremental algorithm in a box standing for
//! "unbounded" ([`UNBOUNDED`]); no LP crate.

use std::fmt;

use nalgebra::DMatrix;

use crate::robot::dynamics::{rnea, DynamicsData};
use crate::robot::model::RobotModel;
use crate::path::spline::SplineSpace;

/// Stands for "unbounded" in the LPs: `|u| <= UNBOUNDED`, `x <= UNBOUNDED`.
pub const UNBOUNDED: f64 = 1e12;

// ---------------------------------------------------------------------------------------------
// The 2-D LP

/// The half-plane `a . z <= b` of `z = (u, x)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfPlane {
    pub a: [f64; 2],
    pub b: f64,
}

impl HalfPlane {
    pub fn new(a0: f64, a1: f64, b: f64) -> Self {
        HalfPlane { a: [a0, a1], b }
    }
}

fn dot(a: [f64; 2], z: [f64; 2]) -> f64 {
    a[0] * z[0] + a[1] * z[1]
}

/// Feasibility tolerance of a unit-normal row with right-hand side `b`.
fn tolerance(b: f64) -> f64 {
    1e-9 * (1.0 + b.abs())
}

/// Maximises `objective . z` over `lower <= z <= upper` (a box, always given, so the LP is never
/// unbounded) and the half-planes `constraints`; `None` if infeasible.
///
/// Seidel's incremental algorithm, deterministic order: the box's optimal corner is the optimum
/// of the box alone; each further half-plane that the current optimum violates moves the optimum
/// onto its boundary line, found by a 1-D LP (an interval of the line parameter) over the box and
/// the half-planes before it. Exact up to a relative feasibility tolerance of 1e-9 on rows scaled
/// to unit normals; `O(m^2)` in the worst case for `m` half-planes, `O(m)` when few are violated.
/// A row with a zero normal is `0 <= b`. Among several optimal points any one is returned.
pub fn solve_lp2(objective: [f64; 2], constraints: &[HalfPlane], lower: [f64; 2], upper: [f64; 2]) -> Option<[f64; 2]> {
    if lower[0] > upper[0] || lower[1] > upper[1] {
        return None;
    }
    let mut rows = Vec::with_capacity(constraints.len() + 4);
    rows.push(HalfPlane::new(1.0, 0.0, upper[0]));
    rows.push(HalfPlane::new(-1.0, 0.0, -lower[0]));
    rows.push(HalfPlane::new(0.0, 1.0, upper[1]));
    rows.push(HalfPlane::new(0.0, -1.0, -lower[1]));
    for h in constraints {
        let norm = h.a[0].hypot(h.a[1]);
        if !(norm > 0.0) || !norm.is_finite() {
            if h.b < -tolerance(0.0) || h.b.is_nan() {
                return None;
            }
            continue;
        }
        rows.push(HalfPlane::new(h.a[0] / norm, h.a[1] / norm, h.b / norm));
    }
    let pick = |c: f64, lo: f64, hi: f64| if c > 0.0 { hi } else if c < 0.0 { lo } else { 0.0_f64.clamp(lo, hi) };
    let mut z = [pick(objective[0], lower[0], upper[0]), pick(objective[1], lower[1], upper[1])];
    for k in 4..rows.len() {
        let h = rows[k];
        if dot(h.a, z) <= h.b + tolerance(h.b) {
            continue;
        }
        // The new optimum lies on a . z = b: z = p + t d.
        let p = [h.a[0] * h.b, h.a[1] * h.b];
        let d = [-h.a[1], h.a[0]];
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for g in &rows[..k] {
            let alpha = dot(g.a, d);
            let beta = g.b - dot(g.a, p);
            if alpha.abs() < 1e-12 {
                if beta < -tolerance(g.b) {
                    return None;
                }
            } else if alpha > 0.0 {
                hi = hi.min(beta / alpha);
            } else {
                lo = lo.max(beta / alpha);
            }
        }
        if lo > hi + 1e-9 * (1.0 + lo.abs().max(hi.abs())) {
            return None;
        }
        let slope = dot(objective, d);
        let t = if lo > hi {
            0.5 * (lo + hi)
        } else if slope > 1e-15 {
            hi
        } else if slope < -1e-15 {
            lo
        } else {
            0.0_f64.clamp(lo, hi)
        };
        z = [p[0] + t * d[0], p[1] + t * d[1]];
    }
    Some(z)
}

// ---------------------------------------------------------------------------------------------
// The geometric path and its dynamics

/// A solved geometric path: the model and the full `n x (k + 5)` B-spline coefficient matrix.
#[derive(Clone, Debug)]
pub struct GeometricPath {
    pub model: RobotModel,
    pub space: SplineSpace,
    pub coefficients: DMatrix<f64>,
}

/// The path and its dynamics at one path parameter: `q`, `q_s`, `q_ss`, `q_sss` and
/// `tau = a u + b x + c`.
#[derive(Clone, Debug, PartialEq)]
pub struct PathPoint {
    pub s: f64,
    pub q: Vec<f64>,
    pub q_s: Vec<f64>,
    pub q_ss: Vec<f64>,
    pub q_sss: Vec<f64>,
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub c: Vec<f64>,
}

impl GeometricPath {
    /// Panics if the coefficient matrix does not have `dof` rows and `k + 5` columns.
    pub fn new(model: RobotModel, space: SplineSpace, coefficients: DMatrix<f64>) -> Self {
        assert_eq!(coefficients.nrows(), model.dof(), "coefficients: one row per joint");
        assert_eq!(coefficients.ncols(), space.full_len(), "coefficients: k + 5 columns");
        GeometricPath { model, space, coefficients }
    }

    pub fn dof(&self) -> usize {
        self.model.dof()
    }
    /// The end of the path parameter, `k`.
    pub fn length(&self) -> f64 {
        self.space.knot_intervals() as f64
    }
    /// Time of the original fixed-time motion at path parameter `s` (`t = s / beta`).
    pub fn original_time(&self, s: f64) -> f64 {
        s / self.space.beta()
    }

    /// `q`, `q_s`, `q_ss`, `q_sss` at `s` (derivatives with respect to `s`).
    pub fn derivatives(&self, s: f64) -> [Vec<f64>; 4] {
        let n = self.dof();
        let beta = self.space.beta();
        let mut out = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        let mut row = vec![0.0; self.space.full_len()];
        for joint in 0..n {
            row.iter_mut().zip(self.coefficients.row(joint).iter()).for_each(|(r, c)| *r = *c);
            let values = self.space.evaluate_row(&row, s);
            let mut scale = 1.0;
            for order in 0..4 {
                out[order][joint] = values[order] / scale;
                scale *= beta;
            }
        }
        out
    }

    /// The path and the coefficients `a, b, c` of the torque at `s`.
    pub fn point(&self, data: &mut DynamicsData, s: f64) -> PathPoint {
        let [q, q_s, q_ss, q_sss] = self.derivatives(s);
        let zero = vec![0.0; self.dof()];
        let c: Vec<f64> = rnea(&self.model, data, &q, &zero, &zero).iter().copied().collect();
        let a = rnea(&self.model, data, &q, &zero, &q_s).iter().zip(&c).map(|(t, c)| t - c).collect();
        let b = rnea(&self.model, data, &q, &q_s, &q_ss).iter().zip(&c).map(|(t, c)| t - c).collect();
        PathPoint { s, q, q_s, q_ss, q_sss, a, b, c }
    }
}

// ---------------------------------------------------------------------------------------------
// Limits, options, errors, results

/// Symmetric limits per joint; `None` or an infinite entry means no limit.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RetimingLimits {
    pub torque: Option<Vec<f64>>,
    pub velocity: Option<Vec<f64>>,
    pub acceleration: Option<Vec<f64>>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct RetimingOptions {
    /// Number of grid intervals `N`.
    pub grid_intervals: usize,
    /// Path speed `sdot` at `s = 0` and `s = k` (`sdot = beta` replays the original speed).
    pub start_speed: f64,
    pub end_speed: f64,
    /// Every limit is multiplied by this factor in `(0, 1]`.
    pub safety_factor: f64,
    /// Points of each grid interval where the limits are enforced, evenly spaced, both ends
    /// included (`>= 2`; 2 is toppra's "interpolation" scheme). Default 9: see the module notes.
    pub checks_per_interval: usize,
}

impl Default for RetimingOptions {
    fn default() -> Self {
        RetimingOptions { grid_intervals: 1000, start_speed: 0.0, end_speed: 0.0, safety_factor: 1.0, checks_per_interval: 9 }
    }
}

/// Why a path cannot be retimed: bad input, or limits no motion along the path can meet.
#[derive(Clone, Debug, PartialEq)]
pub struct RetimingError {
    /// `true`: the limits cannot be met along the path; `false`: the input itself is invalid.
    pub infeasible: bool,
    /// The joint (0-based) whose limit cannot be met, if one could be singled out.
    pub joint: Option<usize>,
    /// Path parameter (`[0, k]`) and time of the original path where it fails, if located.
    pub s: Option<f64>,
    pub t: Option<f64>,
    pub message: String,
}

impl fmt::Display for RetimingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for RetimingError {}

pub(crate) fn input_error(message: String) -> RetimingError {
    RetimingError { infeasible: false, joint: None, s: None, t: None, message }
}

pub(crate) fn infeasible_error(message: String) -> RetimingError {
    RetimingError { infeasible: true, joint: None, s: None, t: None, message }
}

/// The time-optimal parameterisation on the grid.
#[derive(Clone, Debug)]
pub struct Retiming {
    /// Grid `s_i`, `N + 1` points.
    pub s: Vec<f64>,
    /// `x_i = sdot_i^2` and `sdot_i`.
    pub x: Vec<f64>,
    pub sd: Vec<f64>,
    /// `sddot` on `[s_i, s_{i+1}]` (constant there); the last entry repeats the last interval's.
    pub sdd: Vec<f64>,
    /// Time at each grid point; `t[N]` is the minimum time.
    pub t: Vec<f64>,
    pub total_time: f64,
    /// Controllable sets `[lower, upper]` of `x` (from the backward pass).
    pub controllable_lower: Vec<f64>,
    pub controllable_upper: Vec<f64>,
    /// The maximum-velocity curve: the largest `sdot` the limits at `s_i` alone allow
    /// (infinite where they do not bound it).
    pub max_velocity_curve: Vec<f64>,
    /// A one-line summary.
    pub message: String,
}

/// The time-parameterised trajectory at chosen instants.
#[derive(Clone, Debug, Default)]
pub struct RetimedSamples {
    pub t: Vec<f64>,
    pub s: Vec<f64>,
    pub sd: Vec<f64>,
    pub sdd: Vec<f64>,
    /// Per sample, per joint.
    pub q: Vec<Vec<f64>>,
    pub qd: Vec<Vec<f64>>,
    pub qdd: Vec<Vec<f64>>,
    pub tau: Vec<Vec<f64>>,
    /// Joint jerk `qddd`: only for time laws with a bounded jerk ([`crate::timing::jerk_retiming`]);
    /// empty for TOPP-RA, whose jerk is impulsive at the grid points.
    pub qddd: Vec<Vec<f64>>,
}

impl RetimedSamples {
    /// Appends the trajectory at time `t`, path state `(s, sd, sdd)`: `q(s)`, `qd = q_s sdot`,
    /// `qdd = q_s sddot + q_ss sdot^2`, the torques by [`rnea`], and with `sddd` the jerk
    /// `qddd = q_sss sdot^3 + 3 q_ss sdot sddot + q_s sdddot`.
    pub fn push(&mut self, path: &GeometricPath, data: &mut DynamicsData, t: f64, (s, sd, sdd): (f64, f64, f64), sddd: Option<f64>) {
        let [q, q_s, q_ss, q_sss] = path.derivatives(s);
        let qd: Vec<f64> = q_s.iter().map(|v| v * sd).collect();
        let qdd: Vec<f64> = q_s.iter().zip(&q_ss).map(|(a, b)| a * sdd + b * sd * sd).collect();
        let tau = rnea(&path.model, data, &q, &qd, &qdd).iter().copied().collect();
        if let Some(sddd) = sddd {
            self.qddd.push((0..q.len()).map(|j| q_sss[j] * sd * sd * sd + 3.0 * q_ss[j] * sd * sdd + q_s[j] * sddd).collect());
        }
        self.t.push(t);
        self.s.push(s);
        self.sd.push(sd);
        self.sdd.push(sdd);
        self.q.push(q);
        self.qd.push(qd);
        self.qdd.push(qdd);
        self.tau.push(tau);
    }
}

// ---------------------------------------------------------------------------------------------
// TOPP-RA

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Torque,
    Acceleration,
}


pub(crate) fn scaled(limits: &Option<Vec<f64>>, n: usize, factor: f64, what: &str) -> Result<Vec<f64>, RetimingError> {
    match limits {
        None => Ok(vec![f64::INFINITY; n]),
        Some(v) => {
            if v.len() != n {
                return Err(input_error(format!("{what} limits: expected {n} values (one per joint), got {}", v.len())));
            }
            if let Some((j, l)) = v.iter().enumerate().find(|(_, l)| !(**l > 0.0)) {
                return Err(input_error(format!("{what} limit of joint {}: must be positive (or infinite for none), got {l}", j + 1)));
            }
            Ok(v.iter().map(|l| l * factor).collect())
        }
    }
}

/// The grid, the path data there and the limits: everything the two passes need.
struct Stages<'a> {
    path: &'a GeometricPath,
    /// The path at `checks - 1` sub-intervals of every grid interval: grid point `i` is
    /// `points[i * stride]`.
    points: Vec<PathPoint>,
    stride: usize,
    delta: f64,
    torque: Vec<f64>,
    acceleration: Vec<f64>,
    /// Largest `x` the velocity limits allow at each of `points`.
    velocity_x: Vec<f64>,
}

impl Stages<'_> {
    fn n(&self) -> usize {
        self.path.dof()
    }

    /// Rows `-limit <= a u + b x(theta) + c <= limit` for the limits at fine point `f`, a
    /// fraction `theta` into its stage's interval, where the state is `(u, x + 2 theta Delta u)`;
    /// the velocity limit there as `x(theta) <= x_v` (at `theta = 0` it is the box of `x`).
    fn point_rows(&self, f: usize, theta: f64, rows: &mut Vec<HalfPlane>, skip: Option<(usize, Kind)>) {
        let p = &self.points[f];
        let shift = 2.0 * theta * self.delta;
        if theta > 0.0 && self.velocity_x[f] < UNBOUNDED {
            rows.push(HalfPlane::new(shift, 1.0, self.velocity_x[f]));
        }
        for j in 0..self.n() {
            let entries = [(Kind::Torque, self.torque[j], p.a[j], p.b[j], p.c[j]), (Kind::Acceleration, self.acceleration[j], p.q_s[j], p.q_ss[j], 0.0)];
            for (kind, limit, a, b, c) in entries {
                if !limit.is_finite() || skip == Some((j, kind)) {
                    continue;
                }
                let (cu, cx) = (a + shift * b, b);
                rows.push(HalfPlane::new(cu, cx, limit - c));
                rows.push(HalfPlane::new(-cu, -cx, limit + c));
            }
        }
    }

    /// All rows of stage `i` given the next controllable set.
    fn stage_rows(&self, i: usize, next: (f64, f64), skip: Option<(usize, Kind)>) -> Vec<HalfPlane> {
        let mut rows = Vec::with_capacity(8 * self.n() + 2);
        for m in 0..=self.stride {
            self.point_rows(i * self.stride + m, m as f64 / self.stride as f64, &mut rows, skip);
        }
        let shift = 2.0 * self.delta;
        rows.push(HalfPlane::new(shift, 1.0, next.1));
        rows.push(HalfPlane::new(-shift, -1.0, -next.0));
        rows
    }

    fn x_box(&self, i: usize) -> ([f64; 2], [f64; 2]) {
        ([-UNBOUNDED, 0.0], [UNBOUNDED, self.velocity_x[i * self.stride].min(UNBOUNDED)])
    }

    /// The controllable set of stage `i` from the rows, or `None` if empty.
    fn controllable(&self, i: usize, rows: &[HalfPlane]) -> Option<(f64, f64)> {
        let (lower, upper) = self.x_box(i);
        let hi = solve_lp2([0.0, 1.0], rows, lower, upper)?;
        let lo = solve_lp2([0.0, -1.0], rows, lower, upper)?;
        Some((lo[1].max(0.0), hi[1].max(lo[1]).max(0.0)))
    }
}

pub(crate) fn joint_label(model: &RobotModel, j: usize) -> String {
    format!("joint {} ({})", j + 1, model.joints[j].name)
}

fn limit_name(kind: Kind) -> (&'static str, &'static str) {
    match kind {
        Kind::Torque => ("torque", "N m"),
        Kind::Acceleration => ("acceleration", "rad/s^2"),
    }
}

/// Retimes `path` time-optimally under `limits` (see the module documentation).
pub fn retime(path: &GeometricPath, limits: &RetimingLimits, options: &RetimingOptions) -> Result<Retiming, RetimingError> {
    let n = path.dof();
    let big_n = options.grid_intervals;
    if big_n < 2 {
        return Err(input_error(format!("grid: at least 2 intervals, got {big_n}")));
    }
    if !(options.safety_factor > 0.0 && options.safety_factor <= 1.0) {
        return Err(input_error(format!("safety factor: must be in (0, 1], got {}", options.safety_factor)));
    }
    for (what, v) in [("start speed", options.start_speed), ("end speed", options.end_speed)] {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(input_error(format!("{what}: must be a finite sdot >= 0, got {v}")));
        }
    }
    let factor = options.safety_factor;
    let torque = scaled(&limits.torque, n, factor, "torque")?;
    let velocity = scaled(&limits.velocity, n, factor, "velocity")?;
    let acceleration = scaled(&limits.acceleration, n, factor, "acceleration")?;
    let length = path.length();
    if options.checks_per_interval < 2 {
        return Err(input_error(format!("checks per interval: at least 2 (both ends), got {}", options.checks_per_interval)));
    }
    let stride = options.checks_per_interval - 1;
    let delta = length / big_n as f64;
    let fine = big_n * stride;
    let mut data = DynamicsData::new(&path.model);
    let points: Vec<PathPoint> = (0..=fine).map(|f| path.point(&mut data, if f == fine { length } else { length * f as f64 / fine as f64 })).collect();
    let velocity_x = points
        .iter()
        .map(|p| (0..n).filter(|&j| velocity[j].is_finite() && p.q_s[j] != 0.0).map(|j| (velocity[j] / p.q_s[j]).powi(2)).fold(f64::INFINITY, f64::min))
        .collect();
    let stages = Stages { path, points, stride, delta, torque, acceleration, velocity_x };

    // Backward pass.
    let x_start = options.start_speed.powi(2);
    let x_end = options.end_speed.powi(2);
    if x_end > stages.velocity_x[fine] * (1.0 + 1e-12) {
        return Err(infeasible_error(format!("end speed {} exceeds the joint velocity limits at the end of the path", options.end_speed)));
    }
    let mut lower = vec![0.0; big_n + 1];
    let mut upper = vec![0.0; big_n + 1];
    lower[big_n] = x_end;
    upper[big_n] = x_end;
    for i in (0..big_n).rev() {
        let rows = stages.stage_rows(i, (lower[i + 1], upper[i + 1]), None);
        match stages.controllable(i, &rows) {
            Some((lo, hi)) => {
                lower[i] = lo;
                upper[i] = hi;
            }
            None => return Err(diagnose(&stages, i, (lower[i + 1], upper[i + 1]))),
        }
    }
    if x_start > upper[0] * (1.0 + 1e-9) + 1e-12 || x_start < lower[0] * (1.0 - 1e-9) - 1e-12 {
        let reachable = format!("[{:.6}, {:.6}]", lower[0].sqrt(), upper[0].sqrt());
        return Err(infeasible_error(format!("start speed {} is not controllable: from s = 0 the path can be followed to the end only with sdot in {reachable}", options.start_speed)));
    }

    // Forward pass.
    let mut x = vec![0.0; big_n + 1];
    let mut sdd = vec![0.0; big_n + 1];
    x[0] = x_start.clamp(lower[0], upper[0]);
    for i in 0..big_n {
        let rows = stages.stage_rows(i, (lower[i + 1], upper[i + 1]), None);
        let (mut lo, mut hi) = (-UNBOUNDED, UNBOUNDED);
        for r in &rows {
            let (cu, cx, b) = (r.a[0], r.a[1], r.b);
            let rhs = b - cx * x[i];
            let norm = cu.hypot(cx);
            if cu.abs() <= 1e-14 * norm.max(1e-300) || cu == 0.0 {
                continue;
            }
            if cu > 0.0 {
                hi = hi.min(rhs / cu);
            } else {
                lo = lo.max(rhs / cu);
            }
        }
        // x_i lies in K_i, so the interval is non-empty up to round-off; take its top.
        let u = if hi >= lo { hi } else { 0.5 * (lo + hi) };
        sdd[i] = u;
        x[i + 1] = (x[i] + 2.0 * delta * u).clamp(lower[i + 1], upper[i + 1]);
    }
    sdd[big_n] = sdd[big_n - 1];
    // Recompute u from the clamped x so that x_{i+1} = x_i + 2 Delta u_i holds exactly.
    for i in 0..big_n {
        sdd[i] = (x[i + 1] - x[i]) / (2.0 * delta);
    }
    sdd[big_n] = sdd[big_n - 1];

    let sd: Vec<f64> = x.iter().map(|v| v.sqrt()).collect();
    let s: Vec<f64> = stages.points.iter().step_by(stride).map(|p| p.s).collect();
    let mut t = vec![0.0; big_n + 1];
    for i in 0..big_n {
        let speed = sd[i] + sd[i + 1];
        if !(speed > 0.0) {
            let sm = s[i];
            return Err(RetimingError {
                infeasible: true,
                joint: None,
                s: Some(sm),
                t: Some(path.original_time(sm)),
                message: format!("the path speed is zero inside the path at s = {sm:.4} of [0, {length}] (t = {:.4} s of the original path): the limits stop the motion there", path.original_time(sm)),
            });
        }
        t[i + 1] = t[i] + 2.0 * delta / speed;
    }
    let max_velocity_curve = (0..=big_n).map(|i| max_velocity(&stages, i)).collect();
    let total_time = t[big_n];
    let message = format!("time-optimal along the path: {total_time:.6} s on a grid of {big_n} intervals (TOPP-RA; limits enforced at {} points of every interval, both ends included; safety factor {factor})", options.checks_per_interval);
    Ok(Retiming { s, x, sd, sdd, t, total_time, controllable_lower: lower, controllable_upper: upper, max_velocity_curve, message })
}

/// The largest `sdot` the limits at grid point `i` alone allow, over every `u`.
fn max_velocity(stages: &Stages, i: usize) -> f64 {
    let mut rows = Vec::new();
    stages.point_rows(i * stages.stride, 0.0, &mut rows, None);
    let (lower, upper) = stages.x_box(i);
    match solve_lp2([0.0, 1.0], &rows, lower, upper) {
        Some(z) if z[1] < 0.999 * UNBOUNDED => z[1].max(0.0).sqrt(),
        Some(_) => f64::INFINITY,
        None => 0.0,
    }
}

/// Names the joint and the place where stage `i` has an empty controllable set.
fn diagnose(stages: &Stages, i: usize, next: (f64, f64)) -> RetimingError {
    let path = stages.path;
    let model = &path.model;
    let n = stages.n();
    let length = path.length();
    // A limit no state can meet at a grid point on its own: gravity (x = 0, u = 0 is then not enough
    // and a(s), b(s) cannot help), found by scanning the path for |c| > tau^max where a, b vanish
    // or, more generally, for a point where the stage LP is infeasible with that joint's rows alone.
    let feasible_without = |skip: (usize, Kind)| stages.controllable(i, &stages.stage_rows(i, next, Some(skip))).is_some();
    let mut culprit = None;
    'search: for kind in [Kind::Torque, Kind::Acceleration] {
        for j in 0..n {
            let limit = if kind == Kind::Torque { stages.torque[j] } else { stages.acceleration[j] };
            if limit.is_finite() && feasible_without((j, kind)) {
                culprit = Some((j, kind));
                break 'search;
            }
        }
    }
    let s_fail = stages.points[i * stages.stride].s;
    let t_fail = path.original_time(s_fail);
    let place = format!("s = {s_fail:.4} of [0, {length}] (t = {t_fail:.4} s of the original path)");
    let Some((j, kind)) = culprit else {
        return RetimingError { infeasible: true, joint: None, s: Some(s_fail), t: Some(t_fail), message: format!("no motion along the path meets the limits (several joints together) at {place}") };
    };
    let (name, unit) = limit_name(kind);
    let limit = if kind == Kind::Torque { stages.torque[j] } else { stages.acceleration[j] };
    let mut message = format!("{}: no motion along the path meets its {name} limit {limit:.6} {unit} at {place}", joint_label(model, j));
    let mut s_report = s_fail;
    if kind == Kind::Torque {
        // Where the gravity torque alone exceeds the limit, say so (the usual cause).
        let over: Vec<&PathPoint> = stages.points.iter().filter(|p| p.c[j].abs() > limit).collect();
        if let (Some(first), Some(last)) = (over.first(), over.last()) {
            let worst = over.iter().max_by(|a, b| a.c[j].abs().total_cmp(&b.c[j].abs())).unwrap();
            s_report = worst.s;
            message = format!(
                "{}: the gravity torque {:.6} N m exceeds the torque limit {limit:.6} N m at s = {:.4} of [0, {length}] (t = {:.4} s of the original path; exceeded on s in [{:.4}, {:.4}]), and no motion along the path can make up for it (the controllable set is empty at {place})",
                joint_label(model, j),
                worst.c[j],
                worst.s,
                path.original_time(worst.s),
                first.s,
                last.s,
            );
        }
    }
    RetimingError { infeasible: true, joint: Some(j), s: Some(s_report), t: Some(path.original_time(s_report)), message }
}

impl Retiming {
    /// Index of the grid interval containing time `t`.
    fn interval(&self, t: f64) -> usize {
        let last = self.t.len() - 2;
        match self.t.partition_point(|&ti| ti <= t) {
            0 => 0,
            p => (p - 1).min(last),
        }
    }

    /// Path parameter, speed and acceleration at time `t` (clamped to `[0, total_time]`): on each
    /// interval `s(t)` is the quadratic with `sdot` linear in time.
    pub fn path_state(&self, t: f64) -> (f64, f64, f64) {
        let t = t.clamp(0.0, self.total_time);
        let i = self.interval(t);
        let tau = t - self.t[i];
        let u = self.sdd[i];
        let sd = (self.sd[i] + u * tau).max(0.0);
        let s = (self.s[i] + self.sd[i] * tau + 0.5 * u * tau * tau).clamp(self.s[i], self.s[i + 1]);
        (s, sd, u)
    }

    /// The trajectory at the instants `times` (clamped to `[0, total_time]`; see
    /// [`RetimedSamples::push`]).
    pub fn sample(&self, path: &GeometricPath, times: &[f64]) -> RetimedSamples {
        let mut data = DynamicsData::new(&path.model);
        let mut out = RetimedSamples::default();
        for &t in times {
            out.push(path, &mut data, t.clamp(0.0, self.total_time), self.path_state(t), None);
        }
        out
    }

    /// `count >= 2` evenly spaced instants over `[0, total_time]`.
    pub fn sample_uniform(&self, path: &GeometricPath, count: usize) -> RetimedSamples {
        self.sample(path, &uniform_times(self.total_time, count))
    }
}

/// `max(count, 2)` evenly spaced instants from 0 to `total_time`.
pub(crate) fn uniform_times(total_time: f64, count: usize) -> Vec<f64> {
    let count = count.max(2);
    (0..count).map(|m| total_time * m as f64 / (count - 1) as f64).collect()
}
