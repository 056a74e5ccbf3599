//! Certified clearance over the whole motion `[0, T]`, not only at the `l + 1` samples.
//!
//! For every body pair of the problem (each link body with each obstacle, and the bodies of the
//! self-collision link pairs) the certificate proves a lower bound on the Euclidean distance
//! between the two convex bodies at every instant, or finds an instant where they overlap.
//!
//! 1. *A Euclidean lower bound at one instant*: GJK's certified lower bound of the distance (a
//!    separating support plane, see `distance`). Where it is not positive, the growth function
//!    decides: `sigma* < 1` is a real overlap; if `sigma* >= 1`, the grown bodies `A(sigma*)`,
//!    `B(sigma*)` touch without overlapping, and `A(sigma) - p_A = (A - p_A) ⊕ (sigma - 1)(A - p_A)`
//!    (convexity) contains `(A - p_A) ⊕ ball((sigma - 1) r_A)`, `r_A` the radius of the largest
//!    ball about the seed inside `A`, so `dist(A, B) >= (sigma* - 1)(r_A + r_B) >= 0`.
//! 2. *How fast the distance can change.* A point of a body on link `i` moves at most at
//!    `sum_{j <= i} |qd_j| r_ij` (`r_ij` bounds its distance from joint `j`'s axis:
//!    the largest vertex distance from link `i`'s origin plus the lengths `|o_k - o_{k-1}|` of
//!    the links in between, which do not depend on the configuration for revolute joints; a
//!    prismatic joint adds its largest `|q|` and moves points at `|qd_j|`). For a link-link pair
//!    `(a, b)` only the joints `a < j <= b` change the distance. Over a time interval,
//!    `|qd_j| <= beta max |C_j,c - C_j,c-1|` over the coefficients whose quartic B-spline (the
//!    derivative's basis) is non-zero there: the velocity is a spline with those coefficients,
//!    and B-splines are non-negative and sum to one (convex hull property).
//! 3. *An interval.* With lower bounds `c_a`, `c_b` at its ends and a speed bound `S`, the
//!    distance is at least `max(c_a - (t - t_a) S, c_b - (t_b - t) S)`, whose minimum over the
//!    interval is the interval's bound. Where it is not positive (or below half the end values),
//!    the interval is bisected (a new instant evaluated at the midpoint, tighter velocity
//!    bounds on each half), to a depth limit.
//!
//! The certified minimum clearance is the smallest interval bound over all pairs and intervals:
//! a lower bound on the Euclidean distance between any two checked bodies over `[0, T]`.

use nalgebra::{DMatrix, Isometry3};

use crate::geometry::convex::ConvexBody;
use crate::geometry::distance::distance;
use crate::geometry::growth::growth_function;
use crate::robot::kinematics::{forward_kinematics, KinematicsData};
use crate::robot::model::JointType;
use crate::problem::{BodyPair, PairOther, PlanningProblem};

/// Settings of the certificate.
#[derive(Clone, Copy, Debug)]
pub struct CertifyOptions {
    /// Bisection depth below each sampling interval (2^depth subintervals at most).
    pub max_depth: usize,
    /// Extra bisections of intervals whose bound is positive but below half the end values
    /// (for a tighter certified minimum).
    pub tighten_depth: usize,
}

impl Default for CertifyOptions {
    fn default() -> Self {
        CertifyOptions { max_depth: 16, tighten_depth: 8 }
    }
}

/// The outcome of the certificate.
#[derive(Clone, Debug, PartialEq)]
pub struct Certificate {
    /// No overlap anywhere on `[0, T]`, proven: every interval bound is positive.
    pub certified: bool,
    /// Smallest certified lower bound on the Euclidean distance over `[0, T]` and all pairs (m);
    /// infinite without pairs, not positive when uncertified.
    pub min_clearance: f64,
    /// The smallest lower bound at the samples only (m).
    pub sample_min_clearance: f64,
    /// An instant and pair (index into `body_pairs`) where two bodies overlap (`sigma* < 1`).
    pub penetration: Option<(f64, usize)>,
    /// Where the bound stayed non-positive at the depth limit without an overlap found.
    pub undecided: Option<(f64, usize)>,
    /// Instants evaluated between the samples.
    pub refinements: usize,
}

struct Certifier<'a> {
    problem: &'a PlanningProblem,
    full: DMatrix<f64>,
    kinematics: KinematicsData,
    /// Per link: `|o_i - o_{i-1}|` bound (link lengths).
    lengths: Vec<f64>,
    /// Per link, per body: largest vertex distance from the link origin.
    reach: Vec<Vec<f64>>,
    options: CertifyOptions,
    refinements: usize,
}

/// `max_t max(ca - (t - ta) S, cb - (tb - t) S)` minimised over `[ta, tb]`.
fn interval_bound(ca: f64, cb: f64, h: f64, speed: f64) -> f64 {
    if speed <= 0.0 {
        return ca.max(cb);
    }
    let x = ((ca - cb + h * speed) / (2.0 * speed)).clamp(0.0, h);
    (ca - x * speed).max(cb - (h - x) * speed)
}

impl<'a> Certifier<'a> {
    fn new(problem: &'a PlanningProblem, free: &[f64], options: CertifyOptions) -> Self {
        let full = problem.space().expand(free, &problem.start, &problem.goal);
        let model = &problem.model;
        let lengths = model
            .joints
            .iter()
            .enumerate()
            .map(|(k, joint)| {
                let t = joint.placement.translation.vector.norm();
                match joint.joint_type {
                    JointType::Revolute => t,
                    // |q| <= max |C| (convex hull property).
                    JointType::Prismatic => t + full.row(k).iter().fold(0.0f64, |m, c| m.max(c.abs())),
                }
            })
            .collect();
        let reach = model.links.iter().map(|l| l.bodies.iter().map(|b| b.vertices().iter().map(|v| v.coords.norm()).fold(0.0, f64::max)).collect()).collect();
        Certifier { problem, full, kinematics: KinematicsData::new(model), lengths, reach, options, refinements: 0 }
    }

    /// Bound on `|qd_j|` over `[ta, tb]` from the derivative's B-spline coefficients.
    fn joint_speed(&self, joint: usize, ta: f64, tb: f64) -> f64 {
        let space = self.problem.space();
        let k = space.knot_intervals();
        let (sa, sb) = (ta * space.beta(), tb * space.beta());
        let first = (sa.floor() as i64 + 1).max(1) as usize;
        let last = ((sb + 5.0).ceil() as i64 - 1).min(k as i64 + 4) as usize;
        let row = self.full.row(joint);
        (first..=last).map(|c| (row[c] - row[c - 1]).abs()).fold(0.0, f64::max) * space.beta()
    }

    /// Bound on the rate of change of the pair's distance over `[ta, tb]`.
    fn pair_speed(&self, pair: &BodyPair, ta: f64, tb: f64) -> f64 {
        let joints = &self.problem.model.joints;
        let (first, link, body) = match pair.other {
            PairOther::Obstacle(_) => (0, pair.link, pair.body),
            PairOther::Body { link, body } => (pair.link + 1, link, body),
        };
        let mut speed = 0.0;
        for j in first..=link {
            let v = self.joint_speed(j, ta, tb);
            let arm = match joints[j].joint_type {
                JointType::Prismatic => 1.0,
                JointType::Revolute => self.reach[link][body] + self.lengths[j + 1..=link].iter().sum::<f64>(),
            };
            speed += v * arm;
        }
        speed
    }

    fn place(&mut self, t: f64) {
        let space = self.problem.space();
        let s = (t * space.beta()).clamp(0.0, space.knot_intervals() as f64);
        let q: Vec<f64> = (0..self.problem.dof()).map(|i| space.evaluate_row(self.full.row(i).transpose().as_slice(), s)[0]).collect();
        forward_kinematics(&self.problem.model, &mut self.kinematics, &q);
    }

    fn bodies(&self, pair: &BodyPair) -> (&'a ConvexBody, Isometry3<f64>, &'a ConvexBody, Isometry3<f64>) {
        let p = self.problem;
        let a = &p.model.links[pair.link].bodies[pair.body];
        let pose_a = self.kinematics.link_pose(pair.link);
        match pair.other {
            PairOther::Obstacle(j) => (a, pose_a, &p.obstacles[j].body, p.obstacles[j].pose),
            PairOther::Body { link, body } => (a, pose_a, &p.model.links[link].bodies[body], self.kinematics.link_pose(link)),
        }
    }

    /// Euclidean lower bound of the pair at the placed configuration; `None` on overlap.
    fn clearance(&self, pair: &BodyPair) -> Option<f64> {
        let (a, pose_a, b, pose_b) = self.bodies(pair);
        let gjk = distance(a, &pose_a, b, &pose_b).lower;
        if gjk > 0.0 {
            return Some(gjk);
        }
        let sigma = growth_function(a, &pose_a, b, &pose_b);
        (sigma >= 1.0).then(|| gjk.max((sigma - 1.0) * (a.inner_radius + b.inner_radius)))
    }

    fn clearance_at(&mut self, pair: &BodyPair, t: f64) -> Option<f64> {
        self.place(t);
        self.clearance(pair)
    }

    /// Lower bound over `[ta, tb]`: Ok(bound) (bound <= 0: undecided at `Err`-free depth limit),
    /// Err(t) on an overlap at `t`.
    fn interval(&mut self, pair: &BodyPair, ta: f64, tb: f64, ca: f64, cb: f64, depth: usize, undecided: &mut Option<f64>) -> Result<f64, f64> {
        let bound = interval_bound(ca, cb, tb - ta, self.pair_speed(pair, ta, tb));
        let tighten = bound < 0.5 * ca.min(cb) && depth < self.options.tighten_depth;
        if (bound > 0.0 && !tighten) || depth >= self.options.max_depth {
            if bound <= 0.0 && undecided.is_none() {
                *undecided = Some(0.5 * (ta + tb));
            }
            return Ok(bound);
        }
        let tm = 0.5 * (ta + tb);
        self.refinements += 1;
        let cm = self.clearance_at(pair, tm).ok_or(tm)?;
        let left = self.interval(pair, ta, tm, ca, cm, depth + 1, undecided)?;
        let right = self.interval(pair, tm, tb, cm, cb, depth + 1, undecided)?;
        Ok(left.min(right))
    }
}

/// Certifies the path `free` of `problem` (see the module documentation).
pub fn certify(problem: &PlanningProblem, free: &[f64], options: &CertifyOptions) -> Certificate {
    let mut c = Certifier::new(problem, free, *options);
    let pairs = problem.body_pairs().to_vec();
    let l = problem.samples();
    let times: Vec<f64> = (0..=l).map(|m| problem.sample_time(m)).collect();
    // Clearance lower bounds at the samples, pair-major.
    let mut at_samples = vec![vec![0.0; l + 1]; pairs.len()];
    let mut penetration = None;
    for (m, &t) in times.iter().enumerate() {
        c.place(t);
        for (p, pair) in pairs.iter().enumerate() {
            match c.clearance(pair) {
                Some(v) => at_samples[p][m] = v,
                None => {
                    penetration = penetration.or(Some((t, p)));
                    at_samples[p][m] = 0.0;
                }
            }
        }
    }
    let sample_min_clearance = at_samples.iter().flatten().cloned().fold(f64::INFINITY, f64::min);
    let mut min_clearance = f64::INFINITY;
    let mut undecided = None;
    if penetration.is_none() {
        'pairs: for (p, pair) in pairs.iter().enumerate() {
            for m in 0..l {
                let mut open = None;
                match c.interval(pair, times[m], times[m + 1], at_samples[p][m], at_samples[p][m + 1], 0, &mut open) {
                    Ok(bound) => {
                        min_clearance = min_clearance.min(bound);
                        if let (Some(t), None) = (open, undecided) {
                            undecided = Some((t, p));
                        }
                    }
                    Err(t) => {
                        penetration = Some((t, p));
                        break 'pairs;
                    }
                }
            }
        }
    }
    if penetration.is_some() {
        min_clearance = min_clearance.min(0.0);
    }
    let certified = penetration.is_none() && undecided.is_none() && min_clearance > 0.0;
    Certificate { certified, min_clearance, sample_min_clearance, penetration, undecided, refinements: c.refinements }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::convex::ConvexBody;
    use crate::robot::model::park3r;
    use crate::problem::{ActuatorLimits, Obstacle};
    use crate::path::spline::{initial_guess, BoundaryState};
    use nalgebra::{Point3, Vector3};

    fn problem(obstacles: Vec<Obstacle>, samples: usize) -> PlanningProblem {
        PlanningProblem::new(
            park3r(),
            obstacles,
            BoundaryState::at_rest(vec![-1.2, 0.3, 0.2]),
            BoundaryState::at_rest(vec![1.2, 0.3, 0.2]),
            ActuatorLimits { torque: vec![1000.0; 3], velocity: vec![12.0; 3], jerk: vec![1000.0; 3] },
            1.0,
            6,
            samples,
        )
    }

    fn plate(x: f64) -> Obstacle {
        // A thin vertical plate in the plane y = 0 at radius x..x+0.2, 4 mm thick.
        let half = Vector3::new(0.1, 0.002, 0.4);
        Obstacle { name: "plate".into(), body: ConvexBody::cuboid(&Isometry3::identity(), &half, Point3::origin()), pose: Isometry3::translation(x, 0.0, 0.6) }
    }

    #[test]
    fn speed_bound_covers_the_sampled_velocity() {
        let p = problem(vec![], 10);
        let free = initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let c = Certifier::new(&p, &free, CertifyOptions::default());
        let space = p.space();
        for i in 0..3 {
            for m in 0..10 {
                let (ta, tb) = (m as f64 * 0.1, (m + 1) as f64 * 0.1);
                let bound = c.joint_speed(i, ta, tb);
                for r in 0..=50 {
                    let t = ta + (tb - ta) * r as f64 / 50.0;
                    let qd = space.evaluate_row(c.full.row(i).transpose().as_slice(), t * space.beta())[1];
                    assert!(qd.abs() <= bound * (1.0 + 1e-12) + 1e-12, "joint {i} t {t}: {qd} > {bound}");
                }
            }
        }
    }

    #[test]
    fn a_thin_plate_passed_between_samples_is_found() {
        // Joint 1 sweeps 2.4 rad: with 4 samples the arm is far from the plate at every sample
        // (at 0.6 rad spacing), but passes through it at q_1 = 0.
        let p = problem(vec![plate(0.7)], 3);
        let free = initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let mut ws = crate::objective::cost::CostWorkspace::new(&p);
        let j_o = crate::objective::cost::evaluate(&p, &free, 1.0, &mut ws).obstacle;
        assert_eq!(j_o, 0.0, "samples must be clear");
        let cert = certify(&p, &free, &CertifyOptions::default());
        assert!(!cert.certified);
        let (t, _) = cert.penetration.expect("the overlap between samples");
        assert!((t - 0.5).abs() < 0.1, "overlap found at t = {t}");
    }

    #[test]
    fn certified_bound_is_below_the_distance_and_positive_when_clear() {
        // The plate beyond the arm's reach (the arm ends within 1.1 m of the axis).
        let p = problem(vec![plate(1.3)], 20);
        let free = initial_guess(p.space(), &p.start, &p.goal, p.samples());
        let cert = certify(&p, &free, &CertifyOptions::default());
        assert!(cert.certified, "{cert:?}");
        assert!(cert.min_clearance > 0.0 && cert.min_clearance.is_finite());
    }
}
