//! Offline control design for the robot: the thesis's LQR (Sec. 4.3, 5.1)
//! built from the config, and the gains file that the loop loads.

pub mod bode_plot;
pub mod check;
pub mod gains_file;
pub mod linear_sim;
pub mod lqr;
pub mod plane;
