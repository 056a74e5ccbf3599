//! Jerk-limited retiming: the time law's B-spline and time integral against closed forms, every
//! limit on a dense resampling (jerk also by finite differences of q(t)), TOPP-RA as the limit.

use growpath::timing::jerk_retiming::{retime_jerk_limited, JerkRetimingOptions, TimeLaw};
use growpath::robot::model::park3r;
use growpath::timing::retiming::{retime, GeometricPath, RetimingLimits, RetimingOptions};
use growpath::path::spline::{initial_guess, BoundaryState, SplineSpace};

fn paper_path_from(start: BoundaryState, goal: BoundaryState) -> GeometricPath {
    let space = SplineSpace::new(20, 1.0);
    let free = initial_guess(&space, &start, &goal, 100);
    let coefficients = space.expand(&free, &start, &goal);
    GeometricPath::new(park3r(), space, coefficients)
}

/// The paper's start and goal (Table 1), the initial guess of the planner as the path.
fn paper_path() -> GeometricPath {
    let (a, b) = (4.0 * std::f64::consts::PI / 9.0, std::f64::consts::FRAC_PI_4);
    paper_path_from(BoundaryState::at_rest(vec![-a, -b, -b]), BoundaryState::at_rest(vec![a, b, b]))
}

/// tau^c and omega^c of Table 1.
fn paper_limits() -> RetimingLimits {
    RetimingLimits { torque: Some(vec![1000.0, 1000.0, 200.0]), velocity: Some(vec![12.0; 3]), acceleration: None }
}

/// zeta^c of Table 1 (the paper's jerk normaliser), as a limit.
const PAPER_JERK: [f64; 3] = [1000.0; 3];

#[test]
fn cubic_basis_sums_to_one_and_differentiates_consistently() {
    let controls: Vec<f64> = (0..13).map(|i| 1.0 + (0.7 * i as f64).sin()).collect();
    let law = TimeLaw::new(5.0, 10, controls.clone());
    let [x0, ..] = law.evaluate(0.0);
    let [x1, ..] = law.evaluate(5.0);
    assert!((x0 - controls[0]).abs() < 1e-14 && (x1 - controls[12]).abs() < 1e-14, "clamped ends: {x0} {x1}");
    let step = 1e-5;
    for m in 1..500 {
        let s = 5.0 * m as f64 / 500.0 + 1e-3;
        let b = law.basis(s);
        assert!((b.derivatives[0].iter().sum::<f64>() - 1.0).abs() < 1e-13 && b.derivatives[1].iter().sum::<f64>().abs() < 1e-11);
        let [_, d1, d2] = law.evaluate(s);
        let (lo, hi) = (law.evaluate(s - step), law.evaluate(s + step));
        assert!((d1 - (hi[0] - lo[0]) / (2.0 * step)).abs() < 1e-6 * (1.0 + d1.abs()), "x' at {s}");
        assert!((d2 - (hi[1] - lo[1]) / (2.0 * step)).abs() < 1e-5 * (1.0 + d2.abs()), "x'' at {s}");
    }
}

#[test]
fn time_integral_and_its_inverse_match_closed_forms() {
    // Control points at the Greville abscissae reproduce x(s) = s + offset exactly; the time is
    // 2 (sqrt(L + offset) - sqrt(offset)), singular like 1/sqrt(s) at s = 0 for offset 0.
    let (length, m) = (3.0, 12);
    let knots: Vec<f64> = (0..m + 7).map(|i: usize| if i <= 3 { 0.0 } else if i >= m + 3 { length } else { (i - 3) as f64 * length / m as f64 }).collect();
    for offset in [0.0, 0.5] {
        let controls = (0..m + 3).map(|i| (knots[i + 1] + knots[i + 2] + knots[i + 3]) / 3.0 + offset).collect();
        let law = TimeLaw::new(length, m, controls);
        let expected = 2.0 * ((length + offset).sqrt() - offset.sqrt());
        // 8 Gauss nodes per piece: ~1e-10 relative on the singular first piece, exact elsewhere.
        assert!((law.total_time() - expected).abs() < 1e-9 * expected, "offset {offset}: {} vs {expected}", law.total_time());
        for &t in &[0.0, 0.013, 0.4, 0.9 * expected, expected] {
            let (s, sd, sdd, sddd) = law.path_state(t);
            // s(t) = (t/2 + sqrt(offset))^2 - offset: sdot = t/2 + sqrt(offset), sddot = 1/2, sdddot = 0.
            let exact = (0.5 * t + offset.sqrt()).powi(2) - offset;
            assert!((s - exact).abs() < 1e-9, "s({t}) = {s}, expected {exact}");
            assert!((sd - (0.5 * t + offset.sqrt())).abs() < 1e-9 && (sdd - 0.5).abs() < 1e-12 && sddd.abs() < 1e-9, "{t}: {sd} {sdd} {sddd}");
            assert!((law.time_at(s) - t).abs() < 1e-12, "time_at inverts path_state");
        }
    }
}

/// The largest |value| / limit over samples and joints.
fn worst(values: &[Vec<f64>], limits: &[f64]) -> f64 {
    values.iter().flat_map(|v| v.iter().zip(limits).map(|(v, l)| v.abs() / l)).fold(0.0, f64::max)
}

#[test]
fn jerk_limited_motion_meets_every_limit_on_a_dense_resampling() {
    let path = paper_path();
    let limits = paper_limits();
    let r = retime_jerk_limited(&path, &limits, &PAPER_JERK, &JerkRetimingOptions::default()).unwrap();
    let reference = r.without_jerk.total_time;
    assert!(r.total_time >= reference, "{} vs TOPP-RA {reference}", r.total_time);
    assert!(r.time_scale >= 1.0 && r.time_scale < 1.001 && r.iterations >= 2, "{}", r.message);
    let count = 20001;
    let samples = r.sample_uniform(&path, count);
    let (torque, jerk_ratio) = (worst(&samples.tau, limits.torque.as_ref().unwrap()), worst(&samples.qddd, &PAPER_JERK));
    let velocity = worst(&samples.qd, limits.velocity.as_ref().unwrap());
    println!("{}\ndense (20001 samples): torque {torque:.6}, velocity {velocity:.6}, jerk {jerk_ratio:.6} of the limits", r.message);
    assert!(torque <= 1.001 && velocity <= 1.001 && jerk_ratio <= 1.001, "{torque} {velocity} {jerk_ratio}");
    assert!(torque > 0.99 && jerk_ratio > 0.99, "torque and jerk limits both active: {torque} {jerk_ratio}");
    // The jerk from q(t) alone: third central differences at the midpoints of the samples.
    let dt = r.total_time / (count - 1) as f64;
    let mid_times: Vec<f64> = (1..count - 2).map(|i| (i as f64 + 0.5) * dt).collect();
    let mid = r.sample(&path, &mid_times);
    let mut largest_difference = 0.0_f64;
    for i in 1..count - 2 {
        for j in 0..3 {
            let q = |m: usize| samples.q[m][j];
            let differenced = (q(i + 2) - 3.0 * q(i + 1) + 3.0 * q(i) - q(i - 1)) / dt.powi(3);
            largest_difference = largest_difference.max((differenced - mid.qddd[i - 1][j]).abs() / PAPER_JERK[j]);
            assert!(differenced.abs() <= 1.001 * PAPER_JERK[j], "finite-difference jerk {differenced} at t = {}", mid_times[i - 1]);
        }
    }
    // The jerk has kinks where x''' jumps (the knots): there the stencil is only O(dt) accurate.
    println!("largest |finite-difference - analytic jerk| / limit: {largest_difference:.2e}");
    assert!(largest_difference < 5e-3, "analytic jerk vs finite differences of q(t): {largest_difference}");
    // Rest to rest: zero joint velocity and acceleration at both ends.
    for m in [0, count - 1] {
        assert!(samples.qd[m].iter().chain(&samples.qdd[m]).all(|v| v.abs() < 1e-9), "{:?} {:?}", samples.qd[m], samples.qdd[m]);
    }
    assert!((samples.q[count - 1][0] - 4.0 * std::f64::consts::PI / 9.0).abs() < 1e-9);
}

#[test]
fn jerk_limited_time_falls_to_the_toppra_time_as_the_limit_grows() {
    let path = paper_path();
    let limits = paper_limits();
    let times: Vec<f64> = [1e3, 1e4, 1e8].iter().map(|&j| retime_jerk_limited(&path, &limits, &[j; 3], &JerkRetimingOptions::default()).unwrap().total_time).collect();
    // TOPP-RA converges from above like 1/N; on a fine grid it is within ~0.01 % of the continuum.
    let fine = retime(&path, &limits, &RetimingOptions { grid_intervals: 16000, ..RetimingOptions::default() }).unwrap().total_time;
    println!("jerk-limited times {times:?}, TOPP-RA (16000 intervals) {fine}");
    assert!(times[0] > times[1] && times[1] > times[2], "{times:?}");
    assert!(times[0] > 1.1 * fine, "the paper's zeta^c binds: {times:?}");
    assert!((times[2] - fine).abs() < 1e-3 * fine, "huge jerk limit: {} vs TOPP-RA {fine}", times[2]);
}

#[test]
fn invalid_jerk_limits_and_paths_are_errors() {
    let path = paper_path();
    let limits = paper_limits();
    let options = JerkRetimingOptions::default();
    for (jerk, needle) in [
        (vec![1000.0, 0.0, 1000.0], "joint 2"),
        (vec![1000.0, 1000.0, -5.0], "joint 3"),
        (vec![f64::NAN, 1000.0, 1000.0], "joint 1"),
        (vec![1000.0; 2], "3 values"),
        (vec![f64::INFINITY; 3], "at least one"),
    ] {
        let error = retime_jerk_limited(&path, &limits, &jerk, &options).unwrap_err();
        assert!(!error.infeasible && error.message.contains(needle), "{jerk:?}: {error}");
    }
    // Infeasible torque limits: TOPP-RA's diagnosis, naming the joint.
    let weak = RetimingLimits { torque: Some(vec![1000.0, 100.0, 200.0]), ..paper_limits() };
    let error = retime_jerk_limited(&path, &weak, &PAPER_JERK, &options).unwrap_err();
    assert!(error.infeasible && error.joint == Some(1) && error.message.contains("gravity"), "{error}");
}

/// The paper's start and goal with joint velocities at both ends (the planner's initial guess
/// as the path): `q_s = velocity / beta` there, so the path is not at rest at its ends.
fn rolling_path() -> GeometricPath {
    let (a, b) = (4.0 * std::f64::consts::PI / 9.0, std::f64::consts::FRAC_PI_4);
    let start = BoundaryState { position: vec![-a, -b, -b], velocity: vec![2.0, 1.0, 0.0], acceleration: vec![0.0; 3] };
    let goal = BoundaryState { position: vec![a, b, b], velocity: vec![1.0, 0.0, -1.0], acceleration: vec![0.0; 3] };
    paper_path_from(start, goal)
}

fn with_speeds(start_speed: f64, end_speed: f64) -> JerkRetimingOptions {
    JerkRetimingOptions { reference: RetimingOptions { start_speed, end_speed, ..RetimingOptions::default() }, ..JerkRetimingOptions::default() }
}

/// Every limit on `count` uniform samples, the jerk also by third differences of q(t).
fn dense_check(r: &growpath::timing::jerk_retiming::JerkLimitedRetiming, path: &GeometricPath, limits: &RetimingLimits, jerk: &[f64], count: usize) -> [f64; 4] {
    let samples = r.sample_uniform(path, count);
    let torque = worst(&samples.tau, limits.torque.as_ref().unwrap());
    let velocity = worst(&samples.qd, limits.velocity.as_ref().unwrap());
    let analytic = worst(&samples.qddd, jerk);
    let dt = r.total_time / (count - 1) as f64;
    let mut differenced = 0.0_f64;
    for i in 1..count - 2 {
        for j in 0..path.dof() {
            let q = |m: usize| samples.q[m][j];
            differenced = differenced.max(((q(i + 2) - 3.0 * q(i + 1) + 3.0 * q(i) - q(i - 1)) / dt.powi(3)).abs() / jerk[j]);
        }
    }
    [torque, velocity, analytic, differenced]
}

#[test]
fn given_end_speeds_on_a_moving_path_are_met_exactly_under_every_limit() {
    let path = rolling_path();
    let limits = paper_limits();
    let beta = path.space.beta();
    // The original speed at both ends: the joints start and end with the problem's velocities.
    for (sd0, sd1) in [(beta, beta), (0.5 * beta, 2.0 * beta)] {
        let r = retime_jerk_limited(&path, &limits, &PAPER_JERK, &with_speeds(sd0, sd1)).unwrap();
        println!("{}", r.message);
        assert_eq!(r.time_scale, 1.0, "held end speeds: no uniform slow-down");
        assert!(r.phase1_iterations >= 1 && r.iterations >= 1);
        let (x0, x1) = (r.law.evaluate(0.0)[0], r.law.evaluate(path.length())[0]);
        assert!(x0 == sd0 * sd0 && x1 == sd1 * sd1, "end speeds held exactly: {} {}", x0.sqrt(), x1.sqrt());
        let samples = r.sample(&path, &[0.0, r.total_time]);
        assert!((samples.sd[0] - sd0).abs() < 1e-12 && (samples.sd[1] - sd1).abs() < 1e-12, "{:?}", samples.sd);
        let [v0, v1] = [[2.0, 1.0, 0.0], [1.0, 0.0, -1.0]];
        for j in 0..3 {
            assert!((samples.qd[0][j] - v0[j] * sd0 / beta).abs() < 1e-9 && (samples.qd[1][j] - v1[j] * sd1 / beta).abs() < 1e-9, "{:?}", samples.qd);
        }
        // Every limit on a dense resampling, the jerk also by third differences of q(t).
        let [torque, velocity, jerk, differenced] = dense_check(&r, &path, &limits, &PAPER_JERK, 20001);
        println!("dense (20001 samples): torque {torque:.6}, velocity {velocity:.6}, jerk {jerk:.6} (third differences {differenced:.6}); at the checks: {:?}", r.dense_ratios);
        assert!(torque <= 1.001 && velocity <= 1.001 && jerk <= 1.001 && differenced <= 1.001, "{torque} {velocity} {jerk} {differenced}");
        assert!(torque > 0.99 && jerk > 0.99, "the limits are active: {torque} {jerk}");
        assert!(r.dense_ratios.max() <= 1.0 + 1e-4, "{:?}", r.dense_ratios);
        // Slower than TOPP-RA with the same end speeds (on its grid and on a fine one).
        let fine = retime(&path, &limits, &RetimingOptions { grid_intervals: 16000, start_speed: sd0, end_speed: sd1, ..RetimingOptions::default() }).unwrap().total_time;
        assert!(r.total_time >= r.without_jerk.total_time && r.total_time >= fine, "{} vs TOPP-RA {} / {fine}", r.total_time, r.without_jerk.total_time);
    }
}

#[test]
fn a_moving_path_stopped_at_its_ends_keeps_the_uniform_slow_down() {
    // q_s != 0 at both ends and end speeds 0: x is held at 0 there, which t -> lambda t keeps.
    let path = rolling_path();
    let limits = paper_limits();
    let r = retime_jerk_limited(&path, &limits, &PAPER_JERK, &JerkRetimingOptions::default()).unwrap();
    println!("{}", r.message);
    assert_eq!(r.phase1_iterations, 0);
    assert!(r.law.evaluate(0.0)[0] == 0.0 && r.law.evaluate(path.length())[0] == 0.0);
    assert!(r.dense_ratios.max() <= 1.0 && r.time_scale >= 1.0);
    let samples = r.sample(&path, &[0.0, r.total_time]);
    assert!(samples.qd.iter().flatten().all(|v| v.abs() < 1e-12), "stopped at both ends: {:?}", samples.qd);
    let [torque, velocity, jerk, differenced] = dense_check(&r, &path, &limits, &PAPER_JERK, 20001);
    assert!(torque <= 1.001 && velocity <= 1.001 && jerk <= 1.001 && differenced <= 1.001, "{torque} {velocity} {jerk} {differenced}");
    assert!(r.total_time >= r.without_jerk.total_time);
}

#[test]
fn end_speeds_incompatible_with_the_limits_are_one_line_errors_naming_the_end() {
    let path = rolling_path();
    let limits = paper_limits();
    // Above what the velocity limits allow at the end (|q_s| sdot <= 12 rad/s): TOPP-RA's check.
    let error = retime_jerk_limited(&path, &limits, &PAPER_JERK, &with_speeds(20.0, 1000.0)).unwrap_err();
    assert!(error.infeasible && error.message.contains("end speed 1000") && !error.message.contains('\n'), "{error}");
    // Joint 3 starts at rest with zero acceleration (q_s = q_ss = 0 at s = 0), so its jerk there
    // is q_sss sdot^3 whatever sddot and sdddot are: above 1000 rad/s^3 at sdot = 60.
    let error = retime_jerk_limited(&path, &limits, &PAPER_JERK, &with_speeds(60.0, 20.0)).unwrap_err();
    println!("{error}");
    assert!(error.infeasible && error.joint == Some(2) && error.s == Some(0.0), "{error:?}");
    assert!(error.message.contains("start speed 60") && error.message.contains("jerk limit of joint 3") && !error.message.contains('\n'), "{error}");
    // The same at the goal end with a slow jerk limit: joint 2 ends at rest with zero acceleration.
    let error = retime_jerk_limited(&path, &limits, &[1000.0, 1.0, 1000.0], &with_speeds(20.0, 20.0)).unwrap_err();
    assert!(error.message.contains("end speed 20") && error.joint == Some(1) && error.s == Some(path.length()), "{error}");
}
