//! `bbr sim`: the control loop against the simulated robot on a simulated
//! clock, its scenarios, and its outputs (summary, MCAP log, pictures).

pub mod mcap_log;
pub mod plot;
pub mod record;
pub mod robot;
pub mod run;
pub mod scenario;
pub mod spectrum;
pub mod summary;
pub mod virtual_robot;
