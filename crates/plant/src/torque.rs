//! Torques between the real wheels and the virtual wheels (Sec. 2.6) and the
//! decoupling matrix of Sec. 4.3.3.
//!
//! Derived from Eq. 2.41-2.49 rather than copied from the printed Eq. 2.50
//! and 2.51, which carry typos (see `docs/thesis-errata.md`): the torque that
//! wheel i exerts on the body is (r_S τ_i / r_W)·[cos α cos β_i, cos α sin β_i,
//! −sin α] (Eq. 2.46), and the virtual wheels' torques are (r_S / r_W)·[τ_x,
//! τ_y, −τ_z] (Eq. 2.49). Equating the sums gives
//! τ_x = cos α Σ cos β_i τ_i, τ_y = cos α Σ sin β_i τ_i, τ_z = sin α Σ τ_i.

use nalgebra::Matrix3;
use std::f64::consts::PI;

/// Azimuths of the three wheels, β, β + 2π/3, β − 2π/3 \[rad\].
pub fn wheel_azimuths_rad(beta_rad: f64) -> [f64; 3] {
    [
        beta_rad,
        beta_rad + 2.0 * PI / 3.0,
        beta_rad - 2.0 * PI / 3.0,
    ]
}

/// The wheels' axes d_i = r_Wi × u_Wi in the body frame \[m\] (Eq. 3.21-3.23):
/// contact points r_Wi = r_S [sin α cos β_i, sin α sin β_i, cos α] and rim
/// directions u_Wi = [−sin β_i, cos β_i, 0]. A wheel's rate relative to the
/// body is φ̇_i = (ω_S − ω_B)·(R d_i) / r_W.
pub fn wheel_axes_body(r_s_m: f64, alpha_rad: f64, beta_rad: f64) -> [nalgebra::Vector3<f64>; 3] {
    let (sa, ca) = alpha_rad.sin_cos();
    wheel_azimuths_rad(beta_rad).map(|b| {
        let (sb, cb) = b.sin_cos();
        let r = nalgebra::Vector3::new(sa * cb, sa * sb, ca) * r_s_m;
        r.cross(&nalgebra::Vector3::new(-sb, cb, 0.0))
    })
}

/// Eq. 2.51 (corrected): virtual torques (τ_x, τ_y, τ_z) from the wheel
/// torques (τ_1, τ_2, τ_3), with τ_z clockwise as in the 2D model.
pub fn virtual_from_wheel(alpha_rad: f64, beta_rad: f64) -> Matrix3<f64> {
    let b = wheel_azimuths_rad(beta_rad);
    let (sa, ca) = alpha_rad.sin_cos();
    Matrix3::new(
        ca * b[0].cos(),
        ca * b[1].cos(),
        ca * b[2].cos(),
        ca * b[0].sin(),
        ca * b[1].sin(),
        ca * b[2].sin(),
        sa,
        sa,
        sa,
    )
}

/// Eq. 2.50 (corrected): wheel torques from the virtual torques, the exact
/// inverse of [`virtual_from_wheel`]: τ_i = 2/(3 cos α)(cos β_i τ_x + sin β_i τ_y) + τ_z/(3 sin α).
pub fn wheel_from_virtual(alpha_rad: f64, beta_rad: f64) -> Matrix3<f64> {
    let b = wheel_azimuths_rad(beta_rad);
    let (sa, ca) = alpha_rad.sin_cos();
    let row = |bi: f64| {
        [
            2.0 * bi.cos() / (3.0 * ca),
            2.0 * bi.sin() / (3.0 * ca),
            1.0 / (3.0 * sa),
        ]
    };
    let (r1, r2, r3) = (row(b[0]), row(b[1]), row(b[2]));
    Matrix3::new(
        r1[0], r1[1], r1[2], r2[0], r2[1], r2[2], r3[0], r3[1], r3[2],
    )
}

/// The decoupling matrix M of Eq. 4.8 for the 3D model: Eq. 2.50 with the
/// sign of τ_z flipped (counter-clockwise in the 3D model), so that
/// `[τ1, τ2, τ3] = M · [τx, τy, τz]`.
pub fn decoupling_matrix(alpha_rad: f64, beta_rad: f64) -> Matrix3<f64> {
    let mut m = wheel_from_virtual(alpha_rad, beta_rad);
    for i in 0..3 {
        m[(i, 2)] = -m[(i, 2)];
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq_2_50_and_2_51_are_inverses_for_any_geometry() {
        for &(a, b) in &[
            (45.0f64, 0.0f64),
            (30.0, 17.0),
            (80.0, -100.0),
            (5.0, 200.0),
        ] {
            let (a, b) = (a.to_radians(), b.to_radians());
            let p = wheel_from_virtual(a, b) * virtual_from_wheel(a, b);
            let q = virtual_from_wheel(a, b) * wheel_from_virtual(a, b);
            assert!((p - Matrix3::identity()).norm() < 1e-12);
            assert!((q - Matrix3::identity()).norm() < 1e-12);
        }
    }

    #[test]
    fn eq_4_8_at_45_degrees() {
        let m = decoupling_matrix(45f64.to_radians(), 0.0);
        let s2 = 2f64.sqrt() / 3.0;
        let s6 = 6f64.sqrt() / 3.0;
        let expected = Matrix3::new(2.0 * s2, 0.0, -s2, -s2, s6, -s2, -s2, -s6, -s2);
        assert!((m - expected).norm() < 1e-12, "{m}");
        // M is Eq. 2.50 with the τz column negated.
        let w = wheel_from_virtual(45f64.to_radians(), 0.0);
        for i in 0..3 {
            assert_eq!(m[(i, 0)], w[(i, 0)]);
            assert_eq!(m[(i, 1)], w[(i, 1)]);
            assert_eq!(m[(i, 2)], -w[(i, 2)]);
        }
    }

    #[test]
    fn printed_eq_2_50_rows_are_wrong_where_the_errata_says() {
        // Printed row 2, column 2: -(sin β + √3 cos β)/(3 cos α); at β = 0 that is
        // -1/(√3 cos α), but the inverse of Eq. 2.51 needs +1/(√3 cos α).
        let a = 45f64.to_radians();
        let w = wheel_from_virtual(a, 0.0);
        let printed_r2c2 = -(0.0 + 3f64.sqrt() * 1.0) / (3.0 * a.cos());
        assert!((w[(1, 1)] + printed_r2c2).abs() < 1e-12);
        // Printed row 3 repeats row 2; the true row 3 differs from row 2.
        assert!((w.row(1) - w.row(2)).norm() > 1.0);
    }
}
