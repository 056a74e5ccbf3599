//! Jerk-limited retiming along a fixed geometric path: the limits of [`crate::timing::retiming`] plus
//! `|qddd_i| <= j_i^max`, from rest to rest or with given start and end path speeds.
//!
//! # Why not TOPP-RA
//! TOPP-RA's `sddot` is piecewise constant, so the joint acceleration jumps at every grid point
//! and the jerk is impulsive. Here the time law is smooth: `x(s) = sdot^2` is a clamped cubic
//! B-spline in `s` ([`TimeLaw`], `M` uniform intervals on `[0, k]`, non-negative control
//! points), so `x''` and the jerk are continuous. With `sddot = x'/2` and `sdddot = sdot x''/2`:
//!
//! ```text
//! qd   = q_s sqrt(x)                                         (linear in x under the square)
//! qdd  = q_s x'/2 + q_ss x                                   (linear)
//! tau  = a x'/2 + b x + c                                    (linear; a, b, c as in retiming)
//! qddd = sqrt(x) L(x),  L(x) = q_sss x + 3/2 q_ss x' + 1/2 q_s x''   (not convex)
//! time = int_0^k ds / sqrt(x)                                (convex in x)
//! ```
//!
//! # End conditions
//! `x(0)` and `x(k)` are the first and last control points. At an end where the path is at rest
//! (`q_s = 0`, as the planner's paths from and to rest are) and the given speed is 0, the joints
//! start (stop) with zero velocity and acceleration whatever `x` is there, so that control point
//! is free (a jerk-limited start from `x(0) = 0` would be needlessly slow: with
//! `q - q(0) ~ s^3` the fastest start has `s ~ t`). Everywhere else it is held at
//! `sdot^2` (the given speed; 0 by default), an equality eliminated from the subproblems. What
//! the user gets at a held end: the joint velocity `q_s sdot` exactly (the problem's boundary
//! velocity for `sdot = beta = k / T`); the joint acceleration `q_s x'/2 + q_ss x` and jerk
//! `sdot (q_sss x + 3/2 q_ss x' + 1/2 q_s x'')` are set by `x'`, `x''` there, chosen by the
//! optimisation within the limits (so in general not the problem's boundary acceleration, which
//! `x'(0) = 0` with `sdot = beta` would reproduce). Held ends with `sdot = 0` and `q_s != 0` stop
//! the joints with a non-zero acceleration `q_s x'/2` (a step from or to rest, as TOPP-RA's).
//!
//! Held non-zero speeds first pass an exact necessary test at the end itself: some
//! `(sddot, sdddot)` must meet the jerk, torque and acceleration limits there (a 2-D LP,
//! [`crate::timing::retiming::solve_lp2`]); a joint with `q_s = q_ss = 0` at the end, say, has the jerk
//! `q_sss sdot^3` there whatever the law. If not, the error names the end and the joint(s).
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
//! Start: the B-spline with all inner control points equal (held ends at their values),
//! slowed uniformly until it meets every limit. Without the jerk rows the subproblem would be
//! unbounded near the ends, where `q_s -> 0`; the jerk rows bound it.
//!
//! # Phase 1 (held non-zero end speeds)
//! The uniform slow-down changes a held `x > 0`, so it neither gives a feasible start nor the
//! final guarantee. Phase 1 instead solves, by the same convex-concave iterations, the LP
//! `min sigma` (minus a small nudge towards larger `x`, see `Goal::Slack`) over the linear limit
//! rows and the jerk rows' tangents, each relaxed by `sigma` in units of its right-hand side,
//! `sigma >= -1e-3`, with the ends held: from the law joining the held values (never slower than
//! the uniform start), then, if that stalls, from the uniform start with the ends put back. At
//! `sigma <= 1e-9` the iterate meets every limit at the checks and phase 2 (time minimisation,
//! feasible iterates) starts from it; if phase 1 stalls above, the error names the end speed
//! (phase 1 with each end held alone tells which), the limit, the joint and the place, and says
//! that phase 1 is a local method. Phase 2 then runs as above with the ends held.
//!
//! # Uniform time scaling (the guarantee between the checked points)
//! `t -> lambda t` maps `x -> x / lambda^2`, so `qd / lambda`, `qdd / lambda^2`,
//! `qddd / lambda^3` and `tau -> (tau - c) / lambda^2 + c` (the torque moves towards the gravity
//! torque, which meets its limit wherever any motion does). The final law is scaled by the
//! smallest `lambda >= 1` for which every limit holds at `verification_per_interval` points of
//! every interval (`slowdown`); this keeps held ends at `x = 0`, so it applies whenever every
//! held speed is 0. With held non-zero speeds there is no slow-down: the points of the
//! verification where a limit is exceeded by more than `HELD_TOLERANCE / 2` join the checks,
//! phase 1 restores feasibility from the last iterate and phase 2 resumes, until every ratio to
//! a limit at the verification points is at most `1 + HELD_TOLERANCE` (`1e-5`; at most
//! `MAX_REFINEMENTS` rounds). Either way [`JerkLimitedRetiming::dense_ratios`] states the largest
//! ratio to each limit at the verification points.
//!
//! The time is computed with the substitution `s = a + (b - a)(3 w^2 - 2 w^3)` on every piece,
//! which removes the `1 / sqrt(s)` singularity of the integrand at an end where `x = 0` (there
//! `x ~ x'(0) s`), and Gauss-Legendre nodes in `w`; inside the last piece before such an end the
//! time is integrated from the end (`TimeLaw::elapsed_in_piece`).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use crate::robot::dynamics::DynamicsData;
use crate::timing::retiming::{
    infeasible_error, input_error, joint_label, retime, scaled, solve_lp2, uniform_times, GeometricPath, HalfPlane, PathPoint, RetimedSamples, Retiming, RetimingError, RetimingLimits, RetimingOptions, UNBOUNDED,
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
/// With held non-zero end speeds (no uniform slow-down): the refinements go on until every ratio
/// to a limit at the verification points is at most `1 + HELD_TOLERANCE` (or `MAX_REFINEMENTS`).
const HELD_TOLERANCE: f64 = 1e-5;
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
        self.table[piece] + self.elapsed_in_piece(piece, s)
    }

    /// Time from the start of table piece `piece` to `s` inside it. If the motion stops at the
    /// end (`x(length) = 0`, held there for a path that moves at its end), the last piece is
    /// integrated from `s` to the end instead: there `1 / sqrt(x)` is singular like
    /// `1 / sqrt(length - s)`, which the substitution removes only at a piece's ends.
    fn elapsed_in_piece(&self, piece: usize, s: f64) -> f64 {
        let pieces = self.intervals * TABLE_PIECES;
        if piece == pieces - 1 && *self.controls.last().unwrap() == 0.0 {
            (self.table[pieces] - self.table[piece]) - self.elapsed(s, self.length)
        } else {
            self.elapsed(self.piece_start(piece), s)
        }
    }

    /// `(s, sdot, sddot, sdddot)` at time `t` (clamped to `[0, total_time]`): `s` by bisection on
    /// the time of its table piece, then `sdot = sqrt(x)`, `sddot = x'/2`, `sdddot = sdot x''/2`.
    pub fn path_state(&self, t: f64) -> (f64, f64, f64, f64) {
        let t = t.clamp(0.0, self.total_time());
        let pieces = self.intervals * TABLE_PIECES;
        let piece = self.table.partition_point(|&ti| ti <= t).saturating_sub(1).min(pieces - 1);
        let (mut lo, mut hi) = (self.piece_start(piece), self.piece_start(piece + 1));
        let target = t - self.table[piece];
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if self.elapsed_in_piece(piece, mid) < target {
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
    /// The TOPP-RA retiming without jerk limits, run first (same limits, safety factor, start
    /// and end speeds): its diagnostics for infeasible limits and end speeds, and the reference
    /// time. Its start and end speeds are held (see the module notes on end conditions).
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
    /// Convex subproblems of phase 2 (time minimisation) solved.
    pub iterations: usize,
    /// Convex subproblems of phase 1 (held non-zero end speeds only) solved.
    pub phase1_iterations: usize,
    /// Time of the start (or of every phase-1 result) and of every iterate, before the uniform
    /// scaling.
    pub time_history: Vec<f64>,
    /// The largest ratio to each limit of the final law at the `verification_per_interval`
    /// points of every interval (at most 1 with the uniform slow-down; with held non-zero end
    /// speeds, at most about `1 + 1e-4` after the refinements).
    pub dense_ratios: LimitRatios,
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
        self.sample(path, &uniform_times(self.total_time, count))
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
    /// Phase 1: the slack variable's column, entered with coefficient -1 in every limit row.
    slack: Option<usize>,
    /// Variables held at a value (the end conditions), per column: their terms move to the
    /// right-hand side (they appear only in their own equality rows).
    held: Vec<Option<f64>>,
}

impl Rows {
    fn push(&mut self, entries: impl IntoIterator<Item = (usize, f64)>, mut rhs: f64) {
        let row = self.rhs.len();
        for (col, value) in entries {
            if let Some(Some(z)) = self.held.get(col) {
                rhs -= value * z;
            } else if value != 0.0 {
                self.rows.push(row);
                self.cols.push(col);
                self.values.push(value);
            }
        }
        self.rhs.push(rhs);
    }

    /// The row `(g . (x, x', x'')) <= rhs` of a check, divided by `scale > 0`, over the variables
    /// `z_i = controls_i / units_i`; dropped if it does not involve them. In phase 1 the row is
    /// relaxed to `... <= rhs / scale + slack`.
    fn push_check(&mut self, basis: &CubicBasis, g: [f64; 3], rhs: f64, scale: f64, units: &[f64]) {
        let coefficients: [f64; 4] = std::array::from_fn(|m| units[basis.first + m] * (0..3).map(|o| g[o] * basis.derivatives[o][m]).sum::<f64>() / scale);
        if coefficients.iter().all(|c| c.abs() < 1e-14) {
            return;
        }
        let slack = self.slack.map(|col| (col, -1.0));
        self.push((0..4).map(|m| (basis.first + m, coefficients[m])).chain(slack), rhs / scale);
    }
}

/// What a convex subproblem minimises.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Goal {
    /// Phase 2: the time, under the limits (feasible iterates).
    Time,
    /// Phase 1 (an LP): the largest relative excess `sigma >= -SLACK_FLOOR` over the limit rows
    /// (each row in units of its right-hand side or limit) under the end conditions, minus
    /// `SPEED_NUDGE` times the mean control point in units of its last value. The nudge keeps
    /// the interior-point solution off the slow centre of the feasible set (pure `min sigma`
    /// lands there, and phase 2 then needs many iterations to speed up, the jerk rows' tangent
    /// letting `x` at most triple per iteration); it is small enough that `sigma` still reaches
    /// its least value (relaxing the limits by `d sigma` raises the controls by about `d sigma`).
    Slack,
}

/// Phase 1 stops at `sigma <= PHASE1_TOLERANCE`; it asks for `sigma >= -SLACK_FLOOR`, a little
/// interior for phase 2 (like the 0.1 % of the uniform start).
const PHASE1_TOLERANCE: f64 = 1e-9;
const SLACK_FLOOR: f64 = 1e-3;
const SPEED_NUDGE: f64 = 1e-2;

/// One convex-concave iteration: the fastest law (or, in phase 1, the least excess over the
/// limits) meeting the linear limits and the jerk limits' inner approximation at `previous`,
/// with the control points `fixed` (index, value) held; `None` if the solver fails. Returns the
/// control points and, in phase 1, the excess `sigma`.
fn subproblem(checks: &[Check], nodes: &[(CubicBasis, f64)], previous: &[f64], limits: &Limits, fixed: &[(usize, f64)], goal: Goal) -> Option<(Vec<f64>, f64)> {
    let controls = previous.len();
    // Each control point in units of its previous value (the iterate is z = 1), floored.
    let largest = previous.iter().fold(0.0_f64, |m, c| m.max(*c));
    let units: Vec<f64> = previous.iter().map(|c| c.max(1e-6 * largest)).collect();
    let mut rows = Rows::default();
    // End conditions first (the zero cone), only if there are any.
    for &(j, value) in fixed {
        rows.push([(j, 1.0)], value / units[j]);
    }
    let equalities = fixed.len();
    if equalities > 0 {
        rows.held = vec![None; controls];
        for &(j, value) in fixed {
            rows.held[j] = Some(value / units[j]);
        }
    }
    if goal == Goal::Slack {
        rows.slack = Some(controls);
        rows.push([(controls, -1.0)], SLACK_FLOOR);
    }
    for j in (0..controls).filter(|&j| !fixed.iter().any(|f| f.0 == j)) {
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
    let linear = rows.rhs.len() - equalities;
    let mut cones = Vec::new();
    if equalities > 0 {
        cones.push(SupportedConeT::ZeroConeT(equalities));
    }
    cones.push(SupportedConeT::NonnegativeConeT(linear));
    let (variables, objective) = match goal {
        Goal::Slack => {
            // An LP: sigma, and a nudge towards faster laws (each control in units of its last value).
            let mut objective: Vec<f64> = (0..controls).map(|j| if fixed.iter().any(|f| f.0 == j) { 0.0 } else { -SPEED_NUDGE / controls as f64 }).collect();
            objective.push(1.0);
            (controls + 1, objective)
        }
        Goal::Time => {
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
            cones.extend(std::iter::repeat_n(SupportedConeT::PowerConeT(1.0 / 3.0), nodes.len()));
            (variables, objective)
        }
    };
    let a = CscMatrix::new_from_triplets(rows.rhs.len(), variables, rows.rows, rows.cols, rows.values);
    let p = CscMatrix::zeros((variables, variables));
    // Clarabel's defaults; with held ends (new problems, not the rest-to-rest ones) an
    // interior-point run that stalls (InsufficientProgress, seen now and then on these
    // subproblems) is retried with shorter steps, then without equilibration.
    let variants: &[fn(&mut DefaultSettings<f64>)] = if fixed.is_empty() { &[|_| {}] } else { &[|_| {}, |s| s.max_step_fraction = 0.9, |s| s.equilibrate_enable = false] };
    let mut solution = None;
    for variant in variants {
        let mut settings = DefaultSettings { verbose: false, max_iter: 200, ..DefaultSettings::default() };
        variant(&mut settings);
        let mut solver = DefaultSolver::new(&p, &objective, &a, &rows.rhs, &cones, settings).ok()?;
        solver.solve();
        if matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            solution = Some(solver.solution.x);
            break;
        }
    }
    let solution = solution?;
    let mut next: Vec<f64> = solution[..controls].iter().zip(&units).map(|(z, u)| (z * u).max(0.0)).collect();
    // The end conditions exactly (the solver meets them to its tolerance).
    for &(j, value) in fixed {
        next[j] = value;
    }
    let slack = if goal == Goal::Slack { solution[controls] } else { 0.0 };
    Some((next, slack))
}

// ---------------------------------------------------------------------------------------------
// The retiming

/// The limits of the jerk-limited retiming, in the order of [`LimitRatios`].
const LIMIT_NAMES: [&str; 4] = ["torque", "velocity", "acceleration", "jerk"];

/// The largest `|value| / limit` over a set of path points and the joints, per limit (0 for a
/// limit that is not set).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LimitRatios {
    pub torque: f64,
    pub velocity: f64,
    pub acceleration: f64,
    pub jerk: f64,
}

impl LimitRatios {
    /// The largest of the four.
    pub fn max(&self) -> f64 {
        self.torque.max(self.velocity).max(self.acceleration).max(self.jerk)
    }
}

/// `(|value| / limit, joint)` of the worst joint at `check`, per limit in the order of
/// [`LIMIT_NAMES`] (`(0, 0)` for a limit that is not set).
fn check_ratios(check: &Check, controls: &[f64], limits: &Limits) -> [(f64, usize); 4] {
    let p = &check.point;
    let [x, x1, x2] = check.basis.apply(controls);
    let x = x.max(0.0);
    let mut worst = [(0.0, 0); 4];
    for j in 0..p.a.len() {
        let values = [
            ((p.a[j] * 0.5 * x1 + p.b[j] * x + p.c[j]).abs(), limits.torque[j]),
            ((p.q_s[j] * x.sqrt()).abs(), limits.velocity[j]),
            ((p.q_s[j] * 0.5 * x1 + p.q_ss[j] * x).abs(), limits.acceleration[j]),
            ((x.sqrt() * jerk_factor(p, j, [x, x1, x2])).abs(), limits.jerk[j]),
        ];
        for (w, (value, limit)) in worst.iter_mut().zip(values) {
            if limit.is_finite() && value / limit > w.0 {
                *w = (value / limit, j);
            }
        }
    }
    worst
}

/// [`check_ratios`] over all `checks`: the ratios per limit and the worst `(ratio, limit, joint,
/// check index)`.
fn limit_ratios(checks: &[Check], controls: &[f64], limits: &Limits) -> (LimitRatios, (f64, usize, usize, usize)) {
    let mut per_limit = [0.0_f64; 4];
    let mut worst = (0.0, 0, 0, 0);
    for (c, check) in checks.iter().enumerate() {
        for (k, (ratio, joint)) in check_ratios(check, controls, limits).into_iter().enumerate() {
            per_limit[k] = per_limit[k].max(ratio);
            if ratio > worst.0 {
                worst = (ratio, k, joint, c);
            }
        }
    }
    let [torque, velocity, acceleration, jerk] = per_limit;
    (LimitRatios { torque, velocity, acceleration, jerk }, worst)
}

/// Phase 1 of the fixed-end case: convex-concave iterations on [`Goal::Slack`] from `controls`
/// (which meet the end conditions `fixed`) until the excess over the limits at `checks` is
/// `<= PHASE1_TOLERANCE` or stops falling. Returns the last excess and the subproblems solved;
/// `controls` becomes the last iterate.
fn phase_one(checks: &[Check], nodes: &[(CubicBasis, f64)], controls: &mut Vec<f64>, limits: &Limits, fixed: &[(usize, f64)], max_iterations: usize) -> (f64, usize) {
    let mut best = f64::INFINITY;
    let mut solved = 0;
    let mut stalls = 0;
    while solved < max_iterations {
        let Some((next, sigma)) = subproblem(checks, nodes, controls, limits, fixed, Goal::Slack) else { break };
        solved += 1;
        *controls = next;
        if sigma <= PHASE1_TOLERANCE {
            return (sigma, solved);
        }
        // Stalled: twice in a row less than 0.1 % of progress (the excess is relative to the limits).
        if sigma > best - 1e-3 * best.abs() - 1e-9 {
            stalls += 1;
            if stalls == 2 {
                break;
            }
        } else {
            stalls = 0;
        }
        best = best.min(sigma);
    }
    (best, solved)
}

/// The start law of the iterations: all control points equal, the ones in `fixed` set to their
/// values, slowed uniformly (ignoring the ends) until it meets every limit at `checks`, and a
/// hair more so that the first subproblem has an interior. Nonzero end values are then put
/// back (phase 1 starts from there). `None` if no slow-down helps.
fn start_law(checks: &[Check], intervals: usize, fixed: &[(usize, f64)], limits: &Limits) -> Option<Vec<f64>> {
    let mut controls = vec![1.0; intervals + 3];
    for &(j, _) in fixed {
        controls[j] = 0.0;
    }
    let lambda = slowdown(checks, &controls, limits);
    if !lambda.is_finite() {
        return None;
    }
    let mut controls: Vec<f64> = controls.iter().map(|c| c / (lambda * lambda * 1.001)).collect();
    for &(j, value) in fixed {
        controls[j] = value;
    }
    Some(controls)
}

/// The law joining the held end values (linear in the control index; a single held value
/// throughout), never slower than `floor` (the uniform start): a start for phase 1 whose speeds
/// are consistent with the ends. Phase 1 lowers it where the limits need (lowering `x` is
/// never held back by the jerk rows' tangent, raising it is: at most three times per iteration).
fn joining_law(intervals: usize, fixed: &[(usize, f64)], floor: &[f64]) -> Vec<f64> {
    let last = intervals + 2;
    let value = |j: usize| fixed.iter().find(|f| f.0 == j).map(|f| f.1);
    let (x0, x1) = match (value(0), value(last)) {
        (Some(a), Some(b)) => (a, b),
        (Some(a), None) => (a, a),
        (None, Some(b)) => (b, b),
        (None, None) => (0.0, 0.0),
    };
    (0..=last).map(|i| (x0 + (x1 - x0) * i as f64 / last as f64).max(floor[i])).collect()
}

/// Phase 1 from the law joining the held end values ([`joining_law`]) and, if that stalls, from
/// the uniformly slowed start: the iterate of least excess, that excess and the subproblems solved.
fn feasible_start(checks: &[Check], nodes: &[(CubicBasis, f64)], intervals: usize, limits: &Limits, fixed: &[(usize, f64)], max_iterations: usize) -> (Vec<f64>, f64, usize) {
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut solved = 0;
    let uniform = start_law(checks, intervals, fixed, limits).unwrap_or_else(|| vec![0.0; intervals + 3]);
    for mut controls in [joining_law(intervals, fixed, &uniform), uniform.clone()] {
        for &(j, value) in fixed {
            controls[j] = value;
        }
        let (sigma, count) = phase_one(checks, nodes, &mut controls, limits, fixed, max_iterations);
        solved += count;
        if best.as_ref().is_none_or(|b| sigma < b.1) {
            best = Some((controls, sigma));
        }
        if sigma <= PHASE1_TOLERANCE {
            break;
        }
    }
    let (controls, sigma) = best.unwrap_or_else(|| (uniform, f64::INFINITY));
    (controls, sigma, solved)
}

/// The limits at an end held at path speed `speed > 0`, where `sddot` and `sdddot` are free
/// (the control points next to the end): the rows over `(sddot, sdddot)` of the `joints`, each
/// in units of its limit. The joint jerk there is
/// `q_sss sdot^3 + 3 q_ss sdot sddot + q_s sdddot`.
/// `q_s` and `q_ss` below `1e-9` of their largest values along the path (`scales`) count as 0:
/// a joint at rest with zero acceleration at the end, whose jerk there is `q_sss sdot^3`.
fn end_rows(p: &PathPoint, speed: f64, limits: &Limits, joints: &[usize], jerk_only: bool, scales: [f64; 2]) -> Vec<HalfPlane> {
    let x = speed * speed;
    let clean = |v: f64, scale: f64| if v.abs() <= 1e-9 * scale { 0.0 } else { v };
    let mut rows = Vec::new();
    for &j in joints {
        let (q_s, q_ss) = (clean(p.q_s[j], scales[0]), clean(p.q_ss[j], scales[1]));
        for sign in [1.0, -1.0] {
            let (jerk, torque, alpha) = (limits.jerk[j], limits.torque[j], limits.acceleration[j]);
            if jerk.is_finite() {
                rows.push(HalfPlane::new(sign * 3.0 * q_ss * speed / jerk, sign * q_s / jerk, 1.0 - sign * p.q_sss[j] * x * speed / jerk));
            }
            if jerk_only {
                continue;
            }
            if torque.is_finite() {
                rows.push(HalfPlane::new(sign * p.a[j] / torque, 0.0, 1.0 - sign * (p.b[j] * x + p.c[j]) / torque));
            }
            if alpha.is_finite() {
                rows.push(HalfPlane::new(sign * q_s / alpha, 0.0, 1.0 - sign * q_ss * x / alpha));
            }
        }
    }
    rows
}

/// A necessary condition at the held ends, exact: some `(sddot, sdddot)` meets every limit at
/// the end itself. `Some(error)` naming the end (and the joint, if one alone is the cause) if not.
fn end_point_error(path: &GeometricPath, checks: &[Check], limits: &Limits, fixed: &[(usize, f64)]) -> Option<RetimingError> {
    let feasible = |rows: &[HalfPlane]| solve_lp2([0.0, 0.0], rows, [-UNBOUNDED; 2], [UNBOUNDED; 2]).is_some();
    let largest = |f: &dyn Fn(&PathPoint) -> &Vec<f64>| checks.iter().flat_map(|c| f(&c.point).iter()).fold(0.0_f64, |m, v| m.max(v.abs()));
    let scales = [largest(&|p| &p.q_s), largest(&|p| &p.q_ss)];
    for &(index, x) in fixed.iter().filter(|f| f.1 > 0.0) {
        let (name, check) = if index == 0 { ("start", &checks[0]) } else { ("end", &checks[checks.len() - 1]) };
        let (p, speed) = (&check.point, x.sqrt());
        let all: Vec<usize> = (0..path.dof()).collect();
        if feasible(&end_rows(p, speed, limits, &all, false, scales)) {
            continue;
        }
        let place = format!("s = {}, t = {:.4} s of the original path", p.s, path.original_time(p.s));
        let culprit = (0..path.dof()).find(|&j| !feasible(&end_rows(p, speed, limits, &[j], false, scales)));
        let message = match culprit {
            Some(j) => {
                let what = if feasible(&end_rows(p, speed, limits, &[j], true, scales)) { "jerk limit together with its torque or acceleration limit" } else { "jerk limit" };
                let jerk = (p.q_sss[j] * x * speed).abs();
                format!(
                    "jerk retiming: the {name} speed {speed} is incompatible with the limits: at the {name} of the path ({place}) no path acceleration and jerk meet the {what} of {} (its jerk there is q_sss sdot^3 + 3 q_ss sdot sddot + q_s sdddot, with |q_sss sdot^3| = {jerk:.6} rad/s^3, q_ss = {:.3e}, q_s = {:.3e}; jerk limit {} rad/s^3); lower the {name} speed or relax the limits",
                    joint_label(&path.model, j),
                    p.q_ss[j],
                    p.q_s[j],
                    limits.jerk[j],
                )
            }
            None => {
                // A pair of joints whose limits no (sddot, sdddot) meets together, if there is one.
                let pair = (0..path.dof()).flat_map(|i| (i + 1..path.dof()).map(move |j| (i, j))).find(|&(i, j)| !feasible(&end_rows(p, speed, limits, &[i, j], false, scales)));
                let joints = match pair {
                    Some((i, j)) => format!("{} and {} together", joint_label(&path.model, i), joint_label(&path.model, j)),
                    None => "the joints together".to_string(),
                };
                format!("jerk retiming: the {name} speed {speed} is incompatible with the limits: at the {name} of the path ({place}) no path acceleration and jerk meet the jerk, torque and acceleration limits of {joints} (the joint jerk there is q_sss sdot^3 + 3 q_ss sdot sddot + q_s sdddot); lower the {name} speed or relax the limits")
            }
        };
        return Some(RetimingError { infeasible: true, joint: culprit, s: Some(p.s), t: Some(path.original_time(p.s)), message });
    }
    None
}

/// Names the end speed that phase 1 could not reconcile with the limits, and the limit.
#[allow(clippy::too_many_arguments)]
fn end_speed_error(path: &GeometricPath, checks: &[Check], nodes: &[(CubicBasis, f64)], intervals: usize, limits: &Limits, fixed: &[(usize, f64)], controls: &[f64], sigma: f64, options: &JerkRetimingOptions) -> RetimingError {
    let last = intervals + 2;
    let speed = |j: usize| fixed.iter().find(|f| f.0 == j).map_or(0.0, |f| f.1.sqrt());
    let describe = |j: usize| if j == 0 { format!("start speed {} (sdot at s = 0)", speed(0)) } else { format!("end speed {} (sdot at s = {})", speed(last), path.length()) };
    // Which end alone is incompatible: phase 1 with only that end held.
    let mut culprit = None;
    let mut worst_controls = controls.to_vec();
    let mut excess = sigma;
    if fixed.len() == 1 {
        culprit = Some(describe(fixed[0].0));
    } else {
        for &end in fixed {
            let alone = [end];
            let (trial, s, _) = feasible_start(checks, nodes, intervals, limits, &alone, options.max_iterations);
            if s > PHASE1_TOLERANCE {
                culprit = Some(describe(end.0));
                worst_controls = trial;
                excess = s;
                break;
            }
        }
    }
    let what = culprit.unwrap_or_else(|| format!("{} together with the {}", describe(0), describe(last)));
    let (_, (ratio, kind, joint, c)) = limit_ratios(checks, &worst_controls, limits);
    let s = checks[c].point.s;
    let t = path.original_time(s);
    RetimingError {
        infeasible: true,
        joint: Some(joint),
        s: Some(s),
        t: Some(t),
        message: format!(
            "jerk retiming: found no smooth time law with the {what} under the limits: the closest found (phase 1 of the convex-concave procedure, a local method; excess {:.3e} over the linearised limits) still exceeds the {} limit of {} {:.2} times at s = {s:.4} of [0, {}] (t = {t:.4} s of the original path); lower that speed or relax the limits",
            excess.max(0.0),
            LIMIT_NAMES[kind],
            joint_label(&path.model, joint),
            ratio,
            path.length(),
        ),
    }
}

/// Retimes `path` under `limits` and the jerk limits `jerk` (one per joint, positive, infinite
/// for none, at least one finite), with the start and end path speeds of `options.reference`;
/// see the module documentation.
pub fn retime_jerk_limited(path: &GeometricPath, limits: &RetimingLimits, jerk: &[f64], options: &JerkRetimingOptions) -> Result<JerkLimitedRetiming, RetimingError> {
    let n = path.dof();
    let factor = options.reference.safety_factor;
    let jerk = scaled(&Some(jerk.to_vec()), n, 1.0, "jerk")?;
    if jerk.iter().all(|j| !j.is_finite()) {
        return Err(input_error("jerk limits: at least one joint needs a finite limit (leave them out for none)".into()));
    }
    if options.spline_intervals < 2 || options.checks_per_interval < 2 || options.verification_per_interval < 2 {
        return Err(input_error(format!(
            "jerk retiming: at least 2 spline intervals and 2 checks per interval, got {}, {} and {}",
            options.spline_intervals, options.checks_per_interval, options.verification_per_interval
        )));
    }
    // TOPP-RA first: it validates the other limits and the end speeds, and names the joint and
    // place (or the end) if they are infeasible.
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
    // End conditions: x = sdot^2 is held at an end where the speed is given (non-zero) or the
    // path moves (q_s != 0); at an end where the path is at rest and the speed is 0 the joints
    // stop whatever sdot is, and x is left free there (the faster start).
    let speed_scale = checked.iter().flat_map(|c| c.point.q_s.iter()).fold(0.0_f64, |m, v| m.max(v.abs()));
    let mut fixed = Vec::new();
    for (index, check, speed) in [(0, &checked[0], options.reference.start_speed), (m + 2, &checked[checked.len() - 1], options.reference.end_speed)] {
        let moving = check.point.q_s.iter().fold(0.0_f64, |m, v| m.max(v.abs())) > 1e-9 * speed_scale;
        if speed != 0.0 || moving {
            fixed.push((index, speed * speed));
        }
    }
    // With every held end at x = 0 (or none), t -> lambda t keeps the end conditions: the
    // uniform slow-down gives a feasible start and the final guarantee. Otherwise phase 1.
    let uniform = fixed.iter().all(|&(_, x)| x == 0.0);
    if let Some(error) = end_point_error(path, &checked, &limits, &fixed) {
        return Err(error);
    }
    let Some(mut controls) = start_law(&checked, m, &fixed, &limits) else {
        return Err(infeasible_error("jerk retiming: no uniform slow-down of a smooth law meets the limits (a torque limit equals the gravity torque somewhere)".into()));
    };
    let nodes = time_nodes(&law);
    let verification = checks(path, &law, options.verification_per_interval, &limits.velocity);
    let mut time_history = Vec::new();
    let mut iterations = 0;
    let mut phase1_iterations = 0;
    let mut time_scale = 1.0;
    let mut refinements = 0;
    if uniform {
        time_history.push(quadrature_time(&nodes, &controls));
    }
    loop {
        if !uniform {
            // Phase 1: a law meeting the end conditions and the limits at the checks; first
            // from a law joining the end values, in the refinements from the last iterate.
            if refinements == 0 {
                let (start, sigma, solved) = feasible_start(&checked, &nodes, m, &limits, &fixed, options.max_iterations);
                phase1_iterations += solved;
                if sigma > PHASE1_TOLERANCE {
                    return Err(end_speed_error(path, &checked, &nodes, m, &limits, &fixed, &start, sigma, options));
                }
                controls = start;
            } else {
                let mut restored = controls.clone();
                let (sigma, solved) = phase_one(&checked, &nodes, &mut restored, &limits, &fixed, options.max_iterations);
                phase1_iterations += solved;
                if sigma > PHASE1_TOLERANCE {
                    // Keep the last law (feasible at the earlier checks); its ratios are reported.
                    break;
                }
                controls = restored;
            }
            time_history.push(quadrature_time(&nodes, &controls));
        }
        let mut round = 0;
        while round < options.max_iterations {
            let Some((next, _)) = subproblem(&checked, &nodes, &controls, &limits, &fixed, Goal::Time) else { break };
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
        if !uniform {
            // No slow-down keeps the held end speeds: refine until the ratios to the limits at
            // the verification points are within HELD_TOLERANCE.
            let ratio = |c: &Check| check_ratios(c, &controls, &limits).iter().fold(0.0_f64, |m, r| m.max(r.0));
            if verification.iter().all(|c| ratio(c) <= 1.0 + HELD_TOLERANCE) || refinements == MAX_REFINEMENTS {
                break;
            }
            checked.extend(verification.iter().filter(|c| ratio(c) > 1.0 + 0.5 * HELD_TOLERANCE).cloned());
            refinements += 1;
            continue;
        }
        let excess = slowdown(&verification, &controls, &limits).max(1.0);
        if excess <= 1.0 + REFINE_TOLERANCE || refinements == MAX_REFINEMENTS {
            time_scale = excess;
            break;
        }
        // Enforce the limits also where the verification found them exceeded, from the slowed
        // law (which meets them at every verification point, so at every check).
        checked.extend(verification.iter().filter(|c| check_slowdown(c, &controls, &limits) > 1.0 + 0.5 * REFINE_TOLERANCE).cloned());
        {
            controls.iter_mut().for_each(|c| *c /= excess * excess);
            time_history.push(quadrature_time(&nodes, &controls));
        }
        refinements += 1;
    }
    let law = TimeLaw::new(path.length(), m, controls).slowed(time_scale);
    let (dense_ratios, _) = limit_ratios(&verification, &law.controls, &limits);
    let total_time = law.total_time();
    let reference = without_jerk.total_time;
    let ends = if fixed.is_empty() {
        "from rest to rest (sdot free at both ends)".to_string()
    } else {
        let speed = |j: usize, name: &str| match fixed.iter().find(|f| f.0 == j) {
            Some(&(_, x)) => format!("{name} speed {}", x.sqrt()),
            None => format!("{name} sdot free"),
        };
        format!("{}, {}", speed(0, "start"), speed(m + 2, "end"))
    };
    let finish = if uniform {
        format!("then slowed uniformly by {time_scale:.6} to meet them at {} points per interval", options.verification_per_interval)
    } else {
        format!("{phase1_iterations} of them phase 1 (end speeds held, so no uniform slow-down)")
    };
    let message = format!(
        "jerk-limited along the path: {total_time:.6} s, {:+.2} % against {reference:.6} s without jerk limits (TOPP-RA); {ends}; x = sdot^2 a cubic B-spline of {m} intervals, {} convex-concave iterations, limits enforced at {} points per interval ({} added in {refinements} refinements), {finish}; largest ratios to the limits at {} points per interval: torque {:.6}, velocity {:.6}, acceleration {:.6}, jerk {:.6}; safety factor {factor}",
        100.0 * (total_time / reference - 1.0),
        iterations + phase1_iterations,
        options.checks_per_interval,
        checked.len() - (m * (options.checks_per_interval - 1) + 1),
        options.verification_per_interval,
        dense_ratios.torque,
        dense_ratios.velocity,
        dense_ratios.acceleration,
        dense_ratios.jerk,
    );
    Ok(JerkLimitedRetiming { law, total_time, time_scale, iterations, phase1_iterations, time_history, dense_ratios, without_jerk, message })
}
