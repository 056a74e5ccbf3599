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
//! # Polish on curved patches
//! Where `K` is curved in one direction only (a cylinder's rim ⊕ a polytope edge, its side ⊕ a
//! vertex) or its support mapping has a rank-deficient Jacobian (rim ⊕ rim), the iteration stalls
//! before the tolerance. Every body but a custom one is `core ⊕ curved` (core: polytope, segment
//! or point; curved: nothing, a ball, or a disc: `convex::Curved`), so `h_K(n) = h_core(n) + Σ h_curved(n)`.
//! At the exit normal the face of `K_core` is spanned by a few core points (a vertex, an edge, a
//! face); with that structure guessed from the ray cast's normal, `1/sigma* = min h_K(n)` over
//! `n·Δ = 1` becomes the smooth convex problem `min c·n + Σ h_curved(n)` over `n·Δ = 1`, `n ⊥` the
//! face's tangents (a fixed normal when they span a plane, which includes a disc seen along its
//! axis), solved by Newton's method with the closed-form Hessians of `r|n|` and `r|n - (n·a)a|`
//! (`polish`). The result is certified like every other step: `ratio(n)` is a lower bound, and
//! the hull of the points of `K` spanning its face at `n` (core face points ⊕ curved support
//! points), at distance `δ` from the ray point, gives `sigma* ≤ ratio(n) (1 + δ/r_in)`.
//! The gradient needs the exact normal (the value is of second order in its error, the gradient
//! of first order), so [`ray_cast_with_gradient`] polishes every curved pair.
//!
//! # Gradient
//! With `n` the supporting normal of `K` at the exit point (the final triangle's normal when the
//! ray passes through it, else the last `v`) and `u_A`, `u_B` the support points of the bodies
//! (relative to their seeds), `sigma* = n·Δ / n·(u_A - u_B)` and the derivative is the closed
//! form's (see `growth`): `dsigma = [dn·g + n·dΔ - sigma n·dw] / D` with `g = Δ - sigma w`. `g`
//! lies in the face of `K` through the exit point, spanned by the tangents `e_i` of the bodies'
//! support faces (faces or edges of polytopes, the cap or side line of a cylinder, the side line
//! of a capsule); since `n ⊥ e_i` with `e_i` fixed to its body, `dn·e_i = ω·(n × e_i)`, and writing
//! `g = Σ α_i e_i` gives `dn·g`. Where both support sets are points (curved parts) `g = 0`.

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::geometry::convex::{ConvexBody, Curved};
use crate::geometry::gjk::{closest, frames, Pair};

use super::value::{Growth, PoseGradient};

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

/// When the ray cast of a curved pair runs its [`polish`].
#[derive(Clone, Copy, PartialEq)]
enum Polish {
    /// Only when the bounds did not meet (the value is certified either way).
    IfStalled,
    /// Always, for the normal only: the value stays the one [`ray_cast`] returns (bit for bit),
    /// the normal becomes exact (the value is of second order in the normal's error, the
    /// gradient of first order).
    Normal,
    /// Always, value and normal: the value exact to rounding rather than to the certified `1e-12`.
    Value,
}

/// The ray cast for bodies in A's local frame; `delta = p_B - p_A` there.
fn cast(pair: &mut Pair<'_>, delta: &Vector3<f64>, mode: Polish) -> (RayCast, Vector3<f64>) {
    let d2 = delta.norm_squared();
    let zero = RayCast { sigma: 0.0, sigma_upper: 0.0, normal: Vector3::zeros(), iterations: 0, converged: true };
    if d2 == 0.0 {
        return (zero, Vector3::zeros());
    }
    let r_in = pair.a.inner_radius + pair.b.inner_radius;
    let curved = !(pair.a.is_polytope() && pair.b.is_polytope());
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
            // A triangle of a polytope's facet gives its exact normal; on a curved part the
            // normal of the last support plane attains the returned bound.
            if let (Some(n), false) = (through, curved) {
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
    if !converged || (mode != Polish::IfStalled && curved) {
        let start = if normal.dot(delta) > 0.0 { normal } else { delta.normalize() };
        if let Some(p) = polish(pair, delta, &start, rho, r_in, scale) {
            if !converged || mode == Polish::Value {
                sigma = sigma.max(p.sigma_lo);
                sigma_hi = sigma_hi.min(p.sigma_hi).max(sigma);
                converged = sigma_hi - sigma <= RELATIVE_TOLERANCE * sigma;
            }
            normal = p.normal.normalize();
        }
    }
    if !converged && (pair.a.curved_part().is_none() || pair.b.curved_part().is_none()) {
        // Custom support mappings: Newton on the normal. At the solution the support point s_K(n) lies on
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

/// A curved summand of `K` in A's frame (B's disc axis rotated into it).
fn curved_terms(pair: &Pair<'_>) -> Option<[Curved; 2]> {
    let ca = pair.a.curved_part()?;
    let cb = match pair.b.curved_part()? {
        Curved::Disc(axis, r) => Curved::Disc(pair.r * axis, r),
        other => other,
    };
    Some([ca, cb])
}

/// `y = m - (m·a)a`, projected twice (see `convex::cylinder_support`).
#[inline]
fn radial_part(axis: &Vector3<f64>, m: &Vector3<f64>) -> Vector3<f64> {
    let y = m - axis * axis.dot(m);
    y - axis * axis.dot(&y)
}

/// Value, support point (the gradient) and Hessian of `h_curved` at `n` (`n ≠ 0`; a disc needs
/// `n` off its axis).
fn curved_derivatives(c: &Curved, n: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
    match *c {
        Curved::None => (0.0, Vector3::zeros(), Matrix3::zeros()),
        Curved::Ball(r) => {
            let l = n.norm();
            let u = n / l;
            (r * l, u * r, (Matrix3::identity() - u * u.transpose()) * (r / l))
        }
        Curved::Disc(a, r) => {
            let y = radial_part(&a, n);
            let l = y.norm();
            let u = y / l;
            (r * l, u * r, (Matrix3::identity() - a * a.transpose() - u * u.transpose()) * (r / l))
        }
    }
}

/// Points of the curved summand's face with outward normal `n`: the support point, or for a
/// disc seen along its axis (within `tol`) the vertices of an inscribed 64-gon.
fn curved_face_points(c: &Curved, n: &Vector3<f64>, tol: f64) -> Vec<Vector3<f64>> {
    match *c {
        Curved::None => vec![Vector3::zeros()],
        Curved::Ball(r) => vec![n * (r / n.norm())],
        Curved::Disc(a, r) => {
            let y = radial_part(&a, n);
            if y.norm() > tol * n.norm() {
                return vec![y * (r / y.norm())];
            }
            let (u, v) = perpendicular_pair(&a);
            (0..64).map(|k| (u * (k as f64 * std::f64::consts::TAU / 64.0).cos() + v * (k as f64 * std::f64::consts::TAU / 64.0).sin()) * r).collect()
        }
    }
}

/// Two unit vectors completing the unit vector `a` to an orthonormal frame.
fn perpendicular_pair(a: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if a.x.abs() < 0.6 { Vector3::x() } else { Vector3::y() };
    let u = a.cross(&helper).normalize();
    (u, a.cross(&u))
}

/// Points `x_A - p_A - R (x_B - p_B)` spanning the face of `K_core` with outward normal `n`
/// (A's frame), each body's face within `tol` (see `ConvexBody::core_face_points`).
fn core_face(pair: &Pair<'_>, n: &Vector3<f64>, tol: f64) -> Vec<Vector3<f64>> {
    let n = n.normalize();
    let fa = pair.a.core_face_points(&n, tol);
    let fb = pair.b.core_face_points(&-(pair.rt * n), tol);
    fa.iter().flat_map(|p| fb.iter().map(move |q| p - pair.r * q)).collect()
}

/// Orthonormal basis of the span of `vectors` (directions shorter than `min_len` dropped).
fn span_basis(vectors: impl IntoIterator<Item = Vector3<f64>>, min_len: f64) -> Vec<Vector3<f64>> {
    let mut basis: Vec<Vector3<f64>> = Vec::new();
    for mut d in vectors {
        for _ in 0..2 {
            for e in &basis {
                d -= e * e.dot(&d);
            }
        }
        let l = d.norm();
        if l > min_len && basis.len() < 3 {
            basis.push(d / l);
        }
    }
    basis
}

/// Distance from `x` to the convex hull of `points` (GJK with Johnson's sub-algorithm).
fn hull_distance(x: &Vector3<f64>, points: &[Vector3<f64>], scale: f64) -> f64 {
    let mut s = [points[0], Vector3::zeros(), Vector3::zeros(), Vector3::zeros()];
    let mut len = 1;
    let mut c = points[0];
    for _ in 0..64 {
        let v = x - c;
        let vn = v.norm();
        if vn == 0.0 {
            return 0.0;
        }
        let p = *points.iter().max_by(|p, q| v.dot(p).total_cmp(&v.dot(q))).unwrap();
        if v.dot(&(p - c)) <= 1e-15 * vn * scale || s[..len].contains(&p) {
            break;
        }
        s[len] = p;
        len += 1;
        c = closest(x, &mut s, &mut len, scale);
    }
    (x - c).norm()
}

/// Certified bounds of `sigma*` from a direction `n` (`n·Δ > 0`, A's frame): the lower bound
/// `ratio(n) = n·Δ / h_K(n)`, and an upper bound from the points of `K` that span its face at
/// `n` (core face points ⊕ curved face points): one of them within `δ` of the ray point
/// `Δ / ratio` gives `sigma* ≤ ratio (1 + δ / r_in)` (the in-radius argument of the module docs).
fn certify(pair: &mut Pair<'_>, curved: &[Curved; 2], delta: &Vector3<f64>, n: &Vector3<f64>, rho: f64, r_in: f64, scale: f64) -> (f64, f64) {
    let lo = n.dot(delta) / n.dot(&pair.full_support(n, rho));
    let mut points = core_face(pair, n, FACE_TOL);
    for c in curved {
        let extra = curved_face_points(c, n, FACE_TOL);
        points = points.iter().flat_map(|p| extra.iter().map(move |q| p + q)).collect();
    }
    let delta_dist = hull_distance(&(delta / lo), &points, scale);
    (lo, lo * (1.0 + delta_dist / r_in))
}

/// The exit normal of `K` for a guessed face structure (see [`polish`]): with the tangents `t`
/// (orthonormal) of `K`'s face and `c` a point of its core face, minimise
/// `h(n) = c·n + Σ h_curved(n)` over `n·Δ = 1`, `n ⊥ t` by Newton's method (`h` is convex and,
/// on the true structure, smooth there with a positive definite reduced Hessian). Two tangents
/// fix the normal. `None` when the structure is inconsistent.
fn solve_structure(c: &Vector3<f64>, t: &[Vector3<f64>], curved: &[Curved; 2], delta: &Vector3<f64>, start: &Vector3<f64>) -> Option<Vector3<f64>> {
    if t.len() >= 3 {
        return None;
    }
    if t.len() == 2 {
        let n = t[0].cross(&t[1]);
        let nd = n.dot(delta);
        return (nd.abs() > 1e-9 * delta.norm()).then(|| if nd > 0.0 { n } else { -n });
    }
    let dp = span_basis([*delta], 0.0);
    let d_perp = t.iter().fold(*delta, |d, e| d - e * e.dot(delta));
    let n_p = d_perp / d_perp.norm_squared();
    let frame = span_basis(t.iter().copied().chain(dp).chain([Vector3::x(), Vector3::y(), Vector3::z()]), 1e-3);
    if frame.len() != 3 {
        return None;
    }
    let w: Vec<Vector3<f64>> = frame[t.len() + 1..].to_vec();
    let value = |n: &Vector3<f64>| c.dot(n) + curved.iter().map(|k| curved_derivatives(k, n).0).sum::<f64>();
    let st = start / start.dot(delta);
    let mut z: Vec<f64> = w.iter().map(|e| e.dot(&(st - n_p))).collect();
    let at = |z: &[f64]| w.iter().zip(z).fold(n_p, |n, (e, zi)| n + e * *zi);
    for _ in 0..40 {
        let n = at(&z);
        let (mut grad, mut hess) = (*c, Matrix3::zeros());
        for k in curved {
            let (_, g, h) = curved_derivatives(k, &n);
            grad += g;
            hess += h;
        }
        let step: Vec<f64> = match w.len() {
            1 => {
                let h = w[0].dot(&(hess * w[0]));
                if !(h > 0.0) {
                    return None;
                }
                vec![-w[0].dot(&grad) / h]
            }
            _ => {
                let hr = nalgebra::Matrix2::new(w[0].dot(&(hess * w[0])), w[0].dot(&(hess * w[1])), w[1].dot(&(hess * w[0])), w[1].dot(&(hess * w[1])));
                let g = nalgebra::Vector2::new(w[0].dot(&grad), w[1].dot(&grad));
                if !(hr.determinant() > 1e-12 * hr.trace() * hr.trace()) {
                    return None;
                }
                let d = hr.lu().solve(&-g)?;
                vec![d.x, d.y]
            }
        };
        // Backtracking on the convex h (a full Newton step near the solution).
        let h0 = value(&n);
        let mut alpha = 1.0;
        let mut next: Vec<f64>;
        loop {
            next = z.iter().zip(&step).map(|(zi, si)| zi + alpha * si).collect();
            if value(&at(&next)) <= h0 + 1e-15 * h0.abs() || alpha < 1e-6 {
                break;
            }
            alpha *= 0.5;
        }
        let moved = step.iter().map(|x| x * x).sum::<f64>().sqrt() * alpha;
        z = next;
        if !(moved > 1e-15 * n_p.norm()) {
            break;
        }
    }
    let n = at(&z);
    n.iter().all(|x| x.is_finite()).then_some(n)
}

/// What [`polish`] found: certified bounds and the normal whose own bounds are tightest.
struct Polished {
    sigma_lo: f64,
    sigma_hi: f64,
    normal: Vector3<f64>,
    /// `sigma_hi - sigma_lo` certified at `normal` alone.
    normal_gap: f64,
}

/// Exact exit normal on a curved patch of `K` (bodies that are `core ⊕ curved`, see
/// [`Curved`]): from the ray cast's normal, guess the face structure of `K` there (which core
/// points span its face, whether a disc is seen along its axis) with a tolerance, solve it
/// ([`solve_structure`]), guess again at the new normal, and certify ([`certify`]); looser
/// tolerances first, tighter ones while the bounds do not meet. `None` for custom support
/// mappings.
fn polish(pair: &mut Pair<'_>, delta: &Vector3<f64>, start: &Vector3<f64>, rho: f64, r_in: f64, scale: f64) -> Option<Polished> {
    let curved = curved_terms(pair)?;
    let mut best = Polished { sigma_lo: 0.0, sigma_hi: f64::INFINITY, normal: *start, normal_gap: f64::INFINITY };
    for tol in [1e-4, 1e-6, 1e-8, 1e-10] {
        let mut n = *start;
        for _ in 0..3 {
            let Some(next) = solve_guessed_structure(pair, &curved, delta, &n, tol, scale) else { break };
            let settled = (next / next.dot(delta) - n / n.dot(delta)).norm() <= 1e-15 * next.norm() / next.dot(delta);
            n = next;
            if settled {
                break;
            }
        }
        let (lo, hi) = certify(pair, &curved, delta, &n, rho, r_in, scale);
        best.sigma_lo = best.sigma_lo.max(lo);
        best.sigma_hi = best.sigma_hi.min(hi);
        if hi - lo < best.normal_gap {
            best.normal = n;
            best.normal_gap = hi - lo;
        }
        if best.normal_gap <= RELATIVE_TOLERANCE * lo {
            break;
        }
    }
    Some(best)
}

/// One step of [`polish`]: the face structure of `K` at `n` within `tol`, solved.
fn solve_guessed_structure(pair: &Pair<'_>, curved: &[Curved; 2], delta: &Vector3<f64>, n: &Vector3<f64>, tol: f64, scale: f64) -> Option<Vector3<f64>> {
    let nn = n.normalize();
    let face = core_face(pair, &nn, tol);
    let mut tangents: Vec<Vector3<f64>> = face.iter().map(|p| p - face[0]).collect();
    for c in curved {
        if let Curved::Disc(a, _) = c {
            if radial_part(a, &nn).norm() <= tol {
                let (u, v) = perpendicular_pair(a);
                tangents.extend([u, v]);
            }
        }
    }
    let basis = span_basis(tangents, 1e-9 * scale);
    let next = solve_structure(&face[0], &basis, curved, delta, n)?;
    (next.dot(delta) > 0.0).then_some(next)
}

/// `sigma*` of any two bodies by the ray cast, with its certified interval.
pub fn ray_cast(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> RayCast {
    ray_cast_in(a, pose_a, b, pose_b, Polish::IfStalled)
}

/// [`ray_cast`] with every curved pair polished: the value exact to rounding (not only to the
/// certified `1e-12`), e.g. for finite differences with small steps; costs a few times more.
pub fn ray_cast_exact(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> RayCast {
    ray_cast_in(a, pose_a, b, pose_b, Polish::Value)
}

fn ray_cast_in(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>, mode: Polish) -> RayCast {
    let (ra, r, delta) = frames(a, pose_a, b, pose_b);
    let mut pair = Pair { a, b, r, rt: r.transpose(), hint_a: 0, hint_b: 0 };
    let (mut rc, _) = cast(&mut pair, &delta, mode);
    rc.normal = ra * rc.normal;
    rc
}

/// `sigma*` with its gradient with respect to both poses, by the ray cast.
pub fn ray_cast_with_gradient(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>) -> Growth {
    let (ra, r, delta_local) = frames(a, pose_a, b, pose_b);
    let mut pair = Pair { a, b, r, rt: r.transpose(), hint_a: 0, hint_b: 0 };
    let (rc, _) = cast(&mut pair, &delta_local, Polish::Normal);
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
