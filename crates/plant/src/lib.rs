//! # bbr-plant
//!
//! The robot as a physical system: its parameters (Table A.1 of the thesis and
//! the quantities derived from them), the planar models of chapter 2, the full
//! nonlinear 3D model of chapter 3 in two kinematics (the physically consistent
//! default and the thesis's printed one), a fixed-step RK4 integrator, and the
//! exact linearization at the upright equilibrium with its SISO transfer
//! functions, and the effects the thesis leaves out (wheel slip, rolling
//! losses, the drives' dynamics, sensor errors, the ball's deformation;
//! [`effects`], each off by default).
//!
//! Belongs here: anything that describes how the robot moves when torques are
//! applied to its wheels, and the sensors and actuators as physical devices.
//! Does not belong here: controllers, estimators or filters (`bbr-core`), and
//! serial I/O (`bbr-io`). The plant never sees a controller: it is driven by
//! torques handed in by the caller.

pub mod config;
pub mod effects;
pub mod error;
pub mod kinematics;
pub mod linearize;
pub mod model3d;
pub mod params;
pub mod planar;
pub mod pose_model;
pub mod response;
pub mod rk4;
pub mod sensors;
pub mod spd_solve;
pub mod thesis_lagrange;
pub mod torque;

pub use config::{ModelConfig, RobotConfig};
pub use error::{ConfigError, ModelError};
pub use kinematics::Kinematics;
pub use linearize::{DecoupledPlant, LinearModel};
pub use model3d::BallBot;
pub use params::{ModelParams, RobotParams};
pub use rk4::{Dynamics, rk4_step};
