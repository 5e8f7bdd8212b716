//! Linear time-invariant systems: polynomials and SISO transfer functions.

pub mod poly;
pub mod tf;
