//! Cylinders in the growth distance: the ray cast (with its polish on curved patches) against
//! references that share no code with it: the dual formula minimised by nested golden sections
//! on support functions written out here, closed forms of centred configurations, and the
//! rigorous bracket of inscribed and circumscribed prisms.

use growpath::geometry::convex::{ConvexBody, Shape};
use growpath::geometry::growth::growth_function;
use growpath::geometry::growth::raycast::{ray_cast, RayCast};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

mod common;
use common::Rng;

/// World-frame support value `h(m) = max_x m·x` of a body, from its shape data alone.
fn support_value(body: &ConvexBody, pose: &Isometry3<f64>, m: &Vector3<f64>) -> f64 {
    let l = pose.rotation.inverse() * m;
    let local = match body.shape() {
        Shape::Sphere { centre, radius } => l.dot(&centre.coords) + radius * l.norm(),
        Shape::Capsule { a, b, radius } => l.dot(&a.coords).max(l.dot(&b.coords)) + radius * l.norm(),
        Shape::Cylinder { centre, axis, half_length, radius } => {
            let s = l.dot(axis);
            l.dot(&centre.coords) + half_length * s.abs() + radius * (l - axis.as_ref() * s).norm()
        }
        Shape::Polytope => body.vertices().iter().map(|v| l.dot(&v.coords)).fold(f64::NEG_INFINITY, f64::max),
        Shape::Custom { .. } => unreachable!(),
    };
    local + m.dot(&pose.translation.vector)
}

/// Minimum of a convex function on `[lo, hi]` by golden section (value).
fn golden(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> (f64, f64) {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (lo, hi);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..120 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    if fc < fd { (c, fc) } else { (d, fd) }
}

/// `sigma* = 1 / min { h_K(n) : n·Δ = 1 }` (PAPER.md, section 2) by nested golden sections on
/// the plane `n·Δ = 1`: convex, so the minimum value is found to rounding level.
fn reference(a: &ConvexBody, pa: &Isometry3<f64>, b: &ConvexBody, pb: &Isometry3<f64>) -> f64 {
    let (sa, sb) = (pa * a.seed(), pb * b.seed());
    let delta = sb - sa;
    let hk = |n: &Vector3<f64>| support_value(a, pa, n) - n.dot(&sa.coords) + support_value(b, pb, &-n) + n.dot(&sb.coords);
    let n0 = delta / delta.norm_squared();
    let helper = if delta.x.abs() < 0.6 * delta.norm() { Vector3::x() } else { Vector3::y() };
    let e1 = delta.cross(&helper).normalize();
    let e2 = delta.normalize().cross(&e1);
    let mut r = 4.0 * hk(&n0) / delta.norm().max(1e-3);
    loop {
        let inner = |u1: f64| golden(|u2| hk(&(n0 + e1 * u1 + e2 * u2)), -r, r);
        let (u1, _) = golden(|u1| inner(u1).1, -r, r);
        let (u2, t) = inner(u1);
        if u1.abs() < 0.99 * r && u2.abs() < 0.99 * r {
            return 1.0 / t;
        }
        r *= 4.0;
    }
}

fn rel(x: f64, y: f64) -> f64 {
    (x - y).abs() / x.abs().max(y.abs())
}

/// Where the exit normal `n` (world) meets a cylinder: its cap, its side or its rim.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Contact {
    Cap,
    Side,
    Rim,
    /// Not a cylinder.
    Other,
}

fn contact(body: &ConvexBody, pose: &Isometry3<f64>, n: &Vector3<f64>) -> Contact {
    let Shape::Cylinder { axis, .. } = body.shape() else { return Contact::Other };
    let a = pose.rotation * axis.into_inner();
    let n = n.normalize();
    let s = n.dot(&a);
    if (n - a * s).norm() <= 1e-6 {
        Contact::Cap
    } else if s.abs() <= 1e-6 {
        Contact::Side
    } else {
        Contact::Rim
    }
}

/// The ray cast of a pair, checked: converged, its interval holding `want`, its value within
/// `tol` of it; both orders of the pair.
fn check(a: &ConvexBody, pa: &Isometry3<f64>, b: &ConvexBody, pb: &Isometry3<f64>, want: f64, tol: f64) -> (RayCast, f64) {
    let mut worst: f64 = 0.0;
    let rc = ray_cast(a, pa, b, pb);
    for r in [rc, ray_cast(b, pb, a, pa)] {
        assert!(r.converged, "not converged: {r:?}, want {want}");
        assert!(r.sigma <= want * (1.0 + 1e-11) && want <= r.sigma_upper * (1.0 + 1e-11), "interval [{}, {}] misses {want}", r.sigma, r.sigma_upper);
        worst = worst.max(rel(r.sigma, want));
    }
    assert!(worst <= tol, "sigma {} vs {want}: {worst:.2e}", rc.sigma);
    (rc, worst)
}

#[test]
fn random_cylinder_pairs_agree_with_the_dual_reference() {
    let mut report = Vec::new();
    for (kb, count) in [("cylinder", 300), ("box", 300), ("sphere", 300), ("capsule", 300), ("poly", 300), ("poly300", 60)] {
        let mut rng = Rng(5);
        let mut worst: f64 = 0.0;
        let mut kinds = std::collections::BTreeMap::new();
        for i in 0..count {
            let a = rng.cylinder();
            let b = rng.body(kb);
            let spread = if i % 2 == 0 { 0.3 } else { 0.8 };
            let (pa, pb) = (rng.pose(spread), rng.pose(spread));
            let (rc, e) = check(&a, &pa, &b, &pb, reference(&a, &pa, &b, &pb), 1e-10);
            worst = worst.max(e);
            *kinds.entry(format!("{:?}/{:?}", contact(&a, &pa, &rc.normal), contact(&b, &pb, &-rc.normal))).or_insert(0) += 1;
        }
        report.push(format!("cylinder-{kb}: {count} pairs, max rel error {worst:.1e}, contacts {kinds:?}"));
    }
    println!("{}", report.join("\n"));
}

#[test]
fn rim_to_rim_and_rim_to_face_contacts() {
    let mut rng = Rng(8);
    let (mut rim_rim, mut rim_face) = (0, 0);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        // A upright; B tilted, off A's top rim diagonally, so that the rims face each other.
        let (h, r) = (rng.uniform(0.1, 0.3), rng.uniform(0.1, 0.3));
        let a = ConvexBody::cylinder(Point3::origin(), Vector3::z(), h, r, Point3::from(rng.vec(0.5 * h.min(r)))).unwrap();
        let phi = rng.uniform(0.0, std::f64::consts::TAU);
        let out = Vector3::new(phi.cos(), phi.sin(), 0.0);
        let tilt = (Vector3::z() * rng.uniform(0.3, 1.0) + out * rng.uniform(-1.0, 1.0) + out.cross(&Vector3::z()) * rng.uniform(-1.0, 1.0)).normalize();
        let (hb, rb) = (rng.uniform(0.1, 0.3), rng.uniform(0.1, 0.3));
        let centre = out * (r + rb * rng.uniform(0.5, 1.2)) + Vector3::z() * (h + hb * rng.uniform(0.5, 1.2));
        let b = ConvexBody::cylinder(Point3::origin(), tilt, hb, rb, Point3::from(rng.vec(0.3 * hb.min(rb)))).unwrap();
        let (pa, pb) = (Isometry3::identity(), Isometry3::translation(centre.x, centre.y, centre.z));
        let (rc, e) = check(&a, &pa, &b, &pb, reference(&a, &pa, &b, &pb), 1e-10);
        worst = worst.max(e);
        rim_rim += (contact(&a, &pa, &rc.normal) == Contact::Rim && contact(&b, &pb, &-rc.normal) == Contact::Rim) as usize;
        // A tilted cylinder above a box's top face: rim on face.
        let tilt = (Vector3::z() * rng.uniform(0.3, 1.0) + out * rng.uniform(0.3, 1.0)).normalize();
        let c = ConvexBody::cylinder(Point3::origin(), tilt, h, r, Point3::from(rng.vec(0.3 * h.min(r)))).unwrap();
        let slab = ConvexBody::cuboid(&Isometry3::identity(), &Vector3::new(1.0, 1.0, 0.1), Point3::from(rng.vec(0.05)));
        let pc = Isometry3::translation(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), 0.1 + (h + r) * rng.uniform(0.6, 1.5));
        let (rc, e) = check(&c, &pc, &slab, &Isometry3::identity(), reference(&c, &pc, &slab, &Isometry3::identity()), 1e-10);
        worst = worst.max(e);
        rim_face += (contact(&c, &pc, &rc.normal) == Contact::Rim && (rc.normal.normalize() + Vector3::z()).norm() < 1e-12) as usize;
    }
    println!("rim-rim {rim_rim} / 200, rim-face {rim_face} / 200, max rel error {worst:.1e}");
    // Coverage: the configurations must really produce these contacts.
    assert!(rim_rim >= 50 && rim_face >= 150, "rim-rim {rim_rim}, rim-face {rim_face}");
}

#[test]
fn near_axis_directions_against_the_closed_form() {
    // Seeds at the centres, so that sigma* is the gauge of K = cylinder ⊕ ball about the origin:
    // flat caps, a torus about the rim, a cylindrical side. Δ = λ x for a point x of ∂K gives
    // sigma* = λ. Exit points on the torus at an angle psi from the axis (normal within psi of
    // it), exactly on the axis, inside the cap, and next to the side.
    let mut rng = Rng(9);
    let mut worst: f64 = 0.0;
    let mut count = 0;
    for _ in 0..20 {
        let (h, r, rb) = (rng.uniform(0.05, 0.4), rng.uniform(0.05, 0.4), rng.uniform(0.05, 0.4));
        let world = rng.pose(1.0);
        let axis = world.rotation * Vector3::z();
        let a = ConvexBody::cylinder(Point3::origin(), Vector3::z(), h, r, Point3::origin()).unwrap();
        let b = ConvexBody::sphere(Point3::origin(), rb, Point3::origin()).unwrap();
        let phi = rng.uniform(0.0, std::f64::consts::TAU);
        let radial = Vector3::new(phi.cos(), phi.sin(), 0.0);
        let torus = |psi: f64| radial * (r + rb * psi.sin()) + Vector3::z() * (h + rb * psi.cos());
        let mut exits: Vec<Vector3<f64>> = [1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-13, 0.0, 1.5707963, 1.57079632679].iter().map(|&psi| torus(psi)).collect();
        exits.push(Vector3::z() * (h + rb));
        exits.push(radial * (r * rng.uniform(0.0, 0.999)) + Vector3::z() * (h + rb));
        for x in exits {
            let lambda = rng.uniform(0.3, 3.0);
            let d = world.rotation * (x * lambda);
            let pb = Isometry3::from_parts(Translation3::from(world.translation.vector + d), UnitQuaternion::identity());
            let (rc, e) = check(&a, &world, &b, &pb, lambda, 1e-12);
            worst = worst.max(e);
            assert!(rc.normal.normalize().dot(&axis) > 0.0);
            count += 1;
        }
    }
    println!("cylinder-sphere near the axis: {count} exits, max rel error {worst:.1e}");
}

/// The prism over the regular `k`-gon inscribed in (`scale = 1`) or circumscribed about
/// (`scale = 1 / cos(π/k)`) the cylinder's disc.
fn prism(body: &ConvexBody, k: usize, scale: f64) -> ConvexBody {
    let Shape::Cylinder { centre, axis, half_length, radius } = body.shape().clone() else { unreachable!() };
    let a = axis.into_inner();
    let helper = if a.x.abs() < 0.6 { Vector3::x() } else { Vector3::y() };
    let u = a.cross(&helper).normalize();
    let v = a.cross(&u);
    let mut vertices = Vec::new();
    for i in 0..k {
        let t = i as f64 * std::f64::consts::TAU / k as f64;
        let rim = (u * t.cos() + v * t.sin()) * (radius * scale);
        vertices.push(centre + rim + a * half_length);
        vertices.push(centre + rim - a * half_length);
    }
    ConvexBody::from_vertices(vertices, *body.seed()).unwrap()
}

#[test]
fn cylinders_lie_between_their_inscribed_and_circumscribed_prisms() {
    // Growth is monotone under inclusion: inner prism ⊂ cylinder ⊂ outer prism gives
    // sigma(outer) ≤ sigma(cylinder) ≤ sigma(inner); the bracket closes as 1/cos(π/k) - 1.
    let k = 128;
    let mut rng = Rng(10);
    let mut widest: f64 = 0.0;
    for kb in ["cylinder", "box", "sphere", "capsule", "poly"] {
        for _ in 0..20 {
            let a = rng.cylinder();
            let b = rng.body(kb);
            let (pa, pb) = (rng.pose(0.6), rng.pose(0.6));
            let s = growth_function(&a, &pa, &b, &pb);
            let (inner, outer) = (prism(&a, k, 1.0), prism(&a, k, 1.0 / (std::f64::consts::PI / k as f64).cos()));
            let (b_in, b_out) = match kb {
                "cylinder" => (prism(&b, k, 1.0), prism(&b, k, 1.0 / (std::f64::consts::PI / k as f64).cos())),
                _ => (b.clone(), b.clone()),
            };
            let (lo, hi) = (growth_function(&outer, &pa, &b_out, &pb), growth_function(&inner, &pa, &b_in, &pb));
            assert!(lo <= s * (1.0 + 1e-12) && s <= hi * (1.0 + 1e-12), "{kb}: {lo} <= {s} <= {hi}");
            widest = widest.max(hi / lo - 1.0);
        }
    }
    println!("prisms of {k} sides: cylinder inside every bracket, widest {widest:.1e} relative");
}

/// Instruction-count harness (not a test): `GROWPATH_PAIR=cylinder-box GROWPATH_MODE=value
/// GROWPATH_CALLS=1000 valgrind --tool=callgrind <test binary> --ignored --exact calls`;
/// the count with `GROWPATH_CALLS=0` is the set-up to subtract.
#[test]
#[ignore]
fn calls() {
    use growpath::geometry::growth::growth_function_with_gradient;
    let var = |k: &str, d: &str| std::env::var(k).unwrap_or_else(|_| d.to_string());
    let pair = var("GROWPATH_PAIR", "cylinder-box");
    let (ka, kb) = pair.split_once('-').unwrap();
    let calls: usize = var("GROWPATH_CALLS", "1000").parse().unwrap();
    let gradient = var("GROWPATH_MODE", "value") == "gradient";
    let mut rng = Rng(3);
    let list: Vec<_> = (0..100).map(|_| (rng.body(ka), rng.pose(0.5), rng.body(kb), rng.pose(0.5))).collect();
    let mut acc = 0.0;
    for i in 0..calls {
        let (a, pa, b, pb) = &list[i % list.len()];
        acc += if gradient { growth_function_with_gradient(a, pa, b, pb).sigma } else { growth_function(a, pa, b, pb) };
    }
    println!("{acc}");
}
