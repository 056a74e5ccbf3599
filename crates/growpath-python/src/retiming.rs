//! Time-optimal retiming along a solved path (TOPP-RA, `growpath::timing::retiming`) for Python.

use growpath::timing::jerk_retiming::{retime_jerk_limited, JerkRetimingOptions};
use growpath::timing::retiming::{retime as retime_core, GeometricPath, RetimedSamples, Retiming, RetimingError, RetimingLimits, RetimingOptions};
use growpath::robot::dynamics::DynamicsData;
use growpath::path::spline::{SplineSpace, MIN_KNOT_INTERVALS};
use nalgebra::DMatrix;
use numpy::{IntoPyArray, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::robot::PyRobot;

/// The geometric path of a full `n x (k + 5)` coefficient matrix over the motion time `time`.
fn geometric_path(robot: &PyRobot, coefficients: Vec<Vec<f64>>, time: f64) -> PyResult<GeometricPath> {
    let n = robot.model.dof();
    if coefficients.len() != n {
        return Err(PyValueError::new_err(format!("coefficients: expected {n} rows (one per joint), got {}", coefficients.len())));
    }
    let cols = coefficients[0].len();
    if cols < MIN_KNOT_INTERVALS + 5 || coefficients.iter().any(|r| r.len() != cols) {
        return Err(PyValueError::new_err(format!("coefficients: every row needs the same k + 5 >= {} entries", MIN_KNOT_INTERVALS + 5)));
    }
    if !(time > 0.0 && time.is_finite()) {
        return Err(PyValueError::new_err(format!("time: must be positive, got {time}")));
    }
    let matrix = DMatrix::from_fn(n, cols, |r, c| coefficients[r][c]);
    Ok(GeometricPath::new(robot.model.clone(), SplineSpace::new(cols - 5, time), matrix))
}

fn matrix<'py>(py: Python<'py>, rows: &[Vec<f64>]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(PyArray2::from_vec2(py, rows)?)
}

/// The grid arrays of a TOPP-RA result (`s, x, sd, sdd, t, controllable_lower,
/// controllable_upper, max_velocity_curve`) into `d`.
fn set_grid(py: Python<'_>, d: &Bound<'_, PyDict>, r: &Retiming) -> PyResult<()> {
    for (key, v) in [
        ("s", &r.s),
        ("x", &r.x),
        ("sd", &r.sd),
        ("sdd", &r.sdd),
        ("t", &r.t),
        ("controllable_lower", &r.controllable_lower),
        ("controllable_upper", &r.controllable_upper),
        ("max_velocity_curve", &r.max_velocity_curve),
    ] {
        d.set_item(key, v.clone().into_pyarray(py))?;
    }
    Ok(())
}

/// The trajectory samples (`sample_t, sample_s, sample_sd, sample_sdd, q, qd, qdd, tau`, and
/// `qddd` if the time law has a jerk) into `d`.
fn set_samples(py: Python<'_>, d: &Bound<'_, PyDict>, trajectory: &RetimedSamples) -> PyResult<()> {
    for (key, v) in [("sample_t", &trajectory.t), ("sample_s", &trajectory.s), ("sample_sd", &trajectory.sd), ("sample_sdd", &trajectory.sdd)] {
        d.set_item(key, v.clone().into_pyarray(py))?;
    }
    for (key, rows) in [("q", &trajectory.q), ("qd", &trajectory.qd), ("qdd", &trajectory.qdd), ("tau", &trajectory.tau)] {
        d.set_item(key, matrix(py, rows)?)?;
    }
    if !trajectory.qddd.is_empty() {
        d.set_item("qddd", matrix(py, &trajectory.qddd)?)?;
    }
    Ok(())
}

/// Retimes the path time-optimally. Returns a dict: `feasible`, `message`, and if feasible
/// `total_time`, grid arrays `s, x, sd, sdd, t, controllable_lower, controllable_upper,
/// max_velocity_curve`, and the trajectory samples `sample_t, sample_s, sample_sd, sample_sdd,
/// q, qd, qdd, tau` (at `sample_times`, or `samples` evenly spaced instants); if infeasible
/// `joint` (0-based or None), `s`, `t` (where, on the original path). Bad input raises ValueError.
///
/// With `jerk` (per-joint limits), the jerk-limited retiming of `growpath::timing::jerk_retiming` on a
/// B-spline of `jerk_intervals` intervals: `x, sd, sdd, t` are then its law on TOPP-RA's grid
/// `s`, the controllable set and maximum-velocity curve TOPP-RA's without jerk limits, and the
/// dict adds `qddd` (samples), `time_without_jerk`, `sd_without_jerk`, `time_scale`, `iterations`,
/// `phase1_iterations` and `limit_ratios` (the largest ratio to each limit, `torque`, `velocity`,
/// `acceleration`, `jerk`, at the verification points of the final law). `start_speed` and
/// `end_speed` are held exactly (with jerk limits too).
#[pyfunction]
#[pyo3(signature = (robot, coefficients, time, torque=None, velocity=None, acceleration=None, grid=1000, start_speed=0.0, end_speed=0.0, safety_factor=1.0, checks_per_interval=9, samples=1001, sample_times=None, jerk=None, jerk_intervals=200))]
#[allow(clippy::too_many_arguments)]
fn retime<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    coefficients: Vec<Vec<f64>>,
    time: f64,
    torque: Option<Vec<f64>>,
    velocity: Option<Vec<f64>>,
    acceleration: Option<Vec<f64>>,
    grid: usize,
    start_speed: f64,
    end_speed: f64,
    safety_factor: f64,
    checks_per_interval: usize,
    samples: usize,
    sample_times: Option<Vec<f64>>,
    jerk: Option<Vec<f64>>,
    jerk_intervals: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let path = geometric_path(robot, coefficients, time)?;
    let limits = RetimingLimits { torque, velocity, acceleration };
    let options = RetimingOptions { grid_intervals: grid, start_speed, end_speed, safety_factor, checks_per_interval };
    let d = PyDict::new(py);
    let infeasible = |e: RetimingError| -> PyResult<Bound<'py, PyDict>> {
        if !e.infeasible {
            return Err(PyValueError::new_err(e.message));
        }
        d.set_item("feasible", false)?;
        d.set_item("message", &e.message)?;
        d.set_item("joint", e.joint)?;
        d.set_item("s", e.s)?;
        d.set_item("t", e.t)?;
        Ok(d.clone())
    };
    let Some(jerk) = jerk else {
        let r = match py.detach(|| retime_core(&path, &limits, &options)) {
            Ok(r) => r,
            Err(e) => return infeasible(e),
        };
        let trajectory = py.detach(|| match &sample_times {
            Some(times) => r.sample(&path, times),
            None => r.sample_uniform(&path, samples),
        });
        d.set_item("feasible", true)?;
        d.set_item("message", &r.message)?;
        d.set_item("total_time", r.total_time)?;
        set_grid(py, &d, &r)?;
        set_samples(py, &d, &trajectory)?;
        return Ok(d);
    };
    let jerk_options = JerkRetimingOptions { reference: options, spline_intervals: jerk_intervals, ..JerkRetimingOptions::default() };
    let r = match py.detach(|| retime_jerk_limited(&path, &limits, &jerk, &jerk_options)) {
        Ok(r) => r,
        Err(e) => return infeasible(e),
    };
    let trajectory = py.detach(|| match &sample_times {
        Some(times) => r.sample(&path, times),
        None => r.sample_uniform(&path, samples),
    });
    d.set_item("feasible", true)?;
    d.set_item("message", &r.message)?;
    d.set_item("total_time", r.total_time)?;
    set_grid(py, &d, &r.without_jerk)?;
    let grid_s = &r.without_jerk.s;
    let law: Vec<[f64; 3]> = grid_s.iter().map(|&s| r.law.evaluate(s)).collect();
    d.set_item("x", law.iter().map(|v| v[0].max(0.0)).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("sd", law.iter().map(|v| v[0].max(0.0).sqrt()).collect::<Vec<_>>().into_pyarray(py))?;
    // As for TOPP-RA, sddot constant on [s_i, s_i+1] (here the secant of x; the last repeats).
    let mut sdd: Vec<f64> = (0..grid_s.len() - 1).map(|i| (law[i + 1][0] - law[i][0]) / (2.0 * (grid_s[i + 1] - grid_s[i]))).collect();
    sdd.push(*sdd.last().unwrap());
    d.set_item("sdd", sdd.into_pyarray(py))?;
    d.set_item("t", grid_s.iter().map(|&s| r.law.time_at(s)).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("time_without_jerk", r.without_jerk.total_time)?;
    d.set_item("sd_without_jerk", r.without_jerk.sd.clone().into_pyarray(py))?;
    d.set_item("time_scale", r.time_scale)?;
    d.set_item("iterations", r.iterations)?;
    d.set_item("phase1_iterations", r.phase1_iterations)?;
    let ratios = PyDict::new(py);
    for (key, value) in [("torque", r.dense_ratios.torque), ("velocity", r.dense_ratios.velocity), ("acceleration", r.dense_ratios.acceleration), ("jerk", r.dense_ratios.jerk)] {
        ratios.set_item(key, value)?;
    }
    d.set_item("limit_ratios", ratios)?;
    set_samples(py, &d, &trajectory)?;
    Ok(d)
}

/// The path and its torque coefficients at path parameters `s` (`[0, k]`): dict of (m, n) arrays
/// `q, q_s, q_ss, q_sss, a, b, c` with `tau = a sddot + b sdot^2 + c`.
#[pyfunction]
fn path_dynamics<'py>(py: Python<'py>, robot: &PyRobot, coefficients: Vec<Vec<f64>>, time: f64, s: Vec<f64>) -> PyResult<Bound<'py, PyDict>> {
    let path = geometric_path(robot, coefficients, time)?;
    let mut data = DynamicsData::new(&path.model);
    let points: Vec<_> = s.iter().map(|&s| path.point(&mut data, s)).collect();
    let d = PyDict::new(py);
    let column = |f: &dyn Fn(&growpath::timing::retiming::PathPoint) -> Vec<f64>| points.iter().map(f).collect::<Vec<_>>();
    d.set_item("q", matrix(py, &column(&|p| p.q.clone()))?)?;
    d.set_item("q_s", matrix(py, &column(&|p| p.q_s.clone()))?)?;
    d.set_item("q_ss", matrix(py, &column(&|p| p.q_ss.clone()))?)?;
    d.set_item("q_sss", matrix(py, &column(&|p| p.q_sss.clone()))?)?;
    d.set_item("a", matrix(py, &column(&|p| p.a.clone()))?)?;
    d.set_item("b", matrix(py, &column(&|p| p.b.clone()))?)?;
    d.set_item("c", matrix(py, &column(&|p| p.c.clone()))?)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(retime, m)?)?;
    m.add_function(wrap_pyfunction!(path_dynamics, m)?)?;
    Ok(())
}
