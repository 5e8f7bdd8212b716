//! Ball-floor rolling resistance and viscous losses.
//!
//! * Rolling resistance: the floor's reaction acts a little ahead of the
//!   contact point, a couple c_rr r N opposing the ball's rolling. Its
//!   generalized force on the ball's velocity v = (ẋ_S, ẏ_S) is
//!   −c_rr N v / √(|v|² + v_ε²), with N = (m_S + m_B) g the static floor load
//!   (first-order: the load's dynamic part is left out) and v_ε = 1 mm/s
//!   smoothing the reversal (a smooth Coulomb law, so the equations stay
//!   smooth within an integration step).
//! * Viscous rolling loss: −c_v v \[N s/m\] on the ball.
//! * Yaw spin about the contact point: the model's ball does not spin about
//!   the vertical (the floor holds it), so the losses of spin at the contact
//!   act on the body's yaw through the wheels: −c_yaw ω_z \[N m s/rad\] on
//!   the body's angular velocity about the vertical.
//!
//! All three only take energy out.
//!
//! # `realistic` values
//! c_rr = 0.01: a hard rubber ball on a hard floor (rolling-resistance
//! tables give 0.005-0.02 for solid rubber tyres on concrete); c_v = 0.05 N s/m
//! and c_yaw = 0.01 N m s/rad are assumptions (a few per cent of the rolling
//! resistance's force at 1 m/s, a spin time constant of seconds).

use super::check_range;
use crate::error::ConfigError;
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

/// The smoothing speed of the rolling resistance's reversal \[m/s\].
pub const ROLLING_SMOOTHING_M_S: f64 = 1e-3;

/// `[plant.losses]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossSettings {
    /// Whether the losses act.
    #[serde(default)]
    pub enabled: bool,
    /// Rolling-resistance coefficient c_rr (force over normal load, 0..=0.5).
    #[serde(default)]
    pub rolling_resistance: f64,
    /// Viscous damping of the ball's rolling \[N s/m\] (0..=100).
    #[serde(default)]
    pub rolling_viscous_n_s_m: f64,
    /// Viscous damping of the yaw spin \[N m s/rad\] (0..=10).
    #[serde(default)]
    pub yaw_viscous_nm_s_rad: f64,
}

impl LossSettings {
    /// A rubber ball on a hard floor (see the module's doc).
    pub fn realistic() -> Self {
        Self {
            enabled: true,
            rolling_resistance: 0.01,
            rolling_viscous_n_s_m: 0.05,
            yaw_viscous_nm_s_rad: 0.01,
        }
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "losses.rolling_resistance",
            self.rolling_resistance,
            0.0,
            0.5,
        )?;
        check_range(
            "losses.rolling_viscous_n_s_m",
            self.rolling_viscous_n_s_m,
            0.0,
            100.0,
        )?;
        check_range(
            "losses.yaw_viscous_nm_s_rad",
            self.yaw_viscous_nm_s_rad,
            0.0,
            10.0,
        )
    }

    /// The generalized forces on the pose form's speeds s = [ẋ_S, ẏ_S, ω]
    /// with floor load `floor_load_n` \[N\]; zero when off.
    pub fn generalized_force(&self, s: &SVector<f64, 5>, floor_load_n: f64) -> SVector<f64, 5> {
        let mut out = SVector::<f64, 5>::zeros();
        if !self.enabled {
            return out;
        }
        let (vx, vy) = (s[0], s[1]);
        let speed = (vx * vx + vy * vy + ROLLING_SMOOTHING_M_S * ROLLING_SMOOTHING_M_S).sqrt();
        let rr = self.rolling_resistance * floor_load_n.max(0.0) / speed;
        out[0] = -(rr + self.rolling_viscous_n_s_m) * vx;
        out[1] = -(rr + self.rolling_viscous_n_s_m) * vy;
        out[4] = -self.yaw_viscous_nm_s_rad * s[4];
        out
    }
}
