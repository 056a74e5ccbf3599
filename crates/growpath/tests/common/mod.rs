//! Shared by the growth tests: a small deterministic generator (no extra crate) and random bodies.
#![allow(dead_code)]

use growpath::geometry::convex::ConvexBody;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// Small deterministic generator (xorshift64*), so that the tests need no extra crate.
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    pub fn vec(&mut self, s: f64) -> Vector3<f64> {
        Vector3::new(self.uniform(-s, s), self.uniform(-s, s), self.uniform(-s, s))
    }
    pub fn unit(&mut self) -> Vector3<f64> {
        loop {
            let v = self.vec(1.0);
            let n = v.norm();
            if n > 0.1 && n < 1.0 {
                return v / n;
            }
        }
    }
    pub fn rotation(&mut self) -> UnitQuaternion<f64> {
        let q = nalgebra::Quaternion::new(self.uniform(-1.0, 1.0), self.uniform(-1.0, 1.0), self.uniform(-1.0, 1.0), self.uniform(-1.0, 1.0));
        UnitQuaternion::from_quaternion(q)
    }
    pub fn pose(&mut self, s: f64) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.vec(s)), self.rotation())
    }
    /// A random seed strictly inside the body: a vertex mix pulled towards the centroid.
    pub fn seed(&mut self, vertices: &[Point3<f64>]) -> Point3<f64> {
        let w: Vec<f64> = vertices.iter().map(|_| self.next() + 0.05).collect();
        let sw: f64 = w.iter().sum();
        let mix = vertices.iter().zip(&w).fold(Vector3::zeros(), |acc, (v, wi)| acc + v.coords * (*wi / sw));
        let c = vertices.iter().fold(Vector3::zeros(), |acc, v| acc + v.coords) / vertices.len() as f64;
        let t = self.uniform(0.0, 0.9);
        Point3::from(c + (mix - c) * t)
    }
    pub fn random_box(&mut self) -> ConvexBody {
        let he = Vector3::new(self.uniform(0.05, 0.6), self.uniform(0.05, 0.6), self.uniform(0.05, 0.6));
        let local = self.pose(0.3);
        let u = Vector3::new(self.uniform(-0.9, 0.9), self.uniform(-0.9, 0.9), self.uniform(-0.9, 0.9));
        let seed = local * Point3::from(he.component_mul(&u));
        ConvexBody::cuboid(&local, &he, seed)
    }
    /// Random points on an ellipsoid: all of them are vertices of their hull.
    pub fn random_polytope(&mut self, n: usize) -> ConvexBody {
        let axes = Vector3::new(self.uniform(0.1, 0.6), self.uniform(0.1, 0.6), self.uniform(0.1, 0.6));
        let c = self.vec(0.2);
        let vertices: Vec<Point3<f64>> = (0..n).map(|_| Point3::from(c + self.unit().component_mul(&axes))).collect();
        let seed = self.seed(&vertices);
        ConvexBody::from_vertices(vertices, seed).expect("random points on an ellipsoid make a polytope")
    }
    pub fn point_in_ball(&mut self, r: f64) -> Vector3<f64> {
        loop {
            let v = self.vec(r);
            if v.norm() < r {
                return v;
            }
        }
    }
    pub fn sphere(&mut self) -> ConvexBody {
        let c = Point3::from(self.vec(0.2));
        let r = self.uniform(0.05, 0.5);
        let seed = c + self.point_in_ball(0.9 * r);
        ConvexBody::sphere(c, r, seed).unwrap()
    }
    pub fn capsule(&mut self) -> ConvexBody {
        let a = Point3::from(self.vec(0.3));
        let b = Point3::from(self.vec(0.3));
        let r = self.uniform(0.05, 0.3);
        let t = self.next();
        let seed = a + (b - a) * t + self.point_in_ball(0.9 * r);
        ConvexBody::capsule(a, b, r, seed).unwrap()
    }
    /// A cylinder with a random axis and a seed anywhere inside (up to 0.9 of the way out).
    pub fn cylinder(&mut self) -> ConvexBody {
        let c = Point3::from(self.vec(0.2));
        let axis = self.unit();
        let (h, r) = (self.uniform(0.05, 0.5), self.uniform(0.05, 0.4));
        let mut y = self.point_in_ball(0.9 * r);
        y -= axis * axis.dot(&y);
        let seed = c + axis * (h * self.uniform(-0.9, 0.9)) + y;
        ConvexBody::cylinder(c, axis, h, r, seed).unwrap()
    }
    pub fn body(&mut self, kind: &str) -> ConvexBody {
        match kind {
            "sphere" => self.sphere(),
            "capsule" => self.capsule(),
            "cylinder" => self.cylinder(),
            "box" => self.random_box(),
            "poly" => self.random_polytope(12),
            "poly300" => self.random_polytope(300),
            _ => unreachable!(),
        }
    }
}
