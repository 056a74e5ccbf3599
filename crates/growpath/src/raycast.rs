//! The growth function of any two support-mapped convex bodies, by a GJK ray cast
//! (G. van den Bergen, "Ray casting against general convex objects with application to
//! continuous collision detection", 2004).
//!
//! # What is computed
//! `sigma*` is the gauge of `K = (A - p_A) ⊕ (p_B - B)` at `Δ = p_B - p_A` (PAPER.md, section 2):
//! `sigma* = 1/t*`, `t*` the largest `t` with `tΔ ∈ K`, where the ray from the origin (inside `K`,
//! since both seeds are interior) along `Δ` leaves `K`. `K` is only used through its support
//! mapping `s_K(m) = s_A(m) - p_A + p_B - s_B(-m)`. All work is done in A's local frame.
//!
//! # Algorithm
//! The ray is cast from outside, from `x = tΔ` back towards the origin, starting at
//! `t_0 = h_K(Δ)/|Δ|^2` (the support plane of `K` orthogonal to `Δ`: `t_0 ≥ t*`). Each iteration
//! takes `v = x - c`, `c` the point of the current simplex (at most 4 support points of `K`, so
//! `conv ⊂ K`) closest to `x`, and the support point `p = s_K(v)`. If `v·(x - p) > 0` the plane
//! `v·y = h_K(v)` separates `x` from `K`, and `x` advances to where the ray crosses it,
//! `t = h_K(v) / (v·Δ)`; `p` joins the simplex, which Johnson's sub-algorithm (closest point on a
//! point, segment, triangle or tetrahedron) reduces to the smallest face holding `c`.
//!
//! # Stopping rule and the bound it certifies
//! Every step is conservative, so `sigma_lo = 1/t` is a lower bound of `sigma*` (each `t` is the
//! crossing of a support plane, `t ≥ t*`; indeed `sigma_lo = v·Δ / h_K(v)`, the closed form's ratio
//! for direction `v`). Upper bounds come from points of `K` on the ray: if the ray passes through
//! the simplex's triangle (barycentric coordinates ≥ 0) at `t_tri Δ`, or `x` lies in its
//! tetrahedron, then `t* ≥ t_tri` (resp. `t`); otherwise `c ∈ K` at distance `|v|` from `x` and
//! the ball of radius `r_in = r_in,A + r_in,B` about the origin (inside `K`: the in-radii of the
//! bodies about their seeds) give `t* ≥ t r_in/(r_in + |v|)`. The loop stops when the certified
//! interval `[sigma_lo, sigma_hi]` satisfies `sigma_hi - sigma_lo ≤ 1e-12 sigma_lo`
//! ([`RELATIVE_TOLERANCE`]), or when no progress is possible in floating point (the new support
//! point is already in the simplex, or `|v|` stopped decreasing), or after [`MAX_ITERATIONS`];
//! [`RayCast`] reports the interval either way. The value returned is `sigma_lo`.
//!
//! For polytope parts of `K` the iteration ends in finitely many steps with the ray through a
//! facet's triangle (interval width at rounding level); on curved parts it converges
//! superlinearly and both bounds are of second order in the simplex's size.
//!
//! # Gradient
//! With `n` the supporting normal of `K` at the exit point (the final triangle's normal when the
//! ray passes through it, else the last `v`) and `u_A`, `u_B` the support points of the bodies
//! (relative to their seeds), `sigma* = n·Δ / n·(u_A - u_B)` and the derivative is the closed
//! form's (see `growth`): `dsigma = [dn·g + n·dΔ - sigma n·dw] / D` with `g = Δ - sigma w`. `g`
//! lies in the face of `K` through the exit point, spanned by the tangents `e_i` of the bodies'
//! support faces (faces or edges of polytopes, the side line
//! of a capsule); since `n ⊥ e_i` with `e_i` fixed to its body, `dn·e_i = ω·(n × e_i)`, and writing
//! `g = Σ α_i e_i` gives `dn·g`. Where both support sets are points (curved parts) `g = 0`.

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::convex::ConvexBody;
use crate::growth::{Growth, PoseGradient};

/// The certified relative width `(sigma_hi - sigma_lo) / sigma_lo` at which the ray cast stops.
pub const RELATIVE_TOLERANCE: f64 = 1e-12;
/// Iteration cap of the ray cast.
pub const MAX_ITERATIONS: usize = 200;
/// Ray-cast iterations after which a simplex that the ray does not pass through hands over to
/// the Newton polish (a curved part of `K`).
const CURVED_SWITCH: usize = 64;
/// Newton steps on the normal after the ray cast stalls (curved parts).
const NEWTON_STEPS: usize = 8;
/// Relative tolerance for "the support set of a body in direction n is a face / an edge".
const FACE_TOL: f64 = 1e-9;

/// The result of a ray cast: `sigma*` in `[sigma, sigma_upper]`.
#[derive(Clone, Copy, Debug)]
pub struct RayCast {
    /// `sigma_lo`, a lower bound of `sigma*` and the value returned as `sigma*`.
    pub sigma: f64,
    /// A certified upper bound of `sigma*`.
    pub sigma_upper: f64,
    /// Supporting normal of `K` at the exit point (unit, world frame).
    pub normal: Vector3<f64>,
    /// Support-mapping evaluations of `K` (each is one of A and one of B).
    pub iterations: usize,
    /// Whether `sigma_upper - sigma ≤ RELATIVE_TOLERANCE sigma`.
    pub converged: bool,
}

pub(crate) struct Pair<'a> {
    a: &'a ConvexBody,
    b: &'a ConvexBody,
    /// B's local frame to A's: `x_A = r x_B + t`.
    r: Matrix3<f64>,
    rt: Matrix3<f64>,
    hint_a: u32,
    hint_b: u32,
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
    fn full_support(&mut self, m: &Vector3<f64>, rho: f64) -> Vector3<f64> {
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

/// Where the line `tΔ` crosses the triangle, if it does at a point with barycentric coordinates
/// all ≥ 0 (computed): `(t, unit normal oriented along Δ)`.
fn ray_through_triangle(delta: &Vector3<f64>, s: &[Vector3<f64>; 4]) -> Option<(f64, Vector3<f64>)> {
    let (a, b, c) = (s[0], s[1], s[2]);
    let mut n = (b - a).cross(&(c - a));
    let nd = n.dot(delta);
    if nd == 0.0 || !nd.is_finite() {
        return None;
    }
    if nd < 0.0 {
        n = -n;
    }
    // Signs of the triple products: the ray from the origin along Δ passes inside the edges.
    let s1 = delta.dot(&a.cross(&b));
    let s2 = delta.dot(&b.cross(&c));
    let s3 = delta.dot(&c.cross(&a));
    if !((s1 >= 0.0 && s2 >= 0.0 && s3 >= 0.0) || (s1 <= 0.0 && s2 <= 0.0 && s3 <= 0.0)) {
        return None;
    }
    let t = n.dot(&a) / n.dot(delta);
    (t > 0.0).then(|| (t, n.normalize()))
}

/// The ray cast for bodies in A's local frame; `delta = p_B - p_A` there.
fn cast(pair: &mut Pair<'_>, delta: &Vector3<f64>) -> (RayCast, Vector3<f64>) {
    let d2 = delta.norm_squared();
    let zero = RayCast { sigma: 0.0, sigma_upper: 0.0, normal: Vector3::zeros(), iterations: 0, converged: true };
    if d2 == 0.0 {
        return (zero, Vector3::zeros());
    }
    let r_in = pair.a.inner_radius + pair.b.inner_radius;
    // K = K_core ⊕ ball(rho): spheres and capsules enter as their centre / segment (finite
    // convergence on a polytopal core), their radii as the margin rho.
    let rho = pair.a.margin() + pair.b.margin();
    let scale = pair.a.max_vertex_distance_from_seed() + pair.b.max_vertex_distance_from_seed();
    let mut s = [Vector3::zeros(); 4];
    s[0] = pair.support(delta);
    let mut len = 1;
    let mut t = (delta.dot(&s[0]) + rho * d2.sqrt()) / d2;
    let mut x = delta * t;
    let mut normal = *delta;
    let mut v = x - s[0];
    let mut sigma_hi = f64::INFINITY;
    let mut iterations = 1;
    let mut converged = false;
    let mut last_vv = f64::INFINITY;
    loop {
        let vv = v.norm_squared();
        // Upper bounds: a point of K on the ray.
        let mut through = None;
        if rho == 0.0 && len == 3 {
            if let Some((tt, n)) = ray_through_triangle(delta, &s) {
                sigma_hi = sigma_hi.min(1.0 / tt);
                through = Some(n);
            }
        }
        // x lies within |v| of conv(simplex) ⊂ K_core, so within max(0, |v| - rho) of K.
        let excess = (vv.sqrt() - rho).max(0.0);
        sigma_hi = sigma_hi.min((1.0 / t) * (1.0 + excess / r_in));
        if sigma_hi - 1.0 / t <= RELATIVE_TOLERANCE / t {
            converged = true;
            if let Some(n) = through {
                normal = n;
            }
            break;
        }
        if iterations >= MAX_ITERATIONS || vv >= last_vv || (through.is_none() && iterations >= CURVED_SWITCH) {
            break;
        }
        last_vv = vv;
        // The search direction: the normal of the simplex's triangle when the ray passes
        // through it (a portal refinement step, Snethen's MPR; finite on polytopes), else `v`.
        let dir = through.unwrap_or(v);
        let p = pair.support(&dir);
        iterations += 1;
        let dn = dir.norm();
        let vp = dir.dot(&p) + rho * dn;
        let vd = dir.dot(delta);
        let mut advanced = false;
        if dir.dot(&(x - p)) > rho * dn && vd > 0.0 {
            let t_new = vp / vd;
            if t_new < t {
                t = t_new;
                x = delta * t;
                normal = dir;
                last_vv = f64::INFINITY;
                advanced = true;
            }
        }
        if s[..len].iter().any(|q| (q - p).norm_squared() <= 1e-30 * scale * scale) {
            if !advanced {
                break; // no advance and nothing new: no progress possible
            }
        } else {
            s[len] = p;
            len += 1;
        }
        let c = closest(&x, &mut s, &mut len, scale);
        v = x - c;
    }
    let mut sigma = 1.0 / t;
    let mut normal = normal.normalize();
    if !converged {
        // Curved parts: Newton on the normal. At the solution the support point s_K(n) lies on
        // the ray; solve for the two components of s_K(n) off the ray with a finite-difference
        // Jacobian of the support mapping. Every n gives the lower bound ratio(n); the support
        // point p at distance δ from the ray point on its support plane gives
        // sigma* ≤ ratio(n) (1 + δ / r_in), as above.
        let dh = delta.normalize();
        let (e1, e2) = {
            let helper = if dh.x.abs() < 0.6 { Vector3::x() } else { Vector3::y() };
            let e1 = dh.cross(&helper).normalize();
            (e1, dh.cross(&e1))
        };
        let off = |p: &Vector3<f64>| nalgebra::Vector2::new(e1.dot(p), e2.dot(p));
        let mut n = if normal.dot(delta) > 0.0 { normal } else { dh };
        for _ in 0..NEWTON_STEPS {
            let p = pair.full_support(&n, rho);
            iterations += 1;
            let ratio = n.dot(delta) / n.dot(&p);
            if ratio > sigma {
                sigma = ratio;
                normal = n;
            }
            let xr = delta * (1.0 / ratio);
            sigma_hi = sigma_hi.min(ratio * (1.0 + (xr - p).norm() / r_in));
            if sigma_hi - sigma <= RELATIVE_TOLERANCE * sigma {
                converged = true;
                break;
            }
            // Tangent basis of the unit sphere at n, and the Jacobian of off(s_K) there.
            let (t1, t2) = {
                let helper = if n.x.abs() < 0.6 { Vector3::x() } else { Vector3::y() };
                let t1 = n.cross(&helper).normalize();
                (t1, n.cross(&t1))
            };
            let h = 1e-7;
            let f0 = off(&p);
            let j1 = (off(&pair.full_support(&(n + t1 * h), rho)) - f0) / h;
            let j2 = (off(&pair.full_support(&(n + t2 * h), rho)) - f0) / h;
            iterations += 2;
            let jac = nalgebra::Matrix2::from_columns(&[j1, j2]);
            let Some(step) = jac.lu().solve(&(-f0)) else { break };
            if !(step.norm() < 0.5) {
                break;
            }
            n = (n + t1 * step.x + t2 * step.y).normalize();
        }
    }
    (RayCast { sigma, sigma_upper: sigma_hi.max(sigma), normal, iterations, converged }, x)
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

/// `sigma*` of any two bodies by the ray cast, with its certified interval.
pub fn ray_cast(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> RayCast {
    let (ra, r, delta) = frames(a, pose_a, b, pose_b);
    let mut pair = Pair { a, b, r, rt: r.transpose(), hint_a: 0, hint_b: 0 };
    let (mut rc, _) = cast(&mut pair, &delta);
    rc.normal = ra * rc.normal;
    rc
}

/// `sigma*` with its gradient with respect to both poses, by the ray cast.
pub fn ray_cast_with_gradient(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> Growth {
    let (ra, r, delta_local) = frames(a, pose_a, b, pose_b);
    let mut pair = Pair { a, b, r, rt: r.transpose(), hint_a: 0, hint_b: 0 };
    let (rc, _) = cast(&mut pair, &delta_local);
    let sigma = rc.sigma;
    if sigma == 0.0 {
        return Growth { sigma, grad_a: PoseGradient::default(), grad_b: PoseGradient::default() };
    }
    let rb: Matrix3<f64> = *pose_b.rotation.to_rotation_matrix().matrix();
    let n_local = rc.normal;
    let n = ra * n_local;
    let nb_local = rb.transpose() * n;
    let ua = ra * a.support_rel(&n_local, &mut pair.hint_a);
    let ub = rb * b.support_rel(&-nb_local, &mut pair.hint_b);
    let pa = pose_a * a.seed();
    let pb = pose_b * b.seed();
    let delta = pb - pa;
    let w = ua - ub;
    let d = n.dot(&w);
    let g = delta - w * sigma;
    let mut ang_a = -pa.coords.cross(&n) - ua.cross(&n) * sigma;
    let mut ang_b = pb.coords.cross(&n) + ub.cross(&n) * sigma;
    // dn·g: g in the span of the support faces' tangents (world frame, tagged by body).
    let ta: Vec<Vector3<f64>> = a.support_face_tangents(&n_local, FACE_TOL).into_iter().map(|e| ra * e).collect();
    let tb: Vec<Vector3<f64>> = b.support_face_tangents(&-nb_local, FACE_TOL).into_iter().map(|e| rb * e).collect();
    let mut basis: Vec<(Vector3<f64>, bool)> = Vec::new();
    let (first, second, first_is_a) = if tb.len() > ta.len() { (&tb, &ta, false) } else { (&ta, &tb, true) };
    for (list, is_a) in [(first, first_is_a), (second, !first_is_a)] {
        for e in list {
            if basis.len() == 2 {
                break;
            }
            let independent = match basis.as_slice() {
                [] => true,
                [(f, _)] => e.cross(f).norm() > 1e-6,
                _ => false,
            };
            if independent {
                basis.push((*e, is_a));
            }
        }
    }
    let alpha: Vec<f64> = match basis.as_slice() {
        [] => Vec::new(),
        [(e, _)] => vec![e.dot(&g) / e.norm_squared()],
        [(e1, _), (e2, _)] => {
            let (g11, g12, g22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
            let (b1, b2) = (e1.dot(&g), e2.dot(&g));
            let det = g11 * g22 - g12 * g12;
            vec![(g22 * b1 - g12 * b2) / det, (g11 * b2 - g12 * b1) / det]
        }
        _ => unreachable!(),
    };
    for ((e, is_a), al) in basis.iter().zip(&alpha) {
        if *is_a {
            ang_a += n.cross(e) * *al;
        } else {
            ang_b += n.cross(e) * *al;
        }
    }
    let inv = 1.0 / d;
    Growth { sigma, grad_a: PoseGradient { angular: ang_a * inv, linear: -n * inv }, grad_b: PoseGradient { angular: ang_b * inv, linear: n * inv } }
}
