//! What a planning problem must satisfy before any solve: boundary postures that a path can
//! leave and reach (section 3 of the paper fixes `q(0)` and `q(T)`), and sizes that fit the
//! machine's memory.
//!
//! 1. *Boundary postures.* The start and goal positions are fixed by the boundary conditions, so a
//!    body pair that overlaps there (`sigma* < 1`), or lies closer than the clearance margin of the
//!    constrained mode, makes every path infeasible. [`check_boundary_postures`] evaluates every
//!    checked body pair (each link body with each obstacle, the body pairs of the self-collision
//!    link pairs) at both postures: an overlap is measured by the penetration growth distance
//!    `D^P = (d_A + d_B)(1 - sigma*)` (the paper's depth), a pair apart by GJK's certified
//!    Euclidean bounds (too close only where the upper bound is below the margin).
//! 2. *Sizes.* [`memory_needed`] adds up the buffers a global search allocates for `l`, `k` and the
//!    body pairs (the samples' B-spline bases per combination, the BFGS inverse Hessian
//!    `(n (k - 1))^2`, the least-squares fit of the initial guess, the multipliers and constraint
//!    values of the augmented Lagrangian, the certificate's sample bounds and the sampled
//!    trajectories handed back); [`check_memory`] compares that with the memory available
//!    (`MemAvailable` of `/proc/meminfo`) before anything is allocated.

use std::fmt;

use nalgebra::Isometry3;

use crate::geometry::convex::ConvexBody;
use crate::geometry::distance::distance;
use crate::geometry::growth::growth_function;
use crate::problem::{BodyPair, PairOther, PlanningProblem};
use crate::robot::kinematics::{forward_kinematics, KinematicsData};

/// Which boundary posture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Boundary {
    Start,
    Goal,
}

impl Boundary {
    pub fn name(self) -> &'static str {
        match self {
            Boundary::Start => "start",
            Boundary::Goal => "goal",
        }
    }
}

/// How a body pair fails at a boundary posture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PostureFault {
    /// The bodies overlap (`sigma* < 1`) by the penetration growth distance `depth` (m).
    Penetration { depth: f64 },
    /// The bodies are apart but at most `distance` (m, GJK's upper bound) apart, below `margin`.
    WithinMargin { distance: f64, margin: f64 },
}

/// A boundary posture that no path can have: the posture, the pair (index into
/// `PlanningProblem::body_pairs`) and the fault.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundaryFault {
    pub boundary: Boundary,
    pub pair: usize,
    /// The pair in words (see [`describe_pair`]).
    pub pair_name: String,
    /// The robot link's name, and the other side in words: `obstacle 'name'` or `link 'name'`
    /// (self-collision, or the robot's base bodies), without the solver's body indices.
    pub link_name: String,
    pub other_name: String,
    /// Whether the pair is one of the robot's own (self margin).
    pub self_pair: bool,
    pub fault: PostureFault,
}

impl BoundaryFault {
    /// Clearance of the fault: minus the depth, or the distance (the worst fault has the least).
    pub fn clearance(&self) -> f64 {
        match self.fault {
            PostureFault::Penetration { depth } => -depth,
            PostureFault::WithinMargin { distance, .. } => distance,
        }
    }
}

impl fmt::Display for BoundaryFault {
    /// One line in the user's words (link and obstacle names, mm) that says what to change.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let posture = self.boundary.name();
        let (obstacle_name, self_pair) = (&self.other_name, self.self_pair);
        let link = &self.link_name;
        match self.fault {
            PostureFault::Penetration { depth } if self_pair => write!(
                f,
                "the {posture} posture puts link '{link}' into {obstacle_name} (self-collision, penetration growth distance {:.2} mm): \
                 no path can leave or reach it; change motion.{posture}, or allow the pair in [allowed_collisions] if they may touch",
                1e3 * depth
            ),
            PostureFault::Penetration { depth } => write!(
                f,
                "the {posture} posture puts link '{link}' inside {obstacle_name} (penetration growth distance {:.2} mm): \
                 no path can leave or reach it; move motion.{posture} clear of it, or move the obstacle",
                1e3 * depth
            ),
            PostureFault::WithinMargin { distance, margin } => {
                let (which, key) = if self_pair { ("self margin", "self_clearance") } else { ("clearance margin", "clearance") };
                write!(
                    f,
                    "the {posture} posture puts link '{link}' and {obstacle_name} {:.2} mm apart, closer than the {which} of {:.2} mm: \
                     move motion.{posture} away from it, or lower [constraints] {key}",
                    1e3 * distance,
                    1e3 * margin
                )
            }
        }
    }
}

impl std::error::Error for BoundaryFault {}

/// Pair `index` of `problem.body_pairs()` in words: `link 'a' body 0 and obstacle 'b'`, or
/// `link 'a' body 0 and link 'c' body 1` (self-collision).
pub fn describe_pair(problem: &PlanningProblem, index: usize) -> String {
    let pair = &problem.body_pairs()[index];
    let first = format!("link {:?} body {}", problem.model.links[pair.link].name, pair.body);
    match pair.other {
        PairOther::Obstacle(j) => format!("{first} and obstacle {:?}", problem.obstacles[j].name),
        PairOther::Body { link, body } => format!("{first} and link {:?} body {body} (self-collision)", problem.model.links[link].name),
    }
}

/// The two sides of `pair` in the user's words: the link's name, and `obstacle 'name'` (a scene
/// obstacle, or the name the robot's base body was given) or `link 'name'`.
fn pair_sides_named(problem: &PlanningProblem, pair: &BodyPair) -> (String, String) {
    let link = problem.model.links[pair.link].name.clone();
    let other = match pair.other {
        PairOther::Obstacle(j) if problem.obstacles[j].robot_body => problem.obstacles[j].name.clone(),
        PairOther::Obstacle(j) => format!("obstacle '{}'", problem.obstacles[j].name),
        PairOther::Body { link, .. } => format!("link '{}'", problem.model.links[link].name),
    };
    (link, other)
}

/// The two bodies of `pair` and their poses at the posture `kinematics` holds.
pub(crate) fn bodies<'a>(problem: &'a PlanningProblem, kinematics: &KinematicsData, pair: &BodyPair) -> (&'a ConvexBody, Isometry3<f64>, &'a ConvexBody, Isometry3<f64>) {
    let a = &problem.model.links[pair.link].bodies[pair.body];
    let pose_a = kinematics.link_pose(pair.link);
    match pair.other {
        PairOther::Obstacle(j) => (a, pose_a, &problem.obstacles[j].body, problem.obstacles[j].pose),
        PairOther::Body { link, body } => (a, pose_a, &problem.model.links[link].bodies[body], kinematics.link_pose(link)),
    }
}

/// The fault of one pair at the placed posture, if any (`margin`: the clearance required, 0 in
/// the paper's penalty mode, where only an overlap is a fault).
fn pair_fault(problem: &PlanningProblem, kinematics: &KinematicsData, pair: &BodyPair, margin: f64) -> Option<PostureFault> {
    let (a, pose_a, b, pose_b) = bodies(problem, kinematics, pair);
    let balls = ((pose_b * b.ball_centre) - (pose_a * a.ball_centre)).norm() - a.ball_radius - b.ball_radius;
    if balls > margin {
        return None;
    }
    let d = distance(a, &pose_a, b, &pose_b);
    if d.lower > 0.0 {
        return (d.upper < margin).then_some(PostureFault::WithinMargin { distance: d.upper, margin });
    }
    let sigma = growth_function(a, &pose_a, b, &pose_b);
    if sigma < 1.0 {
        return Some(PostureFault::Penetration { depth: (a.half_diameter() + b.half_diameter()) * (1.0 - sigma) });
    }
    // Touching without overlap: distance 0.
    (margin > 0.0).then_some(PostureFault::WithinMargin { distance: d.upper.max(0.0), margin })
}

/// Checks the start and goal postures against every checked body pair (module documentation):
/// the worst fault (deepest overlap, else the smallest distance below the margin) of either
/// posture, the start's first on a tie.
pub fn check_boundary_postures(problem: &PlanningProblem) -> Result<(), BoundaryFault> {
    let margin = |pair: &BodyPair| problem.constraints.as_ref().map_or(0.0, |c| c.margin(problem.is_self_pair(pair)));
    let mut kinematics = KinematicsData::new(&problem.model);
    let mut worst: Option<BoundaryFault> = None;
    for (boundary, state) in [(Boundary::Start, &problem.start), (Boundary::Goal, &problem.goal)] {
        forward_kinematics(&problem.model, &mut kinematics, &state.position);
        for (index, pair) in problem.body_pairs().iter().enumerate() {
            if let Some(fault) = pair_fault(problem, &kinematics, pair, margin(pair)) {
                let (link_name, other_name) = pair_sides_named(problem, pair);
                let self_pair = problem.is_self_pair(pair);
                let candidate = BoundaryFault { boundary, pair: index, pair_name: describe_pair(problem, index), link_name, other_name, self_pair, fault };
                if worst.as_ref().is_none_or(|w| candidate.clearance() < w.clearance()) {
                    worst = Some(candidate);
                }
            }
        }
    }
    worst.map_or(Ok(()), Err)
}

/// The sizes that decide the memory of a global search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProblemSizes {
    /// Joints `n`.
    pub dof: usize,
    /// Knot intervals `k`.
    pub knot_intervals: usize,
    /// Sampling intervals `l`.
    pub samples: usize,
    /// Checked body pairs (`PlanningProblem::body_pairs`).
    pub body_pairs: usize,
    /// Seed-point combinations solved (each holds its own problem and result).
    pub combinations: usize,
    /// Combinations solved at once (threads).
    pub parallel: usize,
    /// The constrained mode (augmented Lagrangian, certificate).
    pub constrained: bool,
}

/// Which size dominates the memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SizeField {
    Samples,
    KnotIntervals,
}

/// Bytes of one `LocalBasis` (index and 4 x 6 values) with its share of the vector.
const BASIS_BYTES: f64 = 200.0;
const F64: f64 = 8.0;

/// Estimated bytes a global search of these sizes allocates, split into the part that grows with
/// `l` (and the body pairs) and the part that grows with `k`: `(samples part, knots part)`.
pub fn memory_parts(s: &ProblemSizes) -> (f64, f64) {
    let (n, k, l1) = (s.dof as f64, s.knot_intervals as f64, s.samples as f64 + 1.0);
    let (combinations, parallel) = (s.combinations.max(1) as f64, s.parallel.clamp(1, s.combinations.max(1)) as f64);
    let free = n * (k - 1.0).max(1.0);
    let pairs = s.body_pairs as f64;
    // Per combination: its problem's sample bases (a constrained solve clones it once more for
    // the penalty warm start) and, handed back, t and q, qd, qdd, jerk, tau at the samples
    // (Rust rows, then numpy arrays).
    let problem = BASIS_BYTES * l1 * if s.constrained { 2.0 } else { 1.0 };
    let trajectory = l1 * (F64 + 5.0 * (24.0 + F64 * n)) + l1 * F64 * (1.0 + 5.0 * n);
    // Per solve in flight: the initial guess's least-squares fit (design matrix, its SVD's U and
    // a work copy over max(l + 1, 2k) points), the augmented Lagrangian's multipliers and values,
    // the certificate's bounds at the samples.
    let fit_points = l1.max(2.0 * k);
    let fit_samples = 3.0 * F64 * l1 * (k - 1.0).max(1.0);
    let fit_knots = 3.0 * F64 * (fit_points - l1) * (k - 1.0).max(1.0);
    // And the far-pair cache of the cost (objective::far_pairs): a bound and n joint positions
    // per sample and pair.
    let constraints = if s.constrained { 2.0 * F64 * (6.0 * n + pairs) * l1 + F64 * pairs * l1 } else { 0.0 } + F64 * pairs * l1 * (n + 1.0);
    // The BFGS inverse Hessian and a few vectors of the free coefficients.
    let hessian = F64 * free * free + 16.0 * F64 * free;
    let samples_part = combinations * (problem + trajectory) + parallel * (fit_samples + constraints);
    let knots_part = parallel * (hessian + fit_knots);
    (samples_part, knots_part)
}

/// Estimated bytes of a global search of these sizes (see [`memory_parts`]).
pub fn memory_needed(s: &ProblemSizes) -> f64 {
    let (a, b) = memory_parts(s);
    a + b
}

/// `MemAvailable` of `/proc/meminfo` (bytes), if the system reports it.
pub fn memory_available() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// The share of the available memory a search may plan to use (the rest: Python, the results'
/// files, other processes).
pub const USABLE_SHARE: f64 = 0.8;

/// Sizes that need more memory than the machine can give.
#[derive(Clone, Debug, PartialEq)]
pub struct SizeError {
    pub needed: f64,
    pub available: f64,
    /// The size that accounts for most of it.
    pub field: SizeField,
    pub sizes: ProblemSizes,
}

/// Bytes as `12.3 GB` / `45.6 MB`.
pub fn format_bytes(bytes: f64) -> String {
    if bytes >= 1e9 {
        format!("{:.1} GB", bytes / 1e9)
    } else {
        format!("{:.1} MB", bytes / 1e6)
    }
}

impl fmt::Display for SizeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.sizes;
        write!(
            f,
            "needs about {} of memory (l = {} samples, k = {} knot intervals, {} joints, {} body pairs, {} combinations, {} at once), more than the {} this machine can give ({:.0} % of {} available)",
            format_bytes(self.needed),
            s.samples,
            s.knot_intervals,
            s.dof,
            s.body_pairs,
            s.combinations,
            s.parallel.clamp(1, s.combinations.max(1)),
            format_bytes(USABLE_SHARE * self.available),
            100.0 * USABLE_SHARE,
            format_bytes(self.available)
        )
    }
}

impl std::error::Error for SizeError {}

/// Refuses sizes whose [`memory_needed`] exceeds [`USABLE_SHARE`] of `available` (bytes; `None`:
/// the system does not say, and only sizes beyond the address space are refused).
pub fn check_memory(sizes: &ProblemSizes, available: Option<f64>) -> Result<(), SizeError> {
    let (samples_part, knots_part) = memory_parts(sizes);
    let needed = samples_part + knots_part;
    let limit = available.map_or(usize::MAX as f64, |a| USABLE_SHARE * a);
    if needed.is_finite() && needed <= limit {
        return Ok(());
    }
    let field = if samples_part >= knots_part { SizeField::Samples } else { SizeField::KnotIntervals };
    Err(SizeError { needed, available: available.unwrap_or(usize::MAX as f64), field, sizes: *sizes })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::convex::ConvexBody;
    use crate::problem::{paper_example, HardConstraints, Obstacle};
    use nalgebra::{Point3, Vector3};

    fn sizes(samples: usize, knot_intervals: usize) -> ProblemSizes {
        ProblemSizes { dof: 7, knot_intervals, samples, body_pairs: 146, combinations: 1, parallel: 1, constrained: true }
    }

    #[test]
    fn the_paper_example_is_admissible() {
        assert_eq!(check_boundary_postures(&paper_example(8, 40)), Ok(()));
        let margin = paper_example(8, 40).with_constraints(Some(HardConstraints { clearance: 0.01, ..HardConstraints::default() }));
        assert_eq!(check_boundary_postures(&margin), Ok(()));
    }

    #[test]
    fn an_obstacle_over_the_start_posture_is_refused_with_its_depth() {
        // A cube around the centre of link 3's body at the start posture.
        let mut p = paper_example(8, 40);
        let mut kinematics = KinematicsData::new(&p.model);
        forward_kinematics(&p.model, &mut kinematics, &p.start.position);
        let tip = kinematics.link_pose(2) * p.model.links[2].bodies[0].ball_centre;
        let cube = ConvexBody::cuboid(&Isometry3::identity(), &Vector3::new(0.05, 0.05, 0.05), Point3::origin());
        p.obstacles.push(Obstacle { name: "block".into(), body: cube, pose: Isometry3::translation(tip.x, tip.y, tip.z), robot_body: false });
        let p = crate::problem::PlanningProblem::new(p.model.clone(), p.obstacles.clone(), p.start.clone(), p.goal.clone(), p.limits.clone(), 1.0, 8, 40);
        let fault = check_boundary_postures(&p).expect_err("the block overlaps link 3 at the start");
        assert_eq!(fault.boundary, Boundary::Start);
        assert!(fault.pair_name.contains("block"), "{fault}");
        match fault.fault {
            PostureFault::Penetration { depth } => assert!(depth > 0.0 && depth < 1.0, "{depth}"),
            other => panic!("{other:?}"),
        }
        assert!(fault.to_string().starts_with("the start posture puts link"), "{fault}");
    }

    #[test]
    fn a_margin_wider_than_the_boundary_distance_is_refused() {
        // The arm is well under 1 m from a cube at the start.
        let p = paper_example(8, 40).with_constraints(Some(HardConstraints { clearance: 1.0, ..HardConstraints::default() }));
        let fault = check_boundary_postures(&p).expect_err("1 m is more than the arm has");
        match fault.fault {
            PostureFault::WithinMargin { distance, margin } => assert!(distance < margin && margin == 1.0, "{fault}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn memory_grows_with_samples_and_knots_and_huge_sizes_are_refused() {
        let small = memory_needed(&sizes(48, 8));
        assert!(small < 10e6, "{small}");
        assert!(memory_needed(&sizes(4800, 8)) > 50.0 * small);
        let err = check_memory(&sizes(100_000_000, 8), Some(16e9)).expect_err("10^8 samples");
        assert_eq!(err.field, SizeField::Samples);
        assert!(err.needed > 100e9, "{}", err.needed);
        assert!(err.to_string().starts_with("needs about "), "{err}");
        let err = check_memory(&sizes(48, 100_000), Some(16e9)).expect_err("10^5 knot intervals");
        assert_eq!(err.field, SizeField::KnotIntervals);
        assert!(check_memory(&sizes(48, 8), Some(16e9)).is_ok());
        assert!(check_memory(&sizes(usize::MAX / 2, 8), None).is_err());
    }

    #[test]
    fn the_estimate_covers_the_bfgs_matrix() {
        // n (k - 1) = 7 * 999 free coefficients: the inverse Hessian alone is 8 * 6993^2 bytes.
        let need = memory_needed(&sizes(48, 1000));
        assert!(need >= 8.0 * 6993.0f64.powi(2), "{need}");
    }
}
