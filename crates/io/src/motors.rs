//! Choosing the motor backend: the serial link to the motor board
//! (`serial`) or to the ODrives (`odrive`, which builds on `serial`'s
//! workers), so that neither module needs the other's name.

use crate::config::MotorsConfig;
use crate::error::IoError;
use crate::serial::MotorLink;

impl MotorLink {
    /// Validates `cfg`, opens the port(s) (an error names the path) and
    /// starts the backend's thread.
    pub fn start(cfg: &MotorsConfig) -> Result<Self, IoError> {
        match cfg {
            MotorsConfig::Board(b) => Self::start_board(b),
            MotorsConfig::Odrive(o) => crate::odrive::start(o),
        }
    }
}
