//! The robot's control loop, shared by `bbr sim` and `bbr run`: the clock
//! abstraction, the sensor frame, the estimators and one tick of sensing,
//! estimating, controlling and allocating.

pub mod assemble;
pub mod clock;
pub mod command_bridge;
pub mod control_loop;
pub mod daemon_loop;
pub mod estimator;
pub mod frame;
pub mod ipc_ports;
pub mod link;
pub mod log;
pub mod loop_record;
pub mod loop_thread;
pub mod mpc;
pub mod mpc_thread;
pub mod pacer;
pub mod port_thread;
pub mod reference_plan;
pub mod replay;
pub mod rt_setup;
pub mod safety;
pub mod serial_link;
pub mod supervisor;
pub mod telemetry_port;
pub mod timing_stats;
pub mod virtual_link;
