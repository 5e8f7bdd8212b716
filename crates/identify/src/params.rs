//! The parameters `bbr identify` estimates: their names, units, nominal
//! values from the belief (the config the controller was designed on), and
//! how a set of values becomes the model's parameters.

use bbr_plant::ModelParams;
use std::fmt;
use std::str::FromStr;

/// One identified parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Param {
    /// Ball centre to the body's centre of mass l \[m\].
    L,
    /// Body inertia about its centre of mass, x \[kg m²\].
    IBx,
    /// Body inertia about its centre of mass, y \[kg m²\].
    IBy,
    /// Body inertia about its centre of mass, z \[kg m²\].
    IBz,
    /// Ball inertia I_S \[kg m²\].
    IS,
    /// Torque reaching wheel 1 per torque commanded.
    TorqueScale1,
    /// The same, wheel 2.
    TorqueScale2,
    /// The same, wheel 3.
    TorqueScale3,
    /// The IMU board's roll against the body \[rad\] (with the
    /// accelerometer's bias along y over g: the two cannot be told apart).
    ImuRoll,
    /// The IMU board's pitch against the body \[rad\] (with the
    /// accelerometer's bias along x over g).
    ImuPitch,
    /// The delay from a torque command to the wheels' torque \[s\] (the
    /// link's transport delay and the current loop's lag, together).
    CommandDelay,
    /// Viscous loss of the ball's rolling \[N s/m\] (a force −c v on the
    /// ball; `[plant.losses] rolling_viscous_n_s_m` of the simulator).
    RollingViscous,
    /// Viscous loss of the body's yaw \[N m s/rad\] (`[plant.losses]
    /// yaw_viscous_nm_s_rad`).
    YawViscous,
}

/// The longest command delay a fit takes \[s\].
pub const MAX_DELAY_S: f64 = 0.05;

/// How many parameters there are.
pub const N_PARAMS: usize = 13;

impl Param {
    /// Every parameter, in the order of a [`ParamValues`] array.
    pub const ALL: [Param; N_PARAMS] = [
        Param::L,
        Param::IBx,
        Param::IBy,
        Param::IBz,
        Param::IS,
        Param::TorqueScale1,
        Param::TorqueScale2,
        Param::TorqueScale3,
        Param::ImuRoll,
        Param::ImuPitch,
        Param::CommandDelay,
        Param::RollingViscous,
        Param::YawViscous,
    ];

    /// Its index in a [`ParamValues`] array.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name on the command line (`--params`) and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Param::L => "l",
            Param::IBx => "i_b_x",
            Param::IBy => "i_b_y",
            Param::IBz => "i_b_z",
            Param::IS => "i_s",
            Param::TorqueScale1 => "torque_scale_1",
            Param::TorqueScale2 => "torque_scale_2",
            Param::TorqueScale3 => "torque_scale_3",
            Param::ImuRoll => "imu_roll_offset",
            Param::ImuPitch => "imu_pitch_offset",
            Param::CommandDelay => "command_delay",
            Param::RollingViscous => "rolling_viscous",
            Param::YawViscous => "yaw_viscous",
        }
    }

    /// The unit a report shows it in (degrees for the offsets).
    pub fn display_unit(self) -> &'static str {
        match self {
            Param::L => "m",
            Param::IBx | Param::IBy | Param::IBz | Param::IS => "kg m^2",
            Param::TorqueScale1 | Param::TorqueScale2 | Param::TorqueScale3 => "-",
            Param::ImuRoll | Param::ImuPitch => "deg",
            Param::CommandDelay => "ms",
            Param::RollingViscous => "N s/m",
            Param::YawViscous => "N m s/rad",
        }
    }

    /// The value in its display unit from SI (radians → degrees).
    pub fn to_display(self, si: f64) -> f64 {
        match self {
            Param::ImuRoll | Param::ImuPitch => si.to_degrees(),
            Param::CommandDelay => si * 1e3,
            _ => si,
        }
    }

    /// Whether it is an angle (judged in absolute terms; the others
    /// relative to their value).
    pub fn is_angle(self) -> bool {
        matches!(self, Param::ImuRoll | Param::ImuPitch)
    }

    /// Whether it is a loss (nominally zero: judged in absolute terms, by
    /// its scale).
    pub fn is_loss(self) -> bool {
        matches!(self, Param::RollingViscous | Param::YawViscous)
    }

    /// The scale the optimizer normalizes it by: its nominal magnitude, or
    /// 0.01 rad for an angle (whose nominal value may be zero), or a
    /// millisecond for the delay.
    pub fn scale(self, nominal: f64) -> f64 {
        match self {
            Param::ImuRoll | Param::ImuPitch => 0.01,
            Param::CommandDelay => 1e-3,
            Param::RollingViscous => 0.1,
            Param::YawViscous => 0.01,
            _ => nominal.abs().max(1e-9),
        }
    }

    /// The range it is kept in while fitting, as a factor of its nominal
    /// value (or in radians for the angles): a value outside is not a
    /// robot.
    pub fn bounds(self, nominal: f64) -> (f64, f64) {
        match self {
            Param::ImuRoll | Param::ImuPitch => (-0.2, 0.2),
            Param::CommandDelay => (0.0, MAX_DELAY_S),
            // Losses only take energy out; the ceilings are `[plant.losses]`'s.
            Param::RollingViscous => (0.0, 100.0),
            Param::YawViscous => (0.0, 10.0),
            Param::TorqueScale1 | Param::TorqueScale2 | Param::TorqueScale3 => (0.3, 2.0),
            _ => (0.2 * nominal, 5.0 * nominal),
        }
    }
}

impl fmt::Display for Param {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not a parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "unknown parameter `{0}` (known: l, i_b_x, i_b_y, i_b_z, i_s, torque_scale_1, torque_scale_2, torque_scale_3, imu_roll_offset, imu_pitch_offset, command_delay; `torque_scale` and `imu_offset` name the three and the two, `all` every one)"
)]
pub struct UnknownParam(pub String);

impl FromStr for Param {
    type Err = UnknownParam;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Param::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| UnknownParam(s.to_string()))
    }
}

/// Parses `--params`: comma-separated names, `torque_scale` for the three
/// wheels and `imu_offset` for both angles.
pub fn parse_params(text: &str) -> Result<Vec<Param>, UnknownParam> {
    let mut out = Vec::new();
    for name in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let group: Vec<Param> = match name {
            "torque_scale" => vec![
                Param::TorqueScale1,
                Param::TorqueScale2,
                Param::TorqueScale3,
            ],
            "imu_offset" => vec![Param::ImuRoll, Param::ImuPitch],
            "losses" => vec![Param::RollingViscous, Param::YawViscous],
            "all" => Param::ALL.to_vec(),
            other => vec![other.parse()?],
        };
        for p in group {
            if !out.contains(&p) {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// A value for every parameter, in [`Param::ALL`] order (SI units).
pub type ParamValues = [f64; N_PARAMS];

/// The parameters `bbr identify` estimates unless told otherwise: all but
/// I_S, which trades against the torque scales' common factor (see
/// [`crate::fit`]) and is computed from the ball's mass and radius, and the
/// losses, which a robot may not have (`--params ...,losses` asks).
pub fn default_params() -> Vec<Param> {
    Param::ALL
        .into_iter()
        .filter(|p| *p != Param::IS && !p.is_loss())
        .collect()
}

/// The parameters of the belief: the model's, the torque scales and IMU
/// offsets its calibration holds, the command delay it expects \[s\], and
/// no losses (the design's model has none).
pub fn nominal_values(
    model: &ModelParams,
    torque_scale: [f64; 3],
    imu_offset_rad: [f64; 2],
    command_delay_s: f64,
) -> ParamValues {
    [
        model.l,
        model.i_b_x,
        model.i_b_y,
        model.i_b_z,
        model.i_s,
        torque_scale[0],
        torque_scale[1],
        torque_scale[2],
        imu_offset_rad[0],
        imu_offset_rad[1],
        command_delay_s,
        0.0,
        0.0,
    ]
}

/// The model's parameters with the inertial ones of `values`.
pub fn model_with(base: &ModelParams, values: &ParamValues) -> ModelParams {
    ModelParams {
        l: values[Param::L.index()],
        i_b_x: values[Param::IBx.index()],
        i_b_y: values[Param::IBy.index()],
        i_b_z: values[Param::IBz.index()],
        i_s: values[Param::IS.index()],
        ..*base
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_groups_expand() {
        for p in Param::ALL {
            assert_eq!(p.name().parse::<Param>().unwrap(), p);
            assert_eq!(Param::ALL[p.index()], p);
        }
        assert_eq!(
            parse_params("l, torque_scale,imu_offset,l").unwrap(),
            vec![
                Param::L,
                Param::TorqueScale1,
                Param::TorqueScale2,
                Param::TorqueScale3,
                Param::ImuRoll,
                Param::ImuPitch
            ]
        );
        let e = parse_params("l,mass").unwrap_err().to_string();
        assert!(e.contains("`mass`"), "{e}");
    }
}
