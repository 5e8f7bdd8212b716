//! The planar models of chapter 2: the yz (and, identically, xz) plane of
//! Sec. 2.4 and the xy plane of Sec. 2.5, nonlinear and linearized.

use crate::params::{ModelParams, RobotParams};
use crate::rk4::Dynamics;
use nalgebra::{Matrix2, Matrix4, SVector, Vector2, Vector4};

/// Parameters of the vertical-plane model (Table 2.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarParams {
    /// Mass of the ball m_S \[kg\].
    pub m_s: f64,
    /// Radius of the ball r_S \[m\].
    pub r_s: f64,
    /// Ball inertia I_S \[kg m²\].
    pub i_s: f64,
    /// Mass of the virtual actuating wheel m_W \[kg\].
    pub m_w: f64,
    /// Radius of the virtual actuating wheel r_W \[m\].
    pub r_w: f64,
    /// Inertia of the virtual actuating wheel I_W \[kg m²\].
    pub i_w: f64,
    /// Mass of the body m_B \[kg\].
    pub m_b: f64,
    /// Ball centre to body centre of mass l \[m\].
    pub l: f64,
    /// Body inertia about the ball's centre I_B' = I_B + m_B l² \[kg m²\].
    pub i_b_prime: f64,
    /// Gravity g \[m/s²\].
    pub g: f64,
}

impl PlanarParams {
    /// The 3D model's parameters mapped onto the planar model: the 3D model
    /// lumps the wheels' mass into the body (m_W = 0), its body inertia is
    /// taken about the ball's centre (I_B' = I_B,x + m_B l²), and the three
    /// real wheels act as one virtual wheel of inertia 3/2 cos²α I_w (Eq. 2.67).
    pub fn from_model(p: &ModelParams) -> Self {
        Self {
            m_s: p.m_s,
            r_s: p.r_s,
            i_s: p.i_s,
            m_w: 0.0,
            r_w: p.r_w,
            i_w: 1.5 * p.alpha_rad.cos().powi(2) * p.i_w,
            m_b: p.m_b,
            l: p.l,
            i_b_prime: p.i_b_x + p.m_b * p.l * p.l,
            g: p.g,
        }
    }

    /// λ = m_W (r_S + r_W) + m_B l (Sec. 2.4.4).
    pub fn lambda(&self) -> f64 {
        self.m_w * (self.r_s + self.r_w) + self.m_b * self.l
    }

    /// The mass matrix M(q) of Eq. 2.16 at pitch `psi_rad`. (The printed
    /// r_tot = r_S + r_B is r_S + r_W: the wheel's centre, Eq. 2.2.)
    pub fn mass_matrix(&self, psi_rad: f64) -> Matrix2<f64> {
        let rho2 = (self.r_s / self.r_w).powi(2);
        let r_tot = self.r_s + self.r_w;
        let m_tot = self.m_s + self.m_w + self.m_b;
        let m11 = self.i_s + self.r_s * self.r_s * m_tot + rho2 * self.i_w;
        let m12 = self.r_s * self.lambda() * psi_rad.cos() - rho2 * self.i_w;
        let m22 = r_tot * r_tot * self.m_w + rho2 * self.i_w + self.i_b_prime;
        Matrix2::new(m11, m12, m12, m22)
    }

    /// J^T of Eq. 2.13: generalized torques on (θ, ψ) per unit τ_x.
    pub fn input_map(&self) -> Vector2<f64> {
        let rho = self.r_s / self.r_w;
        Vector2::new(rho, -rho)
    }
}

/// The yz-plane model, Eq. 2.15-2.18. State `[θ_x, ψ_x, θ̇_x, ψ̇_x]` (rad,
/// rad/s), input τ_x \[N m\] of the virtual wheel. The xz plane is the same
/// model with (θ_y, ψ_y, τ_y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerticalPlane {
    /// The parameters.
    pub p: PlanarParams,
}

impl VerticalPlane {
    /// q̈ from Eq. 2.15: M q̈ = τ_ext − C q̇ − G.
    pub fn accelerations(&self, x: &Vector4<f64>, tau_x_nm: f64) -> Vector2<f64> {
        let p = &self.p;
        let (psi, dpsi) = (x[1], x[3]);
        let m = p.mass_matrix(psi);
        let lambda = p.lambda();
        // C q̇ (Eq. 2.17) and G (Eq. 2.18).
        let c_qd = Vector2::new(-p.r_s * lambda * dpsi * dpsi * psi.sin(), 0.0);
        let g = Vector2::new(0.0, -lambda * p.g * psi.sin());
        let rhs = p.input_map() * tau_x_nm - c_qd - g;
        solve2(&m, &rhs)
    }

    /// The linearization at the upright equilibrium (Eq. 2.22-2.25).
    pub fn linearize(&self) -> (Matrix4<f64>, Vector4<f64>) {
        let p = &self.p;
        let m0 = p.mass_matrix(0.0);
        let stiff = solve2(&m0, &Vector2::new(0.0, p.lambda() * p.g));
        let b = solve2(&m0, &p.input_map());
        let mut a = Matrix4::zeros();
        a[(0, 2)] = 1.0;
        a[(1, 3)] = 1.0;
        a[(2, 1)] = stiff[0];
        a[(3, 1)] = stiff[1];
        (a, Vector4::new(0.0, 0.0, b[0], b[1]))
    }

    /// Kinetic plus potential energy (Eq. 2.5-2.11) \[J\].
    pub fn energy(&self, x: &Vector4<f64>) -> f64 {
        let p = &self.p;
        let qd = Vector2::new(x[2], x[3]);
        let t = 0.5 * qd.dot(&(p.mass_matrix(x[1]) * qd));
        t + p.lambda() * p.g * x[1].cos()
    }
}

impl Dynamics<4, 1> for VerticalPlane {
    fn derivative(&self, x: &Vector4<f64>, u: &SVector<f64, 1>) -> Vector4<f64> {
        let qdd = self.accelerations(x, u[0]);
        Vector4::new(x[2], x[3], qdd[0], qdd[1])
    }
}

/// Parameters of the xy-plane model (Sec. 2.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YawPlaneParams {
    /// Body inertia about z, I_B,xy \[kg m²\].
    pub i_b_xy: f64,
    /// Mass of the virtual wheel m_W \[kg\].
    pub m_w: f64,
    /// Radius of the ball r_S \[m\].
    pub r_s: f64,
    /// Radius of the virtual wheel r_W \[m\].
    pub r_w: f64,
    /// Virtual wheel inertia in the xy plane I_W,xy \[kg m²\].
    pub i_w_xy: f64,
}

/// The xy-plane model, Eq. 2.34-2.37: state `[ψ_z, ψ̇_z]`, input τ_z
/// (clockwise, as in the 2D model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YawPlane {
    /// The parameters.
    pub p: YawPlaneParams,
}

impl YawPlane {
    /// M(q_xy) of Eq. 2.35 \[kg m²\].
    pub fn inertia(&self) -> f64 {
        let p = &self.p;
        p.i_b_xy + p.m_w * (p.r_s + p.r_w).powi(2) + (p.r_s / p.r_w).powi(2) * p.i_w_xy
    }

    /// ψ̈_z per unit τ_z, Eq. 2.37 written consistently: −(r_S/r_W)/M(q_xy)
    /// (the printed Eq. 2.37 lacks a factor r_W in its numerator).
    pub fn gain(&self) -> f64 {
        -(self.p.r_s / self.p.r_w) / self.inertia()
    }

    /// The state-space pair of Eq. 2.38-2.39.
    pub fn linearize(&self) -> (Matrix2<f64>, Vector2<f64>) {
        (
            Matrix2::new(0.0, 1.0, 0.0, 0.0),
            Vector2::new(0.0, self.gain()),
        )
    }
}

impl Dynamics<2, 1> for YawPlane {
    fn derivative(&self, x: &Vector2<f64>, u: &SVector<f64, 1>) -> Vector2<f64> {
        Vector2::new(x[1], self.gain() * u[0])
    }
}

fn solve2(m: &Matrix2<f64>, b: &Vector2<f64>) -> Vector2<f64> {
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    Vector2::new(
        (m[(1, 1)] * b[0] - m[(0, 1)] * b[1]) / det,
        (m[(0, 0)] * b[1] - m[(1, 0)] * b[0]) / det,
    )
}

/// The planar models of a robot (here, not in `params`, so that the
/// parameters do not depend on the models made from them).
impl RobotParams {
    /// The parameters of the yz/xz-plane 2D model (Sec. 2.4) for this robot:
    /// the 2D body without the drive, the virtual wheel of Eq. 2.67-2.69.
    pub fn planar(&self) -> PlanarParams {
        PlanarParams {
            m_s: self.model.m_s,
            r_s: self.model.r_s,
            i_s: self.model.i_s,
            m_w: self.m_w,
            r_w: self.model.r_w,
            i_w: self.i_w_virtual,
            m_b: self.m_b_2d,
            l: self.model.l,
            i_b_prime: self.i_b_prime_2d,
            g: self.model.g,
        }
    }

    /// The parameters of the xy-plane 2D model (Sec. 2.5).
    pub fn yaw_plane(&self) -> YawPlaneParams {
        YawPlaneParams {
            i_b_xy: self.i_b_xy_2d,
            m_w: self.m_w,
            r_s: self.model.r_s,
            r_w: self.model.r_w,
            i_w_xy: self.i_w_xy,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rk4::rk4_step;

    /// The parameter set that reproduces Eq. 2.26.
    fn eq_2_26_fit() -> VerticalPlane {
        VerticalPlane {
            p: PlanarParams {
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
            },
        }
    }

    #[test]
    fn energy_is_conserved_by_the_nonlinear_planar_model() {
        let m = eq_2_26_fit();
        let mut x = Vector4::new(0.0, 0.5, 0.0, 0.0);
        let e0 = m.energy(&x);
        for _ in 0..5000 {
            x = rk4_step(&m, &x, &SVector::<f64, 1>::zeros(), 1e-3);
        }
        assert!(((m.energy(&x) - e0) / e0).abs() < 1e-8);
    }

    #[test]
    fn linearization_matches_central_differences() {
        let m = eq_2_26_fit();
        let (a, b) = m.linearize();
        let h = 1e-6;
        for j in 0..4 {
            let mut xp = Vector4::zeros();
            xp[j] = h;
            let col = (m.derivative(&xp, &SVector::<f64, 1>::zeros())
                - m.derivative(&(-xp), &SVector::<f64, 1>::zeros()))
                / (2.0 * h);
            assert!((col - a.column(j)).norm() < 1e-7, "column {j}");
        }
        let u = SVector::<f64, 1>::new(h);
        let col = (m.derivative(&Vector4::zeros(), &u) - m.derivative(&Vector4::zeros(), &(-u)))
            / (2.0 * h);
        assert!((col - b).norm() < 1e-7);
    }
}
