//! Time-optimal retiming (TOPP-RA) against brute force, closed forms and its own limits.

use growpath::robot::dynamics::{rnea, DynamicsData};
use growpath::robot::model::{park3r, Inertia, Joint, JointType, Link, RobotModel};
use growpath::timing::retiming::{retime, solve_lp2, GeometricPath, HalfPlane, RetimingLimits, RetimingOptions};
use growpath::path::spline::{initial_guess, BoundaryState, SplineSpace};
use nalgebra::{DMatrix, Isometry3, Matrix3, Unit, Vector3};

/// A small deterministic generator (xorshift64*), uniform in [lo, hi).
struct Random(u64);

impl Random {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * r
    }
}

/// Brute force: every intersection of two boundary lines (box included) that is feasible.
fn brute_force(objective: [f64; 2], constraints: &[HalfPlane], lower: [f64; 2], upper: [f64; 2]) -> Option<f64> {
    let mut rows = constraints.to_vec();
    rows.push(HalfPlane::new(1.0, 0.0, upper[0]));
    rows.push(HalfPlane::new(-1.0, 0.0, -lower[0]));
    rows.push(HalfPlane::new(0.0, 1.0, upper[1]));
    rows.push(HalfPlane::new(0.0, -1.0, -lower[1]));
    let mut best: Option<f64> = None;
    for i in 0..rows.len() {
        for j in i + 1..rows.len() {
            let (a, b) = (rows[i], rows[j]);
            let det = a.a[0] * b.a[1] - a.a[1] * b.a[0];
            if det.abs() < 1e-12 {
                continue;
            }
            let z = [(a.b * b.a[1] - a.a[1] * b.b) / det, (a.a[0] * b.b - a.b * b.a[0]) / det];
            if rows.iter().all(|h| h.a[0] * z[0] + h.a[1] * z[1] <= h.b + 1e-9 * (1.0 + h.b.abs())) {
                let value = objective[0] * z[0] + objective[1] * z[1];
                best = Some(best.map_or(value, |v: f64| v.max(value)));
            }
        }
    }
    best
}

#[test]
fn lp2_matches_brute_force_on_random_lps() {
    let mut random = Random(0x9E37_79B9_7F4A_7C15);
    let (mut feasible, mut infeasible) = (0, 0);
    for case in 0..4000 {
        let m = 1 + case % 9;
        let constraints: Vec<HalfPlane> = (0..m)
            .map(|_| {
                let angle = random.uniform(0.0, std::f64::consts::TAU);
                let scale = random.uniform(0.1, 10.0);
                HalfPlane::new(scale * angle.cos(), scale * angle.sin(), scale * random.uniform(-3.0, 6.0))
            })
            .collect();
        let objective = [random.uniform(-1.0, 1.0), random.uniform(-1.0, 1.0)];
        let (lower, upper) = ([-10.0, random.uniform(-10.0, 0.0)], [random.uniform(0.0, 10.0), 10.0]);
        let expected = brute_force(objective, &constraints, lower, upper);
        let got = solve_lp2(objective, &constraints, lower, upper);
        match (expected, got) {
            (Some(value), Some(z)) => {
                feasible += 1;
                let got_value = objective[0] * z[0] + objective[1] * z[1];
                assert!((got_value - value).abs() < 1e-7 * (1.0 + value.abs()), "case {case}: {got_value} vs brute force {value}");
                for h in &constraints {
                    assert!(h.a[0] * z[0] + h.a[1] * z[1] <= h.b + 1e-7 * (1.0 + h.b.abs()), "case {case}: solution violates {h:?}");
                }
                assert!(z[0] >= lower[0] - 1e-9 && z[0] <= upper[0] + 1e-9 && z[1] >= lower[1] - 1e-9 && z[1] <= upper[1] + 1e-9);
            }
            (None, None) => infeasible += 1,
            (e, g) => panic!("case {case}: brute force {e:?}, solver {g:?} ({constraints:?}, objective {objective:?})"),
        }
    }
    assert!(feasible > 500 && infeasible > 500, "both outcomes exercised: {feasible} feasible, {infeasible} infeasible");
}

#[test]
fn lp2_handles_degenerate_rows() {
    // x + u = 1 as two inequalities, and a zero row 0 <= 2.
    let rows = [HalfPlane::new(1.0, 1.0, 1.0), HalfPlane::new(-1.0, -1.0, -1.0), HalfPlane::new(0.0, 0.0, 2.0)];
    let z = solve_lp2([0.0, 1.0], &rows, [-5.0, 0.0], [5.0, 5.0]).unwrap();
    assert!((z[1] - 5.0).abs() < 1e-12 && (z[0] + 4.0).abs() < 1e-9, "{z:?}");
    assert!(solve_lp2([0.0, 1.0], &[HalfPlane::new(0.0, 0.0, -1.0)], [-1.0, -1.0], [1.0, 1.0]).is_none());
}

/// One prismatic joint along x (gravity along -z does not load it): a double integrator.
fn slider(mass: f64) -> RobotModel {
    RobotModel {
        name: "slider".into(),
        joints: vec![Joint {
            name: "slide".into(),
            joint_type: JointType::Prismatic,
            placement: Isometry3::identity(),
            axis: Unit::new_normalize(Vector3::x()),
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
        }],
        links: vec![Link { name: "cart".into(), inertia: Inertia { mass, com: Vector3::zeros(), rotational: Matrix3::identity() * 0.1 }, bodies: vec![] }],
        dependents: Vec::new(),
        gravity: Vector3::new(0.0, 0.0, -9.81),
    }
}

/// The straight line from 0 to `distance` as a quintic B-spline (it reproduces linear functions:
/// the coefficient of the function centred at `j` is the line's value there).
fn line(model: RobotModel, distance: f64, k: usize) -> GeometricPath {
    let space = SplineSpace::new(k, 1.0);
    let coefficients = DMatrix::from_fn(1, k + 5, |_, c| distance * (c as f64 - 2.0) / k as f64);
    GeometricPath::new(model, space, coefficients)
}

/// Minimum time over `distance` from rest to rest with `|v| <= v_max`, `|a| <= a_max`.
fn bang_bang_time(distance: f64, v_max: f64, a_max: f64) -> f64 {
    if distance >= v_max * v_max / a_max {
        distance / v_max + v_max / a_max
    } else {
        2.0 * (distance / a_max).sqrt()
    }
}

#[test]
fn double_integrator_is_bang_bang_with_the_closed_form_time() {
    // Trapezoidal (cruise at v_max) and triangular profiles; switches fall on grid points.
    for (distance, v_max, a_max) in [(1.0, 1.0, 2.0), (1.0, 10.0, 4.0), (2.5, 3.0, 7.2)] {
        let path = line(slider(3.0), distance, 8);
        let limits = RetimingLimits { torque: None, velocity: Some(vec![v_max]), acceleration: Some(vec![a_max]) };
        let options = RetimingOptions { grid_intervals: 400, ..RetimingOptions::default() };
        let r = retime(&path, &limits, &options).unwrap();
        let expected = bang_bang_time(distance, v_max, a_max);
        assert!((r.total_time - expected).abs() < 1e-9 * expected, "{distance} {v_max} {a_max}: {} vs {expected}", r.total_time);
        // Bang-bang: the joint acceleration is +a_max, 0 or -a_max on every interval.
        let q_s = distance / 8.0;
        for (i, u) in r.sdd.iter().enumerate() {
            let qdd = q_s * u;
            let off = [a_max, 0.0, -a_max].iter().map(|a| (qdd - a).abs()).fold(f64::INFINITY, f64::min);
            assert!(off < 1e-6 * a_max, "interval {i}: joint acceleration {qdd}");
        }
    }
}

#[test]
fn force_limit_on_a_mass_is_an_acceleration_limit() {
    let (mass, force, distance) = (2.0, 5.0, 1.5);
    let path = line(slider(mass), distance, 5);
    let limits = RetimingLimits { torque: Some(vec![force]), velocity: None, acceleration: None };
    let r = retime(&path, &limits, &RetimingOptions { grid_intervals: 500, ..RetimingOptions::default() }).unwrap();
    let expected = 2.0 * (distance / (force / mass)).sqrt();
    assert!((r.total_time - expected).abs() < 1e-9 * expected, "{} vs {expected}", r.total_time);
}

fn paper_path() -> GeometricPath {
    let start = BoundaryState::at_rest(vec![-4.0 * std::f64::consts::PI / 9.0, -std::f64::consts::FRAC_PI_4, -std::f64::consts::FRAC_PI_4]);
    let goal = BoundaryState::at_rest(vec![4.0 * std::f64::consts::PI / 9.0, std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_4]);
    let space = SplineSpace::new(20, 1.0);
    let free = initial_guess(&space, &start, &goal, 100);
    let coefficients = space.expand(&free, &start, &goal);
    GeometricPath::new(park3r(), space, coefficients)
}

fn paper_limits() -> RetimingLimits {
    RetimingLimits { torque: Some(vec![1000.0, 1000.0, 200.0]), velocity: Some(vec![12.0; 3]), acceleration: None }
}

#[test]
fn torque_coefficients_reproduce_rnea() {
    let path = paper_path();
    let mut data = DynamicsData::new(&path.model);
    for &(s, sd, sdd) in &[(0.7, 3.0, -2.0), (9.3, 25.0, 40.0), (17.0, 11.0, 0.5)] {
        let p = path.point(&mut data, s);
        let qd: Vec<f64> = p.q_s.iter().map(|v| v * sd).collect();
        let qdd: Vec<f64> = p.q_s.iter().zip(&p.q_ss).map(|(a, b)| a * sdd + b * sd * sd).collect();
        let tau = rnea(&path.model, &mut data, &p.q, &qd, &qdd).clone();
        for j in 0..3 {
            let model = p.a[j] * sdd + p.b[j] * sd * sd + p.c[j];
            assert!((model - tau[j]).abs() < 1e-9 * (1.0 + tau[j].abs()), "s={s} joint {j}: {model} vs {}", tau[j]);
        }
    }
}

#[test]
fn limits_hold_on_the_grid_and_densely() {
    let path = paper_path();
    let limits = paper_limits();
    let r = retime(&path, &limits, &RetimingOptions::default()).unwrap();
    assert!(r.total_time > 0.1 && r.total_time < 1.0, "{}", r.total_time);
    let (torque, velocity) = (limits.torque.clone().unwrap(), limits.velocity.clone().unwrap());
    let mut data = DynamicsData::new(&path.model);
    // On the grid, from both sides: the interval before (u_{i-1}) and after (u_i) each point.
    let n = r.s.len() - 1;
    for i in 0..=n {
        let p = path.point(&mut data, r.s[i]);
        for u in [r.sdd[i.saturating_sub(1)], r.sdd[i.min(n - 1)]] {
            for j in 0..3 {
                let tau = p.a[j] * u + p.b[j] * r.x[i] + p.c[j];
                assert!(tau.abs() <= torque[j] * (1.0 + 1e-7), "grid {i} joint {j}: tau {tau}");
                assert!((p.q_s[j] * r.sd[i]).abs() <= velocity[j] * (1.0 + 1e-7), "grid {i} joint {j}: velocity");
            }
        }
    }
    assert!(r.x[0] == 0.0 && r.x[n] == 0.0);
    // Densely resampled in time, torques by rnea: within 0.1 %.
    let samples = r.sample_uniform(&path, 20001);
    let mut worst = 0.0_f64;
    for m in 0..samples.t.len() {
        for j in 0..3 {
            worst = worst.max(samples.tau[m][j].abs() / torque[j]).max(samples.qd[m][j].abs() / velocity[j]);
        }
    }
    assert!(worst <= 1.001, "dense resampling: largest limit ratio {worst}");
    assert!(worst > 0.99, "some limit is active: {worst}");
    assert!((samples.q[samples.t.len() - 1][0] - 4.0 * std::f64::consts::PI / 9.0).abs() < 1e-9);
}

#[test]
fn enforcing_only_the_interval_ends_overshoots_near_the_degenerate_ends() {
    // The paths start and stop with q_s = 0, where the optimal x ~ 1 / distance to the end: the
    // excess between checked points does not shrink with the grid, only with more checks.
    let path = paper_path();
    let limits = paper_limits();
    let worst = |checks: usize, grid: usize| {
        let r = retime(&path, &limits, &RetimingOptions { grid_intervals: grid, checks_per_interval: checks, ..RetimingOptions::default() }).unwrap();
        let samples = r.sample_uniform(&path, 100001);
        samples.tau.iter().map(|tau| (0..3).map(|j| tau[j].abs() / limits.torque.as_ref().unwrap()[j]).fold(0.0, f64::max)).fold(0.0, f64::max)
    };
    let (two_coarse, two_fine, nine) = (worst(2, 500), worst(2, 2000), worst(9, 1000));
    assert!(two_coarse > 1.01 && two_fine > 1.01, "{two_coarse} {two_fine}");
    assert!(nine < 1.001, "{nine}");
}

#[test]
fn torque_limit_below_gravity_names_the_joint_and_the_place() {
    let path = paper_path();
    let limits = RetimingLimits { torque: Some(vec![1000.0, 100.0, 200.0]), velocity: Some(vec![12.0; 3]), acceleration: None };
    let error = retime(&path, &limits, &RetimingOptions::default()).unwrap_err();
    assert_eq!(error.joint, Some(1), "{error}");
    assert!(error.message.contains("joint 2") && error.message.contains("gravity"), "{error}");
    let (s, t) = (error.s.unwrap(), error.t.unwrap());
    assert!((0.0..=20.0).contains(&s) && (t - s / 20.0).abs() < 1e-12, "{error}");
}

#[test]
fn bad_input_is_an_error() {
    let path = paper_path();
    let limits = RetimingLimits { torque: Some(vec![1000.0, -1.0, 200.0]), ..RetimingLimits::default() };
    let error = retime(&path, &limits, &RetimingOptions::default()).unwrap_err();
    assert!(error.message.contains("joint 2"), "{error}");
    let error = retime(&path, &paper_limits(), &RetimingOptions { grid_intervals: 1, ..RetimingOptions::default() }).unwrap_err();
    assert!(error.message.contains("grid"), "{error}");
}

