//! Robot model: a serial chain of revolute and prismatic joints (Park 1997, eq. (1)).
//!
//! The model is pure data, kept apart from the workspaces of the algorithms that use it
//! (as Pinocchio keeps `Model` apart from `Data`). Frames: link `i` is the child of joint `i`;
//! its frame is the joint frame moved by the joint coordinate,
//! `T_i = T_{i-1} * placement_i * motion_i(q_i)`, with `T_{-1}` the base frame (identity).

use nalgebra::{Isometry3, Matrix3, Point3, Unit, Vector3};

use crate::geometry::convex::ConvexBody;

/// How a joint moves its child link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// Rotation by `q` radians about the joint axis.
    Revolute,
    /// Translation by `q` metres along the joint axis.
    Prismatic,
}

/// A joint: where it sits in its parent link, its axis and its position limits.
#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub joint_type: JointType,
    /// Pose of the joint frame in the parent link frame at `q = 0`.
    pub placement: Isometry3<f64>,
    /// Unit axis of motion, in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Position limits `[lower, upper]` (rad or m); infinite when the joint is unlimited.
    pub lower: f64,
    pub upper: f64,
}

/// Mass properties of a rigid link, in the link frame.
#[derive(Clone, Debug)]
pub struct Inertia {
    pub mass: f64,
    /// Centre of mass in the link frame.
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, in link-frame axes.
    pub rotational: Matrix3<f64>,
}

impl Inertia {
    /// A homogeneous box of the given full side lengths, centred at `centre`, axes along the frame's.
    pub fn homogeneous_box(mass: f64, size: Vector3<f64>, centre: Vector3<f64>) -> Self {
        let (a2, b2, c2) = (size.x * size.x, size.y * size.y, size.z * size.z);
        let rotational = Matrix3::from_diagonal(&Vector3::new(b2 + c2, a2 + c2, a2 + b2)) * (mass / 12.0);
        Inertia { mass, com: centre, rotational }
    }
}

/// A rigid link: its mass properties and the convex bodies that stand for it in collision checks.
#[derive(Clone, Debug)]
pub struct Link {
    pub name: String,
    pub inertia: Inertia,
    /// Collision bodies, expressed in the link frame.
    pub bodies: Vec<ConvexBody>,
}

/// A serial manipulator: `joints[i]` moves `links[i]`.
#[derive(Clone, Debug)]
pub struct RobotModel {
    pub name: String,
    pub joints: Vec<Joint>,
    pub links: Vec<Link>,
    /// Gravitational acceleration in the base frame (m/s^2), e.g. `(0, 0, -9.81)`.
    pub gravity: Vector3<f64>,
}

impl RobotModel {
    /// Number of joints `n`.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }
}

/// The spatial 3-revolute arm of Park (1997), section 5 and Table 1 (see PAPER.md, section 5).
///
/// Joint 1 about `Z_B` at the origin; joints 2 and 3 about `-Y` of their parent; links are
/// homogeneous boxes whose inertia follows from their sizes; gravity `-9.81 Z_B`.
pub fn park3r() -> RobotModel {
    let revolute = |name: &str, origin: Vector3<f64>, axis: Vector3<f64>| Joint {
        name: name.to_string(),
        joint_type: JointType::Revolute,
        placement: Isometry3::translation(origin.x, origin.y, origin.z),
        axis: Unit::new_normalize(axis),
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
    };
    let box_link = |name: &str, mass: f64, size: Vector3<f64>, centre: Vector3<f64>| Link {
        name: name.to_string(),
        inertia: Inertia::homogeneous_box(mass, size, centre),
        bodies: vec![ConvexBody::cuboid(&Isometry3::translation(centre.x, centre.y, centre.z), &(size / 2.0), Point3::from(centre))],
    };
    RobotModel {
        name: "park3r".to_string(),
        joints: vec![
            revolute("joint1", Vector3::zeros(), Vector3::z()),
            revolute("joint2", Vector3::new(0.0, 0.0, 0.5), -Vector3::y()),
            revolute("joint3", Vector3::new(0.5, 0.0, 0.0), -Vector3::y()),
        ],
        links: vec![
            box_link("link1", 50.0, Vector3::new(0.1, 0.1, 0.5), Vector3::new(0.0, 0.0, 0.25)),
            box_link("link2", 30.0, Vector3::new(0.5, 0.1, 0.1), Vector3::new(0.25, 0.0, 0.0)),
            box_link("link3", 20.0, Vector3::new(0.5, 0.1, 0.1), Vector3::new(0.25, 0.0, 0.0)),
        ],
        gravity: Vector3::new(0.0, 0.0, -9.81),
    }
}
