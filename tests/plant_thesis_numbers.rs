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
    // docs/thesis-errata.md, E15: 4 m/s² needs a lean of 4/k: 57°.
    let lean_deg = (4.0 / num[2]).to_degrees();
    assert!((lean_deg - 57.0).abs() < 0.5, "{lean_deg}");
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
    // docs/thesis-errata.md, E15: 4 m/s² needs a lean of 4/k: 34°.
    let lean_deg = (4.0 / num[2]).to_degrees();
    assert!((lean_deg - 34.0).abs() < 0.5, "{lean_deg}");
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
    // docs/thesis-errata.md: the computed m_W = 0.955 kg (Eq. 2.69) gives that; the
    // m_W = 0.995 kg Table A.1 prints gives -24.25, neither -22.2295.
    assert!((p.m_w - 0.955).abs() < 1e-12, "{}", p.m_w);
    let den_995 = p.i_b_xy * p.r_w.powi(2)
        + 0.995 * p.r_w.powi(2) * (p.r_s + p.r_w).powi(2)
        + p.i_w_xy * p.r_s.powi(2);
    assert!(rel(-p.r_s * p.r_w / den_995, -24.25) < 2e-3);
}

/// docs/thesis-errata.md (Table A.1 and Eq. 3.32-3.35): I_B,x = 0.876 kg m²
/// is I_B' (computed for the cuboid model) less m_B l² with the measured
/// l = 0.405 m; with the cuboid model's own centre of mass (Eq. 3.35,
/// 0.433 m) it would be about 0.64 kg m².
#[test]
fn table_a1_s_i_b_x_mixes_the_measured_l_with_the_cuboid_inertia() {
    let p = thesis_robot();
    assert_eq!(p.model.l, 0.405);
    assert!(rel(p.model.i_b_x, 0.876) < 2e-3, "{}", p.model.i_b_x);
    assert!((p.l_eq_3_35 - 0.433).abs() < 5e-4, "{}", p.l_eq_3_35);
    let consistent = p.i_b_prime_x - p.model.m_b * p.l_eq_3_35.powi(2);
    assert!(rel(consistent, 0.642) < 5e-3, "{consistent}");
}

/// README's models table, to the digits it prints: the transfer functions
/// of both kinematics and the RHP zero of ψy → x_S.
#[test]
fn readme_s_models_table_to_its_printed_digits() {
    let p = thesis_robot();
    let rhp_zero_hz = |plant: &DecoupledPlant| {
        plant
            .position
            .zeros()
            .iter()
            .map(|z| z.re)
            .fold(f64::MIN, f64::max)
            / (2.0 * std::f64::consts::PI)
    };
    let mut k_lf = Vec::new();
    for (kin, want) in [
        (
            Kinematics::Thesis,
            ["-3.545", "-11.49", "26.51", "-0.8485", "4.028", "0.347"],
        ),
        (
            Kinematics::Physical,
            ["-4.659", "-25.62", "26.51", "-0.5130", "6.834", "0.581"],
        ),
    ] {
        let plant = DecoupledPlant::of(&BallBot::new(p.model, kin)).unwrap();
        let pitch_num = plant.pitch.num().coeffs()[0];
        let pitch_den = plant.pitch.den().coeffs()[2];
        let yaw = plant.yaw.num().coeffs()[0];
        let pos = plant.position.num().coeffs();
        let got = [
            format!("{pitch_num:.3}"),
            format!("{pitch_den:.2}"),
            format!("{yaw:.2}"),
            format!("{:.4}", pos[0]),
            format!("{:.3}", pos[2]),
            format!("{:.3}", rhp_zero_hz(&plant)),
        ];
        assert_eq!(got, want, "{kin:?}");
        k_lf.push(pos[2]);
    }
    // README, the simulator: the thesis's kinematics needs 70% more lean
    // per acceleration than the physical model (errata E15, E27).
    assert_eq!(format!("{:.0}", (k_lf[1] / k_lf[0] - 1.0) * 100.0), "70");
}
