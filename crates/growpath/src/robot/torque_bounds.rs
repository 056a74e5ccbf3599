//! Enclosures of the inverse dynamics over a box of states: for joint states whose positions and
//! time derivatives up to the fourth lie in given intervals (a spline's bounds over a time
//! interval), intervals that hold every joint torque `tau(t)` (eq. (1)) and its first two time
//! derivatives there. `search::limits` bounds the torque margin between two instants by them,
//! `min(m(a), m(b)) - h^2/8 sup |tau''|`, as it bounds positions and velocities by the spline.
//!
//! The recursion is Newton-Euler in link frames (the iterative formulation of Craig,
//! *Introduction to Robotics*, ch. 6, revolute and prismatic joints), each quantity a [`Jet`] of
//! intervals. Each node's frame is its link's turned so that its joint turns it about `z`: a step
//! between frames is a constant matrix (a signed permutation for the quarter-turn placements of
//! real arms, which mixes no intervals) and one `Rz(q)` with the interval sine and cosine of the
//! joint's coordinate, which keeps the intervals' overestimation (the wrapping effect of a
//! world-frame recursion) small. The
//! point-value recursion, [`crate::robot::dynamics::rnea`], is checked against Pinocchio; this
//! one against it (at one-point boxes) and against dense evaluation (tests/dynamics.rs).
//!
//! Dependent bodies (mimic joints) are nodes of the tree on their parent links, their
//! coordinates `multiplier * q_master + offset`, their joint torques added to their masters'
//! times the multiplier, as in `rnea`.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::robot::interval::{Interval, Jet};
use crate::robot::model::{Joint, JointType, RobotModel};

/// Enclosures of one joint's position and its first four time derivatives.
pub type DerivativeBox = [Interval; 5];

/// A 3-vector of jets.
#[derive(Clone, Copy, Debug)]
struct Vec3([Jet; 3]);

impl Vec3 {
    const ZERO: Vec3 = Vec3([Jet::ZERO; 3]);

    fn constant(v: &Vector3<f64>) -> Self {
        Vec3([Jet::constant(v.x), Jet::constant(v.y), Jet::constant(v.z)])
    }

    fn add(&self, o: &Vec3) -> Vec3 {
        Vec3([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }

    fn scaled(&self, s: Jet) -> Vec3 {
        Vec3(self.0.map(|x| x * s))
    }

    fn times(&self, c: f64) -> Vec3 {
        Vec3(self.0.map(|x| x * c))
    }

    fn dot_constant(&self, a: &Vector3<f64>) -> Jet {
        self.0[0] * a.x + self.0[1] * a.y + self.0[2] * a.z
    }

    fn cross(&self, o: &Vec3) -> Vec3 {
        let (a, b) = (&self.0, &o.0);
        Vec3([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
    }

    /// `m self` for a constant matrix.
    fn transformed(&self, m: &Matrix3<f64>) -> Vec3 {
        let row = |r: usize| self.0[0] * m[(r, 0)] + self.0[1] * m[(r, 1)] + self.0[2] * m[(r, 2)];
        Vec3([row(0), row(1), row(2)])
    }
}

/// A node's frame: its link's frame turned by `U` (`U a = e_z` for a revolute joint's axis `a`,
/// a signed permutation where `a` is a coordinate axis; the identity for a prismatic joint), so
/// that the joint turns it about `z` and the intervals wrap only by the one rotation `Rz(q)`.
fn node_turn(joint: &Joint) -> Matrix3<f64> {
    if joint.joint_type == JointType::Prismatic {
        return Matrix3::identity();
    }
    let a = joint.axis.into_inner();
    let turn = Rotation3::rotation_between(&a, &Vector3::z()).unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
    // Entries that are rounding of 0 or 1 (a coordinate axis) made exact: no interval is mixed
    // into another by them.
    turn.matrix().map(|x| if x.abs() < 1e-14 { 0.0 } else if (x.abs() - 1.0).abs() < 1e-14 { x.signum() } else { x })
}

/// How a node's frame sits in its parent's: `x_parent = K Rz(q) x_node + origin` (revolute) or
/// `K x_node + origin + d q` (prismatic), `K = U_parent P U_node^T` constant (`P` the joint
/// placement's rotation), `origin = U_parent t`, `d = U_parent P a`.
struct Placement<'a> {
    joint: &'a Joint,
    turn: Matrix3<f64>,
    turn_transposed: Matrix3<f64>,
    /// `(sin q, cos q)` of a revolute joint.
    sin_cos: Option<(Jet, Jet)>,
    origin: Vec3,
    /// The joint axis in the node's frame.
    axis: Vector3<f64>,
}

impl<'a> Placement<'a> {
    fn new(joint: &'a Joint, q: Jet, parent_turn: &Matrix3<f64>, node_turn: &Matrix3<f64>) -> Self {
        let rotation = parent_turn * joint.placement.rotation.to_rotation_matrix().matrix();
        let turn = rotation * node_turn.transpose();
        let translation = Vec3::constant(&(parent_turn * joint.placement.translation.vector));
        let (sin_cos, origin, axis) = match joint.joint_type {
            JointType::Revolute => (Some(q.sin_cos()), translation, Vector3::z()),
            JointType::Prismatic => (None, translation.add(&Vec3::constant(&(rotation * joint.axis.into_inner())).scaled(q)), joint.axis.into_inner()),
        };
        Placement { joint, turn, turn_transposed: turn.transpose(), sin_cos, origin, axis }
    }

    /// `Rz(±q) v`.
    fn turned(&self, v: &Vec3, sign: f64) -> Vec3 {
        let Some((sin, cos)) = self.sin_cos else { return *v };
        let sin = sin * sign;
        let [x, y, z] = v.0;
        Vec3([cos * x - sin * y, sin * x + cos * y, z])
    }

    /// A parent-frame vector in the node's frame.
    fn to_child(&self, v: &Vec3) -> Vec3 {
        self.turned(&v.transformed(&self.turn_transposed), -1.0)
    }

    /// A node-frame vector in the parent's frame.
    fn to_parent(&self, v: &Vec3) -> Vec3 {
        self.turned(v, 1.0).transformed(&self.turn)
    }
}

/// A node's motion in its own frame: angular velocity and acceleration, origin acceleration
/// (gravity included as the base's upward acceleration).
#[derive(Clone, Copy)]
struct Motion {
    angular_velocity: Vec3,
    angular_acceleration: Vec3,
    linear_acceleration: Vec3,
}

/// The outward step from the parent's motion through a joint at `(qd, qdd)`.
fn child_motion(parent: &Motion, placement: &Placement, qd: Jet, qdd: Jet) -> Motion {
    let a = Vec3::constant(&placement.axis);
    let (w, wd, o) = (&parent.angular_velocity, &parent.angular_acceleration, &placement.origin);
    let carried = wd.cross(o).add(&w.cross(&w.cross(o))).add(&parent.linear_acceleration);
    let (w_child, wd_child) = (placement.to_child(w), placement.to_child(wd));
    match placement.joint.joint_type {
        JointType::Revolute => Motion {
            angular_velocity: w_child.add(&a.scaled(qd)),
            angular_acceleration: wd_child.add(&w_child.cross(&a).scaled(qd)).add(&a.scaled(qdd)),
            linear_acceleration: placement.to_child(&carried),
        },
        JointType::Prismatic => Motion {
            angular_velocity: w_child,
            angular_acceleration: wd_child,
            linear_acceleration: placement.to_child(&carried).add(&w_child.cross(&a.scaled(qd)).times(2.0)).add(&a.scaled(qdd)),
        },
    }
}

/// The force and moment (about the node's origin) that its link needs, in the
/// node's frame (`turn` its `U`).
fn link_wrench(model: &RobotModel, link: usize, turn: &Matrix3<f64>, motion: &Motion) -> (Vec3, Vec3) {
    let inertia = &model.links[link].inertia;
    let c = Vec3::constant(&(turn * inertia.com));
    let rotational = turn * inertia.rotational * turn.transpose();
    let (w, wd) = (&motion.angular_velocity, &motion.angular_acceleration);
    let com_acceleration = wd.cross(&c).add(&w.cross(&w.cross(&c))).add(&motion.linear_acceleration);
    let force = com_acceleration.times(inertia.mass);
    let moment = wd.transformed(&rotational).add(&w.cross(&w.transformed(&rotational)));
    (force, moment.add(&c.cross(&force)))
}

/// Enclosures of each chain joint's torque (force for a prismatic joint) and its first two time
/// derivatives, over every state whose joint `i` has its position and time derivatives `0..=4` in
/// `boxes[i]` (the jets of `(q, qd, qdd)` are `(D0, D1, D2)`, `(D1, D2, D3)`, `(D2, D3, D4)`).
pub fn torque_enclosures(model: &RobotModel, boxes: &[DerivativeBox]) -> Vec<Jet> {
    let n = model.dof();
    assert_eq!(boxes.len(), n, "torque_enclosures: one box per joint");
    let jets: Vec<[Jet; 3]> = boxes.iter().map(|d| [Jet::new(d[0], d[1], d[2]), Jet::new(d[1], d[2], d[3]), Jet::new(d[2], d[3], d[4])]).collect();
    // Nodes: the chain's links, then the dependent bodies; each with its parent node, joint and
    // coordinate jets.
    let mut nodes: Vec<(Option<usize>, &Joint, [Jet; 3])> = (0..n).map(|i| (i.checked_sub(1), &model.joints[i], jets[i])).collect();
    for body in &model.dependents {
        let [q, qd, qdd] = jets[body.master];
        let m = body.multiplier;
        nodes.push((body.parent, &body.joint, [q * m + Jet::constant(body.offset), qd * m, qdd * m]));
    }
    let base = Motion { angular_velocity: Vec3::ZERO, angular_acceleration: Vec3::ZERO, linear_acceleration: Vec3::constant(&-model.gravity) };
    let turns: Vec<Matrix3<f64>> = nodes.iter().map(|(_, joint, _)| node_turn(joint)).collect();
    let mut placements = Vec::with_capacity(nodes.len());
    let mut motions: Vec<Motion> = Vec::with_capacity(nodes.len());
    let mut wrenches = Vec::with_capacity(nodes.len());
    for (node, (parent, joint, [q, qd, qdd])) in nodes.iter().enumerate() {
        let parent_turn = parent.map_or(Matrix3::identity(), |p| turns[p]);
        let placement = Placement::new(joint, *q, &parent_turn, &turns[node]);
        let motion = child_motion(parent.map_or(&base, |p| &motions[p]), &placement, *qd, *qdd);
        wrenches.push(link_wrench(model, node, &turns[node], &motion));
        placements.push(placement);
        motions.push(motion);
    }
    // Inward: children after their parents in the node order, so a reverse sweep
    // finishes each node's wrench before it is passed on.
    let mut tau = vec![Jet::ZERO; n];
    for node in (0..nodes.len()).rev() {
        let (force, moment) = wrenches[node];
        let (parent, joint, _) = nodes[node];
        let axis = placements[node].axis;
        let generalized = match joint.joint_type {
            JointType::Revolute => moment.dot_constant(&axis),
            JointType::Prismatic => force.dot_constant(&axis),
        };
        match node.checked_sub(n) {
            None => tau[node] += generalized,
            Some(d) => tau[model.dependents[d].master] += generalized * model.dependents[d].multiplier,
        }
        if let Some(p) = parent {
            let placement = &placements[node];
            let force_up = placement.to_parent(&force);
            let moment_up = placement.to_parent(&moment).add(&placement.origin.cross(&force_up));
            let (f, m) = &mut wrenches[p];
            *f = f.add(&force_up);
            *m = m.add(&moment_up);
        }
    }
    tau
}
