//! The ball's position from the wheel encoders (thesis Sec. 4.5,
//! Eq. 4.37-4.42), corrected for the body's tilt and yaw.
//!
//! # The relation inverted
//!
//! Wheel i (azimuth β_i = β + (0, +2π/3, −2π/3), contact angle α from the top
//! of the ball) turns relative to the body at
//!
//! φ̇_i = (1/r_W)·d_i · w_rel,  d_i = r_Wi × u_Wi = r_S(−cos α cos β_i, −cos α sin β_i, sin α),
//!
//! where w_rel = Rᵀ(ω_S − ω_B) is the ball's angular velocity relative to the
//! body, in body axes, ω_S = (−ẏ_S/r_S, ẋ_S/r_S, 0) (rolling without slip, no
//! spin) and ω_B = −ψ̇x a_x + ψ̇y a_y + ψ̇z e_z. At upright
//! w_rel = (−ẏ_S/r_S + ψ̇x, ẋ_S/r_S − ψ̇y, −ψ̇z). With the decoupling matrix M
//! of Eq. 4.8 (τ_wheels = M τ_xyz) the three rows invert as
//!
//! w_rel = −(r_W/r_S)·Mᵀ·φ̇   (exact, for any α, β: M = T⁻¹·diag(1, 1, −1)
//! with T the torque map of Eq. 2.41-2.49),
//!
//! so the virtual wheel rates of Eq. 4.37, φ̇_xyz = Mᵀ φ̇, are
//! φ̇_x = (ẏ_S − r_S ψ̇x)/r_W, φ̇_y = (−ẋ_S + r_S ψ̇y)/r_W, φ̇_z = (r_S/r_W) ψ̇z.
//!
//! Per tick, [`Odometry::step`] takes the wheel-angle increments Δφ and the
//! attitude at both ends (from an attitude estimator) and integrates
//! Δθ_S = R(ψ_mid)·(−(r_W/r_S) Mᵀ Δφ) + (−Δψx a_x + Δψy a_y + Δψz e_z)
//! (midpoint rule, second order in the tick), then Δx_S = r_S Δθ_S,y,
//! Δy_S = −r_S Δθ_S,x. The z component of Δθ_S is the ball's spin about the
//! vertical, zero for rolling without slip: its running sum
//! ([`OdometryEstimate::ball_spin_rad`]) is a slip/consistency indicator.
//! Incremental integration is required: the wheel relation is not
//! integrable (the position depends on the path, not on the final angles).
//!
//! # Which of Eq. 4.40 and 4.41 is right
//!
//! Near upright and at constant yaw the relation above gives
//! x_S = −r_W φ_y + r_S ψy, y_S = r_W φ_x + r_S ψx (in body-yaw axes): Eq. 4.40,
//! \[x_S; y_S\] = \[\[0, −r_W, 0\], \[r_W, 0, 0\]\]·Mᵀφ, has the right signs (the
//! thesis's own Eq. 4.39 and x_S = r_S θ_y, y_S = −r_S θ_x give it); Eq. 4.41
//! flips them (\[\[0, r_W, 0\], \[−r_W, 0, 0\]\]) and reports the ball moving the
//! opposite way. Eq. 4.41's yaw rotation R_3^2 (Eq. 4.42,
//! \[\[cos ψz, sin ψz\], \[−sin ψz, cos ψz\]\]) is also transposed: body-yaw
//! axes go to the world by Rz(ψz) = \[\[cos ψz, −sin ψz\], \[sin ψz, cos ψz\]\].
//! And rotating the *total* angles by the *current* yaw is right only if
//! the yaw never changed; the increments must be rotated as they happen.
//! The tilt terms r_S ψ, dropped in the thesis as "negligible", are
//! r_S·5° = 10 mm at 5° of tilt. Tests: `thesis_eq_4_40_has_the_right_signs_and_4_41_not`
//! and the trajectory tests below.

use super::{EstimatorError, positive, world_from_body};
use nalgebra::{Matrix3, Vector2, Vector3};
use std::f64::consts::PI;

/// The geometry the odometry needs: radii and the decoupling matrix M.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryGeometry {
    r_s_m: f64,
    r_w_m: f64,
    decoupling: Matrix3<f64>,
    /// w_rel = rel_from_wheel · φ̇.
    rel_from_wheel: Matrix3<f64>,
}

impl OdometryGeometry {
    /// From the ball radius `r_s_m`, the omni-wheel radius `r_w_m` \[m\] and
    /// the decoupling matrix M (τ_wheels = M·\[τx, τy, τz\], Eq. 4.8).
    pub fn new(r_s_m: f64, r_w_m: f64, decoupling: Matrix3<f64>) -> Result<Self, EstimatorError> {
        positive("r_s_m", r_s_m)?;
        positive("r_w_m", r_w_m)?;
        if decoupling.iter().any(|v| !v.is_finite()) {
            return Err(EstimatorError::SingularGeometry(
                "the decoupling matrix has a non-finite entry",
            ));
        }
        let scale = decoupling.norm().max(f64::MIN_POSITIVE);
        let ratio = (decoupling.determinant() / scale.powi(3)).abs();
        if ratio.is_nan() || ratio < 1e-9 {
            return Err(EstimatorError::SingularGeometry(
                "the decoupling matrix is singular",
            ));
        }
        Ok(Self {
            r_s_m,
            r_w_m,
            decoupling,
            rel_from_wheel: -(r_w_m / r_s_m) * decoupling.transpose(),
        })
    }

    /// From the radii and the wheel angles: contact angle `alpha_rad` from the
    /// top of the ball (0 < α < π/2) and azimuth `beta_rad` of wheel 1. The
    /// wheel relation d_i (module docs) is inverted numerically, and M is
    /// derived from it.
    pub fn from_angles(
        r_s_m: f64,
        r_w_m: f64,
        alpha_rad: f64,
        beta_rad: f64,
    ) -> Result<Self, EstimatorError> {
        positive("r_s_m", r_s_m)?;
        positive("r_w_m", r_w_m)?;
        if !(alpha_rad.is_finite() && alpha_rad > 0.0 && alpha_rad < PI / 2.0) {
            return Err(EstimatorError::OutOfRange {
                name: "alpha_rad",
                value: alpha_rad,
                min: 0.0,
                max: PI / 2.0,
            });
        }
        super::finite("beta_rad", beta_rad)?;
        let wheel_from_rel = wheel_from_rel(r_s_m, r_w_m, alpha_rad, beta_rad);
        let rel_from_wheel =
            wheel_from_rel
                .try_inverse()
                .ok_or(EstimatorError::SingularGeometry(
                    "the wheel axes are linearly dependent",
                ))?;
        Ok(Self {
            r_s_m,
            r_w_m,
            decoupling: -(r_s_m / r_w_m) * rel_from_wheel.transpose(),
            rel_from_wheel,
        })
    }

    /// The ball radius \[m\].
    pub fn r_s_m(&self) -> f64 {
        self.r_s_m
    }

    /// The omni-wheel radius \[m\].
    pub fn r_w_m(&self) -> f64 {
        self.r_w_m
    }

    /// The decoupling matrix M.
    pub fn decoupling(&self) -> &Matrix3<f64> {
        &self.decoupling
    }

    /// The ball's angular velocity relative to the body, in body axes
    /// \[rad/s\], from the wheel rates `phi_dot_rad_s`: −(r_W/r_S)·Mᵀ·φ̇.
    pub fn relative_rate(&self, phi_dot_rad_s: &Vector3<f64>) -> Vector3<f64> {
        self.rel_from_wheel * phi_dot_rad_s
    }

    /// The printed Eq. 4.40, for comparison: \[\[0, −r_W, 0\], \[r_W, 0, 0\]\]·Mᵀ·φ
    /// \[m\] (right at upright and ψz = 0, without the tilt terms).
    pub fn thesis_eq_4_40(&self, phi_rad: &Vector3<f64>) -> Vector2<f64> {
        let v = self.decoupling.transpose() * phi_rad;
        Vector2::new(-self.r_w_m * v[1], self.r_w_m * v[0])
    }

    /// The printed Eq. 4.41-4.42, for comparison:
    /// R_3^2(1:2, 1:2)·\[\[0, r_W, 0\], \[−r_W, 0, 0\]\]·Mᵀ·φ with
    /// R_3^2 = \[\[cos ψz, sin ψz\], \[−sin ψz, cos ψz\]\] \[m\] (wrong signs; see
    /// the module docs).
    pub fn thesis_eq_4_41(&self, phi_rad: &Vector3<f64>, psi_z_rad: f64) -> Vector2<f64> {
        let v = self.decoupling.transpose() * phi_rad;
        let p = Vector2::new(self.r_w_m * v[1], -self.r_w_m * v[0]);
        let (s, c) = psi_z_rad.sin_cos();
        Vector2::new(c * p[0] + s * p[1], -s * p[0] + c * p[1])
    }
}

/// φ̇ = W·w_rel with rows d_i / r_W.
fn wheel_from_rel(r_s_m: f64, r_w_m: f64, alpha_rad: f64, beta_rad: f64) -> Matrix3<f64> {
    let (sa, ca) = alpha_rad.sin_cos();
    let mut w = Matrix3::zeros();
    for (i, off) in [0.0, 2.0 * PI / 3.0, -2.0 * PI / 3.0].iter().enumerate() {
        let (sb, cb) = (beta_rad + off).sin_cos();
        let d = Vector3::new(-ca * cb, -ca * sb, sa) * (r_s_m / r_w_m);
        w.set_row(i, &d.transpose());
    }
    w
}

/// The odometry's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryEstimate {
    /// Ball position (x_S, y_S) in the world frame \[m\].
    pub position_m: Vector2<f64>,
    /// The last tick's mean velocity (Δx/T, Δy/T) \[m/s\] (noisy: the
    /// encoders' quantisation over one tick; [`super::BallKf`] does better).
    pub velocity_m_s: Vector2<f64>,
    /// The integrated spin of the ball about the vertical implied by the
    /// wheels \[rad\]: zero for rolling without slip.
    pub ball_spin_rad: f64,
}

/// Incremental odometry: ball position from wheel angles and attitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odometry {
    geometry: OdometryGeometry,
    dt_s: f64,
    prev: Option<(Vector3<f64>, Vector3<f64>)>,
    position_m: Vector2<f64>,
    velocity_m_s: Vector2<f64>,
    spin_rad: f64,
}

/// Wraps an angle difference into (−π, π].
pub(crate) fn wrap(a: f64) -> f64 {
    let w = a - 2.0 * PI * (a / (2.0 * PI)).round();
    if w <= -PI { w + 2.0 * PI } else { w }
}

impl Odometry {
    /// Odometry at the origin with tick `dt_s` > 0 \[s\].
    pub fn new(geometry: OdometryGeometry, dt_s: f64) -> Result<Self, EstimatorError> {
        positive("dt_s", dt_s)?;
        Ok(Self {
            geometry,
            dt_s,
            prev: None,
            position_m: Vector2::zeros(),
            velocity_m_s: Vector2::zeros(),
            spin_rad: 0.0,
        })
    }

    /// The geometry.
    pub fn geometry(&self) -> &OdometryGeometry {
        &self.geometry
    }

    /// Sets the position to `position_m` and forgets the last wheel angles
    /// (the next step only records them).
    pub fn reset(&mut self, position_m: &Vector2<f64>) {
        self.position_m = *position_m;
        self.velocity_m_s = Vector2::zeros();
        self.spin_rad = 0.0;
        self.prev = None;
    }

    /// One tick: the wheel angles φ1..φ3 `wheel_angles_rad` (absolute
    /// encoder angles, wrapped or not: each tick's increment is wrapped into
    /// (−π, π], so a wheel may turn at most π per tick, 628 rad/s at 200 Hz)
    /// and the body's attitude `psi_rad` (ψx, ψy, ψz) at the same instant.
    /// The first call only records them. O(1), no allocation.
    #[inline]
    pub fn step(
        &mut self,
        wheel_angles_rad: &Vector3<f64>,
        psi_rad: &Vector3<f64>,
    ) -> OdometryEstimate {
        if let Some((phi0, psi0)) = self.prev {
            let dphi = (wheel_angles_rad - phi0).map(wrap);
            let mut dpsi = psi_rad - psi0;
            dpsi[2] = wrap(dpsi[2]);
            let mid = psi0 + dpsi * 0.5;
            let r = world_from_body(&mid);
            let (sy, cy) = mid[1].sin_cos();
            let (sz, cz) = mid[2].sin_cos();
            let a_x = Vector3::new(cz * cy, sz * cy, -sy);
            let a_y = Vector3::new(-sz, cz, 0.0);
            let body = -dpsi[0] * a_x + dpsi[1] * a_y + Vector3::new(0.0, 0.0, dpsi[2]);
            let dtheta = r * self.geometry.relative_rate(&dphi) + body;
            let rs = self.geometry.r_s_m;
            let dp = Vector2::new(rs * dtheta[1], -rs * dtheta[0]);
            self.position_m += dp;
            self.velocity_m_s = dp / self.dt_s;
            self.spin_rad += dtheta[2];
        }
        self.prev = Some((*wheel_angles_rad, *psi_rad));
        OdometryEstimate {
            position_m: self.position_m,
            velocity_m_s: self.velocity_m_s,
            ball_spin_rad: self.spin_rad,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    const R_S: f64 = 0.115;
    const R_W: f64 = 0.050;

    fn thesis_m() -> Matrix3<f64> {
        let (a, b, c) = (2.0_f64.sqrt(), 6.0_f64.sqrt(), 3.0);
        Matrix3::new(
            2.0 * a / c,
            0.0,
            -a / c,
            -a / c,
            b / c,
            -a / c,
            -a / c,
            -b / c,
            -a / c,
        )
    }

    /// The wheel rates of the brief's upright relation, with the body's yaw
    /// turning the ball velocity into body axes: independent of the module.
    fn wheel_rates(
        alpha: f64,
        beta: f64,
        psi: &Vector3<f64>,
        dpsi: &Vector3<f64>,
        v: &Vector2<f64>,
    ) -> Vector3<f64> {
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), psi[2])
            * Rotation3::from_axis_angle(&Vector3::y_axis(), psi[1])
            * Rotation3::from_axis_angle(&Vector3::x_axis(), -psi[0]);
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), psi[2]);
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), psi[1]);
        let w_s = Vector3::new(-v[1] / R_S, v[0] / R_S, 0.0);
        let w_b = -dpsi[0] * (rz * ry * Vector3::x())
            + dpsi[1] * (rz * Vector3::y())
            + dpsi[2] * Vector3::z();
        let rel = r.inverse() * (w_s - w_b);
        let mut out = Vector3::zeros();
        for (i, off) in [0.0, 2.0 * PI / 3.0, -2.0 * PI / 3.0].iter().enumerate() {
            let b = beta + off;
            let rw = Vector3::new(alpha.sin() * b.cos(), alpha.sin() * b.sin(), alpha.cos()) * R_S;
            let uw = Vector3::new(-b.sin(), b.cos(), 0.0);
            out[i] = rw.cross(&uw).dot(&rel) / R_W;
        }
        out
    }

    #[test]
    fn from_angles_gives_the_printed_m_and_inverts_the_wheel_relation() {
        let g = OdometryGeometry::from_angles(R_S, R_W, PI / 4.0, 0.0).unwrap();
        assert!(
            (g.decoupling() - thesis_m()).norm() < 1e-12,
            "{}",
            g.decoupling()
        );
        let gm = OdometryGeometry::new(R_S, R_W, thesis_m()).unwrap();
        assert!((g.rel_from_wheel - gm.rel_from_wheel).norm() < 1e-12);
        // Any α, β: the brief's upright formula, inverted.
        for &(alpha, beta) in &[(PI / 4.0, 0.0), (0.5, 0.3), (1.1, -2.0)] {
            let g = OdometryGeometry::from_angles(R_S, R_W, alpha, beta).unwrap();
            let v = Vector2::new(0.3, -0.7);
            let dpsi = Vector3::new(0.4, -0.2, 1.5);
            let phid = wheel_rates(alpha, beta, &Vector3::zeros(), &dpsi, &v);
            let rel = g.relative_rate(&phid);
            let want = Vector3::new(-v[1] / R_S + dpsi[0], v[0] / R_S - dpsi[1], -dpsi[2]);
            assert!((rel - want).norm() < 1e-12, "α = {alpha}: {rel} vs {want}");
        }
        // The virtual wheel rates of Eq. 4.37 at upright.
        let v = Vector2::new(0.3, -0.7);
        let dpsi = Vector3::new(0.4, -0.2, 1.5);
        let phid = wheel_rates(PI / 4.0, 0.0, &Vector3::zeros(), &dpsi, &v);
        let virt = thesis_m().transpose() * phid;
        let want = Vector3::new(
            (v[1] - R_S * dpsi[0]) / R_W,
            (-v[0] + R_S * dpsi[1]) / R_W,
            R_S / R_W * dpsi[2],
        );
        assert!((virt - want).norm() < 1e-12);
    }

    /// A trajectory: ψ(t), ψ̇(t), v(t) and the exactly integrated wheel
    /// angles sampled every `dt`, with `sub` Simpson sub-steps per tick.
    struct Traj<F: Fn(f64) -> (Vector3<f64>, Vector3<f64>, Vector2<f64>)> {
        f: F,
    }

    impl<F: Fn(f64) -> (Vector3<f64>, Vector3<f64>, Vector2<f64>)> Traj<F> {
        /// Runs `ticks` ticks; returns the odometry's largest error, the
        /// largest error of Eq. 4.40 on the total angles turned by Rz(ψz)
        /// (no tilt terms, no incremental yaw), and the final position.
        fn run(&self, odo: &mut Odometry, dt: f64, ticks: usize) -> (f64, f64, Vector2<f64>) {
            let sub = 40;
            let h = dt / sub as f64;
            let rate = |t: f64| {
                let (psi, dpsi, v) = (self.f)(t);
                wheel_rates(PI / 4.0, 0.0, &psi, &dpsi, &v)
            };
            let mut phi = Vector3::new(1.0, -2.0, 3.0);
            let mut pos = Vector2::zeros();
            let mut max_err: f64 = 0.0;
            let mut max_naive: f64 = 0.0;
            let (psi0, _, _) = (self.f)(0.0);
            let phi0 = phi;
            odo.step(&phi, &psi0);
            for k in 0..ticks {
                for j in 0..sub {
                    let t0 = k as f64 * dt + j as f64 * h;
                    phi += (rate(t0) + 4.0 * rate(t0 + h / 2.0) + rate(t0 + h)) * (h / 6.0);
                    let v = |t: f64| (self.f)(t).2;
                    pos += (v(t0) + 4.0 * v(t0 + h / 2.0) + v(t0 + h)) * (h / 6.0);
                }
                let (psi, _, _) = (self.f)((k + 1) as f64 * dt);
                let e = odo.step(&phi, &psi);
                max_err = max_err.max((e.position_m - pos).norm());
                let body = odo.geometry().thesis_eq_4_40(&(phi - phi0));
                let (s, c) = psi[2].sin_cos();
                let naive = Vector2::new(c * body[0] - s * body[1], s * body[0] + c * body[1]);
                max_naive = max_naive.max((naive - pos).norm());
            }
            (max_err, max_naive, pos)
        }
    }

    fn odo() -> Odometry {
        Odometry::new(
            OdometryGeometry::from_angles(R_S, R_W, PI / 4.0, 0.0).unwrap(),
            0.005,
        )
        .unwrap()
    }

    #[test]
    fn thesis_eq_4_40_has_the_right_signs_and_4_41_not() {
        // Upright, ψz = 0, a straight run: the wheel angles are linear.
        let g = OdometryGeometry::new(R_S, R_W, thesis_m()).unwrap();
        let v = Vector2::new(0.4, -0.25);
        let t = 2.0;
        let phi = wheel_rates(PI / 4.0, 0.0, &Vector3::zeros(), &Vector3::zeros(), &v) * t;
        let truth = v * t;
        assert!((g.thesis_eq_4_40(&phi) - truth).norm() < 1e-12);
        assert!(
            (g.thesis_eq_4_41(&phi, 0.0) + truth).norm() < 1e-12,
            "4.41 = −truth"
        );
        // Constant yaw: the body-axis result must be turned by Rz(ψz), not
        // by the printed R_3^2 = Rz(ψz)ᵀ.
        let psi_z = 0.8;
        let psi = Vector3::new(0.0, 0.0, psi_z);
        let phi = wheel_rates(PI / 4.0, 0.0, &psi, &Vector3::zeros(), &v) * t;
        let body = g.thesis_eq_4_40(&phi);
        let (s, c) = psi_z.sin_cos();
        let world = Vector2::new(c * body[0] - s * body[1], s * body[0] + c * body[1]);
        assert!((world - truth).norm() < 1e-12);
        let printed = g.thesis_eq_4_41(&phi, psi_z);
        assert!((printed - truth).norm() > 0.5, "{printed} vs {truth}");
        // Our odometry on the same run, in 400 ticks.
        let mut o = odo();
        let mut e = o.step(&Vector3::zeros(), &psi);
        for k in 1..=400 {
            e = o.step(&(phi * (k as f64 / 400.0)), &psi);
        }
        assert!((e.position_m - truth).norm() < 1e-12);
        assert!(e.ball_spin_rad.abs() < 1e-12);
    }

    #[test]
    fn tilting_in_place_does_not_move_the_ball() {
        // Ball still, body rocking by 5° at 1 Hz in pitch and roll: the
        // wheels turn, the ball does not move.
        let a = 5.0_f64.to_radians();
        let w = 2.0 * PI;
        let traj = Traj {
            f: |t: f64| {
                (
                    Vector3::new(a * (w * t).sin(), a * (w * t).cos() - a, 0.3),
                    Vector3::new(a * w * (w * t).cos(), -a * w * (w * t).sin(), 0.0),
                    Vector2::zeros(),
                )
            },
        };
        let mut o = odo();
        let (err, naive, _) = traj.run(&mut o, 0.005, 2000);
        assert!(err < 1e-5, "max error {err} m");
        // Without the tilt terms the ball seems to move by r_S ψ: up to
        // r_S·5°·√2 = 14 mm.
        assert!(naive > 0.013, "{naive}");
    }

    #[test]
    fn trajectory_with_turning_yaw_and_tilt_is_reconstructed() {
        // x, y sinusoids, tilt 5°, yaw turning at 0.5 rad/s: 10 s.
        let a = 5.0_f64.to_radians();
        let traj = Traj {
            f: |t: f64| {
                let (w1, w2) = (2.0 * PI * 0.3, 2.0 * PI * 0.7);
                (
                    Vector3::new(a * (w2 * t).sin(), a * (w1 * t).sin(), 0.5 * t + 0.2),
                    Vector3::new(a * w2 * (w2 * t).cos(), a * w1 * (w1 * t).cos(), 0.5),
                    Vector2::new(0.5 * (w1 * t).cos(), 0.3 * (w2 * t).sin() + 0.1),
                )
            },
        };
        let mut o = odo();
        let (err, naive, pos) = traj.run(&mut o, 0.005, 2000);
        assert!(pos.norm() > 0.2, "the ball moved: {pos}");
        assert!(err < 2e-5, "max error {err} m");
        // Total angles turned by the current yaw: 1.3 m off after the 10 s
        // (docs/thesis-errata.md, E18).
        assert!((naive - 1.3).abs() < 0.05, "{naive}");
        eprintln!("odometry max error {err:e} m, Eq. 4.40 + Rz(ψz) on totals {naive} m");
    }

    #[test]
    fn wheel_angle_wrap_is_handled() {
        let mut o = odo();
        let v = Vector2::new(0.5, 0.0);
        let rate = wheel_rates(PI / 4.0, 0.0, &Vector3::zeros(), &Vector3::zeros(), &v);
        let mut phi = Vector3::new(3.0, -3.0, 3.1);
        o.step(&phi, &Vector3::zeros());
        let mut e = o.step(&phi, &Vector3::zeros());
        for _ in 0..400 {
            phi += rate * 0.005;
            let wrapped = phi.map(wrap);
            e = o.step(&wrapped, &Vector3::zeros());
        }
        assert!((e.position_m - Vector2::new(1.0, 0.0)).norm() < 1e-9);
        assert!((e.velocity_m_s - v).norm() < 1e-9);
    }

    #[test]
    fn bad_geometry_is_refused() {
        assert!(OdometryGeometry::from_angles(0.0, R_W, 0.7, 0.0).is_err());
        assert!(OdometryGeometry::from_angles(R_S, R_W, 0.0, 0.0).is_err());
        assert!(OdometryGeometry::from_angles(R_S, R_W, PI / 2.0, 0.0).is_err());
        assert!(OdometryGeometry::new(R_S, R_W, Matrix3::zeros()).is_err());
        assert!(OdometryGeometry::new(R_S, -1.0, thesis_m()).is_err());
        let g = OdometryGeometry::new(R_S, R_W, thesis_m()).unwrap();
        assert!(Odometry::new(g, 0.0).is_err());
    }
}
