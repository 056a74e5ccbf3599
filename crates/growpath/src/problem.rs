//! The planning problem of Park (1997), section 3: a robot, static obstacles with seed points,
//! fixed-time boundary states, the spline space and sampling, and the actuator maxima.

use nalgebra::Isometry3;

use crate::convex::ConvexBody;
use crate::model::RobotModel;
use crate::spline::{local_basis, BoundaryState, LocalBasis, SplineSpace};

/// A static obstacle `O_j`: a convex body (local frame, with its seed point) and its world pose.
#[derive(Clone, Debug)]
pub struct Obstacle {
    pub name: String,
    pub body: ConvexBody,
    pub pose: Isometry3<f64>,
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
}

impl PlanningProblem {
    /// `knot_intervals` is `k` (>= 3), `samples` is `l` (>= 1): the cost is evaluated at
    /// `t_m = m T / l`, `m = 0..l`. Panics on sizes that do not match the model.
    pub fn new(model: RobotModel, obstacles: Vec<Obstacle>, start: BoundaryState, goal: BoundaryState, limits: ActuatorLimits, time: f64, knot_intervals: usize, samples: usize) -> Self {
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
        PlanningProblem { model, obstacles, start, goal, limits, space, samples, sample_basis }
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
    pub fn with_obstacle_seeds(&self, seeds: &[nalgebra::Point3<f64>]) -> Result<Self, crate::convex::ConvexError> {
        assert_eq!(seeds.len(), self.obstacles.len(), "one seed per obstacle");
        let mut problem = self.clone();
        for (obstacle, seed) in problem.obstacles.iter_mut().zip(seeds) {
            obstacle.body = obstacle.body.with_seed(*seed)?;
        }
        Ok(problem)
    }
}
