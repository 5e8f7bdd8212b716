//! The robot's section of the configuration file, as typed by the user
//! (`[robot]` and `[model]` of `config/robot.toml`).
//!
//! Only measured or chosen quantities are typed here; everything the thesis
//! derives (inertias, the centre of mass, the virtual wheels) is computed in
//! [`crate::params`]. Angles are degrees at this edge (`_deg`), radians inside.

use crate::error::ConfigError;
use crate::kinematics::Kinematics;
use serde::{Deserialize, Serialize};

/// The physical robot: ball, body and drive. Every field carries its unit in
/// its name and its source in `config/robot.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Mass of the ball m_S \[kg\] (Table A.1).
    pub m_s_kg: f64,
    /// Radius of the ball r_S \[m\] (Table A.1).
    pub r_s_m: f64,
    /// Mass of the upper part of the body m_B1 \[kg\] (Table A.1).
    pub m_b1_kg: f64,
    /// Mass of the lower part of the body without the drive m_B2 \[kg\] (Table A.1).
    pub m_b2_kg: f64,
    /// Height of the body h \[m\] (Table A.1).
    pub h_m: f64,
    /// Height of the upper part of the body h_1 \[m\] (Table A.1).
    pub h1_m: f64,
    /// Height of the lower part of the body h_2 \[m\] (Table A.1).
    pub h2_m: f64,
    /// Width (and depth) of the body w_B \[m\] (Table A.1).
    pub w_b_m: f64,
    /// Measured distance from the ball's centre to the body's centre of mass
    /// \[m\] (Sec. 3.5.3, Table A.1). When absent, Eq. 3.35 is used.
    #[serde(default)]
    pub l_measured_m: Option<f64>,
    /// Mass of an omni-wheel with clamping bush and flange m_OW \[kg\] (Table A.1).
    pub m_ow_kg: f64,
    /// Mass of a gearhead m_gh \[kg\] (Table A.1).
    pub m_gh_kg: f64,
    /// Mass of a motor m_M \[kg\] (Table A.1).
    pub m_m_kg: f64,
    /// Radius of an omni-wheel r_W \[m\] (Table A.1); also r_OW of Eq. 2.66.
    pub r_w_m: f64,
    /// Moment of inertia of a motor's rotor I_M \[kg m²\] (Table A.1).
    pub i_m_kgm2: f64,
    /// Gear reduction k (motor speed / wheel speed). Not given by the thesis.
    pub gear_ratio: f64,
    /// Angle of the wheels' contact points from the top of the ball α \[deg\] (Table A.1).
    pub alpha_deg: f64,
    /// Azimuth of wheel 1 from the x axis β \[deg\] (Table A.1).
    #[serde(default)]
    pub beta_deg: f64,
    /// Gravitational acceleration g \[m/s²\] (Table A.1).
    pub g_m_s2: f64,
    /// Measured (or identified, `bbr identify --out`) moment of inertia of
    /// the ball I_S \[kg m²\]; when absent, Eq. 2.53's hollow sphere.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub i_s_kgm2: Option<f64>,
    /// Measured (or identified) body inertia about its centre of mass, x
    /// axis \[kg m²\]; when absent, Eq. 3.34's cuboids.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub i_b_x_kgm2: Option<f64>,
    /// The same about the y axis; when absent, I_B,x (the cuboids are
    /// symmetric).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub i_b_y_kgm2: Option<f64>,
    /// The same about the z axis; when absent, the cuboids' (m_B w_B²/6).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub i_b_z_kgm2: Option<f64>,
}

/// The `[model]` section: choices about how the robot is modelled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// `physical` (default) or `thesis`.
    #[serde(default)]
    pub kinematics: Kinematics,
}

/// The heaviest part taken \[kg\].
pub const MAX_MASS_KG: f64 = 1000.0;
/// The largest body or ball inertia taken \[kg m²\] (a 1000 kg body of
/// 10 m has 1e4).
pub const MAX_BODY_INERTIA_KGM2: f64 = 1.0e4;
/// The longest length taken \[m\].
pub const MAX_LENGTH_M: f64 = 10.0;
/// The largest gear ratio taken.
pub const MAX_GEAR_RATIO: f64 = 1000.0;
/// The strongest gravity taken \[m/s²\].
pub const MAX_G_M_S2: f64 = 100.0;
/// The largest motor rotor inertia taken \[kg m²\].
pub const MAX_ROTOR_INERTIA_KGM2: f64 = 1.0;

fn invalid(field: &str, value: f64, rule: &str) -> ConfigError {
    ConfigError::Invalid {
        field: format!("robot.{field}"),
        value: format!("{value}"),
        rule: rule.to_string(),
    }
}

impl RobotConfig {
    /// The thesis's robot (Table A.1), with the choices documented in
    /// `config/robot.toml`. The same values as the shipped file.
    pub fn thesis() -> Self {
        Self {
            m_s_kg: 3.2,
            r_s_m: 0.115,
            m_b1_kg: 6.2,
            m_b2_kg: 0.935,
            h_m: 0.80,
            h1_m: 0.66,
            h2_m: 0.14,
            w_b_m: 0.2,
            l_measured_m: Some(0.405),
            m_ow_kg: 0.555,
            m_gh_kg: 0.160,
            m_m_kg: 0.240,
            r_w_m: 0.050,
            i_m_kgm2: 2.42e-6,
            gear_ratio: 27.57,
            alpha_deg: 45.0,
            beta_deg: 0.0,
            g_m_s2: 9.81,
            i_s_kgm2: None,
            i_b_x_kgm2: None,
            i_b_y_kgm2: None,
            i_b_z_kgm2: None,
        }
    }

    /// Checks every rule; the first broken one is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        // Each quantity is positive and below a ceiling no ballbot reaches,
        // so a typo (1e308 for a gear ratio) is refused naming its field,
        // not met later as a mass matrix that is not positive definite.
        const MASS: (&str, f64) = ("a mass", MAX_MASS_KG);
        const LENGTH: (&str, f64) = ("a length", MAX_LENGTH_M);
        let bounded: [(&str, f64, (&str, f64), &str); 14] = [
            ("m_s_kg", self.m_s_kg, MASS, " kg"),
            ("m_b1_kg", self.m_b1_kg, MASS, " kg"),
            ("m_b2_kg", self.m_b2_kg, MASS, " kg"),
            ("m_ow_kg", self.m_ow_kg, MASS, " kg"),
            ("m_gh_kg", self.m_gh_kg, MASS, " kg"),
            ("m_m_kg", self.m_m_kg, MASS, " kg"),
            ("r_s_m", self.r_s_m, LENGTH, " m"),
            ("r_w_m", self.r_w_m, LENGTH, " m"),
            ("h_m", self.h_m, LENGTH, " m"),
            ("h1_m", self.h1_m, LENGTH, " m"),
            ("h2_m", self.h2_m, LENGTH, " m"),
            ("w_b_m", self.w_b_m, LENGTH, " m"),
            (
                "gear_ratio",
                self.gear_ratio,
                ("the gear ratio", MAX_GEAR_RATIO),
                "",
            ),
            ("g_m_s2", self.g_m_s2, ("gravity", MAX_G_M_S2), " m/s^2"),
        ];
        for (field, value, (what, ceiling), unit) in bounded {
            if !(value.is_finite() && value > 0.0 && value <= ceiling) {
                return Err(invalid(
                    field,
                    value,
                    &format!("{what} must be in (0, {ceiling}]{unit}"),
                ));
            }
        }
        if !(self.i_m_kgm2.is_finite() && (0.0..=MAX_ROTOR_INERTIA_KGM2).contains(&self.i_m_kgm2)) {
            return Err(invalid(
                "i_m_kgm2",
                self.i_m_kgm2,
                &format!("a moment of inertia must be in [0, {MAX_ROTOR_INERTIA_KGM2}] kg m^2"),
            ));
        }
        if let Some(l) = self.l_measured_m
            && !(l.is_finite() && l > 0.0 && l <= MAX_LENGTH_M)
        {
            return Err(invalid(
                "l_measured_m",
                l,
                &format!("a length must be in (0, {MAX_LENGTH_M}] m"),
            ));
        }
        for (field, value) in [
            ("i_s_kgm2", self.i_s_kgm2),
            ("i_b_x_kgm2", self.i_b_x_kgm2),
            ("i_b_y_kgm2", self.i_b_y_kgm2),
            ("i_b_z_kgm2", self.i_b_z_kgm2),
        ] {
            if let Some(i) = value
                && !(i.is_finite() && i > 0.0 && i <= MAX_BODY_INERTIA_KGM2)
            {
                return Err(invalid(
                    field,
                    i,
                    &format!("a moment of inertia must be in (0, {MAX_BODY_INERTIA_KGM2}] kg m^2"),
                ));
            }
        }
        if !(self.alpha_deg.is_finite() && self.alpha_deg > 0.0 && self.alpha_deg < 90.0) {
            return Err(invalid(
                "alpha_deg",
                self.alpha_deg,
                "the wheel angle alpha must lie strictly between 0 and 90 degrees",
            ));
        }
        if !self.beta_deg.is_finite() {
            return Err(invalid(
                "beta_deg",
                self.beta_deg,
                "the angle beta must be finite",
            ));
        }
        if self.h1_m + self.h2_m > self.h_m * (1.0 + 1e-12) {
            return Err(invalid(
                "h1_m",
                self.h1_m,
                "the upper and lower parts (h1_m + h2_m) must fit in the body's height h_m",
            ));
        }
        Ok(())
    }
}
