//! The optimisers of one path: BFGS with the stop rule (11) over a line search, the paper's
//! penalty loop (12), and the augmented Lagrangian of the hard constraints. Uses the objective.
//!
//! - [`line_search`], [`bfgs`]: minimisation of any [`bfgs::Objective`];
//! - [`solution`]: method, settings and the solution with its diagnostics;
//! - [`penalty`]: the penalty loop (12);
//! - [`augmented`]: hard limits and a clearance margin by an augmented Lagrangian;
//! - [`qp`]: the SQP's convex subproblem (l1 rows, box trust region) by a dual active-set method;
//! - [`sqp`]: the same constraints by trust-region sequential quadratic programming (TrajOpt's method);
//! - [`local_solve`]: one local optimum of a problem: the penalty loop, then in the constrained
//!   mode the augmented Lagrangian from its optimum.

pub mod augmented;
pub mod bfgs;
pub mod line_search;
pub mod local_solve;
pub mod penalty;
pub mod qp;
pub mod solution;
pub mod sqp;
