//! Homotopy classes of paths (the automatic search's class test, `search::automatic`'s module
//! doc): two paths are in one class when every path on the straight segment between their free
//! coefficients keeps the growth function `sigma* >= CLASS_GROWTH` for every link body and
//! scene obstacle at every sample, so that no obstacle lies between them; classes are formed
//! greedily in ascending `J_d`.

use crate::geometry::growth::{bounding_balls_disjoint, growth_function};
use crate::problem::PlanningProblem;
use crate::robot::kinematics::{forward_kinematics, KinematicsData};

/// Intermediate paths `t = i / SEGMENT_POINTS` of the class test.
const SEGMENT_POINTS: usize = 8;
/// The least growth function `sigma*` along the segment between two paths of one class.
pub const CLASS_GROWTH: f64 = 0.5;

/// Whether two paths are in the same class (module doc): every path on the straight segment
/// between their free coefficients keeps `sigma* >= CLASS_GROWTH` for every link body and obstacle.
pub fn same_class(checker: &PlanningProblem, kinematics: &mut KinematicsData, a: &[f64], b: &[f64]) -> bool {
    let mut x = vec![0.0; a.len()];
    (1..SEGMENT_POINTS).all(|i| {
        let t = i as f64 / SEGMENT_POINTS as f64;
        for ((xi, ai), bi) in x.iter_mut().zip(a).zip(b) {
            *xi = (1.0 - t) * ai + t * bi;
        }
        least_growth(checker, &x, kinematics) >= CLASS_GROWTH
    })
}

/// The least growth function `sigma*` over the samples, the link bodies and the scene's obstacles
/// of the path `free` (1 when no pair's bounding balls meet; below 1 where a link penetrates).
pub fn least_growth(problem: &PlanningProblem, free: &[f64], kinematics: &mut KinematicsData) -> f64 {
    let space = problem.space();
    let full = space.expand(free, &problem.start, &problem.goal);
    let rows: Vec<Vec<f64>> = (0..problem.dof()).map(|i| full.row(i).iter().copied().collect()).collect();
    let k = space.knot_intervals() as f64;
    let mut q = vec![0.0; problem.dof()];
    let mut least = 1.0f64;
    for m in 0..=problem.samples() {
        let s = k * m as f64 / problem.samples() as f64;
        for (qi, row) in q.iter_mut().zip(&rows) {
            *qi = space.evaluate_row(row, s)[0];
        }
        forward_kinematics(&problem.model, kinematics, &q);
        for (i, link) in problem.model.links.iter().enumerate() {
            let pose = kinematics.link_pose(i);
            for body in &link.bodies {
                for obstacle in problem.obstacles.iter().filter(|o| !o.robot_body) {
                    if !bounding_balls_disjoint(body, &pose, &obstacle.body, &obstacle.pose) {
                        least = least.min(growth_function(body, &pose, &obstacle.body, &obstacle.pose));
                    }
                }
            }
        }
    }
    least
}

/// Greedy classes (module doc): indices into `paths`, each class's best first.
pub fn classes(checker: &PlanningProblem, paths: &[(Vec<f64>, f64, usize)]) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..paths.len()).collect();
    order.sort_by(|&a, &b| paths[a].1.total_cmp(&paths[b].1).then(paths[a].2.cmp(&paths[b].2)));
    let mut kinematics = KinematicsData::new(&checker.model);
    let mut result: Vec<Vec<usize>> = Vec::new();
    for i in order {
        match result.iter_mut().find(|class| same_class(checker, &mut kinematics, &paths[class[0]].0, &paths[i].0)) {
            Some(class) => class.push(i),
            None => result.push(vec![i]),
        }
    }
    result
}
