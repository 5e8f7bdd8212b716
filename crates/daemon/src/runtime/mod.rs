//! The robot's control loop, shared by `bbr sim` and `bbr run`: the clock
//! abstraction, the sensor frame, the estimators and one tick of sensing,
//! estimating, controlling and allocating.

pub mod assemble;
pub mod clock;
pub mod command_bridge;
pub mod control_loop;
pub mod estimator;
pub mod frame;
pub mod link;
pub mod safety;
pub mod serial_link;
pub mod telemetry_port;
