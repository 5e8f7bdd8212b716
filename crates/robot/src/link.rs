//! The robot as the loop sees it: sensors to read and motors to command.
//! The simulator implements it here; the serial I/O on the robot.

use super::frame::SensorFrame;
use super::loop_record::LinkStatus;
use nalgebra::Vector3;

/// The loop's connection to a robot. No call may block or allocate after
/// start-up.
pub trait RobotLink {
    /// The sensors' readings for this tick.
    fn sense(&mut self) -> SensorFrame;
    /// Commands the wheel torques \[N m\] for the next tick.
    fn actuate(&mut self, wheel_nm: &Vector3<f64>);
    /// The links' health after this tick's `sense` (default: healthy, as a
    /// simulated robot is).
    fn status(&mut self) -> LinkStatus {
        LinkStatus::default()
    }
    /// When the newest IMU sample arrived \[ns on `CLOCK_MONOTONIC`\], for
    /// keeping the loop's phase to the IMU (default: no IMU clock to follow).
    fn newest_sample_monotonic_ns(&self) -> Option<u64> {
        None
    }
    /// Zero torque with the motors disabled: at the end of a run.
    fn release(&mut self) {
        self.actuate(&Vector3::zeros());
    }
}
