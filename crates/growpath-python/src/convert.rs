//! Conversions of Python arguments into the crate's types, with errors that say what was wrong.

use growpath::convex::ConvexBody;
use nalgebra::{Isometry3, Matrix3, Matrix4, Point3, Rotation3, Translation3, UnitQuaternion};
use pyo3::exceptions::PyValueError;
use pyo3::PyResult;

/// A rigid transform from a 4x4 homogeneous matrix; `what` names the argument in errors.
pub fn pose(m: [[f64; 4]; 4], what: &str) -> PyResult<Isometry3<f64>> {
    let h = Matrix4::from_fn(|r, c| m[r][c]);
    let r: Matrix3<f64> = h.fixed_view::<3, 3>(0, 0).into_owned();
    if !h.iter().all(|x| x.is_finite()) || ((r.transpose() * r) - Matrix3::identity()).abs().max() > 1e-9 || (r.determinant() - 1.0).abs() > 1e-9 {
        return Err(PyValueError::new_err(format!("{what}: the rotation block is not a rotation matrix")));
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(Translation3::new(h[(0, 3)], h[(1, 3)], h[(2, 3)]), rotation))
}

/// A convex body from its vertices and seed point (local frame); `what` names it in errors.
pub fn convex_body(vertices: Vec<[f64; 3]>, seed: [f64; 3], what: &str) -> PyResult<ConvexBody> {
    ConvexBody::from_vertices(vertices.into_iter().map(Point3::from).collect(), Point3::from(seed)).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}
