//! Convex bodies (polytopes) with a seed point: the links `R_i` and obstacles `O_j` of Park (1997),
//! section 2, whose growth models `A(sigma) = { p + sigma (x - p) : x in A }` define the growth
//! distance (see `growth`).

use nalgebra::{Isometry3, Point3, Unit, Vector3};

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
}

impl std::fmt::Display for ConvexError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConvexError::TooFewVertices(n) => write!(f, "a polytope needs at least 4 finite vertices, got {n}"),
            ConvexError::Degenerate => write!(f, "the vertices are coplanar: the polytope has no interior"),
            ConvexError::NotConvex { index } => write!(f, "vertex {index} lies inside the hull of the others: not a convex polytope's vertex set"),
            ConvexError::SeedNotInterior => write!(f, "the seed point is not strictly inside the body"),
        }
    }
}

impl std::error::Error for ConvexError {}

/// A convex polytope in its own (local) frame, with a seed point in its interior.
///
/// Besides its vertices it stores what the growth distance needs: outward unit face normals and
/// edge directions (each direction once), and `d`, half the body's diameter (half the diagonal
/// for a box), the scale of the penetration growth distance.
#[derive(Clone, Debug)]
pub struct ConvexBody {
    vertices: Vec<Point3<f64>>,
    seed: Point3<f64>,
    face_normals: Vec<Unit<Vector3<f64>>>,
    edge_directions: Vec<Unit<Vector3<f64>>>,
    half_diameter: f64,
}

impl ConvexBody {
    /// A box with the given half extents, placed by `pose` in the local frame, and a seed point.
    ///
    /// Panics if the half extents are not positive or the seed is not strictly inside.
    pub fn cuboid(pose: &Isometry3<f64>, half_extents: &Vector3<f64>, seed: Point3<f64>) -> Self {
        let _ = (pose, half_extents, seed);
        todo!()
    }

    /// The convex polytope with these vertices (local frame) and seed point.
    pub fn from_vertices(vertices: Vec<Point3<f64>>, seed: Point3<f64>) -> Result<Self, ConvexError> {
        let _ = (vertices, seed);
        todo!()
    }

    /// The same body with another seed point.
    pub fn with_seed(&self, seed: Point3<f64>) -> Result<Self, ConvexError> {
        let _ = seed;
        todo!()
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
    pub fn edge_directions(&self) -> &[Unit<Vector3<f64>>] {
        &self.edge_directions
    }
    /// `d`: half the largest distance between two vertices (PAPER.md, section 2).
    pub fn half_diameter(&self) -> f64 {
        self.half_diameter
    }
    /// Whether `p` (local frame) lies strictly inside the body.
    pub fn contains_in_interior(&self, p: &Point3<f64>) -> bool {
        let _ = p;
        todo!()
    }
}
