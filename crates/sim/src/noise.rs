//! The simulated sensors' noise, one choice for `bbr sim`, `bbr run
//! --virtual` and `bbr virtual-robot`.

use bbr_plant::sensors::profile::SensorProfile;
use serde::Serialize;

/// The simulated sensors' noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum NoiseKind {
    /// Ideal sensors (encoders still quantized).
    Off,
    /// The thesis's gyro noise and vibrations (Fig. 5.6, 5.9).
    Thesis,
}

impl NoiseKind {
    /// The name on the command line and in summaries.
    pub fn name(self) -> &'static str {
        match self {
            NoiseKind::Off => "off",
            NoiseKind::Thesis => "thesis",
        }
    }

    /// The sensor profile, with the simulated motors limited to
    /// `max_torque_nm` (`[motors] max_torque_nm`).
    pub fn profile(self, max_torque_nm: f64) -> SensorProfile {
        let mut p = match self {
            NoiseKind::Off => SensorProfile::off(),
            NoiseKind::Thesis => SensorProfile::thesis(),
        };
        p.motor.max_torque_nm = max_torque_nm;
        p
    }
}
