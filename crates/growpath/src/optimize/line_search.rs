//! Line searches along a descent direction: the paper's golden-section search (section 4), Brent's
//! method (golden section with parabolic interpolation, Brent 1973, ch. 5) that finds the same line
//! minimum in fewer evaluations, and a strong-Wolfe search (Nocedal & Wright, Algorithms 3.5 and
//! 3.6) that stops at any acceptable step.
//!
//! All work on `phi(alpha) = J(x + alpha p)`; the strong-Wolfe search also uses the slope
//! `phi'(alpha) = grad J(x + alpha p) · p`.

/// Where a line search stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineSearchOutcome {
    /// Accepted step `alpha`.
    pub step: f64,
    /// `phi(alpha)`.
    pub value: f64,
    /// Number of evaluations of `phi`.
    pub evaluations: usize,
    /// Whether the accepted step is the last one evaluated (so its gradient is at hand).
    pub accepted_last: bool,
    /// Whether the step decreased `phi` (and, for strong Wolfe, met both conditions).
    pub success: bool,
}

const GOLDEN: f64 = 1.618_033_988_749_895;

/// `phi` with a count of its evaluations.
struct Counted<F> {
    phi: F,
    evaluations: usize,
}

impl<F: FnMut(f64) -> f64> Counted<F> {
    fn at(&mut self, alpha: f64) -> f64 {
        self.evaluations += 1;
        (self.phi)(alpha)
    }
}

/// Minimises `phi` on `alpha > 0` by bracketing from `initial_step` and golden-section search,
/// until the bracket is narrower than `tolerance` times its right end.
pub fn golden_section(phi: impl FnMut(f64) -> f64, phi0: f64, initial_step: f64, tolerance: f64, max_evaluations: usize) -> LineSearchOutcome {
    let mut phi = Counted { phi, evaluations: 0 };
    match bracket_minimum(&mut phi, phi0, initial_step, max_evaluations) {
        Some(bracket) => refine(&mut phi, bracket, tolerance, max_evaluations),
        None => LineSearchOutcome { step: 0.0, value: phi0, evaluations: phi.evaluations, accepted_last: false, success: false },
    }
}

/// Minimises `phi` on `alpha > 0` by the same bracketing as [`golden_section`], then Brent's method,
/// until the minimum is located to `tolerance` times the best step (a bracket at most that wide).
pub fn brent(phi: impl FnMut(f64) -> f64, phi0: f64, initial_step: f64, tolerance: f64, max_evaluations: usize) -> LineSearchOutcome {
    let mut phi = Counted { phi, evaluations: 0 };
    match bracket_minimum(&mut phi, phi0, initial_step, max_evaluations) {
        Some(bracket) => refine_brent(&mut phi, bracket, tolerance, max_evaluations),
        None => LineSearchOutcome { step: 0.0, value: phi0, evaluations: phi.evaluations, accepted_last: false, success: false },
    }
}

/// Points `a < b < c` with `phi(b)` below `phi(0)` and, unless the budget ran out, below `phi(c)`.
fn bracket_minimum<F: FnMut(f64) -> f64>(phi: &mut Counted<F>, phi0: f64, initial_step: f64, max_evaluations: usize) -> Option<[(f64, f64); 3]> {
    let (mut b, mut fb) = (initial_step, phi.at(initial_step));
    if !(fb < phi0) {
        // Shrink towards zero until a trial point improves on phi(0).
        loop {
            let x = b / GOLDEN;
            let fx = phi.at(x);
            if fx < phi0 {
                return Some([(0.0, phi0), (x, fx), (b, fb)]);
            }
            if phi.evaluations >= max_evaluations || x < f64::EPSILON * initial_step {
                return None;
            }
            (b, fb) = (x, fx);
        }
    }
    // Expand by the golden ratio until phi rises again.
    let (mut a, mut fa) = (0.0, phi0);
    loop {
        let c = b + GOLDEN * (b - a);
        let fc = phi.at(c);
        if !(fc < fb) || phi.evaluations >= max_evaluations {
            return Some([(a, fa), (b, fb), (c, fc)]);
        }
        (a, fa, b, fb) = (b, fb, c, fc);
    }
}

/// Golden-section reduction of the bracket `a < b < c`.
fn refine<F: FnMut(f64) -> f64>(phi: &mut Counted<F>, [(mut a, _), (mut b, mut fb), (mut c, _)]: [(f64, f64); 3], tolerance: f64, max_evaluations: usize) -> LineSearchOutcome {
    let mut last = b;
    while (c - a) > tolerance * c.abs() && phi.evaluations < max_evaluations {
        // Probe the larger of the two sub-intervals at the golden section.
        let x = if c - b > b - a { b + (c - b) / (GOLDEN * GOLDEN) } else { b - (b - a) / (GOLDEN * GOLDEN) };
        let fx = phi.at(x);
        last = x;
        if fx < fb {
            if x > b {
                a = b
            } else {
                c = b
            }
            (b, fb) = (x, fx);
        } else if x > b {
            c = x
        } else {
            a = x
        }
    }
    LineSearchOutcome { step: b, value: fb, evaluations: phi.evaluations, accepted_last: last == b, success: true }
}

/// Brent's reduction of the bracket `a < b < c`: a parabola through the three best points when
/// its vertex lies well inside the bracket and the steps keep shrinking, else a golden-section step
/// into the larger part. The bracket's points seed the first parabola.
fn refine_brent<F: FnMut(f64) -> f64>(phi: &mut Counted<F>, [(a, fa), (b, fb), (c, fc)]: [(f64, f64); 3], tolerance: f64, max_evaluations: usize) -> LineSearchOutcome {
    let (mut low, mut high) = (a, c);
    // best: lowest value so far; second, third: the next lowest (the parabola's other points).
    let mut best = (b, fb);
    let (mut second, mut third) = if fa <= fc { ((a, fa), (c, fc)) } else { ((c, fc), (a, fa)) };
    let (mut step, mut step_before) = (high - low, high - low);
    let mut last = b;
    while phi.evaluations < max_evaluations {
        let min_step = 0.25 * tolerance * best.0.abs();
        let middle = 0.5 * (low + high);
        if (best.0 - low).max(high - best.0) <= 2.0 * min_step {
            break;
        }
        let parabolic = parabola_vertex_offset(best, second, third).filter(|offset| offset.abs() < 0.5 * step_before.abs() && best.0 + offset > low && best.0 + offset < high);
        (step_before, step) = match parabolic {
            // Near an end of the bracket, probe the minimum step towards its middle instead.
            Some(offset) if (best.0 + offset - low).min(high - best.0 - offset) < 2.0 * min_step => (step, min_step.copysign(middle - best.0)),
            Some(offset) => (step, offset),
            None => {
                let towards_larger_part = if best.0 < middle { high - best.0 } else { low - best.0 };
                (towards_larger_part, towards_larger_part / (GOLDEN * GOLDEN))
            }
        };
        let x = best.0 + if step.abs() >= min_step { step } else { min_step.copysign(step) };
        let fx = phi.at(x);
        last = x;
        if fx < best.1 {
            if x > best.0 {
                low = best.0
            } else {
                high = best.0
            }
            (third, second, best) = (second, best, (x, fx));
        } else {
            if x > best.0 {
                high = x
            } else {
                low = x
            }
            if fx <= second.1 || second.0 == best.0 {
                (third, second) = (second, (x, fx));
            } else if fx <= third.1 || third.0 == best.0 || third.0 == second.0 {
                third = (x, fx);
            }
        }
    }
    LineSearchOutcome { step: best.0, value: best.1, evaluations: phi.evaluations, accepted_last: last == best.0, success: true }
}

/// Offset from `x` to the minimum of the parabola through three points (Newton's form), if the
/// parabola is convex.
fn parabola_vertex_offset((x, fx): (f64, f64), (w, fw): (f64, f64), (v, fv): (f64, f64)) -> Option<f64> {
    let slope_xw = (fw - fx) / (w - x);
    let curvature = (slope_xw - (fv - fx) / (v - x)) / (w - v);
    (curvature > 0.0 && curvature.is_finite()).then(|| 0.5 * (w - x) - 0.5 * slope_xw / curvature)
}

/// Strong-Wolfe line search: `phi(alpha) -> (value, slope)`, with sufficient decrease `c1` and
/// curvature `c2` (Nocedal & Wright, Algorithm 3.5 with the zoom of Algorithm 3.6 and cubic
/// interpolation).
pub fn strong_wolfe(mut phi: impl FnMut(f64) -> (f64, f64), phi0: f64, slope0: f64, initial_step: f64, c1: f64, c2: f64, max_evaluations: usize) -> LineSearchOutcome {
    debug_assert!(slope0 < 0.0, "a descent direction");
    let mut evaluations = 0;
    let (mut previous, mut f_previous, mut slope_previous) = (0.0, phi0, slope0);
    let mut alpha = initial_step;
    let mut best = (0.0, phi0);
    loop {
        let (f, slope) = phi(alpha);
        evaluations += 1;
        if f < best.1 {
            best = (alpha, f);
        }
        if f > phi0 + c1 * alpha * slope0 || (evaluations > 1 && f >= f_previous) {
            return zoom(&mut phi, (previous, f_previous, slope_previous), (alpha, f, slope), phi0, slope0, c1, c2, evaluations, max_evaluations, best);
        }
        if slope.abs() <= -c2 * slope0 {
            return LineSearchOutcome { step: alpha, value: f, evaluations, accepted_last: true, success: true };
        }
        if slope >= 0.0 {
            return zoom(&mut phi, (alpha, f, slope), (previous, f_previous, slope_previous), phi0, slope0, c1, c2, evaluations, max_evaluations, best);
        }
        if evaluations >= max_evaluations || !f.is_finite() {
            return fallback(best, phi0, evaluations, alpha);
        }
        (previous, f_previous, slope_previous) = (alpha, f, slope);
        alpha *= 2.0;
    }
}

fn fallback(best: (f64, f64), phi0: f64, evaluations: usize, last: f64) -> LineSearchOutcome {
    LineSearchOutcome { step: best.0, value: best.1, evaluations, accepted_last: best.0 == last, success: best.1 < phi0 && best.0 > 0.0 }
}

/// Minimiser of the cubic through two points with values and slopes, if it lies inside them.
fn cubic_minimiser((a, fa, ga): (f64, f64, f64), (b, fb, gb): (f64, f64, f64)) -> Option<f64> {
    let d1 = ga + gb - 3.0 * (fa - fb) / (a - b);
    let discriminant = d1 * d1 - ga * gb;
    if discriminant < 0.0 {
        return None;
    }
    let d2 = (b - a).signum() * discriminant.sqrt();
    let x = b - (b - a) * (gb + d2 - d1) / (gb - ga + 2.0 * d2);
    x.is_finite().then_some(x)
}

#[allow(clippy::too_many_arguments)]
fn zoom(
    phi: &mut impl FnMut(f64) -> (f64, f64),
    mut low: (f64, f64, f64),
    mut high: (f64, f64, f64),
    phi0: f64,
    slope0: f64,
    c1: f64,
    c2: f64,
    mut evaluations: usize,
    max_evaluations: usize,
    mut best: (f64, f64),
) -> LineSearchOutcome {
    let mut last = f64::NAN;
    while evaluations < max_evaluations {
        let (lo, hi) = (low.0.min(high.0), low.0.max(high.0));
        let width = hi - lo;
        if width <= f64::EPSILON * hi.max(1e-300) {
            break;
        }
        // Cubic interpolation, kept away from the ends of the interval.
        let alpha = match cubic_minimiser(low, high) {
            Some(x) if x > lo + 0.1 * width && x < hi - 0.1 * width => x,
            _ => 0.5 * (lo + hi),
        };
        let (f, slope) = phi(alpha);
        evaluations += 1;
        last = alpha;
        if f < best.1 {
            best = (alpha, f);
        }
        if f > phi0 + c1 * alpha * slope0 || f >= low.1 {
            high = (alpha, f, slope);
        } else {
            if slope.abs() <= -c2 * slope0 {
                return LineSearchOutcome { step: alpha, value: f, evaluations, accepted_last: true, success: true };
            }
            if slope * (high.0 - low.0) >= 0.0 {
                high = low;
            }
            low = (alpha, f, slope);
        }
    }
    fallback(best, phi0, evaluations, last)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quartic(alpha: f64) -> (f64, f64) {
        let x = alpha - 1.7;
        (x.powi(4) + 0.5 * x * x, 4.0 * x.powi(3) + x)
    }

    #[test]
    fn golden_section_finds_the_minimum_of_a_unimodal_function() {
        for initial in [0.01, 1.0, 50.0] {
            let out = golden_section(|a| quartic(a).0, quartic(0.0).0, initial, 1e-10, 500);
            assert!(out.success);
            assert!((out.step - 1.7).abs() < 1e-4, "initial {initial}: step {}", out.step);
        }
    }

    #[test]
    fn brent_finds_the_golden_section_minimum_in_fewer_evaluations() {
        for initial in [0.01, 1.0, 50.0] {
            let golden = golden_section(|a| quartic(a).0, quartic(0.0).0, initial, 1e-8, 500);
            let brent = brent(|a| quartic(a).0, quartic(0.0).0, initial, 1e-8, 500);
            assert!(brent.success);
            assert!((brent.step - 1.7).abs() < 1e-7, "initial {initial}: step {}", brent.step);
            assert!(brent.evaluations < golden.evaluations, "initial {initial}: {} vs {}", brent.evaluations, golden.evaluations);
        }
    }

    #[test]
    fn brent_locates_a_kink_to_its_tolerance() {
        // |alpha - 0.3| + 0.1 alpha^2: a kink at the minimum, where parabolas do not help.
        let phi = |a: f64| (a - 0.3).abs() + 0.1 * a * a;
        let out = brent(phi, phi(0.0), 1.0, 1e-6, 200);
        assert!(out.success && (out.step - 0.3).abs() <= 1e-6 * 0.3, "step {}", out.step);
        assert_eq!(out.value, phi(out.step));
    }

    #[test]
    fn strong_wolfe_meets_both_conditions() {
        let (f0, g0) = quartic(0.0);
        for initial in [0.01, 1.0, 50.0] {
            let out = strong_wolfe(quartic, f0, g0, initial, 1e-4, 0.9, 50);
            assert!(out.success, "initial {initial}");
            let (f, g) = quartic(out.step);
            assert!(f <= f0 + 1e-4 * out.step * g0);
            assert!(g.abs() <= 0.9 * g0.abs());
            assert_eq!(out.value, f);
        }
    }
}
