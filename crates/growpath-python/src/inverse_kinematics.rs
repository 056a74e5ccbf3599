//! Inverse kinematics for Python (growpath::robot::inverse_kinematics).

use growpath::robot::inverse_kinematics::{solve_pose, IkOptions, PoseTarget};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::pose;
use crate::robot::PyRobot;

/// Damped least squares IK of the frame at `offset` (4x4, in link `link`'s frame) to `target`
/// (4x4, base frame), from `q_start` and `restarts` deterministic restarts: one dict per start,
/// `{"q", "position_error", "orientation_error", "iterations", "converged", "start"}`.
#[pyfunction]
#[pyo3(signature = (robot, link, offset, target, q_start, position_tolerance=1e-6, orientation_tolerance=1e-6, restarts=8, max_iterations=500))]
#[allow(clippy::too_many_arguments)]
fn inverse_kinematics<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    link: usize,
    offset: [[f64; 4]; 4],
    target: [[f64; 4]; 4],
    q_start: Vec<f64>,
    position_tolerance: f64,
    orientation_tolerance: f64,
    restarts: usize,
    max_iterations: usize,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let n = robot.model.dof();
    if q_start.len() != n {
        return Err(PyValueError::new_err(format!("q_start must have {n} entries (the robot's dof), got {}", q_start.len())));
    }
    if link >= n {
        return Err(PyValueError::new_err(format!("link must be a moving link index 0..{}, got {link}", n - 1)));
    }
    if !(position_tolerance > 0.0 && orientation_tolerance > 0.0) {
        return Err(PyValueError::new_err("tolerances must be positive"));
    }
    let target = PoseTarget { link, offset: pose(offset, "offset")?, pose: pose(target, "target")? };
    let options = IkOptions { position_tolerance, orientation_tolerance, restarts, max_iterations, ..IkOptions::default() };
    let solutions = py.detach(|| solve_pose(&robot.model, &target, &q_start, &options));
    solutions
        .iter()
        .map(|s| {
            let d = PyDict::new(py);
            d.set_item("q", s.q.clone())?;
            d.set_item("position_error", s.position_error)?;
            d.set_item("orientation_error", s.orientation_error)?;
            d.set_item("iterations", s.iterations)?;
            d.set_item("converged", s.converged)?;
            d.set_item("start", s.start)?;
            Ok(d)
        })
        .collect()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(inverse_kinematics, m)?)
}
