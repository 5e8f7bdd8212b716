//! The one-byte codes of the loop's mode, its fault and its controller, as
//! they travel in [`TelemetrySample`](crate::TelemetrySample) and
//! [`CommandRequest`](crate::CommandRequest): the daemon and the tools agree
//! on them through these enums only.

/// A byte that is not the code of any variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{value} is not a valid {field} code")]
pub struct UnknownCode {
    /// Which field held it (`mode`, `fault`, `controller`, `kind`).
    pub field: &'static str,
    /// The byte.
    pub value: u8,
}

/// A name that is not the name of any variant.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {field} {name:?} (one of: {choices})")]
pub struct UnknownName {
    /// Which kind of name (`mode`, `fault`, `controller`).
    pub field: &'static str,
    /// The name given.
    pub name: String,
    /// The valid names, comma-separated.
    pub choices: &'static str,
}

/// Defines a `#[repr(u8)]` code enum with `as u8`, `TryFrom<u8>`, `name()`,
/// `FromStr` (by name) and `ALL`.
macro_rules! code_enum {
    (
        $(#[$meta:meta])*
        $name:ident, $field:literal, choices = $choices:literal {
            $( $(#[$vmeta:meta])* $variant:ident = $code:literal => $text:literal, )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u8)]
        pub enum $name {
            $( $(#[$vmeta])* $variant = $code, )+
        }

        impl $name {
            /// Every variant, in code order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The lowercase name (the JSON and command-line spelling).
            pub const fn name(self) -> &'static str {
                match self {
                    $( $name::$variant => $text, )+
                }
            }

            /// The byte code.
            pub const fn code(self) -> u8 {
                self as u8
            }
        }

        impl TryFrom<u8> for $name {
            type Error = UnknownCode;

            fn try_from(value: u8) -> Result<Self, UnknownCode> {
                match value {
                    $( $code => Ok($name::$variant), )+
                    _ => Err(UnknownCode { field: $field, value }),
                }
            }
        }

        impl From<$name> for u8 {
            fn from(value: $name) -> u8 {
                value as u8
            }
        }

        impl std::str::FromStr for $name {
            type Err = UnknownName;

            fn from_str(s: &str) -> Result<Self, UnknownName> {
                match s {
                    $( $text => Ok($name::$variant), )+
                    _ => Err(UnknownName {
                        field: $field,
                        name: s.to_owned(),
                        choices: $choices,
                    }),
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

code_enum! {
    /// The loop's safety mode (the daemon's `runtime::safety::Mode`).
    Mode, "mode", choices = "idle, armed, balancing, stopped, fault" {
        /// Powered, motors off, waiting to be armed.
        Idle = 0 => "idle",
        /// Armed: balancing starts once the robot is within its tilt limit.
        Armed = 1 => "armed",
        /// Balancing: the controller's torques reach the motors (ramped in).
        Balancing = 2 => "balancing",
        /// Stopped on request: zero torque; can be armed again.
        Stopped = 3 => "stopped",
        /// Stopped by a fault: zero torque until reset.
        Fault = 4 => "fault",
    }
}

code_enum! {
    /// Why the loop faulted (the kind of the daemon's `FaultReason`); `None`
    /// when it has not.
    FaultCode, "fault", choices = "none, tilt_limit, sensor_silent, motor_fault, current_mismatch, non_finite, overrun_streak, stale_data, non_finite_current, wheel_slip" {
        /// No fault.
        None = 0 => "none",
        /// The tilt passed its limit.
        TiltLimit = 1 => "tilt_limit",
        /// A sensor link was silent past its timeout.
        SensorSilent = 2 => "sensor_silent",
        /// The motor drivers reported fault bits.
        MotorFault = 3 => "motor_fault",
        /// A wheel's measured current differed from the commanded one.
        CurrentMismatch = 4 => "current_mismatch",
        /// A NaN or infinity in the estimate or the command.
        NonFinite = 5 => "non_finite",
        /// Too many ticks in a row overran their deadline.
        OverrunStreak = 6 => "overrun_streak",
        /// A sensor link's frames came, but no fresh data past its timeout.
        StaleData = 7 => "stale_data",
        /// A NaN or infinite wheel current.
        NonFiniteCurrent = 8 => "non_finite_current",
        /// A wheel slips on the ball.
        WheelSlip = 9 => "wheel_slip",
    }
}

code_enum! {
    /// The slip detector's finding this tick (the daemon's `WheelSlip`):
    /// which wheel spun up, or a slide that names no wheel.
    SlipCode, "slip", choices = "none, wheel_1, wheel_2, wheel_3, slide" {
        /// Every wheel rolls.
        None = 0 => "none",
        /// Wheel 1 spun up beyond the limit.
        Wheel1 = 1 => "wheel_1",
        /// Wheel 2 spun up beyond the limit.
        Wheel2 = 2 => "wheel_2",
        /// Wheel 3 spun up beyond the limit.
        Wheel3 = 3 => "wheel_3",
        /// The wheels imply a ball spin about the vertical: one slides.
        Slide = 4 => "slide",
    }
}

code_enum! {
    /// The balancing controller in use, or to switch to. `None` (code 0, so
    /// that an all-zero sample reads "none") only in telemetry: a command
    /// must name a controller.
    ControllerCode, "controller", choices = "none, lqr, siso, mpc" {
        /// No controller (none chosen yet, or not reported).
        None = 0 => "none",
        /// The full-state discrete LQR.
        Lqr = 1 => "lqr",
        /// The decoupled single-input single-output (planar) controllers.
        Siso = 2 => "siso",
        /// The model-predictive controller.
        Mpc = 3 => "mpc",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_round_trips_through_its_byte_and_its_name() {
        for &m in Mode::ALL {
            assert_eq!(Mode::try_from(m.code()), Ok(m));
            assert_eq!(m.name().parse::<Mode>(), Ok(m));
        }
        for &f in FaultCode::ALL {
            assert_eq!(FaultCode::try_from(f as u8), Ok(f));
            assert_eq!(f.name().parse::<FaultCode>(), Ok(f));
        }
        for &c in ControllerCode::ALL {
            assert_eq!(ControllerCode::try_from(u8::from(c)), Ok(c));
            assert_eq!(c.name().parse::<ControllerCode>(), Ok(c));
        }
        assert_eq!(Mode::Balancing.name(), "balancing");
        assert_eq!(FaultCode::OverrunStreak as u8, 6);
        assert_eq!(FaultCode::StaleData as u8, 7);
        assert_eq!(FaultCode::WheelSlip as u8, 9);
        assert_eq!(SlipCode::Wheel3.name(), "wheel_3");
    }

    #[test]
    fn unknown_bytes_and_names_are_refused_naming_the_field() {
        let e = Mode::try_from(5).unwrap_err();
        assert_eq!(
            e,
            UnknownCode {
                field: "mode",
                value: 5
            }
        );
        assert_eq!(e.to_string(), "5 is not a valid mode code");
        assert!(FaultCode::try_from(10).is_err());
        assert!(ControllerCode::try_from(4).is_err());
        assert_eq!(SlipCode::try_from(4), Ok(SlipCode::Slide));
        let e = SlipCode::try_from(5).unwrap_err();
        assert_eq!(e.to_string(), "5 is not a valid slip code");
        let e = "pid".parse::<ControllerCode>().unwrap_err();
        assert!(e.to_string().contains("lqr"), "{e}");
    }
}
