//! Growth function bindings. Bodies are given as (vertices, seed) in their local frame and
//! placed by a 4x4 homogeneous pose (rotation block and translation column); each call builds
//! the bodies with `ConvexBody::from_vertices` (errors become `ValueError`).

use growpath::convex::ConvexBody;
use growpath::growth::{self, PoseGradient};
use nalgebra::Isometry3;
use pyo3::prelude::*;

use crate::convert::{convex_body, pose};

fn twist(g: &PoseGradient) -> [f64; 6] {
    [g.angular.x, g.angular.y, g.angular.z, g.linear.x, g.linear.y, g.linear.z]
}

type Args = (ConvexBody, Isometry3<f64>, ConvexBody, Isometry3<f64>);

pub(crate) fn args(vertices_a: Vec<[f64; 3]>, seed_a: [f64; 3], pose_a: [[f64; 4]; 4], vertices_b: Vec<[f64; 3]>, seed_b: [f64; 3], pose_b: [[f64; 4]; 4]) -> PyResult<Args> {
    Ok((convex_body(vertices_a, seed_a, "body a")?, pose(pose_a, "pose a")?, convex_body(vertices_b, seed_b, "body b")?, pose(pose_b, "pose b")?))
}

/// growth_function(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b) -> sigma
///
/// sigma* = min { sigma : A(sigma) ∩ B(sigma) ≠ ∅ }, each body grown about its own seed point.
/// vertices_*: (n, 3) array-like of the polytope's vertices in its local frame (every one must be
/// a vertex of their convex hull); seed_*: (3,) point strictly inside, local frame; pose_*: (4, 4)
/// homogeneous matrix mapping local to world coordinates. Raises ValueError on bad input.
#[pyfunction]
fn growth_function(vertices_a: Vec<[f64; 3]>, seed_a: [f64; 3], pose_a: [[f64; 4]; 4], vertices_b: Vec<[f64; 3]>, seed_b: [f64; 3], pose_b: [[f64; 4]; 4]) -> PyResult<f64> {
    let (a, pa, b, pb) = args(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b)?;
    Ok(growth::growth_function(&a, &pa, &b, &pb))
}

/// growth_function_with_gradient(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b)
///     -> (sigma, grad_a, grad_b)
///
/// Arguments as for growth_function. grad_a and grad_b are 6-tuples (angular x, y, z, linear
/// x, y, z): the derivative of sigma* along a world-frame twist (w, v) of that body (a world point
/// x of the body moving at v + w × x) is grad·(w, v).
#[pyfunction]
fn growth_function_with_gradient(
    vertices_a: Vec<[f64; 3]>,
    seed_a: [f64; 3],
    pose_a: [[f64; 4]; 4],
    vertices_b: Vec<[f64; 3]>,
    seed_b: [f64; 3],
    pose_b: [[f64; 4]; 4],
) -> PyResult<(f64, [f64; 6], [f64; 6])> {
    let (a, pa, b, pb) = args(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b)?;
    let g = growth::growth_function_with_gradient(&a, &pa, &b, &pb);
    Ok((g.sigma, twist(&g.grad_a), twist(&g.grad_b)))
}

/// penetration_growth_distance(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b) -> D^P
///
/// D^P = (d_A + d_B) max(0, 1 - sigma*), d = half the largest vertex-to-vertex distance.
/// Arguments as for growth_function.
#[pyfunction]
fn penetration_growth_distance(vertices_a: Vec<[f64; 3]>, seed_a: [f64; 3], pose_a: [[f64; 4]; 4], vertices_b: Vec<[f64; 3]>, seed_b: [f64; 3], pose_b: [[f64; 4]; 4]) -> PyResult<f64> {
    let (a, pa, b, pb) = args(vertices_a, seed_a, pose_a, vertices_b, seed_b, pose_b)?;
    Ok(growth::penetration_growth_distance(&a, &pa, &b, &pb))
}

/// convex_body_info(vertices, seed) -> dict with "face_normals" (list of (3,)), "face_offsets",
/// "edge_directions" and "half_diameter" of the polytope (local frame). Raises ValueError if the
/// vertices or the seed do not make a valid body.
#[pyfunction]
fn convex_body_info(py: Python<'_>, vertices: Vec<[f64; 3]>, seed: [f64; 3]) -> PyResult<Py<PyAny>> {
    let b = convex_body(vertices, seed, "body")?;
    let d = pyo3::types::PyDict::new(py);
    d.set_item("face_normals", b.face_normals().iter().map(|n| [n.x, n.y, n.z]).collect::<Vec<_>>())?;
    d.set_item("face_offsets", b.face_offsets().to_vec())?;
    d.set_item("edge_directions", b.edge_directions().iter().map(|n| [n.x, n.y, n.z]).collect::<Vec<_>>())?;
    d.set_item("half_diameter", b.half_diameter())?;
    Ok(d.into_any().unbind())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(growth_function, m)?)?;
    m.add_function(wrap_pyfunction!(growth_function_with_gradient, m)?)?;
    m.add_function(wrap_pyfunction!(penetration_growth_distance, m)?)?;
    m.add_function(wrap_pyfunction!(convex_body_info, m)?)?;
    Ok(())
}
