//! `Planner`: one planning problem (eq. (10)) with the optimiser and the global search.

use growpath::optimize::bfgs::BfgsStatus;
use growpath::objective::cost::{evaluate, evaluate_with_gradient, finite_difference_gradient, sample_trajectory, CostValue, CostWorkspace};
use growpath::search::automatic::{automatic_search, AutomaticSearchOptions, Budget, OriginNames, SolveEvent};
use growpath::search::global_search::global_search_with_progress;
use growpath::optimize::solution::{ConstrainedSolver, Method, OptimizerOptions, PathSolution};
use growpath::search::admissible::{check_boundary_postures, check_memory, describe_pair, memory_available, PostureFault, ProblemSizes, SizeField};
use growpath::search::certify::{certify, Certificate, CertifyOptions};
use growpath::search::hold_margin::{solve_path_certified_from, solve_path_certified_with_certificates};
use growpath::search::limits::{certify_limits, part_name, unit, LimitCertificate, LimitOptions};
use growpath::search::violations::pair_signed_distance;
use growpath::problem::{ActuatorLimits, HardConstraints, LinkBody, Obstacle, PairOther, PairSelection, PlanningProblem, PoseBoundary};
use growpath::robot::inverse_kinematics::PoseTarget;
use growpath::path::spline::{initial_guess, BoundaryState};
use nalgebra::Point3;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use growpath::geometry::convex::ConvexBody;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{body_spec, convex_body, pose};
use crate::robot::PyRobot;

/// A boundary state as (position, velocity, acceleration).
type StateSpec = (Vec<f64>, Vec<f64>, Vec<f64>);
/// An obstacle as (name, body in its frame, 4x4 pose of its frame in the base frame, seed): the
/// body a list of vertices (a polytope) or a body spec dict (`convert`), whose seed the fourth
/// entry replaces.
type ObstacleSpec<'py> = (String, Bound<'py, PyAny>, [[f64; 4]; 4], [f64; 3]);
/// A free boundary posture as (moving link index, 4x4 frame offset in that link, 4x4 target
/// pose in the base frame, position tolerance m, orientation tolerance rad).
type PoseSpec = (usize, [[f64; 4]; 4], [[f64; 4]; 4], f64, f64);

fn pose_boundary(spec: Option<PoseSpec>, n: usize, what: &str) -> PyResult<Option<PoseBoundary>> {
    let Some((link, offset, target, position_tolerance, orientation_tolerance)) = spec else { return Ok(None) };
    if link >= n {
        return Err(PyValueError::new_err(format!("{what}: link must be a moving link index 0..{}, got {link}", n - 1)));
    }
    if !(position_tolerance > 0.0 && orientation_tolerance > 0.0 && position_tolerance.is_finite() && orientation_tolerance.is_finite()) {
        return Err(PyValueError::new_err(format!("{what}: tolerances must be positive, got {position_tolerance}, {orientation_tolerance}")));
    }
    let target = PoseTarget { link, offset: pose(offset, &format!("{what} offset"))?, pose: pose(target, &format!("{what} target"))? };
    Ok(Some(PoseBoundary { target, position_tolerance, orientation_tolerance }))
}

/// The obstacle body of a spec, grown about `seed`.
fn obstacle_body(body: &Bound<'_, PyAny>, seed: [f64; 3], what: &str) -> PyResult<ConvexBody> {
    if let Ok(d) = body.cast::<PyDict>() {
        let spec = d.copy()?;
        spec.set_item("seed", seed)?;
        return body_spec(spec.as_any(), what);
    }
    let vertices: Vec<[f64; 3]> = body.extract().map_err(|_| PyTypeError::new_err(format!("{what}: expected a list of vertices or a body spec dict")))?;
    convex_body(vertices, seed, what)
}

fn state(spec: StateSpec) -> BoundaryState {
    BoundaryState { position: spec.0, velocity: spec.1, acceleration: spec.2 }
}

/// The planning problem of one robot among obstacles, ready to be solved.
#[pyclass(name = "Planner", module = "growpath._core", frozen)]
pub struct PyPlanner {
    pub(crate) problem: PlanningProblem,
}

/// The optimiser options of `solve`, `global_search` and `automatic_search`, given as keywords
/// (`method`, `relative_decrease`, `obstacle_tolerance`, `penalty_factor`,
/// `initial_penalty_ratio`, `max_bfgs_runs`, `max_line_searches`, `constrained_solver`); a keyword
/// left out keeps `OptimizerOptions::default()`'s value.
fn options_from(keywords: Option<&Bound<'_, PyDict>>) -> PyResult<OptimizerOptions> {
    let mut options = OptimizerOptions::default();
    let Some(keywords) = keywords else { return Ok(options) };
    for (key, value) in keywords.iter() {
        let key: String = key.extract()?;
        match key.as_str() {
            "method" => {
                options.method = match value.extract::<String>()?.as_str() {
                    "fast" => Method::Fast,
                    "paper" => Method::Paper,
                    other => return Err(PyValueError::new_err(format!("method must be 'fast' or 'paper', got {other:?}"))),
                }
            }
            "relative_decrease" => options.relative_decrease = value.extract()?,
            "obstacle_tolerance" => options.obstacle_tolerance = value.extract()?,
            "penalty_factor" => options.penalty_factor = value.extract()?,
            "initial_penalty_ratio" => options.initial_penalty_ratio = value.extract()?,
            "max_bfgs_runs" => options.max_bfgs_runs = value.extract()?,
            "max_line_searches" => options.max_line_searches = value.extract()?,
            "constrained_solver" => {
                let name: String = value.extract()?;
                options.constrained_solver = ConstrainedSolver::from_name(&name).ok_or_else(|| PyValueError::new_err(format!("constrained_solver must be 'augmented' or 'sqp', got {name:?}")))?;
            }
            other => return Err(PyTypeError::new_err(format!("unexpected keyword argument {other:?}"))),
        }
    }
    Ok(options)
}

fn cost_dict<'py>(py: Python<'py>, cost: &CostValue) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("J", cost.total)?;
    d.set_item("J_d", cost.dynamic)?;
    d.set_item("J_o", cost.obstacle)?;
    Ok(d)
}

fn status_name(status: BfgsStatus) -> &'static str {
    match status {
        BfgsStatus::Converged => "converged",
        BfgsStatus::ZeroGradient => "zero_gradient",
        BfgsStatus::LineSearchFailed => "line_search_failed",
        BfgsStatus::StalledAtKink => "stalled_at_kink",
        BfgsStatus::MaxLineSearches => "max_line_searches",
    }
}

impl PyPlanner {
    /// `certify`'s dict of a clearance certificate of this planner's problem.
    fn certificate_dict<'py>(&self, py: Python<'py>, cert: &Certificate) -> PyResult<Bound<'py, PyDict>> {
        // (the native link's name; growpath.violations renames each side by the URDF link that
        // holds the body, from the pair indices of "..._pair")
        let describe = |p: usize| {
            let pair = &self.problem.body_pairs()[p];
            let first = &self.problem.model.links[pair.link].name;
            match pair.other {
                PairOther::Obstacle(j) => format!("{first} / obstacle {:?}", self.problem.obstacles[j].name),
                PairOther::Body { link, .. } => format!("{first} / {} (self)", self.problem.model.links[link].name),
            }
        };
        let d = PyDict::new(py);
        d.set_item("certified", cert.certified)?;
        d.set_item("min_clearance", cert.min_clearance)?;
        d.set_item("sample_min_clearance", cert.sample_min_clearance)?;
        d.set_item("penetration", cert.penetration.map(|(t, p)| (t, describe(p))))?;
        d.set_item("undecided", cert.undecided.map(|(t, p)| (t, describe(p))))?;
        d.set_item("penetration_pair", cert.penetration.map(|(_, p)| p))?;
        d.set_item("undecided_pair", cert.undecided.map(|(_, p)| p))?;
        d.set_item("violation_pair", cert.violations.first().map(|v| v.pair))?;
        d.set_item("refinements", cert.refinements)?;
        d.set_item("pairs", self.problem.body_pairs().len())?;
        d.set_item("required", cert.required)?;
        let parts = PyDict::new(py);
        for (name, part) in ["obstacle pairs", "self pairs"].iter().zip(&cert.parts) {
            let p = PyDict::new(py);
            p.set_item("pairs", part.pairs)?;
            p.set_item("min_clearance", part.min_clearance)?;
            p.set_item("worst", part.worst)?;
            p.set_item("required", part.required)?;
            parts.set_item(*name, p)?;
        }
        d.set_item("clearance_parts", parts)?;
        d.set_item("violations", cert.violations.len())?;
        let margin = |p: usize| cert.parts[self.problem.is_self_pair(&self.problem.body_pairs()[p]) as usize].required;
        d.set_item("violation", cert.violations.first().map(|v| (v.time, describe(v.pair), v.clearance, margin(v.pair))))?;
        d.set_item("violation_list", cert.violations.iter().map(|v| (v.time, v.pair, v.clearance)).collect::<Vec<_>>())?;
        Ok(d)
    }

    /// `certify_limits`'s dict of a limit certificate of this planner's problem.
    fn limits_dict<'py>(&self, py: Python<'py>, certificate: &LimitCertificate) -> PyResult<Bound<'py, PyDict>> {
        let joint_name = |j: usize| self.problem.model.joints[j].name.clone();
        let (mut parts, mut violations) = (Vec::new(), Vec::new());
        for part in &certificate.parts {
            let name = part_name(part.quantity);
            let d = PyDict::new(py);
            d.set_item("part", name)?;
            d.set_item("held", part.held)?;
            d.set_item("worst", part.worst)?;
            d.set_item("unit", unit(&self.problem, part.quantity))?;
            d.set_item("instant", part.instant)?;
            d.set_item("where", joint_name(part.joint))?;
            d.set_item("refinements", part.refinements)?;
            parts.push(d);
            for v in &part.violations {
                let d = PyDict::new(py);
                d.set_item("part", name)?;
                d.set_item("instant", v.time)?;
                d.set_item("where", joint_name(v.joint))?;
                d.set_item("side", if v.upper { "upper" } else { "lower" })?;
                d.set_item("amount", v.amount)?;
                violations.push(d);
            }
        }
        let d = PyDict::new(py);
        d.set_item("held", certificate.held())?;
        d.set_item("parts", parts)?;
        d.set_item("violations", violations)?;
        Ok(d)
    }

    fn solution_dict<'py>(&self, py: Python<'py>, solution: &PathSolution) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("free", solution.free.clone().into_pyarray(py))?;
        d.set_item("cost", cost_dict(py, &solution.cost)?)?;
        d.set_item("initial_cost", cost_dict(py, &solution.initial_cost)?)?;
        d.set_item("converged", solution.converged)?;
        d.set_item("message", &solution.message)?;
        let runs = pyo3::types::PyList::empty(py);
        for run in &solution.runs {
            let r = PyDict::new(py);
            r.set_item("obstacle_weight", run.obstacle_weight)?;
            r.set_item("kind", if run.augmented { "augmented_lagrangian" } else { "penalty" })?;
            r.set_item("status", status_name(run.bfgs.status))?;
            r.set_item("converged", run.bfgs.status.converged())?;
            r.set_item("message", run.bfgs.status.message())?;
            r.set_item("evaluations", run.bfgs.evaluations)?;
            let h = &run.bfgs.history;
            let column = |f: &dyn Fn(&growpath::optimize::bfgs::LineSearchRecord) -> f64| h.iter().map(f).collect::<Vec<f64>>().into_pyarray(py);
            let history = PyDict::new(py);
            history.set_item("J", column(&|r| r.cost.total))?;
            history.set_item("J_d", column(&|r| r.cost.dynamic))?;
            history.set_item("J_o", column(&|r| r.cost.obstacle))?;
            history.set_item("gradient_norm", column(&|r| r.gradient_norm))?;
            history.set_item("decrease", column(&|r| r.decrease))?;
            history.set_item("step", column(&|r| r.step))?;
            history.set_item("evaluations", h.iter().map(|r| r.evaluations as u64).collect::<Vec<u64>>().into_pyarray(py))?;
            r.set_item("history", history)?;
            runs.append(r)?;
        }
        d.set_item("runs", runs)?;
        if let Some(report) = &solution.constraints {
            let c = PyDict::new(py);
            let violations = PyDict::new(py);
            for (name, v) in growpath::objective::cost::CONSTRAINT_FAMILIES.iter().zip(report.max_violation) {
                violations.set_item(*name, v)?;
            }
            c.set_item("max_violation", violations)?;
            c.set_item("feasible", report.feasible)?;
            c.set_item("min_clearance", report.min_clearance)?;
            c.set_item("min_self_clearance", report.min_self_clearance)?;
            c.set_item("outer_iterations", report.outer_iterations)?;
            c.set_item("rho", report.rho)?;
            c.set_item("instants", report.instants)?;
            c.set_item("limit_instants", report.limit_instants)?;
            c.set_item("pair_evaluations", report.pair_evaluations)?;
            c.set_item("evaluations", report.evaluations)?;
            c.set_item("solver", report.solver.name())?;
            d.set_item("constraints", c)?;
        }
        if let Some(postures) = &solution.postures {
            let p = PyDict::new(py);
            p.set_item("start", postures.start.clone())?;
            p.set_item("goal", postures.goal.clone())?;
            let errors = PyDict::new(py);
            for (name, e) in ["start", "goal"].iter().zip(&postures.pose_errors) {
                errors.set_item(*name, e.map(|(position, orientation)| (position, orientation)))?;
            }
            p.set_item("pose_errors", errors)?;
            p.set_item("within_tolerance", postures.within_tolerance)?;
            d.set_item("postures", p)?;
        }
        Ok(d)
    }

    fn check_free(&self, free: &[f64]) -> PyResult<()> {
        if free.len() != self.problem.free_len() {
            return Err(PyValueError::new_err(format!("expected {} free coefficients, got {}", self.problem.free_len(), free.len())));
        }
        Ok(())
    }
}

#[pymethods]
impl PyPlanner {
    #[new]
    /// `self_collision_pairs`: link index pairs (a, b), a < b, every body pair of which is checked
    /// for self-collision; `self_body_pairs`: more self pairs, body by body, ((link, body), (link,
    /// body)) with the first link lower; `robot_bodies`: the robot's fixed bodies (base link), as
    /// obstacles are given, placed after the obstacles (their pairs are self pairs);
    /// `allowed`: ((link, body), obstacle index) pairs left out of every check (an index counts
    /// the obstacles, then the robot bodies);
    /// `constraints`: (joint_limits, velocity_limits, torque_limits, clearance, tolerance) for
    /// the hard-constraint mode (augmented Lagrangian), None for the paper's penalty mode, with
    /// `self_clearance` the self pairs' margin (m);
    /// `free_start` / `free_goal`: (link, offset, target, position tolerance, orientation
    /// tolerance) of a tool pose whose boundary posture is a variable of the optimisation, from
    /// the start / goal position (growpath::objective::pose_goal; a problem of the penalty mode
    /// then gets the constraints `HardConstraints::for_free_postures`).
    #[pyo3(signature = (robot, obstacles, start, goal, torque_limit, velocity_limit, jerk_limit, time, knot_intervals, samples, self_collision_pairs=Vec::new(), constraints=None, free_start=None, free_goal=None, self_body_pairs=Vec::new(), robot_bodies=Vec::new(), allowed=Vec::new(), self_clearance=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(robot: &PyRobot, obstacles: Vec<ObstacleSpec<'_>>, start: StateSpec, goal: StateSpec, torque_limit: Vec<f64>, velocity_limit: Vec<f64>, jerk_limit: Vec<f64>, time: f64, knot_intervals: usize, samples: usize, self_collision_pairs: Vec<(usize, usize)>, constraints: Option<(bool, bool, bool, f64, f64)>, free_start: Option<PoseSpec>, free_goal: Option<PoseSpec>, self_body_pairs: Vec<((usize, usize), (usize, usize))>, robot_bodies: Vec<ObstacleSpec<'_>>, allowed: Vec<((usize, usize), usize)>, self_clearance: f64) -> PyResult<Self> {
        let n = robot.model.dof();
        for (what, len) in [("start", start.0.len()), ("start", start.1.len()), ("start", start.2.len()), ("goal", goal.0.len()), ("goal", goal.1.len()), ("goal", goal.2.len()), ("torque_limit", torque_limit.len()), ("velocity_limit", velocity_limit.len()), ("jerk_limit", jerk_limit.len())] {
            if len != n {
                return Err(PyValueError::new_err(format!("{what}: expected {n} values per vector, got {len}")));
            }
        }
        if !(time > 0.0 && time.is_finite()) || knot_intervals < growpath::path::spline::MIN_KNOT_INTERVALS || samples < 1 {
            return Err(PyValueError::new_err(format!("need time > 0, knot_intervals >= {}, samples >= 1", growpath::path::spline::MIN_KNOT_INTERVALS)));
        }
        let bodies: Vec<usize> = robot.model.links.iter().map(|l| l.bodies.len()).collect();
        let fixed = obstacles.len() + robot_bodies.len();
        let body_pairs = bodies.iter().sum::<usize>() * fixed + self_collision_pairs.iter().filter(|&&(a, b)| a < b && b < bodies.len()).map(|&(a, b)| bodies[a] * bodies[b]).sum::<usize>() + self_body_pairs.len();
        let sizes = ProblemSizes { dof: n, knot_intervals, samples, body_pairs, combinations: 1, parallel: 1, constrained: constraints.is_some() || free_start.is_some() || free_goal.is_some() };
        check_memory(&sizes, memory_available()).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let robot_body_count = robot_bodies.len();
        let obstacles = obstacles
            .into_iter()
            .chain(robot_bodies)
            .enumerate()
            .map(|(j, (name, body, placement, seed))| {
                let robot_body = j + robot_body_count >= fixed;
                let what = if robot_body { "robot body" } else { "obstacle" };
                let body = obstacle_body(&body, seed, &format!("{what} {name:?}"))?;
                Ok(Obstacle { pose: pose(placement, &format!("{what} {name:?} pose"))?, name, body, robot_body })
            })
            .collect::<PyResult<Vec<_>>>()?;
        let limits = ActuatorLimits { torque: torque_limit, velocity: velocity_limit, jerk: jerk_limit };
        let links = robot.model.link_count();
        for &(a, b) in &self_collision_pairs {
            if !(a < b && b < links) {
                return Err(PyValueError::new_err(format!("self_collision_pairs: ({a}, {b}) is not a pair of link indices a < b < {links}")));
            }
        }
        let body = |(link, body): (usize, usize), what: &str| -> PyResult<LinkBody> {
            if link < links && body < bodies[link] {
                Ok(LinkBody { link, body })
            } else {
                Err(PyValueError::new_err(format!("{what}: ({link}, {body}) is no body of the robot")))
            }
        };
        let mut selection = PairSelection::of_link_pairs(&robot.model, &self_collision_pairs);
        for (a, b) in self_body_pairs {
            let (a, b) = (body(a, "self_body_pairs")?, body(b, "self_body_pairs")?);
            if a.link >= b.link {
                return Err(PyValueError::new_err(format!("self_body_pairs: {a:?} / {b:?}: the first link must be the lower")));
            }
            selection.self_pairs.push((a, b));
        }
        for (a, j) in allowed {
            if j >= fixed {
                return Err(PyValueError::new_err(format!("allowed: obstacle {j} out of range ({fixed} obstacles and robot bodies)")));
            }
            selection.allowed.push((body(a, "allowed")?, j));
        }
        if !(self_clearance >= 0.0 && self_clearance.is_finite()) {
            return Err(PyValueError::new_err(format!("self_clearance: need a margin >= 0, got {self_clearance}")));
        }
        let constraints = match constraints {
            None => None,
            Some((joint_limits, velocity_limits, torque_limits, clearance, tolerance)) => {
                if !(clearance >= 0.0 && clearance.is_finite() && tolerance > 0.0 && tolerance.is_finite()) {
                    return Err(PyValueError::new_err(format!("constraints: need clearance >= 0 and tolerance > 0, got {clearance}, {tolerance}")));
                }
                Some(HardConstraints { joint_limits, velocity_limits, torque_limits, clearance, self_clearance, tolerance })
            }
        };
        let free_postures = [pose_boundary(free_start, n, "free_start")?, pose_boundary(free_goal, n, "free_goal")?];
        let problem = PlanningProblem::new(robot.model.clone(), obstacles, state(start), state(goal), limits, time, knot_intervals, samples).with_pair_selection(selection).with_constraints(constraints).with_free_postures(free_postures);
        Ok(PyPlanner { problem })
    }

    /// Number of free coefficients, n (k - 1).
    #[getter]
    fn free_len(&self) -> usize {
        self.problem.free_len()
    }

    /// The paper's initial guess: free coefficients of the quintic-polynomial path.
    fn initial_guess<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        initial_guess(self.problem.space(), &self.problem.start, &self.problem.goal, self.problem.samples()).into_pyarray(py)
    }

    /// The full coefficient matrix n x (k + 5) (column c holds C_{c-2}) of free coefficients.
    fn coefficients<'py>(&self, py: Python<'py>, free: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let free = free.as_slice()?;
        self.check_free(free)?;
        let full = self.problem.space().expand(free, &self.problem.start, &self.problem.goal);
        let rows: Vec<Vec<f64>> = full.row_iter().map(|r| r.iter().copied().collect()).collect();
        Ok(PyArray2::from_vec2(py, &rows)?)
    }

    /// J, J_d and J_o of eq. (10) at `free` with obstacle weight `w_o`.
    fn evaluate<'py>(&self, py: Python<'py>, free: PyReadonlyArray1<'py, f64>, obstacle_weight: f64) -> PyResult<Bound<'py, PyDict>> {
        let free = free.as_slice()?;
        self.check_free(free)?;
        let mut ws = CostWorkspace::new(&self.problem);
        cost_dict(py, &evaluate(&self.problem, free, obstacle_weight, &mut ws))
    }

    /// (cost dict, gradient): the exact gradient, or with `finite_difference_step` the paper's
    /// central differences with that relative step.
    #[pyo3(signature = (free, obstacle_weight, finite_difference_step=None))]
    fn gradient<'py>(&self, py: Python<'py>, free: PyReadonlyArray1<'py, f64>, obstacle_weight: f64, finite_difference_step: Option<f64>) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyArray1<f64>>)> {
        let free = free.as_slice()?;
        self.check_free(free)?;
        let mut ws = CostWorkspace::new(&self.problem);
        let mut g = vec![0.0; free.len()];
        let cost = match finite_difference_step {
            None => evaluate_with_gradient(&self.problem, free, obstacle_weight, &mut ws, &mut g),
            Some(step) => finite_difference_gradient(&self.problem, free, obstacle_weight, step, &mut ws, &mut g),
        };
        Ok((cost_dict(py, &cost)?, g.into_pyarray(py)))
    }

    /// The trajectory at the l + 1 samples: dict of arrays t (l+1,), q, qd, qdd, jerk, tau (l+1, n).
    fn sample<'py>(&self, py: Python<'py>, free: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyDict>> {
        let free = free.as_slice()?;
        self.check_free(free)?;
        let mut ws = CostWorkspace::new(&self.problem);
        let traj = sample_trajectory(&self.problem, free, &mut ws);
        let d = PyDict::new(py);
        d.set_item("t", traj.time.into_pyarray(py))?;
        for (key, rows) in [("q", &traj.position), ("qd", &traj.velocity), ("qdd", &traj.acceleration), ("jerk", &traj.jerk), ("tau", &traj.torque)] {
            d.set_item(key, PyArray2::from_vec2(py, rows)?)?;
        }
        Ok(d)
    }

    /// Certified clearance of the path `free` over the whole of [0, T] (growpath::search::certify): dict
    /// with certified, min_clearance (m, certified lower bound on the Euclidean distance),
    /// sample_min_clearance, penetration / undecided (None or (t, pair description)), refinements,
    /// violation (None or (t, pair description, clearance, the pair's margin)).
    /// `clearance_parts`: per part, "obstacle pairs" and "self pairs" (pairs, min_clearance, worst = None or
    /// (t, pair index), required). `required`: the margin to prove for every pair (m; default the
    /// problem's certified margins, `HardConstraints::certified_margin`, 0 in the penalty mode).
    #[pyo3(signature = (free, max_depth=16, tighten_depth=8, required=None))]
    fn certify<'py>(&self, py: Python<'py>, free: PyReadonlyArray1<'py, f64>, max_depth: usize, tighten_depth: usize, required: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
        let free = free.as_slice()?.to_vec();
        self.check_free(&free)?;
        let margins = match required {
            Some(required) => CertifyOptions::proving(required),
            None => CertifyOptions::for_problem(&self.problem),
        };
        let cert = py.detach(|| certify(&self.problem, &free, &CertifyOptions { max_depth, tighten_depth, ..margins }));
        self.certificate_dict(py, &cert)
    }

    /// The two sides of body pair `index` (of `certify`'s "violation_list"): ((link, body),
    /// ("obstacle", obstacle index, 0) or ("body", link, body)), native link indices; an obstacle
    /// index past the scene's is one of the robot's fixed bodies (its base link's).
    fn pair_sides(&self, index: usize) -> PyResult<((usize, usize), (&'static str, usize, usize))> {
        let pair = self.problem.body_pairs().get(index).ok_or_else(|| PyValueError::new_err(format!("pair {index}: there are {} pairs", self.problem.body_pairs().len())))?;
        let other = match pair.other {
            PairOther::Obstacle(j) => ("obstacle", j, 0),
            PairOther::Body { link, body } => ("body", link, body),
        };
        Ok(((pair.link, pair.body), other))
    }

    /// Bounds (lower, upper) on the signed Euclidean distance (m; negative: minus the
    /// penetration depth) of body pair `index` on the path `free` at instant `t` (s)
    /// (growpath::search::violations).
    fn signed_distance(&self, free: PyReadonlyArray1<'_, f64>, index: usize, t: f64) -> PyResult<(f64, f64)> {
        let free = free.as_slice()?;
        self.check_free(free)?;
        if index >= self.problem.body_pairs().len() {
            return Err(PyValueError::new_err(format!("pair {index}: there are {} pairs", self.problem.body_pairs().len())));
        }
        Ok(pair_signed_distance(&self.problem, free, index, t))
    }

    /// The joint position, velocity and torque limits of the path `free` over the whole of [0, T]
    /// (growpath::search::limits; the parts the problem's hard constraints impose, none in the
    /// penalty mode): dict with "held", "parts" (one dict per part: "part", "held", "worst" (margin
    /// to the limit, positive inside), "unit", "instant" (s), "where" (joint name), "refinements"),
    /// "violations" (dicts "part", "instant", "where", "side" ("upper" / "lower"), "amount" past
    /// the limit).
    #[pyo3(signature = (free, max_depth=20, tighten_depth=4))]
    fn certify_limits<'py>(&self, py: Python<'py>, free: PyReadonlyArray1<'py, f64>, max_depth: usize, tighten_depth: usize) -> PyResult<Bound<'py, PyDict>> {
        let free = free.as_slice()?.to_vec();
        self.check_free(&free)?;
        let certificate = py.detach(|| certify_limits(&self.problem, &free, &LimitOptions { max_depth, tighten_depth, locate_worst: true }));
        self.limits_dict(py, &certificate)
    }

    /// The start and goal postures against every checked body pair (growpath::search::admissible):
    /// None, or (posture "start" / "goal", one-line description with the pair and the depth or distance).
    /// The fault as a dict: "boundary", "pair" (index, for `pair_sides`), "self_pair",
    /// "depth" (m, an overlap's penetration growth distance) or "distance" and "margin" (m), and
    /// "message" (the core's line, with the native link names).
    fn check_boundary_postures<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Err(fault) = check_boundary_postures(&self.problem) else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("boundary", fault.boundary.name())?;
        d.set_item("pair", fault.pair)?;
        d.set_item("self_pair", fault.self_pair)?;
        match fault.fault {
            PostureFault::Penetration { depth } => d.set_item("depth", depth)?,
            PostureFault::WithinMargin { distance, margin } => {
                d.set_item("distance", distance)?;
                d.set_item("margin", margin)?;
            }
        }
        d.set_item("message", fault.to_string())?;
        Ok(Some(d))
    }

    /// [`Self::check_boundary_postures`] with the fault's clearance (m: minus the penetration growth
    /// distance, or the distance below the margin), which ranks the IK branches of a pose goal.
    fn boundary_fault(&self) -> Option<(String, String, f64)> {
        check_boundary_postures(&self.problem).err().map(|fault| (fault.boundary.name().to_string(), fault.to_string(), fault.clearance()))
    }

    /// Pair `index` of the checked body pairs in words.
    fn describe_pair(&self, index: usize) -> PyResult<String> {
        if index >= self.problem.body_pairs().len() {
            return Err(PyValueError::new_err(format!("pair {index}: there are {} pairs", self.problem.body_pairs().len())));
        }
        Ok(describe_pair(&self.problem, index))
    }

    /// Optimises one path from `start` (free coefficients; default the paper's initial guess).
    /// The optimiser options are keywords ([`options_from`]). From the initial guess, with hard
    /// constraints, the dict also holds "certificate" and "limits", the returned path's
    /// certificates as `certify` and `certify_limits` give them (none where the solve's last
    /// round left the path uncertified).
    #[pyo3(signature = (start=None, **options))]
    fn solve<'py>(&self, py: Python<'py>, start: Option<Vec<f64>>, options: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyDict>> {
        let options = options_from(options)?;
        // From the initial guess: `solve_path`, as the global search (in the constrained mode the
        // penalty loop first); from a given start (a re-solve): that start as it is.
        // Both hold the clearance margin between the samples (constraint instants where the
        // certificate finds the path closer: `solve_path_certified`).
        // (The certificates are the hold loop's last round's: the caller need not certify again.)
        let (solution, certificates) = match start {
            None => py.detach(|| solve_path_certified_with_certificates(&self.problem, &options)),
            Some(start) => {
                self.check_free(&start)?;
                (py.detach(|| solve_path_certified_from(&self.problem, &start, &options)), None)
            }
        };
        let d = self.solution_dict(py, &solution)?;
        if let Some(c) = certificates {
            d.set_item("certificate", self.certificate_dict(py, &c.clearance)?)?;
            d.set_item("limits", self.limits_dict(py, &c.limits)?)?;
        }
        Ok(d)
    }

    /// The global search: solves every combination (one seed index per obstacle into
    /// `seed_candidates`, obstacle frames) on `threads` threads (0: all cores), calling
    /// `on_solved(index)` as each finishes. Returns (list of solution dicts, index of the best or None).
    /// The optimiser options are keywords ([`options_from`]).
    #[pyo3(signature = (seed_candidates, combinations, threads=0, on_solved=None, **options))]
    fn global_search<'py>(
        &self,
        py: Python<'py>,
        seed_candidates: Vec<Vec<[f64; 3]>>,
        combinations: Vec<Vec<usize>>,
        threads: usize,
        on_solved: Option<Py<PyAny>>,
        options: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<(Vec<Bound<'py, PyDict>>, Option<usize>)> {
        let options = options_from(options)?;
        let obstacles = self.problem.obstacles.len();
        // The robot's fixed bodies (after the obstacles) keep their one seed.
        let scene = self.problem.obstacles.iter().filter(|o| !o.robot_body).count();
        let (mut seed_candidates, mut combinations) = (seed_candidates, combinations);
        if seed_candidates.len() == scene && scene < obstacles {
            let fixed_seeds = self.problem.obstacles[scene..].iter().map(|o| vec![[o.body.seed().x, o.body.seed().y, o.body.seed().z]]);
            seed_candidates.extend(fixed_seeds);
            for combination in &mut combinations {
                if combination.len() == scene {
                    combination.resize(obstacles, 0);
                }
            }
        }
        if seed_candidates.len() != obstacles {
            return Err(PyValueError::new_err(format!("seed_candidates: expected one list per obstacle ({scene}), got {}", seed_candidates.len())));
        }
        for (c, combination) in combinations.iter().enumerate() {
            if combination.len() != obstacles || combination.iter().zip(&seed_candidates).any(|(&i, s)| i >= s.len()) {
                return Err(PyValueError::new_err(format!("combination {c}: {combination:?} does not pick one valid seed index per obstacle")));
            }
        }
        let candidates: Vec<Vec<Point3<f64>>> = seed_candidates.iter().map(|c| c.iter().map(|p| Point3::from(*p)).collect()).collect();
        let batch = combinations.len();
        let callback = |index: usize, solution: &PathSolution| {
            if let Some(f) = &on_solved {
                Python::attach(|py| report_solve(py, f, "combination", Some(index), None, batch, solution.cost.dynamic, solution.converged));
            }
        };
        let result = py
            .detach(|| global_search_with_progress(&self.problem, &candidates, &combinations, &options, threads, &callback))
            .map_err(|e| PyValueError::new_err(format!("seed candidates: {e}")))?;
        let paths = result.paths.iter().map(|p| self.solution_dict(py, &p.solution)).collect::<PyResult<Vec<_>>>()?;
        Ok((paths, result.best))
    }

    /// The automatic global search (`growpath::search::automatic`): returns a dict with
    /// "optima" (one dict per distinct optimum: the solution's keys plus "class", "origin",
    /// "origin_kind", "seeds", "merged", "phase"), "failures", "least_violating" (the failed full
    /// solve that violates least, with "origin", "origin_kind", "seeds", "phase", or None), the
    /// counts, "phase_seconds" and "stopped_by".
    /// The optimiser options are keywords ([`options_from`]).
    #[pyo3(signature = (max_candidates, time_budget, threads=0, on_solved=None, **options))]
    fn automatic_search<'py>(
        &self,
        py: Python<'py>,
        max_candidates: usize,
        time_budget: f64,
        threads: usize,
        on_solved: Option<Py<PyAny>>,
        options: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let options = options_from(options)?;
        if max_candidates < 1 || !(time_budget > 0.0) {
            return Err(PyValueError::new_err(format!("automatic search: max_candidates >= 1 and time_budget > 0 (got {max_candidates}, {time_budget})")));
        }
        let search = AutomaticSearchOptions { max_candidates, time_budget, screen_samples: None };
        let callback = |event: &SolveEvent| {
            if let Some(f) = &on_solved {
                Python::attach(|py| report_solve(py, f, event.phase, None, Some(event.what), event.batch, event.dynamic, event.converged));
            }
        };
        let result = py.detach(|| automatic_search(&self.problem, &options, &search, threads, &callback)).map_err(|e| PyValueError::new_err(format!("automatic search: {e}")))?;
        let names = OriginNames::of(&self.problem);
        let out = PyDict::new(py);
        let mut optima = Vec::new();
        for o in &result.optima {
            let d = self.solution_dict(py, &o.solution)?;
            d.set_item("class", o.class)?;
            d.set_item("origin", o.origin.describe(&names))?;
            d.set_item("origin_kind", o.origin.kind())?;
            d.set_item("seeds", o.seeds.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>())?;
            d.set_item("merged", o.merged)?;
            d.set_item("phase", o.found_in)?;
            optima.push(d);
        }
        out.set_item("optima", optima)?;
        let least = match &result.least_violating {
            None => None,
            Some(f) => {
                let d = self.solution_dict(py, &f.solution)?;
                d.set_item("origin", f.origin.describe(&names))?;
                d.set_item("origin_kind", f.origin.kind())?;
                d.set_item("seeds", f.seeds.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>())?;
                d.set_item("phase", f.phase)?;
                Some(d)
            }
        };
        out.set_item("least_violating", least)?;
        let failures: Vec<(String, String, f64, String)> = result.failures.iter().map(|f| (f.origin.describe(&names), f.phase.to_string(), f.dynamic, f.message.clone())).collect();
        out.set_item("failures", failures)?;
        out.set_item("candidates_screened", result.candidates_screened)?;
        out.set_item("full_solves", result.full_solves)?;
        out.set_item("restarts_screened", result.restarts_screened)?;
        out.set_item("screened_classes", result.screened_classes.clone())?;
        out.set_item("phase_seconds", result.phase_seconds.iter().map(|(name, seconds)| (name.to_string(), *seconds)).collect::<Vec<_>>())?;
        out.set_item("candidates_left_out", result.candidates_left_out)?;
        out.set_item("jobs_skipped", result.jobs_skipped)?;
        out.set_item("penetrated_obstacles", result.penetrated_obstacles.clone())?;
        out.set_item("screen_samples", result.screen_samples)?;
        out.set_item("centre_class", result.centre_class)?;
        out.set_item("centre_J_d", result.centre_dynamic)?;
        out.set_item("stopped_by", result.stopped_by.map(|b| match b { Budget::MaxCandidates => "max_candidates", Budget::TimeBudget => "time_budget" }))?;
        Ok(out)
    }
}

/// Calls a progress callback with one finished solve as a dict: "phase", "index" (a
/// combination's) or "what" (an automatic candidate in words), "batch" (solves in its batch),
/// "J_d", "converged". An exception in the callback is printed, never raised into the search.
#[allow(clippy::too_many_arguments)]
fn report_solve(py: Python<'_>, f: &Py<PyAny>, phase: &str, index: Option<usize>, what: Option<&str>, batch: usize, dynamic: f64, converged: bool) {
    let event = PyDict::new(py);
    let filled = (|| -> PyResult<()> {
        event.set_item("phase", phase)?;
        event.set_item("index", index)?;
        event.set_item("what", what)?;
        event.set_item("batch", batch)?;
        event.set_item("J_d", dynamic)?;
        event.set_item("converged", converged)
    })();
    if let Err(e) = filled.and_then(|_| f.call1(py, (event,)).map(|_| ())) {
        e.print(py);
    }
}

/// Estimated bytes a global search of these sizes allocates (growpath::search::admissible).
#[pyfunction]
fn memory_needed(dof: usize, knot_intervals: usize, samples: usize, body_pairs: usize, combinations: usize, parallel: usize, constrained: bool) -> f64 {
    growpath::search::admissible::memory_needed(&ProblemSizes { dof, knot_intervals, samples, body_pairs, combinations, parallel, constrained })
}

/// None when a global search of these sizes fits the memory available, else (the size that
/// dominates, "samples" or "knot_intervals"; a one-line message saying how much it needs).
#[pyfunction]
fn check_memory_fits(dof: usize, knot_intervals: usize, samples: usize, body_pairs: usize, combinations: usize, parallel: usize, constrained: bool) -> Option<(String, String)> {
    let sizes = ProblemSizes { dof, knot_intervals, samples, body_pairs, combinations, parallel, constrained };
    check_memory(&sizes, memory_available()).err().map(|e| {
        let field = match e.field {
            SizeField::Samples => "samples",
            SizeField::KnotIntervals => "knot_intervals",
        };
        (field.to_string(), e.to_string())
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPlanner>()?;
    m.add_function(wrap_pyfunction!(memory_needed, m)?)?;
    m.add_function(wrap_pyfunction!(check_memory_fits, m)?)?;
    Ok(())
}
