//! growpath: the optimal geometric path of a manipulator amid obstacles, with the arm's dynamics in
//! the cost, after J. Park, "Global Search for Optimal Geometric Path amid Obstacles Considering
//! Manipulator Dynamics" (KSPE, c. 1997).
//!
//! The modules follow the paper's concepts, from the robot to the global search:
//! - [`model`]: the serial chain (joints, links, mass properties, collision bodies);
//! - [`kinematics`] and [`dynamics`]: forward kinematics, inverse dynamics (recursive Newton-Euler) and its derivatives,
//!   for one sample or, with the number type of [`lanes`], two side by side;
//! - [`convex`], [`growth`] and [`raycast`]: convex bodies (polytopes, spheres, capsules, cylinders, support maps) with seed points,
//!   growth function (closed form and GJK ray cast) and penetration growth distance;
//! - [`spline`]: quintic B-spline joint paths with the boundary conditions eliminated (eqs. (4)-(9));
//! - [`cost`]: the discrete objective `J = J_d + w_o J_o` (eq. (10)) and its gradient;
//! - [`line_search`], [`bfgs`] and [`penalty`]: the optimiser (BFGS, stop rule (11), penalty loop (12));
//! - [`augmented`]: hard limits and a clearance margin by an augmented Lagrangian over BFGS;
//! - [`distance`]: the Euclidean distance between convex bodies with certified bounds (GJK);
//! - [`certify`]: certified clearance over the whole motion, not only at the samples;
//! - [`global_search`]: solving every seed-point combination and ranking the local optima.

pub mod augmented;
pub mod bfgs;
pub mod certify;
pub mod convex;
pub mod cost;
pub mod distance;
pub mod dynamics;
pub mod global_search;
pub mod jerk_retiming;
pub mod growth;
pub mod kinematics;
pub mod lanes;
pub mod line_search;
pub mod model;
pub mod penalty;
pub mod problem;
pub mod raycast;
pub mod retiming;
pub mod spline;
