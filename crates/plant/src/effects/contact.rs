//! Wheel-ball contact with Coulomb friction and slip.
//!
//! The ideal model holds every wheel to the ball: φ̇_i = j_i s, with s the
//! generalized speeds of the pose form. The constraint's multiplier λ_i is
//! the torque the contact puts on wheel i about its axle \[N m\] (the
//! wheel's equation is I_w φ̈_i = τ_i − λ_i), and F_i = λ_i / r_W is the
//! tangential force of the wheel on the ball along the rim direction u_i.
//!
//! With friction, wheel i sticks while |F_i| ≤ μ_s N_i and slips otherwise;
//! while it slips it transmits the kinetic friction F_i = μ_k N_i sgn(v_i),
//! v_i = r_W (φ̇_i − j_i s) the rim's speed over the ball (the sign held over
//! an integration step, so the equations within a step stay smooth), and its angle and
//! rate are states of their own: the encoders then measure the wheel, not
//! the ball. N_i is the normal force the wheel presses on the ball with,
//! from the body's equation of motion: the force F_BS = m_B (g − a_B) + F_push
//! the body puts on the ball is carried by the three normal forces (along
//! the contact radii) and the three rim forces, so
//! Σ −N_i r̂_i = F_BS − Σ F_i û_i: the weight's share, the lean and the wheel
//! torques all enter.
//!
//! Mode changes happen between integration steps (the equations within a
//! step are smooth): a sticking wheel starts to slip at the step at whose
//! start its demanded force exceeds μ_s N; a slipping wheel whose slip speed
//! has reversed over a step is stuck again by a perfectly plastic impulse
//! (the generalized momentum is kept, the kinetic energy can only drop).
//!
//! # `realistic` values
//! μ_s = 0.7, μ_k = 0.5: rubber or polyurethane rollers on a rubber-coated
//! ball, dry (engineering tables give 0.6-1.0 for rubber on rubber and
//! 0.5-0.8 for polyurethane; kinetic friction typically 70-80% of static).
//! An assumption within those ranges; the thesis reports slip (Sec. 7.2,
//! "brackets around the ball … make slip less likely") but no coefficient.

use super::check_range;
use crate::error::ConfigError;
use serde::{Deserialize, Serialize};

/// The largest friction coefficient accepted.
pub const MAX_MU: f64 = 100.0;

/// `[plant.contact]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSettings {
    /// Whether the wheels can slip (off: the ideal rolling contact).
    #[serde(default)]
    pub enabled: bool,
    /// Static friction coefficient μ_s (0..=100).
    #[serde(default = "default_mu_static")]
    pub mu_static: f64,
    /// Kinetic friction coefficient μ_k (0..=μ_s).
    #[serde(default = "default_mu_kinetic")]
    pub mu_kinetic: f64,
}

fn default_mu_static() -> f64 {
    0.7
}
fn default_mu_kinetic() -> f64 {
    0.5
}

impl Default for ContactSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            mu_static: default_mu_static(),
            mu_kinetic: default_mu_kinetic(),
        }
    }
}

impl ContactSettings {
    /// Rubber rollers on a rubber-coated ball (see the module's doc).
    pub fn realistic() -> Self {
        Self {
            enabled: true,
            ..Self::default()
        }
    }

    /// The same friction for sticking and slipping.
    pub fn with_mu(mu: f64) -> Self {
        Self {
            enabled: true,
            mu_static: mu,
            mu_kinetic: mu,
        }
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("contact.mu_static", self.mu_static, 0.0, MAX_MU)?;
        check_range("contact.mu_kinetic", self.mu_kinetic, 0.0, self.mu_static)
    }
}

/// Whether a wheel rolls on the ball or slips over it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum WheelMode {
    /// Rolling without slip: the wheel's rate is j_i s.
    #[default]
    Stick,
    /// Slipping: the wheel's rate is a state; `sign` (±1) is the direction
    /// of the rim's slip over the ball when it started (the direction of the
    /// demanded force).
    Slip {
        /// +1 or −1.
        sign: f64,
    },
}

impl WheelMode {
    /// True while slipping.
    pub fn is_slipping(self) -> bool {
        matches!(self, WheelMode::Slip { .. })
    }
}

/// The friction torque at the axle of a slipping wheel: λ = r_W μ_k N σ,
/// σ the direction of the slip (held over a step: a slip that reverses
/// within a step is ended by sticking at the step's end). N below zero (the
/// wheel lifts) transmits nothing.
pub fn kinetic_torque_nm(mu_kinetic: f64, normal_n: f64, r_w_m: f64, sign: f64) -> f64 {
    r_w_m * mu_kinetic * normal_n.max(0.0) * sign
}

/// Whether a sticking wheel holds: |F| ≤ μ_s N (N ≤ 0 holds no force).
pub fn sticks(mu_static: f64, normal_n: f64, tangential_n: f64) -> bool {
    tangential_n.abs() <= mu_static * normal_n.max(0.0)
}
