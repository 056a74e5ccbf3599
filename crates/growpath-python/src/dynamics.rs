//! Inverse dynamics (Park 1997, eq. (1)) and forward kinematics for Python.

use growpath::robot::dynamics::{rnea as rnea_core, rnea_derivatives as rnea_derivatives_core, DynamicsData};
use growpath::robot::kinematics::{forward_kinematics as forward_kinematics_core, KinematicsData};
use nalgebra::DMatrix;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::robot::PyRobot;

type Matrix<'py> = Bound<'py, PyArray2<f64>>;

fn check_length(robot: &PyRobot, name: &str, x: &[f64]) -> PyResult<()> {
    let n = robot.model.dof();
    if x.len() != n {
        return Err(PyValueError::new_err(format!("{name} must have {n} entries (the robot's dof), got {}", x.len())));
    }
    Ok(())
}

fn check_state(robot: &PyRobot, q: &[f64], qd: &[f64], qdd: &[f64]) -> PyResult<()> {
    check_length(robot, "q", q)?;
    check_length(robot, "qd", qd)?;
    check_length(robot, "qdd", qdd)
}

fn to_numpy<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Matrix<'py> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(r, c)| m[(r, c)]).into_pyarray(py)
}

/// Joint torques `tau = M(q) qdd + V(q, qd) + G(q)` by recursive Newton-Euler, shape (n,).
#[pyfunction]
fn rnea<'py>(py: Python<'py>, robot: &PyRobot, q: Vec<f64>, qd: Vec<f64>, qdd: Vec<f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    check_state(robot, &q, &qd, &qdd)?;
    let mut data = DynamicsData::new(&robot.model);
    let tau = rnea_core(&robot.model, &mut data, &q, &qd, &qdd);
    Ok(PyArray1::from_slice(py, tau.as_slice()))
}

/// `(tau, dtau_dq, dtau_dqd, M)`: torques and their exact derivatives (`M = dtau/dqdd`).
#[pyfunction]
fn rnea_derivatives<'py>(py: Python<'py>, robot: &PyRobot, q: Vec<f64>, qd: Vec<f64>, qdd: Vec<f64>) -> PyResult<(Bound<'py, PyArray1<f64>>, Matrix<'py>, Matrix<'py>, Matrix<'py>)> {
    check_state(robot, &q, &qd, &qdd)?;
    let mut data = DynamicsData::new(&robot.model);
    rnea_derivatives_core(&robot.model, &mut data, &q, &qd, &qdd);
    Ok((PyArray1::from_slice(py, data.tau.as_slice()), to_numpy(py, &data.dtau_dq), to_numpy(py, &data.dtau_dqd), to_numpy(py, &data.dtau_dqdd)))
}

/// World poses of the links as 4x4 homogeneous matrices.
#[pyfunction]
fn forward_kinematics<'py>(py: Python<'py>, robot: &PyRobot, q: Vec<f64>) -> PyResult<Vec<Matrix<'py>>> {
    check_length(robot, "q", &q)?;
    let mut data = KinematicsData::new(&robot.model);
    forward_kinematics_core(&robot.model, &mut data, &q);
    Ok(data.link_frames.iter().map(|frame| to_numpy(py, &DMatrix::from_column_slice(4, 4, frame.to_homogeneous().as_slice()))).collect())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(rnea, m)?)?;
    m.add_function(wrap_pyfunction!(rnea_derivatives, m)?)?;
    m.add_function(wrap_pyfunction!(forward_kinematics, m)?)?;
    Ok(())
}
