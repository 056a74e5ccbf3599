//! Geometry: convex bodies with seed points and the distances between two of them (Park 1997,
//! section 2). Uses nothing else of the crate.
//!
//! - [`frame`]: placements (rotation-matrix frames and quaternion poses);
//! - [`convex`]: bodies (polytopes, boxes, spheres, capsules, cylinders, support maps) and seeds;
//! - [`growth`]: the growth function `sigma*` and the penetration growth distance `D^P`, by the
//!   closed form ([`growth::closed_form`]) or the GJK ray cast ([`growth::raycast`]);
//! - [`gjk`]: the support mapping of a pair's Minkowski difference and Johnson's sub-algorithm,
//!   shared by the ray cast and [`distance`];
//! - [`distance`]: the Euclidean distance with certified bounds (GJK).

pub mod convex;
pub mod distance;
pub mod frame;
pub mod gjk;
pub mod growth;
