//! The model figures of Sec. 2.8 and 3.7: how far the linear model is off
//! when the nonlinear one reaches a pitch of 20°, a ball angle of −90° or a
//! ball position of 35 cm (issue 15, must-show 5). Each is either
//! reproduced or its difference explained in `docs/thesis-errata.md`.

use bbr_plant::planar::{PlanarParams, VerticalPlane};
use bbr_plant::response::{CrossingError, Excitation, response_error_3d, response_error_planar};
use bbr_plant::{BallBot, Kinematics, RobotConfig, RobotParams};

const DT_S: f64 = 1e-3;

fn robot() -> RobotParams {
    RobotParams::from_config(&RobotConfig::thesis()).expect("valid")
}

fn free() -> Excitation {
    Excitation::Free {
        psi_x0_rad: 0.1f64.to_radians(),
    }
}
fn forced() -> Excitation {
    Excitation::Forced { tau_x_nm: 0.01 }
}

fn show(what: &str, e: &CrossingError) {
    println!(
        "{what}: t = {:.3} s, nonlinear {:.5}, linear {:.5}, error {:.2}%",
        e.t_s, e.nonlinear, e.linear, e.error_percent
    );
}

fn three_d(kin: Kinematics, ex: Excitation, component: usize, target: f64) -> CrossingError {
    let model = BallBot::new(robot().model, kin);
    response_error_3d(&model, ex, component, target, DT_S)
        .expect("linearizable")
        .unwrap_or(CrossingError {
            t_s: f64::NAN,
            nonlinear: f64::NAN,
            linear: f64::NAN,
            error_percent: f64::NAN,
        })
}

fn assert_near(what: &str, got: f64, pinned: f64) {
    assert!(
        (got - pinned).abs() < 0.05,
        "{what}: {got:.3}% against the pinned {pinned}%"
    );
}

/// Sec. 3.7: the free response from ψx = 0.1° (thesis: 4.12% at ψx = 20°,
/// 27.00% at y_S = 35 cm) and the forced response under τx = 0.01 N m
/// (3.56% and 44.04%).
#[test]
fn section_3_7_figures() {
    let mut got = Vec::new();
    for kin in [Kinematics::Thesis, Kinematics::Physical] {
        let f_psi = three_d(kin, free(), 2, 20f64.to_radians());
        let f_y = three_d(kin, free(), 1, 0.35);
        let g_psi = three_d(kin, forced(), 2, 20f64.to_radians());
        let g_y = three_d(kin, forced(), 1, 0.35);
        show(&format!("{kin:?} free psi_x 20 deg"), &f_psi);
        show(&format!("{kin:?} free y_S 35 cm"), &f_y);
        show(&format!("{kin:?} forced psi_x 20 deg"), &g_psi);
        show(&format!("{kin:?} forced y_S 35 cm"), &g_y);
        got.push([
            f_psi.error_percent,
            f_y.error_percent,
            g_psi.error_percent,
            g_y.error_percent,
        ]);
    }
    let [thesis, physical] = [got[0], got[1]];
    // README: the nonlinear pitch reaches 20° at 1.78 s (thesis kinematics)
    // and 1.19 s (physical).
    for (kin, t_s) in [(Kinematics::Thesis, "1.78"), (Kinematics::Physical, "1.19")] {
        let e = three_d(kin, free(), 2, 20f64.to_radians());
        assert_eq!(format!("{:.2}", e.t_s), t_s, "{kin:?}");
    }
    for (i, pinned) in PINNED_3D_THESIS.iter().enumerate() {
        assert_near("thesis kinematics", thesis[i], *pinned);
    }
    assert_near("physical free psi", physical[0], 2.18);
    assert_near("physical forced psi", physical[2], 2.17);
    // The physical robot falls before its ball has moved 35 cm: y_S stays
    // below it in the free response, and reaches it in the forced one only
    // long after the fall, where the linear model has diverged.
    assert!(physical[1].is_nan(), "{}", physical[1]);
    let late = three_d(Kinematics::Physical, forced(), 1, 0.35);
    assert!(
        (late.t_s - 6.8).abs() < 0.05 && late.error_percent > 1e6,
        "{late:?}"
    );
    // The thesis's figures are the errors a little beyond the targets (an
    // ODE solver's output grid): these targets give them exactly.
    let thesis_model = BallBot::new(robot().model, Kinematics::Thesis);
    let pitch = |ex: Excitation, t: f64| {
        response_error_3d(&thesis_model, ex, 2, t, DT_S)
            .ok()
            .flatten()
            .map_or(f64::NAN, |e| e.error_percent)
    };
    let free_at = equivalent_target(|t| pitch(free(), t), 4.12, 0.3, 0.45);
    let forced_at = equivalent_target(|t| pitch(forced(), t), 3.56, 0.3, 0.45);
    println!(
        "thesis kinematics: 4.12% is the free error at psi_x = {:.2} deg, 3.56% the forced one at {:.2} deg",
        free_at.to_degrees(),
        forced_at.to_degrees()
    );
    assert!((free_at.to_degrees() - PINNED_3D_EQUIVALENT_DEG[0]).abs() < 0.02);
    assert!((forced_at.to_degrees() - PINNED_3D_EQUIVALENT_DEG[1]).abs() < 0.02);
}

/// Thesis kinematics: free ψx at 20°, y_S at 35 cm; forced ψx, y_S (thesis:
/// 4.12, 27.00, 3.56, 44.04).
const PINNED_3D_THESIS: [f64; 4] = [3.76, 31.27, 3.73, 24.56];
const PINNED_3D_EQUIVALENT_DEG: [f64; 2] = [20.96, 19.54];

/// The target at which `error(target)` equals `printed` (bisection on
/// [`lo`, `hi`]; the error grows with the target).
fn equivalent_target(error: impl Fn(f64) -> f64, printed: f64, lo: f64, hi: f64) -> f64 {
    let (mut a, mut b) = (lo, hi);
    for _ in 0..30 {
        let m = 0.5 * (a + b);
        if error(m) < printed {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

fn eq_2_26_fit() -> PlanarParams {
    PlanarParams {
        m_s: 3.2,
        r_s: 0.115,
        i_s: 0.0265,
        m_w: 0.995,
        r_w: 0.05,
        i_w: 1.90e-3,
        m_b: 8.393,
        l: 0.4559,
        i_b_prime: 2.0998,
        g: 9.81,
    }
}

fn planar(p: PlanarParams, ex: Excitation, component: usize, target: f64) -> CrossingError {
    response_error_planar(&VerticalPlane { p }, ex, component, target, DT_S)
        .expect("reaches the target")
}

/// Sec. 2.8: the yz-plane model's free response from ψx = 0.1° (thesis:
/// 3.16% at ψx = 20°, 27.62% at θx = −90°) and forced response under
/// τx = 0.01 N m (3.13% and 23.06%), with the parameters that reproduce
/// Eq. 2.26 and with Table A.1's.
#[test]
fn section_2_8_figures() {
    let sets = [
        ("Eq. 2.26 fit", eq_2_26_fit()),
        ("Table A.1", robot().planar()),
    ];
    let mut got = Vec::new();
    for (name, p) in sets {
        let f_psi = planar(p, free(), 1, 20f64.to_radians());
        let f_th = planar(p, free(), 0, 90f64.to_radians());
        let g_psi = planar(p, forced(), 1, 20f64.to_radians());
        let g_th = planar(p, forced(), 0, 90f64.to_radians());
        show(&format!("{name} free psi_x 20 deg"), &f_psi);
        show(&format!("{name} free theta_x 90 deg"), &f_th);
        show(&format!("{name} forced psi_x 20 deg"), &g_psi);
        show(&format!("{name} forced theta_x 90 deg"), &g_th);
        got.push([
            f_psi.error_percent,
            f_th.error_percent,
            g_psi.error_percent,
            g_th.error_percent,
        ]);
    }
    for (i, pinned) in PINNED_2D_FIT.iter().enumerate() {
        assert_near("Eq. 2.26 fit", got[0][i], *pinned);
    }
    for (i, pinned) in PINNED_2D_TABLE.iter().enumerate() {
        assert_near("Table A.1", got[1][i], *pinned);
    }
    // With the fitted parameters the ball-angle figures are reproduced to
    // 0.2 points; the pitch figures are those a little beyond 20°.
    let plane = VerticalPlane { p: eq_2_26_fit() };
    let err = |ex: Excitation, c: usize, t: f64| {
        response_error_planar(&plane, ex, c, t, DT_S).map_or(f64::NAN, |e| e.error_percent)
    };
    let eq = [
        equivalent_target(|t| err(free(), 1, t), 3.16, 0.3, 0.45),
        equivalent_target(|t| err(free(), 0, t), 27.62, 1.2, 2.0),
        equivalent_target(|t| err(forced(), 1, t), 3.13, 0.3, 0.45),
        equivalent_target(|t| err(forced(), 0, t), 23.06, 1.2, 2.0),
    ];
    let eq_deg = eq.map(f64::to_degrees);
    println!("Eq. 2.26 fit: the printed figures are the errors at {eq_deg:.2?} deg");
    for (got, pinned) in eq_deg.iter().zip(PINNED_2D_EQUIVALENT_DEG) {
        assert!((got - pinned).abs() < 0.02, "{got} vs {pinned}");
    }
}

/// Free ψx at 20°, θx at −90°; forced ψx, θx (thesis: 3.16, 27.62, 3.13, 23.06).
const PINNED_2D_FIT: [f64; 4] = [2.91, 27.78, 2.90, 22.87];
const PINNED_2D_TABLE: [f64; 4] = [1.30, 35.84, 1.30, 21.26];
const PINNED_2D_EQUIVALENT_DEG: [f64; 4] = [20.84, 89.81, 20.78, 90.27];

/// One wheel driven alone (τ1 = 0.01 N m), another reading of Sec. 3.7's
/// "constant external torque of 0.01 Nm".
#[test]
fn section_3_7_forced_by_wheel_one_alone() {
    let ex = Excitation::ForcedWheels {
        tau_nm: [0.01, 0.0, 0.0],
    };
    for kin in [Kinematics::Thesis, Kinematics::Physical] {
        let psi = three_d(kin, ex, 2, 20f64.to_radians());
        let y = three_d(kin, ex, 1, 0.35);
        show(&format!("{kin:?} wheel 1 psi_x 20 deg"), &psi);
        show(&format!("{kin:?} wheel 1 y_S 35 cm"), &y);
        if kin == Kinematics::Thesis {
            // docs/thesis-errata.md, E25: neither is the thesis's 3.56% or
            // 44.04% (pinned from bbr: the thesis gives no such figure).
            assert_near("wheel 1, psi_x", psi.error_percent, PINNED_WHEEL_ONE[0]);
            assert_near("wheel 1, y_S", y.error_percent, PINNED_WHEEL_ONE[1]);
        }
    }
}

/// Thesis kinematics, wheel 1 alone at 0.01 N m: ψx at 20°, y_S at 35 cm.
const PINNED_WHEEL_ONE: [f64; 2] = [5.23, 26.65];

/// The pitch plane (y_S, ψx) of the 3D model with the body's centre of mass
/// moving at v = (ẏ + l ψ̇ f(ψ), −l ψ̇ g(ψ)), formed by Lagrange's equations:
/// f = g/tan = cos (physical), 2 cos (Eq. 3.18's twists evaluated at the
/// current angle, bbr's `thesis`) or 1 + cos (Eq. 3.18's twists with their
/// printed constant linear parts [l 0 0], [0 l 0]).
const PINNED_CONSTANT_TWISTS: f64 = 0.57;

struct PitchPlane {
    variant: u8,
    m_y: f64,
    m_b: f64,
    l: f64,
    i_x: f64,
    k_w: f64,
    r_s: f64,
    g: f64,
}

impl PitchPlane {
    fn new(variant: u8) -> Self {
        let p = robot().model;
        let axes = bbr_plant::torque::wheel_axes_body(p.r_s, p.alpha_rad, p.beta_rad);
        let k_w = p.i_w * axes.iter().map(|d| (d[0] / p.r_w).powi(2)).sum::<f64>();
        Self {
            variant,
            m_y: p.m_s + p.i_s / (p.r_s * p.r_s),
            m_b: p.m_b,
            l: p.l,
            i_x: p.i_b_x,
            k_w,
            r_s: p.r_s,
            g: p.g,
        }
    }
    /// (f, g, f', g').
    fn fg(&self, psi: f64) -> (f64, f64, f64, f64) {
        let (s, c) = psi.sin_cos();
        match self.variant {
            0 => (c, s, -s, c),
            1 => (2.0 * c, 2.0 * s, -2.0 * s, 2.0 * c),
            _ => (1.0 + c, s, -s, c),
        }
    }
    fn mass(&self, psi: f64) -> (nalgebra::Matrix2<f64>, nalgebra::Matrix2<f64>) {
        let (f, g, df, dg) = self.fg(psi);
        let (mb, l, kw, rs) = (self.m_b, self.l, self.k_w, self.r_s);
        let m = nalgebra::Matrix2::new(
            self.m_y + mb + kw / (rs * rs),
            mb * l * f - kw / rs,
            mb * l * f - kw / rs,
            mb * l * l * (f * f + g * g) + self.i_x + kw,
        );
        let dm = nalgebra::Matrix2::new(
            0.0,
            mb * l * df,
            mb * l * df,
            mb * l * l * 2.0 * (f * df + g * dg),
        );
        (m, dm)
    }
}

impl bbr_plant::Dynamics<4, 1> for PitchPlane {
    fn derivative(
        &self,
        x: &nalgebra::Vector4<f64>,
        _u: &nalgebra::SVector<f64, 1>,
    ) -> nalgebra::Vector4<f64> {
        let qd = nalgebra::Vector2::new(x[2], x[3]);
        let (m, dm) = self.mass(x[1]);
        let mut rhs = -(dm * qd) * x[3];
        rhs[1] += 0.5 * qd.dot(&(dm * qd)) + self.m_b * self.g * self.l * x[1].sin();
        let qdd = m.lu().solve(&rhs).expect("regular");
        nalgebra::Vector4::new(x[2], x[3], qdd[0], qdd[1])
    }
}

struct PitchLinear(nalgebra::Matrix4<f64>);
impl bbr_plant::Dynamics<4, 1> for PitchLinear {
    fn derivative(
        &self,
        x: &nalgebra::Vector4<f64>,
        _u: &nalgebra::SVector<f64, 1>,
    ) -> nalgebra::Vector4<f64> {
        self.0 * x
    }
}

fn pitch_plane_error(variant: u8, component: usize, target: f64) -> Option<CrossingError> {
    let plane = PitchPlane::new(variant);
    let (m, _) = plane.mass(0.0);
    let stiff = m
        .lu()
        .solve(&nalgebra::Vector2::new(0.0, plane.m_b * plane.g * plane.l))
        .expect("regular");
    let mut a = nalgebra::Matrix4::zeros();
    a[(0, 2)] = 1.0;
    a[(1, 3)] = 1.0;
    a[(2, 1)] = stiff[0];
    a[(3, 1)] = stiff[1];
    let mut x0 = nalgebra::Vector4::zeros();
    x0[1] = 0.1f64.to_radians();
    bbr_plant::response::crossing_error(
        &plane,
        &PitchLinear(a),
        &x0,
        &nalgebra::SVector::<f64, 1>::zeros(),
        component,
        target,
        DT_S,
        60.0,
    )
}

/// Sec. 3.7's 4.12%: the two readings of Eq. 3.18 in the pitch plane. The
/// plane reproduces the 3D model (3.76% thesis, 2.18% physical), and the
/// printed constant linear parts do not give 4.12% either.
#[test]
fn eq_3_18_readings_in_the_pitch_plane() {
    let names = [
        "physical",
        "thesis (twists at the angle)",
        "thesis (constant twists)",
    ];
    let mut psi = [0.0; 3];
    for v in 0..3u8 {
        let e = pitch_plane_error(v, 1, 20f64.to_radians()).expect("falls to 20 deg");
        show(&format!("pitch plane {} psi 20 deg", names[v as usize]), &e);
        if let Some(y) = pitch_plane_error(v, 0, 0.35) {
            show(&format!("pitch plane {} y 35 cm", names[v as usize]), &y);
        }
        psi[v as usize] = e.error_percent;
    }
    assert_near("pitch plane physical", psi[0], 2.18);
    assert_near("pitch plane thesis", psi[1], 3.76);
    assert_near(
        "pitch plane constant twists",
        psi[2],
        PINNED_CONSTANT_TWISTS,
    );
}

/// The series behind Fig. 2.9 and 3.5: sampled as asked, starting at the
/// initial state, the nonlinear and linear models together until they part.
#[test]
fn response_series_of_fig_2_9_and_3_5() {
    let plane = VerticalPlane { p: eq_2_26_fit() };
    let s = bbr_plant::response::response_series_planar(&plane, free(), DT_S, 10.0, 10);
    assert_eq!(s.len(), 1001);
    assert_eq!(s[0].nonlinear[1], 0.1f64.to_radians());
    assert!((s[1000].t_s - 10.0).abs() < 1e-12);
    // Fig. 2.9: together for the first second, the robot down by 10 s.
    assert!((s[50].nonlinear[1] - s[50].linear[1]).abs() < 1e-3 * s[50].linear[1].abs());
    let fallen = s.iter().map(|x| x.nonlinear[1].abs()).fold(0.0, f64::max);
    assert!(fallen > 1.5, "{fallen}");
    let model = BallBot::new(robot().model, Kinematics::Thesis);
    let s3 = bbr_plant::response::response_series_3d(&model, forced(), DT_S, 2.0, 100)
        .expect("linearizable");
    assert_eq!(s3.len(), 21);
    assert!(s3[20].nonlinear[2].abs() > 20f64.to_radians());
}
