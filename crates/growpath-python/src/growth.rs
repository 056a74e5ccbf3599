//! Growth function bindings. Each takes two bodies with their poses, either as
//! `(body_a, pose_a, body_b, pose_b)` with body specs (`(vertices, seed)` tuples or dicts for
//! polytopes, spheres, capsules and cylinders: see `convert`) or, as before, as
//! `(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b)`. Bodies are in their local frame
//! and placed by a 4x4 homogeneous pose (rotation block and translation column); each call
//! builds the bodies (errors become `ValueError`, wrong types `TypeError`).

use growpath::geometry::convex::ConvexBody;
use growpath::geometry::growth::{self, PoseGradient};
use nalgebra::Isometry3;
use numpy::ndarray::{Array3, ArrayView2};
use numpy::{IntoPyArray, PyArray3, PyReadonlyArray3, PyReadonlyArray4};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::convert::{body_dict, body_spec, convex_body, pose, pose_obj};

fn twist(g: &PoseGradient) -> [f64; 6] {
    [g.angular.x, g.angular.y, g.angular.z, g.linear.x, g.linear.y, g.linear.z]
}

type Args = (ConvexBody, Isometry3<f64>, ConvexBody, Isometry3<f64>);

/// The legacy six-argument form (polytopes by vertices and seed).
pub(crate) fn args(vertices_a: Vec<[f64; 3]>, seed_a: [f64; 3], pose_a: [[f64; 4]; 4], vertices_b: Vec<[f64; 3]>, seed_b: [f64; 3], pose_b: [[f64; 4]; 4]) -> PyResult<Args> {
    Ok((convex_body(vertices_a, seed_a, "body a")?, pose(pose_a, "pose a")?, convex_body(vertices_b, seed_b, "body b")?, pose(pose_b, "pose b")?))
}

/// Either form: 4 arguments (body specs and poses) or 6 (vertices, seeds and poses).
pub(crate) fn pair_args(name: &str, a: &Bound<'_, PyTuple>) -> PyResult<Args> {
    match a.len() {
        4 => Ok((body_spec(&a.get_item(0)?, "body a")?, pose_obj(&a.get_item(1)?, "pose a")?, body_spec(&a.get_item(2)?, "body b")?, pose_obj(&a.get_item(3)?, "pose b")?)),
        6 => {
            let legacy = PyTuple::new(a.py(), [a.get_item(0)?, a.get_item(1)?])?;
            let legacy_b = PyTuple::new(a.py(), [a.get_item(3)?, a.get_item(4)?])?;
            Ok((body_spec(legacy.as_any(), "body a")?, pose_obj(&a.get_item(2)?, "pose a")?, body_spec(legacy_b.as_any(), "body b")?, pose_obj(&a.get_item(5)?, "pose b")?))
        }
        n => Err(PyTypeError::new_err(format!("{name}() takes (body_a, pose_a, body_b, pose_b) or (vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b), got {n} arguments"))),
    }
}

/// growth_function(body_a, pose_a, body_b, pose_b) -> sigma
/// growth_function(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b) -> sigma
///
/// sigma* = min { sigma : A(sigma) ∩ B(sigma) ≠ ∅ }, each body grown about its own seed point.
/// body_*: a body spec in its local frame: (vertices, seed) or a dict
/// {"type": "polytope", "vertices", "seed"}, {"type": "sphere", "centre", "radius", "seed"},
/// {"type": "capsule", "a", "b", "radius", "seed"},
/// {"type": "cylinder", "centre", "axis", "half_length", "radius", "seed"} ("seed" optional in
/// dicts). Polytope
/// vertices must all be vertices of their convex hull; seeds strictly inside. pose_*: (4, 4)
/// homogeneous matrix mapping local to world coordinates. Raises ValueError on bad input.
#[pyfunction]
#[pyo3(signature = (*args))]
fn growth_function(args: &Bound<'_, PyTuple>) -> PyResult<f64> {
    let (a, pa, b, pb) = pair_args("growth_function", args)?;
    Ok(growth::growth_function(&a, &pa, &b, &pb))
}

fn pose_view(m: ArrayView2<'_, f64>, what: &str) -> PyResult<Isometry3<f64>> {
    pose(std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])), what)
}

/// growth_functions(bodies_a, poses_a, bodies_b, poses_b) -> sigma (m, A, B)
///
/// growth_function of every pair: body `bodies_a[i]` at `poses_a[s, i]` ((m, A, 4, 4): m
/// placements of A bodies) with body `bodies_b[j]` at `poses_b[j]` ((B, 4, 4)), each body built
/// once (specs as for growth_function). Raises ValueError on bad bodies or shapes.
#[pyfunction]
fn growth_functions<'py>(py: Python<'py>, bodies_a: Vec<Bound<'py, PyAny>>, poses_a: PyReadonlyArray4<'py, f64>, bodies_b: Vec<Bound<'py, PyAny>>, poses_b: PyReadonlyArray3<'py, f64>) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let (pa, pb) = (poses_a.as_array(), poses_b.as_array());
    let (m, na) = (pa.shape()[0], bodies_a.len());
    if pa.shape()[1..] != [na, 4, 4] || pb.shape() != [bodies_b.len(), 4, 4] {
        return Err(PyValueError::new_err(format!("growth_functions(): poses_a must be (m, {na}, 4, 4) and poses_b ({}, 4, 4), got {:?} and {:?}", bodies_b.len(), pa.shape(), pb.shape())));
    }
    let a: Vec<ConvexBody> = bodies_a.iter().enumerate().map(|(i, b)| body_spec(b, &format!("bodies_a[{i}]"))).collect::<PyResult<_>>()?;
    let b: Vec<ConvexBody> = bodies_b.iter().enumerate().map(|(j, b)| body_spec(b, &format!("bodies_b[{j}]"))).collect::<PyResult<_>>()?;
    let placed_b: Vec<Isometry3<f64>> = (0..b.len()).map(|j| pose_view(pb.slice(numpy::ndarray::s![j, .., ..]), &format!("poses_b[{j}]"))).collect::<PyResult<_>>()?;
    let mut sigma = Array3::zeros((m, na, b.len()));
    for s in 0..m {
        for (i, body) in a.iter().enumerate() {
            let placed = pose_view(pa.slice(numpy::ndarray::s![s, i, .., ..]), &format!("poses_a[{s}, {i}]"))?;
            for (j, other) in b.iter().enumerate() {
                sigma[(s, i, j)] = growth::growth_function(body, &placed, other, &placed_b[j]);
            }
        }
    }
    Ok(sigma.into_pyarray(py))
}

/// growth_function_with_gradient(body_a, pose_a, body_b, pose_b) -> (sigma, grad_a, grad_b)
/// growth_function_with_gradient(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b) -> ...
///
/// Arguments as for growth_function. grad_a and grad_b are 6-tuples (angular x, y, z, linear
/// x, y, z): the derivative of sigma* along a world-frame twist (w, v) of that body (a world point
/// x of the body moving at v + w × x) is grad·(w, v).
#[pyfunction]
#[pyo3(signature = (*args))]
fn growth_function_with_gradient(args: &Bound<'_, PyTuple>) -> PyResult<(f64, [f64; 6], [f64; 6])> {
    let (a, pa, b, pb) = pair_args("growth_function_with_gradient", args)?;
    let g = growth::growth_function_with_gradient(&a, &pa, &b, &pb);
    Ok((g.sigma, twist(&g.grad_a), twist(&g.grad_b)))
}

/// penetration_growth_distance(body_a, pose_a, body_b, pose_b) -> D^P
/// penetration_growth_distance(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b) -> D^P
///
/// D^P = (d_A + d_B) max(0, 1 - sigma*), d = half the body's diameter (polytope: half the largest
/// vertex-to-vertex distance; sphere: its radius; capsule: half-length plus radius; cylinder:
/// sqrt(half_length^2 + radius^2)).
/// Arguments as for growth_function.
#[pyfunction]
#[pyo3(signature = (*args))]
fn penetration_growth_distance(args: &Bound<'_, PyTuple>) -> PyResult<f64> {
    let (a, pa, b, pb) = pair_args("penetration_growth_distance", args)?;
    Ok(growth::penetration_growth_distance(&a, &pa, &b, &pb))
}

/// distance(body_a, pose_a, body_b, pose_b) -> (lower, upper)
///
/// Certified bounds on the Euclidean distance between the two placed bodies (GJK; lower <= 0
/// when they may touch or overlap). Arguments as for growth_function.
#[pyfunction]
#[pyo3(signature = (*args))]
fn distance(args: &Bound<'_, PyTuple>) -> PyResult<(f64, f64)> {
    let (a, pa, b, pb) = pair_args("distance", args)?;
    let d = growpath::geometry::distance::distance(&a, &pa, &b, &pb);
    Ok((d.lower, d.upper))
}

/// convex_body_info(body) -> dict, convex_body_info(vertices, seed) -> dict
///
/// The body's spec as a dict (its "type", parameters and "seed", local frame: see
/// growth_function), plus "half_diameter" (d of D^P) and, for polytopes, "face_normals" (list of
/// (3,)), "face_offsets" and "edge_directions" (empty lists for curved bodies). Raises
/// ValueError if the spec does not make a valid body.
#[pyfunction]
#[pyo3(signature = (*args))]
fn convex_body_info(py: Python<'_>, args: &Bound<'_, PyTuple>) -> PyResult<Py<PyAny>> {
    let b = match args.len() {
        1 => body_spec(&args.get_item(0)?, "body")?,
        2 => body_spec(args.as_any(), "body")?,
        n => return Err(PyTypeError::new_err(format!("convex_body_info() takes (body) or (vertices, seed), got {n} arguments"))),
    };
    let d = body_dict(py, &b)?;
    d.set_item("face_normals", b.face_normals().iter().map(|n| [n.x, n.y, n.z]).collect::<Vec<_>>())?;
    d.set_item("face_offsets", b.face_offsets().to_vec())?;
    d.set_item("edge_directions", b.edge_directions().iter().map(|n| [n.x, n.y, n.z]).collect::<Vec<_>>())?;
    d.set_item("half_diameter", b.half_diameter())?;
    Ok(d.into_any().unbind())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(growth_function, m)?)?;
    m.add_function(wrap_pyfunction!(growth_functions, m)?)?;
    m.add_function(wrap_pyfunction!(growth_function_with_gradient, m)?)?;
    m.add_function(wrap_pyfunction!(penetration_growth_distance, m)?)?;
    m.add_function(wrap_pyfunction!(convex_body_info, m)?)?;
    m.add_function(wrap_pyfunction!(distance, m)?)?;
    Ok(())
}
