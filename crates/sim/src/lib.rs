//! # bbr-sim
//!
//! The simulated robot: the plant with its sensor and motor models behind
//! the loop's [`RobotLink`](bbr_robot::link::RobotLink) trait (in the
//! daemon's process, [`virtual_link`], or on pseudo-terminals speaking the
//! boards' protocols, [`virtual_robot`]), the scenarios of `bbr sim`, and a
//! run's summary.
//!
//! Belongs here: simulated hardware and what is judged of a run. Does not
//! belong here: the loop itself (`bbr-robot`), threads and ports of the
//! daemon, pictures (`bbr-tools`).

pub mod noise;
pub mod record;
pub mod robot;
pub mod run;
pub mod scenario;
pub mod summary;
pub mod virtual_link;
pub mod virtual_robot;
