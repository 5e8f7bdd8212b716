//! Linear-quadratic regulators: weights from Bryson's rule (Eq. 4.2, 4.4)
//! and the gains of `u = −K x`, continuous or discrete, through the Riccati
//! solvers of [`crate::riccati`].

mod bryson;
mod design;

pub use bryson::{BrysonError, bryson_weights};
pub use design::{LqrDomain, LqrError, lqr, lqr_subsystem};
