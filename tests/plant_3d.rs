//! The default (physical) 3D model against independent checks (issue: plant,
//! must-show 2 and 4).

use bbr::plant::kinematics::{Frames, body_bias, body_jacobians};
use bbr::plant::linearize::{DecoupledPlant, LinearModel};
use bbr::plant::model3d::{Coords, State, Torques};
use bbr::plant::planar::{PlanarParams, VerticalPlane};
use bbr::plant::pose_model::PoseBallBot;
use bbr::plant::torque::decoupling_matrix;
use bbr::plant::{BallBot, Dynamics, Kinematics, ModelParams, RobotConfig, RobotParams, rk4_step};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector4};

fn params() -> ModelParams {
    RobotParams::from_config(&RobotConfig::thesis())
        .expect("valid")
        .model
}

fn physical() -> BallBot {
    BallBot::new(params(), Kinematics::Physical)
}

fn state(v: [f64; 10]) -> State {
    State::from_row_slice(&v)
}

/// (a) Restricted to the yz plane the 3D model is the 2D model of
/// Eq. 2.16-2.18 with m_W = 0, I_B' = I_B,x + m_B l², I_W = 3/2 cos²α I_w,
/// y_S = r_S θ_x and the wheel torques through M.
#[test]
fn yz_plane_restriction_equals_the_planar_model() {
    let model = physical();
    let p = params();
    let planar = VerticalPlane {
        p: PlanarParams::from_model(&p),
    };
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    for &(y, psi, dy, dpsi, tau) in &[
        (0.0, 0.0, 0.0, 0.0, 1.0),
        (0.3, 0.2, -0.5, 1.0, 0.7),
        (-1.0, 1.2, 2.0, -3.0, -2.5),
        (2.0, -2.5, 1.0, 4.0, 3.75),
    ] {
        let x = state([0.0, y, psi, 0.0, 0.0, 0.0, dy, dpsi, 0.0, 0.0]);
        let tau_w: Torques = m * Vector3::new(tau, 0.0, 0.0);
        let f3 = model.derivative(&x, &tau_w);
        let x2 = Vector4::new(y / p.r_s, psi, dy / p.r_s, dpsi);
        let f2 = planar.derivative(&x2, &SVector::<f64, 1>::new(tau));
        let scale = f2.norm().max(1e-12);
        assert!(
            (f3[6] - p.r_s * f2[2]).abs() / scale < 1e-9,
            "ÿ: {} vs {}",
            f3[6],
            p.r_s * f2[2]
        );
        assert!(
            (f3[7] - f2[3]).abs() / scale < 1e-9,
            "ψ̈x: {} vs {}",
            f3[7],
            f2[3]
        );
        for k in [5, 8, 9] {
            assert!(
                f3[k].abs() / scale < 1e-9,
                "out-of-plane acceleration {k}: {}",
                f3[k]
            );
        }
    }
}

/// (b) With zero torque the total energy, computed from the bodies'
/// positions and velocities, stays within 1e-6 relative over 10 s from
/// ψx = 20°, ψy = −10°, ψ̇z = 2 rad/s (RK4, 1 ms). The default model is
/// integrated in its singularity-free pose form: in Tait-Bryan angles this
/// fall reaches ψy = −90° (gimbal lock) at t ≈ 9.96 s, so the Euler forms are
/// checked over the 9.5 s before it.
#[test]
fn energy_is_conserved_over_ten_seconds() {
    let mut x0 = State::zeros();
    x0[2] = 20f64.to_radians();
    x0[3] = (-10f64).to_radians();
    x0[9] = 2.0;
    let zero = Torques::zeros();
    let pose = PoseBallBot::new(params());
    let mut x = PoseBallBot::from_euler(&physical(), &x0);
    let e0 = pose.energy(&x);
    let mut worst: f64 = 0.0;
    let mut max_tilt: f64 = 0.0;
    for _ in 0..10_000 {
        x = rk4_step(&pose, &x, &zero, 1e-3);
        worst = worst.max(((pose.energy(&x) - e0) / e0).abs());
        max_tilt = max_tilt.max(PoseBallBot::tilt_rad(&x));
    }
    assert!(worst < 1e-6, "pose form: relative energy drift {worst:e}");
    // The robot really fell and swung through the floor: not a resting state.
    assert!(max_tilt > 3.0, "max tilt {max_tilt}");
    for kin in [Kinematics::Physical, Kinematics::Thesis] {
        let model = BallBot::new(params(), kin);
        let mut x = x0;
        let e0 = model.energy(&x);
        let mut worst: f64 = 0.0;
        for _ in 0..9_500 {
            x = rk4_step(&model, &x, &zero, 1e-3);
            worst = worst.max(((model.energy(&x) - e0) / e0).abs());
        }
        assert!(worst < 1e-6, "{kin:?}: relative energy drift {worst:e}");
    }
}

/// The pose form and the Euler form are the same physics: the ball's
/// acceleration and the body's angular acceleration agree.
#[test]
fn pose_form_agrees_with_the_euler_form() {
    let model = physical();
    let pose = PoseBallBot::new(params());
    for v in [
        [0.1, -0.2, 0.3, -0.2, 0.4, 0.5, -0.3, 1.0, 0.7, -1.5],
        [1.0, 2.0, -1.1, 0.9, -2.0, -1.0, 0.2, -2.0, 1.5, 3.0],
    ] {
        let x = state(v);
        let tau = Torques::new(0.7, -2.0, 1.2);
        let (w_euler, ball_euler) = physical_accelerations(&model, &x, &tau);
        let sd = pose.speed_derivative(&PoseBallBot::from_euler(&model, &x), &tau);
        assert!((sd[0] - ball_euler[0]).abs() < 1e-9 && (sd[1] - ball_euler[1]).abs() < 1e-9);
        let w_pose = Vector3::new(sd[2], sd[3], sd[4]);
        assert!(
            (w_pose - w_euler).norm() < 1e-9 * w_euler.norm().max(1.0),
            "{w_pose} vs {w_euler}"
        );
        let xp = PoseBallBot::from_euler(&model, &x);
        assert!((pose.energy(&xp) - model.energy(&x)).abs() < 1e-9);
    }
}

/// (c) The unstable pitch pole is faster than a fixed pivot's
/// √(m_B g l / (I_B,x + m_B l²)); the thesis's kinematics is not.
#[test]
fn pitch_pole_is_faster_than_the_fixed_pivot_bound() {
    let p = params();
    let bound = p.m_b * p.g * p.l / (p.i_b_x + p.m_b * p.l * p.l);
    assert!((bound - 15.79).abs() < 0.01, "{bound}");
    let stiffness = |kin| {
        let plant = DecoupledPlant::of(&BallBot::new(p, kin)).unwrap();
        -plant.pitch.den().coeffs()[2]
    };
    assert!(stiffness(Kinematics::Physical) > bound);
    assert!(stiffness(Kinematics::Thesis) < bound);
}

/// Euler angles (ψx, ψy, ψz) of world_from_body = Rz(ψz) Ry(ψy) Rx(−ψx).
fn euler(r: &Matrix3<f64>) -> (f64, f64, f64) {
    let psi_y = (-r[(2, 0)]).asin();
    let psi_x = (-r[(2, 1)]).atan2(r[(2, 2)]);
    let psi_z = r[(1, 0)].atan2(r[(0, 0)]);
    (psi_x, psi_y, psi_z)
}

/// The body's angular acceleration and the ball's acceleration in the world.
fn physical_accelerations(model: &BallBot, x: &State, tau: &Torques) -> (Vector3<f64>, [f64; 2]) {
    let qdd = model.accelerations(x, tau);
    let q: Coords = x.fixed_rows::<5>(0).into_owned();
    let qd: Coords = x.fixed_rows::<5>(5).into_owned();
    let f = Frames::new(q[2], q[3], q[4]);
    let j = body_jacobians(model.kinematics(), &f, model.params().l);
    let (alpha0, _) = body_bias(model.kinematics(), &f, model.params().l, &qd);
    (j.angular * qdd + alpha0, [qdd[0], qdd[1]])
}

/// (d) Symmetry under a 120° rotation about the body's axis with the wheels
/// permuted: the robot turned by 120° about its own z axis, with wheel i
/// getting the torque of wheel i + 1, is the same physical situation, so the
/// ball's and the body's accelerations in the world are the same.
#[test]
fn symmetric_under_120_degree_rotation_with_wheels_permuted() {
    let model = physical();
    let s = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 120f64.to_radians());
    let cases = [
        (
            [0.1, -0.2, 0.3, -0.2, 0.4],
            [0.5, -0.3, 1.0, 0.7, -1.5],
            [0.8, -1.1, 2.0],
        ),
        (
            [1.0, 2.0, -0.6, 0.5, -2.0],
            [-1.0, 0.2, -2.0, 1.5, 3.0],
            [-3.0, 0.5, 1.0],
        ),
    ];
    for (q, qd, tau) in cases {
        let x = state([
            q[0], q[1], q[2], q[3], q[4], qd[0], qd[1], qd[2], qd[3], qd[4],
        ]);
        let tau = Torques::new(tau[0], tau[1], tau[2]);
        let f = Frames::new(q[2], q[3], q[4]);
        let r_turned = f.world_from_body * s.matrix();
        let (px, py, pz) = euler(&r_turned);
        // The same angular velocity in the world, expressed in the new angles' rates.
        let omega =
            body_jacobians(Kinematics::Physical, &f, 0.4).angular * Coords::from_row_slice(&qd);
        let ft = Frames::new(px, py, pz);
        let jt = body_jacobians(Kinematics::Physical, &ft, 0.4).angular;
        let jt3 = jt.fixed_view::<3, 3>(0, 2).into_owned();
        let rates = jt3.try_inverse().expect("not at gimbal lock") * omega;
        let xt = state([
            q[0], q[1], px, py, pz, qd[0], qd[1], rates[0], rates[1], rates[2],
        ]);
        let taut = Torques::new(tau[1], tau[2], tau[0]);
        let (w_a, ball_a) = physical_accelerations(&model, &x, &tau);
        let (w_b, ball_b) = physical_accelerations(&model, &xt, &taut);
        assert!(
            (w_a - w_b).norm() < 1e-9 * w_a.norm().max(1.0),
            "{w_a} vs {w_b}"
        );
        assert!((ball_a[0] - ball_b[0]).abs() < 1e-9 && (ball_a[1] - ball_b[1]).abs() < 1e-9);
        assert!((model.energy(&x) - model.energy(&xt)).abs() < 1e-9);
        // Without the permutation the accelerations differ: the test can fail.
        let (w_c, _) = physical_accelerations(&model, &xt, &tau);
        assert!((w_a - w_c).norm() > 1e-3);
    }
}

/// (e) The analytic linearization agrees with central differences of f.
#[test]
fn linearization_agrees_with_central_differences() {
    for kin in [Kinematics::Physical, Kinematics::Thesis] {
        let model = BallBot::new(params(), kin);
        let lin = LinearModel::upright(&model).unwrap();
        let h = 1e-6;
        let zero = Torques::zeros();
        for j in 0..10 {
            let mut dx = State::zeros();
            dx[j] = h;
            let col = (model.derivative(&dx, &zero) - model.derivative(&(-dx), &zero)) / (2.0 * h);
            let err = (col - lin.a.column(j)).norm();
            assert!(err < 1e-6 * lin.a.norm(), "{kin:?} A column {j}: {err:e}");
        }
        for j in 0..3 {
            let mut du = Torques::zeros();
            du[j] = h;
            let col = (model.derivative(&State::zeros(), &du)
                - model.derivative(&State::zeros(), &(-du)))
                / (2.0 * h);
            let err = (col - lin.b.column(j)).norm();
            assert!(err < 1e-6 * lin.b.norm(), "{kin:?} B column {j}: {err:e}");
        }
    }
}

// ---- The independent check of the equations of motion ----------------------

/// Lagrange's equations of the ball and the body alone (I_w = 0), where they
/// are valid, by finite differences of their kinetic energy; plus the wheels
/// through Lagrange-d'Alembert: their spin φ̇ = J q̇ is enforced by
/// multipliers λ = I_w (J q̈ + J̇ q̇) − τ, which act on q as −Jᵀλ.
fn lagrange_dalembert_accelerations(model: &BallBot, x: &State, tau: &Torques) -> Coords {
    let p = *model.params();
    let bodies = BallBot::new(ModelParams { i_w: 0.0, ..p }, model.kinematics());
    let q: Coords = x.fixed_rows::<5>(0).into_owned();
    let qd: Coords = x.fixed_rows::<5>(5).into_owned();
    let t = |q: &Coords, qd: &Coords| {
        let mut s = State::zeros();
        s.fixed_rows_mut::<5>(0).copy_from(q);
        s.fixed_rows_mut::<5>(5).copy_from(qd);
        bodies.kinetic_energy(&s)
    };
    let v = |q: &Coords| bodies.potential_energy(q);
    let e = |i: usize| {
        let mut u = Coords::zeros();
        u[i] = 1.0;
        u
    };
    // M_L = ∂²T/∂q̇² (T is quadratic in q̇: the differences are exact up to rounding).
    let mass = |q: &Coords| {
        let mut m = SMatrix::<f64, 5, 5>::zeros();
        for i in 0..5 {
            for j in 0..5 {
                let (a, b) = (e(i), e(j));
                m[(i, j)] =
                    (t(q, &(a + b)) - t(q, &(a - b)) - t(q, &(b - a)) + t(q, &(-a - b))) / 4.0;
            }
        }
        m
    };
    let h = 1e-6;
    let m_l = mass(&q);
    // d/dt(∂T/∂q̇) = M_L q̈ + Σ_k ∂(M_L q̇)/∂q_k q̇_k ;  ∂T/∂q and ∂V/∂q.
    let mut bias = Coords::zeros();
    for k in 0..5 {
        let dq = e(k) * h;
        bias += (mass(&(q + dq)) * qd - mass(&(q - dq)) * qd) / (2.0 * h) * qd[k];
        bias[k] -= (t(&(q + dq), &qd) - t(&(q - dq), &qd)) / (2.0 * h);
        bias[k] += (v(&(q + dq)) - v(&(q - dq))) / (2.0 * h);
    }
    let j = model.wheel_jacobian(&q);
    let jdot_qd = (model.wheel_jacobian(&(q + qd * h)) - model.wheel_jacobian(&(q - qd * h))) * qd
        / (2.0 * h);
    let lhs = m_l + j.transpose() * j * p.i_w;
    let rhs = j.transpose() * tau - bias - j.transpose() * jdot_qd * p.i_w;
    lhs.lu().solve(&rhs).expect("regular")
}

/// What Sec. 3.6 does: Lagrange's equations with φ̇ = J q̇ substituted into
/// the wheels' kinetic energy. Differs from the above by
/// I_w (J̇ᵀ − (∂(J q̇)/∂q)ᵀ) φ̇.
fn substituted_lagrange_accelerations(model: &BallBot, x: &State, tau: &Torques) -> Coords {
    let p = *model.params();
    let q: Coords = x.fixed_rows::<5>(0).into_owned();
    let qd: Coords = x.fixed_rows::<5>(5).into_owned();
    let h = 1e-6;
    let j = model.wheel_jacobian(&q);
    let phid = j * qd;
    let jdot =
        (model.wheel_jacobian(&(q + qd * h)) - model.wheel_jacobian(&(q - qd * h))) / (2.0 * h);
    let mut djqd_dq = SMatrix::<f64, 3, 5>::zeros();
    for k in 0..5 {
        let mut dq = Coords::zeros();
        dq[k] = h;
        let col =
            (model.wheel_jacobian(&(q + dq)) - model.wheel_jacobian(&(q - dq))) * qd / (2.0 * h);
        djqd_dq.set_column(k, &col);
    }
    let spurious = (jdot.transpose() - djqd_dq.transpose()) * phid * p.i_w;
    let correct = lagrange_dalembert_accelerations(model, x, tau);
    let m = model.mass_matrix(&q);
    correct - m.lu().solve(&spurious).expect("regular")
}

#[test]
fn equations_of_motion_agree_with_lagrange_dalembert_and_not_with_substitution() {
    // Only for the physical kinematics: the thesis's body velocity map is not
    // the derivative of a position, so Lagrange-d'Alembert is no reference
    // for it; its Euler form is Lagrange's equations of the printed model,
    // checked in crates/plant/tests/thesis_lagrange.rs.
    {
        let kin = Kinematics::Physical;
        let model = BallBot::new(params(), kin);
        let x = state([0.2, -0.1, 0.35, -0.3, 0.8, 0.6, -0.9, 1.7, -2.1, 3.0]);
        let tau = Torques::new(0.9, -1.3, 0.4);
        let ours = model.accelerations(&x, &tau);
        let reference = lagrange_dalembert_accelerations(&model, &x, &tau);
        let err = (ours - reference).norm() / reference.norm();
        assert!(
            err < 1e-6,
            "{kin:?}: relative difference {err:e}\n{ours}\n{reference}"
        );
        let naive = substituted_lagrange_accelerations(&model, &x, &tau);
        let gap = (naive - ours).norm() / ours.norm();
        assert!(
            gap > 1e-4,
            "{kin:?}: the substituted Lagrangian should differ, gap {gap:e}"
        );
    }
}

/// Sec. 3.7: the free response from ψx = 0.1°; the linear model's pitch error
/// when the nonlinear pitch reaches 20° (the thesis gives 4.12%).
#[test]
fn free_response_linearization_error_at_20_degrees() {
    let mut report = Vec::new();
    for kin in [Kinematics::Physical, Kinematics::Thesis] {
        let model = BallBot::new(params(), kin);
        let e = bbr::plant::response::linearization_error(
            &model,
            0.1f64.to_radians(),
            20f64.to_radians(),
            1e-3,
        )
        .unwrap()
        .expect("the robot falls to 20 degrees");
        report.push((kin, e));
    }
    for (kin, e) in &report {
        println!(
            "{kin:?}: nonlinear pitch reaches 20 deg at t = {:.3} s; linear pitch {:.3} deg; error {:.2}%",
            e.t_s,
            e.psi_linear_rad.to_degrees(),
            e.error_percent
        );
    }
    let phys = report[0].1;
    let thesis = report[1].1;
    // Pinned figures (see README): both a few percent, like the thesis's 4.12%.
    assert!(
        (phys.error_percent - PHYSICAL_ERROR_PERCENT).abs() < 0.05,
        "{}",
        phys.error_percent
    );
    assert!(
        (thesis.error_percent - THESIS_ERROR_PERCENT).abs() < 0.05,
        "{}",
        thesis.error_percent
    );
    // The physical model falls faster (its unstable pole is larger).
    assert!(phys.t_s < thesis.t_s);
}

const PHYSICAL_ERROR_PERCENT: f64 = 2.18;
const THESIS_ERROR_PERCENT: f64 = 3.76;
