//! The terms of the constrained mode's hard constraints: their layout (families, one block per
//! sample), the constraint instants between the samples (clearance and limits), the multipliers
//! and penalty of the augmented Lagrangian (`AugmentedTerms`), and its PHR term.

use crate::problem::PlanningProblem;

/// Constraint families, in their order within one sample's block.
pub const CONSTRAINT_FAMILIES: [&str; 4] = ["joint_limits", "velocity_limits", "torque_limits", "clearance"];

/// Number of constraints per sample: `q <= upper`, `q >= lower`, `qd <= omega^c`,
/// `-qd <= omega^c`, `tau <= tau^c`, `-tau <= tau^c` (n each), then one clearance constraint
/// per body pair. Constraint `i` of sample `m` has index `m * per_sample + i`.
pub fn constraints_per_sample(problem: &PlanningProblem) -> usize {
    6 * problem.dof() + problem.body_pairs().len()
}

/// The family (index into `CONSTRAINT_FAMILIES`) of constraint `i` of a sample block.
pub fn constraint_family(problem: &PlanningProblem, i: usize) -> usize {
    let n = problem.dof();
    if i < 6 * n { i / (2 * n) } else { 3 }
}

/// Multipliers `lambda` and penalty `rho`: one multiplier per constraint, the samples' blocks
/// (`constraints_per_sample * (l + 1)`) first, then one per pair of each constraint instant.
#[derive(Clone, Debug)]
pub struct AugmentedTerms {
    pub multipliers: Vec<f64>,
    pub rho: f64,
    /// Instants between the samples with clearance constraints of their own (see [`ConstraintInstant`]).
    pub instants: Vec<ConstraintInstant>,
    /// Windows between the samples with limit constraints of their own
    /// (`objective::limit_instants`); their multipliers come after the clearance instants'.
    pub limit_instants: Vec<LimitInstant>,
    /// BFGS's inverse-Hessian approximation at the end of the last run (warm start of the next).
    pub inverse_hessian: Option<nalgebra::DMatrix<f64>>,
    /// Multipliers of the constraints of free boundary postures (`objective::pose_goal`; `new`
    /// leaves them empty, which counts as zeros; the augmented Lagrangian sizes them).
    pub pose_multipliers: Vec<f64>,
}

impl AugmentedTerms {
    /// Zero multipliers for the samples' constraints, no instants.
    pub fn new(problem: &PlanningProblem, rho: f64) -> Self {
        AugmentedTerms { multipliers: vec![0.0; constraints_per_sample(problem) * (problem.samples() + 1)], rho, instants: Vec::new(), limit_instants: Vec::new(), inverse_hessian: None, pose_multipliers: Vec::new() }
    }

    /// Number of constraints (and multipliers): the samples' and the instants'.
    pub fn constraint_count(&self) -> usize {
        self.multipliers.len()
    }

    /// Adds an instant (its multiplier zero, after the other clearance instants' and before the
    /// limit instants') unless the same window of the same pair is there.
    pub fn add_instant(&mut self, instant: ConstraintInstant) -> bool {
        if self.instants.contains(&instant) {
            return false;
        }
        let at = self.multipliers.len() - self.limit_instants.len();
        self.multipliers.insert(at, 0.0);
        self.instants.push(instant);
        true
    }

    /// The body pair (index into `body_pairs`) of clearance constraint `index`, if it is one.
    pub fn clearance_pair(&self, problem: &PlanningProblem, index: usize) -> Option<usize> {
        let per_sample = constraints_per_sample(problem);
        let samples_block = per_sample * (problem.samples() + 1);
        if index < samples_block {
            let i = index % per_sample;
            return (constraint_family(problem, i) == 3).then(|| i - 6 * problem.dof());
        }
        self.instants.get(index - samples_block).map(|w| w.pair)
    }
}

/// A clearance constraint between the samples: the pair's clearance at the instant of least
/// clearance within the window `[start, end]` (one sampling interval, where the certificate found
/// the pair closer than the margin) is at least the margin. The instant is located anew at every
/// evaluation (a grid of [`WINDOW_POINTS`], then golden section), so the constraint is
/// `min_t c(t) >= c_min` over the window (a semi-infinite constraint): a fixed instant would let
/// the least clearance move beside it, and near contact the clearance of polytopes has sharp
/// minima (an edge passing an edge). Its gradient is that of `c` at the located instant
/// (the envelope theorem).
#[derive(Clone, Debug, PartialEq)]
pub struct ConstraintInstant {
    pub start: f64,
    pub end: f64,
    /// Index into `PlanningProblem::body_pairs`.
    pub pair: usize,
}

impl AugmentedTerms {
    /// Adds a limit instant (its multiplier zero, last) unless the same one is there.
    pub fn add_limit_instant(&mut self, instant: LimitInstant) -> bool {
        if self.limit_instants.contains(&instant) {
            return false;
        }
        self.multipliers.push(0.0);
        self.limit_instants.push(instant);
        true
    }

    /// Index of the first limit instant's multiplier (and value).
    pub fn limit_offset(&self) -> usize {
        self.multipliers.len() - self.limit_instants.len()
    }

    /// The family (index into `CONSTRAINT_FAMILIES`) of an instant's constraint `index`
    /// (`index` past the samples' blocks): clearance, or its limit instant's.
    pub fn instant_family(&self, index: usize) -> usize {
        let offset = self.limit_offset();
        if index < offset { 3 } else { self.limit_instants[index - offset].quantity.family() }
    }
}

/// Which limit a limit instant holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LimitQuantity {
    /// `lower_i <= q_i <= upper_i` (rad or m).
    Position,
    /// `|qd_i| <= omega^c_i` (rad/s or m/s).
    Velocity,
    /// `|tau_i| <= tau^c_i` (N m or N).
    Torque,
}

impl LimitQuantity {
    pub const ALL: [LimitQuantity; 3] = [LimitQuantity::Position, LimitQuantity::Velocity, LimitQuantity::Torque];

    /// The index of its family in [`CONSTRAINT_FAMILIES`].
    pub fn family(self) -> usize {
        match self {
            LimitQuantity::Position => 0,
            LimitQuantity::Velocity => 1,
            LimitQuantity::Torque => 2,
        }
    }

    /// Whether the problem's hard constraints impose this limit.
    pub fn enabled(self, hard: &crate::problem::HardConstraints) -> bool {
        match self {
            LimitQuantity::Position => hard.joint_limits,
            LimitQuantity::Velocity => hard.velocity_limits,
            LimitQuantity::Torque => hard.torque_limits,
        }
    }
}

/// A limit constraint between the samples (`objective::limit_instants`): joint `joint`'s
/// `quantity` within its `upper` (else lower) limit at the instant of the window `[start, end]`
/// where it comes nearest (or goes past).
#[derive(Clone, Debug, PartialEq)]
pub struct LimitInstant {
    pub start: f64,
    pub end: f64,
    pub joint: usize,
    pub quantity: LimitQuantity,
    pub upper: bool,
}

/// PHR term `psi(g) = (max(0, lambda + rho g)^2 - lambda^2) / (2 rho)` and `dpsi/dg`.
#[inline]
pub(crate) fn phr(g: f64, lambda: f64, rho: f64) -> (f64, f64) {
    let t = lambda + rho * g;
    if t > 0.0 { ((t * t - lambda * lambda) / (2.0 * rho), t) } else { (-lambda * lambda / (2.0 * rho), 0.0) }
}

