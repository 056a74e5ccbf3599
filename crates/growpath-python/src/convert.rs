//! Conversions of Python arguments into the crate's types, with errors that say what was wrong.
//!
//! # Body specs
//! Every binding that takes a convex body takes a *body spec* ([`body_spec`]), in the body's
//! local frame:
//! - `(vertices, seed)`: a polytope (the original form, still accepted);
//! - `{"type": "polytope", "vertices": [[x, y, z], ...], "seed": [x, y, z]}`;
//! - `{"type": "sphere", "centre": [x, y, z], "radius": r, "seed": [x, y, z]}`;
//! - `{"type": "capsule", "a": [x, y, z], "b": [x, y, z], "radius": r, "seed": [x, y, z]}`
//!   (the points within `r` of the segment `[a, b]`);
//! - `{"type": "cylinder", "centre": [x, y, z], "axis": [x, y, z], "half_length": h, "radius": r,
//!   "seed": [x, y, z]}` (the solid cylinder `centre + s axis + y`, `|s| <= h`, `y ⊥ axis`,
//!   `|y| <= r`; `axis` any non-zero vector, normalised).
//!
//! `"seed"` may be left out of a dict: it then defaults to the vertex mean (polytope), the
//! centre (sphere, cylinder) or the segment's midpoint (capsule), all strictly inside. Unknown keys are
//! refused (a misspelt key must not silently give a default). [`body_dict`] is the inverse: the
//! dict spec of a body, which [`body_spec`] accepts again.

use growpath::geometry::convex::{ConvexBody, Shape};
use nalgebra::{Isometry3, Matrix3, Matrix4, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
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

/// A 4x4 pose from any Python object (nested sequences, numpy arrays).
pub fn pose_obj(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Isometry3<f64>> {
    let m: [[f64; 4]; 4] = obj.extract().map_err(|_| PyTypeError::new_err(format!("{what}: expected a 4x4 matrix")))?;
    pose(m, what)
}

/// A convex body from its vertices and seed point (local frame); `what` names it in errors.
pub fn convex_body(vertices: Vec<[f64; 3]>, seed: [f64; 3], what: &str) -> PyResult<ConvexBody> {
    ConvexBody::from_vertices(vertices.into_iter().map(Point3::from).collect(), Point3::from(seed)).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

fn field<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str, expected: &str, what: &str) -> PyResult<T> {
    let Some(v) = d.get_item(key)? else {
        return Err(PyValueError::new_err(format!("{what}: missing key {key:?}")));
    };
    v.extract::<T>().map_err(|_| PyTypeError::new_err(format!("{what}: {key:?} must be {expected}")))
}

fn optional_seed(d: &Bound<'_, PyDict>, default: Point3<f64>, what: &str) -> PyResult<Point3<f64>> {
    match d.get_item("seed")? {
        None => Ok(default),
        Some(_) => Ok(Point3::from(field::<[f64; 3]>(d, "seed", "a point [x, y, z]", what)?)),
    }
}

/// A convex body from a body spec (see the module documentation); `what` names it in errors.
pub fn body_spec(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<ConvexBody> {
    if let Ok(d) = obj.cast::<PyDict>() {
        let kind: String = field(d, "type", "a string", what)?;
        let allowed: &[&str] = match kind.as_str() {
            "polytope" => &["type", "vertices", "seed"],
            "sphere" => &["type", "centre", "radius", "seed"],
            "capsule" => &["type", "a", "b", "radius", "seed"],
            "cylinder" => &["type", "centre", "axis", "half_length", "radius", "seed"],
            other => return Err(PyValueError::new_err(format!("{what}: unknown body type {other:?} (expected \"polytope\", \"sphere\", \"capsule\" or \"cylinder\")"))),
        };
        for key in d.keys() {
            let key: String = key.extract().map_err(|_| PyTypeError::new_err(format!("{what}: keys must be strings")))?;
            if !allowed.contains(&key.as_str()) {
                return Err(PyValueError::new_err(format!("{what}: unknown key {key:?} for a {kind} (allowed: {})", allowed.join(", "))));
            }
        }
        let err = |e: growpath::geometry::convex::ConvexError| PyValueError::new_err(format!("{what}: {e}"));
        return match kind.as_str() {
            "polytope" => {
                let vertices: Vec<[f64; 3]> = field(d, "vertices", "a list of points [x, y, z]", what)?;
                let n = vertices.len().max(1) as f64;
                let mean = vertices.iter().fold([0.0; 3], |acc, v| [acc[0] + v[0] / n, acc[1] + v[1] / n, acc[2] + v[2] / n]);
                let seed = optional_seed(d, Point3::from(mean), what)?;
                ConvexBody::from_vertices(vertices.into_iter().map(Point3::from).collect(), seed).map_err(err)
            }
            "sphere" => {
                let centre = Point3::from(field::<[f64; 3]>(d, "centre", "a point [x, y, z]", what)?);
                let radius: f64 = field(d, "radius", "a number", what)?;
                ConvexBody::sphere(centre, radius, optional_seed(d, centre, what)?).map_err(err)
            }
            "cylinder" => {
                let centre = Point3::from(field::<[f64; 3]>(d, "centre", "a point [x, y, z]", what)?);
                let axis = Vector3::from(field::<[f64; 3]>(d, "axis", "a vector [x, y, z]", what)?);
                let half_length: f64 = field(d, "half_length", "a number", what)?;
                let radius: f64 = field(d, "radius", "a number", what)?;
                ConvexBody::cylinder(centre, axis, half_length, radius, optional_seed(d, centre, what)?).map_err(err)
            }
            _ => {
                let a = Point3::from(field::<[f64; 3]>(d, "a", "a point [x, y, z]", what)?);
                let b = Point3::from(field::<[f64; 3]>(d, "b", "a point [x, y, z]", what)?);
                let radius: f64 = field(d, "radius", "a number", what)?;
                let mid = Point3::from((a.coords + b.coords) * 0.5);
                ConvexBody::capsule(a, b, radius, optional_seed(d, mid, what)?).map_err(err)
            }
        };
    }
    if obj.is_instance_of::<PyTuple>() || obj.is_instance_of::<PyList>() {
        if let Ok((vertices, seed)) = obj.extract::<(Vec<[f64; 3]>, [f64; 3])>() {
            return convex_body(vertices, seed, what);
        }
    }
    Err(PyTypeError::new_err(format!(
        "{what}: expected a body spec: (vertices, seed) or a dict with \"type\" \"polytope\", \"sphere\", \"capsule\" or \"cylinder\""
    )))
}

/// The dict spec of a body (local frame): what [`body_spec`] accepts, with the body's seed.
/// Custom support-mapped bodies (not constructible from Python) give `{"type": "custom"}`.
pub fn body_dict<'py>(py: Python<'py>, b: &ConvexBody) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let p = |x: &Point3<f64>| [x.x, x.y, x.z];
    match b.shape() {
        Shape::Polytope => {
            d.set_item("type", "polytope")?;
            d.set_item("vertices", b.vertices().iter().map(p).collect::<Vec<_>>())?;
        }
        Shape::Sphere { centre, radius } => {
            d.set_item("type", "sphere")?;
            d.set_item("centre", p(centre))?;
            d.set_item("radius", *radius)?;
        }
        Shape::Capsule { a, b: e, radius } => {
            d.set_item("type", "capsule")?;
            d.set_item("a", p(a))?;
            d.set_item("b", p(e))?;
            d.set_item("radius", *radius)?;
        }
        Shape::Cylinder { centre, axis, half_length, radius } => {
            d.set_item("type", "cylinder")?;
            d.set_item("centre", p(centre))?;
            d.set_item("axis", [axis.x, axis.y, axis.z])?;
            d.set_item("half_length", *half_length)?;
            d.set_item("radius", *radius)?;
        }
        Shape::Custom { .. } => d.set_item("type", "custom")?,
    }
    d.set_item("seed", p(b.seed()))?;
    Ok(d)
}
