//! # bbr-core
//!
//! The mathematics of the controller: linear time-invariant systems
//! (polynomials, transfer functions), and, as the project grows, the Riccati
//! solvers, control laws, filters and estimators that run in the 200 Hz loop
//! or design its gains offline.
//!
//! Belongs here: pure computation on numbers handed in by the caller.
//! Does not belong here: any I/O (files, serial ports, clocks, shared memory),
//! and any knowledge of a particular robot model: the plant's matrices and
//! transfer functions come in as arguments (they are built by `bbr-plant`).

pub mod control;
pub mod estimate;
pub mod excitation;
pub mod filter;
pub mod lqr;
pub mod lti;
pub mod mpc;
pub mod reference;
pub mod riccati;
pub mod siso;

pub use lti::poly::Polynomial;
pub use lti::tf::TransferFunction;
