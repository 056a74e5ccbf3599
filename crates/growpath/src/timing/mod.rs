//! The time law along a solved geometric path (the paper's future work, section 6): time-optimal
//! retiming under torque, velocity and acceleration limits, and with jerk limits. Uses the robot
//! and the path, not the optimisers.
//!
//! - [`retiming`]: TOPP-RA (Pham & Pham 2018);
//! - [`jerk_retiming`]: a smooth, jerk-limited time law (convex-concave procedure).

pub mod jerk_retiming;
pub mod retiming;
