//! The `thesis` kinematics against an independent Lagrangian derivation of
//! the printed model (issue 15, must-show 5).
//!
//! The reference is built here from the thesis's own definitions, not from
//! the crate's velocity maps: the homogeneous matrices of Eq. 3.3 (with the
//! rotation conventions of erratum E3), the adjoints of Eq. 3.6, the twists
//! of Eq. 3.17-3.18 as printed (their linear parts ω × R [0, 0, l]), the body
//! twist T_5^{5,I} = Ad_{H_I^5} J q̇_j (Eq. 3.19), the ball's energy (Eq. 3.36,
//! with the sign of E2), the wheel rates of Eq. 3.20-3.24 substituted into
//! Eq. 3.40, the potential of Eq. 3.39 and the input map of Eq. 3.42. From
//! the Lagrangian L(q, q̇) so built, Lagrange's equations (Eq. 3.44) are
//! formed numerically: M(q) = ∂²T/∂q̇² by polarization (exact, T is
//! quadratic), the Coriolis and centrifugal terms Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q from
//! fourth-order central differences of M(q) (the Christoffel symbols), and
//! ∂V/∂q the same way.

use bbr_plant::model3d::{Coords, State, Torques};
use bbr_plant::{BallBot, Kinematics, ModelParams, RobotConfig, RobotParams};
use nalgebra::{Matrix3, Matrix4, Matrix6, SMatrix, Vector3, Vector6};

fn params() -> ModelParams {
    RobotParams::from_config(&RobotConfig::thesis())
        .expect("valid")
        .model
}

fn rot_x(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}
fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}
fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// H_b^a: coordinates in frame b to frame a (Eq. 3.2).
fn hom(r: Matrix3<f64>, o: Vector3<f64>) -> Matrix4<f64> {
    let mut h = Matrix4::identity();
    h.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    h.fixed_view_mut::<3, 1>(0, 3).copy_from(&o);
    h
}

fn rot(h: &Matrix4<f64>) -> Matrix3<f64> {
    h.fixed_view::<3, 3>(0, 0).into_owned()
}
fn origin(h: &Matrix4<f64>) -> Vector3<f64> {
    h.fixed_view::<3, 1>(0, 3).into_owned()
}

/// Eq. 3.6: Ad_H = [[R, 0], [õ R, R]] for twists [ω; v].
fn adjoint(h: &Matrix4<f64>) -> Matrix6<f64> {
    let r = rot(h);
    let o = origin(h);
    let mut ad = Matrix6::zeros();
    ad.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    ad.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    ad.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(o.cross_matrix() * r));
    ad
}

fn twist(w: Vector3<f64>, v: Vector3<f64>) -> Vector6<f64> {
    Vector6::new(w[0], w[1], w[2], v[0], v[1], v[2])
}

/// The printed model's Lagrangian pieces at (q, q̇), q = [x_S, y_S, ψx, ψy, ψz].
struct Printed {
    p: ModelParams,
}

impl Printed {
    /// The frame chain of Sec. 3.3: H_1^I, H_2^1, H_3^2, H_4^3, H_5^4.
    fn chain(&self, q: &Coords) -> [Matrix4<f64>; 5] {
        let l = self.p.l;
        let r54 = rot_x(-q[2]); // clockwise about x
        [
            hom(Matrix3::identity(), Vector3::new(q[0], 0.0, 0.0)),
            hom(Matrix3::identity(), Vector3::new(0.0, q[1], 0.0)),
            hom(rot_z(q[4]), Vector3::zeros()),
            hom(rot_y(q[3]), Vector3::zeros()),
            hom(r54, r54 * Vector3::new(0.0, 0.0, l)),
        ]
    }

    /// Kinetic energy T(q, q̇) of ball, body and wheels, and the wheel rates.
    fn kinetic(&self, q: &Coords, qd: &Coords) -> (f64, Vector3<f64>) {
        let p = &self.p;
        let l = p.l;
        let [h1i, h21, h32, h43, h54] = self.chain(q);
        let h2i = h1i * h21;
        let h3i = h2i * h32;
        let h4i = h3i * h43;
        let h5i = h4i * h54;
        let hi5 = h5i.try_inverse().expect("homogeneous");
        // Eq. 3.18, the linear parts as printed: ω × R [0, 0, l].
        let lz = Vector3::new(0.0, 0.0, l);
        let w4 = Vector3::new(0.0, 1.0, 0.0);
        let w5 = Vector3::new(-1.0, 0.0, 0.0);
        let t1 = twist(Vector3::zeros(), Vector3::x());
        let t2 = twist(Vector3::zeros(), Vector3::y());
        let t3 = twist(Vector3::z(), Vector3::zeros());
        let t4 = twist(w4, w4.cross(&(rot(&h43) * lz)));
        let t5 = twist(w5, w5.cross(&(rot(&h54) * lz)));
        // Eq. 3.17 with q̇_j = [ẋ_S, ẏ_S, ψ̇z, ψ̇y, ψ̇x] (Eq. 3.16).
        let mut jac = SMatrix::<f64, 6, 5>::zeros();
        jac.set_column(0, &t1);
        jac.set_column(1, &(adjoint(&h1i) * t2));
        jac.set_column(2, &(adjoint(&h2i) * t3));
        jac.set_column(3, &(adjoint(&h3i) * t4));
        jac.set_column(4, &(adjoint(&h4i) * t5));
        let qdj = nalgebra::SVector::<f64, 5>::new(qd[0], qd[1], qd[4], qd[3], qd[2]);
        let t5_5i = adjoint(&hi5) * (jac * qdj);
        let w_b: Vector3<f64> = t5_5i.fixed_rows::<3>(0).into_owned();
        let v_b: Vector3<f64> = t5_5i.fixed_rows::<3>(3).into_owned();
        let inertia = Matrix3::from_diagonal(&Vector3::new(p.i_b_x, p.i_b_y, p.i_b_z));
        let t_body = 0.5 * w_b.dot(&(inertia * w_b)) + 0.5 * p.m_b * v_b.norm_squared();
        // Eq. 3.36 with ω_S of E2.
        let v_s = Vector3::new(qd[0], qd[1], 0.0);
        let w_s = Vector3::new(-qd[1], qd[0], 0.0) / p.r_s;
        let t_ball = 0.5 * p.m_s * v_s.norm_squared() + 0.5 * p.i_s * w_s.norm_squared();
        // Eq. 3.20-3.24 (β = 0 as Eq. 3.21-3.22 print it).
        let r_i5 = rot(&hi5);
        let w_rel = r_i5 * w_s - w_b;
        let (sa, ca) = p.alpha_rad.sin_cos();
        let h3 = 0.5 * 3f64.sqrt();
        let r_w = [
            Vector3::new(sa, 0.0, ca) * p.r_s,
            Vector3::new(-0.5 * sa, h3 * sa, ca) * p.r_s,
            Vector3::new(-0.5 * sa, -h3 * sa, ca) * p.r_s,
        ];
        let u_w = [
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(-h3, -0.5, 0.0),
            Vector3::new(h3, -0.5, 0.0),
        ];
        let mut phid = Vector3::zeros();
        for i in 0..3 {
            phid[i] = w_rel.cross(&r_w[i]).dot(&u_w[i]) / p.r_w;
        }
        let t_wheels = 0.5 * p.i_w * phid.norm_squared();
        (t_body + t_ball + t_wheels, phid)
    }

    /// Eq. 3.39.
    fn potential(&self, q: &Coords) -> f64 {
        let [h1i, h21, h32, h43, h54] = self.chain(q);
        let r5i = rot(&(h1i * h21 * h32 * h43 * h54));
        self.p.m_b * self.p.g * (r5i * Vector3::new(0.0, 0.0, self.p.l))[2]
    }

    fn mass(&self, q: &Coords) -> SMatrix<f64, 5, 5> {
        let t = |qd: &Coords| self.kinetic(q, qd).0;
        let e = |i: usize| {
            let mut u = Coords::zeros();
            u[i] = 1.0;
            u
        };
        let mut m = SMatrix::<f64, 5, 5>::zeros();
        for i in 0..5 {
            for j in 0..5 {
                m[(i, j)] = 0.5 * (t(&(e(i) + e(j))) - t(&(e(i) - e(j))));
            }
        }
        m
    }

    /// Fourth-order central difference of `f` along q_k.
    fn d4<F: Fn(&Coords) -> T, T>(f: F, q: &Coords, k: usize, h: f64) -> T
    where
        T: std::ops::Sub<Output = T> + std::ops::Mul<f64, Output = T> + std::ops::Add<Output = T>,
    {
        let at = |s: f64| {
            let mut x = *q;
            x[k] += s * h;
            f(&x)
        };
        (at(1.0) - at(-1.0)) * (8.0 / (12.0 * h)) + (at(-2.0) - at(2.0)) * (1.0 / (12.0 * h))
    }

    /// q̈ from Eq. 3.44-3.45.
    fn accelerations(&self, x: &State, tau: &Torques) -> Coords {
        let q: Coords = x.fixed_rows::<5>(0).into_owned();
        let qd: Coords = x.fixed_rows::<5>(5).into_owned();
        let h = 1e-3;
        let m = self.mass(&q);
        let mut coriolis = Coords::zeros();
        let mut gravity = Coords::zeros();
        for k in 0..5 {
            let dm = Self::d4(|y| self.mass(y), &q, k, h);
            coriolis += dm * qd * qd[k];
            coriolis[k] -= 0.5 * qd.dot(&(dm * qd));
            gravity[k] = Self::d4(|y| self.potential(y), &q, k, h);
        }
        // Eq. 3.41-3.42: τ_ext = J_φᵀ τ, J_φ = ∂φ̇/∂q̇.
        let mut jphi = SMatrix::<f64, 3, 5>::zeros();
        for j in 0..5 {
            let mut e = Coords::zeros();
            e[j] = 1.0;
            jphi.set_column(j, &self.kinetic(&q, &e).1);
        }
        let rhs = jphi.transpose() * tau - coriolis - gravity;
        m.lu().solve(&rhs).expect("regular mass matrix")
    }
}

/// A small deterministic generator for the random states.
struct XorShift(u64);
impl XorShift {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

#[test]
fn thesis_mode_matches_lagrange_of_the_printed_kinematics_at_random_states() {
    let p = params();
    let model = BallBot::new(p, Kinematics::Thesis);
    let printed = Printed { p };
    let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
    let mut worst: f64 = 0.0;
    for _ in 0..40 {
        let mut x = State::zeros();
        x[0] = rng.uniform(-1.0, 1.0);
        x[1] = rng.uniform(-1.0, 1.0);
        x[2] = rng.uniform(-0.7, 0.7);
        x[3] = rng.uniform(-0.7, 0.7);
        x[4] = rng.uniform(-3.0, 3.0);
        for k in 5..10 {
            x[k] = rng.uniform(-2.5, 2.5);
        }
        let tau = Torques::new(
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
        );
        let q: Coords = x.fixed_rows::<5>(0).into_owned();
        // The same kinematics: the mass matrices agree.
        let m_ref = printed.mass(&q);
        let m_err = (model.mass_matrix(&q) - m_ref).norm() / m_ref.norm();
        assert!(m_err < 1e-12, "mass matrix differs by {m_err:e}");
        let ours = model.accelerations(&x, &tau);
        let reference = printed.accelerations(&x, &tau);
        let err = (ours - reference).norm() / reference.norm();
        worst = worst.max(err);
        assert!(
            err < 1e-9,
            "relative difference {err:e} at {x:?}\nours {ours}\nreference {reference}"
        );
    }
    println!("worst relative difference over 40 random states: {worst:e}");
}

/// The state of the issue: ẋ_S = 0.3 m/s, ψ̇x = 0.5 rad/s, all else zero,
/// no torque. The Kane projection with the thesis's maps (bbr before issue
/// 15) gave ψ̈z = +0.30 rad/s²; Lagrange's equations of the printed model
/// give the opposite sign and about twenty times the size.
#[test]
fn the_issue_state_has_the_lagrange_yaw_acceleration() {
    let p = params();
    let model = BallBot::new(p, Kinematics::Thesis);
    let mut x = State::zeros();
    x[5] = 0.3;
    x[7] = 0.5;
    let ours = model.accelerations(&x, &Torques::zeros());
    let reference = Printed { p }.accelerations(&x, &Torques::zeros());
    println!(
        "psi_z'' = {:.4} rad/s^2 (reference {:.4})",
        ours[4], reference[4]
    );
    println!("q'' = {ours:?}");
    assert!((ours - reference).norm() < 1e-9 * reference.norm());
    assert!(ours[4] < 0.0);
    assert!(ours[4].abs() > 10.0 * 0.30, "{}", ours[4]);
    // docs/thesis-errata.md, E24: -6.70 rad/s² (an independent reference,
    // `Printed`, agrees to 1e-9 above).
    assert!((ours[4] + 6.70).abs() < 0.005, "{}", ours[4]);
    // The Kane projection with the thesis's maps (bbr's `thesis` mode before
    // issue 15) is the same minus M⁻¹ (Lagrange − Kane): +0.30 rad/s².
    let kane = kane_with_thesis_maps(&model, &x);
    println!("Kane with the thesis's maps: psi_z'' = {:.4}", kane[4]);
    assert!((kane[4] - 0.30).abs() < 0.01, "{}", kane[4]);
    assert!(ours[4].abs() / kane[4].abs() > 15.0 && ours[4].abs() / kane[4].abs() < 30.0);
    // The physical model (Kane, = Lagrange-d'Alembert) at the same state.
    let phys = BallBot::new(p, Kinematics::Physical).accelerations(&x, &Torques::zeros());
    println!("physical q'' = {phys:?}");
    assert!((phys[4] - 0.302).abs() < 0.0005, "{}", phys[4]);
    // The pair (ẋ_S, ψ̇z) differs in ψ̈x.
    let mut y = State::zeros();
    y[5] = 0.3;
    y[9] = 0.5;
    let lagrange = model.accelerations(&y, &Torques::zeros());
    let kane = kane_with_thesis_maps(&model, &y);
    println!(
        "x_S' = 0.3, psi_z' = 0.5: psi_x'' = {:.4} (Lagrange), {:.4} (Kane)",
        lagrange[2], kane[2]
    );
    assert!((lagrange[2] - kane[2]).abs() > 0.05);
    let reference = Printed { p }.accelerations(&y, &Torques::zeros());
    assert!((lagrange - reference).norm() < 1e-9 * reference.norm());
}

/// q̈ of the Kane projection with the thesis's velocity maps at `x` (no
/// torque): Lagrange's q̈ plus M⁻¹ times the terms Lagrange adds.
fn kane_with_thesis_maps(model: &BallBot, x: &State) -> Coords {
    let p = *model.params();
    let q: Coords = x.fixed_rows::<5>(0).into_owned();
    let qd: Coords = x.fixed_rows::<5>(5).into_owned();
    let f = bbr_plant::kinematics::Frames::new(q[2], q[3], q[4]);
    let lin = bbr_plant::kinematics::body_jacobians(Kinematics::Thesis, &f, p.l).linear;
    let mut ball = SMatrix::<f64, 3, 5>::zeros();
    ball[(1, 0)] = 1.0 / p.r_s;
    ball[(0, 1)] = -1.0 / p.r_s;
    let axes = bbr_plant::torque::wheel_axes_body(p.r_s, p.alpha_rad, p.beta_rad);
    let extra = bbr_plant::thesis_lagrange::lagrange_minus_kane(
        &f,
        p.l,
        &qd,
        &(lin * qd),
        p.m_b,
        &axes,
        &ball,
        p.r_w,
        p.i_w,
    );
    let m = model.mass_matrix(&q);
    model.accelerations(x, &Torques::zeros()) + m.lu().solve(&extra).expect("regular")
}

/// At upright and in pure pitch (the y plane), the thesis's maps are
/// integrable and Lagrange's equations equal the Kane projection: the
/// linearization and Sec. 3.7's 3.76% do not change.
#[test]
fn lagrange_and_kane_agree_in_pure_pitch() {
    let p = params();
    let model = BallBot::new(p, Kinematics::Thesis);
    let printed = Printed { p };
    for v in [
        [0.0, 0.3, 0.4, 0.0, 0.0, 0.0, -0.8, 1.7, 0.0, 0.0],
        [0.0, -1.0, -1.1, 0.0, 0.0, 0.0, 2.0, -3.0, 0.0, 0.0],
    ] {
        let x = State::from_row_slice(&v);
        let q: Coords = x.fixed_rows::<5>(0).into_owned();
        let qd: Coords = x.fixed_rows::<5>(5).into_owned();
        let f = bbr_plant::kinematics::Frames::new(q[2], q[3], q[4]);
        let lin = bbr_plant::kinematics::body_jacobians(Kinematics::Thesis, &f, p.l).linear;
        let mut ball = SMatrix::<f64, 3, 5>::zeros();
        ball[(1, 0)] = 1.0 / p.r_s;
        ball[(0, 1)] = -1.0 / p.r_s;
        let axes = bbr_plant::torque::wheel_axes_body(p.r_s, p.alpha_rad, p.beta_rad);
        let extra = bbr_plant::thesis_lagrange::lagrange_minus_kane(
            &f,
            p.l,
            &qd,
            &(lin * qd),
            p.m_b,
            &axes,
            &ball,
            p.r_w,
            p.i_w,
        );
        assert!(extra.norm() < 1e-12, "{extra}");
        let tau = Torques::new(0.5, -0.25, -0.25);
        let ours = model.accelerations(&x, &tau);
        let reference = printed.accelerations(&x, &tau);
        assert!((ours - reference).norm() < 1e-9 * reference.norm());
    }
}
