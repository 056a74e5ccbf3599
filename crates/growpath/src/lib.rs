//! growpath: the optimal geometric path of a manipulator amid obstacles, with the arm's dynamics in
//! the cost, after J. Park, "Global Search for Optimal Geometric Path amid Obstacles Considering
//! Manipulator Dynamics" (KSPE, c. 1997).
//!
//! One folder per layer, each using only the layers listed before it (see ARCHITECTURE.md):
//! - [`geometry`]: convex bodies, the growth function and penetration growth distance, the
//!   Euclidean distance;
//! - [`robot`]: the serial chain, forward kinematics, inverse dynamics (recursive Newton-Euler);
//! - [`path`]: quintic B-spline joint paths (eqs. (4)-(9));
//! - [`problem`]: one planning problem as data (robot, obstacles, motion, limits, constraints);
//! - [`objective`]: the cost `J = J_d + w_o J_o` (eq. (10)) and its gradient;
//! - [`optimize`]: BFGS (stop rule (11)), the penalty loop (12), the augmented Lagrangian;
//! - [`search`]: the global search over seed-point combinations, certified clearance;
//! - [`timing`]: time-optimal and jerk-limited retiming of a solved path.

pub mod geometry;
pub mod objective;
pub mod optimize;
pub mod path;
pub mod problem;
pub mod robot;
pub mod search;
pub mod timing;
