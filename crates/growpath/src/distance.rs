//! The Euclidean distance between two placed convex bodies, with certified bounds, by GJK
//! (Gilbert, Johnson & Keerthi 1988) on the same support mappings as the ray cast of `raycast`.
//!
//! With `K_core = (core A - p_A) ⊕ (p_B - core B)` and `Δ = p_B - p_A` (see `raycast`; a sphere's
//! or capsule's radius is left out of its core and summed into `rho`), `A - B = K_core ⊕
//! ball(rho) - Δ`, so `dist(A, B) = max(0, dist(Δ, K_core) - rho)`. Each GJK iteration has a point
//! `c` of `conv(simplex) ⊂ K_core` closest to `Δ` and, with `v = Δ - c`, the support point
//! `s = s_K(v)`: `|v|` bounds `dist(Δ, K_core)` from above, and the support plane `v·y = v·s`
//! puts `Δ` at distance `(v·Δ - v·s)/|v|` beyond `K_core`, a lower bound. The largest lower bound
//! minus `rho` is what the certificate of clearance uses.

use nalgebra::{Isometry3, Vector3};

use crate::convex::ConvexBody;
use crate::raycast::{closest, frames, Pair};

/// GJK stops when the bounds are this close, relative to the upper bound.
pub const RELATIVE_TOLERANCE: f64 = 1e-9;
/// Iteration cap (finite on polytopal cores; curved cores converge, and the bounds stay valid).
pub const MAX_ITERATIONS: usize = 100;

/// Certified bounds `lower <= dist(A, B) <= upper` (m); `lower <= 0` when the bodies may touch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Distance {
    pub lower: f64,
    pub upper: f64,
    /// Support-mapping evaluations (each one of A and one of B).
    pub iterations: usize,
}

/// The distance between `a` at `pose_a` and `b` at `pose_b` (see the module documentation).
pub fn distance(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> Distance {
    let (_, r, delta) = frames(a, pose_a, b, pose_b);
    let mut pair = Pair::new(a, b, r);
    let rho = a.margin() + b.margin();
    let scale = a.max_vertex_distance_from_seed() + b.max_vertex_distance_from_seed();
    let mut simplex = [Vector3::zeros(); 4];
    simplex[0] = pair.support(&delta);
    let mut len = 1;
    let mut c = simplex[0];
    let (mut lower, mut upper) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut iterations = 1;
    loop {
        let v = delta - c;
        let v_norm = v.norm();
        upper = upper.min(v_norm);
        if v_norm == 0.0 {
            lower = lower.max(0.0);
            break;
        }
        let s = pair.support(&v);
        iterations += 1;
        lower = lower.max(v.dot(&(delta - s)) / v_norm);
        if upper - lower <= RELATIVE_TOLERANCE * upper || iterations >= MAX_ITERATIONS || simplex[..len].iter().any(|q| (q - s).norm_squared() <= 1e-30 * scale * scale) {
            break;
        }
        simplex[len] = s;
        len += 1;
        let next = closest(&delta, &mut simplex, &mut len, scale);
        if (delta - next).norm() >= v_norm {
            break; // no progress in floating point
        }
        c = next;
    }
    Distance { lower: lower - rho, upper: (upper - rho).max(0.0), iterations }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Translation3, UnitQuaternion};

    fn cube(half: f64) -> ConvexBody {
        ConvexBody::cuboid(&Isometry3::identity(), &Vector3::new(half, half, half), Point3::origin())
    }

    #[test]
    fn boxes_apart_along_an_axis_and_across_an_edge() {
        let (a, b) = (cube(0.5), cube(0.5));
        let d = distance(&a, &Isometry3::identity(), &b, &Isometry3::translation(1.3, 0.2, -0.1));
        assert!((d.lower - 0.3).abs() < 1e-12 && (d.upper - 0.3).abs() < 1e-12, "{d:?}");
        // B turned 45 degrees about z, its edge towards A's face x = 0.5.
        let pose = Isometry3::from_parts(Translation3::new(1.5 + 0.5 * 2f64.sqrt(), 0.0, 0.0), UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4));
        let d = distance(&a, &Isometry3::identity(), &b, &pose);
        assert!((d.lower - 1.0).abs() < 1e-9 && (d.upper - 1.0).abs() < 1e-9, "{d:?}");
    }

    #[test]
    fn spheres_and_capsules_subtract_their_radii() {
        let s = ConvexBody::sphere(Point3::origin(), 0.2, Point3::origin()).unwrap();
        let c = ConvexBody::capsule(Point3::new(0.0, -1.0, 0.0), Point3::new(0.0, 1.0, 0.0), 0.1, Point3::origin()).unwrap();
        let d = distance(&s, &Isometry3::translation(0.0, 0.5, 0.0), &c, &Isometry3::translation(1.0, 0.0, 0.0));
        assert!((d.lower - 0.7).abs() < 1e-12 && (d.upper - 0.7).abs() < 1e-12, "{d:?}");
        let d = distance(&s, &Isometry3::identity(), &cube(0.5), &Isometry3::translation(1.0, 1.0, 0.0));
        let exact = 0.5 * 2f64.sqrt() - 0.2;
        assert!(d.lower <= exact + 1e-12 && (d.lower - exact).abs() < 1e-9, "{d:?} vs {exact}");
    }

    #[test]
    fn overlapping_bodies_have_no_positive_lower_bound() {
        let d = distance(&cube(0.5), &Isometry3::identity(), &cube(0.5), &Isometry3::translation(0.8, 0.1, 0.0));
        assert!(d.lower <= 0.0 && d.upper < 1e-12, "{d:?}");
    }
}
