//! Offline control design checks for the robot: the requirement tables, the
//! loops of both controllers, Bode plots, and the gains file that the loop
//! loads (the LQR design itself is `bbr_robot::lqr_design`).

pub mod bode_plot;
pub mod check;
pub mod gains_check;
pub mod gains_file;
pub mod implemented;
pub mod implemented_check;
pub mod linear_sim;
pub mod plane;
pub mod rho_sweep;
pub mod sensitivity_plot;
