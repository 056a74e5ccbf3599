//! Inverse dynamics and its derivatives checked against independent properties: finite differences
//! of `rnea`, symmetry and definiteness of `M`, the gradient of the potential energy, the power
//! balance of the kinetic energy, and forward kinematics against a direct product of matrices;
//! the interval enclosures of the torques (`robot::torque_bounds`) against `rnea` itself.

use growpath::robot::dynamics::{rnea, rnea_adjoint, rnea_derivatives, rnea_vjp, DynamicsData};
use growpath::robot::kinematics::{forward_kinematics, KinematicsData};
use growpath::robot::lanes::{from_lanes, SimdValue, F64x2};
use growpath::robot::interval::Interval;
use growpath::robot::torque_bounds::{torque_enclosures, DerivativeBox};
use growpath::robot::model::{park3r, DependentBody, Inertia, Joint, JointType, Link, RobotModel};
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Matrix4, Translation3, Unit, UnitQuaternion, Vector3};

/// A small deterministic generator (SplitMix64).
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn vector(&mut self, lo: f64, hi: f64) -> Vector3<f64> {
        Vector3::new(self.uniform(lo, hi), self.uniform(lo, hi), self.uniform(lo, hi))
    }
    fn unit_vector(&mut self) -> Unit<Vector3<f64>> {
        loop {
            let v = self.vector(-1.0, 1.0);
            if v.norm() > 0.1 && v.norm() < 1.0 {
                return Unit::new_normalize(v);
            }
        }
    }
    fn rotation(&mut self) -> UnitQuaternion<f64> {
        let axis = self.unit_vector();
        UnitQuaternion::from_axis_angle(&axis, self.uniform(-3.0, 3.0))
    }
    fn state(&mut self, n: usize, range: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(-range, range)).collect()
    }
}

/// A random physically valid rotational inertia (principal moments obey the triangle inequality).
fn random_rotational_inertia(rng: &mut Rng) -> Matrix3<f64> {
    let (a, b, c) = (rng.uniform(0.01, 0.5), rng.uniform(0.01, 0.5), rng.uniform(0.01, 0.5));
    let principal = Matrix3::from_diagonal(&Vector3::new(b + c, a + c, a + b));
    let r = rng.rotation().to_rotation_matrix().into_inner();
    r * principal * r.transpose()
}

/// A 7-joint chain with mixed revolute and prismatic joints and random placements, axes, inertias.
fn random_chain(rng: &mut Rng) -> RobotModel {
    let types = [JointType::Revolute, JointType::Prismatic, JointType::Revolute, JointType::Revolute, JointType::Prismatic, JointType::Revolute, JointType::Revolute];
    let mut joints = Vec::new();
    let mut links = Vec::new();
    for (i, &joint_type) in types.iter().enumerate() {
        let placement = Isometry3::from_parts(Translation3::from(rng.vector(-0.4, 0.4)), rng.rotation());
        joints.push(Joint { name: format!("joint{}", i + 1), joint_type, placement, axis: rng.unit_vector(), lower: f64::NEG_INFINITY, upper: f64::INFINITY });
        let inertia = Inertia { mass: rng.uniform(0.5, 5.0), com: rng.vector(-0.3, 0.3), rotational: random_rotational_inertia(rng) };
        links.push(Link { name: format!("link{}", i + 1), inertia, bodies: vec![] });
    }
    RobotModel { name: "random7".to_string(), joints, links, dependents: Vec::new(), gravity: Vector3::new(0.3, -0.5, -9.81) }
}

/// A random chain whose joint axes are coordinate axes of their (rotated) joint frames, both signs:
/// the case forward kinematics composes by mixing two columns.
fn coordinate_axis_chain(rng: &mut Rng) -> RobotModel {
    let mut model = random_chain(rng);
    for (i, joint) in model.joints.iter_mut().enumerate() {
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        joint.axis = nalgebra::Unit::new_unchecked(Vector3::ith(i % 3, sign));
    }
    model.name = "random7, coordinate axes".to_string();
    model
}

/// A random chain with dependent bodies (mimic joints) of every kind: a master after, at and
/// before its body's parent link, a body on the base, bodies on dependent bodies (two deep:
/// links 7 and 12 are dependent bodies 0 and 5), revolute and prismatic, random placements,
/// axes, multipliers, offsets and inertias.
fn mimic_chain(rng: &mut Rng) -> RobotModel {
    let mut model = random_chain(rng);
    let kinds = [
        (JointType::Revolute, Some(3), 5),
        (JointType::Prismatic, Some(6), 6),
        (JointType::Revolute, None, 1),
        (JointType::Revolute, Some(4), 2),
        (JointType::Prismatic, Some(0), 3),
        (JointType::Revolute, Some(7), 4),
        (JointType::Prismatic, Some(12), 6),
        (JointType::Revolute, Some(9), 0),
    ];
    for (k, (joint_type, parent, master)) in kinds.into_iter().enumerate() {
        let placement = Isometry3::from_parts(Translation3::from(rng.vector(-0.3, 0.3)), rng.rotation());
        let joint = Joint { name: format!("mimic{k}"), joint_type, placement, axis: rng.unit_vector(), lower: f64::NEG_INFINITY, upper: f64::INFINITY };
        model.dependents.push(DependentBody { joint, parent, master, multiplier: rng.uniform(-2.0, 2.0), offset: rng.uniform(-0.5, 0.5) });
        let inertia = Inertia { mass: rng.uniform(0.2, 2.0), com: rng.vector(-0.2, 0.2), rotational: random_rotational_inertia(rng) };
        model.links.push(Link { name: format!("mimic_link{k}"), inertia, bodies: vec![] });
    }
    model.check().unwrap();
    model.name = "random7 with 8 dependent bodies".to_string();
    model
}

fn models() -> Vec<RobotModel> {
    let mut rng = Rng(7);
    vec![park3r(), random_chain(&mut rng), random_chain(&mut rng), coordinate_axis_chain(&mut rng), mimic_chain(&mut rng)]
}

fn tau_at(model: &RobotModel, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
    let mut data = DynamicsData::new(model);
    rnea(model, &mut data, q, qd, qdd).clone()
}

/// Central finite difference of `tau` along coordinate `k` of the argument `which` (0: q, 1: qd, 2: qdd).
fn finite_difference_column(model: &RobotModel, state: &[Vec<f64>; 3], which: usize, k: usize, h: f64) -> DVector<f64> {
    let shifted = |sign: f64| {
        let mut s = state.clone();
        s[which][k] += sign * h;
        tau_at(model, &s[0], &s[1], &s[2])
    };
    (shifted(1.0) - shifted(-1.0)) / (2.0 * h)
}

fn relative_error(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm().max(1.0)
}

#[test]
fn derivatives_match_central_finite_differences() {
    let mut rng = Rng(11);
    let mut worst = 0.0f64;
    for model in models() {
        let n = model.dof();
        let mut data = DynamicsData::new(&model);
        for _ in 0..20 {
            let state = [rng.state(n, 3.0), rng.state(n, 3.0), rng.state(n, 3.0)];
            rnea_derivatives(&model, &mut data, &state[0], &state[1], &state[2]);
            let tau = tau_at(&model, &state[0], &state[1], &state[2]);
            assert!((&data.tau - &tau).norm() <= 1e-12 * tau.norm().max(1.0), "{}: rnea_derivatives tau differs from rnea", model.name);
            for (which, analytic) in [(0, &data.dtau_dq), (1, &data.dtau_dqd), (2, &data.dtau_dqdd)] {
                let numeric = DMatrix::from_columns(&(0..n).map(|k| finite_difference_column(&model, &state, which, k, 1e-6)).collect::<Vec<_>>());
                let error = relative_error(analytic, &numeric);
                worst = worst.max(error);
                assert!(error < 1e-7, "{}: derivative {which} off by {error:e}\nanalytic {analytic}\nnumeric {numeric}", model.name);
            }
        }
    }
    println!("worst relative error vs central differences: {worst:e}");
}

/// `||a - b|| / ||b||` for vectors.
fn relative_vector_error(a: &[f64], b: &DVector<f64>) -> f64 {
    (DVector::from_column_slice(a) - b).norm() / b.norm()
}

#[test]
fn vector_jacobian_products_match_the_full_derivatives() {
    // rnea_vjp against w^T J with J from rnea_derivatives, on park3r and two random 7-joint chains.
    let mut rng = Rng(17);
    let mut worst = 0.0f64;
    for model in models() {
        let n = model.dof();
        let (mut data, mut reference) = (DynamicsData::new(&model), DynamicsData::new(&model));
        let (mut g_q, mut g_qd, mut g_qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for _ in 0..50 {
            let state = [rng.state(n, 3.0), rng.state(n, 3.0), rng.state(n, 3.0)];
            let weights = rng.state(n, 2.0);
            rnea_vjp(&model, &mut data, &state[0], &state[1], &state[2], &weights, &mut g_q, &mut g_qd, &mut g_qdd);
            rnea_derivatives(&model, &mut reference, &state[0], &state[1], &state[2]);
            assert_eq!(data.tau, reference.tau, "{}: rnea_vjp and rnea_derivatives give other torques", model.name);
            let w = DVector::from_column_slice(&weights);
            for (name, product, jacobian) in [("q", &g_q, &reference.dtau_dq), ("qd", &g_qd, &reference.dtau_dqd), ("qdd", &g_qdd, &reference.dtau_dqdd)] {
                let expected = jacobian.tr_mul(&w);
                let error = relative_vector_error(product, &expected);
                worst = worst.max(error);
                assert!(error <= 1e-12, "{}: w^T dtau/d{name} off by {error:e}: {product:?} vs {expected}", model.name);
            }
        }
    }
    println!("worst relative error of the vector-Jacobian products: {worst:e}");
}

#[test]
fn rnea_adjoint_reuses_the_last_rnea_call() {
    let mut rng = Rng(19);
    for model in models() {
        let n = model.dof();
        let mut data = DynamicsData::new(&model);
        let (q, qd, qdd, weights) = (rng.state(n, 3.0), rng.state(n, 3.0), rng.state(n, 3.0), rng.state(n, 2.0));
        let mut direct = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        let [a, b, c] = &mut direct;
        rnea_vjp(&model, &mut data, &q, &qd, &qdd, &weights, a, b, c);
        let tau = rnea(&model, &mut data, &q, &qd, &qdd).clone();
        let mut split = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        let [a, b, c] = &mut split;
        rnea_adjoint(&model, &mut data, &qd, &weights, a, b, c);
        assert_eq!(direct, split);
        assert_eq!(data.tau, tau);
    }
}

#[test]
fn two_lanes_give_each_state_the_bits_of_the_f64_code() {
    let mut rng = Rng(23);
    for model in models() {
        let n = model.dof();
        let states: Vec<[Vec<f64>; 4]> = (0..2).map(|_| [rng.state(n, 3.0), rng.state(n, 3.0), rng.state(n, 3.0), rng.state(n, 2.0)]).collect();
        let lanes = |k: usize| -> Vec<F64x2> { (0..n).map(|i| from_lanes(&[states[0][k][i], states[1][k][i]])).collect() };
        let (q, qd, qdd, weights) = (lanes(0), lanes(1), lanes(2), lanes(3));
        let mut data = DynamicsData::<F64x2>::new(&model);
        let tau = rnea(&model, &mut data, &q, &qd, &qdd).clone();
        let mut products = [vec![F64x2::splat(0.0); n], vec![F64x2::splat(0.0); n], vec![F64x2::splat(0.0); n]];
        let [a, b, c] = &mut products;
        rnea_adjoint(&model, &mut data, &qd, &weights, a, b, c);
        let mut per_lane = [KinematicsData::new(&model), KinematicsData::new(&model)];
        data.kinematics.split_lanes(&mut per_lane);
        for (lane, [q, qd, qdd, weights]) in states.iter().enumerate() {
            let mut one = DynamicsData::new(&model);
            let mut expected = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
            let [a, b, c] = &mut expected;
            rnea_vjp(&model, &mut one, q, qd, qdd, weights, a, b, c);
            assert_eq!(tau.map(|t| t.extract(lane)), one.tau, "{}: torques of lane {lane}", model.name);
            assert_eq!(products.clone().map(|p| p.iter().map(|x| x.extract(lane)).collect::<Vec<_>>()), expected, "{}: products of lane {lane}", model.name);
            assert_eq!(per_lane[lane].link_frames, one.kinematics.link_frames, "{}: frames of lane {lane}", model.name);
            assert_eq!(per_lane[lane].joint_twists, one.kinematics.joint_twists, "{}: twists of lane {lane}", model.name);
            assert_eq!(per_lane[lane].dependent_twists, one.kinematics.dependent_twists, "{}: dependent twists of lane {lane}", model.name);
        }
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = Rng(13);
    for model in models() {
        let n = model.dof();
        let mut data = DynamicsData::new(&model);
        for _ in 0..50 {
            let (q, qd, qdd) = (rng.state(n, 3.0), rng.state(n, 3.0), rng.state(n, 3.0));
            rnea_derivatives(&model, &mut data, &q, &qd, &qdd);
            let m = &data.dtau_dqdd;
            assert!((m - m.transpose()).norm() <= 1e-12 * m.norm(), "{}: M is not symmetric", model.name);
            assert!(m.clone().cholesky().is_some(), "{}: M is not positive definite\n{m}", model.name);
        }
    }
}

/// Potential energy `U = -sum_i m_i g · c_i` with `c_i` the world centre of mass of link `i`.
fn potential_energy(model: &RobotModel, q: &[f64]) -> f64 {
    let mut kinematics = KinematicsData::new(model);
    forward_kinematics(model, &mut kinematics, q);
    model.links.iter().zip(&kinematics.link_frames).map(|(link, pose)| -link.inertia.mass * model.gravity.dot(&(pose * nalgebra::Point3::from(link.inertia.com)).coords)).sum()
}

#[test]
fn static_torques_are_the_gradient_of_potential_energy() {
    let mut rng = Rng(17);
    for model in models() {
        let n = model.dof();
        let zeros = vec![0.0; n];
        for _ in 0..20 {
            let q = rng.state(n, 3.0);
            let tau = tau_at(&model, &q, &zeros, &zeros);
            let h = 1e-6;
            let gradient = DVector::from_fn(n, |k, _| {
                let (mut plus, mut minus) = (q.clone(), q.clone());
                plus[k] += h;
                minus[k] -= h;
                (potential_energy(&model, &plus) - potential_energy(&model, &minus)) / (2.0 * h)
            });
            assert!((&tau - &gradient).norm() < 1e-7 * tau.norm().max(1.0), "{}: G(q) {tau} vs dU/dq {gradient}", model.name);
        }
    }
}

/// Power balance without gravity: `d/dt (qd' M qd / 2) = qd' (tau - G)` along `q(t) = q + qd t + qdd t^2 / 2`;
/// checks the velocity terms independently of the derivative code.
#[test]
fn kinetic_energy_rate_equals_power_of_non_gravity_torques() {
    let mut rng = Rng(19);
    for model in models() {
        let n = model.dof();
        let mut data = DynamicsData::new(&model);
        let zeros = vec![0.0; n];
        for _ in 0..20 {
            let (q, qd, qdd) = (rng.state(n, 3.0), rng.state(n, 3.0), rng.state(n, 3.0));
            let mut kinetic_energy = |t: f64| {
                let qt: Vec<f64> = (0..n).map(|i| q[i] + qd[i] * t + 0.5 * qdd[i] * t * t).collect();
                let qdt = DVector::from_fn(n, |i, _| qd[i] + qdd[i] * t);
                rnea_derivatives(&model, &mut data, &qt, &zeros, &zeros);
                0.5 * qdt.dot(&(&data.dtau_dqdd * &qdt))
            };
            let h = 1e-5;
            let rate = (kinetic_energy(h) - kinetic_energy(-h)) / (2.0 * h);
            let power = DVector::from_column_slice(&qd).dot(&(tau_at(&model, &q, &qd, &qdd) - tau_at(&model, &q, &zeros, &zeros)));
            assert!((rate - power).abs() < 1e-6 * power.abs().max(1.0), "{}: dT/dt {rate} vs power {power}", model.name);
        }
    }
}

/// Homogeneous matrix of a joint's motion, by Rodrigues' formula.
fn motion_matrix(joint: &Joint, q: f64) -> Matrix4<f64> {
    let a = joint.axis.into_inner();
    let mut m = Matrix4::identity();
    match joint.joint_type {
        JointType::Revolute => {
            let k = a.cross_matrix();
            let r = Matrix3::identity() + k * q.sin() + k * k * (1.0 - q.cos());
            m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        }
        JointType::Prismatic => m.fixed_view_mut::<3, 1>(0, 3).copy_from(&(a * q)),
    }
    m
}

#[test]
fn link_poses_are_the_product_of_placements_and_motions() {
    let mut rng = Rng(23);
    for model in models() {
        let n = model.dof();
        let mut kinematics = KinematicsData::new(&model);
        for _ in 0..20 {
            let q = rng.state(n, 3.0);
            forward_kinematics(&model, &mut kinematics, &q);
            let mut product = Matrix4::identity();
            for (i, joint) in model.joints.iter().enumerate() {
                product = product * joint.placement.to_homogeneous() * motion_matrix(joint, q[i]);
                let error = (kinematics.link_frames[i].to_homogeneous() - product).norm();
                let quaternion_error = (kinematics.link_pose(i).to_homogeneous() - product).norm();
                assert!(quaternion_error < 1e-12, "{}: quaternion pose of link {i} off by {quaternion_error:e}", model.name);
                assert!(error < 1e-12, "{}: pose of link {i} off by {error:e}", model.name);
            }
            // Dependent body d: its parent's pose times its placement and its motion at m q_master + offset.
            for (d, body) in model.dependents.iter().enumerate() {
                let parent = body.parent.map_or(Matrix4::identity(), |p| kinematics.link_frames[p].to_homogeneous());
                let expected = parent * body.joint.placement.to_homogeneous() * motion_matrix(&body.joint, body.multiplier * q[body.master] + body.offset);
                let error = (kinematics.link_pose(n + d).to_homogeneous() - expected).norm();
                assert!(error < 1e-12, "{}: pose of dependent body {d} off by {error:e}", model.name);
            }
        }
    }
}

#[test]
fn joint_twists_match_finite_differences_of_link_poses() {
    let mut rng = Rng(29);
    for model in models() {
        let n = model.dof();
        let (mut at, mut plus, mut minus) = (KinematicsData::new(&model), KinematicsData::new(&model), KinematicsData::new(&model));
        for _ in 0..20 {
            let q = rng.state(n, 3.0);
            forward_kinematics(&model, &mut at, &q);
            let h = 1e-6;
            for j in 0..n {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[j] += h;
                qm[j] -= h;
                forward_kinematics(&model, &mut plus, &qp);
                forward_kinematics(&model, &mut minus, &qm);
                for i in 0..model.link_count() {
                    // The link's Jacobian column of joint j, summed over the parts that call it.
                    let (mut angular, mut linear) = (Vector3::zeros(), Vector3::zeros());
                    at.for_each_link_twist(&model, i, |joint, a, l| {
                        if joint == j {
                            angular += a;
                            linear += l;
                        }
                    });
                    if i < n {
                        let expected = if i >= j { at.joint_twists[j] } else { (Vector3::zeros(), Vector3::zeros()) };
                        assert_eq!((angular, linear), expected, "{}: chain link {i}'s twist of joint {j}", model.name);
                    }
                    let (expected_angular, expected_origin_rate) = (angular, linear + angular.cross(&at.link_frames[i].translation.vector));
                    let origin_rate = (plus.link_frames[i].translation.vector - minus.link_frames[i].translation.vector) / (2.0 * h);
                    let rotation_rate = (plus.link_frames[i].rotation.into_inner() - minus.link_frames[i].rotation.into_inner()) / (2.0 * h);
                    let omega_cross = rotation_rate * at.link_frames[i].rotation.into_inner().transpose();
                    let omega = Vector3::new(omega_cross[(2, 1)], omega_cross[(0, 2)], omega_cross[(1, 0)]);
                    assert!((origin_rate - expected_origin_rate).norm() < 1e-7, "{}: origin rate of link {i} under joint {j}", model.name);
                    assert!((omega - expected_angular).norm() < 1e-7, "{}: angular rate of link {i} under joint {j}", model.name);
                }
            }
        }
    }
}

/// Random quartic joint trajectories `q_j(t) = sum_k c_jk t^k` of about unit size over `[0, 1]`.
fn quartics(rng: &mut Rng, n: usize) -> Vec<[f64; 5]> {
    (0..n).map(|_| [rng.uniform(-1.5, 1.5), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-0.5, 0.5)]).collect()
}

/// `[q, q', q'', q''', q'''']` of each quartic at `t`.
fn quartic_derivatives(trajectory: &[[f64; 5]], t: f64) -> Vec<[f64; 5]> {
    trajectory
        .iter()
        .map(|c| {
            let mut d = [0.0; 5];
            for (order, out) in d.iter_mut().enumerate() {
                // d^order/dt^order of c_k t^k is k!/(k-order)! c_k t^(k-order).
                *out = (order..5).map(|k| c[k] * ((k - order + 1)..=k).map(|f| f as f64).product::<f64>() * t.powi((k - order) as i32)).sum();
            }
            d
        })
        .collect()
}

fn tau_along(model: &RobotModel, trajectory: &[[f64; 5]], t: f64) -> DVector<f64> {
    let d = quartic_derivatives(trajectory, t);
    let column = |k: usize| d.iter().map(|x| x[k]).collect::<Vec<f64>>();
    tau_at(model, &column(0), &column(1), &column(2))
}

/// The enclosures at the one-point box of `t`.
fn point_enclosures(model: &RobotModel, trajectory: &[[f64; 5]], t: f64) -> Vec<growpath::robot::interval::Jet> {
    let boxes: Vec<DerivativeBox> = quartic_derivatives(trajectory, t).iter().map(|d| d.map(Interval::point)).collect();
    torque_enclosures(model, &boxes)
}

#[test]
fn torque_enclosures_of_a_state_are_the_torque_and_its_time_derivatives() {
    // At one-point boxes, the interval recursion is the point recursion: its value is rnea's
    // torque, its first and second parts the central differences of rnea along the trajectory.
    let mut rng = Rng(31);
    for model in models() {
        for _ in 0..3 {
            let trajectory = quartics(&mut rng, model.dof());
            for &t in &[0.0, 0.31, 0.77] {
                let enclosures = point_enclosures(&model, &trajectory, t);
                let tau = tau_along(&model, &trajectory, t);
                let (h1, h2) = (1e-5, 2e-4);
                let first = (tau_along(&model, &trajectory, t + h1) - tau_along(&model, &trajectory, t - h1)) / (2.0 * h1);
                let second = (tau_along(&model, &trajectory, t + h2) - &tau * 2.0 + tau_along(&model, &trajectory, t - h2)) / (h2 * h2);
                for (i, jet) in enclosures.iter().enumerate() {
                    let scale = 1.0 + tau.amax() + second.amax();
                    for (part, reference, tolerance) in [(jet.value, tau[i], 1e-12), (jet.first, first[i], 1e-6), (jet.second, second[i], 1e-4)] {
                        assert!(part.hi - part.lo <= 1e-12 * scale, "{}: joint {i} at {t}: width of {part:?}", model.name);
                        assert!((part.lo - reference).abs() <= tolerance * scale, "{}: joint {i} at {t}: {part:?} vs {reference}", model.name);
                    }
                }
            }
        }
    }
}

/// The Panda's kinematic chain (its URDF's joint origins: quarter turns about x, axes z) with
/// random mass properties: the placements of real arms are signed permutations.
fn panda_like(rng: &mut Rng) -> RobotModel {
    use std::f64::consts::FRAC_PI_2;
    let origins = [((0.0, 0.0, 0.333), 0.0), ((0.0, 0.0, 0.0), -FRAC_PI_2), ((0.0, -0.316, 0.0), FRAC_PI_2), ((0.0825, 0.0, 0.0), FRAC_PI_2), ((-0.0825, 0.384, 0.0), -FRAC_PI_2), ((0.0, 0.0, 0.0), FRAC_PI_2), ((0.088, 0.0, 0.0), FRAC_PI_2)];
    let mut model = random_chain(rng);
    for (joint, ((x, y, z), roll)) in model.joints.iter_mut().zip(origins) {
        joint.placement = Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(roll, 0.0, 0.0));
        joint.axis = Vector3::z_axis();
        joint.joint_type = JointType::Revolute;
    }
    model.gravity = Vector3::new(0.0, 0.0, -9.81);
    model.name = "panda-like".to_string();
    model
}

#[test]
fn torque_enclosures_hold_every_state_of_a_time_interval() {
    // Boxes of a trajectory's derivatives over [t0, t0 + w]: the torques and their second time
    // derivatives at 401 instants inside lie in the enclosures. The enclosure of tau'' exceeds
    // the range met (interval arithmetic's overestimation), by an excess that falls with w (at
    // least fourfold from w = 50 ms to 5 ms: it is O(w)); on the Panda's chain, whose placements
    // are quarter turns, it is below 5x the largest |tau''| met at 5 ms.
    let mut rng = Rng(37);
    let panda = panda_like(&mut rng);
    for model in models().into_iter().chain([panda]) {
        for _ in 0..3 {
            let trajectory = quartics(&mut rng, model.dof());
            let t0 = rng.uniform(0.0, 0.9);
            let mut excess = [0.0f64; 2];
            let mut ratio = [0.0f64; 2];
            for (wi, &w) in [0.05, 0.005].iter().enumerate() {
                let instants: Vec<f64> = (0..=400).map(|r| t0 + w * r as f64 / 400.0).collect();
                let states: Vec<Vec<[f64; 5]>> = instants.iter().map(|&t| quartic_derivatives(&trajectory, t)).collect();
                // (The hull of 401 points, widened by far more than the curvature between them.)
                let boxes: Vec<DerivativeBox> = (0..model.dof())
                    .map(|j| {
                        std::array::from_fn(|k| {
                            let hull = Interval::hull(states.iter().map(|s| s[j][k]));
                            hull.widened(1e-6 * (1.0 + hull.magnitude()))
                        })
                    })
                    .collect();
                let enclosures = torque_enclosures(&model, &boxes);
                let mut met = vec![Interval::hull([]); model.dof()];
                for &t in &instants {
                    let tau = tau_along(&model, &trajectory, t);
                    for (i, point) in point_enclosures(&model, &trajectory, t).iter().enumerate() {
                        assert!(enclosures[i].value.contains(tau[i]), "{}: joint {i} at {t}: tau {} outside {:?}", model.name, tau[i], enclosures[i].value);
                        assert!(enclosures[i].second.contains(point.second.lo), "{}: joint {i} at {t}: tau'' {} outside {:?}", model.name, point.second.lo, enclosures[i].second);
                        met[i] = Interval { lo: met[i].lo.min(point.second.lo), hi: met[i].hi.max(point.second.lo) };
                    }
                }
                let largest_met = met.iter().map(|m| m.magnitude()).fold(1.0, f64::max);
                for (jet, met) in enclosures.iter().zip(&met) {
                    excess[wi] = excess[wi].max(jet.second.magnitude() - met.magnitude());
                }
                ratio[wi] = excess[wi] / largest_met;
            }
            assert!(excess[1] * 4.0 < excess[0], "{}: excess of |tau''| {excess:?} at 50 and 5 ms", model.name);
            eprintln!("{}: excess {excess:?}, relative to the largest |tau''| met {ratio:?}", model.name);
            if model.name == "panda-like" {
                assert!(ratio[1] < 5.0, "{}: |tau''| enclosed / met {ratio:?}", model.name);
            }
        }
    }
}
