//! From virtual torques (τx, τy, τz) to the three wheel torques, within the
//! motors' limit.

use super::qp_allocate::{DEFAULT_YAW_WEIGHT, QpAllocator};
use nalgebra::{Matrix3, Vector3};

/// How wheel torques beyond the limit are handled.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum AllocationMethod {
    /// Each wheel torque is clipped to ±τ_max on its own (the thesis's
    /// implicit behaviour).
    #[default]
    Clip,
    /// The saturation-aware QP of [`super::qp_allocate`]: every wheel within
    /// ±τ_max, the virtual torques as close as possible with the yaw error
    /// weighted by `yaw_weight` relative to the tilt errors
    /// ([`DEFAULT_YAW_WEIGHT`], 3: yaw kept first, which recovers from the
    /// largest tilt in the closed loop).
    Qp {
        /// ρ_z in (0, 10⁴] (dimensionless).
        yaw_weight: f64,
    },
}

impl AllocationMethod {
    /// The name used on the command line and in summaries.
    pub fn name(self) -> &'static str {
        match self {
            AllocationMethod::Clip => "clip",
            AllocationMethod::Qp { .. } => "qp",
        }
    }

    /// The QP with the default yaw weight [`DEFAULT_YAW_WEIGHT`].
    pub fn qp() -> Self {
        AllocationMethod::Qp {
            yaw_weight: DEFAULT_YAW_WEIGHT,
        }
    }
}

/// The allocation: τ_wheels = M τ̃, then the limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    m: Matrix3<f64>,
    tau_max_nm: f64,
    method: AllocationMethod,
    /// The QP allocator, built when `method` is [`AllocationMethod::Qp`].
    qp: Option<QpAllocator>,
}

/// The result of one allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocated {
    /// Wheel torques τ1..τ3 within ±τ_max \[N m\].
    pub wheel_nm: Vector3<f64>,
    /// Whether any wheel was limited.
    pub saturated: bool,
}

impl Allocation {
    /// With the decoupling matrix `m` and the limit `tau_max_nm` \[N m\]
    /// (> 0); `None` for an invalid limit, or, with
    /// [`AllocationMethod::Qp`], a singular `m` or an invalid yaw weight.
    pub fn new(m: Matrix3<f64>, tau_max_nm: f64, method: AllocationMethod) -> Option<Self> {
        if !(tau_max_nm.is_finite() && tau_max_nm > 0.0) {
            return None;
        }
        let qp = match method {
            AllocationMethod::Clip => None,
            AllocationMethod::Qp { yaw_weight } => {
                Some(QpAllocator::new(m, tau_max_nm, yaw_weight).ok()?)
            }
        };
        Some(Self {
            m,
            tau_max_nm,
            method,
            qp,
        })
    }

    /// The method in use.
    pub fn method(&self) -> AllocationMethod {
        self.method
    }

    /// The wheel torques for virtual torques `tau_virtual_nm`.
    pub fn allocate(&self, tau_virtual_nm: &Vector3<f64>) -> Allocated {
        if let Some(qp) = &self.qp {
            return qp.allocate(tau_virtual_nm);
        }
        let raw = self.m * tau_virtual_nm;
        match self.method {
            AllocationMethod::Clip | AllocationMethod::Qp { .. } => {
                let wheel_nm = raw.map(|t| t.clamp(-self.tau_max_nm, self.tau_max_nm));
                Allocated {
                    saturated: wheel_nm != raw,
                    wheel_nm,
                }
            }
        }
    }

    /// The limit \[N m\].
    pub fn tau_max_nm(&self) -> f64 {
        self.tau_max_nm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_limits_each_wheel() {
        let a = Allocation::new(Matrix3::identity(), 3.75, AllocationMethod::Clip).unwrap();
        let r = a.allocate(&Vector3::new(1.0, -5.0, 4.0));
        assert_eq!(r.wheel_nm, Vector3::new(1.0, -3.75, 3.75));
        assert!(r.saturated);
        assert!(!a.allocate(&Vector3::new(1.0, 2.0, -3.0)).saturated);
        assert!(Allocation::new(Matrix3::identity(), 0.0, AllocationMethod::Clip).is_none());
    }
}
