//! The robot as the loop sees it: sensors to read and motors to command.
//! The simulator implements it here; the serial I/O on the robot.

use super::frame::SensorFrame;
use nalgebra::Vector3;

/// The loop's connection to a robot. Neither call may block or allocate
/// after start-up.
pub trait RobotLink {
    /// The sensors' readings for this tick.
    fn sense(&mut self) -> SensorFrame;
    /// Commands the wheel torques \[N m\] for the next tick.
    fn actuate(&mut self, wheel_nm: &Vector3<f64>);
}
