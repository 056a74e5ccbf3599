//! Inverse dynamics by the recursive Newton-Euler algorithm (outward and inward iteration, Craig),
//! `tau = M(q) qdd + V(q, qd) + G(q)` (Park 1997, eq. (1)), and its exact derivatives.

use nalgebra::{DMatrix, DVector};

use crate::model::RobotModel;

/// Workspace and results of inverse dynamics for one model.
#[derive(Clone, Debug)]
pub struct DynamicsData {
    /// Joint torques (forces for prismatic joints).
    pub tau: DVector<f64>,
    /// `d tau / d q`, `d tau / d qd`, `d tau / d qdd` (= M(q)); filled by `rnea_derivatives`.
    pub dtau_dq: DMatrix<f64>,
    pub dtau_dqd: DMatrix<f64>,
    pub dtau_dqdd: DMatrix<f64>,
}

impl DynamicsData {
    pub fn new(model: &RobotModel) -> Self {
        let n = model.dof();
        DynamicsData { tau: DVector::zeros(n), dtau_dq: DMatrix::zeros(n, n), dtau_dqd: DMatrix::zeros(n, n), dtau_dqdd: DMatrix::zeros(n, n) }
    }
}

/// Joint torques for positions `q`, velocities `qd` and accelerations `qdd`; fills `data.tau`.
pub fn rnea<'a>(model: &RobotModel, data: &'a mut DynamicsData, q: &[f64], qd: &[f64], qdd: &[f64]) -> &'a DVector<f64> {
    let _ = (model, q, qd, qdd);
    todo!();
    #[allow(unreachable_code)]
    &data.tau
}

/// Torques and their exact derivatives with respect to `q`, `qd`, `qdd`; fills all of `data`.
pub fn rnea_derivatives(model: &RobotModel, data: &mut DynamicsData, q: &[f64], qd: &[f64], qdd: &[f64]) {
    let _ = (model, data, q, qd, qdd);
    todo!()
}
