//! What a gains file's discrete LQR does on the configured robot: the
//! closed loop `A_d − B_d K` at the loop rate (zero-order hold) must be
//! stable, and the loop broken at the three wheel inputs must keep the
//! requirement's modulus margin (issue 19: a file with every sign flipped,
//! finite and well formed, was flown on its header alone).

use bbr_core::lti::discretize::zoh;
use bbr_plant::{BallBot, LinearModel};
use nalgebra::{Complex, DMatrix, SMatrix};
use std::f64::consts::PI;

/// The least modulus margin taken: min σ(I + L) ≥ 0.5, a gain margin of
/// at least 6 dB and a phase margin of at least 29° in every input
/// direction (requirement 1's 0.5, as `bbr design check` judges the LQR).
pub const MIN_MODULUS_MARGIN: f64 = 0.5;

/// The discrete closed loop's figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoopFigures {
    /// The largest |eigenvalue| of `A_d − B_d K` (stable below 1).
    pub spectral_radius: f64,
    /// The least singular value of `I + K (zI − A_d)⁻¹ B_d` on the unit
    /// circle up to the Nyquist frequency.
    pub modulus_margin: f64,
}

/// Why gains are refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GainsCheckError {
    /// A gain is NaN or infinite.
    #[error("gain K[{row}][{col}] = {value} is not finite")]
    NonFinite {
        /// The row (wheel torque, 0-based).
        row: usize,
        /// The column (state, 0-based).
        col: usize,
        /// The value.
        value: f64,
    },
    /// The model cannot be linearized or discretized.
    #[error("the model cannot be linearized and discretized: {0}")]
    Model(String),
    /// The closed loop is unstable.
    #[error(
        "the closed loop on this robot is unstable (largest |eigenvalue| of A_d - B_d K is {spectral_radius:.4}, must be below 1)"
    )]
    Unstable {
        /// The largest |eigenvalue|.
        spectral_radius: f64,
    },
    /// The closed loop is stable with too little margin.
    #[error(
        "the loop at the wheel inputs has a modulus margin of {modulus_margin:.3}, below the {MIN_MODULUS_MARGIN} required"
    )]
    Margin {
        /// The margin found.
        modulus_margin: f64,
    },
}

/// The figures of the discrete gains `k_d` on `model` at `loop_rate_hz`.
pub fn closed_loop_figures(
    model: &BallBot,
    loop_rate_hz: f64,
    k_d: &SMatrix<f64, 3, 10>,
) -> Result<ClosedLoopFigures, GainsCheckError> {
    if let Some((i, v)) = k_d.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        // Column-major storage: index i is row i % 3, column i / 3.
        return Err(GainsCheckError::NonFinite {
            row: i % 3,
            col: i / 3,
            value: *v,
        });
    }
    let lin = LinearModel::upright(model).map_err(|e| GainsCheckError::Model(e.to_string()))?;
    let a = DMatrix::from_fn(10, 10, |i, j| lin.a[(i, j)]);
    let b = DMatrix::from_fn(10, 3, |i, j| lin.b[(i, j)]);
    let dt_s = 1.0 / loop_rate_hz;
    let (ad, bd) = zoh(&a, &b, dt_s).map_err(|e| GainsCheckError::Model(e.to_string()))?;
    let k = DMatrix::from_fn(3, 10, |i, j| k_d[(i, j)]);
    let a_cl = &ad - &bd * &k;
    let spectral_radius = a_cl
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    let to_c = |x: &DMatrix<f64>| x.map(|v| Complex::new(v, 0.0));
    let (ac, bc, kc) = (to_c(&ad), to_c(&bd), to_c(&k));
    let nyquist_hz = loop_rate_hz / 2.0;
    let mut modulus_margin = f64::INFINITY;
    const POINTS: usize = 400;
    for i in 0..=POINTS {
        let f_hz = 1e-3 * (nyquist_hz / 1e-3).powf(i as f64 / POINTS as f64);
        let z = Complex::from_polar(1.0, 2.0 * PI * f_hz * dt_s);
        let z_minus_a = DMatrix::<Complex<f64>>::identity(10, 10) * z - &ac;
        let Some(x) = z_minus_a.lu().solve(&bc) else {
            // A pole on the unit circle: no margin at all.
            modulus_margin = 0.0;
            continue;
        };
        let i_plus_l = DMatrix::<Complex<f64>>::identity(3, 3) + &kc * x;
        let least = i_plus_l
            .singular_values()
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        modulus_margin = modulus_margin.min(least);
    }
    Ok(ClosedLoopFigures {
        spectral_radius,
        modulus_margin,
    })
}

/// Refuses gains whose closed loop on `model` is unstable or keeps less
/// than [`MIN_MODULUS_MARGIN`]; the figures when they pass.
pub fn check_gains(
    model: &BallBot,
    loop_rate_hz: f64,
    k_d: &SMatrix<f64, 3, 10>,
) -> Result<ClosedLoopFigures, GainsCheckError> {
    let f = closed_loop_figures(model, loop_rate_hz, k_d)?;
    // A NaN figure is refused too: written so that it fails the test.
    if f.spectral_radius.is_nan() || f.spectral_radius >= 1.0 {
        return Err(GainsCheckError::Unstable {
            spectral_radius: f.spectral_radius,
        });
    }
    if f.modulus_margin.is_nan() || f.modulus_margin < MIN_MODULUS_MARGIN {
        return Err(GainsCheckError::Margin {
            modulus_margin: f.modulus_margin,
        });
    }
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use bbr_plant::{Kinematics, RobotConfig, RobotParams};
    use bbr_robot::lqr_design::{LqrConfig, design};

    fn robot() -> BallBot {
        let p = RobotParams::from_config(&RobotConfig::thesis()).unwrap();
        BallBot::new(p.model, Kinematics::Physical)
    }

    #[test]
    fn the_designed_gains_pass_and_tampered_ones_are_refused_with_the_reason() {
        let model = robot();
        let g = design(&model, &LqrConfig::default()).unwrap();
        let f = check_gains(&model, 200.0, &g.k_discrete).unwrap();
        assert!(f.spectral_radius < 1.0 && f.modulus_margin >= 0.5, "{f:?}");
        // Pinned from bbr's output (README quotes it): no published figure
        // exists for the discrete loop; the disk-margin check below backs
        // what the number means.
        assert!((f.modulus_margin - 0.834).abs() < 1e-3, "{f:?}");
        // Independent check of stability: 10 s of the discrete closed loop
        // from a 5 deg pitch decays.
        let lin = LinearModel::upright(&model).unwrap();
        let a = DMatrix::from_fn(10, 10, |i, j| lin.a[(i, j)]);
        let b = DMatrix::from_fn(10, 3, |i, j| lin.b[(i, j)]);
        let (ad, bd) = zoh(&a, &b, 0.005).unwrap();
        let k = DMatrix::from_fn(3, 10, |i, j| g.k_discrete[(i, j)]);
        let mut x = nalgebra::DVector::zeros(10);
        x[3] = 5f64.to_radians();
        for _ in 0..2000 {
            x = &ad * &x - &bd * (&k * &x);
        }
        assert!(x.norm() < 1e-3, "{}", x.norm());
        // Every sign flipped: unstable.
        let e = check_gains(&model, 200.0, &(-g.k_discrete)).unwrap_err();
        assert!(matches!(e, GainsCheckError::Unstable { .. }), "{e}");
        assert!(e.to_string().contains("unstable"), "{e}");
        // Four times the gain: still stable (spectral radius 0.995), but
        // the margin drops to 0.34: refused for it.
        let x4 = closed_loop_figures(&model, 200.0, &(g.k_discrete * 4.0)).unwrap();
        assert!(
            x4.spectral_radius < 1.0 && (x4.modulus_margin - 0.336).abs() < 1e-3,
            "{x4:?}"
        );
        let e = check_gains(&model, 200.0, &(g.k_discrete * 4.0)).unwrap_err();
        assert!(matches!(e, GainsCheckError::Margin { .. }), "{e}");
        assert!(e.to_string().contains("below the 0.5 required"), "{e}");
        // The margin means what it says (the disk-margin theorem): a gain
        // scaled anywhere within (1/(1+m), 1/(1-m)) keeps the loop stable;
        // at a tenth and eight times (outside for this m) it is not.
        let m = f.modulus_margin.min(0.99);
        for scale in [1.0 / (1.0 + m) * 1.01, 0.99 / (1.0 - m)] {
            let r = closed_loop_figures(&model, 200.0, &(g.k_discrete * scale)).unwrap();
            assert!(r.spectral_radius < 1.0, "scale {scale}: {r:?}");
        }
        for scale in [0.1, 8.0] {
            let r = closed_loop_figures(&model, 200.0, &(g.k_discrete * scale)).unwrap();
            assert!(r.spectral_radius > 1.0, "scale {scale}: {r:?}");
        }
        // A NaN names its place.
        let mut k = g.k_discrete;
        k[(1, 7)] = f64::NAN;
        assert_eq!(
            check_gains(&model, 200.0, &k).unwrap_err().to_string(),
            "gain K[1][7] = NaN is not finite"
        );
    }
}
