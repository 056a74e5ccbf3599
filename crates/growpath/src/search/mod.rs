//! The global search and what it proves: every seed-point combination solved in parallel and the
//! local optima ranked (Park 1997, section 5), and a certificate of clearance over the whole
//! motion. Uses the optimisers and everything below them.
//!
//! - [`global_search`]: the combinations on all cores (rayon), deterministic;
//! - [`certify`]: certified clearance over all of `[0, T]`, not only at the samples.

pub mod certify;
pub mod global_search;
