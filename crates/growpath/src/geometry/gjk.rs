//! The machinery GJK-type algorithms share (Gilbert, Johnson & Keerthi 1988): the support
//! mapping of the Minkowski difference `K = (A - p_A) ⊕ (p_B - B)` of a pair in A's local frame,
//! and Johnson's sub-algorithm (the closest point of a simplex of 1 to 4 support points).
//! Used by the growth function's ray cast ([`crate::geometry::growth::raycast`]) and by the
//! Euclidean distance ([`crate::geometry::distance`]).

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::geometry::convex::ConvexBody;

/// A pair of bodies in A's local frame, with the support mapping of their Minkowski difference.
pub(crate) struct Pair<'a> {
    pub(crate) a: &'a ConvexBody,
    pub(crate) b: &'a ConvexBody,
    /// B's local frame to A's: `x_A = r x_B + t`.
    pub(crate) r: Matrix3<f64>,
    pub(crate) rt: Matrix3<f64>,
    /// Hill-climbing start vertices of the support maps (polytopes).
    pub(crate) hint_a: u32,
    pub(crate) hint_b: u32,
}

impl<'a> Pair<'a> {
    /// The pair with B's frame mapped into A's by `r` (see [`frames`]).
    pub(crate) fn new(a: &'a ConvexBody, b: &'a ConvexBody, r: Matrix3<f64>) -> Self {
        Pair { a, b, r, rt: r.transpose(), hint_a: 0, hint_b: 0 }
    }
    /// The two parts `(u_A, r u_B)` of the support point `u_A - r u_B` of `K_core` (A's frame,
    /// relative to the seeds).
    pub(crate) fn support_parts(&mut self, m: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let ua = self.a.core_support_rel(m, &mut self.hint_a);
        let ub = self.b.core_support_rel(&-(self.rt * m), &mut self.hint_b);
        (ua, self.r * ub)
    }
    /// Support point of `K_core = (core A - p_A) ⊕ (p_B - core B)`.
    #[inline(always)]
    pub(crate) fn support(&mut self, m: &Vector3<f64>) -> Vector3<f64> {
        let ua = self.a.core_support_rel(m, &mut self.hint_a);
        let ub = self.b.core_support_rel(&-(self.rt * m), &mut self.hint_b);
        ua - self.r * ub
    }
    /// Support point of `K = K_core ⊕ ball(rho)`.
    #[inline(always)]
    pub(crate) fn full_support(&mut self, m: &Vector3<f64>, rho: f64) -> Vector3<f64> {
        self.support(m) + m * (rho / m.norm())
    }
}

/// Closest point of a simplex (1 to 4 points) to `x`; the simplex is reduced to the smallest
/// face that holds it. Returns the point.
pub(crate) fn closest(x: &Vector3<f64>, s: &mut [Vector3<f64>; 4], len: &mut usize, scale: f64) -> Vector3<f64> {
    match *len {
        1 => s[0],
        2 => closest_segment(x, s, len),
        3 => closest_triangle(x, s, len),
        _ => {
            let (a, b, c, d) = (s[0], s[1], s[2], s[3]);
            let vol = (b - a).cross(&(c - a)).dot(&(d - a));
            let faces = [[0, 1, 2, 3], [0, 1, 3, 2], [0, 2, 3, 1], [1, 2, 3, 0]];
            let mut outside = [true; 4];
            if vol.abs() > 1e-13 * scale * scale * scale {
                let mut inside = true;
                for (k, f) in faces.iter().enumerate() {
                    let n = (s[f[1]] - s[f[0]]).cross(&(s[f[2]] - s[f[0]]));
                    let side_x = n.dot(&(x - s[f[0]]));
                    let side_d = n.dot(&(s[f[3]] - s[f[0]]));
                    outside[k] = side_x * side_d <= 0.0;
                    inside &= !outside[k];
                }
                if inside {
                    return *x;
                }
            }
            let mut best = (f64::INFINITY, Vector3::zeros(), [Vector3::zeros(); 4], 0);
            for (k, f) in faces.iter().enumerate() {
                if !outside[k] {
                    continue;
                }
                let mut t = [s[f[0]], s[f[1]], s[f[2]], Vector3::zeros()];
                let mut l = 3;
                let c = closest_triangle(x, &mut t, &mut l);
                let d = (x - c).norm_squared();
                if d < best.0 {
                    best = (d, c, t, l);
                }
            }
            *s = best.2;
            *len = best.3;
            best.1
        }
    }
}

fn closest_segment(x: &Vector3<f64>, s: &mut [Vector3<f64>; 4], len: &mut usize) -> Vector3<f64> {
    let (a, b) = (s[0], s[1]);
    let e = b - a;
    let l2 = e.norm_squared();
    let t = if l2 > 0.0 { (x - a).dot(&e) / l2 } else { 0.0 };
    if t <= 0.0 {
        *len = 1;
        a
    } else if t >= 1.0 {
        s[0] = b;
        *len = 1;
        b
    } else {
        a + e * t
    }
}

/// Ericson, Real-Time Collision Detection, 5.1.5, with the reduced simplex.
fn closest_triangle(x: &Vector3<f64>, s: &mut [Vector3<f64>; 4], len: &mut usize) -> Vector3<f64> {
    let (a, b, c) = (s[0], s[1], s[2]);
    let (ab, ac, ap) = (b - a, c - a, x - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        *len = 1;
        return a;
    }
    let bp = x - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        s[0] = b;
        *len = 1;
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        *len = 2;
        return a + ab * v;
    }
    let cp = x - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        s[0] = c;
        *len = 1;
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        s[1] = c;
        *len = 2;
        return a + ac * w;
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        s[0] = b;
        s[1] = c;
        *len = 2;
        return b + (c - b) * w;
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    *len = 3;
    a + ab * v + ac * w
}

/// A's rotation, B's frame in A's (`x_A = r x_B + t`) and `Δ = p_B - p_A` in A's frame.
pub(crate) fn frames(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> (Matrix3<f64>, Matrix3<f64>, Vector3<f64>) {
    let ra: Matrix3<f64> = *pose_a.rotation.to_rotation_matrix().matrix();
    let rb: Matrix3<f64> = *pose_b.rotation.to_rotation_matrix().matrix();
    let rat = ra.transpose();
    let r = rat * rb;
    let t = rat * (pose_b.translation.vector - pose_a.translation.vector);
    let delta = r * b.seed().coords + t - a.seed().coords;
    (ra, r, delta)
}
