//! The joint path: uniform quintic B-splines with the boundary conditions eliminated (Park 1997,
//! eqs. (4)-(9)). Uses nothing else of the crate.

pub mod spline;
