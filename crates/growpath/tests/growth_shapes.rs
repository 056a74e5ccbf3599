//! Growth distance of general convex bodies (spheres, capsules, cylinders, support maps, large
//! polytopes) by the GJK ray cast, against closed forms, bisection on the definition, and the
//! polytope closed form.

use std::sync::Arc;

use growpath::geometry::convex::{ConvexBody, ConvexError, Shape, SupportMap};
use growpath::geometry::growth::{growth_function, growth_function_closed_form, growth_function_closed_form_with_gradient, growth_function_with_gradient, penetration_growth_distance, PoseGradient};
use growpath::geometry::growth::raycast::{ray_cast, ray_cast_exact, ray_cast_with_gradient};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

mod common;
use common::Rng;

/// Apply the world twist `h (w, v)` to a pose: `x -> exp(h [w]) x + h v`.
fn moved(pose: &Isometry3<f64>, w: &Vector3<f64>, v: &Vector3<f64>, h: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(v * h), UnitQuaternion::from_scaled_axis(w * h)) * pose
}


/// Pair types of the tests.
const KINDS: [&str; 5] = ["sphere", "capsule", "box", "poly", "cylinder"];

type Pair = (ConvexBody, Isometry3<f64>, ConvexBody, Isometry3<f64>);

fn pairs(seed: u64, count: usize, ka: &str, kb: &str) -> Vec<Pair> {
    let mut rng = Rng(seed);
    (0..count)
        .map(|i| {
            let a = rng.body(ka);
            let b = rng.body(kb);
            let spread = if i % 2 == 0 { 0.3 } else { 1.0 };
            (a, rng.pose(spread), b, rng.pose(spread))
        })
        .collect()
}

fn rel(x: f64, y: f64) -> f64 {
    (x - y).abs() / x.abs().max(y.abs()).max(1.0)
}

/// `n·Δ / h_K(n)`: a lower bound of sigma* for every direction `n` (world frame).
fn ratio(a: &ConvexBody, pa: &Isometry3<f64>, b: &ConvexBody, pb: &Isometry3<f64>, n: &Vector3<f64>) -> f64 {
    let la = pa.rotation.inverse() * n;
    let lb = pb.rotation.inverse() * n;
    let ha = la.dot(&a.support_rel(&la, &mut 0));
    let hb = (-lb).dot(&b.support_rel(&-lb, &mut 0));
    n.dot(&((pb * b.seed()) - (pa * a.seed()))) / (ha + hb)
}

#[test]
fn sphere_pair_with_seeds_at_centres_is_distance_over_radii() {
    let mut rng = Rng(11);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let (ra, rb) = (rng.uniform(0.05, 0.5), rng.uniform(0.05, 0.5));
        let ca = Point3::from(rng.vec(0.3));
        let cb = Point3::from(rng.vec(0.3));
        let a = ConvexBody::sphere(ca, ra, ca).unwrap();
        let b = ConvexBody::sphere(cb, rb, cb).unwrap();
        let (pa, pb) = (rng.pose(1.0), rng.pose(1.0));
        let exact = ((pb * cb) - (pa * ca)).norm() / (ra + rb);
        let rc = ray_cast(&a, &pa, &b, &pb);
        assert!(rc.converged);
        worst = worst.max(rel(rc.sigma, exact));
    }
    println!("sphere-sphere, seeds at centres: max rel error {worst:.2e}");
    assert!(worst <= 1e-13);
}

/// Smallest sigma with the grown bodies meeting, by bisection on `meets(sigma)`.
fn bisect(meets: impl Fn(f64) -> bool) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    while !meets(hi) {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if meets(mid) {
            hi = mid
        } else {
            lo = mid
        }
    }
    hi
}

fn segment_point_distance(a: &Vector3<f64>, b: &Vector3<f64>, p: &Vector3<f64>) -> f64 {
    let e = b - a;
    let t = ((p - a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
    (p - (a + e * t)).norm()
}

/// Distance from a point to a solid cylinder (closed form).
fn cylinder_point_distance(c: &Vector3<f64>, u: &Vector3<f64>, h: f64, r: f64, p: &Vector3<f64>) -> f64 {
    let d = p - c;
    let s = d.dot(u);
    let rho = (d - u * s).norm();
    let (ds, dr) = ((s.abs() - h).max(0.0), (rho - r).max(0.0));
    ds.hypot(dr)
}

#[test]
fn off_centre_seeds_agree_with_bisection_on_the_definition() {
    // A(sigma) of a sphere is the sphere of radius sigma r about p + sigma (c - p); of a capsule
    // the capsule of radius sigma r on the grown segment; of a cylinder the cylinder with grown
    // centre, half-length and radius. Sphere/capsule/cylinder vs a sphere: a point distance.
    let mut rng = Rng(12);
    let mut worst = [0.0f64; 3];
    for (k, kind) in ["sphere", "capsule", "cylinder"].iter().enumerate() {
        for _ in 0..100 {
            let a = rng.body(kind);
            let b = rng.sphere();
            let (pa, pb) = (rng.pose(0.8), rng.pose(0.8));
            let sa = pa * a.seed();
            let sb = pb * b.seed();
            let Shape::Sphere { centre: cb, radius: rb } = b.shape().clone() else { unreachable!() };
            let cbw = pb * cb;
            let grow = |p: &Point3<f64>, s: &Point3<f64>, sigma: f64| s.coords + (p - s) * sigma;
            let reference = match a.shape().clone() {
                Shape::Sphere { centre, radius } => bisect(|sg| (grow(&(pa * centre), &sa, sg) - grow(&cbw, &sb, sg)).norm() <= sg * (radius + rb)),
                Shape::Capsule { a: e0, b: e1, radius } => bisect(|sg| {
                    segment_point_distance(&grow(&(pa * e0), &sa, sg), &grow(&(pa * e1), &sa, sg), &grow(&cbw, &sb, sg)) <= sg * (radius + rb)
                }),
                Shape::Cylinder { centre, axis, half_length, radius } => bisect(|sg| {
                    cylinder_point_distance(&grow(&(pa * centre), &sa, sg), &(pa.rotation * axis.into_inner()), sg * half_length, sg * radius, &grow(&cbw, &sb, sg)) <= sg * rb
                }),
                _ => unreachable!(),
            };
            let rc = ray_cast(&a, &pa, &b, &pb);
            worst[k] = worst[k].max(rel(rc.sigma, reference));
            // and the other way round
            let back = ray_cast(&b, &pb, &a, &pa);
            worst[k] = worst[k].max(rel(back.sigma, reference));
        }
    }
    println!("vs bisection: sphere {:.2e}, capsule {:.2e}, cylinder {:.2e}", worst[0], worst[1], worst[2]);
    assert!(worst.iter().all(|&w| w <= 1e-12));
}

#[test]
fn certified_interval_and_lower_bound_property_for_every_pair_type() {
    let mut rng = Rng(13);
    let mut stats = Vec::new();
    for (i, ka) in KINDS.iter().enumerate() {
        for kb in &KINDS[i..] {
            let mut worst_gap: f64 = 0.0;
            let mut worst_ratio: f64 = 0.0;
            let mut worst_plane: f64 = 0.0;
            let mut max_iter = 0;
            for (a, pa, b, pb) in pairs(100 + i as u64, 100, ka, kb) {
                let rc = ray_cast(&a, &pa, &b, &pb);
                assert!(rc.sigma_upper >= rc.sigma);
                worst_gap = worst_gap.max((rc.sigma_upper - rc.sigma) / rc.sigma);
                max_iter = max_iter.max(rc.iterations);
                // sigma* is the max of the ratio over directions: no direction beats it...
                for _ in 0..20 {
                    let n = rng.unit();
                    worst_ratio = worst_ratio.max((ratio(&a, &pa, &b, &pb, &n) - rc.sigma) / rc.sigma);
                }
                // ... and the returned normal attains it.
                worst_plane = worst_plane.max(rel(ratio(&a, &pa, &b, &pb, &rc.normal), rc.sigma));
            }
            stats.push(format!("{ka}-{kb}: gap {worst_gap:.1e}, ratio excess {worst_ratio:.1e}, normal {worst_plane:.1e}, iterations <= {max_iter}"));
            // Polytope parts end exactly; curved parts stop where floating point stalls, with
            // the certified interval reported (see raycast.rs).
            assert!(worst_gap <= 1e-12 && worst_ratio <= 1e-12, "{ka}-{kb}: gap {worst_gap}");
            assert!(worst_plane <= 1e-9, "{ka}-{kb}: {worst_plane}");
        }
    }
    println!("{}", stats.join("\n"));
}

#[test]
fn ray_cast_agrees_with_the_closed_form_on_boxes_and_polytopes() {
    for (ka, kb, count) in [("box", "box", 500), ("poly", "poly", 500), ("box", "poly", 300), ("poly300", "poly300", 40), ("poly300", "box", 40)] {
        let mut worst: f64 = 0.0;
        let mut worst_grad: f64 = 0.0;
        for (a, pa, b, pb) in pairs(7, count, ka, kb) {
            let rc = ray_cast(&a, &pa, &b, &pb);
            let cf = growth_function_closed_form(&a, &pa, &b, &pb);
            worst = worst.max(rel(rc.sigma, cf));
            let g1 = ray_cast_with_gradient(&a, &pa, &b, &pb);
            let g2 = growth_function_closed_form_with_gradient(&a, &pa, &b, &pb);
            let scale = 1.0f64.max(g2.grad_a.angular.norm()).max(g2.grad_a.linear.norm()).max(g2.grad_b.angular.norm());
            let e = [(g1.grad_a.angular - g2.grad_a.angular).norm(), (g1.grad_a.linear - g2.grad_a.linear).norm(), (g1.grad_b.angular - g2.grad_b.angular).norm(), (g1.grad_b.linear - g2.grad_b.linear).norm()];
            worst_grad = worst_grad.max(e.iter().fold(0.0, |m: f64, x| m.max(*x)) / scale);
        }
        println!("{ka}-{kb}: ray cast vs closed form: sigma {worst:.2e}, gradient {worst_grad:.2e}");
        assert!(worst <= 1e-12, "{ka}-{kb}: {worst}");
        assert!(worst_grad <= 1e-7, "{ka}-{kb}: {worst_grad}");
    }
}

fn fd_gradient(a: &ConvexBody, pa: &Isometry3<f64>, b: &ConvexBody, pb: &Isometry3<f64>, h: f64) -> (PoseGradient, PoseGradient) {
    fd_gradient_of(&|pa2, pb2| growth_function(a, pa2, b, pb2), pa, pb, h)
}

/// Central differences of `f(pose_a, pose_b)` along the world twists of each body.
fn fd_gradient_of(f: &dyn Fn(&Isometry3<f64>, &Isometry3<f64>) -> f64, pa: &Isometry3<f64>, pb: &Isometry3<f64>, h: f64) -> (PoseGradient, PoseGradient) {
    let mut ga = PoseGradient::default();
    let mut gb = PoseGradient::default();
    for k in 0..3 {
        let e = Vector3::ith(k, 1.0);
        let z = Vector3::zeros();
        ga.angular[k] = (f(&moved(pa, &e, &z, h), pb) - f(&moved(pa, &e, &z, -h), pb)) / (2.0 * h);
        ga.linear[k] = (f(&moved(pa, &z, &e, h), pb) - f(&moved(pa, &z, &e, -h), pb)) / (2.0 * h);
        gb.angular[k] = (f(pa, &moved(pb, &e, &z, h)) - f(pa, &moved(pb, &e, &z, -h))) / (2.0 * h);
        gb.linear[k] = (f(pa, &moved(pb, &z, &e, h)) - f(pa, &moved(pb, &z, &e, -h))) / (2.0 * h);
    }
    (ga, gb)
}

#[test]
fn gradients_match_finite_differences_for_every_pair_type() {
    let mut report = Vec::new();
    for (i, ka) in KINDS.iter().enumerate() {
        for kb in &KINDS[i..] {
            let mut errors: Vec<f64> = Vec::new();
            for (a, pa, b, pb) in pairs(200 + i as u64, 40, ka, kb) {
                let g = growth_function_with_gradient(&a, &pa, &b, &pb);
                assert!(rel(g.sigma, growth_function(&a, &pa, &b, &pb)) <= 1e-12);
                let (fa, fb) = fd_gradient(&a, &pa, &b, &pb, 1e-6);
                let scale = 1.0f64.max(fa.angular.norm()).max(fa.linear.norm()).max(fb.angular.norm()).max(fb.linear.norm());
                let e = [(g.grad_a.angular - fa.angular).norm(), (g.grad_a.linear - fa.linear).norm(), (g.grad_b.angular - fb.angular).norm(), (g.grad_b.linear - fb.linear).norm()];
                errors.push(e.iter().fold(0.0, |m: f64, x| m.max(*x)) / scale);
            }
            errors.sort_by(f64::total_cmp);
            // Kinks (a contact changing type within the FD step) can spoil a few; require the
            // 95th percentile tight and report the worst.
            let p95 = errors[(errors.len() * 95) / 100 - 1];
            report.push(format!("{ka}-{kb}: FD error median {:.1e}, p95 {p95:.1e}, max {:.1e}", errors[errors.len() / 2], errors[errors.len() - 1]));
            // Central differences with h = 1e-6 on curved bodies: truncation ~1e-6.
            assert!(p95 <= 1e-5, "{ka}-{kb}: {p95}");
        }
    }
    println!("{}", report.join("\n"));
}

/// Largest difference of two pose gradients relative to the larger of 1 and their size.
fn gradient_error(g: &(PoseGradient, PoseGradient), f: &(PoseGradient, PoseGradient)) -> f64 {
    let scale = [f.0.angular, f.0.linear, f.1.angular, f.1.linear].iter().fold(1.0f64, |m, v| m.max(v.norm()));
    let e = [(g.0.angular - f.0.angular).norm(), (g.0.linear - f.0.linear).norm(), (g.1.angular - f.1.angular).norm(), (g.1.linear - f.1.linear).norm()];
    e.iter().fold(0.0, |m: f64, x| m.max(*x)) / scale
}

#[test]
fn curved_pair_gradients_match_finite_differences_to_1e_8() {
    // The gradient comes from the polished (exact) normal; the differences are taken of the
    // polished value (`ray_cast_exact`, exact to rounding; the plain value stops at the certified
    // 1e-12, whose noise central differences would amplify to 1e-12/h). Central differences with
    // h = 1e-5 have a truncation error ~1e-10; a pair whose contact changes type within the step
    // (a kink) shows as a disagreement of the steps h and h/2 and is counted, not compared.
    let mut report = Vec::new();
    for (i, ka) in ["sphere", "capsule", "cylinder"].iter().enumerate() {
        for kb in KINDS {
            let mut worst: f64 = 0.0;
            let mut kinks = 0;
            let count = 60;
            for (a, pa, b, pb) in pairs(400 + i as u64, count, ka, kb) {
                let g = growth_function_with_gradient(&a, &pa, &b, &pb);
                let exact = |pa2: &Isometry3<f64>, pb2: &Isometry3<f64>| ray_cast_exact(&a, pa2, &b, pb2).sigma;
                let f1 = fd_gradient_of(&exact, &pa, &pb, 1e-5);
                let f2 = fd_gradient_of(&exact, &pa, &pb, 5e-6);
                if gradient_error(&f1, &f2) > 1e-9 {
                    kinks += 1;
                    continue;
                }
                worst = worst.max(gradient_error(&(g.grad_a, g.grad_b), &f2));
            }
            report.push(format!("{ka}-{kb}: max FD error {worst:.1e}, kinks {kinks} / {count}"));
            assert!(worst <= 1e-8, "{ka}-{kb}: {worst:.2e}");
            assert!(kinks <= count / 10, "{ka}-{kb}: {kinks} kinks");
        }
    }
    println!("{}", report.join("\n"));
}

#[test]
fn symmetric_and_invariant_for_every_pair_type() {
    let mut rng = Rng(21);
    for (i, ka) in KINDS.iter().enumerate() {
        for kb in &KINDS[i..] {
            for (a, pa, b, pb) in pairs(300 + i as u64, 40, ka, kb) {
                let s = growth_function(&a, &pa, &b, &pb);
                assert!(rel(s, growth_function(&b, &pb, &a, &pa)) <= 1e-12, "{ka}-{kb}");
                let m = rng.pose(3.0);
                assert!(rel(s, growth_function(&a, &(m * pa), &b, &(m * pb))) <= 1e-12, "{ka}-{kb}");
            }
        }
    }
}

#[test]
fn penetration_uses_half_diameters_of_each_shape() {
    let o = Point3::origin();
    let s = ConvexBody::sphere(o, 0.3, o).unwrap();
    assert_eq!(s.half_diameter(), 0.3);
    let c = ConvexBody::capsule(Point3::new(-0.2, 0.0, 0.0), Point3::new(0.2, 0.0, 0.0), 0.1, o).unwrap();
    assert!((c.half_diameter() - 0.3).abs() < 1e-15);
    let y = ConvexBody::cylinder(o, Vector3::z(), 0.4, 0.3, o).unwrap();
    assert!((y.half_diameter() - 0.5).abs() < 1e-15);
    // Two unit-free spheres 0.4 apart, radii 0.3: sigma* = 0.4 / 0.6.
    let pb = Isometry3::translation(0.4, 0.0, 0.0);
    let dp = penetration_growth_distance(&s, &Isometry3::identity(), &s, &pb);
    assert!((dp - 0.6 * (1.0 - 0.4 / 0.6)).abs() < 1e-14, "{dp}");
    assert_eq!(penetration_growth_distance(&s, &Isometry3::identity(), &s, &Isometry3::translation(0.7, 0.0, 0.0)), 0.0);
}

#[test]
fn seeds_must_be_strictly_inside() {
    let o = Point3::origin();
    assert_eq!(ConvexBody::sphere(o, 0.3, Point3::new(0.3, 0.0, 0.0)).unwrap_err(), ConvexError::SeedNotInterior);
    assert!(ConvexBody::sphere(o, 0.3, Point3::new(0.2999, 0.0, 0.0)).is_ok());
    let (a, b) = (Point3::new(0.0, 0.0, -0.5), Point3::new(0.0, 0.0, 0.5));
    assert!(ConvexBody::capsule(a, b, 0.1, Point3::new(0.0, 0.0, 0.59)).is_ok());
    assert_eq!(ConvexBody::capsule(a, b, 0.1, Point3::new(0.0, 0.1, 0.0)).unwrap_err(), ConvexError::SeedNotInterior);
    assert!(ConvexBody::cylinder(o, Vector3::z(), 0.5, 0.1, Point3::new(0.0, 0.09, 0.49)).is_ok());
    assert_eq!(ConvexBody::cylinder(o, Vector3::z(), 0.5, 0.1, Point3::new(0.0, 0.0, 0.5)).unwrap_err(), ConvexError::SeedNotInterior);
    assert_eq!(ConvexBody::cylinder(o, Vector3::z(), 0.5, 0.1, Point3::new(0.1, 0.0, 0.0)).unwrap_err(), ConvexError::SeedNotInterior);
    assert!(matches!(ConvexBody::sphere(o, -1.0, o), Err(ConvexError::BadSize(_))));
    assert!(matches!(ConvexBody::cylinder(o, Vector3::zeros(), 0.5, 0.1, o), Err(ConvexError::BadSize(_))));
}

/// An ellipsoid `x^T diag(1/a^2) x <= 1` through its support mapping.
#[derive(Debug)]
struct Ellipsoid(Vector3<f64>);
impl SupportMap for Ellipsoid {
    fn support_point(&self, m: &Vector3<f64>) -> Point3<f64> {
        let a2m = self.0.component_mul(&self.0).component_mul(m);
        Point3::from(a2m / (m.dot(&a2m)).sqrt())
    }
}

/// A curved custom body may stop before the tolerance (the polish needs a body's `core ⊕ curved`
/// form, which custom support maps do not give); the sphere given
/// as a support map must still bracket the exact sphere, and the ellipsoid its two spheres.
#[test]
fn custom_support_map_brackets_the_sphere_and_the_ellipsoid() {
    let mut rng = Rng(31);
    for _ in 0..50 {
        let r = rng.uniform(0.1, 0.4);
        let seed = Point3::from(rng.point_in_ball(0.5 * r));
        let ball = ConvexBody::from_support_map(Arc::new(Ellipsoid(Vector3::repeat(r))), seed, r, (Point3::origin(), r), (Point3::origin(), r)).unwrap();
        let sphere = ConvexBody::sphere(Point3::origin(), r, seed).unwrap();
        let other = rng.capsule();
        let (pa, pb) = (rng.pose(0.6), rng.pose(0.6));
        let exact = growth_function(&sphere, &pa, &other, &pb);
        let cast = ray_cast(&ball, &pa, &other, &pb);
        assert!(cast.sigma <= exact * (1.0 + 1e-12) && exact <= cast.sigma_upper * (1.0 + 1e-12));
        // An ellipsoid inside that ball and containing the ball of its smallest semi-axis.
        let axes = Vector3::new(r, rng.uniform(0.6, 1.0) * r, 0.6 * r);
        let ell = ConvexBody::from_support_map(Arc::new(Ellipsoid(axes)), Point3::origin(), r, (Point3::origin(), 0.6 * r), (Point3::origin(), r)).unwrap();
        let s_ell = growth_function(&ell, &pa, &other, &pb);
        let s_out = growth_function(&ConvexBody::sphere(Point3::origin(), r, Point3::origin()).unwrap(), &pa, &other, &pb);
        let s_in = growth_function(&ConvexBody::sphere(Point3::origin(), 0.6 * r, Point3::origin()).unwrap(), &pa, &other, &pb);
        let upper_ell = ray_cast(&ell, &pa, &other, &pb).sigma_upper;
        assert!(s_ell <= s_in * (1.0 + 1e-12) && s_out <= upper_ell * (1.0 + 1e-12));
    }
}

