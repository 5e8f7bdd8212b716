//! The plant against the thesis's printed numbers (issue: plant, must-show 1 and 3).

use bbr::plant::linearize::DecoupledPlant;
use bbr::plant::planar::{PlanarParams, VerticalPlane, YawPlane};
use bbr::plant::{BallBot, Kinematics, RobotConfig, RobotParams};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn thesis_robot() -> RobotParams {
    RobotParams::from_config(&RobotConfig::thesis()).expect("the thesis robot is valid")
}

/// Eq. 4.16 and Eq. 4.26 with the thesis's kinematics, I_S = 2.82e-2,
/// m_B = 10 kg, l = 0.405 m and the Table A.1 body inertias.
#[test]
fn thesis_kinematics_reproduces_eq_4_16_and_4_26() {
    let p = thesis_robot();
    assert!(rel(p.model.i_s, 2.82e-2) < 2e-3);
    assert_eq!(p.model.m_b, 10.0);
    assert_eq!(p.model.l, 0.405);
    let plant = DecoupledPlant::of(&BallBot::new(p.model, Kinematics::Thesis)).unwrap();
    // P_ψx = -3.544 / (s^2 - 11.49)
    assert_eq!(plant.pitch.den().coeffs().len(), 3);
    assert!(
        rel(plant.pitch.num().coeffs()[0], -3.544) < 5e-3,
        "{:?}",
        plant.pitch
    );
    assert!(
        rel(plant.pitch.den().coeffs()[2], -11.49) < 5e-3,
        "{:?}",
        plant.pitch
    );
    // P_ψy = +3.544 / (s^2 - 11.49)
    assert!(
        rel(plant.roll.num().coeffs()[0], 3.544) < 5e-3,
        "{:?}",
        plant.roll
    );
    assert!(rel(plant.roll.den().coeffs()[2], -11.49) < 5e-3);
    // P_ψz = 26.5 / s^2
    assert!(
        rel(plant.yaw.num().coeffs()[0], 26.5) < 5e-3,
        "{:?}",
        plant.yaw
    );
    assert_eq!(plant.yaw.den().coeffs(), &[1.0, 0.0, 0.0]);
    // P_ψy→xS = (-0.8485 s^2 + 4.029) / s^2
    let num = plant.position.num().coeffs();
    assert!(rel(num[0], -0.8485) < 5e-3, "{:?}", plant.position);
    assert_eq!(num[1], 0.0);
    assert!(rel(num[2], 4.029) < 5e-3, "{:?}", plant.position);
    // Poles ±3.3894 rad/s (Eq. 4.17) and the RHP zero at 0.34683 Hz (Eq. 4.28).
    let pole = plant
        .pitch
        .poles()
        .iter()
        .map(|p| p.re)
        .fold(f64::MIN, f64::max);
    assert!(rel(pole, 3.3894) < 5e-3, "{pole}");
    let zero_hz = plant
        .position
        .zeros()
        .iter()
        .map(|z| z.re)
        .fold(f64::MIN, f64::max)
        / (2.0 * std::f64::consts::PI);
    assert!(rel(zero_hz, 0.34683) < 5e-3, "{zero_hz}");
}

/// The physical model's figures, pinned (they differ from the thesis because
/// its kinematics counts the tilt velocity twice; see docs/thesis-errata.md).
#[test]
fn physical_kinematics_figures() {
    let p = thesis_robot();
    let plant = DecoupledPlant::of(&BallBot::new(p.model, Kinematics::Physical)).unwrap();
    let a = -plant.pitch.den().coeffs()[2];
    let b = plant.pitch.num().coeffs()[0];
    assert!(rel(a, 25.62) < 2e-3, "{a}");
    assert!(rel(b, -4.660) < 2e-3, "{b}");
    // Yaw does not depend on the kinematics.
    assert!(rel(plant.yaw.num().coeffs()[0], 26.5) < 5e-3);
    let num = plant.position.num().coeffs();
    assert!(rel(num[0], -0.5130) < 2e-3, "{:?}", plant.position);
    assert!(rel(num[2], 6.834) < 2e-3, "{:?}", plant.position);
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

/// Eq. 2.26: A = [.. -75.5784 ..; .. 34.1594 ..], B = [25.6412, -6.4570].
const EQ_2_26: [f64; 4] = [-75.5784, 34.1594, 25.6412, -6.4570];

fn eq_2_26_errors(p: PlanarParams) -> [f64; 4] {
    let (a, b) = VerticalPlane { p }.linearize();
    [
        rel(a[(2, 1)], EQ_2_26[0]),
        rel(a[(3, 1)], EQ_2_26[1]),
        rel(b[2], EQ_2_26[2]),
        rel(b[3], EQ_2_26[3]),
    ]
}

#[test]
fn planar_model_reproduces_eq_2_26_with_the_fitting_parameters() {
    for e in eq_2_26_errors(eq_2_26_fit()) {
        assert!(e < 5e-3, "{e}");
    }
    // The structure of Eq. 2.26: positions do not feed back except through ψ.
    let (a, _) = VerticalPlane { p: eq_2_26_fit() }.linearize();
    assert_eq!(a[(2, 0)], 0.0);
    assert_eq!(a[(3, 0)], 0.0);
}

#[test]
fn table_a1_2d_values_do_not_reproduce_eq_2_26() {
    // m_B = 7.135 kg, l = 0.405 m, I_B' = 2.40 kg m^2, m_W = 0.995 kg, I_S = 0.0265.
    let printed = PlanarParams {
        m_b: 7.135,
        l: 0.405,
        i_b_prime: 2.40,
        ..eq_2_26_fit()
    };
    let worst = eq_2_26_errors(printed).into_iter().fold(0.0, f64::max);
    assert!(
        worst > 0.05,
        "Table A.1 now reproduces Eq. 2.26? worst error {worst}"
    );
}

#[test]
fn xy_plane_has_the_form_of_eq_2_37() {
    let p = thesis_robot().yaw_plane();
    let yaw = YawPlane { p };
    let (a, b) = yaw.linearize();
    assert_eq!(a, nalgebra::Matrix2::new(0.0, 1.0, 0.0, 0.0));
    assert_eq!(b[0], 0.0);
    // Eq. 2.37 with the numerator -r_S r_W u (as printed, -r_S u, it is
    // dimensionally inconsistent): ψ̈z = -r_S r_W u / (I_Bxy r_W² + m_W r_W² (r_S + r_W)² + I_Wxy r_S²).
    let den = p.i_b_xy * p.r_w.powi(2)
        + p.m_w * p.r_w.powi(2) * (p.r_s + p.r_w).powi(2)
        + p.i_w_xy * p.r_s.powi(2);
    assert!(rel(b[1], -p.r_s * p.r_w / den) < 1e-12);
    assert!(b[1] < 0.0);
    // With Table A.1's values this is about -24.5 rad/s^2 per N m, not the printed -22.2295.
    assert!(rel(b[1], -24.53) < 2e-3, "{}", b[1]);
}
