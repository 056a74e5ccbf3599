//! Convex bodies with a seed point: the links `R_i` and obstacles `O_j` of Park (1997),
//! section 2, whose growth models `A(sigma) = { p + sigma (x - p) : x in A }` define the growth
//! distance (see `growth`).
//!
//! A body is a polytope (vertices, faces, edges), a sphere, a capsule, a cylinder, or any convex
//! body given by its support mapping ([`SupportMap`]). Every body has a support mapping
//! (`support_rel`), which is all the iterative growth distance needs; polytopes also keep the
//! face and edge data of the closed form. `d`, half the body's diameter (the scale of the
//! penetration growth distance `D^P`), is: for a polytope half the largest vertex-to-vertex
//! distance (half the diagonal for a box), for a sphere its radius, for a capsule its
//! half-length plus its radius, for a cylinder `sqrt(half_length^2 + radius^2)`; for a custom
//! body the value given to [`ConvexBody::from_support_map`].

use std::sync::Arc;

use nalgebra::{Isometry3, Matrix3, Point3, Unit, Vector3};

/// A convex compact body given by its support mapping, in its local frame: for a direction `m`
/// (not necessarily unit, never zero), a point `x` of the body with `m·x = max_{y in body} m·y`.
pub trait SupportMap: Send + Sync + std::fmt::Debug {
    fn support_point(&self, m: &Vector3<f64>) -> Point3<f64>;
    /// Unit tangent directions (local frame, at most 2, linearly independent) of the face of
    /// the body on which `m` (unit) is an outward normal, if that face is more than a point:
    /// the gradient of the growth function needs them where the body is flat. Default: none
    /// (strictly convex bodies).
    fn support_face_tangents(&self, _m: &Vector3<f64>) -> Vec<Vector3<f64>> {
        Vec::new()
    }
}

/// What kind of convex body a [`ConvexBody`] is (local frame).
#[derive(Clone, Debug)]
pub enum Shape {
    /// A convex polytope: the vertices, faces and edges of the body.
    Polytope,
    /// `{ x : |x - centre| <= radius }`.
    Sphere { centre: Point3<f64>, radius: f64 },
    /// The points within `radius` of the segment `[a, b]`.
    Capsule { a: Point3<f64>, b: Point3<f64>, radius: f64 },
    /// `centre + s axis + y`, `|s| <= half_length`, `y ⊥ axis`, `|y| <= radius`.
    Cylinder { centre: Point3<f64>, axis: Unit<Vector3<f64>>, half_length: f64, radius: f64 },
    /// Any convex body through its support mapping, with a ball inside it (`inner_centre`,
    /// `inner_radius`) that certifies seeds and scales the stopping bound of the ray cast.
    Custom { map: Arc<dyn SupportMap>, inner_centre: Point3<f64>, inner_radius: f64 },
}

/// The curved summand of a body that is `core ⊕ curved`, the core a polytope, a segment or a
/// point: `h(m) = h_core(m) + h_curved(m)`. Spheres are their centre ⊕ a ball, capsules their
/// segment ⊕ a ball, cylinders their axis segment ⊕ a disc; polytopes have no curved part.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Curved {
    /// Polytopes: `h_curved = 0`.
    None,
    /// The ball of this radius about the origin: `h = r|m|`.
    Ball(f64),
    /// The disc of this radius about the origin, orthogonal to the unit axis: `h = r|m - (m·a)a|`.
    Disc(Vector3<f64>, f64),
}

/// Why a set of vertices or a seed point does not make a valid convex body.
#[derive(Clone, Debug, PartialEq)]
pub enum ConvexError {
    /// Fewer than four vertices, or vertices that are not finite numbers.
    TooFewVertices(usize),
    /// All vertices lie in a plane (or on a line): the body has no interior.
    Degenerate,
    /// Vertex `index` lies inside the hull of the others, so the list is not the vertex set of a
    /// convex polytope.
    NotConvex { index: usize },
    /// The seed point is not strictly inside the body.
    SeedNotInterior,
    /// A sphere, capsule or cylinder with a non-positive or non-finite size.
    BadSize(&'static str),
}

impl std::fmt::Display for ConvexError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConvexError::TooFewVertices(n) => write!(f, "a polytope needs at least 4 finite vertices, got {n}"),
            ConvexError::Degenerate => write!(f, "the vertices are coplanar: the polytope has no interior"),
            ConvexError::NotConvex { index } => write!(f, "vertex {index} lies inside the hull of the others: not a convex polytope's vertex set"),
            ConvexError::SeedNotInterior => write!(f, "the seed point is not strictly inside the body"),
            ConvexError::BadSize(what) => write!(f, "{what}"),
        }
    }
}

impl std::error::Error for ConvexError {}

/// A parallelepiped `centre + sum_k t_k g_k`, `t_k in [-1, 1]` (a box when the generators are
/// orthogonal), whose support function has a closed form: `h(m) = m·centre + sum_k |m·g_k|`.
#[derive(Clone, Debug)]
pub(crate) struct Parallelepiped {
    /// Centre minus the seed point (local frame).
    pub(crate) centre_rel: Vector3<f64>,
    /// Half-edge generators.
    pub(crate) gens: [Vector3<f64>; 3],
    /// The same as a cuboid, when the generators are orthogonal and along the face axes and
    /// edge directions of the body (in their order): the box-box growth solve then works in
    /// the box's own axes.
    pub(crate) cuboid: Option<Cuboid>,
}

/// A parallelepiped with orthogonal generators `g_k = half_k u_k`, in the basis `U = [u_0 u_1 u_2]`.
#[derive(Clone, Debug)]
pub(crate) struct Cuboid {
    /// `U`, the unit axes as columns (local frame).
    pub(crate) axes: Matrix3<f64>,
    /// Half extents `half_k = u_k·g_k`.
    pub(crate) half: Vector3<f64>,
    /// `Uᵀ centre_rel`, the centre minus the seed in the box's axes.
    pub(crate) centre: Vector3<f64>,
}

impl Cuboid {
    fn new(p: &Parallelepiped, face_axes: &[Vector3<f64>], edge_directions: &[Unit<Vector3<f64>>]) -> Option<Cuboid> {
        if face_axes.len() != 3 || edge_directions.len() != 3 {
            return None;
        }
        for k in 0..3 {
            let u = &face_axes[k];
            let g = &p.gens[k];
            if edge_directions[k].as_ref() != u || (u * u.dot(g) - g).norm() > 1e-12 * g.norm() || u.dot(&face_axes[(k + 1) % 3]).abs() > 1e-12 {
                return None;
            }
        }
        let axes = Matrix3::from_columns(&[face_axes[0], face_axes[1], face_axes[2]]);
        let half = Vector3::new(face_axes[0].dot(&p.gens[0]), face_axes[1].dot(&p.gens[1]), face_axes[2].dot(&p.gens[2]));
        Some(Cuboid { centre: axes.transpose() * p.centre_rel, axes, half })
    }
}

/// An edge of the polytope: its unit direction (local frame) and the outward unit normals of its
/// two faces (for the Gauss-map test of edge-edge candidates).
#[derive(Clone, Copy, Debug)]
pub(crate) struct EdgeInfo {
    pub(crate) dir: Vector3<f64>,
    pub(crate) n1: Vector3<f64>,
    pub(crate) n2: Vector3<f64>,
    /// `n2 × n1`, the normal of the plane of the edge's Gauss-map arc.
    pub(crate) arc_normal: Vector3<f64>,
}

/// A convex body in its own (local) frame, with a seed point in its interior.
///
/// For a polytope it stores what the closed-form growth distance needs: outward unit face
/// normals and edge directions (each direction once); for the other shapes those lists are
/// empty. Every body stores `d`, half the body's diameter (see the module documentation), the
/// scale of the penetration growth distance.
#[derive(Clone, Debug)]
pub struct ConvexBody {
    shape: Shape,
    vertices: Vec<Point3<f64>>,
    /// Vertex adjacency of the hull (polytopes with at least `HILL_CLIMB_MIN` vertices): the
    /// support mapping then climbs along edges instead of looping over all vertices.
    pub(crate) adjacency: Vec<Vec<u32>>,
    seed: Point3<f64>,
    face_normals: Vec<Unit<Vector3<f64>>>,
    edge_directions: Vec<Unit<Vector3<f64>>>,
    half_diameter: f64,
    /// `face_offsets[k] = max_x n_k·x` (local frame), so face k lies in `n_k·x = face_offsets[k]`.
    face_offsets: Vec<f64>,
    /// Face normals with antiparallel duplicates removed: the separating-axis candidates.
    pub(crate) face_axes: Vec<Vector3<f64>>,
    /// Every edge with its two face normals.
    pub(crate) edges: Vec<EdgeInfo>,
    /// Vertices minus the seed point.
    pub(crate) rel_vertices: Vec<Vector3<f64>>,
    /// Closed-form support when the body is a parallelepiped (boxes).
    pub(crate) parallelepiped: Option<Parallelepiped>,
    /// `min_k (face_offsets[k] - n_k·seed)`: radius of the largest ball about the seed inside.
    pub(crate) inner_radius: f64,
    /// `max_i |v_i - seed|`: radius of the smallest ball about the seed containing the body.
    pub(crate) outer_radius: f64,
    /// Centre (mean of the vertices, local frame) and radius of a ball containing the body,
    /// independent of the seed: the broad phase of the growth distance.
    pub(crate) ball_centre: Point3<f64>,
    pub(crate) ball_radius: f64,
    /// Length scale (bounding-box diagonal) for relative tolerances.
    scale: f64,
}

/// Relative tolerance (times the body's scale) for "a point lies on a plane" in hull building.
const PLANE_TOL: f64 = 1e-10;
/// Relative tolerance (times the body's scale) for "the seed is strictly inside".
const SEED_TOL: f64 = 1e-12;
/// From this many vertices on, the support mapping of a polytope climbs the vertex graph.
pub(crate) const HILL_CLIMB_MIN: usize = 32;

impl ConvexBody {
    /// A box with the given half extents, placed by `pose` in the local frame, and a seed point.
    ///
    /// Panics if the half extents are not positive or the seed is not strictly inside.
    pub fn cuboid(pose: &Isometry3<f64>, half_extents: &Vector3<f64>, seed: Point3<f64>) -> Self {
        assert!(
            half_extents.iter().all(|&h| h > 0.0 && h.is_finite()),
            "ConvexBody::cuboid: half extents must be positive and finite, got {half_extents:?}"
        );
        let rot = pose.rotation.to_rotation_matrix();
        let axes = [rot.matrix().column(0).into_owned(), rot.matrix().column(1).into_owned(), rot.matrix().column(2).into_owned()];
        let centre = Point3::from(pose.translation.vector);
        let gens = [axes[0] * half_extents.x, axes[1] * half_extents.y, axes[2] * half_extents.z];
        let mut vertices = Vec::with_capacity(8);
        for i in 0..8 {
            let s = |b: usize| if i >> b & 1 == 1 { 1.0 } else { -1.0 };
            vertices.push(centre + gens[0] * s(0) + gens[1] * s(1) + gens[2] * s(2));
        }
        let mut face_normals = Vec::with_capacity(6);
        let mut face_offsets = Vec::with_capacity(6);
        for k in 0..3 {
            for sign in [1.0, -1.0] {
                let n = axes[k] * sign;
                face_normals.push(Unit::new_unchecked(n));
                face_offsets.push(n.dot(&centre.coords) + half_extents[k]);
            }
        }
        let mut edges = Vec::with_capacity(12);
        for k in 0..3 {
            let (i, j) = ((k + 1) % 3, (k + 2) % 3);
            for (si, sj) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                let (n1, n2) = (axes[i] * si, axes[j] * sj);
                edges.push(EdgeInfo { dir: axes[k], n1, n2, arc_normal: n2.cross(&n1) });
            }
        }
        let half_diameter = half_extents.norm();
        let scale = 2.0 * half_diameter;
        let mut body = ConvexBody {
            shape: Shape::Polytope,
            vertices,
            adjacency: Vec::new(),
            seed,
            face_normals,
            edge_directions: axes.iter().map(|a| Unit::new_unchecked(*a)).collect(),
            half_diameter,
            face_offsets,
            face_axes: axes.to_vec(),
            edges,
            rel_vertices: Vec::new(),
            parallelepiped: Some(Parallelepiped { centre_rel: Vector3::zeros(), gens, cuboid: None }),
            inner_radius: 0.0,
            outer_radius: 0.0,
            ball_centre: Point3::origin(),
            ball_radius: 0.0,
            scale,
        };
        body.set_seed(seed).expect("ConvexBody::cuboid: the seed point is not strictly inside the box");
        body
    }

    /// The convex polytope with these vertices (local frame) and seed point.
    ///
    /// Every given vertex must be a vertex of the convex hull (not inside it, not in the interior
    /// of one of its faces or edges, not a repeat), within a tolerance relative to the body's size.
    pub fn from_vertices(vertices: Vec<Point3<f64>>, seed: Point3<f64>) -> Result<Self, ConvexError> {
        if vertices.len() < 4 || vertices.iter().any(|v| !v.coords.iter().all(|c| c.is_finite())) {
            return Err(ConvexError::TooFewVertices(vertices.len()));
        }
        if !seed.coords.iter().all(|c| c.is_finite()) {
            return Err(ConvexError::SeedNotInterior);
        }
        let hull = hull::Hull::build(&vertices)?;
        let scale = hull.scale;
        let on_tol = 10.0 * PLANE_TOL * scale;
        // Every given vertex must be a genuine vertex: no repeats, and the faces through it must
        // have normals of rank 3 (one face: inside a face; two: inside an edge; none: interior).
        for i in 0..vertices.len() {
            for j in 0..i {
                if (vertices[i] - vertices[j]).norm() <= on_tol {
                    return Err(ConvexError::NotConvex { index: i });
                }
            }
            let through: Vec<&Vector3<f64>> =
                hull.normals.iter().zip(&hull.offsets).filter(|(n, o)| (n.dot(&vertices[i].coords) - *o).abs() <= on_tol).map(|(n, _)| n).collect();
            if !rank3(&through) {
                return Err(ConvexError::NotConvex { index: i });
            }
        }
        let mut face_axes: Vec<Vector3<f64>> = Vec::new();
        for n in &hull.normals {
            if !face_axes.iter().any(|a| a.dot(n).abs() > 1.0 - 1e-12) {
                face_axes.push(*n);
            }
        }
        let mut edge_directions: Vec<Unit<Vector3<f64>>> = Vec::new();
        let mut edges = Vec::with_capacity(hull.edges.len());
        for &(f1, f2) in &hull.edges {
            let (n1, n2) = (hull.normals[f1], hull.normals[f2]);
            let dir = n1.cross(&n2).normalize();
            if !edge_directions.iter().any(|e| e.dot(&dir).abs() > 1.0 - 1e-12) {
                edge_directions.push(Unit::new_unchecked(dir));
            }
            edges.push(EdgeInfo { dir, n1, n2, arc_normal: n2.cross(&n1) });
        }
        let mut half_diameter: f64 = 0.0;
        for i in 0..vertices.len() {
            for j in 0..i {
                half_diameter = half_diameter.max((vertices[i] - vertices[j]).norm());
            }
        }
        half_diameter *= 0.5;
        let parallelepiped = detect_parallelepiped(&vertices, &hull.normals, &edge_directions, scale);
        let adjacency = if vertices.len() >= HILL_CLIMB_MIN { hull.adjacency.clone() } else { Vec::new() };
        let mut body = ConvexBody {
            shape: Shape::Polytope,
            vertices,
            adjacency,
            seed,
            face_normals: hull.normals.iter().map(|n| Unit::new_unchecked(*n)).collect(),
            edge_directions,
            half_diameter,
            face_offsets: hull.offsets.clone(),
            face_axes,
            edges,
            rel_vertices: Vec::new(),
            parallelepiped,
            inner_radius: 0.0,
            outer_radius: 0.0,
            ball_centre: Point3::origin(),
            ball_radius: 0.0,
            scale,
        };
        body.set_seed(seed)?;
        Ok(body)
    }

    /// The ball `|x - centre| <= radius` with a seed point strictly inside (`|seed - centre| < radius`).
    pub fn sphere(centre: Point3<f64>, radius: f64, seed: Point3<f64>) -> Result<Self, ConvexError> {
        if !(radius > 0.0 && radius.is_finite()) || !centre.coords.iter().all(|c| c.is_finite()) {
            return Err(ConvexError::BadSize("a sphere needs a finite centre and a positive finite radius"));
        }
        Self::primitive(Shape::Sphere { centre, radius }, seed, radius, centre, radius, 2.0 * radius)
    }

    /// The capsule of the points within `radius` of the segment `[a, b]` (`a == b` gives a
    /// sphere), with a seed point strictly inside (closer than `radius` to the segment).
    pub fn capsule(a: Point3<f64>, b: Point3<f64>, radius: f64, seed: Point3<f64>) -> Result<Self, ConvexError> {
        if !(radius > 0.0 && radius.is_finite()) || !a.coords.iter().chain(b.coords.iter()).all(|c| c.is_finite()) {
            return Err(ConvexError::BadSize("a capsule needs finite end points and a positive finite radius"));
        }
        let half = 0.5 * (b - a).norm();
        let mid = Point3::from((a.coords + b.coords) * 0.5);
        Self::primitive(Shape::Capsule { a, b, radius }, seed, half + radius, mid, half + radius, 2.0 * (half + radius))
    }

    /// The solid cylinder `centre + s axis + y` (`|s| <= half_length`, `y ⊥ axis`,
    /// `|y| <= radius`), with a seed point strictly inside.
    pub fn cylinder(centre: Point3<f64>, axis: Vector3<f64>, half_length: f64, radius: f64, seed: Point3<f64>) -> Result<Self, ConvexError> {
        if !(radius > 0.0 && radius.is_finite() && half_length > 0.0 && half_length.is_finite()) || !centre.coords.iter().all(|c| c.is_finite()) {
            return Err(ConvexError::BadSize("a cylinder needs a finite centre and a positive finite radius and half-length"));
        }
        if !(axis.norm() > 0.0 && axis.iter().all(|c| c.is_finite())) {
            return Err(ConvexError::BadSize("a cylinder needs a non-zero finite axis"));
        }
        let d = half_length.hypot(radius);
        Self::primitive(Shape::Cylinder { centre, axis: Unit::new_normalize(axis), half_length, radius }, seed, d, centre, d, 2.0 * d)
    }

    /// Any convex body given by its support mapping, with `half_diameter` (`d` of `D^P`, half
    /// the body's width in its widest direction), a ball inside the body (`inner`: centre and
    /// radius) and a ball containing it (`outer`), all supplied by the caller. Seeds must lie
    /// strictly inside the inner ball (a sufficient test of "strictly inside the body").
    pub fn from_support_map(map: Arc<dyn SupportMap>, seed: Point3<f64>, half_diameter: f64, inner: (Point3<f64>, f64), outer: (Point3<f64>, f64)) -> Result<Self, ConvexError> {
        if !(half_diameter > 0.0 && half_diameter.is_finite() && inner.1 > 0.0 && inner.1.is_finite() && outer.1 > 0.0 && outer.1.is_finite()) {
            return Err(ConvexError::BadSize("a support-mapped body needs a positive finite half diameter and inner and outer ball radii"));
        }
        Self::primitive(Shape::Custom { map, inner_centre: inner.0, inner_radius: inner.1 }, seed, half_diameter, outer.0, outer.1, 2.0 * half_diameter)
    }

    fn primitive(shape: Shape, seed: Point3<f64>, half_diameter: f64, ball_centre: Point3<f64>, ball_radius: f64, scale: f64) -> Result<Self, ConvexError> {
        let mut body = ConvexBody {
            shape,
            vertices: Vec::new(),
            adjacency: Vec::new(),
            seed,
            face_normals: Vec::new(),
            edge_directions: Vec::new(),
            half_diameter,
            face_offsets: Vec::new(),
            face_axes: Vec::new(),
            edges: Vec::new(),
            rel_vertices: Vec::new(),
            parallelepiped: None,
            inner_radius: 0.0,
            outer_radius: 0.0,
            ball_centre,
            ball_radius,
            scale,
        };
        body.set_seed(seed)?;
        Ok(body)
    }

    /// The same body with another seed point.
    pub fn with_seed(&self, seed: Point3<f64>) -> Result<Self, ConvexError> {
        let mut body = self.clone();
        body.set_seed(seed)?;
        Ok(body)
    }

    fn set_seed(&mut self, seed: Point3<f64>) -> Result<(), ConvexError> {
        if !self.contains_in_interior(&seed) {
            return Err(ConvexError::SeedNotInterior);
        }
        self.seed = seed;
        match &self.shape {
            Shape::Polytope => {
                self.rel_vertices = self.vertices.iter().map(|v| v - seed).collect();
                self.inner_radius = self.face_normals.iter().zip(&self.face_offsets).map(|(n, o)| o - n.dot(&seed.coords)).fold(f64::INFINITY, f64::min);
                self.outer_radius = self.rel_vertices.iter().map(|v| v.norm()).fold(0.0, f64::max);
                self.ball_centre = Point3::from(self.vertices.iter().fold(Vector3::zeros(), |acc, v| acc + v.coords) / self.vertices.len() as f64);
                self.ball_radius = self.vertices.iter().map(|v| (v - self.ball_centre).norm()).fold(0.0, f64::max);
                if let Some(p) = &mut self.parallelepiped {
                    let centre = self.vertices.iter().fold(Vector3::zeros(), |acc, v| acc + v.coords) / self.vertices.len() as f64;
                    p.centre_rel = centre - seed.coords;
                    p.cuboid = Cuboid::new(p, &self.face_axes, &self.edge_directions);
                }
            }
            Shape::Sphere { centre, radius } => {
                let e = (seed - centre).norm();
                self.inner_radius = radius - e;
                self.outer_radius = radius + e;
            }
            Shape::Capsule { a, b, radius } => {
                self.inner_radius = radius - segment_distance(&seed, a, b);
                self.outer_radius = radius + (seed - a).norm().max((seed - b).norm());
            }
            Shape::Cylinder { centre, axis, half_length, radius } => {
                let rel = seed - centre;
                let s = rel.dot(axis);
                let rho = (rel - axis.as_ref() * s).norm();
                self.inner_radius = (half_length - s.abs()).min(radius - rho);
                self.outer_radius = (half_length + s.abs()).hypot(radius + rho);
            }
            Shape::Custom { inner_centre, inner_radius, .. } => {
                self.inner_radius = inner_radius - (seed - inner_centre).norm();
                self.outer_radius = (seed - self.ball_centre).norm() + self.ball_radius;
            }
        }
        Ok(())
    }

    /// What kind of body this is.
    pub fn shape(&self) -> &Shape {
        &self.shape
    }

    /// Whether the body is a polytope (its faces and edges are known).
    pub fn is_polytope(&self) -> bool {
        matches!(self.shape, Shape::Polytope)
    }

    /// A support point `x - seed` of the body for direction `m` (local frame, `m != 0`):
    /// `m·x = max_{y in body} m·y`. `hint` warm-starts the hill climbing of large polytopes
    /// (any value is valid; the index of the vertex found is left in it).
    #[inline]
    pub fn support_rel(&self, m: &Vector3<f64>, hint: &mut u32) -> Vector3<f64> {
        match &self.shape {
            Shape::Polytope => {
                if let Some(p) = &self.parallelepiped {
                    let mut x = p.centre_rel;
                    for g in &p.gens {
                        x += if m.dot(g) >= 0.0 { *g } else { -*g };
                    }
                    return x;
                }
                if self.adjacency.is_empty() {
                    return self.extreme_point(m, true);
                }
                // Hill climbing: a vertex with no better neighbour is a maximum (convexity).
                let mut i = (*hint as usize).min(self.rel_vertices.len() - 1);
                let mut best = m.dot(&self.rel_vertices[i]);
                loop {
                    let mut moved = false;
                    for &j in &self.adjacency[i] {
                        let d = m.dot(&self.rel_vertices[j as usize]);
                        if d > best {
                            best = d;
                            i = j as usize;
                            moved = true;
                        }
                    }
                    if !moved {
                        break;
                    }
                }
                *hint = i as u32;
                self.rel_vertices[i]
            }
            Shape::Sphere { centre, radius } => (centre - self.seed) + unit_or_x(m) * *radius,
            Shape::Capsule { a, b, radius } => {
                let end = if m.dot(&(b - a)) >= 0.0 { b } else { a };
                (end - self.seed) + unit_or_x(m) * *radius
            }
            Shape::Cylinder { centre, axis, half_length, radius } => (centre - self.seed) + cylinder_support(axis, *half_length, *radius, m),
            Shape::Custom { map, .. } => map.support_point(m) - self.seed,
        }
    }

    /// The body as `core ⊕ ball(margin)`: the margin (a sphere's or capsule's radius, else 0).
    #[inline]
    pub fn margin(&self) -> f64 {
        match &self.shape {
            Shape::Sphere { radius, .. } | Shape::Capsule { radius, .. } => *radius,
            _ => 0.0,
        }
    }

    /// A support point `x - seed` of the body's core (the body shrunk by its margin: a sphere's
    /// centre, a capsule's segment, else the body itself).
    #[inline]
    pub fn core_support_rel(&self, m: &Vector3<f64>, hint: &mut u32) -> Vector3<f64> {
        match &self.shape {
            Shape::Sphere { centre, .. } => centre - self.seed,
            Shape::Capsule { a, b, .. } => (if m.dot(&(b - a)) >= 0.0 { b } else { a }) - self.seed,
            _ => self.support_rel(m, hint),
        }
    }

    /// `h(m) - m·seed = max_x m·(x - seed)` over the body (local frame).
    #[inline]
    pub fn support_value_rel(&self, m: &Vector3<f64>) -> f64 {
        match &self.shape {
            Shape::Polytope => self.extreme(m, true),
            _ => m.dot(&self.support_rel(m, &mut 0)),
        }
    }

    /// The body as `core ⊕ curved` (see [`Curved`]); `None` for a custom support mapping.
    pub(crate) fn curved_part(&self) -> Option<Curved> {
        match &self.shape {
            Shape::Polytope => Some(Curved::None),
            Shape::Sphere { radius, .. } | Shape::Capsule { radius, .. } => Some(Curved::Ball(*radius)),
            Shape::Cylinder { axis, radius, .. } => Some(Curved::Disc(axis.into_inner(), *radius)),
            Shape::Custom { .. } => None,
        }
    }

    /// The points `x - seed` of the core (see [`Curved`]) that span its face with outward normal
    /// `m` (unit, local frame): the vertices within `tol` times the body's size of the support
    /// plane (a polytope's vertices, a segment's end points, a sphere's centre). Not defined for
    /// custom bodies (empty).
    pub(crate) fn core_face_points(&self, m: &Vector3<f64>, tol: f64) -> Vec<Vector3<f64>> {
        let ends: [Point3<f64>; 2] = match &self.shape {
            Shape::Polytope => {
                let h = self.extreme(m, true);
                return self.rel_vertices.iter().filter(|v| m.dot(v) >= h - tol * self.scale).copied().collect();
            }
            Shape::Sphere { centre, .. } => return vec![centre - self.seed],
            Shape::Capsule { a, b, .. } => [*a, *b],
            Shape::Cylinder { centre, axis, half_length, .. } => [centre - axis.as_ref() * *half_length, centre + axis.as_ref() * *half_length],
            Shape::Custom { .. } => return Vec::new(),
        };
        let (h0, h1) = (m.dot(&ends[0].coords), m.dot(&ends[1].coords));
        let h = h0.max(h1);
        ends.iter().zip([h0, h1]).filter(|(_, hk)| *hk >= h - tol * self.scale).map(|(e, _)| e - self.seed).collect()
    }

    /// Unit tangent directions (local frame, at most 2) of the face of the body with outward
    /// unit normal `m`, when that face is more than a point; `tol` is the relative tolerance
    /// (angles, or support-value gaps relative to the body's size) for "on the face".
    pub(crate) fn support_face_tangents(&self, m: &Vector3<f64>, tol: f64) -> Vec<Vector3<f64>> {
        match &self.shape {
            Shape::Sphere { .. } => Vec::new(),
            Shape::Capsule { a, b, .. } => {
                let e = b - a;
                let l = e.norm();
                if l > 0.0 && (m.dot(&e) / l).abs() <= tol {
                    vec![e / l]
                } else {
                    Vec::new()
                }
            }
            Shape::Cylinder { axis, .. } => {
                let s = m.dot(axis);
                let radial = m - axis.as_ref() * s;
                if radial.norm() <= tol {
                    let (u, v) = perpendicular_pair(axis);
                    vec![u, v]
                } else if s.abs() <= tol {
                    vec![axis.into_inner()]
                } else {
                    Vec::new()
                }
            }
            Shape::Custom { map, .. } => map.support_face_tangents(m),
            Shape::Polytope => {
                let h = self.extreme(m, true);
                let gap = tol * self.scale;
                let on: Vec<&Vector3<f64>> = self.rel_vertices.iter().filter(|v| m.dot(v) >= h - gap).collect();
                let mut basis: Vec<Vector3<f64>> = Vec::new();
                for v in &on[1..] {
                    let mut d = *v - on[0];
                    for e in &basis {
                        d -= e * e.dot(&d);
                    }
                    let dn = d.norm();
                    if dn > 1e-6 * self.scale {
                        basis.push(d / dn);
                        if basis.len() == 2 {
                            break;
                        }
                    }
                }
                basis
            }
        }
    }

    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }
    pub fn seed(&self) -> &Point3<f64> {
        &self.seed
    }
    pub fn face_normals(&self) -> &[Unit<Vector3<f64>>] {
        &self.face_normals
    }
    /// Offsets of the faces: face `k` lies in the plane `face_normals()[k]·x = face_offsets()[k]`.
    pub fn face_offsets(&self) -> &[f64] {
        &self.face_offsets
    }
    pub fn edge_directions(&self) -> &[Unit<Vector3<f64>>] {
        &self.edge_directions
    }
    /// `d`: half the largest distance between two vertices (PAPER.md, section 2).
    pub fn half_diameter(&self) -> f64 {
        self.half_diameter
    }
    /// Largest distance from the seed point to a vertex (radius of a ball about the seed that
    /// contains the body).
    pub fn max_vertex_distance_from_seed(&self) -> f64 {
        self.outer_radius
    }
    /// Whether `p` (local frame) lies strictly inside the body (farther than a tiny tolerance,
    /// relative to the body's size, from its boundary; for a custom body: inside its inner
    /// ball).
    pub fn contains_in_interior(&self, p: &Point3<f64>) -> bool {
        let tol = SEED_TOL * self.scale;
        if !p.coords.iter().all(|c| c.is_finite()) {
            return false;
        }
        match &self.shape {
            Shape::Polytope => self.face_normals.iter().zip(&self.face_offsets).all(|(n, o)| n.dot(&p.coords) < o - tol),
            Shape::Sphere { centre, radius } => (p - centre).norm() < radius - tol,
            Shape::Capsule { a, b, radius } => segment_distance(p, a, b) < radius - tol,
            Shape::Cylinder { centre, axis, half_length, radius } => {
                let rel = p - centre;
                let s = rel.dot(axis);
                s.abs() < half_length - tol && (rel - axis.as_ref() * s).norm() < radius - tol
            }
            Shape::Custom { inner_centre, inner_radius, .. } => (p - inner_centre).norm() < inner_radius - tol,
        }
    }

    /// `max_x m·(x - seed)` (`want_max`) or `min_x m·(x - seed)`, over the body, local frame.
    #[inline(always)]
    pub(crate) fn extreme(&self, m: &Vector3<f64>, want_max: bool) -> f64 {
        if let Some(p) = &self.parallelepiped {
            let r = m.dot(&p.gens[0]).abs() + m.dot(&p.gens[1]).abs() + m.dot(&p.gens[2]).abs();
            let c = m.dot(&p.centre_rel);
            if want_max {
                c + r
            } else {
                c - r
            }
        } else if want_max {
            self.rel_vertices.iter().map(|v| m.dot(v)).fold(f64::NEG_INFINITY, f64::max)
        } else {
            self.rel_vertices.iter().map(|v| m.dot(v)).fold(f64::INFINITY, f64::min)
        }
    }

    /// A point `x - seed` of the body attaining `extreme(m, want_max)`.
    pub(crate) fn extreme_point(&self, m: &Vector3<f64>, want_max: bool) -> Vector3<f64> {
        if let Some(p) = &self.parallelepiped {
            let s = if want_max { 1.0 } else { -1.0 };
            let mut x = p.centre_rel;
            for g in &p.gens {
                x += if s * m.dot(g) >= 0.0 { *g } else { -*g };
            }
            x
        } else {
            let mut best = self.rel_vertices[0];
            let mut best_v = f64::NEG_INFINITY;
            let s = if want_max { 1.0 } else { -1.0 };
            for v in &self.rel_vertices {
                let d = s * m.dot(v);
                if d > best_v {
                    best_v = d;
                    best = *v;
                }
            }
            best
        }
    }
}

/// `m / |m|`, or the x axis for a zero vector.
#[inline(always)]
fn unit_or_x(m: &Vector3<f64>) -> Vector3<f64> {
    let n = m.norm();
    if n > 0.0 {
        m / n
    } else {
        Vector3::x()
    }
}

/// Distance from `p` to the segment `[a, b]`.
fn segment_distance(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    let e = b - a;
    let l2 = e.norm_squared();
    let t = if l2 > 0.0 { ((p - a).dot(&e) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + e * t)).norm()
}

/// Support point (relative to the centre) of the cylinder `s axis + y`, `|s| <= half_length`,
/// `y ⊥ axis`, `|y| <= radius`: the cap end `sign(m·axis) half_length axis` plus the rim point
/// `radius y/|y|` of `y`, the part of `m` orthogonal to the axis. `y` is projected twice
/// ("twice is enough"): for `m` within rounding of the axis one projection leaves a `y` whose
/// own axial part is of its size, and scaling it to the radius would put the point up to
/// `radius` off the cap, outside the body (the support value then under-estimates `h(m)`).
#[inline]
fn cylinder_support(axis: &Unit<Vector3<f64>>, half_length: f64, radius: f64, m: &Vector3<f64>) -> Vector3<f64> {
    let a = axis.as_ref();
    let s = m.dot(a);
    let mut radial = m - a * s;
    radial -= a * a.dot(&radial);
    let rn = radial.norm();
    let end = a * if s >= 0.0 { half_length } else { -half_length };
    if rn > 0.0 {
        end + radial * (radius / rn)
    } else {
        end
    }
}

/// Two unit vectors completing `axis` to an orthonormal frame.
fn perpendicular_pair(axis: &Unit<Vector3<f64>>) -> (Vector3<f64>, Vector3<f64>) {
    let a = axis.as_ref();
    let helper = if a.x.abs() < 0.6 { Vector3::x() } else { Vector3::y() };
    let u = a.cross(&helper).normalize();
    (u, a.cross(&u))
}

/// Whether the vectors span three dimensions (with a tolerance on unit normals).
fn rank3(ns: &[&Vector3<f64>]) -> bool {
    let Some(n1) = ns.first() else { return false };
    let Some(c) = ns.iter().map(|n| n1.cross(n)).find(|c| c.norm() > 1e-7) else { return false };
    ns.iter().any(|n| c.dot(n).abs() > 1e-7 * c.norm())
}

/// The vertices as a parallelepiped `centre + sum ±g_k`, if they are one (8 vertices, 3 edge
/// directions, 6 faces): then the support function has a closed form.
fn detect_parallelepiped(vertices: &[Point3<f64>], normals: &[Vector3<f64>], edge_dirs: &[Unit<Vector3<f64>>], scale: f64) -> Option<Parallelepiped> {
    if vertices.len() != 8 || normals.len() != 6 || edge_dirs.len() != 3 {
        return None;
    }
    let centre = vertices.iter().fold(Vector3::zeros(), |acc, v| acc + v.coords) / 8.0;
    let mut gens = [Vector3::zeros(); 3];
    for k in 0..3 {
        let u = edge_dirs[k].into_inner();
        let w = edge_dirs[(k + 1) % 3].cross(&edge_dirs[(k + 2) % 3]);
        let (lo, hi) = vertices.iter().map(|v| w.dot(&v.coords)).fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), d| (l.min(d), h.max(d)));
        gens[k] = u * ((hi - lo) / (2.0 * u.dot(&w)));
    }
    // Every vertex must be centre ± g0 ± g1 ± g2, and every sign pattern used.
    let mut used = [false; 8];
    for v in vertices {
        let idx = (0..8).find(|&i| {
            let s = |b: usize| if i >> b & 1 == 1 { 1.0 } else { -1.0 };
            (centre + gens[0] * s(0) + gens[1] * s(1) + gens[2] * s(2) - v.coords).norm() <= 1e-12 * scale
        })?;
        if used[idx] {
            return None;
        }
        used[idx] = true;
    }
    Some(Parallelepiped { centre_rel: centre, gens, cuboid: None })
}

/// Incremental 3-d convex hull with coplanar triangles merged into faces.
mod hull {
    use super::{ConvexError, PLANE_TOL};
    use nalgebra::{Point3, Vector3};
    use std::collections::HashMap;

    pub(super) struct Hull {
        /// Outward unit normals of the (merged) faces.
        pub normals: Vec<Vector3<f64>>,
        pub offsets: Vec<f64>,
        /// Pairs of faces sharing an edge.
        pub edges: Vec<(usize, usize)>,
        /// Neighbours of every input point along the hull's triangulated edges (empty for
        /// points that are not hull vertices).
        pub adjacency: Vec<Vec<u32>>,
        pub scale: f64,
    }

    struct Tri {
        v: [usize; 3],
        n: Vector3<f64>,
        off: f64,
        alive: bool,
    }

    fn tri(p: &[Point3<f64>], v: [usize; 3]) -> Tri {
        let c = (p[v[1]] - p[v[0]]).cross(&(p[v[2]] - p[v[0]]));
        let n = c / c.norm();
        Tri { v, n, off: n.dot(&p[v[0]].coords), alive: true }
    }

    impl Hull {
        pub fn build(p: &[Point3<f64>]) -> Result<Hull, ConvexError> {
            let (mut lo, mut hi) = (p[0].coords, p[0].coords);
            for q in p {
                lo = lo.inf(&q.coords);
                hi = hi.sup(&q.coords);
            }
            let scale = (hi - lo).norm();
            if !(scale > 0.0) {
                return Err(ConvexError::Degenerate);
            }
            let tol = PLANE_TOL * scale;
            let ext = 1e-9 * scale;
            // Initial tetrahedron: widest axis, farthest from its line, farthest from the plane.
            let axis = (hi - lo).imax();
            let i0 = (0..p.len()).min_by(|&a, &b| p[a][axis].total_cmp(&p[b][axis])).unwrap();
            let i1 = (0..p.len()).max_by(|&a, &b| p[a][axis].total_cmp(&p[b][axis])).unwrap();
            let u = (p[i1] - p[i0]).normalize();
            let dl = |q: &Point3<f64>| {
                let d = q - p[i0];
                (d - u * u.dot(&d)).norm()
            };
            let i2 = (0..p.len()).max_by(|&a, &b| dl(&p[a]).total_cmp(&dl(&p[b]))).unwrap();
            if dl(&p[i2]) <= ext {
                return Err(ConvexError::Degenerate);
            }
            let nrm = (p[i1] - p[i0]).cross(&(p[i2] - p[i0])).normalize();
            let dp = |q: &Point3<f64>| nrm.dot(&(q - p[i0]));
            let i3 = (0..p.len()).max_by(|&a, &b| dp(&p[a]).abs().total_cmp(&dp(&p[b]).abs())).unwrap();
            if dp(&p[i3]).abs() <= ext {
                return Err(ConvexError::Degenerate);
            }
            let mut tris: Vec<Tri> = Vec::new();
            if dp(&p[i3]) > 0.0 {
                // i3 above the plane (i0, i1, i2) with normal nrm: orient the base downwards.
                for v in [[i0, i2, i1], [i0, i1, i3], [i1, i2, i3], [i2, i0, i3]] {
                    tris.push(tri(p, v));
                }
            } else {
                for v in [[i0, i1, i2], [i0, i3, i1], [i1, i3, i2], [i2, i3, i0]] {
                    tris.push(tri(p, v));
                }
            }
            // Remaining points, farthest from the tetrahedron's centroid first.
            let centroid = (p[i0].coords + p[i1].coords + p[i2].coords + p[i3].coords) / 4.0;
            let mut order: Vec<usize> = (0..p.len()).filter(|&i| ![i0, i1, i2, i3].contains(&i)).collect();
            order.sort_by(|&a, &b| (p[b].coords - centroid).norm().total_cmp(&(p[a].coords - centroid).norm()));
            for &i in &order {
                let q = &p[i];
                let visible: Vec<usize> = (0..tris.len()).filter(|&t| tris[t].alive && tris[t].n.dot(&q.coords) - tris[t].off > tol).collect();
                if visible.is_empty() {
                    continue;
                }
                let mut vis_edges: HashMap<(usize, usize), ()> = HashMap::new();
                for &t in &visible {
                    let v = tris[t].v;
                    for k in 0..3 {
                        vis_edges.insert((v[k], v[(k + 1) % 3]), ());
                    }
                }
                let mut horizon = Vec::new();
                for &t in &visible {
                    let v = tris[t].v;
                    for k in 0..3 {
                        let (a, b) = (v[k], v[(k + 1) % 3]);
                        if !vis_edges.contains_key(&(b, a)) {
                            horizon.push((a, b));
                        }
                    }
                    tris[t].alive = false;
                }
                for (a, b) in horizon {
                    tris.push(tri(p, [a, b, i]));
                }
            }
            let tris: Vec<Tri> = tris.into_iter().filter(|t| t.alive).collect();
            if tris.iter().any(|t| !t.n.iter().all(|c| c.is_finite())) {
                return Err(ConvexError::Degenerate);
            }
            // Merge coplanar triangles into faces.
            let mut group = vec![usize::MAX; tris.len()];
            let mut sums: Vec<Vector3<f64>> = Vec::new();
            let mut reps: Vec<(Vector3<f64>, f64)> = Vec::new();
            for (t, tr) in tris.iter().enumerate() {
                let g = reps.iter().position(|(n, o)| n.dot(&tr.n) > 1.0 - 1e-6 && tr.v.iter().all(|&k| (n.dot(&p[k].coords) - o).abs() <= 10.0 * tol));
                let area = (p[tr.v[1]] - p[tr.v[0]]).cross(&(p[tr.v[2]] - p[tr.v[0]]));
                match g {
                    Some(g) => {
                        group[t] = g;
                        sums[g] += area;
                    }
                    None => {
                        group[t] = reps.len();
                        reps.push((tr.n, tr.off));
                        sums.push(area);
                    }
                }
            }
            let normals: Vec<Vector3<f64>> = sums.iter().map(|s| s.normalize()).collect();
            let mut offsets = vec![f64::NEG_INFINITY; normals.len()];
            for (t, tr) in tris.iter().enumerate() {
                for &k in &tr.v {
                    let g = group[t];
                    offsets[g] = offsets[g].max(normals[g].dot(&p[k].coords));
                }
            }
            // Edges between different faces.
            let mut owner: HashMap<(usize, usize), usize> = HashMap::new();
            for (t, tr) in tris.iter().enumerate() {
                for k in 0..3 {
                    owner.insert((tr.v[k], tr.v[(k + 1) % 3]), t);
                }
            }
            let mut edges: Vec<(usize, usize)> = Vec::new();
            for (&(a, b), &t) in &owner {
                let Some(&u) = owner.get(&(b, a)) else { return Err(ConvexError::Degenerate) };
                let (g1, g2) = (group[t], group[u]);
                if a < b && g1 != g2 {
                    let key = (g1.min(g2), g1.max(g2));
                    if !edges.contains(&key) {
                        edges.push(key);
                    }
                }
            }
            edges.sort();
            let mut adjacency: Vec<Vec<u32>> = vec![Vec::new(); p.len()];
            for &(a, b) in owner.keys() {
                adjacency[a].push(b as u32);
            }
            for list in &mut adjacency {
                list.sort_unstable();
                list.dedup();
            }
            Ok(Hull { normals, offsets, edges, adjacency, scale })
        }
    }
}
