//! The objective: the discrete cost `J = J_d + w_o J_o` (eq. (10)), its exact gradient, the
//! paper's finite differences, and the hard-constraint terms of the augmented Lagrangian, over a
//! [`crate::problem::PlanningProblem`]; the pose constraints of free boundary postures
//! ([`pose_goal`]). Uses the robot, the geometry and the path.

pub mod cost;
pub mod hard_constraints;
pub mod linearize;
pub mod far_pairs;
pub mod limit_instants;
pub mod pose_goal;
pub mod terms;
