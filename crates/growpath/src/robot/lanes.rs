//! Samples side by side: the number type of the kinematics and dynamics is `f64` or [`F64x2`],
//! the values of two samples computed lane by lane with the same operations, so that each lane
//! holds the bits the `f64` code gives for its sample, at two lanes per SSE2 instruction.
//!
//! The cost (`crate::objective::cost`) runs the inverse dynamics and its adjoint of two samples at a time;
//! the model's data stay `f64` and are broadcast to every lane where they enter ([`splat`]).
//! Transcendental functions are taken lane by lane with `f64`'s own ([`sin_cos`]).

use nalgebra::{ArrayStorage, Matrix3, SMatrix, Vector3};
use simba::simd::SimdRealField;
/// `splat`, `extract` and `replace` of the lanes.
pub use simba::simd::SimdValue;

/// Two `f64` lanes (`[f64; 2]` with element-wise arithmetic that the compiler vectorises).
pub type F64x2 = simba::simd::AutoF64x2;

/// A number type of the kinematics and dynamics: `f64` or several `f64` lanes.
pub trait Real: SimdRealField<Element = f64> + Copy {}

impl<T: SimdRealField<Element = f64> + Copy> Real for T {}

/// `x` in every lane.
#[inline(always)]
pub fn splat<T: Real>(x: f64) -> T {
    T::splat(x)
}

/// [`splat`] of a vector.
#[inline(always)]
pub fn splat_vector<T: Real>(v: &Vector3<f64>) -> Vector3<T> {
    v.map(T::splat)
}

/// [`splat`] of a matrix.
#[inline(always)]
pub fn splat_matrix<T: Real>(m: &Matrix3<f64>) -> Matrix3<T> {
    m.map(T::splat)
}

/// The zero matrix, made from an array: nalgebra's `zeros()` and `identity()` fill the entries
/// through an iterator, which for lanes stores halves of registers that are then loaded whole
/// (a stalled store-to-load forwarding).
#[inline(always)]
pub fn zeros<T: Real, const R: usize, const C: usize>() -> SMatrix<T, R, C> {
    SMatrix::from_data(ArrayStorage([[T::zero(); R]; C]))
}

/// The identity matrix, as [`zeros`].
#[inline(always)]
pub fn identity<T: Real>() -> Matrix3<T> {
    let mut m = zeros();
    for k in 0..3 {
        m[(k, k)] = T::one();
    }
    m
}

/// `(sin x, cos x)` lane by lane, by `f64::sin_cos`.
#[inline(always)]
pub fn sin_cos<T: Real>(x: T) -> (T, T) {
    let (mut sin, mut cos) = (x, x);
    for lane in 0..T::LANES {
        let (s, c) = x.extract(lane).sin_cos();
        sin.replace(lane, s);
        cos.replace(lane, c);
    }
    (sin, cos)
}

/// The matrix whose lane `i` is `f(i)`.
#[inline(always)]
pub fn matrix_by_lane<T: Real>(f: impl Fn(usize) -> Matrix3<f64>) -> Matrix3<T> {
    let mut m: Matrix3<T> = zeros();
    for lane in 0..T::LANES {
        let of_lane = f(lane);
        for (entry, value) in m.iter_mut().zip(of_lane.iter()) {
            entry.replace(lane, *value);
        }
    }
    m
}

/// The number whose lane `i` is `values[i]` (`values` has `T::LANES` entries).
#[inline(always)]
pub fn from_lanes<T: Real>(values: &[f64]) -> T {
    let mut x = T::splat(values[0]);
    for (lane, v) in values.iter().enumerate().skip(1) {
        x.replace(lane, *v);
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The value of lane `lane` of every entry.
    fn lane_of<T: Real, const R: usize, const C: usize>(m: &SMatrix<T, R, C>, lane: usize) -> SMatrix<f64, R, C> {
        m.map(|x| x.extract(lane))
    }

    #[test]
    fn lanes_are_computed_as_f64_is() {
        let x: F64x2 = from_lanes(&[0.3, -2.5]);
        let (s, c) = sin_cos(x);
        assert_eq!((s.extract(0), c.extract(0)), 0.3f64.sin_cos());
        assert_eq!((s.extract(1), c.extract(1)), (-2.5f64).sin_cos());
        let m = Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.5, 9.0);
        let v = Vector3::new(0.1, 0.2, 0.7);
        let product = splat_matrix::<F64x2>(&m) * splat_vector::<F64x2>(&v) * x;
        assert_eq!(lane_of(&product, 0), m * v * 0.3);
        assert_eq!(lane_of(&product, 1), m * v * -2.5);
        let by_lane: Matrix3<F64x2> = matrix_by_lane(|lane| m * (lane as f64 + 1.0));
        assert_eq!(lane_of(&by_lane, 1), m * 2.0);
    }
}
