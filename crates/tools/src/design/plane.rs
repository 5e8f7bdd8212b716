//! One vertical plane of the linearized robot, and the loops its
//! controllers close in it: the pieces of the requirement check
//! ([`super::check`]) and of the robustness analysis (`crate::analyze`).
//!
//! In each plane, with the decoupled torque τ: ψ̈ = a ψ + b τ and
//! p̈ = c ψ + d τ (p the ball's position along the plane).

use bbr_core::lti::ss::{ContinuousStateSpace, StateSpaceError};
use bbr_core::lti::tf::TfError;
use bbr_core::{Polynomial, TransferFunction};
use bbr_plant::LinearModel;
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix};

/// The coefficients of one vertical plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// ψ̈ per ψ \[1/s²\].
    pub a: f64,
    /// ψ̈ per τ \[rad/s² per N m\].
    pub b: f64,
    /// p̈ per ψ \[m/s² per rad\].
    pub c: f64,
    /// p̈ per τ \[m/s² per N m\].
    pub d: f64,
}

impl Plane {
    /// The y plane (ψx, y_S; τx) of `lin` with the decoupling `m`.
    pub fn y(lin: &LinearModel, m: &Matrix3<f64>) -> Self {
        let bm = lin.b * m;
        Self {
            a: lin.a[(7, 2)],
            b: bm[(7, 0)],
            c: lin.a[(6, 2)],
            d: bm[(6, 0)],
        }
    }

    /// The x plane (ψy, x_S; τy).
    pub fn x(lin: &LinearModel, m: &Matrix3<f64>) -> Self {
        let bm = lin.b * m;
        Self {
            a: lin.a[(8, 3)],
            b: bm[(8, 1)],
            c: lin.a[(5, 3)],
            d: bm[(5, 1)],
        }
    }

    /// ψ → p: ((d/b) s² + c − d a/b)/s² (Eq. 4.27).
    pub fn tilt_to_position(&self) -> Result<TransferFunction, TfError> {
        tf(
            vec![self.d / self.b, 0.0, self.c - self.d * self.a / self.b],
            vec![1.0, 0.0, 0.0],
        )
    }
}

fn tf(num: Vec<f64>, den: Vec<f64>) -> Result<TransferFunction, TfError> {
    TransferFunction::try_new(Polynomial::new(num), Polynomial::new(den))
}

/// The y-plane loop of a state feedback (virtual-torque gain `k`, rows τx,
/// τy, τz) broken at τx:
/// L = [(k_dψ s + k_ψ) b s² + (k_dy s + k_y)(d s² + c b − d a)] / (s² (s² − a)).
pub fn state_feedback_loop(p: Plane, k: &SMatrix<f64, 3, 10>) -> Result<TransferFunction, TfError> {
    let (k_y, k_psi, k_dy, k_dpsi) = (k[(0, 1)], k[(0, 2)], k[(0, 6)], k[(0, 7)]);
    let tilt = Polynomial::new(vec![k_dpsi * p.b, k_psi * p.b, 0.0, 0.0]);
    let pos = Polynomial::new(vec![k_dy, k_y]).mul(&Polynomial::new(vec![
        p.d,
        0.0,
        p.c * p.b - p.d * p.a,
    ]));
    TransferFunction::try_new(
        tilt.add(&pos),
        Polynomial::new(vec![1.0, 0.0, -p.a, 0.0, 0.0]),
    )
}

/// The thesis's per-coordinate PD loop of the pitch (Sec. 4.3.4):
/// L = (k_ψ + k_dψ s) b/(s² − a).
pub fn pitch_pd_loop(p: Plane, k: &SMatrix<f64, 3, 10>) -> Result<TransferFunction, TfError> {
    tf(vec![k[(0, 7)] * p.b, k[(0, 2)] * p.b], vec![1.0, 0.0, -p.a])
}

/// A plane's SISO cascade closed: ż = A z + b_w w, τ = tau·z + tau_w w, with
/// w a disturbance added to the measured tilt.
#[derive(Debug, Clone, PartialEq)]
pub struct Cascade {
    /// The closed loop's state matrix; the state is the plant's (p, ψ, ṗ, ψ̇),
    /// then the tilt controller's, then the position controller's.
    pub a: DMatrix<f64>,
    /// How the disturbance enters.
    pub b_w: DVector<f64>,
    /// The torque as a row over the state.
    pub tau: DVector<f64>,
    /// The torque per unit disturbance.
    pub tau_w: f64,
}

/// The cascade of `tilt` (on e = ψ_ref − (ψ + w)) inside `position` (on −p,
/// giving ψ_ref), as `bbr_core::control::SisoLaw` closes them.
pub fn cascade(
    p: Plane,
    tilt: &TransferFunction,
    position: &TransferFunction,
) -> Result<Cascade, StateSpaceError> {
    let kt = ContinuousStateSpace::from_tf(tilt)?;
    let kp = ContinuousStateSpace::from_tf(position)?;
    let (nt, np) = (kt.order(), kp.order());
    let n = 4 + nt + np;
    let (it, ip) = (4, 4 + nt);
    // e = E·z − w, τ = T·z − D_t w.
    let mut e = DVector::<f64>::zeros(n);
    for j in 0..np {
        e[ip + j] = kp.c[j];
    }
    e[0] = -kp.d;
    e[1] -= 1.0;
    let mut tau = &e * kt.d;
    for j in 0..nt {
        tau[it + j] += kt.c[j];
    }
    let tau_w = -kt.d;
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut b_w = DVector::<f64>::zeros(n);
    a[(0, 2)] = 1.0;
    a[(1, 3)] = 1.0;
    for j in 0..n {
        a[(2, j)] = p.d * tau[j];
        a[(3, j)] = p.b * tau[j];
    }
    a[(2, 1)] += p.c;
    a[(3, 1)] += p.a;
    b_w[2] = p.d * tau_w;
    b_w[3] = p.b * tau_w;
    for i in 0..nt {
        for j in 0..nt {
            a[(it + i, it + j)] += kt.a[(i, j)];
        }
        for j in 0..n {
            a[(it + i, j)] += kt.b[i] * e[j];
        }
        b_w[it + i] -= kt.b[i];
    }
    for i in 0..np {
        for j in 0..np {
            a[(ip + i, ip + j)] += kp.a[(i, j)];
        }
        a[(ip + i, 0)] -= kp.b[i];
    }
    Ok(Cascade { a, b_w, tau, tau_w })
}
