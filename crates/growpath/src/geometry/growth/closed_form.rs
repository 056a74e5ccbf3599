//! The growth function of two polytopes in closed form (Park 1997, section 2).
//!
//! # Algorithm
//! `sigma*` is the gauge of `K = (A - p_A) ⊕ (p_B - B)` at `Δ = p_B - p_A` (world seeds), so
//! `sigma* = max_n n·Δ / (h_A(n) - n·p_A + h_B(-n) + n·p_B)`: every direction `n` gives a lower
//! bound and the facet normals of `K` attain it. Those are among the face normals of `A`, of `B`
//! and the cross products of an edge direction of `A` with one of `B`; each is tried with the sign
//! that makes `n·Δ ≥ 0`. All work is done in `A`'s local frame (directions are rotated into `B`'s
//! frame for its support function), without allocation. Candidates whose ratio cannot beat the
//! current best (bounded with the in-radii about the seeds) are skipped before their support
//! functions are evaluated; for general polytopes an edge-edge pair is only tried when the arcs of
//! the two edges on the Gauss map cross (otherwise it is not a facet normal of `K`), with a
//! tolerance that errs towards trying.
//!
//! The gradient differentiates the maximising candidate's ratio with its combinatorics fixed
//! (support vertices fixed to the bodies, the direction rotating with `A`, with `B`, or being the
//! cross product of the two rotating edge directions).

use nalgebra::{Matrix3, Vector3};

use crate::geometry::convex::{ConvexBody, Cuboid, Parallelepiped};
use crate::geometry::frame::Frame;

use super::value::{Growth, PoseGradient};

/// Which candidate direction attains `sigma*` (local-frame data, sign included).
#[derive(Clone, Copy, Debug)]
enum Winner {
    /// `n = sign R_A f` for a face axis `f` of A.
    FaceA(usize),
    /// `n = sign R_B g` for a face axis `g` of B.
    FaceB(usize),
    /// `n = sign (R_A e_a) × (R_B e_b)`, `e_a` / `e_b` edge directions given in the local frames.
    Edge(Vector3<f64>, Vector3<f64>),
    /// Coincident seeds: `sigma* = 0`.
    None,
}

#[derive(Clone, Copy, Debug)]
pub(super) struct Best {
    pub(super) sigma: f64,
    sign: f64,
    winner: Winner,
}

/// Records `winner` as the candidate of the new best; true when that best reaches `stop_at`
/// (the solve can stop: `sigma*` is at least every candidate's ratio).
#[inline(always)]
fn won(best: &mut Best, winner: Winner, stop_at: f64) -> bool {
    best.winner = winner;
    best.sigma >= stop_at
}

/// Squared cross-product norm below which an edge pair counts as parallel (unit edges).
const PARALLEL_SQ: f64 = 1e-24;

/// Whether the Gauss-map arc `(n1, n2)` of an edge of A (with `bxa = n2 × n1`) and the arc
/// `(m1, m2)` of an edge of `-B` (normals negated and rotated into A's frame, `dxc = m2 × m1`) may
/// cross, i.e. whether the cross product of the edges may be a facet normal of `K`. After
/// Gregorius (2013): `m1`, `m2` on opposite sides of the plane of `n1`, `n2`; `n1`, `n2` on
/// opposite sides of the plane of `m1`, `m2`; both arcs in one hemisphere. Errs towards `true`.
#[inline(always)]
fn arcs_may_cross(n1: &Vector3<f64>, n2: &Vector3<f64>, bxa: &Vector3<f64>, m1: &Vector3<f64>, m2: &Vector3<f64>, dxc: &Vector3<f64>) -> bool {
    let tol = 1e-9;
    let cba = m1.dot(bxa);
    let dba = m2.dot(bxa);
    if cba * dba > tol {
        return false;
    }
    let adc = n1.dot(dxc);
    let bdc = n2.dot(dxc);
    adc * bdc <= tol && cba * bdc >= -tol
}

#[inline(always)]
/// Tries the direction `m` (A's frame; `to_b` rotates it into B's frame, done only for a direction
/// that survives the bound).
fn eval_candidate(a: &ConvexBody, b: &ConvexBody, m: &Vector3<f64>, to_b: impl FnOnce() -> Vector3<f64>, m_sq: f64, delta: &Vector3<f64>, gap_sum: f64, best: &mut Best) -> Option<f64> {
    let num = m.dot(delta);
    // The denominator is at least |m| (r_in,A + r_in,B): skip what cannot beat the best.
    if num * num <= best.sigma * best.sigma * m_sq * gap_sum * gap_sum {
        return None;
    }
    let m_b = &to_b();
    let (sigma, sign) = if num >= 0.0 {
        (num / (a.extreme(m, true) - b.extreme(m_b, false)), 1.0)
    } else {
        (-num / (b.extreme(m_b, true) - a.extreme(m, false)), -1.0)
    };
    if sigma > best.sigma {
        best.sigma = sigma;
        best.sign = sign;
        Some(sigma)
    } else {
        None
    }
}

/// The closed form for bodies placed by `frame_a` and `frame_b` (rotation matrices). Every
/// candidate is a lower bound of `sigma*`, so the search stops at the first that reaches
/// `stop_at`: the result is `sigma*` when below `stop_at`, else a lower bound `>= stop_at`.
pub(super) fn solve(a: &ConvexBody, frame_a: &Frame, b: &ConvexBody, frame_b: &Frame, stop_at: f64) -> Best {
    let (ra, rb) = (frame_a.rotation.matrix(), frame_b.rotation.matrix());
    let (ta, tb) = (&frame_a.translation.vector, &frame_b.translation.vector);
    if let (Some(box_a), Some(box_b)) = (&a.parallelepiped, &b.parallelepiped) {
        if let (Some(cuboid_a), Some(cuboid_b)) = (&box_a.cuboid, &box_b.cuboid) {
            return solve_cuboids(a, cuboid_a, ra, ta, b, cuboid_b, rb, tb, stop_at);
        }
        return solve_boxes(a, box_a, ra, ta, b, box_b, rb, tb, stop_at);
    }
    let rat = ra.transpose();
    // B's local frame to A's local frame: x_A = r x_B + t.
    let r = rat * rb;
    let rt = r.transpose();
    let t = rat * (tb - ta);
    let delta = r * b.seed().coords + t - a.seed().coords;
    let gap_sum = a.inner_radius + b.inner_radius;
    let mut best = Best { sigma: 0.0, sign: 1.0, winner: Winner::None };
    for (k, f) in a.face_axes.iter().enumerate() {
        if eval_candidate(a, b, f, || rt * f, 1.0, &delta, gap_sum, &mut best).is_some() && won(&mut best, Winner::FaceA(k), stop_at) {
            return best;
        }
    }
    for (k, g) in b.face_axes.iter().enumerate() {
        if eval_candidate(a, b, &(r * g), || *g, 1.0, &delta, gap_sum, &mut best).is_some() && won(&mut best, Winner::FaceB(k), stop_at) {
            return best;
        }
    }
    // Polytopes other than two parallelepipeds: edge pairs whose Gauss-map arcs may cross.
    for eb in &b.edges {
        let ebr = r * eb.dir;
        let (m1, m2) = (-(r * eb.n1), -(r * eb.n2));
        let dxc = m2.cross(&m1);
        for ea in &a.edges {
            if !arcs_may_cross(&ea.n1, &ea.n2, &ea.arc_normal, &m1, &m2, &dxc) {
                continue;
            }
            let m = ea.dir.cross(&ebr);
            let m_sq = m.norm_squared();
            if m_sq < PARALLEL_SQ {
                continue;
            }
            if eval_candidate(a, b, &m, || rt * m, m_sq, &delta, gap_sum, &mut best).is_some() && won(&mut best, Winner::Edge(ea.dir, eb.dir), stop_at) {
                return best;
            }
        }
    }
    best
}

/// `sum_k |m·g_k|`: half the width of a parallelepiped with generators `g_k` along `m`.
#[inline(always)]
fn box_radius(gens: &[Vector3<f64>; 3], m: &Vector3<f64>) -> f64 {
    m.dot(&gens[0]).abs() + m.dot(&gens[1]).abs() + m.dot(&gens[2]).abs()
}

/// Two parallelepipeds in A's frame, relative to their seeds, and the seed offset `delta`.
struct BoxPair {
    delta: Vector3<f64>,
    gap_sum: f64,
    centre_a: Vector3<f64>,
    gens_a: [Vector3<f64>; 3],
    centre_b: Vector3<f64>,
    gens_b: [Vector3<f64>; 3],
}

impl BoxPair {
    /// Tries the candidate `m` (A's frame, `|m|^2 = m_sq`), as `eval_candidate`; true when it is
    /// the new best.
    #[inline(always)]
    fn try_direction(&self, m: &Vector3<f64>, m_sq: f64, best: &mut Best) -> bool {
        let supports = || (m.dot(&self.centre_a), box_radius(&self.gens_a, m), m.dot(&self.centre_b), box_radius(&self.gens_b, m));
        consider(m.dot(&self.delta), m_sq, self.gap_sum, supports, best)
    }
}

/// [`solve`] for two parallelepipeds (boxes): B's centre, generators, face axes and edge
/// directions are expressed in A's frame once per pair, so no candidate direction is rotated.
/// Candidates in the order of the general loop (faces of A, faces of B, edge pairs with B's
/// edge outermost), with the same bound and stop; `ra`, `rb` are the rotation matrices of the
/// poses and `ta`, `tb` their translations.
#[allow(clippy::too_many_arguments)]
fn solve_boxes(
    a: &ConvexBody,
    box_a: &Parallelepiped,
    ra: &Matrix3<f64>,
    ta: &Vector3<f64>,
    b: &ConvexBody,
    box_b: &Parallelepiped,
    rb: &Matrix3<f64>,
    tb: &Vector3<f64>,
    stop_at: f64,
) -> Best {
    let rat = ra.transpose();
    // B's local frame to A's local frame: x_A = r x_B + t.
    let r = rat * rb;
    let t = rat * (tb - ta);
    let delta = r * b.seed().coords + t - a.seed().coords;
    let gap_sum = a.inner_radius + b.inner_radius;
    let (centre_a, gens_a) = (&box_a.centre_rel, &box_a.gens);
    let centre_b = r * box_b.centre_rel;
    let gens_b = [r * box_b.gens[0], r * box_b.gens[1], r * box_b.gens[2]];
    let mut best = Best { sigma: 0.0, sign: 1.0, winner: Winner::None };
    let boxes = BoxPair { delta, gap_sum, centre_a: *centre_a, gens_a: *gens_a, centre_b, gens_b };
    for (k, f) in a.face_axes.iter().enumerate() {
        if boxes.try_direction(f, 1.0, &mut best) && won(&mut best, Winner::FaceA(k), stop_at) {
            return best;
        }
    }
    for (k, g) in b.face_axes.iter().enumerate() {
        if boxes.try_direction(&(r * g), 1.0, &mut best) && won(&mut best, Winner::FaceB(k), stop_at) {
            return best;
        }
    }
    for eb in b.edge_directions() {
        let ebr = r * eb.as_ref();
        for ea in a.edge_directions() {
            let m = ea.cross(&ebr);
            let m_sq = m.norm_squared();
            if m_sq < PARALLEL_SQ {
                continue;
            }
            if boxes.try_direction(&m, m_sq, &mut best) && won(&mut best, Winner::Edge(*ea.as_ref(), *eb.as_ref()), stop_at) {
                return best;
            }
        }
    }
    best
}

/// The ratio of one candidate direction `L` given `num = L·Δ`, `|L|^2 = m_sq` and, only when
/// the bound does not skip it, its supports `(L·c_A, r_A, L·c_B, r_B)` (`h_A(L) - L·p_A = L·c_A + r_A`,
/// and so on); updates `best` and returns true when it is the new best.
#[inline(always)]
fn consider(num: f64, m_sq: f64, gap_sum: f64, supports: impl FnOnce() -> (f64, f64, f64, f64), best: &mut Best) -> bool {
    // The denominator is at least |L| (r_in,A + r_in,B): skip what cannot beat the best.
    if num * num <= best.sigma * best.sigma * m_sq * gap_sum * gap_sum {
        return false;
    }
    let (centre_a, radius_a, centre_b, radius_b) = supports();
    let (sigma, sign) = if num >= 0.0 { (num / ((centre_a + radius_a) - (centre_b - radius_b)), 1.0) } else { (-num / ((centre_b + radius_b) - (centre_a - radius_a)), -1.0) };
    if sigma > best.sigma {
        best.sigma = sigma;
        best.sign = sign;
        true
    } else {
        false
    }
}

/// [`solve`] for two cuboids, in the axes of A's box (the separating-axis test of oriented boxes,
/// Gottschalk et al. 1996): with `c_j` B's axes in A's axes (the columns of `C`), the face axes of
/// A are the unit vectors `e_i`, those of B the `c_j`, the edge candidates `e_i × c_j`, and A's
/// support in a direction `L` is `L·c_A + sum_k half_A,k |L_k|`. Stops as [`solve`] does.
#[allow(clippy::too_many_arguments)]
fn solve_cuboids(a: &ConvexBody, box_a: &Cuboid, ra: &Matrix3<f64>, ta: &Vector3<f64>, b: &ConvexBody, box_b: &Cuboid, rb: &Matrix3<f64>, tb: &Vector3<f64>, stop_at: f64) -> Best {
    // World to A's box axes, and B's box axes to A's box axes.
    let to_a = box_a.axes.transpose() * ra.transpose();
    let c = to_a * rb * box_b.axes;
    let delta = to_a * (rb * b.seed().coords + tb - (ra * a.seed().coords + ta));
    let centre_b = c * box_b.centre;
    let (centre_a, half_a, half_b) = (&box_a.centre, &box_a.half, &box_b.half);
    let gap_sum = a.inner_radius + b.inner_radius;
    // Support radius of A and of B in the direction `l` (A's box axes).
    let radius_a = |l: &Vector3<f64>| half_a.x * l.x.abs() + half_a.y * l.y.abs() + half_a.z * l.z.abs();
    let radius_b = |l: &Vector3<f64>| (0..3).map(|j| half_b[j] * l.dot(&c.column(j)).abs()).sum::<f64>();
    let mut best = Best { sigma: 0.0, sign: 1.0, winner: Winner::None };
    for i in 0..3 {
        let radius_b_i = half_b.x * c[(i, 0)].abs() + half_b.y * c[(i, 1)].abs() + half_b.z * c[(i, 2)].abs();
        if consider(delta[i], 1.0, gap_sum, || (centre_a[i], half_a[i], centre_b[i], radius_b_i), &mut best) && won(&mut best, Winner::FaceA(i), stop_at) {
            return best;
        }
    }
    for j in 0..3 {
        let l: Vector3<f64> = c.column(j).into_owned();
        if consider(l.dot(&delta), 1.0, gap_sum, || (l.dot(centre_a), radius_a(&l), box_b.centre[j], half_b[j]), &mut best) && won(&mut best, Winner::FaceB(j), stop_at) {
            return best;
        }
    }
    for j in 0..3 {
        let cj: Vector3<f64> = c.column(j).into_owned();
        for i in 0..3 {
            // e_i × c_j written out (`Vector3::ith(i, 1.0).cross(&cj)` has the same values, but
            // its element store at a variable index stalls the load of the vector after it).
            let l = match i {
                0 => Vector3::new(0.0, -cj.z, cj.y),
                1 => Vector3::new(cj.z, 0.0, -cj.x),
                _ => Vector3::new(-cj.y, cj.x, 0.0),
            };
            let m_sq = l.norm_squared();
            if m_sq < PARALLEL_SQ {
                continue;
            }
            if consider(l.dot(&delta), m_sq, gap_sum, || (l.dot(centre_a), radius_a(&l), l.dot(&centre_b), radius_b(&l)), &mut best) && won(&mut best, Winner::Edge(*a.edge_directions()[i].as_ref(), *b.edge_directions()[j].as_ref()), stop_at) {
                return best;
            }
        }
    }
    best
}

/// The gradient of the closed form's `sigma*` from its solve `best`.
pub(super) fn closed_form_gradient(a: &ConvexBody, frame_a: &Frame, b: &ConvexBody, frame_b: &Frame, best: &Best) -> Growth {
    let (ra, rb) = (frame_a.rotation.matrix(), frame_b.rotation.matrix());
    let s = best.sign;
    // World direction n, and the rotational part of dn as linear maps of w_A and w_B:
    // dn·g = w_A·ta(g) + w_B·tb(g).
    let (n, ea, eb) = match best.winner {
        Winner::None => return Growth { sigma: best.sigma, grad_a: PoseGradient::default(), grad_b: PoseGradient::default() },
        Winner::FaceA(k) => (ra * a.face_axes[k] * s, None, None),
        Winner::FaceB(k) => (rb * b.face_axes[k] * s, None, None),
        Winner::Edge(ea, eb) => {
            let (ea, eb) = (ra * ea * s, rb * eb);
            (ea.cross(&eb), Some(ea), Some(eb))
        }
    };
    let pa = frame_a * a.seed();
    let pb = frame_b * b.seed();
    let delta = pb - pa;
    // Support points (relative to the seeds, world frame): a* maximises n·x over A, b* minimises.
    let ua = ra * a.extreme_point(&(ra.transpose() * n), true);
    let ub = rb * b.extreme_point(&(rb.transpose() * n), false);
    let w = ua - ub;
    let d = n.dot(&w);
    let sigma = n.dot(&delta) / d;
    let g = delta - w * sigma;
    // dsigma = [dn·g + n·dΔ - sigma n·dw] / D, dΔ = v_B + w_B × p_B - v_A - w_A × p_A,
    // dw = w_A × u_A - w_B × u_B.
    let mut ang_a = -pa.coords.cross(&n) - ua.cross(&n) * sigma;
    let mut ang_b = pb.coords.cross(&n) + ub.cross(&n) * sigma;
    match (ea, eb) {
        (Some(ea), Some(eb)) => {
            // n = ea × eb: dn = (w_A × ea) × eb + ea × (w_B × eb).
            ang_a += ea.cross(&eb.cross(&g));
            ang_b += eb.cross(&g.cross(&ea));
        }
        _ => match best.winner {
            Winner::FaceA(_) => ang_a += n.cross(&g),
            _ => ang_b += n.cross(&g),
        },
    }
    let inv = 1.0 / d;
    Growth {
        sigma,
        grad_a: PoseGradient { angular: ang_a * inv, linear: -n * inv },
        grad_b: PoseGradient { angular: ang_b * inv, linear: n * inv },
    }
}
