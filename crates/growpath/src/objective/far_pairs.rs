//! The far-pair cache of the clearance constraints: pairs proven beyond the margin at a sample
//! without a distance computation, from an earlier evaluation's bound and how far the arm can
//! have moved since.
//!
//! For every sample `m` and body pair `p` the cache keeps a certified lower bound `L` of the
//! pair's Euclidean distance (a bounding-ball distance or GJK's lower bound) and the joint
//! positions `q_a` it was proven at. At the same sample of a later evaluation, with positions `q`,
//! no point of a body on link `i` has moved (relative to the pair's other body) by more than
//! `M = sum_j |q_j - q_a,j| r_ij` along the straight joint-space path from `q_a` to `q`: a point at
//! distance `r` from a revolute joint's axis travels `r |dq_j|` at most, and `r_ij` bounds it by
//! the body's largest distance from its link origin plus the link lengths `|o_k - o_k-1|` from
//! joint `j` to link `i` (configuration-independent for revolute joints; the certificate's speed
//! bound, `search::certify`, with finite steps in place of velocities). For an obstacle pair the
//! joints are `0..=i`; for a link-link pair `(a, b)`, `a < b`, only `a < j <= b` move the bodies
//! relative to each other. The distance is 1-Lipschitz in that displacement, so it is at least
//! `L - M`, and a pair whose `L - M` exceeds the constraint's required distance (by
//! [`SKIP_SLACK`]) has `psi = 0` and no gradient, exactly what the distance computation would
//! give: the results are the same bits with or without the cache, whatever it holds.
//!
//! The same arms bound a clearance row's gradient (`objective::linearize::linearize_within`): the
//! distance's derivative with respect to `q_j` is `n . (a_j x (x - p_j))` at a witness point `x`
//! (unit normal `n`, unit axis `a_j` through `p_j`), at most the body's arm `r_ij` in magnitude;
//! [`FarPairCache::gradient_bound`] sums them over the joints that move either body. A row whose
//! pair is proven farther beyond the margin than a trust-region step can bring it is left out
//! before its distance is computed.
//!
//! It also keeps, per sample and pair, the direction GJK last separated the bodies along: their
//! projections onto it are a lower bound of the distance at any later poses
//! ([`separation_along`]), two support evaluations where GJK takes several, and, as the poses
//! change little between evaluations, mostly enough to prove a pair beyond a row's threshold.
//!
//! The cache is a workspace (per solve and thread, like the cost's other buffers), kept apart
//! from the problem. Chains with a prismatic joint (whose link lengths vary) or with dependent
//! bodies (mimic joints, whose motion these arms do not bound) get no cache.

use nalgebra::{Isometry3, Vector3};

use crate::geometry::convex::ConvexBody;
use crate::problem::{BodyPair, PairOther, PlanningProblem};
use crate::robot::model::JointType;

/// How far (m) beyond the required distance a bound must prove a pair before its distance is
/// skipped: GJK, run, would prove the required distance (its lower bound converges to the
/// distance to a relative 1e-9), so the skipped pair is one the computation sends to `psi = 0`.
pub const SKIP_SLACK: f64 = 1e-6;

/// The largest distance from a body's link origin to a point of the body (link frame): its
/// farthest vertex for a polytope, else the far side of its bounding ball.
pub fn body_reach(body: &ConvexBody) -> f64 {
    if body.is_polytope() && !body.vertices().is_empty() {
        body.vertices().iter().map(|v| v.coords.norm()).fold(0.0, f64::max)
    } else {
        body.ball_centre.coords.norm() + body.ball_radius
    }
}

/// The joints that move a pair's bodies relative to each other, with each one's arm `r_j`
/// (a point of the moving body is at most `r_j` from joint `j`'s axis; revolute joints only).
pub fn pair_arms(problem: &PlanningProblem, pair: &BodyPair) -> Vec<(usize, f64)> {
    let model = &problem.model;
    let (first, link, body) = match pair.other {
        PairOther::Obstacle(_) => (0, pair.link, pair.body),
        PairOther::Body { link, body } => (pair.link + 1, link, body),
    };
    let reach = body_reach(&model.links[link].bodies[body]);
    (first..=link)
        .map(|j| (j, reach + model.joints[j + 1..=link].iter().map(|k| k.placement.translation.vector.norm()).sum::<f64>()))
        .collect()
}

/// A lower bound of the distance of two placed convex bodies from a unit direction `n` (world,
/// from A towards B): `min_(y in B) n.y - max_(x in A) n.x`, as projecting onto `n` shortens no
/// distance. Any `n` gives a valid bound (negative where it does not separate them); the
/// direction of the closest points gives the distance itself.
pub fn separation_along(a: &ConvexBody, pose_a: &Isometry3<f64>, b: &ConvexBody, pose_b: &Isometry3<f64>, n: &Vector3<f64>) -> f64 {
    let farthest_a = n.dot(&(pose_a * a.seed()).coords) + a.support_value_rel(&pose_a.rotation.inverse_transform_vector(n));
    let nearest_b = n.dot(&(pose_b * b.seed()).coords) - b.support_value_rel(&pose_b.rotation.inverse_transform_vector(&-n));
    nearest_b - farthest_a
}

/// The arm of joint `j` for a body on link `link`: the body's reach plus the link lengths from
/// joint `j` out to its link, at least the distance of any point of the body from joint `j`'s axis.
fn arm(problem: &PlanningProblem, j: usize, link: usize, body: usize) -> f64 {
    let model = &problem.model;
    body_reach(&model.links[link].bodies[body]) + model.joints[j + 1..=link].iter().map(|k| k.placement.translation.vector.norm()).sum::<f64>()
}

/// A bound on `sum_j |dc/dq_j|` of a pair's clearance `c` where the bodies are apart, as the cost
/// computes it: each body's gradient over the joints up to its link (for a link-link pair both
/// bodies' terms, which cancel in exact arithmetic below the lower link, are bounded apart).
pub fn pair_gradient_bound(problem: &PlanningProblem, pair: &BodyPair) -> f64 {
    let body_sum = |link: usize, body: usize| (0..=link).map(|j| arm(problem, j, link, body)).sum::<f64>();
    let first = body_sum(pair.link, pair.body);
    match pair.other {
        PairOther::Obstacle(_) => first,
        PairOther::Body { link, body } => first + body_sum(link, body),
    }
}

/// Per sample and body pair, a distance lower bound and the joint positions it holds at (see the
/// module documentation).
#[derive(Clone, Debug, Default)]
pub struct FarPairCache {
    dof: usize,
    pairs: usize,
    /// Per pair, `dof` arms (0 for the joints that do not move it).
    arms: Vec<f64>,
    /// Per pair, [`pair_gradient_bound`].
    gradient_bounds: Vec<f64>,
    /// Per sample and pair (sample-major): the bound, `-inf` where there is none.
    lower: Vec<f64>,
    /// Per sample and pair, the `dof` joint positions of its bound.
    anchors: Vec<f64>,
    /// Per sample and pair, the unit direction (world, from A to B) of the last GJK run that found
    /// the bodies apart; zero where there is none.
    directions: Vec<Vector3<f64>>,
    /// Pairs skipped so far.
    pub skips: u64,
}

impl FarPairCache {
    /// An empty cache for the samples and pairs of `problem`; none (it proves nothing) for a
    /// chain with a prismatic joint.
    pub fn new(problem: &PlanningProblem) -> Self {
        let model = &problem.model;
        if !model.dependents.is_empty() || model.joints.iter().any(|j| j.joint_type == JointType::Prismatic) {
            return FarPairCache::default();
        }
        let (dof, pairs, samples) = (problem.dof(), problem.body_pairs().len(), problem.samples() + 1);
        let mut arms = vec![0.0; pairs * dof];
        for (p, pair) in problem.body_pairs().iter().enumerate() {
            for (j, arm) in pair_arms(problem, pair) {
                arms[p * dof + j] = arm;
            }
        }
        let gradient_bounds = problem.body_pairs().iter().map(|pair| pair_gradient_bound(problem, pair)).collect();
        FarPairCache { dof, pairs, arms, gradient_bounds, lower: vec![f64::NEG_INFINITY; samples * pairs], anchors: vec![0.0; samples * pairs * dof], directions: vec![Vector3::zeros(); samples * pairs], skips: 0 }
    }

    /// Bytes a cache of these sizes holds.
    pub fn bytes(dof: usize, pairs: usize, samples: usize) -> f64 {
        8.0 * (pairs * (dof + 1) + samples * pairs * (dof + 4)) as f64
    }

    /// Whether pair `p` at sample `m`, at joint positions `q`, is proven farther apart than
    /// `required + SKIP_SLACK` by its bound.
    #[inline]
    pub fn proves_beyond(&mut self, m: usize, p: usize, q: &[f64], required: f64) -> bool {
        let slot = m * self.pairs + p;
        let Some(&lower) = self.lower.get(slot) else { return false };
        let threshold = required + SKIP_SLACK;
        if lower <= threshold {
            return false;
        }
        let anchor = &self.anchors[slot * self.dof..(slot + 1) * self.dof];
        let arms = &self.arms[p * self.dof..(p + 1) * self.dof];
        let mut motion = 0.0;
        for ((q, a), r) in q.iter().zip(anchor).zip(arms) {
            motion += (q - a).abs() * r;
        }
        // The rounding of the sum, well below the slack, is covered by its relative widening.
        let proven = lower - motion * (1.0 + 1e-12) > threshold;
        self.skips += proven as u64;
        proven
    }

    /// [`pair_gradient_bound`] of pair `p` (m per rad); `None` without a cache (a prismatic joint).
    #[inline]
    pub fn gradient_bound(&self, p: usize) -> Option<f64> {
        self.gradient_bounds.get(p).copied()
    }

    /// The separating direction kept for pair `p` at sample `m`, if any.
    #[inline]
    pub fn direction(&self, m: usize, p: usize) -> Option<Vector3<f64>> {
        self.directions.get(m * self.pairs + p).filter(|n| **n != Vector3::zeros()).copied()
    }

    /// Keeps `n`, the unit direction from A to B of a GJK run that found pair `p` apart at sample `m`.
    #[inline]
    pub fn keep_direction(&mut self, m: usize, p: usize, n: Vector3<f64>) {
        if let Some(slot) = self.directions.get_mut(m * self.pairs + p) {
            *slot = n;
        }
    }

    /// Records `lower`, a lower bound of pair `p`'s distance at sample `m` at joint positions `q`.
    #[inline]
    pub fn record(&mut self, m: usize, p: usize, q: &[f64], lower: f64) {
        let slot = m * self.pairs + p;
        if slot < self.lower.len() {
            self.lower[slot] = lower;
            self.anchors[slot * self.dof..(slot + 1) * self.dof].copy_from_slice(q);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::distance::distance;
    use crate::objective::cost::{constraints_per_sample, AugmentedTerms, CostWorkspace};
    use crate::objective::hard_constraints::evaluate_augmented;
    use crate::path::spline::initial_guess;
    use crate::problem::{paper_example, HardConstraints};
    use crate::robot::kinematics::{forward_kinematics, KinematicsData};

    fn constrained(clearance: f64) -> PlanningProblem {
        paper_example(8, 24).with_self_collision(vec![(0, 2)]).with_constraints(Some(HardConstraints { clearance, ..HardConstraints::default() }))
    }

    #[test]
    fn the_motion_bound_covers_the_change_of_every_distance() {
        // Random pairs of configurations, near and far apart: no pair's distance falls by more
        // than the arms times the joint steps.
        let p = constrained(0.01);
        let cache = FarPairCache::new(&p);
        let mut ks = [KinematicsData::new(&p.model), KinematicsData::new(&p.model)];
        let mut tight: f64 = 0.0;
        for trial in 0..400 {
            let spread = [0.01, 0.1, 1.0][trial % 3];
            let q0: Vec<f64> = (0..3).map(|j| 2.0 * ((trial * 7 + j * 3) as f64 * 0.731).sin()).collect();
            let q1: Vec<f64> = q0.iter().enumerate().map(|(j, q)| q + spread * ((trial * 5 + j) as f64 * 1.37).cos()).collect();
            forward_kinematics(&p.model, &mut ks[0], &q0);
            forward_kinematics(&p.model, &mut ks[1], &q1);
            for (index, pair) in p.body_pairs().iter().enumerate() {
                let d = |k: &KinematicsData| {
                    let a = &p.model.links[pair.link].bodies[pair.body];
                    match pair.other {
                        PairOther::Obstacle(o) => distance(a, &k.link_pose(pair.link), &p.obstacles[o].body, &p.obstacles[o].pose).lower,
                        PairOther::Body { link, body } => distance(a, &k.link_pose(pair.link), &p.model.links[link].bodies[body], &k.link_pose(link)).lower,
                    }
                };
                let (d0, d1) = (d(&ks[0]), d(&ks[1]));
                if d0 <= 0.0 {
                    continue;
                }
                let motion: f64 = (0..3).map(|j| (q1[j] - q0[j]).abs() * cache.arms[index * 3 + j]).sum();
                assert!(d1 >= d0 - motion - 1e-9, "trial {trial}, pair {index}: {d1} < {d0} - {motion}");
                if motion > 0.0 {
                    tight = tight.max((d0 - d1) / motion);
                }
            }
        }
        assert!(tight > 0.3, "the bound is far from tight: {tight}");
    }

    #[test]
    fn separation_along_any_direction_is_at_most_the_distance_and_along_gjks_is_it() {
        use crate::geometry::distance::distance_with_gradient;
        let p = constrained(0.01);
        let mut k = KinematicsData::new(&p.model);
        let (mut apart, mut tight) = (0, 0);
        for trial in 0..300 {
            let q: Vec<f64> = (0..3).map(|j| 2.0 * ((trial * 7 + j * 3) as f64 * 0.731).sin()).collect();
            forward_kinematics(&p.model, &mut k, &q);
            for pair in p.body_pairs() {
                let a = &p.model.links[pair.link].bodies[pair.body];
                let (b, pose_b) = match pair.other {
                    PairOther::Obstacle(o) => (&p.obstacles[o].body, p.obstacles[o].pose),
                    PairOther::Body { link, body } => (&p.model.links[link].bodies[body], k.link_pose(link)),
                };
                let pose_a = k.link_pose(pair.link);
                let exact = distance_with_gradient(a, &pose_a, b, &pose_b);
                let d = exact.distance.upper;
                for i in 0..4 {
                    let n = Vector3::new((trial + i) as f64 * 0.3, (i as f64 * 1.7).cos(), (trial as f64 * 0.11).sin()).normalize();
                    assert!(separation_along(a, &pose_a, b, &pose_b, &n) <= d + 1e-12, "trial {trial}");
                }
                if exact.distance.lower > 0.0 {
                    apart += 1;
                    let along = separation_along(a, &pose_a, b, &pose_b, &exact.grad_b.linear);
                    assert!(along <= d + 1e-12 && along >= exact.distance.lower - 1e-9 * d, "trial {trial}: {along} vs [{}, {d}]", exact.distance.lower);
                    tight += 1;
                }
            }
        }
        assert!(apart > 100 && tight == apart);
    }

    #[test]
    fn evaluations_are_the_same_bits_with_the_cache_and_skip_pairs() {
        // Points along directions, as line searches take them, small steps and large; some
        // multipliers positive. With the cache and without, the same value and gradient bits.
        let p = constrained(0.05);
        let x0: Vec<f64> = initial_guess(p.space(), &p.start, &p.goal, p.samples()).iter().enumerate().map(|(i, c)| c + 0.05 * (1.3 * i as f64).sin()).collect();
        let count = constraints_per_sample(&p) * (p.samples() + 1);
        let terms = AugmentedTerms { multipliers: (0..count).map(|i| if i % 11 == 0 { 0.4 } else { 0.0 }).collect(), rho: 30.0, instants: Vec::new(), limit_instants: Vec::new(), inverse_hessian: None, pose_multipliers: Vec::new() };
        let mut cached = CostWorkspace::new(&p);
        let mut plain = CostWorkspace::new(&p);
        plain.far_pairs = FarPairCache::default();
        let (mut g_cached, mut g_plain) = (vec![0.0; x0.len()], vec![0.0; x0.len()]);
        for step in 0..30 {
            let size = [1e-4, 1e-3, 1e-2, 0.1][step % 4];
            let x: Vec<f64> = x0.iter().enumerate().map(|(i, c)| c + size * ((step * 13 + i) as f64 * 0.9).sin()).collect();
            let with = evaluate_augmented(&p, &x, &terms, &mut cached, Some(&mut g_cached), None);
            let without = evaluate_augmented(&p, &x, &terms, &mut plain, Some(&mut g_plain), None);
            assert_eq!(with, without, "step {step}");
            assert_eq!(g_cached, g_plain, "step {step}");
            assert_eq!(evaluate_augmented(&p, &x, &terms, &mut cached, None, None), evaluate_augmented(&p, &x, &terms, &mut plain, None, None), "step {step}, value only");
        }
        assert!(cached.far_pairs.skips > 0 && plain.far_pairs.skips == 0, "skips {}", cached.far_pairs.skips);
        assert!(cached.pair_evaluations < plain.pair_evaluations, "{} vs {}", cached.pair_evaluations, plain.pair_evaluations);
    }
}
