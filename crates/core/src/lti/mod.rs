//! Linear time-invariant systems: polynomials and SISO transfer functions.

pub mod discretize;
pub mod freq;
pub mod poly;
pub mod ss;
pub mod tf;
pub mod tustin;
