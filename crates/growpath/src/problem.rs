//! The planning problem of Park (1997), section 3: a robot, static obstacles with seed points,
//! fixed-time boundary states, the spline space and sampling, and the actuator maxima.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Point3, Vector3};

use crate::geometry::convex::ConvexBody;
use crate::robot::inverse_kinematics::PoseTarget;
use crate::robot::model::{park3r, RobotModel};
use crate::path::spline::{local_basis, BoundaryState, LocalBasis, SplineSpace};

/// A static obstacle `O_j`: a convex body (local frame, with its seed point) and its world pose.
/// A collision body of the robot's fixed part (its base link, and the links fixed to it) is an
/// obstacle too, marked `robot_body`: its pairs with the arm are self pairs (the self margin,
/// the certificate's self part), chosen by the robot's allowed-collision rules.
#[derive(Clone, Debug)]
pub struct Obstacle {
    pub name: String,
    pub body: ConvexBody,
    pub pose: Isometry3<f64>,
    /// A body of the robot fixed to the base, not of the scene.
    pub robot_body: bool,
}

impl Obstacle {
    /// An obstacle of the scene.
    pub fn new(name: impl Into<String>, body: ConvexBody, pose: Isometry3<f64>) -> Self {
        Obstacle { name: name.into(), body, pose, robot_body: false }
    }
}

/// Body `body` of link `link` of the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct LinkBody {
    pub link: usize,
    pub body: usize,
}

/// Which body pairs are checked besides "every link body with every obstacle": the self pairs
/// (MoveIt's allowed-collision semantics: every pair of bodies on different rigid parts, less the
/// pairs the SRDF disables; the importer decides, body by body), and the link body - obstacle
/// pairs that are allowed to touch (left out: a base standing on its table, a body of the robot's
/// fixed part whose link pair the SRDF disables).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairSelection {
    /// Self-collision body pairs `(a, b)` with `a.link < b.link`.
    pub self_pairs: Vec<(LinkBody, LinkBody)>,
    /// Link body - obstacle pairs left out of every check.
    pub allowed: Vec<(LinkBody, usize)>,
}

impl PairSelection {
    /// Every body pair of the link pairs `(a, b)`, `a < b`, of `model` (none allowed to touch).
    pub fn of_link_pairs(model: &RobotModel, link_pairs: &[(usize, usize)]) -> Self {
        let bodies = |l: usize| (0..model.links[l].bodies.len()).map(move |body| LinkBody { link: l, body });
        let self_pairs = link_pairs.iter().flat_map(|&(a, b)| bodies(a).flat_map(move |x| bodies(b).map(move |y| (x, y)))).collect();
        PairSelection { self_pairs, allowed: Vec::new() }
    }
}

/// Actuator maxima `tau^c`, `omega^c`, `zeta^c` that normalise the dynamic index (2).
#[derive(Clone, Debug, PartialEq)]
pub struct ActuatorLimits {
    pub torque: Vec<f64>,
    pub velocity: Vec<f64>,
    pub jerk: Vec<f64>,
}

/// Everything that defines the objective (10), for one choice of obstacle seed points.
#[derive(Clone, Debug)]
pub struct PlanningProblem {
    pub model: RobotModel,
    pub obstacles: Vec<Obstacle>,
    pub start: BoundaryState,
    pub goal: BoundaryState,
    pub limits: ActuatorLimits,
    space: SplineSpace,
    samples: usize,
    sample_basis: Vec<LocalBasis>,
    /// The self pairs and the allowed contacts (empty: every link body with every obstacle and no
    /// self pair, the paper's case).
    pub pair_selection: PairSelection,
    /// Hard constraints (joint, velocity and torque limits at every sample, a clearance margin):
    /// `Some` switches the optimiser from the paper's penalty loop to an augmented Lagrangian
    /// (`augmented`). `None` is the paper's problem.
    pub constraints: Option<HardConstraints>,
    /// Every pair of bodies whose clearance is constrained / certified: each link body with
    /// each obstacle (link-major, then obstacle) but the allowed ones, then the self pairs.
    pairs: Vec<BodyPair>,
    /// Per link body (link-major) and obstacle: its pair's index in `pairs`, `None` if allowed.
    obstacle_pair_index: Vec<Option<usize>>,
    /// Tool-pose boundaries whose posture is a variable of the optimisation (`objective::
    /// pose_goal`): `[start, goal]`, `None` where the boundary posture is the fixed
    /// `start.position` / `goal.position` (there the initial value of the variable).
    pub free_postures: [Option<PoseBoundary>; 2],
}

/// A boundary posture left free on a tool-pose manifold: the frame's pose at `t = 0` (start) or
/// `t = T` (goal) is an equality constraint of the augmented Lagrangian, met to the tolerances.
#[derive(Clone, Debug)]
pub struct PoseBoundary {
    pub target: PoseTarget,
    /// Largest position error of the reached pose (m).
    pub position_tolerance: f64,
    /// Largest orientation error (the angle of `R(q) R*^T`, rad).
    pub orientation_tolerance: f64,
}

/// Hard constraints of the constrained mode, imposed at every sample `t_m`.
#[derive(Clone, Debug, PartialEq)]
pub struct HardConstraints {
    /// `lower_i <= q_i <= upper_i` (the model's joint limits; infinite ones are left out).
    pub joint_limits: bool,
    /// `|qd_i| <= omega^c_i` (the problem's velocity limits).
    pub velocity_limits: bool,
    /// `|tau_i| <= tau^c_i` (the problem's torque limits).
    pub torque_limits: bool,
    /// Clearance margin `c_min >= 0` (m): every link body must be at least `c_min` from every
    /// obstacle of the scene (Euclidean distance) at every sample.
    pub clearance: f64,
    /// The margin of the self pairs (m; the robot's bodies with each other, its fixed part
    /// included): 0 by default, as in MoveIt, where touching is a collision.
    pub self_clearance: f64,
    /// Feasibility tolerance of the scaled constraints (see `augmented`), e.g. `1e-6`.
    pub tolerance: f64,
}

/// The margin of the sampled constraints is at least this (m), and the certificate proves
/// `clearance` less this at every instant ([`HardConstraints::certified_margin`]).
pub const CONTINUOUS_SLACK: f64 = 1e-4;

impl HardConstraints {
    /// The margin the solve imposes at the samples and constraint instants: `clearance`, at least
    /// [`CONTINUOUS_SLACK`] (a path held at exactly 0 touches at the samples, and no certificate
    /// can prove it apart between them).
    pub fn solved_margin(&self, self_pair: bool) -> f64 {
        self.margin(self_pair).max(CONTINUOUS_SLACK)
    }

    /// The Euclidean distance the certificate proves for a pair at every instant of `[0, T]`:
    /// its margin less `CONTINUOUS_SLACK`, at least half the solved margin (so positive).
    pub fn certified_margin(&self, self_pair: bool) -> f64 {
        (self.margin(self_pair) - CONTINUOUS_SLACK).max(0.5 * self.solved_margin(self_pair))
    }

    /// The margin asked of a self pair (`self_clearance`) or an obstacle pair (`clearance`).
    pub fn margin(&self, self_pair: bool) -> f64 {
        if self_pair { self.self_clearance } else { self.clearance }
    }
}

impl HardConstraints {
    /// The constraints a problem of the penalty mode gets with a free boundary posture: joint
    /// limits (which the free posture must keep) and contact-free clearance (margin 0, the
    /// penalty mode's `J_o = 0`); no velocity or torque limits.
    pub fn for_free_postures() -> Self {
        HardConstraints { joint_limits: true, velocity_limits: false, torque_limits: false, clearance: 0.0, self_clearance: 0.0, tolerance: 1e-6 }
    }
}

impl Default for HardConstraints {
    fn default() -> Self {
        HardConstraints { joint_limits: true, velocity_limits: true, torque_limits: true, clearance: 0.0, self_clearance: 0.0, tolerance: 1e-6 }
    }
}

/// What the second body of a clearance pair is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PairOther {
    Obstacle(usize),
    /// Body `body` of link `link` (a link after the first body's link).
    Body { link: usize, body: usize },
}

/// A pair of convex bodies: body `body` of link `link`, and an obstacle or another link's body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BodyPair {
    pub link: usize,
    pub body: usize,
    pub other: PairOther,
}

impl PlanningProblem {
    /// `knot_intervals` is `k` (>= 3), `samples` is `l` (>= 1): the cost is evaluated at
    /// `t_m = m T / l`, `m = 0..l`. Panics on sizes that do not match the model, and on a model
    /// whose dependent bodies do not fit its chain (`RobotModel::check`).
    pub fn new(model: RobotModel, obstacles: Vec<Obstacle>, start: BoundaryState, goal: BoundaryState, limits: ActuatorLimits, time: f64, knot_intervals: usize, samples: usize) -> Self {
        if let Err(e) = model.check() {
            panic!("robot model {:?}: {e}", model.name);
        }
        let n = model.dof();
        for (what, len) in [
            ("start position", start.position.len()),
            ("start velocity", start.velocity.len()),
            ("start acceleration", start.acceleration.len()),
            ("goal position", goal.position.len()),
            ("goal velocity", goal.velocity.len()),
            ("goal acceleration", goal.acceleration.len()),
            ("torque limits", limits.torque.len()),
            ("velocity limits", limits.velocity.len()),
            ("jerk limits", limits.jerk.len()),
        ] {
            assert_eq!(len, n, "{what}: expected {n} values");
        }
        assert!(samples >= 1, "at least one sampling interval");
        let space = SplineSpace::new(knot_intervals, time);
        let sample_basis = (0..=samples).map(|m| local_basis(knot_intervals, knot_intervals as f64 * m as f64 / samples as f64)).collect();
        let mut problem = PlanningProblem { model, obstacles, start, goal, limits, space, samples, sample_basis, pair_selection: PairSelection::default(), constraints: None, pairs: Vec::new(), obstacle_pair_index: Vec::new(), free_postures: [None, None] };
        problem.build_pairs();
        problem
    }

    /// The same problem with every body pair of these self-collision link pairs checked (each
    /// `(a, b)` with `a < b` links, the dependent bodies' after the chain's). Panics on a bad pair.
    pub fn with_self_collision(self, pairs: Vec<(usize, usize)>) -> Self {
        let n = self.model.link_count();
        for &(a, b) in &pairs {
            assert!(a < b && b < n, "self-collision pair ({a}, {b}): need a < b < {n}");
        }
        let selection = PairSelection::of_link_pairs(&self.model, &pairs);
        self.with_pair_selection(selection)
    }

    /// The same problem with these self pairs and allowed contacts. Panics on a body that is not
    /// the model's, a self pair not ordered by link, or an obstacle out of range.
    pub fn with_pair_selection(mut self, selection: PairSelection) -> Self {
        let has = |b: &LinkBody| b.link < self.model.link_count() && b.body < self.model.links[b.link].bodies.len();
        for (a, b) in &selection.self_pairs {
            assert!(has(a) && has(b) && a.link < b.link, "self pair {a:?} / {b:?}: need bodies of links a < b");
        }
        for (a, j) in &selection.allowed {
            assert!(has(a) && *j < self.obstacles.len(), "allowed contact {a:?} / obstacle {j}: no such body or obstacle");
        }
        self.pair_selection = selection;
        self.build_pairs();
        self
    }

    /// The same problem at another sampling `l`, its boundary postures fixed (everything else kept).
    pub fn resampled(&self, samples: usize) -> Self {
        PlanningProblem::new(self.model.clone(), self.obstacles.clone(), self.start.clone(), self.goal.clone(), self.limits.clone(), self.time(), self.space.knot_intervals(), samples)
            .with_pair_selection(self.pair_selection.clone())
            .with_constraints(self.constraints.clone())
    }

    /// Whether a pair is a self pair: two bodies of the robot (its fixed part included).
    pub fn is_self_pair(&self, pair: &BodyPair) -> bool {
        match pair.other {
            PairOther::Obstacle(j) => self.obstacles[j].robot_body,
            PairOther::Body { .. } => true,
        }
    }

    /// Whether any pair is a link-link self pair.
    pub fn has_link_pairs(&self) -> bool {
        !self.pair_selection.self_pairs.is_empty()
    }

    /// The index in [`Self::body_pairs`] of the pair of link body `body_index` (counted over
    /// every link's bodies, link-major) and obstacle `obstacle`; `None` where they may touch.
    pub fn obstacle_pair_index(&self, body_index: usize, obstacle: usize) -> Option<usize> {
        self.obstacle_pair_index[body_index * self.obstacles.len() + obstacle]
    }

    /// The same problem with hard constraints (the augmented-Lagrangian mode).
    pub fn with_constraints(mut self, constraints: Option<HardConstraints>) -> Self {
        self.constraints = constraints;
        self
    }

    /// The same problem with free boundary postures (`[start, goal]`, see [`PoseBoundary`]); their
    /// initial values are `start.position` and `goal.position` (the IK solutions). A free
    /// posture is a constraint, so a problem of the penalty mode becomes a constrained one with
    /// [`HardConstraints::for_free_postures`] (documented in `objective::pose_goal`). Panics on
    /// a frame that is not a link of the model.
    pub fn with_free_postures(mut self, postures: [Option<PoseBoundary>; 2]) -> Self {
        for p in postures.iter().flatten() {
            assert!(p.target.link < self.dof(), "free posture: no link {}", p.target.link);
            assert!(p.position_tolerance > 0.0 && p.orientation_tolerance > 0.0, "free posture: tolerances must be positive");
        }
        if postures.iter().any(Option::is_some) && self.constraints.is_none() {
            self.constraints = Some(HardConstraints::for_free_postures());
        }
        self.free_postures = postures;
        self
    }

    /// Whether a boundary posture is a variable of the optimisation.
    pub fn has_free_postures(&self) -> bool {
        self.free_postures.iter().any(Option::is_some)
    }

    /// Number of optimisation variables: the free coefficients, then `n` per free posture.
    pub fn variable_len(&self) -> usize {
        self.free_len() + self.dof() * self.free_postures.iter().flatten().count()
    }

    /// The same problem at the boundary postures `start` and `goal` (positions; velocities and
    /// accelerations kept), the free postures still free (from there).
    pub fn at_postures(&self, start: &[f64], goal: &[f64]) -> Self {
        let mut problem = self.clone();
        problem.start.position.copy_from_slice(start);
        problem.goal.position.copy_from_slice(goal);
        problem
    }

    fn build_pairs(&mut self) {
        let allowed: std::collections::HashSet<(LinkBody, usize)> = self.pair_selection.allowed.iter().copied().collect();
        let mut pairs = Vec::new();
        let mut index = Vec::new();
        for (link, l) in self.model.links.iter().enumerate() {
            for body in 0..l.bodies.len() {
                for j in 0..self.obstacles.len() {
                    if allowed.contains(&(LinkBody { link, body }, j)) {
                        index.push(None);
                    } else {
                        index.push(Some(pairs.len()));
                        pairs.push(BodyPair { link, body, other: PairOther::Obstacle(j) });
                    }
                }
            }
        }
        for (a, b) in &self.pair_selection.self_pairs {
            pairs.push(BodyPair { link: a.link, body: a.body, other: PairOther::Body { link: b.link, body: b.body } });
        }
        self.pairs = pairs;
        self.obstacle_pair_index = index;
    }

    /// Every body pair whose clearance is constrained and certified (obstacle pairs first).
    pub fn body_pairs(&self) -> &[BodyPair] {
        &self.pairs
    }

    /// The scale `s_i = max(1, |lower_i|, |upper_i|)` of joint `joint`'s position constraints (1
    /// when a limit is infinite): the hard constraints' `(q - upper) / s_i <= 0`.
    pub fn position_scale(&self, joint: usize) -> f64 {
        let j = &self.model.joints[joint];
        let scale = j.upper.abs().max(j.lower.abs()).max(1.0);
        if scale.is_finite() { scale } else { 1.0 }
    }

    pub fn dof(&self) -> usize {
        self.model.dof()
    }
    pub fn space(&self) -> &SplineSpace {
        &self.space
    }
    /// `l`, the number of sampling intervals.
    pub fn samples(&self) -> usize {
        self.samples
    }
    pub fn time(&self) -> f64 {
        self.space.time()
    }
    /// Length of the free-coefficient vector, `n (k - 1)`.
    pub fn free_len(&self) -> usize {
        self.dof() * self.space.free_len()
    }
    /// The B-spline basis at sample `m` (`s_m = k m / l`).
    pub fn sample_basis(&self, m: usize) -> &LocalBasis {
        &self.sample_basis[m]
    }
    /// Instant of sample `m`.
    pub fn sample_time(&self, m: usize) -> f64 {
        self.time() * m as f64 / self.samples as f64
    }
    /// Trapezoid weight of sample `m` in `J_d` (eq. (10)).
    pub fn trapezoid_weight(&self, m: usize) -> f64 {
        let h = self.time() / self.samples as f64;
        if m == 0 || m == self.samples { 0.5 * h } else { h }
    }

    /// The same problem with other obstacle seed points (local frames), one per obstacle.
    pub fn with_obstacle_seeds(&self, seeds: &[nalgebra::Point3<f64>]) -> Result<Self, crate::geometry::convex::ConvexError> {
        assert_eq!(seeds.len(), self.obstacles.len(), "one seed per obstacle");
        let mut problem = self.clone();
        for (obstacle, seed) in problem.obstacles.iter_mut().zip(seeds) {
            obstacle.body = obstacle.body.with_seed(*seed)?;
        }
        Ok(problem)
    }
}

/// The seed-point candidates of Table 3 (cube frames), two per obstacle of [`paper_example`].
pub fn paper_seed_candidates() -> Vec<Vec<Point3<f64>>> {
    vec![vec![Point3::new(-0.1, -0.1, 0.1), Point3::new(0.1, 0.1, -0.1)], vec![Point3::new(0.1, -0.1, 0.1), Point3::new(-0.1, 0.1, -0.1)]]
}

/// The example of Park (1997), section 5 (PAPER.md): [`park3r`] from rest to rest in `T = 1 s`,
/// the two cubes of side 0.3 m, the limits of Table 1, `knot_intervals` and `samples`, and the
/// seed points of the global path (the first candidate of each obstacle, Table 3).
pub fn paper_example(knot_intervals: usize, samples: usize) -> PlanningProblem {
    let seeds = paper_seed_candidates();
    let cube = |centre: [f64; 3], seed: Point3<f64>| {
        Obstacle::new("cube", ConvexBody::cuboid(&Isometry3::identity(), &Vector3::new(0.15, 0.15, 0.15), seed), Isometry3::translation(centre[0], centre[1], centre[2]))
    };
    PlanningProblem::new(
        park3r(),
        vec![cube([0.4722, -0.4308, 0.09835], seeds[0][0]), cube([0.4722, 0.4308, 0.9017], seeds[1][0])],
        BoundaryState::at_rest(vec![-4.0 * PI / 9.0, -PI / 4.0, -PI / 4.0]),
        BoundaryState::at_rest(vec![4.0 * PI / 9.0, PI / 4.0, PI / 4.0]),
        ActuatorLimits { torque: vec![1000.0, 1000.0, 200.0], velocity: vec![12.0; 3], jerk: vec![1000.0; 3] },
        1.0,
        knot_intervals,
        samples,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn allowed_contacts_leave_the_pair_list_and_robot_bodies_pair_as_self_pairs() {
        let mut p = paper_example(8, 24);
        p.obstacles[1].robot_body = true;
        let all = p.clone().with_pair_selection(PairSelection::default());
        let allowed = LinkBody { link: 2, body: 0 };
        let p = p.with_pair_selection(PairSelection { self_pairs: vec![(LinkBody { link: 0, body: 0 }, LinkBody { link: 2, body: 0 })], allowed: vec![(allowed, 1)] });
        // The 6 link body - obstacle pairs less the allowed one, then the self pair.
        assert_eq!((all.body_pairs().len(), p.body_pairs().len()), (6, 6));
        assert!(!p.body_pairs().iter().any(|pair| pair.link == 2 && pair.other == PairOther::Obstacle(1)));
        assert_eq!(p.obstacle_pair_index(2, 1), None);
        let index = p.obstacle_pair_index(2, 0).unwrap();
        assert_eq!(p.body_pairs()[index], BodyPair { link: 2, body: 0, other: PairOther::Obstacle(0) });
        let kinds: Vec<bool> = p.body_pairs().iter().map(|pair| p.is_self_pair(pair)).collect();
        // link 1 / cube 0, link 1 / the robot body, link 2 / cube 0, link 3 / cube 0 (link 3 / the robot body allowed), link 1 / link 3.
        assert_eq!(kinds, vec![false, true, false, true, false, true]);
        let hard = HardConstraints { clearance: 0.01, self_clearance: 0.0, ..HardConstraints::default() };
        assert_eq!((hard.margin(false), hard.margin(true)), (0.01, 0.0));
        assert_eq!(hard.certified_margin(true), 0.5 * CONTINUOUS_SLACK);
    }
}
