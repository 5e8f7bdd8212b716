//! The parameters in use: the typed configuration plus every quantity the
//! thesis derives from it (Sec. 2.7 and 3.5), each with its unit and source.

use crate::config::RobotConfig;
use crate::error::ConfigError;

/// The parameters of the 3D model (chapter 3), in SI units. This is all the
/// nonlinear model and its linearization need; sweeps change these fields.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelParams {
    /// Mass of the ball \[kg\].
    pub m_s: f64,
    /// Radius of the ball \[m\].
    pub r_s: f64,
    /// Moment of inertia of the ball about any axis through its centre \[kg m²\].
    pub i_s: f64,
    /// Mass of the body with the drive (motors, gearheads, wheels) \[kg\].
    pub m_b: f64,
    /// Distance from the ball's centre to the body's centre of mass \[m\].
    pub l: f64,
    /// Body inertia about its centre of mass, x axis of frame 5 \[kg m²\].
    pub i_b_x: f64,
    /// Body inertia about its centre of mass, y axis of frame 5 \[kg m²\].
    pub i_b_y: f64,
    /// Body inertia about its centre of mass, z axis of frame 5 \[kg m²\].
    pub i_b_z: f64,
    /// Radius of an omni-wheel \[m\].
    pub r_w: f64,
    /// One wheel's spin inertia at the wheel, I_OW + k² I_M \[kg m²\].
    pub i_w: f64,
    /// Angle of the contact points from the top of the ball \[rad\].
    pub alpha_rad: f64,
    /// Azimuth of wheel 1 from the x axis \[rad\].
    pub beta_rad: f64,
    /// Gravitational acceleration \[m/s²\].
    pub g: f64,
}

/// One parameter as `bbr model params` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamEntry {
    /// Key, as in `bbr model params --json`.
    pub key: &'static str,
    /// Value in SI units (radians for angles).
    pub value: f64,
    /// Unit.
    pub unit: &'static str,
    /// Where it comes from: a table of the thesis, an equation, or the config.
    pub source: &'static str,
}

/// The full parameter set: the configuration and everything derived from it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotParams {
    /// The configuration as typed.
    pub config: RobotConfig,
    /// The 3D model's parameters.
    pub model: ModelParams,
    /// I_OW = m_OW r_OW² / 2 (Eq. 2.66) \[kg m²\].
    pub i_ow: f64,
    /// Mass of a virtual actuating wheel m_W = m_gh + m_M + m_OW (Eq. 2.69) \[kg\].
    pub m_w: f64,
    /// Vertical-plane inertia of the virtual wheel I_W (Eq. 2.67) \[kg m²\].
    pub i_w_virtual: f64,
    /// Horizontal-plane inertia of the virtual wheel I_W,xy (Eq. 2.68) \[kg m²\].
    pub i_w_xy: f64,
    /// Lower body part with the drive m_B2,tot (Eq. 3.29) \[kg\].
    pub m_b2_tot: f64,
    /// Lever of the upper part d_B1 (Eq. 2.57) \[m\].
    pub d_b1: f64,
    /// Lever of the lower part d_B2 (Eq. 2.57) \[m\].
    pub d_b2: f64,
    /// Centre of mass height from the cuboid model (Eq. 3.35) \[m\].
    pub l_eq_3_35: f64,
    /// Body inertia about the ball's centre, x/y (Eq. 3.32) \[kg m²\].
    pub i_b_prime_x: f64,
    /// 2D body mass m_B1 + m_B2 (Table A.1, 2D model) \[kg\].
    pub m_b_2d: f64,
    /// 2D body inertia about the ball's centre I_B' (Eq. 2.59) \[kg m²\].
    pub i_b_prime_2d: f64,
    /// 2D body inertia about z, I_B,xy (Eq. 2.61) \[kg m²\].
    pub i_b_xy_2d: f64,
}

impl RobotParams {
    /// Derives every parameter from a configuration, after validating it.
    pub fn from_config(config: &RobotConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let c = config;
        let alpha = c.alpha_deg.to_radians();
        // Eq. 2.53: the ball is a hollow sphere.
        let i_s = c
            .i_s_kgm2
            .unwrap_or(2.0 * c.m_s_kg * c.r_s_m * c.r_s_m / 3.0);
        // Eq. 2.66: the omni-wheel is a solid cylinder of radius r_W.
        let i_ow = c.m_ow_kg * c.r_w_m * c.r_w_m / 2.0;
        let i_w = i_ow + c.gear_ratio * c.gear_ratio * c.i_m_kgm2;
        // Eq. 2.67-2.69.
        let i_w_virtual = 1.5 * alpha.cos().powi(2) * i_w;
        let i_w_xy = 3.0 * alpha.sin().powi(2) * i_w;
        let m_w = c.m_gh_kg + c.m_m_kg + c.m_ow_kg;
        // Eq. 3.29: the drive's mass is lumped into the lower part of the body.
        let m_b2_tot = c.m_b2_kg + 3.0 * m_w;
        let m_b = c.m_b1_kg + m_b2_tot;
        // Eq. 2.57.
        let d_b1 = c.r_s_m + c.h_m - c.h1_m / 2.0;
        let d_b2 = c.r_s_m + c.h2_m / 2.0;
        // Eq. 3.35.
        let l_eq_3_35 = (c.m_b1_kg * d_b1 + m_b2_tot * d_b2) / m_b;
        let l = c.l_measured_m.unwrap_or(l_eq_3_35);
        // Eq. 3.27-3.32: two cuboids, moved to the ball's centre.
        let w2 = c.w_b_m * c.w_b_m;
        let i_b1_x = c.m_b1_kg * (w2 + c.h1_m * c.h1_m) / 12.0;
        let i_b2_x = m_b2_tot * (w2 + c.h2_m * c.h2_m) / 12.0;
        let i_b_prime_x = i_b1_x + c.m_b1_kg * d_b1 * d_b1 + i_b2_x + m_b2_tot * d_b2 * d_b2;
        let i_b_z = c.i_b_z_kgm2.unwrap_or((c.m_b1_kg + m_b2_tot) * w2 / 6.0);
        // Eq. 3.34, with the l in use (as Table A.1 does: 0.876 kg m² needs l = 0.405 m).
        let i_b_x = c.i_b_x_kgm2.unwrap_or(i_b_prime_x - m_b * l * l);
        let i_b_y = c.i_b_y_kgm2.unwrap_or(i_b_x);
        // The 2D model's body (Sec. 2.7.2): the drive is not part of it.
        let m_b_2d = c.m_b1_kg + c.m_b2_kg;
        let i_b2_2d = c.m_b2_kg * (w2 + c.h2_m * c.h2_m) / 12.0;
        let i_b_prime_2d = i_b1_x + c.m_b1_kg * d_b1 * d_b1 + i_b2_2d + c.m_b2_kg * d_b2 * d_b2;
        let i_b_xy_2d = m_b_2d * w2 / 6.0;
        if i_b_x.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(ConfigError::Invalid {
                field: "robot.l_measured_m".into(),
                value: format!("{l}"),
                rule: format!(
                    "the body's inertia about its centre of mass, I_B' - m_B l^2 (Eq. 3.34), must be positive; it is {i_b_x:.4} kg m^2"
                ),
            });
        }
        let model = ModelParams {
            m_s: c.m_s_kg,
            r_s: c.r_s_m,
            i_s,
            m_b,
            l,
            i_b_x,
            i_b_y,
            i_b_z,
            r_w: c.r_w_m,
            i_w,
            alpha_rad: alpha,
            beta_rad: c.beta_deg.to_radians(),
            g: c.g_m_s2,
        };
        Ok(Self {
            config: config.clone(),
            model,
            i_ow,
            m_w,
            i_w_virtual,
            i_w_xy,
            m_b2_tot,
            d_b1,
            d_b2,
            l_eq_3_35,
            i_b_prime_x,
            m_b_2d,
            i_b_prime_2d,
            i_b_xy_2d,
        })
    }

    /// Every parameter in use with unit and source, in a stable order. The
    /// keys are those of `bbr model params --json`.
    pub fn entries(&self) -> Vec<ParamEntry> {
        let c = &self.config;
        let m = &self.model;
        let e = |key, value, unit, source| ParamEntry {
            key,
            value,
            unit,
            source,
        };
        vec![
            e("m_s", m.m_s, "kg", "Table A.1"),
            e("r_s", m.r_s, "m", "Table A.1"),
            e(
                "i_s",
                m.i_s,
                "kg m^2",
                if c.i_s_kgm2.is_some() {
                    "config (i_s_kgm2: measured or identified)"
                } else {
                    "Eq. 2.53 (hollow sphere, = Table 6.1)"
                },
            ),
            e("m_b1", c.m_b1_kg, "kg", "Table A.1"),
            e("m_b2", c.m_b2_kg, "kg", "Table A.1"),
            e("m_b2_tot", self.m_b2_tot, "kg", "Eq. 3.29"),
            e("m_b", m.m_b, "kg", "m_B1 + m_B2,tot (Table A.1, 3D)"),
            e("h", c.h_m, "m", "Table A.1"),
            e("h1", c.h1_m, "m", "Table A.1"),
            e("h2", c.h2_m, "m", "Table A.1"),
            e("w_b", c.w_b_m, "m", "Table A.1"),
            e("d_b1", self.d_b1, "m", "Eq. 2.57"),
            e("d_b2", self.d_b2, "m", "Eq. 2.57"),
            e("l_eq_3_35", self.l_eq_3_35, "m", "Eq. 3.35"),
            e(
                "l",
                m.l,
                "m",
                if c.l_measured_m.is_some() {
                    "measured (Sec. 3.5.3, Table A.1)"
                } else {
                    "Eq. 3.35"
                },
            ),
            e("i_b_prime_x", self.i_b_prime_x, "kg m^2", "Eq. 3.30-3.32"),
            e(
                "i_b_x",
                m.i_b_x,
                "kg m^2",
                if c.i_b_x_kgm2.is_some() {
                    "config (i_b_x_kgm2: measured or identified)"
                } else {
                    "Eq. 3.34"
                },
            ),
            e(
                "i_b_y",
                m.i_b_y,
                "kg m^2",
                if c.i_b_y_kgm2.is_some() {
                    "config (i_b_y_kgm2: measured or identified)"
                } else {
                    "Eq. 3.34"
                },
            ),
            e(
                "i_b_z",
                m.i_b_z,
                "kg m^2",
                if c.i_b_z_kgm2.is_some() {
                    "config (i_b_z_kgm2: measured or identified)"
                } else {
                    "Eq. 3.30-3.32 (z)"
                },
            ),
            e("m_ow", c.m_ow_kg, "kg", "Table A.1"),
            e("m_gh", c.m_gh_kg, "kg", "Table A.1"),
            e("m_m", c.m_m_kg, "kg", "Table A.1"),
            e("r_w", m.r_w, "m", "Table A.1"),
            e("i_m", c.i_m_kgm2, "kg m^2", "Table A.1"),
            e(
                "k",
                c.gear_ratio,
                "-",
                "config (implied by the printed I_W)",
            ),
            e("i_ow", self.i_ow, "kg m^2", "Eq. 2.66"),
            e("i_w", m.i_w, "kg m^2", "I_OW + k^2 I_M (Eq. 3.40)"),
            e("m_w", self.m_w, "kg", "Eq. 2.69"),
            e("i_w_virtual", self.i_w_virtual, "kg m^2", "Eq. 2.67"),
            e("i_w_xy", self.i_w_xy, "kg m^2", "Eq. 2.68"),
            e("m_b_2d", self.m_b_2d, "kg", "m_B1 + m_B2 (Table A.1, 2D)"),
            e("i_b_prime_2d", self.i_b_prime_2d, "kg m^2", "Eq. 2.59"),
            e("i_b_xy_2d", self.i_b_xy_2d, "kg m^2", "Eq. 2.61"),
            e("alpha_rad", m.alpha_rad, "rad", "Table A.1"),
            e("beta_rad", m.beta_rad, "rad", "Table A.1"),
            e("g", m.g, "m/s^2", "Table A.1"),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thesis() -> RobotParams {
        RobotParams::from_config(&RobotConfig::thesis()).unwrap()
    }

    #[test]
    fn derived_values_match_the_thesis_tables() {
        let p = thesis();
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        // I_S = 2/3 m_S r_S^2 = 2.82e-2 (Table 6.1), not Table A.1's 2.65e-2.
        assert!(rel(p.model.i_s, 2.82e-2) < 2e-3, "{}", p.model.i_s);
        // m_W = 0.955 kg (Eq. 2.69), not the printed 0.995 kg; m_B2,tot = 3.8 kg confirms it.
        assert!(rel(p.m_w, 0.955) < 1e-12);
        assert!(rel(p.m_b2_tot, 3.8) < 1e-12);
        assert!(rel(p.model.m_b, 10.0) < 1e-12);
        // Table A.1 (3D): I_B,x = I_B,y = 0.876, I_B,z = 6.67e-2 kg m^2.
        assert!(rel(p.model.i_b_x, 0.876) < 1e-3, "{}", p.model.i_b_x);
        assert!(rel(p.model.i_b_z, 6.67e-2) < 1e-3, "{}", p.model.i_b_z);
        // Table A.1 / 2.2 (2D): I_B' = 2.40, I_B,xy = 4.76e-2, I_W = 1.90e-3, I_W,xy = 3.81e-3.
        assert!(rel(p.i_b_prime_2d, 2.40) < 2e-3, "{}", p.i_b_prime_2d);
        assert!(rel(p.i_b_xy_2d, 4.76e-2) < 1e-3);
        assert!(rel(p.i_w_virtual, 1.90e-3) < 1e-3, "{}", p.i_w_virtual);
        assert!(rel(p.i_w_xy, 3.81e-3) < 3e-3, "{}", p.i_w_xy);
        // Eq. 2.66 with r_OW = r_W gives Table A.1's I_OW = 6.94e-4.
        assert!(rel(p.i_ow, 6.94e-4) < 1e-3);
        // The measured l is in use; Eq. 3.35 gives 0.433 m.
        assert_eq!(p.model.l, 0.405);
        assert!(rel(p.l_eq_3_35, 0.433) < 1e-3, "{}", p.l_eq_3_35);
    }

    #[test]
    fn gear_ratio_is_the_one_the_printed_wheel_inertia_implies() {
        // I_W = 3/2 cos^2(alpha) (I_OW + k^2 I_M) = 1.90e-3  =>  k = 27.57.
        let k2: f64 = (1.90e-3 / 0.75 - 0.555 * 0.05 * 0.05 / 2.0) / 2.42e-6;
        assert!((k2.sqrt() - RobotConfig::thesis().gear_ratio).abs() < 0.01);
    }

    #[test]
    fn without_a_measured_l_eq_3_35_is_used() {
        let mut c = RobotConfig::thesis();
        c.l_measured_m = None;
        let p = RobotParams::from_config(&c).unwrap();
        assert_eq!(p.model.l, p.l_eq_3_35);
    }

    #[test]
    fn entries_have_unique_keys_and_the_required_ones() {
        let p = thesis();
        let entries = p.entries();
        let mut keys: Vec<_> = entries.iter().map(|e| e.key).collect();
        for k in [
            "m_s",
            "m_b",
            "i_s",
            "i_b_x",
            "i_b_y",
            "i_b_z",
            "l",
            "r_s",
            "r_w",
            "i_w",
            "alpha_rad",
            "g",
            "m_b1",
        ] {
            assert!(keys.contains(&k), "missing {k}");
        }
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), entries.len());
    }
}
