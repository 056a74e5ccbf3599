//! Growth distance between convex bodies (Gilbert & Ong 1994; Park 1997, section 2).
//!
//! `sigma*(A, B) = min { sigma : A(sigma) ∩ B(sigma) ≠ ∅ }`, each body grown about its own seed
//! point; `sigma* < 1` exactly when the bodies overlap. The penetration growth distance is
//! `D^P = (d_A + d_B) max(0, 1 - sigma*)` (the avoidance constraint (3) asks `sum D^P^2 = 0`).

use nalgebra::{Isometry3, Vector3};

use crate::convex::ConvexBody;

/// Derivative of a scalar with respect to the pose of a body, as the pairing with a world-frame
/// twist: moving the body with angular velocity `w` and origin velocity `v` (a world point `x`
/// of the body then moves at `v + w × x`) changes the scalar at rate `angular·w + linear·v`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PoseGradient {
    pub angular: Vector3<f64>,
    pub linear: Vector3<f64>,
}

/// The growth function with its derivatives with respect to the poses of both bodies.
#[derive(Clone, Copy, Debug)]
pub struct Growth {
    pub sigma: f64,
    pub grad_a: PoseGradient,
    pub grad_b: PoseGradient,
}

/// `sigma*` of bodies `a` and `b` placed in the world by `pose_a` and `pose_b`.
pub fn growth_function(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> f64 {
    let _ = (a, pose_a, b, pose_b);
    todo!()
}

/// `sigma*` with its gradient with respect to both poses.
pub fn growth_function_with_gradient(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> Growth {
    let _ = (a, pose_a, b, pose_b);
    todo!()
}

/// The penetration growth distance `D^P = (d_A + d_B) max(0, 1 - sigma*)`.
pub fn penetration_growth_distance(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> f64 {
    let sigma = growth_function(a, pose_a, b, pose_b);
    (a.half_diameter() + b.half_diameter()) * (1.0 - sigma).max(0.0)
}
