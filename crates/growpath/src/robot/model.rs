//! Robot model: a serial chain of revolute and prismatic joints (Park 1997, eq. (1)).
//!
//! The model is pure data, kept apart from the workspaces of the algorithms that use it
//! (as Pinocchio keeps `Model` apart from `Data`). Frames: link `i` is the child of joint `i`;
//! its frame is the joint frame moved by the joint coordinate,
//! `T_i = T_{i-1} * placement_i * motion_i(q_i)`, with `T_{-1}` the base frame (identity).
//!
//! Dependent bodies (URDF mimic joints off the chain whose master is a chain joint, such as the
//! second finger of a gripper, or the knuckles of a Robotiq-type gripper): body `d` hangs from
//! link `p_d` (a chain link, an earlier dependent body's link, or the base) by its own joint,
//! whose coordinate is `multiplier * q_master + offset`; its frame is
//! `T_{n+d} = T_{p_d} * placement_d * motion_d(q_d)`. Its link is `links[n + d]`, after the chain's,
//! so that every collision check takes its bodies like any link's.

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

    /// These mass properties with a rigid body's added, the body's given in its own frame at
    /// `placement` in this frame (as Pinocchio's `appendBodyToJoint`: masses add, the centres of
    /// mass combine by their masses, each rotational inertia moves to the common centre of mass by
    /// the parallel-axis theorem). A body of zero total mass leaves zero inertia.
    pub fn appended(&self, body: &Inertia, placement: &Isometry3<f64>) -> Inertia {
        let rotation = placement.rotation.to_rotation_matrix();
        let body_com = placement.transform_point(&Point3::from(body.com)).coords;
        let body_rotational = rotation.matrix() * body.rotational * rotation.matrix().transpose();
        let mass = self.mass + body.mass;
        if !(mass > 0.0) {
            return Inertia { mass: 0.0, com: Vector3::zeros(), rotational: Matrix3::zeros() };
        }
        let com = (self.com * self.mass + body_com * body.mass) / mass;
        let shifted = |m: f64, c: &Vector3<f64>| {
            let d = c - com;
            (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * m
        };
        let rotational = self.rotational + shifted(self.mass, &self.com) + body_rotational + shifted(body.mass, &body_com);
        Inertia { mass, com, rotational: (rotational + rotational.transpose()) * 0.5 }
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

/// A body whose joint follows a chain joint (URDF mimic semantics): its joint coordinate is
/// `q_d = multiplier * q_master + offset`, so `qd_d = multiplier * qd_master` and
/// `qdd_d = multiplier * qdd_master`. Its link (mass properties, collision bodies) is
/// `RobotModel::links[n + d]`.
#[derive(Clone, Debug)]
pub struct DependentBody {
    /// The mimic joint: placement in the parent link frame, axis, type (its limits are not used:
    /// the master's limits are narrowed to hold them, by the robot's importer).
    pub joint: Joint,
    /// The link whose frame holds the joint: a chain link (`< n`) or the link `n + e` of an
    /// earlier dependent body `e < d`; `None`: the base frame.
    pub parent: Option<usize>,
    /// The chain joint it follows.
    pub master: usize,
    pub multiplier: f64,
    pub offset: f64,
}

impl DependentBody {
    /// The joint coordinate `multiplier * q_master + offset`.
    pub fn position(&self, q_master: f64) -> f64 {
        self.multiplier * q_master + self.offset
    }
}

/// A serial manipulator: `joints[i]` moves `links[i]` (`i < n`); dependent body `d` moves
/// `links[n + d]`.
#[derive(Clone, Debug)]
pub struct RobotModel {
    pub name: String,
    pub joints: Vec<Joint>,
    pub links: Vec<Link>,
    /// Bodies that follow chain joints (empty for a plain serial chain).
    pub dependents: Vec<DependentBody>,
    /// Gravitational acceleration in the base frame (m/s^2), e.g. `(0, 0, -9.81)`.
    pub gravity: Vector3<f64>,
}

impl RobotModel {
    /// Number of joints `n`.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Number of links: the chain's `n`, then one per dependent body.
    pub fn link_count(&self) -> usize {
        self.links.len()
    }

    /// The dependent body that moves link `link`, if it is not a chain link.
    pub fn dependent_of_link(&self, link: usize) -> Option<&DependentBody> {
        link.checked_sub(self.dof()).map(|d| &self.dependents[d])
    }

    /// The chain link that link `link` moves with rigidly: itself for a chain link, for a
    /// dependent body the first chain link up its parents (`None`: it hangs from the base).
    /// Every chain joint up to it moves the link rigidly with its twist.
    pub fn rigid_through(&self, link: usize) -> Option<usize> {
        let mut link = Some(link);
        while let Some(d) = link.and_then(|l| l.checked_sub(self.dof())) {
            link = self.dependents[d].parent;
        }
        link
    }

    /// The dependent bodies whose own joints move link `link`: its own (for a dependent body's
    /// link) and those it hangs from, from the link up (empty for a chain link).
    pub fn mimic_path(&self, link: usize) -> impl Iterator<Item = usize> + '_ {
        let n = self.dof();
        std::iter::successors(link.checked_sub(n), move |&d| self.dependents[d].parent.and_then(|p| p.checked_sub(n)))
    }

    /// Adds a rigid body held by link `link` (a carried payload): its mass properties `body`, in
    /// its own frame at `placement` in the link frame, join the link's ([`Inertia::appended`]), so
    /// that the dynamics (eq. (1)), its derivatives and everything built on them carry it.
    pub fn append_body(&mut self, link: usize, body: &Inertia, placement: &Isometry3<f64>) -> Result<(), String> {
        let count = self.links.len();
        let target = self.links.get_mut(link).ok_or_else(|| format!("append_body: link {link} of {count}"))?;
        if !(body.mass >= 0.0 && body.mass.is_finite()) || !body.com.iter().chain(body.rotational.iter()).all(|x| x.is_finite()) {
            return Err(format!("append_body: the body on link {link} needs a finite mass >= 0 and finite inertia"));
        }
        target.inertia = target.inertia.appended(body, placement);
        Ok(())
    }

    /// Checks the dependent bodies against the chain: one link each after the chain's, parents
    /// that are chain links or earlier dependent bodies, masters that are chain joints, finite
    /// multipliers and offsets.
    pub fn check(&self) -> Result<(), String> {
        let n = self.dof();
        if self.links.len() != n + self.dependents.len() {
            return Err(format!("{} links for {n} joints and {} dependent bodies", self.links.len(), self.dependents.len()));
        }
        for (d, body) in self.dependents.iter().enumerate() {
            let name = &body.joint.name;
            if body.parent.is_some_and(|p| p >= n + d) {
                return Err(format!("dependent body {name:?}: parent link {:?} is neither a chain link nor an earlier dependent body's", body.parent));
            }
            if body.master >= n {
                return Err(format!("dependent body {name:?}: master joint {} is not a chain joint", body.master));
            }
            if !(body.multiplier.is_finite() && body.offset.is_finite()) {
                return Err(format!("dependent body {name:?}: multiplier and offset must be finite"));
            }
        }
        Ok(())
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
        dependents: Vec::new(),
        gravity: Vector3::new(0.0, 0.0, -9.81),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two halves of a homogeneous box, appended, are the whole box.
    #[test]
    fn appended_halves_make_the_box() {
        let size = Vector3::new(0.3, 0.2, 0.1);
        let whole = Inertia::homogeneous_box(6.0, size, Vector3::new(0.1, -0.2, 0.3));
        let half = Vector3::new(0.15, 0.2, 0.1);
        let left = Inertia::homogeneous_box(3.0, half, Vector3::new(0.025, -0.2, 0.3));
        // The right half in a frame turned by a quarter turn about x, placed at its centre.
        let turn = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        let right_own = Inertia::homogeneous_box(3.0, Vector3::new(0.15, 0.1, 0.2), Vector3::zeros());
        let placement = Isometry3::from_parts(nalgebra::Translation3::new(0.175, -0.2, 0.3), turn);
        let merged = left.appended(&right_own, &placement);
        assert!((merged.mass - whole.mass).abs() < 1e-15);
        assert!((merged.com - whole.com).norm() < 1e-15);
        assert!((merged.rotational - whole.rotational).abs().max() < 1e-15, "{} vs {}", merged.rotational, whole.rotational);
    }

    #[test]
    fn append_body_refuses_a_negative_mass() {
        let mut model = park3r();
        let body = Inertia { mass: -1.0, com: Vector3::zeros(), rotational: Matrix3::zeros() };
        assert!(model.append_body(2, &body, &Isometry3::identity()).is_err());
        assert!(model.append_body(3, &Inertia { mass: 1.0, ..body }, &Isometry3::identity()).is_err());
    }
}
