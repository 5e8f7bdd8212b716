//! The velocity-product terms of the thesis's model as Sec. 3.6 forms them:
//! Lagrange's equations of the kinetic energy T(q, q̇) = ½ q̇ᵀ M(q) q̇ built
//! from the printed kinematics (Eq. 3.17-3.18) and the wheel rates
//! substituted into the wheels' energy (Eq. 3.24, 3.40).
//!
//! Each body k of the model moves with velocities v_k = J_k(q) q̇. Lagrange's
//! equations of T = ½ Σ v_kᵀ M_k v_k are
//!
//! M q̈ + Σ J_kᵀ M_k J̇_k q̇ + Σ (J̇_kᵀ − (∂(J_k q̇)/∂q)ᵀ) M_k v_k = Q,
//!
//! and projected Newton-Euler (Kane's method, what [`crate::BallBot`] forms)
//! is the same without the last sum. The last sum vanishes for every map that
//! is the derivative of a position (J = ∂r/∂q makes ∂(J q̇)/∂q = J̇) and for the
//! body's rotation (Lagrange's equations of a rigid body's true kinetic energy
//! are Euler's). It survives for two maps of the thesis's model:
//!
//! * the body's centre-of-mass map: the doubled tilt velocity of Eq. 3.18 is
//!   an extra part E(q) (columns ψx, ψy: −l a_x × n and l a_y × b), not the
//!   derivative of any position (erratum E1);
//! * the wheel rates φ̇ = J_φ(q) q̇ of Eq. 3.24, a non-integrable constraint
//!   (erratum E4).
//!
//! [`lagrange_minus_kane`] returns that sum, written out analytically with the
//! partial derivatives of the frame axes: ∂/∂ψz turns every axis about e_z;
//! ∂/∂ψy turns a_x, b and n about a_y; ∂/∂ψx turns only n, about −a_x.
//! `tests/thesis_lagrange.rs` of this crate checks the resulting
//! accelerations against Lagrange's equations built independently from the
//! printed homogeneous matrices and twists, with the Coriolis terms from
//! numerical derivatives of M(q) (Christoffel symbols).

use crate::kinematics::Frames;
use nalgebra::{SMatrix, SVector, Vector3};

/// The generalized forces Σ_k (J̇_kᵀ − (∂(J_k q̇)/∂q)ᵀ) M_k v_k of the thesis's
/// body map and of the wheels, at the frames `f`, rates `qd` and body
/// centre-of-mass velocity `v_body` (world, with the thesis's map).
/// `wheel_axes_body` are d_i = r_Wi × u_Wi (body frame), `ball_angular` the
/// ball's angular velocity map. Add it to the Kane form's velocity terms
/// (subtract it from the right-hand side) to get Lagrange's equations.
#[allow(clippy::too_many_arguments)]
pub fn lagrange_minus_kane(
    f: &Frames,
    l_m: f64,
    qd: &SVector<f64, 5>,
    v_body: &Vector3<f64>,
    m_b_kg: f64,
    wheel_axes_body: &[Vector3<f64>; 3],
    ball_angular: &SMatrix<f64, 3, 5>,
    r_w_m: f64,
    i_w_kgm2: f64,
) -> SVector<f64, 5> {
    let ez = Vector3::z();
    let (dpx, dpy, dpz) = (qd[2], qd[3], qd[4]);
    let omega = -f.a_x * dpx + f.a_y * dpy + ez * dpz;
    let w4 = ez * dpz + f.a_y * dpy;
    let da_x = w4.cross(&f.a_x);
    let da_y = (ez * dpz).cross(&f.a_y);
    let dn = omega.cross(&f.n);
    let db = w4.cross(&f.b);
    let mut out = SVector::<f64, 5>::zeros();

    // The body: m_B (Ėᵀ v − (∂(E q̇)/∂q)ᵀ v).
    let extra_x = -f.a_x.cross(&f.n) * l_m;
    let extra_y = f.a_y.cross(&f.b) * l_m;
    let d_extra_x = -(da_x.cross(&f.n) + f.a_x.cross(&dn)) * l_m;
    let d_extra_y = (da_y.cross(&f.b) + f.a_y.cross(&db)) * l_m;
    let e_qd = extra_x * dpx + extra_y * dpy;
    let de_dpsi_x = f.a_x.cross(&f.a_x.cross(&f.n)) * (l_m * dpx);
    let de_dpsi_y = -(f.a_y.cross(&f.a_x).cross(&f.n) + f.a_x.cross(&f.a_y.cross(&f.n)))
        * (l_m * dpx)
        + f.a_y.cross(&f.a_y.cross(&f.b)) * (l_m * dpy);
    let de_dpsi_z = ez.cross(&e_qd);
    out[2] += m_b_kg * (d_extra_x.dot(v_body) - de_dpsi_x.dot(v_body));
    out[3] += m_b_kg * (d_extra_y.dot(v_body) - de_dpsi_y.dot(v_body));
    out[4] += m_b_kg * (-de_dpsi_z.dot(v_body));

    // The wheels: I_w (J̇_φᵀ − (∂(J_φ q̇)/∂q)ᵀ) φ̇.
    let mut body_angular = SMatrix::<f64, 3, 5>::zeros();
    body_angular.set_column(2, &(-f.a_x));
    body_angular.set_column(3, &f.a_y);
    body_angular.set_column(4, &ez);
    let rel_map = ball_angular - body_angular;
    let rel = rel_map * qd;
    // ∂(J_ω q̇)/∂q_j for j = ψx, ψy, ψz.
    let dw_dpsi = [
        Vector3::zeros(),
        -f.a_y.cross(&f.a_x) * dpx,
        ez.cross(&(-f.a_x * dpx + f.a_y * dpy)),
    ];
    let axes = [-f.a_x, f.a_y, ez];
    for d in wheel_axes_body {
        let w = f.world_from_body * d / r_w_m;
        let phid = w.dot(&rel);
        // Row of J̇_φ: (ω × w)ᵀ (A − J_ω) − wᵀ J̇_ω, J̇_ω = [0, 0, −ȧ_x, ȧ_y, 0].
        let wdot = omega.cross(&w);
        let mut jdot_row = (wdot.transpose() * rel_map).transpose();
        jdot_row[2] -= w.dot(&(-da_x));
        jdot_row[3] -= w.dot(&da_y);
        for j in 0..3 {
            let d_rate = axes[j].cross(&w).dot(&rel) - w.dot(&dw_dpsi[j]);
            jdot_row[2 + j] -= d_rate;
        }
        out += jdot_row * (i_w_kgm2 * phid);
    }
    out
}
