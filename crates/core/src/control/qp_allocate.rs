//! Saturation-aware torque allocation: from the controller's virtual torques
//! τ̃ = (τx, τy, τz) \[N m\] to wheel torques w = (τ1, τ2, τ3) \[N m\] with
//! |w_i| ≤ τ_max, keeping balance (τx, τy) first and giving up yaw (τz)
//! first.
//!
//! # The QP
//!
//! With M the decoupling matrix (w = M τ̃ when nothing saturates) and
//! V = M⁻¹ (the virtual torques that wheel torques w produce), the allocator
//! solves
//!
//! ```text
//!     minimize    J(w) = ((V w)_x − τx)² + ((V w)_y − τy)² + ρ_z ((V w)_z − τz)²
//!     subject to  −τ_max ≤ w_i ≤ τ_max,   i = 1, 2, 3,
//! ```
//!
//! with the yaw weight ρ_z > 0. With [`TILT_FIRST_YAW_WEIGHT`] = 10⁻⁴ it is a
//! weighted approximation of the lexicographic priority "tilt channels as
//! close as possible (the Euclidean distance counts both direction and
//! size), then yaw": the tilt torques are kept to O(ρ_z). ρ_z = 1 is the
//! plain least-squares projection of τ̃; ρ_z > 1 keeps yaw first, and the
//! default, [`DEFAULT_YAW_WEIGHT`] = 3, does: in the closed loop, giving yaw
//! up lets the heading run away and couple into the tilt (see
//! `crates/daemon/tests/allocation_recovery.rs`). J is J(w) = (w − w₀)ᵀ H (w − w₀) with w₀ = M τ̃ (the
//! unconstrained wheel torques) and H = Vᵀ diag(1, 1, ρ_z) V, positive
//! definite because V is invertible: the QP is strictly convex and its
//! solution unique. It is the projection of w₀ onto the box in the H metric.
//!
//! # The exact method
//!
//! If w₀ is inside the box it is the solution (and no wheel saturates).
//! Otherwise each wheel is either free, at +τ_max or at −τ_max: 26 further
//! active sets. For each one the minimizer of J on the face's affine hull is
//! w_S = w₀_S − H_SS⁻¹ H_SF (b_F − w₀_F) (S the free wheels, F the fixed ones
//! at their bounds b_F), a solve of at most 2×2. The optimum w* is the
//! minimizer on the hull of its own active set's face (its KKT conditions
//! say so), so it is one of these candidates; every feasible candidate has
//! J ≥ J(w*). The solution is therefore the feasible candidate with the
//! least J: exact, with no iteration, a fixed amount of work (26 small
//! solves, about 0.4 µs on the development machine) and no allocation.

use super::allocate::Allocated;
use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

/// The yaw channel's weight relative to the tilt channels' (dimensionless):
/// yaw kept first. In the closed loop this recovers from the largest tilt
/// (`crates/daemon/tests/allocation_recovery.rs`): giving yaw up instead
/// ([`TILT_FIRST_YAW_WEIGHT`]) lets the heading run away, which couples
/// into the tilt.
pub const DEFAULT_YAW_WEIGHT: f64 = 3.0;

/// The tilt-first yaw weight: the tilt torques as close as possible, yaw
/// given up first (dimensionless).
pub const TILT_FIRST_YAW_WEIGHT: f64 = 1e-4;

/// Relative slack on the box when a candidate's feasibility is checked
/// (rounding in the 2×2 solves), dimensionless.
const FEASIBILITY_SLACK: f64 = 1e-12;

/// Why an allocator cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum QpAllocatorError {
    /// The torque limit is not a positive finite number.
    #[error("the torque limit must be positive and finite, got {0} N m")]
    InvalidLimit(f64),
    /// The yaw weight is outside (0, 10⁴].
    #[error("the yaw weight must be in (0, 1e4], got {0}")]
    InvalidYawWeight(f64),
    /// The decoupling matrix has a non-finite entry or is singular.
    #[error("the decoupling matrix is not finite and invertible")]
    SingularDecoupling,
}

/// The saturation-aware allocator (see the module's documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpAllocator {
    /// M: wheel torques from virtual torques.
    m: Matrix3<f64>,
    /// V = M⁻¹: virtual torques from wheel torques.
    v: Matrix3<f64>,
    /// H = Vᵀ diag(1, 1, ρ_z) V \[1\], symmetric positive definite.
    h: Matrix3<f64>,
    /// τ_max \[N m\].
    tau_max_nm: f64,
    /// ρ_z (dimensionless).
    yaw_weight: f64,
}

impl QpAllocator {
    /// With the decoupling matrix `m` (w = M τ̃), the limit `tau_max_nm`
    /// \[N m\] (> 0) and the yaw weight `yaw_weight` in (0, 10⁴].
    pub fn new(
        m: Matrix3<f64>,
        tau_max_nm: f64,
        yaw_weight: f64,
    ) -> Result<Self, QpAllocatorError> {
        if !(tau_max_nm.is_finite() && tau_max_nm > 0.0) {
            return Err(QpAllocatorError::InvalidLimit(tau_max_nm));
        }
        if !(yaw_weight.is_finite() && yaw_weight > 0.0 && yaw_weight <= 1e4) {
            return Err(QpAllocatorError::InvalidYawWeight(yaw_weight));
        }
        if !m.iter().all(|x| x.is_finite()) {
            return Err(QpAllocatorError::SingularDecoupling);
        }
        let v = m
            .try_inverse()
            .filter(|v| v.iter().all(|x| x.is_finite()))
            .ok_or(QpAllocatorError::SingularDecoupling)?;
        let d = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, yaw_weight));
        let h = v.transpose() * d * v;
        let h = (h + h.transpose()) * 0.5;
        // Positive definite, and not so badly conditioned that the 2×2
        // solves lose the answer.
        if h.cholesky().is_none() || m.norm() * v.norm() >= 1e8 {
            return Err(QpAllocatorError::SingularDecoupling);
        }
        Ok(Self {
            m,
            v,
            h,
            tau_max_nm,
            yaw_weight,
        })
    }

    /// The limit τ_max \[N m\].
    pub fn tau_max_nm(&self) -> f64 {
        self.tau_max_nm
    }

    /// The yaw weight ρ_z (dimensionless).
    pub fn yaw_weight(&self) -> f64 {
        self.yaw_weight
    }

    /// V = M⁻¹: the virtual torques \[N m\] that wheel torques produce.
    pub fn virtual_from_wheel(&self) -> &Matrix3<f64> {
        &self.v
    }

    /// The QP's objective J(w) \[N² m²\] for wheel torques `wheel_nm` and the
    /// requested virtual torques `tau_virtual_nm`.
    pub fn objective(&self, tau_virtual_nm: &Vector3<f64>, wheel_nm: &Vector3<f64>) -> f64 {
        let e = self.v * wheel_nm - tau_virtual_nm;
        e.x * e.x + e.y * e.y + self.yaw_weight * e.z * e.z
    }

    /// The wheel torques for the virtual torques `tau_virtual_nm` \[N m\]:
    /// the QP's exact solution. Allocation-free and of bounded time; a
    /// non-finite input gives zero torques.
    pub fn allocate(&self, tau_virtual_nm: &Vector3<f64>) -> Allocated {
        let w0 = self.m * tau_virtual_nm;
        if !w0.iter().all(|x| x.is_finite()) {
            return Allocated {
                wheel_nm: Vector3::zeros(),
                saturated: true,
            };
        }
        let lim = self.tau_max_nm;
        if w0.iter().all(|x| x.abs() <= lim) {
            return Allocated {
                wheel_nm: w0,
                saturated: false,
            };
        }
        let slack = lim * (1.0 + FEASIBILITY_SLACK);
        let h = &self.h;
        let mut best = w0.map(|x| x.clamp(-lim, lim));
        let mut best_cost = f64::INFINITY;
        // Active set codes in base 3: digit 0 free, 1 at +τ_max, 2 at −τ_max.
        for code in 1..27u32 {
            let digits = [code % 3, (code / 3) % 3, code / 9];
            // δ = w − w₀: fixed components from the bounds.
            let mut delta = Vector3::zeros();
            let mut free = [0usize; 3];
            let mut n_free = 0;
            for (i, &d) in digits.iter().enumerate() {
                match d {
                    1 => delta[i] = lim - w0[i],
                    2 => delta[i] = -lim - w0[i],
                    _ => {
                        free[n_free] = i;
                        n_free += 1;
                    }
                }
            }
            // Free components: H_SS δ_S = −H_SF δ_F (δ_S is zero in H δ here).
            let rhs = -(h * delta);
            match n_free {
                0 => {}
                1 => {
                    let i = free[0];
                    delta[i] = rhs[i] / h[(i, i)];
                }
                2 => {
                    let (i, j) = (free[0], free[1]);
                    let (a, b, d) = (h[(i, i)], h[(i, j)], h[(j, j)]);
                    let det = a * d - b * b;
                    if det <= 0.0 {
                        continue;
                    }
                    delta[i] = (d * rhs[i] - b * rhs[j]) / det;
                    delta[j] = (a * rhs[j] - b * rhs[i]) / det;
                }
                _ => continue,
            }
            let w = w0 + delta;
            if !w.iter().all(|x| x.abs() <= slack) {
                continue;
            }
            let cost = delta.dot(&(h * delta));
            if cost < best_cost {
                best_cost = cost;
                best = w;
            }
        }
        Allocated {
            wheel_nm: best.map(|x| x.clamp(-lim, lim)),
            saturated: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot_m() -> Matrix3<f64> {
        let (sa, ca) = 45f64.to_radians().sin_cos();
        let b = [0.0, 120f64.to_radians(), -120f64.to_radians()];
        Matrix3::from_fn(|i, j| match j {
            0 => 2.0 * b[i].cos() / (3.0 * ca),
            1 => 2.0 * b[i].sin() / (3.0 * ca),
            _ => -1.0 / (3.0 * sa),
        })
    }

    #[test]
    fn inside_the_box_is_the_plain_allocation() {
        let q = QpAllocator::new(robot_m(), 3.75, DEFAULT_YAW_WEIGHT).unwrap();
        let t = Vector3::new(1.0, -2.0, 0.5);
        let r = q.allocate(&t);
        assert!(!r.saturated);
        assert!((r.wheel_nm - robot_m() * t).norm() < 1e-12);
    }

    #[test]
    fn tilt_first_gives_up_yaw_before_tilt() {
        let q = QpAllocator::new(robot_m(), 3.75, TILT_FIRST_YAW_WEIGHT).unwrap();
        // Roll torque that needs a yaw shift to fit: 4/3 of what fits at τz = 0.
        let k = 2.0 / (3.0 * 45f64.to_radians().cos());
        let t = Vector3::new(3.75 / k * 1.3, 0.0, 0.0);
        let r = q.allocate(&t);
        assert!(r.saturated);
        let got = q.virtual_from_wheel() * r.wheel_nm;
        // The weighted objective keeps the tilt torques to O(ρ_z) and
        // gives up the yaw torque instead.
        assert!((got.x - t.x).abs() < 1e-3 * t.x, "{got}");
        assert!(got.y.abs() < 1e-9);
        assert!(got.z.abs() > 1.0, "{got}");
        assert!(r.wheel_nm.iter().all(|w| w.abs() <= 3.75));
    }

    #[test]
    fn rejects_bad_settings() {
        assert_eq!(
            QpAllocator::new(robot_m(), 0.0, 1e-3),
            Err(QpAllocatorError::InvalidLimit(0.0))
        );
        assert!(QpAllocator::new(robot_m(), 3.75, 0.0).is_err());
        assert!(QpAllocator::new(robot_m(), 3.75, 2e4).is_err());
        assert_eq!(
            QpAllocator::new(Matrix3::zeros(), 3.75, 1e-3),
            Err(QpAllocatorError::SingularDecoupling)
        );
    }
}
