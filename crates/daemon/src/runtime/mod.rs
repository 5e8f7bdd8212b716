//! The daemon's threads and ports around the robot's tick (`bbr-robot`):
//! the real-time loop thread and its pacer, the serial link, the MCAP log
//! thread, iceoryx2 telemetry and commands, the MPC's planner thread,
//! replay, and the injections into the virtual robot.

pub mod command_bridge;
pub mod injection;
pub mod ipc_ports;
pub mod log_thread;
pub mod loop_thread;
pub mod mpc_thread;
pub mod port_thread;
pub mod realtime_pacer;
pub mod replay;
pub mod rt_setup;
pub mod serial_link;
pub mod supervised;
pub mod telemetry_port;
