//! The commands to the loop (request-response on `bbr/<instance>/command`):
//! the wire types and the checked Rust-side [`Command`].

use iceoryx2::prelude::ZeroCopySend;

use crate::codes::{ControllerCode, UnknownCode};
use crate::text::{read_padded, write_padded};

/// Most waypoints a trajectory command carries.
pub const MAX_TRAJECTORY_POINTS: usize = 32;

/// Length of [`CommandResponse::reason`] \[bytes\].
pub const REASON_LEN: usize = 96;

/// The kind byte of a [`CommandRequest`]. Code 0 is no kind, so that an
/// all-zero request is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum CommandKind {
    /// Idle or stopped → armed.
    Arm = 1,
    /// Armed or balancing → stopped.
    Disarm = 2,
    /// Fault → idle.
    Reset = 3,
    /// Move the ball to a point.
    Goto = 4,
    /// Follow waypoints.
    Trajectory = 5,
    /// Switch the balancing controller.
    Controller = 6,
}

impl CommandKind {
    /// The lowercase name (as `bbr cmd` spells it).
    pub const fn name(self) -> &'static str {
        match self {
            CommandKind::Arm => "arm",
            CommandKind::Disarm => "disarm",
            CommandKind::Reset => "reset",
            CommandKind::Goto => "goto",
            CommandKind::Trajectory => "trajectory",
            CommandKind::Controller => "controller",
        }
    }
}

impl TryFrom<u8> for CommandKind {
    type Error = UnknownCode;

    fn try_from(value: u8) -> Result<Self, UnknownCode> {
        Ok(match value {
            1 => CommandKind::Arm,
            2 => CommandKind::Disarm,
            3 => CommandKind::Reset,
            4 => CommandKind::Goto,
            5 => CommandKind::Trajectory,
            6 => CommandKind::Controller,
            _ => {
                return Err(UnknownCode {
                    field: "kind",
                    value,
                });
            }
        })
    }
}

/// Why a command or its wire form is not valid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum InvalidCommand {
    /// A code byte (`kind`, `controller`) is not valid.
    #[error("invalid command: {0}")]
    Code(UnknownCode),
    /// A `controller` command names no controller.
    #[error("invalid command: field controller: a controller command must name lqr, siso or mpc")]
    NoController,
    /// Too many trajectory waypoints.
    #[error(
        "invalid command: field point_count: {count} waypoints, at most {MAX_TRAJECTORY_POINTS}"
    )]
    TooManyPoints {
        /// The count given.
        count: usize,
    },
    /// A trajectory without waypoints.
    #[error("invalid command: field point_count: a trajectory needs at least one waypoint")]
    NoPoints,
    /// A coordinate is NaN or infinite.
    #[error("invalid command: field {field}: not a finite number")]
    NonFinite {
        /// The field (`x_m`, `y_m`, `points_m`).
        field: &'static str,
    },
}

impl From<UnknownCode> for InvalidCommand {
    fn from(e: UnknownCode) -> Self {
        InvalidCommand::Code(e)
    }
}

/// Up to [`MAX_TRAJECTORY_POINTS`] waypoints of the ball \[m\], in order,
/// checked finite and non-empty. Copy and fixed-size (no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trajectory {
    len: usize,
    points_m: [[f64; 2]; MAX_TRAJECTORY_POINTS],
}

impl Trajectory {
    /// The waypoints `[x, y]` \[m\].
    ///
    /// # Errors
    /// None or more than [`MAX_TRAJECTORY_POINTS`] points, or a coordinate
    /// that is not finite.
    pub fn new(points_m: &[[f64; 2]]) -> Result<Self, InvalidCommand> {
        if points_m.is_empty() {
            return Err(InvalidCommand::NoPoints);
        }
        if points_m.len() > MAX_TRAJECTORY_POINTS {
            return Err(InvalidCommand::TooManyPoints {
                count: points_m.len(),
            });
        }
        if points_m.iter().flatten().any(|c| !c.is_finite()) {
            return Err(InvalidCommand::NonFinite { field: "points_m" });
        }
        let mut all = [[0.0; 2]; MAX_TRAJECTORY_POINTS];
        all[..points_m.len()].copy_from_slice(points_m);
        Ok(Self {
            len: points_m.len(),
            points_m: all,
        })
    }

    /// The waypoints `[x, y]` \[m\].
    pub fn points_m(&self) -> &[[f64; 2]] {
        &self.points_m[..self.len]
    }
}

/// A command to the loop, checked. Fixed-size and `Copy` (about 530 bytes)
/// so that it crosses lock-free queues to the loop without allocating.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(
    clippy::large_enum_variant,
    reason = "boxing the trajectory would allocate on the way to the loop"
)]
pub enum Command {
    /// Idle or stopped → armed.
    Arm,
    /// Armed or balancing → stopped.
    Disarm,
    /// Fault → idle.
    Reset,
    /// Move the ball to a point.
    Goto {
        /// Target x \[m\].
        x_m: f64,
        /// Target y \[m\].
        y_m: f64,
    },
    /// Follow waypoints.
    Trajectory(Trajectory),
    /// Switch the balancing controller.
    Controller(ControllerCode),
}

impl Command {
    /// The kind.
    pub const fn kind(&self) -> CommandKind {
        match self {
            Command::Arm => CommandKind::Arm,
            Command::Disarm => CommandKind::Disarm,
            Command::Reset => CommandKind::Reset,
            Command::Goto { .. } => CommandKind::Goto,
            Command::Trajectory(_) => CommandKind::Trajectory,
            Command::Controller(_) => CommandKind::Controller,
        }
    }
}

/// A command on the wire (the request payload of `bbr/<instance>/command`).
/// Fields a kind does not use are zero.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("bbr::CommandRequest")]
#[repr(C)]
pub struct CommandRequest {
    /// A [`CommandKind`] code.
    pub kind: u8,
    /// A [`ControllerCode`] code (`controller` commands).
    pub controller: u8,
    /// Explicit padding (zero).
    pub _pad0: [u8; 6],
    /// Target x \[m\] (`goto`).
    pub x_m: f64,
    /// Target y \[m\] (`goto`).
    pub y_m: f64,
    /// Number of waypoints used in `points_m` (`trajectory`).
    pub point_count: u32,
    /// Explicit padding (zero).
    pub _pad1: [u8; 4],
    /// Waypoints `[x, y]` \[m\] (`trajectory`), the first `point_count` used.
    pub points_m: [[f64; 2]; MAX_TRAJECTORY_POINTS],
}

impl CommandRequest {
    /// All fields zero (an invalid request: kind 0).
    pub const ZERO: CommandRequest = CommandRequest {
        kind: 0,
        controller: 0,
        _pad0: [0; 6],
        x_m: 0.0,
        y_m: 0.0,
        point_count: 0,
        _pad1: [0; 4],
        points_m: [[0.0; 2]; MAX_TRAJECTORY_POINTS],
    };

    /// The wire form of a command.
    ///
    /// # Errors
    /// A `goto` with a coordinate that is not finite, or a `controller`
    /// command naming no controller.
    pub fn encode(command: &Command) -> Result<Self, InvalidCommand> {
        let mut r = Self::ZERO;
        r.kind = command.kind() as u8;
        match *command {
            Command::Arm | Command::Disarm | Command::Reset => {}
            Command::Goto { x_m, y_m } => {
                check_finite(x_m, "x_m")?;
                check_finite(y_m, "y_m")?;
                r.x_m = x_m;
                r.y_m = y_m;
            }
            Command::Trajectory(t) => {
                let points = t.points_m();
                r.point_count = points.len() as u32;
                r.points_m[..points.len()].copy_from_slice(points);
            }
            Command::Controller(c) => {
                if c == ControllerCode::None {
                    return Err(InvalidCommand::NoController);
                }
                r.controller = c.code();
            }
        }
        Ok(r)
    }

    /// The command, checked.
    ///
    /// # Errors
    /// An unknown kind or controller byte, a `point_count` of 0 or above
    /// [`MAX_TRAJECTORY_POINTS`], or a used coordinate that is not finite.
    pub fn decode(&self) -> Result<Command, InvalidCommand> {
        Ok(match CommandKind::try_from(self.kind)? {
            CommandKind::Arm => Command::Arm,
            CommandKind::Disarm => Command::Disarm,
            CommandKind::Reset => Command::Reset,
            CommandKind::Goto => {
                check_finite(self.x_m, "x_m")?;
                check_finite(self.y_m, "y_m")?;
                Command::Goto {
                    x_m: self.x_m,
                    y_m: self.y_m,
                }
            }
            CommandKind::Trajectory => {
                let count = self.point_count as usize;
                if count > MAX_TRAJECTORY_POINTS {
                    return Err(InvalidCommand::TooManyPoints { count });
                }
                Command::Trajectory(Trajectory::new(&self.points_m[..count])?)
            }
            CommandKind::Controller => match ControllerCode::try_from(self.controller)? {
                ControllerCode::None => return Err(InvalidCommand::NoController),
                c => Command::Controller(c),
            },
        })
    }
}

impl TryFrom<&Command> for CommandRequest {
    type Error = InvalidCommand;

    fn try_from(command: &Command) -> Result<Self, InvalidCommand> {
        Self::encode(command)
    }
}

impl TryFrom<&CommandRequest> for Command {
    type Error = InvalidCommand;

    fn try_from(request: &CommandRequest) -> Result<Self, InvalidCommand> {
        request.decode()
    }
}

fn check_finite(value: f64, field: &'static str) -> Result<(), InvalidCommand> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(InvalidCommand::NonFinite { field })
    }
}

/// The answer to a command (the response payload of `bbr/<instance>/command`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("bbr::CommandResponse")]
#[repr(C)]
pub struct CommandResponse {
    /// 1 if the command was accepted, 0 if refused.
    pub accepted: u8,
    /// Explicit padding (zero).
    pub _pad: [u8; 7],
    /// The loop tick at which the command was decided, or
    /// [`CommandResponse::NOT_DECIDED_BY_LOOP`] when the daemon refused it
    /// before it reached the loop (an invalid request, the loop's queue full).
    pub tick: u64,
    /// Why it was refused, NUL-padded UTF-8 (empty when accepted).
    pub reason: [u8; REASON_LEN],
}

impl CommandResponse {
    /// The `tick` of an answer that the loop did not give.
    pub const NOT_DECIDED_BY_LOOP: u64 = u64::MAX;

    /// Accepted at `tick`.
    pub const fn accepted(tick: u64) -> Self {
        Self {
            accepted: 1,
            _pad: [0; 7],
            tick,
            reason: [0; REASON_LEN],
        }
    }

    /// Refused at `tick` because of `reason` (truncated on a character
    /// boundary to [`REASON_LEN`] bytes). Allocation-free.
    pub fn refused(tick: u64, reason: &str) -> Self {
        let mut r = Self {
            accepted: 0,
            _pad: [0; 7],
            tick,
            reason: [0; REASON_LEN],
        };
        write_padded(&mut r.reason, reason);
        r
    }

    /// Whether the command was accepted.
    pub const fn is_accepted(&self) -> bool {
        self.accepted != 0
    }

    /// Why it was refused ("" when accepted).
    pub fn reason_str(&self) -> &str {
        read_padded(&self.reason)
    }
}

const _: () = {
    assert!(std::mem::size_of::<CommandRequest>() == 32 + 16 * MAX_TRAJECTORY_POINTS);
    assert!(std::mem::offset_of!(CommandRequest, points_m) == 32);
    assert!(std::mem::size_of::<CommandResponse>() == 16 + REASON_LEN);
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_command_round_trips_through_its_wire_form() {
        let trajectory = Trajectory::new(&[[0.1, 0.2], [-0.3, 0.4], [0.0, 0.0]]).unwrap();
        let commands = [
            Command::Arm,
            Command::Disarm,
            Command::Reset,
            Command::Goto {
                x_m: 0.25,
                y_m: -1.5,
            },
            Command::Trajectory(trajectory),
            Command::Controller(ControllerCode::Lqr),
            Command::Controller(ControllerCode::Siso),
            Command::Controller(ControllerCode::Mpc),
        ];
        for c in commands {
            let wire = CommandRequest::encode(&c).unwrap();
            assert_eq!(wire.decode(), Ok(c));
        }
        let wire = CommandRequest::encode(&Command::Trajectory(trajectory)).unwrap();
        assert_eq!(wire.point_count, 3);
        assert_eq!(wire.points_m[1], [-0.3, 0.4]);
        assert_eq!(wire.points_m[3], [0.0, 0.0]);
    }

    #[test]
    fn bad_wire_forms_are_refused_naming_the_field() {
        assert_eq!(
            CommandRequest::ZERO.decode(),
            Err(InvalidCommand::Code(UnknownCode {
                field: "kind",
                value: 0
            }))
        );
        let mut r = CommandRequest::ZERO;
        r.kind = 99;
        assert!(r.decode().unwrap_err().to_string().contains("kind"));

        let mut r = CommandRequest::encode(&Command::Goto { x_m: 1.0, y_m: 2.0 }).unwrap();
        r.y_m = f64::NAN;
        assert_eq!(r.decode(), Err(InvalidCommand::NonFinite { field: "y_m" }));
        assert!(r.decode().unwrap_err().to_string().contains("y_m"));

        let mut r = CommandRequest::ZERO;
        r.kind = CommandKind::Trajectory as u8;
        r.point_count = 33;
        assert_eq!(r.decode(), Err(InvalidCommand::TooManyPoints { count: 33 }));
        assert!(r.decode().unwrap_err().to_string().contains("point_count"));
        r.point_count = 0;
        assert_eq!(r.decode(), Err(InvalidCommand::NoPoints));
        r.point_count = 2;
        r.points_m[1][0] = f64::INFINITY;
        assert_eq!(
            r.decode(),
            Err(InvalidCommand::NonFinite { field: "points_m" })
        );

        let mut r = CommandRequest::ZERO;
        r.kind = CommandKind::Controller as u8;
        assert_eq!(r.decode(), Err(InvalidCommand::NoController));
        r.controller = 17;
        assert!(r.decode().unwrap_err().to_string().contains("controller"));
    }

    #[test]
    fn bad_commands_are_not_encoded() {
        assert_eq!(
            CommandRequest::encode(&Command::Goto {
                x_m: f64::NAN,
                y_m: 0.0
            }),
            Err(InvalidCommand::NonFinite { field: "x_m" })
        );
        assert_eq!(
            CommandRequest::encode(&Command::Controller(ControllerCode::None)),
            Err(InvalidCommand::NoController)
        );
        assert_eq!(
            Trajectory::new(&[[0.0, 0.0]; 33]),
            Err(InvalidCommand::TooManyPoints { count: 33 })
        );
        assert_eq!(Trajectory::new(&[]), Err(InvalidCommand::NoPoints));
        assert!(Trajectory::new(&[[0.0, 0.0]; 32]).is_ok());
    }

    #[test]
    fn responses_carry_the_tick_and_a_truncated_reason() {
        let a = CommandResponse::accepted(41);
        assert!(a.is_accepted());
        assert_eq!(a.tick, 41);
        assert_eq!(a.reason_str(), "");
        let r = CommandResponse::refused(42, "not while in fault: reset first");
        assert!(!r.is_accepted());
        assert_eq!(r.tick, 42);
        assert_eq!(r.reason_str(), "not while in fault: reset first");
        let long = "ü".repeat(60); // 120 bytes
        let r = CommandResponse::refused(0, &long);
        assert_eq!(r.reason_str(), "ü".repeat(48));
    }
}
