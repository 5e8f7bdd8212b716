//! # bbr-daemon
//!
//! The `bbr` command: it wires the crates together. It loads the
//! configuration, and runs the offline tools (`bbr model ...`) and, as the
//! project grows, the simulator and the daemon on the robot.
//!
//! Belongs here: command-line parsing, configuration files, output formats,
//! and the wiring of core, plant and io. Does not belong here: physics (in
//! `bbr-plant`), control mathematics (in `bbr-core`) or wire protocols (in
//! `bbr-io`).

pub mod analyze;
pub mod commands;
pub mod config;
pub mod daemon_config;
pub mod design;
pub mod runtime;
pub mod sim;
