//! The ball's deformation under load, as a first-order model: a linear
//! radial stiffness k flattens the ball at the floor by δ = N / k under the
//! static load N = (m_S + m_B) g, and the ball rolls with the effective
//! radius r_eff = r_S − δ (v = r_eff ω_S). The wheels still touch the
//! undeformed top of the ball (their geometry keeps r_S); the ball's centre
//! is δ lower, which moves no dynamics. The load's dynamic part and the
//! deformation's own dynamics are left out.
//!
//! # `realistic` values
//! k = 2·10⁴ N/m: an assumption for a firm rubber-coated ball of 0.1-0.15 m
//! radius (6.5 mm of flattening under the thesis robot's 129.5 N; a
//! basketball at its rated pressure flattens by a similar amount under a
//! similar load).

use super::check_range;
use crate::error::ConfigError;
use serde::{Deserialize, Serialize};

/// The largest flattening accepted, as a fraction of the ball's radius.
pub const MAX_FLATTENING: f64 = 0.2;

/// `[plant.deformation]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeformationSettings {
    /// Whether the ball deforms.
    #[serde(default)]
    pub enabled: bool,
    /// Radial stiffness of the ball at the floor \[N/m\] (1e3..=1e9).
    #[serde(default = "default_stiffness")]
    pub ball_stiffness_n_m: f64,
}

fn default_stiffness() -> f64 {
    2.0e4
}

impl Default for DeformationSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            ball_stiffness_n_m: default_stiffness(),
        }
    }
}

impl DeformationSettings {
    /// A firm rubber-coated ball (see the module's doc).
    pub fn realistic() -> Self {
        Self {
            enabled: true,
            ..Self::default()
        }
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "deformation.ball_stiffness_n_m",
            self.ball_stiffness_n_m,
            1e3,
            1e9,
        )
    }

    /// The rolling radius \[m\] of a ball of radius `r_s_m` under the load
    /// `load_n` \[N\]: r_S when off. Fails if the ball would flatten by more
    /// than a fifth of its radius.
    pub fn rolling_radius_m(&self, r_s_m: f64, load_n: f64) -> Result<f64, ConfigError> {
        if !self.enabled {
            return Ok(r_s_m);
        }
        let delta = load_n.max(0.0) / self.ball_stiffness_n_m;
        if delta > MAX_FLATTENING * r_s_m {
            return Err(ConfigError::Invalid {
                field: "plant.deformation.ball_stiffness_n_m".into(),
                value: format!("{}", self.ball_stiffness_n_m),
                rule: format!(
                    "the ball would flatten by {delta:.4} m under {load_n:.1} N, more than {MAX_FLATTENING} of its radius"
                ),
            });
        }
        Ok(r_s_m - delta)
    }
}
