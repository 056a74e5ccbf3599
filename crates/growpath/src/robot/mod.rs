//! The manipulator: the serial chain as data ([`model`], kept apart from the workspace buffers of
//! the algorithms, as Pinocchio keeps `Model` apart from `Data`), and the algorithms over it.
//! Uses [`crate::geometry::convex`] for the links' collision bodies, nothing above.
//!
//! - [`model`]: joints, links, mass properties, collision bodies; the paper's arm `park3r`;
//! - [`kinematics`]: forward kinematics (link frames);
//! - [`dynamics`]: inverse dynamics by recursive Newton-Euler, its derivatives and its adjoint;
//! - [`torque_bounds`]: enclosures of the joint torques and their time derivatives over a box of
//!   states (interval jets, [`interval`]), for the torque limits between samples;
//! - [`inverse_kinematics`]: joint positions that put a frame at a pose (damped least squares);
//! - [`lanes`]: the number type that runs two samples side by side in SIMD lanes.

pub mod dynamics;
pub mod interval;
pub mod inverse_kinematics;
pub mod kinematics;
pub mod lanes;
pub mod model;
pub mod torque_bounds;
