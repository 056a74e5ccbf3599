//! `Robot`: a robot model handed between Python and the crate.

use growpath::convex::ConvexBody;
use growpath::model::{park3r, Inertia, Joint, JointType, Link, RobotModel};
use nalgebra::{Matrix3, Point3, Unit, Vector3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::{convex_body, pose};

/// A serial robot model (joints, links with mass properties and convex collision bodies).
#[pyclass(name = "Robot", module = "growpath._core", frozen)]
#[derive(Clone)]
pub struct PyRobot {
    pub model: RobotModel,
}

/// Vertices and seed point of one convex collision body, in its link's frame.
type BodySpec = (Vec<[f64; 3]>, [f64; 3]);

#[pymethods]
impl PyRobot {
    /// The 3-revolute arm of Park (1997), section 5 (PAPER.md).
    #[staticmethod]
    fn park3r() -> Self {
        PyRobot { model: park3r() }
    }

    /// A serial chain from per-joint arrays: joint type ("revolute" or "prismatic"), 4x4 placement
    /// of the joint frame in the parent link frame, axis in the joint frame, position limits, link
    /// mass, centre of mass and rotational inertia about it (link frame), and the link's convex
    /// bodies as (vertices, seed point) in the link frame.
    #[staticmethod]
    #[pyo3(signature = (name, joint_names, joint_types, placements, axes, lower, upper, masses, coms, inertias, bodies, gravity))]
    #[allow(clippy::too_many_arguments)]
    fn serial_chain(
        name: String,
        joint_names: Vec<String>,
        joint_types: Vec<String>,
        placements: Vec<[[f64; 4]; 4]>,
        axes: Vec<[f64; 3]>,
        lower: Vec<f64>,
        upper: Vec<f64>,
        masses: Vec<f64>,
        coms: Vec<[f64; 3]>,
        inertias: Vec<[[f64; 3]; 3]>,
        bodies: Vec<Vec<BodySpec>>,
        gravity: [f64; 3],
    ) -> PyResult<Self> {
        let n = joint_types.len();
        let lengths = [joint_names.len(), placements.len(), axes.len(), lower.len(), upper.len(), masses.len(), coms.len(), inertias.len(), bodies.len()];
        if lengths.iter().any(|&l| l != n) {
            return Err(PyValueError::new_err(format!("serial_chain: every per-joint array must have {n} entries, got {lengths:?}")));
        }
        let mut joints = Vec::with_capacity(n);
        let mut links = Vec::with_capacity(n);
        for i in 0..n {
            let joint_type = match joint_types[i].as_str() {
                "revolute" => JointType::Revolute,
                "prismatic" => JointType::Prismatic,
                other => return Err(PyValueError::new_err(format!("joint {i}: unknown joint type {other:?}"))),
            };
            let axis = Vector3::from(axes[i]);
            if !(axis.norm() > 1e-12) {
                return Err(PyValueError::new_err(format!("joint {i}: the axis must be a non-zero vector")));
            }
            joints.push(Joint { name: joint_names[i].clone(), joint_type, placement: pose(placements[i], &format!("joint {i} placement"))?, axis: Unit::new_normalize(axis), lower: lower[i], upper: upper[i] });
            let mut link_bodies = Vec::new();
            for (b, (vertices, seed)) in bodies[i].iter().enumerate() {
                link_bodies.push(convex_body(vertices.clone(), *seed, &format!("link {i}, body {b}"))?);
            }
            let inertia = Inertia { mass: masses[i], com: Vector3::from(coms[i]), rotational: Matrix3::from_fn(|r, c| inertias[i][r][c]) };
            links.push(Link { name: format!("link{}", i + 1), inertia, bodies: link_bodies });
        }
        Ok(PyRobot { model: RobotModel { name, joints, links, gravity: Vector3::from(gravity) } })
    }

    #[getter]
    fn name(&self) -> String {
        self.model.name.clone()
    }

    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }

    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// The convex bodies of each link: a list per link of (vertices, seed point), link frame.
    fn link_bodies(&self) -> Vec<Vec<BodySpec>> {
        self.model
            .links
            .iter()
            .map(|l| l.bodies.iter().map(|b| (b.vertices().iter().map(|p| [p.x, p.y, p.z]).collect(), [b.seed().x, b.seed().y, b.seed().z])).collect())
            .collect()
    }

    fn __repr__(&self) -> String {
        format!("Robot({:?}, dof={})", self.model.name, self.model.dof())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRobot>()?;
    m.add_function(wrap_pyfunction!(validate_convex_body, m)?)
}

/// Checks that `vertices` are the vertex set of a convex polytope with `seed` strictly inside;
/// raises ValueError with the reason otherwise.
#[pyfunction]
pub fn validate_convex_body(vertices: Vec<[f64; 3]>, seed: [f64; 3]) -> PyResult<()> {
    ConvexBody::from_vertices(vertices.into_iter().map(Point3::from).collect(), Point3::from(seed)).map(|_| ()).map_err(|e| PyValueError::new_err(e.to_string()))
}
