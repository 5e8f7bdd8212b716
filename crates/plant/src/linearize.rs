//! Exact linearization of the 3D model at the upright equilibrium, and the
//! SISO transfer functions of the decoupled plant (Eq. 4.15-4.16, 4.26-4.27).
//!
//! At q = 0, q̇ = 0, τ = 0 the linearization is analytic: the velocity-product
//! terms are quadratic in q̇ and the input term J_φᵀτ is bilinear, so only the
//! mass matrix and the gravity stiffness survive:
//! `A = [[0, I], [−M(0)⁻¹ ∂²V/∂q², 0]]`, `B = [[0], [M(0)⁻¹ J_φ(0)ᵀ]]`,
//! with ∂²V/∂q² = diag(0, 0, −m_B g l, −m_B g l, 0).

use crate::error::ModelError;
use crate::model3d::{BallBot, Coords, State, Torques};
use crate::rk4::Dynamics;
use crate::torque::decoupling_matrix;
use bbr_core::{Polynomial, TransferFunction};
use nalgebra::{Matrix3, SMatrix};

/// A linear model ẋ = A x + B u of the 3D robot (state order of
/// [`crate::model3d::STATE_NAMES`], inputs τ1..τ3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearModel {
    /// 10×10 state matrix.
    pub a: SMatrix<f64, 10, 10>,
    /// 10×3 input matrix (wheel torques).
    pub b: SMatrix<f64, 10, 3>,
}

impl LinearModel {
    /// The linearization of `model` at the upright equilibrium.
    pub fn upright(model: &BallBot) -> Result<Self, ModelError> {
        let p = model.params();
        let q0 = Coords::zeros();
        let m0 = model.mass_matrix(&q0);
        let chol = m0
            .cholesky()
            .ok_or(ModelError::MassMatrixNotPositiveDefinite)?;
        let mut hess = SMatrix::<f64, 5, 5>::zeros();
        hess[(2, 2)] = -p.m_b * p.g * p.l;
        hess[(3, 3)] = -p.m_b * p.g * p.l;
        let stiffness = -chol.solve(&hess);
        let input = chol.solve(&model.wheel_jacobian(&q0).transpose());
        let mut a = SMatrix::<f64, 10, 10>::zeros();
        let mut b = SMatrix::<f64, 10, 3>::zeros();
        for i in 0..5 {
            a[(i, i + 5)] = 1.0;
        }
        a.fixed_view_mut::<5, 5>(5, 0).copy_from(&stiffness);
        b.fixed_view_mut::<5, 3>(5, 0).copy_from(&input);
        Ok(Self { a, b })
    }

    /// B·M: the input matrix for the decoupled inputs (τx, τy, τz).
    pub fn b_decoupled(&self, m: &Matrix3<f64>) -> SMatrix<f64, 10, 3> {
        self.b * m
    }
}

impl Dynamics<10, 3> for LinearModel {
    fn derivative(&self, x: &State, u: &Torques) -> State {
        self.a * x + self.b * u
    }
}

/// The decoupled plant of Sec. 4.4.1: with τ = M τ̃, the linearized model
/// splits into the y plane (y_S, ψx; τx), the x plane (x_S, ψy; τy) and yaw
/// (ψz; τz).
#[derive(Debug, Clone, PartialEq)]
pub struct DecoupledPlant {
    /// τx → ψx.
    pub pitch: TransferFunction,
    /// τy → ψy.
    pub roll: TransferFunction,
    /// τz → ψz.
    pub yaw: TransferFunction,
    /// ψy → x_S (Eq. 4.27): τy → x_S divided by τy → ψy.
    pub position: TransferFunction,
}

/// Relative tolerance under which an entry counts as zero in the decoupling check.
const DECOUPLING_TOL: f64 = 1e-9;

impl DecoupledPlant {
    /// The SISO plants of a linear model, decoupled with M (Eq. 4.8). Fails if
    /// the model does not decouple.
    pub fn new(lin: &LinearModel, m: &Matrix3<f64>) -> Result<Self, ModelError> {
        let bm = lin.b_decoupled(m);
        // Rows of the accelerations: ẍ 5, ÿ 6, ψ̈x 7, ψ̈y 8, ψ̈z 9; columns of
        // A: positions 0..5. Allowed couplings per plane:
        let allowed_a: [&[usize]; 5] = [&[3], &[2], &[2], &[3], &[]];
        let allowed_b: [usize; 5] = [1, 0, 0, 1, 2];
        let scale_a = lin.a.fixed_view::<5, 5>(5, 0).abs().max().max(1.0);
        let scale_b = bm.fixed_view::<5, 3>(5, 0).abs().max().max(1.0);
        for r in 0..5 {
            for c in 0..5 {
                let v = lin.a[(5 + r, c)];
                if !allowed_a[r].contains(&c) && v.abs() > DECOUPLING_TOL * scale_a {
                    return Err(ModelError::NotDecoupled {
                        matrix: "A",
                        row: 5 + r,
                        col: c,
                        value: v,
                    });
                }
            }
            for c in 0..3 {
                let v = bm[(5 + r, c)];
                if c != allowed_b[r] && v.abs() > DECOUPLING_TOL * scale_b {
                    return Err(ModelError::NotDecoupled {
                        matrix: "B·M",
                        row: 5 + r,
                        col: c,
                        value: v,
                    });
                }
            }
        }
        let second_order = |gain: f64, stiffness: f64| {
            TransferFunction::new(
                Polynomial::new(vec![gain]),
                Polynomial::new(vec![1.0, 0.0, -stiffness]),
            )
        };
        let bad = ModelError::MassMatrixNotPositiveDefinite;
        let pitch = second_order(bm[(7, 0)], lin.a[(7, 2)]).ok_or(bad.clone())?;
        let roll = second_order(bm[(8, 1)], lin.a[(8, 3)]).ok_or(bad.clone())?;
        let yaw = second_order(bm[(9, 2)], 0.0).ok_or(bad.clone())?;
        // ẍ = c ψy + d τy and ψ̈y = a ψy + b τy give X/Ψy = ((d/b) s² + c − d a/b)/s².
        let (a, b) = (lin.a[(8, 3)], bm[(8, 1)]);
        let (c, d) = (lin.a[(5, 3)], bm[(5, 1)]);
        let position = TransferFunction::new(
            Polynomial::new(vec![d / b, 0.0, c - d * a / b]),
            Polynomial::new(vec![1.0, 0.0, 0.0]),
        )
        .ok_or(bad)?;
        Ok(Self {
            pitch,
            roll,
            yaw,
            position,
        })
    }

    /// The decoupled plant of `model`, with its own decoupling matrix.
    pub fn of(model: &BallBot) -> Result<Self, ModelError> {
        let p = model.params();
        let lin = LinearModel::upright(model)?;
        Self::new(&lin, &decoupling_matrix(p.alpha_rad, p.beta_rad))
    }
}
