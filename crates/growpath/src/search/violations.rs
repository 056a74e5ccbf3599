//! How far a path that failed is from clear, in numbers that an independent checker can
//! confirm: the signed Euclidean distance of a body pair at an instant (the distance where the
//! bodies are apart, minus the penetration depth where they overlap), bounded from below and above.
//!
//! The penetration depth is the length of the least translation that separates the bodies.
//! Two bounds are used:
//! - *The growth function.* With `sigma* < 1` the grown bodies `A(sigma*)`, `B(sigma*)` touch, and
//!   `A(sigma*) ⊕ ball((1 - sigma*) r_A) ⊆ A ⊆ A(sigma*) ⊕ ball((1 - sigma*) R_A)` (`r_A`, `R_A`
//!   the radii of a ball about the seed inside `A` and of one containing it), so the depth lies in
//!   `[(1 - sigma*)(r_A + r_B), (1 - sigma*)(R_A + R_B)]`: touching sets cannot be pulled apart by
//!   less than the sum of their inflations, and the touching plane separates the inflated ones.
//! - *Separating axes.* The overlap of the two bodies' projections on any axis is a translation
//!   that separates them (an upper bound); over the face normals of both bodies and the cross
//!   products of their edge directions, the smallest is the depth itself for two polytopes
//!   (the faces of their Minkowski difference have these normals).

use nalgebra::{Isometry3, Unit, Vector3};

use crate::geometry::convex::ConvexBody;
use crate::geometry::distance::distance;
use crate::geometry::growth::growth_function;
use crate::problem::PlanningProblem;
use crate::robot::kinematics::{forward_kinematics, KinematicsData};
use crate::search::admissible::bodies;

/// Bounds `(lower, upper)` on the signed distance (m) of body pair `pair` (index into
/// `problem.body_pairs()`) on the path `free` at instant `t` (s).
pub fn pair_signed_distance(problem: &PlanningProblem, free: &[f64], pair: usize, t: f64) -> (f64, f64) {
    let space = problem.space();
    let full = space.expand(free, &problem.start, &problem.goal);
    let s = (t * space.beta()).clamp(0.0, space.knot_intervals() as f64);
    let q: Vec<f64> = full.row_iter().map(|row| space.evaluate_row(&row.iter().cloned().collect::<Vec<_>>(), s)[0]).collect();
    let mut kinematics = KinematicsData::new(&problem.model);
    forward_kinematics(&problem.model, &mut kinematics, &q);
    let (a, pose_a, b, pose_b) = bodies(problem, &kinematics, &problem.body_pairs()[pair]);
    signed_distance(a, &pose_a, b, &pose_b)
}

/// Bounds `(lower, upper)` on the signed distance (m) of two placed bodies (module documentation).
pub fn signed_distance(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> (f64, f64) {
    let apart = distance(a, pose_a, b, pose_b);
    if apart.lower > 0.0 {
        return (apart.lower, apart.upper);
    }
    let sigma = growth_function(a, pose_a, b, pose_b);
    if sigma >= 1.0 {
        // Touching: the distance is 0 or a little more.
        return (apart.lower.max(0.0), apart.upper.max(0.0));
    }
    let shrink = 1.0 - sigma;
    let mut deepest = shrink * (a.max_vertex_distance_from_seed() + b.max_vertex_distance_from_seed());
    let mut least = shrink * (a.inner_radius + b.inner_radius);
    if let Some(overlap) = least_axis_overlap(a, pose_a, b, pose_b) {
        deepest = deepest.min(overlap);
        if a.is_polytope() && b.is_polytope() {
            least = overlap;
        }
    }
    (-deepest, -least.min(deepest))
}

/// `max_x n·x` over a placed body (`n` in the world frame).
fn support(body: &ConvexBody, pose: &Isometry3<f64>, n: &Vector3<f64>) -> f64 {
    n.dot(&(pose * body.seed()).coords) + body.support_value_rel(&pose.rotation.inverse_transform_vector(n))
}

/// The smallest overlap of the bodies' projections over the candidate axes (face normals, edge
/// cross products), None without any (two curved bodies).
fn least_axis_overlap(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> Option<f64> {
    let world = |pose: &Isometry3<f64>, v: &Unit<Vector3<f64>>| pose.rotation * v.into_inner();
    let mut axes: Vec<Vector3<f64>> = a.face_normals().iter().map(|n| world(pose_a, n)).chain(b.face_normals().iter().map(|n| world(pose_b, n))).collect();
    for ea in a.edge_directions() {
        for eb in b.edge_directions() {
            let n = world(pose_a, ea).cross(&world(pose_b, eb));
            if n.norm() > 1e-9 {
                axes.push(n.normalize());
            }
        }
    }
    let overlap = |n: &Vector3<f64>| (support(a, pose_a, n) + support(b, pose_b, &-n)).min(support(a, pose_a, &-n) + support(b, pose_b, n));
    axes.iter().map(overlap).reduce(f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    fn cube(half: f64) -> ConvexBody {
        ConvexBody::cuboid(&Isometry3::identity(), &Vector3::new(half, half, half), Point3::origin())
    }

    #[test]
    fn two_overlapping_boxes_have_their_depth_exactly() {
        // Unit half-extent cubes 1.7 apart along x, 0.2 along y: they overlap 0.3 in x, 1.8 in y.
        let (a, b) = (cube(1.0), cube(1.0));
        let (lower, upper) = signed_distance(&a, &Isometry3::identity(), &b, &Isometry3::translation(1.7, 0.2, 0.0));
        assert!((lower + 0.3).abs() < 1e-12 && (upper + 0.3).abs() < 1e-12, "{lower} {upper}");
    }

    #[test]
    fn a_sphere_in_a_box_is_bracketed() {
        // A sphere of radius 0.5 centred 0.8 inside a face of a unit half-extent cube: depth 1.3.
        let a = cube(1.0);
        let b = ConvexBody::sphere(Point3::origin(), 0.5, Point3::origin()).unwrap();
        let (lower, upper) = signed_distance(&a, &Isometry3::identity(), &b, &Isometry3::translation(0.2, 0.0, 0.0));
        assert!(lower <= -1.3 + 1e-12 && -1.3 - 1e-12 <= upper && upper < 0.0, "{lower} {upper}");
        assert!((upper + 1.3).abs() < 1e-12, "the face normal is the separating axis: {upper}");
    }

    #[test]
    fn apart_bodies_have_their_distance() {
        let (lower, upper) = signed_distance(&cube(1.0), &Isometry3::identity(), &cube(1.0), &Isometry3::translation(2.5, 0.0, 0.0));
        assert!((lower - 0.5).abs() < 1e-9 && (upper - 0.5).abs() < 1e-9, "{lower} {upper}");
    }
}
