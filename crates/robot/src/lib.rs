//! # bbr-robot
//!
//! The robot's tick, the same for `bbr sim`, `bbr run` and `bbr replay`:
//! the estimators, the control laws, the torque filter and allocation
//! ([`control_loop`]), the safety state machine ([`safety`]), the
//! supervisor that takes commands and holds the reference ([`supervisor`],
//! [`reference_plan`]), the record of a tick ([`loop_record`]), the loop
//! driver over the [`link::RobotLink`] and [`pacer::Pacer`] traits
//! ([`driver`]), and building all of it from the config ([`assemble`],
//! [`settings`], [`lqr_design`]).
//!
//! Belongs here: what runs in the 200 Hz tick and how it is built. Does not
//! belong here: threads, files, ports or clocks of its own (the daemon's),
//! physics (`bbr-plant`), control mathematics (`bbr-core`).

pub mod assemble;
pub mod calibration;
pub mod clock;
pub mod control_loop;
pub mod driver;
pub mod estimator;
pub mod frame;
pub mod link;
pub mod loop_record;
pub mod lqr_design;
pub mod mpc;
pub mod pacer;
pub mod reference_plan;
pub mod safety;
pub mod settings;
pub mod supervisor;
pub mod timing_stats;
