//! The body's velocity maps of the 3D model (Sec. 3.3-3.4), in the two
//! kinematics bbr supports.
//!
//! Conventions (Sec. 3.3, fixed so that the signs of Eq. 4.16 hold):
//! `world_from_body = Rz(ψz) · Ry(ψy) · Rx(−ψx)`; +ψy tilts the body towards
//! +x, +ψx (clockwise about x) tilts it towards +y; the body's centre of mass
//! is at the ball's centre plus `world_from_body · [0, 0, l]`.
//!
//! * [`Kinematics::Physical`]: that centre of mass differentiated directly,
//!   v_B = [ẋ_S, ẏ_S, 0] + ω_B × (l n), n = world_from_body · e_z.
//! * [`Kinematics::Thesis`]: the printed Eq. 3.17-3.18. Its twists T_4^{3,3}
//!   and T_5^{4,4} carry a linear part ω × R·[0, 0, l], the velocity of the
//!   centre of mass, which the adjoint of Eq. 3.17 already produces from the
//!   rotation about the ball's centre; the tilt contributions to v_B are
//!   therefore counted twice. This reproduces the thesis's Eq. 4.16 and 4.26.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

/// Which velocity map the 3D model uses for the body's centre of mass; in
/// configs, `kinematics = "physical"` or `"thesis"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kinematics {
    /// Physically consistent (default).
    #[default]
    Physical,
    /// As printed in the thesis (Eq. 3.17-3.18), for reproducing its numbers.
    Thesis,
}

impl Kinematics {
    /// The name used in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Kinematics::Physical => "physical",
            Kinematics::Thesis => "thesis",
        }
    }
}

/// The body's orientation at one configuration, with the axes the velocity
/// maps need, all expressed in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frames {
    /// `world_from_body` = Rz(ψz) Ry(ψy) Rx(−ψx).
    pub world_from_body: Matrix3<f64>,
    /// Rz Ry e_x: the axis of the ψx rotation.
    pub a_x: Vector3<f64>,
    /// Rz e_y: the axis of the ψy rotation.
    pub a_y: Vector3<f64>,
    /// Rz Ry e_z: frame 4's z axis.
    pub b: Vector3<f64>,
    /// world_from_body e_z: the body's axis (ball centre to centre of mass).
    pub n: Vector3<f64>,
}

impl Frames {
    /// The frames at body angles (ψx, ψy, ψz) \[rad\].
    pub fn new(psi_x: f64, psi_y: f64, psi_z: f64) -> Self {
        let (sx, cx) = psi_x.sin_cos();
        let (sy, cy) = psi_y.sin_cos();
        let (sz, cz) = psi_z.sin_cos();
        let rz = Matrix3::new(cz, -sz, 0.0, sz, cz, 0.0, 0.0, 0.0, 1.0);
        let ry = Matrix3::new(cy, 0.0, sy, 0.0, 1.0, 0.0, -sy, 0.0, cy);
        let rx_neg = Matrix3::new(1.0, 0.0, 0.0, 0.0, cx, sx, 0.0, -sx, cx);
        let world_from_body = rz * ry * rx_neg;
        Self {
            world_from_body,
            a_x: Vector3::new(cz * cy, sz * cy, -sy),
            a_y: Vector3::new(-sz, cz, 0.0),
            b: Vector3::new(cz * sy, sz * sy, cy),
            n: world_from_body.column(2).into_owned(),
        }
    }
}

/// The body's velocity maps at one configuration: ω_B = `angular` q̇ and
/// v_B (centre of mass) = `linear` q̇, with q = [x_S, y_S, ψx, ψy, ψz].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyJacobians {
    /// Angular velocity map \[rad/s per unit q̇\].
    pub angular: SMatrix<f64, 3, 5>,
    /// Centre-of-mass velocity map \[m/s per unit q̇\].
    pub linear: SMatrix<f64, 3, 5>,
}

/// The body's velocity maps.
pub fn body_jacobians(kin: Kinematics, f: &Frames, l_m: f64) -> BodyJacobians {
    let ez = Vector3::z();
    let mut angular = SMatrix::<f64, 3, 5>::zeros();
    angular.set_column(2, &(-f.a_x));
    angular.set_column(3, &f.a_y);
    angular.set_column(4, &ez);
    let mut linear = SMatrix::<f64, 3, 5>::zeros();
    linear.set_column(0, &Vector3::x());
    linear.set_column(1, &Vector3::y());
    for j in 2..5 {
        let w = angular.column(j).into_owned();
        linear.set_column(j, &(w.cross(&f.n) * l_m));
    }
    if kin == Kinematics::Thesis {
        // The extra linear parts of T_5^{4,4} and T_4^{3,3} (Eq. 3.18), mapped
        // to the world frame by R_4^I and R_3^I.
        let extra_x = (-f.a_x).cross(&f.n) * l_m;
        let extra_y = f.a_y.cross(&f.b) * l_m;
        let cx = linear.column(2) + extra_x;
        let cy = linear.column(3) + extra_y;
        linear.set_column(2, &cx);
        linear.set_column(3, &cy);
    }
    BodyJacobians { angular, linear }
}

/// The velocity-product accelerations of the body (J̇ q̇, the accelerations
/// when q̈ = 0): `(angular, linear)` in the world frame.
pub fn body_bias(
    kin: Kinematics,
    f: &Frames,
    l_m: f64,
    qd: &SVector<f64, 5>,
) -> (Vector3<f64>, Vector3<f64>) {
    let ez = Vector3::z();
    let (dpx, dpy, dpz) = (qd[2], qd[3], qd[4]);
    let omega = -f.a_x * dpx + f.a_y * dpy + ez * dpz;
    // Frame 4 turns with ψ̇z about z and ψ̇y about a_y; frame 3 with ψ̇z only.
    let w4 = ez * dpz + f.a_y * dpy;
    let da_x = w4.cross(&f.a_x);
    let da_y = (ez * dpz).cross(&f.a_y);
    let dn = omega.cross(&f.n);
    let alpha0 = -da_x * dpx + da_y * dpy;
    let ln = f.n * l_m;
    let mut lin = alpha0.cross(&ln) + omega.cross(&omega.cross(&ln));
    if kin == Kinematics::Thesis {
        let db = w4.cross(&f.b);
        let d_extra_x = -(da_x.cross(&f.n) + f.a_x.cross(&dn));
        let d_extra_y = da_y.cross(&f.b) + f.a_y.cross(&db);
        lin += (d_extra_x * dpx + d_extra_y * dpy) * l_m;
    }
    (alpha0, lin)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ω_B and v_B of the physical kinematics are the time derivatives of
    /// the orientation and of the centre of mass (checked by central
    /// differences along a motion), and the bias terms are the derivatives
    /// of J(q(t)) q̇ along it.
    #[test]
    fn physical_maps_are_derivatives_of_the_pose() {
        let q = SVector::<f64, 5>::new(0.3, -0.2, 0.4, -0.25, 1.1);
        let qd = SVector::<f64, 5>::new(0.7, -0.4, 1.3, -0.9, 2.0);
        let l = 0.405;
        let pose = |t: f64| {
            let qt = q + qd * t;
            let f = Frames::new(qt[2], qt[3], qt[4]);
            (f.world_from_body, Vector3::new(qt[0], qt[1], 0.0) + f.n * l)
        };
        let h = 1e-6;
        let (rp, pp) = pose(h);
        let (rm, pm) = pose(-h);
        let f0 = Frames::new(q[2], q[3], q[4]);
        let j = body_jacobians(Kinematics::Physical, &f0, l);
        let v_fd = (pp - pm) / (2.0 * h);
        assert!((v_fd - j.linear * qd).norm() < 1e-8);
        let rdot = (rp - rm) / (2.0 * h);
        let skew = rdot * f0.world_from_body.transpose();
        let w_fd = Vector3::new(skew[(2, 1)], skew[(0, 2)], skew[(1, 0)]);
        assert!((w_fd - j.angular * qd).norm() < 1e-8);
        for kin in [Kinematics::Physical, Kinematics::Thesis] {
            let jac = |t: f64| {
                let qt = q + qd * t;
                body_jacobians(kin, &Frames::new(qt[2], qt[3], qt[4]), l)
            };
            let (jp, jm) = (jac(h), jac(-h));
            let (alpha0, a0) = body_bias(kin, &f0, l, &qd);
            let alpha_fd = (jp.angular - jm.angular) * qd / (2.0 * h);
            let a_fd = (jp.linear - jm.linear) * qd / (2.0 * h);
            assert!((alpha_fd - alpha0).norm() < 1e-7, "{kin:?}");
            assert!((a_fd - a0).norm() < 1e-7, "{kin:?}");
        }
    }

    #[test]
    fn thesis_kinematics_doubles_the_tilt_velocity_at_upright() {
        let f = Frames::new(0.0, 0.0, 0.0);
        let l = 0.405;
        let p = body_jacobians(Kinematics::Physical, &f, l);
        let t = body_jacobians(Kinematics::Thesis, &f, l);
        assert!((p.linear.column(2) - Vector3::new(0.0, l, 0.0)).norm() < 1e-15);
        assert!((t.linear.column(2) - Vector3::new(0.0, 2.0 * l, 0.0)).norm() < 1e-15);
        assert!((p.linear.column(3) - Vector3::new(l, 0.0, 0.0)).norm() < 1e-15);
        assert!((t.linear.column(3) - Vector3::new(2.0 * l, 0.0, 0.0)).norm() < 1e-15);
    }
}
