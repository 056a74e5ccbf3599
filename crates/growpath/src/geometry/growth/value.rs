//! The values the growth algorithms return: `sigma*` and `D^P` with their derivatives with
//! respect to the poses of both bodies (world twists).

use nalgebra::Vector3;

/// Derivative of a scalar with respect to the pose of a body, as the pairing with a world-frame
/// twist: moving the body with angular velocity `w` and origin velocity `v` (a world point `x`
/// of the body then moves at `v + w × x`) changes the scalar at rate `angular·w + linear·v`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PoseGradient {
    pub angular: Vector3<f64>,
    pub linear: Vector3<f64>,
}

impl std::ops::Mul<f64> for PoseGradient {
    type Output = PoseGradient;
    fn mul(self, s: f64) -> PoseGradient {
        PoseGradient { angular: self.angular * s, linear: self.linear * s }
    }
}

/// The growth function with its derivatives with respect to the poses of both bodies.
#[derive(Clone, Copy, Debug)]
pub struct Growth {
    pub sigma: f64,
    pub grad_a: PoseGradient,
    pub grad_b: PoseGradient,
}

/// The penetration growth distance with its derivatives with respect to the poses of both bodies.
#[derive(Clone, Copy, Debug)]
pub struct Penetration {
    pub value: f64,
    pub grad_a: PoseGradient,
    pub grad_b: PoseGradient,
}
