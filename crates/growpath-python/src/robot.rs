//! `Robot`: a robot model handed between Python and the crate.

use growpath::geometry::convex::ConvexBody;
use growpath::robot::model::{park3r, DependentBody, Inertia, Joint, JointType, Link, RobotModel};
use nalgebra::{Matrix3, Point3, Unit, Vector3};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::convert::{body_dict, body_spec, pose};

/// A serial robot model (joints, links with mass properties and convex collision bodies).
#[pyclass(name = "Robot", module = "growpath._core", frozen)]
#[derive(Clone)]
pub struct PyRobot {
    pub model: RobotModel,
}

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
    /// bodies as body specs in the link frame: (vertices, seed point) tuples or dicts for
    /// polytopes, spheres, capsules and cylinders (see growth_function).
    ///
    /// `dependents`: bodies that follow a chain joint (mimic joints), each a dict with "name"
    /// (the joint's), optional "link" (the link's name, default the joint's), "joint_type", "placement" (4x4, in the frame of chain link "parent", -1 for
    /// the base), "axis", "master" (chain joint index), "multiplier", "offset", "mass", "com",
    /// "inertia" and "bodies" (its frame); they become links n, n + 1, ... after the chain's.
    ///
    /// `payloads`: rigid bodies the links carry (attached objects), each a tuple (native link
    /// index, 4x4 placement of the body's frame in the link frame, mass, centre of mass and
    /// rotational inertia about it in the body's frame), merged into the link's mass properties
    /// (`RobotModel::append_body`, as Pinocchio's appendBodyToJoint).
    #[staticmethod]
    #[pyo3(signature = (name, joint_names, joint_types, placements, axes, lower, upper, masses, coms, inertias, bodies, gravity, dependents=None, payloads=None))]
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
        bodies: Vec<Vec<Bound<'_, PyAny>>>,
        gravity: [f64; 3],
        dependents: Option<Vec<Bound<'_, PyDict>>>,
        payloads: Option<Vec<Payload>>,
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
            for (b, spec) in bodies[i].iter().enumerate() {
                link_bodies.push(body_spec(spec, &format!("link {i}, body {b}"))?);
            }
            let inertia = Inertia { mass: masses[i], com: Vector3::from(coms[i]), rotational: Matrix3::from_fn(|r, c| inertias[i][r][c]) };
            links.push(Link { name: format!("link{}", i + 1), inertia, bodies: link_bodies });
        }
        let mut dependent_bodies = Vec::new();
        for (d, spec) in dependents.unwrap_or_default().iter().enumerate() {
            let (body, link) = dependent_body(spec, d)?;
            dependent_bodies.push(body);
            links.push(link);
        }
        let mut model = RobotModel { name, joints, links, dependents: dependent_bodies, gravity: Vector3::from(gravity) };
        model.check().map_err(|e| PyValueError::new_err(format!("serial_chain: {e}")))?;
        for (p, (link, placement, mass, com, rotational)) in payloads.unwrap_or_default().into_iter().enumerate() {
            let body = Inertia { mass, com: Vector3::from(com), rotational: Matrix3::from_fn(|r, c| rotational[r][c]) };
            let placement = pose(placement, &format!("payload {p} placement"))?;
            model.append_body(link, &body, &placement).map_err(|e| PyValueError::new_err(format!("serial_chain: payload {p}: {e}")))?;
        }
        Ok(PyRobot { model })
    }

    /// The number of links: the chain's, then one per dependent body.
    #[getter]
    fn link_count(&self) -> usize {
        self.model.link_count()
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

    /// The name of each native link (a chain link's, then each dependent body's).
    #[getter]
    fn link_names(&self) -> Vec<String> {
        self.model.links.iter().map(|l| l.name.clone()).collect()
    }

    /// The convex bodies of each link: a list per link of body dicts in the link frame, which
    /// serial_chain and growth_function accept again: {"type": "polytope", "vertices", "seed"},
    /// {"type": "sphere", "centre", "radius", "seed"}, {"type": "capsule", "a", "b", "radius",
    /// "seed"} or {"type": "cylinder", "centre", "axis", "half_length", "radius", "seed"}.
    fn link_bodies<'py>(&self, py: Python<'py>) -> PyResult<Vec<Vec<Bound<'py, PyDict>>>> {
        self.model.links.iter().map(|l| l.bodies.iter().map(|b| body_dict(py, b)).collect()).collect()
    }

    /// The mass properties of each native link (mass, centre of mass, rotational inertia about
    /// it, link frame), payloads included.
    fn link_inertias(&self) -> Vec<(f64, [f64; 3], [[f64; 3]; 3])> {
        self.model.links.iter().map(|l| {
            let i = &l.inertia;
            (i.mass, [i.com.x, i.com.y, i.com.z], std::array::from_fn(|r| std::array::from_fn(|c| i.rotational[(r, c)])))
        }).collect()
    }

    fn __repr__(&self) -> String {
        format!("Robot({:?}, dof={})", self.model.name, self.model.dof())
    }
}

/// A payload of `serial_chain`: (link, placement, mass, com, rotational inertia).
type Payload = (usize, [[f64; 4]; 4], f64, [f64; 3], [[f64; 3]; 3]);

/// A dependent body and its link from a dict of `serial_chain`'s `dependents`.
fn dependent_body(spec: &Bound<'_, PyDict>, d: usize) -> PyResult<(DependentBody, Link)> {
    let what = format!("dependent body {d}");
    let get = |key: &str| -> PyResult<Bound<'_, PyAny>> { spec.get_item(key)?.ok_or_else(|| PyValueError::new_err(format!("{what}: missing key {key:?}"))) };
    let name: String = get("name")?.extract()?;
    let joint_type = match get("joint_type")?.extract::<String>()?.as_str() {
        "revolute" => JointType::Revolute,
        "prismatic" => JointType::Prismatic,
        other => return Err(PyValueError::new_err(format!("{what}: unknown joint type {other:?}"))),
    };
    let axis = Vector3::from(get("axis")?.extract::<[f64; 3]>()?);
    if !(axis.norm() > 1e-12) {
        return Err(PyValueError::new_err(format!("{what}: the axis must be a non-zero vector")));
    }
    let placement = pose(get("placement")?.extract()?, &format!("{what} placement"))?;
    let parent: i64 = get("parent")?.extract()?;
    let master: usize = get("master")?.extract()?;
    let joint = Joint { name: name.clone(), joint_type, placement, axis: Unit::new_normalize(axis), lower: f64::NEG_INFINITY, upper: f64::INFINITY };
    let body = DependentBody { joint, parent: usize::try_from(parent).ok(), master, multiplier: get("multiplier")?.extract()?, offset: get("offset")?.extract()? };
    let inertia: [[f64; 3]; 3] = get("inertia")?.extract()?;
    let inertia = Inertia { mass: get("mass")?.extract()?, com: Vector3::from(get("com")?.extract::<[f64; 3]>()?), rotational: Matrix3::from_fn(|r, c| inertia[r][c]) };
    let mut bodies = Vec::new();
    for (b, spec) in get("bodies")?.try_iter()?.enumerate() {
        bodies.push(body_spec(&spec?, &format!("{what}, body {b}"))?);
    }
    let link_name = match spec.get_item("link")? {
        Some(link) => link.extract()?,
        None => name,
    };
    Ok((body, Link { name: link_name, inertia, bodies }))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRobot>()?;
    m.add_function(wrap_pyfunction!(validate_convex_body, m)?)
}

/// validate_convex_body(vertices, seed), validate_convex_body(body)
///
/// Checks that `vertices` are the vertex set of a convex polytope with `seed` strictly inside
/// (or that a body spec, see growth_function, makes a valid body); raises ValueError with the
/// reason otherwise.
#[pyfunction]
#[pyo3(signature = (*args))]
pub fn validate_convex_body(args: &Bound<'_, PyTuple>) -> PyResult<()> {
    if args.len() == 2 {
        let (vertices, seed): (Vec<[f64; 3]>, [f64; 3]) = args.extract()?;
        return ConvexBody::from_vertices(vertices.into_iter().map(Point3::from).collect(), Point3::from(seed)).map(|_| ()).map_err(|e| PyValueError::new_err(e.to_string()));
    }
    if args.len() != 1 {
        return Err(PyTypeError::new_err(format!("validate_convex_body() takes (vertices, seed) or (body), got {} arguments", args.len())));
    }
    body_spec(&args.get_item(0)?, "body").map(|_| ())
}
