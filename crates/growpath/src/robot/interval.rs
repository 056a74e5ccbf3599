//! Interval arithmetic and second-order jets over intervals: the number types of
//! [`crate::robot::torque_bounds`], which encloses the inverse dynamics of every state in a box.
//!
//! An [`Interval`] `[lo, hi]` stands for every real number in it; each operation returns an
//! interval that holds the results of the operation on every pair of members (up to the rounding
//! of `f64`, about `1e-16` relative per operation, which the users of these types cover by an
//! allowance, as `search::limits` does for its spline bounds: the crates that round outward,
//! such as `inari`, need a nightly compiler and a Haswell target). A [`Jet`] holds enclosures of
//! a function of time and of its first two derivatives over a time interval, and propagates them
//! by the chain rule: `(xy)'' = x''y + 2x'y' + xy''`, `(sin x)'' = cos x x'' - sin x x'^2`.

use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// The closed interval `[lo, hi]`, `lo <= hi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    pub const ZERO: Interval = Interval { lo: 0.0, hi: 0.0 };

    pub fn new(lo: f64, hi: f64) -> Self {
        debug_assert!(lo <= hi, "interval [{lo}, {hi}]");
        Interval { lo, hi }
    }

    /// The one-point interval `[x, x]`.
    pub fn point(x: f64) -> Self {
        Interval { lo: x, hi: x }
    }

    /// The least interval holding every value (the empty hull is `[inf, -inf]`).
    pub fn hull(values: impl IntoIterator<Item = f64>) -> Self {
        values.into_iter().fold(Interval { lo: f64::INFINITY, hi: f64::NEG_INFINITY }, |i, x| Interval { lo: i.lo.min(x), hi: i.hi.max(x) })
    }

    /// The largest absolute value of a member.
    pub fn magnitude(self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    pub fn contains(self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    /// `{x^2}`: at least 0 where the interval holds 0 (tighter than `self * self`).
    pub fn square(self) -> Self {
        let (a, b) = (self.lo * self.lo, self.hi * self.hi);
        if self.lo <= 0.0 && self.hi >= 0.0 { Interval { lo: 0.0, hi: a.max(b) } } else { Interval { lo: a.min(b), hi: a.max(b) } }
    }

    /// `(sin, cos)` of every member: the end values, widened to `±1` where an extremum of the
    /// function lies inside.
    pub fn sin_cos(self) -> (Interval, Interval) {
        if self.hi - self.lo >= TAU {
            let unit = Interval { lo: -1.0, hi: 1.0 };
            return (unit, unit);
        }
        let (sa, ca) = self.lo.sin_cos();
        let (sb, cb) = self.hi.sin_cos();
        // Whether `phase + k 2 pi` lies in the interval for some integer `k`.
        let reaches = |phase: f64| {
            let k = ((self.lo - phase) / TAU).ceil();
            phase + k * TAU <= self.hi
        };
        let bounded = |a: f64, b: f64, max_at: f64, min_at: f64| Interval {
            lo: if reaches(min_at) { -1.0 } else { a.min(b) },
            hi: if reaches(max_at) { 1.0 } else { a.max(b) },
        };
        (bounded(sa, sb, FRAC_PI_2, -FRAC_PI_2), bounded(ca, cb, 0.0, PI))
    }

    /// Widened by `amount` (>= 0) on each side.
    pub fn widened(self, amount: f64) -> Self {
        Interval { lo: self.lo - amount, hi: self.hi + amount }
    }
}

impl Add for Interval {
    type Output = Interval;
    fn add(self, o: Interval) -> Interval {
        Interval { lo: self.lo + o.lo, hi: self.hi + o.hi }
    }
}

impl Sub for Interval {
    type Output = Interval;
    fn sub(self, o: Interval) -> Interval {
        Interval { lo: self.lo - o.hi, hi: self.hi - o.lo }
    }
}

impl Neg for Interval {
    type Output = Interval;
    fn neg(self) -> Interval {
        Interval { lo: -self.hi, hi: -self.lo }
    }
}

impl Mul for Interval {
    type Output = Interval;
    fn mul(self, o: Interval) -> Interval {
        let products = [self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi];
        Interval { lo: products.iter().cloned().fold(f64::INFINITY, f64::min), hi: products.iter().cloned().fold(f64::NEG_INFINITY, f64::max) }
    }
}

impl Mul<f64> for Interval {
    type Output = Interval;
    fn mul(self, c: f64) -> Interval {
        if c >= 0.0 { Interval { lo: self.lo * c, hi: self.hi * c } } else { Interval { lo: self.hi * c, hi: self.lo * c } }
    }
}

/// Enclosures of `x(t)`, `x'(t)` and `x''(t)` over a time interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet {
    pub value: Interval,
    pub first: Interval,
    pub second: Interval,
}

impl Jet {
    pub const ZERO: Jet = Jet { value: Interval::ZERO, first: Interval::ZERO, second: Interval::ZERO };

    pub fn new(value: Interval, first: Interval, second: Interval) -> Self {
        Jet { value, first, second }
    }

    /// A constant.
    pub fn constant(x: f64) -> Self {
        Jet { value: Interval::point(x), ..Jet::ZERO }
    }

    /// `(sin x, cos x)` by the chain rule.
    pub fn sin_cos(self) -> (Jet, Jet) {
        let (s, c) = self.value.sin_cos();
        let rate = self.first.square();
        let sin = Jet { value: s, first: c * self.first, second: c * self.second - s * rate };
        let cos = Jet { value: c, first: -(s * self.first), second: -(s * self.second) - c * rate };
        (sin, cos)
    }
}

impl Add for Jet {
    type Output = Jet;
    fn add(self, o: Jet) -> Jet {
        Jet { value: self.value + o.value, first: self.first + o.first, second: self.second + o.second }
    }
}

impl AddAssign for Jet {
    fn add_assign(&mut self, o: Jet) {
        *self = *self + o;
    }
}

impl Sub for Jet {
    type Output = Jet;
    fn sub(self, o: Jet) -> Jet {
        Jet { value: self.value - o.value, first: self.first - o.first, second: self.second - o.second }
    }
}

impl Neg for Jet {
    type Output = Jet;
    fn neg(self) -> Jet {
        Jet { value: -self.value, first: -self.first, second: -self.second }
    }
}

impl Mul for Jet {
    type Output = Jet;
    fn mul(self, o: Jet) -> Jet {
        Jet {
            value: self.value * o.value,
            first: self.first * o.value + self.value * o.first,
            second: self.second * o.value + (self.first * o.first) * 2.0 + self.value * o.second,
        }
    }
}

impl Mul<f64> for Jet {
    type Output = Jet;
    fn mul(self, c: f64) -> Jet {
        Jet { value: self.value * c, first: self.first * c, second: self.second * c }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic pseudo-random numbers in `[-1, 1)`.
    fn sequence(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            2.0 * ((state >> 11) as f64 / (1u64 << 53) as f64) - 1.0
        }
    }

    #[test]
    fn sin_cos_enclose_every_member() {
        // Random intervals of widths up to 8 rad: sin and cos at 400 points of each inside, and
        // the enclosure no wider than the points' hull by more than rounding where no extremum
        // is inside.
        let mut random = sequence(1);
        for _ in 0..2000 {
            let centre = 10.0 * random();
            let width = 4.0 * (random() + 1.0) * if random() > 0.0 { 1.0 } else { 0.01 };
            let i = Interval::new(centre - 0.5 * width, centre + 0.5 * width);
            let (s, c) = i.sin_cos();
            let points: Vec<f64> = (0..=400).map(|r| i.lo + (i.hi - i.lo) * r as f64 / 400.0).collect();
            let (ps, pc) = (Interval::hull(points.iter().map(|x| x.sin())), Interval::hull(points.iter().map(|x| x.cos())));
            for (enclosure, sampled) in [(s, ps), (c, pc)] {
                assert!(enclosure.lo <= sampled.lo + 1e-15 && enclosure.hi >= sampled.hi - 1e-15, "{i:?}: {enclosure:?} vs {sampled:?}");
                // The sampled hull misses at most the curvature between points.
                let step = (i.hi - i.lo) / 400.0;
                assert!(enclosure.lo >= sampled.lo - step * step && enclosure.hi <= sampled.hi + step * step, "{i:?}: {enclosure:?} vs {sampled:?}");
            }
        }
    }

    #[test]
    fn products_enclose_and_are_tight() {
        let mut random = sequence(2);
        for _ in 0..2000 {
            let pick = |r: &mut dyn FnMut() -> f64| {
                let (a, b) = (3.0 * r(), 3.0 * r());
                Interval::new(a.min(b), a.max(b))
            };
            let (x, y) = (pick(&mut random), pick(&mut random));
            let (p, sq) = (x * y, x.square());
            let grid = |i: Interval| (0..=20).map(move |r| i.lo + (i.hi - i.lo) * r as f64 / 20.0);
            let hull = Interval::hull(grid(x).flat_map(|a| grid(y).map(move |b| a * b)));
            let square = Interval::hull(grid(x).map(|a| a * a));
            // The ends of a product are products of ends: the grid holds them (to its rounding).
            assert!(p.lo <= hull.lo + 1e-12 && p.hi >= hull.hi - 1e-12 && (p.lo - hull.lo).abs() < 1e-12 && (p.hi - hull.hi).abs() < 1e-12, "{x:?} {y:?}: {p:?} vs {hull:?}");
            assert!(sq.lo <= square.lo + 1e-12 && sq.hi >= square.hi - 1e-12 && sq.lo >= 0.0, "{x:?}: {sq:?} vs {square:?}");
        }
    }

    #[test]
    fn jets_follow_the_chain_rule() {
        // x(t) = 0.3 + 2t - t^2, y(t) = sin(x(t)) * x(t) at one-point intervals: the jet's second
        // derivative equals a central difference.
        let x_at = |t: f64| 0.3 + 2.0 * t - t * t;
        let y_at = |t: f64| x_at(t).sin() * x_at(t);
        for &t in &[0.0, 0.4, 1.3] {
            let x = Jet::new(Interval::point(x_at(t)), Interval::point(2.0 - 2.0 * t), Interval::point(-2.0));
            let (s, _) = x.sin_cos();
            let y = s * x;
            let h = 1e-4;
            let (d1, d2) = ((y_at(t + h) - y_at(t - h)) / (2.0 * h), (y_at(t + h) - 2.0 * y_at(t) + y_at(t - h)) / (h * h));
            assert!((y.value.lo - y_at(t)).abs() < 1e-15 && (y.first.lo - d1).abs() < 1e-7 && (y.second.lo - d2).abs() < 1e-6, "t {t}: {y:?} vs {d1} {d2}");
        }
    }
}
